// `fix ID all rubble/sync [contacts]`: the bond model's hooks into LIGGGHTS' step (the stock
// library has no hook before atoms migrate that a deck could reach). `rubble_bonds` creates it
// (as rubbleSync) and attaches itself; without an attached model the fix does nothing.
//
//   pre_exchange        before LIGGGHTS exchanges atoms between ranks: the bond list writes the
//                       state of every atom that leaves into that atom's per-atom row (fix
//                       property/atom), which travels with the atom
//   setup_pre_exchange  the same for the set-up of a run: every row is made current
//   pre_force           (with `contacts`) before the pair style runs: the bonded pairs leave
//                       LIGGGHTS' pair list (contacts native, bonded_contacts.h)
//
// Header only, in LIGGGHTS' style-header form (the FixStyle line under FIX_CLASS): style_rubble.h
// lists it, and register_fix_styles() (fix_styles.h) registers it with the others.
#ifdef FIX_CLASS

FixStyle(rubble/sync,FixRubbleSync)

#else

#ifndef RUBBLE_SYNC_FIX_H
#define RUBBLE_SYNC_FIX_H

#include <cstring>

#include "fix.h"
#include "lammps.h"

namespace rubble {

// What the fix calls: the bond model (ParallelBonds) implements these.
class BondSyncHooks {
 public:
  virtual ~BondSyncHooks() = default;
  // Every owned atom's row current (and the list dropped: the next force call rebuilds it).
  virtual void sync() = 0;
  // The rows of the owned atoms that may leave this rank current.
  virtual void pre_exchange() = 0;
  // contacts native: rubble's pairs out of LIGGGHTS' pair list (setup: a run's set-up).
  virtual void filter_pair_list(bool setup) = 0;
};

class FixRubbleSync : public LAMMPS_NS::Fix {
 public:
  FixRubbleSync(LAMMPS_NS::LAMMPS* lmp, int narg, char** arg)
      : Fix(lmp, narg, arg), contacts_(narg > 3 && std::strcmp(arg[3], "contacts") == 0) {}
  int setmask() override {
    return LAMMPS_NS::FixConst::PRE_EXCHANGE | (contacts_ ? LAMMPS_NS::FixConst::PRE_FORCE : 0);
  }
  void setup_pre_force(int) override {
    if (owner_) owner_->filter_pair_list(true);
  }
  void pre_force(int) override {
    if (owner_) owner_->filter_pair_list(false);
  }
  void setup_pre_exchange() override {
    if (owner_) owner_->sync();
  }
  void pre_exchange() override {
    if (owner_) owner_->pre_exchange();
  }

  void attach(BondSyncHooks* owner) { owner_ = owner; }

 private:
  bool contacts_;
  BondSyncHooks* owner_ = nullptr;
};

}  // namespace rubble

#endif
#endif
