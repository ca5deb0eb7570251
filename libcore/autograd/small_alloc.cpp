// Size-class free lists (16-byte classes up to 4 KiB; larger blocks go straight to the heap).
#include "libcore/autograd/small_alloc.hpp"

#include <atomic>
#include <mutex>
#include <vector>

namespace histpol::ag {
namespace {

constexpr size_t kGranule = 16, kMaxSmall = 4096, kClasses = kMaxSmall / kGranule;

struct FreeLists {
  std::mutex mutex;
  std::vector<void*> lists[kClasses];
};

FreeLists& lists() {
  static FreeLists* l = new FreeLists();  // leaked: blocks may be freed during static teardown
  return *l;
}

std::atomic<int64_t> g_misses{0};

size_t size_class(size_t bytes) { return (bytes + kGranule - 1) / kGranule - 1; }

}  // namespace

void* small_alloc(size_t bytes) {
  if (bytes == 0) bytes = 1;
  if (bytes > kMaxSmall) return ::operator new(bytes);
  const size_t c = size_class(bytes);
  FreeLists& l = lists();
  {
    std::lock_guard<std::mutex> lock(l.mutex);
    if (!l.lists[c].empty()) {
      void* p = l.lists[c].back();
      l.lists[c].pop_back();
      return p;
    }
  }
  g_misses.fetch_add(1, std::memory_order_relaxed);
  return ::operator new((c + 1) * kGranule);
}

void small_free(void* p, size_t bytes) {
  if (p == nullptr) return;
  if (bytes == 0) bytes = 1;
  if (bytes > kMaxSmall) {
    ::operator delete(p);
    return;
  }
  FreeLists& l = lists();
  std::lock_guard<std::mutex> lock(l.mutex);
  l.lists[size_class(bytes)].push_back(p);
}

int64_t small_alloc_misses() { return g_misses.load(); }

}  // namespace histpol::ag
