// Task base: the decision log, the registry of the seven tasks, and layout helpers.
#include "libcore/sim/task.hpp"

#include <cmath>

#include "libcore/base/error.hpp"
#include "libcore/sim/task_util.hpp"

namespace histpol::sim {

namespace {
uint64_t mix64(uint64_t z) {
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  return z ^ (z >> 31);
}
}  // namespace

Rng::Rng(uint64_t seed) : state_(mix64(mix64(seed + 0x632BE59BD9B4E019ULL))) {}

uint64_t Rng::next() {  // splitmix64
  uint64_t z = (state_ += 0x9E3779B97F4A7C15ULL);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  return z ^ (z >> 31);
}

double Rng::uniform(double lo, double hi) {
  return lo + (hi - lo) * static_cast<double>(next() >> 11) * (1.0 / 9007199254740992.0);
}

int Rng::below(int n) { return static_cast<int>(next() % static_cast<uint64_t>(n)); }

double Rng::normal(double sigma) {  // Box-Muller
  const double u1 = std::max(uniform(), 1e-12), u2 = uniform();
  return sigma * std::sqrt(-2.0 * std::log(u1)) * std::cos(2 * M_PI * u2);
}

void Task::decide(bool correct, const std::string& choice, int frame) {
  const int k = pending();
  if (k == 0) return;
  log_.push_back({k, choice, correct, frame});
  if (correct) ++stage_;
  else failed_ = true;
}

std::vector<int> Task::relevant_objects(const World& world) const {
  std::vector<int> all(static_cast<size_t>(world.num_objects()));
  for (int i = 0; i < world.num_objects(); ++i) all[static_cast<size_t>(i)] = i;
  return all;
}

const std::vector<std::string>& task_names() {
  static const std::vector<std::string> names = {"add_salt",  "one_move",   "three_scoop", "swap_easy",
                                                 "swap_hard", "guess_easy", "guess_hard"};
  return names;
}

std::unique_ptr<Task> make_task(const std::string& name) {
  using namespace detail;
  if (name == "add_salt") return make_add_salt();
  if (name == "one_move") return make_one_move();
  if (name == "three_scoop") return make_three_scoop();
  if (name == "swap_easy") return make_swap_easy();
  if (name == "swap_hard") return make_swap_hard();
  if (name == "guess_easy") return make_guess(false);
  if (name == "guess_hard") return make_guess(true);
  std::string known;
  for (const auto& n : task_names()) known += (known.empty() ? "" : ", ") + n;
  throw Error("unknown task '" + name + "'", ErrorContext{{}, {}, "task", "one of: " + known});
}

namespace detail {

std::vector<Vec3> sample_layout(Rng& rng, const std::vector<double>& radii, double x0, double x1,
                                double y0, double y1, double gap) {
  for (int attempt = 0; attempt < 2000; ++attempt) {
    std::vector<Vec3> pts;
    bool ok = true;
    for (size_t i = 0; i < radii.size() && ok; ++i) {
      Vec3 p(rng.uniform(x0, x1), rng.uniform(y0, y1), 0.0);
      for (size_t j = 0; j < pts.size(); ++j)
        if ((p - pts[j]).norm() < radii[i] + radii[j] + gap) ok = false;
      pts.push_back(p);
    }
    if (ok) return pts;
  }
  throw Error("cannot place the layout's objects without overlap", ErrorContext{{}, {}, "layout", {}});
}

uint32_t palette(int i) {
  static const uint32_t colors[] = {0xD03A2F, 0x2F62D0, 0xF2C12E, 0x3FA34D, 0x8E44AD, 0xF07F22, 0x1ABC9C};
  return colors[((i % 7) + 7) % 7];
}

ObjectSpec coaster_spec(const std::string& name, uint32_t color, uint32_t seed) {
  return {name, Kind::Coaster, {0.048, 0.008, 0, 0}, color, kChecker, seed};
}

ObjectSpec toy_spec(const std::string& name, int style, uint32_t color, uint32_t seed) {
  const double size = style == 0 ? 0.05 : 0.045;
  return {name, Kind::Toy, {static_cast<double>(style), size, 0, 0}, color,
          style == 1 ? kDots : kSpeckle, seed};
}

}  // namespace detail
}  // namespace histpol::sim
