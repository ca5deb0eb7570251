// Tensor storage, views and the caching pool.
#include <memory>
#include <vector>

#include <gtest/gtest.h>

#include "libcore/autograd/tensor.hpp"

namespace histpol::ag {
namespace {

TEST(Tensor, ReshapeSharesStorageAndInfersOneDimension) {
  Tensor t = Tensor::from_values({2, 3}, {1, 2, 3, 4, 5, 6});
  Tensor r = t.reshape({3, -1});
  EXPECT_EQ(r.shape(), (Shape{3, 2}));
  r.data<float>()[0] = 9;
  EXPECT_EQ(t.at(0), 9);
  EXPECT_THROW(t.reshape({4, 2}), Error);
}

TEST(Tensor, FlatViewAliasesASubRange) {
  Tensor t = Tensor::zeros({10});
  Tensor v = t.flat_view(4, {2, 3});
  v.fill(1);
  EXPECT_EQ(t.at(3), 0);
  EXPECT_EQ(t.at(4), 1);
  EXPECT_EQ(t.at(9), 1);
  EXPECT_THROW(t.flat_view(8, {3}), Error);
}

TEST(Tensor, WrongDtypeAccessThrows) {
  Tensor t = Tensor::zeros({2}, DType::kF64);
  EXPECT_THROW(t.data<float>(), Error);
  EXPECT_NO_THROW(t.data<double>());
}

TEST(Tensor, ConversionRoundTrips) {
  Tensor t = Tensor::from_values({3}, {1.5, -2, 3}, DType::kF64);
  EXPECT_EQ(t.to(DType::kF32).to(DType::kF64).to_vector(), t.to_vector());
}

TEST(StoragePool, RepeatedShapesAreServedFromTheCache) {
  { Tensor warm = Tensor::empty({1234, 7}); }
  const PoolStats before = pool_stats();
  for (int i = 0; i < 10; ++i) Tensor t = Tensor::empty({1234, 7});
  const PoolStats after = pool_stats();
  EXPECT_EQ(after.system_allocations, before.system_allocations);
  EXPECT_EQ(after.pool_hits - before.pool_hits, 10);
}

// A batch of clouds has a new size every step; a size within the same class must reuse the block
// (before, each new size parked one more block and a cloud training grew without bound).
TEST(StoragePool, NearbySizesShareABlockOfTheirSizeClass) {
  release_cached_memory();
  { Storage first(100'000); }
  const PoolStats before = pool_stats();
  for (size_t bytes : {100'500u, 104'000u, 110'000u, 114'688u}) Storage s(bytes);
  const PoolStats after = pool_stats();
  EXPECT_EQ(after.system_allocations, before.system_allocations);
  EXPECT_EQ(after.pool_hits - before.pool_hits, 4);
  { Storage larger(114'689); }  // the next class up
  EXPECT_EQ(pool_stats().system_allocations, before.system_allocations + 1);
}

TEST(StoragePool, TheCacheIsCappedAndReturnsTheExcessToTheSystem) {
  release_cached_memory();
  const PoolStats before = pool_stats();
  {
    // Never touched, so this costs address space only.
    std::vector<std::unique_ptr<Storage>> blocks;
    for (int i = 0; i < 6; ++i) blocks.push_back(std::make_unique<Storage>(size_t{1} << 30));
  }
  const PoolStats after = pool_stats();
  EXPECT_LE(after.cached_bytes, int64_t{4} << 30);
  EXPECT_GE(after.released_blocks - before.released_blocks, 2);
  release_cached_memory();
}

}  // namespace
}  // namespace histpol::ag
