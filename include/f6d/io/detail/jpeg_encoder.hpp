#pragma once
/// @file
/// @brief A baseline JPEG encoder (ITU T.81): 8-bit gray or YCbCr 4:4:4, one interleaved scan,
/// quantisation tables of T.81 Annex K.1 scaled by the usual quality formula, and Huffman tables
/// optimised for each image (Annex K.2 procedure, codes at most 16 bits).
///
/// Why f6d has its own: stb_image_write's JPEG writer left-shifts negative ints (undefined
/// behaviour that UBSan reports on every image), and f6d's tests run under UBSan.
///
/// Threading: pure functions; no shared state.

#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <vector>

namespace f6d::io::detail::jpeg {

/// Position (row * 8 + column) of the k-th coefficient in zig-zag order.
inline const std::array<int, 64>& zigzag() noexcept {
  static const std::array<int, 64> z = [] {
    std::array<int, 64> t{};
    int k = 0;
    for (int s = 0; s <= 14; ++s) {
      const int lo = s < 8 ? 0 : s - 7, hi = s < 8 ? s : 7;
      if (s % 2 == 0)  // up and to the right: row decreasing
        for (int row = hi; row >= lo; --row) t[static_cast<std::size_t>(k++)] = row * 8 + (s - row);
      else
        for (int row = lo; row <= hi; ++row) t[static_cast<std::size_t>(k++)] = row * 8 + (s - row);
    }
    return t;
  }();
  return z;
}

/// T.81 Annex K.1 example tables (luminance, chrominance), natural (row-major) order.
inline constexpr std::uint8_t kLumaQuant[64] = {
    16, 11, 10, 16, 24,  40,  51,  61,  12, 12, 14, 19, 26,  58,  60,  55,
    14, 13, 16, 24, 40,  57,  69,  56,  14, 17, 22, 29, 51,  87,  80,  62,
    18, 22, 37, 56, 68,  109, 103, 77,  24, 35, 55, 64, 81,  104, 113, 92,
    49, 64, 78, 87, 103, 121, 120, 101, 72, 92, 95, 98, 112, 100, 103, 99};
inline constexpr std::uint8_t kChromaQuant[64] = {
    17, 18, 24, 47, 99, 99, 99, 99, 18, 21, 26, 66, 99, 99, 99, 99, 24, 26, 56, 99, 99, 99,
    99, 99, 47, 66, 99, 99, 99, 99, 99, 99, 99, 99, 99, 99, 99, 99, 99, 99, 99, 99, 99, 99,
    99, 99, 99, 99, 99, 99, 99, 99, 99, 99, 99, 99, 99, 99, 99, 99, 99, 99, 99, 99};

/// Quality 1..100 to a quantisation table (natural order): base * s / 100 rounded, clamped
/// to [1, 255], with s = 5000 / q below 50 and 200 - 2q from 50 on.
inline std::array<std::uint8_t, 64> scaledQuant(const std::uint8_t (&base)[64], int quality) {
  const int q = quality < 1 ? 1 : quality > 100 ? 100 : quality;
  const int s = q < 50 ? 5000 / q : 200 - 2 * q;
  std::array<std::uint8_t, 64> t{};
  for (int i = 0; i < 64; ++i) {
    int v = (base[i] * s + 50) / 100;
    v = v < 1 ? 1 : v > 255 ? 255 : v;
    t[static_cast<std::size_t>(i)] = static_cast<std::uint8_t>(v);
  }
  return t;
}

/// A Huffman table: BITS (number of codes of each length 1..16), HUFFVAL, and the code and
/// length of every symbol.
struct HuffmanTable {
  std::array<std::uint8_t, 17> bits{};  ///< bits[l] = codes of length l (bits[0] unused)
  std::vector<std::uint8_t> values;     ///< symbols in code order
  std::array<std::uint16_t, 256> code{};
  std::array<std::uint8_t, 256> size{};  ///< 0 for symbols without a code
};

/// Optimal length-limited Huffman code for the symbol frequencies (T.81 Annex K.2: code sizes
/// by repeated merging with a reserved symbol of frequency 1, then lengths above 16 folded
/// back, then the reserved (all-ones) code removed). Symbols with frequency 0 get no code;
/// if none is used, symbol 0 gets one.
inline HuffmanTable buildHuffman(const std::array<long long, 256>& frequencies) {
  std::array<long long, 257> freq{};
  bool any = false;
  for (int i = 0; i < 256; ++i) {
    freq[static_cast<std::size_t>(i)] = frequencies[static_cast<std::size_t>(i)];
    any = any || freq[static_cast<std::size_t>(i)] > 0;
  }
  if (!any) freq[0] = 1;
  freq[256] = 1;  // reserved, keeps the all-ones code unused
  std::array<int, 257> codesize{};
  std::array<int, 257> others;
  others.fill(-1);
  for (;;) {
    // The two smallest non-zero frequencies; ties go to the larger symbol value.
    int c1 = -1, c2 = -1;
    for (int i = 0; i <= 256; ++i) {
      const long long f = freq[static_cast<std::size_t>(i)];
      if (f <= 0) continue;
      if (c1 < 0 || f <= freq[static_cast<std::size_t>(c1)]) {
        c2 = c1;
        c1 = i;
      } else if (c2 < 0 || f <= freq[static_cast<std::size_t>(c2)]) {
        c2 = i;
      }
    }
    if (c2 < 0) break;
    // Merge c2 into c1 (c1 has the smaller frequency; either order is a valid tree).
    freq[static_cast<std::size_t>(c1)] += freq[static_cast<std::size_t>(c2)];
    freq[static_cast<std::size_t>(c2)] = 0;
    ++codesize[static_cast<std::size_t>(c1)];
    while (others[static_cast<std::size_t>(c1)] >= 0) {
      c1 = others[static_cast<std::size_t>(c1)];
      ++codesize[static_cast<std::size_t>(c1)];
    }
    others[static_cast<std::size_t>(c1)] = c2;
    ++codesize[static_cast<std::size_t>(c2)];
    while (others[static_cast<std::size_t>(c2)] >= 0) {
      c2 = others[static_cast<std::size_t>(c2)];
      ++codesize[static_cast<std::size_t>(c2)];
    }
  }
  std::array<int, 300> bits{};
  for (int i = 0; i <= 256; ++i)
    if (codesize[static_cast<std::size_t>(i)] > 0)
      ++bits[static_cast<std::size_t>(codesize[static_cast<std::size_t>(i)])];
  // Fold code lengths above 16: two codes of length i become one of length i-1 plus a longer
  // code in place of a shorter leaf (Annex K.2, Figure K.3).
  for (int i = 299; i > 16; --i) {
    while (bits[static_cast<std::size_t>(i)] > 0) {
      int j = i - 2;
      while (bits[static_cast<std::size_t>(j)] == 0) --j;
      bits[static_cast<std::size_t>(i)] -= 2;
      bits[static_cast<std::size_t>(i - 1)] += 1;
      bits[static_cast<std::size_t>(j + 1)] += 2;
      bits[static_cast<std::size_t>(j)] -= 1;
    }
  }
  int longest = 16;
  while (bits[static_cast<std::size_t>(longest)] == 0) --longest;
  bits[static_cast<std::size_t>(longest)] -= 1;  // drop the reserved symbol's code
  HuffmanTable t;
  for (int l = 1; l <= 16; ++l)
    t.bits[static_cast<std::size_t>(l)] =
        static_cast<std::uint8_t>(bits[static_cast<std::size_t>(l)]);
  // Symbols by original code size, then value (the reserved symbol 256 sorts last).
  for (int l = 1; l < 300; ++l)
    for (int s = 0; s < 256; ++s)
      if (codesize[static_cast<std::size_t>(s)] == l)
        t.values.push_back(static_cast<std::uint8_t>(s));
  // Canonical codes (Annex C).
  std::uint32_t code = 0;
  std::size_t k = 0;
  for (int l = 1; l <= 16; ++l) {
    for (int i = 0; i < t.bits[static_cast<std::size_t>(l)]; ++i, ++k) {
      const std::uint8_t sym = t.values[k];
      t.code[sym] = static_cast<std::uint16_t>(code++);
      t.size[sym] = static_cast<std::uint8_t>(l);
    }
    code <<= 1;
  }
  return t;
}

/// Big-endian bit writer with JPEG byte stuffing (0xFF is followed by 0x00).
class BitWriter {
 public:
  explicit BitWriter(std::vector<std::uint8_t>& out) : out_(out) {}
  void put(std::uint32_t bits, int count) {
    acc_ = (acc_ << count) | (bits & ((1u << count) - 1u));
    n_ += count;
    while (n_ >= 8) {
      const auto byte = static_cast<std::uint8_t>((acc_ >> (n_ - 8)) & 0xFFu);
      out_.push_back(byte);
      if (byte == 0xFF) out_.push_back(0);
      n_ -= 8;
    }
    acc_ &= (1u << n_) - 1u;
  }
  /// Pads the last byte with 1-bits.
  void flush() {
    if (n_ > 0) put((1u << (8 - n_)) - 1u, 8 - n_);
  }

 private:
  std::vector<std::uint8_t>& out_;
  std::uint32_t acc_ = 0;
  int n_ = 0;
};

/// Number of bits of |v| (the JPEG "size category").
inline int category(int v) noexcept {
  unsigned a = static_cast<unsigned>(v < 0 ? -v : v);
  int s = 0;
  while (a) {
    ++s;
    a >>= 1;
  }
  return s;
}

/// The s low bits that encode v in category s (negative values as v + 2^s - 1).
inline std::uint32_t magnitudeBits(int v, int s) noexcept {
  return v >= 0 ? static_cast<std::uint32_t>(v) : static_cast<std::uint32_t>(v + (1 << s) - 1);
}

inline void appendMarker(std::vector<std::uint8_t>& out, std::uint8_t m, std::size_t length) {
  out.push_back(0xFF);
  out.push_back(m);
  out.push_back(static_cast<std::uint8_t>(length >> 8));
  out.push_back(static_cast<std::uint8_t>(length & 0xFF));
}

/// @brief Encodes an 8-bit gray (channels 1) or RGB (channels 3, interleaved) image as a
/// baseline JFIF JPEG.
/// Precondition: 1 <= width, height <= 65535; 1 <= quality <= 100.
inline std::vector<std::uint8_t> encode(const std::uint8_t* pixels, int width, int height,
                                        std::ptrdiff_t strideBytes, int channels, int quality) {
  const int nc = channels == 1 ? 1 : 3;
  const int bw = (width + 7) / 8, bh = (height + 7) / 8;
  const std::size_t blocks = static_cast<std::size_t>(bw) * static_cast<std::size_t>(bh);
  const std::array<std::uint8_t, 64> qt[2] = {scaledQuant(kLumaQuant, quality),
                                              scaledQuant(kChromaQuant, quality)};
  // DCT basis: c[u][x] = C(u) / 2 cos((2x + 1) u pi / 16), C(0) = 1/sqrt(2) (orthonormal).
  float basis[8][8];
  for (int u = 0; u < 8; ++u)
    for (int x = 0; x < 8; ++x)
      basis[u][x] = static_cast<float>((u == 0 ? std::sqrt(0.125) : 0.5) *
                                       std::cos((2 * x + 1) * u * 3.14159265358979323846 / 16));
  float inverse[2][64];
  for (int t = 0; t < 2; ++t)
    for (int i = 0; i < 64; ++i)
      inverse[t][i] = 1.f / static_cast<float>(qt[t][static_cast<std::size_t>(i)]);
  const auto& zz = zigzag();
  // Pass 1: level shift, colour transform, DCT, quantisation; coefficients in zig-zag order.
  std::vector<std::int16_t> coef(blocks * static_cast<std::size_t>(nc) * 64u);
  for (int by = 0; by < bh; ++by)
    for (int bx = 0; bx < bw; ++bx) {
      float plane[3][64];
      for (int y = 0; y < 8; ++y) {
        const int sy = by * 8 + y < height ? by * 8 + y : height - 1;  // replicate the edge
        const std::uint8_t* row = pixels + sy * strideBytes;
        for (int x = 0; x < 8; ++x) {
          const int sx = bx * 8 + x < width ? bx * 8 + x : width - 1;
          if (nc == 1) {
            plane[0][y * 8 + x] = static_cast<float>(row[sx]) - 128.f;
          } else {
            const float r = row[3 * sx], g = row[3 * sx + 1], b = row[3 * sx + 2];
            plane[0][y * 8 + x] = 0.299f * r + 0.587f * g + 0.114f * b - 128.f;
            plane[1][y * 8 + x] = -0.168736f * r - 0.331264f * g + 0.5f * b;
            plane[2][y * 8 + x] = 0.5f * r - 0.418688f * g - 0.081312f * b;
          }
        }
      }
      for (int c = 0; c < nc; ++c) {
        float tmp[64], out[64];
        for (int y = 0; y < 8; ++y)  // rows: tmp[y][u] = sum_x f[y][x] c[u][x]
          for (int u = 0; u < 8; ++u) {
            float s = 0;
            for (int x = 0; x < 8; ++x) s += plane[c][y * 8 + x] * basis[u][x];
            tmp[y * 8 + u] = s;
          }
        for (int v = 0; v < 8; ++v)  // columns: out[v][u] = sum_y c[v][y] tmp[y][u]
          for (int u = 0; u < 8; ++u) {
            float s = 0;
            for (int y = 0; y < 8; ++y) s += basis[v][y] * tmp[y * 8 + u];
            out[v * 8 + u] = s;
          }
        std::int16_t* dst =
            coef.data() + ((static_cast<std::size_t>(by) * static_cast<std::size_t>(bw) +
                            static_cast<std::size_t>(bx)) *
                               static_cast<std::size_t>(nc) +
                           static_cast<std::size_t>(c)) *
                              64u;
        for (int k = 0; k < 64; ++k) {
          const int pos = zz[static_cast<std::size_t>(k)];
          const float v = out[pos] * inverse[c == 0 ? 0 : 1][pos];
          int iv = static_cast<int>(v + (v < 0.f ? -0.5f : 0.5f));  // nearest, halves away from 0
          const int lim = k == 0 ? 1024 : 1023;
          iv = iv < -lim ? -lim : iv > lim ? lim : iv;
          dst[k] = static_cast<std::int16_t>(iv);
        }
      }
    }
  // Pass 2: symbol statistics (table 0: luma, 1: chroma).
  std::array<long long, 256> dcFreq[2] = {}, acFreq[2] = {};
  const auto forEachSymbol = [&](auto&& dcSym, auto&& acSym) {
    int prev[3] = {0, 0, 0};
    for (std::size_t b = 0; b < blocks; ++b)
      for (int c = 0; c < nc; ++c) {
        const std::int16_t* z =
            coef.data() + (b * static_cast<std::size_t>(nc) + static_cast<std::size_t>(c)) * 64u;
        const int t = c == 0 ? 0 : 1;
        const int diff = z[0] - prev[c];
        prev[c] = z[0];
        dcSym(t, diff);
        int run = 0;
        for (int k = 1; k < 64; ++k) {
          if (z[k] == 0) {
            ++run;
            continue;
          }
          while (run > 15) {
            acSym(t, 0xF0, 0, 0);
            run -= 16;
          }
          const int s = category(z[k]);
          acSym(t, (run << 4) | s, z[k], s);
          run = 0;
        }
        if (run > 0) acSym(t, 0x00, 0, 0);
      }
  };
  forEachSymbol([&](int t, int diff) { ++dcFreq[t][static_cast<std::size_t>(category(diff))]; },
                [&](int t, int sym, int, int) { ++acFreq[t][static_cast<std::size_t>(sym)]; });
  HuffmanTable dc[2], ac[2];
  for (int t = 0; t < (nc == 1 ? 1 : 2); ++t) {
    dc[t] = buildHuffman(dcFreq[t]);
    ac[t] = buildHuffman(acFreq[t]);
  }
  // Headers.
  std::vector<std::uint8_t> out = {0xFF, 0xD8};
  appendMarker(out, 0xE0, 16);  // APP0 JFIF 1.01, no density, no thumbnail
  const std::uint8_t jfif[14] = {'J', 'F', 'I', 'F', 0, 1, 1, 0, 0, 1, 0, 1, 0, 0};
  out.insert(out.end(), jfif, jfif + 14);
  const int nt = nc == 1 ? 1 : 2;
  appendMarker(out, 0xDB, 2 + 65 * static_cast<std::size_t>(nt));
  for (int t = 0; t < nt; ++t) {
    out.push_back(static_cast<std::uint8_t>(t));
    for (int k = 0; k < 64; ++k)
      out.push_back(qt[t][static_cast<std::size_t>(zz[static_cast<std::size_t>(k)])]);
  }
  appendMarker(out, 0xC0, 8 + 3 * static_cast<std::size_t>(nc));
  out.push_back(8);
  out.push_back(static_cast<std::uint8_t>(height >> 8));
  out.push_back(static_cast<std::uint8_t>(height & 0xFF));
  out.push_back(static_cast<std::uint8_t>(width >> 8));
  out.push_back(static_cast<std::uint8_t>(width & 0xFF));
  out.push_back(static_cast<std::uint8_t>(nc));
  for (int c = 0; c < nc; ++c) {
    out.push_back(static_cast<std::uint8_t>(c + 1));
    out.push_back(0x11);
    out.push_back(static_cast<std::uint8_t>(c == 0 ? 0 : 1));
  }
  std::size_t dhtLength = 2;
  for (int t = 0; t < nt; ++t) dhtLength += 34 + dc[t].values.size() + ac[t].values.size();
  appendMarker(out, 0xC4, dhtLength);
  for (int t = 0; t < nt; ++t)
    for (int cls = 0; cls < 2; ++cls) {
      const HuffmanTable& h = cls == 0 ? dc[t] : ac[t];
      out.push_back(static_cast<std::uint8_t>((cls << 4) | t));
      for (int l = 1; l <= 16; ++l) out.push_back(h.bits[static_cast<std::size_t>(l)]);
      out.insert(out.end(), h.values.begin(), h.values.end());
    }
  appendMarker(out, 0xDA, 6 + 2 * static_cast<std::size_t>(nc));
  out.push_back(static_cast<std::uint8_t>(nc));
  for (int c = 0; c < nc; ++c) {
    out.push_back(static_cast<std::uint8_t>(c + 1));
    out.push_back(static_cast<std::uint8_t>(c == 0 ? 0x00 : 0x11));
  }
  out.push_back(0);
  out.push_back(63);
  out.push_back(0);
  // Pass 3: entropy-coded data.
  BitWriter writer(out);
  forEachSymbol(
      [&](int t, int diff) {
        const int s = category(diff);
        writer.put(dc[t].code[static_cast<std::size_t>(s)],
                   dc[t].size[static_cast<std::size_t>(s)]);
        if (s) writer.put(magnitudeBits(diff, s), s);
      },
      [&](int t, int sym, int v, int s) {
        writer.put(ac[t].code[static_cast<std::size_t>(sym)],
                   ac[t].size[static_cast<std::size_t>(sym)]);
        if (s) writer.put(magnitudeBits(v, s), s);
      });
  writer.flush();
  out.push_back(0xFF);
  out.push_back(0xD9);
  return out;
}

}  // namespace f6d::io::detail::jpeg
