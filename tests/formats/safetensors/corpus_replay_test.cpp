// Replays the committed fuzz corpus through the fuzz entry point: every input must be handled
// (parsed or rejected with histpol::Error) on every build, not only under libFuzzer.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <vector>

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size);

namespace {

TEST(SafetensorsFuzzCorpus, EveryInputIsParsedOrRejectedCleanly) {
  const std::filesystem::path dir = HISTPOL_SAFETENSORS_CORPUS;
  ASSERT_TRUE(std::filesystem::is_directory(dir)) << dir;
  int count = 0;
  for (const auto& entry : std::filesystem::directory_iterator(dir)) {
    if (!entry.is_regular_file()) continue;
    std::ifstream in(entry.path(), std::ios::binary);
    std::vector<uint8_t> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    EXPECT_NO_THROW(LLVMFuzzerTestOneInput(bytes.data(), bytes.size())) << entry.path();
    ++count;
  }
  EXPECT_GE(count, 20);
}

}  // namespace
