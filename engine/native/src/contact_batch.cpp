// The contact batch (contact_batch.h). Built once per ISA like bond_batch.cpp; RUBBLE_CONTACT_FN
// names the build.
#include "contact_batch.h"
#include "contact_block.h"

#if defined(__AVX512F__)
#include <immintrin.h>
#endif

namespace rubble {

namespace {

// Blocks of kContactBlock pairs: d = xb - xa, dv = vb - va, wa, wb (and, for mixed sizes, the
// radii, masses and constants) are copied into contiguous per-block arrays in pair order, then
// contact_block() reads them as vectors.
template <bool kUniform>
void contact_body(const ContactBatchIn& in) {
  const int n = in.n;
  const int* __restrict ia = in.ia;
  const int* __restrict ib = in.ib;
  const double* __restrict X = in.x;
  const double* __restrict V = in.v;
  const double* __restrict W = in.w;
  alignas(64) double g[12][kContactBlock];
  alignas(64) ContactLanes gr;
  for (int p0 = 0; p0 < n; p0 += kContactBlock) {
    const int m = n - p0 < kContactBlock ? n - p0 : kContactBlock;
    int j0 = 0;
#if defined(__AVX512F__)
    // Hardware gathers (GCC emulates the plain loop below with scalar loads).
    // (the unmasked gather trips -Wmaybe-uninitialized in GCC 12)
    auto gather = [](__m256i idx, const double* base) {
      return _mm512_mask_i32gather_pd(_mm512_setzero_pd(), static_cast<__mmask8>(0xff), idx, base, 8);
    };
    for (; in.hw_gather && j0 + 8 <= m; j0 += 8) {
      const __m256i three = _mm256_set1_epi32(3);
      const __m256i a3 = _mm256_mullo_epi32(
          _mm256_loadu_si256(reinterpret_cast<const __m256i*>(ia + p0 + j0)), three);
      const __m256i b3 = _mm256_mullo_epi32(
          _mm256_loadu_si256(reinterpret_cast<const __m256i*>(ib + p0 + j0)), three);
      for (int q = 0; q < 2; ++q) {  // d = xb - xa, dv = vb - va
        const double* P = q ? V : X;
        for (int c = 0; c < 3; ++c)
          _mm512_store_pd(&g[3 * q + c][j0], _mm512_sub_pd(gather(b3, P + c), gather(a3, P + c)));
      }
      for (int c = 0; c < 3; ++c) {
        _mm512_store_pd(&g[6 + c][j0], gather(a3, W + c));
        _mm512_store_pd(&g[9 + c][j0], gather(b3, W + c));
      }
    }
#endif
    for (int j = j0; j < m; ++j) {
      const int a3 = 3 * ia[p0 + j], b3 = 3 * ib[p0 + j];
      for (int c = 0; c < 3; ++c) {
        g[c][j] = X[b3 + c] - X[a3 + c];
        g[3 + c][j] = V[b3 + c] - V[a3 + c];
        g[6 + c][j] = W[a3 + c];
        g[9 + c][j] = W[b3 + c];
      }
    }
    if (in.on)  // a pair switched off is put far apart: it does not touch
      for (int j = 0; j < m; ++j)
        if (!in.on[p0 + j]) g[0][j] = 1e150;
    if (!kUniform) {
      for (int j = 0; j < m; ++j) {
        const int a = ia[p0 + j], b = ib[p0 + j];
        const ContactConst& c = in.cst[in.cidx[p0 + j]];
        gr[0][j] = in.radius[a];
        gr[1][j] = in.radius[b];
        gr[2][j] = in.mass[a];
        gr[3][j] = in.mass[b];
        gr[4][j] = c.k_n;
        gr[5][j] = c.k_t;
        gr[6][j] = c.gamma_n;
        gr[7][j] = c.gamma_t;
        gr[8][j] = c.mu;
      }
    }
    contact_block<kUniform, false>(g, &gr, in.uniform, p0, m, in.hist, in.out, in.stride, in.dt, in.update);
  }
}

}  // namespace

#ifndef RUBBLE_CONTACT_FN
#define RUBBLE_CONTACT_FN contact_batch_base
#define RUBBLE_CONTACT_BLOCK_FN contact_block_base
#endif

void RUBBLE_CONTACT_BLOCK_FN(const double (&g)[12][kContactBlock], const ContactUniform& u, int p0, int m,
                             double* H, double* O, long S, double dt, bool update, double* B, long BS,
                             const long* live, const long* flag) {
  contact_block<true, true>(g, nullptr, u, p0, m, H, O, S, dt, update, B, BS, live, flag);
}

void RUBBLE_CONTACT_FN(const ContactBatchIn& in) {
#if defined(__x86_64__) || defined(__i386__)
  // Subnormals as zero while the batch runs, as in the bond batch (bond_batch.cpp says why).
  const unsigned csr = __builtin_ia32_stmxcsr();
  __builtin_ia32_ldmxcsr(csr | 0x8040u);
#endif
  if (in.cidx) contact_body<false>(in);
  else contact_body<true>(in);
#if defined(__x86_64__) || defined(__i386__)
  __builtin_ia32_ldmxcsr(csr);
#endif
}

}  // namespace rubble
