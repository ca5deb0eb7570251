// guess_easy and guess_hard: pre-loaded memory and continuous memory (paper appendix, Sec. IV-C).
// A simulated human hand opens one of two identical boxes, puts the toy in and closes it
// (guess_hard: then shuffles the boxes). The robot must open the box that holds the toy (D1).
#include <cmath>

#include "libcore/sim/motion.hpp"
#include "libcore/sim/task_util.hpp"

namespace histpol::sim::detail {
namespace {

const Vec3 kHandParked(0.62, 0.80, 0.40);

// Expands hand keyframes into per-frame commands with minimum-jerk motion between them.
class HandScript {
 public:
  HandScript(const Pose& start, double hz) : pose_(start), hz_(hz) {}

  void move(const Vec3& p, double seconds, int grab = -1, bool release = false) {
    const Pose target = make_pose(p, pose_.linear());
    const int n = std::max(1, static_cast<int>(std::lround(seconds * hz_)));
    for (int i = 1; i <= n; ++i) {
      HandCommand c;
      c.pose = interpolate(pose_, target, min_jerk(static_cast<double>(i) / n));
      c.visible = true;
      if (i == n) c.grab = grab, c.release = release;
      cmds_.push_back(c);
    }
    pose_ = target;
  }
  void hold(double seconds) {
    for (int i = 0; i < std::lround(seconds * hz_); ++i) cmds_.push_back({pose_, true, -1, false});
  }
  void hide() { cmds_.push_back({pose_, false, -1, false}); }
  std::vector<HandCommand> take() { return std::move(cmds_); }

 private:
  Pose pose_;
  double hz_;
  std::vector<HandCommand> cmds_;
};

class Guess : public Task {
 public:
  explicit Guess(bool shuffle) : shuffle_(shuffle) {}
  std::string name() const override { return shuffle_ ? "guess_hard" : "guess_easy"; }
  int num_decisions() const override { return 1; }

  void setup(World& w, Rng& rng) override {
    const double x0 = rng.uniform(0.46, 0.56), yc = rng.uniform(-0.05, 0.05), gap = rng.uniform(0.20, 0.26);
    // Identical specs (same texture seed): the boxes cannot be told apart by looks.
    const ObjectSpec box{"box", Kind::LidBox, {0.06, 0.075, 0.007, 0}, 0x9C6B3E, kStripes, 601};
    const ObjectSpec lid{"lid", Kind::Lid, {0.064, 0.01, 0.014, 0.025}, 0x9C6B3E, kStripes, 602};
    for (int i = 0; i < 2; ++i) {
      const Vec3 p(x0 + rng.uniform(-0.02, 0.02), yc + (i == 0 ? -0.5 : 0.5) * gap, 0);
      ObjectSpec b = box, l = lid;
      b.name = i == 0 ? "box_0" : "box_1";
      l.name = i == 0 ? "lid_0" : "lid_1";
      boxes_[i] = w.add_object(b, make_pose(p));
      lids_[i] = w.add_object(l, make_pose(p + Vec3(0, 0, 0.075)));
      w.set_parent(lids_[i], boxes_[i]);
    }
    toy_ = w.add_object(toy_spec("toy", rng.below(3), palette(rng.below(7)), 603),
                        make_pose(Vec3(x0 + 0.15, yc + rng.uniform(-0.06, 0.06), 0), rot_z(rng.uniform(-1, 1))));
    chosen_ = rng.below(2);
  }

  std::vector<HandCommand> preload_script(const World& w, Rng& rng, double hz) override {
    HandScript s(make_pose(kHandParked, rot_z(rng.uniform(-0.2, 0.2))), hz);
    const double v = rng.uniform(0.55, 0.8);  // this person's pace (seconds scale)
    const Vec3 up(0, 0, 0.10);
    const Vec3 box = w.pose(boxes_[chosen_]).translation();
    const Vec3 lid_top = box + Vec3(0, 0, 0.075 + 0.035);
    const Vec3 lid_aside = box + Vec3(-0.15, 0, 0);
    s.hold(0.5);
    s.move(lid_top + up, 1.6 * v);
    s.move(lid_top, 0.6 * v, lids_[chosen_]);               // take the lid off
    s.move(lid_aside + Vec3(0, 0, 0.035) + up, 1.0 * v);
    s.move(lid_aside + Vec3(0, 0, 0.037), 0.6 * v, -1, true);
    const Vec3 toy = w.pose(toy_).translation() + Vec3(0, 0, w.object(toy_).shape.height);
    s.move(toy + up, 1.2 * v);
    s.move(toy, 0.5 * v, toy_);                              // pick the toy
    s.move(box + Vec3(0, 0, 0.075 + w.object(toy_).shape.height + 0.03) + up, 1.2 * v);
    s.move(box + Vec3(0, 0, 0.075 + w.object(toy_).shape.height + 0.03), 0.5 * v, -1, true);
    s.hold(0.4);                                             // it drops in
    s.move(lid_aside + Vec3(0, 0, 0.035) + up, 1.0 * v);
    s.move(lid_aside + Vec3(0, 0, 0.035), 0.5 * v, lids_[chosen_]);
    s.move(lid_top + up, 1.0 * v);
    s.move(lid_top + Vec3(0, 0, 0.003), 0.6 * v, -1, true);  // close the box
    s.hold(0.3);
    if (shuffle_) {
      Vec3 pos[2] = {w.pose(boxes_[0]).translation(), w.pose(boxes_[1]).translation()};
      const int swaps = 1 + rng.below(2);
      const Vec3 top(0, 0, 0.075 + 0.035), lift(0, 0, 0.03);
      for (int k = 0; k < swaps; ++k) {
        // Box at slot `first` goes to a spot in front, the other box takes its slot, then the
        // first box takes the other's slot. The toy and lid ride along in their box.
        const int first = rng.below(2);
        const Vec3 p_first = pos[first], p_other = pos[1 - first];
        const Vec3 spare = 0.5 * (p_first + p_other) + Vec3(0.16, 0, 0);
        const int b_first = box_at(w, p_first), b_other = box_at(w, p_other);
        s.move(p_first + top + up, 1.0 * v);
        s.move(p_first + top, 0.4 * v, boxes_[b_first]);
        s.move(spare + top + lift, 1.0 * v);
        s.move(spare + top + Vec3(0, 0, 0.002), 0.3 * v, -1, true);
        s.move(p_other + top + up, 1.0 * v);
        s.move(p_other + top, 0.4 * v, boxes_[b_other]);
        s.move(p_first + top + lift, 1.0 * v);
        s.move(p_first + top + Vec3(0, 0, 0.002), 0.3 * v, -1, true);
        s.move(spare + top + up, 0.8 * v);
        s.move(spare + top, 0.4 * v, boxes_[b_first]);
        s.move(p_other + top + lift, 1.0 * v);
        s.move(p_other + top + Vec3(0, 0, 0.002), 0.3 * v, -1, true);
        slot_of_[b_first] = slot_index(pos, p_other);
        slot_of_[b_other] = slot_index(pos, p_first);
      }
    }
    s.move(kHandParked, 1.4 * v);
    s.hide();
    return s.take();
  }

  std::optional<Phase> phase(int k, const World& w, Rng&) override {
    if (k > 0) return std::nullopt;
    const int full = w.is_ancestor(boxes_[0], toy_) ? 0 : 1;
    const auto open = [&](int i) {
      const Vec3 b = w.pose(boxes_[i]).translation();
      return std::vector<Skill>{pick(lids_[i]), place(lids_[i], b + Vec3(-0.15, 0, 0))};
    };
    std::vector<Skill> good = open(full), bad = open(1 - full);
    good.push_back(home());
    good.push_back(stop());
    bad.push_back(stop());
    return Phase{1, {option("open the box with the toy", true, good),
                     option("open the empty box", false, bad)}};
  }

  void on_event(const Event& e, const World& w) override {
    if (pending() != 1) return;
    if (e.type == EventType::Grasp && (e.object == lids_[0] || e.object == lids_[1])) {
      const bool ok = e.other >= 0 && w.is_ancestor(e.other, toy_);
      decide(ok, ok ? "open the box with the toy" : "open the empty box", e.frame);
    } else if (e.type == EventType::Grasp) {
      decide(false, "grasp " + w.object(e.object).spec.name, e.frame);
    } else if (e.type == EventType::Stop) {
      decide(false, "stop", e.frame);
    }
  }

  bool success(const World& w) const override {
    if (stage() != 1) return false;
    const int full = w.is_ancestor(boxes_[0], toy_) ? 0 : 1;
    return w.object(lids_[full]).parent != boxes_[full] && !w.held_by_gripper(lids_[full]);
  }

 private:
  // Which box (0/1) stands at `p` in the script's bookkeeping (the world has not moved yet).
  int box_at(const World& w, const Vec3& p) {
    for (int i = 0; i < 2; ++i) {
      const Vec3 cur = slot_of_[i] < 0 ? w.pose(boxes_[i]).translation() : slots_[slot_of_[i]];
      if ((cur - p).head<2>().norm() < 1e-6) return i;
    }
    return 0;
  }
  int slot_index(const Vec3 (&pos)[2], const Vec3& p) {
    slots_[0] = pos[0];
    slots_[1] = pos[1];
    return (p - pos[0]).head<2>().norm() < 1e-6 ? 0 : 1;
  }

  bool shuffle_;
  int boxes_[2] = {-1, -1}, lids_[2] = {-1, -1}, toy_ = -1, chosen_ = 0;
  int slot_of_[2] = {-1, -1};
  Vec3 slots_[2];
};

}  // namespace

std::unique_ptr<Task> make_guess(bool shuffle) { return std::make_unique<Guess>(shuffle); }

}  // namespace histpol::sim::detail
