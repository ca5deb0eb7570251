// Reading and writing safetensors files (huggingface/safetensors format): an 8-byte
// little-endian header length N, N bytes of JSON, then the raw little-endian tensor bytes.
// The reader validates strictly and reports any malformed file with histpol::Error.
#pragma once

#include <cstdint>
#include <filesystem>
#include <map>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

namespace histpol::safetensors {

// Every byte-sized dtype of the spec. Sub-byte (F4, F6_*) dtypes are rejected with a clear
// error: histpol never writes them.
enum class Dtype {
  kBool, kU8, kI8, kF8_E5M2, kF8_E4M3, kF8_E8M0, kF8_E4M3FNUZ, kF8_E5M2FNUZ,
  kI16, kU16, kF16, kBF16, kI32, kU32, kF32, kI64, kU64, kF64, kC64
};

size_t dtype_size(Dtype dtype);
std::string dtype_name(Dtype dtype);           // "F32", ...
std::optional<Dtype> parse_dtype(const std::string& name);

struct ReadOptions {
  uint64_t max_header_bytes = 100'000'000;  // the reference implementation's limit
};

// One tensor of a parsed file; `data` points into the File's buffer.
struct TensorView {
  std::string name;
  Dtype dtype = Dtype::kF32;
  std::vector<int64_t> shape;
  const uint8_t* data = nullptr;
  size_t nbytes = 0;
  int64_t numel() const;
};

class File {
 public:
  // Reads and validates a file; errors name the file.
  static File read(const std::filesystem::path& path, const ReadOptions& options = {});
  // Validates an in-memory image (takes ownership of the bytes).
  static File parse(std::vector<uint8_t> bytes, const ReadOptions& options = {},
                    const std::string& source = "<memory>");

  const std::map<std::string, std::string>& metadata() const { return metadata_; }
  // Tensors in data-offset order.
  const std::vector<TensorView>& tensors() const { return tensors_; }
  // nullptr when absent.
  const TensorView* find(const std::string& name) const;
  // Throws a histpol::Error naming the missing tensor.
  const TensorView& at(const std::string& name) const;

 private:
  std::shared_ptr<std::vector<uint8_t>> bytes_;
  std::map<std::string, std::string> metadata_;
  std::vector<TensorView> tensors_;
};

// A tensor to write: the bytes must already be little-endian and row-major.
struct TensorToWrite {
  std::string name;
  Dtype dtype = Dtype::kF32;
  std::vector<int64_t> shape;
  std::span<const uint8_t> data;
};

// Builds a file image: tensors ordered by descending dtype alignment then name (the reference
// writer's convention, which keeps each tensor naturally aligned), the header padded with
// spaces so the data starts on an 8-byte boundary. Throws on duplicate names or size mismatch.
std::vector<uint8_t> serialize(const std::vector<TensorToWrite>& tensors,
                               const std::map<std::string, std::string>& metadata = {});
// serialize() + an atomic write (temporary + rename).
void write(const std::filesystem::path& path, const std::vector<TensorToWrite>& tensors,
           const std::map<std::string, std::string>& metadata = {});

// bfloat16 <-> float32, round-to-nearest-even (as torch's .to(torch.bfloat16)); NaN stays NaN.
uint16_t float_to_bf16(float value);
float bf16_to_float(uint16_t value);

}  // namespace histpol::safetensors
