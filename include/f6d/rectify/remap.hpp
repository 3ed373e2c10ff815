#pragma once
/// @file
/// @brief Table-driven bilinear remapping of 8-bit images: RemapTable (fixed-point source
/// coordinates, built once) and remap() (vectorised, per frame).
///
/// Table. For every output pixel the table holds the top-left source pixel (x0, y0) of the
/// bilinear footprint (16 bits each, packed in one uint32) and the fractional position
/// (fx, fy) in units of 1/128 pixel (8 bits each, packed in one uint16): 6 bytes per pixel,
/// the same as OpenCV's CV_16SC2 + CV_16UC1 maps, which use 1/32 pixel. A source coordinate s
/// is quantised to S = round(128 s) (halves up), so the stored position is within 1/256 pixel of
/// the exact one. An output pixel is valid when its whole 2x2 footprint lies inside the source
/// image, i.e. 0 <= S <= 128 (size - 1) on both axes; the last column and row are reached with
/// x0 = width - 2 and fx = 128. Invalid pixels are written with a fill value and are 0 in
/// validMask() (255 where valid).
///
/// Interpolation. out = (sum_ij w_ij p_ij + 2^13) >> 14 with w00 = (128 - fx)(128 - fy),
/// w01 = fx (128 - fy), w10 = (128 - fx) fy, w11 = fx fy: the exact bilinear value at the
/// quantised position rounded to nearest, in integer arithmetic. Against the exact
/// (floating-point) bilinear interpolation at the unquantised position the error is at most
/// 0.5 (rounding) + (|dI/dx| + |dI/dy|) / 256 grey levels, where dI/dx, dI/dy are the
/// differences between neighbouring source pixels (<= 255): below 1 grey level wherever the
/// source changes by less than 64 levels per pixel, at most 2.5 at a black-to-white edge.
///
/// Kernels (detail/remap_kernels.hpp): one per f6d::Isa (scalar reference, SSE2, AVX2,
/// AVX-512), all compiled into every GCC / Clang x86-64 build and chosen at run time; all give
/// bit-identical output. A RemapTable carries the instruction set remap() uses with it:
/// f6d::bestIsa() (the widest the CPU has, or F6D_ISA) unless set with setIsa() or a
/// constructor argument; remap() also takes an explicit Isa. Sources with a stride above
/// 32767 elements always use the scalar kernel.
///
/// Threading: a RemapTable is immutable after it is built and may be shared. remap() splits
/// the output into blocks of kRowBlock rows over f6d::numThreads() threads (fewer only when
/// the image has less than 64 Ki pixels per thread); the output does not depend on the thread
/// count. remap() does not allocate.

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "f6d/core/error.hpp"
#include "f6d/core/parallel.hpp"
#include "f6d/core/simd.hpp"
#include "f6d/image/image.hpp"
#include "f6d/rectify/detail/remap_kernels.hpp"

namespace f6d {

/// @brief Fixed-point bilinear lookup table from an output image to a source image.
///
/// Built once (per rig, for rectification) with set()/setInvalid() or fromMaps(); read by
/// remap(). Layout: coordinates() (x0 | y0 << 16 per pixel), fractions() (fx | fy << 8),
/// validMask() (255 valid, 0 invalid), each an Image of the output size with 64-byte aligned rows.
/// isa() is the instruction set remap() uses with the table unless told otherwise.
class RemapTable {
 public:
  static constexpr int kFracBits = detail::remap::kFracBits;  ///< 7
  static constexpr int kSubpixels = detail::remap::kOne;      ///< 128 steps per pixel
  /// Largest source width and height (coordinates are stored in 15 bits).
  static constexpr int kMaxSourceSide = 32767;

  /// An empty table; isa() is f6d::bestIsa().
  RemapTable() = default;
  /// A table of `size` output pixels into a `source_size` image, every entry invalid, whose
  /// remap() uses `isa` (throws InvalidArgument when it is not usable here).
  RemapTable(Size size, Size source_size, Isa isa = bestIsa())
      : isa_(checkedIsa(isa, "RemapTable")) {
    reset(size, source_size);
  }

  /// The instruction set of remap() with this table (default f6d::bestIsa()).
  Isa isa() const noexcept { return isa_; }
  /// Sets the instruction set of remap() with this table; throws InvalidArgument when this
  /// build or CPU cannot run it. The output is the same for every instruction set.
  void setIsa(Isa isa) { isa_ = checkedIsa(isa, "RemapTable::setIsa"); }

  /// Re-initialises to `size` x `source_size` with every entry invalid; keeps the memory when
  /// the size is unchanged. With mark_invalid = false the entries are left uninitialised and
  /// the caller must set() or setInvalid() every one (saves a pass when a builder writes them
  /// all, in parallel). Throws InvalidArgument for an empty output, a source smaller than 2x2
  /// (the bilinear footprint) or larger than kMaxSourceSide.
  void reset(Size size, Size source_size, bool mark_invalid = true) {
    require(size.width > 0 && size.height > 0, "RemapTable: output size must be positive, got ",
            size.width, "x", size.height);
    require(source_size.width >= 2 && source_size.height >= 2 &&
                source_size.width <= kMaxSourceSide && source_size.height <= kMaxSourceSide,
            "RemapTable: source size must be between 2x2 and ", kMaxSourceSide, "x", kMaxSourceSide,
            ", got ", source_size.width, "x", source_size.height);
    xy_.resize(size);
    frac_.resize(size);
    valid_.resize(size);
    src_ = source_size;
    if (!mark_invalid) return;
    xy_.fill(detail::remap::kInvalidEntry);
    frac_.fill(0);
    valid_.fill(0);
  }

  /// @brief Sets output pixel (x, y) to sample the source at (sx, sy) (pixel centres at
  /// integers). Marks it invalid instead, and returns false, when the coordinates are not
  /// finite or the 2x2 footprint leaves the source. Precondition: (x, y) inside size().
  bool set(int x, int y, double sx, double sy) noexcept {
    const double qx = std::floor(sx * kSubpixels + 0.5);
    const double qy = std::floor(sy * kSubpixels + 0.5);
    const double max_x = double(src_.width - 1) * kSubpixels;
    const double max_y = double(src_.height - 1) * kSubpixels;
    if (!(qx >= 0.0 && qx <= max_x && qy >= 0.0 && qy <= max_y)) {
      setInvalid(x, y);
      return false;
    }
    const int ix = static_cast<int>(qx), iy = static_cast<int>(qy);
    const int x0 = std::min(ix >> kFracBits, src_.width - 2);
    const int y0 = std::min(iy >> kFracBits, src_.height - 2);
    xy_(x, y) = static_cast<std::uint32_t>(x0) | (static_cast<std::uint32_t>(y0) << 16);
    frac_(x, y) =
        static_cast<std::uint16_t>((ix - x0 * kSubpixels) | ((iy - y0 * kSubpixels) << 8));
    valid_(x, y) = 255;
    return true;
  }
  /// Marks output pixel (x, y) invalid (remap writes the fill value there).
  void setInvalid(int x, int y) noexcept {
    xy_(x, y) = detail::remap::kInvalidEntry;
    frac_(x, y) = 0;
    valid_(x, y) = 0;
  }

  /// @brief A table from floating-point maps of source coordinates (as cv::remap takes them):
  /// output pixel (x, y) samples the source at (map_x(x, y), map_y(x, y)); NaN or out-of-range
  /// entries are invalid. Throws InvalidArgument when the maps differ in size or are empty.
  template <typename T>
  static RemapTable fromMaps(ImageView<const T> map_x, ImageView<const T> map_y, Size source_size) {
    requireSameSize(map_x, map_y, "RemapTable::fromMaps (map_x vs map_y)");
    requireNonEmpty(map_x, "RemapTable::fromMaps (map_x)");
    RemapTable t(map_x.size(), source_size);
    for (int y = 0; y < map_x.height(); ++y)
      for (int x = 0; x < map_x.width(); ++x) t.set(x, y, double(map_x(x, y)), double(map_y(x, y)));
    return t;
  }

  Size size() const noexcept { return xy_.size(); }
  Size sourceSize() const noexcept { return src_; }
  bool empty() const noexcept { return xy_.empty(); }
  bool valid(int x, int y) const noexcept { return valid_(x, y) != 0; }
  /// Number of valid output pixels.
  std::size_t validCount() const noexcept {
    std::size_t n = 0;
    for (int y = 0; y < valid_.height(); ++y)
      for (int x = 0; x < valid_.width(); ++x) n += valid_(x, y) != 0;
    return n;
  }
  /// The quantised source position of output pixel (x, y): x0 + fx / 128, y0 + fy / 128.
  /// Returns false (and leaves sx, sy untouched) for an invalid pixel.
  bool sourcePoint(int x, int y, double& sx, double& sy) const noexcept {
    if (!valid(x, y)) return false;
    const std::uint32_t c = xy_(x, y);
    const std::uint16_t f = frac_(x, y);
    sx = double(c & 0xffffu) + double(f & 0xff) / kSubpixels;
    sy = double(c >> 16) + double(f >> 8) / kSubpixels;
    return true;
  }

  ImageView<const std::uint32_t> coordinates() const noexcept { return xy_.view(); }
  ImageView<const std::uint16_t> fractions() const noexcept { return frac_.view(); }
  /// 255 where the output pixel has a source, 0 where remap() writes the fill value.
  ImageView<const std::uint8_t> validMask() const noexcept { return valid_.view(); }
  /// Memory held by the table (bytes).
  std::size_t bytes() const noexcept {
    return std::size_t(xy_.stride()) * std::size_t(xy_.height()) * 4 +
           std::size_t(frac_.stride()) * std::size_t(frac_.height()) * 2 +
           std::size_t(valid_.stride()) * std::size_t(valid_.height());
  }

 private:
  Image<std::uint32_t> xy_;
  Image<std::uint16_t> frac_;
  Image<std::uint8_t> valid_;
  Size src_;
  Isa isa_ = bestIsa();
};

namespace detail::remap {

/// True when the memory spans of two 8-bit views intersect.
inline bool overlaps(ImageView<const std::uint8_t> a, ImageView<const std::uint8_t> b) noexcept {
  if (a.empty() || b.empty()) return false;
  const auto begin = [](const ImageView<const std::uint8_t>& v) {
    return reinterpret_cast<std::uintptr_t>(v.data());
  };
  const auto end = [](const ImageView<const std::uint8_t>& v) {
    return reinterpret_cast<std::uintptr_t>(v.data() + (v.height() - 1) * v.stride() + v.width());
  };
  return begin(a) < end(b) && begin(b) < end(a);
}

/// Rows per work item of the parallel remap.
inline constexpr int kRowBlock = 8;
/// Output pixels per thread below which remap() uses fewer threads (waking a thread costs
/// more than remapping fewer pixels).
inline constexpr long long kMinPixelsPerThread = 65536;

/// @brief Calls fn(y0, y1) on the row ranges [8 b, min(8 b + 8, rows)) for every block b,
/// on up to numThreads() threads (fewer only for images of less than kMinPixelsPerThread
/// pixels per thread), blocks handed out by f6d::parallelForChunks (the persistent pool; the
/// caller claims blocks too, so a call waits only for blocks in progress). The block
/// boundaries depend on `rows` only, so the output does not depend on the thread count or the
/// schedule.
template <typename Fn>
void forRowBlocks(int rows, int width, Fn&& fn) {
  const int blocks = (rows + kRowBlock - 1) / kRowBlock;
  const long long pixels = static_cast<long long>(rows) * width;
  const int threads = static_cast<int>(
      std::max(1LL, std::min<long long>({numThreads(), blocks, pixels / kMinPixelsPerThread})));
  parallelForChunks(
      0, blocks, blocks,
      [&](int b0, int b1) { fn(b0 * kRowBlock, std::min(rows, b1 * kRowBlock)); }, threads);
}

/// One checked remap call: the block kernel and its operands; rows(y0, y1) computes output
/// rows [y0, y1).
struct Job {
  RowsFn fn = nullptr;
  Rows r;
  Isa isa = Isa::Scalar;  ///< the kernel's instruction set

  void rows(int y0, int y1) const {
    if (y0 < y1) fn(r, y0, y1);
  }
};

/// Validates the arguments of remap() (see there) and selects the kernel of `isa` (checked).
inline Job prepare(const RemapTable& table, ImageView<const std::uint8_t> src,
                   ImageView<std::uint8_t> dst, std::uint8_t fill, Isa isa) {
  require(!table.empty(), "remap: the table is empty");
  require(src.size() == table.sourceSize(), "remap: source image is ", src.width(), "x",
          src.height(), " but the table was built for a ", table.sourceSize().width, "x",
          table.sourceSize().height, " source");
  require(dst.size() == table.size(), "remap: output image is ", dst.width(), "x", dst.height(),
          " but the table has ", table.size().width, "x", table.size().height, " pixels");
  checkedIsa(isa, "remap");
  require(!overlaps(src, dst), "remap: the output overlaps the source");
  if (src.stride() > kMaxSimdStride) isa = Isa::Scalar;
  Job j;
  j.isa = isa;
  j.fn = rowsKernel(isa);
  j.r.xy = table.coordinates().data();
  j.r.xy_stride = table.coordinates().stride();
  j.r.frac = table.fractions().data();
  j.r.frac_stride = table.fractions().stride();
  j.r.valid = table.validMask().data();
  j.r.valid_stride = table.validMask().stride();
  j.r.src = src.data();
  j.r.src_stride = src.stride();
  j.r.dst = dst.data();
  j.r.dst_stride = dst.stride();
  j.r.width = dst.width();
  j.r.fill = fill;
  return j;
}

}  // namespace detail::remap

/// @brief dst(x, y) = bilinear sample of src at the table's position for (x, y), or `fill`
/// where the table is invalid (see the file comment for the arithmetic).
/// @param table  built for src's size and dst's size
/// @param src    8-bit source image of size table.sourceSize() (any stride)
/// @param dst    8-bit output of size table.size(); must not overlap src
/// @param fill   value of invalid pixels
/// @param isa    instruction set of the kernel; throws InvalidArgument when it is not usable
///               here (isaUsable)
/// Throws InvalidArgument (naming the sizes) when the sizes do not match the table.
inline void remap(const RemapTable& table, ImageView<const std::uint8_t> src,
                  ImageView<std::uint8_t> dst, std::uint8_t fill, Isa isa) {
  const detail::remap::Job job = detail::remap::prepare(table, src, dst, fill, isa);
  detail::remap::forRowBlocks(dst.height(), dst.width(), [&](int y0, int y1) { job.rows(y0, y1); });
}

/// remap() with the table's instruction set (RemapTable::isa()).
inline void remap(const RemapTable& table, ImageView<const std::uint8_t> src,
                  ImageView<std::uint8_t> dst, std::uint8_t fill = 0) {
  remap(table, src, dst, fill, table.isa());
}

}  // namespace f6d
