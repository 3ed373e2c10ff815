// No include guard: included by detail/ekf_kernels.hpp once per instruction set, inside that
// instruction set's target region (f6d/core/simd.hpp), with F6D_EKF_ISA naming it.
/// @file
/// @brief The 6D Kalman filter kernels of one instruction set (detail, not public API): the
/// explicit specialisation EkfKernels<F6D_EKF_ISA>. See detail/ekf_kernels.hpp for what they
/// compute. Defined textually inside the target region so that the wrappers of
/// detail/ekf_simd.hpp inline into them.

#if !defined(F6D_EKF_ISA)
#error "detail/ekf_kernels_isa.hpp is included by detail/ekf_kernels.hpp only"
#endif

namespace f6d::filter::detail {

template <>
struct EkfKernels<F6D_EKF_ISA> {
  using PK = EkfPack<F6D_EKF_ISA>;
  using F = typename PK::F;
  using M = typename PK::M;
  static constexpr int kLanes = PK::kLanes;

  /// Prediction of elements [b, e) of the filter fields f[0..27).
  static void predict(const PredictConsts& c, float* const* f, int b, int e) noexcept {
    F r[3][3], t[3];
    for (int i = 0; i < 3; ++i) {
      t[i] = PK::set1(c.t[i]);
      for (int j = 0; j < 3; ++j) r[i][j] = PK::set1(c.R[3 * i + j]);
    }
    const F dt = PK::set1(c.dt), dt2 = PK::set1(c.dt * c.dt);
    const F q44 = PK::set1(c.q44), q32 = PK::set1(c.q32), q22 = PK::set1(c.q22);
    for (int n = b; n < e; n += kLanes) {
      F x[6], P[6][6];
      for (int a = 0; a < 6; ++a) x[a] = PK::load(f[a] + n);
      for (int a = 0; a < 6; ++a)
        for (int k = a; k < 6; ++k) P[a][k] = P[k][a] = PK::load(f[sym(a, k)] + n);
      // State.
      F q[3], xo[6];
      for (int i = 0; i < 3; ++i) q[i] = x[i] + dt * x[3 + i];
      for (int i = 0; i < 3; ++i) {
        xo[i] = r[i][0] * q[0] + r[i][1] * q[1] + r[i][2] * q[2] + t[i];
        xo[3 + i] = r[i][0] * x[3] + r[i][1] * x[4] + r[i][2] * x[5];
      }
      // Blocks of [[I, dt I], [0, I]] P [[I, 0], [dt I, I]].
      F A[3][3], B[3][3], C[3][3];
      for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) {
          A[i][j] = P[i][j] + dt * (P[i][3 + j] + P[j][3 + i]) + dt2 * P[3 + i][3 + j];
          B[i][j] = P[i][3 + j] + dt * P[3 + i][3 + j];
          C[i][j] = P[3 + i][3 + j];
        }
      // Rotated: R A R^T, R B R^T, R C R^T.
      F Ao[3][3], Bo[3][3], Co[3][3];
      rotate(r, A, Ao);
      rotate(r, B, Bo);
      rotate(r, C, Co);
      for (int i = 0; i < 3; ++i) {
        Ao[i][i] = Ao[i][i] + q44;
        Bo[i][i] = Bo[i][i] + q32;
        Co[i][i] = Co[i][i] + q22;
      }
      for (int a = 0; a < 6; ++a) PK::store(f[a] + n, xo[a]);
      for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) {
          if (j >= i) {
            PK::store(f[sym(i, j)] + n, Ao[i][j]);
            PK::store(f[sym(3 + i, 3 + j)] + n, Co[i][j]);
          }
          PK::store(f[sym(i, 3 + j)] + n, Bo[i][j]);
        }
    }
  }

  /// Measurement update of elements [b, e) of the update workspace fields w[0..kUpdateFields).
  static void update(const UpdateConsts& c, float* const* w, int b, int e) noexcept {
    const F gate = PK::set1(c.gate), cap = PK::set1(c.nis_cap), zero = PK::set1(0.0f);
    const F half = PK::set1(0.5f), one = PK::set1(1.0f), one_half = PK::set1(1.5f);
    const F mem = PK::set1(c.memory), mem1 = PK::set1(c.one_minus_memory);
    for (int n = b; n < e; n += kLanes) {
      F x[6], P[6][6], H[3][3], h[3], R[3][3], z[3];
      for (int a = 0; a < 6; ++a) x[a] = PK::load(w[kUfFilter + a] + n);
      for (int a = 0; a < 6; ++a)
        for (int k = a; k < 6; ++k) P[a][k] = P[k][a] = PK::load(w[kUfFilter + sym(a, k)] + n);
      for (int i = 0; i < 3; ++i) {
        for (int j = 0; j < 3; ++j) H[i][j] = PK::load(w[kUfH + 3 * i + j] + n);
        h[i] = PK::load(w[kUfPred + i] + n);
        z[i] = PK::load(w[kUfZ + i] + n);
      }
      R[0][0] = PK::load(w[kUfNoise + 0] + n);
      R[0][1] = R[1][0] = PK::load(w[kUfNoise + 1] + n);
      R[0][2] = R[2][0] = PK::load(w[kUfNoise + 2] + n);
      R[1][1] = PK::load(w[kUfNoise + 3] + n);
      R[1][2] = R[2][1] = PK::load(w[kUfNoise + 4] + n);
      R[2][2] = PK::load(w[kUfNoise + 5] + n);
      const F valid = PK::load(w[kUfValid] + n);
      const F avg = PK::load(w[kUfNisAvg] + n);

      // M = P H^T (6x3), S = H M + R.
      F Mt[6][3];
      for (int a = 0; a < 6; ++a)
        for (int i = 0; i < 3; ++i)
          Mt[a][i] = P[a][0] * H[i][0] + P[a][1] * H[i][1] + P[a][2] * H[i][2];
      F S[3][3];
      for (int i = 0; i < 3; ++i)
        for (int j = i; j < 3; ++j)
          S[i][j] = S[j][i] =
              H[i][0] * Mt[0][j] + H[i][1] * Mt[1][j] + H[i][2] * Mt[2][j] + R[i][j];
      // S^-1 by cofactors.
      const F c00 = S[1][1] * S[2][2] - S[1][2] * S[1][2];
      const F c01 = S[0][2] * S[1][2] - S[0][1] * S[2][2];
      const F c02 = S[0][1] * S[1][2] - S[0][2] * S[1][1];
      const F c11 = S[0][0] * S[2][2] - S[0][2] * S[0][2];
      const F c12 = S[0][1] * S[0][2] - S[0][0] * S[1][2];
      const F c22 = S[0][0] * S[1][1] - S[0][1] * S[0][1];
      const F det = S[0][0] * c00 + S[0][1] * c01 + S[0][2] * c02;
      const F idet = one / det;
      F Si[3][3];
      Si[0][0] = c00 * idet;
      Si[0][1] = Si[1][0] = c01 * idet;
      Si[0][2] = Si[2][0] = c02 * idet;
      Si[1][1] = c11 * idet;
      Si[1][2] = Si[2][1] = c12 * idet;
      Si[2][2] = c22 * idet;
      F y[3], v[3];
      for (int i = 0; i < 3; ++i) y[i] = z[i] - h[i];
      for (int i = 0; i < 3; ++i) v[i] = Si[i][0] * y[0] + Si[i][1] * y[1] + Si[i][2] * y[2];
      const F nis = y[0] * v[0] + y[1] * v[1] + y[2] * v[2];

      const M measured = PK::gt(valid, half);
      const M ok = PK::andm(PK::gt(valid, one_half), PK::gt(det, zero));
      const M accept = PK::andm(ok, PK::andm(PK::le(nis, gate), PK::le(zero, nis)));
      // K = M S^-1; x += K y; Joseph form P = (I - K H) P (I - K H)^T + K R K^T, which keeps P
      // symmetric positive semi-definite in float where P - K M^T can lose it.
      F K[6][3];
      for (int a = 0; a < 6; ++a)
        for (int i = 0; i < 3; ++i)
          K[a][i] = Mt[a][0] * Si[0][i] + Mt[a][1] * Si[1][i] + Mt[a][2] * Si[2][i];
      F KH[6][3];  // K H; the velocity columns of H are zero
      for (int a = 0; a < 6; ++a)
        for (int j = 0; j < 3; ++j)
          KH[a][j] = K[a][0] * H[0][j] + K[a][1] * H[1][j] + K[a][2] * H[2][j];
      F AP[6][6];  // (I - K H) P
      for (int a = 0; a < 6; ++a)
        for (int l = 0; l < 6; ++l)
          AP[a][l] = P[a][l] - (KH[a][0] * P[0][l] + KH[a][1] * P[1][l] + KH[a][2] * P[2][l]);
      F KR[6][3];
      for (int a = 0; a < 6; ++a)
        for (int j = 0; j < 3; ++j)
          KR[a][j] = K[a][0] * R[0][j] + K[a][1] * R[1][j] + K[a][2] * R[2][j];
      for (int a = 0; a < 6; ++a) {
        const F xa = x[a] + (K[a][0] * y[0] + K[a][1] * y[1] + K[a][2] * y[2]);
        PK::store(w[kUfFilter + a] + n, PK::select(accept, xa, x[a]));
        for (int l = a; l < 6; ++l) {
          const F apa =
              AP[a][l] - (AP[a][0] * KH[l][0] + AP[a][1] * KH[l][1] + AP[a][2] * KH[l][2]);
          const F pac = apa + (KR[a][0] * K[l][0] + KR[a][1] * K[l][1] + KR[a][2] * K[l][2]);
          PK::store(w[kUfFilter + sym(a, l)] + n, PK::select(accept, pac, P[a][l]));
        }
      }
      const F nis_c = PK::select(PK::andm(ok, PK::lt(nis, cap)), nis, cap);
      const F avg_new =
          PK::select(measured, PK::select(PK::lt(avg, zero), nis_c, mem * avg + mem1 * nis_c), avg);
      PK::store(w[kUfNisAvg] + n, avg_new);
      PK::store(w[kUfNis] + n, PK::select(ok, nis, cap));
      PK::store(w[kUfAccepted] + n, PK::select(accept, one, zero));
      PK::store(w[kUfDet] + n, det);
    }
  }

 private:
  /// out = r m r^T (3x3).
  static void rotate(const F (&r)[3][3], const F (&m)[3][3], F (&out)[3][3]) noexcept {
    F t[3][3];
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j)
        t[i][j] = r[i][0] * m[0][j] + r[i][1] * m[1][j] + r[i][2] * m[2][j];
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j)
        out[i][j] = t[i][0] * r[j][0] + t[i][1] * r[j][1] + t[i][2] * r[j][2];
  }
};

}  // namespace f6d::filter::detail
