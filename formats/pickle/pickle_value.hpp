// The values a numpy pickle can hold: None, bools, ints, floats, strings, bytes, lists, tuples,
// dicts and ndarrays. Containers have reference semantics, as in Python (the pickle memo
// shares them).
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "formats/npy/npy.hpp"

namespace histpol::pickle {

struct NdArray {
  npy::DType dtype;
  std::vector<int64_t> shape;
  bool fortran_order = false;
  std::vector<uint8_t> data;                     // numeric arrays: raw bytes as stored
  std::vector<std::shared_ptr<struct Value>> objects;  // object arrays: the elements

  int64_t element_count() const;
  // Converts a numeric array (any dtype, byte order, memory order) to C-order doubles.
  std::vector<double> to_doubles() const;
};

struct Value {
  using Ptr = std::shared_ptr<Value>;
  enum class Type { kNone, kBool, kInt, kFloat, kString, kBytes, kList, kTuple, kDict, kArray,
                    kDType, kGlobal };

  Type type = Type::kNone;
  bool boolean = false;
  int64_t integer = 0;
  double real = 0;
  std::string text;                            // string, bytes, or "module.name" for kGlobal
  std::vector<Ptr> items;                      // list, tuple
  std::vector<std::pair<Ptr, Ptr>> entries;    // dict, in insertion order
  std::shared_ptr<NdArray> array;              // kArray
  npy::DType dtype;                            // kDType

  static Ptr none();
  static Ptr of_bool(bool v);
  static Ptr of_int(int64_t v);
  static Ptr of_float(double v);
  static Ptr of_string(std::string v);
  static Ptr of_bytes(std::string v);
  static Ptr list(std::vector<Ptr> items = {});
  static Ptr tuple(std::vector<Ptr> items = {});
  static Ptr dict();
  static Ptr of_array(NdArray array);
  // A float64 C-order array with the given shape.
  static Ptr of_doubles(const std::vector<int64_t>& shape, const std::vector<double>& values);

  std::string type_name() const;
  bool is_number() const { return type == Type::kBool || type == Type::kInt || type == Type::kFloat; }

  // Accessors throw histpol::Error naming `where` and the expected type.
  double as_double(const std::string& where = "") const;
  int64_t as_int(const std::string& where = "") const;
  const std::string& as_string(const std::string& where = "") const;
  // Numbers as a flat list: an ndarray, a list/tuple of numbers (nested ok), or a scalar.
  std::vector<double> as_doubles(const std::string& where = "") const;

  // Dict lookup by string key or integer key; find returns nullptr when absent.
  const Value* find(const std::string& key) const;
  const Value* find(int64_t key) const;
  const Value& at(const std::string& key, const std::string& where = "") const;
  void set(Ptr key, Ptr value);
};

}  // namespace histpol::pickle
