// The contract between a trained policy (an exported bundle, or a scripted stand-in in tests)
// and the deploy runtime. The runtime turns live observations into exactly the inputs the
// dataset gave the policy in training (dataset::Sample: resized image or cropped cloud,
// normalised proprioception, normalised track history of frames [0, t)), asks for an action
// chunk, and de-normalises, ensembles and safety-filters what comes back.
#pragma once

#include <string>
#include <vector>

#include "libcore/dataset/dataset.hpp"
#include "libcore/dataset/normalization.hpp"
#include "libcore/perception/point_sampling.hpp"
#include "libcore/perception/point_tracker.hpp"
#include "libcore/runtime/safety.hpp"

namespace histpol::runtime {

// What a policy needs fed, as recorded in its bundle.
struct PolicySpec {
  std::string policy = "hist-act";         // hist-act | hist-dp | hist-rise | act | dp | rise
  std::string obs = "image";               // image | cloud
  int image_width = 128, image_height = 96;
  double voxel_m = 0.005;
  int cloud_stride_px = 2;
  int horizon = 20;                        // actions per chunk
  double control_hz = 10.0;
  bool uses_tracks = true;                 // false for the Markovian baselines
  std::vector<std::string> objects;        // tracked objects, in training order
  int points_per_object = 5;
  std::string camera_serial;               // the camera the tracks and observations come from
  std::string wrist_camera_serial;         // the second image's camera (a wrist camera); empty: none
  perception::TrackerOptions tracker;      // the tracker the training tracks were made with
  dataset::Normalization normalization;
  // Added for deployment (defaults = the recording and `histpol track` defaults):
  int camera_width = 640, camera_height = 480;  // the recorded frames (the tracker runs at this size)
  perception::SamplingOptions sampling;         // method, seed, erosion of `histpol track` (its
                                                // points_per_object is ignored: the field above wins)
  SafetyOptions safety;                         // workspace box and per-step limits for the arm
  double demo_robot_s_max = 0;                  // longest demonstration's robot phase (0: unknown)
  bool oracle_tracks = false;                   // tracks from the simulator's ground truth (oracle_tracks.hpp)
  std::string lag_fill = "truncate";            // frames not tracked yet: truncate | hold (policy_config.hpp)
  std::string act_latent;                       // a CVAE policy's latent at inference: zero | sample; else empty
};

class ChunkPolicy {
 public:
  virtual ~ChunkPolicy() = default;
  virtual const PolicySpec& spec() const = 0;
  // Called at the start of every trial (diffusion policies reseed their noise here).
  virtual void reset(uint64_t seed) {}
  // `input` has the fields of a training sample (actions empty); returns horizon x 10
  // normalised actions (xyz + rot6d + gripper), as the dataset's action chunks.
  virtual std::vector<float> predict(const dataset::Sample& input) = 0;
};

}  // namespace histpol::runtime
