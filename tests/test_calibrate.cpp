// Calibration (f6d/calib/calibrate.hpp): analytic Jacobians against central differences, the
// Schur-complement LM against the dense optim::levenbergMarquardt, synthetic ground truth
// (Equidistant on the paper's rig, KB4, double sphere, pinhole, mono) from the default initial
// values, 100 random rigs, OpenCV's fisheye JY data (mono and stereo KB4, the paper's
// Equidistant), outlier views, diagnostics and bad input.
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "calib_test_data.hpp"
#include "f6d/calib/calibrate.hpp"
#include "f6d/camera/double_sphere.hpp"
#include "f6d/camera/equidistant.hpp"
#include "f6d/camera/kannala_brandt4.hpp"
#include "f6d/camera/pinhole.hpp"
#include "f6d/optim/levenberg_marquardt.hpp"
#include "f6d/sim/rig.hpp"
#include "f6d/sim/scenes.hpp"
#include "test_support.hpp"

using namespace f6d;
using namespace f6d::calib;

namespace {

struct Synthetic {
  Board board;
  std::vector<CornerList> left, right;
  std::vector<Eigen::Isometry3d> T_left_board;
};

/// Projects the board corners of each pose with the true cameras (p_right = T_lr^-1 p_left),
/// keeps those in the domain and inside the image (1 px margin), adds N(0, sigma^2) noise.
template <class Model>
Synthetic observe(const Board& board, const Model& l, const Model& r, const Eigen::Isometry3d& T_lr,
                  Size size, const std::vector<Eigen::Isometry3d>& poses, double sigma,
                  std::mt19937& rng) {
  std::normal_distribution<double> nd(0.0, sigma);
  Synthetic s;
  s.board = board;
  s.T_left_board = poses;
  const Eigen::Isometry3d T_rl = T_lr.inverse();
  for (const auto& T : poses) {
    CornerList cl, cr;
    for (int k = 0; k < board.cornerCount(); ++k) {
      const Eigen::Vector3d pl = T * board.points[std::size_t(k)];
      for (int c = 0; c < 2; ++c) {
        const Model& cam = c == 0 ? l : r;
        const Eigen::Vector3d p = c == 0 ? pl : Eigen::Vector3d(T_rl * pl);
        Eigen::Vector2d uv;
        if (p.z() < 0.05 * p.norm() && std::string(Model::kName) == "pinhole") continue;
        if (!cam.project(p, uv)) continue;
        if (uv.x() < 1 || uv.y() < 1 || uv.x() > size.width - 2 || uv.y() > size.height - 2)
          continue;
        uv += Eigen::Vector2d(nd(rng), nd(rng));
        (c == 0 ? cl : cr).push_back({k, uv, {}});
      }
    }
    s.left.push_back(cl);
    s.right.push_back(cr);
  }
  return s;
}

/// Board poses of the simulator's calibration sequence for a rig (board 8 x 8 inner corners).
template <class Model>
std::vector<Eigen::Isometry3d> sequencePoses(const StereoRig<Model>& rig, int poses,
                                             double min_d = 1.1, double max_d = 2.0,
                                             double max_tilt = sim::deg(40)) {
  sim::CalibrationOptions o;
  o.max_tilt = max_tilt;
  o.poses = poses;
  o.min_distance = min_d;
  o.max_distance = max_d;
  return sim::calibrationSequence(rig, o).T_left_board;
}

Board simBoard() {
  const sim::ChessboardSpec spec;
  return Board(spec.innerRows(), spec.innerCols(), spec.square);
}

/// RMS over a grid of the left camera's pixels of |P_est(ray_true) - pixel| and the RMS of the
/// predicted uncertainty there.
template <class Model>
std::pair<double, double> projectionErrorVsPredicted(const Calibration<Model>& cal,
                                                     const Model& truth, int camera, int step) {
  const Model& est = camera == 0 ? cal.left : cal.right;
  const Image<float> pred = projectionUncertainty(cal, camera, step);
  double se = 0, sp = 0, n = 0;
  for (int j = 0; j < pred.height(); ++j)
    for (int i = 0; i < pred.width(); ++i) {
      if (!std::isfinite(pred(i, j))) continue;
      const Eigen::Vector2d px = gridPixel(i, j, step);
      Eigen::Vector3d ray;
      Eigen::Vector2d uv;
      if (!truth.unproject(px, ray) || !est.project(ray, uv)) continue;
      se += (uv - px).squaredNorm();
      sp += double(pred(i, j)) * double(pred(i, j));
      n += 1;
    }
  return {std::sqrt(se / n), std::sqrt(sp / n)};
}

double rotationAngle(const Eigen::Matrix3d& R) {
  return Eigen::AngleAxisd(R).angle();
}

}  // namespace

TEST_CASE("calib: analytic Jacobians equal central differences (stereo, all models)", "[calib]") {
  std::mt19937 rng(3);
  const auto check = [&](auto model_l, auto model_r) {
    using Model = decltype(model_l);
    const sim::DefaultRigOptions ro{0.5};
    const auto eq = sim::defaultRig(ro);
    const auto poses = sequencePoses(eq, 4);
    Eigen::Isometry3d T_lr = eq.T_left_right;
    const Synthetic s = observe(simBoard(), model_l, model_r, T_lr, eq.image_size, poses, 0.1, rng);
    std::vector<std::vector<calib::detail::Obs>> ol, orr;
    for (std::size_t v = 0; v < poses.size(); ++v) {
      ol.push_back(calib::detail::convertViews(s.board, {s.left[v]}, "left")[0]);
      orr.push_back(calib::detail::convertViews(s.board, {s.right[v]}, "right")[0]);
    }
    // One corner with a covariance (whitened residual).
    ol[0][0].sqrt_info << 2.0, 0.0, 0.3, 1.5;
    ol[0][0].whitened = true;
    const CalibrationProblem<Model> P(s.board, ol, orr, model_l, model_r, 2);
    Eigen::VectorXd x(P.numParameters());
    const int N = Model::N, G = P.numGlobal();
    x.head(N) = model_l.params();
    x.segment(N, N) = model_r.params();
    x.segment<3>(2 * N) = Eigen::Vector3d(0.01, -0.02, 0.015);
    x.segment<3>(2 * N + 3) = T_lr.translation();
    for (std::size_t v = 0; v < poses.size(); ++v) {
      x.segment<3>(G + 6 * Eigen::Index(v)) = calib::detail::logSo3(poses[v].linear());
      x.segment<3>(G + 6 * Eigen::Index(v) + 3) = poses[v].translation();
    }
    const int m = P.numResiduals(), n = P.numParameters();
    Eigen::VectorXd r(m), rp(m), rm(m), xp(n), xm(n);
    Eigen::MatrixXd J(m, n);
    REQUIRE(P.evaluate(x, r, &J));
    double worst = 0;
    for (int k = 0; k < n; ++k) {
      const double h = 1e-6 * std::max(1.0, std::abs(x(k)));
      Eigen::VectorXd d = Eigen::VectorXd::Zero(n);
      d(k) = h;
      P.plus(x, d, xp);
      P.plus(x, -d, xm);
      REQUIRE(P.evaluate(xp, rp, nullptr));
      REQUIRE(P.evaluate(xm, rm, nullptr));
      const Eigen::VectorXd fd = (rp - rm) / (2 * h);
      const double err = (fd - J.col(k)).norm() / std::max(1.0, J.col(k).norm());
      worst = std::max(worst, err);
    }
    INFO(Model::kName << ": worst relative column error " << worst);
    CHECK(worst <= 1e-6);
  };
  Equidistant<double>::VecN pe;
  pe << 250, 252, 406, 308, -0.008, 0.0004, 1e-5, 1e-4, -5e-5;
  check(Equidistant<double>(pe), Equidistant<double>(pe * 1.01));
  KannalaBrandt4<double>::VecN pk;
  pk << 250, 252, 406, 308, 0.01, -0.002, 0.0005, -0.0001;
  check(KannalaBrandt4<double>(pk), KannalaBrandt4<double>(pk));
  DoubleSphere<double>::VecN pd;
  pd << 200, 201, 406, 308, -0.15, 0.58;
  check(DoubleSphere<double>(pd), DoubleSphere<double>(pd));
}

TEST_CASE("calib: the Schur-complement LM equals the dense optim::levenbergMarquardt", "[calib]") {
  std::mt19937 rng(5);
  const auto rig = sim::defaultRig(sim::DefaultRigOptions{0.5});
  const auto poses = sequencePoses(rig, 6);
  const Synthetic s =
      observe(simBoard(), rig.left, rig.right, rig.T_left_right, rig.image_size, poses, 0.2, rng);
  std::vector<std::vector<calib::detail::Obs>> ol = calib::detail::convertViews(s.board, s.left,
                                                                                "left"),
                                               orr = calib::detail::convertViews(s.board, s.right,
                                                                                 "right");
  const CalibrationProblem<Equidistant<double>> P(s.board, ol, orr, rig.left, rig.right, 2);
  const int N = 9, G = P.numGlobal();
  Eigen::VectorXd x0(P.numParameters());
  x0.head(N) = rig.left.params();
  x0.segment(N, N) = rig.right.params();
  x0(0) *= 1.03;
  x0(N + 1) *= 0.98;
  x0.segment<3>(2 * N).setZero();
  x0.segment<3>(2 * N + 3) = rig.T_left_right.translation() * 1.05;
  for (std::size_t v = 0; v < poses.size(); ++v) {
    x0.segment<3>(G + 6 * Eigen::Index(v)) =
        calib::detail::logSo3(poses[v].linear()) + Eigen::Vector3d(0.01, -0.01, 0.005);
    x0.segment<3>(G + 6 * Eigen::Index(v) + 3) = poses[v].translation() * 1.02;
  }
  SchurOptions so;
  so.eps_gradient = 1e-13;
  so.eps_step = 1e-15;
  so.eps_cost = 0;
  so.max_iterations = 200;
  Eigen::VectorXd xs = x0, xd = x0;
  const SchurSummary ss = schurLevenbergMarquardt(P, xs, so);
  optim::LmOptions lo;
  lo.block_size = 2;
  lo.eps_gradient = 1e-13;
  lo.eps_step = 1e-15;
  lo.eps_cost = 0;
  lo.max_iterations = 200;
  const optim::LmSummary sd = optim::levenbergMarquardt(P, xd, lo);
  INFO("Schur " << ss.iterations << " it, cost " << ss.final_cost << "; dense " << sd.iterations
                << " it, cost " << sd.final_cost);
  CHECK(ss.converged());
  CHECK(sd.converged());
  CHECK(std::abs(ss.initial_cost - sd.initial_cost) <= 1e-12 * sd.initial_cost);
  CHECK(std::abs(ss.final_cost - sd.final_cost) <= 1e-10 * sd.final_cost);
  const double dx = (xs - xd).cwiseAbs().cwiseQuotient(xd.cwiseAbs().cwiseMax(1.0)).maxCoeff();
  INFO("max relative parameter difference " << dx);
  CHECK(dx <= 1e-8);
  // The covariance of the global block: the leading block of the dense A^-1.
  REQUIRE(ss.global_inverse.rows() == G);
  REQUIRE(sd.covariance.rows() == P.numParameters());
  const Eigen::MatrixXd dense = sd.covariance.topLeftCorner(G, G);
  CHECK((ss.global_inverse - dense).norm() <= 1e-6 * dense.norm());
}

TEST_CASE("calib: paper's rig (Equidistant stereo), 0.1 px noise, from the default initial values",
          "[calib]") {
  const double sigma = 0.1;
  std::mt19937 rng(11);
  const auto rig = sim::defaultRig();
  const auto poses = sequencePoses(rig, 25);
  const Synthetic s =
      observe(simBoard(), rig.left, rig.right, rig.T_left_right, rig.image_size, poses, sigma, rng);
  CalibrationOptions o;
  o.image_size = rig.image_size;
  o.nominal_focal_px = nominalFocalPx(2.4, 4.65);  // 516 px: a 2.4 mm lens, 4.65 um pixels
  o.nominal_baseline = 0.5;
  Equidistant<double> proto(Equidistant<double>().params(), sim::deg(125));
  const auto t0 = std::chrono::steady_clock::now();
  const auto cal = calibrateStereo(s.board, s.left, s.right, o, proto);
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const double ferr = std::max(
      {std::abs(cal.left.fx() - rig.left.fx()), std::abs(cal.left.fy() - rig.left.fy()),
       std::abs(cal.right.fx() - rig.right.fx()), std::abs(cal.right.fy() - rig.right.fy())});
  const double berr =
      std::abs(cal.T_left_right.translation().norm() - rig.baseline()) / rig.baseline();
  // rms is per corner (OpenCV's convention: sqrt(sum |r|^2 / corners)), so the floor of 2D
  // noise of sigma per axis is sqrt(2) sigma sqrt(1 - p / m).
  const double floor = std::sqrt(2.0) * sigma *
                       std::sqrt(1.0 - double(cal.num_parameters) / double(cal.num_residuals));
  const auto [el, pl] = projectionErrorVsPredicted(cal, rig.left, 0, 16);
  const auto [er, pr] = projectionErrorVsPredicted(cal, rig.right, 1, 16);
  std::printf(
      "[calib] paper rig Equidistant stereo: %d it (%.2f s), focal error %.4f px, baseline error "
      "%.4f %%, rms %.5f vs floor %.5f (ratio %.4f), rotation error %.2e rad, projection error "
      "left %.4f px vs predicted %.4f, right %.4f vs %.4f\n",
      cal.iterations, secs, ferr, 100 * berr, cal.rms, floor, cal.rms / floor,
      rotationAngle(cal.T_left_right.linear().transpose() * rig.T_left_right.linear()), el, pl, er,
      pr);
  CHECK(cal.converged);
  CHECK(ferr <= 0.1);
  CHECK(berr <= 1e-3);
  CHECK(std::abs(cal.rms / floor - 1.0) <= 0.05);
  CHECK(el <= 2.0 * pl);
  CHECK(el >= 0.5 * pl);
  CHECK(er <= 2.0 * pr);
  CHECK(er >= 0.5 * pr);
  CHECK(cal.outlier_views.empty());
  REQUIRE(cal.names.size() == std::size_t(2 * 9 + 6));
  CHECK(cal.names[0] == "left.fx");
  CHECK(cal.names[9 + 4] == "right.k1");
  CHECK(cal.names[23] == "T_left_right.tz");
  CHECK((cal.sd.array() > 0).all());
  // Coverage: every corner counted once.
  const Image<float> cov = coverage(s.left, rig.image_size, 64);
  double total = 0;
  std::size_t corners = 0;
  for (int j = 0; j < cov.height(); ++j)
    for (int i = 0; i < cov.width(); ++i) total += cov(i, j);
  for (const auto& v : s.left) corners += v.size();
  CHECK(total == double(corners));
}

TEST_CASE("calib: KB4, double sphere and pinhole stereo, Equidistant mono, 0.1 px noise",
          "[calib]") {
  const double sigma = 0.1;
  const auto run = [&](auto l, auto r, Size size, double nominal_f, bool mono, double min_d,
                       double max_d, int views) {
    using Model = decltype(l);
    std::mt19937 rng(17);
    Eigen::Isometry3d T_lr = Eigen::Isometry3d::Identity();
    T_lr.linear() = (Eigen::AngleAxisd(0.01, Eigen::Vector3d::UnitY()) *
                     Eigen::AngleAxisd(-0.005, Eigen::Vector3d::UnitX()))
                        .toRotationMatrix();
    T_lr.translation() = Eigen::Vector3d(0.3, 0.004, -0.002);
    const StereoRig<Model> rig(l, r, size, T_lr);
    const auto poses = sequencePoses(rig, views, min_d, max_d, sim::deg(60));
    const Synthetic s = observe(simBoard(), l, r, T_lr, size, poses, sigma, rng);
    CalibrationOptions o;
    o.image_size = size;
    o.nominal_focal_px = nominal_f;
    o.nominal_baseline = 0.3;
    const auto cal = mono ? calibrateMono(s.board, s.left, o, l)
                          : calibrateStereo(s.board, s.left, s.right, o, l);
    double ferr = std::max(std::abs(cal.left.params()[0] - l.params()[0]),
                           std::abs(cal.left.params()[1] - l.params()[1]));
    if (!mono)
      ferr = std::max({ferr, std::abs(cal.right.params()[0] - r.params()[0]),
                       std::abs(cal.right.params()[1] - r.params()[1])});
    const double berr =
        mono ? 0.0
             : std::abs(cal.T_left_right.translation().norm() - T_lr.translation().norm()) /
                   T_lr.translation().norm();
    const double floor = std::sqrt(2.0) * sigma *
                         std::sqrt(1.0 - double(cal.num_parameters) / double(cal.num_residuals));
    const auto [el, pl] = projectionErrorVsPredicted(cal, l, 0, 16);
    std::printf(
        "[calib] %s %s: %d it, focal error %.4f px (sd %.4f), baseline error %.4f %%, rms "
        "%.5f vs floor %.5f (ratio %.4f), projection error %.4f px vs predicted %.4f\n",
        Model::kName, mono ? "mono" : "stereo", cal.iterations, ferr, cal.sd(0), 100 * berr,
        cal.rms, floor, cal.rms / floor, el, pl);
    INFO(Model::kName << (mono ? " mono" : " stereo"));
    CHECK(cal.converged);
    // 0.1 px, or 3 standard deviations where the geometry does not determine the focal length
    // that well (the double sphere's fx trades off against xi; the narrow pinhole).
    double sd_f = std::max(cal.sd(0), cal.sd(1));
    if (!mono) sd_f = std::max({sd_f, cal.sd(Model::N), cal.sd(Model::N + 1)});
    CHECK(ferr <= std::max(0.1, 3.0 * sd_f));
    CHECK(berr <= 1e-3);
    CHECK(std::abs(cal.rms / floor - 1.0) <= 0.05);
    CHECK(el <= 2.0 * pl);
    CHECK(el >= 0.5 * pl);
  };
  const Size fish{1280, 960};
  KannalaBrandt4<double>::VecN pk;
  pk << 330, 331, 641, 478, 0.02, -0.005, 0.001, -0.0002;
  KannalaBrandt4<double>::VecN pk2;
  pk2 << 328, 329.5, 637, 483, 0.015, -0.004, 0.0008, -0.0001;
  run(KannalaBrandt4<double>(pk), KannalaBrandt4<double>(pk2), fish, 320, false, 0.7, 1.4, 64);
  DoubleSphere<double>::VecN pd;
  pd << 300, 301, 641, 478, -0.18, 0.59;
  DoubleSphere<double>::VecN pd2;
  pd2 << 298, 299, 636, 484, -0.2, 0.6;
  run(DoubleSphere<double>(pd), DoubleSphere<double>(pd2), fish, 360, false, 0.7, 1.4, 144);
  Pinhole<double>::VecN pp, pp2;
  pp << 800, 801, 321, 239;
  pp2 << 805, 804, 318, 243;
  run(Pinhole<double>(pp), Pinhole<double>(pp2), Size{640, 480}, 780, false, 1.2, 2.0, 144);
  Equidistant<double>::VecN pe;
  pe << 320, 321, 641, 478, -0.01, 0.0005, 0.0, 1e-4, -5e-5;
  run(Equidistant<double>(pe), Equidistant<double>(pe), fish, 330, true, 0.7, 1.4, 64);
}

TEST_CASE("calib: 100 random rigs converge from the default initial values", "[calib]") {
  std::mt19937 rng(2026);
  std::uniform_real_distribution<double> U(0.0, 1.0);
  const auto uni = [&](double a, double b) { return a + (b - a) * U(rng); };
  const Size size{1024, 768};
  const Board board(7, 9, 0.05);
  int ok = 0;
  double worst_f = 0, worst_b = 0, worst_ratio = 0;
  int total_it = 0;
  const auto t0 = std::chrono::steady_clock::now();
  for (int trial = 0; trial < 100; ++trial) {
    const double f = uni(200, 800);
    auto lens = [&]() {
      Equidistant<double>::VecN p;
      const double fy = f * uni(0.995, 1.005);
      p << f * uni(0.98, 1.02), fy, 0.5 * (size.width - 1) + uni(-20, 20),
          0.5 * (size.height - 1) + uni(-20, 20), uni(-0.03, 0.03), uni(-0.003, 0.003),
          uni(-3e-4, 3e-4), uni(-5e-4, 5e-4), uni(-5e-4, 5e-4);
      return Equidistant<double>(p);
    };
    const Equidistant<double> l = lens(), r = lens();
    const double b = uni(0.1, 1.0);
    // Mounting: converging / diverging up to 3 degrees, pitch and roll up to 2 degrees.
    Eigen::Isometry3d T_lr = Eigen::Isometry3d::Identity();
    T_lr.linear() = (Eigen::AngleAxisd(sim::deg(uni(-3, 3)), Eigen::Vector3d::UnitY()) *
                     Eigen::AngleAxisd(sim::deg(uni(-2, 2)), Eigen::Vector3d::UnitX()) *
                     Eigen::AngleAxisd(sim::deg(uni(-2, 2)), Eigen::Vector3d::UnitZ()))
                        .toRotationMatrix();
    T_lr.translation() = Eigen::Vector3d(b, uni(-0.01, 0.01) * b, uni(-0.01, 0.01) * b);
    // Board poses: centres over the overlap of both images, 0.5 to 1.5 m plus the baseline.
    const int views = 15 + int(U(rng) * 6);
    std::vector<Eigen::Isometry3d> poses;
    const double fov = std::min(1.5, 0.45 * size.width / f);  // half-angle of the spread (rad)
    while (int(poses.size()) < views) {
      const double az = uni(-fov, fov), el = uni(-0.75 * fov, 0.75 * fov);
      const Eigen::Vector3d d =
          Eigen::Vector3d(std::sin(az) * std::cos(el), std::sin(el), std::cos(az) * std::cos(el))
              .normalized();
      const Eigen::Vector3d centre = d * uni(0.5, 1.5) * (1.0 + b) + Eigen::Vector3d(b / 2, 0, 0);
      Eigen::Vector3d x = Eigen::Vector3d::UnitX() - Eigen::Vector3d::UnitX().dot(d) * d;
      x.normalize();
      Eigen::Matrix3d R0;
      R0.col(0) = x;
      R0.col(1) = d.cross(x);
      R0.col(2) = d;
      const double tilt = sim::deg(uni(10, 40)), axis = uni(0, 2 * sim::kPi);
      const Eigen::Matrix3d R =
          R0 *
          Eigen::AngleAxisd(tilt, Eigen::Vector3d(std::cos(axis), std::sin(axis), 0))
              .toRotationMatrix() *
          Eigen::AngleAxisd(sim::deg(uni(-20, 20)), Eigen::Vector3d::UnitZ()).toRotationMatrix();
      Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
      T.linear() = R;
      T.translation() = centre - R * Eigen::Vector3d(0.5 * 8 * 0.05, 0.5 * 6 * 0.05, 0);
      poses.push_back(T);
    }
    const Synthetic s = observe(board, l, r, T_lr, size, poses, 0.1, rng);
    // Keep views that both cameras see at least partially (>= 8 corners in one of them).
    Synthetic k;
    k.board = board;
    for (std::size_t v = 0; v < s.left.size(); ++v)
      if (s.left[v].size() >= 8 || s.right[v].size() >= 8) {
        k.left.push_back(s.left[v]);
        k.right.push_back(s.right[v]);
      }
    CalibrationOptions o;
    o.image_size = size;
    o.nominal_focal_px = f * uni(0.95, 1.05);
    o.nominal_baseline = b * uni(0.9, 1.1);
    bool good = false;
    std::string why;
    try {
      const auto cal = calibrateStereo<Equidistant<double>>(board, k.left, k.right, o);
      const double ferr =
          std::max(std::abs(cal.left.fx() - l.fx()), std::abs(cal.right.fx() - r.fx()));
      const double berr = std::abs(cal.T_left_right.translation().norm() - b) / b;
      const double ratio = cal.rms / (std::sqrt(2.0) * 0.1);  // per-corner rms of 2D noise
      worst_f = std::max(worst_f, ferr);
      worst_b = std::max(worst_b, berr);
      worst_ratio = std::max(worst_ratio, ratio);
      total_it += cal.iterations;
      good = cal.converged && ferr <= 1.0 && berr <= 0.01 && ratio <= 1.1;
      if (!good && std::getenv("F6D_CALIB_DEBUG")) {
        for (std::size_t v = 0; v < k.left.size(); ++v)
          std::printf("  view %zu: %zu + %zu corners, rms %.3f %.3f\n", v, k.left[v].size(),
                      k.right[v].size(), cal.view_rms[0][v], cal.view_rms[1][v]);
        std::printf("  initial cost %g, iterations %d, stop %d\n", cal.initial_cost, cal.iterations,
                    int(cal.stop));
      }
      if (!good)
        why = "converged " + std::to_string(cal.converged) + " ferr " + std::to_string(ferr) +
              " berr " + std::to_string(berr) + " rms " + std::to_string(cal.rms);
    } catch (const Error& e) {
      why = e.what();
    }
    if (good)
      ++ok;
    else
      std::printf("[calib] random rig %d (f %.0f, b %.2f, %zu views) failed: %s\n", trial, f, b,
                  k.left.size(), why.c_str());
  }
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::printf(
      "[calib] random rigs: %d / 100 converged (worst focal error %.4f px, baseline %.4f "
      "%%, rms / sigma %.3f; %d iterations in all; %.2f s)\n",
      ok, worst_f, 100 * worst_b, worst_ratio, total_it, secs);
  CHECK(ok == 100);
}

TEST_CASE("calib: outlier view flagged, dropped on request; cross-validation", "[calib]") {
  std::mt19937 rng(23);
  const auto rig = sim::defaultRig(sim::DefaultRigOptions{0.5});
  const auto poses = sequencePoses(rig, 16);
  Synthetic s =
      observe(simBoard(), rig.left, rig.right, rig.T_left_right, rig.image_size, poses, 0.1, rng);
  std::uniform_real_distribution<double> ang(0, 2 * sim::kPi);
  const int bad = 5;
  for (auto* list : {&s.left[bad], &s.right[bad]})
    for (Corner& c : *list) {
      const double a = ang(rng);
      c.uv += 3.0 * Eigen::Vector2d(std::cos(a), std::sin(a));
    }
  CalibrationOptions o;
  o.image_size = rig.image_size;
  o.nominal_focal_px = 250;
  o.nominal_baseline = 0.5;
  const auto flagged = calibrateStereo<Equidistant<double>>(s.board, s.left, s.right, o);
  REQUIRE(flagged.outlier_views == std::vector<int>{bad});
  CHECK(flagged.dropped_views.empty());
  CHECK(flagged.view_rms_both[bad] > 2.0);
  o.drop_outliers = true;
  const auto dropped = calibrateStereo<Equidistant<double>>(s.board, s.left, s.right, o);
  CHECK(dropped.dropped_views == std::vector<int>{bad});
  CHECK(dropped.used[bad] == 0);
  CHECK(dropped.rms <= 0.15);  // per corner: sqrt(2) 0.1 px
  CHECK(dropped.converged);
  CHECK(std::abs(dropped.left.fx() - rig.left.fx()) <= 0.2);
  // Huber loss also survives the outlier view without dropping it.
  o.drop_outliers = false;
  o.loss = Loss::kHuber;
  o.loss_scale = 0.3;
  const auto huber = calibrateStereo<Equidistant<double>>(s.board, s.left, s.right, o);
  CHECK(std::abs(huber.left.fx() - rig.left.fx()) <= 0.3);
  CHECK(std::abs(huber.T_left_right.translation().norm() - 0.5) <= 0.002);
  o.loss = Loss::kCauchy;
  const auto cauchy = calibrateStereo<Equidistant<double>>(s.board, s.left, s.right, o);
  CHECK(std::abs(cauchy.left.fx() - rig.left.fx()) <= 0.2);
  CHECK(std::abs(cauchy.T_left_right.translation().norm() - 0.5) <= 0.002);

  // Cross-validation on clean data: the halves' difference is of the predicted size.
  s = observe(simBoard(), rig.left, rig.right, rig.T_left_right, rig.image_size, poses, 0.1, rng);
  o.loss = Loss::kSquared;
  const auto cv = crossValidate(s.board, s.left, s.right, o, 16, Equidistant<double>());
  std::printf(
      "[calib] cross-validation: rms difference left %.4f px (predicted %.4f), right %.4f "
      "(predicted %.4f)\n",
      cv.rms_difference[0], cv.rms_predicted[0], cv.rms_difference[1], cv.rms_predicted[1]);
  for (int c = 0; c < 2; ++c) {
    CHECK(cv.rms_difference[std::size_t(c)] <= 2.5 * cv.rms_predicted[std::size_t(c)]);
    CHECK(cv.rms_difference[std::size_t(c)] >= 0.3 * cv.rms_predicted[std::size_t(c)]);
  }
  CHECK(cv.difference[0].width() == (rig.image_size.width + 15) / 16);
}

TEST_CASE("calib: bad input gets a clear error", "[calib]") {
  const Board board(4, 5, 0.1);
  CalibrationOptions o;
  o.image_size = Size{640, 480};
  o.nominal_focal_px = 300;
  std::vector<CornerList> none;
  CHECK_THROWS_WITH(calibrateMono<Pinhole<double>>(board, none, o), Catch::Contains("no views"));
  CornerList full;
  for (int k = 0; k < 20; ++k) full.push_back({k, Eigen::Vector2d(100 + 10 * k, 200), {}});
  std::vector<CornerList> one{full};
  CHECK_THROWS_WITH(calibrateMono<Pinhole<double>>(board, one, o), Catch::Contains("at least 2"));
  std::vector<CornerList> two{full, full}, three{full, full, full};
  CHECK_THROWS_WITH(calibrateStereo<Pinhole<double>>(board, two, three, o),
                    Catch::Contains("2 left views but 3 right views"));
  std::vector<CornerList> bad_index = two;
  bad_index[1][3].index = 20;
  CHECK_THROWS_WITH(calibrateMono<Pinhole<double>>(board, bad_index, o),
                    Catch::Contains("index 20 out of range"));
  std::vector<CornerList> nan_px = two;
  nan_px[0][2].uv.x() = std::numeric_limits<double>::quiet_NaN();
  CHECK_THROWS_WITH(calibrateMono<Pinhole<double>>(board, nan_px, o),
                    Catch::Contains("non-finite pixel"));
  std::vector<CornerList> dup = two;
  dup[0][2].index = 1;
  CHECK_THROWS_WITH(calibrateMono<Pinhole<double>>(board, dup, o),
                    Catch::Contains("observed twice"));
  std::vector<CornerList> few{CornerList(full.begin(), full.begin() + 5),
                              CornerList(full.begin(), full.begin() + 5)};
  CHECK_THROWS_WITH(calibrateMono<Equidistant<double>>(board, few, o),
                    Catch::Contains("too few for"));
  std::vector<CornerList> three_corners = two;
  three_corners[1].resize(3);
  CHECK_THROWS_WITH(calibrateMono<Pinhole<double>>(board, three_corners, o),
                    Catch::Contains("fewer than 4 corners"));
  std::vector<CornerList> bad_cov = two;
  bad_cov[0][0].covariance = Eigen::Matrix2d::Identity() * -1.0;
  CHECK_THROWS_WITH(calibrateMono<Pinhole<double>>(board, bad_cov, o),
                    Catch::Contains("not positive definite"));
  CalibrationOptions no_size = o;
  no_size.image_size = Size{};
  CHECK_THROWS_AS(calibrateMono<Pinhole<double>>(board, two, no_size), InvalidArgument);
  CalibrationOptions no_focal = o;
  no_focal.nominal_focal_px = 0;
  CHECK_THROWS_WITH(calibrateMono<Pinhole<double>>(board, two, no_focal),
                    Catch::Contains("nominal_focal_px"));
  CHECK_THROWS_AS(nominalFocalPx(-1, 3), InvalidArgument);
  CHECK(nominalFocalPx(2.4, 4.8) == Approx(500));
  CHECK_THROWS_AS(Board(1, 5, 0.1), InvalidArgument);
}

namespace {

struct JyData {
  Board board;
  std::vector<CornerList> left, right;
};

JyData loadJy() {
  const auto dir = test::requireData("opencv_fisheye_jy");
  JyData d;
  std::vector<Eigen::Vector3d> pts;
  for (int j = 0; j < 6; ++j)  // 8 x 6 corners, x fastest, 0.0244 m (stored as floats)
    for (int i = 0; i < 8; ++i)
      pts.emplace_back(double(float(i * 0.0244)), double(float(j * 0.0244)), 0.0);
  d.board = Board::fromPoints(6, 8, pts);
  for (int c = 0; c < 2; ++c) {
    const auto views = test::readOpenCvViews((dir / (c == 0 ? "left.xml" : "right.xml")).string());
    REQUIRE(views.size() == 34);
    for (const auto& v : views) {
      REQUIRE(v.size() == 48);
      CornerList cl;
      for (int k = 0; k < 48; ++k) cl.push_back({k, v[std::size_t(k)], {}});
      (c == 0 ? d.left : d.right).push_back(cl);
    }
  }
  return d;
}

CalibrationOptions jyOptions() {
  CalibrationOptions o;
  o.image_size = Size{1280, 800};
  o.init = InitMethod::kFromBoards;
  o.nominal_focal_px = 1280 / 3.14159265358979323846;  // OpenCV's initial value
  o.max_iterations = 300;
  o.eps_gradient = 1e-12;
  o.eps_cost = 1e-16;
  return o;
}

}  // namespace

TEST_CASE("calib: OpenCV fisheye JY data, mono KB4 (left)", "[calib][data]") {
  const JyData d = loadJy();
  const auto cal = calibrateMono<KannalaBrandt4<double>>(d.board, d.left, jyOptions());
  const double K5[4] = {558.4780870585967, 560.5067667343917, 620.4585053962692, 381.9394122875291};
  const double D5[4] = {-0.00146136, -0.00329847, 0.00605742, -0.00374201};  // 6 digits given
  const double K4[4] = {558.478087865323, 560.506767351568, 620.458515360843, 381.939424848348};
  const double D4[4] = {-0.0014613319981768, -0.00329861110580401, 0.00605760088590183,
                        -0.00374209380722371};
  double kr = 0, dr5 = 0, da5 = 0, kr4 = 0, dr4 = 0;
  for (int k = 0; k < 4; ++k) {
    kr = std::max(kr, std::abs(cal.left.params()[k] - K5[k]) / K5[k]);
    kr4 = std::max(kr4, std::abs(cal.left.params()[k] - K4[k]) / K4[k]);
    da5 = std::max(da5, std::abs(cal.left.params()[4 + k] - D5[k]));
    dr5 = std::max(dr5, std::abs(cal.left.params()[4 + k] - D5[k]) / std::abs(D5[k]));
    dr4 = std::max(dr4, std::abs(cal.left.params()[4 + k] - D4[k]) / std::abs(D4[k]));
  }
  std::printf(
      "[calib] JY mono KB4: rms %.12f (OpenCV 0.263782587133548), %d it; K rel. error "
      "vs 5.x %.2e (vs 4.x %.2e), D abs. error vs 5.x (6 digits) %.2e (rel. %.2e; vs 4.x "
      "rel. %.2e); 3 sd of fx %.6f (OpenCV 5.x 1.342502)\n",
      cal.rms, cal.iterations, kr, kr4, da5, dr5, dr4, 3 * cal.sd(0));
  CHECK(cal.converged);
  CHECK(std::abs(cal.rms - 0.263782587133548) <= 1e-9);
  CHECK(kr <= 1e-6);
  CHECK(da5 <= 2e-8);
  CHECK(3 * cal.sd(0) == Approx(1.34250246865020720).epsilon(1e-4));
  CHECK(3 * cal.sd(2) == Approx(0.92070526160049848).epsilon(1e-4));
  // The same minimum with the focal length found by the 1-D scan.
  CalibrationOptions scan = jyOptions();
  scan.nominal_focal_px = 0;
  const auto cs = calibrateMono<KannalaBrandt4<double>>(d.board, d.left, scan);
  CHECK((cs.values - cal.values).cwiseAbs().maxCoeff() <= 1e-6);
}

TEST_CASE("calib: OpenCV fisheye JY data, stereo KB4 and the paper's Equidistant",
          "[calib][data]") {
  const JyData d = loadJy();
  const auto cal = calibrateStereo<KannalaBrandt4<double>>(d.board, d.left, d.right, jyOptions());
  Eigen::Matrix3d R_cv;  // OpenCV's R maps left to right coordinates: R = R_lr^T
  R_cv << 0.9975587205950972, 0.06953016383322372, 0.006492709911733523, -0.06956823121068059,
      0.9975601387249519, 0.005833595226966235, -0.006071257768382089, -0.006271040135405457,
      0.9999619062167968;
  const Eigen::Vector3d T_cv(-0.099402724724121, 0.00270812139265413, 0.00129330292472699);
  // OpenCV's (R, T): p_right = R p_left + T, i.e. T_right_left.
  const Eigen::Isometry3d T_rl = cal.T_left_right.inverse();
  const double dR = rotationAngle(T_rl.linear().transpose() * R_cv);
  const double dT = (T_rl.translation() - T_cv).norm();
  const double K1[4] = {561.195925927249, 562.849402029712, 621.282400272412, 380.555455380889};
  const double K2[4] = {560.395452535348, 561.90171021422, 678.971652040359, 380.401340535339};
  double k1r = 0, k2r = 0;
  for (int k = 0; k < 4; ++k) {
    k1r = std::max(k1r, std::abs(cal.left.params()[k] - K1[k]) / K1[k]);
    k2r = std::max(k2r, std::abs(cal.right.params()[k] - K2[k]) / K2[k]);
  }
  const auto eq = calibrateStereo<Equidistant<double>>(d.board, d.left, d.right, jyOptions());
  const auto eq_mono = calibrateMono<Equidistant<double>>(d.board, d.left, jyOptions());
  std::printf(
      "[calib] JY stereo KB4: rms %.9f (OpenCV 0.327136133032167), %d it, R diff %.2e "
      "rad, T diff %.2e m, K1 rel %.2e, K2 rel %.2e, baseline %.6f +- %.6f m; "
      "Equidistant stereo rms %.9f, mono rms %.9f\n",
      cal.rms, cal.iterations, dR, dT, k1r, k2r, cal.T_left_right.translation().norm(),
      cal.sd(2 * 8 + 3), eq.rms, eq_mono.rms);
  const double D1[4] = {-7.44253716539556e-05, -0.00702662033932424, 0.00737569823650885,
                        -0.00342230256441771};
  const double D2[4] = {-0.0130785435677431, 0.0284434505383497, -0.0360333869900506,
                        0.0144724062347222};
  double dd = 0;
  for (int k = 0; k < 4; ++k)
    dd = std::max({dd, std::abs(cal.left.params()[4 + k] - D1[k]),
                   std::abs(cal.right.params()[4 + k] - D2[k])});
  std::printf("[calib] JY stereo KB4: max |D - D_opencv| %.2e\n", dd);
  CHECK(cal.converged);
  CHECK(std::abs(cal.rms - 0.327136133032167) <= 1e-9);
  CHECK(dR <= 1e-9);
  CHECK(dT <= 1e-9);
  CHECK(k1r <= 1e-9);
  CHECK(k2r <= 1e-9);
  CHECK(dd <= 1e-9);
  CHECK(eq.converged);
  CHECK(eq.rms <= cal.rms);
  CHECK(eq_mono.rms <= 0.263782587133548);
}
