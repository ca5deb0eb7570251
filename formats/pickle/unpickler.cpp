// The safe unpickler: a whitelist of opcodes and globals, with bounds checks on every read.
#include <cstring>

#include "formats/pickle/pickle.hpp"
#include "libcore/base/atomic_file.hpp"
#include "libcore/base/error.hpp"

namespace histpol::pickle {
namespace {

using Ptr = Value::Ptr;
using Type = Value::Type;

constexpr size_t kMaxStack = 1 << 20;

bool is_numpy_module(const std::string& m) {
  return m == "numpy.core.multiarray" || m == "numpy._core.multiarray" || m == "numpy.core.numeric" ||
         m == "numpy._core.numeric";
}

// Globals the reader understands, by their canonical names.
std::string canonical_global(const std::string& module, const std::string& name) {
  if (is_numpy_module(module) && (name == "_reconstruct" || name == "scalar" || name == "_frombuffer"))
    return "numpy." + name;
  if (module == "numpy" && (name == "ndarray" || name == "dtype")) return "numpy." + name;
  if (module == "_codecs" && name == "encode") return "_codecs.encode";
  if ((module == "collections" && name == "OrderedDict")) return "collections.OrderedDict";
  return "";
}

class Unpickler {
 public:
  Unpickler(std::span<const uint8_t> bytes, std::string where) : b_(bytes), where_(std::move(where)) {}

  Ptr run() {
    while (true) {
      const size_t at = pos_;
      const uint8_t op = u8();
      op_offset_ = at;
      switch (op) {
        case 0x80: u8(); break;                     // PROTO
        case 0x95: take(8); break;                  // FRAME: length is advisory
        case '.': return finish();                  // STOP
        case '(': marks_.push_back(stack_.size()); break;  // MARK
        case '}': push(Value::dict()); break;
        case ']': push(Value::list()); break;
        case ')': push(Value::tuple()); break;
        case 't': push(Value::tuple(pop_mark())); break;
        case 0x85: tuple_n(1); break;
        case 0x86: tuple_n(2); break;
        case 0x87: tuple_n(3); break;
        case 'N': push(Value::none()); break;
        case 0x88: push(Value::of_bool(true)); break;
        case 0x89: push(Value::of_bool(false)); break;
        case 'K': push(Value::of_int(u8())); break;                       // BININT1
        case 'M': push(Value::of_int(le<uint16_t>())); break;             // BININT2
        case 'J': push(Value::of_int(static_cast<int32_t>(le<uint32_t>()))); break;  // BININT
        case 0x8a: push(long_n(u8())); break;                             // LONG1
        case 0x8b: push(long_n(checked_len(le<uint32_t>()))); break;      // LONG4
        case 'G': push(Value::of_float(binfloat())); break;               // BINFLOAT
        case 0x8c: push(Value::of_string(str(u8()))); break;              // SHORT_BINUNICODE
        case 'X': push(Value::of_string(str(le<uint32_t>()))); break;     // BINUNICODE
        case 0x8d: push(Value::of_string(str(le<uint64_t>()))); break;    // BINUNICODE8
        case 'U': push(Value::of_bytes(str(u8()))); break;                // SHORT_BINSTRING
        case 'T': push(Value::of_bytes(str(le<uint32_t>()))); break;      // BINSTRING
        case 'C': push(Value::of_bytes(str(u8()))); break;                // SHORT_BINBYTES
        case 'B': push(Value::of_bytes(str(le<uint32_t>()))); break;      // BINBYTES
        case 0x8e: push(Value::of_bytes(str(le<uint64_t>()))); break;     // BINBYTES8
        case 0x96: push(Value::of_bytes(str(le<uint64_t>()))); break;     // BYTEARRAY8
        case 'a': append(pop()); break;                                    // APPEND
        case 'e': for (auto& item : pop_mark()) append(item); break;      // APPENDS
        case 's': { Ptr v = pop(); Ptr k = pop(); setitem(k, v); break; } // SETITEM
        case 'u': {                                                        // SETITEMS
          auto items = pop_mark();
          if (items.size() % 2) fail("SETITEMS with an odd number of items");
          for (size_t i = 0; i < items.size(); i += 2) setitem(items[i], items[i + 1]);
          break;
        }
        case 'q': memo_put(u8()); break;                                   // BINPUT
        case 'r': memo_put(le<uint32_t>()); break;                         // LONG_BINPUT
        case 0x94: memo_put(memo_next_); break;                            // MEMOIZE
        case 'h': memo_get(u8()); break;                                   // BINGET
        case 'j': memo_get(le<uint32_t>()); break;                         // LONG_BINGET
        case 'c': {                                                        // GLOBAL
          const std::string module = line(), name = line();
          push(global(module, name));
          break;
        }
        case 0x93: {                                                       // STACK_GLOBAL
          Ptr name = pop(), module = pop();
          if (module->type != Type::kString || name->type != Type::kString) fail("STACK_GLOBAL needs two strings");
          push(global(module->text, name->text));
          break;
        }
        case 'R': { Ptr args = pop(); Ptr callable = pop(); push(reduce(*callable, *args)); break; }
        case 'b': { Ptr state = pop(); build(*top(), *state); break; }     // BUILD
        case '0': pop(); break;                                            // POP
        case '2': push(top()); break;                                      // DUP
        case '1': pop_mark(); break;                                       // POP_MARK
        default: {
          char buf[64];
          std::snprintf(buf, sizeof buf, "unsupported pickle opcode 0x%02x", op);
          fail(buf, "histpol reads only numpy-style pickles of dicts, lists, tuples, numbers, strings and arrays");
        }
      }
    }
  }

 private:
  [[noreturn]] void fail(const std::string& what, const std::string& hint = "") const {
    throw Error(what + " at byte " + std::to_string(op_offset_), ErrorContext{where_, {}, {}, hint});
  }
  const uint8_t* take(size_t n) {
    if (n > b_.size() - pos_) fail("pickle truncated", "the file was cut short; re-export it");
    const uint8_t* p = b_.data() + pos_;
    pos_ += n;
    return p;
  }
  uint8_t u8() { return *take(1); }
  template <typename T>
  T le() {
    T v;
    std::memcpy(&v, take(sizeof(T)), sizeof(T));
    return v;
  }
  size_t checked_len(uint64_t n) {
    if (n > b_.size() - pos_) fail("pickle truncated (length " + std::to_string(n) + " past the end)");
    return static_cast<size_t>(n);
  }
  std::string str(uint64_t n) {
    const size_t len = checked_len(n);
    return std::string(reinterpret_cast<const char*>(take(len)), len);
  }
  std::string line() {
    std::string out;
    while (true) {
      const char c = static_cast<char>(u8());
      if (c == '\n') return out;
      if (out.size() > 256) fail("GLOBAL name too long");
      out.push_back(c);
    }
  }
  double binfloat() {
    const uint8_t* p = take(8);
    uint64_t bits = 0;
    for (int i = 0; i < 8; ++i) bits = (bits << 8) | p[i];  // big-endian
    double d;
    std::memcpy(&d, &bits, 8);
    return d;
  }
  Ptr long_n(size_t n) {
    const uint8_t* p = take(n);
    if (n > 8) fail("integer wider than 64 bits");
    uint64_t v = 0;
    for (size_t i = 0; i < n; ++i) v |= static_cast<uint64_t>(p[i]) << (8 * i);
    if (n > 0 && n < 8 && (p[n - 1] & 0x80)) v |= ~uint64_t{0} << (8 * n);  // sign-extend
    return Value::of_int(static_cast<int64_t>(v));
  }

  void push(Ptr v) {
    if (stack_.size() >= kMaxStack) fail("pickle stack too deep");
    stack_.push_back(std::move(v));
  }
  Ptr pop() {
    if (stack_.size() <= (marks_.empty() ? 0 : marks_.back())) fail("pickle stack underflow");
    Ptr v = std::move(stack_.back());
    stack_.pop_back();
    return v;
  }
  Ptr top() {
    if (stack_.empty()) fail("pickle stack underflow");
    return stack_.back();
  }
  std::vector<Ptr> pop_mark() {
    if (marks_.empty()) fail("pickle MARK missing");
    const size_t m = marks_.back();
    marks_.pop_back();
    std::vector<Ptr> items(stack_.begin() + static_cast<std::ptrdiff_t>(m), stack_.end());
    stack_.resize(m);
    return items;
  }
  void tuple_n(size_t n) {
    std::vector<Ptr> items(n);
    for (size_t i = n; i-- > 0;) items[i] = pop();
    push(Value::tuple(std::move(items)));
  }
  void append(const Ptr& item) {
    Ptr list = top();
    if (list->type != Type::kList) fail("APPEND to a " + list->type_name());
    list->items.push_back(item);
  }
  void setitem(const Ptr& key, const Ptr& value) {
    Ptr dict = top();
    if (dict->type != Type::kDict) fail("SETITEM on a " + dict->type_name());
    if (key->type != Type::kString && key->type != Type::kBytes && key->type != Type::kInt)
      fail("dict key of type " + key->type_name() + " is not supported");
    dict->set(key, value);
  }
  void memo_put(uint64_t index) {
    if (index > 1u << 24) fail("memo index too large");
    if (memo_.size() <= index) memo_.resize(index + 1);
    memo_[index] = top();
    memo_next_ = std::max<uint64_t>(memo_next_, index + 1);
  }
  void memo_get(uint64_t index) {
    if (index >= memo_.size() || !memo_[index]) fail("memo index " + std::to_string(index) + " not set");
    push(memo_[index]);
  }

  Ptr global(const std::string& module, const std::string& name) {
    const std::string canonical = canonical_global(module, name);
    if (canonical.empty())
      fail("refusing pickle global '" + module + "." + name + "'",
           "histpol never executes pickled code; only numpy arrays, dicts, lists and numbers are allowed");
    auto v = std::make_shared<Value>();
    v->type = Type::kGlobal;
    v->text = canonical;
    return v;
  }

  npy::DType dtype_from(const Value& v) {
    if (v.type != Type::kDType) fail("expected a numpy dtype, found " + v.type_name());
    return v.dtype;
  }

  Ptr reduce(const Value& callable, const Value& args) {
    if (callable.type != Type::kGlobal) fail("REDUCE on a non-callable " + callable.type_name());
    if (args.type != Type::kTuple) fail("REDUCE arguments are not a tuple");
    const auto& a = args.items;
    const std::string& f = callable.text;
    if (f == "numpy._reconstruct") {  // _reconstruct(ndarray, (0,), b'b'): an empty array to BUILD
      auto v = Value::of_array(NdArray{});
      return v;
    }
    if (f == "numpy.dtype") {
      if (a.empty() || a[0]->type != Type::kString) fail("numpy.dtype expects a type string");
      const std::string& s = a[0]->text;
      auto v = std::make_shared<Value>();
      v->type = Type::kDType;
      try {
        v->dtype = npy::DType::parse(s == "O8" || s == "O4" ? "|O" : "<" + s);
      } catch (const Error& e) {
        fail("unsupported numpy dtype '" + s + "' in pickle");
      }
      return v;
    }
    if (f == "numpy.scalar") {  // scalar(dtype, bytes)
      if (a.size() != 2 || a[1]->type != Type::kBytes) fail("numpy scalar expects (dtype, bytes)");
      const npy::DType d = dtype_from(*a[0]);
      if (static_cast<int>(a[1]->text.size()) != d.itemsize) fail("numpy scalar has the wrong byte count");
      const auto* p = reinterpret_cast<const uint8_t*>(a[1]->text.data());
      const double x = npy::element_to_double(p, d);
      if (d.kind == npy::Kind::kFloat) return Value::of_float(x);
      if (d.kind == npy::Kind::kBool) return Value::of_bool(x != 0);
      if (d.kind == npy::Kind::kInt && d.itemsize == 8) {
        int64_t i;
        std::memcpy(&i, p, 8);
        return Value::of_int(i);
      }
      return Value::of_int(static_cast<int64_t>(x));
    }
    if (f == "numpy._frombuffer") {  // _frombuffer(buffer, dtype, shape, order)
      if (a.size() != 4 || a[0]->type != Type::kBytes || a[2]->type != Type::kTuple) fail("malformed _frombuffer");
      NdArray arr;
      arr.dtype = dtype_from(*a[1]);
      for (const auto& d : a[2]->items) arr.shape.push_back(d->as_int(where_));
      arr.fortran_order = a[3]->type == Type::kString && a[3]->text == "F";
      arr.data.assign(a[0]->text.begin(), a[0]->text.end());
      check_array_bytes(arr);
      return Value::of_array(std::move(arr));
    }
    if (f == "_codecs.encode") {  // protocol 2 bytes: encode(str, 'latin1')
      if (a.size() != 2 || a[0]->type != Type::kString) fail("malformed _codecs.encode");
      return Value::of_bytes(latin1(a[0]->text));
    }
    if (f == "collections.OrderedDict") return Value::dict();
    fail("cannot call " + f);
  }

  std::string latin1(const std::string& utf8) {
    std::string out;
    for (size_t i = 0; i < utf8.size(); ++i) {
      const auto c = static_cast<unsigned char>(utf8[i]);
      if (c < 0x80) {
        out.push_back(static_cast<char>(c));
      } else if ((c & 0xe0) == 0xc0 && i + 1 < utf8.size()) {
        out.push_back(static_cast<char>(((c & 0x1f) << 6) | (static_cast<unsigned char>(utf8[++i]) & 0x3f)));
      } else {
        fail("latin1 payload has a code point above U+00FF");
      }
    }
    return out;
  }

  void check_array_bytes(const NdArray& arr) {
    for (int64_t d : arr.shape)
      if (d < 0) fail("negative array dimension");
    const size_t need = static_cast<size_t>(arr.element_count()) * arr.dtype.itemsize;
    if (arr.data.size() != need)
      fail("array data has " + std::to_string(arr.data.size()) + " bytes, shape needs " + std::to_string(need));
  }

  void build(Value& target, const Value& state) {
    if (target.type == Type::kDType) {
      // dtype state: (version, byteorder, subdescr, names, fields, elsize, alignment, flags)
      if (state.type == Type::kTuple && state.items.size() >= 2 && state.items[1]->type == Type::kString) {
        if (state.items.size() >= 4 && state.items[3]->type != Type::kNone)
          fail("structured dtypes are not supported");
        const std::string& order = state.items[1]->text;
        if (order == ">") target.dtype.big_endian = true;
        if (order == "<") target.dtype.big_endian = false;
      }
      return;
    }
    if (target.type == Type::kArray) {
      // ndarray state: ([version,] shape, dtype, is_fortran, rawdata)
      if (state.type != Type::kTuple || state.items.size() < 4) fail("malformed ndarray state");
      const size_t o = state.items.size() == 5 ? 1 : 0;
      NdArray& arr = *target.array;
      for (const auto& d : state.items[o]->items) arr.shape.push_back(d->as_int(where_));
      arr.dtype = dtype_from(*state.items[o + 1]);
      arr.fortran_order = state.items[o + 2]->type == Type::kBool && state.items[o + 2]->boolean;
      const Value& raw = *state.items[o + 3];
      if (arr.dtype.kind == npy::Kind::kObject) {
        if (raw.type != Type::kList) fail("object ndarray state holds " + raw.type_name());
        arr.objects = raw.items;
        if (static_cast<int64_t>(arr.objects.size()) != arr.element_count()) fail("object ndarray size mismatch");
        return;
      }
      if (raw.type != Type::kBytes) fail("ndarray data is " + raw.type_name() + ", expected bytes");
      arr.data.assign(raw.text.begin(), raw.text.end());
      check_array_bytes(arr);
      return;
    }
    if (target.type == Type::kDict && state.type == Type::kDict) {
      for (const auto& [k, v] : state.entries) target.set(k, v);
      return;
    }
    fail("BUILD on a " + target.type_name() + " is not supported");
  }

  Ptr finish() {
    if (stack_.size() != 1 || !marks_.empty()) fail("pickle ended with a malformed stack");
    return stack_.back();
  }

  std::span<const uint8_t> b_;
  std::string where_;
  size_t pos_ = 0;
  size_t op_offset_ = 0;
  std::vector<Ptr> stack_;
  std::vector<size_t> marks_;
  std::vector<Ptr> memo_;
  uint64_t memo_next_ = 0;
};

}  // namespace

Value::Ptr loads(std::span<const uint8_t> bytes, const std::string& where) {
  return Unpickler(bytes, where).run();
}

Value::Ptr load_npy(const std::filesystem::path& path) {
  const std::string raw = read_file(path);
  const std::span bytes(reinterpret_cast<const uint8_t*>(raw.data()), raw.size());
  const npy::Header header = npy::parse_header(bytes, path.string());
  if (header.dtype.kind != npy::Kind::kObject) {
    npy::Array a = npy::decode(bytes, path.string());
    NdArray arr{a.header.dtype, a.header.shape, a.header.fortran_order, std::move(a.data), {}};
    return Value::of_array(std::move(arr));
  }
  Value::Ptr v = loads(bytes.subspan(header.data_offset), path.string());
  // np.save(dict) stores a 0-d object array; .item() unwraps it.
  if (v->type == Value::Type::kArray && v->array->element_count() == 1 && v->array->objects.size() == 1)
    return v->array->objects[0];
  return v;
}

}  // namespace histpol::pickle
