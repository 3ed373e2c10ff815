#pragma once
/// @file
/// @brief The int32 SIMD lanes of the ZSSD kernels (detail, not public API).
///
/// `ZssdSimd<Isa>` is `f6d::detail::LaneOps<Isa, std::int32_t>` of the shared helper layer
/// (f6d/core/detail/simd_ops.hpp): the same static functions for every instruction set, so
/// the ZSSD kernels are written once: `Scalar` has one lane (plain int32 code that the
/// compiler may auto-vectorise), `Sse2` four, `Avx2` eight, `Avx512` sixteen. All operations
/// are exact integer operations, so every instantiation gives bit-identical results. The
/// functions can only be inlined into code of the same target region, so the kernels that
/// use them are compiled once per instruction set (detail/zssd_kernels.hpp).
///
/// Lane semantics (all ISAs):
/// - `V` holds kLanes int32 values, `M` a per-lane boolean mask.
/// - loadU8(p): kLanes bytes p[0..kLanes) zero-extended to int32.
/// - sqDiff(a, b): (a - b)^2 for |a - b| < 2^15 (the kernels only pass 8-bit values);
///   sqDiffRow<NV>(a, b, out): sqDiff of NV vectors of consecutive bytes.
/// - mullo(a, b): the low 32 bits of a * b (callers guarantee no overflow); sra(a, n):
///   arithmetic shift right by n (the same n for every lane).
/// - select(m, a, b): m ? a : b per lane; inRange(v, lo1, hi1): lo1 < v < hi1;
///   ltMasked(m, a, b): m && a < b; gather(src, m, base, idx): m ? base[idx] : src.
/// - shiftConcat<K>(lo, hi): lanes K .. K + kLanes - 1 of the 2 kLanes lanes (lo, hi).
/// - F holds kLanes floats: cvtf (int32 -> float, round to nearest), fadd/fsub/fmul/fdiv
///   (IEEE, no fused multiply-add), fmin/fmax (a < b ? a : b semantics), fgt/flt (ordered),
///   fselect, ftrunc (float -> int32 towards zero). With the same sequence of operations every
///   ISA gives the same bits as the scalar code.
///
/// Threading: stateless.

#include <cstdint>

#include "f6d/core/detail/simd_ops.hpp"
#include "f6d/core/simd.hpp"

namespace f6d::stereo {
using f6d::Isa;
}  // namespace f6d::stereo

namespace f6d::stereo::detail {

template <Isa I>
using ZssdSimd = f6d::detail::LaneOps<I, std::int32_t>;

}  // namespace f6d::stereo::detail
