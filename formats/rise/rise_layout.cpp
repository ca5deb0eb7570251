// RISE calibration (projector chain) and the RISE-layout episode writer.
#include "formats/rise/rise_layout.hpp"

#include <algorithm>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "formats/npy/npy.hpp"
#include "formats/pickle/pickle.hpp"
#include "libcore/base/atomic_file.hpp"
#include "libcore/base/error.hpp"
#include "libcore/base/pose.hpp"

namespace histpol::rise {
namespace fs = std::filesystem;
using pickle::Value;

Eigen::Matrix4d default_T_icam_tcp() {
  Eigen::Matrix4d T;
  T << 0, -1, 0, 0,  //
      1, 0, 0, 0.077,  //
      0, 0, 1, 0.2665,  //
      0, 0, 0, 1;
  return T;
}

Eigen::Matrix4d T_base_cam(const Calibration& calib, const std::string& serial, const std::string& inhand_serial,
                           const Eigen::Matrix4d& T_icam_tcp) {
  const auto cam = calib.T_cam_marker.find(serial);
  if (cam == calib.T_cam_marker.end())
    throw Error("camera " + serial + " has no extrinsics in calibration " + calib.id,
                ErrorContext{"calib/" + calib.id + "/extrinsics.npy", {}, serial, "re-run the calibration for this camera"});
  const auto icam = calib.T_cam_marker.find(inhand_serial);
  if (icam == calib.T_cam_marker.end())
    throw Error("calibration " + calib.id + " lacks the in-hand camera " + inhand_serial +
                    ", which RISE's projector chain needs",
                ErrorContext{"calib/" + calib.id + "/extrinsics.npy", {}, inhand_serial,
                             "pass --inhand-serial with the serial of the in-hand camera"});
  const Eigen::Matrix4d T_base_tcp = pose7_to_matrix(calib.calib_tcp);
  const Eigen::Matrix4d T_cam_base =
      cam->second * rigid_inverse(icam->second) * T_icam_tcp * rigid_inverse(T_base_tcp);
  return rigid_inverse(T_cam_base);
}

Calibration make_calibration(const std::string& id, const std::map<std::string, Eigen::Matrix3d>& K,
                             const std::map<std::string, Eigen::Matrix4d>& T_base_cam_by_serial,
                             const Eigen::Matrix<double, 7, 1>& T_base_tcp_calib, const std::string& inhand_serial,
                             const Eigen::Matrix4d& T_icam_tcp) {
  Calibration c;
  c.id = id;
  c.K = K;
  c.calib_tcp = T_base_tcp_calib;
  // Marker frame := base frame, so T_cam_marker = T_cam_base.
  for (const auto& [serial, T] : T_base_cam_by_serial)
    if (serial != inhand_serial) c.T_cam_marker[serial] = rigid_inverse(T);
  const Eigen::Matrix4d T_base_icam = pose7_to_matrix(T_base_tcp_calib) * rigid_inverse(T_icam_tcp);
  c.T_cam_marker[inhand_serial] = rigid_inverse(T_base_icam);
  if (!c.K.count(inhand_serial) && !K.empty()) c.K[inhand_serial] = K.begin()->second;
  return c;
}

namespace {

Eigen::Matrix3d intrinsics_from(const Value& v, const std::string& where) {
  const auto& shape = v.type == Value::Type::kArray ? v.array->shape : std::vector<int64_t>{};
  const auto values = v.as_doubles(where);
  Eigen::Matrix3d K;
  if (values.size() == 12 && (shape.empty() || shape.back() == 4)) {
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) K(r, c) = values[static_cast<size_t>(r * 4 + c)];
  } else if (values.size() == 9) {
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) K(r, c) = values[static_cast<size_t>(r * 3 + c)];
  } else {
    throw Error("intrinsics must be 3x3 or 3x4, found " + std::to_string(values.size()) + " values",
                in_file(where));
  }
  if (!(K(0, 0) > 0 && K(1, 1) > 0)) throw Error("intrinsics have non-positive focal lengths", in_file(where));
  return K;
}

Eigen::Matrix4d transform_from(const Value& v, const std::string& where) {
  const auto values = v.as_doubles(where);
  if (values.size() != 16)
    throw Error("extrinsic must hold a 4x4 matrix (optionally with a leading axis of 1), found " +
                    std::to_string(values.size()) + " values",
                in_file(where));
  Eigen::Matrix4d T;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) T(r, c) = values[static_cast<size_t>(r * 4 + c)];
  if (!T.allFinite()) throw Error("extrinsic holds NaN or Inf", in_file(where));
  return T;
}

Value::Ptr matrix_value(const Eigen::MatrixXd& M, std::vector<int64_t> shape) {
  std::vector<double> v;
  for (int r = 0; r < M.rows(); ++r)
    for (int c = 0; c < M.cols(); ++c) v.push_back(M(r, c));
  return Value::of_doubles(shape, v);
}

}  // namespace

Calibration read_calibration(const fs::path& calib_dir) {
  for (const char* f : {"intrinsics.npy", "extrinsics.npy", "tcp.npy"})
    if (!fs::exists(calib_dir / f))
      throw Error("missing calibration file", ErrorContext{(calib_dir / f).string(), {}, {},
                                                           "copy the calib/<ts>/ folder the episode's timestamp.txt names"});
  Calibration c;
  c.id = calib_dir.filename().string();
  const std::string intr_path = (calib_dir / "intrinsics.npy").string();
  auto intr = pickle::load_npy(calib_dir / "intrinsics.npy");
  if (intr->type != Value::Type::kDict) throw Error("intrinsics.npy must hold a dict serial -> K", in_file(intr_path));
  for (const auto& [k, v] : intr->entries) c.K[k->type == Value::Type::kInt ? std::to_string(k->integer) : k->text] =
      intrinsics_from(*v, intr_path);
  const std::string extr_path = (calib_dir / "extrinsics.npy").string();
  auto extr = pickle::load_npy(calib_dir / "extrinsics.npy");
  if (extr->type != Value::Type::kDict) throw Error("extrinsics.npy must hold a dict serial -> 4x4", in_file(extr_path));
  for (const auto& [k, v] : extr->entries)
    c.T_cam_marker[k->type == Value::Type::kInt ? std::to_string(k->integer) : k->text] = transform_from(*v, extr_path);
  const std::string tcp_path = (calib_dir / "tcp.npy").string();
  const auto tcp = pickle::load_npy(calib_dir / "tcp.npy")->as_doubles(tcp_path);
  if (tcp.size() < 7) throw Error("calibration tcp.npy must hold xyz + quaternion wxyz", in_file(tcp_path));
  for (int i = 0; i < 7; ++i) c.calib_tcp[i] = tcp[static_cast<size_t>(i)];
  if (!c.calib_tcp.allFinite() || std::abs(quaternion_norm(c.calib_tcp) - 1) > kUnitQuaternionTolerance)
    throw Error("calibration TCP quaternion is not unit", in_file(tcp_path));
  return c;
}

void write_calibration(const fs::path& root, const Calibration& calib) {
  const fs::path dir = root / "calib" / calib.id;
  fs::create_directories(dir);
  auto intr = Value::dict();
  for (const auto& [serial, K] : calib.K) {
    Eigen::Matrix<double, 3, 4> K34 = Eigen::Matrix<double, 3, 4>::Zero();
    K34.leftCols<3>() = K;
    intr->set(Value::of_string(serial), matrix_value(K34, {3, 4}));
  }
  pickle::save_npy(dir / "intrinsics.npy", *intr);
  auto extr = Value::dict();
  for (const auto& [serial, T] : calib.T_cam_marker) extr->set(Value::of_string(serial), matrix_value(T, {1, 4, 4}));
  pickle::save_npy(dir / "extrinsics.npy", *extr);
  std::vector<double> tcp(calib.calib_tcp.data(), calib.calib_tcp.data() + 7);
  npy::write<double>(dir / "tcp.npy", {7}, tcp);
}

EpisodeWriter::EpisodeWriter(fs::path episode_dir, std::string calib_id)
    : dir_(std::move(episode_dir)), calib_id_(std::move(calib_id)) {
  fs::create_directories(dir_);
  write_file_atomic(dir_ / "timestamp.txt", calib_id_ + "\n");
}

void EpisodeWriter::write_camera_frame(const std::string& serial, int64_t timestamp_ms, const cv::Mat& color_bgr,
                                       const cv::Mat& depth) {
  const fs::path cam = dir_ / ("cam_" + serial);
  if (std::find(serials_.begin(), serials_.end(), serial) == serials_.end()) {
    serials_.push_back(serial);
    fs::create_directories(cam / "color");
    fs::create_directories(cam / "depth");
    fs::create_directories(cam / "tcp");
    fs::create_directories(cam / "gripper_command");
    fs::create_directories(cam / "gripper_info");
  }
  if (color_bgr.type() != CV_8UC3 || depth.type() != CV_16UC1)
    throw Error("RISE frames need CV_8UC3 colour and CV_16UC1 depth", ErrorContext{cam.string(), timestamp_ms, {}, {}});
  const std::string name = std::to_string(timestamp_ms) + ".png";
  // No PNG parameters: OpenCV 4.6 then takes its speed path (SUB filter, Z_BEST_SPEED), about
  // 1.8x faster than any explicit compression level, for files ~35 % larger (measured in
  // docs/benchmarks.md#simulator).
  if (!cv::imwrite((cam / "color" / name).string(), color_bgr) || !cv::imwrite((cam / "depth" / name).string(), depth))
    throw Error("cannot write frame PNGs", ErrorContext{cam.string(), timestamp_ms, {}, "check free disk space"});
}

void EpisodeWriter::write_lowdim(int64_t timestamp_ms, const Eigen::Matrix<double, 7, 1>& tcp, double gripper_width_m,
                                 double gripper_command_m) {
  if (serials_.empty()) throw Error("write a camera frame before low-dimensional data", in_file(dir_.string()));
  const std::vector<double> pose(tcp.data(), tcp.data() + 7);
  const std::vector<double> command = {m_to_dahuan_permillage(gripper_command_m), 0.0, 0.0};
  const std::vector<double> info = {m_to_dahuan_permillage(gripper_width_m), 0.0, 0.0};
  const std::string name = std::to_string(timestamp_ms) + ".npy";
  for (const std::string& serial : serials_) {
    const fs::path cam = dir_ / ("cam_" + serial);
    // A recording is not an atomic unit (real recorders write frames as they come), so per-frame
    // files skip the fsync: two fsyncs per frame cost more than rendering it.
    npy::write<double>(cam / "tcp" / name, {7}, pose, /*durable=*/false);
    npy::write<double>(cam / "gripper_command" / name, {3}, command, /*durable=*/false);
    npy::write<double>(cam / "gripper_info" / name, {3}, info, /*durable=*/false);
  }
}

void EpisodeWriter::finish(const EpisodeMetadata& m) {
  nlohmann::json j;
  j["finish_time"] = m.finish_time_ms;
  j["rating"] = m.rating;
  if (!m.task.empty()) j["task"] = m.task;
  if (m.robot_start_time_ms) j["robot_start_time"] = *m.robot_start_time_ms;
  j["calib"] = calib_id_;
  write_file_atomic(dir_ / "metadata.json", j.dump(2) + "\n");
}

}  // namespace histpol::rise
