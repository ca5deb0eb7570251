// Tensor storage, views and the caching pool.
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

}  // namespace
}  // namespace histpol::ag
