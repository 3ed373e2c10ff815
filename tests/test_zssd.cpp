// ZSSD cost (cost/zssd.hpp) and hierarchical ZSSD correlation (hierarchical_zssd.hpp):
// kernels against the definition, every usable ISA bit-exact against the scalar code, synthetic
// pairs with known disparity, dense against sparse, validity flags, thread independence, bad
// input (including unusable instruction sets).
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include "f6d/core/parallel.hpp"
#include "f6d/io/image_io.hpp"
#include "f6d/stereo/cost/zssd.hpp"
#include "f6d/stereo/hierarchical_zssd.hpp"
#include "test_support.hpp"

using namespace f6d;
using namespace f6d::stereo;

namespace {

// ---- synthetic images ------------------------------------------------------------------------

float lattice(int ix, int iy, std::uint32_t seed) {
  std::uint32_t hsh = static_cast<std::uint32_t>(ix) * 0x9e3779b1u ^
                      static_cast<std::uint32_t>(iy) * 0x85ebca77u ^ seed * 0xc2b2ae3du;
  hsh ^= hsh >> 16;
  hsh *= 0x7feb352du;
  hsh ^= hsh >> 15;
  hsh *= 0x846ca68bu;
  hsh ^= hsh >> 16;
  return float(hsh >> 8) * (1.0f / 16777216.0f) - 0.5f;
}

// Smooth value noise (C1, quintic fade) at scale lambda.
float valueNoise(double x, double y, double lambda, std::uint32_t seed) {
  const double u = x / lambda, v = y / lambda;
  const double fu = std::floor(u), fv = std::floor(v);
  const int iu = int(fu), iv = int(fv);
  const auto fade = [](double t) { return t * t * t * (t * (t * 6 - 15) + 10); };
  const double a = fade(u - fu), b = fade(v - fv);
  const double p00 = lattice(iu, iv, seed), p10 = lattice(iu + 1, iv, seed);
  const double p01 = lattice(iu, iv + 1, seed), p11 = lattice(iu + 1, iv + 1, seed);
  return float((p00 * (1 - a) + p10 * a) * (1 - b) + (p01 * (1 - a) + p11 * a) * b);
}

// Multi-scale texture in about [25, 230] (grey levels), continuous in x and y.
double texture(double x, double y, std::uint32_t seed) {
  double s = 0;
  const double lambdas[] = {40, 17, 8, 4, 2.5};
  const double amps[] = {70, 60, 50, 45, 35};
  for (int k = 0; k < 5; ++k) s += amps[k] * valueNoise(x, y, lambdas[k], seed + 17u * k);
  return std::clamp(128.0 + s, 25.0, 230.0);
}

std::uint8_t toU8(double v) {
  return std::uint8_t(std::clamp(std::lround(v), 0L, 255L));
}

// A pair whose left pixel x matches right pixel x - disp(x, y): right(xr) = texture(xl) with
// xl - disp(xl) = xr, disp(x, y) = a + b x + c y (solved for xl exactly).
struct Pair {
  Image<std::uint8_t> left, right;
  double a, b, c;
  double disp(double x, double y) const { return a + b * x + c * y; }
};

Pair makePair(int w, int h, double a, double b, double c, std::uint32_t seed, double gain = 1.0,
              double offset = 0.0, double noise = 0.0) {
  Pair p{Image<std::uint8_t>(w, h), Image<std::uint8_t>(w, h), a, b, c};
  std::mt19937 rng(seed);
  std::normal_distribution<double> nd(0.0, 1.0);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      p.left(x, y) = toU8(texture(x, y, seed) + noise * nd(rng));
      // xr = xl - (a + b xl + c y)  =>  xl = (xr + a + c y) / (1 - b)
      const double xl = (x + a + c * y) / (1.0 - b);
      p.right(x, y) = toU8(gain * texture(xl, y, seed) + offset + noise * nd(rng));
    }
  return p;
}

Image<std::uint8_t> randomImage(int w, int h, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> u(0, 255);
  Image<std::uint8_t> img(w, h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) img(x, y) = std::uint8_t(u(rng));
  return img;
}

// ---- helpers ----------------------------------------------------------------------------------

void blockCostsVsReference(Isa isa, int window) {
  const int w = 96, h = 40;
  const auto L = randomImage(w, h, 11u + unsigned(window));
  const auto R = randomImage(w, h, 23u + unsigned(window));
  const int r = window / 2, n = window * window;
  // Padded copies as the matcher uses them (zero columns on both sides).
  const int pad = 64;
  Image<std::uint8_t> lp(w + 2 * pad + 64, h, 0), rp(w + 2 * pad + 64, h, 0);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      lp(x + pad, y) = L(x, y);
      rp(x + pad, y) = R(x, y);
    }
  // Window sums with the same padding (zero outside the valid window centres).
  const int ss = w + 2 * pad + 64;
  std::vector<std::int32_t> sl(std::size_t(ss) * h, 0), sr(std::size_t(ss) * h, 0);
  for (int y = r; y < h - r; ++y)
    for (int x = r; x < w - r; ++x) {
      std::int32_t a = 0, b = 0;
      for (int j = -r; j <= r; ++j)
        for (int i = -r; i <= r; ++i) {
          a += L(x + i, y + j);
          b += R(x + i, y + j);
        }
      sl[std::size_t(y) * ss + std::size_t(x + pad)] = a;
      sr[std::size_t(y) * ss + std::size_t(x + pad)] = b;
    }
  const int x0 = r + 37, y0 = r + 3, rows = 7, dlo = 2, dhi = 30;
  std::vector<std::int32_t> out(std::size_t(rows) * (dhi - dlo + 1) * 16);
  stereo::detail::ZssdBlockArgs a;
  a.left = lp.row(y0) + pad + x0;
  a.right = rp.row(y0) + pad + x0;
  a.left_stride = lp.stride();
  a.right_stride = rp.stride();
  a.sl = sl.data() + std::size_t(y0) * ss + pad + x0;
  a.sr = sr.data() + std::size_t(y0) * ss + pad + x0;
  a.sum_stride = ss;
  a.rows = rows;
  a.dlo = dlo;
  a.dhi = dhi;
  a.out = out.data();
  a.out_row = std::ptrdiff_t(dhi - dlo + 1) * 16;
  a.out_d = 16;
  stereo::detail::zssdWithIsa(
      isa, [&](auto tag) { stereo::detail::ZssdKernels<decltype(tag)::value>::blockCosts(a, r); });
  int checked = 0, bad = 0;
  for (int yb = 0; yb < rows; ++yb)
    for (int d = dlo; d <= dhi; ++d)
      for (int xb = 0; xb < 16; ++xb) {
        const int x = x0 + xb, y = y0 + yb;
        if (x + r >= w || x - d - r < 0) continue;
        const std::int64_t ref = zssdReference(L, R, x, y, d, window);
        const std::int64_t got = out[std::size_t(yb) * a.out_row + (d - dlo) * 16 + xb];
        bad += ref != got;
        ++checked;
      }
  INFO("isa " << isaName(isa) << " window " << window << " (N = " << n << ")");
  CHECK(checked > 1000);
  CHECK(bad == 0);
}

// Error statistics of a dense map against a disparity function over a region.
struct Score {
  long pixels = 0, valid = 0, bad = 0;
  double rms = 0;  // over valid pixels with |error| <= 1
  double density() const { return double(valid) / double(std::max(pixels, 1L)); }
  double badRate() const { return double(bad) / double(std::max(valid, 1L)); }
};

template <class F>
Score score(const DisparityImage& d, int x0, int x1, int y0, int y1, F truth) {
  Score s;
  double se = 0;
  long in = 0;
  for (int y = y0; y < y1; ++y)
    for (int x = x0; x < x1; ++x) {
      ++s.pixels;
      if (!d.valid(x, y)) continue;
      ++s.valid;
      const double e = d.at(x, y) - truth(x, y);
      if (std::abs(e) > 1.0) {
        ++s.bad;
      } else {
        se += e * e;
        ++in;
      }
    }
  s.rms = std::sqrt(se / double(std::max(in, 1L)));
  return s;
}

bool sameMaps(const DisparityImage& a, const DisparityImage& b) {
  if (a.size() != b.size()) return false;
  for (int y = 0; y < a.height(); ++y)
    for (int x = 0; x < a.width(); ++x)
      if (a.raw(x, y) != b.raw(x, y)) return false;
  return true;
}

bool sameImages(const Image<std::uint8_t>& a, const Image<std::uint8_t>& b) {
  if (a.size() != b.size()) return false;
  for (int y = 0; y < a.height(); ++y)
    for (int x = 0; x < a.width(); ++x)
      if (a(x, y) != b(x, y)) return false;
  return true;
}

// A layered scene: a textured background plane (disparity 6), a slanted ground (disparity
// growing downwards), two fronto-parallel boxes (disparities 30 and 45) with occlusions, an
// untextured (constant) patch on the background.
struct Scene {
  Image<std::uint8_t> left, right;
  Image<float> truth;           // left disparity
  Image<std::uint8_t> visible;  // 1 where the left pixel's surface is seen by the right camera
};

Scene makeScene(int w, int h, std::uint32_t seed) {
  struct Layer {
    int x0, x1, y0, y1;
    double d0, dy;
    std::uint32_t seed;
    bool flat;
  };
  const std::vector<Layer> layers = {
      {-1000, w + 1000, 0, h, 6.0, 0.0, seed, false},
      {-1000, w + 1000, h / 2, h, 8.0, 20.0 / h, seed + 1, false},
      {w / 5, w / 5 + w / 6, h / 6, h * 3 / 4, 30.0, 0.0, seed + 2, false},
      {w / 2, w / 2 + w / 5, h / 4, h * 5 / 6, 45.0, 0.0, seed + 3, false},
      {w * 3 / 4, w * 3 / 4 + 40, 8, 48, 6.5, 0.0, seed + 4, true},
  };
  Scene s{Image<std::uint8_t>(w, h), Image<std::uint8_t>(w, h), Image<float>(w, h),
          Image<std::uint8_t>(w, h)};
  // Front-most layer at left column x (right column x - d of that layer's d), row y.
  const auto front = [&](double x, int y, bool right) {
    double best = -1;
    int id = -1;
    for (std::size_t k = 0; k < layers.size(); ++k) {
      const Layer& q = layers[k];
      if (y < q.y0 || y >= q.y1) continue;
      const double d = q.d0 + q.dy * (y - q.y0);
      const double xl = right ? x + d : x;
      if (xl >= q.x0 && xl < q.x1 && d >= best) {
        best = d;
        id = int(k);
      }
    }
    return id;
  };
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const Layer& ql = layers[std::size_t(front(x, y, false))];
      const Layer& qr = layers[std::size_t(front(x, y, true))];
      const double dl = ql.d0 + ql.dy * (y - ql.y0), dr = qr.d0 + qr.dy * (y - qr.y0);
      s.left(x, y) = toU8(ql.flat ? 120.0 : texture(x, y, ql.seed));
      s.right(x, y) = toU8(qr.flat ? 120.0 : texture(x + dr, y, qr.seed));
      s.truth(x, y) = float(dl);
      const double xr = x - dl;
      s.visible(x, y) = xr >= 0 && front(xr, y, true) == front(x, y, false);
    }
  return s;
}

std::vector<Eigen::Vector2f> randomPoints(int n, int w, int h, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> ux(-2.0f, float(w) + 1.0f), uy(-2.0f, float(h) + 1.0f);
  std::vector<Eigen::Vector2f> p(static_cast<std::size_t>(n));
  for (auto& q : p) q = Eigen::Vector2f(ux(rng), uy(rng));
  return p;
}

void denseAndSparse(HierarchicalZssd& m, const Scene& s, const std::vector<Eigen::Vector2f>& pts,
                    DisparityImage& d, Image<std::uint8_t>& st, std::vector<PointDisparity>& out) {
  m.compute(s.left, s.right, d, &st);
  m.matchPoints(s.left, s.right, pts, out);
}

// Restores the thread count on scope exit (also when a REQUIRE fails).
struct ThreadCountScope {
  int saved = numThreads();
  ~ThreadCountScope() { setNumThreads(saved); }
};

}  // namespace

TEST_CASE("ZSSD reference: offset invariance and exact zero for identical windows", "[zssd]") {
  const auto p = makePair(64, 32, 5.0, 0.0, 0.0, 3u);
  Image<std::uint8_t> brighter(64, 32);
  for (int y = 0; y < 32; ++y)
    for (int x = 0; x < 64; ++x) brighter(x, y) = std::uint8_t(p.right(x, y) + 20);  // <= 250
  for (int window : {3, 7, 13}) {
    for (int x : {20, 33, 45})
      for (int d : {0, 3, 5, 9}) {
        const auto c0 = zssdReference(p.left, p.right, x, 16, d, window);
        const auto c1 = zssdReference(p.left, brighter, x, 16, d, window);
        CHECK(c0 == c1);
        CHECK(c0 >= 0);
      }
    CHECK(zssdReference(p.left, p.left, 30, 16, 0, window) == 0);
  }
  CHECK_THROWS_AS(zssdReference(p.left, p.right, 1, 16, 0, 7), InvalidArgument);
  CHECK_THROWS_AS(zssdReference(p.left, p.right, 30, 16, 0, 8), InvalidArgument);
}

TEST_CASE("ZSSD block kernel is bit-exact with the definition for every window and usable ISA",
          "[zssd][simd]") {
  for (Isa isa : usableIsas())
    for (int window : {3, 5, 7, 9, 11, 13}) blockCostsVsReference(isa, window);
}

TEST_CASE("HierarchicalZssd dense: constant disparity", "[zssd][dense]") {
  const auto p = makePair(320, 120, 23.4, 0.0, 0.0, 5u);
  HierarchicalZssdParams prm;
  prm.num_disparities = 64;
  HierarchicalZssd m(prm);
  DisparityImage disp;
  Image<std::uint8_t> st;
  m.compute(p.left, p.right, disp, &st);
  int valid = 0, bad = 0, total = 0;
  double se = 0;
  for (int y = 10; y < 110; ++y)
    for (int x = 40; x < 310; ++x) {
      ++total;
      if (!disp.valid(x, y)) continue;
      ++valid;
      const double e = disp.at(x, y) - p.disp(x, y);
      se += e * e;
      bad += std::abs(e) > 1.0;
    }
  const double rms = std::sqrt(se / std::max(valid, 1));
  INFO("valid " << valid << " / " << total << ", bad " << bad << ", rms " << rms);
  CHECK(valid > 0.9 * total);
  CHECK(bad < 0.005 * valid);
  CHECK(rms < 0.2);
}

TEST_CASE("HierarchicalZssd dense: slanted plane, offset and gain on the right image",
          "[zssd][dense]") {
  // d = 14 + 0.02 x + 0.01 y; the right image is darker (gain 0.85) and brighter (+25): the
  // zero-mean cost removes the offset; the gain changes the cost but not the minimum.
  for (double gain : {1.0, 0.85}) {
    const auto plain = makePair(360, 140, 14.0, 0.02, 0.01, 9u);
    const auto p = makePair(360, 140, 14.0, 0.02, 0.01, 9u, gain, 25.0);
    HierarchicalZssdParams prm;
    prm.num_disparities = 64;
    HierarchicalZssd m(prm);
    DisparityImage d, d0;
    m.compute(p.left, p.right, d);
    m.compute(plain.left, plain.right, d0);
    const auto truth = [&](int x, int y) { return p.disp(x, y); };
    const Score s = score(d, 50, 350, 8, 132, truth);
    const Score s0 = score(d0, 50, 350, 8, 132, truth);
    INFO("gain " << gain << ": density " << s.density() << " bad " << s.badRate() << " rms "
                 << s.rms << " (without radiometric change: " << s0.density() << ", "
                 << s0.badRate() << ", " << s0.rms << ")");
    CHECK(s.density() > 0.95);
    CHECK(s.badRate() < 0.002);
    CHECK(s.rms < 0.15);
    if (gain == 1.0) CHECK(sameMaps(d, d0));  // offset only: bit-identical results
  }
}

TEST_CASE("HierarchicalZssd dense: sub-pixel accuracy on fractional shifts", "[zssd][dense]") {
  // RMS of the sub-pixel disparity on a fronto-parallel texture, noise-free and with noise
  // sigma = 1 on both images. Measured here: about 0.03 - 0.07 px.
  for (double noise : {0.0, 1.0})
    for (double d0 : {10.0, 10.25, 10.5, 17.8}) {
      const auto p = makePair(300, 100, d0, 0.0, 0.0, 21u, 1.0, 0.0, noise);
      HierarchicalZssdParams prm;
      prm.num_disparities = 48;
      HierarchicalZssd m(prm);
      DisparityImage d;
      m.compute(p.left, p.right, d);
      const Score s = score(d, 60, 290, 6, 94, [&](int, int) { return d0; });
      INFO("d " << d0 << " noise " << noise << ": rms " << s.rms << " density " << s.density());
      CHECK(s.bad == 0);
      CHECK(s.density() > 0.98);
      CHECK(s.rms < 0.1);
    }
}

TEST_CASE("HierarchicalZssd: validity flags (texture, range, border, mask)", "[zssd][flags]") {
  const Scene s = makeScene(320, 120, 31u);
  HierarchicalZssdParams prm;
  prm.num_disparities = 64;
  HierarchicalZssd m(prm);
  DisparityImage d;
  Image<std::uint8_t> st;
  m.compute(s.left, s.right, d, &st);
  const auto status = [&](int x, int y) { return ZssdStatus(st(x, y)); };
  // Invalid pixels carry a reason, valid ones a disparity.
  for (int y = 0; y < 120; ++y)
    for (int x = 0; x < 320; ++x) CHECK((status(x, y) == ZssdStatus::Valid) == d.valid(x, y));
  // Border: the 7x7 window does not fit.
  CHECK(status(2, 50) == ZssdStatus::Border);
  CHECK(status(317, 50) == ZssdStatus::Border);
  CHECK(status(100, 1) == ZssdStatus::Border);
  CHECK(status(100, 118) == ZssdStatus::Border);
  // The constant patch (x 240..279, y 8..47) is untextured.
  long flat = 0, flat_valid = 0;
  for (int y = 14; y < 42; ++y)
    for (int x = 246; x < 274; ++x) {
      ++flat;
      flat_valid += d.valid(x, y);
      CHECK(status(x, y) != ZssdStatus::Valid);
    }
  CHECK(flat_valid == 0);
  // Visible pixels (away from the left image edge): dense and correct. Occluded pixels have
  // no correct answer: most are rejected (left-right checks, max_cost).
  long vis = 0, vis_valid = 0, vis_bad = 0, occ = 0, occ_valid = 0;
  for (int y = 10; y < 110; ++y)
    for (int x = 70; x < 310; ++x) {
      const bool v = s.visible(x, y) != 0;
      const bool ok = d.valid(x, y);
      if (v) {
        ++vis;
        vis_valid += ok;
        vis_bad += ok && std::abs(d.at(x, y) - s.truth(x, y)) > 1.0;
      } else {
        ++occ;
        occ_valid += ok;
      }
    }
  const double vis_density = double(vis_valid) / double(vis);
  const double vis_badrate = double(vis_bad) / double(vis_valid);
  const double occ_kept = double(occ_valid) / double(occ);
  INFO("visible: density " << vis_density << " bad " << vis_badrate << "; occluded (" << occ
                           << " px): kept " << occ_kept);
  CHECK(occ > 2000);
  CHECK(vis_density > 0.75);
  CHECK(vis_badrate < 0.04);
  CHECK(occ_kept < 0.5);

  // Disparities beyond the range: with [0, 24) the boxes (30, 45) cannot be matched.
  HierarchicalZssdParams small = prm;
  small.num_disparities = 24;
  HierarchicalZssd m2(small);
  m2.compute(s.left, s.right, d, &st);
  long box = 0, box_ok = 0;
  for (int y = 40; y < 80; ++y)
    for (int x = 175; x < 215; ++x) {  // inside the d = 45 box, away from its edges
      ++box;
      box_ok += d.valid(x, y) && std::abs(d.at(x, y) - 45.0) <= 1.0;
      if (d.valid(x, y)) CHECK(d.at(x, y) < 24.0f);
    }
  CHECK(box_ok == 0);
  long box_valid = 0;
  for (int y = 40; y < 80; ++y)
    for (int x = 175; x < 215; ++x) box_valid += d.valid(x, y);
  // Out of range windows still find some in-range minimum; max_cost rejects most of them.
  INFO("valid (wrong) pixels in the out-of-range box: " << box_valid << " of " << box);
  CHECK(box_valid < box / 5);

  // Per-column range: columns >= 200 search only [0, 10).
  std::vector<int> lo(320, 0), hi(320, 64);
  for (int x = 200; x < 320; ++x) hi[std::size_t(x)] = 10;
  m.setRange(DisparityRange::perColumn(lo, hi));
  m.compute(s.left, s.right, d, &st);
  for (int y = 10; y < 110; ++y)
    for (int x = 200; x < 314; ++x)
      if (d.valid(x, y)) CHECK(d.at(x, y) < 10.0f);
  m.clearRange();

  // Mask: the left half is invalid.
  Image<std::uint8_t> mask(320, 120, 1);
  for (int y = 0; y < 120; ++y)
    for (int x = 0; x < 160; ++x) mask(x, y) = 0;
  m.setValidMask(mask);
  m.compute(s.left, s.right, d, &st);
  for (int y = 5; y < 115; ++y)
    for (int x = 5; x < 160; ++x) CHECK(status(x, y) == ZssdStatus::Masked);
  long right_valid = 0;
  for (int y = 10; y < 110; ++y)
    for (int x = 160; x < 310; ++x) right_valid += d.valid(x, y);
  CHECK(right_valid > 10000);
  m.clearValidMask();
}

TEST_CASE("HierarchicalZssd: sparse equals dense at the same pixels", "[zssd][sparse]") {
  const Scene s = makeScene(300, 130, 41u);
  auto pts = randomPoints(3000, 300, 130, 5u);
  pts.push_back(Eigen::Vector2f(std::nanf(""), 10.f));
  pts.push_back(Eigen::Vector2f(150.4f, 64.6f));
  for (int levels : {1, 2, 3, 4}) {
    HierarchicalZssdParams prm;
    prm.num_disparities = 64;
    prm.levels = levels;
    HierarchicalZssd m(prm);
    DisparityImage d;
    Image<std::uint8_t> st;
    std::vector<PointDisparity> out;
    denseAndSparse(m, s, pts, d, st, out);
    REQUIRE(out.size() == pts.size());
    long valid = 0, mismatch = 0, border = 0;
    for (std::size_t i = 0; i < pts.size(); ++i) {
      const auto& q = pts[i];
      const float fx = std::floor(q.x() + 0.5f), fy = std::floor(q.y() + 0.5f);
      if (!(fx >= 0 && fx < 300 && fy >= 0 && fy < 130)) {
        CHECK(out[i].status == ZssdStatus::Border);
        CHECK(!out[i].valid());
        ++border;
        continue;
      }
      const int x = int(fx), y = int(fy);
      const bool same =
          out[i].disparity16 == d.raw(x, y) && std::uint8_t(out[i].status) == st(x, y);
      mismatch += !same;
      if (out[i].valid()) {
        ++valid;
        CHECK(out[i].disparity == float(out[i].disparity16) / 16.0f);
        CHECK(out[i].curvature > 0);
        CHECK(out[i].variance > 0);
        CHECK(std::isfinite(out[i].variance));
        CHECK(out[i].cost >= 0);
      }
    }
    INFO("levels " << levels << ": valid " << valid << " border " << border);
    CHECK(mismatch == 0);
    CHECK(valid > 1500);
    CHECK(border > 20);
  }
}

TEST_CASE("HierarchicalZssd: every usable ISA is bit-exact with the scalar code", "[zssd][simd]") {
  const Scene s = makeScene(280, 110, 51u);
  const auto pts = randomPoints(800, 280, 110, 6u);
  for (int levels : {1, 3}) {
    for (int window : {5, 7, 11}) {
      HierarchicalZssdParams prm;
      prm.window = window;
      prm.levels = levels;
      prm.num_disparities = 60;
      prm.min_curvature = 2.0f;
      HierarchicalZssd m0(prm, Isa::Scalar);
      CHECK(m0.isa() == Isa::Scalar);
      DisparityImage d0, d1;
      Image<std::uint8_t> s0, s1;
      std::vector<PointDisparity> p0, p1;
      denseAndSparse(m0, s, pts, d0, s0, p0);
      CHECK(d0.countValid() > 12000);
      for (Isa isa : usableIsas()) {
        HierarchicalZssd m(prm, isa);
        REQUIRE(m.isa() == isa);
        denseAndSparse(m, s, pts, d1, s1, p1);
        bool same = p0.size() == p1.size();
        for (std::size_t i = 0; same && i < p0.size(); ++i)
          same = p0[i].disparity16 == p1[i].disparity16 && p0[i].status == p1[i].status &&
                 p0[i].variance == p1[i].variance && p0[i].cost == p1[i].cost &&
                 p0[i].curvature == p1[i].curvature;
        INFO(isaName(isa) << ", levels " << levels << ", window " << window);
        CHECK(sameMaps(d0, d1));
        CHECK(sameImages(s0, s1));
        CHECK(same);
      }
    }
  }
  // The explicit template forms run the same kernels.
  HierarchicalZssdParams prm;
  prm.num_disparities = 60;
  HierarchicalZssd m(prm, Isa::Scalar);
  DisparityImage d0, d1;
  m.compute(s.left, s.right, d0);
  m.compute<Isa::Scalar>(s.left, s.right, d1);
  CHECK(sameMaps(d0, d1));
  if (isaUsable(Isa::Sse2)) {
    m.compute<Isa::Sse2>(s.left, s.right, d1);
    CHECK(sameMaps(d0, d1));
  }
}

TEST_CASE("HierarchicalZssd and ZssdCost: forcing an unusable or unknown ISA throws",
          "[zssd][simd]") {
  HierarchicalZssd m;
  ZssdCost c;
  CHECK(m.isa() == bestIsa());
  CHECK(c.isa() == bestIsa());
  CHECK(isaUsable(m.isa()));
  for (Isa isa : kAllIsas) {
    INFO(isaName(isa));
    if (isaUsable(isa)) {
      CHECK_NOTHROW(HierarchicalZssd(HierarchicalZssdParams{}, isa));
      CHECK_NOTHROW(ZssdCost(ZssdCostParams{}, isa));
      m.setIsa(isa);
      CHECK(m.isa() == isa);
    } else {
      CHECK_THROWS_AS(HierarchicalZssd(HierarchicalZssdParams{}, isa), InvalidArgument);
      CHECK_THROWS_AS(ZssdCost(ZssdCostParams{}, isa), InvalidArgument);
      CHECK_THROWS_AS(m.setIsa(isa), InvalidArgument);
      CHECK_THROWS_AS(c.setIsa(isa), InvalidArgument);
    }
  }
  // Not an enumerator at all.
  const Isa bogus = static_cast<Isa>(17);
  CHECK_THROWS_AS(HierarchicalZssd(HierarchicalZssdParams{}, bogus), InvalidArgument);
  CHECK_THROWS_AS(ZssdCost(ZssdCostParams{}, bogus), InvalidArgument);
  CHECK_THROWS_AS(m.setIsa(bogus), InvalidArgument);
  // Unknown names (the F6D_ISA spelling).
  CHECK_THROWS_AS(parseIsa("avx1024"), InvalidArgument);
  CHECK_THROWS_AS(parseIsa(""), InvalidArgument);
  CHECK(parseIsa("scalar") == Isa::Scalar);
}

TEST_CASE("HierarchicalZssd: results are identical for 1, 2, 3 and 7 threads", "[zssd][threads]") {
  const Scene s = makeScene(300, 140, 61u);
  const auto pts = randomPoints(500, 300, 140, 7u);
  ThreadCountScope restore;
  for (int levels : {1, 3}) {
    HierarchicalZssdParams prm;
    prm.num_disparities = 64;
    prm.levels = levels;
    DisparityImage ref, d;
    Image<std::uint8_t> rs, st;
    std::vector<PointDisparity> rp, p;
    for (int threads : {1, 2, 3, 7}) {
      setNumThreads(threads);
      REQUIRE(numThreads() == threads);
      HierarchicalZssd m(prm);
      denseAndSparse(m, s, pts, threads == 1 ? ref : d, threads == 1 ? rs : st,
                     threads == 1 ? rp : p);
      if (threads == 1) continue;
      INFO(threads << " threads, levels " << levels);
      CHECK(sameMaps(ref, d));
      CHECK(sameImages(rs, st));
      bool same = rp.size() == p.size();
      for (std::size_t i = 0; same && i < p.size(); ++i)
        same = rp[i].disparity16 == p[i].disparity16 && rp[i].status == p[i].status;
      CHECK(same);
    }
  }
}

TEST_CASE("ZssdCost: prepare and cost rows are identical for 1, 2, 3 and 7 threads",
          "[zssd][cost][threads]") {
  const auto p = makePair(150, 40, 9.0, 0.0, 0.0, 17u);
  const int w = 150, nd = 64;
  std::vector<std::int32_t> sb(w, 0), se(w, nd), vb(w, 0), ve(w);
  std::vector<std::int64_t> off(w);
  for (int x = 0; x < w; ++x) {
    ve[std::size_t(x)] = std::min(nd, x + 1);
    off[std::size_t(x)] = std::int64_t(x) * nd;
  }
  CostRowLayout layout;
  layout.width = w;
  layout.span_begin = sb.data();
  layout.span_end = se.data();
  layout.valid_begin = vb.data();
  layout.valid_end = ve.data();
  layout.offset = off.data();
  layout.row_size = std::int64_t(w) * nd;
  ThreadCountScope restore;
  std::vector<std::uint16_t> ref, rows(std::size_t(w) * nd * 40);
  for (int threads : {1, 2, 3, 7}) {
    setNumThreads(threads);
    ZssdCost cost(ZssdCostParams{5});
    cost.prepare(p.left, p.right);
    for (int y = 0; y < 40; ++y)
      cost.costRow(y, layout, rows.data() + std::size_t(y) * std::size_t(w) * nd);
    if (threads == 1) {
      ref = rows;
      continue;
    }
    INFO(threads << " threads");
    CHECK(rows == ref);
  }
}

TEST_CASE("HierarchicalZssd: workspaces are reused across frames", "[zssd]") {
  const Scene s = makeScene(256, 96, 71u);
  HierarchicalZssd m;
  DisparityImage d;
  m.compute(s.left, s.right, d);
  const std::size_t bytes = m.workspaceBytes();
  CHECK(bytes > 0);
  for (int i = 0; i < 3; ++i) m.compute(s.left, s.right, d);
  CHECK(m.workspaceBytes() == bytes);
}

TEST_CASE("HierarchicalZssd: bad input throws InvalidArgument naming the problem", "[zssd]") {
  const auto p = makePair(200, 80, 10.0, 0.0, 0.0, 3u);
  const auto msg = [](auto&& f) -> std::string {
    try {
      f();
    } catch (const InvalidArgument& e) {
      return e.what();
    }
    return "";
  };
  HierarchicalZssd m;
  DisparityImage d;
  Image<std::uint8_t> empty, small(200, 40);
  CHECK_THAT(msg([&] { m.compute(empty, p.right, d); }), Catch::Contains("left image is empty"));
  CHECK_THAT(msg([&] { m.compute(p.left, small, d); }), Catch::Contains("sizes differ"));
  Image<std::uint8_t> tiny(30, 20, 7);
  CHECK_THAT(msg([&] { m.compute(tiny, tiny, d); }), Catch::Contains("too small"));
  HierarchicalZssdParams bad;
  bad.window = 8;
  CHECK_THAT(msg([&] { m.setParams(bad); }), Catch::Contains("window"));
  bad = {};
  bad.levels = 0;
  CHECK_THAT(msg([&] { m.setParams(bad); }), Catch::Contains("levels"));
  bad = {};
  bad.num_disparities = 0;
  CHECK_THAT(msg([&] { m.setParams(bad); }), Catch::Contains("num_disparities"));
  bad = {};
  bad.texture_threshold = std::nanf("");
  CHECK_THAT(msg([&] { m.setParams(bad); }), Catch::Contains("texture_threshold"));
  m.setRange(DisparityRange::uniform(100, 0, 32));
  CHECK_THAT(msg([&] { m.compute(p.left, p.right, d); }), Catch::Contains("columns"));
  m.clearRange();
  m.setValidMask(Image<std::uint8_t>(10, 10, 1));
  CHECK_THAT(msg([&] { m.compute(p.left, p.right, d); }), Catch::Contains("valid mask"));
  m.clearValidMask();
  std::vector<PointDisparity> out(2);
  CHECK_THAT(msg([&] { m.matchPoints(p.left, p.right, nullptr, 2, out.data()); }),
             Catch::Contains("null"));
  CHECK_NOTHROW(m.compute(p.left, p.right, d));
}

TEST_CASE(
    "ZssdCost policy: costs are the rounded RMS of the exact ZSSD, bit-exact for every usable ISA",
    "[zssd][cost]") {
  static_assert(checkMatchingCost<ZssdCost>());
  const auto p = makePair(150, 40, 9.0, 0.0, 0.0, 13u);
  ZssdCost cost(ZssdCostParams{7});
  cost.prepare(p.left, p.right);
  // One row layout: every column stores disparities [0, 64) (spans of 64).
  const int w = 150, nd = 64;
  std::vector<std::int32_t> sb(w, 0), se(w, nd), vb(w, 0), ve(w);
  std::vector<std::int64_t> off(w);
  for (int x = 0; x < w; ++x) {
    ve[std::size_t(x)] = std::min(nd, x + 1);  // 0 <= x - d
    off[std::size_t(x)] = std::int64_t(x) * nd;
  }
  CostRowLayout layout;
  layout.width = w;
  layout.d_base = 0;
  layout.span_begin = sb.data();
  layout.span_end = se.data();
  layout.valid_begin = vb.data();
  layout.valid_end = ve.data();
  layout.offset = off.data();
  layout.row_size = std::int64_t(w) * nd;
  std::vector<std::uint16_t> row(std::size_t(w) * nd), row2(row.size());
  for (int y : {0, 2, 20, 39}) {
    cost.costRowIsa<Isa::Scalar>(y, layout, row.data());
    long bad = 0, checked = 0;
    for (int x = 0; x < w; ++x)
      for (int dd = 0; dd < ve[std::size_t(x)]; ++dd) {
        const std::int64_t c = cost.exactCost(x, y, dd);
        const double rms = std::sqrt(double(c)) / 49.0;
        const int expect = std::min(ZssdCost::kMaxCost, int(std::lround(16.0 * rms)));
        const int got = row[std::size_t(x) * nd + std::size_t(dd)];
        bad += std::abs(got - expect) > 1;  // float rounding may differ by one at .5
        ++checked;
      }
    CHECK(checked > 4000);
    CHECK(bad == 0);
    for (Isa isa : usableIsas()) {
      ZssdCost c2(ZssdCostParams{7}, isa);
      c2.prepare(p.left, p.right);
      std::fill(row2.begin(), row2.end(), std::uint16_t(0xA5A5));
      c2.costRow(y, layout, row2.data());
      INFO(isaName(isa));
      CHECK(row == row2);
    }
  }
  // The true disparity has the smallest cost in the interior.
  cost.costRow(20, layout, row.data());
  long right = 0, total = 0;
  for (int x = 40; x < 140; ++x) {
    const auto* c = row.data() + std::size_t(x) * nd;
    right += std::min_element(c, c + ve[std::size_t(x)]) - c == 9;
    ++total;
  }
  CHECK(right == total);
  CHECK_THROWS_AS(ZssdCost(ZssdCostParams{4}), InvalidArgument);
  Image<std::uint8_t> other(10, 10, 0);
  CHECK_THROWS_AS(cost.prepare(p.left, other), InvalidArgument);
}

TEST_CASE("HierarchicalZssd on Middlebury v2: bad-1 on valid pixels and density",
          "[zssd][middlebury]") {
  const auto dir = f6d::test::requireData("middlebury_v2");
  struct Case {
    const char* name;
    int scale, ndisp;
    double max_bad, min_density;
  };
  // Limits leave margin over the values measured here (see the report / bench).
  const Case cases[] = {{"tsukuba", 16, 32, 0.11, 0.8}, {"venus", 8, 32, 0.045, 0.72}};
  for (const Case& c : cases) {
    const auto base = dir / c.name;
    const auto L = io::readGray8((base / "im2.png").string());
    const auto R = io::readGray8((base / "im6.png").string());
    const auto G = io::readGray8((base / "disp2.png").string());
    HierarchicalZssdParams prm;
    prm.num_disparities = c.ndisp;
    HierarchicalZssd m(prm);
    DisparityImage d;
    m.compute(L, R, d);
    long gt = 0, valid = 0, bad = 0;
    for (int y = 10; y < L.height() - 10; ++y)
      for (int x = 10; x < L.width() - 10; ++x) {
        if (G(x, y) == 0) continue;
        ++gt;
        if (!d.valid(x, y)) continue;
        ++valid;
        bad += std::abs(d.at(x, y) - double(G(x, y)) / c.scale) > 1.0;
      }
    const double density = double(valid) / double(gt), bad1 = double(bad) / double(valid);
    INFO(c.name << ": bad-1 on valid pixels " << 100 * bad1 << " %, density " << 100 * density
                << " %");
    CHECK(bad1 < c.max_bad);
    CHECK(density > c.min_density);
    std::printf("middlebury %s: bad-1 (valid pixels) %.2f %%, density %.1f %%\n", c.name,
                100 * bad1, 100 * density);
  }
}
