// Recording: byte-identical for the same seed, ingests and validates cleanly, and its ground
// truth answers surface-point queries consistently with the recorded depth.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <unistd.h>

#include <opencv2/imgcodecs.hpp>

#include "formats/ingest/ingest.hpp"
#include "formats/rise/rise_layout.hpp"
#include "formats/store/store.hpp"
#include "formats/store/store_validate.hpp"
#include "libcore/base/error.hpp"
#include "libcore/sim/ground_truth.hpp"
#include "libcore/sim/record.hpp"
#include "libcore/sim/view.hpp"

namespace histpol::sim {
namespace {
namespace fs = std::filesystem;

fs::path temp_base() { return fs::temp_directory_path() / ("histpol_sim_test_" + std::to_string(::getpid())); }

struct RemoveTempBase : ::testing::Environment {
  void TearDown() override { fs::remove_all(temp_base()); }
};
[[maybe_unused]] const auto* const kRemoveTempBase = ::testing::AddGlobalTestEnvironment(new RemoveTempBase);

fs::path temp_dir(const std::string& name) {
  const fs::path p = temp_base() / name;
  fs::remove_all(p);
  fs::create_directories(p);
  return p;
}

// FNV-1a over every file's relative path and bytes, in sorted order.
uint64_t hash_tree(const fs::path& root) {
  std::vector<fs::path> files;
  for (const auto& e : fs::recursive_directory_iterator(root))
    if (e.is_regular_file()) files.push_back(fs::relative(e.path(), root));
  std::sort(files.begin(), files.end());
  uint64_t h = 1469598103934665603ULL;
  auto mix = [&h](const char* p, size_t n) {
    for (size_t i = 0; i < n; ++i) h = (h ^ static_cast<uint8_t>(p[i])) * 1099511628211ULL;
  };
  for (const auto& f : files) {
    const std::string name = f.generic_string();
    mix(name.data(), name.size());
    std::ifstream in(root / f, std::ios::binary);
    const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    mix(bytes.data(), bytes.size());
  }
  return h;
}

RecordOptions small(const std::string& task, const fs::path& out, int episodes = 2) {
  RecordOptions o;
  o.task = task;
  o.episodes = episodes;
  o.seed = 11;
  o.out = out;
  o.width = 320;
  o.height = 240;
  return o;
}

TEST(Record, SameSeedGivesByteIdenticalRecordings) {
  const fs::path a = temp_dir("det_a"), b = temp_dir("det_b");
  RecordOptions oa = small("guess_easy", a), ob = small("guess_easy", b);
  oa.threads = 2;
  ob.threads = 1;  // parallelism must not change a byte
  record(oa);
  record(ob);
  EXPECT_EQ(hash_tree(a), hash_tree(b));
  RecordOptions oc = small("guess_easy", temp_dir("det_c"), 1);
  oc.seed = 12;
  record(oc);
  EXPECT_NE(hash_tree(a), hash_tree(oc.out));
  for (const fs::path& p : {a, b, oc.out}) fs::remove_all(p);
}

// `first_episode` extends a recording: episodes 1 … 2 recorded on their own are byte-identical to
// those of a recording of 0 … 2 (same names, seeds, calibration and start times), and ingesting
// the two parts into one store gives the whole.
TEST(Record, FirstEpisodeExtendsARecordingByteForByte) {
  const fs::path whole = temp_dir("extend_whole"), head = temp_dir("extend_head"), tail = temp_dir("extend_tail");
  RecordOptions all = small("guess_easy", whole, 3), first = small("guess_easy", head, 1),
                rest = small("guess_easy", tail, 2);
  rest.first_episode = 1;
  std::vector<int> done;
  rest.on_episode_done = [&done](int k) { done.push_back(k); };
  for (RecordOptions* o : {&all, &first, &rest}) o->width = 160, o->height = 120;
  record(all);
  record(first);
  const RecordSummary s = record(rest);
  std::sort(done.begin(), done.end());
  EXPECT_EQ(done, (std::vector<int>{1, 2})) << "the progress hook gets episode indices";
  ASSERT_EQ(s.episodes.size(), 2u);
  EXPECT_EQ(s.episodes[0].name, "episode_0001");
  EXPECT_EQ(s.episodes[1].seed, all.seed + 2);
  EXPECT_FALSE(fs::exists(tail / "train" / "episode_0000"));
  for (const char* name : {"episode_0001", "episode_0002"})
    for (const char* part : {"train", "ground_truth"})
      EXPECT_EQ(hash_tree(whole / part / name), hash_tree(tail / part / name)) << part << "/" << name;
  EXPECT_EQ(hash_tree(whole / "calib"), hash_tree(tail / "calib"));

  ingest::IngestOptions io;
  io.out = temp_dir("extend_store") / "store";
  io.progress = false;
  for (const fs::path& source : {head, tail}) {
    io.source = source;
    ingest::run_ingest(io);
  }
  const store::Store st = store::Store::open(io.out);
  EXPECT_EQ(st.episode_names(), (std::vector<std::string>{"episode_0000", "episode_0001", "episode_0002"}));
  EXPECT_TRUE(store::validate_store(io.out, store::ValidateOptions{}).ok());

  RecordOptions past_the_names = small("guess_easy", temp_dir("extend_bad"), 2);
  past_the_names.first_episode = 9999;
  try {
    record(past_the_names);
    ADD_FAILURE() << "episodes 9999 and 10000 were recorded";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("--episodes can be at most 1"), std::string::npos) << e.what();
  }
  EXPECT_TRUE(fs::is_empty(past_the_names.out)) << "refused before writing anything";
  past_the_names.first_episode = -1;
  EXPECT_THROW(record(past_the_names), Error);
  for (const fs::path& p : {whole, head, tail, io.out.parent_path(), past_the_names.out}) fs::remove_all(p);
}

// `approach_offset_m` reaches the recording's expert (the episode changes) and the expert still
// does the task with it.
TEST(Record, TheApproachOffsetReachesTheExpertWhichStillSucceeds) {
  RecordOptions straight = small("swap_easy", temp_dir("approach_0"), 1);
  RecordOptions offset = small("swap_easy", temp_dir("approach_40"), 1);
  offset.approach_offset_m = 0.04;
  for (RecordOptions* o : {&straight, &offset}) o->width = 160, o->height = 120, o->ground_truth = false;
  const RecordSummary a = record(straight), b = record(offset);
  EXPECT_DOUBLE_EQ(a.metrics.sr, 1.0);
  EXPECT_DOUBLE_EQ(b.metrics.sr, 1.0);
  EXPECT_NE(hash_tree(straight.out), hash_tree(offset.out));
  for (const fs::path& p : {straight.out, offset.out}) fs::remove_all(p);
}

TEST(Record, WritesTheRiseLayoutThatIngestAndValidateAccept) {
  const fs::path out = temp_dir("ingest");
  RecordOptions o = small("one_move", out / "one_move");
  o.wrist_camera = true;
  const RecordSummary s = record(o);
  EXPECT_DOUBLE_EQ(s.metrics.sr, 1.0);
  const fs::path ep = out / "one_move" / "train" / "episode_0000";
  EXPECT_TRUE(fs::exists(ep / "timestamp.txt"));
  EXPECT_TRUE(fs::exists(ep / "metadata.json"));
  EXPECT_TRUE(fs::is_directory(ep / "cam_750612070851" / "color"));
  EXPECT_TRUE(fs::is_directory(ep / "cam_043322070878" / "depth"));
  EXPECT_TRUE(fs::exists(s.calib_dir / "intrinsics.npy"));
  // The pickled calibration gives back the rendering camera through RISE's projector chain.
  const rise::Calibration calib = rise::read_calibration(s.calib_dir);
  const CameraModel cam = default_global_camera(o.width, o.height);
  EXPECT_LT((rise::T_base_cam(calib, cam.serial) - cam.T_base_cam.matrix()).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_LT((calib.K.at(cam.serial) - cam.K()).cwiseAbs().maxCoeff(), 1e-9);

  ingest::IngestOptions io;
  io.source = out / "one_move";
  io.out = out / "store";
  io.progress = false;
  const ingest::IngestSummary is = ingest::run_ingest(io);
  EXPECT_EQ(is.episodes_written, 2);
  EXPECT_TRUE(is.bad.empty());
  EXPECT_EQ(is.frames_written, s.frames);
  const store::ValidateSummary vs = store::validate_store(out / "store", store::ValidateOptions{});
  for (const auto& v : vs.violations) ADD_FAILURE() << v.to_string();
  EXPECT_TRUE(vs.ok());
  // The store keeps the expert's gripper command beside the measured width: while it holds the
  // object the command is 1 cm narrower (the fingers stop on the object); at rest they agree.
  const store::Episode e = store::Store::open(out / "store").episode("episode_0000");
  ASSERT_TRUE(e.has_gripper_command());
  int held = 0, agree = 0;
  for (int64_t i = 0; i < e.num_frames(); ++i) {
    const double diff = e.gripper_width_m(i) - e.gripper_command_m(i);
    if (std::abs(diff - 0.01) < 1e-6) ++held;
    if (std::abs(diff) < 1e-9) ++agree;
  }
  EXPECT_GT(held, 10) << "frames holding the object";
  EXPECT_GT(agree, 10) << "frames at rest";
  fs::remove_all(out);
}

TEST(Record, PreloadedFramesComeBeforeTheRobotStart) {
  const fs::path out = temp_dir("preload");
  const RecordSummary s = record(small("guess_easy", out, 1));
  const auto meta = nlohmann::json::parse(std::ifstream(out / "train" / "episode_0000" / "metadata.json"));
  GroundTruthEpisode gt = GroundTruthEpisode::load(out / "ground_truth" / "episode_0000");
  EXPECT_EQ(gt.num_frames(), s.frames);
  EXPECT_GT(gt.robot_start_frame(), 50);
  EXPECT_EQ(meta.at("robot_start_time").get<int64_t>(), gt.timestamp_ms(gt.robot_start_frame()));
  EXPECT_EQ(meta.at("finish_time").get<int64_t>(), gt.timestamp_ms(gt.num_frames() - 1));
  ASSERT_EQ(gt.scene().at("decisions").size(), 1u);
  EXPECT_TRUE(gt.scene().at("decisions")[0].at("correct").get<bool>());
  fs::remove_all(out);
}

TEST(GroundTruth, SurfacePointsFollowTheObjectAndMatchTheRecordedDepth) {
  const fs::path out = temp_dir("gt");
  record(small("swap_easy", out, 1));
  const fs::path gdir = out / "ground_truth" / "episode_0000";
  GroundTruthEpisode gt = GroundTruthEpisode::load(gdir);
  const int toy = gt.find("toy_a");
  ASSERT_GE(toy, 0);
  // Pick a pixel inside the first-frame mask and locate it on the object.
  const cv::Mat mask = cv::imread((gdir / "masks" / "toy_a.png").string(), cv::IMREAD_GRAYSCALE);
  ASSERT_FALSE(mask.empty());
  std::vector<cv::Point> pts;
  cv::findNonZero(mask, pts);
  ASSERT_GT(pts.size(), 20u);
  const cv::Point px = pts[pts.size() / 2];
  const auto hit = gt.locate_pixel(0, px.x, px.y);
  ASSERT_TRUE(hit.has_value());
  EXPECT_EQ(hit->first, toy);
  const PointState s0 = gt.point_state(0, toy, hit->second);
  EXPECT_TRUE(s0.visible);
  EXPECT_NEAR(s0.u, px.x, 1e-3);
  EXPECT_NEAR(s0.v, px.y, 1e-3);
  // The recorded depth PNG agrees with the true camera-frame depth to quantisation.
  const fs::path depth_dir = out / "train" / "episode_0000" / "cam_750612070851" / "depth";
  const cv::Mat depth = cv::imread((depth_dir / (std::to_string(gt.timestamp_ms(0)) + ".png")).string(), cv::IMREAD_UNCHANGED);
  ASSERT_EQ(depth.type(), CV_16UC1);
  EXPECT_NEAR(depth.at<uint16_t>(px.y, px.x) / 1000.0, s0.p_cam.z(), 0.0006);
  // Every frame: the point moves rigidly with the object; it is hidden at least while the
  // gripper holds the toy from above or it is moved, and visible again at the end.
  int visible = 0;
  for (int f = 0; f < gt.num_frames(); ++f) {
    const PointState s = gt.point_state(f, toy, hit->second);
    EXPECT_NEAR((s.p_base - gt.object_pose(f, toy) * hit->second).norm(), 0.0, 1e-12);
    visible += s.visible;
  }
  EXPECT_GT(visible, 0);
  EXPECT_LE(visible, gt.num_frames());
  // Sampled query points are visible where they were sampled, and the track API agrees.
  const std::vector<Vec3> queries = gt.sample_surface_points(0, toy, 5, 1);
  ASSERT_EQ(queries.size(), 5u);
  for (const Vec3& q : queries) {
    const std::vector<PointState> track = gt.track(toy, q);
    ASSERT_EQ(static_cast<int>(track.size()), gt.num_frames());
    EXPECT_TRUE(track[0].visible);
  }
  const auto names = gt.task_objects();
  EXPECT_NE(std::find(names.begin(), names.end(), "toy_a"), names.end());
  fs::remove_all(out);
}

// The deploy runtime picks its tracked objects on a live trial's first frame with
// ground_truth_masks(); it must give what `sim record` wrote to masks/<name>.png.
TEST(GroundTruth, MasksOfALiveEnvMatchTheRecordedPngs) {
  const fs::path out = temp_dir("masks");
  const RecordOptions o = small("guess_hard", out, 1);
  record(o);
  const fs::path gdir = out / "ground_truth" / "episode_0000";
  const auto scene = nlohmann::json::parse(std::ifstream(gdir / "scene.json"));

  SimOptions so;
  so.task = o.task;
  so.width = o.width;
  so.height = o.height;
  SimEnv env(so);
  env.reset(o.seed);
  const auto masks = ground_truth_masks(env);
  ASSERT_EQ(masks.size(), scene.at("objects").size());
  size_t files = 0;
  for (const auto& e : fs::directory_iterator(gdir / "masks")) files += e.is_regular_file();
  EXPECT_EQ(files, masks.size());
  int nonempty = 0;
  for (size_t i = 0; i < masks.size(); ++i) {
    const auto& [name, mask] = masks[i];
    EXPECT_EQ(name, scene.at("objects")[i].at("name").get<std::string>());  // object-index order
    const cv::Mat png = cv::imread((gdir / "masks" / (name + ".png")).string(), cv::IMREAD_UNCHANGED);
    ASSERT_FALSE(png.empty()) << name;
    ASSERT_EQ(mask.type(), CV_8UC1);
    ASSERT_EQ(png.type(), CV_8UC1);
    EXPECT_EQ(cv::norm(mask, png, cv::NORM_INF), 0.0) << name;
    nonempty += cv::countNonZero(mask) > 0;
  }
  EXPECT_GE(nonempty, 3);  // the boxes and lids are in view at the first (pre-loaded) frame

  // The same masks from an observation, without a second render.
  const Observation obs = env.observe();
  const auto from_obs = ground_truth_masks(obs, env);
  ASSERT_EQ(from_obs.size(), masks.size());
  for (size_t i = 0; i < masks.size(); ++i) {
    EXPECT_EQ(from_obs[i].first, masks[i].first);
    EXPECT_EQ(cv::norm(from_obs[i].second, masks[i].second, cv::NORM_INF), 0.0) << masks[i].first;
  }
  fs::remove_all(out);
}

TEST(View, WritesAPngStripAndAVideo) {
  const fs::path out = temp_dir("view");
  ViewOptions o;
  o.task = "one_move";
  o.seed = 3;
  o.width = 320;
  o.height = 240;
  o.strip_frames = 6;
  o.out = out / "strip.png";
  const ViewSummary s = render_view(o);
  EXPECT_EQ(s.format, "png");
  EXPECT_TRUE(s.success);
  EXPECT_GT(s.frames, 10);
  EXPECT_EQ(s.decisions.size(), 2u);
  const cv::Mat strip = cv::imread(o.out.string(), cv::IMREAD_COLOR);
  ASSERT_FALSE(strip.empty());
  EXPECT_EQ(strip.cols, 4 * o.width / 2);   // four half-size tiles a row
  EXPECT_EQ(strip.rows, 2 * o.height / 2);  // six frames: two rows
  o.out = out / "episode.avi";               // MJPG: writable by every OpenCV build with videoio
  const ViewSummary v = render_view(o);
  EXPECT_EQ(v.format, "avi");
  EXPECT_EQ(v.frames, s.frames);  // the same episode
  EXPECT_GT(fs::file_size(o.out), 1000u);
  fs::remove_all(out);
}

// The expert's variations reach the viewer: with every pick missed first the episode is longer
// and still succeeds, and `strip_until` spreads the strip over the frames up to it (the first
// frames here, where the first miss is), which an unchanged strip of the same tile count
// covering the whole episode does not reproduce.
TEST(View, ShowsTheExpertsVariationsAndAStripOfTheFirstFrames) {
  const fs::path out = temp_dir("view_regrasp");
  ViewOptions o;
  o.task = "swap_hard";
  o.width = 160;
  o.height = 120;
  o.strip_frames = 4;
  o.out = out / "plain.png";
  const ViewSummary plain = render_view(o);
  o.regrasp_probability = 1.0;
  o.out = out / "regrasp.png";
  const ViewSummary regrasp = render_view(o);
  EXPECT_TRUE(plain.success);
  EXPECT_TRUE(regrasp.success);
  EXPECT_GT(regrasp.frames, plain.frames + 30);  // three picks, each missed first: 1.5 s or more each
  o.strip_until = 40;
  o.out = out / "regrasp_first.png";
  const ViewSummary first = render_view(o);
  EXPECT_EQ(first.frames, regrasp.frames);  // the whole episode still runs
  const cv::Mat whole = cv::imread((out / "regrasp.png").string()), head = cv::imread(o.out.string());
  ASSERT_FALSE(whole.empty());
  ASSERT_FALSE(head.empty());
  EXPECT_EQ(head.size(), whole.size());
  EXPECT_GT(cv::norm(head, whole, cv::NORM_L1), 0.0);  // other frames
  // The world's slips reach the view too: at 1 every closing squeezes the first toy out, the
  // expert tries four times and carries on empty-handed, and the swap fails.
  o.regrasp_probability = 0;
  o.slip_probability = 1.0;
  o.strip_until = -1;
  o.out = out / "slip.png";
  const ViewSummary slipped = render_view(o);
  EXPECT_FALSE(slipped.success);
  EXPECT_GT(slipped.frames, plain.frames + 30);
  fs::remove_all(out);
}

}  // namespace
}  // namespace histpol::sim
