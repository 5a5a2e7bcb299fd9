#include "load_sums.h"

namespace rubble {

namespace {

// kContacts: 0 none, 1 in the bond loads, 2 apart (ContactLoads). One function per mode, out of
// line, with the arrays as arguments: so GCC 12 keeps the per-atom loop's pointers in registers
// (inlined into one dispatcher, or reading them from LoadSumsIn, it spilled them: 1.7 % more
// instructions in this loop than the same loop as a member of ParallelBonds, callgrind; this way
// 1.3 % fewer).
template <typename T, int kContacts>
[[gnu::noinline]] void sum(int nlocal, const int* start, const int* ent, const T* F, long S,
                           const int* cstart, const int* cent, const double* C, long CS, double** fext,
                           double** torque) {
  // Row k of pair b's loads: the bond's, with its contact's in mode 2.
  auto load = [&](int k, int b) -> double {
    if constexpr (kContacts == 2) return static_cast<double>(F[k * S + b]) + C[k * CS + b];
    else return static_cast<double>(F[k * S + b]);
  };
  for (int i = 0; i < nlocal; ++i) {
    double f0 = 0.0, f1 = 0.0, f2 = 0.0, t0 = 0.0, t1 = 0.0, t2 = 0.0;
    // The contact of pair p alone on this atom (its end e: 0 a, 1 b).
    auto add_contact = [&](int p, int e) {
      const long to = e ? 6 * CS : 3 * CS;
      if (e) {
        f0 += -C[p];
        f1 += -C[CS + p];
        f2 += -C[2 * CS + p];
      } else {
        f0 += C[p];
        f1 += C[CS + p];
        f2 += C[2 * CS + p];
      }
      t0 += C[to + p];
      t1 += C[to + CS + p];
      t2 += C[to + 2 * CS + p];
    };
    for (int k = start[i], e = start[i + 1]; k < e; ++k) {
      const int c = ent[k];
      if (c < 0) {  // broken since the last rebuild: its contact stays
        if (kContacts > 0) add_contact(~c >> 1, ~c & 1);
        continue;
      }
      const int b = c >> 1;
      if (c & 1) {
        f0 += -load(0, b);
        f1 += -load(1, b);
        f2 += -load(2, b);
        t0 += load(6, b);
        t1 += load(7, b);
        t2 += load(8, b);
      } else {
        f0 += load(0, b);
        f1 += load(1, b);
        f2 += load(2, b);
        t0 += load(3, b);
        t1 += load(4, b);
        t2 += load(5, b);
      }
    }
    if (kContacts > 0)
      for (int k = cstart[i], e = cstart[i + 1]; k < e; ++k) add_contact(cent[k] >> 1, cent[k] & 1);
    fext[i][0] = f0;
    fext[i][1] = f1;
    fext[i][2] = f2;
    torque[i][0] += t0;
    torque[i][1] += t1;
    torque[i][2] += t2;
  }
}

// sum<>() on `in`, its arrays as arguments.
template <typename T, int kContacts>
void run(const LoadSumsIn& in, const T* F, double** fext, double** torque) {
  const PairList* pairs = kContacts > 0 ? in.pairs : nullptr;
  sum<T, kContacts>(in.nlocal, in.bonds->start.data(), in.bonds->ent.data(), F, in.stride,
                    pairs ? pairs->start.data() : nullptr, pairs ? pairs->ent.data() : nullptr,
                    in.cloads, in.cstride, fext, torque);
}

}  // namespace

void sum_loads(const LoadSumsIn& in, double** fext, double** torque) {
  const bool apart = in.contacts == ContactLoads::kApart;
  if (in.mixed) {
    // Mixed precision: the bond batch never adds contacts to its single-precision loads.
    if (apart) run<float, 2>(in, in.loads_f, fext, torque);
    else run<float, 0>(in, in.loads_f, fext, torque);
  } else {
    if (in.contacts == ContactLoads::kInBondLoads) run<double, 1>(in, in.loads, fext, torque);
    else if (apart) run<double, 2>(in, in.loads, fext, torque);
    else run<double, 0>(in, in.loads, fext, torque);
  }
}

}  // namespace rubble
