// CrossAggregatedCost: exact equality with a brute-force enumeration of the cross supports
// (uint8 and uint16 base costs, 1 and 2 threads), the concept, error cases, and the accuracy
// of SGM on aggregated costs against ground truth on a rendered pair.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <random>
#include <type_traits>
#include <vector>

#include <catch2/catch.hpp>

#include "f6d/core/error.hpp"
#include "f6d/stereo/cost/census.hpp"
#include "f6d/stereo/cost/census_gradient.hpp"
#include "f6d/stereo/cost/cross_aggregation.hpp"
#include "f6d/stereo/cost/disparity_prior.hpp"
#include "f6d/stereo/cost/zssd.hpp"
#include "f6d/stereo/postprocess.hpp"
#include "f6d/stereo/sgm.hpp"
#include "test_sgm_scenes.hpp"
#include "test_support.hpp"

using namespace f6d;
using namespace f6d::stereo;

static_assert(checkMatchingCost<CrossAggregatedCost<CensusCost>>());
static_assert(checkMatchingCost<CrossAggregatedCost<ZssdCost>>());
static_assert(std::is_same_v<CrossAggregatedCost<ZssdCost>::cost_type, std::uint16_t>);

namespace {

/// Piecewise-constant patches (random sizes and levels) with a little noise: arms of many
/// lengths, stopped by edges, by tau2 and by L1.
Image<std::uint8_t> patchImage(int w, int h, unsigned seed) {
  std::mt19937 rng(seed);
  Image<std::uint8_t> img(w, h);
  std::uniform_int_distribution<int> level(0, 255), noise(-3, 3), coin(0, 5);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) img(x, y) = 128;
  for (int i = 0; i < 14; ++i) {
    std::uniform_int_distribution<int> px(0, w - 1), py(0, h - 1), sz(2, std::max(3, w / 2));
    const int x0 = px(rng), y0 = py(rng), sw = sz(rng), sh = sz(rng), v = level(rng);
    for (int y = y0; y < std::min(h, y0 + sh); ++y)
      for (int x = x0; x < std::min(w, x0 + sw); ++x) img(x, y) = std::uint8_t(v);
  }
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      if (coin(rng) == 0) img(x, y) = std::uint8_t(std::clamp(img(x, y) + noise(rng), 0, 255));
  return img;
}

/// Right image: the left one shifted by a few pixels with noise.
Image<std::uint8_t> shifted(const Image<std::uint8_t>& l, int shift, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> noise(-4, 4);
  Image<std::uint8_t> r(l.width(), l.height());
  for (int y = 0; y < l.height(); ++y)
    for (int x = 0; x < l.width(); ++x)
      r(x, y) = std::uint8_t(
          std::clamp(l(std::clamp(x + shift, 0, l.width() - 1), y) + noise(rng), 0, 255));
  return r;
}

/// A cost-row layout covering every column's disparities d in [d0, d1) with 0 <= x - d < W.
struct TestLayout {
  std::vector<std::int32_t> sb, se, vb, ve;
  std::vector<std::int64_t> off;
  CostRowLayout layout;
  TestLayout(int w, int d0, int d1) {
    std::int64_t o = 0;
    for (int x = 0; x < w; ++x) {
      const int lo = std::max(d0, x - w + 1) - d0, hi = std::min(d1, x + 1) - d0;
      if (hi <= lo) {
        sb.push_back(0);
        se.push_back(0);
        vb.push_back(0);
        ve.push_back(0);
      } else {
        vb.push_back(lo);
        ve.push_back(hi);
        sb.push_back(lo / kCostChunk * kCostChunk);
        se.push_back((hi + kCostChunk - 1) / kCostChunk * kCostChunk);
      }
      off.push_back(o);
      o += se.back() - sb.back();
    }
    layout.width = w;
    layout.d_base = d0;
    layout.span_begin = sb.data();
    layout.span_end = se.data();
    layout.valid_begin = vb.data();
    layout.valid_end = ve.data();
    layout.offset = off.data();
    layout.row_size = std::max<std::int64_t>(o, kCostChunk);
  }
};

/// Arm length from (x, y) in direction (dx, dy) by Mei's rules, written as a plain walk.
int refArm(const Image<std::uint8_t>& img, int x, int y, int dx, int dy,
           const CrossAggregationParams& p) {
  const int v = img(x, y);
  const int l1 = dy != 0 && p.vertical_l1 > 0 ? p.vertical_l1 : p.l1;
  int len = 0;
  while (true) {
    const int s = len + 1;
    const int qx = x + s * dx, qy = y + s * dy;
    if (s >= l1 || qx < 0 || qy < 0 || qx >= img.width() || qy >= img.height()) break;
    const int q = img(qx, qy), prev = img(qx - dx, qy - dy);
    if (std::abs(q - v) >= p.tau1 || std::abs(q - prev) >= p.tau1) break;
    if (s > p.l2 && std::abs(q - v) >= p.tau2) break;
    len = s;
  }
  return len;
}

/// Brute-force aggregated costs [y][x][j] (j = d - d0) of a prepared base cost.
template <class Base>
std::vector<int> referenceVolume(const Base& base, const Image<std::uint8_t>& left,
                                 const CrossAggregationParams& p, int d0, int d1) {
  const int W = left.width(), H = left.height(), D = d1 - d0;
  constexpr int F = std::is_same_v<typename Base::cost_type, std::uint8_t> ? 8 : 4;
  const int maxv = base.maxCost() << F;
  TestLayout tl(W, d0, d1);
  std::vector<typename Base::cost_type> row(std::size_t(tl.layout.row_size));
  auto at = [&](int x, int y, int j) { return std::size_t((std::int64_t(y) * W + x) * D + j); };
  std::vector<std::int64_t> cur(std::size_t(W) * std::size_t(H) * std::size_t(D));
  for (int y = 0; y < H; ++y) {
    base.costRow(y, tl.layout, row.data());
    for (int x = 0; x < W; ++x)
      for (int j = 0; j < D; ++j) {
        const int d = d0 + j;
        // nearest column with a base cost at d
        int xs = x;
        if (x - d < 0) xs = d;
        if (x - d > W - 1) xs = W - 1 + d;
        if (xs < 0 || xs >= W) {
          cur[at(x, y, j)] = maxv;
          continue;
        }
        const std::size_t k = std::size_t(tl.off[std::size_t(xs)] + j - tl.sb[std::size_t(xs)]);
        cur[at(x, y, j)] = std::int64_t(row[k]) << F;
      }
  }
  Image<int> hl(W, H), hr(W, H), up(W, H), dn(W, H);
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      hl(x, y) = refArm(left, x, y, -1, 0, p);
      hr(x, y) = refArm(left, x, y, 1, 0, p);
      up(x, y) = refArm(left, x, y, 0, -1, p);
      dn(x, y) = refArm(left, x, y, 0, 1, p);
    }
  std::vector<std::int64_t> next(cur.size());
  for (int it = 0; it < p.iterations; ++it) {
    const bool hv = it % 2 == 0;
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x) {
        // the support as a list of pixels
        std::vector<std::pair<int, int>> sup;
        if (hv) {
          for (int yy = y - up(x, y); yy <= y + dn(x, y); ++yy)
            for (int xx = x - hl(x, yy); xx <= x + hr(x, yy); ++xx) sup.emplace_back(xx, yy);
        } else {
          for (int xx = x - hl(x, y); xx <= x + hr(x, y); ++xx)
            for (int yy = y - up(xx, y); yy <= y + dn(xx, y); ++yy) sup.emplace_back(xx, yy);
        }
        const std::int64_t n = std::int64_t(sup.size());
        for (int j = 0; j < D; ++j) {
          std::int64_t s = 0;
          for (const auto& q : sup) s += cur[at(q.first, q.second, j)];
          next[at(x, y, j)] = (s + n / 2) / n;
        }
      }
    std::swap(cur, next);
  }
  std::vector<int> out(cur.size());
  for (std::size_t i = 0; i < cur.size(); ++i) out[i] = int((cur[i] + (1 << (F - 1))) >> F);
  return out;
}

/// Checks the valid entries of every row of `cost` (prepared) against the reference; returns
/// the number of mismatches.
template <class C>
long mismatches(const C& cost, const std::vector<int>& ref, int W, int H, int d0, int d1) {
  TestLayout tl(W, d0, d1);
  std::vector<typename C::cost_type> row(std::size_t(tl.layout.row_size));
  long bad = 0;
  for (int y = 0; y < H; ++y) {
    cost.costRow(y, tl.layout, row.data());
    for (int x = 0; x < W; ++x)
      for (int j = tl.vb[std::size_t(x)]; j < tl.ve[std::size_t(x)]; ++j) {
        const int v = row[std::size_t(tl.off[std::size_t(x)] + j - tl.sb[std::size_t(x)])];
        const int r = ref[std::size_t((std::int64_t(y) * W + x) * (d1 - d0) + j)];
        bad += v != r;
        bad += v < 0 || v > cost.maxCost();
      }
  }
  return bad;
}

template <class Make>
void checkAgainstReference(Make make, int W, int H, int d0, int d1, CrossAggregationParams p,
                           unsigned seed) {
  const Image<std::uint8_t> l = patchImage(W, H, seed), r = shifted(l, -3, seed + 7);
  using Base = decltype(make());
  Base prepared = make();
  prepared.prepare(l.view(), r.view());
  const std::vector<int> ref = referenceVolume(prepared, l, p, d0, d1);
  CrossAggregatedCost<Base> c1(p, make());
  c1.setDisparityRange(d0, d1);
  c1.prepare(l.view(), r.view());
  CHECK(mismatches(c1, ref, W, H, d0, d1) == 0);
  stereo::detail::ThreadTeam team;
  for (int threads : {1, 2}) {
    CrossAggregatedCost<Base> c2(p, make());
    c2.setDisparityRange(DisparityRange::uniform(W, d0, d1));
    c2.prepare(l.view(), r.view(), team, threads);
    CHECK(mismatches(c2, ref, W, H, d0, d1) == 0);
    // a second pair of another size through the same object, then this one again: reuse
    const Image<std::uint8_t> l2 = patchImage(W + 5, H - 3, seed + 1);
    c2.prepare(l2.view(), shifted(l2, -2, seed).view(), team, threads);
    c2.prepare(l.view(), r.view(), team, threads);
    CHECK(mismatches(c2, ref, W, H, d0, d1) == 0);
  }
}

/// A brighter box (disparity 14) in front of a background plane (6), both low-contrast
/// textures (a third of the texture's contrast) with noise (sigma 4 grey levels).
test::StereoScene noisyBoxScene(unsigned seed, unsigned noise_seed) {
  test::StereoScene s = test::boxScene(160, 96, 6.0, 14.0, 50, 110, 25, 70, seed);
  std::mt19937 rng(noise_seed);
  std::normal_distribution<float> noise(0.f, 4.f);
  for (int i = 0; i < 2; ++i) {
    Image<std::uint8_t>& img = i == 0 ? s.left : s.right;
    for (int y = 0; y < img.height(); ++y)
      for (int x = 0; x < img.width(); ++x) {
        // the box seen in this image: left x in [50, 110); right x + 14 in [50, 110)
        const int xl = i == 0 ? x : x + 14;
        const bool box = y >= 25 && y < 70 && xl >= 50 && xl < 110;
        const float v = 128.f + (float(img(x, y)) - 128.f) / 3.f + (box ? 40.f : 0.f);
        img(x, y) = test::toU8(v + noise(rng));
      }
  }
  return s;
}

}  // namespace

TEST_CASE("cross aggregation equals the brute-force support enumeration (uint8 census)") {
  CrossAggregationParams p;
  p.l1 = 6;
  p.l2 = 3;
  // 40 disparities: the two threads' slices are both used; negative disparities exercise the
  // right border.
  checkAgainstReference([] { return CensusCost(); }, 52, 19, -6, 34, p, 11);
  p.iterations = 3;
  p.tau1 = 40;
  p.tau2 = 10;
  checkAgainstReference([] { return CensusCost(); }, 41, 17, 0, 9, p, 12);
  p.iterations = 0;  // the base costs themselves
  checkAgainstReference([] { return CensusCost(); }, 30, 12, 0, 8, p, 13);
}

TEST_CASE("cross aggregation with shorter vertical arms equals the brute-force enumeration") {
  CrossAggregationParams p = CrossAggregationParams::accuratePreset();  // 17 across, 5 up/down
  REQUIRE(p.vertical_l1 == 5);
  checkAgainstReference([] { return CensusGradientCost(); }, 47, 23, -3, 21, p, 14);
  p.l1 = 8;
  p.l2 = 4;
  p.vertical_l1 = 2;
  p.iterations = 3;
  checkAgainstReference([] { return CensusCost(); }, 33, 15, 0, 12, p, 15);
}

TEST_CASE("cross aggregation equals the brute-force enumeration with Mei's parameters") {
  // L1 34 is larger than the image: arms end at edges and the image border.
  checkAgainstReference([] { return CensusGradientCost(); }, 36, 20, 0, 10,
                        CrossAggregationParams(), 21);
}

TEST_CASE("cross aggregation equals the brute-force support enumeration (uint16 ZSSD)") {
  CrossAggregationParams p;
  p.l1 = 5;
  p.l2 = 2;
  p.iterations = 2;
  checkAgainstReference([] { return ZssdCost(); }, 44, 18, -2, 38, p, 31);
}

TEST_CASE("cross aggregation: the SGM sets the range; outside it costs are maxCost") {
  const Image<std::uint8_t> l = patchImage(48, 20, 5), r = shifted(l, -4, 6);
  using X = CrossAggregatedCost<CensusCost>;
  SemiGlobalMatcher<X, 8> sgm;
  DisparityImage d;
  sgm.compute(l, r, 0, 16, d);
  CHECK(sgm.cost().minDisparity() == 0);
  CHECK(sgm.cost().maxDisparity() == 16);
  CHECK(d.width() == 48);
  CHECK(d.countValid() > 0);
  // A layout reaching beyond [0, 16): the entries outside get maxCost().
  TestLayout tl(48, 0, 64);
  std::vector<std::uint8_t> row(std::size_t(tl.layout.row_size));
  sgm.cost().costRow(3, tl.layout, row.data());
  const int x = 40;
  for (int j = 16; j < tl.ve[std::size_t(x)]; ++j)
    CHECK(int(row[std::size_t(tl.off[std::size_t(x)] + j)]) == sgm.cost().maxCost());
  CHECK(sgm.workspaceBytes() > sgm.cost().workspaceBytes());
  // A copy carries the configuration; prepared again it gives the same rows.
  X copy = sgm.cost();
  CHECK(copy.minDisparity() == 0);
  copy.prepare(l.view(), r.view());
  std::vector<std::uint8_t> row2(row.size());
  long differ = 0;
  for (int y = 0; y < l.height(); ++y) {
    sgm.cost().costRow(y, tl.layout, row.data());
    copy.costRow(y, tl.layout, row2.data());
    differ += row != row2;
  }
  CHECK(differ == 0);
}

TEST_CASE("cost wrappers: the base's optional members forwarded (CostWrapper)") {
  using X = CrossAggregatedCost<CensusCost>;
  using P = DisparityPriorCost<X>;
  STATIC_REQUIRE(f6d::stereo::detail::HasSetIsa<X>::value);
  STATIC_REQUIRE(f6d::stereo::detail::HasTeamPrepare<X>::value);
  STATIC_REQUIRE(f6d::stereo::detail::HasRightColumnShift<X>::value);
  STATIC_REQUIRE(f6d::stereo::detail::HasLensResolution<X>::value);
  STATIC_REQUIRE(!f6d::stereo::detail::HasRightColumnShift<CrossAggregatedCost<ZssdCost>>::value);
  STATIC_REQUIRE(!f6d::stereo::detail::HasLensResolution<CrossAggregatedCost<ZssdCost>>::value);
  STATIC_REQUIRE(
      f6d::stereo::detail::HasSetDisparityRange<P>::value);  // the aggregation's, through the prior
  STATIC_REQUIRE(f6d::stereo::detail::HasRightColumnShift<P>::value);
  STATIC_REQUIRE(std::is_same_v<P::cost_type, CensusCost::cost_type>);
  CensusParams cp;
  cp.lens_step = 0.65;
  P cost{X(CrossAggregationParams(), CensusCost(cp))};
  cost.setIsa(Isa::Scalar);
  CHECK(cost.base().base().isa() == Isa::Scalar);
  cost.setLensResolution(std::vector<double>(48, 0.2), std::vector<double>(48, 0.5));
  REQUIRE(cost.base().base().columnSteps());
  CHECK(int(cost.base().base().columnStepsLeft()[0]) == 3);   // round(0.65 / 0.2)
  CHECK(int(cost.base().base().columnStepsRight()[0]) == 1);  // round(0.65 / 0.5)
  cost.setDisparityRange(DisparityRange::uniform(48, 0, 16));
  CHECK(cost.base().minDisparity() == 0);
  CHECK(cost.base().maxDisparity() == 16);
  CHECK(cost.maxCost() == cost.base().base().maxCost());
  // In the SGM: the same disparities as the aggregation alone while no disparity is favoured.
  const Image<std::uint8_t> l = patchImage(48, 20, 5), r = shifted(l, -4, 6);
  SemiGlobalMatcher<P, 8> with_prior(SgmParams(), cost);
  SemiGlobalMatcher<X, 8> alone(SgmParams(), cost.base());
  DisparityImage a, b;
  with_prior.compute(l, r, 0, 16, a);
  alone.compute(l, r, 0, 16, b);
  long differ = 0;
  for (int y = 0; y < a.height(); ++y)
    for (int x = 0; x < a.width(); ++x) differ += a.raw(x, y) != b.raw(x, y);
  CHECK(differ == 0);
  CHECK(with_prior.cost().workspaceBytes() == with_prior.cost().base().workspaceBytes());
}

TEST_CASE("cross aggregation: bad input throws InvalidArgument") {
  auto bad = [](auto f) {
    CrossAggregationParams p;
    f(p);
    CHECK_THROWS_AS(p.validate(), InvalidArgument);
    CHECK_THROWS_AS(CrossAggregatedCost<CensusCost>(p), InvalidArgument);
  };
  bad([](CrossAggregationParams& p) { p.l1 = 1; });
  bad([](CrossAggregationParams& p) { p.l1 = 65; });
  bad([](CrossAggregationParams& p) { p.l2 = 0; });
  bad([](CrossAggregationParams& p) { p.l2 = p.l1 + 1; });
  bad([](CrossAggregationParams& p) { p.vertical_l1 = 1; });
  bad([](CrossAggregationParams& p) { p.vertical_l1 = p.l1 + 1; });
  bad([](CrossAggregationParams& p) { p.tau1 = 0; });
  bad([](CrossAggregationParams& p) { p.tau1 = 256; });
  bad([](CrossAggregationParams& p) { p.tau2 = 0; });
  bad([](CrossAggregationParams& p) { p.tau2 = p.tau1 + 1; });
  bad([](CrossAggregationParams& p) { p.iterations = -1; });
  bad([](CrossAggregationParams& p) { p.iterations = 17; });
  CrossAggregatedCost<CensusCost> c;
  const Image<std::uint8_t> a(20, 10), b(21, 10), e;
  CHECK_THROWS_AS(c.prepare(a.view(), a.view()), InvalidArgument);  // no range yet
  CHECK_THROWS_AS(c.setDisparityRange(5, 5), InvalidArgument);
  CHECK_THROWS_AS(c.setDisparityRange(DisparityRange()), InvalidArgument);
  c.setDisparityRange(0, 8);
  CHECK_THROWS_AS(c.prepare(a.view(), b.view()), InvalidArgument);
  CHECK_THROWS_AS(c.prepare(e.view(), e.view()), InvalidArgument);
  CHECK_NOTHROW(c.prepare(a.view(), a.view()));
}

TEST_CASE("cross aggregation: SGM on aggregated costs is no worse against ground truth") {
  // A brighter box in front of a background plane, both low-contrast textures (a third of
  // the texture's contrast) with noise (sigma 4 grey levels): bad-1 of the non-occluded
  // pixels for plain census+gradient and for its aggregated version, with the same SGM
  // parameters, and with tiny penalties (P1 = P2 = 1: nearly local matching, where the
  // aggregation must help clearly).
  const test::StereoScene s = noisyBoxScene(3, 9);
  auto bad1 = [&](const DisparityImage& d) {
    long n = 0, bad = 0;
    for (int y = 0; y < d.height(); ++y)
      for (int x = 24; x < d.width(); ++x) {
        if (s.occluded(x, y)) continue;
        ++n;
        const std::int16_t v = d.raw(x, y);
        bad += v == kInvalidDisparity || std::abs(v / 16.0 - double(s.gt(x, y))) > 1.0;
      }
    return double(bad) / double(n);
  };
  SgmParams sp;
  sp.post.fill_holes = true;
  DisparityImage d;
  SemiGlobalMatcher<CensusGradientCost, 8> plain(sp);
  plain.compute(s.left, s.right, 0, 24, d);
  const double e_plain = bad1(d);
  SemiGlobalMatcher<CrossAggregatedCost<CensusGradientCost>, 8> agg(sp);
  agg.compute(s.left, s.right, 0, 24, d);
  const double e_agg = bad1(d);
  // near-local: tiny penalties
  SgmParams lp = sp;
  lp.p1 = 1;
  lp.p2 = 1;
  lp.p2_gradient = 0;
  SemiGlobalMatcher<CensusGradientCost, 8> plain_l(lp);
  plain_l.compute(s.left, s.right, 0, 24, d);
  const double el_plain = bad1(d);
  SemiGlobalMatcher<CrossAggregatedCost<CensusGradientCost>, 8> agg_l(lp);
  agg_l.compute(s.left, s.right, 0, 24, d);
  const double el_agg = bad1(d);
  INFO("SGM bad-1 plain " << e_plain << ", aggregated " << e_agg << "; small penalties: plain "
                          << el_plain << ", aggregated " << el_agg);
  CHECK(e_agg <= e_plain + 0.002);
  CHECK(e_agg < 0.05);
  CHECK(el_agg < 0.6 * el_plain);
}

namespace {

/// Region voting written out: per round, for every invalid pixel, the votes of its support as a
/// map disparity -> count.
long referenceVoting(DisparityImage& d, const Image<std::uint8_t>& left,
                     const CrossAggregationParams& a, const RegionVotingParams& p) {
  const int W = d.width(), H = d.height();
  long filled = 0;
  for (int it = 0; it < p.iterations; ++it) {
    const DisparityImage prev = d;
    long round = 0;
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x) {
        if (prev.raw(x, y) != kInvalidDisparity) continue;
        std::vector<std::pair<int, int>> counts;  // (disparity, votes), sorted by disparity
        int votes = 0;
        for (int yy = y - refArm(left, x, y, 0, -1, a); yy <= y + refArm(left, x, y, 0, 1, a); ++yy)
          for (int xx = x - refArm(left, x, yy, -1, 0, a); xx <= x + refArm(left, x, yy, 1, 0, a);
               ++xx) {
            const int v = prev.raw(xx, yy);
            if (v == kInvalidDisparity) continue;
            const int di = int(std::floor((v + 8) / 16.0));
            auto c = std::find_if(counts.begin(), counts.end(),
                                  [di](const std::pair<int, int>& e) { return e.first == di; });
            if (c == counts.end())
              counts.emplace_back(di, 1);
            else
              ++c->second;
            ++votes;
          }
        std::sort(counts.begin(), counts.end());
        int best = 0, best_n = 0;
        for (const auto& c : counts)
          if (c.second > best_n) {
            best_n = c.second;
            best = c.first;
          }
        if (votes > p.min_votes && best_n * 100 > votes * p.min_share) {
          d.raw(x, y) = std::int16_t(best * 16);
          ++round;
        }
      }
    filled += round;
    if (round == 0) break;
  }
  return filled;
}

}  // namespace

TEST_CASE("region voting equals the written-out reference") {
  const Image<std::uint8_t> l = patchImage(46, 22, 41);
  std::mt19937 rng(4);
  std::uniform_int_distribution<int> val(-40, 20 * 16), coin(0, 2);
  DisparityImage d(46, 22);
  for (int y = 0; y < 22; ++y)
    for (int x = 0; x < 46; ++x)
      d.raw(x, y) = coin(rng) == 0 ? kInvalidDisparity : std::int16_t(val(rng) / 4 * 4);
  CrossAggregationParams a;
  a.l1 = 7;
  a.l2 = 4;
  RegionVotingWorkspace ws;
  for (int votes : {0, 3, 8})
    for (int share : {0, 20, 40}) {
      RegionVotingParams p;
      p.min_votes = votes;
      p.min_share = share;
      DisparityImage a1 = d, a2 = d;
      const long n1 = regionVoting(a1, l.view(), a, p, ws);
      const long n2 = referenceVoting(a2, l, a, p);
      CHECK(n1 == n2);
      long differ = 0;
      for (int y = 0; y < 22; ++y)
        for (int x = 0; x < 46; ++x) differ += a1.raw(x, y) != a2.raw(x, y);
      CHECK(differ == 0);
      if (votes == 0 && share == 0) CHECK(n1 > 0);
    }
  RegionVotingParams bad;
  bad.min_share = 100;
  DisparityImage c = d;
  CHECK_THROWS_AS(regionVoting(c, l.view(), a, bad, ws), InvalidArgument);
  bad = RegionVotingParams();
  bad.iterations = -1;
  CHECK_THROWS_AS(regionVoting(c, l.view(), a, bad, ws), InvalidArgument);
  bad = RegionVotingParams();
  bad.min_votes = -1;
  CHECK_THROWS_AS(regionVoting(c, l.view(), a, bad, ws), InvalidArgument);
  DisparityImage small(10, 10);
  CHECK_THROWS_AS(regionVoting(small, l.view(), a, RegionVotingParams(), ws), InvalidArgument);
}

TEST_CASE("region voting fills unmatched pixels mostly correctly (rendered box pair)") {
  const test::StereoScene s = noisyBoxScene(5, 19);
  SgmParams sp;  // no hole filling: unmatched pixels stay invalid
  // Supports of 9 pixels, limits 20 / 6 grey levels, 2 iterations.
  CrossAggregationParams support;
  support.l1 = 9;
  support.l2 = 5;
  support.tau1 = 20;
  support.tau2 = 6;
  support.iterations = 2;
  SemiGlobalMatcher<CrossAggregatedCost<CensusGradientCost>, 8> sgm(
      sp, CrossAggregatedCost<CensusGradientCost>(support));
  DisparityImage d;
  sgm.compute(s.left, s.right, 0, 24, d);
  DisparityImage v = d;
  RegionVotingWorkspace ws;
  const long filled = regionVoting(v, s.left, support, RegionVotingParams(), ws);
  long good = 0, filled_nonocc = 0, n = 0, bad_before = 0, bad_after = 0;
  for (int y = 0; y < d.height(); ++y)
    for (int x = 24; x < d.width(); ++x) {
      if (s.occluded(x, y)) continue;
      ++n;
      auto wrong = [&](std::int16_t r) {
        return r == kInvalidDisparity || std::abs(r / 16.0 - double(s.gt(x, y))) > 1.0;
      };
      bad_before += wrong(d.raw(x, y));
      bad_after += wrong(v.raw(x, y));
      if (d.raw(x, y) == kInvalidDisparity && v.raw(x, y) != kInvalidDisparity) {
        ++filled_nonocc;
        good += !wrong(v.raw(x, y));
      }
    }
  INFO("filled " << filled << ", non-occluded " << filled_nonocc << ", correct " << good
                 << ", bad-1 " << double(bad_before) / double(n) << " -> "
                 << double(bad_after) / double(n));
  CHECK(filled > 0);
  CHECK(2 * good > filled_nonocc);  // most of them correct (17 of 28 when written)
  CHECK(bad_after < bad_before);
}

TEST_CASE("SgmParams::region_voting is regionVoting after the matcher, before hole filling") {
  const test::StereoScene s = noisyBoxScene(5, 19);
  using Cost = CrossAggregatedCost<CensusGradientCost>;
  SgmParams plain;
  plain.post.median = true;
  SemiGlobalMatcher<Cost, 8> a(plain, Cost(CrossAggregationParams::accuratePreset()));
  DisparityImage expected;
  a.compute(s.left, s.right, 0, 24, expected);
  RegionVotingWorkspace ws;
  regionVoting(expected, s.left, CrossAggregationParams::accuratePreset(), RegionVotingParams(),
               ws);
  SgmParams voting = plain;
  voting.post.region_voting = true;
  SemiGlobalMatcher<Cost, 8> b(voting, Cost(CrossAggregationParams::accuratePreset()));
  DisparityImage got;
  b.compute(s.left, s.right, 0, 24, got);
  REQUIRE(got.width() == expected.width());
  long differ = 0;
  for (int y = 0; y < got.height(); ++y)
    for (int x = 0; x < got.width(); ++x) differ += got.raw(x, y) != expected.raw(x, y);
  CHECK(differ == 0);
  DisparityImage before;
  a.compute(s.left, s.right, 0, 24, before);
  CHECK(got.countValid() > before.countValid());  // voting filled some
  // With hole filling too, every pixel has a disparity.
  voting.post.fill_holes = true;
  SemiGlobalMatcher<Cost, 8> c(voting, Cost(CrossAggregationParams::accuratePreset()));
  c.compute(s.left, s.right, 0, 24, got);
  CHECK(got.countValid() == std::size_t(got.width()) * std::size_t(got.height()));
  // Bad voting parameters are refused when voting is on.
  voting.post.voting.min_share = 100;
  CHECK_THROWS_AS(voting.validate(), InvalidArgument);
}
