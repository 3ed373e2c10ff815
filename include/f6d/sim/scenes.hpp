#pragma once
/// @file
/// @brief Built-in scenes: (a) the intersection of the paper's Fig. 13 (ego car approaching,
/// a car crossing from the right at 50 km/h hidden by a wall until about 26 m, two
/// pedestrians, parked cars, buildings, lane marks), (b) the lab scene of Table 1 (targets at
/// 5 to 12 m), (c) a chessboard calibration sequence covering the whole fisheye image.
/// Plus the building blocks they use (addCar, addPedestrian, addCyclist, addBuilding, ...).
///
/// All scenes use the world frame of scene.hpp; the intersection scene's world frame is the
/// ego vehicle's frame at t = 0 (x left, y up, z forward, origin on the road below the left
/// camera). Everything is deterministic (seeded).
///
/// Threading: pure functions.

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "f6d/camera/stereo_rig.hpp"
#include "f6d/core/error.hpp"
#include "f6d/sim/rig.hpp"
#include "f6d/sim/scene.hpp"
#include "f6d/sim/texture.hpp"

namespace f6d::sim {

/// Pose with rotation Ry(yaw) (yaw 0: facing +z, pi/2: facing +x) at position p.
inline Isometry3d poseYaw(const Vector3d& p, double yaw) {
  Isometry3d T = Isometry3d::Identity();
  T.linear() = rotationY(yaw);
  T.translation() = p;
  return T;
}

/// Translation-only pose.
inline Isometry3d poseAt(const Vector3d& p) {
  Isometry3d T = Isometry3d::Identity();
  T.translation() = p;
  return T;
}

// ----------------------------------------------------------------------------------------------
// Building blocks
// ----------------------------------------------------------------------------------------------

/// @brief Adds a car (body, cabin, four wheels) standing on the ground at `T_world_car0`
/// (origin on the ground below the car's centre, z = heading, y up), moving with world
/// velocity `velocity` and yaw rate. Size 4.4 x 1.45 x 1.8 m (length x height x width).
inline ObjectId addCar(Scene& scene, const std::string& name, const Isometry3d& T_world_car0,
                       const Vector3d& velocity, double yaw_rate, float body_albedo,
                       std::uint32_t seed, ObjectClass cls = ObjectClass::kVehicle) {
  const std::uint16_t body =
      scene.addTexture(Texture::noise(body_albedo, 0.035f, 0.8f, seed * 31u + 1u, 8, 0.8f));
  const std::uint16_t glass =
      scene.addTexture(Texture::noise(0.14f, 0.03f, 0.5f, seed * 31u + 2u, 6));
  Texture tyre_t = Texture::noise(0.07f, 0.02f, 0.2f, seed * 31u + 3u, 5);
  const std::uint16_t tyre = scene.addTexture(tyre_t);
  Texture plate = Texture::windows(body_albedo, 0.85f, 0.6f, 0.3f, 0.5f, 0.12f, seed * 31u + 4u);
  const std::uint16_t front = scene.addTexture(plate);
  RigidMotion m;
  m.T_world_object0 = T_world_car0;
  m.velocity = velocity;
  m.yaw_rate = yaw_rate;
  const ObjectId id = scene.addObject(name, m, cls);
  // Body 4.4 x 0.75 x 1.8 from 0.25 m above the ground; front and rear faces (+-z) with plates.
  Box b = Box::make(poseAt({0.0, 0.625, 0.0}), {1.8, 0.75, 4.4}, body, body, seed);
  b.texture[4] = b.texture[5] = front;
  scene.object(id).boxes.push_back(b);
  // Cabin (glass) 2.3 x 0.65 x 1.6, set back by 0.3 m, roof with body colour.
  Box c = Box::make(poseAt({0.0, 1.325, -0.3}), {1.6, 0.65, 2.3}, glass, body, seed + 1u);
  scene.object(id).boxes.push_back(c);
  for (int k = 0; k < 4; ++k) {
    const double x = (k & 1) ? 0.78 : -0.78;
    const double z = (k & 2) ? 1.35 : -1.35;
    scene.addBox(id, poseAt({x, 0.32, z}), {0.26, 0.64, 0.64}, tyre, tyre, seed + 2u + k);
  }
  return id;
}

/// @brief Adds a pedestrian (legs, torso, arms, head; 1.75 m tall) standing at T_world_ped0
/// (z = walking direction), moving with world velocity `velocity`.
inline ObjectId addPedestrian(Scene& scene, const std::string& name, const Isometry3d& T_world_ped0,
                              const Vector3d& velocity, float clothes_albedo, std::uint32_t seed) {
  const std::uint16_t trousers =
      scene.addTexture(Texture::noise(0.5f * clothes_albedo, 0.05f, 0.25f, seed * 17u + 1u, 6));
  const std::uint16_t jacket =
      scene.addTexture(Texture::noise(clothes_albedo, 0.08f, 0.2f, seed * 17u + 2u, 6));
  const std::uint16_t skin =
      scene.addTexture(Texture::noise(0.6f, 0.03f, 0.1f, seed * 17u + 3u, 4));
  const std::uint16_t hair =
      scene.addTexture(Texture::noise(0.15f, 0.02f, 0.1f, seed * 17u + 4u, 4));
  RigidMotion m;
  m.T_world_object0 = T_world_ped0;
  m.velocity = velocity;
  const ObjectId id = scene.addObject(name, m, ObjectClass::kPedestrian);
  scene.addBox(id, poseAt({0.11, 0.43, 0.0}), {0.16, 0.86, 0.22}, trousers, trousers, seed);
  scene.addBox(id, poseAt({-0.11, 0.43, 0.05}), {0.16, 0.86, 0.22}, trousers, trousers, seed + 1);
  scene.addBox(id, poseAt({0.0, 1.18, 0.0}), {0.44, 0.64, 0.26}, jacket, jacket, seed + 2);
  scene.addBox(id, poseAt({0.28, 1.12, 0.02}), {0.1, 0.6, 0.12}, jacket, jacket, seed + 3);
  scene.addBox(id, poseAt({-0.28, 1.12, -0.02}), {0.1, 0.6, 0.12}, jacket, jacket, seed + 4);
  scene.addBox(id, poseAt({0.0, 1.62, 0.0}), {0.2, 0.26, 0.22}, skin, hair, seed + 5);
  return id;
}

/// @brief Adds a cyclist: a bicycle (two wheels, frame, fork, handlebar; 1.8 m long, 0.6 m
/// wide at the handlebar) and its rider (legs, torso leaning forward, arms on the handlebar,
/// head; 1.8 m high in all), standing on the ground at T_world_cyclist0 (origin on the ground
/// below the centre of the bicycle, z = riding direction, y up), moving with world velocity
/// `velocity`. `clothes_albedo` is the rider's jacket; the frame has a fixed bright paint.
inline ObjectId addCyclist(Scene& scene, const std::string& name,
                           const Isometry3d& T_world_cyclist0, const Vector3d& velocity,
                           float clothes_albedo, std::uint32_t seed,
                           ObjectClass cls = ObjectClass::kVehicle) {
  const std::uint16_t paint =
      scene.addTexture(Texture::noise(0.7f, 0.04f, 0.3f, seed * 19u + 1u, 5));
  const std::uint16_t tyre =
      scene.addTexture(Texture::noise(0.08f, 0.03f, 0.15f, seed * 19u + 2u, 5));
  const std::uint16_t jacket =
      scene.addTexture(Texture::noise(clothes_albedo, 0.08f, 0.2f, seed * 19u + 3u, 6));
  const std::uint16_t trousers =
      scene.addTexture(Texture::noise(0.5f * clothes_albedo, 0.05f, 0.25f, seed * 19u + 4u, 6));
  const std::uint16_t skin =
      scene.addTexture(Texture::noise(0.6f, 0.03f, 0.1f, seed * 19u + 5u, 4));
  const std::uint16_t helmet =
      scene.addTexture(Texture::noise(0.85f, 0.05f, 0.1f, seed * 19u + 6u, 4));
  RigidMotion m;
  m.T_world_object0 = T_world_cyclist0;
  m.velocity = velocity;
  const ObjectId id = scene.addObject(name, m, cls);
  // Pose at p pitched by `a` about the object's x axis (positive: the top leans forward).
  auto pitched = [](const Vector3d& p, double a) {
    Isometry3d T = poseAt(p);
    T.linear() = Eigen::AngleAxisd(a, Vector3d::UnitX()).toRotationMatrix();
    return T;
  };
  // Wheels (radius 0.34 m, wheelbase 1.1 m), frame, fork, handlebar, saddle.
  scene.addBox(id, poseAt({0.0, 0.34, 0.55}), {0.05, 0.68, 0.68}, tyre, tyre, seed);
  scene.addBox(id, poseAt({0.0, 0.34, -0.55}), {0.05, 0.68, 0.68}, tyre, tyre, seed + 1);
  scene.addBox(id, poseAt({0.0, 0.55, -0.02}), {0.06, 0.32, 0.86}, paint, paint, seed + 2);
  scene.addBox(id, pitched({0.0, 0.72, 0.5}, -0.3), {0.05, 0.6, 0.05}, paint, paint, seed + 3);
  scene.addBox(id, poseAt({0.0, 1.03, 0.42}), {0.6, 0.04, 0.05}, tyre, tyre, seed + 4);
  scene.addBox(id, poseAt({0.0, 0.88, -0.3}), {0.12, 0.06, 0.24}, tyre, tyre, seed + 5);
  // Rider: legs, torso leaning forward by 25 degrees, arms to the handlebar, head with helmet.
  scene.addBox(id, poseAt({0.12, 0.62, -0.12}), {0.14, 0.56, 0.16}, trousers, trousers, seed + 6);
  scene.addBox(id, poseAt({-0.12, 0.62, -0.12}), {0.14, 0.56, 0.16}, trousers, trousers, seed + 7);
  scene.addBox(id, pitched({0.0, 1.22, -0.12}, 0.45), {0.4, 0.6, 0.26}, jacket, jacket, seed + 8);
  scene.addBox(id, pitched({0.2, 1.2, 0.2}, 0.9), {0.09, 0.08, 0.5}, jacket, jacket, seed + 9);
  scene.addBox(id, pitched({-0.2, 1.2, 0.2}, 0.9), {0.09, 0.08, 0.5}, jacket, jacket, seed + 10);
  scene.addBox(id, poseAt({0.0, 1.68, 0.14}), {0.2, 0.24, 0.24}, skin, helmet, seed + 11);
  return id;
}

/// @brief Adds a static building: a box of `size` (x, y, z extents) whose base centre is at
/// `base` (on the ground), with a window facade and a flat roof.
inline ObjectId addBuilding(Scene& scene, const std::string& name, const Vector3d& base,
                            const Vector3d& size, float wall_albedo, std::uint32_t seed) {
  const std::uint16_t facade = scene.addTexture(
      Texture::windows(wall_albedo, 0.18f, 3.2f, 3.0f, 1.4f, 1.6f, seed * 13u + 1u));
  const std::uint16_t roof =
      scene.addTexture(Texture::noise(0.3f, 0.04f, 2.0f, seed * 13u + 2u, 8));
  return scene.addStaticBox(name, poseAt(base + Vector3d(0.0, 0.5 * size.y(), 0.0)), size, facade,
                            roof, seed);
}

/// @brief Adds a static brick wall from ground point a to ground point b (x, z in the world;
/// y ignored), `height` tall and `thickness` thick, centred on the segment.
inline ObjectId addWall(Scene& scene, const std::string& name, const Vector3d& a, const Vector3d& b,
                        double height, double thickness, std::uint32_t seed) {
  const Vector3d d(b.x() - a.x(), 0.0, b.z() - a.z());
  const double len = d.norm();
  require(len > 0.0, "sim::addWall: the two end points coincide");
  const std::uint16_t bricks =
      scene.addTexture(Texture::bricks(0.55f, 0.78f, 0.25f, 0.075f, 0.012f, seed * 7u + 1u));
  const std::uint16_t top = scene.addTexture(Texture::noise(0.5f, 0.04f, 0.5f, seed * 7u + 2u, 6));
  const double yaw = std::atan2(d.x(), d.z());
  const Vector3d mid(0.5 * (a.x() + b.x()), 0.5 * height, 0.5 * (a.z() + b.z()));
  return scene.addStaticBox(name, poseYaw(mid, yaw), Vector3d(thickness, height, len), bricks, top,
                            seed);
}

/// @brief Adds a tree (trunk and a box-shaped canopy with leafy high-contrast texture).
inline ObjectId addTree(Scene& scene, const std::string& name, const Vector3d& base,
                        std::uint32_t seed) {
  const std::uint16_t bark =
      scene.addTexture(Texture::noise(0.25f, 0.05f, 0.15f, seed * 5u + 1u, 6));
  const std::uint16_t leaves =
      scene.addTexture(Texture::noise(0.32f, 0.12f, 0.6f, seed * 5u + 2u, 9, 0.85f));
  const ObjectId id = scene.addObject(name, RigidMotion{poseAt(base), Vector3d::Zero(), 0.0});
  scene.addBox(id, poseAt({0.0, 1.4, 0.0}), {0.3, 2.8, 0.3}, bark, bark, seed);
  scene.addBox(id, poseYaw({0.0, 4.0, 0.0}, 0.4 + 0.3 * (seed % 5)), {2.8, 2.6, 2.8}, leaves,
               leaves, seed + 1);
  return id;
}

/// @brief Adds a pole (street lamp or sign post) with an optional sign board on top.
inline ObjectId addPole(Scene& scene, const std::string& name, const Vector3d& base, double height,
                        bool sign, std::uint32_t seed) {
  const std::uint16_t metal =
      scene.addTexture(Texture::noise(0.4f, 0.02f, 0.3f, seed * 3u + 1u, 5));
  const ObjectId id = scene.addObject(name, RigidMotion{poseAt(base), Vector3d::Zero(), 0.0});
  scene.addBox(id, poseAt({0.0, 0.5 * height, 0.0}), {0.12, height, 0.12}, metal, metal, seed);
  if (sign) {
    const std::uint16_t face =
        scene.addTexture(Texture::windows(0.85f, 0.1f, 0.7f, 0.7f, 0.4f, 0.4f, seed * 3u + 2u));
    scene.addBox(id, poseAt({0.0, height - 0.35, -0.08}), {0.7, 0.7, 0.03}, face, face, seed + 1);
  }
  return id;
}

// ----------------------------------------------------------------------------------------------
// (a) The intersection of the paper's Fig. 13
// ----------------------------------------------------------------------------------------------

/// @brief Options of intersectionScene(). The defaults give the scene of the paper's Fig. 13;
/// the fields after `seed` add variants (static world, turning ego vehicle, a cyclist,
/// pedestrians crossing the ego road as in Fig. 15) and leave the default scene unchanged.
struct IntersectionOptions {
  double ego_speed = 9.0;              ///< m/s at t = 0 (32 km/h)
  double ego_deceleration = 4.5;       ///< m/s^2 once braking (0: constant speed)
  double brake_time = 1.0;             ///< s: braking starts (when the crossing car appears)
  double crossing_speed = 50.0 / 3.6;  ///< m/s, from the right, right of way
  double visible_time = 1.0;           ///< s: crossing car centre at 22 m lateral, 15 m ahead
  std::uint32_t seed = 1;
  /// false: the static variant: every object stands still where it is at t = 0 (the crossing
  /// car on the cross road 36 m to the right, the pedestrians on the pavement, the cyclist on
  /// the pavement or, across, on the cross road 5 m to the left); only the ego vehicle moves.
  bool moving_objects = true;
  /// rad/s, |w| <= 1: the ego vehicle turns from t = 0 on (positive: left), on a circle of
  /// radius v / w. With ego_deceleration = 0 and the default speed, 0.36 rad/s turns left
  /// into the cross road's far lane (a quarter circle of 25 m radius, 4.4 s) and stays clear of
  /// every object for 6 s (0.15 rad/s reaches the pedestrian on the zebra crossing after 2.9 s).
  double ego_yaw_rate = 0.0;
  /// Body pitch of the ego vehicle per m/s^2 of deceleration (EgoMotion::
  /// pitch_per_deceleration; 0: none): nose down while braking, rebounding at the stop.
  double ego_pitch_per_deceleration = 0.0;
  bool cyclist = false;  ///< add a cyclist (IntersectionScene::cyclist)
  /// The cyclist's route: false: along the ego road in the ego direction, 1.1 m right of the
  /// ego lane's centre, 15 m ahead at t = 0 (the braking ego vehicle stays behind it); true:
  /// across, on the cross road's near lane from left to right, passing the ego lane's centre
  /// at visible_time.
  bool cyclist_across = false;
  double cyclist_speed = 5.0;  ///< m/s (18 km/h)
  /// Add two pedestrians crossing the ego road from right to left (Fig. 15): the first is on
  /// the ego vehicle's centre line crossing_distance ahead of it at crossing_time, the second
  /// 3 m further ahead and 1.5 m further right (on the centre line 1 s later for 1.5 m/s).
  bool crossing_pedestrians = false;
  double crossing_pedestrian_speed = 1.5;  ///< m/s
  double crossing_time = 2.0;              ///< s
  double crossing_distance = 11.0;         ///< m ahead of the ego vehicle at crossing_time

  /// Throws InvalidArgument naming the first bad field.
  void validate() const {
    require(ego_speed >= 0.0 && ego_deceleration >= 0.0 && crossing_speed > 0.0,
            "sim::intersectionScene: speeds must be >= 0 (crossing speed > 0) and the "
            "deceleration >= 0");
    require(std::isfinite(ego_speed) && std::isfinite(ego_deceleration) &&
                std::isfinite(brake_time) && std::isfinite(crossing_speed) &&
                std::isfinite(visible_time),
            "sim::IntersectionOptions: ego_speed, ego_deceleration, brake_time, crossing_speed "
            "and visible_time must be finite");
    require(std::isfinite(ego_yaw_rate) && std::abs(ego_yaw_rate) <= 1.0,
            "sim::IntersectionOptions: ego_yaw_rate must be finite with |ego_yaw_rate| <= 1 "
            "rad/s, got ",
            ego_yaw_rate);
    require(
        std::isfinite(ego_pitch_per_deceleration) && std::abs(ego_pitch_per_deceleration) <= 0.05,
        "sim::IntersectionOptions: ego_pitch_per_deceleration must be finite with |value| <= "
        "0.05 rad per m/s^2, got ",
        ego_pitch_per_deceleration);
    require(std::isfinite(cyclist_speed) && cyclist_speed > 0.0,
            "sim::IntersectionOptions: cyclist_speed must be > 0, got ", cyclist_speed);
    require(std::isfinite(crossing_pedestrian_speed) && crossing_pedestrian_speed > 0.0,
            "sim::IntersectionOptions: crossing_pedestrian_speed must be > 0, got ",
            crossing_pedestrian_speed);
    require(std::isfinite(crossing_time),
            "sim::IntersectionOptions: crossing_time must be finite, got ", crossing_time);
    require(std::isfinite(crossing_distance) && crossing_distance > 0.0,
            "sim::IntersectionOptions: crossing_distance must be > 0, got ", crossing_distance);
  }
};

/// The intersection scene and the ids and geometry a test or demo needs.
struct IntersectionScene {
  Scene scene;
  ObjectId crossing_car = 0;
  ObjectId wall = 0;
  std::vector<ObjectId> pedestrians;
  std::vector<ObjectId> parked_cars;
  ObjectId cyclist = 0;                        ///< with IntersectionOptions::cyclist, else 0
  std::vector<ObjectId> crossing_pedestrians;  ///< with crossing_pedestrians, else empty
  double cross_road_z = 0.0;                   ///< world z of the cross road's centre line
  double crossing_lane_z = 0.0;                ///< world z of the crossing car's path
  Vector3d wall_corner;                        ///< the occluding corner (world, on the ground)
};

/// @brief The intersection of the paper's Fig. 13 (Section 7.2).
///
/// Layout (world = vehicle frame at t = 0): the ego road runs along +z, ego lane centred on
/// x = 0, centre line at x = 1.75, a parking lane on the left (x 5.25 to 7.25), 3 m sidewalks.
/// At visible_time the ego vehicle is at z_v = distance(visible_time); the cross road's centre
/// line is at z_v + 13.25 and the crossing car's lane at z_v + 15. The crossing car drives
/// in +x (right to left) at crossing_speed and its centre is at x = -22 m at visible_time:
/// 15 m ahead and 22 m to the right of the left camera, 26.6 m away (the paper's first
/// detection). An L-shaped brick wall (2.2 m high) at the right corner of the crossing, with
/// its corner on the line of sight from the left camera to that position, hides the car before.
/// The ego car brakes from brake_time on with ego_deceleration and stops before the crossing
/// (2 s after the detection it has almost stopped, as in Fig. 14).
/// Variants (IntersectionOptions after `seed`): a static world (moving_objects = false), a
/// turning ego vehicle (ego_yaw_rate), a cyclist along or across, two pedestrians crossing the
/// ego road at 1.5 m/s (Fig. 15). Their objects come after all the others, so the ids of the
/// default scene's objects do not change.
inline IntersectionScene intersectionScene(const IntersectionOptions& o = {}) {
  o.validate();
  IntersectionScene out;
  Scene& s = out.scene;
  const std::uint32_t seed = o.seed;

  s.ego.speed = o.ego_speed;
  s.ego.acceleration = -o.ego_deceleration;
  s.ego.accel_start = o.brake_time;
  s.ego.yaw_rate = o.ego_yaw_rate;
  s.ego.pitch_per_deceleration = o.ego_pitch_per_deceleration;
  // In the static variant every object keeps its pose at t = 0 and stands still.
  const double motion_scale = o.moving_objects ? 1.0 : 0.0;
  const double zv = s.ego.distanceAt(o.visible_time);
  const double zc = zv + 13.25;
  out.cross_road_z = zc;
  out.crossing_lane_z = zc + 1.75;

  // Ground: roads, paint, sidewalks.
  GroundLayout& g = s.ground;
  g.asphalt.seed = seed * 101u;
  g.sidewalk.seed = seed * 103u;
  g.offroad.seed = seed * 107u;
  g.sidewalk_width = 3.0f;
  const float fzc = static_cast<float>(zc);
  g.roads.push_back(RoadStrip{0, 2.75f, 9.0f, -400.0f, 600.0f});
  g.roads.push_back(RoadStrip{1, fzc, 7.0f, -600.0f, 600.0f});
  // Ego road: centre line (dashed), right edge line, parking lane line; the cross road: centre
  // line (dashed) and edge lines; stop line; zebra crossing beyond the junction.
  g.markings.push_back(Marking{0, 1.75f, 0.12f, -400.0f, 600.0f, 3.0f, 6.0f, 0.0f, true});
  g.markings.push_back(Marking{0, -1.6f, 0.15f, -400.0f, 600.0f, 0.0f, 0.0f, 0.0f, true});
  g.markings.push_back(Marking{0, 5.25f, 0.12f, -400.0f, 600.0f, 0.0f, 0.0f, 0.0f, true});
  g.markings.push_back(Marking{1, fzc, 0.12f, -600.0f, 600.0f, 3.0f, 6.0f, 0.5f, true});
  g.markings.push_back(Marking{1, fzc - 3.35f, 0.15f, -600.0f, 600.0f, 0.0f, 0.0f, 0.0f, true});
  g.markings.push_back(Marking{1, fzc + 3.35f, 0.15f, -600.0f, 600.0f, 0.0f, 0.0f, 0.0f, true});
  g.markings.push_back(Marking{1, fzc - 4.0f, 0.4f, -1.6f, 1.75f, 0.0f, 0.0f, 0.0f, false});
  g.markings.push_back(Marking{1, fzc + 5.5f, 3.0f, -1.75f, 7.25f, 0.5f, 0.5f, 0.25f, false});

  // The crossing car: centre at (-22, 0, zc + 1.75) at visible_time, heading +x.
  const double vx = o.crossing_speed;
  const double x0 = -22.0 - vx * o.visible_time;
  out.crossing_car = addCar(s, "crossing car", poseYaw({x0, 0.0, zc + 1.75}, 0.5 * kPi),
                            motion_scale * Vector3d(vx, 0.0, 0.0), 0.0, 0.62f, seed * 1000u + 1u);

  // The occluding wall: its corner on the line of sight from the left camera (x = 0, z = zv)
  // to the car's centre at visible_time: x = -5.0 (behind the right sidewalk).
  const double wx = -5.0;
  const double wz = zv + 15.0 * (-wx) / 22.0;
  out.wall_corner = Vector3d(wx, 0.0, wz);
  out.wall = addWall(s, "wall", {wx - 0.15, 0.0, -60.0}, {wx - 0.15, 0.0, wz}, 2.2, 0.3,
                     seed * 1000u + 2u);
  addWall(s, "wall (cross)", {wx, 0.0, wz - 0.15}, {-60.0, 0.0, wz - 0.15}, 2.2, 0.3,
          seed * 1000u + 3u);

  // Pedestrians: one on the left sidewalk walking towards the crossing, one on the zebra
  // crossing beyond the junction walking from left to right.
  out.pedestrians.push_back(addPedestrian(s, "pedestrian 1", poseYaw({8.6, 0.0, zv + 0.5}, 0.0),
                                          motion_scale * Vector3d(0.0, 0.0, 1.4), 0.7f,
                                          seed * 1000u + 10u));
  out.pedestrians.push_back(
      addPedestrian(s, "pedestrian 2", poseYaw({6.2, 0.0, zc + 5.5}, -0.5 * kPi),
                    motion_scale * Vector3d(-1.3, 0.0, 0.0), 0.35f, seed * 1000u + 20u));

  // Parked cars on the left parking lane (facing -z) and one beyond the junction.
  const double parked_z[4] = {-4.0, 3.5, zc - 11.5, zc + 12.0};
  const float parked_albedo[4] = {0.3f, 0.75f, 0.45f, 0.2f};
  for (int k = 0; k < 4; ++k)
    out.parked_cars.push_back(addCar(s, "parked car " + std::to_string(k + 1),
                                     poseYaw({6.25, 0.0, parked_z[k]}, kPi), Vector3d::Zero(), 0.0,
                                     parked_albedo[k], seed * 1000u + 30u + 10u * k,
                                     ObjectClass::kStatic));

  // Buildings (behind the sidewalks) and the far end of the ego road.
  const float wall_albedo[8] = {0.62f, 0.5f, 0.7f, 0.55f, 0.45f, 0.66f, 0.58f, 0.52f};
  addBuilding(s, "building right near", {-20.0, 0.0, wz - 22.0}, {20.0, 9.0, 36.0}, wall_albedo[0],
              seed * 100u + 1u);
  addBuilding(s, "building right far", {-22.0, 0.0, zc + 19.0}, {26.0, 12.0, 24.0}, wall_albedo[1],
              seed * 100u + 2u);
  addBuilding(s, "building left near 1", {19.0, 0.0, zc - 30.0}, {17.0, 10.0, 26.0}, wall_albedo[2],
              seed * 100u + 3u);
  addBuilding(s, "building left near 2", {17.0, 0.0, zc - 10.5}, {13.0, 14.0, 9.0}, wall_albedo[3],
              seed * 100u + 4u);
  addBuilding(s, "building left far", {22.0, 0.0, zc + 18.0}, {24.0, 15.0, 20.0}, wall_albedo[4],
              seed * 100u + 5u);
  addBuilding(s, "building end left", {20.0, 0.0, zc + 48.0}, {20.0, 11.0, 30.0}, wall_albedo[5],
              seed * 100u + 6u);
  addBuilding(s, "building end right", {-18.0, 0.0, zc + 46.0}, {20.0, 8.0, 24.0}, wall_albedo[6],
              seed * 100u + 7u);
  addBuilding(s, "building cross left", {45.0, 0.0, zc - 12.0}, {30.0, 9.0, 14.0}, wall_albedo[7],
              seed * 100u + 8u);

  // Street furniture.
  addTree(s, "tree 1", {9.0, 0.0, zc - 20.0}, seed * 10u + 1u);
  addTree(s, "tree 2", {-3.6, 0.0, zc + 12.0}, seed * 10u + 2u);
  addTree(s, "tree 3", {-9.0, 0.0, wz + 1.5}, seed * 10u + 3u);
  addPole(s, "lamp 1", {8.0, 0.0, zc - 6.0}, 5.5, false, seed * 10u + 4u);
  addPole(s, "sign", {-2.6, 0.0, zc - 5.0}, 2.6, true, seed * 10u + 5u);
  addPole(s, "lamp 2", {-2.8, 0.0, zc + 9.0}, 5.5, false, seed * 10u + 6u);

  // Variants: objects added after all others, so the ids above do not depend on the options.
  if (o.cyclist) {
    const double v = o.cyclist_speed;
    if (o.cyclist_across) {
      // Near lane of the cross road, riding in -x, at x = 0 at visible_time.
      const Vector3d at0(v * o.visible_time, 0.0, zc - 1.75);
      out.cyclist = addCyclist(s, "cyclist", poseYaw(at0, -0.5 * kPi),
                               motion_scale * Vector3d(-v, 0.0, 0.0), 0.55f, seed * 1000u + 60u);
    } else {
      // Along the ego road, 1.1 m right of the ego lane's centre (on the pavement when static).
      const Vector3d at0(o.moving_objects ? -1.1 : -3.5, 0.0, 15.0);
      out.cyclist = addCyclist(s, "cyclist", poseYaw(at0, 0.0),
                               motion_scale * Vector3d(0.0, 0.0, v), 0.55f, seed * 1000u + 60u);
    }
  }
  if (o.crossing_pedestrians) {
    // Positions at crossing_time in the ego vehicle's frame at that time, walking towards its
    // +x (from the right to the left).
    const Isometry3d T_wv = s.ego.pose(o.crossing_time);
    const Vector3d dir = T_wv.linear() * Vector3d::UnitX();
    const double yaw = std::atan2(dir.x(), dir.z());
    const Vector3d vel = o.crossing_pedestrian_speed * dir;
    const Vector3d at_tc[2] = {Vector3d(0.0, 0.0, o.crossing_distance),
                               Vector3d(-1.5, 0.0, o.crossing_distance + 3.0)};
    const float albedo[2] = {0.45f, 0.8f};
    for (int k = 0; k < 2; ++k) {
      Vector3d p0 = T_wv * at_tc[k] - o.crossing_time * vel;
      p0.y() = 0.0;
      out.crossing_pedestrians.push_back(addPedestrian(
          s, "crossing pedestrian " + std::to_string(k + 1), poseYaw(p0, yaw), motion_scale * vel,
          albedo[k], seed * 1000u + 70u + 10u * static_cast<std::uint32_t>(k)));
    }
  }
  return out;
}

// ----------------------------------------------------------------------------------------------
// (b) The lab scene of Table 1
// ----------------------------------------------------------------------------------------------

/// A measured point of the lab scene.
struct LabTarget {
  std::string name;
  ObjectId object = 0;
  Vector3d point_world;  ///< = vehicle frame (the rig stands still at the origin)
  Vector3d point_left;   ///< in the left camera frame
  double distance = 0;   ///< |point_left| (m)
};

struct LabScene {
  Scene scene;
  std::vector<LabTarget> targets;
};

/// @brief The indoor accuracy scene of the paper's Section 7.1 / Table 1: a room about 16 m
/// deep with a grid board at ~12 m (targets: its upper-right, lower-left and lower-right inner
/// corners), two cabinets (6.74 m, 5.37 m), a plant-like box (4.99 m), a drawer (10.36 m) and
/// a screen (9.70 m); distances from the left camera centre to the marked points are those of
/// the laser column of Table 1 (the grid corners follow from the board's pose).
/// @param T_vehicle_left the left camera's pose (the rig stands at the world origin)
inline LabScene labScene(const Isometry3d& T_vehicle_left, std::uint32_t seed = 1) {
  LabScene out;
  Scene& s = out.scene;
  s.has_ground = false;
  s.light.ambient = 0.7f;
  s.light.diffuse = 0.3f;
  const Vector3d cam = T_vehicle_left.translation();
  // Room (seen from inside): walls with plaster noise, floor tiles, ceiling.
  const std::uint16_t plaster =
      s.addTexture(Texture::noise(0.7f, 0.05f, 1.5f, seed * 11u + 1u, 10, 0.8f));
  const std::uint16_t floor =
      s.addTexture(Texture::tiles(0.45f, 0.3f, 0.6f, 0.01f, seed * 11u + 2u));
  const std::uint16_t ceiling =
      s.addTexture(Texture::tiles(0.8f, 0.6f, 0.625f, 0.02f, seed * 11u + 3u));
  {
    const ObjectId room = s.addObject("room");
    Box b = Box::make(poseAt({cam.x(), 1.6, 6.0}), {11.0, 3.2, 17.0}, plaster, ceiling, seed);
    b.texture[2] = ceiling;  // +y face: the ceiling seen from inside
    b.texture[3] = floor;    // -y face: the floor
    s.object(room).boxes.push_back(b);
  }
  // Places a box so that the centre of its face towards the camera is at distance `dist`
  // from the camera, at azimuth `az` (rad, positive = to the left) and height `h`.
  auto place = [&](const std::string& name, double dist, double az, double h, const Vector3d& size,
                   std::uint16_t side, std::uint16_t top) {
    const double dy = h - cam.y();
    const double horiz = std::sqrt(std::max(0.0, dist * dist - dy * dy));
    const Vector3d p = cam + Vector3d(horiz * std::sin(az), dy, horiz * std::cos(az));
    const double yaw = std::atan2(p.x() - cam.x(), p.z() - cam.z());
    // Box centre half a depth behind the marked face, base on the floor.
    const Vector3d dir(std::sin(yaw), 0.0, std::cos(yaw));
    Vector3d c = p + 0.5 * size.z() * dir;
    c.y() = 0.5 * size.y();
    const ObjectId id = s.addStaticBox(name, poseYaw(c, yaw), size, side, top);
    LabTarget t;
    t.name = name;
    t.object = id;
    t.point_world = Vector3d(p.x(), h, p.z());
    out.targets.push_back(t);
    return id;
  };
  const std::uint16_t wood =
      s.addTexture(Texture::noise(0.5f, 0.07f, 0.4f, seed * 11u + 4u, 8, 0.8f));
  const std::uint16_t metal =
      s.addTexture(Texture::tiles(0.62f, 0.35f, 0.45f, 0.015f, seed * 11u + 5u));
  const std::uint16_t leaves =
      s.addTexture(Texture::noise(0.32f, 0.13f, 0.3f, seed * 11u + 6u, 9, 0.85f));
  const std::uint16_t screen =
      s.addTexture(Texture::windows(0.15f, 0.6f, 0.9f, 0.6f, 0.8f, 0.5f, seed * 11u + 7u));
  place("l cabinet", 6.74, deg(28.0), 1.0, {0.9, 2.0, 0.5}, metal, metal);
  place("r cabinet", 5.37, deg(-38.0), 1.0, {0.9, 2.0, 0.5}, wood, wood);
  place("plant", 4.99, deg(-12.0), 0.8, {0.6, 1.6, 0.6}, leaves, leaves);
  place("drawer", 10.36, deg(14.0), 0.4, {0.7, 0.8, 0.5}, wood, wood);
  place("r screen", 9.70, deg(-22.0), 1.1, {1.0, 2.2, 0.08}, screen, screen);
  // The grid board: a 7 x 10 chessboard of 0.1 m squares on a stand, centred 12.1 m ahead.
  ChessboardSpec grid;
  grid.rows = 7;
  grid.cols = 10;
  grid.square = 0.1;
  grid.margin = 0.05;
  grid.thickness = 0.01;
  {
    const double az = deg(-4.0);
    const Vector3d centre = cam + 12.1 * Vector3d(std::sin(az), 0.0, std::cos(az));
    Isometry3d T = Isometry3d::Identity();
    // Board frame: x along columns (to the camera's right = world -x), y down, z away.
    const Vector3d z(std::sin(az), 0.0, std::cos(az));
    const Vector3d y(0.0, -1.0, 0.0);
    T.linear().col(0) = y.cross(z);
    T.linear().col(1) = y;
    T.linear().col(2) = z;
    T.translation() = centre - T.linear() * grid.center();
    const ObjectId id = s.addChessboard(grid, T, -1, {}, "grid");
    const int ir = grid.innerRows() - 1, ic = grid.innerCols() - 1;
    const std::pair<const char*, Vector3d> corners[3] = {{"grid ur", grid.corner(0, ic)},
                                                         {"grid ll", grid.corner(ir, 0)},
                                                         {"grid lr", grid.corner(ir, ic)}};
    for (const auto& [name, pb] : corners) {
      LabTarget t;
      t.name = name;
      t.object = id;
      t.point_world = T * pb;
      out.targets.push_back(t);
    }
  }
  const Isometry3d T_left_world = T_vehicle_left.inverse();
  for (auto& t : out.targets) {
    t.point_left = T_left_world * t.point_world;
    t.distance = t.point_left.norm();
  }
  return out;
}

// ----------------------------------------------------------------------------------------------
// (c) Calibration sequence
// ----------------------------------------------------------------------------------------------

/// Options of calibrationSequence().
struct CalibrationOptions {
  ChessboardSpec board{9, 9, 0.08, 0.04, 0.004};  ///< the paper's 9 x 9 fields of 80 mm
  int poses = 25;
  double min_distance = 1.1;  ///< m, board centre from the left camera
  double max_distance = 2.0;
  double max_tilt = deg(40.0);  ///< largest tilt of the board against the viewing ray
  double border = 0.1;          ///< outermost target centres at this fraction from the edge
  std::uint32_t seed = 7;
};

/// A chessboard calibration sequence for a rig: one scene per pose (board + room).
struct CalibrationSequence {
  ChessboardSpec board;
  std::vector<Isometry3d> T_left_board;  ///< board pose in the left camera frame
  std::vector<Scene> scenes;             ///< scene i shows pose i (static, ego at the origin)
};

/// @brief About `poses` chessboard poses whose centres sweep a grid over the whole left image
/// (from `border` of the width/height off the edges, so corners and edges are covered), at
/// distances between min and max_distance, tilted up to max_tilt about varying axes and
/// rolled in-plane. Board centres are placed by unprojecting the grid pixels with the rig's
/// left camera model, so the sequence fits any model. Render scene i with the rig at the
/// world origin (FrameSpec{} / scene.ego at rest).
template <class Camera>
CalibrationSequence calibrationSequence(const StereoRig<Camera>& rig,
                                        const CalibrationOptions& o = {}) {
  o.board.validate();
  require(o.poses >= 1 && o.poses <= 400, "sim::calibrationSequence: poses must be in [1, 400]");
  require(o.min_distance > 0.0 && o.max_distance >= o.min_distance,
          "sim::calibrationSequence: needs 0 < min_distance <= max_distance");
  require(o.border >= 0.0 && o.border < 0.5,
          "sim::calibrationSequence: border must be in [0, 0.5)");
  CalibrationSequence out;
  out.board = o.board;
  const int g = static_cast<int>(std::ceil(std::sqrt(static_cast<double>(o.poses))));
  const Isometry3d T_vl = rig.T_vehicle_left.template cast<double>();
  const double W = rig.image_size.width, H = rig.image_size.height;
  for (int k = 0; k < o.poses; ++k) {
    const int gy = k / g;
    int gx = k % g;
    if (gy & 1) gx = g - 1 - gx;  // serpentine
    const double fx = g == 1 ? 0.5 : o.border + (1.0 - 2.0 * o.border) * gx / (g - 1);
    const double fy = g == 1 ? 0.5 : o.border + (1.0 - 2.0 * o.border) * gy / (g - 1);
    typename Camera::Vec2 uv(static_cast<typename Camera::Scalar>(fx * (W - 1)),
                             static_cast<typename Camera::Scalar>(fy * (H - 1)));
    typename Camera::Vec3 ray;
    require(rig.left.unproject(uv, ray), "sim::calibrationSequence: pixel (", uv.x(), ", ", uv.y(),
            ") of the left camera does not unproject");
    const Vector3d d = ray.template cast<double>().normalized();
    const std::uint64_t h = hashCombine(o.seed, static_cast<std::uint64_t>(k));
    const double u1 = hashToUnit(h), u2 = hashToUnit(mix64(h)), u3 = hashToUnit(mix64(h + 1));
    const double u4 = hashToUnit(mix64(h + 2));
    const double dist = o.min_distance + (o.max_distance - o.min_distance) * u1;
    const double tilt = o.max_tilt * (0.35 + 0.65 * u2);
    const double tilt_axis = 2.0 * kPi * u3;
    const double roll = deg(30.0) * (u4 - 0.5);
    // Board facing the camera: z along the viewing ray, x as close to the camera's x as
    // possible (or its y near the image's left/right edges), then tilt and roll.
    Vector3d ref = Vector3d::UnitX();
    if (std::abs(d.dot(ref)) > 0.8) ref = Vector3d::UnitY();
    const Vector3d x = (ref - ref.dot(d) * d).normalized();
    Eigen::Matrix3d R0;
    R0.col(0) = x;
    R0.col(1) = d.cross(x);
    R0.col(2) = d;
    const Vector3d axis_in_plane(std::cos(tilt_axis), std::sin(tilt_axis), 0.0);
    const Eigen::Matrix3d R = R0 * Eigen::AngleAxisd(tilt, axis_in_plane).toRotationMatrix() *
                              Eigen::AngleAxisd(roll, Vector3d::UnitZ()).toRotationMatrix();
    Isometry3d T = Isometry3d::Identity();
    T.linear() = R;
    T.translation() = dist * d - R * o.board.center();
    out.T_left_board.push_back(T);

    Scene s;
    s.has_ground = false;
    s.light.ambient = 0.75f;
    s.light.diffuse = 0.25f;
    const std::uint16_t wall =
        s.addTexture(Texture::noise(0.55f, 0.03f, 2.0f, o.seed * 3u + 1u, 8));
    const std::uint16_t floor =
        s.addTexture(Texture::tiles(0.4f, 0.3f, 0.5f, 0.01f, o.seed * 3u + 2u));
    const ObjectId room = s.addObject("room");
    Box b = Box::make(poseAt(T_vl.translation() + Vector3d(0.0, 0.0, 0.0)), {12.0, 6.0, 12.0}, wall,
                      wall);
    b.T_object_box.translation().y() = 2.99;
    b.texture[3] = floor;
    s.object(room).boxes.push_back(b);
    s.addChessboard(o.board, T_vl * T, -1, {}, "chessboard");
    out.scenes.push_back(std::move(s));
  }
  return out;
}

}  // namespace f6d::sim
