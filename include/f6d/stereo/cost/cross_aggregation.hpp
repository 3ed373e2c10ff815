#pragma once
/// @file
/// @brief Cross-based cost aggregation (Zhang, Lu, Lafruit 2009, "Cross-based local stereo
/// matching using orthogonal integral images"; the support regions of AD-Census, Mei et al.
/// 2011, Section 2.2) as a wrapper around any matching-cost policy, so that the SGM runs on
/// aggregated costs.
///
/// `CrossAggregatedCost<Base>` is itself a policy of the matching-cost concept
/// (cost/concept.hpp) with Base's cost_type and Base's maxCost() (so the SGM penalties keep
/// their meaning).
///
/// Support regions (from the LEFT image only). Every pixel p gets four arms (left, right, up,
/// down). The left arm covers q = p - (s, 0) for s = 1, 2, ... while (Mei 2011, Eq. 3)
///   1. |I(q) - I(p)| < tau1 and |I(q) - I(q + (1, 0))| < tau1 (q + (1, 0): the pixel before q
///      on the arm),
///   2. s < L1, and q inside the image,
///   3. |I(q) - I(p)| < tau2 when s > L2;
/// the other arms likewise. hl, hr, up, dn are the arm lengths (pixels, each <= L1 - 1).
///
/// Aggregation of one iteration, at every disparity d (C: the costs of the previous iteration):
///   horizontal-then-vertical (even iterations): the support of p is the union of the
///   horizontal segments [x_q - hl(q), x_q + hr(q)] of the pixels q of p's vertical segment
///   [y - up(p), y + dn(p)];
///   vertical-then-horizontal (odd iterations): the union of the vertical segments of the
///   pixels of p's horizontal segment.
///   C'(p, d) = floor((sum_{q in U(p)} C(q, d) + floor(n(p) / 2)) / n(p)), n(p) = |U(p)|.
/// Both are computed in O(1) per entry with the orthogonal integral images of Zhang 2009
/// (per-row prefix sums along x, per-column prefix sums along y, kept in a ring of 2 L1 rows).
///
/// Fixed point: the costs are carried between iterations as uint16 with F fraction bits
/// (F = 8 for uint8 base costs, 4 for uint16 base costs: maxCost() << F <= 65535), sums in
/// uint32 (exact: differences of wrapping prefix sums, the true sums are < 2^30 for L1 <= 64),
/// the division by n(p) by an exact reciprocal multiplication (m = ceil(2^44 / n), 64-bit
/// product; exact because numerator * (m n - 2^44) < 2^44). The final cost is
/// (C + 2^(F-1)) >> F, in [0, maxCost()]. All integer: the result is exact (tested against a
/// brute-force enumeration of the supports) and identical for any thread count.
///
/// Disparities outside the image. At disparity d the entries with x - d outside [0, W) have no
/// base cost; they take the cost of the nearest column with one (x clamped to [d, W - 1 + d]),
/// maxCost() where no column has one. Their aggregated values are never used by the SGM (its
/// layout marks them invalid), but they take part in the supports of valid neighbours.
///
/// Disparity range. The wrapper aggregates over the whole bounding interval
/// [range.minDisparity(), range.maxDisparity()) of the range it is given by
/// setDisparityRange() (an optional member of the concept that SemiGlobalMatcher calls before
/// every prepare()). costRow() writes maxCost() for disparities outside that interval.
///
/// Memory: the aggregated volume is W x H x D' x 2 bytes (D' = D rounded up to 16; uint16
/// fixed point), plus a ring of 2 L1 rows of uint32 prefix sums, 2 L1 x W x D' x 4 bytes,
/// plus Base's own buffers. Middlebury (450 x 375, 64 disparities): 21.6 MB + 7.8 MB; the
/// 1628 x 400 x 128 real-time path would need 167 MB + 56 MB more and keeps plain census.
/// No allocation once image size, range and L1 stop growing.
///
/// Threading: prepare() uses the team's threads (team form; Base's team form is used when it
/// has one): the base costs are filled by bands of rows, the aggregation by slices of 16
/// disparities, one per thread, with identical results for any thread count. costRow() is const and
/// re-entrant (it only reads the volume). prepare() is not synchronised with costRow().

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <type_traits>
#include <utility>
#include <vector>

#include "f6d/core/error.hpp"
#include "f6d/core/memory.hpp"
#include "f6d/core/thread_team.hpp"
#include "f6d/image/image.hpp"
#include "f6d/stereo/cost/concept.hpp"
#include "f6d/stereo/cost/policy_base.hpp"
#include "f6d/stereo/disparity.hpp"

namespace f6d::stereo {

/// Parameters of CrossAggregatedCost; defaults: Mei et al. 2011 (Section 4, at Middlebury
/// resolution). f6d's `accurate` preset (accuratePreset()) uses arms of at most 17 pixels
/// across and 5 up and down, with stricter intensity limits: long vertical arms and many
/// iterations assume fronto-parallel surfaces and fail on surfaces slanted in v, such as the
/// road (docs/stereo.md, "Choice of parameters").
struct CrossAggregationParams {
  int l1 = 34;         ///< L1: arm pixels at distance s < L1, 2..64
  int l2 = 17;         ///< L2: beyond it the stricter tau2 applies, 1..L1
  int tau1 = 20;       ///< intensity limit of the arms (grey levels), 1..255
  int tau2 = 6;        ///< intensity limit beyond L2, 1..tau1
  int iterations = 4;  ///< aggregation iterations (H-V, V-H, H-V, ...), 0..16 (0: Base)
  /// Longest vertical arm (pixels at distance s < vertical_l1), 2..l1; 0: l1. Shorter
  /// vertical arms keep the support off the disparity gradient of surfaces slanted in v
  /// (the road: its disparity grows down the image, constant along rows).
  int vertical_l1 = 0;

  /// The supports of f6d's `accurate` preset: L1 17, L2 9, tau1 12, tau2 4, 2 iterations,
  /// vertical arms below 5 pixels. Chosen jointly on Middlebury v2 and on the two rendered
  /// intersection sets (fisheye-rectified and rendered through the virtual rig), where it
  /// beats the former L1 9, L2 5, tau1 20, tau2 6 on all three (docs/stereo.md).
  static CrossAggregationParams accuratePreset() {
    CrossAggregationParams p;
    p.l1 = 17;
    p.l2 = 9;
    p.tau1 = 12;
    p.tau2 = 4;
    p.iterations = 2;
    p.vertical_l1 = 5;
    return p;
  }

  /// Throws InvalidArgument naming the offending parameter.
  void validate() const {
    require(l1 >= 2 && l1 <= 64, "CrossAggregationParams: l1 must be in [2, 64], got ", l1);
    require(l2 >= 1 && l2 <= l1, "CrossAggregationParams: l2 must be in [1, l1 = ", l1, "], got ",
            l2);
    require(tau1 >= 1 && tau1 <= 255, "CrossAggregationParams: tau1 must be in [1, 255], got ",
            tau1);
    require(tau2 >= 1 && tau2 <= tau1, "CrossAggregationParams: tau2 must be in [1, tau1 = ", tau1,
            "], got ", tau2);
    require(iterations >= 0 && iterations <= 16,
            "CrossAggregationParams: iterations must be in [0, 16], got ", iterations);
    require(vertical_l1 == 0 || (vertical_l1 >= 2 && vertical_l1 <= l1),
            "CrossAggregationParams: vertical_l1 must be 0 or in [2, l1 = ", l1, "], got ",
            vertical_l1);
  }
};

namespace detail {

/// Arm lengths of every pixel of `img` by Mei's rules (see cross_aggregation.hpp), into four
/// planes of w x h bytes: left, right, up, down.
inline void crossArms(ImageView<const std::uint8_t> img, const CrossAggregationParams& p,
                      std::uint8_t* arms) {
  const int w = img.width(), h = img.height();
  const std::size_t plane = std::size_t(w) * std::size_t(h);
  const std::ptrdiff_t stride = img.stride();
  const int l1v = p.vertical_l1 > 0 ? p.vertical_l1 : p.l1;
  auto arm = [&](const std::uint8_t* c, std::ptrdiff_t step, int room, int l1) {
    const int v = *c, lim = std::min(room, l1 - 1);
    int s = 1;
    for (; s <= lim; ++s) {
      const int q = c[step * s], prev = c[step * (s - 1)];
      const int dq = std::abs(q - v);
      if (dq >= p.tau1 || std::abs(q - prev) >= p.tau1 || (s > p.l2 && dq >= p.tau2)) break;
    }
    return std::uint8_t(s - 1);
  };
  for (int y = 0; y < h; ++y) {
    const std::uint8_t* row = img.row(y);
    const std::size_t o = std::size_t(y) * std::size_t(w);
    for (int x = 0; x < w; ++x) {
      arms[o + std::size_t(x)] = arm(row + x, -1, x, p.l1);
      arms[plane + o + std::size_t(x)] = arm(row + x, 1, w - 1 - x, p.l1);
      arms[2 * plane + o + std::size_t(x)] = arm(row + x, -stride, y, l1v);
      arms[3 * plane + o + std::size_t(x)] = arm(row + x, stride, h - 1 - y, l1v);
    }
  }
}

}  // namespace detail

/// @brief Cross-based aggregation of the costs of Base (see the file comment).
/// @tparam Base a (non-hierarchical) matching-cost policy
template <class Base>
class CrossAggregatedCost : public CostWrapper<CrossAggregatedCost<Base>, Base> {
  static_assert(!kIsHierarchicalCost<Base>,
                "CrossAggregatedCost: hierarchical base costs are not supported");
  using Wrapper = CostWrapper<CrossAggregatedCost<Base>, Base>;
  using Wrapper::base_;

 public:
  using typename Wrapper::cost_type;
  static constexpr const char* kName = "cross-aggregated";
  /// Fraction bits of the fixed-point volume.
  static constexpr int kFracBits = std::is_same_v<cost_type, std::uint8_t> ? 8 : 4;

  /// Throws InvalidArgument for bad parameters.
  explicit CrossAggregatedCost(CrossAggregationParams p = {}, Base base = Base())
      : Wrapper(std::move(base)), params_(checked(p)) {}

  /// Copies the configuration (parameters, Base, disparity interval), not the workspaces: a
  /// copy must be prepared before costRow(), like a new object. Needs a copyable Base.
  CrossAggregatedCost(const CrossAggregatedCost& o)
      : Wrapper(o.base_), params_(o.params_), d0_(o.d0_), d1_(o.d1_) {}
  CrossAggregatedCost& operator=(const CrossAggregatedCost& o) {
    if (this != &o) {
      params_ = o.params_;
      base_ = o.base_;
      d0_ = o.d0_;
      d1_ = o.d1_;
      w_ = h_ = 0;
    }
    return *this;
  }
  CrossAggregatedCost(CrossAggregatedCost&&) = default;
  CrossAggregatedCost& operator=(CrossAggregatedCost&&) = default;

  const CrossAggregationParams& params() const noexcept { return params_; }
  // base(), maxCost() (Base's), prepare() and its team form, and, where Base has them,
  // setIsa (Base's SIMD kernels; the aggregation itself is portable code),
  // setRightColumnShift and setLensResolution: CostWrapper.

  /// Disparities to aggregate: the bounding interval of `range` (SemiGlobalMatcher calls this
  /// before every prepare()). Throws InvalidArgument for an empty range.
  void setDisparityRange(const DisparityRange& range) {
    require(!range.empty(), "CrossAggregatedCost::setDisparityRange: empty range");
    setDisparityRange(range.minDisparity(), range.maxDisparity());
  }
  /// Disparities [dmin, dmax) (throws InvalidArgument unless dmin < dmax, within the limits of
  /// DisparityRange).
  void setDisparityRange(int dmin, int dmax) {
    require(dmin < dmax && dmin >= kMinDisparityLimit && dmax <= kMaxDisparityLimit + 1 &&
                dmax - dmin <= kMaxDisparityCount,
            "CrossAggregatedCost::setDisparityRange: bad interval [", dmin, ", ", dmax, ")");
    d0_ = dmin;
    d1_ = dmax;
  }
  int minDisparity() const noexcept { return d0_; }
  int maxDisparity() const noexcept { return d1_; }

  /// Copies the aggregated costs of row y (see the concept); disparities outside the
  /// aggregated interval get maxCost().
  void costRow(int y, const CostRowLayout& layout, cost_type* out) const {
    const int w = std::min(layout.width, w_);
    const int maxc = base_.maxCost();
    constexpr int half = 1 << (kFracBits - 1);
    const std::uint16_t* srow = vol_.data() + std::size_t(y) * std::size_t(w_) * dp_;
    // k -> j = k + shift
    const int shift = layout.d_base - d0_;
    for (int x = 0; x < w; ++x) {
      const int sb = layout.span_begin[x], se = layout.span_end[x];
      if (se <= sb) continue;
      cost_type* o = out + layout.offset[x] - sb;
      const std::uint16_t* s = srow + std::size_t(x) * dp_;
      const int kb = std::clamp(-shift, sb, se), ke = std::clamp(d_ - shift, sb, se);
      for (int k = sb; k < kb; ++k) o[k] = cost_type(maxc);
      for (int k = kb; k < ke; ++k) o[k] = cost_type((s[k + shift] + half) >> kFracBits);
      for (int k = ke; k < se; ++k) o[k] = cost_type(maxc);
    }
  }

  /// Bytes of working memory held now (including Base's where it reports them).
  std::size_t workspaceBytes() const {
    std::size_t b = vol_.bytes() + arms_.bytes() + counts_.bytes() + recip_.bytes();
    for (std::size_t t = 0; t < ring_.size(); ++t)
      b += ring_[t].bytes() + pref_[t].bytes() + rowbuf_[t].bytes();
    return b + Wrapper::workspaceBytes();
  }

 private:
  friend Wrapper;
  static constexpr int kRecipShift = 44;

  static const CrossAggregationParams& checked(const CrossAggregationParams& p) {
    p.validate();
    return p;
  }

  void prepareImpl(ImageView<const std::uint8_t> left, ImageView<const std::uint8_t> right,
                   detail::ThreadTeam* team, int threads) {
    requireStereoPair(left, right, "CrossAggregatedCost::prepare");
    require(d1_ > d0_,
            "CrossAggregatedCost::prepare: no disparity range (call setDisparityRange; "
            "SemiGlobalMatcher does)");
    this->prepareBase(left, right, team, threads);
    const int maxc = base_.maxCost();
    require(maxc >= 0 && (maxc << kFracBits) <= 65535, "CrossAggregatedCost: base cost '",
            Base::kName, "' reports maxCost ", maxc, ", too large for ", kFracBits,
            " fraction bits in 16 bits");
    w_ = left.width();
    h_ = left.height();
    d_ = d1_ - d0_;
    dp_ = std::size_t((d_ + 15) / 16 * 16);
    // Slices of whole 16-disparity groups, one per thread (the aggregation of a disparity
    // does not depend on the others: the result does not depend on the slices).
    const int groups = int(dp_ / 16);
    slices_ = team ? std::clamp(threads, 1, std::max(1, std::min(groups, h_))) : 1;
    slice_begin_.resize(std::size_t(slices_) + 1);
    for (int t = 0; t <= slices_; ++t)
      slice_begin_[std::size_t(t)] = std::size_t(groups * t / slices_) * 16;
    const std::size_t wh = std::size_t(w_) * std::size_t(h_);
    vol_.reserve(wh * dp_);
    setupBaseLayout();
    computeSupports(left);

    auto fill = [&](int t) {  // rows in bands, one per slice's thread
      const int y0 = int(std::int64_t(h_) * t / slices_),
                y1 = int(std::int64_t(h_) * (t + 1) / slices_);
      for (int y = y0; y < y1; ++y) fillRow(y, rowbuf_[std::size_t(t)].data());
    };
    auto aggregate = [&](int t) {
      const std::size_t j0 = slice_begin_[std::size_t(t)], j1 = slice_begin_[std::size_t(t) + 1];
      if (j1 <= j0) return;
      for (int it = 0; it < params_.iterations; ++it) aggregateSlice(it % 2 == 0, j0, j1, t);
    };
    if (ring_.size() < std::size_t(slices_)) {
      ring_.resize(std::size_t(slices_));
      pref_.resize(std::size_t(slices_));
      rowbuf_.resize(std::size_t(slices_));
    }
    for (int t = 0; t < slices_; ++t) {
      const auto ut = std::size_t(t);
      rowbuf_[ut].reserve(std::size_t(std::max<std::int64_t>(layout_.row_size, kCostChunk)));
      const std::size_t dt = slice_begin_[ut + 1] - slice_begin_[ut];
      ring_[ut].reserve(std::size_t(2 * params_.l1) * std::size_t(w_) * dt + 1);
      pref_[ut].reserve(std::size_t(w_ + 1) * dt + 1);
    }
    if (slices_ > 1) {
      team->runEach(slices_, fill);
      team->runEach(slices_, aggregate);
    } else {
      fill(0);
      aggregate(0);
    }
  }

  /// Layout of Base's rows: every column's valid disparities of [d0, d1) (0 <= x - d < W),
  /// spans rounded to kCostChunk like the SGM's.
  void setupBaseLayout() {
    const auto w = std::size_t(w_);
    sb_.resize(w);
    se_.resize(w);
    vb_.resize(w);
    ve_.resize(w);
    off_.resize(w);
    std::int64_t off = 0;
    for (int x = 0; x < w_; ++x) {
      const auto i = std::size_t(x);
      const int lo = std::max(d0_, x - (w_ - 1)) - d0_, hi = std::min(d1_, x + 1) - d0_;
      if (hi <= lo) {
        sb_[i] = se_[i] = vb_[i] = ve_[i] = 0;
      } else {
        vb_[i] = lo;
        ve_[i] = hi;
        sb_[i] = lo / kCostChunk * kCostChunk;
        se_[i] = (hi + kCostChunk - 1) / kCostChunk * kCostChunk;
      }
      off_[i] = off;
      off += se_[i] - sb_[i];
    }
    layout_.width = w_;
    layout_.d_base = d0_;
    layout_.span_begin = sb_.data();
    layout_.span_end = se_.data();
    layout_.valid_begin = vb_.data();
    layout_.valid_end = ve_.data();
    layout_.offset = off_.data();
    layout_.row_size = std::max<std::int64_t>(off, kCostChunk);
  }

  /// Arms, support sizes of both orders, reciprocals.
  void computeSupports(ImageView<const std::uint8_t> left) {
    const std::size_t wh = std::size_t(w_) * std::size_t(h_);
    arms_.reserve(4 * wh);
    counts_.reserve(2 * wh);
    detail::crossArms(left, params_, arms_.data());
    const std::uint8_t *hl = arms_.data(), *hr = hl + wh, *up = hr + wh, *dn = up + wh;
    std::uint16_t *nhv = counts_.data(), *nvh = nhv + wh;
    for (int y = 0; y < h_; ++y)
      for (int x = 0; x < w_; ++x) {
        const std::size_t i = std::size_t(y) * std::size_t(w_) + std::size_t(x);
        int a = 0, b = 0;
        for (int yy = y - up[i]; yy <= y + dn[i]; ++yy) {
          const std::size_t q = std::size_t(yy) * std::size_t(w_) + std::size_t(x);
          a += hl[q] + hr[q] + 1;
        }
        for (int xx = x - hl[i]; xx <= x + hr[i]; ++xx) {
          const std::size_t q = std::size_t(y) * std::size_t(w_) + std::size_t(xx);
          b += up[q] + dn[q] + 1;
        }
        nhv[i] = std::uint16_t(a);
        nvh[i] = std::uint16_t(b);
      }
    const int nmax = (2 * params_.l1 - 1) * (2 * params_.l1 - 1);
    if (recip_n_ < nmax) {
      recip_.reserve(std::size_t(nmax) + 1);
      recip_[0] = 0;
      for (int n = 1; n <= nmax; ++n)
        recip_[std::size_t(n)] =
            ((std::uint64_t(1) << kRecipShift) + std::uint64_t(n) - 1) / std::uint64_t(n);
      recip_n_ = nmax;
    }
  }

  /// Base costs of row y into the volume (fixed point), the entries without a base cost
  /// replicated from the nearest column that has one.
  void fillRow(int y, cost_type* buf) {
    base_.costRow(y, layout_, buf);
    std::uint16_t* vrow = vol_.data() + std::size_t(y) * std::size_t(w_) * dp_;
    const auto maxv = std::uint16_t(base_.maxCost() << kFracBits);
    for (int x = 0; x < w_; ++x) {
      const auto i = std::size_t(x);
      std::uint16_t* v = vrow + i * dp_;
      const cost_type* c = buf + off_[i] - sb_[i];
      for (int j = vb_[i]; j < ve_[i]; ++j) v[j] = std::uint16_t(c[j] << kFracBits);
    }
    for (int x = 0; x < w_; ++x) {
      const auto i = std::size_t(x);
      std::uint16_t* v = vrow + i * dp_;
      auto from = [&](int j) {
        const int d = d0_ + j;
        const int xs = std::clamp(x, std::max(d, 0), std::min(w_ - 1, w_ - 1 + d));
        const bool any = d < w_ && d > -w_;
        return any ? vrow[std::size_t(xs) * dp_ + std::size_t(j)] : maxv;
      };
      for (int j = 0; j < vb_[i]; ++j) v[j] = from(j);
      for (int j = ve_[i]; j < int(dp_); ++j) v[j] = j < d_ ? from(j) : maxv;
    }
  }

  /// One iteration on the disparity slice [j0, j1) of the volume, in place. hv: horizontal
  /// then vertical, else vertical then horizontal. t: the thread's buffers.
  void aggregateSlice(bool hv, std::size_t j0, std::size_t j1, int t) {
    const int W = w_, H = h_, R = 2 * params_.l1;
    const std::size_t dt = j1 - j0, wd = std::size_t(W) * dt;
    const std::size_t wh = std::size_t(W) * std::size_t(H);
    const std::uint8_t *hl = arms_.data(), *hr = hl + wh, *up = hr + wh, *dn = up + wh;
    const std::uint16_t* cnt = counts_.data() + (hv ? 0 : wh);
    const std::uint64_t* rec = recip_.data();
    std::uint32_t* ring = ring_[t].data();
    std::uint32_t* P = pref_[t].data();
    auto slot = [&](int r) { return ring + std::size_t(r % R) * wd; };
    std::fill(slot(0), slot(0) + wd, 0u);
    int next = 0;  // V rows 0..next are in the ring
    // V_{r+1} = V_r + (row r of the state, horizontally aggregated when hv)
    auto push = [&](int r) {
      const std::uint16_t* s = vol_.data() + std::size_t(r) * std::size_t(W) * dp_ + j0;
      const std::uint32_t* vp = slot(r);
      std::uint32_t* vn = slot(r + 1);
      if (hv) {
        rowPrefix(s, dt, P);
        const std::size_t o = std::size_t(r) * std::size_t(W);
        for (int x = 0; x < W; ++x) {
          const std::uint32_t* pa = P + std::size_t(x - hl[o + std::size_t(x)]) * dt;
          const std::uint32_t* pb = P + std::size_t(x + hr[o + std::size_t(x)] + 1) * dt;
          const std::uint32_t* a = vp + std::size_t(x) * dt;
          std::uint32_t* b = vn + std::size_t(x) * dt;
          for (std::size_t j = 0; j < dt; ++j) b[j] = a[j] + (pb[j] - pa[j]);
        }
      } else {
        for (int x = 0; x < W; ++x) {
          const std::uint16_t* sx = s + std::size_t(x) * dp_;
          const std::uint32_t* a = vp + std::size_t(x) * dt;
          std::uint32_t* b = vn + std::size_t(x) * dt;
          for (std::size_t j = 0; j < dt; ++j) b[j] = a[j] + sx[j];
        }
      }
    };
    auto store = [&](std::uint16_t* o, const std::uint32_t* sum_hi, const std::uint32_t* sum_lo,
                     int n) {
      const std::uint64_t m = rec[n];
      const std::uint32_t h2 = std::uint32_t(n >> 1);
      for (std::size_t j = 0; j < dt; ++j)
        o[j] = std::uint16_t((std::uint64_t(sum_hi[j] - sum_lo[j] + h2) * m) >> kRecipShift);
    };
    for (int y = 0; y < H; ++y) {
      for (; next < std::min(H, y + params_.l1); ++next) push(next);
      const std::size_t o = std::size_t(y) * std::size_t(W);
      std::uint16_t* out = vol_.data() + o * dp_ + j0;
      if (hv) {
        for (int x = 0; x < W; ++x) {
          const auto i = o + std::size_t(x);
          const std::size_t xo = std::size_t(x) * dt;
          store(out + std::size_t(x) * dp_, slot(y + dn[i] + 1) + xo, slot(y - up[i]) + xo, cnt[i]);
        }
      } else {
        // P = horizontal prefix of the vertical sums
        std::fill(P, P + dt, 0u);
        for (int x = 0; x < W; ++x) {
          const auto i = o + std::size_t(x);
          const std::size_t xo = std::size_t(x) * dt;
          const std::uint32_t* a = slot(y + dn[i] + 1) + xo;
          const std::uint32_t* b = slot(y - up[i]) + xo;
          std::uint32_t* pp = P + std::size_t(x) * dt;
          std::uint32_t* pn = pp + dt;
          for (std::size_t j = 0; j < dt; ++j) pn[j] = pp[j] + (a[j] - b[j]);
        }
        for (int x = 0; x < W; ++x) {
          const auto i = o + std::size_t(x);
          store(out + std::size_t(x) * dp_, P + std::size_t(x + hr[i] + 1) * dt,
                P + std::size_t(x - hl[i]) * dt, cnt[i]);
        }
      }
    }
  }

  /// P[x] = sum of s over columns < x (W + 1 rows of dt entries).
  void rowPrefix(const std::uint16_t* s, std::size_t dt, std::uint32_t* P) const {
    std::fill(P, P + dt, 0u);
    for (int x = 0; x < w_; ++x) {
      const std::uint16_t* sx = s + std::size_t(x) * dp_;
      std::uint32_t* pp = P + std::size_t(x) * dt;
      std::uint32_t* pn = pp + dt;
      for (std::size_t j = 0; j < dt; ++j) pn[j] = pp[j] + sx[j];
    }
  }

  CrossAggregationParams params_;
  int d0_ = 0, d1_ = 0, d_ = 0;
  int w_ = 0, h_ = 0;
  std::size_t dp_ = 16;                   ///< stored disparities per pixel (d_ rounded up to 16)
  int slices_ = 1;                        ///< disparity slices (threads) of the last prepare()
  std::vector<std::size_t> slice_begin_;  ///< first disparity index of each slice, then dp_
  AlignedBuffer<std::uint16_t> vol_;      ///< fixed-point costs, [y][x][j]
  AlignedBuffer<std::uint8_t> arms_;      ///< hl, hr, up, dn planes
  AlignedBuffer<std::uint16_t> counts_;   ///< n(p) of H-V, then of V-H
  AlignedBuffer<std::uint64_t> recip_;    ///< ceil(2^44 / n)
  int recip_n_ = 0;
  std::vector<AlignedBuffer<std::uint32_t>> ring_, pref_;  ///< per slice
  std::vector<AlignedBuffer<cost_type>> rowbuf_;           ///< per slice
  std::vector<std::int32_t> sb_, se_, vb_, ve_;
  std::vector<std::int64_t> off_;
  CostRowLayout layout_;
};

}  // namespace f6d::stereo
