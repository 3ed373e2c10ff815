// Levenberg-Marquardt (f6d/optim/levenberg_marquardt.hpp): Rosenbrock's valley from the
// classic start, a linear problem against its normal equations, an exponential fit whose
// covariance is checked against Monte Carlo, robust losses against gross outliers, a manifold
// update, bad input, and OpenCV's fisheye calibration test data (KB4 intrinsics and 34 board
// poses from the JY corners) against OpenCV's results.
#include <cmath>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Geometry>
#include <Eigen/SVD>

#include "calib_test_data.hpp"
#include "f6d/camera/kannala_brandt4.hpp"
#include "f6d/optim/levenberg_marquardt.hpp"
#include "test_support.hpp"

using namespace f6d;
using namespace f6d::optim;

namespace {

struct Rosenbrock {
  int numParameters() const { return 2; }
  int numResiduals() const { return 2; }
  bool evaluate(const Eigen::VectorXd& x, Eigen::VectorXd& r, Eigen::MatrixXd* J) const {
    r(0) = 10.0 * (x(1) - x(0) * x(0));
    r(1) = 1.0 - x(0);
    if (J) *J << -20.0 * x(0), 10.0, -1.0, 0.0;
    return true;
  }
};

/// r = A x - b.
struct Linear {
  Eigen::MatrixXd A;
  Eigen::VectorXd b;
  int numParameters() const { return int(A.cols()); }
  int numResiduals() const { return int(A.rows()); }
  bool evaluate(const Eigen::VectorXd& x, Eigen::VectorXd& r, Eigen::MatrixXd* J) const {
    r = A * x - b;
    if (J) *J = A;
    return true;
  }
};

/// y = a exp(b t) + c, residuals whitened by sigma.
struct ExpFit {
  std::vector<double> t, y;
  double sigma = 1.0;
  int numParameters() const { return 3; }
  int numResiduals() const { return int(t.size()); }
  bool evaluate(const Eigen::VectorXd& x, Eigen::VectorXd& r, Eigen::MatrixXd* J) const {
    for (std::size_t i = 0; i < t.size(); ++i) {
      const double e = std::exp(x(1) * t[i]);
      r(Eigen::Index(i)) = (x(0) * e + x(2) - y[i]) / sigma;
      if (J) {
        (*J)(Eigen::Index(i), 0) = e / sigma;
        (*J)(Eigen::Index(i), 1) = x(0) * t[i] * e / sigma;
        (*J)(Eigen::Index(i), 2) = 1.0 / sigma;
      }
    }
    return true;
  }
};

/// 2D points p_i = centre + offsets, residual blocks of 2 (a point's distance to the model).
struct Translation2 {
  std::vector<Eigen::Vector2d> pts, offsets;
  int numParameters() const { return 2; }
  int numResiduals() const { return int(2 * pts.size()); }
  bool evaluate(const Eigen::VectorXd& x, Eigen::VectorXd& r, Eigen::MatrixXd* J) const {
    for (std::size_t i = 0; i < pts.size(); ++i) {
      r.segment<2>(Eigen::Index(2 * i)) = x.head<2>() + offsets[i] - pts[i];
      if (J) J->middleRows<2>(Eigen::Index(2 * i)) = Eigen::Matrix2d::Identity();
    }
    return true;
  }
};

/// A unit vector in R^3 (parameters on the sphere, updated by plus) fitted to noisy directions.
struct SphereMean {
  std::vector<Eigen::Vector3d> dirs;
  int numParameters() const { return 3; }
  int numResiduals() const { return int(3 * dirs.size()) + 1; }
  bool evaluate(const Eigen::VectorXd& x, Eigen::VectorXd& r, Eigen::MatrixXd* J) const {
    for (std::size_t i = 0; i < dirs.size(); ++i) {
      r.segment<3>(Eigen::Index(3 * i)) = x - dirs[i];
      if (J) J->middleRows<3>(Eigen::Index(3 * i)) = Eigen::Matrix3d::Identity();
    }
    r(r.size() - 1) = 0.0;  // the gauge row keeps A regular
    if (J) J->row(J->rows() - 1) = x.transpose();
    return true;
  }
  void plus(const Eigen::VectorXd& x, const Eigen::VectorXd& dx, Eigen::VectorXd& out) const {
    out = (x + dx).normalized();
  }
};

Eigen::Matrix3d rotationOf(const Eigen::Vector3d& w) {
  const double a = w.norm();
  return a > 0 ? Eigen::AngleAxisd(a, w / a).toRotationMatrix() : Eigen::Matrix3d::Identity();
}

Eigen::Matrix3d skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d m;
  m << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return m;
}

/// Mono KB4 calibration: 8 intrinsics, then per view a rotation vector and a translation
/// (rotations updated on the left, R <- exp(dw) R).
struct Kb4Calibration {
  std::vector<std::vector<Eigen::Vector2d>> img;
  std::vector<Eigen::Vector3d> obj;
  int views() const { return int(img.size()); }
  int numParameters() const { return 8 + 6 * views(); }
  int numResiduals() const { return 2 * int(obj.size()) * views(); }
  bool evaluate(const Eigen::VectorXd& x, Eigen::VectorXd& r, Eigen::MatrixXd* J) const {
    const KannalaBrandt4<double> cam(x.head<8>());
    if (J) J->setZero();
    Eigen::Index row = 0;
    for (int v = 0; v < views(); ++v) {
      const Eigen::Matrix3d R = rotationOf(x.segment<3>(8 + 6 * v));
      const Eigen::Vector3d t = x.segment<3>(11 + 6 * v);
      for (std::size_t i = 0; i < obj.size(); ++i, row += 2) {
        const Eigen::Vector3d Rp = R * obj[i];
        Eigen::Vector2d uv;
        Eigen::Matrix<double, 2, 3> Jp;
        Eigen::Matrix<double, 2, 8> Jk;
        if (!cam.project(Rp + t, uv, &Jp, &Jk)) return false;
        r.segment<2>(row) = uv - img[std::size_t(v)][i];
        if (J) {
          J->block<2, 8>(row, 0) = Jk;
          J->block<2, 3>(row, 8 + 6 * v) = -Jp * skew(Rp);
          J->block<2, 3>(row, 11 + 6 * v) = Jp;
        }
      }
    }
    return true;
  }
  void plus(const Eigen::VectorXd& x, const Eigen::VectorXd& dx, Eigen::VectorXd& out) const {
    out = x + dx;
    for (int v = 0; v < views(); ++v) {
      const Eigen::AngleAxisd aa(rotationOf(dx.segment<3>(8 + 6 * v)) *
                                 rotationOf(x.segment<3>(8 + 6 * v)));
      out.segment<3>(8 + 6 * v) = aa.angle() * aa.axis();
    }
  }
};

}  // namespace

TEST_CASE("LM: Rosenbrock's valley from (-1.2, 1)", "[optim]") {
  Eigen::VectorXd x(2);
  x << -1.2, 1.0;
  const LmSummary s = levenbergMarquardt(Rosenbrock{}, x);
  INFO("iterations " << s.iterations << ", cost " << s.final_cost);
  CHECK(s.converged());
  CHECK((x - Eigen::Vector2d(1, 1)).norm() <= 1e-8);
  CHECK(s.final_cost <= 1e-16);
  CHECK(s.initial_cost == Approx(0.5 * (4.4 * 4.4 + 2.2 * 2.2)));
}

TEST_CASE("LM: a linear problem reaches the normal-equation solution", "[optim]") {
  std::mt19937 rng(4);
  std::normal_distribution<double> nd;
  Linear p;
  p.A.resize(40, 5);
  p.b.resize(40);
  for (int i = 0; i < 40; ++i) {
    for (int j = 0; j < 5; ++j) p.A(i, j) = nd(rng);
    p.b(i) = nd(rng);
  }
  Eigen::VectorXd x = Eigen::VectorXd::Zero(5);
  const LmSummary s = levenbergMarquardt(p, x);
  const Eigen::MatrixXd AtA = p.A.transpose() * p.A;
  const Eigen::VectorXd ref = AtA.ldlt().solve(p.A.transpose() * p.b);
  CHECK(s.converged());
  CHECK((x - ref).norm() <= 1e-9 * ref.norm());
  // Covariance: (A^T A)^-1 exactly (unit noise), residual variance 2F / (m - n).
  REQUIRE(s.covariance.rows() == 5);
  const Eigen::MatrixXd cov_ref = AtA.inverse();
  CHECK((s.covariance - cov_ref).norm() <= 1e-9 * cov_ref.norm());
  CHECK(s.residual_variance == Approx((p.A * x - p.b).squaredNorm() / 35.0));
}

TEST_CASE("LM: exponential fit, covariance against Monte Carlo", "[optim]") {
  const Eigen::Vector3d truth(2.0, -0.7, 0.5);
  const double sigma = 0.02;
  std::mt19937 rng(11);
  std::normal_distribution<double> nd(0.0, sigma);
  ExpFit p;
  p.sigma = sigma;
  for (int i = 0; i < 30; ++i) p.t.push_back(0.1 * i);
  p.y.resize(p.t.size());
  std::vector<Eigen::Vector3d> sols;
  Eigen::MatrixXd predicted;
  for (int trial = 0; trial < 300; ++trial) {
    for (std::size_t i = 0; i < p.t.size(); ++i)
      p.y[i] = truth(0) * std::exp(truth(1) * p.t[i]) + truth(2) + nd(rng);
    Eigen::VectorXd x(3);
    x << 1.0, 0.0, 0.0;  // far from the truth
    const LmSummary s = levenbergMarquardt(p, x);
    REQUIRE(s.converged());
    sols.push_back(x);
    if (trial == 0) predicted = s.covariance;
  }
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& v : sols) mean += v;
  mean /= double(sols.size());
  Eigen::Matrix3d emp = Eigen::Matrix3d::Zero();
  for (const auto& v : sols) emp += (v - mean) * (v - mean).transpose();
  emp /= double(sols.size() - 1);
  for (int k = 0; k < 3; ++k) {
    INFO("parameter " << k << ": empirical sd " << std::sqrt(emp(k, k)) << ", predicted "
                      << std::sqrt(predicted(k, k)));
    CHECK(std::abs(mean(k) - truth(k)) <= 4.0 * std::sqrt(predicted(k, k) / 300.0) + 1e-12);
    CHECK(std::sqrt(emp(k, k)) == Approx(std::sqrt(predicted(k, k))).epsilon(0.12));
  }
}

TEST_CASE("LM: Huber and Cauchy losses reject gross outliers that pull least squares", "[optim]") {
  std::mt19937 rng(5);
  std::normal_distribution<double> nd(0.0, 0.05);
  std::uniform_real_distribution<double> ud(-1.0, 1.0), far(5.0, 20.0);
  Translation2 p;
  const Eigen::Vector2d truth(3.0, -2.0);
  for (int i = 0; i < 100; ++i) {
    const Eigen::Vector2d off(ud(rng), ud(rng));
    Eigen::Vector2d q = truth + off + Eigen::Vector2d(nd(rng), nd(rng));
    if (i % 5 == 0) q += Eigen::Vector2d(far(rng), far(rng));  // 20 % outliers, one side
    p.offsets.push_back(off);
    p.pts.push_back(q);
  }
  LmOptions o;
  o.block_size = 2;
  Eigen::VectorXd ls = Eigen::VectorXd::Zero(2), hu = ls, ca = ls;
  levenbergMarquardt(p, ls, o);
  const LmSummary sh = levenbergMarquardt(p, hu, o, HuberLoss{0.1});
  const LmSummary sc = levenbergMarquardt(p, ca, o, CauchyLoss{0.1});
  INFO("least squares " << ls.transpose() << ", Huber " << hu.transpose() << ", Cauchy "
                        << ca.transpose());
  CHECK((ls - truth).norm() > 2.0);
  CHECK(sh.converged());
  CHECK(sc.converged());
  CHECK((hu - truth).norm() <= 0.1);
  CHECK((ca - truth).norm() <= 0.02);
}

TEST_CASE("LM: parameters on a manifold through the problem's plus", "[optim]") {
  std::mt19937 rng(8);
  std::normal_distribution<double> nd(0.0, 0.05);
  SphereMean p;
  const Eigen::Vector3d truth = Eigen::Vector3d(1, 2, 2).normalized();
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (int i = 0; i < 50; ++i) {
    p.dirs.push_back((truth + Eigen::Vector3d(nd(rng), nd(rng), nd(rng))).normalized());
    sum += p.dirs.back();
  }
  Eigen::VectorXd x = Eigen::Vector3d(1, 0, 0);
  const LmSummary s = levenbergMarquardt(p, x);
  CHECK(s.converged());
  CHECK(std::abs(x.norm() - 1.0) <= 1e-12);
  // The constrained least-squares solution: the normalised mean direction.
  CHECK((x - sum.normalized()).norm() <= 1e-6);
}

TEST_CASE("LM: bad input gets a clear error", "[optim]") {
  Eigen::VectorXd x(3);
  x << 1, 2, 3;
  CHECK_THROWS_AS(levenbergMarquardt(Rosenbrock{}, x), InvalidArgument);  // size
  x.resize(2);
  x << std::numeric_limits<double>::quiet_NaN(), 1.0;
  CHECK_THROWS_AS(levenbergMarquardt(Rosenbrock{}, x), InvalidArgument);  // not finite
  x << 1.0, 1.0;
  LmOptions o;
  o.max_iterations = 0;
  CHECK_THROWS_AS(levenbergMarquardt(Rosenbrock{}, x, o), InvalidArgument);
  o = {};
  o.block_size = 3;  // 2 residuals are no whole block
  CHECK_THROWS_AS(levenbergMarquardt(Rosenbrock{}, x, o), InvalidArgument);
  Linear under;
  under.A = Eigen::MatrixXd::Ones(2, 3);
  under.b = Eigen::VectorXd::Ones(2);
  Eigen::VectorXd y = Eigen::VectorXd::Zero(3);
  CHECK_THROWS_AS(levenbergMarquardt(under, y), InvalidArgument);  // m < n
  // A problem that rejects its start.
  struct Refuses {
    int numParameters() const { return 1; }
    int numResiduals() const { return 1; }
    bool evaluate(const Eigen::VectorXd&, Eigen::VectorXd&, Eigen::MatrixXd*) const {
      return false;
    }
  };
  Eigen::VectorXd z = Eigen::VectorXd::Zero(1);
  CHECK_THROWS_AS(levenbergMarquardt(Refuses{}, z), InvalidArgument);
}

TEST_CASE("LM: OpenCV's fisheye calibration test (JY corners, KB4) from default initial values",
          "[optim][data]") {
  const auto dir = test::requireData("opencv_fisheye_jy");
  Kb4Calibration c;
  c.img = test::readOpenCvViews((dir / "left.xml").string());
  REQUIRE(c.img.size() == 34);
  for (int j = 0; j < 6; ++j)  // 8 x 6 corners, x fastest, 0.0244 m (stored as floats)
    for (int i = 0; i < 8; ++i)
      c.obj.emplace_back(double(float(i * 0.0244)), double(float(j * 0.0244)), 0.0);
  for (const auto& v : c.img) REQUIRE(v.size() == c.obj.size());
  // Initial values as OpenCV's: f = max(w, h) / pi, the image centre, no distortion; each pose
  // from the homography of the board to the rays of that camera.
  const double W = 1280, H = 800;
  Eigen::VectorXd x = Eigen::VectorXd::Zero(c.numParameters());
  x(0) = x(1) = std::max(W, H) / 3.14159265358979323846;
  x(2) = W / 2 - 0.5;
  x(3) = H / 2 - 0.5;
  const KannalaBrandt4<double> cam0(x.head<8>());
  for (int v = 0; v < c.views(); ++v) {
    Eigen::MatrixXd A(2 * c.obj.size(), 9);
    for (std::size_t i = 0; i < c.obj.size(); ++i) {
      Eigen::Vector3d ray;
      REQUIRE(cam0.unproject(c.img[std::size_t(v)][i], ray));
      const double u = ray.x() / ray.z(), w = ray.y() / ray.z();
      const double X = c.obj[i].x(), Y = c.obj[i].y();
      A.row(Eigen::Index(2 * i)) << X, Y, 1, 0, 0, 0, -u * X, -u * Y, -u;
      A.row(Eigen::Index(2 * i + 1)) << 0, 0, 0, X, Y, 1, -w * X, -w * Y, -w;
    }
    const Eigen::JacobiSVD<Eigen::MatrixXd> svd(A, Eigen::ComputeFullV);
    const Eigen::VectorXd h = svd.matrixV().col(8);
    Eigen::Matrix3d Hm;
    Hm << h(0), h(1), h(2), h(3), h(4), h(5), h(6), h(7), h(8);
    double lam = 1.0 / Hm.col(0).norm();
    if (Hm(2, 2) * lam < 0) lam = -lam;
    Eigen::Matrix3d R;
    R.col(0) = lam * Hm.col(0);
    R.col(1) = lam * Hm.col(1);
    R.col(2) = R.col(0).cross(R.col(1));
    const Eigen::JacobiSVD<Eigen::Matrix3d> s3(R, Eigen::ComputeFullU | Eigen::ComputeFullV);
    const Eigen::AngleAxisd aa(Eigen::Matrix3d(s3.matrixU() * s3.matrixV().transpose()));
    x.segment<3>(8 + 6 * v) = aa.angle() * aa.axis();
    x.segment<3>(11 + 6 * v) = lam * Hm.col(2);
  }
  LmOptions o;
  o.block_size = 2;
  o.max_iterations = 200;
  const LmSummary s = levenbergMarquardt(c, x, o);
  REQUIRE(s.converged());
  const double n = double(c.obj.size() * c.img.size());
  const double rms = std::sqrt(2.0 * s.final_cost / n);
  INFO("iterations " << s.iterations << ", rms " << rms);
  // OpenCV 4.6 fisheye::calibrate: rms 0.263782587133548 px.
  CHECK(std::abs(rms - 0.263782587133548) <= 1e-9);
  // OpenCV 5.x's expected K and D (its solver runs to convergence; 4.x stops after 20
  // iterations, 2-5e-5 relative from this minimum in D).
  const double K5[4] = {558.4780870585967, 560.5067667343917, 620.4585053962692, 381.9394122875291};
  const double D5[4] = {-0.00146136, -0.00329847, 0.00605742, -0.00374201};  // 6 digits given
  for (int k = 0; k < 4; ++k) {
    CHECK(std::abs(x(k) - K5[k]) <= 1e-7 * K5[k]);
    CHECK(std::abs(x(4 + k) - D5[k]) <= 2e-8);  // 6 digits given (rounding 5e-9) and 5e-6 relative
  }
  // Uncertainty: OpenCV 5.x's 3-sigma errors of f and c (from the residual standard deviation
  // and the parameter covariance).
  REQUIRE(s.covariance.rows() == c.numParameters());
  const double sd = std::sqrt(s.residual_variance);
  const double f3[4] = {1.34250246865020720, 1.36037536429654530, 0.92070526160049848,
                        0.84383585812851514};
  for (int k = 0; k < 4; ++k)
    CHECK(3.0 * sd * std::sqrt(s.covariance(k, k)) == Approx(f3[k]).epsilon(1e-5));
}
