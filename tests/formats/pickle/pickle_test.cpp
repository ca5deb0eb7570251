// Safe pickle reader on real numpy pickles (RISE calib dicts, RH20T transformed dicts, other
// protocols); refusal of code globals and truncation; writer round trips.
#include "formats/pickle/pickle.hpp"

#include <gtest/gtest.h>

#include <fstream>

#include "libcore/base/atomic_file.hpp"
#include "libcore/base/error.hpp"
#include "tests/formats/test_paths.hpp"

using namespace histpol;
using namespace histpol::pickle;
using histpol::test::fixture;

namespace {
Value::Ptr load_pkl(const std::string& name) {
  const std::string raw = read_file(fixture(name));
  return loads(std::span(reinterpret_cast<const uint8_t*>(raw.data()), raw.size()), name);
}
std::vector<double> ref_values() {
  std::vector<double> v(24);
  for (int i = 0; i < 24; ++i) v[i] = i * 0.5 - 3.0;
  return v;
}
}  // namespace

TEST(Pickle, ReadsRiseIntrinsicsDict) {
  auto d = load_npy(fixture("calib_intrinsics.npy"));
  ASSERT_EQ(d->type, Value::Type::kDict);
  const Value& k = d->at("750612070851");
  ASSERT_EQ(k.type, Value::Type::kArray);
  EXPECT_EQ(k.array->shape, (std::vector<int64_t>{3, 4}));
  const auto v = k.as_doubles();
  EXPECT_DOUBLE_EQ(v[0], 922.37);
  EXPECT_DOUBLE_EQ(v[2], 637.55);
  EXPECT_DOUBLE_EQ(v[6], 368.38);
  EXPECT_DOUBLE_EQ(d->at("043322070878").as_doubles()[5], 909.66);
}

TEST(Pickle, ReadsRiseExtrinsicsWithLeadingAxis) {
  auto d = load_npy(fixture("calib_extrinsics.npy"));
  const Value& e = d->at("750612070851");
  EXPECT_EQ(e.array->shape, (std::vector<int64_t>{1, 4, 4}));
  EXPECT_DOUBLE_EQ(e.as_doubles()[0], 2.0);
  EXPECT_DOUBLE_EQ(e.as_doubles()[15], 2.0);
}

TEST(Pickle, ReadsRh20tListsOfDictsAndIntKeys) {
  auto tcp = load_npy(fixture("rh20t_tcp_base.npy"));
  const Value& list = tcp->at("036422060215");
  ASSERT_EQ(list.items.size(), 3u);
  EXPECT_EQ(list.items[2]->at("timestamp").as_int(), 1631270000200);
  EXPECT_DOUBLE_EQ(list.items[2]->at("tcp").as_doubles()[0], 0.2);
  auto grip = load_npy(fixture("rh20t_gripper.npy"));
  const Value* entry = grip->at("036422060215").find(int64_t{1631270000100});
  ASSERT_NE(entry, nullptr);
  EXPECT_DOUBLE_EQ(entry->at("gripper_command").as_doubles()[0], 10.0);  // a numpy float64 scalar
  EXPECT_EQ(entry->at("gripper_info").items[0]->as_int(), 1);            // a numpy int64 scalar
  EXPECT_TRUE(entry->at("gripper_info").items[2]->boolean);
}

TEST(Pickle, ReadsMixedValuesByteOrdersAndFortran) {
  auto d = load_npy(fixture("mixed.npy"));
  EXPECT_EQ(d->at("name").as_string(), "cup");
  EXPECT_EQ(d->at("none").type, Value::Type::kNone);
  EXPECT_EQ(d->at("neg").as_int(), -7);
  EXPECT_EQ(d->at("big").as_int(), int64_t{1} << 40);
  EXPECT_EQ(d->at("bytes").text, std::string("\x00\x01", 2));
  EXPECT_EQ(d->at("tuple").items.size(), 3u);
  const auto ref = ref_values();
  const auto be = d->at("be").as_doubles();
  for (int i = 0; i < 24; ++i) EXPECT_FLOAT_EQ(be[i], ref[i]);
  EXPECT_EQ(d->at("f").as_doubles(), ref);
}

TEST(Pickle, ReadsProtocols2Through5) {
  for (const char* name : {"proto2.pkl", "proto4.pkl", "proto5.pkl"}) {
    auto d = load_pkl(name);
    EXPECT_EQ(d->at("k").as_doubles(), ref_values()) << name;
    EXPECT_EQ(d->at("s").as_string(), "text") << name;
    EXPECT_EQ(d->at("n").as_doubles(), (std::vector<double>{1, 2, 3})) << name;
  }
}

TEST(Pickle, RefusesCodeGlobalsWithoutExecuting) {
  try {
    load_pkl("evil.pkl");
    FAIL() << "a pickle calling os.system must be refused";
  } catch (const Error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("refusing pickle global"), std::string::npos) << what;
    EXPECT_NE(what.find("system"), std::string::npos) << what;
  }
}

TEST(Pickle, TruncatedStreamIsAnErrorAtEveryCut) {
  const std::string raw = read_file(fixture("rh20t_gripper.npy"));
  int errors = 0;
  for (size_t cut = 0; cut < raw.size(); cut += 7) {
    const std::string part = raw.substr(0, cut);
    auto dir = test::scratch_dir("pickle_cut");
    std::ofstream(dir / "c.npy", std::ios::binary) << part;
    try {
      load_npy(dir / "c.npy");
    } catch (const Error&) {
      ++errors;
    }
  }
  EXPECT_EQ(errors, static_cast<int>((raw.size() + 6) / 7));
}

TEST(Pickle, WriterRoundTripsThroughReader) {
  auto d = Value::dict();
  d->set(Value::of_string("750612070851"), Value::of_doubles({3, 4}, {1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12}));
  auto list = Value::list({Value::of_int(-3), Value::of_int(70000), Value::of_int(int64_t{1} << 41),
                           Value::of_float(0.125), Value::of_string("é"), Value::none(),
                           Value::of_bool(true)});
  d->set(Value::of_string("list"), list);
  d->set(Value::of_int(1631270000000), Value::tuple({Value::of_bytes(std::string(300, 'x'))}));
  auto dir = test::scratch_dir("pickle_rt");
  save_npy(dir / "d.npy", *d);
  auto back = load_npy(dir / "d.npy");
  EXPECT_EQ(back->at("750612070851").array->shape, (std::vector<int64_t>{3, 4}));
  EXPECT_EQ(back->at("750612070851").as_doubles()[11], 12);
  const auto& items = back->at("list").items;
  ASSERT_EQ(items.size(), 7u);
  EXPECT_EQ(items[0]->as_int(), -3);
  EXPECT_EQ(items[1]->as_int(), 70000);
  EXPECT_EQ(items[2]->as_int(), int64_t{1} << 41);
  EXPECT_EQ(items[3]->as_double(), 0.125);
  EXPECT_EQ(items[4]->as_string(), "é");
  EXPECT_EQ(items[5]->type, Value::Type::kNone);
  EXPECT_TRUE(items[6]->boolean);
  EXPECT_EQ(back->find(int64_t{1631270000000})->items[0]->text.size(), 300u);
}

TEST(Pickle, PlainNumericNpyLoadsAsArray) {
  auto v = load_npy(fixture("plain_f8_le.npy"));
  ASSERT_EQ(v->type, Value::Type::kArray);
  EXPECT_EQ(v->as_doubles().size(), 24u);
}
