#pragma once
/// @file
/// @brief The parts of image file I/O that need no stb: Netpbm (PGM/PPM, 8 and 16 bit) and PFM
/// codecs, a 16-bit PNG encoder, PNG/JPEG/BMP structure checks that catch truncated and corrupt
/// files before a decoder sees them, CRC-32 and Adler-32. Used by f6d/io/image_io.hpp; the
/// public API is there.
///
/// Every function takes the file's name for its messages and throws f6d::FormatError naming the
/// file and the problem. Parsers only read inside [data, data + size).
///
/// Threading: pure functions; no shared state.

#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <limits>
#include <locale>
#include <memory>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "f6d/core/error.hpp"
#include "f6d/image/image.hpp"

namespace f6d::io::detail {

using Bytes = std::vector<std::uint8_t>;

/// Largest pixel count the readers accept (a guard against absurd headers of corrupt files).
inline constexpr long long kMaxPixels = 1LL << 28;
/// Largest width or height the readers accept.
inline constexpr int kMaxDimension = 1 << 24;

[[noreturn]] inline void formatError(const char* what, const std::string& path,
                                     const std::string& problem) {
  throw FormatError(f6d::detail::concat(what, ": '", path, "': ", problem));
}

inline bool hostIsLittleEndian() noexcept {
  const std::uint16_t one = 1;
  unsigned char b[2];
  std::memcpy(b, &one, 2);
  return b[0] == 1;
}

inline std::uint32_t readBe32(const std::uint8_t* p) noexcept {
  return (std::uint32_t{p[0]} << 24) | (std::uint32_t{p[1]} << 16) | (std::uint32_t{p[2]} << 8) |
         std::uint32_t{p[3]};
}
inline void appendBe32(Bytes& out, std::uint32_t v) {
  out.push_back(static_cast<std::uint8_t>(v >> 24));
  out.push_back(static_cast<std::uint8_t>(v >> 16));
  out.push_back(static_cast<std::uint8_t>(v >> 8));
  out.push_back(static_cast<std::uint8_t>(v));
}

// ---------------------------------------------------------------------------------------------
// CRC-32 (ISO 3309 / PNG, reflected polynomial 0xEDB88320) and Adler-32 (zlib).
// ---------------------------------------------------------------------------------------------

inline const std::array<std::uint32_t, 256>& crcTable() noexcept {
  static const std::array<std::uint32_t, 256> table = [] {
    std::array<std::uint32_t, 256> t{};
    for (std::uint32_t n = 0; n < 256; ++n) {
      std::uint32_t c = n;
      for (int k = 0; k < 8; ++k) c = (c & 1u) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
      t[n] = c;
    }
    return t;
  }();
  return table;
}

/// Continues a CRC-32: pass the previous result as `crc` (0 to start).
inline std::uint32_t crc32(const std::uint8_t* data, std::size_t n,
                           std::uint32_t crc = 0) noexcept {
  const auto& t = crcTable();
  std::uint32_t c = crc ^ 0xFFFFFFFFu;
  for (std::size_t i = 0; i < n; ++i) c = t[(c ^ data[i]) & 0xFFu] ^ (c >> 8);
  return c ^ 0xFFFFFFFFu;
}

inline std::uint32_t adler32(const std::uint8_t* data, std::size_t n) noexcept {
  std::uint32_t a = 1, b = 0;
  while (n > 0) {
    const std::size_t block = n < 5552 ? n : 5552;  // largest block without overflow
    for (std::size_t i = 0; i < block; ++i) {
      a += data[i];
      b += a;
    }
    a %= 65521u;
    b %= 65521u;
    data += block;
    n -= block;
  }
  return (b << 16) | a;
}

/// zlib stream of `data` with uncompressed ("stored") deflate blocks: valid for every inflater,
/// no compression. Used for 16-bit PNG when F6D_IO_EXTERNAL_STB hides stb's compressor.
inline Bytes zlibStored(const std::uint8_t* data, std::size_t n) {
  Bytes out;
  out.reserve(n + n / 65535 * 5 + 16);
  out.push_back(0x78);
  out.push_back(0x01);
  std::size_t pos = 0;
  do {
    const std::size_t len = n - pos < 65535 ? n - pos : 65535;
    const bool last = pos + len == n;
    out.push_back(last ? 1 : 0);
    out.push_back(static_cast<std::uint8_t>(len & 0xFF));
    out.push_back(static_cast<std::uint8_t>(len >> 8));
    out.push_back(static_cast<std::uint8_t>(~len & 0xFF));
    out.push_back(static_cast<std::uint8_t>((~len >> 8) & 0xFF));
    out.insert(out.end(), data + pos, data + pos + len);
    pos += len;
  } while (pos < n);
  appendBe32(out, adler32(data, n));
  return out;
}

// ---------------------------------------------------------------------------------------------
// Container recognition.
// ---------------------------------------------------------------------------------------------

enum class Container { Png, Jpeg, Bmp, Gif, Pnm, Pfm, Unknown };

inline Container sniff(const std::uint8_t* d, std::size_t n) noexcept {
  static const std::uint8_t png[8] = {0x89, 'P', 'N', 'G', 0x0D, 0x0A, 0x1A, 0x0A};
  if (n >= 8 && std::memcmp(d, png, 8) == 0) return Container::Png;
  if (n >= 3 && d[0] == 0xFF && d[1] == 0xD8 && d[2] == 0xFF) return Container::Jpeg;
  if (n >= 2 && d[0] == 'B' && d[1] == 'M') return Container::Bmp;
  if (n >= 6 && (std::memcmp(d, "GIF87a", 6) == 0 || std::memcmp(d, "GIF89a", 6) == 0))
    return Container::Gif;
  if (n >= 2 && d[0] == 'P' && (d[1] == 'f' || d[1] == 'F')) return Container::Pfm;
  if (n >= 2 && d[0] == 'P' && d[1] >= '1' && d[1] <= '7') return Container::Pnm;
  return Container::Unknown;
}

inline const char* containerName(Container c) noexcept {
  switch (c) {
    case Container::Png:
      return "PNG";
    case Container::Jpeg:
      return "JPEG";
    case Container::Bmp:
      return "BMP";
    case Container::Gif:
      return "GIF";
    case Container::Pnm:
      return "PNM";
    case Container::Pfm:
      return "PFM";
    default:
      return "unknown";
  }
}

/// Throws FormatError "unrecognised image format" quoting the first bytes (or "truncated"
/// when the whole file is a prefix of a PNG or JPEG signature).
[[noreturn]] inline void unknownFormat(const char* what, const std::string& path,
                                       const std::uint8_t* d, std::size_t n) {
  static const std::uint8_t png[8] = {0x89, 'P', 'N', 'G', 0x0D, 0x0A, 0x1A, 0x0A};
  static const std::uint8_t jpg[3] = {0xFF, 0xD8, 0xFF};
  if (n < 8 && std::memcmp(d, png, n) == 0)
    formatError(what, path, "truncated PNG (shorter than the signature)");
  if (n < 3 && std::memcmp(d, jpg, n) == 0)
    formatError(what, path, "truncated JPEG (shorter than the signature)");
  std::ostringstream os;
  os << "not a PNG, JPEG, BMP, GIF, PGM/PPM or PFM file (first bytes:";
  static const char* hex = "0123456789abcdef";
  for (std::size_t i = 0; i < n && i < 8; ++i) os << ' ' << hex[d[i] >> 4] << hex[d[i] & 15];
  os << ")";
  formatError(what, path, os.str());
}

// ---------------------------------------------------------------------------------------------
// Structure checks (before decoding): truncation, CRCs, markers.
// ---------------------------------------------------------------------------------------------

/// PNG header fields from IHDR.
struct PngHeader {
  int width = 0;
  int height = 0;
  int bitDepth = 0;
  int colorType = 0;  ///< 0 gray, 2 RGB, 3 palette, 4 gray+alpha, 6 RGBA
  int channels() const noexcept {
    switch (colorType) {
      case 0:
        return 1;
      case 4:
        return 2;
      case 6:
        return 4;
      default:
        return 3;
    }
  }
};

/// Walks the PNG chunk list: signature, IHDR first, every chunk complete with a correct CRC,
/// IEND present. Returns the IHDR fields. Throws FormatError otherwise.
inline PngHeader checkPng(const std::uint8_t* d, std::size_t n, const char* what,
                          const std::string& path) {
  if (n < 8) formatError(what, path, "truncated PNG (shorter than the signature)");
  std::size_t pos = 8;
  PngHeader hdr;
  bool first = true;
  bool haveData = false;
  for (;;) {
    if (pos + 8 > n)
      formatError(
          what, path,
          f6d::detail::concat("truncated PNG: file ends at byte ", n, " before the IEND chunk"));
    const std::uint32_t len = readBe32(d + pos);
    const std::uint8_t* type = d + pos + 4;
    const std::string name(reinterpret_cast<const char*>(type), 4);
    for (int i = 0; i < 4; ++i)
      if (!((type[i] >= 'A' && type[i] <= 'Z') || (type[i] >= 'a' && type[i] <= 'z')))
        formatError(what, path,
                    f6d::detail::concat("corrupt PNG: invalid chunk type at byte ", pos + 4));
    if (len > 0x7FFFFFFFu)
      formatError(what, path, f6d::detail::concat("corrupt PNG: chunk '", name, "' length ", len));
    if (static_cast<unsigned long long>(pos) + 12u + len > n)
      formatError(what, path,
                  f6d::detail::concat("truncated PNG: chunk '", name, "' at byte ", pos, " needs ",
                                      len + 12u, " bytes, the file ends at byte ", n));
    const std::uint32_t stored = readBe32(d + pos + 8 + len);
    if (crc32(type, len + 4u) != stored)
      formatError(
          what, path,
          f6d::detail::concat("corrupt PNG: CRC mismatch in chunk '", name, "' at byte ", pos));
    if (first) {
      if (name != "IHDR" || len != 13)
        formatError(what, path, "corrupt PNG: the first chunk is not a 13-byte IHDR");
      const std::uint8_t* h = d + pos + 8;
      const std::uint32_t w = readBe32(h), ht = readBe32(h + 4);
      if (w == 0 || ht == 0 || w > static_cast<std::uint32_t>(kMaxDimension) ||
          ht > static_cast<std::uint32_t>(kMaxDimension) ||
          static_cast<long long>(w) * static_cast<long long>(ht) > kMaxPixels)
        formatError(what, path,
                    f6d::detail::concat("unsupported PNG size ", w, "x", ht,
                                        " (at most 2^24 per side and 2^28 pixels)"));
      hdr.width = static_cast<int>(w);
      hdr.height = static_cast<int>(ht);
      hdr.bitDepth = h[8];
      hdr.colorType = h[9];
      first = false;
    }
    if (name == "IDAT") haveData = true;
    pos += 12u + len;
    if (name == "IEND") break;
  }
  if (!haveData) formatError(what, path, "corrupt PNG: no IDAT chunk");
  return hdr;
}

/// Walks the JPEG marker segments from SOI to EOI, skipping entropy-coded data; throws
/// FormatError when the file ends before EOI or a segment is malformed. (stb_image 2.27 itself
/// rejects truncated JPEGs, older versions filled the missing part with gray; this check
/// does not depend on the stb version and says what is wrong.)
inline void checkJpeg(const std::uint8_t* d, std::size_t n, const char* what,
                      const std::string& path) {
  const auto truncated = [&](std::size_t at) {
    formatError(what, path,
                f6d::detail::concat("truncated JPEG: the file ends at byte ", at,
                                    " before the end-of-image marker"));
  };
  std::size_t i = 2;
  bool frame = false, scan = false;
  for (;;) {
    if (i >= n) truncated(n);
    if (d[i] != 0xFF)
      formatError(what, path, f6d::detail::concat("corrupt JPEG: expected a marker at byte ", i));
    while (i < n && d[i] == 0xFF) ++i;  // fill bytes
    if (i >= n) truncated(n);
    const std::uint8_t m = d[i++];
    if (m == 0xD9) {
      if (!frame || !scan) formatError(what, path, "corrupt JPEG: no frame or scan before EOI");
      return;
    }
    if (m == 0x01 || (m >= 0xD0 && m <= 0xD7)) continue;  // standalone markers
    if (m == 0xD8 || m == 0x00)
      formatError(what, path,
                  f6d::detail::concat("corrupt JPEG: unexpected marker at byte ", i - 1));
    if (i + 2 > n) truncated(n);
    const std::size_t len = (std::size_t{d[i]} << 8) | d[i + 1];
    if (len < 2) formatError(what, path, f6d::detail::concat("corrupt JPEG: segment length ", len));
    if (i + len > n) truncated(n);
    if ((m >= 0xC0 && m <= 0xCF) && m != 0xC4 && m != 0xC8 && m != 0xCC) frame = true;
    i += len;
    if (m == 0xDA) {  // start of scan: entropy-coded data up to the next real marker
      scan = true;
      for (;;) {
        const void* ff = std::memchr(d + i, 0xFF, n - i);
        if (!ff) truncated(n);
        i = static_cast<std::size_t>(static_cast<const std::uint8_t*>(ff) - d);
        if (i + 1 >= n) truncated(n);
        const std::uint8_t b = d[i + 1];
        if (b == 0x00 || (b >= 0xD0 && b <= 0xD7)) {
          i += 2;  // stuffed byte or restart marker
        } else if (b == 0xFF) {
          i += 1;
        } else {
          break;
        }
      }
    }
  }
}

/// BMP: the header's file size field (when set) and the pixel-data offset must lie inside the
/// file.
inline void checkBmp(const std::uint8_t* d, std::size_t n, const char* what,
                     const std::string& path) {
  if (n < 26) formatError(what, path, "truncated BMP header");
  const auto le32 = [&](std::size_t o) {
    return std::uint32_t{d[o]} | (std::uint32_t{d[o + 1]} << 8) | (std::uint32_t{d[o + 2]} << 16) |
           (std::uint32_t{d[o + 3]} << 24);
  };
  const std::uint32_t size = le32(2), offset = le32(10);
  if ((size != 0 && size > n) || offset >= n)
    formatError(
        what, path,
        f6d::detail::concat("truncated BMP: the header gives ", size, " bytes, the file has ", n));
}

// ---------------------------------------------------------------------------------------------
// Netpbm: P5 (gray) and P6 (RGB), 8 or 16 bit (big-endian samples), binary only.
// ---------------------------------------------------------------------------------------------

/// A small cursor over header text: whitespace and '#' comments between tokens.
struct HeaderReader {
  const std::uint8_t* d;
  std::size_t n;
  std::size_t pos;
  static bool space(std::uint8_t c) noexcept {
    return c == ' ' || c == '\t' || c == '\n' || c == '\r' || c == '\v' || c == '\f';
  }
  /// Skips whitespace and comments; returns false at the end of the data.
  bool skip() noexcept {
    while (pos < n) {
      if (space(d[pos])) {
        ++pos;
      } else if (d[pos] == '#') {
        while (pos < n && d[pos] != '\n' && d[pos] != '\r') ++pos;
      } else {
        return true;
      }
    }
    return false;
  }
  /// Reads a token of at most 64 non-space characters.
  bool token(std::string& out) {
    if (!skip()) return false;
    out.clear();
    while (pos < n && !space(d[pos]) && d[pos] != '#' && out.size() < 64)
      out.push_back(static_cast<char>(d[pos++]));
    return !out.empty();
  }
  /// Reads a decimal integer in [lo, hi].
  bool integer(long long lo, long long hi, long long& v) {
    std::string t;
    if (!token(t) || t.size() > 18) return false;
    v = 0;
    for (char c : t) {
      if (c < '0' || c > '9') return false;
      v = v * 10 + (c - '0');
    }
    return v >= lo && v <= hi;
  }
};

/// A decoded Netpbm/PNG/JPEG raster before conversion to the caller's pixel type.
struct Raster {
  int width = 0;
  int height = 0;
  int channels = 0;                   ///< 1 (gray) or 3 (RGB); alpha already dropped
  int bitDepth = 8;                   ///< 8 (uint8 samples) or 16 (host-order uint16 samples)
  int maxval = 255;                   ///< full-scale sample value (255, 65535, or a PNM maxval)
  const void* pixels = nullptr;       ///< rows contiguous, channels interleaved
  std::shared_ptr<const void> owner;  ///< keeps `pixels` alive
};

struct PnmHeader {
  int channels = 0;
  int width = 0;
  int height = 0;
  int maxval = 0;
  std::size_t offset = 0;  ///< first byte of the raster
};

inline PnmHeader parsePnmHeader(const std::uint8_t* d, std::size_t n, const char* what,
                                const std::string& path) {
  if (n < 2 || d[0] != 'P') formatError(what, path, "not a PNM file");
  if (d[1] == '1' || d[1] == '2' || d[1] == '3' || d[1] == '4' || d[1] == '7')
    formatError(what, path,
                f6d::detail::concat("unsupported PNM variant 'P", static_cast<char>(d[1]),
                                    "' (only binary P5 gray and P6 RGB are read)"));
  if (d[1] != '5' && d[1] != '6') formatError(what, path, "not a PNM file");
  PnmHeader h;
  h.channels = d[1] == '5' ? 1 : 3;
  HeaderReader r{d, n, 2};
  long long w = 0, ht = 0, mv = 0;
  if (!r.integer(1, kMaxDimension, w) || !r.integer(1, kMaxDimension, ht))
    formatError(what, path,
                r.pos >= n ? "truncated PNM header" : "corrupt PNM header: invalid width/height");
  if (w * ht > kMaxPixels)
    formatError(what, path, f6d::detail::concat("unsupported PNM size ", w, "x", ht));
  if (!r.integer(1, 65535, mv))
    formatError(what, path,
                r.pos >= n ? "truncated PNM header"
                           : "corrupt PNM header: maxval must be an integer in [1, 65535]");
  if (r.pos >= n || !HeaderReader::space(d[r.pos]))
    formatError(what, path, "truncated PNM: no raster after the header");
  h.width = static_cast<int>(w);
  h.height = static_cast<int>(ht);
  h.maxval = static_cast<int>(mv);
  h.offset = r.pos + 1;  // exactly one whitespace character ends the header
  return h;
}

/// Decodes a P5/P6 file held in `file` (kept alive by `owner`). 8-bit rasters point into the
/// file data; 16-bit samples are converted from big-endian. Samples above maxval are rejected.
inline Raster decodePnm(const std::shared_ptr<const Bytes>& file, const char* what,
                        const std::string& path) {
  const std::uint8_t* d = file->data();
  const std::size_t n = file->size();
  const PnmHeader h = parsePnmHeader(d, n, what, path);
  const int bytes = h.maxval > 255 ? 2 : 1;
  const std::size_t samples = static_cast<std::size_t>(h.width) *
                              static_cast<std::size_t>(h.height) *
                              static_cast<std::size_t>(h.channels);
  const std::size_t need = samples * static_cast<std::size_t>(bytes);
  if (n - h.offset < need)
    formatError(what, path,
                f6d::detail::concat("truncated PNM: the ", h.width, "x", h.height, " raster needs ",
                                    need, " bytes, the file has ", n - h.offset));
  Raster out;
  out.width = h.width;
  out.height = h.height;
  out.channels = h.channels;
  out.maxval = h.maxval;
  const std::uint8_t* p = d + h.offset;
  if (bytes == 1) {
    if (h.maxval < 255)
      for (std::size_t i = 0; i < samples; ++i)
        if (p[i] > h.maxval)
          formatError(
              what, path,
              f6d::detail::concat("corrupt PNM: sample ", int{p[i]}, " exceeds maxval ", h.maxval));
    out.bitDepth = 8;
    out.pixels = p;
    out.owner = file;
  } else {
    auto buf = std::make_shared<std::vector<std::uint16_t>>(samples);
    std::uint16_t* q = buf->data();
    bool bad = false;
    for (std::size_t i = 0; i < samples; ++i) {
      q[i] = static_cast<std::uint16_t>((p[2 * i] << 8) | p[2 * i + 1]);
      bad = bad || q[i] > h.maxval;
    }
    if (bad)
      formatError(what, path,
                  f6d::detail::concat("corrupt PNM: a sample exceeds maxval ", h.maxval));
    out.bitDepth = 16;
    out.pixels = q;
    out.owner = std::shared_ptr<const void>(buf, buf->data());
  }
  return out;
}

/// P5/P6 file: 8-bit samples with maxval 255, or 16-bit big-endian samples with maxval 65535.
/// @param channels 1 (P5) or 3 (P6); @param sampleBytes 1 or 2; rows with `strideBytes`.
inline Bytes encodePnm(const void* pixels, int width, int height, std::ptrdiff_t strideBytes,
                       int channels, int sampleBytes) {
  const std::string header =
      f6d::detail::concat(channels == 1 ? "P5" : "P6", "\n", width, " ", height, "\n",
                          sampleBytes == 1 ? 255 : 65535, "\n");
  const std::size_t rowBytes = static_cast<std::size_t>(width) *
                               static_cast<std::size_t>(channels) *
                               static_cast<std::size_t>(sampleBytes);
  Bytes out(header.size() + rowBytes * static_cast<std::size_t>(height));
  std::memcpy(out.data(), header.data(), header.size());
  std::uint8_t* o = out.data() + header.size();
  for (int y = 0; y < height; ++y, o += rowBytes) {
    const std::uint8_t* row = static_cast<const std::uint8_t*>(pixels) + y * strideBytes;
    if (sampleBytes == 1) {
      std::memcpy(o, row, rowBytes);
    } else {
      for (std::size_t i = 0; i < rowBytes / 2; ++i) {
        std::uint16_t v;
        std::memcpy(&v, row + 2 * i, 2);
        o[2 * i] = static_cast<std::uint8_t>(v >> 8);
        o[2 * i + 1] = static_cast<std::uint8_t>(v & 0xFF);
      }
    }
  }
  return out;
}

// ---------------------------------------------------------------------------------------------
// PFM: "Pf" (gray) / "PF" (RGB), 32-bit floats, endianness from the sign of the scale
// (negative: little-endian), rows stored bottom to top.
// ---------------------------------------------------------------------------------------------

struct PfmHeader {
  int channels = 0;
  int width = 0;
  int height = 0;
  bool littleEndian = true;
  std::size_t offset = 0;
};

inline PfmHeader parsePfmHeader(const std::uint8_t* d, std::size_t n, const char* what,
                                const std::string& path) {
  if (n < 2 || d[0] != 'P' || (d[1] != 'f' && d[1] != 'F'))
    formatError(what, path, "not a PFM file (expected 'Pf' or 'PF')");
  PfmHeader h;
  h.channels = d[1] == 'f' ? 1 : 3;
  HeaderReader r{d, n, 2};
  if (r.pos >= n) formatError(what, path, "truncated PFM header");
  if (!HeaderReader::space(d[r.pos]))
    formatError(what, path, "corrupt PFM header: no whitespace after the magic");
  long long w = 0, ht = 0;
  if (!r.integer(1, kMaxDimension, w) || !r.integer(1, kMaxDimension, ht))
    formatError(what, path,
                r.pos >= n ? "truncated PFM header" : "corrupt PFM header: invalid width/height");
  if (w * ht > kMaxPixels)
    formatError(what, path, f6d::detail::concat("unsupported PFM size ", w, "x", ht));
  std::string t;
  if (!r.token(t) || r.pos >= n)
    formatError(what, path, "truncated PFM header (no complete scale/endianness field)");
  std::istringstream is(t);
  is.imbue(std::locale::classic());
  double scale = 0;
  is >> scale;
  if (is.fail() || !is.eof() || !std::isfinite(scale) || scale == 0)
    formatError(
        what, path,
        f6d::detail::concat("corrupt PFM header: scale '", t, "' is not a finite non-zero number"));
  if (r.pos >= n || !HeaderReader::space(d[r.pos]))
    formatError(what, path, "truncated PFM: no raster after the header");
  h.width = static_cast<int>(w);
  h.height = static_cast<int>(ht);
  h.littleEndian = scale < 0;
  h.offset = r.pos + 1;
  return h;
}

/// Decodes a PFM raster into `out` (channels floats per pixel, top row first). T is float
/// (requires 'Pf') or Rgb<float> ('PF', or 'Pf' replicated into three channels).
template <typename T>
Image<T> decodePfm(const std::uint8_t* d, std::size_t n, const char* what,
                   const std::string& path) {
  const PfmHeader h = parsePfmHeader(d, n, what, path);
  constexpr int outChannels = sizeof(T) / sizeof(float);
  if (outChannels == 1 && h.channels == 3)
    formatError(what, path, "colour PFM ('PF'); read it with readPfmRgb");
  const std::size_t need = static_cast<std::size_t>(h.width) * static_cast<std::size_t>(h.height) *
                           static_cast<std::size_t>(h.channels) * 4u;
  if (n - h.offset < need)
    formatError(what, path,
                f6d::detail::concat("truncated PFM: the ", h.width, "x", h.height, "x", h.channels,
                                    " raster needs ", need, " bytes, the file has ", n - h.offset));
  Image<T> img(h.width, h.height);
  const bool swap = h.littleEndian != hostIsLittleEndian();
  const std::size_t rowBytes =
      static_cast<std::size_t>(h.width) * static_cast<std::size_t>(h.channels) * 4u;
  for (int y = 0; y < h.height; ++y) {
    const std::uint8_t* src = d + h.offset + static_cast<std::size_t>(h.height - 1 - y) * rowBytes;
    float* dst = reinterpret_cast<float*>(img.row(y));
    for (int x = 0; x < h.width; ++x) {
      for (int c = 0; c < outChannels; ++c) {
        const std::uint8_t* s =
            src + (static_cast<std::size_t>(x) * static_cast<std::size_t>(h.channels) +
                   static_cast<std::size_t>(h.channels == 1 ? 0 : c)) *
                      4u;
        std::uint8_t b[4] = {s[0], s[1], s[2], s[3]};
        if (swap) {
          std::swap(b[0], b[3]);
          std::swap(b[1], b[2]);
        }
        std::memcpy(dst + x * outChannels + c, b, 4);
      }
    }
  }
  return img;
}

/// PFM file in host byte order (scale -1 on little-endian hosts, +1 on big-endian ones), rows
/// bottom to top. channels 1 ('Pf') or 3 ('PF').
inline Bytes encodePfm(const float* pixels, int width, int height, std::ptrdiff_t strideFloats,
                       int channels) {
  const std::string header =
      f6d::detail::concat(channels == 1 ? "Pf" : "PF", "\n", width, " ", height, "\n",
                          hostIsLittleEndian() ? "-1" : "1", "\n");
  const std::size_t rowBytes =
      static_cast<std::size_t>(width) * static_cast<std::size_t>(channels) * 4u;
  Bytes out(header.size() + rowBytes * static_cast<std::size_t>(height));
  std::memcpy(out.data(), header.data(), header.size());
  for (int y = 0; y < height; ++y)
    std::memcpy(out.data() + header.size() + static_cast<std::size_t>(height - 1 - y) * rowBytes,
                pixels + y * strideFloats, rowBytes);
  return out;
}

// ---------------------------------------------------------------------------------------------
// 16-bit PNG encoder (stb_image_write writes 8-bit PNG only).
// ---------------------------------------------------------------------------------------------

inline void appendPngChunk(Bytes& out, const char* type, const std::uint8_t* data, std::size_t n) {
  appendBe32(out, static_cast<std::uint32_t>(n));
  const std::size_t start = out.size();
  out.insert(out.end(), type, type + 4);
  if (n) out.insert(out.end(), data, data + n);
  appendBe32(out, crc32(out.data() + start, n + 4));
}

/// PNG with 16-bit samples: colour type 0 (channels 1) or 2 (channels 3), no interlace,
/// filter type 0 on every row; `compress(raw)` turns the filtered rows into a zlib stream.
template <typename Compress>
Bytes encodePng16(const std::uint16_t* pixels, int width, int height, std::ptrdiff_t strideElems,
                  int channels, Compress&& compress) {
  const std::size_t rowSamples =
      static_cast<std::size_t>(width) * static_cast<std::size_t>(channels);
  Bytes raw((1 + 2 * rowSamples) * static_cast<std::size_t>(height));
  std::uint8_t* o = raw.data();
  for (int y = 0; y < height; ++y) {
    const std::uint16_t* row = pixels + y * strideElems;
    *o++ = 0;  // filter: none
    for (std::size_t i = 0; i < rowSamples; ++i) {
      *o++ = static_cast<std::uint8_t>(row[i] >> 8);
      *o++ = static_cast<std::uint8_t>(row[i] & 0xFF);
    }
  }
  const Bytes z = compress(raw);
  Bytes out = {0x89, 'P', 'N', 'G', 0x0D, 0x0A, 0x1A, 0x0A};
  out.reserve(z.size() + 128);
  std::uint8_t ihdr[13];
  const std::uint32_t w = static_cast<std::uint32_t>(width), h = static_cast<std::uint32_t>(height);
  const std::uint8_t head[13] = {static_cast<std::uint8_t>(w >> 24),
                                 static_cast<std::uint8_t>(w >> 16),
                                 static_cast<std::uint8_t>(w >> 8),
                                 static_cast<std::uint8_t>(w),
                                 static_cast<std::uint8_t>(h >> 24),
                                 static_cast<std::uint8_t>(h >> 16),
                                 static_cast<std::uint8_t>(h >> 8),
                                 static_cast<std::uint8_t>(h),
                                 16,
                                 static_cast<std::uint8_t>(channels == 1 ? 0 : 2),
                                 0,
                                 0,
                                 0};
  std::memcpy(ihdr, head, 13);
  appendPngChunk(out, "IHDR", ihdr, 13);
  constexpr std::size_t kChunk = 1u << 20;  // IDAT chunks of 1 MiB
  for (std::size_t pos = 0; pos < z.size(); pos += kChunk)
    appendPngChunk(out, "IDAT", z.data() + pos, z.size() - pos < kChunk ? z.size() - pos : kChunk);
  appendPngChunk(out, "IEND", nullptr, 0);
  return out;
}

}  // namespace f6d::io::detail
