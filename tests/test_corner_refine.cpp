// Sub-pixel chessboard-corner refinement (f6d/calib/corner_refine.hpp): the model's analytic
// Jacobian against central differences, exact recovery on analytic corners from starts 1.5 px
// off, accuracy and covariance consistency against the renderer's exact corners on views of
// the calibration sequence (noise 2 grey levels, blur), small curved squares at the image rim,
// the failure statuses, and the batch functions against single calls at any thread count.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <random>
#include <vector>

#include <catch2/catch.hpp>

#include "f6d/calib/corner_refine.hpp"
#include "f6d/sim/renderer.hpp"
#include "f6d/sim/rig.hpp"
#include "f6d/sim/scenes.hpp"

using namespace f6d;
using namespace f6d::calib;

namespace {

// An X-corner at c with edge normals at angles a, b, grey levels mean +- h, blur sigma, plus
// fixed-seed Gaussian noise (float image, area-sampled 4 x 4 per pixel).
Image<float> analyticCorner(int w, int h_img, Eigen::Vector2d c, double a, double b, double mean,
                            double h, double sigma, double noise, unsigned seed) {
  Image<float> img(w, h_img);
  std::mt19937 rng(seed);
  std::normal_distribution<double> n01(0.0, 1.0);
  const double s = std::sqrt(2.0) * sigma;
  for (int y = 0; y < h_img; ++y)
    for (int x = 0; x < w; ++x) {
      double v = 0.0;
      for (int j = 0; j < 4; ++j)
        for (int i = 0; i < 4; ++i) {
          const double px = x - 0.375 + 0.25 * i - c.x(), py = y - 0.375 + 0.25 * j - c.y();
          v += std::erf((std::cos(a) * px + std::sin(a) * py) / s) *
               std::erf((std::cos(b) * px + std::sin(b) * py) / s);
        }
      img(x, y) = static_cast<float>(mean + h * v / 16.0 + noise * n01(rng));
    }
  return img;
}

double median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

// Distance between two direction angles modulo pi.
double angleDiff(double a, double b) {
  const double d = std::fmod(std::abs(a - b), M_PI);
  return std::min(d, M_PI - d);
}

struct Truth {
  Eigen::Vector2d uv;
  double square;  // distance to the nearest neighbouring corner (px)
};

// Renders `poses` of the calibration sequence of `rig` (left camera, noise 2 grey levels,
// blur `blur`) and returns each image with its visible corners whose window of radius
// radiusFor(square) + 2 lies fully on the board.
struct View {
  Image<std::uint8_t> img;
  std::vector<Truth> corners;
};

template <class RadiusFor>
std::vector<View> renderViews(const StereoRig<Equidistant<double>>& rig,
                              const sim::CalibrationSequence& seq, const std::vector<int>& poses,
                              double blur, RadiusFor radiusFor) {
  sim::Photometric ph = sim::defaultPhotometric().left;
  ph.noise_sigma = 2.0;
  ph.blur_sigma = blur;
  sim::RenderOptions opt;
  opt.supersampling = 4;
  sim::CameraRenderer<Equidistant<double>> r(rig.left, rig.image_size, rig.T_vehicle_left, ph, 0,
                                             opt);
  std::vector<View> views;
  for (int pose : poses) {
    const sim::Scene& scene = seq.scenes[static_cast<std::size_t>(pose)];
    View v;
    sim::GroundTruth gt;
    r.render(scene, sim::FrameSpec{}, v.img, &gt, sim::kGtObjectId);
    const auto cs = r.chessboardCorners(scene, sim::FrameSpec{});
    for (const auto& c : cs) {
      if (!c.visible) continue;
      double sq = 1e9;
      for (const auto& p : cs)
        if (std::abs(p.row - c.row) + std::abs(p.col - c.col) == 1)
          sq = std::min(sq, (p.uv - c.uv).norm());
      const int R = radiusFor(sq) + 2;
      const int ix = static_cast<int>(std::lround(c.uv.x()));
      const int iy = static_cast<int>(std::lround(c.uv.y()));
      bool on = true;
      for (int y = iy - R; y <= iy + R && on; ++y)
        for (int x = ix - R; x <= ix + R; ++x)
          if (!v.img.view().contains(x, y) || gt.object_id(x, y) != c.board) {
            on = false;
            break;
          }
      if (on) v.corners.push_back({c.uv, sq});
    }
    views.push_back(std::move(v));
  }
  return views;
}

// Window radius for a local square size: inside the four squares around the corner.
int radiusForSquare(double sq) {
  return std::clamp(static_cast<int>(std::floor(0.5 * sq - 2.0)), 2, 7);
}

// A start within `max_off` px of the truth (uniform in the disc), fixed seed.
Eigen::Vector2d offset(std::mt19937& rng, double max_off) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Eigen::Vector2d d;
  do d = Eigen::Vector2d(u(rng), u(rng));
  while (d.norm() > 1.0);
  return max_off * d;
}

}  // namespace

TEST_CASE("corner model: analytic Jacobian equals central differences", "[calib][corner]") {
  const Image<float> img = analyticCorner(31, 31, {15.3, 14.8}, 0.4, 2.1, 120.0, 70.0, 0.9, 3.0, 1);
  calib::detail::CornerWindow win;
  REQUIRE(calib::detail::gatherWindow(ImageView<const float>(img.view()), 15, 15, 5, win));
  calib::detail::CornerParams p;
  p << 0.4, -0.3, 0.45, 2.0, 118.0, 65.0, 1.0 / 1.1;  // away from the optimum: r != 0
  calib::detail::CornerHessian H;
  calib::detail::CornerParams g;
  const double f = calib::detail::evaluateCornerModel(win, p, H, g);
  REQUIRE(f > 0.0);
  // The per-pixel work is in float: steps of 1e-3 (relative), tolerance relative to the
  // Cauchy-Schwarz bound sqrt(H_ii 2F) of |(J^T r)_i|.
  for (int i = 0; i < 7; ++i) {
    const double h = 1e-3 * std::max(1.0, std::abs(p[i]));
    calib::detail::CornerParams pp = p, pm = p;
    pp[i] += h;
    pm[i] -= h;
    calib::detail::CornerHessian Ht;
    calib::detail::CornerParams gt;
    const double numeric = 0.5 *
                           (calib::detail::evaluateCornerModel(win, pp, Ht, gt) -
                            calib::detail::evaluateCornerModel(win, pm, Ht, gt)) /
                           (2.0 * h);  // d(F/2)/dp_i = (J^T r)_i
    CAPTURE(i, g[i], numeric);
    CHECK(std::abs(g[i] - numeric) <= 2e-3 * std::sqrt(H(i, i) * 2.0 * f));
  }
  // The step function against std::erf.
  double worst = 0.0;
  for (double u = -6.0; u <= 6.0; u += 0.01) {
    double e, de;
    calib::detail::erfStep(u, e, de);
    worst = std::max(worst, std::abs(e - std::erf(u / std::sqrt(2.0))));
    CHECK(std::abs(de - std::sqrt(2.0 / M_PI) * std::exp(-0.5 * u * u)) < 1e-5);
  }
  CHECK(worst < 5e-7);
}

TEST_CASE("corner model and gradient refiner recover analytic corners from 1.5 px off",
          "[calib][corner]") {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  double worst_model = 0.0, worst_grad = 0.0;
  for (int k = 0; k < 40; ++k) {
    const Eigen::Vector2d c(20.0 + u01(rng), 20.0 + u01(rng));
    const double a = M_PI * u01(rng);
    const double b = a + (0.35 + 0.5 * u01(rng)) * M_PI;  // 63 to 153 degrees apart
    const double sigma = 0.6 + 0.8 * u01(rng);
    const Image<float> img = analyticCorner(41, 41, c, a, b, 110.0, (k % 2 ? 1 : -1) * 80.0, sigma,
                                            0.0, static_cast<unsigned>(k));
    Eigen::Vector2d d = offset(rng, 1.0);
    d *= 1.5 / d.norm();  // exactly 1.5 px off
    CornerModelOptions mo;
    mo.radius = 6;
    const RefinedCorner m = refineCornerModel(img, c + d, mo);
    CAPTURE(k, c.x(), c.y(), a, b, sigma, toString(m.status));
    REQUIRE(m.ok());
    worst_model = std::max(worst_model, (m.position - c).norm());
    // Edge directions are the normals turned by 90 degrees; the blur includes the pixel's
    // area (variance + 1/12 along each normal, roughly). The box of the pixel area is not a
    // Gaussian, so angles and grey levels of oblique corners are off a little (symmetrically:
    // the position is not).
    const double e1 = a + M_PI / 2, e2 = b + M_PI / 2;
    const double da = std::min(angleDiff(m.edge_angles[0], e1) + angleDiff(m.edge_angles[1], e2),
                               angleDiff(m.edge_angles[0], e2) + angleDiff(m.edge_angles[1], e1));
    CHECK(da < 0.015);
    CHECK(std::abs(m.dark - 30.0) < 4.0);
    CHECK(std::abs(m.bright - 190.0) < 4.0);
    CHECK(std::abs(m.blur - std::sqrt(sigma * sigma + 1.0 / 12.0)) < 0.05);
    CHECK(m.rms < 1.0);
    CHECK(m.covariance.allFinite());
    CornerGradientOptions go;
    go.radius = 6;
    const RefinedCorner gr = refineCornerGradient(img, c + d, go);
    CHECK(gr.ok());
    if (gr.ok()) worst_grad = std::max(worst_grad, (gr.position - c).norm());
  }
  CAPTURE(worst_model, worst_grad);
  CHECK(worst_model < 0.005);
  CHECK(worst_grad < 0.05);
}

TEST_CASE("corner refinement on rendered calibration views: accuracy, covariance",
          "[calib][corner]") {
  const auto rig = sim::defaultRig(sim::DefaultRigOptions{1.0});
  const sim::CalibrationSequence seq = sim::calibrationSequence(rig);
  // A pose near the image centre, one at the left edge, one near a corner of the image.
  const std::vector<View> views = renderViews(rig, seq, {12, 10, 0}, 0.7, radiusForSquare);
  std::mt19937 rng(3);
  std::vector<double> nse_model, nse_grad;
  double se_model = 0.0, se_grad = 0.0, sum_model = 0.0, sum_grad = 0.0;
  int n = 0, ok_model = 0, ok_grad = 0;
  for (const View& v : views)
    for (const Truth& t : v.corners) {
      const Eigen::Vector2d start = t.uv + offset(rng, 1.0);
      ++n;
      CornerModelOptions mo;
      mo.radius = radiusForSquare(t.square);
      const RefinedCorner m = refineCornerModel(v.img, start, mo);
      if (m.ok()) {
        ++ok_model;
        const Eigen::Vector2d e = m.position - t.uv;
        se_model += e.squaredNorm();
        sum_model += e.norm();
        nse_model.push_back(e.dot(m.covariance.inverse() * e));
      }
      CornerGradientOptions go;
      go.radius = mo.radius;
      const RefinedCorner g = refineCornerGradient(v.img, start, go);
      if (g.ok()) {
        ++ok_grad;
        const Eigen::Vector2d e = g.position - t.uv;
        se_grad += e.squaredNorm();
        sum_grad += e.norm();
        nse_grad.push_back(e.dot(g.covariance.inverse() * e));
      }
    }
  REQUIRE(ok_model > 0);
  REQUIRE(ok_grad > 0);
  const double rms_model = std::sqrt(se_model / ok_model), rms_grad = std::sqrt(se_grad / ok_grad);
  const double med_model = median(nse_model), med_grad = median(nse_grad);
  std::printf(
      "corner refinement, %d corners of 3 views (1628 x 1236, noise 2, blur 0.7, start <= 1 px "
      "off):\n  model fit: %d converged, RMS %.4f px, mean %.4f px, median NSE %.2f\n"
      "  gradient:  %d converged, RMS %.4f px, mean %.4f px, median NSE %.2f (chi2(2): 1.39)\n",
      n, ok_model, rms_model, sum_model / ok_model, med_model, ok_grad, rms_grad,
      sum_grad / ok_grad, med_grad);
  CAPTURE(n, ok_model, ok_grad, rms_model, rms_grad, med_model, med_grad);
  CHECK(n >= 150);
  CHECK(ok_model == n);
  CHECK(ok_grad >= 0.98 * n);
  CHECK(rms_model <= 0.03);  // the project's target
  CHECK(rms_grad <= 0.08);
  // Median of the normalised squared error against chi2(2)'s median 2 ln 2, within a factor 2.
  CHECK(med_model >= 0.5 * 1.386);
  CHECK(med_model <= 2.0 * 1.386);
}

TEST_CASE("corner model converges on small curved squares at the image rim", "[calib][corner]") {
  // Boards far away (2.6 to 3.2 m) centred near the rim of the half-resolution image: squares
  // 4 to 8 px wide, bent by the fisheye.
  const auto rig = sim::defaultRig(sim::DefaultRigOptions{0.5});
  sim::CalibrationOptions co;
  co.poses = 9;
  co.border = 0.04;
  co.min_distance = 2.6;
  co.max_distance = 3.2;
  const sim::CalibrationSequence seq = sim::calibrationSequence(rig, co);
  auto radiusFor = [](double sq) {
    return std::clamp(static_cast<int>(std::floor(0.5 * sq - 1.0)), 2, 7);
  };
  const std::vector<View> views = renderViews(rig, seq, {0, 5, 8}, 0.5, radiusFor);
  std::mt19937 rng(4);
  int n = 0, ok = 0;
  double se = 0.0, min_sq = 1e9;
  for (const View& v : views)
    for (const Truth& t : v.corners) {
      ++n;
      min_sq = std::min(min_sq, t.square);
      CornerModelOptions mo;
      mo.radius = radiusFor(t.square);
      const RefinedCorner m = refineCornerModel(v.img, t.uv + offset(rng, 1.0), mo);
      if (!m.ok()) {
        std::printf("  rim corner at (%.1f, %.1f), square %.1f px, radius %d: %s\n", t.uv.x(),
                    t.uv.y(), t.square, mo.radius, toString(m.status));
        continue;
      }
      ++ok;
      se += (m.position - t.uv).squaredNorm();
    }
  const double rms = ok ? std::sqrt(se / ok) : 0.0;
  std::printf("rim corners: %d, smallest square %.1f px, %d converged, RMS %.4f px\n", n, min_sq,
              ok, rms);
  CAPTURE(n, ok, min_sq, rms);
  CHECK(n >= 60);
  CHECK(min_sq < 8.0);
  CHECK(ok == n);
  CHECK(rms < 0.08);
}

TEST_CASE("corner refinement reports failures by status, never NaN", "[calib][corner]") {
  auto finite = [](const RefinedCorner& r) {
    return r.position.allFinite() && r.covariance.allFinite() && r.edge_angles.allFinite() &&
           std::isfinite(r.dark) && std::isfinite(r.bright) && std::isfinite(r.blur) &&
           std::isfinite(r.rms);
  };
  const Image<float> corner =
      analyticCorner(41, 41, {20.2, 19.7}, 0.3, 1.9, 120.0, 60.0, 0.8, 2.0, 5);
  const Image<float> faint =
      analyticCorner(41, 41, {20.2, 19.7}, 0.3, 1.9, 120.0, 3.0, 0.8, 0.5, 6);
  Image<float> flat(41, 41, 100.f);
  Image<std::uint8_t> flat8(41, 41, std::uint8_t{100});
  // One straight edge: no X-junction.
  const Image<float> edge =
      analyticCorner(41, 41, {20.2, -100.0}, 0.3, M_PI / 2, 120.0, 60.0, 0.8, 1.0, 7);
  CornerModelOptions mo;
  CornerGradientOptions go;
  for (int method = 0; method < 2; ++method) {
    CAPTURE(method);
    auto run = [&](const Image<float>& im, Eigen::Vector2d s) {
      return method == 0 ? refineCornerModel(im, s, mo) : refineCornerGradient(im, s, go);
    };
    const RefinedCorner good = run(corner, {20.0, 20.0});
    CHECK(good.ok());
    const RefinedCorner f = run(flat, {20.0, 20.0});
    CHECK(f.status == CornerStatus::kLowContrast);
    const RefinedCorner lo = run(faint, {20.0, 20.0});
    CHECK(lo.status == CornerStatus::kLowContrast);
    const RefinedCorner out = run(corner, {2.0, 20.0});
    CHECK(out.status == CornerStatus::kOutsideImage);
    const RefinedCorner out2 = run(corner, {39.5, 39.5});
    CHECK(out2.status == CornerStatus::kOutsideImage);
    const RefinedCorner nan = run(corner, {std::nan(""), 20.0});
    CHECK(nan.status == CornerStatus::kOutsideImage);
    const RefinedCorner e = run(edge, {20.0, 20.0});
    CHECK_FALSE(e.ok());
    for (const RefinedCorner& r : {good, f, lo, out, out2, nan, e}) {
      CHECK(finite(r));
      if (!r.ok()) CHECK(r.covariance(0, 0) == kFailedVariance);
    }
  }
  CHECK(refineCornerModel(flat8, Eigen::Vector2d(20, 20)).status == CornerStatus::kLowContrast);
  // A start far from any corner, with the corner inside the window: moved too far.
  mo.max_shift = 1.0;
  mo.radius = 7;
  CHECK(refineCornerModel(corner, Eigen::Vector2d(17.0, 17.0), mo).status ==
        CornerStatus::kMovedTooFar);
  go.max_shift = 1.0;
  go.radius = 7;
  CHECK(refineCornerGradient(corner, Eigen::Vector2d(17.0, 17.0), go).status ==
        CornerStatus::kMovedTooFar);
  // Invalid options throw.
  mo.radius = 1;
  CHECK_THROWS_AS(refineCornerModel(corner, Eigen::Vector2d(20, 20), mo), InvalidArgument);
  go.radius = 16;
  CHECK_THROWS_AS(refineCornerGradient(corner, Eigen::Vector2d(20, 20), go), InvalidArgument);
}

TEST_CASE("batch corner refinement equals single calls for any thread count", "[calib][corner]") {
  const Image<float> img = analyticCorner(80, 60, {40.3, 29.6}, 0.2, 1.8, 120.0, 60.0, 0.8, 2.0, 9);
  std::vector<CornerSeed> seeds;
  std::mt19937 rng(2);
  for (int i = 0; i < 150; ++i) {
    CornerSeed s;
    s.position = Eigen::Vector2d(40.3, 29.6) + offset(rng, 1.2);
    s.radius = 3 + i % 4;
    if (i % 3 == 0) {
      s.has_edge_angles = true;
      s.edge_angles = Eigen::Vector2d(0.2 + M_PI / 2 + 0.05, 1.8 + M_PI / 2 - 0.05);
    }
    seeds.push_back(s);
  }
  seeds[7].position = {1.0, 1.0};  // outside
  std::vector<RefinedCorner> m1, m2, g1, g2;
  refineCornersModel(img, seeds, m1, {}, 1);
  refineCornersModel(img, seeds, m2, {}, 3);
  refineCornersGradient(img, seeds, g1, {}, 1);
  refineCornersGradient(img, seeds, g2, {}, 3);
  REQUIRE(m1.size() == seeds.size());
  int ok = 0;
  for (std::size_t i = 0; i < seeds.size(); ++i) {
    CornerModelOptions mo;
    mo.radius = seeds[i].radius;
    const RefinedCorner single =
        seeds[i].has_edge_angles
            ? refineCornerModel(img, seeds[i].position, seeds[i].edge_angles, mo)
            : refineCornerModel(img, seeds[i].position, mo);
    CHECK(m1[i].position == single.position);
    CHECK(m1[i].status == single.status);
    CHECK(m1[i].position == m2[i].position);
    CHECK(g1[i].position == g2[i].position);
    CHECK(g1[i].covariance == g2[i].covariance);
    ok += m1[i].ok();
  }
  CHECK(m1[7].status == CornerStatus::kOutsideImage);
  CHECK(ok == static_cast<int>(seeds.size()) - 1);
}
