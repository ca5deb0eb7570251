// Object selection on the first frame: prompt boxes / points through GrabCut, automatic table-top
// clustering, and clear errors for bad prompts.
#include "libcore/perception/object_selection.hpp"

#include <gtest/gtest.h>

#include <fstream>
#include <opencv2/imgproc.hpp>

#include "libcore/base/error.hpp"
#include "libcore/perception/auto_objects.hpp"
#include "tests/libcore/perception/synthetic_scene.hpp"
#include "tests/support/scratch.hpp"

using namespace histpol;
using namespace histpol::perception;

namespace {
double iou(const cv::Mat& a, const cv::Mat& b) {
  return static_cast<double>(cv::countNonZero((a > 0) & (b > 0))) / std::max(1, cv::countNonZero((a > 0) | (b > 0)));
}
cv::Rect bounding(const cv::Mat& mask) { return cv::boundingRect(mask > 0); }

std::filesystem::path write_json(const std::string& name, const std::string& text) {
  const auto p = histpol::test::scratch_root() / ("prompt_" + name + ".json");
  std::ofstream(p) << text;
  return p;
}
}  // namespace

TEST(ObjectSelection, PromptBoxSegmentsTheObject) {
  const test::SyntheticScene scene;
  cv::Mat color, depth, truth;
  scene.render(0, color, depth, &truth);
  const cv::Rect b = bounding(truth);
  ObjectPrompt p{"plate", cv::Rect(b.x - 6, b.y - 6, b.width + 12, b.height + 12), {}, {}};
  const NamedMask m = segment_prompt(p, color, depth, 1000.0, "frame0");
  EXPECT_GT(iou(m.mask, truth), 0.8);
  ObjectPrompt point_only{"plate", std::nullopt, {{b.x + b.width / 2, b.y + b.height / 2}}, {}};
  EXPECT_GT(iou(segment_prompt(point_only, color, depth, 1000.0, "frame0").mask, truth), 0.6);
}

TEST(ObjectSelection, AutoFindsTheObjectOnTheTable) {
  const test::SyntheticScene scene;
  cv::Mat color, depth, truth;
  scene.render(0, color, depth, &truth);
  const auto objects = auto_objects(depth, scene.camera(), 1000.0, scene.T_base_cam());
  ASSERT_FALSE(objects.empty());
  double best = 0;
  for (const auto& o : objects) best = std::max(best, iou(o.mask, truth));
  EXPECT_GT(best, 0.7);
  EXPECT_EQ(objects[0].name, "object_0");
  // Deterministic: the same frame gives the same objects.
  const auto again = auto_objects(depth, scene.camera(), 1000.0, scene.T_base_cam());
  ASSERT_EQ(again.size(), objects.size());
  EXPECT_EQ(cv::countNonZero(again[0].mask != objects[0].mask), 0);
}

TEST(ObjectSelection, BadPromptsAreClearErrors) {
  const test::SyntheticScene scene;
  cv::Mat color, depth, truth;
  scene.render(0, color, depth, &truth);
  ObjectPrompt outside{"cup", cv::Rect(300, 200, 60, 60), {}, {}};
  try {
    segment_prompt(outside, color, depth, 1000.0, "frame0");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("outside"), std::string::npos) << e.what();
    EXPECT_EQ(e.context().field, "cup");
  }
  cv::Mat holes = depth.clone();
  const cv::Rect b = bounding(truth);
  holes(cv::Rect(b.x - 10, b.y - 10, b.width + 20, b.height + 20)).setTo(0);
  ObjectPrompt in_hole{"plate", cv::Rect(b.x - 4, b.y - 4, b.width + 8, b.height + 8), {}, {}};
  EXPECT_THROW(segment_prompt(in_hole, color, holes, 1000.0, "frame0"), Error);

  EXPECT_THROW(read_prompts(write_json("noname", R"({"objects": [{"box": [1, 2, 3, 4]}]})")), Error);
  EXPECT_THROW(read_prompts(write_json("flat", R"({"objects": [{"name": "a", "box": [5, 5, 5, 9]}]})")), Error);
  EXPECT_THROW(read_prompts(write_json("dup", R"({"objects": [{"name": "a", "positive": [[1, 1]]}, {"name": "a", "positive": [[2, 2]]}]})")), Error);
  EXPECT_THROW(read_prompts(write_json("json", R"({"objects": [)")), Error);
  EXPECT_THROW(read_prompts(write_json("nothing", R"({"objects": [{"name": "a"}]})")), Error);

  // A recording removed before its store was tracked: the error names the masks folder and how
  // to get the ground truth back.
  const std::filesystem::path gone = test::scratch_root() / "recording_removed" / "episode_0007";
  try {
    ground_truth_masks(gone);
    FAIL();
  } catch (const Error& e) {
    EXPECT_EQ(e.context().file, (gone / "masks").string());
    EXPECT_NE(e.context().hint.find("--ground-truth DIR"), std::string::npos) << e.what();
    EXPECT_NE(e.context().hint.find("same seed and flags"), std::string::npos) << e.what();
  }
}

TEST(ObjectSelection, EpisodePromptsOverrideStorePrompts) {
  const auto f = read_prompts(write_json("merge", R"({"objects": [{"name": "cup", "box": [1, 1, 9, 9]}, {"name": "bowl", "positive": [[4, 4]]}],
      "episodes": {"ep1": {"objects": [{"name": "cup", "box": [2, 2, 8, 8]}, {"name": "lid", "positive": [[5, 5]]}]}}})"));
  const auto base = prompts_for(f, "ep0");
  ASSERT_EQ(base.size(), 2u);
  const auto ep1 = prompts_for(f, "ep1");
  ASSERT_EQ(ep1.size(), 3u);
  EXPECT_EQ(ep1[0].box->x, 2);
  EXPECT_EQ(ep1[2].name, "lid");
}
