// Internal helpers shared by the task definitions (not a public header).
#pragma once

#include <memory>

#include "libcore/sim/task.hpp"

namespace histpol::sim::detail {

inline Skill pick(int i) { return {Skill::Type::Pick, i, -1, Vec3::Zero()}; }
inline Skill place(int i, const Vec3& xy) { return {Skill::Type::Place, i, -1, xy}; }
inline Skill pour(int bottle, int target) { return {Skill::Type::Pour, bottle, target, Vec3::Zero()}; }
inline Skill scoop(int shovel, int bin) { return {Skill::Type::Scoop, shovel, bin, Vec3::Zero()}; }
inline Skill dump(int shovel, int bowl) { return {Skill::Type::Dump, shovel, bowl, Vec3::Zero()}; }
inline Skill home() { return {Skill::Type::Home, -1, -1, Vec3::Zero()}; }
inline Skill stop() { return {Skill::Type::Stop, -1, -1, Vec3::Zero()}; }
inline Option option(std::string label, bool correct, std::vector<Skill> skills) {
  return {std::move(label), correct, std::move(skills)};
}
inline Phase action_phase(std::vector<Skill> skills) { return {0, {option("act", true, std::move(skills))}}; }

// Rejection-samples non-overlapping xy positions (z = 0) with the given footprint radii inside
// [x0, x1] x [y0, y1], keeping `gap` metres between footprints.
std::vector<Vec3> sample_layout(Rng& rng, const std::vector<double>& radii, double x0, double x1,
                                double y0, double y1, double gap);

// Distinct, well-separated colours for toys, cups and coasters.
uint32_t palette(int i);

ObjectSpec coaster_spec(const std::string& name, uint32_t color, uint32_t seed);
ObjectSpec toy_spec(const std::string& name, int style, uint32_t color, uint32_t seed);

std::unique_ptr<Task> make_add_salt();
std::unique_ptr<Task> make_one_move();
std::unique_ptr<Task> make_three_scoop();
std::unique_ptr<Task> make_swap_easy();
std::unique_ptr<Task> make_swap_hard();
std::unique_ptr<Task> make_guess(bool shuffle);

}  // namespace histpol::sim::detail
