// Semi-Global Matching: synthetic pairs with known disparity, SIMD kernels against the scalar
// reference (bit-exact, in the same binary), thread-count independence, per-column ranges,
// bad input.
#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <new>
#include <random>
#include <type_traits>
#include <vector>

#include "alloc_counting.hpp"
#include "f6d/camera/rectified_stereo.hpp"
#include "f6d/core/parallel.hpp"
#include "f6d/stereo/cost/census.hpp"
#include "f6d/stereo/cost/census_gradient.hpp"
#include "f6d/stereo/cost/cross_aggregation.hpp"
#include "f6d/stereo/cost/mutual_information.hpp"
#include "f6d/stereo/sgm.hpp"
#include "test_sgm_scenes.hpp"
#include "test_support.hpp"

using namespace f6d;
using namespace f6d::stereo;
using f6d::test::StereoScene;

namespace {

/// Fraction of pixels (inside a border, with ground truth, not occluded) whose disparity
/// differs from the truth by more than `thr` or that have none.
double badRate(const DisparityImage& d, const StereoScene& sc, float thr, int border) {
  long bad = 0, n = 0;
  for (int y = border; y < d.height() - border; ++y)
    for (int x = border; x < d.width() - border; ++x) {
      if (!std::isfinite(sc.gt(x, y)) || sc.occluded(x, y)) continue;
      ++n;
      if (!d.valid(x, y) || !(std::abs(d.at(x, y) - sc.gt(x, y)) <= thr)) ++bad;
    }
  return n ? double(bad) / double(n) : 1.0;
}

bool sameDisparity(const DisparityImage& a, const DisparityImage& b) {
  if (a.size() != b.size()) return false;
  for (int y = 0; y < a.height(); ++y)
    if (!std::equal(a.row(y), a.row(y) + a.width(), b.row(y))) return false;
  return true;
}

Image<std::uint8_t> randomImage(int w, int h, std::mt19937& rng) {
  Image<std::uint8_t> img(w, h);
  std::uniform_int_distribution<int> u(0, 255);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) img(x, y) = std::uint8_t(u(rng));
  return img;
}

/// A uint16 cost policy (census cost times 7): exercises the 16-bit path-cost kernels and shows
/// that a user-written policy satisfying the concept plugs in.
class ScaledCensus {
 public:
  using cost_type = std::uint16_t;
  static constexpr const char* kName = "scaled-census";
  explicit ScaledCensus(CensusParams p = {}) : census_(p) {}
  int maxCost() const { return 7 * census_.maxCost(); }
  void prepare(ImageView<const std::uint8_t> l, ImageView<const std::uint8_t> r) {
    census_.prepare(l, r);
  }
  void costRow(int y, const CostRowLayout& layout, cost_type* out) const {
    // Census bytes into the upper half of `out`, then widened in place (no allocation).
    auto* bytes = reinterpret_cast<std::uint8_t*>(out) + layout.row_size;
    census_.costRow(y, layout, bytes);
    for (std::int64_t i = 0; i < layout.row_size; ++i) out[i] = cost_type(7 * bytes[i]);
  }

 private:
  CensusCost census_;
};
static_assert(checkMatchingCost<ScaledCensus>());
static_assert(checkMatchingCost<CensusCost>());

template <int Paths, class Cost = CensusCost>
void runMatcher(Isa isa, const Image<std::uint8_t>& l, const Image<std::uint8_t>& r,
                const DisparityRange& range, const SgmParams& p, DisparityImage& d,
                DisparityImage& dr, Cost cost = Cost(), Image<std::uint8_t>* conf = nullptr) {
  SemiGlobalMatcher<Cost, Paths> sgm(p, cost, isa);
  REQUIRE(sgm.isa() == isa);
  sgm.compute(l, r, range, d);
  dr.resize(d.width(), d.height());
  dr.view().copyFrom(sgm.rightDisparity().view());
  if (conf) *conf = sgm.confidence();
}

bool sameImage(const Image<std::uint8_t>& a, const Image<std::uint8_t>& b) {
  if (a.size() != b.size()) return false;
  for (int y = 0; y < a.height(); ++y)
    if (!std::equal(a.row(y), a.row(y) + a.width(), b.row(y))) return false;
  return true;
}

DisparityRange randomRange(int w, std::mt19937& rng) {
  std::vector<int> lo(static_cast<std::size_t>(w)), hi(static_cast<std::size_t>(w));
  std::uniform_int_distribution<int> a(-20, 10), len(1, 90);
  for (int x = 0; x < w; ++x) {
    lo[std::size_t(x)] = a(rng);
    hi[std::size_t(x)] = lo[std::size_t(x)] + len(rng);
  }
  return DisparityRange::perColumn(lo, hi);
}

/// A pair with structure (a slanted plane) plus strong noise, so that every stage (uniqueness,
/// LR check, sub-pixel, speckles) has work on both sides of its thresholds.
void noisyPair(int w, int h, std::mt19937& rng, Image<std::uint8_t>& l, Image<std::uint8_t>& r) {
  const StereoScene sc = f6d::test::planeScene(w, h, 20.0, 0.1, 0.05, unsigned(rng()));
  l = sc.left;
  r = sc.right;
  std::normal_distribution<float> noise(0.f, 12.f);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      r(x, y) = std::uint8_t(std::clamp(int(std::lround(r(x, y) + noise(rng))), 0, 255));
}

template <int Paths, class Cost = CensusCost>
void checkIsasAgree(const SgmParams& p, unsigned seed, Cost cost = Cost()) {
  std::mt19937 rng(seed);
  const int w = 131, h = 37;
  for (int variant = 0; variant < 3; ++variant) {
    Image<std::uint8_t> l, r;
    if (variant < 2) {
      noisyPair(w, h, rng, l, r);
    } else {
      l = randomImage(w, h, rng);
      r = randomImage(w, h, rng);
    }
    const DisparityRange range =
        variant == 0 ? DisparityRange::uniform(w, 0, 96) : randomRange(w, rng);
    // The reference and the SIMD matchers run with different thread counts (1, 2, 3).
    const int saved = numThreads();
    setNumThreads(2 - variant % 2);
    DisparityImage d0, r0;
    Image<std::uint8_t> c0;
    runMatcher<Paths, Cost>(Isa::Scalar, l, r, range, p, d0, r0, cost, &c0);
    if (variant < 2) CHECK(d0.countValid() > std::size_t(w * h / 10));
    CHECK(r0.countValid() > 0);
    // Every instruction set this build and CPU can run (f6d::usableIsas()), bit for bit.
    for (const Isa isa : usableIsas()) {
      if (isa == Isa::Scalar) continue;
      setNumThreads(1 + variant);
      DisparityImage d1, r1;
      Image<std::uint8_t> c1;
      runMatcher<Paths, Cost>(isa, l, r, range, p, d1, r1, cost, &c1);
      INFO(isaName(isa) << " variant " << variant << " threads " << (1 + variant));
      CHECK(sameDisparity(d0, d1));
      CHECK(sameDisparity(r0, r1));
      CHECK(sameImage(c0, c1));
    }
    setNumThreads(saved);
  }
}

}  // namespace

TEST_CASE("SGM recovers a fronto-parallel plane", "[sgm]") {
  const StereoScene sc = f6d::test::planeScene(200, 120, 13.0, 0.0, 0.0, 1);
  SemiGlobalMatcher<CensusCost, 8> sgm;
  DisparityImage d;
  sgm.compute(sc.left, sc.right, 0, 32, d);
  // Left border: columns x < 13 see nothing in the right image; the first columns after them
  // are unreliable too. Measured here: no bad pixel beyond x = 16, sub-pixel RMS 0.12 px.
  const double bad = badRate(d, sc, 1.0f, 16);
  INFO("bad-1 " << bad);
  CHECK(bad < 0.002);
  double se = 0;
  long n = 0;
  for (int y = 16; y < 104; ++y)
    for (int x = 16; x < 184; ++x)
      if (d.valid(x, y)) {
        se += (d.at(x, y) - 13.0) * (d.at(x, y) - 13.0);
        ++n;
      }
  CHECK(std::sqrt(se / double(n)) < 0.2);
}

TEST_CASE("SGM recovers slanted planes with sub-pixel accuracy (4, 8, 16 paths)", "[sgm]") {
  const StereoScene sc = f6d::test::planeScene(240, 160, 9.3, 0.04, 0.02, 2);
  for (int paths : {4, 8, 16}) {
    DisparityImage d;
    if (paths == 4) {
      SemiGlobalMatcher<CensusCost, 4> sgm;
      sgm.compute(sc.left, sc.right, 0, 48, d);
    } else if (paths == 8) {
      SemiGlobalMatcher<CensusCost, 8> sgm;
      sgm.compute(sc.left, sc.right, 0, 48, d);
    } else {
      SemiGlobalMatcher<CensusCost, 16> sgm;
      sgm.compute(sc.left, sc.right, 0, 48, d);
    }
    const double bad1 = badRate(d, sc, 1.0f, 16);
    const double bad05 = badRate(d, sc, 0.5f, 16);
    INFO("paths " << paths << " bad-1 " << bad1 << " bad-0.5 " << bad05);
    CHECK(bad1 < 0.01);
    CHECK(bad05 < 0.05);
  }
}

TEST_CASE("SGM with hole filling: a box in front of a plane", "[sgm]") {
  const StereoScene sc = f6d::test::boxScene(220, 140, 6.0, 22.0, 70, 150, 35, 105, 3);
  SgmParams p;
  SemiGlobalMatcher<CensusCost, 8> sgm(p);
  DisparityImage d;
  sgm.compute(sc.left, sc.right, 0, 40, d);
  const double bad = badRate(d, sc, 1.0f, 8);
  INFO("non-occluded bad-1 " << bad);
  CHECK(bad < 0.03);
  // The occluded strip left of the box (width 16 px) has no disparity after the LR check...
  long occl = 0, occl_invalid = 0;
  for (int y = 40; y < 100; ++y)
    for (int x = 56; x < 68; ++x)
      if (sc.occluded(x, y)) {
        ++occl;
        occl_invalid += !d.valid(x, y);
      }
  REQUIRE(occl > 0);
  CHECK(double(occl_invalid) / double(occl) > 0.8);
  // ... and gets the background disparity from the hole filling.
  p.post.fill_holes = true;
  sgm.setParams(p);
  sgm.compute(sc.left, sc.right, 0, 40, d);
  CHECK(d.countValid() == std::size_t(d.width()) * std::size_t(d.height()));
  long occl_bg = 0;
  for (int y = 40; y < 100; ++y)
    for (int x = 56; x < 68; ++x)
      if (sc.occluded(x, y)) occl_bg += std::abs(d.at(x, y) - 6.0f) <= 1.0f;
  CHECK(double(occl_bg) / double(occl) > 0.9);
}

TEST_CASE("SGM confidence: orders the errors, 0 where no disparity, marks filled pixels",
          "[sgm][confidence]") {
  std::mt19937 rng(5);
  Image<std::uint8_t> l, r;
  const int w = 240, h = 120;
  const StereoScene sc = f6d::test::planeScene(w, h, 20.0, 0.1, 0.05, 77);
  l = sc.left;
  r = sc.right;
  // Noise that grows from the left to the right edge: matches get harder across the image.
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      std::normal_distribution<float> noise(0.f, 2.f + 90.f * float(x) / float(w));
      r(x, y) = std::uint8_t(std::clamp(int(std::lround(r(x, y) + noise(rng))), 0, 255));
    }
  SgmParams p;
  p.uniqueness = 0;  // keep the ambiguous winners, so that the confidence has work to do
  SemiGlobalMatcher<CensusCost, 8> sgm(p);
  DisparityImage d;
  sgm.compute(l, r, 0, 48, d);
  const Image<std::uint8_t>& c = sgm.confidence();
  REQUIRE(c.size() == d.size());
  // Error rate (|d - truth| > 1) of the pixels in the lower and upper confidence halves.
  std::vector<int> confs;
  for (int y = 4; y < h - 4; ++y)
    for (int x = 4; x < w - 4; ++x) {
      CHECK((c(x, y) == 0) == !d.valid(x, y));  // no filling: 0 exactly where no disparity
      if (d.valid(x, y) && std::isfinite(sc.gt(x, y)) && !sc.occluded(x, y))
        confs.push_back(c(x, y));
    }
  REQUIRE(confs.size() > 10000);
  std::nth_element(confs.begin(), confs.begin() + long(confs.size() / 2), confs.end());
  const int median = confs[confs.size() / 2];
  long lo_n = 0, lo_bad = 0, hi_n = 0, hi_bad = 0;
  for (int y = 4; y < h - 4; ++y)
    for (int x = 4; x < w - 4; ++x) {
      if (!d.valid(x, y) || !std::isfinite(sc.gt(x, y)) || sc.occluded(x, y)) continue;
      const bool bad = std::abs(d.at(x, y) - sc.gt(x, y)) > 1.0f;
      if (c(x, y) > median) {
        ++hi_n;
        hi_bad += bad;
      } else {
        ++lo_n;
        lo_bad += bad;
      }
    }
  REQUIRE(hi_n > 1000);
  REQUIRE(lo_n > 1000);
  const double hi_rate = double(hi_bad) / double(hi_n), lo_rate = double(lo_bad) / double(lo_n);
  INFO("bad-1 above the median confidence " << hi_rate << ", at or below " << lo_rate);
  CHECK(lo_rate > 0.01);
  CHECK(hi_rate < 0.5 * lo_rate);
  // Hole filling: every pixel gets a disparity; the filled ones keep confidence 0.
  p.post.fill_holes = true;
  sgm.setParams(p);
  sgm.compute(l, r, 0, 48, d);
  REQUIRE(d.countValid() == std::size_t(w) * std::size_t(h));
  long filled = 0;
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) filled += isFilled(d, sgm.confidence().view(), x, y);
  CHECK(filled > 100);
}

TEST_CASE("SGM: every usable ISA is bit-exact with the scalar reference (uint8 paths)",
          "[sgm][simd]") {
  SgmParams p;
  p.p2_gradient = 20;
  checkIsasAgree<8>(p, 11);
  checkIsasAgree<4>(p, 12);
  checkIsasAgree<16>(p, 13);
  p.subpixel = SubpixelMethod::Equiangular;
  p.uniqueness = 0;
  p.post.lr_max_diff = -1;
  checkIsasAgree<8>(p, 14);
}

TEST_CASE("SGM: every usable ISA is bit-exact with the scalar reference (uint16 paths)",
          "[sgm][simd]") {
  SgmParams p;
  p.p1 = 40;
  p.p2 = 600;
  p.p2_gradient = 30;
  checkIsasAgree<8, ScaledCensus>(p, 21);
  checkIsasAgree<16, ScaledCensus>(p, 22);
  // uint8 costs with a P2 too large for uint8 paths.
  SgmParams q;
  q.p1 = 20;
  q.p2 = 230;
  checkIsasAgree<8>(q, 23);
}

TEST_CASE("SGM picks its instruction set at run time and refuses unusable ones", "[sgm][simd]") {
  SemiGlobalMatcher<CensusCost, 8> def;
  CHECK(def.isa() == bestIsa());
  CHECK(def.cost().isa() == def.isa());
  for (const Isa isa : kAllIsas) {
    INFO(isaName(isa));
    if (isaUsable(isa)) {
      SemiGlobalMatcher<CensusGradientCost, 8> m(SgmParams(), CensusGradientCost(), isa);
      CHECK(m.isa() == isa);
      CHECK(m.cost().isa() == isa);  // the matcher sets its cost's kernels too
      m.setIsa(Isa::Scalar);
      CHECK(m.cost().isa() == Isa::Scalar);
    } else {
      CHECK_THROWS_AS((SemiGlobalMatcher<CensusCost, 8>(SgmParams(), CensusCost(), isa)),
                      InvalidArgument);
      CHECK_THROWS_AS(CensusCost(CensusParams(), isa), InvalidArgument);
    }
  }
  CHECK_THROWS_AS(parseIsa("avx1024", "test"), InvalidArgument);
  CHECK(parseIsa("avx2") == Isa::Avx2);
  CHECK(parseIsa("scalar") == Isa::Scalar);
}

namespace {
/// Left and right disparities of one matcher type for each thread count.
template <class Cost, int Paths>
void checkThreadCounts(const Image<std::uint8_t>& l, const Image<std::uint8_t>& r,
                       const DisparityRange& range, const SgmParams& p) {
  const int saved = numThreads();
  DisparityImage d0, r0;
  bool first = true;
  for (int t : {1, 2, 3, 4, 7}) {
    setNumThreads(t);
    SemiGlobalMatcher<Cost, Paths> sgm(p);
    DisparityImage d;
    sgm.compute(l, r, range, d);
    INFO(Cost::kName << ", " << Paths << " paths, " << t << " threads");
    if (first) {
      d0 = d;
      r0 = DisparityImage(l.width(), l.height());
      r0.view().copyFrom(sgm.rightDisparity().view());
      CHECK(d0.countValid() > std::size_t(l.width() * l.height() / 50));
      first = false;
      continue;
    }
    CHECK(sameDisparity(d0, d));
    DisparityImage rr(l.width(), l.height());
    rr.view().copyFrom(sgm.rightDisparity().view());
    CHECK(sameDisparity(r0, rr));
  }
  setNumThreads(saved);
}
}  // namespace

TEST_CASE("SGM output does not depend on the thread count (1, 2, 3, 4, 7 threads)",
          "[sgm][threads]") {
  const StereoScene sc = f6d::test::boxScene(301, 97, 4.5, 17.0, 80, 200, 20, 70, 5);
  SgmParams p;
  p.post.fill_holes = true;
  p.post.median = true;
  const auto range = DisparityRange::uniform(sc.left.width(), 0, 32);
  checkThreadCounts<CensusCost, 8>(sc.left, sc.right, range, p);
  checkThreadCounts<CensusCost, 16>(sc.left, sc.right, range, p);
  checkThreadCounts<CensusCost, 4>(sc.left, sc.right, range, SgmParams());
  // uint16 path costs, per-column ranges (empty columns on the left), an odd height.
  std::mt19937 rng(31);
  Image<std::uint8_t> l, r;
  noisyPair(173, 41, rng, l, r);
  SgmParams q;
  q.p1 = 40;
  q.p2 = 600;
  checkThreadCounts<ScaledCensus, 8>(l, r, randomRange(173, rng), q);
  checkThreadCounts<MutualInformationCost, 16>(sc.left, sc.right, range, p);
  // The accurate preset's cost: census+gradient planes in bands, cross aggregation in slices.
  checkThreadCounts<CrossAggregatedCost<CensusGradientCost>, 8>(sc.left, sc.right, range, p);
}

TEST_CASE("SGM respects per-column disparity ranges", "[sgm][range]") {
  // Plane at 14 px; columns x < 100 may only search [0, 10) (the truth is outside), columns
  // x >= 100 search [12, 20).
  const StereoScene sc = f6d::test::planeScene(200, 60, 14.0, 0.0, 0.0, 7);
  std::vector<int> lo(200), hi(200);
  for (int x = 0; x < 200; ++x) {
    lo[std::size_t(x)] = x < 100 ? 0 : 12;
    hi[std::size_t(x)] = x < 100 ? 10 : 20;
  }
  const auto range = DisparityRange::perColumn(lo, hi);
  SgmParams p;
  p.post.speckle_size = 0;
  p.post.lr_max_diff = -1;
  p.uniqueness = 0;
  SemiGlobalMatcher<CensusCost, 8> sgm(p);
  DisparityImage d;
  sgm.compute(sc.left, sc.right, range, d);
  long outside = 0, good = 0, n = 0;
  for (int y = 0; y < 60; ++y)
    for (int x = 20; x < 200; ++x) {
      if (!d.valid(x, y)) continue;
      const float v = d.at(x, y);
      // Sub-pixel offsets stay within half a pixel of the searched integers.
      if (v < float(lo[std::size_t(x)]) - 0.5f || v > float(hi[std::size_t(x)] - 1) + 0.5f)
        ++outside;
      if (x >= 110) {
        ++n;
        good += std::abs(v - 14.f) <= 1.f;
      }
    }
  CHECK(outside == 0);
  CHECK(double(good) / double(n) > 0.98);
  // Columns whose range lies entirely beyond the image (x - d < 0) have no disparity.
  std::vector<int> lo2(200, 150), hi2(200, 160);
  const auto far = DisparityRange::perColumn(lo2, hi2);
  sgm.compute(sc.left, sc.right, far, d);
  for (int y = 0; y < 60; ++y)
    for (int x = 0; x < 150; ++x) REQUIRE(!d.valid(x, y));
}

TEST_CASE("Disparity ranges from the geometry of cylindrical and pinhole rigs", "[sgm][range]") {
  // 1628 px over 150 degrees, baseline 0.3 m, minimum distance 2 m.
  const double fu = 1628.0 / (150.0 * 3.14159265358979 / 180.0);
  const CylindricalStereo<double> cyl(fu, 500.0, 813.5, 199.5, 0.3);
  const auto rc = rangeFromMinDistance(cyl, 1628, 2.0, 0, 1);
  const double a_centre = fu * (0.0 - std::atan2(-0.3, 2.0));
  CHECK(rc.dmax(814) == int(std::ceil(a_centre)) + 2);
  CHECK(rc.dmax(0) < rc.dmax(814));  // fewer disparities towards the edges (Section 5.1)
  CHECK(rc.dmax(1627) < rc.dmax(814));
  for (int x = 0; x < 1628; ++x) {
    // The true disparity of a point at 2 m on the column's azimuth is inside the range.
    const double a = (x - 813.5) / fu;
    const double d = fu * (a - std::atan2(2.0 * std::sin(a) - 0.3, 2.0 * std::cos(a)));
    REQUIRE(d < rc.dmax(x) - 1);
    REQUIRE(rc.dmin(x) == 0);
  }
  const PinholeStereo<double> pin(800.0, 800.0, 400.0, 300.0, 0.3);
  const auto rp = rangeFromMinDistance(pin, 800, 3.0);
  CHECK(rp.dmax(400) == int(std::ceil(800.0 * 0.3 / 3.0)) + 2);
  CHECK(rp.dmax(0) > rp.dmax(400));  // planar: more disparities towards the edges
  CHECK_THROWS_AS(rangeFromMinDistance(pin, 800, 0.0), InvalidArgument);
}

TEST_CASE("SGM and ranges reject bad input with InvalidArgument", "[sgm][errors]") {
  SemiGlobalMatcher<CensusCost, 8> sgm;
  DisparityImage d;
  Image<std::uint8_t> a(64, 32, 0), b(63, 32, 0), empty;
  auto message = [](auto&& f) {
    try {
      f();
    } catch (const InvalidArgument& e) {
      return std::string(e.what());
    }
    return std::string("no exception");
  };
  CHECK_THAT(message([&] { sgm.compute(a, b, 0, 16, d); }), Catch::Contains("sizes differ"));
  CHECK_THAT(message([&] { sgm.compute(empty, empty, 0, 16, d); }), Catch::Contains("empty"));
  CHECK_THAT(message([&] { sgm.compute(a, a, 16, 16, d); }), Catch::Contains("dmax"));
  CHECK_THAT(message([&] { sgm.compute(a, a, 0, 5000, d); }), Catch::Contains("limits"));
  CHECK_THAT(message([&] { sgm.compute(a, a, -1000, 1000, d); }),
             Catch::Contains("too many disparities"));
  CHECK_THAT(message([&] { sgm.compute(a, a, DisparityRange::uniform(10, 0, 8), d); }),
             Catch::Contains("columns"));
  SgmParams p;
  p.p2 = 3;
  CHECK_THAT(message([&] { sgm.setParams(p); }), Catch::Contains("p2"));
  p = SgmParams();
  p.uniqueness = 100;
  CHECK_THAT(message([&] { sgm.setParams(p); }), Catch::Contains("uniqueness"));
  p = SgmParams();
  p.p1 = 0;
  CHECK_THAT(message([&] { SemiGlobalMatcher<CensusCost, 4> s(p); }), Catch::Contains("p1"));
  // Penalties that could overflow the 16-bit sums for this cost.
  p = SgmParams();
  p.p1 = 100;
  p.p2 = 8000;
  SemiGlobalMatcher<ScaledCensus, 16> big(p);
  CHECK_THAT(message([&] { big.compute(a, a, 0, 16, d); }), Catch::Contains("overflow"));
  CensusParams cp;
  cp.window_width = 11;
  cp.window_height = 9;
  CHECK_THAT(message([&] { CensusCost c(cp); }), Catch::Contains("64"));
  cp.window_width = 4;
  CHECK_THAT(message([&] { CensusCost c(cp); }), Catch::Contains("window_width"));
}

TEST_CASE("SGM allocates its workspace once and reports its size", "[sgm][memory]") {
  const Size s{1628, 400};
  const auto range = DisparityRange::uniform(s.width, 0, 128);
  const std::size_t predicted = SemiGlobalMatcher<CensusCost, 8>::workspaceBytesFor(s, range) +
                                CensusCost::workspaceBytesFor(s);
  INFO("predicted 8-path workspace " << predicted / 1e6 << " MB");
  CHECK(predicted < 200u * 1000u * 1000u);
  const std::size_t predicted16 = SemiGlobalMatcher<CensusCost, 16>::workspaceBytesFor(s, range) +
                                  CensusCost::workspaceBytesFor(s);
  CHECK(predicted16 < 200u * 1000u * 1000u);
  // A small run: the reported workspace matches the prediction up to the post-processing
  // buffers and does not grow on the second frame.
  const StereoScene sc = f6d::test::planeScene(160, 48, 5.0, 0.0, 0.0, 9);
  SemiGlobalMatcher<CensusCost, 8> sgm;
  DisparityImage d;
  sgm.compute(sc.left, sc.right, 0, 64, d);
  const std::size_t first = sgm.workspaceBytes();
  sgm.compute(sc.left, sc.right, 0, 64, d);
  CHECK(sgm.workspaceBytes() == first);
  CHECK(first >= SemiGlobalMatcher<CensusCost, 8>::workspaceBytesFor(
                     Size{160, 48}, DisparityRange::uniform(160, 0, 64)));
}

TEST_CASE("SGM allocates nothing per frame (1 and 2 threads, all post-processing on)",
          "[sgm][memory]") {
  const StereoScene sc = f6d::test::boxScene(200, 90, 5.0, 15.0, 60, 140, 20, 70, 4);
  const int saved = numThreads();
  SgmParams p;
  p.post.median = true;
  p.post.fill_holes = true;
  const auto range = DisparityRange::uniform(200, 0, 32);
  for (int threads : {1, 2}) {
    setNumThreads(threads);
    SemiGlobalMatcher<CensusCost, 8> sgm(p);
    SemiGlobalMatcher<MutualInformationCost, 8> mi(p);
    DisparityImage d;
    sgm.compute(sc.left, sc.right, range, d);
    mi.compute(sc.left, sc.right, range, d);
    CHECK(f6d::test::countAllocations([&] {
            for (int i = 0; i < 3; ++i) {
              sgm.compute(sc.left, sc.right, range, d);
              mi.compute(sc.left, sc.right, range, d);
            }
          }) == 0);
  }
  setNumThreads(saved);
}
