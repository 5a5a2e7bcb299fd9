#include "bond_formation.h"

#include <mpi.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <unordered_map>
#include <utility>
#include <vector>

#include "atom.h"
#include "bond_row.h"
#include "error.h"
#include "lammps.h"

namespace rubble {

void form_bonds(LAMMPS_NS::LAMMPS* lmp, double** st, const BondOptions& opts) {
  LAMMPS_NS::Atom* atom = lmp->atom;
  const int nlocal = atom->nlocal, nall = atom->nlocal + atom->nghost;
  const int maxb = opts.maxb, groupbit = opts.groupbit;
  const double cutoff = opts.cutoff;
  double** x = atom->x;
  double* radius = atom->radius;
  int* mask = atom->mask;
  int* tag = atom->tag;

  double rmax = 0.0;
  for (int i = 0; i < nall; ++i) rmax = std::max(rmax, radius[i]);
  const double bin = std::max(2.0 * rmax * cutoff, 1e-12);
  auto key = [&](long ix, long iy, long iz) {
    return (ix * 73856093L) ^ (iy * 19349663L) ^ (iz * 83492791L);
  };
  std::unordered_multimap<long, int> bins;
  bins.reserve(static_cast<size_t>(nall) * 2);
  std::vector<long> cell(3 * static_cast<size_t>(nall));
  for (int i = 0; i < nall; ++i) {
    if (!(mask[i] & groupbit)) continue;
    for (int k = 0; k < 3; ++k) cell[3 * i + k] = static_cast<long>(std::floor(x[i][k] / bin));
    bins.emplace(key(cell[3 * i], cell[3 * i + 1], cell[3 * i + 2]), i);
  }
  std::vector<std::pair<int, int>> found;  // (tag, index)
  int overflow_tag = 0;
  for (int i = 0; i < nlocal; ++i) {
    double* s = st[i];
    for (int k = 0; k < kHead + kSlot * maxb; ++k) s[k] = 0.0;
    s[0] = 1.0;
    if (!(mask[i] & groupbit)) continue;
    found.clear();
    for (long dx = -1; dx <= 1; ++dx)
      for (long dy = -1; dy <= 1; ++dy)
        for (long dz = -1; dz <= 1; ++dz) {
          auto range = bins.equal_range(key(cell[3 * i] + dx, cell[3 * i + 1] + dy, cell[3 * i + 2] + dz));
          for (auto it = range.first; it != range.second; ++it) {
            const int j = it->second;
            if (j == i || tag[j] == tag[i]) continue;
            const double dxv = x[j][0] - x[i][0], dyv = x[j][1] - x[i][1], dzv = x[j][2] - x[i][2];
            const double rc = cutoff * (radius[i] + radius[j]);
            if (dxv * dxv + dyv * dyv + dzv * dzv < rc * rc) found.emplace_back(tag[j], j);
          }
        }
    std::sort(found.begin(), found.end());
    found.erase(std::unique(found.begin(), found.end(),
                            [](auto& a, auto& b) { return a.first == b.first; }),
                found.end());
    if (static_cast<int>(found.size()) > maxb) {
      overflow_tag = tag[i];
      continue;
    }
    for (size_t n = 0; n < found.size(); ++n) {
      s[kHead + kSlot * n] = found[n].first;
      s[kHead + kSlot * n + kSlotPartnerSlot] = -1.0;  // partner's slot of this bond: found on first use
    }
  }
  int any_overflow = 0;
  MPI_Allreduce(&overflow_tag, &any_overflow, 1, MPI_INT, MPI_MAX, lmp->world);
  if (any_overflow) {
    char buf[200];
    std::snprintf(buf, sizeof buf,
                  "rubble_bonds: atom %d has more than max_bonds = %d neighbours within the cutoff",
                  any_overflow, maxb);
    lmp->error->all(FLERR, buf);
  }
}

}  // namespace rubble
