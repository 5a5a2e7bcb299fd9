// Parallel bonds on stock LIGGGHTS: `rubble_bonds key value ...` (main.cpp). ParallelBonds sets the
// bond model up and runs it step by step through a `fix external` callback; the work itself is done
// by its parts:
//
//   bond_options.h     the keywords, read and checked
//   bond_formation.h   bonds formed once, into the per-atom rows (bond_row.h: the rows' layout)
//   bond_list.h        the compact bond list (pair_list.h, one pair type for bonds and contacts):
//                      rebuild from the rows, the bond batch's input, bond_step() on flagged bonds
//   bonded_contacts.h  `contacts native`: the bonded pairs' contacts and their pair-list filter
//   load_sums.h        per owned atom, the loads of its bonds and contacts
//   row_sync.h         the lists' state back into the per-atom rows
//   bond_outputs.h     statistics, break events, per-bond dumps
//   sync_fix.h         `fix rubble/sync`, its hooks before atoms migrate and before the pair style
//
// The state of a bond is stored on both of its atoms' rows, identical bit for bit: it is the state
// as seen from the atom with the lower tag.
#pragma once

#include "bond_list.h"
#include "bond_options.h"
#include "bond_outputs.h"
#include "bonded_contacts.h"
#include "lmptype.h"
#include "row_sync.h"
#include "sync_fix.h"

namespace LAMMPS_NS {
class LAMMPS;
class FixPropertyAtom;
class FixExternal;
}  // namespace LAMMPS_NS

namespace rubble {

class ParallelBonds : public BondSyncHooks {
 public:
  explicit ParallelBonds(LAMMPS_NS::LAMMPS* lmp);
  ~ParallelBonds() override;
  ParallelBonds(const ParallelBonds&) = delete;
  ParallelBonds& operator=(const ParallelBonds&) = delete;

  // `rubble_bonds key value ...`: parse, create the fixes, register the callback.
  void configure(int narg, char** arg);
  bool configured() const { return fix_ext_ != nullptr; }

  static void callback(void* ptr, LAMMPS_NS::bigint step, int nlocal, int* tag, double** x,
                       double** fext);

  // Writes the bond list's state back to the per-atom arrays (state, stress ratios, per-atom ratio)
  // and drops the list; the next force call rebuilds it. The driver calls this after every deck
  // command, so between commands the per-atom arrays are always current.
  void sync() override;
  // Called by the rubble/sync fix before LIGGGHTS migrates atoms (pre_exchange): the per-atom
  // state of every atom that may leave this rank is made current.
  void pre_exchange() override;
  // Called by the rubble/sync fix before the pair style runs (pre_force): with `contacts native`,
  // takes every pair that is or was bonded out of LIGGGHTS' pair list (after each re-neighbouring,
  // at set-up, and once right after the bonds formed); rubble computes their contacts itself.
  void filter_pair_list(bool setup) override;

  BondStats stats() const { return outputs_.stats(formed_); }                         // collective
  void flush(LAMMPS_NS::bigint step) { outputs_.flush(step, formed_); }               // collective
  void dump_bonds(const char* path) const { outputs_.dump_bonds(path, formed_); }     // collective

 private:
  void create_fixes();
  void ensure_ghost_cutoff();
  void compute(LAMMPS_NS::bigint step, double** fext);
  void rebuild(LAMMPS_NS::bigint step);
  void exact_step(int b, LAMMPS_NS::bigint step, bool increment, double dt);

  LAMMPS_NS::LAMMPS* lmp_;
  BondOptions opts_;
  BondList bonds_;
  BondedContacts contacts_;
  RowSync rows_;
  BondOutputs outputs_;

  LAMMPS_NS::FixExternal* fix_ext_ = nullptr;
  LAMMPS_NS::FixPropertyAtom* fix_state_ = nullptr;
  LAMMPS_NS::FixPropertyAtom* fix_count_ = nullptr;
  LAMMPS_NS::FixPropertyAtom* fix_ratio_ = nullptr;

  bool formed_ = false;
  bool formed_checked_ = false;
  LAMMPS_NS::bigint last_step_ = -1;

  // RUBBLE_BOND_PROFILE set in the environment: CPU seconds spent in each part of the callback
  // (rebuild, batch, flagged bonds, per-atom sums, rows for outputs), printed by each rank at exit.
  bool profile_ = false;
  double prof_[6] = {0, 0, 0, 0, 0, 0};  // ... and contacts
  long prof_steps_ = 0, prof_rebuilds_ = 0, prof_flagged_ = 0;
};

}  // namespace rubble
