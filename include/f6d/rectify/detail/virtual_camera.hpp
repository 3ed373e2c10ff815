#pragma once
/// @file
/// @brief Traits of the two rectified (virtual) camera kinds, Cylindrical (paper Eq. 3) and
/// Pinhole (planar rectification): intrinsics from a field of view, the matching
/// rectified-stereo geometry, and the separable ray of a pixel used to build the tables.
///
/// Separable rays. Both kinds send pixel (u, v) to a ray (A(u), B(v) C(u), C(u)) (not unit):
///   cylindrical: A = sin(a), C = cos(a) with a = (u - cu) / fu, B = (v - cv) / fv;
///   pinhole:     A = (u - cu) / fu, C = 1, B = (v - cv) / fv.
/// So the table builder evaluates the trigonometry once per column.
///
/// Threading: stateless.

#include <cmath>
#include <type_traits>

#include "f6d/camera/cylindrical.hpp"
#include "f6d/camera/pinhole.hpp"
#include "f6d/camera/rectified_stereo.hpp"
#include "f6d/core/error.hpp"

namespace f6d::detail {

/// The one test of "a camera type usable as the rectified (virtual) camera": Cylindrical<S>
/// and Pinhole<S>, the kinds VirtualCameraTraits describes.
template <class V>
struct IsRectifiedCamera : std::false_type {};
template <typename S>
struct IsRectifiedCamera<Cylindrical<S>> : std::true_type {};
template <typename S>
struct IsRectifiedCamera<Pinhole<S>> : std::true_type {};

template <class Virtual>
struct VirtualCameraTraits {
  static_assert(IsRectifiedCamera<Virtual>::value,
                "RectificationMap: the virtual camera must be f6d::Cylindrical<S> or "
                "f6d::Pinhole<S>");
};

template <typename S>
struct VirtualCameraTraits<Cylindrical<S>> {
  using Camera = Cylindrical<S>;
  static constexpr bool kCylindrical = true;
  static constexpr const char* kKind = "cylindrical";
  template <typename T>
  using Geometry = CylindricalStereo<T>;

  /// fu = width / hfov (the azimuth is linear across the whole width), fv = (height / 2) /
  /// tan(vfov / 2) (vfov on the centre column), principal point at the image centre.
  static Camera fromFieldOfView(int width, int height, double hfov_rad, double vfov_rad) {
    return Camera(Camera::fromFieldOfView(width, height, S(hfov_rad), S(vfov_rad)));
  }
  /// Column factors (A, C) of the separable ray.
  static void column(double u, double fu, double cu, double& a, double& c) {
    const double az = (u - cu) / fu;
    a = std::sin(az);
    c = std::cos(az);
  }
};

template <typename S>
struct VirtualCameraTraits<Pinhole<S>> {
  using Camera = Pinhole<S>;
  static constexpr bool kCylindrical = false;
  static constexpr const char* kKind = "planar";
  template <typename T>
  using Geometry = PinholeStereo<T>;

  /// fu = (width / 2) / tan(hfov / 2), fv = (height / 2) / tan(vfov / 2) (the fields of view
  /// span the outer pixel edges), principal point at the image centre.
  static Camera fromFieldOfView(int width, int height, double hfov_rad, double vfov_rad) {
    const double fu = 0.5 * width / std::tan(0.5 * hfov_rad);
    const double fv = 0.5 * height / std::tan(0.5 * vfov_rad);
    return Camera(S(fu), S(fv), S(0.5 * (width - 1)), S(0.5 * (height - 1)));
  }
  static void column(double u, double fu, double cu, double& a, double& c) {
    a = (u - cu) / fu;
    c = 1.0;
  }
};

}  // namespace f6d::detail
