#pragma once
/// @file
/// @brief Calibration files of other tools, as stereo rigs: Kalibr camchain YAML (read), ROS
/// camera_info pairs (write; rig_file.hpp reads them) and OpenCV fisheye stereo FileStorage
/// YAML (write, and read with the image size taken from the file). basalt's calibration JSON
/// is in basalt_json.hpp (target f6d::json). Formats and parameter mapping: docs/rig_file.md.
///
/// Needs yaml-cpp (CMake target f6d::yaml), like rig_file.hpp. Readers return AnyStereoRig
/// with the camera model the file names; T_vehicle_left is the identity (none of these
/// formats stores a vehicle mounting) and writers do not store it.
///
/// Errors: a file that cannot be opened raises IoError; wrong content raises FormatError naming
/// the file and the key (missing key, unsupported camera or distortion model, wrong number of
/// values, a value that is not a finite number, a matrix that is not a rigid transform).
/// Writers raise InvalidArgument for a rig the format cannot hold (a camera model other than
/// kb4, non-finite numbers) and IoError when the file cannot be written; files are written
/// atomically (complete or not at all).
///
/// Threading: free functions without shared state; safe to call concurrently on distinct files.

#include <cmath>
#include <cstddef>
#include <filesystem>
#include <locale>
#include <sstream>
#include <string>
#include <type_traits>
#include <utility>
#include <variant>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "f6d/io/rig_file.hpp"

namespace f6d::io {

namespace detail::calib {

/// A 4x4 rigid transform from a YAML list of 4 rows of 4 numbers (Kalibr) or 16 numbers.
inline Eigen::Isometry3d readTransform4x4(const YAML::Node& n, const std::string& what,
                                          const std::string& path) {
  std::vector<double> v;
  if (n.IsSequence() && n.size() == 4 && n[0].IsSequence()) {
    for (std::size_t i = 0; i < 4; ++i) {
      const std::vector<double> row = numbers(n[i], what + "[" + std::to_string(i) + "]", path, 4);
      v.insert(v.end(), row.begin(), row.end());
    }
  } else {
    v = numbers(n, what, path, 16);
  }
  Eigen::Matrix4d M;
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j) M(i, j) = v[static_cast<std::size_t>(4 * i + j)];
  if (!((M.row(3) - Eigen::RowVector4d(0, 0, 0, 1)).cwiseAbs().maxCoeff() < 1e-9))
    throw FormatError(f6d::detail::concat("rig file '", path, "': '", what,
                                          "' is not a rigid transform (last row is not 0 0 0 1)"));
  const Eigen::Matrix3d R = M.topLeftCorner<3, 3>();
  requireRotation(R, what, path);
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = orthonormalize(R);
  T.translation() = M.topRightCorner<3, 1>();
  return T;
}

/// One camera of a Kalibr camchain: the f6d model it maps to and its parameters in f6d order.
struct KalibrCamera {
  std::string model;  ///< an f6d model name (Model::kName)
  std::vector<double> params;
  Size size;
};

inline std::string scalarString(const YAML::Node& n, const std::string& what,
                                const std::string& path) {
  if (!n.IsScalar())
    throw FormatError(f6d::detail::concat("rig file '", path, "': '", what, "' is not a string"));
  return n.as<std::string>();
}

inline KalibrCamera readKalibrCamera(const YAML::Node& cam, const std::string& name,
                                     const std::string& path) {
  if (!cam.IsMap())
    throw FormatError(f6d::detail::concat("rig file '", path, "': '", name, "' is not a map"));
  const std::string cm =
      scalarString(need(cam, "camera_model", path), name + ".camera_model", path);
  const std::string dm = cam["distortion_model"] ? scalarString(cam["distortion_model"],
                                                                name + ".distortion_model", path)
                                                 : std::string("none");
  const std::vector<double> in =
      numbers(need(cam, "intrinsics", path), name + ".intrinsics", path, cm == "ds" ? 6 : 0);
  std::vector<double> d;
  if (const YAML::Node dn = cam["distortion_coeffs"])
    d = numbers(dn, name + ".distortion_coeffs", path, 0);
  const std::vector<double> res =
      numbers(need(cam, "resolution", path), name + ".resolution", path, 2);
  if (!(res[0] >= 1 && res[1] >= 1 && res[0] == std::floor(res[0]) && res[1] == std::floor(res[1])))
    throw FormatError(f6d::detail::concat("rig file '", path, "': '", name,
                                          ".resolution' must be two positive integers"));
  KalibrCamera c;
  c.size = Size{static_cast<int>(res[0]), static_cast<int>(res[1])};
  auto wrongCount = [&](const char* key, std::size_t got, std::size_t expected) {
    return FormatError(f6d::detail::concat("rig file '", path, "': '", name, ".", key, "' has ",
                                           got, " numbers, expected ", expected, " for ", cm, "-",
                                           dm));
  };
  auto allZero = [&] {
    for (double x : d)
      if (x != 0.0) return false;
    return true;
  };
  if (cm == "pinhole") {
    if (in.size() != 4) throw wrongCount("intrinsics", in.size(), 4);
    if (dm == "equidistant") {
      if (d.size() != 4) throw wrongCount("distortion_coeffs", d.size(), 4);
      c.model = KannalaBrandt4<double>::kName;
      c.params = {in[0], in[1], in[2], in[3], d[0], d[1], d[2], d[3]};
    } else if (dm == "none" || (dm == "radtan" && allZero())) {
      c.model = Pinhole<double>::kName;
      c.params = in;
    } else if (dm == "radtan") {
      throw FormatError(f6d::detail::concat(
          "rig file '", path, "': '", name,
          "': pinhole-radtan (radial-tangential distortion) is not supported: f6d's pinhole "
          "model has no distortion (fx, fy, cx, cy); recalibrate with pinhole-equi or ds"));
    } else {
      throw FormatError(f6d::detail::concat("rig file '", path, "': '", name,
                                            ".distortion_model' '", dm,
                                            "' is not supported with camera_model pinhole "
                                            "(supported: equidistant, none)"));
    }
  } else if (cm == "ds") {
    if (dm != "none")
      throw FormatError(f6d::detail::concat("rig file '", path, "': '", name,
                                            ".distortion_model' '", dm,
                                            "' is not supported with camera_model ds (only none)"));
    // Kalibr: [xi, alpha, fu, fv, pu, pv]; f6d: (fx, fy, cx, cy, xi, alpha).
    c.model = DoubleSphere<double>::kName;
    c.params = {in[2], in[3], in[4], in[5], in[0], in[1]};
  } else {
    throw FormatError(f6d::detail::concat("rig file '", path, "': '", name, ".camera_model' '", cm,
                                          "' is not supported (supported: pinhole with "
                                          "equidistant or none, ds)"));
  }
  return c;
}

template <class Model>
AnyStereoRig kalibrRig(const KalibrCamera& l, const KalibrCamera& r, const std::string& lname,
                       const std::string& rname, const Eigen::Isometry3d& T_lr,
                       const std::string& path) {
  return makeRig(makeModel<Model>(l.params, lname, path), makeModel<Model>(r.params, rname, path),
                 l.size, T_lr, Eigen::Isometry3d::Identity(), path);
}

/// Numbers as text that reads back to the same double, whatever the global locale.
class NumberWriter {
 public:
  NumberWriter() {
    os_.imbue(std::locale::classic());
    os_.precision(17);
  }
  std::ostringstream& os() { return os_; }
  std::string str() const { return os_.str(); }
  /// "[a, b, c]" (the flow sequence ROS and OpenCV write).
  template <class Vec>
  void list(const Vec& v, std::size_t n) {
    os_ << "[";
    for (std::size_t i = 0; i < n; ++i) os_ << (i ? ", " : "") << v[i];
    os_ << "]";
  }

 private:
  std::ostringstream os_;
};

inline void requireFiniteRig(const StereoRig<KannalaBrandt4<double>>& rig, const char* format,
                             const std::string& path) {
  require(rig.left.params().allFinite() && rig.right.params().allFinite() &&
              rig.T_left_right.matrix().allFinite(),
          format, " '", path, "': the rig has numbers that are not finite");
  require(rig.image_size.width > 0 && rig.image_size.height > 0, format, " '", path,
          "': the rig's image size must be positive");
  require(rig.baseline() > 0, format, " '", path, "': the rig has no baseline");
}

/// Rectification rotations of a rig (x_rect = R_i x_cam_i) whose rectified x axis runs along
/// the baseline: R1 t = (|t|, 0, 0) with t the right centre in the left frame, R2 = R1 R_lr.
/// The rectified z axis is the mean optical axis made orthogonal to the baseline.
inline void rectifyingRotations(const Eigen::Isometry3d& T_lr, Eigen::Matrix3d& R1,
                                Eigen::Matrix3d& R2) {
  const Eigen::Vector3d x = T_lr.translation().normalized();
  Eigen::Vector3d z = Eigen::Vector3d::UnitZ() + T_lr.linear().col(2);
  z -= z.dot(x) * x;
  if (!(z.norm() > 1e-6)) {  // optical axes along the baseline: any perpendicular
    Eigen::Vector3d a = Eigen::Vector3d::Zero();
    Eigen::Index i = 0;
    x.cwiseAbs().minCoeff(&i);
    a[i] = 1;
    z = a - a.dot(x) * x;
  }
  z.normalize();
  const Eigen::Vector3d y = z.cross(x);
  R1.row(0) = x.transpose();
  R1.row(1) = y.transpose();
  R1.row(2) = z.transpose();
  R2 = R1 * T_lr.linear();
}

template <class Model>
constexpr bool isKb4() {
  return std::is_same_v<decltype(std::declval<const Model&>().template cast<double>()),
                        KannalaBrandt4<double>>;
}

}  // namespace detail::calib

/// Reads a Kalibr camchain YAML (camchain.yaml / camchain-imucam.yaml) as a stereo rig of cameras
/// `cam<left>` and `cam<right>`.
///
/// Camera models: pinhole + equidistant -> KannalaBrandt4 (intrinsics [fu, fv, pu, pv],
/// distortion_coeffs [k1, k2, k3, k4]); pinhole + none (or radtan with all coefficients zero)
/// -> Pinhole; ds + none -> DoubleSphere (Kalibr's intrinsics [xi, alpha, fu, fv, pu, pv]
/// become f6d's (fx, fy, cx, cy, xi, alpha)). pinhole + radtan with distortion, omni, eucm and
/// other models raise FormatError. Both cameras must map to the same model and resolution.
///
/// Pose: T_cn_cnm1 of cam n maps cam n-1 coordinates to cam n; the product over
/// n = left+1 .. right is T_right_left, and T_left_right is its inverse. Where a camera lacks
/// T_cn_cnm1, T_cam_imu of both cameras is used instead (T_right_left = T_right_imu
/// T_left_imu^-1). Rotations are checked (|R R^T - I| < 1e-4) and made exactly orthonormal.
/// @param left, right camera indices, 0 <= left < right (InvalidArgument otherwise)
inline AnyStereoRig readKalibrCamchain(const std::string& path, int left = 0, int right = 1) {
  require(left >= 0 && right > left, "readKalibrCamchain '", path,
          "': camera indices must satisfy 0 <= left < right, got ", left, ", ", right);
  const YAML::Node root = detail::parseYaml(detail::readText(path), path);
  auto camName = [](int i) { return "cam" + std::to_string(i); };
  const std::string lname = camName(left), rname = camName(right);
  const detail::calib::KalibrCamera l =
      detail::calib::readKalibrCamera(detail::need(root, lname, path), lname, path);
  const detail::calib::KalibrCamera r =
      detail::calib::readKalibrCamera(detail::need(root, rname, path), rname, path);
  if (l.model != r.model)
    throw FormatError(f6d::detail::concat("rig file '", path, "': ", lname, " (", l.model, ") and ",
                                          rname, " (", r.model,
                                          ") map to different camera models; a stereo rig needs "
                                          "one model"));
  if (l.size != r.size)
    throw FormatError(f6d::detail::concat("rig file '", path, "': resolutions of ", lname, " (",
                                          l.size.width, "x", l.size.height, ") and ", rname, " (",
                                          r.size.width, "x", r.size.height, ") differ"));
  bool chain = true;
  for (int n = left + 1; n <= right; ++n) {
    const YAML::Node cam = detail::need(root, camName(n), path);
    if (!cam.IsMap() || !cam["T_cn_cnm1"]) chain = false;
  }
  Eigen::Isometry3d T_rl = Eigen::Isometry3d::Identity();
  if (chain) {
    for (int n = left + 1; n <= right; ++n)
      T_rl = detail::calib::readTransform4x4(root[camName(n)]["T_cn_cnm1"],
                                             camName(n) + ".T_cn_cnm1", path) *
             T_rl;
  } else {
    const YAML::Node lc = root[lname], rc = root[rname];
    if (!lc["T_cam_imu"] || !rc["T_cam_imu"])
      throw FormatError(
          f6d::detail::concat("rig file '", path, "': no pose between ", lname, " and ", rname,
                              ": missing key 'T_cn_cnm1' (and 'T_cam_imu' is not given for both)"));
    const Eigen::Isometry3d T_l_imu =
        detail::calib::readTransform4x4(lc["T_cam_imu"], lname + ".T_cam_imu", path);
    const Eigen::Isometry3d T_r_imu =
        detail::calib::readTransform4x4(rc["T_cam_imu"], rname + ".T_cam_imu", path);
    T_rl = T_r_imu * T_l_imu.inverse();
  }
  const Eigen::Isometry3d T_lr = T_rl.inverse();
  if (l.model == KannalaBrandt4<double>::kName)
    return detail::calib::kalibrRig<KannalaBrandt4<double>>(l, r, lname, rname, T_lr, path);
  if (l.model == DoubleSphere<double>::kName)
    return detail::calib::kalibrRig<DoubleSphere<double>>(l, r, lname, rname, T_lr, path);
  return detail::calib::kalibrRig<Pinhole<double>>(l, r, lname, rname, T_lr, path);
}

/// Reads OpenCV's fisheye stereo FileStorage YAML like readOpenCvFisheyeStereo(path, size),
/// with the image size from the file's `image_width` and `image_height` (as
/// writeOpenCvFisheyeStereo writes them). FormatError when the file has no image size.
inline AnyStereoRig readOpenCvFisheyeStereo(const std::string& path) {
  const YAML::Node root = detail::parseYaml(detail::readText(path), path);
  if (!root["image_width"] || !root["image_height"])
    throw FormatError(f6d::detail::concat(
        "rig file '", path,
        "': missing key 'image_width'/'image_height' (OpenCV's stereoCalibrate output does not "
        "store the image size: pass it to readOpenCvFisheyeStereo(path, size))"));
  const double w = detail::toDouble(root["image_width"], "image_width", path);
  const double h = detail::toDouble(root["image_height"], "image_height", path);
  if (!(w >= 1 && h >= 1 && w == std::floor(w) && h == std::floor(h) && w < 1e9 && h < 1e9))
    throw FormatError(f6d::detail::concat(
        "rig file '", path, "': image_width and image_height must be positive integers"));
  return readOpenCvFisheyeStereo(path, Size{static_cast<int>(w), static_cast<int>(h)});
}

/// Options of writeRosCameraInfoPair.
struct RosCameraInfoOptions {
  std::string left_name = "left";    ///< camera_name of the left file
  std::string right_name = "right";  ///< camera_name of the right file
  /// Focal length (px) of the rectified pinhole images in projection_matrix; <= 0: the mean of
  /// the four focal lengths of the rig. The principal point of the rectified images is the
  /// image centre ((w - 1) / 2, (h - 1) / 2).
  double rectified_focal = 0;
};

/// Writes a KannalaBrandt4 rig as a pair of ROS camera_info YAML files, as the ROS stereo
/// calibrator lays them out: image_width, image_height, camera_name, camera_matrix,
/// distortion_model `equidistant` (ROS's name for the KB4 fisheye model),
/// distortion_coefficients (k1..k4), rectification_matrix and projection_matrix, numbers with 17
/// significant digits. The pose goes into the rectification: R1 takes the baseline to the
/// rectified x axis, R2 = R1 R_left_right, and the right projection matrix has
/// P(0,3) = -f' baseline, so readRosCameraInfoPair gives back T_left_right. T_vehicle_left is
/// not stored. Each file is written atomically; both are complete on disk before either
/// replaces its destination.
/// Throws InvalidArgument for a camera model other than kb4 (readRosCameraInfoPair reads no
/// other) or non-finite numbers, IoError when a file cannot be written.
inline void writeRosCameraInfoPair(const std::string& left_path, const std::string& right_path,
                                   const StereoRig<KannalaBrandt4<double>>& rig,
                                   const RosCameraInfoOptions& options = {}) {
  detail::calib::requireFiniteRig(rig, "ROS camera_info", left_path);
  Eigen::Matrix3d R[2];
  detail::calib::rectifyingRotations(rig.T_left_right, R[0], R[1]);
  const auto& pl = rig.left.params();
  const auto& pr = rig.right.params();
  double f = options.rectified_focal;
  if (!(f > 0)) f = 0.25 * (pl[0] + pl[1] + pr[0] + pr[1]);
  require(std::isfinite(f), "ROS camera_info '", left_path, "': rectified focal is not finite");
  const double pcx = 0.5 * (rig.image_size.width - 1), pcy = 0.5 * (rig.image_size.height - 1);
  const double b = rig.baseline();
  std::string text[2];
  for (int c = 0; c < 2; ++c) {
    const auto& p = c == 0 ? pl : pr;
    detail::calib::NumberWriter w;
    auto& os = w.os();
    os << "image_width: " << rig.image_size.width << "\n";
    os << "image_height: " << rig.image_size.height << "\n";
    os << "camera_name: " << (c == 0 ? options.left_name : options.right_name) << "\n";
    os << "camera_matrix:\n  rows: 3\n  cols: 3\n  data: ";
    const double K[9] = {p[0], 0, p[2], 0, p[1], p[3], 0, 0, 1};
    w.list(K, 9);
    os << "\ndistortion_model: equidistant\n";
    os << "distortion_coefficients:\n  rows: 1\n  cols: 4\n  data: ";
    const double D[4] = {p[4], p[5], p[6], p[7]};
    w.list(D, 4);
    os << "\nrectification_matrix:\n  rows: 3\n  cols: 3\n  data: ";
    double Rr[9];
    for (int i = 0; i < 9; ++i) Rr[i] = R[c](i / 3, i % 3);
    w.list(Rr, 9);
    os << "\nprojection_matrix:\n  rows: 3\n  cols: 4\n  data: ";
    const double P[12] = {f, 0, pcx, c == 0 ? 0.0 : -f * b, 0, f, pcy, 0, 0, 0, 1, 0};
    w.list(P, 12);
    os << "\n";
    text[c] = w.str();
  }
  AtomicFileWriter lf(left_path, false);
  AtomicFileWriter rf(right_path, false);
  lf.stream() << text[0] << std::flush;
  rf.stream() << text[1] << std::flush;
  if (!lf.stream() || !rf.stream())
    throw IoError(f6d::detail::concat("cannot write '", !lf.stream() ? left_path : right_path,
                                      "': write failed (disk full?)"));
  lf.commit();
  rf.commit();
}

/// Writes a KannalaBrandt4 rig as OpenCV fisheye stereo FileStorage YAML (`%YAML:1.0`): K1, D1,
/// K2, D2, R, T as !!opencv-matrix (3x3, 4x1, 3x3, 4x1, 3x3, 3x1, dt: d) with
/// x_right = R x_left + T, as cv::fisheye::stereoCalibrate returns them, and image_width,
/// image_height. Readable by cv::FileStorage, by readOpenCvFisheyeStereo(path, size) and by
/// readOpenCvFisheyeStereo(path). Numbers have 17 significant digits; the file is written
/// atomically; T_vehicle_left is not stored.
/// Throws InvalidArgument for a camera model other than kb4 or non-finite numbers, IoError
/// when the file cannot be written.
inline void writeOpenCvFisheyeStereo(const std::string& path,
                                     const StereoRig<KannalaBrandt4<double>>& rig) {
  detail::calib::requireFiniteRig(rig, "OpenCV fisheye stereo", path);
  const Eigen::Isometry3d T_rl = rig.T_left_right.inverse();
  detail::calib::NumberWriter w;
  auto& os = w.os();
  auto matrix = [&](const char* key, const double* data, int rows, int cols) {
    os << key << ": !!opencv-matrix\n   rows: " << rows << "\n   cols: " << cols
       << "\n   dt: d\n   data: ";
    w.list(data, static_cast<std::size_t>(rows * cols));
    os << "\n";
  };
  os << "%YAML:1.0\n---\n";
  os << "image_width: " << rig.image_size.width << "\n";
  os << "image_height: " << rig.image_size.height << "\n";
  for (int c = 0; c < 2; ++c) {
    const auto& p = c == 0 ? rig.left.params() : rig.right.params();
    const double K[9] = {p[0], 0, p[2], 0, p[1], p[3], 0, 0, 1};
    const double D[4] = {p[4], p[5], p[6], p[7]};
    matrix(c == 0 ? "K1" : "K2", K, 3, 3);
    matrix(c == 0 ? "D1" : "D2", D, 4, 1);
  }
  double R[9];
  for (int i = 0; i < 9; ++i) R[i] = T_rl.linear()(i / 3, i % 3);
  const double T[3] = {T_rl.translation().x(), T_rl.translation().y(), T_rl.translation().z()};
  matrix("R", R, 3, 3);
  matrix("T", T, 3, 1);
  AtomicFileWriter file(path, false);
  file.stream() << w.str();
  file.commit();
}

/// The writers for a rig of any model (for example from std::visit over an AnyStereoRig):
/// kb4 rigs (of any scalar) are written, every other model raises InvalidArgument naming it.
template <class Model>
void writeRosCameraInfoPair(const std::string& left_path, const std::string& right_path,
                            const StereoRig<Model>& rig, const RosCameraInfoOptions& options = {}) {
  if constexpr (detail::calib::isKb4<Model>()) {
    writeRosCameraInfoPair(left_path, right_path, rig.template cast<double>(), options);
  } else {
    (void)rig;
    (void)options;
    throw InvalidArgument(f6d::detail::concat(
        "ROS camera_info '", left_path, "', '", right_path, "': a rig of model '", Model::kName,
        "' cannot be written (f6d writes and reads back kb4 rigs as distortion_model "
        "equidistant only)"));
  }
}
template <class Model>
void writeOpenCvFisheyeStereo(const std::string& path, const StereoRig<Model>& rig) {
  if constexpr (detail::calib::isKb4<Model>()) {
    writeOpenCvFisheyeStereo(path, rig.template cast<double>());
  } else {
    (void)rig;
    throw InvalidArgument(
        f6d::detail::concat("OpenCV fisheye stereo '", path, "': a rig of model '", Model::kName,
                            "' cannot be written (OpenCV's fisheye model is kb4)"));
  }
}
inline void writeRosCameraInfoPair(const std::string& left_path, const std::string& right_path,
                                   const AnyStereoRig& rig,
                                   const RosCameraInfoOptions& options = {}) {
  std::visit([&](const auto& r) { writeRosCameraInfoPair(left_path, right_path, r, options); },
             rig);
}
inline void writeOpenCvFisheyeStereo(const std::string& path, const AnyStereoRig& rig) {
  std::visit([&](const auto& r) { writeOpenCvFisheyeStereo(path, r); }, rig);
}

/// @brief Reads a stereo rig from any YAML calibration file the library knows, told apart by
/// its keys: a fisheye6d rig file (`f6d_rig`), a Kalibr camchain (`cam0`, `cam1`) or OpenCV
/// fisheye stereo YAML (`K1`, `D1`, ...). basalt's JSON needs f6d/io/basalt_json.hpp
/// (readBasaltCalibration); a `.json` path here gets a FormatError that says so.
inline AnyStereoRig readAnyRig(const std::string& path) {
  const std::string ext = std::filesystem::path(path).extension().string();
  if (ext == ".json")
    throw FormatError(
        f6d::detail::concat("rig file '", path,
                            "': a JSON calibration (basalt) is read by readBasaltCalibration in "
                            "f6d/io/basalt_json.hpp (target f6d::json)"));
  const std::string text = detail::readText(path);
  if (text.find("f6d_rig") != std::string::npos) return readRig(path);
  if (text.find("%YAML:1.0") != std::string::npos || text.find("K1:") != std::string::npos)
    return readOpenCvFisheyeStereo(path);
  if (text.find("cam0:") != std::string::npos) return readKalibrCamchain(path);
  throw FormatError(f6d::detail::concat(
      "rig file '", path,
      "': neither a fisheye6d rig file (f6d_rig), a Kalibr camchain (cam0, cam1) nor OpenCV "
      "fisheye stereo YAML (K1, D1, K2, D2, R, T)"));
}

}  // namespace f6d::io
