// The anchor probe: each chunk step is counted under the object nearest the demonstrated TCP and
// the choice with the largest weight; a toy standing on a coaster makes either a right choice;
// the strips PNG has one band per episode (at most kMaxEpisodesDrawn) in the colour of each weight.
#include "trainers/src/anchor_probe.hpp"

#include <gtest/gtest.h>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "libcore/base/error.hpp"
#include "tests/support/scratch.hpp"

namespace histpol::trainers {
namespace {

// Objects: a coaster at (0.5, 0), a toy standing on it 1 cm off, and a second coaster 20 cm away.
const std::vector<std::string> kObjects{"coaster_0", "toy_0", "coaster_1"};
const std::vector<Eigen::Vector3d> kAt{{0.5, 0.0, 0.0}, {0.51, 0.0, 0.03}, {0.5, 0.2, 0.0}};

// A [H x 10] demonstrated chunk whose TCP is at (x, y) in every step.
std::vector<double> chunk_at(int H, double x, double y) {
  std::vector<double> t(static_cast<size_t>(H) * 10, 0.0);
  for (int k = 0; k < H; ++k) t[k * 10] = x, t[k * 10 + 1] = y, t[k * 10 + 2] = 0.1;
  return t;
}

// [H x 4] weights with `w` on choice c in every step and the rest spread evenly.
std::vector<float> weights_on(int H, int c, float w) {
  std::vector<float> v(static_cast<size_t>(H) * 4, (1.f - w) / 3.f);
  for (int k = 0; k < H; ++k) v[k * 4 + c] = w;
  return v;
}

TEST(AnchorProbe, CountsEachStepByTheNearestObjectAndTheLargestWeight) {
  const int H = 3;
  AnchorProbe probe(kObjects, H);
  // At the second coaster, chosen right; at the toy on coaster 0 (nearest: the toy), coaster 0
  // chosen, which is also there; far from every object, the second coaster chosen: wrong.
  probe.add("ep", 0, weights_on(H, 2, 0.7f).data(), chunk_at(H, 0.5, 0.21).data(), kAt);
  probe.add("ep", 1, weights_on(H, 0, 0.6f).data(), chunk_at(H, 0.512, 0.0).data(), kAt);
  probe.add("ep", 2, weights_on(H, 2, 0.9f).data(), chunk_at(H, 0.8, -0.3).data(), kAt);
  const AnchorChoiceSummary s = probe.summary();
  ASSERT_EQ(s.choices, (std::vector<std::string>{"coaster_0", "toy_0", "coaster_1", "none"}));
  EXPECT_EQ(s.total, 3 * H);
  EXPECT_EQ(s.steps[2][2], H);  // at coaster_1, chose it
  EXPECT_EQ(s.steps[1][0], H);  // nearest the toy, chose the coaster under it
  EXPECT_EQ(s.steps[3][2], H);  // at no object, chose coaster_1
  int64_t counted = 0;
  for (const auto& row : s.steps)
    for (int64_t v : row) counted += v;
  EXPECT_EQ(counted, s.total);
  EXPECT_NEAR(s.agreement, 2.0 / 3.0, 1e-12);
  EXPECT_NEAR(s.weight_on_demonstrated[2], 0.7, 1e-6);
  EXPECT_NEAR(s.weight_on_demonstrated[1], 0.4 / 3, 1e-6);  // the toy's share of the rest
  EXPECT_NEAR(s.weight_on_demonstrated[3], 0.1 / 3, 1e-6);
  EXPECT_EQ(s.weight_on_demonstrated[0], 0.0);  // never the nearest
  const auto j = s.to_json();
  EXPECT_EQ(j.at("steps"), 3 * H);
  EXPECT_EQ(j.at("by_demonstrated")[1].at("chosen").at("coaster_0"), H);
  EXPECT_EQ(j.at("at_object_m"), AnchorProbe::kAtObjectM);
}

TEST(AnchorProbe, AStepJustBeyondReachIsAtNoObject) {
  const int H = 1;
  AnchorProbe probe(kObjects, H);
  const double beyond = 0.2 + AnchorProbe::kAtObjectM + 1e-4,
               inside = 0.2 + AnchorProbe::kAtObjectM - 1e-4;
  probe.add("ep", 0, weights_on(H, 3, 0.8f).data(), chunk_at(H, 0.5, beyond).data(), kAt);
  probe.add("ep", 1, weights_on(H, 3, 0.8f).data(), chunk_at(H, 0.5, inside).data(), kAt);
  const AnchorChoiceSummary s = probe.summary();
  EXPECT_EQ(s.steps[3][3], 1);  // beyond: none, and none was chosen
  EXPECT_EQ(s.steps[2][3], 1);  // inside: coaster_1, and none was chosen
  EXPECT_NEAR(s.agreement, 0.5, 1e-12);
}

TEST(AnchorProbe, StripsHaveOneBandPerEpisodeInTheWeightsColours) {
  const int H = 2, episodes = AnchorProbe::kMaxEpisodesDrawn + 2, frames = 5;
  AnchorProbe probe(kObjects, H);
  for (int e = 0; e < episodes; ++e)
    for (int f = frames - 1; f >= 0; --f)  // out of order: drawn by frame
      probe.add("episode_" + std::to_string(e), f, weights_on(H, f % 4, 1.0f).data(),
                chunk_at(H, 0.5, 0.2).data(), kAt);
  const auto png = test::scratch_path("anchor_strips.png");
  probe.write_png(png);
  const cv::Mat img = cv::imread(png.string(), cv::IMREAD_COLOR);
  ASSERT_FALSE(img.empty());
  // The layout of write_png: 40 px header, then per band a 22 px title, two panels of 4 rows of
  // 12 px with 6 px between them, and 14 px after; cells 6 px wide from x = 100 (at most 900 px in
  // all).
  const int band = 22 + 2 * 4 * 12 + 6 + 14;
  EXPECT_EQ(img.rows, 40 + band * AnchorProbe::kMaxEpisodesDrawn);
  EXPECT_EQ(img.cols, std::max(720, 100 + 6 * frames + 20));  // at least the header's width
  cv::Mat levels(1, 256, CV_8UC1), colours;
  for (int i = 0; i < 256; ++i) levels.at<uint8_t>(0, i) = static_cast<uint8_t>(i);
  cv::applyColorMap(levels, colours, cv::COLORMAP_VIRIDIS);
  // Frame f puts all its weight on choice f % 4: that cell is the colour of 1, the others of 0.
  // A cell's corner is away from the red dot at its centre.
  for (int f = 0; f < frames; ++f)
    for (int c = 0; c < 4; ++c) {
      const cv::Vec3b px = img.at<cv::Vec3b>(40 + 22 + c * 12, 100 + f * 6);
      EXPECT_EQ(px, colours.at<cv::Vec3b>(0, c == f % 4 ? 255 : 0))
          << "frame " << f << " choice " << c;
    }
  // The red dot on the demonstrated choice (coaster_1, row 2) at the cell's centre.
  const cv::Vec3b dot = img.at<cv::Vec3b>(40 + 22 + 2 * 12 + 6, 100 + 3);
  EXPECT_GT(dot[2], 200);
  EXPECT_LT(dot[1], 60);
}

TEST(AnchorProbe, RefusesPositionsThatDoNotMatchItsObjects) {
  AnchorProbe probe(kObjects, 1);
  const std::vector<Eigen::Vector3d> two(kAt.begin(), kAt.begin() + 2);
  EXPECT_THROW(probe.add("ep", 0, weights_on(1, 0, 1.f).data(), chunk_at(1, 0.5, 0).data(), two),
               Error);
  EXPECT_THROW(AnchorProbe({}, 3), Error);
}

}  // namespace
}  // namespace histpol::trainers
