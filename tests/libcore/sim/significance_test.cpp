// Fisher's exact test against values computed exactly with rational arithmetic (Python's
// math.comb), including Fisher's tea-tasting table.
#include "libcore/sim/significance.hpp"

#include <gtest/gtest.h>

#include "libcore/base/error.hpp"

namespace histpol::sim {
namespace {

TEST(FisherExact, TeaTastingTable) {
  const FisherTest t = fisher_exact(3, 4, 1, 4);
  EXPECT_NEAR(t.two_sided, 0.4857142857142857, 1e-12);
  EXPECT_NEAR(t.greater, 0.24285714285714285, 1e-12);
  EXPECT_NEAR(t.less, 0.9857142857142857, 1e-12);
}

TEST(FisherExact, PolicyComparisonsOfTheResults) {
  // guess_hard openings, HistACT 26/28 against ACT 16/27 (docs/results.md).
  const FisherTest gh = fisher_exact(26, 28, 16, 27);
  EXPECT_NEAR(gh.two_sided, 0.004337123763337202, 1e-12);
  EXPECT_NEAR(gh.greater, 0.00374531035982027, 1e-12);
  // 16/20 against 2/20: far apart even at twenty trials.
  EXPECT_NEAR(fisher_exact(16, 20, 2, 20).two_sided, 1.6643814099924754e-05, 1e-15);
  // 66/100 against 53/100: one-sided 0.042, two-sided 0.084.
  const FisherTest close = fisher_exact(66, 100, 53, 100);
  EXPECT_NEAR(close.two_sided, 0.08359966389651113, 1e-12);
  EXPECT_NEAR(close.greater, 0.04179983194825557, 1e-12);
}

TEST(FisherExact, IsSymmetricAndDegenerateTablesGiveOne) {
  const FisherTest ab = fisher_exact(7, 20, 15, 20), ba = fisher_exact(15, 20, 7, 20);
  EXPECT_NEAR(ab.two_sided, ba.two_sided, 1e-12);
  EXPECT_NEAR(ab.less, ba.greater, 1e-12);
  EXPECT_DOUBLE_EQ(fisher_exact(0, 20, 0, 20).two_sided, 1.0);
  EXPECT_DOUBLE_EQ(fisher_exact(20, 20, 20, 20).greater, 1.0);
  EXPECT_DOUBLE_EQ(fisher_exact(0, 0, 3, 5).two_sided, 1.0);  // no trials on one side: no evidence
}

TEST(FisherExact, RejectsImpossibleCounts) {
  EXPECT_THROW(fisher_exact(5, 4, 1, 4), Error);
  EXPECT_THROW(fisher_exact(-1, 4, 1, 4), Error);
}

}  // namespace
}  // namespace histpol::sim
