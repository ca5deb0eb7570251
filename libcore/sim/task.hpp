// The paper's seven memory tasks (appendix "Detailed Task Description"): layouts randomised per
// seed, the decision points D1..Dn judged from world events, the current stage, and a decision
// log. Each task also writes the expert's program: phases, and at decision points the options.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include "libcore/sim/world.hpp"

namespace histpol::sim {

// One expert motion primitive.
struct Skill {
  // ConfirmGrasp is the expert's own, after each Pick closes: lift what it holds, or, when the
  // fingers came up empty (World::slip_probability), open and pick again. Tasks never write it.
  enum class Type { Pick, Place, Pour, Scoop, Dump, Home, Stop, ConfirmGrasp };
  Type type = Type::Home;
  int object = -1;                // Pick / Place / Pour / Scoop / Dump: the tool or object
  int target = -1;                // Pour / Scoop / Dump: the container
  Vec3 place_xy = Vec3::Zero();   // Place: where the object's bottom centre goes (z ignored)
};

struct Option {
  std::string label;
  bool correct = true;
  std::vector<Skill> skills;
};

// A step of the expert's program. At a decision point (`decision` = k for Dk) there are several
// options; otherwise exactly one.
struct Phase {
  int decision = 0;
  std::vector<Option> options;
};

struct DecisionRecord {
  int index = 0;          // k of Dk
  std::string choice;     // what the robot did ("grasp bottle", "stop", ...)
  bool correct = false;
  int frame = 0;          // robot frame at which it was decided
};

class Task {
 public:
  virtual ~Task() = default;
  virtual std::string name() const = 0;
  virtual int num_decisions() const = 0;
  // Builds the layout for this seed into an empty world.
  virtual void setup(World& world, Rng& rng) = 0;
  // The simulated human's pre-loaded phase, one command per frame at `hz` (empty for most tasks).
  virtual std::vector<HandCommand> preload_script(const World& world, Rng& rng, double hz) { return {}; }
  // Phase `k` of the expert's program given the current world, or nullopt when it is over.
  virtual std::optional<Phase> phase(int k, const World& world, Rng& rng) = 0;
  // Judges one robot event (hand events are ignored by the caller).
  virtual void on_event(const Event& e, const World& world) = 0;
  virtual bool success(const World& world) const = 0;
  // The task-relevant objects (the ones a tracker should follow, Sec. III-B): all by default.
  virtual std::vector<int> relevant_objects(const World& world) const;

  // Number of decision points passed correctly in a row (0..num_decisions()).
  int stage() const { return stage_; }
  bool failed() const { return failed_; }
  const std::vector<DecisionRecord>& decisions() const { return log_; }

 protected:
  int pending() const { return failed_ || stage_ >= num_decisions() ? 0 : stage_ + 1; }
  void decide(bool correct, const std::string& choice, int frame);

 private:
  int stage_ = 0;
  bool failed_ = false;
  std::vector<DecisionRecord> log_;
};

const std::vector<std::string>& task_names();
std::unique_ptr<Task> make_task(const std::string& name);  // throws histpol::Error

}  // namespace histpol::sim
