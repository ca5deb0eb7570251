// The RISE / RH20T "image" layout (the paper's own data): reading its calibration and writing
// recordings in it (the simulator records through RiseEpisodeWriter so ingest reads it unchanged).
//
//   ROOT/calib/<calib_id>/intrinsics.npy   pickled dict serial -> 3x4 K (float64)
//   ROOT/calib/<calib_id>/extrinsics.npy   pickled dict serial -> (1,4,4) T_cam_marker (float64)
//   ROOT/calib/<calib_id>/tcp.npy          plain float64 [7]: calibration TCP, xyz + quat wxyz, base
//   ROOT/<episode>/timestamp.txt           first line: calib_id
//   ROOT/<episode>/metadata.json           finish_time (ms), rating, [task, robot_start_time (ms)]
//   ROOT/<episode>/cam_<serial>/color/<ms>.png          8-bit BGR
//   ROOT/<episode>/cam_<serial>/depth/<ms>.png          16-bit, depth_m = value / depth_scale
//   ROOT/<episode>/cam_<serial>/tcp/<ms>.npy            float64 [7] xyz + wxyz in the base frame
//   ROOT/<episode>/cam_<serial>/gripper_command/<ms>.npy  float64 [3], [0] = Dahuan permillage commanded
//   ROOT/<episode>/cam_<serial>/gripper_info/<ms>.npy     float64 [3], [0] = Dahuan permillage measured
//                                                         (optional; RH20T's name for the gripper's state)
//
// Base-frame extrinsics follow RISE's projector (dataset/projector.py):
//   T_cam_base = T_cam_marker[cam] * inv(T_cam_marker[inhand]) * T_icam_tcp * inv(T_base_tcp_calib)
#pragma once

#include <Eigen/Core>
#include <filesystem>
#include <map>
#include <optional>
#include <string>

#include <opencv2/core.hpp>

namespace histpol::rise {

// RISE's in-hand camera serial and hand-eye constant (INHAND_CAM, INHAND_CAM_TCP in
// RISE dataset/constants.py). T_icam_tcp maps TCP coordinates into in-hand camera coordinates.
inline const std::string kDefaultInhandSerial = "043322070878";
Eigen::Matrix4d default_T_icam_tcp();

// Dahuan AG-95: width_m = permillage / 1000 * 0.095 (RISE README, issue #8).
constexpr double kDahuanMaxWidthM = 0.095;
inline double dahuan_permillage_to_m(double permillage) { return permillage / 1000.0 * kDahuanMaxWidthM; }
inline double m_to_dahuan_permillage(double width_m) { return width_m / kDahuanMaxWidthM * 1000.0; }

struct Calibration {
  std::string id;                                   // folder name under calib/
  std::map<std::string, Eigen::Matrix3d> K;         // per serial, pixels
  std::map<std::string, Eigen::Matrix4d> T_cam_marker;
  Eigen::Matrix<double, 7, 1> calib_tcp;            // T_base_tcp at calibration: xyz + wxyz
};

// Base-frame pose of a (non in-hand) camera, by the projector chain above.
Eigen::Matrix4d T_base_cam(const Calibration& calib, const std::string& serial,
                           const std::string& inhand_serial = kDefaultInhandSerial,
                           const Eigen::Matrix4d& T_icam_tcp = default_T_icam_tcp());

// Builds a calibration whose projector chain yields the given base-frame camera poses.
// The marker frame is taken to be the base frame; the in-hand camera's extrinsic is derived
// from `T_base_tcp_calib` and the hand-eye constant.
Calibration make_calibration(const std::string& id,
                             const std::map<std::string, Eigen::Matrix3d>& K,
                             const std::map<std::string, Eigen::Matrix4d>& T_base_cam,
                             const Eigen::Matrix<double, 7, 1>& T_base_tcp_calib,
                             const std::string& inhand_serial = kDefaultInhandSerial,
                             const Eigen::Matrix4d& T_icam_tcp = default_T_icam_tcp());

// Reads ROOT/calib/<id>/ (pickled dicts through the safe unpickler).
Calibration read_calibration(const std::filesystem::path& calib_dir);
// Writes ROOT/calib/<id>/ as numpy would (np.save of a dict, pickle protocol 3).
void write_calibration(const std::filesystem::path& root, const Calibration& calib);

struct EpisodeMetadata {
  int64_t finish_time_ms = 0;
  int rating = 10;                                  // RH20T convention: rating >= 2 is success
  std::string task;
  std::optional<int64_t> robot_start_time_ms;       // frames before it are pre-loaded memory
};

// Writes one episode directory in the RISE layout, frame by frame (streams; holds no frames).
class EpisodeWriter {
 public:
  EpisodeWriter(std::filesystem::path episode_dir, std::string calib_id);

  // colour: CV_8UC3 BGR; depth: CV_16UC1 in the camera's depth units (mm for D400).
  void write_camera_frame(const std::string& serial, int64_t timestamp_ms, const cv::Mat& color_bgr,
                          const cv::Mat& depth);
  // tcp: xyz + quat wxyz in the base frame; written under every camera folder, as RISE does. The
  // gripper's command goes to gripper_command/ (what RISE records and trains on) and its
  // measured width to gripper_info/: a closing gripper stops on the object, short of its command.
  void write_lowdim(int64_t timestamp_ms, const Eigen::Matrix<double, 7, 1>& tcp, double gripper_width_m,
                    double gripper_command_m);
  void finish(const EpisodeMetadata& metadata);

 private:
  std::filesystem::path dir_;
  std::string calib_id_;
  std::vector<std::string> serials_;
};

}  // namespace histpol::rise
