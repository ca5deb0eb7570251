// A recycling allocator for the engine's small, short-lived objects (tensor control blocks,
// graph nodes, backward closures). Blocks are kept in per-size free lists and reused, so a
// training step whose graph repeats takes no memory from the system after its first iteration.
#pragma once

#include <cstddef>
#include <cstdint>
#include <new>
#include <type_traits>
#include <utility>

namespace histpol::ag {

void* small_alloc(size_t bytes);
void small_free(void* p, size_t bytes);
// Blocks ever obtained from operator new by small_alloc (its misses), for benchmarks.
int64_t small_alloc_misses();

// An STL allocator over small_alloc (for allocate_shared and containers).
template <class T>
struct RecyclingAllocator {
  using value_type = T;
  RecyclingAllocator() = default;
  template <class U>
  RecyclingAllocator(const RecyclingAllocator<U>&) {}  // NOLINT: rebinding
  T* allocate(size_t n) { return static_cast<T*>(small_alloc(n * sizeof(T))); }
  void deallocate(T* p, size_t n) { small_free(p, n * sizeof(T)); }
  template <class U>
  bool operator==(const RecyclingAllocator<U>&) const { return true; }
  template <class U>
  bool operator!=(const RecyclingAllocator<U>&) const { return false; }
};

}  // namespace histpol::ag
