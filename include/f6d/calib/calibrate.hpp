#pragma once
/// @file
/// @brief Chessboard calibration of a mono camera or a stereo rig for any camera model of
/// f6d/camera/: intrinsics, relative pose left -> right, one board pose per view, by a
/// Levenberg-Marquardt whose per-view pose blocks are eliminated by the Schur complement; with
/// robust losses, the covariance of the intrinsics and the relative pose, outlier views,
/// projection-uncertainty maps, cross-validation and coverage.
///
/// Model. A board of rows x cols inner corners, square s, corner k = (k % cols * s,
/// k / cols * s, 0) in the board frame (OpenCV convention: x along a row, the board plane z = 0).
/// View v has the board pose T_left_board(v) = (R_v, t_v) (p_left = R_v X + t_v). The left
/// camera sees uv = P_left(p_left), the right camera uv = P_right(p_right) with
/// p_right = T_left_right^-1 p_left = R_lr^T (p_left - t_lr) (StereoRig's convention: the
/// translation of T_left_right is the right camera's centre in the left frame). The residual of
/// a corner is the 2-vector r = L^-1 (P(p) - uv_observed), L L^T the corner's covariance
/// (identity, i.e. pixels, when none is given); the cost is F = 1/2 sum rho(|r|^2) over the
/// corners (rho: squared, Huber or Cauchy, f6d/optim/levenberg_marquardt.hpp).
///
/// Parameters. x = [left intrinsics (N) | right intrinsics (N) | relative pose (6) | per view
/// pose (6 each)], the "global" block being the first N (mono) or 2N + 6 (stereo) values.
/// Rotations are rotation vectors; LM steps update them on the manifold: the relative rotation
/// R_lr <- R_lr exp(dw) (so its tangent is in the right camera's frame), the board rotations
/// R_v <- exp(dw) R_v; translations additively (t_lr is the baseline vector in the left frame).
/// Every Jacobian is analytic (the models' d_uv_d_p and d_uv_d_params; poses through skew
/// matrices).
///
/// Algorithm. Madsen-Nielsen-Tingleff damped LM (as f6d/optim/): the normal equations
/// (A + mu I) h = -g with A = J^T W J split into the global block U, the 6x6 pose blocks V_v and
/// their coupling W_v; the poses are eliminated, S = U + mu I - sum_v W_v (V_v + mu I)^-1 W_v^T,
/// S h_c = -g_c + sum_v W_v (V_v + mu I)^-1 g_v, then h_v = -(V_v + mu I)^-1 (g_v + W_v^T h_c).
/// Cost per iteration: O(corners (2N + 6)^2 + views (2N + 6)^2 6 + (2N + 6)^3). The covariance
/// of the global block at the solution is s^2 S_0^-1 (S_0 the undamped Schur complement, s^2 =
/// 2 F / (m - n) the residual variance, m residuals, n parameters), the standard deviations the
/// roots of its diagonal.
///
/// Initial values (CalibrationOptions::init). kNominal (the paper's default): principal point
/// at the image centre, distortion zero (for the double sphere model xi = 0, alpha = 0.5, the
/// stereographic lens), focal length nominal_focal_px (nominalFocalPx() from the lens and the
/// pixel pitch), relative pose identity rotation and baseline (nominal_baseline, 0, 0).
/// kFromBoards: the focal length by a 1-D scan (when nominal_focal_px is 0) and the relative
/// pose as the median over the views of T_left_board T_right_board^-1. In both, each board pose
/// comes from the rays of its corners (unprojected with the initial model): a DLT homography
/// from the cross-product constraints ray x (H X) = 0, valid for rays beyond 90 degrees, then a
/// few Gauss-Newton steps on the reprojection error with the intrinsics fixed. A view takes its
/// pose from the camera that sees more of its corners (the right one through the initial
/// relative pose); the median uses the views with >= 8 corners in both cameras.
///
/// Reported RMS: sqrt(sum |r|^2 / corners) in pixels, OpenCV's convention (per corner, not per
/// coordinate), so 2D noise of sigma per axis gives sqrt(2) sigma sqrt(1 - n / m).
///
/// Errors: InvalidArgument for no views, fewer than 2 views, unequal left and right view
/// counts, a corner index out of range or repeated in a view, a non-finite pixel or
/// covariance, a covariance that is not positive definite, a view with fewer than 4 corners in
/// both cameras, fewer residuals than parameters, bad options. NumericalError when the initial
/// values cannot project a corner (a point outside the model's domain).
///
/// Threading: every function is sequential and reentrant (no shared state). Memory: the
/// solver allocates its workspaces once per call and reuses them over the iterations.

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <limits>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <Eigen/SVD>

#include "f6d/camera/concept.hpp"
#include "f6d/camera/stereo_rig.hpp"
#include "f6d/core/error.hpp"
#include "f6d/image/image.hpp"
#include "f6d/optim/levenberg_marquardt.hpp"

namespace f6d::calib {

// ---------------------------------------------------------------------------------------------
// Observations
// ---------------------------------------------------------------------------------------------

/// A planar calibration board: rows x cols inner corners of square `square` (m).
struct Board {
  int rows = 0;
  int cols = 0;
  double square = 0.0;
  std::vector<Eigen::Vector3d> points;  ///< corner k at (k % cols, k / cols, 0) * square

  Board() = default;
  /// @param rows, cols inner corners (>= 2 each); @param square side of a square (m, > 0).
  Board(int rows_, int cols_, double square_) : rows(rows_), cols(cols_), square(square_) {
    require(rows_ >= 2 && cols_ >= 2, "calib::Board: needs >= 2 x 2 inner corners, got ", rows_,
            "x", cols_);
    require(std::isfinite(square_) && square_ > 0, "calib::Board: square must be positive, got ",
            square_);
    points.reserve(std::size_t(rows_ * cols_));
    for (int k = 0; k < rows_ * cols_; ++k)
      points.emplace_back((k % cols_) * square_, (k / cols_) * square_, 0.0);
  }
  /// A board with arbitrary planar points (z = 0), e.g. OpenCV's float-rounded grids.
  static Board fromPoints(int rows_, int cols_, std::vector<Eigen::Vector3d> pts) {
    require(rows_ * cols_ == int(pts.size()), "calib::Board::fromPoints: ", pts.size(),
            " points for ", rows_, "x", cols_, " corners");
    Board b;
    b.rows = rows_;
    b.cols = cols_;
    b.square = pts.size() > 1 ? (pts[1] - pts[0]).norm() : 0.0;
    for (const auto& p : pts)
      require(p.allFinite() && p.z() == 0.0,
              "calib::Board::fromPoints: points must be finite "
              "with z = 0");
    b.points = std::move(pts);
    return b;
  }
  int cornerCount() const { return int(points.size()); }
};

/// One observed corner of one view in one camera.
struct Corner {
  int index = 0;         ///< into Board::points
  Eigen::Vector2d uv{};  ///< pixel (OpenCV convention: centre of the top-left pixel is (0, 0))
  /// Optional 2x2 covariance of uv (px^2); residuals are whitened by it. Absent: identity.
  std::optional<Eigen::Matrix2d> covariance;
};

/// The corners one camera saw in one view (any subset of the board, any order).
using CornerList = std::vector<Corner>;

/// Camera focal length in pixels from the lens focal length (mm) and the pixel pitch (um).
inline double nominalFocalPx(double focal_mm, double pixel_pitch_um) {
  require(focal_mm > 0 && pixel_pitch_um > 0 && std::isfinite(focal_mm) &&
              std::isfinite(pixel_pitch_um),
          "calib::nominalFocalPx: focal length and pixel pitch must be positive, got ", focal_mm,
          " mm, ", pixel_pitch_um, " um");
  return focal_mm * 1000.0 / pixel_pitch_um;
}

// ---------------------------------------------------------------------------------------------
// Options and results
// ---------------------------------------------------------------------------------------------

enum class InitMethod {
  kNominal,     ///< nominal focal length and baseline (the paper's default)
  kFromBoards,  ///< focal length by a scan, relative pose by the median over the views
};
enum class Loss { kSquared, kHuber, kCauchy };

struct CalibrationOptions {
  Size image_size;  ///< imager size (both cameras), required
  InitMethod init = InitMethod::kNominal;
  double nominal_focal_px = 0.0;  ///< > 0: initial fx = fy; 0: scanned (required by kNominal)
  /// Nominal baseline (m, right camera at +x); 0: from the boards (median) in either method.
  double nominal_baseline = 0.0;
  Loss loss = Loss::kSquared;
  double loss_scale = 1.0;  ///< Huber delta / Cauchy c, in whitened units (px without covariances)
  int max_iterations = 100;
  double tau = 1e-3;            ///< initial damping relative to max A_ii
  double eps_gradient = 1e-10;  ///< stop at |g|_inf <= this
  double eps_step = 1e-12;      ///< stop at |h| <= this (|x| + this)
  double eps_cost = 1e-15;      ///< stop when an accepted step lowers F by less than this F
  bool covariance = true;       ///< compute the covariance of the global block
  /// A view is an outlier when its RMS exceeds median + outlier_k * 1.4826 MAD of the views'
  /// RMS and outlier_min_ratio * median.
  double outlier_k = 5.0;
  double outlier_min_ratio = 1.5;
  bool drop_outliers = false;  ///< drop the flagged views and solve again (once)

  void validate() const {
    require(image_size.width > 0 && image_size.height > 0,
            "calib::CalibrationOptions: image_size must be positive, got ", image_size.width, "x",
            image_size.height);
    require(std::isfinite(nominal_focal_px) && nominal_focal_px >= 0,
            "calib::CalibrationOptions: nominal_focal_px must be >= 0, got ", nominal_focal_px);
    require(init != InitMethod::kNominal || nominal_focal_px > 0,
            "calib::CalibrationOptions: InitMethod::kNominal needs nominal_focal_px > 0 (see "
            "nominalFocalPx())");
    require(std::isfinite(nominal_baseline),
            "calib::CalibrationOptions: nominal_baseline must "
            "be finite");
    require(std::isfinite(loss_scale) && loss_scale > 0,
            "calib::CalibrationOptions: loss_scale must be positive, got ", loss_scale);
    require(max_iterations >= 1, "calib::CalibrationOptions: max_iterations must be >= 1");
    require(std::isfinite(tau) && tau > 0, "calib::CalibrationOptions: tau must be positive");
    require(eps_gradient >= 0 && eps_step >= 0 && eps_cost >= 0,
            "calib::CalibrationOptions: tolerances must be >= 0");
    require(std::isfinite(outlier_k) && outlier_k > 0 && std::isfinite(outlier_min_ratio),
            "calib::CalibrationOptions: outlier_k must be positive");
  }
};

/// The residual of one corner at the solution (pixels, predicted - observed, not whitened).
struct PointResidual {
  int view = 0;    ///< index into the caller's view list
  int camera = 0;  ///< 0 left, 1 right
  int corner = 0;  ///< board corner index
  Eigen::Vector2d residual{};
};

/// The result of calibrateMono / calibrateStereo.
template <class Model>
struct Calibration {
  static constexpr int N = Model::N;
  int num_cameras = 1;
  Model left;
  Model right;                                                     ///< stereo only
  Eigen::Isometry3d T_left_right = Eigen::Isometry3d::Identity();  ///< stereo only
  Size image_size;
  /// Board pose in the left camera per view (identity for dropped views).
  std::vector<Eigen::Isometry3d> T_left_board;
  std::vector<char> used;  ///< per view: 1 when it took part in the final solution

  /// The global block: values, names ("left.fx", ..., "T_left_right.rx", ... "tz": rotation in
  /// the right camera's frame (rad), translation in the left frame (m)), standard deviations.
  Eigen::VectorXd values;
  std::vector<std::string> names;
  Eigen::VectorXd sd;          ///< NaN when the covariance is not available
  Eigen::MatrixXd covariance;  ///< s^2 S_0^-1 (empty when not computed or singular)

  /// sqrt(sum |residual|^2 / number of corners) (px, OpenCV's convention: per corner, not per
  /// coordinate; 2D noise of sigma per axis gives sqrt(2) sigma sqrt(1 - n / m)), used views.
  double rms = 0;
  std::array<double, 2> camera_rms{0, 0};
  std::array<std::vector<double>, 2> view_rms;  ///< per view and camera (NaN: no corner/dropped)
  std::vector<double> view_rms_both;            ///< per view, both cameras together
  std::vector<PointResidual> residuals;
  std::vector<int> outlier_views;  ///< flagged at the first solution (before any drop)
  std::vector<int> dropped_views;

  int iterations = 0;  ///< LM steps over all solves
  optim::LmStop stop = optim::LmStop::kMaxIterations;
  bool converged = false;
  double initial_cost = 0, final_cost = 0, residual_variance = 0;
  int num_residuals = 0, num_parameters = 0;

  /// The covariance of camera c's intrinsics (N x N; empty if none).
  Eigen::MatrixXd intrinsicsCovariance(int camera) const {
    if (covariance.size() == 0) return {};
    return covariance.block(camera * N, camera * N, N, N);
  }
  /// The rig (stereo only).
  StereoRig<Model> rig() const {
    require(num_cameras == 2, "calib::Calibration::rig: a mono calibration has no rig");
    return StereoRig<Model>(left, right, image_size, T_left_right);
  }
};

// ---------------------------------------------------------------------------------------------
// The problem
// ---------------------------------------------------------------------------------------------

namespace detail {

inline Eigen::Matrix3d skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d m;
  m << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return m;
}
inline Eigen::Matrix3d expSo3(const Eigen::Vector3d& w) {
  const double a = w.norm();
  if (a < 1e-300) return Eigen::Matrix3d::Identity();
  return Eigen::AngleAxisd(a, w / a).toRotationMatrix();
}
inline Eigen::Vector3d logSo3(const Eigen::Matrix3d& R) {
  const Eigen::AngleAxisd aa(R);
  return aa.angle() * aa.axis();
}

/// Parameters of `model` with fx = fy = f, the principal point at the image centre and no
/// distortion (the double sphere model: xi = 0, alpha = 0.5).
template <class Model>
typename Model::VecN neutralParams(const Model& proto, double f, Size size) {
  typename Model::VecN p = proto.params();
  p.setZero();
  p[0] = p[1] = f;
  p[2] = 0.5 * (size.width - 1);
  p[3] = 0.5 * (size.height - 1);
  if constexpr (Model::N == 6) {
    if (std::string_view(Model::kName) == "ds") p[5] = 0.5;
  }
  return p;
}

/// A whitened observation: board point, observation and L^-1.
struct Obs {
  int corner;
  Eigen::Vector2d uv;
  Eigen::Matrix2d sqrt_info;
  bool whitened;
};

}  // namespace detail

/// @brief The calibration least-squares problem (see the file comment), over the views it was
/// given. Offers the f6d/optim/ problem concept (numParameters, numResiduals, dense evaluate,
/// plus) for a dense oracle, and the per-corner visitor the Schur solver uses.
template <class Model>
class CalibrationProblem {
 public:
  static constexpr int N = Model::N;
  static constexpr int kMaxLocal = N + 6;
  using Mat2L = Eigen::Matrix<double, 2, kMaxLocal>;
  using Mat26 = Eigen::Matrix<double, 2, 6>;

  /// @param views views[c][v]: corners of camera c (0 left, 1 right) in view v; `ids` the
  /// caller's view index of each view (for reporting). Inputs must be validated already.
  CalibrationProblem(const Board& board, std::vector<std::vector<detail::Obs>> left,
                     std::vector<std::vector<detail::Obs>> right, const Model& proto_left,
                     const Model& proto_right, int num_cameras)
      : board_(&board),
        num_cameras_(num_cameras),
        proto_{proto_left, proto_right},
        obs_{std::move(left), std::move(right)} {
    num_obs_ = 0;
    for (int c = 0; c < num_cameras_; ++c)
      for (const auto& v : obs_[c]) num_obs_ += int(v.size());
  }

  int numCameras() const { return num_cameras_; }
  int numViews() const { return int(obs_[0].size()); }
  int numGlobal() const { return num_cameras_ == 2 ? 2 * N + 6 : N; }
  int numParameters() const { return numGlobal() + 6 * numViews(); }
  int numResiduals() const { return 2 * num_obs_; }
  const std::vector<detail::Obs>& observations(int camera, int view) const {
    return obs_[camera][std::size_t(view)];
  }

  /// Offset and size of camera c's columns inside the global block (right: intrinsics then the
  /// relative pose).
  int localOffset(int camera) const { return camera * N; }
  int localSize(int camera) const { return camera == 0 ? N : N + 6; }

  /// Models at x (false: parameters outside a model's valid range).
  bool models(const Eigen::VectorXd& x, Model& l, Model& r) const {
    try {
      l = proto_[0];
      l.setParams(x.template head<N>());
      if (num_cameras_ == 2) {
        r = proto_[1];
        r.setParams(x.template segment<N>(N));
      }
    } catch (const Error&) {
      return false;
    }
    return true;
  }

  /// Calls f(view, camera, obs_index, r, Jc, Jv) for every corner: r the whitened 2-residual;
  /// with jacobians, Jc (2 x localSize(camera)) and Jv (2 x 6: rotation, translation of the
  /// view's pose). Returns false when a parameter or a point is outside a model's domain.
  template <class F>
  bool visit(const Eigen::VectorXd& x, bool jacobians, F&& f) const {
    Model cam[2];
    if (!models(x, cam[0], cam[1])) return false;
    Eigen::Matrix3d R_lr = Eigen::Matrix3d::Identity();
    Eigen::Vector3d t_lr = Eigen::Vector3d::Zero();
    if (num_cameras_ == 2) {
      R_lr = detail::expSo3(x.template segment<3>(2 * N));
      t_lr = x.template segment<3>(2 * N + 3);
    }
    const Eigen::Matrix3d Rt = R_lr.transpose();
    const int G = numGlobal();
    typename Model::Mat23 Jp;
    typename Model::Mat2N Jk;
    typename Model::Vec2 uv;
    Mat2L Jc;
    Mat26 Jv;
    Eigen::Vector2d r;
    for (int v = 0; v < numViews(); ++v) {
      const Eigen::Matrix3d R = detail::expSo3(x.template segment<3>(G + 6 * v));
      const Eigen::Vector3d t = x.template segment<3>(G + 6 * v + 3);
      for (int c = 0; c < num_cameras_; ++c) {
        const auto& list = obs_[c][std::size_t(v)];
        for (std::size_t i = 0; i < list.size(); ++i) {
          const detail::Obs& o = list[i];
          const Eigen::Vector3d RX = R * board_->points[std::size_t(o.corner)];
          const Eigen::Vector3d pl = RX + t;
          const Eigen::Vector3d p = c == 0 ? pl : Eigen::Vector3d(Rt * (pl - t_lr));
          bool ok;
          if (jacobians)
            ok = cam[c].project(p, uv, &Jp, &Jk);
          else
            ok = cam[c].project(p, uv);
          if (!ok) return false;
          r = uv - o.uv;
          if (o.whitened) r = o.sqrt_info * r;
          if (jacobians) {
            Eigen::Matrix<double, 2, 3> Jpl;  // d uv / d p_left
            Jc.template leftCols<N>() = Jk;
            if (c == 0) {
              Jpl = Jp;
            } else {
              Jpl.noalias() = Jp * Rt;
              Jc.template block<2, 3>(0, N).noalias() = Jp * detail::skew(p);
              Jc.template block<2, 3>(0, N + 3).noalias() = -Jpl;
            }
            Jv.template leftCols<3>().noalias() = -Jpl * detail::skew(RX);
            Jv.template rightCols<3>() = Jpl;
            if (o.whitened) {
              Jc = o.sqrt_info * Jc;
              Jv = o.sqrt_info * Jv;
            }
          }
          f(v, c, int(i), r, Jc, Jv);
        }
      }
    }
    return true;
  }

  /// The f6d/optim/ problem concept: dense residuals and Jacobian (for tests and oracles).
  bool evaluate(const Eigen::VectorXd& x, Eigen::VectorXd& r, Eigen::MatrixXd* J) const {
    if (J) J->setZero();
    const int G = numGlobal();
    Eigen::Index row = 0;
    return visit(
        x, J != nullptr,
        [&](int v, int c, int, const Eigen::Vector2d& ri, const Mat2L& Jc, const Mat26& Jv) {
          r.template segment<2>(row) = ri;
          if (J) {
            J->block(row, localOffset(c), 2, localSize(c)) = Jc.leftCols(localSize(c));
            J->template block<2, 6>(row, G + 6 * v) = Jv;
          }
          row += 2;
        });
  }

  /// x (+) dx on the manifold (see the file comment).
  void plus(const Eigen::VectorXd& x, const Eigen::VectorXd& dx, Eigen::VectorXd& out) const {
    out = x + dx;
    const int G = numGlobal();
    if (num_cameras_ == 2)
      out.template segment<3>(2 * N) =
          detail::logSo3(detail::expSo3(x.template segment<3>(2 * N)) *
                         detail::expSo3(dx.template segment<3>(2 * N)));
    for (int v = 0; v < numViews(); ++v)
      out.template segment<3>(G + 6 * v) =
          detail::logSo3(detail::expSo3(dx.template segment<3>(G + 6 * v)) *
                         detail::expSo3(x.template segment<3>(G + 6 * v)));
  }

 private:
  const Board* board_;
  int num_cameras_;
  Model proto_[2];
  std::vector<std::vector<detail::Obs>> obs_[2];
  int num_obs_ = 0;
};

// ---------------------------------------------------------------------------------------------
// The Schur-complement Levenberg-Marquardt
// ---------------------------------------------------------------------------------------------

/// Result of schurLevenbergMarquardt.
struct SchurSummary {
  int iterations = 0;
  int accepted = 0;
  double initial_cost = 0;
  double final_cost = 0;
  double residual_variance = std::numeric_limits<double>::quiet_NaN();
  optim::LmStop stop = optim::LmStop::kMaxIterations;
  bool converged() const noexcept { return stop != optim::LmStop::kMaxIterations; }
  /// s^2-free inverse of the undamped Schur complement S_0 (global block; empty if singular).
  Eigen::MatrixXd global_inverse;
};

/// Options of schurLevenbergMarquardt (the LM part of CalibrationOptions).
struct SchurOptions {
  int max_iterations = 100;
  double tau = 1e-3, eps_gradient = 1e-10, eps_step = 1e-12, eps_cost = 1e-15;
  bool covariance = true;
};

/// @brief Minimises the problem's cost from x (updated in place) with the poses eliminated by
/// the Schur complement; same damping and stopping rules as optim::levenbergMarquardt.
/// Throws InvalidArgument when x cannot be evaluated.
template <class Model, class LossT = optim::SquaredLoss>
SchurSummary schurLevenbergMarquardt(const CalibrationProblem<Model>& P, Eigen::VectorXd& x,
                                     const SchurOptions& o = {}, const LossT& loss = {}) {
  using Mat6 = Eigen::Matrix<double, 6, 6>;
  using Vec6 = Eigen::Matrix<double, 6, 1>;
  using Mat2L = typename CalibrationProblem<Model>::Mat2L;
  using Mat26 = typename CalibrationProblem<Model>::Mat26;
  const int G = P.numGlobal(), V = P.numViews(), n = P.numParameters();
  require(x.size() == n, "calib::schurLevenbergMarquardt: x has ", x.size(),
          " values, the "
          "problem ",
          n);
  require(P.numResiduals() >= n, "calib::schurLevenbergMarquardt: ", P.numResiduals(),
          " residuals cannot determine ", n, " parameters");
  // Workspaces (allocated once).
  Eigen::MatrixXd U(G, G), S(G, G);
  const std::size_t nv = static_cast<std::size_t>(V);
  std::vector<Mat6, Eigen::aligned_allocator<Mat6>> Vb(nv), Vinv(nv);
  std::vector<Eigen::Matrix<double, Eigen::Dynamic, 6>> Wb(nv), WVinv(nv);
  for (int v = 0; v < V; ++v) {
    Wb[std::size_t(v)].resize(G, 6);
    WVinv[std::size_t(v)].resize(G, 6);
  }
  Eigen::VectorXd g(n), h(n), x_new(n), rhs(G);
  Eigen::LDLT<Eigen::MatrixXd> ldlt(G);

  const auto linearise = [&](const Eigen::VectorXd& xx, double& F) {
    U.setZero();
    g.setZero();
    for (int v = 0; v < V; ++v) {
      Vb[std::size_t(v)].setZero();
      Wb[std::size_t(v)].setZero();
    }
    F = 0;
    return P.visit(
               xx, true,
               [&](int v, int c, int, const Eigen::Vector2d& r, const Mat2L& Jc, const Mat26& Jv) {
                 const double s = r.squaredNorm();
                 F += loss.rho(s);
                 const double w = loss.weight(s);
                 const int off = P.localOffset(c), L = P.localSize(c);
                 const auto Jl = Jc.leftCols(L);
                 U.block(off, off, L, L).noalias() += w * Jl.transpose() * Jl;
                 Wb[std::size_t(v)].middleRows(off, L).noalias() += w * Jl.transpose() * Jv;
                 Vb[std::size_t(v)].noalias() += w * Jv.transpose() * Jv;
                 g.segment(off, L).noalias() += w * Jl.transpose() * r;
                 g.template segment<6>(G + 6 * v).noalias() += w * Jv.transpose() * r;
               }) &&
           std::isfinite(F);
  };
  const auto cost = [&](const Eigen::VectorXd& xx, double& F) {
    F = 0;
    return P.visit(xx, false,
                   [&](int, int, int, const Eigen::Vector2d& r, const Mat2L&, const Mat26&) {
                     F += loss.rho(r.squaredNorm());
                   }) &&
           std::isfinite(F);
  };
  // Solves (A + mu I) h = -g through the Schur complement; false if not positive definite.
  const auto solve = [&](double mu) {
    S = U;
    S.diagonal().array() += mu;
    rhs = -g.head(G);
    for (int v = 0; v < V; ++v) {
      Mat6 Vd = Vb[std::size_t(v)];
      Vd.diagonal().array() += mu;
      const Eigen::LDLT<Mat6> l6(Vd);
      if (l6.info() != Eigen::Success || !l6.isPositive()) return false;
      Vinv[std::size_t(v)] = l6.solve(Mat6::Identity());
      WVinv[std::size_t(v)].noalias() = Wb[std::size_t(v)] * Vinv[std::size_t(v)];
      S.noalias() -= WVinv[std::size_t(v)] * Wb[std::size_t(v)].transpose();
      rhs.noalias() += WVinv[std::size_t(v)] * g.template segment<6>(G + 6 * v);
    }
    ldlt.compute(S);
    if (ldlt.info() != Eigen::Success || !ldlt.isPositive()) return false;
    h.head(G) = ldlt.solve(rhs);
    for (int v = 0; v < V; ++v) {
      const Vec6 gv = g.template segment<6>(G + 6 * v) + Wb[std::size_t(v)].transpose() * h.head(G);
      h.template segment<6>(G + 6 * v).noalias() = -(Vinv[std::size_t(v)] * gv);
    }
    return h.allFinite();
  };

  SchurSummary s;
  double F = 0;
  require(linearise(x, F),
          "calib::schurLevenbergMarquardt: the initial parameters cannot be "
          "evaluated (a corner outside a model's domain or invalid intrinsics)");
  F *= 0.5;
  s.initial_cost = F;
  double amax = U.diagonal().maxCoeff();
  for (int v = 0; v < V; ++v) amax = std::max(amax, Vb[std::size_t(v)].diagonal().maxCoeff());
  double mu = o.tau * amax;
  if (!(mu > 0)) mu = o.tau;
  double nu = 2.0;
  s.stop = optim::LmStop::kMaxIterations;
  if (g.lpNorm<Eigen::Infinity>() <= o.eps_gradient) s.stop = optim::LmStop::kGradient;
  while (s.stop == optim::LmStop::kMaxIterations && s.iterations < o.max_iterations) {
    ++s.iterations;
    bool ok = solve(mu);
    if (ok && h.norm() <= o.eps_step * (x.norm() + o.eps_step)) {
      s.stop = optim::LmStop::kStep;
      break;
    }
    double f_new = std::numeric_limits<double>::infinity();
    if (ok) {
      P.plus(x, h, x_new);
      ok = x_new.allFinite() && cost(x_new, f_new);
      f_new *= 0.5;
    }
    const double predicted = ok ? 0.5 * h.dot(mu * h - g) : 0.0;
    const double q = ok && predicted > 0 ? (F - f_new) / predicted : -1.0;
    if (q > 0) {
      const double decrease = F - f_new;
      x.swap(x_new);
      require<NumericalError>(linearise(x, F),
                              "calib::schurLevenbergMarquardt: the problem "
                              "evaluated x once but not with its Jacobian");
      F *= 0.5;
      ++s.accepted;
      const double t = 2.0 * q - 1.0;
      mu *= std::max(1.0 / 3.0, 1.0 - t * t * t);
      nu = 2.0;
      if (g.lpNorm<Eigen::Infinity>() <= o.eps_gradient)
        s.stop = optim::LmStop::kGradient;
      else if (decrease <= o.eps_cost * F)
        s.stop = optim::LmStop::kCost;
    } else {
      mu *= nu;
      nu *= 2.0;
      if (!(mu < 1e100)) s.stop = optim::LmStop::kDampingLimit;
    }
  }
  s.final_cost = F;
  const int m = P.numResiduals();
  if (m > n) s.residual_variance = 2.0 * F / double(m - n);
  if (o.covariance && solve(0.0)) {
    // Jacobi-scaled (unit diagonal) so that the rank test does not depend on the units.
    const Eigen::VectorXd d = S.diagonal().cwiseMax(1e-300).cwiseSqrt().cwiseInverse();
    const Eigen::MatrixXd Sn = d.asDiagonal() * S * d.asDiagonal();
    ldlt.compute(Sn);
    if (ldlt.info() == Eigen::Success && ldlt.isPositive() &&
        (ldlt.vectorD().array() > 1e-13).all())
      s.global_inverse =
          d.asDiagonal() * ldlt.solve(Eigen::MatrixXd::Identity(G, G)) * d.asDiagonal();
  }
  return s;
}

// ---------------------------------------------------------------------------------------------
// Initial values
// ---------------------------------------------------------------------------------------------

namespace detail {

/// Board pose from the rays of the corners (DLT on ray x (H X) = 0); nullopt if < 4 rays.
template <class Model>
std::optional<Eigen::Isometry3d> poseFromRays(const Model& cam, const Board& board,
                                              const std::vector<Obs>& obs) {
  std::vector<std::pair<Eigen::Vector2d, Eigen::Vector3d>> pr;  // board xy, ray
  pr.reserve(obs.size());
  Eigen::Vector2d c = Eigen::Vector2d::Zero();
  for (const Obs& o : obs) {
    typename Model::Vec3 ray;
    if (!cam.unproject(o.uv, ray)) continue;
    const Eigen::Vector3d& X = board.points[std::size_t(o.corner)];
    pr.emplace_back(X.head<2>(), ray.normalized());
    c += X.head<2>();
  }
  if (pr.size() < 4) return std::nullopt;
  c /= double(pr.size());
  double sc = 0;
  for (const auto& q : pr) sc += (q.first - c).squaredNorm();
  sc = std::sqrt(sc / double(pr.size()) / 2.0);
  if (!(sc > 0)) return std::nullopt;
  Eigen::Matrix<double, 9, 9> AtA = Eigen::Matrix<double, 9, 9>::Zero();
  Eigen::Matrix<double, 3, 9> A;
  for (const auto& q : pr) {
    const Eigen::Vector3d X((q.first.x() - c.x()) / sc, (q.first.y() - c.y()) / sc, 1.0);
    const Eigen::Vector3d& d = q.second;
    // rows of d x (H X) with h = rows of H stacked.
    A.setZero();
    A.block<1, 3>(0, 3) = -d.z() * X.transpose();
    A.block<1, 3>(0, 6) = d.y() * X.transpose();
    A.block<1, 3>(1, 0) = d.z() * X.transpose();
    A.block<1, 3>(1, 6) = -d.x() * X.transpose();
    A.block<1, 3>(2, 0) = -d.y() * X.transpose();
    A.block<1, 3>(2, 3) = d.x() * X.transpose();
    AtA.noalias() += A.transpose() * A;
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 9, 9>> es(AtA);
  const Eigen::Matrix<double, 9, 1> hv = es.eigenvectors().col(0);
  Eigen::Matrix3d Hn;
  Hn << hv(0), hv(1), hv(2), hv(3), hv(4), hv(5), hv(6), hv(7), hv(8);
  Eigen::Matrix3d Nm;
  Nm << 1 / sc, 0, -c.x() / sc, 0, 1 / sc, -c.y() / sc, 0, 0, 1;
  const Eigen::Matrix3d H = Hn * Nm;
  double side = 0;
  for (const auto& q : pr) side += q.second.dot(H * Eigen::Vector3d(q.first.x(), q.first.y(), 1));
  double lam = 2.0 / (H.col(0).norm() + H.col(1).norm());
  if (side < 0) lam = -lam;
  Eigen::Matrix3d R;
  R.col(0) = lam * H.col(0);
  R.col(1) = lam * H.col(1);
  R.col(2) = R.col(0).cross(R.col(1));
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(R, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d Ro = svd.matrixU() * svd.matrixV().transpose();
  if (Ro.determinant() < 0) {
    Eigen::Matrix3d U = svd.matrixU();
    U.col(2) = -U.col(2);
    Ro = U * svd.matrixV().transpose();
  }
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Ro;
  T.translation() = lam * H.col(2);
  if (!T.matrix().allFinite()) return std::nullopt;
  return T;
}

/// A few Gauss-Newton (lightly damped) steps on the pose alone; returns the RMS (px, not
/// whitened) at the result, or infinity when a corner cannot be projected.
template <class Model>
double refinePose(const Model& cam, const Board& board, const std::vector<Obs>& obs,
                  Eigen::Isometry3d& T, int iterations) {
  const auto rmsAt = [&](const Eigen::Isometry3d& Tq) {
    double s = 0;
    typename Model::Vec2 uv;
    for (const Obs& o : obs) {
      if (!cam.project(Tq * board.points[std::size_t(o.corner)], uv))
        return std::numeric_limits<double>::infinity();
      s += (uv - o.uv).squaredNorm();
    }
    return std::sqrt(s / double(std::max<std::size_t>(1, obs.size())));
  };
  double cur = rmsAt(T);
  double lambda = 1e-3;
  for (int it = 0; it < iterations && std::isfinite(cur); ++it) {
    Eigen::Matrix<double, 6, 6> A = Eigen::Matrix<double, 6, 6>::Zero();
    Eigen::Matrix<double, 6, 1> b = Eigen::Matrix<double, 6, 1>::Zero();
    typename Model::Vec2 uv;
    typename Model::Mat23 Jp;
    Eigen::Matrix<double, 2, 6> J;
    for (const Obs& o : obs) {
      const Eigen::Vector3d RX = T.linear() * board.points[std::size_t(o.corner)];
      if (!cam.project(RX + T.translation(), uv, &Jp))
        return std::numeric_limits<double>::infinity();
      J.leftCols<3>() = -Jp * skew(RX);
      J.rightCols<3>() = Jp;
      A.noalias() += J.transpose() * J;
      b.noalias() += J.transpose() * (uv - o.uv);
    }
    for (int tries = 0; tries < 8; ++tries) {
      Eigen::Matrix<double, 6, 6> Ad = A;
      Ad.diagonal() *= 1.0 + lambda;
      const Eigen::Matrix<double, 6, 1> d = -Ad.ldlt().solve(b);
      Eigen::Isometry3d Tn = T;
      Tn.linear() = expSo3(d.head<3>()) * T.linear();
      Tn.translation() += d.tail<3>();
      const double nr = d.allFinite() ? rmsAt(Tn) : std::numeric_limits<double>::infinity();
      if (nr < cur) {
        T = Tn;
        cur = nr;
        lambda = std::max(1e-6, lambda / 10);
        break;
      }
      lambda *= 10;
    }
  }
  return cur;
}

/// Initial focal length of camera c by a 1-D scan: the median over the views of the RMS
/// reprojection error of the ray-homography poses, over a geometric grid then refined.
template <class Model>
double scanFocal(const Model& proto, const Board& board, const std::vector<std::vector<Obs>>& views,
                 Size size) {
  const auto score = [&](double f) {
    Model cam = proto;
    try {
      cam.setParams(neutralParams(proto, f, size));
    } catch (const Error&) {
      return std::numeric_limits<double>::infinity();
    }
    std::vector<double> e;
    for (const auto& v : views) {
      auto T = poseFromRays(cam, board, v);
      if (!T) continue;
      const double r = refinePose(cam, board, v, *T, 2);
      e.push_back(r);
    }
    if (e.size() < std::max<std::size_t>(1, views.size() / 2))
      return std::numeric_limits<double>::infinity();
    std::nth_element(e.begin(), e.begin() + std::ptrdiff_t(e.size() / 2), e.end());
    return e[e.size() / 2];
  };
  const double dim = std::max(size.width, size.height);
  double best_f = dim / 3.14159265358979323846, best = score(best_f);
  const double lo = 0.05 * dim, ratio = 1.08;
  for (double f = lo; f <= 3.0 * dim; f *= ratio) {
    const double e = score(f);
    if (e < best) {
      best = e;
      best_f = f;
    }
  }
  double step = ratio;  // refine by a shrinking bracket
  for (int it = 0; it < 12; ++it) {
    step = std::sqrt(step);
    for (const double f : {best_f / step, best_f * step}) {
      const double e = score(f);
      if (e < best) {
        best = e;
        best_f = f;
      }
    }
  }
  return best_f;
}

inline double median(std::vector<double> v) {
  if (v.empty()) return std::numeric_limits<double>::quiet_NaN();
  const std::size_t k = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + std::ptrdiff_t(k), v.end());
  double m = v[k];
  if (v.size() % 2 == 0)
    m = 0.5 * (m + *std::max_element(v.begin(), v.begin() + std::ptrdiff_t(k)));
  return m;
}

/// Median of poses: translation per component, rotation as the normalised component-wise
/// median of sign-aligned quaternions.
inline Eigen::Isometry3d medianPose(const std::vector<Eigen::Isometry3d>& T) {
  std::vector<double> c[7];
  const Eigen::Quaterniond q0(T.front().linear());
  for (const auto& t : T) {
    Eigen::Quaterniond q(t.linear());
    if (q.dot(q0) < 0) q.coeffs() = -q.coeffs();
    for (int k = 0; k < 4; ++k) c[k].push_back(q.coeffs()(k));
    for (int k = 0; k < 3; ++k) c[4 + k].push_back(t.translation()(k));
  }
  Eigen::Quaterniond q;
  for (int k = 0; k < 4; ++k) q.coeffs()(k) = median(c[k]);
  q.normalize();
  Eigen::Isometry3d out = Eigen::Isometry3d::Identity();
  out.linear() = q.toRotationMatrix();
  for (int k = 0; k < 3; ++k) out.translation()(k) = median(c[4 + k]);
  return out;
}

/// Validates and converts the caller's corner lists.
inline std::vector<std::vector<Obs>> convertViews(const Board& board,
                                                  const std::vector<CornerList>& views,
                                                  const char* camera) {
  std::vector<std::vector<Obs>> out(views.size());
  std::vector<char> seen(std::size_t(board.cornerCount()));
  for (std::size_t v = 0; v < views.size(); ++v) {
    std::fill(seen.begin(), seen.end(), 0);
    for (const Corner& c : views[v]) {
      require(c.index >= 0 && c.index < board.cornerCount(), "calib: ", camera, " view ", v,
              ": corner index ", c.index, " out of range [0, ", board.cornerCount(), ")");
      require(!seen[std::size_t(c.index)], "calib: ", camera, " view ", v, ": corner ", c.index,
              " observed twice");
      seen[std::size_t(c.index)] = 1;
      require(c.uv.allFinite(), "calib: ", camera, " view ", v, ": corner ", c.index,
              " has a non-finite pixel (", c.uv.x(), ", ", c.uv.y(), ")");
      Obs o{c.index, c.uv, Eigen::Matrix2d::Identity(), false};
      if (c.covariance) {
        const Eigen::Matrix2d& C = *c.covariance;
        require(C.allFinite() && std::abs(C(0, 1) - C(1, 0)) <= 1e-12 * C.norm(), "calib: ", camera,
                " view ", v, ": corner ", c.index,
                " has a non-finite or asymmetric "
                "covariance");
        const Eigen::LLT<Eigen::Matrix2d> llt(C);
        require(llt.info() == Eigen::Success && C(0, 0) > 0 && C.determinant() > 0,
                "calib: ", camera, " view ", v, ": corner ", c.index,
                " has a covariance that is not positive definite");
        o.sqrt_info = Eigen::Matrix2d(llt.matrixL()).inverse();
        o.whitened = true;
      }
      out[v].push_back(o);
    }
  }
  return out;
}

}  // namespace detail

// ---------------------------------------------------------------------------------------------
// Calibration
// ---------------------------------------------------------------------------------------------

namespace detail {

template <class Model>
Calibration<Model> calibrateImpl(const Board& board, const std::vector<CornerList>& left,
                                 const std::vector<CornerList>* right,
                                 const CalibrationOptions& opt, const Model& proto) {
  static_assert(checkCameraModel<Model>());
  constexpr int N = Model::N;
  opt.validate();
  require(board.cornerCount() >= 4, "calib: the board has ", board.cornerCount(),
          " corners (>= 4 needed)");
  const int ncam = right ? 2 : 1;
  require(!left.empty(), "calib: no views");
  if (right)
    require(right->size() == left.size(), "calib: ", left.size(), " left views but ", right->size(),
            " right views");
  require(left.size() >= 2, "calib: ", left.size(), " view; at least 2 board views are needed");
  std::vector<std::vector<Obs>> obs[2];
  obs[0] = convertViews(board, left, "left");
  if (right) obs[1] = convertViews(board, *right, "right");
  const int V = int(left.size());
  {
    int corners = 0;
    for (int c = 0; c < ncam; ++c)
      for (const auto& v : obs[c]) corners += int(v.size());
    const int params = N * ncam + (ncam == 2 ? 6 : 0) + 6 * V;
    require(2 * corners >= params + 1, "calib: ", corners, " corners give ", 2 * corners,
            " residuals, too few for ", params, " parameters (", N, " intrinsics per camera",
            ncam == 2 ? ", 6 relative pose" : "", ", 6 per view)");
    for (int v = 0; v < V; ++v) {
      const bool l4 = obs[0][std::size_t(v)].size() >= 4;
      const bool r4 = ncam == 2 && obs[1][std::size_t(v)].size() >= 4;
      require(l4 || r4, "calib: view ", v, " has fewer than 4 corners in ",
              ncam == 2 ? "both cameras" : "the camera", " (", obs[0][std::size_t(v)].size(),
              ncam == 2 ? " left, " : "",
              ncam == 2 ? std::to_string(obs[1][std::size_t(v)].size()) + " right" : "", ")");
    }
  }

  // Initial intrinsics.
  Model cam[2] = {proto, proto};
  for (int c = 0; c < ncam; ++c) {
    const double f = opt.nominal_focal_px > 0 ? opt.nominal_focal_px
                                              : scanFocal(proto, board, obs[c], opt.image_size);
    cam[c].setParams(neutralParams(proto, f, opt.image_size));
  }
  // Initial poses per camera.
  std::vector<std::optional<Eigen::Isometry3d>> pose[2];
  for (int c = 0; c < ncam; ++c) {
    pose[c].resize(std::size_t(V));
    for (int v = 0; v < V; ++v) {
      auto T = poseFromRays(cam[c], board, obs[c][std::size_t(v)]);
      if (T && std::isfinite(refinePose(cam[c], board, obs[c][std::size_t(v)], *T, 10)))
        pose[c][std::size_t(v)] = T;
    }
  }
  Eigen::Isometry3d T_lr = Eigen::Isometry3d::Identity();
  if (ncam == 2) {
    if (opt.init == InitMethod::kNominal && opt.nominal_baseline != 0) {
      T_lr.translation() = Eigen::Vector3d(opt.nominal_baseline, 0, 0);
    } else {
      std::vector<Eigen::Isometry3d> rel;
      for (int v = 0; v < V; ++v)
        if (pose[0][std::size_t(v)] && pose[1][std::size_t(v)] &&
            std::min(obs[0][std::size_t(v)].size(), obs[1][std::size_t(v)].size()) >=
                std::size_t(std::min(8, board.cornerCount())))
          rel.push_back(*pose[0][std::size_t(v)] * pose[1][std::size_t(v)]->inverse());
      require<NumericalError>(!rel.empty(),
                              "calib: no view has a pose in both cameras (8 "
                              "corners or more each); give nominal_baseline");
      T_lr = medianPose(rel);
    }
  }
  Eigen::VectorXd x(N * ncam + (ncam == 2 ? 6 : 0) + 6 * V);
  const int G = ncam == 2 ? 2 * N + 6 : N;
  x.head<N>() = cam[0].params();
  if (ncam == 2) {
    x.segment<N>(N) = cam[1].params();
    x.segment<3>(2 * N) = logSo3(T_lr.linear());
    x.segment<3>(2 * N + 3) = T_lr.translation();
  }
  for (int v = 0; v < V; ++v) {
    Eigen::Isometry3d T;
    // From the camera that sees more of the board (a few corners in a row make a poor pose).
    const auto& pl = pose[0][std::size_t(v)];
    const bool use_right = ncam == 2 && pose[1][std::size_t(v)] &&
                           (!pl || obs[1][std::size_t(v)].size() > obs[0][std::size_t(v)].size());
    if (use_right)
      T = T_lr * *pose[1][std::size_t(v)];
    else if (pl)
      T = *pl;
    else
      throw NumericalError(
          f6d::detail::concat("calib: view ", v,
                              ": no initial board pose from the rays of "
                              "its corners (do they unproject with the initial model?)"));
    x.segment<3>(G + 6 * v) = logSo3(T.linear());
    x.segment<3>(G + 6 * v + 3) = T.translation();
  }

  Calibration<Model> out;
  out.num_cameras = ncam;
  out.image_size = opt.image_size;
  out.used.assign(std::size_t(V), 1);
  SchurOptions so;
  so.max_iterations = opt.max_iterations;
  so.tau = opt.tau;
  so.eps_gradient = opt.eps_gradient;
  so.eps_step = opt.eps_step;
  so.eps_cost = opt.eps_cost;
  so.covariance = opt.covariance;

  std::vector<Eigen::Isometry3d> poses(std::size_t(V), Eigen::Isometry3d::Identity());
  Eigen::VectorXd global = x.head(G);
  for (int v = 0; v < V; ++v) {
    poses[std::size_t(v)].linear() = expSo3(x.segment<3>(G + 6 * v));
    poses[std::size_t(v)].translation() = x.segment<3>(G + 6 * v + 3);
  }
  bool first = true;
  for (int round = 0; round < 2; ++round) {
    std::vector<int> ids;
    std::vector<std::vector<Obs>> ol, orr;
    for (int v = 0; v < V; ++v) {
      if (!out.used[std::size_t(v)]) continue;
      ids.push_back(v);
      ol.push_back(obs[0][std::size_t(v)]);
      if (ncam == 2) orr.push_back(obs[1][std::size_t(v)]);
    }
    const CalibrationProblem<Model> P(board, ol, orr, cam[0], cam[1], ncam);
    require(P.numResiduals() > P.numParameters(), "calib: ", P.numResiduals(),
            " residuals are too few for ", P.numParameters(), " parameters");
    Eigen::VectorXd xs(P.numParameters());
    xs.head(G) = global;
    for (std::size_t k = 0; k < ids.size(); ++k) {
      xs.segment<3>(G + 6 * Eigen::Index(k)) = logSo3(poses[std::size_t(ids[k])].linear());
      xs.segment<3>(G + 6 * Eigen::Index(k) + 3) = poses[std::size_t(ids[k])].translation();
    }
    SchurSummary s;
    try {
      switch (opt.loss) {
        case Loss::kSquared:
          s = schurLevenbergMarquardt(P, xs, so, optim::SquaredLoss{});
          break;
        case Loss::kHuber:
          s = schurLevenbergMarquardt(P, xs, so, optim::HuberLoss{opt.loss_scale});
          break;
        case Loss::kCauchy:
          s = schurLevenbergMarquardt(P, xs, so, optim::CauchyLoss{opt.loss_scale});
          break;
      }
    } catch (const InvalidArgument& e) {
      throw NumericalError(e.what());
    }
    // Store the solution.
    global = xs.head(G);
    for (std::size_t k = 0; k < ids.size(); ++k) {
      poses[std::size_t(ids[k])].linear() = expSo3(xs.segment<3>(G + 6 * Eigen::Index(k)));
      poses[std::size_t(ids[k])].translation() = xs.segment<3>(G + 6 * Eigen::Index(k) + 3);
    }
    out.iterations += s.iterations;
    out.stop = s.stop;
    out.converged = s.converged();
    if (first) out.initial_cost = s.initial_cost;
    out.final_cost = s.final_cost;
    out.residual_variance = s.residual_variance;
    out.num_residuals = P.numResiduals();
    out.num_parameters = P.numParameters();
    out.values = global;
    out.covariance.resize(0, 0);
    out.sd = Eigen::VectorXd::Constant(G, std::numeric_limits<double>::quiet_NaN());
    if (s.global_inverse.size() > 0) {
      out.covariance = s.residual_variance * s.global_inverse;
      out.sd = out.covariance.diagonal().cwiseMax(0.0).cwiseSqrt();
    }
    P.models(xs, out.left, out.right);
    if (ncam == 2) {
      out.T_left_right = Eigen::Isometry3d::Identity();
      out.T_left_right.linear() = expSo3(global.segment<3>(2 * N));
      out.T_left_right.translation() = global.segment<3>(2 * N + 3);
    } else {
      out.right = out.left;
    }
    // Residuals (pixels, not whitened).
    out.residuals.clear();
    for (int c = 0; c < 2; ++c) out.view_rms[c].assign(std::size_t(V), std::nan(""));
    out.view_rms_both.assign(std::size_t(V), std::nan(""));
    std::vector<double> ss[2], cnt[2];
    for (int c = 0; c < 2; ++c) {
      ss[c].assign(std::size_t(V), 0.0);
      cnt[c].assign(std::size_t(V), 0.0);
    }
    const Model* cams[2] = {&out.left, &out.right};
    for (std::size_t k = 0; k < ids.size(); ++k) {
      const int v = ids[k];
      for (int c = 0; c < ncam; ++c) {
        for (const Obs& o : obs[c][std::size_t(v)]) {
          Eigen::Vector3d p = poses[std::size_t(v)] * board.points[std::size_t(o.corner)];
          if (c == 1) p = out.T_left_right.inverse() * p;
          typename Model::Vec2 uv;
          cams[c]->project(p, uv);
          const Eigen::Vector2d r = uv - o.uv;
          out.residuals.push_back({v, c, o.corner, r});
          ss[c][std::size_t(v)] += r.squaredNorm();
          cnt[c][std::size_t(v)] += 1;
        }
      }
    }
    double tot = 0, n_tot = 0;
    for (int c = 0; c < ncam; ++c) {
      double cs = 0, cn = 0;
      for (int v = 0; v < V; ++v) {
        if (cnt[c][std::size_t(v)] > 0)
          out.view_rms[c][std::size_t(v)] =
              std::sqrt(ss[c][std::size_t(v)] / cnt[c][std::size_t(v)]);
        cs += ss[c][std::size_t(v)];
        cn += cnt[c][std::size_t(v)];
      }
      out.camera_rms[std::size_t(c)] = cn > 0 ? std::sqrt(cs / cn) : 0.0;
      tot += cs;
      n_tot += cn;
    }
    out.rms = std::sqrt(tot / std::max(1.0, n_tot));
    std::vector<double> vr;
    for (int v : ids) {
      const double s2 = ss[0][std::size_t(v)] + ss[1][std::size_t(v)];
      const double n2 = cnt[0][std::size_t(v)] + cnt[1][std::size_t(v)];
      out.view_rms_both[std::size_t(v)] = std::sqrt(s2 / std::max(1.0, n2));
      vr.push_back(out.view_rms_both[std::size_t(v)]);
    }
    if (first) {
      const double med = median(vr);
      std::vector<double> dev;
      for (double r : vr) dev.push_back(std::abs(r - med));
      const double mad = 1.4826 * median(dev);
      const double thr = std::max(med + opt.outlier_k * mad, opt.outlier_min_ratio * med);
      for (int v : ids)
        if (out.view_rms_both[std::size_t(v)] > thr) out.outlier_views.push_back(v);
    }
    first = false;
    if (!opt.drop_outliers || out.outlier_views.empty() || round == 1) break;
    require(V - int(out.outlier_views.size()) >= 2, "calib: dropping the ",
            out.outlier_views.size(), " outlier views leaves fewer than 2 views");
    for (int v : out.outlier_views) out.used[std::size_t(v)] = 0;
    out.dropped_views = out.outlier_views;
  }
  out.T_left_board.assign(std::size_t(V), Eigen::Isometry3d::Identity());
  for (int v = 0; v < V; ++v)
    if (out.used[std::size_t(v)]) out.T_left_board[std::size_t(v)] = poses[std::size_t(v)];
  out.names.clear();
  for (int c = 0; c < ncam; ++c)
    for (int k = 0; k < N; ++k)
      out.names.push_back(std::string(c == 0 ? "left." : "right.") +
                          Model::paramNames()[std::size_t(k)]);
  if (ncam == 2)
    for (const char* s : {"rx", "ry", "rz", "tx", "ty", "tz"})
      out.names.push_back(std::string("T_left_right.") + s);
  return out;
}

}  // namespace detail

/// @brief Calibrates one camera from board views (see the file comment).
/// @param views per view the observed corners; @param prototype supplies settings that are not
/// parameters (e.g. a model's domain limit); its parameters are not used.
template <class Model>
Calibration<Model> calibrateMono(const Board& board, const std::vector<CornerList>& views,
                                 const CalibrationOptions& options,
                                 const Model& prototype = Model()) {
  return detail::calibrateImpl<Model>(board, views, nullptr, options, prototype);
}

/// @brief Calibrates a stereo rig: both cameras' intrinsics, T_left_right and the board poses.
/// @param left, right per view the corners each camera observed (same view count; a camera
/// may see none or part of the board in a view).
template <class Model>
Calibration<Model> calibrateStereo(const Board& board, const std::vector<CornerList>& left,
                                   const std::vector<CornerList>& right,
                                   const CalibrationOptions& options,
                                   const Model& prototype = Model()) {
  return detail::calibrateImpl<Model>(board, left, &right, options, prototype);
}

// ---------------------------------------------------------------------------------------------
// Diagnostics: uncertainty map, cross-validation, coverage
// ---------------------------------------------------------------------------------------------

/// Pixel (cx, cy) of grid cell (i, j) of a grid with cells of `step` pixels: the cell centre.
inline Eigen::Vector2d gridPixel(int i, int j, int step) {
  return Eigen::Vector2d((i + 0.5) * step - 0.5, (j + 0.5) * step - 0.5);
}

/// @brief Projection uncertainty over a grid of cells of `step` pixels: for camera 0 (left),
/// the pixel's ray projected with the intrinsics covariance (any distance: the point is fixed
/// in the camera's own frame); for camera 1 (right, stereo), the point at `distance` (m; 0 =
/// infinity) along the right pixel's ray, fixed in the left frame, projected through the right
/// intrinsics and T_left_right with their covariance. Value: sqrt(trace) of the 2x2 pixel
/// covariance (px); NaN where the pixel does not unproject or no covariance exists.
template <class Model>
Image<float> projectionUncertainty(const Calibration<Model>& cal, int camera, int step,
                                   double distance = 0.0) {
  constexpr int N = Model::N;
  require(camera == 0 || (camera == 1 && cal.num_cameras == 2),
          "calib::projectionUncertainty: camera must be 0 or (stereo) 1, got ", camera);
  require(step >= 1, "calib::projectionUncertainty: step must be >= 1");
  require(std::isfinite(distance) && distance >= 0,
          "calib::projectionUncertainty: distance must be >= 0 (0: infinity)");
  const int gw = (cal.image_size.width + step - 1) / step,
            gh = (cal.image_size.height + step - 1) / step;
  Image<float> out(gw, gh, std::numeric_limits<float>::quiet_NaN());
  if (cal.covariance.size() == 0) return out;
  const Model& cam = camera == 0 ? cal.left : cal.right;
  const int L = camera == 0 ? N : N + 6;
  const Eigen::MatrixXd C = cal.covariance.block(camera * N, camera * N, L, L);
  const Eigen::Matrix3d Rt = cal.T_left_right.linear().transpose();
  Eigen::Matrix<double, 2, Eigen::Dynamic> J(2, L);
  for (int j = 0; j < gh; ++j)
    for (int i = 0; i < gw; ++i) {
      const Eigen::Vector2d px = gridPixel(i, j, step);
      typename Model::Vec3 ray;
      if (!cam.unproject(px, ray)) continue;
      typename Model::Vec2 uv;
      typename Model::Mat23 Jp;
      typename Model::Mat2N Jk;
      if (!cam.project(ray, uv, &Jp, &Jk)) continue;
      J.leftCols(N) = Jk;
      if (camera == 1) {
        // p_r = R^T (p_l - w t), p_l = R ray + w t fixed; w = 1 / distance.
        const double w = distance > 0 ? 1.0 / distance : 0.0;
        J.block(0, N, 2, 3) = Jp * detail::skew(ray);
        J.block(0, N + 3, 2, 3) = -w * Jp * Rt;
      }
      const Eigen::Matrix2d Cuv = J * C * J.transpose();
      out(i, j) = float(std::sqrt(std::max(0.0, Cuv.trace())));
    }
  return out;
}

/// Result of crossValidate: per camera, grids of the difference between the two halves'
/// projections of the same rays and of its predicted standard deviation (both sqrt-trace, px).
template <class Model>
struct CrossValidation {
  Calibration<Model> even, odd;
  std::array<Image<float>, 2> difference;  ///< |P_odd(ray) - P_even(ray)|, ray from even
  std::array<Image<float>, 2> predicted;   ///< sqrt(trace(J_e C_e J_e^T + J_o C_o J_o^T))
  std::array<double, 2> rms_difference{0, 0}, rms_predicted{0, 0};  ///< over valid cells
};

/// @brief Calibrates the even and the odd views separately (right empty: mono) and compares
/// them over a grid of `step`-pixel cells (see CrossValidation). Needs >= 4 views.
template <class Model>
CrossValidation<Model> crossValidate(const Board& board, const std::vector<CornerList>& left,
                                     const std::vector<CornerList>& right,
                                     const CalibrationOptions& options, int step,
                                     const Model& prototype = Model()) {
  require(left.size() >= 4, "calib::crossValidate: needs >= 4 views, got ", left.size());
  require(step >= 1, "calib::crossValidate: step must be >= 1");
  const bool stereo = !right.empty();
  std::vector<CornerList> half_l[2], half_r[2];
  for (std::size_t v = 0; v < left.size(); ++v) {
    half_l[v % 2].push_back(left[v]);
    if (stereo) {
      require(right.size() == left.size(), "calib::crossValidate: ", left.size(),
              " left views but ", right.size(), " right views");
      half_r[v % 2].push_back(right[v]);
    }
  }
  CrossValidation<Model> cv;
  cv.even = stereo ? calibrateStereo(board, half_l[0], half_r[0], options, prototype)
                   : calibrateMono(board, half_l[0], options, prototype);
  cv.odd = stereo ? calibrateStereo(board, half_l[1], half_r[1], options, prototype)
                  : calibrateMono(board, half_l[1], options, prototype);
  const int gw = (options.image_size.width + step - 1) / step,
            gh = (options.image_size.height + step - 1) / step;
  for (int c = 0; c < (stereo ? 2 : 1); ++c) {
    const Model& a = c == 0 ? cv.even.left : cv.even.right;
    const Model& b = c == 0 ? cv.odd.left : cv.odd.right;
    const Eigen::MatrixXd Ca = cv.even.intrinsicsCovariance(c), Cb = cv.odd.intrinsicsCovariance(c);
    cv.difference[std::size_t(c)] = Image<float>(gw, gh, std::numeric_limits<float>::quiet_NaN());
    cv.predicted[std::size_t(c)] = Image<float>(gw, gh, std::numeric_limits<float>::quiet_NaN());
    double sd = 0, sp = 0, n = 0;
    for (int j = 0; j < gh; ++j)
      for (int i = 0; i < gw; ++i) {
        typename Model::Vec3 ray;
        if (!a.unproject(gridPixel(i, j, step), ray)) continue;
        typename Model::Vec2 ua, ub;
        typename Model::Mat2N Ja, Jb;
        if (!a.project(ray, ua, nullptr, &Ja) || !b.project(ray, ub, nullptr, &Jb)) continue;
        const double d = (ub - ua).norm();
        cv.difference[std::size_t(c)](i, j) = float(d);
        sd += d * d;
        n += 1;
        if (Ca.size() > 0 && Cb.size() > 0) {
          const double p = (Ja * Ca * Ja.transpose() + Jb * Cb * Jb.transpose()).trace();
          cv.predicted[std::size_t(c)](i, j) = float(std::sqrt(std::max(0.0, p)));
          sp += p;
        }
      }
    cv.rms_difference[std::size_t(c)] = n > 0 ? std::sqrt(sd / n) : 0.0;
    cv.rms_predicted[std::size_t(c)] = n > 0 ? std::sqrt(sp / n) : 0.0;
  }
  return cv;
}

/// @brief Number of observed corners per cell of `step` x `step` pixels over the image.
inline Image<float> coverage(const std::vector<CornerList>& views, Size image_size, int step) {
  require(image_size.width > 0 && image_size.height > 0 && step >= 1,
          "calib::coverage: needs a positive image size and step >= 1");
  const int gw = (image_size.width + step - 1) / step, gh = (image_size.height + step - 1) / step;
  Image<float> out(gw, gh, 0.0f);
  for (const auto& v : views)
    for (const Corner& c : v) {
      if (!c.uv.allFinite()) continue;
      const int i = int(std::floor((c.uv.x() + 0.5) / step)),
                j = int(std::floor((c.uv.y() + 0.5) / step));
      if (i >= 0 && i < gw && j >= 0 && j < gh) out(i, j) += 1.0f;
    }
  return out;
}

}  // namespace f6d::calib
