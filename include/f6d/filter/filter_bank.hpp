#pragma once
/// @file
/// @brief 6D Vision Kalman filters (paper Sections 6.2 and 6.3; Franke et al. 2005): one
/// extended Kalman filter per feature and motion hypothesis, many features at once.
///
/// State x = (X, Y, Z, Vx, Vy, Vz): the point in the current vehicle frame (x left, y up,
/// z forward; origin on the road) and its velocity over ground in the same axes.
///
/// System model (constant velocity, ego-motion taken out). With T_curr_prev = (R, t) mapping
/// points of the previous vehicle frame into the current one and the frame interval dt:
///
///     x_k = [R (p + dt v) + t ; R v],   F = [[R, dt R], [0, R]],
///     P_k = F P F^T + Q,   Q = q [[dt^4/4 I, dt^3/2 I], [dt^3/2 I, dt^2 I]],  q = accel_sigma^2
///
/// (white, piecewise constant acceleration of standard deviation accel_sigma per axis).
///
/// Measurement model: a policy (f6d/filter/measurement.hpp: `PinholeMeasurement`,
/// `VirtualPinholeMeasurement`, `CylindricalMeasurement`) giving h(p), H = dh/dp and R in its
/// measurement space; the update is the textbook EKF with y = z - h(x), S = H P H^T + R,
/// K = P H^T S^-1, x += K y, P = (I - K H) P (I - K H)^T + K R K^T (Joseph form, which keeps
/// the float covariance positive semi-definite). An update whose normalised
/// innovation squared nis = y^T S^-1 y exceeds `BankParams::gate` is skipped (gating).
///
/// Filter bank (paper 6.3): every feature carries K filters that differ in their initial
/// velocity and process noise (`MotionHypothesis`); all are predicted and updated, and the
/// chosen one is the hypothesis with the smallest exponentially weighted NIS
/// (avg = memory * avg + (1 - memory) * nis; a gated update still enters the average, capped at
/// 10 gate). Once all hypotheses have converged to the same motion, the smallest NIS favours
/// the one with the larger covariance; `BankParams::choose_by_likelihood` chooses by the
/// running nis + ln det S instead (the innovations' negative log-likelihood).
///
/// Initialisation from two frames (`FilterBank::initialize`): the current measurement z gives
/// the point a and its covariance Pa (triangulation), the previous z_prev gives b = R b' + t
/// with Pb = R Pb' R^T. Each hypothesis starts from (a, its velocity) with covariance
/// diag(Pa, sigma_v^2). The two-frame difference v_d = (a - b) / dt (covariance
/// (Pa + Pb) / dt^2, correlated with a by Pa / dt) is then fused as a linear Gaussian update when
/// it fits the hypothesis (its NIS against the hypothesis' velocity within `gate`); this also
/// refines the point through the correlation. When it does not fit (for example a crossing
/// hypothesis on a static point), or z_prev cannot be triangulated, the hypothesis keeps its
/// prior velocity.
///
/// Data layout: structure of arrays, per hypothesis one array per state entry and per upper-
/// triangle covariance entry over all slots, so that predict and update are loops over slots
/// that run in SIMD (f6d/filter/detail/ekf_kernels.hpp; one kernel per `f6d::Isa`, all
/// bit-identical to the scalar one). An update first copies each measurement into a
/// slot-indexed workspace, then runs over blocks of slots: the measurement functions h and H of
/// the measured slots in the policy's scalar code, then the kernel over the whole block, which
/// leaves unmeasured slots unchanged (blocks without a measured slot are skipped).
/// Instruction sets: `Isa::Scalar`, `Sse2`, `Avx2`, `Avx512` (f6d/core/simd.hpp), chosen when
/// the bank is built.
///
/// Threading: predict and update run parallelForRange over fixed chunks of slots; every result
/// is bit-identical for any thread count and any instruction set. A FilterBank is not safe to
/// use from several threads at once. After reserve(), no member function allocates.

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <Eigen/LU>

#include "f6d/core/error.hpp"
#include "f6d/core/parallel.hpp"
#include "f6d/core/simd.hpp"
#include "f6d/filter/detail/ekf_kernels.hpp"
#include "f6d/filter/measurement.hpp"

namespace f6d::filter {

using Vector6f = Eigen::Matrix<float, 6, 1>;
using Matrix6f = Eigen::Matrix<float, 6, 6>;
using Vector6d = Eigen::Matrix<double, 6, 1>;
using Matrix6d = Eigen::Matrix<double, 6, 6>;

/// One motion hypothesis of the bank: initial velocity and process noise.
struct MotionHypothesis {
  Eigen::Vector3f velocity = Eigen::Vector3f::Zero();  ///< initial velocity over ground (m/s)
  Eigen::Vector3f velocity_sigma{1.0f, 0.2f, 1.0f};    ///< its standard deviation (m/s)
  float accel_sigma = 1.0f;  ///< process noise: white acceleration std (m/s^2)
  /// Throws InvalidArgument naming the field (finite velocity, positive finite sigmas,
  /// accel_sigma >= 0 and finite).
  void validate() const {
    require(velocity.allFinite(), "MotionHypothesis: velocity must be finite");
    require(velocity_sigma.allFinite() && velocity_sigma.minCoeff() > 0.0f,
            "MotionHypothesis: velocity_sigma must be positive and finite");
    require(std::isfinite(accel_sigma) && accel_sigma >= 0.0f,
            "MotionHypothesis: accel_sigma must be finite and >= 0, got ", accel_sigma);
  }
};

/// Run-time parameters of the bank.
struct BankParams {
  float nis_memory = 0.7f;  ///< exponential weight of the past NIS, in [0, 1)
  float gate = 16.27f;      ///< chi2(3) 99.9 %: larger innovations skip the update
  /// false: choose the hypothesis with the smallest running NIS (paper 6.3). true: the smallest
  /// running nis + ln det S, the negative log-likelihood of the innovations up to a constant,
  /// which does not favour a hypothesis merely for its larger covariance once all have
  /// converged to the same motion.
  bool choose_by_likelihood = false;
  /// Throws InvalidArgument naming the field.
  void validate() const {
    require(std::isfinite(nis_memory) && nis_memory >= 0.0f && nis_memory < 1.0f,
            "BankParams: nis_memory must be in [0, 1), got ", nis_memory);
    require(std::isfinite(gate) && gate > 0.0f,
            "BankParams: gate must be positive and finite, got ", gate);
  }
  /// NIS values above this count as this in the running average (an invalid measurement too).
  float nisCap() const { return 10.0f * gate; }
};

namespace presets {
// The priors are narrow enough that a hypothesis cannot take over another's motion within a
// few frames: a wrong one is gated and its running NIS stays high, so the choice is clear.

/// A stationary point (velocity 0 +- (0.5, 0.2, 0.5) m/s, accel 0.5 m/s^2).
inline MotionHypothesis stationary() {
  return {Eigen::Vector3f::Zero(), Eigen::Vector3f(0.5f, 0.2f, 0.5f), 0.5f};
}
/// Crossing from right to left (+x, 8 +- 1.5 m/s), or left to right (-x) with direction -1;
/// little freedom across the crossing direction (accel 1 m/s^2).
inline MotionHypothesis crossing(float direction = 1.0f) {
  return {Eigen::Vector3f(8.0f * direction, 0.0f, 0.0f), Eigen::Vector3f(1.5f, 0.2f, 1.0f), 1.0f};
}
/// Oncoming (-z, 10 +- 3 m/s; +- 1 m/s sideways, accel 1 m/s^2).
inline MotionHypothesis oncoming() {
  return {Eigen::Vector3f(0.0f, 0.0f, -10.0f), Eigen::Vector3f(1.0f, 0.2f, 3.0f), 1.0f};
}
/// A pedestrian or cyclist in any direction on the ground (0 +- (2.5, 0.2, 2.5) m/s, accel
/// 1.5 m/s^2).
inline MotionHypothesis walking() {
  return {Eigen::Vector3f::Zero(), Eigen::Vector3f(2.5f, 0.2f, 2.5f), 1.5f};
}
/// A vehicle in any direction on the ground (0 +- (15, 0.3, 15) m/s, accel 3 m/s^2); the
/// two-frame velocity fixes its direction at the start.
inline MotionHypothesis vehicle() {
  return {Eigen::Vector3f::Zero(), Eigen::Vector3f(15.0f, 0.3f, 15.0f), 3.0f};
}
/// {stationary, walking, vehicle}: the 6D pipeline's default bank (any direction of motion).
inline std::array<MotionHypothesis, 3> stationaryWalkingVehicle() {
  return {stationary(), walking(), vehicle()};
}
/// {stationary, crossing left (+x), crossing right (-x)}.
inline std::array<MotionHypothesis, 3> stationaryCrossing() {
  return {stationary(), crossing(1.0f), crossing(-1.0f)};
}
/// {stationary, crossing left (+x), crossing right (-x), oncoming (-z)}.
inline std::array<MotionHypothesis, 4> stationaryCrossingOncoming() {
  return {stationary(), crossing(1.0f), crossing(-1.0f), oncoming()};
}
}  // namespace presets

namespace detail {

inline void requireMotion(const char* who, const Eigen::Isometry3d& T, double dt) {
  require(std::isfinite(dt) && dt > 0.0, who, ": dt must be positive and finite, got ", dt);
  const Eigen::Matrix3d R = T.linear();
  require(R.allFinite() && T.translation().allFinite() &&
              (R * R.transpose() - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() < 1e-3,
          who, ": T_curr_prev must be a finite rigid transform (orthonormal rotation)");
}

/// Two-frame initialisation of one hypothesis (see the file comment), in double.
/// Returns false (x, P zeroed) when z cannot be triangulated by the model.
template <class Measurement>
bool twoFrameInit(const Measurement& m, const Eigen::Vector3d& z_prev, const Eigen::Vector3d& z,
                  const Eigen::Isometry3d& T_curr_prev, double dt, const MotionHypothesis& h,
                  double gate, Vector6d& x, Matrix6d& P, bool* used_prev = nullptr) {
  using MS = typename Measurement::Scalar;
  using MV = typename Measurement::Vec3;
  using MM = typename Measurement::Mat33;
  if (used_prev) *used_prev = false;
  MV pa, pb;
  MM Ca, Cb;
  if (!m.triangulate(z.cast<MS>(), pa, &Ca)) {
    x.setZero();
    P.setZero();
    return false;
  }
  const Eigen::Vector3d a = pa.template cast<double>();
  const Eigen::Matrix3d Pa = Ca.template cast<double>();
  const Eigen::Vector3d vh = h.velocity.cast<double>();
  const Eigen::Matrix3d Sh = h.velocity_sigma.cast<double>().cwiseAbs2().asDiagonal();
  x << a, vh;
  P.setZero();
  P.topLeftCorner<3, 3>() = Pa;
  P.bottomRightCorner<3, 3>() = Sh;
  if (!m.triangulate(z_prev.cast<MS>(), pb, &Cb)) return true;
  const Eigen::Matrix3d R = T_curr_prev.linear();
  const Eigen::Vector3d b = R * pb.template cast<double>() + T_curr_prev.translation();
  const Eigen::Matrix3d Pb = R * Cb.template cast<double>() * R.transpose();
  // "Measurement" v_d of the velocity, correlated with the point a.
  const Eigen::Vector3d vd = (a - b) / dt;
  const Eigen::Matrix3d Cpv = Pa / dt;                // Cov(a, v_d)
  const Eigen::Matrix3d Cvv = (Pa + Pb) / (dt * dt);  // Cov(v_d)
  // Prior state (a, v_d) with covariance [[Pa, Cpv], [Cpv, Cvv]], then the hypothesis'
  // velocity as a measurement of v with noise Sh.
  const Eigen::Matrix3d S = Cvv + Sh;
  const Eigen::Matrix3d Si = S.inverse();
  const Eigen::Vector3d y = vh - vd;
  const double nis = y.dot(Si * y);
  if (!(nis <= gate) || !Si.allFinite()) return true;
  Eigen::Matrix<double, 6, 3> M;
  M << Cpv, Cvv;  // Cov(x0, v)
  const Eigen::Matrix<double, 6, 3> Kg = M * Si;
  Vector6d x0;
  x0 << a, vd;
  Matrix6d P0;
  P0 << Pa, Cpv, Cpv.transpose(), Cvv;
  x = x0 + Kg * y;
  P = P0 - Kg * M.transpose();
  P = 0.5 * (P + P.transpose()).eval();
  if (used_prev) *used_prev = true;
  return true;
}

/// F and Q of the constant-velocity system model (see the file comment).
inline void systemMatrices(const Eigen::Isometry3d& T_curr_prev, double dt, double accel_sigma,
                           Matrix6d& F, Matrix6d& Q) {
  const Eigen::Matrix3d R = T_curr_prev.linear();
  F.setZero();
  F.topLeftCorner<3, 3>() = R;
  F.topRightCorner<3, 3>() = dt * R;
  F.bottomRightCorner<3, 3>() = R;
  const double q = accel_sigma * accel_sigma;
  const Eigen::Matrix3d I = Eigen::Matrix3d::Identity();
  Q << q * dt * dt * dt * dt / 4 * I, q * dt * dt * dt / 2 * I, q * dt * dt * dt / 2 * I,
      q * dt * dt * I;
}

/// @brief Double-precision reference: one feature, one hypothesis, plain Eigen matrices and the
/// textbook equations (Joseph-form update). Used by the tests against the batched bank.
template <class Measurement>
class Ekf6 {
 public:
  static_assert(checkMeasurementModel<Measurement>());
  using MS = typename Measurement::Scalar;

  Ekf6(const Measurement& m, const MotionHypothesis& h, double gate = BankParams{}.gate)
      : m_(m), h_(h), gate_(gate) {
    h.validate();
  }

  /// Two-frame initialisation (as FilterBank::initialize). False when z has no point.
  bool initialize(const Eigen::Vector3d& z_prev, const Eigen::Vector3d& z,
                  const Eigen::Isometry3d& T_curr_prev, double dt) {
    requireMotion("Ekf6::initialize", T_curr_prev, dt);
    return twoFrameInit(m_, z_prev, z, T_curr_prev, dt, h_, gate_, x_, P_);
  }
  void setState(const Vector6d& x, const Matrix6d& P) {
    x_ = x;
    P_ = P;
  }
  void predict(const Eigen::Isometry3d& T_curr_prev, double dt) {
    requireMotion("Ekf6::predict", T_curr_prev, dt);
    Matrix6d F, Q;
    systemMatrices(T_curr_prev, dt, h_.accel_sigma, F, Q);
    const Eigen::Matrix3d R = T_curr_prev.linear();
    Vector6d xn;
    xn << R * (x_.head<3>() + dt * x_.tail<3>()) + T_curr_prev.translation(), R * x_.tail<3>();
    x_ = xn;
    P_ = (F * P_ * F.transpose() + Q).eval();
  }
  /// Update with a model-space measurement; false (state unchanged) when h(x) does not exist or
  /// the NIS exceeds the gate. `nis` receives y^T S^-1 y.
  bool update(const Eigen::Vector3d& z, double* nis = nullptr) {
    typename Measurement::Vec3 hz;
    typename Measurement::Mat33 Hp;
    if (nis) *nis = std::numeric_limits<double>::infinity();
    if (!m_.measure(x_.head<3>().cast<MS>(), hz, &Hp)) return false;
    Eigen::Matrix<double, 3, 6> H = Eigen::Matrix<double, 3, 6>::Zero();
    H.leftCols<3>() = Hp.template cast<double>();
    const Eigen::Matrix3d R = m_.noise(z.cast<MS>()).template cast<double>();
    const Eigen::Vector3d y = z - hz.template cast<double>();
    const Eigen::Matrix3d S = H * P_ * H.transpose() + R;
    const Eigen::Matrix3d Si = S.inverse();
    const double e = y.dot(Si * y);
    if (nis) *nis = e;
    if (!(e <= gate_)) return false;
    const Eigen::Matrix<double, 6, 3> K = P_ * H.transpose() * Si;
    x_ += K * y;
    const Matrix6d IKH = Matrix6d::Identity() - K * H;
    P_ = (IKH * P_ * IKH.transpose() + K * R * K.transpose()).eval();
    return true;
  }
  const Vector6d& x() const { return x_; }
  const Matrix6d& P() const { return P_; }

 private:
  Measurement m_;
  MotionHypothesis h_;
  double gate_;
  Vector6d x_ = Vector6d::Zero();
  Matrix6d P_ = Matrix6d::Zero();
};

}  // namespace detail

/// @brief K differently parameterised 6D EKFs per feature slot, predicted and updated in batches
/// (see the file comment). `Measurement` is a measurement-model policy (float or double; the
/// bank itself computes in float).
///
/// @code
///   auto meas = f6d::filter::CylindricalMeasurement<float>::fromRectification(rect);
///   f6d::filter::FilterBank<decltype(meas), 4> bank(meas,
///       f6d::filter::presets::stationaryCrossingOncoming());
///   bank.reserve(5000);
///   bank.initialize(s, z_prev, z, T_curr_prev, dt);       // new track (two frames)
///   bank.predict(T_curr_prev, dt);                        // every frame
///   bank.update(slots.data(), zs.data(), n);              // measured features
///   Vector6f x = bank.state(s);                           // the chosen hypothesis
/// @endcode
template <class Measurement, int K>
class FilterBank {
  static_assert(checkMeasurementModel<Measurement>());
  static_assert(K >= 1 && K <= 32, "FilterBank: K (filters per feature) must be in [1, 32]");

 public:
  using Vec3f = Eigen::Vector3f;
  using MS = typename Measurement::Scalar;
  static constexpr int kHypotheses = K;
  /// Slots are processed in blocks of this many (the widest SIMD width).
  static constexpr int kBlock = 16;

  /// Throws InvalidArgument for bad params, hypotheses or an instruction set this build or CPU
  /// cannot run.
  FilterBank(const Measurement& m, const std::array<MotionHypothesis, K>& hypotheses,
             const BankParams& params = {}, Isa isa = bestIsa())
      : meas_(m), hyp_(hypotheses), params_(params), isa_(checkedIsa(isa, "FilterBank")) {
    params.validate();
    for (const auto& h : hypotheses) h.validate();
  }

  const Measurement& measurement() const { return meas_; }
  const std::array<MotionHypothesis, K>& hypotheses() const { return hyp_; }
  const BankParams& params() const { return params_; }
  Isa isa() const { return isa_; }
  int capacity() const { return capacity_; }

  /// Slots 0 .. capacity-1, all inactive (previous contents are dropped); allocates all
  /// workspaces, so that nothing allocates afterwards. Throws InvalidArgument for capacity < 0.
  void reserve(int capacity) {
    require(capacity >= 0 && capacity <= (1 << 24), "FilterBank::reserve: capacity must be in [0, ",
            1 << 24, "], got ", capacity);
    capacity_ = capacity;
    pad_ = (capacity + kBlock - 1) / kBlock * kBlock;
    soa_.assign(static_cast<size_t>(K) * kSlotFields * pad_, 0.0f);
    for (int k = 0; k < K; ++k) std::fill_n(field(k, kNisAvg), pad_, -1.0f);
    ws_.assign((static_cast<size_t>(kSharedFields) + K * kHypFields) * pad_, 0.0f);
    count_.assign(static_cast<size_t>(K) * pad_, 0);
    last_nis_.assign(static_cast<size_t>(K) * pad_, 0.0f);
    last_accepted_.assign(static_cast<size_t>(K) * pad_, 0);
    active_.assign(pad_, 0);
    chosen_.assign(pad_, 0);
    stamp_.assign(pad_, 0);
    stamp_now_ = 0;
  }

  /// @brief Starts slot s from two frames (see the file comment): z_prev and z are model-space
  /// measurements (Measurement::fromImage) of the previous and the current frame, T_curr_prev
  /// the ego-motion between them, dt their interval. Returns false (slot inactive) when z cannot
  /// be triangulated. Throws InvalidArgument for a slot out of range, non-finite measurements or
  /// a bad T_curr_prev / dt.
  bool initialize(int s, const Vec3f& z_prev, const Vec3f& z, const Eigen::Isometry3f& T_curr_prev,
                  float dt) {
    requireSlot("FilterBank::initialize", s);
    require(z_prev.allFinite() && z.allFinite(), "FilterBank::initialize: slot ", s,
            ": measurements must be finite");
    const Eigen::Isometry3d T = T_curr_prev.cast<double>();
    detail::requireMotion("FilterBank::initialize", T, dt);
    std::array<Vector6d, K> xs;
    std::array<Matrix6d, K> Ps;
    for (int k = 0; k < K; ++k)
      if (!detail::twoFrameInit(meas_, z_prev.cast<double>(), z.cast<double>(), T, double(dt),
                                hyp_[k], double(params_.gate), xs[k], Ps[k])) {
        deactivate(s);
        return false;
      }
    for (int k = 0; k < K; ++k)
      writeFilter(s, k, xs[k].template cast<float>(), Ps[k].template cast<float>());
    activate(s);
    return true;
  }

  /// Sets every hypothesis of slot s to the given state and covariance (symmetric; the upper
  /// triangle is used) and activates it with no NIS history.
  void setState(int s, const std::array<Vector6f, K>& x, const std::array<Matrix6f, K>& P) {
    requireSlot("FilterBank::setState", s);
    for (int k = 0; k < K; ++k) {
      require(x[k].allFinite() && P[k].allFinite(), "FilterBank::setState: slot ", s,
              ", hypothesis ", k, ": state and covariance must be finite");
      writeFilter(s, k, x[k], P[k]);
    }
    activate(s);
  }

  /// Slot s no longer takes part (its filters are zeroed).
  void deactivate(int s) {
    requireSlot("FilterBank::deactivate", s);
    for (int k = 0; k < K; ++k) {
      for (int f = 0; f < detail::kFilterFields; ++f) field(k, f)[s] = 0.0f;
      field(k, kNisAvg)[s] = -1.0f;
      count_[idx(k, s)] = 0;
    }
    active_[s] = 0;
    chosen_[s] = 0;
  }

  /// Predicts every slot to the current frame (see the file comment). Throws InvalidArgument
  /// for a bad T_curr_prev or dt.
  void predict(const Eigen::Isometry3f& T_curr_prev, float dt) {
    detail::requireMotion("FilterBank::predict", T_curr_prev.cast<double>(), dt);
    if (pad_ == 0) return;
    std::array<detail::PredictConsts, K> pc;
    for (int k = 0; k < K; ++k) {
      detail::PredictConsts& c = pc[k];
      for (int i = 0; i < 3; ++i) {
        c.t[i] = T_curr_prev.translation()[i];
        for (int j = 0; j < 3; ++j) c.R[3 * i + j] = T_curr_prev.linear()(i, j);
      }
      const float q = hyp_[k].accel_sigma * hyp_[k].accel_sigma;
      c.dt = dt;
      c.q44 = q * dt * dt * dt * dt * 0.25f;
      c.q32 = q * dt * dt * dt * 0.5f;
      c.q22 = q * dt * dt;
    }
    const int blocks = pad_ / kBlock;
    parallelForRange(
        0, blocks,
        [&](int b, int e) {
          for (int k = 0; k < K; ++k) {
            float* f[detail::kFilterFields];
            for (int i = 0; i < detail::kFilterFields; ++i) f[i] = field(k, i);
            detail::ekfWithIsa(isa_, [&](auto tag) {
              detail::EkfKernels<decltype(tag)::value>::predict(pc[k], f, b * kBlock, e * kBlock);
            });
          }
        },
        kMinChunkBlocks);
  }

  /// @brief Updates n slots with their model-space measurements z[i] (every hypothesis; each
  /// gated by its NIS), then chooses each slot's hypothesis. Throws InvalidArgument (before
  /// changing anything) for a slot out of range, inactive or listed twice, or a non-finite z.
  void update(const int* slots, const Vec3f* z, int n) {
    require(n >= 0 && n <= capacity_, "FilterBank::update: n must be in [0, capacity = ", capacity_,
            "], got ", n);
    if (n == 0) return;
    require(slots != nullptr && z != nullptr, "FilterBank::update: slots and z must not be null");
    if (++stamp_now_ == 0) {
      std::fill(stamp_.begin(), stamp_.end(), 0);
      stamp_now_ = 1;
    }
    for (int i = 0; i < n; ++i) {
      const int s = slots[i];
      require(s >= 0 && s < capacity_, "FilterBank::update: slots[", i, "] = ", s,
              " is out of range [0, ", capacity_, ")");
      require(active_[s] != 0, "FilterBank::update: slots[", i, "] = ", s, " is not active");
      require(stamp_[s] != stamp_now_, "FilterBank::update: slot ", s, " is listed twice");
      stamp_[s] = stamp_now_;
      require(z[i].allFinite(), "FilterBank::update: z[", i, "] of slot ", s, " is not finite");
    }
    for (int i = 0; i < n; ++i)
      for (int r = 0; r < 3; ++r) sharedField(kShZ + r)[slots[i]] = z[i][r];
    detail::UpdateConsts uc;
    uc.gate = params_.gate;
    uc.nis_cap = params_.nisCap();
    uc.memory = params_.nis_memory;
    uc.one_minus_memory = 1.0f - params_.nis_memory;
    parallelForRange(
        0, pad_ / kBlock,
        [&](int b, int e) {
          for (int sb = b * kBlock; sb < e * kBlock; sb += kSubBlock)
            updateBlock(sb, std::min(e * kBlock, sb + kSubBlock), uc);
        },
        kMinChunkBlocks);
  }

  bool active(int s) const {
    requireSlot("FilterBank::active", s);
    return active_[s] != 0;
  }
  /// Hypothesis with the smallest running NIS (0 before the first update).
  int chosen(int s) const {
    requireActive("FilterBank::chosen", s);
    return chosen_[s];
  }
  Vector6f state(int s) const { return state(s, chosen(s)); }
  Matrix6f covariance(int s) const { return covariance(s, chosen(s)); }
  /// Accepted updates of the chosen hypothesis since initialisation.
  int updates(int s) const { return updates(s, chosen(s)); }
  /// Running NIS of the chosen hypothesis (negative before the first update).
  float nis(int s) const { return nis(s, chosen(s)); }

  Vector6f state(int s, int k) const {
    requireHyp("FilterBank::state", s, k);
    Vector6f x;
    for (int a = 0; a < 6; ++a) x[a] = field(k, a)[s];
    return x;
  }
  Matrix6f covariance(int s, int k) const {
    requireHyp("FilterBank::covariance", s, k);
    Matrix6f P;
    for (int a = 0; a < 6; ++a)
      for (int b = a; b < 6; ++b) P(a, b) = P(b, a) = field(k, detail::sym(a, b))[s];
    return P;
  }
  int updates(int s, int k) const {
    requireHyp("FilterBank::updates", s, k);
    return count_[idx(k, s)];
  }
  float nis(int s, int k) const {
    requireHyp("FilterBank::nis", s, k);
    return field(k, kNisAvg)[s];
  }
  /// Running nis + ln det S of hypothesis k (the likelihood choice; maintained only when
  /// BankParams::choose_by_likelihood is set).
  float score(int s, int k) const {
    requireHyp("FilterBank::score", s, k);
    return field(k, kScore)[s];
  }
  /// NIS of hypothesis k at the last update of slot s, and whether that update was accepted.
  float lastNis(int s, int k) const {
    requireHyp("FilterBank::lastNis", s, k);
    return last_nis_[idx(k, s)];
  }
  bool lastAccepted(int s, int k) const {
    requireHyp("FilterBank::lastAccepted", s, k);
    return last_accepted_[idx(k, s)] != 0;
  }

  /// Pixel of the rectified left image where the chosen filter expects slot s (the tracker's
  /// prediction, Measurement::toImage). False when the point is outside the model's domain.
  bool predictedPixel(int s, Eigen::Vector2f& uv) const {
    const Vector6f x = state(s);
    typename Measurement::Vec2 m;
    const bool ok = meas_.toImage(x.head<3>().cast<MS>(), m);
    uv = m.template cast<float>();
    return ok;
  }

 private:
  static constexpr int kNisAvg = detail::kFilterFields;     ///< slot field after the filter
  static constexpr int kScore = detail::kFilterFields + 1;  ///< running nis + ln det S
  static constexpr int kSlotFields = detail::kFilterFields + 2;
  static constexpr int kMinChunkBlocks = 16;
  static constexpr int kSubBlock = 256;  ///< slots per measurement / kernel / bookkeeping pass
  // Update workspace, per slot: shared by the hypotheses (z, R) and per hypothesis.
  static constexpr int kShZ = 0, kShNoise = 3, kSharedFields = 9;
  static constexpr int kHyH = 0, kHyPred = 9, kHyValid = 12, kHyNis = 13, kHyAccepted = 14,
                       kHyDet = 15, kHyFirst = 16, kHypFields = 17;

  size_t idx(int k, int s) const { return static_cast<size_t>(k) * pad_ + s; }
  float* field(int k, int f) {
    return soa_.data() + (static_cast<size_t>(k) * kSlotFields + f) * pad_;
  }
  const float* field(int k, int f) const {
    return soa_.data() + (static_cast<size_t>(k) * kSlotFields + f) * pad_;
  }
  float* sharedField(int f) { return ws_.data() + static_cast<size_t>(f) * pad_; }
  float* hypField(int k, int f) {
    return ws_.data() + (static_cast<size_t>(kSharedFields) + k * kHypFields + f) * pad_;
  }

  void requireSlot(const char* who, int s) const {
    require(s >= 0 && s < capacity_, who, ": slot ", s, " is out of range [0, ", capacity_, ")");
  }
  void requireActive(const char* who, int s) const {
    requireSlot(who, s);
    require(active_[s] != 0, who, ": slot ", s, " is not active");
  }
  void requireHyp(const char* who, int s, int k) const {
    requireActive(who, s);
    require(k >= 0 && k < K, who, ": hypothesis ", k, " is out of range [0, ", K, ")");
  }

  void writeFilter(int s, int k, const Vector6f& x, const Matrix6f& P) {
    for (int a = 0; a < 6; ++a) field(k, a)[s] = x[a];
    for (int a = 0; a < 6; ++a)
      for (int b = a; b < 6; ++b) field(k, detail::sym(a, b))[s] = P(a, b);
    field(k, kNisAvg)[s] = -1.0f;
    count_[idx(k, s)] = 0;
    last_nis_[idx(k, s)] = 0.0f;
    last_accepted_[idx(k, s)] = 0;
  }
  void activate(int s) {
    active_[s] = 1;
    chosen_[s] = 0;
  }

  /// Slots [b, e): the scalar measurement functions of the measured slots, the kernels over
  /// the block (unmeasured slots stay as they are), the bookkeeping and the choice.
  void updateBlock(int b, int e, const detail::UpdateConsts& uc) {
    namespace d = detail;
    int measured = 0;
    for (int s = b; s < e; ++s) {
      if (stamp_[s] != stamp_now_) continue;
      ++measured;
      const Vec3f zs(sharedField(kShZ)[s], sharedField(kShZ + 1)[s], sharedField(kShZ + 2)[s]);
      const typename Measurement::Mat33 R = meas_.noise(zs.cast<MS>());
      sharedField(kShNoise + 0)[s] = float(R(0, 0));
      sharedField(kShNoise + 1)[s] = float(R(0, 1));
      sharedField(kShNoise + 2)[s] = float(R(0, 2));
      sharedField(kShNoise + 3)[s] = float(R(1, 1));
      sharedField(kShNoise + 4)[s] = float(R(1, 2));
      sharedField(kShNoise + 5)[s] = float(R(2, 2));
    }
    if (measured == 0) return;
    for (int k = 0; k < K; ++k) {
      float* w[d::kUpdateFields];
      for (int f = 0; f < d::kFilterFields; ++f) w[d::kUfFilter + f] = field(k, f);
      for (int f = 0; f < 9; ++f) w[d::kUfH + f] = hypField(k, kHyH + f);
      for (int f = 0; f < 3; ++f) w[d::kUfPred + f] = hypField(k, kHyPred + f);
      for (int f = 0; f < 6; ++f) w[d::kUfNoise + f] = sharedField(kShNoise + f);
      for (int f = 0; f < 3; ++f) w[d::kUfZ + f] = sharedField(kShZ + f);
      w[d::kUfValid] = hypField(k, kHyValid);
      w[d::kUfNisAvg] = field(k, kNisAvg);
      w[d::kUfNis] = hypField(k, kHyNis);
      w[d::kUfAccepted] = hypField(k, kHyAccepted);
      w[d::kUfDet] = hypField(k, kHyDet);
      for (int s = b; s < e; ++s) {
        if (stamp_[s] != stamp_now_) {
          w[d::kUfValid][s] = 0.0f;
          continue;
        }
        const typename Measurement::Vec3 p(MS(w[0][s]), MS(w[1][s]), MS(w[2][s]));
        typename Measurement::Vec3 hz;
        typename Measurement::Mat33 H;
        const bool ok = meas_.measure(p, hz, &H);
        for (int r = 0; r < 3; ++r) {
          for (int c = 0; c < 3; ++c) w[d::kUfH + 3 * r + c][s] = float(H(r, c));
          w[d::kUfPred + r][s] = float(hz[r]);
        }
        w[d::kUfValid][s] = ok ? 2.0f : 1.0f;
      }
      const float* old_avg = field(k, kNisAvg);
      if (params_.choose_by_likelihood)  // before the kernel overwrites the running NIS
        for (int s = b; s < e; ++s)
          if (stamp_[s] == stamp_now_) hypField(k, kHyFirst)[s] = old_avg[s] < 0.0f ? 1.0f : 0.0f;
      d::ekfWithIsa(isa_,
                    [&](auto tag) { d::EkfKernels<decltype(tag)::value>::update(uc, w, b, e); });
      float* score = field(k, kScore);
      for (int s = b; s < e; ++s) {
        if (stamp_[s] != stamp_now_) continue;
        const bool acc = w[d::kUfAccepted][s] > 0.5f;
        count_[idx(k, s)] += acc ? 1 : 0;
        last_nis_[idx(k, s)] = w[d::kUfNis][s];
        last_accepted_[idx(k, s)] = acc ? 1 : 0;
        if (params_.choose_by_likelihood) {
          const float det = w[d::kUfDet][s];
          const float term = std::min(w[d::kUfNis][s], uc.nis_cap) +
                             (det > 0.0f && std::isfinite(det) ? std::log(det) : 0.0f);
          score[s] = hypField(k, kHyFirst)[s] > 0.5f
                         ? term
                         : uc.memory * score[s] + uc.one_minus_memory * term;
        }
      }
    }
    // The choice.
    const int crit_field = params_.choose_by_likelihood ? int(kScore) : int(kNisAvg);
    for (int s = b; s < e; ++s) {
      if (stamp_[s] != stamp_now_) continue;
      int best = 0;
      float best_crit = std::numeric_limits<float>::infinity();
      for (int k = 0; k < K; ++k) {
        const float crit = field(k, crit_field)[s];
        if (field(k, kNisAvg)[s] >= 0.0f && crit < best_crit) {
          best_crit = crit;
          best = k;
        }
      }
      chosen_[s] = best;
    }
  }

  Measurement meas_;
  std::array<MotionHypothesis, K> hyp_;
  BankParams params_;
  Isa isa_;
  int capacity_ = 0, pad_ = 0;
  std::vector<float> soa_;  ///< per hypothesis: kSlotFields arrays of pad_ floats
  std::vector<float> ws_;   ///< update workspace: kSharedFields + K kHypFields arrays of pad_
  std::vector<int> count_;
  std::vector<float> last_nis_;
  std::vector<unsigned char> last_accepted_;
  std::vector<unsigned char> active_;
  std::vector<int> chosen_;
  std::vector<unsigned> stamp_;
  unsigned stamp_now_ = 0;
};

}  // namespace f6d::filter
