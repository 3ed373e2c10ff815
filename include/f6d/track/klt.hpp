#pragma once
/// @file
/// @brief Pyramidal Lucas-Kanade feature tracking (Bouguet's form) seeded by a prediction, for
/// 6D Vision (paper Section 6.1: the Kalman filters' predicted image positions seed the KLT).
///
/// Model: for a point p in the previous frame I and its estimate q in the current frame J,
/// Gauss-Newton on sum_window (J(q + s) - I(p + s))^2 with the previous frame's gradient
/// (the 2x2 matrix G = sum [Ix^2, Ix Iy; Ix Iy, Iy^2] is computed once per level):
///     q <- q - G^-1 sum (J(q + s) - I(p + s)) [Ix, Iy](p + s),
/// until the step is below `epsilon` px or after `max_iterations`, from the coarsest level used
/// down to level 0 (positions scale by 2 per level, f6d/image/pyramid.hpp). Windows are w x w
/// (w odd), interpolated bilinearly with 14-bit fixed-point weights; derivatives are 3x3
/// Scharr. A point with a finite prediction starts there and uses `levels_predicted` levels;
/// one without (NaN) starts at its previous position and uses all `levels`.
///
/// Checks, in this order (TrackStatus): the point or its estimate leaves the image
/// (kOutOfImage); the window's gradient matrix has a smaller eigenvalue below `min_eigenvalue`
/// ((grey levels / px)^2, per window pixel) at level 0 (kNoTexture; at coarser levels such a
/// level is skipped); a non-finite step, or a step still above 0.5 px after max_iterations at
/// level 0 (kDiverged); the mean absolute grey difference over the window at the result above
/// `max_residual` (kResidual); tracking the result back to the previous frame (started at
/// result - predicted motion, or at the result without prediction) misses p by more than
/// `fb_threshold` px (kForwardBackward; fb_threshold <= 0 disables it).
///
/// Frames: pushFrame(image) builds the new frame's pyramid (with a reflected border of
/// window / 2 + 24 px at every level) and its Scharr derivatives (computed inside the image,
/// 0 in the border, so window parts outside the image do not steer the estimate, as in
/// OpenCV) into reused buffers and makes the previous frame the reference; track() goes from
/// the previous to the current frame.
///
/// Determinism: the window sums are exact integers for every instruction set (SIMD kernels in
/// detail/track_kernels_isa.hpp), and all float arithmetic is one scalar code path, so results
/// are bit-identical for every Isa; points are independent and processed in fixed chunks, so
/// they are also identical for any thread count.
/// Threading: pushFrame and track run on f6d's thread pool; one object must not be used from
/// two threads at once. Memory: no allocation once frames of a given size have been pushed.

#include <algorithm>
#include <array>
#include <climits>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <vector>

#include <Eigen/Core>

#include "f6d/core/error.hpp"
#include "f6d/core/parallel.hpp"
#include "f6d/core/simd.hpp"
#include "f6d/image/detail/common.hpp"
#include "f6d/image/filter.hpp"
#include "f6d/image/image.hpp"
#include "f6d/image/pyramid.hpp"
#include "f6d/track/detail/track_kernels.hpp"

namespace f6d::track {

/// Parameters of PyramidalKlt.
struct KltParams {
  int window = 11;               ///< window side w (odd, 3 .. 63)
  int levels = 3;                ///< pyramid levels for points without prediction, 1 .. 8
  int levels_predicted = 1;      ///< levels for points with a prediction, 1 .. levels
  int max_iterations = 20;       ///< Gauss-Newton iterations per level, 1 .. 100
  float epsilon = 0.01f;         ///< step (px) below which a level has converged, > 0
  float max_residual = 15.f;     ///< largest mean |J - I| over the window (grey levels), > 0
  float fb_threshold = 1.0f;     ///< forward-backward tolerance (px); <= 0 disables the check
  float min_eigenvalue = 0.05f;  ///< smallest accepted texture, (grey levels / px)^2, >= 0

  /// Throws InvalidArgument naming the first bad field.
  void validate() const {
    require(window >= 3 && window <= detail::kKltMaxWindow && window % 2 == 1,
            "KltParams: window must be odd and in [3, ", detail::kKltMaxWindow, "], got ", window);
    require(levels >= 1 && levels <= 8, "KltParams: levels must be in [1, 8], got ", levels);
    require(levels_predicted >= 1 && levels_predicted <= levels,
            "KltParams: levels_predicted must be in [1, levels = ", levels, "], got ",
            levels_predicted);
    require(max_iterations >= 1 && max_iterations <= 100,
            "KltParams: max_iterations must be in [1, 100], got ", max_iterations);
    require(std::isfinite(epsilon) && epsilon > 0.f, "KltParams: epsilon must be > 0, got ",
            epsilon);
    require(std::isfinite(max_residual) && max_residual > 0.f,
            "KltParams: max_residual must be > 0, got ", max_residual);
    require(!std::isnan(fb_threshold), "KltParams: fb_threshold must not be NaN");
    require(std::isfinite(min_eigenvalue) && min_eigenvalue >= 0.f,
            "KltParams: min_eigenvalue must be finite and >= 0, got ", min_eigenvalue);
  }
};

/// Result of tracking one point (see the file comment for the order of the checks).
enum class TrackStatus : std::uint8_t {
  kTracked,          ///< found
  kOutOfImage,       ///< the point or its estimate is outside the image
  kNoTexture,        ///< the window's gradient matrix is (nearly) singular
  kDiverged,         ///< the iteration did not converge
  kResidual,         ///< the window differs too much at the result
  kForwardBackward,  ///< tracking back does not return to the start
};

/// Name of a status ("tracked", "out of image", ...).
constexpr const char* trackStatusName(TrackStatus s) {
  switch (s) {
    case TrackStatus::kTracked:
      return "tracked";
    case TrackStatus::kOutOfImage:
      return "out of image";
    case TrackStatus::kNoTexture:
      return "no texture";
    case TrackStatus::kDiverged:
      return "diverged";
    case TrackStatus::kResidual:
      return "residual";
    case TrackStatus::kForwardBackward:
      return "forward-backward";
  }
  return "?";
}

/// @brief Pyramidal KLT tracker over a stream of frames (see the file comment).
class PyramidalKlt {
 public:
  /// @param p   parameters (validated: InvalidArgument)
  /// @param isa instruction set of the window kernels (InvalidArgument when not usable here)
  explicit PyramidalKlt(const KltParams& p = {}, Isa isa = bestIsa()) {
    setParams(p);
    setIsa(isa);
  }

  const KltParams& params() const noexcept { return p_; }
  /// Sets the parameters; a change of `window` or `levels` forgets the frames pushed so far
  /// (their pyramids no longer fit).
  void setParams(const KltParams& p) {
    p.validate();
    if (p.window != p_.window || p.levels != p_.levels) reset();
    p_ = p;
  }
  Isa isa() const noexcept { return isa_; }
  void setIsa(Isa isa) {
    isa_ = checkedIsa(isa, "PyramidalKlt");
    k_ = detail::trackKernelTable(isa_);
  }

  /// Forgets the frames pushed so far.
  void reset() noexcept { count_ = 0; }
  /// True once two frames have been pushed (track() may be called).
  bool hasPrevious() const noexcept { return count_ >= 2; }
  /// Size of the frames pushed since the last reset ({0, 0} before the first).
  Size frameSize() const noexcept { return count_ > 0 ? size0_ : Size{}; }

  /// @brief Builds the pyramid of a new frame; the frame pushed before becomes the reference.
  /// @param image 8-bit grey image, non-empty, the same size as the previous frame (else
  ///              InvalidArgument; call reset() to change the size)
  void pushFrame(ImageView<const std::uint8_t> image) {
    requireNonEmpty(image, "PyramidalKlt::pushFrame");
    require(count_ == 0 || image.size() == size0_, "PyramidalKlt::pushFrame: frame is ",
            image.width(), "x", image.height(), " but the previous frame was ", size0_.width, "x",
            size0_.height, " (call reset() before changing the size)");
    if (count_ > 0) cur_ ^= 1;
    Frame& f = frames_[cur_];
    const int P = pad();
    const int nl = p_.levels;
    if (static_cast<int>(f.levels.size()) < nl) f.levels.resize(static_cast<std::size_t>(nl));
    Size s = image.size();
    for (int l = 0; l < nl; ++l) {
      Level& L = f.levels[static_cast<std::size_t>(l)];
      if (l > 0) s = pyrDownSize(s);
      L.size = s;
      L.img.resize(s.width + 2 * P, s.height + 2 * P);
      const ImageView<std::uint8_t> in = L.img.view().roi(P, P, s.width, s.height);
      if (l == 0) {
        in.copyFrom(image);
      } else {
        const Level& up = f.levels[static_cast<std::size_t>(l - 1)];
        pyrDown(up.img.view().roi(P, P, up.size.width, up.size.height), in);
      }
    }
    for (int l = 0; l < nl; ++l) {
      Level& L = f.levels[static_cast<std::size_t>(l)];
      fillBorder(L.img, L.size, P);
      L.dx.resize(L.img.width(), L.img.height());
      L.dy.resize(L.img.width(), L.img.height());
      zeroBorder(L.dx, L.size, P);
      zeroBorder(L.dy, L.size, P);
      scharr(L.img.view().roi(P, P, L.size.width, L.size.height),
             L.dx.view().roi(P, P, L.size.width, L.size.height),
             L.dy.view().roi(P, P, L.size.width, L.size.height));
    }
    f.built = nl;
    size0_ = image.size();
    ++count_;
  }

  /// @brief Tracks points from the previous to the current frame.
  /// @param prev      positions in the previous frame (pixel centres, level 0)
  /// @param predicted predicted positions in the current frame, or nullptr (none); a
  ///                  non-finite entry means no prediction for that point
  /// @param n         number of points
  /// @param next      out: the estimates (meaningful where status is kTracked)
  /// @param status    out: TrackStatus per point
  /// @param residual  out, optional: mean |J - I| over the window at the result (grey levels;
  ///                  NaN where it was not computed)
  /// Throws InvalidArgument before two frames were pushed, for null arrays with n > 0.
  void track(const Eigen::Vector2f* prev, const Eigen::Vector2f* predicted, std::size_t n,
             Eigen::Vector2f* next, TrackStatus* status, float* residual = nullptr) {
    require(hasPrevious(), "PyramidalKlt::track: needs two frames (call pushFrame twice)");
    if (n == 0) return;
    require(prev != nullptr && next != nullptr && status != nullptr,
            "PyramidalKlt::track: prev, next and status must not be null for n = ", n);
    require(n <= (std::size_t(1) << 24), "PyramidalKlt::track: too many points (", n,
            ", at most 2^24)");
    const Frame& fp = frames_[cur_ ^ 1];
    const Frame& fc = frames_[cur_];
    const int w = p_.window;
    const int span = (w + k_.lanes - 1) / k_.lanes * k_.lanes;
    std::array<std::int32_t, detail::kKltMaxSpan> mask;
    for (int i = 0; i < detail::kKltMaxSpan; ++i)
      mask[static_cast<std::size_t>(i)] = i < w ? -1 : 0;
    const int ni = static_cast<int>(n);
    // Points in bands of 8 rows, by column within a band: neighbouring windows share cache
    // lines. Every point is tracked on its own, so the order does not change any result.
    keys_.resize(n);
    for (std::size_t i = 0; i < n; ++i) {
      const float x = prev[i].x(), y = prev[i].y();
      const bool in = x >= 0.f && y >= 0.f && x < float(size0_.width) && y < float(size0_.height);
      const std::uint64_t band = in ? std::uint64_t(static_cast<int>(y) >> 3) : 0xFFFFFu;
      const std::uint64_t col = in ? std::uint64_t(static_cast<int>(x)) : 0xFFFFFu;
      keys_[i] = (band << 44) | (col << 24) | std::uint64_t(i);
    }
    std::sort(keys_.begin(), keys_.end());
    const int chunks = (ni + kChunk - 1) / kChunk;
    parallelForChunks(0, ni, chunks, [&](int b, int e) {
      alignas(64) std::int32_t tI[detail::kKltMaxWindow * detail::kKltMaxSpan];
      alignas(64) std::int32_t tG[detail::kKltMaxWindow * detail::kKltMaxSpan];
      alignas(64) std::int32_t pairs[(detail::kKltMaxWindow + 1) * detail::kKltMaxSpan];
      Buffers buf{tI, tG, pairs, mask.data(), span};
      for (int j = b; j < e; ++j) {
        const auto i = static_cast<std::size_t>(keys_[static_cast<std::size_t>(j)] & 0xFFFFFFu);
        if (j + 1 < e) {
          // Start loading the next point's windows (a hint; no effect on results).
          const auto i1 =
              static_cast<std::size_t>(keys_[static_cast<std::size_t>(j) + 1] & 0xFFFFFFu);
          const bool p1 = predicted && predicted[i1].allFinite();
          const int l1 = std::min(p1 ? p_.levels_predicted : p_.levels, fp.built) - 1;
          const float sc = std::ldexp(1.f, -l1);
          prefetchWindow(fp.levels[static_cast<std::size_t>(l1)], prev[i1] * sc, true);
          prefetchWindow(fc.levels[static_cast<std::size_t>(l1)],
                         (p1 ? predicted[i1] : prev[i1]) * sc, false);
        }
        const Eigen::Vector2f p0 = prev[i];
        const bool has_pred = predicted && predicted[i].allFinite();
        const int nl = has_pred ? p_.levels_predicted : p_.levels;
        const Eigen::Vector2f guess = has_pred ? predicted[i] : p0;
        Eigen::Vector2f q = p0;
        float res = std::numeric_limits<float>::quiet_NaN();
        TrackStatus st = trackOne(fp, fc, p0, guess, nl, buf, q, &res);
        if (st == TrackStatus::kTracked && !(res <= p_.max_residual)) st = TrackStatus::kResidual;
        if (st == TrackStatus::kTracked && p_.fb_threshold > 0.f) {
          const Eigen::Vector2f bguess = has_pred ? Eigen::Vector2f(q - (predicted[i] - p0)) : q;
          Eigen::Vector2f back = q;
          const TrackStatus sb = trackOne(fc, fp, q, bguess, nl, buf, back, nullptr);
          const float fbx = back.x() - p0.x(), fby = back.y() - p0.y();
          if (sb != TrackStatus::kTracked ||
              !(fbx * fbx + fby * fby <= p_.fb_threshold * p_.fb_threshold))
            st = TrackStatus::kForwardBackward;
        }
        next[i] = q;
        status[i] = st;
        if (residual) residual[i] = res;
      }
    });
  }

 private:
  static constexpr int kChunk = 32;

  struct Level {
    Image<std::uint8_t> img;     ///< padded by pad() on every side
    Image<std::int16_t> dx, dy;  ///< Scharr derivatives of img
    Size size;                   ///< unpadded size
  };
  struct Frame {
    std::vector<Level> levels;
    int built = 0;
  };
  struct Buffers {
    std::int32_t* tI;
    std::int32_t* tG;
    std::int32_t* pairs;  ///< pixel pairs of the last target window (see kltResidual)
    const std::int32_t* mask;
    int span;
  };

  int pad() const noexcept { return p_.window / 2 + 24; }

  static void fillBorder(Image<std::uint8_t>& img, Size s, int P) {
    for (int y = 0; y < s.height; ++y) {
      std::uint8_t* r = img.row(y + P);
      for (int x = 0; x < P; ++x) {
        r[x] = r[P + f6d::detail::reflect101(x - P, s.width)];
        r[P + s.width + x] = r[P + f6d::detail::reflect101(s.width + x, s.width)];
      }
    }
    const int W = img.width();
    for (int y = 0; y < P; ++y) {
      std::copy(img.row(P + f6d::detail::reflect101(y - P, s.height)),
                img.row(P + f6d::detail::reflect101(y - P, s.height)) + W, img.row(y));
      std::copy(img.row(P + f6d::detail::reflect101(s.height + y, s.height)),
                img.row(P + f6d::detail::reflect101(s.height + y, s.height)) + W,
                img.row(P + s.height + y));
    }
  }

  static void zeroBorder(Image<std::int16_t>& d, Size s, int P) {
    const int W = d.width();
    for (int y = 0; y < d.height(); ++y) {
      std::int16_t* r = d.row(y);
      if (y < P || y >= P + s.height) {
        std::fill(r, r + W, std::int16_t(0));
      } else {
        std::fill(r, r + P, std::int16_t(0));
        std::fill(r + P + s.width, r + W, std::int16_t(0));
      }
    }
  }

  /// Prefetches the rows of the window at p of `L` (grey values, with derivatives).
  void prefetchWindow(const Level& L, const Eigen::Vector2f& p, bool derivatives) const noexcept {
#if defined(__GNUC__) || defined(__clang__)
    if (!reachable(p, L.size)) return;
    const detail::KltWindow k = window(L, p);
    const int w = p_.window;
    for (int y = 0; y <= w; ++y) {
      const std::uint8_t* r = k.img + y * k.img_stride;
      __builtin_prefetch(r);
      __builtin_prefetch(r + w + 16);
      if (derivatives) {
        __builtin_prefetch(k.dx + y * k.d_stride);
        __builtin_prefetch(k.dx + y * k.d_stride + w + 16);
        __builtin_prefetch(k.dy + y * k.d_stride);
        __builtin_prefetch(k.dy + y * k.d_stride + w + 16);
      }
    }
#else
    (void)L, (void)p, (void)derivatives;
#endif
  }

  /// True when the window at p (level coordinates) and the kernels' reads stay inside the
  /// padded level (the same rule for every instruction set).
  bool reachable(const Eigen::Vector2f& p, Size s) const noexcept {
    if (!(std::abs(p.x()) < 1e6f && std::abs(p.y()) < 1e6f)) return false;
    const int h = p_.window / 2, P = pad();
    int ix = static_cast<int>(p.x()), iy = static_cast<int>(p.y());
    ix -= static_cast<float>(ix) > p.x();
    iy -= static_cast<float>(iy) > p.y();
    return ix - h >= -P && iy - h >= -P && ix - h + p_.window + 16 <= s.width + P - 1 &&
           iy + h + 1 <= s.height + P - 1;
  }

  /// The kernel arguments of the window centred at p of `L`.
  detail::KltWindow window(const Level& L, const Eigen::Vector2f& p) const noexcept {
    const int h = p_.window / 2, P = pad();
    // floor and round-half-up by hand (no libm calls; |p| < 1e6 by reachable()).
    int ix = static_cast<int>(p.x()), iy = static_cast<int>(p.y());
    ix -= static_cast<float>(ix) > p.x();
    iy -= static_cast<float>(iy) > p.y();
    const float a = p.x() - static_cast<float>(ix), b = p.y() - static_cast<float>(iy);
    constexpr float kOne = float(1 << 14);
    const int w00 = static_cast<int>((1.f - a) * (1.f - b) * kOne + 0.5f);
    const int w01 = static_cast<int>(a * (1.f - b) * kOne + 0.5f);
    const int w10 = static_cast<int>((1.f - a) * b * kOne + 0.5f);
    const int w11 = (1 << 14) - w00 - w01 - w10;
    detail::KltWindow k;
    const std::ptrdiff_t row = iy - h + P, col = ix - h + P;
    k.img = L.img.data() + row * L.img.stride() + col;
    k.img_stride = L.img.stride();
    k.dx = L.dx.data() + row * L.dx.stride() + col;
    k.dy = L.dy.data() + row * L.dy.stride() + col;
    k.d_stride = L.dx.stride();
    k.w0 = static_cast<std::int32_t>((static_cast<std::uint32_t>(w01) << 16) |
                                     static_cast<std::uint32_t>(w00));
    k.ix = ix;
    k.iy = iy;
    k.w1 = static_cast<std::int32_t>((static_cast<std::uint32_t>(w11) << 16) |
                                     static_cast<std::uint32_t>(w10));
    return k;
  }

  /// Tracks p0 of `ref` into `tgt` from `guess` over nl levels; q: the estimate; res (when not
  /// null): mean absolute difference at the result.
  TrackStatus trackOne(const Frame& ref, const Frame& tgt, const Eigen::Vector2f& p0,
                       const Eigen::Vector2f& guess, int nl, const Buffers& buf, Eigen::Vector2f& q,
                       float* res) const {
    const Size s0 = ref.levels[0].size;
    const auto inside = [&](const Eigen::Vector2f& p) {
      return p.x() >= 0.f && p.y() >= 0.f && p.x() <= float(s0.width - 1) &&
             p.y() <= float(s0.height - 1);
    };
    q = guess;
    if (!p0.allFinite() || !inside(p0) || !guess.allFinite()) return TrackStatus::kOutOfImage;
    nl = std::min({nl, ref.built, tgt.built});
    const int w = p_.window;
    const double n_px = double(w) * double(w);
    const double eps2 = double(p_.epsilon) * double(p_.epsilon);
    Eigen::Vector2f x = guess * std::ldexp(1.f, -(nl - 1));
    // The pixel pairs in buf.pairs belong to the target window at (cix, ciy) of this level.
    bool cached = false;
    int cix = 0, ciy = 0;
    for (int l = nl - 1; l >= 0; --l) {
      cached = false;
      if (l < nl - 1) x *= 2.f;
      const Level& R = ref.levels[static_cast<std::size_t>(l)];
      const Level& T = tgt.levels[static_cast<std::size_t>(l)];
      const Eigen::Vector2f pl = p0 * std::ldexp(1.f, -l);
      if (!reachable(pl, R.size)) {
        if (l == 0) return TrackStatus::kOutOfImage;
        continue;
      }
      std::int64_t G[3];
      k_.templ(window(R, pl), w, buf.mask, buf.tI, buf.tG, G);
      const double a11 = double(G[0]), a12 = double(G[1]), a22 = double(G[2]);
      const double det = a11 * a22 - a12 * a12;
      const double dd = a11 - a22;
      const double min_eig =
          (a11 + a22 - std::sqrt(dd * dd + 4.0 * a12 * a12)) / (2.0 * 1024.0 * n_px);
      if (!(min_eig >= double(p_.min_eigenvalue)) || !(det > 0.0)) {
        if (l == 0) {
          q = x;
          return TrackStatus::kNoTexture;
        }
        continue;
      }
      const double inv_det = 1.0 / det;
      double last = 0.0;
      bool converged = false;
      double pdx = 0.0, pdy = 0.0;
      for (int it = 0; it < p_.max_iterations; ++it) {
        if (!reachable(x, T.size)) {
          if (l == 0) {
            q = x;
            return TrackStatus::kOutOfImage;
          }
          converged = true;
          break;
        }
        std::int64_t b[2];
        const detail::KltWindow jw = window(T, x);
        const bool fill = !cached || jw.ix != cix || jw.iy != ciy;
        k_.residual(jw, w, buf.tI, buf.tG, b, buf.pairs, fill);
        cached = true;
        cix = jw.ix;
        ciy = jw.iy;
        const double b1 = double(b[0]), b2 = double(b[1]);
        const double dx = (a12 * b2 - a22 * b1) * inv_det;
        const double dy = (a12 * b1 - a11 * b2) * inv_det;
        if (!std::isfinite(dx) || !std::isfinite(dy)) {
          q = x;
          return TrackStatus::kDiverged;
        }
        x.x() += static_cast<float>(dx);
        x.y() += static_cast<float>(dy);
        last = dx * dx + dy * dy;
        if (last <= eps2) {
          converged = true;
          break;
        }
        if (it > 0 && std::abs(dx + pdx) < 0.01 && std::abs(dy + pdy) < 0.01) {
          x.x() -= static_cast<float>(0.5 * dx);
          x.y() -= static_cast<float>(0.5 * dy);
          converged = true;
          break;
        }
        pdx = dx;
        pdy = dy;
      }
      if (l == 0 && !converged && last > 0.25) {
        q = x;
        return TrackStatus::kDiverged;
      }
    }
    q = x;
    if (!inside(x)) return TrackStatus::kOutOfImage;
    if (res) {
      const Level& T = tgt.levels[0];
      const detail::KltWindow jw = window(T, x);
      const bool fill = !cached || jw.ix != cix || jw.iy != ciy;
      const std::int64_t sad = k_.absdiff(jw, w, buf.mask, buf.tI, buf.pairs, fill);
      *res = static_cast<float>(double(sad) / (32.0 * n_px));
    }
    return TrackStatus::kTracked;
  }

  KltParams p_;
  Isa isa_ = Isa::Scalar;
  detail::TrackKernelTable k_;
  Frame frames_[2];
  std::vector<std::uint64_t> keys_;  ///< (band, column, index) of the points of track()
  int cur_ = 0;
  int count_ = 0;
  Size size0_;
};

}  // namespace f6d::track
