#pragma once
/// @file
/// @brief Conversion between camera models: fits the parameters of one model so that it
/// projects the rays of another onto the same pixels, by least squares over the field of view.
///
/// What is minimised. Let u_i be sample pixels of the source camera and r_i = unproject(u_i)
/// their rays. convertCamera<To>(src, size) finds the target's parameters k that minimise
///
///     F(k) = 1/2 sum_i rho(|project_To(r_i; k) - u_i|^2)
///
/// (rho: squared loss, or Huber with ConversionOptions::robust_scale px) by Levenberg-Marquardt
/// (f6d/optim/levenberg_marquardt.hpp) with the target's analytic d_uv_d_params, on parameters
/// scaled by the norms of the initial Jacobian's columns (focal lengths in pixels and distortion
/// coefficients of 1e-3 would otherwise be damped alike). A ray the target cannot project at k
/// (outside its domain) counts as a failure: its residual is the constant
/// (failure_penalty, 0) px with a zero Jacobian, so a step that pushes samples out of the
/// domain raises F and is rejected, while samples the target can never project (a pinhole
/// beyond 90 degrees) do not pull at the others. A failure costs as much as a residual of
/// failure_penalty px, so keep that well above the residuals expected (default 100 px): a fit
/// whose residuals exceed it is better off with samples outside its domain. The pixel distance
/// is the measure: it is what a calibration minimises, and it reads directly as "pixels off".
///
/// Sampling. A grid over the whole image, corners included: nx = ceil((w - 1) / spacing) + 1
/// columns evenly spread over [0, w - 1] (likewise rows), so neighbours are at most `spacing`
/// px apart. Kept are the pixels the source unprojects whose ray lies at most `max_angle` off
/// the optical axis (z of the camera frame).
///
/// Which field to fit. The result is the least-squares fit over the sampled field, which by
/// default is every pixel the source unprojects, corners of the imager included. A model
/// fitted to images is constrained only where the lens sees; set max_angle to the lens's half
/// field of view to get what a calibration would give. Measured on TUM VI cam0 (KB4, 512x512,
/// corners at 115 degrees, lens 195 degrees): to a double sphere within 90 degrees, xi =
/// -0.1737 and alpha = 0.5935 (basalt's calibration: -0.1721, 0.5931); over the whole square,
/// xi = 0.31 and alpha = 0.72, a lower minimum there (0.099 against 0.18 px RMS) but another
/// lens. The double sphere's fx, xi and alpha are nearly dependent over small fields (within
/// 60 degrees the same camera fits to 0.003 px with xi = 0.34).
///
/// Start and domain. The initial values come from the source, taken at its optical axis:
/// principal point = project((0, 0, 1)), focal lengths = d u / d X and d v / d Y there (so a
/// double sphere's fx / (1 + xi) is a KB4's fx); the distortion starts at zero (for the double
/// sphere, xi = 0 and alpha = 0.5: the stereographic projection, defined on the whole sphere
/// but the backward axis, where alpha = 0 would be a pinhole). The target's domain limit, for
/// the models that take one (Equidistant and KannalaBrandt4 max_theta), is the largest sampled
/// angle plus `domain_margin`, below pi. Both come from ConversionTraits<Model>, which a new
/// camera model specialises (see there).
///
/// Result: the camera (ConversionResult::camera), the RMS and largest residual over the samples
/// the target projects, the largest angle they cover, the numbers of samples used, failed and
/// skipped, every sample with its residual (to see where a model fits badly), and the solver's
/// summary.
///
/// Errors: InvalidArgument for an empty image, bad options, a source that cannot project its
/// optical axis, or fewer valid samples than target parameters ("no valid sample" when none).
/// Threading: sequential, on the calling thread; no shared state, so concurrent calls are safe.
/// Memory: the samples and the solver's m x n matrices (offline use: about 12 MB for
/// 1628x1236 at 8 px, 32000 samples; that conversion takes about 0.1 s at -O2 on one core).

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <type_traits>
#include <vector>

#include <Eigen/Core>

#include "f6d/camera/concept.hpp"
#include "f6d/camera/double_sphere.hpp"
#include "f6d/camera/equidistant.hpp"
#include "f6d/camera/kannala_brandt4.hpp"
#include "f6d/camera/pinhole.hpp"
#include "f6d/core/error.hpp"
#include "f6d/image/image.hpp"
#include "f6d/optim/levenberg_marquardt.hpp"

namespace f6d::calib {

/// Options of convertCamera.
struct ConversionOptions {
  double spacing = 8.0;  ///< largest distance of neighbouring grid samples (px), >= 1
  /// Largest angle off the optical axis of a sample (rad, in (0, pi]); pi keeps every pixel
  /// the source unprojects.
  double max_angle = 3.14159265358979323846;
  /// Target domain limit beyond the largest sampled angle (rad, >= 0; models with max_theta).
  double domain_margin = 0.017453292519943295;  // 1 degree
  double failure_penalty = 100.0;  ///< residual of a sample the target cannot project (px), > 0
  double robust_scale = 0.0;       ///< > 0: Huber loss with this scale (px); 0: squared loss
  int max_iterations = 200;        ///< Levenberg-Marquardt steps at most, >= 1

  void validate() const {
    require(std::isfinite(spacing) && spacing >= 1.0,
            "ConversionOptions: spacing must be >= 1 px, got ", spacing);
    require(std::isfinite(max_angle) && max_angle > 0.0 && max_angle <= 3.14159265358979323846,
            "ConversionOptions: max_angle must be in (0, pi], got ", max_angle);
    require(std::isfinite(domain_margin) && domain_margin >= 0.0,
            "ConversionOptions: domain_margin must be >= 0, got ", domain_margin);
    require(std::isfinite(failure_penalty) && failure_penalty > 0.0,
            "ConversionOptions: failure_penalty must be positive, got ", failure_penalty);
    require(std::isfinite(robust_scale) && robust_scale >= 0.0,
            "ConversionOptions: robust_scale must be >= 0, got ", robust_scale);
    require(max_iterations >= 1, "ConversionOptions: max_iterations must be >= 1, got ",
            max_iterations);
  }
};

/// One sample of the conversion.
struct ConversionSample {
  Eigen::Vector2d pixel;  ///< source pixel
  Eigen::Vector3d ray;    ///< its unit ray (source camera frame)
  double angle = 0;       ///< angle of the ray off the optical axis (rad)
  /// |target projection - pixel| (px) with the converted camera; NaN when it cannot project.
  double residual = std::numeric_limits<double>::quiet_NaN();
  bool projected = false;  ///< the converted camera projects the ray
};

/// Result of convertCamera.
template <class Camera>
struct ConversionResult {
  Camera camera;                 ///< the converted camera
  double rms = 0;                ///< RMS residual over the samples it projects (px)
  double max_residual = 0;       ///< largest residual over them (px)
  double max_angle = 0;          ///< largest angle off the axis among them (rad)
  double sampled_max_angle = 0;  ///< largest angle among all samples (rad)
  int samples_used = 0;          ///< samples the converted camera projects
  int samples_failed = 0;        ///< samples it cannot project (outside its domain)
  int pixels_skipped = 0;        ///< grid pixels the source cannot unproject or beyond max_angle
  std::vector<ConversionSample> samples;  ///< every sample, in grid order (rows, then columns)
  optim::LmSummary lm;                    ///< the solver's summary (on the scaled parameters)
};

/// @brief What convertCamera needs of a target model beyond the camera concept. Specialise it
/// for a new model (Model is the double-precision type):
///
///     static constexpr bool kDefined = true;
///     // parameters of the undistorted model with these focal lengths and principal point
///     static typename Model::VecN initial(double fx, double fy, double cx, double cy);
///     // false where the constructor would throw (a trial step there is rejected)
///     static bool isValid(const typename Model::VecN& params);
///     // the model with these parameters and, where it takes one, this domain limit (rad)
///     static Model make(const typename Model::VecN& params, double max_theta);
template <class Model>
struct ConversionTraits {
  static constexpr bool kDefined = false;
};

namespace detail {

inline bool positiveFocal(double fx, double fy) {
  return std::isfinite(fx) && std::isfinite(fy) && fx > 0 && fy > 0;
}

template <class VecN>
VecN undistorted(double fx, double fy, double cx, double cy) {
  VecN p = VecN::Zero();
  p[0] = fx;
  p[1] = fy;
  p[2] = cx;
  p[3] = cy;
  return p;
}

/// The part of ConversionTraits that the models whose parameters start with fx, fy, cx, cy and
/// the distortion coefficients share: start undistorted, valid with positive finite focal
/// lengths.
template <class M>
struct FocalConversionTraits {
  using Model = M;
  static constexpr bool kDefined = true;
  static typename Model::VecN initial(double fx, double fy, double cx, double cy) {
    return undistorted<typename Model::VecN>(fx, fy, cx, cy);
  }
  static bool isValid(const typename Model::VecN& p) {
    return p.allFinite() && positiveFocal(p[0], p[1]);
  }
};

}  // namespace detail

template <>
struct ConversionTraits<Pinhole<double>> : detail::FocalConversionTraits<Pinhole<double>> {
  static Model make(const Model::VecN& p, double) { return Model(p); }
};

template <>
struct ConversionTraits<Equidistant<double>> : detail::FocalConversionTraits<Equidistant<double>> {
  /// max_theta below pi (the model's open limit).
  static Model make(const Model::VecN& p, double max_theta) {
    return Model(p, std::min(max_theta, 3.14159265358979323846 * (1 - 1e-9)));
  }
};

template <>
struct ConversionTraits<KannalaBrandt4<double>>
    : detail::FocalConversionTraits<KannalaBrandt4<double>> {
  static Model make(const Model::VecN& p, double max_theta) {
    return Model(p, std::min(max_theta, Model::kDefaultMaxTheta));
  }
};

template <>
struct ConversionTraits<DoubleSphere<double>> {
  using Model = DoubleSphere<double>;
  static constexpr bool kDefined = true;
  /// xi = 0, alpha = 0.5: stereographic (a pinhole, alpha = 0, fails beyond 90 degrees).
  static Model::VecN initial(double fx, double fy, double cx, double cy) {
    Model::VecN p = detail::undistorted<Model::VecN>(fx, fy, cx, cy);
    p[5] = 0.5;
    return p;
  }
  static bool isValid(const Model::VecN& p) {
    return p.allFinite() && detail::positiveFocal(p[0], p[1]) && p[4] > -1 && p[5] >= 0 &&
           p[5] <= 1;
  }
  static Model make(const Model::VecN& p, double) { return Model(p); }
};

namespace detail {

/// The least-squares problem of convertCamera (the concept of optim::levenbergMarquardt) over
/// scaled parameters: params = scale .* x.
template <class Model>
class ConversionProblem {
 public:
  using Traits = ConversionTraits<Model>;
  using VecN = typename Model::VecN;
  using Mat2N = typename Model::Mat2N;

  ConversionProblem(const std::vector<ConversionSample>& samples, const VecN& scale,
                    double max_theta, double penalty)
      : samples_(samples), scale_(scale), max_theta_(max_theta), penalty_(penalty) {}

  int numParameters() const { return Model::N; }
  int numResiduals() const { return 2 * int(samples_.size()); }

  VecN params(const Eigen::VectorXd& x) const {
    VecN p;
    for (int k = 0; k < Model::N; ++k) p[k] = scale_[k] * x[k];
    return p;
  }
  Model model(const Eigen::VectorXd& x) const { return Traits::make(params(x), max_theta_); }
  bool valid(const Eigen::VectorXd& x) const { return Traits::isValid(params(x)); }

  bool evaluate(const Eigen::VectorXd& x, Eigen::VectorXd& r, Eigen::MatrixXd* J) const {
    if (!valid(x)) return false;
    const Model cam = model(x);
    r.resize(numResiduals());
    if (J) J->resize(numResiduals(), Model::N);
    typename Model::Vec2 uv;
    Mat2N Jk;
    for (std::size_t i = 0; i < samples_.size(); ++i) {
      const Eigen::Index row = 2 * Eigen::Index(i);
      const auto& s = samples_[i];
      bool ok;
      if (J) {
        ok = cam.project(s.ray, uv, nullptr, &Jk);
      } else {
        ok = cam.project(s.ray, uv);
      }
      if (ok) {
        r.template segment<2>(row) = uv - s.pixel;
        if (J) {
          for (int k = 0; k < Model::N; ++k) {
            (*J)(row, k) = Jk(0, k) * scale_[k];
            (*J)(row + 1, k) = Jk(1, k) * scale_[k];
          }
        }
      } else {
        r(row) = penalty_;
        r(row + 1) = 0;
        if (J) J->template middleRows<2>(row).setZero();
      }
    }
    return true;
  }

 private:
  const std::vector<ConversionSample>& samples_;
  VecN scale_;
  double max_theta_;
  double penalty_;
};

}  // namespace detail

/// @brief Converts `src` to the model `To` by least squares over the field of view of an image
/// of `image_size` (see the file comment for what is minimised, the sampling and the start).
/// @tparam To   target camera model (any scalar; fitted in double) with a ConversionTraits
///              specialisation: Pinhole, Equidistant, KannalaBrandt4, DoubleSphere
/// @tparam From source camera model (any model of the camera concept)
/// @throws InvalidArgument for an empty image, bad options, a source that cannot project its
///         optical axis, or fewer valid samples than target parameters.
template <class To, class From>
ConversionResult<To> convertCamera(const From& src, Size image_size,
                                   const ConversionOptions& o = {}) {
  static_assert(checkCameraModel<To>());
  static_assert(checkCameraModel<From>());
  using Model = std::decay_t<decltype(std::declval<const To&>().template cast<double>())>;
  using Traits = ConversionTraits<Model>;
  static_assert(Traits::kDefined,
                "convertCamera: the target model needs a specialisation of "
                "f6d::calib::ConversionTraits (initial, isValid, make)");
  using VecN = typename Model::VecN;
  o.validate();
  require(image_size.width > 0 && image_size.height > 0, "convertCamera: the image is empty (",
          image_size.width, "x", image_size.height, ")");
  const auto source = src.template cast<double>();

  // Start from the source's optical axis: principal point and local focal lengths.
  Eigen::Vector2d pp;
  Eigen::Matrix<double, 2, 3> J_axis;
  require(source.project(Eigen::Vector3d(0, 0, 1), pp, &J_axis),
          "convertCamera: the source camera cannot project its optical axis");
  const double f0x = J_axis(0, 0), f0y = J_axis(1, 1);
  require(detail::positiveFocal(f0x, f0y) && pp.allFinite(),
          "convertCamera: the source's focal lengths at the optical axis are not positive (", f0x,
          ", ", f0y, ")");

  ConversionResult<To> res;
  const auto axis = [](int n, double spacing) {
    const int count = n == 1 ? 1 : int(std::ceil((n - 1) / spacing)) + 1;
    std::vector<double> v(std::size_t(count), 0.0);
    for (int i = 0; i < count; ++i)
      v[std::size_t(i)] = count == 1 ? 0.0 : double(n - 1) * i / (count - 1);
    return v;
  };
  const std::vector<double> xs = axis(image_size.width, o.spacing);
  const std::vector<double> ys = axis(image_size.height, o.spacing);
  for (double y : ys) {
    for (double x : xs) {
      ConversionSample s;
      s.pixel = Eigen::Vector2d(x, y);
      if (!source.unproject(s.pixel, s.ray) || !s.ray.allFinite()) {
        ++res.pixels_skipped;
        continue;
      }
      s.angle = std::atan2(std::hypot(s.ray.x(), s.ray.y()), s.ray.z());
      if (!(s.angle <= o.max_angle)) {
        ++res.pixels_skipped;
        continue;
      }
      res.sampled_max_angle = std::max(res.sampled_max_angle, s.angle);
      res.samples.push_back(s);
    }
  }
  require(!res.samples.empty(), "convertCamera: no valid sample (no pixel of the ",
          image_size.width, "x", image_size.height,
          " image unprojects through the source within max_angle ", o.max_angle, " rad)");
  require(int(res.samples.size()) >= Model::N, "convertCamera: ", res.samples.size(),
          " valid samples cannot determine the ", Model::N, " parameters of ", Model::kName,
          "; lower spacing or raise max_angle");

  const double max_theta =
      std::min(res.sampled_max_angle + o.domain_margin, 3.14159265358979323846);
  const VecN p0 = Traits::initial(f0x, f0y, pp.x(), pp.y());
  require(Traits::isValid(p0), "convertCamera: invalid initial parameters for ", Model::kName);

  // Scale: parameters in units of the inverse norm of their initial Jacobian column.
  VecN scale = VecN::Ones();
  {
    const detail::ConversionProblem<Model> unit(res.samples, VecN::Ones(), max_theta,
                                                o.failure_penalty);
    Eigen::VectorXd r, x(Model::N);
    for (int k = 0; k < Model::N; ++k) x[k] = p0[k];
    Eigen::MatrixXd J;
    unit.evaluate(x, r, &J);
    for (int k = 0; k < Model::N; ++k) {
      const double c = J.col(k).norm();
      if (c > 0 && std::isfinite(c)) scale[k] = 1.0 / c;
    }
  }
  const detail::ConversionProblem<Model> problem(res.samples, scale, max_theta, o.failure_penalty);
  Eigen::VectorXd x(Model::N);
  for (int k = 0; k < Model::N; ++k) x[k] = p0[k] / scale[k];
  optim::LmOptions lo;
  lo.block_size = 2;
  lo.max_iterations = o.max_iterations;
  lo.covariance = false;
  lo.eps_gradient = 0;
  if (o.robust_scale > 0) {
    optim::HuberLoss loss;
    loss.delta = o.robust_scale;
    res.lm = optim::levenbergMarquardt(problem, x, lo, loss);
  } else {
    res.lm = optim::levenbergMarquardt(problem, x, lo);
  }

  const Model cam = problem.model(x);
  double sum2 = 0;
  for (auto& s : res.samples) {
    Eigen::Vector2d uv;
    s.projected = cam.project(s.ray, uv);
    if (!s.projected) {
      s.residual = std::numeric_limits<double>::quiet_NaN();
      ++res.samples_failed;
      continue;
    }
    s.residual = (uv - s.pixel).norm();
    sum2 += s.residual * s.residual;
    res.max_residual = std::max(res.max_residual, s.residual);
    res.max_angle = std::max(res.max_angle, s.angle);
    ++res.samples_used;
  }
  res.rms = res.samples_used > 0 ? std::sqrt(sum2 / res.samples_used)
                                 : std::numeric_limits<double>::quiet_NaN();
  res.camera = cam.template cast<typename To::Scalar>();
  return res;
}

}  // namespace f6d::calib
