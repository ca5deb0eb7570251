// Progress bar text: counts, rate and ETA formatting.
#include "libcore/base/progress.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <thread>

using histpol::format_duration;
using histpol::ProgressBar;

TEST(Progress, FormatsDurations) {
  EXPECT_EQ(format_duration(0), "0:00");
  EXPECT_EQ(format_duration(65), "1:05");
  EXPECT_EQ(format_duration(3723), "1:02:03");
  EXPECT_EQ(format_duration(-1), "--:--");
  EXPECT_EQ(format_duration(NAN), "--:--");
}

TEST(Progress, RenderShowsCountsUnitAndEta) {
  ProgressBar bar("ingest", 200, "frames", false);
  bar.add(50);
  const std::string line = bar.render();
  EXPECT_NE(line.find("50/200 frames"), std::string::npos) << line;
  EXPECT_NE(line.find("ETA"), std::string::npos) << line;
  EXPECT_NE(line.find("[######.................."), std::string::npos) << line;
}

TEST(Progress, CountsFromManyThreads) {
  ProgressBar bar("x", 0, "items", false);
  std::vector<std::thread> threads;
  for (int t = 0; t < 4; ++t)
    threads.emplace_back([&] {
      for (int i = 0; i < 1000; ++i) bar.add();
    });
  for (auto& t : threads) t.join();
  EXPECT_EQ(bar.done(), 4000);
}
