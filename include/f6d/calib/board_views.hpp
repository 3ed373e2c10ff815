#pragma once
/// @file
/// @brief From images to calibration observations: chessboard detection, sub-pixel refinement
/// of every found corner (corner model or gradient) and the corner lists of
/// f6d/calib/calibrate.hpp, for mono image lists and stereo pairs.
///
/// Refinement window: a corner's window radius is 0.4 of the distance to its nearest found
/// neighbour on the board (so the window stays inside the four squares around it, also at the
/// image rim where squares are a few pixels), clamped to [2, 8] px. A corner whose refinement
/// does not converge, or moves more than 1.5 px from the detector's position, is left out of
/// the list (the view keeps its other corners).
///
/// Threading: detectViews runs the images in parallel (f6d/core/parallel.hpp, one detector per
/// chunk); results do not depend on the thread count.

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <functional>
#include <limits>
#include <vector>

#include <Eigen/Core>

#include "f6d/calib/calibrate.hpp"
#include "f6d/calib/chessboard.hpp"
#include "f6d/calib/corner_refine.hpp"
#include "f6d/core/parallel.hpp"
#include "f6d/image/image.hpp"

namespace f6d::calib {

/// Which sub-pixel refinement the corners get.
enum class Refinement {
  kNone,      ///< the detector's saddle points
  kModel,     ///< corner-model fit (Krüger and Wöhler), the default
  kGradient,  ///< gradient orthogonality (cv::cornerSubPix's method)
};

/// A detected and refined view of one camera.
struct BoardView {
  ChessboardDetection detection;
  CornerList corners;  ///< refined corners that converged
  int rejected = 0;    ///< found corners whose refinement failed
};

/// Window radius for corner k of a detection: 0.4 of the nearest found neighbour's distance.
inline int refineRadius(const ChessboardDetection& d, int k) {
  const int C = d.board.cols, R = d.board.rows, i = k / C, j = k % C;
  double best = std::numeric_limits<double>::infinity();
  const int di[4] = {0, 0, 1, -1}, dj[4] = {1, -1, 0, 0};
  for (int q = 0; q < 4; ++q) {
    const int a = i + di[q], b = j + dj[q];
    if (a < 0 || b < 0 || a >= R || b >= C) continue;
    const std::size_t n = static_cast<std::size_t>(a) * C + b;
    if (d.found[n]) best = std::min(best, (d.corners[n] - d.corners[k]).norm());
  }
  if (!std::isfinite(best)) best = d.spacing;
  return std::clamp(static_cast<int>(std::lround(0.4 * best)), kMinCornerRadius, 8);
}

/// Refines the found corners of `d` in `image` into `out`.
inline void refineView(ImageView<const std::uint8_t> image, Refinement method, BoardView& out,
                       bool with_covariance = false) {
  out.corners.clear();
  out.rejected = 0;
  const ChessboardDetection& d = out.detection;
  if (!d.ok()) return;
  for (int k = 0; k < d.board.count(); ++k) {
    if (!d.found[static_cast<std::size_t>(k)]) continue;
    const Eigen::Vector2d start = d.corners[static_cast<std::size_t>(k)];
    Corner c;
    c.index = k;
    if (method == Refinement::kNone) {
      c.uv = start;
      out.corners.push_back(c);
      continue;
    }
    RefinedCorner r;
    if (method == Refinement::kModel) {
      CornerModelOptions o;
      o.radius = refineRadius(d, k);
      r = refineCornerModel(image, start, o);
    } else {
      CornerGradientOptions o;
      o.radius = refineRadius(d, k);
      r = refineCornerGradient(image, start, o);
    }
    if (!r.ok() || (r.position - start).norm() > 1.5) {
      ++out.rejected;
      continue;
    }
    c.uv = r.position;
    if (with_covariance) c.covariance = r.covariance;
    out.corners.push_back(c);
  }
}

/// @brief Detects and refines the board in every image; `load(i, image)` fills image i (called
/// from the worker threads, one image at a time per thread). `progress(done)` is called from the
/// calling thread's chunks only when given. Returns one BoardView per image.
template <class Load>
std::vector<BoardView> detectViews(int count, BoardSize board, Load&& load, Refinement method,
                                   const ChessboardParams& params = {},
                                   const std::function<void(int)>& progress = {},
                                   bool with_covariance = false) {
  require(count >= 0, "calib::detectViews: negative image count");
  std::vector<BoardView> out(static_cast<std::size_t>(count));
  const int threads = std::max(1, std::min(numThreads(), count));
  std::atomic<int> done{0};
  parallelForChunks(
      0, count, threads,
      [&](int b, int e) {
        ChessboardDetector det(board, params);
        Image<std::uint8_t> img;
        for (int i = b; i < e; ++i) {
          load(i, img);
          out[static_cast<std::size_t>(i)].detection = det.detect(img.view());
          refineView(img.view(), method, out[static_cast<std::size_t>(i)], with_covariance);
          const int n = ++done;
          if (progress && b == 0) progress(n);
        }
      },
      threads);
  if (progress) progress(done.load());
  return out;
}

}  // namespace f6d::calib
