// Value constructors, typed accessors and ndarray conversion.
#include "formats/pickle/pickle_value.hpp"

#include <cstring>

#include "libcore/base/error.hpp"

namespace histpol::pickle {
namespace {
Value::Ptr make(Value::Type t) {
  auto v = std::make_shared<Value>();
  v->type = t;
  return v;
}
[[noreturn]] void wrong_type(const Value& v, const std::string& expected, const std::string& where) {
  throw Error("expected " + expected + ", found " + v.type_name(), ErrorContext{where, {}, {}, {}});
}
}  // namespace

int64_t NdArray::element_count() const {
  int64_t n = 1;
  for (int64_t d : shape) n *= d;
  return n;
}

std::vector<double> NdArray::to_doubles() const {
  npy::Array a;
  a.header.dtype = dtype;
  a.header.shape = shape;
  a.header.fortran_order = fortran_order;
  a.data = data;
  return a.values<double>();
}

Value::Ptr Value::none() { return make(Type::kNone); }
Value::Ptr Value::of_bool(bool b) { auto v = make(Type::kBool); v->boolean = b; return v; }
Value::Ptr Value::of_int(int64_t i) { auto v = make(Type::kInt); v->integer = i; return v; }
Value::Ptr Value::of_float(double f) { auto v = make(Type::kFloat); v->real = f; return v; }
Value::Ptr Value::of_string(std::string s) { auto v = make(Type::kString); v->text = std::move(s); return v; }
Value::Ptr Value::of_bytes(std::string s) { auto v = make(Type::kBytes); v->text = std::move(s); return v; }
Value::Ptr Value::list(std::vector<Ptr> items) { auto v = make(Type::kList); v->items = std::move(items); return v; }
Value::Ptr Value::tuple(std::vector<Ptr> items) { auto v = make(Type::kTuple); v->items = std::move(items); return v; }
Value::Ptr Value::dict() { return make(Type::kDict); }
Value::Ptr Value::of_array(NdArray array) {
  auto v = make(Type::kArray);
  v->array = std::make_shared<NdArray>(std::move(array));
  return v;
}

Value::Ptr Value::of_doubles(const std::vector<int64_t>& shape, const std::vector<double>& values) {
  NdArray a;
  a.dtype = npy::dtype_of<double>();
  a.shape = shape;
  a.data.resize(values.size() * sizeof(double));
  std::memcpy(a.data.data(), values.data(), a.data.size());
  return of_array(std::move(a));
}

std::string Value::type_name() const {
  switch (type) {
    case Type::kNone: return "None";
    case Type::kBool: return "bool";
    case Type::kInt: return "int";
    case Type::kFloat: return "float";
    case Type::kString: return "str";
    case Type::kBytes: return "bytes";
    case Type::kList: return "list";
    case Type::kTuple: return "tuple";
    case Type::kDict: return "dict";
    case Type::kArray: return "ndarray";
    case Type::kDType: return "dtype";
    case Type::kGlobal: return "global " + text;
  }
  return "?";
}

double Value::as_double(const std::string& where) const {
  if (type == Type::kFloat) return real;
  if (type == Type::kInt) return static_cast<double>(integer);
  if (type == Type::kBool) return boolean;
  if (type == Type::kArray && array->element_count() == 1 && array->objects.empty()) return array->to_doubles()[0];
  wrong_type(*this, "a number", where);
}

int64_t Value::as_int(const std::string& where) const {
  if (type == Type::kInt) return integer;
  if (type == Type::kBool) return boolean;
  if (type == Type::kFloat && real == static_cast<double>(static_cast<int64_t>(real))) return static_cast<int64_t>(real);
  if (type == Type::kString) {
    try {
      size_t used = 0;
      const int64_t v = std::stoll(text, &used);
      if (used == text.size()) return v;
    } catch (...) {
    }
  }
  wrong_type(*this, "an integer", where);
}

const std::string& Value::as_string(const std::string& where) const {
  if (type == Type::kString || type == Type::kBytes) return text;
  wrong_type(*this, "a string", where);
}

std::vector<double> Value::as_doubles(const std::string& where) const {
  if (is_number()) return {as_double(where)};
  if (type == Type::kArray) {
    if (!array->objects.empty() || array->dtype.kind == npy::Kind::kObject) {
      std::vector<double> out;
      for (const auto& o : array->objects) {
        auto part = o->as_doubles(where);
        out.insert(out.end(), part.begin(), part.end());
      }
      return out;
    }
    return array->to_doubles();
  }
  if (type == Type::kList || type == Type::kTuple) {
    std::vector<double> out;
    for (const auto& item : items) {
      auto part = item->as_doubles(where);
      out.insert(out.end(), part.begin(), part.end());
    }
    return out;
  }
  wrong_type(*this, "numbers", where);
}

const Value* Value::find(const std::string& key) const {
  for (const auto& [k, v] : entries)
    if ((k->type == Type::kString || k->type == Type::kBytes) && k->text == key) return v.get();
  return nullptr;
}

const Value* Value::find(int64_t key) const {
  for (const auto& [k, v] : entries)
    if (k->type == Type::kInt && k->integer == key) return v.get();
  return nullptr;
}

const Value& Value::at(const std::string& key, const std::string& where) const {
  if (type != Type::kDict) wrong_type(*this, "a dict", where);
  if (const Value* v = find(key)) return *v;
  std::string keys;
  for (const auto& [k, v] : entries) {
    if (keys.size() > 200) { keys += ", ..."; break; }
    keys += (keys.empty() ? "" : ", ") + (k->type == Type::kInt ? std::to_string(k->integer) : k->text);
  }
  throw Error("missing key '" + key + "' (keys: " + keys + ")", ErrorContext{where, {}, key, {}});
}

void Value::set(Ptr key, Ptr value) {
  for (auto& [k, v] : entries) {
    const bool same = k->type == key->type &&
                      ((k->type == Type::kInt && k->integer == key->integer) ||
                       ((k->type == Type::kString || k->type == Type::kBytes) && k->text == key->text));
    if (same) {
      v = std::move(value);
      return;
    }
  }
  entries.emplace_back(std::move(key), std::move(value));
}

}  // namespace histpol::pickle
