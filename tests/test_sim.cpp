// Tests of the synthetic renderer's building blocks: textures, motion models, scenes, the
// sensor model (noise determinism) and input validation. Ground-truth tests: test_sim_gt.cpp.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <vector>

#include <catch2/catch.hpp>

#include "f6d/camera/equidistant.hpp"
#include "f6d/camera/pinhole.hpp"
#include "f6d/sim/renderer.hpp"
#include "f6d/sim/rig.hpp"
#include "f6d/sim/scene.hpp"
#include "f6d/sim/scenes.hpp"
#include "f6d/sim/texture.hpp"
#include "f6d/viz/colormap.hpp"
#include "test_support.hpp"

using namespace f6d;
using namespace f6d::sim;
using f6d::test::sameImage;

namespace {

double rms(const std::vector<double>& v) {
  double s = 0.0;
  for (double x : v) s += x * x;
  return std::sqrt(s / static_cast<double>(v.size()));
}

}  // namespace

TEST_CASE("sim texture: fBm is deterministic, normalised and band-limited") {
  CHECK(fbm(1.3f, 2.7f, 1.0f, 8, 0.75f, 0.0f, 5) == fbm(1.3f, 2.7f, 1.0f, 8, 0.75f, 0.0f, 5));
  CHECK(fbm(1.3f, 2.7f, 1.0f, 8, 0.75f, 0.0f, 5) != fbm(1.3f, 2.7f, 1.0f, 8, 0.75f, 0.0f, 6));

  // Zero mean and about unit standard deviation.
  double s = 0.0, s2 = 0.0;
  int n = 0;
  for (int i = 0; i < 300; ++i)
    for (int j = 0; j < 300; ++j) {
      const double v = fbm(0.173f * i, 0.131f * j, 1.0f, 8, 0.75f, 0.0f, 9);
      s += v;
      s2 += v * v;
      ++n;
    }
  const double mean = s / n, sd = std::sqrt(s2 / n - mean * mean);
  F6D_CHECK_NEAR(mean, 0.0, 0.05);
  F6D_CHECK_NEAR(sd, 1.0, 0.2);

  // A footprint of the coarsest wavelength removes every octave.
  CHECK(fbm(0.3f, 0.4f, 1.0f, 8, 0.75f, 1.0f, 9) == 0.0f);

  // Band limiting: the band-limited value at footprint w predicts the average of the full-detail
  // texture over a w x w pixel much better than a point sample does (a point sample aliases).
  const float w = 0.05f;
  std::vector<double> err_bl, err_point;
  for (int k = 0; k < 400; ++k) {
    const float x = 0.5f + 0.37f * static_cast<float>(k % 20) + 0.011f * static_cast<float>(k);
    const float y = 0.2f + 0.41f * static_cast<float>(k / 20);
    double avg = 0.0;
    constexpr int kSub = 24;
    for (int a = 0; a < kSub; ++a)
      for (int b = 0; b < kSub; ++b)
        avg += fbm(x + w * ((a + 0.5f) / kSub - 0.5f), y + w * ((b + 0.5f) / kSub - 0.5f), 1.0f, 12,
                   0.9f, 0.0f, 3);
    avg /= kSub * kSub;
    err_bl.push_back(fbm(x, y, 1.0f, 12, 0.9f, w, 3) - avg);
    err_point.push_back(fbm(x, y, 1.0f, 12, 0.9f, 0.0f, 3) - avg);
  }
  // (A renderer without band limiting would give equal errors.)
  CHECK(rms(err_bl) < 0.75 * rms(err_point));
}

TEST_CASE("sim texture: box-filtered pulses, exact chessboard, road layout") {
  // filteredPulse is the exact mean of the indicator over the window.
  for (int k = 0; k < 50; ++k) {
    const float x = -3.0f + 0.137f * k, w = 0.01f + 0.023f * (k % 17);
    const float period = 0.3f, on = 0.07f;
    double acc = 0.0;
    constexpr int kN = 4000;
    for (int i = 0; i < kN; ++i) {
      const float u = x + w * ((i + 0.5f) / kN - 0.5f);
      const float r = u - std::floor(u / period) * period;
      acc += r < on ? 1.0 : 0.0;
    }
    F6D_CHECK_NEAR(filteredPulse(x, period, on, w), acc / kN, 2e-3);
    F6D_CHECK_NEAR(
        filteredInterval(x, -1.0f, 0.5f, w),
        std::clamp((std::min(x + w / 2, 0.5f) - std::max(x - w / 2, -1.0f)) / w, 0.0f, 1.0f), 1e-5);
  }
  // Chessboard: square (0, 0) black, (0, 1) white, margin white, exact edges.
  const Texture cb = Texture::chessboard(9, 9, 0.08f, 0.04f);
  CHECK(cb.evaluate(0.04f + 0.04f, 0.08f, 0.0f) == cb.pattern_albedo);
  CHECK(cb.evaluate(0.04f + 0.12f, 0.08f, 0.0f) == cb.albedo);
  CHECK(cb.evaluate(0.02f, 0.3f, 0.0f) == cb.albedo);
  CHECK(cb.evaluate(0.04f + 0.0799f, 0.1f, 5.0f) == cb.pattern_albedo);  // footprint ignored
  CHECK(cb.evaluate(0.04f + 0.0801f, 0.1f, 5.0f) == cb.albedo);
  CHECK(cb.evaluate(0.04f + 9 * 0.08f + 0.001f, 0.1f, 0.0f) == cb.albedo);

  // Road: centre-line dash painted, gap not, centre line skipped inside a junction.
  GroundLayout g;
  g.roads.push_back(RoadStrip{0, 0.0f, 7.0f});
  g.roads.push_back(RoadStrip{1, 50.0f, 7.0f});
  g.markings.push_back(Marking{0, 0.0f, 0.12f, -1e6f, 1e6f, 3.0f, 6.0f, 0.0f, true});
  g.asphalt.contrast = g.paint.contrast = 0.0f;
  g.asphalt.wear = SurfaceWear{};
  CHECK(g.evaluate(0.0f, 1.5f, 0.0f) == Approx(g.paint.albedo));
  CHECK(g.evaluate(0.0f, 4.5f, 0.0f) == Approx(g.asphalt.albedo));
  CHECK(g.evaluate(0.0f, 9.0f + 1.5f, 0.0f) == Approx(g.paint.albedo));
  CHECK(g.evaluate(0.0f, 45.5f, 0.0f) == Approx(g.paint.albedo));
  CHECK(g.evaluate(0.0f, 54.0f + 1.5f, 0.0f) == Approx(g.paint.albedo));
  CHECK(g.evaluate(0.0f, 50.0f, 0.0f) == Approx(g.asphalt.albedo));  // junction
  // Half-covering footprint across the line: half paint, half asphalt.
  CHECK(g.evaluate(0.06f, 1.5f, 0.12f) ==
        Approx(0.5f * (g.paint.albedo + g.asphalt.albedo)).epsilon(1e-3));
  // Sidewalk within sidewalk_width of the road, off-road beyond.
  g.sidewalk.contrast = g.offroad.contrast = 0.0f;
  g.sidewalk.variation = 0.0f;
  g.sidewalk.wear = g.offroad.wear = SurfaceWear{};
  CHECK(g.evaluate(4.65f, 20.15f, 0.0f) == Approx(g.sidewalk.albedo));
  CHECK(g.evaluate(20.0f, 20.0f, 0.0f) == Approx(g.offroad.albedo));
}

TEST_CASE("sim texture: surface wear keeps the mean, is band-limited and realistic in amplitude") {
  const Texture asphalt = Texture::asphalt(0.30f, 11);
  const SurfaceWear& wear = asphalt.wear;
  CHECK(wear.enabled());
  CHECK_FALSE(SurfaceWear{}.enabled());
  CHECK(SurfaceWear{}.factor(1.3f, 2.7f, 0.0f, 5) == 1.0f);
  asphalt.validate();
  Texture::pavers(0.52f, 0.34f, 0.3f, 0.015f, 3).validate();
  Texture::verge(0.4f, 4).validate();

  // Mean and standard deviation over 600 m x 600 m for several footprints: the mean is kept
  // (fading fine detail must not change the brightness), the spread falls with the footprint,
  // every value is an albedo.
  auto stats = [&](const auto& f, float w, double& mean, double& sd) {
    double s = 0.0, s2 = 0.0;
    int n = 0;
    for (int i = 0; i < 400; ++i)
      for (int j = 0; j < 400; ++j) {
        const double v =
            f(1.513f * static_cast<float>(i) - 300.0f + 0.0071f * static_cast<float>(j),
              1.487f * static_cast<float>(j) - 300.0f, w);
        s += v;
        s2 += v * v;
        ++n;
      }
    mean = s / n;
    sd = std::sqrt(std::max(0.0, s2 / n - mean * mean));
  };
  int outside = 0;  // values outside [0, 1] (NaN included)
  auto albedo = [&](float s, float t, float w) {
    const float a = asphalt.evaluate(s, t, w);
    if (!(a >= 0.0f && a <= 1.0f)) ++outside;
    return a;
  };
  double m0, sd0, m1, sd1, m2, sd2;
  stats(albedo, 0.0f, m0, sd0);
  stats(albedo, 0.03f, m1, sd1);
  stats(albedo, 0.3f, m2, sd2);
  CHECK(outside == 0);
  F6D_CHECK_NEAR(m1 / m0, 1.0, 0.01);
  F6D_CHECK_NEAR(m2 / m0, 1.0, 0.01);
  CHECK(sd0 > sd1);
  CHECK(sd1 > sd2);
  // Wear darkens the asphalt by about 2 % on average (stains, cracks, patches).
  F6D_CHECK_NEAR(m0 / 0.30, 0.976, 0.01);

  // The grain alone: relative std 0.20 at full detail (aggregate), falling with the footprint.
  auto grain = [&](float s, float t, float w) {
    SurfaceWear g;
    g.grain = wear.grain;
    g.grain_wavelength = wear.grain_wavelength;
    g.grain_octaves = wear.grain_octaves;
    return g.factor(s, t, w, 7);
  };
  double gm, gsd, gm2, gsd2;
  stats(grain, 0.0f, gm, gsd);
  stats(grain, 0.012f, gm2, gsd2);
  F6D_CHECK_NEAR(gm, 1.0, 0.01);
  F6D_CHECK_NEAR(gsd, 0.20, 0.03);
  F6D_CHECK_NEAR(gm2, 1.0, 0.01);
  CHECK(gsd2 < 0.5 * gsd);
  CHECK(gsd2 > 0.1 * gsd);

  // Cracks and patches: the sampled means match the closed forms they fade into.
  double cm, csd, pm, psd;
  stats([&](float s, float t, float w) { return wear.crackCover(s, t, w, 7); }, 0.0f, cm, csd);
  F6D_CHECK_NEAR(cm, 0.5 * wear.crack_width / wear.crack_spacing, 0.002);
  CHECK(wear.crackCover(0.3f, 0.4f, 10.0f, 7) ==
        Approx(0.5f * wear.crack_width / wear.crack_spacing));
  stats([&](float s, float t, float w) { return wear.patchFactor(s, t, w, 7); }, 0.0f, pm, psd);
  F6D_CHECK_NEAR(pm, wear.patchMean(), 0.003);
  CHECK(wear.patchFactor(0.3f, 0.4f, 10.0f, 7) == wear.patchMean());

  // Band limiting: the value at footprint w (octave weights 1 at wavelength 4 w, 0 at 2 w: a
  // low-pass whose box equivalent is 2 w wide) predicts the 2 w x 2 w average of the
  // full-detail texture better than a point sample does.
  for (const float w : {0.01f, 0.05f}) {
    std::vector<double> err_bl, err_point;
    for (int k = 0; k < 300; ++k) {
      const float x = 0.5f + 1.37f * static_cast<float>(k % 20) + 0.011f * static_cast<float>(k);
      const float y = 0.2f + 1.41f * static_cast<float>(k / 20);
      double avg = 0.0;
      constexpr int kSub = 16;
      for (int a = 0; a < kSub; ++a)
        for (int b = 0; b < kSub; ++b)
          avg += asphalt.evaluate(x + 2.0f * w * ((a + 0.5f) / kSub - 0.5f),
                                  y + 2.0f * w * ((b + 0.5f) / kSub - 0.5f), 0.0f);
      avg /= kSub * kSub;
      err_bl.push_back(asphalt.evaluate(x, y, w) - avg);
      err_point.push_back(asphalt.evaluate(x, y, 0.0f) - avg);
    }
    CHECK(rms(err_bl) < 0.75 * rms(err_point));
  }

  // Invalid parameters throw.
  Texture bad = asphalt;
  bad.wear.grain_octaves = 0;
  CHECK_THROWS_AS(bad.validate(), InvalidArgument);
  bad = asphalt;
  bad.wear.patch_low = 0.2f;
  CHECK_THROWS_AS(bad.validate(), InvalidArgument);
  bad = asphalt;
  bad.wear.patch_max_size = 8.0f;
  CHECK_THROWS_AS(bad.validate(), InvalidArgument);
}

TEST_CASE("sim scene: rigid motion, yaw rate and ego trajectory at time t") {
  RigidMotion m;
  m.T_world_object0 = poseYaw({1.0, 0.0, 2.0}, 0.3);
  m.velocity = Vector3d(2.0, 0.0, -1.0);
  // Constant velocity: c(t) = c0 + v t, orientation fixed.
  for (double t : {-1.0, 0.0, 0.5, 3.0}) {
    CHECK((m.pose(t).translation() - (Vector3d(1.0, 0.0, 2.0) + t * m.velocity)).norm() < 1e-12);
    CHECK((m.pose(t).linear() - rotationY(0.3)).norm() < 1e-12);
  }
  // With a yaw rate the origin moves on a circle of radius |v| / w, heading turning at w, and
  // pointVelocity is the time derivative of a point fixed in the object.
  m.yaw_rate = 0.4;
  const double radius = m.velocity.norm() / m.yaw_rate;
  const Vector3d p_obj(0.7, 0.5, -1.2);
  const double h = 1e-5;
  Vector3d centre = Vector3d::Zero();
  {
    // Circle centre: c0 + R_y(90 deg) v0 / w (to the left of the velocity for w > 0).
    centre = m.T_world_object0.translation() + rotationY(0.5 * kPi) * m.velocity / m.yaw_rate;
  }
  for (double t : {0.0, 0.7, 2.5, 10.0}) {
    const Isometry3d T = m.pose(t);
    F6D_CHECK_NEAR((T.translation() - centre).norm(), radius, 1e-9);
    CHECK((T.linear() - rotationY(0.3 + 0.4 * t)).norm() < 1e-12);
    const Vector3d v_fd = (m.pose(t + h).translation() - m.pose(t - h).translation()) / (2 * h);
    CHECK((v_fd - m.originVelocity(t)).norm() < 1e-6);
    const Vector3d pw = T * p_obj;
    const Vector3d pv_fd = (m.pose(t + h) * p_obj - m.pose(t - h) * p_obj) / (2 * h);
    CHECK((pv_fd - m.pointVelocity(pw, t)).norm() < 1e-6);
  }

  // Ego: braking from 9 m/s at 4.5 m/s^2 from t = 1 stops after 2 s, 9 m later, and stays.
  EgoMotion ego;
  ego.speed = 9.0;
  ego.acceleration = -4.5;
  ego.accel_start = 1.0;
  F6D_CHECK_NEAR(ego.distanceAt(1.0), 9.0, 1e-12);
  F6D_CHECK_NEAR(ego.distanceAt(2.0), 9.0 + 9.0 - 2.25, 1e-12);
  F6D_CHECK_NEAR(ego.distanceAt(3.0), 18.0, 1e-12);
  F6D_CHECK_NEAR(ego.distanceAt(7.0), 18.0, 1e-12);
  F6D_CHECK_NEAR(ego.speedAt(2.0), 4.5, 1e-12);
  F6D_CHECK_NEAR(ego.speedAt(5.0), 0.0, 1e-12);
  F6D_CHECK_NEAR(ego.pose(2.0).translation().z(), ego.distanceAt(2.0), 1e-12);
  // Constant speed and yaw rate: a circle to the left, radius v / w.
  EgoMotion turn;
  turn.speed = 8.0;
  turn.yaw_rate = 0.2;
  for (double t : {0.5, 2.0, 6.0}) {
    const double r = 8.0 / 0.2, a = 0.2 * t;
    const Vector3d expected(r * (1.0 - std::cos(a)), 0.0, r * std::sin(a));
    CHECK((turn.pose(t).translation() - expected).norm() < 1e-6);
    CHECK((turn.pose(t).linear() - rotationY(a)).norm() < 1e-12);
  }
  // A custom trajectory overrides the model.
  EgoMotion custom;
  custom.custom = [](double t) { return poseAt({0.0, 0.1 * t, 0.0}); };
  CHECK(custom.pose(2.0).translation().y() == Approx(0.2));
}

TEST_CASE("sim scene: body pitch of a braking ego vehicle") {
  f6d::sim::EgoMotion e;
  e.speed = 9.0;
  e.acceleration = -4.5;
  e.accel_start = 1.0;           // stops at t = 3
  CHECK(e.pitchAt(2.0) == 0.0);  // no pitch unless asked for
  e.pitch_per_deceleration = 1.0 / 4.5 * 3.14159265358979323846 / 180.0;  // 1 degree at 4.5
  const double deg = 3.14159265358979323846 / 180.0;
  CHECK(e.pitchAt(0.5) == 0.0);
  CHECK(e.pitchAt(1.0) == 0.0);
  // The damped oscillator overshoots the steady 1 degree, then settles on it before the stop.
  double peak = 0.0;
  for (double t = 1.0; t < 3.0; t += 0.01) peak = std::max(peak, e.pitchAt(t));
  CHECK(peak > 1.1 * deg);
  CHECK(peak < 1.5 * deg);
  CHECK(e.pitchAt(2.99) == Approx(1.0 * deg).epsilon(0.05));
  // After the stop it rebounds (nose up) and returns to 0.
  double low = 0.0;
  for (double t = 3.0; t < 5.0; t += 0.01) low = std::min(low, e.pitchAt(t));
  CHECK(low < -0.1 * deg);
  CHECK(std::abs(e.pitchAt(8.0)) < 0.01 * deg);
  // The pose: rotation about the vehicle's x axis, nose down (forward tilts towards -y).
  const Eigen::Isometry3d T = e.pose(2.0);
  const Eigen::Vector3d fwd = T.linear() * Eigen::Vector3d::UnitZ();
  CHECK(fwd.y() == Approx(-std::sin(e.pitchAt(2.0))).margin(1e-12));
  CHECK(T.translation().z() == Approx(e.distanceAt(2.0)));
}

TEST_CASE("sim scene: built-in intersection reproduces the paper's geometry") {
  const IntersectionScene is = intersectionScene();
  is.scene.validate();
  const IntersectionOptions o;
  const Isometry3d T_wv = is.scene.ego.pose(o.visible_time);
  const auto rig = defaultRig();
  const Isometry3d T_wl = T_wv * rig.T_vehicle_left;
  // The crossing car's centre relative to the left camera at visible_time: 22 m to the right,
  // 15 m ahead (vehicle axes), about 26.6 m away; at 50 km/h in +x.
  const Vector3d c_world = is.scene.objectPose(is.crossing_car, o.visible_time).translation();
  const Vector3d rel = T_wv.inverse() * c_world - rig.T_vehicle_left.translation();
  F6D_CHECK_NEAR(rel.x(), -22.0, 1e-9);
  F6D_CHECK_NEAR(rel.z(), 15.0, 1e-9);
  F6D_CHECK_NEAR(std::hypot(rel.x(), rel.z()), 26.6, 0.05);
  const Vector3d v = is.scene.object(is.crossing_car).motion.originVelocity(o.visible_time);
  F6D_CHECK_NEAR(v.x(), 50.0 / 3.6, 1e-12);
  // The wall corner is on the line of sight from the camera to the car at that moment.
  const Vector3d cam = T_wl.translation();
  const Vector3d dir = (c_world - cam).normalized();
  const double s = (is.wall_corner.x() - cam.x()) / dir.x();
  F6D_CHECK_NEAR(cam.z() + s * dir.z(), is.wall_corner.z(), 1e-9);
  // The ego car stops before the crossing car's lane.
  CHECK(is.scene.ego.pose(10.0).translation().z() + 2.5 < is.crossing_lane_z - 0.9);
  CHECK(is.pedestrians.size() == 2);
  CHECK(is.parked_cars.size() >= 3);
}

TEST_CASE("sim renderer: noise is deterministic, seeded and independent of the thread count") {
  DefaultRigOptions ro;
  ro.scale = 0.12;
  const auto rig = defaultRig(ro);
  const IntersectionScene is = intersectionScene();
  StereoPhotometric ph = defaultPhotometric();
  ph.left.noise_sigma = ph.right.noise_sigma = 3.0;
  RenderOptions opt;
  opt.supersampling = 2;
  opt.gt_right = kGtAll;
  auto render = [&](int threads, std::uint64_t seed, std::int64_t frame, StereoFrame& f) {
    RenderOptions o = opt;
    o.threads = threads;
    o.seed = seed;
    StereoRenderer<Equidistant<double>> r(rig, ph, o);
    r.render(is.scene, 0.8, f, frame);
  };
  StereoFrame a, b, c, d, e;
  render(1, 5, 3, a);
  render(2, 5, 3, b);
  render(2, 5, 3, c);
  render(2, 6, 3, d);
  render(2, 5, 4, e);
  CHECK(sameImage(a.left, b.left));
  CHECK(sameImage(a.right, b.right));
  CHECK(sameImage(a.gt_left.range, b.gt_left.range));
  CHECK(sameImage(a.gt_right.object_id, b.gt_right.object_id));
  CHECK(sameImage(b.left, c.left));
  CHECK(!sameImage(a.left, d.left));
  CHECK(!sameImage(a.left, e.left));

  // The noise has the requested standard deviation (pixels away from clipping).
  StereoPhotometric clean = ph;
  clean.left.noise_sigma = clean.right.noise_sigma = 0.0;
  RenderOptions of = opt;
  of.float_output = true;
  StereoRenderer<Equidistant<double>> rn(rig, ph, of), rc(rig, clean, of);
  StereoFrame fn, fc;
  rn.render(is.scene, 0.8, fn, 1);
  rc.render(is.scene, 0.8, fc, 1);
  double s = 0.0, s2 = 0.0;
  int n = 0;
  for (int y = 0; y < fn.left.height(); ++y)
    for (int x = 0; x < fn.left.width(); ++x) {
      const double g = fc.left_grey(x, y);
      if (g < 20.0 || g > 235.0) continue;
      const double dlt = fn.left_grey(x, y) - g;
      s += dlt;
      s2 += dlt * dlt;
      ++n;
    }
  REQUIRE(n > 1000);
  F6D_CHECK_NEAR(s / n, 0.0, 0.3);
  F6D_CHECK_NEAR(std::sqrt(s2 / n), 3.0, 0.3);
}

TEST_CASE("sim renderer: photometric model (gain, offset, gamma, vignetting, blur)") {
  // A camera looking at a uniform grey wall filling the image: radiance is known exactly.
  Scene s;
  s.has_ground = false;
  s.light.ambient = 1.0f;
  s.light.diffuse = 0.0f;
  const std::uint16_t grey = s.addTexture(Texture::noise(0.4f, 0.0f, 1.0f, 1));
  s.addStaticBox("wall", poseAt({0.0, 0.0, 10.0}), {100.0, 100.0, 1.0}, grey, grey);
  const Pinhole<double> cam(60.0, 60.0, 31.5, 23.5);
  Photometric ph;
  ph.gain = 0.9;
  ph.offset = 5.0;
  ph.gamma = 2.0;
  RenderOptions opt;
  opt.supersampling = 1;
  CameraRenderer<Pinhole<double>> r(cam, Size{64, 48}, Isometry3d::Identity(), ph, 0, opt);
  Image<std::uint8_t> img;
  Image<float> g;
  r.render(s, FrameSpec{}, img, nullptr, kGtNone, &g);
  const double expected = 255.0 * 0.9 * std::sqrt(0.4) + 5.0;
  F6D_CHECK_NEAR(g(10, 10), expected, 1e-3);
  CHECK(img(10, 10) == static_cast<int>(std::lround(expected)));
  // Vignetting darkens the corners by (1 - k) in radiance, keeps the centre.
  ph.vignetting = 0.5;
  r.setPhotometric(ph);
  r.render(s, FrameSpec{}, img, nullptr, kGtNone, &g);
  F6D_CHECK_NEAR(g(0, 0), 255.0 * 0.9 * std::sqrt(0.4 * 0.5) + 5.0, 1e-3);
  CHECK(g(32, 24) > g(0, 0) + 20.0f);
  // Blur keeps a uniform image uniform (normalised kernel, clamped borders).
  ph.vignetting = 0.0;
  ph.blur_sigma = 1.5;
  r.setPhotometric(ph);
  r.render(s, FrameSpec{}, img, nullptr, kGtNone, &g);
  F6D_CHECK_NEAR(g(0, 0), expected, 1e-3);
  F6D_CHECK_NEAR(g(40, 30), expected, 1e-3);
}

TEST_CASE("sim: invalid inputs throw f6d::InvalidArgument") {
  const Pinhole<double> cam;
  CHECK_THROWS_AS(CameraRenderer<Pinhole<double>>(cam, Size{0, 10}, Isometry3d::Identity()),
                  InvalidArgument);
  RenderOptions bad;
  bad.supersampling = 9;
  CHECK_THROWS_AS(
      CameraRenderer<Pinhole<double>>(cam, Size{16, 16}, Isometry3d::Identity(), {}, 0, bad),
      InvalidArgument);
  bad = {};
  bad.tile_size = 2;
  CHECK_THROWS_AS(bad.validate(), InvalidArgument);
  Photometric ph;
  ph.gain = 0.0;
  CHECK_THROWS_AS(ph.validate(), InvalidArgument);
  ph = {};
  ph.vignetting = 1.5;
  CHECK_THROWS_AS(ph.validate(), InvalidArgument);
  ph = {};
  ph.noise_sigma = -1.0;
  CHECK_THROWS_AS(ph.validate(), InvalidArgument);

  Texture t;
  t.wavelength = 0.0f;
  CHECK_THROWS_AS(t.validate(), InvalidArgument);
  Scene s;
  CHECK_THROWS_AS(s.addTexture(t), InvalidArgument);
  CHECK_THROWS_AS(s.addTexture(Texture::chessboard(1, 5, 0.1f, 0.0f)), InvalidArgument);
  CHECK_THROWS_AS(s.object(7), InvalidArgument);
  ChessboardSpec spec;
  spec.square = -0.1;
  CHECK_THROWS_AS(s.addChessboard(spec, Isometry3d::Identity()), InvalidArgument);

  // A box that uses a texture index the scene does not have: render throws, nothing else.
  Scene s2;
  s2.addStaticBox("box", poseAt({0.0, 0.0, 5.0}), {1.0, 1.0, 1.0}, 3, 3);
  CameraRenderer<Pinhole<double>> r(Pinhole<double>(50, 50, 15.5, 15.5), Size{32, 32},
                                    Isometry3d::Identity());
  Image<std::uint8_t> img;
  CHECK_THROWS_AS(r.render(s2, FrameSpec{}, img), InvalidArgument);
  CHECK_THROWS_AS(s2.addBox(s2.objects[0].id, Isometry3d::Identity(), {-1.0, 1.0, 1.0}, 0, 0),
                  InvalidArgument);
  FrameSpec nan_frame;
  nan_frame.time = std::numeric_limits<double>::quiet_NaN();
  Scene ok;
  CHECK_THROWS_AS(r.render(ok, nan_frame, img), InvalidArgument);
  CHECK_THROWS_AS(r.render(ok, FrameSpec{}, img, nullptr, 0x100u), InvalidArgument);

  // Flow without points, disparity on an unrectified rig.
  GroundTruth empty;
  FlowGroundTruth flow;
  CHECK_THROWS_AS(r.flow(ok, FrameSpec{}, empty, FrameSpec{}, flow), InvalidArgument);
  DefaultRigOptions ro;
  ro.scale = 0.05;
  const auto rig = defaultRig(ro);
  StereoRenderer<Equidistant<double>> sr(rig);
  StereoFrame f;
  sr.render(ok, 0.0, f);
  Image<float> disp;
  Image<std::uint8_t> status;
  CHECK_THROWS_AS(sr.disparity(ok, f, disp, status), InvalidArgument);
  ro.scale = 0.0;
  CHECK_THROWS_AS(defaultRig(ro), InvalidArgument);
  IntersectionOptions io;
  io.crossing_speed = 0.0;
  CHECK_THROWS_AS(intersectionScene(io), InvalidArgument);
  CalibrationOptions co;
  co.poses = 0;
  CHECK_THROWS_AS(calibrationSequence(rig, co), InvalidArgument);
  Image<float> depth(4, 4, 1.0f);
  Image<Rgb8> rgb(5, 4);
  CHECK_THROWS_AS(viz::colorizeDepth(depth, rgb.view()), InvalidArgument);
}

TEST_CASE(
    "sim scenes: lab targets at the distances of Table 1, calibration poses cover the image") {
  const auto rig = defaultRig(DefaultRigOptions{0.25});
  const LabScene lab = labScene(rig.T_vehicle_left);
  lab.scene.validate();
  const std::pair<const char*, double> table[] = {{"l cabinet", 6.74},
                                                  {"r cabinet", 5.37},
                                                  {"plant", 4.99},
                                                  {"drawer", 10.36},
                                                  {"r screen", 9.70}};
  for (const auto& [name, dist] : table) {
    const auto it = std::find_if(lab.targets.begin(), lab.targets.end(),
                                 [&](const LabTarget& t) { return t.name == name; });
    REQUIRE(it != lab.targets.end());
    F6D_CHECK_NEAR(it->distance, dist, 1e-9);
  }
  // The rendered ground truth sees every target at its distance (not occluded).
  RenderOptions opt;
  opt.supersampling = 1;
  CameraRenderer<Equidistant<double>> r(rig.left, rig.image_size, rig.T_vehicle_left, {}, 0, opt);
  Image<std::uint8_t> img;
  GroundTruth gt;
  r.render(lab.scene, FrameSpec{}, img, &gt);
  CHECK(lab.targets.size() == 8);
  for (const LabTarget& t : lab.targets) {
    CAPTURE(t.name);
    CHECK(t.distance > 4.9);
    CHECK(t.distance < 12.5);
    Eigen::Vector2d uv;
    REQUIRE(r.projectToImage(t.point_left, uv));
    const int x = static_cast<int>(std::lround(uv.x())), y = static_cast<int>(std::lround(uv.y()));
    CHECK(gt.object_id(x, y) == t.object);
    F6D_CHECK_NEAR(gt.range(x, y), t.distance, 0.02 * t.distance);
  }

  // Calibration: 25 poses of the paper's 9 x 9 board of 80 mm fields; the visible corners
  // reach every cell of a 4 x 4 grid over the left image, boards are tilted.
  const CalibrationSequence seq = calibrationSequence(rig);
  REQUIRE(seq.scenes.size() == 25);
  CHECK(seq.board.rows == 9);
  CHECK(seq.board.square == 0.08);
  CameraRenderer<Equidistant<double>> right(rig.right, rig.image_size,
                                            rig.T_vehicle_left * rig.T_left_right);
  int cells[4][4] = {};
  int tilted = 0, good_poses = 0;
  for (std::size_t i = 0; i < seq.scenes.size(); ++i) {
    const auto cl = r.chessboardCorners(seq.scenes[i], FrameSpec{});
    const auto cr = right.chessboardCorners(seq.scenes[i], FrameSpec{});
    REQUIRE(cl.size() == 64);
    int vis_l = 0, vis_r = 0;
    for (const auto& c : cl) {
      if (!c.visible) continue;
      ++vis_l;
      cells[std::min(3, static_cast<int>(4 * c.uv.y() / rig.image_size.height))]
           [std::min(3, static_cast<int>(4 * c.uv.x() / rig.image_size.width))]++;
    }
    for (const auto& c : cr) vis_r += c.visible ? 1 : 0;
    if (vis_l >= 32 && vis_r >= 32) ++good_poses;
    const Isometry3d& T = seq.T_left_board[i];
    const Vector3d view = (T * seq.board.center()).normalized();
    const double tilt = std::acos(std::clamp(view.dot(T.linear().col(2)), -1.0, 1.0));
    if (tilt > deg(20.0)) ++tilted;
  }
  for (auto& row : cells)
    for (int c : row) CHECK(c > 0);
  CHECK(good_poses >= 20);
  CHECK(tilted >= 15);
}

TEST_CASE("viz colormap: ramp ends, inverse-depth scale, sky and invalid colours") {
  CHECK(viz::rampColor(0.0f) == Rgb8{230, 20, 20});
  CHECK(viz::rampColor(1.0f) == Rgb8{30, 60, 200});
  CHECK(viz::rampColor(2.0f) == viz::rampColor(1.0f));
  CHECK(viz::rampColor(std::numeric_limits<float>::quiet_NaN()) == Rgb8{0, 0, 0});
  Image<float> d(4, 1);
  d(0, 0) = 2.0f;
  d(1, 0) = 100.0f;
  d(2, 0) = std::numeric_limits<float>::infinity();
  d(3, 0) = std::numeric_limits<float>::quiet_NaN();
  viz::DepthColorOptions o;
  const Image<Rgb8> c = viz::colorizeDepth(d, o);
  CHECK(c(0, 0) == viz::rampColor(0.0f));
  CHECK(c(1, 0) == viz::rampColor(1.0f));
  CHECK(c(2, 0) == o.infinite);
  CHECK(c(3, 0) == o.invalid);
  // 1/d is linear: the midpoint of 1/2 and 1/100 maps to 0.5.
  Image<float> m(1, 1, 1.0f / (0.5f * (1.0f / 2.0f + 1.0f / 100.0f)));
  const Rgb8 mid = viz::colorizeDepth(m, o)(0, 0), ref = viz::rampColor(0.5f);
  CHECK(std::abs(mid.r - ref.r) <= 1);
  CHECK(std::abs(mid.g - ref.g) <= 1);
  CHECK(std::abs(mid.b - ref.b) <= 1);
}
