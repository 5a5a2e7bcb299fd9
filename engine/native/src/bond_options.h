// `rubble_bonds key value ...`: the keywords, read and checked (see main.cpp and docs/native.md for
// what each means).
#pragma once

#include <string>

#include "bond_kernel.h"
#include "lmptype.h"

namespace LAMMPS_NS {
class LAMMPS;
}

namespace rubble {

struct BondOptions {
  BondParams params;
  double cutoff = 1.1;                 // bond if centre distance < cutoff * (r_i + r_j)
  LAMMPS_NS::bigint form_step = 0;
  int maxb = 12;                       // slots per atom (max_bonds)
  int groupbit = 1;                    // atoms that bond (group)
  int skip_bit = 0;                    // bonds with both ends in this group are left out of the list
                                       // (far field)
  double max_stretch = 0.5;            // a bond longer than (1 + this) (r_a + r_b) is an error
  bool mixed = false;                  // the batch in mixed precision (precision mixed)
  LAMMPS_NS::bigint ratio_every = 0;   // > 0: per-atom stress ratios also on multiples of this step
  bool contacts = false;               // contacts native: the bonded pairs' contacts by the driver
  std::string stats_path, breaks_path;
  bool append = false;

  // Both atoms (local indices; mask: atom->mask) in the skip group.
  bool skipped(const int* mask, int i, int j) const {
    return skip_bit && (mask[i] & skip_bit) && (mask[j] & skip_bit);
  }
};

// Reads `rubble_bonds`' key value pairs; stops the run (error->all) on anything it cannot accept.
BondOptions parse_bond_options(LAMMPS_NS::LAMMPS* lmp, int narg, char** arg);

}  // namespace rubble
