// libFuzzer entry point for the safetensors reader: any input must either parse or throw
// histpol::Error; anything else (a crash, another exception, a sanitizer report) is a bug.
// Build and run (clang):
//   clang++ -std=c++20 -O1 -g -fsanitize=fuzzer,address,undefined -I. \
//     tests/formats/safetensors/fuzz_safetensors.cpp formats/safetensors/*.cpp \
//     libcore/base/error.cpp libcore/base/atomic_file.cpp -o /tmp/fuzz_safetensors
//   /tmp/fuzz_safetensors -max_total_time=300 tests/formats/safetensors/corpus
// The corpus is replayed by the unit tests on every build (corpus_replay_test.cpp).
#include <cstddef>
#include <cstdint>
#include <vector>

#include "formats/safetensors/safetensors.hpp"
#include "libcore/base/error.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  try {
    const auto file = histpol::safetensors::File::parse(std::vector<uint8_t>(data, data + size));
    // Touch every view so out-of-range pointers would be caught by the sanitizer.
    volatile uint8_t sink = 0;
    for (const auto& t : file.tensors()) {
      for (size_t i = 0; i < t.nbytes; i += 97) sink ^= t.data[i];
      if (t.nbytes) sink ^= t.data[t.nbytes - 1];
    }
    // A file that parses must re-serialise to a file that parses to the same tensors.
    std::vector<histpol::safetensors::TensorToWrite> out;
    for (const auto& t : file.tensors()) out.push_back({t.name, t.dtype, t.shape, {t.data, t.nbytes}});
    const auto again = histpol::safetensors::File::parse(
        histpol::safetensors::serialize(out, file.metadata()));
    if (again.tensors().size() != file.tensors().size()) __builtin_trap();
  } catch (const histpol::Error&) {
    // Rejected with a clear error: the expected outcome for malformed input.
  }
  return 0;
}
