// Parallel bonds on stock LIGGGHTS: the bond model's state, its `fix external` callback, its outputs.
//
// Per-atom bond state lives in a `fix property/atom` vector, so it migrates with atoms between
// MPI ranks and is written to restart files. Layout of that vector for one atom:
//   [0]                 1 once bonds have been formed for this atom
//   [1 + 14 s + 0]      partner atom tag of slot s: > 0 intact, < 0 broken, 0 empty
//   [1 + 14 s + 1]      normal force Fn, N (for a broken slot: how it broke, 1 sigma 2 tau 3 both)
//   [1 + 14 s + 2..4]   shear force vector, N
//   [1 + 14 s + 5]      twisting moment, N m
//   [1 + 14 s + 6..8]   bending moment vector, N m
//   [1 + 14 s + 9]      stress ratio max(sigma/sigma_max, tau/tau_max) (at break for a broken slot)
//   [1 + 14 s + 10]     index of this bond in the partner's slots, -1 until first looked up
//   [1 + 14 s + 11..13] the pair's contact shear history, m (`contacts native`, contact_kernel.h),
//                       kept after the bond breaks: the pair's contact stays rubble's
// The state of a bond is stored on both of its atoms, identical bit for bit: it is the state as
// seen from the atom with the lower tag.
#pragma once

#include <cstdio>
#include <string>
#include <vector>

#include <cstdint>
#include <new>

#include "bond_batch.h"
#include "bond_kernel.h"
#include "contact_batch.h"
#include "contact_kernel.h"
#include "lmptype.h"
#include "sync_fix.h"

namespace LAMMPS_NS {
class LAMMPS;
class FixPropertyAtom;
class FixExternal;
}  // namespace LAMMPS_NS

namespace rubble {

// Simulated time, s. LIGGGHTS does not keep its clock in restart files, so rubble counts time as
// step * dt (a case never changes dt).
double simulated_time(LAMMPS_NS::LAMMPS* lmp);

constexpr int kHead = 1;
constexpr int kSlot = 14;

struct BreakEvent {
  LAMMPS_NS::bigint step;
  double time;
  int tag_a, tag_b;
  double x[3];
  int code;
  double sigma, tau;
};

struct BondStats {
  double intact = 0, broken = 0, broken_sigma = 0, broken_tau = 0;
  double energy = 0;      // elastic energy in intact bonds, J
  double max_ratio = 0;   // largest stress ratio over intact bonds
  double max_stretch = 0; // largest (L - r_a - r_b) / (r_a + r_b) over intact bonds
};

class ParallelBonds : public BondSyncHooks {
 public:
  explicit ParallelBonds(LAMMPS_NS::LAMMPS* lmp);
  ~ParallelBonds() override;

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

  BondStats stats() const;                    // collective
  void flush(LAMMPS_NS::bigint step);         // collective: stats line and break events to files
  void dump_bonds(const char* path) const;    // collective: every bond, one line each, rank 0 writes

 private:
  void form();
  void compute(LAMMPS_NS::bigint step, double** fext);
  void rebuild(LAMMPS_NS::bigint step);
  void write_rows_by_tag();       // old list -> rows of the atoms owned now (after a migration/sort)
  void write_row(int i);          // list -> row of owned atom i (by the list's local indices)
  void write_rows_and_ratios();   // list -> every owned row, stress ratios, per-atom max ratio
  void write_ratios();            // list -> per-atom max stress ratio only (every ratio_every steps)
  double ratio_of(int b) const;   // exact stress ratio of bond b from its state
  const BondConst& const_of(int b) const { return uniform_ ? uc_ : bc_[b]; }
  void scalar_bond(int b, LAMMPS_NS::bigint step, bool increment, double dt);
  // The batch's loads of bonds sel[0..n) from their state (plus their contacts', add_contacts).
  void batch_loads(const int* sel, int n, bool add_contacts);
  template <typename T, int kContacts>
  void sum_loads(const T* loads, double** fext);  // per owned atom, the loads of its bonds (and contacts)
  int nslots() const { return maxb_; }
  void ensure_ghost_cutoff();
  // `contacts native`: the contact list (every formed slot, intact or broken, once per rank), its
  // loads, the shear history in and out of the rows.
  void rebuild_contacts(bool reneighboured);
  ContactBatchIn contact_input(bool increment, double dt) const;  // every pair
  void contact_loads(const ContactBatchIn& all, int from);          // pairs [from, nc_)
  void write_contact_row(int i);
  void write_contact_rows_by_tag();
  void load_contact_constants();

  LAMMPS_NS::LAMMPS* lmp_;
  BondParams params_;
  double cutoff_ = 1.1;          // bond if centre distance < cutoff * (r_i + r_j)
  LAMMPS_NS::bigint form_step_ = 0;
  int maxb_ = 12;
  int groupbit_ = 1;
  int skip_bit_ = 0;  // bonds with both ends in this group are left out of the list (far field)
  bool skipped(int i, int j) const;  // both atoms (local indices) in the skip group
  double max_stretch_ = 0.5;     // a bond longer than (1 + this) (r_a + r_b) is an error
  bool mixed_ = false;           // the batch in mixed precision (keyword precision mixed)
  LAMMPS_NS::bigint ratio_every_ = 0;  // > 0: per-atom stress ratios also on multiples of this step
  std::string stats_path_, breaks_path_;
  FILE* stats_fp_ = nullptr;
  FILE* breaks_fp_ = nullptr;

  LAMMPS_NS::FixExternal* fix_ext_ = nullptr;
  LAMMPS_NS::FixPropertyAtom* fix_state_ = nullptr;
  LAMMPS_NS::FixPropertyAtom* fix_count_ = nullptr;
  LAMMPS_NS::FixPropertyAtom* fix_ratio_ = nullptr;

  // `contacts native`: Hertz-Mindlin contacts of bonded (and once bonded) pairs computed here.
  bool contacts_ = false;
  bool filtered_ = false;      // LIGGGHTS' pair list no longer holds this rank's rubble pairs
  bool need_filter_ = false;   // bonds just formed: filter at the next pre_force
  std::vector<ContactConst> ccst_;  // per type pair (itype * (ntypes + 1) + jtype)
  int cc_ntypes_ = 0;
  int nc_ = 0;
  long ccap_ = 0;
  std::vector<int> cia_, cib_, cta_, ctb_;
  std::vector<int> cidx_;      // per pair, its entry in ccst_
  bool cuniform_ = true;       // every pair has the same type pair, radii and masses
  ContactUniform cuni_;        // the radii, masses and constants when cuniform_
  std::vector<uint8_t> con_;   // per pair: 0 when LIGGGHTS' lists exclude it (no contact)
  bool cfused_ok_ = true;      // no bond of the list is excluded: the bond batch may do contacts
  std::vector<signed char> csa_, csb_;
  std::vector<double> ch_;     // shear history, ch_[k * ccap_ + p]
  std::vector<double> cout_;   // loads, cout_[k * ccap_ + p]: F on a, torque on a, torque on b
  std::vector<int> cstart_, cent_;  // per owned atom, its pairs not in the bond list, in slot order:
                                    // 2 * p + (atom is b)
  std::vector<signed char> centslot_;

  bool formed_ = false;
  bool formed_checked_ = false;
  LAMMPS_NS::bigint last_step_ = -1;
  std::vector<BreakEvent> events_;  // break events of bonds whose lower-tag atom is owned here

  // The compact bond list (see docs/native.md, "Implementation"): every bond with at least one
  // owned end, once per rank; its state lives here between rebuilds.
  bool list_valid_ = false;
  int list_nlocal_ = -1, list_nghost_ = -1;
  int nb_ = 0;
  long cap_ = 0;                    // stride of the SoA arrays
  std::vector<int> ia_, ib_;        // local indices of a (lower tag) and b
  std::vector<int> ta_, tb_;        // their tags
  std::vector<signed char> sa_, sb_;  // slot of the bond in a's / b's row (-1: not owned here)
  // 64-byte aligned (with cap_ a multiple of 8 every row is): the batch's vector loads and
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
  std::vector<double, Aligned64<double>> st_;   // state, st_[k * cap_ + b]
  std::vector<double, Aligned64<double>> out_;  // loads, out_[k * cap_ + b]: F, torque on a, torque on b
  std::vector<float, Aligned64<float>> out_f_;  // the same in mixed precision (out_ then unused)
  std::vector<double, Aligned64<double>> cst_;  // per-bond batch constants (non-uniform lists)
  std::vector<uint8_t> alive_;
  std::vector<int> flagged_;        // the batch's flagged bonds of this step
  std::vector<int> sub_ia_, flagged_scratch_;  // batch_loads(): a sub-list in the batch's layout
  std::vector<double, Aligned64<double>> sub_st_, sub_out_, sub_cst_;
  std::vector<float, Aligned64<float>> sub_out_f_;
  std::vector<uint8_t> sub_alive_;
  std::vector<BondConst> bc_;       // per-bond constants (non-uniform lists)
  BondConst uc_{};
  bool uniform_ = true;
  double ucst_[kNumBatchConst] = {};
  double udt_ = -1.0;
  std::vector<int> start_, ent_;    // per owned atom, its bonds in slot order: 2 * bond + (atom is b)
  std::vector<signed char> entslot_;
  std::vector<int> tag_local_;      // tags of the owned atoms at the last rebuild
  std::vector<LAMMPS_NS::bigint> owned_build_;  // per tag: rebuild number when last owned here
  LAMMPS_NS::bigint build_id_ = 0;

  // RUBBLE_BOND_PROFILE set in the environment: CPU seconds spent in each part of the callback
  // (rebuild, batch, flagged bonds, per-atom sums, rows for outputs), printed by each rank at exit.
  bool profile_ = false;
  double prof_[6] = {0, 0, 0, 0, 0, 0};  // ... and contacts
  long prof_steps_ = 0, prof_rebuilds_ = 0, prof_flagged_ = 0;
};

}  // namespace rubble
