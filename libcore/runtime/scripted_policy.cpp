// The scripted expert as a chunk policy.
#include "libcore/runtime/scripted_policy.hpp"

#include "libcore/base/error.hpp"
#include "libcore/dataset/rotation6d.hpp"
#include "libcore/sim/task.hpp"

namespace histpol::runtime {

PolicySpec expert_policy_spec(const std::string& task, int width, int height, int horizon) {
  sim::SimOptions o;
  o.task = task;
  o.width = width;
  o.height = height;
  sim::SimEnv env(o);
  env.reset(0);
  PolicySpec spec;
  spec.policy = "expert";
  spec.horizon = horizon;
  spec.camera_width = width;
  spec.camera_height = height;
  spec.camera_serial = env.global_camera().serial;
  for (int i : env.relevant_objects()) spec.objects.push_back(env.world().object(i).spec.name);
  return spec;
}

void ExpertChunkPolicy::reset(uint64_t) {
  expert_.reset();
  first_frame_ = -1;
  generated_.clear();
  generated_from_ = 0;
}

void ExpertChunkPolicy::attach(sim::SimEnv& env) {
  env_ = &env;
  sim::ExpertOptions o = options_;
  expert_ = std::make_unique<sim::Expert>(env.make_expert(o));
}

std::vector<float> ExpertChunkPolicy::predict(const dataset::Sample& input) {
  if (!expert_) throw Error("the scripted expert was not attached to a simulator", ErrorContext{"", input.frame, "policy", {}});
  if (first_frame_ < 0) first_frame_ = input.frame;
  const int64_t step = input.frame - first_frame_;
  while (!generated_.empty() && generated_from_ < step) generated_.pop_front(), ++generated_from_;
  // Steps skipped since the last predict still advance the expert (it is a clock-driven script).
  while (generated_from_ + static_cast<int64_t>(generated_.size()) < step + spec_.horizon) {
    const sim::Action a = expert_->act(env_->world());
    auto v = dataset::pose_to_action(a.tcp.matrix(), a.gripper_width_m);
    spec_.normalization.normalize_action(v.data());
    if (generated_from_ + static_cast<int64_t>(generated_.size()) >= step) generated_.push_back(v);
    else ++generated_from_;
  }
  std::vector<float> out;
  out.reserve(static_cast<size_t>(spec_.horizon) * dataset::kActionDim);
  for (int h = 0; h < spec_.horizon; ++h)
    for (int k = 0; k < dataset::kActionDim; ++k) out.push_back(static_cast<float>(generated_[static_cast<size_t>(h)][k]));
  return out;
}

}  // namespace histpol::runtime
