// Element types a Tensor can hold, and the dispatch that lets one kernel body serve float32
// (training) and float64 (gradient checks).
#pragma once

#include <cstddef>
#include <cstdint>
#include <string_view>

#include "libcore/base/error.hpp"

namespace histpol::ag {

enum class DType : uint8_t { kF32, kF64, kI64, kU8 };

constexpr size_t dtype_size(DType t) {
  switch (t) {
    case DType::kF32: return 4;
    case DType::kF64: return 8;
    case DType::kI64: return 8;
    case DType::kU8: return 1;
  }
  return 0;
}

constexpr std::string_view dtype_name(DType t) {
  switch (t) {
    case DType::kF32: return "float32";
    case DType::kF64: return "float64";
    case DType::kI64: return "int64";
    case DType::kU8: return "uint8";
  }
  return "?";
}

template <class T> constexpr DType dtype_of();
template <> constexpr DType dtype_of<float>() { return DType::kF32; }
template <> constexpr DType dtype_of<double>() { return DType::kF64; }
template <> constexpr DType dtype_of<int64_t>() { return DType::kI64; }
template <> constexpr DType dtype_of<uint8_t>() { return DType::kU8; }

// Calls f.template operator()<T>() with T = float or double. Every differentiable kernel is a
// template lambda over T, so the float64 gradient check exercises the exact float32 code path.
template <class F>
decltype(auto) dispatch_float(DType t, F&& f) {
  if (t == DType::kF32) return f.template operator()<float>();
  if (t == DType::kF64) return f.template operator()<double>();
  throw Error("expected a floating-point tensor, got " + std::string(dtype_name(t)));
}

}  // namespace histpol::ag
