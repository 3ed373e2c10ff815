#pragma once
/// @file
/// @brief Levenberg-Marquardt for nonlinear least squares, generic over the problem, with
/// robust losses and the covariance of the parameters at the solution.
///
/// Minimises F(x) = 1/2 sum_i rho(|r_i(x)|^2) over x in R^n, where the residual vector r (m
/// values) is split into blocks r_i of `LmOptions::block_size` values (2 for image points: the
/// loss sees a point's distance, not its coordinates) and rho is the loss (SquaredLoss: F is half
/// the sum of squares).
///
/// Damping after Madsen, Nielsen and Tingleff, "Methods for non-linear least squares problems"
/// (2004), Algorithm 3.16: with A = J^T W J and g = J^T W r (W: the loss's weights
/// rho'(|r_i|^2) per block, iteratively reweighted), the step h solves (A + mu I) h = -g;
/// mu starts at tau * max_i A_ii; the gain ratio q = (F(x) - F(x + h)) / (1/2 h^T (mu h - g))
/// accepts the step when positive, then mu *= max(1/3, 1 - (2q - 1)^3) and nu = 2, else
/// mu *= nu and nu *= 2. It stops when |g|_inf <= eps_gradient, when |h| <= eps_step (|x| +
/// eps_step), when an accepted step lowers F by less than eps_cost F, or after max_iterations.
///
/// The problem concept (checked by static_asserts that name the missing member):
///
///     int numParameters() const;            // n >= 1
///     int numResiduals() const;             // m >= n, a multiple of block_size
///     // r(x) (resized to m by the caller); with J != nullptr also dr/dx (m x n).
///     // false: x is outside the problem's domain (a trial step there is rejected).
///     bool evaluate(const Eigen::VectorXd& x, Eigen::VectorXd& r, Eigen::MatrixXd* J) const;
///     // optional: x (+) dx for parameters on a manifold (default x + dx)
///     void plus(const Eigen::VectorXd& x, const Eigen::VectorXd& dx, Eigen::VectorXd& out) const;
///
/// The loss concept: `double rho(double s) const` and `double weight(double s) const` (rho'(s))
/// of a block's squared norm s; SquaredLoss, HuberLoss, CauchyLoss here.
///
/// Covariance: at the solution Cov(x) = A^-1 (unit residual noise) and the residual variance
/// estimate s^2 = 2 F / (m - n) (LmSummary): for residuals whitened by their noise, A^-1 is the
/// covariance; otherwise s^2 A^-1.
///
/// Errors: InvalidArgument for bad options, sizes that do not fit, or an initial x whose
/// residuals cannot be evaluated or are not finite. Non-finite residuals at a trial point reject
/// that step. Threading: the solver itself is sequential; it calls the problem's evaluate() from
/// the calling thread. Memory: allocates its matrices once per call (offline use).

#include <algorithm>
#include <cmath>
#include <limits>
#include <type_traits>
#include <utility>

#include <Eigen/Cholesky>
#include <Eigen/Core>

#include "f6d/core/error.hpp"

namespace f6d::optim {

/// rho(s) = s.
struct SquaredLoss {
  double rho(double s) const noexcept { return s; }
  double weight(double) const noexcept { return 1.0; }
};

/// Huber: quadratic up to |r| = delta, linear beyond (rho(s) = 2 delta sqrt(s) - delta^2).
struct HuberLoss {
  double delta = 1.0;
  double rho(double s) const noexcept {
    return s <= delta * delta ? s : 2.0 * delta * std::sqrt(s) - delta * delta;
  }
  double weight(double s) const noexcept { return s <= delta * delta ? 1.0 : delta / std::sqrt(s); }
};

/// Cauchy: rho(s) = c^2 ln(1 + s / c^2).
struct CauchyLoss {
  double c = 1.0;
  double rho(double s) const noexcept { return c * c * std::log1p(s / (c * c)); }
  double weight(double s) const noexcept { return 1.0 / (1.0 + s / (c * c)); }
};

/// Options of levenbergMarquardt.
struct LmOptions {
  int max_iterations = 100;     ///< accepted or rejected steps, >= 1
  int block_size = 1;           ///< residuals per loss block, >= 1
  double tau = 1e-3;            ///< initial damping relative to max A_ii, > 0
  double eps_gradient = 1e-12;  ///< stop at |g|_inf <= this, >= 0
  double eps_step = 1e-12;      ///< stop at |h| <= this (|x| + this), >= 0
  double eps_cost = 1e-14;      ///< stop when an accepted step lowers F by less than this F
  bool covariance = true;       ///< compute LmSummary::covariance at the solution

  void validate() const {
    require(max_iterations >= 1, "LmOptions: max_iterations must be >= 1, got ", max_iterations);
    require(block_size >= 1, "LmOptions: block_size must be >= 1, got ", block_size);
    require(std::isfinite(tau) && tau > 0, "LmOptions: tau must be positive, got ", tau);
    require(std::isfinite(eps_gradient) && eps_gradient >= 0 && std::isfinite(eps_step) &&
                eps_step >= 0 && std::isfinite(eps_cost) && eps_cost >= 0,
            "LmOptions: the stopping tolerances must be finite and >= 0");
  }
};

/// Why the solver stopped.
enum class LmStop { kGradient, kStep, kCost, kMaxIterations, kDampingLimit };

/// Result of levenbergMarquardt.
struct LmSummary {
  int iterations = 0;       ///< steps tried (accepted and rejected)
  int accepted = 0;         ///< steps accepted
  double initial_cost = 0;  ///< F at the start
  double final_cost = 0;    ///< F at the solution
  double residual_variance = std::numeric_limits<double>::quiet_NaN();  ///< 2 F / (m - n)
  LmStop stop = LmStop::kMaxIterations;
  bool converged() const noexcept { return stop != LmStop::kMaxIterations; }
  /// A^-1 at the solution (n x n; empty when not asked for or when A is singular).
  Eigen::MatrixXd covariance;
};

namespace detail {

template <class P, class = void>
struct LmHasPlus : std::false_type {};
template <class P>
struct LmHasPlus<P, std::void_t<decltype(std::declval<const P&>().plus(
                        std::declval<const Eigen::VectorXd&>(),
                        std::declval<const Eigen::VectorXd&>(), std::declval<Eigen::VectorXd&>()))>>
    : std::true_type {};

template <class P, class = void>
struct LmHasEvaluate : std::false_type {};
template <class P>
struct LmHasEvaluate<P, std::void_t<decltype(std::declval<const P&>().evaluate(
                            std::declval<const Eigen::VectorXd&>(),
                            std::declval<Eigen::VectorXd&>(), std::declval<Eigen::MatrixXd*>()))>>
    : std::is_same<bool, decltype(std::declval<const P&>().evaluate(
                             std::declval<const Eigen::VectorXd&>(),
                             std::declval<Eigen::VectorXd&>(), std::declval<Eigen::MatrixXd*>()))> {
};

template <class P, class = void>
struct LmHasSizes : std::false_type {};
template <class P>
struct LmHasSizes<P, std::void_t<decltype(int(std::declval<const P&>().numParameters())),
                                 decltype(int(std::declval<const P&>().numResiduals()))>>
    : std::true_type {};

template <class L, class = void>
struct LmIsLoss : std::false_type {};
template <class L>
struct LmIsLoss<L, std::void_t<decltype(double(std::declval<const L&>().rho(0.0))),
                               decltype(double(std::declval<const L&>().weight(0.0)))>>
    : std::true_type {};

/// F(r) = 1/2 sum rho(|r_i|^2) and the block weights.
template <class Loss>
double lmCost(const Eigen::VectorXd& r, int bs, const Loss& loss, Eigen::VectorXd* w) {
  const Eigen::Index nb = r.size() / bs;
  double f = 0;
  for (Eigen::Index b = 0; b < nb; ++b) {
    const double s = r.segment(b * bs, bs).squaredNorm();
    f += loss.rho(s);
    if (w) (*w)(b) = loss.weight(s);
  }
  return 0.5 * f;
}

}  // namespace detail

/// @brief Minimises the problem's F from `x` (updated in place); see the file comment.
template <class Problem, class Loss = SquaredLoss>
LmSummary levenbergMarquardt(const Problem& problem, Eigen::VectorXd& x,
                             const LmOptions& options = {}, const Loss& loss = {}) {
  static_assert(detail::LmHasSizes<Problem>::value,
                "levenbergMarquardt: the problem needs `int numParameters() const` and "
                "`int numResiduals() const`");
  static_assert(detail::LmHasEvaluate<Problem>::value,
                "levenbergMarquardt: the problem needs `bool evaluate(const Eigen::VectorXd& x, "
                "Eigen::VectorXd& r, Eigen::MatrixXd* J) const`");
  static_assert(detail::LmIsLoss<Loss>::value,
                "levenbergMarquardt: the loss needs `double rho(double s) const` and "
                "`double weight(double s) const`");
  options.validate();
  const int n = problem.numParameters(), m = problem.numResiduals(), bs = options.block_size;
  require(n >= 1, "levenbergMarquardt: the problem has ", n, " parameters");
  require(m >= n, "levenbergMarquardt: ", m, " residuals cannot determine ", n, " parameters");
  require(m % bs == 0, "levenbergMarquardt: ", m, " residuals are not a whole number of blocks of ",
          bs);
  require(x.size() == n, "levenbergMarquardt: x has ", x.size(), " values, the problem ", n);
  require(x.allFinite(), "levenbergMarquardt: the initial x is not finite");

  const auto plus = [&](const Eigen::VectorXd& a, const Eigen::VectorXd& d, Eigen::VectorXd& out) {
    if constexpr (detail::LmHasPlus<Problem>::value)
      problem.plus(a, d, out);
    else
      out = a + d;
  };
  Eigen::VectorXd r(m), r_new(m), w(m / bs), x_new(n), g(n), h(n);
  Eigen::MatrixXd J(m, n), A(n, n), Aw(n, n);
  Eigen::MatrixXd WJ(m, n);
  const auto linearise = [&]() {
    // A = J^T W J, g = J^T W r with W the block weights.
    for (int b = 0; b < m / bs; ++b) WJ.middleRows(b * bs, bs) = w(b) * J.middleRows(b * bs, bs);
    A.noalias() = J.transpose() * WJ;
    g.noalias() = WJ.transpose() * r;
  };
  LmSummary s;
  require(problem.evaluate(x, r, &J) && r.size() == m && J.rows() == m && J.cols() == n,
          "levenbergMarquardt: the problem cannot evaluate its initial x (or returned ", r.size(),
          " residuals, a ", J.rows(), "x", J.cols(), " Jacobian)");
  require(r.allFinite() && J.allFinite(),
          "levenbergMarquardt: non-finite residuals or Jacobian at the initial x");
  double f = detail::lmCost(r, bs, loss, &w);
  s.initial_cost = f;
  linearise();
  double mu = options.tau * A.diagonal().maxCoeff();
  if (!(mu > 0)) mu = options.tau;
  double nu = 2.0;
  s.stop = LmStop::kMaxIterations;
  if (g.lpNorm<Eigen::Infinity>() <= options.eps_gradient) s.stop = LmStop::kGradient;
  Eigen::LDLT<Eigen::MatrixXd> ldlt(n);
  while (s.stop == LmStop::kMaxIterations && s.iterations < options.max_iterations) {
    ++s.iterations;
    Aw = A;
    Aw.diagonal().array() += mu;
    ldlt.compute(Aw);
    bool ok = ldlt.info() == Eigen::Success && ldlt.isPositive();
    if (ok) {
      h = ldlt.solve(-g);
      ok = h.allFinite();
    }
    if (ok && h.norm() <= options.eps_step * (x.norm() + options.eps_step)) {
      s.stop = LmStop::kStep;
      break;
    }
    double f_new = std::numeric_limits<double>::infinity();
    if (ok) {
      plus(x, h, x_new);
      ok = x_new.allFinite() && problem.evaluate(x_new, r_new, nullptr) && r_new.size() == m &&
           r_new.allFinite();
      if (ok) f_new = detail::lmCost(r_new, bs, loss, nullptr);
    }
    const double predicted = ok ? 0.5 * h.dot(mu * h - g) : 0.0;
    const double q = ok && predicted > 0 ? (f - f_new) / predicted : -1.0;
    if (q > 0) {
      const double decrease = f - f_new;
      x.swap(x_new);
      require(problem.evaluate(x, r, &J) && r.allFinite() && J.allFinite(),
              "levenbergMarquardt: the problem evaluated x once but not with its Jacobian");
      f = detail::lmCost(r, bs, loss, &w);
      linearise();
      ++s.accepted;
      const double t = 2.0 * q - 1.0;
      mu *= std::max(1.0 / 3.0, 1.0 - t * t * t);
      nu = 2.0;
      if (g.lpNorm<Eigen::Infinity>() <= options.eps_gradient)
        s.stop = LmStop::kGradient;
      else if (decrease <= options.eps_cost * f)
        s.stop = LmStop::kCost;
    } else {
      mu *= nu;
      nu *= 2.0;
      if (!(mu < 1e100)) s.stop = LmStop::kDampingLimit;
    }
  }
  s.final_cost = f;
  if (m > n) s.residual_variance = 2.0 * f / double(m - n);
  if (options.covariance) {
    ldlt.compute(A);
    if (ldlt.info() == Eigen::Success && ldlt.isPositive() &&
        (ldlt.vectorD().array() > 1e-12 * std::max(1.0, A.diagonal().maxCoeff())).all())
      s.covariance = ldlt.solve(Eigen::MatrixXd::Identity(n, n));
  }
  return s;
}

}  // namespace f6d::optim
