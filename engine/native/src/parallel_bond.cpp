#include "parallel_bond.h"
#include "fix_styles.h"
#include "sync_fix.h"
#include "contact_batch.h"

#include <mpi.h>

#include <algorithm>
#include <charconv>
#include <ctime>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <string>
#include <map>
#include <unordered_map>
#include <vector>

#include "atom.h"
#include "comm.h"
#include "error.h"
#include "fix_external.h"
#include "fix_property_atom.h"
#include "group.h"
#include "input.h"
#include "lammps.h"
#include "domain.h"
#include "fix_property_global.h"
#include "force.h"
#include "neigh_list.h"
#include "pair.h"
#include "pair_gran.h"
#include "fix.h"
#include "modify.h"
#include "neighbor.h"
#include "output.h"
#include "update.h"

using LAMMPS_NS::bigint;

namespace rubble {

namespace {

constexpr const char* kFixState = "rubbleBondState";
constexpr const char* kFixCount = "rubbleBondCount";
constexpr const char* kFixRatio = "rubbleBondRatio";
constexpr const char* kFixExt = "rubbleBonds";
constexpr const char* kFixSync = "rubbleSync";

double parse_double(LAMMPS_NS::LAMMPS* lmp, const char* key, const char* s) {
  char* end = nullptr;
  const double v = std::strtod(s, &end);
  if (end == s || *end != '\0' || !std::isfinite(v)) {
    std::string msg = std::string("rubble_bonds: ") + key + " needs a number, got '" + s + "'";
    lmp->error->all(FLERR, msg.c_str());
  }
  return v;
}

void run_command(LAMMPS_NS::LAMMPS* lmp, const std::string& cmd) { lmp->input->one(cmd.c_str()); }

LAMMPS_NS::FixPropertyAtom* find_property(LAMMPS_NS::LAMMPS* lmp, const char* id) {
  const int i = lmp->modify->find_fix(id);
  if (i < 0) return nullptr;
  return static_cast<LAMMPS_NS::FixPropertyAtom*>(lmp->modify->fix[i]);
}

}  // namespace

double simulated_time(LAMMPS_NS::LAMMPS* lmp) {
  return static_cast<double>(lmp->update->ntimestep) * lmp->update->dt;
}

namespace {
// CPU time of this thread: the parts of the callback are timed without the time other processes
// take from this one on a shared machine.
double now_s() {
  timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}
}  // namespace

namespace {
// The slot of `partner` (intact or broken) in an atom's slots (its row past the head), -1 if none.
int slot_of(const double* slots, int maxb, int partner) {
  for (int r = 0; r < maxb; ++r) {
    if (slots[kSlot * r] == 0.0) break;
    if (static_cast<int>(std::fabs(slots[kSlot * r])) == partner) return r;
  }
  return -1;
}
}  // namespace

ParallelBonds::ParallelBonds(LAMMPS_NS::LAMMPS* lmp) : lmp_(lmp), profile_(std::getenv("RUBBLE_BOND_PROFILE") != nullptr) {}

ParallelBonds::~ParallelBonds() {
  if (profile_ && prof_steps_ > 0)
    std::fprintf(stderr,
                 "RUBBLE_BOND_PROFILE rank %d: %ld steps, %ld list rebuilds, %ld flagged bond-steps, %d bonds; "
                 "CPU seconds: rebuild %.4f batch %.4f flagged %.4f sums %.4f rows %.4f contacts %.4f total %.4f\n",
                 lmp_->comm->me, prof_steps_, prof_rebuilds_, prof_flagged_, nb_, prof_[0], prof_[1], prof_[2],
                 prof_[3], prof_[4], prof_[5], prof_[0] + prof_[1] + prof_[2] + prof_[3] + prof_[4] + prof_[5]);
  if (stats_fp_) std::fclose(stats_fp_);
  if (breaks_fp_) std::fclose(breaks_fp_);
}

void ParallelBonds::configure(int narg, char** arg) {
  if (configured()) lmp_->error->all(FLERR, "rubble_bonds: bonds are already configured");
  if (narg % 2 != 0) lmp_->error->all(FLERR, "rubble_bonds: expected key value pairs");
  std::string criterion = "abs", precision = "double", group = "all", skip_group, contacts = "liggghts";
  bool append = false;
  bool have_kn = false, have_kt = false, have_smax = false, have_tmax = false;
  for (int i = 0; i < narg; i += 2) {
    const std::string key = arg[i];
    const char* val = arg[i + 1];
    if (key == "kn") {
      params_.kn = parse_double(lmp_, "kn", val);
      have_kn = true;
    } else if (key == "kt") {
      params_.kt = parse_double(lmp_, "kt", val);
      have_kt = true;
    } else if (key == "lambda") {
      params_.lambda = parse_double(lmp_, "lambda", val);
    } else if (key == "sigma_max") {
      params_.sigma_max = parse_double(lmp_, "sigma_max", val);
      have_smax = true;
    } else if (key == "tau_max") {
      params_.tau_max = parse_double(lmp_, "tau_max", val);
      have_tmax = true;
    } else if (key == "criterion") {
      criterion = val;
    } else if (key == "precision") {
      precision = val;
    } else if (key == "contacts") {
      contacts = val;
    } else if (key == "damping") {
      params_.damping = parse_double(lmp_, "damping", val);
    } else if (key == "break_test") {
      // step: the test on the step's state (the reference's); midstep: on the state half a step on
      if (std::string(val) == "step") params_.lookahead = 0.0;
      else if (std::string(val) == "midstep") params_.lookahead = 0.5;
      else lmp_->error->all(FLERR, "rubble_bonds: break_test must be step or midstep");
    } else if (key == "cutoff") {
      cutoff_ = parse_double(lmp_, "cutoff", val);
    } else if (key == "form_step") {
      form_step_ = static_cast<bigint>(parse_double(lmp_, "form_step", val));
    } else if (key == "max_bonds") {
      maxb_ = static_cast<int>(parse_double(lmp_, "max_bonds", val));
    } else if (key == "ratio_every") {
      ratio_every_ = static_cast<bigint>(parse_double(lmp_, "ratio_every", val));
      if (ratio_every_ < 0) lmp_->error->all(FLERR, "rubble_bonds: ratio_every must be >= 0");
    } else if (key == "max_stretch") {
      max_stretch_ = parse_double(lmp_, "max_stretch", val);
    } else if (key == "group") {
      group = val;
    } else if (key == "skip_group") {
      skip_group = val;
    } else if (key == "stats") {
      stats_path_ = val;
    } else if (key == "breaks") {
      breaks_path_ = val;
    } else if (key == "append") {
      append = std::string(val) == "yes";
    } else {
      lmp_->error->all(FLERR, ("rubble_bonds: unknown keyword " + key).c_str());
    }
  }
  if (!have_kn || !have_kt || !have_smax || !have_tmax)
    lmp_->error->all(FLERR, "rubble_bonds: kn, kt, sigma_max and tau_max are required");
  if (params_.kn <= 0 || params_.kt <= 0) lmp_->error->all(FLERR, "rubble_bonds: kn and kt must be > 0");
  if (params_.lambda <= 0) lmp_->error->all(FLERR, "rubble_bonds: lambda must be > 0");
  if (params_.sigma_max <= 0 || params_.tau_max <= 0)
    lmp_->error->all(FLERR, "rubble_bonds: sigma_max and tau_max must be > 0");
  if (params_.damping < 0) lmp_->error->all(FLERR, "rubble_bonds: damping must be >= 0");
  if (cutoff_ < 1.0) lmp_->error->all(FLERR, "rubble_bonds: cutoff must be >= 1");
  if (maxb_ < 1 || maxb_ > 64) lmp_->error->all(FLERR, "rubble_bonds: max_bonds must be in 1..64");
  if (criterion == "abs") {
    params_.tension_only = false;
  } else if (criterion == "tension") {
    params_.tension_only = true;
  } else {
    lmp_->error->all(FLERR, "rubble_bonds: criterion must be abs or tension");
  }
  if (precision == "double" || precision == "mixed")
    mixed_ = precision == "mixed";
  else
    lmp_->error->all(FLERR, "rubble_bonds: precision must be double or mixed");
  if (contacts == "native" || contacts == "liggghts")
    contacts_ = contacts == "native";
  else
    lmp_->error->all(FLERR, "rubble_bonds: contacts must be native or liggghts");
  if (contacts_) {
    if (!lmp_->force->pair || std::strncmp(lmp_->force->pair_style, "gran", 4) != 0)
      lmp_->error->all(FLERR, "rubble_bonds: contacts native needs pair_style gran (model hertz/stiffness "
                              "tangential history) defined first");
    if (lmp_->force->newton_pair)
      lmp_->error->all(FLERR, "rubble_bonds: contacts native needs newton off");
  }
  const int igroup = lmp_->group->find(group.c_str());
  if (igroup < 0) lmp_->error->all(FLERR, ("rubble_bonds: no group " + group).c_str());
  groupbit_ = lmp_->group->bitmask[igroup];
  if (!skip_group.empty()) {
    const int iskip = lmp_->group->find(skip_group.c_str());
    if (iskip < 0) lmp_->error->all(FLERR, ("rubble_bonds: no group " + skip_group).c_str());
    skip_bit_ = lmp_->group->bitmask[iskip];
  }

  if (lmp_->comm->me == 0) {
    const char* mode = append ? "a" : "w";
    if (!stats_path_.empty()) {
      stats_fp_ = std::fopen(stats_path_.c_str(), mode);
      if (!stats_fp_) lmp_->error->one(FLERR, ("rubble_bonds: cannot open " + stats_path_).c_str());
      if (!append)
        std::fprintf(stats_fp_,
                     "step time intact broken broken_sigma broken_tau energy max_ratio max_stretch\n");
    }
    if (!breaks_path_.empty()) {
      breaks_fp_ = std::fopen(breaks_path_.c_str(), mode);
      if (!breaks_fp_) lmp_->error->one(FLERR, ("rubble_bonds: cannot open " + breaks_path_).c_str());
      if (!append) std::fprintf(breaks_fp_, "step time tag_a tag_b x y z criterion sigma tau\n");
    }
  }

  // Per-atom state: restart yes, no ghost communication (a bond is evaluated from the copy held
  // by an owned atom).
  std::string cmd = std::string("fix ") + kFixState + " all property/atom " + kFixState + " vector yes no no";
  const int nvalues = kHead + kSlot * maxb_;
  for (int i = 0; i < nvalues; ++i) cmd += " 0";
  run_command(lmp_, cmd);
  run_command(lmp_, std::string("fix ") + kFixCount + " all property/atom " + kFixCount + " scalar yes no no 0");
  run_command(lmp_, std::string("fix ") + kFixRatio + " all property/atom " + kFixRatio + " scalar yes no no 0");
  run_command(lmp_, std::string("fix ") + kFixExt + " all external pf/callback 1 1");
  // rubble/sync is registered with rubble's other styles (fix_styles.h, style_rubble.h).
  run_command(lmp_, std::string("fix ") + kFixSync + " all rubble/sync" + (contacts_ ? " contacts" : ""));
  LAMMPS_NS::Fix* sync = lmp_->modify->fix[lmp_->modify->find_fix(kFixSync)];
  if (std::strcmp(sync->style, "rubble/sync") != 0)
    lmp_->error->all(FLERR, "rubble_bonds: fix rubbleSync is not a rubble/sync fix");
  static_cast<FixRubbleSync*>(sync)->attach(this);
  fix_state_ = find_property(lmp_, kFixState);
  fix_count_ = find_property(lmp_, kFixCount);
  fix_ratio_ = find_property(lmp_, kFixRatio);
  const int iext = lmp_->modify->find_fix(kFixExt);
  fix_ext_ = static_cast<LAMMPS_NS::FixExternal*>(lmp_->modify->fix[iext]);
  fix_ext_->set_callback(&ParallelBonds::callback, this);
  ensure_ghost_cutoff();
}

bool ParallelBonds::skipped(int i, int j) const {
  const int* mask = lmp_->atom->mask;
  return skip_bit_ && (mask[i] & skip_bit_) && (mask[j] & skip_bit_);
}

void ParallelBonds::ensure_ghost_cutoff() {
  // Bond partners must be owned or ghost atoms: the ghost shell has to reach past the longest bond
  // that can still be intact. Velocities of ghosts are needed for the relative motion.
  double rmax_local = 0.0;
  for (int i = 0; i < lmp_->atom->nlocal; ++i) rmax_local = std::max(rmax_local, lmp_->atom->radius[i]);
  double rmax = 0.0;
  MPI_Allreduce(&rmax_local, &rmax, 1, MPI_DOUBLE, MPI_MAX, lmp_->world);
  const double need = 2.0 * rmax * std::max(cutoff_, 1.0 + max_stretch_) * 1.05;
  if (lmp_->comm->cutghostuser < need || !lmp_->comm->ghost_velocity) {
    char buf[128];
    std::snprintf(buf, sizeof buf, "communicate single vel yes cutoff %.9g",
                  std::max(need, lmp_->comm->cutghostuser));
    run_command(lmp_, buf);
  }
}

void ParallelBonds::callback(void* ptr, bigint step, int, int*, double**, double** fext) {
  static_cast<ParallelBonds*>(ptr)->compute(step, fext);
}

void ParallelBonds::form() {
  LAMMPS_NS::Atom* atom = lmp_->atom;
  const int nlocal = atom->nlocal, nall = atom->nlocal + atom->nghost;
  double** x = atom->x;
  double* radius = atom->radius;
  int* mask = atom->mask;
  int* tag = atom->tag;
  double** st = fix_state_->array_atom;

  double rmax = 0.0;
  for (int i = 0; i < nall; ++i) rmax = std::max(rmax, radius[i]);
  const double bin = std::max(2.0 * rmax * cutoff_, 1e-12);
  auto key = [&](long ix, long iy, long iz) {
    return (ix * 73856093L) ^ (iy * 19349663L) ^ (iz * 83492791L);
  };
  std::unordered_multimap<long, int> bins;
  bins.reserve(static_cast<size_t>(nall) * 2);
  std::vector<long> cell(3 * static_cast<size_t>(nall));
  for (int i = 0; i < nall; ++i) {
    if (!(mask[i] & groupbit_)) continue;
    for (int k = 0; k < 3; ++k) cell[3 * i + k] = static_cast<long>(std::floor(x[i][k] / bin));
    bins.emplace(key(cell[3 * i], cell[3 * i + 1], cell[3 * i + 2]), i);
  }
  std::vector<std::pair<int, int>> found;  // (tag, index)
  int overflow_tag = 0;
  for (int i = 0; i < nlocal; ++i) {
    double* s = st[i];
    for (int k = 0; k < kHead + kSlot * maxb_; ++k) s[k] = 0.0;
    s[0] = 1.0;
    if (!(mask[i] & groupbit_)) continue;
    found.clear();
    for (long dx = -1; dx <= 1; ++dx)
      for (long dy = -1; dy <= 1; ++dy)
        for (long dz = -1; dz <= 1; ++dz) {
          auto range = bins.equal_range(key(cell[3 * i] + dx, cell[3 * i + 1] + dy, cell[3 * i + 2] + dz));
          for (auto it = range.first; it != range.second; ++it) {
            const int j = it->second;
            if (j == i || tag[j] == tag[i]) continue;
            const double dxv = x[j][0] - x[i][0], dyv = x[j][1] - x[i][1], dzv = x[j][2] - x[i][2];
            const double rc = cutoff_ * (radius[i] + radius[j]);
            if (dxv * dxv + dyv * dyv + dzv * dzv < rc * rc) found.emplace_back(tag[j], j);
          }
        }
    std::sort(found.begin(), found.end());
    found.erase(std::unique(found.begin(), found.end(),
                            [](auto& a, auto& b) { return a.first == b.first; }),
                found.end());
    if (static_cast<int>(found.size()) > maxb_) {
      overflow_tag = tag[i];
      continue;
    }
    for (size_t n = 0; n < found.size(); ++n) {
      s[kHead + kSlot * n] = found[n].first;
      s[kHead + kSlot * n + 10] = -1.0;  // partner's slot of this bond: found on first use
    }
  }
  int any_overflow = 0;
  MPI_Allreduce(&overflow_tag, &any_overflow, 1, MPI_INT, MPI_MAX, lmp_->world);
  if (any_overflow) {
    char buf[200];
    std::snprintf(buf, sizeof buf,
                  "rubble_bonds: atom %d has more than max_bonds = %d neighbours within the cutoff",
                  any_overflow, maxb_);
    lmp_->error->all(FLERR, buf);
  }
  formed_ = true;
  // The pairs are still in LIGGGHTS' list for this step's forces; rubble takes them from the next.
  need_filter_ = true;
  filtered_ = false;
}

void ParallelBonds::compute(bigint step, double** fext) {
  LAMMPS_NS::Atom* atom = lmp_->atom;
  const int nlocal = atom->nlocal;

  if (!formed_checked_) {
    // After a restart the state says whether bonds were already formed; they never form twice.
    double mine = 0.0;
    for (int i = 0; i < nlocal; ++i) mine = std::max(mine, fix_state_->array_atom[i][0]);
    double any = 0.0;
    MPI_Allreduce(&mine, &any, 1, MPI_DOUBLE, MPI_MAX, lmp_->world);
    formed_ = any > 0.0;
    formed_checked_ = true;
  }
  if (!formed_ && step >= form_step_) form();
  if (!formed_) {
    for (int i = 0; i < nlocal; ++i) fext[i][0] = fext[i][1] = fext[i][2] = 0.0;
    return;
  }

  // A set-up call (start of every run, after a restart too) recomputes the forces of the current
  // step: evaluate the stored state, do not advance it. A repeated step would advance it twice.
  const bool increment = !lmp_->update->setupflag && step != last_step_;
  if (increment) last_step_ = step;
  const double dt = lmp_->update->dt;

  // RUBBLE_BOND_PROFILE: CPU time of each part of this callback, printed at exit.
  double tp[6] = {0, 0, 0, 0, 0, 0};
  if (profile_) tp[0] = now_s();
  // Local indices change only when LIGGGHTS re-neighbours (exchange, sort, borders: ago == 0).
  if (!list_valid_ || lmp_->neighbor->ago == 0 || nlocal != list_nlocal_ || atom->nghost != list_nghost_ ||
      dt != udt_) {
    rebuild(step);
    ++prof_rebuilds_;
  }
  if (profile_) tp[1] = tp[2] = now_s();

  // `contacts native`: the pairs' contacts. fused: in double with uniform lists every bond's loads
  // include its contact's (the bond batch adds it; set-up calls and re-run bonds add the same bits),
  // and only broken bonds' contacts are summed apart; otherwise every contact is summed apart.
  const bool with_contacts = contacts_ && filtered_;
  const bool fused = with_contacts && !mixed_ && uniform_ && cuniform_ && cfused_ok_;
  double t_contacts = 0.0;
  if (increment) {
    BatchIn in;
    in.n = nb_;
    in.ia = ia_.data();
    in.ib = ib_.data();
    in.x = atom->x[0];
    in.v = atom->v[0];
    in.w = atom->omega[0];
    in.alive = alive_.data();
    in.st = st_.data();
    in.out = out_.data();
    in.out_f = out_f_.data();
    in.mixed = mixed_;
    in.flagged = flagged_.data();
    in.stride = cap_;
    in.cst = cst_.data();
    for (int k = 0; k < kNumBatchConst; ++k) in.uc[k] = ucst_[k];
    in.dt = dt;
    in.sigma_max = params_.sigma_max;
    in.tau_max = params_.tau_max;
  in.lookahead = params_.lookahead;
    in.lookahead = params_.lookahead;
    in.tension_only = params_.tension_only;
    // fused: the bond batch computes the bonds' contacts (pairs [0, nb_)) from the atom data it
    // gathers anyway; the contact batch the rest.
    ContactBatchIn cin;
    if (with_contacts) cin = contact_input(true, dt);
    if (fused) in.contact = &cin;
    const int nflag = nb_ > 0 ? bond_batch(in, uniform_, params_.damping > 0.0) : 0;
    if (with_contacts) {
      const double t0 = profile_ ? now_s() : 0.0;
      contact_loads(cin, fused ? nb_ : 0);
      if (profile_) t_contacts = now_s() - t0;
    }
    if (profile_) tp[2] = now_s();
    ++prof_steps_;
    prof_flagged_ += nflag;
    // Flagged bonds (breaking, stretched, or a rare branch of the kernel) go through bond_step();
    // the loads of those that stay intact then come from the batch's expressions, as for all others.
    int nre = 0;
    for (int k = 0; k < nflag; ++k) {
      const int b = flagged_[k];
      scalar_bond(b, step, true, dt);
      if (alive_[b]) flagged_[nre++] = b;
    }
    batch_loads(flagged_.data(), nre, fused);
  } else {
    if (with_contacts) {
      const double t0 = profile_ ? now_s() : 0.0;
      contact_loads(contact_input(false, dt), 0);
      if (profile_) t_contacts = now_s() - t0;
    }
    // Set-up call: bond_step() checks every bond (stretch limit) and computes its exact stress
    // ratio; the loads come from the batch's expressions, as on every step.
    int nre = 0;
    for (int b = 0; b < nb_; ++b)
      if (alive_[b]) {
        scalar_bond(b, step, false, dt);
        flagged_[nre++] = b;
      }
    batch_loads(flagged_.data(), nre, fused);
  }

  if (profile_) tp[3] = now_s();
  if (mixed_) {
    if (with_contacts) sum_loads<float, 2>(out_f_.data(), fext);
    else sum_loads<float, 0>(out_f_.data(), fext);
  } else {
    if (fused) sum_loads<double, 1>(out_.data(), fext);
    else if (with_contacts) sum_loads<double, 2>(out_.data(), fext);
    else sum_loads<double, 0>(out_.data(), fext);
  }

  // Outputs (thermo, dumps, restart files) at the end of this step, or right after a set-up call,
  // read the per-atom arrays: make them current.
  if (profile_) tp[4] = now_s();
  if (!increment || step == lmp_->output->next) write_rows_and_ratios();
  else if (ratio_every_ > 0 && step % ratio_every_ == 0) write_ratios();
  if (profile_) {
    tp[5] = now_s();
    for (int k = 0; k < 5; ++k) prof_[k] += tp[k + 1] - tp[k];
    prof_[increment ? 1 : 2] -= t_contacts;  // the contact batch apart (a fused part stays in batch)
    prof_[5] += t_contacts;
  }
}

template <typename T, int kContacts>
void ParallelBonds::sum_loads(const T* loads, double** fext) {
  // An atom's load is summed over its bonds in its slot order, so it does not depend on the order
  // atoms are stored in (restarts, sorting, ranks). Contacts: kContacts 1, the bonds' loads already
  // include their contacts' (the bond batch added them); 2, each bond's contact is added to the
  // bond's load first, the same addition, so both give the same bits. Then the contacts of broken
  // bonds, in slot order too.
  LAMMPS_NS::Atom* atom = lmp_->atom;
  const int nlocal = atom->nlocal;
  double** torque = atom->torque;
  const T* F = loads;
  const long S = cap_;
  const double* C = cout_.data();
  const long CS = ccap_;
  const int* ent = ent_.data();
  // Row k of pair b's loads: the bond's, with its contact's in mode 2.
  auto load = [&](int k, int b) -> double {
    if constexpr (kContacts == 2) return static_cast<double>(F[k * S + b]) + C[k * CS + b];
    else return static_cast<double>(F[k * S + b]);
  };
  for (int i = 0; i < nlocal; ++i) {
    double f0 = 0.0, f1 = 0.0, f2 = 0.0, t0 = 0.0, t1 = 0.0, t2 = 0.0;
    // The contact of pair p alone on this atom (its end e: 0 a, 1 b).
    auto add_contact = [&](int p, int e) {
      const long to = e ? 6 * CS : 3 * CS;
      if (e) {
        f0 += -C[p];
        f1 += -C[CS + p];
        f2 += -C[2 * CS + p];
      } else {
        f0 += C[p];
        f1 += C[CS + p];
        f2 += C[2 * CS + p];
      }
      t0 += C[to + p];
      t1 += C[to + CS + p];
      t2 += C[to + 2 * CS + p];
    };
    for (int k = start_[i], e = start_[i + 1]; k < e; ++k) {
      const int c = ent[k];
      if (c < 0) {  // broken since the last rebuild: its contact stays
        if (kContacts > 0) add_contact(~c >> 1, ~c & 1);
        continue;
      }
      const int b = c >> 1;
      if (c & 1) {
        f0 += -load(0, b);
        f1 += -load(1, b);
        f2 += -load(2, b);
        t0 += load(6, b);
        t1 += load(7, b);
        t2 += load(8, b);
      } else {
        f0 += load(0, b);
        f1 += load(1, b);
        f2 += load(2, b);
        t0 += load(3, b);
        t1 += load(4, b);
        t2 += load(5, b);
      }
    }
    if (kContacts > 0)
      for (int k = cstart_[i], e = cstart_[i + 1]; k < e; ++k) add_contact(cent_[k] >> 1, cent_[k] & 1);
    fext[i][0] = f0;
    fext[i][1] = f1;
    fext[i][2] = f2;
    torque[i][0] += t0;
    torque[i][1] += t1;
    torque[i][2] += t2;
  }
}

void ParallelBonds::batch_loads(const int* sel, int n, bool add_contacts) {
  if (n <= 0) return;
  LAMMPS_NS::Atom* atom = lmp_->atom;
  const long S = (n + 7) / 8 * 8;
  sub_ia_.assign(2 * S, 0);
  sub_st_.assign(8 * S, 0.0);
  if (mixed_) sub_out_f_.assign(9 * S, 0.0f);
  else sub_out_.assign(9 * S, 0.0);
  sub_alive_.assign(S, 1);
  if (!uniform_) sub_cst_.assign(static_cast<size_t>(kNumBatchConst) * S, 0.0);
  for (int j = 0; j < n; ++j) {
    const int b = sel[j];
    sub_ia_[j] = ia_[b];
    sub_ia_[S + j] = ib_[b];
    for (int k = 0; k < 8; ++k) sub_st_[k * S + j] = st_[k * cap_ + b];
    if (!uniform_)
      for (int f = 0; f < kNumBatchConst; ++f) sub_cst_[f * S + j] = cst_[f * cap_ + b];
  }
  BatchIn in;
  in.n = n;
  in.ia = sub_ia_.data();
  in.ib = sub_ia_.data() + S;
  in.x = atom->x[0];
  in.v = atom->v[0];
  in.w = atom->omega[0];
  in.alive = sub_alive_.data();
  in.st = sub_st_.data();
  in.out = sub_out_.data();
  in.out_f = sub_out_f_.data();
  in.mixed = mixed_;
  flagged_scratch_.resize(S);
  in.flagged = flagged_scratch_.data();
  in.stride = S;
  in.cst = sub_cst_.data();
  for (int k = 0; k < kNumBatchConst; ++k) in.uc[k] = ucst_[k];
  in.dt = lmp_->update->dt;
  in.sigma_max = params_.sigma_max;
  in.tau_max = params_.tau_max;
  in.lookahead = params_.lookahead;
  in.tension_only = params_.tension_only;
  in.increment = false;
  bond_batch(in, uniform_, params_.damping > 0.0);
  for (int j = 0; j < n; ++j)
    for (int k = 0; k < 9; ++k) {
      if (mixed_) out_f_[k * cap_ + sel[j]] = sub_out_f_[k * S + j];
      else if (add_contacts) out_[k * cap_ + sel[j]] = sub_out_[k * S + j] + cout_[k * ccap_ + sel[j]];
      else out_[k * cap_ + sel[j]] = sub_out_[k * S + j];
    }
}

void ParallelBonds::scalar_bond(int b, bigint step, bool increment, double dt) {
  LAMMPS_NS::Atom* atom = lmp_->atom;
  double** x = atom->x;
  double** v = atom->v;
  double** omega = atom->omega;
  const int a = ia_[b], bb = ib_[b];
  const BondConst& c = const_of(b);
  double s8[8];
  for (int k = 0; k < 8; ++k) s8[k] = st_[k * cap_ + b];
  BondLoads o;
  const int broke =
      bond_step(s8, x[a], x[bb], v[a], v[bb], omega[a], omega[bb], c, params_, dt, increment, !increment, o);
  if (broke) {
    const int nlocal = atom->nlocal;
    if (a < nlocal) {
      const double la = o.length * c.la_frac;
      BreakEvent ev{step, simulated_time(lmp_), ta_[b], tb_[b],
                    {x[a][0] + la * o.n[0], x[a][1] + la * o.n[1], x[a][2] + la * o.n[2]},
                    broke, o.sigma, o.tau};
      events_.push_back(ev);
    }
    alive_[b] = 0;
    for (int k = 0; k < 8; ++k) st_[k * cap_ + b] = 0.0;
    double** st = fix_state_->array_atom;
    double* count = fix_count_->vector_atom;
    for (int end = 0; end < 2; ++end) {
      const int i = end ? bb : a;
      if (i >= nlocal) continue;
      const int s = end ? sb_[b] : sa_[b];
      if (s < 0) continue;
      double* slot = st[i] + kHead + kSlot * s;
      slot[0] = -static_cast<double>(end ? ta_[b] : tb_[b]);
      slot[1] = broke;
      for (int k = 2; k < 9; ++k) slot[k] = 0.0;
      slot[9] = o.ratio;
      count[i] -= 1.0;
      for (int k = start_[i]; k < start_[i + 1]; ++k)
        if (ent_[k] >= 0 && (ent_[k] >> 1) == b) ent_[k] = ~ent_[k];  // broken: ~entry keeps its pair
    }
    return;
  }
  const double stretch = (o.length - atom->radius[a] - atom->radius[bb]) / (atom->radius[a] + atom->radius[bb]);
  if (stretch > max_stretch_) {
    char buf[240];
    std::snprintf(buf, sizeof buf,
                  "rubble_bonds: bond %d-%d stretched by %.3g (r_a + r_b) at step " BIGINT_FORMAT
                  ", beyond max_stretch = %.3g: unstable time step? try a smaller dt",
                  ta_[b], tb_[b], stretch, step, max_stretch_);
    lmp_->error->one(FLERR, buf);
  }
  if (increment)
    for (int k = 0; k < 8; ++k) st_[k * cap_ + b] = s8[k];
  // Its loads are not stored: both callers take the loads of every bond that stays intact from
  // the batch's expressions (batch_loads), and a broken bond's are never summed.
}

double ParallelBonds::ratio_of(int b) const {
  const BondConst& c = const_of(b);
  const double* s = st_.data() + b;
  const long S = cap_;
  const double fn = s[0], fs0 = s[S], fs1 = s[2 * S], fs2 = s[3 * S], mt = s[4 * S];
  const double mb0 = s[5 * S], mb1 = s[6 * S], mb2 = s[7 * S];
  // The exact stresses of bond_step(), same operations.
  const double fn_term = params_.tension_only ? fn : std::fabs(fn);
  const double mt_term = std::fabs(mt) * c.r_over_j;
  const double sigma = fn_term * c.inv_area + std::sqrt(mb0 * mb0 + mb1 * mb1 + mb2 * mb2) * c.r_over_i;
  const double tau = std::sqrt(fs0 * fs0 + fs1 * fs1 + fs2 * fs2) * c.inv_area + mt_term;
  const double rs = sigma / params_.sigma_max;
  const double rt = tau / params_.tau_max;
  return rs > rt ? rs : rt;
}

void ParallelBonds::write_row(int i) {
  double* row = fix_state_->array_atom[i];
  for (int k = start_[i]; k < start_[i + 1]; ++k) {
    const int c = ent_[k];
    double* slot = row + kHead + kSlot * entslot_[k];
    if (contacts_) {  // the bond's contact history (pair b is bond b), kept when it broke
      const int p = (c < 0 ? ~c : c) >> 1;
      for (int d = 0; d < 3; ++d) slot[11 + d] = ch_[d * ccap_ + p];
    }
    if (c < 0) continue;
    const int b = c >> 1;
    for (int q = 0; q < 8; ++q) slot[1 + q] = st_[q * cap_ + b];
    slot[9] = ratio_of(b);
  }
  write_contact_row(i);
}

void ParallelBonds::write_rows_and_ratios() {
  if (!list_valid_) return;
  LAMMPS_NS::Atom* atom = lmp_->atom;
  const int nlocal = atom->nlocal;
  // The list's local indices are those of its last rebuild; if a command run between sub-runs
  // (`run N every M ...`) added, removed or sorted atoms since, write by tag instead.
  bool same = nlocal >= list_nlocal_;
  for (int i = 0; same && i < list_nlocal_; ++i) same = atom->tag[i] == tag_local_[i];
  if (same) {
    for (int i = 0; i < list_nlocal_; ++i) write_row(i);
  } else {
    write_rows_by_tag();
  }
  double* ratio_atom = fix_ratio_->vector_atom;
  double** st = fix_state_->array_atom;
  for (int i = 0; i < nlocal; ++i) {
    const double* si = st[i] + kHead;
    double rmax = 0.0;
    for (int s = 0; s < maxb_; ++s, si += kSlot) {
      if (si[0] == 0.0) break;
      if (si[0] < 0.0) continue;
      rmax = std::max(rmax, si[9]);
    }
    ratio_atom[i] = rmax;
  }
}

void ParallelBonds::write_ratios() {
  // The per-atom largest stress ratio of the intact bonds in the list, between outputs (the far
  // field's release check reads it every ratio_every steps; rows are written only for outputs).
  // Bonds left out of the list (both ends frozen) are unloaded and count as 0.
  double* ratio_atom = fix_ratio_->vector_atom;
  const int* ent = ent_.data();
  for (int i = 0; i < list_nlocal_; ++i) {
    double rmax = 0.0;
    for (int k = start_[i], e = start_[i + 1]; k < e; ++k)
      if (ent[k] >= 0) rmax = std::max(rmax, ratio_of(ent[k] >> 1));
    ratio_atom[i] = rmax;
  }
}

void ParallelBonds::sync() {
  if (!list_valid_) return;
  write_rows_and_ratios();
  list_valid_ = false;
}

void ParallelBonds::pre_exchange() {
  if (!list_valid_) return;
  LAMMPS_NS::Atom* atom = lmp_->atom;
  LAMMPS_NS::Domain* domain = lmp_->domain;
  if (atom->nlocal < list_nlocal_)
    lmp_->error->one(FLERR, "rubble_bonds: atoms were removed before rubble's pre_exchange (not supported)");
  for (int i = 0; i < list_nlocal_; ++i)
    if (atom->tag[i] != tag_local_[i])
      lmp_->error->one(FLERR, "rubble_bonds: atoms were reordered before rubble's pre_exchange (not supported)");
  // One rank: exchange moves no atom to another rank, and the rebuild after it finds every bond's
  // state in this list by tag. Several: the atoms outside this sub-domain leave now, with their row.
  if (lmp_->comm->nprocs == 1) return;
  const bool all = domain->box_change || domain->triclinic;
  const double* lo = domain->sublo;
  const double* hi = domain->subhi;
  double** x = atom->x;
  double** st = fix_state_->array_atom;
  const double stamp = 1.0 + static_cast<double>(lmp_->update->ntimestep);
  for (int i = 0; i < list_nlocal_; ++i) {
    const double* xi = x[i];
    if (all || xi[0] < lo[0] || xi[0] >= hi[0] || xi[1] < lo[1] || xi[1] >= hi[1] || xi[2] < lo[2] ||
        xi[2] >= hi[2]) {
      write_row(i);
      st[i][0] = stamp;
    }
  }
}

void ParallelBonds::write_rows_by_tag() {
  LAMMPS_NS::Atom* atom = lmp_->atom;
  const int nlocal = atom->nlocal;
  double** st = fix_state_->array_atom;
  for (int b = 0; b < nb_; ++b) {
    if (!alive_[b]) continue;  // its rows were written when it broke
    for (int end = 0; end < 2; ++end) {
      const int t = end ? tb_[b] : ta_[b], partner = end ? ta_[b] : tb_[b];
      const int i = atom->map(t);
      if (i < 0 || i >= nlocal) continue;
      double* row = st[i] + kHead;
      int s = end ? sb_[b] : sa_[b];
      if (s < 0 || static_cast<int>(row[kSlot * s]) != partner) {
        s = -1;
        for (int q = 0; q < maxb_; ++q) {
          if (row[kSlot * q] == 0.0) break;
          if (static_cast<int>(row[kSlot * q]) == partner) {
            s = q;
            break;
          }
        }
        if (s < 0) continue;
      }
      double* slot = row + kSlot * s;
      for (int q = 0; q < 8; ++q) slot[1 + q] = st_[q * cap_ + b];
      slot[9] = ratio_of(b);
    }
  }
  write_contact_rows_by_tag();
}

void ParallelBonds::rebuild(bigint step) {
  LAMMPS_NS::Atom* atom = lmp_->atom;
  const int nlocal = atom->nlocal, nall = atom->nlocal + atom->nghost;
  int* tag = atom->tag;
  double** st = fix_state_->array_atom;
  double* radius = atom->radius;
  double* rmass = atom->rmass;
  double* count = fix_count_->vector_atom;

  if (atom->map_tag_max + 1 > static_cast<int>(owned_build_.size())) owned_build_.resize(atom->map_tag_max + 1, -1);
  if (list_valid_) {
    // An atom that arrived from another rank since the last rebuild must carry a row written by
    // that rank's pre_exchange of this step; anything else would be a stale state.
    const double stamp = 1.0 + static_cast<double>(lmp_->update->ntimestep);
    for (int i = 0; i < nlocal; ++i) {
      if (owned_build_[tag[i]] == build_id_) continue;
      const double* row = st[i];
      bool has_bonds = false;
      for (int s = 0; s < maxb_ && row[kHead + kSlot * s] != 0.0; ++s) has_bonds |= row[kHead + kSlot * s] > 0.0;
      if (has_bonds && row[0] != stamp) {
        char buf[200];
        std::snprintf(buf, sizeof buf,
                      "rubble_bonds: atom %d arrived at step " BIGINT_FORMAT " without its current bond state",
                      tag[i], step);
        lmp_->error->one(FLERR, buf);
      }
    }
    write_rows_by_tag();
  }
  if (nall > 0 && (atom->x[nall - 1] != atom->x[0] + 3 * (nall - 1) || atom->v[nall - 1] != atom->v[0] + 3 * (nall - 1) ||
                   atom->omega[nall - 1] != atom->omega[0] + 3 * (nall - 1)))
    lmp_->error->one(FLERR, "rubble_bonds: per-atom x, v, omega are not contiguous arrays");

  const double dt = lmp_->update->dt;
  ia_.clear();
  ib_.clear();
  ta_.clear();
  tb_.clear();
  sa_.clear();
  sb_.clear();
  bc_.clear();
  std::vector<double> state;  // AoS while collecting
  std::vector<int> bond_of(static_cast<size_t>(nlocal) * maxb_, -1);
  int lost_a = 0, lost_b = 0;
  for (int i = 0; i < nlocal; ++i) {
    double* si = st[i] + kHead;
    const int ti = tag[i];
    for (int s = 0; s < maxb_; ++s) {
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
      if (skipped(i, j)) continue;
      // The partner's slot of this bond when the partner is owned here too; slot[10] remembers it
      // (slots never move once formed).
      int q = -1;
      if (j < nlocal) {
        double* sj = st[j] + kHead;
        const int hint = static_cast<int>(slot[10]);
        if (hint >= 0 && hint < maxb_ && static_cast<int>(std::fabs(sj[kSlot * hint])) == ti) {
          q = hint;
        } else {
          for (int r = 0; r < maxb_; ++r) {
            if (sj[kSlot * r] == 0.0) break;
            if (static_cast<int>(std::fabs(sj[kSlot * r])) == ti) {
              q = r;
              slot[10] = r;
              break;
            }
          }
        }
      }
      const int id = static_cast<int>(ia_.size());
      const int a = i_is_a ? i : j, b = i_is_a ? j : i;
      ia_.push_back(a);
      ib_.push_back(b);
      ta_.push_back(tag[a]);
      tb_.push_back(tag[b]);
      sa_.push_back(static_cast<signed char>(i_is_a ? s : q));
      sb_.push_back(static_cast<signed char>(i_is_a ? q : s));
      bond_of[static_cast<size_t>(i) * maxb_ + s] = id;
      if (q >= 0) bond_of[static_cast<size_t>(j) * maxb_ + q] = id;
      state.insert(state.end(), slot + 1, slot + 9);
      bc_.push_back(bond_constants(radius[a], radius[b], rmass[a], rmass[b], params_));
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
  nb_ = static_cast<int>(ia_.size());
  cap_ = std::max<long>(8, (nb_ + 7) / 8 * 8);
  st_.assign(8 * cap_, 0.0);
  if (mixed_) out_f_.assign(9 * cap_, 0.0f);
  else out_.assign(9 * cap_, 0.0);
  alive_.assign(cap_, 0);
  flagged_.assign(cap_, 0);
  for (int b = 0; b < nb_; ++b) {
    for (int k = 0; k < 8; ++k) st_[k * cap_ + b] = state[8 * static_cast<size_t>(b) + k];
    alive_[b] = 1;
  }
  // Stretch limit, flagged a little early; bond_step() then applies the exact test.
  auto len_flag = [&](int b) {
    const double rs = radius[ia_[b]] + radius[ib_[b]];
    return (1.0 + max_stretch_) * rs * (1.0 - 1e-9);
  };
  uniform_ = true;
  for (int b = 1; b < nb_ && uniform_; ++b)
    uniform_ = radius[ia_[b]] == radius[ia_[0]] && radius[ib_[b]] == radius[ib_[0]] &&
               rmass[ia_[b]] == rmass[ia_[0]] && rmass[ib_[b]] == rmass[ib_[0]];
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

  // Per owned atom: its bonds in slot order.
  start_.assign(nlocal + 1, 0);
  ent_.clear();
  entslot_.clear();
  for (int i = 0; i < nlocal; ++i) {
    start_[i] = static_cast<int>(ent_.size());
    const double* si = st[i] + kHead;
    int n = 0;
    for (int s = 0; s < maxb_; ++s) {
      const double partner = si[kSlot * s];
      if (partner == 0.0) break;
      if (partner < 0.0) continue;
      ++n;
      const int id = bond_of[static_cast<size_t>(i) * maxb_ + s];
      if (id < 0) continue;
      ent_.push_back(2 * id + (tag[i] > static_cast<int>(partner) ? 1 : 0));
      entslot_.push_back(static_cast<signed char>(s));
    }
    count[i] = n;
  }
  start_[nlocal] = static_cast<int>(ent_.size());

  if (contacts_) rebuild_contacts(lmp_->neighbor->ago == 0);

  ++build_id_;
  tag_local_.assign(tag, tag + nlocal);
  for (int i = 0; i < nlocal; ++i) owned_build_[tag[i]] = build_id_;
  list_nlocal_ = nlocal;
  list_nghost_ = atom->nghost;
  list_valid_ = true;
}

BondStats ParallelBonds::stats() const {
  LAMMPS_NS::Atom* atom = lmp_->atom;
  double local[7] = {0, 0, 0, 0, 0, 0, 0};  // intact broken bsig btau energy ratio stretch
  if (fix_state_ && formed_) {
    double** st = fix_state_->array_atom;
    for (int i = 0; i < atom->nlocal; ++i) {
      const double* si = st[i];
      const int ti = atom->tag[i];
      for (int s = 0; s < maxb_; ++s) {
        const double* slot = si + kHead + kSlot * s;
        if (slot[0] == 0.0) break;
        const int tj = static_cast<int>(std::fabs(slot[0]));
        if (tj < ti) continue;  // counted from the lower-tag atom
        if (slot[0] > 0.0) {
          local[0] += 1;
          local[5] = std::max(local[5], slot[9]);
          const int j = atom->map(tj);
          const double rj = j >= 0 ? atom->radius[j] : atom->radius[i];
          BondState bs;
          bs.fn = slot[1];
          bs.fs[0] = slot[2]; bs.fs[1] = slot[3]; bs.fs[2] = slot[4];
          bs.mt = slot[5];
          bs.mb[0] = slot[6]; bs.mb[1] = slot[7]; bs.mb[2] = slot[8];
          local[4] += bond_energy(bs, bond_section(atom->radius[i], rj, params_.lambda), params_);
          if (j >= 0) {
            const double* xi = atom->x[i];
            const double* xj = atom->x[j];
            const double L = std::sqrt((xj[0] - xi[0]) * (xj[0] - xi[0]) + (xj[1] - xi[1]) * (xj[1] - xi[1]) +
                                       (xj[2] - xi[2]) * (xj[2] - xi[2]));
            local[6] = std::max(local[6], (L - atom->radius[i] - rj) / (atom->radius[i] + rj));
          }
        } else {
          local[1] += 1;
          const int code = static_cast<int>(slot[1]);
          if (code & kBrokeSigma) local[2] += 1;
          if (code & kBrokeTau) local[3] += 1;
        }
      }
    }
  }
  double sums[5], maxes[2];
  MPI_Allreduce(local, sums, 5, MPI_DOUBLE, MPI_SUM, lmp_->world);
  MPI_Allreduce(local + 5, maxes, 2, MPI_DOUBLE, MPI_MAX, lmp_->world);
  BondStats out;
  out.intact = sums[0];
  out.broken = sums[1];
  out.broken_sigma = sums[2];
  out.broken_tau = sums[3];
  out.energy = sums[4];
  out.max_ratio = maxes[0];
  out.max_stretch = maxes[1];
  return out;
}

namespace {

// Every rank's rows, concatenated on rank 0 in rank order (empty elsewhere).
std::vector<double> gather_to_root(const std::vector<double>& mine, MPI_Comm world, int me, int nprocs) {
  int n = static_cast<int>(mine.size());
  std::vector<int> counts(nprocs), displs(nprocs);
  MPI_Gather(&n, 1, MPI_INT, counts.data(), 1, MPI_INT, 0, world);
  std::vector<double> all;
  if (me == 0) {
    int tot = 0;
    for (int p = 0; p < nprocs; ++p) {
      displs[p] = tot;
      tot += counts[p];
    }
    all.resize(tot);
  }
  MPI_Gatherv(mine.data(), n, MPI_DOUBLE, all.data(), counts.data(), displs.data(), MPI_DOUBLE, 0, world);
  return all;
}

}  // namespace

void ParallelBonds::flush(bigint step) {
  const BondStats s = stats();
  MPI_Comm world = lmp_->world;
  const int me = lmp_->comm->me, nprocs = lmp_->comm->nprocs;
  if (me == 0 && stats_fp_) {
    std::fprintf(stats_fp_, BIGINT_FORMAT " %.10g %.0f %.0f %.0f %.0f %.10g %.10g %.10g\n", step,
                 simulated_time(lmp_), s.intact, s.broken, s.broken_sigma, s.broken_tau, s.energy,
                 s.max_ratio, s.max_stretch);
    std::fflush(stats_fp_);
  }
  // Gather the break events of all ranks to rank 0, in a rank-independent order.
  constexpr int kW = 10;
  std::vector<double> mine;
  mine.reserve(events_.size() * kW);
  for (const BreakEvent& e : events_) {
    const double row[kW] = {static_cast<double>(e.step), e.time, static_cast<double>(e.tag_a),
                            static_cast<double>(e.tag_b), e.x[0], e.x[1], e.x[2],
                            static_cast<double>(e.code), e.sigma, e.tau};
    mine.insert(mine.end(), row, row + kW);
  }
  events_.clear();
  const std::vector<double> all = gather_to_root(mine, world, me, nprocs);
  if (me == 0 && breaks_fp_ && !all.empty()) {
    const size_t ne = all.size() / kW;
    std::vector<size_t> order(ne);
    for (size_t k = 0; k < ne; ++k) order[k] = k;
    std::sort(order.begin(), order.end(), [&](size_t p, size_t q) {
      for (int c : {0, 2, 3})
        if (all[p * kW + c] != all[q * kW + c]) return all[p * kW + c] < all[q * kW + c];
      return false;
    });
    static const char* names[] = {"none", "sigma", "tau", "both"};
    for (size_t k : order) {
      const double* e = &all[k * kW];
      std::fprintf(breaks_fp_, "%.0f %.10g %.0f %.0f %.10g %.10g %.10g %s %.10g %.10g\n", e[0], e[1], e[2], e[3],
                   e[4], e[5], e[6], names[static_cast<int>(e[7]) & 3], e[8], e[9]);
    }
    std::fflush(breaks_fp_);
  }
}

void ParallelBonds::dump_bonds(const char* path) const {
  LAMMPS_NS::Atom* atom = lmp_->atom;
  constexpr int kW = 12;
  std::vector<double> mine;
  if (fix_state_ && formed_) {
    double** st = fix_state_->array_atom;
    for (int i = 0; i < atom->nlocal; ++i) {
      const int ti = atom->tag[i];
      for (int s = 0; s < maxb_; ++s) {
        const double* slot = st[i] + kHead + kSlot * s;
        if (slot[0] == 0.0) break;
        const int tj = static_cast<int>(std::fabs(slot[0]));
        if (tj < ti) continue;
        const int j = atom->map(tj);
        const double* xi = atom->x[i];
        const double* xj = j >= 0 ? atom->x[j] : xi;
        const bool intact = slot[0] > 0.0;
        const double fs = std::sqrt(slot[2] * slot[2] + slot[3] * slot[3] + slot[4] * slot[4]);
        const double mb = std::sqrt(slot[6] * slot[6] + slot[7] * slot[7] + slot[8] * slot[8]);
        const double row[kW] = {static_cast<double>(ti), static_cast<double>(tj), intact ? 1.0 : 0.0,
                                intact ? 0.0 : slot[1], slot[9], intact ? slot[1] : 0.0, fs, slot[5], mb,
                                0.5 * (xi[0] + xj[0]), 0.5 * (xi[1] + xj[1]), 0.5 * (xi[2] + xj[2])};
        mine.insert(mine.end(), row, row + kW);
      }
    }
  }
  MPI_Comm world = lmp_->world;
  const int me = lmp_->comm->me, nprocs = lmp_->comm->nprocs;
  const std::vector<double> all = gather_to_root(mine, world, me, nprocs);
  if (me != 0) return;
  const size_t nb = all.size() / kW;
  std::vector<size_t> order(nb);
  for (size_t k = 0; k < nb; ++k) order[k] = k;
  std::sort(order.begin(), order.end(), [&](size_t p, size_t q) {
    if (all[p * kW] != all[q * kW]) return all[p * kW] < all[q * kW];
    return all[p * kW + 1] < all[q * kW + 1];
  });
  FILE* fp = std::fopen(path, "w");
  if (!fp) lmp_->error->one(FLERR, (std::string("rubble_dump_bonds: cannot open ") + path).c_str());
  std::fprintf(fp, "# step " BIGINT_FORMAT " time %.10g\n", lmp_->update->ntimestep, simulated_time(lmp_));
  std::fprintf(fp, "tag_a tag_b intact broke_by ratio fn fs mt mb x y z\n");
  // The text of printf's "%.0f" x 4 and "%.10g" x 8, made with std::to_chars (specified to give
  // printf's digits, several times faster: a T61 run writes 200 of these files of 17,000 rows).
  std::string text;
  text.reserve(order.size() * 110);
  char buf[40];
  for (size_t k : order) {
    const double* r = &all[k * kW];
    for (int c = 0; c < kW; ++c) {
      const std::to_chars_result res = c < 4 ? std::to_chars(buf, buf + sizeof buf, r[c], std::chars_format::fixed, 0)
                                             : std::to_chars(buf, buf + sizeof buf, r[c], std::chars_format::general, 10);
      text.append(buf, res.ptr);
      text.push_back(c + 1 < kW ? ' ' : '\n');
    }
  }
  std::fwrite(text.data(), 1, text.size(), fp);
  std::fclose(fp);
}

// --- Contacts of bonded neighbours (`contacts native`) ------------------------------------------

void ParallelBonds::filter_pair_list(bool setup) {
  if (!contacts_) return;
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
  int* tag = atom->tag;
  double** st = fix_state_->array_atom;
  bool any_formed = formed_;
  int partners[64];
  // A pair is rubble's once its atoms are bonded, for good: it leaves the neighbour list of the
  // owned atom that holds it (newton off: an owned-owned pair once, an owned-ghost pair on both
  // ranks); the owned atom's slots name all its partners.
  for (int ii = 0; ii < list->inum; ++ii) {
    const int i = list->ilist[ii];
    if (i >= nlocal) continue;
    const double* row = st[i];
    if (row[0] == 0.0) continue;
    any_formed = true;
    int np = 0;
    for (int s = 0; s < maxb_; ++s) {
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

void ParallelBonds::load_contact_constants() {
  LAMMPS_NS::Modify* modify = lmp_->modify;
  const int nt = lmp_->atom->ntypes;
  if (lmp_->force->nktv2p != 1.0)
    lmp_->error->all(FLERR, "rubble_bonds: contacts native needs SI units");
  auto table = [&](const char* name) {
    auto* f = static_cast<LAMMPS_NS::FixPropertyGlobal*>(
        modify->find_fix_property(name, "property/global", "peratomtypepair", nt, nt, "rubble_bonds contacts native"));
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

void ParallelBonds::rebuild_contacts(bool reneighboured) {
  // Pairs [0, nb_) are the bonds of the bond list, in its order (so the bond batch can compute their
  // contacts, and their loads are summed with the bonds'); after them every broken bond whose
  // partner is in sight.
  LAMMPS_NS::Atom* atom = lmp_->atom;
  const int nlocal = atom->nlocal;
  int* tag = atom->tag;
  double** x = atom->x;
  double* radius = atom->radius;
  double* rmass = atom->rmass;
  double** st = fix_state_->array_atom;
  if (cc_ntypes_ != atom->ntypes) load_contact_constants();
  const double skin = lmp_->neighbor->skin;

  cia_.assign(ia_.begin(), ia_.end());
  cib_.assign(ib_.begin(), ib_.end());
  cta_.assign(ta_.begin(), ta_.end());
  ctb_.assign(tb_.begin(), tb_.end());
  csa_.assign(sa_.begin(), sa_.end());
  csb_.assign(sb_.begin(), sb_.end());
  std::vector<double> hist;  // AoS while collecting
  hist.reserve(3 * static_cast<size_t>(nb_));
  for (int b = 0; b < nb_; ++b) {
    const double* slot = sa_[b] >= 0 ? st[ia_[b]] + kHead + kSlot * sa_[b] : st[ib_[b]] + kHead + kSlot * sb_[b];
    hist.insert(hist.end(), slot + 11, slot + 14);
  }
  std::vector<int> pair_of(static_cast<size_t>(nlocal) * maxb_, -1);
  for (int i = 0; i < nlocal; ++i) {
    double* si = st[i] + kHead;
    const int ti = tag[i];
    for (int s = 0; s < maxb_; ++s) {
      double* slot = si + kSlot * s;
      if (slot[0] == 0.0) break;
      const int tj = static_cast<int>(std::fabs(slot[0]));
      const int j = atom->map(tj);
      if (slot[0] > 0.0) {
        // Intact: in the bond list, unless both ends are frozen (skip_group); LIGGGHTS excludes
        // such pairs (neigh_modify exclude group frozen frozen), history and all.
        if (j >= 0 && skipped(i, j))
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
      const int q = j < nlocal ? slot_of(st[j] + kHead, maxb_, ti) : -1;
      const int id = static_cast<int>(cia_.size());
      const int a = i_is_a ? i : j, b = i_is_a ? j : i;
      cia_.push_back(a);
      cib_.push_back(b);
      cta_.push_back(tag[a]);
      ctb_.push_back(tag[b]);
      csa_.push_back(static_cast<signed char>(i_is_a ? s : q));
      csb_.push_back(static_cast<signed char>(i_is_a ? q : s));
      pair_of[static_cast<size_t>(i) * maxb_ + s] = id;
      if (q >= 0) pair_of[static_cast<size_t>(j) * maxb_ + q] = id;
      hist.insert(hist.end(), slot + 11, slot + 14);
    }
  }
  nc_ = static_cast<int>(cia_.size());
  ccap_ = std::max<long>(8, (nc_ + 7) / 8 * 8);
  ch_.assign(3 * ccap_, 0.0);
  cout_.assign(9 * ccap_, 0.0);
  // A bond whose pair LIGGGHTS' lists exclude (neigh_modify exclude: frozen ice when the bonds are
  // not skipped there) has no contact: its lane is switched off, and the bond batch then leaves all
  // contacts to the contact batch.
  con_.assign(ccap_, 1);
  cfused_ok_ = true;
  for (int p = 0; p < nb_; ++p)
    if (neighbor_excludes(lmp_, cia_[p], cib_[p])) {
      con_[p] = 0;
      cfused_ok_ = false;
    }
  for (int p = 0; p < nc_; ++p) {
    double h[3] = {hist[3 * static_cast<size_t>(p)], hist[3 * static_cast<size_t>(p) + 1],
                   hist[3 * static_cast<size_t>(p) + 2]};
    if (!con_[p]) h[0] = h[1] = h[2] = 0.0;
    if (reneighboured) {
      // LIGGGHTS' neighbour list keeps a pair (and its history) only within r_a + r_b + skin.
      const int a = cia_[p], b = cib_[p];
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
    cidx_[p] = type[cia_[p]] * nt1 + type[cib_[p]];
    cuniform_ = cuniform_ && cidx_[p] == cidx_[0] && radius[cia_[p]] == radius[cia_[0]] &&
                radius[cib_[p]] == radius[cib_[0]] && rmass[cia_[p]] == rmass[cia_[0]] &&
                rmass[cib_[p]] == rmass[cib_[0]];
  }
  if (nc_ > 0) {
    cuni_.ra = radius[cia_[0]];
    cuni_.rb = radius[cib_[0]];
    cuni_.ma = rmass[cia_[0]];
    cuni_.mb = rmass[cib_[0]];
    cuni_.c = ccst_[cidx_[0]];
  }

  // Per owned atom, its pairs that are not in the bond list, in slot order.
  cstart_.assign(nlocal + 1, 0);
  cent_.clear();
  centslot_.clear();
  for (int i = 0; i < nlocal; ++i) {
    cstart_[i] = static_cast<int>(cent_.size());
    const double* si = st[i] + kHead;
    for (int s = 0; s < maxb_; ++s) {
      const double partner = si[kSlot * s];
      if (partner == 0.0) break;
      const int id = pair_of[static_cast<size_t>(i) * maxb_ + s];
      if (id < 0) continue;
      cent_.push_back(2 * id + (tag[i] > static_cast<int>(std::fabs(partner)) ? 1 : 0));
      centslot_.push_back(static_cast<signed char>(s));
    }
  }
  cstart_[nlocal] = static_cast<int>(cent_.size());
}

ContactBatchIn ParallelBonds::contact_input(bool increment, double dt) const {
  LAMMPS_NS::Atom* atom = lmp_->atom;
  ContactBatchIn in;
  in.n = nc_;
  in.ia = cia_.data();
  in.ib = cib_.data();
  in.x = atom->x[0];
  in.v = atom->v[0];
  in.w = atom->omega[0];
  in.radius = atom->radius;
  in.mass = atom->rmass;
  in.hist = const_cast<double*>(ch_.data());
  in.out = const_cast<double*>(cout_.data());
  in.stride = ccap_;
  in.cidx = cuniform_ ? nullptr : cidx_.data();
  in.on = cfused_ok_ ? nullptr : con_.data();
  in.cst = ccst_.data();
  in.uniform = cuni_;
  in.dt = dt;
  in.update = increment;
  return in;
}

void ParallelBonds::contact_loads(const ContactBatchIn& all, int from) {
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

void ParallelBonds::write_contact_row(int i) {
  if (!contacts_ || i >= static_cast<int>(cstart_.size()) - 1) return;
  double* row = fix_state_->array_atom[i];
  for (int k = cstart_[i]; k < cstart_[i + 1]; ++k) {
    const int p = cent_[k] >> 1;
    double* slot = row + kHead + kSlot * centslot_[k];
    for (int d = 0; d < 3; ++d) slot[11 + d] = ch_[d * ccap_ + p];
  }
}

void ParallelBonds::write_contact_rows_by_tag() {
  if (!contacts_) return;
  LAMMPS_NS::Atom* atom = lmp_->atom;
  const int nlocal = atom->nlocal;
  double** st = fix_state_->array_atom;
  for (int p = 0; p < nc_; ++p) {
    for (int end = 0; end < 2; ++end) {
      const int t = end ? ctb_[p] : cta_[p], partner = end ? cta_[p] : ctb_[p];
      const int i = atom->map(t);
      if (i < 0 || i >= nlocal) continue;
      double* row = st[i] + kHead;
      int s = end ? csb_[p] : csa_[p];
      if (s < 0 || static_cast<int>(std::fabs(row[kSlot * s])) != partner) s = slot_of(row, maxb_, partner);
      if (s < 0) continue;
      double* slot = row + kSlot * s;
      for (int d = 0; d < 3; ++d) slot[11 + d] = ch_[d * ccap_ + p];
    }
  }
}

}  // namespace rubble
