// Rendered sequences for 6D Vision and their scoring: the intersection's variants leave the
// default scene unchanged, the static variant has no moving object, FrameTruth against finite
// differences of the scene's motion model, the crossing car's appearance in the rectified
// image, the rectified ground truth against Eq. 5 and the rectification map, and the scoring
// functions on hand-made cases.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Cholesky>
#include <catch2/catch.hpp>

#include "f6d/camera/cylindrical.hpp"
#include "f6d/camera/equidistant.hpp"
#include "f6d/camera/pinhole.hpp"
#include "f6d/eval/sixd_eval.hpp"
#include "f6d/rectify/rectification.hpp"
#include "f6d/sim/renderer.hpp"
#include "f6d/sim/rig.hpp"
#include "f6d/sim/scenes.hpp"
#include "f6d/sim/sequence.hpp"
#include "test_support.hpp"

using namespace f6d;
using namespace f6d::sim;

// Every member of the sequence renderer, for the cylindrical and the planar rectification.
template class f6d::sim::SequenceRenderer<f6d::Equidistant<double>>;
template class f6d::sim::SequenceRenderer<f6d::Equidistant<double>, f6d::Pinhole<double>>;

namespace {

using Camera = Equidistant<double>;
using Sequence = SequenceRenderer<Camera>;

// Fingerprint of a scene's content: every texture parameter, object, box, motion, the ground
// layout and the ego motion, values quantised to 1e-4 (so that it does not depend on the
// floating-point contraction of a build) and hashed with FNV-1a.
struct Fingerprint {
  std::uint64_t h = 1469598103934665603ull;
  void add(std::int64_t v) {
    for (int i = 0; i < 8; ++i) {
      h ^= static_cast<std::uint64_t>(v >> (8 * i)) & 0xffu;
      h *= 1099511628211ull;
    }
  }
  void addReal(double v) { add(static_cast<std::int64_t>(std::llround(v * 1e4))); }
  void addString(const std::string& s) {
    add(static_cast<std::int64_t>(s.size()));
    for (char c : s) add(c);
  }
  void addPose(const Isometry3d& T) {
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 4; ++c) addReal(T.matrix()(r, c));
  }
  void addTexture(const Texture& t) {
    add(static_cast<int>(t.pattern));
    for (float v : {t.albedo, t.contrast, t.wavelength, t.persistence, t.pattern_albedo, t.period_s,
                    t.period_t, t.feature_s, t.feature_t, t.variation, t.square, t.margin})
      addReal(v);
    for (int v : {t.octaves, t.rows, t.cols}) add(v);
    add(t.seed);
    const SurfaceWear& w = t.wear;
    for (float v : {w.grain, w.grain_wavelength, w.streaks, w.streak_length, w.streak_width,
                    w.stains, w.stain_size, w.stain_threshold, w.cracks, w.crack_width,
                    w.crack_spacing, w.patch_probability, w.patch_cell, w.patch_min_size,
                    w.patch_max_size, w.patch_low, w.patch_high, w.patch_joint})
      addReal(v);
    add(w.grain_octaves);
  }
  void addObject(const Object& o) {
    add(o.id);
    addString(o.name);
    add(static_cast<int>(o.cls));
    addPose(o.motion.T_world_object0);
    for (int i = 0; i < 3; ++i) addReal(o.motion.velocity[i]);
    addReal(o.motion.yaw_rate);
    add(static_cast<std::int64_t>(o.boxes.size()));
    for (const auto& b : o.boxes) {
      addPose(b.T_object_box);
      for (int i = 0; i < 3; ++i) addReal(b.half_size[i]);
      for (auto ti : b.texture) add(ti);
      add(b.seed);
    }
  }
};

std::uint64_t sceneFingerprint(const Scene& s) {
  Fingerprint f;
  f.add(static_cast<std::int64_t>(s.textures.size()));
  for (const auto& t : s.textures) f.addTexture(t);
  f.add(static_cast<std::int64_t>(s.objects.size()));
  for (const auto& o : s.objects) f.addObject(o);
  f.add(static_cast<std::int64_t>(s.chessboards.size()));
  f.add(s.has_ground);
  const auto& g = s.ground;
  for (const auto* t : {&g.asphalt, &g.paint, &g.sidewalk, &g.offroad}) f.addTexture(*t);
  f.addReal(g.sidewalk_width);
  for (const auto& r : g.roads) {
    f.add(r.axis);
    for (float v : {r.center, r.width, r.begin, r.end}) f.addReal(v);
  }
  for (const auto& m : g.markings) {
    f.add(m.axis);
    for (float v : {m.center, m.width, m.begin, m.end, m.dash, m.gap, m.phase}) f.addReal(v);
    f.add(m.skip_junctions);
  }
  for (float v : {s.sky.horizon, s.sky.zenith, s.sky.below, s.light.ambient, s.light.diffuse})
    f.addReal(v);
  for (int i = 0; i < 3; ++i) f.addReal(s.light.direction[i]);
  f.addPose(s.ego.T_world_vehicle0);
  for (double v : {s.ego.speed, s.ego.acceleration, s.ego.accel_start, s.ego.yaw_rate})
    f.addReal(v);
  f.add(static_cast<bool>(s.ego.custom));
  return f.h;
}

std::uint64_t objectFingerprint(const Object& o) {
  Fingerprint f;
  f.addObject(o);
  return f.h;
}
std::uint64_t textureFingerprint(const Texture& t) {
  Fingerprint f;
  f.addTexture(t);
  return f.h;
}

// Yaw angle of a rotation about +y.
double yawOf(const Eigen::Matrix3d& R) {
  return std::atan2(R(0, 2), R(2, 2));
}

// A rig at a quarter or half of the paper's resolution, with the rectified size scaled alike.
SequenceOptions sequenceOptions(double scale, double rate) {
  SequenceOptions so;
  so.frame_rate = rate;
  so.rectification.size =
      Size{static_cast<int>(std::lround(1628 * scale)), static_cast<int>(std::lround(400 * scale))};
  so.render.supersampling = 1;
  return so;
}

// Smallest distance (m), over t in [0, t_end] every 0.05 s, between the outline of the ego
// vehicle (1.8 m x 4.5 m, the left camera 0.65 m from its left side and 1.9 m behind its front;
// points along the edges 0.5 m above the road) and the bounding box of any object.
double egoClearance(const Scene& s, double t_end, std::string& closest) {
  double best = std::numeric_limits<double>::infinity();
  FrameTruth ft;
  for (double t = 0.0; t <= t_end + 1e-9; t += 0.05) {
    const Isometry3d T = s.ego.pose(t);
    computeFrameTruth(s, 0, t, T, T, ft);
    for (int i = 0; i <= 8; ++i) {
      const double a = i / 8.0;
      const Vector3d outline[4] = {{0.65 - 1.8 * a, 0.5, 1.9},
                                   {0.65 - 1.8 * a, 0.5, -2.6},
                                   {0.65, 0.5, 1.9 - 4.5 * a},
                                   {-1.15, 0.5, 1.9 - 4.5 * a}};
      for (const Vector3d& p : outline)
        for (const ObjectTruth& o : ft.objects) {
          const double d = o.distanceToBox(p);
          if (d < best) {
            best = d;
            closest = o.name + " at t = " + std::to_string(t);
          }
        }
    }
  }
  return best;
}

}  // namespace

TEST_CASE("sim sequence: the ego vehicle's path stays clear of every object") {
  IntersectionOptions plain, turn, turn_across, along, across;
  turn.moving_objects = false;
  turn.ego_yaw_rate = 0.36;
  turn.ego_deceleration = 0.0;
  turn.cyclist = turn.crossing_pedestrians = true;
  turn_across = turn;
  turn_across.cyclist_across = true;
  along.cyclist = along.crossing_pedestrians = true;
  across = along;
  across.cyclist_across = true;
  for (const IntersectionOptions* o : {&plain, &turn, &turn_across, &along, &across}) {
    const IntersectionScene is = intersectionScene(*o);
    std::string closest;
    const double c = egoClearance(is.scene, 6.0, closest);
    CAPTURE(o->ego_yaw_rate, o->cyclist, o->cyclist_across, closest, c);
    CHECK(c > 0.4);
  }
  // The turn ends heading +x in the cross road's far lane.
  const IntersectionScene is = intersectionScene(turn);
  const double t_quarter = 0.5 * kPi / 0.36;
  const Isometry3d T = is.scene.ego.pose(t_quarter);
  F6D_CHECK_NEAR(yawOf(T.linear()), 0.5 * kPi, 1e-9);
  F6D_CHECK_NEAR(T.translation().x(), 25.0, 1e-4);
  F6D_CHECK_NEAR(T.translation().z(), 25.0, 1e-4);
  CHECK(std::abs(T.translation().z() - is.crossing_lane_z) < 1.75);  // inside the far lane
}

TEST_CASE("sim sequence: the intersection's defaults are unchanged, variants come after") {
  // Reference fingerprints of the default scene and of one other configuration of the
  // original options: the variants' options at their defaults leave both unchanged.
  CHECK(sceneFingerprint(intersectionScene().scene) == 0x97f35a6d86261379ull);
  IntersectionOptions o3;
  o3.seed = 3;
  o3.ego_speed = 7.0;
  o3.visible_time = 1.4;
  CHECK(sceneFingerprint(intersectionScene(o3).scene) == 0x40e468e58f36450cull);
  const IntersectionScene base = intersectionScene();
  CHECK(base.cyclist == 0);
  CHECK(base.crossing_pedestrians.empty());
  CHECK(base.scene.ego.yaw_rate == 0.0);

  for (bool across : {false, true}) {
    IntersectionOptions o;
    o.cyclist = true;
    o.cyclist_across = across;
    o.crossing_pedestrians = true;
    const IntersectionScene v = intersectionScene(o);
    v.scene.validate();
    // The default scene's objects and textures come first, unchanged.
    REQUIRE(v.scene.objects.size() == base.scene.objects.size() + 3);
    REQUIRE(v.scene.textures.size() > base.scene.textures.size());
    for (std::size_t k = 0; k < base.scene.objects.size(); ++k)
      CHECK(objectFingerprint(v.scene.objects[k]) == objectFingerprint(base.scene.objects[k]));
    for (std::size_t k = 0; k < base.scene.textures.size(); ++k)
      CHECK(textureFingerprint(v.scene.textures[k]) == textureFingerprint(base.scene.textures[k]));
    CHECK(v.crossing_car == base.crossing_car);
    CHECK(v.cyclist == kFirstObjectId + base.scene.objects.size());
    REQUIRE(v.crossing_pedestrians.size() == 2);
    // The cyclist: about 1.8 m long and 1.8 m high, moving at cyclist_speed.
    FrameTruth ft;
    computeFrameTruth(v.scene, 0, 0.0, v.scene.ego.pose(0.0), v.scene.ego.pose(0.0), ft);
    const ObjectTruth* c = ft.find(v.cyclist);
    REQUIRE(c != nullptr);
    CHECK(c->name == "cyclist");
    CHECK(c->moving);
    F6D_CHECK_NEAR(c->box_max.z() - c->box_min.z(), 1.8, 0.1);
    F6D_CHECK_NEAR(c->box_max.y(), 1.8, 0.05);
    F6D_CHECK_NEAR(c->box_min.y(), 0.0, 1e-12);
    F6D_CHECK_NEAR(c->velocity.norm(), o.cyclist_speed, 1e-12);
    if (across) {
      // On the cross road's near lane, at the ego lane's centre at visible_time.
      const Vector3d p = v.scene.objectPose(v.cyclist, o.visible_time).translation();
      F6D_CHECK_NEAR(p.x(), 0.0, 1e-9);
      F6D_CHECK_NEAR(p.z(), v.cross_road_z - 1.75, 1e-9);
      CHECK(c->velocity.x() < 0.0);
    } else {
      F6D_CHECK_NEAR(c->position.x(), -1.1, 1e-12);
      CHECK(c->velocity.z() > 0.0);
    }
  }

  // Crossing pedestrians, also with a turning ego vehicle: at crossing_time the first is on
  // the ego vehicle's centre line crossing_distance ahead, the second 3 m further and 1.5 m
  // to the right; both walk towards the vehicle's +x at 1.5 m/s.
  for (double yaw_rate : {0.0, 0.12}) {
    IntersectionOptions o;
    o.crossing_pedestrians = true;
    o.ego_yaw_rate = yaw_rate;
    const IntersectionScene v = intersectionScene(o);
    CHECK(v.scene.ego.yaw_rate == yaw_rate);
    FrameTruth ft;
    const Isometry3d T = v.scene.ego.pose(o.crossing_time);
    computeFrameTruth(v.scene, 0, o.crossing_time, T, T, ft);
    const ObjectTruth& a = *ft.find(v.crossing_pedestrians[0]);
    const ObjectTruth& b = *ft.find(v.crossing_pedestrians[1]);
    CHECK((a.position - Vector3d(0.0, 0.0, 11.0)).norm() < 1e-9);
    CHECK((b.position - Vector3d(-1.5, 0.0, 14.0)).norm() < 1e-9);
    for (const ObjectTruth* p : {&a, &b}) {
      CHECK(p->object_class == ObjectClass::kPedestrian);
      CHECK((p->velocity - Vector3d(1.5, 0.0, 0.0)).norm() < 1e-9);
    }
  }

  IntersectionOptions bad;
  bad.ego_yaw_rate = 2.0;
  CHECK_THROWS_AS(intersectionScene(bad), InvalidArgument);
  bad = {};
  bad.cyclist_speed = 0.0;
  CHECK_THROWS_AS(intersectionScene(bad), InvalidArgument);
  bad = {};
  bad.crossing_distance = std::numeric_limits<double>::quiet_NaN();
  CHECK_THROWS_AS(intersectionScene(bad), InvalidArgument);
  bad = {};
  bad.crossing_pedestrian_speed = -1.5;
  CHECK_THROWS_AS(intersectionScene(bad), InvalidArgument);
}

TEST_CASE("sim sequence: static variant with a driving, turning ego vehicle") {
  IntersectionOptions o;
  o.moving_objects = false;
  o.ego_yaw_rate = 0.36;
  o.ego_deceleration = 0.0;
  o.cyclist = true;
  o.crossing_pedestrians = true;
  const IntersectionScene is = intersectionScene(o);
  for (const Object& obj : is.scene.objects) {
    CAPTURE(obj.name);
    CHECK(obj.motion.isStatic());
  }
  const double rate = 10.0, dt = 1.0 / rate;
  Sequence seq(is.scene, defaultRig(DefaultRigOptions{0.25}), sequenceOptions(0.5, rate));
  FrameTruth prev, cur;
  GroundTruth gt;
  for (int k : {0, 6, 7, 15, 35}) {
    seq.renderTruth(k, cur, gt);
    CAPTURE(k);
    CHECK(cur.index == k);
    F6D_CHECK_NEAR(cur.time, k * dt, 1e-12);
    CHECK(cur.movingCount() == 0);
    F6D_CHECK_NEAR(cur.speed, 9.0, 1e-12);
    F6D_CHECK_NEAR(cur.yaw_rate, 0.36, 1e-12);
    if (k == 0) {
      CHECK(cur.T_curr_prev.isApprox(Isometry3d::Identity(), 1e-15));
    } else {
      // Ry(-w dt): the previous frame's axes seen from the current one; the chord of a circle
      // of radius v / w; static object origins map by T_curr_prev.
      F6D_CHECK_NEAR(yawOf(cur.T_curr_prev.linear()), -0.36 * dt, 1e-12);
      const double chord = 2.0 * (9.0 / 0.36) * std::sin(0.5 * 0.36 * dt);
      F6D_CHECK_NEAR(cur.T_curr_prev.translation().norm(), chord, 1e-7);
      CHECK(cur.T_curr_prev.translation().z() < 0.0);
      if (k == 7) {
        double worst = 0.0;
        for (std::size_t i = 0; i < cur.objects.size(); ++i)
          worst = std::max(
              worst, (cur.objects[i].position - cur.T_curr_prev * prev.objects[i].position).norm());
        CHECK(worst < 1e-9);
      }
    }
    // Static world: zero velocities in the truth and in every rectified pixel.
    int surfaces = 0, nonzero = 0;
    for (int y = 0; y < gt.velocity.height(); ++y)
      for (int x = 0; x < gt.velocity.width(); ++x) {
        const Float3 v = gt.velocity(x, y);
        if (!std::isfinite(v.x)) continue;
        ++surfaces;
        nonzero += v.x != 0.0f || v.y != 0.0f || v.z != 0.0f;
      }
    CHECK(surfaces > gt.velocity.width() * gt.velocity.height() / 2);
    CHECK(nonzero == 0);
    for (const ObjectTruth& ot : cur.objects) CHECK(ot.velocity.norm() == 0.0);
    // Phantom-free truth: every object estimate, even one on a visible object, is a phantom.
    std::vector<eval::ObjectEstimate> est;
    for (const ObjectTruth& ot : cur.objects)
      if (ot.visible_pixels > 0) {
        eval::ObjectEstimate e;
        e.position = ot.center().cast<float>();
        e.velocity = Eigen::Vector3f(1.0f, 0.0f, 0.0f);
        est.push_back(e);
      }
    REQUIRE(est.size() >= 2);
    std::vector<eval::ObjectMatch> m(est.size());
    eval::scoreObjects(cur, est.data(), static_cast<int>(est.size()), m.data());
    const auto s = eval::summarizeObjects(cur, m.data(), static_cast<int>(m.size()));
    CHECK(s.phantoms == static_cast<int>(est.size()));
    CHECK(s.moving_visible == 0);
    prev = cur;
  }
}

TEST_CASE("sim sequence: FrameTruth against finite differences of the scene's motion") {
  IntersectionOptions o;
  o.cyclist = true;
  o.crossing_pedestrians = true;
  o.ego_yaw_rate = 0.05;
  const IntersectionScene is = intersectionScene(o);
  const double rate = 25.0, dt = 1.0 / rate;
  Sequence seq(is.scene, defaultRig(DefaultRigOptions{0.25}), sequenceOptions(0.5, rate));
  FrameTruth prev, cur;
  seq.frameTruth(29, prev);
  seq.frameTruth(30, cur);
  REQUIRE(cur.movingCount() == 6);  // crossing car, cyclist, 2 + 2 pedestrians
  const double t = cur.time, h = 1e-4;
  const Isometry3d T_vw = is.scene.ego.pose(t).inverse();
  for (std::size_t i = 0; i < cur.objects.size(); ++i) {
    const ObjectTruth& ot = cur.objects[i];
    const Object& obj = is.scene.objects[i];
    CAPTURE(ot.name);
    CHECK(ot.id == obj.id);
    CHECK((ot.position - T_vw * obj.motion.pose(t).translation()).norm() < 1e-12);
    // Velocity over ground in vehicle axes: the world derivative of the origin, rotated.
    const Vector3d v_fd =
        T_vw.linear() *
        (obj.motion.pose(t + h).translation() - obj.motion.pose(t - h).translation()) / (2.0 * h);
    CHECK((ot.velocity - v_fd).norm() < 1e-7);
    CHECK(ot.moving == (v_fd.norm() > 0.0));
    // The 6D system model: p_k = T_curr_prev p_{k-1} + v_k dt and v_k = R_curr_prev v_{k-1}.
    const ObjectTruth& op = prev.objects[i];
    CHECK((ot.position - (cur.T_curr_prev * op.position + ot.velocity * dt)).norm() < 1e-9);
    CHECK((ot.velocity - cur.T_curr_prev.linear() * op.velocity).norm() < 1e-12);
  }
  // The ego odometry: speed and yaw rate from finite differences of the ego pose (a wider
  // step: the turning trajectory is integrated numerically, to about 1e-5 m).
  const double he = 1e-2;
  const Vector3d ve =
      T_vw.linear() *
      (is.scene.ego.pose(t + he).translation() - is.scene.ego.pose(t - he).translation()) /
      (2.0 * he);
  F6D_CHECK_NEAR(cur.speed, ve.z(), 1e-3);
  F6D_CHECK_NEAR(cur.yaw_rate, 0.05, 1e-12);
  F6D_CHECK_NEAR(yawOf(cur.T_curr_prev.linear()), -0.05 * dt, 1e-12);

  // A custom trajectory: the odometry by differences of the pose.
  Scene custom = is.scene;
  custom.ego.custom = [](double tt) {
    Isometry3d T = Isometry3d::Identity();
    T.linear() = rotationY(0.2 * tt);
    T.translation() = Vector3d(0.0, 0.0, 6.0 * tt);
    return T;
  };
  double speed, yaw_rate;
  egoOdometry(custom.ego, 1.0, speed, yaw_rate);
  F6D_CHECK_NEAR(speed, 6.0 * std::cos(0.2), 1e-6);
  F6D_CHECK_NEAR(yaw_rate, 0.2, 1e-9);

  // The rectified truth's velocities are the objects' point velocities (vehicle axes).
  FrameTruth ft;
  GroundTruth gt;
  const int k = 32;
  seq.renderTruth(k, ft, gt);
  const Isometry3d& T_vr = seq.T_vehicle_rect();
  int checked = 0, missing = 0, off_box = 0;
  double worst = 0.0;
  for (int y = 0; y < gt.point.height(); ++y)
    for (int x = 0; x < gt.point.width(); ++x) {
      const ObjectId id = gt.object_id(x, y);
      if (id < kFirstObjectId || id == kNoPixel) continue;
      const ObjectTruth* ot = ft.find(id);
      if (ot == nullptr) {
        ++missing;
        continue;
      }
      if (!ot->moving) continue;
      const Float3 q = gt.point(x, y);
      const Vector3d pv = T_vr * Vector3d(q.x, q.y, q.z);
      const Float3 vq = gt.velocity(x, y);
      worst = std::max(worst, (Vector3d(vq.x, vq.y, vq.z) - ot->pointVelocity(pv)).norm());
      ++checked;
      // The point lies inside (on) the object's bounding box.
      off_box += !(ot->distanceToBox(pv) < 1e-3);
    }
  CAPTURE(checked);
  CHECK(missing == 0);
  CHECK(off_box == 0);
  CHECK(checked > 200);
  CHECK(worst < 1e-4);
}

TEST_CASE("sim sequence: the crossing car appears in the rectified image near visible_time") {
  const IntersectionScene is = intersectionScene();
  const double vt = 1.0;  // IntersectionOptions::visible_time
  for (double rate : {10.0, 25.0}) {
    // Full rectified resolution (1628 x 400 over 150 x 25 degrees); the fisheye rig's
    // resolution does not matter for the rectified truth.
    SequenceOptions so = sequenceOptions(1.0, rate);
    so.rectified_gt = kGtObjectId;
    Sequence seq(is.scene, defaultRig(DefaultRigOptions{0.25}), so);
    FrameTruth ft;
    GroundTruth gt;
    int first = -1, before = 0, first_pixels = 0;
    const int k0 = static_cast<int>(std::lround(0.5 * rate));
    const int k1 = static_cast<int>(std::lround(1.6 * rate));
    for (int k = k0; k <= k1 && first < 0; ++k) {
      seq.renderTruth(k, ft, gt);
      const int n = ft.find(is.crossing_car)->visible_pixels;
      if (n >= 400) {
        first = k;
        first_pixels = n;
      } else if (ft.time < vt - 0.2) {
        before = std::max(before, n);
      }
    }
    std::printf(
        "crossing car at %.0f Hz: first frame with >= 400 rectified pixels (1628x400): %d "
        "(t = %.2f s, %d pixels); before t = %.1f s at most %d pixels\n",
        rate, first, first >= 0 ? seq.time(first) : -1.0, first_pixels, vt - 0.2, before);
    CAPTURE(rate, first, before);
    REQUIRE(first >= 0);
    CHECK(before == 0);
    CHECK(seq.time(first) >= vt - 0.2);
    CHECK(seq.time(first) <= vt + 0.3);
  }
}

TEST_CASE("sim sequence: rectified truth agrees with Eq. 5 and the rectification map") {
  IntersectionOptions o;
  o.cyclist = true;
  const IntersectionScene is = intersectionScene(o);
  const auto rig = defaultRig(DefaultRigOptions{0.5});
  SequenceOptions so = sequenceOptions(0.5, 10.0);
  so.start_time = 0.5;
  so.render.gt_left = kGtObjectId | kGtPoint;
  Sequence seq(is.scene, rig, so);
  SequenceFrame f;
  seq.render(8, f);  // t = 1.3 s
  F6D_CHECK_NEAR(seq.time(8), 1.3, 1e-12);
  CHECK(f.stereo.spec.frame_index == 8);
  CHECK(f.stereo.left.size() == rig.image_size);
  CHECK(f.stereo.right.size() == rig.image_size);
  CHECK(f.truth.index == 8);
  const auto& map = seq.map();
  REQUIRE(f.rectified_gt.point.size() == map.size());
  REQUIRE(f.rectified_left.size() == map.size());
  // The virtual rig of eval::SyntheticGroundTruth (sim::rectifiedRig) is the same frame.
  const auto vrig = rectifiedRig(rig, map.camera(), map.camera(), map.size());
  CHECK((vrig.T_vehicle_left.matrix() - map.T_vehicle_rect().matrix()).norm() < 1e-12);

  const CylindricalStereo<double> geo = map.geometry();
  const Isometry3d T_left_rect = rig.T_vehicle_left.inverse() * map.T_vehicle_rect();
  const auto mask = map.validMask(StereoSide::kLeft);
  int surfaces = 0, bad_pix = 0, bad_tri = 0, bad_src = 0, in_mask = 0, same_id = 0;
  int no_measure = 0;
  double worst_pix = 0.0, worst_src = 0.0;
  const Size rs = map.size();
  for (int y = 0; y < rs.height; ++y)
    for (int x = 0; x < rs.width; ++x) {
      const ObjectId id = f.rectified_gt.object_id(x, y);
      if (id == kSkyId || id == kNoPixel) continue;
      ++surfaces;
      const Float3 q = f.rectified_gt.point(x, y);
      const Eigen::Vector3d p(q.x, q.y, q.z);
      // Eq. 5: the point projects to its pixel; the pixel with the point's disparity
      // triangulates back to the point.
      Eigen::Vector3d uvd, p2;
      if (!geo.measure(p, uvd)) {
        ++no_measure;
        continue;
      }
      const double e = std::hypot(uvd.x() - x, uvd.y() - y);
      worst_pix = std::max(worst_pix, e);
      if (!(e <= 2e-3)) ++bad_pix;
      if (!geo.triangulate(Eigen::Vector3d(x, y, uvd.z()), p2) ||
          !((p2 - p).norm() <= 2e-4 * p.norm()))
        ++bad_tri;
      // The map's source position of the pixel is the fisheye projection of the point.
      if (!mask(x, y)) continue;
      ++in_mask;
      Eigen::Vector2d src, uv;
      if (!map.sourcePoint(StereoSide::kLeft, Eigen::Vector2d(x, y), src) ||
          !rig.left.project(T_left_rect * p, uv)) {
        ++bad_src;
        continue;
      }
      const double es = (uv - src).norm();
      worst_src = std::max(worst_src, es);
      if (!(es <= 2e-3)) ++bad_src;
      // The fisheye render sees the same object there.
      const int xs = static_cast<int>(std::lround(src.x())),
                ys = static_cast<int>(std::lround(src.y()));
      if (xs >= 0 && ys >= 0 && xs < rig.image_size.width && ys < rig.image_size.height)
        same_id += f.stereo.gt_left.object_id(xs, ys) == id;
    }
  std::printf(
      "rectified truth (814x200): %d surface pixels, worst reprojection %.2e px (Eq. 5), worst "
      "map source position %.2e px, same object id in the fisheye truth %.4f\n",
      surfaces, worst_pix, worst_src, in_mask ? double(same_id) / in_mask : 0.0);
  CAPTURE(surfaces, in_mask, worst_pix, worst_src, same_id);
  CHECK(surfaces > rs.width * rs.height / 2);
  CHECK(no_measure == 0);
  CHECK(bad_pix == 0);
  CHECK(bad_tri == 0);
  CHECK(bad_src == 0);
  CHECK(in_mask > surfaces / 2);
  CHECK(same_id >= 0.97 * in_mask);
  // The cyclist and the crossing car show up with their pixel counts.
  const ObjectTruth* car = f.truth.find(is.crossing_car);
  const ObjectTruth* cyc = f.truth.find(is.cyclist);
  REQUIRE(car != nullptr);
  REQUIRE(cyc != nullptr);
  CAPTURE(car->visible_pixels, cyc->visible_pixels);
  CHECK(car->visible_pixels > 100);
  CHECK(cyc->visible_pixels > 100);
  long total = 0;
  for (const ObjectTruth& ot : f.truth.objects) total += ot.visible_pixels;
  CHECK(total <= surfaces);

  // The same truth with one thread.
  SequenceOptions one = so;
  one.render.threads = 1;
  Sequence seq1(is.scene, rig, one);
  FrameTruth ft1;
  GroundTruth gt1;
  seq1.renderTruth(8, ft1, gt1);
  CHECK(test::sameImage(gt1.object_id, f.rectified_gt.object_id));
  CHECK(test::sameImage(gt1.point, f.rectified_gt.point));
  CHECK(test::sameImage(gt1.velocity, f.rectified_gt.velocity));
  REQUIRE(ft1.objects.size() == f.truth.objects.size());
  for (std::size_t i = 0; i < ft1.objects.size(); ++i)
    CHECK(ft1.objects[i].visible_pixels == f.truth.objects[i].visible_pixels);

  // Invalid options.
  SequenceOptions bad = so;
  bad.frame_rate = 0.0;
  CHECK_THROWS_AS(Sequence(is.scene, rig, bad), InvalidArgument);
  bad = so;
  bad.rectified_gt = kGtPoint;
  CHECK_THROWS_AS(Sequence(is.scene, rig, bad), InvalidArgument);
  bad = so;
  bad.rectification.hfov_deg = 190.0;
  CHECK_THROWS_AS(Sequence(is.scene, rig, bad), InvalidArgument);
}

namespace {

// A hand-made 12 x 8 rectified ground truth, rectified frame = camera frame: columns 0-5 a
// plane Z = 10 of object 7 moving with (1, 0, 0.5) m/s, points p = (x - 5.5, y - 3.5, 10) *
// (0.1, 0.1, 1); columns 6-11 a static object 8 at Z = 20 except rows 0-1 (sky) and
// column 9 (Z = 30, a depth step).
GroundTruth handTruth() {
  GroundTruth gt;
  gt.flags = kGtPoint | kGtObjectId | kGtVelocity;
  const int W = 12, H = 8;
  gt.point.resize(W, H);
  gt.object_id.resize(W, H);
  gt.velocity.resize(W, H);
  const float nan = std::numeric_limits<float>::quiet_NaN();
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      if (x < 6) {
        gt.object_id(x, y) = 7;
        gt.point(x, y) = {0.1f * (x - 5.5f), 0.1f * (y - 3.5f), 10.0f};
        gt.velocity(x, y) = {1.0f, 0.0f, 0.5f};
      } else if (y < 2) {
        gt.object_id(x, y) = kSkyId;
        gt.point(x, y) = {nan, nan, nan};
        gt.velocity(x, y) = {nan, nan, nan};
      } else {
        const float z = x == 9 ? 30.0f : 20.0f;
        gt.object_id(x, y) = 8;
        gt.point(x, y) = {0.2f * (x - 5.5f), 0.2f * (y - 3.5f), z};
        gt.velocity(x, y) = {0.0f, 0.0f, 0.0f};
      }
    }
  return gt;
}

}  // namespace

TEST_CASE("eval 6D scoring: features against a hand-made truth") {
  const GroundTruth gt = handTruth();
  Isometry3d T_vr = Isometry3d::Identity();
  T_vr.linear() =
      (Eigen::AngleAxisd(kPi, Vector3d::UnitZ()) * Eigen::AngleAxisd(0.05, Vector3d::UnitX()))
          .toRotationMatrix();
  T_vr.translation() = Vector3d(0.0, 1.25, 0.3);
  auto trueState = [&](double x, double y) {
    const Vector3d p = T_vr * Vector3d(0.1 * (x - 5.5), 0.1 * (y - 3.5), 10.0);
    Eigen::Matrix<float, 6, 1> s;
    s << p.cast<float>(), 1.0f, 0.0f, 0.5f;
    return s;
  };
  std::vector<eval::FeatureEstimate> f(10);
  Eigen::Matrix<float, 6, 6> C = Eigen::Matrix<float, 6, 6>::Zero();
  C.diagonal() << 0.04f, 0.04f, 0.25f, 0.5f, 0.5f, 1.0f;
  for (auto& e : f) e.covariance = C;
  f[0].pixel = {2.0f, 3.0f};  // pixel centre, true state
  f[0].state = trueState(2.0, 3.0);
  f[0].updates = 5;
  f[1].pixel = {2.3f, 3.6f};  // sub-pixel, true state (linear surface)
  f[1].state = trueState(2.3, 3.6);
  f[2].pixel = {3.0f, 4.0f};  // known error
  f[2].state = trueState(3.0, 4.0);
  f[2].state[0] += 0.2f;
  f[2].state[2] -= 0.5f;
  f[2].state[3] += 1.0f;
  f[2].state[5] -= 0.5f;
  f[3].pixel = {5.4f, 4.0f};  // 3x3 spans objects 7 and 8
  f[4].pixel = {7.0f, 2.0f};  // next to the sky
  f[5].pixel = {8.0f, 5.0f};  // next to the depth step at column 9
  f[6].pixel = {7.0f, 5.0f};  // static object 8, 1 px from the step: its 3x3 is flat
  f[6].state << (T_vr * Vector3d(0.2 * 1.5, 0.2 * 1.5, 20.0)).cast<float>(), 0.0f, 0.0f, 0.0f;
  f[7].pixel = {0.4f, 3.0f};  // 3x3 leaves the image
  f[8].pixel = {std::numeric_limits<float>::quiet_NaN(), 2.0f};
  f[9].pixel = {2.0f, 3.0f};  // not positive definite covariance
  f[9].state = trueState(2.0, 3.0);
  f[9].covariance(0, 0) = -1.0f;
  std::vector<eval::FeatureScore> s(f.size());
  eval::scoreFeatures(gt, T_vr, f.data(), static_cast<int>(f.size()), s.data());

  for (int i : {0, 1}) {
    CAPTURE(i);
    CHECK(s[i].valid);
    CHECK(s[i].object == 7);
    CHECK(s[i].moving);
    CHECK(s[i].position_error < 1e-5f);
    CHECK(s[i].velocity_error < 1e-6f);
    CHECK(s[i].lateral_velocity_error < 1e-6f);
    CHECK(s[i].nees < 1e-8f);
  }
  CHECK(s[0].updates == 5);
  F6D_CHECK_NEAR(s[0].range, std::sqrt(0.35 * 0.35 + 0.05 * 0.05 + 100.0), 1e-5);
  F6D_CHECK_NEAR(s[0].azimuth_deg, std::atan2(0.35, 10.0) * 180.0 / kPi, 1e-4);
  CHECK(s[2].valid);
  F6D_CHECK_NEAR(s[2].position_error, std::hypot(0.2, 0.5), 1e-5);
  F6D_CHECK_NEAR(s[2].velocity_error, std::hypot(1.0, 0.5), 1e-5);
  F6D_CHECK_NEAR(s[2].lateral_velocity_error, 1.0, 1e-5);
  F6D_CHECK_NEAR(s[2].nees, 0.04 / 0.04 + 0.25 / 0.25 + 1.0 / 0.5 + 0.25 / 1.0, 1e-4);
  CHECK_FALSE(s[3].valid);
  CHECK_FALSE(s[4].valid);
  CHECK_FALSE(s[5].valid);
  CHECK(s[6].valid);
  CHECK(s[6].object == 8);
  CHECK_FALSE(s[6].moving);
  CHECK(s[6].position_error < 1e-5f);
  CHECK_FALSE(s[7].valid);
  CHECK_FALSE(s[8].valid);
  CHECK(s[9].valid);
  CHECK(std::isnan(s[9].nees));
  for (const auto& sc : s)
    if (!sc.valid) CHECK(std::isnan(sc.position_error));

  // Summaries.
  const eval::FeatureSummary all = eval::summarizeFeatures(s.data(), static_cast<int>(s.size()));
  CHECK(all.total == 10);
  CHECK(all.valid == 5);
  CHECK(all.used == 5);
  CHECK(all.nees.nan_count == 1);
  CHECK(all.nees.count == 4);
  eval::FeatureFilter moving_only;
  moving_only.moving = 1;
  CHECK(eval::summarizeFeatures(s.data(), 10, moving_only).used == 4);
  eval::FeatureFilter updated;
  updated.min_updates = 1;
  CHECK(eval::summarizeFeatures(s.data(), 10, updated).used == 1);
  std::vector<float> vals = {3.0f, std::numeric_limits<float>::quiet_NaN(), 1.0f, 2.0f, 4.0f};
  const eval::ErrorSummary es = eval::summarize(vals);
  CHECK(es.count == 4);
  CHECK(es.nan_count == 1);
  F6D_CHECK_NEAR(es.mean, 2.5, 1e-12);
  F6D_CHECK_NEAR(es.median, 2.0, 1e-12);
  F6D_CHECK_NEAR(es.rms, std::sqrt(7.5), 1e-12);
  F6D_CHECK_NEAR(es.p90, 3.0, 1e-12);
  F6D_CHECK_NEAR(es.max, 4.0, 1e-12);

  // Bad inputs.
  GroundTruth no_vel = gt;
  no_vel.flags = kGtPoint | kGtObjectId;
  CHECK_THROWS_AS(eval::scoreFeatures(no_vel, T_vr, f.data(), 1, s.data()), InvalidArgument);
  CHECK_THROWS_AS(eval::scoreFeatures(gt, T_vr, nullptr, 1, s.data()), InvalidArgument);
  CHECK_THROWS_AS(eval::scoreFeatures(gt, T_vr, f.data(), -1, s.data()), InvalidArgument);
  eval::scoreFeatures(gt, T_vr, nullptr, 0, nullptr);
}

TEST_CASE("eval 6D scoring: object matches, phantoms, detection latency") {
  FrameTruth truth;
  truth.index = 3;
  truth.objects.resize(3);
  // Object 2: a moving car-sized box 10 m ahead, 4 m to the right, driving in +x at 10 m/s.
  ObjectTruth& car = truth.objects[0];
  car.id = 2;
  car.moving = true;
  car.T_vehicle_object.translation() = Vector3d(-4.0, 0.0, 10.0);
  car.position = car.T_vehicle_object.translation();
  car.velocity = Vector3d(10.0, 0.0, 0.0);
  car.box_min = Vector3d(-0.9, 0.0, -2.2);
  car.box_max = Vector3d(0.9, 1.5, 2.2);
  car.visible_pixels = 900;
  // Object 3: a parked (static) car 5 m to the left; object 4: a moving one hidden.
  ObjectTruth& parked = truth.objects[1];
  parked = car;
  parked.id = 3;
  parked.moving = false;
  parked.velocity.setZero();
  parked.T_vehicle_object.translation() = Vector3d(5.0, 0.0, 10.0);
  ObjectTruth& hidden = truth.objects[2];
  hidden = car;
  hidden.id = 4;
  hidden.T_vehicle_object.translation() = Vector3d(-30.0, 0.0, 40.0);
  hidden.visible_pixels = 10;

  std::vector<eval::ObjectEstimate> e(5);
  e[0].position = {-4.5f, 0.8f, 9.0f};  // inside the car's box
  e[0].velocity = {9.0f, 0.0f, 0.0f};
  e[1].position = {-1.1f, 0.8f, 10.0f};  // 2 m beside it
  e[1].velocity = {0.0f, 0.0f, 10.0f};
  e[2].position = {0.0f, 0.8f, 10.0f};  // 3.1 m away: outside the gate
  e[3].position = {5.0f, 0.8f, 10.0f};  // on the static car
  e[3].velocity = {1.0f, 0.0f, 0.0f};
  e[4].position = {std::numeric_limits<float>::quiet_NaN(), 0.0f, 0.0f};
  std::vector<eval::ObjectMatch> m(e.size());
  eval::scoreObjects(truth, e.data(), 5, m.data());
  CHECK(m[0].truth_index == 0);
  CHECK(m[0].position_error == 0.0f);
  F6D_CHECK_NEAR(m[0].center_error, std::hypot(0.5, 0.05, 1.0), 1e-5);
  F6D_CHECK_NEAR(m[0].speed_error, 1.0, 1e-5);
  F6D_CHECK_NEAR(m[0].direction_error_deg, 0.0, 1e-3);
  CHECK(m[1].truth_index == 0);
  F6D_CHECK_NEAR(m[1].position_error, 2.0, 1e-5);
  F6D_CHECK_NEAR(m[1].direction_error_deg, 90.0, 1e-3);
  CHECK(m[2].truth_index == -1);
  CHECK(std::isnan(m[2].position_error));
  CHECK(m[3].truth_index == -1);
  CHECK(m[4].truth_index == -1);
  eval::ObjectGate wide;
  wide.distance = 3.5;
  eval::scoreObjects(truth, e.data() + 2, 1, m.data() + 2, wide);
  CHECK(m[2].truth_index == 0);
  const auto sum = eval::summarizeObjects(truth, m.data(), 5);
  CHECK(sum.estimates == 5);
  CHECK(sum.phantoms == 2);
  CHECK(sum.moving_visible == 1);
  CHECK(sum.detected == 1);
  CHECK_THROWS_AS(eval::scoreObjects(truth, nullptr, 1, m.data()), InvalidArgument);
  wide.distance = -1.0;
  CHECK_THROWS_AS(eval::scoreObjects(truth, e.data(), 1, m.data(), wide), InvalidArgument);

  // Latency: visible (>= 400 px) from frame 3, detected in frame 5.
  eval::DetectionLatency lat(400);
  FrameTruth t = truth;
  eval::ObjectMatch none[1] = {};
  none[0].truth_index = -1;
  for (int k = 0; k < 8; ++k) {
    t.index = k;
    t.objects[0].visible_pixels = k >= 3 ? 900 : 100;
    eval::ObjectMatch hit = {};
    hit.truth_index = 0;
    lat.add(t, k >= 5 || k == 1 ? &hit : none, 1);
  }
  CHECK(lat.firstVisible(2) == 3);
  CHECK(lat.firstDetected(2) == 5);
  CHECK(lat.latencyFrames(2) == 2);
  CHECK(lat.firstVisible(4) == -1);
  CHECK(lat.latencyFrames(4) == -1);
  CHECK(lat.firstVisible(3) == -1);  // static
}

TEST_CASE("eval 6D scoring: chi-square quantiles and the NEES band of a consistent filter") {
  // Reference values of the chi-square distribution.
  F6D_CHECK_NEAR(eval::chi2Quantile(0.95, 6), 12.591587243743977, 1e-8);
  F6D_CHECK_NEAR(eval::chi2Quantile(0.025, 6), 1.2373442457912045, 1e-8);
  F6D_CHECK_NEAR(eval::chi2Quantile(0.975, 6), 14.449375335447922, 1e-8);
  F6D_CHECK_NEAR(eval::chi2Cdf(6.0, 6), 0.5768099188731565, 1e-12);
  F6D_CHECK_NEAR(eval::chi2Cdf(2.0, 1), 0.8427007929497149, 1e-12);
  F6D_CHECK_NEAR(eval::chi2Quantile(0.5, 600), 599.3334, 1e-3);
  const eval::NeesBand b1 = eval::neesBand(6, 1);
  F6D_CHECK_NEAR(b1.lo, 1.2373442457912045, 1e-8);
  F6D_CHECK_NEAR(b1.hi, 14.449375335447922, 1e-8);
  // Large N: close to 6 +- 1.96 sqrt(12 / N).
  const eval::NeesBand b = eval::neesBand(6, 1000);
  F6D_CHECK_NEAR(b.lo, 6.0 - 1.96 * std::sqrt(12.0 / 1000.0), 0.01);
  F6D_CHECK_NEAR(b.hi, 6.0 + 1.96 * std::sqrt(12.0 / 1000.0), 0.01);
  CHECK_THROWS_AS(eval::neesBand(6, 0), InvalidArgument);
  CHECK_THROWS_AS(eval::neesBand(0, 10), InvalidArgument);
  CHECK_THROWS_AS(eval::chi2Quantile(1.0, 6), InvalidArgument);

  // Consistent estimates (errors drawn from their covariance), scored by scoreFeatures: the
  // mean NEES of 20 features falls inside the 95 % band in about 95 % of the trials.
  GroundTruth gt = handTruth();
  const Isometry3d T_vr = Isometry3d::Identity();
  std::mt19937 rng(7);
  std::normal_distribution<double> normal;
  Eigen::Matrix<double, 6, 6> A = Eigen::Matrix<double, 6, 6>::Random();
  const Eigen::Matrix<double, 6, 6> C =
      A * A.transpose() + 0.1 * Eigen::Matrix<double, 6, 6>::Identity();
  const Eigen::Matrix<double, 6, 6> L = C.llt().matrixL();
  const int N = 20, trials = 1000;
  const eval::NeesBand band = eval::neesBand(6, N);
  std::vector<eval::FeatureEstimate> f(N);
  std::vector<eval::FeatureScore> s(N);
  int inside = 0;
  for (int trial = 0; trial < trials; ++trial) {
    for (int i = 0; i < N; ++i) {
      const int x = 1 + i % 4, y = 1 + (i / 4) % 6;
      Eigen::Matrix<double, 6, 1> z;
      for (int j = 0; j < 6; ++j) z[j] = normal(rng);
      Eigen::Matrix<double, 6, 1> truth;
      truth << 0.1 * (x - 5.5), 0.1 * (y - 3.5), 10.0, 1.0, 0.0, 0.5;
      f[i].pixel = Eigen::Vector2f(static_cast<float>(x), static_cast<float>(y));
      f[i].state = (truth + L * z).cast<float>();
      f[i].covariance = C.cast<float>();
    }
    eval::scoreFeatures(gt, T_vr, f.data(), N, s.data());
    const eval::FeatureSummary sum = eval::summarizeFeatures(s.data(), N);
    REQUIRE(sum.nees.count == N);
    inside += band.contains(sum.nees.mean);
  }
  CAPTURE(inside);
  CHECK(inside >= 0.93 * trials);
  CHECK(inside <= 0.97 * trials);
}
