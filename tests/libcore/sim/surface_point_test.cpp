// Oracle tracks' query-pixel rule: a pixel on its object is kept, one just off it moves to the
// nearest candidate pixel that shows the object, and a pixel with no such candidate has none.
#include "libcore/sim/surface_point.hpp"

#include <gtest/gtest.h>

namespace histpol::sim {
namespace {

// A 10 x 10 image: object 1 covers columns 5..9, object 0 the rest; the point is (u, v, 0).
std::optional<std::pair<int, Vec3>> two_halves(int u, int v) {
  if (u < 0 || v < 0 || u >= 10 || v >= 10) return std::nullopt;
  return std::make_pair(u >= 5 ? 1 : 0, Vec3(u, v, 0));
}

TEST(SurfacePoint, KeepsAPixelOnItsObject) {
  bool relocated = true;
  const auto hit = surface_point_near(two_halves, 1, 7.2, 3.4, {}, relocated);
  ASSERT_TRUE(hit);
  EXPECT_EQ(hit->second, Vec3(7, 3, 0)) << "the query pixel rounds to (7, 3)";
  EXPECT_FALSE(relocated);
}

TEST(SurfacePoint, MovesAnOffObjectPixelToTheNearestCandidateOnIt) {
  // The candidates are object 1's mask, with one pixel (4, 3) that actually shows object 0.
  const std::vector<cv::Point> mask = {{9, 9}, {4, 3}, {6, 3}, {5, 0}};
  bool relocated = false;
  const auto hit = surface_point_near(two_halves, 1, 3.0, 3.0, mask, relocated);
  ASSERT_TRUE(hit);
  EXPECT_EQ(hit->first, 1);
  EXPECT_EQ(hit->second, Vec3(6, 3, 0)) << "(4, 3) is nearer but shows the other object";
  EXPECT_TRUE(relocated);
}

TEST(SurfacePoint, HasNoPointWhenNoCandidateShowsTheObject) {
  bool relocated = true;
  EXPECT_FALSE(surface_point_near(two_halves, 1, 2.0, 2.0, {{1, 1}, {3, 3}}, relocated));
  EXPECT_FALSE(relocated);
}

}  // namespace
}  // namespace histpol::sim
