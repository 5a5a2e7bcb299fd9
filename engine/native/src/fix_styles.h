// Adding fix styles of rubble's own to the stock libliggghts at run time (no LIGGGHTS rebuild).
//
// Modify keeps its style table (`fix_map`) private; fix_styles.cpp reaches it once, for every style
// rubble adds (rubble/sync, rubble/guard, rubble/farfield). It also reaches Neighbor's protected
// pair-exclusion test, for the bond model's native contacts.
#pragma once

#include "fix.h"
#include "lammps.h"

namespace rubble {

using FixCreator = LAMMPS_NS::Fix* (*)(LAMMPS_NS::LAMMPS*, int, char**);

// After this, `fix ID group NAME ...` in a deck calls `create`.
void register_fix_style(LAMMPS_NS::LAMMPS* lmp, const char* name, FixCreator create);

template <class F>
LAMMPS_NS::Fix* create_fix(LAMMPS_NS::LAMMPS* lmp, int narg, char** arg) {
  return new F(lmp, narg, arg);
}

// True when `neigh_modify exclude` keeps atoms i and j (local indices) out of the neighbour lists.
bool neighbor_excludes(LAMMPS_NS::LAMMPS* lmp, int i, int j);

// After this, `fix ID group NAME ...` in a deck creates an F.
template <class F>
void register_fix_style(LAMMPS_NS::LAMMPS* lmp, const char* name) {
  register_fix_style(lmp, name, &create_fix<F>);
}

}  // namespace rubble
