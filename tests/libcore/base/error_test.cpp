// Error formatting: every context field shows up, and inner context wins when merging.
#include "libcore/base/error.hpp"

#include <gtest/gtest.h>

using histpol::Error;
using histpol::ErrorContext;

TEST(Error, MessageNamesFileFrameFieldAndHint) {
  Error e("quaternion is not unit (norm 1.7)", ErrorContext{"ep/tcp.npy", 12, "tcp_pose", "renormalise"});
  EXPECT_STREQ(e.what(),
               "quaternion is not unit (norm 1.7) [file: ep/tcp.npy, frame: 12, field: tcp_pose]; "
               "fix: renormalise");
  EXPECT_EQ(e.message(), "quaternion is not unit (norm 1.7)");
}

TEST(Error, PlainMessageHasNoBrackets) { EXPECT_STREQ(Error("boom").what(), "boom"); }

TEST(Error, WithContextFillsOnlyMissingFields) {
  Error inner("bad", ErrorContext{"", 3, "depth", ""});
  Error merged = inner.with_context(ErrorContext{"a.png", 9, "color", "re-record"});
  EXPECT_EQ(merged.context().file, "a.png");
  EXPECT_EQ(*merged.context().frame, 3);
  EXPECT_EQ(merged.context().field, "depth");
  EXPECT_EQ(merged.context().hint, "re-record");
}
