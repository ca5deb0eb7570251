// The colour model: an object of distinctive colour is found again where it moved, outside the
// pixels other objects explain; an object coloured like its surroundings gets no model; a colour
// that comes to fill the scene later stops counting as the object.
#include "libcore/perception/color_model.hpp"

#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>

namespace histpol::perception {
namespace {

const cv::Scalar kTable(62, 107, 156), kToy(47, 58, 208), kWall(120, 120, 120);  // BGR

cv::Mat scene_with(const cv::Point& toy, const cv::Scalar& toy_color, cv::Mat* mask = nullptr) {
  cv::Mat img(240, 320, CV_8UC3, kTable);
  cv::rectangle(img, {0, 0, 320, 60}, kWall, cv::FILLED);
  cv::circle(img, toy, 12, toy_color, cv::FILLED);
  if (mask) {
    *mask = cv::Mat::zeros(img.size(), CV_8U);
    cv::circle(*mask, toy, 12, 255, cv::FILLED);
  }
  return img;
}

cv::Point2f mean(const std::vector<cv::Point2f>& px) {
  cv::Point2f m(0, 0);
  for (const auto& p : px) m += p / static_cast<float>(px.size());
  return m;
}

TEST(ColorModel, FindsADistinctiveObjectWhereItMoved) {
  const ColorModelOptions opt;
  cv::Mat mask;
  const cv::Mat first = scene_with({80, 150}, kToy, &mask);
  const ColorModel model(color_grid(first, opt), mask, opt);
  ASSERT_TRUE(model.distinctive());
  const cv::Mat later = scene_with({230, 120}, kToy);
  const auto found = model.find(color_grid(later, opt), cv::Mat());
  ASSERT_FALSE(found.empty());
  EXPECT_NEAR(mean(found).x, 230, 3);
  EXPECT_NEAR(mean(found).y, 120, 3);
  EXPECT_TRUE(model.matches(color_grid(later, opt), 230, 120));
  EXPECT_FALSE(model.matches(color_grid(later, opt), 80, 150));
  // Where another object explains the pixels, nothing is found.
  cv::Mat exclude = cv::Mat::zeros(later.size(), CV_8U);
  cv::circle(exclude, {230, 120}, 20, 255, cv::FILLED);
  EXPECT_TRUE(model.find(color_grid(later, opt), exclude).empty());
}

TEST(ColorModel, ObjectsColouredLikeTheSceneGetNoModel) {
  const ColorModelOptions opt;
  cv::Mat mask;
  const cv::Mat first = scene_with({80, 150}, kTable + cv::Scalar(4, 4, 4), &mask);
  EXPECT_FALSE(ColorModel(color_grid(first, opt), mask, opt).distinctive());
}

TEST(ColorModel, ColoursTheSceneLearnsStopCountingAsTheObject) {
  const ColorModelOptions opt;
  cv::Mat mask;
  const cv::Mat first = scene_with({80, 150}, kToy, &mask);
  ColorModel model(color_grid(first, opt), mask, opt);
  ASSERT_TRUE(model.distinctive());
  // The toy's colour comes to fill most of the view away from the (excluded) toy, frame after
  // frame (the histograms are normalised: a colour counts against the object by its share).
  cv::Mat later = first.clone();
  cv::rectangle(later, {120, 0, 200, 240}, kToy, cv::FILLED);
  const cv::Mat grid = color_grid(later, opt);
  EXPECT_TRUE(model.matches(grid, 250, 130));
  cv::Mat exclude = cv::Mat::zeros(later.size(), CV_8U);
  cv::circle(exclude, {80, 150}, 20, 255, cv::FILLED);
  for (int i = 0; i < 20; ++i) model.update_scene(grid, exclude);
  EXPECT_FALSE(model.matches(grid, 250, 130));
}

}  // namespace
}  // namespace histpol::perception
