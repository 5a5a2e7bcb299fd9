#include "fix_styles.h"

#include <map>
#include <string>

#include "atom.h"
#include "modify.h"
#include "neighbor.h"
#include "style_rubble.h"  // the fix classes

namespace rubble {

namespace {

using FixCreator = LAMMPS_NS::Fix* (*)(LAMMPS_NS::LAMMPS*, int, char**);

template <class F>
LAMMPS_NS::Fix* create_fix(LAMMPS_NS::LAMMPS* lmp, int narg, char** arg) {
  return new F(lmp, narg, arg);
}

// An explicit instantiation may name a private member (standard C++): this template hands out a
// pointer to Modify's style table. It must be instantiated in one translation unit only: here.
using FixMapMember = std::map<std::string, FixCreator>* LAMMPS_NS::Modify::*;
FixMapMember fix_map_member();
template <FixMapMember M>
struct Access {
  friend FixMapMember fix_map_member() { return M; }
};
template struct Access<&LAMMPS_NS::Modify::fix_map>;

// The same for Neighbor's protected exclusion test (`neigh_modify exclude`).
using ExclusionMember = int (LAMMPS_NS::Neighbor::*)(int, int, int, int, int*, int*) const;
ExclusionMember exclusion_member();
template <ExclusionMember M>
struct AccessExclusion {
  friend ExclusionMember exclusion_member() { return M; }
};
template struct AccessExclusion<&LAMMPS_NS::Neighbor::exclusion>;

}  // namespace

bool neighbor_excludes(LAMMPS_NS::LAMMPS* lmp, int i, int j) {
  LAMMPS_NS::Neighbor* neighbor = lmp->neighbor;
  if (!neighbor->exclude_setting()) return false;
  LAMMPS_NS::Atom* atom = lmp->atom;
  return (neighbor->*exclusion_member())(i, j, atom->type[i], atom->type[j], atom->mask, atom->molecule) != 0;
}

void register_fix_styles(LAMMPS_NS::LAMMPS* lmp) {
  std::map<std::string, FixCreator>& fix_map = *(lmp->modify->*fix_map_member());
  // As Modify::Modify() does with style_fix.h.
#define FIX_CLASS
#define FixStyle(key, Class) fix_map[#key] = &create_fix<Class>;
#include "style_rubble.h"
#undef FixStyle
#undef FIX_CLASS
}

}  // namespace rubble
