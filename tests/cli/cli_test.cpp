// The executable's contract: --version, help, usage errors exit 2 with usage on stderr,
// runtime failures exit 1 with one clear message, the ingest -> validate -> inspect chain, and
// what train --json reports.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "libcore/base/atomic_file.hpp"
#include "tests/support/run_command.hpp"
#include "tests/support/scratch.hpp"

namespace fs = std::filesystem;

namespace {

using Result = histpol::test::CommandResult;

Result run(const std::string& args) { return histpol::test::run_command(std::string(HISTPOL_BINARY_DIR) + "/bin/histpol " + args); }

fs::path scratch(const std::string& name) { return histpol::test::scratch_dir("cli_" + name); }

}  // namespace

TEST(Cli, VersionAndHelp) {
  const Result v = run("--version");
  EXPECT_EQ(v.code, 0);
  EXPECT_NE(v.out.find("histpol 0."), std::string::npos) << v.out;
  const Result h = run("help ingest");
  EXPECT_EQ(h.code, 0);
  EXPECT_NE(h.out.find("--skip-bad"), std::string::npos) << h.out;
  EXPECT_EQ(run("help").code, 0);
}

TEST(Cli, UsageErrorsExitTwoWithUsageOnStderr) {
  const Result unknown = run("frobnicate");
  EXPECT_EQ(unknown.code, 2);
  EXPECT_NE(unknown.err.find("unknown subcommand 'frobnicate'"), std::string::npos) << unknown.err;
  EXPECT_NE(unknown.err.find("Usage:"), std::string::npos);
  const Result flag = run("ingest sample_data/rise --out /tmp/x --no-such-flag");
  EXPECT_EQ(flag.code, 2);
  EXPECT_NE(flag.err.find("--no-such-flag"), std::string::npos) << flag.err;
  EXPECT_NE(flag.err.find("Usage:"), std::string::npos) << flag.err;
  EXPECT_EQ(run("ingest").code, 2) << "missing required arguments";
  EXPECT_EQ(run("help nosuch").code, 2);
}

TEST(Cli, RuntimeFailureExitsOneWithOneMessage) {
  const Result r = run("validate /nonexistent/store");
  EXPECT_EQ(r.code, 1);
  const Result i = run("inspect /nonexistent/store");
  EXPECT_EQ(i.code, 1);
  EXPECT_NE(i.err.find("not an episode store"), std::string::npos) << i.err;
  EXPECT_EQ(std::count(i.err.begin(), i.err.end(), '\n'), 1) << "exactly one line: " << i.err;
}

TEST(Cli, IngestValidateInspectChainOnSampleData) {
  const fs::path dir = scratch("chain");
  const std::string src = std::string(HISTPOL_SOURCE_DIR) + "/sample_data/rise";
  const Result ingest = run("ingest " + src + " --out " + (dir / "store").string() + " --quiet --json");
  ASSERT_EQ(ingest.code, 0) << ingest.err;
  EXPECT_NE(ingest.out.find("\"frames_written\": 19"), std::string::npos) << ingest.out;
  const Result validate = run("validate " + (dir / "store").string() + " --quiet");
  EXPECT_EQ(validate.code, 0) << validate.out;
  const Result inspect = run("inspect " + (dir / "store").string() + " --sheet " + (dir / "sheet.png").string());
  EXPECT_EQ(inspect.code, 0) << inspect.err;
  EXPECT_NE(inspect.out.find("scene_0002"), std::string::npos);
  EXPECT_GT(fs::file_size(dir / "sheet.png"), 10000u);
  // A store that violates an invariant: validate lists it and exits 1.
  const fs::path depth = dir / "store/episodes/scene_0001/cam_750612070851/depth/000003.png";
  fs::resize_file(depth, fs::file_size(depth) / 2);
  const Result broken = run("validate " + (dir / "store").string() + " --quiet");
  EXPECT_EQ(broken.code, 1);
  EXPECT_NE(broken.out.find("000003.png"), std::string::npos) << broken.out;
}

TEST(Cli, TrainExportDeployRefuseBadInputsWithOneMessage) {
  const fs::path dir = scratch("policy_stages");
  const Result train = run("train " + (dir / "nope").string() + " --policy hist-act --out " + (dir / "run").string());
  EXPECT_EQ(train.code, 1);
  EXPECT_NE(train.err.find("dataset.json"), std::string::npos) << train.err;
  EXPECT_EQ(run("train " + dir.string() + " --policy nosuch --out x").code, 2) << "unknown policy is a usage error";
  const Result exp = run("export " + dir.string() + " --out " + (dir / "bundle").string());
  EXPECT_EQ(exp.code, 1);
  EXPECT_NE(exp.err.find("pass a run directory made by histpol train"), std::string::npos) << exp.err;
  histpol::write_file_atomic(dir / "bundle.json", std::string("{\"format\": \"histpol-policy-bundle\", \"format_version\": 7}"));
  const Result dep = run("deploy " + dir.string() + " --robot sim:guess_easy --trials 1 --quiet");
  EXPECT_EQ(dep.code, 1);
  EXPECT_NE(dep.err.find("format version 7"), std::string::npos) << dep.err;
  EXPECT_EQ(std::count(dep.err.begin(), dep.err.end(), '\n'), 1) << dep.err;
}

TEST(Cli, DeployRefusesToRecordRolloutsOfTheAssistedGrasp) {
  const fs::path dir = scratch("assist_record");
  const Result r = run("deploy --scripted expert --robot sim:add_salt --trials 1 --grasp-assist-mm 30 --record " +
                       (dir / "store").string() + " --quiet");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("--record with --grasp-assist-mm"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir / "store"));
  EXPECT_EQ(run("deploy --scripted expert --robot sim:add_salt --grasp-assist-mm 101").code, 2) << "at most 100 mm";
}

TEST(Cli, DatasetWristCameraOfAStoreWithoutOneIsOneClearError) {
  const fs::path dir = scratch("wrist");
  const std::string src = std::string(HISTPOL_SOURCE_DIR) + "/sample_data/rise";
  ASSERT_EQ(run("ingest " + src + " --out " + (dir / "store").string() + " --quiet").code, 0);
  const Result r = run("dataset " + (dir / "store").string() + " --out " + (dir / "ds").string() + " --wrist-camera --quiet");
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("no wrist camera"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("histpol sim record --wrist"), std::string::npos) << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_FALSE(fs::exists(dir / "ds" / "dataset.json"));
  EXPECT_NE(run("help dataset").out.find("--wrist-camera"), std::string::npos);
}

// sim record says what its demonstrations hold beyond the decisions: closings on nothing (the
// world's slips here) and the demonstrations that failed, which dataset --successful-only drops.
TEST(Cli, SimRecordCountsTheEmptyClosingsAndNamesTheFailedDemonstrations) {
  const fs::path dir = scratch("record_slips");
  const std::string d = dir.string();
  const std::string base = "sim record --task swap_hard --episodes 3 --seed 0 --width 64 --height 48 --no-ground-truth ";
  const Result half = run(base + "--slip-probability 0.5 --out " + d + "/half --quiet --json");
  ASSERT_EQ(half.code, 0) << half.err;
  const nlohmann::json h = nlohmann::json::parse(half.out);
  EXPECT_GE(h.at("closings").get<int>(), 9);  // three picks per swap, and each slip is retried
  EXPECT_GE(h.at("empty_closings").get<int>(), 1);
  const int grasped = h.at("closings").get<int>() - h.at("empty_closings").get<int>();
  EXPECT_LE(grasped, 9) << half.out;  // at most the three picks of each swap take their toy
  if (h.at("failed_episodes").empty()) EXPECT_EQ(grasped, 9) << half.out;
  // At 1 every closing slips: four tries at the first toy, then the expert carries on empty.
  const Result all = run(base + "--slip-probability 1 --out " + d + "/all --quiet");
  ASSERT_EQ(all.code, 0) << all.err;
  EXPECT_NE(all.out.find("failed demonstrations (histpol dataset --successful-only leaves them out): episode_0000 "
                         "episode_0001 episode_0002"),
            std::string::npos)
      << all.out;
  fs::remove_all(dir);
}

TEST(Cli, TrainJsonListsTheConfigWarningsItAlsoPrintsOnStderr) {
  const fs::path dir = scratch("train_warnings");
  const std::string d = dir.string();
  ASSERT_EQ(run("sim record --task add_salt --episodes 2 --width 256 --height 192 --out " + d + "/rec --quiet").code, 0);
  ASSERT_EQ(run("ingest " + d + "/rec --out " + d + "/store --quiet").code, 0);
  ASSERT_EQ(run("track " + d + "/store --points-per-object 16 --quiet").code, 0);
  ASSERT_EQ(run("dataset " + d + "/store --out " + d + "/ds --val-frac 0.5 --image-width 64 --image-height 48 --quiet").code, 0);
  {
    // se3_augment moves a Markovian image policy's actions but not its image: one warning.
    std::ofstream(dir / "cfg.json") << R"({"train": {"se3_augment": true}})";
    const Result r = run("train " + d + "/ds --policy act --config " + d + "/cfg.json --steps 2 --out " + d + "/run --quiet --json");
    ASSERT_EQ(r.code, 0) << r.err;
    const nlohmann::json summary = nlohmann::json::parse(r.out);
    EXPECT_EQ(summary.at("steps"), 2);
    ASSERT_EQ(summary.at("warnings").size(), 1u) << r.out;
    const std::string warning = summary.at("warnings")[0];
    EXPECT_NE(warning.find("train.se3_warp_image"), std::string::npos) << warning;
    EXPECT_NE(r.err.find("warning: " + warning), std::string::npos) << r.err;
  }
  // The history-aware policy learns the shift from its tracks: no warning, an empty list.
  const Result r = run("train " + d + "/ds --policy hist-act --config " + d + "/cfg.json --steps 2 --out " + d + "/run_hist --quiet --json");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_TRUE(nlohmann::json::parse(r.out).at("warnings").empty()) << r.out;
  EXPECT_EQ(r.err.find("warning:"), std::string::npos) << r.err;
}
