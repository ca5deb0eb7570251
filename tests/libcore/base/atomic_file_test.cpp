// Atomic publication: files and staged directories appear whole or not at all.
#include "libcore/base/atomic_file.hpp"

#include <gtest/gtest.h>

#include "libcore/base/error.hpp"
#include "tests/support/scratch.hpp"

namespace fs = std::filesystem;
using namespace histpol;

namespace {
fs::path fresh_dir(const std::string& name) { return test::scratch_dir(name); }
}  // namespace

TEST(AtomicFile, WritesAndReadsBack) {
  fs::path dir = fresh_dir("atomic");
  write_file_atomic(dir / "a.txt", std::string_view("hello"));
  EXPECT_EQ(read_file(dir / "a.txt"), "hello");
  write_file_atomic(dir / "a.txt", std::string_view("replaced"));
  EXPECT_EQ(read_file(dir / "a.txt"), "replaced");
  int entries = 0;
  for ([[maybe_unused]] auto& e : fs::directory_iterator(dir)) ++entries;
  EXPECT_EQ(entries, 1) << "no temporary file may be left behind";
}

TEST(AtomicFile, ReadMissingFileNamesIt) {
  try {
    read_file("/nonexistent/histpol.json");
    FAIL();
  } catch (const Error& e) {
    EXPECT_EQ(e.context().file, "/nonexistent/histpol.json");
  }
}

TEST(StagedDirectory, UncommittedStagingVanishes) {
  fs::path dir = fresh_dir("staged");
  {
    StagedDirectory staged(dir / "ep0");
    write_file_atomic(staged.path() / "x", std::string_view("1"));
    EXPECT_FALSE(fs::exists(dir / "ep0"));
  }
  EXPECT_FALSE(fs::exists(dir / "ep0"));
  EXPECT_TRUE(fs::is_empty(dir));
}

TEST(StagedDirectory, CommitPublishesAndStaleLeftoversAreRemoved) {
  fs::path dir = fresh_dir("staged2");
  {
    StagedDirectory staged(dir / "ep0");
    write_file_atomic(staged.path() / "x", std::string_view("1"));
    staged.commit();
  }
  EXPECT_EQ(read_file(dir / "ep0" / "x"), "1");
  fs::create_directories(dir / ".staging-ep1-999999");  // as left by a kill -9
  EXPECT_EQ(StagedDirectory::remove_stale(dir), 1);
  EXPECT_FALSE(fs::exists(dir / ".staging-ep1-999999"));
  EXPECT_TRUE(fs::exists(dir / "ep0"));
}
