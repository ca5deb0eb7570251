// The loss-curve PNG saved with every run: training loss (raw and smoothed) and validation
// loss against steps, on a log scale.
#pragma once

#include <filesystem>
#include <string>

#include "trainers/src/checkpoint.hpp"

namespace histpol::trainers {

void write_loss_curve(const std::filesystem::path& png, const LossLog& log, const std::string& title);

}  // namespace histpol::trainers
