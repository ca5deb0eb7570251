// A caching pool keyed by exact block size. Shapes in a training loop repeat exactly, so exact
// keys give a perfect hit rate without the fragmentation bookkeeping of a general allocator.
#include "libcore/autograd/storage.hpp"

#include <cstdlib>
#include <map>
#include <mutex>
#include <new>
#include <vector>

namespace histpol::ag {
namespace {

constexpr size_t kAlignment = 64;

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

size_t round_up(size_t bytes) { return (bytes + kAlignment - 1) / kAlignment * kAlignment; }

}  // namespace

Storage::Storage(size_t bytes) : bytes_(bytes) {
  const size_t block = round_up(bytes == 0 ? 1 : bytes);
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
  const size_t block = round_up(bytes_ == 0 ? 1 : bytes_);
  Pool& p = pool();
  std::lock_guard<std::mutex> lock(p.mutex);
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
