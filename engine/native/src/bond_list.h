// The compact bond list (docs/native.md, "Implementation"): every bond with at least one owned end,
// once per rank, as structure-of-arrays for the bond batch (bond_batch.h); the bond state lives here
// between rebuilds, and the per-atom rows are brought up to date from it by RowSync (row_sync.h).
//
// The list is rebuilt from the rows whenever LIGGGHTS re-neighbours (local indices change only
// then), when the number of owned or ghost atoms or dt changed, and after every sync().
#pragma once

#include <cmath>
#include <cstdint>
#include <new>
#include <vector>

#include "bond_batch.h"
#include "bond_kernel.h"
#include "bond_options.h"
#include "bond_outputs.h"
#include "lmptype.h"
#include "pair_list.h"

namespace LAMMPS_NS {
class LAMMPS;
class FixPropertyAtom;
}  // namespace LAMMPS_NS

namespace rubble {

// 64-byte aligned (with the stride a multiple of 8 every row is): the batch's vector loads and
// stores then never straddle cache lines.
template <class T>
struct Aligned64 {
  using value_type = T;
  Aligned64() = default;
  template <class U>
  Aligned64(const Aligned64<U>&) {}
  T* allocate(std::size_t n) { return static_cast<T*>(::operator new(n * sizeof(T), std::align_val_t(64))); }
  void deallocate(T* p, std::size_t) { ::operator delete(p, std::align_val_t(64)); }
  bool operator==(const Aligned64&) const { return true; }
  bool operator!=(const Aligned64&) const { return false; }
};
template <class T>
using AlignedVector = std::vector<T, Aligned64<T>>;

class BondList {
 public:
  explicit BondList(LAMMPS_NS::LAMMPS* lmp) : lmp_(lmp) {}
  // The options (kept by the caller) and the per-atom arrays: state rows and intact-bond counts.
  void configure(const BondOptions* opts, LAMMPS_NS::FixPropertyAtom* state,
                 LAMMPS_NS::FixPropertyAtom* count) {
    opts_ = opts;
    fix_state_ = state;
    fix_count_ = count;
  }

  // --- Rebuild -------------------------------------------------------------------------------
  // The list must be rebuilt before it is used (ago: neighbor->ago).
  bool stale(int nlocal, int nghost, int ago, double dt) const {
    return !valid_ || ago == 0 || nlocal != list_nlocal_ || nghost != list_nghost_ || dt != udt_;
  }
  bool valid() const { return valid_; }
  void invalidate() { valid_ = false; }
  // Before a rebuild of a valid list: an atom that arrived from another rank since the last rebuild
  // must carry a row written by that rank's pre_exchange of this step; anything else would be a
  // stale state (the run stops).
  void check_arrivals(LAMMPS_NS::bigint step);
  // The list from the rows (which the caller has made current), and per owned atom its bonds and
  // its number of intact bonds.
  void rebuild(LAMMPS_NS::bigint step);
  // Ends a rebuild: the local indices and tags it was built with.
  void mark_built();
  // The owned atoms are still those of the last rebuild, at the same local indices.
  bool same_atoms() const;
  int built_nlocal() const { return list_nlocal_; }
  int built_tag(int i) const { return tag_local_[i]; }

  // --- Per step ------------------------------------------------------------------------------
  // The batch's input for the whole list (state advanced; flagged bonds to flagged()).
  BatchIn batch_input(double dt);
  bool uniform() const { return uniform_; }
  int* flagged() { return flagged_.data(); }
  // bond_step() on bond b (a flagged bond, or every bond in a set-up call: increment false): its
  // exact stresses, its break (the rows of its owned ends written at once), the stretch limit
  // (the run stops beyond it). Returns true when it broke and `event` is to be logged here (a is
  // owned here).
  bool exact_step(int b, LAMMPS_NS::bigint step, bool increment, double dt, BreakEvent& event);
  // The batch's loads of bonds sel[0..n) from their state (the batch with increment off), into
  // the list's loads; with add_contacts, each plus its contact's loads (pair b of cload, stride
  // cstride: the bonded contacts' list starts with the bonds).
  void batch_loads(const int* sel, int n, bool add_contacts, const double* cload, long cstride);

  // --- The list ------------------------------------------------------------------------------
  const PairList& pairs() const { return pairs_; }
  int size() const { return nb_; }
  long stride() const { return cap_; }
  bool alive(int b) const { return alive_[b] != 0; }
  const uint8_t* alive_flags() const { return alive_.data(); }
  double state(int k, int b) const { return st_[k * cap_ + b]; }  // k = Fn, Fs0..2, Mt, Mb0..2
  const double* loads() const { return out_.data(); }   // out[k * stride + b]: F, torque on a, torque on b
  const float* loads_f() const { return out_f_.data(); }  // the same in mixed precision
  // Exact stress ratio of bond b from its state (bond_step()'s operations).
  double ratio_of(int b) const {
    const BondConst& c = const_of(b);
    const BondParams& params = opts_->params;
    const double* s = st_.data() + b;
    const long S = cap_;
    const double fn = s[0], fs0 = s[S], fs1 = s[2 * S], fs2 = s[3 * S], mt = s[4 * S];
    const double mb0 = s[5 * S], mb1 = s[6 * S], mb2 = s[7 * S];
    // The exact stresses of bond_step(), same operations.
    const double fn_term = params.tension_only ? fn : std::fabs(fn);
    const double mt_term = std::fabs(mt) * c.r_over_j;
    const double sigma = fn_term * c.inv_area + std::sqrt(mb0 * mb0 + mb1 * mb1 + mb2 * mb2) * c.r_over_i;
    const double tau = std::sqrt(fs0 * fs0 + fs1 * fs1 + fs2 * fs2) * c.inv_area + mt_term;
    const double rs = sigma / params.sigma_max;
    const double rt = tau / params.tau_max;
    return rs > rt ? rs : rt;
  }

 private:
  const BondConst& const_of(int b) const { return uniform_ ? uc_ : bc_[b]; }
  // The batch's input for n bonds in the batch's layout (ia, ib, alive, state, loads, flags,
  // per-bond constants with that stride); the rest from the options and the list.
  BatchIn batch_in(int n, const int* ia, const int* ib, const uint8_t* alive, double* st, double* out,
                   float* out_f, int* flagged, long stride, const double* cst, double dt) const;

  LAMMPS_NS::LAMMPS* lmp_;
  const BondOptions* opts_ = nullptr;
  LAMMPS_NS::FixPropertyAtom* fix_state_ = nullptr;
  LAMMPS_NS::FixPropertyAtom* fix_count_ = nullptr;

  bool valid_ = false;
  int list_nlocal_ = -1, list_nghost_ = -1;
  PairList pairs_;
  int nb_ = 0;
  long cap_ = 0;                    // stride of the SoA arrays
  AlignedVector<double> st_;        // state, st_[k * cap_ + b]
  AlignedVector<double> out_;       // loads, out_[k * cap_ + b]: F, torque on a, torque on b
  AlignedVector<float> out_f_;      // the same in mixed precision (out_ then unused)
  AlignedVector<double> cst_;       // per-bond batch constants (non-uniform lists)
  std::vector<uint8_t> alive_;
  std::vector<int> flagged_;        // the batch's flagged bonds of this step
  std::vector<int> sub_ia_, flagged_scratch_;  // batch_loads(): a sub-list in the batch's layout
  AlignedVector<double> sub_st_, sub_out_, sub_cst_;
  AlignedVector<float> sub_out_f_;
  std::vector<uint8_t> sub_alive_;
  std::vector<BondConst> bc_;       // per-bond constants (non-uniform lists)
  BondConst uc_{};
  bool uniform_ = true;
  double ucst_[kNumBatchConst] = {};
  double udt_ = -1.0;
  std::vector<int> tag_local_;      // tags of the owned atoms at the last rebuild
  std::vector<LAMMPS_NS::bigint> owned_build_;  // per tag: rebuild number when last owned here
  LAMMPS_NS::bigint build_id_ = 0;
};

}  // namespace rubble
