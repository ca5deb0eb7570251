// An exported bundle (policy/bundle.hpp) as the deploy runtime's ChunkPolicy: the bundle's
// manifest becomes the PolicySpec (observation, camera, tracker, normalisation, safety box) and
// predict() runs the network on one collated sample.
#pragma once

#include <filesystem>
#include <memory>

#include "libcore/runtime/chunk_policy.hpp"

namespace histpol::runtime {

// `lag_fill`, when not empty, replaces the bundle's track.lag_fill ("truncate" or "hold"): the
// weights do not change, only how the frames a lagging tracker has not delivered are presented.
// `act_latent`, when not empty, replaces a CVAE bundle's act_latent_inference ("zero" or
// "sample"); "sample" draws the latent from the trial's seed (reset), once per trial.
std::unique_ptr<ChunkPolicy> load_bundle_policy(const std::filesystem::path& bundle_dir, const std::string& lag_fill = "",
                                                const std::string& act_latent = "");

}  // namespace histpol::runtime
