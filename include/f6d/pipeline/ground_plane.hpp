#pragma once
/// @file
/// @brief The disparity a flat road would have in a rectified pair, and its gradient: the
/// prior that ground-slanted matching windows use (CensusCost::setRightShear) and the
/// reference of road / obstacle separation.
///
/// The road is the plane n . p = c in the vehicle frame (StereoRig: x left, y up, z forward,
/// origin on the road below the left camera; default n = (0, 1, 0), c = 0). For a pixel
/// (u, v) of the left rectified image, the ray through it (a point triangulated at a small
/// disparity, seen from the left centre) meets the plane, in the rectified frame where
/// T_vehicle_rect maps rectified-left coordinates into the vehicle frame, at s dir with
/// s = (c - n . t) / (R^T n . dir); the point's measured disparity is the road disparity
/// d_g(u, v). Pixels whose ray leaves upwards (above the horizon) or meets the road farther than
/// `max_range` get no road: NaN disparity and zero gradient. The gradient is the central
/// difference (one-sided at the borders of the road region):
/// gx = d d_g / du, gy = d d_g / dv (pixels per pixel).
///
/// Geometry is a rectified stereo geometry (camera/rectified_stereo.hpp: PinholeStereo or
/// CylindricalStereo). For a pinhole pair and a level road, gy = b / h everywhere below the
/// horizon and gx = 0; for the cylinder gx grows towards the edges.
///
/// Threading: plain functions.

#include <cmath>
#include <limits>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "f6d/core/error.hpp"
#include "f6d/image/image.hpp"

namespace f6d {

/// A plane n . p = offset in the vehicle frame (the road: n = up, offset = 0).
struct GroundPlane {
  Eigen::Vector3d normal = Eigen::Vector3d::UnitY();
  double offset = 0.0;
};

/// The road disparity field of a rectified pair (see the file comment).
struct GroundDisparity {
  Image<float> disparity;  ///< d_g (px), NaN where the ray misses the road
  Image<float> gx, gy;     ///< d d_g / du, d d_g / dv; 0 where there is no road
};

/// @brief Computes the road disparity and its gradient for a `size` rectified pair.
/// @param geometry       the rectified stereo geometry
/// @param T_vehicle_rect rectified-left frame to vehicle frame
/// @param plane          the road in the vehicle frame (normal need not be unit length)
/// @param max_range      farthest road distance kept (m); beyond it, no road
/// @param out            resized to `size` (storage reused)
/// Throws InvalidArgument for an empty size, a zero normal or a non-positive max_range.
template <class Geometry>
void groundDisparity(const Geometry& geometry, const Eigen::Isometry3d& T_vehicle_rect, Size size,
                     const GroundPlane& plane, double max_range, GroundDisparity& out) {
  using S = typename Geometry::Scalar;
  using Vec3 = typename Geometry::Vec3;
  require(size.width > 0 && size.height > 0, "groundDisparity: empty size ", size.width, "x",
          size.height);
  const double nn = plane.normal.norm();
  require(nn > 0.0 && std::isfinite(nn), "groundDisparity: the plane normal must be non-zero");
  require(max_range > 0.0, "groundDisparity: max_range must be positive, got ", max_range);
  // The plane in the rectified frame: (R^T n) . p = c - n . t.
  const Eigen::Vector3d n_r = T_vehicle_rect.linear().transpose() * (plane.normal / nn);
  const double c_r = (plane.offset - plane.normal.dot(T_vehicle_rect.translation())) / nn;
  const float nan = std::numeric_limits<float>::quiet_NaN();
  out.disparity.resize(size);
  out.gx.resize(size);
  out.gy.resize(size);
  for (int v = 0; v < size.height; ++v)
    for (int u = 0; u < size.width; ++u) {
      float dg = nan;
      Vec3 p;
      if (geometry.triangulate(Vec3(S(u), S(v), S(1)), p)) {
        const Eigen::Vector3d dir = p.template cast<double>().normalized();
        const double den = n_r.dot(dir);
        const double s = den != 0.0 ? c_r / den : -1.0;
        Vec3 uvd;
        if (s > 0.0 && s <= max_range && geometry.measure((s * dir).template cast<S>(), uvd) &&
            uvd.z() > S(0))
          dg = float(uvd.z());
      }
      out.disparity(u, v) = dg;
    }
  const ImageView<const float> d = out.disparity.view();
  auto diff = [&](int u, int v, int du, int dv) -> float {
    const int W = size.width, H = size.height;
    const float c = d(u, v);
    const bool fwd = u + du < W && v + dv < H && std::isfinite(d(u + du, v + dv));
    const bool bwd = u - du >= 0 && v - dv >= 0 && std::isfinite(d(u - du, v - dv));
    if (fwd && bwd) return 0.5f * (d(u + du, v + dv) - d(u - du, v - dv));
    if (fwd) return d(u + du, v + dv) - c;
    if (bwd) return c - d(u - du, v - dv);
    return 0.f;
  };
  for (int v = 0; v < size.height; ++v)
    for (int u = 0; u < size.width; ++u) {
      const bool road = std::isfinite(d(u, v));
      out.gx(u, v) = road ? diff(u, v, 1, 0) : 0.f;
      out.gy(u, v) = road ? diff(u, v, 0, 1) : 0.f;
    }
}

}  // namespace f6d
