// Ego-motion (f6d/motion/ego_motion.hpp): the weighted closed form against exact motions, the
// RANSAC estimator against ground truth with moving objects and gross mismatches, covariance
// consistency (NEES), the reprojection refinement against the closed form on stereo data made
// through CylindricalStereo, odometry against the integrated arc, fusion against a hand case.
#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
#include <vector>

#include "f6d/camera/rectified_stereo.hpp"
#include "f6d/core/parallel.hpp"
#include "f6d/motion/ego_motion.hpp"
#include "test_support.hpp"

using namespace f6d;
using namespace f6d::motion;
using Eigen::Isometry3d;
using Eigen::Matrix3d;
using Eigen::Matrix3f;
using Eigen::Vector3d;
using Eigen::Vector3f;

namespace {

// Vehicle (x left, y up, z forward) -> rectified left camera (x right, y down, z forward),
// camera 1.25 m above the road; measurement by CylindricalStereo, constant pixel noise.
struct StereoModel {
  using Scalar = double;
  using Vec3 = Eigen::Matrix<double, 3, 1>;
  using Mat33 = Eigen::Matrix<double, 3, 3>;

  CylindricalStereo<double> cam{420.0, 420.0, 640.0, 200.0, 0.5};
  Isometry3d T_vehicle_rect = [] {
    Isometry3d T = Isometry3d::Identity();
    T.linear() = Vector3d(-1, -1, 1).asDiagonal();
    T.translation() = Vector3d(0, 1.25, 0);
    return T;
  }();
  Isometry3d T_rect_vehicle = T_vehicle_rect.inverse();
  double sigma = 0.3;  // px, u, v and d

  bool measure(const Vec3& p_vehicle, Vec3& z, Mat33* H) const {
    Mat33 J;
    if (!cam.measure(T_rect_vehicle * p_vehicle, z, H ? &J : nullptr)) return false;
    if (H) *H = J * T_rect_vehicle.linear();
    return true;
  }
  Mat33 noise(const Vec3&) const { return Mat33::Identity() * (sigma * sigma); }
  // Inverse with covariance (vehicle frame).
  bool triangulate(const Vec3& z, Vec3& p_vehicle, Mat33& C) const {
    Vec3 pr;
    if (!cam.triangulate(z, pr)) return false;
    p_vehicle = T_vehicle_rect * pr;
    const Mat33 Cr = cam.pointCovariance(z, Vec3::Constant(sigma));
    C = T_vehicle_rect.linear() * Cr * T_vehicle_rect.linear().transpose();
    return true;
  }
};

// The same model in float (the measurement-model concept allows either scalar).
struct StereoModelF {
  using Scalar = float;
  using Vec3 = Eigen::Matrix<float, 3, 1>;
  using Mat33 = Eigen::Matrix<float, 3, 3>;
  StereoModel d;
  CylindricalStereo<float> cam{420.f, 420.f, 640.f, 200.f, 0.5f};
  Eigen::Isometry3f T_rect_vehicle = d.T_rect_vehicle.cast<float>();

  bool measure(const Vec3& p_vehicle, Vec3& z, Mat33* H) const {
    Mat33 J;
    if (!cam.measure(T_rect_vehicle * p_vehicle, z, H ? &J : nullptr)) return false;
    if (H) *H = J * T_rect_vehicle.linear();
    return true;
  }
  Mat33 noise(const Vec3&) const { return Mat33::Identity() * float(d.sigma * d.sigma); }
};
static_assert(checkMeasurementModel<StereoModelF>());

struct Data {
  std::vector<Vector3f> pp, pc, z;
  std::vector<Matrix3f> Cp, Cc;
  std::vector<int> kind;  // 0 static, 1 moving object, 2 gross mismatch
  std::vector<Vector3d> pp_true;
};

Isometry3d randomMotion(std::mt19937_64& rng, double yaw_max = 0.08) {
  std::uniform_real_distribution<double> u(-1, 1);
  Isometry3d T = Isometry3d::Identity();
  T.linear() = (Eigen::AngleAxisd(yaw_max * u(rng), Vector3d::UnitY()) *
                Eigen::AngleAxisd(0.02 * u(rng), Vector3d::UnitX()) *
                Eigen::AngleAxisd(0.02 * u(rng), Vector3d::UnitZ()))
                   .toRotationMatrix();
  T.translation() = Vector3d(0.2 * u(rng), 0.05 * u(rng), -1.0 - 1.0 * std::abs(u(rng)));
  return T;
}

// n points seen in both frames; static ones move by T, a fraction `moving` by one of two other
// rigid motions, a fraction `gross` are mismatched. sigma <= 0: noise-free.
Data makeData(const StereoModel& m, const Isometry3d& T, int n, double moving, double gross,
              double sigma, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> az(-1.2, 1.2), rr(4.0, 30.0), hy(0.0, 3.0), u01(0, 1);
  std::normal_distribution<double> nz(0.0, 1.0);
  Isometry3d To[2];
  To[0] = T;
  To[0].translation() += Vector3d(1.0, 0, 1.2);  // crossing car
  To[1] = Isometry3d(Eigen::AngleAxisd(0.1, Vector3d::UnitY())) * T;
  To[1].translation() += Vector3d(-0.8, 0, -1.0);
  Data d;
  const auto visible = [&](const Vector3d& p) {
    Vector3d z;
    const Vector3d pr = m.T_rect_vehicle * p;
    return pr.z() > 1.0 && std::abs(std::atan2(pr.x(), pr.z())) < 1.35 &&
           std::abs(std::atan2(pr.x() - 0.5, pr.z())) < 1.35 && m.measure(p, z, nullptr);
  };
  while (static_cast<int>(d.pp.size()) < n) {
    const double a = az(rng), r = rr(rng);
    const Vector3d p0(r * std::sin(a), hy(rng), r * std::cos(a));
    const double c = u01(rng);
    const int kind = c < moving ? 1 : (c < moving + gross ? 2 : 0);
    Vector3d p1;
    if (kind == 0) p1 = T * p0;
    if (kind == 1) p1 = To[c < moving / 2 ? 0 : 1] * p0;
    if (kind == 2) {
      const double a2 = az(rng), r2 = rr(rng);
      p1 = Vector3d(r2 * std::sin(a2), hy(rng), r2 * std::cos(a2));
    }
    if (!visible(p0) || !visible(p1)) continue;
    Vector3d z0, z1;
    m.measure(p0, z0, nullptr);
    m.measure(p1, z1, nullptr);
    if (sigma > 0) {
      for (int k = 0; k < 3; ++k) {
        z0[k] += sigma * nz(rng);
        z1[k] += sigma * nz(rng);
      }
    }
    Vector3d q0, q1;
    Matrix3d C0, C1;
    if (!m.triangulate(z0, q0, C0) || !m.triangulate(z1, q1, C1)) continue;
    if (sigma <= 0) {
      q0 = p0;
      q1 = p1;
    }
    d.pp.push_back(q0.cast<float>());
    d.pc.push_back(q1.cast<float>());
    d.z.push_back(z1.cast<float>());
    d.Cp.push_back(C0.cast<float>());
    d.Cc.push_back(C1.cast<float>());
    d.kind.push_back(kind);
    d.pp_true.push_back(p0);
  }
  return d;
}

bool run(EgoMotionEstimator& est, const StereoModel& m, const Data& d, Motion& out,
         std::vector<std::uint8_t>* inl = nullptr) {
  if (inl) inl->assign(d.pp.size(), 0);
  return est.estimate(m, d.pp.data(), d.Cp.data(), d.pc.data(), d.Cc.data(), d.z.data(),
                      static_cast<int>(d.pp.size()), 0.1, out, inl ? inl->data() : nullptr);
}

double rotErrDeg(const Isometry3d& a, const Isometry3d& b) {
  return Eigen::AngleAxisd(a.linear() * b.linear().transpose()).angle() * 180.0 / M_PI;
}

Eigen::Matrix<double, 6, 1> errorVector(const Isometry3d& est, const Isometry3d& truth) {
  Eigen::Matrix<double, 6, 1> x;
  const Eigen::AngleAxisd aa(est.linear() * truth.linear().transpose());
  x.head<3>() = aa.angle() * aa.axis();
  x.tail<3>() = est.translation() - truth.translation();
  return x;
}

// sum r^T S^-1 r over the static points, S = noise + H R C_prev R^T H^T (independent of the
// estimator's code).
double reprojectionCost(const StereoModel& m, const Data& d, const Isometry3d& T) {
  double cost = 0;
  for (std::size_t i = 0; i < d.pp.size(); ++i) {
    if (d.kind[i] != 0) continue;
    Vector3d z;
    Matrix3d H;
    if (!m.measure(T * d.pp[i].cast<double>(), z, &H)) return std::numeric_limits<double>::max();
    const Vector3d r = d.z[i].cast<double>() - z;
    const Matrix3d S = m.noise(z) + H * T.linear() * d.Cp[i].cast<double>() *
                                        T.linear().transpose() * H.transpose();
    cost += r.dot(S.ldlt().solve(r));
  }
  return cost;
}

}  // namespace

TEST_CASE("weightedRigidTransform is exact on noise-free points", "[motion]") {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-20, 20), uw(0.1, 5);
  double worst_r = 0, worst_t = 0;
  for (int trial = 0; trial < 200; ++trial) {
    Isometry3d T = Isometry3d::Identity();
    T.linear() = Eigen::Quaterniond::UnitRandom().toRotationMatrix();
    if (trial % 2) T.linear() = randomMotion(rng).linear();  // small rotations too
    T.translation() = Vector3d(u(rng), u(rng), u(rng));
    const int n = 3 + trial % 40;
    std::vector<Vector3d> a(n), b(n);
    std::vector<double> w(n);
    for (int i = 0; i < n; ++i) {
      a[i] = Vector3d(u(rng), u(rng) / 4, u(rng) + 25);
      b[i] = T * a[i];
      w[i] = uw(rng);
    }
    Isometry3d E;
    REQUIRE(weightedRigidTransform(a.data(), b.data(), w.data(), n, E));
    worst_r = std::max(worst_r, (E.linear() - T.linear()).norm());
    worst_t = std::max(worst_t, (E.translation() - T.translation()).norm());
  }
  CHECK(worst_r <= 1e-9);
  CHECK(worst_t <= 1e-9);

  // Collinear points, too few points, zero weights: no transform; bad input: errors.
  std::vector<Vector3d> a{{0, 0, 1}, {0, 0, 2}, {0, 0, 3}, {0, 0, 4}}, b = a;
  std::vector<double> w{1, 1, 1, 1}, w0{0, 0, 0, 0};
  Isometry3d E;
  CHECK_FALSE(weightedRigidTransform(a.data(), b.data(), w.data(), 4, E));
  a[3] = Vector3d(1, 0, 1);
  b[3] = a[3];
  CHECK(weightedRigidTransform(a.data(), b.data(), w.data(), 4, E));
  CHECK_FALSE(weightedRigidTransform(a.data(), b.data(), w.data(), 2, E));
  CHECK_FALSE(weightedRigidTransform(a.data(), b.data(), w0.data(), 4, E));
  CHECK_THROWS_AS(weightedRigidTransform(a.data(), b.data(), w.data(), -1, E), InvalidArgument);
  w[1] = std::nan("");
  CHECK_THROWS_AS(weightedRigidTransform(a.data(), b.data(), w.data(), 4, E), InvalidArgument);
  w[1] = -1;
  CHECK_THROWS_AS(weightedRigidTransform(a.data(), b.data(), w.data(), 4, E), InvalidArgument);
}

TEST_CASE("ego-motion on noise-free points recovers the motion", "[motion]") {
  const StereoModel m;
  std::mt19937_64 rng(11);
  EgoMotionEstimator est;
  est.reserve(400);
  for (int trial = 0; trial < 20; ++trial) {
    const Isometry3d T = randomMotion(rng);
    const Data d = makeData(m, T, 400, 0.0, 0.0, 0.0, rng);
    Motion out;
    std::vector<std::uint8_t> inl;
    REQUIRE(run(est, m, d, out, &inl));
    CHECK(out.valid);
    CHECK(out.dt == 0.1);
    // Inputs are float: the points carry rounding errors of about 1e-6 relative.
    CHECK((out.T_curr_prev.linear() - T.linear()).norm() <= 2e-6);
    CHECK((out.T_curr_prev.translation() - T.translation()).norm() <= 2e-5);
    CHECK(out.inliers >= 390);
  }
}

TEST_CASE("ego-motion is robust to moving objects and mismatches", "[motion]") {
  // 30 % of the points on two rigidly moving objects, 5 % gross mismatches, 0.3 px noise.
  // Measured (seed 3, 20 motions, 1000 points): rotation error <= 0.014 deg, translation
  // error <= 0.0043 m; the bounds below leave a factor of about 3.
  const StereoModel m;
  std::mt19937_64 rng(3);
  EgoMotionEstimator est;
  double worst_r = 0, worst_t = 0;
  for (int trial = 0; trial < 20; ++trial) {
    const Isometry3d T = randomMotion(rng);
    const Data d = makeData(m, T, 1000, 0.30, 0.05, 0.3, rng);
    Motion out;
    std::vector<std::uint8_t> inl;
    REQUIRE(run(est, m, d, out, &inl));
    worst_r = std::max(worst_r, rotErrDeg(out.T_curr_prev, T));
    worst_t = std::max(worst_t, (out.T_curr_prev.translation() - T.translation()).norm());
    int stat = 0, stat_in = 0, other = 0, other_in = 0;
    for (std::size_t i = 0; i < d.kind.size(); ++i) {
      (d.kind[i] == 0 ? stat : other)++;
      (d.kind[i] == 0 ? stat_in : other_in) += inl[i];
    }
    CHECK(stat_in >= 0.9 * stat);
    CHECK(other_in <= 0.05 * other);
    int count = 0;
    for (auto f : inl) count += f;
    CHECK(count == out.inliers);
    if (trial < 5) {  // a float measurement model gives the same estimate up to float rounding
      Motion outf;
      EgoMotionEstimator estf;
      REQUIRE(estf.estimate(StereoModelF{}, d.pp.data(), d.Cp.data(), d.pc.data(), d.Cc.data(),
                            d.z.data(), static_cast<int>(d.pp.size()), 0.1, outf));
      CHECK(errorVector(outf.T_curr_prev, out.T_curr_prev).norm() <= 1e-6);
    }
  }
  INFO("worst rotation error " << worst_r << " deg, translation error " << worst_t << " m");
  CHECK(worst_r <= 0.04);
  CHECK(worst_t <= 0.013);
}

TEST_CASE("ego-motion covariance is consistent (NEES)", "[motion]") {
  const StereoModel m;
  std::mt19937_64 rng(5);
  EgoMotionEstimator est;
  const int trials = 300;
  double sum = 0;
  for (int trial = 0; trial < trials; ++trial) {
    const Isometry3d T = randomMotion(rng);
    const Data d = makeData(m, T, 150, 0.0, 0.0, 0.3, rng);
    Motion out;
    REQUIRE(run(est, m, d, out));
    const auto x = errorVector(out.T_curr_prev, T);
    sum += x.dot(out.covariance.ldlt().solve(x));
  }
  const double nees = sum / trials;
  INFO("mean NEES " << nees << " (6 expected)");
  // Mean of 300 chi2(6) draws: 6 +- 0.28 (1 sigma); the band allows for the linearisation.
  CHECK(nees >= 5.0);
  CHECK(nees <= 7.2);
}

TEST_CASE("ego-motion refinement beats the closed form", "[motion]") {
  // Reference: the weighted closed form (weights 1 / trace(C_prev + C_curr)) on the static
  // points. The estimator refines on the reprojection error; with refine_iterations = 0 it
  // stops after the Gauss-Newton steps on the 3D residuals (full covariances).
  const StereoModel m;
  std::mt19937_64 rng(9);
  EgoMotionParams p0;
  p0.refine_iterations = 0;
  EgoMotionEstimator est3d(p0), refined;
  double err_c = 0, err_3 = 0, err_r = 0;
  const int trials = 40;
  for (int trial = 0; trial < trials; ++trial) {
    const Isometry3d T = randomMotion(rng);
    const Data d = makeData(m, T, 200, 0.0, 0.0, 0.5, rng);
    std::vector<Vector3d> a, b;
    std::vector<double> w;
    for (std::size_t i = 0; i < d.pp.size(); ++i) {
      a.push_back(d.pp[i].cast<double>());
      b.push_back(d.pc[i].cast<double>());
      w.push_back(1.0 / double(d.Cp[i].trace() + d.Cc[i].trace()));
    }
    Isometry3d Tc;
    REQUIRE(weightedRigidTransform(a.data(), b.data(), w.data(), static_cast<int>(a.size()), Tc));
    Motion m3, mr;
    std::vector<std::uint8_t> inl;
    REQUIRE(run(est3d, m, d, m3));
    REQUIRE(run(refined, m, d, mr, &inl));
    // The reprojection cost over the points the refinement kept.
    Data kept = d;
    for (std::size_t i = 0; i < d.kind.size(); ++i) kept.kind[i] = inl[i] ? 0 : 1;
    CHECK(reprojectionCost(m, kept, mr.T_curr_prev) < reprojectionCost(m, kept, Tc));
    err_c += errorVector(Tc, T).squaredNorm();
    err_3 += errorVector(m3.T_curr_prev, T).squaredNorm();
    err_r += errorVector(mr.T_curr_prev, T).squaredNorm();
  }
  INFO("rms error: closed form " << std::sqrt(err_c / trials) << ", 3D Gauss-Newton "
                                 << std::sqrt(err_3 / trials) << ", refined "
                                 << std::sqrt(err_r / trials));
  CHECK(err_r < 0.25 * err_c);
  CHECK(err_r < 1.1 * err_3);
}

TEST_CASE("ego-motion is deterministic and independent of the thread count", "[motion]") {
  const StereoModel m;
  std::mt19937_64 rng(21);
  const Data d = makeData(m, randomMotion(rng), 3000, 0.3, 0.05, 0.3, rng);
  const int saved = numThreads();
  Motion ref;
  std::vector<std::uint8_t> inl_ref;
  setNumThreads(1);
  EgoMotionEstimator est;
  REQUIRE(run(est, m, d, ref, &inl_ref));
  for (int t : {2, 3, 1}) {
    setNumThreads(t);
    Motion out;
    std::vector<std::uint8_t> inl;
    REQUIRE(run(est, m, d, out, &inl));
    CHECK(out.T_curr_prev.matrix() == ref.T_curr_prev.matrix());
    CHECK(out.covariance == ref.covariance);
    CHECK(inl == inl_ref);
  }
  setNumThreads(saved);
}

TEST_CASE("ego-motion: too few points, bad input", "[motion]") {
  const StereoModel m;
  std::mt19937_64 rng(1);
  Data d = makeData(m, randomMotion(rng), 40, 0.0, 0.0, 0.3, rng);
  EgoMotionEstimator est;
  Motion out;
  const auto call = [&](int n, double dt) {
    return est.estimate(m, d.pp.data(), d.Cp.data(), d.pc.data(), d.Cc.data(), d.z.data(), n, dt,
                        out);
  };
  CHECK_FALSE(call(11, 0.1));  // below min_inliers
  CHECK_FALSE(out.valid);
  CHECK_FALSE(call(0, 0.1));
  CHECK(call(40, 0.1));
  CHECK_THROWS_AS(call(-1, 0.1), InvalidArgument);
  CHECK_THROWS_AS(call(40, 0.0), InvalidArgument);
  CHECK_THROWS_AS(call(40, std::nan("")), InvalidArgument);
  d.pp[17].y() = std::nanf("");
  CHECK_THROWS_WITH(call(40, 0.1), Catch::Contains("point 17"));
  d.pp[17].y() = 1;
  d.Cc[3](1, 1) = std::numeric_limits<float>::infinity();
  CHECK_THROWS_WITH(call(40, 0.1), Catch::Contains("covariance of point 3"));
  CHECK_THROWS_AS(
      est.estimate(m, nullptr, d.Cp.data(), d.pc.data(), d.Cc.data(), d.z.data(), 4, 0.1, out),
      InvalidArgument);
  EgoMotionParams p;
  p.ransac_iterations = 0;
  CHECK_THROWS_WITH(EgoMotionEstimator(p), Catch::Contains("ransac_iterations"));
  p = {};
  p.inlier_chi2 = -1;
  CHECK_THROWS_WITH(EgoMotionEstimator(p), Catch::Contains("inlier_chi2"));
  p = {};
  p.min_inliers = 2;
  CHECK_THROWS_WITH(EgoMotionEstimator(p), Catch::Contains("min_inliers"));
  p = {};
  p.refine_iterations = -1;
  CHECK_THROWS_WITH(EgoMotionEstimator(p), Catch::Contains("refine_iterations"));
}

TEST_CASE("odometry motion follows the circular arc", "[motion]") {
  for (const double w : {0.0, 0.3, -0.5, 1e-6}) {
    const double v = 12.0, dt = 0.4;
    const Motion m = motionFromOdometry(v, w, dt, 0.1, 0.01);
    REQUIRE(m.valid);
    // Integrate the vehicle pose in frame k-1 in small steps.
    const int steps = 200000;
    const double h = dt / steps;
    double x = 0, z = 0, th = 0;
    for (int s = 0; s < steps; ++s) {
      const double thm = th + 0.5 * w * h;  // midpoint
      x += v * h * std::sin(thm);
      z += v * h * std::cos(thm);
      th += w * h;
    }
    Isometry3d T_prev_curr = Isometry3d::Identity();
    T_prev_curr.linear() = Eigen::AngleAxisd(th, Vector3d::UnitY()).toRotationMatrix();
    T_prev_curr.translation() = Vector3d(x, 0, z);
    const Isometry3d T = T_prev_curr.inverse();
    CHECK((m.T_curr_prev.linear() - T.linear()).norm() <= 1e-12);
    CHECK((m.T_curr_prev.translation() - T.translation()).norm() <= 1e-8);
    if (w > 0.1) CHECK(T_prev_curr.translation().x() > 0);  // positive yaw rate turns left

    // Covariance against central differences of (Log(R' R^T), t' - t) in v and w.
    const double sv = 0.1, sw = 0.01;
    Eigen::Matrix<double, 6, 2> J;
    for (int k = 0; k < 2; ++k) {
      const double e = k == 0 ? 1e-5 : 1e-7;
      const Motion mp = motionFromOdometry(v + (k == 0 ? e : 0), w + (k == 1 ? e : 0), dt, 0, 0);
      const Motion mm = motionFromOdometry(v - (k == 0 ? e : 0), w - (k == 1 ? e : 0), dt, 0, 0);
      J.col(k) = (errorVector(mp.T_curr_prev, m.T_curr_prev) -
                  errorVector(mm.T_curr_prev, m.T_curr_prev)) /
                 (2 * e);
    }
    const Eigen::Matrix<double, 6, 6> P =
        J * Eigen::Vector2d(sv * sv, sw * sw).asDiagonal() * J.transpose();
    CHECK((P - m.covariance).norm() <= 1e-6 * (1 + P.norm()));
  }
  CHECK_THROWS_AS(motionFromOdometry(std::nan(""), 0, 0.1, 0.1, 0.1), InvalidArgument);
  CHECK_THROWS_AS(motionFromOdometry(1, std::nan(""), 0.1, 0.1, 0.1), InvalidArgument);
  CHECK_THROWS_AS(motionFromOdometry(1, 0, 0.0, 0.1, 0.1), InvalidArgument);
  CHECK_THROWS_AS(motionFromOdometry(1, 0, 0.1, -0.1, 0.1), InvalidArgument);
  CHECK_THROWS_AS(motionFromOdometry(1, 0, 0.1, 0.1, std::nan("")), InvalidArgument);
}

TEST_CASE("fusion is the information-weighted mean", "[motion]") {
  using Vec6d = Eigen::Matrix<double, 6, 1>;
  Motion a, b;
  a.valid = b.valid = true;
  a.dt = b.dt = 0.1;
  a.T_curr_prev.translation() = Vector3d(0.0, 0.0, -1.0);
  b.T_curr_prev.linear() = Eigen::AngleAxisd(0.02, Vector3d::UnitY()).toRotationMatrix();
  b.T_curr_prev.translation() = Vector3d(0.1, 0.05, -1.2);
  const Vec6d va = (Vec6d() << 1e-4, 4e-4, 1e-4, 0.01, 0.02, 0.04).finished();
  const Vec6d vb = (Vec6d() << 2e-4, 1e-4, 3e-4, 0.03, 0.02, 0.01).finished();
  a.covariance = va.asDiagonal();
  b.covariance = vb.asDiagonal();
  const Motion f = fuseMotion(a, b);
  REQUIRE(f.valid);
  // Per component (diagonal covariances, rotation about one axis): x = (xa/va + xb/vb) /
  // (1/va + 1/vb).
  const Vec6d xa = (Vec6d() << 0, 0, 0, 0, 0, -1).finished();
  const Vec6d xb = (Vec6d() << 0, 0.02, 0, 0.1, 0.05, -1.2).finished();
  for (int k = 0; k < 6; ++k) {
    const double info = 1 / va[k] + 1 / vb[k];
    const double x = (xa[k] / va[k] + xb[k] / vb[k]) / info;
    if (k < 3) {
      const Vector3d rv = errorVector(f.T_curr_prev, Isometry3d::Identity()).head<3>();
      F6D_CHECK_NEAR(rv[k], x, 1e-12);
    } else {
      F6D_CHECK_NEAR(f.T_curr_prev.translation()[k - 3], x, 1e-12);
    }
    F6D_CHECK_NEAR(f.covariance(k, k), 1 / info, 1e-15);
  }
  // Symmetric in its arguments.
  const Motion g = fuseMotion(b, a);
  CHECK((g.T_curr_prev.matrix() - f.T_curr_prev.matrix()).norm() <= 1e-12);
  // Odometry (rank-2 covariance) fused with vision: the planar model pins what it claims.
  const Motion odo = motionFromOdometry(10, 0.2, 0.1, 0.2, 0.02);
  const Motion h = fuseMotion(b, odo);
  REQUIRE(h.valid);
  F6D_CHECK_NEAR(h.T_curr_prev.translation().y(), 0, 1e-12);
  F6D_CHECK_NEAR(errorVector(h.T_curr_prev, Isometry3d::Identity())[0], 0, 1e-12);
  // Invalid inputs pass the other through; different dt is an error.
  Motion inv;
  CHECK(fuseMotion(inv, b).T_curr_prev.matrix() == b.T_curr_prev.matrix());
  CHECK(fuseMotion(a, inv).T_curr_prev.matrix() == a.T_curr_prev.matrix());
  CHECK_FALSE(fuseMotion(inv, inv).valid);
  b.dt = 0.2;
  CHECK_THROWS_AS(fuseMotion(a, b), InvalidArgument);
}
