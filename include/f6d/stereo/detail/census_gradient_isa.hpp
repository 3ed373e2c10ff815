// No include guard: included by f6d/stereo/cost/census_gradient.hpp once per instruction set,
// through f6d/core/detail/simd_each_isa.hpp (inside that instruction set's target region),
// with F6D_SIMD_ISA naming it.
/// @file
/// @brief The cost row of CensusGradientCost for one instruction set (detail, not public API):
/// the explicit specialisation CensusGradientSimd<F6D_SIMD_ISA>, written once over the helpers
/// of f6d/core/detail/simd_ops.hpp; bit-identical to censusGradientRowScalar (tested).

#if !defined(F6D_SIMD_ISA)
#error "detail/census_gradient_isa.hpp is included by f6d/stereo/cost/census_gradient.hpp only"
#endif

namespace f6d::stereo::detail {

template <>
struct CensusGradientSimd<F6D_SIMD_ISA> {
  static constexpr Isa kIsa = F6D_SIMD_ISA;
  using O = f6d::detail::VecOps<kIsa>;
  using V = typename O::V;
  using U8 = f6d::detail::LaneOps<kIsa, std::uint8_t>;
  using U16 = f6d::detail::LaneOps<kIsa, std::uint16_t>;

  /// BT dissimilarity of 8-bit lanes (btScalar): unsigned max, min and saturating subtraction.
  static V bt(V u, V u0, V u1, V v, V v0, V v1) noexcept {
    const V c0 = U8::max(U8::subs(u, v1), U8::subs(v0, u));
    const V c1 = U8::max(U8::subs(v, u1), U8::subs(u0, v));
    return U8::min(c0, c1);
  }

  /// Adds the gradient terms to the census costs of `out` (censusGradientRowScalar), whole
  /// vectors of each span here, its tail with the scalar code.
  static void row(const CensusGradientRow& a, const CostRowLayout& layout, std::uint8_t* out) {
    constexpr int kL = U8::kLanes;
    const V vwc = U16::set1(unsigned(a.wc)), vwg = U16::set1(unsigned(a.wg));
    const V eight = U16::set1(8), vmax = U16::set1(unsigned(a.maxc));
    // (wc c + wg (g + i / 4) + 8) >> 4 < 2^15 on 16-bit lanes, clamped
    auto half = [&](V cc, V gg, V ii) {
      const V t = U16::add(gg, U16::template srli<2>(ii));
      const V sum = U16::add(U16::mullo(cc, vwc), U16::add(U16::mullo(t, vwg), eight));
      return U16::mins(U16::template srli<4>(sum), vmax);
    };
    for (int x = 0; x < layout.width; ++x) {
      const int sb = layout.span_begin[x], se = layout.span_end[x];
      std::uint8_t* o = out + layout.offset[x] - sb;
      const V vgu = U8::set1(a.L[0][x]), vgu0 = U8::set1(a.L[1][x]), vgu1 = U8::set1(a.L[2][x]);
      const V viu = U8::set1(a.L[3][x]), viu0 = U8::set1(a.L[4][x]), viu1 = U8::set1(a.L[5][x]);
      const std::uint8_t *gv = a.R[0] - x, *gv0 = a.R[1] - x, *gv1 = a.R[2] - x;
      const std::uint8_t *iv = a.R[3] - x, *iv0 = a.R[4] - x, *iv1 = a.R[5] - x;
      int k = sb;
      for (; k + kL <= se; k += kL) {
        const V g = bt(vgu, vgu0, vgu1, O::loadu(gv + k), O::loadu(gv0 + k), O::loadu(gv1 + k));
        const V in = bt(viu, viu0, viu1, O::loadu(iv + k), O::loadu(iv0 + k), O::loadu(iv1 + k));
        const V c = O::loadu(o + k);
        const V lo = half(O::unpackLoU8(c), O::unpackLoU8(g), O::unpackLoU8(in));
        const V hi = half(O::unpackHiU8(c), O::unpackHiU8(g), O::unpackHiU8(in));
        O::storeu(o + k, O::packU16(lo, hi));
      }
      censusGradientSpanScalar(a, x, o, k, se);
    }
  }
};

}  // namespace f6d::stereo::detail
