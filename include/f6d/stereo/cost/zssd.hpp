#pragma once
/// @file
/// @brief Zero-mean sum of squared differences (ZSSD), the local matching measure of the
/// paper (Section 5.1: "a mean-free sum of squared differences ... important due to
/// reflections from the windshield that yield different intensities in the two images").
///
/// Definition. Square window of W x W pixels (W = 2H + 1 odd, 3 <= W <= 13, N = W^2 pixels)
/// centred on the left pixel (x, y) and on the right pixel (x - d, y):
///
///     ZSSD(x, y, d) = sum_{|i|,|j| <= H} ((L(x+i, y+j) - mean_L) - (R(x+i-d, y+j) - mean_R))^2
///                   = SSD - (SL - SR)^2 / N,
///
/// with SSD = sum (L - R)^2, SL = sum L, SR = sum R over the two windows and mean = S / N.
/// Adding a constant to either image leaves it unchanged (exactly, as long as no value
/// saturates at 0 or 255); a gain changes it, so moderate gains are tolerated, not removed.
///
/// Precision. The kernels compute the exact integer C = N * ZSSD = N * SSD - (SL - SR)^2 for
/// 8-bit images, in int32 (C <= N^2 * 255^2 < 2^31 for N <= 169). Normalised forms used in
/// the API: the mean zero-mean squared difference per pixel ZSSD / N = C / N^2 (grey levels^2,
/// in [0, 255^2]) and its square root, the RMS zero-mean difference (grey levels, in [0, 255]).
///
/// The cost policy ZssdCost (matching-cost concept, cost/concept.hpp) delivers
/// cost = min(4080, round(16 * sqrt(C) / N)), the RMS zero-mean difference in 1/16 grey level
/// (uint16, maxCost() = 4080): a linear scale like census or absolute differences, so that the
/// SGM penalties P1, P2 keep their usual meaning. Borders are replicated (every row and column
/// has a cost). For the hierarchical local matcher built on this measure see
/// f6d/stereo/hierarchical_zssd.hpp.
///
/// Instruction set: a ZssdCost picks its kernels' Isa when it is constructed (bestIsa() unless
/// one is passed, see f6d/core/simd.hpp); every Isa gives the same costs.
///
/// Threading: zssdReference is pure; ZssdCost::prepare() runs its rows with
/// f6d::parallelForRange (results independent of the thread count); costRow() is const and
/// re-entrant.

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <vector>

#include "f6d/core/error.hpp"
#include "f6d/core/memory.hpp"
#include "f6d/core/parallel.hpp"
#include "f6d/core/simd.hpp"
#include "f6d/image/image.hpp"
#include "f6d/stereo/cost/concept.hpp"
#include "f6d/stereo/cost/policy_base.hpp"
#include "f6d/stereo/detail/zssd_kernels.hpp"

namespace f6d::stereo {

/// Smallest and largest ZSSD window width (odd).
inline constexpr int kZssdMinWindow = 3;
inline constexpr int kZssdMaxWindow = 2 * detail::kZssdMaxRadius + 1;

/// Throws InvalidArgument naming `who` unless `window` is odd and in [3, 13].
inline void requireZssdWindow(int window, const char* who) {
  require(window >= kZssdMinWindow && window <= kZssdMaxWindow && window % 2 == 1, who,
          ": window must be odd and in [", kZssdMinWindow, ", ", kZssdMaxWindow, "], got ", window);
}

/// @brief Reference ZSSD straight from the definition: returns C = N * ZSSD(x, y, d) as an
/// exact integer, computed as (1/N) sum (N (L - R) - (SL - SR))^2 in int64 (a formula
/// independent of the kernels' SSD - (SL - SR)^2 / N, used to test them).
/// @param window odd, 3..13; both windows must lie inside the images (InvalidArgument
///               otherwise)
inline std::int64_t zssdReference(ImageView<const std::uint8_t> left,
                                  ImageView<const std::uint8_t> right, int x, int y, int d,
                                  int window) {
  requireZssdWindow(window, "zssdReference");
  requireSameSize(left, right, "zssdReference");
  const int h = window / 2;
  const int w = left.width(), ht = left.height();
  require(x - h >= 0 && x + h < w && y - h >= 0 && y + h < ht && x - d - h >= 0 && x - d + h < w,
          "zssdReference: window at (", x, ", ", y, ") with disparity ", d, " is not inside the ",
          w, "x", ht, " images");
  const std::int64_t n = std::int64_t(window) * window;
  std::int64_t sl = 0, sr = 0;
  for (int j = -h; j <= h; ++j)
    for (int i = -h; i <= h; ++i) {
      sl += left(x + i, y + j);
      sr += right(x + i - d, y + j);
    }
  std::int64_t acc = 0;
  for (int j = -h; j <= h; ++j)
    for (int i = -h; i <= h; ++i) {
      const std::int64_t e =
          n * (std::int64_t(left(x + i, y + j)) - right(x + i - d, y + j)) - (sl - sr);
      acc += e * e;
    }
  return acc / n;  // acc = N^2 * ZSSD exactly, so C = N * ZSSD = acc / N
}

/// Parameters of the ZSSD cost policy.
struct ZssdCostParams {
  int window = 7;  ///< window width = height, odd, 3..13
  /// Throws InvalidArgument naming the offending parameter.
  void validate() const { requireZssdWindow(window, "ZssdCostParams"); }
};

/// @brief ZSSD as a policy of the matching-cost concept (see the file comment for the cost).
class ZssdCost : public CostPolicy<ZssdCost> {
 public:
  using cost_type = std::uint16_t;
  static constexpr const char* kName = "zssd";
  /// Replicated columns on each side of the stored images.
  static constexpr int kPad = 64;
  /// Largest cost: 16 * 255 (RMS difference of 255 grey levels).
  static constexpr int kMaxCost = detail::kZssdMaxCostValue;

  /// @param isa instruction set of the kernels (InvalidArgument unless isaUsable(isa))
  explicit ZssdCost(ZssdCostParams params = {}, Isa isa = bestIsa())
      : params_(params), isa_(checkedIsa(isa, "ZssdCost")) {
    params_.validate();
  }

  /// The instruction set of the kernels.
  Isa isa() const noexcept { return isa_; }
  /// Changes the instruction set (InvalidArgument unless isaUsable(isa)).
  void setIsa(Isa isa) { isa_ = checkedIsa(isa, "ZssdCost::setIsa"); }

  const ZssdCostParams& params() const noexcept { return params_; }
  /// Changes the window; takes effect at the next prepare(). Throws InvalidArgument.
  void setParams(const ZssdCostParams& p) {
    p.validate();
    params_ = p;
  }
  int maxCost() const noexcept { return kMaxCost; }

  // prepare() (both forms: copies both images with replicated borders and computes their
  // window sums over f6d::numThreads() threads; InvalidArgument for empty or differently sized
  // images) and costRow() with the kernels of isa(): CostPolicy.

  /// costRow() with an explicit instruction set (Scalar: the plain scalar code; tests compare
  /// them bit for bit). Precondition: isaUsable(I).
  template <Isa I>
  void costRowIsa(int y, const CostRowLayout& layout, cost_type* out) const;

 private:
  friend class CostPolicy<ZssdCost>;
  void prepareImpl(ImageView<const std::uint8_t> left, ImageView<const std::uint8_t> right,
                   detail::ThreadTeam* /*team: the window sums use f6d::parallelFor*/,
                   int /*threads*/) {
    requireStereoPair(left, right, "ZssdCost::prepare");
    width_ = left.width();
    height_ = left.height();
    radius_ = params_.window / 2;
    padImage(left, left_);
    padImage(right, right_);
    const int h = radius_;
    // Window sums for x in [-(kPad - h), width + kPad - h) (every column the kernel reads).
    const int sw = width_ + 2 * (kPad - h);
    sl_.resize(sw, height_);
    sr_.resize(sw, height_);
    const int threads = std::max(1, std::min(numThreads(), height_));
    if (int(scratch_.size()) < threads) scratch_.resize(std::size_t(threads));
    parallelForRange(
        0, threads,
        [&](int t0, int t1) {
          for (int t = t0; t < t1; ++t) {
            AlignedBuffer<std::int32_t>& col = scratch_[std::size_t(t)];
            col.reserve(std::size_t(sw + 2 * h));
            const int y0 = int(std::int64_t(height_) * t / threads);
            const int y1 = int(std::int64_t(height_) * (t + 1) / threads);
            detail::zssdWithIsa(isa_, [&](auto tag) {
              using K = detail::ZssdKernels<decltype(tag)::value>;
              for (int y = y0; y < y1; ++y) {
                K::windowSums(h, left_.row(y + h) + h, left_.stride(), 0, sw, sl_.row(y), nullptr,
                              col.data(), nullptr);
                K::windowSums(h, right_.row(y + h) + h, right_.stride(), 0, sw, sr_.row(y), nullptr,
                              col.data(), nullptr);
              }
            });
          }
        },
        1, threads);
  }

 public:
  /// @brief Exact C = N * ZSSD of left (x, y) and right (x - d, y) on the replicated-border
  /// images of the last prepare() (for tests). Precondition: inside the padded images.
  std::int64_t exactCost(int x, int y, int d) const {
    const int h = radius_;
    const auto l = left_.view(), r = right_.view();
    return zssdReference(l, r, x + kPad, y + h, d, params_.window);
  }

  /// Converts an exact cost C = N * ZSSD to the policy's cost (see the file comment).
  static cost_type toCost(std::int32_t c, float scale) noexcept {
    return detail::zssdCostFromExact(c, scale);
  }
  /// scale argument of toCost for the current window: 16 / N.
  float costScale() const noexcept {
    return static_cast<float>(16.0 / (double(params_.window) * params_.window));
  }

  /// Bytes held by the policy's buffers.
  std::size_t workspaceBytes() const noexcept {
    return std::size_t(left_.stride() * left_.height() + right_.stride() * right_.height()) +
           sizeof(std::int32_t) *
               std::size_t(sl_.stride() * sl_.height() + sr_.stride() * sr_.height());
  }

 private:
  // Copies img into dst with kPad replicated columns on both sides and radius_ replicated
  // rows at the top and bottom.
  void padImage(ImageView<const std::uint8_t> img, Image<std::uint8_t>& dst) {
    const int w = img.width(), ht = img.height(), h = radius_;
    dst.resize(w + 2 * kPad, ht + 2 * h);
    for (int y = -h; y < ht + h; ++y) {
      const std::uint8_t* s = img.row(std::clamp(y, 0, ht - 1));
      std::uint8_t* d = dst.row(y + h);
      std::memset(d, s[0], kPad);
      std::memcpy(d + kPad, s, std::size_t(w));
      std::memset(d + kPad + w, s[w - 1], kPad);
    }
  }

  ZssdCostParams params_;
  Isa isa_ = Isa::Scalar;
  int width_ = 0, height_ = 0, radius_ = 0;
  Image<std::uint8_t> left_, right_;
  Image<std::int32_t> sl_, sr_;  // column c holds the sums at x = c - (kPad - radius_)
  std::vector<AlignedBuffer<std::int32_t>> scratch_;  // per-thread column sums of prepare()
};

template <Isa I>
void ZssdCost::costRowIsa(int y, const CostRowLayout& layout, cost_type* out) const {
  static_assert(isaCompiled(I), "ZssdCost: this instruction set is not compiled in");
  using K = detail::ZssdKernels<I>;
  constexpr int BW = detail::kZssdBlockW;
  constexpr int kChunk = 32;
  alignas(64) std::int32_t costs[kChunk * BW];
  alignas(64) std::uint16_t conv[kChunk * BW];
  const int h = radius_;
  const int w = width_;
  const float scale = costScale();
  const int ncols = std::min(layout.width, w);
  detail::ZssdBlockArgs a;
  a.left_stride = left_.stride();
  a.right_stride = right_.stride();
  a.sum_stride = 0;
  a.rows = 1;
  a.out = costs;
  a.out_row = 0;
  a.out_d = BW;
  for (int x0 = 0; x0 < ncols; x0 += BW) {
    const int xe = std::min(x0 + BW, ncols);
    int kmin = 1 << 30, kmax = -(1 << 30);
    for (int x = x0; x < xe; ++x)
      if (layout.span_end[x] > layout.span_begin[x]) {
        kmin = std::min(kmin, layout.span_begin[x]);
        kmax = std::max(kmax, layout.span_end[x]);
      }
    if (kmin >= kmax) continue;
    // Disparities whose reads stay inside the padded images (see the kernel's read ranges).
    const int d_lo = x0 + 2 * BW + h - w + 1 - kPad;
    const int d_hi = x0 - h + kPad - 1;
    a.left = left_.row(y + h) + kPad + x0;
    a.right = right_.row(y + h) + kPad + x0;
    a.sl = sl_.row(y) + (kPad - h) + x0;
    a.sr = sr_.row(y) + (kPad - h) + x0;
    for (int kb = kmin; kb < kmax; kb += kChunk) {
      const int ke = std::min(kb + kChunk, kmax);
      const int db = layout.d_base + kb;
      const int dlo = std::max(db, d_lo);
      const int dhi = std::min(layout.d_base + ke - 1, d_hi);
      // Disparities outside [dlo, dhi] cannot lie in any column's valid range: maximal cost.
      std::fill(conv, conv + kChunk * BW, static_cast<cost_type>(kMaxCost));
      if (dlo <= dhi) {
        a.dlo = dlo;
        a.dhi = dhi;
        K::blockCosts(a, h);
        K::toCost(costs, (dhi - dlo + 1) * BW, scale, conv + (dlo - db) * BW);
      }
      for (int x = x0; x < xe; ++x) {
        const int sb = std::max(layout.span_begin[x], kb);
        const int se = std::min(layout.span_end[x], ke);
        cost_type* o = out + layout.offset[x] - layout.span_begin[x];
        const std::uint16_t* c = conv + (x - x0);
        for (int k = sb; k < se; ++k) o[k] = c[(k - kb) * BW];
      }
    }
  }
}

}  // namespace f6d::stereo
