// The vectorized bond batch (see bond_batch.h): bond_step()'s arithmetic (bond_kernel.h) with
// increment on, for every bond of the list, written so GCC vectorizes it (8 bonds at a time with
// AVX-512, 4 with AVX2; twice as many in mixed precision).
//
// Two precisions (BatchIn::mixed); in both the bond state is double. In double everything is
// double and the new state is computed as bond_step() computes it (u' = k (cs q + sn (n x q)) +
// the stiffness term, for the carried shear force and bending moment). In mixed the new state is
// the old one plus a change, du = -un n + (k cs - 1) q + k sn (n x q) + (stiffness term), and the
// geometry (axis, lengths, relative velocities), the increments and the loads are single
// precision: xb - xa, vb - va, wb - wa and wa + wb are taken in double and rounded after, the
// state is rounded to single only to form the (small) increments and the loads, and the new state
// is the double old state plus the single increment. The rounding of the increments (a relative
// 6e-8 of each) does not accumulate in the state as a rounded state would; the loads applied to
// the atoms carry a relative 6e-8 (LAMMPS' GPU package calls this split "mixed" too). On AMD Zen 1
// the 1-layer bench's batch takes 27 % less time in mixed (docs/native.md).
//
// It is not bond_step()'s bit pattern: it contracts a * b + c into fused multiply-adds (explicit
// __builtin_fma where the build has FMA; the file is still compiled with -ffp-contract=off, so the
// compiler never contracts on its own), replaces the divisions and the square root by Newton
// iterations (rsqrt_r, rcp_r; double only, not in the AVX2 build), folds the length restoration
// into the rotation and computes the moments about the centres from G x n. In double each result
// is within a few ulp of bond_step()'s (bond-kernel-test checks 1e-12 relative), in mixed within
// a few single-precision ulp (1e-6). What matters for parallel runs is that every bond gets the
// same bits wherever it is computed: every lane, vector or scalar remainder, executes the same
// operations (no contraction by the compiler, no library calls, no reassociation), so a bond's
// result depends only on its inputs, not on its position in the list or on the rank. Serial and
// MPI runs therefore stay bit for bit identical, in both precisions.
//
// CMake compiles this file up to three times: as bond_batch_base for baseline x86-64 (and any
// other CPU; no FMA there: a * b + c is rounded twice) and, on x86-64, as bond_batch_avx2
// (-march=x86-64-v3, with the divider instead of the Newton steps) and bond_batch_avx512
// (-march=x86-64-v4); bond_batch() picks the widest the CPU has. The builds differ in the last bits
// (FMA, divider), so one machine must run the same build on all ranks, which it does.
// This file must stay free of inline functions with external linkage (no <cmath> calls: builtins
// only), so one build's copy can never be linked in place of another's. The <immintrin.h>
// intrinsics (AVX2 and AVX-512 builds only) are always-inline builtins, so they do not break that rule.
//
// Layout for speed: bonds go in blocks of kBlock; what the arithmetic needs of the atoms (the
// differences xb - xa and vb - va, and omega of both; in mixed wb - wa and wa + wb) is first
// gathered into per-block arrays in bond order (hardware gathers in the AVX-512 build), then the
// arithmetic loop reads only contiguous data. Every per-bond value in that loop is as wide as the
// arithmetic (alive and flag
// go through per-block copies of that width), so GCC vectorizes it at one width: one byte-sized
// array in the loop makes it pick 64 bonds per iteration (8 registers per value) and spill most.
#include "bond_batch.h"
#include "contact_batch.h"
#include "contact_block.h"

#ifndef RUBBLE_BATCH_FN
#define RUBBLE_BATCH_FN bond_batch_base
#define RUBBLE_CONTACT_BLOCK_FN contact_block_base
#endif

#include <type_traits>

#if defined(__AVX512F__) || defined(__AVX2__)
#include <immintrin.h>
#endif

namespace rubble {

namespace {

constexpr int kBlock = 128;

// a * b + c with one rounding where the build has FMA (x86-64-v3, v4), else two; a * b - c likewise.
__attribute__((always_inline)) inline double fma_r(double a, double b, double c) {
#if defined(__FMA__)
  return __builtin_fma(a, b, c);
#else
  return a * b + c;
#endif
}
__attribute__((always_inline)) inline float fma_r(float a, float b, float c) {
#if defined(__FMA__)
  return __builtin_fmaf(a, b, c);
#else
  return a * b + c;
#endif
}
#define FMA(a, b, c) fma_r((a), (b), (c))
#define FMS(a, b, c) fma_r((a), (b), -(c))

// What differs between the precisions. Mask: an integer as wide as the arithmetic (alive, flags).
// kTiny is added to |u|^2 before its reciprocal: keeps rcp_r() in its range (a zero vector then
// gives t = 0 and stays zero, as in bond_step()); it changes nothing for |u|^2 above about 1e-284
// (double) or 1e-30 (single: |u| above 1e-15 N or N m). kGateMargin: the strengths are lowered by
// this relative amount for the gate to bond_step() (below), well above the rounding of the gate's
// own expressions.
template <typename R>
struct Precision;
template <>
struct Precision<double> {
  using Mask = long;
  static constexpr double kTiny = 1e-300;
  static constexpr double kGateMargin = 1e-9;
};
template <>
struct Precision<float> {
  using Mask = int;
  static constexpr float kTiny = 1e-37f;
  static constexpr double kGateMargin = 1e-5;
};

// 1/sqrt(x) and 1/x for normal positive x, without the divider (double): a starting guess from
// the bits of x, then Newton steps (4 each: from 3.4 % and 12 % to a few ulp). Plain arithmetic on
// every lane, so the compiler vectorizes them and every lane (vector or scalar tail) gets the same
// bits. With RUBBLE_BATCH_HW_DIV (the AVX2 build) they are the divider's correctly rounded sqrt and
// division instead, equally the same bits on every lane: on AMD Zen 1 the divider is the quicker
// (the Newton steps are one long chain of dependent operations in a loop body that already fills
// the out-of-order window). In single precision the divider is quick everywhere.
__attribute__((always_inline)) inline double rsqrt_r(double x) {
#if defined(RUBBLE_BATCH_HW_DIV)
  return 1.0 / __builtin_sqrt(x);
#else
  const double y0 = __builtin_bit_cast(double,
                                       INT64_C(0x5fe6eb50c7b537a9) - (__builtin_bit_cast(int64_t, x) >> 1));
  const double hx = 0.5 * x;
  double y = y0;
  y = FMA(y, FMA(-hx * y, y, 0.5), y);
  y = FMA(y, FMA(-hx * y, y, 0.5), y);
  y = FMA(y, FMA(-hx * y, y, 0.5), y);
  y = FMA(y, FMA(-hx * y, y, 0.5), y);
  return y;
#endif
}
__attribute__((always_inline)) inline double rcp_r(double x) {
#if defined(RUBBLE_BATCH_HW_DIV)
  return 1.0 / x;
#else
  double y = __builtin_bit_cast(double, INT64_C(0x7fde623822835eed) - __builtin_bit_cast(int64_t, x));
  y = FMA(y, FMA(-x, y, 1.0), y);
  y = FMA(y, FMA(-x, y, 1.0), y);
  y = FMA(y, FMA(-x, y, 1.0), y);
  y = FMA(y, FMA(-x, y, 1.0), y);
  return y;
#endif
}
__attribute__((always_inline)) inline float rsqrt_r(float x) { return 1.0f / __builtin_sqrtf(x); }
// a / b: a * (1/b) in double (the Newton reciprocal), the divider in single.
__attribute__((always_inline)) inline double ratio_r(double a, double b) { return a * rcp_r(b); }
__attribute__((always_inline)) inline float ratio_r(float a, float b) { return a / b; }
__attribute__((always_inline)) inline double abs_r(double x) { return __builtin_fabs(x); }
__attribute__((always_inline)) inline float abs_r(float x) { return __builtin_fabsf(x); }

template <typename R, bool kIncrement, bool kUniform, bool kDamping, bool kTension>
__attribute__((always_inline)) inline int batch_body(const BatchIn& in) {
  using Mask = typename Precision<R>::Mask;
  constexpr bool kMixed = std::is_same_v<R, float>;
  constexpr R kTiny = Precision<R>::kTiny;
  const int n = in.n;
  const int* __restrict ia = in.ia;
  const int* __restrict ib = in.ib;
  const double* __restrict X = in.x;
  const double* __restrict Vv = in.v;
  const double* __restrict Ww = in.w;
  const uint8_t* __restrict alive = in.alive;
  double* __restrict st = in.st;
  R* __restrict out;
  if constexpr (kMixed) out = in.out_f;
  else out = in.out;
  int* __restrict flagged = in.flagged;
  const long S = in.stride;
  const double* __restrict cst = in.cst;
  const R smax = static_cast<R>(in.sigma_max * (1.0 - Precision<R>::kGateMargin));
  const R tmax = static_cast<R>(in.tau_max * (1.0 - Precision<R>::kGateMargin));
  const R hdt = static_cast<R>(0.5 * in.dt);
  [[maybe_unused]] const R la = static_cast<R>(in.lookahead);  // the break test's look-ahead (bond_kernel.h)
  R u0[kNumBatchConst];
  for (int k = 0; k < kNumBatchConst; ++k) u0[k] = static_cast<R>(in.uc[k]);
  int nflagged = 0;

  // Blocks of kBlock bonds: first d = xb - xa, dv = vb - va, wa and wb (mixed: wb - wa, wa + wb)
  // are copied into contiguous per-block arrays in bond order (a plain gather loop), then the
  // arithmetic reads them as vectors.
  // Splitting the loads off keeps the arithmetic loop's register pressure down; taking the
  // differences there (in double, before any rounding to single), 12 values per bond are stored
  // instead of 18.
  alignas(64) R g[12][kBlock];
  alignas(64) Mask live64[kBlock], flag64[kBlock];
  for (int b0 = 0; b0 < n; b0 += kBlock) {
  const int m = n - b0 < kBlock ? n - b0 : kBlock;
#if defined(__AVX512F__)
  if (in.hw_gather) {
  // Hardware gathers (GCC emulates the plain loop below with scalar loads).
  auto put = [](R* to, __m512d v) {
    // (the unmasked _mm512_cvtpd_ps trips -Wmaybe-uninitialized in GCC 12)
    if constexpr (kMixed) _mm256_store_ps(to, _mm512_maskz_cvtpd_ps(0xff, v));
    else _mm512_store_pd(to, v);
  };
  for (int j = 0; j < m; j += 8) {
    const __mmask8 k = m - j >= 8 ? static_cast<__mmask8>(0xff) : static_cast<__mmask8>((1u << (m - j)) - 1u);
    const __m256i three = _mm256_set1_epi32(3);
    const __m256i a3 = _mm256_mullo_epi32(_mm256_maskz_loadu_epi32(k, ia + b0 + j), three);
    const __m256i b3 = _mm256_mullo_epi32(_mm256_maskz_loadu_epi32(k, ib + b0 + j), three);
    const __m512d z = _mm512_setzero_pd();
    const __m128i al = _mm_maskz_loadu_epi8(k, alive + b0 + j);
    if constexpr (kMixed)
      _mm256_store_si256(reinterpret_cast<__m256i*>(&live64[j]), _mm256_maskz_cvtepu8_epi32(k, al));
    else
      _mm512_store_si512(&live64[j], _mm512_maskz_cvtepu8_epi64(k, al));
    for (int q = 0; q < 2; ++q) {  // d = xb - xa, dv = vb - va
      const double* P = q ? Vv : X;
      for (int c = 0; c < 3; ++c)
        put(&g[3 * q + c][j], _mm512_sub_pd(_mm512_mask_i32gather_pd(z, k, b3, P + c, 8),
                                            _mm512_mask_i32gather_pd(z, k, a3, P + c, 8)));
    }
    for (int c = 0; c < 3; ++c) {  // wa, wb (mixed: wb - wa, wa + wb)
      const __m512d wa = _mm512_mask_i32gather_pd(z, k, a3, Ww + c, 8);
      const __m512d wb = _mm512_mask_i32gather_pd(z, k, b3, Ww + c, 8);
      put(&g[6 + c][j], kMixed ? _mm512_sub_pd(wb, wa) : wa);
      put(&g[9 + c][j], kMixed ? _mm512_add_pd(wa, wb) : wb);
    }
  }
  } else
#endif
  {
  int j0 = 0;
#if defined(__AVX2__) && !defined(__AVX512F__)
  // AVX2 build: 4 bonds at a time, each atom's (x, y) as one 128-bit load, z by halves, put
  // in bond order by unpacking; a quarter of the scalar loop's store instructions, half its store
  // uops on Zen 1 (a 256-bit store costs two 128-bit ones there, a scalar store one). The same
  // values as the loop below.
  for (; j0 + 4 <= m; j0 += 4) {
    const int* A = ia + b0 + j0;
    const int* B = ib + b0 + j0;
    // The (x, y) pair and z of bonds j0..j0+3 as two 256-bit rows and a 128-bit pair each.
    auto rows = [](const double* P, const int* idx, __m256d& r02, __m256d& r13, __m256d& zz) {
      const double* p0 = P + 3 * idx[0];
      const double* p1 = P + 3 * idx[1];
      const double* p2 = P + 3 * idx[2];
      const double* p3 = P + 3 * idx[3];
      r02 = _mm256_insertf128_pd(_mm256_castpd128_pd256(_mm_loadu_pd(p0)), _mm_loadu_pd(p2), 1);
      r13 = _mm256_insertf128_pd(_mm256_castpd128_pd256(_mm_loadu_pd(p1)), _mm_loadu_pd(p3), 1);
      const __m128d z01 = _mm_loadh_pd(_mm_load_sd(p0 + 2), p1 + 2);
      const __m128d z23 = _mm_loadh_pd(_mm_load_sd(p2 + 2), p3 + 2);
      zz = _mm256_insertf128_pd(_mm256_castpd128_pd256(z01), z23, 1);
    };
    auto put1 = [](R* to, __m256d v) {
      if constexpr (kMixed) _mm_store_ps(to, _mm256_cvtpd_ps(v));
      else _mm256_store_pd(to, v);
    };
    auto put = [j0, put1](R* out3, __m256d r02, __m256d r13, __m256d zz) {
      put1(out3 + j0, _mm256_unpacklo_pd(r02, r13));
      put1(out3 + kBlock + j0, _mm256_unpackhi_pd(r02, r13));
      put1(out3 + 2 * kBlock + j0, zz);
    };
    __m256d a02, a13, az, b02, b13, bz;
    for (int q = 0; q < 2; ++q) {  // d = xb - xa, dv = vb - va
      const double* P = q ? Vv : X;
      rows(P, A, a02, a13, az);
      rows(P, B, b02, b13, bz);
      put(&g[3 * q][0], _mm256_sub_pd(b02, a02), _mm256_sub_pd(b13, a13), _mm256_sub_pd(bz, az));
    }
    rows(Ww, A, a02, a13, az);
    rows(Ww, B, b02, b13, bz);
    if constexpr (kMixed) {  // wb - wa, wa + wb
      put(&g[6][0], _mm256_sub_pd(b02, a02), _mm256_sub_pd(b13, a13), _mm256_sub_pd(bz, az));
      put(&g[9][0], _mm256_add_pd(a02, b02), _mm256_add_pd(a13, b13), _mm256_add_pd(az, bz));
    } else {  // wa, wb
      put(&g[6][0], a02, a13, az);
      put(&g[9][0], b02, b13, bz);
    }
  }
#endif
  for (int j = j0; j < m; ++j) {
    const int a3 = 3 * ia[b0 + j], b3 = 3 * ib[b0 + j];
    for (int c = 0; c < 3; ++c) {
      g[c][j] = static_cast<R>(X[b3 + c] - X[a3 + c]);
      g[3 + c][j] = static_cast<R>(Vv[b3 + c] - Vv[a3 + c]);
      g[6 + c][j] = static_cast<R>(kMixed ? Ww[b3 + c] - Ww[a3 + c] : Ww[a3 + c]);
      g[9 + c][j] = static_cast<R>(kMixed ? Ww[a3 + c] + Ww[b3 + c] : Ww[b3 + c]);
    }
  }
  for (int j = 0; j < m; ++j) live64[j] = alive[b0 + j] != 0;
  }
  Mask nflag = 0;
#pragma omp simd reduction(+ : nflag)
  for (int j = 0; j < m; ++j) {
    const int b = b0 + j;
#define RUBBLE_C(f) (kUniform ? u0[f] : static_cast<R>(cst[(f) * S + b]))
    const R d0 = g[0][j], d1 = g[1][j], d2 = g[2][j];
    const R dv0 = g[3][j], dv1 = g[4][j], dv2 = g[5][j];
    // Double: wa, wb. Mixed: W = wb - wa and their sum, formed in double (the spins of two
    // neighbours are close: their difference rounded from single ones would lose digits).
    const R g6 = g[6][j], g7 = g[7][j], g8 = g[8][j];
    const R g9 = g[9][j], g10 = g[10][j], g11 = g[11][j];

    const R dd = FMA(d0, d0, FMA(d1, d1, d2 * d2));
    const R invL = rsqrt_r(dd);
    const R L = dd * invL;
    const R n0 = d0 * invL, n1 = d1 * invL, n2 = d2 * invL;
    const R la = L * RUBBLE_C(kCLaFrac);
    const R lb = la - L;
    // Relative velocity at the bond's centre, V = (vb + wb x arm_b) - (va + wa x arm_a) with
    // arm_a = la n, arm_b = lb n: written as (vb - va) + (lb wb - la wa) x n, 12 multiplies in place
    // of 15 and half the additions (the 1-layer bench's batch took 5 % less time on Zen 1).
    // In mixed lb wb - la wa = (la + lb)/2 W - L/2 (wa + wb).
    R s0, s1, s2, W0, W1, W2, ws0, ws1, ws2;  // ws: wa + wb
    if constexpr (kMixed) {
      W0 = g6, W1 = g7, W2 = g8;
      ws0 = g9, ws1 = g10, ws2 = g11;
      const R lp = R(0.5) * (la + lb), lm = R(-0.5) * L;
      s0 = FMA(lp, W0, lm * ws0), s1 = FMA(lp, W1, lm * ws1), s2 = FMA(lp, W2, lm * ws2);
    } else {
      const R wa0 = g6, wa1 = g7, wa2 = g8, wb0 = g9, wb1 = g10, wb2 = g11;
      s0 = FMS(lb, wb0, la * wa0), s1 = FMS(lb, wb1, la * wa1), s2 = FMS(lb, wb2, la * wa2);
      W0 = wb0 - wa0, W1 = wb1 - wa1, W2 = wb2 - wa2;
      ws0 = wa0 + wb0, ws1 = wa1 + wb1, ws2 = wa2 + wb2;
    }
    const R V0 = dv0 + FMS(s1, n2, s2 * n1);
    const R V1 = dv1 + FMS(s2, n0, s0 * n2);
    const R V2 = dv2 + FMS(s0, n1, s1 * n0);
    const R vn = FMA(V0, n0, FMA(V1, n1, V2 * n2));
    const R wn = FMA(W0, n0, FMA(W1, n1, W2 * n2));
    const R Vs0 = FMA(-vn, n0, V0), Vs1 = FMA(-vn, n1, V1), Vs2 = FMA(-vn, n2, V2);
    const R Ws0 = FMA(-wn, n0, W0), Ws1 = FMA(-wn, n1, W1), Ws2 = FMA(-wn, n2, W2);

    // The spin angle (mean spin about the axis times dt), its cosine (less 1 in mixed) and sine
    // by the series; |phi| >= 1e-2 is flagged.
    const R phi = FMA(ws0, n0, FMA(ws1, n1, ws2 * n2)) * hdt;
    const R p2 = phi * phi;
    const R cpoly = FMA(p2, FMA(p2, R(-1.0 / 720.0), R(1.0 / 24.0)), R(-0.5));
    const R sn = phi * FMA(p2, FMA(p2, FMA(p2, R(-1.0 / 5040.0), R(1.0 / 120.0)), R(-1.0 / 6.0)), R(1.0));
    Mask rare = !(abs_r(phi) < R(1e-2));

    const double fn_old = st[0 * S + b], mt_old = st[4 * S + b];
    const double fs0 = st[1 * S + b], fs1 = st[2 * S + b], fs2 = st[3 * S + b];
    const double mb0 = st[5 * S + b], mb1 = st[6 * S + b], mb2 = st[7 * S + b];

    // carry(): project into the plane normal to n, restore the length (k = 1/sqrt(1 - t) by its
    // series, t = un^2/|u|^2; t >= 1e-4 and a vector too small for ratio_r() are flagged), rotate
    // by the spin angle: u' = k cs q + k sn (n x q), q = u - un n; then the stiffness term.
    // Double: u' itself, the new state n*. Mixed: its change from the rounded u, u' - u = -un n +
    // (k cs - 1) q + k sn (n x q) + ..., in single with its sign flipped, d* (see below for why:
    // the same bits as the change, negated, at no cost), later added to the double u.
    double nF0, nF1, nF2, nM0, nM1, nM2, nfn, nmt;
    R dF0, dF1, dF2, dM0, dM1, dM2, dfn, dmt;
#define RUBBLE_CARRY(u0, u1, u2, coef, e0, e1, e2, o0, o1, o2, c0, c1, c2)                       \
  {                                                                                                \
    const R x0 = static_cast<R>(u0), x1 = static_cast<R>(u1), x2 = static_cast<R>(u2);            \
    const R mag2 = FMA(x0, x0, FMA(x1, x1, x2 * x2));                                              \
    const R un = FMA(x0, n0, FMA(x1, n1, x2 * n2));                                                \
    const R q0 = FMA(-un, n0, x0), q1 = FMA(-un, n1, x1), q2 = FMA(-un, n2, x2);                   \
    const R t = ratio_r(un * un, mag2 + kTiny);                                                    \
    rare |= !(t < R(1e-4));                                                                        \
    const R r0 = FMS(n1, q2, n2 * q1), r1 = FMS(n2, q0, n0 * q2), r2 = FMS(n0, q1, n1 * q0);       \
    const R kk = coef;                                                                             \
    if constexpr (!kMixed) {                                                                       \
      const R k = FMA(t, FMA(t, FMA(t, 0.3125, 0.375), 0.5), 1.0);                                 \
      const R kc = k * FMA(p2, cpoly, 1.0), ks = k * sn;                                           \
      o0 = FMA(kk, e0, FMA(kc, q0, ks * r0));                                                      \
      o1 = FMA(kk, e1, FMA(kc, q1, ks * r1));                                                      \
      o2 = FMA(kk, e2, FMA(kc, q2, ks * r2));                                                      \
    } else {                                                                                       \
      const R k1 = t * FMA(t, FMA(t, R(0.3125), R(0.375)), R(0.5));                                \
      const R cm1 = p2 * cpoly;                                                                    \
      const R kc1 = FMA(k1, cm1, k1 + cm1), ks = FMA(k1, sn, sn);                                  \
      c0 = FMA(-kk, e0, FMA(-kc1, q0, FMA(-ks, r0, un * n0)));                                     \
      c1 = FMA(-kk, e1, FMA(-kc1, q1, FMA(-ks, r1, un * n1)));                                     \
      c2 = FMA(-kk, e2, FMA(-kc1, q2, FMA(-ks, r2, un * n2)));                                     \
    }                                                                                              \
  }
    RUBBLE_CARRY(fs0, fs1, fs2, RUBBLE_C(kCKtAdt), Vs0, Vs1, Vs2, nF0, nF1, nF2, dF0, dF1, dF2)
    RUBBLE_CARRY(mb0, mb1, mb2, RUBBLE_C(kCKnIdt), Ws0, Ws1, Ws2, nM0, nM1, nM2, dM0, dM1, dM2)
#undef RUBBLE_CARRY
    if constexpr (!kMixed) {
      nfn = FMA(RUBBLE_C(kCKnAdt), vn, fn_old);
      nmt = FMA(RUBBLE_C(kCKtJdt), wn, mt_old);
    } else {
      dfn = -RUBBLE_C(kCKnAdt) * vn;
      dmt = -RUBBLE_C(kCKtJdt) * wn;
    }

    // The state the loads come from: the new one after an increment, the stored one without;
    // in mixed rounded to single (a set-up call after a restart computes them from the stored
    // state: a resumed run gets the same forces bit for bit).
    R fn, F0, F1, F2, mt, M0, M1, M2;
#define RUBBLE_LOADS_FROM(fn_, f0_, f1_, f2_, mt_, m0_, m1_, m2_) \
  fn = static_cast<R>(fn_);                                       \
  F0 = static_cast<R>(f0_);                                       \
  F1 = static_cast<R>(f1_);                                       \
  F2 = static_cast<R>(f2_);                                       \
  mt = static_cast<R>(mt_);                                       \
  M0 = static_cast<R>(m0_);                                       \
  M1 = static_cast<R>(m1_);                                       \
  M2 = static_cast<R>(m2_);
    if (!kIncrement) {
      // Loads of the stored state as it is (the driver's set-up calls, and bonds that
      // bond_step() advanced): the same expressions below as after an increment.
      RUBBLE_LOADS_FROM(fn_old, fs0, fs1, fs2, mt_old, mb0, mb1, mb2)
    } else {
      // The gate to bond_step()'s exact stresses (reference eqs. 2, 3): the 1-norm bound, never
      // below the 2-norms, against the strengths lowered by kGateMargin (smax, tmax), so a bond
      // the batch does not flag cannot break in bond_step() whatever the last bits of its state
      // (in mixed: of the state, of its rounding to single and of the gate's own sums). Like
      // bond_step()'s test it is taken on the state `la` of this step's stiffness increment ahead.
#define RUBBLE_AHEAD(x_, coef_, e_) FMA(la * (coef_), e_, x_)
#define RUBBLE_GATE(fn_, f0_, f1_, f2_, mt_, m0_, m1_, m2_)                                          \
  {                                                                                                \
    const R fn_term = kTension ? (fn_) : abs_r(fn_);                                               \
    const R fsn1 = abs_r(f0_) + abs_r(f1_) + abs_r(f2_);                                           \
    const R mbn1 = abs_r(m0_) + abs_r(m1_) + abs_r(m2_);                                           \
    const R sigma_bound = FMA(fn_term, RUBBLE_C(kCInvArea), mbn1 * RUBBLE_C(kCROverI));            \
    const R tau_bound = FMA(fsn1, RUBBLE_C(kCInvArea), abs_r(mt_) * RUBBLE_C(kCROverJ));           \
    rare |= (sigma_bound >= smax) | (tau_bound >= tmax) | (L > RUBBLE_C(kCLenFlag));               \
  }
      const Mask live = live64[j];
      if constexpr (!kMixed) {
        RUBBLE_GATE(RUBBLE_AHEAD(nfn, RUBBLE_C(kCKnAdt), vn), RUBBLE_AHEAD(nF0, RUBBLE_C(kCKtAdt), Vs0),
                    RUBBLE_AHEAD(nF1, RUBBLE_C(kCKtAdt), Vs1), RUBBLE_AHEAD(nF2, RUBBLE_C(kCKtAdt), Vs2),
                    RUBBLE_AHEAD(nmt, RUBBLE_C(kCKtJdt), wn), RUBBLE_AHEAD(nM0, RUBBLE_C(kCKnIdt), Ws0),
                    RUBBLE_AHEAD(nM1, RUBBLE_C(kCKnIdt), Ws1), RUBBLE_AHEAD(nM2, RUBBLE_C(kCKnIdt), Ws2))
        const Mask fl = live & rare;
#if defined(__AVX2__) && !defined(__AVX512F__)
        // AVX2 build: all bits set where the bond takes its new state, else none; the state is
        // picked bit by bit and stored whole. Written as keep ? new : old, GCC makes AVX2 masked
        // stores of it (vmaskmovpd), slow microcode on AMD Zen 1: the batch took 5 % longer there.
        // AVX-512 masked stores are cheap, and in the scalar baseline build the bit picking took
        // 10 % longer than the select. The same bits either way.
        const long keep = -(live & (rare ^ 1));
#define RUBBLE_PICK(a, b) \
  __builtin_bit_cast(double, (__builtin_bit_cast(long, (a)) & keep) | (__builtin_bit_cast(long, (b)) & ~keep))
#else
        const bool keep = (live & (rare ^ 1)) != 0;
#define RUBBLE_PICK(a, b) (keep ? (a) : (b))
#endif
        flag64[j] = fl;
        nflag += fl;
        st[0 * S + b] = RUBBLE_PICK(nfn, fn_old);
        st[1 * S + b] = RUBBLE_PICK(nF0, fs0);
        st[2 * S + b] = RUBBLE_PICK(nF1, fs1);
        st[3 * S + b] = RUBBLE_PICK(nF2, fs2);
        st[4 * S + b] = RUBBLE_PICK(nmt, mt_old);
        st[5 * S + b] = RUBBLE_PICK(nM0, mb0);
        st[6 * S + b] = RUBBLE_PICK(nM1, mb1);
        st[7 * S + b] = RUBBLE_PICK(nM2, mb2);
#undef RUBBLE_PICK
      } else {
        // Mixed: the gate on the rounded old state plus the change (within a single-precision
        // ulp or two of the new state rounded); then the flipped change, or +0 where the bond
        // keeps its state, is subtracted from the double state: x - (-c) = x + c, and x - (+0) = x
        // for every x, -0 too. Masking the 32-bit changes costs a third of picking the 64-bit
        // state.
        RUBBLE_GATE(RUBBLE_AHEAD(static_cast<R>(fn_old) - dfn, RUBBLE_C(kCKnAdt), vn),
                    RUBBLE_AHEAD(static_cast<R>(fs0) - dF0, RUBBLE_C(kCKtAdt), Vs0),
                    RUBBLE_AHEAD(static_cast<R>(fs1) - dF1, RUBBLE_C(kCKtAdt), Vs1),
                    RUBBLE_AHEAD(static_cast<R>(fs2) - dF2, RUBBLE_C(kCKtAdt), Vs2),
                    RUBBLE_AHEAD(static_cast<R>(mt_old) - dmt, RUBBLE_C(kCKtJdt), wn),
                    RUBBLE_AHEAD(static_cast<R>(mb0) - dM0, RUBBLE_C(kCKnIdt), Ws0),
                    RUBBLE_AHEAD(static_cast<R>(mb1) - dM1, RUBBLE_C(kCKnIdt), Ws1),
                    RUBBLE_AHEAD(static_cast<R>(mb2) - dM2, RUBBLE_C(kCKnIdt), Ws2))
        const Mask fl = live & rare;
        const Mask keep = -(live & (rare ^ 1));
#define RUBBLE_KEEP(x) static_cast<double>(__builtin_bit_cast(float, __builtin_bit_cast(Mask, (x)) & keep))
        flag64[j] = fl;
        nflag += fl;
        nfn = fn_old - RUBBLE_KEEP(dfn);
        nF0 = fs0 - RUBBLE_KEEP(dF0);
        nF1 = fs1 - RUBBLE_KEEP(dF1);
        nF2 = fs2 - RUBBLE_KEEP(dF2);
        nmt = mt_old - RUBBLE_KEEP(dmt);
        nM0 = mb0 - RUBBLE_KEEP(dM0);
        nM1 = mb1 - RUBBLE_KEEP(dM1);
        nM2 = mb2 - RUBBLE_KEEP(dM2);
#undef RUBBLE_KEEP
        st[0 * S + b] = nfn;
        st[1 * S + b] = nF0;
        st[2 * S + b] = nF1;
        st[3 * S + b] = nF2;
        st[4 * S + b] = nmt;
        st[5 * S + b] = nM0;
        st[6 * S + b] = nM1;
        st[7 * S + b] = nM2;
      }
#undef RUBBLE_GATE
#undef RUBBLE_AHEAD
      RUBBLE_LOADS_FROM(nfn, nF0, nF1, nF2, nmt, nM0, nM1, nM2)
    }
#undef RUBBLE_LOADS_FROM

    // Loads: F = Fn n + Fs, M = Mt n + Mb (+ damping); moments of F about each centre.
    R G0 = FMA(fn, n0, F0), G1 = FMA(fn, n1, F1), G2 = FMA(fn, n2, F2);
    R H0 = FMA(mt, n0, M0), H1 = FMA(mt, n1, M1), H2 = FMA(mt, n2, M2);
    if (kDamping) {
      const R cn = RUBBLE_C(kCCn), csd = RUBBLE_C(kCCs), ct = RUBBLE_C(kCCt), cb = RUBBLE_C(kCCb);
      const R cnv = cn * vn, ctw = ct * wn;
      G0 += FMA(cnv, n0, csd * Vs0);
      G1 += FMA(cnv, n1, csd * Vs1);
      G2 += FMA(cnv, n2, csd * Vs2);
      H0 += FMA(ctw, n0, cb * Ws0);
      H1 += FMA(ctw, n1, cb * Ws1);
      H2 += FMA(ctw, n2, cb * Ws2);
    }
    // arm_a = la n, arm_b = (la - L) n: the moments of F about the centres from c = G x n.
    const R c0 = FMS(G1, n2, G2 * n1), c1 = FMS(G2, n0, G0 * n2), c2 = FMS(G0, n1, G1 * n0);
    out[0 * S + b] = G0;
    out[1 * S + b] = G1;
    out[2 * S + b] = G2;
    out[3 * S + b] = FMA(-la, c0, H0);
    out[4 * S + b] = FMA(-la, c1, H1);
    out[5 * S + b] = FMA(-la, c2, H2);
    out[6 * S + b] = FMS(lb, c0, H0);
    out[7 * S + b] = FMS(lb, c1, H1);
    out[8 * S + b] = FMS(lb, c2, H2);
#undef RUBBLE_C
  }
  if (nflag)
    for (int j = 0; j < m; ++j)
      if (flag64[j]) flagged[nflagged++] = b0 + j;
  if constexpr (!kMixed && kIncrement) {
    static_assert(kBlock == kContactBlock, "the contact block reads the bond block's arrays");
    if (const ContactBatchIn* c = in.contact)
      RUBBLE_CONTACT_BLOCK_FN(g, c->uniform, b0, m, c->hist, c->out, c->stride, c->dt, c->update, out, S,
                              live64, flag64);
  }
  }
  return nflagged;
}

}  // namespace


namespace {
template <typename R>
int dispatch(const BatchIn& in, bool uniform, bool damping) {
  if (!in.increment) {  // loads only: the strength criterion plays no part
    if (uniform)
      return damping ? batch_body<R, false, true, true, false>(in)
                     : batch_body<R, false, true, false, false>(in);
    return damping ? batch_body<R, false, false, true, false>(in)
                   : batch_body<R, false, false, false, false>(in);
  }
  if (in.tension_only) {
    if (uniform)
      return damping ? batch_body<R, true, true, true, true>(in) : batch_body<R, true, true, false, true>(in);
    return damping ? batch_body<R, true, false, true, true>(in) : batch_body<R, true, false, false, true>(in);
  }
  if (uniform)
    return damping ? batch_body<R, true, true, true, false>(in) : batch_body<R, true, true, false, false>(in);
  return damping ? batch_body<R, true, false, true, false>(in) : batch_body<R, true, false, false, false>(in);
}
}  // namespace

int RUBBLE_BATCH_FN(const BatchIn& in, bool uniform, bool damping) {
#if defined(__x86_64__) || defined(__i386__)
  // Subnormal numbers (below 2.2e-308, 1.2e-38 in single) as zero, in and out, while the batch
  // runs (MXCSR FTZ and DAZ; restored after). A flat sheet makes some of them (products of tiny
  // rounding residues), and on x86 every vector operation that meets one takes a slow microcode
  // path: about a quarter of the batch's time in the 1-layer bench. Physically they are zero; the
  // bits stay the same on every rank.
  const unsigned csr = __builtin_ia32_stmxcsr();
  __builtin_ia32_ldmxcsr(csr | 0x8040u);
  const int nflagged = in.mixed ? dispatch<float>(in, uniform, damping)
                                : dispatch<double>(in, uniform, damping);
  __builtin_ia32_ldmxcsr(csr);
  return nflagged;
#else
  return in.mixed ? dispatch<float>(in, uniform, damping) : dispatch<double>(in, uniform, damping);
#endif
}

}  // namespace rubble
