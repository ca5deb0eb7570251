// Safe pickle reading and numpy-compatible pickle writing.
//
// The reader is a stack machine over the opcodes numpy needs to pickle dicts, lists and tuples of
// strings, numbers and ndarrays (protocols 2-5). The only globals it accepts are numpy's array,
// dtype and scalar reconstructors and `_codecs.encode`; each is interpreted by histpol, never
// looked up or called. Anything else is refused with an error naming the opcode or global and
// its byte offset.
#pragma once

#include <filesystem>
#include <span>
#include <string>

#include "formats/pickle/pickle_value.hpp"

namespace histpol::pickle {

// Decodes one pickle stream. `where` names the source in errors.
Value::Ptr loads(std::span<const uint8_t> bytes, const std::string& where);

// Reads an .npy file written by np.save(obj, allow_pickle=True) and returns the pickled object
// (the 0-d object array is unwrapped, as `np.load(...).item()` would). A plain numeric .npy is
// returned as an ndarray value, so callers accept both.
Value::Ptr load_npy(const std::filesystem::path& path);

// Encodes `value` as pickle protocol 3, with ndarrays in numpy's own reduce form.
std::vector<uint8_t> dumps(const Value& value);

// Writes `value` the way np.save(path, value, allow_pickle=True) does: a 0-d object array.
void save_npy(const std::filesystem::path& path, const Value& value);

}  // namespace histpol::pickle
