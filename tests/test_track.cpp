// Features and KLT tracking (f6d/track/features.hpp, f6d/track/klt.hpp): the detector against
// a brute-force double-precision response and the corners of synthetic rectangles, masks,
// refilling around existing features, spacing (and its halving in dense regions), counts;
// KLT on known sub-pixel and large shifts with and without prediction, forward-backward and
// texture checks, image borders; every usable ISA bit-exact against the scalar kernels; thread
// counts 1, 2, 3, 7 identical; real data (Middlebury RubberWhale flow, OpenCV's rock pair and
// its pyramidal LK reference); bad input.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <limits>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "f6d/core/parallel.hpp"
#include "f6d/image/filter.hpp"
#include "f6d/io/image_io.hpp"
#include "f6d/track/features.hpp"
#include "f6d/track/klt.hpp"
#include "test_support.hpp"

using namespace f6d;
using namespace f6d::track;
using Vec2 = Eigen::Vector2f;

namespace {

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

/// Blurred random texture, contrast stretched to about [20, 235].
Image<std::uint8_t> texture(int w, int h, unsigned seed, double sigma = 1.5) {
  Image<float> n = test::randomImage<float>(w, h, seed, 0.f, 1.f);
  Image<float> b(w, h);
  gaussianFilter(n.view(), b.view(), sigma);
  float lo = 1e9f, hi = -1e9f;
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) lo = std::min(lo, b(x, y)), hi = std::max(hi, b(x, y));
  Image<std::uint8_t> o(w, h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      o(x, y) = static_cast<std::uint8_t>(std::lround(20.0 + 215.0 * (b(x, y) - lo) / (hi - lo)));
  return o;
}

/// out(x, y) = src(x - dx, y - dy), bilinear, borders clamped: content moves by (+dx, +dy).
Image<std::uint8_t> shifted(const Image<std::uint8_t>& src, double dx, double dy) {
  const int w = src.width(), h = src.height();
  Image<std::uint8_t> o(w, h);
  const auto at = [&](int x, int y) {
    return double(src(std::clamp(x, 0, w - 1), std::clamp(y, 0, h - 1)));
  };
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const double sx = x - dx, sy = y - dy;
      const double fx = std::floor(sx), fy = std::floor(sy);
      const int ix = int(fx), iy = int(fy);
      const double a = sx - fx, b = sy - fy;
      const double v = (1 - b) * ((1 - a) * at(ix, iy) + a * at(ix + 1, iy)) +
                       b * ((1 - a) * at(ix, iy + 1) + a * at(ix + 1, iy + 1));
      o(x, y) = static_cast<std::uint8_t>(std::lround(v));
    }
  return o;
}

/// Independent double-precision Shi-Tomasi response (Sobel / 8, mean over the block).
double refResponse(const Image<std::uint8_t>& img, int x, int y, int B) {
  const int r = B / 2;
  double a = 0, b = 0, c = 0;
  for (int j = -r; j <= r; ++j)
    for (int i = -r; i <= r; ++i) {
      const int u = x + i, v = y + j;
      const auto I = [&](int du, int dv) { return double(img(u + du, v + dv)); };
      const double gx =
          ((I(1, -1) - I(-1, -1)) + 2 * (I(1, 0) - I(-1, 0)) + (I(1, 1) - I(-1, 1))) / 8;
      const double gy =
          ((I(-1, 1) - I(-1, -1)) + 2 * (I(0, 1) - I(0, -1)) + (I(1, 1) - I(1, -1))) / 8;
      a += gx * gx;
      b += gx * gy;
      c += gy * gy;
    }
  const double n = double(B) * B;
  a /= n, b /= n, c /= n;
  return 0.5 * (a + c) - std::sqrt(0.25 * (a - c) * (a - c) + b * b);
}

/// White image with dark axis-aligned rectangles; their corners in `corners`.
Image<std::uint8_t> rectangles(int w, int h, std::vector<Vec2>& corners) {
  Image<std::uint8_t> img(w, h, std::uint8_t(220));
  corners.clear();
  for (int by = 0; by < 3; ++by)
    for (int bx = 0; bx < 5; ++bx) {
      const int x0 = 20 + 45 * bx, y0 = 20 + 45 * by, x1 = x0 + 20 + 3 * bx, y1 = y0 + 18 + 2 * by;
      for (int y = y0; y <= y1; ++y)
        for (int x = x0; x <= x1; ++x) img(x, y) = 40;
      corners.emplace_back(float(x0), float(y0));
      corners.emplace_back(float(x1), float(y0));
      corners.emplace_back(float(x0), float(y1));
      corners.emplace_back(float(x1), float(y1));
    }
  return img;
}

float nearest(const std::vector<Vec2>& pts, const Vec2& p) {
  float best = 1e30f;
  for (const Vec2& q : pts) best = std::min(best, (q - p).norm());
  return best;
}

bool sameVectors(const std::vector<Vec2>& a, const std::vector<Vec2>& b) {
  return a.size() == b.size() &&
         (a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(Vec2)) == 0);
}

struct TrackOut {
  std::vector<Vec2> next;
  std::vector<TrackStatus> status;
  std::vector<float> residual;
  bool operator==(const TrackOut& o) const {
    return sameVectors(next, o.next) && status == o.status &&
           std::memcmp(residual.data(), o.residual.data(), residual.size() * sizeof(float)) == 0;
  }
};

TrackOut runKlt(PyramidalKlt& klt, const std::vector<Vec2>& prev, const std::vector<Vec2>* pred) {
  TrackOut o;
  o.next.resize(prev.size());
  o.status.resize(prev.size());
  o.residual.resize(prev.size());
  klt.track(prev.data(), pred ? pred->data() : nullptr, prev.size(), o.next.data(), o.status.data(),
            o.residual.data());
  return o;
}

/// Points on a grid with a margin.
std::vector<Vec2> gridPoints(int w, int h, int step, int margin, float off = 0.25f) {
  std::vector<Vec2> p;
  for (int y = margin; y < h - margin; y += step)
    for (int x = margin; x < w - margin; x += step) p.emplace_back(x + off, y + 0.5f * off);
  return p;
}

/// Middlebury .flo: "PIEH", int32 w, int32 h, w*h*2 floats.
bool readFlo(const std::string& path, int& w, int& h, std::vector<float>& uv) {
  std::ifstream f(path, std::ios::binary);
  char magic[4];
  if (!f.read(magic, 4) || std::memcmp(magic, "PIEH", 4) != 0) return false;
  std::int32_t ww, hh;
  f.read(reinterpret_cast<char*>(&ww), 4);
  f.read(reinterpret_cast<char*>(&hh), 4);
  if (!f || ww <= 0 || hh <= 0) return false;
  w = ww, h = hh;
  uv.resize(std::size_t(w) * std::size_t(h) * 2);
  return bool(
      f.read(reinterpret_cast<char*>(uv.data()), std::streamsize(uv.size() * sizeof(float))));
}

/// The points of an OpenCV FileStorage XML matrix (n x 2 floats, ".Nan" for NaN).
std::vector<Vec2> readCvPoints(const std::string& path) {
  std::ifstream f(path);
  std::stringstream ss;
  ss << f.rdbuf();
  std::string s = ss.str();
  const auto a = s.find("<data>"), b = s.find("</data>");
  REQUIRE(a != std::string::npos);
  REQUIRE(b != std::string::npos);
  std::istringstream in(s.substr(a + 6, b - a - 6));
  std::vector<float> v;
  std::string tok;
  while (in >> tok) v.push_back(tok.find("Nan") != std::string::npos ? kNaN : std::stof(tok));
  std::vector<Vec2> p;
  for (std::size_t i = 0; i + 1 < v.size(); i += 2) p.emplace_back(v[i], v[i + 1]);
  return p;
}

}  // namespace

// ============================================================================ detector

TEST_CASE("detector response equals a double-precision reference", "[track][detector]") {
  const Image<std::uint8_t> img = texture(97, 61, 11);
  for (int B : {3, 5, 7}) {
    DetectorParams p;
    p.block_size = B;
    ShiTomasiDetector det(p, Isa::Scalar);
    std::vector<Vec2> out;
    det.detect(img, {}, {}, nullptr, 0, 100, out);
    const Image<float>& R = det.response();
    REQUIRE(R.width() == 97);
    REQUIRE(R.height() == 61);
    const int m = B / 2 + 1;
    double worst = 0, scale = 0;
    for (int y = m; y < 61 - m; ++y)
      for (int x = m; x < 97 - m; ++x) scale = std::max(scale, refResponse(img, x, y, B));
    for (int y = 0; y < 61; ++y)
      for (int x = 0; x < 97; ++x) {
        const bool in = x >= m && y >= m && x < 97 - m && y < 61 - m;
        const double ref = in ? std::max(0.0, refResponse(img, x, y, B)) : 0.0;
        worst = std::max(worst, std::abs(double(R(x, y)) - ref));
      }
    INFO("block " << B << " worst " << worst << " scale " << scale);
    CHECK(scale > 10.0);
    CHECK(worst <= 1e-5 * scale);
  }
}

TEST_CASE("detector finds the corners of rectangles at the right pixels", "[track][detector]") {
  std::vector<Vec2> corners;
  const Image<std::uint8_t> img = rectangles(260, 160, corners);
  ShiTomasiDetector det;
  std::vector<Vec2> out;
  std::vector<float> scores;
  det.detect(img, {}, {}, nullptr, 0, 1000, out, &scores);
  REQUIRE(scores.size() == out.size());
  CHECK(out.size() == corners.size());
  for (const Vec2& c : corners) CHECK(nearest(out, c) <= 1.5f);
  for (const Vec2& f : out) CHECK(nearest(corners, f) <= 1.5f);
  for (std::size_t i = 1; i < scores.size(); ++i) CHECK(scores[i] <= scores[i - 1]);
}

TEST_CASE("detector respects the mask, the count and the border", "[track][detector]") {
  const Image<std::uint8_t> img = texture(200, 150, 3);
  ShiTomasiDetector det;
  std::vector<Vec2> all, masked, few;
  det.detect(img, {}, {}, nullptr, 0, 5000, all);
  REQUIRE(all.size() > 150);
  Image<std::uint8_t> mask(200, 150, std::uint8_t(0));
  for (int y = 0; y < 150; ++y)
    for (int x = 100; x < 200; ++x) mask(x, y) = 1;
  det.detect(img, mask, {}, nullptr, 0, 5000, masked);
  REQUIRE(!masked.empty());
  for (const Vec2& p : masked) CHECK(p.x() >= 100.f);
  for (const Vec2& p : all) {
    CHECK(p.x() >= 8.f);
    CHECK(p.y() >= 8.f);
    CHECK(p.x() < 192.f);
    CHECK(p.y() < 142.f);
  }
  det.detect(img, {}, {}, nullptr, 0, 10, few);
  REQUIRE(few.size() == 10);
  CHECK(std::equal(few.begin(), few.end(), all.begin()));
  DetectorParams p;
  p.max_features = 7;
  ShiTomasiDetector det7(p);
  det7.detect(img, {}, {}, nullptr, 0, 5000, few);
  CHECK(few.size() == 7);
}

TEST_CASE("detector spacing, dense halving and existing features", "[track][detector]") {
  const Image<std::uint8_t> img = texture(240, 160, 5, 1.0);
  DetectorParams p;
  p.min_distance = 9;
  p.quality = 0.001f;
  ShiTomasiDetector det(p);
  std::vector<Vec2> all;
  det.detect(img, {}, {}, nullptr, 0, 10000, all);
  REQUIRE(all.size() > 100);
  const auto minPair = [](const std::vector<Vec2>& a, float xlo, float xhi) {
    float m = 1e30f;
    for (std::size_t i = 0; i < a.size(); ++i)
      for (std::size_t j = i + 1; j < a.size(); ++j)
        if (a[i].x() >= xlo && a[i].x() < xhi && a[j].x() >= xlo && a[j].x() < xhi)
          m = std::min(m, (a[i] - a[j]).norm());
    return m;
  };
  CHECK(minPair(all, 0.f, 1e9f) >= 9.f);

  // Dense right half: spacing 4.5 there, 9 elsewhere; more features on the right.
  Image<std::uint8_t> dense(240, 160, std::uint8_t(0));
  for (int y = 0; y < 160; ++y)
    for (int x = 120; x < 240; ++x) dense(x, y) = 255;
  std::vector<Vec2> dn;
  det.detect(img, {}, dense, nullptr, 0, 10000, dn);
  CHECK(minPair(dn, 0.f, 120.f) >= 9.f);
  CHECK(minPair(dn, 120.f, 1e9f) >= 4.5f);
  CHECK(minPair(dn, 120.f, 1e9f) < 9.f);
  const auto count = [](const std::vector<Vec2>& a, float xlo) {
    return std::count_if(a.begin(), a.end(), [&](const Vec2& q) { return q.x() >= xlo; });
  };
  CHECK(count(dn, 120.f) > 2 * count(all, 120.f));

  // Existing features block their neighbourhood: refilling returns only the other ones.
  const std::size_t half = all.size() / 2;
  std::vector<Vec2> existing(all.begin(), all.begin() + long(half));
  existing.emplace_back(kNaN, 3.f);    // ignored
  existing.emplace_back(-50.f, 1e6f);  // ignored
  std::vector<Vec2> refill;
  det.detect(img, {}, {}, existing.data(), existing.size(), 10000, refill);
  REQUIRE(!refill.empty());
  for (const Vec2& q : refill)
    CHECK(nearest(std::vector<Vec2>(all.begin(), all.begin() + long(half)), q) >= 9.f);
  // Everything blocked: nothing new.
  det.detect(img, {}, {}, all.data(), all.size(), 10000, refill);
  std::size_t near_all = 0;
  for (const Vec2& q : refill) near_all += nearest(all, q) < 9.f;
  CHECK(near_all == 0);
  CHECK(refill.size() < all.size() / 10);
}

TEST_CASE("detector: every ISA bit-exact and thread counts identical", "[track][detector][isa]") {
  const Image<std::uint8_t> img = texture(203, 117, 17, 1.2);
  Image<std::uint8_t> mask(203, 117, std::uint8_t(1)), dense(203, 117, std::uint8_t(0));
  for (int y = 0; y < 40; ++y)
    for (int x = 0; x < 60; ++x) mask(x, y) = 0;
  for (int y = 60; y < 117; ++y)
    for (int x = 0; x < 203; ++x) dense(x, y) = 1;
  const std::vector<Vec2> existing = {{50.f, 50.f}, {150.5f, 80.25f}};
  for (int B : {3, 5, 9}) {
    DetectorParams p;
    p.block_size = B;
    p.quality = 0.002f;
    ShiTomasiDetector ref(p, Isa::Scalar);
    std::vector<Vec2> r;
    std::vector<float> rs;
    ref.detect(img, mask, dense, existing.data(), existing.size(), 5000, r, &rs);
    REQUIRE(r.size() > 50);
    for (Isa isa : usableIsas()) {
      ShiTomasiDetector d(p, isa);
      std::vector<Vec2> o;
      std::vector<float> os;
      d.detect(img, mask, dense, existing.data(), existing.size(), 5000, o, &os);
      INFO("isa " << isaName(isa) << " block " << B);
      CHECK(test::sameImage(d.response(), ref.response()));
      CHECK(sameVectors(o, r));
      CHECK(os == rs);
    }
  }
  const int saved = numThreads();
  std::vector<Vec2> base;
  Image<float> base_resp;
  for (int t : {1, 2, 3, 7}) {
    setNumThreads(t);
    ShiTomasiDetector d;
    std::vector<Vec2> o;
    d.detect(img, mask, dense, nullptr, 0, 5000, o);
    if (t == 1) {
      base = o;
      base_resp = d.response();
    } else {
      INFO("threads " << t);
      CHECK(sameVectors(o, base));
      CHECK(test::sameImage(d.response(), base_resp));
    }
  }
  setNumThreads(saved);
}

TEST_CASE("detector rejects bad input", "[track][detector][errors]") {
  const Image<std::uint8_t> img = texture(64, 48, 1);
  ShiTomasiDetector det;
  std::vector<Vec2> out;
  CHECK_THROWS_AS(det.detect(ImageView<const std::uint8_t>(), {}, {}, nullptr, 0, 10, out),
                  InvalidArgument);
  Image<std::uint8_t> small(10, 10, std::uint8_t(1));
  CHECK_THROWS_AS(det.detect(img, small, {}, nullptr, 0, 10, out), InvalidArgument);
  CHECK_THROWS_AS(det.detect(img, {}, small, nullptr, 0, 10, out), InvalidArgument);
  CHECK_THROWS_AS(det.detect(img, {}, {}, nullptr, 3, 10, out), InvalidArgument);
  CHECK_THROWS_AS(det.detect(img, {}, {}, nullptr, 0, -1, out), InvalidArgument);
  const auto bad = [](auto edit) {
    DetectorParams p;
    edit(p);
    return p;
  };
  CHECK_THROWS_AS(ShiTomasiDetector(bad([](DetectorParams& p) { p.max_features = 0; })),
                  InvalidArgument);
  CHECK_THROWS_AS(ShiTomasiDetector(bad([](DetectorParams& p) { p.max_features = 10001; })),
                  InvalidArgument);
  CHECK_THROWS_AS(ShiTomasiDetector(bad([](DetectorParams& p) { p.min_distance = -1; })),
                  InvalidArgument);
  CHECK_THROWS_AS(ShiTomasiDetector(bad([](DetectorParams& p) { p.block_size = 4; })),
                  InvalidArgument);
  CHECK_THROWS_AS(ShiTomasiDetector(bad([](DetectorParams& p) { p.block_size = 1; })),
                  InvalidArgument);
  CHECK_THROWS_AS(ShiTomasiDetector(bad([](DetectorParams& p) { p.quality = kNaN; })),
                  InvalidArgument);
  CHECK_THROWS_AS(ShiTomasiDetector(bad([](DetectorParams& p) { p.quality = 1.5f; })),
                  InvalidArgument);
  CHECK_THROWS_AS(ShiTomasiDetector(bad([](DetectorParams& p) { p.min_eigenvalue = -1.f; })),
                  InvalidArgument);
  CHECK_THROWS_AS(ShiTomasiDetector(bad([](DetectorParams& p) { p.border = -2; })),
                  InvalidArgument);
  // A tiny image gives no features, not an error.
  Image<std::uint8_t> tiny(5, 5, std::uint8_t(9));
  det.detect(tiny, {}, {}, nullptr, 0, 10, out);
  CHECK(out.empty());
}

// ============================================================================ KLT

TEST_CASE("KLT recovers sub-pixel shifts", "[track][klt]") {
  const Image<std::uint8_t> a = texture(320, 240, 21, 2.0);
  ShiTomasiDetector det;
  std::vector<Vec2> pts;
  det.detect(a, {}, {}, nullptr, 0, 400, pts);
  std::vector<Vec2> inner;
  for (const Vec2& p : pts)
    if (p.x() > 20 && p.y() > 20 && p.x() < 300 && p.y() < 220) inner.push_back(p);
  REQUIRE(inner.size() > 150);
  const double shifts[][2] = {{0.3, -0.7}, {1.45, 0.6}, {-2.25, 3.1}, {4.8, -0.15}};
  for (const auto& s : shifts) {
    const Image<std::uint8_t> b = shifted(a, s[0], s[1]);
    PyramidalKlt klt;
    klt.pushFrame(a);
    klt.pushFrame(b);
    const TrackOut o = runKlt(klt, inner, nullptr);
    double sum = 0, worst = 0;
    int ok = 0;
    for (std::size_t i = 0; i < inner.size(); ++i) {
      if (o.status[i] != TrackStatus::kTracked) continue;
      ++ok;
      const double e =
          std::hypot(o.next[i].x() - inner[i].x() - s[0], o.next[i].y() - inner[i].y() - s[1]);
      sum += e;
      worst = std::max(worst, e);
    }
    INFO("shift " << s[0] << ", " << s[1] << ": tracked " << ok << " / " << inner.size()
                  << ", mean error " << sum / ok << ", worst " << worst);
    CHECK(ok >= int(0.97 * inner.size()));
    CHECK(sum / ok < 0.05);
    CHECK(worst < 0.2);
  }
}

TEST_CASE("KLT: a prediction makes shifts beyond the pyramid's reach trackable", "[track][klt]") {
  const Image<std::uint8_t> a = texture(400, 300, 23, 2.0);
  const double sx = 37.3, sy = -21.6;
  const Image<std::uint8_t> b = shifted(a, sx, sy);
  const std::vector<Vec2> pts = gridPoints(400, 300, 14, 50);
  KltParams kp;
  kp.levels = 2;
  PyramidalKlt klt(kp);
  klt.pushFrame(a);
  klt.pushFrame(b);
  std::mt19937 rng(5);
  std::normal_distribution<float> noise(0.f, 1.0f);
  std::vector<Vec2> pred(pts.size());
  for (std::size_t i = 0; i < pts.size(); ++i)
    pred[i] = pts[i] + Vec2(float(sx) + noise(rng), float(sy) + noise(rng));
  const auto good = [&](const TrackOut& o) {
    int n = 0;
    for (std::size_t i = 0; i < pts.size(); ++i)
      n += o.status[i] == TrackStatus::kTracked &&
           std::hypot(o.next[i].x() - pts[i].x() - sx, o.next[i].y() - pts[i].y() - sy) < 0.1;
    return n;
  };
  const TrackOut without = runKlt(klt, pts, nullptr);
  const TrackOut with = runKlt(klt, pts, &pred);
  INFO("points " << pts.size() << ", good without prediction " << good(without) << ", with "
                 << good(with));
  CHECK(good(without) < int(0.1 * pts.size()));
  CHECK(good(with) >= int(0.95 * pts.size()));
  // Mixed: NaN entries are points without prediction (all levels from the previous position).
  std::vector<Vec2> mixed = pred;
  for (std::size_t i = 0; i < mixed.size(); i += 2) mixed[i] = Vec2(kNaN, kNaN);
  const TrackOut m = runKlt(klt, pts, &mixed);
  for (std::size_t i = 0; i < pts.size(); ++i) {
    const TrackOut& expect = (i % 2 == 0) ? without : with;
    CHECK(m.status[i] == expect.status[i]);
    CHECK(m.next[i] == expect.next[i]);
  }
}

TEST_CASE("KLT drops occluded points (forward-backward) and textureless ones", "[track][klt]") {
  Image<std::uint8_t> a = texture(320, 240, 31, 2.0);
  Image<std::uint8_t> b = shifted(a, 1.5, 0.5);
  const Image<std::uint8_t> occ = texture(320, 240, 99, 2.0);
  for (int y = 100; y < 160; ++y)
    for (int x = 100; x < 180; ++x) b(x, y) = occ(x, y);  // an occluder with other texture
  for (int y = 20; y < 60; ++y)
    for (int x = 20; x < 70; ++x) b(x, y) = a(x, y) = 128;  // flat
  std::vector<Vec2> in_occ, visible;
  for (const Vec2& p : gridPoints(320, 240, 7, 25))
    if (p.x() >= 112 && p.x() < 168 && p.y() >= 112 && p.y() < 148)
      in_occ.push_back(p);
    else if ((p.x() < 90 || p.x() > 190 || p.y() < 90 || p.y() > 170) &&
             !(p.x() < 80 && p.y() < 70))
      visible.push_back(p);
  KltParams kp;
  kp.max_residual = 1e6f;  // only the forward-backward check
  PyramidalKlt klt(kp);
  klt.pushFrame(a);
  klt.pushFrame(b);
  const TrackOut o = runKlt(klt, in_occ, nullptr);
  int dropped = 0, fb = 0;
  for (TrackStatus s : o.status)
    dropped += s != TrackStatus::kTracked, fb += s == TrackStatus::kForwardBackward;
  INFO("occluded " << in_occ.size() << ", dropped " << dropped << ", by forward-backward " << fb);
  CHECK(dropped >= int(0.75 * in_occ.size()));
  CHECK(fb >= int(0.5 * in_occ.size()));
  const TrackOut v = runKlt(klt, visible, nullptr);
  int kept = 0;
  for (TrackStatus s : v.status) kept += s == TrackStatus::kTracked;
  CHECK(kept >= int(0.97 * visible.size()));
  // Without the forward-backward check and the residual test the occluded points are "tracked".
  kp.fb_threshold = 0.f;
  klt.setParams(kp);
  const TrackOut o2 = runKlt(klt, in_occ, nullptr);
  int kept2 = 0;
  for (TrackStatus s : o2.status) kept2 += s == TrackStatus::kTracked;
  CHECK(kept2 > dropped / 2);
  // The residual test alone also drops them.
  kp.max_residual = 8.f;
  klt.setParams(kp);
  const TrackOut o3 = runKlt(klt, in_occ, nullptr);
  int res = 0;
  for (TrackStatus s : o3.status) res += s == TrackStatus::kResidual;
  CHECK(res >= int(0.8 * in_occ.size()));
  // A point in the flat square has no texture.
  const std::vector<Vec2> flat = {{45.f, 40.f}};
  const TrackOut f = runKlt(klt, flat, nullptr);
  CHECK(f.status[0] == TrackStatus::kNoTexture);
  CHECK(std::isnan(f.residual[0]));
}

TEST_CASE("KLT: points leaving the image are lost", "[track][klt]") {
  const Image<std::uint8_t> a = texture(200, 160, 41, 2.0);
  const Image<std::uint8_t> b = shifted(a, -6.0, 0.0);
  PyramidalKlt klt;
  klt.pushFrame(a);
  klt.pushFrame(b);
  const std::vector<Vec2> pts = {
      {3.f, 80.f}, {100.f, 80.f}, {-1.f, 50.f}, {50.f, 170.f}, {kNaN, 5.f}};
  const TrackOut o = runKlt(klt, pts, nullptr);
  CHECK(o.status[0] == TrackStatus::kOutOfImage);
  CHECK(o.status[1] == TrackStatus::kTracked);
  F6D_CHECK_NEAR(o.next[1].x(), 94.0, 0.1);
  CHECK(o.status[2] == TrackStatus::kOutOfImage);
  CHECK(o.status[3] == TrackStatus::kOutOfImage);
  CHECK(o.status[4] == TrackStatus::kOutOfImage);
  // A prediction far outside the image: lost, not a crash.
  const std::vector<Vec2> pred = {
      {-500.f, 80.f}, {1e30f, 1e30f}, {kNaN, kNaN}, {kNaN, 0.f}, {0.f, 0.f}};
  const TrackOut p = runKlt(klt, pts, &pred);
  CHECK(p.status[0] == TrackStatus::kOutOfImage);
  CHECK(p.status[1] == TrackStatus::kOutOfImage);
  CHECK(p.status[2] == TrackStatus::kOutOfImage);
}

TEST_CASE("KLT: every ISA bit-exact, thread counts identical", "[track][klt][isa]") {
  const Image<std::uint8_t> a = texture(211, 157, 51, 1.5);
  const Image<std::uint8_t> b = shifted(a, 2.3, -1.7);
  std::vector<Vec2> pts = gridPoints(211, 157, 6, 0, 0.37f);
  pts.emplace_back(210.9f, 156.9f);
  pts.emplace_back(0.f, 0.f);
  std::vector<Vec2> pred(pts.size());
  std::mt19937 rng(9);
  std::normal_distribution<float> noise(0.f, 1.5f);
  for (std::size_t i = 0; i < pts.size(); ++i)
    pred[i] = (i % 3 == 0) ? Vec2(kNaN, kNaN)
                           : Vec2(pts[i] + Vec2(2.3f + noise(rng), -1.7f + noise(rng)));
  for (int w : {7, 11, 21, 41}) {
    KltParams kp;
    kp.window = w;
    kp.levels = 3;
    kp.levels_predicted = 2;
    PyramidalKlt ref(kp, Isa::Scalar);
    ref.pushFrame(a);
    ref.pushFrame(b);
    const TrackOut r = runKlt(ref, pts, &pred);
    int tracked = 0;
    for (TrackStatus s : r.status) tracked += s == TrackStatus::kTracked;
    CHECK(tracked > int(pts.size() / 2));
    for (Isa isa : usableIsas()) {
      PyramidalKlt k(kp, isa);
      k.pushFrame(a);
      k.pushFrame(b);
      INFO("isa " << isaName(isa) << " window " << w);
      CHECK(runKlt(k, pts, &pred) == r);
      k.setIsa(Isa::Scalar);
      CHECK(runKlt(k, pts, &pred) == r);
    }
  }
  const int saved = numThreads();
  TrackOut base;
  for (int t : {1, 2, 3, 7}) {
    setNumThreads(t);
    PyramidalKlt k;
    k.pushFrame(a);
    k.pushFrame(b);
    const TrackOut o = runKlt(k, pts, &pred);
    if (t == 1)
      base = o;
    else
      CHECK(o == base);
  }
  setNumThreads(saved);
}

TEST_CASE("KLT: frames are swapped, the earlier frame becomes the reference", "[track][klt]") {
  const Image<std::uint8_t> a = texture(160, 120, 61, 2.0);
  const Image<std::uint8_t> b = shifted(a, 1.0, 0.0), c = shifted(a, 3.0, 0.0);
  PyramidalKlt klt;
  CHECK_FALSE(klt.hasPrevious());
  klt.pushFrame(a);
  CHECK_FALSE(klt.hasPrevious());
  klt.pushFrame(b);
  CHECK(klt.hasPrevious());
  klt.pushFrame(c);  // b -> c: +2 px
  const std::vector<Vec2> pts = {{80.f, 60.f}, {50.f, 70.f}};
  const TrackOut o = runKlt(klt, pts, nullptr);
  for (std::size_t i = 0; i < pts.size(); ++i) {
    CHECK(o.status[i] == TrackStatus::kTracked);
    F6D_CHECK_NEAR(o.next[i].x() - pts[i].x(), 2.0, 0.05);
    F6D_CHECK_NEAR(o.next[i].y() - pts[i].y(), 0.0, 0.05);
  }
}

TEST_CASE("KLT on Middlebury RubberWhale against the ground-truth flow", "[track][klt][data]") {
  const auto dir = test::requireData("optical_flow");
  const Image<std::uint8_t> a = io::readGray8((dir / "RubberWhale1.png").string());
  const Image<std::uint8_t> b = io::readGray8((dir / "RubberWhale2.png").string());
  int fw = 0, fh = 0;
  std::vector<float> flo;
  REQUIRE(readFlo((dir / "RubberWhale.flo").string(), fw, fh, flo));
  REQUIRE(fw == a.width());
  REQUIRE(fh == a.height());
  ShiTomasiDetector det;
  std::vector<Vec2> pts;
  det.detect(a, {}, {}, nullptr, 0, 2000, pts);
  REQUIRE(pts.size() > 300);
  PyramidalKlt klt;
  klt.pushFrame(a);
  klt.pushFrame(b);
  const TrackOut o = runKlt(klt, pts, nullptr);
  double sum = 0;
  int n = 0, tracked = 0, bad = 0;
  for (std::size_t i = 0; i < pts.size(); ++i) {
    if (o.status[i] != TrackStatus::kTracked) continue;
    ++tracked;
    const std::size_t k = (std::size_t(pts[i].y()) * std::size_t(fw) + std::size_t(pts[i].x())) * 2;
    if (!(std::abs(flo[k]) < 1e9f && std::abs(flo[k + 1]) < 1e9f)) continue;
    const double e =
        std::hypot(o.next[i].x() - pts[i].x() - flo[k], o.next[i].y() - pts[i].y() - flo[k + 1]);
    sum += e;
    bad += e > 1.0;
    ++n;
  }
  const double epe = sum / std::max(1, n);
  std::printf(
      "RubberWhale: %zu features, %d tracked, %d with GT, mean EPE %.4f px, %d above 1 px\n",
      pts.size(), tracked, n, epe, bad);
  // Measured: 1147 features, 1127 tracked, mean EPE 0.194 px, 45 of 1116 above 1 px;
  // cv::calcOpticalFlowPyrLK at the same points and settings agrees to 0.006 px
  // (bench/compare_track.cpp).
  CHECK(tracked >= int(0.85 * pts.size()));
  CHECK(n > 300);
  CHECK(epe < 0.22);
  CHECK(bad <= n / 20);
}

TEST_CASE("KLT on OpenCV's rock pair against OpenCV's pyramidal LK", "[track][klt][data]") {
  const auto dir = test::requireData("optical_flow");
  const Image<std::uint8_t> a = io::readGray8((dir / "rock_1.bmp").string());
  const Image<std::uint8_t> b = io::readGray8((dir / "rock_2.bmp").string());
  const std::vector<Vec2> prev = readCvPoints((dir / "lk_prev.dat").string());
  const std::vector<Vec2> ref = readCvPoints((dir / "lk_next.dat").string());
  REQUIRE(prev.size() == 454);
  REQUIRE(ref.size() == 454);
  KltParams kp;
  kp.window = 41;
  kp.levels = 4;
  kp.max_iterations = 30;
  kp.epsilon = 0.01f;
  kp.fb_threshold = 0.f;
  kp.max_residual = 1e6f;
  PyramidalKlt klt(kp);
  klt.pushFrame(a);
  klt.pushFrame(b);
  const TrackOut o = runKlt(klt, prev, nullptr);
  int compared = 0, exceed = 0, nan_ref = 0;
  double max_err = 0;
  for (std::size_t i = 0; i < prev.size(); ++i) {
    if (o.status[i] != TrackStatus::kTracked) continue;
    if (!ref[i].allFinite()) {
      ++nan_ref;
      continue;
    }
    const double e = std::abs(o.next[i].x() - ref[i].x()) + std::abs(o.next[i].y() - ref[i].y());
    max_err = std::max(max_err, e);
    exceed += e > 0.3;
    ++compared;
  }
  int ref_found = 0;
  for (const Vec2& r : ref) ref_found += r.allFinite();
  std::printf(
      "rock: OpenCV found %d, f6d compared %d, max L1 %.4f px, %d above 0.3 px, %d tracked where "
      "OpenCV lost the point\n",
      ref_found, compared, max_err, exceed, nan_ref);
  // Measured: all 386 points OpenCV found are tracked, max L1 0.84 px, 7 above 0.3 px (the
  // windows of those reach 20 px beyond the left edge); 19 tracked where the reference has
  // none (OpenCV's own test only compares the points OpenCV tracks).
  CHECK(compared >= ref_found - 10);
  CHECK(max_err <= 1.0);
  CHECK(exceed <= 8);
  CHECK(nan_ref <= 25);
}

TEST_CASE("KLT rejects bad input", "[track][klt][errors]") {
  const Image<std::uint8_t> a = texture(64, 48, 1);
  PyramidalKlt klt;
  CHECK_THROWS_AS(klt.pushFrame(ImageView<const std::uint8_t>()), InvalidArgument);
  Vec2 p(10.f, 10.f), q;
  TrackStatus s;
  CHECK_THROWS_AS(klt.track(&p, nullptr, 1, &q, &s), InvalidArgument);  // no frames
  klt.pushFrame(a);
  CHECK_THROWS_AS(klt.track(&p, nullptr, 1, &q, &s), InvalidArgument);  // one frame
  const Image<std::uint8_t> other = texture(65, 48, 2);
  CHECK_THROWS_AS(klt.pushFrame(other), InvalidArgument);
  klt.pushFrame(a);
  CHECK_THROWS_AS(klt.track(nullptr, nullptr, 1, &q, &s), InvalidArgument);
  CHECK_THROWS_AS(klt.track(&p, nullptr, 1, nullptr, &s), InvalidArgument);
  CHECK_THROWS_AS(klt.track(&p, nullptr, 1, &q, nullptr), InvalidArgument);
  CHECK_NOTHROW(klt.track(nullptr, nullptr, 0, nullptr, nullptr));
  klt.reset();
  CHECK_FALSE(klt.hasPrevious());
  CHECK_NOTHROW(klt.pushFrame(other));
  const auto bad = [](auto edit) {
    KltParams kp;
    edit(kp);
    return kp;
  };
  CHECK_THROWS_AS(PyramidalKlt(bad([](KltParams& k) { k.window = 10; })), InvalidArgument);
  CHECK_THROWS_AS(PyramidalKlt(bad([](KltParams& k) { k.window = 65; })), InvalidArgument);
  CHECK_THROWS_AS(PyramidalKlt(bad([](KltParams& k) { k.levels = 0; })), InvalidArgument);
  CHECK_THROWS_AS(PyramidalKlt(bad([](KltParams& k) { k.levels_predicted = 4; })), InvalidArgument);
  CHECK_THROWS_AS(PyramidalKlt(bad([](KltParams& k) { k.max_iterations = 0; })), InvalidArgument);
  CHECK_THROWS_AS(PyramidalKlt(bad([](KltParams& k) { k.epsilon = 0.f; })), InvalidArgument);
  CHECK_THROWS_AS(PyramidalKlt(bad([](KltParams& k) { k.max_residual = kNaN; })), InvalidArgument);
  CHECK_THROWS_AS(PyramidalKlt(bad([](KltParams& k) { k.fb_threshold = kNaN; })), InvalidArgument);
  CHECK_THROWS_AS(PyramidalKlt(bad([](KltParams& k) { k.min_eigenvalue = -1.f; })),
                  InvalidArgument);
  CHECK(std::string(trackStatusName(TrackStatus::kForwardBackward)) == "forward-backward");
}
