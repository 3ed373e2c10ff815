#pragma once
/// @file
/// @brief Rendered sequences with per-frame ground truth for 6D Vision (paper Section 6):
/// SequenceRenderer renders frame k of a scene (left and right fisheye images through the
/// physical rig) together with its FrameTruth (ego pose, ego odometry, the frame-to-frame ego
/// motion and every object's position and velocity in the vehicle frame) and the exact ground
/// truth of the RECTIFIED left image in which the 6D pipeline works.
///
/// Time. Frame k is seen at t_k = start_time + k / frame_rate, from the ego pose
/// scene.ego.pose(t_k); the renderer's noise is keyed by k.
///
/// Frames (scene.hpp, stereo_rig.hpp). Vehicle frame of frame k: x left, y up, z forward,
/// origin on the road, T_world_vehicle = scene.ego.pose(t_k). T_curr_prev maps points given in
/// the vehicle frame of frame k - 1 into that of frame k: p_k = T_curr_prev p_{k-1} for a static
/// point (identity for k = 0). Velocities are over ground (relative to the world) and given in
/// the vehicle-frame axes of the frame, as the 6D state of the paper (Section 6.2), so a point
/// moving with constant velocity v satisfies p_k = T_curr_prev p_{k-1} + v_k dt with
/// v_k = R_curr_prev v_{k-1}.
///
/// Rectified ground truth. The rectified left image is that of
/// RectificationMap<Camera, Virtual> for the rig and SequenceOptions::rectification (default:
/// cylindrical, 1628 x 400 pixels over 150 x 25 degrees, paper Eq. 3). Its ground truth is
/// rendered straight through the virtual camera: a CameraRenderer<Virtual> with the map's
/// virtual camera, the rectified size and T_vehicle_camera = map.T_vehicle_rect(), one ray per
/// pixel centre (no supersampling). Pixel (x, y) of that GroundTruth is pixel (x, y) of the
/// remapped left image; its point is in the left rectified camera frame (x right, y down, z
/// forward), its velocity in vehicle-frame axes (renderer.hpp). ObjectTruth::visible_pixels
/// counts the object's id in it.
///
/// Threading: a SequenceRenderer holds per-frame workspaces and is not safe to use from two
/// threads at once; rendering splits rows with f6d::parallelForRange and every output is
/// bit-identical for any thread count. Frames may be rendered in any order.

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "f6d/camera/concept.hpp"
#include "f6d/camera/cylindrical.hpp"
#include "f6d/camera/stereo_rig.hpp"
#include "f6d/core/error.hpp"
#include "f6d/image/image.hpp"
#include "f6d/rectify/rectification.hpp"
#include "f6d/sim/renderer.hpp"
#include "f6d/sim/scene.hpp"

namespace f6d::sim {

/// @brief Ground truth of one object at one frame (vehicle frame of that frame).
struct ObjectTruth {
  ObjectId id = kFirstObjectId;
  std::string name;
  ObjectClass object_class = ObjectClass::kStatic;
  Eigen::Vector3d position = Eigen::Vector3d::Zero();  ///< object origin, vehicle frame (m)
  Eigen::Vector3d velocity = Eigen::Vector3d::Zero();  ///< of the origin, over ground (m/s)
  /// Angular velocity (rad/s, vehicle axes): a point p of the object moves with
  /// velocity + angular_velocity x (p - position).
  Eigen::Vector3d angular_velocity = Eigen::Vector3d::Zero();
  int visible_pixels = 0;  ///< pixels of the object in the rectified left ground truth
  bool moving = false;     ///< the object's motion is not static
  Eigen::Isometry3d T_vehicle_object = Eigen::Isometry3d::Identity();  ///< pose (vehicle frame)
  /// Axis-aligned bounds of the object's boxes in the object frame (m).
  Eigen::Vector3d box_min = Eigen::Vector3d::Zero();
  Eigen::Vector3d box_max = Eigen::Vector3d::Zero();

  /// Centre of the bounding box in the vehicle frame.
  Eigen::Vector3d center() const { return T_vehicle_object * (0.5 * (box_min + box_max)); }
  /// Distance (m) of a vehicle-frame point to the bounding box (0 inside).
  double distanceToBox(const Eigen::Vector3d& p_vehicle) const {
    const Eigen::Vector3d q = T_vehicle_object.inverse() * p_vehicle;
    return (box_min - q).cwiseMax(q - box_max).cwiseMax(0.0).norm();
  }
  /// Velocity over ground (vehicle axes) of the object point at p_vehicle.
  Eigen::Vector3d pointVelocity(const Eigen::Vector3d& p_vehicle) const {
    return velocity + angular_velocity.cross(p_vehicle - position);
  }
};

/// @brief Ground truth of one frame of a sequence (see the file comment for the frames).
struct FrameTruth {
  int index = 0;
  double time = 0.0;
  Eigen::Isometry3d T_world_vehicle = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d T_curr_prev = Eigen::Isometry3d::Identity();  ///< frame k-1 -> frame k
  double speed = 0.0;                                             ///< ego forward speed (m/s)
  double yaw_rate = 0.0;  ///< ego yaw rate (rad/s about the vehicle's +y, positive: left)
  std::vector<ObjectTruth> objects;  ///< every object of the scene, in id order

  /// The truth of object `id`, or nullptr when the scene has none.
  const ObjectTruth* find(ObjectId id) const {
    const int k = static_cast<int>(id) - static_cast<int>(kFirstObjectId);
    if (k < 0 || k >= static_cast<int>(objects.size())) return nullptr;
    return &objects[static_cast<std::size_t>(k)];
  }
  /// Number of objects that move.
  int movingCount() const {
    return static_cast<int>(std::count_if(objects.begin(), objects.end(),
                                          [](const ObjectTruth& o) { return o.moving; }));
  }
};

/// @brief Ego odometry at time t: forward speed and yaw rate. For the built-in model they are
/// EgoMotion::speedAt(t) and EgoMotion::yaw_rate; for a custom trajectory they are central
/// differences of its pose over +-1 ms (speed: the velocity's component along the vehicle's
/// z axis; yaw rate: the rotation about its y axis).
inline void egoOdometry(const EgoMotion& ego, double t, double& speed, double& yaw_rate) {
  if (!ego.custom) {
    speed = ego.speedAt(t);
    yaw_rate = ego.yaw_rate;
    return;
  }
  constexpr double h = 1e-3;
  const Isometry3d Tm = ego.pose(t - h), T0 = ego.pose(t), Tp = ego.pose(t + h);
  const Eigen::Matrix3d R_vw = T0.linear().transpose();
  speed = (R_vw * (Tp.translation() - Tm.translation()) / (2.0 * h)).z();
  const Eigen::Matrix3d dR = Tm.linear().transpose() * Tp.linear();  // vehicle(t-h) -> (t+h)
  yaw_rate = std::atan2(dR(0, 2), dR(2, 2)) / (2.0 * h);
}

/// @brief Fills `out` with the ground truth of frame `index` at time t seen from
/// T_world_vehicle, the previous frame's pose being T_world_vehicle_prev (pass the same pose
/// for the first frame: T_curr_prev = identity). visible_pixels are left 0 (see
/// countVisiblePixels). Reuses out.objects' memory.
inline void computeFrameTruth(const Scene& scene, int index, double t,
                              const Isometry3d& T_world_vehicle,
                              const Isometry3d& T_world_vehicle_prev, FrameTruth& out) {
  require(std::isfinite(t) && T_world_vehicle.matrix().allFinite() &&
              T_world_vehicle_prev.matrix().allFinite(),
          "sim::computeFrameTruth: time and poses must be finite");
  out.index = index;
  out.time = t;
  out.T_world_vehicle = T_world_vehicle;
  const Isometry3d T_vehicle_world = T_world_vehicle.inverse();
  out.T_curr_prev = T_vehicle_world * T_world_vehicle_prev;
  egoOdometry(scene.ego, t, out.speed, out.yaw_rate);
  const Eigen::Matrix3d R_vw = T_vehicle_world.linear();
  out.objects.resize(scene.objects.size());
  for (std::size_t k = 0; k < scene.objects.size(); ++k) {
    const Object& o = scene.objects[k];
    ObjectTruth& ot = out.objects[k];
    ot.id = o.id;
    ot.name = o.name;
    ot.object_class = o.cls;
    ot.moving = !o.motion.isStatic();
    ot.T_vehicle_object = T_vehicle_world * o.motion.pose(t);
    ot.position = ot.T_vehicle_object.translation();
    ot.velocity =
        ot.moving ? Eigen::Vector3d(R_vw * o.motion.originVelocity(t)) : Eigen::Vector3d::Zero();
    ot.angular_velocity = R_vw * Vector3d(0.0, o.motion.yaw_rate, 0.0);
    ot.visible_pixels = 0;
    Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
    Eigen::Vector3d hi = -lo;
    for (const Box& b : o.boxes)
      for (int c = 0; c < 8; ++c) {
        const Eigen::Vector3d corner((c & 1) ? b.half_size.x() : -b.half_size.x(),
                                     (c & 2) ? b.half_size.y() : -b.half_size.y(),
                                     (c & 4) ? b.half_size.z() : -b.half_size.z());
        const Eigen::Vector3d q = b.T_object_box * corner;
        lo = lo.cwiseMin(q);
        hi = hi.cwiseMax(q);
      }
    if (o.boxes.empty()) lo = hi = Eigen::Vector3d::Zero();
    ot.box_min = lo;
    ot.box_max = hi;
  }
}

/// @brief Sets every object's visible_pixels to the count of its id in gt.object_id (which
/// must be filled). `counts` is a workspace (resized to the id range, reused).
inline void countVisiblePixels(const GroundTruth& gt, FrameTruth& truth, std::vector<int>& counts) {
  require((gt.flags & kGtObjectId) != 0,
          "sim::countVisiblePixels: the ground truth has no object ids");
  counts.assign(truth.objects.size() + kFirstObjectId, 0);
  const int n = static_cast<int>(counts.size());
  for (int y = 0; y < gt.object_id.height(); ++y) {
    const ObjectId* row = gt.object_id.row(y);
    for (int x = 0; x < gt.object_id.width(); ++x)
      if (row[x] < n) ++counts[row[x]];
  }
  for (ObjectTruth& o : truth.objects) o.visible_pixels = counts[o.id];
}

/// @brief Options of a SequenceRenderer.
struct SequenceOptions {
  double frame_rate = 10.0;  ///< Hz, > 0
  double start_time = 0.0;   ///< s: time of frame 0
  /// Rectified image of the 6D pipeline (size, field of view, orientation).
  RectificationOptions rectification;
  /// Rendering of the fisheye pair (supersampling, noise seed, threads; fisheye ground truth
  /// through gt_left / gt_right, none by default).
  RenderOptions render = fisheyeRenderDefaults();
  StereoPhotometric photometric;  ///< sensor models of the fisheye pair
  /// Rectified ground-truth images (must include kGtObjectId).
  unsigned rectified_gt = kGtAll;

  static RenderOptions fisheyeRenderDefaults() {
    RenderOptions o;
    o.gt_left = kGtNone;
    return o;
  }
  /// Throws InvalidArgument naming the bad field.
  void validate(bool planar = false) const {
    require(std::isfinite(frame_rate) && frame_rate > 0.0,
            "sim::SequenceOptions: frame_rate must be > 0 Hz, got ", frame_rate);
    require(std::isfinite(start_time), "sim::SequenceOptions: start_time must be finite, got ",
            start_time);
    rectification.validate(planar);
    render.validate();
    photometric.left.validate();
    photometric.right.validate();
    require(rectified_gt <= kGtAll && (rectified_gt & kGtObjectId) != 0,
            "sim::SequenceOptions: rectified_gt must be ground-truth flags including "
            "kGtObjectId, got ",
            rectified_gt);
  }
};

/// @brief One rendered frame of a sequence.
struct SequenceFrame {
  StereoFrame stereo;                  ///< fisheye left / right images (+ their optional truth)
  Image<std::uint8_t> rectified_left;  ///< noise-free left image through the virtual camera
  GroundTruth rectified_gt;            ///< exact truth of the rectified left image
  FrameTruth truth;
};

/// @brief Renders frames of a scene through a physical StereoRig<Camera> with per-frame ground
/// truth, in the fisheye images and in the rectified left image of
/// RectificationMap<Camera, Virtual> (see the file comment).
///
/// @code
///   using namespace f6d::sim;
///   const IntersectionScene is = intersectionScene();
///   SequenceOptions so;
///   so.frame_rate = 25.0;
///   SequenceRenderer<f6d::Equidistant<double>> seq(is.scene, defaultRig(), so);
///   SequenceFrame frame;  // reused frame after frame
///   for (int k = 0; k < 50; ++k) {
///     seq.render(k, frame);
///     // frame.stereo.left / right: the pipeline's input; frame.truth: ego motion, objects;
///     // frame.rectified_gt: point, velocity and object id per rectified pixel
///   }
/// @endcode
template <class Camera, class Virtual = Cylindrical<double>>
class SequenceRenderer {
  static_assert(checkCameraModel<Camera>());

 public:
  using Map = RectificationMap<Camera, Virtual>;

  /// @brief Copies the scene, builds the fisheye renderers, the rectification map and the
  /// rectified ground-truth renderer (the expensive part, once).
  /// Throws InvalidArgument for an invalid scene or options.
  SequenceRenderer(const Scene& scene, const StereoRig<Camera>& rig,
                   const SequenceOptions& options = {})
      : scene_((validated(scene, options), scene)),
        options_(options),
        stereo_(rig, options.photometric, options.render),
        map_(rig, options.rectification),
        rect_(map_.camera(), map_.size(), map_.T_vehicle_rect(), Photometric{}, 0,
              rectifiedRenderOptions(options)) {}

  const Scene& scene() const noexcept { return scene_; }
  const SequenceOptions& options() const noexcept { return options_; }
  /// The rectification of the rig (the pipeline's rectified images are map().remap(...)).
  const Map& map() const noexcept { return map_; }
  /// Left rectified frame -> vehicle frame (map().T_vehicle_rect()).
  const Eigen::Isometry3d& T_vehicle_rect() const noexcept { return map_.T_vehicle_rect(); }
  StereoRenderer<Camera>& stereoRenderer() noexcept { return stereo_; }
  CameraRenderer<Virtual>& rectifiedRenderer() noexcept { return rect_; }

  /// Time of frame k (s).
  double time(int k) const {
    return options_.start_time + static_cast<double>(k) / options_.frame_rate;
  }
  /// Time, ego pose and noise key of frame k.
  FrameSpec spec(int k) const {
    FrameSpec s;
    s.time = time(k);
    s.T_world_vehicle = scene_.ego.pose(s.time);
    s.frame_index = static_cast<std::uint64_t>(static_cast<std::uint32_t>(k));
    return s;
  }

  /// @brief Renders frame k: the fisheye pair, the rectified left image and ground truth, and
  /// the FrameTruth with visible_pixels. Reuses the memory of `out`.
  void render(int k, SequenceFrame& out) {
    const FrameSpec s = spec(k);
    stereo_.render(scene_, s, out.stereo);
    renderTruth(k, out.truth, out.rectified_gt, &out.rectified_left);
  }

  /// @brief The ground truth of frame k only (no fisheye images): FrameTruth and the rectified
  /// left ground truth (and the noise-free rectified image when `rectified_left` is given).
  void renderTruth(int k, FrameTruth& truth, GroundTruth& rectified_gt,
                   Image<std::uint8_t>* rectified_left = nullptr) {
    const FrameSpec s = spec(k);
    Image<std::uint8_t>& img = rectified_left ? *rectified_left : rect_image_;
    rect_.render(scene_, s, img, &rectified_gt, options_.rectified_gt);
    const Isometry3d T_prev = k > 0 ? scene_.ego.pose(time(k - 1)) : s.T_world_vehicle;
    computeFrameTruth(scene_, k, s.time, s.T_world_vehicle, T_prev, truth);
    countVisiblePixels(rectified_gt, truth, counts_);
  }

  /// @brief FrameTruth of frame k without rendering (visible_pixels left 0).
  void frameTruth(int k, FrameTruth& truth) const {
    const FrameSpec s = spec(k);
    const Isometry3d T_prev = k > 0 ? scene_.ego.pose(time(k - 1)) : s.T_world_vehicle;
    computeFrameTruth(scene_, k, s.time, s.T_world_vehicle, T_prev, truth);
  }

 private:
  static int validated(const Scene& scene, const SequenceOptions& o) {
    scene.validate();
    o.validate(!Map::kCylindrical);
    return 0;
  }
  static RenderOptions rectifiedRenderOptions(const SequenceOptions& o) {
    RenderOptions r = o.render;
    r.supersampling = 1;
    r.float_output = false;
    r.gt_left = o.rectified_gt;
    r.gt_right = kGtNone;
    return r;
  }

  Scene scene_;
  SequenceOptions options_;
  StereoRenderer<Camera> stereo_;
  Map map_;
  CameraRenderer<Virtual> rect_;
  Image<std::uint8_t> rect_image_;
  std::vector<int> counts_;
};

}  // namespace f6d::sim
