// Policy configs: JSON round trip and errors that name the key.
#include <gtest/gtest.h>

#include <string>

#include "libcore/base/error.hpp"
#include "libcore/policy/policy_config.hpp"

namespace histpol::policy {
namespace {

PolicyConfig tracked() {
  PolicyConfig c;
  c.num_objects = 2;
  c.points_per_object = 5;
  return c;
}

// The error from_json raises for j, or "no error".
std::string config_error(const nlohmann::json& j) {
  try {
    PolicyConfig::from_json(j, "cfg.json");
  } catch (const Error& e) {
    return std::string(e.what());
  }
  return std::string("no error");
}

TEST(PolicyConfig, JsonRoundTrip) {
  PolicyConfig c = tracked();
  c.d_model = 64;
  c.track.history_window = 40;
  c.track.lag_fill = "hold";
  c.cnn_channels = {8, 16};
  const PolicyConfig back = PolicyConfig::from_json(c.to_json());
  EXPECT_EQ(back.to_json(), c.to_json());
  EXPECT_EQ(back.track.history_window, 40);
  EXPECT_EQ(back.track.lag_fill, "hold");
  // Bundles written before the key existed truncate, as they were trained.
  nlohmann::json old = c.to_json();
  old["track"].erase("lag_fill");
  EXPECT_EQ(PolicyConfig::from_json(old).track.lag_fill, "truncate");
}

TEST(PolicyConfig, ObjectPositionEncodingRoundTripsDefaultsAndIsChecked) {
  PolicyConfig c = tracked();
  c.track.object_position_encoding = "sinusoidal";
  EXPECT_EQ(PolicyConfig::from_json(c.to_json()).track.object_position_encoding, "sinusoidal");
  // Bundles written before the key existed encode positions linearly, as they were trained.
  nlohmann::json old = c.to_json();
  old["track"].erase("object_position_encoding");
  EXPECT_EQ(PolicyConfig::from_json(old).track.object_position_encoding, "linear");
  nlohmann::json bad = c.to_json();
  bad["track"]["object_position_encoding"] = "fourier";
  EXPECT_THROW(PolicyConfig::from_json(bad), Error);
  bad = c.to_json();
  bad["track"]["object_position"] = false;
  // sinusoidal without object_position must be refused
  EXPECT_NE(config_error(bad).find("track.object_position_encoding"), std::string::npos) << config_error(bad);
}

TEST(PolicyConfig, ObjectIdentityRoundTripsDefaultsOffAndIsTypeChecked) {
  PolicyConfig c = tracked();
  EXPECT_FALSE(c.track.object_identity);
  c.track.object_identity = true;
  EXPECT_TRUE(PolicyConfig::from_json(c.to_json()).track.object_identity);
  // Bundles written before the key existed have no slot embedding, as they were trained.
  nlohmann::json old = c.to_json();
  old["track"].erase("object_identity");
  EXPECT_FALSE(PolicyConfig::from_json(old).track.object_identity);
  nlohmann::json bad = c.to_json();
  bad["track"]["object_identity"] = "yes";
  EXPECT_NE(config_error(bad).find("track.object_identity"), std::string::npos) << config_error(bad);
}

TEST(PolicyConfig, ErrorsNameTheKey) {
  nlohmann::json j = tracked().to_json();
  j["d_modle"] = 3;
  EXPECT_NE(config_error(j).find("unknown config key 'd_modle'"), std::string::npos) << config_error(j);
  j = tracked().to_json();
  j["track"]["patch"] = 0;
  EXPECT_NE(config_error(j).find("track.patch"), std::string::npos) << config_error(j);
  j = tracked().to_json();
  j["heads"] = "four";
  EXPECT_NE(config_error(j).find("'heads' has the wrong type"), std::string::npos) << config_error(j);
  j = tracked().to_json();
  j["policy"] = "hist-rise";  // an image dataset cannot feed a cloud policy
  EXPECT_NE(config_error(j).find("obs"), std::string::npos) << config_error(j);
  j = tracked().to_json();
  j["num_objects"] = 0;  // a history-aware policy needs tracks
  EXPECT_NE(config_error(j).find("num_objects"), std::string::npos) << config_error(j);
  j = tracked().to_json();
  j["track"]["lag_fill"] = "pad";
  EXPECT_NE(config_error(j).find("track.lag_fill"), std::string::npos) << config_error(j);
}

}  // namespace
}  // namespace histpol::policy
