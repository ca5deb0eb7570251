// Prompt files, GrabCut segmentation with depth refinement, ground-truth masks.
#include "libcore/perception/object_selection.hpp"

#include <algorithm>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "libcore/base/atomic_file.hpp"
#include "libcore/base/error.hpp"

namespace histpol::perception {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

std::vector<ObjectPrompt> parse_objects(const json& list, const std::string& where) {
  if (!list.is_array()) throw Error("\"objects\" must be a list", ErrorContext{where, {}, "objects", {}});
  std::vector<ObjectPrompt> out;
  for (const json& j : list) {
    ObjectPrompt p;
    if (!j.contains("name") || !j["name"].is_string() || j["name"].get<std::string>().empty())
      throw Error("every prompt needs a non-empty \"name\"", ErrorContext{where, {}, "name", {}});
    p.name = j["name"];
    const std::string field = p.name;
    auto point_list = [&](const char* key) {
      std::vector<cv::Point> pts;
      if (!j.contains(key)) return pts;
      for (const json& xy : j[key]) {
        if (!xy.is_array() || xy.size() != 2) throw Error(std::string(key) + " points are [u, v] pairs", ErrorContext{where, {}, field, {}});
        pts.emplace_back(xy[0].get<int>(), xy[1].get<int>());
      }
      return pts;
    };
    if (j.contains("box")) {
      const json& b = j["box"];
      if (!b.is_array() || b.size() != 4) throw Error("box must be [x0, y0, x1, y1]", ErrorContext{where, {}, field, {}});
      const int x0 = b[0], y0 = b[1], x1 = b[2], y1 = b[3];
      if (x1 <= x0 || y1 <= y0) throw Error("box has no area (x1 <= x0 or y1 <= y0)", ErrorContext{where, {}, field, {}});
      p.box = cv::Rect(cv::Point(x0, y0), cv::Point(x1, y1));
    }
    p.positive = point_list("positive");
    p.negative = point_list("negative");
    if (!p.box && p.positive.empty())
      throw Error("prompt '" + p.name + "' needs a box or at least one positive point", ErrorContext{where, {}, field, {}});
    for (const auto& q : out)
      if (q.name == p.name) throw Error("duplicate object name '" + p.name + "'", ErrorContext{where, {}, field, {}});
    out.push_back(std::move(p));
  }
  return out;
}

}  // namespace

PromptFile read_prompts(const fs::path& path) {
  json j;
  try {
    j = json::parse(read_file(path));
  } catch (const json::parse_error& e) {
    throw Error(std::string("invalid prompt JSON: ") + e.what(), in_file(path.string()));
  }
  PromptFile f;
  if (j.contains("objects")) f.objects = parse_objects(j["objects"], path.string());
  if (j.contains("episodes"))
    for (const auto& [name, entry] : j["episodes"].items()) f.episodes[name] = parse_objects(entry.value("objects", json::array()), path.string());
  if (f.objects.empty() && f.episodes.empty()) throw Error("prompt file lists no objects", in_file(path.string()));
  return f;
}

std::vector<ObjectPrompt> prompts_for(const PromptFile& file, const std::string& episode) {
  std::vector<ObjectPrompt> out = file.objects;
  if (auto it = file.episodes.find(episode); it != file.episodes.end())
    for (const ObjectPrompt& p : it->second) {
      auto same = std::find_if(out.begin(), out.end(), [&](const ObjectPrompt& q) { return q.name == p.name; });
      if (same != out.end()) *same = p;
      else out.push_back(p);
    }
  return out;
}

NamedMask segment_prompt(const ObjectPrompt& p, const cv::Mat& color, const cv::Mat& depth, double depth_scale,
                         const std::string& where) {
  const cv::Rect image(0, 0, color.cols, color.rows);
  auto inside = [&](const cv::Point& q) { return image.contains(q); };
  if (p.box && (p.box->x < 0 || p.box->y < 0 || p.box->br().x > color.cols || p.box->br().y > color.rows))
    throw Error("box of '" + p.name + "' lies outside the " + std::to_string(color.cols) + "x" + std::to_string(color.rows) + " image",
                ErrorContext{where, 0, p.name, "prompts are in pixels of the first frame"});
  for (const auto* list : {&p.positive, &p.negative})
    for (const cv::Point& q : *list)
      if (!inside(q)) throw Error("prompt point of '" + p.name + "' lies outside the image", ErrorContext{where, 0, p.name, {}});
  // Depth discontinuities: object boundaries that GrabCut's colour model may bleed across.
  cv::Mat depth_m;
  depth.convertTo(depth_m, CV_32F, 1.0 / depth_scale);
  // A pixel is on a discontinuity when it differs from a 4-neighbour by more than 1.5 cm (a
  // tabletop seen obliquely changes by a few mm per pixel; an object's rim by centimetres).
  cv::Mat jump = cv::Mat::zeros(depth.size(), CV_32F);
  for (int y = 0; y < depth_m.rows; ++y)
    for (int x = 0; x < depth_m.cols; ++x) {
      const float d = depth_m.at<float>(y, x);
      float m = 0;
      if (x + 1 < depth_m.cols) m = std::max(m, std::abs(d - depth_m.at<float>(y, x + 1)));
      if (y + 1 < depth_m.rows) m = std::max(m, std::abs(d - depth_m.at<float>(y + 1, x)));
      if (x > 0) m = std::max(m, std::abs(d - depth_m.at<float>(y, x - 1)));
      if (y > 0) m = std::max(m, std::abs(d - depth_m.at<float>(y - 1, x)));
      jump.at<float>(y, x) = m;
    }
  const cv::Mat smooth = (jump < 0.015f) & (depth > 0);
  std::optional<cv::Rect> box = p.box;
  if (!box) {
    // Points only: the depth-continuous region under the points, grown by a margin, plays the box.
    cv::Mat regions;
    cv::connectedComponents(smooth, regions, 4, CV_32S);
    cv::Mat seed = cv::Mat::zeros(depth.size(), CV_8U);
    for (const cv::Point& q : p.positive)
      if (int c = regions.at<int>(q); c > 0) seed |= regions == c;
    if (cv::countNonZero(seed) > 0 && cv::countNonZero(seed) < seed.total() * 2 / 5) {
      cv::Rect r = cv::boundingRect(seed);
      const int mx = std::max(4, r.width / 8), my = std::max(4, r.height / 8);
      box = cv::Rect(r.x - mx, r.y - my, r.width + 2 * mx, r.height + 2 * my) & image;
    }
  }
  // GrabCut labels: everything outside the box is background; inside probably foreground.
  cv::Mat labels(color.size(), CV_8U, cv::Scalar(box ? cv::GC_BGD : cv::GC_PR_BGD));
  if (box) labels(*box).setTo(cv::GC_PR_FGD);
  const int r = std::max(2, std::min(color.cols, color.rows) / 120);
  for (const cv::Point& q : p.positive) cv::circle(labels, q, r, cv::GC_FGD, cv::FILLED);
  for (const cv::Point& q : p.negative) cv::circle(labels, q, r, cv::GC_BGD, cv::FILLED);
  cv::Mat bgd, fgd;
  cv::grabCut(color, labels, box.value_or(cv::Rect()), bgd, fgd, 5, cv::GC_INIT_WITH_MASK);
  cv::Mat mask = (labels == cv::GC_FGD) | (labels == cv::GC_PR_FGD);
  cv::Mat cut = mask & smooth;
  cv::Mat components;
  const int n = cv::connectedComponents(cut, components, 4, CV_32S);
  std::vector<int> keep;
  for (const cv::Point& q : p.positive)
    if (int c = components.at<int>(q); c > 0) keep.push_back(c);
  if (keep.empty() && n > 1) {  // no positive point: the largest component inside the box
    std::vector<int> area(static_cast<size_t>(n), 0);
    for (int y = 0; y < components.rows; ++y)
      for (int x = 0; x < components.cols; ++x) ++area[static_cast<size_t>(components.at<int>(y, x))];
    area[0] = 0;
    keep.push_back(static_cast<int>(std::max_element(area.begin(), area.end()) - area.begin()));
  }
  cv::Mat refined = cv::Mat::zeros(mask.size(), CV_8U);
  for (int c : keep) refined |= components == c;
  if (!keep.empty()) {
    cv::dilate(refined, refined, cv::getStructuringElement(cv::MORPH_ELLIPSE, {3, 3}));
    refined &= mask;
  }
  if (cv::countNonZero(refined) == 0)
    throw Error("prompt for '" + p.name + "' gives an empty mask", ErrorContext{where, 0, p.name, "move the box or points onto the object"});
  if (cv::countNonZero(refined & (depth > 0)) == 0)
    throw Error("mask of '" + p.name + "' has no valid depth", ErrorContext{where, 0, p.name, "the object lies in a depth hole; prompt another part"});
  return {p.name, refined};
}

std::vector<NamedMask> ground_truth_masks(const fs::path& dir) {
  const fs::path masks = dir / "masks";
  if (!fs::is_directory(masks))
    throw Error("no ground-truth masks",
                ErrorContext{masks.string(), {}, {},
                             "track with the recording's ground_truth/ folder still in place (or pass --ground-truth DIR); "
                             "`histpol sim record` with the same seed and flags, without --no-ground-truth, writes it again"});
  std::vector<NamedMask> out;
  for (const auto& e : fs::directory_iterator(masks)) {
    if (e.path().extension() != ".png") continue;
    cv::Mat m = cv::imread(e.path().string(), cv::IMREAD_GRAYSCALE);
    if (m.empty()) throw Error("cannot read mask", in_file(e.path().string()));
    if (cv::countNonZero(m) == 0) continue;  // not visible on the first frame
    out.push_back({e.path().stem().string(), m});
  }
  std::sort(out.begin(), out.end(), [](const NamedMask& a, const NamedMask& b) { return a.name < b.name; });
  return out;
}

void save_masks(const fs::path& dir, const std::vector<NamedMask>& masks, const cv::Mat& color) {
  fs::create_directories(dir);
  cv::Mat overlay = color.clone();
  for (size_t i = 0; i < masks.size(); ++i) {
    std::vector<uint8_t> png;
    cv::imencode(".png", masks[i].mask, png);
    write_file_atomic(dir / (masks[i].name + ".png"), std::span<const uint8_t>(png));
    const cv::Scalar c(60 + 97 * i % 196, 200 - 53 * i % 150, 80 + 131 * i % 176);
    cv::Mat tint(color.size(), CV_8UC3, c);
    cv::Mat blended;
    cv::addWeighted(overlay, 0.5, tint, 0.5, 0, blended);
    blended.copyTo(overlay, masks[i].mask);
    std::vector<std::vector<cv::Point>> contours;
    cv::findContours(masks[i].mask.clone(), contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_SIMPLE);
    cv::drawContours(overlay, contours, -1, c, 1);
    if (!contours.empty()) {
      const cv::Rect b = cv::boundingRect(contours[0]);
      cv::putText(overlay, masks[i].name, b.tl() + cv::Point(0, -3), cv::FONT_HERSHEY_SIMPLEX, 0.4, c, 1, cv::LINE_AA);
    }
  }
  std::vector<uint8_t> png;
  cv::imencode(".png", overlay, png);
  write_file_atomic(dir / "overlay.png", std::span<const uint8_t>(png));
}

}  // namespace histpol::perception
