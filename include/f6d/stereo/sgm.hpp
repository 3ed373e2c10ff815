#pragma once
/// @file
/// @brief Semi-Global Matching (Hirschmueller 2008), the paper's global stereo method
/// (Gehrig et al. 2008, Section 5.2), on rectified 8-bit pairs.
///
/// `SemiGlobalMatcher<Cost, Paths>`:
/// - Cost: a matching-cost policy (cost/concept.hpp), e.g. CensusCost, MutualInformationCost.
/// - Paths: 4, 8 or 16 aggregation directions, fixed at compile time.
/// The kernels' instruction set (f6d/core/simd.hpp) is chosen when the matcher is built:
/// f6d::bestIsa() unless the constructor is given one; the matcher passes it on to its cost
/// (when the cost has setIsa). Every Isa gives bit-identical output.
///
/// Algorithm
/// 1. Cost: the policy is prepared once per pair; during aggregation it delivers one cost row
///    at a time (no cost volume is stored; census costs are cheap to recompute).
/// 2. Aggregation along Paths directions with P1 and P2, P2 optionally adapted to the intensity
///    step along the path: P2' = max(P1, P2 g / (g + |I(p) - I(p - r)|)) with
///    g = SgmParams::p2_gradient (0: constant P2). Path costs saturate; they are stored as
///    uint8 when max cost + P2 <= 254 (then no value can saturate: census with the defaults),
///    else as uint16. Their sum S is one uint16 volume (width x height x disparities, 2 bytes
///    each: 167 MB for 1628x400x128).
///    The directions are split into a top-down pass A (left to right, downwards) and a
///    bottom-up pass B (the opposite directions). Two threads run A on the upper half and B on
///    the lower half (storing partial sums), then, after one barrier, A on the lower half and
///    B on the upper half, completing S row by row. S = (sum over A) + (sum over B) for every
///    pixel, independent of the order, so the output is bit-identical for any thread count.
/// 3. Per row, as soon as S is complete: winner-takes-all for the left image (with the
///    uniqueness test), the right image's disparity from the same S along its diagonals
///    (d_R(xr) = argmin_d S(xr + d, d)), the left-right check, and sub-pixel refinement
///    (parabola or equiangular fit through S(d - 1), S(d), S(d + 1)), and the per-pixel
///    confidence (confidence(): the cost curve's margin (S2 - S1) / S2 of the best sum S1
///    over the best sum S2 that is not a neighbour of it, 0..255, halved for every pixel of
///    left-right difference).
/// 4. Post-processing (postprocess.hpp, DisparityPostprocessor with SgmParams::post): with
///    post.median the 3x3 median of both maps and the left-right check on the filtered maps
///    (Hirschmueller 2008), speckle removal, 3x3 median, region voting, hole filling, 3x3
///    median. Hierarchical costs (mutual information) are run
///    coarse to fine first (see runHierarchy).
///
/// Disparity ranges are per column (DisparityRange), clipped to 0 <= x - d < width; lanes
/// outside a column's range carry "infinite" path cost and are never selected.
/// No allocation happens per frame once the matcher has seen the largest size and range.
///
/// Threading: compute() uses up to two threads (f6d::numThreads() decides; 1 runs the four
/// quarter-passes in sequence), a persistent team owned by the matcher, for the cost
/// preparation, the aggregation and the speckle removal, with bit-identical results for any
/// thread count. A matcher object is not synchronised: one compute() at a time per object.

#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <memory>
#include <thread>
#include <type_traits>
#include <vector>

#include "f6d/core/error.hpp"
#include "f6d/core/memory.hpp"
#include "f6d/core/parallel.hpp"
#include "f6d/core/simd.hpp"
#include "f6d/core/thread_team.hpp"
#include "f6d/image/image.hpp"
#include "f6d/image/pyramid.hpp"
#include "f6d/stereo/cost/concept.hpp"
#include "f6d/stereo/detail/sgm_kernels.hpp"
#include "f6d/stereo/disparity.hpp"
#include "f6d/stereo/postprocess.hpp"

namespace f6d::stereo {

/// Sub-pixel interpolation of the winner.
enum class SubpixelMethod {
  None,        ///< integer disparities
  Parabola,    ///< d + (S- - S+) / (2 (S- + S+ - 2 S0))
  Equiangular  ///< d + (S- - S+) / (2 max(S- - S0, S+ - S0)) (symmetric V fit)
};

/// Parameters of SemiGlobalMatcher (costs and penalties in the cost policy's units).
struct SgmParams {
  int p1 = 10;           ///< penalty of a disparity step of 1 along a path, >= 1
  int p2 = 120;          ///< penalty of larger steps, >= p1
  int p2_gradient = 20;  ///< g of the adaptive P2' (see sgm.hpp); 0 = constant P2
  int uniqueness = 10;   ///< percent: best * 100 > second * (100 - uniqueness) rejects; 0 off
  SubpixelMethod subpixel = SubpixelMethod::Parabola;
  /// The post-processing stage (postprocess.hpp: DisparityPostprocessor) run on the matched
  /// left map with the right map. Its left-right tolerance also applies while matching:
  /// without post.median the integer winners are compared (|d_L - d_R| <=
  /// floor(lr_max_diff)), with it the filtered sub-pixel left disparity against the right one.
  PostprocessParams post;

  /// Throws InvalidArgument naming the offending parameter.
  void validate() const {
    require(p1 >= 1, "SgmParams: p1 must be >= 1, got ", p1);
    require(p2 >= p1, "SgmParams: p2 (", p2, ") must be >= p1 (", p1, ")");
    require(p2 <= 8191, "SgmParams: p2 must be <= 8191, got ", p2);
    require(p2_gradient >= 0, "SgmParams: p2_gradient must be >= 0, got ", p2_gradient);
    require(uniqueness >= 0 && uniqueness < 100, "SgmParams: uniqueness must be in [0, 100), got ",
            uniqueness);
    post.validate();
  }
};

/// Wall-clock times (ms) of the stages of the last compute().
struct SgmTimings {
  double prepare_ms = 0;    ///< cost policy preparation (census transform, MI tables)
  double aggregate_ms = 0;  ///< both passes, including cost rows, WTA and LR check
  double post_ms = 0;       ///< speckles, median, hole filling
  double total_ms = 0;
};

namespace detail {

/// Directions of pass A: (dx, dy), the previous pixel on the path being (x - dx, y - dy).
/// Pass B uses the negated directions. Index 0 is the horizontal one.
template <int Paths>
struct SgmDirections;
template <>
struct SgmDirections<4> {
  static constexpr int kCount = 2;
  static constexpr int dx[kCount] = {1, 0};
  static constexpr int dy[kCount] = {0, 1};
};
template <>
struct SgmDirections<8> {
  static constexpr int kCount = 4;
  static constexpr int dx[kCount] = {1, 0, 1, -1};
  static constexpr int dy[kCount] = {0, 1, 1, 1};
};
template <>
struct SgmDirections<16> {
  static constexpr int kCount = 8;
  static constexpr int dx[kCount] = {1, 0, 1, -1, 2, -2, 1, -1};
  static constexpr int dy[kCount] = {0, 1, 1, 1, 1, 1, 2, 2};
};

inline double msSince(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace detail

/// @brief Semi-Global Matcher (see the file comment).
/// @tparam Cost  matching-cost policy (checked by checkMatchingCost)
/// @tparam Paths 4, 8 or 16
template <class Cost, int Paths = 8>
class SemiGlobalMatcher {
  static_assert(checkMatchingCost<Cost>());
  static_assert(Paths == 4 || Paths == 8 || Paths == 16,
                "SemiGlobalMatcher: Paths must be 4, 8 or 16");

 public:
  using cost_type = typename Cost::cost_type;
  using Dirs = detail::SgmDirections<Paths>;
  static constexpr int kPaths = Paths;
  static constexpr int kDirsPerPass = Dirs::kCount;

  /// Throws InvalidArgument for bad parameters or an instruction set this build or CPU cannot
  /// run (see f6d::checkedIsa).
  explicit SemiGlobalMatcher(const SgmParams& params = {}, Cost cost = Cost(), Isa isa = bestIsa())
      : params_(params), cost_(std::move(cost)) {
    params_.validate();
    post_.setParams(params_.post);
    setIsa(isa);
  }

  /// The instruction set of the kernels (and of the cost's, when it has one).
  Isa isa() const noexcept { return isa_; }
  /// Throws InvalidArgument when `isa` is not usable here.
  void setIsa(Isa isa) {
    isa_ = checkedIsa(isa, "SemiGlobalMatcher");
    if constexpr (detail::HasSetIsa<Cost>::value) cost_.setIsa(isa_);
  }

  const SgmParams& params() const noexcept { return params_; }
  /// Throws InvalidArgument (see SgmParams::validate).
  void setParams(const SgmParams& p) {
    p.validate();
    params_ = p;
    post_.setParams(p.post);
  }
  Cost& cost() noexcept { return cost_; }
  const Cost& cost() const noexcept { return cost_; }

  /// @brief Disparity of the left image of a rectified pair.
  /// @param left, right 8-bit images of the same, non-empty size
  /// @param range       search range, range.width() == left.width()
  /// @param disparity   output (resized), 1/16 pixel, kInvalidDisparity where unmatched
  /// Throws InvalidArgument for bad input (sizes, range width, penalties that could overflow
  /// the 16-bit sums for this cost).
  void compute(ImageView<const std::uint8_t> left, ImageView<const std::uint8_t> right,
               const DisparityRange& range, DisparityImage& disparity) {
    const auto t0 = std::chrono::steady_clock::now();
    requireStereoPair(left, right, "SemiGlobalMatcher::compute");
    require(!range.empty() && range.width() == left.width(),
            "SemiGlobalMatcher::compute: the disparity range has ", range.width(),
            " columns, the images ", left.width());
    if (!team_) team_ = std::make_unique<detail::ThreadTeam>();
    timings_ = SgmTimings();
    if constexpr (kIsHierarchicalCost<Cost>) runHierarchy(left, right, range);
    computeLevel(left, right, range, disparity, true);
    timings_.total_ms = detail::msSince(t0);
  }

  /// Convenience: uniform range [dmin, dmax) for every column.
  void compute(ImageView<const std::uint8_t> left, ImageView<const std::uint8_t> right, int dmin,
               int dmax, DisparityImage& disparity) {
    requireNonEmpty(left, "SemiGlobalMatcher::compute");
    if (!uniform_cached_ || uniform_range_.width() != left.width() ||
        uniform_range_.minDisparity() != dmin || uniform_range_.maxDisparity() != dmax)
      uniform_range_ = DisparityRange::uniform(left.width(), dmin, dmax);
    uniform_cached_ = true;
    compute(left, right, uniform_range_, disparity);
  }

  /// The right image's integer disparity (x 16) from the last compute() (3x3-median filtered
  /// when SgmParams::median); kInvalidDisparity where no disparity was possible.
  const DisparityImage& rightDisparity() const noexcept { return right_disp_; }
  /// @brief Per-pixel confidence of the last compute()'s left disparity (its size): 1..255
  /// for a matched disparity, 255 * (S2 - S1) / S2 for the best aggregated sum S1 and the best
  /// S2 that is not its neighbour, halved per pixel of left-right difference (at most 3); 0
  /// where the map has no disparity or where post-processing (region voting, hole filling)
  /// gave it one: there `valid && confidence == 0` marks a filled pixel (stereo::isFilled).
  const Image<std::uint8_t>& confidence() const noexcept { return confidence_; }
  /// Stage times of the last compute().
  const SgmTimings& timings() const noexcept { return timings_; }

  /// Bytes of working memory held now (matcher and cost policy, excluding inputs/outputs).
  std::size_t workspaceBytes() const {
    std::size_t b = volume_.bytes() + post_.workspaceBytes();
    for (const auto& p : passes_) {
      b += p.paths.bytes() + p.mins.bytes();
      for (const auto& l : p.lanes)
        b += l->cost.bytes() + l->srow.bytes() + l->rc.bytes() + l->rd.bytes() + l->dint.bytes() +
             l->conf.bytes() + l->sbest.bytes() + l->p2row.bytes();
    }
    b += dummy_.bytes();
    b += std::size_t(right_disp_.view().stride() * right_disp_.height()) * 2;
    b += std::size_t(confidence_.view().stride() * confidence_.height());
    if constexpr (detail::HasWorkspaceBytes<Cost>::value) b += cost_.workspaceBytes();
    return b;
  }

  /// Bytes the matcher's own buffers need for an image size and range with `threads` threads
  /// (without the cost policy's buffers and the post-processing workspace).
  static std::size_t workspaceBytesFor(Size size, const DisparityRange& range,
                                       int threads = numThreads()) {
    Layout L;
    computeLayout(size.width, range, L);
    const std::size_t vol = std::size_t(L.row_size) * std::size_t(size.height) * 2;
    const std::size_t path_elem =
        std::is_same_v<cost_type, std::uint8_t> ? 1 : 2;  // uint8 paths when possible
    std::size_t b = vol;
    for (int pass = 0; pass < 2; ++pass) {
      const int lanes = lanesOfPass(threads, pass);
      const auto slots = std::size_t(pathSlots(size.width, lanes));
      b += slots * std::size_t(L.dp) * path_elem + slots * 2;
      b += std::size_t(lanes) * laneBytes(size.width, L);
    }
    return b;
  }

 private:
  /// Column layout of the volume and of the path slots.
  struct Layout {
    int width = 0;
    int d_base = 0;
    int dp = 0;                                ///< padded disparity count (multiple of kCostChunk)
    std::int64_t row_size = 0;                 ///< entries of one row of the volume
    std::vector<std::int32_t> sb, se, vb, ve;  ///< span and valid range per column (in k)
    std::vector<std::int64_t> off;             ///< volume offset per column
  };

  static void computeLayout(int width, const DisparityRange& range, Layout& L) {
    L.width = width;
    L.d_base = range.minDisparity();
    L.dp = (range.count() + kCostChunk - 1) / kCostChunk * kCostChunk;
    L.sb.resize(std::size_t(width));
    L.se.resize(std::size_t(width));
    L.vb.resize(std::size_t(width));
    L.ve.resize(std::size_t(width));
    L.off.resize(std::size_t(width));
    std::int64_t off = 0;
    for (int x = 0; x < width; ++x) {
      // Valid: dmin(x) <= d < dmax(x) and 0 <= x - d < width.
      const int lo = std::max(range.dmin(x), x - (width - 1)) - L.d_base;
      const int hi = std::min(range.dmax(x), x + 1) - L.d_base;
      const auto i = std::size_t(x);
      if (hi <= lo) {
        L.vb[i] = L.ve[i] = L.sb[i] = L.se[i] = 0;
      } else {
        L.vb[i] = lo;
        L.ve[i] = hi;
        L.sb[i] = lo / kCostChunk * kCostChunk;
        L.se[i] = (hi + kCostChunk - 1) / kCostChunk * kCostChunk;
      }
      L.off[i] = off;
      off += L.se[i] - L.sb[i];
    }
    L.row_size = std::max<std::int64_t>(off, kCostChunk);
  }

  static constexpr int kPrefetchColumns = 12;

  /// Row buffers of direction i (pass-A notation): the horizontal direction keeps a ring of two
  /// slots; a direction from the row above whose previous pixel is not to the left of x
  /// (dx <= 0) updates one row in place; dx > 0 alternates two rows; dy = 2 rotates three.
  static constexpr int dirRows(int i) {
    return Dirs::dy[i] == 0 ? 0 : Dirs::dy[i] == 2 ? 3 : Dirs::dx[i] > 0 ? 2 : 1;
  }
  /// Slots of all directions of one pass with `lanes` workers (each keeps its own ring of the
  /// horizontal direction).
  static std::int64_t pathSlots(int width, int lanes) {
    std::int64_t n = 0;
    for (int i = 0; i < Dirs::kCount; ++i)
      n += dirRows(i) == 0 ? 2 * lanes : dirRows(i) * std::int64_t(width);
    return n;
  }

  /// Workers of pass 0 (A) and 1 (B) for a thread count: the threads split evenly (A gets the
  /// odd one); one thread runs both passes, one after the other.
  static int lanesOfPass(int threads, int pass) {
    threads = std::max(1, threads);
    if (threads == 1) return 1;
    return pass == 0 ? (threads + 1) / 2 : threads / 2;
  }

  /// Columns a row may run ahead of the next one: the previous pixel of a path from the row
  /// above lies up to max |dx| columns ahead (2 with 16 paths), plus one.
  static constexpr int kLag = (Paths == 16 ? 2 : 1) + 1;
  /// Columns between two progress reports of a worker.
  static constexpr int kProgressBlock = 32;

  /// One worker of a pass: its rows' buffers and its progress, which the worker of the next
  /// row waits for (wavefront).
  struct Lane {
    AlignedBuffer<cost_type> cost;       ///< one cost row
    AlignedBuffer<std::uint16_t> srow;   ///< one row of complete sums (second quarter)
    AlignedBuffer<std::uint16_t> rc;     ///< right WTA: cost per reversed right column (+pads)
    AlignedBuffer<std::int16_t> rd;      ///< right WTA: disparity
    AlignedBuffer<std::int16_t> dint;    ///< left integer disparity of the row (or invalid)
    AlignedBuffer<std::uint8_t> conf;    ///< cost-curve margin of the left winner (0..255)
    AlignedBuffer<std::uint16_t> sbest;  ///< S at the left winner and its neighbours (3 per x)
    AlignedBuffer<std::uint8_t> p2row;   ///< P2' of each direction for the current row
    std::int32_t ring_sb[2] = {-1, -1}, ring_se[2] = {-1, -1};  ///< spans in the ring slots
    /// t W + c: row t of the quarter (in the worker's order) done up to c columns.
    alignas(64) std::atomic<std::int64_t> progress{0};
    char pad[64 - sizeof(std::atomic<std::int64_t>)] = {};
  };
  static std::size_t laneBytes(int width, const Layout& L) {
    return std::size_t(L.row_size) * (sizeof(cost_type) + 2) +
           std::size_t(width + 4 * kCostChunk) * 4 + std::size_t(width) * 9 +
           std::size_t(Dirs::kCount) * std::size_t(width) * 2 + 64;
  }

  /// State of one pass (A or B) that survives from its first quarter to its second.
  struct Pass {
    AlignedBuffer<std::uint8_t> paths;  ///< path slots (uint8 or uint16 entries)
    AlignedBuffer<std::uint16_t> mins;  ///< min per slot
    std::vector<std::unique_ptr<Lane>> lanes;
    int slot_lanes = 0;  ///< lanes the slots were laid out for
    bool initialised = false;
    bool initialised_bytes = false;
  };

  void setupLayout(int width, int height, const DisparityRange& range) {
    const bool same = width == width_ && range == layout_range_;
    if (!same) {
      computeLayout(width, range, layout_);
      layout_range_ = range;
      cost_layout_.width = width;
      cost_layout_.d_base = layout_.d_base;
      cost_layout_.span_begin = layout_.sb.data();
      cost_layout_.span_end = layout_.se.data();
      cost_layout_.valid_begin = layout_.vb.data();
      cost_layout_.valid_end = layout_.ve.data();
      cost_layout_.offset = layout_.off.data();
      cost_layout_.row_size = layout_.row_size;
      for (auto& p : passes_) p.initialised = false;
    }
    width_ = width;
    height_ = height;
    const std::size_t vol = std::size_t(layout_.row_size) * std::size_t(height);
    if (volume_.capacity() < vol) {
      volume_.reserve(vol);
      detail::adviseHugePages(volume_.data(), volume_.bytes());
    }
    for (int pass = 0; pass < 2; ++pass) {
      Pass& p = passes_[std::size_t(pass)];
      const auto lanes = std::size_t(lanesOfPass(threads_, pass));
      while (p.lanes.size() < lanes) p.lanes.push_back(std::make_unique<Lane>());
      for (std::size_t i = 0; i < lanes; ++i) {
        Lane& l = *p.lanes[i];
        l.cost.reserve(std::size_t(layout_.row_size));
        l.srow.reserve(std::size_t(layout_.row_size));
        l.rc.reserve(std::size_t(width + 4 * kCostChunk));
        l.rd.reserve(std::size_t(width + 4 * kCostChunk));
        l.dint.reserve(std::size_t(width));
        l.conf.reserve(std::size_t(width));
        l.sbest.reserve(3 * std::size_t(width));
        l.p2row.reserve(std::size_t(Dirs::kCount) * std::size_t(width) * 2 + 64);
      }
    }
  }

  /// Path buffers for the path type chosen by compute(): all slots "infinite" whenever the
  /// layout or the path type changed (entries outside a column's span are never written).
  void setupPaths() {
    const std::size_t elem = path_bytes_ ? 1 : 2;
    for (int pass = 0; pass < 2; ++pass) {
      Pass& p = passes_[std::size_t(pass)];
      const int lanes = lanesOfPass(threads_, pass);
      const std::size_t slots = std::size_t(pathSlots(width_, lanes));
      const std::size_t bytes = slots * std::size_t(layout_.dp) * elem;
      if (p.paths.capacity() < bytes || p.initialised_bytes != path_bytes_ || p.slot_lanes != lanes)
        p.initialised = false;
      p.paths.reserve(bytes);
      p.mins.reserve(slots);
      if (!p.initialised) {
        std::memset(p.paths.data(), 0xFF, bytes);
        for (auto& l : p.lanes) {
          l->ring_sb[0] = l->ring_sb[1] = -1;
          l->ring_se[0] = l->ring_se[1] = -1;
        }
        p.initialised = true;
        p.initialised_bytes = path_bytes_;
        p.slot_lanes = lanes;
      }
    }
    const std::size_t dummy = (std::size_t(layout_.dp) + 2 * kCostChunk) * elem;
    if (dummy_.capacity() < dummy || dummy_filled_ < dummy) {
      dummy_.reserve(dummy);
      std::memset(dummy_.data(), 0xFF, dummy);
      dummy_filled_ = dummy;
    }
  }

  /// One matching at one resolution. final: the full-resolution result (median and hole
  /// filling are applied only there).
  void computeLevel(ImageView<const std::uint8_t> left, ImageView<const std::uint8_t> right,
                    const DisparityRange& range, DisparityImage& disparity, bool final) {
    const auto t0 = std::chrono::steady_clock::now();
    threads_ = std::max(1, numThreads());
    if constexpr (detail::HasSetDisparityRange<Cost>::value) cost_.setDisparityRange(range);
    if constexpr (detail::HasTeamPrepare<Cost>::value)
      cost_.prepare(left, right, *team_, threads_);
    else
      cost_.prepare(left, right);
    const int max_cost = cost_.maxCost();
    require(max_cost >= 0 && max_cost <= kMaxPolicyCost, "SemiGlobalMatcher: cost '", Cost::kName,
            "' reports maxCost ", max_cost, " outside [0, ", kMaxPolicyCost, "]");
    require(long(Paths) * (max_cost + params_.p2) <= 65534L, "SgmParams: p2 = ", params_.p2,
            " with ", Paths, " paths and maximal cost ", max_cost,
            " could overflow the 16-bit sums; need paths * (max cost + p2) <= 65534");
    timings_.prepare_ms += detail::msSince(t0);

    const auto t1 = std::chrono::steady_clock::now();
    setupLayout(left.width(), left.height(), range);
    left_ = left;
    disparity.resize(width_, height_);
    right_disp_.resize(width_, height_);
    confidence_.resize(width_, height_);
    for (int i = 0; i < 256; ++i) {
      const int g = params_.p2_gradient;
      const int v = g > 0 ? std::max(params_.p1, params_.p2 * g / (g + i)) : params_.p2;
      p2_lut_[std::size_t(i)] = std::uint16_t(v);
      p2_lut8_[std::size_t(i)] = std::uint8_t(std::min(v, 255));
    }
    out_ = &disparity;
    // uint8 path costs when they cannot exceed 254 (census: max cost <= 64, P2 <= 190).
    const bool bytes = std::is_same_v<cost_type, std::uint8_t> && max_cost + params_.p2 <= 254;
    path_bytes_ = bytes;
    s_inf_ = bytes ? std::uint16_t(Paths * 255) : detail::kInfCost;
    setupPaths();
    const int h2 = height_ / 2;
    auto quarter = [&](int q, int lane, int lanes) {
      if (bytes) {
        if constexpr (std::is_same_v<cost_type, std::uint8_t>)
          runQuarter<std::uint8_t>(q, h2, lane, lanes);
      } else {
        runQuarter<std::uint16_t>(q, h2, lane, lanes);
      }
    };
    // Phase 1: pass A on the top half (rows in wavefront over its workers), pass B on the
    // bottom half; phase 2: A on the bottom half, B on the top half. The barrier between them
    // is the end of the first runEach(). One thread runs the four quarters in sequence.
    const int la = lanesOfPass(threads_, 0), lb = lanesOfPass(threads_, 1);
    for (int phase = 0; phase < 2; ++phase) {
      for (auto& p : passes_)
        for (auto& l : p.lanes) l->progress.store(0, std::memory_order_relaxed);
      abort_.store(false, std::memory_order_relaxed);
      auto work = [&](int i) {
        try {
          if (threads_ == 1) {
            quarter(2 * phase, 0, 1);
            quarter(2 * phase + 1, 0, 1);
          } else if (i < la) {
            quarter(2 * phase, i, la);
          } else {
            quarter(2 * phase + 1, i - la, lb);
          }
        } catch (...) {
          abort_.store(true, std::memory_order_release);  // the other workers stop waiting
          throw;
        }
      };
      team_->runEach(threads_ == 1 ? 1 : la + lb, work);
    }
    timings_.aggregate_ms += detail::msSince(t1);

    const auto t2 = std::chrono::steady_clock::now();
    post_.apply(
        disparity, &right_disp_, left_,
        final ? DisparityPostprocessor::Steps::kAll : DisparityPostprocessor::Steps::kFilter,
        team_.get(), threads_, &confidence_);
    timings_.post_ms += detail::msSince(t2);
  }

  /// Coarse-to-fine learning of a hierarchical cost (see cost/mutual_information.hpp): leaves
  /// the cost with the table for the full resolution.
  void runHierarchy(ImageView<const std::uint8_t> left, ImageView<const std::uint8_t> right,
                    const DisparityRange& range) {
    const int L = cost_.levels();
    const int iters = cost_.coarseIterations();
    if (pyr_left_.size() < std::size_t(L + 1)) {
      pyr_left_.resize(std::size_t(L + 1));
      pyr_right_.resize(std::size_t(L + 1));
      level_disp_.resize(std::size_t(L + 1));
      level_ranges_.resize(std::size_t(L + 1));
    }
    if (!(range == hier_range_) || hier_levels_ != L) {
      for (int l = 1; l <= L; ++l) level_ranges_[std::size_t(l)] = downscaleRange(range, l);
      hier_range_ = range;
      hier_levels_ = L;
    }
    auto img = [&](std::vector<Image<std::uint8_t>>& pyr, ImageView<const std::uint8_t> base,
                   int l) { return l == 0 ? base : pyr[std::size_t(l)].view(); };
    for (int l = 1; l <= L; ++l) {
      const Size s = pyrDownSize(img(pyr_left_, left, l - 1).size());
      pyr_left_[std::size_t(l)].resize(s);
      pyr_right_[std::size_t(l)].resize(s);
      pyrDown(img(pyr_left_, left, l - 1), pyr_left_[std::size_t(l)].view());
      pyrDown(img(pyr_right_, right, l - 1), pyr_right_[std::size_t(l)].view());
    }
    auto rangeAt = [&](int l) -> const DisparityRange& {
      return l == 0 ? range : level_ranges_[std::size_t(l)];
    };
    // Coarsest level: random start, then iterations of match and re-estimation.
    cost_.setRandomPrior(img(pyr_left_, left, L), img(pyr_right_, right, L), rangeAt(L));
    DisparityImage& dl = level_disp_[std::size_t(L)];
    for (int it = 0; it < iters; ++it) {
      if (L == 0 && it == iters - 1) return;  // the final matching is the caller's
      computeLevel(img(pyr_left_, left, L), img(pyr_right_, right, L), rangeAt(L), dl, false);
      if (it + 1 < iters || L == 0)
        cost_.setDisparityPrior(img(pyr_left_, left, L), img(pyr_right_, right, L), dl);
    }
    // Finer levels: table from the upsampled disparity of the level below, then match.
    for (int l = L - 1; l >= 0; --l) {
      const DisparityImage& coarse = level_disp_[std::size_t(l + 1)];
      DisparityImage& fine = level_disp_[std::size_t(l)];
      const ImageView<const std::uint8_t> li = img(pyr_left_, left, l),
                                          ri = img(pyr_right_, right, l);
      fine.resize(li.width(), li.height());
      for (int y = 0; y < fine.height(); ++y) {
        const std::int16_t* c = coarse.row(std::min(y / 2, coarse.height() - 1));
        std::int16_t* f = fine.row(y);
        for (int x = 0; x < fine.width(); ++x) {
          const std::int16_t v = c[std::min(x / 2, coarse.width() - 1)];
          f[x] = v == kInvalidDisparity ? kInvalidDisparity : std::int16_t(2 * v);
        }
      }
      cost_.setDisparityPrior(li, ri, fine);
      if (l > 0) computeLevel(li, ri, rangeAt(l), fine, false);
    }
  }

  /// The range of level l (images halved l times): each column covers the union of the
  /// level-0 columns it spans, divided by 2^l (outwards), plus one disparity of margin.
  static DisparityRange downscaleRange(const DisparityRange& r, int l) {
    const int f = 1 << l;
    int w = r.width();
    for (int i = 0; i < l; ++i) w = (w + 1) / 2;
    std::vector<int> lo(static_cast<std::size_t>(w)), hi(static_cast<std::size_t>(w));
    auto floorDiv = [](int a, int b) { return a >= 0 ? a / b : -((-a + b - 1) / b); };
    for (int x = 0; x < w; ++x) {
      const int x0 = std::max(0, x * f - f / 2), x1 = std::min(r.width() - 1, x * f + f / 2);
      int mn = r.dmin(std::min(x0, r.width() - 1)), mx = r.dmax(std::min(x0, r.width() - 1));
      for (int c = x0; c <= x1; ++c) {
        mn = std::min(mn, r.dmin(c));
        mx = std::max(mx, r.dmax(c));
      }
      lo[std::size_t(x)] = floorDiv(mn, f);
      hi[std::size_t(x)] = std::max(-floorDiv(-mx, f) + 1, lo[std::size_t(x)] + 1);
    }
    return DisparityRange::perColumn(std::move(lo), std::move(hi));
  }

  template <class PathT>
  void runQuarter(int q, int h2, int lane, int lanes) {
    switch (q) {
      case 0:
        runPass<false, PathT>(passes_[0], lane, lanes, +1, 0, h2);
        break;
      case 1:
        runPass<false, PathT>(passes_[1], lane, lanes, -1, h2, height_);
        break;
      case 2:
        runPass<true, PathT>(passes_[0], lane, lanes, +1, h2, height_);
        break;
      default:
        runPass<true, PathT>(passes_[1], lane, lanes, -1, 0, h2);
        break;
    }
  }

  /// Waits until `pred` reports at least `need`; false when another worker failed.
  bool waitFor(const Lane& pred, std::int64_t need, std::int64_t& known) const {
    for (int spins = 0;; ++spins) {
      known = pred.progress.load(std::memory_order_acquire);
      if (known >= need) return true;
      if (abort_.load(std::memory_order_acquire)) return false;
      if (spins < 64) {
#if F6D_X86_64
        _mm_pause();
#endif
      } else {
        std::this_thread::yield();
      }
    }
  }

  /// Runs one quarter: pass with sign s over rows [y0, y1) (s = +1 ascending, -1 descending),
  /// the rows t = lane, lane + lanes, ... (in pass order) of it by this worker. A row waits
  /// for the row before it (another worker's) to be kLag columns ahead, so every path value
  /// is computed from the same inputs as by one thread: the output does not depend on the
  /// number of workers. kSecond: the sums of the other pass are in the volume; complete them
  /// and finish the rows.
  template <bool kSecond, class PathT>
  void runPass(Pass& P, int lane, int lanes, int s, int y0, int y1) {
    Lane& Q = *P.lanes[std::size_t(lane)];
    const Lane& pred = *P.lanes[std::size_t((lane + lanes - 1) % lanes)];
    const int W = width_;
    constexpr int ND = Dirs::kCount;
    const Layout& L = layout_;
    const std::size_t dp = std::size_t(L.dp);
    PathT* paths = reinterpret_cast<PathT*>(P.paths.data());
    // Slot bases per direction.
    std::int64_t base[ND];
    int rows[ND];
    {
      std::int64_t b = 0;
      for (int i = 0; i < ND; ++i) {
        rows[i] = dirRows(i);
        base[i] = b;
        b += rows[i] == 0 ? 2 * lanes : rows[i] * std::int64_t(W);
      }
    }
    using Kernels = detail::SgmKernels<ND, cost_type, PathT>;
    const Kernels K = Kernels::forIsa(isa_);
    const auto aggregate = kSecond ? K.aggregate : K.aggregate_stream;
    detail::ColumnArgs<ND, cost_type, PathT> a;
    a.p1 = PathT(params_.p1);
    const PathT* dummy = reinterpret_cast<const PathT*>(dummy_.data()) + kCostChunk;
    constexpr PathT inf = detail::kPathInf<PathT>;
    std::int64_t cur_row[ND] = {}, prev_row[ND] = {}, cslot[ND] = {};
    bool prev_row_ok[ND];
    const std::uint8_t* prev_img[ND];
    std::int64_t known = 0;  // the last progress read of the previous row's worker
    for (int t = lane; t < y1 - y0; t += lanes) {
      const int y = s > 0 ? y0 + t : y1 - 1 - t;
      const std::int64_t row0 = std::int64_t(t) * W;  // this row's progress origin
      cost_.costRow(y, cost_layout_, Q.cost.data());
      const std::uint8_t* img = left_.row(y);
      std::uint16_t* vol_row = volume_.data() + std::size_t(y) * std::size_t(L.row_size);
      // First quarter: partial sums straight into the volume (non-temporal stores); second:
      // complete sums into a cache-resident row buffer for the winner-takes-all.
      std::uint16_t* out_sums = kSecond ? Q.srow.data() : vol_row;
      for (int i = 0; i < ND; ++i) {
        const int py = y - s * Dirs::dy[i];
        prev_row_ok[i] = py >= 0 && py < height_;
        prev_img[i] = prev_row_ok[i] ? left_.row(py) : img;
        if (rows[i] > 0) {
          cur_row[i] = base[i] + std::int64_t(y % rows[i]) * W;
          prev_row[i] = base[i] + std::int64_t(((py % rows[i]) + rows[i]) % rows[i]) * W;
        }
      }
      // P2' of every direction for the whole row (vectorised look-up where possible).
      PathT* p2row = reinterpret_cast<PathT*>(Q.p2row.data());
      const PathT* lut;
      if constexpr (std::is_same_v<PathT, std::uint8_t>)
        lut = p2_lut8_.data();
      else
        lut = p2_lut_.data();
      const bool adaptive = params_.p2_gradient > 0;
      if (adaptive)
        for (int i = 0; i < ND; ++i) {
          if (!prev_row_ok[i]) continue;
          // previous pixel of column x: x - s dx; valid columns x in [x0, x1)
          const int off = -s * Dirs::dx[i];
          const int x0 = std::max(0, -off), x1 = std::min(W, W - off);
          if (x1 > x0)
            K.p2_run(img + x0, prev_img[i] + x0 + off, lut,
                     p2row + std::size_t(i) * std::size_t(W) + x0, x1 - x0);
        }
      bool prev_col_empty = true;  // horizontal direction: no previous column yet
      for (int xi = 0; xi < W; ++xi) {
        if (lanes > 1) {
          if (xi % kProgressBlock == 0 && xi > 0)
            Q.progress.store(row0 + xi, std::memory_order_release);
          // The previous row (another worker's; t = 0 follows the last quarter, complete).
          const std::int64_t need = row0 - W + std::min(W, xi + kLag);
          if (t > 0 && known < need && !waitFor(pred, need, known)) return;
        }
        const int x = s > 0 ? xi : W - 1 - xi;
        const auto ux = std::size_t(x);
        const int sb = L.sb[ux], se = L.se[ux];
        if (se <= sb) {
          // Empty column: its row slots stay "infinite" (never written).
          for (int i = 1; i < ND; ++i) P.mins[std::size_t(cur_row[i]) + ux] = inf;
          prev_col_empty = true;
          if constexpr (kSecond) Q.dint[ux] = kInvalidDisparity;
          continue;
        }
        for (int i = 0; i < ND; ++i) {
          const int px = x - s * Dirs::dx[i];
          std::int64_t cs, ps = -1;
          if (rows[i] == 0) {
            const int r = xi & 1;
            cs = base[i] + 2 * lane + r;
            if (!prev_col_empty) ps = base[i] + 2 * lane + (r ^ 1);
            // A ring slot that held another span: clear it (its stale entries outside the new
            // span would be read as neighbours by the next column).
            if (Q.ring_sb[r] != sb || Q.ring_se[r] != se) {
              std::fill(paths + std::size_t(cs) * dp, paths + std::size_t(cs + 1) * dp, inf);
              Q.ring_sb[r] = sb;
              Q.ring_se[r] = se;
            }
          } else {
            cs = cur_row[i] + x;
            if (prev_row_ok[i] && px >= 0 && px < W) ps = prev_row[i] + px;
          }
          if (ps >= 0) {
            a.prev[i] = paths + std::size_t(ps) * dp + sb;
            a.prev_min[i] = PathT(P.mins[std::size_t(ps)]);
            a.p2[i] = adaptive ? p2row[std::size_t(i) * std::size_t(W) + ux] : PathT(params_.p2);
          } else {
            a.prev[i] = dummy + sb;
            a.prev_min[i] = inf;
            a.p2[i] = PathT(params_.p2);
          }
          a.cur[i] = paths + std::size_t(cs) * dp + sb;
          cslot[i] = cs;
        }
        if constexpr (kSecond) {
          // The partial sums come from memory (the volume is far larger than the caches):
          // prefetch a few columns ahead.
          const int xa = x + s * kPrefetchColumns;
          if (xa >= 0 && xa < W) {
            const std::uint16_t* pa = vol_row + L.off[std::size_t(xa)];
            const int na = L.se[std::size_t(xa)] - L.sb[std::size_t(xa)];
            for (int k = 0; k < na; k += 32) detail::prefetch(pa + k);
          }
        }
        a.cost = Q.cost.data() + L.off[ux];
        a.n = se - sb;
        a.vb = L.vb[ux] - sb;
        a.ve = L.ve[ux] - sb;
        a.lo_edge = sb == 0;
        a.hi_edge = se == L.dp;
        a.s_in = kSecond ? vol_row + L.off[ux] : nullptr;
        a.s_out = out_sums + L.off[ux];
        aggregate(a);
        for (int i = 0; i < ND; ++i) P.mins[std::size_t(cslot[i])] = a.cur_min[i];
        prev_col_empty = false;
        if constexpr (kSecond) leftWinner(K.wta, Q, x, a.s_out, a.n, a.vb, a.ve, a.s_min);
      }
      if (lanes > 1) Q.progress.store(row0 + W, std::memory_order_release);
      if constexpr (kSecond) finishRow(K.wta_right, Q, y);
    }
    if constexpr (!kSecond) detail::storeFence();
  }

  /// Left winner of column x (sums s of its span): integer disparity or invalid, and the sums
  /// for the sub-pixel fit.
  template <class Wta>
  void leftWinner(Wta wta, Lane& P, int x, const std::uint16_t* s, int n, int vb, int ve,
                  std::uint16_t s_min) {
    const auto ux = std::size_t(x);
    const detail::WtaResult r = wta(s, n, vb, ve, s_min);
    // Written with selects rather than early returns: validity is data dependent and would
    // mispredict.
    const long u = params_.uniqueness;
    const bool ambiguous =
        u > 0 && r.s_second<s_inf_&& long(r.s_best) * 100> long(r.s_second) * (100 - u);
    const bool ok = r.best >= 0 && !ambiguous;
    const int k = std::max(r.best, 0);  // lane within the span
    P.dint[ux] = ok ? std::int16_t(layout_.d_base + layout_.sb[ux] + k) : kInvalidDisparity;
    // Margin of the cost curve: 255 (S2 - S1) / S2, 255 without a second minimum.
    const unsigned s1 = r.s_best, s2 = r.s_second;
    P.conf[ux] = std::uint8_t(s2 >= s_inf_ ? 255u : s2 > s1 ? 255u * (s2 - s1) / s2 : 0u);
    const std::uint16_t sm = s[std::max(k - 1, 0)], sp = s[std::min(k + 1, n - 1)];
    P.sbest[3 * ux + 0] = k - 1 >= vb ? sm : detail::kInfCost;
    P.sbest[3 * ux + 1] = s[k];
    P.sbest[3 * ux + 2] = k + 1 < ve ? sp : detail::kInfCost;
  }

  /// Right WTA of the row, left-right check, sub-pixel refinement; writes the output rows.
  template <class WtaRight>
  void finishRow(WtaRight wta_right, Lane& P, int y) {
    const int W = width_;
    const Layout& L = layout_;
    std::uint16_t* rc = P.rc.data() + 2 * kCostChunk;
    std::int16_t* rd = P.rd.data() + 2 * kCostChunk;
    std::fill(P.rc.data(), P.rc.data() + W + 4 * kCostChunk, detail::kInfCost);
    std::fill(P.rd.data(), P.rd.data() + W + 4 * kCostChunk, kInvalidDisparity);
    detail::RowSpans spans{W, L.d_base, L.sb.data(), L.se.data(), L.off.data()};
    wta_right(P.srow.data(), spans, rc, rd);
    std::int16_t* dr_out = right_disp_.row(y);
    for (int xr = 0; xr < W; ++xr) {
      const int j = W - 1 - xr;
      dr_out[xr] = rc[j] >= s_inf_ ? kInvalidDisparity : std::int16_t(rd[j] * kDisparityScale);
    }
    std::int16_t* out = out_->row(y);
    std::uint8_t* conf_out = confidence_.row(y);
    // With the median the check runs after filtering (computeLevel); else here, on integers.
    const PostprocessParams& pp = params_.post;
    const int lr = pp.median || pp.lr_max_diff < 0 ? -1 : int(pp.lr_max_diff);
    for (int x = 0; x < W; ++x) {
      // Selects instead of branches (validity is data dependent).
      const auto ux = std::size_t(x);
      const int d = P.dint[ux];
      const bool valid = d != kInvalidDisparity;
      const int xr = x - d;
      const bool inside = valid && xr >= 0 && xr < W;
      const int j = inside ? W - 1 - xr : 0;
      const bool consistent =
          lr < 0 || (inside && rc[j] < s_inf_ && std::abs(int(rd[j]) - d) <= lr);
      const int sub = subpixelOffset(P.sbest[3 * ux], P.sbest[3 * ux + 1], P.sbest[3 * ux + 2]);
      out[x] = valid && consistent ? std::int16_t(d * kDisparityScale + sub) : kInvalidDisparity;
      // Confidence: the margin, halved per pixel of left-right difference (3 without a right
      // disparity), at least 1 for a disparity.
      const int lr_diff = inside && rc[j] < s_inf_ ? std::min(std::abs(int(rd[j]) - d), 3) : 3;
      conf_out[x] = valid && consistent ? std::uint8_t(std::max(P.conf[ux] >> lr_diff, 1)) : 0;
    }
  }

  /// Sub-pixel offset in 1/16 pixel from the sums at d - 1, d, d + 1 (0xFFFF: not available).
  int subpixelOffset(int sm, int s0, int sp) const {
    if (params_.subpixel == SubpixelMethod::None || sm == detail::kInfCost ||
        sp == detail::kInfCost)
      return 0;
    const int num = sm - sp;
    int den;
    if (params_.subpixel == SubpixelMethod::Parabola)
      den = 2 * (sm + sp - 2 * s0);
    else
      den = 2 * std::max(sm - s0, sp - s0);
    if (den <= 0) return 0;
    // round(16 num / den), halves away from zero; |result| <= 8.
    const int q = (2 * kDisparityScale * num + (num >= 0 ? den : -den)) / (2 * den);
    return std::clamp(q, -kDisparityScale / 2, kDisparityScale / 2);
  }

  SgmParams params_;
  Cost cost_;
  Isa isa_ = Isa::Scalar;
  SgmTimings timings_;
  int width_ = 0, height_ = 0;
  Layout layout_;
  DisparityRange layout_range_;
  CostRowLayout cost_layout_;
  AlignedBuffer<std::uint16_t> volume_;
  AlignedBuffer<std::uint8_t> dummy_;
  std::size_t dummy_filled_ = 0;
  bool path_bytes_ = true;
  std::uint16_t s_inf_ = detail::kInfCost;

  std::array<Pass, 2> passes_;
  std::array<std::uint16_t, 256> p2_lut_{};
  std::array<std::uint8_t, 256> p2_lut8_{};
  ImageView<const std::uint8_t> left_;
  DisparityImage* out_ = nullptr;
  DisparityImage right_disp_;
  Image<std::uint8_t> confidence_;
  DisparityPostprocessor post_;  ///< the post-processing stage (params_.post)
  std::unique_ptr<detail::ThreadTeam> team_;
  int threads_ = 1;                 ///< threads of the current compute()
  std::atomic<bool> abort_{false};  ///< a worker failed: the others stop waiting
  // Hierarchical costs: image pyramids, per-level disparities and ranges.
  std::vector<Image<std::uint8_t>> pyr_left_, pyr_right_;
  std::vector<DisparityImage> level_disp_;
  std::vector<DisparityRange> level_ranges_;
  DisparityRange hier_range_;
  int hier_levels_ = -1;
  DisparityRange uniform_range_;
  bool uniform_cached_ = false;
};

}  // namespace f6d::stereo
