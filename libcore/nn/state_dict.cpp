// Conversions between parameters and safetensors entries.
#include "libcore/nn/state_dict.hpp"

#include <bit>
#include <cmath>
#include <cstring>
#include <set>

namespace histpol::nn {
namespace {

float half_to_float(uint16_t h) {
  const uint32_t sign = (h >> 15) & 1u, exp = (h >> 10) & 0x1Fu, mant = h & 0x3FFu;
  float v;
  if (exp == 0) {
    v = std::ldexp(static_cast<float>(mant), -24);  // subnormal
  } else if (exp == 31) {
    v = mant ? std::numeric_limits<float>::quiet_NaN() : std::numeric_limits<float>::infinity();
  } else {
    v = std::ldexp(static_cast<float>(mant | 0x400u), static_cast<int>(exp) - 25);
  }
  return sign ? -v : v;
}

}  // namespace

Tensor tensor_from_safetensors(const safetensors::TensorView& view, DType dtype) {
  using safetensors::Dtype;
  Shape shape(view.shape.begin(), view.shape.end());
  const int64_t n = view.numel();
  std::vector<double> values(static_cast<size_t>(n));
  for (int64_t i = 0; i < n; ++i) {
    const uint8_t* p = view.data + i * safetensors::dtype_size(view.dtype);
    switch (view.dtype) {
      case Dtype::kF32: {
        float f;
        std::memcpy(&f, p, 4);
        values[i] = f;
        break;
      }
      case Dtype::kF64: std::memcpy(&values[i], p, 8); break;
      case Dtype::kBF16: {
        uint16_t h;
        std::memcpy(&h, p, 2);
        values[i] = safetensors::bf16_to_float(h);
        break;
      }
      case Dtype::kF16: {
        uint16_t h;
        std::memcpy(&h, p, 2);
        values[i] = half_to_float(h);
        break;
      }
      default:
        throw Error("tensor \"" + view.name + "\" has dtype " + safetensors::dtype_name(view.dtype) +
                        ", expected a float dtype",
                    ErrorContext{{}, {}, view.name, {}});
    }
  }
  return Tensor::from_values(std::move(shape), values, dtype);
}

void save_safetensors(Module& module, const std::filesystem::path& path,
                      const std::map<std::string, std::string>& metadata,
                      safetensors::Dtype dtype) {
  using safetensors::Dtype;
  if (dtype != Dtype::kF32 && dtype != Dtype::kF64 && dtype != Dtype::kBF16) {
    throw Error("save_safetensors: dtype must be F32, F64 or BF16");
  }
  std::vector<std::vector<uint8_t>> storage;
  std::vector<safetensors::TensorToWrite> entries;
  for (auto& [name, var] : module.named_parameters()) {
    const Tensor& t = var->data();
    std::vector<uint8_t> bytes(static_cast<size_t>(t.numel()) * safetensors::dtype_size(dtype));
    for (int64_t i = 0; i < t.numel(); ++i) {
      const double v = t.at(i);
      if (dtype == Dtype::kF32) {
        const float f = static_cast<float>(v);
        std::memcpy(bytes.data() + 4 * i, &f, 4);
      } else if (dtype == Dtype::kF64) {
        std::memcpy(bytes.data() + 8 * i, &v, 8);
      } else {
        const uint16_t h = safetensors::float_to_bf16(static_cast<float>(v));
        std::memcpy(bytes.data() + 2 * i, &h, 2);
      }
    }
    storage.push_back(std::move(bytes));
    entries.push_back({name, dtype, std::vector<int64_t>(t.shape().begin(), t.shape().end()),
                       std::span<const uint8_t>(storage.back())});
  }
  safetensors::write(path, entries, metadata);
}

LoadSummary load_safetensors(Module& module, const std::filesystem::path& path, bool strict) {
  return load_safetensors(module, safetensors::File::read(path), path.string(), strict);
}

LoadSummary load_safetensors(Module& module, const safetensors::File& file, const std::string& source, bool strict) {
  LoadSummary summary;
  std::set<std::string> used;
  for (auto& [name, var] : module.named_parameters()) {
    const safetensors::TensorView* view = file.find(name);
    if (!view) {
      summary.missing.push_back(name);
      continue;
    }
    used.insert(name);
    const Shape file_shape(view->shape.begin(), view->shape.end());
    if (file_shape != var->shape()) {
      throw Error("parameter " + name + " is " + ag::shape_str(var->shape()) + " but the file has " +
                      ag::shape_str(file_shape),
                  ErrorContext{source, {}, name, "was the model built with other sizes?"});
    }
    var->data().copy_from(tensor_from_safetensors(*view, var->dtype()));
    summary.loaded++;
  }
  for (const auto& t : file.tensors()) {
    if (!used.count(t.name)) summary.unexpected.push_back(t.name);
  }
  if (strict && (!summary.missing.empty() || !summary.unexpected.empty())) {
    const std::string first = !summary.missing.empty() ? "missing " + summary.missing[0]
                                                        : "unexpected " + summary.unexpected[0];
    throw Error("state dict mismatch: " + std::to_string(summary.missing.size()) + " missing, " +
                    std::to_string(summary.unexpected.size()) + " unexpected (" + first + ")",
                ErrorContext{source, {}, {}, "pass strict=false to load a subset"});
  }
  return summary;
}

}  // namespace histpol::nn
