// An exported bundle (policy/bundle.hpp) as the deploy runtime's ChunkPolicy: the bundle's
// manifest becomes the PolicySpec (observation, camera, tracker, normalisation, safety box) and
// predict() runs the network on one collated sample.
#pragma once

#include <filesystem>
#include <memory>

#include "libcore/runtime/chunk_policy.hpp"

namespace histpol::runtime {

std::unique_ptr<ChunkPolicy> load_bundle_policy(const std::filesystem::path& bundle_dir);

}  // namespace histpol::runtime
