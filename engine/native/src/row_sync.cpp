#include "row_sync.h"

#include <algorithm>

#include "atom.h"
#include "bond_row.h"
#include "comm.h"
#include "domain.h"
#include "error.h"
#include "fix.h"
#include "fix_property_atom.h"
#include "lammps.h"
#include "modify.h"
#include "update.h"

namespace rubble {

void RowSync::write_row(int i) {
  const BondList& L = *bonds_;
  const PairList& P = L.pairs();
  double* row = fix_state_->array_atom[i];
  for (int k = P.start[i]; k < P.start[i + 1]; ++k) {
    const int c = P.ent[k];
    double* slot = row + kHead + kSlot * P.entslot[k];
    if (contacts_) {  // the bond's contact history (pair b is bond b), kept when it broke
      const int p = (c < 0 ? ~c : c) >> 1;
      for (int d = 0; d < 3; ++d) slot[kSlotHistory + d] = contacts_->history(d, p);
    }
    if (c < 0) continue;
    const int b = c >> 1;
    for (int q = 0; q < 8; ++q) slot[kSlotState + q] = L.state(q, b);
    slot[kSlotRatio] = L.ratio_of(b);
  }
  if (!contacts_) return;
  // The contacts of broken bonds (the pairs after the bond list's).
  const PairList& C = contacts_->pairs();
  if (i >= static_cast<int>(C.start.size()) - 1) return;
  for (int k = C.start[i]; k < C.start[i + 1]; ++k) {
    const int p = C.ent[k] >> 1;
    double* slot = row + kHead + kSlot * C.entslot[k];
    for (int d = 0; d < 3; ++d) slot[kSlotHistory + d] = contacts_->history(d, p);
  }
}

void RowSync::write_rows_and_ratios() {
  if (!bonds_->valid()) return;
  LAMMPS_NS::Atom* atom = lmp_->atom;
  const int nlocal = atom->nlocal;
  const int maxb = opts_->maxb;
  // The list's local indices are those of its last rebuild; if a command run between sub-runs
  // (`run N every M ...`) added, removed or sorted atoms since, write by tag instead.
  if (bonds_->same_atoms()) {
    for (int i = 0, n = bonds_->built_nlocal(); i < n; ++i) write_row(i);
  } else {
    write_rows_by_tag();
  }
  double* ratio_atom = fix_ratio_->vector_atom;
  double** st = fix_state_->array_atom;
  for (int i = 0; i < nlocal; ++i) {
    const double* si = st[i] + kHead;
    double rmax = 0.0;
    for (int s = 0; s < maxb; ++s, si += kSlot) {
      if (si[0] == 0.0) break;
      if (si[0] < 0.0) continue;
      rmax = std::max(rmax, si[kSlotRatio]);
    }
    ratio_atom[i] = rmax;
  }
}

void RowSync::write_ratios() {
  // The per-atom largest stress ratio of the intact bonds in the list, between outputs (the far
  // field's release check reads it every ratio_every steps; rows are written only for outputs).
  // Bonds left out of the list (both ends frozen) are unloaded and count as 0.
  const BondList& L = *bonds_;
  const PairList& P = L.pairs();
  double* ratio_atom = fix_ratio_->vector_atom;
  const int* ent = P.ent.data();
  for (int i = 0, n = L.built_nlocal(); i < n; ++i) {
    double rmax = 0.0;
    for (int k = P.start[i], e = P.start[i + 1]; k < e; ++k)
      if (ent[k] >= 0) rmax = std::max(rmax, L.ratio_of(ent[k] >> 1));
    ratio_atom[i] = rmax;
  }
}

void RowSync::sync() {
  if (!bonds_->valid()) return;
  write_rows_and_ratios();
  bonds_->invalidate();
}

void RowSync::pre_exchange() {
  if (!bonds_->valid()) return;
  LAMMPS_NS::Atom* atom = lmp_->atom;
  LAMMPS_NS::Domain* domain = lmp_->domain;
  const int n = bonds_->built_nlocal();
  if (atom->nlocal < n)
    lmp_->error->one(FLERR, "rubble_bonds: atoms were removed before rubble's pre_exchange (not supported)");
  for (int i = 0; i < n; ++i)
    if (atom->tag[i] != bonds_->built_tag(i))
      lmp_->error->one(FLERR,
                       "rubble_bonds: atoms were reordered before rubble's pre_exchange (not supported)");
  // One rank: exchange moves no atom to another rank, and the rebuild after it finds every bond's
  // state in this list by tag. Several: the atoms outside this sub-domain leave now, with their row.
  if (lmp_->comm->nprocs == 1) return;
  const bool all = subdomains_may_move();
  const double* lo = domain->sublo;
  const double* hi = domain->subhi;
  double** x = atom->x;
  double** st = fix_state_->array_atom;
  const double stamp = 1.0 + static_cast<double>(lmp_->update->ntimestep);
  for (int i = 0; i < n; ++i) {
    const double* xi = x[i];
    if (all || xi[0] < lo[0] || xi[0] >= hi[0] || xi[1] < lo[1] || xi[1] >= hi[1] || xi[2] < lo[2] ||
        xi[2] >= hi[2]) {
      write_row(i);
      st[i][0] = stamp;
    }
  }
}

bool RowSync::subdomains_may_move() const {
  // The exchange after this call places atoms in the sub-domains of the box as reset_box leaves it.
  // Where those can differ from today's, every row is written. A shrink-wrapped face (the case decks'
  // floor) moves only the sub-domain faces of its own dimension, and none where one rank spans it; a
  // fix that deforms the box, or a triclinic box, may move any.
  LAMMPS_NS::Domain* domain = lmp_->domain;
  if (domain->triclinic) return true;
  LAMMPS_NS::Modify* modify = lmp_->modify;
  for (int f = 0; f < modify->nfix; ++f) {
    const LAMMPS_NS::Fix* fix = modify->fix[f];
    if (fix->box_change_size || fix->box_change_shape || fix->box_change_domain) return true;
  }
  for (int k = 0; k < 3; ++k) {
    const bool wraps = domain->boundary[k][0] >= 2 || domain->boundary[k][1] >= 2;
    if (wraps && lmp_->comm->procgrid[k] > 1) return true;
  }
  return false;
}

void RowSync::write_rows_by_tag() {
  LAMMPS_NS::Atom* atom = lmp_->atom;
  const int nlocal = atom->nlocal;
  double** st = fix_state_->array_atom;
  auto map = [atom](int t) { return atom->map(t); };
  const BondList& L = *bonds_;
  // Intact bonds only: a broken one's rows were written when it broke.
  L.pairs().for_each_row_by_tag(nlocal, map, st, L.alive_flags(), false, [&](int b, double* slot) {
    for (int q = 0; q < 8; ++q) slot[kSlotState + q] = L.state(q, b);
    slot[kSlotRatio] = L.ratio_of(b);
  });
  if (!contacts_) return;
  contacts_->pairs().for_each_row_by_tag(nlocal, map, st, nullptr, true, [&](int p, double* slot) {
    for (int d = 0; d < 3; ++d) slot[kSlotHistory + d] = contacts_->history(d, p);
  });
}

}  // namespace rubble
