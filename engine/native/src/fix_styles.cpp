#include "fix_styles.h"

#include <map>
#include <string>

#include "modify.h"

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

}  // namespace

void register_fix_style(LAMMPS_NS::LAMMPS* lmp, const char* name, FixCreator create) {
  std::map<std::string, FixCreator>* styles = lmp->modify->*fix_map_member();
  (*styles)[name] = create;
}

}  // namespace rubble
