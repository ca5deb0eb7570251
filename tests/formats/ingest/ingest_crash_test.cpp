// kill -9 during ingest: no half-written episode is ever visible, and re-running the same
// command completes the store.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <thread>

#include "formats/ingest/ingest.hpp"
#include "formats/store/store.hpp"
#include "formats/store/store_validate.hpp"
#include "tests/formats/ingest/rise_fixture.hpp"
#include "tests/formats/test_paths.hpp"

using namespace histpol;
namespace fs = std::filesystem;

TEST(IngestCrash, KillNineLeavesOnlyCompleteEpisodesAndRerunCompletes) {
  const auto dir = test::scratch_dir("ingest_kill");
  test::RiseFixture fx;
  fx.width = 320;
  fx.height = 240;
  fx.frames = 40;
  fx.write_calibration(dir / "src");
  constexpr int kEpisodes = 6;
  for (int e = 0; e < kEpisodes; ++e) fx.write_episode(dir / "src", "ep_" + std::to_string(e));
  ingest::IngestOptions o;
  o.source = dir / "src";
  o.out = dir / "store";
  o.progress = false;
  o.jobs = 1;

  const pid_t child = fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    try {
      ingest::run_ingest(o);
    } catch (...) {
      _exit(3);
    }
    _exit(0);
  }
  // Kill as soon as the first episode is published, i.e. in the middle of the next one.
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  while (std::chrono::steady_clock::now() < deadline) {
    if (fs::exists(dir / "store" / "manifest.json") && !store::Store::open(dir / "store").episode_names().empty()) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  kill(child, SIGKILL);
  int status = 0;
  waitpid(child, &status, 0);

  const auto partial = store::Store::open(dir / "store").episode_names();
  ASSERT_GE(partial.size(), 1u);
  if (partial.size() == static_cast<size_t>(kEpisodes)) GTEST_SKIP() << "ingest finished before the kill landed";
  const auto report = store::validate_store(dir / "store", {});
  EXPECT_TRUE(report.ok()) << "every visible episode must be complete: "
                           << (report.violations.empty() ? "" : report.violations[0].to_string());

  const auto rerun = ingest::run_ingest(o);
  EXPECT_EQ(rerun.episodes_already_present, static_cast<int>(partial.size()));
  EXPECT_EQ(rerun.episodes_written, kEpisodes - static_cast<int>(partial.size()));
  EXPECT_EQ(store::Store::open(dir / "store").episode_names().size(), static_cast<size_t>(kEpisodes));
  EXPECT_TRUE(store::validate_store(dir / "store", {}).ok());
  for (const auto& e : fs::directory_iterator(dir / "store" / "episodes"))
    EXPECT_NE(e.path().filename().string()[0], '.') << "staging leftovers are removed on re-run";
}
