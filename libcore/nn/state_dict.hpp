// Saving and loading a module's parameters as safetensors under their PyTorch names, so
// `safetensors.torch.load_file(path)` gives a state_dict that torch's own module loads.
#pragma once

#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "formats/safetensors/safetensors.hpp"
#include "libcore/nn/module.hpp"

namespace histpol::nn {

// dtype: F32 (default), F64 or BF16 (for compact export).
void save_safetensors(Module& module, const std::filesystem::path& path,
                      const std::map<std::string, std::string>& metadata = {},
                      safetensors::Dtype dtype = safetensors::Dtype::kF32);

struct LoadSummary {
  int loaded = 0;
  std::vector<std::string> missing;     // parameters with no tensor in the file
  std::vector<std::string> unexpected;  // tensors matching no parameter
};

// Copies tensors into parameters of the same name, converting F32/F64/F16/BF16 to the
// parameter's dtype. A shape mismatch always throws; with strict, so does any missing or
// unexpected name (as torch's load_state_dict(strict=True)).
LoadSummary load_safetensors(Module& module, const std::filesystem::path& path, bool strict = true);
// The same from a file already read and validated (`source` names it in errors).
LoadSummary load_safetensors(Module& module, const safetensors::File& file, const std::string& source, bool strict = true);

// A float tensor from a safetensors entry (F32, F64, F16 or BF16), converted to `dtype`.
Tensor tensor_from_safetensors(const safetensors::TensorView& view, DType dtype = DType::kF32);

}  // namespace histpol::nn
