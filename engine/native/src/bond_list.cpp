#include "bond_list.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <vector>

#include "atom.h"
#include "bond_row.h"
#include "error.h"
#include "fix_property_atom.h"
#include "lammps.h"
#include "update.h"

using LAMMPS_NS::bigint;

namespace rubble {

void BondList::check_arrivals(bigint step) {
  LAMMPS_NS::Atom* atom = lmp_->atom;
  const int nlocal = atom->nlocal;
  const int maxb = opts_->maxb;
  int* tag = atom->tag;
  double** st = fix_state_->array_atom;
  if (atom->map_tag_max + 1 > static_cast<int>(owned_build_.size()))
    owned_build_.resize(atom->map_tag_max + 1, -1);
  if (!valid_) return;
  const double stamp = 1.0 + static_cast<double>(lmp_->update->ntimestep);
  for (int i = 0; i < nlocal; ++i) {
    if (owned_build_[tag[i]] == build_id_) continue;
    const double* row = st[i];
    bool has_bonds = false;
    for (int s = 0; s < maxb && row[kHead + kSlot * s] != 0.0; ++s) has_bonds |= row[kHead + kSlot * s] > 0.0;
    if (has_bonds && row[0] != stamp) {
      char buf[200];
      std::snprintf(buf, sizeof buf,
                    "rubble_bonds: atom %d arrived at step " BIGINT_FORMAT " without its current bond state",
                    tag[i], step);
      lmp_->error->one(FLERR, buf);
    }
  }
}

void BondList::rebuild(bigint step) {
  LAMMPS_NS::Atom* atom = lmp_->atom;
  const int nlocal = atom->nlocal, nall = atom->nlocal + atom->nghost;
  const int maxb = opts_->maxb;
  const BondParams& params = opts_->params;
  int* tag = atom->tag;
  double** st = fix_state_->array_atom;
  double* radius = atom->radius;
  double* rmass = atom->rmass;

  if (nall > 0 && (atom->x[nall - 1] != atom->x[0] + 3 * (nall - 1) ||
                   atom->v[nall - 1] != atom->v[0] + 3 * (nall - 1) ||
                   atom->omega[nall - 1] != atom->omega[0] + 3 * (nall - 1)))
    lmp_->error->one(FLERR, "rubble_bonds: per-atom x, v, omega are not contiguous arrays");

  const double dt = lmp_->update->dt;
  pairs_.begin(nlocal, maxb);
  bc_.clear();
  std::vector<double> state;  // AoS while collecting
  int lost_a = 0, lost_b = 0;
  for (int i = 0; i < nlocal; ++i) {
    double* si = st[i] + kHead;
    const int ti = tag[i];
    for (int s = 0; s < maxb; ++s) {
      double* slot = si + kSlot * s;
      const double partner = slot[0];
      if (partner == 0.0) break;
      if (partner < 0.0) continue;
      const int tj = static_cast<int>(partner);
      const int j = atom->map(tj);
      if (j < 0) {
        lost_a = ti;
        lost_b = tj;
        continue;
      }
      const bool i_is_a = ti < tj;
      if (!i_is_a && j < nlocal) continue;  // listed from the lower-tag atom
      // Both ends held still (the frozen far field): no relative motion, so no increment and, as such
      // bonds are frozen unloaded, no load. Left out until an end is released (which forces a
      // re-neighbouring, so a rebuild here); its row keeps its state and it still counts as intact.
      if (opts_->skipped(atom->mask, i, j)) continue;
      // The partner's slot of this bond when the partner is owned here too; slot[10] remembers it
      // (slots never move once formed).
      int q = -1;
      if (j < nlocal) {
        double* sj = st[j] + kHead;
        const int hint = static_cast<int>(slot[kSlotPartnerSlot]);
        if (hint >= 0 && hint < maxb && static_cast<int>(std::fabs(sj[kSlot * hint])) == ti) {
          q = hint;
        } else {
          q = slot_of(sj, maxb, ti);
          if (q >= 0) slot[kSlotPartnerSlot] = q;
        }
      }
      const int a = i_is_a ? i : j, b = i_is_a ? j : i;
      pairs_.add(i, s, j, q, i_is_a, tag);
      state.insert(state.end(), slot + kSlotState, slot + kSlotState + 8);
      bc_.push_back(bond_constants(radius[a], radius[b], rmass[a], rmass[b], params));
    }
  }
  if (lost_a) {
    char buf[240];
    std::snprintf(buf, sizeof buf,
                  "rubble_bonds: bond partner %d of atom %d is beyond the ghost cutoff at step "
                  BIGINT_FORMAT " (particles flew apart: unstable time step?)",
                  lost_b, lost_a, step);
    lmp_->error->one(FLERR, buf);
  }
  const std::vector<int>& ia = pairs_.ia;
  const std::vector<int>& ib = pairs_.ib;
  nb_ = pairs_.size();
  cap_ = std::max<long>(8, (nb_ + 7) / 8 * 8);
  st_.assign(8 * cap_, 0.0);
  if (opts_->mixed) out_f_.assign(9 * cap_, 0.0f);
  else out_.assign(9 * cap_, 0.0);
  alive_.assign(cap_, 0);
  flagged_.assign(cap_, 0);
  for (int b = 0; b < nb_; ++b) {
    for (int k = 0; k < 8; ++k) st_[k * cap_ + b] = state[8 * static_cast<size_t>(b) + k];
    alive_[b] = 1;
  }
  // Stretch limit, flagged a little early; bond_step() then applies the exact test.
  const double max_stretch = opts_->max_stretch;
  auto len_flag = [&](int b) {
    const double rs = radius[ia[b]] + radius[ib[b]];
    return (1.0 + max_stretch) * rs * (1.0 - 1e-9);
  };
  uniform_ = true;
  for (int b = 1; b < nb_ && uniform_; ++b)
    uniform_ = radius[ia[b]] == radius[ia[0]] && radius[ib[b]] == radius[ib[0]] &&
               rmass[ia[b]] == rmass[ia[0]] && rmass[ib[b]] == rmass[ib[0]];
  if (uniform_) {
    if (nb_ > 0) {
      uc_ = bc_[0];
      batch_constants(uc_, dt, len_flag(0), ucst_);
    }
    bc_.clear();
    cst_.clear();
  } else {
    cst_.assign(static_cast<size_t>(kNumBatchConst) * cap_, 0.0);
    double tmp[kNumBatchConst];
    for (int b = 0; b < nb_; ++b) {
      batch_constants(bc_[b], dt, len_flag(b), tmp);
      for (int f = 0; f < kNumBatchConst; ++f) cst_[f * cap_ + b] = tmp[f];
    }
  }
  udt_ = dt;

  // Per owned atom: its bonds in slot order, and its number of intact bonds.
  pairs_.index_atoms(nlocal, tag, st, true, fix_count_->vector_atom);
}

void BondList::mark_built() {
  LAMMPS_NS::Atom* atom = lmp_->atom;
  const int nlocal = atom->nlocal;
  int* tag = atom->tag;
  ++build_id_;
  tag_local_.assign(tag, tag + nlocal);
  for (int i = 0; i < nlocal; ++i) owned_build_[tag[i]] = build_id_;
  list_nlocal_ = nlocal;
  list_nghost_ = atom->nghost;
  valid_ = true;
}

bool BondList::same_atoms() const {
  LAMMPS_NS::Atom* atom = lmp_->atom;
  bool same = atom->nlocal >= list_nlocal_;
  for (int i = 0; same && i < list_nlocal_; ++i) same = atom->tag[i] == tag_local_[i];
  return same;
}

BatchIn BondList::batch_in(int n, const int* ia, const int* ib, const uint8_t* alive, double* st, double* out,
                           float* out_f, int* flagged, long stride, const double* cst, double dt) const {
  LAMMPS_NS::Atom* atom = lmp_->atom;
  const BondParams& params = opts_->params;
  BatchIn in;
  in.n = n;
  in.ia = ia;
  in.ib = ib;
  in.x = atom->x[0];
  in.v = atom->v[0];
  in.w = atom->omega[0];
  in.alive = alive;
  in.st = st;
  in.out = out;
  in.out_f = out_f;
  in.mixed = opts_->mixed;
  in.flagged = flagged;
  in.stride = stride;
  in.cst = cst;
  for (int k = 0; k < kNumBatchConst; ++k) in.uc[k] = ucst_[k];
  in.dt = dt;
  in.sigma_max = params.sigma_max;
  in.tau_max = params.tau_max;
  in.lookahead = params.lookahead;
  in.tension_only = params.tension_only;
  return in;
}

BatchIn BondList::batch_input(double dt) {
  return batch_in(nb_, pairs_.ia.data(), pairs_.ib.data(), alive_.data(), st_.data(), out_.data(),
                  out_f_.data(), flagged_.data(), cap_, cst_.data(), dt);
}

void BondList::batch_loads(const int* sel, int n, bool add_contacts, const double* cload, long cstride) {
  if (n <= 0) return;
  const bool mixed = opts_->mixed;
  const long S = (n + 7) / 8 * 8;
  sub_ia_.assign(2 * S, 0);
  sub_st_.assign(8 * S, 0.0);
  if (mixed) sub_out_f_.assign(9 * S, 0.0f);
  else sub_out_.assign(9 * S, 0.0);
  sub_alive_.assign(S, 1);
  if (!uniform_) sub_cst_.assign(static_cast<size_t>(kNumBatchConst) * S, 0.0);
  for (int j = 0; j < n; ++j) {
    const int b = sel[j];
    sub_ia_[j] = pairs_.ia[b];
    sub_ia_[S + j] = pairs_.ib[b];
    for (int k = 0; k < 8; ++k) sub_st_[k * S + j] = st_[k * cap_ + b];
    if (!uniform_)
      for (int f = 0; f < kNumBatchConst; ++f) sub_cst_[f * S + j] = cst_[f * cap_ + b];
  }
  flagged_scratch_.resize(S);
  BatchIn in = batch_in(n, sub_ia_.data(), sub_ia_.data() + S, sub_alive_.data(), sub_st_.data(),
                        sub_out_.data(), sub_out_f_.data(), flagged_scratch_.data(), S, sub_cst_.data(),
                        lmp_->update->dt);
  in.increment = false;
  bond_batch(in, uniform_, opts_->params.damping > 0.0);
  for (int j = 0; j < n; ++j)
    for (int k = 0; k < 9; ++k) {
      if (mixed) out_f_[k * cap_ + sel[j]] = sub_out_f_[k * S + j];
      else if (add_contacts) out_[k * cap_ + sel[j]] = sub_out_[k * S + j] + cload[k * cstride + sel[j]];
      else out_[k * cap_ + sel[j]] = sub_out_[k * S + j];
    }
}

bool BondList::exact_step(int b, bigint step, bool increment, double dt, BreakEvent& event) {
  LAMMPS_NS::Atom* atom = lmp_->atom;
  double** x = atom->x;
  double** v = atom->v;
  double** omega = atom->omega;
  const int a = pairs_.ia[b], bb = pairs_.ib[b];
  const int ta = pairs_.ta[b], tb = pairs_.tb[b];
  const BondConst& c = const_of(b);
  double s8[8];
  for (int k = 0; k < 8; ++k) s8[k] = st_[k * cap_ + b];
  BondLoads o;
  const int broke = bond_step(s8, x[a], x[bb], v[a], v[bb], omega[a], omega[bb], c, opts_->params, dt,
                              increment, !increment, o);
  if (broke) {
    const int nlocal = atom->nlocal;
    bool logged = false;
    if (a < nlocal) {
      const double la = o.length * c.la_frac;
      event = BreakEvent{step, simulated_time(lmp_), ta, tb,
                         {x[a][0] + la * o.n[0], x[a][1] + la * o.n[1], x[a][2] + la * o.n[2]},
                         broke, o.sigma, o.tau};
      logged = true;
    }
    alive_[b] = 0;
    for (int k = 0; k < 8; ++k) st_[k * cap_ + b] = 0.0;
    double** st = fix_state_->array_atom;
    double* count = fix_count_->vector_atom;
    std::vector<int>& ent = pairs_.ent;
    for (int end = 0; end < 2; ++end) {
      const int i = end ? bb : a;
      if (i >= nlocal) continue;
      const int s = end ? pairs_.sb[b] : pairs_.sa[b];
      if (s < 0) continue;
      double* slot = st[i] + kHead + kSlot * s;
      slot[0] = -static_cast<double>(end ? ta : tb);
      slot[1] = broke;
      for (int k = 2; k < 9; ++k) slot[k] = 0.0;
      slot[9] = o.ratio;
      count[i] -= 1.0;
      for (int k = pairs_.start[i]; k < pairs_.start[i + 1]; ++k)
        if (ent[k] >= 0 && (ent[k] >> 1) == b) ent[k] = ~ent[k];  // broken: ~entry keeps its pair
    }
    return logged;
  }
  const double stretch = (o.length - atom->radius[a] - atom->radius[bb]) /
                         (atom->radius[a] + atom->radius[bb]);
  if (stretch > opts_->max_stretch) {
    char buf[240];
    std::snprintf(buf, sizeof buf,
                  "rubble_bonds: bond %d-%d stretched by %.3g (r_a + r_b) at step " BIGINT_FORMAT
                  ", beyond max_stretch = %.3g: unstable time step? try a smaller dt",
                  ta, tb, stretch, step, opts_->max_stretch);
    lmp_->error->one(FLERR, buf);
  }
  if (increment)
    for (int k = 0; k < 8; ++k) st_[k * cap_ + b] = s8[k];
  // Its loads are not stored: both callers take the loads of every bond that stays intact from
  // the batch's expressions (batch_loads), and a broken bond's are never summed.
  return false;
}

}  // namespace rubble
