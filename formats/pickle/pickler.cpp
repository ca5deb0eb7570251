// Pickle protocol 3 writer, emitting ndarrays the way numpy reduces them
// (numpy.core.multiarray._reconstruct + BUILD with (1, shape, dtype, is_fortran, data)).
#include <cstring>

#include "formats/pickle/pickle.hpp"
#include "libcore/base/atomic_file.hpp"
#include "libcore/base/error.hpp"

namespace histpol::pickle {
namespace {

using Type = Value::Type;

class Pickler {
 public:
  std::vector<uint8_t> run(const Value& v) {
    op(0x80);
    op(3);
    value(v);
    op('.');
    return std::move(out_);
  }

 private:
  void op(uint8_t c) { out_.push_back(c); }
  void raw(const void* p, size_t n) {
    const auto* b = static_cast<const uint8_t*>(p);
    out_.insert(out_.end(), b, b + n);
  }
  void u32(uint32_t v) { raw(&v, 4); }
  void text(const std::string& s) {
    op('X');
    u32(static_cast<uint32_t>(s.size()));
    raw(s.data(), s.size());
  }
  void bytes(const void* p, size_t n) {
    if (n < 256) {
      op('C');
      op(static_cast<uint8_t>(n));
    } else {
      op('B');
      u32(static_cast<uint32_t>(n));
    }
    raw(p, n);
  }
  void integer(int64_t v) {
    if (v >= 0 && v < 256) {
      op('K');
      op(static_cast<uint8_t>(v));
    } else if (v >= 0 && v < 65536) {
      op('M');
      const uint16_t s = static_cast<uint16_t>(v);
      raw(&s, 2);
    } else if (v >= INT32_MIN && v <= INT32_MAX) {
      op('J');
      const int32_t s = static_cast<int32_t>(v);
      raw(&s, 4);
    } else {
      op(0x8a);  // LONG1, little-endian two's complement
      op(8);
      raw(&v, 8);
    }
  }
  void real(double d) {
    op('G');
    uint64_t bits;
    std::memcpy(&bits, &d, 8);
    for (int i = 7; i >= 0; --i) op(static_cast<uint8_t>(bits >> (8 * i)));
  }
  void global(const char* module, const char* name) {
    op('c');
    raw(module, std::strlen(module));
    op('\n');
    raw(name, std::strlen(name));
    op('\n');
  }
  void dtype(const npy::DType& d) {
    global("numpy", "dtype");
    const std::string descr = d.kind == npy::Kind::kObject ? "O8" : d.descr().substr(1);
    text(descr);
    op(0x89);  // False
    op(0x88);  // True
    op(0x87);  // TUPLE3
    op('R');
    // state: (3, byteorder, None, None, None, -1, -1, flags)
    op('(');
    integer(3);
    text(d.kind == npy::Kind::kObject || d.itemsize == 1 ? "|" : (d.big_endian ? ">" : "<"));
    op('N');
    op('N');
    op('N');
    integer(-1);
    integer(-1);
    integer(d.kind == npy::Kind::kObject ? 63 : 0);
    op('t');
    op('b');
  }
  void array(const NdArray& a) {
    global("numpy.core.multiarray", "_reconstruct");
    global("numpy", "ndarray");
    integer(0);
    op(0x85);  // TUPLE1: (0,)
    bytes("b", 1);
    op(0x87);
    op('R');
    op('(');
    integer(1);
    op('(');
    for (int64_t d : a.shape) integer(d);
    op('t');
    dtype(a.dtype);
    op(a.fortran_order ? 0x88 : 0x89);
    if (a.dtype.kind == npy::Kind::kObject) {
      op(']');
      op('(');
      for (const auto& o : a.objects) value(*o);
      op('e');
    } else {
      bytes(a.data.data(), a.data.size());
    }
    op('t');
    op('b');
  }
  void value(const Value& v) {
    switch (v.type) {
      case Type::kNone: op('N'); break;
      case Type::kBool: op(v.boolean ? 0x88 : 0x89); break;
      case Type::kInt: integer(v.integer); break;
      case Type::kFloat: real(v.real); break;
      case Type::kString: text(v.text); break;
      case Type::kBytes: bytes(v.text.data(), v.text.size()); break;
      case Type::kList:
        op(']');
        if (!v.items.empty()) {
          op('(');
          for (const auto& item : v.items) value(*item);
          op('e');
        }
        break;
      case Type::kTuple:
        op('(');
        for (const auto& item : v.items) value(*item);
        op('t');
        break;
      case Type::kDict:
        op('}');
        if (!v.entries.empty()) {
          op('(');
          for (const auto& [k, val] : v.entries) {
            value(*k);
            value(*val);
          }
          op('u');
        }
        break;
      case Type::kArray: array(*v.array); break;
      case Type::kDType: dtype(v.dtype); break;
      case Type::kGlobal: throw Error("cannot pickle a bare global");
    }
  }

  std::vector<uint8_t> out_;
};

}  // namespace

std::vector<uint8_t> dumps(const Value& value) { return Pickler().run(value); }

void save_npy(const std::filesystem::path& path, const Value& value) {
  NdArray wrapper;
  wrapper.dtype = npy::DType{npy::Kind::kObject, 8, false};
  wrapper.objects.push_back(std::make_shared<Value>(value));
  Value outer;
  outer.type = Value::Type::kArray;
  outer.array = std::make_shared<NdArray>(std::move(wrapper));
  std::vector<uint8_t> file = npy::encode_header(outer.array->dtype, {});
  const std::vector<uint8_t> body = dumps(outer);
  file.insert(file.end(), body.begin(), body.end());
  write_file_atomic(path, std::span<const uint8_t>(file));
}

}  // namespace histpol::pickle
