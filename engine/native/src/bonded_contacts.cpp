#include "bonded_contacts.h"

#include <algorithm>
#include <cstring>
#include <vector>

#include "atom.h"
#include "bond_row.h"
#include "error.h"
#include "fix_property_atom.h"
#include "fix_property_global.h"
#include "fix_styles.h"
#include "force.h"
#include "lammps.h"
#include "modify.h"
#include "neigh_list.h"
#include "neighbor.h"
#include "pair.h"
#include "pair_gran.h"

namespace rubble {

void BondedContacts::filter_pair_list(bool setup, bool formed) {
  LAMMPS_NS::Neighbor* neighbor = lmp_->neighbor;
  if (!setup && !need_filter_ && neighbor->ago != 0) return;
  need_filter_ = false;
  LAMMPS_NS::Atom* atom = lmp_->atom;
  LAMMPS_NS::Pair* pair = lmp_->force->pair;
  LAMMPS_NS::NeighList* list = pair ? pair->list : nullptr;
  if (!list) return;
  LAMMPS_NS::NeighList* hist = pair->listgranhistory;
  const int dnum = static_cast<LAMMPS_NS::PairGran*>(pair)->dnum();
  const int nlocal = atom->nlocal;
  const int maxb = opts_->maxb;
  int* tag = atom->tag;
  double** st = fix_state_->array_atom;
  bool any_formed = formed;
  int partners[64];
  // A pair leaves the neighbour list of the owned atom that holds it (newton off: an owned-owned
  // pair once, an owned-ghost pair on both ranks); the owned atom's slots name all its partners.
  for (int ii = 0; ii < list->inum; ++ii) {
    const int i = list->ilist[ii];
    if (i >= nlocal) continue;
    const double* row = st[i];
    if (row[0] == 0.0) continue;
    any_formed = true;
    int np = 0;
    for (int s = 0; s < maxb; ++s) {
      const double t = row[kHead + kSlot * s];
      if (t == 0.0) break;
      partners[np++] = static_cast<int>(std::fabs(t));
    }
    if (np == 0) continue;
    int* jlist = list->firstneigh[i];
    const int n = list->numneigh[i];
    int* flags = hist ? hist->firstneigh[i] : nullptr;
    double* dh = hist ? hist->firstdouble[i] : nullptr;
    int w = 0;
    for (int jj = 0; jj < n; ++jj) {
      const int tj = tag[jlist[jj] & NEIGHMASK];
      bool ours = false;
      for (int k = 0; k < np && !ours; ++k) ours = partners[k] == tj;
      if (ours) continue;
      if (w != jj) {
        jlist[w] = jlist[jj];
        if (flags) flags[w] = flags[jj];
        if (dh && dnum > 0) std::memmove(dh + static_cast<long>(dnum) * w, dh + static_cast<long>(dnum) * jj,
                                         sizeof(double) * dnum);
      }
      ++w;
    }
    list->numneigh[i] = w;
  }
  filtered_ = any_formed;
}

void BondedContacts::load_constants() {
  LAMMPS_NS::Modify* modify = lmp_->modify;
  const int nt = lmp_->atom->ntypes;
  if (lmp_->force->nktv2p != 1.0)
    lmp_->error->all(FLERR, "rubble_bonds: contacts native needs SI units");
  auto table = [&](const char* name) {
    auto* f = static_cast<LAMMPS_NS::FixPropertyGlobal*>(
        modify->find_fix_property(name, "property/global", "peratomtypepair", nt, nt,
                                  "rubble_bonds contacts native"));
    return f;
  };
  LAMMPS_NS::FixPropertyGlobal* kn = table("kn");
  LAMMPS_NS::FixPropertyGlobal* kt = table("kt");
  LAMMPS_NS::FixPropertyGlobal* gn = table("gamman");
  LAMMPS_NS::FixPropertyGlobal* gt = table("gammat");
  LAMMPS_NS::FixPropertyGlobal* mu = table("coefficientFriction");
  cc_ntypes_ = nt;
  ccst_.assign(static_cast<size_t>(nt + 1) * (nt + 1), ContactConst{});
  for (int i = 1; i <= nt; ++i)
    for (int j = 1; j <= nt; ++j) {
      ContactConst& c = ccst_[static_cast<size_t>(i) * (nt + 1) + j];
      c.k_n = kn->compute_array(i - 1, j - 1);
      c.k_t = kt->compute_array(i - 1, j - 1);
      c.gamma_n = gn->compute_array(i - 1, j - 1);
      c.gamma_t = gt->compute_array(i - 1, j - 1);
      c.mu = mu->compute_array(i - 1, j - 1);
    }
}

void BondedContacts::rebuild(const PairList& bonds, bool reneighboured) {
  LAMMPS_NS::Atom* atom = lmp_->atom;
  const int nlocal = atom->nlocal;
  const int maxb = opts_->maxb;
  const int nb = bonds.size();
  int* tag = atom->tag;
  double** x = atom->x;
  double* radius = atom->radius;
  double* rmass = atom->rmass;
  double** st = fix_state_->array_atom;
  if (cc_ntypes_ != atom->ntypes) load_constants();
  const double skin = lmp_->neighbor->skin;

  pairs_.begin_with(bonds, nlocal, maxb);
  std::vector<double> hist;  // AoS while collecting
  hist.reserve(3 * static_cast<size_t>(nb));
  for (int b = 0; b < nb; ++b) {
    const double* slot = bonds.sa[b] >= 0 ? st[bonds.ia[b]] + kHead + kSlot * bonds.sa[b]
                                          : st[bonds.ib[b]] + kHead + kSlot * bonds.sb[b];
    hist.insert(hist.end(), slot + kSlotHistory, slot + kSlotHistory + 3);
  }
  for (int i = 0; i < nlocal; ++i) {
    double* si = st[i] + kHead;
    const int ti = tag[i];
    for (int s = 0; s < maxb; ++s) {
      double* slot = si + kSlot * s;
      if (slot[0] == 0.0) break;
      const int tj = static_cast<int>(std::fabs(slot[0]));
      const int j = atom->map(tj);
      if (slot[0] > 0.0) {
        // Intact: in the bond list, unless both ends are frozen (skip_group); LIGGGHTS excludes
        // such pairs (neigh_modify exclude group frozen frozen), history and all.
        if (j >= 0 && opts_->skipped(atom->mask, i, j))
          slot[11] = slot[12] = slot[13] = 0.0;
        continue;
      }
      // Broken. Out of sight (its partner flew off): far apart, so LIGGGHTS would have dropped the
      // pair from its list and its history with it. Excluded from LIGGGHTS' lists: no contact.
      if (j < 0 || neighbor_excludes(lmp_, i, j)) {
        slot[11] = slot[12] = slot[13] = 0.0;
        continue;
      }
      const bool i_is_a = ti < tj;
      if (!i_is_a && j < nlocal) continue;  // listed from the lower-tag atom
      const int q = j < nlocal ? slot_of(st[j] + kHead, maxb, ti) : -1;
      pairs_.add(i, s, j, q, i_is_a, tag);
      hist.insert(hist.end(), slot + kSlotHistory, slot + kSlotHistory + 3);
    }
  }
  const std::vector<int>& cia = pairs_.ia;
  const std::vector<int>& cib = pairs_.ib;
  nc_ = pairs_.size();
  ccap_ = std::max<long>(8, (nc_ + 7) / 8 * 8);
  ch_.assign(3 * ccap_, 0.0);
  cout_.assign(9 * ccap_, 0.0);
  // A bond whose pair LIGGGHTS' lists exclude (neigh_modify exclude: frozen ice when the bonds are
  // not skipped there) has no contact: its lane is switched off, and the bond batch then leaves all
  // contacts to the contact batch.
  con_.assign(ccap_, 1);
  cfused_ok_ = true;
  for (int p = 0; p < nb; ++p)
    if (neighbor_excludes(lmp_, cia[p], cib[p])) {
      con_[p] = 0;
      cfused_ok_ = false;
    }
  for (int p = 0; p < nc_; ++p) {
    double h[3] = {hist[3 * static_cast<size_t>(p)], hist[3 * static_cast<size_t>(p) + 1],
                   hist[3 * static_cast<size_t>(p) + 2]};
    if (!con_[p]) h[0] = h[1] = h[2] = 0.0;
    if (reneighboured) {
      // LIGGGHTS' neighbour list keeps a pair (and its history) only within r_a + r_b + skin.
      const int a = cia[p], b = cib[p];
      const double dx = x[a][0] - x[b][0], dy = x[a][1] - x[b][1], dz = x[a][2] - x[b][2];
      const double cut = radius[a] + radius[b] + skin;
      if (!(dx * dx + dy * dy + dz * dz <= cut * cut)) h[0] = h[1] = h[2] = 0.0;
    }
    for (int k = 0; k < 3; ++k) ch_[k * ccap_ + p] = h[k];
  }
  // Per pair, its type pair's entry in ccst_; uniform (one entry, one size and mass: all ice of
  // one diameter) in the usual case, and the batches then take them as constants.
  int* type = atom->type;
  const int nt1 = cc_ntypes_ + 1;
  cidx_.resize(nc_);
  cuniform_ = true;
  for (int p = 0; p < nc_; ++p) {
    cidx_[p] = type[cia[p]] * nt1 + type[cib[p]];
    cuniform_ = cuniform_ && cidx_[p] == cidx_[0] && radius[cia[p]] == radius[cia[0]] &&
                radius[cib[p]] == radius[cib[0]] && rmass[cia[p]] == rmass[cia[0]] &&
                rmass[cib[p]] == rmass[cib[0]];
  }
  if (nc_ > 0) {
    cuni_.ra = radius[cia[0]];
    cuni_.rb = radius[cib[0]];
    cuni_.ma = rmass[cia[0]];
    cuni_.mb = rmass[cib[0]];
    cuni_.c = ccst_[cidx_[0]];
  }

  // Per owned atom, its pairs that are not in the bond list, in slot order.
  pairs_.index_atoms(nlocal, tag, st, false, nullptr);
}

ContactBatchIn BondedContacts::input(bool update, double dt) {
  LAMMPS_NS::Atom* atom = lmp_->atom;
  ContactBatchIn in;
  in.n = nc_;
  in.ia = pairs_.ia.data();
  in.ib = pairs_.ib.data();
  in.x = atom->x[0];
  in.v = atom->v[0];
  in.w = atom->omega[0];
  in.radius = atom->radius;
  in.mass = atom->rmass;
  in.hist = ch_.data();
  in.out = cout_.data();
  in.stride = ccap_;
  in.cidx = cuniform_ ? nullptr : cidx_.data();
  in.on = cfused_ok_ ? nullptr : con_.data();
  in.cst = ccst_.data();
  in.uniform = cuni_;
  in.dt = dt;
  in.update = update;
  return in;
}

void BondedContacts::compute(const ContactBatchIn& all, int from) {
  // Pairs [from, nc_): the SoA rows keep their stride, the pointers move.
  if (from >= nc_) return;
  ContactBatchIn in = all;
  in.n = nc_ - from;
  in.ia += from;
  in.ib += from;
  in.hist += from;
  in.out += from;
  if (in.cidx) in.cidx += from;
  if (in.on) in.on += from;
  contact_batch(in);
}

}  // namespace rubble
