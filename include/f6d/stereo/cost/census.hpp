#pragma once
/// @file
/// @brief Census matching cost (Zabih and Woodfill 1994): the Hamming distance between the
/// census descriptors of the left pixel (x, y) and the right pixel (x - d, y).
///
/// The descriptor of a pixel p over a w x h window has one bit per window pixel q != p,
/// set when I(q) < I(p) (CensusMode::Full, w h - 1 bits), or one bit per symmetric pair
/// (p + o, p - o), set when I(p + o) < I(p - o) (CensusMode::CenterSymmetric, (w h - 1) / 2
/// bits; a larger window for the same number of bits). Descriptors have at most 64 bits
/// (e.g. 9x7 full = 62 bits, 11x11 center-symmetric = 60 bits). Image borders are replicated.
/// The cost is popcount(desc_left XOR desc_right) in [0, bits]: invariant to any monotonic
/// change of intensities (gain, offset, gamma), hence robust to the radiometric differences of
/// two cameras and to vignetting that varies slowly over the window.
///
/// Variants elsewhere: right windows sheared by a disparity gradient (ShearedCensusCost,
/// sheared_census.hpp), and, for this or any cost, the costs near a favoured disparity lowered
/// (DisparityPriorCost, disparity_prior.hpp). Here: per-column row steps (setColumnSteps, or
/// CensusParams::lens_step with setLensResolution) and right descriptors shifted per pixel
/// (setRightColumnShift).
///
/// Policy of the matching-cost concept (cost/concept.hpp), cost_type = std::uint8_t.
/// costRow() is vectorised for AVX-512 (VPOPCNTDQ), AVX2 (nibble look-up popcount) and SSE2
/// (SWAR popcount, the x86-64 baseline), each tested bit-exact against the scalar reference
/// (costRowIsa<Isa::Scalar>); isa() says which one costRow() runs (f6d/core/simd.hpp).
///
/// Threading: prepare(left, right, team, threads) transforms both images in bands of rows, one
/// band of each per thread (results independent of the thread count); costRow() is const and
/// re-entrant.

#include <algorithm>
#include <bitset>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <type_traits>
#include <vector>

#include "f6d/core/detail/simd_ops.hpp"
#include "f6d/core/error.hpp"
#include "f6d/core/simd.hpp"
#include "f6d/core/thread_team.hpp"
#include "f6d/image/image.hpp"
#include "f6d/stereo/cost/concept.hpp"
#include "f6d/stereo/cost/policy_base.hpp"

namespace f6d::stereo {

/// Which pixel pairs a census descriptor compares.
enum class CensusMode {
  Full,             ///< every window pixel against the centre
  CenterSymmetric,  ///< pairs placed symmetrically about the centre
  Mean              ///< every window pixel (centre included) against the window mean
};

/// Parameters of the census transform.
struct CensusParams {
  int window_width = 9;   ///< samples per row, odd, >= 3
  int window_height = 7;  ///< samples per column, odd, >= 1
  CensusMode mode = CensusMode::Full;
  /// Spacing of the samples in pixels (sparse census, Zabih and Woodfill 1994; Hirschmueller
  /// and Scharstein 2009): the window spans (window_width - 1) step_x + 1 columns and
  /// (window_height - 1) step_y + 1 rows with the same number of bits. For images sampled finer
  /// than the optics resolve (a cylindrical rectification of a fisheye, vertically), a step of 2
  /// compares pixels that carry independent information.
  int step_x = 1;
  int step_y = 1;
  /// Window rows spaced by the lens's resolution (0: off, step_y everywhere): in column x the
  /// rows are k(x) = clamp(round(lens_step / s(x)), 1, kMaxCensusColumnStep) apart, s(x) the
  /// source (lens) pixels one rectified row spans there (CensusCost::setLensResolution, which
  /// the pipeline's matcher adapter calls once per rig; 1 / 1.8 in the middle of the paper's
  /// cylinder, 1 / 5 at 75 degrees azimuth). In [0, 16].
  double lens_step = 0.0;

  int extentX() const { return (window_width - 1) * step_x + 1; }   ///< columns spanned
  int extentY() const { return (window_height - 1) * step_y + 1; }  ///< rows spanned

  /// Number of descriptor bits.
  int bits() const {
    const int n = window_width * window_height - 1;
    return mode == CensusMode::Full ? n : mode == CensusMode::Mean ? n + 1 : n / 2;
  }
  /// Throws InvalidArgument naming the offending parameter.
  void validate() const {
    require(window_width >= 3 && window_width % 2 == 1,
            "CensusParams: window_width must be odd and >= 3, got ", window_width);
    require(window_height >= 1 && window_height % 2 == 1,
            "CensusParams: window_height must be odd and >= 1, got ", window_height);
    require(step_x >= 1 && step_y >= 1, "CensusParams: step_x and step_y must be >= 1, got ",
            step_x, " and ", step_y);
    require(extentX() <= 31 && extentY() <= 31, "CensusParams: window larger than 31x31 pixels (",
            window_width, "x", window_height, " samples, step ", step_x, "x", step_y, ")");
    require(bits() <= 64, "CensusParams: window ", window_width, "x", window_height, " needs ",
            bits(), " descriptor bits, at most 64 are supported");
    require(std::isfinite(lens_step) && lens_step >= 0.0 && lens_step <= 16.0,
            "CensusParams: lens_step must be in [0, 16], got ", lens_step);
  }
};

/// Largest per-column vertical step of censusTransform's `column_step_y`.
inline constexpr int kMaxCensusColumnStep = 8;

/// @brief Computes census descriptors of `img` (window and mode of `p`, borders replicated)
/// into `out`; `padded` is a scratch image reused between calls.
/// @param reverse_pad 0: out(x, y) = descriptor of (x, y), out has img's size. > 0: out has
///   width + 2 reverse_pad columns, out(j + reverse_pad, y) = descriptor of
///   (clamp(width - 1 - j), y) for j in [-reverse_pad, width - 1 + reverse_pad] (the layout
///   of CensusCost's right descriptors).
/// @param column_step_y null: p.step_y everywhere. Else one value per image column in
///   [1, kMaxCensusColumnStep] replacing p.step_y there: the descriptor of (x, y) is the one
///   censusTransform gives with step_y = column_step_y[x] (windows of at most 61 rows;
///   InvalidArgument otherwise).
/// (D = std::uint64_t, or std::uint32_t for descriptors of at most 32 bits.)
template <class D = std::uint64_t>
void censusTransform(ImageView<const std::uint8_t> img, const CensusParams& p, Image<D>& out,
                     Image<std::uint8_t>& padded, int reverse_pad = 0,
                     const std::uint8_t* column_step_y = nullptr);

namespace detail {
/// censusTransform split in two: the padded image, the sample offsets and the output size
/// (censusSetup), then any rows (censusRows), so that bands of rows can run on several threads.
struct CensusJob {
  CensusParams p;
  const std::uint8_t* column_step_y = nullptr;
  ImageView<const std::uint8_t> pad;
  int w = 0, h = 0, rx = 0, ry = 0, n = 0, reverse_pad = 0;
  int offx[kMaxCensusColumnStep + 1][64], offy[kMaxCensusColumnStep + 1][64];
};
template <class D>
void censusSetup(ImageView<const std::uint8_t> img, const CensusParams& p, Image<D>& out,
                 Image<std::uint8_t>& padded, int reverse_pad, const std::uint8_t* column_step_y,
                 CensusJob& job);
template <class D>
void censusRows(const CensusJob& job, Image<D>& out, int y0, int y1);

/// The sample offsets of a descriptor, one per bit in bit order (most significant first):
/// raster order over the window without the centre (Full), with it (Mean), or its first half
/// (CenterSymmetric: offset o compares p + o with p - o). Returns their number (<= 64).
inline int censusOffsets(const CensusParams& p, int* ox, int* oy) {
  const int rx = (p.extentX() - 1) / 2, ry = (p.extentY() - 1) / 2;
  int n = 0;
  for (int dy = -ry; dy <= ry; dy += p.step_y)
    for (int dx = -rx; dx <= rx; dx += p.step_x) {
      const bool before_centre = dy < 0 || (dy == 0 && dx < 0);
      if ((dx == 0 && dy == 0 && p.mode != CensusMode::Mean) ||
          (p.mode == CensusMode::CenterSymmetric && !before_centre))
        continue;
      ox[n] = dx;
      oy[n] = dy;
      ++n;
    }
  return n;
}

}  // namespace detail

namespace detail {
/// Rows of an image stored reversed and padded (column j + pad = image column w - 1 - j) are
/// shifted per pixel: new(c) = old(clamp(c - g(c, y))), for the image rows y0..y1 of g, each
/// stored as `planes` consecutive rows of img. `tmp` is a reusable row buffer.
template <class T>
void shiftReversedRows(Image<T>& img, ImageView<const std::int16_t> g, int pad, int y0, int y1,
                       int planes, std::vector<std::uint64_t>& tmp) {
  static_assert(sizeof(T) <= sizeof(std::uint64_t), "shiftReversedRows: element too large");
  const int w = g.width();
  if (tmp.size() < std::size_t(w)) tmp.resize(std::size_t(w));
  std::uint64_t* row_copy = tmp.data();
  for (int y = y0; y < y1; ++y) {
    const std::int16_t* gy = g.row(y);
    for (int p = 0; p < planes; ++p) {
      T* row = img.row(planes * y + p) + pad;
      std::copy(row, row + w, row_copy);
      for (int c = 0; c < w; ++c) {
        const int src = std::clamp(c - int(gy[c]), 0, w - 1);
        row[w - 1 - c] = T(row_copy[w - 1 - src]);
      }
    }
  }
}
}  // namespace detail

namespace detail {
/// Per column, the census row step of CensusParams::lens_step for `source_per_row` source
/// pixels per rectified row (1 where it is not positive).
inline std::vector<std::uint8_t> lensColumnSteps(double lens_step,
                                                 const std::vector<double>& source_per_row) {
  std::vector<std::uint8_t> k(source_per_row.size(), std::uint8_t(1));
  for (std::size_t x = 0; x < k.size(); ++x) {
    const double s = source_per_row[x];
    if (!(s > 1e-9)) continue;
    const long v = std::lround(lens_step / s);
    k[x] = std::uint8_t(std::clamp<long>(v, 1, kMaxCensusColumnStep));
  }
  return k;
}
}  // namespace detail

class ShearedCensusCost;

/// @brief The census matching cost (see the file comment).
class CensusCost : public CostPolicy<CensusCost> {
 public:
  using cost_type = std::uint8_t;
  static constexpr const char* kName = "census";
  /// Columns of replicated descriptors on each side of the reversed right descriptor rows.
  static constexpr int kPad = kCostChunk;

  /// Throws InvalidArgument for bad parameters or an instruction set that is not usable here.
  explicit CensusCost(CensusParams params = {}, Isa isa = bestIsa())
      : params_(params), isa_(checkedIsa(isa, "CensusCost")) {
    params_.validate();
  }

  /// Instruction set of costRow() (f6d/core/simd.hpp); setIsa throws InvalidArgument when it is
  /// not usable here.
  Isa isa() const noexcept { return isa_; }
  void setIsa(Isa isa) { isa_ = checkedIsa(isa, "CensusCost"); }

  const CensusParams& params() const noexcept { return params_; }
  /// Changes the window; takes effect at the next prepare(). Throws InvalidArgument.
  void setParams(const CensusParams& p) {
    p.validate();
    params_ = p;
  }
  int maxCost() const noexcept { return params_.bits(); }

  /// @brief Right descriptors shifted per pixel after the transform: R'(x, y) = R(x - g(x, y), y)
  /// (clamped to the image), so that the cost at disparity r compares the left window with
  /// the right window at x - r - g(x - r, y) -- windows of the unwarped image, unlike matching
  /// a warped image (RoadAligned in pipeline/road_aligned.hpp). Empty switches it off. The
  /// view must outlive the next prepare(), whose images must have its size.
  void setRightColumnShift(ImageView<const std::int16_t> g) { shift_ = g; }

  /// @brief Vertical sample step per column, replacing params().step_y: the rows of the window
  /// of a left pixel in column x are step_left[x] apart, those of a right pixel in column x
  /// step_right[x] apart (censusTransform's column_step_y; setLensResolution derives them
  /// from the lens). Each in [1, kMaxCensusColumnStep]; empty vectors switch it off. Sizes are
  /// checked by prepare().
  void setColumnSteps(std::vector<std::uint8_t> step_left, std::vector<std::uint8_t> step_right) {
    require(step_left.size() == step_right.size(),
            "CensusCost::setColumnSteps: left and right steps differ in length (", step_left.size(),
            " and ", step_right.size(), ")");
    step_left_ = std::move(step_left);
    step_right_ = std::move(step_right);
  }
  bool columnSteps() const noexcept { return !step_left_.empty(); }
  /// @brief With CensusParams::lens_step > 0, the column steps of the lens's resolution: per
  /// column of each side, the source pixels one rectified row spans (0: unknown, step 1;
  /// DenseStereoTraits' prepare gives them from the rectification). No effect with lens_step
  /// 0. Applies the params() of now (call it again after setParams).
  void setLensResolution(const std::vector<double>& left, const std::vector<double>& right) {
    if (params_.lens_step > 0.0)
      setColumnSteps(detail::lensColumnSteps(params_.lens_step, left),
                     detail::lensColumnSteps(params_.lens_step, right));
  }
  const std::vector<std::uint8_t>& columnStepsLeft() const noexcept { return step_left_; }
  const std::vector<std::uint8_t>& columnStepsRight() const noexcept { return step_right_; }

  // prepare(left, right) and its team form (the left and the right transform on two
  // threads), and costRow() with the kernels of isa(): CostPolicy. Census descriptors of both
  // images, the right ones stored reversed and padded so that the cost row is a contiguous
  // scan. Throws InvalidArgument for empty or mismatched images.

  /// costRow() with an explicit instruction set (tests compare them bit for bit).
  template <Isa I>
  void costRowIsa(int y, const CostRowLayout& layout, cost_type* out) const;

  /// True when the descriptors of the last prepare() had at most 32 bits (stored as uint32).
  bool narrowDescriptors() const noexcept { return narrow_; }
  /// Bytes held by the policy's buffers.
  std::size_t workspaceBytes() const noexcept {
    return sizeof(std::uint64_t) * std::size_t(left_desc_.stride() * left_desc_.height() +
                                               right_rev_.stride() * right_rev_.height()) +
           sizeof(std::uint32_t) * std::size_t(left32_.stride() * left32_.height() +
                                               right32_.stride() * right32_.height()) +
           std::size_t(padded_[0].stride() * padded_[0].height() +
                       padded_[1].stride() * padded_[1].height());
  }
  /// Bytes the policy needs for images of size s (window independent).
  static std::size_t workspaceBytesFor(Size s) {
    const auto w = std::size_t(Image<std::uint64_t>::alignedStride(s.width));
    const auto wr = std::size_t(Image<std::uint64_t>::alignedStride(s.width + 2 * kPad));
    const auto wp = std::size_t(Image<std::uint8_t>::alignedStride(s.width + 30));
    return 8 * std::size_t(s.height) * (w + wr) + 2 * wp * std::size_t(s.height + 60);
  }

 private:
  friend class CostPolicy<CensusCost>;
  friend class ShearedCensusCost;  // writes its sheared right descriptors into this layout

  void prepareImpl(ImageView<const std::uint8_t> left, ImageView<const std::uint8_t> right,
                   detail::ThreadTeam* team, int threads) {
    requireStereoPair(left, right, "CensusCost::prepare");
    width_ = left.width();
    height_ = left.height();
    narrow_ = params_.bits() <= 32;
    const std::uint8_t* sl = nullptr;
    const std::uint8_t* sr = nullptr;
    if (columnSteps()) {
      require(step_left_.size() == std::size_t(width_),
              "CensusCost::prepare: column steps for width ", step_left_.size(),
              ", images of width ", width_);
      sl = step_left_.data();
      sr = step_right_.data();
    }
    // Both transforms set up here, then their rows in bands, one band of each image per
    // thread (rows are independent: the result does not depend on the thread count).
    detail::CensusJob jl, jr;
    if (narrow_) {
      detail::censusSetup(left, params_, left32_, padded_[0], 0, sl, jl);
      detail::censusSetup(right, params_, right32_, padded_[1], kPad, sr, jr);
    } else {
      detail::censusSetup(left, params_, left_desc_, padded_[0], 0, sl, jl);
      detail::censusSetup(right, params_, right_rev_, padded_[1], kPad, sr, jr);
    }
    const int bands = team ? std::clamp(threads, 1, height_) : 1;
    auto work = [&](int i) {
      const int y0 = int(std::int64_t(height_) * i / bands);
      const int y1 = int(std::int64_t(height_) * (i + 1) / bands);
      if (narrow_) {
        detail::censusRows(jl, left32_, y0, y1);
        detail::censusRows(jr, right32_, y0, y1);
      } else {
        detail::censusRows(jl, left_desc_, y0, y1);
        detail::censusRows(jr, right_rev_, y0, y1);
      }
    };
    if (bands > 1)
      team->runEach(bands, work);
    else
      work(0);
    if (!shift_.empty()) {
      requireSameSize(right, shift_, "CensusCost::prepare (right image and column shift)");
      if (narrow_)
        detail::shiftReversedRows(right32_, shift_, kPad, 0, height_, 1, shift_row_);
      else
        detail::shiftReversedRows(right_rev_, shift_, kPad, 0, height_, 1, shift_row_);
    }
  }

  CensusParams params_;
  Isa isa_ = Isa::Scalar;
  int width_ = 0, height_ = 0;
  Image<std::uint64_t> left_desc_, right_rev_;  // descriptors of more than 32 bits
  Image<std::uint32_t> left32_, right32_;       // of at most 32 bits (half the memory and work)
  bool narrow_ = false;
  Image<std::uint8_t> padded_[2];
  ImageView<const std::int16_t> shift_;
  std::vector<std::uint64_t> shift_row_;              // one row of descriptors (reused)
  std::vector<std::uint8_t> step_left_, step_right_;  // per-column vertical steps (or empty)
};

// ---------------------------------------------------------------------------------------------
// Implementation
// ---------------------------------------------------------------------------------------------

namespace detail {

template <class D>
void censusSetup(ImageView<const std::uint8_t> img, const CensusParams& p, Image<D>& out,
                 Image<std::uint8_t>& padded, int reverse_pad, const std::uint8_t* column_step_y,
                 CensusJob& job) {
  static_assert(std::is_same_v<D, std::uint64_t> || std::is_same_v<D, std::uint32_t>,
                "censusTransform: descriptors are uint64 or uint32");
  require(sizeof(D) == 8 || p.bits() <= 32, "censusTransform: ", p.bits(),
          " descriptor bits do not fit 32-bit descriptors");
  requireNonEmpty(img, "censusTransform");
  require(reverse_pad >= 0, "censusTransform: reverse_pad must be >= 0, got ", reverse_pad);
  p.validate();
  const int w = img.width(), h = img.height();
  // Per-column vertical steps: the largest sets the padding; offsets per distinct step.
  int kmax = p.step_y;
  if (column_step_y) {
    kmax = 1;
    for (int x = 0; x < w; ++x) {
      require(column_step_y[x] >= 1 && column_step_y[x] <= kMaxCensusColumnStep,
              "censusTransform: column step of column ", x, " must be in [1, ",
              kMaxCensusColumnStep, "], got ", int(column_step_y[x]));
      kmax = std::max(kmax, int(column_step_y[x]));
    }
    require((p.window_height - 1) * kmax + 1 <= 61, "censusTransform: column step ", kmax,
            " makes the ", p.window_height, "-row window span more than 61 rows");
  }
  const int rx = (p.extentX() - 1) / 2, ry = (p.window_height - 1) / 2 * kmax;
  // Replicated border of rx columns and ry rows.
  padded.resize(w + 2 * rx, h + 2 * ry);
  for (int y = 0; y < h + 2 * ry; ++y) {
    const std::uint8_t* s = img.row(std::clamp(y - ry, 0, h - 1));
    std::uint8_t* d = padded.row(y);
    std::memset(d, s[0], std::size_t(rx));
    std::memcpy(d + rx, s, std::size_t(w));
    std::memset(d + rx + w, s[w - 1], std::size_t(rx));
  }
  // Sample offsets: slot 0 with p.step_y, slot k with the column step k (same count).
  job.n = detail::censusOffsets(p, job.offx[0], job.offy[0]);
  for (int k = 1; column_step_y && k <= kmax; ++k) {
    CensusParams pk = p;
    pk.step_y = k;
    detail::censusOffsets(pk, job.offx[k], job.offy[k]);
  }
  out.resize(w + 2 * reverse_pad, h);
  job.p = p;
  job.column_step_y = column_step_y;
  job.pad = padded.view();
  job.w = w;
  job.h = h;
  job.rx = rx;
  job.ry = ry;
  job.reverse_pad = reverse_pad;
}

/// Rows [y0, y1) of the transform prepared by censusSetup.
template <class D>
void censusRows(const CensusJob& job, Image<D>& out, int y0, int y1) {
  const CensusParams& p = job.p;
  const std::uint8_t* column_step_y = job.column_step_y;
  const int w = job.w, rx = job.rx, ry = job.ry, n = job.n, reverse_pad = job.reverse_pad;
  const auto& offx = job.offx;
  const auto& offy = job.offy;
  const CensusMode mode = p.mode;
  // Mean mode: the rounded window mean is computed per block of the output row.
  const ImageView<const std::uint8_t> pad = job.pad;
  constexpr int kBlock = 256;
  alignas(64) std::uint8_t bits8[kBlock];
  alignas(64) std::uint64_t acc[kBlock];
  for (int y = y0; y < y1; ++y) {
    const std::uint8_t* centre = pad.row(y + ry) + rx;
    D* orow = out.row(y);
    // Blocks of at most kBlock columns with one vertical step.
    for (int xb = 0, nb = 0; xb < w; xb += nb) {
      const int k = column_step_y ? int(column_step_y[xb]) : 0;  // offset slot
      nb = std::min(kBlock, w - xb);
      if (column_step_y)
        for (int x = 1; x < nb; ++x)
          if (column_step_y[xb + x] != k) {
            nb = x;
            break;
          }
      const int* ox = offx[k];
      const int* oy = offy[k];
      const int step_y = k > 0 ? k : p.step_y;
      const int ryk = (p.window_height - 1) / 2 * step_y;
      alignas(64) std::uint8_t mean[kBlock];
      if (mode == CensusMode::Mean) {
        alignas(64) std::uint32_t sum[kBlock] = {};
        for (int dy = -ryk; dy <= ryk; dy += step_y) {
          const std::uint8_t* a = pad.row(y + ry + dy) + xb;
          for (int dx = 0; dx < 2 * rx + 1; dx += p.step_x)
            for (int x = 0; x < nb; ++x) sum[x] += a[x + dx];
        }
        const std::uint32_t cnt = std::uint32_t(p.window_width * p.window_height);
        for (int x = 0; x < nb; ++x) mean[x] = std::uint8_t((sum[x] + cnt / 2) / cnt);
      }
      std::fill(acc, acc + nb, std::uint64_t(0));
      // Bits are produced 8 at a time in bytes (vectorises well), then appended.
      for (int g = 0; g < n; g += 8) {
        const int ge = std::min(n, g + 8);
        std::fill(bits8, bits8 + nb, std::uint8_t(0));
        for (int i = g; i < ge; ++i) {
          const std::uint8_t* a = pad.row(y + ry + oy[i]) + rx + ox[i] + xb;
          if (mode == CensusMode::Mean) {
            for (int x = 0; x < nb; ++x)
              bits8[x] = std::uint8_t((bits8[x] << 1) | (a[x] < mean[x] ? 1 : 0));
          } else if (mode == CensusMode::Full) {
            const std::uint8_t* c = centre + xb;
            for (int x = 0; x < nb; ++x)
              bits8[x] = std::uint8_t((bits8[x] << 1) | (a[x] < c[x] ? 1 : 0));
          } else {
            const std::uint8_t* b = pad.row(y + ry - oy[i]) + rx - ox[i] + xb;
            for (int x = 0; x < nb; ++x)
              bits8[x] = std::uint8_t((bits8[x] << 1) | (a[x] < b[x] ? 1 : 0));
          }
        }
        const int shift = ge - g;
        for (int x = 0; x < nb; ++x) acc[x] = (acc[x] << shift) | bits8[x];
      }
      if (reverse_pad == 0) {
        for (int x = 0; x < nb; ++x) orow[xb + x] = D(acc[x]);
      } else {
        // descriptor of column xb + x goes to j = w - 1 - (xb + x)
        D* o = orow + reverse_pad + (w - 1 - xb);
        for (int x = 0; x < nb; ++x) o[-x] = D(acc[x]);
      }
    }
    if (reverse_pad > 0) {
      D* o = orow + reverse_pad;
      for (int j = -reverse_pad; j < 0; ++j) o[j] = o[0];
      for (int j = w; j < w + reverse_pad; ++j) o[j] = o[w - 1];
    }
  }
}
}  // namespace detail

template <class D>
void censusTransform(ImageView<const std::uint8_t> img, const CensusParams& p, Image<D>& out,
                     Image<std::uint8_t>& padded, int reverse_pad,
                     const std::uint8_t* column_step_y) {
  detail::CensusJob job;
  detail::censusSetup(img, p, out, padded, reverse_pad, column_step_y, job);
  detail::censusRows(job, out, 0, job.h);
}

namespace detail {

inline int popcount64(std::uint64_t v) noexcept {
#if defined(__GNUC__)
  return __builtin_popcountll(v);
#else
  return int(std::bitset<64>(v).count());
#endif
}

#if F6D_HAVE_SSE2
/// Bit counts of every byte (SWAR; f6d/core/detail/simd_ops.hpp).
using PopcountSse2 = f6d::detail::LaneOps<Isa::Sse2, std::uint8_t>;
/// 16 costs popcount(l ^ r[k]), k = 0..15, as 16 bytes in order (64-bit descriptors).
inline __m128i censusCost16Sse2(__m128i l, const std::uint64_t* r) {
  __m128i c[8];  // qword popcounts (< 65, low word of each qword)
  for (int i = 0; i < 8; ++i)
    c[i] = _mm_sad_epu8(PopcountSse2::popcount(_mm_xor_si128(
                            l, _mm_loadu_si128(reinterpret_cast<const __m128i*>(r) + i))),
                        _mm_setzero_si128());
  // dwords [a 0 b 0] and [c 0 d 0] -> words [a 0 b 0 c 0 d 0] (= dwords a b c d) -> ...
  const __m128i w01 = _mm_packs_epi32(c[0], c[1]), w23 = _mm_packs_epi32(c[2], c[3]);
  const __m128i w45 = _mm_packs_epi32(c[4], c[5]), w67 = _mm_packs_epi32(c[6], c[7]);
  const __m128i lo = _mm_packs_epi32(w01, w23), hi = _mm_packs_epi32(w45, w67);  // 8 words each
  return _mm_packus_epi16(lo, hi);
}
/// 16 costs popcount(l ^ r[k]), k = 0..15, as 16 bytes in order (32-bit descriptors).
inline __m128i censusCost16Sse2(__m128i l, const std::uint32_t* r) {
  const __m128i ones = _mm_set1_epi16(1), low = _mm_set1_epi16(0xFF);
  __m128i c[4];  // dword popcounts
  for (int i = 0; i < 4; ++i) {
    const __m128i b = PopcountSse2::popcount(
        _mm_xor_si128(l, _mm_loadu_si128(reinterpret_cast<const __m128i*>(r) + i)));
    const __m128i w = _mm_add_epi16(_mm_and_si128(b, low), _mm_srli_epi16(b, 8));
    c[i] = _mm_madd_epi16(w, ones);
  }
  return _mm_packus_epi16(_mm_packs_epi32(c[0], c[1]), _mm_packs_epi32(c[2], c[3]));
}
#endif

// Cost rows: lrow the left descriptors of the row, rrow the reversed right ones positioned so
// that (rrow - x)[k] is the right descriptor at x - (d_base + k).

/// Scalar reference (D = uint64 or uint32 descriptors).
template <class D>
inline void censusCostRowScalar(const D* lrow, const D* rrow, const CostRowLayout& layout,
                                std::uint8_t* out) {
  for (int x = 0; x < layout.width; ++x) {
    const int sb = layout.span_begin[x], se = layout.span_end[x];
    std::uint8_t* o = out + layout.offset[x] - sb;
    const D* r = rrow - x;
    for (int k = sb; k < se; ++k) o[k] = std::uint8_t(popcount64(std::uint64_t(lrow[x] ^ r[k])));
  }
}

#if F6D_HAVE_SSE2
template <class D>
inline void censusCostRowSse2(const D* lrow, const D* rrow, const CostRowLayout& layout,
                              std::uint8_t* out) {
  for (int x = 0; x < layout.width; ++x) {
    const int sb = layout.span_begin[x], se = layout.span_end[x];
    std::uint8_t* o = out + layout.offset[x] - sb;
    const D* r = rrow - x;
    const __m128i vl = sizeof(D) == 8 ? _mm_set1_epi64x(static_cast<long long>(lrow[x]))
                                      : _mm_set1_epi32(static_cast<int>(lrow[x]));
    for (int k = sb; k < se; k += 16)
      _mm_storeu_si128(reinterpret_cast<__m128i*>(o + k), censusCost16Sse2(vl, r + k));
  }
}
#endif

#if F6D_HAVE_AVX2
F6D_TARGET_AVX2_BEGIN
using PopcountAvx2 = f6d::detail::LaneOps<Isa::Avx2, std::uint8_t>;
/// Popcount of each 64-bit lane (byte counts by nibble look-up, Mula's method, then summed).
inline __m256i popcountEpi64Avx2(__m256i v) {
  return _mm256_sad_epu8(PopcountAvx2::popcount(v), _mm256_setzero_si256());
}
/// 16 popcounts (of l XOR r[0..15]) as 16 uint16 in order.
inline __m256i censusCost16Avx2(__m256i l, const std::uint64_t* r) {
  const __m256i c0 = popcountEpi64Avx2(
      _mm256_xor_si256(l, _mm256_loadu_si256(reinterpret_cast<const __m256i*>(r))));
  const __m256i c1 = popcountEpi64Avx2(
      _mm256_xor_si256(l, _mm256_loadu_si256(reinterpret_cast<const __m256i*>(r + 4))));
  const __m256i c2 = popcountEpi64Avx2(
      _mm256_xor_si256(l, _mm256_loadu_si256(reinterpret_cast<const __m256i*>(r + 8))));
  const __m256i c3 = popcountEpi64Avx2(
      _mm256_xor_si256(l, _mm256_loadu_si256(reinterpret_cast<const __m256i*>(r + 12))));
  // 32-bit elements per 128-bit lane: p01 = [r0 r1 r4 r5 | r2 r3 r6 r7] (each < 65536).
  const __m256i p01 = _mm256_packus_epi32(c0, c1);
  const __m256i p23 = _mm256_packus_epi32(c2, c3);
  // 16-bit: [r0 r1 r4 r5 r8 r9 r12 r13 | r2 r3 r6 r7 r10 r11 r14 r15] as pairs e0..e7.
  const __m256i q = _mm256_packus_epi32(p01, p23);
  return _mm256_permutevar8x32_epi32(q, _mm256_setr_epi32(0, 4, 1, 5, 2, 6, 3, 7));
}

inline void censusCostRowAvx2(const std::uint64_t* lrow, const std::uint64_t* rrow,
                              const CostRowLayout& layout, std::uint8_t* out) {
  for (int x = 0; x < layout.width; ++x) {
    const int sb = layout.span_begin[x], se = layout.span_end[x];
    std::uint8_t* o = out + layout.offset[x] - sb;
    const std::uint64_t* r = rrow - x;
    const __m256i vl = _mm256_set1_epi64x(static_cast<long long>(lrow[x]));
    for (int k = sb; k < se; k += 32) {
      const __m256i a = censusCost16Avx2(vl, r + k);
      const __m256i b = censusCost16Avx2(vl, r + k + 16);
      const __m256i p = _mm256_permute4x64_epi64(_mm256_packus_epi16(a, b), 0xD8);
      _mm256_storeu_si256(reinterpret_cast<__m256i*>(o + k), p);
    }
  }
}

inline void censusCostRowAvx2(const std::uint32_t* lrow, const std::uint32_t* rrow,
                              const CostRowLayout& layout, std::uint8_t* out) {
  const __m256i ones8 = _mm256_set1_epi8(1), ones16 = _mm256_set1_epi16(1);
  for (int x = 0; x < layout.width; ++x) {
    const int sb = layout.span_begin[x], se = layout.span_end[x];
    std::uint8_t* o = out + layout.offset[x] - sb;
    const std::uint32_t* r = rrow - x;
    const __m256i vl = _mm256_set1_epi32(static_cast<int>(lrow[x]));
    auto cnt = [&](const std::uint32_t* p) {  // 8 popcounts as dwords
      const __m256i c8 = PopcountAvx2::popcount(
          _mm256_xor_si256(vl, _mm256_loadu_si256(reinterpret_cast<const __m256i*>(p))));
      return _mm256_madd_epi16(_mm256_maddubs_epi16(c8, ones8), ones16);
    };
    for (int k = sb; k < se; k += 32) {
      // dwords -> words (per 128-bit lane) -> bytes, then fix the lane order.
      const __m256i w01 = _mm256_packus_epi32(cnt(r + k), cnt(r + k + 8));
      const __m256i w23 = _mm256_packus_epi32(cnt(r + k + 16), cnt(r + k + 24));
      const __m256i b = _mm256_packus_epi16(w01, w23);
      const __m256i fixed =
          _mm256_permutevar8x32_epi32(b, _mm256_setr_epi32(0, 4, 1, 5, 2, 6, 3, 7));
      _mm256_storeu_si256(reinterpret_cast<__m256i*>(o + k), fixed);
    }
  }
}
F6D_TARGET_END
#endif

#if F6D_HAVE_AVX512
F6D_TARGET_AVX512_BEGIN
/// 64 costs at a time: eight vectors of eight 64-bit popcounts (each < 256) are merged
/// byte-wise (vector i -> byte i of every qword), then one byte permutation transposes the
/// 8x8 byte matrix into lane order.
inline void censusCostRowAvx512(const std::uint64_t* lrow, const std::uint64_t* rrow,
                                const CostRowLayout& layout, std::uint8_t* out) {
  const __m512i transpose = _mm512_set_epi8(
      63, 55, 47, 39, 31, 23, 15, 7, 62, 54, 46, 38, 30, 22, 14, 6, 61, 53, 45, 37, 29, 21, 13, 5,
      60, 52, 44, 36, 28, 20, 12, 4, 59, 51, 43, 35, 27, 19, 11, 3, 58, 50, 42, 34, 26, 18, 10, 2,
      57, 49, 41, 33, 25, 17, 9, 1, 56, 48, 40, 32, 24, 16, 8, 0);
  for (int x = 0; x < layout.width; ++x) {
    const int sb = layout.span_begin[x], se = layout.span_end[x];
    std::uint8_t* o = out + layout.offset[x] - sb;
    const std::uint64_t* r = rrow - x;
    const __m512i vl = _mm512_set1_epi64(static_cast<long long>(lrow[x]));
    for (int k = sb; k < se; k += 64) {
      __m512i acc = _mm512_popcnt_epi64(_mm512_xor_si512(vl, _mm512_loadu_si512(r + k)));
      for (int i = 1; i < 8; ++i) {
        const __m512i c =
            _mm512_popcnt_epi64(_mm512_xor_si512(vl, _mm512_loadu_si512(r + k + 8 * i)));
        acc = _mm512_or_si512(acc, _mm512_maskz_slli_epi64(0xFF, c, unsigned(8 * i)));
      }
      _mm512_storeu_si512(o + k, _mm512_maskz_permutexvar_epi8(~0ULL, transpose, acc));
    }
  }
}

/// 64 costs: four vectors of sixteen 32-bit popcounts merged byte-wise (vector i -> byte i of
/// every dword), then a byte permutation transposes the 4 x 16 matrix.
inline void censusCostRowAvx512(const std::uint32_t* lrow, const std::uint32_t* rrow,
                                const CostRowLayout& layout, std::uint8_t* out) {
  const __m512i transpose = _mm512_set_epi8(
      63, 59, 55, 51, 47, 43, 39, 35, 31, 27, 23, 19, 15, 11, 7, 3, 62, 58, 54, 50, 46, 42, 38, 34,
      30, 26, 22, 18, 14, 10, 6, 2, 61, 57, 53, 49, 45, 41, 37, 33, 29, 25, 21, 17, 13, 9, 5, 1, 60,
      56, 52, 48, 44, 40, 36, 32, 28, 24, 20, 16, 12, 8, 4, 0);
  for (int x = 0; x < layout.width; ++x) {
    const int sb = layout.span_begin[x], se = layout.span_end[x];
    std::uint8_t* o = out + layout.offset[x] - sb;
    const std::uint32_t* r = rrow - x;
    const __m512i vl = _mm512_set1_epi32(static_cast<int>(lrow[x]));
    for (int k = sb; k < se; k += 64) {
      __m512i acc = _mm512_popcnt_epi32(_mm512_xor_si512(vl, _mm512_loadu_si512(r + k)));
      for (int i = 1; i < 4; ++i) {
        const __m512i c =
            _mm512_popcnt_epi32(_mm512_xor_si512(vl, _mm512_loadu_si512(r + k + 16 * i)));
        acc = _mm512_or_si512(acc, _mm512_maskz_slli_epi32(0xFFFF, c, unsigned(8 * i)));
      }
      _mm512_storeu_si512(o + k, _mm512_maskz_permutexvar_epi8(~0ULL, transpose, acc));
    }
  }
}
F6D_TARGET_END
#endif

/// The cost row with the kernels of I (spans are multiples of kCostChunk = 64 entries).
template <Isa I, class D>
inline void censusCostRow(const D* lrow, const D* rrow, const CostRowLayout& layout,
                          std::uint8_t* out) {
  static_assert(kCostChunk % 64 == 0, "census cost rows step 64 disparities at a time");
  if constexpr (I == Isa::Scalar) censusCostRowScalar(lrow, rrow, layout, out);
#if F6D_HAVE_SSE2
  if constexpr (I == Isa::Sse2) censusCostRowSse2(lrow, rrow, layout, out);
#endif
#if F6D_HAVE_AVX2
  if constexpr (I == Isa::Avx2) censusCostRowAvx2(lrow, rrow, layout, out);
#endif
#if F6D_HAVE_AVX512
  if constexpr (I == Isa::Avx512) censusCostRowAvx512(lrow, rrow, layout, out);
#endif
}

}  // namespace detail

template <Isa I>
void CensusCost::costRowIsa(int y, const CostRowLayout& layout, cost_type* out) const {
  static_assert(isaCompiled(I), "CensusCost: this instruction set is not compiled in");
  if (narrow_) {
    const std::uint32_t* rrow = right32_.row(y) + kPad + (width_ - 1) + layout.d_base;
    detail::censusCostRow<I>(left32_.row(y), rrow, layout, out);
  } else {
    const std::uint64_t* rrow = right_rev_.row(y) + kPad + (width_ - 1) + layout.d_base;
    detail::censusCostRow<I>(left_desc_.row(y), rrow, layout, out);
  }
}

}  // namespace f6d::stereo
