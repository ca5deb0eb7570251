// NPY: real numpy files of every numeric dtype and both byte orders, Fortran order, round trips,
// memory mapping, and clear errors on truncated or malformed files.
#include "formats/npy/npy.hpp"

#include <gtest/gtest.h>

#include <fstream>

#include "formats/npy/npy_mmap.hpp"
#include "libcore/base/atomic_file.hpp"
#include "libcore/base/error.hpp"
#include "tests/formats/test_paths.hpp"

using namespace histpol;
using histpol::test::fixture;

namespace {
void write_bytes(const std::filesystem::path& p, const std::string& bytes) {
  std::ofstream(p, std::ios::binary) << bytes;
}
}  // namespace

class NpyDtypes : public ::testing::TestWithParam<std::string> {};

TEST_P(NpyDtypes, ReadsNumpyFileInCOrder) {
  const std::string name = GetParam();
  npy::Array a = npy::read(fixture("plain_" + name + ".npy"));
  ASSERT_EQ(a.shape(), (std::vector<int64_t>{2, 3, 4}));
  const bool integer = name[0] == 'i' || name[0] == 'u';
  const auto v = a.values<double>();
  for (int i = 0; i < 24; ++i) EXPECT_DOUBLE_EQ(v[i], integer ? i : i * 0.25) << name << " element " << i;
}

INSTANTIATE_TEST_SUITE_P(AllNumeric, NpyDtypes,
                         ::testing::Values("f8_le", "f8_be", "f4_le", "f4_be", "f2_le", "i8_le", "i8_be",
                                           "i4_le", "i2_be", "i1_le", "u8_le", "u4_be", "u2_le", "u1_le"));

TEST(Npy, ReadsFortranOrderAsCOrder) {
  npy::Array a = npy::read(fixture("fortran_f8.npy"));
  EXPECT_TRUE(a.header.fortran_order);
  const auto v = a.values<double>();
  for (int i = 0; i < 24; ++i) EXPECT_DOUBLE_EQ(v[i], i * 0.5 - 3.0);
}

TEST(Npy, ReadsBoolAndZeroDimensional) {
  EXPECT_EQ(npy::read(fixture("plain_bool.npy")).values<int64_t>(), (std::vector<int64_t>{1, 0, 1}));
  npy::Array s = npy::read(fixture("scalar_f8.npy"));
  EXPECT_TRUE(s.shape().empty());
  EXPECT_EQ(s.values<double>(), std::vector<double>{2.5});
}

TEST(Npy, WriteMatchesNumpyBytes) {
  // numpy's own file for the same array must be byte-identical to ours.
  std::vector<double> v(24);
  for (int i = 0; i < 24; ++i) v[i] = i * 0.25;
  auto dir = test::scratch_dir("npy_write");
  npy::write<double>(dir / "ours.npy", {2, 3, 4}, v);
  EXPECT_EQ(read_file(dir / "ours.npy"), read_file(fixture("plain_f8_le.npy")));
}

TEST(Npy, RoundTripsInt64Exactly) {
  auto dir = test::scratch_dir("npy_i64");
  const std::vector<int64_t> v{1631270000000123, -5, (int64_t{1} << 62) + 1};
  npy::write<int64_t>(dir / "t.npy", {3}, v);
  EXPECT_EQ(npy::read(dir / "t.npy").values<int64_t>(), v);
}

TEST(Npy, MappedArrayReadsRowsWithoutLoading) {
  npy::MappedArray m(fixture("plain_f4_be.npy"));
  EXPECT_EQ(m.row_size(), 12);
  const auto row = m.row(1);
  EXPECT_DOUBLE_EQ(row[0], 12 * 0.25);
  EXPECT_DOUBLE_EQ(row[11], 23 * 0.25);
  EXPECT_THROW(m.row(2), Error);
}

TEST(Npy, TruncatedDataIsAClearError) {
  auto dir = test::scratch_dir("npy_trunc");
  std::string bytes = read_file(fixture("plain_f8_le.npy"));
  write_bytes(dir / "cut.npy", bytes.substr(0, bytes.size() - 5));
  try {
    npy::read(dir / "cut.npy");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("truncated"), std::string::npos) << e.what();
    EXPECT_EQ(e.context().file, (dir / "cut.npy").string());
  }
  EXPECT_THROW(npy::MappedArray(dir / "cut.npy"), Error);
  write_bytes(dir / "header.npy", bytes.substr(0, 20));
  EXPECT_THROW(npy::read(dir / "header.npy"), Error);
  write_bytes(dir / "magic.npy", "not numpy at all");
  EXPECT_THROW(npy::read(dir / "magic.npy"), Error);
}

TEST(Npy, ObjectArraysAreSentToThePickleReader) {
  try {
    npy::read(fixture("calib_intrinsics.npy"));
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("pickle"), std::string::npos);
  }
}

TEST(Npy, RejectsUnknownDtype) {
  EXPECT_THROW(npy::DType::parse("<U5"), Error);
  EXPECT_THROW(npy::DType::parse("<f3"), Error);
  EXPECT_EQ(npy::DType::parse(">i2").descr(), ">i2");
}
