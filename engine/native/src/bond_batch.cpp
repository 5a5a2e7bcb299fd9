// The vectorized bond batch (see bond_batch.h). Every line mirrors bond_step() in bond_kernel.h:
// same operations, same order, no contraction (-ffp-contract=off), so each lane's result is bit
// for bit bond_step()'s. CMake compiles this file twice: as bond_batch_base for baseline x86-64
// (and any other CPU) and, on x86-64, as bond_batch_avx512 with -march=x86-64-v4; bond_batch()
// picks the second when the CPU has AVX-512. Both give the same bits (IEEE add, mul, div and sqrt
// are correctly rounded whatever the vector width). This file must stay free of inline functions
// with external linkage (no <cmath> calls: builtins only), so the AVX-512 copy can never be
// linked in place of a baseline one. The <immintrin.h> intrinsics (AVX-512 build only) are
// always-inline builtins, so they do not break that rule.
//
// Layout for speed: bonds go in blocks of kBlock; the atoms' x, v, omega are first gathered into
// per-block arrays in bond order (hardware gathers in the AVX-512 build), then the arithmetic loop
// reads only contiguous data. Every value in that loop is 64 bits wide (alive and flag go through
// 64-bit per-block copies), so GCC vectorizes it 8 bonds per iteration: one byte-sized array in the
// loop makes it pick 64 bonds per iteration (8 zmm registers per value) and spill most of them.
#include "bond_batch.h"

#if defined(__AVX512F__)
#include <immintrin.h>
#endif

namespace rubble {

namespace {

constexpr int kBlock = 128;

template <bool kUniform, bool kDamping, bool kTension>
__attribute__((always_inline)) inline int batch_body(const BatchIn& in) {
  const int n = in.n;
  const int* __restrict ia = in.ia;
  const int* __restrict ib = in.ib;
  const double* __restrict X = in.x;
  const double* __restrict Vv = in.v;
  const double* __restrict Ww = in.w;
  const uint8_t* __restrict alive = in.alive;
  double* __restrict st = in.st;
  double* __restrict out = in.out;
  uint8_t* __restrict flag = in.flag;
  const long S = in.stride;
  const double* __restrict cst = in.cst;
  const double dt = in.dt;
  const double smax = in.sigma_max, tmax = in.tau_max;
  double u0[kNumBatchConst];
  for (int k = 0; k < kNumBatchConst; ++k) u0[k] = in.uc[k];
  long nflag = 0;

  // Blocks of kBlock bonds: first the atoms' x, v, omega are copied into contiguous per-block
  // arrays in bond order (a plain gather loop), then the arithmetic reads them as vectors. Splitting
  // the loads off keeps the arithmetic loop's register pressure down; the values are the same.
  alignas(64) double g[18][kBlock];
  // alive and flag as 64-bit per-block copies: a byte array in the arithmetic loop would make GCC
  // vectorize it 64 bonds at a time (8 vectors per value), which spills most of the registers.
  alignas(64) long live64[kBlock], flag64[kBlock];
  for (int b0 = 0; b0 < n; b0 += kBlock) {
  const int m = n - b0 < kBlock ? n - b0 : kBlock;
#if defined(__AVX512F__)
  // Hardware gathers (GCC emulates the loop below with scalar loads).
  for (int j = 0; j < m; j += 8) {
    const __mmask8 k = m - j >= 8 ? static_cast<__mmask8>(0xff) : static_cast<__mmask8>((1u << (m - j)) - 1u);
    const __m256i three = _mm256_set1_epi32(3);
    const __m256i a3 = _mm256_mullo_epi32(_mm256_maskz_loadu_epi32(k, ia + b0 + j), three);
    const __m256i b3 = _mm256_mullo_epi32(_mm256_maskz_loadu_epi32(k, ib + b0 + j), three);
    const __m512d z = _mm512_setzero_pd();
    const double* const base[3] = {X, Vv, Ww};
    for (int q = 0; q < 3; ++q) {
      const double* P = base[q];
      _mm512_store_pd(&g[6 * q + 0][j], _mm512_mask_i32gather_pd(z, k, a3, P, 8));
      _mm512_store_pd(&g[6 * q + 1][j], _mm512_mask_i32gather_pd(z, k, a3, P + 1, 8));
      _mm512_store_pd(&g[6 * q + 2][j], _mm512_mask_i32gather_pd(z, k, a3, P + 2, 8));
      _mm512_store_pd(&g[6 * q + 3][j], _mm512_mask_i32gather_pd(z, k, b3, P, 8));
      _mm512_store_pd(&g[6 * q + 4][j], _mm512_mask_i32gather_pd(z, k, b3, P + 1, 8));
      _mm512_store_pd(&g[6 * q + 5][j], _mm512_mask_i32gather_pd(z, k, b3, P + 2, 8));
    }
  }
#else
  for (int j = 0; j < m; ++j) {
    const int a3 = 3 * ia[b0 + j], b3 = 3 * ib[b0 + j];
    g[0][j] = X[a3]; g[1][j] = X[a3 + 1]; g[2][j] = X[a3 + 2];
    g[3][j] = X[b3]; g[4][j] = X[b3 + 1]; g[5][j] = X[b3 + 2];
    g[6][j] = Vv[a3]; g[7][j] = Vv[a3 + 1]; g[8][j] = Vv[a3 + 2];
    g[9][j] = Vv[b3]; g[10][j] = Vv[b3 + 1]; g[11][j] = Vv[b3 + 2];
    g[12][j] = Ww[a3]; g[13][j] = Ww[a3 + 1]; g[14][j] = Ww[a3 + 2];
    g[15][j] = Ww[b3]; g[16][j] = Ww[b3 + 1]; g[17][j] = Ww[b3 + 2];
  }
#endif
  for (int j = 0; j < m; ++j) live64[j] = alive[b0 + j] != 0;
#pragma omp simd reduction(+ : nflag)
  for (int j = 0; j < m; ++j) {
    const int b = b0 + j;
#define RUBBLE_C(f) (kUniform ? u0[f] : cst[(f) * S + b])
    const double xa0 = g[0][j], xa1 = g[1][j], xa2 = g[2][j];
    const double xb0 = g[3][j], xb1 = g[4][j], xb2 = g[5][j];
    const double va0 = g[6][j], va1 = g[7][j], va2 = g[8][j];
    const double vb0 = g[9][j], vb1 = g[10][j], vb2 = g[11][j];
    const double wa0 = g[12][j], wa1 = g[13][j], wa2 = g[14][j];
    const double wb0 = g[15][j], wb1 = g[16][j], wb2 = g[17][j];

    const double d0 = xb0 - xa0, d1 = xb1 - xa1, d2 = xb2 - xa2;
    const double L = __builtin_sqrt(d0 * d0 + d1 * d1 + d2 * d2);
    const double invL = 1.0 / L;
    const double n0 = d0 * invL, n1 = d1 * invL, n2 = d2 * invL;
    const double la = L * RUBBLE_C(kCLaFrac);
    const double aa0 = la * n0, aa1 = la * n1, aa2 = la * n2;
    const double ab0 = aa0 - d0, ab1 = aa1 - d1, ab2 = aa2 - d2;
    // cross(wa, arm_a), cross(wb, arm_b)
    const double wxa0 = wa1 * aa2 - wa2 * aa1, wxa1 = wa2 * aa0 - wa0 * aa2, wxa2 = wa0 * aa1 - wa1 * aa0;
    const double wxb0 = wb1 * ab2 - wb2 * ab1, wxb1 = wb2 * ab0 - wb0 * ab2, wxb2 = wb0 * ab1 - wb1 * ab0;
    const double V0 = (vb0 + wxb0) - (va0 + wxa0);
    const double V1 = (vb1 + wxb1) - (va1 + wxa1);
    const double V2 = (vb2 + wxb2) - (va2 + wxa2);
    const double W0 = wb0 - wa0, W1 = wb1 - wa1, W2 = wb2 - wa2;
    const double vn = V0 * n0 + V1 * n1 + V2 * n2;
    const double wn = W0 * n0 + W1 * n1 + W2 * n2;
    const double Vs0 = V0 - vn * n0, Vs1 = V1 - vn * n1, Vs2 = V2 - vn * n2;
    const double Ws0 = W0 - wn * n0, Ws1 = W1 - wn * n1, Ws2 = W2 - wn * n2;

    // cos_sin(): the series branch; |phi| >= 1e-2 is flagged.
    const double phi = 0.5 * ((wa0 * n0 + wa1 * n1 + wa2 * n2) + (wb0 * n0 + wb1 * n1 + wb2 * n2)) * dt;
    const double p2 = phi * phi;
    const double cs = 1.0 - p2 * (0.5 - p2 * (1.0 / 24.0 - p2 / 720.0));
    const double sn = phi * (1.0 - p2 * (1.0 / 6.0 - p2 * (1.0 / 120.0 - p2 / 5040.0)));
    long rare = !(__builtin_fabs(phi) < 1e-2);

    const double fn_old = st[0 * S + b], mt_old = st[4 * S + b];
    const double fs0 = st[1 * S + b], fs1 = st[2 * S + b], fs2 = st[3 * S + b];
    const double mb0 = st[5 * S + b], mb1 = st[6 * S + b], mb2 = st[7 * S + b];

    // carry(fs): the series branch of the length restoration; t >= 1e-4 is flagged.
    double F0, F1, F2;
    {
      const double mag2 = fs0 * fs0 + fs1 * fs1 + fs2 * fs2;
      const double un = fs0 * n0 + fs1 * n1 + fs2 * n2;
      double q0 = fs0 - un * n0, q1 = fs1 - un * n1, q2 = fs2 - un * n2;
      const double t = un * un / mag2;
      rare |= (mag2 != 0.0) & (un != 0.0) & !(t < 1e-4);
      // un == 0 gives t == 0 and k == 1 exactly, so scaling by k then matches bond_step()'s skip.
      const double k = 1.0 + t * (0.5 + t * (0.375 + t * 0.3125));
      q0 *= k;
      q1 *= k;
      q2 *= k;
      const double r0 = n1 * q2 - n2 * q1, r1 = n2 * q0 - n0 * q2, r2 = n0 * q1 - n1 * q0;
      const bool zero = mag2 == 0.0;
      F0 = zero ? fs0 : cs * q0 + sn * r0;
      F1 = zero ? fs1 : cs * q1 + sn * r1;
      F2 = zero ? fs2 : cs * q2 + sn * r2;
    }
    double M0, M1, M2;
    {
      const double mag2 = mb0 * mb0 + mb1 * mb1 + mb2 * mb2;
      const double un = mb0 * n0 + mb1 * n1 + mb2 * n2;
      double q0 = mb0 - un * n0, q1 = mb1 - un * n1, q2 = mb2 - un * n2;
      const double t = un * un / mag2;
      rare |= (mag2 != 0.0) & (un != 0.0) & !(t < 1e-4);
      const double k = 1.0 + t * (0.5 + t * (0.375 + t * 0.3125));
      q0 *= k;
      q1 *= k;
      q2 *= k;
      const double r0 = n1 * q2 - n2 * q1, r1 = n2 * q0 - n0 * q2, r2 = n0 * q1 - n1 * q0;
      const bool zero = mag2 == 0.0;
      M0 = zero ? mb0 : cs * q0 + sn * r0;
      M1 = zero ? mb1 : cs * q1 + sn * r1;
      M2 = zero ? mb2 : cs * q2 + sn * r2;
    }
    const double ktA = RUBBLE_C(kCKtAdt), knI = RUBBLE_C(kCKnIdt);
    const double fn = fn_old + RUBBLE_C(kCKnAdt) * vn;
    const double mt = mt_old + RUBBLE_C(kCKtJdt) * wn;
    F0 += ktA * Vs0;
    F1 += ktA * Vs1;
    F2 += ktA * Vs2;
    M0 += knI * Ws0;
    M1 += knI * Ws1;
    M2 += knI * Ws2;

    // bond_step()'s gate to the exact stresses (reference eqs. 2, 3): the 1-norm bound, the same
    // expressions. A bond under it cannot break in bond_step(); one at or above it is flagged and
    // bond_step() computes the exact stresses and decides (two square roots saved per bond).
    const double fn_term = kTension ? fn : __builtin_fabs(fn);
    const double mt_term = __builtin_fabs(mt) * RUBBLE_C(kCROverJ);
    const double fsn1 = __builtin_fabs(F0) + __builtin_fabs(F1) + __builtin_fabs(F2);
    const double mbn1 = __builtin_fabs(M0) + __builtin_fabs(M1) + __builtin_fabs(M2);
    const double sigma_bound = fn_term * RUBBLE_C(kCInvArea) + mbn1 * RUBBLE_C(kCROverI);
    const double tau_bound = fsn1 * RUBBLE_C(kCInvArea) + mt_term;
    rare |= (sigma_bound >= smax) | (tau_bound >= tmax) | (L > RUBBLE_C(kCLenFlag));

    const long live = live64[j];
    const long fl = live & rare;
    const bool keep = (live & (rare ^ 1)) != 0;
    flag64[j] = fl;
    nflag += fl;
    st[0 * S + b] = keep ? fn : fn_old;
    st[1 * S + b] = keep ? F0 : fs0;
    st[2 * S + b] = keep ? F1 : fs1;
    st[3 * S + b] = keep ? F2 : fs2;
    st[4 * S + b] = keep ? mt : mt_old;
    st[5 * S + b] = keep ? M0 : mb0;
    st[6 * S + b] = keep ? M1 : mb1;
    st[7 * S + b] = keep ? M2 : mb2;

    // Loads: F = Fn n + Fs, M = Mt n + Mb (+ damping); moments of F about each centre.
    double G0 = fn * n0 + F0, G1 = fn * n1 + F1, G2 = fn * n2 + F2;
    double H0 = mt * n0 + M0, H1 = mt * n1 + M1, H2 = mt * n2 + M2;
    if (kDamping) {
      const double cn = RUBBLE_C(kCCn), csd = RUBBLE_C(kCCs), ct = RUBBLE_C(kCCt), cb = RUBBLE_C(kCCb);
      G0 += cn * vn * n0 + csd * Vs0;
      G1 += cn * vn * n1 + csd * Vs1;
      G2 += cn * vn * n2 + csd * Vs2;
      H0 += ct * wn * n0 + cb * Ws0;
      H1 += ct * wn * n1 + cb * Ws1;
      H2 += ct * wn * n2 + cb * Ws2;
    }
    const double ta0 = aa1 * G2 - aa2 * G1, ta1 = aa2 * G0 - aa0 * G2, ta2 = aa0 * G1 - aa1 * G0;
    const double tb0 = G1 * ab2 - G2 * ab1, tb1 = G2 * ab0 - G0 * ab2, tb2 = G0 * ab1 - G1 * ab0;
    out[0 * S + b] = G0;
    out[1 * S + b] = G1;
    out[2 * S + b] = G2;
    out[3 * S + b] = ta0 + H0;
    out[4 * S + b] = ta1 + H1;
    out[5 * S + b] = ta2 + H2;
    out[6 * S + b] = tb0 - H0;
    out[7 * S + b] = tb1 - H1;
    out[8 * S + b] = tb2 - H2;
#undef RUBBLE_C
  }
  for (int j = 0; j < m; ++j) flag[b0 + j] = static_cast<uint8_t>(flag64[j]);
  }
  return static_cast<int>(nflag);
}

}  // namespace

#ifndef RUBBLE_BATCH_FN
#define RUBBLE_BATCH_FN bond_batch_base
#endif

int RUBBLE_BATCH_FN(const BatchIn& in, bool uniform, bool damping) {
  if (in.tension_only) {
    if (uniform) return damping ? batch_body<true, true, true>(in) : batch_body<true, false, true>(in);
    return damping ? batch_body<false, true, true>(in) : batch_body<false, false, true>(in);
  }
  if (uniform) return damping ? batch_body<true, true, false>(in) : batch_body<true, false, false>(in);
  return damping ? batch_body<false, true, false>(in) : batch_body<false, false, false>(in);
}

}  // namespace rubble
