// Matching-cost policies: census descriptors against a brute-force reference, cost rows of
// every compiled ISA against the scalar reference (bit-exact, random input and random per-column
// layouts), the SGM kernels directly, mutual information learning an intensity mapping, and a
// Middlebury smoke test of the whole matcher.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
#include <type_traits>
#include <vector>

#include "f6d/core/parallel.hpp"
#include "f6d/stereo/cost/census.hpp"
#include "f6d/stereo/cost/census_gradient.hpp"
#include "f6d/stereo/cost/disparity_prior.hpp"
#include "f6d/stereo/cost/mutual_information.hpp"
#include "f6d/stereo/cost/sheared_census.hpp"
#include "f6d/stereo/detail/sgm_kernels.hpp"
#include "f6d/stereo/eval.hpp"
#include "f6d/stereo/sgm.hpp"
#include "test_sgm_scenes.hpp"
#include "test_support.hpp"
#if __has_include("f6d/io/image_io.hpp")
#include "f6d/io/image_io.hpp"
#define F6D_TEST_HAVE_IO 1
#endif

using namespace f6d;
using namespace f6d::stereo;

static_assert(checkMatchingCost<CensusCost>());
static_assert(checkMatchingCost<CensusGradientCost>());
static_assert(checkMatchingCost<ShearedCensusCost>());
static_assert(checkMatchingCost<DisparityPriorCost<CensusCost>>());
static_assert(checkMatchingCost<MutualInformationCost>());
static_assert(kIsHierarchicalCost<MutualInformationCost>);
static_assert(!kIsHierarchicalCost<CensusCost>);

namespace {

Image<std::uint8_t> randomImage(int w, int h, std::mt19937& rng) {
  Image<std::uint8_t> img(w, h);
  std::uniform_int_distribution<int> u(0, 255);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) img(x, y) = std::uint8_t(u(rng));
  return img;
}

/// A layout with random per-column spans (as the matcher builds them).
struct TestLayout {
  std::vector<std::int32_t> sb, se, vb, ve;
  std::vector<std::int64_t> off;
  CostRowLayout L;
  TestLayout(int w, int d_base, int dp, std::mt19937& rng) {
    sb.resize(std::size_t(w));
    se.resize(std::size_t(w));
    vb.resize(std::size_t(w));
    ve.resize(std::size_t(w));
    off.resize(std::size_t(w));
    std::uniform_int_distribution<int> u(0, dp - 1);
    std::int64_t o = 0;
    for (int x = 0; x < w; ++x) {
      int a = u(rng), b = u(rng);
      if (a > b) std::swap(a, b);
      const auto i = std::size_t(x);
      // valid: disparities whose right pixel is inside the image
      a = std::max(a, x - (w - 1) - d_base);
      b = std::min(b + 1, x + 1 - d_base);
      if (b <= a) {
        sb[i] = se[i] = vb[i] = ve[i] = 0;
      } else {
        vb[i] = a;
        ve[i] = b;
        sb[i] = a / kCostChunk * kCostChunk;
        se[i] = (b + kCostChunk - 1) / kCostChunk * kCostChunk;
      }
      off[i] = o;
      o += se[i] - sb[i];
    }
    L.width = w;
    L.d_base = d_base;
    L.span_begin = sb.data();
    L.span_end = se.data();
    L.valid_begin = vb.data();
    L.valid_end = ve.data();
    L.offset = off.data();
    L.row_size = std::max<std::int64_t>(o, kCostChunk);
  }
};

template <class Cost>
void checkCostRowsAgree(Cost& cost, unsigned seed) {
  std::mt19937 rng(seed);
  const int w = 157, h = 9;
  const auto l = randomImage(w, h, rng), r = randomImage(w, h, rng);
  cost.prepare(l, r);
  for (int d_base : {0, -13, 5}) {
    TestLayout t(w, d_base, 192, rng);
    AlignedBuffer<std::uint8_t> a{std::size_t(t.L.row_size)}, b{std::size_t(t.L.row_size)};
    for (int y = 0; y < h; ++y) {
      cost.template costRowIsa<Isa::Scalar>(y, t.L, a.data());
      for (int x = 0; x < w; ++x)
        for (int k = t.vb[std::size_t(x)]; k < t.ve[std::size_t(x)]; ++k)
          REQUIRE(int(a[std::size_t(t.off[std::size_t(x)] + k - t.sb[std::size_t(x)])]) <=
                  cost.maxCost());
      if (isaUsable(Isa::Sse2)) {
        std::fill(b.data(), b.data() + t.L.row_size, std::uint8_t(0xA5));
        cost.template costRowIsa<Isa::Sse2>(y, t.L, b.data());
        REQUIRE(std::equal(a.data(), a.data() + t.L.row_size, b.data()));
      }
      if (isaUsable(Isa::Avx2)) {
        cost.template costRowIsa<Isa::Avx2>(y, t.L, b.data());
        REQUIRE(std::equal(a.data(), a.data() + t.L.row_size, b.data()));
      }
      if (isaUsable(Isa::Avx512)) {
        cost.template costRowIsa<Isa::Avx512>(y, t.L, b.data());
        REQUIRE(std::equal(a.data(), a.data() + t.L.row_size, b.data()));
      }
    }
  }
}

}  // namespace

TEST_CASE("Census descriptors match a brute-force transform", "[stereo][cost]") {
  std::mt19937 rng(3);
  const auto img = randomImage(37, 23, rng);
  for (CensusMode mode : {CensusMode::Full, CensusMode::CenterSymmetric, CensusMode::Mean}) {
    // window (samples) and sample spacing (sparse census)
    for (auto [ww, wh, sx, sy] :
         {std::array{9, 7, 1, 1}, std::array{5, 5, 1, 1}, std::array{3, 1, 1, 1},
          std::array{7, 9, 1, 1}, std::array{5, 5, 2, 2}, std::array{7, 3, 1, 3},
          std::array{3, 5, 3, 1}, std::array{3, 3, 1, 12}}) {
      CensusParams p;
      p.window_width = ww;
      p.window_height = wh;
      p.step_x = sx;
      p.step_y = sy;
      p.mode = mode;
      INFO("window " << ww << "x" << wh << " step " << sx << "x" << sy << " mode " << int(mode));
      Image<std::uint64_t> desc, sheared;
      Image<std::uint8_t> pad;
      censusTransform(img, p, desc, pad);
      // The sheared transform with a zero field is the plain one, bit for bit.
      Image<float> zero(img.width(), img.height(), 0.f);
      // Non-finite gradients count as zero.
      zero(3, 4) = std::numeric_limits<float>::quiet_NaN();
      zero(5, 6) = std::numeric_limits<float>::infinity();
      shearedCensusTransform(img, p, zero.view(), zero.view(), sheared);
      auto at = [&](int x, int y) {
        return int(img(std::clamp(x, 0, img.width() - 1), std::clamp(y, 0, img.height() - 1)));
      };
      const int rx = ww / 2 * sx, ry = wh / 2 * sy;
      for (int y = 0; y < img.height(); ++y)
        for (int x = 0; x < img.width(); ++x) {
          std::uint64_t ref = 0;
          int mean = 0;
          if (mode == CensusMode::Mean) {
            int sum = 0;
            for (int dy = -ry; dy <= ry; dy += sy)
              for (int dx = -rx; dx <= rx; dx += sx) sum += at(x + dx, y + dy);
            mean = (sum + ww * wh / 2) / (ww * wh);
          }
          for (int dy = -ry; dy <= ry; dy += sy)
            for (int dx = -rx; dx <= rx; dx += sx) {
              const bool before = dy < 0 || (dy == 0 && dx < 0);
              if (mode == CensusMode::Full && dx == 0 && dy == 0) continue;
              if (mode == CensusMode::CenterSymmetric && !before) continue;
              bool bit;
              if (mode == CensusMode::Full)
                bit = at(x + dx, y + dy) < at(x, y);
              else if (mode == CensusMode::Mean)
                bit = at(x + dx, y + dy) < mean;
              else
                bit = at(x + dx, y + dy) < at(x - dx, y - dy);
              ref = (ref << 1) | (bit ? 1u : 0u);
            }
          REQUIRE(desc(x, y) == ref);
          REQUIRE(sheared(x, y) == ref);
        }
    }
  }
  {
    // Bad sample spacing and windows too wide with it.
    CensusParams p;
    p.step_x = 0;
    CHECK_THROWS_AS(p.validate(), InvalidArgument);
    p.step_x = 4;  // 9 samples 4 apart span 33 > 31 columns
    CHECK_THROWS_WITH(p.validate(), Catch::Contains("larger than 31x31"));
  }
  // Reversed, padded layout of the right descriptors.
  CensusParams p;
  Image<std::uint64_t> fwd, rev;
  Image<std::uint8_t> pad;
  censusTransform(img, p, fwd, pad);
  censusTransform(img, p, rev, pad, 4);
  CHECK(rev.width() == img.width() + 8);
  for (int y = 0; y < img.height(); ++y)
    for (int j = -4; j < img.width() + 4; ++j)
      REQUIRE(rev(j + 4, y) == fwd(std::clamp(img.width() - 1 - j, 0, img.width() - 1), y));
}

TEST_CASE("Sheared census: integer shears against brute force; a slanted plane matches better",
          "[stereo][cost]") {
  std::mt19937 rng(11);
  const auto img = randomImage(41, 29, rng);
  auto at = [&](int x, int y) {
    return int(img(std::clamp(x, 0, img.width() - 1), std::clamp(y, 0, img.height() - 1)));
  };
  // Integer per-pixel shears (no interpolation): the sample of offset (dx, dy) of (x, y) is
  // (x + dx (1 - gx) - dy gy, y + dy).
  Image<float> gx(img.width(), img.height()), gy(img.width(), img.height());
  std::uniform_int_distribution<int> ug(-1, 2);
  for (int y = 0; y < img.height(); ++y)
    for (int x = 0; x < img.width(); ++x) {
      gx(x, y) = float(ug(rng) % 2);  // 0 or 1 (1: the window collapses onto its column)
      gy(x, y) = float(ug(rng));
    }
  for (CensusMode mode : {CensusMode::Full, CensusMode::CenterSymmetric}) {
    CensusParams p;
    p.window_width = 5;
    p.window_height = 5;
    p.mode = mode;
    Image<std::uint32_t> desc;
    shearedCensusTransform(img, p, gx.view(), gy.view(), desc);
    for (int y = 0; y < img.height(); ++y)
      for (int x = 0; x < img.width(); ++x) {
        const int sx = 1 - int(gx(x, y)), sy = int(gy(x, y));
        std::uint32_t ref = 0;
        for (int dy = -2; dy <= 2; ++dy)
          for (int dx = -2; dx <= 2; ++dx) {
            const bool before = dy < 0 || (dy == 0 && dx < 0);
            if (mode == CensusMode::Full && dx == 0 && dy == 0) continue;
            if (mode == CensusMode::CenterSymmetric && !before) continue;
            const int a = at(x + dx * sx - dy * sy, y + dy);
            const int b = mode == CensusMode::Full ? at(x, y) : at(x - dx * sx + dy * sy, y - dy);
            ref = (ref << 1) | (a < b ? 1u : 0u);
          }
        REQUIRE(desc(x, y) == ref);
      }
  }
  // A slanted plane d(x, y) = 6 + 0.35 (y - 32) seen by a smooth random texture: the right
  // image is the left one resampled by the disparity. With the plane's gradient as the shear,
  // the census cost at the true disparity is lower than with square windows.
  const int W = 96, H = 64;
  Image<float> tex(W + 40, H);
  std::normal_distribution<float> nd(0.f, 40.f);
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W + 40; ++x) tex(x, y) = nd(rng);
  Image<float> smooth(W + 40, H);  // 3x3 box: texture wider than a pixel
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W + 40; ++x) {
      float sum = 0;
      for (int j = -1; j <= 1; ++j)
        for (int i = -1; i <= 1; ++i)
          sum += tex(std::clamp(x + i, 0, W + 39), std::clamp(y + j, 0, H - 1));
      smooth(x, y) = 128.f + sum / 9.f;
    }
  const auto disparity = [](double, double y) { return 6.0 + 0.35 * (y - 32.0); };
  Image<std::uint8_t> left(W, H), right(W, H);
  auto sampleTex = [&](double x, int y) {
    const double xc = std::clamp(x + 20.0, 0.0, double(W + 38));
    const int x0 = int(xc);
    const double a = xc - x0;
    return (1 - a) * smooth(x0, y) + a * smooth(x0 + 1, y);
  };
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      left(x, y) = std::uint8_t(std::clamp(std::lround(sampleTex(x, y)), 0L, 255L));
      // right(xr) = left(xr + d(xr + d, y)): d is constant along rows, so d(xr, y) will do.
      right(x, y) =
          std::uint8_t(std::clamp(std::lround(sampleTex(x + disparity(x, y), y)), 0L, 255L));
    }
  CensusParams p;
  p.window_width = 9;
  p.window_height = 7;
  Image<std::uint64_t> dl, dr_plain, dr_sheared;
  Image<std::uint8_t> pad;
  censusTransform(left, p, dl, pad);
  censusTransform(right, p, dr_plain, pad);
  Image<float> sgx(W, H, 0.f), sgy(W, H, 0.35f);
  shearedCensusTransform(right, p, sgx.view(), sgy.view(), dr_sheared);
  long plain = 0, sheared = 0, n = 0;
  for (int y = 8; y < H - 8; ++y)
    for (int x = 20; x < W - 8; ++x) {
      const int xr = x - int(std::lround(disparity(x, y)));
      if (std::abs(disparity(x, y) - std::round(disparity(x, y))) > 0.1) continue;
      plain += f6d::stereo::detail::popcount64(dl(x, y) ^ dr_plain(xr, y));
      sheared += f6d::stereo::detail::popcount64(dl(x, y) ^ dr_sheared(xr, y));
      ++n;
    }
  REQUIRE(n > 100);
  INFO("mean census cost at the true disparity: square "
       << double(plain) / double(n) << ", sheared " << double(sheared) / double(n));
  CHECK(double(sheared) < 0.6 * double(plain));

  // In the matcher (ShearedCensusCost; the sheared rows are split over the two workers): the
  // same disparities with 1 and 2 threads, and the plane found better.
  const int saved = f6d::numThreads();
  DisparityImage d1, d2, dplain;
  for (int t : {1, 2}) {
    f6d::setNumThreads(t);
    SemiGlobalMatcher<ShearedCensusCost, 8> sgm{SgmParams(), ShearedCensusCost{p}};
    sgm.cost().setRightShear(sgx.view(), sgy.view());
    sgm.compute(left, right, 0, 24, t == 1 ? d1 : d2);
  }
  f6d::setNumThreads(saved);
  SemiGlobalMatcher<CensusCost, 8> plain_sgm{SgmParams(), CensusCost{p}};
  plain_sgm.compute(left, right, 0, 24, dplain);
  long differ = 0, bad_sheared = 0, bad_plain = 0;
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      differ += d1.raw(x, y) != d2.raw(x, y);
      if (x < 24 || y < 4 || y >= H - 4) continue;
      const double g = disparity(x, y);
      bad_sheared += !d1.valid(x, y) || std::abs(d1.at(x, y) - g) > 0.5;
      bad_plain += !dplain.valid(x, y) || std::abs(dplain.at(x, y) - g) > 0.5;
    }
  CHECK(differ == 0);
  INFO("bad-0.5 pixels: square windows " << bad_plain << ", sheared " << bad_sheared);
  CHECK(bad_sheared < bad_plain);
}

namespace {
/// Costs of every (x, y, d) for d in [0, D) whose right pixel x - d is in the image.
template <class Cost>
std::vector<int> fullCosts(const Cost& cost, int w, int h, int D) {
  const auto n = static_cast<std::size_t>(w);
  std::vector<std::int32_t> sb(n), se(n), vb(n), ve(n);
  std::vector<std::int64_t> off(n);
  std::int64_t o = 0;
  for (int x = 0; x < w; ++x) {
    const auto i = std::size_t(x);
    vb[i] = 0;
    ve[i] = std::min(D, x + 1);
    sb[i] = 0;
    se[i] = (ve[i] + kCostChunk - 1) / kCostChunk * kCostChunk;
    off[i] = o;
    o += se[i] - sb[i];
  }
  CostRowLayout L;
  L.width = w;
  L.d_base = 0;
  L.span_begin = sb.data();
  L.span_end = se.data();
  L.valid_begin = vb.data();
  L.valid_end = ve.data();
  L.offset = off.data();
  L.row_size = o;
  AlignedBuffer<typename Cost::cost_type> row{std::size_t(o)};
  std::vector<int> all(std::size_t(w) * std::size_t(h) * std::size_t(D), -1);
  for (int y = 0; y < h; ++y) {
    cost.costRow(y, L, row.data());
    for (int x = 0; x < w; ++x)
      for (int d = 0; d < ve[std::size_t(x)]; ++d)
        all[(std::size_t(y) * std::size_t(w) + std::size_t(x)) * std::size_t(D) + std::size_t(d)] =
            int(row[std::size_t(off[std::size_t(x)] + d)]);
  }
  return all;
}

/// With the right column shift g, the cost at r equals the plain cost at d = r + g(x - r)
/// (the same right pixel x - r - g(x - r), the same unwarped windows).
template <class Cost>
void checkColumnShift(Cost shifted, Cost plain, unsigned seed) {
  std::mt19937 rng(seed);
  const int w = 97, h = 7, D = 64;
  const auto l = randomImage(w, h, rng), r = randomImage(w, h, rng);
  Image<std::int16_t> g(w, h);
  std::uniform_int_distribution<int> u(0, 20);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) g(x, y) = std::int16_t(u(rng));
  shifted.setRightColumnShift(g.view());
  shifted.prepare(l, r);
  plain.prepare(l, r);
  const auto cs = fullCosts(shifted, w, h, D), cp = fullCosts(plain, w, h, D);
  long compared = 0, differ = 0;
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      for (int rr = 0; rr < std::min(D, x + 1); ++rr) {
        const int c = x - rr;
        const int d = rr + g(c, y);
        if (c - g(c, y) < 0 || d >= D) continue;
        const auto at = [&](int dd) {
          return (std::size_t(y) * std::size_t(w) + std::size_t(x)) * std::size_t(D) +
                 std::size_t(dd);
        };
        ++compared;
        differ += cs[at(rr)] != cp[at(d)];
      }
  CHECK(compared > 20000);
  CHECK(differ == 0);
}
}  // namespace

TEST_CASE("Right column shift: the cost at r is the plain cost at r + g(x - r)", "[stereo][cost]") {
  checkColumnShift(CensusCost(), CensusCost(), 3);  // 64-bit descriptors
  CensusParams cs;
  cs.mode = CensusMode::CenterSymmetric;
  checkColumnShift(CensusCost(cs), CensusCost(cs), 4);  // 32-bit descriptors
  checkColumnShift(CensusGradientCost(), CensusGradientCost(), 5);
  // Through a cost wrapper (CostWrapper forwards it to the base).
  checkColumnShift(DisparityPriorCost<CensusCost>(), DisparityPriorCost<CensusCost>(), 7);
  // A wrong size is refused; a shift together with a shear cannot be written: the sheared
  // census has no column shift.
  std::mt19937 rng(6);
  const auto l = randomImage(40, 8, rng), r = randomImage(40, 8, rng);
  Image<std::int16_t> small(39, 8, std::int16_t(0));
  CensusCost c;
  c.setRightColumnShift(small.view());
  CHECK_THROWS_AS(c.prepare(l, r), InvalidArgument);
  STATIC_REQUIRE(!f6d::stereo::detail::HasRightColumnShift<ShearedCensusCost>::value);
  STATIC_REQUIRE(f6d::stereo::detail::HasRightShear<ShearedCensusCost>::value);
  // The sheared census: without a field, and with a zero field, the census cost; a field of
  // the wrong size, half a field and lens steps are refused.
  for (CensusMode mode : {CensusMode::Full, CensusMode::CenterSymmetric}) {
    CensusParams p;
    p.mode = mode;
    const auto a = randomImage(97, 9, rng), b = randomImage(97, 9, rng);
    CensusCost census(p);
    ShearedCensusCost none(p), zero(p);
    Image<float> z(97, 9, 0.f);
    zero.setRightShear(z.view(), z.view());
    CHECK(zero.sheared());
    census.prepare(a, b);
    none.prepare(a, b);
    zero.prepare(a, b);
    const auto cc = fullCosts(census, 97, 9, 40);
    CHECK(fullCosts(none, 97, 9, 40) == cc);
    CHECK(fullCosts(zero, 97, 9, 40) == cc);
  }
  Image<float> gx(39, 8, 0.f), gy(39, 8, 0.1f);
  ShearedCensusCost sc;
  CHECK_THROWS_AS(sc.setRightShear(gx.view(), {}), InvalidArgument);
  sc.setRightShear(gx.view(), gy.view());
  CHECK_THROWS_WITH(sc.prepare(l, r), Catch::Contains("shear field"));
  CensusParams lens;
  lens.lens_step = 0.65;
  CHECK_THROWS_WITH(ShearedCensusCost(lens), Catch::Contains("lens_step must be 0"));
}

TEST_CASE("Census column steps: each column's descriptors are those of its uniform step",
          "[stereo][cost]") {
  std::mt19937 rng(11);
  const int w = 301, h = 29;  // more than one 256-column block
  const auto img = randomImage(w, h, rng);
  // Runs of steps 1..4 of random lengths, including one-column runs and a block boundary.
  std::vector<std::uint8_t> steps(static_cast<std::size_t>(w));
  std::uniform_int_distribution<int> len(1, 40), kd(1, 4);
  for (int x = 0; x < w;) {
    const int n = len(rng), k = kd(rng);
    for (int i = 0; i < n && x < w; ++i, ++x) steps[std::size_t(x)] = std::uint8_t(k);
  }
  steps[255] = 3;
  steps[256] = 1;
  for (CensusMode mode : {CensusMode::Full, CensusMode::CenterSymmetric, CensusMode::Mean}) {
    CensusParams p;
    p.window_width = mode == CensusMode::CenterSymmetric ? 9 : 7;
    p.window_height = 7;  // 25 rows with step 4 (a uniform step is limited to 31 rows)
    p.mode = mode;
    INFO("mode " << int(mode));
    Image<std::uint8_t> pad;
    Image<std::uint64_t> mixed, mixed_rev;
    censusTransform(img, p, mixed, pad, 0, steps.data());
    censusTransform(img, p, mixed_rev, pad, 5, steps.data());
    long differ = 0;
    for (int k = 1; k <= 4; ++k) {
      CensusParams pk = p;
      pk.step_y = k;
      Image<std::uint64_t> uni;
      censusTransform(img, pk, uni, pad);
      for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x)
          if (steps[std::size_t(x)] == k)
            differ += (mixed(x, y) != uni(x, y)) + (mixed_rev(5 + w - 1 - x, y) != uni(x, y));
    }
    CHECK(differ == 0);
  }
  // In the cost: the column steps of each side reach its descriptors (a cost with uniform
  // steps is the special case), 32- and 64-bit descriptors.
  for (CensusMode mode : {CensusMode::Full, CensusMode::CenterSymmetric}) {
    CensusParams p;
    p.mode = mode;
    const auto l = randomImage(97, 11, rng), r = randomImage(97, 11, rng);
    CensusCost a(p), b(p);
    a.setColumnSteps(std::vector<std::uint8_t>(97, 2), std::vector<std::uint8_t>(97, 2));
    CHECK(a.columnSteps());
    CHECK(a.columnStepsLeft().size() == 97);
    p.step_y = 2;
    b.setParams(p);
    a.prepare(l, r);
    b.prepare(l, r);
    CHECK(fullCosts(a, 97, 11, 32) == fullCosts(b, 97, 11, 32));
  }
  // Refused: a step out of range, a window taller than 61 rows, sizes that differ.
  Image<std::uint8_t> pad;
  Image<std::uint64_t> out;
  std::vector<std::uint8_t> bad(static_cast<std::size_t>(w), 1);
  bad[7] = 0;
  CHECK_THROWS_WITH(censusTransform(img, CensusParams{}, out, pad, 0, bad.data()),
                    Catch::Contains("column step of column 7"));
  bad[7] = std::uint8_t(kMaxCensusColumnStep + 1);
  CHECK_THROWS_AS(censusTransform(img, CensusParams{}, out, pad, 0, bad.data()), InvalidArgument);
  CensusParams tall;
  tall.window_width = 3;
  tall.window_height = 15;
  bad[7] = 5;
  CHECK_THROWS_WITH(censusTransform(img, tall, out, pad, 0, bad.data()),
                    Catch::Contains("more than 61 rows"));
  CensusCost c;
  CHECK_THROWS_AS(c.setColumnSteps(std::vector<std::uint8_t>(5, 1), {}), InvalidArgument);
  c.setColumnSteps(std::vector<std::uint8_t>(5, 1), std::vector<std::uint8_t>(5, 1));
  const auto l = randomImage(40, 8, rng);
  CHECK_THROWS_WITH(c.prepare(l, l), Catch::Contains("column steps for width 5"));
}

TEST_CASE("Disparity prior: the costs around the favoured disparity lowered by the tent, clamped",
          "[stereo][cost]") {
  std::mt19937 rng(12);
  const int w = 83, h = 6, D = 40;
  const auto l = randomImage(w, h, rng), r = randomImage(w, h, rng);
  Image<float> centre(w, h);
  std::uniform_real_distribution<float> u(-2.f, float(D) + 2.f);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      centre(x, y) = (x + y) % 7 == 0 ? std::numeric_limits<float>::quiet_NaN() : u(rng);
  centre(30, 0) = 10.f;   // integer: all of lambda at 10
  centre(31, 0) = 10.5f;  // half way: lambda / 2 at 10 and 11 (rounded)
  // Census (the road prior's cost) and, the wrapper being generic, census + gradient.
  for (int lambda : {5, 60, 7}) {
    INFO("lambda " << lambda);
    std::vector<int> cp, cq;
    if (lambda != 7) {
      CensusCost plain;
      DisparityPriorCost<CensusCost> prior;
      prior.setFavouredDisparity(centre.view(), lambda);
      CHECK(prior.weight() == lambda);
      plain.prepare(l, r);
      prior.prepare(l, r);
      cp = fullCosts(plain, w, h, D);
      cq = fullCosts(prior, w, h, D);
    } else {
      CensusGradientCost plain;
      DisparityPriorCost<CensusGradientCost> prior;
      prior.setFavouredDisparity(centre.view(), lambda);
      plain.prepare(l, r);
      prior.prepare(l, r);
      cp = fullCosts(plain, w, h, D);
      cq = fullCosts(prior, w, h, D);
    }
    long differ = 0, lowered = 0, clamped = 0;
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x)
        for (int d = 0; d < std::min(D, x + 1); ++d) {
          const std::size_t i =
              (std::size_t(y) * std::size_t(w) + std::size_t(x)) * std::size_t(D) + std::size_t(d);
          const float c = centre(x, y);
          int lam = 0;
          if (std::isfinite(c)) {
            const float f = std::floor(c);
            const int a = int(std::lround(float(lambda) * (c - f)));
            if (d == int(f)) lam = lambda - a;
            if (d == int(f) + 1) lam = a;
          }
          const int expected = std::max(0, cp[i] - lam);
          differ += cq[i] != expected;
          lowered += lam > 0;
          clamped += cp[i] - lam < 0;
        }
    CHECK(differ == 0);
    CHECK(lowered > w * h);
    if (lambda == 60) CHECK(clamped > 0);  // costs below lambda clamp at 0
    const auto at = [&](const std::vector<int>& v, int x, int d) {
      return v[std::size_t(x) * std::size_t(D) + std::size_t(d)];
    };
    CHECK(at(cq, 30, 10) == std::max(0, at(cp, 30, 10) - lambda));
    CHECK(at(cq, 30, 11) == at(cp, 30, 11));
    CHECK(at(cq, 31, 10) == std::max(0, at(cp, 31, 10) - (lambda - (lambda + 1) / 2)));
    CHECK(at(cq, 31, 11) == std::max(0, at(cp, 31, 11) - (lambda + 1) / 2));
  }
  // Off with weight 0 or an empty view (the base's costs); a weight outside [0, maxCost] and a
  // wrong size refused.
  CensusCost off;
  DisparityPriorCost<CensusCost> zero, empty;
  zero.setFavouredDisparity(centre.view(), 0);
  empty.setFavouredDisparity({}, 9);
  CHECK(empty.weight() == 0);
  off.prepare(l, r);
  zero.prepare(l, r);
  empty.prepare(l, r);
  CHECK(fullCosts(off, w, h, D) == fullCosts(zero, w, h, D));
  CHECK(fullCosts(off, w, h, D) == fullCosts(empty, w, h, D));
  DisparityPriorCost<CensusCost> c;
  CHECK(c.maxCost() == CensusCost().maxCost());
  CHECK_THROWS_WITH(c.setFavouredDisparity(centre.view(), c.maxCost() + 1),
                    Catch::Contains("weight must be in [0, "));
  CHECK_THROWS_AS(c.setFavouredDisparity(centre.view(), -1), InvalidArgument);
  Image<float> small(w - 1, h, 0.f);
  c.setFavouredDisparity(small.view(), 3);
  CHECK_THROWS_WITH(c.prepare(l, r), Catch::Contains("favoured disparity"));
  // Mutual information's setDisparityPrior learns from a map: another member, another name.
  STATIC_REQUIRE(!f6d::stereo::detail::HasFavouredDisparity<MutualInformationCost>::value);
  STATIC_REQUIRE(f6d::stereo::detail::HasFavouredDisparity<DisparityPriorCost<CensusCost>>::value);
}

TEST_CASE("Census cost rows: values and every usable ISA bit-exact with the scalar reference",
          "[stereo][cost][simd]") {
  std::mt19937 rng(5);
  const auto l = randomImage(64, 4, rng), r = randomImage(64, 4, rng);
  CensusCost c;
  c.prepare(l, r);
  TestLayout t(64, 0, 64, rng);
  AlignedBuffer<std::uint8_t> out{std::size_t(t.L.row_size)};
  c.costRowIsa<Isa::Scalar>(2, t.L, out.data());
  Image<std::uint64_t> dl, dr;
  Image<std::uint8_t> pad;
  censusTransform(l, c.params(), dl, pad);
  censusTransform(r, c.params(), dr, pad);
  for (int x = 0; x < 64; ++x)
    for (int k = t.vb[std::size_t(x)]; k < t.ve[std::size_t(x)]; ++k) {
      const int d = k;  // d_base 0
      const int ref = int(std::bitset<64>(dl(x, 2) ^ dr(x - d, 2)).count());
      REQUIRE(int(out[std::size_t(t.off[std::size_t(x)] + k - t.sb[std::size_t(x)])]) == ref);
    }
  {
    // 32-bit descriptors give the same costs as 64-bit ones.
    CensusParams cs;
    cs.mode = CensusMode::CenterSymmetric;
    CensusCost c32(cs);
    c32.prepare(l, r);
    REQUIRE(c32.narrowDescriptors());
    AlignedBuffer<std::uint8_t> o32{std::size_t(t.L.row_size)};
    c32.costRowIsa<Isa::Scalar>(2, t.L, o32.data());
    Image<std::uint64_t> a, b;
    censusTransform(l, cs, a, pad);
    censusTransform(r, cs, b, pad);
    for (int x = 0; x < 64; ++x)
      for (int k = t.vb[std::size_t(x)]; k < t.ve[std::size_t(x)]; ++k)
        REQUIRE(int(o32[std::size_t(t.off[std::size_t(x)] + k - t.sb[std::size_t(x)])]) ==
                int(std::bitset<64>(a(x, 2) ^ b(x - k, 2)).count()));
  }
  for (unsigned seed : {1u, 2u}) {
    CensusCost full;
    checkCostRowsAgree(full, seed);
    CensusParams cs;
    cs.mode = CensusMode::CenterSymmetric;
    cs.window_width = 11;
    cs.window_height = 11;
    CensusCost sym(cs);
    checkCostRowsAgree(sym, seed);
    CensusParams narrow;  // center-symmetric 9x7: 31 bits, 32-bit descriptors
    narrow.mode = CensusMode::CenterSymmetric;
    CensusCost n31(narrow);
    checkCostRowsAgree(n31, seed);
    REQUIRE(n31.narrowDescriptors());
    CensusParams n5;
    n5.window_width = 5;
    n5.window_height = 5;
    CensusCost c24(n5);
    checkCostRowsAgree(c24, seed);
    CensusGradientCost cg;
    checkCostRowsAgree(cg, seed);
    CensusGradientParams gp;
    gp.census_weight = 5;
    gp.gradient_weight = 23;
    gp.max_cost = 90;
    CensusGradientCost cg2(gp);
    checkCostRowsAgree(cg2, seed);
    MutualInformationCost mi;
    {
      const auto a = randomImage(157, 9, rng), b = randomImage(157, 9, rng);
      mi.setRandomPrior(a, b, DisparityRange::uniform(157, 0, 40));
    }
    checkCostRowsAgree(mi, seed);
    MiParams mp;
    mp.census_weight = 16;
    MutualInformationCost mic(mp);
    {
      const auto a = randomImage(157, 9, rng), b = randomImage(157, 9, rng);
      mic.setRandomPrior(a, b, DisparityRange::uniform(157, 0, 40));
    }
    checkCostRowsAgree(mic, seed);
  }
}

TEST_CASE("SGM kernels: every usable ISA bit-exact with the scalar reference on random data",
          "[stereo][simd][kernels]") {
  std::mt19937 rng(9);
  using namespace f6d::stereo::detail;
  auto run = [&](auto path_tag, auto cost_tag) {
    using PathT = decltype(path_tag);
    using CostT = decltype(cost_tag);
    constexpr int ND = 4;
    const int dp = 192;
    const PathT inf = kPathInf<PathT>;
    for (int trial = 0; trial < 200; ++trial) {
      std::uniform_int_distribution<int> u(0, dp - 1);
      int a = u(rng), b = u(rng);
      if (a > b) std::swap(a, b);
      ++b;
      const int sb = a / 64 * 64, se = (b + 63) / 64 * 64, n = se - sb;
      // previous slots: random values inside a random span, infinite elsewhere
      AlignedBuffer<PathT> prev{std::size_t(ND * dp)};
      AlignedBuffer<CostT> cost{std::size_t(n)};
      const int maxc = std::is_same_v<PathT, std::uint8_t> ? 60 : 900;
      std::uniform_int_distribution<int> cv(0, maxc);
      for (int i = 0; i < n; ++i) cost[std::size_t(i)] = CostT(cv(rng));
      PathT pmin[ND];
      for (int i = 0; i < ND; ++i) {
        const int pa = u(rng) / 64 * 64, pb = std::min(dp, pa + 64 * (1 + int(rng() % 3)));
        pmin[i] = inf;
        for (int k = 0; k < dp; ++k) {
          const PathT v = k >= pa && k < pb ? PathT(cv(rng) + 3) : inf;
          prev[std::size_t(i * dp + k)] = v;
          pmin[i] = std::min(pmin[i], v);
        }
      }
      AlignedBuffer<std::uint16_t> sin{std::size_t(n)};
      for (int i = 0; i < n; ++i) sin[std::size_t(i)] = std::uint16_t(rng() % 2000);
      const bool with_sin = trial % 2 == 0;
      auto make = [&](AlignedBuffer<PathT>& cur, AlignedBuffer<std::uint16_t>& sout,
                      bool in_place) {
        ColumnArgs<ND, CostT, PathT> args;
        args.cost = cost.data();
        args.n = n;
        args.vb = a - sb;
        args.ve = b - sb;
        args.lo_edge = sb == 0;
        args.hi_edge = se == dp;
        args.p1 = PathT(7);
        for (int i = 0; i < ND; ++i) {
          args.prev[i] = (in_place ? cur.data() : prev.data()) + i * dp + sb;
          args.prev_min[i] = trial % 7 == 0 ? inf : pmin[i];
          args.p2[i] = PathT(std::is_same_v<PathT, std::uint8_t> ? 7 + int(rng() % 100)
                                                                 : 7 + int(rng() % 400));
          args.cur[i] = cur.data() + i * dp + sb;
        }
        args.s_in = with_sin ? sin.data() : nullptr;
        args.s_out = sout.data();
        return args;
      };
      for (bool in_place : {false, true}) {
        AlignedBuffer<PathT> c0{std::size_t(ND * dp)}, c1{std::size_t(ND * dp)};
        std::copy(prev.data(), prev.data() + ND * dp, c0.data());
        std::copy(prev.data(), prev.data() + ND * dp, c1.data());
        AlignedBuffer<std::uint16_t> s0{std::size_t(n)}, s1{std::size_t(n)};
        auto a0 = make(c0, s0, in_place);
        aggregateColumn<Isa::Scalar, false>(a0);
        auto check = [&](auto& args) {
          REQUIRE(std::equal(c0.data(), c0.data() + ND * dp, c1.data()));
          REQUIRE(std::equal(s0.data(), s0.data() + n, s1.data()));
          for (int i = 0; i < ND; ++i) REQUIRE(args.cur_min[i] == a0.cur_min[i]);
          REQUIRE(args.s_min == a0.s_min);
        };
        (void)check;
        if (isaUsable(Isa::Sse2)) {
          {
            std::copy(prev.data(), prev.data() + ND * dp, c1.data());
            auto a3 = make(c1, s1, in_place);
            for (int i = 0; i < ND; ++i) a3.p2[i] = a0.p2[i];
            aggregateColumn<Isa::Sse2, false>(a3);
            check(a3);
          }
        }
        if (isaUsable(Isa::Avx2)) {
          {
            std::copy(prev.data(), prev.data() + ND * dp, c1.data());
            auto a1 = make(c1, s1, in_place);
            for (int i = 0; i < ND; ++i) a1.p2[i] = a0.p2[i];
            aggregateColumn<Isa::Avx2, false>(a1);
            check(a1);
          }
        }
        if (isaUsable(Isa::Avx512)) {
          {
            std::copy(prev.data(), prev.data() + ND * dp, c1.data());
            auto a2 = make(c1, s1, in_place);
            for (int i = 0; i < ND; ++i) a2.p2[i] = a0.p2[i];
            aggregateColumn<Isa::Avx512, false>(a2);
            check(a2);
          }
        }
        // Column winner (valid lanes below the out-of-range sums needs no partial sums in).
        if (with_sin) continue;
        const unsigned s_inf = std::is_same_v<PathT, std::uint8_t> ? 4u * 255u : 0xFFFFu;
        const WtaResult w0 = wtaColumn<Isa::Scalar>(s0.data(), n, a - sb, b - sb, a0.s_min);
        REQUIRE(w0.best >= a - sb);
        REQUIRE(w0.best < b - sb);
        auto checkWta = [&](const WtaResult& w) {
          REQUIRE(w.best == w0.best);
          REQUIRE(w.s_best == w0.s_best);
          if (w0.s_second != kInfCost)
            REQUIRE(w.s_second == w0.s_second);
          else
            REQUIRE(w.s_second >= s_inf);
        };
        (void)checkWta;
        if (isaUsable(Isa::Sse2)) {
          checkWta(wtaColumn<Isa::Sse2>(s0.data(), n, a - sb, b - sb, a0.s_min));
        }
        if (isaUsable(Isa::Avx2)) {
          checkWta(wtaColumn<Isa::Avx2>(s0.data(), n, a - sb, b - sb, a0.s_min));
        }
        if (isaUsable(Isa::Avx512)) {
          checkWta(wtaColumn<Isa::Avx512>(s0.data(), n, a - sb, b - sb, a0.s_min));
        }
      }
    }
  };
  run(std::uint8_t(0), std::uint8_t(0));
  run(std::uint16_t(0), std::uint8_t(0));
  run(std::uint16_t(0), std::uint16_t(0));
}

TEST_CASE(
    "SGM right-image winner: every usable ISA bit-exact with the scalar reference on random sums",
    "[stereo][simd][kernels]") {
  // Random spans (multiples of 64, some empty) and sums from a small range, so that equal sums
  // (ties broken towards the smaller disparity) are frequent.
  using namespace f6d::stereo::detail;
  std::mt19937 rng(17);
  for (int trial = 0; trial < 40; ++trial) {
    const int w = 40 + int(rng() % 90), d_base = int(rng() % 41) - 20;
    const auto nw = static_cast<std::size_t>(w);
    std::vector<std::int32_t> sb(nw), se(nw);
    std::vector<std::int64_t> off(nw);
    std::int64_t o = 0;
    for (int x = 0; x < w; ++x) {
      const int a = int(rng() % 4) * 64, len = int(rng() % 4) * 64;
      sb[std::size_t(x)] = a;
      se[std::size_t(x)] = a + len;
      off[std::size_t(x)] = o;
      o += len;
    }
    AlignedBuffer<std::uint16_t> srow{std::size_t(std::max<std::int64_t>(o, 64))};
    const unsigned range = trial % 2 == 0 ? 8u : 5000u;
    for (std::int64_t i = 0; i < o; ++i) srow[std::size_t(i)] = std::uint16_t(rng() % range);
    const RowSpans L{w, d_base, sb.data(), se.data(), off.data()};
    const std::size_t nr = std::size_t(w + 16 * kCostChunk);  // j in [-20, w + 404 + 32)
    auto run = [&](auto isa_tag, std::vector<std::uint16_t>& rc, std::vector<std::int16_t>& rd) {
      rc.assign(nr, kInfCost);
      rd.assign(nr, std::int16_t(-32768));
      wtaRightRow<decltype(isa_tag)::value>(srow.data(), L, rc.data() + 8 * kCostChunk,
                                            rd.data() + 8 * kCostChunk);
    };
    std::vector<std::uint16_t> rc0, rc1;
    std::vector<std::int16_t> rd0, rd1;
    run(std::integral_constant<Isa, Isa::Scalar>(), rc0, rd0);
    auto compare = [&](auto isa_tag) {
      run(isa_tag, rc1, rd1);
      INFO(isaName(decltype(isa_tag)::value) << " trial " << trial);
      REQUIRE(rc0 == rc1);
      REQUIRE(rd0 == rd1);
    };
    (void)compare;
    if (isaUsable(Isa::Sse2)) {
      compare(std::integral_constant<Isa, Isa::Sse2>());
    }
    if (isaUsable(Isa::Avx2)) {
      compare(std::integral_constant<Isa, Isa::Avx2>());
    }
    if (isaUsable(Isa::Avx512)) {
      compare(std::integral_constant<Isa, Isa::Avx512>());
    }
  }
}

TEST_CASE("SGM P2' look-up: every usable ISA bit-exact with the scalar reference",
          "[stereo][simd][kernels]") {
  using namespace f6d::stereo::detail;
  std::mt19937 rng(19);
  auto run = [&](auto path_tag) {
    using PathT = decltype(path_tag);
    std::vector<PathT> lut(256);
    for (auto& v : lut) v = PathT(rng());
    for (int trial = 0; trial < 50; ++trial) {
      const int n = int(rng() % 150);
      std::vector<std::uint8_t> a(std::size_t(n) + 1), b(std::size_t(n) + 1);
      for (std::size_t i = 0; i < a.size(); ++i) {
        a[i] = std::uint8_t(rng());
        b[i] =
            trial % 3 == 0 ? std::uint8_t(a[i] ^ (rng() & 1 ? 0xFF : 0x01)) : std::uint8_t(rng());
      }
      std::vector<PathT> o0(std::size_t(n) + 1, PathT(7)), o1;
      p2Run<Isa::Scalar, PathT>(a.data() + 1, b.data(), lut.data(), o0.data(), n);
      auto compare = [&](auto isa_tag) {
        o1.assign(std::size_t(n) + 1, PathT(7));
        p2Run<decltype(isa_tag)::value, PathT>(a.data() + 1, b.data(), lut.data(), o1.data(), n);
        INFO(isaName(decltype(isa_tag)::value) << " n " << n);
        REQUIRE(o0 == o1);
      };
      (void)compare;
      if (isaUsable(Isa::Sse2)) {
        compare(std::integral_constant<Isa, Isa::Sse2>());
      }
      if (isaUsable(Isa::Avx2)) {
        compare(std::integral_constant<Isa, Isa::Avx2>());
      }
      if (isaUsable(Isa::Avx512)) {
        compare(std::integral_constant<Isa, Isa::Avx512>());
      }
      for (int x = 0; x < n; ++x)
        REQUIRE(o0[std::size_t(x)] ==
                lut[std::size_t(std::abs(int(a[std::size_t(x) + 1]) - int(b[std::size_t(x)])))]);
    }
  };
  run(std::uint8_t(0));
  run(std::uint16_t(0));
}

TEST_CASE("Mutual information learns a monotonic intensity mapping", "[stereo][cost][mi]") {
  // Right = gamma/gain/offset-changed copy of the left at disparity 0: the cost table must be
  // smallest near k = f(i) in every row that occurs.
  std::mt19937 rng(4);
  const auto l = randomImage(200, 100, rng);
  Image<std::uint8_t> r(200, 100);
  auto f = [](int i) {
    return std::clamp(int(std::lround(255.0 * 0.75 * std::pow(i / 255.0, 0.8) + 10)), 0, 255);
  };
  for (int y = 0; y < 100; ++y)
    for (int x = 0; x < 200; ++x) r(x, y) = std::uint8_t(f(l(x, y)));
  MutualInformationCost mi;
  DisparityImage zero(200, 100);
  zero.view().fill(0);
  mi.setDisparityPrior(l, r, zero);
  const auto& t = mi.table();
  int good = 0;
  for (int i = 10; i < 246; ++i) {
    int best = 0;
    for (int k = 1; k < 256; ++k)
      if (t[std::size_t(i) * 256 + k] < t[std::size_t(i) * 256 + best]) best = k;
    good += std::abs(best - f(i)) <= 3;
  }
  CHECK(good >= 230);
  // The whole hierarchical matcher finds a plane under that radiometric change.
  const auto sc = f6d::test::planeScene(240, 120, 11.0, 0.0, 0.0, 6);
  Image<std::uint8_t> r2(240, 120);
  for (int y = 0; y < 120; ++y)
    for (int x = 0; x < 240; ++x) r2(x, y) = std::uint8_t(f(sc.right(x, y)));
  SgmParams p;
  p.p1 = MutualInformationCost::kDefaultP1;
  p.p2 = MutualInformationCost::kDefaultP2;
  MiParams mp;
  mp.levels = 2;
  SemiGlobalMatcher<MutualInformationCost, 8> sgm(p, MutualInformationCost(mp));
  DisparityImage d;
  sgm.compute(sc.left, r2, 0, 32, d);
  long good_px = 0, n = 0;
  for (int y = 8; y < 112; ++y)
    for (int x = 24; x < 232; ++x) {
      ++n;
      good_px += d.valid(x, y) && std::abs(d.at(x, y) - 11.f) <= 1.f;
    }
  CHECK(double(good_px) / double(n) > 0.95);
  MiParams bad;
  bad.levels = 7;
  CHECK_THROWS_AS(MutualInformationCost(bad), InvalidArgument);
}

TEST_CASE("Middlebury smoke test: venus with the accurate parameter set", "[stereo][data]") {
#ifdef F6D_TEST_HAVE_IO
  const auto dir = f6d::test::requireData("middlebury_v2/venus");
  const auto l = io::readGray8((dir / "im2.png").string());
  const auto r = io::readGray8((dir / "im6.png").string());
  const auto gl = groundTruthFromPng(io::readGray8((dir / "disp2.png").string()), 8.f);
  const auto gr = groundTruthFromPng(io::readGray8((dir / "disp6.png").string()), 8.f);
  SgmParams p;  // the "accurate" preset of f6d-stereo (docs/stereo.md)
  p.p1 = 10;
  p.p2 = 120;
  p.p2_gradient = 20;
  p.uniqueness = 10;
  p.post.lr_max_diff = 0.5f;
  p.post.median = true;
  p.post.fill_holes = true;
  SemiGlobalMatcher<CensusGradientCost, 16> sgm(p);
  DisparityImage d;
  sgm.compute(l, r, 0, 64, d);
  const StereoScores s = evaluateDisparity(d, gl.view(), gr.view());
  // Measured 0.74 % (non-occluded) and 1.52 % (all); OpenCV StereoSGBM MODE_HH4 0.84 %.
  INFO("venus bad-1 non-occluded " << 100 * s.nonocc.bad1 << " %, all " << 100 * s.all.bad1);
  CHECK(s.nonocc.bad1 < 0.0100);
  CHECK(s.all.bad1 < 0.0200);
  CHECK(s.all.missing == 0);
#else
  SUCCEED("f6d::io not available");
#endif
}
