#pragma once
/// @file
/// @brief The triangulation stage: a dense disparity map of a rectified pair to 3D points
/// with covariances, in the left rectified frame and in the vehicle frame (paper Section 5.1:
/// "After having obtained disparities, 3D points can easily be computed using triangulation").
///
/// For every pixel (u, v) with disparity d the rectified geometry's triangulate() gives the
/// point p = g(u, v, d) and its Jacobian J = dp / d(u, v, d): the inverse of Eq. 5 for a
/// cylindrical pair (Z = b / (tan a_l - tan a_r), a_l = (u - cu) / fu, a_r = a_l - d / fu), of
/// Eq. 4 for a pinhole pair (Z = fu b / d). The covariance of p is first-order propagation of
/// independent measurement noise, Sigma_p = J diag(s_u^2, s_v^2, s_d^2) J^T with s_d = 0.5 px
/// by default (the paper assumes "a constant noise in disparity levels (about 0.5)"), and
/// s_u = s_v = 1/sqrt(12) px (a position uniformly distributed over the pixel), s_d widened
/// by the matcher's per-pixel confidence when one is given (TriangulationOptions::
/// confidence_sigma_gain; filled disparities are left out by default). With a
/// cylindrical pair the constant disparity noise gives the correct, larger depth uncertainty
/// towards the image edges (Section 5.1); vehicle-frame covariances are R Sigma_p R^T with
/// R the rotation of T_vehicle_rect.
///
/// Outputs, per call: a depth image (Z of the rectified frame) and a range image (|p|, the
/// distance from the left camera centre), NaN where there is no point, and a PointCloud in
/// raster order (row by row, left to right) of the points whose range is at most
/// TriangulationOptions::max_range.
///
/// Speed: for a cylindrical pair the column terms (a_l, tan a_l, sec^2 a_l) come from tables
/// built once and sec^2 a_r = 1 + tan^2 a_r, so a point costs one tangent (twice: pass 1
/// writes the images and counts the points per row, pass 2 writes the cloud at each row's
/// offset); the result equals CylindricalStereo::triangulate to rounding (tested). Other
/// geometries call their triangulate().
///
/// Threading: run() splits rows over f6d::numThreads() threads with f6d::parallelForRange; the
/// output (order included) does not depend on the thread count. One run() at a time per
/// triangulator. No allocation once the cloud's capacity and the images have the size of the
/// disparity map (the constructor reserves both for the given image size).

#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <type_traits>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "f6d/camera/rectified_stereo.hpp"
#include "f6d/core/error.hpp"
#include "f6d/core/parallel.hpp"
#include "f6d/image/image.hpp"
#include "f6d/stereo/disparity.hpp"

namespace f6d {

namespace detail {
template <class G>
struct IsCylindricalStereo : std::false_type {};
template <typename S>
struct IsCylindricalStereo<CylindricalStereo<S>> : std::true_type {};
}  // namespace detail

/// Noise model and filtering of the triangulation.
struct TriangulationOptions {
  float disparity_sigma = 0.5f;   ///< s_d (px), the paper's 0.5 disparity levels
  float pixel_sigma = 0.288675f;  ///< s_u = s_v (px): 1/sqrt(12), uniform within the pixel
  bool covariance = true;         ///< compute CloudPoint::cov (else it is zero)
  /// Points farther than this (m, range from the left camera) stay out of the cloud (they are
  /// still in the depth and range images). +inf: keep all.
  float max_range = std::numeric_limits<float>::infinity();
  /// Triangulate filled disparities too (confidence 0 where there is a disparity:
  /// stereo::isFilled). Off: hole filling never reaches the depth, range and cloud.
  bool include_filled = false;
  /// s_d grows as the confidence c (0..255) falls: s_d (1 + gain (1 - c / 255)); 0: constant.
  float confidence_sigma_gain = 1.f;

  /// Throws InvalidArgument naming the bad field.
  void validate() const {
    require(std::isfinite(disparity_sigma) && disparity_sigma >= 0.f,
            "TriangulationOptions: disparity_sigma must be finite and >= 0, got ", disparity_sigma);
    require(std::isfinite(pixel_sigma) && pixel_sigma >= 0.f,
            "TriangulationOptions: pixel_sigma must be finite and >= 0, got ", pixel_sigma);
    require(max_range > 0.f, "TriangulationOptions: max_range must be > 0, got ", max_range);
    require(std::isfinite(confidence_sigma_gain) && confidence_sigma_gain >= 0.f,
            "TriangulationOptions: confidence_sigma_gain must be finite and >= 0, got ",
            confidence_sigma_gain);
  }
};

/// One triangulated pixel.
struct CloudPoint {
  Eigen::Vector3f p_rect;     ///< left rectified frame (x right, y down, z forward; m)
  Eigen::Vector3f p_vehicle;  ///< vehicle frame (x left, y up, z forward; m)
  /// Covariance of p_rect (m^2), upper triangle: xx, xy, xz, yy, yz, zz.
  std::array<float, 6> cov;
  float u, v;               ///< rectified pixel (column, row)
  float disparity;          ///< px
  std::uint8_t grey;        ///< rectified left grey value
  std::uint8_t confidence;  ///< of the disparity (0..255; 0: filled); 255 without a map
  std::uint8_t pad[2];      ///< (alignment)

  /// The covariance of p_rect as a matrix.
  Eigen::Matrix3f covarianceRect() const {
    Eigen::Matrix3f S;
    S << cov[0], cov[1], cov[2], cov[1], cov[3], cov[4], cov[2], cov[4], cov[5];
    return S;
  }
};

/// @brief Triangulated points of one frame in raster order (see the file comment).
struct PointCloud {
  std::vector<CloudPoint> points;
  /// Rotation of the vehicle frame from the rectified frame (p_vehicle = R p_rect + t).
  Eigen::Matrix3f R_vehicle_rect = Eigen::Matrix3f::Identity();
  Eigen::Vector3f t_vehicle_rect = Eigen::Vector3f::Zero();

  std::size_t size() const noexcept { return points.size(); }
  bool empty() const noexcept { return points.empty(); }
  /// Covariance of point i in the vehicle frame: R Sigma R^T.
  Eigen::Matrix3f covarianceVehicle(std::size_t i) const {
    return R_vehicle_rect * points[i].covarianceRect() * R_vehicle_rect.transpose();
  }
};

/// @brief Disparity map -> depth, range and point cloud, for a rectified geometry
/// (f6d::CylindricalStereo or f6d::PinholeStereo, or any type with the same triangulate()).
template <class Geometry>
class DisparityTriangulator {
 public:
  using Scalar = typename Geometry::Scalar;
  using Vec3 = Eigen::Matrix<Scalar, 3, 1>;
  using Mat33 = Eigen::Matrix<Scalar, 3, 3>;

  /// @param geometry       the rectified pair (points in its left rectified frame)
  /// @param T_vehicle_rect left rectified frame -> vehicle frame
  /// @param options        noise model and range filter (validated)
  /// @param size           image size the buffers are reserved for
  DisparityTriangulator(const Geometry& geometry, const Eigen::Isometry3d& T_vehicle_rect,
                        const TriangulationOptions& options, Size size)
      : geometry_(geometry), options_(options) {
    options.validate();
    require(T_vehicle_rect.matrix().allFinite(),
            "DisparityTriangulator: T_vehicle_rect must be finite");
    R_ = T_vehicle_rect.linear().cast<float>();
    t_ = T_vehicle_rect.translation().cast<float>();
    reserve(size);
  }

  const Geometry& geometry() const noexcept { return geometry_; }
  const TriangulationOptions& options() const noexcept { return options_; }

  /// Reserves the row counters, the column tables and a cloud capacity of size.width *
  /// size.height points.
  void reserve(Size size) {
    if (row_counts_.size() < std::size_t(size.height) + 1)
      row_counts_.resize(std::size_t(size.height) + 1);
    reserve_points_ = std::size_t(size.width) * std::size_t(size.height);
    if constexpr (kCylindrical) {
      using std::abs;
      using std::tan;
      const std::size_t w = std::size_t(size.width);
      if (al_.size() < w) {
        const std::size_t from = al_.size();
        al_.resize(w);
        tl_.resize(w);
        sec2l_.resize(w);
        col_ok_.resize(w);
        for (std::size_t x = from; x < w; ++x) {
          // As CylindricalStereo::triangulate: a_l = (u - cu) / fu.
          const Scalar al = (Scalar(x) - geometry_.cu()) / geometry_.fu();
          al_[x] = al;
          col_ok_[x] = abs(al) < kHalfPi;
          tl_[x] = col_ok_[x] ? tan(al) : Scalar(0);
          sec2l_[x] = Scalar(1) + tl_[x] * tl_[x];
        }
      }
      if constexpr (kTanTable) {
        if (tan_d_.empty()) {
          // tan(d / fu) of every positive stored disparity (1/16 px).
          tan_d_.resize(std::size_t(stereo::kMaxDisparityLimit) * stereo::kDisparityScale + 1);
          for (std::size_t r = 0; r < tan_d_.size(); ++r)
            tan_d_[r] = tan(Scalar(r) / Scalar(stereo::kDisparityScale) / geometry_.fu());
        }
      }
    }
  }

  /// @brief Triangulates every valid pixel of `disparity`.
  /// @param disparity left disparity (1/16 px, kInvalidDisparity where none)
  /// @param grey      rectified left image of the same size (grey values of the points)
  /// @param cloud     output points (raster order; its capacity is reused)
  /// @param depth     output Z image (resized; NaN where no point)
  /// @param range     output |p| image (resized; NaN where no point)
  /// @param confidence per-pixel confidence of `disparity` (0..255, same size) or empty: 255
  ///                  everywhere. Filled pixels (valid, confidence 0) are left out unless
  ///                  TriangulationOptions::include_filled; the confidence widens s_d
  ///                  (confidence_sigma_gain) and is kept in CloudPoint::confidence.
  /// Throws InvalidArgument when the sizes differ.
  void run(const stereo::DisparityImage& disparity, ImageView<const std::uint8_t> grey,
           PointCloud& cloud, Image<float>& depth, Image<float>& range,
           ImageView<const std::uint8_t> confidence = {}) {
    requireSameSize(disparity.view(), grey, "DisparityTriangulator::run");
    const bool has_conf = !confidence.empty();
    if (has_conf) requireSameSize(disparity.view(), confidence, "DisparityTriangulator::run");
    const bool skip_filled = has_conf && !options_.include_filled;
    const int W = disparity.width(), H = disparity.height();
    reserve(disparity.size());
    if (cloud.points.capacity() < reserve_points_) cloud.points.reserve(reserve_points_);
    depth.resize(W, H);
    range.resize(W, H);
    cloud.R_vehicle_rect = R_;
    cloud.t_vehicle_rect = t_;
    constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
    const float max_range = options_.max_range;
    // Pass 1: depth and range images, points per row.
    parallelForRange(
        0, H,
        [&](int y0, int y1) {
          for (int y = y0; y < y1; ++y) {
            const std::int16_t* d = disparity.row(y);
            const std::uint8_t* cf = has_conf ? confidence.row(y) : nullptr;
            float* zr = depth.row(y);
            float* rr = range.row(y);
            const Scalar yn = rowFactor(y);
            int n = 0;
            for (int x = 0; x < W; ++x) {
              zr[x] = rr[x] = kNaN;
              if (d[x] == stereo::kInvalidDisparity) continue;
              if (skip_filled && cf[x] == 0) continue;
              Vec3 p;
              if (!point<false>(x, y, yn, d[x], p, nullptr)) continue;
              const float r = float(p.norm());
              if (!std::isfinite(r)) continue;
              zr[x] = float(p.z());
              rr[x] = r;
              n += r <= max_range;
            }
            row_counts_[std::size_t(y) + 1] = n;
          }
        },
        8);
    row_counts_[0] = 0;
    for (int y = 0; y < H; ++y) row_counts_[std::size_t(y) + 1] += row_counts_[std::size_t(y)];
    cloud.points.resize(std::size_t(row_counts_[std::size_t(H)]));
    // Pass 2: the points with their covariances, each row at its offset.
    const Scalar su2 = Scalar(options_.pixel_sigma) * Scalar(options_.pixel_sigma);
    const Scalar sd2 = Scalar(options_.disparity_sigma) * Scalar(options_.disparity_sigma);
    const bool with_cov = options_.covariance;
    const Scalar gain = Scalar(options_.confidence_sigma_gain);
    parallelForRange(
        0, H,
        [&](int y0, int y1) {
          for (int y = y0; y < y1; ++y) {
            const std::int16_t* d = disparity.row(y);
            const float* rr = range.row(y);
            const std::uint8_t* g = grey.row(y);
            const std::uint8_t* cf = has_conf ? confidence.row(y) : nullptr;
            const Scalar yn = rowFactor(y);
            std::size_t i = std::size_t(row_counts_[std::size_t(y)]);
            for (int x = 0; x < W; ++x) {
              if (!(rr[x] <= max_range)) continue;  // NaN or too far
              const float dx = float(d[x]) / float(stereo::kDisparityScale);
              Vec3 p;
              Mat33 J;
              point<true>(x, y, yn, d[x], p, &J);
              CloudPoint& c = cloud.points[i++];
              c.p_rect = p.template cast<float>();
              c.p_vehicle = R_ * c.p_rect + t_;
              const std::uint8_t conf = cf ? cf[x] : std::uint8_t(255);
              if (with_cov) {
                // J diag(su2, su2, sd2 k^2) J^T, upper triangle; k = 1 + gain (1 - c / 255).
                const Scalar k = Scalar(1) + gain * (Scalar(1) - Scalar(conf) / Scalar(255));
                const Eigen::Matrix<Scalar, 3, 1> w(su2, su2, sd2 * k * k);
                const Mat33 Jw = J * w.asDiagonal();
                const Mat33 S = Jw * J.transpose();
                c.cov = {float(S(0, 0)), float(S(0, 1)), float(S(0, 2)),
                         float(S(1, 1)), float(S(1, 2)), float(S(2, 2))};
              } else {
                c.cov = {0.f, 0.f, 0.f, 0.f, 0.f, 0.f};
              }
              c.u = float(x);
              c.v = float(y);
              c.disparity = dx;
              c.grey = g[x];
              c.confidence = conf;
              c.pad[0] = c.pad[1] = 0;
            }
          }
        },
        8);
  }

 private:
  static constexpr bool kCylindrical = detail::IsCylindricalStereo<Geometry>::value;
  /// Double cylindrical pairs take tan(a_l - d / fu) from the column's tan a_l and a table of
  /// tan(d / fu) by the stored disparity, (tl - td) / (1 + tl td): no tangent per point.
  /// (Float keeps tan(a_r), whose rounding the float geometry shares.)
  static constexpr bool kTanTable = kCylindrical && std::is_same_v<Scalar, double>;
  static constexpr Scalar kHalfPi = Scalar(1.5707963267948966);

  /// (v - cv) / fv of row y.
  Scalar rowFactor(int y) const {
    if constexpr (kCylindrical)
      return (Scalar(y) - geometry_.cv()) / geometry_.fv();
    else
      return Scalar(0);
  }

  /// @brief The point of (x, y, d) and, with kJacobian, dp / d(u, v, d). For a cylindrical
  /// pair the inverse of Eq. 5 as CylindricalStereo::triangulate computes it, with the column
  /// terms a_l, tan a_l, sec^2 a_l from tables and sec^2 a_r = 1 + tan^2 a_r: one tangent per
  /// point. Other geometries: their triangulate().
  template <bool kJacobian>
  bool point(int x, int y, Scalar yn, std::int16_t raw, Vec3& p, Mat33* J) const {
    const Scalar d = Scalar(raw) / Scalar(stereo::kDisparityScale);
    if constexpr (kCylindrical) {
      using std::abs;
      using std::tan;
      const std::size_t i = std::size_t(x);
      const Scalar fu = geometry_.fu();
      const Scalar ar = al_[i] - d / fu;
      if (!col_ok_[i] || !(d > Scalar(0)) || !(abs(ar) < kHalfPi))
        return detail::fail(p, kJacobian ? J : nullptr);
      const Scalar tl = tl_[i];
      Scalar tr;
      if constexpr (kTanTable) {
        const Scalar td = tan_d_[std::size_t(raw)];
        tr = (tl - td) / (Scalar(1) + tl * td);
      } else {
        tr = tan(ar);
      }
      const Scalar den = tl - tr;
      const Scalar Z = geometry_.baseline() / den;
      p << Z * tl, Z * yn, Z;
      if constexpr (kJacobian) {
        // One division: the reciprocals of fu, fv and den.
        const Scalar inv_fu = Scalar(1) / fu, inv_fv = Scalar(1) / geometry_.fv();
        const Scalar g = -Z * (Z / geometry_.baseline()) * inv_fu;  // -Z / (den fu)
        const Scalar sec2l = sec2l_[i], sec2r = Scalar(1) + tr * tr;
        const Scalar dZ_du = g * (sec2l - sec2r);
        const Scalar dZ_dd = g * sec2r;
        *J << dZ_du * tl + Z * sec2l * inv_fu, Scalar(0), dZ_dd * tl,  //
            dZ_du * yn, Z * inv_fv, dZ_dd * yn,                        //
            dZ_du, Scalar(0), dZ_dd;
      }
      (void)y;
      return true;
    } else {
      (void)yn;
      return geometry_.triangulate(Vec3(Scalar(x), Scalar(y), d), p, kJacobian ? J : nullptr);
    }
  }

  Geometry geometry_;
  TriangulationOptions options_;
  Eigen::Matrix3f R_;
  Eigen::Vector3f t_;
  std::vector<int> row_counts_;
  std::size_t reserve_points_ = 0;
  std::vector<Scalar> al_, tl_, sec2l_;  ///< cylindrical: per-column a_l, tan a_l, sec^2 a_l
  std::vector<std::uint8_t> col_ok_;     ///< cylindrical: |a_l| < pi/2
  std::vector<Scalar> tan_d_;            ///< kTanTable: tan(d / fu) by stored disparity
};

}  // namespace f6d
