#pragma once
/// @file
/// @brief The disparity a flat road would have in a rectified pair, and its gradient: the
/// reference that the road-aligned matcher (road_aligned.hpp: warp, sheared census windows,
/// road prior) and road / obstacle separation use.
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
#include <cstddef>
#include <limits>
#include <vector>

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <Eigen/Geometry>

#include "f6d/core/error.hpp"
#include "f6d/core/parallel.hpp"
#include "f6d/image/image.hpp"
#include "f6d/stereo/disparity.hpp"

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
  // Rows in parallel (each pixel on its own: the same result for any thread count).
  parallelForRange(
      0, size.height,
      [&](int v0, int v1) {
        for (int v = v0; v < v1; ++v)
          for (int u = 0; u < size.width; ++u) {
            float dg = nan;
            Vec3 p;
            if (geometry.triangulate(Vec3(S(u), S(v), S(1)), p)) {
              const Eigen::Vector3d dir = p.template cast<double>().normalized();
              const double den = n_r.dot(dir);
              const double s = den != 0.0 ? c_r / den : -1.0;
              Vec3 uvd;
              if (s > 0.0 && s <= max_range &&
                  geometry.measure((s * dir).template cast<S>(), uvd) && uvd.z() > S(0))
                dg = float(uvd.z());
            }
            out.disparity(u, v) = dg;
          }
      },
      8);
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
  parallelForRange(
      0, size.height,
      [&](int v0, int v1) {
        for (int v = v0; v < v1; ++v)
          for (int u = 0; u < size.width; ++u) {
            const bool road = std::isfinite(d(u, v));
            out.gx(u, v) = road ? diff(u, v, 1, 0) : 0.f;
            out.gy(u, v) = road ? diff(u, v, 0, 1) : 0.f;
          }
      },
      8);
}

/// Samples of fitGroundPlane (reused: reserve once, no allocation per frame).
struct GroundFitWorkspace {
  std::vector<Eigen::Vector4d, Eigen::aligned_allocator<Eigen::Vector4d>> points;  ///< x y z d
  /// Room for the samples of a `size` disparity image.
  void reserve(Size size) {
    points.reserve(std::size_t((size.width + 1) / 2) * std::size_t((size.height + 1) / 2));
  }
};

/// @brief Fits the road plane to a disparity image: the plane m . p = 1 of the left rectified
/// frame that minimises sum w (d (m . p - 1))^2 -- d (m . p - 1) is the disparity error of the
/// triangulated point p, in pixels -- over every second row and column of `disparity` whose
/// value lies within `tolerance` px of the assumed road's disparity (`assumed_field`, or
/// computed here when null), by iteratively reweighted least squares with Tukey's weights,
/// their width shrinking from `tolerance` to 1 px by factors of 0.7, starting from the assumed
/// plane. Returns false (and leaves `out` unchanged) with fewer than 1000 samples, a singular
/// system, or a fit more than 5 degrees or 0.5 m from the assumed plane; else `out` is the
/// plane in the vehicle frame with a unit normal oriented as the assumed one.
template <class Geometry>
bool fitGroundPlane(const Geometry& geometry, const Eigen::Isometry3d& T_vehicle_rect,
                    const stereo::DisparityImage& disparity, const GroundPlane& assumed,
                    double tolerance, GroundFitWorkspace& ws, GroundPlane& out,
                    const Image<float>* assumed_field = nullptr) {
  using S = typename Geometry::Scalar;
  using V3 = typename Geometry::Vec3;
  require(tolerance > 0.0, "fitGroundPlane: tolerance must be positive, got ", tolerance);
  const double nn = assumed.normal.norm();
  require(nn > 0.0 && std::isfinite(nn), "fitGroundPlane: the plane normal must be non-zero");
  const int W = disparity.width(), H = disparity.height();
  GroundDisparity computed;
  if (!assumed_field) {
    groundDisparity(geometry, T_vehicle_rect, Size{W, H}, assumed,
                    std::numeric_limits<double>::max(), computed);
    assumed_field = &computed.disparity;
  }
  require(assumed_field->width() == W && assumed_field->height() == H,
          "fitGroundPlane: the assumed road's field is ", assumed_field->width(), "x",
          assumed_field->height(), ", the disparity ", W, "x", H);
  ws.points.clear();
  for (int y = 0; y < H; y += 2)
    for (int x = 0; x < W; x += 2) {
      const float g = (*assumed_field)(x, y);
      if (!std::isfinite(g) || !disparity.valid(x, y)) continue;
      const float dx = disparity.at(x, y);
      if (std::abs(dx - g) > tolerance) continue;
      V3 p;
      if (!geometry.triangulate(V3(S(x), S(y), S(dx)), p)) continue;
      ws.points.emplace_back(double(p.x()), double(p.y()), double(p.z()), double(dx));
    }
  const Eigen::Isometry3d& T = T_vehicle_rect;
  // The assumed plane in the rectified frame: (R^T n) . p = c - n . t, i.e. m0 . p = 1.
  const Eigen::Vector3d n_r = T.linear().transpose() * (assumed.normal / nn);
  const double c_r = (assumed.offset - assumed.normal.dot(T.translation())) / nn;
  if (ws.points.size() < 1000 || !(std::abs(c_r) > 1e-9)) return false;
  const Eigen::Vector3d m0 = n_r / c_r;
  Eigen::Vector3d m = m0;
  double c = tolerance / 0.7;
  for (int at_one = 0; at_one < 3;) {
    c = std::max(1.0, 0.7 * c);
    at_one += c == 1.0;
    Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
    Eigen::Vector3d b = Eigen::Vector3d::Zero();
    for (const Eigen::Vector4d& q : ws.points) {
      const Eigen::Vector3d p = q.head<3>();
      const double e = q.w() * (m.dot(p) - 1.0);
      if (std::abs(e) >= c) continue;
      const double t = 1.0 - (e / c) * (e / c);
      const double w = q.w() * q.w() * t * t;
      A.noalias() += w * p * p.transpose();
      b.noalias() += w * p;
    }
    const Eigen::LDLT<Eigen::Matrix3d> ldlt(A);
    if (ldlt.info() != Eigen::Success || !(A.trace() > 0.0)) return false;
    const Eigen::Vector3d mn = ldlt.solve(b);
    if (!mn.allFinite()) return false;
    m = mn;
  }
  const double cosang = m.normalized().dot(m0.normalized());
  if (!(cosang > std::cos(5.0 * 3.14159265358979323846 / 180.0)) ||
      !(std::abs(1.0 / m.norm() - 1.0 / m0.norm()) < 0.5))
    return false;
  // (R m) . (p_v - t) = 1, with the assumed plane's orientation and a unit normal.
  Eigen::Vector3d n_v = T.linear() * m;
  double off = 1.0 + n_v.dot(T.translation());
  const double k = (n_v.dot(assumed.normal) < 0.0 ? -1.0 : 1.0) / n_v.norm();
  out.normal = k * n_v;
  out.offset = k * off;
  return true;
}

}  // namespace f6d
