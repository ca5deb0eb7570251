// add_salt, one_move and three_scoop: counting and stage identification (paper appendix).
#include <cmath>

#include "libcore/sim/task_util.hpp"

namespace histpol::sim::detail {
namespace {

// Add-Salt: grasp the salt bottle, pour once over the bowl, put it back, stop.
// D1 (start): grasp the bottle. D2 (after pouring once): stop. The salt is never drawn.
class AddSalt : public Task {
 public:
  std::string name() const override { return "add_salt"; }
  int num_decisions() const override { return 2; }

  void setup(World& w, Rng& rng) override {
    auto pts = sample_layout(rng, {0.09, 0.03, 0.04}, 0.40, 0.66, -0.28, 0.28, 0.06);
    bowl_ = w.add_object({"bowl", Kind::Bowl, {0.045, 0.085, 0.065, 0.006}, 0xEDEDED, kSpeckle, 101},
                         make_pose(pts[0]));
    bottle_ = w.add_object({"salt_bottle", Kind::Bottle, {0.024, 0.13, 0, 0}, 0x2E7D5B, kStripes, 102},
                           make_pose(pts[1], rot_z(rng.uniform(-M_PI, M_PI))));
    cup_ = w.add_object({"cup", Kind::Cup, {0.026, 0.036, 0.08, 0.004}, palette(rng.below(7)), kDots, 103},
                        make_pose(pts[2]));
    home_xy_ = pts[1];
  }

  std::optional<Phase> phase(int k, const World& w, Rng&) override {
    switch (k) {
      case 0:
        return Phase{1, {option("grasp salt bottle", true, {pick(bottle_)}),
                         option("grasp cup", false, {pick(cup_), place(cup_, w.pose(cup_).translation()), stop()}),
                         option("stop", false, {home(), stop()})}};
      case 1: return action_phase({pour(bottle_, bowl_), place(bottle_, home_xy_)});
      case 2:
        return Phase{2, {option("stop", true, {home(), stop()}),
                         option("pour again", false,
                                {pick(bottle_), pour(bottle_, bowl_), place(bottle_, home_xy_), stop()})}};
      default: return std::nullopt;
    }
  }

  void on_event(const Event& e, const World&) override {
    if (pending() == 1) {
      if (e.type == EventType::Grasp) decide(e.object == bottle_, e.object == bottle_ ? "grasp salt bottle" : "grasp other", e.frame);
      if (e.type == EventType::Stop) decide(false, "stop", e.frame);
      return;
    }
    if (e.type == EventType::Pour) ++pours_;
    if (e.type == EventType::Release && e.object == bottle_) released_after_pour_ = pours_ > 0;
    if (pending() == 2) {
      if (e.type == EventType::Pour && pours_ > 1) decide(false, "pour again", e.frame);
      if (e.type == EventType::Grasp && released_after_pour_) decide(false, "grasp again", e.frame);
      if (e.type == EventType::Stop && pours_ == 1) decide(true, "stop", e.frame);
      if (e.type == EventType::Stop && pours_ == 0) decide(false, "stop before pouring", e.frame);
    }
  }

  bool success(const World& w) const override {
    return stage() == 2 && w.object(bowl_).contents == 1 && !w.held_by_gripper(bottle_) &&
           tilt_of(w.pose(bottle_)) < 0.2;
  }
  std::vector<int> relevant_objects(const World&) const override { return {bowl_, bottle_}; }  // not the cup

 private:
  int bowl_ = -1, bottle_ = -1, cup_ = -1, pours_ = 0;
  bool released_after_pour_ = false;
  Vec3 home_xy_;
};

// One-Move: move exactly one cup into the large metal cup; a blue cup is inside from the start.
// D1 (start): grasp a cup on the table. D2 (after one cup is inside): stop.
class OneMove : public Task {
 public:
  std::string name() const override { return "one_move"; }
  int num_decisions() const override { return 2; }

  void setup(World& w, Rng& rng) override {
    const int n = 2 + rng.below(2);  // 2 or 3 cups on the table, so the count tells nothing
    std::vector<double> radii(n + 1, 0.04);
    radii[0] = 0.06;
    auto pts = sample_layout(rng, radii, 0.38, 0.66, -0.30, 0.30, 0.05);
    big_ = w.add_object({"metal_cup", Kind::BigCup, {0.05, 0.058, 0.12, 0.004}, 0xB8BCC4, kMetal, 201},
                        make_pose(pts[0]));
    const ObjectSpec cup{"cup_blue", Kind::Cup, {0.026, 0.036, 0.08, 0.004}, 0x2F62D0, kDots, 202};
    inner_ = w.add_object(cup, make_pose(pts[0] + Vec3(0, 0, 0.004)));
    w.set_parent(inner_, big_);
    const int first = rng.below(7);
    for (int i = 0; i < n; ++i) {
      ObjectSpec s = cup;
      s.name = "cup_" + std::to_string(i);
      s.color_rgb = palette(first + i);  // may be blue too: the inner cup's colour is no cue
      s.texture_seed = 203 + i;
      table_cups_.push_back(w.add_object(s, make_pose(pts[i + 1])));
    }
  }

  std::optional<Phase> phase(int k, const World& w, Rng& rng) override {
    const Vec3 target = w.pose(big_).translation();
    switch (k) {
      case 0: {
        chosen_ = table_cups_[rng.below(static_cast<int>(table_cups_.size()))];
        return Phase{1, {option("grasp a table cup", true, {pick(chosen_)}),
                         option("grasp the inner cup", false, {pick(inner_), place(inner_, target), stop()}),
                         option("stop", false, {home(), stop()})}};
      }
      case 1: return action_phase({place(chosen_, target)});
      case 2: {
        int other = table_cups_[0] == chosen_ ? table_cups_[1] : table_cups_[0];
        return Phase{2, {option("stop", true, {home(), stop()}),
                         option("move another cup", false, {pick(other), place(other, target), stop()})}};
      }
      default: return std::nullopt;
    }
  }

  void on_event(const Event& e, const World& w) override {
    if (pending() == 1) {
      if (e.type == EventType::Grasp) {
        const bool on_table = e.other != big_ && !(e.other >= 0 && w.is_ancestor(big_, e.other));
        decide(on_table && e.object != big_, on_table ? "grasp a table cup" : "grasp a cup in the metal cup", e.frame);
      }
      if (e.type == EventType::Stop) decide(false, "stop", e.frame);
      return;
    }
    if (e.type == EventType::Land && w.is_ancestor(big_, e.object)) placed_ = true;
    if (pending() == 2 && placed_) {
      if (e.type == EventType::Grasp) decide(false, "grasp another cup", e.frame);
      if (e.type == EventType::Stop) decide(true, "stop", e.frame);
    }
  }

  bool success(const World& w) const override {
    int inside = 0;
    for (int i = 0; i < w.num_objects(); ++i)
      if (w.object(i).spec.kind == Kind::Cup && w.is_ancestor(big_, i) && !w.held_by_gripper(i)) ++inside;
    return stage() == 2 && inside == 2;
  }

 private:
  int big_ = -1, inner_ = -1, chosen_ = -1;
  std::vector<int> table_cups_;
  bool placed_ = false;
};

// Three-Scoop: grasp the shovel, scoop candies and pour them into the bowl exactly three times,
// then put the shovel down. D1, D2 (after scoops 1, 2): scoop again. D3 (after scoop 3): put down.
class ThreeScoop : public Task {
 public:
  std::string name() const override { return "three_scoop"; }
  int num_decisions() const override { return 3; }

  void setup(World& w, Rng& rng) override {
    // Bin, shovel and bowl side by side along y; which side the bin is on varies. 0.17 m apart,
    // with jitter small enough that the shovel never overlaps the bowl, so that each scoop-and-pour
    // trip stays short (the recording budget in docs/benchmarks.md).
    std::vector<Vec3> pts;
    for (double y : {-0.17, 0.0, 0.17}) pts.push_back(Vec3(rng.uniform(0.44, 0.58), y + rng.uniform(-0.015, 0.015), 0));
    const bool flip = rng.below(2) == 1;
    bin_ = w.add_object({"candy_bin", Kind::CandyBin, {0.075, 0.06, 0.05, 0.006}, 0x3F63A8, kChecker, 301},
                        make_pose(flip ? pts[2] : pts[0]));
    bowl_ = w.add_object({"bowl", Kind::Bowl, {0.045, 0.085, 0.065, 0.006}, 0xEDEDED, kSpeckle, 302},
                         make_pose(flip ? pts[0] : pts[2]));
    shovel_home_ = pts[1] + Vec3(rng.uniform(-0.03, 0.03), 0, 0);
    // Handle points towards the camera (+x) so the top-down grasp is comfortable.
    shovel_ = w.add_object({"shovel", Kind::Shovel, {0.16, 0.08, 0.035, 0}, 0xC0C4CC, kMetal, 303},
                           make_pose(shovel_home_ - Vec3(0.05, 0, 0), rot_z(rng.uniform(-0.2, 0.2))));
  }

  std::optional<Phase> phase(int k, const World& w, Rng&) override {
    const Vec3 home_xy = shovel_home_ - Vec3(0.05, 0, 0);
    const auto again = [&](int d) {
      return Phase{d, {option("scoop again", true, {scoop(shovel_, bin_), dump(shovel_, bowl_)}),
                       option("put the shovel down", false, {place(shovel_, home_xy), stop()})}};
    };
    switch (k) {
      case 0: return action_phase({pick(shovel_), scoop(shovel_, bin_), dump(shovel_, bowl_)});
      case 1: return again(1);
      case 2: return again(2);
      case 3:
        return Phase{3, {option("put the shovel down", true, {place(shovel_, home_xy), home(), stop()}),
                         option("scoop again", false,
                                {scoop(shovel_, bin_), dump(shovel_, bowl_), place(shovel_, home_xy), stop()})}};
      default: return std::nullopt;
    }
  }

  void on_event(const Event& e, const World&) override {
    if (e.type == EventType::Dump) ++dumps_;
    const int d = pending();
    if (d == 0 || dumps_ < d) return;  // Dk becomes live after the k-th pour into the bowl
    const bool last = d == 3;
    if (e.type == EventType::Scoop) decide(!last, "scoop again", e.frame);
    if (e.type == EventType::Release && e.object == shovel_) decide(last, "put the shovel down", e.frame);
    if (e.type == EventType::Stop) decide(false, "stop holding the shovel", e.frame);
  }

  bool success(const World& w) const override {
    return stage() == 3 && w.object(bowl_).contents == 3 && !w.held_by_gripper(shovel_);
  }

 private:
  int bin_ = -1, bowl_ = -1, shovel_ = -1, dumps_ = 0;
  Vec3 shovel_home_;
};

}  // namespace

std::unique_ptr<Task> make_add_salt() { return std::make_unique<AddSalt>(); }
std::unique_ptr<Task> make_one_move() { return std::make_unique<OneMove>(); }
std::unique_ptr<Task> make_three_scoop() { return std::make_unique<ThreeScoop>(); }

}  // namespace histpol::sim::detail
