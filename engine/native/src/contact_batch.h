// contact_step() (contact_kernel.h) over a compact structure-of-arrays pair list, written so the
// compiler vectorizes it: gathers of the atoms' x, v, omega (and radius and mass for mixed sizes)
// into per-block arrays, then contact_block() (contact_block.h), every branch a select. Plain IEEE
// operations in the order contact_step() does them and no fused multiply-adds (built with
// -ffp-contract=off), so every pair gets contact_step()'s bits in every build (baseline, AVX2,
// AVX-512) and in every lane: ranks that both hold a pair agree.
#pragma once

#include <cstdint>

#include "bond_batch.h"
#include "contact_kernel.h"

namespace rubble {

constexpr int kContactBlock = 128;

// Per-pair radii, masses and constants of a block (non-uniform lists): rows ra, rb, ma, mb, k_n,
// k_t, gamma_n, gamma_t, mu.
using ContactLanes = double[9][kContactBlock];

struct ContactUniform {
  double ra = 0, rb = 0, ma = 0, mb = 0;
  ContactConst c;
};

struct ContactBatchIn {
  int n = 0;
  const int* ia = nullptr;       // local index of a (lower tag) and b
  const int* ib = nullptr;
  const double* x = nullptr;     // atom->x[0], v[0], omega[0]: 3 doubles per atom
  const double* v = nullptr;
  const double* w = nullptr;
  const double* radius = nullptr;  // per atom, m (non-uniform lists)
  const double* mass = nullptr;    // per atom (rmass), kg (non-uniform lists)
  double* hist = nullptr;        // shear history, SoA: hist[k * stride + p], k = 0..2
  double* out = nullptr;         // loads, SoA: out[k * stride + p], k = F0..2, Ta0..2, Tb0..2
  long stride = 0;
  const int* cidx = nullptr;     // per pair, its entry in cst; nullptr: every pair has `uniform`
  const uint8_t* on = nullptr;   // per pair, 0: no contact (loads 0, history kept); nullptr: all on
  const ContactConst* cst = nullptr;
  ContactUniform uniform;        // radii, masses, constants of every pair when cidx is nullptr
  double dt = 0.0;
  bool update = true;            // advance the history (false in set-up calls)
  // AVX-512 build only: hardware gathers of the atoms' data, or plain loads (as BatchIn::hw_gather).
  bool hw_gather = bond_batch_hw_gather();
};

// Runs the build bond_batch() runs (bond_batch_dispatch.cpp).
void contact_batch(const ContactBatchIn& in);
using ContactBatchFn = void (*)(const ContactBatchIn&);
// The build named "baseline", "avx2" or "avx512"; nullptr when this binary lacks it or the CPU
// cannot run it.
ContactBatchFn contact_batch_build(const char* isa);
void contact_batch_base(const ContactBatchIn& in);
void contact_batch_avx2(const ContactBatchIn& in);
void contact_batch_avx512(const ContactBatchIn& in);

// contact_block<true> as a function of the build it is compiled in (contact_batch.cpp, with
// -fno-trapping-math so that its selects vectorize): the bond batch of the same build calls it for
// its block of bonds: it adds the contact loads to the bonds' (B, stride BS) and writes them to O
// only for bonds that broke or are flagged (live, flag: the bond batch's per-lane masks).
void contact_block_base(const double (&g)[12][kContactBlock], const ContactUniform& u, int p0, int m,
                        double* H, double* O, long S, double dt, bool update, double* B, long BS,
                        const long* live, const long* flag);
void contact_block_avx2(const double (&g)[12][kContactBlock], const ContactUniform& u, int p0, int m,
                        double* H, double* O, long S, double dt, bool update, double* B, long BS,
                        const long* live, const long* flag);
void contact_block_avx512(const double (&g)[12][kContactBlock], const ContactUniform& u, int p0, int m,
                          double* H, double* O, long S, double dt, bool update, double* B, long BS,
                          const long* live, const long* flag);

}  // namespace rubble
