// No include guard: included by detail/sgm_kernels.hpp once per instruction set, through
// f6d/core/detail/simd_each_isa.hpp (inside that instruction set's target region), with
// F6D_SIMD_ISA naming it.
/// @file
/// @brief The SIMD kernels of the Semi-Global Matcher for one instruction set (detail, not
/// public API): the explicit specialisation SgmSimd<F6D_SIMD_ISA>, written once over the
/// helpers of f6d/core/detail/simd_ops.hpp. See detail/sgm_kernels.hpp for what they compute
/// and for the scalar reference they equal bit for bit.

#if !defined(F6D_SIMD_ISA)
#error "detail/sgm_kernels_isa.hpp is included by detail/sgm_kernels.hpp only"
#endif

namespace f6d::stereo::detail {

template <>
struct SgmSimd<F6D_SIMD_ISA> {
  static constexpr Isa kIsa = F6D_SIMD_ISA;
  using O = f6d::detail::VecOps<kIsa>;
  using V = typename O::V;
  using U16 = f6d::detail::LaneOps<kIsa, std::uint16_t>;

  /// One column update of ND directions (aggregateColumnScalar's contract). kStream: the sums
  /// are written with non-temporal stores and s_min is not computed.
  template <int ND, class CostT, class PathT, bool kStream>
  static void aggregateColumn(ColumnArgs<ND, CostT, PathT>& a) {
    using P = f6d::detail::LaneOps<kIsa, PathT>;  // 8- or 16-bit lanes of the path costs
    constexpr int kL = P::kLanes;
    constexpr bool kBytes = std::is_same_v<PathT, std::uint8_t>;
    static_assert(!kBytes || std::is_same_v<CostT, std::uint8_t>,
                  "uint8 path costs need uint8 matching costs");
    // SSE2 only: a direction whose previous slot is not its output slot reads the neighbours
    // d - 1, d + 1 with unaligned loads (two loads instead of six shifts). An in-place one
    // (the output overwrites chunk c before chunk c + 1 is read), and every direction with
    // the wider instruction sets (one-instruction lane shifts), shifts registers.
    constexpr bool kUnaligned = kIsa == Isa::Sse2;
    const V inf = O::ones();
    V e[ND], pm[ND], mins[ND], pv[ND], v0[ND];
    bool own[ND];
    for (int i = 0; i < ND; ++i) {
      own[i] = kUnaligned && a.prev[i] != a.cur[i];
      e[i] = P::set1(addSat<PathT>(a.prev_min[i], a.p2[i]));
      pm[i] = P::set1(a.prev_min[i]);
      mins[i] = inf;
      pv[i] = a.lo_edge ? inf : O::load(a.prev[i] - kL);
      v0[i] = O::load(a.prev[i]);
    }
    const V p1 = P::set1(a.p1);
    V smin = inf;
    for (int d = 0; d < a.n; d += kL) {
      V c;
      if constexpr (!kBytes && std::is_same_v<CostT, std::uint8_t>)
        c = O::loadHalfU8AsU16(a.cost + d);
      else
        c = O::load(a.cost + d);
      const bool edge = d < a.vb || d + kL > a.ve;
      typename P::M oor{};
      if (edge)
        oor = P::notm(P::laneRange(std::clamp(a.vb - d, 0, kL), std::clamp(a.ve - d, 0, kL)));
      const bool last = d + kL == a.n && a.hi_edge;
      // Sums of the lanes (uint16): s0 = the first kL / 2 lanes and s1 the others for uint8
      // path costs, s0 = all lanes for uint16.
      const std::uint16_t* sin = a.s_in ? a.s_in + d : nullptr;
      V s0 = sin ? O::load(sin) : O::zero(), s1 = s0;
      if constexpr (kBytes) s1 = sin ? O::load(sin + kL / 2) : O::zero();
      for (int i = 0; i < ND; ++i) {
        V v, vl, vr;
        if (kUnaligned && own[i]) {
          // Inside the slot except below k = 0 and at k = dp (the edges: infinite neighbours).
          const PathT* q = a.prev[i] + d;
          v = O::load(q);
          vl = d == 0 && a.lo_edge ? P::shiftUp(inf, v) : O::loadu(q - 1);
          vr = last ? P::shiftDown(v, inf) : O::loadu(q + 1);
        } else {
          const V nx = last ? inf : O::load(a.prev[i] + d + kL);
          v = v0[i];
          vl = P::shiftUp(pv[i], v);
          vr = P::shiftDown(v, nx);
          pv[i] = v;
          v0[i] = nx;
        }
        const V side = P::adds(P::min(vl, vr), p1);
        const V m = P::min(P::min(v, side), e[i]);
        V L = P::add(c, P::sub(m, pm[i]));
        if (edge) L = P::setOnes(L, oor);
        O::store(a.cur[i] + d, L);
        mins[i] = P::min(mins[i], L);
        if constexpr (kBytes) {
          s0 = U16::add(s0, O::lowU8AsU16(L));
          s1 = U16::add(s1, O::highU8AsU16(L));
        } else {
          s0 = U16::adds(s0, L);
        }
      }
      std::uint16_t* so = a.s_out + d;
      if constexpr (kStream) {
        O::stream(so, s0);
        if constexpr (kBytes) O::stream(so + kL / 2, s1);
      } else {
        O::store(so, s0);
        smin = U16::min(smin, s0);
        if constexpr (kBytes) {
          O::store(so + kL / 2, s1);
          smin = U16::min(smin, s1);
        }
      }
    }
    if constexpr (!kStream) a.s_min = std::uint16_t(U16::hmin(smin));
    for (int i = 0; i < ND; ++i) a.cur_min[i] = PathT(P::hmin(mins[i]));
  }

  /// Winner-takes-all of one column (wtaColumnScalar's result). Branch-free apart from the
  /// loops over the span (the position of the minimum is data dependent and would mispredict).
  static WtaResult wtaColumn(const std::uint16_t* s, int n, int vb, int ve, std::uint16_t best) {
    constexpr int kL = U16::kLanes;
    WtaResult r{-1, kInfCost, kInfCost};
    if (ve <= vb) return r;
    const V vbest = U16::set1(best);
    // First lane equal to the minimum: scan the equality masks from the end, keeping the
    // lowest vector with a hit (conditional moves only).
    int idx = 0;
    for (int d = n - kL; d >= 0; d -= kL) {
      const unsigned eq = U16::eqBits(O::load(s + d), vbest);
      const int cand = d + int(__builtin_ctz(eq | 0x80000000u)) / U16::kEqBitsPerLane;
      idx = eq ? cand : idx;
    }
    r.best = idx;
    r.s_best = best;
    V m = O::ones();
    for (int d = 0; d < n; d += kL) {
      const int lo = std::clamp(idx - 1 - d, 0, kL), hi = std::clamp(idx + 2 - d, 0, kL);
      m = U16::min(m, U16::setOnes(O::load(s + d), U16::laneRange(lo, hi)));
    }
    r.s_second = std::uint16_t(U16::hmin(m));
    return r;
  }

  /// Winner-takes-all of the right image along the diagonals of one row (wtaRightRowScalar's
  /// result). Columns in 32 phases x = r (mod 32): within a phase every window is 32-aligned
  /// relative to the others, so a window is either re-read whole or not at all. Within a
  /// phase the chunks are the outer loop: the window of (x, chunk c) is re-read only as
  /// (x + 32, chunk c + 1), one sweep later, long after its store has retired (no
  /// store-forwarding stall). (The result is the minimum of (sum, disparity) pairs in
  /// lexicographic order: it does not depend on the order.)
  static void wtaRightRow(const std::uint16_t* srow, const RowSpans& L, std::uint16_t* rc,
                          std::int16_t* rd) {
    constexpr int kL = U16::kLanes;
    const V iota = U16::iota();
    int kmax = 0;
    for (int x = 0; x < L.width; ++x) kmax = std::max(kmax, int(L.span_end[x]));
    for (int r = 0; r < 32; ++r)
      for (int k = 0; k < kmax; k += kL)
        for (int x = r; x < L.width; x += 32) {
          if (k < L.span_begin[x] || k >= L.span_end[x]) continue;
          const std::uint16_t* s = srow + L.offset[x] - L.span_begin[x];
          const int d = L.d_base + k;
          const int j = L.width - 1 - x + d;
          const V v = O::load(s + k);
          const V c = O::loadu(rc + j);
          const V dd = O::loadu(rd + j);
          const V dv = U16::add(iota, U16::set1(unsigned(d)));
          const auto upd = U16::orm(U16::ltu(v, c), U16::andm(U16::eq(v, c), U16::lt(dv, dd)));
          O::storeu(rc + j, U16::min(v, c));
          O::storeu(rd + j, U16::select(upd, dv, dd));
        }
  }
};

}  // namespace f6d::stereo::detail
