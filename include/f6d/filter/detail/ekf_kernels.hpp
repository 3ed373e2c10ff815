#pragma once
/// @file
/// @brief The batched kernels of the 6D Kalman filter bank (detail, not public API): the
/// prediction and the measurement update of many filters at once, in structure-of-arrays form,
/// one implementation per instruction set (bit-identical; see detail/ekf_simd.hpp).
///
/// Layout. A filter is 27 float fields: the state x0..x5 = (X, Y, Z, Vx, Vy, Vz) and the 21
/// upper-triangle entries of its 6x6 covariance in row order ((0,0), (0,1), ..., (0,5), (1,1),
/// ..., (5,5)); `sym(a, b)` is the field of entry (a, b). A kernel gets one pointer per field
/// and runs over elements [b, e) of those arrays; e - b is a multiple of the lane count (the
/// arrays are padded).
///
/// - predict: x = [R (p + dt v) + t ; R v], P = F P F^T + Q with F = [[R, dt R], [0, R]] and the
///   white-acceleration Q = q [[dt^4/4 I, dt^3/2 I], [dt^3/2 I, dt^2 I]] (q = accel_sigma^2).
/// - update: the update workspace fields (UpdateField) per element: filter, measurement
///   Jacobian H = dh/dp (3x3, the velocity columns are zero), predicted measurement h, noise R
///   (upper triangle), measurement z, validity (0: not measured, element left unchanged; 1:
///   measured but h(x) does not exist; 2: measured) and the running NIS. With M = P H^T,
///   S = H M + R, the innovation y = z - h and nis = y^T S^-1 y, the update is accepted when
///   valid, det S > 0 and nis <= gate: with K = M S^-1, x += K y and the Joseph form
///   P = (I - K H) P (I - K H)^T + K R K^T.
///   The running NIS becomes nis_c (first measurement) or memory * old + (1 - memory) * nis_c,
///   nis_c = min(nis, nis_cap) (nis_cap without h(x)); it is updated for every measured element,
///   whether or not the update was accepted. det S is written out as well (for the likelihood
///   choice).
///
/// Threading: stateless; disjoint element ranges may run concurrently.

#include <type_traits>

#include "f6d/core/simd.hpp"
#include "f6d/filter/detail/ekf_simd.hpp"

namespace f6d::filter::detail {

/// Number of fields of one filter (state + upper-triangle covariance).
inline constexpr int kFilterFields = 27;

/// Field of covariance entry (a, b), 0 <= a, b < 6, counted from 6 (after the state).
constexpr int sym(int a, int b) noexcept {
  const int i = a < b ? a : b, j = a < b ? b : a;
  return 6 + i * 6 - i * (i - 1) / 2 + (j - i);
}
static_assert(sym(0, 0) == 6 && sym(0, 5) == 11 && sym(1, 1) == 12 && sym(5, 5) == 26);

/// Fields of the update workspace.
enum UpdateField : int {
  kUfFilter = 0,             ///< 27 filter fields
  kUfH = kFilterFields,      ///< 9, row-major dh/dp
  kUfPred = kUfH + 9,        ///< 3, h(x)
  kUfNoise = kUfPred + 3,    ///< 6, R upper triangle (00 01 02 11 12 22)
  kUfZ = kUfNoise + 6,       ///< 3, the measurement
  kUfValid = kUfZ + 3,       ///< 0 not measured, 1 measured but no h(x), 2 measured with h(x)
  kUfNisAvg = kUfValid + 1,  ///< running NIS (negative: none yet)
  kUfNis = kUfNisAvg + 1,    ///< out: this update's NIS
  kUfAccepted = kUfNis + 1,  ///< out: 1 when the update was applied, else 0
  kUfDet = kUfAccepted + 1,  ///< out: det S
  kUpdateFields = kUfDet + 1
};

/// Broadcast inputs of predict.
struct PredictConsts {
  float R[9];  ///< row-major rotation of T_curr_prev
  float t[3];
  float dt, q44, q32, q22;  ///< dt, q dt^4/4, q dt^3/2, q dt^2
};

/// Broadcast inputs of update.
struct UpdateConsts {
  float gate, nis_cap, memory, one_minus_memory;
};

/// The kernels of one instruction set (explicit specialisations in detail/ekf_kernels_isa.hpp,
/// for every Isa with isaCompiled(I)).
template <Isa I>
struct EkfKernels;

template <Isa I>
using EkfIsaTag = std::integral_constant<Isa, I>;

/// Calls f(EkfIsaTag<isa>{}) for a run-time `isa`; an Isa that is not compiled in runs the
/// scalar code (callers validate the Isa with checkedIsa first).
template <class Fn>
decltype(auto) ekfWithIsa(Isa isa, Fn&& f) {
  switch (isa) {
#if F6D_HAVE_AVX512
    case Isa::Avx512:
      return f(EkfIsaTag<Isa::Avx512>{});
#endif
#if F6D_HAVE_AVX2
    case Isa::Avx2:
      return f(EkfIsaTag<Isa::Avx2>{});
#endif
#if F6D_HAVE_SSE2
    case Isa::Sse2:
      return f(EkfIsaTag<Isa::Sse2>{});
#endif
    default:
      return f(EkfIsaTag<Isa::Scalar>{});
  }
}

}  // namespace f6d::filter::detail

// The kernels, once per instruction set.
#define F6D_EKF_ISA ::f6d::Isa::Scalar
#include "f6d/filter/detail/ekf_kernels_isa.hpp"
#undef F6D_EKF_ISA
#if F6D_HAVE_SSE2
#define F6D_EKF_ISA ::f6d::Isa::Sse2
#include "f6d/filter/detail/ekf_kernels_isa.hpp"
#undef F6D_EKF_ISA
#endif
#if F6D_HAVE_AVX2
F6D_TARGET_AVX2_BEGIN
#define F6D_EKF_ISA ::f6d::Isa::Avx2
#include "f6d/filter/detail/ekf_kernels_isa.hpp"
#undef F6D_EKF_ISA
F6D_TARGET_END
#endif
#if F6D_HAVE_AVX512
F6D_TARGET_AVX512_BEGIN
#define F6D_EKF_ISA ::f6d::Isa::Avx512
#include "f6d/filter/detail/ekf_kernels_isa.hpp"
#undef F6D_EKF_ISA
F6D_TARGET_END
#endif
