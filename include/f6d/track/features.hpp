#pragma once
/// @file
/// @brief Shi-Tomasi features ("good features to track") for 6D Vision (paper Section 6.1):
/// the smaller eigenvalue of the structure tensor, a relative and an absolute threshold, 3x3
/// non-maximum suppression and a minimum spacing, refilling only where tracks were lost.
///
/// Response (Shi and Tomasi 1994): with 3x3 Sobel gradients gx, gy (grey levels per pixel, the
/// Sobel sums divided by 8) and the mean tensor over a B x B block,
///     M = 1/B^2 sum [gx^2, gx gy; gx gy, gy^2],
/// the response is lambda_min(M) in (grey levels / px)^2. It is computed for pixels whose
/// block and gradients lie inside the image (others are 0), in exact integer sums and one
/// fixed sequence of float operations, so every instruction set gives the same bits.
///
/// Selection: a pixel is a candidate when it lies `border` pixels (at least B / 2 + 1) inside
/// the image, the mask allows it, its response exceeds max(quality * strongest allowed
/// response, min_eigenvalue) and no 8-neighbour is stronger. Candidates are taken strongest
/// first (ties: row-major order), and one is accepted when no accepted or existing feature lies
/// closer than min_distance (half of it where the dense mask is set, for image regions with
/// object motion, paper 6.1). A grid of min_distance cells finds the neighbours.
///
/// Threading: detect() runs its loops on f6d's thread pool (f6d/core/parallel.hpp); its output
/// is bit-identical for any thread count and any instruction set. One object must not be used
/// from two threads at once. Memory: workspaces are members, reused from call to call (no
/// allocation once the image size and feature counts have been seen).

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <limits>
#include <vector>

#include <Eigen/Core>

#include "f6d/core/error.hpp"
#include "f6d/core/parallel.hpp"
#include "f6d/core/simd.hpp"
#include "f6d/image/image.hpp"
#include "f6d/track/detail/track_kernels.hpp"

namespace f6d::track {

/// Parameters of ShiTomasiDetector.
struct DetectorParams {
  int max_features = 5000;      ///< most new features one call returns, 1 .. 10000
  int min_distance = 7;         ///< px between features (0: no spacing), 0 .. 1000
  int block_size = 5;           ///< side of the tensor's block, odd, 3 .. 31
  float quality = 0.01f;        ///< threshold relative to the strongest response, [0, 1]
  float min_eigenvalue = 1.0f;  ///< absolute threshold, (grey levels / px)^2, >= 0
  int border = 8;               ///< px kept free at the image edges, >= 0

  /// Throws InvalidArgument naming the first bad field.
  void validate() const {
    require(max_features >= 1 && max_features <= 10000,
            "DetectorParams: max_features must be in [1, 10000], got ", max_features);
    require(min_distance >= 0 && min_distance <= 1000,
            "DetectorParams: min_distance must be in [0, 1000], got ", min_distance);
    require(block_size >= 3 && block_size <= 31 && block_size % 2 == 1,
            "DetectorParams: block_size must be odd and in [3, 31], got ", block_size);
    require(std::isfinite(quality) && quality >= 0.f && quality <= 1.f,
            "DetectorParams: quality must be in [0, 1], got ", quality);
    require(std::isfinite(min_eigenvalue) && min_eigenvalue >= 0.f,
            "DetectorParams: min_eigenvalue must be finite and >= 0, got ", min_eigenvalue);
    require(border >= 0 && border <= 10000, "DetectorParams: border must be in [0, 10000], got ",
            border);
  }
};

/// @brief Shi-Tomasi feature detector with masks, refilling and SIMD kernels (see the file
/// comment).
class ShiTomasiDetector {
 public:
  /// @param p   parameters (validated: InvalidArgument)
  /// @param isa instruction set of the response kernel (InvalidArgument when not usable here)
  explicit ShiTomasiDetector(const DetectorParams& p = {}, Isa isa = bestIsa()) {
    setParams(p);
    setIsa(isa);
  }

  const DetectorParams& params() const noexcept { return p_; }
  void setParams(const DetectorParams& p) {
    p.validate();
    p_ = p;
  }
  Isa isa() const noexcept { return isa_; }
  void setIsa(Isa isa) {
    isa_ = checkedIsa(isa, "ShiTomasiDetector");
    k_ = detail::trackKernelTable(isa_);
  }

  /// @brief Detects new features.
  /// @param image      8-bit grey image, non-empty
  /// @param mask       where features may lie (0: none), same size as image, or empty (all)
  /// @param dense      where the spacing is halved (non-zero), same size, or empty (nowhere)
  /// @param existing   positions of features already tracked (pixel centres); they block their
  ///                   neighbourhood; non-finite or outside positions are ignored
  /// @param n_existing number of existing positions (existing may be nullptr when 0)
  /// @param max_new    most new features wanted, >= 0 (also capped by params().max_features)
  /// @param out        cleared, then the new positions (integer pixel centres), strongest
  ///                   first
  /// @param scores     when not null: cleared, then the response of each new feature
  void detect(ImageView<const std::uint8_t> image, ImageView<const std::uint8_t> mask,
              ImageView<const std::uint8_t> dense, const Eigen::Vector2f* existing,
              std::size_t n_existing, int max_new, std::vector<Eigen::Vector2f>& out,
              std::vector<float>* scores = nullptr) {
    requireNonEmpty(image, "ShiTomasiDetector::detect: image");
    if (!mask.empty()) requireSameSize(image, mask, "ShiTomasiDetector::detect: mask");
    if (!dense.empty()) requireSameSize(image, dense, "ShiTomasiDetector::detect: dense mask");
    require(n_existing == 0 || existing != nullptr,
            "ShiTomasiDetector::detect: existing is null but n_existing is ", n_existing);
    require(max_new >= 0, "ShiTomasiDetector::detect: max_new must be >= 0, got ", max_new);
    out.clear();
    if (scores) scores->clear();
    const int W = image.width(), H = image.height();
    const int be = std::max(p_.border, p_.block_size / 2 + 1);
    computeResponse(image, be);
    const int limit = std::min(max_new, p_.max_features);
    if (limit == 0 || W - 2 * be <= 0 || H - 2 * be <= 0) return;

    // The strongest allowed response, per block of kBlockRows rows; then the candidates
    // (allowed local maxima above the threshold) per block, merged in block order.
    const int y_begin = be, y_end = H - be, x_begin = be, x_end = W - be;
    const int nb = (y_end - y_begin + kBlockRows - 1) / kBlockRows;
    // Block b writes its candidates from row ya on (at most one per pixel), so the buffer of
    // one key per pixel never grows once the image size has been seen.
    const std::size_t npix = static_cast<std::size_t>(W) * static_cast<std::size_t>(H);
    if (cands_.size() < npix) cands_.resize(npix);
    if (block_count_.size() < static_cast<std::size_t>(nb))
      block_count_.resize(static_cast<std::size_t>(nb));
    // One row of non-maximum flags per block (not per thread: a pool thread that first joins
    // in a later frame must not allocate then).
    const std::size_t flag_row = static_cast<std::size_t>(W) + 8;
    if (flags_.size() < flag_row * static_cast<std::size_t>(nb))
      flags_.resize(flag_row * static_cast<std::size_t>(nb));
    const ImageView<const float> R = resp_.view();
    float gmax = 0.f;
    if (mask.empty()) {
      for (int y = y_begin; y < y_end; ++y)
        gmax = std::max(gmax, row_max_[static_cast<std::size_t>(y)]);
    } else {
      block_max_.assign(static_cast<std::size_t>(nb), 0.f);
      parallelForRange(
          0, nb,
          [&](int b0, int b1) {
            for (int b = b0; b < b1; ++b) {
              float acc[8] = {0.f, 0.f, 0.f, 0.f, 0.f, 0.f, 0.f, 0.f};
              const int ya = y_begin + b * kBlockRows, yb = std::min(y_end, ya + kBlockRows);
              for (int y = ya; y < yb; ++y) {
                const float* rc = R.row(y);
                const std::uint8_t* mr = mask.row(y);
                int x = x_begin;
                for (; x + 8 <= x_end; x += 8)
                  for (int k = 0; k < 8; ++k) {
                    const float v = mr[x + k] ? rc[x + k] : 0.f;
                    acc[k] = v > acc[k] ? v : acc[k];
                  }
                for (; x < x_end; ++x) acc[0] = std::max(acc[0], mr[x] ? rc[x] : 0.f);
              }
              float bmax = 0.f;
              for (float v : acc) bmax = std::max(bmax, v);
              block_max_[static_cast<std::size_t>(b)] = bmax;
            }
          },
          1);
      for (int b = 0; b < nb; ++b) gmax = std::max(gmax, block_max_[static_cast<std::size_t>(b)]);
    }
    const float thr = std::max(p_.quality * gmax, p_.min_eigenvalue);
    parallelForRange(
        0, nb,
        [&](int b0, int b1) {
          for (int b = b0; b < b1; ++b) {
            const int ya = y_begin + b * kBlockRows, yb = std::min(y_end, ya + kBlockRows);
            std::uint64_t* cands =
                cands_.data() + static_cast<std::size_t>(ya) * static_cast<std::size_t>(W);
            std::size_t n = 0;
            std::uint8_t* flags = flags_.data() + flag_row * static_cast<std::size_t>(b);
            for (int y = ya; y < yb; ++y) {
              const float* rp = R.row(y - 1);
              const float* rc = R.row(y);
              const float* rn = R.row(y + 1);
              const std::uint8_t* mr = mask.empty() ? nullptr : mask.row(y);
              // Local maxima above the threshold as flags (a loop compilers vectorise), then
              // the few flagged pixels.
              nmsFlags(rp, rc, rn, flags, x_begin, x_end, thr);
              for (int x = x_begin; x < x_end; ++x) {
                if (x + 8 <= x_end) {
                  std::uint64_t word;
                  std::memcpy(&word, flags + x, 8);
                  if (word == 0) {
                    x += 7;
                    continue;
                  }
                }
                if (!flags[x] || (mr && mr[x] == 0)) continue;
                const float v = rc[x];
                std::uint32_t bits;
                std::memcpy(&bits, &v, sizeof bits);
                const auto idx = static_cast<std::uint32_t>(y) * static_cast<std::uint32_t>(W) +
                                 static_cast<std::uint32_t>(x);
                cands[n++] = (std::uint64_t(bits) << 32) | std::uint64_t(0xFFFFFFFFu - idx);
              }
            }
            block_count_[static_cast<std::size_t>(b)] = n;
          }
        },
        1);
    // Merged in block order to the front (each block moves towards the front, never past the
    // start of its own run).
    std::size_t nc = 0;
    for (int b = 0; b < nb; ++b) {
      const std::size_t from =
          static_cast<std::size_t>(y_begin + b * kBlockRows) * static_cast<std::size_t>(W);
      const std::size_t n = block_count_[static_cast<std::size_t>(b)];
      if (from != nc)
        std::copy(cands_.begin() + static_cast<std::ptrdiff_t>(from),
                  cands_.begin() + static_cast<std::ptrdiff_t>(from + n),
                  cands_.begin() + static_cast<std::ptrdiff_t>(nc));
      nc += n;
    }
    const auto cands_end = cands_.begin() + static_cast<std::ptrdiff_t>(nc);
    // Strongest first: the keys (response bits, then the inverted pixel index) are distinct,
    // so the order is total. Only as many are ordered as the selection consumes: a partition
    // step at a time (nth_element, then a sort of the front).
    std::size_t sorted_end = 0;
    const auto greater = [](std::uint64_t a, std::uint64_t c) { return a > c; };
    const auto ensureSorted = [&](std::size_t j, std::size_t wanted) {
      if (j < sorted_end) return;
      const std::size_t k = std::min(nc, sorted_end + std::max<std::size_t>(4 * wanted, 4096));
      const auto first = cands_.begin() + static_cast<std::ptrdiff_t>(sorted_end);
      const auto mid = cands_.begin() + static_cast<std::ptrdiff_t>(k);
      if (k < nc) std::nth_element(first, mid, cands_end, greater);
      std::sort(first, mid, greater);
      sorted_end = k;
    };

    // Greedy selection with a grid of min_distance cells.
    const int d = p_.min_distance;
    const auto index = [&](std::uint64_t c) {
      return 0xFFFFFFFFu - static_cast<std::uint32_t>(c & 0xFFFFFFFFu);
    };
    if (d == 0) {
      for (std::size_t j = 0; j < nc; ++j) {
        if (static_cast<int>(out.size()) >= limit) break;
        ensureSorted(j, static_cast<std::size_t>(limit) - out.size());
        const std::uint64_t c = cands_[j];
        const std::uint32_t i = index(c);
        out.emplace_back(static_cast<float>(i % std::uint32_t(W)),
                         static_cast<float>(i / std::uint32_t(W)));
        if (scores) scores->push_back(keyValue(c));
      }
      return;
    }
    const int gw = (W + d - 1) / d, gh = (H + d - 1) / d;
    cell_head_.assign(static_cast<std::size_t>(gw) * static_cast<std::size_t>(gh), -1);
    pts_.clear();
    next_.clear();
    pts_.reserve(n_existing + static_cast<std::size_t>(limit));
    next_.reserve(n_existing + static_cast<std::size_t>(limit));
    const auto insert = [&](float x, float y) {
      const int cx = std::min(gw - 1, static_cast<int>(x) / d);
      const int cy = std::min(gh - 1, static_cast<int>(y) / d);
      const std::size_t cell = static_cast<std::size_t>(cy) * static_cast<std::size_t>(gw) +
                               static_cast<std::size_t>(cx);
      pts_.emplace_back(x, y);
      next_.push_back(cell_head_[cell]);
      cell_head_[cell] = static_cast<int>(pts_.size()) - 1;
    };
    for (std::size_t i = 0; i < n_existing; ++i) {
      const float x = existing[i].x(), y = existing[i].y();
      if (std::isfinite(x) && std::isfinite(y) && x >= 0.f && y >= 0.f &&
          x < static_cast<float>(W) && y < static_cast<float>(H))
        insert(x, y);
    }
    const float rd = static_cast<float>(d);
    for (std::size_t j = 0; j < nc; ++j) {
      if (static_cast<int>(out.size()) >= limit) break;
      ensureSorted(j, static_cast<std::size_t>(limit) - out.size());
      const std::uint64_t c = cands_[j];
      const std::uint32_t i = index(c);
      const int x = static_cast<int>(i % std::uint32_t(W)),
                y = static_cast<int>(i / std::uint32_t(W));
      const float rad = (!dense.empty() && dense(x, y) != 0) ? 0.5f * rd : rd;
      const float r2 = rad * rad;
      const float fx = static_cast<float>(x), fy = static_cast<float>(y);
      const int cx = x / d, cy = y / d;
      bool free = true;
      for (int gy = std::max(0, cy - 1); free && gy <= std::min(gh - 1, cy + 1); ++gy)
        for (int gx = std::max(0, cx - 1); free && gx <= std::min(gw - 1, cx + 1); ++gx)
          for (int q = cell_head_[static_cast<std::size_t>(gy) * static_cast<std::size_t>(gw) +
                                  static_cast<std::size_t>(gx)];
               q >= 0; q = next_[static_cast<std::size_t>(q)]) {
            const float ex = pts_[static_cast<std::size_t>(q)].x() - fx;
            const float ey = pts_[static_cast<std::size_t>(q)].y() - fy;
            if (ex * ex + ey * ey < r2) {
              free = false;
              break;
            }
          }
      if (!free) continue;
      insert(fx, fy);
      out.emplace_back(fx, fy);
      if (scores) scores->push_back(keyValue(c));
    }
  }

  /// The response map (lambda_min, (grey levels / px)^2) of the last detect() call.
  const Image<float>& response() const noexcept { return resp_; }

 private:
  static constexpr int kBlockRows = 8;

  /// f[x] = 1 where rc[x] > thr and no 8-neighbour is larger, x in [x0, x1).
  static void nmsFlags(const float* __restrict rp, const float* __restrict rc,
                       const float* __restrict rn, std::uint8_t* __restrict f, int x0, int x1,
                       float thr) noexcept {
    for (int x = x0; x < x1; ++x) {
      const float v = rc[x];
      f[x] = static_cast<std::uint8_t>((v > thr) & (v >= rc[x - 1]) & (v >= rc[x + 1]) &
                                       (v >= rp[x - 1]) & (v >= rp[x]) & (v >= rp[x + 1]) &
                                       (v >= rn[x - 1]) & (v >= rn[x]) & (v >= rn[x + 1]));
    }
  }

  static float keyValue(std::uint64_t key) noexcept {
    const auto bits = static_cast<std::uint32_t>(key >> 32);
    float v;
    std::memcpy(&v, &bits, sizeof v);
    return v;
  }

  /// The response map; row_max_[y]: the row's strongest response in columns [be, W - be).
  void computeResponse(ImageView<const std::uint8_t> image, int be) {
    const int W = image.width(), H = image.height();
    const int B = p_.block_size, m = B / 2 + 1;
    resp_.resize(W, H);
    row_max_.assign(static_cast<std::size_t>(H), 0.f);
    if (W < 2 * m + 1 || H < 2 * m + 1) {
      resp_.fill(0.f);
      return;
    }
    for (int y = 0; y < H; ++y) {
      float* r = resp_.row(y);
      if (y < m || y >= H - m) {
        std::fill(r, r + W, 0.f);
      } else {
        std::fill(r, r + m, 0.f);
        std::fill(r + W - m, r + W, 0.f);
      }
    }
    const int row_len = W + 64;
    const std::size_t per_chunk =
        static_cast<std::size_t>((B + 1) * 3 + 3) * static_cast<std::size_t>(row_len);
    const int rows = H - 2 * m;
    const int chunks = std::max(1, std::min(numThreads(), (rows + 15) / 16));
    if (ws_.size() < per_chunk * static_cast<std::size_t>(chunks))
      ws_.resize(per_chunk * static_cast<std::size_t>(chunks));
    detail::ResponseArgs a;
    a.img = image.data();
    a.stride = image.stride();
    a.width = W;
    a.height = H;
    a.block = B;
    a.scale = 1.f / (128.f * static_cast<float>(B * B));
    a.row_len = row_len;
    a.resp = resp_.data();
    a.resp_stride = resp_.stride();
    a.row_max = row_max_.data();
    a.max_x0 = std::min(be, W);
    a.max_x1 = std::max(a.max_x0, W - be);
    const auto kernel = k_.response;
    parallelForChunks(
        m, H - m, chunks,
        [&](int y0, int y1) {
          int c = 0;
          while (c + 1 < chunks &&
                 m + static_cast<int>(static_cast<long long>(rows) * (c + 1) / chunks) <= y0)
            ++c;
          detail::ResponseArgs ac = a;
          ac.ring = ws_.data() + per_chunk * static_cast<std::size_t>(c);
          ac.col =
              ac.ring + static_cast<std::size_t>((B + 1) * 3) * static_cast<std::size_t>(row_len);
          kernel(ac, y0, y1);
        },
        chunks);
  }

  DetectorParams p_;
  Isa isa_ = Isa::Scalar;
  detail::TrackKernelTable k_;
  Image<float> resp_;
  std::vector<std::int32_t> ws_;
  std::vector<std::size_t> block_count_;
  std::vector<float> block_max_, row_max_;
  std::vector<std::uint8_t> flags_;   // a row of non-maximum flags per block
  std::vector<std::uint64_t> cands_;  // one key per pixel; the candidates, merged, in front
  std::vector<int> cell_head_, next_;
  std::vector<Eigen::Vector2f> pts_;
};

}  // namespace f6d::track
