// Far-field freezing: intact ice far from the cone is held still and skipped, and released as the cone
// approaches or as load reaches it.
//
//   fix ID all rubble/farfield active GA frozen GF every N cone_x X0 cone_v V radius R margin M
//                              [ratio Q] [ratio_fix NAME] [initial yes|no] [log FILE]
//                              [band W damp C]
//
// Particles in group GF ("frozen") are not integrated (the deck integrates GA only) and their pairs
// with each other are excluded from the neighbour lists (`neigh_modify exclude group GF GF`); the bond
// model skips bonds with both ends frozen. A frozen particle therefore holds its place like the
// rigid, bounded sheet behind it: it carries load to the walls without deforming.
//
// With `initial yes` the fix freezes, at set-up, every particle farther than M from the cone's
// waterline circle (axis at x = X0 + V t, y = 0, radius R) on the side the cone moves towards, and
// zeroes its velocity and spin. Every N steps it releases (moves from GF to GA) every frozen particle
//   * closer than M to the cone's waterline circle at that time, or behind the axis, or
//   * whose largest bond stress ratio (per-atom vector NAME, default rubbleBondRatio, if it exists)
//     reaches Q: load has reached it, so the sheet around it must deform.
// A released particle stays released. When anything changed, the fix asks for a neighbour-list
// rebuild on the next step so the pairs it had with other frozen particles appear. With `log FILE`
// rank 0 appends `step time active frozen` after every change (and at set-up).
//
// With `band W damp C` (W > 0), active particles in the last W before the frozen ice (distance d to
// the cone's waterline circle in (M - W, M], on the side the cone moves towards) feel a viscous force
// -g m v and torque -g I omega, g = C s^2, s = (d - (M - W)) / W: a layer that absorbs the waves a
// clamped frozen edge would reflect, rising from zero so that it reflects little itself. Active ice
// beyond M (released early by its bond load) gets the full rate, s = 1.
#pragma once

#include <mpi.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "atom.h"
#include "error.h"
#include "fix.h"
#include "group.h"
#include "lammps.h"
#include "modify.h"
#include "update.h"

namespace rubble {

class FixRubbleFarField : public LAMMPS_NS::Fix {
 public:
  FixRubbleFarField(LAMMPS_NS::LAMMPS* lmp, int narg, char** arg) : Fix(lmp, narg, arg) {
    std::string active, frozen;
    for (int i = 3; i < narg; i += 2) {
      if (i + 1 >= narg) error->all(FLERR, "fix rubble/farfield: keywords need values");
      const std::string k = arg[i];
      const char* v = arg[i + 1];
      if (k == "active") active = v;
      else if (k == "frozen") frozen = v;
      else if (k == "every") nevery = std::atoi(v);
      else if (k == "cone_x") x0_ = std::atof(v);
      else if (k == "cone_v") speed_ = std::atof(v);
      else if (k == "radius") radius_ = std::atof(v);
      else if (k == "margin") margin_ = std::atof(v);
      else if (k == "ratio") ratio_ = std::atof(v);
      else if (k == "ratio_fix") ratio_fix_ = v;
      else if (k == "initial") initial_ = std::string(v) == "yes";
      else if (k == "log") log_path_ = v;
      else if (k == "band") band_ = std::atof(v);
      else if (k == "damp") damp_ = std::atof(v);
      else error->all(FLERR, ("fix rubble/farfield: unknown keyword " + k).c_str());
    }
    if (nevery < 1) error->all(FLERR, "fix rubble/farfield: every must be >= 1");
    if (margin_ < 0 || radius_ < 0) error->all(FLERR, "fix rubble/farfield: radius and margin must be >= 0");
    if (band_ < 0 || damp_ < 0 || band_ > margin_)
      error->all(FLERR, "fix rubble/farfield: band must be in [0, margin] and damp >= 0");
    const int ga = group->find(active.c_str()), gf = group->find(frozen.c_str());
    if (ga < 0 || gf < 0) error->all(FLERR, "fix rubble/farfield: active and frozen must name groups");
    active_bit_ = group->bitmask[ga];
    frozen_bit_ = group->bitmask[gf];
    force_reneighbor = 1;
    next_reneighbor = -1;
  }

  int setmask() override {
    return LAMMPS_NS::FixConst::END_OF_STEP | (band_ > 0 && damp_ > 0 ? LAMMPS_NS::FixConst::POST_FORCE : 0);
  }

  void post_force(int) override {
    const double ax = cone_axis_x(), inner = margin_ - band_;
    double** x = atom->x;
    double** v = atom->v;
    double** f = atom->f;
    double** w = atom->omega;
    double** t = atom->torque;
    const double* m = atom->rmass;
    const double* r = atom->radius;
    const int* mask = atom->mask;
    for (int i = 0; i < atom->nlocal; ++i) {
      if (!(mask[i] & active_bit_)) continue;
      const double d = ahead_of_cone(x[i], ax);
      if (d <= inner) continue;  // behind the axis too (d = -1 <= inner)
      const double s = d >= margin_ ? 1.0 : (d - inner) / band_;
      const double gm = damp_ * s * s * m[i];
      const double gi = 0.4 * gm * r[i] * r[i];  // solid sphere: I = 2/5 m r^2
      for (int k = 0; k < 3; ++k) {
        f[i][k] -= gm * v[i][k];
        t[i][k] -= gi * w[i][k];
      }
    }
  }

  void setup(int) override {
    if (initial_ && !initialised_) {
      freeze_far();
      initialised_ = true;
    }
    count_and_log(true);
  }

  void end_of_step() override {
    if (release() > 0) {
      next_reneighbor = update->ntimestep + 1;
      count_and_log(false);
    }
  }

 private:
  double cone_axis_x() const { return x0_ + speed_ * static_cast<double>(update->ntimestep) * update->dt; }

  // Distance of x from the cone's waterline circle on the side the cone moves towards; -1 where the
  // cone's axis has already passed it.
  double ahead_of_cone(const double* x, double axis_x) const {
    const double dx = x[0] - axis_x;
    if (dx * speed_ <= 0.0) return -1.0;
    return std::sqrt(dx * dx + x[1] * x[1]) - radius_;
  }

  // Within the margin of the cone's waterline circle, or already passed by the cone's axis (margin >= 0).
  bool near_cone(const double* x, double axis_x) const { return ahead_of_cone(x, axis_x) < margin_; }

  void freeze_far() {
    const double ax = cone_axis_x();
    double** x = atom->x;
    int* mask = atom->mask;
    for (int i = 0; i < atom->nlocal; ++i) {
      if (!(mask[i] & active_bit_) || near_cone(x[i], ax)) continue;
      mask[i] = (mask[i] & ~active_bit_) | frozen_bit_;
      for (int k = 0; k < 3; ++k) atom->v[i][k] = atom->omega[i][k] = 0.0;
    }
  }

  int release() {
    const double ax = cone_axis_x();
    const double* ratio = nullptr;
    if (ratio_ > 0) {
      const int ifix = modify->find_fix(ratio_fix_.c_str());
      if (ifix >= 0) ratio = modify->fix[ifix]->vector_atom;
    }
    double** x = atom->x;
    int* mask = atom->mask;
    int changed = 0;
    for (int i = 0; i < atom->nlocal; ++i) {
      if (!(mask[i] & frozen_bit_)) continue;
      if (near_cone(x[i], ax) || (ratio && ratio[i] >= ratio_)) {
        mask[i] = (mask[i] & ~frozen_bit_) | active_bit_;
        ++changed;
      }
    }
    int all = 0;
    MPI_Allreduce(&changed, &all, 1, MPI_INT, MPI_SUM, world);
    return all;
  }

  void count_and_log(bool always) {
    int mine[2] = {0, 0}, all[2];
    for (int i = 0; i < atom->nlocal; ++i) {
      if (atom->mask[i] & active_bit_) ++mine[0];
      if (atom->mask[i] & frozen_bit_) ++mine[1];
    }
    MPI_Allreduce(mine, all, 2, MPI_INT, MPI_SUM, world);
    int me = 0;
    MPI_Comm_rank(world, &me);
    if (me != 0 || log_path_.empty() || (!always && all[1] == last_frozen_)) return;
    last_frozen_ = all[1];
    if (FILE* f = std::fopen(log_path_.c_str(), "a")) {
      std::fprintf(f, BIGINT_FORMAT " %.9g %d %d\n", update->ntimestep,
                   static_cast<double>(update->ntimestep) * update->dt, all[0], all[1]);
      std::fclose(f);
    }
  }

  int active_bit_ = 0, frozen_bit_ = 0;
  double x0_ = 0.0, speed_ = 0.0, radius_ = 0.0, margin_ = 0.0, ratio_ = 0.0;
  double band_ = 0.0, damp_ = 0.0;  // absorbing band before the frozen ice: width, m; rate, 1/s
  std::string ratio_fix_ = "rubbleBondRatio";
  std::string log_path_;
  bool initial_ = true, initialised_ = false;
  int last_frozen_ = -1;
};

}  // namespace rubble
