// swap_easy and swap_hard: spatial memorisation and stage identification (paper appendix).
#include <cmath>

#include "libcore/sim/task_util.hpp"

namespace histpol::sim::detail {
namespace {

constexpr double kSideOffset = 0.14;  // how far "aside" is from the coaster, along y

// Swap-Easy: toy A on a coaster, toy B to its left or right. Move A to the other side, then put
// B on the coaster. D1 grasp A; D2 place A aside (the side opposite B); D3 grasp B; D4 place B on
// the coaster; D5 stop.
class SwapEasy : public Task {
 public:
  std::string name() const override { return "swap_easy"; }
  int num_decisions() const override { return 5; }

  void setup(World& w, Rng& rng) override {
    center_ = Vec3(rng.uniform(0.44, 0.60), rng.uniform(-0.10, 0.10), 0);
    side_b_ = rng.below(2) ? 1.0 : -1.0;
    coaster_ = w.add_object(coaster_spec("coaster", palette(rng.below(7)), 401), make_pose(center_));
    const int style_a = rng.below(3), style_b = (style_a + 1 + rng.below(2)) % 3;
    const int color_a = rng.below(7);
    a_ = w.add_object(toy_spec("toy_a", style_a, palette(color_a), 402),
                      make_pose(center_ + Vec3(0, 0, 0.008), rot_z(rng.uniform(-0.5, 0.5))));
    w.set_parent(a_, coaster_);
    b_home_ = center_ + Vec3(rng.uniform(-0.03, 0.03), side_b_ * kSideOffset, 0);
    b_ = w.add_object(toy_spec("toy_b", style_b, palette(color_a + 2 + rng.below(4)), 403),
                      make_pose(b_home_, rot_z(rng.uniform(-0.5, 0.5))));
  }

  std::optional<Phase> phase(int k, const World& w, Rng&) override {
    const Vec3 aside = center_ + Vec3(0, -side_b_ * kSideOffset, 0);
    switch (k) {
      case 0: return Phase{1, {option("grasp the toy on the coaster", true, {pick(a_)}),
                               option("stop", false, {home(), stop()})}};
      case 1: return Phase{2, {option("place it aside", true, {place(a_, aside)}),
                               option("put it back on the coaster", false, {place(a_, center_), stop()})}};
      case 2: return Phase{3, {option("grasp the second toy", true, {pick(b_)}),
                               option("grasp the first toy again", false, {pick(a_), place(a_, aside), stop()})}};
      case 3: return Phase{4, {option("place it on the coaster", true, {place(b_, center_)}),
                               option("place it aside", false, {place(b_, b_home_), stop()})}};
      case 4: return Phase{5, {option("stop", true, {home(), stop()}),
                               option("grasp the toy on the coaster again", false,
                                      {pick(b_), place(b_, center_), stop()})}};
      default: return std::nullopt;
    }
  }

  void on_event(const Event& e, const World& w) override {
    const int d = pending();
    if (d == 1 || d == 3) {
      const int want = d == 1 ? a_ : b_;
      if (e.type == EventType::Grasp) decide(e.object == want, "grasp " + w.object(e.object).spec.name, e.frame);
      if (e.type == EventType::Stop) decide(false, "stop", e.frame);
    } else if (d == 2 || d == 4) {
      const int held = d == 2 ? a_ : b_;
      if (e.type == EventType::Land && e.object == held) {
        const Vec3 p = w.pose(held).translation();
        const double lateral = p.y() - center_.y();
        const bool on_coaster = e.other == coaster_;
        const bool aside = e.other == -1 && lateral * side_b_ < 0 && std::abs(lateral) > 0.07;
        decide(d == 2 ? aside : on_coaster,
               on_coaster ? "place on the coaster" : (aside ? "place aside" : "place elsewhere"), e.frame);
      }
      if (e.type == EventType::Stop) decide(false, "stop holding a toy", e.frame);
    } else if (d == 5) {
      if (e.type == EventType::Grasp) decide(false, "grasp again", e.frame);
      if (e.type == EventType::Stop) decide(true, "stop", e.frame);
    }
  }

  bool success(const World& w) const override {
    return stage() == 5 && w.support_of(b_) == coaster_ && !w.held_by_gripper(a_);
  }

 private:
  int coaster_ = -1, a_ = -1, b_ = -1;
  Vec3 center_, b_home_;
  double side_b_ = 1.0;
};

// Swap-Hard: three coasters, two toys. Toy A to the top-left corner of the table, toy B to A's
// original coaster, then A to B's original coaster. D1 grasp a toy; D2 corner; D3 grasp B;
// D4 B on A's coaster; D5 grasp A; D6 A on B's coaster; D7 stop.
class SwapHard : public Task {
 public:
  std::string name() const override { return "swap_hard"; }
  int num_decisions() const override { return 7; }

  // Top-left of the table as the global camera sees it: far from the camera (small x), on the
  // image's left (-y).
  static Vec3 corner() { return Vec3(0.30, -0.30, 0); }

  void setup(World& w, Rng& rng) override {
    auto pts = sample_layout(rng, {0.05, 0.05, 0.05}, 0.42, 0.66, -0.16, 0.30, 0.04);
    for (int i = 0; i < 3; ++i)
      coasters_.push_back(w.add_object(coaster_spec("coaster_" + std::to_string(i), palette(rng.below(7)), 501 + i),
                                       make_pose(pts[i])));
    const int empty = rng.below(3);
    const int style0 = rng.below(3), color0 = rng.below(7);
    int n = 0;
    for (int i = 0; i < 3; ++i) {
      if (i == empty) continue;
      const int t = w.add_object(toy_spec("toy_" + std::to_string(n), (style0 + n) % 3, palette(color0 + 3 * n), 510 + n),
                                 make_pose(pts[i] + Vec3(0, 0, 0.008), rot_z(rng.uniform(-0.5, 0.5))));
      w.set_parent(t, coasters_[i]);
      toys_.push_back(t);
      toy_start_coasters_.push_back(coasters_[i]);
      ++n;
    }
    empty_ = coasters_[empty];
  }

  std::optional<Phase> phase(int k, const World& w, Rng&) override {
    if (k == 0) {
      // The expert always moves the toy nearer the corner first, as one consistent operator
      // would. A coin here made the first reach bimodal: a policy that regresses one chunk (ACT's
      // L1) then reaches between the toys, and nothing in the first frame says which one the
      // demonstration took. The judge below still accepts either toy.
      const auto to_corner = [&](int toy) { return (w.pose(toy).translation() - corner()).head<2>().norm(); };
      a_ = to_corner(toys_[0]) <= to_corner(toys_[1]) ? toys_[0] : toys_[1];
      b_ = a_ == toys_[0] ? toys_[1] : toys_[0];
      a0_ = w.support_of(a_);
      b0_ = w.support_of(b_);
    }
    const auto at = [&](int coaster) -> Vec3 { return w.pose(coaster).translation(); };
    switch (k) {
      case 0: return Phase{1, {option("grasp a toy on a coaster", true, {pick(a_)}),
                               option("stop", false, {home(), stop()})}};
      case 1: return Phase{2, {option("place it in the corner", true, {place(a_, corner())}),
                               option("put it back on a coaster", false, {place(a_, at(a0_)), stop()})}};
      case 2: return Phase{3, {option("grasp the second toy", true, {pick(b_)}),
                               option("grasp the first toy again", false, {pick(a_), place(a_, corner()), stop()})}};
      case 3: return Phase{4, {option("place it on the first toy's coaster", true, {place(b_, at(a0_))}),
                               option("place it on the empty coaster", false, {place(b_, at(empty_)), stop()})}};
      case 4: return Phase{5, {option("grasp the first toy", true, {pick(a_)}),
                               option("grasp the second toy again", false, {pick(b_), place(b_, at(a0_)), stop()})}};
      case 5: return Phase{6, {option("place it on the second toy's coaster", true, {place(a_, at(b0_))}),
                               option("place it on the other coaster", false, {place(a_, at(empty_)), stop()})}};
      case 6: return Phase{7, {option("stop", true, {home(), stop()}),
                               option("grasp a toy again", false, {pick(a_), place(a_, at(b0_)), stop()})}};
      default: return std::nullopt;
    }
  }

  void on_event(const Event& e, const World& w) override {
    const int d = pending();
    if (d == 0) return;
    if (d == 1) {
      if (e.type == EventType::Grasp) {
        const bool ok = w.object(e.object).spec.kind == Kind::Toy;
        if (ok) {  // whichever toy is taken first becomes A
          ja_ = e.object;
          jb_ = e.object == toys_[0] ? toys_[1] : toys_[0];
          // Their coasters at the start: a toy can slip off its coaster before it is taken
          // (World::slip_probability), and the coaster the task means is still the one it sat on.
          ja0_ = start_coaster(ja_);
          jb0_ = start_coaster(jb_);
        }
        decide(ok, "grasp " + w.object(e.object).spec.name, e.frame);
      }
      if (e.type == EventType::Stop) decide(false, "stop", e.frame);
      return;
    }
    if (d == 3 || d == 5) {
      const int want = d == 3 ? jb_ : ja_;
      if (e.type == EventType::Grasp) decide(e.object == want, "grasp " + w.object(e.object).spec.name, e.frame);
      if (e.type == EventType::Stop) decide(false, "stop", e.frame);
    } else if (d == 2 || d == 4 || d == 6) {
      const int held = d == 4 ? jb_ : ja_;
      if (e.type == EventType::Land && e.object == held) {
        bool ok = false;
        if (d == 2) ok = e.other == -1 && (w.pose(held).translation() - corner()).head<2>().norm() < 0.09;
        if (d == 4) ok = e.other == ja0_;
        if (d == 6) ok = e.other == jb0_;
        decide(ok, e.other >= 0 ? "place on " + w.object(e.other).spec.name : "place on the table", e.frame);
      }
      if (e.type == EventType::Stop) decide(false, "stop holding a toy", e.frame);
    } else if (d == 7) {
      if (e.type == EventType::Grasp) decide(false, "grasp again", e.frame);
      if (e.type == EventType::Stop) decide(true, "stop", e.frame);
    }
  }

  bool success(const World& w) const override {
    return stage() == 7 && w.support_of(jb_) == ja0_ && w.support_of(ja_) == jb0_;
  }

 private:
  int start_coaster(int toy) const { return toy == toys_[0] ? toy_start_coasters_[0] : toy_start_coasters_[1]; }

  std::vector<int> coasters_, toys_, toy_start_coasters_;
  int empty_ = -1;
  int a_ = -1, b_ = -1, a0_ = -1, b0_ = -1;      // the expert's plan
  int ja_ = -1, jb_ = -1, ja0_ = -1, jb0_ = -1;  // the judge's view (whatever the robot did)
};

}  // namespace

std::unique_ptr<Task> make_swap_easy() { return std::make_unique<SwapEasy>(); }
std::unique_ptr<Task> make_swap_hard() { return std::make_unique<SwapHard>(); }

}  // namespace histpol::sim::detail
