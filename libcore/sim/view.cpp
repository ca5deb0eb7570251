// Episode viewer: one dry run to count frames, one rendering run writing the video or strip.
#include "libcore/sim/view.hpp"

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "libcore/base/error.hpp"
#include "libcore/sim/env.hpp"

namespace histpol::sim {
namespace {

SimOptions sim_options(const ViewOptions& o) {
  SimOptions s;
  s.task = o.task;
  s.width = o.width;
  s.height = o.height;
  s.wrist_camera = o.wrist_camera;
  s.control_hz = o.fps;
  s.slip_probability = o.slip_probability;
  return s;
}

// Runs the episode; `visit(env, frame)` is called before each step (and after the last).
template <typename Visit>
void run_episode(const ViewOptions& o, SimEnv& env, Visit visit) {
  env.reset(o.seed);
  ExpertOptions eo;
  eo.control_hz = o.fps;
  eo.random_decisions = o.random_decisions;
  eo.handle_grasp_spread_m = o.handle_grasp_spread_m;
  eo.approach_offset_m = o.approach_offset_m;
  eo.regrasp_probability = o.regrasp_probability;
  Expert expert = env.make_expert(eo);
  for (int frame = 0;; ++frame) {
    visit(env, frame);
    if (env.done()) break;
    if (env.in_preload()) env.step_preload();
    else env.step(expert.act(env.world()));
  }
}

cv::Mat annotated(SimEnv& env, int frame, const std::string& note) {
  Observation obs = env.observe();
  cv::Mat img = obs.cameras[0].color_bgr.clone();
  if (obs.cameras.size() > 1) cv::hconcat(img, obs.cameras[1].color_bgr, img);
  std::string text = "frame " + std::to_string(frame) + "  stage " + std::to_string(env.stage()) + "/" +
                     std::to_string(env.num_decisions()) + (obs.preload ? "  pre-loaded (human)" : "");
  const double scale = img.rows / 480.0 * 0.6;
  cv::putText(img, text, {10, static_cast<int>(24 * scale / 0.6)}, cv::FONT_HERSHEY_SIMPLEX, scale, {0, 0, 0}, 3);
  cv::putText(img, text, {10, static_cast<int>(24 * scale / 0.6)}, cv::FONT_HERSHEY_SIMPLEX, scale, {255, 255, 255}, 1);
  if (!note.empty()) {
    const cv::Point at{10, static_cast<int>(50 * scale / 0.6)};
    cv::putText(img, note, at, cv::FONT_HERSHEY_SIMPLEX, scale, {0, 0, 0}, 3);
    cv::putText(img, note, at, cv::FONT_HERSHEY_SIMPLEX, scale, {80, 255, 80}, 1);
  }
  return img;
}

std::string last_decision_note(const SimEnv& env) {
  if (env.decisions().empty()) return "";
  const DecisionRecord& d = env.decisions().back();
  std::string note = "D";  // built up stepwise: GCC 12 warns falsely on a chained operator+
  note += std::to_string(d.index);
  note += d.correct ? " right: " : " WRONG: ";
  note += d.choice;
  return note;
}

}  // namespace

ViewSummary render_view(const ViewOptions& o) {
  ViewSummary s;
  SimEnv env(sim_options(o));
  std::string ext = o.out.extension().string();
  for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  if (o.out.has_parent_path()) std::filesystem::create_directories(o.out.parent_path());

  if (ext == ".mp4" || ext == ".avi") {
    s.format = ext.substr(1);
    cv::VideoWriter video;
    run_episode(o, env, [&](SimEnv& e, int frame) {
      cv::Mat img = annotated(e, frame, last_decision_note(e));
      if (!video.isOpened()) {
        const int fourcc = ext == ".mp4" ? cv::VideoWriter::fourcc('m', 'p', '4', 'v')
                                         : cv::VideoWriter::fourcc('M', 'J', 'P', 'G');
        if (!video.open(o.out.string(), fourcc, o.fps, img.size()))
          throw Error("this OpenCV build cannot write " + ext + " video", ErrorContext{o.out.string(), {}, {},
                                                                                     "write a PNG strip instead: --out view.png"});
      }
      video.write(img);
    });
  } else {
    s.format = "png";
    int total = 0;
    run_episode(o, env, [&](SimEnv&, int) { ++total; });  // dry run: no rendering
    if (o.strip_until >= 0) total = std::min(total, o.strip_until + 1);
    const int n = std::max(1, std::min(o.strip_frames, total));
    std::vector<int> picks;
    for (int i = 0; i < n; ++i) picks.push_back(n == 1 ? 0 : static_cast<int>(std::lround(i * (total - 1.0) / (n - 1))));
    std::vector<cv::Mat> tiles;
    size_t next = 0;
    run_episode(o, env, [&](SimEnv& e, int frame) {
      while (next < picks.size() && picks[next] == frame) {
        cv::Mat img = annotated(e, frame, last_decision_note(e));
        cv::resize(img, img, {img.cols / 2, img.rows / 2}, 0, 0, cv::INTER_AREA);
        tiles.push_back(img);
        ++next;
      }
    });
    const int cols = 4;
    while (tiles.size() % cols) tiles.push_back(cv::Mat::zeros(tiles[0].size(), tiles[0].type()));
    std::vector<cv::Mat> rows;
    for (size_t i = 0; i < tiles.size(); i += cols) {
      cv::Mat row;
      cv::hconcat(std::vector<cv::Mat>(tiles.begin() + static_cast<long>(i), tiles.begin() + static_cast<long>(i + cols)), row);
      rows.push_back(row);
    }
    cv::Mat strip;
    cv::vconcat(rows, strip);
    if (!cv::imwrite(o.out.string(), strip))
      throw Error("cannot write the PNG strip", ErrorContext{o.out.string(), {}, {}, "use a .png path"});
  }
  s.frames = env.frame() + 1;
  s.preload_frames = env.preload_frames();
  s.success = env.success();
  s.decisions = env.decisions();
  return s;
}

}  // namespace histpol::sim
