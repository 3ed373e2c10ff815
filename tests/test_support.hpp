#pragma once
// Helpers shared by the tests: data location, skipping, tolerance checks that fail on NaN,
// random images, image comparison, positions through remap tables.

#include <cmath>
#include <cstddef>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <random>
#include <string>
#include <type_traits>

#include <Eigen/Dense>
#include <catch2/catch.hpp>

#include "f6d/image/image.hpp"

namespace f6d::test {

/// The shared real datasets: $F6D_DATA_DIR if set, else the CMake setting F6D_DATA_DIR
/// (default ../shared/data beside the source tree).
inline std::filesystem::path dataDir() {
  if (const char* env = std::getenv("F6D_DATA_DIR")) return env;
  return F6D_TEST_DATA_DIR;
}

/// Returns dataDir()/rel, or ends this test process with exit code 77 (CTest: skipped) and a
/// message naming the missing path when it does not exist.
inline std::filesystem::path requireData(const std::string& rel) {
  const auto p = dataDir() / rel;
  if (!std::filesystem::exists(p)) {
    std::printf("SKIPPED: dataset '%s' not found (set F6D_DATA_DIR)\n", p.string().c_str());
    std::fflush(stdout);
    std::exit(77);
  }
  return p;
}

/// A fresh, empty scratch folder under the system temp dir for files a test writes.
inline std::filesystem::path scratchDir(const std::string& name) {
  const auto p = std::filesystem::temp_directory_path() / ("f6d-test-" + name);
  std::filesystem::remove_all(p);
  std::filesystem::create_directories(p);
  return p;
}

/// A w x h image of std::mt19937(seed) values: integer samples (and colour channels) take the
/// generator's low bits, float samples are uniform in [lo, hi).
template <typename T>
Image<T> randomImage(int w, int h, unsigned seed, float lo = -1.f, float hi = 1.f) {
  std::mt19937 rng(seed);
  Image<T> img(w, h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      if constexpr (std::is_integral_v<T>) {
        img(x, y) = static_cast<T>(rng());
      } else if constexpr (std::is_floating_point_v<T>) {
        img(x, y) = std::uniform_real_distribution<T>(T(lo), T(hi))(rng);
      } else if constexpr (std::is_floating_point_v<decltype(T::r)>) {
        std::uniform_real_distribution<decltype(T::r)> u(lo, hi);
        img(x, y) = {u(rng), u(rng), u(rng)};
      } else {
        using C = decltype(T::r);
        img(x, y) = T{static_cast<C>(rng()), static_cast<C>(rng()), static_cast<C>(rng())};
      }
    }
  return img;
}

/// Same size and bit-identical pixels (row padding ignored; NaN bit patterns compared too).
template <class T>
bool sameImage(ImageView<const T> a, ImageView<const T> b) {
  if (a.size() != b.size()) return false;
  for (int y = 0; y < a.height(); ++y)
    if (std::memcmp(a.row(y), b.row(y), sizeof(T) * static_cast<std::size_t>(a.width())) != 0)
      return false;
  return true;
}
template <class T>
bool sameImage(const Image<T>& a, const Image<T>& b) {
  return sameImage(ImageView<const T>(a.view()), ImageView<const T>(b.view()));
}

/// Position uv in the rectified image of `side` whose table entry of a RectificationMap (the
/// four surrounding pixels' fixed-point source positions, bilinearly interpolated) is uv_src:
/// the rectified position of a source pixel "as seen through the table". Newton from the
/// exact position m.rectifiedPoint(side, uv_src, uv); false outside the table.
template <class Map, class Side>
bool throughTable(const Map& m, Side side, const Eigen::Vector2d& uv_src, Eigen::Vector2d& uv) {
  if (!m.rectifiedPoint(side, uv_src, uv)) return false;
  const auto& t = m.table(side);
  for (int it = 0; it < 8; ++it) {
    const int x0 = static_cast<int>(std::floor(uv.x())), y0 = static_cast<int>(std::floor(uv.y()));
    if (x0 < 0 || y0 < 0 || x0 + 1 >= t.size().width || y0 + 1 >= t.size().height) return false;
    Eigen::Vector2d q[4];
    for (int k = 0; k < 4; ++k)
      if (!t.sourcePoint(x0 + (k & 1), y0 + (k >> 1), q[k].x(), q[k].y())) return false;
    const double ax = uv.x() - x0, ay = uv.y() - y0;
    const Eigen::Vector2d f =
        (1 - ay) * ((1 - ax) * q[0] + ax * q[1]) + ay * ((1 - ax) * q[2] + ax * q[3]);
    Eigen::Matrix2d J;
    J.col(0) = (1 - ay) * (q[1] - q[0]) + ay * (q[3] - q[2]);
    J.col(1) = (1 - ax) * (q[2] - q[0]) + ax * (q[3] - q[1]);
    const Eigen::Vector2d step = J.inverse() * (f - uv_src);
    uv -= step;
    if (step.norm() < 1e-9) break;
  }
  return uv.allFinite();
}

}  // namespace f6d::test

/// CHECK that |a - b| <= tol, written so that NaN fails.
#define F6D_CHECK_NEAR(a, b, tol) CHECK(std::abs(double(a) - double(b)) <= double(tol))
#define F6D_REQUIRE_NEAR(a, b, tol) REQUIRE(std::abs(double(a) - double(b)) <= double(tol))
