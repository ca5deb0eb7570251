// Selecting task objects on the first frame (paper Sec. III-B, SAM-2's role): from a prompt file
// (box and/or positive/negative points per object, per store and/or per episode) segmented with
// GrabCut and refined at depth discontinuities, or from the simulator's ground-truth masks.
#pragma once

#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

namespace histpol::perception {

struct ObjectPrompt {
  std::string name;
  std::optional<cv::Rect> box;        // [x0, y0, x1, y1] in the file
  std::vector<cv::Point> positive;
  std::vector<cv::Point> negative;
};

// {"objects": [PROMPT...], "episodes": {"<episode>": {"objects": [PROMPT...]}}}
// PROMPT = {"name": "cup", "box": [x0, y0, x1, y1], "positive": [[u, v], ...], "negative": [...]}
struct PromptFile {
  std::vector<ObjectPrompt> objects;
  std::map<std::string, std::vector<ObjectPrompt>> episodes;
};

PromptFile read_prompts(const std::filesystem::path& path);
// The store-level prompts with this episode's entries replacing same-named ones and adding new.
std::vector<ObjectPrompt> prompts_for(const PromptFile& file, const std::string& episode);

struct NamedMask {
  std::string name;
  cv::Mat mask;  // CV_8U, 255 on the object
};

// GrabCut seeded by the prompt, then cut at depth discontinuities and kept to the component(s)
// the prompt points at. Errors name the object: box outside the image, empty mask, no depth.
NamedMask segment_prompt(const ObjectPrompt& prompt, const cv::Mat& color_bgr, const cv::Mat& depth_u16,
                         double depth_scale, const std::string& where);

// Ground-truth masks from a simulator recording: GT/<episode>/masks/<object>.png.
std::vector<NamedMask> ground_truth_masks(const std::filesystem::path& episode_gt_dir);

// Writes masks as PNGs (and an overlay) into `dir` for a person to check.
void save_masks(const std::filesystem::path& dir, const std::vector<NamedMask>& masks, const cv::Mat& color_bgr);

}  // namespace histpol::perception
