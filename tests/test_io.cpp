// Image file I/O: round trips for every format and pixel type, real files checked against an
// independent decoder, and every kind of broken input (missing, empty, garbage, truncated,
// corrupt) raising the documented error with the file name.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "f6d/image/convert.hpp"
#include "f6d/image/image.hpp"
#include "f6d/io/image_io.hpp"
#include "test_support.hpp"

using namespace f6d;
using f6d::test::randomImage;
namespace fs = std::filesystem;

namespace {

std::vector<std::uint8_t> fileBytes(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::vector<std::uint8_t>(std::istreambuf_iterator<char>(in), {});
}

void putBytes(const fs::path& p, const std::uint8_t* d, std::size_t n) {
  std::ofstream out(p, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(d), static_cast<std::streamsize>(n));
  REQUIRE(out.good());
}
void putBytes(const fs::path& p, const std::vector<std::uint8_t>& b) {
  putBytes(p, b.data(), b.size());
}
void putText(const fs::path& p, const std::string& s) {
  putBytes(p, reinterpret_cast<const std::uint8_t*>(s.data()), s.size());
}

// A view of a larger image, so that stride != width.
template <typename T>
ImageView<const T> asRoi(Image<T>& holder, const Image<T>& img) {
  holder = Image<T>(img.width() + 9, img.height() + 3);
  auto roi = holder.roi(5, 2, img.width(), img.height());
  roi.copyFrom(img);
  return roi;
}

template <typename A, typename B>
bool samePixels(const A& a, const B& b) {
  if (a.width() != b.width() || a.height() != b.height()) return false;
  for (int y = 0; y < a.height(); ++y)
    for (int x = 0; x < a.width(); ++x)
      if (!(a(x, y) == b(x, y))) return false;
  return true;
}

bool bitEqual(const Image<float>& a, const Image<float>& b) {
  if (a.size() != b.size()) return false;
  for (int y = 0; y < a.height(); ++y)
    if (std::memcmp(a.row(y), b.row(y), sizeof(float) * a.width()) != 0) return false;
  return true;
}

std::size_t filesIn(const fs::path& dir) {
  std::size_t n = 0;
  for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir)) ++n;
  return n;
}

// Runs f, which must throw exactly E (or a subclass) whose message names `name`.
template <typename E, typename F>
void requireThrowsNaming(F&& f, const std::string& name, const std::string& extra = "") {
  bool thrown = false;
  try {
    f();
  } catch (const E& e) {
    thrown = true;
    const std::string msg = e.what();
    INFO("message: " << msg);
    CHECK(msg.find(name) != std::string::npos);
    if (!extra.empty()) CHECK(msg.find(extra) != std::string::npos);
  }
  CHECK(thrown);
}

}  // namespace

TEST_CASE("PNG round trips: 8/16-bit gray and RGB, ROI input", "[io]") {
  const fs::path dir = test::scratchDir("io-png");
  Image<std::uint8_t> h8;
  const auto g8 = randomImage<std::uint8_t>(37, 23, 1);
  io::writeImage((dir / "g8.png").string(), asRoi(h8, g8));
  CHECK(samePixels(io::readGray8((dir / "g8.png").string()), g8));

  Image<std::uint16_t> h16;
  const auto g16 = randomImage<std::uint16_t>(41, 19, 2);
  io::writeImage((dir / "g16.PNG").string(), asRoi(h16, g16));  // extension case-insensitive
  CHECK(samePixels(io::readGray16((dir / "g16.PNG").string()), g16));

  Image<Rgb8> hr8;
  const auto c8 = randomImage<Rgb8>(30, 17, 3);
  io::writeImage((dir / "c8.png").string(), asRoi(hr8, c8));
  CHECK(samePixels(io::readRgb8((dir / "c8.png").string()), c8));

  Image<Rgb16> hr16;
  const auto c16 = randomImage<Rgb16>(13, 29, 4);
  io::writeImage((dir / "c16.png").string(), asRoi(hr16, c16));
  CHECK(samePixels(io::readRgb16((dir / "c16.png").string()), c16));

  const io::ImageInfo i16 = io::probe((dir / "g16.PNG").string());
  CHECK(i16.format == "png");
  CHECK(i16.width == 41);
  CHECK(i16.height == 19);
  CHECK(i16.channels == 1);
  CHECK(i16.bitDepth == 16);
  const io::ImageInfo ic = io::probe((dir / "c16.png").string());
  CHECK(ic.channels == 3);
  CHECK(ic.bitDepth == 16);
  CHECK(io::probe((dir / "c8.png").string()).bitDepth == 8);

  // 1x1 images.
  Image<std::uint16_t> one(1, 1, 65535);
  io::writeImage((dir / "one.png").string(), one);
  CHECK(io::readGray16((dir / "one.png").string())(0, 0) == 65535);
}

TEST_CASE("16-bit PNG files are standard: stored-deflate variant, byte layout", "[io]") {
  const fs::path dir = test::scratchDir("io-png16");
  const auto g16 = randomImage<std::uint16_t>(9, 5, 5);
  // The encoder with uncompressed deflate blocks (used with F6D_IO_EXTERNAL_STB) decodes too.
  const auto stored = io::detail::encodePng16(
      g16.data(), 9, 5, g16.stride(), 1,
      [](const auto& raw) { return io::detail::zlibStored(raw.data(), raw.size()); });
  putBytes(dir / "stored.png", stored);
  CHECK(samePixels(io::readGray16((dir / "stored.png").string()), g16));
  // IHDR: 9x5, bit depth 16, colour type 0.
  REQUIRE(stored.size() > 33);
  CHECK(stored[16 + 8] == 16);
  CHECK(stored[16 + 9] == 0);
  CHECK(io::detail::readBe32(stored.data() + 16) == 9u);
  // Stored blocks larger than 65535 bytes are split correctly.
  const auto big = randomImage<std::uint16_t>(300, 200, 6);
  putBytes(dir / "big.png",
           io::detail::encodePng16(big.data(), 300, 200, big.stride(), 1, [](const auto& raw) {
             return io::detail::zlibStored(raw.data(), raw.size());
           }));
  CHECK(samePixels(io::readGray16((dir / "big.png").string()), big));
  // CRC-32 and Adler-32 known values.
  const std::string abc = "123456789";
  CHECK(io::detail::crc32(reinterpret_cast<const std::uint8_t*>(abc.data()), abc.size()) ==
        0xCBF43926u);
  CHECK(io::detail::adler32(reinterpret_cast<const std::uint8_t*>(abc.data()), abc.size()) ==
        0x091E01DEu);
}

TEST_CASE("PGM/PPM round trips, 8 and 16 bit, big-endian samples", "[io]") {
  const fs::path dir = test::scratchDir("io-pnm");
  Image<std::uint8_t> h8;
  const auto g8 = randomImage<std::uint8_t>(21, 11, 7);
  io::writeImage((dir / "g8.pgm").string(), asRoi(h8, g8));
  CHECK(samePixels(io::readGray8((dir / "g8.pgm").string()), g8));

  Image<std::uint16_t> g16(3, 2);
  for (int y = 0; y < 2; ++y)
    for (int x = 0; x < 3; ++x) g16(x, y) = static_cast<std::uint16_t>(0x0102 * (1 + x + 3 * y));
  io::writeImage((dir / "g16.pgm").string(), g16);
  const auto bytes = fileBytes(dir / "g16.pgm");
  const std::string header = "P5\n3 2\n65535\n";
  REQUIRE(bytes.size() == header.size() + 12);
  CHECK(std::string(bytes.begin(), bytes.begin() + static_cast<long>(header.size())) == header);
  CHECK(bytes[header.size()] == 0x01);  // most significant byte first
  CHECK(bytes[header.size() + 1] == 0x02);
  CHECK(samePixels(io::readGray16((dir / "g16.pgm").string()), g16));
  const auto g16r = randomImage<std::uint16_t>(17, 9, 8);
  io::writeImage((dir / "g16r.pnm").string(), g16r);
  CHECK(samePixels(io::readGray16((dir / "g16r.pnm").string()), g16r));
  CHECK(io::probe((dir / "g16r.pnm").string()).format == "pgm");

  const auto c8 = randomImage<Rgb8>(15, 6, 9);
  io::writeImage((dir / "c8.ppm").string(), c8);
  CHECK(samePixels(io::readRgb8((dir / "c8.ppm").string()), c8));
  Image<Rgb16> hc;
  const auto c16 = randomImage<Rgb16>(8, 13, 10);
  io::writeImage((dir / "c16.ppm").string(), asRoi(hc, c16));
  CHECK(samePixels(io::readRgb16((dir / "c16.ppm").string()), c16));
  const io::ImageInfo info = io::probe((dir / "c16.ppm").string());
  CHECK(info.format == "ppm");
  CHECK(info.channels == 3);
  CHECK(info.bitDepth == 16);

  // Hand-written headers: comments, other whitespace, maxval other than 255/65535.
  putText(dir / "comment.pgm", std::string("P5 # a comment\n# another\n2\t2 # size\n255\n") +
                                   std::string("\x01\x02\x03\xff", 4));
  const auto c = io::readGray8((dir / "comment.pgm").string());
  CHECK(c(0, 0) == 1);
  CHECK(c(1, 1) == 255);
  putText(dir / "m100.pgm", std::string("P5\n2 1\n100\n") + std::string("\x00\x64", 2));
  CHECK(io::readGray8((dir / "m100.pgm").string())(1, 0) == 100);  // as stored, not rescaled
  putText(dir / "m1023.pgm", std::string("P5\n2 1\n1023\n") + std::string("\x03\xff\x02\x00", 4));
  const auto m16 = io::readGray16((dir / "m1023.pgm").string());
  CHECK(m16(0, 0) == 1023);
  CHECK(m16(1, 0) == 512);
  const auto m8 = io::readGray8((dir / "m1023.pgm").string());  // > 8 bit into 8 bit: rescaled
  CHECK(m8(0, 0) == 255);
  CHECK(m8(1, 0) == (512 * 255 + 511) / 1023);
}

TEST_CASE("PFM round trips, byte orders and bottom-to-top rows", "[io]") {
  const fs::path dir = test::scratchDir("io-pfm");
  auto f = randomImage<float>(19, 7, 11, -1e3f, 1e3f);
  f(0, 0) = std::numeric_limits<float>::infinity();
  f(1, 0) = -std::numeric_limits<float>::infinity();
  f(2, 0) = std::numeric_limits<float>::quiet_NaN();
  Image<float> hold;
  io::writeImage((dir / "f.pfm").string(), asRoi(hold, f));
  CHECK(bitEqual(io::readPfm((dir / "f.pfm").string()), f));
  io::writePfm((dir / "f.data").string(), f);  // any extension
  CHECK(bitEqual(io::readPfm((dir / "f.data").string()), f));
  const io::ImageInfo info = io::probe((dir / "f.pfm").string());
  CHECK(info.format == "pfm");
  CHECK(info.bitDepth == 32);

  // The file's first raster row is the image's bottom row.
  Image<float> tb(2, 2);
  tb(0, 0) = 1;
  tb(1, 0) = 2;
  tb(0, 1) = 3;
  tb(1, 1) = 4;
  io::writePfm((dir / "tb.pfm").string(), tb);
  const auto bytes = fileBytes(dir / "tb.pfm");
  REQUIRE(bytes.size() >= 16);
  float first;
  std::memcpy(&first, bytes.data() + bytes.size() - 16, 4);
  CHECK(first == 3.f);

  // Hand-made files in both byte orders: 2x1 image [1.5, -2] (top row) over [0.25, 8].
  const auto be = [](float v) {
    std::uint32_t u;
    std::memcpy(&u, &v, 4);
    return std::string{char(u >> 24), char((u >> 16) & 0xff), char((u >> 8) & 0xff),
                       char(u & 0xff)};
  };
  const auto le = [&](float v) {
    std::string s = be(v);
    return std::string(s.rbegin(), s.rend());
  };
  putText(dir / "be.pfm", "Pf\n2 2\n1.0\n" + be(0.25f) + be(8.f) + be(1.5f) + be(-2.f));
  putText(dir / "le.pfm", "Pf\n2 2\n-1.0\n" + le(0.25f) + le(8.f) + le(1.5f) + le(-2.f));
  for (const char* name : {"be.pfm", "le.pfm"}) {
    INFO(name);
    const auto img = io::readPfm((dir / name).string());
    REQUIRE(img.size() == Size{2, 2});
    CHECK(img(0, 0) == 1.5f);
    CHECK(img(1, 0) == -2.f);
    CHECK(img(0, 1) == 0.25f);
    CHECK(img(1, 1) == 8.f);
  }

  // Colour PFM.
  const auto rgb = randomImage<Rgb<float>>(5, 4, 12);
  io::writeImage((dir / "rgb.pfm").string(), rgb);
  const auto back = io::readPfmRgb((dir / "rgb.pfm").string());
  CHECK(samePixels(back, rgb));
  requireThrowsNaming<FormatError>([&] { io::readPfm((dir / "rgb.pfm").string()); }, "rgb.pfm",
                                   "colour");
  const auto gray3 = io::readPfmRgb((dir / "f.pfm").string());
  CHECK(gray3(5, 3).r == f(5, 3));
  CHECK(gray3(5, 3).b == f(5, 3));
}

TEST_CASE("JPEG round trips within a tolerance; quality overload", "[io]") {
  const fs::path dir = test::scratchDir("io-jpeg");
  Image<std::uint8_t> g(64, 48);
  Image<Rgb8> c(64, 48);
  for (int y = 0; y < 48; ++y)
    for (int x = 0; x < 64; ++x) {
      g(x, y) = static_cast<std::uint8_t>(128 + 100 * std::sin(x * 0.15) * std::cos(y * 0.1));
      c(x, y) = {static_cast<std::uint8_t>(3 * x), static_cast<std::uint8_t>(4 * y),
                 static_cast<std::uint8_t>(200 - x - y)};
    }
  Image<std::uint8_t> hold;
  io::writeImage((dir / "g.jpg").string(), asRoi(hold, g));
  io::writeImage((dir / "c.JPEG").string(), c);
  io::writeImage((dir / "g50.jpg").string(), g, 50);
  const auto gb = io::readGray8((dir / "g.jpg").string());
  const auto cb = io::readRgb8((dir / "c.JPEG").string());
  REQUIRE(gb.size() == g.size());
  REQUIRE(cb.size() == c.size());
  double sum = 0, worst = 0, sumc = 0;
  for (int y = 0; y < 48; ++y)
    for (int x = 0; x < 64; ++x) {
      const double d = std::abs(gb(x, y) - g(x, y));
      sum += d;
      worst = std::max(worst, d);
      sumc += std::abs(cb(x, y).r - c(x, y).r) + std::abs(cb(x, y).g - c(x, y).g) +
              std::abs(cb(x, y).b - c(x, y).b);
    }
  CHECK(sum / (64 * 48) < 1.0);
  CHECK(worst <= 8);
  CHECK(sumc / (3 * 64 * 48) < 2.0);
  CHECK(fs::file_size(dir / "g50.jpg") < fs::file_size(dir / "g.jpg"));
  CHECK(io::probe((dir / "c.JPEG").string()).format == "jpeg");
  CHECK(io::probe((dir / "c.JPEG").string()).channels == 3);
}

TEST_CASE("JPEG encoder: Huffman tables, quality 100, odd sizes, noise", "[io][jpeg]") {
  namespace jp = io::detail::jpeg;
  // Fibonacci frequencies force an unlimited Huffman code far beyond 16 bits.
  std::array<long long, 256> fib{};
  long long a = 1, b = 1;
  for (int i = 0; i < 40; ++i) {
    fib[static_cast<std::size_t>(i)] = a;
    const long long c = a + b;
    a = b;
    b = c;
  }
  for (const auto& freq : {fib, std::array<long long, 256>{}}) {
    const jp::HuffmanTable t = jp::buildHuffman(freq);
    double kraft = 0;
    int used = 0, longest = 0;
    for (int s = 0; s < 256; ++s) {
      if (t.size[static_cast<std::size_t>(s)] == 0) continue;
      ++used;
      longest = std::max(longest, int{t.size[static_cast<std::size_t>(s)]});
      kraft += std::ldexp(1.0, -t.size[static_cast<std::size_t>(s)]);
      // No code is all ones (reserved by T.81).
      CHECK(t.code[static_cast<std::size_t>(s)] !=
            (1u << t.size[static_cast<std::size_t>(s)]) - 1u);
    }
    CHECK(longest <= 16);
    CHECK(kraft < 1.0);
    CHECK(used == static_cast<int>(t.values.size()));
    if (freq[0] > 0) CHECK(used == 40);
    // Prefix-free: no code is a prefix of another.
    bool prefixFree = true;
    for (int s = 0; s < 256; ++s)
      for (int r = 0; r < 256; ++r) {
        const int ls = t.size[static_cast<std::size_t>(s)],
                  lr = t.size[static_cast<std::size_t>(r)];
        if (s == r || ls == 0 || lr == 0 || ls > lr) continue;
        prefixFree = prefixFree && (t.code[static_cast<std::size_t>(r)] >> (lr - ls)) !=
                                       t.code[static_cast<std::size_t>(s)];
      }
    CHECK(prefixFree);
  }
  // Zig-zag order starts 0, 1, 8, 16, 9, 2 and visits every position once.
  const auto& zz = jp::zigzag();
  CHECK(zz[1] == 1);
  CHECK(zz[2] == 8);
  CHECK(zz[3] == 16);
  CHECK(zz[4] == 9);
  CHECK(zz[5] == 2);
  CHECK(zz[63] == 63);
  std::array<int, 64> seen{};
  for (int k : zz) ++seen[static_cast<std::size_t>(k)];
  CHECK(std::all_of(seen.begin(), seen.end(), [](int v) { return v == 1; }));

  const fs::path dir = test::scratchDir("io-jpeg-encoder");
  for (const Size s : {Size{1, 1}, Size{13, 7}, Size{8, 8}, Size{33, 17}}) {
    INFO(s.width << "x" << s.height);
    Image<std::uint8_t> g(s.width, s.height);
    for (int y = 0; y < s.height; ++y)
      for (int x = 0; x < s.width; ++x) g(x, y) = static_cast<std::uint8_t>(40 + 5 * x + 3 * y);
    io::writeImage((dir / "q100.jpg").string(), g, 100);
    const auto back = io::readGray8((dir / "q100.jpg").string());
    REQUIRE(back.size() == g.size());
    int worst = 0;
    for (int y = 0; y < s.height; ++y)
      for (int x = 0; x < s.width; ++x) worst = std::max(worst, std::abs(back(x, y) - g(x, y)));
    CHECK(worst <= 2);
  }
  // White noise exercises long AC runs of every size category.
  const auto noise = randomImage<Rgb8>(45, 31, 31);
  for (int q : {1, 30, 75, 100}) {
    INFO("quality " << q);
    io::writeImage((dir / "noise.jpg").string(), noise, q);
    const auto back = io::readRgb8((dir / "noise.jpg").string());
    REQUIRE(back.size() == noise.size());
    double err = 0;
    for (int y = 0; y < 31; ++y)
      for (int x = 0; x < 45; ++x) err += std::abs(back(x, y).g - noise(x, y).g);
    err /= 45 * 31;
    CHECK(err < (q == 100 ? 2.0 : 80.0));  // uniform noise: mean |error| of the mean guess ~64
  }
}

TEST_CASE("pixel type conversions on read", "[io]") {
  const fs::path dir = test::scratchDir("io-convert");
  Image<std::uint16_t> g16(4, 1);
  g16(0, 0) = 0;
  g16(1, 0) = 65535;
  g16(2, 0) = 32896;  // 128.0 * 257
  g16(3, 0) = 257;
  io::writeImage((dir / "g16.png").string(), g16);
  const auto as8 = io::readGray8((dir / "g16.png").string());
  CHECK(as8(0, 0) == 0);
  CHECK(as8(1, 0) == 255);
  CHECK(as8(2, 0) == 128);
  CHECK(as8(3, 0) == 1);
  CHECK(io::readRgb8((dir / "g16.png").string())(2, 0) == Rgb8{128, 128, 128});

  Image<std::uint8_t> g8(2, 1);
  g8(0, 0) = 7;
  g8(1, 0) = 255;
  io::writeImage((dir / "g8.png").string(), g8);
  const auto widened = io::readGray16((dir / "g8.png").string());
  CHECK(widened(0, 0) == 7);  // value kept, not scaled by 257
  CHECK(widened(1, 0) == 255);
  CHECK(io::readRgb16((dir / "g8.png").string())(0, 0) == Rgb16{7, 7, 7});

  const auto c8 = randomImage<Rgb8>(10, 3, 13);
  io::writeImage((dir / "c8.png").string(), c8);
  Image<std::uint8_t> expect(10, 3);
  rgbToGray(c8, expect);
  CHECK(samePixels(io::readGray8((dir / "c8.png").string()), expect));
  const auto g16fromRgb = io::readGray16((dir / "c8.png").string());
  bool ok = true;
  for (int x = 0; x < 10; ++x) ok = ok && g16fromRgb(x, 1) == expect(x, 1);
  CHECK(ok);
  const auto c16 = randomImage<Rgb16>(6, 2, 14);
  io::writeImage((dir / "c16.ppm").string(), c16);
  Image<std::uint16_t> e16(6, 2);
  rgbToGray(c16, e16);
  CHECK(samePixels(io::readGray16((dir / "c16.ppm").string()), e16));
}

TEST_CASE("real files: Middlebury tsukuba PNG against an independent decode", "[io][data]") {
  const auto path = test::requireData("middlebury_v2/tsukuba/im2.png").string();
  // Reference values from a separate pure-Python decoder (zlib + PNG unfiltering) and the
  // 15-bit BT.601 formula: size, pixels and hash h = h * 31 + v (mod 2^32) over all samples.
  const io::ImageInfo info = io::probe(path);
  CHECK(info.format == "png");
  CHECK(info.width == 384);
  CHECK(info.height == 288);
  CHECK(info.channels == 3);
  CHECK(info.bitDepth == 8);
  const auto rgb = io::readRgb8(path);
  REQUIRE(rgb.size() == Size{384, 288});
  CHECK(rgb(0, 0) == Rgb8{1, 2, 1});
  CHECK(rgb(0, 287) == Rgb8{20, 19, 18});
  CHECK(rgb(383, 287) == Rgb8{24, 22, 19});
  CHECK(rgb(200, 150) == Rgb8{71, 58, 42});
  std::uint32_t h = 0;
  for (int y = 0; y < 288; ++y)
    for (int x = 0; x < 384; ++x)
      h = ((h * 31u + rgb(x, y).r) * 31u + rgb(x, y).g) * 31u + rgb(x, y).b;
  CHECK(h == 616014383u);
  const auto gray = io::readGray8(path);
  CHECK(gray(0, 0) == 2);
  CHECK(gray(100, 50) == 15);
  CHECK(gray(191, 143) == 55);
  std::uint32_t hg = 0;
  std::uint64_t sum = 0;
  for (int y = 0; y < 288; ++y)
    for (int x = 0; x < 384; ++x) {
      hg = hg * 31u + gray(x, y);
      sum += gray(x, y);
    }
  CHECK(hg == 3700141567u);
  CHECK(sum == 7557111u);
}

TEST_CASE("real files: JPEG and BMP against OpenCV's decode", "[io][data]") {
  // Reference: OpenCV 4.6 imread(IMREAD_GRAYSCALE) (libjpeg; stb's IDCT differs slightly).
  const auto jpg =
      io::readGray8(test::requireData("pinhole_stereo_chessboard/left01.jpg").string());
  REQUIRE(jpg.size() == Size{640, 480});
  double sum = 0;
  for (int y = 0; y < 480; ++y)
    for (int x = 0; x < 640; ++x) sum += jpg(x, y);
  F6D_CHECK_NEAR(sum / (640 * 480), 116.5602, 0.3);
  F6D_CHECK_NEAR(jpg(100, 50), 97, 3);
  F6D_CHECK_NEAR(jpg(320, 240), 28, 3);
  // 8-bit gray BMP: lossless, identical to OpenCV's decode (hash h = h * 31 + v).
  const auto bmp = io::readGray8(test::requireData("optical_flow/rock_1.bmp").string());
  REQUIRE(bmp.size() == Size{320, 240});
  std::uint32_t h = 0;
  for (int y = 0; y < 240; ++y)
    for (int x = 0; x < 320; ++x) h = h * 31u + bmp(x, y);
  CHECK(h == 4082773085u);
  CHECK(bmp(0, 0) == 97);
  CHECK(bmp(100, 50) == 60);
}

TEST_CASE("missing, unreadable, empty and garbage files raise errors naming the file",
          "[io][errors]") {
  const fs::path dir = test::scratchDir("io-bad");
  const std::string missing = (dir / "missing.png").string();
  requireThrowsNaming<IoError>([&] { io::readGray8(missing); }, "missing.png", "cannot open");
  requireThrowsNaming<IoError>([&] { io::readPfm(missing); }, "missing.png");
  requireThrowsNaming<IoError>([&] { io::probe(missing); }, "missing.png");
  requireThrowsNaming<IoError>([&] { io::readGray8(dir.string()); }, dir.filename().string(),
                               "directory");

  putText(dir / "empty.png", "");
  requireThrowsNaming<FormatError>([&] { io::readGray8((dir / "empty.png").string()); },
                                   "empty.png", "empty file");
  requireThrowsNaming<FormatError>([&] { io::readPfm((dir / "empty.png").string()); }, "empty.png",
                                   "empty file");
  requireThrowsNaming<FormatError>([&] { io::probe((dir / "empty.png").string()); }, "empty.png");

  std::mt19937 rng(77);
  std::vector<std::uint8_t> garbage(3000);
  for (auto& b : garbage) b = static_cast<std::uint8_t>(rng());
  garbage[0] = 'x';
  putBytes(dir / "garbage.png", garbage);
  requireThrowsNaming<FormatError>([&] { io::readGray8((dir / "garbage.png").string()); },
                                   "garbage.png", "not a PNG");
  // Garbage behind every recognised magic number.
  const std::vector<std::string> magics = {std::string("\x89PNG\r\n\x1a\n", 8),
                                           "\xff\xd8\xff",
                                           "BM",
                                           "GIF89a",
                                           "P5",
                                           "P6",
                                           "Pf",
                                           "PF",
                                           "P9",
                                           "P2"};
  for (std::size_t m = 0; m < magics.size(); ++m) {
    for (int trial = 0; trial < 20; ++trial) {
      std::vector<std::uint8_t> bytes(magics[m].begin(), magics[m].end());
      const std::size_t extra = 1 + rng() % 400;
      for (std::size_t i = 0; i < extra; ++i) bytes.push_back(static_cast<std::uint8_t>(rng()));
      const fs::path p = dir / ("magic" + std::to_string(m) + ".img");
      putBytes(p, bytes);
      INFO("magic " << m << " trial " << trial);
      requireThrowsNaming<FormatError>([&] { io::readGray8(p.string()); }, p.filename().string());
      requireThrowsNaming<FormatError>([&] { io::readRgb16(p.string()); }, p.filename().string());
      requireThrowsNaming<FormatError>([&] { io::readPfm(p.string()); }, p.filename().string());
    }
  }
  // Wrong kind of file for the reader.
  Image<float> f(3, 3, 1.f);
  io::writeImage((dir / "f.pfm").string(), f);
  requireThrowsNaming<FormatError>([&] { io::readGray8((dir / "f.pfm").string()); }, "f.pfm",
                                   "readPfm");
  Image<std::uint8_t> g(3, 3, 9);
  io::writeImage((dir / "g.png").string(), g);
  requireThrowsNaming<FormatError>([&] { io::readPfm((dir / "g.png").string()); }, "g.png",
                                   "not a PFM");
}

TEST_CASE("truncated files raise FormatError at every cut", "[io][errors]") {
  const fs::path dir = test::scratchDir("io-cuts");
  const auto g8 = randomImage<std::uint8_t>(24, 16, 21);
  const auto g16 = randomImage<std::uint16_t>(12, 9, 22);
  const auto rgb = randomImage<Rgb8>(20, 12, 23);
  const auto f = randomImage<float>(7, 5, 24, -1e3f, 1e3f);
  io::writeImage((dir / "a.png").string(), g8);
  io::writeImage((dir / "b.png").string(), g16);
  io::writeImage((dir / "c.jpg").string(), rgb);
  io::writeImage((dir / "d.pgm").string(), g8);
  io::writeImage((dir / "e.ppm").string(), rgb);
  io::writeImage((dir / "f.pfm").string(), f);
  io::writeImage((dir / "g.pgm").string(), g16);
  for (const char* name : {"a.png", "b.png", "c.jpg", "d.pgm", "e.ppm", "f.pfm", "g.pgm"}) {
    const auto full = fileBytes(dir / name);
    REQUIRE(full.size() > 100);
    const bool pfm = std::string(name) == "f.pfm";
    for (std::size_t cut = 1; cut < full.size();
         cut += (cut < 80 || cut + 40 > full.size()) ? 1 : 23) {
      const fs::path p = dir / (std::string("cut_") + name);
      putBytes(p, full.data(), cut);
      INFO(name << " cut at " << cut << " of " << full.size());
      // From two bytes on, every format's magic is recognised and the message says "truncated".
      const std::string expect = cut >= 2 ? "': truncated" : "";
      if (pfm)
        requireThrowsNaming<FormatError>([&] { io::readPfm(p.string()); }, p.filename().string(),
                                         expect);
      else
        requireThrowsNaming<FormatError>([&] { io::readGray16(p.string()); }, p.filename().string(),
                                         expect);
    }
  }
  // One corrupted byte inside a PNG's image data: CRC mismatch.
  auto png = fileBytes(dir / "a.png");
  png[png.size() / 2] ^= 0x40;
  putBytes(dir / "crc.png", png);
  requireThrowsNaming<FormatError>([&] { io::readGray8((dir / "crc.png").string()); }, "crc.png",
                                   "CRC");
  // A flipped bit in the signature: no longer recognised.
  png = fileBytes(dir / "a.png");
  png[1] = 'Q';
  putBytes(dir / "magic.png", png);
  requireThrowsNaming<FormatError>([&] { io::readGray8((dir / "magic.png").string()); },
                                   "magic.png");
}

TEST_CASE("malformed PNM and PFM headers", "[io][errors]") {
  const fs::path dir = test::scratchDir("io-headers");
  const std::vector<std::pair<std::string, std::string>> pnm = {
      {"maxval0.pgm", std::string("P5\n2 1\n0\n\x00\x00", 12)},
      {"maxval70000.pgm", "P5\n2 1\n70000\n\x00\x00\x00\x00"},
      {"nowidth.pgm", "P5\n\n"},
      {"negative.pgm", "P5\n-2 1\n255\nab"},
      {"letters.pgm", "P5\n2x 1\n255\nab"},
      {"zero.pgm", "P5\n0 1\n255\n"},
      {"huge.pgm", "P5\n99999999999 1\n255\nab"},
      {"ascii.pgm", "P2\n2 1\n255\n1 2\n"},
      {"bitmap.pbm", "P4\n8 1\n\x01"},
      {"above.pgm", "P5\n2 1\n100\n\x05\xc8"},
      {"above16.pgm", "P5\n1 1\n1000\n\x03\xe9"},
      {"noraster.pgm", "P5\n2 1\n255"},
  };
  for (const auto& entry : pnm) {
    const std::string& name = entry.first;  // (C++17 lambdas cannot capture structured bindings)
    putText(dir / name, entry.second);
    INFO(name);
    requireThrowsNaming<FormatError>([&] { io::readGray8((dir / name).string()); }, name);
  }
  const std::vector<std::pair<std::string, std::string>> pfm = {
      {"scale.pfm", "Pf\n1 1\nabc\n1234"},
      {"scale0.pfm", "Pf\n1 1\n0.0\n1234"},
      {"scaleinf.pfm", "Pf\n1 1\ninf\n1234"},
      {"size.pfm", "Pf\n0 1\n-1.0\n1234"},
      {"nosep.pfm", "Pf1 1\n-1.0\n1234"},
      {"short.pfm", "Pf\n2 1\n-1.0\n1234"},
      {"noscale.pfm", "Pf\n1 1"},
  };
  for (const auto& entry : pfm) {
    const std::string& name = entry.first;
    putText(dir / name, entry.second);
    INFO(name);
    requireThrowsNaming<FormatError>([&] { io::readPfm((dir / name).string()); }, name);
  }
  putText(dir / "ok.pfm", std::string("Pf\n1 1\n-1.0\n\x00\x00\x80\x3f", 16));
  CHECK(io::readPfm((dir / "ok.pfm").string())(0, 0) == 1.f);
}

TEST_CASE("write errors: unknown extension, wrong pixel type, failed writes leave no file",
          "[io][errors]") {
  const fs::path dir = test::scratchDir("io-write-errors");
  Image<std::uint8_t> g8(4, 3, 1);
  Image<std::uint16_t> g16(4, 3, 2);
  Image<Rgb8> c8(4, 3, Rgb8{1, 2, 3});
  Image<float> f(4, 3, 0.5f);
  const auto p = [&](const char* n) { return (dir / n).string(); };
  requireThrowsNaming<InvalidArgument>([&] { io::writeImage(p("x.tif"), g8); }, "x.tif", "'.tif'");
  requireThrowsNaming<InvalidArgument>([&] { io::writeImage(p("noext"), g8); }, "noext",
                                       "unknown extension");
  requireThrowsNaming<InvalidArgument>([&] { io::writeImage(p("x.jpg"), g16); }, "x.jpg", "8-bit");
  requireThrowsNaming<InvalidArgument>([&] { io::writeImage(p("x.png"), f); }, "x.png", "PFM");
  requireThrowsNaming<InvalidArgument>([&] { io::writeImage(p("x.pfm"), g8); }, "x.pfm");
  requireThrowsNaming<InvalidArgument>([&] { io::writeImage(p("x.pgm"), c8); }, "x.pgm", ".ppm");
  requireThrowsNaming<InvalidArgument>([&] { io::writeImage(p("x.ppm"), g8); }, "x.ppm", ".pgm");
  requireThrowsNaming<InvalidArgument>([&] { io::writeImage(p("x.png"), g8, 90); }, "x.png",
                                       "quality");
  requireThrowsNaming<InvalidArgument>([&] { io::writeImage(p("x.jpg"), g8, 0); }, "x.jpg",
                                       "quality");
  requireThrowsNaming<InvalidArgument>([&] { io::writeImage(p("x.jpg"), c8, 101); }, "x.jpg",
                                       "quality");
  requireThrowsNaming<InvalidArgument>([&] { io::writeImage(p("x.png"), Image<std::uint8_t>()); },
                                       "x.png", "empty");
  requireThrowsNaming<InvalidArgument>([&] { io::writePfm(p("x.pfm"), Image<float>()); }, "x.pfm",
                                       "empty");
  CHECK(filesIn(dir) == 0);

  // Into a folder that does not exist: IoError, nothing created.
  const fs::path nowhere = dir / "no" / "such" / "folder" / "x.png";
  requireThrowsNaming<IoError>([&] { io::writeImage(nowhere.string(), g8); }, "x.png");
  CHECK_FALSE(fs::exists(dir / "no"));
  // Onto an existing directory: the rename fails, the temporary file is removed.
  fs::create_directory(dir / "adir.png");
  requireThrowsNaming<IoError>([&] { io::writeImage((dir / "adir.png").string(), g8); },
                               "adir.png");
  CHECK(fs::is_directory(dir / "adir.png"));
  CHECK(filesIn(dir) == 1);
  // Overwriting replaces the old file completely.
  io::writeImage(p("over.pgm"), Image<std::uint8_t>(50, 50, 3));
  io::writeImage(p("over.pgm"), g8);
  CHECK(samePixels(io::readGray8(p("over.pgm")), g8));
  CHECK(filesIn(dir) == 2);
}
