// RISE calibration chain: writing base-frame camera poses and reading them back through
// RISE's projector formula recovers them; missing pieces are clear errors.
#include "formats/rise/rise_layout.hpp"

#include <gtest/gtest.h>

#include "libcore/base/error.hpp"
#include "libcore/base/pose.hpp"
#include "tests/formats/test_paths.hpp"

using namespace histpol;

namespace {
Eigen::Matrix4d some_camera_pose() {
  Pose7 p;
  p << 0.9, 0.05, 0.6, 0.2, 0.7, -0.6, 0.3;
  return pose7_to_matrix(p);
}
}  // namespace

TEST(RiseCalibration, WriteReadRecoversBaseFramePoses) {
  const std::string global = "750612070851";
  Eigen::Matrix3d K;
  K << 461.2, 0, 318.8, 0, 461.2, 184.2, 0, 0, 1;
  Pose7 calib_tcp;
  calib_tcp << 0.5, 0.0, 0.17, 0.0, 0.0, 1.0, 0.0;
  auto calib = rise::make_calibration("1700000000000", {{global, K}}, {{global, some_camera_pose()}}, calib_tcp);
  auto dir = test::scratch_dir("rise_calib");
  rise::write_calibration(dir, calib);
  rise::Calibration back = rise::read_calibration(dir / "calib" / "1700000000000");
  EXPECT_TRUE(back.K.at(global).isApprox(K));
  const Eigen::Matrix4d T = rise::T_base_cam(back, global);
  EXPECT_LT((T - some_camera_pose()).norm(), 1e-9) << T;
}

TEST(RiseCalibration, MissingInhandCameraIsExplained) {
  rise::Calibration c;
  c.id = "x";
  c.T_cam_marker["750612070851"] = Eigen::Matrix4d::Identity();
  c.calib_tcp << 0, 0, 0, 1, 0, 0, 0;
  try {
    rise::T_base_cam(c, "750612070851");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("--inhand-serial"), std::string::npos) << e.what();
  }
}

TEST(RiseCalibration, MissingFileNamesIt) {
  auto dir = test::scratch_dir("rise_missing");
  try {
    rise::read_calibration(dir);
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(e.context().file.find("intrinsics.npy"), std::string::npos);
  }
}

TEST(Dahuan, PermillageConvertsToMetres) {
  EXPECT_DOUBLE_EQ(rise::dahuan_permillage_to_m(1000), 0.095);
  EXPECT_DOUBLE_EQ(rise::dahuan_permillage_to_m(rise::m_to_dahuan_permillage(0.04)), 0.04);
}
