// Per owned atom, the loads of its bonds (and of its pairs' contacts, `contacts native`), summed
// into the `fix external` force and atom->torque. An atom's load is summed over its bonds in its
// slot order, so it does not depend on the order atoms are stored in (restarts, sorting, ranks).
#pragma once

#include "pair_list.h"

namespace rubble {

enum class ContactLoads {
  kNone,          // no contacts here
  kInBondLoads,   // the bonds' loads already include their contacts' (the bond batch added them)
  kApart,         // each bond's contact is added to the bond's load first (the same addition)
};

struct LoadSumsIn {
  int nlocal = 0;
  const PairList* bonds = nullptr;   // per owned atom, its bonds (PairList::start, ent)
  bool mixed = false;                // the bonds' loads are loads_f (mixed precision), else loads
  const double* loads = nullptr;     // the bonds' loads, loads[k * stride + b]: F, torque on a, torque on b
  const float* loads_f = nullptr;
  long stride = 0;
  ContactLoads contacts = ContactLoads::kNone;
  const PairList* pairs = nullptr;   // the bonded contacts' pairs (their per-atom entries: the pairs
                                     // not bonds)
  const double* cloads = nullptr;    // their loads, cloads[k * cstride + p]
  long cstride = 0;
};

// fext[i] = the sum for owned atom i; torque[i] += its moments. Then, with contacts, the contacts
// of broken bonds, in slot order too.
void sum_loads(const LoadSumsIn& in, double** fext, double** torque);

}  // namespace rubble
