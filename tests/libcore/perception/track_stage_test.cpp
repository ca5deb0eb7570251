// `histpol track` end to end on a real store: a recording of the analytic scene written in the
// RISE layout and ingested, tracked from a prompt file; the file's layout, re-use of existing
// tracks, equality with the online tracker, and rendering.
#include "libcore/perception/track_stage.hpp"

#include <gtest/gtest.h>

#include <fstream>
#include <opencv2/imgproc.hpp>

#include "formats/ingest/ingest.hpp"
#include "formats/rise/rise_layout.hpp"
#include "formats/store/store.hpp"
#include "libcore/base/error.hpp"
#include "libcore/perception/object_selection.hpp"
#include "libcore/perception/track_file.hpp"
#include "tests/libcore/perception/synthetic_scene.hpp"
#include "tests/support/scratch.hpp"

using namespace histpol;
using namespace histpol::perception;
namespace fs = std::filesystem;

namespace {

fs::path make_store(const test::SyntheticScene& scene, const std::string& name) {
  const fs::path dir = histpol::test::scratch_path("track_" + name);
  const geometry::PinholeCamera cam = scene.camera();
  Eigen::Matrix3d K;
  K << cam.fx, 0, cam.cx, 0, cam.fy, cam.cy, 0, 0, 1;
  Pose7 calib_tcp;
  calib_tcp << 0.5, 0, 0.17, 0, 0, 1, 0;
  const std::string serial = "750612070851";
  rise::write_calibration(dir / "src", rise::make_calibration("1", {{serial, K}}, {{serial, scene.T_base_cam()}}, calib_tcp));
  rise::EpisodeWriter writer(dir / "src" / "train" / "ep0", "1");
  cv::Mat color, depth;
  for (int f = 0; f < scene.frames; ++f) {
    scene.render(f, color, depth);
    writer.write_camera_frame(serial, 1000 + 100 * f, color, depth);
    Pose7 tcp;
    tcp << 0.5, 0, 0.3, 1, 0, 0, 0;
    writer.write_lowdim(1000 + 100 * f, tcp, 0.05, 0.05);
  }
  rise::EpisodeMetadata meta;
  meta.finish_time_ms = 1000 + 100 * scene.frames;
  meta.robot_start_time_ms = 1000 + 100 * 5;
  writer.finish(meta);
  ingest::IngestOptions o;
  o.source = dir / "src";
  o.out = dir / "store";
  o.progress = false;
  ingest::run_ingest(o);
  return dir;
}

}  // namespace

TEST(TrackStage, TracksAStoreFromPromptsAndReusesResults) {
  test::SyntheticScene scene;
  scene.frames = 24;
  const fs::path dir = make_store(scene, "stage");
  cv::Mat color, depth, truth;
  scene.render(0, color, depth, &truth);
  const cv::Rect b = cv::boundingRect(truth > 0);
  std::ofstream(dir / "prompts.json") << "{\"objects\": [{\"name\": \"plate\", \"box\": [" << b.x - 5 << ", " << b.y - 5 << ", "
                                      << b.br().x + 5 << ", " << b.br().y + 5 << "]}]}";
  TrackStageOptions o;
  o.store = dir / "store";
  o.objects = ObjectSource::kPrompts;
  o.prompts = dir / "prompts.json";
  o.render = true;
  o.progress = false;
  const TrackStageSummary s = run_track_stage(o);
  EXPECT_EQ(s.episodes_tracked, 1);
  EXPECT_EQ(s.frames, scene.frames);
  const fs::path ep = dir / "store/episodes/ep0";
  const TrackSet t = read_tracks(track_file_path(ep, "3d"));
  EXPECT_EQ(t.objects, std::vector<std::string>{"plate"});
  EXPECT_EQ(t.points_per_object, 5);
  EXPECT_EQ(t.frames, scene.frames);
  EXPECT_EQ(t.robot_start_index, 5);
  EXPECT_EQ(t.timestamp_ms[3], 1300);
  EXPECT_EQ(t.tracker["tracker"], "3d");
  EXPECT_TRUE(fs::exists(ep / "tracks_3d.png"));
  EXPECT_TRUE(fs::exists(ep / "masks_3d" / "plate.png"));
  // Accuracy through the real store path (PNG round trip, calibration chain, ingest).
  int good = 0, visible = 0;
  for (int k = 0; k < t.points_per_object; ++k) {
    const Eigen::Vector3d local = scene.plate_point_local(t.query_px[k * 2], t.query_px[k * 2 + 1]);
    for (int f = 0; f < t.frames; ++f) {
      if (!scene.plate_point_visible(local, f)) continue;
      const size_t i = t.index(0, k, f) * 3;
      ++visible;
      good += (Eigen::Vector3d(t.points[i], t.points[i + 1], t.points[i + 2]) - scene.plate_point_base(local, f)).norm() < 0.02;
    }
  }
  EXPECT_GE(good, visible * 9 / 10);
  // The same config again is skipped; a different one is tracked as its own variant.
  EXPECT_EQ(run_track_stage(o).episodes_skipped, 1);
  o.tracker.kind = TrackerKind::k2d;
  EXPECT_EQ(run_track_stage(o).episodes_tracked, 1);
  EXPECT_TRUE(fs::exists(track_file_path(ep, "2d")));
}

TEST(TrackStage, BadPromptFileFailsBeforeAnyWork) {
  test::SyntheticScene scene;
  scene.frames = 3;
  const fs::path dir = make_store(scene, "badprompt");
  std::ofstream(dir / "prompts.json") << R"({"objects": [{"name": "plate", "box": [500, 500, 600, 600]}]})";
  TrackStageOptions o;
  o.store = dir / "store";
  o.objects = ObjectSource::kPrompts;
  o.prompts = dir / "prompts.json";
  o.progress = false;
  try {
    run_track_stage(o);
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("outside"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(fs::exists(track_file_path(dir / "store/episodes/ep0", "3d")));
}

// Settings the tracker gained are written to the tracker config and read back; a config written
// before them lacks the keys and gets the earlier behaviour (off), so a bundle deploys the
// tracker its tracks were made with.
TEST(TrackStage, TrackerConfigCarriesTheRestingObjectSettings) {
  TrackStageOptions o;
  const nlohmann::json on = tracker_config_json(o);
  EXPECT_TRUE(tracker_options_from_json(on).upright_prior);
  EXPECT_TRUE(tracker_options_from_json(on).settle_reseeds);
  EXPECT_TRUE(tracker_options_from_json(on).seat_on_base);
  o.tracker.upright_prior = false;
  o.tracker.settle_reseeds = false;
  o.tracker.seat_on_base = false;
  const nlohmann::json off = tracker_config_json(o);
  EXPECT_NE(off, on);
  EXPECT_FALSE(tracker_options_from_json(off).upright_prior);
  EXPECT_FALSE(tracker_options_from_json(off).settle_reseeds);
  EXPECT_FALSE(tracker_options_from_json(off).seat_on_base);
  nlohmann::json old = on;
  old.erase("upright_prior");
  old.erase("settle_reseeds");
  old.erase("seat_on_base");
  EXPECT_FALSE(tracker_options_from_json(old).upright_prior);
  EXPECT_FALSE(tracker_options_from_json(old).settle_reseeds);
  EXPECT_FALSE(tracker_options_from_json(old).seat_on_base);
}
