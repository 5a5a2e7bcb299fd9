#include "bond_outputs.h"

#include <mpi.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <string>
#include <vector>

#include "atom.h"
#include "bond_row.h"
#include "comm.h"
#include "error.h"
#include "fix_property_atom.h"
#include "lammps.h"
#include "update.h"

using LAMMPS_NS::bigint;

namespace rubble {

double simulated_time(LAMMPS_NS::LAMMPS* lmp) {
  return static_cast<double>(lmp->update->ntimestep) * lmp->update->dt;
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

BondOutputs::~BondOutputs() {
  if (stats_fp_) std::fclose(stats_fp_);
  if (breaks_fp_) std::fclose(breaks_fp_);
}

void BondOutputs::open(const BondOptions& opts) {
  maxb_ = opts.maxb;
  params_ = opts.params;
  if (lmp_->comm->me != 0) return;
  const char* mode = opts.append ? "a" : "w";
  if (!opts.stats_path.empty()) {
    stats_fp_ = std::fopen(opts.stats_path.c_str(), mode);
    if (!stats_fp_) lmp_->error->one(FLERR, ("rubble_bonds: cannot open " + opts.stats_path).c_str());
    if (!opts.append)
      std::fprintf(stats_fp_,
                   "step time intact broken broken_sigma broken_tau energy max_ratio max_stretch\n");
  }
  if (!opts.breaks_path.empty()) {
    breaks_fp_ = std::fopen(opts.breaks_path.c_str(), mode);
    if (!breaks_fp_) lmp_->error->one(FLERR, ("rubble_bonds: cannot open " + opts.breaks_path).c_str());
    if (!opts.append) std::fprintf(breaks_fp_, "step time tag_a tag_b x y z criterion sigma tau\n");
  }
}

BondStats BondOutputs::stats(bool formed) const {
  LAMMPS_NS::Atom* atom = lmp_->atom;
  double local[7] = {0, 0, 0, 0, 0, 0, 0};  // intact broken bsig btau energy ratio stretch
  if (fix_state_ && formed) {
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

void BondOutputs::flush(bigint step, bool formed) {
  const BondStats s = stats(formed);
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
      std::fprintf(breaks_fp_, "%.0f %.10g %.0f %.0f %.10g %.10g %.10g %s %.10g %.10g\n", e[0], e[1], e[2],
                   e[3], e[4], e[5], e[6], names[static_cast<int>(e[7]) & 3], e[8], e[9]);
    }
    std::fflush(breaks_fp_);
  }
}

void BondOutputs::dump_bonds(const char* path, bool formed) const {
  LAMMPS_NS::Atom* atom = lmp_->atom;
  constexpr int kW = 12;
  std::vector<double> mine;
  if (fix_state_ && formed) {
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
      const std::to_chars_result res =
          c < 4 ? std::to_chars(buf, buf + sizeof buf, r[c], std::chars_format::fixed, 0)
                : std::to_chars(buf, buf + sizeof buf, r[c], std::chars_format::general, 10);
      text.append(buf, res.ptr);
      text.push_back(c + 1 < kW ? ' ' : '\n');
    }
  }
  std::fwrite(text.data(), 1, text.size(), fp);
  std::fclose(fp);
}

}  // namespace rubble
