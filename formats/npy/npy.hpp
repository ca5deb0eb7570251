// NumPy .npy format (https://numpy.org/doc/stable/reference/generated/numpy.lib.format.html):
// parsing headers, converting any numeric dtype to native values, and writing C-order arrays.
#pragma once

#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <vector>

namespace histpol::npy {

enum class Kind : char { kBool = 'b', kInt = 'i', kUInt = 'u', kFloat = 'f', kComplex = 'c', kObject = 'O' };

struct DType {
  Kind kind = Kind::kFloat;
  int itemsize = 8;           // bytes per element
  bool big_endian = false;    // only meaningful for itemsize > 1

  std::string descr() const;  // e.g. "<f8", "|u1", "|O"
  static DType parse(const std::string& descr);  // throws Error on an unknown descr
  bool operator==(const DType&) const = default;
};

template <typename T>
DType dtype_of();

struct Header {
  DType dtype;
  std::vector<int64_t> shape;
  bool fortran_order = false;
  size_t data_offset = 0;     // bytes from the start of the file to the array data

  int64_t element_count() const;
  size_t data_bytes() const { return static_cast<size_t>(element_count()) * dtype.itemsize; }
};

// Parses the magic, version and header dict. `where` names the file in errors.
Header parse_header(std::span<const uint8_t> bytes, const std::string& where);

// A decoded array: header plus the raw data bytes exactly as stored.
struct Array {
  Header header;
  std::vector<uint8_t> data;

  const std::vector<int64_t>& shape() const { return header.shape; }
  int64_t size() const { return header.element_count(); }

  // Values converted to T, in C (row-major) order whatever the stored byte and memory order.
  // Throws Error for object or complex arrays.
  template <typename T>
  std::vector<T> values(const std::string& where = "") const;
};

// Reads and fully validates a file: truncation, unknown dtypes and object arrays are errors
// (object arrays need the safe pickle reader, formats/pickle).
Array read(const std::filesystem::path& path);
Array decode(std::span<const uint8_t> bytes, const std::string& where);

// Encodes a C-order little-endian array (version 1.0 header padded to 64 bytes, as numpy does).
std::vector<uint8_t> encode(const DType& dtype, const std::vector<int64_t>& shape,
                            std::span<const uint8_t> data);
std::vector<uint8_t> encode_header(const DType& dtype, const std::vector<int64_t>& shape,
                                   bool fortran_order = false);

// Atomic (temp + rename); `durable = false` skips the fsync (see write_file_atomic).
template <typename T>
void write(const std::filesystem::path& path, const std::vector<int64_t>& shape,
           std::span<const T> values, bool durable = true);

// Converts one element at `src` (stored with `dtype`) to double.
double element_to_double(const uint8_t* src, const DType& dtype);

}  // namespace histpol::npy
