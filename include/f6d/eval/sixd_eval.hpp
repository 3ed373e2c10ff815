#pragma once
/// @file
/// @brief Scoring 6D Vision (paper Section 6) against the simulator's exact ground truth:
/// per-feature state errors and NEES against the rectified ground truth of a frame
/// (sim::SequenceRenderer), moving-object estimates against the frame's objects (matches and
/// phantoms), summaries (mean, median, RMS, 90 % quantile), the chi-square band of a mean NEES
/// and detection latencies over a sequence.
///
/// Features. A FeatureEstimate holds the rectified left pixel of a tracked feature and its
/// filter state (X, Y, Z, Vx, Vy, Vz) in the vehicle frame (x left, y up, z forward; velocity
/// over ground) with its covariance. Its truth is looked up in the rectified ground truth
/// (sim::GroundTruth with points, object ids and velocities): the nearest pixel (x, y) =
/// round(pixel) and its 3 x 3 neighbourhood must all lie in the image, see the same object
/// (not the sky, not outside the valid image) and have depths within 5 % of the centre's;
/// otherwise the score is invalid (the feature sits on a depth edge, where a one-pixel error
/// changes the truth completely). The true point and velocity are then interpolated
/// bilinearly between the four pixel centres around the feature's sub-pixel position (all
/// inside that neighbourhood; at a pixel centre this is that pixel's truth), the point taken
/// from the rectified frame into the vehicle frame by T_vehicle_rect. Errors:
///   position_error          |p - p_true| (m)
///   velocity_error          |v - v_true| (m/s)
///   lateral_velocity_error  |v.x - v_true.x| (m/s; vehicle x, the crossing direction)
///   nees                    e^T C^-1 e, e = state - true state (6 dof); NaN when the
///                           covariance is not symmetric positive definite
///   range                   |p_true| from the left rectified camera centre (m)
///   azimuth_deg             atan2(|X|, Z) of p_true in the rectified frame (deg; 0 straight
///                           ahead, 75 at the edges of the default 150 degree image)
///   moving                  the true velocity is not zero (the renderer's velocities of static
///                           objects are exactly zero)
///
/// Objects. An ObjectEstimate (a cluster of 6D vectors: position, velocity, number of
/// vectors) matches the moving truth object of the frame whose bounding box (sim::ObjectTruth,
/// the object's boxes at that frame in the vehicle frame) is nearest to the estimated position
/// within ObjectGate::distance (3 m by default; 0 when inside the box); none within the gate:
/// a phantom (truth_index -1). Static objects never match: an estimate on a parked car is a
/// phantom.
///
/// NEES band. For N independent NEES samples of a consistent filter (each chi-square with
/// dof degrees of freedom) the mean NEES times N is chi-square with N dof degrees; neesBand
/// gives the two-sided interval of the mean that holds with the given probability.
///
/// Threading: pure functions; DetectionLatency is a plain accumulator.

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <iterator>
#include <limits>
#include <vector>

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <Eigen/Geometry>

#include "f6d/core/error.hpp"
#include "f6d/sim/renderer.hpp"
#include "f6d/sim/scene.hpp"
#include "f6d/sim/sequence.hpp"

namespace f6d::eval {

/// A tracked feature's filter output (see the file comment).
struct FeatureEstimate {
  Eigen::Vector2f pixel = Eigen::Vector2f::Zero();  ///< rectified left image (px)
  Eigen::Matrix<float, 6, 1> state = Eigen::Matrix<float, 6, 1>::Zero();  ///< X,Y,Z,Vx,Vy,Vz
  Eigen::Matrix<float, 6, 6> covariance = Eigen::Matrix<float, 6, 6>::Identity();
  int updates = 0;  ///< measurement updates of the filter so far
};

/// The estimates of a range of features with `pixel`, `state`, `covariance` and `updates` (e.g.
/// f6d::SixDFrame::features) into `out` (resized; its memory reused).
template <class Features>
void toFeatureEstimates(const Features& features, std::vector<FeatureEstimate>& out) {
  out.resize(static_cast<std::size_t>(std::distance(std::begin(features), std::end(features))));
  std::size_t i = 0;
  for (const auto& f : features) out[i++] = {f.pixel, f.state, f.covariance, f.updates};
}

/// The score of one feature (see the file comment; errors are NaN where !valid).
struct FeatureScore {
  sim::ObjectId object = sim::kNoPixel;  ///< object at the feature's pixel
  bool moving = false;
  float range = 0.0f;
  float velocity_error = 0.0f;
  float lateral_velocity_error = 0.0f;
  float position_error = 0.0f;
  float nees = 0.0f;
  float azimuth_deg = 0.0f;  ///< |azimuth| of the true point, atan2(|X|, Z) rectified (deg)
  int updates = 0;           ///< copied from the estimate
  bool valid = false;        ///< the truth could be looked up
};

namespace detail {

inline constexpr float kNaNf = std::numeric_limits<float>::quiet_NaN();

// e^T C^-1 e in double; NaN unless C is symmetric (to 1e-5 relative) and positive definite.
inline double nees6(const Eigen::Matrix<double, 6, 1>& e, const Eigen::Matrix<double, 6, 6>& C) {
  if (!C.allFinite() || !e.allFinite()) return std::numeric_limits<double>::quiet_NaN();
  const double scale = C.cwiseAbs().maxCoeff();
  if (!(scale > 0.0) || (C - C.transpose()).cwiseAbs().maxCoeff() > 1e-5 * scale)
    return std::numeric_limits<double>::quiet_NaN();
  const Eigen::LLT<Eigen::Matrix<double, 6, 6>> llt(C);
  if (llt.info() != Eigen::Success) return std::numeric_limits<double>::quiet_NaN();
  const Eigen::Matrix<double, 6, 1> y = llt.matrixL().solve(e);
  return y.squaredNorm();
}

}  // namespace detail

/// @brief Scores n features against the rectified ground truth `rect_gt` of their frame.
/// @param rect_gt        ground truth of the rectified left image (kGtPoint, kGtObjectId and
///                       kGtVelocity filled, same size)
/// @param T_vehicle_rect left rectified frame -> vehicle frame (RectificationMap::
///                       T_vehicle_rect(), sim::SequenceRenderer::T_vehicle_rect())
/// @param f, n, out      n >= 0 estimates and n scores (out[i] for f[i])
/// Throws InvalidArgument when the ground truth lacks an image, n < 0, a pointer is null
/// for n > 0 or the pose is not finite; a feature without truth gets valid = false.
inline void scoreFeatures(const sim::GroundTruth& rect_gt, const Eigen::Isometry3d& T_vehicle_rect,
                          const FeatureEstimate* f, int n, FeatureScore* out) {
  const unsigned need = sim::kGtPoint | sim::kGtObjectId | sim::kGtVelocity;
  require((rect_gt.flags & need) == need,
          "eval::scoreFeatures: rect_gt must hold points, object ids and velocities");
  const Size size = rect_gt.point.size();
  require(rect_gt.object_id.size() == size && rect_gt.velocity.size() == size,
          "eval::scoreFeatures: rect_gt's images differ in size");
  require(n >= 0, "eval::scoreFeatures: n must be >= 0, got ", n);
  require(n == 0 || (f != nullptr && out != nullptr),
          "eval::scoreFeatures: null estimate or score array for n = ", n);
  require(T_vehicle_rect.matrix().allFinite(), "eval::scoreFeatures: T_vehicle_rect not finite");
  const int W = size.width, H = size.height;
  for (int i = 0; i < n; ++i) {
    const FeatureEstimate& e = f[i];
    FeatureScore& s = out[i];
    s = FeatureScore{};
    s.updates = e.updates;
    s.range = s.velocity_error = s.lateral_velocity_error = s.position_error = s.nees =
        s.azimuth_deg = detail::kNaNf;
    const double px = e.pixel.x(), py = e.pixel.y();
    if (!(std::isfinite(px) && std::isfinite(py))) continue;
    if (px < 1.0 || py < 1.0 || px > W - 2.0 || py > H - 2.0) continue;  // 3x3 inside
    const int xc = static_cast<int>(std::lround(px)), yc = static_cast<int>(std::lround(py));
    const sim::ObjectId id = rect_gt.object_id(xc, yc);
    s.object = id;
    if (id == sim::kSkyId || id == sim::kNoPixel) continue;
    const float zc = rect_gt.point(xc, yc).z;
    bool ok = std::isfinite(zc) && zc > 0.0f;
    for (int dy = -1; dy <= 1 && ok; ++dy)
      for (int dx = -1; dx <= 1 && ok; ++dx) {
        const float z = rect_gt.point(xc + dx, yc + dy).z;
        ok = rect_gt.object_id(xc + dx, yc + dy) == id && std::isfinite(z) &&
             std::abs(z - zc) <= 0.05f * zc;
      }
    if (!ok) continue;
    // Bilinear interpolation between the four pixel centres around (px, py).
    const int x0 = std::min(static_cast<int>(std::floor(px)), W - 2);
    const int y0 = std::min(static_cast<int>(std::floor(py)), H - 2);
    const double fx = px - x0, fy = py - y0;
    Eigen::Vector3d p = Eigen::Vector3d::Zero(), v = Eigen::Vector3d::Zero();
    for (int q = 0; q < 4; ++q) {
      const int xi = x0 + (q & 1), yi = y0 + (q >> 1);
      const double w = ((q & 1) ? fx : 1.0 - fx) * ((q >> 1) ? fy : 1.0 - fy);
      if (w == 0.0) continue;
      const sim::Float3 pt = rect_gt.point(xi, yi);
      const sim::Float3 vt = rect_gt.velocity(xi, yi);
      p += w * Eigen::Vector3d(pt.x, pt.y, pt.z);
      v += w * Eigen::Vector3d(vt.x, vt.y, vt.z);
    }
    const Eigen::Vector3d p_vehicle = T_vehicle_rect * p;
    Eigen::Matrix<double, 6, 1> truth;
    truth << p_vehicle, v;
    const Eigen::Matrix<double, 6, 1> err = e.state.cast<double>() - truth;
    s.valid = true;
    s.moving = v.squaredNorm() > 0.0;
    s.range = static_cast<float>(p.norm());
    s.azimuth_deg =
        static_cast<float>(std::atan2(std::abs(p.x()), p.z()) * 180.0 / 3.14159265358979323846);
    s.position_error = static_cast<float>(err.head<3>().norm());
    s.velocity_error = static_cast<float>(err.tail<3>().norm());
    s.lateral_velocity_error = static_cast<float>(std::abs(err[3]));
    s.nees = static_cast<float>(detail::nees6(err, e.covariance.cast<double>()));
  }
}

/// A moving-object estimate (a cluster of 6D vectors) in the vehicle frame of its frame.
struct ObjectEstimate {
  std::uint32_t id = 0;                                ///< the estimator's own id
  Eigen::Vector3f position = Eigen::Vector3f::Zero();  ///< m
  Eigen::Vector3f velocity = Eigen::Vector3f::Zero();  ///< over ground, m/s
  int vectors = 0;                                     ///< 6D vectors in the cluster
};

/// The estimates of a range of objects with `id`, `position`, `velocity` and `vectors` (e.g.
/// f6d::SixDFrame::objects) into `out` (resized; its memory reused).
template <class Objects>
void toObjectEstimates(const Objects& objects, std::vector<ObjectEstimate>& out) {
  out.resize(static_cast<std::size_t>(std::distance(std::begin(objects), std::end(objects))));
  std::size_t i = 0;
  for (const auto& o : objects) out[i++] = {o.id, o.position, o.velocity, o.vectors};
}

/// The match of one ObjectEstimate (errors NaN for a phantom).
struct ObjectMatch {
  int truth_index = -1;              ///< index into FrameTruth::objects; -1: phantom
  float position_error = 0.0f;       ///< distance to the object's bounding box (0 inside, m)
  float center_error = 0.0f;         ///< distance to the bounding box centre (m)
  float speed_error = 0.0f;          ///< | |v| - |v_true| | (m/s)
  float direction_error_deg = 0.0f;  ///< angle between v and v_true (deg; NaN when |v| = 0)
};

/// How estimates are matched to truth objects.
struct ObjectGate {
  double distance = 3.0;  ///< m: largest distance from the estimate to the object's box
  void validate() const {
    require(std::isfinite(distance) && distance >= 0.0,
            "eval::ObjectGate: distance must be >= 0, got ", distance);
  }
};

/// @brief Matches n object estimates against the moving objects of `truth` (see the file
/// comment). Several estimates may match the same object. Throws InvalidArgument when n < 0
/// or a pointer is null for n > 0.
inline void scoreObjects(const sim::FrameTruth& truth, const ObjectEstimate* o, int n,
                         ObjectMatch* out, const ObjectGate& gate = {}) {
  gate.validate();
  require(n >= 0, "eval::scoreObjects: n must be >= 0, got ", n);
  require(n == 0 || (o != nullptr && out != nullptr),
          "eval::scoreObjects: null estimate or match array for n = ", n);
  for (int i = 0; i < n; ++i) {
    const ObjectEstimate& e = o[i];
    ObjectMatch& m = out[i];
    m = ObjectMatch{};
    m.position_error = m.center_error = m.speed_error = m.direction_error_deg = detail::kNaNf;
    const Eigen::Vector3d p = e.position.cast<double>();
    if (!p.allFinite()) continue;
    double best = std::numeric_limits<double>::infinity();
    for (std::size_t k = 0; k < truth.objects.size(); ++k) {
      const sim::ObjectTruth& t = truth.objects[k];
      if (!t.moving) continue;
      const double d = t.distanceToBox(p);
      if (d <= gate.distance && d < best) {
        best = d;
        m.truth_index = static_cast<int>(k);
      }
    }
    if (m.truth_index < 0) continue;
    const sim::ObjectTruth& t = truth.objects[static_cast<std::size_t>(m.truth_index)];
    const Eigen::Vector3d c = t.center();
    const Eigen::Vector3d v = e.velocity.cast<double>();
    const Eigen::Vector3d vt = t.pointVelocity(c);
    m.position_error = static_cast<float>(best);
    m.center_error = static_cast<float>((p - c).norm());
    m.speed_error = static_cast<float>(std::abs(v.norm() - vt.norm()));
    const double nv = v.norm(), nt = vt.norm();
    if (nv > 0.0 && nt > 0.0) {
      const double cosa = std::clamp(v.dot(vt) / (nv * nt), -1.0, 1.0);
      m.direction_error_deg = static_cast<float>(std::acos(cosa) * 180.0 / 3.14159265358979323846);
    }
  }
}

/// Counts of one frame's object matches.
struct ObjectFrameSummary {
  int estimates = 0;       ///< estimates scored
  int phantoms = 0;        ///< estimates without a moving object within the gate
  int moving_visible = 0;  ///< moving objects with >= min_visible_pixels
  int detected = 0;        ///< of those, matched by at least one estimate
};

/// Summary of one frame's matches (from scoreObjects on the same truth).
inline ObjectFrameSummary summarizeObjects(const sim::FrameTruth& truth, const ObjectMatch* m,
                                           int n, int min_visible_pixels = 400) {
  require(n >= 0 && (n == 0 || m != nullptr), "eval::summarizeObjects: bad match array (n = ", n,
          ")");
  ObjectFrameSummary s;
  s.estimates = n;
  for (int i = 0; i < n; ++i) s.phantoms += m[i].truth_index < 0;
  for (std::size_t k = 0; k < truth.objects.size(); ++k) {
    const sim::ObjectTruth& t = truth.objects[k];
    if (!t.moving || t.visible_pixels < min_visible_pixels) continue;
    ++s.moving_visible;
    for (int i = 0; i < n; ++i)
      if (m[i].truth_index == static_cast<int>(k)) {
        ++s.detected;
        break;
      }
  }
  return s;
}

/// @brief Over a sequence: per moving object the first frame in which it shows at least
/// min_visible_pixels and the first frame (at or after it) in which an estimate matches it.
class DetectionLatency {
 public:
  explicit DetectionLatency(int min_visible_pixels = 400) : min_pixels_(min_visible_pixels) {
    require(min_visible_pixels >= 0, "eval::DetectionLatency: min_visible_pixels must be >= 0");
  }
  /// Adds a frame (truth with visible_pixels, matches from scoreObjects on it).
  void add(const sim::FrameTruth& truth, const ObjectMatch* m, int n) {
    require(n >= 0 && (n == 0 || m != nullptr), "eval::DetectionLatency::add: bad match array");
    if (first_visible_.size() < truth.objects.size()) {
      first_visible_.resize(truth.objects.size(), -1);
      first_detected_.resize(truth.objects.size(), -1);
    }
    for (std::size_t k = 0; k < truth.objects.size(); ++k) {
      const sim::ObjectTruth& t = truth.objects[k];
      if (!t.moving) continue;
      if (first_visible_[k] < 0 && t.visible_pixels >= min_pixels_) first_visible_[k] = truth.index;
      if (first_visible_[k] < 0 || first_detected_[k] >= 0) continue;
      for (int i = 0; i < n; ++i)
        if (m[i].truth_index == static_cast<int>(k)) {
          first_detected_[k] = truth.index;
          break;
        }
    }
  }
  /// First frame index with >= min_visible_pixels of object `id` (-1: none yet).
  int firstVisible(sim::ObjectId id) const { return at(first_visible_, id); }
  /// First frame index (>= firstVisible) in which it was matched (-1: none yet).
  int firstDetected(sim::ObjectId id) const { return at(first_detected_, id); }
  /// firstDetected - firstVisible in frames, -1 when not (yet) detected.
  int latencyFrames(sim::ObjectId id) const {
    const int d = firstDetected(id);
    return d < 0 ? -1 : d - firstVisible(id);
  }

 private:
  static int at(const std::vector<int>& v, sim::ObjectId id) {
    const int k = static_cast<int>(id) - static_cast<int>(sim::kFirstObjectId);
    return k >= 0 && k < static_cast<int>(v.size()) ? v[static_cast<std::size_t>(k)] : -1;
  }
  int min_pixels_;
  std::vector<int> first_visible_, first_detected_;
};

/// Summary statistics of a set of values (NaN values are counted apart, not used).
struct ErrorSummary {
  long count = 0;      ///< finite values used
  long nan_count = 0;  ///< NaN values skipped
  double mean = std::numeric_limits<double>::quiet_NaN();
  double median = std::numeric_limits<double>::quiet_NaN();
  double rms = std::numeric_limits<double>::quiet_NaN();
  double p90 = std::numeric_limits<double>::quiet_NaN();  ///< 90 % quantile
  double max = std::numeric_limits<double>::quiet_NaN();
};

/// @brief Summary of `values` (NaN values removed, the rest sorted in place). Quantiles are order
/// statistics: the value of rank floor(q (count - 1)). Infinite values are used (they make mean and
/// RMS infinite).
inline ErrorSummary summarize(std::vector<float>& values) {
  ErrorSummary s;
  const auto mid =
      std::partition(values.begin(), values.end(), [](float v) { return !std::isnan(v); });
  s.nan_count = static_cast<long>(values.end() - mid);
  values.erase(mid, values.end());
  s.count = static_cast<long>(values.size());
  if (values.empty()) return s;
  std::sort(values.begin(), values.end());
  double sum = 0.0, sq = 0.0;
  for (float v : values) {
    sum += v;
    sq += double(v) * v;
  }
  const auto q = [&](double p) {
    return double(values[static_cast<std::size_t>(p * static_cast<double>(values.size() - 1))]);
  };
  s.mean = sum / static_cast<double>(s.count);
  s.rms = std::sqrt(sq / static_cast<double>(s.count));
  s.median = q(0.5);
  s.p90 = q(0.9);
  s.max = double(values.back());
  return s;
}

/// Which feature scores a summary uses.
struct FeatureFilter {
  int min_updates = 0;       ///< estimates with fewer updates are skipped
  int moving = -1;           ///< 1: moving truth only, 0: static only, -1: both
  double max_range = 1e30;   ///< m: truth range limit
  sim::ObjectId object = 0;  ///< only this object (0: any)
};

/// Summaries of feature scores (valid ones passing the filter).
struct FeatureSummary {
  long total = 0;  ///< scores given
  long valid = 0;  ///< valid ones
  long used = 0;   ///< valid ones passing the filter
  ErrorSummary position, velocity, lateral_velocity, nees;
};

/// @brief Summarises n scores (workspace-free: allocates its value lists; not for per-frame
/// hot loops).
inline FeatureSummary summarizeFeatures(const FeatureScore* s, int n,
                                        const FeatureFilter& filter = {}) {
  require(n >= 0 && (n == 0 || s != nullptr), "eval::summarizeFeatures: bad score array (n = ", n,
          ")");
  FeatureSummary out;
  out.total = n;
  std::vector<float> pos, vel, lat, nees;
  for (int i = 0; i < n; ++i) {
    const FeatureScore& f = s[i];
    if (!f.valid) continue;
    ++out.valid;
    if (f.updates < filter.min_updates) continue;
    if (filter.moving >= 0 && f.moving != (filter.moving == 1)) continue;
    if (!(f.range <= filter.max_range)) continue;
    if (filter.object != 0 && f.object != filter.object) continue;
    ++out.used;
    pos.push_back(f.position_error);
    vel.push_back(f.velocity_error);
    lat.push_back(f.lateral_velocity_error);
    nees.push_back(f.nees);
  }
  out.position = summarize(pos);
  out.velocity = summarize(vel);
  out.lateral_velocity = summarize(lat);
  out.nees = summarize(nees);
  return out;
}

/// @brief Regularised lower incomplete gamma function P(a, x) (a > 0, x >= 0): series for
/// x < a + 1, continued fraction (modified Lentz) otherwise, to about 1e-14.
inline double regularizedGammaP(double a, double x) {
  require(a > 0.0 && std::isfinite(a) && x >= 0.0,
          "eval::regularizedGammaP: needs a > 0 and x >= 0, got a = ", a, ", x = ", x);
  if (x == 0.0) return 0.0;
  if (std::isinf(x)) return 1.0;
  const double lg = std::lgamma(a);
  if (x < a + 1.0) {
    double term = 1.0 / a, sum = term;
    for (int k = 1; k < 100000; ++k) {
      term *= x / (a + k);
      sum += term;
      if (std::abs(term) < 1e-16 * std::abs(sum)) break;
    }
    return std::min(1.0, sum * std::exp(-x + a * std::log(x) - lg));
  }
  constexpr double tiny = 1e-300;
  double b = x + 1.0 - a, c = 1.0 / tiny, d = 1.0 / b, h = d;
  for (int k = 1; k < 100000; ++k) {
    const double an = -k * (k - a);
    b += 2.0;
    d = an * d + b;
    if (std::abs(d) < tiny) d = tiny;
    c = b + an / c;
    if (std::abs(c) < tiny) c = tiny;
    d = 1.0 / d;
    const double delta = d * c;
    h *= delta;
    if (std::abs(delta - 1.0) < 1e-16) break;
  }
  return std::max(0.0, 1.0 - std::exp(-x + a * std::log(x) - lg) * h);
}

/// Chi-square distribution function with k > 0 degrees of freedom.
inline double chi2Cdf(double x, double k) {
  require(k > 0.0, "eval::chi2Cdf: degrees of freedom must be > 0, got ", k);
  return x <= 0.0 ? 0.0 : regularizedGammaP(0.5 * k, 0.5 * x);
}

/// Chi-square quantile: the x with chi2Cdf(x, k) = p, p in (0, 1), by bisection (1e-12
/// relative).
inline double chi2Quantile(double p, double k) {
  require(p > 0.0 && p < 1.0, "eval::chi2Quantile: p must be in (0, 1), got ", p);
  require(k > 0.0 && std::isfinite(k), "eval::chi2Quantile: degrees of freedom must be > 0");
  double lo = 0.0, hi = std::max(1.0, k);
  while (chi2Cdf(hi, k) < p) hi *= 2.0;
  for (int it = 0; it < 200 && hi - lo > 1e-12 * hi; ++it) {
    const double mid = 0.5 * (lo + hi);
    (chi2Cdf(mid, k) < p ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

/// Interval of a mean NEES.
struct NeesBand {
  double lo = 0.0, hi = 0.0;
  bool contains(double mean_nees) const { return mean_nees >= lo && mean_nees <= hi; }
};

/// @brief The two-sided `probability` interval of the mean of N >= 1 NEES samples of a
/// consistent filter with `dof` state dimensions: [chi2Quantile((1 - P) / 2, N dof),
/// chi2Quantile((1 + P) / 2, N dof)] / N. (dof = 6, N = 1, P = 0.95: [1.237, 14.449].)
inline NeesBand neesBand(int dof, long N, double probability = 0.95) {
  require(N >= 1, "eval::neesBand: needs N >= 1 samples, got ", N);
  require(dof >= 1, "eval::neesBand: dof must be >= 1, got ", dof);
  require(probability > 0.0 && probability < 1.0,
          "eval::neesBand: probability must be in (0, 1), got ", probability);
  const double k = static_cast<double>(N) * dof;
  NeesBand b;
  b.lo = chi2Quantile(0.5 * (1.0 - probability), k) / static_cast<double>(N);
  b.hi = chi2Quantile(0.5 * (1.0 + probability), k) / static_cast<double>(N);
  return b;
}

}  // namespace f6d::eval
