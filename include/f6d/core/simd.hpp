#pragma once
/// @file
/// @brief Instruction sets of the SIMD kernels, chosen at run time for the CPU.
///
/// Every kernel family (SGM aggregation, census / MI / ZSSD costs, remap) has one
/// implementation per `Isa`: `Isa::Scalar` is the portable reference, the others use
/// intrinsics and give bit-identical results (tested). With GCC and Clang on x86-64 all of them
/// are compiled into every build, whatever `-march` says: the AVX2 and AVX-512 kernels sit
/// between `F6D_TARGET_AVX2_BEGIN` / `F6D_TARGET_AVX512_BEGIN` and `F6D_TARGET_END`, which give
/// the functions defined there the wider target (GCC `#pragma GCC target`, Clang
/// `#pragma clang attribute`). An object that owns kernels picks one `Isa` when it is built:
/// `bestIsa()` by default, or the one passed to its constructor. So a default build (no
/// `-march`) runs the widest kernels the CPU has; `-march=native` (CMake `F6D_NATIVE`) still
/// helps the code between the kernels. Compilers without target attributes (MSVC) get the
/// kernels their flags allow (`__AVX2__`, `__AVX512BW__`, ...).
///
/// The levels:
/// - `Isa::Sse2`: 128-bit SSE2, the x86-64 baseline;
/// - `Isa::Avx2`: AVX2 with FMA, BMI1/2, POPCNT, LZCNT, F16C (x86-64-v3);
/// - `Isa::Avx512`: AVX-512 F, BW, VL, DQ, CD with VBMI, VPOPCNTDQ and BITALG (Ice Lake, Zen 4
///   and later); CPUs with the older AVX-512 subset (Skylake-X) run the AVX2 kernels.
///
/// `F6D_ISA=scalar|sse2|avx2|avx512` in the environment forces the default choice (an
/// instruction set the CPU lacks is an error, not a crash). Defining `F6D_FORCE_SCALAR` makes
/// `bestIsa()` return `Isa::Scalar`.
/// Threading: the CPU is probed once (thread-safe static); all functions are reentrant.

#include <cstdlib>
#include <string>
#include <string_view>
#include <vector>

#include "f6d/core/error.hpp"

#if defined(__x86_64__) || defined(_M_X64)
#define F6D_X86_64 1
#else
#define F6D_X86_64 0
#endif

// Target attributes: GCC and Clang on x86-64 (not in CUDA / other front ends).
#if F6D_X86_64 && (defined(__GNUC__) || defined(__clang__)) && !defined(F6D_NO_TARGET_ATTRIBUTES)
#define F6D_TARGET_ATTRIBUTES 1
#else
#define F6D_TARGET_ATTRIBUTES 0
#endif

#if F6D_X86_64
#include <immintrin.h>
#endif

/// Kernels of each instruction set compiled into this translation unit.
#define F6D_HAVE_SSE2 F6D_X86_64
#if F6D_TARGET_ATTRIBUTES || defined(__AVX2__)
#define F6D_HAVE_AVX2 F6D_X86_64
#else
#define F6D_HAVE_AVX2 0
#endif
#if F6D_TARGET_ATTRIBUTES ||                                                             \
    (defined(__AVX512F__) && defined(__AVX512BW__) && defined(__AVX512VL__) &&           \
     defined(__AVX512DQ__) && defined(__AVX512VBMI__) && defined(__AVX512VPOPCNTDQ__) && \
     defined(__AVX512BITALG__))
#define F6D_HAVE_AVX512 F6D_X86_64
#else
#define F6D_HAVE_AVX512 0
#endif

// Regions whose functions (including lambdas and member functions of classes defined there)
// are compiled for a wider instruction set. Nothing outside the region is affected. -Wpsabi:
// GCC notes that vector arguments change the ABI; every such function is internal to f6d.
#define F6D_AVX2_FEATURES "avx2,fma,bmi,bmi2,popcnt,lzcnt,f16c"
#define F6D_AVX512_FEATURES                                                              \
  "avx512f,avx512bw,avx512vl,avx512dq,avx512cd,avx512vbmi,avx512vpopcntdq,avx512bitalg," \
  "avx2,fma,bmi,bmi2,popcnt,lzcnt,f16c"
#define F6D_PRAGMA(x) _Pragma(#x)
#if F6D_TARGET_ATTRIBUTES && defined(__clang__)
#define F6D_TARGET_BEGIN_(features) \
  F6D_PRAGMA(clang attribute push(__attribute__((target(features))), apply_to = function))
#define F6D_TARGET_END F6D_PRAGMA(clang attribute pop)
#elif F6D_TARGET_ATTRIBUTES
#define F6D_TARGET_BEGIN_(features) \
  F6D_PRAGMA(GCC push_options)      \
  F6D_PRAGMA(GCC target(features))  \
  F6D_PRAGMA(GCC diagnostic push) F6D_PRAGMA(GCC diagnostic ignored "-Wpsabi")
#define F6D_TARGET_END F6D_PRAGMA(GCC diagnostic pop) F6D_PRAGMA(GCC pop_options)
#else
#define F6D_TARGET_BEGIN_(features)
#define F6D_TARGET_END
#endif
#define F6D_TARGET_AVX2_BEGIN F6D_TARGET_BEGIN_(F6D_AVX2_FEATURES)
#define F6D_TARGET_AVX512_BEGIN F6D_TARGET_BEGIN_(F6D_AVX512_FEATURES)

namespace f6d {

/// Instruction sets of the kernels (see the file comment).
enum class Isa { Scalar, Sse2, Avx2, Avx512 };

/// Every instruction set, narrowest first.
inline constexpr Isa kAllIsas[] = {Isa::Scalar, Isa::Sse2, Isa::Avx2, Isa::Avx512};

/// Name of an instruction set ("scalar", "sse2", "avx2", "avx512").
constexpr const char* isaName(Isa isa) {
  switch (isa) {
    case Isa::Scalar:
      return "scalar";
    case Isa::Sse2:
      return "sse2";
    case Isa::Avx2:
      return "avx2";
    case Isa::Avx512:
      return "avx512";
  }
  return "?";
}

/// True when the kernels for `isa` are compiled into this translation unit.
constexpr bool isaCompiled(Isa isa) {
  switch (isa) {
    case Isa::Scalar:
      return true;
    case Isa::Sse2:
      return F6D_HAVE_SSE2 != 0;
    case Isa::Avx2:
      return F6D_HAVE_AVX2 != 0;
    case Isa::Avx512:
      return F6D_HAVE_AVX512 != 0;
  }
  return false;
}

namespace detail {

struct CpuIsas {
  bool avx2 = false, avx512 = false;
  CpuIsas() {
#if F6D_X86_64 && (defined(__GNUC__) || defined(__clang__))
    __builtin_cpu_init();
    avx2 = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma") &&
           __builtin_cpu_supports("bmi") && __builtin_cpu_supports("bmi2") &&
           __builtin_cpu_supports("popcnt");
    avx512 = avx2 && __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512bw") &&
             __builtin_cpu_supports("avx512vl") && __builtin_cpu_supports("avx512dq") &&
             __builtin_cpu_supports("avx512cd") && __builtin_cpu_supports("avx512vbmi") &&
             __builtin_cpu_supports("avx512vpopcntdq") && __builtin_cpu_supports("avx512bitalg");
#else
    // Without a CPU probe: what the compiler was told the target has.
    avx2 = F6D_HAVE_AVX2 != 0;
    avx512 = F6D_HAVE_AVX512 != 0;
#endif
  }
};

inline const CpuIsas& cpuIsas() {
  static const CpuIsas c;
  return c;
}

}  // namespace detail

/// True when this CPU (and its operating system) can run the kernels of `isa`.
inline bool cpuSupportsIsa(Isa isa) {
  switch (isa) {
    case Isa::Scalar:
      return true;
    case Isa::Sse2:
      return F6D_X86_64 != 0;
    case Isa::Avx2:
      return detail::cpuIsas().avx2;
    case Isa::Avx512:
      return detail::cpuIsas().avx512;
  }
  return false;
}

/// Compiled in and supported by this CPU.
inline bool isaUsable(Isa isa) {
  return isaCompiled(isa) && cpuSupportsIsa(isa);
}

/// The instruction sets this build can run on this CPU, narrowest first (Scalar always).
inline std::vector<Isa> usableIsas() {
  std::vector<Isa> v;
  for (Isa i : kAllIsas)
    if (isaUsable(i)) v.push_back(i);
  return v;
}

/// Parses "scalar", "sse2", "avx2" or "avx512"; throws InvalidArgument naming `what`.
inline Isa parseIsa(std::string_view name, std::string_view what = "instruction set") {
  for (Isa i : kAllIsas)
    if (name == isaName(i)) return i;
  throw InvalidArgument(detail::concat(what, ": unknown instruction set '", std::string(name),
                                       "' (expected scalar, sse2, avx2 or avx512)"));
}

/// Returns `isa` when it is usable here, else throws InvalidArgument naming `who`.
inline Isa checkedIsa(Isa isa, std::string_view who) {
  require(isaCompiled(isa), who, ": the ", isaName(isa),
          " kernels are not compiled into this build");
  require(cpuSupportsIsa(isa), who, ": this CPU does not support ", isaName(isa));
  return isa;
}

namespace detail {
inline Isa widestUsableIsa() {
#if defined(F6D_FORCE_SCALAR)
  return Isa::Scalar;
#else
  Isa best = Isa::Scalar;
  for (Isa i : kAllIsas)
    if (isaUsable(i)) best = i;
  return best;
#endif
}
}  // namespace detail

/// The instruction set an object uses unless told otherwise: F6D_ISA from the environment when
/// set (throws InvalidArgument when it names an unknown or unusable one), else the widest the
/// build and the CPU allow. Read once per process.
inline Isa bestIsa() {
  static const Isa isa = [] {
    if (const char* env = std::getenv("F6D_ISA"); env && *env)
      return checkedIsa(parseIsa(env, "F6D_ISA"), std::string("F6D_ISA=") + env);
    return detail::widestUsableIsa();
  }();
  return isa;
}

}  // namespace f6d
