// The vectorized bond batch (see bond_batch.h): bond_step()'s arithmetic (bond_kernel.h) with
// increment on, for every bond of the list, written so GCC vectorizes it (8 bonds at a time with
// AVX-512, 4 with AVX2).
//
// It is not bond_step()'s bit pattern: it contracts a * b + c into fused multiply-adds (explicit
// __builtin_fma where the build has FMA; the file is still compiled with -ffp-contract=off, so the
// compiler never contracts on its own), replaces the divisions and the square root by Newton
// iterations (rsqrt_nr, rcp_nr; not in the AVX2 build), folds the length restoration into the
// rotation and computes the moments about the centres from G x n. Each result is within a few ulp of bond_step()'s
// (bond-kernel-test checks 1e-12 relative). What matters for parallel runs is that every bond
// gets the same bits wherever it is computed: every lane, vector or scalar remainder, executes
// the same operations (no contraction by the compiler, no library calls, no reassociation), so a
// bond's result depends only on its inputs, not on its position in the list or on the rank.
// Serial and MPI runs therefore stay bit for bit identical, as before.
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
// differences xb - xa and vb - va, and omega of both) is first gathered into per-block arrays in
// bond order (hardware gathers in the AVX-512 build), then the arithmetic loop reads only
// contiguous data. Every value in that loop is 64 bits wide (alive and flag go through
// 64-bit per-block copies), so GCC vectorizes it 8 bonds per iteration: one byte-sized array in the
// loop makes it pick 64 bonds per iteration (8 zmm registers per value) and spill most of them.
#include "bond_batch.h"

#if defined(__AVX512F__) || defined(__AVX2__)
#include <immintrin.h>
#endif

namespace rubble {

namespace {

constexpr int kBlock = 128;

// a * b + c with one rounding where the build has FMA (x86-64-v4), else two; a * b - c likewise.
#if defined(__FMA__)
#define FMA(a, b, c) __builtin_fma((a), (b), (c))
#define FMS(a, b, c) __builtin_fma((a), (b), -(c))
#else
#define FMA(a, b, c) ((a) * (b) + (c))
#define FMS(a, b, c) ((a) * (b) - (c))
#endif

// Added to |u|^2 before its reciprocal: keeps rcp_nr() in its range (a zero vector then gives
// t = 0 and stays zero, as in bond_step()); it changes nothing for |u|^2 above about 1e-284.
constexpr double kTiny = 1e-300;

// 1/sqrt(x) and 1/x for normal positive x, without the divider: a starting guess from the bits
// of x, then Newton steps (4 each: from 3.4 % and 12 % to a few ulp). Plain arithmetic on every
// lane, so the compiler vectorizes them and every lane (vector or scalar tail) gets the same bits.
// With RUBBLE_BATCH_HW_DIV (the AVX2 build) they are the divider's correctly rounded sqrt and
// division instead, equally the same bits on every lane: on AMD Zen 1 the divider is the quicker
// (the Newton steps are one long chain of dependent operations in a loop body that already fills
// the out-of-order window).
__attribute__((always_inline)) inline double rsqrt_nr(double x) {
#if defined(RUBBLE_BATCH_HW_DIV)
  return 1.0 / __builtin_sqrt(x);
#else
  const double y0 = __builtin_bit_cast(double, INT64_C(0x5fe6eb50c7b537a9) - (__builtin_bit_cast(int64_t, x) >> 1));
  const double hx = 0.5 * x;
  double y = y0;
  y = FMA(y, FMA(-hx * y, y, 0.5), y);
  y = FMA(y, FMA(-hx * y, y, 0.5), y);
  y = FMA(y, FMA(-hx * y, y, 0.5), y);
  y = FMA(y, FMA(-hx * y, y, 0.5), y);
  return y;
#endif
}
__attribute__((always_inline)) inline double rcp_nr(double x) {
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

template <bool kIncrement, bool kUniform, bool kDamping, bool kTension>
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
  int* __restrict flagged = in.flagged;
  const long S = in.stride;
  const double* __restrict cst = in.cst;
  const double dt = in.dt;
  const double smax = in.sigma_max * (1.0 - 1e-9), tmax = in.tau_max * (1.0 - 1e-9);
  const double hdt = 0.5 * dt;
  double u0[kNumBatchConst];
  for (int k = 0; k < kNumBatchConst; ++k) u0[k] = in.uc[k];
  int nflagged = 0;

  // Blocks of kBlock bonds: first d = xb - xa, dv = vb - va, wa and wb are copied into contiguous
  // per-block arrays in bond order (a plain gather loop), then the arithmetic reads them as vectors.
  // Splitting the loads off keeps the arithmetic loop's register pressure down; taking the
  // differences there, 12 values per bond are stored instead of 18 (the same subtractions, so the
  // same bits).
  alignas(64) double g[12][kBlock];
  // alive and flag as 64-bit per-block copies: a byte array in the arithmetic loop would make GCC
  // vectorize it 64 bonds at a time (8 vectors per value), which spills most of the registers.
  alignas(64) long live64[kBlock], flag64[kBlock];
  for (int b0 = 0; b0 < n; b0 += kBlock) {
  const int m = n - b0 < kBlock ? n - b0 : kBlock;
#if defined(__AVX512F__)
  if (in.hw_gather) {
  // Hardware gathers (GCC emulates the plain loop below with scalar loads).
  for (int j = 0; j < m; j += 8) {
    const __mmask8 k = m - j >= 8 ? static_cast<__mmask8>(0xff) : static_cast<__mmask8>((1u << (m - j)) - 1u);
    const __m256i three = _mm256_set1_epi32(3);
    const __m256i a3 = _mm256_mullo_epi32(_mm256_maskz_loadu_epi32(k, ia + b0 + j), three);
    const __m256i b3 = _mm256_mullo_epi32(_mm256_maskz_loadu_epi32(k, ib + b0 + j), three);
    const __m512d z = _mm512_setzero_pd();
    _mm512_store_si512(&live64[j], _mm512_maskz_cvtepu8_epi64(k, _mm_maskz_loadu_epi8(k, alive + b0 + j)));
    for (int q = 0; q < 2; ++q) {  // d = xb - xa, dv = vb - va
      const double* P = q ? Vv : X;
      for (int c = 0; c < 3; ++c)
        _mm512_store_pd(&g[3 * q + c][j], _mm512_sub_pd(_mm512_mask_i32gather_pd(z, k, b3, P + c, 8),
                                                        _mm512_mask_i32gather_pd(z, k, a3, P + c, 8)));
    }
    for (int c = 0; c < 3; ++c) {  // wa, wb
      _mm512_store_pd(&g[6 + c][j], _mm512_mask_i32gather_pd(z, k, a3, Ww + c, 8));
      _mm512_store_pd(&g[9 + c][j], _mm512_mask_i32gather_pd(z, k, b3, Ww + c, 8));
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
    auto put = [j0](double* out3, __m256d r02, __m256d r13, __m256d zz) {
      _mm256_store_pd(out3 + j0, _mm256_unpacklo_pd(r02, r13));
      _mm256_store_pd(out3 + kBlock + j0, _mm256_unpackhi_pd(r02, r13));
      _mm256_store_pd(out3 + 2 * kBlock + j0, zz);
    };
    __m256d a02, a13, az, b02, b13, bz;
    for (int q = 0; q < 2; ++q) {  // d = xb - xa, dv = vb - va
      const double* P = q ? Vv : X;
      rows(P, A, a02, a13, az);
      rows(P, B, b02, b13, bz);
      put(&g[3 * q][0], _mm256_sub_pd(b02, a02), _mm256_sub_pd(b13, a13), _mm256_sub_pd(bz, az));
    }
    rows(Ww, A, a02, a13, az);
    put(&g[6][0], a02, a13, az);
    rows(Ww, B, b02, b13, bz);
    put(&g[9][0], b02, b13, bz);
  }
#endif
  for (int j = j0; j < m; ++j) {
    const int a3 = 3 * ia[b0 + j], b3 = 3 * ib[b0 + j];
    g[0][j] = X[b3] - X[a3]; g[1][j] = X[b3 + 1] - X[a3 + 1]; g[2][j] = X[b3 + 2] - X[a3 + 2];
    g[3][j] = Vv[b3] - Vv[a3]; g[4][j] = Vv[b3 + 1] - Vv[a3 + 1]; g[5][j] = Vv[b3 + 2] - Vv[a3 + 2];
    g[6][j] = Ww[a3]; g[7][j] = Ww[a3 + 1]; g[8][j] = Ww[a3 + 2];
    g[9][j] = Ww[b3]; g[10][j] = Ww[b3 + 1]; g[11][j] = Ww[b3 + 2];
  }
  for (int j = 0; j < m; ++j) live64[j] = alive[b0 + j] != 0;
  }
  long nflag = 0;
#pragma omp simd reduction(+ : nflag)
  for (int j = 0; j < m; ++j) {
    const int b = b0 + j;
#define RUBBLE_C(f) (kUniform ? u0[f] : cst[(f) * S + b])
    const double d0 = g[0][j], d1 = g[1][j], d2 = g[2][j];
    const double dv0 = g[3][j], dv1 = g[4][j], dv2 = g[5][j];
    const double wa0 = g[6][j], wa1 = g[7][j], wa2 = g[8][j];
    const double wb0 = g[9][j], wb1 = g[10][j], wb2 = g[11][j];

    const double dd = FMA(d0, d0, FMA(d1, d1, d2 * d2));
    const double invL = rsqrt_nr(dd);
    const double L = dd * invL;
    const double n0 = d0 * invL, n1 = d1 * invL, n2 = d2 * invL;
    const double la = L * RUBBLE_C(kCLaFrac);
    const double lb = la - L;
    // Relative velocity at the bond's centre, V = (vb + wb x arm_b) - (va + wa x arm_a) with
    // arm_a = la n, arm_b = lb n: written as (vb - va) + (lb wb - la wa) x n, 12 multiplies in place
    // of 15 and half the additions (the 1-layer bench's batch took 5 % less time on Zen 1).
    const double s0 = FMS(lb, wb0, la * wa0), s1 = FMS(lb, wb1, la * wa1), s2 = FMS(lb, wb2, la * wa2);
    const double V0 = dv0 + FMS(s1, n2, s2 * n1);
    const double V1 = dv1 + FMS(s2, n0, s0 * n2);
    const double V2 = dv2 + FMS(s0, n1, s1 * n0);
    const double W0 = wb0 - wa0, W1 = wb1 - wa1, W2 = wb2 - wa2;
    const double vn = FMA(V0, n0, FMA(V1, n1, V2 * n2));
    const double wn = FMA(W0, n0, FMA(W1, n1, W2 * n2));
    const double Vs0 = FMA(-vn, n0, V0), Vs1 = FMA(-vn, n1, V1), Vs2 = FMA(-vn, n2, V2);
    const double Ws0 = FMA(-wn, n0, W0), Ws1 = FMA(-wn, n1, W1), Ws2 = FMA(-wn, n2, W2);

    // The spin angle (mean spin about the axis times dt) and its cosine and sine by the series;
    // |phi| >= 1e-2 is flagged.
    const double phi = FMA(wa0 + wb0, n0, FMA(wa1 + wb1, n1, (wa2 + wb2) * n2)) * hdt;
    const double p2 = phi * phi;
    const double cs = FMA(p2, FMA(p2, FMA(p2, -1.0 / 720.0, 1.0 / 24.0), -0.5), 1.0);
    const double sn = phi * FMA(p2, FMA(p2, FMA(p2, -1.0 / 5040.0, 1.0 / 120.0), -1.0 / 6.0), 1.0);
    long rare = !(__builtin_fabs(phi) < 1e-2);

    const double fn_old = st[0 * S + b], mt_old = st[4 * S + b];
    const double fs0 = st[1 * S + b], fs1 = st[2 * S + b], fs2 = st[3 * S + b];
    const double mb0 = st[5 * S + b], mb1 = st[6 * S + b], mb2 = st[7 * S + b];

    // carry(): project into the plane normal to n, restore the length (k = 1/sqrt(1 - t) by its
    // series, t = un^2/|u|^2; t >= 1e-4 and a vector too small for rcp_nr() are flagged), rotate
    // by the spin angle: u' = k cs q + k sn (n x q), q = u - un n.
    double F0, F1, F2;
    {
      const double mag2 = FMA(fs0, fs0, FMA(fs1, fs1, fs2 * fs2));
      const double un = FMA(fs0, n0, FMA(fs1, n1, fs2 * n2));
      const double q0 = FMA(-un, n0, fs0), q1 = FMA(-un, n1, fs1), q2 = FMA(-un, n2, fs2);
      const double t = un * un * rcp_nr(mag2 + kTiny);
      rare |= !(t < 1e-4);
      const double k = FMA(t, FMA(t, FMA(t, 0.3125, 0.375), 0.5), 1.0);
      const double kc = k * cs, ks = k * sn;
      const double r0 = FMS(n1, q2, n2 * q1), r1 = FMS(n2, q0, n0 * q2), r2 = FMS(n0, q1, n1 * q0);
      F0 = FMA(kc, q0, ks * r0);
      F1 = FMA(kc, q1, ks * r1);
      F2 = FMA(kc, q2, ks * r2);
    }
    double M0, M1, M2;
    {
      const double mag2 = FMA(mb0, mb0, FMA(mb1, mb1, mb2 * mb2));
      const double un = FMA(mb0, n0, FMA(mb1, n1, mb2 * n2));
      const double q0 = FMA(-un, n0, mb0), q1 = FMA(-un, n1, mb1), q2 = FMA(-un, n2, mb2);
      const double t = un * un * rcp_nr(mag2 + kTiny);
      rare |= !(t < 1e-4);
      const double k = FMA(t, FMA(t, FMA(t, 0.3125, 0.375), 0.5), 1.0);
      const double kc = k * cs, ks = k * sn;
      const double r0 = FMS(n1, q2, n2 * q1), r1 = FMS(n2, q0, n0 * q2), r2 = FMS(n0, q1, n1 * q0);
      M0 = FMA(kc, q0, ks * r0);
      M1 = FMA(kc, q1, ks * r1);
      M2 = FMA(kc, q2, ks * r2);
    }
    const double ktA = RUBBLE_C(kCKtAdt), knI = RUBBLE_C(kCKnIdt);
    double fn = FMA(RUBBLE_C(kCKnAdt), vn, fn_old);
    double mt = FMA(RUBBLE_C(kCKtJdt), wn, mt_old);
    F0 = FMA(ktA, Vs0, F0);
    F1 = FMA(ktA, Vs1, F1);
    F2 = FMA(ktA, Vs2, F2);
    M0 = FMA(knI, Ws0, M0);
    M1 = FMA(knI, Ws1, M1);
    M2 = FMA(knI, Ws2, M2);

    if (!kIncrement) {
      // Loads of the stored state as it is (the driver's set-up calls, and bonds that
      // bond_step() advanced): the same expressions below as after an increment.
      fn = fn_old;
      mt = mt_old;
      F0 = fs0;
      F1 = fs1;
      F2 = fs2;
      M0 = mb0;
      M1 = mb1;
      M2 = mb2;
    } else {
      // The gate to bond_step()'s exact stresses (reference eqs. 2, 3): the 1-norm bound, never
      // below the 2-norms, against the strengths lowered by a relative 1e-9 (smax, tmax), so a bond
      // the batch does not flag cannot break in bond_step() whatever the last bits of its state.
      const double fn_term = kTension ? fn : __builtin_fabs(fn);
      const double fsn1 = __builtin_fabs(F0) + __builtin_fabs(F1) + __builtin_fabs(F2);
      const double mbn1 = __builtin_fabs(M0) + __builtin_fabs(M1) + __builtin_fabs(M2);
      const double sigma_bound = FMA(fn_term, RUBBLE_C(kCInvArea), mbn1 * RUBBLE_C(kCROverI));
      const double tau_bound = FMA(fsn1, RUBBLE_C(kCInvArea), __builtin_fabs(mt) * RUBBLE_C(kCROverJ));
      rare |= (sigma_bound >= smax) | (tau_bound >= tmax) | (L > RUBBLE_C(kCLenFlag));

      const long live = live64[j];
      const long fl = live & rare;
#if defined(__AVX2__) && !defined(__AVX512F__)
      // AVX2 build: all bits set where the bond takes its new state, else none; the state is
      // picked bit by bit and stored whole. Written as keep ? new : old, GCC makes AVX2 masked
      // stores of it (vmaskmovpd), slow microcode on AMD Zen 1: the batch took 5 % longer there.
      // AVX-512 masked stores are cheap, and in the scalar baseline build the bit picking took 10 %
      // longer than the select. The same bits either way.
      const long keep = -(live & (rare ^ 1));
#define RUBBLE_PICK(a, b) \
  __builtin_bit_cast(double, (__builtin_bit_cast(long, (a)) & keep) | (__builtin_bit_cast(long, (b)) & ~keep))
#else
      const bool keep = (live & (rare ^ 1)) != 0;
#define RUBBLE_PICK(a, b) (keep ? (a) : (b))
#endif
      flag64[j] = fl;
      nflag += fl;
      st[0 * S + b] = RUBBLE_PICK(fn, fn_old);
      st[1 * S + b] = RUBBLE_PICK(F0, fs0);
      st[2 * S + b] = RUBBLE_PICK(F1, fs1);
      st[3 * S + b] = RUBBLE_PICK(F2, fs2);
      st[4 * S + b] = RUBBLE_PICK(mt, mt_old);
      st[5 * S + b] = RUBBLE_PICK(M0, mb0);
      st[6 * S + b] = RUBBLE_PICK(M1, mb1);
      st[7 * S + b] = RUBBLE_PICK(M2, mb2);
#undef RUBBLE_PICK
    }

    // Loads: F = Fn n + Fs, M = Mt n + Mb (+ damping); moments of F about each centre.
    double G0 = FMA(fn, n0, F0), G1 = FMA(fn, n1, F1), G2 = FMA(fn, n2, F2);
    double H0 = FMA(mt, n0, M0), H1 = FMA(mt, n1, M1), H2 = FMA(mt, n2, M2);
    if (kDamping) {
      const double cn = RUBBLE_C(kCCn), csd = RUBBLE_C(kCCs), ct = RUBBLE_C(kCCt), cb = RUBBLE_C(kCCb);
      const double cnv = cn * vn, ctw = ct * wn;
      G0 += FMA(cnv, n0, csd * Vs0);
      G1 += FMA(cnv, n1, csd * Vs1);
      G2 += FMA(cnv, n2, csd * Vs2);
      H0 += FMA(ctw, n0, cb * Ws0);
      H1 += FMA(ctw, n1, cb * Ws1);
      H2 += FMA(ctw, n2, cb * Ws2);
    }
    // arm_a = la n, arm_b = (la - L) n: the moments of F about the centres from c = G x n.
    const double c0 = FMS(G1, n2, G2 * n1), c1 = FMS(G2, n0, G0 * n2), c2 = FMS(G0, n1, G1 * n0);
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
  }
  return nflagged;
}

}  // namespace

#ifndef RUBBLE_BATCH_FN
#define RUBBLE_BATCH_FN bond_batch_base
#endif

namespace {
int dispatch(const BatchIn& in, bool uniform, bool damping) {
  if (!in.increment) {  // loads only: the strength criterion plays no part
    if (uniform) return damping ? batch_body<false, true, true, false>(in) : batch_body<false, true, false, false>(in);
    return damping ? batch_body<false, false, true, false>(in) : batch_body<false, false, false, false>(in);
  }
  if (in.tension_only) {
    if (uniform) return damping ? batch_body<true, true, true, true>(in) : batch_body<true, true, false, true>(in);
    return damping ? batch_body<true, false, true, true>(in) : batch_body<true, false, false, true>(in);
  }
  if (uniform) return damping ? batch_body<true, true, true, false>(in) : batch_body<true, true, false, false>(in);
  return damping ? batch_body<true, false, true, false>(in) : batch_body<true, false, false, false>(in);
}
}  // namespace

int RUBBLE_BATCH_FN(const BatchIn& in, bool uniform, bool damping) {
#if defined(__x86_64__) || defined(__i386__)
  // Subnormal numbers (below 2.2e-308) as zero, in and out, while the batch runs (MXCSR FTZ and
  // DAZ; restored after). A flat sheet makes some of them (products of tiny rounding residues),
  // and on x86 every vector operation that meets one takes a slow microcode path: about a quarter
  // of the batch's time in the 1-layer bench. Physically they are zero; the bits stay the same on
  // every rank.
  const unsigned csr = __builtin_ia32_stmxcsr();
  __builtin_ia32_ldmxcsr(csr | 0x8040u);
  const int nflagged = dispatch(in, uniform, damping);
  __builtin_ia32_ldmxcsr(csr);
  return nflagged;
#else
  return dispatch(in, uniform, damping);
#endif
}

}  // namespace rubble
