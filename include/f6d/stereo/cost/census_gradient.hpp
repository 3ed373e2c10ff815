#pragma once
/// @file
/// @brief Census + gradient matching cost: the census Hamming distance (robust, a window
/// descriptor) plus a pixel-wise sampling-insensitive dissimilarity (precise at depth edges
/// and on slanted surfaces), in the spirit of AD-Census (Mei et al. 2011).
///
///   C(x, d) = min(max_cost, (wc census(x, d) + wg (BT_g(x, d) + BT_i(x, d) / 4) + 8) / 16)
///
/// - census: CensusCost (default 9x7, 62 bits).
/// - BT_g: Birchfield-Tomasi dissimilarity (1998, half-pixel interpolation, so it does not
///   depend on the sampling) of the horizontal Sobel gradient, clipped to [-cap, cap] and
///   shifted by cap (the prefilter of OpenCV's StereoSGBM, cap 63): invariant to an intensity
///   offset, sensitive to texture the census cannot resolve at low contrast.
/// - BT_i: Birchfield-Tomasi dissimilarity of the intensities, a quarter weight.
/// Defaults wc = wg = 16 (equal weights), max_cost = 127 (so P2 up to 127 keeps uint8 path
/// costs). Unlike pure census, the gradient terms are not invariant to gain and gamma; for
/// strongly different cameras use CensusCost or MutualInformationCost.
///
/// Policy of the matching-cost concept (cost/concept.hpp), cost_type = std::uint8_t; costRow()
/// has a scalar reference and SSE2, AVX2 and AVX-512 versions (one kernel over the helpers of
/// f6d/core/detail/simd_ops.hpp, detail/census_gradient_isa.hpp), tested bit-exact
/// (costRowIsa<Isa>).
/// Threading: prepare() splits its rows over the team's threads (team form; results independent
/// of the thread count); costRow() is const and re-entrant.

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "f6d/core/detail/simd_ops.hpp"
#include "f6d/core/error.hpp"
#include "f6d/core/simd.hpp"
#include "f6d/core/thread_team.hpp"
#include "f6d/image/image.hpp"
#include "f6d/stereo/cost/census.hpp"
#include "f6d/stereo/cost/concept.hpp"
#include "f6d/stereo/cost/policy_base.hpp"

namespace f6d::stereo {

struct CensusGradientParams {
  CensusParams census;       ///< census window
  int census_weight = 16;    ///< wc (1/16 units), 0..64
  int gradient_weight = 16;  ///< wg (1/16 units), 0..64
  int gradient_cap = 63;     ///< Sobel clip (grey levels), 1..127
  int max_cost = 127;        ///< costs clamped to [0, max_cost], 1..254

  void validate() const {
    census.validate();
    require(census_weight >= 0 && census_weight <= 64,
            "CensusGradientParams: census_weight must be in [0, 64], got ", census_weight);
    require(gradient_weight >= 0 && gradient_weight <= 64,
            "CensusGradientParams: gradient_weight must be in [0, 64], got ", gradient_weight);
    require(gradient_cap >= 1 && gradient_cap <= 127,
            "CensusGradientParams: gradient_cap must be in [1, 127], got ", gradient_cap);
    require(max_cost >= 1 && max_cost <= 254,
            "CensusGradientParams: max_cost must be in [1, 254], got ", max_cost);
  }
};

class CensusGradientCost : public CostPolicy<CensusGradientCost> {
 public:
  using cost_type = std::uint8_t;
  static constexpr const char* kName = "census+gradient";
  static constexpr int kPad = kCostChunk;

  explicit CensusGradientCost(CensusGradientParams p = {}, Isa isa = bestIsa())
      : params_(checked(p)), census_(p.census, isa) {}

  const CensusGradientParams& params() const noexcept { return params_; }
  int maxCost() const noexcept { return params_.max_cost; }

  // prepare() and its team form, and costRow() with the kernels of isa(): CostPolicy.
  /// Instruction set of costRow() (its census part's); setIsa throws InvalidArgument when it
  /// is not usable here.
  Isa isa() const noexcept { return census_.isa(); }
  void setIsa(Isa isa) { census_.setIsa(isa); }

  /// Right descriptors and gradient planes shifted per pixel (CensusCost::setRightColumnShift).
  void setRightColumnShift(ImageView<const std::int16_t> g) {
    census_.setRightColumnShift(g);
    shift_ = g;
  }
  /// The census part's rows spaced by the lens (CensusCost::setLensResolution; with
  /// CensusGradientParams::census.lens_step > 0).
  void setLensResolution(const std::vector<double>& left, const std::vector<double>& right) {
    census_.setLensResolution(left, right);
  }

  template <Isa I>
  void costRowIsa(int y, const CostRowLayout& layout, cost_type* out) const;

  std::size_t workspaceBytes() const noexcept {
    std::size_t b = census_.workspaceBytes();
    for (int i = 0; i < 2; ++i) b += std::size_t(planes_[i].stride() * planes_[i].height());
    return b;
  }
  /// Bytes needed for images of size s.
  static std::size_t workspaceBytesFor(Size s) {
    return CensusCost::workspaceBytesFor(s) +
           std::size_t(Image<std::uint8_t>::alignedStride(s.width + 2 * kPad)) *
               std::size_t(s.height) * 6 * 2;
  }

 private:
  friend class CostPolicy<CensusGradientCost>;

  static const CensusGradientParams& checked(const CensusGradientParams& p) {
    p.validate();
    return p;
  }

  /// Planes per image row (6 rows of the plane image per image row): gradient value, its
  /// half-pixel min and max, intensity value, min, max. The right image is stored reversed and
  /// padded (column j + kPad = image column clamp(width - 1 - j)), like CensusCost.
  /// Rows [y0, y1) of the six planes of img (planes sized by the caller: w + 2 kPad by 6 h).
  static void buildPlanes(ImageView<const std::uint8_t> img, int cap, bool reverse,
                          Image<std::uint8_t>& planes, int y0, int y1) {
    const int w = img.width(), h = img.height();
    for (int y = y0; y < y1; ++y) {
      const std::uint8_t* r0 = img.row(std::max(y - 1, 0));
      const std::uint8_t* r1 = img.row(y);
      const std::uint8_t* r2 = img.row(std::min(y + 1, h - 1));
      std::uint8_t* g = planes.row(6 * y) + kPad;
      std::uint8_t* i = planes.row(6 * y + 3) + kPad;
      // value rows first (in image order), then min/max, then reverse if needed
      for (int x = 0; x < w; ++x) {
        const int xm = std::max(x - 1, 0), xp = std::min(x + 1, w - 1);
        const int s = 2 * (r1[xp] - r1[xm]) + (r0[xp] - r0[xm]) + (r2[xp] - r2[xm]);
        g[x] = std::uint8_t(std::clamp(s, -cap, cap) + cap);
        i[x] = r1[x];
      }
      for (int c = 0; c < 2; ++c) {
        std::uint8_t* v = planes.row(6 * y + 3 * c) + kPad;
        std::uint8_t* vmin = planes.row(6 * y + 3 * c + 1) + kPad;
        std::uint8_t* vmax = planes.row(6 * y + 3 * c + 2) + kPad;
        for (int x = 0; x < w; ++x) {
          const int a = v[x];
          const int l = x > 0 ? (a + v[x - 1]) / 2 : a;
          const int r = x + 1 < w ? (a + v[x + 1]) / 2 : a;
          vmin[x] = std::uint8_t(std::min({a, l, r}));
          vmax[x] = std::uint8_t(std::max({a, l, r}));
        }
        for (int p = 0; p < 3; ++p) {
          std::uint8_t* q = planes.row(6 * y + 3 * c + p) + kPad;
          if (reverse) std::reverse(q, q + w);
          for (int j = -kPad; j < 0; ++j) q[j] = q[0];
          for (int j = w; j < w + kPad; ++j) q[j] = q[w - 1];
        }
      }
    }
  }

  void prepareImpl(ImageView<const std::uint8_t> left, ImageView<const std::uint8_t> right,
                   detail::ThreadTeam* team, int threads) {
    requireStereoPair(left, right, "CensusGradientCost::prepare");
    width_ = left.width();
    if (team)
      census_.prepare(left, right, *team, threads);
    else
      census_.prepare(left, right);
    // Both images' planes in bands of rows, one band of each per thread (rows are
    // independent: the result does not depend on the thread count).
    const int h = left.height();
    for (auto& p : planes_) p.resize(width_ + 2 * kPad, 6 * h);
    const int bands = team ? std::clamp(threads, 1, h) : 1;
    auto work = [&](int i) {
      const int y0 = int(std::int64_t(h) * i / bands), y1 = int(std::int64_t(h) * (i + 1) / bands);
      buildPlanes(left, params_.gradient_cap, false, planes_[0], y0, y1);
      buildPlanes(right, params_.gradient_cap, true, planes_[1], y0, y1);
    };
    if (bands > 1)
      team->runEach(bands, work);
    else
      work(0);
    if (!shift_.empty()) {
      requireSameSize(right, shift_, "CensusGradientCost::prepare (right image and column shift)");
      detail::shiftReversedRows(planes_[1], shift_, kPad, 0, right.height(), 6, shift_row_);
    }
  }

  CensusGradientParams params_;
  CensusCost census_;
  Image<std::uint8_t> planes_[2];
  int width_ = 0;
  ImageView<const std::int16_t> shift_;
  std::vector<std::uint64_t> shift_row_;
};

namespace detail {
/// BT dissimilarity: min(max(0, u - v1, v0 - u), max(0, v - u1, u0 - v)).
inline int btScalar(int u, int u0, int u1, int v, int v0, int v1) {
  const int c0 = std::max({0, u - v1, v0 - u});
  const int c1 = std::max({0, v - u1, u0 - v});
  return std::min(c0, c1);
}
}  // namespace detail

namespace detail {

/// One cost row of CensusGradientCost: the six planes (gradient, its BT neighbours, intensity,
/// its BT neighbours) of the left row and of the reversed right row, positioned so that
/// (R[p] - x)[k] is the right value at x - (d_base + k); `out` holds the census costs.
struct CensusGradientRow {
  const std::uint8_t* L[6];
  const std::uint8_t* R[6];
  int wc, wg, maxc;
};

/// Lanes [k, se) of column x, scalar (the reference, and the SIMD versions' tail).
inline void censusGradientSpanScalar(const CensusGradientRow& a, int x, std::uint8_t* o, int k,
                                     int se) {
  const int gu = a.L[0][x], gu0 = a.L[1][x], gu1 = a.L[2][x];
  const int iu = a.L[3][x], iu0 = a.L[4][x], iu1 = a.L[5][x];
  const std::uint8_t *gv = a.R[0] - x, *gv0 = a.R[1] - x, *gv1 = a.R[2] - x;
  const std::uint8_t *iv = a.R[3] - x, *iv0 = a.R[4] - x, *iv1 = a.R[5] - x;
  for (; k < se; ++k) {
    const int g = btScalar(gu, gu0, gu1, gv[k], gv0[k], gv1[k]);
    const int in = btScalar(iu, iu0, iu1, iv[k], iv0[k], iv1[k]);
    const int s = (a.wc * int(o[k]) + a.wg * (g + (in >> 2)) + 8) >> 4;
    o[k] = std::uint8_t(std::min(s, a.maxc));
  }
}

inline void censusGradientRowScalar(const CensusGradientRow& a, const CostRowLayout& layout,
                                    std::uint8_t* out) {
  for (int x = 0; x < layout.width; ++x) {
    const int sb = layout.span_begin[x], se = layout.span_end[x];
    censusGradientSpanScalar(a, x, out + layout.offset[x] - sb, sb, se);
  }
}

/// The SIMD cost rows: explicit specialisations for every compiled Isa other than Scalar,
/// written once in detail/census_gradient_isa.hpp.
template <Isa I>
struct CensusGradientSimd;

}  // namespace detail

}  // namespace f6d::stereo

#define F6D_SIMD_ISA_FILE "f6d/stereo/detail/census_gradient_isa.hpp"
#include "f6d/core/detail/simd_each_isa.hpp"

namespace f6d::stereo {

template <Isa I>
void CensusGradientCost::costRowIsa(int y, const CostRowLayout& layout, cost_type* out) const {
  static_assert(isaCompiled(I), "CensusGradientCost: instruction set not compiled in");
  census_.costRowIsa<I>(y, layout, out);
  detail::CensusGradientRow a;
  for (int p = 0; p < 6; ++p) {
    a.L[p] = planes_[0].row(6 * y + p) + kPad;
    a.R[p] = planes_[1].row(6 * y + p) + kPad + (width_ - 1) + layout.d_base;
  }
  a.wc = params_.census_weight;
  a.wg = params_.gradient_weight;
  a.maxc = params_.max_cost;
  if constexpr (I == Isa::Scalar)
    detail::censusGradientRowScalar(a, layout, out);
  else
    detail::CensusGradientSimd<I>::row(a, layout, out);
}

}  // namespace f6d::stereo
