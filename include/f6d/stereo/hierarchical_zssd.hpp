#pragma once
/// @file
/// @brief Hierarchical (coarse-to-fine) ZSSD correlation: the paper's local stereo method
/// (Section 5.1, "a hierarchical correlation scheme as described in [4] with a mean-free sum of
/// squared differences"), dense for a whole rectified pair and sparse for a list of points (the
/// 6D Vision pipeline asks the disparity of every tracked feature, Section 6.1).
///
/// Algorithm (levels L, window W = 2H + 1, search radius r; cost C = N * ZSSD of
/// cost/zssd.hpp, exact integers):
/// 1. Gaussian pyramids of both images (f6d::pyrDown, 5x5 binomial); level l has the
///    disparities d / 2^l. The per-column range [dmin(x), dmax(x)) of level 0 (a
///    DisparityRange, e.g. from the rectification, paper Section 5.1) is carried to level l + 1
///    as [floor(min / 2), ceil(max / 2)] over the columns 2c - 1 .. 2c + 1.
/// 2. Coarsest level: full search over the column's range A(x) (also clipped so that the right
///    window lies inside the image). Checks: uniqueness (the best cost outside bestd +- 1 must
///    exceed best * (100 + uniqueness_ratio) / 100) and, optionally, left-right consistency
///    (the right pixel's own winner over all left pixels must lie within lr_tolerance).
/// 3. Each finer level: pixel (x, y) takes the valid coarse disparities of the coarse pixels
///    within one coarse pixel of (x / 2, y / 2) (columns ceil((x-2)/2) .. floor((x+2)/2), the
///    same for rows: 2 or 3 per axis), and searches S = [2 min - r, 2 max + r] intersected with
///    A(x). The minimum is taken over S; the costs at d* +- 1 come from the widened range
///    E = [min S - 1, max S + 1] intersected with A(x), so a minimum on the edge of S is
///    recognised (NoMinimum) instead of being accepted. Neighbourhoods are clamped to the
///    coarse level's interior, so pixels near the image border borrow the nearest coarse
///    disparities.
/// 4. Finest level: texture (standard deviation of the left window at least
///    texture_threshold), a true local minimum inside A(x) (RangeEdge at the ends of the
///    admissible range: the match may lie outside it), curvature, the normalised cost
///    rho = ZSSD / (N (var_L + var_R)) at most max_cost (HighCost: out of range, occluded),
///    a left-right check against the coarsest level's right-image winners around x - d*
///    (fine_lr_check), and the parabola vertex through (d*-1, d*, d*+1) as sub-pixel
///    disparity (rounded to 1/16 pixel).
///
/// Dense output: DisparityImage (1/16 pixel, kInvalidDisparity where there is none) and an
/// optional status image (ZssdStatus per pixel, why a pixel has no disparity). Sparse output:
/// PointDisparity per point (sub-pixel disparity, status, cost, curvature and a variance
/// estimate for use as measurement noise). A point is matched at its nearest pixel. The sparse
/// path computes the coarsest level densely (1/4^(L-1) of the pixels with 1/2^(L-1) of the
/// disparities: about 2 % of a dense run for L = 3) and, for every point, only the few pixels
/// of the finer levels whose disparities its result depends on (at most 4 x 4 per level). An
/// intermediate level whose point rectangles would cost more than the level itself (many
/// points: n * 64 > its pixel count, e.g. 5000 points at 1628 x 400 for level 1) is computed
/// densely instead; the finest level always per point. Results are identical to the dense map
/// at the same pixels either way (exact integer costs; tested). With levels = 1 the sparse
/// path runs the dense search.
///
/// Speed: blocks of 16 x 8 pixels; per block only the runs of disparities that some pixel of
/// the block needs are evaluated (the union of the per-pixel ranges, wide gaps skipped), with
/// the SIMD kernels of detail/zssd_kernels.hpp. A matcher picks their instruction set (f6d::Isa,
/// f6d/core/simd.hpp) when it is constructed: bestIsa() (the widest the CPU has, or F6D_ISA)
/// unless one is passed; every level is compiled once per instruction set
/// (detail/zssd_dense.hpp, detail/zssd_points.hpp), so a build without -march runs the AVX2 or
/// AVX-512 code on CPUs that have it. All instruction sets give bit-identical results (tested).
///
/// Threading: compute() and matchPoints() split rows (bands of 8) or points over
/// f6d::numThreads() threads with dynamic scheduling; every output value depends only on the
/// input, so results are identical for any thread count. One matcher object must not be used
/// from two threads at once (it owns the workspaces); distinct objects are independent.
/// Memory: workspaces grow to the largest size seen and are reused (no allocation per frame).

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <limits>
#include <memory>
#include <vector>

#include <Eigen/Core>

#include "f6d/core/error.hpp"
#include "f6d/core/memory.hpp"
#include "f6d/core/parallel.hpp"
#include "f6d/core/simd.hpp"
#include "f6d/image/image.hpp"
#include "f6d/image/pyramid.hpp"
#include "f6d/stereo/cost/zssd.hpp"
#include "f6d/stereo/detail/zssd_kernels.hpp"
#include "f6d/stereo/disparity.hpp"

namespace f6d::stereo {

/// Why a pixel (or point) has no disparity; Valid when it has one.
enum class ZssdStatus : std::uint8_t {
  Valid = 0,          ///< disparity found
  Border = 1,         ///< the window does not fit into the image (or the point lies outside)
  Masked = 2,         ///< outside the valid mask (e.g. outside the lens's image)
  NoPrediction = 3,   ///< no valid coarse-level disparity in the neighbourhood
  EmptyRange = 4,     ///< the search range is empty (left image edge, per-column range)
  LowTexture = 5,     ///< left window standard deviation below texture_threshold
  NotUnique = 6,      ///< coarsest level: a second, distinct minimum almost as good
  LeftRight = 7,      ///< coarsest level: left-right consistency check failed
  RangeEdge = 8,      ///< minimum at an end of the admissible range (match may lie outside)
  NoMinimum = 9,      ///< the cost still falls beyond the predicted search window
  LowCurvature = 10,  ///< the cost minimum is flat (curvature below min_curvature)
  HighCost = 11       ///< the best cost is high for the windows' contrast (see max_cost)
};

/// Name of a status ("valid", "border", ...).
inline const char* zssdStatusName(ZssdStatus s) noexcept {
  switch (s) {
    case ZssdStatus::Valid:
      return "valid";
    case ZssdStatus::Border:
      return "border";
    case ZssdStatus::Masked:
      return "masked";
    case ZssdStatus::NoPrediction:
      return "no-prediction";
    case ZssdStatus::EmptyRange:
      return "empty-range";
    case ZssdStatus::LowTexture:
      return "low-texture";
    case ZssdStatus::NotUnique:
      return "not-unique";
    case ZssdStatus::LeftRight:
      return "left-right";
    case ZssdStatus::RangeEdge:
      return "range-edge";
    case ZssdStatus::NoMinimum:
      return "no-minimum";
    case ZssdStatus::LowCurvature:
      return "low-curvature";
    case ZssdStatus::HighCost:
      return "high-cost";
  }
  return "?";
}

/// Parameters of HierarchicalZssd.
struct HierarchicalZssdParams {
  int window = 7;             ///< ZSSD window width = height (odd, 3..13), the same at every level
  int levels = 3;             ///< pyramid levels, 1..8 (1: single-level full search)
  int search_radius = 1;      ///< r: disparities searched around 2 x the coarse ones, 1..16
  int min_disparity = 0;      ///< uniform range [min, min + num) when no DisparityRange is set
  int num_disparities = 128;  ///< 1..kMaxDisparityCount
  /// Finest level: smallest standard deviation (grey levels) of the left window; 0 = off.
  float texture_threshold = 1.0f;
  /// Coarsest level: the same test on the coarsest image (0 = off).
  float coarse_texture_threshold = 0.0f;
  /// Coarsest level uniqueness in percent (0 = off), as OpenCV's StereoBM uniquenessRatio.
  int uniqueness_ratio = 10;
  bool lr_check = true;  ///< coarsest level left-right check
  int lr_tolerance = 1;  ///< coarsest-level pixels, 0..64
  /// @brief Finest level left-right check (levels >= 2): the disparity d of pixel x must lie
  /// within s (lr_tolerance + 1/2) of s times the coarsest level's right-image winners around
  /// the right pixel x - d (3 x 3 coarse pixels, s = 2^(levels-1)). Removes the disparities
  /// that occluded pixels borrow from a nearby foreground ("fattening").
  bool fine_lr_check = true;
  /// @brief Finest level: largest normalised cost rho = ZSSD / (N (var_L + var_R)) of the
  /// match (0 for a perfect match, about 1 for unrelated windows, at most 2); >= 2 = off.
  /// Rejects matches outside the disparity range and in occlusions.
  float max_cost = 0.4f;
  /// Finest level: smallest curvature (cm - 2c + cp) / N^2 of the mean ZSSD at the minimum,
  /// grey levels^2 per pixel^2; any positive curvature is accepted when 0.
  float min_curvature = 0.0f;
  /// Image noise (grey levels, both images) of the sparse variance estimate, > 0.
  float noise_sigma = 1.0f;

  /// Throws InvalidArgument naming the offending parameter.
  void validate() const {
    requireZssdWindow(window, "HierarchicalZssdParams");
    require(levels >= 1 && levels <= 8, "HierarchicalZssdParams: levels must be in [1, 8], got ",
            levels);
    require(search_radius >= 1 && search_radius <= 16,
            "HierarchicalZssdParams: search_radius must be in [1, 16], got ", search_radius);
    require(num_disparities >= 1 && num_disparities <= kMaxDisparityCount,
            "HierarchicalZssdParams: num_disparities must be in [1, ", kMaxDisparityCount,
            "], got ", num_disparities);
    require(min_disparity >= kMinDisparityLimit &&
                min_disparity + num_disparities - 1 <= kMaxDisparityLimit,
            "HierarchicalZssdParams: disparity range [", min_disparity, ", ",
            min_disparity + num_disparities, ") leaves [", kMinDisparityLimit, ", ",
            kMaxDisparityLimit + 1, ")");
    require(std::isfinite(texture_threshold) && texture_threshold >= 0 && texture_threshold <= 255,
            "HierarchicalZssdParams: texture_threshold must be in [0, 255], got ",
            texture_threshold);
    require(std::isfinite(coarse_texture_threshold) && coarse_texture_threshold >= 0 &&
                coarse_texture_threshold <= 255,
            "HierarchicalZssdParams: coarse_texture_threshold must be in [0, 255], got ",
            coarse_texture_threshold);
    require(uniqueness_ratio >= 0 && uniqueness_ratio <= 1000,
            "HierarchicalZssdParams: uniqueness_ratio must be in [0, 1000], got ",
            uniqueness_ratio);
    require(lr_tolerance >= 0 && lr_tolerance <= 64,
            "HierarchicalZssdParams: lr_tolerance must be in [0, 64], got ", lr_tolerance);
    require(std::isfinite(max_cost) && max_cost > 0,
            "HierarchicalZssdParams: max_cost must be finite and > 0, got ", max_cost);
    require(std::isfinite(min_curvature) && min_curvature >= 0,
            "HierarchicalZssdParams: min_curvature must be finite and >= 0, got ", min_curvature);
    require(std::isfinite(noise_sigma) && noise_sigma > 0,
            "HierarchicalZssdParams: noise_sigma must be finite and > 0, got ", noise_sigma);
  }
};

/// Result of HierarchicalZssd::matchPoints for one point.
struct PointDisparity {
  /// Sub-pixel disparity (pixels) = disparity16 / 16; 0 when not valid.
  float disparity = 0;
  /// The same in DisparityImage units (1/16 pixel), kInvalidDisparity when not valid.
  std::int16_t disparity16 = kInvalidDisparity;
  ZssdStatus status = ZssdStatus::Border;
  /// Mean zero-mean squared difference per pixel at the minimum, C / N^2 (grey levels^2).
  float cost = 0;
  /// Curvature (c(d-1) - 2 c(d) + c(d+1)) / N^2 of the mean ZSSD (grey levels^2 / pixel^2).
  float curvature = 0;
  /// @brief Disparity variance estimate (pixel^2): 4 sigma^2 N / (c(d-1) - 2 c(d) + c(d+1))
  /// with sigma = noise_sigma, from the linearised SSD (var = 2 sigma^2 / sum g^2 where the
  /// curvature of the SSD is 2 sum g^2, g the right image's x gradient). It models image noise
  /// only, not mismatches or the sub-pixel bias of the parabola (~0.05 px); the paper assumes a
  /// constant 0.5 px instead (Section 5.1).
  float variance = 0;
  bool valid() const noexcept { return status == ZssdStatus::Valid; }
};

/// @brief The hierarchical ZSSD matcher (see the file comment). Owns its workspaces.
class HierarchicalZssd {
 public:
  /// Rows of one band (the unit of parallel work) and of one block.
  static constexpr int kBandRows = detail::kZssdMaxRows;

  /// @param isa instruction set of the kernels (InvalidArgument unless isaUsable(isa))
  explicit HierarchicalZssd(const HierarchicalZssdParams& params = {}, Isa isa = bestIsa())
      : isa_(checkedIsa(isa, "HierarchicalZssd")) {
    setParams(params);
  }

  /// The instruction set of the kernels.
  Isa isa() const noexcept { return isa_; }
  /// Changes the instruction set (InvalidArgument unless isaUsable(isa)).
  void setIsa(Isa isa) { isa_ = checkedIsa(isa, "HierarchicalZssd::setIsa"); }

  const HierarchicalZssdParams& params() const noexcept { return params_; }
  /// Throws InvalidArgument (params.validate()).
  void setParams(const HierarchicalZssdParams& p) {
    p.validate();
    params_ = p;
  }

  /// @brief Per-column search range (e.g. rangeFromMinDistance() of the rectified rig); it
  /// replaces [min_disparity, min_disparity + num_disparities). Its width must equal the
  /// image width at compute time.
  void setRange(const DisparityRange& range) {
    require(!range.empty(), "HierarchicalZssd::setRange: empty range");
    range_ = range;
    has_range_ = true;
  }
  /// Back to the uniform range of the parameters.
  void clearRange() noexcept { has_range_ = false; }

  /// @brief Valid-pixel mask of the left image (non-zero = valid), e.g. the rectification's
  /// lens region; pixels outside get ZssdStatus::Masked. Copied. Its size must equal the image
  /// size at compute time.
  void setValidMask(ImageView<const std::uint8_t> mask) {
    requireNonEmpty(mask, "HierarchicalZssd::setValidMask");
    // Stored with kZssdBlockW extra zero columns (block lanes beyond the image read them).
    mask_.resize(mask.width() + detail::kZssdBlockW, mask.height());
    mask_.fill(0);
    mask_.roi(0, 0, mask.width(), mask.height()).copyFrom(mask);
    mask_size_ = mask.size();
    has_mask_ = true;
  }
  void clearValidMask() noexcept { has_mask_ = false; }

  /// @brief Dense disparity of a rectified pair.
  /// @param left, right 8-bit images of the same size (InvalidArgument if empty, of different
  ///                    sizes, or too small for the levels and window)
  /// @param disparity   output, resized to the image size: 1/16 pixel, kInvalidDisparity where
  ///                    there is none
  /// @param status      optional output (resized): ZssdStatus per pixel
  void compute(ImageView<const std::uint8_t> left, ImageView<const std::uint8_t> right,
               DisparityImage& disparity, Image<std::uint8_t>* status = nullptr) {
    computeIsa(isa_, left, right, disparity, status);
  }
  /// compute() with an explicit instruction set instead of isa() (InvalidArgument unless
  /// isaUsable(I)).
  template <Isa I>
  void compute(ImageView<const std::uint8_t> left, ImageView<const std::uint8_t> right,
               DisparityImage& disparity, Image<std::uint8_t>* status = nullptr) {
    computeIsa(checkedIsa(I, "HierarchicalZssd::compute"), left, right, disparity, status);
  }

  /// @brief Disparities of the given left-image points (sub-pixel positions; each is matched
  /// at its nearest pixel), without the dense map (see the file comment).
  /// @param points n positions (x, y) in the left image; non-finite or outside -> Border
  /// @param out    n results
  void matchPoints(ImageView<const std::uint8_t> left, ImageView<const std::uint8_t> right,
                   const Eigen::Vector2f* points, std::size_t n, PointDisparity* out) {
    matchPointsIsa(isa_, left, right, points, n, out);
  }
  /// matchPoints() with an explicit instruction set (InvalidArgument unless isaUsable(I)).
  template <Isa I>
  void matchPoints(ImageView<const std::uint8_t> left, ImageView<const std::uint8_t> right,
                   const Eigen::Vector2f* points, std::size_t n, PointDisparity* out) {
    matchPointsIsa(checkedIsa(I, "HierarchicalZssd::matchPoints"), left, right, points, n, out);
  }

  /// matchPoints for a vector (out is resized to points.size()).
  void matchPoints(ImageView<const std::uint8_t> left, ImageView<const std::uint8_t> right,
                   const std::vector<Eigen::Vector2f>& points, std::vector<PointDisparity>& out) {
    out.resize(points.size());
    matchPoints(left, right, points.data(), points.size(), out.data());
  }
  /// The same with an explicit instruction set.
  template <Isa I>
  void matchPoints(ImageView<const std::uint8_t> left, ImageView<const std::uint8_t> right,
                   const std::vector<Eigen::Vector2f>& points, std::vector<PointDisparity>& out) {
    out.resize(points.size());
    matchPoints<I>(left, right, points.data(), points.size(), out.data());
  }

  /// Bytes held by the workspaces.
  std::size_t workspaceBytes() const noexcept {
    std::size_t n = 0;
    for (const Level& l : levels_)
      n +=
          std::size_t(l.left.stride() * l.left.height() + l.right.stride() * l.right.height()) +
          2 * std::size_t(l.disp.stride() * l.disp.height() + l.rdisp.stride() * l.rdisp.height()) +
          4 * std::size_t(l.rmn.stride() * l.rmn.height() + l.rmx.stride() * l.rmx.height()) +
          sizeof(std::int32_t) * (l.alo.capacity() + l.ahi.capacity());
    for (const auto& w : ws_) n += w->bytes();
    n += aux_.bytes();
    return n;
  }

 private:
  struct Level {
    int w = 0, h = 0;
    Image<std::uint8_t> left, right;       // padded: pad_l_ + w + pad_r_ columns
    Image<std::int16_t> disp;              // integer disparities of this level (levels >= 1)
    Image<std::int16_t> rdisp;             // coarsest level: right-image winners
    Image<std::int32_t> rmn, rmx;          // coarsest level: their 3 x 3 hull (kRightNone)
    AlignedBuffer<std::int32_t> lo, hi;    // range per column before geometry (inclusive)
    AlignedBuffer<std::int32_t> alo, ahi;  // admissible range A(x), empty outside the interior
    int dmin = 0, dmax = 0;                // bounds of lo/hi over the columns
    const std::uint8_t* l(int x, int y) const { return left.row(y) + pad + x; }
    const std::uint8_t* r(int x, int y) const { return right.row(y) + pad + x; }
    int pad = 0;
  };

  struct Workspace {
    AlignedBuffer<std::int32_t> sl, sl2, sr, sr2, tex, texr, col, colsq;  // band window sums
    AlignedBuffer<std::int32_t> hmn, hmx, mn, mx;                         // neighbourhood ranges
    AlignedBuffer<std::int32_t> costs, cnt;                               // costs, needed-d counts
    AlignedBuffer<std::int32_t> rbest, rbestd;                            // right winners of a row
    AlignedBuffer<std::int32_t> fbest, fbestd, fcm, fcp, fsec, felo, fehi;  // full level band
    AlignedBuffer<std::uint8_t> fst;
    AlignedBuffer<detail::ZssdRun> runs;
    AlignedBuffer<int> bulo, buhi;
    detail::ZssdBlockRanges ranges;
    detail::ZssdBlockBest best;
    std::uint8_t st[detail::kZssdMaxRows * detail::kZssdBlockW];
    alignas(64) std::int32_t sti[detail::kZssdMaxRows * detail::kZssdBlockW];
    std::size_t bytes() const noexcept {
      return sizeof(std::int32_t) *
                 (sl.capacity() + sl2.capacity() + sr.capacity() + sr2.capacity() +
                  texr.capacity() + tex.capacity() + col.capacity() + colsq.capacity() +
                  hmn.capacity() + hmx.capacity() + mn.capacity() + mx.capacity() +
                  costs.capacity() + cnt.capacity() + rbest.capacity() + rbestd.capacity() +
                  fbest.capacity() + fbestd.capacity() + fcm.capacity() + fcp.capacity() +
                  fsec.capacity() + felo.capacity() + fehi.capacity()) +
             fst.capacity() + runs.bytes() + bulo.bytes() + buhi.bytes() + sizeof(*this);
    }
  };

  // Per-pixel result of the last level before the finishing checks.
  struct PixelOut {
    ZssdStatus status;
    std::int32_t best = 0, bestd = 0, cm = 0, cp = 0;
    std::int32_t tex_l = 0, tex_r = 0;                 // N^2 var of both windows
    std::int32_t rmn = -kRightNone, rmx = kRightNone;  // coarse right-winner hull
  };

  // A window of a level's integer disparity map (the whole map, or a point's patch).
  struct MapView {
    const std::int16_t* data = nullptr;
    std::ptrdiff_t stride = 0;
    int x0 = 0, y0 = 0;  // level coordinates of data[0]
    int w = 0, h = 0;    // size of the whole level
    std::int16_t at(int x, int y) const { return data[(y - y0) * stride + (x - x0)]; }
  };

  struct Rect {
    int x0, x1, y0, y1;  // inclusive
  };

  // Receivers of the finest level's results.
  struct DenseSink {
    const HierarchicalZssd* self;
    DisparityImage* disparity;
    Image<std::uint8_t>* status;
    void pixel(int x, int y, const PixelOut& p) const {
      std::int16_t d16;
      const ZssdStatus st = self->finish(p, &d16);
      disparity->row(y)[x] = d16;
      if (status) status->row(y)[x] = std::uint8_t(st);
    }
    void row(int y, int x0, int n, const std::int32_t* d16, const std::int32_t* st) const {
      constexpr int BW = detail::kZssdBlockW;
      std::int16_t dd[BW];
      std::uint8_t ss[BW];
      for (int i = 0; i < BW; ++i) dd[i] = std::int16_t(d16[i]);  // fixed length: vectorises
      std::memcpy(disparity->row(y) + x0, dd, sizeof(std::int16_t) * std::size_t(n));
      if (status) {
        for (int i = 0; i < BW; ++i) ss[i] = std::uint8_t(st[i]);
        std::memcpy(status->row(y) + x0, ss, std::size_t(n));
      }
    }
  };
  struct AuxSink {
    PixelOut* out;
    int w;
    void pixel(int x, int y, const PixelOut& p) const {
      out[std::size_t(y) * std::size_t(w) + std::size_t(x)] = p;
    }
    void row(int, int, int, const std::int32_t*, const std::int32_t*) const {}
  };
  struct NoSink {
    void pixel(int, int, const PixelOut&) const {}
    void row(int, int, int, const std::int32_t*, const std::int32_t*) const {}
  };
  static constexpr int kMaxRect = 4;
  /// "No coarse disparity" in the neighbourhood arrays (2 x it still fits an int32).
  static constexpr std::int32_t kNbNone = 1 << 28;
  /// Bound of the right-winner hull maps rmn / rmx where they carry no information (the
  /// check passes); small enough to be scaled by 2^(levels-1) without overflow.
  static constexpr std::int32_t kRightNone = 1 << 20;
  static std::size_t nbStride(int w) noexcept {
    return std::size_t(w) + 2 * detail::kZssdBlockW + 2;
  }

  int radius() const noexcept { return params_.window / 2; }
  int area() const noexcept { return params_.window * params_.window; }

  void computeIsa(Isa isa, ImageView<const std::uint8_t> left, ImageView<const std::uint8_t> right,
                  DisparityImage& disparity, Image<std::uint8_t>* status);
  void matchPointsIsa(Isa isa, ImageView<const std::uint8_t> left,
                      ImageView<const std::uint8_t> right, const Eigen::Vector2f* points,
                      std::size_t n, PointDisparity* out);
  void checkInputs(ImageView<const std::uint8_t> left, ImageView<const std::uint8_t> right,
                   const char* who) const;
  void setup(Size s);
  void buildPyramids(ImageView<const std::uint8_t> left, ImageView<const std::uint8_t> right);
  Workspace& workspace(int t) { return *ws_[std::size_t(t)]; }
  int prepareThreads(int work_items);
  void reserveBandBuffers(Workspace& ws, int w) const;
  void reserveRectBuffers(Workspace& ws) const;
  std::int32_t textureMin(float sigma) const noexcept {
    const double n = area();
    const double t = std::ceil(n * n * double(sigma) * double(sigma));
    return t > 2147483647.0 ? std::numeric_limits<std::int32_t>::max() : std::int32_t(t);
  }
  ZssdStatus finish(const PixelOut& p, std::int16_t* d16) const noexcept;
  float minCurvatureScaled() const noexcept {
    return params_.min_curvature * float(area()) * float(area());
  }
  // Configuration of the finishing checks (see finishLanes).
  struct FinishCfg {
    float min_k = 0;         // min_curvature * N^2
    float max_cost = 2;      // rho limit
    bool high_cost = false;  // max_cost test on
    bool fine_lr = false;    // finest-level left-right test on
    int lr_shift = 0;        // levels - 1
    int lr_tol = 0;          // finest-level pixels
  };
  FinishCfg finishCfg(bool finest_of_several) const noexcept {
    FinishCfg c;
    c.min_k = params_.min_curvature * float(area()) * float(area());
    c.max_cost = params_.max_cost;
    c.high_cost = params_.max_cost < 2.0f;
    c.fine_lr = finest_of_several && params_.fine_lr_check;
    c.lr_shift = num_levels_ - 1;
    const int s = 1 << c.lr_shift;
    c.lr_tol = s * params_.lr_tolerance + s / 2;
    return c;
  }
  static int buildRuns(const std::int32_t* elo, const std::int32_t* ehi, int n, int ulo, int uhi,
                       std::int32_t* cnt, int dmin, detail::ZssdRun* runs);
  bool maskedOut(int x, int y) const noexcept { return has_mask_ && mask_(x, y) == 0; }

  // Members compiled once per instruction set (overloads on detail::IsaTag, defined in
  // detail/zssd_dense.hpp and detail/zssd_points.hpp inside the target regions of
  // f6d/core/simd.hpp); compute() and matchPoints() pick one with detail::zssdWithIsa.
#define F6D_HZ_ISA_MEMBERS(ISA)                                                                   \
  static void finishLanes(detail::IsaTag<ISA>, int n, const std::int32_t* st_in,                  \
                          const std::int32_t* best, const std::int32_t* bestd,                    \
                          const std::int32_t* cm, const std::int32_t* cp,                         \
                          const std::int32_t* tex_l, const std::int32_t* tex_r,                   \
                          const std::int32_t* rmn, const std::int32_t* rmx, const FinishCfg& cfg, \
                          std::int32_t* st_out, std::int32_t* d16) noexcept;                      \
  static void gatherRight(detail::IsaTag<ISA>, const std::int32_t* texr,                          \
                          const std::int32_t* hull_lo, const std::int32_t* hull_hi, int x0,       \
                          int shift, int cmax, const std::int32_t* bestd, std::int32_t* tr,       \
                          std::int32_t* hn, std::int32_t* hx) noexcept;                           \
  static void blockSetupRow(detail::IsaTag<ISA>, const std::int32_t* mn, const std::int32_t* mx,  \
                            const std::int32_t* tx, const std::int32_t* alo,                      \
                            const std::int32_t* ahi, const std::uint8_t* mk, int r,               \
                            std::int32_t tex_min, detail::ZssdBlockRanges& rg, std::int32_t* sti, \
                            int i0, std::int32_t* acc_lo, std::int32_t* acc_hi) noexcept;         \
  void bandSums(detail::IsaTag<ISA>, const Level& lv, int y0, int rows, Workspace& ws,            \
                bool squares, bool right_squares) const;                                          \
  void bandNeighbourhood(detail::IsaTag<ISA>, const Level& fine, const Level& coarse, int y0,     \
                         int rows, Workspace& ws) const;                                          \
  void buildRightHull(detail::IsaTag<ISA>, Level& top);                                           \
  template <class Sink>                                                                           \
  void processFull(detail::IsaTag<ISA>, int l, bool finest, Sink& sink);                          \
  template <class Sink>                                                                           \
  void processFine(detail::IsaTag<ISA>, int l, bool finest, Sink& sink);                          \
  void evalRect(detail::IsaTag<ISA>, int l, const Rect& rc, const MapView& src, Workspace& ws,    \
                std::int16_t* out_map, PixelOut* final_out);                                      \
  void matchPoint(detail::IsaTag<ISA>, const Eigen::Vector2f& p, int dense_from, Workspace& ws,   \
                  PointDisparity& out);
  F6D_HZ_ISA_MEMBERS(Isa::Scalar)
  F6D_HZ_ISA_MEMBERS(Isa::Sse2)
  F6D_HZ_ISA_MEMBERS(Isa::Avx2)
  F6D_HZ_ISA_MEMBERS(Isa::Avx512)
#undef F6D_HZ_ISA_MEMBERS
  /// Per-point evaluation of a level costs about this many dense pixels per point (rectangles
  /// of up to 4 x 4 pixels in 16-lane blocks, with their own window sums).
  static constexpr long kRectCostPixels = 64;
  /// Blocks whose disparity hull is narrower than this are evaluated as one run.
  static constexpr int kSingleRunWidth = 24;
  // The coarse pixels that the pixels of rc (one level finer) take their ranges from: the
  // neighbourhoods of the file comment, clamped to the coarse interior (see
  // bandNeighbourhood).
  Rect parentRect(const Rect& rc, const Level& coarse) const noexcept {
    const int h = radius();
    const auto cx = [&](int c) { return std::min(std::max(c, h), coarse.w - 1 - h); };
    const auto cy = [&](int r) { return std::min(std::max(r, h), coarse.h - 1 - h); };
    return Rect{cx(detail::zssdCeilDiv(rc.x0 - 2, 2)), cx(detail::zssdFloorDiv(rc.x1 + 2, 2)),
                cy(detail::zssdCeilDiv(rc.y0 - 2, 2)), cy(detail::zssdFloorDiv(rc.y1 + 2, 2))};
  }
  // Nearest pixel of a point; false when it is not finite or outside the image.
  static bool nearestPixel(const Eigen::Vector2f& p, int w, int h, int& x, int& y) noexcept {
    if (!(std::isfinite(p.x()) && std::isfinite(p.y()))) return false;
    const float fx = std::floor(p.x() + 0.5f), fy = std::floor(p.y() + 0.5f);
    if (!(fx >= 0.0f && fx < float(w) && fy >= 0.0f && fy < float(h))) return false;
    x = int(fx);
    y = int(fy);
    return true;
  }
  PointDisparity toPoint(const PixelOut& p) const noexcept;

  Isa isa_ = Isa::Scalar;
  HierarchicalZssdParams params_;
  DisparityRange range_;
  bool has_range_ = false;
  Image<std::uint8_t> mask_;
  Size mask_size_;
  bool has_mask_ = false;
  AlignedBuffer<std::uint8_t> ones_;  // a row of 1s: the mask row when there is no mask
  std::vector<Level> levels_;
  int num_levels_ = 0;
  int pad_l_ = 0, pad_r_ = 0;
  std::vector<std::unique_ptr<Workspace>> ws_;
  // levels == 1 sparse path: per-pixel results of the dense run.
  AlignedBuffer<PixelOut> aux_;
  AlignedBuffer<std::int32_t> hull_tmp_;  // buildRightHull's horizontal pass
  std::int32_t rect_tex_min_ = 0;         // evalRect's texture limit (set by matchPoints)
};

// ---------------------------------------------------------------------------------------------
// Entry points
// ---------------------------------------------------------------------------------------------

inline void HierarchicalZssd::computeIsa(Isa isa, ImageView<const std::uint8_t> left,
                                         ImageView<const std::uint8_t> right,
                                         DisparityImage& disparity, Image<std::uint8_t>* status) {
  checkInputs(left, right, "HierarchicalZssd::compute");
  setup(left.size());
  buildPyramids(left, right);
  disparity.resize(left.size());
  if (status) status->resize(left.size());
  DenseSink sink{this, &disparity, status};
  const int nl = num_levels_;
  detail::zssdWithIsa(isa, [&](auto tag) {
    processFull(tag, nl - 1, nl == 1, sink);
    if (nl > 1 && params_.fine_lr_check) buildRightHull(tag, levels_[std::size_t(nl - 1)]);
    for (int l = nl - 2; l >= 0; --l) processFine(tag, l, l == 0, sink);
  });
}

inline void HierarchicalZssd::matchPointsIsa(Isa isa, ImageView<const std::uint8_t> left,
                                             ImageView<const std::uint8_t> right,
                                             const Eigen::Vector2f* points, std::size_t n,
                                             PointDisparity* out) {
  checkInputs(left, right, "HierarchicalZssd::matchPoints");
  require(n == 0 || (points != nullptr && out != nullptr),
          "HierarchicalZssd::matchPoints: null point or output array for ", n, " points");
  require(n <= std::size_t(std::numeric_limits<int>::max()),
          "HierarchicalZssd::matchPoints: too many points (", n, ")");
  setup(left.size());
  buildPyramids(left, right);
  rect_tex_min_ = textureMin(params_.texture_threshold);
  detail::zssdWithIsa(isa, [&](auto tag) {
    const int nl = num_levels_;
    const int w = levels_[0].w, h = levels_[0].h;
    if (nl == 1) {
      aux_.reserve(std::size_t(w) * std::size_t(h));
      AuxSink sink{aux_.data(), w};
      processFull(tag, 0, true, sink);
      for (std::size_t i = 0; i < n; ++i) {
        int x = 0, y = 0;
        out[i] = nearestPixel(points[i], w, h, x, y)
                     ? toPoint(aux_[std::size_t(y) * std::size_t(w) + std::size_t(x)])
                     : PointDisparity{};
      }
      return;
    }
    NoSink nosink;
    processFull(tag, nl - 1, false, nosink);
    if (params_.fine_lr_check) buildRightHull(tag, levels_[std::size_t(nl - 1)]);
    // Levels whose point rectangles would cost more than the dense level are computed densely
    // (the same values either way: the choice only changes the speed). Level 0 is always per
    // point.
    int dense_from = nl - 1;
    while (dense_from > 1) {
      const Level& lv = levels_[std::size_t(dense_from - 1)];
      if (long(n) * kRectCostPixels <= long(lv.w) * long(lv.h)) break;
      processFine(tag, dense_from - 1, false, nosink);
      --dense_from;
    }
    constexpr int kChunk = 32;
    const int np = int(n);
    const int nchunks = (np + kChunk - 1) / kChunk;
    const int threads = prepareThreads(nchunks);
    std::atomic<int> next{0};
    parallelForRange(
        0, threads,
        [&](int t0, int t1) {
          for (int t = t0; t < t1; ++t) {
            Workspace& ws = workspace(t);
            reserveRectBuffers(ws);
            for (int c = next++; c < nchunks; c = next++)
              for (int i = c * kChunk; i < std::min(np, (c + 1) * kChunk); ++i)
                matchPoint(tag, points[i], dense_from, ws, out[i]);
          }
        },
        1, threads);
  });
}

}  // namespace f6d::stereo

#define F6D_HIERARCHICAL_ZSSD_CLASS 1
#include "f6d/stereo/detail/zssd_levels.hpp"

// The levels, once per instruction set (see f6d/core/simd.hpp).
#define F6D_ZSSD_ISA ::f6d::Isa::Scalar
#include "f6d/stereo/detail/zssd_dense.hpp"
#include "f6d/stereo/detail/zssd_points.hpp"
#undef F6D_ZSSD_ISA
#if F6D_HAVE_SSE2
#define F6D_ZSSD_ISA ::f6d::Isa::Sse2
#include "f6d/stereo/detail/zssd_dense.hpp"
#include "f6d/stereo/detail/zssd_points.hpp"
#undef F6D_ZSSD_ISA
#endif
#if F6D_HAVE_AVX2
F6D_TARGET_AVX2_BEGIN
#define F6D_ZSSD_ISA ::f6d::Isa::Avx2
#include "f6d/stereo/detail/zssd_dense.hpp"
#include "f6d/stereo/detail/zssd_points.hpp"
#undef F6D_ZSSD_ISA
F6D_TARGET_END
#endif
#if F6D_HAVE_AVX512
F6D_TARGET_AVX512_BEGIN
#define F6D_ZSSD_ISA ::f6d::Isa::Avx512
#include "f6d/stereo/detail/zssd_dense.hpp"
#include "f6d/stereo/detail/zssd_points.hpp"
#undef F6D_ZSSD_ISA
F6D_TARGET_END
#endif
