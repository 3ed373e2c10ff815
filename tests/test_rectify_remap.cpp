// Tests of f6d/rectify/remap.hpp: the fixed-point table, the scalar reference against the exact
// bilinear formula, every instruction set this build and CPU can run (chosen at run time)
// bit-exact against the scalar reference, thread independence and argument checks.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include <catch2/catch.hpp>

#include "f6d/core/error.hpp"
#include "f6d/core/parallel.hpp"
#include "f6d/core/simd.hpp"
#include "f6d/image/image.hpp"
#include "f6d/rectify/remap.hpp"
#include "test_support.hpp"

namespace {

using f6d::Image;
using f6d::Isa;
using f6d::RemapTable;
using f6d::Size;

/// Restores the thread count at scope exit.
struct ThreadGuard {
  int saved = f6d::numThreads();
  ~ThreadGuard() { f6d::setNumThreads(saved); }
};

Image<std::uint8_t> randomImage(int w, int h, std::mt19937& rng, int extra_stride = 0) {
  // extra_stride > 0 gives a view with a padded stride through a larger image
  Image<std::uint8_t> img(w + extra_stride, h);
  std::uniform_int_distribution<int> d(0, 255);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w + extra_stride; ++x) img(x, y) = static_cast<std::uint8_t>(d(rng));
  return img;
}

/// A table of random source positions: mostly uniform inside the source, some exactly on the
/// last column/row (fx = 128), some on integer positions, some outside or NaN (invalid).
RemapTable randomTable(Size out, Size src, std::mt19937& rng) {
  RemapTable t(out, src);
  std::uniform_real_distribution<double> ux(-1.0, src.width), uy(-1.0, src.height);
  std::uniform_int_distribution<int> kind(0, 9);
  for (int y = 0; y < out.height; ++y) {
    for (int x = 0; x < out.width; ++x) {
      double sx = ux(rng), sy = uy(rng);
      switch (kind(rng)) {
        case 0:
          sx = src.width - 1;
          break;
        case 1:
          sy = src.height - 1;
          break;
        case 2:
          sx = std::floor(sx);
          sy = std::floor(sy);
          break;
        case 3:
          sx = std::nan("");
          break;
        default:
          break;
      }
      t.set(x, y, sx, sy);
    }
  }
  return t;
}

/// Exact bilinear value at (sx, sy) in double (the float reference).
double bilinear(const Image<std::uint8_t>& src, double sx, double sy) {
  const int x0 = std::min(static_cast<int>(std::floor(sx)), src.width() - 2);
  const int y0 = std::min(static_cast<int>(std::floor(sy)), src.height() - 2);
  const double ax = sx - x0, ay = sy - y0;
  const double top = (1 - ax) * src(x0, y0) + ax * src(x0 + 1, y0);
  const double bot = (1 - ax) * src(x0, y0 + 1) + ax * src(x0 + 1, y0 + 1);
  return (1 - ay) * top + ay * bot;
}

}  // namespace

TEST_CASE("RemapTable quantises to 1/128 px and marks footprints outside the source invalid") {
  const Size src{20, 10};
  RemapTable t(Size{8, 1}, src);
  CHECK(t.size() == (Size{8, 1}));
  CHECK(t.sourceSize() == src);
  CHECK(t.validCount() == 0);
  double sx = 0, sy = 0;

  CHECK(t.set(0, 0, 3.3, 4.7));
  REQUIRE(t.sourcePoint(0, 0, sx, sy));
  F6D_CHECK_NEAR(sx, 3.3, 1.0 / 256);
  F6D_CHECK_NEAR(sy, 4.7, 1.0 / 256);
  CHECK(t.validMask()(0, 0) == 255);

  // The last column and row are reachable: x0 = w - 2 with fx = 128.
  CHECK(t.set(1, 0, 19.0, 9.0));
  REQUIRE(t.sourcePoint(1, 0, sx, sy));
  CHECK(sx == 19.0);
  CHECK(sy == 9.0);
  CHECK((t.coordinates()(1, 0) & 0xffffu) == 18u);
  CHECK((t.fractions()(1, 0) & 0xffu) == 128u);
  // Within half a step of the border still rounds onto it; beyond is invalid.
  CHECK(t.set(2, 0, 19.0 + 0.4 / 128, -0.4 / 128));
  CHECK_FALSE(t.set(3, 0, 19.0 + 0.6 / 128, 1.0));
  CHECK_FALSE(t.set(4, 0, 1.0, -0.6 / 128));
  CHECK_FALSE(t.set(5, 0, std::nan(""), 1.0));
  CHECK_FALSE(t.set(6, 0, 1.0, std::numeric_limits<double>::infinity()));
  CHECK_FALSE(t.sourcePoint(5, 0, sx, sy));
  CHECK(t.validMask()(5, 0) == 0);
  CHECK(t.validCount() == 3);
  t.setInvalid(0, 0);
  CHECK(t.validCount() == 2);

  // Half steps round up (floor(128 s + 0.5)).
  CHECK(t.set(7, 0, 2.0 + 0.5 / 128, 1.0));
  REQUIRE(t.sourcePoint(7, 0, sx, sy));
  CHECK(sx == 2.0 + 1.0 / 128);

  // Random positions: every valid entry within 1/256 px of its exact position.
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(0.0, 19.0), v(0.0, 9.0);
  RemapTable r(Size{64, 64}, src);
  double worst = 0;
  for (int y = 0; y < 64; ++y)
    for (int x = 0; x < 64; ++x) {
      const double ex = u(rng), ey = v(rng);
      REQUIRE(r.set(x, y, ex, ey));
      REQUIRE(r.sourcePoint(x, y, sx, sy));
      worst = std::max({worst, std::abs(sx - ex), std::abs(sy - ey)});
    }
  CHECK(worst <= 1.0 / 256 + 1e-12);
}

TEST_CASE("RemapTable rejects empty outputs and sources smaller than the footprint") {
  using Catch::Matchers::Contains;
  CHECK_THROWS_WITH(RemapTable(Size{0, 5}, Size{10, 10}), Contains("output size must be positive"));
  CHECK_THROWS_WITH(RemapTable(Size{5, 5}, Size{1, 10}), Contains("source size"));
  CHECK_THROWS_AS(RemapTable(Size{5, 5}, Size{40000, 10}), f6d::InvalidArgument);
  Image<float> mx(4, 4, 0.f), my(3, 4, 0.f);
  CHECK_THROWS_WITH(RemapTable::fromMaps<float>(mx.view(), my.view(), Size{10, 10}),
                    Contains("sizes differ"));
}

TEST_CASE("scalar remap is the correctly rounded bilinear value at the quantised position") {
  std::mt19937 rng(11);
  const Size src_size{37, 23};
  const Image<std::uint8_t> src = randomImage(src_size.width, src_size.height, rng);
  const RemapTable t = randomTable(Size{61, 29}, src_size, rng);
  Image<std::uint8_t> out(61, 29);
  f6d::remap(t, src, out, 77, Isa::Scalar);
  int checked = 0;
  for (int y = 0; y < 29; ++y) {
    for (int x = 0; x < 61; ++x) {
      double sx, sy;
      if (!t.sourcePoint(x, y, sx, sy)) {
        CHECK(out(x, y) == 77);
        continue;
      }
      // Exact integer bilinear at the quantised position, rounded half up.
      const long qx = std::lround(sx * 128), qy = std::lround(sy * 128);
      const int x0 = std::min(static_cast<int>(qx / 128), src_size.width - 2);
      const int y0 = std::min(static_cast<int>(qy / 128), src_size.height - 2);
      const long fx = qx - 128L * x0, fy = qy - 128L * y0;
      const long sum = (128 - fx) * (128 - fy) * src(x0, y0) + fx * (128 - fy) * src(x0 + 1, y0) +
                       (128 - fx) * fy * src(x0, y0 + 1) + fx * fy * src(x0 + 1, y0 + 1);
      const long expected = (2 * sum + 16384) / 32768;  // floor(sum / 16384 + 1/2)
      REQUIRE(out(x, y) == expected);
      // Against the float bilinear at the same (quantised) position: rounding only.
      F6D_CHECK_NEAR(out(x, y), bilinear(src, sx, sy), 0.5 + 1e-9);
      ++checked;
    }
  }
  CHECK(checked > 61 * 29 / 2);
}

TEST_CASE("remap error against the float bilinear at the unquantised position is bounded") {
  // Bound of the file comment: 0.5 + (|dI/dx| + |dI/dy|) / 256 grey levels.
  std::mt19937 rng(5);
  const Size src_size{50, 40};
  const Image<std::uint8_t> src = randomImage(src_size.width, src_size.height, rng);
  std::uniform_real_distribution<double> ux(0.0, 49.0), uy(0.0, 39.0);
  const int n = 4000;
  RemapTable t(Size{n, 1}, src_size);
  std::vector<double> ex(n), ey(n);
  for (int i = 0; i < n; ++i) {
    ex[std::size_t(i)] = ux(rng);
    ey[std::size_t(i)] = uy(rng);
    REQUIRE(t.set(i, 0, ex[std::size_t(i)], ey[std::size_t(i)]));
  }
  Image<std::uint8_t> out(n, 1);
  f6d::remap(t, src, out);
  double worst = 0, worst_excess = -1;
  for (int i = 0; i < n; ++i) {
    const double sx = ex[std::size_t(i)], sy = ey[std::size_t(i)];
    const double e = std::abs(out(i, 0) - bilinear(src, sx, sy));
    const int x0 = std::min(static_cast<int>(sx), 48), y0 = std::min(static_cast<int>(sy), 38);
    const double gx = std::max(std::abs(src(x0 + 1, y0) - src(x0, y0)),
                               std::abs(src(x0 + 1, y0 + 1) - src(x0, y0 + 1)));
    const double gy = std::max(std::abs(src(x0, y0 + 1) - src(x0, y0)),
                               std::abs(src(x0 + 1, y0 + 1) - src(x0 + 1, y0)));
    worst = std::max(worst, e);
    worst_excess = std::max(worst_excess, e - (0.5 + (gx + gy) / 256.0));
  }
  INFO("max |remap - float bilinear| on random noise: " << worst);
  CHECK(worst_excess <= 1e-9);
  CHECK(worst <= 2.5);
}

namespace {

/// The usable instruction sets as a string, for INFO.
std::string isaNames() {
  std::string names;
  for (Isa i : f6d::usableIsas()) names += std::string(f6d::isaName(i)) + " ";
  return names + "(best: " + f6d::isaName(f6d::bestIsa()) + ")";
}

/// Number of pixels where a and b differ.
long countDiffering(const Image<std::uint8_t>& a, const Image<std::uint8_t>& b) {
  long diff = 0;
  for (int y = 0; y < a.height(); ++y)
    for (int x = 0; x < a.width(); ++x) diff += a(x, y) != b(x, y);
  return diff;
}

}  // namespace

TEST_CASE("the remap instruction sets are chosen at run time for the CPU") {
  INFO("usable: " << isaNames());
  const std::vector<Isa> isas = f6d::usableIsas();
  REQUIRE(isas.front() == Isa::Scalar);
  for (Isa i : f6d::kAllIsas) {
    const bool listed = std::find(isas.begin(), isas.end(), i) != isas.end();
    CHECK(listed == f6d::isaUsable(i));
  }
#if F6D_X86_64 && (defined(__GNUC__) || defined(__clang__))
  // Every kernel is compiled in, whatever -march says; the CPU decides which ones run.
  CHECK(f6d::isaCompiled(Isa::Sse2));
  CHECK(f6d::isaCompiled(Isa::Avx2));
  CHECK(f6d::isaCompiled(Isa::Avx512));
  CHECK(f6d::isaUsable(Isa::Sse2));
  CHECK(f6d::isaUsable(Isa::Avx2) == f6d::cpuSupportsIsa(Isa::Avx2));
  CHECK(f6d::isaUsable(Isa::Avx512) == f6d::cpuSupportsIsa(Isa::Avx512));
#endif
  CHECK(f6d::isaUsable(f6d::bestIsa()));
  // A table uses bestIsa() unless told otherwise.
  RemapTable t(Size{4, 4}, Size{8, 8});
  CHECK(t.isa() == f6d::bestIsa());
  CHECK(RemapTable().isa() == f6d::bestIsa());
  for (Isa i : isas) {
    t.setIsa(i);
    CHECK(t.isa() == i);
    CHECK(RemapTable(Size{4, 4}, Size{8, 8}, i).isa() == i);
  }
}

TEST_CASE("every usable remap Isa is bit-exact with the scalar reference") {
  const std::vector<Isa> isas = f6d::usableIsas();
  INFO("usable: " << isaNames());
  std::mt19937 rng(2024);
  // Widths around the vector sizes (8, 16, 32) and segment size (128), strides with padding.
  const std::vector<int> widths{1, 2, 7, 8, 9, 15, 16, 17, 31, 32, 33, 63, 127, 128, 129, 300};
  int cases = 0;
  for (int w : widths) {
    for (int pad : {0, 3, 64}) {
      const Size src_size{2 + static_cast<int>(rng() % 90), 2 + static_cast<int>(rng() % 40)};
      Image<std::uint8_t> src_img = randomImage(src_size.width, src_size.height, rng, pad);
      const f6d::ImageView<const std::uint8_t> src =
          src_img.view().roi(0, 0, src_size.width, src_size.height);
      RemapTable t = randomTable(Size{w, 5}, src_size, rng);
      const std::uint8_t fill = static_cast<std::uint8_t>(rng() & 255);
      Image<std::uint8_t> ref(w, 5), out(w, 5);
      f6d::remap(t, src, ref, fill, Isa::Scalar);
      for (Isa i : isas) {
        INFO("isa " << f6d::isaName(i) << " width " << w << " pad " << pad);
        out.fill(0x5a);
        f6d::remap(t, src, out, fill, i);
        for (int y = 0; y < 5; ++y)
          for (int x = 0; x < w; ++x) REQUIRE(out(x, y) == ref(x, y));
        // the same through the table's setting
        t.setIsa(i);
        out.fill(0xa5);
        f6d::remap(t, src, out, fill);
        CHECK(countDiffering(out, ref) == 0);
        ++cases;
      }
    }
  }
  CHECK(cases == static_cast<int>(widths.size() * 3 * isas.size()));
}

TEST_CASE("every usable remap Isa is bit-exact on a large smooth map (1628x400 from 1628x1236)") {
  std::mt19937 rng(3);
  const Size src_size{1628, 1236};
  Image<std::uint8_t> src = randomImage(src_size.width, src_size.height, rng);
  RemapTable t(Size{1628, 400}, src_size);
  for (int y = 0; y < 400; ++y)
    for (int x = 0; x < 1628; ++x) {
      // an equidistant-like radial map with invalid corners
      const double a = (x - 813.5) / 620.0, b = (y - 199.5) / 900.0;
      const double r = std::sqrt(a * a + b * b) + 1e-12;
      const double s = 900.0 * std::atan(r) / r;
      t.set(x, y, 813.5 + s * a, 617.5 + s * b);
    }
  CHECK(t.validCount() < std::size_t(1628) * 400);
  Image<std::uint8_t> ref(1628, 400), out(1628, 400);
  f6d::remap(t, src, ref, 0, Isa::Scalar);
  for (Isa i : f6d::usableIsas()) {
    out.fill(1);
    f6d::remap(t, src, out, 0, i);
    INFO("isa " << f6d::isaName(i));
    CHECK(countDiffering(out, ref) == 0);
  }
}

TEST_CASE("remap output is bit-exact for 1, 2, 3 and 7 threads with every usable Isa") {
  ThreadGuard guard;
  std::mt19937 rng(9);
  const Size src_size{300, 200};
  const Image<std::uint8_t> src = randomImage(src_size.width, src_size.height, rng);
  // 1000 x 603 output: enough pixels for 7 threads (one per 64 Ki pixels), a partial last block.
  const RemapTable t = randomTable(Size{1000, 603}, src_size, rng);
  f6d::setNumThreads(1);
  Image<std::uint8_t> ref(1000, 603);
  f6d::remap(t, src, ref, 9, Isa::Scalar);
  for (Isa i : f6d::usableIsas()) {
    for (int threads : {1, 2, 3, 7}) {
      // repeated: the block schedule differs from call to call
      for (int rep = 0; rep < 3; ++rep) {
        f6d::setNumThreads(threads);
        Image<std::uint8_t> out(1000, 603, 0);
        f6d::remap(t, src, out, 9, i);
        INFO("isa " << f6d::isaName(i) << " threads " << threads);
        CHECK(countDiffering(out, ref) == 0);
      }
    }
  }
}

TEST_CASE("remap falls back to the scalar kernel for strides beyond 16 bits, bit-exact") {
  std::mt19937 rng(4);
  const Size src_size{40, 3};
  Image<std::uint8_t> big = randomImage(40000, 3, rng);
  const f6d::ImageView<const std::uint8_t> src(big.data(), 40, 3, big.stride());
  REQUIRE(src.stride() > 32767);
  const RemapTable t = randomTable(Size{50, 4}, src_size, rng);
  Image<std::uint8_t> ref(50, 4), out(50, 4);
  f6d::remap(t, src, ref, 1, Isa::Scalar);
  for (Isa i : f6d::usableIsas()) {
    INFO("isa " << f6d::isaName(i));
    out.fill(0);
    f6d::remap(t, src, out, 1, i);
    CHECK(countDiffering(out, ref) == 0);
  }
}

TEST_CASE("RemapTable::fromMaps takes float maps like cv::remap") {
  Image<float> mx(3, 2), my(3, 2);
  mx(0, 0) = 1.25f, my(0, 0) = 0.5f;
  mx(1, 0) = -5.f, my(1, 0) = 0.f;
  mx(2, 0) = 2.f, my(2, 0) = std::nanf("");
  mx(0, 1) = 0.f, my(0, 1) = 0.f;
  mx(1, 1) = 3.f, my(1, 1) = 2.f;
  mx(2, 1) = 3.01f, my(2, 1) = 1.f;
  const RemapTable t = RemapTable::fromMaps<float>(mx.view(), my.view(), Size{4, 3});
  CHECK(t.valid(0, 0));
  CHECK_FALSE(t.valid(1, 0));
  CHECK_FALSE(t.valid(2, 0));
  CHECK(t.valid(0, 1));
  CHECK(t.valid(1, 1));
  CHECK_FALSE(t.valid(2, 1));
  Image<std::uint8_t> src(4, 3);
  for (int y = 0; y < 3; ++y)
    for (int x = 0; x < 4; ++x) src(x, y) = static_cast<std::uint8_t>(10 * x + 100 * y);
  Image<std::uint8_t> out(3, 2);
  f6d::remap(t, src, out, 255);
  CHECK(out(0, 0) == 63);  // 12.5 + 50 = 62.5 -> rounds up
  CHECK(out(1, 0) == 255);
  CHECK(out(0, 1) == 0);
  CHECK(out(1, 1) == 230);  // last column and row exactly
}

TEST_CASE("remap rejects mismatched images, overlap and unknown or unusable instruction sets") {
  using Catch::Matchers::Contains;
  std::mt19937 rng(1);
  RemapTable t = randomTable(Size{10, 10}, Size{20, 20}, rng);
  Image<std::uint8_t> src(20, 20, 0), dst(10, 10), wrong_src(21, 20, 0), wrong_dst(10, 11);
  CHECK_THROWS_WITH(f6d::remap(t, wrong_src, dst), Contains("source image is 21x20"));
  CHECK_THROWS_WITH(f6d::remap(t, src, wrong_dst), Contains("output image is 10x11"));
  CHECK_THROWS_WITH(f6d::remap(RemapTable(), src, dst), Contains("table is empty"));
  CHECK_THROWS_WITH(f6d::remap(t, src, src.view().roi(0, 0, 10, 10)), Contains("overlaps"));
  // Unknown names and values.
  CHECK_THROWS_AS(f6d::parseIsa("avx1024"), f6d::InvalidArgument);
  CHECK(f6d::parseIsa("avx2") == Isa::Avx2);
  const Isa unknown = static_cast<Isa>(17);
  CHECK_THROWS_AS(f6d::remap(t, src, dst, 0, unknown), f6d::InvalidArgument);
  CHECK_THROWS_AS(t.setIsa(unknown), f6d::InvalidArgument);
  CHECK_THROWS_AS(RemapTable(Size{4, 4}, Size{8, 8}, unknown), f6d::InvalidArgument);
  // Instruction sets this build or CPU cannot run (none on a CPU with AVX-512).
  const Isa before = t.isa();
  for (Isa i : f6d::kAllIsas) {
    if (f6d::isaUsable(i)) continue;
    INFO("isa " << f6d::isaName(i));
    CHECK_THROWS_AS(f6d::remap(t, src, dst, 0, i), f6d::InvalidArgument);
    CHECK_THROWS_AS(t.setIsa(i), f6d::InvalidArgument);
    CHECK_THROWS_AS(RemapTable(Size{4, 4}, Size{8, 8}, i), f6d::InvalidArgument);
  }
  CHECK(t.isa() == before);
}
