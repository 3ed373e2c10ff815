#pragma once
/// @file
/// @brief Disparity images (fixed point, explicit invalid marker) and disparity search ranges
/// (per column, as cylindrical rectification needs them: paper Section 5.1).
///
/// Conventions
/// - Disparity d = x_left - x_right (pixels) of the left (reference) image; a left pixel x
///   matches right pixel x - d. Row y is the same in both images (rectified pair).
/// - DisparityImage stores d in 1/16 pixel as int16 (kDisparityScale = 16, like OpenCV's
///   StereoSGBM output); the value kInvalidDisparity (INT16_MIN) marks a pixel without a
///   disparity (unmatched, occluded, rejected by a check). Representable disparities are
///   [-2047, 2047].
/// - A DisparityRange gives every column x its own half-open search interval [dmin(x), dmax(x)).
///   Matchers additionally clip it to the disparities whose right pixel lies inside the image
///   (0 <= x - d < width).
///
/// Threading: plain values; distinct objects may be used from distinct threads, a const
/// object from any number of threads.

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <utility>
#include <vector>

#include "f6d/core/error.hpp"
#include "f6d/image/image.hpp"

namespace f6d::stereo {

/// Fractional bits of DisparityImage values.
inline constexpr int kDisparityFracBits = 4;
/// Stored value per pixel of disparity (1 pixel = 16 units).
inline constexpr int kDisparityScale = 1 << kDisparityFracBits;
/// The marker of a pixel without disparity.
inline constexpr std::int16_t kInvalidDisparity = std::numeric_limits<std::int16_t>::min();
/// Smallest and largest disparity (pixels) a DisparityRange may contain.
inline constexpr int kMinDisparityLimit = -2047;
inline constexpr int kMaxDisparityLimit = 2047;
/// Largest number of disparities of one range (max over columns of dmax - dmin, and of the
/// whole range's max - min).
inline constexpr int kMaxDisparityCount = 1024;

/// @brief A disparity map: int16 values in 1/16 pixel, kInvalidDisparity where unknown.
class DisparityImage {
 public:
  DisparityImage() = default;
  DisparityImage(int width, int height) { resize(width, height); }

  /// Changes the size (keeps the allocation when it fits); contents undefined after a change.
  void resize(int width, int height) { data_.resize(width, height); }
  void resize(Size s) { data_.resize(s); }
  /// Sets every pixel to kInvalidDisparity.
  void setInvalid() { data_.fill(kInvalidDisparity); }

  int width() const noexcept { return data_.width(); }
  int height() const noexcept { return data_.height(); }
  Size size() const noexcept { return data_.size(); }
  bool empty() const noexcept { return data_.empty(); }

  /// Raw values (1/16 pixel or kInvalidDisparity).
  ImageView<std::int16_t> view() noexcept { return data_.view(); }
  ImageView<const std::int16_t> view() const noexcept { return data_.view(); }
  std::int16_t* row(int y) noexcept { return data_.row(y); }
  const std::int16_t* row(int y) const noexcept { return data_.row(y); }
  std::int16_t& raw(int x, int y) noexcept { return data_(x, y); }
  std::int16_t raw(int x, int y) const noexcept { return data_(x, y); }

  /// True when pixel (x, y) has a disparity.
  bool valid(int x, int y) const noexcept { return data_(x, y) != kInvalidDisparity; }
  /// Disparity of (x, y) in pixels. Precondition: valid(x, y).
  float at(int x, int y) const noexcept { return float(data_(x, y)) / float(kDisparityScale); }

  /// Number of pixels with a disparity.
  std::size_t countValid() const noexcept {
    std::size_t n = 0;
    for (int y = 0; y < height(); ++y) {
      const std::int16_t* r = row(y);
      for (int x = 0; x < width(); ++x) n += r[x] != kInvalidDisparity;
    }
    return n;
  }

  /// @brief Writes the disparities in pixels into `out` (resized); invalid pixels become
  /// `invalid_value` (default +infinity, the Middlebury PFM convention for "unknown").
  void toFloat(Image<float>& out,
               float invalid_value = std::numeric_limits<float>::infinity()) const {
    out.resize(width(), height());
    for (int y = 0; y < height(); ++y) {
      const std::int16_t* s = row(y);
      float* d = out.row(y);
      for (int x = 0; x < width(); ++x)
        d[x] = s[x] == kInvalidDisparity ? invalid_value : float(s[x]) / float(kDisparityScale);
    }
  }

  /// @brief Sets the map from disparities in pixels: non-finite values, and values outside
  /// [kMinDisparityLimit, kMaxDisparityLimit], become invalid; others are rounded to 1/16 px.
  void fromFloat(ImageView<const float> in) {
    resize(in.width(), in.height());
    for (int y = 0; y < height(); ++y) {
      const float* s = in.row(y);
      std::int16_t* d = row(y);
      for (int x = 0; x < width(); ++x) {
        const float v = s[x];
        d[x] =
            (std::isfinite(v) && v >= float(kMinDisparityLimit) && v <= float(kMaxDisparityLimit))
                ? static_cast<std::int16_t>(std::lround(double(v) * kDisparityScale))
                : kInvalidDisparity;
      }
    }
  }

 private:
  Image<std::int16_t> data_;
};

/// @brief True when pixel (x, y) of `disp` holds a disparity that no match measured (region
/// voting or hole filling gave it one): it is valid and its confidence (0..255, as
/// SemiGlobalMatcher::confidence() gives it) is 0. Such pixels serve pictures and
/// Middlebury-style scores; the triangulation leaves them out unless told otherwise.
inline bool isFilled(const DisparityImage& disp, ImageView<const std::uint8_t> confidence, int x,
                     int y) {
  return disp.valid(x, y) && confidence(x, y) == 0;
}

/// @brief The disparity search interval of every column: [dmin(x), dmax(x)).
class DisparityRange {
 public:
  DisparityRange() = default;

  /// The same interval [dmin, dmax) for each of `width` columns.
  /// Throws InvalidArgument when width <= 0, dmax <= dmin, the count exceeds
  /// kMaxDisparityCount or a bound leaves [kMinDisparityLimit, kMaxDisparityLimit + 1].
  static DisparityRange uniform(int width, int dmin, int dmax) {
    require(width > 0, "DisparityRange: width must be positive, got ", width);
    return perColumn(std::vector<int>(std::size_t(width), dmin),
                     std::vector<int>(std::size_t(width), dmax));
  }

  /// Interval [dmin[x], dmax[x]) per column (same validation as uniform(), per column and for
  /// the union of all columns).
  static DisparityRange perColumn(std::vector<int> dmin, std::vector<int> dmax) {
    require(!dmin.empty(), "DisparityRange: no columns");
    require(dmin.size() == dmax.size(), "DisparityRange: ", dmin.size(), " dmin values but ",
            dmax.size(), " dmax values");
    DisparityRange r;
    r.min_ = std::numeric_limits<int>::max();
    r.max_ = std::numeric_limits<int>::min();
    for (std::size_t x = 0; x < dmin.size(); ++x) {
      require(dmax[x] > dmin[x], "DisparityRange: column ", x, ": dmax (", dmax[x],
              ") must be greater than dmin (", dmin[x], ")");
      require(dmin[x] >= kMinDisparityLimit && dmax[x] <= kMaxDisparityLimit + 1,
              "DisparityRange: column ", x, ": [", dmin[x], ", ", dmax[x], ") leaves the limits [",
              kMinDisparityLimit, ", ", kMaxDisparityLimit + 1, ")");
      r.min_ = std::min(r.min_, dmin[x]);
      r.max_ = std::max(r.max_, dmax[x]);
    }
    require(r.max_ - r.min_ <= kMaxDisparityCount, "DisparityRange: too many disparities (",
            r.max_ - r.min_, " in [", r.min_, ", ", r.max_, "), at most ", kMaxDisparityCount, ")");
    r.dmin_ = std::move(dmin);
    r.dmax_ = std::move(dmax);
    return r;
  }

  int width() const noexcept { return int(dmin_.size()); }
  bool empty() const noexcept { return dmin_.empty(); }
  int dmin(int x) const noexcept { return dmin_[std::size_t(x)]; }
  int dmax(int x) const noexcept { return dmax_[std::size_t(x)]; }
  /// Smallest dmin over the columns.
  int minDisparity() const noexcept { return min_; }
  /// Largest dmax over the columns (exclusive bound).
  int maxDisparity() const noexcept { return max_; }
  /// maxDisparity() - minDisparity().
  int count() const noexcept { return max_ - min_; }
  /// Sum over the columns of dmax - dmin.
  long long totalCount() const noexcept {
    long long n = 0;
    for (std::size_t x = 0; x < dmin_.size(); ++x) n += dmax_[x] - dmin_[x];
    return n;
  }
  const std::vector<int>& dmins() const noexcept { return dmin_; }
  const std::vector<int>& dmaxs() const noexcept { return dmax_; }

  friend bool operator==(const DisparityRange& a, const DisparityRange& b) {
    return a.dmin_ == b.dmin_ && a.dmax_ == b.dmax_;
  }
  friend bool operator!=(const DisparityRange& a, const DisparityRange& b) { return !(a == b); }

 private:
  std::vector<int> dmin_, dmax_;
  int min_ = 0, max_ = 0;
};

/// @brief Per-column range of a rectified rig from a minimum distance: column x searches
/// [dmin, ceil(maxDisparity(x, min_range)) + margin + 1), capped at `cap` (exclusive, when > 0).
///
/// `Geometry` is any type with `maxDisparity(u, min_range)`, e.g. f6d::CylindricalStereo (paper
/// Eq. 5: d = fu (a - atan((R sin a - b) / (R cos a))) at azimuth a = (u - cu)/fu, which
/// shrinks towards the image edges, Section 5.1) or f6d::PinholeStereo (d = fu b sqrt(1 +
/// ((u - cu)/fu)^2) / R, which grows towards the edges).
/// @param geometry  rectified stereo geometry
/// @param width     image width (columns)
/// @param min_range smallest distance (m) of a point that must be found, > 0
/// @param dmin      smallest disparity searched in every column
/// @param margin    extra disparities above the geometric maximum (sub-pixel refinement needs
///                  one on each side of the true value), >= 0
/// @param cap       if > 0, no column searches beyond cap (exclusive)
template <class Geometry>
DisparityRange rangeFromMinDistance(const Geometry& geometry, int width, double min_range,
                                    int dmin = 0, int margin = 1, int cap = 0) {
  require(width > 0, "rangeFromMinDistance: width must be positive, got ", width);
  require(std::isfinite(min_range) && min_range > 0,
          "rangeFromMinDistance: min_range must be positive and finite, got ", min_range);
  require(margin >= 0, "rangeFromMinDistance: margin must be >= 0, got ", margin);
  std::vector<int> lo(static_cast<std::size_t>(width), dmin);
  std::vector<int> hi(static_cast<std::size_t>(width), 0);
  for (int x = 0; x < width; ++x) {
    const double d = double(
        geometry.maxDisparity(typename Geometry::Scalar(x), typename Geometry::Scalar(min_range)));
    require(std::isfinite(d), "rangeFromMinDistance: non-finite disparity at column ", x);
    long long top = static_cast<long long>(std::ceil(d)) + margin + 1;
    if (cap > 0) top = std::min<long long>(top, cap);
    top = std::min<long long>(top, kMaxDisparityLimit + 1);
    hi[std::size_t(x)] = std::max<int>(int(top), dmin + 1);
  }
  return DisparityRange::perColumn(std::move(lo), std::move(hi));
}

}  // namespace f6d::stereo
