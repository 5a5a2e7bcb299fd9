// The bond kernel over a compact structure-of-arrays bond list, written so the compiler vectorizes
// it (gathers of the atoms' x, v, omega; every branch of the per-bond kernel as a select).
//
// For every bond it does bond_step()'s arithmetic (bond_kernel.h) with increment on, reorganised
// for speed (fused multiply-adds, Newton iterations instead of divisions and the square root, see
// bond_batch.cpp), in double or in mixed precision (single-precision increments and loads added to
// a double state): its results agree with bond_step()'s to a few ulp of the precision, and every
// bond gets the same bits wherever it sits in the list. The rare cases that bond_step() handles
// with branches the batch does not take are *flagged* instead: a spin angle |phi| >= 1e-2 (library
// cos/sin), an axis that turned so far that the carried vector needs 1/sqrt(1 - t) (t >= 1e-4), a
// bond at or above bond_step()'s gate to the exact stresses (its 1-norm bound reaches a strength,
// less a relative 1e-9, 1e-5 in mixed, so the last bits cannot matter: it may break), and a bond
// longer than its stretch limit. A flagged bond's state is left untouched and the caller re-runs
// it with bond_step() itself (in double). Flags depend only on the bond's own inputs, so every
// rank flags the same bonds.
#pragma once

#include <cmath>
#include <cstdint>

#include "bond_kernel.h"

namespace rubble {

struct ContactBatchIn;

// Per-bond constants the batch needs, already multiplied by dt where bond_step() multiplies by dt
// first (c.knA * dt * vn is evaluated as (c.knA * dt) * vn, so the product can be made once).
enum BatchConstField {
  kCLaFrac = 0,
  kCKnAdt,
  kCKtAdt,
  kCKnIdt,
  kCKtJdt,
  kCInvArea,
  kCROverI,
  kCROverJ,
  kCLenFlag,  // flag the bond when its length exceeds this (a little below the stretch limit)
  kCCn,
  kCCs,
  kCCt,
  kCCb,
  kNumBatchConst
};

// What BatchIn::hw_gather starts as on this CPU: true on Intel from Sapphire Rapids (model 143)
// on, false elsewhere (bond_batch_dispatch.cpp has the measurements); the environment variable
// RUBBLE_BATCH_GATHER=hw or =loads overrides it (for benchmarks).
bool bond_batch_hw_gather();

struct BatchIn {
  int n = 0;
  const int* ia = nullptr;       // local index of a (lower tag) and b
  const int* ib = nullptr;
  const double* x = nullptr;     // atom->x[0], v[0], omega[0]: 3 doubles per atom
  const double* v = nullptr;
  const double* w = nullptr;
  const uint8_t* alive = nullptr;  // 0: broken bond, skipped (state stays, loads unused); the
                                   // AVX-512 build reads it in groups of 8 (masked at the end)
  double* st = nullptr;          // state, SoA: st[k * stride + b], k = Fn, Fs0..2, Mt, Mb0..2
  double* out = nullptr;         // loads, SoA: out[k * stride + b], k = F0..2, Ta0..2, Tb0..2
  float* out_f = nullptr;        // the same in single precision, written instead of out when mixed
  int* flagged = nullptr;        // out: the flagged bonds (need bond_step(), state not advanced),
                                 // in increasing order; room for n
  long stride = 0;
  const double* cst = nullptr;   // per-bond constants cst[f * stride + b] (non-uniform lists)
  double uc[kNumBatchConst] = {};  // the constants when every bond has the same ones
  double dt = 0.0;
  double sigma_max = 0.0, tau_max = 0.0;
  double lookahead = 0.0;  // the break test's look-ahead, a fraction of the step (BondParams)
  bool tension_only = false;
  // Mixed precision (bond_batch.cpp): geometry, increments and loads in single precision, the
  // state in double; the loads go to out_f. false: everything in double, the loads to out.
  bool mixed = false;
  // false: loads of the stored state only (state untouched, nothing flagged): what the increment
  // would have given had it left the state as it is now. The driver takes every bond's loads from
  // the batch's expressions (bonds that bond_step() advanced too), so a set-up call after a
  // restart gives the loads of the uninterrupted run bit for bit.
  bool increment = true;
  // AVX-512 build only: how the atoms' x, v, omega reach the per-block arrays. true: hardware
  // gathers (faster on recent Intel); false: plain loads and stores (faster on AMD Zen, where a 512-bit
  // gather is slow). The same values either way, so the results do not depend on it.
  bool hw_gather = bond_batch_hw_gather();
  // Double precision, uniform lists, increment calls only: contact pairs [0, n) are these bonds
  // (`contacts native`, contact_block.h); the batch computes their contacts from the atom data it
  // has gathered for the bonds, writes them to contact->out and adds them to its loads in out.
  // nullptr: no contacts here.
  const ContactBatchIn* contact = nullptr;
};

inline void batch_constants(const BondConst& c, double dt, double len_flag, double* out) {
  out[kCLaFrac] = c.la_frac;
  out[kCKnAdt] = c.knA * dt;
  out[kCKtAdt] = c.ktA * dt;
  out[kCKnIdt] = c.knI * dt;
  out[kCKtJdt] = c.ktJ * dt;
  out[kCInvArea] = c.inv_area;
  out[kCROverI] = c.r_over_i;
  out[kCROverJ] = c.r_over_j;
  out[kCLenFlag] = len_flag;
  out[kCCn] = c.cn;
  out[kCCs] = c.cs;
  out[kCCt] = c.ct;
  out[kCCb] = c.cb;
}

// Runs the batch over bonds [0, n); returns the number of flagged bonds (written to flagged).
// bond_batch() calls the widest build of bond_batch.cpp the CPU runs (AVX-512, AVX2 + FMA,
// baseline; RUBBLE_BATCH_ISA=baseline|avx2|avx512 in the environment picks another it can run).
int bond_batch(const BatchIn& in, bool uniform, bool damping);
using BatchFn = int (*)(const BatchIn&, bool, bool);
// The build named "baseline", "avx2" or "avx512"; nullptr when this binary lacks it or the CPU
// cannot run it.
BatchFn bond_batch_build(const char* isa);
int bond_batch_base(const BatchIn& in, bool uniform, bool damping);
int bond_batch_avx2(const BatchIn& in, bool uniform, bool damping);
int bond_batch_avx512(const BatchIn& in, bool uniform, bool damping);
const char* bond_batch_isa();  // "avx512", "avx2" or "baseline": what bond_batch() runs

}  // namespace rubble
