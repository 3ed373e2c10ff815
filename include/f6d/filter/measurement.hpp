#pragma once
/// @file
/// @brief Measurement models of the 6D Kalman filters (paper Sections 6.2 and 6.3): how a point
/// in the vehicle frame is seen as (u, v, d) in the rectified stereo pair.
///
/// The filter state holds a point p = (X, Y, Z) in the vehicle frame (x left, y up, z forward).
/// A model maps it into the left rectified camera frame with `T_rect_vehicle` (the inverse of
/// `RectificationMap::T_vehicle_rect()`), then through the rectified geometry into its
/// measurement space. Three models:
///
/// - `PinholeMeasurement<S>`: pinhole rectified images, paper Eq. 4 (`PinholeStereo`):
///   u = f X/Z + cu, v = f Y/Z + cv, d = f b / Z; constant noise R = diag(su², sv², sd²).
/// - `VirtualPinholeMeasurement<S>`: cylindrical rectified images handled the paper's way. A
///   cylindrical measurement (u, v, d) (Eq. 3) is triangulated exactly by Eq. 5
///   (X/Z = tan((u - cu)/fu), Y/Z = (v - cv)/fv, Z = b / (tan al - tan ar)) and re-expressed in
///   the coordinates of a virtual pinhole pair with the same intrinsics and baseline:
///   u_p = fu X/Z + cu, v_p = fv Y/Z + cv (= v), d_p = fu b / Z. The filter then runs Eq. 4 with
///   a CONSTANT R in those virtual coordinates. The real noise of (u_p, d_p) grows with the
///   azimuth (du_p/du = 1/cos² al), so this model underestimates the uncertainty towards the
///   image rim, as the paper notes.
/// - `CylindricalMeasurement<S>`: the full Eq. 5 (`CylindricalStereo`) with its
///   position-dependent Jacobian and constant (u, v, d) noise of the cylindrical image.
///
/// The measurement-model concept (checked by `f6d::filter::checkMeasurementModel<M>()`):
///
///     using Scalar;                                    // float or double
///     using Vec2, Vec3, Mat33;                         // Eigen fixed-size types of Scalar
///     static constexpr bool kCylindricalImages;        // which rectified camera it reads
///     // image measurement (u, v, d) of the rectified left image -> model space
///     bool fromImage(const Vec3& z_image, Vec3& z) const;
///     // h(p) of a vehicle-frame point with its Jacobian dh/dp (3x3)
///     bool measure(const Vec3& p_vehicle, Vec3& z, Mat33* H = nullptr) const;
///     // measurement noise covariance R at model-space measurement z
///     Mat33 noise(const Vec3& z) const;
///     // inverse of measure: the vehicle-frame point and its covariance (from noise(z))
///     bool triangulate(const Vec3& z, Vec3& p_vehicle, Mat33* cov = nullptr) const;
///     // pixel (u, v) of the rectified left image (for the tracker's prediction)
///     bool toImage(const Vec3& p_vehicle, Vec2& uv) const;
///
/// Every function returns false, with zeroed outputs, where the point or measurement is outside
/// the model's domain (behind the camera, disparity <= 0, azimuth beyond +-90 degrees,
/// non-finite input); none throws. Constructors throw InvalidArgument for bad noise.
///
/// Threading: immutable after construction; safe to share between threads.

#include <cmath>
#include <type_traits>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "f6d/camera/rectified_stereo.hpp"
#include "f6d/core/error.hpp"

namespace f6d::filter {

/// Standard deviations of the image measurement (pixels), the same for every feature.
struct MeasurementNoise {
  double sigma_u = 0.5;  ///< column (px)
  double sigma_v = 0.5;  ///< row (px)
  double sigma_d = 0.5;  ///< disparity (px)
  /// Throws InvalidArgument naming the field unless every sigma is positive and finite.
  void validate() const {
    require(std::isfinite(sigma_u) && sigma_u > 0.0,
            "MeasurementNoise: sigma_u must be positive and finite, got ", sigma_u);
    require(std::isfinite(sigma_v) && sigma_v > 0.0,
            "MeasurementNoise: sigma_v must be positive and finite, got ", sigma_v);
    require(std::isfinite(sigma_d) && sigma_d > 0.0,
            "MeasurementNoise: sigma_d must be positive and finite, got ", sigma_d);
  }
};

namespace detail {

/// Failure result: output zeroed (never uninitialised or NaN), false.
template <class V>
bool failed(V& v) {
  v.setZero();
  return false;
}

/// Shared part of the models: T_rect_vehicle, the constant noise, the frame change.
template <typename Scalar_>
class MeasurementBase {
 public:
  using Scalar = Scalar_;
  using Vec2 = Eigen::Matrix<Scalar, 2, 1>;
  using Vec3 = Eigen::Matrix<Scalar, 3, 1>;
  using Mat33 = Eigen::Matrix<Scalar, 3, 3>;
  using Isometry = Eigen::Transform<Scalar, 3, Eigen::Isometry>;

  MeasurementBase(const Isometry& T_rect_vehicle, const MeasurementNoise& noise, const char* who)
      : R_rv_(T_rect_vehicle.linear()), t_rv_(T_rect_vehicle.translation()), sigma_(noise) {
    noise.validate();
    const Mat33 I = R_rv_ * R_rv_.transpose();
    require(R_rv_.allFinite() && t_rv_.allFinite() &&
                (I - Mat33::Identity()).cwiseAbs().maxCoeff() < Scalar(1e-3),
            who, ": T_rect_vehicle must be a finite rigid transform (orthonormal rotation)");
    R_ = Mat33::Zero();
    R_(0, 0) = Scalar(noise.sigma_u * noise.sigma_u);
    R_(1, 1) = Scalar(noise.sigma_v * noise.sigma_v);
    R_(2, 2) = Scalar(noise.sigma_d * noise.sigma_d);
  }

  /// Vehicle -> left rectified frame.
  Isometry T_rect_vehicle() const {
    Isometry T = Isometry::Identity();
    T.linear() = R_rv_;
    T.translation() = t_rv_;
    return T;
  }
  const MeasurementNoise& sigmas() const { return sigma_; }
  /// Constant R = diag(sigma_u², sigma_v², sigma_d²) in model space.
  Mat33 noise(const Vec3& /*z*/) const { return R_; }

 protected:
  Vec3 toRect(const Vec3& p_vehicle) const { return R_rv_ * p_vehicle + t_rv_; }
  Vec3 toVehicle(const Vec3& p_rect) const { return R_rv_.transpose() * (p_rect - t_rv_); }
  /// h = g(R p + t): H = dg/dp_rect R.
  template <class Geo>
  bool measureWith(const Geo& g, const Vec3& p_vehicle, Vec3& z, Mat33* H) const {
    using std::isfinite;
    if (!(isfinite(p_vehicle.x()) && isfinite(p_vehicle.y()) && isfinite(p_vehicle.z())))
      return f6d::detail::fail(z, H);
    const Vec3 pr = toRect(p_vehicle);
    if (H) {
      Mat33 J;
      if (!g.measure(pr, z, &J)) return f6d::detail::fail(z, H);
      // Written out: Eigen's lazy 3x3 product is not always inlined in this hot path.
      for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j)
          (*H)(i, j) = J(i, 0) * R_rv_(0, j) + J(i, 1) * R_rv_(1, j) + J(i, 2) * R_rv_(2, j);
      return true;
    }
    return g.measure(pr, z);
  }
  /// Point (vehicle) of z through g, with cov = R^T J noise J^T R.
  template <class Geo>
  bool triangulateWith(const Geo& g, const Vec3& z, Vec3& p_vehicle, Mat33* cov) const {
    if (!z.allFinite()) return f6d::detail::fail(p_vehicle, cov);
    Vec3 pr;
    Mat33 J;
    if (!g.triangulate(z, pr, &J)) return f6d::detail::fail(p_vehicle, cov);
    p_vehicle = toVehicle(pr);
    if (cov) {
      const Mat33 A = R_rv_.transpose() * J;
      cov->noalias() = A * R_ * A.transpose();
    }
    return true;
  }

  Mat33 R_rv_;
  Vec3 t_rv_;
  MeasurementNoise sigma_;
  Mat33 R_;
};

template <class Map>
Eigen::Isometry3d rectFromVehicle(const Map& map) {
  return map.T_vehicle_rect().inverse(Eigen::Isometry);
}

/// The rectified geometry g (PinholeStereo or CylindricalStereo of any scalar) as Geometry.
template <class Geometry, class G>
Geometry geometryAs(const G& g) {
  using S = typename Geometry::Scalar;
  return Geometry(S(g.fu()), S(g.fv()), S(g.cu()), S(g.cv()), S(g.baseline()));
}

}  // namespace detail

/// @brief Pinhole rectified pair, paper Eq. 4, constant (u, v, d) noise.
template <typename Scalar_ = double>
class PinholeMeasurement : public detail::MeasurementBase<Scalar_> {
  using Base = detail::MeasurementBase<Scalar_>;

 public:
  using typename Base::Isometry;
  using typename Base::Mat33;
  using typename Base::Scalar;
  using typename Base::Vec2;
  using typename Base::Vec3;
  using Geometry = PinholeStereo<Scalar>;
  static constexpr bool kCylindricalImages = false;

  /// @param geometry the rectified pinhole pair; @param T_rect_vehicle vehicle -> left rectified.
  PinholeMeasurement(const Geometry& geometry, const Isometry& T_rect_vehicle,
                     const MeasurementNoise& noise = {})
      : Base(T_rect_vehicle, noise, "PinholeMeasurement"), geo_(geometry) {}

  /// From a `RectificationMap<Camera, Pinhole<S>>` (its geometry and T_vehicle_rect).
  template <class Map>
  static PinholeMeasurement fromRectification(const Map& map, const MeasurementNoise& noise = {}) {
    static_assert(!Map::kCylindrical,
                  "PinholeMeasurement needs pinhole rectified images (RectificationMap<Camera, "
                  "Pinhole<S>>); use VirtualPinholeMeasurement or CylindricalMeasurement for "
                  "cylindrical ones");
    return PinholeMeasurement(detail::geometryAs<Geometry>(map.geometry()),
                              detail::rectFromVehicle(map).template cast<Scalar>(), noise);
  }

  const Geometry& geometry() const { return geo_; }

  /// Identity: the image measurement already is the model's. False for d <= 0 or non-finite.
  bool fromImage(const Vec3& z_image, Vec3& z) const {
    if (!z_image.allFinite() || !(z_image.z() > Scalar(0))) return detail::failed(z);
    z = z_image;
    return true;
  }
  /// Eq. 4 of R p + t; H = d(u, v, d)/dp (vehicle frame).
  bool measure(const Vec3& p_vehicle, Vec3& z, Mat33* H = nullptr) const {
    return this->measureWith(geo_, p_vehicle, z, H);
  }
  bool triangulate(const Vec3& z, Vec3& p_vehicle, Mat33* cov = nullptr) const {
    return this->triangulateWith(geo_, z, p_vehicle, cov);
  }
  bool toImage(const Vec3& p_vehicle, Vec2& uv) const {
    Vec3 z;
    if (!measure(p_vehicle, z)) return detail::failed(uv);
    uv = z.template head<2>();
    return true;
  }

 private:
  Geometry geo_;
};

/// @brief Cylindrical rectified images converted to a virtual pinhole pair (the paper's
/// approximation; see the file comment): Eq. 4 with constant R in virtual pinhole coordinates.
template <typename Scalar_ = double>
class VirtualPinholeMeasurement : public detail::MeasurementBase<Scalar_> {
  using Base = detail::MeasurementBase<Scalar_>;

 public:
  using typename Base::Isometry;
  using typename Base::Mat33;
  using typename Base::Scalar;
  using typename Base::Vec2;
  using typename Base::Vec3;
  using Geometry = CylindricalStereo<Scalar>;
  static constexpr bool kCylindricalImages = true;

  /// @param geometry the cylindrical pair; the virtual pinhole pair shares its fu, fv, cu, cv
  /// and baseline. @param noise: sigmas of the virtual pinhole coordinates (constant).
  VirtualPinholeMeasurement(const Geometry& geometry, const Isometry& T_rect_vehicle,
                            const MeasurementNoise& noise = {})
      : Base(T_rect_vehicle, noise, "VirtualPinholeMeasurement"),
        cyl_(geometry),
        pin_(geometry.fu(), geometry.fv(), geometry.cu(), geometry.cv(), geometry.baseline()) {}

  /// From a `RectificationMap<Camera, Cylindrical<S>>`.
  template <class Map>
  static VirtualPinholeMeasurement fromRectification(const Map& map,
                                                     const MeasurementNoise& noise = {}) {
    static_assert(Map::kCylindrical,
                  "VirtualPinholeMeasurement needs cylindrical rectified images "
                  "(RectificationMap<Camera, Cylindrical<S>>); use PinholeMeasurement for "
                  "pinhole ones");
    return VirtualPinholeMeasurement(detail::geometryAs<Geometry>(map.geometry()),
                                     detail::rectFromVehicle(map).template cast<Scalar>(), noise);
  }

  const Geometry& geometry() const { return cyl_; }
  /// The virtual pinhole pair of the model space.
  const PinholeStereo<Scalar>& virtualPinhole() const { return pin_; }

  /// Cylindrical (u, v, d) -> virtual pinhole (u_p, v_p, d_p) through the exact Eq. 5
  /// triangulation. False where Eq. 5 has no point (d <= 0, azimuths beyond +-90 degrees).
  bool fromImage(const Vec3& z_image, Vec3& z) const {
    if (!z_image.allFinite()) return detail::failed(z);
    Vec3 pr;
    if (!cyl_.triangulate(z_image, pr)) return detail::failed(z);
    return pin_.measure(pr, z);
  }
  bool measure(const Vec3& p_vehicle, Vec3& z, Mat33* H = nullptr) const {
    return this->measureWith(pin_, p_vehicle, z, H);
  }
  bool triangulate(const Vec3& z, Vec3& p_vehicle, Mat33* cov = nullptr) const {
    return this->triangulateWith(pin_, z, p_vehicle, cov);
  }
  /// Pixel of the cylindrical left image (Eq. 3), where the tracker works.
  bool toImage(const Vec3& p_vehicle, Vec2& uv) const {
    Vec3 z;
    if (!this->measureWith(cyl_, p_vehicle, z, nullptr)) return detail::failed(uv);
    uv = z.template head<2>();
    return true;
  }

 private:
  Geometry cyl_;
  PinholeStereo<Scalar> pin_;
};

/// @brief Full cylindrical measurement model, paper Eq. 5, constant (u, v, d) noise of the
/// cylindrical image.
template <typename Scalar_ = double>
class CylindricalMeasurement : public detail::MeasurementBase<Scalar_> {
  using Base = detail::MeasurementBase<Scalar_>;

 public:
  using typename Base::Isometry;
  using typename Base::Mat33;
  using typename Base::Scalar;
  using typename Base::Vec2;
  using typename Base::Vec3;
  using Geometry = CylindricalStereo<Scalar>;
  static constexpr bool kCylindricalImages = true;

  CylindricalMeasurement(const Geometry& geometry, const Isometry& T_rect_vehicle,
                         const MeasurementNoise& noise = {})
      : Base(T_rect_vehicle, noise, "CylindricalMeasurement"), geo_(geometry) {}

  /// From a `RectificationMap<Camera, Cylindrical<S>>`.
  template <class Map>
  static CylindricalMeasurement fromRectification(const Map& map,
                                                  const MeasurementNoise& noise = {}) {
    static_assert(Map::kCylindrical,
                  "CylindricalMeasurement needs cylindrical rectified images "
                  "(RectificationMap<Camera, Cylindrical<S>>); use PinholeMeasurement for "
                  "pinhole ones");
    return CylindricalMeasurement(detail::geometryAs<Geometry>(map.geometry()),
                                  detail::rectFromVehicle(map).template cast<Scalar>(), noise);
  }

  const Geometry& geometry() const { return geo_; }

  /// Identity (the model space is the cylindrical image); false where Eq. 5 has no point.
  bool fromImage(const Vec3& z_image, Vec3& z) const {
    Vec3 p;
    if (!z_image.allFinite() || !geo_.triangulate(z_image, p)) return detail::failed(z);
    z = z_image;
    return true;
  }
  bool measure(const Vec3& p_vehicle, Vec3& z, Mat33* H = nullptr) const {
    return this->measureWith(geo_, p_vehicle, z, H);
  }
  bool triangulate(const Vec3& z, Vec3& p_vehicle, Mat33* cov = nullptr) const {
    return this->triangulateWith(geo_, z, p_vehicle, cov);
  }
  bool toImage(const Vec3& p_vehicle, Vec2& uv) const {
    Vec3 z;
    if (!measure(p_vehicle, z)) return detail::failed(uv);
    uv = z.template head<2>();
    return true;
  }

 private:
  Geometry geo_;
};

// ---------------------------------------------------------------------------------------------
// The concept check
// ---------------------------------------------------------------------------------------------
namespace detail {

template <typename M, typename = void>
struct HasMeasTypes : std::false_type {};
template <typename M>
struct HasMeasTypes<M, std::void_t<typename M::Scalar, typename M::Vec2, typename M::Vec3,
                                   typename M::Mat33, decltype(M::kCylindricalImages)>>
    : std::true_type {};

template <typename M, typename = void>
struct HasFromImage : std::false_type {};
template <typename M>
struct HasFromImage<
    M, std::void_t<decltype(std::declval<const M&>().fromImage(
           std::declval<const typename M::Vec3&>(), std::declval<typename M::Vec3&>()))>>
    : std::is_same<decltype(std::declval<const M&>().fromImage(
                       std::declval<const typename M::Vec3&>(), std::declval<typename M::Vec3&>())),
                   bool> {};

template <typename M, typename = void>
struct HasMeasure : std::false_type {};
template <typename M>
struct HasMeasure<M, std::void_t<decltype(std::declval<const M&>().measure(
                         std::declval<const typename M::Vec3&>(), std::declval<typename M::Vec3&>(),
                         std::declval<typename M::Mat33*>()))>>
    : std::is_same<decltype(std::declval<const M&>().measure(
                       std::declval<const typename M::Vec3&>(), std::declval<typename M::Vec3&>(),
                       std::declval<typename M::Mat33*>())),
                   bool> {};

template <typename M, typename = void>
struct HasNoise : std::false_type {};
template <typename M>
struct HasNoise<M, std::void_t<decltype(std::declval<const M&>().noise(
                       std::declval<const typename M::Vec3&>()))>>
    : std::is_convertible<decltype(std::declval<const M&>().noise(
                              std::declval<const typename M::Vec3&>())),
                          typename M::Mat33> {};

template <typename M, typename = void>
struct HasTriangulate : std::false_type {};
template <typename M>
struct HasTriangulate<M,
                      std::void_t<decltype(std::declval<const M&>().triangulate(
                          std::declval<const typename M::Vec3&>(),
                          std::declval<typename M::Vec3&>(), std::declval<typename M::Mat33*>()))>>
    : std::true_type {};

template <typename M, typename = void>
struct HasToImage : std::false_type {};
template <typename M>
struct HasToImage<M,
                  std::void_t<decltype(std::declval<const M&>().toImage(
                      std::declval<const typename M::Vec3&>(), std::declval<typename M::Vec2&>()))>>
    : std::true_type {};

}  // namespace detail

/// Compile-time check that M models the measurement concept (see the file comment); each
/// missing piece has its own message. Use as `static_assert(checkMeasurementModel<M>());`.
template <typename M>
constexpr bool checkMeasurementModel() {
  static_assert(detail::HasMeasTypes<M>::value,
                "measurement model needs Scalar, Vec2, Vec3, Mat33 and kCylindricalImages");
  static_assert(detail::HasFromImage<M>::value,
                "measurement model needs bool fromImage(const Vec3& z_image, Vec3& z) const");
  static_assert(detail::HasMeasure<M>::value,
                "measurement model needs bool measure(const Vec3& p, Vec3& z, Mat33* H) const");
  static_assert(detail::HasNoise<M>::value,
                "measurement model needs Mat33 noise(const Vec3& z) const");
  static_assert(detail::HasTriangulate<M>::value,
                "measurement model needs bool triangulate(const Vec3& z, Vec3& p, Mat33* cov) "
                "const");
  static_assert(detail::HasToImage<M>::value,
                "measurement model needs bool toImage(const Vec3& p, Vec2& uv) const");
  return true;
}

static_assert(checkMeasurementModel<PinholeMeasurement<float>>());
static_assert(checkMeasurementModel<VirtualPinholeMeasurement<double>>());
static_assert(checkMeasurementModel<CylindricalMeasurement<double>>());

}  // namespace f6d::filter
