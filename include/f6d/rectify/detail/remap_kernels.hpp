#pragma once
/// @file
/// @brief Kernels of f6d::remap (rectify/remap.hpp): the scalar reference and the SSE2, AVX2
/// and AVX-512 paths, each bit-exact with the reference.
///
/// Table entry of one output pixel (see RemapTable):
/// - `xy`   (uint32): x0 | y0 << 16, the top-left source pixel of the 2x2 footprint, with
///   x0 <= width - 2, y0 <= height - 2 (both < 32768); `kInvalidEntry` (x0 = 0, y0 = 0xffff)
///   marks a pixel without a source.
/// - `frac` (uint16): fx | fy << 8, the fractional position inside the footprint in units of
///   1/128 pixel, fx, fy in [0, 128] (128 only on the last column / row of the source).
///
/// Every kernel computes exactly
///
///     out = ((128 - fy) ((128 - fx) p00 + fx p01) + fy ((128 - fx) p10 + fx p11) + 2^13) >> 14,
///
/// i.e. the bilinear interpolation at the quantised position, rounded to nearest (halves up),
/// and `fill` for invalid entries.
///
/// The invalid entries: the scalar reference tests y0 == 0xffff; the SSE2 path blends `fill` in
/// where the row of RemapTable::validMask() (`valid`, 0 or 255 per pixel) is 0; the AVX2 and
/// AVX-512 paths mask their gathers (offset < 0) and take `fill` as the gathered value.
///
/// Instruction sets (f6d/core/simd.hpp): the SSE2 path is the x86-64 baseline; the AVX2 and
/// AVX-512 paths are compiled into every GCC / Clang x86-64 build inside target regions
/// (F6D_TARGET_AVX2_BEGIN / F6D_TARGET_AVX512_BEGIN), whatever -march says, and chosen at run
/// time. Each path has a row kernel (rowAvx2, ...) and a block kernel (rowsAvx2, ...) that loops
/// over output rows inside the same region, so the row kernel is inlined into it with its
/// target and remap() dispatches once per block of rows (rowsKernel()). The vector paths need the
/// source stride (elements) in [2, 32767] (offsets are formed with a 16-bit multiply-add); remap()
/// falls back to the scalar kernel otherwise.
///
/// Memory access: the vector paths read 4 bytes at (x0, y0) and 4 bytes ending at
/// (x0 + 1, y0 + 1), so they never touch memory outside the source view's rows
/// [y0, y0 + 1] (x0 - 2 >= -2 is still inside the previous row, which exists because y0 + 1 >= 1).
///
/// Threading: pure functions on disjoint output rows.

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <cstring>

#include "f6d/core/simd.hpp"

namespace f6d::detail::remap {

inline constexpr int kFracBits = 7;
inline constexpr int kOne = 1 << kFracBits;   ///< 128 sub-pixel steps per pixel
inline constexpr int kShift = 2 * kFracBits;  ///< weights sum to 2^14
inline constexpr int kRound = 1 << (kShift - 1);
inline constexpr std::uint32_t kInvalidEntry = 0xffff0000u;
inline constexpr std::ptrdiff_t kMaxSimdStride = 32767;

/// The operands of one remap call: table rows, source and output (strides in elements).
struct Rows {
  const std::uint32_t* xy = nullptr;
  const std::uint16_t* frac = nullptr;
  const std::uint8_t* valid = nullptr;
  const std::uint8_t* src = nullptr;
  std::uint8_t* dst = nullptr;
  std::ptrdiff_t xy_stride = 0, frac_stride = 0, valid_stride = 0, src_stride = 0, dst_stride = 0;
  int width = 0;
  std::uint8_t fill = 0;
};

/// A block kernel (rowsScalar, rowsSse2, rowsAvx2, rowsAvx512): output rows [y0, y1), each
/// with the row kernel of the same instruction set.
using RowsFn = void (*)(const Rows&, int, int);

/// Scalar reference: n output pixels of one row.
/// `valid` (the row of RemapTable::validMask()) is not read: the scalar path tests the entry.
inline void rowScalar(const std::uint32_t* xy, const std::uint16_t* frac,
                      const std::uint8_t* /*valid*/, const std::uint8_t* src, std::ptrdiff_t stride,
                      std::uint8_t* dst, int n, std::uint8_t fill) {
  for (int i = 0; i < n; ++i) {
    const std::uint32_t c = xy[i];
    const std::uint32_t y0 = c >> 16;
    if (y0 == 0xffffu) {
      dst[i] = fill;
      continue;
    }
    const std::uint32_t x0 = c & 0xffffu;
    const int fx = frac[i] & 0xff;
    const int fy = frac[i] >> 8;
    const std::uint8_t* p = src + static_cast<std::ptrdiff_t>(y0) * stride + x0;
    const int top = (kOne - fx) * p[0] + fx * p[1];
    const int bot = (kOne - fx) * p[stride] + fx * p[stride + 1];
    dst[i] = static_cast<std::uint8_t>(((kOne - fy) * top + fy * bot + kRound) >> kShift);
  }
}

inline void rowsScalar(const Rows& r, int y0, int y1) {
  for (int y = y0; y < y1; ++y)
    rowScalar(r.xy + y * r.xy_stride, r.frac + y * r.frac_stride, r.valid + y * r.valid_stride,
              r.src, r.src_stride, r.dst + y * r.dst_stride, r.width, r.fill);
}

#if F6D_HAVE_SSE2

/// Unaligned 16-bit load (p[0] | p[1] << 8 on little-endian x86).
inline std::uint16_t load16(const std::uint8_t* p) noexcept {
  std::uint16_t v;
  std::memcpy(&v, p, sizeof v);
  return v;
}

/// SSE2, in segments of up to 128 pixels: (1) source offsets x0 + y0 stride with pmaddwd
/// (invalid entries give a negative offset, clamped to 0 so that the next step reads a safe
/// address), (2) a scalar gather of the byte pairs (p00, p01) and (p10, p11) into stack buffers,
/// (3) the interpolation on 8 pixels per step in 16/32-bit lanes and a blend with `fill` where
/// validMask() is 0.
inline void rowSse2(const std::uint32_t* xy, const std::uint16_t* frac, const std::uint8_t* valid,
                    const std::uint8_t* src, std::ptrdiff_t stride, std::uint8_t* dst, int n,
                    std::uint8_t fill) {
  constexpr int kSeg = 128;
  alignas(16) std::int32_t off[kSeg];
  alignas(16) std::uint16_t r0[kSeg];
  alignas(16) std::uint16_t r1[kSeg];
  const __m128i mul =
      _mm_set1_epi32(static_cast<int>((static_cast<std::uint32_t>(stride) << 16) | 1u));
  const __m128i lo8 = _mm_set1_epi16(0x00ff);
  const __m128i one = _mm_set1_epi16(kOne);
  const __m128i round = _mm_set1_epi32(kRound);
  const __m128i fillv = _mm_set1_epi8(static_cast<char>(fill));
  const std::uint8_t* src1 = src + stride;
  int i = 0;
  while (n - i >= 8) {
    const int m = std::min(kSeg, (n - i) & ~7);
    for (int k = 0; k < m; k += 4) {
      __m128i o =
          _mm_madd_epi16(_mm_loadu_si128(reinterpret_cast<const __m128i*>(xy + i + k)), mul);
      o = _mm_andnot_si128(_mm_srai_epi32(o, 31), o);
      _mm_store_si128(reinterpret_cast<__m128i*>(off + k), o);
    }
    for (int k = 0; k < m; ++k) {
      const std::int32_t o = off[k];
      r0[k] = load16(src + o);
      r1[k] = load16(src1 + o);
    }
    for (int k = 0; k < m; k += 8) {
      const __m128i a = _mm_load_si128(reinterpret_cast<const __m128i*>(r0 + k));
      const __m128i b = _mm_load_si128(reinterpret_cast<const __m128i*>(r1 + k));
      const __m128i f = _mm_loadu_si128(reinterpret_cast<const __m128i*>(frac + i + k));
      const __m128i p00 = _mm_and_si128(a, lo8), p01 = _mm_srli_epi16(a, 8);
      const __m128i p10 = _mm_and_si128(b, lo8), p11 = _mm_srli_epi16(b, 8);
      const __m128i fx = _mm_and_si128(f, lo8), fy = _mm_srli_epi16(f, 8);
      // top, bot = 128 * (horizontal interpolation) in [0, 32640]: exact in 16 bits.
      const __m128i top = _mm_add_epi16(_mm_slli_epi16(p00, kFracBits),
                                        _mm_mullo_epi16(_mm_sub_epi16(p01, p00), fx));
      const __m128i bot = _mm_add_epi16(_mm_slli_epi16(p10, kFracBits),
                                        _mm_mullo_epi16(_mm_sub_epi16(p11, p10), fx));
      const __m128i wy0 = _mm_sub_epi16(one, fy);
      const __m128i s_lo =
          _mm_madd_epi16(_mm_unpacklo_epi16(top, bot), _mm_unpacklo_epi16(wy0, fy));
      const __m128i s_hi =
          _mm_madd_epi16(_mm_unpackhi_epi16(top, bot), _mm_unpackhi_epi16(wy0, fy));
      const __m128i w = _mm_packs_epi32(_mm_srai_epi32(_mm_add_epi32(s_lo, round), kShift),
                                        _mm_srai_epi32(_mm_add_epi32(s_hi, round), kShift));
      const __m128i r = _mm_packus_epi16(w, w);
      const __m128i mk = _mm_loadl_epi64(reinterpret_cast<const __m128i*>(valid + i + k));
      _mm_storel_epi64(reinterpret_cast<__m128i*>(dst + i + k),
                       _mm_or_si128(_mm_and_si128(mk, r), _mm_andnot_si128(mk, fillv)));
    }
    i += m;
  }
  rowScalar(xy + i, frac + i, valid + i, src, stride, dst + i, n - i, fill);
}

inline void rowsSse2(const Rows& r, int y0, int y1) {
  for (int y = y0; y < y1; ++y)
    rowSse2(r.xy + y * r.xy_stride, r.frac + y * r.frac_stride, r.valid + y * r.valid_stride, r.src,
            r.src_stride, r.dst + y * r.dst_stride, r.width, r.fill);
}
#endif  // F6D_HAVE_SSE2

#if F6D_HAVE_AVX2
F6D_TARGET_AVX2_BEGIN

/// AVX2: two masked 32-bit gathers per 8 pixels (row y0 at x0, row y0 + 1 ending at x0 + 1),
/// one word blend gives (p00, p01, p10, p11) per lane; pixels biased to signed bytes so that
/// pmaddubsw can take the weights (up to 128) as its unsigned operand; pmaddwd for the
/// vertical step. 32 pixels per iteration, then 8, then the scalar reference for the rest.
inline void rowAvx2(const std::uint32_t* xy, const std::uint16_t* frac, const std::uint8_t* valid,
                    const std::uint8_t* src, std::ptrdiff_t stride, std::uint8_t* dst, int n,
                    std::uint8_t fill) {
  const __m256i mul =
      _mm256_set1_epi32(static_cast<int>((static_cast<std::uint32_t>(stride) << 16) | 1u));
  const __m256i fillv = _mm256_set1_epi8(static_cast<char>(fill));
  const __m256i flip = _mm256_set1_epi8(static_cast<char>(0x80));
  const __m256i kx = _mm256_set1_epi32(0x00800080);  // bytes (128, 0, 128, 0)
  const __m256i ky = _mm256_set1_epi32(0x00000080);  // words (128, 0)
  const __m256i shx = _mm256_setr_epi8(0, 0, 0, 0, 4, 4, 4, 4, 8, 8, 8, 8, 12, 12, 12, 12,  //
                                       0, 0, 0, 0, 4, 4, 4, 4, 8, 8, 8, 8, 12, 12, 12, 12);
  const __m256i shy = _mm256_setr_epi8(1, -1, 1, -1, 5, -1, 5, -1, 9, -1, 9, -1, 13, -1, 13, -1,  //
                                       1, -1, 1, -1, 5, -1, 5, -1, 9, -1, 9, -1, 13, -1, 13, -1);
  const __m256i bias = _mm256_set1_epi32(128 * (1 << kShift) + kRound);
  const __m256i minus1 = _mm256_set1_epi32(-1);
  const int* base0 = reinterpret_cast<const int*>(src);
  const int* base1 = reinterpret_cast<const int*>(src + stride - 2);
  const auto eight = [&](int i) {
    const __m256i c = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(xy + i));
    const __m256i off = _mm256_madd_epi16(c, mul);  // x0 + y0 * stride; < 0 when invalid
    const __m256i ok = _mm256_cmpgt_epi32(off, minus1);
    const __m256i g0 = _mm256_mask_i32gather_epi32(fillv, base0, off, ok, 1);
    const __m256i g1 = _mm256_mask_i32gather_epi32(fillv, base1, off, ok, 1);
    const __m256i pix = _mm256_xor_si256(_mm256_blend_epi16(g0, g1, 0xaa), flip);
    const __m256i f =
        _mm256_cvtepu16_epi32(_mm_loadu_si128(reinterpret_cast<const __m128i*>(frac + i)));
    // abs() turns (128 - fx, -fx) into (128 - fx, fx); 128 - 0 wraps to 0x80 and stays 0x80.
    const __m256i wx = _mm256_abs_epi8(_mm256_sub_epi8(kx, _mm256_shuffle_epi8(f, shx)));
    const __m256i wy = _mm256_abs_epi16(_mm256_sub_epi16(ky, _mm256_shuffle_epi8(f, shy)));
    const __m256i h = _mm256_maddubs_epi16(wx, pix);  // 128 * (row - 128), no saturation
    const __m256i s = _mm256_madd_epi16(h, wy);
    return _mm256_srai_epi32(_mm256_add_epi32(s, bias), kShift);
  };
  const __m256i order = _mm256_setr_epi32(0, 4, 1, 5, 2, 6, 3, 7);
  int i = 0;
  for (; i + 32 <= n; i += 32) {
    const __m256i a = eight(i), b = eight(i + 8), c = eight(i + 16), d = eight(i + 24);
    const __m256i w = _mm256_packus_epi16(_mm256_packs_epi32(a, b), _mm256_packs_epi32(c, d));
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(dst + i), _mm256_permutevar8x32_epi32(w, order));
  }
  for (; i + 8 <= n; i += 8) {
    const __m256i a = eight(i);
    const __m256i w = _mm256_packus_epi16(_mm256_packs_epi32(a, a), a);
    const __m128i v = _mm_unpacklo_epi32(_mm256_castsi256_si128(w), _mm256_extracti128_si256(w, 1));
    _mm_storel_epi64(reinterpret_cast<__m128i*>(dst + i), v);
  }
  rowScalar(xy + i, frac + i, valid + i, src, stride, dst + i, n - i, fill);
}

inline void rowsAvx2(const Rows& r, int y0, int y1) {
  for (int y = y0; y < y1; ++y)
    rowAvx2(r.xy + y * r.xy_stride, r.frac + y * r.frac_stride, r.valid + y * r.valid_stride, r.src,
            r.src_stride, r.dst + y * r.dst_stride, r.width, r.fill);
}
F6D_TARGET_END
#endif  // F6D_HAVE_AVX2

#if F6D_HAVE_AVX512
F6D_TARGET_AVX512_BEGIN

/// AVX-512BW: the AVX2 scheme on 16 pixels per vector with mask-register gathers; the tail is
/// done with masked loads and stores.
inline void rowAvx512(const std::uint32_t* xy, const std::uint16_t* frac,
                      const std::uint8_t* /*valid*/, const std::uint8_t* src, std::ptrdiff_t stride,
                      std::uint8_t* dst, int n, std::uint8_t fill) {
  const __m512i mul =
      _mm512_set1_epi32(static_cast<int>((static_cast<std::uint32_t>(stride) << 16) | 1u));
  const __m512i fillv = _mm512_set1_epi8(static_cast<char>(fill));
  const __m512i flip = _mm512_set1_epi8(static_cast<char>(0x80));
  const __m512i kx = _mm512_set1_epi32(0x00800080);
  const __m512i ky = _mm512_set1_epi32(0x00000080);
  // The byte shuffles of the AVX2 path in every 128-bit lane. (GCC 12 warns about the
  // "undefined" vectors inside several unmasked AVX-512 intrinsics -- broadcast, cvt, srai --
  // so this path uses set4 and the zero-masking forms with a full mask instead.)
  const __m512i shx = _mm512_set4_epi32(0x0c0c0c0c, 0x08080808, 0x04040404, 0x00000000);
  const __m512i shy =
      _mm512_set4_epi32(static_cast<int>(0xff0dff0du), static_cast<int>(0xff09ff09u),
                        static_cast<int>(0xff05ff05u), static_cast<int>(0xff01ff01u));
  const __m512i bias = _mm512_set1_epi32(128 * (1 << kShift) + kRound);
  const __m512i zero = _mm512_setzero_si512();
  const std::uint8_t* base1 = src + stride - 2;
  const auto sixteen = [&](int i, __mmask16 lanes) {
    const __m512i c = _mm512_maskz_loadu_epi32(lanes, xy + i);
    const __m512i off = _mm512_madd_epi16(c, mul);
    const __mmask16 ok = _mm512_mask_cmpge_epi32_mask(lanes, off, zero);
    const __m512i g0 = _mm512_mask_i32gather_epi32(fillv, ok, off, src, 1);
    const __m512i g1 = _mm512_mask_i32gather_epi32(fillv, ok, off, base1, 1);
    const __m512i pix = _mm512_xor_si512(_mm512_mask_blend_epi16(0xaaaaaaaau, g0, g1), flip);
    const __m512i f =
        _mm512_maskz_cvtepu16_epi32(0xffff, _mm256_maskz_loadu_epi16(lanes, frac + i));
    const __m512i wx = _mm512_abs_epi8(_mm512_sub_epi8(kx, _mm512_shuffle_epi8(f, shx)));
    const __m512i wy = _mm512_abs_epi16(_mm512_sub_epi16(ky, _mm512_shuffle_epi8(f, shy)));
    const __m512i h = _mm512_maddubs_epi16(wx, pix);
    const __m512i s = _mm512_madd_epi16(h, wy);
    return _mm512_maskz_srai_epi32(0xffff, _mm512_add_epi32(s, bias), kShift);
  };
  int i = 0;
  for (; i + 16 <= n; i += 16) {
    _mm_storeu_si128(reinterpret_cast<__m128i*>(dst + i),
                     _mm512_maskz_cvtepi32_epi8(0xffff, sixteen(i, 0xffff)));
  }
  if (i < n) {
    const __mmask16 lanes = static_cast<__mmask16>((1u << (n - i)) - 1u);
    _mm512_mask_cvtepi32_storeu_epi8(dst + i, lanes, sixteen(i, lanes));
  }
}

inline void rowsAvx512(const Rows& r, int y0, int y1) {
  for (int y = y0; y < y1; ++y)
    rowAvx512(r.xy + y * r.xy_stride, r.frac + y * r.frac_stride, r.valid + y * r.valid_stride,
              r.src, r.src_stride, r.dst + y * r.dst_stride, r.width, r.fill);
}
F6D_TARGET_END
#endif  // F6D_HAVE_AVX512

/// The block kernel of `isa` (Scalar where `isa` is not compiled in; the caller checks).
inline RowsFn rowsKernel(Isa isa) noexcept {
  switch (isa) {
#if F6D_HAVE_AVX512
    case Isa::Avx512:
      return &rowsAvx512;
#endif
#if F6D_HAVE_AVX2
    case Isa::Avx2:
      return &rowsAvx2;
#endif
#if F6D_HAVE_SSE2
    case Isa::Sse2:
      return &rowsSse2;
#endif
    default:
      return &rowsScalar;
  }
}

}  // namespace f6d::detail::remap
