#pragma once
/// @file
/// @brief Stereo rectification of a StereoRig with any camera model into a cylindrical
/// (paper Section 4, Eq. 3) or planar pinhole image pair whose rows are epipolar lines:
/// RectificationMap<Camera, Virtual> builds the common orientation, the virtual camera and
/// one fixed-point RemapTable per camera once, and remaps frames with f6d::remap().
///
/// Common orientation (docs/rectification.md). Both rectified cameras keep their physical
/// centres and share one rotation; with c the right camera centre in the left frame
/// (T_left_right.translation()):
///   x = c / |c|                                   (rows parallel to the baseline)
///   kMeanOpticalAxis: z0 = normalise(z_left + z_right), y = normalise(z0 x x), z = x x y
///     (z is the mean optical axis made orthogonal to the baseline; the sim helper
///     sim::rectifyingRotation uses the same convention);
///   kVehicleLevel:    d = the vehicle's down direction in the left frame (from
///     T_vehicle_left), y = normalise(d - (d . x) x), z = x x y (the rectified image keeps the
///     vehicle's vertical: for a level baseline, image columns are vertical in the world and z
///     is horizontal, so the horizon of a flat road is the row v = cv).
/// The rows of R_rect_left are (x, y, z) in left-camera coordinates: p_rect = R_rect_left p_left,
/// R_rect_right = R_rect_left R_left_right, and the right rectified centre is (b, 0, 0) in
/// the left rectified frame (b = |c|). Unlike Bouguet's method the rotation is not split into
/// two half rotations: one frame is computed and each camera is rotated into it, which gives
/// the same rectified images up to the choice of z (here: the mean axis, which is Bouguet's
/// choice as well to first order).
///
/// Virtual cameras (compile time, `Virtual`): f6d::Cylindrical<S> (u = fu atan(X/Z) + cu,
/// v = fv Y/Z + cv, paper Eq. 3; columns are azimuths so 150 degrees fit in 1628 columns) or
/// f6d::Pinhole<S> (planar). Both left and right use the same intrinsics; rows are epipolar
/// because Y/Z is the same in both rectified frames. The intrinsics come from the field of
/// view (RectificationOptions; Cylindrical::fromFieldOfView for the cylinder, fu = (w/2) /
/// tan(hfov/2) for the plane).
///
/// Tables. For every rectified pixel its ray is rotated into the source camera and projected
/// (Camera::project); the source position is stored with 1/128 pixel resolution
/// (RemapTable). A pixel is invalid (remap writes the fill value, validMask() is 0) when the
/// ray is outside the camera's domain (project() returns false), when the bilinear footprint
/// leaves the source image, or, on the boundary band of the valid region (valid pixels next
/// to invalid ones, repeatedly), when the projected point or a footprint pixel is not a valid
/// pixel of the lens (Camera::isValidPixel), e.g. outside a fisheye's image circle. Inside
/// that band the domain test suffices (a projected ray inside the domain is a valid pixel).
///
/// Threading: construction builds both tables with f6d::parallelForRange (identical result
/// for any thread count); afterwards the object is immutable and all const methods may be
/// called concurrently (setIsa() excepted). remap() splits rows over f6d::numThreads() threads
/// and does not allocate; its kernel is the map's instruction set isa() (f6d::bestIsa() unless
/// given to the constructor or setIsa()), and the output is the same for every one.

#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "f6d/camera/concept.hpp"
#include "f6d/camera/cylindrical.hpp"
#include "f6d/camera/pinhole.hpp"
#include "f6d/camera/rectified_stereo.hpp"
#include "f6d/camera/stereo_rig.hpp"
#include "f6d/core/error.hpp"
#include "f6d/core/parallel.hpp"
#include "f6d/image/image.hpp"
#include "f6d/rectify/detail/virtual_camera.hpp"
#include "f6d/rectify/remap.hpp"

namespace f6d {

/// Which camera of the pair.
enum class StereoSide : int { kLeft = 0, kRight = 1 };

/// How the common rectified orientation chooses its y and z axes (x is always the baseline).
enum class RectifiedOrientation {
  kMeanOpticalAxis,  ///< z: the mean optical axis made orthogonal to the baseline (default)
  kVehicleLevel,     ///< y: the vehicle's down direction (rig.T_vehicle_left) orthogonal to x
};

/// Size and field of view of the rectified images.
struct RectificationOptions {
  Size size{1628, 400};     ///< rectified image size (pixels), both cameras
  double hfov_deg = 150.0;  ///< horizontal field of view (degrees), in (0, 180)
  double vfov_deg = 25.0;   ///< vertical field of view on the centre column (degrees), (0, 180)
  RectifiedOrientation orientation = RectifiedOrientation::kMeanOpticalAxis;

  /// Throws InvalidArgument naming the bad field. `planar` selects the message for the
  /// pinhole virtual camera (which cannot reach 180 degrees).
  void validate(bool planar) const {
    require(size.width > 0 && size.height > 0,
            "RectificationOptions: the rectified size must be positive, got ", size.width, "x",
            size.height);
    require(size.width <= 32767 && size.height <= 32767,
            "RectificationOptions: the rectified size must be at most 32767x32767, got ",
            size.width, "x", size.height);
    const char* kind = planar ? "planar (pinhole)" : "cylindrical";
    const char* why = planar ? "; a plane cannot cover 180 degrees, use cylindrical rectification"
                             : " (Eq. 3 maps azimuths in (-90, 90) degrees)";
    require(std::isfinite(hfov_deg) && hfov_deg > 0.0 && hfov_deg < 180.0,
            "RectificationOptions: hfov_deg of ", kind, " rectification must be in (0, 180)", why,
            ", got ", hfov_deg);
    require(std::isfinite(vfov_deg) && vfov_deg > 0.0 && vfov_deg < 180.0,
            "RectificationOptions: vfov_deg of ", kind, " rectification must be in (0, 180), got ",
            vfov_deg);
  }
};

/// @brief The common rectified orientation R_rect_left (p_rect = R_rect_left p_left) of a rig
/// (see the file comment for the construction).
/// @param T_left_right   right camera to left camera (its translation is the baseline vector)
/// @param T_vehicle_left left camera to vehicle (used by kVehicleLevel only)
/// Throws InvalidArgument for a zero baseline, a baseline parallel to the mean optical axis
/// (kMeanOpticalAxis) or to the vehicle's vertical (kVehicleLevel), or, for kVehicleLevel, a
/// right camera on the left of the left camera (z would point backwards).
template <typename Scalar>
Eigen::Matrix3d rectifiedOrientation(
    const Eigen::Transform<Scalar, 3, Eigen::Isometry>& T_left_right,
    const Eigen::Transform<Scalar, 3, Eigen::Isometry>& T_vehicle_left,
    RectifiedOrientation orientation = RectifiedOrientation::kMeanOpticalAxis) {
  using Eigen::Vector3d;
  const Eigen::Isometry3d T_lr = T_left_right.template cast<double>();
  const Vector3d c = T_lr.translation();
  require(c.allFinite() && T_lr.linear().allFinite() && c.norm() > 0.0,
          "rectifiedOrientation: the baseline (T_left_right translation) must be finite and "
          "non-zero, got (",
          c.x(), ", ", c.y(), ", ", c.z(), ")");
  const Vector3d x = c.normalized();
  const Vector3d z_mean = (Vector3d::UnitZ() + T_lr.linear() * Vector3d::UnitZ()).normalized();
  Vector3d y;
  if (orientation == RectifiedOrientation::kVehicleLevel) {
    const Eigen::Matrix3d R_vl = T_vehicle_left.linear().template cast<double>();
    require(R_vl.allFinite(), "rectifiedOrientation: T_vehicle_left must be finite");
    const Vector3d down = R_vl.transpose() * Vector3d(0.0, -1.0, 0.0);
    const Vector3d yo = down - down.dot(x) * x;
    require(yo.norm() > 1e-6,
            "rectifiedOrientation: kVehicleLevel needs a baseline that is not vertical in the "
            "vehicle frame");
    y = yo.normalized();
    require(x.cross(y).dot(z_mean) > 0.0,
            "rectifiedOrientation: kVehicleLevel: the right camera must be to the right of the "
            "left camera (the rectified z axis would point backwards)");
  } else {
    const Vector3d yo = z_mean.cross(x);
    require(yo.norm() > 1e-6,
            "rectifiedOrientation: the baseline is parallel to the mean optical axis; rows "
            "parallel to it are undefined");
    y = yo.normalized();
  }
  const Vector3d z = x.cross(y);
  Eigen::Matrix3d R;
  R.row(0) = x.transpose();
  R.row(1) = y.transpose();
  R.row(2) = z.transpose();
  return R;
}

/// @brief Rectification of a StereoRig<Camera> into a Virtual (Cylindrical or Pinhole) pair:
/// orientation, virtual camera, stereo geometry and the two remap tables.
///
/// @code
///   f6d::RectificationMap<f6d::Equidistant<double>> rect(rig);        // cylindrical, 1628x400
///   f6d::Image<uint8_t> l(rect.size()), r(rect.size());
///   rect.remap(left_fisheye, right_fisheye, l, r);                     // per frame
///   auto mask = rect.validMask(f6d::StereoSide::kLeft);                // 255 = valid
///   f6d::CylindricalStereo<double> geo = rect.geometry();              // Eq. 5 triangulation
/// @endcode
template <class Camera, class Virtual = Cylindrical<double>>
class RectificationMap {
  static_assert(checkCameraModel<Camera>());
  using Traits = detail::VirtualCameraTraits<Virtual>;

 public:
  using VirtualCamera = Virtual;
  using VScalar = typename Virtual::Scalar;
  /// CylindricalStereo<VScalar> or PinholeStereo<VScalar>.
  using Geometry = typename Traits::template Geometry<VScalar>;
  static constexpr bool kCylindrical = Traits::kCylindrical;

  /// @brief Builds orientation, virtual camera and both tables (the expensive part, once per
  /// rig). Throws InvalidArgument for bad options (see RectificationOptions::validate), a rig
  /// with a zero baseline or an image smaller than 2x2 or larger than 32767x32767.
  explicit RectificationMap(const StereoRig<Camera>& rig, const RectificationOptions& options = {})
      : RectificationMap(rig, options, bestIsa()) {}
  /// As above, with the instruction set of remap() (throws InvalidArgument when this build or
  /// CPU cannot run it).
  RectificationMap(const StereoRig<Camera>& rig, const RectificationOptions& options, Isa isa)
      : rig_(rig), options_(options) {
    setIsa(isa);
    const auto t0 = std::chrono::steady_clock::now();
    options.validate(!kCylindrical);
    const Size src = rig.image_size;
    require(src.width >= 2 && src.height >= 2 && src.width <= RemapTable::kMaxSourceSide &&
                src.height <= RemapTable::kMaxSourceSide,
            "RectificationMap: the rig's image size must be between 2x2 and 32767x32767, got ",
            src.width, "x", src.height);
    R_rect_left_ = rectifiedOrientation(rig.T_left_right, rig.T_vehicle_left, options.orientation);
    R_rect_right_ = R_rect_left_ * rig.T_left_right.linear().template cast<double>();
    baseline_ = rig.T_left_right.translation().template cast<double>().norm();
    constexpr double kDeg = 3.14159265358979323846 / 180.0;
    vcam_ = Traits::fromFieldOfView(options.size.width, options.size.height,
                                    options.hfov_deg * kDeg, options.vfov_deg * kDeg);
    vparams_ = vcam_.params().template cast<double>();
    T_vehicle_rect_ = rig.T_vehicle_left.template cast<double>();
    T_vehicle_rect_.linear() = T_vehicle_rect_.linear() * R_rect_left_.transpose();
    buildTable(StereoSide::kLeft);
    buildTable(StereoSide::kRight);
    build_ms_ =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  }

  /// The rig the tables were built for.
  const StereoRig<Camera>& rig() const noexcept { return rig_; }
  const RectificationOptions& options() const noexcept { return options_; }
  /// Rectified image size (both cameras).
  Size size() const noexcept { return options_.size; }
  /// Source (fisheye) image size, the rig's image_size.
  Size sourceSize() const noexcept { return rig_.image_size; }

  /// The virtual camera of both rectified images.
  const Virtual& camera() const noexcept { return vcam_; }
  /// The rectified pair's geometry (measure, triangulate, maxDisparity per column): the
  /// virtual intrinsics with the baseline; points in the left rectified frame.
  Geometry geometry() const {
    return Geometry(VScalar(vparams_[0]), VScalar(vparams_[1]), VScalar(vparams_[2]),
                    VScalar(vparams_[3]), VScalar(baseline_));
  }
  /// p_rect = R_rect_left p_left.
  const Eigen::Matrix3d& R_rect_left() const noexcept { return R_rect_left_; }
  /// p_rect_right = R_rect_right p_right (the right rectified frame is the left one shifted by
  /// the baseline along x).
  const Eigen::Matrix3d& R_rect_right() const noexcept { return R_rect_right_; }
  const Eigen::Matrix3d& rotation(StereoSide s) const noexcept {
    return s == StereoSide::kLeft ? R_rect_left_ : R_rect_right_;
  }
  /// Distance between the camera centres (m): the right rectified centre is (b, 0, 0).
  double baseline() const noexcept { return baseline_; }
  /// Left rectified frame to vehicle frame: T_vehicle_left with the rotation R_rect_left^T.
  const Eigen::Isometry3d& T_vehicle_rect() const noexcept { return T_vehicle_rect_; }

  const RemapTable& table(StereoSide s) const noexcept { return tables_[index(s)]; }

  /// The instruction set of remap() (both tables).
  Isa isa() const noexcept { return tables_[0].isa(); }
  /// Sets the instruction set of remap(); throws InvalidArgument when this build or CPU cannot
  /// run it. Not to be called while another thread remaps with this map.
  void setIsa(Isa isa) {
    checkedIsa(isa, "RectificationMap::setIsa");
    for (RemapTable& t : tables_) t.setIsa(isa);
  }
  /// 255 where the rectified pixel has a source, 0 where remap writes the fill value.
  ImageView<const std::uint8_t> validMask(StereoSide s) const noexcept {
    return tables_[index(s)].validMask();
  }
  /// Wall time of the constructor (both tables), milliseconds.
  double buildMilliseconds() const noexcept { return build_ms_; }

  /// @brief The exact source position of rectified pixel position uv (what the table
  /// quantises). False when the ray is outside the camera's domain (no bounds check).
  bool sourcePoint(StereoSide s, const Eigen::Vector2d& uv, Eigen::Vector2d& uv_src) const {
    double a, c;
    Traits::column(uv.x(), vparams_[0], vparams_[2], a, c);
    const double b = (uv.y() - vparams_[3]) / vparams_[1];
    return projectRay(s, Eigen::Vector3d(a, b * c, c), uv_src);
  }
  /// @brief The rectified position of source pixel uv_src (unproject, rotate, project with the
  /// virtual camera). False (uv finite) when the pixel does not unproject or the ray is behind
  /// the virtual camera.
  bool rectifiedPoint(StereoSide s, const Eigen::Vector2d& uv_src, Eigen::Vector2d& uv) const {
    typename Camera::Vec3 ray;
    if (!cam(s).unproject(uv_src.template cast<CScalar>(), ray)) {
      uv.setZero();
      return false;
    }
    const Eigen::Vector3d r = rotation(s) * ray.template cast<double>();
    return vcamd().project(r, uv);
  }

  /// @brief Floating-point source maps of one camera (the exact map the table quantises), as
  /// cv::remap takes them; -1 where the table is invalid. Resizes map_x, map_y to size().
  void sourceMaps(StereoSide s, Image<float>& map_x, Image<float>& map_y) const {
    map_x.resize(size());
    map_y.resize(size());
    const RemapTable& t = table(s);
    parallelForRange(
        0, size().height,
        [&](int y0, int y1) {
          for (int y = y0; y < y1; ++y) {
            for (int x = 0; x < size().width; ++x) {
              Eigen::Vector2d uv;
              const bool ok = t.valid(x, y) && sourcePoint(s, Eigen::Vector2d(x, y), uv);
              map_x(x, y) = ok ? float(uv.x()) : -1.0f;
              map_y(x, y) = ok ? float(uv.y()) : -1.0f;
            }
          }
        },
        8);
  }

  /// @brief Rectifies one image with the kernel of `isa`. Throws InvalidArgument when src is
  /// not the rig's image size, dst not size() or `isa` is not usable here. `fill` is written
  /// where validMask(s) is 0.
  void remap(StereoSide s, ImageView<const std::uint8_t> src, ImageView<std::uint8_t> dst,
             std::uint8_t fill, Isa isa) const {
    checkImages(s, src, dst);
    f6d::remap(table(s), src, dst, fill, isa);
  }
  /// Rectifies one image with the map's instruction set (isa()).
  void remap(StereoSide s, ImageView<const std::uint8_t> src, ImageView<std::uint8_t> dst,
             std::uint8_t fill = 0) const {
    remap(s, src, dst, fill, isa());
  }
  /// @brief Rectifies a pair in one parallel pass (both images' rows share the threads) with
  /// the kernel of `isa`.
  void remap(ImageView<const std::uint8_t> left, ImageView<const std::uint8_t> right,
             ImageView<std::uint8_t> left_out, ImageView<std::uint8_t> right_out, std::uint8_t fill,
             Isa isa) const {
    checkImages(StereoSide::kLeft, left, left_out);
    checkImages(StereoSide::kRight, right, right_out);
    const auto jl = detail::remap::prepare(tables_[0], left, left_out, fill, isa);
    const auto jr = detail::remap::prepare(tables_[1], right, right_out, fill, isa);
    require(!detail::remap::overlaps(left_out, right_out) &&
                !detail::remap::overlaps(right, left_out) &&
                !detail::remap::overlaps(left, right_out),
            "RectificationMap::remap: an output image overlaps another image of the pair");
    const int h = size().height;
    detail::remap::forRowBlocks(2 * h, size().width, [&](int y0, int y1) {
      jl.rows(y0, std::min(y1, h));
      jr.rows(std::max(y0, h) - h, y1 - h);
    });
  }
  /// Rectifies a pair with the map's instruction set (isa()).
  void remap(ImageView<const std::uint8_t> left, ImageView<const std::uint8_t> right,
             ImageView<std::uint8_t> left_out, ImageView<std::uint8_t> right_out,
             std::uint8_t fill = 0) const {
    remap(left, right, left_out, right_out, fill, isa());
  }

 private:
  using CScalar = typename Camera::Scalar;
  static int index(StereoSide s) noexcept { return s == StereoSide::kLeft ? 0 : 1; }
  const Camera& cam(StereoSide s) const noexcept {
    return s == StereoSide::kLeft ? rig_.left : rig_.right;
  }
  auto vcamd() const { return vcam_.template cast<double>(); }

  void checkImages(StereoSide s, ImageView<const std::uint8_t> src,
                   ImageView<std::uint8_t> dst) const {
    const char* name = s == StereoSide::kLeft ? "left" : "right";
    require(src.size() == rig_.image_size, "RectificationMap::remap: the ", name,
            " source image is ", src.width(), "x", src.height(), " but the rig's imager is ",
            rig_.image_size.width, "x", rig_.image_size.height);
    require(dst.size() == size(), "RectificationMap::remap: the ", name, " output image is ",
            dst.width(), "x", dst.height(), " but the rectified size is ", size().width, "x",
            size().height);
  }

  /// Projects a rectified-frame ray direction (any positive scale) into camera s.
  bool projectRay(StereoSide s, const Eigen::Vector3d& ray_rect, Eigen::Vector2d& uv) const {
    const Eigen::Vector3d p = rotation(s).transpose() * ray_rect.normalized();
    typename Camera::Vec2 uvc;
    const bool ok = cam(s).project(p.template cast<CScalar>(), uvc);
    uv = uvc.template cast<double>();
    return ok && uv.allFinite();
  }

  void buildTable(StereoSide s) {
    const int W = size().width, H = size().height;
    RemapTable& t = tables_[index(s)];
    t.reset(size(), rig_.image_size, /*mark_invalid=*/false);  // every entry is written below
    std::vector<double> ca(static_cast<std::size_t>(W)), cc(static_cast<std::size_t>(W));
    for (int x = 0; x < W; ++x)
      Traits::column(double(x), vparams_[0], vparams_[2], ca[std::size_t(x)], cc[std::size_t(x)]);
    const Eigen::Matrix3d R_cam_rect = rotation(s).transpose();
    parallelForRange(
        0, H,
        [&](int y0, int y1) {
          // Local copies and row buffers: the projection loop then stores only to its own
          // arrays, so the compiler keeps the camera and the rotation in registers (stores to
          // the uint8_t mask could alias them); the table is written in a second loop.
          const Camera camera = cam(s);
          const Eigen::Matrix3d R = R_cam_rect;
          std::vector<double> su(static_cast<std::size_t>(W)), sv(static_cast<std::size_t>(W));
          std::vector<std::uint8_t> ok(static_cast<std::size_t>(W));
          for (int y = y0; y < y1; ++y) {
            const double b = (double(y) - vparams_[3]) / vparams_[1];
            for (int x = 0; x < W; ++x) {
              const std::size_t i = static_cast<std::size_t>(x);
              const double a = ca[i], c = cc[i];
              const Eigen::Vector3d p = R * Eigen::Vector3d(a, b * c, c).normalized();
              typename Camera::Vec2 uv;
              ok[i] = camera.project(p.template cast<CScalar>(), uv) ? 1 : 0;
              su[i] = double(uv[0]);
              sv[i] = double(uv[1]);
            }
            for (int x = 0; x < W; ++x) {
              const std::size_t i = static_cast<std::size_t>(x);
              if (ok[i])
                t.set(x, y, su[i], sv[i]);
              else
                t.setInvalid(x, y);
            }
          }
        },
        8);
    refineBoundary(s, t);
  }

  /// The boundary band of the valid region: valid pixels with an invalid 8-neighbour are
  /// checked with isValidPixel at the projected point and the four footprint pixels; pixels
  /// that fail are invalidated and expose their neighbours to the same check. Serial (the
  /// band is one-dimensional), so the result does not depend on the thread count.
  void refineBoundary(StereoSide s, RemapTable& t) const {
    const int W = size().width, H = size().height;
    std::vector<std::uint8_t> checked;
    std::vector<int> work;
    const auto pushValidNeighbours = [&](int x, int y) {
      if (checked.empty()) checked.assign(static_cast<std::size_t>(W) * std::size_t(H), 0);
      for (int yy = std::max(0, y - 1); yy <= std::min(H - 1, y + 1); ++yy)
        for (int xx = std::max(0, x - 1); xx <= std::min(W - 1, x + 1); ++xx) {
          const std::size_t i = static_cast<std::size_t>(yy) * std::size_t(W) + std::size_t(xx);
          if (t.valid(xx, yy) && !checked[i]) {
            checked[i] = 1;
            work.push_back(yy * W + xx);
          }
        }
    };
    // Seed: the valid 8-neighbours of every invalid pixel (one pass over the mask).
    for (int y = 0; y < H; ++y) {
      const std::uint8_t* row = t.validMask().row(y);
      for (int x = 0; x < W; ++x)
        if (!row[x]) pushValidNeighbours(x, y);
    }
    const Camera& camera = cam(s);
    const auto validPixel = [&](double u, double v) {
      return camera.isValidPixel(typename Camera::Vec2(CScalar(u), CScalar(v)));
    };
    while (!work.empty()) {
      const int i = work.back();
      work.pop_back();
      const int x = i % W, y = i / W;
      Eigen::Vector2d uv;
      bool ok = sourcePoint(s, Eigen::Vector2d(x, y), uv) && validPixel(uv.x(), uv.y());
      if (ok) {
        const std::uint32_t c = t.coordinates()(x, y);
        const double x0 = double(c & 0xffffu), y0 = double(c >> 16);
        ok = validPixel(x0, y0) && validPixel(x0 + 1, y0) && validPixel(x0, y0 + 1) &&
             validPixel(x0 + 1, y0 + 1);
      }
      if (ok) continue;
      t.setInvalid(x, y);
      pushValidNeighbours(x, y);
    }
  }

  StereoRig<Camera> rig_;
  RectificationOptions options_;
  Eigen::Matrix3d R_rect_left_, R_rect_right_;
  double baseline_ = 0.0;
  Virtual vcam_;
  Eigen::Vector4d vparams_;
  Eigen::Isometry3d T_vehicle_rect_;
  std::array<RemapTable, 2> tables_;
  double build_ms_ = 0.0;
};

}  // namespace f6d
