// The kernels of one instruction set (detail, not public API): included by
// detail/track_kernels.hpp once per Isa with F6D_TRACK_ISA defined, inside that instruction
// set's target region. No include guard on purpose.
#ifndef F6D_TRACK_ISA
#error "track_kernels_isa.hpp is included by f6d/track/detail/track_kernels.hpp only"
#endif

namespace f6d::track::detail {

template <>
struct TrackKernels<F6D_TRACK_ISA> {
  using S = TrackSimd<F6D_TRACK_ISA>;
  using V = typename S::V;
  using F = typename S::F;
  static constexpr int L = S::kLanes;

  // ------------------------------------------------------------------ detector

  /// Smaller eigenvalue of the summed tensor (see track_kernels.hpp), one vector.
  template <class T>
  static typename T::F eigen(typename T::V sxx, typename T::V syy, typename T::V sxy,
                             typename T::F scale) noexcept {
    const typename T::F fa = T::cvtf(T::add(sxx, syy));
    const typename T::F fd = T::cvtf(T::sub(sxx, syy));
    const typename T::F fb = T::cvtf(T::add(sxy, sxy));
    const typename T::F s = T::fsqrt(T::fadd(T::fmul(fd, fd), T::fmul(fb, fb)));
    return T::fmax(T::fmul(T::fsub(fa, s), scale), T::fset1(0.f));
  }

  /// Response rows [y0, y1), m <= y0 < y1 <= height - m with m = B / 2 + 1; writes columns
  /// [m, width - m) of those rows.
  static void responseRows(const ResponseArgs& a, int y0, int y1) {
    using T1 = TrackSimd<Isa::Scalar>;
    const int W = a.width, B = a.block, r = B / 2, m = r + 1, RL = a.row_len;
    const std::ptrdiff_t st = a.stride;
    const auto prow = [&](int yy) {
      return a.ring + static_cast<std::ptrdiff_t>(yy % (B + 1)) * 3 * RL;
    };
    const V m16 = S::set1(0xFFFF);
    // Gradient products of row yy, columns [1, W - 1).
    const auto products = [&](int yy) {
      const std::uint8_t* p = a.img + (yy - 1) * st;
      const std::uint8_t* c = p + st;
      const std::uint8_t* n = c + st;
      std::int32_t* pxx = prow(yy);
      std::int32_t* pyy = pxx + RL;
      std::int32_t* pxy = pyy + RL;
      int x = 1;
      for (; x + L <= W - 1; x += L) {
        const V pl = S::loadU8(p + x - 1), pc = S::loadU8(p + x), pr = S::loadU8(p + x + 1);
        const V cl = S::loadU8(c + x - 1), cr = S::loadU8(c + x + 1);
        const V nl = S::loadU8(n + x - 1), nc = S::loadU8(n + x), nr = S::loadU8(n + x + 1);
        const V gx =
            S::add(S::add(S::sub(pr, pl), S::template slli<1>(S::sub(cr, cl))), S::sub(nr, nl));
        const V gy =
            S::add(S::add(S::sub(nl, pl), S::template slli<1>(S::sub(nc, pc))), S::sub(nr, pr));
        const V gxl = S::andv(gx, m16), gyl = S::andv(gy, m16);
        S::storeu(pxx + x, S::madd(gxl, gxl));
        S::storeu(pyy + x, S::madd(gyl, gyl));
        S::storeu(pxy + x, S::madd(gxl, gyl));
      }
      for (; x < W - 1; ++x) {
        const int gx = (p[x + 1] - p[x - 1]) + 2 * (c[x + 1] - c[x - 1]) + (n[x + 1] - n[x - 1]);
        const int gy = (n[x - 1] - p[x - 1]) + 2 * (n[x] - p[x]) + (n[x + 1] - p[x + 1]);
        pxx[x] = gx * gx;
        pyy[x] = gy * gy;
        pxy[x] = gx * gy;
      }
    };
    std::int32_t* cs = a.col;
    // cs = sum of the product rows y0 - r .. y0 + r.
    for (int k = -r; k <= r; ++k) {
      products(y0 + k);
      const std::int32_t* pr = prow(y0 + k);
      for (int ch = 0; ch < 3; ++ch) {
        std::int32_t* cc = cs + ch * RL;
        const std::int32_t* pp = pr + ch * RL;
        if (k == -r)
          std::copy(pp + 1, pp + W - 1, cc + 1);
        else
          for (int x = 1; x < W - 1; ++x) cc[x] += pp[x];
      }
    }
    const F scale = S::fset1(a.scale);
    for (int y = y0; y < y1; ++y) {
      if (y > y0) {
        // Products of row y + r into the ring, and the column sums moved down one row, in
        // one pass.
        const int yy = y + r;
        const std::uint8_t* p = a.img + (yy - 1) * st;
        const std::uint8_t* c = p + st;
        const std::uint8_t* n = c + st;
        std::int32_t* pa = prow(yy);
        const std::int32_t* ps = prow(y - r - 1);
        std::int32_t* cxx = cs;
        std::int32_t* cyy = cs + RL;
        std::int32_t* cxy = cs + 2 * RL;
        int x = 1;
        for (; x + L <= W - 1; x += L) {
          const V pl = S::loadU8(p + x - 1), pc = S::loadU8(p + x), pr = S::loadU8(p + x + 1);
          const V cl = S::loadU8(c + x - 1), cr = S::loadU8(c + x + 1);
          const V nl = S::loadU8(n + x - 1), nc = S::loadU8(n + x), nr = S::loadU8(n + x + 1);
          const V gx =
              S::add(S::add(S::sub(pr, pl), S::template slli<1>(S::sub(cr, cl))), S::sub(nr, nl));
          const V gy =
              S::add(S::add(S::sub(nl, pl), S::template slli<1>(S::sub(nc, pc))), S::sub(nr, pr));
          const V gxl = S::andv(gx, m16), gyl = S::andv(gy, m16);
          const V qxx = S::madd(gxl, gxl), qyy = S::madd(gyl, gyl), qxy = S::madd(gxl, gyl);
          S::storeu(pa + x, qxx);
          S::storeu(pa + RL + x, qyy);
          S::storeu(pa + 2 * RL + x, qxy);
          S::storeu(cxx + x, S::add(S::loadu(cxx + x), S::sub(qxx, S::loadu(ps + x))));
          S::storeu(cyy + x, S::add(S::loadu(cyy + x), S::sub(qyy, S::loadu(ps + RL + x))));
          S::storeu(cxy + x, S::add(S::loadu(cxy + x), S::sub(qxy, S::loadu(ps + 2 * RL + x))));
        }
        for (; x < W - 1; ++x) {
          const int gx = (p[x + 1] - p[x - 1]) + 2 * (c[x + 1] - c[x - 1]) + (n[x + 1] - n[x - 1]);
          const int gy = (n[x - 1] - p[x - 1]) + 2 * (n[x] - p[x]) + (n[x + 1] - p[x + 1]);
          pa[x] = gx * gx;
          pa[RL + x] = gy * gy;
          pa[2 * RL + x] = gx * gy;
          cxx[x] += pa[x] - ps[x];
          cyy[x] += pa[RL + x] - ps[RL + x];
          cxy[x] += pa[2 * RL + x] - ps[2 * RL + x];
        }
      }
      const std::int32_t* cxx = cs;
      const std::int32_t* cyy = cs + RL;
      const std::int32_t* cxy = cs + 2 * RL;
      float* out = a.resp + y * a.resp_stride;
      int x = m;
      for (; x + L <= W - m; x += L) {
        V sxx = S::loadu(cxx + x - r), syy = S::loadu(cyy + x - r), sxy = S::loadu(cxy + x - r);
        for (int i = -r + 1; i <= r; ++i) {
          sxx = S::add(sxx, S::loadu(cxx + x + i));
          syy = S::add(syy, S::loadu(cyy + x + i));
          sxy = S::add(sxy, S::loadu(cxy + x + i));
        }
        S::fstoreu(out + x, eigen<S>(sxx, syy, sxy, scale));
      }
      for (; x < W - m; ++x) {
        std::int32_t sxx = 0, syy = 0, sxy = 0;
        for (int i = -r; i <= r; ++i) {
          sxx += cxx[x + i];
          syy += cyy[x + i];
          sxy += cxy[x + i];
        }
        out[x] = eigen<T1>(sxx, syy, sxy, a.scale);
      }
      if (a.row_max) {
        F mv = S::fset1(0.f);
        int u = a.max_x0;
        for (; u + L <= a.max_x1; u += L) mv = S::fmax(S::floadu(out + u), mv);
        float mx = S::fhmax(mv);
        for (; u < a.max_x1; ++u) mx = out[u] > mx ? out[u] : mx;
        a.row_max[y] = mx;
      }
    }
  }

  // ------------------------------------------------------------------ KLT

  static int rowsPerFlush(int chunks) noexcept { return std::max(1, 64 / chunks); }

  /// Template of a w x w window: grey values (5 fractional bits) into tI, packed derivatives
  /// (Ix in the low, Iy in the high 16 bits; 0 outside the window) into tG, rows span =
  /// ceil(w / L) * L apart; G = (sum Ix^2, sum Ix Iy, sum Iy^2).
  static void kltTemplate(const KltWindow& win, int w, const std::int32_t* mask, std::int32_t* tI,
                          std::int32_t* tG, std::int64_t* G) {
    const int nch = (w + L - 1) / L, span = nch * L, R = rowsPerFlush(nch);
    const V w0 = S::set1(win.w0), w1 = S::set1(win.w1), m16 = S::set1(0xFFFF);
    const V r9 = S::set1(1 << 8), r14 = S::set1(1 << 13);
    V axx = S::zero(), axy = S::zero(), ayy = S::zero();
    std::int64_t g0 = 0, g1 = 0, g2 = 0;
    int rows = 0;
    for (int y = 0; y < w; ++y) {
      const std::uint8_t* i0 = win.img + y * win.img_stride;
      const std::uint8_t* i1 = i0 + win.img_stride;
      const std::int16_t* x0 = win.dx + y * win.d_stride;
      const std::int16_t* x1 = x0 + win.d_stride;
      const std::int16_t* y0 = win.dy + y * win.d_stride;
      const std::int16_t* y1 = y0 + win.d_stride;
      std::int32_t* ti = tI + y * span;
      std::int32_t* tg = tG + y * span;
      for (int o = 0; o < span; o += L) {
        const V M = S::loadu(mask + o);
        const V I = S::template srai<9>(S::add(S::interpU8(i0 + o, i1 + o, w0, w1), r9));
        const V ix =
            S::andv(S::template srai<14>(S::add(S::interpI16(x0 + o, x1 + o, w0, w1), r14)), M);
        const V iy =
            S::andv(S::template srai<14>(S::add(S::interpI16(y0 + o, y1 + o, w0, w1), r14)), M);
        const V ixl = S::andv(ix, m16), iyl = S::andv(iy, m16);
        axx = S::add(axx, S::madd(ixl, ixl));
        axy = S::add(axy, S::madd(ixl, iyl));
        ayy = S::add(ayy, S::madd(iyl, iyl));
        S::storeu(ti + o, I);
        S::storeu(tg + o, S::orv(ixl, S::template slli<16>(iy)));
      }
      if (++rows == R || y == w - 1) {
        g0 += S::hsum(axx);
        g1 += S::hsum(axy);
        g2 += S::hsum(ayy);
        axx = axy = ayy = S::zero();
        rows = 0;
      }
    }
    G[0] = g0;
    G[1] = g1;
    G[2] = g2;
  }

  /// The pixel pairs of rows 0 .. w of the window of `win` into pairs (rows span apart).
  static void fillPairs(const KltWindow& win, int w, std::int32_t* pairs) {
    const int span = (w + L - 1) / L * L;
    for (int y = 0; y <= w; ++y) {
      const std::uint8_t* row = win.img + y * win.img_stride;
      std::int32_t* pr = pairs + y * span;
      for (int o = 0; o < span; o += L) S::storeu(pr + o, S::pairsU8(row + o));
    }
  }

  /// b = (sum (J - I) Ix, sum (J - I) Iy) with J the window of `win` (win.img only); pairs:
  /// the pixel-pair buffer ((w + 1) * span), filled first when `fill`.
  static void kltResidual(const KltWindow& win, int w, const std::int32_t* tI,
                          const std::int32_t* tG, std::int64_t* b, std::int32_t* pairs, bool fill) {
    const int nch = (w + L - 1) / L, span = nch * L, R = rowsPerFlush(nch);
    if (fill) fillPairs(win, w, pairs);
    const V w0 = S::set1(win.w0), w1 = S::set1(win.w1), m16 = S::set1(0xFFFF);
    const V r9 = S::set1(1 << 8);
    V a1 = S::zero(), a2 = S::zero();
    std::int64_t b1 = 0, b2 = 0;
    int rows = 0;
    for (int y = 0; y < w; ++y) {
      const std::int32_t* p0 = pairs + y * span;
      const std::int32_t* p1 = p0 + span;
      const std::int32_t* ti = tI + y * span;
      const std::int32_t* tg = tG + y * span;
      for (int o = 0; o < span; o += L) {
        const V s = S::add(S::madd(S::loadu(p0 + o), w0), S::madd(S::loadu(p1 + o), w1));
        const V J = S::template srai<9>(S::add(s, r9));
        const V d = S::sub(J, S::loadu(ti + o));
        const V g = S::loadu(tg + o);
        a1 = S::add(a1, S::madd(S::andv(d, m16), g));
        a2 = S::add(a2, S::madd(S::template slli<16>(d), g));
      }
      if (++rows == R || y == w - 1) {
        b1 += S::hsum(a1);
        b2 += S::hsum(a2);
        a1 = a2 = S::zero();
        rows = 0;
      }
    }
    b[0] = b1;
    b[1] = b2;
  }

  /// sum |J - I| over the window (5 fractional bits); pairs as in kltResidual.
  static std::int64_t kltAbsDiff(const KltWindow& win, int w, const std::int32_t* mask,
                                 const std::int32_t* tI, std::int32_t* pairs, bool fill) {
    const int nch = (w + L - 1) / L, span = nch * L;
    if (fill) fillPairs(win, w, pairs);
    const V w0 = S::set1(win.w0), w1 = S::set1(win.w1), r9 = S::set1(1 << 8);
    V acc = S::zero();
    for (int y = 0; y < w; ++y) {
      const std::int32_t* p0 = pairs + y * span;
      const std::int32_t* p1 = p0 + span;
      const std::int32_t* ti = tI + y * span;
      for (int o = 0; o < span; o += L) {
        const V s = S::add(S::madd(S::loadu(p0 + o), w0), S::madd(S::loadu(p1 + o), w1));
        const V J = S::template srai<9>(S::add(s, r9));
        acc = S::add(acc, S::andv(S::abs(S::sub(J, S::loadu(ti + o))), S::loadu(mask + o)));
      }
    }
    return S::hsum(acc);
  }
};

}  // namespace f6d::track::detail
