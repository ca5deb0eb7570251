// Training checkpoints: everything a resumed run needs to continue bit-identically, in one
// safetensors file written atomically (temporary + rename), so a kill never leaves a torn one.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "libcore/nn/flat_parameters.hpp"

namespace histpol::trainers {

struct LossLog {
  std::vector<float> train;                      // one per completed step
  std::vector<std::pair<int64_t, float>> val;    // (step, loss)
};

struct CheckpointState {
  int64_t step = 0;              // completed steps
  int64_t adam_steps = 0;
  int64_t ema_updates = 0;
  std::string config;            // the resolved config JSON the run was started with
  LossLog log;
};

// Writes parameters (as "model.<name>"), AdamW moments, the EMA shadow (if defined) and the log.
void write_checkpoint(const std::filesystem::path& path, nn::FlatParameters& params, const ag::Tensor& exp_avg,
                      const ag::Tensor& exp_avg_sq, const ag::Tensor* ema_shadow, const CheckpointState& state);

// Restores into existing buffers of the same sizes. A checkpoint made with another config than
// `expected_config` (the resolved config of the resuming run) is refused before anything is read.
CheckpointState read_checkpoint(const std::filesystem::path& path, const std::string& expected_config, nn::FlatParameters& params,
                                ag::Tensor& exp_avg, ag::Tensor& exp_avg_sq, ag::Tensor* ema_shadow);

// The weights a finished run would save, taken from a checkpoint instead: the EMA shadow where
// the run keeps one (the diffusion policies), the parameters otherwise, in the architecture of
// the config the checkpoint was made with. Written atomically to `out` in the run's
// model.safetensors format, so `histpol export --checkpoint` can bundle a run mid-training.
// Returns the checkpoint's step.
int64_t write_checkpoint_weights(const std::filesystem::path& checkpoint, const std::filesystem::path& out);

}  // namespace histpol::trainers
