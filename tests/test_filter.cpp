// Tests of the 6D Kalman filters (f6d/filter/): the measurement models against central
// differences and their own inverses, one EKF step against a hand-computed one, NEES
// consistency on simulated features, the full cylindrical model against the virtual pinhole
// approximation towards the image rim, the choice of hypothesis, SIMD and thread-count
// bit-exactness, and bad input.
#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <new>
#include <random>
#include <string>
#include <type_traits>
#include <vector>

#include <Eigen/Dense>
#include <catch2/catch.hpp>

#include "alloc_counting.hpp"
#include "f6d/core/parallel.hpp"
#include "f6d/filter/filter_bank.hpp"
#include "f6d/filter/measurement.hpp"
#include "f6d/rectify/rectification.hpp"
#include "f6d/sim/rig.hpp"
#include "test_support.hpp"

namespace {

using namespace f6d::filter;
using Eigen::Isometry3d;
using Eigen::Matrix3d;
using Eigen::Vector3d;

constexpr double kDeg = 3.14159265358979323846 / 180.0;

// The paper's cylindrical pair (150 x 25 degrees on 1628 x 400, b = 0.5 m) and a pinhole pair
// of 1280 x 720 pixels (93 degrees) with the same baseline.
template <typename S>
f6d::CylindricalStereo<S> cylGeo() {
  return f6d::CylindricalStereo<S>(S(621.8), S(902.3), S(813.5), S(199.5), S(0.5));
}
template <typename S>
f6d::PinholeStereo<S> pinGeo() {
  return f6d::PinholeStereo<S>(S(600.0), S(600.0), S(639.5), S(359.5), S(0.5));
}

// Left rectified frame -> vehicle frame: camera 1.25 m above the road, axes x right / y down
// flipped to x left / y up, pitched down by 3 degrees.
Isometry3d vehicleFromRect() {
  Isometry3d T = Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(3.0 * kDeg, Vector3d::UnitX()).toRotationMatrix() *
               Vector3d(-1.0, -1.0, 1.0).asDiagonal();
  T.translation() = Vector3d(0.25, 1.25, 0.3);
  return T;
}
template <typename S>
Eigen::Transform<S, 3, Eigen::Isometry> rectFromVehicle() {
  return vehicleFromRect().inverse(Eigen::Isometry).cast<S>();
}

template <template <typename> class Model, typename S>
Model<S> makeModel(const MeasurementNoise& n = {}) {
  if constexpr (std::is_same_v<Model<S>, PinholeMeasurement<S>>)
    return Model<S>(pinGeo<S>(), rectFromVehicle<S>(), n);
  else
    return Model<S>(cylGeo<S>(), rectFromVehicle<S>(), n);
}

// A rectified-frame point at azimuth az (radians), horizontal range r, height y_r (down).
Vector3d rectPoint(double az, double r, double y_r) {
  return Vector3d(r * std::sin(az), y_r, r * std::cos(az));
}

// Image measurement of a vehicle point through the model's own rectified images.
template <class Model>
bool imageOf(const Model& m, const Vector3d& p_v, Vector3d& z_img) {
  const Vector3d pr = vehicleFromRect().inverse(Eigen::Isometry) * p_v;
  using S = typename Model::Scalar;
  typename Model::Vec3 z = Model::Vec3::Zero();
  if (!m.geometry().measure(pr.cast<S>(), z)) return false;
  z_img = z.template cast<double>();
  return true;
}

// Mahalanobis distance e^T P^-1 e.
double nees(const Eigen::Matrix<double, 6, 1>& e, const Matrix6d& P) {
  return e.dot(P.ldlt().solve(e));
}

// Quantile of chi2(k) (Wilson-Hilferty; accurate to < 0.1 % for k > 100).
double chi2Quantile(double k, double z_normal) {
  const double a = 2.0 / (9.0 * k);
  const double c = 1.0 - a + z_normal * std::sqrt(a);
  return k * c * c * c;
}
struct Band {
  double lo, hi;
};
// 95 % band of the mean NEES of n samples with `dof` degrees of freedom each.
Band neesBand(int n, int dof) {
  const double k = double(n) * dof;
  return {chi2Quantile(k, -1.959964) / n, chi2Quantile(k, 1.959964) / n};
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// Measurement models
// ---------------------------------------------------------------------------------------------

TEMPLATE_TEST_CASE("Measurement models: Jacobians match central differences", "[filter]", float,
                   double) {
  using S = TestType;
  auto check = [](const auto& m, const auto& md, const char* name) {
    using M = std::decay_t<decltype(m)>;
    for (double az_deg : {0.0, 45.0, 70.0})
      for (double az_sign : {-1.0, 1.0})
        for (double r : {3.0, 10.0, 40.0}) {
          const double az = az_sign * az_deg * kDeg;
          const Vector3d pv = vehicleFromRect() * rectPoint(az, r, 0.4);
          typename M::Vec3 z = M::Vec3::Zero();
          typename M::Mat33 H = M::Mat33::Zero();
          REQUIRE(m.measure(pv.cast<S>(), z, &H));
          // Central differences of the double model.
          Matrix3d Hn;
          for (int j = 0; j < 3; ++j) {
            const double h = 1e-5 * std::max(1.0, r);
            Vector3d zp = Vector3d::Zero(), zm = Vector3d::Zero();
            REQUIRE(md.measure(pv + h * Vector3d::Unit(j), zp));
            REQUIRE(md.measure(pv - h * Vector3d::Unit(j), zm));
            Hn.col(j) = (zp - zm) / (2 * h);
          }
          const double scale = Hn.cwiseAbs().maxCoeff();
          const double tol = (std::is_same_v<S, float> ? 2e-4 : 1e-7) * scale;
          INFO(name << " azimuth " << az / kDeg << " range " << r);
          CHECK((H.template cast<double>() - Hn).cwiseAbs().maxCoeff() <= tol);
        }
  };
  check(makeModel<PinholeMeasurement, S>(), makeModel<PinholeMeasurement, double>(), "pinhole");
  check(makeModel<VirtualPinholeMeasurement, S>(), makeModel<VirtualPinholeMeasurement, double>(),
        "virtual pinhole");
  check(makeModel<CylindricalMeasurement, S>(), makeModel<CylindricalMeasurement, double>(),
        "cylindrical");
}

TEMPLATE_TEST_CASE("Measurement models: fromImage, triangulate, measure and toImage agree",
                   "[filter]", float, double) {
  using S = TestType;
  const double tol_rel = std::is_same_v<S, float> ? 2e-5 : 1e-11;
  auto check = [&](const auto& m, const char* name) {
    using M = std::decay_t<decltype(m)>;
    for (double az_deg : {0.0, 45.0, -70.0})
      for (double r : {3.0, 10.0, 40.0}) {
        INFO(name << " azimuth " << az_deg << " range " << r);
        const Vector3d pr = rectPoint(az_deg * kDeg, r, -0.3);
        const Vector3d pv = vehicleFromRect() * pr;
        Vector3d z_img = Vector3d::Zero();
        REQUIRE(imageOf(m, pv, z_img));
        typename M::Vec3 z = M::Vec3::Zero(), z2 = M::Vec3::Zero(), p = M::Vec3::Zero();
        typename M::Mat33 cov = M::Mat33::Zero(), H = M::Mat33::Zero();
        REQUIRE(m.fromImage(z_img.cast<S>(), z));
        REQUIRE(m.triangulate(z, p, &cov));
        CHECK((p.template cast<double>() - pv).norm() <= tol_rel * 50 * r);
        REQUIRE(m.measure(pv.cast<S>(), z2, &H));
        CHECK((z2 - z).template cast<double>().norm() <= tol_rel * 1e4);
        // The covariance is the first-order propagation H^-1 R H^-T of the model's noise.
        const Matrix3d Hi = H.template cast<double>().inverse();
        const Matrix3d cov_ref = Hi * m.noise(z).template cast<double>() * Hi.transpose();
        CHECK((cov.template cast<double>() - cov_ref).norm() <=
              (std::is_same_v<S, float> ? 1e-3 : 1e-8) * cov_ref.norm());
        // toImage is the rectified image's own (u, v).
        typename M::Vec2 uv = M::Vec2::Zero();
        REQUIRE(m.toImage(pv.cast<S>(), uv));
        CHECK((uv.template cast<double>() - z_img.head<2>()).norm() <= tol_rel * 1e4);
      }
  };
  check(makeModel<PinholeMeasurement, S>(), "pinhole");
  check(makeModel<VirtualPinholeMeasurement, S>(), "virtual pinhole");
  check(makeModel<CylindricalMeasurement, S>(), "cylindrical");

  // Virtual pinhole coordinates written out: u_p = fu tan(al) + cu, v_p = v, d_p = fu b / Z.
  const auto vp = makeModel<VirtualPinholeMeasurement, double>();
  const auto g = cylGeo<double>();
  for (double az_deg : {0.0, 30.0, -70.0}) {
    const Vector3d pr = rectPoint(az_deg * kDeg, 12.0, 0.7);
    Vector3d z_img = Vector3d::Zero(), z = Vector3d::Zero();
    REQUIRE(g.measure(pr, z_img));
    REQUIRE(vp.fromImage(z_img, z));
    const double al = (z_img.x() - g.cu()) / g.fu();
    F6D_CHECK_NEAR(z.x(), g.fu() * std::tan(al) + g.cu(), 1e-8);
    F6D_CHECK_NEAR(z.y(), z_img.y(), 1e-8);
    F6D_CHECK_NEAR(z.z(), g.fu() * g.baseline() / pr.z(), 1e-8);
  }
  // Outside the domain: false and zeroed outputs, no NaN.
  const auto cm = makeModel<CylindricalMeasurement, double>();
  Vector3d z = Vector3d::Zero(), p = Vector3d::Zero();
  Matrix3d H = Matrix3d::Zero();
  CHECK_FALSE(cm.fromImage(Vector3d(800.0, 200.0, -1.0), z));
  CHECK_FALSE(cm.triangulate(Vector3d(800.0, 200.0, 0.0), p));
  CHECK_FALSE(cm.measure(vehicleFromRect() * Vector3d(0.0, 0.0, -5.0), z, &H));
  CHECK(z.isZero());
  CHECK(H.isZero());
  CHECK_FALSE(cm.fromImage(Vector3d(std::nan(""), 200.0, 3.0), z));
}

TEST_CASE("Measurement models: built from a RectificationMap", "[filter]") {
  f6d::sim::DefaultRigOptions ro;
  ro.scale = 0.25;
  const auto rig = f6d::sim::defaultRig(ro);
  f6d::RectificationOptions opt;
  opt.size = {407, 100};
  const f6d::RectificationMap<f6d::Equidistant<double>> cyl(rig, opt);
  const auto m = CylindricalMeasurement<double>::fromRectification(cyl);
  const auto vp = VirtualPinholeMeasurement<float>::fromRectification(cyl);
  CHECK(m.geometry().fu() == cyl.geometry().fu());
  CHECK(double(vp.geometry().baseline()) == Approx(cyl.baseline()).epsilon(1e-6));
  CHECK((m.T_rect_vehicle() * cyl.T_vehicle_rect()).matrix().isIdentity(1e-12));
  opt.hfov_deg = 100.0;
  const f6d::RectificationMap<f6d::Equidistant<double>, f6d::Pinhole<double>> pin(rig, opt);
  const auto pm = PinholeMeasurement<double>::fromRectification(pin);
  CHECK(pm.geometry().fu() == pin.geometry().fu());
  CHECK((pm.T_rect_vehicle() * pin.T_vehicle_rect()).matrix().isIdentity(1e-12));
  // PinholeMeasurement<double>::fromRectification(cyl) does not compile (static_assert).
}

// ---------------------------------------------------------------------------------------------
// One EKF step by hand
// ---------------------------------------------------------------------------------------------

TEST_CASE("EKF: one predict + update step against a hand-computed one", "[filter]") {
  // The case: pinhole pair f = 600, c = (639.5, 359.5), b = 0.5, noise 0.5 px; a point 12 m
  // ahead moving left and towards the car; the ego drives 1 m forward and turns by 0.02 rad.
  const double dt = 0.1, accel = 1.0;
  Eigen::Matrix<double, 6, 1> x;
  x << 1.0, 0.5, 12.0, 0.5, 0.0, -1.0;
  Matrix6d P = Matrix6d::Zero();
  P.diagonal() << 0.04, 0.04, 1.0, 0.25, 0.04, 0.25;
  P(0, 3) = P(3, 0) = 0.02;
  P(2, 5) = P(5, 2) = 0.1;
  P(0, 2) = P(2, 0) = 0.05;
  Isometry3d T = Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(0.02, Vector3d::UnitY()).toRotationMatrix();
  T.translation() = Vector3d(0.01, 0.0, -1.0);
  const Matrix3d R = T.linear();
  const Vector3d t = T.translation();

  // F, Q written out.
  Matrix6d F = Matrix6d::Zero();
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      F(i, j) = R(i, j);
      F(i, 3 + j) = dt * R(i, j);
      F(3 + i, 3 + j) = R(i, j);
    }
  Matrix6d Q = Matrix6d::Zero();
  for (int i = 0; i < 3; ++i) {
    Q(i, i) = accel * accel * std::pow(dt, 4) / 4;
    Q(i, 3 + i) = Q(3 + i, i) = accel * accel * std::pow(dt, 3) / 2;
    Q(3 + i, 3 + i) = accel * accel * dt * dt;
  }
  Eigen::Matrix<double, 6, 1> xp = F * x;
  xp.head<3>() += t;
  const Matrix6d Pp = F * P * F.transpose() + Q;

  // Pinhole H at the predicted point (vehicle frame -> rectified by T_rect_vehicle).
  const Isometry3d Trv = rectFromVehicle<double>();
  const Vector3d pr = Trv * Vector3d(xp.head<3>());
  const double f = 600.0, cu = 639.5, cv = 359.5, b = 0.5;
  const double X = pr.x(), Y = pr.y(), Z = pr.z();
  const Vector3d h(f * X / Z + cu, f * Y / Z + cv, f * b / Z);
  Matrix3d Jr;
  Jr << f / Z, 0, -f * X / (Z * Z), 0, f / Z, -f * Y / (Z * Z), 0, 0, -f * b / (Z * Z);
  Eigen::Matrix<double, 3, 6> H = Eigen::Matrix<double, 3, 6>::Zero();
  H.leftCols<3>() = Jr * Trv.linear();
  const Matrix3d Rn = Vector3d(0.25, 0.25, 0.25).asDiagonal();
  const Vector3d z = h + Vector3d(0.8, -0.5, 0.3);
  const Matrix3d S = H * Pp * H.transpose() + Rn;
  const Eigen::Matrix<double, 6, 3> K = Pp * H.transpose() * S.inverse();
  const Eigen::Matrix<double, 6, 1> x_ref = xp + K * (z - h);
  const Matrix6d P_ref = (Matrix6d::Identity() - K * H) * Pp;
  const double nis_ref = (z - h).dot(S.inverse() * (z - h));

  MotionHypothesis hyp;
  hyp.accel_sigma = float(accel);
  // The double reference filter.
  detail::Ekf6<PinholeMeasurement<double>> ekf(makeModel<PinholeMeasurement, double>(), hyp);
  ekf.setState(x, P);
  ekf.predict(T, dt);
  CHECK((ekf.x() - xp).norm() <= 1e-12);
  CHECK((ekf.P() - Pp).norm() <= 1e-12);
  double nis = 0;
  REQUIRE(ekf.update(z, &nis));
  F6D_CHECK_NEAR(nis, nis_ref, 1e-9);
  CHECK((ekf.x() - x_ref).norm() <= 1e-10);
  CHECK((ekf.P() - P_ref).norm() <= 1e-10);

  // The float bank with one hypothesis, on every instruction set.
  for (f6d::Isa isa : f6d::usableIsas()) {
    INFO("isa " << f6d::isaName(isa));
    FilterBank<PinholeMeasurement<float>, 1> bank(makeModel<PinholeMeasurement, float>(), {hyp}, {},
                                                  isa);
    bank.reserve(3);
    bank.setState(1, {x.cast<float>()}, {P.cast<float>()});
    bank.predict(T.cast<float>(), float(dt));
    CHECK((bank.state(1).cast<double>() - xp).norm() <= 1e-5 * xp.norm());
    CHECK((bank.covariance(1).cast<double>() - Pp).norm() <= 1e-5 * Pp.norm());
    const int slot = 1;
    const Eigen::Vector3f zf = z.cast<float>();
    bank.update(&slot, &zf, 1);
    CHECK(bank.lastAccepted(1, 0));
    F6D_CHECK_NEAR(bank.lastNis(1, 0), nis_ref, 2e-3 * nis_ref);
    F6D_CHECK_NEAR(bank.nis(1), nis_ref, 2e-3 * nis_ref);
    CHECK(bank.updates(1) == 1);
    const Eigen::Matrix<double, 6, 1> xb = bank.state(1).cast<double>();
    const Matrix6d Pb = bank.covariance(1).cast<double>();
    for (int a = 0; a < 6; ++a) {
      F6D_CHECK_NEAR(xb[a], x_ref[a], 2e-4 * (1.0 + std::abs(x_ref[a])));
      for (int c = 0; c < 6; ++c)
        F6D_CHECK_NEAR(Pb(a, c), P_ref(a, c), 2e-3 * std::sqrt(P_ref(a, a) * P_ref(c, c)));
    }
    Eigen::Vector2f uv = Eigen::Vector2f::Zero();
    REQUIRE(bank.predictedPixel(1, uv));
    Vector3d zz = Vector3d::Zero();
    REQUIRE(makeModel<PinholeMeasurement, double>().measure(xb.head<3>(), zz));
    CHECK((uv.cast<double>() - zz.head<2>()).norm() <= 1e-3);
  }
}

TEST_CASE("EKF: two-frame initialisation against the information form", "[filter]") {
  // A point 10 m ahead seen in two frames 0.04 s apart while the ego drives 0.2 m forward.
  // Where the two-frame velocity fits the hypothesis, the result must equal the Gaussian
  // posterior of (p, v) given a = p + e_a, b = p - dt v + e_b and the prior v ~ N(v_h, S_h),
  // written here in information form; where it does not fit, the prior velocity is kept.
  const auto m = makeModel<CylindricalMeasurement, double>();
  const double dt = 0.04;
  Isometry3d T = Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(0.004, Vector3d::UnitY()).toRotationMatrix();
  T.translation() = Vector3d(0.0, 0.0, -0.2);
  const Vector3d v_true(1.0, 0.0, 0.5);
  const Vector3d p1 = vehicleFromRect() * rectPoint(20.0 * kDeg, 10.0, 0.2);
  const Vector3d p0 = T.inverse(Eigen::Isometry) * p1 - dt * (T.linear().transpose() * v_true);
  Vector3d z0 = Vector3d::Zero(), z1 = Vector3d::Zero();
  REQUIRE(imageOf(m, p0, z0));
  REQUIRE(imageOf(m, p1, z1));
  z0 += Vector3d(0.3, -0.2, 0.25);  // some measurement error
  Vector3d a = Vector3d::Zero(), b0 = Vector3d::Zero();
  Matrix3d Pa = Matrix3d::Zero(), Pb0 = Matrix3d::Zero();
  REQUIRE(m.triangulate(z1, a, &Pa));
  REQUIRE(m.triangulate(z0, b0, &Pb0));
  const Vector3d b = T * b0;
  const Matrix3d Pb = T.linear() * Pb0 * T.linear().transpose();

  MotionHypothesis h = presets::stationary();
  h.velocity_sigma = Eigen::Vector3f(2.0f, 0.5f, 2.0f);  // wide enough to fit v_true
  detail::Ekf6<CylindricalMeasurement<double>> ekf(m, h);
  REQUIRE(ekf.initialize(z0, z1, T, dt));
  const Matrix3d Sh = h.velocity_sigma.cast<double>().cwiseAbs2().asDiagonal();
  const Matrix3d Ia = Pa.inverse(), Ib = Pb.inverse(), Ih = Sh.inverse();
  Matrix6d J;
  J << Ia + Ib, -dt * Ib, -dt * Ib, dt * dt * Ib + Ih;
  Eigen::Matrix<double, 6, 1> info;
  info << Ia * a + Ib * b, -dt * Ib * b + Ih * h.velocity.cast<double>();
  const Matrix6d P_ref = J.inverse();
  const Eigen::Matrix<double, 6, 1> x_ref = P_ref * info;
  CHECK((ekf.x() - x_ref).norm() <= 1e-8 * x_ref.norm());
  CHECK((ekf.P() - P_ref).norm() <= 1e-8 * P_ref.norm());
  // The bank (float) starts from the same.
  FilterBank<CylindricalMeasurement<double>, 2> bank(
      m, {h, presets::crossing(-1.0f)});  // crossing right: -8 m/s does not fit v_true
  bank.reserve(1);
  REQUIRE(bank.initialize(0, z0.cast<float>(), z1.cast<float>(), T.cast<float>(), float(dt)));
  CHECK((bank.state(0, 0).cast<double>() - x_ref).norm() <= 1e-5 * x_ref.norm());
  CHECK((bank.covariance(0, 0).cast<double>() - P_ref).norm() <= 1e-5 * P_ref.norm());
  // Not fitting: the point a with Pa, the hypothesis' own velocity and sigma, no correlation.
  Eigen::Matrix<double, 6, 1> x_prior;
  x_prior << a, Vector3d(-8.0, 0.0, 0.0);
  Matrix6d P_prior = Matrix6d::Zero();
  P_prior.topLeftCorner<3, 3>() = Pa;
  P_prior.bottomRightCorner<3, 3>() =
      presets::crossing(-1.0f).velocity_sigma.cast<double>().cwiseAbs2().asDiagonal();
  CHECK((bank.state(0, 1).cast<double>() - x_prior).norm() <= 1e-5 * x_prior.norm());
  CHECK((bank.covariance(0, 1).cast<double>() - P_prior).norm() <= 1e-5 * P_prior.norm());
  CHECK(bank.chosen(0) == 0);
  CHECK(bank.nis(0, 0) < 0.0f);  // no update yet
}

// ---------------------------------------------------------------------------------------------
// Simulation
// ---------------------------------------------------------------------------------------------
namespace {

// The ego vehicle: forward speed (m/s) and yaw rate (rad/s); T_curr_prev is the same every frame.
Isometry3d egoStep(double speed, double yaw_rate, double dt) {
  Isometry3d step = Isometry3d::Identity();  // T_prev_curr
  step.linear() = Eigen::AngleAxisd(yaw_rate * dt, Vector3d::UnitY()).toRotationMatrix();
  step.translation() = Vector3d(0.0, 0.0, speed * dt);
  return step.inverse(Eigen::Isometry);  // T_curr_prev
}

struct SimFeature {
  Vector3d p, v;  // current vehicle frame
};

// One frame of truth: piecewise constant acceleration a (previous axes) over dt, then the
// ego-motion (the filter's system model, exactly).
void stepTruth(SimFeature& f, const Isometry3d& T_curr_prev, double dt, const Vector3d& a) {
  const Matrix3d R = T_curr_prev.linear();
  f.p = R * (f.p + dt * f.v + 0.5 * dt * dt * a) + T_curr_prev.translation();
  f.v = R * (f.v + dt * a);
}

struct Scenario {
  double az_lo_deg = -20, az_hi_deg = 20;  // azimuth band of the features at the first update
  double r_lo = 5, r_hi = 20;              // horizontal range (m)
  MotionHypothesis truth;       // velocity prior and acceleration of the simulated features
  bool exact_velocity = false;  // truth velocity = the prior's mean exactly, no acceleration
  int features = 1000;
  int updates = 10;
  double speed = 3.0, yaw_rate = 0.1, dt = 0.04;
  double sigma_px = 0.5;  // noise of the model's image measurement (u, v, d)
  unsigned seed = 1;
  BankParams params;
};

struct Result {
  double mean_nees = 0;
  double median_velocity_error = 0;
  int n = 0;
  std::vector<int> chosen_counts;
};

// Runs a scenario through FilterBank<Model<float>, K> and returns NEES (of hypothesis `eval_k`)
// and velocity errors (of the chosen hypothesis) after the last update.
template <class Model, std::size_t K>
Result runScenario(const Model& m, const std::array<MotionHypothesis, K>& hyps, int eval_k,
                   const Scenario& sc, f6d::Isa isa = f6d::bestIsa()) {
  std::mt19937 rng(sc.seed);
  std::uniform_real_distribution<double> U(0.0, 1.0);
  std::normal_distribution<double> N01(0.0, 1.0);
  const Isometry3d T = egoStep(sc.speed, sc.yaw_rate, sc.dt);
  const Isometry3d Tinv = T.inverse(Eigen::Isometry);
  // Features at the first filter frame (frame 1), and their frame 0.
  std::vector<SimFeature> feats(sc.features);
  std::vector<Eigen::Vector3f> z0(sc.features), z1(sc.features);
  std::vector<char> alive(sc.features, 1);
  const Vector3d sv = sc.truth.velocity_sigma.cast<double>();
  const double sa = sc.exact_velocity ? 0.0 : sc.truth.accel_sigma;
  auto measureImg = [&](const SimFeature& f, Eigen::Vector3f& z) {
    Vector3d zi = Vector3d::Zero();
    if (!imageOf(m, f.p, zi)) return false;
    if (!(std::abs(zi.x() - 813.5) < 621.8 * 85.0 * kDeg) && Model::kCylindricalImages)
      return false;
    for (int i = 0; i < 3; ++i) zi[i] += sc.sigma_px * N01(rng);
    typename Model::Vec3 zm = Model::Vec3::Zero();
    if (!m.fromImage(zi.cast<typename Model::Scalar>(), zm)) return false;
    z = zm.template cast<float>();
    return true;
  };
  for (int i = 0; i < sc.features; ++i) {
    SimFeature& f = feats[i];
    const double az = (sc.az_lo_deg + (sc.az_hi_deg - sc.az_lo_deg) * U(rng)) * kDeg;
    const double r = sc.r_lo + (sc.r_hi - sc.r_lo) * U(rng);
    f.p = vehicleFromRect() * rectPoint(az, r, -0.8 + 1.6 * U(rng));
    f.v = sc.truth.velocity.cast<double>();
    if (!sc.exact_velocity)
      for (int j = 0; j < 3; ++j) f.v[j] += sv[j] * N01(rng);
    // Frame 0: constant velocity back over one interval.
    SimFeature f0;
    f0.v = Tinv.linear() * f.v;
    f0.p = Tinv * f.p - sc.dt * f0.v;
    alive[i] = measureImg(f0, z0[i]) && measureImg(f, z1[i]);
  }
  FilterBank<Model, int(K)> bank(m, hyps, sc.params, isa);
  bank.reserve(sc.features);
  for (int i = 0; i < sc.features; ++i)
    if (alive[i]) alive[i] = bank.initialize(i, z0[i], z1[i], T.cast<float>(), float(sc.dt));
  std::vector<int> slots;
  std::vector<Eigen::Vector3f> zs;
  slots.reserve(sc.features);
  zs.reserve(sc.features);
  for (int u = 0; u < sc.updates; ++u) {
    slots.clear();
    zs.clear();
    for (int i = 0; i < sc.features; ++i) {
      Vector3d a = Vector3d::Zero();
      for (int j = 0; j < 3; ++j) a[j] = sa * N01(rng);
      stepTruth(feats[i], T, sc.dt, a);
      Eigen::Vector3f z = Eigen::Vector3f::Zero();
      if (alive[i] && measureImg(feats[i], z)) {
        slots.push_back(i);
        zs.push_back(z);
      } else if (alive[i]) {
        alive[i] = 0;
        bank.deactivate(i);
      }
    }
    bank.predict(T.cast<float>(), float(sc.dt));
    bank.update(slots.data(), zs.data(), int(slots.size()));
  }
  Result res;
  res.chosen_counts.assign(K, 0);
  std::vector<double> verr;
  double sum = 0;
  for (int i = 0; i < sc.features; ++i) {
    if (!alive[i]) continue;
    Eigen::Matrix<double, 6, 1> xt;
    xt << feats[i].p, feats[i].v;
    const Eigen::Matrix<double, 6, 1> e = bank.state(i, eval_k).template cast<double>() - xt;
    sum += nees(e, bank.covariance(i, eval_k).template cast<double>());
    verr.push_back((bank.state(i).template tail<3>().template cast<double>() - feats[i].v).norm());
    ++res.chosen_counts[bank.chosen(i)];
    ++res.n;
  }
  res.mean_nees = res.n ? sum / res.n : 0.0;
  if (!verr.empty()) {
    std::nth_element(verr.begin(), verr.begin() + verr.size() / 2, verr.end());
    res.median_velocity_error = verr[verr.size() / 2];
  }
  return res;
}

}  // namespace

TEST_CASE("EKF: NEES of simulated features lies in the 95 % chi-square band", "[filter]") {
  // Features drawn from the filter's own assumptions: the initial velocity from the
  // hypothesis' prior, piecewise constant white acceleration of its accel_sigma, Gaussian
  // (u, v, d) noise of 0.5 px in the model's rectified images; the ego drives at 3 m/s and
  // turns at 0.1 rad/s. NEES of the true 6D state after 10 updates, mean over the features,
  // for azimuths within +-20 degrees (the virtual pinhole model is not consistent even there,
  // see the test against the cylindrical model below).
  const MotionHypothesis still = presets::stationary();
  const MotionHypothesis crossing = presets::crossing(1.0f);
  auto run = [&](const auto& m, const MotionHypothesis& h, const char* name, unsigned seed) {
    Scenario sc;
    sc.truth = h;
    sc.seed = seed;
    const Result r = runScenario(m, std::array<MotionHypothesis, 1>{h}, 0, sc);
    const Band band = neesBand(r.n, 6);
    std::printf("NEES %-16s %-10s n=%d mean %.3f band [%.3f, %.3f]\n", name,
                h.velocity.x() != 0.0f ? "crossing" : "stationary", r.n, r.mean_nees, band.lo,
                band.hi);
    INFO(name << ": mean NEES " << r.mean_nees << " of " << r.n << " features, band [" << band.lo
              << ", " << band.hi << "]");
    CHECK(r.n >= sc.features * 9 / 10);
    CHECK(r.mean_nees >= band.lo);
    CHECK(r.mean_nees <= band.hi);
  };
  run(makeModel<CylindricalMeasurement, float>(), still, "cylindrical", 11);
  run(makeModel<CylindricalMeasurement, float>(), crossing, "cylindrical", 12);
  run(makeModel<PinholeMeasurement, float>(), still, "pinhole", 13);
  run(makeModel<PinholeMeasurement, float>(), crossing, "pinhole", 14);
}

TEST_CASE("Filter bank: static points and the choice of hypothesis", "[filter]") {
  // Exactly static points (and exactly crossing ones) at azimuths within +-60 degrees through
  // the full cylindrical model.
  const auto m = makeModel<CylindricalMeasurement, float>();
  Scenario sc;
  sc.az_lo_deg = -60;
  sc.az_hi_deg = 60;
  sc.features = 500;
  sc.exact_velocity = true;
  sc.truth.velocity.setZero();
  auto counts = [](const Result& r) {
    std::string s;
    for (int c : r.chosen_counts) s += std::to_string(c) + " ";
    return s + "of " + std::to_string(r.n);
  };

  // Four hypotheses (stationary, crossing left / right, oncoming), static points at 5-25 m:
  // the chosen filter's velocity after 10 updates. Towards 25 m the depth motion of an oncoming
  // vehicle is not yet separable from standing still after 10 frames (0.4 s), so the oncoming
  // filter is chosen for some far points; their velocity is then still close to zero.
  sc.r_lo = 5;
  sc.r_hi = 25;
  sc.seed = 21;
  const Result st = runScenario(m, presets::stationaryCrossingOncoming(), 0, sc);
  std::printf(
      "static, 4 hypotheses, 5-25 m: median velocity error %.3f m/s, chosen %s, NEES %.3f\n",
      st.median_velocity_error, counts(st).c_str(), st.mean_nees);
  CHECK(st.n >= 450);
  CHECK(st.median_velocity_error <= 0.3);
  // Crossing only where its motion is mostly along the viewing ray (towards +-60 degrees).
  CHECK(st.chosen_counts[1] + st.chosen_counts[2] <= st.n / 20);
  // Exactly static points have zero velocity error against the stationary prior mean, so
  // their NEES may only be lower than a consistent filter's; it must not exceed the band.
  CHECK(st.mean_nees <= neesBand(st.n, 6).hi);
  // Near (5-12 m) static points with the four hypotheses: once every filter has converged to
  // standing still, the smallest NIS favours the hypothesis with the larger process noise
  // (oncoming), so the NIS choice is close to a coin toss between the two; the likelihood
  // choice (BankParams::choose_by_likelihood) picks the stationary one.
  sc.r_hi = 12;
  sc.seed = 22;
  const Result near_nis = runScenario(m, presets::stationaryCrossingOncoming(), 0, sc);
  sc.params.choose_by_likelihood = true;
  const Result near_lik = runScenario(m, presets::stationaryCrossingOncoming(), 0, sc);
  sc.truth.velocity = Eigen::Vector3f(7.0f, 0.0f, 0.0f);
  sc.seed = 26;
  const Result cross_lik = runScenario(m, presets::stationaryCrossingOncoming(), 0, sc);
  sc.params.choose_by_likelihood = false;
  sc.truth.velocity.setZero();
  std::printf(
      "static, 4 hypotheses, 5-12 m: chosen by NIS %s, by likelihood %s; crossing left by "
      "likelihood %s\n",
      counts(near_nis).c_str(), counts(near_lik).c_str(), counts(cross_lik).c_str());
  CHECK(near_nis.chosen_counts[1] + near_nis.chosen_counts[2] <= near_nis.n / 50);
  CHECK(near_lik.chosen_counts[0] >= near_lik.n * 95 / 100);
  CHECK(cross_lik.chosen_counts[1] >= cross_lik.n * 95 / 100);

  // Three hypotheses (stationary, crossing left / right) at 5-20 m: static, crossing left at
  // 7 m/s, crossing right at 7 m/s.
  const auto hyps = presets::stationaryCrossing();
  sc.r_hi = 20;
  sc.seed = 23;
  const Result s3 = runScenario(m, hyps, 0, sc);
  sc.truth.velocity = Eigen::Vector3f(7.0f, 0.0f, 0.0f);
  sc.seed = 24;
  const Result cl = runScenario(m, hyps, 1, sc);
  sc.truth.velocity = Eigen::Vector3f(-7.0f, 0.0f, 0.0f);
  sc.seed = 25;
  const Result cr = runScenario(m, hyps, 2, sc);
  std::printf(
      "3 hypotheses, 5-20 m: static chosen %s; crossing left %s (velocity error %.3f); "
      "crossing right %s (%.3f)\n",
      counts(s3).c_str(), counts(cl).c_str(), cl.median_velocity_error, counts(cr).c_str(),
      cr.median_velocity_error);
  CHECK(s3.chosen_counts[0] >= s3.n * 95 / 100);
  CHECK(cl.chosen_counts[1] >= cl.n * 95 / 100);
  CHECK(cr.chosen_counts[2] >= cr.n * 95 / 100);
  CHECK(cl.median_velocity_error <= 1.0);
  CHECK(cr.median_velocity_error <= 1.0);
}

TEST_CASE("Cylindrical model against the virtual pinhole towards the image rim", "[filter]") {
  // The same simulated features (cylindrical images, 0.5 px noise, stationary prior) through
  // both models at 0, 45 and 70 degrees azimuth. Checks: the full cylindrical model is
  // consistent (NEES in the 95 % band) at every azimuth; the virtual pinhole is consistent in
  // the centre and overconfident (NEES above the band) at 70 degrees, where its constant noise
  // in pinhole coordinates underestimates the real one by 1/cos^2(70 deg) ~ 8.5 in u_p.
  const auto cyl = makeModel<CylindricalMeasurement, float>();
  const auto vp = makeModel<VirtualPinholeMeasurement, float>();
  const std::array<MotionHypothesis, 1> h{presets::stationary()};
  for (double az : {0.0, 45.0, 70.0}) {
    Scenario sc;
    sc.az_lo_deg = az - 3;
    sc.az_hi_deg = az + 3;
    sc.r_lo = 5;
    sc.r_hi = 15;
    sc.truth = h[0];
    sc.seed = 31 + unsigned(az);
    const Result rc = runScenario(cyl, h, 0, sc);
    const Result rv = runScenario(vp, h, 0, sc);
    const Band bc = neesBand(rc.n, 6), bv = neesBand(rv.n, 6);
    std::printf(
        "azimuth %2.0f: cylindrical NEES %.3f [%.3f, %.3f] velocity error %.3f m/s; virtual "
        "pinhole NEES %.3f [%.3f, %.3f] velocity error %.3f m/s\n",
        az, rc.mean_nees, bc.lo, bc.hi, rc.median_velocity_error, rv.mean_nees, bv.lo, bv.hi,
        rv.median_velocity_error);
    INFO("azimuth " << az);
    CHECK(rc.mean_nees >= bc.lo);
    CHECK(rc.mean_nees <= bc.hi);
    if (az == 0.0) {
      CHECK(rv.mean_nees >= bv.lo);
      CHECK(rv.mean_nees <= bv.hi);
    }
    if (az == 70.0) CHECK(rv.mean_nees > bv.hi);
  }
}

// ---------------------------------------------------------------------------------------------
// Reproducibility and errors
// ---------------------------------------------------------------------------------------------
namespace {

// Runs a mixed scenario (static, crossing, some measurements far off so that they are gated,
// features behind the camera for some hypotheses) and returns every float of the bank's result.
std::vector<float> bankFingerprint(f6d::Isa isa, int threads) {
  const int saved = f6d::numThreads();
  f6d::setNumThreads(threads);
  const auto m = makeModel<CylindricalMeasurement, float>();
  FilterBank<CylindricalMeasurement<float>, 4> bank(m, presets::stationaryCrossingOncoming(), {},
                                                    isa);
  const int n = 3001;
  bank.reserve(n + 5);
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> U(0.0f, 1.0f);
  const Eigen::Isometry3f T = egoStep(8.0, 0.2, 0.04).cast<float>();
  std::vector<int> slots;
  std::vector<Eigen::Vector3f> zs;
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3f z(100.0f + 1400.0f * U(rng), 50.0f + 300.0f * U(rng),
                            0.5f + 40.0f * U(rng));
    const Eigen::Vector3f zp = z + Eigen::Vector3f(4.0f * U(rng) - 2.0f, 0.2f, 0.3f * U(rng));
    bank.initialize(i + 2, zp, z, T, 0.04f);
  }
  for (int frame = 0; frame < 6; ++frame) {
    bank.predict(T, 0.04f);
    slots.clear();
    zs.clear();
    for (int i = 0; i < n; ++i) {
      if (!bank.active(i + 2) || (i + frame) % 5 == 0) continue;
      Eigen::Vector3f z = Eigen::Vector3f::Zero();
      bank.measurement().measure(bank.state(i + 2, int(i % 4)).head<3>(), z);
      z += Eigen::Vector3f(U(rng) - 0.5f, U(rng) - 0.5f, 0.5f * (U(rng) - 0.5f));
      if (i % 37 == 0) z.x() += 60.0f;  // gated
      slots.push_back(i + 2);
      zs.push_back(z);
    }
    bank.update(slots.data(), zs.data(), int(slots.size()));
  }
  std::vector<float> out;
  for (int i = 0; i < n + 5; ++i) {
    if (!bank.active(i)) continue;
    out.push_back(float(bank.chosen(i)));
    for (int k = 0; k < 4; ++k) {
      const Vector6f x = bank.state(i, k);
      const Matrix6f P = bank.covariance(i, k);
      out.insert(out.end(), x.data(), x.data() + 6);
      out.insert(out.end(), P.data(), P.data() + 36);
      out.push_back(bank.nis(i, k));
      out.push_back(float(bank.updates(i, k)));
    }
  }
  f6d::setNumThreads(saved);
  return out;
}

bool sameBits(const std::vector<float>& a, const std::vector<float>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(float)) == 0;
}

}  // namespace

TEST_CASE("Filter bank: every instruction set and thread count gives the same bits", "[filter]") {
  const std::vector<float> ref = bankFingerprint(f6d::Isa::Scalar, 1);
  REQUIRE(ref.size() > 1000);
  // Not trivially equal: some hypotheses were gated or chosen differently.
  for (f6d::Isa isa : f6d::usableIsas()) {
    INFO("isa " << f6d::isaName(isa));
    CHECK(sameBits(bankFingerprint(isa, 1), ref));
  }
  for (int t : {2, 3, 7}) {
    INFO("threads " << t);
    CHECK(sameBits(bankFingerprint(f6d::bestIsa(), t), ref));
  }
}

TEST_CASE("Filter bank: bad input is an error naming it", "[filter]") {
  using f6d::InvalidArgument;
  const auto m = makeModel<CylindricalMeasurement, float>();
  const auto hyps = presets::stationaryCrossing();
  BankParams bad;
  bad.nis_memory = 1.0f;
  CHECK_THROWS_AS((FilterBank<CylindricalMeasurement<float>, 3>(m, hyps, bad)), InvalidArgument);
  bad = {};
  bad.gate = std::nanf("");
  CHECK_THROWS_WITH((FilterBank<CylindricalMeasurement<float>, 3>(m, hyps, bad)),
                    Catch::Contains("gate"));
  auto badh = hyps;
  badh[1].velocity_sigma.y() = 0.0f;
  CHECK_THROWS_WITH((FilterBank<CylindricalMeasurement<float>, 3>(m, badh)),
                    Catch::Contains("velocity_sigma"));
  MeasurementNoise bn;
  bn.sigma_d = -1.0;
  CHECK_THROWS_WITH((CylindricalMeasurement<float>(cylGeo<float>(), rectFromVehicle<float>(), bn)),
                    Catch::Contains("sigma_d"));

  FilterBank<CylindricalMeasurement<float>, 3> bank(m, hyps);
  CHECK_THROWS_AS(bank.reserve(-1), InvalidArgument);
  bank.reserve(10);
  const Eigen::Isometry3f T = Eigen::Isometry3f::Identity();
  const Eigen::Vector3f z(800.0f, 200.0f, 20.0f);
  const Eigen::Vector3f zn(800.0f, std::nanf(""), 20.0f);
  CHECK_THROWS_WITH(bank.initialize(10, z, z, T, 0.04f), Catch::Contains("slot 10"));
  CHECK_THROWS_WITH(bank.initialize(-1, z, z, T, 0.04f), Catch::Contains("out of range"));
  CHECK_THROWS_WITH(bank.initialize(0, zn, z, T, 0.04f), Catch::Contains("finite"));
  CHECK_THROWS_WITH(bank.initialize(0, z, z, T, 0.0f), Catch::Contains("dt"));
  CHECK_THROWS_WITH(bank.initialize(0, z, z, T, std::nanf("")), Catch::Contains("dt"));
  CHECK_FALSE(bank.initialize(0, z, Eigen::Vector3f(800.0f, 200.0f, -3.0f), T, 0.04f));
  CHECK_FALSE(bank.active(0));
  REQUIRE(bank.initialize(0, z, z, T, 0.04f));
  REQUIRE(bank.initialize(1, z, z, T, 0.04f));
  CHECK_THROWS_WITH(bank.predict(T, -0.04f), Catch::Contains("dt"));
  CHECK_THROWS_WITH(bank.predict(T, std::nanf("")), Catch::Contains("dt"));
  Eigen::Isometry3f Ts = T;
  Ts.linear() *= 2.0f;
  CHECK_THROWS_WITH(bank.predict(Ts, 0.04f), Catch::Contains("rigid"));
  bank.predict(T, 0.04f);
  const Vector6f before = bank.state(0);
  int slots[2] = {0, 1};
  Eigen::Vector3f zs[2] = {z, zn};
  CHECK_THROWS_WITH(bank.update(slots, zs, 2), Catch::Contains("z[1]"));
  zs[1] = z;
  slots[1] = 0;
  CHECK_THROWS_WITH(bank.update(slots, zs, 2), Catch::Contains("twice"));
  slots[1] = 5;
  CHECK_THROWS_WITH(bank.update(slots, zs, 2), Catch::Contains("not active"));
  slots[1] = 12;
  CHECK_THROWS_WITH(bank.update(slots, zs, 2), Catch::Contains("out of range"));
  CHECK_THROWS_AS(bank.update(slots, zs, 11), InvalidArgument);
  CHECK((bank.state(0).array() == before.array()).all());  // nothing changed
  CHECK_THROWS_WITH(bank.state(5), Catch::Contains("not active"));
  CHECK_THROWS_WITH(bank.state(0, 3), Catch::Contains("hypothesis 3"));
  slots[1] = 1;
  bank.update(slots, zs, 2);
  CHECK(bank.updates(0) == 1);
  bank.deactivate(0);
  CHECK_FALSE(bank.active(0));
}

TEST_CASE("Filter bank: predict and update do not allocate after reserve", "[filter]") {
  const auto m = makeModel<CylindricalMeasurement, float>();
  FilterBank<CylindricalMeasurement<float>, 3> bank(m, presets::stationaryCrossing());
  const int n = 2000;
  bank.reserve(n);
  std::vector<int> slots(n);
  std::vector<Eigen::Vector3f> zs(n);
  const Eigen::Isometry3f I = Eigen::Isometry3f::Identity();
  for (int i = 0; i < n; ++i) {
    zs[i] = Eigen::Vector3f(200.0f + 0.6f * float(i), 150.0f + 0.05f * float(i), 5.0f + 0.01f * i);
    slots[i] = i;
    REQUIRE(bank.initialize(i, zs[i], zs[i], I, 0.04f));
  }
  bank.predict(I, 0.04f);  // warm-up: the thread pool
  bank.update(slots.data(), zs.data(), n);
  CHECK(f6d::test::countAllocations([&] {
          for (int frame = 0; frame < 5; ++frame) {
            bank.predict(I, 0.04f);
            bank.update(slots.data(), zs.data(), n - frame);
          }
        }) == 0);
  CHECK(bank.updates(0) == 6);
}
