// `contacts native`: the Hertz-Mindlin contacts of every pair that is or was bonded, computed by
// the driver instead of LIGGGHTS' pair style (docs/native.md, "Contacts of bonded neighbours").
//
// The pair list: pairs [0, nb) are the bonds of the bond list, in its order (so the bond batch can
// compute their contacts, and their loads are summed with the bonds'); after them every broken bond
// whose partner is in sight. Every formed slot, intact or broken, once per rank. The shear history
// lives here between rebuilds (SoA) and in the slots' fields 11-13 (RowSync writes it back).
#pragma once

#include <cstdint>
#include <vector>

#include "bond_options.h"
#include "contact_batch.h"
#include "contact_kernel.h"
#include "pair_list.h"

namespace LAMMPS_NS {
class LAMMPS;
class FixPropertyAtom;
}  // namespace LAMMPS_NS

namespace rubble {

class BondedContacts {
 public:
  explicit BondedContacts(LAMMPS_NS::LAMMPS* lmp) : lmp_(lmp) {}
  void configure(const BondOptions* opts, LAMMPS_NS::FixPropertyAtom* state) {
    opts_ = opts;
    fix_state_ = state;
  }

  // Called before the pair style runs (rubble/sync's pre_force): takes every pair that is or was
  // bonded out of LIGGGHTS' pair list, after each re-neighbouring, at set-up (setup), and once right
  // after the bonds formed (formed: they have formed). A pair is rubble's once its atoms are
  // bonded, for good.
  void filter_pair_list(bool setup, bool formed);
  // The bonds have just formed: their pairs are still in LIGGGHTS' list for this step's forces;
  // rubble takes them from the next.
  void bonds_formed() {
    need_filter_ = true;
    filtered_ = false;
  }
  // LIGGGHTS' pair list no longer holds this rank's rubble pairs: rubble computes their contacts.
  bool active() const { return filtered_; }

  // The list from the rows, after the bond list's rebuild (bonds: its pairs); reneighboured:
  // LIGGGHTS re-neighboured, so a pair's history is dropped where its list would drop it.
  void rebuild(const PairList& bonds, bool reneighboured);
  // The contact batch's input over every pair (update: advance the history).
  ContactBatchIn input(bool update, double dt);
  // The contact batch over pairs [from, size()) of `all` (input()): their loads, and with update
  // their history advanced.
  void compute(const ContactBatchIn& all, int from);
  // The bond batch may compute the bonds' contacts itself: constants that are the same for every
  // pair, and no bond of the list excluded from LIGGGHTS' lists.
  bool fusable() const { return cuniform_ && cfused_ok_; }

  const PairList& pairs() const { return pairs_; }
  int size() const { return nc_; }
  long stride() const { return ccap_; }
  const double* loads() const { return cout_.data(); }  // cout[k * stride + p]: F on a, torque on a,
                                                        // torque on b
  double history(int k, int p) const { return ch_[k * ccap_ + p]; }  // k = 0..2, m

 private:
  void load_constants();

  LAMMPS_NS::LAMMPS* lmp_;
  const BondOptions* opts_ = nullptr;
  LAMMPS_NS::FixPropertyAtom* fix_state_ = nullptr;
  bool filtered_ = false;      // LIGGGHTS' pair list no longer holds this rank's rubble pairs
  bool need_filter_ = false;   // bonds just formed: filter at the next pre_force
  std::vector<ContactConst> ccst_;  // per type pair (itype * (ntypes + 1) + jtype)
  int cc_ntypes_ = 0;
  PairList pairs_;
  int nc_ = 0;
  long ccap_ = 0;
  std::vector<int> cidx_;      // per pair, its entry in ccst_
  bool cuniform_ = true;       // every pair has the same type pair, radii and masses
  ContactUniform cuni_;        // the radii, masses and constants when cuniform_
  std::vector<uint8_t> con_;   // per pair: 0 when LIGGGHTS' lists exclude it (no contact)
  bool cfused_ok_ = true;      // no bond of the list is excluded: the bond batch may do contacts
  std::vector<double> ch_;     // shear history, ch_[k * ccap_ + p]
  std::vector<double> cout_;  // loads, cout_[k * ccap_ + p]: F on a, torque on a, torque on b
};

}  // namespace rubble
