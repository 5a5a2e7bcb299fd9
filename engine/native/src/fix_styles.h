// Adding fix styles of rubble's own to the stock libliggghts at run time (no LIGGGHTS rebuild).
//
// Modify keeps its style table (`fix_map`) private. An explicit template instantiation may name a
// private member (standard C++), which is how this header reaches it. Header only; include it from
// one translation unit (main.cpp).
#pragma once

#include <map>
#include <string>

#include "fix.h"
#include "lammps.h"
#include "modify.h"

namespace rubble {

using FixCreator = LAMMPS_NS::Fix* (*)(LAMMPS_NS::LAMMPS*, int, char**);

namespace fix_styles_detail {
using FixMapMember = std::map<std::string, FixCreator>* LAMMPS_NS::Modify::*;
FixMapMember fix_map_member();
template <FixMapMember M>
struct Access {
  friend FixMapMember fix_map_member() { return M; }
};
template struct Access<&LAMMPS_NS::Modify::fix_map>;
}  // namespace fix_styles_detail

template <class F>
LAMMPS_NS::Fix* create_fix(LAMMPS_NS::LAMMPS* lmp, int narg, char** arg) {
  return new F(lmp, narg, arg);
}

// After this, `fix ID group NAME ...` in a deck creates an F.
template <class F>
void register_fix_style(LAMMPS_NS::LAMMPS* lmp, const char* name) {
  std::map<std::string, FixCreator>* styles = lmp->modify->*fix_styles_detail::fix_map_member();
  (*styles)[name] = &create_fix<F>;
}

}  // namespace rubble
