#include "fix_styles.h"

#include <map>
#include <string>

#include "atom.h"
#include "modify.h"
#include "neighbor.h"

namespace rubble {

namespace {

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

void register_fix_style(LAMMPS_NS::LAMMPS* lmp, const char* name, FixCreator create) {
  std::map<std::string, FixCreator>* styles = lmp->modify->*fix_map_member();
  (*styles)[name] = create;
}

}  // namespace rubble
