// NPY header parsing, dtype conversion and encoding.
#include "formats/npy/npy.hpp"

#include <bit>
#include <cctype>
#include <cmath>
#include <cstring>
#include <fstream>

#include "libcore/base/atomic_file.hpp"
#include "libcore/base/error.hpp"

namespace histpol::npy {
namespace {

constexpr char kMagic[] = "\x93NUMPY";
constexpr size_t kMagicLen = 6;

[[noreturn]] void fail(const std::string& what, const std::string& where, const std::string& hint = "") {
  throw Error(what, ErrorContext{where, {}, {}, hint});
}

// A tiny reader for the Python-literal header dict numpy writes.
class HeaderParser {
 public:
  HeaderParser(std::string text, std::string where) : s_(std::move(text)), where_(std::move(where)) {}

  Header parse() {
    Header h;
    bool have_descr = false, have_order = false, have_shape = false;
    expect('{');
    while (true) {
      skip_space();
      if (peek() == '}') break;
      const std::string key = quoted();
      expect(':');
      if (key == "descr") {
        skip_space();
        if (peek() != '\'' && peek() != '"')
          fail("structured (record) dtypes are not supported", where_, "save plain numeric arrays");
        h.dtype = DType::parse(quoted_with_context());
        have_descr = true;
      } else if (key == "fortran_order") {
        h.fortran_order = boolean();
        have_order = true;
      } else if (key == "shape") {
        h.shape = tuple();
        have_shape = true;
      } else {
        fail("unexpected key '" + key + "' in NPY header", where_);
      }
      skip_space();
      if (peek() == ',') ++pos_;
    }
    if (!have_descr || !have_order || !have_shape)
      fail("NPY header lacks descr, fortran_order or shape", where_);
    return h;
  }

 private:
  char peek() {
    if (pos_ >= s_.size()) fail("NPY header ends early", where_, "the file is truncated or corrupt");
    return s_[pos_];
  }
  void skip_space() {
    while (pos_ < s_.size() && std::isspace(static_cast<unsigned char>(s_[pos_]))) ++pos_;
  }
  void expect(char c) {
    skip_space();
    if (peek() != c) fail(std::string("malformed NPY header: expected '") + c + "'", where_);
    ++pos_;
  }
  std::string quoted() {
    skip_space();
    const char q = peek();
    if (q != '\'' && q != '"') fail("malformed NPY header: expected a quoted key", where_);
    const size_t end = s_.find(q, pos_ + 1);
    if (end == std::string::npos) fail("malformed NPY header: unterminated string", where_);
    std::string out = s_.substr(pos_ + 1, end - pos_ - 1);
    pos_ = end + 1;
    return out;
  }
  std::string quoted_with_context() {
    try {
      return quoted();
    } catch (const Error& e) {
      throw e.with_context(ErrorContext{where_, {}, "descr", ""});
    }
  }
  bool boolean() {
    skip_space();
    if (s_.compare(pos_, 4, "True") == 0) {
      pos_ += 4;
      return true;
    }
    if (s_.compare(pos_, 5, "False") == 0) {
      pos_ += 5;
      return false;
    }
    fail("malformed NPY header: fortran_order is not True/False", where_);
  }
  std::vector<int64_t> tuple() {
    std::vector<int64_t> dims;
    expect('(');
    while (true) {
      skip_space();
      if (peek() == ')') {
        ++pos_;
        return dims;
      }
      size_t used = 0;
      long long v = 0;
      try {
        v = std::stoll(s_.substr(pos_), &used);
      } catch (...) {
        fail("malformed NPY header: shape holds a non-integer", where_);
      }
      if (v < 0) fail("malformed NPY header: negative dimension", where_);
      dims.push_back(v);
      pos_ += used;
      skip_space();
      if (peek() == ',') ++pos_;
    }
  }

  std::string s_;
  std::string where_;
  size_t pos_ = 0;
};

template <typename U>
U load_swapped(const uint8_t* src, bool swap) {
  U v;
  std::memcpy(&v, src, sizeof(U));
  if (swap) {
    if constexpr (sizeof(U) == 2) v = __builtin_bswap16(v);
    else if constexpr (sizeof(U) == 4) v = __builtin_bswap32(v);
    else v = __builtin_bswap64(v);
  }
  return v;
}

double half_to_double(uint16_t h) {
  const int sign = (h >> 15) & 1, exponent = (h >> 10) & 0x1f, mantissa = h & 0x3ff;
  double value;
  if (exponent == 0)
    value = std::ldexp(mantissa, -24);
  else if (exponent == 31)
    value = mantissa ? NAN : INFINITY;
  else
    value = std::ldexp(mantissa + 1024, exponent - 25);
  return sign ? -value : value;
}

}  // namespace

std::string DType::descr() const {
  if (kind == Kind::kObject) return "|O";
  const char order = itemsize == 1 ? '|' : (big_endian ? '>' : '<');
  return std::string(1, order) + static_cast<char>(kind) + std::to_string(itemsize);
}

DType DType::parse(const std::string& descr) {
  auto bad = [&] {
    return Error("unsupported NPY dtype '" + descr + "'",
                 ErrorContext{"", {}, "descr", "histpol reads bool, int, uint, float and complex arrays"});
  };
  if (descr.size() < 2) throw bad();
  size_t i = 0;
  bool big = std::endian::native == std::endian::big;
  if (descr[0] == '<' || descr[0] == '>' || descr[0] == '|' || descr[0] == '=') {
    if (descr[0] == '<') big = false;
    if (descr[0] == '>') big = true;
    i = 1;
  }
  DType d;
  const char k = descr[i];
  if (k == 'O') {
    d.kind = Kind::kObject;
    d.itemsize = 8;
    return d;
  }
  if (k == '?') {
    d.kind = Kind::kBool;
    d.itemsize = 1;
    return d;
  }
  if (k != 'b' && k != 'i' && k != 'u' && k != 'f' && k != 'c') throw bad();
  d.kind = static_cast<Kind>(k);
  try {
    d.itemsize = std::stoi(descr.substr(i + 1));
  } catch (...) {
    throw bad();
  }
  d.big_endian = big;
  const int n = d.itemsize;
  const bool ok = (d.kind == Kind::kBool && n == 1) ||
                  ((d.kind == Kind::kInt || d.kind == Kind::kUInt) && (n == 1 || n == 2 || n == 4 || n == 8)) ||
                  (d.kind == Kind::kFloat && (n == 2 || n == 4 || n == 8)) ||
                  (d.kind == Kind::kComplex && (n == 8 || n == 16));
  if (!ok) throw bad();
  return d;
}

template <> DType dtype_of<double>() { return {Kind::kFloat, 8, false}; }
template <> DType dtype_of<float>() { return {Kind::kFloat, 4, false}; }
template <> DType dtype_of<int64_t>() { return {Kind::kInt, 8, false}; }
template <> DType dtype_of<int32_t>() { return {Kind::kInt, 4, false}; }
template <> DType dtype_of<int16_t>() { return {Kind::kInt, 2, false}; }
template <> DType dtype_of<uint8_t>() { return {Kind::kUInt, 1, false}; }
template <> DType dtype_of<uint16_t>() { return {Kind::kUInt, 2, false}; }

int64_t Header::element_count() const {
  int64_t n = 1;
  for (int64_t d : shape) n *= d;
  return n;
}

Header parse_header(std::span<const uint8_t> bytes, const std::string& where) {
  if (bytes.size() < kMagicLen + 4 || std::memcmp(bytes.data(), kMagic, kMagicLen) != 0)
    fail("not an NPY file (bad magic)", where, "the file is truncated or not written by numpy.save");
  const int major = bytes[6];
  size_t header_len = 0, prefix = 0;
  if (major == 1) {
    header_len = bytes[8] | (bytes[9] << 8);
    prefix = 10;
  } else if (major == 2 || major == 3) {
    if (bytes.size() < 12) fail("NPY file truncated in its header", where);
    header_len = static_cast<size_t>(bytes[8]) | (static_cast<size_t>(bytes[9]) << 8) |
                 (static_cast<size_t>(bytes[10]) << 16) | (static_cast<size_t>(bytes[11]) << 24);
    prefix = 12;
  } else {
    fail("unsupported NPY version " + std::to_string(major), where);
  }
  if (bytes.size() < prefix + header_len) fail("NPY file truncated in its header", where);
  std::string text(reinterpret_cast<const char*>(bytes.data() + prefix), header_len);
  Header h = HeaderParser(text, where).parse();
  h.data_offset = prefix + header_len;
  return h;
}

Array decode(std::span<const uint8_t> bytes, const std::string& where) {
  Array a;
  a.header = parse_header(bytes, where);
  if (a.header.dtype.kind == Kind::kObject)
    fail("NPY file holds a pickled object array", where,
         "read it with the safe pickle reader (histpol::pickle::load_npy_object)");
  const size_t need = a.header.data_bytes();
  const size_t have = bytes.size() - a.header.data_offset;
  if (have < need)
    fail("NPY data truncated: expected " + std::to_string(need) + " bytes, found " + std::to_string(have),
         where, "the file was cut short; re-export it");
  if (have > need)
    fail("NPY file has " + std::to_string(have - need) + " trailing bytes after the array", where);
  a.data.assign(bytes.begin() + static_cast<std::ptrdiff_t>(a.header.data_offset), bytes.end());
  return a;
}

Array read(const std::filesystem::path& path) {
  const std::string raw = read_file(path);
  return decode(std::span(reinterpret_cast<const uint8_t*>(raw.data()), raw.size()), path.string());
}

double element_to_double(const uint8_t* src, const DType& d) {
  const bool swap = d.itemsize > 1 && (d.big_endian != (std::endian::native == std::endian::big));
  switch (d.kind) {
    case Kind::kBool:
      return *src != 0;
    case Kind::kInt:
      switch (d.itemsize) {
        case 1: return static_cast<int8_t>(*src);
        case 2: return static_cast<int16_t>(load_swapped<uint16_t>(src, swap));
        case 4: return static_cast<int32_t>(load_swapped<uint32_t>(src, swap));
        default: return static_cast<double>(static_cast<int64_t>(load_swapped<uint64_t>(src, swap)));
      }
    case Kind::kUInt:
      switch (d.itemsize) {
        case 1: return *src;
        case 2: return load_swapped<uint16_t>(src, swap);
        case 4: return load_swapped<uint32_t>(src, swap);
        default: return static_cast<double>(load_swapped<uint64_t>(src, swap));
      }
    case Kind::kFloat:
      switch (d.itemsize) {
        case 2: return half_to_double(load_swapped<uint16_t>(src, swap));
        case 4: return std::bit_cast<float>(load_swapped<uint32_t>(src, swap));
        default: return std::bit_cast<double>(load_swapped<uint64_t>(src, swap));
      }
    default:
      throw Error("complex and object NPY values cannot be converted to real numbers");
  }
}

template <typename T>
std::vector<T> Array::values(const std::string& where) const {
  const DType& d = header.dtype;
  if (d.kind == Kind::kComplex || d.kind == Kind::kObject)
    throw Error("expected a real-valued array, found dtype " + d.descr(), ErrorContext{where, {}, {}, {}});
  const int64_t n = size();
  std::vector<T> out(static_cast<size_t>(n));
  const auto& shape = header.shape;
  const size_t rank = shape.size();
  std::vector<int64_t> index(rank, 0);
  for (int64_t stored = 0; stored < n; ++stored) {
    int64_t c_index = stored;
    if (header.fortran_order && rank > 1) {
      // `index` walks the Fortran layout (first axis fastest); map it to the C position.
      c_index = 0;
      for (size_t axis = 0; axis < rank; ++axis) c_index = c_index * shape[axis] + index[axis];
      for (size_t axis = 0; axis < rank; ++axis) {
        if (++index[axis] < shape[axis]) break;
        index[axis] = 0;
      }
    }
    const uint8_t* src = data.data() + static_cast<size_t>(stored) * d.itemsize;
    if constexpr (std::is_integral_v<T>) {
      if (d.kind == Kind::kInt && d.itemsize == 8 && !d.big_endian) {
        int64_t v;
        std::memcpy(&v, src, 8);
        out[static_cast<size_t>(c_index)] = static_cast<T>(v);  // exact beyond 2^53
        continue;
      }
    }
    out[static_cast<size_t>(c_index)] = static_cast<T>(element_to_double(src, d));
  }
  return out;
}

template std::vector<double> Array::values<double>(const std::string&) const;
template std::vector<float> Array::values<float>(const std::string&) const;
template std::vector<int64_t> Array::values<int64_t>(const std::string&) const;
template std::vector<int32_t> Array::values<int32_t>(const std::string&) const;
template std::vector<uint8_t> Array::values<uint8_t>(const std::string&) const;
template std::vector<uint16_t> Array::values<uint16_t>(const std::string&) const;

std::vector<uint8_t> encode_header(const DType& dtype, const std::vector<int64_t>& shape,
                                   bool fortran_order) {
  std::string dims;
  for (int64_t d : shape) dims += std::to_string(d) + ", ";
  if (shape.size() > 1) dims.resize(dims.size() - 2);
  else if (shape.size() == 1) dims.resize(dims.size() - 1);
  std::string dict = "{'descr': '" + dtype.descr() + "', 'fortran_order': " +
                     (fortran_order ? "True" : "False") + ", 'shape': (" + dims + "), }";
  // numpy pads with spaces so that magic + length + dict + '\n' is a multiple of 64.
  const size_t unpadded = kMagicLen + 2 + 2 + dict.size() + 1;
  dict.append((64 - unpadded % 64) % 64, ' ');
  dict.push_back('\n');
  std::vector<uint8_t> out(kMagic, kMagic + kMagicLen);
  out.push_back(1);
  out.push_back(0);
  out.push_back(static_cast<uint8_t>(dict.size() & 0xff));
  out.push_back(static_cast<uint8_t>(dict.size() >> 8));
  out.insert(out.end(), dict.begin(), dict.end());
  return out;
}

std::vector<uint8_t> encode(const DType& dtype, const std::vector<int64_t>& shape,
                            std::span<const uint8_t> data) {
  std::vector<uint8_t> out = encode_header(dtype, shape);
  out.insert(out.end(), data.begin(), data.end());
  return out;
}

template <typename T>
void write(const std::filesystem::path& path, const std::vector<int64_t>& shape, std::span<const T> values, bool durable) {
  int64_t n = 1;
  for (int64_t d : shape) n *= d;
  if (n != static_cast<int64_t>(values.size()))
    throw Error("NPY write: shape does not match the number of values", in_file(path.string()));
  const auto bytes = std::as_bytes(values);
  write_file_atomic(path, encode(dtype_of<T>(), shape,
                                 std::span(reinterpret_cast<const uint8_t*>(bytes.data()), bytes.size())),
                    durable);
}

template void write<double>(const std::filesystem::path&, const std::vector<int64_t>&, std::span<const double>, bool);
template void write<float>(const std::filesystem::path&, const std::vector<int64_t>&, std::span<const float>, bool);
template void write<int64_t>(const std::filesystem::path&, const std::vector<int64_t>&, std::span<const int64_t>, bool);
template void write<int32_t>(const std::filesystem::path&, const std::vector<int64_t>&, std::span<const int32_t>, bool);
template void write<uint8_t>(const std::filesystem::path&, const std::vector<int64_t>&, std::span<const uint8_t>, bool);
template void write<uint16_t>(const std::filesystem::path&, const std::vector<int64_t>&, std::span<const uint16_t>, bool);

}  // namespace histpol::npy
