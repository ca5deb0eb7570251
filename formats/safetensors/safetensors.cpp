// safetensors parsing with the reference implementation's validation rules, and the writer.
#include "formats/safetensors/safetensors.hpp"

#include <algorithm>
#include <bit>
#include <cstring>
#include <fstream>
#include <set>

#include "formats/safetensors/json.hpp"
#include "libcore/base/atomic_file.hpp"
#include "libcore/base/error.hpp"

namespace histpol::safetensors {
namespace {

static_assert(std::endian::native == std::endian::little, "safetensors data is little-endian");

struct DtypeInfo {
  Dtype dtype;
  const char* name;
  size_t size;
};

constexpr DtypeInfo kDtypes[] = {
    {Dtype::kBool, "BOOL", 1},          {Dtype::kU8, "U8", 1},
    {Dtype::kI8, "I8", 1},              {Dtype::kF8_E5M2, "F8_E5M2", 1},
    {Dtype::kF8_E4M3, "F8_E4M3", 1},    {Dtype::kF8_E8M0, "F8_E8M0", 1},
    {Dtype::kF8_E4M3FNUZ, "F8_E4M3FNUZ", 1}, {Dtype::kF8_E5M2FNUZ, "F8_E5M2FNUZ", 1},
    {Dtype::kI16, "I16", 2},            {Dtype::kU16, "U16", 2},
    {Dtype::kF16, "F16", 2},            {Dtype::kBF16, "BF16", 2},
    {Dtype::kI32, "I32", 4},            {Dtype::kU32, "U32", 4},
    {Dtype::kF32, "F32", 4},            {Dtype::kI64, "I64", 8},
    {Dtype::kU64, "U64", 8},            {Dtype::kF64, "F64", 8},
    {Dtype::kC64, "C64", 8},
};

[[noreturn]] void fail(const std::string& source, const std::string& what,
                       const std::string& field = {}) {
  throw Error("invalid safetensors file: " + what,
              ErrorContext{source, {}, field, "re-export the file with a conforming writer"});
}

uint64_t read_u64_le(const uint8_t* p) {
  uint64_t v = 0;
  for (int i = 7; i >= 0; --i) v = (v << 8) | p[i];
  return v;
}

// prod(shape) * size with overflow detection.
bool checked_nbytes(const std::vector<int64_t>& shape, size_t elem, uint64_t& out) {
  uint64_t n = elem;
  for (int64_t d : shape) {
    const auto ud = static_cast<uint64_t>(d);
    if (ud != 0 && n > UINT64_MAX / ud) return false;
    n *= ud;
  }
  out = n;
  return true;
}

}  // namespace

size_t dtype_size(Dtype dtype) {
  for (const auto& d : kDtypes) {
    if (d.dtype == dtype) return d.size;
  }
  return 0;
}

std::string dtype_name(Dtype dtype) {
  for (const auto& d : kDtypes) {
    if (d.dtype == dtype) return d.name;
  }
  return "?";
}

std::optional<Dtype> parse_dtype(const std::string& name) {
  for (const auto& d : kDtypes) {
    if (name == d.name) return d.dtype;
  }
  return std::nullopt;
}

int64_t TensorView::numel() const {
  int64_t n = 1;
  for (int64_t d : shape) n *= d;
  return n;
}

File File::read(const std::filesystem::path& path, const ReadOptions& options) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error("cannot open safetensors file", in_file(path.string()));
  std::vector<uint8_t> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (in.bad()) throw Error("cannot read safetensors file", in_file(path.string()));
  return parse(std::move(bytes), options, path.string());
}

File File::parse(std::vector<uint8_t> bytes, const ReadOptions& options, const std::string& source) {
  File file;
  file.bytes_ = std::make_shared<std::vector<uint8_t>>(std::move(bytes));
  const std::vector<uint8_t>& b = *file.bytes_;
  if (b.size() < 8) fail(source, "shorter than the 8-byte header length");
  const uint64_t n = read_u64_le(b.data());
  if (n > options.max_header_bytes) {
    fail(source, "header length " + std::to_string(n) + " exceeds the limit of " +
                     std::to_string(options.max_header_bytes) + " bytes");
  }
  if (n > b.size() - 8) {
    fail(source, "header length " + std::to_string(n) + " runs past the end of the " +
                     std::to_string(b.size()) + "-byte file");
  }
  const std::string_view header(reinterpret_cast<const char*>(b.data()) + 8, n);
  if (header.empty() || header[0] != '{') fail(source, "header does not start with '{'");
  json::Value root;
  try {
    root = json::parse(header);
  } catch (const Error& e) {
    fail(source, e.message());
  }
  if (root.kind != json::Value::Kind::kObject) fail(source, "header is not a JSON object");

  const uint64_t buffer_size = b.size() - 8 - n;
  const uint8_t* buffer = b.data() + 8 + n;
  struct Pending {
    TensorView view;
    uint64_t begin, end;
  };
  std::vector<Pending> pending;
  for (size_t m = 0; m < root.keys.size(); ++m) {
    const std::string& name = root.keys[m];
    const json::Value& entry = root.items[m];
    if (name == "__metadata__") {
      if (entry.kind != json::Value::Kind::kObject) fail(source, "__metadata__ is not an object", name);
      for (size_t k = 0; k < entry.keys.size(); ++k) {
        const std::string& key = entry.keys[k];
        const json::Value& value = entry.items[k];
        if (value.kind != json::Value::Kind::kString) {
          fail(source, "__metadata__ value of \"" + key + "\" is not a string", key);
        }
        file.metadata_[key] = value.text;
      }
      continue;
    }
    if (entry.kind != json::Value::Kind::kObject) fail(source, "entry is not an object", name);
    const json::Value *dtype = nullptr, *shape = nullptr, *offsets = nullptr;
    for (size_t k = 0; k < entry.keys.size(); ++k) {
      const std::string& key = entry.keys[k];
      const json::Value& value = entry.items[k];
      if (key == "dtype") dtype = &value;
      else if (key == "shape") shape = &value;
      else if (key == "data_offsets") offsets = &value;
      else fail(source, "unknown field \"" + key + "\"", name);
    }
    if (!dtype || !shape || !offsets) fail(source, "entry lacks dtype, shape or data_offsets", name);
    if (dtype->kind != json::Value::Kind::kString) fail(source, "dtype is not a string", name);
    const auto dt = parse_dtype(dtype->text);
    if (!dt) {
      fail(source, "unsupported dtype \"" + dtype->text + "\" (sub-byte dtypes are not read)", name);
    }
    Pending p;
    p.view.name = name;
    p.view.dtype = *dt;
    if (shape->kind != json::Value::Kind::kArray) fail(source, "shape is not an array", name);
    for (const auto& d : shape->items) {
      uint64_t v = 0;
      if (!json::to_uint64(d, v) || v > static_cast<uint64_t>(INT64_MAX)) {
        fail(source, "shape has a non-integer or negative dimension", name);
      }
      p.view.shape.push_back(static_cast<int64_t>(v));
    }
    if (offsets->kind != json::Value::Kind::kArray || offsets->items.size() != 2 ||
        !json::to_uint64(offsets->items[0], p.begin) || !json::to_uint64(offsets->items[1], p.end)) {
      fail(source, "data_offsets must be two non-negative integers", name);
    }
    if (p.end < p.begin) fail(source, "data_offsets end before they begin", name);
    uint64_t expected = 0;
    if (!checked_nbytes(p.view.shape, dtype_size(*dt), expected) || expected != p.end - p.begin) {
      fail(source, "holds " + std::to_string(p.end - p.begin) + " bytes but shape x dtype needs " +
                       (expected ? std::to_string(expected) : std::string("an overflowing count")),
           name);
    }
    pending.push_back(std::move(p));
  }
  // The tensors must tile the byte buffer exactly: sorted by offset, no holes, no overlap, and
  // the last one ends where the file ends.
  std::stable_sort(pending.begin(), pending.end(), [](const Pending& a, const Pending& b) {
    return a.begin != b.begin ? a.begin < b.begin : a.end < b.end;
  });
  uint64_t at = 0;
  for (Pending& p : pending) {
    if (p.begin != at) {
      fail(source, p.begin > at ? "a gap in the byte buffer before this tensor"
                                : "this tensor overlaps the previous one",
           p.view.name);
    }
    if (p.end > buffer_size) fail(source, "data_offsets run past the end of the file", p.view.name);
    at = p.end;
    p.view.data = buffer + p.begin;
    p.view.nbytes = static_cast<size_t>(p.end - p.begin);
    file.tensors_.push_back(std::move(p.view));
  }
  if (at != buffer_size) {
    fail(source, std::to_string(buffer_size - at) + " trailing bytes after the last tensor");
  }
  return file;
}

const TensorView* File::find(const std::string& name) const {
  for (const TensorView& t : tensors_) {
    if (t.name == name) return &t;
  }
  return nullptr;
}

const TensorView& File::at(const std::string& name) const {
  const TensorView* t = find(name);
  if (!t) throw Error("safetensors file has no tensor \"" + name + "\"", ErrorContext{{}, {}, name, {}});
  return *t;
}

std::vector<uint8_t> serialize(const std::vector<TensorToWrite>& tensors,
                               const std::map<std::string, std::string>& metadata) {
  std::vector<const TensorToWrite*> order;
  std::set<std::string> names;
  for (const TensorToWrite& t : tensors) {
    if (t.name == "__metadata__") throw Error("a tensor cannot be named __metadata__");
    if (!names.insert(t.name).second) throw Error("duplicate tensor name \"" + t.name + "\"");
    uint64_t expected = 0;
    for (int64_t d : t.shape) {
      if (d < 0) throw Error("negative dimension in tensor \"" + t.name + "\"");
    }
    if (!checked_nbytes(t.shape, dtype_size(t.dtype), expected) || expected != t.data.size()) {
      throw Error("tensor \"" + t.name + "\" has " + std::to_string(t.data.size()) +
                  " bytes, its shape and dtype need " + std::to_string(expected));
    }
    order.push_back(&t);
  }
  std::sort(order.begin(), order.end(), [](const TensorToWrite* a, const TensorToWrite* b) {
    const size_t sa = dtype_size(a->dtype), sb = dtype_size(b->dtype);
    return sa != sb ? sa > sb : a->name < b->name;
  });
  // Built by appending: GCC 12 warns falsely (-Wrestrict) on "literal" + std::string chains.
  std::string header = "{";
  bool first = true;
  if (!metadata.empty()) {
    header += "\"__metadata__\":{";
    bool first_meta = true;
    for (const auto& [k, v] : metadata) {
      if (!first_meta) header += ',';
      header += json::quote(k);
      header += ':';
      header += json::quote(v);
      first_meta = false;
    }
    header += '}';
    first = false;
  }
  uint64_t offset = 0;
  for (const TensorToWrite* t : order) {
    if (!first) header += ',';
    header += json::quote(t->name);
    header += ":{\"dtype\":\"";
    header += dtype_name(t->dtype);
    header += "\",\"shape\":[";
    for (size_t i = 0; i < t->shape.size(); ++i) {
      if (i) header += ',';
      header += std::to_string(t->shape[i]);
    }
    header += "],\"data_offsets\":[";
    header += std::to_string(offset);
    header += ',';
    header += std::to_string(offset + t->data.size());
    header += "]}";
    offset += t->data.size();
    first = false;
  }
  header += "}";
  header.append((8 - header.size() % 8) % 8, ' ');
  std::vector<uint8_t> out(8 + header.size() + offset);
  const uint64_t n = header.size();
  for (int i = 0; i < 8; ++i) out[i] = static_cast<uint8_t>(n >> (8 * i));
  std::memcpy(out.data() + 8, header.data(), header.size());
  uint8_t* dst = out.data() + 8 + header.size();
  for (const TensorToWrite* t : order) {
    if (!t->data.empty()) std::memcpy(dst, t->data.data(), t->data.size());
    dst += t->data.size();
  }
  return out;
}

void write(const std::filesystem::path& path, const std::vector<TensorToWrite>& tensors,
           const std::map<std::string, std::string>& metadata) {
  const std::vector<uint8_t> bytes = serialize(tensors, metadata);
  write_file_atomic(path, std::span<const uint8_t>(bytes));
}

uint16_t float_to_bf16(float value) {
  uint32_t bits = std::bit_cast<uint32_t>(value);
  if ((bits & 0x7F800000u) == 0x7F800000u && (bits & 0x007FFFFFu)) {
    return static_cast<uint16_t>((bits >> 16) | 0x0040u);  // quiet NaN, sign kept
  }
  bits += 0x7FFFu + ((bits >> 16) & 1u);  // round to nearest, ties to even
  return static_cast<uint16_t>(bits >> 16);
}

float bf16_to_float(uint16_t value) {
  return std::bit_cast<float>(static_cast<uint32_t>(value) << 16);
}

}  // namespace histpol::safetensors
