#pragma once
/// @file
/// @brief Census with sheared right windows: `shearedCensusTransform` and `ShearedCensusCost`,
/// the census cost (cost/census.hpp) of a plane with a known disparity gradient (the road).
///
/// The right window of pixel (x, y) takes the sample of offset (dx, dy) at
/// (x + dx (1 - gx(x, y)) - dy gy(x, y), y + dy), bilinearly interpolated along the row, where
/// (gx, gy) is the disparity gradient of the plane there: on that plane these are the right
/// pixels that correspond to a square left window, so that a slanted surface (the road at
/// grazing angles) matches without the fronto-parallel bias of square windows.
///
/// A cost of its own rather than an option of CensusCost or of the road policy: the sheared
/// right transform replaces the census's right transform as a whole (it is the slow part, split
/// unevenly over the two prepare threads), and it excludes the other per-pixel changes of the
/// census's right descriptors (column steps, the column shift of a road warp), so that in one
/// class these would be run-time rules between setters. As a type, "a shear and a column shift
/// cannot be combined" is that ShearedCensusCost has no setRightColumnShift, and the road
/// policy (RoadAligned in pipeline/road_aligned.hpp) shears instead of warping exactly when
/// its matcher's cost is this one. The field itself is a pair of views, given by whoever owns
/// it (RoadAligned, before every match).
///
/// Policy of the matching-cost concept, cost_type = std::uint8_t; costRow() is CensusCost's
/// (same descriptor layout, same SIMD kernels).
/// Threading: prepare(left, right, team, threads) on two threads (worker 0: the left
/// transform and the first quarter of the sheared rows; worker 1: the rest), results
/// independent of the thread count; costRow() is const and re-entrant.

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <type_traits>

#include "f6d/core/error.hpp"
#include "f6d/core/simd.hpp"
#include "f6d/core/thread_team.hpp"
#include "f6d/image/image.hpp"
#include "f6d/stereo/cost/census.hpp"
#include "f6d/stereo/cost/concept.hpp"
#include "f6d/stereo/cost/policy_base.hpp"

namespace f6d::stereo {

/// @brief Census descriptors of `img` with a per-pixel affine window: the sample of window
/// offset (dx, dy) of pixel (x, y) is taken, bilinearly interpolated, at
/// (x + dx (1 - gx(x, y)) - dy gy(x, y), y + dy) (positions to 1/256 px, gradients clamped to
/// +-64), borders replicated. With gx, gy the disparity gradient of a plane
/// (d(x + dx, y + dy) = d + gx dx + gy dy), these are the right image's samples that
/// correspond to a square left window on that plane. Output layout as censusTransform with
/// `reverse_pad`. gx = gy = 0 gives the descriptors of censusTransform; non-finite values count
/// as 0. p.lens_step is not used (the window's rows are p.step_y apart everywhere).
template <class D = std::uint64_t>
void shearedCensusTransform(ImageView<const std::uint8_t> img, const CensusParams& p,
                            ImageView<const float> gx, ImageView<const float> gy, Image<D>& out,
                            int reverse_pad = 0);

namespace detail {

/// Rows [y0, y1) of shearedCensusTransform into `out` (already sized). Positions in fixed point
/// with 8 fractional bits: the sample of offset (ox, oy) of column x is at
/// (256 x + ox SX - oy SY) / 256 with SX = round(256 (1 - gx)), SY = round(256 gy), linearly
/// interpolated along the row (weights a / 256), clamped to the row's ends.
template <class D>
void shearedCensusRows(ImageView<const std::uint8_t> img, const CensusParams& p,
                       ImageView<const float> gx, ImageView<const float> gy, Image<D>& out,
                       int reverse_pad, int y0, int y1) {
  const int w = img.width(), h = img.height();
  int ox[64], oy[64];
  const int n = censusOffsets(p, ox, oy);
  const CensusMode mode = p.mode;
  const std::uint8_t* rows_a[64];
  const std::uint8_t* rows_b[64];
  const std::int32_t last = w - 1;
  // value * 256 at fixed-point position q (8 fractional bits) of `row`.
  const auto sample = [last](const std::uint8_t* row, std::int32_t q) -> std::int32_t {
    const std::int32_t x0 = q >> 8;  // floor (arithmetic shift)
    if (x0 < 0) return std::int32_t(row[0]) << 8;
    if (x0 >= last) return std::int32_t(row[last]) << 8;
    const std::int32_t a = q & 255;
    return std::int32_t(row[x0]) * (256 - a) + std::int32_t(row[x0 + 1]) * a;
  };
  // Gradients beyond +-64 px/px are clamped (no overflow of the fixed-point positions).
  const auto fixed = [](float g, float none) {
    const float v = std::isfinite(g) ? std::clamp(g, -64.f, 64.f) : none;
    return std::int32_t(std::lround(v * 256.f));
  };
  for (int y = y0; y < y1; ++y) {
    for (int i = 0; i < n; ++i) {
      rows_a[i] = img.row(std::clamp(y + oy[i], 0, h - 1));
      rows_b[i] = img.row(std::clamp(y - oy[i], 0, h - 1));
    }
    const std::uint8_t* centre_row = img.row(y);
    const float* grow_x = gx.row(y);
    const float* grow_y = gy.row(y);
    D* orow = out.row(y);
    std::int32_t va[64];
    for (int x = 0; x < w; ++x) {
      // A non-finite gradient (no plane there) counts as 0: the square window.
      const std::int32_t SX = 256 - fixed(grow_x[x], 0.f), SY = fixed(grow_y[x], 0.f);
      const std::int32_t base = std::int32_t(x) << 8;
      std::uint64_t acc = 0;
      if (mode == CensusMode::CenterSymmetric) {
        for (int i = 0; i < n; ++i) {
          const std::int32_t d = ox[i] * SX - oy[i] * SY;
          acc = (acc << 1) | (sample(rows_a[i], base + d) < sample(rows_b[i], base - d) ? 1u : 0u);
        }
      } else if (mode == CensusMode::Full) {
        const std::int32_t c = std::int32_t(centre_row[x]) << 8;
        for (int i = 0; i < n; ++i)
          acc = (acc << 1) | (sample(rows_a[i], base + ox[i] * SX - oy[i] * SY) < c ? 1u : 0u);
      } else {
        std::int64_t sum = 0;
        for (int i = 0; i < n; ++i) {
          va[i] = sample(rows_a[i], base + ox[i] * SX - oy[i] * SY);
          sum += va[i];
        }
        // The rounded mean of censusTransform (grey values): compare 256 a < 256 m.
        const std::int64_t m = ((sum + 128) / 256 + n / 2) / n;
        for (int i = 0; i < n; ++i) acc = (acc << 1) | (std::int64_t(va[i]) < 256 * m ? 1u : 0u);
      }
      if (reverse_pad == 0)
        orow[x] = D(acc);
      else
        orow[reverse_pad + (w - 1 - x)] = D(acc);
    }
    if (reverse_pad > 0) {
      D* o = orow + reverse_pad;
      for (int j = -reverse_pad; j < 0; ++j) o[j] = o[0];
      for (int j = w; j < w + reverse_pad; ++j) o[j] = o[w - 1];
    }
  }
}

/// Checks and sizing of shearedCensusTransform.
template <class D>
void shearedCensusSetup(ImageView<const std::uint8_t> img, const CensusParams& p,
                        ImageView<const float> gx, ImageView<const float> gy, Image<D>& out,
                        int reverse_pad) {
  static_assert(std::is_same_v<D, std::uint64_t> || std::is_same_v<D, std::uint32_t>,
                "shearedCensusTransform: descriptors are uint64 or uint32");
  require(sizeof(D) == 8 || p.bits() <= 32, "shearedCensusTransform: ", p.bits(),
          " descriptor bits do not fit 32-bit descriptors");
  requireNonEmpty(img, "shearedCensusTransform");
  requireSameSize(img, gx, "shearedCensusTransform (image and gx)");
  requireSameSize(img, gy, "shearedCensusTransform (image and gy)");
  require(reverse_pad >= 0, "shearedCensusTransform: reverse_pad must be >= 0, got ", reverse_pad);
  p.validate();
  out.resize(img.width() + 2 * reverse_pad, img.height());
}

}  // namespace detail

template <class D>
void shearedCensusTransform(ImageView<const std::uint8_t> img, const CensusParams& p,
                            ImageView<const float> gx, ImageView<const float> gy, Image<D>& out,
                            int reverse_pad) {
  detail::shearedCensusSetup(img, p, gx, gy, out, reverse_pad);
  detail::shearedCensusRows(img, p, gx, gy, out, reverse_pad, 0, img.height());
}

/// @brief The census cost with the right windows sheared by a disparity gradient field (see
/// the file comment). Without a field it is CensusCost.
class ShearedCensusCost : public CostPolicy<ShearedCensusCost> {
 public:
  using cost_type = std::uint8_t;
  static constexpr const char* kName = "sheared-census";

  /// Throws InvalidArgument for bad parameters (CensusParams::lens_step must be 0: the
  /// sheared windows keep step_y everywhere) or an instruction set that is not usable here.
  explicit ShearedCensusCost(CensusParams params = {}, Isa isa = bestIsa())
      : census_(checked(params), isa) {}

  Isa isa() const noexcept { return census_.isa(); }
  void setIsa(Isa isa) { census_.setIsa(isa); }
  const CensusParams& params() const noexcept { return census_.params(); }
  int maxCost() const noexcept { return census_.maxCost(); }

  /// @brief The gradient field (gx, gy), one value per right pixel (shearedCensusTransform;
  /// e.g. the road's, pipeline/ground_plane.hpp). Empty views switch it off (the default). The
  /// views must outlive the next prepare(), whose images must have their size.
  void setRightShear(ImageView<const float> gx, ImageView<const float> gy) {
    require(gx.empty() == gy.empty(),
            "ShearedCensusCost::setRightShear: give both gx and gy or none");
    if (!gx.empty()) requireSameSize(gx, gy, "ShearedCensusCost::setRightShear");
    gx_ = gx;
    gy_ = gy;
  }
  bool sheared() const noexcept { return !gx_.empty(); }

  template <Isa I>
  void costRowIsa(int y, const CostRowLayout& layout, cost_type* out) const {
    census_.costRowIsa<I>(y, layout, out);
  }
  bool narrowDescriptors() const noexcept { return census_.narrowDescriptors(); }
  std::size_t workspaceBytes() const noexcept { return census_.workspaceBytes(); }

 private:
  friend class CostPolicy<ShearedCensusCost>;

  static const CensusParams& checked(const CensusParams& p) {
    p.validate();
    require(p.lens_step == 0.0,
            "ShearedCensusCost: CensusParams::lens_step must be 0 (sheared windows keep "
            "step_y everywhere), got ",
            p.lens_step);
    return p;
  }

  void prepareImpl(ImageView<const std::uint8_t> left, ImageView<const std::uint8_t> right,
                   detail::ThreadTeam* team, int threads) {
    if (!sheared()) {
      census_.prepareImpl(left, right, team, threads);
      return;
    }
    requireStereoPair(left, right, "ShearedCensusCost::prepare");
    requireSameSize(right, gx_, "ShearedCensusCost::prepare (right image and shear field)");
    CensusCost& c = census_;
    const CensusParams& p = c.params_;
    c.width_ = left.width();
    c.height_ = left.height();
    c.narrow_ = p.bits() <= 32;
    constexpr int kPad = CensusCost::kPad;
    if (c.narrow_)
      detail::shearedCensusSetup(right, p, gx_, gy_, c.right32_, kPad);
    else
      detail::shearedCensusSetup(right, p, gx_, gy_, c.right_rev_, kPad);
    // The sheared right transform is the slow part: worker 0 does the left transform and the
    // first quarter of the sheared rows, worker 1 the rest (rows are independent).
    const int h = right.height(), split = h / 4;
    auto work = [&](int i) {
      const int y0 = i == 0 ? 0 : split, y1 = i == 0 ? split : h;
      if (c.narrow_) {
        if (i == 0) censusTransform(left, p, c.left32_, c.padded_[0], 0);
        detail::shearedCensusRows(right, p, gx_, gy_, c.right32_, kPad, y0, y1);
      } else {
        if (i == 0) censusTransform(left, p, c.left_desc_, c.padded_[0], 0);
        detail::shearedCensusRows(right, p, gx_, gy_, c.right_rev_, kPad, y0, y1);
      }
    };
    if (team)
      team->run(threads, work);
    else {
      work(0);
      work(1);
    }
  }

  CensusCost census_;
  ImageView<const float> gx_, gy_;
};

}  // namespace f6d::stereo
