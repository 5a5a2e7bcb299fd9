// rubble's fix styles, registered with the stock libliggghts at run time (no LIGGGHTS rebuild), and
// the one other LIGGGHTS internal rubble needs.
//
// LIGGGHTS registers its fixes in Modify's constructor from style_fix.h (a `FixStyle(name,Class)`
// line in each fix header); rubble's fixes are in the same form, listed in style_rubble.h, and
// register_fix_styles() registers them the same way. It has to reach into Modify's style table
// (`fix_map`, a private member) to do so: the Debian libliggghts is prebuilt, its table is filled
// once from the styles compiled into it, and it has no public call that adds one. That is the only
// place rubble touches the table, for every style it adds (rubble/farfield, rubble/guard,
// rubble/sync).
#pragma once

#include "lammps.h"

namespace rubble {

// After this, `fix ID group NAME ...` in a deck creates rubble's fix NAME (style_rubble.h).
// Call once per LAMMPS instance, before the deck runs.
void register_fix_styles(LAMMPS_NS::LAMMPS* lmp);

// True when `neigh_modify exclude` keeps atoms i and j (local indices) out of the neighbour lists
// (Neighbor's protected exclusion test; for the bond model's native contacts).
bool neighbor_excludes(LAMMPS_NS::LAMMPS* lmp, int i, int j);

}  // namespace rubble
