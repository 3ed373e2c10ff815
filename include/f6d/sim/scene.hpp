#pragma once
/// @file
/// @brief Scenes of the synthetic renderer: textured oriented boxes grouped into rigid objects
/// that move with constant velocity and yaw rate, an infinite textured ground plane with a road
/// layout, chessboard targets, sky, a directional light and the ego vehicle's trajectory.
///
/// Frames and units
/// - World frame: right-handed, y up, the ground is the plane y = 0; metres, seconds, radians.
///   The built-in scenes use the ego vehicle's frame at t = 0 as the world frame, so world x is
///   to the left and z forward as in the vehicle frame (paper, Section 6.2).
/// - Vehicle frame (f6d/camera/stereo_rig.hpp): x left, y up, z forward, origin on the road.
///   EgoMotion gives T_world_vehicle(t).
/// - Object frame: each Object has a pose T_world_object(t) (RigidMotion); its boxes are placed
///   in the object frame by T_object_box.
/// - Box frame: centre of the box, axes along its edges; half_size along the axes.
///
/// Box faces and texture coordinates. Faces are numbered 0: +x, 1: -x, 2: +y, 3: -y, 4: +z,
/// 5: -z (box frame). The texture coordinates (s, t) of a point p (box frame) on a face are
/// measured from the face's minimum corner: faces +-x: (p.z + hz, p.y + hy); faces +-y:
/// (p.x + hx, p.z + hz); faces +-z: (p.x + hx, p.y + hy).
///
/// Object ids: kSkyId (0) for rays that hit nothing, kGroundId (1) for the ground plane,
/// kFirstObjectId (2) onwards for objects in the order they were added; kNoPixel marks pixels
/// outside the camera model's valid image.
///
/// Motion model (RigidMotion): pose at t = 0, world velocity v0 of the object origin, yaw rate
/// w about the world up axis. The heading turns at rate w and the velocity turns with it
/// (constant turn rate and velocity): R(t) = Ry(w t) R0, c(t) = c0 + int_0^t Ry(w s) v0 ds.
/// The velocity of a point p of the object is v(t) + (0, w, 0) x (p - c(t)). With w = 0 the
/// object moves on a straight line at constant velocity (the 6D Vision model, paper 6.2.1).
///
/// Threading: plain data, safe to share read-only across threads.

#include <array>
#include <cmath>
#include <cstdint>
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "f6d/core/error.hpp"
#include "f6d/sim/texture.hpp"

namespace f6d::sim {

using ObjectId = std::uint16_t;
inline constexpr ObjectId kSkyId = 0;          ///< ray hits nothing (sky)
inline constexpr ObjectId kGroundId = 1;       ///< the ground plane
inline constexpr ObjectId kFirstObjectId = 2;  ///< first id given to Scene::addObject
inline constexpr ObjectId kNoPixel = 0xffff;   ///< pixel outside the camera's valid image

using Isometry3d = Eigen::Isometry3d;
using Vector3d = Eigen::Vector3d;

/// Rotation about the world up axis (y) by angle a (rad): turns +z towards +x.
inline Eigen::Matrix3d rotationY(double a) {
  return Eigen::AngleAxisd(a, Vector3d::UnitY()).toRotationMatrix();
}

/// @brief Rigid motion of an object: constant velocity and yaw rate (see file comment).
struct RigidMotion {
  Isometry3d T_world_object0 = Isometry3d::Identity();  ///< pose at t = 0
  Vector3d velocity = Vector3d::Zero();                 ///< world velocity of the origin at t = 0
  double yaw_rate = 0.0;                                ///< rad/s about world +y

  bool isStatic() const { return velocity.squaredNorm() == 0.0 && yaw_rate == 0.0; }

  /// Pose T_world_object at time t (seconds, any sign).
  Isometry3d pose(double t) const {
    Isometry3d T = T_world_object0;
    if (isStatic()) return T;
    const double a = yaw_rate * t;
    // S = int_0^t cos(w s) ds, C = int_0^t sin(w s) ds.
    double S, C;
    if (std::abs(a) < 1e-6) {
      S = t * (1.0 - a * a / 6.0);
      C = 0.5 * a * t;
    } else {
      S = std::sin(a) / yaw_rate;
      C = (1.0 - std::cos(a)) / yaw_rate;
    }
    const Vector3d& v = velocity;
    T.translation() += Vector3d(S * v.x() + C * v.z(), t * v.y(), -C * v.x() + S * v.z());
    T.linear() = rotationY(a) * T_world_object0.linear();
    return T;
  }
  /// World velocity of the object origin at time t.
  Vector3d originVelocity(double t) const { return rotationY(yaw_rate * t) * velocity; }
  /// World velocity at time t of the object point that is at p_world at that time.
  Vector3d pointVelocity(const Vector3d& p_world, double t) const {
    const Vector3d c = pose(t).translation();
    return originVelocity(t) + Vector3d(0.0, yaw_rate, 0.0).cross(p_world - c);
  }
};

/// @brief Trajectory of the ego vehicle: forward speed with an optional constant acceleration
/// (from accel_start on; with a < 0 the vehicle stops and stays) and yaw rate, starting at
/// T_world_vehicle0. A non-empty `custom` overrides it with any T_world_vehicle(t).
struct EgoMotion {
  Isometry3d T_world_vehicle0 = Isometry3d::Identity();  ///< pose at t = 0
  double speed = 0.0;         ///< forward speed (vehicle +z) at t = 0, m/s, >= 0
  double acceleration = 0.0;  ///< m/s^2 along the path, applied for t >= accel_start
  double accel_start = 0.0;   ///< s
  double yaw_rate = 0.0;      ///< rad/s about vehicle +y (positive turns left)
  /// Body pitch (rad, nose down) per m/s^2 of deceleration: the body follows the braking as a
  /// damped oscillator (1.2 s period, damping ratio 0.4) from accel_start on and rebounds when
  /// the vehicle stops; 0: no pitch. About 0.0035 (1 degree at 5 m/s^2) for a car.
  double pitch_per_deceleration = 0.0;
  std::function<Isometry3d(double)> custom;  ///< optional arbitrary trajectory

  /// Body pitch at time t (rad, nose down; see pitch_per_deceleration).
  double pitchAt(double t) const {
    if (pitch_per_deceleration == 0.0 || acceleration >= 0.0 || t <= accel_start) return 0.0;
    const double zeta = 0.4, wn = 2.0 * 3.14159265358979323846 / 1.2;
    const double wd = wn * std::sqrt(1.0 - zeta * zeta);
    // Step response of the oscillator to the deceleration starting at accel_start and ending
    // when the vehicle stops.
    const auto step = [&](double tau) {
      if (tau <= 0.0) return 0.0;
      return 1.0 -
             std::exp(-zeta * wn * tau) *
                 (std::cos(wd * tau) + zeta / std::sqrt(1.0 - zeta * zeta) * std::sin(wd * tau));
    };
    const double t_stop = accel_start + speed / -acceleration;
    return pitch_per_deceleration * -acceleration * (step(t - accel_start) - step(t - t_stop));
  }

  /// Forward speed at time t (m/s).
  double speedAt(double t) const {
    if (t <= accel_start || acceleration == 0.0) return speed;
    const double v = speed + acceleration * (t - accel_start);
    return acceleration < 0.0 ? std::max(0.0, v) : v;
  }
  /// Path length travelled from 0 to t (negative for t < 0).
  double distanceAt(double t) const {
    if (t <= accel_start || acceleration == 0.0) return speed * t;
    const double d0 = speed * accel_start;
    double dt = t - accel_start;
    if (acceleration < 0.0) dt = std::min(dt, speed / -acceleration);
    return d0 + speed * dt + 0.5 * acceleration * dt * dt;
  }
  /// T_world_vehicle at time t.
  Isometry3d pose(double t) const {
    if (custom) return custom(t);
    Isometry3d T = Isometry3d::Identity();
    if (yaw_rate == 0.0) {
      T.translation() = Vector3d(0.0, 0.0, distanceAt(t));
    } else {
      // Position = int_0^t v(s) (sin(w s), 0, cos(w s)) ds by Simpson's rule (smooth
      // integrand except at the stopping time, where it is still continuous).
      constexpr int kN = 512;
      const double h = t / kN;
      Vector3d p = Vector3d::Zero();
      for (int i = 0; i <= kN; ++i) {
        const double s = i * h;
        const double wgt = (i == 0 || i == kN) ? 1.0 : ((i & 1) ? 4.0 : 2.0);
        const double a = yaw_rate * s;
        p += wgt * speedAt(s) * Vector3d(std::sin(a), 0.0, std::cos(a));
      }
      T.translation() = p * (h / 3.0);
      T.linear() = rotationY(yaw_rate * t);
    }
    const double pitch = pitchAt(t);
    if (pitch != 0.0)
      T.linear() = T.linear() * Eigen::AngleAxisd(pitch, Vector3d::UnitX()).matrix();
    return T_world_vehicle0 * T;
  }
};

/// @brief An oriented, textured box in its object's frame. half_size may be 0 along an axis
/// (a rectangle). Face textures are indices into Scene::textures (faces +x, -x, +y, -y, +z, -z).
struct Box {
  Isometry3d T_object_box = Isometry3d::Identity();
  Vector3d half_size = Vector3d::Constant(0.5);
  std::array<std::uint16_t, 6> texture{};
  std::uint32_t seed = 0;  ///< varies the textures' noise between boxes

  /// A box with full extents `size` centred at T_object_box, side faces `side`, top (+y) face
  /// `top` and bottom face `side`.
  static Box make(const Isometry3d& T_object_box, const Vector3d& size, std::uint16_t side,
                  std::uint16_t top, std::uint32_t seed = 0) {
    Box b;
    b.T_object_box = T_object_box;
    b.half_size = 0.5 * size;
    b.texture = {side, side, top, side, side, side};
    b.seed = seed;
    return b;
  }
};

/// What an object is (for evaluating detection and clustering).
enum class ObjectClass : std::uint8_t { kStatic, kVehicle, kPedestrian, kTarget };

/// @brief A rigid object: boxes sharing one motion and one id.
struct Object {
  ObjectId id = kFirstObjectId;
  std::string name;
  ObjectClass cls = ObjectClass::kStatic;
  RigidMotion motion;
  std::vector<Box> boxes;
};

/// @brief A planar chessboard of rows x cols squares of `square` metres with a white margin,
/// printed on a board `thickness` thick.
///
/// Board frame (OpenCV convention): origin at the first inner corner, x along the columns,
/// y along the rows, z into the board (the printed side faces -z). Inner corner (i, j),
/// i in [0, rows-2], j in [0, cols-2], is at (j * square, i * square, 0).
struct ChessboardSpec {
  int rows = 9;
  int cols = 9;
  double square = 0.08;
  double margin = 0.04;
  double thickness = 0.004;

  int innerRows() const { return rows - 1; }
  int innerCols() const { return cols - 1; }
  int cornerCount() const { return innerRows() * innerCols(); }
  /// Inner corner (i, j) in the board frame.
  Vector3d corner(int i, int j) const { return Vector3d(j * square, i * square, 0.0); }
  /// Inner corner with linear index k = i * innerCols() + j.
  Vector3d corner(int k) const { return corner(k / innerCols(), k % innerCols()); }
  /// Board centre in the board frame (on the printed face).
  Vector3d center() const {
    return Vector3d(0.5 * (cols - 2) * square, 0.5 * (rows - 2) * square, 0.0);
  }
  void validate() const {
    require(rows >= 2 && cols >= 2 && square > 0.0 && margin >= 0.0 && thickness >= 0.0 &&
                std::isfinite(square) && std::isfinite(margin) && std::isfinite(thickness),
            "sim::ChessboardSpec: needs rows, cols >= 2, square > 0, margin, thickness >= 0 "
            "(rows=",
            rows, ", cols=", cols, ", square=", square, ", margin=", margin, ")");
  }
};

/// A chessboard placed on an object (T_object_board: board frame in the object frame).
struct ChessboardTarget {
  ObjectId object = kFirstObjectId;
  ChessboardSpec spec;
  Isometry3d T_object_board = Isometry3d::Identity();
};

/// Sky radiance: `horizon` at elevation 0 rising/falling smoothly to `zenith` straight up;
/// `below` for rays under the horizon that hit nothing.
struct Sky {
  float horizon = 0.92f;
  float zenith = 0.70f;
  float below = 0.25f;
};

/// Directional light: radiance = albedo * (ambient + diffuse * max(0, n . direction)).
struct Light {
  Vector3d direction = Vector3d(0.35, 0.8, -0.45).normalized();  ///< towards the light (world)
  float ambient = 0.55f;
  float diffuse = 0.45f;
};

/// @brief A scene: textures, objects (boxes), ground, chessboards, sky, light, ego motion.
class Scene {
 public:
  std::vector<Texture> textures;
  std::vector<Object> objects;  ///< objects[k].id == kFirstObjectId + k
  std::vector<ChessboardTarget> chessboards;
  bool has_ground = true;
  GroundLayout ground;
  Sky sky;
  Light light;
  EgoMotion ego;

  /// Adds a texture; returns its index for Box::texture.
  std::uint16_t addTexture(const Texture& t) {
    t.validate();
    require(textures.size() < 0xffff, "sim::Scene: too many textures");
    textures.push_back(t);
    return static_cast<std::uint16_t>(textures.size() - 1);
  }

  /// Adds an empty object with the given motion; returns its id.
  ObjectId addObject(std::string name, const RigidMotion& motion = {},
                     ObjectClass cls = ObjectClass::kStatic) {
    require(objects.size() + kFirstObjectId < kNoPixel, "sim::Scene: too many objects");
    Object o;
    o.id = static_cast<ObjectId>(kFirstObjectId + objects.size());
    o.name = std::move(name);
    o.cls = cls;
    o.motion = motion;
    objects.push_back(std::move(o));
    return objects.back().id;
  }

  /// The object with id `id`; throws InvalidArgument when there is none.
  Object& object(ObjectId id) {
    require(id >= kFirstObjectId && id - kFirstObjectId < static_cast<int>(objects.size()),
            "sim::Scene: no object with id ", int(id));
    return objects[id - kFirstObjectId];
  }
  const Object& object(ObjectId id) const { return const_cast<Scene*>(this)->object(id); }

  /// Adds a box to object `id` (T_object_box, full extents, side and top textures).
  void addBox(ObjectId id, const Isometry3d& T_object_box, const Vector3d& size, std::uint16_t side,
              std::uint16_t top, std::uint32_t seed = 0) {
    require(size.minCoeff() >= 0.0 && size.allFinite(), "sim::Scene::addBox: invalid size (",
            size.transpose(), ") for object ", int(id));
    object(id).boxes.push_back(Box::make(T_object_box, size, side, top, seed));
  }

  /// Adds a static single-box object (buildings, walls, cabinets); returns its id.
  ObjectId addStaticBox(std::string name, const Isometry3d& T_world_box, const Vector3d& size,
                        std::uint16_t side, std::uint16_t top, std::uint32_t seed = 0) {
    RigidMotion m;
    m.T_world_object0 = T_world_box;
    const ObjectId id = addObject(std::move(name), m);
    addBox(id, Isometry3d::Identity(), size, side, top, seed);
    return id;
  }

  /// @brief Adds a chessboard object: board frame at T_world_board at t = 0, moving with
  /// `motion.velocity` / `motion.yaw_rate` (motion.T_world_object0 is replaced). The printed
  /// face (board -z side) gets the exact chessboard texture, the other faces `back_texture`
  /// (a new grey texture when negative). Returns the object id.
  ObjectId addChessboard(const ChessboardSpec& spec, const Isometry3d& T_world_board,
                         int back_texture = -1, RigidMotion motion = {},
                         std::string name = "chessboard") {
    spec.validate();
    const std::uint16_t front = addTexture(Texture::chessboard(
        spec.rows, spec.cols, static_cast<float>(spec.square), static_cast<float>(spec.margin)));
    const std::uint16_t back = back_texture >= 0
                                   ? static_cast<std::uint16_t>(back_texture)
                                   : addTexture(Texture::noise(0.45f, 0.02f, 0.3f, 7));
    motion.T_world_object0 = T_world_board;
    const ObjectId id = addObject(std::move(name), motion, ObjectClass::kTarget);
    Box b;
    b.half_size =
        Vector3d(0.5 * (spec.cols * spec.square + 2.0 * spec.margin),
                 0.5 * (spec.rows * spec.square + 2.0 * spec.margin), 0.5 * spec.thickness);
    b.T_object_box = Isometry3d::Identity();
    b.T_object_box.translation() =
        Vector3d(-spec.square - spec.margin + b.half_size.x(),
                 -spec.square - spec.margin + b.half_size.y(), b.half_size.z());
    b.texture = {back, back, back, back, back, front};
    object(id).boxes.push_back(b);
    ChessboardTarget target;
    target.object = id;
    target.spec = spec;
    chessboards.push_back(target);
    return id;
  }

  /// T_world_object of object `id` at time t.
  Isometry3d objectPose(ObjectId id, double t) const { return object(id).motion.pose(t); }

  /// Throws InvalidArgument naming the first problem found (texture index out of range,
  /// negative or non-finite size, ids out of order, chessboard on a missing object, ...).
  void validate() const {
    for (const auto& t : textures) t.validate();
    if (has_ground) ground.validate();
    require(light.direction.allFinite() && light.direction.norm() > 0.0,
            "sim::Scene: light direction must be finite and non-zero");
    for (std::size_t k = 0; k < objects.size(); ++k) {
      const Object& o = objects[k];
      require(o.id == kFirstObjectId + k, "sim::Scene: object '", o.name, "' has id ", int(o.id),
              ", expected ", kFirstObjectId + k, " (add objects with addObject)");
      require(o.motion.velocity.allFinite() && std::isfinite(o.motion.yaw_rate) &&
                  o.motion.T_world_object0.matrix().allFinite(),
              "sim::Scene: object '", o.name, "' has a non-finite motion");
      for (const Box& b : o.boxes) {
        require(b.half_size.allFinite() && b.half_size.minCoeff() >= 0.0, "sim::Scene: object '",
                o.name, "' has a box with invalid half size (", b.half_size.transpose(), ")");
        for (std::uint16_t ti : b.texture)
          require(ti < textures.size(), "sim::Scene: object '", o.name, "' uses texture ", ti,
                  " but the scene has ", textures.size());
      }
    }
    for (const auto& c : chessboards) {
      c.spec.validate();
      require(c.object >= kFirstObjectId && c.object - kFirstObjectId < int(objects.size()),
              "sim::Scene: chessboard on missing object ", int(c.object));
    }
    require(ego.speed >= 0.0 && std::isfinite(ego.speed) && std::isfinite(ego.acceleration) &&
                std::isfinite(ego.yaw_rate) && std::isfinite(ego.accel_start),
            "sim::Scene: ego motion needs a finite speed >= 0, acceleration and yaw rate");
  }
};

}  // namespace f6d::sim
