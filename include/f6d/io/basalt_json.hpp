#pragma once
/// @file
/// @brief basalt's calibration JSON (calib.json of basalt's calibration tools, as cereal writes
/// it) read as a stereo rig. Format and parameter mapping: docs/rig_file.md.
///
/// Needs nlohmann/json (Debian: nlohmann-json3-dev) and, for AnyStereoRig, yaml-cpp: CMake
/// target f6d::json (which links f6d::yaml).
///
/// Layout read: an object `value0` (cereal's wrapper; a file without it is read from the top
/// level) with
/// - `T_imu_cam`: one pose per camera, {px, py, pz, qx, qy, qz, qw} (camera to IMU),
/// - `intrinsics`: one {camera_type, intrinsics: {fx, fy, cx, cy, ...}} per camera (the
///   parameters may also sit beside camera_type),
/// - `resolution`: one [width, height] per camera.
/// camera_type kb4 -> KannalaBrandt4 (fx, fy, cx, cy, k1, k2, k3, k4), ds -> DoubleSphere
/// (fx, fy, cx, cy, xi, alpha), pinhole -> Pinhole (fx, fy, cx, cy); the rest of basalt's
/// models (eucm, fov, bal, pinhole-radtan8, ...) raise FormatError. Other keys (IMU noise,
/// vignette, time offsets) are ignored.
///
/// Errors: IoError when the file cannot be opened; FormatError naming the file and the key for
/// invalid JSON, a missing key, a wrong camera type, a wrong number of entries, a value that is
/// not a finite number or a quaternion that is not of unit length (within 1e-3; it is then
/// normalised).
///
/// Threading: a free function without shared state.

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <nlohmann/json.hpp>

#include "f6d/io/rig_file.hpp"

namespace f6d::io {

namespace detail::basalt {

using Json = nlohmann::json;

[[noreturn]] inline void fail(const std::string& path, const std::string& what) {
  throw FormatError(f6d::detail::concat("basalt calibration '", path, "': ", what));
}

inline const Json& member(const Json& obj, const char* key, const std::string& where,
                          const std::string& path) {
  if (!obj.is_object()) fail(path, "'" + where + "' is not an object");
  const auto it = obj.find(key);
  if (it == obj.end()) fail(path, "missing key '" + (where.empty() ? "" : where + ".") + key + "'");
  return *it;
}

inline double number(const Json& v, const std::string& what, const std::string& path) {
  if (!v.is_number()) fail(path, "'" + what + "' is not a number");
  const double d = v.get<double>();
  if (!std::isfinite(d)) fail(path, "'" + what + "' is not a finite number");
  return d;
}

inline const Json& arrayOf(const Json& root, const char* key, std::size_t min_size,
                           const std::string& path) {
  const Json& a = member(root, key, "", path);
  if (!a.is_array()) fail(path, std::string("'") + key + "' is not a list");
  if (a.size() < min_size)
    fail(path, f6d::detail::concat("'", key, "' has ", a.size(), " entries, expected at least ",
                                   min_size));
  return a;
}

inline Eigen::Isometry3d pose(const Json& p, const std::string& where, const std::string& path) {
  double v[7];
  const char* keys[7] = {"px", "py", "pz", "qx", "qy", "qz", "qw"};
  for (int i = 0; i < 7; ++i)
    v[i] = number(member(p, keys[i], where, path), where + "." + keys[i], path);
  Eigen::Quaterniond q(v[6], v[3], v[4], v[5]);  // (w, x, y, z)
  if (!(std::abs(q.norm() - 1) < 1e-3))
    fail(path, f6d::detail::concat("'", where, "' has a quaternion of length ", q.norm(),
                                   ", not a rotation"));
  q.normalize();
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = q.toRotationMatrix();
  T.translation() = Eigen::Vector3d(v[0], v[1], v[2]);
  return T;
}

struct Camera {
  std::string type;
  const Json* params;  ///< the object holding fx, fy, ...
  Size size;
};

inline Camera camera(const Json& root, int i, const std::string& path) {
  const std::string where = "intrinsics[" + std::to_string(i) + "]";
  const Json& in = root["intrinsics"][static_cast<std::size_t>(i)];
  const Json& t = member(in, "camera_type", where, path);
  if (!t.is_string()) fail(path, "'" + where + ".camera_type' is not a string");
  Camera c;
  c.type = t.get<std::string>();
  const auto nested = in.find("intrinsics");
  c.params = nested != in.end() ? &*nested : &in;
  const std::string rwhere = "resolution[" + std::to_string(i) + "]";
  const Json& res = root["resolution"][static_cast<std::size_t>(i)];
  if (!res.is_array() || res.size() != 2)
    fail(path, "'" + rwhere + "' is not a list of two numbers (width, height)");
  const double w = number(res[0], rwhere + "[0]", path), h = number(res[1], rwhere + "[1]", path);
  if (!(w >= 1 && h >= 1 && w == std::floor(w) && h == std::floor(h) && w < 1e9 && h < 1e9))
    fail(path, "'" + rwhere + "' must be two positive integers");
  c.size = Size{static_cast<int>(w), static_cast<int>(h)};
  return c;
}

template <class Model>
Model model(const Camera& c, int i, const std::string& path) {
  const std::string where = "intrinsics[" + std::to_string(i) + "]" +
                            (c.params->contains("camera_type") ? "" : ".intrinsics");
  typename Model::VecN v;
  for (int k = 0; k < Model::N; ++k) {
    const char* name = Model::paramNames()[static_cast<std::size_t>(k)];
    v[k] = number(member(*c.params, name, where, path), where + "." + name, path);
  }
  try {
    return Model(v);
  } catch (const InvalidArgument& e) {
    fail(path, "camera " + std::to_string(i) + ": " + e.what());
  }
}

template <class Model>
AnyStereoRig rig(const Camera& l, const Camera& r, int left, int right,
                 const Eigen::Isometry3d& T_lr, const std::string& path) {
  return makeRig(model<Model>(l, left, path), model<Model>(r, right, path), l.size, T_lr,
                 Eigen::Isometry3d::Identity(), path);
}

}  // namespace detail::basalt

/// Reads basalt's calibration JSON (see the file comment) as a stereo rig of cameras `left`
/// and `right`: T_left_right = T_imu_cam[left]^-1 T_imu_cam[right], the image size from
/// `resolution`, T_vehicle_left the identity. Both cameras must have the same camera_type and
/// resolution.
/// @param left, right camera indices, 0 <= left, right and left != right (InvalidArgument
///        otherwise)
inline AnyStereoRig readBasaltCalibration(const std::string& path, int left = 0, int right = 1) {
  namespace b = detail::basalt;
  require(left >= 0 && right >= 0 && left != right, "readBasaltCalibration '", path,
          "': camera indices must be distinct and non-negative, got ", left, ", ", right);
  const std::string text = detail::readText(path);
  b::Json doc;
  try {
    doc = b::Json::parse(text);
  } catch (const b::Json::exception& e) {
    b::fail(path, std::string("JSON error: ") + e.what());
  }
  if (!doc.is_object()) b::fail(path, "not a JSON object");
  const auto v0 = doc.find("value0");
  const b::Json& root = v0 != doc.end() ? *v0 : doc;
  if (!root.is_object()) b::fail(path, "'value0' is not an object");
  const std::size_t need = static_cast<std::size_t>(std::max(left, right)) + 1;
  const b::Json& poses = b::arrayOf(root, "T_imu_cam", need, path);
  b::arrayOf(root, "intrinsics", need, path);
  b::arrayOf(root, "resolution", need, path);
  const Eigen::Isometry3d T_imu_l = b::pose(poses[static_cast<std::size_t>(left)],
                                            "T_imu_cam[" + std::to_string(left) + "]", path);
  const Eigen::Isometry3d T_imu_r = b::pose(poses[static_cast<std::size_t>(right)],
                                            "T_imu_cam[" + std::to_string(right) + "]", path);
  const b::Camera l = b::camera(root, left, path), r = b::camera(root, right, path);
  if (l.type != r.type)
    b::fail(path,
            f6d::detail::concat("cameras ", left, " (", l.type, ") and ", right, " (", r.type,
                                ") have different camera_type; a stereo rig needs one model"));
  if (l.size != r.size)
    b::fail(path, f6d::detail::concat("resolutions of cameras ", left, " and ", right, " differ"));
  const Eigen::Isometry3d T_lr = T_imu_l.inverse() * T_imu_r;
  if (l.type == KannalaBrandt4<double>::kName)
    return b::rig<KannalaBrandt4<double>>(l, r, left, right, T_lr, path);
  if (l.type == DoubleSphere<double>::kName)
    return b::rig<DoubleSphere<double>>(l, r, left, right, T_lr, path);
  if (l.type == Pinhole<double>::kName)
    return b::rig<Pinhole<double>>(l, r, left, right, T_lr, path);
  b::fail(path, "camera_type '" + l.type + "' is not supported (supported: kb4, ds, pinhole)");
}

}  // namespace f6d::io
