// Online tracking in the deploy runtime: the async schedule publishes exactly the sync tracks,
// in whole batches, with a lag below the batch size.
#include <gtest/gtest.h>

#include "libcore/perception/point_sampling.hpp"
#include "libcore/runtime/track_runner.hpp"
#include "libcore/sim/env.hpp"

namespace histpol::runtime {
namespace {

struct Frames {
  std::vector<sim::Observation> obs;
  std::vector<perception::TrackQuery> queries;
  geometry::PinholeCamera camera;
};

// An expert episode of add_salt at 160 x 120, with K = 4 queries per task object.
const Frames& frames() {
  static const Frames f = [] {
    Frames out;
    sim::SimOptions o;
    o.task = "add_salt";
    o.width = 160;
    o.height = 120;
    sim::SimEnv env(o);
    env.reset(3);
    sim::Expert expert = env.make_expert();
    for (int i = 0; i < 40 && !env.done(); ++i) {
      sim::Observation obs = env.observe();
      for (auto& c : obs.cameras) c.color_bgr = c.color_bgr.clone(), c.depth_mm = c.depth_mm.clone(), c.exact.ids = c.exact.ids.clone();
      out.obs.push_back(obs);
      env.step(expert.act(env.world()));
    }
    const sim::CameraImage& cam = out.obs[0].cameras[0];
    out.camera = geometry::PinholeCamera::from_K(cam.camera.K(), cam.camera.width, cam.camera.height);
    perception::SamplingOptions s;
    s.points_per_object = 4;
    for (int i : env.relevant_objects()) {
      const std::string name = env.world().object(i).spec.name;
      cv::Mat mask = cam.exact.ids == i + 1;
      out.queries.push_back({name, mask, perception::sample_points(mask, cam.depth_mm, s, name)});
    }
    return out;
  }();
  return f;
}

void feed(TrackRunner& r, const sim::Observation& obs, bool first) {
  const sim::CameraImage& c = obs.cameras[0];
  if (first) r.start(c.color_bgr, c.depth_mm, c.camera.T_base_cam.matrix(), obs.tcp, frames().queries);
  else r.push(c.color_bgr, c.depth_mm, c.camera.T_base_cam.matrix(), obs.tcp);
}

TEST(TrackSchedule, SyncSeesEveryEarlierFrameAsyncWholeBatches) {
  TrackScheduleOptions sync, async;
  async.mode = TrackingMode::kAsync;
  for (int64_t t = 0; t < 50; ++t) EXPECT_EQ(published_frames(sync, t), std::max<int64_t>(1, t));
  const std::vector<int64_t> expected = {1, 1, 1, 1, 1, 1, 1, 1, 8, 8, 8, 8, 8, 8, 8, 8, 16, 16};
  for (int64_t t = 0; t < static_cast<int64_t>(expected.size()); ++t) EXPECT_EQ(published_frames(async, t), expected[t]) << t;
  async.latency_frames = 3;
  EXPECT_EQ(published_frames(async, 10), 1);
  EXPECT_EQ(published_frames(async, 11), 8);
  async.latency_frames = 0;
  async.track_step = 4;
  EXPECT_EQ(published_frames(async, 7), 4);
  EXPECT_EQ(published_frames(async, 8), 8);
}

TEST(TrackRunner, AsyncPublishesExactlyTheSyncTracksWithLagBelowTheBatch) {
  const Frames& f = frames();
  ASSERT_GE(f.obs.size(), 30u);
  perception::TrackerOptions tracker;
  TrackScheduleOptions so, ao;
  ao.mode = TrackingMode::kAsync;
  TrackRunner sync(so, tracker, f.camera, 1000.0), async(ao, tracker, f.camera, 1000.0);
  for (size_t t = 0; t < f.obs.size(); ++t) {
    feed(sync, f.obs[t], t == 0);
    feed(async, f.obs[t], t == 0);
    const TrackHistory hs = sync.history(static_cast<int64_t>(t));
    const TrackHistory ha = async.history(static_cast<int64_t>(t));
    ASSERT_EQ(hs.frames, std::max<int64_t>(1, static_cast<int64_t>(t)));
    ASSERT_GE(ha.frames, 1);
    EXPECT_LT(static_cast<int64_t>(t) - ha.frames, ao.track_step) << "lag at step " << t;
    EXPECT_EQ(ha.frames % ao.track_step == 0 || ha.frames == 1, true);
    ASSERT_EQ(ha.num_objects, hs.num_objects);
    ASSERT_EQ(ha.points_per_object, 4);
    // The async history is the sync history's first ha.frames frames, bit for bit.
    const int NK = ha.num_objects * ha.points_per_object;
    for (int track = 0; track < NK; ++track)
      for (int64_t fr = 0; fr < ha.frames; ++fr) {
        const size_t ia = static_cast<size_t>(track * ha.frames + fr), is = static_cast<size_t>(track * hs.frames + fr);
        for (int c = 0; c < 3; ++c) ASSERT_EQ(ha.points[ia * 3 + c], hs.points[is * 3 + c]) << "track " << track << " frame " << fr;
        ASSERT_EQ(ha.visible[ia], hs.visible[is]);
      }
  }
  const TrackHistory all = async.drain();
  EXPECT_EQ(all.frames, static_cast<int64_t>(f.obs.size()));
  EXPECT_EQ(async.stats().frames, static_cast<int64_t>(f.obs.size()));
  EXPECT_GT(sync.stats().tracker_s, 0);
}

TEST(TrackRunner, MissingFramesKeepTheLastPositionsInvisible) {
  const Frames& f = frames();
  TrackScheduleOptions ao;
  ao.mode = TrackingMode::kAsync;
  TrackRunner r(ao, perception::TrackerOptions{}, f.camera, 1000.0);
  feed(r, f.obs[0], true);
  feed(r, f.obs[1], false);
  r.push_missing();
  r.push_missing();
  feed(r, f.obs[2], false);
  const TrackHistory h = r.drain();
  ASSERT_EQ(h.frames, 5);
  EXPECT_EQ(r.stats().missing_frames, 2);
  EXPECT_EQ(r.stats().frames, 3);
  for (int track = 0; track < h.num_objects * h.points_per_object; ++track)
    for (int64_t fr : {2, 3}) {
      const size_t i = static_cast<size_t>(track * h.frames + fr), prev = static_cast<size_t>(track * h.frames + 1);
      EXPECT_EQ(h.visible[i], 0);
      for (int c = 0; c < 3; ++c) EXPECT_EQ(h.points[i * 3 + c], h.points[prev * 3 + c]);
    }
}

}  // namespace
}  // namespace histpol::runtime
