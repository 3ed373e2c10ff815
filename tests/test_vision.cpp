// SixDVision<Config> (f6d/vision/six_d_vision.hpp) on short rendered sequences of the
// intersection, scored against the renderer's exact ground truth (f6d/eval/sixd_eval.hpp):
// the crossing car found within a few frames of showing itself, no phantom objects, static
// features at rest over ground, identical results for any thread count, no allocation per
// frame once warm, clear errors.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

#include "alloc_counting.hpp"
#include "f6d/core/error.hpp"
#include "f6d/core/parallel.hpp"
#include "f6d/eval/sixd_eval.hpp"
#include "f6d/sim/rig.hpp"
#include "f6d/sim/scenes.hpp"
#include "f6d/sim/sequence.hpp"
#include "f6d/vision/six_d_vision.hpp"

namespace {

using Camera = f6d::Equidistant<double>;

struct HalfScale {
  using Camera = f6d::Equidistant<double>;
  using Virtual = f6d::Cylindrical<double>;
  using Measurement = f6d::filter::CylindricalMeasurement<float>;
  static constexpr int kBankSize = 3;
};
using Vision = f6d::SixDVision<HalfScale>;

// The default rig and rectification at half resolution (814 x 618 fisheye, 814 x 200
// rectified): the same geometry with a quarter of the pixels, so the tests stay short.
struct Setup {
  f6d::StereoRig<Camera> rig;
  Vision::Params params;
  f6d::sim::SequenceOptions seq;
};

Setup halfScale(double start, double fps = 25.0) {
  Setup s;
  f6d::sim::DefaultRigOptions ro;
  ro.scale = 0.5;
  s.rig = f6d::sim::defaultRig(ro);
  s.params.rectification.size = f6d::Size{814, 200};
  s.params.detector.max_features = 2000;
  s.seq.frame_rate = fps;
  s.seq.start_time = start;
  s.seq.rectification = s.params.rectification;
  s.seq.render.supersampling = 1;
  return s;
}

/// The intersection without movers, the ego vehicle driving on and turning at 0.36 rad/s.
f6d::sim::IntersectionScene staticTurningScene() {
  f6d::sim::IntersectionOptions io;
  io.moving_objects = false;
  io.ego_deceleration = 0.0;
  io.ego_yaw_rate = 0.36;
  return f6d::sim::intersectionScene(io);
}

struct RunResult {
  int phantoms = 0;
  std::vector<f6d::eval::FeatureScore> static_scores;   // >= 10 updates, <= 25 m
  f6d::eval::DetectionLatency latency{100};             // 400 px at full size
  std::vector<Eigen::Vector3f> car_velocity;            // its estimates, frame by frame
  std::vector<std::vector<f6d::SixDFeature>> features;  // per frame
  std::vector<std::vector<f6d::objects::TrackedObject>> objects;
};

RunResult run(const f6d::sim::Scene& scene, const Setup& s, int frames, bool odometry,
              int min_pixels = 100) {
  Vision vision(s.rig, s.params);
  f6d::sim::SequenceRenderer<Camera> seq(scene, s.rig, s.seq);
  f6d::sim::SequenceFrame frame;
  f6d::SixDFrame out;
  RunResult r;
  r.latency = f6d::eval::DetectionLatency(min_pixels);
  std::vector<f6d::eval::FeatureEstimate> est;
  std::vector<f6d::eval::FeatureScore> scores;
  std::vector<f6d::eval::ObjectEstimate> oest;
  std::vector<f6d::eval::ObjectMatch> matches;
  for (int k = 0; k < frames; ++k) {
    seq.render(k, frame);
    const f6d::Odometry odo{frame.truth.speed, frame.truth.yaw_rate};
    vision.process(frame.stereo.left, frame.stereo.right, frame.truth.time,
                   odometry ? &odo : nullptr, out);
    r.features.push_back(out.features);
    r.objects.push_back(out.objects);
    f6d::eval::toFeatureEstimates(out.features, est);
    scores.resize(est.size());
    f6d::eval::scoreFeatures(frame.rectified_gt, seq.T_vehicle_rect(), est.data(), int(est.size()),
                             scores.data());
    for (const auto& sc : scores)
      if (sc.valid && !sc.moving && sc.updates >= 10 && sc.range <= 25.f)
        r.static_scores.push_back(sc);
    f6d::eval::toObjectEstimates(out.objects, oest);
    matches.resize(oest.size());
    f6d::eval::scoreObjects(frame.truth, oest.data(), int(oest.size()), matches.data());
    r.latency.add(frame.truth, matches.data(), int(matches.size()));
    for (std::size_t i = 0; i < matches.size(); ++i) {
      r.phantoms += matches[i].truth_index < 0;
      if (matches[i].truth_index >= 0 &&
          frame.truth.objects[std::size_t(matches[i].truth_index)].name == "crossing car")
        r.car_velocity.push_back(out.objects[i].velocity);
    }
  }
  return r;
}

}  // namespace

TEST_CASE("SixDVision finds the crossing car soon after it appears, moving the right way",
          "[vision]") {
  // Full resolution (1628 x 1236 fisheye, 1628 x 400 rectified, 5000 features): the car
  // appears from behind the wall 26 m away.
  const auto is = f6d::sim::intersectionScene();
  Setup s = halfScale(0.84);
  s.rig = f6d::sim::defaultRig();
  s.params.rectification.size = f6d::Size{1628, 400};
  s.params.detector.max_features = 5000;
  s.seq.rectification = s.params.rectification;
  RunResult r = run(is.scene, s, 16, false, 400);
  const int fv = r.latency.firstVisible(is.crossing_car);
  const int fd = r.latency.firstDetected(is.crossing_car);
  INFO("crossing car: first >= 400 px in frame " << fv << ", detected in frame " << fd
                                                 << "; phantom estimates " << r.phantoms);
  REQUIRE(fv >= 0);
  REQUIRE(fd >= 0);
  // The paper finds it within 4 frames; this pipeline within 9 (docs/vision.md).
  CHECK(fd - fv <= 10);
  // Its velocity over ground: 13.9 m/s along +x (right to left).
  REQUIRE(!r.car_velocity.empty());
  const Eigen::Vector3f v = r.car_velocity.back();
  const double angle = std::acos(std::clamp(double(v.x()) / double(v.norm()), -1.0, 1.0));
  INFO("velocity (" << v.x() << ", " << v.y() << ", " << v.z() << ") m/s");
  CHECK(angle * 180.0 / 3.14159265358979 <= 10.0);
  CHECK(std::abs(v.norm() - 50.0 / 3.6) <= 0.15 * 50.0 / 3.6);
}

TEST_CASE(
    "SixDVision on the static intersection, ego driving and turning: no phantom objects, "
    "static features at rest",
    "[vision]") {
  const auto is = staticTurningScene();
  const Setup s = halfScale(0.0);
  const RunResult r = run(is.scene, s, 16, false);
  CHECK(r.phantoms == 0);
  std::vector<f6d::eval::FeatureScore> sc = r.static_scores;
  const f6d::eval::FeatureSummary sum = f6d::eval::summarizeFeatures(sc.data(), int(sc.size()));
  INFO("static features >= 10 updates <= 25 m: " << sum.used << ", velocity error median "
                                                 << sum.velocity.median << " m/s");
  REQUIRE(sum.used >= 50);
  CHECK(sum.velocity.median <= 0.3);
}

TEST_CASE("SixDVision gives identical results for 1, 2 and 3 threads", "[vision]") {
  const auto is = f6d::sim::intersectionScene();
  Setup s = halfScale(0.9);
  s.params.detector.max_features = 800;
  const int saved = f6d::numThreads();
  std::vector<RunResult> runs;
  for (int t : {1, 2, 3}) {
    f6d::setNumThreads(t);
    runs.push_back(run(is.scene, s, 5, true));
  }
  f6d::setNumThreads(saved);
  for (std::size_t k = 1; k < runs.size(); ++k) {
    REQUIRE(runs[k].features.size() == runs[0].features.size());
    for (std::size_t f = 0; f < runs[0].features.size(); ++f) {
      const auto& a = runs[0].features[f];
      const auto& b = runs[k].features[f];
      REQUIRE(a.size() == b.size());
      for (std::size_t i = 0; i < a.size(); ++i) {
        CHECK(a[i].id == b[i].id);
        CHECK(a[i].pixel == b[i].pixel);
        CHECK(a[i].disparity == b[i].disparity);
        CHECK(a[i].state == b[i].state);
        CHECK(a[i].filter == b[i].filter);
      }
      REQUIRE(runs[0].objects[f].size() == runs[k].objects[f].size());
    }
  }
}

TEST_CASE(
    "SixDVision with a dense matcher: features read the dense disparity, static features at rest",
    "[vision]") {
  struct Dense : HalfScale {
    using DenseStereo = f6d::presets::CensusSgm8;
  };
  using DenseVision = f6d::SixDVision<Dense>;
  const auto is = staticTurningScene();
  const Setup s = halfScale(0.0);
  DenseVision::Params p;
  p.rectification = s.params.rectification;
  p.detector.max_features = s.params.detector.max_features;
  DenseVision vision(s.rig, p);
  f6d::sim::SequenceRenderer<Camera> seq(is.scene, s.rig, s.seq);
  f6d::sim::SequenceFrame frame;
  f6d::SixDFrame out;
  std::vector<f6d::eval::FeatureEstimate> est;
  std::vector<f6d::eval::FeatureScore> scores, static_scores;
  std::vector<f6d::eval::ObjectEstimate> oest;
  std::vector<f6d::eval::ObjectMatch> matches;
  int phantoms = 0;
  long measured = 0;
  for (int k = 0; k < 16; ++k) {
    seq.render(k, frame);
    vision.process(frame.stereo.left, frame.stereo.right, frame.truth.time, nullptr, out);
    REQUIRE(out.disparity.width() == 814);
    REQUIRE(out.disparity.height() == 200);
    for (const auto& f : out.features) {
      if (!f.measured) continue;
      ++measured;
      // The disparity of the dense image at the feature's nearest pixel, exactly.
      const int x = int(std::lround(f.pixel.x())), y = int(std::lround(f.pixel.y()));
      const std::int16_t d16 = out.disparity.raw(x, y);
      REQUIRE(d16 != f6d::stereo::kInvalidDisparity);
      CHECK(f.disparity == float(d16) / float(f6d::stereo::kDisparityScale));
    }
    f6d::eval::toFeatureEstimates(out.features, est);
    scores.resize(est.size());
    f6d::eval::scoreFeatures(frame.rectified_gt, seq.T_vehicle_rect(), est.data(), int(est.size()),
                             scores.data());
    for (const auto& sc : scores)
      if (sc.valid && !sc.moving && sc.updates >= 10 && sc.range <= 25.f)
        static_scores.push_back(sc);
    f6d::eval::toObjectEstimates(out.objects, oest);
    matches.resize(oest.size());
    f6d::eval::scoreObjects(frame.truth, oest.data(), int(oest.size()), matches.data());
    for (const auto& m : matches) phantoms += m.truth_index < 0;
  }
  CHECK(measured > 1000);
  CHECK(phantoms == 0);
  const f6d::eval::FeatureSummary sum =
      f6d::eval::summarizeFeatures(static_scores.data(), int(static_scores.size()));
  INFO("static features >= 10 updates <= 25 m: " << sum.used << ", velocity error median "
                                                 << sum.velocity.median << " m/s");
  REQUIRE(sum.used >= 50);
  CHECK(sum.velocity.median <= 0.3);
}

TEST_CASE("SixDVision does not allocate per frame once its workspaces are warm", "[vision]") {
  const auto is = f6d::sim::intersectionScene();
  Setup s = halfScale(0.9);
  s.params.detector.max_features = 800;
  Vision vision(s.rig, s.params);
  f6d::sim::SequenceRenderer<Camera> seq(is.scene, s.rig, s.seq);
  std::vector<f6d::sim::SequenceFrame> frames(8);
  for (int k = 0; k < 8; ++k) seq.render(k, frames[std::size_t(k)]);
  f6d::SixDFrame out;
  const auto step = [&](int k) {
    const auto& f = frames[std::size_t(k)];
    const f6d::Odometry odo{f.truth.speed, f.truth.yaw_rate};
    vision.process(f.stereo.left, f.stereo.right, f.truth.time, &odo, out);
  };
  for (int k = 0; k < 4; ++k) step(k);  // the workspaces grow to their size
  for (int k = 4; k < 8; ++k) {
    const long n = f6d::test::countAllocations([&] { step(k); });
    INFO("frame " << k << ": " << out.features.size() << " features, " << out.objects.size()
                  << " objects");
    CHECK(n == 0);
  }
}

TEST_CASE("SixDVision rejects bad input with a clear error", "[vision]") {
  Setup s = halfScale(0.0);
  s.params.detector.max_features = 200;
  Vision vision(s.rig, s.params);
  f6d::Image<std::uint8_t> img(s.rig.image_size.width, s.rig.image_size.height, 100);
  f6d::Image<std::uint8_t> small(10, 10, 100);
  f6d::SixDFrame out;
  CHECK_THROWS_AS(vision.process(f6d::Image<std::uint8_t>(), img, 0.0, nullptr, out),
                  f6d::InvalidArgument);
  CHECK_THROWS_AS(vision.process(small, img, 0.0, nullptr, out), f6d::InvalidArgument);
  CHECK_THROWS_AS(vision.process(img, img, std::nan(""), nullptr, out), f6d::InvalidArgument);
  const f6d::Odometry bad{std::numeric_limits<double>::quiet_NaN(), 0.0};
  CHECK_THROWS_AS(vision.process(img, img, 0.0, &bad, out), f6d::InvalidArgument);
  vision.process(img, img, 0.0, nullptr, out);
  CHECK_THROWS_AS(vision.process(img, img, 0.0, nullptr, out), f6d::InvalidArgument);  // same t
  Vision::Params p = s.params;
  p.detector.max_features = 0;
  CHECK_THROWS_AS(Vision(s.rig, p), f6d::InvalidArgument);
  p = s.params;
  p.options.dense_radius = -1;
  CHECK_THROWS_AS(Vision(s.rig, p), f6d::InvalidArgument);
  p = s.params;
  p.options.stationary_nis = -1.f;
  CHECK_THROWS_AS(Vision(s.rig, p), f6d::InvalidArgument);
}
