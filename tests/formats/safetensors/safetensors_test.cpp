// safetensors round trips and the reader's rejection of malformed files.
#include "formats/safetensors/safetensors.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <filesystem>

#include "libcore/base/error.hpp"

namespace histpol::safetensors {
namespace {

std::span<const uint8_t> bytes_of(const void* p, size_t n) {
  return {static_cast<const uint8_t*>(p), n};
}

// A file image from a raw header string and buffer (header padded as given, not by us).
std::vector<uint8_t> image(const std::string& header, size_t buffer_bytes) {
  std::vector<uint8_t> out(8 + header.size() + buffer_bytes, 0);
  const uint64_t n = header.size();
  for (int i = 0; i < 8; ++i) out[i] = static_cast<uint8_t>(n >> (8 * i));
  std::memcpy(out.data() + 8, header.data(), header.size());
  return out;
}

std::string reject_message(std::vector<uint8_t> bytes, ReadOptions options = {}) {
  try {
    File::parse(std::move(bytes), options);
  } catch (const Error& e) {
    return e.message();
  }
  return "ACCEPTED";
}

TEST(Safetensors, RoundTripsEveryCommonDtypeWithMetadata) {
  const float f32[] = {1.5f, -2.0f, NAN, INFINITY, 0.0f, 3.25f};
  const double f64[] = {1e300, -0.5};
  const int64_t i64[] = {INT64_MIN, 7, INT64_MAX};
  const int32_t i32[] = {-1, 2};
  const uint8_t u8[] = {0, 255, 7};
  const uint16_t bf16[] = {float_to_bf16(1.0f), float_to_bf16(-3.0f)};
  const uint8_t boolean[] = {1, 0};
  const std::vector<TensorToWrite> tensors = {
      {"enc.w", Dtype::kF32, {2, 3}, bytes_of(f32, sizeof f32)},
      {"d", Dtype::kF64, {2}, bytes_of(f64, sizeof f64)},
      {"steps", Dtype::kI64, {3}, bytes_of(i64, sizeof i64)},
      {"ids", Dtype::kI32, {1, 2}, bytes_of(i32, sizeof i32)},
      {"img", Dtype::kU8, {3}, bytes_of(u8, sizeof u8)},
      {"half", Dtype::kBF16, {2}, bytes_of(bf16, sizeof bf16)},
      {"mask", Dtype::kBool, {2}, bytes_of(boolean, sizeof boolean)},
      {"scalar", Dtype::kF32, {}, bytes_of(f32, 4)},
      {"empty", Dtype::kF32, {0, 3}, {}},
  };
  const std::map<std::string, std::string> meta = {{"format", "pt"}, {"note", "quote \" and \xc3\xa9"}};
  const std::vector<uint8_t> file_bytes = serialize(tensors, meta);
  uint64_t n = 0;
  std::memcpy(&n, file_bytes.data(), 8);
  EXPECT_EQ(n % 8, 0u);  // data starts 8-byte aligned
  const File f = File::parse(file_bytes);
  EXPECT_EQ(f.metadata(), meta);
  ASSERT_EQ(f.tensors().size(), tensors.size());
  for (const auto& t : tensors) {
    const TensorView& v = f.at(t.name);
    EXPECT_EQ(v.dtype, t.dtype) << t.name;
    EXPECT_EQ(v.shape, t.shape) << t.name;
    ASSERT_EQ(v.nbytes, t.data.size()) << t.name;
    if (v.nbytes) {
      EXPECT_EQ(std::memcmp(v.data, t.data.data(), v.nbytes), 0) << t.name;
      EXPECT_EQ(reinterpret_cast<uintptr_t>(v.data) % 8 % dtype_size(v.dtype), 0u) << t.name;
    }
  }
  // Writer order: descending alignment, then name.
  EXPECT_EQ(f.tensors()[0].name, "d");
  EXPECT_EQ(f.tensors()[1].name, "steps");
  EXPECT_EQ(f.tensors().back().name, "mask");
}

TEST(Safetensors, WritesAndReadsFilesAtomically) {
  const auto path = std::filesystem::temp_directory_path() / "histpol_safetensors_rt.safetensors";
  const float v[] = {1, 2, 3};
  write(path, {{"x", Dtype::kF32, {3}, bytes_of(v, sizeof v)}});
  const File f = File::read(path);
  EXPECT_EQ(f.at("x").numel(), 3);
  std::filesystem::remove(path);
  EXPECT_THROW(File::read(path), Error);
}

TEST(Safetensors, Bf16RoundsToNearestEven) {
  EXPECT_EQ(float_to_bf16(1.0f), 0x3F80);
  EXPECT_EQ(bf16_to_float(float_to_bf16(3.140625f)), 3.140625f);
  // 1 + 2^-8 is exactly halfway between two bf16 values: ties go to the even one (1.0).
  EXPECT_EQ(float_to_bf16(1.00390625f), 0x3F80);
  EXPECT_EQ(float_to_bf16(1.01171875f), 0x3F82);  // 1 + 3*2^-8 rounds up to even
  EXPECT_TRUE(std::isnan(bf16_to_float(float_to_bf16(NAN))));
}

TEST(Safetensors, WriterRejectsBadInput) {
  const float v[] = {1, 2};
  EXPECT_THROW(serialize({{"a", Dtype::kF32, {3}, bytes_of(v, sizeof v)}}), Error);
  EXPECT_THROW(serialize({{"a", Dtype::kF32, {2}, bytes_of(v, sizeof v)},
                          {"a", Dtype::kF32, {2}, bytes_of(v, sizeof v)}}),
               Error);
  EXPECT_THROW(serialize({{"__metadata__", Dtype::kF32, {2}, bytes_of(v, sizeof v)}}), Error);
}

TEST(Safetensors, AcceptsAHandWrittenSpecFile) {
  const std::string h = R"({"b":{"dtype":"F32","shape":[1],"data_offsets":[4,8]},)"
                        R"("a":{"dtype":"I32","shape":[],"data_offsets":[0,4]}}  )";
  const File f = File::parse(image(h, 8));
  EXPECT_EQ(f.tensors()[0].name, "a");  // offset order, not header order
  EXPECT_EQ(f.tensors()[1].data - f.tensors()[0].data, 4);
}

struct BadCase {
  const char* why;
  std::string header;
  size_t buffer;
  const char* expect;  // substring of the error
};

TEST(Safetensors, RejectsMalformedFilesWithClearErrors) {
  const std::string t4 = R"("dtype":"F32","shape":[1])";
  const std::vector<BadCase> cases = {
      {"not an object", "[]", 0, "start with '{'"},
      {"truncated json", R"({"a":{)", 0, "malformed"},
      {"trailing garbage", R"({} x)", 0, "trailing"},
      {"duplicate name", "{\"a\":{" + t4 + R"(,"data_offsets":[0,4]},"a":{)" + t4 +
                             R"(,"data_offsets":[4,8]}})", 8, "duplicate"},
      {"metadata not strings", R"({"__metadata__":{"k":1}})", 0, "not a string"},
      {"unknown dtype", R"({"a":{"dtype":"F33","shape":[1],"data_offsets":[0,4]}})", 4, "dtype"},
      {"sub-byte dtype", R"({"a":{"dtype":"F4","shape":[2],"data_offsets":[0,1]}})", 1, "dtype"},
      {"negative dim", R"({"a":{"dtype":"F32","shape":[-1],"data_offsets":[0,4]}})", 4, "negative"},
      {"fractional dim", R"({"a":{"dtype":"F32","shape":[1.5],"data_offsets":[0,4]}})", 4, "non-integer"},
      {"one offset", "{\"a\":{" + t4 + R"(,"data_offsets":[0]}})", 4, "two non-negative"},
      {"reversed offsets", "{\"a\":{" + t4 + R"(,"data_offsets":[4,0]}})", 4, "end before"},
      {"byte count mismatch", "{\"a\":{" + t4 + R"(,"data_offsets":[0,8]}})", 8, "shape x dtype"},
      {"hole", "{\"a\":{" + t4 + R"(,"data_offsets":[4,8]}})", 8, "gap"},
      {"overlap", "{\"a\":{" + t4 + R"(,"data_offsets":[0,4]},"b":{)" + t4 +
                      R"(,"data_offsets":[0,4]}})", 4, "overlaps"},
      {"trailing bytes", "{\"a\":{" + t4 + R"(,"data_offsets":[0,4]}})", 12, "trailing bytes"},
      {"past the end", "{\"a\":{" + t4 + R"(,"data_offsets":[0,4]}})", 2, "past the end"},
      {"unknown field", "{\"a\":{" + t4 + R"(,"data_offsets":[0,4],"x":1}})", 4, "unknown field"},
      {"missing field", R"({"a":{"dtype":"F32","shape":[1]}})", 4, "lacks"},
      {"deep nesting", R"({"__metadata__":{"k":[[[[[[[[[[[[1]]]]]]]]]]]}})", 0, "nesting"},
      {"invalid utf-8", "{\"\xff\":{" + t4 + R"(,"data_offsets":[0,4]}})", 4, "UTF-8"},
      {"lone surrogate", R"({"\ud800":{)" + t4 + R"(,"data_offsets":[0,4]}})", 4, "surrogate"},
      {"shape overflow", R"({"a":{"dtype":"F64","shape":[4294967296,4294967296],"data_offsets":[0,8]}})",
       8, "overflowing"},
      {"entry not an object", R"({"a":5})", 0, "not an object"},
  };
  for (const BadCase& c : cases) {
    const std::string msg = reject_message(image(c.header, c.buffer));
    EXPECT_NE(msg.find(c.expect), std::string::npos) << c.why << ": got \"" << msg << "\"";
  }
}

TEST(Safetensors, RejectsBadHeaderLengths) {
  EXPECT_NE(reject_message({1, 2, 3}).find("shorter"), std::string::npos);
  std::vector<uint8_t> huge(16, 0);
  huge[7] = 0x7F;  // N ~ 9e18
  EXPECT_NE(reject_message(huge).find("exceeds the limit"), std::string::npos);
  EXPECT_NE(reject_message(image("{}", 0), ReadOptions{1}).find("exceeds the limit"),
            std::string::npos);
  std::vector<uint8_t> past = image("{}", 0);
  past[0] = 200;  // claims 200 header bytes, has 2
  EXPECT_NE(reject_message(past).find("runs past the end"), std::string::npos);
}

}  // namespace
}  // namespace histpol::safetensors
