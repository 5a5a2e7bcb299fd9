// Far-field freezing: intact ice far from the cone is held still and skipped, and released as the cone
// approaches or as load reaches it.
//
//   fix ID all rubble/farfield active GA frozen GF every N cone_x X0 cone_v V radius R margin M
//                              [ratio Q] [ratio_fix NAME] [initial yes|no] [log FILE]
//                              [band W damp C] [rigid yes|no] [freeze_box XLO XHI YLO YHI]
//                              [load F]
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
//   * and, with `load F` (F > 0, N), all of them at once when any frozen particle's horizontal load
//     (the walls, the cone, contacts and bonds with moving ice: everything but the frozen ice
//     itself) reaches F. Load carried on to the walls is what breaks a bounded sheet far from the
//     cone (at the far wall's corners, along the travel), which frozen ice cannot do: once the far
//     field carries a load of the order of a bond's strength, the whole sheet must deform.
// A released particle stays released. When anything changed, the fix asks for a neighbour-list
// rebuild on the next step so the pairs it had with other frozen particles appear. With `log FILE`
// rank 0 appends `step time active frozen` after every change (and at set-up).
//
// With `band W damp C` (W > 0), active particles in the last W before the frozen ice (distance d to
// the cone's waterline circle in (M - W, M], on the side the cone moves towards) feel a viscous force
// -g m v and torque -g I omega, g = C s^2, s = (d - (M - W)) / W: a layer that absorbs the waves a
// clamped frozen edge would reflect, rising from zero so that it reflects little itself. Active ice
// beyond M (released early by its bond load) gets the full rate, s = 1.
//
// With `rigid yes` the frozen ice is not held in place but moves as one rigid body: velocity Verlet
// on its mass, centre of mass and angular momentum, driven by the sum of the forces and torques on
// its particles (bonds and contacts with active ice, walls, the cone, gravity, buoyancy, drag; the
// pairs and bonds inside it are left out as before, and need not be computed, since a rigid motion
// moves no two of its particles relative to each other). It therefore carries the load on it on to
// the walls, as the bounded sheet does, and heaves and pitches with the sheet, instead of anchoring
// it. The inertia tensor is taken once per change of the frozen set (small rotations). The body's
// state is rebuilt from its particles' velocities whenever the set changes and at set-up, so it
// needs no state of its own in restart files.
//
// With `freeze_box XLO XHI YLO YHI`, only ice inside that box is ever frozen: a band along the walls
// stays active, so the sheet can fail where it meets them (its corners and edges against the walls
// are where a bounded sheet breaks far from the cone).
//
// Header only, in LIGGGHTS' style-header form (the FixStyle line under FIX_CLASS): style_rubble.h
// lists it, and register_fix_styles() (fix_styles.h) registers it.
#ifdef FIX_CLASS

FixStyle(rubble/farfield,FixRubbleFarField)

#else

#ifndef RUBBLE_FAR_FIELD_H
#define RUBBLE_FAR_FIELD_H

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
      else if (k == "rigid") rigid_ = std::string(v) == "yes";
      else if (k == "load") load_ = std::atof(v);
      else if (k == "freeze_box") {  // freeze_box XLO XHI YLO YHI: ice outside it is never frozen
        if (i + 4 >= narg) error->all(FLERR, "fix rubble/farfield: freeze_box needs 4 values");
        for (int q = 0; q < 4; ++q) box_[q] = std::atof(arg[i + 1 + q]);
        has_box_ = true;
        i += 3;
      }
      else error->all(FLERR, ("fix rubble/farfield: unknown keyword " + k).c_str());
    }
    if (nevery < 1) error->all(FLERR, "fix rubble/farfield: every must be >= 1");
    if (load_ < 0) error->all(FLERR, "fix rubble/farfield: load must be >= 0 (0: off)");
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
    return LAMMPS_NS::FixConst::END_OF_STEP | (band_ > 0 && damp_ > 0 ? LAMMPS_NS::FixConst::POST_FORCE : 0) |
           (rigid_ ? LAMMPS_NS::FixConst::INITIAL_INTEGRATE | LAMMPS_NS::FixConst::FINAL_INTEGRATE : 0);
  }

  void init() override { dtf_ = 0.5 * update->dt; }

  // Rigid frozen ice: first half kick with the forces of the last step, then drift (velocity Verlet).
  void initial_integrate(int) override {
    if (body_mass_ <= 0.0) return;
    half_kick();
    const double dt = update->dt;
    double** x = atom->x;
    double** v = atom->v;
    const int* mask = atom->mask;
    for (int i = 0; i < atom->nlocal; ++i)
      if (mask[i] & frozen_bit_)
        for (int k = 0; k < 3; ++k) x[i][k] += dt * v[i][k];
    for (int k = 0; k < 3; ++k) body_x_[k] += dt * body_v_[k];
  }

  // Second half kick with the forces of this step, which stay for the next step's first half.
  void final_integrate() override {
    if (body_mass_ <= 0.0) return;
    body_forces();
    half_kick();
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
    if (rigid_) build_body();
  }

  void end_of_step() override {
    if (release() > 0) {
      next_reneighbor = update->ntimestep + 1;
      count_and_log(false);
      if (rigid_) build_body();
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

  // Inside the box of `freeze_box` (everywhere without one).
  bool in_freeze_box(const double* x) const {
    return !has_box_ || (x[0] > box_[0] && x[0] < box_[1] && x[1] > box_[2] && x[1] < box_[3]);
  }

  // Within the margin of the cone's waterline circle, or already passed by the cone's axis (margin >= 0).
  bool near_cone(const double* x, double axis_x) const { return ahead_of_cone(x, axis_x) < margin_; }

  void freeze_far() {
    const double ax = cone_axis_x();
    double** x = atom->x;
    int* mask = atom->mask;
    for (int i = 0; i < atom->nlocal; ++i) {
      if (!(mask[i] & active_bit_) || near_cone(x[i], ax)) continue;
      if (!in_freeze_box(x[i])) continue;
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
    double** f = atom->f;
    int* mask = atom->mask;
    int changed = 0;
    // The forces of this step are complete at the end of the step.
    int overload = 0;
    if (load_ > 0) {
      const double lim2 = load_ * load_;
      for (int i = 0; i < atom->nlocal && !overload; ++i)
        overload = (mask[i] & frozen_bit_) && f[i][0] * f[i][0] + f[i][1] * f[i][1] >= lim2;
      int any = 0;
      MPI_Allreduce(&overload, &any, 1, MPI_INT, MPI_MAX, world);
      overload = any;
    }
    for (int i = 0; i < atom->nlocal; ++i) {
      if (!(mask[i] & frozen_bit_)) continue;
      if (overload || near_cone(x[i], ax) || (ratio && ratio[i] >= ratio_)) {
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

  // Mass, centre of mass, inertia tensor (about the centre; the spheres' own 2/5 m r^2 included),
  // momentum and angular momentum of the frozen particles, from their positions and velocities,
  // and the forces on them now (for the next first half kick).
  void build_body() {
    double** x = atom->x;
    double** v = atom->v;
    double** w = atom->omega;
    const double* m = atom->rmass;
    const double* rad = atom->radius;
    const int* mask = atom->mask;
    const int n = atom->nlocal;
    double mine[7] = {0, 0, 0, 0, 0, 0, 0}, all[7];  // m, m x, m v
    for (int i = 0; i < n; ++i) {
      if (!(mask[i] & frozen_bit_)) continue;
      mine[0] += m[i];
      for (int k = 0; k < 3; ++k) {
        mine[1 + k] += m[i] * x[i][k];
        mine[4 + k] += m[i] * v[i][k];
      }
    }
    MPI_Allreduce(mine, all, 7, MPI_DOUBLE, MPI_SUM, world);
    body_mass_ = all[0];
    if (body_mass_ <= 0.0) return;
    for (int k = 0; k < 3; ++k) {
      body_x_[k] = all[1 + k] / body_mass_;
      body_v_[k] = all[4 + k] / body_mass_;
    }
    double mi[9] = {0, 0, 0, 0, 0, 0, 0, 0, 0}, ai[9];  // I (6 unique: xx yy zz xy xz yz), L (3)
    for (int i = 0; i < n; ++i) {
      if (!(mask[i] & frozen_bit_)) continue;
      const double r[3] = {x[i][0] - body_x_[0], x[i][1] - body_x_[1], x[i][2] - body_x_[2]};
      const double own = 0.4 * m[i] * rad[i] * rad[i];
      mi[0] += m[i] * (r[1] * r[1] + r[2] * r[2]) + own;
      mi[1] += m[i] * (r[0] * r[0] + r[2] * r[2]) + own;
      mi[2] += m[i] * (r[0] * r[0] + r[1] * r[1]) + own;
      mi[3] -= m[i] * r[0] * r[1];
      mi[4] -= m[i] * r[0] * r[2];
      mi[5] -= m[i] * r[1] * r[2];
      const double u[3] = {v[i][0] - body_v_[0], v[i][1] - body_v_[1], v[i][2] - body_v_[2]};
      mi[6] += m[i] * (r[1] * u[2] - r[2] * u[1]) + own * w[i][0];
      mi[7] += m[i] * (r[2] * u[0] - r[0] * u[2]) + own * w[i][1];
      mi[8] += m[i] * (r[0] * u[1] - r[1] * u[0]) + own * w[i][2];
    }
    MPI_Allreduce(mi, ai, 9, MPI_DOUBLE, MPI_SUM, world);
    const double a = ai[0], b = ai[1], c = ai[2], d = ai[3], e = ai[4], f = ai[5];
    // Inverse of the symmetric [[a d e] [d b f] [e f c]] by cofactors.
    const double c00 = b * c - f * f, c01 = e * f - d * c, c02 = d * f - b * e;
    const double c11 = a * c - e * e, c12 = d * e - a * f, c22 = a * b - d * d;
    const double det = a * c00 + d * c01 + e * c02;
    if (!(det > 0.0)) error->all(FLERR, "fix rubble/farfield: the frozen ice's inertia tensor is singular");
    const double inv[9] = {c00, c01, c02, c01, c11, c12, c02, c12, c22};
    for (int k = 0; k < 9; ++k) body_iinv_[k] = inv[k] / det;
    for (int k = 0; k < 3; ++k) body_l_[k] = ai[6 + k];
    body_forces();
  }

  // Half a step of the body's momentum and angular momentum under body_f_, body_t_; then its
  // particles' velocities follow.
  void half_kick() {
    for (int k = 0; k < 3; ++k) {
      body_v_[k] += dtf_ * body_f_[k] / body_mass_;
      body_l_[k] += dtf_ * body_t_[k];
    }
    set_body_velocities();
  }

  // Total force and torque (about the centre of mass) on the frozen particles.
  void body_forces() {
    double** x = atom->x;
    double** f = atom->f;
    double** t = atom->torque;
    const int* mask = atom->mask;
    double mine[6] = {0, 0, 0, 0, 0, 0}, all[6];
    for (int i = 0; i < atom->nlocal; ++i) {
      if (!(mask[i] & frozen_bit_)) continue;
      const double r[3] = {x[i][0] - body_x_[0], x[i][1] - body_x_[1], x[i][2] - body_x_[2]};
      for (int k = 0; k < 3; ++k) mine[k] += f[i][k];
      mine[3] += r[1] * f[i][2] - r[2] * f[i][1] + t[i][0];
      mine[4] += r[2] * f[i][0] - r[0] * f[i][2] + t[i][1];
      mine[5] += r[0] * f[i][1] - r[1] * f[i][0] + t[i][2];
    }
    MPI_Allreduce(mine, all, 6, MPI_DOUBLE, MPI_SUM, world);
    for (int k = 0; k < 3; ++k) {
      body_f_[k] = all[k];
      body_t_[k] = all[3 + k];
    }
  }

  // Every frozen particle gets the body's velocity field: v = V + Omega x r, omega = Omega.
  void set_body_velocities() {
    const double* q = body_iinv_;
    const double om[3] = {q[0] * body_l_[0] + q[1] * body_l_[1] + q[2] * body_l_[2],
                          q[3] * body_l_[0] + q[4] * body_l_[1] + q[5] * body_l_[2],
                          q[6] * body_l_[0] + q[7] * body_l_[1] + q[8] * body_l_[2]};
    double** x = atom->x;
    double** v = atom->v;
    double** w = atom->omega;
    const int* mask = atom->mask;
    for (int i = 0; i < atom->nlocal; ++i) {
      if (!(mask[i] & frozen_bit_)) continue;
      const double r[3] = {x[i][0] - body_x_[0], x[i][1] - body_x_[1], x[i][2] - body_x_[2]};
      v[i][0] = body_v_[0] + om[1] * r[2] - om[2] * r[1];
      v[i][1] = body_v_[1] + om[2] * r[0] - om[0] * r[2];
      v[i][2] = body_v_[2] + om[0] * r[1] - om[1] * r[0];
      for (int k = 0; k < 3; ++k) w[i][k] = om[k];
    }
  }

  int active_bit_ = 0, frozen_bit_ = 0;
  double x0_ = 0.0, speed_ = 0.0, radius_ = 0.0, margin_ = 0.0, ratio_ = 0.0;
  double load_ = 0.0;  // release everything when a frozen particle's horizontal load reaches this, N
  double band_ = 0.0, damp_ = 0.0;  // absorbing band before the frozen ice: width, m; rate, 1/s
  std::string ratio_fix_ = "rubbleBondRatio";
  std::string log_path_;
  bool initial_ = true, initialised_ = false;
  bool rigid_ = false;  // frozen ice as one rigid body (else held in place)
  bool has_box_ = false;
  double box_[4] = {0, 0, 0, 0};  // freeze only inside x in (box_[0], box_[1]), y in (box_[2], box_[3])
  double dtf_ = 0.0;
  double body_mass_ = 0.0, body_x_[3] = {0, 0, 0}, body_v_[3] = {0, 0, 0}, body_l_[3] = {0, 0, 0};
  double body_f_[3] = {0, 0, 0}, body_t_[3] = {0, 0, 0}, body_iinv_[9] = {0, 0, 0, 0, 0, 0, 0, 0, 0};
  int last_frozen_ = -1;
};

}  // namespace rubble

#endif
#endif
