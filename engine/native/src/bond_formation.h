// Bond formation: once, at the first step >= form_step, every pair of group atoms whose centres are
// closer than cutoff (r_i + r_j) gets a bond, in its atoms' rows.
#pragma once

#include "bond_options.h"

namespace LAMMPS_NS {
class LAMMPS;
}

namespace rubble {

// Fills every owned atom's row (rows: rubbleBondState's array_atom): head 1, one intact slot per
// partner in tag order. Partners are found among owned and ghost atoms, so the ghost shell must
// reach past the cutoff. Collective: stops the run if an atom has more than max_bonds partners.
void form_bonds(LAMMPS_NS::LAMMPS* lmp, double** rows, const BondOptions& opts);

}  // namespace rubble
