#include "parallel_bond.h"

#include <mpi.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <string>

#include "atom.h"
#include "bond_batch.h"
#include "bond_formation.h"
#include "comm.h"
#include "contact_batch.h"
#include "error.h"
#include "fix_external.h"
#include "fix_property_atom.h"
#include "input.h"
#include "lammps.h"
#include "load_sums.h"
#include "modify.h"
#include "neighbor.h"
#include "output.h"
#include "update.h"

using LAMMPS_NS::bigint;

namespace rubble {

namespace {

constexpr const char* kFixState = "rubbleBondState";
constexpr const char* kFixCount = "rubbleBondCount";
constexpr const char* kFixRatio = "rubbleBondRatio";
constexpr const char* kFixExt = "rubbleBonds";
constexpr const char* kFixSync = "rubbleSync";

void run_command(LAMMPS_NS::LAMMPS* lmp, const std::string& cmd) { lmp->input->one(cmd.c_str()); }

LAMMPS_NS::Fix* find_fix(LAMMPS_NS::LAMMPS* lmp, const char* id) {
  const int i = lmp->modify->find_fix(id);
  return i < 0 ? nullptr : lmp->modify->fix[i];
}

// CPU time of this thread: the parts of the callback are timed without the time other processes
// take from this one on a shared machine.
double now_s() {
  timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

}  // namespace

ParallelBonds::ParallelBonds(LAMMPS_NS::LAMMPS* lmp)
    : lmp_(lmp), bonds_(lmp), contacts_(lmp), rows_(lmp), outputs_(lmp),
      profile_(std::getenv("RUBBLE_BOND_PROFILE") != nullptr) {}

ParallelBonds::~ParallelBonds() {
  if (profile_ && prof_steps_ > 0)
    std::fprintf(
        stderr,
        "RUBBLE_BOND_PROFILE rank %d: %ld steps, %ld list rebuilds, %ld flagged bond-steps, %d bonds; "
        "CPU seconds: rebuild %.4f batch %.4f flagged %.4f sums %.4f rows %.4f contacts %.4f total %.4f\n",
        lmp_->comm->me, prof_steps_, prof_rebuilds_, prof_flagged_, bonds_.size(), prof_[0], prof_[1],
        prof_[2], prof_[3], prof_[4], prof_[5],
        prof_[0] + prof_[1] + prof_[2] + prof_[3] + prof_[4] + prof_[5]);
}

// --- Set-up ---------------------------------------------------------------------------------------

void ParallelBonds::configure(int narg, char** arg) {
  if (configured()) lmp_->error->all(FLERR, "rubble_bonds: bonds are already configured");
  opts_ = parse_bond_options(lmp_, narg, arg);
  outputs_.open(opts_);
  create_fixes();
  bonds_.configure(&opts_, fix_state_, fix_count_);
  contacts_.configure(&opts_, fix_state_);
  rows_.configure(&opts_, &bonds_, opts_.contacts ? &contacts_ : nullptr, fix_state_, fix_ratio_);
  outputs_.attach(fix_state_);
  ensure_ghost_cutoff();
}

void ParallelBonds::create_fixes() {
  // Per-atom state: restart yes, no ghost communication (a bond is evaluated from the copy held
  // by an owned atom).
  std::string cmd = std::string("fix ") + kFixState + " all property/atom " + kFixState + " vector yes no no";
  const int nvalues = kHead + kSlot * opts_.maxb;
  for (int i = 0; i < nvalues; ++i) cmd += " 0";
  run_command(lmp_, cmd);
  run_command(lmp_, std::string("fix ") + kFixCount + " all property/atom " + kFixCount +
                    " scalar yes no no 0");
  run_command(lmp_, std::string("fix ") + kFixRatio + " all property/atom " + kFixRatio +
                    " scalar yes no no 0");
  run_command(lmp_, std::string("fix ") + kFixExt + " all external pf/callback 1 1");
  // rubble/sync is registered with rubble's other styles (fix_styles.h, style_rubble.h).
  run_command(lmp_, std::string("fix ") + kFixSync + " all rubble/sync" +
                    (opts_.contacts ? " contacts" : ""));
  LAMMPS_NS::Fix* sync = find_fix(lmp_, kFixSync);
  if (!sync || std::strcmp(sync->style, "rubble/sync") != 0)
    lmp_->error->all(FLERR, "rubble_bonds: fix rubbleSync is not a rubble/sync fix");
  static_cast<FixRubbleSync*>(sync)->attach(this);
  fix_state_ = static_cast<LAMMPS_NS::FixPropertyAtom*>(find_fix(lmp_, kFixState));
  fix_count_ = static_cast<LAMMPS_NS::FixPropertyAtom*>(find_fix(lmp_, kFixCount));
  fix_ratio_ = static_cast<LAMMPS_NS::FixPropertyAtom*>(find_fix(lmp_, kFixRatio));
  fix_ext_ = static_cast<LAMMPS_NS::FixExternal*>(find_fix(lmp_, kFixExt));
  fix_ext_->set_callback(&ParallelBonds::callback, this);
}

void ParallelBonds::ensure_ghost_cutoff() {
  // Bond partners must be owned or ghost atoms: the ghost shell has to reach past the longest bond
  // that can still be intact. Velocities of ghosts are needed for the relative motion.
  double rmax_local = 0.0;
  for (int i = 0; i < lmp_->atom->nlocal; ++i) rmax_local = std::max(rmax_local, lmp_->atom->radius[i]);
  double rmax = 0.0;
  MPI_Allreduce(&rmax_local, &rmax, 1, MPI_DOUBLE, MPI_MAX, lmp_->world);
  const double need = 2.0 * rmax * std::max(opts_.cutoff, 1.0 + opts_.max_stretch) * 1.05;
  if (lmp_->comm->cutghostuser < need || !lmp_->comm->ghost_velocity) {
    char buf[128];
    std::snprintf(buf, sizeof buf, "communicate single vel yes cutoff %.9g",
                  std::max(need, lmp_->comm->cutghostuser));
    run_command(lmp_, buf);
  }
}

// --- The rubble/sync hooks ------------------------------------------------------------------------

void ParallelBonds::sync() { rows_.sync(); }

void ParallelBonds::pre_exchange() { rows_.pre_exchange(); }

void ParallelBonds::filter_pair_list(bool setup) {
  if (opts_.contacts) contacts_.filter_pair_list(setup, formed_);
}

// --- Per step ---------------------------------------------------------------------------------------

void ParallelBonds::callback(void* ptr, bigint step, int, int*, double**, double** fext) {
  static_cast<ParallelBonds*>(ptr)->compute(step, fext);
}

void ParallelBonds::rebuild(bigint step) {
  // The old list goes back into the rows of the atoms owned now, then the lists are read from them.
  bonds_.check_arrivals(step);
  if (bonds_.valid()) rows_.write_rows_by_tag();
  bonds_.rebuild(step);
  if (opts_.contacts) contacts_.rebuild(bonds_.pairs(), lmp_->neighbor->ago == 0);
  bonds_.mark_built();
}

void ParallelBonds::exact_step(int b, bigint step, bool increment, double dt) {
  BreakEvent event;
  if (bonds_.exact_step(b, step, increment, dt, event)) outputs_.add_event(event);
}

void ParallelBonds::compute(bigint step, double** fext) {
  LAMMPS_NS::Atom* atom = lmp_->atom;
  const int nlocal = atom->nlocal;

  if (!formed_checked_) {
    // After a restart the state says whether bonds were already formed; they never form twice.
    double mine = 0.0;
    for (int i = 0; i < nlocal; ++i) mine = std::max(mine, fix_state_->array_atom[i][0]);
    double any = 0.0;
    MPI_Allreduce(&mine, &any, 1, MPI_DOUBLE, MPI_MAX, lmp_->world);
    formed_ = any > 0.0;
    formed_checked_ = true;
  }
  if (!formed_ && step >= opts_.form_step) {
    form_bonds(lmp_, fix_state_->array_atom, opts_);
    formed_ = true;
    contacts_.bonds_formed();
  }
  if (!formed_) {
    for (int i = 0; i < nlocal; ++i) fext[i][0] = fext[i][1] = fext[i][2] = 0.0;
    return;
  }

  // A set-up call (start of every run, after a restart too) recomputes the forces of the current
  // step: evaluate the stored state, do not advance it. A repeated step would advance it twice.
  const bool increment = !lmp_->update->setupflag && step != last_step_;
  if (increment) last_step_ = step;
  const double dt = lmp_->update->dt;

  // RUBBLE_BOND_PROFILE: CPU time of each part of this callback, printed at exit.
  double tp[6] = {0, 0, 0, 0, 0, 0};
  if (profile_) tp[0] = now_s();
  // Local indices change only when LIGGGHTS re-neighbours (exchange, sort, borders: ago == 0).
  if (bonds_.stale(nlocal, atom->nghost, lmp_->neighbor->ago, dt)) {
    rebuild(step);
    ++prof_rebuilds_;
  }
  if (profile_) tp[1] = tp[2] = now_s();

  // `contacts native`: the pairs' contacts. fused: in double with uniform lists every bond's loads
  // include its contact's (the bond batch adds it; set-up calls and re-run bonds add the same bits),
  // and only broken bonds' contacts are summed apart; otherwise every contact is summed apart.
  const bool with_contacts = opts_.contacts && contacts_.active();
  const bool fused = with_contacts && !opts_.mixed && bonds_.uniform() && contacts_.fusable();
  const int nb = bonds_.size();
  int* flagged = bonds_.flagged();
  double t_contacts = 0.0;
  if (increment) {
    BatchIn in = bonds_.batch_input(dt);
    // fused: the bond batch computes the bonds' contacts (pairs [0, nb)) from the atom data it
    // gathers anyway; the contact batch the rest.
    ContactBatchIn cin;
    if (with_contacts) cin = contacts_.input(true, dt);
    if (fused) in.contact = &cin;
    const int nflag = nb > 0 ? bond_batch(in, bonds_.uniform(), opts_.params.damping > 0.0) : 0;
    if (with_contacts) {
      const double t0 = profile_ ? now_s() : 0.0;
      contacts_.compute(cin, fused ? nb : 0);
      if (profile_) t_contacts = now_s() - t0;
    }
    if (profile_) tp[2] = now_s();
    ++prof_steps_;
    prof_flagged_ += nflag;
    // Flagged bonds (breaking, stretched, or a rare branch of the kernel) go through bond_step();
    // the loads of those that stay intact then come from the batch's expressions, as for all others.
    int nre = 0;
    for (int k = 0; k < nflag; ++k) {
      const int b = flagged[k];
      exact_step(b, step, true, dt);
      if (bonds_.alive(b)) flagged[nre++] = b;
    }
    bonds_.batch_loads(flagged, nre, fused, contacts_.loads(), contacts_.stride());
  } else {
    if (with_contacts) {
      const double t0 = profile_ ? now_s() : 0.0;
      contacts_.compute(contacts_.input(false, dt), 0);
      if (profile_) t_contacts = now_s() - t0;
    }
    // Set-up call: bond_step() checks every bond (stretch limit) and computes its exact stress
    // ratio; the loads come from the batch's expressions, as on every step.
    int nre = 0;
    for (int b = 0; b < nb; ++b)
      if (bonds_.alive(b)) {
        exact_step(b, step, false, dt);
        flagged[nre++] = b;
      }
    bonds_.batch_loads(flagged, nre, fused, contacts_.loads(), contacts_.stride());
  }

  if (profile_) tp[3] = now_s();
  LoadSumsIn sums;
  sums.nlocal = nlocal;
  sums.bonds = &bonds_.pairs();
  sums.mixed = opts_.mixed;
  sums.loads = bonds_.loads();
  sums.loads_f = bonds_.loads_f();
  sums.stride = bonds_.stride();
  sums.contacts = fused ? ContactLoads::kInBondLoads
                        : with_contacts ? ContactLoads::kApart : ContactLoads::kNone;
  sums.pairs = &contacts_.pairs();
  sums.cloads = contacts_.loads();
  sums.cstride = contacts_.stride();
  sum_loads(sums, fext, atom->torque);

  // Outputs (thermo, dumps, restart files) at the end of this step, or right after a set-up call,
  // read the per-atom arrays: make them current.
  if (profile_) tp[4] = now_s();
  if (!increment || step == lmp_->output->next) rows_.write_rows_and_ratios();
  else if (opts_.ratio_every > 0 && step % opts_.ratio_every == 0) rows_.write_ratios();
  if (profile_) {
    tp[5] = now_s();
    for (int k = 0; k < 5; ++k) prof_[k] += tp[k + 1] - tp[k];
    prof_[increment ? 1 : 2] -= t_contacts;  // the contact batch apart (a fused part stays in batch)
    prof_[5] += t_contacts;
  }
}

}  // namespace rubble
