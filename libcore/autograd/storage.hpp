// Reference-counted tensor memory drawn from a size-keyed caching pool, so that a training step
// whose shapes repeat allocates nothing from the system after its first iteration, and one whose
// shapes vary (clouds, histories) reuses blocks of its size class within a bounded cache.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>

namespace histpol::ag {

class Storage {
 public:
  // Uninitialised memory of `bytes` bytes, 64-byte aligned, taken from the pool when possible.
  explicit Storage(size_t bytes);
  ~Storage();
  Storage(const Storage&) = delete;
  Storage& operator=(const Storage&) = delete;

  void* data() { return data_; }
  const void* data() const { return data_; }
  size_t bytes() const { return bytes_; }

 private:
  void* data_ = nullptr;
  size_t bytes_ = 0;
};

struct PoolStats {
  int64_t system_allocations = 0;  // blocks obtained from the system allocator (cache misses)
  int64_t pool_hits = 0;           // blocks served from the cache
  int64_t cached_bytes = 0;        // bytes parked in the cache right now
  int64_t released_blocks = 0;     // freed blocks returned to the system (the cache was full)
};

PoolStats pool_stats();
// Returns every cached block to the system (e.g. between differently-shaped workloads).
void release_cached_memory();

}  // namespace histpol::ag
