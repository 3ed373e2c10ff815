#pragma once
/// @file
/// @brief Chessboard detection in raw fisheye images: X-corner candidates, a grid grown from
/// local predictions (no undistortion, no straight lines assumed), indexing checked against the
/// squares' colours and the board's borders, partial boards indexed or rejected.
///
/// Board. `BoardSize{rows, cols}` counts inner corners; corner (i, j) (row i along the board's
/// y, column j along its x) has the linear index i * cols + j, the board frame of
/// f6d/calib/calibrate.hpp and OpenCV (origin at the first inner corner). The square diagonally
/// outside corner (0, 0) is black (OpenCV's and the renderer's boards); the squares alternate.
///
/// Algorithm.
///  1. Candidates: the Gaussian-smoothed image's Hessian; a saddle point (det H < 0) that is a
///     3 x 3 maximum of -det H above a threshold tied to `min_contrast`, moved to the saddle of
///     the smoothed surface by one Newton step. Each candidate is verified on circles of radius
///     2 to 7 px: exactly four dark / bright sectors, opposite sectors alike, contrast >=
///     `min_contrast`, the four transitions forming two lines through the centre (the edges).
///     The candidate keeps its edge directions, its dark and bright levels and which bisector
///     points into the dark sectors (adjacent corners of a board alternate).
///  2. Growth: from a seed whose four edge rays each meet a corner (along the edge, alternating
///     dark bisector), the grid grows cell by cell; the position of a new corner is predicted
///     from its assigned neighbours (quadratic extrapolation along a row or column, a
///     parallelogram across), so curvature of the fisheye image costs nothing, and the nearest
///     candidate within 0.4 of the local spacing whose edges point along the grid is taken.
///     The index frame keeps the board's handedness (the board is seen from its printed side).
///  3. Indexing: every placement of the grown grid in the board (four rotations, every offset)
///     is checked against the colours of the grown grid's squares (>= 90 % must match) and the
///     four sides of the grown grid (beyond a side: squares then the white margin = a border of
///     the board; squares that continue = not a border; out of the image or unclear = either).
///     A full board, or a partial one whose admissible placements differ only by a symmetry of
///     the board, is accepted; several placements that are not symmetric images of one another
///     reject the view (a wrong grid is never returned). Among symmetric placements the one
///     whose column axis points closest to the image's +x is returned; for stereo pairs
///     `alignStereoOrdering` picks the right view's placement that agrees with the left view.
///
/// Output positions are the Newton saddle points (a few tenths of a pixel); refine them with
/// f6d/calib/corner_refine.hpp. Pixel convention: the centre of the top-left pixel is (0, 0).
///
/// Errors: InvalidArgument for a board smaller than 3 x 3, bad parameters or an empty image.
/// Threading: a ChessboardDetector keeps its workspace (not shareable between threads); use
/// one per thread. Memory: the workspace is reused from call to call.

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "f6d/core/error.hpp"
#include "f6d/image/filter.hpp"
#include "f6d/image/image.hpp"

namespace f6d::calib {

/// Inner corners of a chessboard: `rows` along the board's y, `cols` along its x.
struct BoardSize {
  int rows = 6;
  int cols = 9;
  int count() const noexcept { return rows * cols; }
  friend bool operator==(const BoardSize& a, const BoardSize& b) {
    return a.rows == b.rows && a.cols == b.cols;
  }
};

/// Parameters of ChessboardDetector.
struct ChessboardParams {
  double sigma = 1.0;          ///< Gaussian smoothing before the Hessian (px)
  double min_contrast = 12.0;  ///< grey levels between a corner's dark and bright sectors
  double search = 0.4;         ///< search radius of a predicted corner / local spacing
  bool partial = true;         ///< return partial boards that can be indexed (else reject)
  int max_seeds = 200;         ///< seeds tried before giving up
};

/// What a detection found.
enum class BoardStatus {
  kNotFound,  ///< no grid that fits the board
  kPartial,   ///< part of the board; `found` says which corners
  kFull,      ///< every corner
};

/// One detection.
struct ChessboardDetection {
  BoardStatus status = BoardStatus::kNotFound;
  BoardSize board;
  std::vector<Eigen::Vector2d> corners;  ///< board.count() positions, index i * cols + j
  std::vector<std::uint8_t> found;       ///< 1 where corners[k] was found
  int found_count = 0;
  double spacing = 0.0;  ///< median distance of neighbouring corners (px)
  std::string reason;    ///< why nothing was returned (kNotFound)
  bool ok() const noexcept { return status != BoardStatus::kNotFound; }
};

/// @brief Board symmetry g (quarter turns about the board's centre; g is taken modulo 4) of
/// corner (i, j) of a `rows` x `cols` board: (x, y) receives the corner that (i, j) turns into.
/// g = 0 is the identity, g = 2 the half turn (any board), g = 1 and 3 the quarter turns
/// (square boards only: rows == cols); the turns 1 and 3 are inverse to each other.
inline void boardRotation(int g, int rows, int cols, int i, int j, int& x, int& y) {
  switch (g & 3) {
    case 0:
      x = i, y = j;
      break;
    case 1:
      x = j, y = rows - 1 - i;
      break;
    case 2:
      x = rows - 1 - i, y = cols - 1 - j;
      break;
    default:
      x = cols - 1 - j, y = i;
      break;
  }
}

/// A verified X-corner candidate.
struct CornerCandidate {
  Eigen::Vector2d uv;
  Eigen::Vector2d edge[2];   ///< unit directions of the two edges through the corner
  Eigen::Vector2d dark_dir;  ///< unit bisector pointing into a dark sector
  float dark = 0.0f, bright = 0.0f;
  float radius = 0.0f;    ///< largest verification radius that passed (px)
  float response = 0.0f;  ///< -det H
};

namespace detail {

inline double cross2(const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
  return a.x() * b.y() - a.y() * b.x();
}

/// Board rotation r (0..3, quarter turns) of corner (i, j) of a grid of n_rows x n_cols after
/// the turn (odd r swaps the extent).
inline void rotateIndex(int r, int i, int j, int& oi, int& oj) {
  switch (r & 3) {
    case 0:
      oi = i, oj = j;
      break;
    case 1:
      oi = j, oj = -i;
      break;
    case 2:
      oi = -i, oj = -j;
      break;
    default:
      oi = -j, oj = i;
      break;
  }
}

}  // namespace detail

class ChessboardDetector {
 public:
  explicit ChessboardDetector(BoardSize board, ChessboardParams params = {})
      : board_(board), p_(params) {
    require(board.rows >= 3 && board.cols >= 3,
            "ChessboardDetector: the board needs at least 3 x 3 inner corners, got ", board.rows,
            " x ", board.cols);
    require(p_.sigma >= 0.5 && p_.sigma <= 5.0,
            "ChessboardDetector: sigma must be in [0.5, 5], got ", p_.sigma);
    require(p_.min_contrast > 0.0 && p_.min_contrast < 255.0,
            "ChessboardDetector: min_contrast must be in (0, 255), got ", p_.min_contrast);
    require(p_.search > 0.05 && p_.search < 0.5,
            "ChessboardDetector: search must be in (0.05, 0.5)");
    require(p_.max_seeds >= 1, "ChessboardDetector: max_seeds must be >= 1");
  }

  const BoardSize& board() const noexcept { return board_; }
  /// The verified candidates of the last detect() call.
  const std::vector<CornerCandidate>& candidates() const noexcept { return cand_; }

  /// Finds the board in a grey image.
  ChessboardDetection detect(ImageView<const std::uint8_t> image) {
    require(!image.empty(), "ChessboardDetector::detect: empty image");
    findCandidates(image);
    ChessboardDetection best;
    best.board = board_;
    best.reason = cand_.size() < 9 ? "fewer than 9 corner candidates" : "no grid grew from a seed";
    // Seeds: strongest candidates first.
    order_.resize(cand_.size());
    for (std::size_t k = 0; k < cand_.size(); ++k) order_[k] = static_cast<int>(k);
    std::sort(order_.begin(), order_.end(),
              [&](int a, int b) { return cand_[a].response > cand_[b].response; });
    used_seed_.assign(cand_.size(), 0);
    int tries = 0;
    for (std::size_t s = 0; s < order_.size() && tries < p_.max_seeds; ++s) {
      const int seed = order_[s];
      if (used_seed_[seed]) continue;
      if (!grow(seed)) continue;
      ++tries;
      for (const auto& g : grid_)
        if (g.k >= 0) used_seed_[g.k] = 1;
      ChessboardDetection d;
      d.board = board_;
      std::string why;
      if (!index(d, why)) {
        if (best.status == BoardStatus::kNotFound) best.reason = why;
        continue;
      }
      if (d.found_count > best.found_count || best.status == BoardStatus::kNotFound) best = d;
      if (best.status == BoardStatus::kFull) break;
    }
    if (best.status == BoardStatus::kPartial && !p_.partial) {
      best.status = BoardStatus::kNotFound;
      best.reason = "only part of the board was seen";
    }
    if (best.status == BoardStatus::kNotFound) {
      best.corners.clear();
      best.found.clear();
      best.found_count = 0;
    }
    return best;
  }

 private:
  struct Cell {
    int k = -1;  // candidate index
  };
  static constexpr int kNumRadii = 4;
  static constexpr float kRadii[kNumRadii] = {2.0f, 3.5f, 5.0f, 7.0f};

  // --------------------------------------------------------------------------------------------
  // 1. candidates
  void findCandidates(ImageView<const std::uint8_t> image) {
    const int W = image.width(), H = image.height();
    cand_.clear();
    // Two scales: sigma for sharp images and small squares, 2 sigma for blurred ones.
    for (int sc = 0; sc < 2; ++sc) {
      const double sigma = sc == 0 ? p_.sigma : 2.0 * p_.sigma;
      Image<float>& sm = sc == 0 ? smooth_ : smooth2_;
      sm.resize(W, H);
      gaussianFilter(image, sm.view(), sigma);
      Image<float>& resp = sc == 0 ? resp_ : resp2_;
      resp.resize(W, H);
      resp.view().fill(0.0f);
      const ImageView<const float> s = sm.view();
      // Threshold on -det H: the square of the cross derivative at the centre of an ideal
      // corner of contrast min_contrast smoothed by sigma (about contrast / (2 pi s^2)).
      const double s2 = sigma * sigma + 0.25;
      const double ixy = p_.min_contrast / (2.0 * 3.14159265358979 * s2);
      const float thr = static_cast<float>(ixy * ixy);
      const float norm = static_cast<float>(s2 * s2);  // scale-normalised response
      for (int y = 1; y + 1 < H; ++y) {
        const float* a = s.row(y - 1);
        const float* b = s.row(y);
        const float* c = s.row(y + 1);
        float* r = resp.view().row(y);
        for (int x = 1; x + 1 < W; ++x) {
          const float xx = b[x + 1] - 2.0f * b[x] + b[x - 1];
          const float yy = c[x] - 2.0f * b[x] + a[x];
          const float xy = 0.25f * (c[x + 1] - c[x - 1] - a[x + 1] + a[x - 1]);
          r[x] = xy * xy - xx * yy;
        }
      }
      const int margin = 3;
      for (int y = margin; y < H - margin; ++y) {
        const float* r0 = resp.view().row(y - 1);
        const float* r1 = resp.view().row(y);
        const float* r2 = resp.view().row(y + 1);
        for (int x = margin; x < W - margin; ++x) {
          const float v = r1[x];
          if (v < thr) continue;
          if (!(v > r1[x - 1] && v >= r1[x + 1] && v > r0[x - 1] && v > r0[x] && v > r0[x + 1] &&
                v >= r2[x - 1] && v >= r2[x] && v >= r2[x + 1]))
            continue;
          CornerCandidate c;
          c.response = v * norm;
          if (!saddle(s, x, y, c.uv)) continue;
          if (!verify(s, c, sc == 0 ? 0 : 1)) continue;
          cand_.push_back(c);
        }
      }
    }
    // Duplicates (several maxima stepping to one saddle): keep the strongest within 2.5 px.
    std::sort(cand_.begin(), cand_.end(), [](const CornerCandidate& a, const CornerCandidate& b) {
      return a.response > b.response;
    });
    std::size_t kept = 0;
    for (std::size_t k = 0; k < cand_.size(); ++k) {
      bool dup = false;
      for (std::size_t q = 0; q < kept && !dup; ++q)
        dup = (cand_[q].uv - cand_[k].uv).norm() <
              std::max(2.5, 0.6 * std::min(cand_[q].radius, cand_[k].radius));
      if (!dup) cand_[kept++] = cand_[k];
    }
    cand_.resize(kept);
    // Spatial hash for nearest-candidate queries.
    bucket_ = 8;
    bw_ = (W + bucket_ - 1) / bucket_;
    bh_ = (H + bucket_ - 1) / bucket_;
    bucket_start_.assign(static_cast<std::size_t>(bw_) * bh_ + 1, 0);
    for (const auto& c : cand_) ++bucket_start_[bucketOf(c.uv) + 1];
    for (std::size_t k = 1; k < bucket_start_.size(); ++k) bucket_start_[k] += bucket_start_[k - 1];
    bucket_items_.assign(cand_.size(), 0);
    fill_.assign(bucket_start_.begin(), bucket_start_.end() - 1);
    for (std::size_t k = 0; k < cand_.size(); ++k)
      bucket_items_[fill_[bucketOf(cand_[k].uv)]++] = static_cast<int>(k);
  }

  std::size_t bucketOf(const Eigen::Vector2d& uv) const {
    const int bx = std::clamp(static_cast<int>(uv.x()) / bucket_, 0, bw_ - 1);
    const int by = std::clamp(static_cast<int>(uv.y()) / bucket_, 0, bh_ - 1);
    return static_cast<std::size_t>(by) * bw_ + bx;
  }

  // One Newton step to the saddle of the smoothed surface.
  static bool saddle(ImageView<const float> s, int x, int y, Eigen::Vector2d& uv) {
    const float* a = s.row(y - 1);
    const float* b = s.row(y);
    const float* c = s.row(y + 1);
    const double gx = 0.5 * (b[x + 1] - b[x - 1]), gy = 0.5 * (c[x] - a[x]);
    const double xx = b[x + 1] - 2.0 * b[x] + b[x - 1];
    const double yy = c[x] - 2.0 * b[x] + a[x];
    const double xy = 0.25 * (c[x + 1] - c[x - 1] - a[x + 1] + a[x - 1]);
    const double det = xx * yy - xy * xy;
    if (!(det < 0.0)) return false;
    double dx = -(yy * gx - xy * gy) / det, dy = -(-xy * gx + xx * gy) / det;
    if (!(std::abs(dx) <= 1.0 && std::abs(dy) <= 1.0)) dx = dy = 0.0;
    uv = Eigen::Vector2d(x + dx, y + dy);
    return true;
  }

  static float sample(ImageView<const float> s, double x, double y) {
    const int x0 = static_cast<int>(std::floor(x)), y0 = static_cast<int>(std::floor(y));
    const float fx = static_cast<float>(x - x0), fy = static_cast<float>(y - y0);
    const float* r0 = s.row(y0);
    const float* r1 = s.row(y0 + 1);
    return (1.0f - fy) * ((1.0f - fx) * r0[x0] + fx * r0[x0 + 1]) +
           fy * ((1.0f - fx) * r1[x0] + fx * r1[x0 + 1]);
  }
  static bool insideSample(ImageView<const float> s, double x, double y) {
    return x >= 0.0 && y >= 0.0 && x < s.width() - 1 && y < s.height() - 1;
  }

  // Circle test at the radii; fills edges, levels and the dark bisector from the largest radius
  // that passes.
  bool verify(ImageView<const float> s, CornerCandidate& c, int first_radius) const {
    constexpr int n = 32;
    constexpr double kTwoPi = 6.283185307179586;
    bool any = false;
    static const std::array<Eigen::Vector2d, n> kCircle = [] {
      std::array<Eigen::Vector2d, n> unit;
      for (int k = 0; k < n; ++k)
        unit[k] = Eigen::Vector2d(std::cos(kTwoPi * k / n), std::sin(kTwoPi * k / n));
      return unit;
    }();
    for (int ri = first_radius; ri < kNumRadii; ++ri) {
      const double r = kRadii[ri];
      std::array<float, n> v;
      bool inside = true;
      float lo = std::numeric_limits<float>::max(), hi = -lo;
      for (int k = 0; k < n; ++k) {
        const double x = c.uv.x() + r * kCircle[k].x(), y = c.uv.y() + r * kCircle[k].y();
        if (!insideSample(s, x, y)) {
          inside = false;
          break;
        }
        v[k] = sample(s, x, y);
        lo = std::min(lo, v[k]);
        hi = std::max(hi, v[k]);
      }
      if (!inside) break;
      if (hi - lo < p_.min_contrast) {
        if (any) break;
        continue;
      }
      const float mid = 0.5f * (lo + hi);
      std::array<double, 4> t;
      std::array<int, 4> tk;
      int nt = 0;
      for (int k = 0; k < n && nt <= 4; ++k) {
        const float a = v[k], b = v[(k + 1) % n];
        if ((a > mid) != (b > mid)) {
          if (nt < 4) {
            t[nt] = kTwoPi * (k + (mid - a) / (b - a)) / n;
            tk[nt] = k;
          }
          ++nt;
        }
      }
      if (nt != 4) {
        if (any) break;
        continue;
      }
      // Sector means (sector q runs from transition q to q + 1) and lengths.
      std::array<double, 4> mean{0, 0, 0, 0};
      std::array<int, 4> len{0, 0, 0, 0};
      for (int q = 0; q < 4; ++q) {
        for (int k = tk[q] + 1;; ++k) {
          const int kk = k % n;
          mean[q] += v[kk];
          ++len[q];
          if (kk == tk[(q + 1) % 4]) break;
        }
        mean[q] /= len[q];
      }
      bool okl = true;
      for (int q = 0; q < 4; ++q) okl = okl && len[q] >= 2;
      // Point symmetry of an X-junction: I(c + d) = I(c - d) (an edge or a T-junction is not).
      double asym = 0.0;
      for (int k = 0; k < n / 2; ++k) asym += std::abs(v[k] - v[k + n / 2]);
      asym /= (n / 2);
      // Sectors 0 and 2 alike, 1 and 3 alike.
      const double d02 = std::min(mean[0], mean[2]), d13 = std::min(mean[1], mean[3]);
      const double u02 = std::max(mean[0], mean[2]), u13 = std::max(mean[1], mean[3]);
      const bool even_dark = u02 < d13;
      const double contrast = even_dark ? d13 - u02 : d02 - u13;
      if (!okl || contrast < p_.min_contrast || asym > 0.25 * (hi - lo)) {
        if (any) break;
        continue;
      }
      // Opposite transitions form the edge lines.
      auto wrap = [&](double a) {
        while (a > kTwoPi / 2) a -= kTwoPi;
        while (a < -kTwoPi / 2) a += kTwoPi;
        return a;
      };
      const double e0 = wrap(t[2] - t[0] - kTwoPi / 2), e1 = wrap(t[3] - t[1] - kTwoPi / 2);
      if (std::abs(e0) > 0.6 || std::abs(e1) > 0.6) {
        if (any) break;
        continue;
      }
      const double a0 = t[0] + 0.5 * e0, a1 = t[1] + 0.5 * e1;
      c.edge[0] = Eigen::Vector2d(std::cos(a0), std::sin(a0));
      c.edge[1] = Eigen::Vector2d(std::cos(a1), std::sin(a1));
      // Sector 0 lies between t0 and t1.
      const double mid01 = t[0] + 0.5 * wrapPositive(t[1] - t[0]);
      Eigen::Vector2d b(std::cos(mid01), std::sin(mid01));
      c.dark_dir = even_dark ? b : Eigen::Vector2d(-b.y(), b.x());
      c.dark =
          static_cast<float>(even_dark ? 0.5 * (mean[0] + mean[2]) : 0.5 * (mean[1] + mean[3]));
      c.bright =
          static_cast<float>(even_dark ? 0.5 * (mean[1] + mean[3]) : 0.5 * (mean[0] + mean[2]));
      c.radius = kRadii[ri];
      any = true;
    }
    return any;
  }
  static double wrapPositive(double a) {
    constexpr double kTwoPi = 6.283185307179586;
    while (a < 0) a += kTwoPi;
    while (a >= kTwoPi) a -= kTwoPi;
    return a;
  }

  // Nearest unused candidate to `pred` within `radius` that passes `accept`.
  template <class Accept>
  int nearest(const Eigen::Vector2d& pred, double radius, Accept&& accept) const {
    const int bx0 = std::max(0, static_cast<int>((pred.x() - radius) / bucket_));
    const int bx1 = std::min(bw_ - 1, static_cast<int>((pred.x() + radius) / bucket_));
    const int by0 = std::max(0, static_cast<int>((pred.y() - radius) / bucket_));
    const int by1 = std::min(bh_ - 1, static_cast<int>((pred.y() + radius) / bucket_));
    int best = -1;
    double bd = radius * radius;
    for (int by = by0; by <= by1; ++by)
      for (int bx = bx0; bx <= bx1; ++bx) {
        const std::size_t b = static_cast<std::size_t>(by) * bw_ + bx;
        for (int q = bucket_start_[b]; q < bucket_start_[b + 1]; ++q) {
          const int k = bucket_items_[q];
          const double d = (cand_[k].uv - pred).squaredNorm();
          if (d < bd && !in_grid_[k] && accept(k)) {
            bd = d;
            best = k;
          }
        }
      }
    return best;
  }

  // True when candidate k has an edge along `dir` (unit) within ~25 degrees and its dark
  // bisector alternates with `dark` (adjacent corner) or agrees (diagonal).
  bool alongEdge(int k, const Eigen::Vector2d& dir) const {
    const auto& c = cand_[k];
    return std::max(std::abs(c.edge[0].dot(dir)), std::abs(c.edge[1].dot(dir))) > 0.9;
  }
  bool alternates(int k, const Eigen::Vector2d& dark) const {
    return std::abs(cand_[k].dark_dir.dot(dark)) < 0.75;
  }
  // Neighbouring corners of one board see the same two grey levels (within a factor of 2 in
  // contrast): the rim of the board against the background does not.
  bool alike(int a, int b) const {
    const double ca = cand_[a].bright - cand_[a].dark, cb = cand_[b].bright - cand_[b].dark;
    return ca < 2.0 * cb && cb < 2.0 * ca &&
           std::abs(cand_[a].dark - cand_[b].dark) < 0.5 * std::min(ca, cb);
  }

  // --------------------------------------------------------------------------------------------
  // 2. growth
  int side() const { return 2 * std::max(board_.rows, board_.cols) + 3; }
  Cell& at(int i, int j) {
    const int S = side(), o = S / 2;
    return grid_[static_cast<std::size_t>(i + o) * S + (j + o)];
  }
  bool inRange(int i, int j) const {
    const int o = side() / 2;
    return i > -o && i < o && j > -o && j < o;
  }
  bool has(int i, int j) { return inRange(i, j) && at(i, j).k >= 0; }
  Eigen::Vector2d pos(int i, int j) { return cand_[at(i, j).k].uv; }

  bool grow(int seed) {
    const int S = side();
    grid_.assign(static_cast<std::size_t>(S) * S, Cell{});
    in_grid_.assign(cand_.size(), 0);
    count_ = 0;
    const CornerCandidate& c = cand_[seed];
    // The four neighbours along the edge rays.
    const double reach = 12.0 * c.radius + 40.0;
    int nb[4];
    Eigen::Vector2d dirs[4] = {c.edge[0], -c.edge[0], c.edge[1], -c.edge[1]};
    for (int q = 0; q < 4; ++q) {
      nb[q] = -1;
      double bd = reach;
      for (std::size_t k = 0; k < cand_.size(); ++k) {
        if (static_cast<int>(k) == seed) continue;
        const Eigen::Vector2d d = cand_[k].uv - c.uv;
        const double len = d.norm();
        if (len < 1.5 || len >= bd) continue;
        if (d.dot(dirs[q]) < 0.93 * len) continue;
        if (!alongEdge(static_cast<int>(k), d / len) ||
            !alternates(static_cast<int>(k), c.dark_dir) || !alike(static_cast<int>(k), seed))
          continue;
        bd = len;
        nb[q] = static_cast<int>(k);
      }
      if (nb[q] < 0) return false;
    }
    const double l0 = (cand_[nb[0]].uv - c.uv).norm(), l1 = (cand_[nb[1]].uv - c.uv).norm();
    const double l2 = (cand_[nb[2]].uv - c.uv).norm(), l3 = (cand_[nb[3]].uv - c.uv).norm();
    if (std::max(l0, l1) > 2.0 * std::min(l0, l1) || std::max(l2, l3) > 2.0 * std::min(l2, l3))
      return false;
    // Columns along edge 0, rows along edge 1, handedness of the image (board seen from the front).
    int jp = nb[0], jm = nb[1], ip = nb[2], im = nb[3];
    if (detail::cross2(c.edge[0], c.edge[1]) < 0.0) std::swap(ip, im);
    place(0, 0, seed);
    place(0, 1, jp);
    place(0, -1, jm);
    place(1, 0, ip);
    place(-1, 0, im);
    // Grow until nothing changes: cells predicted from two or more directions first (inside
    // the grid), a single extrapolation only when no such cell is left. Corners far from where
    // their neighbours put them are dropped and their cells grown again.
    if (!growLoop()) return true;
    if (dropStrays()) growLoop();
    return true;
  }

  // One growth to the end; false when the grid became larger than any board placement.
  bool growLoop() {
    const int maxext = std::max(board_.rows, board_.cols);
    int min_support = 2;
    for (int round = 0; round < 8 * maxext; ++round) {
      bool changed = false;
      const int i0 = imin_, i1 = imax_, j0 = jmin_, j1 = jmax_;
      for (int i = i0 - 1; i <= i1 + 1; ++i)
        for (int j = j0 - 1; j <= j1 + 1; ++j) {
          if (!inRange(i, j) || at(i, j).k >= 0) continue;
          Eigen::Vector2d pred;
          double spacing;
          int support = 0;
          if (!predict(i, j, pred, spacing, support) || support < min_support) continue;
          int k =
              nearest(pred, p_.search * spacing, [&](int q) { return fitsNeighbours(i, j, q); });
          if (k < 0) k = probe(pred, p_.search * spacing);
          if (k < 0 || !fitsNeighbours(i, j, k)) continue;
          place(i, j, k);
          changed = true;
          if (imax_ - imin_ + 1 > maxext + 2 || jmax_ - jmin_ + 1 > maxext + 2) return false;
        }
      if (changed) {
        min_support = 2;
      } else if (min_support == 2) {
        min_support = 1;
      } else {
        break;
      }
    }
    return true;
  }

  // Drops corners more than 0.3 spacings from their neighbours' prediction (a stray saddle
  // taken by an extrapolation); true when one was dropped.
  bool dropStrays() {
    bool dropped = false;
    for (int i = imin_; i <= imax_; ++i)
      for (int j = jmin_; j <= jmax_; ++j) {
        if (!has(i, j)) continue;
        const int k = at(i, j).k;
        at(i, j).k = -1;
        Eigen::Vector2d pred;
        double spacing;
        int support = 0;
        const bool ok = predict(i, j, pred, spacing, support);
        at(i, j).k = k;
        if (ok && support >= 2 && (cand_[k].uv - pred).norm() > 0.3 * spacing) {
          at(i, j).k = -1;
          in_grid_[k] = 0;
          dropped = true;
        }
      }
    return dropped;
  }

  // Candidate kk fits at (i, j): along the grid from every assigned 4-neighbour, alternating
  // with it and alike.
  bool fitsNeighbours(int i, int j, int kk) {
    static constexpr int di[4] = {0, 0, 1, -1}, dj[4] = {1, -1, 0, 0};
    for (int q = 0; q < 4; ++q) {
      const int ni = i + di[q], nj = j + dj[q];
      if (!has(ni, nj)) continue;
      const Eigen::Vector2d d = cand_[kk].uv - pos(ni, nj);
      const double len = d.norm();
      if (len < 1.0) return false;
      if (!alongEdge(kk, d / len) || !alternates(kk, cand_[at(ni, nj).k].dark_dir) ||
          !alike(kk, at(ni, nj).k))
        return false;
    }
    return true;
  }

  // A corner the detector's threshold missed: the strongest saddle response within `radius` of
  // `pred` at either scale, verified with the circle test; appended to the candidates.
  int probe(const Eigen::Vector2d& pred, double radius) {
    for (int sc = 0; sc < 2; ++sc) {
      const Image<float>& resp = sc == 0 ? resp_ : resp2_;
      const ImageView<const float> s = (sc == 0 ? smooth_ : smooth2_).view();
      const int x0 = std::max(3, static_cast<int>(std::floor(pred.x() - radius)));
      const int x1 = std::min(s.width() - 4, static_cast<int>(std::ceil(pred.x() + radius)));
      const int y0 = std::max(3, static_cast<int>(std::floor(pred.y() - radius)));
      const int y1 = std::min(s.height() - 4, static_cast<int>(std::ceil(pred.y() + radius)));
      int bx = -1, by = -1;
      float best = 0.0f;
      for (int y = y0; y <= y1; ++y)
        for (int x = x0; x <= x1; ++x) {
          const double dx = x - pred.x(), dy = y - pred.y();
          if (dx * dx + dy * dy > radius * radius) continue;
          const float v = resp.view()(x, y);
          if (v > best) {
            best = v;
            bx = x;
            by = y;
          }
        }
      if (bx < 0) continue;
      CornerCandidate c;
      c.response = best;
      if (!saddle(s, bx, by, c.uv) || !verify(s, c, sc)) continue;
      if ((c.uv - pred).norm() > radius) continue;
      cand_.push_back(c);
      in_grid_.push_back(0);
      used_seed_.push_back(1);
      return static_cast<int>(cand_.size()) - 1;
    }
    return -1;
  }

  void place(int i, int j, int k) {
    if (count_ == 0) {
      imin_ = imax_ = i;
      jmin_ = jmax_ = j;
    }
    at(i, j).k = k;
    in_grid_[k] = 1;
    imin_ = std::min(imin_, i);
    imax_ = std::max(imax_, i);
    jmin_ = std::min(jmin_, j);
    jmax_ = std::max(jmax_, j);
    ++count_;
  }

  // Predicted position of (i, j) from assigned neighbours; false without support.
  bool predict(int i, int j, Eigen::Vector2d& pred, double& spacing, int& support) {
    Eigen::Vector2d sum = Eigen::Vector2d::Zero();
    double ssum = 0.0;
    int n = 0;
    static constexpr int di[4] = {0, 0, 1, -1}, dj[4] = {1, -1, 0, 0};
    for (int q = 0; q < 4; ++q) {
      // Line through (i + di, j + dj), (i + 2di, ...), (i + 3di, ...).
      const int a1 = i + di[q], b1 = j + dj[q], a2 = i + 2 * di[q], b2 = j + 2 * dj[q];
      if (!has(a1, b1) || !has(a2, b2)) continue;
      const Eigen::Vector2d p1 = pos(a1, b1), p2 = pos(a2, b2);
      const int a3 = i + 3 * di[q], b3 = j + 3 * dj[q];
      Eigen::Vector2d p = 2.0 * p1 - p2;
      if (has(a3, b3)) p = 3.0 * p1 - 3.0 * p2 + pos(a3, b3);
      sum += p;
      ssum += (p1 - p2).norm();
      ++n;
    }
    // Parallelograms across.
    for (int si : {-1, 1})
      for (int sj : {-1, 1}) {
        if (!has(i + si, j) || !has(i, j + sj) || !has(i + si, j + sj)) continue;
        const Eigen::Vector2d a = pos(i + si, j), b = pos(i, j + sj), d = pos(i + si, j + sj);
        sum += a + b - d;
        ssum += 0.5 * ((a - d).norm() + (b - d).norm());
        ++n;
      }
    support = n;
    if (n == 0) return false;
    pred = sum / n;
    spacing = ssum / n;
    return spacing > 1.0;
  }

  // --------------------------------------------------------------------------------------------
  // 3. indexing
  enum class Side { kUnknown, kBorder, kContinues };

  // Colour of the square whose corners are grown (i, j) .. (i + 1, j + 1): +1 black, -1 white,
  // 0 unknown (a corner missing or no contrast).
  int cellColour(int i, int j) {
    if (!has(i, j) || !has(i + 1, j) || !has(i, j + 1) || !has(i + 1, j + 1)) return 0;
    const Eigen::Vector2d m =
        0.25 * (pos(i, j) + pos(i + 1, j) + pos(i, j + 1) + pos(i + 1, j + 1));
    return colourAt(m, i, j);
  }
  int colourAt(const Eigen::Vector2d& m, int i, int j) {
    const ImageView<const float> s = smooth_.view();
    if (!insideSample(s, m.x(), m.y())) return 0;
    const double v = sample(s, m.x(), m.y());
    const double thr = localMid(i, j);
    return v < thr ? 1 : -1;
  }
  double localMid(int i, int j) {
    double sum = 0.0;
    int n = 0;
    for (int a = i - 1; a <= i + 2; ++a)
      for (int b = j - 1; b <= j + 2; ++b)
        if (has(a, b)) {
          const auto& c = cand_[at(a, b).k];
          sum += 0.5 * (c.dark + c.bright);
          ++n;
        }
    return n ? sum / n : 128.0;
  }
  double localContrast(int i, int j) {
    double sum = 0.0;
    int n = 0;
    for (int a = i - 1; a <= i + 2; ++a)
      for (int b = j - 1; b <= j + 2; ++b)
        if (has(a, b)) {
          const auto& c = cand_[at(a, b).k];
          sum += c.bright - c.dark;
          ++n;
        }
    return n ? sum / n : 0.0;
  }

  // Sides q of the grown grid (0: i = imax, 1: i = imin, 2: j = jmax, 3: j = jmin): the
  // outward step (kSideDi[q], kSideDj[q]); the side line starts at sideStart(q) and runs along
  // (|kSideDj[q]|, |kSideDi[q]|).
  static constexpr int kSideDi[4] = {1, -1, 0, 0}, kSideDj[4] = {0, 0, 1, -1};
  void sideStart(int q, int& i, int& j) const {
    i = q == 0 ? imax_ : imin_;
    j = q == 2 ? jmax_ : jmin_;
  }

  // What lies beyond side q of the grown grid: the next squares, then the margin.
  Side classify(int q) {
    const int di = kSideDi[q], dj = kSideDj[q];
    const int ai = std::abs(dj), aj = std::abs(di);  // step along the side line
    const ImageView<const float> s = smooth_.view();
    int squares_alt = 0, squares_bad = 0, margin_white = 0, margin_alt = 0, n = 0, checked = 0;
    const int len = (di != 0) ? jmax_ - jmin_ + 1 : imax_ - imin_ + 1;
    int si, sj;
    sideStart(q, si, sj);
    for (int t = 0; t + 1 < len; ++t) {
      // Two adjacent corners on the side line and the ones one line inwards.
      const int i0 = si + t * ai, j0 = sj + t * aj, i1 = i0 + ai, j1 = j0 + aj;
      if (!has(i0, j0) || !has(i1, j1) || !has(i0 - di, j0 - dj) || !has(i1 - di, j1 - dj))
        continue;
      const Eigen::Vector2d a = pos(i0, j0), b = pos(i1, j1);
      const Eigen::Vector2d sa = a - pos(i0 - di, j0 - dj), sb = b - pos(i1 - di, j1 - dj);
      // Centre of the next square and a point 0.35 of a square into the margin.
      const Eigen::Vector2d sq = 0.5 * (a + b) + 0.5 * 0.5 * (sa + sb);
      const Eigen::Vector2d mg = 0.5 * (a + b) + 1.35 * 0.5 * (sa + sb);
      const Eigen::Vector2d mg2 = 0.5 * (a + b) + 1.5 * 0.5 * (sa + sb);
      ++n;
      if (!insideSample(s, sq.x(), sq.y()) || !insideSample(s, mg2.x(), mg2.y())) continue;
      ++checked;
      const double mid = localMid(std::min(i0, i1), std::min(j0, j1));
      const double con = localContrast(std::min(i0, i1), std::min(j0, j1));
      const double vs = sample(s, sq.x(), sq.y()), vm = sample(s, mg.x(), mg.y());
      const double vm2 = sample(s, mg2.x(), mg2.y());
      // Expected colour of the next square: the chessboard alternates across the line.
      const int inner = cellColourCorners(i0 - di, j0 - dj, i1, j1);
      const int next = vs < mid ? 1 : -1;
      if (inner != 0 && std::abs(vs - mid) > 0.25 * con) {
        if (next == -inner)
          ++squares_alt;
        else
          ++squares_bad;
      }
      if (vm > mid + 0.25 * con && vm2 > mid + 0.25 * con)
        ++margin_white;
      else {
        const int mcol = vm2 < mid ? 1 : -1;
        if (std::abs(vm2 - mid) > 0.25 * con && mcol == inner) ++margin_alt;
      }
    }
    // Segments checked: squares beyond the side must alternate; then white margin or more board.
    if (n < 2 || checked * 2 < n) return Side::kUnknown;
    if (squares_bad > 0 || squares_alt * 5 < checked * 4) return Side::kUnknown;
    if (margin_white * 5 >= checked * 4) return Side::kBorder;
    if (margin_alt * 10 >= checked * 9 && checked >= 3) return Side::kContinues;
    return Side::kUnknown;
  }
  // Colour of the square spanned by corner (ia, ja) and (ib, jb) (diagonal), grown indices.
  int cellColourCorners(int ia, int ja, int ib, int jb) {
    return cellColour(std::min(ia, ib), std::min(ja, jb));
  }

  int lineCount(int q) {
    int n = 0;
    if (q < 2) {
      const int i = q == 0 ? imax_ : imin_;
      for (int j = jmin_; j <= jmax_; ++j) n += has(i, j);
    } else {
      const int j = q == 2 ? jmax_ : jmin_;
      for (int i = imin_; i <= imax_; ++i) n += has(i, j);
    }
    return n;
  }
  void dropLine(int q) {
    if (q < 2) {
      const int i = q == 0 ? imax_ : imin_;
      for (int j = jmin_; j <= jmax_; ++j) at(i, j).k = -1;
      (q == 0 ? imax_ : imin_) += q == 0 ? -1 : 1;
    } else {
      const int j = q == 2 ? jmax_ : jmin_;
      for (int i = imin_; i <= imax_; ++i) at(i, j).k = -1;
      (q == 2 ? jmax_ : jmin_) += q == 2 ? -1 : 1;
    }
  }
  // Boundary lines with a single corner, and the sparsest boundary lines while the grid is
  // larger than the board, are dropped (a corner of the background next to the board).
  void trim() {
    const int R = board_.rows, C = board_.cols;
    while (imax_ - imin_ >= 2 && jmax_ - jmin_ >= 2) {
      const int gi = imax_ - imin_ + 1, gj = jmax_ - jmin_ + 1;
      const bool fits = (gi <= R && gj <= C) || (gi <= C && gj <= R);
      int q_min = 0, n_min = lineCount(0);
      for (int q = 1; q < 4; ++q) {
        const int n = lineCount(q);
        if (n < n_min) n_min = n, q_min = q;
      }
      if (fits && n_min > 1) break;
      dropLine(q_min);
    }
  }

  bool index(ChessboardDetection& d, std::string& why) {
    trim();
    const int gi = imax_ - imin_ + 1, gj = jmax_ - jmin_ + 1;
    if (gi < 3 || gj < 3) {
      why = "the largest grid had fewer than 3 corners along a side";
      return false;
    }
    // Colours of the grown squares.
    cols_.clear();
    for (int i = imin_; i < imax_; ++i)
      for (int j = jmin_; j < jmax_; ++j) {
        const int c = cellColour(i, j);
        if (c != 0) cols_.push_back({i, j, c});
      }
    if (cols_.size() < 4) {
      why = "too few squares of the grid could be checked";
      return false;
    }
    // Grown squares alternate among themselves (else the grid is wrong).
    int alt = 0;
    for (const auto& c : cols_) alt += (((c.i + c.j) & 1) == 0) == (c.c == 1);
    alt = std::max(alt, static_cast<int>(cols_.size()) - alt);
    if (alt < static_cast<int>(0.9 * cols_.size())) {
      why = "the grid's squares do not alternate";
      return false;
    }
    const Side sides[4] = {classify(0), classify(1), classify(2), classify(3)};
#ifdef F6D_CHESSBOARD_DEBUG
    std::fprintf(stderr, "grid %d x %d sides %d %d %d %d colours %zu alt %d\n", gi, gj,
                 int(sides[0]), int(sides[1]), int(sides[2]), int(sides[3]), cols_.size(), alt);
    for (int i = imin_; i <= imax_; ++i) {
      for (int j = jmin_; j <= jmax_; ++j)
        if (has(i, j))
          std::fprintf(stderr, "(%4.0f,%4.0f) ", pos(i, j).x(), pos(i, j).y());
        else
          std::fprintf(stderr, "(  --  ,  --) ");
      std::fprintf(stderr, "\n");
    }
#endif
    // Placements: rotation r, offset (oi, oj): board index = rot(grown - min) + offset.
    using Placement = PlacementRec;
    placements_.clear();
    const int R = board_.rows, C = board_.cols;
    for (int r = 0; r < 4; ++r) {
      int ei, ej;  // extent after rotation
      if (r & 1)
        ei = gj, ej = gi;
      else
        ei = gi, ej = gj;
      if (ei > R || ej > C) continue;
      for (int oi = 0; oi + ei <= R; ++oi)
        for (int oj = 0; oj + ej <= C; ++oj) {
          // Map: rotate (i - imin, j - jmin), then shift so the rotated box starts at (oi, oj).
          int minr_i = 0, minr_j = 0;
          rotBoxMin(r, gi, gj, minr_i, minr_j);
          const Placement pl{r, oi - minr_i, oj - minr_j};
          // Colours: board square with top-left corner (bi, bj) is black iff bi + bj even.
          int good = 0;
          for (const auto& c : cols_) {
            int bi, bj;
            mapCell(pl.r, pl.oi, pl.oj, c.i, c.j, bi, bj);
            good += ((((bi + bj) & 1) == 0) == (c.c == 1));
          }
          if (good < static_cast<int>(0.9 * cols_.size())) continue;
          // Sides: a border must be the board's edge, a continuing side must not be.
          bool okp = true;
          for (int q = 0; q < 4 && okp; ++q) {
            if (sides[q] == Side::kUnknown) continue;
            const bool edge = sideAtEdge(pl.r, pl.oi, pl.oj, q);
            okp = (sides[q] == Side::kBorder) == edge;
          }
          if (okp) placements_.push_back({pl.r, pl.oi, pl.oj});
        }
    }
    if (placements_.empty()) {
      why = "the grid fits the board nowhere (colours or borders disagree)";
      return false;
    }
    // All admissible placements must be images of one another under a board symmetry.
    const Placement& p0 = placements_[0];
    for (std::size_t k = 1; k < placements_.size(); ++k) {
      bool sym = false;
      for (int g = 1; g < 4 && !sym; ++g) {
        if ((g & 1) && R != C) continue;
        sym = true;
        for (int i = imin_; i <= imax_ && sym; ++i)
          for (int j = jmin_; j <= jmax_ && sym; ++j) {
            int a, b, c2, e;
            mapCorner(p0.r, p0.oi, p0.oj, i, j, a, b);
            boardRotation(g, R, C, a, b, c2, e);
            int x, y;
            mapCorner(placements_[k].r, placements_[k].oi, placements_[k].oj, i, j, x, y);
            sym = (x == c2 && y == e);
          }
      }
      if (!sym) {
        why = "part of the board seen; its place on the board is ambiguous";
        return false;
      }
    }
    // Canonical among the symmetric placements: column axis closest to the image's +x.
    double best_angle = 1e9;
    for (int g = 0; g < 4; ++g) {
      if ((g & 1) && R != C) continue;
      fillDetection(d, p0, g);
      if (!d.ok()) continue;
      const double ang = std::abs(std::atan2(colAxis_.y(), colAxis_.x()));
      if (ang < best_angle - 1e-9) {
        best_angle = ang;
        best_g_ = g;
      }
    }
    fillDetection(d, p0, best_g_);
    return d.ok();
  }

  template <class Pl>
  void fillDetection(ChessboardDetection& d, const Pl& pl, int g) {
    const int R = board_.rows, C = board_.cols;
    d.corners.assign(static_cast<std::size_t>(R) * C, Eigen::Vector2d::Zero());
    d.found.assign(static_cast<std::size_t>(R) * C, 0);
    d.found_count = 0;
    for (int i = imin_; i <= imax_; ++i)
      for (int j = jmin_; j <= jmax_; ++j) {
        if (!has(i, j)) continue;
        int a, b, x, y;
        mapCorner(pl.r, pl.oi, pl.oj, i, j, a, b);
        boardRotation(g, R, C, a, b, x, y);
        const std::size_t k = static_cast<std::size_t>(x) * C + y;
        d.corners[k] = pos(i, j);
        d.found[k] = 1;
        ++d.found_count;
      }
    colAxis_.setZero();
    std::vector<double>& dist = dist_;
    dist.clear();
    for (int x = 0; x < R; ++x)
      for (int y = 0; y < C; ++y) {
        const std::size_t k = static_cast<std::size_t>(x) * C + y;
        if (!d.found[k]) continue;
        if (y + 1 < C && d.found[k + 1]) {
          colAxis_ += (d.corners[k + 1] - d.corners[k]).normalized();
          dist.push_back((d.corners[k + 1] - d.corners[k]).norm());
        }
        if (x + 1 < R && d.found[k + C]) dist.push_back((d.corners[k + C] - d.corners[k]).norm());
      }
    std::nth_element(dist.begin(), dist.begin() + dist.size() / 2, dist.end());
    d.spacing = dist.empty() ? 0.0 : dist[dist.size() / 2];
    d.status = d.found_count == R * C ? BoardStatus::kFull : BoardStatus::kPartial;
  }

  // Minimum of the rotated box of extent gi x gj (grown indices relative to the minimum).
  static void rotBoxMin(int r, int gi, int gj, int& mi, int& mj) {
    mi = mj = std::numeric_limits<int>::max();
    for (int a : {0, gi - 1})
      for (int b : {0, gj - 1}) {
        int x, y;
        detail::rotateIndex(r, a, b, x, y);
        mi = std::min(mi, x);
        mj = std::min(mj, y);
      }
  }
  void mapCorner(int r, int oi, int oj, int i, int j, int& bi, int& bj) const {
    int x, y;
    detail::rotateIndex(r, i - imin_, j - jmin_, x, y);
    bi = x + oi;
    bj = y + oj;
  }
  void mapCell(int r, int oi, int oj, int i, int j, int& bi, int& bj) const {
    int a0, b0, a1, b1;
    mapCorner(r, oi, oj, i, j, a0, b0);
    mapCorner(r, oi, oj, i + 1, j + 1, a1, b1);
    bi = std::min(a0, a1);
    bj = std::min(b0, b1);
  }
  // Whether grown side q lies on the board's edge under the placement.
  bool sideAtEdge(int r, int oi, int oj, int q) const {
    // Map a corner of the side and the next one outwards; the side is at the edge when that
    // outward index leaves the board.
    int i, j;
    sideStart(q, i, j);
    const int di = kSideDi[q], dj = kSideDj[q];
    int a, b, x, y;
    mapCorner(r, oi, oj, i, j, a, b);
    mapCorner(r, oi, oj, i + di, j + dj, x, y);
    (void)a;
    (void)b;
    return x < 0 || y < 0 || x >= board_.rows || y >= board_.cols;
  }

  BoardSize board_;
  ChessboardParams p_;
  Image<float> smooth_, smooth2_, resp_, resp2_;
  std::vector<CornerCandidate> cand_;
  std::vector<int> order_;
  std::vector<std::uint8_t> used_seed_, in_grid_;
  int bucket_ = 8, bw_ = 0, bh_ = 0;
  std::vector<int> bucket_start_, bucket_items_, fill_;
  std::vector<Cell> grid_;
  int imin_ = 0, imax_ = 0, jmin_ = 0, jmax_ = 0, count_ = 0;
  struct ColRec {
    int i, j, c;
  };
  std::vector<ColRec> cols_;
  struct PlacementRec {
    int r, oi, oj;
  };
  std::vector<PlacementRec> placements_;
  Eigen::Vector2d colAxis_ = Eigen::Vector2d::Zero();
  std::vector<double> dist_;
  int best_g_ = 0;
};

/// @brief Makes the right view's indexing agree with the left's for one board seen by a stereo
/// pair: among the board's rotations that keep its colours (180 degrees when rows + cols is
/// even; also 90 and 270 for square boards with an even count), picks the one that makes the
/// displacements right[k] - left[k] most alike (a rigid board moves its corners between the
/// views of a rig by nearly the same vector), and applies it to `right`: its corner k = (i, j)
/// afterwards is its corner boardRotation(rotation, i, j) before. `rotation` receives the
/// applied rotation (0..3; 0 when false is returned); alignedCornerIndex /
/// alignCornerIndices carry it over to other lists of the right view's corner indices.
/// Returns false (and leaves `right` alone) when either view is not found or fewer than 4
/// corners are common.
inline bool alignStereoOrdering(const ChessboardDetection& left, ChessboardDetection& right,
                                int& rotation) {
  rotation = 0;
  if (!left.ok() || !right.ok() || !(left.board == right.board)) return false;
  const int R = left.board.rows, C = left.board.cols;
  int best_g = -1;
  double best = std::numeric_limits<double>::infinity();
  for (int g = 0; g < 4; ++g) {
    if ((g & 1) && (R != C || (R & 1))) continue;
    if (g == 2 && ((R + C) & 1)) continue;
    Eigen::Vector2d mean = Eigen::Vector2d::Zero();
    int n = 0;
    for (int i = 0; i < R; ++i)
      for (int j = 0; j < C; ++j) {
        int x, y;
        boardRotation(g, R, C, i, j, x, y);
        const std::size_t kl = static_cast<std::size_t>(i) * C + j;
        const std::size_t kr = static_cast<std::size_t>(x) * C + y;
        if (!left.found[kl] || !right.found[kr]) continue;
        mean += right.corners[kr] - left.corners[kl];
        ++n;
      }
    if (n < 4) continue;
    mean /= n;
    double spread = 0.0;
    for (int i = 0; i < R; ++i)
      for (int j = 0; j < C; ++j) {
        int x, y;
        boardRotation(g, R, C, i, j, x, y);
        const std::size_t kl = static_cast<std::size_t>(i) * C + j;
        const std::size_t kr = static_cast<std::size_t>(x) * C + y;
        if (!left.found[kl] || !right.found[kr]) continue;
        spread += (right.corners[kr] - left.corners[kl] - mean).squaredNorm();
      }
    spread /= n;
    if (spread < best) {
      best = spread;
      best_g = g;
    }
  }
  if (best_g < 0) return false;
  rotation = best_g;
  if (best_g == 0) return true;
  ChessboardDetection out = right;
  for (int i = 0; i < R; ++i)
    for (int j = 0; j < C; ++j) {
      int x, y;
      boardRotation(best_g, R, C, i, j, x, y);
      const std::size_t k = static_cast<std::size_t>(i) * C + j;
      const std::size_t kr = static_cast<std::size_t>(x) * C + y;
      out.corners[k] = right.corners[kr];
      out.found[k] = right.found[kr];
    }
  right = std::move(out);
  return true;
}

/// As above, without reporting the rotation.
inline bool alignStereoOrdering(const ChessboardDetection& left, ChessboardDetection& right) {
  int rotation = 0;
  return alignStereoOrdering(left, right, rotation);
}

/// @brief The index (i * cols + j) after alignStereoOrdering applied `rotation` to a view of
/// `board` of the corner that had linear index `index` before (the inverse turn; `rotation`
/// 1 or 3 only for square boards).
inline int alignedCornerIndex(const BoardSize& board, int rotation, int index) {
  int x, y;
  boardRotation(4 - (rotation & 3), board.rows, board.cols, index / board.cols, index % board.cols,
                x, y);
  return x * board.cols + y;
}

/// @brief Carries the rotation that alignStereoOrdering applied to a view of `board` over to
/// a list of that view's corners (anything with an int `index` member, e.g. a CornerList of
/// f6d/calib/calibrate.hpp): every `index` becomes alignedCornerIndex(board, rotation, index).
template <class Corners>
void alignCornerIndices(const BoardSize& board, int rotation, Corners& corners) {
  if ((rotation & 3) == 0) return;
  for (auto& c : corners) c.index = alignedCornerIndex(board, rotation, c.index);
}

}  // namespace f6d::calib
