#pragma once
/// @file
/// @brief The rig's motion between two frames (paper Sections 6.1 and 7.2, Fig. 11): from the
/// 3D points of static features (RANSAC over 3-point weighted closed forms after Horn /
/// Umeyama with local optimisation, information-weighted re-estimation on the inliers,
/// Gauss-Newton on the reprojection error), from the vehicle's inertial sensors (speed and yaw
/// rate on a circular arc), and the fusion of both.
///
/// Convention: `Motion::T_curr_prev` maps a static point from the vehicle frame of frame k-1 to
/// the vehicle frame of frame k, p_k = R p_{k-1} + t. Its uncertainty is expressed by the
/// perturbation
///
///     R = Exp(dtheta) R_hat,   t = t_hat + dt,     x = (dtheta, dt) in R^6,
///
/// a rotation vector applied on the left (so in the axes of frame k) and the translation itself;
/// `Motion::covariance` is the covariance of x.
///
/// Measurement-model concept (the `Model` of EgoMotionEstimator::estimate; the filter module's
/// measurement models have exactly this shape):
///
///     using Scalar = float or double;
///     using Vec3 = Eigen::Matrix<Scalar, 3, 1>;  using Mat33 = Eigen::Matrix<Scalar, 3, 3>;
///     bool measure(const Vec3& p_vehicle, Vec3& z, Mat33* d_z_d_p) const;  // false: not seen
///     Mat33 noise(const Vec3& z) const;                                    // covariance of z
///
/// Threading: an EgoMotionEstimator is not to be shared between threads that call estimate() at
/// the same time (its workspaces are members). Its passes over the points run on the f6d thread
/// pool in chunks fixed by the point count alone, and the chunks' sums are added in chunk order,
/// so results are bit-identical for any thread count.

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
#include <type_traits>
#include <vector>

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <Eigen/SVD>

#include "f6d/core/error.hpp"
#include "f6d/core/parallel.hpp"

namespace f6d::motion {

using Mat66 = Eigen::Matrix<double, 6, 6>;
using Vec6 = Eigen::Matrix<double, 6, 1>;

/// The motion of the vehicle frame between frame k-1 and frame k.
struct Motion {
  /// Vehicle frame of frame k-1 -> vehicle frame of frame k: p_k = T_curr_prev * p_{k-1} for
  /// static points.
  Eigen::Isometry3d T_curr_prev = Eigen::Isometry3d::Identity();
  /// Covariance of (rotation vector dtheta, translation t) with R = Exp(dtheta) R_hat: the
  /// rotation vector in the axes of frame k (see the file comment). Units rad^2, m^2, rad m.
  Mat66 covariance = Mat66::Zero();
  double dt = 0;    ///< s, time from frame k-1 to frame k
  int inliers = 0;  ///< points used by the final estimate (0 for odometry)
  bool valid = false;
};

/// Parameters of EgoMotionEstimator.
struct EgoMotionParams {
  int ransac_iterations = 100;  ///< most 3-point hypotheses (fewer when confident)
  double inlier_chi2 = 11.34;   ///< Mahalanobis gate, 3 dof (99 %)
  int min_inliers = 12;         ///< fewer: the estimate is not valid
  std::uint64_t seed = 1;       ///< of the std::mt19937_64 that draws the minimal sets
  int refine_iterations = 5;    ///< Gauss-Newton steps on the reprojection error (0: none)

  void validate() const {
    require(ransac_iterations >= 1, "EgoMotionParams::ransac_iterations must be >= 1 (is ",
            ransac_iterations, ")");
    require(std::isfinite(inlier_chi2) && inlier_chi2 > 0,
            "EgoMotionParams::inlier_chi2 must be positive and finite (is ", inlier_chi2, ")");
    require(min_inliers >= 3, "EgoMotionParams::min_inliers must be >= 3 (is ", min_inliers, ")");
    require(refine_iterations >= 0, "EgoMotionParams::refine_iterations must be >= 0 (is ",
            refine_iterations, ")");
  }
};

namespace detail {

inline Eigen::Matrix3d skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d m;
  m << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return m;
}

/// Exp of a rotation vector.
inline Eigen::Matrix3d expSO3(const Eigen::Vector3d& w) {
  const double a = w.norm();
  if (a < 1e-12) return Eigen::Matrix3d::Identity() + skew(w);
  return Eigen::AngleAxisd(a, w / a).toRotationMatrix();
}

/// Log of a rotation matrix (rotation vector).
inline Eigen::Vector3d logSO3(const Eigen::Matrix3d& R) {
  const Eigen::AngleAxisd aa(R);
  return aa.angle() * aa.axis();
}

/// x^T S^-1 x for a symmetric 3x3 S; +inf when S is not positive definite.
inline double mahalanobis3(const Eigen::Matrix3d& S, const Eigen::Vector3d& x) {
  const double a = S(0, 0), b = S(0, 1), c = S(0, 2), d = S(1, 1), e = S(1, 2), f = S(2, 2);
  const double A = d * f - e * e, B = c * e - b * f, C = b * e - c * d;
  const double det = a * A + b * B + c * C;
  if (!(det > 0) || !(a > 0)) return std::numeric_limits<double>::infinity();
  const double D = a * f - c * c, E = b * c - a * e, F = a * d - b * b;
  const double q = x.x() * (A * x.x() + B * x.y() + C * x.z()) +
                   x.y() * (B * x.x() + D * x.y() + E * x.z()) +
                   x.z() * (C * x.x() + E * x.y() + F * x.z());
  return q / det;
}

/// Inverse of a symmetric 3x3; false when not positive definite.
inline bool inverseSpd3(const Eigen::Matrix3d& S, Eigen::Matrix3d& W) {
  const double a = S(0, 0), b = S(0, 1), c = S(0, 2), d = S(1, 1), e = S(1, 2), f = S(2, 2);
  const double A = d * f - e * e, B = c * e - b * f, C = b * e - c * d;
  const double det = a * A + b * B + c * C;
  if (!(det > 0) || !(a > 0)) return false;
  const double id = 1.0 / det;
  W(0, 0) = A * id;
  W(0, 1) = W(1, 0) = B * id;
  W(0, 2) = W(2, 0) = C * id;
  W(1, 1) = (a * f - c * c) * id;
  W(1, 2) = W(2, 1) = (b * c - a * e) * id;
  W(2, 2) = (a * d - b * b) * id;
  return true;
}

template <class M, class = void>
struct HasModelTypes : std::false_type {};
template <class M>
struct HasModelTypes<M, std::void_t<typename M::Scalar, typename M::Vec3, typename M::Mat33>>
    : std::true_type {};
template <class M, class = void>
struct HasMeasure : std::false_type {};
template <class M>
struct HasMeasure<M, std::void_t<decltype(std::declval<const M&>().measure(
                         std::declval<const typename M::Vec3&>(), std::declval<typename M::Vec3&>(),
                         std::declval<typename M::Mat33*>()))>>
    : std::is_convertible<decltype(std::declval<const M&>().measure(
                              std::declval<const typename M::Vec3&>(),
                              std::declval<typename M::Vec3&>(),
                              std::declval<typename M::Mat33*>())),
                          bool> {};
template <class M, class = void>
struct HasNoise : std::false_type {};
template <class M>
struct HasNoise<M, std::void_t<decltype(std::declval<const M&>().noise(
                       std::declval<const typename M::Vec3&>()))>>
    : std::is_convertible<decltype(std::declval<const M&>().noise(
                              std::declval<const typename M::Vec3&>())),
                          typename M::Mat33> {};

/// (1 - cos a) / a and sin a / a and their derivatives, safe at a = 0.
inline void arcFunctions(double a, double& f1, double& f2, double& df1, double& df2) {
  if (std::abs(a) < 1e-4) {
    const double a2 = a * a;
    f1 = a / 2 - a * a2 / 24;
    f2 = 1 - a2 / 6;
    df1 = 0.5 - a2 / 8;
    df2 = -a / 3;
  } else {
    const double s = std::sin(a), c = std::cos(a);
    f1 = (1 - c) / a;
    f2 = s / a;
    df1 = (a * s - (1 - c)) / (a * a);
    df2 = (a * c - s) / (a * a);
  }
}

}  // namespace detail

/// Written concept of the measurement model of EgoMotionEstimator::estimate (see the file
/// comment); the static_asserts name what is missing.
template <class Model>
constexpr bool checkMeasurementModel() {
  static_assert(detail::HasModelTypes<Model>::value,
                "measurement model: needs the types Scalar, Vec3 and Mat33");
  if constexpr (detail::HasModelTypes<Model>::value) {
    static_assert(std::is_floating_point_v<typename Model::Scalar>,
                  "measurement model: Scalar must be float or double");
    static_assert(detail::HasMeasure<Model>::value,
                  "measurement model: needs bool measure(const Vec3&, Vec3&, Mat33*) const");
    static_assert(detail::HasNoise<Model>::value,
                  "measurement model: needs Mat33 noise(const Vec3& z) const");
  }
  return true;
}

/// @brief Weighted closed form of the rigid transform b_i ~ T_b_a a_i (Umeyama 1991 without
/// scale; Horn 1987): minimises sum w_i |b_i - R a_i - t|^2 through the SVD of the weighted
/// cross-covariance. Exact on noise-free points.
/// @return false when n < 3, the weights sum to zero or the points are collinear (the rotation
/// is then not determined); T_b_a is left unchanged.
/// Throws InvalidArgument for n < 0, null arrays, negative or non-finite weights.
inline bool weightedRigidTransform(const Eigen::Vector3d* a, const Eigen::Vector3d* b,
                                   const double* w, int n, Eigen::Isometry3d& T_b_a) {
  require(n >= 0, "weightedRigidTransform: n must be >= 0 (is ", n, ")");
  if (n == 0) return false;
  require(a && b && w, "weightedRigidTransform: null point or weight array");
  double sw = 0;
  Eigen::Vector3d ca = Eigen::Vector3d::Zero(), cb = Eigen::Vector3d::Zero();
  for (int i = 0; i < n; ++i) {
    require(std::isfinite(w[i]) && w[i] >= 0, "weightedRigidTransform: weight ", i,
            " must be finite and >= 0 (is ", w[i], ")");
    sw += w[i];
    ca += w[i] * a[i];
    cb += w[i] * b[i];
  }
  if (n < 3 || !(sw > 0)) return false;
  ca /= sw;
  cb /= sw;
  Eigen::Matrix3d S = Eigen::Matrix3d::Zero();
  double spread = 0;
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d da = a[i] - ca;
    S.noalias() += (w[i] * (b[i] - cb)) * da.transpose();
    spread += w[i] * da.squaredNorm();
  }
  if (!S.allFinite()) return false;
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(S, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::Vector3d sv = svd.singularValues();
  // Collinear (or coincident) points: the second singular value vanishes.
  if (!(sv(1) > 1e-12 * std::max(spread, 1e-300)) || !(sv(0) > 0)) return false;
  Eigen::Matrix3d U = svd.matrixU();
  const Eigen::Matrix3d V = svd.matrixV();
  if ((U * V.transpose()).determinant() < 0) U.col(2) = -U.col(2);
  const Eigen::Matrix3d R = U * V.transpose();
  T_b_a.setIdentity();
  T_b_a.linear() = R;
  T_b_a.translation() = cb - R * ca;
  return true;
}

/// @brief The vehicle's motion from its odometry: speed v (m/s, along the vehicle's +z) and yaw
/// rate w (rad/s, about +y; positive turns left, towards +x) held constant over dt, so the
/// vehicle drives a circular arc in the road plane. With a = w dt the vehicle of frame k sits
/// at (v/w (1 - cos a), 0, v/w sin a) in frame k-1, heading rotated by a about +y; hence
///
///     R = Ry(-a),   t = v dt ((1 - cos a)/a, 0, -sin a / a).
///
/// Covariance: J diag(speed_sigma^2, yaw_rate_sigma^2) J^T with J = d(dtheta, t)/d(v, w); rank 2
/// (the planar model has no uncertainty in pitch, roll or height), which fuseMotion handles.
/// Throws InvalidArgument for non-finite input, dt <= 0 or negative sigmas.
inline Motion motionFromOdometry(double speed, double yaw_rate, double dt, double speed_sigma,
                                 double yaw_rate_sigma) {
  require(std::isfinite(speed), "motionFromOdometry: speed must be finite (is ", speed, ")");
  require(std::isfinite(yaw_rate), "motionFromOdometry: yaw_rate must be finite (is ", yaw_rate,
          ")");
  require(std::isfinite(dt) && dt > 0, "motionFromOdometry: dt must be positive and finite (is ",
          dt, ")");
  require(std::isfinite(speed_sigma) && speed_sigma >= 0,
          "motionFromOdometry: speed_sigma must be finite and >= 0 (is ", speed_sigma, ")");
  require(std::isfinite(yaw_rate_sigma) && yaw_rate_sigma >= 0,
          "motionFromOdometry: yaw_rate_sigma must be finite and >= 0 (is ", yaw_rate_sigma, ")");
  const double a = yaw_rate * dt;
  double f1, f2, df1, df2;
  detail::arcFunctions(a, f1, f2, df1, df2);
  Motion m;
  m.T_curr_prev.setIdentity();
  m.T_curr_prev.linear() = Eigen::AngleAxisd(-a, Eigen::Vector3d::UnitY()).toRotationMatrix();
  m.T_curr_prev.translation() = speed * dt * Eigen::Vector3d(f1, 0, -f2);
  Eigen::Matrix<double, 6, 2> J = Eigen::Matrix<double, 6, 2>::Zero();
  J(1, 1) = -dt;  // dtheta_y = -dt dw
  J(3, 0) = dt * f1;
  J(5, 0) = -dt * f2;
  J(3, 1) = speed * dt * dt * df1;
  J(5, 1) = -speed * dt * dt * df2;
  const Eigen::Vector2d var(speed_sigma * speed_sigma, yaw_rate_sigma * yaw_rate_sigma);
  m.covariance = J * var.asDiagonal() * J.transpose();
  m.dt = dt;
  m.inliers = 0;
  m.valid = true;
  return m;
}

/// @brief Information-weighted fusion of two estimates of the same motion (e.g. vision and
/// odometry). With the difference x = (Log(R_b R_a^T), t_b - t_a) of b from a in the
/// perturbation of the file comment, the fused estimate is a moved by K x, K = P_a (P_a + P_b)^-1,
/// covariance (I - K) P_a: the information-weighted mean (P_a^-1 + P_b^-1)^-1 (P_a^-1 a + P_b^-1
/// b) where both are invertible, and still defined when one covariance is singular (odometry).
/// An invalid input yields the other one; both invalid: an invalid Motion.
/// Throws InvalidArgument when the two dt differ, NumericalError when P_a + P_b is singular.
inline Motion fuseMotion(const Motion& a, const Motion& b) {
  if (!a.valid && !b.valid) return Motion{};
  if (!a.valid) return b;
  if (!b.valid) return a;
  require(std::abs(a.dt - b.dt) <= 1e-9 * std::max(std::abs(a.dt), std::abs(b.dt)),
          "fuseMotion: the two motions cover different times (dt ", a.dt, " and ", b.dt, ")");
  require(a.covariance.allFinite() && b.covariance.allFinite(),
          "fuseMotion: covariances must be finite");
  const Eigen::Matrix3d Ra = a.T_curr_prev.linear(), Rb = b.T_curr_prev.linear();
  Vec6 x;
  x.head<3>() = detail::logSO3(Rb * Ra.transpose());
  x.tail<3>() = b.T_curr_prev.translation() - a.T_curr_prev.translation();
  const Mat66 Pa = 0.5 * (a.covariance + a.covariance.transpose());
  const Mat66 Pb = 0.5 * (b.covariance + b.covariance.transpose());
  const Eigen::LDLT<Mat66> ldlt(Pa + Pb);
  require<NumericalError>(
      ldlt.info() == Eigen::Success && ldlt.isPositive() && ldlt.vectorD().minCoeff() > 1e-300,
      "fuseMotion: the sum of the two covariances is singular");
  const Mat66 K = ldlt.solve(Pa).transpose();  // Pa (Pa+Pb)^-1, both symmetric
  const Vec6 dx = K * x;
  Motion m;
  m.T_curr_prev.setIdentity();
  m.T_curr_prev.linear() = detail::expSO3(dx.head<3>()) * Ra;
  m.T_curr_prev.translation() = a.T_curr_prev.translation() + dx.tail<3>();
  const Mat66 P = (Mat66::Identity() - K) * Pa;
  m.covariance = 0.5 * (P + P.transpose());
  m.dt = a.dt;
  m.inliers = std::max(a.inliers, b.inliers);
  m.valid = true;
  return m;
}

/// @brief Ego-motion from the 3D points of static-world candidates seen in two frames.
///
/// 1. RANSAC: up to ransac_iterations minimal sets of 3 points drawn by
///    std::mt19937_64(seed); each hypothesis (weighted closed form on its 3 points) is scored
///    on a fixed, evenly spaced subset of at most kScoreSamples points by the truncated
///    Mahalanobis cost sum min(d_i^2, chi2) (MSAC), d_i^2 = e_i^T (C_curr + R C_prev R^T)^-1 e_i
///    with e_i = p_curr - T p_prev. Hypotheses are scored in parallel, in rounds of kRoundSize
///    split into fixed chunks; after a round RANSAC stops when the lowest-cost hypothesis'
///    inlier fraction f makes the hypotheses drawn >= log(0.01) / log(1 - f^3) (99 %).
/// 2. Local optimisation of the kLocalCandidates lowest-cost hypotheses on the scoring points
///    within the gate: the weighted closed form on them (weights 1 / trace(C_prev + C_curr),
///    which the depth variance dominates), then Gauss-Newton steps on the 3D residuals
///    weighted by (C_curr + R C_prev R^T)^-1; a step is kept when it lowers the cost.
/// 3. Over all points: inliers d_i^2 < chi2 and an information-weighted Gauss-Newton step on
///    their 3D residuals (k3dRounds of them, fewer once the step is below 0.2 sigma).
/// 4. Gauss-Newton on the reprojection error r_i = z_i - h(T p_prev_i) through the model with
///    the covariance S_i = noise(z_i) + H R C_prev R^T H^T and the analytic Jacobian
///    d r / d x = -H [-(R p_prev)^, I] for the perturbation x of the file comment, over the
///    points with r_i^T S_i^-1 r_i < chi2 at the current estimate (among those whose 3D d_i^2
///    of step 3 was below 4 chi2). A full pass linearises
///    (H, S_i, the normal matrix N = sum J_i^T S_i^-1 J_i); the passes after it keep those and
///    recompute the residuals, the gate and the gradient (chord iterations) until the estimate
///    has moved by more than 0.01 rad or 0.05 m from the linearisation point or the gated set
///    changed by more than 2 %, which starts a new full pass. Stops after refine_iterations
///    steps or a step dx with dx^T N dx < 0.05.
/// 5. Covariance: the inverse of the normal matrix of the last full pass.
///
/// The estimate is not valid (return false) when fewer than max(3, min_inliers) points are
/// consistent with it or a normal matrix is singular. `inlier` marks the points within the
/// reprojection gate of the last pass; out.inliers is their count.
class EgoMotionEstimator {
 public:
  /// Points on which RANSAC hypotheses are scored.
  static constexpr int kScoreSamples = 128;

  explicit EgoMotionEstimator(const EgoMotionParams& p = {}) : p_(p) { p_.validate(); }

  const EgoMotionParams& params() const noexcept { return p_; }

  /// Sizes the workspaces for n points so that estimate() does not allocate up to that count.
  void reserve(int n) {
    require(n >= 0, "EgoMotionEstimator::reserve: n must be >= 0 (is ", n, ")");
    const auto s = static_cast<std::size_t>(n);
    a_.reserve(s);
    b_.reserve(s);
    w_.reserve(s);
    fa_.reserve(s);
    fb_.reserve(s);
    fw_.reserve(s);
    flag_.reserve(s);
    cand_.reserve(s);
    W_.reserve(s);
    HtW_.reserve(s);
    hyp_.reserve(static_cast<std::size_t>(p_.ransac_iterations));
    order_.reserve(static_cast<std::size_t>(p_.ransac_iterations));
    score_.reserve(static_cast<std::size_t>(kScoreSamples));
  }

  /// @brief Estimates the motion from frame k-1 to frame k.
  /// @param model   measurement model of frame k (concept in the file comment)
  /// @param p_prev  vehicle-frame points of frame k-1, with covariances C_prev
  /// @param p_curr  the same features' vehicle-frame points in frame k, covariances C_curr
  /// @param z_curr  their measurements in frame k (what `model` predicts from a point)
  /// @param n       number of points
  /// @param dt      time between the frames (s), copied to out.dt
  /// @param out     the motion; out.valid tells whether the estimate holds
  /// @param inlier  optional, n entries: 1 for the points the final estimate used
  /// @return out.valid
  /// Throws InvalidArgument for n < 0, null arrays, dt <= 0 and non-finite points, covariances
  /// or measurements (naming the point).
  template <class Model>
  bool estimate(const Model& model, const Eigen::Vector3f* p_prev, const Eigen::Matrix3f* C_prev,
                const Eigen::Vector3f* p_curr, const Eigen::Matrix3f* C_curr,
                const Eigen::Vector3f* z_curr, int n, double dt, Motion& out,
                std::uint8_t* inlier = nullptr) {
    static_assert(checkMeasurementModel<Model>());
    require(n >= 0, "EgoMotionEstimator::estimate: n must be >= 0 (is ", n, ")");
    require(std::isfinite(dt) && dt > 0,
            "EgoMotionEstimator::estimate: dt must be positive and finite (is ", dt, ")");
    require(n == 0 || (p_prev && C_prev && p_curr && C_curr && z_curr),
            "EgoMotionEstimator::estimate: null input array");
    const auto sn = static_cast<std::size_t>(n);
    a_.resize(sn);
    b_.resize(sn);
    w_.resize(sn);
    flag_.resize(sn);
    cand_.resize(sn);
    for (int i = 0; i < n; ++i) {
      require(p_prev[i].allFinite() && p_curr[i].allFinite() && z_curr[i].allFinite(),
              "EgoMotionEstimator::estimate: point ", i, " is not finite");
      require(C_prev[i].allFinite() && C_curr[i].allFinite(),
              "EgoMotionEstimator::estimate: covariance of point ", i, " is not finite");
      a_[i] = p_prev[i].cast<double>();
      b_[i] = p_curr[i].cast<double>();
      const double tr = double(C_prev[i].trace()) + double(C_curr[i].trace());
      w_[i] = tr > 0 ? 1.0 / tr : 0.0;
    }
    out = Motion{};
    out.dt = dt;
    if (inlier) std::fill(inlier, inlier + n, std::uint8_t(0));
    const int need = std::max(3, p_.min_inliers);
    if (n < need) return false;

    // 1. RANSAC: hypotheses scored in parallel; 2. local optimisation of the best few
    const int m = std::min(n, kScoreSamples);
    prepareScoring(m, C_prev, C_curr);
    const int H = p_.ransac_iterations;
    hyp_.resize(static_cast<std::size_t>(H));
    {
      std::mt19937_64 rng(p_.seed);
      const auto draw = [&] {
        return static_cast<int>(((rng() >> 32) * static_cast<std::uint64_t>(n)) >> 32);
      };
      for (Hypothesis& h : hyp_) {
        for (int k = 0; k < 3; ++k) h.idx[k] = draw();
        h.cost = std::numeric_limits<double>::infinity();
      }
    }
    // Rounds of kRoundSize hypotheses in kRoundChunks fixed chunks; after each round RANSAC
    // stops once the best hypothesis' inlier fraction f makes a further all-inlier sample
    // unlikely to be missed: done >= log(0.01) / log(1 - f^3) (99 % confidence).
    int done = 0;
    while (done < H) {
      const int rb = done, re = std::min(H, done + kRoundSize);
      const int chunks = std::min(re - rb, kRoundChunks);
      parallelForChunks(0, chunks, chunks, [&](int cb, int ce) {
        for (int c = cb; c < ce; ++c) {
          double bound = std::numeric_limits<double>::infinity();
          const int kb = rb + chunkBegin(re - rb, chunks, c);
          const int ke = rb + chunkBegin(re - rb, chunks, c + 1);
          for (int k = kb; k < ke; ++k) {
            Hypothesis& h = hyp_[static_cast<std::size_t>(k)];
            h.inliers = 0;
            if (h.idx[0] == h.idx[1] || h.idx[0] == h.idx[2] || h.idx[1] == h.idx[2]) continue;
            Eigen::Vector3d sa[3], sb[3];
            double sw[3];
            for (int j = 0; j < 3; ++j) {
              const auto i = static_cast<std::size_t>(h.idx[j]);
              sa[j] = a_[i];
              sb[j] = b_[i];
              sw[j] = w_[i];
            }
            if (!weightedRigidTransform(sa, sb, sw, 3, h.T)) continue;
            h.cost = score(h.T, bound, nullptr, nullptr, &h.inliers);
            bound = std::min(bound, h.cost);
          }
        }
      });
      done = re;
      int best_k = -1;
      for (int k = 0; k < done; ++k) {
        const Hypothesis& h = hyp_[static_cast<std::size_t>(k)];
        if (std::isfinite(h.cost) &&
            (best_k < 0 || h.cost < hyp_[static_cast<std::size_t>(best_k)].cost))
          best_k = k;
      }
      if (best_k < 0) continue;
      const double f = double(hyp_[static_cast<std::size_t>(best_k)].inliers) / m;
      const double f3 = f * f * f;
      if (f3 >= 1.0 || (f3 > 0 && done >= std::log(0.01) / std::log1p(-f3))) break;
    }
    const int H_done = done;
    // The kLocalCandidates lowest costs (ties: lower index), each refined on its inliers.
    order_.resize(static_cast<std::size_t>(H_done));
    for (int k = 0; k < H_done; ++k) order_[static_cast<std::size_t>(k)] = k;
    const int cand = std::min(H_done, kLocalCandidates);
    std::partial_sort(order_.begin(), order_.begin() + cand, order_.end(), [&](int x, int y) {
      const double cx = hyp_[static_cast<std::size_t>(x)].cost;
      const double cy = hyp_[static_cast<std::size_t>(y)].cost;
      return cx < cy || (cx == cy && x < y);
    });
    Eigen::Isometry3d best = Eigen::Isometry3d::Identity();
    double best_cost = std::numeric_limits<double>::infinity();
    for (int k = 0; k < cand; ++k) {
      const Hypothesis& h = hyp_[static_cast<std::size_t>(order_[static_cast<std::size_t>(k)])];
      if (!std::isfinite(h.cost)) break;
      Eigen::Isometry3d T = h.T;
      double cost = h.cost;
      for (int lo = 0; lo < kLocalRounds; ++lo) {
        Mat66 N3;
        Vec6 g3;
        score(T, std::numeric_limits<double>::infinity(), &N3, &g3);
        Eigen::Isometry3d T2 = T;
        double c2 = step(N3, g3, T2) ? score(T2, cost) : std::numeric_limits<double>::infinity();
        Eigen::Isometry3d Tc;
        if (lo == 0 && weightedRigidTransform(fa_.data(), fb_.data(), fw_.data(),
                                              static_cast<int>(fa_.size()), Tc)) {
          const double cc = score(Tc, std::min(cost, c2));
          if (cc < c2) {
            c2 = cc;
            T2 = Tc;
          }
        }
        if (!(c2 < cost)) break;
        cost = c2;
        T = T2;
      }
      if (cost < best_cost) {
        best_cost = cost;
        best = T;
      }
    }
    if (!std::isfinite(best_cost)) return false;

    // 3. Gauss-Newton steps on the 3D residuals of all points with their full covariances
    // (information-weighted re-estimation), the inliers gated anew each time
    Eigen::Isometry3d T = best;
    Mat66 N;
    Vec6 g;
    for (int round = 0; round < k3dRounds; ++round) {
      const int cnt = classify(T, C_prev, C_curr, N, g);
      if (cnt < need) return false;
      double moved = 0;
      if (!step(N, g, T, &moved)) return false;
      if (moved < kConvergedChi2) break;
    }

    // 4. Gauss-Newton on the reprojection error over the points within the gate at the
    // current estimate. A full pass linearises (Jacobians, weights, normal matrix N); the
    // passes after it keep them and recompute residuals, gate and gradient only, until the
    // estimate has moved far from the linearisation point or the gated set has changed.
    int used = fullPass(model, T, C_prev, z_curr, N, g);
    if (used < need) return false;
    Eigen::LDLT<Mat66> ldlt(N);
    Eigen::Isometry3d T_lin = T;
    int used_lin = used;
    for (int it = 0; it < p_.refine_iterations; ++it) {
      if (ldlt.info() != Eigen::Success || !ldlt.isPositive()) return false;
      const Vec6 dx = ldlt.solve(g);
      if (!dx.allFinite()) return false;
      T.linear() = (detail::expSO3(dx.head<3>()) * T.linear()).eval();
      T.translation() += dx.tail<3>();
      if (dx.dot(N * dx) < kConvergedChi2) break;  // the last pass holds at the new estimate
      const double moved_r = detail::logSO3(T.linear() * T_lin.linear().transpose()).norm();
      const double moved_t = (T.translation() - T_lin.translation()).norm();
      const int light = lightPass(model, T, z_curr, g);
      if (moved_r > kRelinearizeAngle || moved_t > kRelinearizeShift ||
          std::abs(light - used_lin) > std::max(2, used_lin / 50)) {
        used = fullPass(model, T, C_prev, z_curr, N, g);
        ldlt.compute(N);
        T_lin = T;
        used_lin = used;
      } else {
        used = light;
      }
      if (used < need) return false;
    }

    // 5. covariance: the inverse of the normal matrix of the last full pass
    if (ldlt.info() != Eigen::Success || !ldlt.isPositive() ||
        !(ldlt.vectorD().minCoeff() > 1e-12 * ldlt.vectorD().maxCoeff()))
      return false;
    Mat66 P = ldlt.solve(Mat66::Identity());
    P = (0.5 * (P + P.transpose())).eval();
    if (!P.allFinite()) return false;
    // Re-orthonormalise the rotation (products of Exp steps).
    const Eigen::Quaterniond q(T.linear());
    T.linear() = q.normalized().toRotationMatrix();
    out.T_curr_prev = T;
    out.covariance = P;
    out.inliers = used;
    out.valid = true;
    if (inlier)
      for (int i = 0; i < n; ++i) inlier[i] = flag_[static_cast<std::size_t>(i)] == 2 ? 1 : 0;
    return true;
  }

 private:
  struct Hypothesis {
    int idx[3];
    Eigen::Isometry3d T;
    double cost;
    int inliers;  ///< scoring points within the gate (exact where the cost is)
  };

  static constexpr int kMaxChunks = 16;
  static constexpr int kRoundSize = 16;          ///< hypotheses between two stopping tests
  static constexpr int kRoundChunks = 4;         ///< fixed chunks per round: independent of threads
  static constexpr int kLocalCandidates = 3;     ///< best hypotheses refined on their inliers
  static constexpr double kCandidateFactor = 4;  ///< 3D d^2 < 4 chi2: refinement candidate
  static constexpr int kLocalRounds = 3;         ///< refits per candidate
  static constexpr int k3dRounds = 1;            ///< 3D Gauss-Newton steps after the closed form
  static constexpr double kConvergedChi2 = 0.05;     ///< step dx^T N dx (about 0.2 sigma)
  static constexpr double kRelinearizeAngle = 0.01;  ///< rad moved since the full pass
  static constexpr double kRelinearizeShift = 0.05;  ///< m moved since the full pass

  static int chunkCount(int n) { return std::max(1, std::min(kMaxChunks, n / 256)); }
  static int chunkBegin(int n, int chunks, int k) {
    return static_cast<int>(static_cast<long long>(n) * k / chunks);
  }

  /// The m evenly spaced scoring points with their covariances in double.
  void prepareScoring(int m, const Eigen::Matrix3f* C_prev, const Eigen::Matrix3f* C_curr) {
    const int n = static_cast<int>(a_.size());
    score_.resize(static_cast<std::size_t>(m));
    for (int s = 0; s < m; ++s) {
      const int i = static_cast<int>(static_cast<long long>(s) * n / m);
      ScorePoint& sp = score_[static_cast<std::size_t>(s)];
      sp.i = i;
      sp.Cp = C_prev[i].cast<double>();
      sp.Cc = C_curr[i].cast<double>();
    }
  }

  /// MSAC cost sum min(d^2, chi2) of T on the scoring points, stopping once above `bound`;
  /// with N and g the normal equations of a 3D Gauss-Newton step over the points within the
  /// gate.
  double score(const Eigen::Isometry3d& T, double bound, Mat66* N = nullptr, Vec6* g = nullptr,
               int* inliers = nullptr) {
    const Eigen::Matrix3d R = T.linear();
    if (inliers) *inliers = 0;
    if (N) {
      N->setZero();
      g->setZero();
      fa_.clear();
      fb_.clear();
      fw_.clear();
    }
    double cost = 0;
    for (const ScorePoint& sp : score_) {
      if (cost > bound) break;
      const auto i = static_cast<std::size_t>(sp.i);
      const Eigen::Vector3d q = R * a_[i];
      const Eigen::Vector3d e = b_[i] - q - T.translation();
      const Eigen::Matrix3d G = R * sp.Cp;
      Eigen::Matrix3d S;
      for (int r = 0; r < 3; ++r)
        for (int c = r; c < 3; ++c) S(r, c) = sp.Cc(r, c) + G.row(r).dot(R.row(c));
      S(1, 0) = S(0, 1);
      S(2, 0) = S(0, 2);
      S(2, 1) = S(1, 2);
      if (!N) {
        const double d2 = detail::mahalanobis3(S, e);
        cost += std::min(p_.inlier_chi2, d2);
        if (inliers) *inliers += d2 < p_.inlier_chi2;
        continue;
      }
      Eigen::Matrix3d W;
      if (!detail::inverseSpd3(S, W)) {
        cost += p_.inlier_chi2;
        continue;
      }
      const Eigen::Vector3d We = W * e;
      const double d2 = e.dot(We);
      cost += std::min(p_.inlier_chi2, d2);
      if (d2 < p_.inlier_chi2) {
        accumulate(q, W, We, *N, *g);
        fa_.push_back(a_[i]);
        fb_.push_back(b_[i]);
        fw_.push_back(w_[i]);
      }
    }
    if (N) symmetrize(*N);
    return cost;
  }

  /// Adds the Gauss-Newton blocks of one point, B^T A B and B^T h with B = [-q^, I] (upper
  /// triangle of N): N_rr = -q^ A q^, N_rt = q^ A, N_tt = A; g = (q x h, h).
  static void accumulate(const Eigen::Vector3d& q, const Eigen::Matrix3d& A,
                         const Eigen::Vector3d& h, Mat66& N, Vec6& g) {
    // Column j of q^ A is q x A_j. -q^ A q^ = (q^ A)(q^)^T, whose row r is
    // (q x (q^ A)_row r)^T; only the upper triangle is accumulated (see symmetrize).
    Eigen::Matrix3d QA;
    for (int j = 0; j < 3; ++j) QA.col(j) = q.cross(A.col(j));
    for (int r = 0; r < 3; ++r) {
      const Eigen::Vector3d m = q.cross(QA.row(r).transpose());
      for (int c = r; c < 3; ++c) N(r, c) += m(c);
    }
    N.block<3, 3>(0, 3) += QA;
    for (int r = 0; r < 3; ++r)
      for (int c = r; c < 3; ++c) N(3 + r, 3 + c) += A(r, c);
    g.head<3>() += q.cross(h);
    g.tail<3>() += h;
  }

  /// Copies the upper triangle of N to the lower one.
  /// Sums the per-chunk normal matrices, gradients and counts (chunk order: the same result for
  /// any thread count); returns the count.
  static int sumChunks(int chunks, const std::array<Mat66, kMaxChunks>& Ns,
                       const std::array<Vec6, kMaxChunks>& gs,
                       const std::array<int, kMaxChunks>& counts, Mat66& N, Vec6& g) {
    N.setZero();
    g.setZero();
    int total = 0;
    for (int c = 0; c < chunks; ++c) {
      const auto k = static_cast<std::size_t>(c);
      N += Ns[k];
      g += gs[k];
      total += counts[k];
    }
    symmetrize(N);
    return total;
  }

  static void symmetrize(Mat66& N) {
    for (int r = 1; r < 6; ++r)
      for (int c = 0; c < r; ++c) N(r, c) = N(c, r);
  }

  /// T <- (Exp(dx_r) R, t + dx_t) with N dx = g, chi2 = dx^T N dx; false when N is not
  /// positive definite.
  static bool step(const Mat66& N, const Vec6& g, Eigen::Isometry3d& T, double* chi2 = nullptr) {
    const Eigen::LDLT<Mat66> ldlt(N);
    if (ldlt.info() != Eigen::Success || !ldlt.isPositive()) return false;
    const Vec6 dx = ldlt.solve(g);
    if (!dx.allFinite()) return false;
    if (chi2) *chi2 = dx.dot(N * dx);
    T.linear() = (detail::expSO3(dx.head<3>()) * T.linear()).eval();
    T.translation() += dx.tail<3>();
    return true;
  }

  /// flag_[i] = 1 for d_i^2 < chi2 and the normal equations N dx = g of a Gauss-Newton step
  /// on the 3D residuals of those points; returns their count (deterministic chunk sums).
  int classify(const Eigen::Isometry3d& T, const Eigen::Matrix3f* C_prev,
               const Eigen::Matrix3f* C_curr, Mat66& N, Vec6& g) {
    const int n = static_cast<int>(a_.size());
    const int chunks = chunkCount(n);
    const Eigen::Matrix3d R = T.linear();
    const Eigen::Vector3d t = T.translation();
    std::array<Mat66, kMaxChunks> Ns;
    std::array<Vec6, kMaxChunks> gs;
    std::array<int, kMaxChunks> counts{};
    parallelForChunks(0, chunks, chunks, [&](int cb, int ce) {
      for (int k = cb; k < ce; ++k) {
        Mat66 Nc = Mat66::Zero();
        Vec6 gc = Vec6::Zero();
        int c = 0;
        for (int i = chunkBegin(n, chunks, k), e = chunkBegin(n, chunks, k + 1); i < e; ++i) {
          const auto j = static_cast<std::size_t>(i);
          flag_[j] = 0;
          cand_[j] = 0;
          const Eigen::Vector3d q = R * a_[j];
          const Eigen::Vector3d r = b_[j] - q - t;
          const Eigen::Matrix3d G = R * C_prev[i].cast<double>();
          const Eigen::Matrix3f& Cc = C_curr[i];
          Eigen::Matrix3d S;
          for (int rr = 0; rr < 3; ++rr)
            for (int cc = rr; cc < 3; ++cc)
              S(rr, cc) = double(Cc(rr, cc)) + G.row(rr).dot(R.row(cc));
          S(1, 0) = S(0, 1);
          S(2, 0) = S(0, 2);
          S(2, 1) = S(1, 2);
          Eigen::Matrix3d W;
          if (!detail::inverseSpd3(S, W)) continue;
          const Eigen::Vector3d Wr = W * r;
          const double d2 = r.dot(Wr);
          cand_[j] = d2 < kCandidateFactor * p_.inlier_chi2 ? 1 : 0;
          if (!(d2 < p_.inlier_chi2)) continue;
          flag_[j] = 1;
          ++c;
          accumulate(q, W, Wr, Nc, gc);
        }
        Ns[static_cast<std::size_t>(k)] = Nc;
        gs[static_cast<std::size_t>(k)] = gc;
        counts[static_cast<std::size_t>(k)] = c;
      }
    });
    return sumChunks(chunks, Ns, gs, counts, N, g);
  }

  /// Linearisation at T: per point the weight W = S^-1 and H^T W (flag_ = 1; 0 where the point
  /// is not seen or S is singular), and over the points within the reprojection gate (flag_ =
  /// 2) the normal matrix N and the gradient g. Returns their count.
  template <class Model>
  int fullPass(const Model& model, const Eigen::Isometry3d& T, const Eigen::Matrix3f* C_prev,
               const Eigen::Vector3f* z_curr, Mat66& N, Vec6& g) {
    const int n = static_cast<int>(a_.size());
    W_.resize(static_cast<std::size_t>(n));
    HtW_.resize(static_cast<std::size_t>(n));
    const int chunks = chunkCount(n);
    const Eigen::Matrix3d R = T.linear();
    const Eigen::Vector3d t = T.translation();
    std::array<Mat66, kMaxChunks> Ns;
    std::array<Vec6, kMaxChunks> gs;
    std::array<int, kMaxChunks> counts{};
    parallelForChunks(0, chunks, chunks, [&](int cb, int ce) {
      for (int k = cb; k < ce; ++k)
        fullChunk(model, chunkBegin(n, chunks, k), chunkBegin(n, chunks, k + 1), R, t, C_prev,
                  z_curr, Ns[static_cast<std::size_t>(k)], gs[static_cast<std::size_t>(k)],
                  counts[static_cast<std::size_t>(k)]);
    });
    return sumChunks(chunks, Ns, gs, counts, N, g);
  }

  template <class Model>
  void fullChunk(const Model& model, int b, int e, const Eigen::Matrix3d& R,
                 const Eigen::Vector3d& t, const Eigen::Matrix3f* C_prev,
                 const Eigen::Vector3f* z_curr, Mat66& Nc, Vec6& gc, int& count) {
    using S = typename Model::Scalar;
    using MV = typename Model::Vec3;
    using MM = typename Model::Mat33;
    // Blocks of B^T A B with B = [-q^, I], A = H^T W H: N_rr = -q^ A q^, N_rt = q^ A,
    // N_tt = A (upper triangle; the lower block is filled by the caller); g = (q x h, h).
    Nc.setZero();
    gc.setZero();
    int c = 0;
    for (int i = b; i < e; ++i) {
      const auto k = static_cast<std::size_t>(i);
      flag_[k] = 0;
      if (!cand_[k]) continue;  // far outside the 3D gate: an outlier
      const Eigen::Vector3d q = R * a_[k];
      const Eigen::Vector3d p = q + t;
      MV zp;
      MM Hm;
      if (!model.measure(p.template cast<S>(), zp, &Hm)) continue;
      const MV zi = z_curr[i].template cast<S>();
      const Eigen::Matrix3d H = Hm.template cast<double>();
      const Eigen::Vector3d r = (zi - zp).template cast<double>();
      const Eigen::Matrix3d HR = H * R;
      const Eigen::Matrix3d G = HR * C_prev[i].cast<double>();
      Eigen::Matrix3d Sg = model.noise(zi).template cast<double>();
      for (int rr = 0; rr < 3; ++rr)
        for (int cc = rr; cc < 3; ++cc) Sg(rr, cc) += G.row(rr).dot(HR.row(cc));
      Sg(1, 0) = Sg(0, 1);
      Sg(2, 0) = Sg(0, 2);
      Sg(2, 1) = Sg(1, 2);
      Eigen::Matrix3d& W = W_[k];
      if (!detail::inverseSpd3(Sg, W)) continue;
      flag_[k] = 1;
      HtW_[k].noalias() = H.transpose() * W;
      const Eigen::Vector3d Wr = W * r;
      if (!(r.dot(Wr) < p_.inlier_chi2)) continue;
      flag_[k] = 2;
      ++c;
      const Eigen::Matrix3d A = HtW_[k] * H;
      accumulate(q, A, HtW_[k] * r, Nc, gc);
    }
    count = c;
  }

  /// Residuals, gate (with the weights of the last full pass) and gradient at T over the points
  /// the full pass weighed; flags as in fullPass. Returns the count within the gate.
  template <class Model>
  int lightPass(const Model& model, const Eigen::Isometry3d& T, const Eigen::Vector3f* z_curr,
                Vec6& g) {
    using S = typename Model::Scalar;
    using MV = typename Model::Vec3;
    const int n = static_cast<int>(a_.size());
    const int chunks = chunkCount(n);
    const Eigen::Matrix3d R = T.linear();
    const Eigen::Vector3d t = T.translation();
    std::array<Vec6, kMaxChunks> gs;
    std::array<int, kMaxChunks> counts{};
    parallelForChunks(0, chunks, chunks, [&](int cb, int ce) {
      for (int k = cb; k < ce; ++k) {
        Vec6 gc = Vec6::Zero();
        int c = 0;
        for (int i = chunkBegin(n, chunks, k), e = chunkBegin(n, chunks, k + 1); i < e; ++i) {
          const auto j = static_cast<std::size_t>(i);
          if (flag_[j] == 0) continue;  // not weighed by the full pass
          flag_[j] = 1;
          const Eigen::Matrix3d& W = W_[j];
          const Eigen::Vector3d q = R * a_[j];
          MV zp;
          if (!model.measure((q + t).template cast<S>(), zp, nullptr)) continue;
          const Eigen::Vector3d r = (z_curr[i].template cast<S>() - zp).template cast<double>();
          if (!(r.dot(W * r) < p_.inlier_chi2)) continue;
          flag_[j] = 2;
          ++c;
          const Eigen::Vector3d h = HtW_[j] * r;
          gc.head<3>() += q.cross(h);
          gc.tail<3>() += h;
        }
        gs[static_cast<std::size_t>(k)] = gc;
        counts[static_cast<std::size_t>(k)] = c;
      }
    });
    g.setZero();
    int total = 0;
    for (int c = 0; c < chunks; ++c) {
      g += gs[static_cast<std::size_t>(c)];
      total += counts[static_cast<std::size_t>(c)];
    }
    return total;
  }

  struct ScorePoint {
    int i;
    Eigen::Matrix3d Cp, Cc;
  };

  EgoMotionParams p_;
  std::vector<Eigen::Vector3d> a_, b_, fa_, fb_;
  std::vector<double> w_, fw_;
  std::vector<std::uint8_t> flag_, cand_;
  std::vector<Hypothesis> hyp_;
  std::vector<int> order_;
  std::vector<ScorePoint> score_;
  std::vector<Eigen::Matrix3d> W_, HtW_;
};

}  // namespace f6d::motion
