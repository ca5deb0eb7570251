// A small strict JSON parser for safetensors headers: rejects duplicate keys, invalid UTF-8,
// nesting deeper than a few levels and trailing garbage, and never recurses unboundedly, so
// hostile headers fail with a message instead of a crash.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace histpol::safetensors::json {

struct Value {
  enum class Kind { kNull, kBool, kNumber, kString, kArray, kObject };
  Kind kind = Kind::kNull;
  bool boolean = false;
  std::string text;  // kString: decoded UTF-8; kNumber: the literal as written
  std::vector<Value> items;      // kArray items; kObject member values
  std::vector<std::string> keys;  // kObject member keys, parallel to items, in file order
};

// Parses one JSON document; trailing whitespace is allowed (safetensors pads with spaces).
// Throws histpol::Error with the byte offset of the problem.
Value parse(std::string_view text, int max_depth = 8);

// A non-negative integer literal that fits in uint64 (no sign, fraction or exponent).
bool to_uint64(const Value& v, uint64_t& out);

// Serialises a string with the escapes JSON requires.
std::string quote(std::string_view s);

}  // namespace histpol::safetensors::json
