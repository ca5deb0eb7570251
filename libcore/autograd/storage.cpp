// A caching pool keyed by block size. Shapes in a training loop mostly repeat exactly, but not
// always: a batch of point clouds or of track histories has a different size every step. So
// blocks above 64 KiB are rounded up to size classes (2^k x 1, 1.25, 1.5 or 1.75: at most 25 %
// slack) and a varying size still finds a block, and the cache is capped (kMaxCachedBytes): a
// freed block that would push it over the cap goes back to the system. Without both, every new
// size parked one more block, and a cloud training grew by ~100 MB per step.
#include "libcore/autograd/storage.hpp"

#include <algorithm>
#include <cstdlib>
#include <map>
#include <mutex>
#include <new>
#include <vector>

namespace histpol::ag {
namespace {

constexpr size_t kAlignment = 64;
constexpr size_t kSizeClassFrom = size_t{64} << 10;
constexpr int64_t kMaxCachedBytes = int64_t{4} << 30;

struct Pool {
  std::mutex mutex;
  std::map<size_t, std::vector<void*>> free_blocks;
  PoolStats stats;
};

Pool& pool() {
  // Leaked on purpose: tensors held by static objects may die after a function-local static.
  static Pool* p = new Pool();
  return *p;
}

// The block that serves a request of `bytes`: 64-byte granularity, then size classes.
size_t block_size(size_t bytes) {
  const size_t aligned = (std::max<size_t>(bytes, 1) + kAlignment - 1) / kAlignment * kAlignment;
  if (aligned <= kSizeClassFrom) return aligned;
  size_t power = kSizeClassFrom;
  while (power * 2 <= aligned) power *= 2;
  const size_t quarter = power / 4;
  return (aligned + quarter - 1) / quarter * quarter;  // power x {1, 1.25, 1.5, 1.75, 2}
}

}  // namespace

Storage::Storage(size_t bytes) : bytes_(bytes) {
  const size_t block = block_size(bytes);
  Pool& p = pool();
  {
    std::lock_guard<std::mutex> lock(p.mutex);
    auto it = p.free_blocks.find(block);
    if (it != p.free_blocks.end() && !it->second.empty()) {
      data_ = it->second.back();
      it->second.pop_back();
      p.stats.pool_hits++;
      p.stats.cached_bytes -= static_cast<int64_t>(block);
      return;
    }
    p.stats.system_allocations++;
  }
  data_ = std::aligned_alloc(kAlignment, block);
  if (data_ == nullptr) throw std::bad_alloc();
}

Storage::~Storage() {
  const size_t block = block_size(bytes_);
  Pool& p = pool();
  std::lock_guard<std::mutex> lock(p.mutex);
  if (p.stats.cached_bytes + static_cast<int64_t>(block) > kMaxCachedBytes) {
    std::free(data_);
    p.stats.released_blocks++;
    return;
  }
  p.free_blocks[block].push_back(data_);
  p.stats.cached_bytes += static_cast<int64_t>(block);
}

PoolStats pool_stats() {
  Pool& p = pool();
  std::lock_guard<std::mutex> lock(p.mutex);
  return p.stats;
}

void release_cached_memory() {
  Pool& p = pool();
  std::lock_guard<std::mutex> lock(p.mutex);
  for (auto& [size, blocks] : p.free_blocks) {
    for (void* b : blocks) std::free(b);
  }
  p.free_blocks.clear();
  p.stats.cached_bytes = 0;
}

}  // namespace histpol::ag
