// The road disparity field (pipeline/ground_plane.hpp): the closed form of a level pinhole
// pair, the renderer's exact ground truth of the road for the cylindrical rectification of the
// paper's rig, the gradient, and the errors; the road hypothesis of a per-point disparity.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>

#include "f6d/camera/rectified_stereo.hpp"
#include "f6d/camera/stereo_rig.hpp"
#include "f6d/eval/synthetic_eval.hpp"
#include "f6d/pipeline/ground_plane.hpp"
#include "f6d/rectify/rectification.hpp"
#include "f6d/sim/rig.hpp"
#include "f6d/sim/scenes.hpp"
#include "f6d/stereo/road_hypothesis.hpp"
#include "test_support.hpp"

using namespace f6d;

namespace {
/// The paper's rig (pitched 3 degrees, 1.25 m) at quarter resolution, rectified to 407 x 100.
struct QuarterCylinder {
  static StereoRig<Equidistant<double>> makeRig() {
    sim::DefaultRigOptions ro;
    ro.scale = 0.25;
    return sim::defaultRig(ro);
  }
  static RectificationOptions options() {
    RectificationOptions o;
    o.size = {407, 100};
    return o;
  }
  StereoRig<Equidistant<double>> rig = makeRig();
  RectificationMap<Equidistant<double>, Cylindrical<double>> rect{rig, options()};
};
}  // namespace

TEST_CASE("Road disparity of a level pinhole pair: d = fu b (v - cv) / (fv h)",
          "[pipeline][ground]") {
  const double fu = 400, fv = 380, cu = 159.5, cv = 99.5, b = 0.3, h = 1.2;
  const PinholeStereo<double> g(fu, fv, cu, cv, b);
  const Eigen::Isometry3d T = vehicleFromCamera<double>(h);
  GroundDisparity out;
  groundDisparity(g, T, Size{320, 200}, GroundPlane(), 1e4, out);
  REQUIRE(out.disparity.width() == 320);
  long road = 0;
  for (int v = 0; v < 200; ++v)
    for (int u = 0; u < 320; ++u) {
      const double expected = fu * b * (v - cv) / (fv * h);
      if (v <= cv) {
        // At or above the horizon: no road, no gradient.
        REQUIRE(!std::isfinite(out.disparity(u, v)));
        REQUIRE(out.gx(u, v) == 0.f);
        REQUIRE(out.gy(u, v) == 0.f);
        continue;
      }
      ++road;
      F6D_CHECK_NEAR(out.disparity(u, v), expected, 1e-4);
      F6D_CHECK_NEAR(out.gx(u, v), 0.0, 1e-4);
      F6D_CHECK_NEAR(out.gy(u, v), fu * b / (fv * h), 1e-4);
    }
  CHECK(road == 100 * 320);
  // max_range: road farther than 20 m is left out (d < fu b / 20 = 6 px).
  groundDisparity(g, T, Size{320, 200}, GroundPlane(), 20.0, out);
  for (int v = 100; v < 200; ++v) {
    const double range = h / ((v - cv) / fv) * std::sqrt(1.0 + std::pow((v - cv) / fv, 2));
    CHECK(std::isfinite(out.disparity(cu, v)) == (range <= 20.0));
  }
}

TEST_CASE("Road disparity of the paper's rig, cylindrical: the renderer's ground truth",
          "[pipeline][ground]") {
  const QuarterCylinder q;
  const auto& rig = q.rig;
  const auto& rect = q.rect;
  GroundDisparity road;
  groundDisparity(rect.geometry(), rect.T_vehicle_rect(), rect.size(), GroundPlane(), 1e4, road);
  const auto scene = sim::intersectionScene();
  sim::FrameSpec spec;  // t = 0: the vehicle frame is the world frame
  SyntheticGroundTruth<Cylindrical<double>> gt(rig, rect.camera(), rect.size());
  gt.render(scene.scene, spec);
  long n = 0;
  double worst = 0.0;
  for (int v = 0; v < 100; ++v)
    for (int u = 0; u < 407; ++u) {
      if (gt.objectId()(u, v) != sim::kGroundId || !std::isfinite(gt.disparity()(u, v))) continue;
      REQUIRE(std::isfinite(road.disparity(u, v)));
      worst = std::max(worst, std::abs(double(road.disparity(u, v)) - gt.disparity()(u, v)));
      ++n;
    }
  INFO("road pixels " << n << ", largest |d_road - d_gt| " << worst << " px");
  CHECK(n > 10000);
  CHECK(worst <= 1e-3);
  // The gradient predicts the neighbours to second order (the road's disparity is smooth).
  for (int v = 60; v < 99; v += 7)
    for (int u = 10; u < 397; u += 13) {
      const float d0 = road.disparity(u, v);
      REQUIRE(std::isfinite(d0));
      F6D_CHECK_NEAR(road.disparity(u + 1, v), d0 + road.gx(u, v), 0.01);
      F6D_CHECK_NEAR(road.disparity(u, v + 1), d0 + road.gy(u, v), 0.01);
    }
}

TEST_CASE("Road plane fit: the renderer's exact disparities with objects, from a wrong plane",
          "[pipeline][ground]") {
  const QuarterCylinder q;
  const auto& rig = q.rig;
  const auto& rect = q.rect;
  const auto scene = sim::intersectionScene();
  sim::FrameSpec spec;
  SyntheticGroundTruth<Cylindrical<double>> gt(rig, rect.camera(), rect.size());
  gt.render(scene.scene, spec);
  // Every surface's exact disparity (road, kerbs, walls, cars...), as 1/16 px.
  stereo::DisparityImage d;
  d.resize(rect.size());
  d.setInvalid();
  long road = 0, other = 0;
  for (int v = 0; v < 100; ++v)
    for (int u = 0; u < 407; ++u) {
      const float dg = gt.disparity()(u, v);
      if (!std::isfinite(dg) || gt.status()(u, v) != sim::kGtVisible) continue;
      d.raw(u, v) = std::int16_t(std::lround(dg * 16.f));
      (gt.objectId()(u, v) == sim::kGroundId ? road : other) += 1;
    }
  REQUIRE(other > road / 4);
  // Assumed: pitched by 0.7 degrees and 6 cm too high.
  const double a = 0.7 * 3.14159265358979323846 / 180.0;
  GroundPlane assumed;
  assumed.normal = Eigen::Vector3d(0.0, std::cos(a), std::sin(a));
  assumed.offset = 0.06;
  GroundFitWorkspace ws;
  ws.reserve(rect.size());
  const std::size_t cap = ws.points.capacity();
  GroundPlane fitted;
  REQUIRE(fitGroundPlane(rect.geometry(), rect.T_vehicle_rect(), d, assumed, 3.0, ws, fitted));
  CHECK(ws.points.capacity() == cap);  // reserve() is enough
  INFO("fitted normal " << fitted.normal.transpose() << ", offset " << fitted.offset);
  F6D_CHECK_NEAR(fitted.normal.norm(), 1.0, 1e-12);
  CHECK(std::acos(std::min(1.0, fitted.normal.y())) < 0.06 * 3.14159265358979323846 / 180.0);
  F6D_CHECK_NEAR(fitted.offset, 0.0, 0.005);  // m (assumed: 0.7 degrees, 6 cm)
  // Too few samples, a plane beyond the plausible 5 degrees, bad arguments.
  stereo::DisparityImage empty;
  empty.resize(rect.size());
  empty.setInvalid();
  GroundPlane untouched = assumed;
  CHECK_FALSE(
      fitGroundPlane(rect.geometry(), rect.T_vehicle_rect(), empty, assumed, 3.0, ws, untouched));
  CHECK(untouched.offset == assumed.offset);
  CHECK_THROWS_WITH(
      fitGroundPlane(rect.geometry(), rect.T_vehicle_rect(), d, assumed, 0.0, ws, fitted),
      Catch::Contains("tolerance must be positive"));
  GroundPlane zero;
  zero.normal.setZero();
  CHECK_THROWS_WITH(
      fitGroundPlane(rect.geometry(), rect.T_vehicle_rect(), d, zero, 3.0, ws, fitted),
      Catch::Contains("normal must be non-zero"));
  Image<float> small(10, 10, 0.f);
  CHECK_THROWS_WITH(
      fitGroundPlane(rect.geometry(), rect.T_vehicle_rect(), d, assumed, 3.0, ws, fitted, &small),
      Catch::Contains("assumed road's field is 10x10"));
}

TEST_CASE("Road disparity: bad input is refused with a message", "[pipeline][ground]") {
  const PinholeStereo<double> g(400, 400, 160, 100, 0.3);
  const Eigen::Isometry3d T = vehicleFromCamera<double>(1.2);
  GroundDisparity out;
  GroundPlane zero;
  zero.normal.setZero();
  CHECK_THROWS_WITH(groundDisparity(g, T, Size{32, 20}, zero, 100.0, out),
                    Catch::Contains("normal must be non-zero"));
  CHECK_THROWS_WITH(groundDisparity(g, T, Size{32, 20}, GroundPlane(), 0.0, out),
                    Catch::Contains("max_range must be positive"));
  CHECK_THROWS_WITH(groundDisparity(g, T, Size{0, 20}, GroundPlane(), 100.0, out),
                    Catch::Contains("empty size"));
  CHECK_THROWS_AS(groundDisparity(g, T, Size{32, 20}, zero, 100.0, out), InvalidArgument);
}

namespace {
/// A smooth texture (sum of sinusoids) sampled at any real position.
double texture(double x, double y) {
  return 128.0 + 40.0 * std::sin(0.71 * x + 0.33 * y) + 30.0 * std::sin(0.23 * x - 0.51 * y + 1.0) +
         20.0 * std::sin(1.31 * x + 0.92 * y + 2.0);
}
std::uint8_t grey(double v) {
  return std::uint8_t(std::lround(std::clamp(v, 0.0, 255.0)));
}
}  // namespace

TEST_CASE("Road hypothesis: a sheared road window finds the road, a fronto-parallel patch stays",
          "[stereo][ground]") {
  const int W = 120, H = 80;
  // Road disparity d(y) = 4 + 0.45 y (0.45 px per row: a 9x9 window spans 3.6 px).
  auto road_d = [](double y) { return 4.0 + 0.45 * y; };
  Image<std::uint8_t> left(Size{W, H}), right(Size{W, H}), right_obj(Size{W, H});
  Image<float> field(Size{W, H});
  const double D = 4.0 + 0.45 * 40.0 + 1.0;  // a fronto-parallel patch near the road's foot
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      left(x, y) = grey(texture(x, y));
      right(x, y) = grey(texture(x + road_d(y), y));  // right(x - d) = left(x)
      right_obj(x, y) = grey(texture(x + D, y));
      field(x, y) = float(road_d(y) - 1.0);  // the assumed plane, 1 px below this road
    }
  stereo::RoadHypothesisParams p;
  p.validate();
  const float x = 60.3f, y = 40.4f;
  const float truth = float(road_d(y));
  // The flat matcher's answer on a sheared road is off; the road window corrects it.
  const stereo::RoadHypothesisResult r =
      stereo::checkRoadHypothesis(left.view(), right.view(), field.view(), x, y, truth + 1.5f, p);
  CHECK(r.on_road);
  CHECK(std::abs(r.disparity - truth) < 0.15f);
  CHECK(r.road_cost < r.flat_cost);
  // A fronto-parallel patch matched at its own disparity is kept.
  const stereo::RoadHypothesisResult o =
      stereo::checkRoadHypothesis(left.view(), right_obj.view(), field.view(), x, y, float(D), p);
  CHECK_FALSE(o.on_road);
  CHECK(o.disparity == float(D));
  CHECK(o.flat_cost < o.road_cost);
  // No road under the window, a window leaving the image, non-finite input: unchanged.
  Image<float> holes = field;
  holes(62, 38) = std::numeric_limits<float>::quiet_NaN();
  CHECK_FALSE(
      stereo::checkRoadHypothesis(left.view(), right.view(), holes.view(), x, y, 20.f, p).on_road);
  CHECK_FALSE(stereo::checkRoadHypothesis(left.view(), right.view(), field.view(), 2.f, y, 20.f, p)
                  .on_road);
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const auto n = stereo::checkRoadHypothesis(left.view(), right.view(), field.view(), x, y, nan, p);
  CHECK_FALSE(n.on_road);
  stereo::RoadHypothesisParams bad;
  bad.window = 8;
  CHECK_THROWS_AS(bad.validate(), InvalidArgument);
  bad = {};
  bad.search = 0;
  CHECK_THROWS_AS(bad.validate(), InvalidArgument);
  bad = {};
  bad.max_ratio = nan;
  CHECK_THROWS_AS(bad.validate(), InvalidArgument);
}
