#pragma once
/// @file
/// @brief Hierarchical mutual information (HMI) matching cost, Hirschmueller 2008, Section 3.1,
/// optionally combined with the census cost.
///
/// The cost of matching grey value i (left) with k (right) is C(i, k) = -mi(i, k) with
///   mi(i, k) = h_L(i) + h_R(k) - h_LR(i, k),
///   h_LR(i, k) = -log(P_LR(i, k) (*) g) (*) g,   h_L(i) = -log(P_L(i) (*) g) (*) g  (Eq. 8-10)
/// where P_LR is the joint histogram of the grey values of corresponding pixels under a
/// disparity map, P_L, P_R its marginals and g a Gaussian (Parzen window, sigma
/// MiParams::parzen_sigma grey levels). The table is scaled to integers (MiParams::scale units
/// per nat), shifted to a minimum of 0 and clamped to MiParams::max_cost.
///
/// Hierarchy (run by SemiGlobalMatcher, which detects kHierarchical): the images are halved
/// `levels` times; at the coarsest level the table starts from random disparities and is
/// refined `coarse_iterations` times (table, match, table, ...); each finer level computes its
/// table from the disparity of the level below (upsampled) and matches once; the full
/// resolution uses the table learnt from the half-resolution disparity. Only pixels that pass
/// the left-right check contribute to the histograms.
///
/// MI learns any one-to-one intensity mapping between the cameras (gain, gamma, offset); being
/// global it is less suited to spatially varying changes such as vignetting, which census
/// handles. With MiParams::census_weight > 0 the cost is
///   C = min(max_cost, MI(i, k) + (census * census_weight + 8) / 16).
///
/// Policy of the matching-cost concept (cost/concept.hpp), cost_type = std::uint8_t.
/// costRow() has a scalar reference and an AVX-512 VBMI table look-up (vpermi2b), tested
/// bit-exact against each other.
/// Threading: costRow() is const and re-entrant; the prior setters and prepare() are not.

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <vector>

#include "f6d/core/error.hpp"
#include "f6d/core/memory.hpp"
#include "f6d/core/simd.hpp"
#include "f6d/core/thread_team.hpp"
#include "f6d/image/image.hpp"
#include "f6d/stereo/cost/census.hpp"
#include "f6d/stereo/cost/concept.hpp"
#include "f6d/stereo/cost/policy_base.hpp"
#include "f6d/stereo/disparity.hpp"

namespace f6d::stereo {

/// Parameters of MutualInformationCost.
struct MiParams {
  int levels = 4;             ///< halvings: the coarsest level has 1/16 of the resolution
  int coarse_iterations = 3;  ///< table/match iterations at the coarsest level
  double parzen_sigma = 1.0;  ///< Gaussian smoothing of the histograms (grey levels)
  double scale = 4.0;         ///< cost units per nat
  int max_cost = 63;          ///< costs are clamped to [0, max_cost]
  int census_weight = 0;      ///< 0: MI only; > 0: adds census * weight / 16
  CensusParams census;        ///< census window when census_weight > 0
  unsigned seed = 1;          ///< random initial disparities (deterministic)

  /// Throws InvalidArgument naming the offending parameter.
  void validate() const {
    require(levels >= 0 && levels <= 6, "MiParams: levels must be in [0, 6], got ", levels);
    require(coarse_iterations >= 1 && coarse_iterations <= 10,
            "MiParams: coarse_iterations must be in [1, 10], got ", coarse_iterations);
    require(parzen_sigma >= 0 && parzen_sigma <= 16,
            "MiParams: parzen_sigma must be in [0, 16], got ", parzen_sigma);
    require(scale > 0 && scale <= 64, "MiParams: scale must be in (0, 64], got ", scale);
    require(max_cost >= 1 && max_cost <= 254, "MiParams: max_cost must be in [1, 254], got ",
            max_cost);
    require(census_weight >= 0 && census_weight <= 64,
            "MiParams: census_weight must be in [0, 64], got ", census_weight);
    if (census_weight > 0) census.validate();
  }
};

namespace detail {
#if F6D_HAVE_AVX512
F6D_TARGET_AVX512_BEGIN
/// Lanes [k, se) of one column, 64 at a time: table look-up by VBMI byte permutes over the
/// 256-entry row t, plus the weighted census part when with_census. Returns the first lane
/// not done.
inline int miCostSpanAvx512(const std::uint8_t* t, const std::uint8_t* r, std::uint8_t* o, int k,
                            int se, bool with_census, int cw, int maxc) {
  const __m512i t0 = _mm512_loadu_si512(t), t1 = _mm512_loadu_si512(t + 64);
  const __m512i t2 = _mm512_loadu_si512(t + 128), t3 = _mm512_loadu_si512(t + 192);
  for (; k + 64 <= se; k += 64) {
    const __m512i idx = _mm512_loadu_si512(r + k);
    const __m512i lo = _mm512_permutex2var_epi8(t0, idx, t1);
    const __m512i hi = _mm512_permutex2var_epi8(t2, idx, t3);
    __m512i v = _mm512_mask_blend_epi8(_mm512_movepi8_mask(idx), lo, hi);
    if (with_census) {
      // (census * cw + 8) >> 4 in 16 bits, then saturating add and clamp.
      const __m512i c = _mm512_loadu_si512(o + k);
      const __m512i cwv = _mm512_set1_epi16(short(cw)), eight = _mm512_set1_epi16(8);
      const __m512i clo = _mm512_srli_epi16(
          _mm512_add_epi16(_mm512_mullo_epi16(_mm512_unpacklo_epi8(c, _mm512_setzero_si512()), cwv),
                           eight),
          4);
      const __m512i chi = _mm512_srli_epi16(
          _mm512_add_epi16(_mm512_mullo_epi16(_mm512_unpackhi_epi8(c, _mm512_setzero_si512()), cwv),
                           eight),
          4);
      v = _mm512_adds_epu8(v, _mm512_packus_epi16(clo, chi));
    }
    _mm512_storeu_si512(o + k, _mm512_min_epu8(v, _mm512_set1_epi8(char(maxc))));
  }
  return k;
}
F6D_TARGET_END
#endif
}  // namespace detail

/// @brief Hierarchical mutual information cost (see the file comment).
class MutualInformationCost : public CostPolicy<MutualInformationCost> {
 public:
  using cost_type = std::uint8_t;
  static constexpr const char* kName = "mi";
  static constexpr bool kHierarchical = true;
  /// Penalties that suit the default scale (4 units per nat), chosen like census's: P1 about
  /// one typical cost difference between neighbouring disparities, P2 several times larger.
  static constexpr int kDefaultP1 = 8;
  static constexpr int kDefaultP2 = 96;
  static constexpr int kPad = kCostChunk;

  explicit MutualInformationCost(MiParams p = {}, Isa isa = bestIsa())
      : params_(p), census_(censusFor(p), isa) {
    params_.validate();
    table_.assign(256 * 256, 0);
  }

  const MiParams& params() const noexcept { return params_; }
  int maxCost() const noexcept { return params_.max_cost; }
  int levels() const noexcept { return params_.levels; }
  int coarseIterations() const noexcept { return params_.coarse_iterations; }
  /// The current table: cost of left grey i against right grey k at [i * 256 + k].
  const std::vector<std::uint8_t>& table() const noexcept { return table_; }

  /// Table from random disparities in `range` (the start at the coarsest level).
  void setRandomPrior(ImageView<const std::uint8_t> left, ImageView<const std::uint8_t> right,
                      const DisparityRange& range) {
    requireStereoPair(left, right, "MutualInformationCost::setRandomPrior");
    require(range.width() == left.width(), "MutualInformationCost::setRandomPrior: range has ",
            range.width(), " columns, the images ", left.width());
    hist_.assign(256 * 256, 0.0);
    const int w = left.width();
    std::uint32_t state = params_.seed * 2654435761u + 12345u;
    double n = 0;
    for (int y = 0; y < left.height(); ++y) {
      const std::uint8_t* l = left.row(y);
      const std::uint8_t* r = right.row(y);
      for (int x = 0; x < w; ++x) {
        const int lo = std::max(range.dmin(x), x - (w - 1)), hi = std::min(range.dmax(x), x + 1);
        if (hi <= lo) continue;
        state = state * 1664525u + 1013904223u;  // LCG: deterministic
        const int d = lo + int((std::uint64_t(state >> 8) * std::uint64_t(hi - lo)) >> 24);
        hist_[std::size_t(l[x]) * 256 + r[x - d]] += 1.0;
        n += 1;
      }
    }
    buildTable(n);
  }

  /// Table from a disparity map of the pair (same size; pixels without disparity ignored).
  void setDisparityPrior(ImageView<const std::uint8_t> left, ImageView<const std::uint8_t> right,
                         const DisparityImage& disparity) {
    requireStereoPair(left, right, "MutualInformationCost::setDisparityPrior");
    requireSameSize(left, disparity.view(), "MutualInformationCost::setDisparityPrior");
    hist_.assign(256 * 256, 0.0);
    const int w = left.width();
    double n = 0;
    for (int y = 0; y < left.height(); ++y) {
      const std::uint8_t* l = left.row(y);
      const std::uint8_t* r = right.row(y);
      const std::int16_t* d = disparity.row(y);
      for (int x = 0; x < w; ++x) {
        if (d[x] == kInvalidDisparity) continue;
        const int di = (d[x] + kDisparityScale / 2) >> kDisparityFracBits;
        const int xr = x - di;
        if (xr < 0 || xr >= w) continue;
        hist_[std::size_t(l[x]) * 256 + r[xr]] += 1.0;
        n += 1;
      }
    }
    buildTable(n);
  }

  // prepare() (both forms: keeps views of the pair for costRow(), valid until the next
  // prepare, the reversed right rows and the census part when census_weight > 0) and
  // costRow() with the kernels of isa(): CostPolicy.
  /// Instruction set of costRow() (the table look-up has an AVX-512 version; the census part
  /// has all); setIsa throws InvalidArgument when it is not usable here.
  Isa isa() const noexcept { return census_.isa(); }
  void setIsa(Isa isa) { census_.setIsa(isa); }

  /// costRow() with an explicit instruction set (tests compare them bit for bit).
  template <Isa I>
  void costRowIsa(int y, const CostRowLayout& layout, cost_type* out) const {
    static_assert(isaCompiled(I), "MutualInformationCost: instruction set not compiled in");
    const bool with_census = params_.census_weight > 0;
    if (with_census) census_.costRowIsa<I>(y, layout, out);
    const std::uint8_t* lrow = left_.row(y);
    const std::uint8_t* rrow = right_rev_.row(y) + kPad + (width_ - 1) + layout.d_base;
    const int cw = params_.census_weight;
    const int maxc = params_.max_cost;
    for (int x = 0; x < layout.width; ++x) {
      const int sb = layout.span_begin[x], se = layout.span_end[x];
      if (se <= sb) continue;
      cost_type* o = out + layout.offset[x] - sb;
      const std::uint8_t* t = table_.data() + std::size_t(lrow[x]) * 256;
      const std::uint8_t* r = rrow - x;  // r[k]: right grey at x - (d_base + k)
      int k = sb;
#if F6D_HAVE_AVX512
      if constexpr (I == Isa::Avx512)
        k = detail::miCostSpanAvx512(t, r, o, k, se, with_census, cw, maxc);
#endif
      for (; k < se; ++k) {
        int v = t[r[k]];
        if (with_census) v = std::min(255, v + ((int(o[k]) * cw + 8) >> 4));
        o[k] = cost_type(std::min(v, maxc));
      }
    }
  }

  std::size_t workspaceBytes() const noexcept {
    return table_.size() + hist_.capacity() * sizeof(double) * 3 +
           std::size_t(right_rev_.stride() * right_rev_.height()) +
           (params_.census_weight > 0 ? census_.workspaceBytes() : 0);
  }

 private:
  static CensusParams censusFor(const MiParams& p) {
    p.validate();
    return p.census;
  }

  friend class CostPolicy<MutualInformationCost>;
  void prepareImpl(ImageView<const std::uint8_t> left, ImageView<const std::uint8_t> right,
                   detail::ThreadTeam* team, int threads) {
    requireStereoPair(left, right, "MutualInformationCost::prepare");
    left_ = left;
    width_ = left.width();
    const int w = width_;
    right_rev_.resize(w + 2 * kPad, left.height());
    for (int y = 0; y < left.height(); ++y) {
      const std::uint8_t* s = right.row(y);
      std::uint8_t* d = right_rev_.row(y) + kPad;
      for (int j = -kPad; j < w + kPad; ++j) d[j] = s[std::clamp(w - 1 - j, 0, w - 1)];
    }
    if (params_.census_weight > 0) {
      if (team)
        census_.prepare(left, right, *team, threads);
      else
        census_.prepare(left, right);
    }
  }

  /// Eq. 8-10 from hist_ (counts of n pairs).
  void buildTable(double n) {
    const std::size_t N = 256;
    if (n <= 0) {
      std::fill(table_.begin(), table_.end(), std::uint8_t(0));
      return;
    }
    // Gaussian kernel.
    const double sigma = params_.parzen_sigma;
    const int rad = sigma > 0 ? int(std::ceil(3 * sigma)) : 0;
    double kern[64];
    double ks = 0;
    for (int i = -rad; i <= rad; ++i) {
      kern[i + rad] = sigma > 0 ? std::exp(-0.5 * i * i / (sigma * sigma)) : 1.0;
      ks += kern[i + rad];
    }
    for (int i = 0; i <= 2 * rad; ++i) kern[i] /= ks;
    auto smooth1 = [&](const double* in, double* out, std::size_t stride) {
      for (int i = 0; i < 256; ++i) {
        double s = 0;
        for (int t = -rad; t <= rad; ++t) {
          const int j = i + t;
          if (j >= 0 && j < 256) s += kern[t + rad] * in[std::size_t(j) * stride];
        }
        out[std::size_t(i) * stride] = s;
      }
    };
    auto smooth2 = [&](std::vector<double>& a) {
      tmp_.resize(N * N);
      for (std::size_t i = 0; i < N; ++i) smooth1(a.data() + i * N, tmp_.data() + i * N, 1);
      for (std::size_t k = 0; k < N; ++k) smooth1(tmp_.data() + k, a.data() + k, N);
    };
    const double eps = 1e-9;
    // Marginals from the unsmoothed histogram.
    double pl[256] = {}, pr[256] = {}, hl[256], hr[256], t1[256];
    for (std::size_t i = 0; i < N; ++i)
      for (std::size_t k = 0; k < N; ++k) {
        const double v = hist_[i * N + k] / n;
        pl[i] += v;
        pr[k] += v;
      }
    smooth1(pl, t1, 1);
    for (int i = 0; i < 256; ++i) t1[i] = -std::log(t1[i] + eps);
    smooth1(t1, hl, 1);
    smooth1(pr, t1, 1);
    for (int i = 0; i < 256; ++i) t1[i] = -std::log(t1[i] + eps);
    smooth1(t1, hr, 1);
    // Joint entropy term.
    for (auto& v : hist_) v /= n;
    smooth2(hist_);
    for (auto& v : hist_) v = -std::log(v + eps);
    smooth2(hist_);
    // C = -mi = h_LR - h_L - h_R, shifted to a minimum of 0 (over the grey values that occur;
    // the entropy terms of absent values are meaningless) and scaled.
    double cmin = 1e300;
    for (std::size_t i = 0; i < N; ++i)
      for (std::size_t k = 0; k < N; ++k) {
        double& v = hist_[i * N + k];
        v = v - hl[i] - hr[k];
        if (pl[i] > 0 && pr[k] > 0) cmin = std::min(cmin, v);
      }
    if (cmin > 1e299) cmin = 0;
    const double s = params_.scale;
    const int maxc = params_.max_cost;
    // Grey values that never occurred get the largest cost (their entropy terms say nothing).
    for (std::size_t i = 0; i < N; ++i)
      for (std::size_t k = 0; k < N; ++k) {
        const double c = std::round(s * (hist_[i * N + k] - cmin));
        table_[i * N + k] = pl[i] > 0 && pr[k] > 0 ? std::uint8_t(std::clamp(c, 0.0, double(maxc)))
                                                   : std::uint8_t(maxc);
      }
  }

  MiParams params_;
  CensusCost census_;
  std::vector<std::uint8_t> table_;
  std::vector<double> hist_, tmp_;
  ImageView<const std::uint8_t> left_;
  Image<std::uint8_t> right_rev_;
  int width_ = 0;
};

}  // namespace f6d::stereo
