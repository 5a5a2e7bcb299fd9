#include "water_drag.h"

#include <cmath>
#include <cstdlib>
#include <string>

#include "atom.h"
#include "error.h"
#include "fix_external.h"
#include "group.h"
#include "input.h"
#include "lammps.h"
#include "modify.h"

namespace rubble {

namespace {
constexpr double kPi = 3.14159265358979323846;
constexpr const char* kFix = "rubbleDrag";
}  // namespace

void WaterDrag::configure(int narg, char** arg) {
  if (configured()) lmp_->error->all(FLERR, "rubble_drag: drag is already configured");
  if (narg % 2 != 0) lmp_->error->all(FLERR, "rubble_drag: expected key value pairs");
  bool have_level = false, have_mu = false;
  std::string group = "all";
  for (int i = 0; i < narg; i += 2) {
    const std::string key = arg[i];
    char* end = nullptr;
    const double v = std::strtod(arg[i + 1], &end);
    const bool number = end != arg[i + 1] && *end == '\0' && std::isfinite(v);
    if (key == "level" && number) {
      level_ = v;
      have_level = true;
    } else if (key == "viscosity" && number && v >= 0) {
      viscosity_ = v;
      have_mu = true;
    } else if (key == "group") {
      group = arg[i + 1];
    } else {
      lmp_->error->all(FLERR, ("rubble_drag: bad keyword or value: " + key + " " + arg[i + 1]).c_str());
    }
  }
  if (!have_level || !have_mu) lmp_->error->all(FLERR, "rubble_drag: level and viscosity are required");
  const int igroup = lmp_->group->find(group.c_str());
  if (igroup < 0) lmp_->error->all(FLERR, ("rubble_drag: no group " + group).c_str());
  groupbit_ = lmp_->group->bitmask[igroup];
  lmp_->input->one((std::string("fix ") + kFix + " all external pf/callback 1 1").c_str());
  fix_ = static_cast<LAMMPS_NS::FixExternal*>(lmp_->modify->fix[lmp_->modify->find_fix(kFix)]);
  fix_->set_callback(&WaterDrag::callback, this);
}

void WaterDrag::callback(void* ptr, LAMMPS_NS::bigint, int nlocal, int*, double**, double** fext) {
  static_cast<WaterDrag*>(ptr)->compute(nlocal, fext);
}

void WaterDrag::compute(int nlocal, double** fext) {
  LAMMPS_NS::Atom* atom = lmp_->atom;
  double** x = atom->x;
  double** v = atom->v;
  double** omega = atom->omega;
  double** torque = atom->torque;
  double* radius = atom->radius;
  int* mask = atom->mask;
  for (int i = 0; i < nlocal; ++i) {
    fext[i][0] = fext[i][1] = fext[i][2] = 0.0;
    if (!(mask[i] & groupbit_)) continue;
    const double r = radius[i];
    double h = level_ - (x[i][2] - r);
    if (h <= 0.0) continue;
    if (h > 2.0 * r) h = 2.0 * r;
    const double phi = h * h * (3.0 * r - h) / (4.0 * r * r * r);
    const double d = 2.0 * r;
    const double ct = 3.0 * kPi * viscosity_ * d * phi;
    const double cr = kPi * viscosity_ * d * d * d * phi;
    for (int k = 0; k < 3; ++k) {
      fext[i][k] = -ct * v[i][k];
      torque[i][k] -= cr * omega[i][k];
    }
  }
}

}  // namespace rubble
