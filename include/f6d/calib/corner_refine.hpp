#pragma once
/// @file
/// @brief Sub-pixel refinement of chessboard (X-) corners: a corner model fitted to the grey
/// values (Krüger and Wöhler; Gehrig, Rabe and Krüger 2008, Section 3: "a corner model ...
/// fitted to the image"), and a gradient-orthogonality refiner like cv::cornerSubPix for
/// comparison. Both return the same RefinedCorner: position, 2 x 2 covariance, edge angles,
/// grey levels, residual RMS and a CornerStatus.
///
/// Pixel convention: the centre of pixel (x, y) is at continuous (x, y) (f6d/image/image.hpp),
/// as in the renderer of f6d/sim.
///
/// Corner model (refineCornerModel). Around the corner c the image is two straight edges
/// through c with unit normals n1 = (cos a, sin a), n2 = (cos b, sin b), the two grey levels
/// m - |h| (dark) and m + |h| (bright), blurred by a Gaussian point-spread function of width
/// sigma:
///     I(x) = m + h E(n1 . (x - c) / sigma) E(n2 . (x - c) / sigma),   E(u) = erf(u / sqrt 2),
/// exact for perpendicular edges (separable blur) and the usual model otherwise; sigma absorbs
/// the pixel's own area integration. E is evaluated with Abramowitz-Stegun 7.1.28 (absolute
/// error below 3e-7, an odd function like erf, no exponential), and its derivative is the
/// derivative of that approximation, so the Jacobian is exact for the model evaluated.
/// The 7 parameters (c_x, c_y, a, b, m, h, 1/sigma) are fitted by Levenberg-Marquardt (Marquardt
/// scaling diag(J^T J), Nielsen's damping update) over the (2r+1)^2 pixels of a square window
/// centred on the pixel nearest the current estimate, with an analytic Jacobian. Start: the
/// caller's position (may be off by about 1.5 px), edge normals from the caller (grid
/// directions) or from the window's gradient-orientation histogram (magnitude-weighted,
/// 32 bins over [0, pi), the two highest peaks at least 22.5 degrees apart, parabolic peak
/// interpolation), sigma = CornerModelOptions::initial_blur and (m, h) by linear least squares.
/// The first iterations use a window of coarse_radius (default 3, cheaper), then the fit goes
/// on over the full window; when it has converged more than half a pixel from the window centre
/// the window is re-centred and the fit continued (at most max_recentre times), so the final
/// window is symmetric about the corner.
/// Statuses, in this order: window outside the image (kOutsideImage), grey range of the window
/// below min_contrast (kLowContrast), singular normal equations (kNoCorner), the estimate
/// leaving the window or max_shift + 1 px (kMovedTooFar), max_iterations (kNotConverged); at
/// the end: farther than max_shift from the start (kMovedTooFar), fitted bright - dark below
/// min_contrast (kLowContrast), edges within 8.6 degrees of parallel or a covariance that is
/// not positive definite (kNoCorner).
/// Covariance: s^2 [(J^T J)^-1] restricted to c, s^2 = sum r^2 / (N - 7), J at the solution
/// (white pixel noise assumed: the renderer's, and a camera's, to first order). On analytic
/// corners with white noise the median of e^T C^-1 e is 1.37 (chi2(2): 1.39); on rendered
/// fisheye views (gamma, vignetting, curved edges) 1.9 (tests/test_corner_refine.cpp).
/// The per-pixel arithmetic is in float (Eigen array expressions, 4 values per SSE packet);
/// parameters, normal equations and covariance in double. Cost: about 8 iterations (5 of them
/// coarse) from a start 1 px off; CPU time on one core of the development machine (Xeon,
/// SSE2 code, no -march): about 16 / 26 / 33 us per corner for r = 3 / 5 / 7
/// (bench/compare_corners.cpp), so 2000 corners take 50-65 ms on one core.
///
/// Gradient refiner (refineCornerGradient), after Förstner/Bouguet as cv::cornerSubPix: for
/// every point q of the window the image gradient g(q) is orthogonal to q - c at a corner, so
/// c = [sum w g g^T]^-1 sum w g g^T q, iterated with the window (bilinearly interpolated,
/// central differences) re-sampled around the new c until the step is below `tolerance` px.
/// Weights w = exp(-|q - c|^2 / r^2) (OpenCV's window mask). Covariance: first-order
/// propagation of white pixel noise (sigma from CornerGradientOptions::noise_sigma, or
/// estimated in the window) through the interpolation, the differences and the fixed-point
/// equation (with the iteration's own Jacobian -sum w g g^T). Edge angles and grey levels are
/// reported from the orientation histogram and a linear fit of the model at the result (blur
/// fixed at initial_blur); rms is that of the orthogonality residuals g . (q - c) (grey levels).
/// The covariance holds the noise only, not the method's bias from interpolating the blurred
/// edges (about 0.01 px on oblique corners, point symmetry does not cancel it on a pixel grid),
/// which dominates at low noise: on rendered views the median of e^T C^-1 e is about 4.
/// Positions equal cv::cornerSubPix's with winSize (r, r) (bench/compare_corners.cpp).
///
/// Errors: invalid options (radius outside [kMinCornerRadius, kMaxCornerRadius], non-positive
/// iteration counts or tolerances) throw InvalidArgument. Everything that depends on the image
/// is reported in RefinedCorner::status, never thrown; no field is ever NaN or infinite (a
/// failed corner keeps the start position, or its last estimate where one exists, with
/// covariance kFailedVariance * I).
///
/// Threading: the single-corner functions are pure (any number of threads may refine corners
/// of the same image); the batch functions run on f6d's thread pool in fixed chunks, with
/// results identical for any thread count. Memory: no heap allocation per corner.

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <type_traits>
#include <vector>

#include <Eigen/Cholesky>
#include <Eigen/Core>

#include "f6d/core/error.hpp"
#include "f6d/core/parallel.hpp"
#include "f6d/image/image.hpp"

namespace f6d::calib {

/// Smallest and largest window radius (px); the window is (2r+1) x (2r+1).
inline constexpr int kMinCornerRadius = 2;
inline constexpr int kMaxCornerRadius = 15;
/// Variance (px^2) reported on both axes for a corner that failed.
inline constexpr double kFailedVariance = 1e6;

/// Outcome of a corner refinement.
enum class CornerStatus : std::uint8_t {
  kConverged = 0,  ///< the position step fell below the tolerance
  kNotConverged,   ///< max_iterations reached first
  kMovedTooFar,    ///< the estimate left max_shift px around the start (or the window)
  kLowContrast,    ///< dark and bright differ by less than min_contrast (flat window)
  kNoCorner,       ///< no X-junction: edges (nearly) parallel, or singular normal equations
  kOutsideImage,   ///< the window does not lie inside the image (or the start is not finite)
};

/// Name of a status ("converged", ...).
inline const char* toString(CornerStatus s) noexcept {
  switch (s) {
    case CornerStatus::kConverged:
      return "converged";
    case CornerStatus::kNotConverged:
      return "not converged";
    case CornerStatus::kMovedTooFar:
      return "moved too far";
    case CornerStatus::kLowContrast:
      return "low contrast";
    case CornerStatus::kNoCorner:
      return "no corner";
    case CornerStatus::kOutsideImage:
      return "window outside image";
  }
  return "unknown";
}

/// A refined corner. Every field is finite.
struct RefinedCorner {
  Eigen::Vector2d position = Eigen::Vector2d::Zero();  ///< px (pixel centres at integers)
  Eigen::Matrix2d covariance = kFailedVariance * Eigen::Matrix2d::Identity();  ///< px^2
  /// Directions of the two edges (rad in [0, pi), from the x axis towards the y axis).
  Eigen::Vector2d edge_angles = Eigen::Vector2d::Zero();
  double dark = 0.0;    ///< grey level of the dark squares
  double bright = 0.0;  ///< grey level of the bright squares
  double blur = 0.0;    ///< sigma of the fitted point-spread function (px)
  double rms = 0.0;     ///< residual RMS (grey levels)
  int iterations = 0;   ///< iterations used (all windows together)
  int radius = 0;       ///< window radius used
  CornerStatus status = CornerStatus::kOutsideImage;
  bool ok() const noexcept { return status == CornerStatus::kConverged; }
};

/// Options of refineCornerModel.
struct CornerModelOptions {
  int radius = 5;              ///< window (2r+1)^2 px; keep it inside the squares around c
  int max_iterations = 50;     ///< LM iterations over all windows (small windows may need 40)
  double tolerance = 1e-3;     ///< px: converged when an accepted position step is smaller
  double max_shift = 3.0;      ///< px from the start
  double min_contrast = 10.0;  ///< grey levels, bright - dark
  double initial_blur = 1.0;   ///< px, start of sigma
  int max_recentre = 2;        ///< window re-centrings after convergence
  int coarse_radius = 3;       ///< first iterations on this smaller window (0: none)

  void validate() const {
    require(radius >= kMinCornerRadius && radius <= kMaxCornerRadius,
            "calib::CornerModelOptions: radius must be in [", kMinCornerRadius, ", ",
            kMaxCornerRadius, "], got ", radius);
    require(max_iterations >= 1 && tolerance > 0.0 && max_shift > 0.0 && min_contrast >= 0.0 &&
                initial_blur >= 0.25 && initial_blur <= 6.0 && max_recentre >= 0 &&
                (coarse_radius == 0 || coarse_radius >= kMinCornerRadius),
            "calib::CornerModelOptions: needs max_iterations >= 1, tolerance > 0, max_shift > 0, "
            "min_contrast >= 0, initial_blur in [0.25, 6], max_recentre >= 0, coarse_radius 0 "
            "or >= ",
            kMinCornerRadius);
  }
};

/// Options of refineCornerGradient (defaults as cv::cornerSubPix with winSize (r, r) and
/// TermCriteria(EPS + COUNT, 40, 0.001)).
struct CornerGradientOptions {
  int radius = 5;  ///< window (2r+1)^2 px
  int max_iterations = 40;
  double tolerance = 1e-3;     ///< px
  double max_shift = 3.0;      ///< px from the start
  double min_contrast = 10.0;  ///< grey levels
  double noise_sigma = 0.0;    ///< grey levels of pixel noise for the covariance; <= 0: estimate
  double initial_blur = 1.0;   ///< px, blur of the linear grey-level fit

  void validate() const {
    require(radius >= kMinCornerRadius && radius <= kMaxCornerRadius,
            "calib::CornerGradientOptions: radius must be in [", kMinCornerRadius, ", ",
            kMaxCornerRadius, "], got ", radius);
    require(max_iterations >= 1 && tolerance > 0.0 && max_shift > 0.0 && min_contrast >= 0.0 &&
                std::isfinite(noise_sigma) && initial_blur >= 0.25 && initial_blur <= 6.0,
            "calib::CornerGradientOptions: needs max_iterations >= 1, tolerance > 0, "
            "max_shift > 0, min_contrast >= 0, finite noise_sigma, initial_blur in [0.25, 6]");
  }
};

/// A start for the batch functions.
struct CornerSeed {
  Eigen::Vector2d position = Eigen::Vector2d::Zero();  ///< start (px)
  int radius = 0;                                      ///< window radius; 0: the options'
  bool has_edge_angles = false;  ///< edge_angles given (model fit only; else estimated)
  Eigen::Vector2d edge_angles = Eigen::Vector2d::Zero();  ///< edge directions (rad)
};

namespace detail {

inline constexpr int kCornerMaxPixels = (2 * kMaxCornerRadius + 1) * (2 * kMaxCornerRadius + 1);
inline constexpr double kCornerPi = 3.14159265358979323846;

/// A column of per-pixel values of a window (fixed capacity: no heap allocation). Per-pixel
/// work is in float (4 values per SSE packet); parameters and normal equations in double.
using CornerColumn = Eigen::Array<float, Eigen::Dynamic, 1, 0, kCornerMaxPixels, 1>;

/// Grey values of a (2r+1)^2 window around pixel (cx, cy) (row-major, offsets -r..r), with the
/// offsets (x, y) of its pixels from the centre pixel.
struct CornerWindow {
  int cx = 0, cy = 0, radius = 0, side = 0, n = 0;
  CornerColumn v, x, y;
};

template <typename T>
inline bool gatherWindow(const ImageView<const T>& img, int cx, int cy, int r, CornerWindow& w) {
  if (cx - r < 0 || cy - r < 0 || cx + r >= img.width() || cy + r >= img.height()) return false;
  w.cx = cx;
  w.cy = cy;
  w.side = 2 * r + 1;
  w.n = w.side * w.side;
  if (w.radius != r) {
    w.radius = r;
    w.x.resize(w.n);
    w.y.resize(w.n);
    for (int k = 0; k < w.n; ++k) {
      w.x[k] = static_cast<float>(k % w.side - r);
      w.y[k] = static_cast<float>(k / w.side - r);
    }
  }
  w.v.resize(w.n);
  int k = 0;
  for (int y = cy - r; y <= cy + r; ++y) {
    const T* row = img.row(y);
    for (int x = cx - r; x <= cx + r; ++x) w.v[k++] = static_cast<float>(row[x]);
  }
  return true;
}

inline bool nearestPixel(const Eigen::Vector2d& p, int& x, int& y) {
  if (!(std::abs(p.x()) < 1e8 && std::abs(p.y()) < 1e8)) return false;  // also NaN
  x = static_cast<int>(std::lround(p.x()));
  y = static_cast<int>(std::lround(p.y()));
  return true;
}

/// E(u) = erf(u / sqrt 2) and dE/du, by Abramowitz-Stegun 7.1.28 (|error| < 3e-7).
inline void erfStep(double u, double& e, double& de) noexcept {
  constexpr double a1 = 0.0705230784, a2 = 0.0422820123, a3 = 0.0092705272, a4 = 0.0001520143,
                   a5 = 0.0002765672, a6 = 0.0000430638;
  constexpr double kInvSqrt2 = 0.70710678118654752440;
  double x = std::abs(u) * kInvSqrt2;
  x = x < 8.0 ? x : 8.0;
  const double p = 1.0 + x * (a1 + x * (a2 + x * (a3 + x * (a4 + x * (a5 + x * a6)))));
  const double dp = a1 + x * (2 * a2 + x * (3 * a3 + x * (4 * a4 + x * (5 * a5 + x * 6 * a6))));
  const double inv = 1.0 / p;
  double q = inv * inv;  // p^-2
  q *= q;                // p^-4
  q *= q;                // p^-8
  q *= q;                // p^-16
  e = std::copysign(1.0 - q, u);
  de = 16.0 * q * inv * dp * kInvSqrt2;
}

/// atan2 approximation (|error| < 0.0015 rad), enough for an orientation histogram.
inline double fastAtan2(double y, double x) noexcept {
  const double ax = std::abs(x), ay = std::abs(y);
  const double mx = std::max(ax, ay);
  if (mx == 0.0) return 0.0;
  const double t = std::min(ax, ay) / mx;
  const double s = t * t;
  double r = ((-0.0464964749 * s + 0.15931422) * s - 0.327622764) * s * t + t;
  if (ay > ax) r = 0.5 * kCornerPi - r;
  if (x < 0) r = kCornerPi - r;
  return y < 0 ? -r : r;
}

/// Determinant and inverse of a 2 x 2 matrix (without Eigen/LU).
inline double det2(const Eigen::Matrix2d& m) noexcept {
  return m(0, 0) * m(1, 1) - m(0, 1) * m(1, 0);
}
inline Eigen::Matrix2d inv2(const Eigen::Matrix2d& m) noexcept {
  Eigen::Matrix2d r;
  r << m(1, 1), -m(0, 1), -m(1, 0), m(0, 0);
  return r / det2(m);
}

/// Wraps an angle into [0, pi).
inline double wrapPi(double a) noexcept {
  a = std::fmod(a, kCornerPi);
  if (a < 0) a += kCornerPi;
  return a >= kCornerPi ? 0.0 : a;
}

/// The two dominant gradient orientations (edge normals, rad in [0, pi)) of a window of side
/// `side` (row-major values v), from interior central differences. False when flat.
template <class Values>
inline bool dominantNormals(const Values& v, int side, Eigen::Vector2d& normals) {
  constexpr int kBins = 32;
  std::array<double, kBins> hist{};
  double total = 0.0;
  for (int y = 1; y + 1 < side; ++y)
    for (int x = 1; x + 1 < side; ++x) {
      const int k = y * side + x;
      const double gx =
          0.5 * (v[static_cast<std::size_t>(k + 1)] - v[static_cast<std::size_t>(k - 1)]);
      const double gy =
          0.5 * (v[static_cast<std::size_t>(k + side)] - v[static_cast<std::size_t>(k - side)]);
      const double mag = std::sqrt(gx * gx + gy * gy);
      if (!(mag > 0.0)) continue;
      double t = fastAtan2(gy, gx);
      if (t < 0) t += kCornerPi;
      const double f = t * (kBins / kCornerPi) - 0.5;  // bin centres at (i + 0.5) pi / kBins
      const double fl = std::floor(f);
      const int b0 = (static_cast<int>(fl) + kBins) % kBins;
      const int b1 = (b0 + 1) % kBins;
      const double w1 = f - fl;
      hist[static_cast<std::size_t>(b0)] += (1.0 - w1) * mag;
      hist[static_cast<std::size_t>(b1)] += w1 * mag;
      total += mag;
    }
  if (!(total > 0.0)) return false;
  std::array<double, kBins> h{};
  for (int i = 0; i < kBins; ++i)
    h[static_cast<std::size_t>(i)] = hist[static_cast<std::size_t>((i + kBins - 1) % kBins)] +
                                     2.0 * hist[static_cast<std::size_t>(i)] +
                                     hist[static_cast<std::size_t>((i + 1) % kBins)];
  auto at = [&](int i) { return h[static_cast<std::size_t>((i + kBins) % kBins)]; };
  auto refine = [&](int i) {
    const double l = at(i - 1), c = at(i), r = at(i + 1);
    const double den = l - 2.0 * c + r;
    const double d = den < 0.0 ? std::clamp(0.5 * (l - r) / den, -0.5, 0.5) : 0.0;
    return wrapPi((i + 0.5 + d) * (kCornerPi / kBins));
  };
  int p1 = 0;
  for (int i = 1; i < kBins; ++i)
    if (h[static_cast<std::size_t>(i)] > h[static_cast<std::size_t>(p1)]) p1 = i;
  int p2 = -1;
  for (int i = 0; i < kBins; ++i) {
    int d = std::abs(i - p1);
    d = std::min(d, kBins - d);
    if (d < 4) continue;                                   // 22.5 degrees
    if (at(i) < at(i - 1) || at(i) < at(i + 1)) continue;  // local maxima only
    if (p2 < 0 || h[static_cast<std::size_t>(i)] > h[static_cast<std::size_t>(p2)]) p2 = i;
  }
  normals.x() = refine(p1);
  normals.y() = p2 >= 0 ? refine(p2) : wrapPi(normals.x() + 0.5 * kCornerPi);
  return true;
}

/// Model parameters: c_x, c_y (relative to the window centre pixel), a, b, m, h, w = 1/sigma.
using CornerParams = Eigen::Matrix<double, 7, 1>;
using CornerHessian = Eigen::Matrix<double, 7, 7>;

/// E(u) = erf(u / sqrt 2) and dE/du for a column of u (as erfStep, vectorised, float).
inline void erfStepColumn(const CornerColumn& u, CornerColumn& e, CornerColumn& de) {
  constexpr float a1 = 0.0705230784f, a2 = 0.0422820123f, a3 = 0.0092705272f, a4 = 0.0001520143f,
                  a5 = 0.0002765672f, a6 = 0.0000430638f;
  constexpr float kInvSqrt2 = 0.70710678118654752440f;
  const CornerColumn x = (u.abs() * kInvSqrt2).min(8.0f);
  const CornerColumn inv =
      (1.0f + x * (a1 + x * (a2 + x * (a3 + x * (a4 + x * (a5 + x * a6)))))).inverse();
  CornerColumn q = inv.square();
  q = q.square().square().square();  // p^-16
  e = (1.0f - q) * u.sign();
  de = (16.0f * kInvSqrt2) * q * inv *
       (a1 + x * (2 * a2 + x * (3 * a3 + x * (4 * a4 + x * (5 * a5 + x * (6 * a6))))));
}

/// Residuals, J^T J and J^T r of the model over the window (returns the sum of squares).
inline double evaluateCornerModel(const CornerWindow& win, const CornerParams& p, CornerHessian& H,
                                  CornerParams& g) {
  const float ca = static_cast<float>(std::cos(p[2])), sa = static_cast<float>(std::sin(p[2]));
  const float cb = static_cast<float>(std::cos(p[3])), sb = static_cast<float>(std::sin(p[3]));
  const float m = static_cast<float>(p[4]), h = static_cast<float>(p[5]),
              w = static_cast<float>(p[6]);
  const int n = win.n;
  const CornerColumn dx = win.x - static_cast<float>(p[0]), dy = win.y - static_cast<float>(p[1]);
  const CornerColumn d1 = ca * dx + sa * dy, d2 = cb * dx + sb * dy;
  CornerColumn e1, de1, e2, de2;
  erfStepColumn(w * d1, e1, de1);
  erfStepColumn(w * d2, e2, de2);
  Eigen::Matrix<float, Eigen::Dynamic, 8, Eigen::ColMajor, kCornerMaxPixels, 8> J(n, 8);
  J.col(5).array() = e1 * e2;
  J.col(7).array() = m + h * J.col(5).array() - win.v;      // the residuals
  const CornerColumn g1 = h * de1 * e2, g2 = h * e1 * de2;  // dI/du1, dI/du2
  J.col(0).array() = -w * (ca * g1 + cb * g2);
  J.col(1).array() = -w * (sa * g1 + sb * g2);
  J.col(2).array() = w * g1 * (ca * dy - sa * dx);
  J.col(3).array() = w * g2 * (cb * dy - sb * dx);
  J.col(4).setOnes();
  J.col(6).array() = g1 * d1 + g2 * d2;
  for (int i = 0; i < 7; ++i) {
    for (int j = i; j < 7; ++j) H(i, j) = H(j, i) = J.col(i).dot(J.col(j));
    g[i] = J.col(i).dot(J.col(7));
  }
  return J.col(7).squaredNorm();
}

/// Linear least squares of (m, h) for fixed geometry.
inline void fitGreyLevels(const CornerWindow& win, CornerParams& p) {
  const float ca = static_cast<float>(std::cos(p[2])), sa = static_cast<float>(std::sin(p[2]));
  const float cb = static_cast<float>(std::cos(p[3])), sb = static_cast<float>(std::sin(p[3]));
  const float w = static_cast<float>(p[6]);
  const CornerColumn dx = win.x - static_cast<float>(p[0]), dy = win.y - static_cast<float>(p[1]);
  CornerColumn e1, e2, de;
  erfStepColumn(w * (ca * dx + sa * dy), e1, de);
  erfStepColumn(w * (cb * dx + sb * dy), e2, de);
  const CornerColumn e = e1 * e2;
  const double s1 = win.n, se = e.sum(), see = e.square().sum(), sv = win.v.sum(),
               sev = (e * win.v).sum();
  const double det = s1 * see - se * se;
  if (det > 1e-9 * s1 * s1) {
    p[4] = (see * sv - se * sev) / det;
    p[5] = (s1 * sev - se * sv) / det;
  } else {
    p[4] = sv / s1;
    p[5] = 0.0;
  }
}

inline void failCorner(RefinedCorner& out, const Eigen::Vector2d& pos, CornerStatus s) {
  out.position = pos.allFinite() ? pos : Eigen::Vector2d::Zero();
  out.covariance = kFailedVariance * Eigen::Matrix2d::Identity();
  out.status = s;
}

/// Edge directions from normal angles, wrapped into [0, pi).
inline Eigen::Vector2d edgeDirections(double a, double b) {
  return Eigen::Vector2d(wrapPi(a + 0.5 * kCornerPi), wrapPi(b + 0.5 * kCornerPi));
}

template <typename T>
RefinedCorner refineCornerModelImpl(const ImageView<const T>& img, const Eigen::Vector2d& start,
                                    const Eigen::Vector2d* edge_angles,
                                    const CornerModelOptions& o) {
  RefinedCorner out;
  out.radius = o.radius;
  out.position = start.allFinite() ? start : Eigen::Vector2d::Zero();
  int cx = 0, cy = 0;
  CornerWindow win;
  if (!nearestPixel(start, cx, cy) || !gatherWindow(img, cx, cy, o.radius, win)) {
    failCorner(out, start, CornerStatus::kOutsideImage);
    return out;
  }
  const double vmin = win.v.minCoeff(), vmax = win.v.maxCoeff();
  if (!(vmax - vmin >= o.min_contrast) || vmax == vmin) {
    failCorner(out, start, CornerStatus::kLowContrast);
    return out;
  }
  CornerParams p;
  Eigen::Vector2d normals;
  if (edge_angles) {
    normals = Eigen::Vector2d(wrapPi((*edge_angles)[0] + 0.5 * kCornerPi),
                              wrapPi((*edge_angles)[1] + 0.5 * kCornerPi));
  } else if (!dominantNormals(win.v, win.side, normals)) {
    failCorner(out, start, CornerStatus::kLowContrast);
    return out;
  }
  p << start.x() - cx, start.y() - cy, normals.x(), normals.y(), 0.0, 0.0, 1.0 / o.initial_blur;
  fitGreyLevels(win, p);

  // Coarse stage: the first iterations on a smaller window (cheaper; the full one follows).
  if (o.coarse_radius > 0 && o.coarse_radius < o.radius)
    gatherWindow(img, cx, cy, o.coarse_radius, win);  // inside: smaller than the checked one
  CornerHessian H;
  CornerParams g;
  double cost = evaluateCornerModel(win, p, H, g);
  double lambda = 1e-3, nu = 2.0;
  int recentres = 0;
  bool converged = false;
  CornerStatus fail = CornerStatus::kNotConverged;
  // At local convergence: re-centre the window on the estimate, or go from the coarse to the
  // full window; false when neither is due (converged). Sets `fail` when it leaves the image.
  auto nextWindow = [&]() {
    int nx = 0, ny = 0;
    nearestPixel(Eigen::Vector2d(cx + p[0], cy + p[1]), nx, ny);
    const bool recentre = recentres < o.max_recentre && (nx != cx || ny != cy);
    if (!recentre && win.radius == o.radius) return false;
    if (recentre) ++recentres;
    if (!gatherWindow(img, nx, ny, recentre ? win.radius : o.radius, win)) {
      fail = CornerStatus::kOutsideImage;
      return true;
    }
    p[0] += cx - nx;
    p[1] += cy - ny;
    cx = nx;
    cy = ny;
    cost = evaluateCornerModel(win, p, H, g);
    lambda = 1e-3;
    nu = 2.0;
    return true;
  };
  int it = 0;
  while (it < o.max_iterations) {
    ++it;
    CornerHessian A = H;
    for (int i = 0; i < 7; ++i) A(i, i) += lambda * std::max(H(i, i), 1e-9);
    const Eigen::LDLT<CornerHessian> ldlt(A);
    const CornerParams step = -ldlt.solve(g);
    if (!step.allFinite()) {
      fail = CornerStatus::kNoCorner;
      break;
    }
    CornerParams q = p + step;
    q[6] = std::clamp(q[6], 1.0 / 6.0, 4.0);
    CornerHessian Hq;
    CornerParams gq;
    const double cost_q = evaluateCornerModel(win, q, Hq, gq);
    const double predicted = -(step.dot(g) + 0.5 * step.dot(H * step));
    bool local = false;
    if (std::isfinite(cost_q) && cost_q < cost) {
      const double rho = predicted > 0.0 ? (cost - cost_q) / predicted : 1.0;
      lambda *= std::max(1.0 / 3.0, 1.0 - std::pow(2.0 * rho - 1.0, 3));
      lambda = std::max(lambda, 1e-9);
      nu = 2.0;
      const double moved = step.head<2>().norm();
      p = q;
      H = Hq;
      g = gq;
      const double prev_cost = cost;
      cost = cost_q;
      const Eigen::Vector2d pos(cx + p[0], cy + p[1]);
      if ((pos - start).norm() > o.max_shift + 1.0 || std::abs(p[0]) > win.radius ||
          std::abs(p[1]) > win.radius) {
        fail = CornerStatus::kMovedTooFar;
        break;
      }
      local = moved < o.tolerance || prev_cost - cost < 1e-7 * prev_cost;
    } else {
      lambda *= nu;
      nu *= 2.0;
      // No descent left (the float sums' rounding): at a minimum within the tolerance.
      local = lambda > 1e10 || step.head<2>().norm() < o.tolerance;
    }
    if (local) {
      if (!nextWindow()) {
        converged = true;
        break;
      }
      if (fail == CornerStatus::kOutsideImage) break;
    }
  }
  out.iterations = it;
  const Eigen::Vector2d pos(cx + p[0], cy + p[1]);
  if (!converged) {
    failCorner(out, p.allFinite() ? pos : start, fail);
    return out;
  }
  out.position = pos;
  out.edge_angles = edgeDirections(p[2], p[3]);
  out.dark = p[4] - std::abs(p[5]);
  out.bright = p[4] + std::abs(p[5]);
  out.blur = 1.0 / p[6];
  out.rms = std::sqrt(cost / win.n);
  if ((pos - start).norm() > o.max_shift) {
    failCorner(out, pos, CornerStatus::kMovedTooFar);
    return out;
  }
  if (!(out.bright - out.dark >= o.min_contrast)) {
    failCorner(out, pos, CornerStatus::kLowContrast);
    return out;
  }
  if (std::abs(std::sin(p[2] - p[3])) < 0.15) {
    failCorner(out, pos, CornerStatus::kNoCorner);
    return out;
  }
  const Eigen::LDLT<CornerHessian> ldlt(H);
  Eigen::Matrix<double, 7, 2> e = Eigen::Matrix<double, 7, 2>::Zero();
  e(0, 0) = e(1, 1) = 1.0;
  const Eigen::Matrix<double, 7, 2> x = ldlt.solve(e);
  const double s2 = std::max(1e-6, cost / std::max(1, win.n - 7));  // > 0 for exact images
  Eigen::Matrix2d cov = s2 * x.topRows<2>();
  cov = 0.5 * (cov + cov.transpose()).eval();
  if (ldlt.info() != Eigen::Success || !cov.allFinite() || !(cov(0, 0) > 0.0) ||
      !(det2(cov) > 0.0)) {
    failCorner(out, pos, CornerStatus::kNoCorner);
    return out;
  }
  out.covariance = cov;
  out.status = CornerStatus::kConverged;
  return out;
}

/// Noise sigma of a window, from the median absolute response of the operator
/// [1 -2 1] x [1 -2 1] (sum of squared weights 36), robust to a minority of edge pixels.
template <class Values>
inline double estimateWindowNoise(const Values& v, int side) {
  std::array<double, kCornerMaxPixels> a;
  int n = 0;
  for (int y = 1; y + 1 < side; ++y)
    for (int x = 1; x + 1 < side; ++x) {
      auto at = [&](int dx, int dy) {
        return v[static_cast<std::size_t>((y + dy) * side + x + dx)];
      };
      const double l = at(-1, -1) - 2 * at(0, -1) + at(1, -1) -
                       2 * (at(-1, 0) - 2 * at(0, 0) + at(1, 0)) + at(-1, 1) - 2 * at(0, 1) +
                       at(1, 1);
      a[static_cast<std::size_t>(n++)] = std::abs(l);
    }
  if (n == 0) return 1.0;
  std::nth_element(a.begin(), a.begin() + n / 2, a.begin() + n);
  return 1.4826 * a[static_cast<std::size_t>(n / 2)] / 6.0;
}

template <typename T>
RefinedCorner refineCornerGradientImpl(const ImageView<const T>& img, const Eigen::Vector2d& start,
                                       const CornerGradientOptions& o) {
  RefinedCorner out;
  const int r = o.radius;
  out.radius = r;
  out.position = start.allFinite() ? start : Eigen::Vector2d::Zero();
  const int ps = 2 * r + 3;  // patch side (one extra sample each side for the differences)
  const int side = 2 * r + 1;
  std::array<double, (2 * kMaxCornerRadius + 3) * (2 * kMaxCornerRadius + 3)> patch;
  std::array<double, kCornerMaxPixels> gx, gy, wt;
  std::array<double, 2 * kMaxCornerRadius + 1> ex;  // separable: exp(-x^2/r^2) exp(-y^2/r^2)
  for (int x = -r; x <= r; ++x)
    ex[static_cast<std::size_t>(x + r)] = std::exp(-static_cast<double>(x * x) / (r * r));
  for (int y = 0; y < side; ++y)
    for (int x = 0; x < side; ++x)
      wt[static_cast<std::size_t>(y * side + x)] =
          ex[static_cast<std::size_t>(y)] * ex[static_cast<std::size_t>(x)];
  // Samples of the patch around c: the same bilinear weights for every sample.
  auto sample = [&](const Eigen::Vector2d& c, int& x0, int& y0, double& fx, double& fy) {
    if (!(std::abs(c.x()) < 1e8 && std::abs(c.y()) < 1e8)) return false;
    const double bx = std::floor(c.x()), by = std::floor(c.y());
    x0 = static_cast<int>(bx) - r - 1;
    y0 = static_cast<int>(by) - r - 1;
    fx = c.x() - bx;
    fy = c.y() - by;
    if (x0 < 0 || y0 < 0 || x0 + ps >= img.width() || y0 + ps >= img.height()) return false;
    const double w00 = (1 - fx) * (1 - fy), w10 = fx * (1 - fy), w01 = (1 - fx) * fy, w11 = fx * fy;
    for (int j = 0; j < ps; ++j) {
      const T* r0 = img.row(y0 + j);
      const T* r1 = img.row(y0 + j + 1);
      for (int i = 0; i < ps; ++i) {
        const int x = x0 + i;
        patch[static_cast<std::size_t>(j * ps + i)] =
            w00 * static_cast<double>(r0[x]) + w10 * static_cast<double>(r0[x + 1]) +
            w01 * static_cast<double>(r1[x]) + w11 * static_cast<double>(r1[x + 1]);
      }
    }
    for (int j = 0; j < side; ++j)
      for (int i = 0; i < side; ++i) {
        const int k = (j + 1) * ps + i + 1;
        gx[static_cast<std::size_t>(j * side + i)] =
            0.5 * (patch[static_cast<std::size_t>(k + 1)] - patch[static_cast<std::size_t>(k - 1)]);
        gy[static_cast<std::size_t>(j * side + i)] =
            0.5 *
            (patch[static_cast<std::size_t>(k + ps)] - patch[static_cast<std::size_t>(k - ps)]);
      }
    return true;
  };
  int x0, y0;
  double fx, fy;
  Eigen::Vector2d c = start;
  if (!sample(c, x0, y0, fx, fy)) {
    failCorner(out, start, CornerStatus::kOutsideImage);
    return out;
  }
  const auto [pmin, pmax] = std::minmax_element(patch.begin(), patch.begin() + ps * ps);
  if (!(*pmax - *pmin >= o.min_contrast) || *pmax == *pmin) {
    failCorner(out, start, CornerStatus::kLowContrast);
    return out;
  }
  Eigen::Matrix2d A;
  bool converged = false;
  CornerStatus fail = CornerStatus::kNotConverged;
  int it = 0;
  while (it < o.max_iterations) {
    ++it;
    A.setZero();
    Eigen::Vector2d b = Eigen::Vector2d::Zero();
    for (int j = 0; j < side; ++j)
      for (int i = 0; i < side; ++i) {
        const std::size_t k = static_cast<std::size_t>(j * side + i);
        const double w = wt[k], ux = gx[k], uy = gy[k];
        const double axx = w * ux * ux, axy = w * ux * uy, ayy = w * uy * uy;
        A(0, 0) += axx;
        A(0, 1) += axy;
        A(1, 1) += ayy;
        const double qx = i - r, qy = j - r;
        b.x() += axx * qx + axy * qy;
        b.y() += axy * qx + ayy * qy;
      }
    A(1, 0) = A(0, 1);
    const double det = det2(A), tr = A.trace();
    if (!(tr > 0.0) || !(det > 1e-6 * tr * tr)) {
      fail = CornerStatus::kNoCorner;
      break;
    }
    const Eigen::Vector2d step = inv2(A) * b;
    c += step;
    if ((c - start).norm() > o.max_shift) {
      fail = CornerStatus::kMovedTooFar;
      break;
    }
    if (!sample(c, x0, y0, fx, fy)) {
      fail = CornerStatus::kOutsideImage;
      break;
    }
    if (step.norm() < o.tolerance) {
      converged = true;
      break;
    }
  }
  out.iterations = it;
  if (!converged) {
    failCorner(out, c.allFinite() ? c : start, fail);
    return out;
  }
  out.position = c;
  // Statistics at c: A, orthogonality residuals, and the propagation of pixel noise.
  A.setZero();
  double sw = 0.0, swr2 = 0.0;
  for (int j = 0; j < side; ++j)
    for (int i = 0; i < side; ++i) {
      const std::size_t k = static_cast<std::size_t>(j * side + i);
      const double w = wt[k], ux = gx[k], uy = gy[k];
      A(0, 0) += w * ux * ux;
      A(0, 1) += w * ux * uy;
      A(1, 1) += w * uy * uy;
      const double res = ux * (i - r) + uy * (j - r);
      sw += w;
      swr2 += w * res * res;
    }
  A(1, 0) = A(0, 1);
  out.rms = std::sqrt(swr2 / sw);
  // Window of pixels (not interpolated) around the nearest pixel, for angles and grey levels.
  CornerWindow win;
  int cx = 0, cy = 0;
  nearestPixel(c, cx, cy);
  if (!gatherWindow(img, cx, cy, r, win)) {
    failCorner(out, c, CornerStatus::kOutsideImage);
    return out;
  }
  Eigen::Vector2d normals;
  if (!dominantNormals(win.v, win.side, normals)) {
    failCorner(out, c, CornerStatus::kLowContrast);
    return out;
  }
  CornerParams p;
  p << c.x() - cx, c.y() - cy, normals.x(), normals.y(), 0.0, 0.0, 1.0 / o.initial_blur;
  fitGreyLevels(win, p);
  out.edge_angles = edgeDirections(p[2], p[3]);
  out.dark = p[4] - std::abs(p[5]);
  out.bright = p[4] + std::abs(p[5]);
  if (!(out.bright - out.dark >= o.min_contrast)) {
    failCorner(out, c, CornerStatus::kLowContrast);
    return out;
  }
  // dc = A^-1 sum_k w_k [(g_k . q_k) I + g_k q_k^T] dg_k, dg_k linear in the pixels of the
  // patch's support ((ps + 1)^2 pixels from (x0, y0)); Cov = sigma^2 A^-1 (sum_p v_p v_p^T) A^-T.
  constexpr int kSup = 2 * kMaxCornerRadius + 4;
  std::array<Eigen::Vector2d, kSup * kSup> infl;
  const int sup = ps + 1;
  for (int k = 0; k < sup * sup; ++k) infl[static_cast<std::size_t>(k)].setZero();
  const double bw[2][2] = {{(1 - fx) * (1 - fy), fx * (1 - fy)}, {(1 - fx) * fy, fx * fy}};
  for (int j = 0; j < side; ++j)
    for (int i = 0; i < side; ++i) {
      const std::size_t k = static_cast<std::size_t>(j * side + i);
      const Eigen::Vector2d gk(gx[k], gy[k]), qk(i - r, j - r);
      Eigen::Matrix2d M = gk * qk.transpose();
      M.diagonal().array() += gk.dot(qk);
      M *= wt[k];
      // Patch sample (i + 1 + di, j + 1 + dj) uses pixels (i + 1 + di + u, j + 1 + dj + v).
      const int pi = i + 1, pj = j + 1;
      for (int v = 0; v < 2; ++v)
        for (int u = 0; u < 2; ++u) {
          const double wgt = 0.5 * bw[v][u];
          infl[static_cast<std::size_t>((pj + v) * sup + pi + 1 + u)] += wgt * M.col(0);
          infl[static_cast<std::size_t>((pj + v) * sup + pi - 1 + u)] -= wgt * M.col(0);
          infl[static_cast<std::size_t>((pj + 1 + v) * sup + pi + u)] += wgt * M.col(1);
          infl[static_cast<std::size_t>((pj - 1 + v) * sup + pi + u)] -= wgt * M.col(1);
        }
    }
  Eigen::Matrix2d S = Eigen::Matrix2d::Zero();
  for (int k = 0; k < sup * sup; ++k)
    S.noalias() +=
        infl[static_cast<std::size_t>(k)] * infl[static_cast<std::size_t>(k)].transpose();
  // (At least 0.05 grey levels, so that a noise-free image keeps a positive definite result.)
  const double sigma =
      std::max(0.05, o.noise_sigma > 0.0 ? o.noise_sigma : estimateWindowNoise(win.v, win.side));
  const Eigen::Matrix2d Ai = inv2(A);
  Eigen::Matrix2d cov = sigma * sigma * Ai * S * Ai.transpose();
  cov = 0.5 * (cov + cov.transpose()).eval();
  if (!cov.allFinite() || !(det2(cov) > 0.0)) {
    failCorner(out, c, CornerStatus::kNoCorner);
    return out;
  }
  out.covariance = cov;
  out.status = CornerStatus::kConverged;
  return out;
}

}  // namespace detail

/// @brief Refines one corner by fitting the blurred two-edge corner model (file comment).
/// @param image   grey image (uint8_t, uint16_t, float, ...)
/// @param start   initial position (px), within about 1.5 px of the corner
/// @param options window radius, iterations, tolerances; validated (InvalidArgument)
/// @return the refined corner; check status (ok()) before using it
template <typename T>
RefinedCorner refineCornerModel(ImageView<const T> image, const Eigen::Vector2d& start,
                                const CornerModelOptions& options = {}) {
  options.validate();
  return detail::refineCornerModelImpl(image, start, nullptr, options);
}

/// @brief As refineCornerModel, with the initial edge directions given (rad, e.g. from the
/// grid of a detected board) instead of estimated from the window.
template <typename T>
RefinedCorner refineCornerModel(ImageView<const T> image, const Eigen::Vector2d& start,
                                const Eigen::Vector2d& edge_angles,
                                const CornerModelOptions& options = {}) {
  options.validate();
  const bool finite = edge_angles.allFinite();
  return detail::refineCornerModelImpl(image, start, finite ? &edge_angles : nullptr, options);
}

/// @brief Refines one corner by gradient orthogonality (cv::cornerSubPix's method; file
/// comment), with a covariance from the propagation of pixel noise.
template <typename T>
RefinedCorner refineCornerGradient(ImageView<const T> image, const Eigen::Vector2d& start,
                                   const CornerGradientOptions& options = {}) {
  options.validate();
  return detail::refineCornerGradientImpl(image, start, options);
}

namespace detail {

/// The batch loop of refineCornersModel / refineCornersGradient: validates the options and the
/// seeds' radii (messages name `who`), resizes `out`, and sets out[i] = refine(seeds[i], the
/// options with the seed's radius when it has one) in fixed chunks of 64 seeds (results do not
/// depend on the thread count).
template <class Options, class Refine>
void refineCornersBatch(const char* who, const std::vector<CornerSeed>& seeds,
                        std::vector<RefinedCorner>& out, const Options& options, int threads,
                        Refine&& refine) {
  options.validate();
  for (const CornerSeed& s : seeds)
    require(s.radius == 0 || (s.radius >= kMinCornerRadius && s.radius <= kMaxCornerRadius), who,
            ": seed radius ", s.radius, " outside [", kMinCornerRadius, ", ", kMaxCornerRadius,
            "]");
  out.resize(seeds.size());
  const int n = static_cast<int>(seeds.size());
  parallelForChunks(
      0, n, (n + 63) / 64,
      [&](int b, int e) {
        for (int i = b; i < e; ++i) {
          const CornerSeed& s = seeds[static_cast<std::size_t>(i)];
          Options o = options;
          if (s.radius > 0) o.radius = s.radius;
          out[static_cast<std::size_t>(i)] = refine(s, o);
        }
      },
      threads);
}

}  // namespace detail

/// @brief Refines many corners with the model fit, in parallel (fixed chunks: results do not
/// depend on the thread count). Seeds with radius 0 use options.radius; out is resized.
template <typename T>
void refineCornersModel(ImageView<const T> image, const std::vector<CornerSeed>& seeds,
                        std::vector<RefinedCorner>& out, const CornerModelOptions& options = {},
                        int threads = 0) {
  detail::refineCornersBatch("calib::refineCornersModel", seeds, out, options, threads,
                             [&](const CornerSeed& s, const CornerModelOptions& o) {
                               const bool angles = s.has_edge_angles && s.edge_angles.allFinite();
                               return detail::refineCornerModelImpl(
                                   image, s.position, angles ? &s.edge_angles : nullptr, o);
                             });
}

/// @brief Refines many corners with the gradient refiner, in parallel (as refineCornersModel;
/// edge angles of the seeds are not used).
template <typename T>
void refineCornersGradient(ImageView<const T> image, const std::vector<CornerSeed>& seeds,
                           std::vector<RefinedCorner>& out,
                           const CornerGradientOptions& options = {}, int threads = 0) {
  detail::refineCornersBatch("calib::refineCornersGradient", seeds, out, options, threads,
                             [&](const CornerSeed& s, const CornerGradientOptions& o) {
                               return detail::refineCornerGradientImpl(image, s.position, o);
                             });
}

/// @name Overloads for Image<T> and mutable views (deduction does not see the conversion).
/// @{
template <typename T>
RefinedCorner refineCornerModel(const Image<T>& image, const Eigen::Vector2d& start,
                                const CornerModelOptions& options = {}) {
  return refineCornerModel(ImageView<const T>(image.view()), start, options);
}
template <typename T, typename = std::enable_if_t<!std::is_const_v<T>>>
RefinedCorner refineCornerModel(ImageView<T> image, const Eigen::Vector2d& start,
                                const CornerModelOptions& options = {}) {
  return refineCornerModel(ImageView<const T>(image), start, options);
}
template <typename T>
RefinedCorner refineCornerModel(const Image<T>& image, const Eigen::Vector2d& start,
                                const Eigen::Vector2d& edge_angles,
                                const CornerModelOptions& options = {}) {
  return refineCornerModel(ImageView<const T>(image.view()), start, edge_angles, options);
}
template <typename T, typename = std::enable_if_t<!std::is_const_v<T>>>
RefinedCorner refineCornerModel(ImageView<T> image, const Eigen::Vector2d& start,
                                const Eigen::Vector2d& edge_angles,
                                const CornerModelOptions& options = {}) {
  return refineCornerModel(ImageView<const T>(image), start, edge_angles, options);
}
template <typename T>
RefinedCorner refineCornerGradient(const Image<T>& image, const Eigen::Vector2d& start,
                                   const CornerGradientOptions& options = {}) {
  return refineCornerGradient(ImageView<const T>(image.view()), start, options);
}
template <typename T, typename = std::enable_if_t<!std::is_const_v<T>>>
RefinedCorner refineCornerGradient(ImageView<T> image, const Eigen::Vector2d& start,
                                   const CornerGradientOptions& options = {}) {
  return refineCornerGradient(ImageView<const T>(image), start, options);
}
template <typename T>
void refineCornersModel(const Image<T>& image, const std::vector<CornerSeed>& seeds,
                        std::vector<RefinedCorner>& out, const CornerModelOptions& options = {},
                        int threads = 0) {
  refineCornersModel(ImageView<const T>(image.view()), seeds, out, options, threads);
}
template <typename T>
void refineCornersGradient(const Image<T>& image, const std::vector<CornerSeed>& seeds,
                           std::vector<RefinedCorner>& out,
                           const CornerGradientOptions& options = {}, int threads = 0) {
  refineCornersGradient(ImageView<const T>(image.view()), seeds, out, options, threads);
}
/// @}

}  // namespace f6d::calib
