#pragma once
/// @file
/// @brief Reading and writing image files: PNG (8/16 bit), JPEG, PGM/PPM (8/16 bit), PFM, and
/// reading BMP and GIF (first frame). CMake target f6d::io (adds the stb include folder).
///
/// Reading (format recognised from the file's content, not its name)
/// - readGray8 / readGray16 / readRgb8 / readRgb16 accept PNG, JPEG, BMP, GIF, binary PGM (P5)
///   and PPM (P6). Colour files read as gray use ITU-R BT.601 weights (rgbToGray, identical to
///   OpenCV's RGB2GRAY); gray files read as RGB replicate the gray value; alpha is dropped.
/// - Sample values are returned as stored. The one rescaling: a file with more than 8 bits per
///   sample (16-bit PNG, PNM with maxval > 255) read into 8 bits becomes
///   round(v * 255 / maxval) (maxval 65535 for PNG). An 8-bit file read into 16 bits keeps its
///   values (0..255, "widened"), as do PNM files with maxval < 255. PNGs with 1/2/4-bit samples
///   are expanded to 0..255 by stb_image.
/// - readPfm reads grayscale PFM ('Pf'); a colour PFM ('PF') is rejected with FormatError
///   (readPfmRgb reads it, and reads 'Pf' into three equal channels). Both byte orders
///   (negative scale: little-endian); PFM rows are stored bottom to top, the returned image
///   has row 0 at the top. The scale's magnitude is ignored; values (NaN, inf) as stored.
/// - probe() reports format, size, channels and bit depth.
/// Writing (format chosen by the extension, case-insensitive)
/// - .png: uint8, uint16, Rgb8, Rgb16 (8-bit by stb_image_write; 16-bit PNG written by f6d:
///   IHDR bit depth 16, filter 0 on every row, zlib by stb's stbi_zlib_compress); .jpg/.jpeg:
///   uint8, Rgb8, baseline JFIF by f6d's encoder (io/detail/jpeg_encoder.hpp: gray or YCbCr 4:4:4,
///   per-image optimised Huffman tables; quality 95 by default, 1..100 with the quality
///   overload); .pgm: uint8, uint16; .ppm: Rgb8, Rgb16;
///   .pnm: any of these four (P5/P6; 16-bit samples big-endian, maxval 65535); .pfm: float,
///   Rgb<float> (host byte order, rows bottom to top). writePfm writes PFM whatever the name.
/// - Every write goes to a temporary file in the destination folder that is renamed onto the
///   destination only when complete (f6d::AtomicFileWriter): a failed write leaves no file
///   and no partial file behind.
/// Errors
/// - IoError: the file cannot be opened, read or written (message names the file and the
///   system's reason). FormatError (derived from IoError): empty, truncated, corrupt or
///   unsupported content (PNG chunks are CRC-checked and IEND required; a JPEG must reach its
///   EOI marker; PNM/PFM headers, maxval and raster size are checked). InvalidArgument: unknown
///   extension (named), a pixel type the format cannot hold, an empty image, a bad quality.
///   Garbage input raises FormatError (tested on fixed-seed random bytes behind every magic
///   number, and on every truncation of small files, under ASan+UBSan).
/// - Limits: at most 2^24 pixels per side and 2^28 pixels; a compressed file whose header
///   announces more pixels than its size could hold (generous per-format bounds) is rejected
///   as corrupt before anything is allocated.
///
/// Configuration macros
/// - F6D_IO_EXTERNAL_STB: do not compile stb's implementation into this translation unit; the
///   program links its own stb_image / stb_image_write (with their PNG, JPEG, BMP and GIF
///   decoders). 16-bit PNGs are then written with uncompressed (stored) deflate blocks, since
///   stbi_zlib_compress is not part of stb's public header.
/// - Without it (the default), stb is compiled in as static functions (STB_IMAGE_STATIC,
///   STB_IMAGE_WRITE_STATIC; decoders PNG, JPEG, BMP, GIF only; no stdio): every translation
///   unit that includes this header gets a private copy and nothing clashes at link time.
///   Include this header before any other inclusion of stb_image.h / stb_image_write.h in the
///   same translation unit.
///
/// Threading: all functions are safe to call concurrently (stb keeps its failure reason in
/// thread-local storage; f6d sets no global stb option).

#include <cerrno>
#include <climits>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <memory>
#include <string>
#include <system_error>
#include <type_traits>
#include <vector>

#include "f6d/core/atomic_file.hpp"
#include "f6d/core/error.hpp"
#include "f6d/image/convert.hpp"
#include "f6d/image/image.hpp"
#include "f6d/io/detail/image_formats.hpp"
#include "f6d/io/detail/jpeg_encoder.hpp"

#if !defined(F6D_IO_EXTERNAL_STB)
#define STB_IMAGE_STATIC
#define STB_IMAGE_WRITE_STATIC
#define STB_IMAGE_IMPLEMENTATION
#define STB_IMAGE_WRITE_IMPLEMENTATION
#define STBI_NO_STDIO
#define STBI_WRITE_NO_STDIO
#define STBI_NO_LINEAR
#define STBI_ONLY_PNG
#define STBI_ONLY_JPEG
#define STBI_ONLY_BMP
#define STBI_ONLY_GIF
#endif

#if defined(__GNUC__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wunused-function"
#pragma GCC diagnostic ignored "-Wunused-parameter"
#pragma GCC diagnostic ignored "-Wunused-but-set-variable"
#pragma GCC diagnostic ignored "-Wsign-compare"
#pragma GCC diagnostic ignored "-Wshadow"
#pragma GCC diagnostic ignored "-Wimplicit-fallthrough"
#pragma GCC diagnostic ignored "-Wmissing-field-initializers"
#pragma GCC diagnostic ignored "-Wtype-limits"
#pragma GCC diagnostic ignored "-Wconversion"
#pragma GCC diagnostic ignored "-Wsign-conversion"
#pragma GCC diagnostic ignored "-Wdouble-promotion"
#pragma GCC diagnostic ignored "-Wold-style-cast"
#pragma GCC diagnostic ignored "-Wcast-qual"
#pragma GCC diagnostic ignored "-Wcast-align"
#pragma GCC diagnostic ignored "-Wpedantic"
#pragma GCC diagnostic ignored "-Wzero-as-null-pointer-constant"
#if !defined(__clang__)
#pragma GCC diagnostic ignored "-Wuseless-cast"
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#pragma GCC diagnostic ignored "-Wduplicated-branches"
#else
#pragma GCC diagnostic ignored "-Wcomma"
#pragma GCC diagnostic ignored "-Wextra-semi-stmt"
#pragma GCC diagnostic ignored "-Wimplicit-int-conversion"
#endif
#elif defined(_MSC_VER)
#pragma warning(push, 0)
#endif

#include <stb_image.h>
#include <stb_image_write.h>

#if defined(__GNUC__)
#pragma GCC diagnostic pop
#elif defined(_MSC_VER)
#pragma warning(pop)
#endif

#if !defined(F6D_IO_EXTERNAL_STB)
#undef STB_IMAGE_IMPLEMENTATION
#undef STB_IMAGE_WRITE_IMPLEMENTATION
#endif

namespace f6d::io {

/// What probe() finds in a file's header.
struct ImageInfo {
  std::string format;  ///< "png", "jpeg", "bmp", "gif", "pgm", "ppm" or "pfm"
  int width = 0;
  int height = 0;
  int channels = 0;  ///< as stored: 1 gray, 2 gray+alpha, 3 RGB (or palette), 4 RGBA
  int bitDepth = 0;  ///< bits per sample as stored: 1, 2, 4, 8, 16, or 32 (PFM float)
};

namespace detail {

/// Reads a whole file. IoError naming the file when it cannot be opened or read.
inline std::shared_ptr<const Bytes> readWholeFile(const std::string& path, const char* what) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec))
    throw IoError(f6d::detail::concat(what, ": '", path, "': is a directory, not an image file"));
  std::FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) {
    const int e = errno;
    throw IoError(f6d::detail::concat(what, ": '", path, "': cannot open (",
                                      std::generic_category().message(e), ")"));
  }
  auto bytes = std::make_shared<Bytes>();
  const auto hint = std::filesystem::file_size(path, ec);
  if (!ec && hint < (std::uintmax_t{1} << 40)) bytes->reserve(static_cast<std::size_t>(hint));
  std::size_t size = 0;
  for (;;) {
    if (bytes->size() - size < 65536) bytes->resize(size + 65536);
    const std::size_t got = std::fread(bytes->data() + size, 1, bytes->size() - size, f);
    size += got;
    if (got == 0) break;
  }
  const bool failed = std::ferror(f) != 0;
  const int e = errno;
  std::fclose(f);
  if (failed)
    throw IoError(f6d::detail::concat(what, ": '", path, "': read error (",
                                      std::generic_category().message(e), ")"));
  bytes->resize(size);
  return bytes;
}

/// Decodes a PNG/JPEG/BMP/GIF/PNM file into a Raster with 1 or 3 channels (1 when the file is
/// gray, 3 when it is colour).
inline Raster decodeRaster(const std::shared_ptr<const Bytes>& file, const char* what,
                           const std::string& path) {
  const std::uint8_t* d = file->data();
  const std::size_t n = file->size();
  if (n == 0) formatError(what, path, "empty file");
  const Container c = sniff(d, n);
  int fileChannels = 0;
  bool sixteen = false;
  switch (c) {
    case Container::Pnm:
      return decodePnm(file, what, path);
    case Container::Pfm:
      formatError(what, path, "PFM (floating-point) file; read it with readPfm or readPfmRgb");
    case Container::Unknown:
      unknownFormat(what, path, d, n);
    case Container::Png: {
      const PngHeader h = checkPng(d, n, what, path);
      fileChannels = h.channels();
      sixteen = h.bitDepth == 16;
      break;
    }
    case Container::Jpeg:
      checkJpeg(d, n, what, path);
      break;
    case Container::Bmp:
      checkBmp(d, n, what, path);
      break;
    case Container::Gif:
      break;
  }
  if (n > static_cast<std::size_t>(INT_MAX))
    formatError(what, path, "file larger than 2 GiB, beyond stb_image's limit");
  const int len = static_cast<int>(n);
  int w = 0, h = 0, comp = 0;
  if (!stbi_info_from_memory(d, len, &w, &h, &comp))
    formatError(what, path,
                f6d::detail::concat("corrupt ", containerName(c),
                                    " header (stb_image: ", stbi_failure_reason(), ")"));
  if (w <= 0 || h <= 0 || w > kMaxDimension || h > kMaxDimension ||
      static_cast<long long>(w) * h > kMaxPixels)
    formatError(what, path,
                f6d::detail::concat("unsupported ", containerName(c), " size ", w, "x", h));
  // A corrupt header can announce a huge image; no real file holds more pixels per byte than
  // deflate, LZW or JPEG's entropy coding can reach (generous bounds), so refuse before stb
  // allocates the raster.
  const long long perByte = c == Container::Jpeg ? 4096 : c == Container::Bmp ? 512 : 16384;
  if (static_cast<long long>(w) * h > perByte * static_cast<long long>(n))
    formatError(what, path,
                f6d::detail::concat("corrupt ", containerName(c), ": a ", w, "x", h,
                                    " image cannot be stored in ", n, " bytes"));
  if (c != Container::Png) fileChannels = comp;
  const int req = fileChannels <= 2 ? 1 : 3;
  void* pixels = nullptr;
  if (sixteen)
    pixels = stbi_load_16_from_memory(d, len, &w, &h, &comp, req);
  else
    pixels = stbi_load_from_memory(d, len, &w, &h, &comp, req);
  if (!pixels)
    formatError(what, path,
                f6d::detail::concat("corrupt ", containerName(c),
                                    " data (stb_image: ", stbi_failure_reason(), ")"));
  Raster r;
  r.width = w;
  r.height = h;
  r.channels = req;
  r.bitDepth = sixteen ? 16 : 8;
  r.maxval = sixteen ? 65535 : 255;
  r.pixels = pixels;
  r.owner = std::shared_ptr<const void>(pixels, [](const void* p) {
    stbi_image_free(const_cast<void*>(p));  // NOLINT(cppcoreguidelines-pro-type-const-cast)
  });
  return r;
}

/// v * 255 / maxval, rounded half up.
inline std::uint8_t to8(std::uint32_t v, std::uint32_t maxval) noexcept {
  return static_cast<std::uint8_t>((v * 255u + maxval / 2u) / maxval);
}

/// Converts a Raster to Image<T> (T = uint8, uint16, Rgb8, Rgb16) by the rules in the file
/// comment.
template <typename T>
Image<T> rasterTo(const Raster& r) {
  const int w = r.width, h = r.height;
  Image<T> out(w, h);
  const std::uint32_t maxval = static_cast<std::uint32_t>(r.maxval);
  if (r.bitDepth == 8) {
    const auto* p8 = static_cast<const std::uint8_t*>(r.pixels);
    if (r.channels == 1) {
      const ImageView<const std::uint8_t> g(p8, w, h);
      for (int y = 0; y < h; ++y) {
        const std::uint8_t* s = g.row(y);
        T* o = out.row(y);
        for (int x = 0; x < w; ++x) {
          if constexpr (std::is_same_v<T, Rgb8> || std::is_same_v<T, Rgb16>) {
            using C = decltype(T::r);
            o[x] = T{C(s[x]), C(s[x]), C(s[x])};
          } else {
            o[x] = static_cast<T>(s[x]);
          }
        }
      }
    } else {
      const ImageView<const Rgb8> rgb(reinterpret_cast<const Rgb8*>(p8), w, h);
      if constexpr (std::is_same_v<T, std::uint8_t>) {
        rgbToGray(rgb, out.view());
      } else if constexpr (std::is_same_v<T, std::uint16_t>) {
        Image<std::uint8_t> g(w, h);
        rgbToGray(rgb, g.view());
        convert<std::uint8_t, std::uint16_t>(g.view(), out.view());
      } else {
        for (int y = 0; y < h; ++y) {
          const Rgb8* s = rgb.row(y);
          T* o = out.row(y);
          for (int x = 0; x < w; ++x) {
            using C = decltype(T::r);
            o[x] = T{C(s[x].r), C(s[x].g), C(s[x].b)};
          }
        }
      }
    }
  } else {
    const auto* p16 = static_cast<const std::uint16_t*>(r.pixels);
    if (r.channels == 1) {
      const ImageView<const std::uint16_t> g(p16, w, h);
      for (int y = 0; y < h; ++y) {
        const std::uint16_t* s = g.row(y);
        T* o = out.row(y);
        for (int x = 0; x < w; ++x) {
          if constexpr (std::is_same_v<T, std::uint8_t>) {
            o[x] = to8(s[x], maxval);
          } else if constexpr (std::is_same_v<T, std::uint16_t>) {
            o[x] = s[x];
          } else if constexpr (std::is_same_v<T, Rgb8>) {
            const std::uint8_t v = to8(s[x], maxval);
            o[x] = Rgb8{v, v, v};
          } else {
            o[x] = Rgb16{s[x], s[x], s[x]};
          }
        }
      }
    } else {
      const ImageView<const Rgb16> rgb(reinterpret_cast<const Rgb16*>(p16), w, h);
      if constexpr (std::is_same_v<T, std::uint16_t>) {
        rgbToGray(rgb, out.view());
      } else if constexpr (std::is_same_v<T, std::uint8_t>) {
        Image<std::uint16_t> g(w, h);
        rgbToGray(rgb, g.view());
        for (int y = 0; y < h; ++y)
          for (int x = 0; x < w; ++x) out(x, y) = to8(g(x, y), maxval);
      } else if constexpr (std::is_same_v<T, Rgb8>) {
        for (int y = 0; y < h; ++y) {
          const Rgb16* s = rgb.row(y);
          Rgb8* o = out.row(y);
          for (int x = 0; x < w; ++x)
            o[x] = Rgb8{to8(s[x].r, maxval), to8(s[x].g, maxval), to8(s[x].b, maxval)};
        }
      } else {
        out.view().copyFrom(rgb);
      }
    }
  }
  return out;
}

template <typename T>
Image<T> readAs(const std::string& path, const char* what) {
  const auto file = readWholeFile(path, what);
  return rasterTo<T>(decodeRaster(file, what, path));
}

// ---------------------------------------------------------------------------------------------
// Writing.
// ---------------------------------------------------------------------------------------------

enum class OutFormat { Png, Jpeg, Pgm, Ppm, Pnm, Pfm };

inline OutFormat outFormat(const std::string& path, const char* what) {
  std::string ext = std::filesystem::path(path).extension().string();
  for (char& ch : ext)
    if (ch >= 'A' && ch <= 'Z') ch = static_cast<char>(ch - 'A' + 'a');
  if (ext == ".png") return OutFormat::Png;
  if (ext == ".jpg" || ext == ".jpeg") return OutFormat::Jpeg;
  if (ext == ".pgm") return OutFormat::Pgm;
  if (ext == ".ppm") return OutFormat::Ppm;
  if (ext == ".pnm") return OutFormat::Pnm;
  if (ext == ".pfm") return OutFormat::Pfm;
  throw InvalidArgument(f6d::detail::concat(what, ": '", path, "': unknown extension '", ext,
                                            "' (use .png, .jpg, .jpeg, .pgm, .ppm, .pnm or .pfm)"));
}

inline void appendToBytes(void* context, void* data, int size) {
  auto* out = static_cast<Bytes*>(context);
  const auto* p = static_cast<const std::uint8_t*>(data);
  out->insert(out->end(), p, p + size);
}

inline void writeBytes(const std::string& path, const Bytes& bytes) {
  AtomicFileWriter file(path);
  file.write(bytes.data(), bytes.size());
  file.commit();
}

/// 8-bit PNG (channels 1 or 3) through stb_image_write, or JPEG through f6d's encoder.
inline Bytes encode8(OutFormat f, const void* pixels, int w, int h, std::ptrdiff_t strideBytes,
                     int channels, int quality, const char* what, const std::string& path) {
  if (f == OutFormat::Jpeg) {
    require(w <= 65535 && h <= 65535, what, ": '", path,
            "': JPEG images are at most 65535 pixels per side, this one is ", w, "x", h);
    return jpeg::encode(static_cast<const std::uint8_t*>(pixels), w, h, strideBytes, channels,
                        quality);
  }
  require(static_cast<long long>(w) * channels + 1 < INT_MAX / h && strideBytes < INT_MAX, what,
          ": '", path, "': ", w, "x", h, " is too large for the PNG writer");
  Bytes out;
  const int ok = stbi_write_png_to_func(appendToBytes, &out, w, h, channels, pixels,
                                        static_cast<int>(strideBytes));
  if (!ok || out.empty())
    throw IoError(
        f6d::detail::concat(what, ": '", path, "': PNG encoding failed (out of memory?)"));
  return out;
}

inline Bytes encodePng16Checked(const std::uint16_t* pixels, int w, int h,
                                std::ptrdiff_t strideElems, int channels, const char* what,
                                const std::string& path) {
  require((2LL * w * channels + 1) * h < INT_MAX, what, ": '", path, "': ", w, "x", h,
          " is too large for the 16-bit PNG writer");
  return encodePng16(pixels, w, h, strideElems, channels, [&](const Bytes& raw) {
#if defined(F6D_IO_EXTERNAL_STB)
    return zlibStored(raw.data(), raw.size());
#else
    int outLen = 0;
    unsigned char* z = stbi_zlib_compress(const_cast<unsigned char*>(raw.data()),  // NOLINT
                                          static_cast<int>(raw.size()), &outLen, 8);
    if (!z) throw IoError(f6d::detail::concat(what, ": '", path, "': zlib compression failed"));
    Bytes out(z, z + outLen);
    STBIW_FREE(z);
    return out;
#endif
  });
}

template <typename T>
constexpr const char* pixelName() {
  if constexpr (std::is_same_v<T, std::uint8_t>)
    return "uint8 gray";
  else if constexpr (std::is_same_v<T, std::uint16_t>)
    return "uint16 gray";
  else if constexpr (std::is_same_v<T, Rgb8>)
    return "8-bit RGB";
  else if constexpr (std::is_same_v<T, Rgb16>)
    return "16-bit RGB";
  else if constexpr (std::is_same_v<T, float>)
    return "float gray";
  else
    return "float RGB";
}

template <typename T>
[[noreturn]] void rejectPixels(const char* what, const std::string& path, const char* why) {
  throw InvalidArgument(
      f6d::detail::concat(what, ": '", path, "': cannot write ", pixelName<T>(), " pixels: ", why));
}

template <typename T>
void writeAny(const std::string& path, ImageView<const T> img, int quality, bool qualityGiven) {
  const char* what = "writeImage";
  const OutFormat f = outFormat(path, what);
  require(!img.empty(), what, ": '", path, "': the image is empty (", img.width(), "x",
          img.height(), ")");
  require(!qualityGiven || f == OutFormat::Jpeg, what, ": '", path,
          "': a quality is only meaningful for JPEG (.jpg, .jpeg)");
  require(quality >= 1 && quality <= 100, what, ": '", path, "': JPEG quality ", quality,
          " is outside [1, 100]");
  constexpr bool gray = std::is_same_v<T, std::uint8_t> || std::is_same_v<T, std::uint16_t>;
  constexpr bool is8 = std::is_same_v<T, std::uint8_t> || std::is_same_v<T, Rgb8>;
  constexpr bool isFloat = std::is_same_v<T, float> || std::is_same_v<T, Rgb<float>>;
  constexpr int channels = gray || std::is_same_v<T, float> ? 1 : 3;
  const auto reject = [&](const char* why) { rejectPixels<T>(what, path, why); };
  const std::ptrdiff_t strideBytes = img.stride() * static_cast<std::ptrdiff_t>(sizeof(T));
  Bytes bytes;
  if constexpr (isFloat) {
    if (f != OutFormat::Pfm)
      reject("floating-point images are written as PFM (.pfm); convert() them to integers first");
    bytes = encodePfm(reinterpret_cast<const float*>(img.data()), img.width(), img.height(),
                      img.stride() * channels, channels);
  } else {
    switch (f) {
      case OutFormat::Pfm:
        rejectPixels<T>(what, path, "PFM holds floating-point samples; convert() to float first");
      case OutFormat::Jpeg:
        if (!is8) reject("JPEG holds 8-bit samples only; use .png or .pgm/.ppm for 16 bits");
        bytes = encode8(f, img.data(), img.width(), img.height(), strideBytes, channels, quality,
                        what, path);
        break;
      case OutFormat::Png:
        if constexpr (is8)
          bytes = encode8(f, img.data(), img.width(), img.height(), strideBytes, channels, 0, what,
                          path);
        else
          bytes =
              encodePng16Checked(reinterpret_cast<const std::uint16_t*>(img.data()), img.width(),
                                 img.height(), img.stride() * channels, channels, what, path);
        break;
      case OutFormat::Pgm:
      case OutFormat::Ppm:
      case OutFormat::Pnm:
        if (f == OutFormat::Pgm && !gray) reject(".pgm holds gray images; use .ppm for RGB");
        if (f == OutFormat::Ppm && gray) reject(".ppm holds RGB images; use .pgm for gray");
        bytes =
            encodePnm(img.data(), img.width(), img.height(), strideBytes, channels, is8 ? 1 : 2);
        break;
    }
  }
  writeBytes(path, bytes);
}

}  // namespace detail

/// @name Reading
/// Format recognised from the content (PNG, JPEG, BMP, GIF, PGM P5, PPM P6). Throws IoError
/// (cannot open/read) or FormatError (empty, truncated, corrupt, unsupported), naming the file.
/// @{

/// 8-bit gray image; colour converted with BT.601 weights, >8-bit files scaled to 0..255.
inline Image<std::uint8_t> readGray8(const std::string& path) {
  return detail::readAs<std::uint8_t>(path, "readGray8");
}
/// 16-bit gray image; 16-bit PNG/PGM as stored, 8-bit files widened (values kept 0..255).
inline Image<std::uint16_t> readGray16(const std::string& path) {
  return detail::readAs<std::uint16_t>(path, "readGray16");
}
/// 8-bit RGB image; gray replicated into the three channels, >8-bit files scaled to 0..255.
inline Image<Rgb8> readRgb8(const std::string& path) {
  return detail::readAs<Rgb8>(path, "readRgb8");
}
/// 16-bit RGB image; 8-bit files widened (values kept 0..255).
inline Image<Rgb16> readRgb16(const std::string& path) {
  return detail::readAs<Rgb16>(path, "readRgb16");
}

/// Grayscale PFM ('Pf'), either byte order, top row first. A colour PFM ('PF') raises
/// FormatError (use readPfmRgb).
inline Image<float> readPfm(const std::string& path) {
  const auto file = detail::readWholeFile(path, "readPfm");
  if (file->empty()) detail::formatError("readPfm", path, "empty file");
  return detail::decodePfm<float>(file->data(), file->size(), "readPfm", path);
}
/// Colour PFM ('PF'); a grayscale one ('Pf') is read into three equal channels.
inline Image<Rgb<float>> readPfmRgb(const std::string& path) {
  const auto file = detail::readWholeFile(path, "readPfmRgb");
  if (file->empty()) detail::formatError("readPfmRgb", path, "empty file");
  return detail::decodePfm<Rgb<float>>(file->data(), file->size(), "readPfmRgb", path);
}

/// Format, size, channels and bit depth from the file's header. PNG and JPEG files are also
/// checked for completeness (FormatError when truncated or corrupt).
inline ImageInfo probe(const std::string& path) {
  const char* what = "probe";
  const auto file = detail::readWholeFile(path, what);
  const std::uint8_t* d = file->data();
  const std::size_t n = file->size();
  if (n == 0) detail::formatError(what, path, "empty file");
  ImageInfo info;
  const detail::Container c = detail::sniff(d, n);
  switch (c) {
    case detail::Container::Unknown:
      detail::unknownFormat(what, path, d, n);
    case detail::Container::Png: {
      const detail::PngHeader h = detail::checkPng(d, n, what, path);
      return {"png", h.width, h.height, h.channels(), h.bitDepth};
    }
    case detail::Container::Pnm: {
      const detail::PnmHeader h = detail::parsePnmHeader(d, n, what, path);
      return {h.channels == 1 ? "pgm" : "ppm", h.width, h.height, h.channels,
              h.maxval > 255 ? 16 : 8};
    }
    case detail::Container::Pfm: {
      const detail::PfmHeader h = detail::parsePfmHeader(d, n, what, path);
      return {"pfm", h.width, h.height, h.channels, 32};
    }
    case detail::Container::Jpeg:
      detail::checkJpeg(d, n, what, path);
      break;
    case detail::Container::Bmp:
      detail::checkBmp(d, n, what, path);
      break;
    case detail::Container::Gif:
      break;
  }
  int w = 0, h = 0, comp = 0;
  if (n > static_cast<std::size_t>(INT_MAX) ||
      !stbi_info_from_memory(d, static_cast<int>(n), &w, &h, &comp))
    detail::formatError(what, path,
                        f6d::detail::concat("corrupt ", detail::containerName(c), " header"));
  info.format = c == detail::Container::Jpeg ? "jpeg" : c == detail::Container::Bmp ? "bmp" : "gif";
  info.width = w;
  info.height = h;
  info.channels = comp;
  info.bitDepth = 8;
  return info;
}
/// @}

/// @name Writing
/// Format from the extension (.png, .jpg/.jpeg, .pgm, .ppm, .pnm, .pfm; see the file comment
/// for which pixel types each takes). Atomic: the file appears complete or not at all. Throws
/// InvalidArgument (unknown extension, unsupported pixel type, empty image) or IoError.
/// @{
inline void writeImage(const std::string& path, ImageView<const std::uint8_t> img) {
  detail::writeAny(path, img, 95, false);
}
inline void writeImage(const std::string& path, ImageView<const std::uint16_t> img) {
  detail::writeAny(path, img, 95, false);
}
inline void writeImage(const std::string& path, ImageView<const Rgb8> img) {
  detail::writeAny(path, img, 95, false);
}
inline void writeImage(const std::string& path, ImageView<const Rgb16> img) {
  detail::writeAny(path, img, 95, false);
}
inline void writeImage(const std::string& path, ImageView<const float> img) {
  detail::writeAny(path, img, 95, false);
}
inline void writeImage(const std::string& path, ImageView<const Rgb<float>> img) {
  detail::writeAny(path, img, 95, false);
}
/// JPEG with the given quality in [1, 100] (InvalidArgument for other extensions).
inline void writeImage(const std::string& path, ImageView<const std::uint8_t> img, int quality) {
  detail::writeAny(path, img, quality, true);
}
inline void writeImage(const std::string& path, ImageView<const Rgb8> img, int quality) {
  detail::writeAny(path, img, quality, true);
}

/// PFM ('Pf') whatever the file name's extension.
inline void writePfm(const std::string& path, ImageView<const float> img) {
  require(!img.empty(), "writePfm: '", path, "': the image is empty");
  detail::writeBytes(path,
                     detail::encodePfm(img.data(), img.width(), img.height(), img.stride(), 1));
}
/// Colour PFM ('PF') whatever the file name's extension.
inline void writePfm(const std::string& path, ImageView<const Rgb<float>> img) {
  require(!img.empty(), "writePfm: '", path, "': the image is empty");
  detail::writeBytes(path, detail::encodePfm(reinterpret_cast<const float*>(img.data()),
                                             img.width(), img.height(), img.stride() * 3, 3));
}
/// @}

}  // namespace f6d::io
