// Run-time guards: stop a run that has gone numerically wrong, with one line that says what, when
// and where, before LIGGGHTS crashes on NaN coordinates or writes garbage metrics.
//
//   fix ID all rubble/guard every N speed V_MAX energy KE_MAX
//
// Every N steps (end of step) the owned particles are scanned for
//   * a position, velocity or spin that is not finite                 -> "not finite"
//   * a position outside a fixed face of the simulation box            -> "left the domain"
//   * a speed above V_MAX, m/s (no physical cause in the scene gives it)-> "speed"
//   * a total kinetic energy (translation + rotation) above KE_MAX, J -> "kinetic energy"
// and the run stops on every rank with LIGGGHTS' error->all and a message that starts with
// "rubble guard:", names the particle (tag, position), the step, the time and the time step.
// V_MAX and KE_MAX come from the engine (engine/guards.py), which also words the suggestion.
//
// Header only, in LIGGGHTS' style-header form (the FixStyle line under FIX_CLASS): style_rubble.h
// lists it, and register_fix_styles() (fix_styles.h) registers it.
#ifdef FIX_CLASS

FixStyle(rubble/guard,FixRubbleGuard)

#else

#ifndef RUBBLE_RUN_GUARD_H
#define RUBBLE_RUN_GUARD_H

#include <mpi.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>

#include "atom.h"
#include "domain.h"
#include "error.h"
#include "fix.h"
#include "lammps.h"
#include "modify.h"
#include "update.h"

namespace rubble {

class FixRubbleGuard : public LAMMPS_NS::Fix {
 public:
  FixRubbleGuard(LAMMPS_NS::LAMMPS* lmp, int narg, char** arg) : Fix(lmp, narg, arg) {
    for (int i = 3; i < narg; i += 2) {
      if (i + 1 >= narg) error->all(FLERR, "fix rubble/guard: every N speed V energy E");
      const std::string k = arg[i];
      const double val = std::atof(arg[i + 1]);
      if (k == "every") nevery = std::atoi(arg[i + 1]);
      else if (k == "speed") speed_max_ = val;
      else if (k == "energy") energy_max_ = val;
      else error->all(FLERR, ("fix rubble/guard: unknown keyword " + k).c_str());
    }
    if (nevery < 1) error->all(FLERR, "fix rubble/guard: every must be >= 1");
  }

  int setmask() override { return LAMMPS_NS::FixConst::END_OF_STEP; }

  void end_of_step() override { check(); }

 private:
  enum Kind { kNone = 0, kNonFinite = 1, kOutside = 2, kSpeed = 3, kEnergy = 4 };

  void check() {
    double** x = atom->x;
    double** v = atom->v;
    double** w = atom->omega;
    const double* m = atom->rmass;
    const double* r = atom->radius;
    const int* mask = atom->mask;
    const int n = atom->nlocal;
    const double* lo = domain->boxlo;
    const double* hi = domain->boxhi;
    int kind = kNone, worst = -1;
    double vmax2 = 0.0, ke = 0.0;
    int fastest = -1;
    for (int i = 0; i < n; ++i) {
      if (!(mask[i] & groupbit)) continue;
      bool finite = true;
      for (int k = 0; k < 3; ++k)
        finite = finite && std::isfinite(x[i][k]) && std::isfinite(v[i][k]) && std::isfinite(w[i][k]);
      if (!finite) {
        kind = kNonFinite;
        worst = i;
        break;
      }
      if (kind == kNone) {
        // a shrink-wrapped face (LIGGGHTS boundary s or m) follows the atoms at the next reneighbouring,
        // so an atom past it in between is not outside
        for (int k = 0; k < 3; ++k)
          if ((x[i][k] < lo[k] && domain->boundary[k][0] == 1) ||
              (x[i][k] > hi[k] && domain->boundary[k][1] == 1)) {
            kind = kOutside;
            worst = i;
          }
      }
      const double v2 = v[i][0] * v[i][0] + v[i][1] * v[i][1] + v[i][2] * v[i][2];
      const double w2 = w[i][0] * w[i][0] + w[i][1] * w[i][1] + w[i][2] * w[i][2];
      ke += 0.5 * m[i] * (v2 + 0.4 * r[i] * r[i] * w2);
      if (v2 > vmax2) {
        vmax2 = v2;
        fastest = i;
      }
    }
    if (kind == kNone && speed_max_ > 0 && vmax2 > speed_max_ * speed_max_) {
      kind = kSpeed;
      worst = fastest;
    }
    // The most serious finding of any rank wins; ties go to the lowest rank.
    int mine[2] = {kind, comm_rank()}, all[2];
    MPI_Allreduce(mine, all, 1, MPI_2INT, MPI_MAXLOC, world);
    double ke_all = 0.0;
    MPI_Allreduce(&ke, &ke_all, 1, MPI_DOUBLE, MPI_SUM, world);
    if (all[0] == kNone && energy_max_ > 0 && ke_all > energy_max_) all[0] = kEnergy;
    if (all[0] == kNone) return;

    char msg[512] = {0};
    const double t = static_cast<double>(update->ntimestep) * update->dt;
    const int root = all[0] == kEnergy ? 0 : all[1];
    if (comm_rank() == root) {
      if (all[0] == kEnergy) {
        std::snprintf(msg, sizeof msg,
                      "rubble guard: kinetic energy %.3g J exceeds %.3g J (more than the cone and gravity "
                      "can supply) at step " BIGINT_FORMAT ", t = %.6g s; time step %.3g s",
                      ke_all, energy_max_, update->ntimestep, t, update->dt);
      } else {
        const int i = worst;
        const double sp = std::sqrt(v[i][0] * v[i][0] + v[i][1] * v[i][1] + v[i][2] * v[i][2]);
        const char* what = all[0] == kNonFinite ? "has a position, velocity or spin that is not finite"
                           : all[0] == kOutside ? "left the domain"
                                                : "moves faster than the scene allows";
        char extra[96] = {0};
        if (all[0] == kSpeed)
          std::snprintf(extra, sizeof extra, " (%.3g m/s, limit %.3g m/s)", sp, speed_max_);
        std::snprintf(msg, sizeof msg,
                      "rubble guard: particle %d %s%s at step " BIGINT_FORMAT ", t = %.6g s, at x = (%.4g, "
                      "%.4g, %.4g) m; time step %.3g s",
                      atom->tag[i], what, extra, update->ntimestep, t, x[i][0], x[i][1], x[i][2], update->dt);
      }
    }
    MPI_Bcast(msg, sizeof msg, MPI_CHAR, root, world);
    error->all(FLERR, msg);
  }

  int comm_rank() const {
    int me = 0;
    MPI_Comm_rank(world, &me);
    return me;
  }

  double speed_max_ = 0.0;
  double energy_max_ = 0.0;
};

}  // namespace rubble

#endif
#endif
