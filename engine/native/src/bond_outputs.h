// The bond model's outputs: statistics (one line per flush), break events, per-bond dumps. Each
// reads the per-atom rows (which the bond model keeps current between commands), so a restarted
// run reports the same.
#pragma once

#include <cstdio>
#include <vector>

#include "bond_options.h"
#include "lmptype.h"

namespace LAMMPS_NS {
class LAMMPS;
class FixPropertyAtom;
}  // namespace LAMMPS_NS

namespace rubble {

// Simulated time, s. LIGGGHTS does not keep its clock in restart files, so rubble counts time as
// step * dt (a case never changes dt).
double simulated_time(LAMMPS_NS::LAMMPS* lmp);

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

class BondOutputs {
 public:
  explicit BondOutputs(LAMMPS_NS::LAMMPS* lmp) : lmp_(lmp) {}
  ~BondOutputs();
  BondOutputs(const BondOutputs&) = delete;
  BondOutputs& operator=(const BondOutputs&) = delete;

  // Rank 0 opens the stats and breaks files (`append no`: with their header lines).
  void open(const BondOptions& opts);
  // The rows to read from now on (rubbleBondState).
  void attach(LAMMPS_NS::FixPropertyAtom* state) { fix_state_ = state; }

  // A break seen by this rank (the rank that owns the bond's lower-tag atom), written at the next flush.
  void add_event(const BreakEvent& e) { events_.push_back(e); }

  // formed: bonds have formed (before, the rows hold no bonds to read).
  BondStats stats(bool formed) const;                     // collective
  void flush(LAMMPS_NS::bigint step, bool formed);        // collective: stats line and break events to files
  void dump_bonds(const char* path, bool formed) const;   // collective: every bond, one line each,
                                                          // rank 0 writes

 private:
  LAMMPS_NS::LAMMPS* lmp_;
  int maxb_ = 0;
  BondParams params_;
  LAMMPS_NS::FixPropertyAtom* fix_state_ = nullptr;
  FILE* stats_fp_ = nullptr;
  FILE* breaks_fp_ = nullptr;
  std::vector<BreakEvent> events_;  // break events of bonds whose lower-tag atom is owned here
};

}  // namespace rubble
