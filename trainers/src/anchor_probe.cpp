// The anchor probe: choice counts, and the choice strips drawn with OpenCV.
#include "trainers/src/anchor_probe.hpp"

#include <algorithm>
#include <cmath>
#include <map>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "libcore/base/atomic_file.hpp"
#include "libcore/base/error.hpp"

namespace histpol::trainers {

nlohmann::json AnchorChoiceSummary::to_json() const {
  nlohmann::json rows = nlohmann::json::array();
  for (size_t d = 0; d < choices.size(); ++d) {
    nlohmann::json chosen = nlohmann::json::object();
    for (size_t c = 0; c < choices.size(); ++c) chosen[choices[c]] = steps[d][c];
    rows.push_back({{"demonstrated", choices[d]},
                    {"chosen", chosen},
                    {"mean_weight_on_demonstrated", weight_on_demonstrated[d]}});
  }
  return {{"choices", choices},
          {"at_object_m", AnchorProbe::kAtObjectM},
          {"steps", total},
          {"agreement", agreement},
          {"by_demonstrated", rows}};
}

AnchorProbe::AnchorProbe(std::vector<std::string> objects, int horizon)
    : objects_(std::move(objects)), horizon_(horizon) {
  if (objects_.empty() || objects_.size() > 63 || horizon_ < 1)
    throw Error("AnchorProbe needs 1 to 63 objects and a horizon of at least 1, not " +
                std::to_string(objects_.size()) + " and " + std::to_string(horizon_));
}

AnchorProbe::AtTarget AnchorProbe::at_target(const double* target_step,
                                             const std::vector<Eigen::Vector3d>& objects_m) const {
  const int N = static_cast<int>(objects_.size());
  AtTarget at{0, N};
  double best_d = kAtObjectM;
  for (int i = 0; i < N; ++i) {
    const double d =
        std::hypot(objects_m[i].x() - target_step[0], objects_m[i].y() - target_step[1]);
    if (d > kAtObjectM) continue;
    at.within |= uint64_t{1} << i;
    if (d <= best_d) at.nearest = i, best_d = d;
  }
  if (at.within == 0) at.within = uint64_t{1} << N;
  return at;
}

void AnchorProbe::add(const std::string& episode, int64_t frame, const float* weights,
                      const double* target, const std::vector<Eigen::Vector3d>& objects_m) {
  const int N = static_cast<int>(objects_.size());
  if (static_cast<int>(objects_m.size()) != N)
    throw Error("AnchorProbe: " + std::to_string(objects_m.size()) + " object positions for " +
                std::to_string(N) + " objects");
  Row r{episode,
        frame,
        std::vector<float>(weights, weights + static_cast<size_t>(horizon_) * (N + 1)),
        {}};
  for (int k = 0; k < horizon_; ++k)
    r.demonstrated.push_back(at_target(target + k * 10, objects_m));
  rows_.push_back(std::move(r));
}

AnchorChoiceSummary AnchorProbe::summary() const {
  const int C = static_cast<int>(objects_.size()) + 1;
  AnchorChoiceSummary s;
  s.choices = objects_;
  s.choices.push_back("none");
  s.steps.assign(C, std::vector<int64_t>(C, 0));
  s.weight_on_demonstrated.assign(C, 0.0);
  int64_t agree = 0;
  for (const Row& r : rows_)
    for (int k = 0; k < horizon_; ++k) {
      const float* w = r.weights.data() + static_cast<size_t>(k) * C;
      const int chosen = static_cast<int>(std::max_element(w, w + C) - w);
      const int d = r.demonstrated[k].nearest;
      ++s.steps[d][chosen];
      s.weight_on_demonstrated[d] += w[d];
      agree += (r.demonstrated[k].within >> chosen) & 1;
      ++s.total;
    }
  for (int d = 0; d < C; ++d) {
    int64_t n = 0;
    for (int64_t v : s.steps[d]) n += v;
    if (n > 0) s.weight_on_demonstrated[d] /= static_cast<double>(n);
  }
  s.agreement = s.total > 0 ? static_cast<double>(agree) / static_cast<double>(s.total) : 0.0;
  return s;
}

void AnchorProbe::write_png(const std::filesystem::path& png) const {
  const int C = static_cast<int>(objects_.size()) + 1;
  // Episodes in the order first seen, each with its rows sorted by frame.
  std::vector<std::string> order;
  std::map<std::string, std::vector<const Row*>> by_episode;
  for (const Row& r : rows_) {
    if (!by_episode.count(r.episode)) order.push_back(r.episode);
    by_episode[r.episode].push_back(&r);
  }
  if (order.size() > kMaxEpisodesDrawn) order.resize(kMaxEpisodesDrawn);
  size_t most = 1;
  for (const auto& e : order) {
    auto& rows = by_episode[e];
    std::sort(rows.begin(), rows.end(),
              [](const Row* a, const Row* b) { return a->frame < b->frame; });
    most = std::max(most, rows.size());
  }
  const int left = 100, right = 20, title = 22, cell_h = 12, gap = 6, band_gap = 14;
  const int cell_w = std::clamp(static_cast<int>(900 / most), 1, 6);
  const int W =
      std::max(720, left + cell_w * static_cast<int>(most) + right);  // the header stays readable
  const int band = title + 2 * C * cell_h + gap + band_gap;
  const int H = 40 + band * std::max<int>(1, static_cast<int>(order.size()));
  cv::Mat img(H, W, CV_8UC3, cv::Scalar(255, 255, 255));
  const std::string header = "anchor weight by frame: chunk step 0 (upper) and " +
                             std::to_string(horizon_ - 1) +
                             " (lower); red dot: the choice the demonstration is at";
  cv::putText(img, header, {8, 22}, cv::FONT_HERSHEY_SIMPLEX, 0.45, {0, 0, 0}, 1, cv::LINE_AA);
  // Weights 0..1 through a perceptual colour map, computed once for the 256 levels.
  cv::Mat levels(1, 256, CV_8UC1), colours;
  for (int i = 0; i < 256; ++i) levels.at<uint8_t>(0, i) = static_cast<uint8_t>(i);
  cv::applyColorMap(levels, colours, cv::COLORMAP_VIRIDIS);
  int y0 = 40;
  for (const auto& e : order) {
    const auto& rows = by_episode[e];
    cv::putText(img, e + " (" + std::to_string(rows.size()) + " samples)", {8, y0 + 15},
                cv::FONT_HERSHEY_SIMPLEX, 0.45, {0, 0, 0}, 1, cv::LINE_AA);
    for (int panel = 0; panel < 2; ++panel) {
      const int k = panel == 0 ? 0 : horizon_ - 1;
      const int top = y0 + title + panel * (C * cell_h + gap);
      for (int c = 0; c < C; ++c) {
        const std::string name = c + 1 < C ? objects_[c] : "none";
        cv::putText(img, name, {8, top + c * cell_h + cell_h - 2}, cv::FONT_HERSHEY_SIMPLEX, 0.35,
                    {60, 60, 60}, 1, cv::LINE_AA);
      }
      for (size_t i = 0; i < rows.size(); ++i) {
        const int x = left + static_cast<int>(i) * cell_w;
        const float* w = rows[i]->weights.data() + static_cast<size_t>(k) * C;
        for (int c = 0; c < C; ++c) {
          const int level = std::clamp(static_cast<int>(w[c] * 255.0f + 0.5f), 0, 255);
          cv::rectangle(img, {x, top + c * cell_h}, {x + cell_w - 1, top + (c + 1) * cell_h - 1},
                        cv::Scalar(colours.at<cv::Vec3b>(0, level)), cv::FILLED);
        }
        const int d = rows[i]->demonstrated[k].nearest;
        cv::circle(img, {x + cell_w / 2, top + d * cell_h + cell_h / 2}, std::max(1, cell_w / 2),
                   {0, 0, 230}, cv::FILLED);
      }
    }
    y0 += band;
  }
  std::vector<uint8_t> bytes;
  if (!cv::imencode(".png", img, bytes))
    throw Error("could not encode the anchor strips", ErrorContext{png.string(), {}, {}, {}});
  write_file_atomic(png, std::span<const uint8_t>(bytes));
}

}  // namespace histpol::trainers
