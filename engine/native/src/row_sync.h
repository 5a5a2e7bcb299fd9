// Row sync: the bond list's state (and the bonded contacts' shear history) written back into the
// per-atom rows of `fix property/atom` (bond_row.h), which are what migrates between ranks, goes into
// restart files and what every output reads. During a run the lists hold the state; the rows are
// brought up to date only when something reads them (docs/native.md, "Implementation"):
//   * after every deck command (sync()),
//   * on steps where LIGGGHTS writes output and after set-up calls (write_rows_and_ratios()),
//   * before atoms leave this rank (pre_exchange()),
//   * before a rebuild, into the atoms owned now, found by tag (write_rows_by_tag()).
#pragma once

#include "bond_list.h"
#include "bond_options.h"
#include "bonded_contacts.h"

namespace LAMMPS_NS {
class LAMMPS;
class FixPropertyAtom;
}  // namespace LAMMPS_NS

namespace rubble {

class RowSync {
 public:
  explicit RowSync(LAMMPS_NS::LAMMPS* lmp) : lmp_(lmp) {}
  // contacts: nullptr without `contacts native`. state, ratio: rubbleBondState, rubbleBondRatio.
  void configure(const BondOptions* opts, BondList* bonds, const BondedContacts* contacts,
                 LAMMPS_NS::FixPropertyAtom* state, LAMMPS_NS::FixPropertyAtom* ratio) {
    opts_ = opts;
    bonds_ = bonds;
    contacts_ = contacts;
    fix_state_ = state;
    fix_ratio_ = ratio;
  }

  // Every owned row current (and the per-atom largest stress ratio), then the list dropped: the
  // next force call rebuilds it.
  void sync();
  // Every owned row current, and the per-atom largest stress ratio from the rows.
  void write_rows_and_ratios();
  // The per-atom largest stress ratio only, from the list (every ratio_every steps).
  void write_ratios();
  // The rows of the owned atoms that lie outside this rank's sub-domain (all where the sub-domains
  // may move before the exchange), stamped with the step: the atoms comm->exchange is about to send
  // away. Nothing on one rank.
  void pre_exchange();
  // The list into the rows of the atoms owned now (after a migration or sort), found by tag.
  void write_rows_by_tag();

 private:
  void write_row(int i);  // owned atom i's row, by the list's local indices
  // Whether reset_box may move this rank's sub-domain faces: a triclinic box, a fix that changes the
  // box, or a shrink-wrapped dimension split across ranks.
  bool subdomains_may_move() const;

  LAMMPS_NS::LAMMPS* lmp_;
  const BondOptions* opts_ = nullptr;
  BondList* bonds_ = nullptr;
  const BondedContacts* contacts_ = nullptr;
  LAMMPS_NS::FixPropertyAtom* fix_state_ = nullptr;
  LAMMPS_NS::FixPropertyAtom* fix_ratio_ = nullptr;
};

}  // namespace rubble
