// Exporting a run that has not finished: the weights of its newest checkpoint (the EMA for the
// diffusion policies, as a finished run exports), bundled like a finished run's. A researcher
// can then deploy or evaluate a long run at 10k steps while it trains on towards 40k.
#pragma once

#include "libcore/policy/bundle.hpp"

namespace histpol::trainers {

struct CheckpointExport {
  policy::ExportSummary summary;
  int64_t step = 0;  // the checkpoint's completed steps
};

// options.run must hold a checkpoint; options.weights is ignored (the checkpoint's are used).
CheckpointExport export_checkpoint(const policy::ExportOptions& options);

}  // namespace histpol::trainers
