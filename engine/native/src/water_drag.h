// Stokes drag of the water on submerged particles, through a `fix external` of its own.
//
//   rubble_drag level Z viscosity MU [group all]
//
// For a sphere of radius r whose lowest point is h = clamp(Z - (z - r), 0, 2r) below the water level
// Z, the submerged volume fraction is phi = h^2 (3r - h) / (4 r^3); the drag is
//   F = -3 pi mu d v phi,   T = -pi mu d^3 omega phi
// (Stokes' translational and rotational drag, weighted by the submerged fraction).
#pragma once

#include "lmptype.h"

namespace LAMMPS_NS {
class LAMMPS;
class FixExternal;
}  // namespace LAMMPS_NS

namespace rubble {

class WaterDrag {
 public:
  explicit WaterDrag(LAMMPS_NS::LAMMPS* lmp) : lmp_(lmp) {}
  void configure(int narg, char** arg);
  bool configured() const { return fix_ != nullptr; }
  static void callback(void* ptr, LAMMPS_NS::bigint step, int nlocal, int* tag, double** x, double** fext);

 private:
  void compute(int nlocal, double** fext);
  LAMMPS_NS::LAMMPS* lmp_;
  LAMMPS_NS::FixExternal* fix_ = nullptr;
  double level_ = 0.0;      // m
  double viscosity_ = 0.0;  // Pa s
  int groupbit_ = 1;
};

}  // namespace rubble
