// Stereo post-processing (left-right check, speckles, median, hole filling) and the
// Middlebury evaluation, against hand-made cases; disparity image conversions.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
#include <vector>

#include "f6d/eval/disparity_eval.hpp"
#include "f6d/stereo/disparity.hpp"
#include "f6d/stereo/postprocess.hpp"
#include "f6d/viz/disparity.hpp"
#include "test_support.hpp"

using namespace f6d;
using namespace f6d::stereo;

namespace {
constexpr std::int16_t I = kInvalidDisparity;

DisparityImage fromRows(const std::vector<std::vector<float>>& rows) {
  DisparityImage d(int(rows[0].size()), int(rows.size()));
  for (int y = 0; y < d.height(); ++y)
    for (int x = 0; x < d.width(); ++x) {
      const float v = rows[std::size_t(y)][std::size_t(x)];
      d.raw(x, y) = std::isfinite(v) ? std::int16_t(std::lround(v * 16)) : I;
    }
  return d;
}
const float kNone = std::numeric_limits<float>::infinity();
}  // namespace

TEST_CASE("DisparityImage: fixed point, invalid marker, float conversion", "[stereo]") {
  DisparityImage d(3, 1);
  d.raw(0, 0) = 16 * 5 + 8;  // 5.5
  d.raw(1, 0) = I;
  d.raw(2, 0) = -16;  // -1
  CHECK(d.valid(0, 0));
  CHECK(!d.valid(1, 0));
  CHECK(d.at(0, 0) == 5.5f);
  CHECK(d.at(2, 0) == -1.f);
  CHECK(d.countValid() == 2);
  Image<float> f;
  d.toFloat(f);
  CHECK(f(0, 0) == 5.5f);
  CHECK(std::isinf(f(1, 0)));
  f(1, 0) = std::numeric_limits<float>::quiet_NaN();
  f(2, 0) = 3000.f;  // outside the representable range
  DisparityImage e;
  e.fromFloat(f);
  CHECK(e.raw(0, 0) == 88);
  CHECK(!e.valid(1, 0));
  CHECK(!e.valid(2, 0));
  Image<Rgb8> c;
  viz::colorizeDisparity(d, 0.f, 10.f, c);
  CHECK(c(1, 0) == Rgb8{0, 90, 0});  // unmatched: dark green
  CHECK(c(0, 0).r == 140);           // 5.5 / 10 * 255 = 140.25
  CHECK(c(2, 0) == Rgb8{0, 0, 0});   // clamped
}

TEST_CASE("Left-right check against a hand-made pair", "[stereo][post]") {
  // Left: x=2 d=2 -> xr=0 (right d 2: ok); x=3 d=2 -> xr=1 (right 4: inconsistent);
  // x=4 d=1 -> xr=3 (right invalid); x=0 d=1 -> xr=-1 (outside); x=5 d=1.25 -> xr=4
  // (right 1.5: |diff| 0.25 ok).
  DisparityImage l = fromRows({{1, kNone, 2, 2, 1, 1.25f}});
  const DisparityImage r = fromRows({{2, 4, 0, kNone, 1.5f, 0}});
  leftRightCheck(l, r, 1.f);
  CHECK(!l.valid(0, 0));
  CHECK(!l.valid(1, 0));
  CHECK(l.at(2, 0) == 2.f);
  CHECK(!l.valid(3, 0));
  CHECK(!l.valid(4, 0));
  CHECK(l.at(5, 0) == 1.25f);
  CHECK_THROWS_AS(leftRightCheck(l, fromRows({{1, 2}}), 1.f), InvalidArgument);
}

TEST_CASE("Speckle removal removes small regions only", "[stereo][post]") {
  std::vector<std::vector<float>> rows(8, std::vector<float>(8, 5.f));
  rows[2][2] = rows[2][3] = rows[3][2] = rows[3][3] = 9.f;  // 4-pixel blob
  rows[6][6] = 5.5f;  // within the tolerance of its neighbours: part of the background
  PostprocessWorkspace ws;
  DisparityImage d = fromRows(rows);
  removeSpeckles(d, 3, 16, ws);  // blob of 4 > 3: kept
  CHECK(d.countValid() == 64);
  removeSpeckles(d, 4, 16, ws);  // blob of 4 <= 4: removed
  CHECK(d.countValid() == 60);
  CHECK(!d.valid(2, 2));
  CHECK(!d.valid(3, 3));
  CHECK(d.at(6, 6) == 5.5f);
  // With a tolerance of 4/16 px the 5.5 pixel becomes its own region of 1 and goes too.
  DisparityImage e = fromRows(rows);
  removeSpeckles(e, 4, 4, ws);
  CHECK(!e.valid(6, 6));
  CHECK(e.countValid() == 59);
  // A region across band boundaries (bands of rows are labelled separately and merged): a
  // vertical blob of 4 pixels in rows 3..6 of a 10-row map survives max_size 3, and the
  // background (split by nothing) survives too; on 2, 3 and 7 threads (up to 5 bands) the same.
  std::vector<std::vector<float>> tall(10, std::vector<float>(7, 5.f));
  for (int y = 3; y < 7; ++y) tall[std::size_t(y)][3] = 9.f;
  for (int threads : {1, 2, 3, 7}) {
    stereo::detail::ThreadTeam team;
    DisparityImage t = fromRows(tall);
    removeSpeckles(t, 3, 16, ws, &team, threads);
    CHECK(t.countValid() == 70);
    removeSpeckles(t, 4, 16, ws, &team, threads);
    CHECK(t.countValid() == 66);
    CHECK(!t.valid(3, 4));
    CHECK(!t.valid(3, 5));
  }
}

TEST_CASE("3x3 median of valid pixels", "[stereo][post]") {
  DisparityImage d = fromRows({{1, 2, 3, 4}, {5, 100, 7, kNone}, {9, 10, 11, 12}});
  PostprocessWorkspace ws;
  medianFilter3x3(d, ws);
  // (1,1): {1,2,3,5,100,7,9,10,11} -> 7
  CHECK(d.at(1, 1) == 7.f);
  // (0,0): {1,2,5,100} -> lower median 2
  CHECK(d.at(0, 0) == 2.f);
  // (2,1): {2,3,4,100,7,10,11,12} (invalid skipped) -> lower median 7
  CHECK(d.at(2, 1) == 7.f);
  CHECK(!d.valid(3, 1));  // invalid stays invalid
}

TEST_CASE("3x3 median equals a sort of the valid neighbours (random maps)", "[stereo][post]") {
  std::mt19937 rng(17);
  PostprocessWorkspace ws;
  for (const int invalid_pct : {0, 3, 20, 60, 100}) {
    for (const Size size : {Size{1, 1}, Size{2, 5}, Size{3, 3}, Size{37, 11}, Size{130, 24}}) {
      std::uniform_int_distribution<int> value(-2047 * 16, 2047 * 16), pct(0, 99);
      DisparityImage d;
      d.resize(size.width, size.height);
      for (int y = 0; y < size.height; ++y)
        for (int x = 0; x < size.width; ++x)
          d.raw(x, y) = pct(rng) < invalid_pct ? kInvalidDisparity : std::int16_t(value(rng));
      DisparityImage m = d;
      medianFilter3x3(m, ws);
      long wrong = 0;
      for (int y = 0; y < size.height; ++y)
        for (int x = 0; x < size.width; ++x) {
          std::vector<std::int16_t> v;
          for (int yy = std::max(0, y - 1); yy <= std::min(size.height - 1, y + 1); ++yy)
            for (int xx = std::max(0, x - 1); xx <= std::min(size.width - 1, x + 1); ++xx)
              if (d.valid(xx, yy)) v.push_back(d.raw(xx, yy));
          std::sort(v.begin(), v.end());
          const std::int16_t want =
              d.valid(x, y) ? v[(v.size() - 1) / 2] : std::int16_t(kInvalidDisparity);
          wrong += m.raw(x, y) != want;
        }
      INFO(size.width << "x" << size.height << ", " << invalid_pct << " % invalid");
      CHECK(wrong == 0);
    }
  }
}

TEST_CASE("Hole filling: occlusions from the background, mismatches interpolated",
          "[stereo][post]") {
  // Rows of background 4 and foreground 12; holes of 3 pixels left of the foreground
  // (an occlusion) and one hole inside the foreground.
  const int w = 24, h = 7;
  std::vector<std::vector<float>> rows(std::size_t(h), std::vector<float>(std::size_t(w), 4.f));
  for (auto& r : rows)
    for (int x = 12; x < 20; ++x) r[std::size_t(x)] = 12.f;
  for (auto& r : rows)
    for (int x = 9; x < 12; ++x) r[std::size_t(x)] = kNone;
  rows[3][15] = kNone;
  PostprocessWorkspace ws;
  HoleFillParams p;
  // Without a right map: classified from the row (right neighbour nearer -> occlusion).
  DisparityImage d = fromRows(rows);
  fillHoles(d, nullptr, p, ws);
  CHECK(d.countValid() == std::size_t(w * h));
  for (int y = 0; y < h; ++y)
    for (int x = 9; x < 12; ++x) REQUIRE(d.at(x, y) == 4.f);
  CHECK(d.at(15, 3) == 12.f);
  // With a right map: the right image sees the foreground (12) at xr in [0, 8) and the
  // background (4) elsewhere. No right pixel maps onto the left holes 9..11 (xr + d_right is
  // 12..19 or >= 12): occlusions, filled with the background.
  DisparityImage r = fromRows(
      std::vector<std::vector<float>>(std::size_t(h), std::vector<float>(std::size_t(w), 4.f)));
  for (int y = 0; y < h; ++y)
    for (int xr = 0; xr < 8; ++xr) r.raw(xr, y) = 12 * 16;
  DisparityImage d2 = fromRows(rows);
  fillHoles(d2, &r, p, ws);
  for (int y = 0; y < h; ++y)
    for (int x = 9; x < 12; ++x) REQUIRE(d2.at(x, y) == 4.f);
  // (15, 3): right pixel 3 (= 15 - 12) has 12: consistent -> mismatch -> median of the 8
  // directions (all foreground 12).
  CHECK(d2.at(15, 3) == 12.f);
}

TEST_CASE("Hole filling: mismatches from the neighbours that look like them", "[stereo][post]") {
  // Background 4 (grey 50) with a thin foreground bar 12 (grey 200) at columns 10..12; the bar
  // has a hole across row 3. Left and right of the hole lie background pixels with equal
  // disparity, so it is a mismatch (no right map). At (10, 3) the 8 candidates are half
  // background, half bar: the plain median takes the background, the intensity-guided fill
  // the bar, which the hole looks like.
  const int w = 24, h = 7;
  std::vector<std::vector<float>> rows(std::size_t(h), std::vector<float>(std::size_t(w), 4.f));
  Image<std::uint8_t> guide(w, h, std::uint8_t(50));
  for (int y = 0; y < h; ++y)
    for (int x = 10; x <= 12; ++x) {
      rows[std::size_t(y)][std::size_t(x)] = 12.f;
      guide(x, y) = 200;
    }
  for (int x = 10; x <= 12; ++x) rows[3][std::size_t(x)] = kNone;
  PostprocessWorkspace ws;
  HoleFillParams median;
  DisparityImage dm = fromRows(rows);
  fillHoles(dm, nullptr, median, ws);
  CHECK(dm.at(10, 3) == 4.f);  // the plain median's error
  CHECK(dm.at(11, 3) == 12.f);

  HoleFillParams similar;
  similar.mismatch = MismatchFill::kSimilarIntensity;
  DisparityImage ds = fromRows(rows);
  fillHoles(ds, nullptr, similar, ws, guide.view());
  for (int x = 10; x <= 12; ++x) CHECK(ds.at(x, 3) == 12.f);
  // The valid pixels stay as they were.
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      if (y != 3 || x < 10 || x > 12) REQUIRE(ds.at(x, y) == rows[std::size_t(y)][std::size_t(x)]);

  SECTION("a tolerance of 255 keeps every candidate: the plain median") {
    // Random holes in a random map with a right map: identical results.
    std::mt19937 rng(17);
    std::uniform_int_distribution<int> eighth(0, 7), disp(0, 20 * 16 - 1), grey(0, 255);
    const int W = 61, H = 37;
    DisparityImage a(W, H), b(W, H), r(W, H);
    Image<std::uint8_t> g(W, H);
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x) {
        a.raw(x, y) = b.raw(x, y) = eighth(rng) < 3 ? I : std::int16_t(disp(rng));
        r.raw(x, y) = eighth(rng) < 2 ? I : std::int16_t(disp(rng));
        g(x, y) = std::uint8_t(grey(rng));
      }
    HoleFillParams all = similar;
    all.intensity_tolerance = 255;
    fillHoles(a, &r, median, ws);
    fillHoles(b, &r, all, ws, g.view());
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x) REQUIRE(a.raw(x, y) == b.raw(x, y));
  }
  SECTION("bad input names the problem") {
    DisparityImage d = fromRows(rows);
    CHECK_THROWS_AS(fillHoles(d, nullptr, similar, ws), InvalidArgument);  // no guide
    Image<std::uint8_t> small(w - 1, h);
    CHECK_THROWS_AS(fillHoles(d, nullptr, similar, ws, small.view()), InvalidArgument);
    HoleFillParams bad = similar;
    bad.intensity_tolerance = 256;
    CHECK_THROWS_AS(fillHoles(d, nullptr, bad, ws, guide.view()), InvalidArgument);
  }
}

TEST_CASE("Middlebury evaluation against a hand-computed example", "[stereo][eval]") {
  const int w = 20, h = 12;
  Image<float> gl(w, h, 2.f), gr(w, h, 2.f), d(w, h, 2.f);
  const float nan = std::numeric_limits<float>::quiet_NaN();
  gl(5, 5) = nan;    // unknown left ground truth: ignored
  gr(3, 4) = 4.f;    // left (5, 4) maps to xr = 3, which is nearer: occluded
  gr(6, 6) = nan;    // left (8, 6) maps to an unknown right pixel: neither class
  d(10, 3) = 3.5f;   // error 1.5
  d(11, 3) = kNone;  // no disparity
  d(12, 3) = 2.25f;  // error 0.25
  d(5, 4) = 9.f;     // error 7 (occluded pixel)
  EvalParams p;
  p.border = 1;
  const StereoScores s = evaluateDisparity(d.view(), gl.view(), gr.view(), p);
  // Region inside the border: 18 x 10 = 180, minus the unknown pixel.
  CHECK(s.all.pixels == 179);
  CHECK(s.occluded == 11);  // x = 1 (xr = -1) on 10 rows, and (5, 4)
  CHECK(s.nonocc.pixels == 179 - 11 - 1);
  CHECK(s.all.missing == 1);
  F6D_CHECK_NEAR(s.all.bad05, 3.0 / 179, 1e-12);
  F6D_CHECK_NEAR(s.all.bad1, 3.0 / 179, 1e-12);
  F6D_CHECK_NEAR(s.all.bad2, 2.0 / 179, 1e-12);
  F6D_CHECK_NEAR(s.all.rms, std::sqrt((2.25 + 0.0625 + 49.0) / 178), 1e-9);
  F6D_CHECK_NEAR(s.nonocc.bad05, 2.0 / 167, 1e-12);
  F6D_CHECK_NEAR(s.nonocc.bad1, 2.0 / 167, 1e-12);
  F6D_CHECK_NEAR(s.nonocc.bad2, 1.0 / 167, 1e-12);
  F6D_CHECK_NEAR(s.nonocc.rms, std::sqrt((2.25 + 0.0625) / 166), 1e-9);
  // Without right ground truth: every known pixel is non-occluded (project protocol) ...
  const StereoScores t = evaluateDisparity(d.view(), gl.view(), ImageView<const float>(), p);
  CHECK(t.nonocc.pixels == 179);
  CHECK(t.occluded == 0);
  // ... or OpenCV's forward-warped right map: x = 1 maps outside -> occluded.
  p.no_right = NoRightGroundTruth::ForwardWarp;
  const StereoScores u = evaluateDisparity(d.view(), gl.view(), ImageView<const float>(), p);
  CHECK(u.occluded == 10);
  // Ground truth PNG decoding and the datasets.xml scale.
  Image<std::uint8_t> png(2, 1);
  png(0, 0) = 0;
  png(1, 0) = 20;
  const Image<float> g = groundTruthFromPng(png, 8.f);
  CHECK(std::isnan(g(0, 0)));
  CHECK(g(1, 0) == 2.5f);
  const std::string xml =
      "<datasets>\n\tbarn2 \"8\" \"0\"\n\tcones \"4\" \"0\"\n\ttsukuba \"16\" \"0\"\n";
  CHECK(middleburyScaleFromXml(xml, "tsukuba") == 16);
  CHECK(middleburyScaleFromXml(xml, "barn2") == 8);
  CHECK(middleburyScaleFromXml(xml, "barn") == 0);
  CHECK_THROWS_AS(evaluateDisparity(d.view(), Image<float>(3, 3, 1.f).view(), gr.view(), p),
                  InvalidArgument);
}
