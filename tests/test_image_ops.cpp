// Image operations (convert, filter, pyramid, sample) against naive double-precision reference
// implementations on random images with fixed seeds.
#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "f6d/core/parallel.hpp"
#include "f6d/image/convert.hpp"
#include "f6d/image/filter.hpp"
#include "f6d/image/image.hpp"
#include "f6d/image/pyramid.hpp"
#include "f6d/image/sample.hpp"
#include "test_support.hpp"

using namespace f6d;
using f6d::test::randomImage;

namespace {

// --- reference implementations (deliberately simple, double precision) ---------------------

// Reflect-101 by repeated mirroring, the way the border is defined (not the closed form).
int refReflect(int i, int n) {
  if (n == 1) return 0;
  while (i < 0 || i >= n) {
    if (i < 0) i = -i;
    if (i >= n) i = 2 * (n - 1) - i;
  }
  return i;
}

template <typename T>
double at(const Image<T>& img, int x, int y) {
  return static_cast<double>(img(refReflect(x, img.width()), refReflect(y, img.height())));
}

template <typename T>
Image<double> refBox(const Image<T>& src, int r) {
  Image<double> out(src.width(), src.height());
  const double area = (2.0 * r + 1) * (2.0 * r + 1);
  for (int y = 0; y < src.height(); ++y)
    for (int x = 0; x < src.width(); ++x) {
      double s = 0;
      for (int j = -r; j <= r; ++j)
        for (int i = -r; i <= r; ++i) s += at(src, x + i, y + j);
      out(x, y) = s / area;
    }
  return out;
}

template <typename T>
Image<double> refGaussian(const Image<T>& src, double sigma) {
  const int r = static_cast<int>(std::ceil(3 * sigma));
  std::vector<double> g(2 * r + 1);
  double sum = 0;
  for (int i = -r; i <= r; ++i) sum += g[i + r] = std::exp(-(i * i) / (2 * sigma * sigma));
  for (double& v : g) v /= sum;
  Image<double> out(src.width(), src.height());
  for (int y = 0; y < src.height(); ++y)
    for (int x = 0; x < src.width(); ++x) {
      double s = 0;  // full 2D sum, not separable
      for (int j = -r; j <= r; ++j)
        for (int i = -r; i <= r; ++i) s += g[i + r] * g[j + r] * at(src, x + i, y + j);
      out(x, y) = s;
    }
  return out;
}

// 3x3 correlation with kernel k (row-major, k[j+1][i+1] weights src(x+i, y+j)).
template <typename T>
Image<double> ref3x3(const Image<T>& src, const double (&k)[3][3]) {
  Image<double> out(src.width(), src.height());
  for (int y = 0; y < src.height(); ++y)
    for (int x = 0; x < src.width(); ++x) {
      double s = 0;
      for (int j = -1; j <= 1; ++j)
        for (int i = -1; i <= 1; ++i) s += k[j + 1][i + 1] * at(src, x + i, y + j);
      out(x, y) = s;
    }
  return out;
}

constexpr double kSobelX[3][3] = {{-1, 0, 1}, {-2, 0, 2}, {-1, 0, 1}};
constexpr double kSobelY[3][3] = {{-1, -2, -1}, {0, 0, 0}, {1, 2, 1}};
constexpr double kScharrX[3][3] = {{-3, 0, 3}, {-10, 0, 10}, {-3, 0, 3}};
constexpr double kScharrY[3][3] = {{-3, -10, -3}, {0, 0, 0}, {3, 10, 3}};

template <typename T>
Image<double> refPyrDown(const Image<T>& src) {
  const double w[5] = {1, 4, 6, 4, 1};
  Image<double> out((src.width() + 1) / 2, (src.height() + 1) / 2);
  for (int y = 0; y < out.height(); ++y)
    for (int x = 0; x < out.width(); ++x) {
      double s = 0;
      for (int j = -2; j <= 2; ++j)
        for (int i = -2; i <= 2; ++i) s += w[i + 2] * w[j + 2] * at(src, 2 * x + i, 2 * y + j);
      out(x, y) = s / 256.0;
    }
  return out;
}

// Largest |a - b| over the image; NaN propagates to +inf so that it fails any tolerance.
template <typename A>
double maxAbsDiff(const Image<A>& a, const Image<double>& b) {
  REQUIRE(a.size() == b.size());
  double m = 0;
  for (int y = 0; y < a.height(); ++y)
    for (int x = 0; x < a.width(); ++x) {
      const double d = std::abs(static_cast<double>(a(x, y)) - b(x, y));
      m = d == d ? std::max(m, d) : std::numeric_limits<double>::infinity();
    }
  return m;
}

const std::vector<Size> kSizes = {{1, 1}, {1, 6}, {7, 1}, {2, 2}, {5, 3}, {37, 23}, {64, 9}};

}  // namespace

TEST_CASE("reflect101 matches repeated mirroring", "[image][filter]") {
  for (int n = 1; n <= 6; ++n)
    for (int i = -25; i <= 25; ++i) {
      INFO("n = " << n << ", i = " << i);
      CHECK(detail::reflect101(i, n) == refReflect(i, n));
    }
}

TEST_CASE("boxFilter matches a naive mean", "[image][filter]") {
  unsigned seed = 1;
  for (const Size s : kSizes)
    for (int r : {0, 1, 2, 3, 7, 13, 20}) {
      INFO(s.width << "x" << s.height << " radius " << r);
      const auto u8 = randomImage<std::uint8_t>(s.width, s.height, seed++);
      const auto ref = refBox(u8, r);
      Image<std::uint8_t> out8(s.width, s.height);
      boxFilter(u8, out8, r);
      // area is odd, so round(mean) has no ties: the uint8 result must be exact.
      bool exact = true;
      for (int y = 0; y < s.height; ++y)
        for (int x = 0; x < s.width; ++x)
          exact = exact && out8(x, y) == static_cast<int>(std::floor(ref(x, y) + 0.5));
      CHECK(exact);
      Image<float> outf(s.width, s.height);
      boxFilter(u8, outf, r);
      CHECK(maxAbsDiff(outf, ref) <= 1e-4);

      const auto f = randomImage<float>(s.width, s.height, seed++);
      boxFilter(f, outf, r);
      CHECK(maxAbsDiff(outf, refBox(f, r)) <= 1e-5);
    }
}

TEST_CASE("gaussianFilter matches a naive 2D convolution", "[image][filter]") {
  unsigned seed = 100;
  for (const Size s : kSizes)
    for (double sigma : {0.3, 0.8, 1.0, 1.7, 4.0}) {
      INFO(s.width << "x" << s.height << " sigma " << sigma);
      const auto u8 = randomImage<std::uint8_t>(s.width, s.height, seed++);
      const auto ref = refGaussian(u8, sigma);
      Image<float> outf(s.width, s.height);
      gaussianFilter(u8, outf, sigma);
      CHECK(maxAbsDiff(outf, ref) <= 2e-4);
      Image<std::uint8_t> out8(s.width, s.height);
      gaussianFilter(u8, out8, sigma);
      // float accumulation: a value within 2e-4 of a .5 tie may round either way.
      CHECK(maxAbsDiff(out8, ref) <= 0.5 + 2e-4);

      const auto f = randomImage<float>(s.width, s.height, seed++);
      gaussianFilter(f, outf, sigma);
      CHECK(maxAbsDiff(outf, refGaussian(f, sigma)) <= 2e-6);
    }
}

TEST_CASE("gaussianFilter of a constant is that constant", "[image][filter]") {
  for (double sigma : {0.5, 1.0, 2.5, 9.0}) {
    Image<std::uint8_t> c8(40, 13, 77), o8(40, 13);
    gaussianFilter(c8, o8, sigma);
    bool all = true;
    for (int y = 0; y < 13; ++y)
      for (int x = 0; x < 40; ++x) all = all && o8(x, y) == 77;
    CHECK(all);
    Image<float> cf(40, 13, 3.25f), of(40, 13);
    gaussianFilter(cf, of, sigma);
    double m = 0;
    for (int y = 0; y < 13; ++y)
      for (int x = 0; x < 40; ++x) m = std::max(m, std::abs(of(x, y) - 3.25));
    F6D_CHECK_NEAR(m, 0.0, 3.25 * 4e-6);
  }
}

TEST_CASE("sobel and scharr match naive 3x3 correlations", "[image][filter]") {
  unsigned seed = 200;
  for (const Size s : kSizes) {
    INFO(s.width << "x" << s.height);
    const auto u8 = randomImage<std::uint8_t>(s.width, s.height, seed++);
    const auto f = randomImage<float>(s.width, s.height, seed++);
    Image<std::int16_t> gx(s.width, s.height), gy(s.width, s.height);
    Image<float> fx(s.width, s.height), fy(s.width, s.height);

    sobel(u8, gx, gy);
    CHECK(maxAbsDiff(gx, ref3x3(u8, kSobelX)) == 0);
    CHECK(maxAbsDiff(gy, ref3x3(u8, kSobelY)) == 0);
    sobel(u8, fx, fy);
    CHECK(maxAbsDiff(fx, ref3x3(u8, kSobelX)) == 0);
    CHECK(maxAbsDiff(fy, ref3x3(u8, kSobelY)) == 0);
    sobel(f, fx, fy);
    CHECK(maxAbsDiff(fx, ref3x3(f, kSobelX)) <= 1e-5);
    CHECK(maxAbsDiff(fy, ref3x3(f, kSobelY)) <= 1e-5);

    scharr(u8, gx, gy);
    CHECK(maxAbsDiff(gx, ref3x3(u8, kScharrX)) == 0);
    CHECK(maxAbsDiff(gy, ref3x3(u8, kScharrY)) == 0);
    scharr(u8, fx, fy);
    CHECK(maxAbsDiff(fx, ref3x3(u8, kScharrX)) == 0);
    CHECK(maxAbsDiff(fy, ref3x3(u8, kScharrY)) == 0);
    scharr(f, fx, fy);
    CHECK(maxAbsDiff(fx, ref3x3(f, kScharrX)) <= 1e-5);
    CHECK(maxAbsDiff(fy, ref3x3(f, kScharrY)) <= 1e-5);
  }
}

TEST_CASE("gradients of linear ramps are exact in the interior", "[image][filter]") {
  const int w = 21, h = 11;
  Image<std::uint8_t> ramp8(w, h);
  Image<float> rampf(w, h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      ramp8(x, y) = static_cast<std::uint8_t>(3 * x + 5 * y);
      rampf(x, y) = 0.25f * x - 0.5f * y + 7.f;
    }
  Image<std::int16_t> gx(w, h), gy(w, h);
  Image<float> fx(w, h), fy(w, h);
  int bad = 0;
  sobel(ramp8, gx, gy);
  for (int y = 1; y < h - 1; ++y)
    for (int x = 1; x < w - 1; ++x)
      bad += gx(x, y) != 3 * kSobelScale || gy(x, y) != 5 * kSobelScale;
  scharr(ramp8, gx, gy);
  for (int y = 1; y < h - 1; ++y)
    for (int x = 1; x < w - 1; ++x)
      bad += gx(x, y) != 3 * kScharrScale || gy(x, y) != 5 * kScharrScale;
  sobel(rampf, fx, fy);
  for (int y = 1; y < h - 1; ++y)
    for (int x = 1; x < w - 1; ++x) bad += fx(x, y) != 0.25f * 8 || fy(x, y) != -0.5f * 8;
  scharr(rampf, fx, fy);
  for (int y = 1; y < h - 1; ++y)
    for (int x = 1; x < w - 1; ++x) bad += fx(x, y) != 0.25f * 32 || fy(x, y) != -0.5f * 32;
  CHECK(bad == 0);
  // Reflect-101 mirrors the ramp at the border, so the derivative across it vanishes there.
  sobel(ramp8, gx, gy);
  CHECK(gx(0, 5) == 0);
  CHECK(gx(w - 1, 5) == 0);
  CHECK(gy(5, 0) == 0);
  CHECK(gy(5, h - 1) == 0);
}

TEST_CASE("pyrDown sizes and values match a naive 5x5 binomial", "[image][pyramid]") {
  unsigned seed = 300;
  for (int w : {1, 2, 3, 4, 5, 8, 9, 33})
    for (int h : {1, 2, 3, 6, 7}) {
      INFO(w << "x" << h);
      CHECK(pyrDownSize({w, h}) == Size{(w + 1) / 2, (h + 1) / 2});
      const auto u8 = randomImage<std::uint8_t>(w, h, seed++);
      const auto ref = refPyrDown(u8);
      Image<std::uint8_t> o8(pyrDownSize(u8.size()));
      pyrDown(u8, o8);
      bool exact = true;  // integer sum, (s + 128) >> 8 == floor(s / 256 + 0.5)
      for (int y = 0; y < o8.height(); ++y)
        for (int x = 0; x < o8.width(); ++x)
          exact = exact && o8(x, y) == static_cast<int>(std::floor(ref(x, y) + 0.5));
      CHECK(exact);
      const auto f = randomImage<float>(w, h, seed++);
      Image<float> of(pyrDownSize(f.size()));
      pyrDown(f, of);
      CHECK(maxAbsDiff(of, refPyrDown(f)) <= 1e-6);
    }
  Image<std::uint8_t> src(10, 10, 0), wrong(4, 5);
  CHECK_THROWS_AS(pyrDown(src, wrong), InvalidArgument);
}

TEST_CASE("GaussianPyramid levels, values and storage reuse", "[image][pyramid]") {
  const auto img = randomImage<std::uint8_t>(101, 37, 7);
  GaussianPyramid<std::uint8_t> pyr;
  CHECK(pyr.levels() == 0);
  CHECK_THROWS_AS(pyr.build(img, 0), InvalidArgument);
  pyr.build(img, 4);
  REQUIRE(pyr.levels() == 4);
  CHECK(pyr.level(0).size() == Size{101, 37});
  CHECK(pyr.level(1).size() == Size{51, 19});
  CHECK(pyr.level(2).size() == Size{26, 10});
  CHECK(pyr.level(3).size() == Size{13, 5});
  CHECK_THROWS_AS(pyr.level(4), InvalidArgument);
  CHECK_THROWS_AS(pyr.level(-1), InvalidArgument);
  Image<std::uint8_t> expect(img);
  for (int l = 0; l < 4; ++l) {
    if (l > 0) {
      Image<std::uint8_t> next(pyrDownSize(expect.size()));
      pyrDown(expect, next);
      expect = next;
    }
    bool same = true;
    for (int y = 0; y < expect.height(); ++y)
      for (int x = 0; x < expect.width(); ++x) same = same && pyr.level(l)(x, y) == expect(x, y);
    CHECK(same);
  }
  // Second frame of the same size: same memory, new content.
  std::vector<const std::uint8_t*> ptrs;
  for (int l = 0; l < 4; ++l) ptrs.push_back(pyr.level(l).data());
  const auto img2 = randomImage<std::uint8_t>(101, 37, 8);
  pyr.build(img2.view(), 3);
  CHECK(pyr.levels() == 3);
  for (int l = 0; l < 3; ++l) CHECK(pyr.level(l).data() == ptrs[static_cast<std::size_t>(l)]);
  CHECK(pyr.level(0)(50, 20) == img2(50, 20));
  pyr.build(img2.view(), 4);
  CHECK(pyr.level(3).data() == ptrs[3]);

  GaussianPyramid<float> pf;
  const auto f = randomImage<float>(16, 16, 9);
  pf.build(f, 6);
  CHECK(pf.level(5).size() == Size{1, 1});
  CHECK(GaussianPyramid<float>::scale(3) == 0.125);
}

TEST_CASE("sampleBilinear is exact on affine images and matches a naive reference",
          "[image][sample]") {
  const int w = 17, h = 9;
  Image<float> aff(w, h);
  Image<std::uint8_t> aff8(w, h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      aff(x, y) = 0.5f * x - 0.25f * y + 3.f;
      aff8(x, y) = static_cast<std::uint8_t>(2 * x + 3 * y);
    }
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> ux(0.f, w - 1.f), uy(0.f, h - 1.f);
  std::vector<std::pair<float, float>> pts = {
      {0, 0}, {w - 1.f, h - 1.f}, {w - 1.f, 0}, {0, h - 1.f}, {3.5f, h - 1.f}};
  for (int i = 0; i < 500; ++i) pts.emplace_back(ux(rng), uy(rng));
  double worst = 0, worstGrad = 0;
  for (auto [x, y] : pts) {
    const double truth = 0.5 * x - 0.25 * y + 3.0;
    worst = std::max(worst, std::abs(sampleBilinear(aff, x, y) - truth));
    const BilinearSample s = sampleBilinearWithGradient(aff.view(), x, y);
    worst = std::max(worst, std::abs(s.value - truth));
    worstGrad = std::max({worstGrad, std::abs(s.dx - 0.5), std::abs(s.dy + 0.25)});
    worst = std::max(worst, std::abs(sampleBilinear(aff8, x, y) - (2.0 * x + 3.0 * y)));
  }
  F6D_CHECK_NEAR(worst, 0.0, 2e-5);
  F6D_CHECK_NEAR(worstGrad, 0.0, 1e-5);
  // Dyadic positions on an integer image: bit exact.
  CHECK(sampleBilinear(aff8, 2.25f, 3.5f) == 2 * 2.25f + 3 * 3.5f);

  // Random image against a double-precision reference with floor/ceil.
  const auto img = randomImage<std::uint8_t>(w, h, 11);
  double worstRandom = 0;
  for (auto [x, y] : pts) {
    const int x0 = static_cast<int>(std::floor(x)), y0 = static_cast<int>(std::floor(y));
    const int x1 = std::min(x0 + 1, w - 1), y1 = std::min(y0 + 1, h - 1);
    const double fx = x - x0, fy = y - y0;
    const double ref = (1 - fy) * ((1 - fx) * img(x0, y0) + fx * img(x1, y0)) +
                       fy * ((1 - fx) * img(x0, y1) + fx * img(x1, y1));
    worstRandom = std::max(worstRandom, std::abs(sampleBilinear(img, x, y) - ref));
  }
  F6D_CHECK_NEAR(worstRandom, 0.0, 1e-4);

  float v = -1;
  CHECK(sampleBilinearChecked(aff, w - 1.f, h - 1.f, v));
  CHECK(v == aff(w - 1, h - 1));
  v = -1;
  CHECK_FALSE(sampleBilinearChecked(aff, -0.001f, 2.f, v));
  CHECK_FALSE(sampleBilinearChecked(aff, 2.f, h - 0.999f, v));
  CHECK_FALSE(sampleBilinearChecked(aff, std::nanf(""), 2.f, v));
  CHECK_FALSE(sampleBilinearChecked(aff, 2.f, std::numeric_limits<float>::infinity(), v));
  CHECK(v == -1);
  BilinearSample s;
  CHECK_FALSE(sampleBilinearWithGradientChecked(aff, 1.f, -1.f, s));
  CHECK(sampleBilinearWithGradientChecked(aff, 1.f, 1.f, s));
  CHECK(s.value == aff(1, 1));
  CHECK_FALSE(sampleBilinearChecked(Image<float>(), 0.f, 0.f, v));
  // One-pixel-wide image.
  Image<float> col(1, 3);
  col(0, 0) = 1;
  col(0, 1) = 2;
  col(0, 2) = 4;
  CHECK(sampleBilinear(col, 0.f, 1.5f) == 3.f);
}

TEST_CASE("rgbToGray reproduces BT.601 fixed-point values", "[image][convert]") {
  Image<Rgb8> rgb(8, 1);
  rgb(0, 0) = {255, 0, 0};
  rgb(1, 0) = {0, 255, 0};
  rgb(2, 0) = {0, 0, 255};
  rgb(3, 0) = {255, 255, 255};
  rgb(4, 0) = {10, 200, 30};
  rgb(5, 0) = {17, 17, 17};
  rgb(6, 0) = {0, 0, 250};  // 14-bit weights would give 29
  rgb(7, 0) = {0, 5, 119};  // 14-bit weights would give 17
  Image<std::uint8_t> g(8, 1);
  rgbToGray(rgb, g);
  // (9798 R + 19235 G + 3735 B + 2^14) >> 15, the values OpenCV 4.6 cvtColor(RGB2GRAY) gives.
  CHECK(g(0, 0) == 76);
  CHECK(g(1, 0) == 150);
  CHECK(g(2, 0) == 29);
  CHECK(g(3, 0) == 255);
  CHECK(g(4, 0) == 124);
  CHECK(g(5, 0) == 17);
  CHECK(g(6, 0) == 28);
  CHECK(g(7, 0) == 16);
  // Every gray value maps to itself (the weights sum to 2^15).
  Image<Rgb8> grays(256, 1);
  for (int v = 0; v < 256; ++v) grays(v, 0) = {std::uint8_t(v), std::uint8_t(v), std::uint8_t(v)};
  Image<std::uint8_t> gg(256, 1);
  rgbToGray(grays, gg);
  bool identity = true;
  for (int v = 0; v < 256; ++v) identity = identity && gg(v, 0) == v;
  CHECK(identity);

  Image<Rgb16> rgb16(4, 1);
  rgb16(0, 0) = {65535, 0, 0};
  rgb16(1, 0) = {1000, 1000, 1000};
  rgb16(2, 0) = {0, 65535, 0};
  rgb16(3, 0) = {0, 0, 65535};
  Image<std::uint16_t> g16(4, 1);
  rgbToGray(rgb16, g16);
  CHECK(g16(0, 0) == 19596);  // values from OpenCV 4.6 cvtColor(RGB2GRAY) on CV_16UC3
  CHECK(g16(1, 0) == 1000);
  CHECK(g16(2, 0) == 38469);
  CHECK(g16(3, 0) == 7470);

  Image<Rgb<float>> rgbf(1, 1);
  rgbf(0, 0) = {1.f, 0.5f, 0.25f};
  Image<float> gf(1, 1);
  rgbToGray(rgbf, gf);
  F6D_CHECK_NEAR(gf(0, 0), 0.299 + 0.5 * 0.587 + 0.25 * 0.114, 1e-6);
  CHECK_THROWS_AS(rgbToGray(rgb, g.view().roi(0, 0, 1, 1)), InvalidArgument);
  CHECK_THROWS_AS(rgbToGray(rgb, Image<std::uint8_t>(5, 1)), InvalidArgument);
}

TEST_CASE("convert rounds and saturates", "[image][convert]") {
  Image<float> f(8, 1);
  const float vals[8] = {-3.7f, 300.f, 2.5f, 1.49f, 254.6f, std::nanf(""), -0.5f, 0.5f};
  for (int x = 0; x < 8; ++x) f(x, 0) = vals[x];
  Image<std::uint8_t> u(8, 1);
  convert(f, u);
  const int expect8[8] = {0, 255, 3, 1, 255, 0, 0, 1};
  for (int x = 0; x < 8; ++x) CHECK(u(x, 0) == expect8[x]);
  Image<std::int16_t> s(8, 1);
  convert(f.view(), s, 100.0, 0.0);
  const int expect16[8] = {-370, 30000, 250, 149, 25460, 0, -50, 50};
  for (int x = 0; x < 8; ++x) CHECK(s(x, 0) == expect16[x]);
  convert<float, std::int16_t>(f, s, 1.0, -2.0);
  CHECK(s(2, 0) == 1);   // 0.5 -> away from zero
  CHECK(s(6, 0) == -3);  // -2.5 -> away from zero
  CHECK(s(1, 0) == 298);

  Image<std::uint16_t> w(3, 1);
  w(0, 0) = 0;
  w(1, 0) = 65535;
  w(2, 0) = 32896;
  convert(w, u.view().roi(0, 0, 3, 1), 1.0 / 257.0);
  CHECK(u(0, 0) == 0);
  CHECK(u(1, 0) == 255);
  CHECK(u(2, 0) == 128);
  Image<float> back(3, 1);
  convert(u.view().roi(0, 0, 3, 1), back, 0.5, 1.0);
  CHECK(back(1, 0) == 128.5f);
  CHECK_THROWS_AS(convert(w, u), InvalidArgument);
  // In place, same element size.
  convert(f, f, 2.0);
  CHECK(f(2, 0) == 5.f);
}

TEST_CASE("ROI views with stride != width work as inputs and outputs", "[image][filter]") {
  const auto big = randomImage<std::uint8_t>(80, 40, 21);
  const auto in = big.roi(7, 5, 33, 21);  // stride 128 (aligned), width 33
  REQUIRE(in.stride() != in.width());
  const Image<std::uint8_t> compact(in);  // same pixels, own storage

  auto check = [&](auto&& run, auto sentinel, auto tag) {
    using T = decltype(tag);
    Image<T> outBig(70, 50, sentinel);
    auto outRoi = outBig.roi(11, 13, 33, 21);
    Image<T> outCompact(33, 21);
    run(in, outRoi);
    run(compact.view(), outCompact.view());
    bool same = true, untouched = true;
    for (int y = 0; y < outBig.height(); ++y)
      for (int x = 0; x < outBig.width(); ++x) {
        const bool inside = x >= 11 && x < 44 && y >= 13 && y < 34;
        if (inside)
          same = same && outBig(x, y) == outCompact(x - 11, y - 13);
        else
          untouched = untouched && outBig(x, y) == sentinel;
      }
    CHECK(same);
    CHECK(untouched);
  };
  check([](auto s, auto d) { boxFilter(s, d, 2); }, std::uint8_t{99}, std::uint8_t{});
  check([](auto s, auto d) { gaussianFilter(s, d, 1.2); }, 5.f, float{});
  check(
      [](auto s, auto d) {
        Image<std::int16_t> dy(s.width(), s.height());
        sobel(s, d, dy);
      },
      std::int16_t{-7}, std::int16_t{});
  check(
      [](auto s, auto d) {
        Image<std::int16_t> dx(s.width(), s.height());
        scharr(s, dx, d);
      },
      std::int16_t{-7}, std::int16_t{});
  check([](auto s, auto d) { convert(s, d, 2.0, 1.0); }, 5.f, float{});

  // pyrDown into a ROI.
  Image<std::uint8_t> pbig(40, 40, 1);
  auto proi = pbig.roi(3, 4, 17, 11);
  pyrDown(in, proi);
  Image<std::uint8_t> pc(17, 11);
  pyrDown(compact, pc);
  bool same = true;
  for (int y = 0; y < 11; ++y)
    for (int x = 0; x < 17; ++x) same = same && proi(x, y) == pc(x, y);
  CHECK(same);
  CHECK(pbig(2, 4) == 1);
  CHECK(pbig(20, 4) == 1);
  CHECK(pbig(3, 15) == 1);
}

TEST_CASE("filters reject bad sizes, overlap and parameters with a clear message",
          "[image][filter]") {
  Image<std::uint8_t> a(10, 8, 0), b(9, 8);
  Image<float> f(10, 8), g(10, 7);
  Image<std::int16_t> dx(10, 8), dy(10, 9);
  CHECK_THROWS_AS(boxFilter(a, b, 1), InvalidArgument);
  CHECK_THROWS_WITH(boxFilter(a, b, 1), Catch::Contains("boxFilter") && Catch::Contains("10x8") &&
                                            Catch::Contains("9x8"));
  CHECK_THROWS_AS(boxFilter(a, f, -1), InvalidArgument);
  CHECK_THROWS_AS(gaussianFilter(f, g, 1.0), InvalidArgument);
  CHECK_THROWS_WITH(gaussianFilter(f, g, 1.0), Catch::Contains("gaussianFilter"));
  CHECK_THROWS_AS(gaussianFilter(a, f, 0.0), InvalidArgument);
  CHECK_THROWS_AS(gaussianFilter(a, f, std::nan("")), InvalidArgument);
  CHECK_THROWS_AS(gaussianFilter(a, f, -1.0), InvalidArgument);
  CHECK_THROWS_WITH(sobel(a, dx, dy), Catch::Contains("sobel") && Catch::Contains("10x9"));
  CHECK_THROWS_AS(scharr(a, dy, dx), InvalidArgument);
  CHECK_THROWS_AS(boxFilter(Image<float>(), Image<float>(), 1), InvalidArgument);
  // In place (or overlapping) is refused.
  CHECK_THROWS_WITH(gaussianFilter(f, f, 1.0), Catch::Contains("overlaps"));
  Image<std::uint8_t> pair(20, 8, 0);
  CHECK_THROWS_WITH(boxFilter(pair.roi(0, 0, 10, 8), pair.roi(5, 0, 10, 8), 1),
                    Catch::Contains("overlaps"));
  CHECK_THROWS_AS(boxFilter(pair.roi(0, 0, 10, 8), pair.roi(9, 0, 10, 8), 1), InvalidArgument);
  // Side by side in one image: no shared pixel, accepted.
  boxFilter(pair.roi(0, 0, 10, 8), pair.roi(10, 0, 10, 8), 1);
  CHECK(detail::overlaps(pair.roi(0, 0, 10, 8), pair.roi(10, 0, 10, 8)) == false);
  CHECK(detail::overlaps(pair.roi(0, 0, 10, 4), pair.roi(0, 4, 10, 4)) == false);
  CHECK(detail::overlaps(pair.roi(0, 0, 10, 5), pair.roi(0, 4, 10, 4)) == true);
  CHECK(detail::overlaps(pair.roi(12, 0, 1, 8), pair.roi(3, 3, 10, 1)) == true);
  CHECK_THROWS_AS(sobel(f, f, g), InvalidArgument);
}

TEST_CASE("results do not depend on the thread count", "[image][filter][pyramid]") {
  const auto img = randomImage<std::uint8_t>(200, 1500, 31);
  const auto imgf = randomImage<float>(200, 1500, 32);
  const int saved = numThreads();
  auto runAll = [&]() {
    std::vector<Image<float>> out;
    Image<std::uint8_t> b8(200, 1500), g8(200, 1500), p8(100, 750);
    Image<float> bf(200, 1500), gf(200, 1500), pf(100, 750);
    Image<std::int16_t> sx(200, 1500), sy(200, 1500);
    boxFilter(img, b8, 3);
    boxFilter(imgf, bf, 15);
    gaussianFilter(img, g8, 1.5);
    gaussianFilter(imgf, gf, 2.0);
    scharr(img, sx, sy);
    pyrDown(img, p8);
    pyrDown(imgf, pf);
    for (const auto* u : {&b8, &g8, &p8}) {
      Image<float> c(u->size());
      convert(*u, c);
      out.push_back(c);
    }
    Image<float> c(sx.size());
    convert(sx, c);
    out.push_back(c);
    out.push_back(bf);
    out.push_back(gf);
    out.push_back(pf);
    return out;
  };
  setNumThreads(1);
  const auto one = runAll();
  setNumThreads(5);
  const auto five = runAll();
  setNumThreads(saved);
  REQUIRE(one.size() == five.size());
  for (std::size_t i = 0; i < one.size(); ++i) {
    bool identical = true;
    for (int y = 0; y < one[i].height(); ++y)
      identical = identical &&
                  std::memcmp(one[i].row(y), five[i].row(y), sizeof(float) * one[i].width()) == 0;
    INFO("output " << i);
    CHECK(identical);
  }
}
