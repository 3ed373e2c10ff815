// No include guard: included once for every file of kernels that is compiled per instruction
// set.
/// @file
/// @brief Includes the file named by F6D_SIMD_ISA_FILE (a quoted header name) once per
/// instruction set compiled into this build, inside that instruction set's target region
/// (f6d/core/simd.hpp), with F6D_SIMD_ISA naming it (`::f6d::Isa::Sse2`, ...) and
/// F6D_SIMD_ISA_LEVEL its number (0 Scalar, 1 Sse2, 2 Avx2, 3 Avx512). With
/// F6D_SIMD_ISA_SCALAR defined it includes the file for Isa::Scalar too. Undefines both
/// macros of the caller afterwards.
///
/// Usage:
///   #define F6D_SIMD_ISA_FILE "f6d/stereo/detail/sgm_kernels_isa.hpp"
///   #include "f6d/core/detail/simd_each_isa.hpp"
///
/// The included file defines explicit specialisations for F6D_SIMD_ISA of a template
/// declared before, whose functions are then compiled for that target and can inline the
/// helpers of f6d/core/detail/simd_ops.hpp.

#if !defined(F6D_SIMD_ISA_FILE)
#error "f6d/core/detail/simd_each_isa.hpp needs F6D_SIMD_ISA_FILE"
#endif

#if defined(F6D_SIMD_ISA_SCALAR)
#define F6D_SIMD_ISA ::f6d::Isa::Scalar
#define F6D_SIMD_ISA_LEVEL 0
#include F6D_SIMD_ISA_FILE
#undef F6D_SIMD_ISA
#undef F6D_SIMD_ISA_LEVEL
#endif

#if F6D_HAVE_SSE2
#define F6D_SIMD_ISA ::f6d::Isa::Sse2
#define F6D_SIMD_ISA_LEVEL 1
#include F6D_SIMD_ISA_FILE
#undef F6D_SIMD_ISA
#undef F6D_SIMD_ISA_LEVEL
#endif

#if F6D_HAVE_AVX2
F6D_TARGET_AVX2_BEGIN
#define F6D_SIMD_ISA ::f6d::Isa::Avx2
#define F6D_SIMD_ISA_LEVEL 2
#include F6D_SIMD_ISA_FILE
#undef F6D_SIMD_ISA
#undef F6D_SIMD_ISA_LEVEL
F6D_TARGET_END
#endif

#if F6D_HAVE_AVX512
F6D_TARGET_AVX512_BEGIN
#define F6D_SIMD_ISA ::f6d::Isa::Avx512
#define F6D_SIMD_ISA_LEVEL 3
#include F6D_SIMD_ISA_FILE
#undef F6D_SIMD_ISA
#undef F6D_SIMD_ISA_LEVEL
F6D_TARGET_END
#endif

#undef F6D_SIMD_ISA_FILE
#undef F6D_SIMD_ISA_SCALAR
