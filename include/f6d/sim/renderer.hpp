#pragma once
/// @file
/// @brief Ray-casting renderer of sim::Scene through any f6d camera model, with supersampling,
/// a photometric sensor model and per-pixel ground truth (range, depth, 3D point, object id,
/// velocity), optical-flow, stereo-correspondence / disparity and chessboard-corner ground truth.
///
/// Camera models are template parameters (compile-time policy, f6d/camera/concept.hpp); the
/// renderer unprojects every pixel centre once, at construction, into a float ray table that
/// every frame reuses. Sub-pixel sample rays are interpolated from the table to second order
/// (central differences of the neighbouring pixel rays), so no frame calls unproject again.
///
/// Image formation, per pixel (x, y) of a camera at time t:
/// 1. Radiance L: albedo * (ambient + diffuse * max(0, n . l)) at the first surface hit along
///    the ray, or the sky. Anti-aliasing is adaptive: rays through the pixel corners are cast
///    once per frame (shared by neighbouring pixels); a pixel whose four corners and centre
///    see the same box face (or all ground, or all sky) is shaded once along its centre ray;
///    any other pixel, and every pixel on an exact (chessboard) face, is the mean of n x n
///    stratified samples at offsets ((i + 1/2)/n - 1/2, (j + 1/2)/n - 1/2). Textures are
///    band-limited to a footprint of 0.75 pixel (1 pixel for n = 1) measured on the surface,
///    so interiors need no supersampling; sub-pixel detail that misses all five rays of a
///    pixel (an object thinner than a pixel between its corners) can be missed.
///    Scene culling: per 16 x 16 tile a cone bounds the tile's rays; each box's bounding sphere
///    is tested against the cone once per frame, so a ray tests only a few boxes.
/// 2. Optional Gaussian point-spread function (sigma in pixels) applied to L.
/// 3. Vignetting V = max(0, 1 - vignetting * r^2 / r_ref^2), r the distance from the image
///    centre, r_ref the half diagonal.
/// 4. Grey value g = 255 gain (V L)^(1/gamma) + offset + noise_sigma * N(0, 1), rounded and
///    clamped to [0, 255] (the float output keeps g unrounded, clamped).
///    The noise sample of a pixel is a counter-based hash of (seed, frame index, camera index,
///    pixel index): deterministic and independent of the thread count and of the order of work.
///
/// Ground truth (GroundTruth) refers to the pixel-centre ray (not to the supersampled mix at
/// edges): point p in the camera frame (metres), range |p|, depth p.z, object id and velocity.
/// Velocity is the point's absolute velocity (relative to the world, so static points have 0)
/// expressed in the VEHICLE frame axes (x left, y up, z forward), as the 6D Vision state of
/// the paper (Section 6.2). Sky pixels: range = depth = +inf, point and velocity NaN, id kSkyId;
/// pixels outside the camera's valid image: NaN and id kNoPixel.
///
/// Threading: a renderer object holds per-frame workspaces and is not safe to use from two
/// threads at once; inside, each call splits rows with f6d::parallelForRange and every output
/// is bit-identical for any thread count. Const query methods (castRay, isVisible) are safe
/// to call concurrently after prepare().

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "f6d/camera/concept.hpp"
#include "f6d/camera/stereo_rig.hpp"
#include "f6d/core/error.hpp"
#include "f6d/core/parallel.hpp"
#include "f6d/image/image.hpp"
#include "f6d/sim/scene.hpp"
#include "f6d/sim/texture.hpp"

namespace f6d::sim {

/// Plain float pairs/triples for ground-truth images (Eigen types are not trivially copyable).
struct Float2 {
  float x, y;
};
struct Float3 {
  float x, y, z;
};

/// Which ground-truth images to fill (bit mask).
enum GroundTruthFlags : unsigned {
  kGtNone = 0,
  kGtRange = 1u << 0,
  kGtDepth = 1u << 1,
  kGtPoint = 1u << 2,
  kGtObjectId = 1u << 3,
  kGtVelocity = 1u << 4,
  kGtAll = 0x1f,
};

/// @brief Per-pixel ground truth of one camera (see the file comment for conventions).
struct GroundTruth {
  unsigned flags = kGtNone;   ///< which images below are filled
  Image<float> range;         ///< |p| (m)
  Image<float> depth;         ///< p.z (m)
  Image<Float3> point;        ///< p in the camera frame (m)
  Image<ObjectId> object_id;  ///< object hit by the pixel-centre ray
  Image<Float3> velocity;     ///< absolute velocity of p in vehicle-frame axes (m/s)
};

/// Status of a ground-truth correspondence (flow, stereo, corners).
enum GtStatus : std::uint8_t {
  kGtVisible = 0,    ///< the point is the first surface along its ray in the other view
  kGtOccluded = 1,   ///< it projects into the image but another surface is in front
  kGtOutOfView = 2,  ///< it does not project into the other image
  kGtNoSurface = 3,  ///< the pixel sees the sky or is outside the valid image
};

/// Optical flow ground truth of a camera between two frames.
struct FlowGroundTruth {
  Image<Float2> flow;          ///< uv(t1) - uv(t0) of the surface point seen at t0 (px)
  Image<Float3> point1;        ///< that point at t1 in the camera frame at t1 (scene flow)
  Image<std::uint8_t> status;  ///< GtStatus at t1
};

/// @brief Photometric model of one camera (see the file comment, steps 2-4).
struct Photometric {
  double gain = 1.0;         ///< multiplies the encoded signal (1: radiance 1 -> grey 255)
  double offset = 0.0;       ///< grey levels added
  double gamma = 1.0;        ///< encoding exponent 1/gamma (1: linear)
  double vignetting = 0.0;   ///< radial fall-off at the image corners, in [0, 1]
  double blur_sigma = 0.0;   ///< Gaussian PSF sigma (px), 0: none
  double noise_sigma = 0.0;  ///< additive Gaussian noise sigma (grey levels), 0: none

  void validate() const {
    require(std::isfinite(gain) && gain > 0.0, "sim::Photometric: gain must be > 0, got ", gain);
    require(std::isfinite(offset), "sim::Photometric: offset must be finite");
    require(std::isfinite(gamma) && gamma > 0.0, "sim::Photometric: gamma must be > 0, got ",
            gamma);
    require(vignetting >= 0.0 && vignetting <= 1.0,
            "sim::Photometric: vignetting must be in [0, 1], got ", vignetting);
    require(blur_sigma >= 0.0 && blur_sigma <= 20.0,
            "sim::Photometric: blur_sigma must be in [0, 20] px, got ", blur_sigma);
    require(noise_sigma >= 0.0 && std::isfinite(noise_sigma),
            "sim::Photometric: noise_sigma must be >= 0, got ", noise_sigma);
  }
};

/// Photometric models of the two cameras of a rig.
struct StereoPhotometric {
  Photometric left;
  Photometric right;
};

/// Rendering options.
struct RenderOptions {
  int supersampling = 2;        ///< n: n x n stratified samples per pixel, 1..8
  std::uint64_t seed = 1;       ///< noise seed
  int threads = 0;              ///< 0: f6d::numThreads()
  int tile_size = 16;           ///< culling tile size (px), 4..64
  bool float_output = false;    ///< also fill the float grey images
  unsigned gt_left = kGtAll;    ///< ground truth of the left camera
  unsigned gt_right = kGtNone;  ///< ground truth of the right camera

  void validate() const {
    require(supersampling >= 1 && supersampling <= 8,
            "sim::RenderOptions: supersampling must be in [1, 8], got ", supersampling);
    require(threads >= 0, "sim::RenderOptions: threads must be >= 0, got ", threads);
    require(tile_size >= 4 && tile_size <= 64,
            "sim::RenderOptions: tile_size must be in [4, 64], got ", tile_size);
    require(gt_left <= kGtAll && gt_right <= kGtAll,
            "sim::RenderOptions: unknown ground-truth flags");
  }
};

/// When and from where a frame is seen: time, ego pose and the frame index keying the noise.
struct FrameSpec {
  double time = 0.0;
  Isometry3d T_world_vehicle = Isometry3d::Identity();
  std::uint64_t frame_index = 0;
};

/// A chessboard inner corner as seen by one camera.
struct CornerObservation {
  ObjectId board = kFirstObjectId;               ///< object id of the chessboard
  int board_index = 0;                           ///< index into Scene::chessboards
  int row = 0, col = 0;                          ///< inner corner (i, j)
  int index = 0;                                 ///< i * innerCols + j
  Eigen::Vector2d uv = Eigen::Vector2d::Zero();  ///< exact projection (px)
  Eigen::Vector3d p_cam = Eigen::Vector3d::Zero();
  bool in_image = false;  ///< projects inside [-0.5, w-0.5] x [-0.5, h-0.5]
  bool facing = false;    ///< the printed side faces the camera
  bool visible = false;   ///< in_image, facing and not occluded
};

namespace detail {

inline constexpr float kRayEps = 1e-4f;  // minimum hit distance (m)

struct PreparedBox {
  float a[9];       // rows: box axes in the camera frame (d_box = A d)
  float o[3];       // camera centre in box coordinates
  float h[3];       // half sizes
  float c[3];       // bounding sphere centre (camera frame)
  float r, r2, cc;  // radius, radius^2, |c|^2
  float shade_out[6];
  float shade_in[6];
  std::uint16_t tex[6];
  std::uint32_t exact_faces;  // bit f: face f has an exact (chessboard) texture
  std::uint32_t seed;
  std::uint16_t object_index;
  ObjectId id;
};

struct PreparedGround {
  bool enabled = false;
  float R_wc[9];  // camera -> world rotation (row-major)
  float o_w[3];   // camera centre in the world
  float shade_up = 1.0f, shade_down = 1.0f;
};

struct ObjectKinematics {  // in vehicle-frame axes, at the prepared time
  Eigen::Vector3d v, w, c;
  bool moving = false;
};

struct Hit {
  float t = std::numeric_limits<float>::infinity();
  int box = -2;  // -2: nothing, -1: ground, >= 0: box index
  int face = 0;
  bool inside = false;
};

struct TileCone {
  float axis[3];
  float cos_h, sin_h, half;
  bool valid;
};

inline float dot3(const float* a, const float* b) {
  return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

// Ray (origin 0, unit direction d) against an oriented box; updates hit when nearer.
inline void intersectBox(const PreparedBox& b, int index, const float* d, Hit& hit) {
  const float bc = dot3(b.c, d);
  if (bc + b.r < kRayEps || bc - b.r > hit.t) return;
  if (b.r2 - (b.cc - bc * bc) < 0.0f) return;
  float db[3] = {dot3(b.a, d), dot3(b.a + 3, d), dot3(b.a + 6, d)};
  float tn = -std::numeric_limits<float>::infinity();
  float tf = std::numeric_limits<float>::infinity();
  int fn = 0, ff = 0;
  for (int k = 0; k < 3; ++k) {
    const float inv = 1.0f / db[k];
    float t0 = (-b.h[k] - b.o[k]) * inv;
    float t1 = (b.h[k] - b.o[k]) * inv;
    int f0 = 2 * k + 1, f1 = 2 * k;
    if (t0 > t1) {
      std::swap(t0, t1);
      std::swap(f0, f1);
    }
    if (t0 > tn) {
      tn = t0;
      fn = f0;
    }
    if (t1 < tf) {
      tf = t1;
      ff = f1;
    }
  }
  if (!(tn <= tf)) return;
  if (tn > kRayEps) {
    if (tn < hit.t) {
      hit.t = tn;
      hit.box = index;
      hit.face = fn;
      hit.inside = false;
    }
  } else if (tf > kRayEps && tf < hit.t) {
    hit.t = tf;
    hit.box = index;
    hit.face = ff;
    hit.inside = true;
  }
}

inline void intersectGround(const PreparedGround& g, const float* d, Hit& hit) {
  if (!g.enabled) return;
  const float dy = g.R_wc[3] * d[0] + g.R_wc[4] * d[1] + g.R_wc[5] * d[2];
  if (dy == 0.0f) return;
  const float t = -g.o_w[1] / dy;
  if (t > kRayEps && t < hit.t) {
    hit.t = t;
    hit.box = -1;
    hit.inside = g.o_w[1] < 0.0f;
  }
}

inline void normalize3(float* v) {
  const float n = std::sqrt(dot3(v, v));
  if (n > 0.0f) {
    const float inv = 1.0f / n;
    v[0] *= inv;
    v[1] *= inv;
    v[2] *= inv;
  }
}

inline float gaussianNoise(std::uint64_t h) {
  const float u1 = (static_cast<float>(h >> 40) + 0.5f) * (1.0f / 16777216.0f);
  const float u2 = static_cast<float>((h >> 8) & 0xffffffu) * (1.0f / 16777216.0f);
  return std::sqrt(-2.0f * std::log(u1)) * std::cos(6.28318530718f * u2);
}

}  // namespace detail

/// @brief Renders one camera of any f6d camera model (template parameter) and computes its
/// ground truth. The camera is mounted at T_vehicle_camera on the ego vehicle.
template <class Camera>
class CameraRenderer {
  static_assert(checkCameraModel<Camera>());

 public:
  using CamScalar = typename Camera::Scalar;

  /// @brief Builds the ray table (one unprojection per pixel centre, in parallel).
  /// @param camera           the camera model (any f6d model)
  /// @param size             image size (px), both > 0
  /// @param T_vehicle_camera camera pose in the vehicle frame
  /// @param photometric      sensor model
  /// @param camera_index     keys the noise (0 left, 1 right, ...)
  /// @param options          supersampling, seed, threads, tiles
  CameraRenderer(const Camera& camera, Size size, const Isometry3d& T_vehicle_camera,
                 const Photometric& photometric = {}, int camera_index = 0,
                 const RenderOptions& options = {})
      : camera_(camera),
        size_(size),
        T_vehicle_camera_(T_vehicle_camera),
        photometric_(photometric),
        camera_index_(camera_index),
        options_(options) {
    require(size.width > 0 && size.height > 0,
            "sim::CameraRenderer: image size must be positive, got ", size.width, "x", size.height);
    require(T_vehicle_camera.matrix().allFinite(),
            "sim::CameraRenderer: T_vehicle_camera must be finite");
    photometric.validate();
    options.validate();
    buildRayTable();
  }

  const Camera& camera() const { return camera_; }
  Size size() const { return size_; }
  const Isometry3d& T_vehicle_camera() const { return T_vehicle_camera_; }
  const Photometric& photometric() const { return photometric_; }
  void setPhotometric(const Photometric& p) {
    p.validate();
    photometric_ = p;
  }
  const RenderOptions& options() const { return options_; }
  /// Number of pixels with a valid ray.
  std::size_t validPixelCount() const {
    return static_cast<std::size_t>(std::count(valid_.begin(), valid_.end(), std::uint8_t(1)));
  }
  /// Unit ray (camera frame) of pixel (x, y) from the cached table; false when invalid.
  bool pixelRay(int x, int y, Eigen::Vector3f& ray) const {
    ray.setZero();
    if (x < 0 || y < 0 || x >= size_.width || y >= size_.height) return false;
    const std::size_t i = static_cast<std::size_t>(y) * size_.width + x;
    ray = Eigen::Vector3f(rays_[3 * i], rays_[3 * i + 1], rays_[3 * i + 2]);
    return valid_[i] != 0;
  }

  /// @brief Transforms the scene at frame.time into this camera's frame and builds the
  /// per-tile candidate lists. render() calls it; call it directly before castRay/isVisible.
  /// Throws InvalidArgument when the scene is invalid.
  void prepare(const Scene& scene, const FrameSpec& frame) {
    scene.validate();
    require(frame.T_world_vehicle.matrix().allFinite() && std::isfinite(frame.time),
            "sim::CameraRenderer::prepare: frame time and pose must be finite");
    scene_ = &scene;
    frame_ = frame;
    T_world_camera_ = frame.T_world_vehicle * T_vehicle_camera_;
    const Isometry3d T_camera_world = T_world_camera_.inverse();
    const Eigen::Matrix3d R_cw = T_camera_world.linear();
    const Eigen::Vector3d l_cam = (R_cw * scene.light.direction.normalized()).eval();
    const Isometry3d T_vehicle_world = frame.T_world_vehicle.inverse();

    boxes_.clear();
    kin_.clear();
    kin_.resize(scene.objects.size());
    for (std::size_t oi = 0; oi < scene.objects.size(); ++oi) {
      const Object& obj = scene.objects[oi];
      const Isometry3d T_wo = obj.motion.pose(frame.time);
      auto& k = kin_[oi];
      k.moving = !obj.motion.isStatic();
      k.v = T_vehicle_world.linear() * obj.motion.originVelocity(frame.time);
      k.w = T_vehicle_world.linear() * Vector3d(0.0, obj.motion.yaw_rate, 0.0);
      k.c = T_vehicle_world * T_wo.translation();
      const Isometry3d T_co = T_camera_world * T_wo;
      for (const Box& bx : obj.boxes) {
        const Isometry3d T_cb = T_co * bx.T_object_box;
        const Eigen::Matrix3d A = T_cb.linear().transpose();  // camera -> box
        const Eigen::Vector3d o = -(A * T_cb.translation());
        detail::PreparedBox pb{};
        for (int r = 0; r < 3; ++r)
          for (int c = 0; c < 3; ++c) pb.a[3 * r + c] = static_cast<float>(A(r, c));
        for (int i = 0; i < 3; ++i) {
          pb.o[i] = static_cast<float>(o[i]);
          pb.h[i] = static_cast<float>(bx.half_size[i]);
          pb.c[i] = static_cast<float>(T_cb.translation()[i]);
        }
        const double rad = bx.half_size.norm() * (1.0 + 1e-5) + 1e-4;
        pb.r = static_cast<float>(rad);
        pb.r2 = pb.r * pb.r;
        pb.cc = dot3f(pb.c, pb.c);
        for (int f = 0; f < 6; ++f) {
          const double sign = (f & 1) ? -1.0 : 1.0;
          const double nl = sign * A.row(f / 2).dot(l_cam);
          pb.shade_out[f] =
              scene.light.ambient + scene.light.diffuse * static_cast<float>(std::max(0.0, nl));
          pb.shade_in[f] =
              scene.light.ambient + scene.light.diffuse * static_cast<float>(std::max(0.0, -nl));
          pb.tex[f] = bx.texture[f];
          if (scene.textures[bx.texture[f]].pattern == Pattern::kChessboard)
            pb.exact_faces |= 1u << f;
        }
        pb.seed = bx.seed * 0x9e3779b1u + static_cast<std::uint32_t>(oi) * 0x85ebca6bu;
        pb.object_index = static_cast<std::uint16_t>(oi);
        pb.id = obj.id;
        boxes_.push_back(pb);
      }
    }
    require(boxes_.size() < 0xffffffu, "sim::CameraRenderer: too many boxes");

    ground_.enabled = scene.has_ground;
    const Eigen::Matrix3d R_wc = T_world_camera_.linear();
    for (int r = 0; r < 3; ++r) {
      ground_.o_w[r] = static_cast<float>(T_world_camera_.translation()[r]);
      for (int c = 0; c < 3; ++c) ground_.R_wc[3 * r + c] = static_cast<float>(R_wc(r, c));
    }
    const double ly = scene.light.direction.normalized().y();
    ground_.shade_up =
        scene.light.ambient + scene.light.diffuse * static_cast<float>(std::max(0.0, ly));
    ground_.shade_down =
        scene.light.ambient + scene.light.diffuse * static_cast<float>(std::max(0.0, -ly));

    buildTileLists();
  }

  /// @brief Renders the frame: fills `image` (8-bit grey), optionally `grey` (float grey
  /// levels) and `gt` with the ground truth selected by gt_flags.
  void render(const Scene& scene, const FrameSpec& frame, Image<std::uint8_t>& image,
              GroundTruth* gt = nullptr, unsigned gt_flags = kGtAll, Image<float>* grey = nullptr) {
    require(gt_flags <= kGtAll, "sim::CameraRenderer::render: unknown ground-truth flags");
    prepare(scene, frame);
    const int W = size_.width, H = size_.height;
    radiance_.resize(W, H);
    const unsigned flags = gt ? gt_flags : kGtNone;
    if (gt) {
      gt->flags = flags;
      if (flags & kGtRange) gt->range.resize(W, H);
      if (flags & kGtDepth) gt->depth.resize(W, H);
      if (flags & kGtPoint) gt->point.resize(W, H);
      if (flags & kGtObjectId) gt->object_id.resize(W, H);
      if (flags & kGtVelocity) gt->velocity.resize(W, H);
    }
    if (options_.supersampling > 1) {
      corner_keys_.resize(static_cast<std::size_t>(W + 1) * static_cast<std::size_t>(H + 1));
      parallelForChunks(
          0, H + 1, std::max(1, (H + 1) / kRowsPerChunk),
          [&](int j0, int j1) { cornerRows(j0, j1); }, options_.threads);
    }
    // Blocks of rows taken by whichever thread is free: the cost per row varies a lot (sky,
    // ground with textures), so one half per thread would leave one thread waiting.
    parallelForChunks(
        0, H, std::max(1, H / kRowsPerChunk),
        [&](int y0, int y1) { renderRows(y0, y1, gt, flags); }, options_.threads);
    if (photometric_.blur_sigma > 0.0) blurRadiance();
    image.resize(W, H);
    if (grey) grey->resize(W, H);
    parallelForRange(
        0, H, [&](int y0, int y1) { encodeRows(y0, y1, image, grey); }, 8, options_.threads);
  }

  /// @brief First surface along a ray of the prepared frame (camera frame, any direction).
  /// @param dir ray direction (need not be unit)
  /// @param t   distance along the unit ray to the hit (m), +inf for the sky
  /// @param id  object id hit (kSkyId for none)
  /// @return true when a surface was hit
  bool castRay(const Eigen::Vector3d& dir, double& t, ObjectId& id) const {
    const double n = dir.norm();
    t = std::numeric_limits<double>::infinity();
    id = kSkyId;
    if (!(n > 0.0) || !std::isfinite(n)) return false;
    const float d[3] = {static_cast<float>(dir.x() / n), static_cast<float>(dir.y() / n),
                        static_cast<float>(dir.z() / n)};
    detail::Hit hit;
    for (std::size_t i = 0; i < boxes_.size(); ++i)
      detail::intersectBox(boxes_[i], static_cast<int>(i), d, hit);
    detail::intersectGround(ground_, d, hit);
    if (hit.box == -2) return false;
    t = hit.t;
    id = hit.box == -1 ? kGroundId : boxes_[static_cast<std::size_t>(hit.box)].id;
    return true;
  }

  /// @brief True when p (camera frame, prepared frame) is the first surface along its ray:
  /// nothing is hit nearer than |p| - (2e-4 |p| + 1e-3) m.
  bool isVisible(const Eigen::Vector3d& p_cam) const {
    double t;
    ObjectId id;
    const double r = p_cam.norm();
    if (!castRay(p_cam, t, id)) return true;
    return t >= r - (2e-4 * r + 1e-3);
  }

  /// @brief Projects a camera-frame point with the camera model; true when it lands inside
  /// [-0.5, w - 0.5] x [-0.5, h - 0.5].
  bool projectToImage(const Eigen::Vector3d& p_cam, Eigen::Vector2d& uv) const {
    typename Camera::Vec2 q;
    const bool ok = camera_.project(p_cam.cast<CamScalar>(), q);
    uv = q.template cast<double>();
    return ok && uv.allFinite() && uv.x() >= -0.5 && uv.y() >= -0.5 &&
           uv.x() <= size_.width - 0.5 && uv.y() <= size_.height - 0.5;
  }

  /// Mean number of candidate boxes per culling tile of the prepared frame (a cost figure).
  double meanCandidatesPerTile() const {
    return cones_.empty() ? 0.0 : static_cast<double>(tile_items_.size()) / cones_.size();
  }
  /// Number of boxes of the prepared frame.
  std::size_t boxCount() const { return boxes_.size(); }

  /// T_world_camera of the prepared frame.
  const Isometry3d& T_world_camera() const { return T_world_camera_; }

  /// @brief Exact projections of every inner corner of every chessboard of the scene at
  /// `frame`, with in_image / facing / visible flags.
  std::vector<CornerObservation> chessboardCorners(const Scene& scene, const FrameSpec& frame) {
    prepare(scene, frame);
    std::vector<CornerObservation> out;
    const Isometry3d T_cw = T_world_camera_.inverse();
    for (std::size_t b = 0; b < scene.chessboards.size(); ++b) {
      const ChessboardTarget& cb = scene.chessboards[b];
      const Isometry3d T_c_board =
          T_cw * scene.objectPose(cb.object, frame.time) * cb.T_object_board;
      // The printed side faces the camera when the camera centre is on the board's -z side.
      const bool facing = (T_c_board.inverse().translation().z() < 0.0);
      for (int i = 0; i < cb.spec.innerRows(); ++i)
        for (int j = 0; j < cb.spec.innerCols(); ++j) {
          CornerObservation c;
          c.board = cb.object;
          c.board_index = static_cast<int>(b);
          c.row = i;
          c.col = j;
          c.index = i * cb.spec.innerCols() + j;
          c.p_cam = T_c_board * cb.spec.corner(i, j);
          c.in_image = projectToImage(c.p_cam, c.uv);
          c.facing = facing;
          c.visible = c.in_image && facing && isVisible(c.p_cam);
          out.push_back(c);
        }
    }
    return out;
  }

  /// @brief Optical flow ground truth from frame f0 (gt0 rendered at f0 with kGtPoint and
  /// kGtObjectId) to frame f1: each surface point seen at t0 is moved with its object (static
  /// points stay), seen from the ego pose at t1 and projected; status says whether it is the
  /// visible surface at t1. Leaves this renderer prepared at f1.
  void flow(const Scene& scene, const FrameSpec& f0, const GroundTruth& gt0, const FrameSpec& f1,
            FlowGroundTruth& out) {
    require((gt0.flags & kGtPoint) && (gt0.flags & kGtObjectId) && gt0.point.size() == size_ &&
                gt0.object_id.size() == size_,
            "sim::CameraRenderer::flow: gt0 must hold points and object ids of this camera");
    prepare(scene, f1);
    const int W = size_.width, H = size_.height;
    out.flow.resize(W, H);
    out.point1.resize(W, H);
    out.status.resize(W, H);
    const Isometry3d T_wc0 = f0.T_world_vehicle * T_vehicle_camera_;
    const Isometry3d T_c1w = T_world_camera_.inverse();
    std::vector<Isometry3d>& motion = flow_motion_;  // reused workspaces
    std::vector<char>& moving = flow_moving_;
    motion.resize(scene.objects.size());
    moving.resize(scene.objects.size());
    for (std::size_t k = 0; k < scene.objects.size(); ++k) {
      const auto& m = scene.objects[k].motion;
      moving[k] = !m.isStatic();
      if (moving[k]) motion[k] = m.pose(f1.time) * m.pose(f0.time).inverse();
    }
    const Isometry3d static_map = T_c1w * T_wc0;
    parallelForRange(
        0, H,
        [&](int y0, int y1) {
          constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
          for (int y = y0; y < y1; ++y)
            for (int x = 0; x < W; ++x) {
              const ObjectId id = gt0.object_id(x, y);
              const Float3 q = gt0.point(x, y);
              Float2& fl = out.flow(x, y);
              std::uint8_t& st = out.status(x, y);
              if (id == kSkyId || id == kNoPixel || !std::isfinite(q.x)) {
                fl = {kNaN, kNaN};
                out.point1(x, y) = {kNaN, kNaN, kNaN};
                st = kGtNoSurface;
                continue;
              }
              const Eigen::Vector3d p0(q.x, q.y, q.z);
              Eigen::Vector3d p1;
              if (id >= kFirstObjectId && moving[id - kFirstObjectId])
                p1 = T_c1w * (motion[id - kFirstObjectId] * (T_wc0 * p0));
              else
                p1 = static_map * p0;
              out.point1(x, y) = {static_cast<float>(p1.x()), static_cast<float>(p1.y()),
                                  static_cast<float>(p1.z())};
              Eigen::Vector2d uv;
              const bool inside = projectToImage(p1, uv);
              fl = {static_cast<float>(uv.x() - x), static_cast<float>(uv.y() - y)};
              if (!inside) {
                st = kGtOutOfView;
                if (!camera_.isInDomain(p1.cast<CamScalar>())) fl = {kNaN, kNaN};
              } else {
                st = isVisible(p1) ? kGtVisible : kGtOccluded;
              }
            }
        },
        4, options_.threads);
  }

 private:
  static constexpr double kPiD = 3.14159265358979323846;
  static constexpr int kRowsPerChunk = 16;  // rows per block of the parallel render loops
  static float dot3f(const float* a, const float* b) { return detail::dot3(a, b); }

  void buildRayTable() {
    const int W = size_.width, H = size_.height;
    const std::size_t n = static_cast<std::size_t>(W) * static_cast<std::size_t>(H);
    rays_.assign(3 * n, 0.0f);
    valid_.assign(n, 0);
    parallelForRange(
        0, H,
        [&](int y0, int y1) {
          for (int y = y0; y < y1; ++y)
            for (int x = 0; x < W; ++x) {
              typename Camera::Vec2 uv(static_cast<CamScalar>(x), static_cast<CamScalar>(y));
              typename Camera::Vec3 ray;
              const std::size_t i = static_cast<std::size_t>(y) * W + x;
              if (!camera_.unproject(uv, ray)) continue;
              Eigen::Vector3d r = ray.template cast<double>();
              const double nr = r.norm();
              if (!(nr > 0.0) || !r.allFinite()) continue;
              r /= nr;
              rays_[3 * i] = static_cast<float>(r.x());
              rays_[3 * i + 1] = static_cast<float>(r.y());
              rays_[3 * i + 2] = static_cast<float>(r.z());
              valid_[i] = 1;
            }
        },
        8, options_.threads);
    // Pixel footprint angle from the neighbouring rays.
    pixel_angle_.assign(n, 0.0f);
    parallelForRange(
        0, H,
        [&](int y0, int y1) {
          for (int y = y0; y < y1; ++y)
            for (int x = 0; x < W; ++x) {
              if (!pixelOk(x, y)) continue;
              float ju[3], jv[3], huu[3], hvv[3], huv[3];
              rayDerivatives(x, y, ju, jv, huu, hvv, huv);
              const float lu = std::sqrt(detail::dot3(ju, ju));
              const float lv = std::sqrt(detail::dot3(jv, jv));
              float a = std::sqrt(lu * lv);
              if (!(a > 0.0f)) a = std::max(lu, lv);
              pixel_angle_[static_cast<std::size_t>(y) * W + x] = a;
            }
        },
        8, options_.threads);
    // Culling cones per tile: axis = mean ray, half angle = largest angle to a tile ray plus
    // 0.75 of the largest angle between neighbouring rays (covers sub-pixel and corner rays).
    const int ts = options_.tile_size;
    tiles_x_ = (W + ts - 1) / ts;
    tiles_y_ = (H + ts - 1) / ts;
    cones_.assign(static_cast<std::size_t>(tiles_x_) * tiles_y_, detail::TileCone{});
    parallelForRange(
        0, tiles_y_,
        [&](int ty0, int ty1) {
          for (int ty = ty0; ty < ty1; ++ty)
            for (int tx = 0; tx < tiles_x_; ++tx) {
              detail::TileCone& cone = cones_[static_cast<std::size_t>(ty) * tiles_x_ + tx];
              const int x0 = tx * ts, x1 = std::min(W, x0 + ts);
              const int y0 = ty * ts, y1 = std::min(H, y0 + ts);
              double axis[3] = {0.0, 0.0, 0.0};
              int count = 0;
              float max_step = 0.0f;
              for (int y = y0; y < y1; ++y)
                for (int x = x0; x < x1; ++x) {
                  if (!pixelOk(x, y)) continue;
                  const float* r = rayAt(x, y);
                  for (int k = 0; k < 3; ++k) axis[k] += r[k];
                  ++count;
                  max_step = std::max(max_step, pixel_angle_[static_cast<std::size_t>(y) * W + x]);
                }
              cone.valid = count > 0;
              if (!cone.valid) continue;
              const double an =
                  std::sqrt(axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]);
              if (an > 0.0) {
                for (double& v : axis) v /= an;
              } else {
                axis[0] = axis[1] = 0.0;
                axis[2] = 1.0;
              }
              double min_cos = 1.0;
              for (int y = y0; y < y1; ++y)
                for (int x = x0; x < x1; ++x) {
                  if (!pixelOk(x, y)) continue;
                  const float* r = rayAt(x, y);
                  min_cos = std::min(min_cos, axis[0] * r[0] + axis[1] * r[1] + axis[2] * r[2]);
                }
              // Neighbour steps can exceed the footprint angle for anisotropic pixels: use
              // twice the footprint as the margin.
              const double half =
                  std::min(kPiD, std::acos(std::clamp(min_cos, -1.0, 1.0)) + 2.0 * max_step + 1e-4);
              for (int k = 0; k < 3; ++k) cone.axis[k] = static_cast<float>(axis[k]);
              cone.cos_h = static_cast<float>(std::cos(half));
              cone.sin_h = static_cast<float>(std::sin(half));
              cone.half = static_cast<float>(half);
            }
        },
        1, options_.threads);
  }

  void buildTileLists() {
    const std::size_t nt = cones_.size();
    tile_offsets_.assign(nt + 1, 0);
    tile_items_.clear();
    // Angular radius of each bounding sphere seen from the camera centre.
    sphere_.resize(boxes_.size());
    for (std::size_t b = 0; b < boxes_.size(); ++b) {
      const auto& pb = boxes_[b];
      const double dist = std::sqrt(static_cast<double>(pb.cc));
      auto& s = sphere_[b];
      s.inside = dist <= pb.r;
      if (!s.inside) {
        s.dir[0] = static_cast<float>(pb.c[0] / dist);
        s.dir[1] = static_cast<float>(pb.c[1] / dist);
        s.dir[2] = static_cast<float>(pb.c[2] / dist);
        s.sin_b = static_cast<float>(pb.r / dist);
        s.cos_b = static_cast<float>(std::sqrt(std::max(0.0, 1.0 - double(s.sin_b) * s.sin_b)));
        s.beta = static_cast<float>(std::asin(std::min(1.0, pb.r / dist)));
      }
    }
    for (std::size_t t = 0; t < nt; ++t) {
      const detail::TileCone& cone = cones_[t];
      if (cone.valid) {
        for (std::size_t b = 0; b < boxes_.size(); ++b) {
          const auto& s = sphere_[b];
          bool cand = s.inside;
          if (!cand) {
            // angle(axis, dir) <= half + beta  <=>  cos(angle) >= cos(half + beta)
            const float cos_sum = cone.cos_h * s.cos_b - cone.sin_h * s.sin_b;
            const bool wide = cone.half + s.beta >= 3.14159f;
            cand = wide || detail::dot3(cone.axis, s.dir) >= cos_sum - 1e-6f;
          }
          if (cand) tile_items_.push_back(static_cast<std::uint32_t>(b));
        }
      }
      tile_offsets_[t + 1] = static_cast<std::uint32_t>(tile_items_.size());
    }
  }

  // Radiance along a sample ray with hit `h`; `angle` is the sample spacing in radians.
  float shade(const float* d, const detail::Hit& h, float angle) const {
    const Scene& sc = *scene_;
    if (h.box == -2) {
      const float dy = ground_.R_wc[3] * d[0] + ground_.R_wc[4] * d[1] + ground_.R_wc[5] * d[2];
      if (dy >= 0.0f) return sc.sky.horizon + (sc.sky.zenith - sc.sky.horizon) * std::sqrt(dy);
      const float k = std::min(1.0f, -dy * 50.0f);
      return sc.sky.horizon + (sc.sky.below - sc.sky.horizon) * k;
    }
    if (h.box == -1) {
      const float* R = ground_.R_wc;
      const float dx = R[0] * d[0] + R[1] * d[1] + R[2] * d[2];
      const float dy = R[3] * d[0] + R[4] * d[1] + R[5] * d[2];
      const float dz = R[6] * d[0] + R[7] * d[1] + R[8] * d[2];
      const float x = ground_.o_w[0] + h.t * dx;
      const float z = ground_.o_w[2] + h.t * dz;
      const float cosi = std::max(std::abs(dy), 0.02f);
      const float w = h.t * angle / std::sqrt(cosi);
      const float a = sc.ground.evaluate(x, z, w);
      return a * (h.inside ? ground_.shade_down : ground_.shade_up);
    }
    const detail::PreparedBox& b = boxes_[static_cast<std::size_t>(h.box)];
    const float db[3] = {detail::dot3(b.a, d), detail::dot3(b.a + 3, d), detail::dot3(b.a + 6, d)};
    const float p[3] = {b.o[0] + h.t * db[0] + b.h[0], b.o[1] + h.t * db[1] + b.h[1],
                        b.o[2] + h.t * db[2] + b.h[2]};
    const int axis = h.face >> 1;
    float s, t;
    if (axis == 0) {
      s = p[2];
      t = p[1];
    } else if (axis == 1) {
      s = p[0];
      t = p[2];
    } else {
      s = p[0];
      t = p[1];
    }
    const float cosi = std::max(std::abs(db[axis]), 0.02f);
    const float w = h.t * angle / std::sqrt(cosi);
    const Texture& tex = sc.textures[b.tex[h.face]];
    const float a = tex.evaluate(s, t, w, b.seed + static_cast<std::uint32_t>(h.face));
    return a * (h.inside ? b.shade_in[h.face] : b.shade_out[h.face]);
  }

  void castSample(const float* d, const std::uint32_t* items, std::uint32_t count,
                  detail::Hit& hit) const {
    for (std::uint32_t k = 0; k < count; ++k)
      detail::intersectBox(boxes_[items[k]], static_cast<int>(items[k]), d, hit);
    detail::intersectGround(ground_, d, hit);
  }

  void writeGt(GroundTruth* gt, unsigned flags, int x, int y, const float* c,
               const detail::Hit& hit) const {
    constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
    constexpr float kInf = std::numeric_limits<float>::infinity();
    if (hit.box == -2) {
      if (flags & kGtRange) gt->range(x, y) = kInf;
      if (flags & kGtDepth) gt->depth(x, y) = kInf;
      if (flags & kGtPoint) gt->point(x, y) = {kNaN, kNaN, kNaN};
      if (flags & kGtObjectId) gt->object_id(x, y) = kSkyId;
      if (flags & kGtVelocity) gt->velocity(x, y) = {kNaN, kNaN, kNaN};
      return;
    }
    const float t = hit.t;
    const Float3 p{t * c[0], t * c[1], t * c[2]};
    if (flags & kGtRange) gt->range(x, y) = t;
    if (flags & kGtDepth) gt->depth(x, y) = p.z;
    if (flags & kGtPoint) gt->point(x, y) = p;
    const int oi = hit.box >= 0 ? boxes_[static_cast<std::size_t>(hit.box)].object_index : -1;
    if (flags & kGtObjectId)
      gt->object_id(x, y) =
          hit.box == -1 ? kGroundId : boxes_[static_cast<std::size_t>(hit.box)].id;
    if (flags & kGtVelocity) {
      Float3 v{0.0f, 0.0f, 0.0f};
      if (oi >= 0 && kin_[static_cast<std::size_t>(oi)].moving) {
        const auto& k = kin_[static_cast<std::size_t>(oi)];
        const Eigen::Vector3d pv = T_vehicle_camera_ * Eigen::Vector3d(p.x, p.y, p.z);
        const Eigen::Vector3d vel = k.v + k.w.cross(pv - k.c);
        v = {static_cast<float>(vel.x()), static_cast<float>(vel.y()), static_cast<float>(vel.z())};
      }
      gt->velocity(x, y) = v;
    }
  }

  void writeGtInvalid(GroundTruth* gt, unsigned flags, int x, int y) const {
    constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
    if (flags & kGtRange) gt->range(x, y) = kNaN;
    if (flags & kGtDepth) gt->depth(x, y) = kNaN;
    if (flags & kGtPoint) gt->point(x, y) = {kNaN, kNaN, kNaN};
    if (flags & kGtObjectId) gt->object_id(x, y) = kNoPixel;
    if (flags & kGtVelocity) gt->velocity(x, y) = {kNaN, kNaN, kNaN};
  }

  // Surface key of a hit: equal keys <=> same box face (or both ground, both sky).
  static std::int32_t surfaceKey(const detail::Hit& h) {
    return h.box < 0 ? h.box : h.box * 16 + h.face * 2 + (h.inside ? 1 : 0);
  }
  static constexpr std::int32_t kInvalidKey = -100;

  bool pixelOk(int x, int y) const {
    return x >= 0 && y >= 0 && x < size_.width && y < size_.height &&
           valid_[static_cast<std::size_t>(y) * size_.width + x];
  }
  const float* rayAt(int x, int y) const {
    return &rays_[3 * (static_cast<std::size_t>(y) * size_.width + x)];
  }
  void tileItems(int x, int y, const std::uint32_t*& items, std::uint32_t& count) const {
    const int ts = options_.tile_size;
    const std::size_t tile = static_cast<std::size_t>(y / ts) * tiles_x_ + x / ts;
    items = tile_items_.data() + tile_offsets_[tile];
    count = tile_offsets_[tile + 1] - tile_offsets_[tile];
  }

  // Pass 1 (supersampling only): surface keys along the rays through the pixel corners
  // (i - 1/2, j - 1/2), i in [0, W], j in [0, H]; the corner ray is the normalised mean of the
  // valid pixel rays around it. A pixel whose four corners and centre see the same surface is
  // shaded once; the others are supersampled.
  void cornerRows(int j0, int j1) {
    const int W = size_.width, H = size_.height;
    for (int j = j0; j < j1; ++j) {
      std::int32_t* keys = &corner_keys_[static_cast<std::size_t>(j) * (W + 1)];
      for (int i = 0; i <= W; ++i) {
        float d[3] = {0.0f, 0.0f, 0.0f};
        int count = 0;
        for (int dy = -1; dy <= 0; ++dy)
          for (int dx = -1; dx <= 0; ++dx)
            if (pixelOk(i + dx, j + dy)) {
              const float* r = rayAt(i + dx, j + dy);
              d[0] += r[0];
              d[1] += r[1];
              d[2] += r[2];
              ++count;
            }
        if (count == 0) {
          keys[i] = kInvalidKey;
          continue;
        }
        detail::normalize3(d);
        const std::uint32_t* items;
        std::uint32_t n_items;
        tileItems(std::min(i, W - 1), std::min(j, H - 1), items, n_items);
        detail::Hit hit;
        castSample(d, items, n_items, hit);
        keys[i] = surfaceKey(hit);
      }
    }
  }

  // Pass 2: shading and ground truth of rows [y0, y1).
  void renderRows(int y0, int y1, GroundTruth* gt, unsigned flags) {
    const int W = size_.width;
    const int n = options_.supersampling;
    const float inv_n = 1.0f / static_cast<float>(n);
    const float inv_n2 = inv_n * inv_n;
    const float tex_scale = n == 1 ? 1.0f : 0.75f;
    for (int y = y0; y < y1; ++y) {
      float* rad = radiance_.row(y);
      const std::int32_t* k_top =
          n > 1 ? &corner_keys_[static_cast<std::size_t>(y) * (W + 1)] : nullptr;
      const std::int32_t* k_bot = n > 1 ? k_top + (W + 1) : nullptr;
      for (int x = 0; x < W; ++x) {
        if (!pixelOk(x, y)) {
          rad[x] = 0.0f;
          if (flags) writeGtInvalid(gt, flags, x, y);
          continue;
        }
        const float* c = rayAt(x, y);
        const float tex_angle = pixel_angle_[static_cast<std::size_t>(y) * W + x] * tex_scale;
        const std::uint32_t* items;
        std::uint32_t count;
        tileItems(x, y, items, count);
        detail::Hit centre;
        castSample(c, items, count, centre);
        const std::int32_t key = surfaceKey(centre);
        const bool uniform = n == 1 || (k_top[x] == key && k_top[x + 1] == key && k_bot[x] == key &&
                                        k_bot[x + 1] == key && !exactFace(centre));
        if (uniform) {
          rad[x] = shade(c, centre, tex_angle);
        } else {
          float ju[3], jv[3], huu[3], hvv[3], huv[3];
          rayDerivatives(x, y, ju, jv, huu, hvv, huv);
          float sum = 0.0f;
          for (int j = 0; j < n; ++j) {
            const float dv = (static_cast<float>(j) + 0.5f) * inv_n - 0.5f;
            for (int i = 0; i < n; ++i) {
              const float du = (static_cast<float>(i) + 0.5f) * inv_n - 0.5f;
              float d[3];
              for (int q = 0; q < 3; ++q)
                d[q] = c[q] + du * ju[q] + dv * jv[q] +
                       0.5f * (du * du * huu[q] + dv * dv * hvv[q]) + du * dv * huv[q];
              detail::normalize3(d);
              detail::Hit hit;
              castSample(d, items, count, hit);
              sum += shade(d, hit, tex_angle);
            }
          }
          rad[x] = sum * inv_n2;
        }
        if (flags) writeGt(gt, flags, x, y, c, centre);
      }
    }
  }

  // First and second derivatives of the pixel ray with respect to (u, v), by central
  // differences of the neighbouring table rays (one-sided at the border of the valid image).
  void rayDerivatives(int x, int y, float* ju, float* jv, float* huu, float* hvv,
                      float* huv) const {
    const float* c = rayAt(x, y);
    const bool xp = pixelOk(x + 1, y), xm = pixelOk(x - 1, y);
    const bool yp = pixelOk(x, y + 1), ym = pixelOk(x, y - 1);
    const bool diag = pixelOk(x + 1, y + 1) && pixelOk(x - 1, y - 1) && pixelOk(x + 1, y - 1) &&
                      pixelOk(x - 1, y + 1);
    for (int k = 0; k < 3; ++k) {
      ju[k] = jv[k] = huu[k] = hvv[k] = huv[k] = 0.0f;
      if (xp && xm) {
        ju[k] = 0.5f * (rayAt(x + 1, y)[k] - rayAt(x - 1, y)[k]);
        huu[k] = rayAt(x + 1, y)[k] - 2.0f * c[k] + rayAt(x - 1, y)[k];
      } else if (xp) {
        ju[k] = rayAt(x + 1, y)[k] - c[k];
      } else if (xm) {
        ju[k] = c[k] - rayAt(x - 1, y)[k];
      }
      if (yp && ym) {
        jv[k] = 0.5f * (rayAt(x, y + 1)[k] - rayAt(x, y - 1)[k]);
        hvv[k] = rayAt(x, y + 1)[k] - 2.0f * c[k] + rayAt(x, y - 1)[k];
      } else if (yp) {
        jv[k] = rayAt(x, y + 1)[k] - c[k];
      } else if (ym) {
        jv[k] = c[k] - rayAt(x, y - 1)[k];
      }
      if (diag)
        huv[k] = 0.25f * (rayAt(x + 1, y + 1)[k] - rayAt(x + 1, y - 1)[k] - rayAt(x - 1, y + 1)[k] +
                          rayAt(x - 1, y - 1)[k]);
    }
  }

  bool exactFace(const detail::Hit& h) const {
    return h.box >= 0 && ((boxes_[static_cast<std::size_t>(h.box)].exact_faces >> h.face) & 1u);
  }

  void blurRadiance() {
    const int W = size_.width, H = size_.height;
    const double sigma = photometric_.blur_sigma;
    const int r = std::max(1, static_cast<int>(std::ceil(3.0 * sigma)));
    kernel_.resize(static_cast<std::size_t>(2 * r + 1));
    double sum = 0.0;
    for (int k = -r; k <= r; ++k) sum += std::exp(-0.5 * k * k / (sigma * sigma));
    for (int k = -r; k <= r; ++k)
      kernel_[static_cast<std::size_t>(k + r)] =
          static_cast<float>(std::exp(-0.5 * k * k / (sigma * sigma)) / sum);
    blur_tmp_.resize(W, H);
    const float* kern = kernel_.data();
    // Horizontal pass: radiance -> tmp; vertical pass: tmp -> radiance (borders clamped).
    parallelForRange(
        0, H,
        [&](int y0, int y1) {
          for (int y = y0; y < y1; ++y) {
            const float* src = radiance_.row(y);
            float* dst = blur_tmp_.row(y);
            for (int x = 0; x < W; ++x) {
              float acc = 0.0f;
              for (int k = -r; k <= r; ++k) acc += kern[k + r] * src[std::clamp(x + k, 0, W - 1)];
              dst[x] = acc;
            }
          }
        },
        8, options_.threads);
    parallelForRange(
        0, H,
        [&](int y0, int y1) {
          for (int y = y0; y < y1; ++y) {
            float* dst = radiance_.row(y);
            for (int x = 0; x < W; ++x) dst[x] = 0.0f;
            for (int k = -r; k <= r; ++k) {
              const float* src = blur_tmp_.row(std::clamp(y + k, 0, H - 1));
              const float wk = kern[k + r];
              for (int x = 0; x < W; ++x) dst[x] += wk * src[x];
            }
          }
        },
        8, options_.threads);
  }

  void encodeRows(int y0, int y1, Image<std::uint8_t>& image, Image<float>* grey) const {
    const int W = size_.width, H = size_.height;
    const Photometric& ph = photometric_;
    const float gain = static_cast<float>(255.0 * ph.gain);
    const float offset = static_cast<float>(ph.offset);
    const float inv_gamma = static_cast<float>(1.0 / ph.gamma);
    const bool linear = ph.gamma == 1.0;
    const float sigma = static_cast<float>(ph.noise_sigma);
    const float cx = 0.5f * static_cast<float>(W - 1), cy = 0.5f * static_cast<float>(H - 1);
    const float vig = static_cast<float>(ph.vignetting) / (cx * cx + cy * cy + 1e-6f);
    const std::uint64_t key =
        hashCombine(hashCombine(hashCombine(options_.seed, 0x51u), frame_.frame_index),
                    static_cast<std::uint64_t>(camera_index_));
    for (int y = y0; y < y1; ++y) {
      const float* rad = radiance_.row(y);
      std::uint8_t* out = image.row(y);
      float* gout = grey ? grey->row(y) : nullptr;
      const float dy = static_cast<float>(y) - cy;
      for (int x = 0; x < W; ++x) {
        const float dx = static_cast<float>(x) - cx;
        const float v = std::max(0.0f, 1.0f - vig * (dx * dx + dy * dy));
        const float e = std::max(0.0f, rad[x] * v);
        float g = gain * (linear ? e : std::pow(e, inv_gamma)) + offset;
        if (sigma > 0.0f) {
          const std::uint64_t h =
              hashCombine(key, static_cast<std::uint64_t>(y) * static_cast<std::uint64_t>(W) + x);
          g += sigma * detail::gaussianNoise(h);
        }
        g = std::clamp(g, 0.0f, 255.0f);
        if (gout) gout[x] = g;
        out[x] = static_cast<std::uint8_t>(g + 0.5f);
      }
    }
  }

  struct SphereCone {
    float dir[3] = {0, 0, 1};
    float sin_b = 0, cos_b = 1, beta = 0;
    bool inside = false;
  };

  Camera camera_;
  Size size_;
  Isometry3d T_vehicle_camera_;
  Photometric photometric_;
  int camera_index_ = 0;
  RenderOptions options_;

  // Cached per camera.
  std::vector<float> rays_;  // 3 floats per pixel
  std::vector<std::uint8_t> valid_;
  std::vector<float> pixel_angle_;  // sqrt(|d ray/du| |d ray/dv|) (rad per pixel)
  std::vector<detail::TileCone> cones_;
  int tiles_x_ = 0, tiles_y_ = 0;

  // Per frame (reused).
  const Scene* scene_ = nullptr;
  FrameSpec frame_;
  Isometry3d T_world_camera_ = Isometry3d::Identity();
  std::vector<detail::PreparedBox> boxes_;
  std::vector<detail::ObjectKinematics> kin_;
  std::vector<SphereCone> sphere_;
  detail::PreparedGround ground_;
  std::vector<std::uint32_t> tile_offsets_;
  std::vector<std::uint32_t> tile_items_;
  std::vector<std::int32_t> corner_keys_;
  Image<float> radiance_;
  Image<float> blur_tmp_;
  std::vector<float> kernel_;
  std::vector<Isometry3d> flow_motion_;
  std::vector<char> flow_moving_;
};

/// @brief A rendered stereo frame with its ground truth.
struct StereoFrame {
  FrameSpec spec;
  Image<std::uint8_t> left, right;
  Image<float> left_grey, right_grey;  ///< with RenderOptions::float_output
  GroundTruth gt_left, gt_right;       ///< per RenderOptions::gt_left / gt_right
};

/// @brief Renders a StereoRig<Camera> (any camera model, including rectified virtual rigs of
/// Cylindrical or Pinhole cameras) and computes stereo ground truth.
template <class Camera>
class StereoRenderer {
 public:
  /// @param rig         the stereo rig (cameras, image size, T_left_right, T_vehicle_left)
  /// @param photometric sensor models of the two cameras
  /// @param options     supersampling, seed, threads, ground truth selection
  explicit StereoRenderer(const StereoRig<Camera>& rig, const StereoPhotometric& photometric = {},
                          const RenderOptions& options = {})
      : rig_(rig),
        options_(options),
        left_(rig.left, rig.image_size, rig.T_vehicle_left.template cast<double>(),
              photometric.left, 0, options),
        right_(rig.right, rig.image_size,
               (rig.T_vehicle_left * rig.T_left_right).template cast<double>(), photometric.right,
               1, options) {}

  const StereoRig<Camera>& rig() const { return rig_; }
  CameraRenderer<Camera>& left() { return left_; }
  CameraRenderer<Camera>& right() { return right_; }
  const RenderOptions& options() const { return options_; }

  /// Renders both cameras at `spec` into `out` (images reuse their memory).
  void render(const Scene& scene, const FrameSpec& spec, StereoFrame& out) {
    out.spec = spec;
    const bool f = options_.float_output;
    left_.render(scene, spec, out.left, options_.gt_left ? &out.gt_left : nullptr, options_.gt_left,
                 f ? &out.left_grey : nullptr);
    right_.render(scene, spec, out.right, options_.gt_right ? &out.gt_right : nullptr,
                  options_.gt_right, f ? &out.right_grey : nullptr);
  }

  /// Renders at time t with the ego pose scene.ego.pose(t); the frame index (noise key) is
  /// the given one, or the bit pattern of t when frame_index < 0.
  void render(const Scene& scene, double t, StereoFrame& out, std::int64_t frame_index = -1) {
    FrameSpec spec;
    spec.time = t;
    spec.T_world_vehicle = scene.ego.pose(t);
    if (frame_index >= 0) {
      spec.frame_index = static_cast<std::uint64_t>(frame_index);
    } else {
      std::uint64_t bits;
      std::memcpy(&bits, &t, sizeof bits);
      spec.frame_index = bits;
    }
    render(scene, spec, out);
  }

  /// @brief Left-to-right correspondence ground truth: for each left pixel with a surface
  /// (frame.gt_left needs kGtPoint), the exact projection of its point into the right image
  /// and its status (visible in the right image, occluded, out of view, no surface).
  void correspondence(const Scene& scene, const StereoFrame& frame, Image<Float2>& right_uv,
                      Image<std::uint8_t>& status) {
    const GroundTruth& gt = frame.gt_left;
    require((gt.flags & kGtPoint) && gt.point.size() == rig_.image_size,
            "sim::StereoRenderer::correspondence: the frame needs left ground-truth points");
    right_.prepare(scene, frame.spec);
    const int W = rig_.image_size.width, H = rig_.image_size.height;
    right_uv.resize(W, H);
    status.resize(W, H);
    const Isometry3d T_rl = rig_.T_left_right.template cast<double>().inverse();
    parallelForRange(
        0, H,
        [&](int y0, int y1) {
          constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
          for (int y = y0; y < y1; ++y)
            for (int x = 0; x < W; ++x) {
              const Float3 q = gt.point(x, y);
              if (!std::isfinite(q.x)) {
                right_uv(x, y) = {kNaN, kNaN};
                status(x, y) = kGtNoSurface;
                continue;
              }
              const Eigen::Vector3d pr = T_rl * Eigen::Vector3d(q.x, q.y, q.z);
              Eigen::Vector2d uv;
              const bool in = right_.projectToImage(pr, uv);
              right_uv(x, y) = {static_cast<float>(uv.x()), static_cast<float>(uv.y())};
              if (!in) {
                status(x, y) = kGtOutOfView;
                if (!uv.allFinite()) right_uv(x, y) = {kNaN, kNaN};
              } else {
                status(x, y) = right_.isVisible(pr) ? kGtVisible : kGtOccluded;
              }
            }
        },
        4, options_.threads);
  }

  /// @brief Disparity ground truth d = u_left - u_right of a rectified rig (rotation of
  /// T_left_right identity, translation along x; throws InvalidArgument otherwise). NaN where
  /// the point does not project into the right image or there is no surface; occluded pixels
  /// keep their geometric disparity (see status). For a Cylindrical rig this is Eq. 5's
  /// d = f (atan(X/Z) - atan((X - b)/Z)).
  void disparity(const Scene& scene, const StereoFrame& frame, Image<float>& disparity,
                 Image<std::uint8_t>& status) {
    const Isometry3d T = rig_.T_left_right.template cast<double>();
    const double b = T.translation().norm();
    require((T.linear() - Eigen::Matrix3d::Identity()).norm() < 1e-9 &&
                std::abs(T.translation().y()) < 1e-9 * b &&
                std::abs(T.translation().z()) < 1e-9 * b,
            "sim::StereoRenderer::disparity: the rig is not rectified (T_left_right must be a "
            "translation along x)");
    correspondence(scene, frame, uv_, status);
    const int W = rig_.image_size.width, H = rig_.image_size.height;
    disparity.resize(W, H);
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x) {
        const std::uint8_t s = status(x, y);
        disparity(x, y) = (s == kGtVisible || s == kGtOccluded)
                              ? static_cast<float>(x) - uv_(x, y).x
                              : std::numeric_limits<float>::quiet_NaN();
      }
  }

  /// Optical flow ground truth of the left camera from frame f0 to frame f1 (f0.gt_left needs
  /// kGtPoint | kGtObjectId).
  void flow(const Scene& scene, const StereoFrame& f0, const StereoFrame& f1,
            FlowGroundTruth& out) {
    left_.flow(scene, f0.spec, f0.gt_left, f1.spec, out);
  }

  /// Chessboard corners in the left and right images at `spec`.
  void chessboardCorners(const Scene& scene, const FrameSpec& spec,
                         std::vector<CornerObservation>& left_corners,
                         std::vector<CornerObservation>& right_corners) {
    left_corners = left_.chessboardCorners(scene, spec);
    right_corners = right_.chessboardCorners(scene, spec);
  }

 private:
  StereoRig<Camera> rig_;
  RenderOptions options_;
  CameraRenderer<Camera> left_;
  CameraRenderer<Camera> right_;
  Image<Float2> uv_;
};

}  // namespace f6d::sim
