// One type for the bond list and the contact list of `contacts native`: pairs (a, b) of atoms this
// rank holds (a the lower tag) with their tags and their slots in a's and b's rows, once per rank,
// and, per owned atom, its pairs in its slot order (so an atom's loads are summed in an order that
// does not depend on where atoms are stored).
#pragma once

#include <cstddef>
#include <vector>

#include "bond_row.h"

namespace rubble {

struct PairList {
  std::vector<int> ia, ib;            // local indices of a (lower tag) and b
  std::vector<int> ta, tb;            // their tags
  std::vector<signed char> sa, sb;    // slot of the pair in a's / b's row (-1: not owned here)
  // Per owned atom i, its pairs in slot order: ent[start[i] .. start[i + 1]), each 2 * pair +
  // (atom is b), and entslot the slot. The bond list marks a bond that broke since the rebuild by
  // turning its entry to ~entry (negative; it keeps its pair).
  std::vector<int> start, ent;
  std::vector<signed char> entslot;

  int size() const { return static_cast<int>(ia.size()); }

  // Empties the list for a rebuild over nlocal owned atoms of maxb slots.
  void begin(int nlocal, int maxb) {
    ia.clear();
    ib.clear();
    ta.clear();
    tb.clear();
    sa.clear();
    sb.clear();
    slot_pair_.assign(static_cast<size_t>(nlocal) * maxb, -1);
    maxb_ = maxb;
  }

  // A rebuild whose first pairs are those of `first` (indexed per atom by `first`, not by this list).
  void begin_with(const PairList& first, int nlocal, int maxb) {
    ia.assign(first.ia.begin(), first.ia.end());
    ib.assign(first.ib.begin(), first.ib.end());
    ta.assign(first.ta.begin(), first.ta.end());
    tb.assign(first.tb.begin(), first.tb.end());
    sa.assign(first.sa.begin(), first.sa.end());
    sb.assign(first.sb.begin(), first.sb.end());
    slot_pair_.assign(static_cast<size_t>(nlocal) * maxb, -1);
    maxb_ = maxb;
  }

  // Adds the pair of owned atom i's slot s with atom j (q: j's slot of the pair when j is owned
  // here, else -1); i_is_a: i has the lower tag. Returns the pair's index.
  int add(int i, int s, int j, int q, bool i_is_a, const int* tag) {
    const int id = size();
    const int a = i_is_a ? i : j, b = i_is_a ? j : i;
    ia.push_back(a);
    ib.push_back(b);
    ta.push_back(tag[a]);
    tb.push_back(tag[b]);
    sa.push_back(static_cast<signed char>(i_is_a ? s : q));
    sb.push_back(static_cast<signed char>(i_is_a ? q : s));
    slot_pair_[static_cast<size_t>(i) * maxb_ + s] = id;
    if (q >= 0) slot_pair_[static_cast<size_t>(j) * maxb_ + q] = id;
    return id;
  }

  // Per owned atom, the pairs added since begin(), in slot order (of its intact slots only, with
  // intact_only). intact (may be nullptr): per owned atom, the number of its intact slots (in the
  // list or not).
  void index_atoms(int nlocal, const int* tag, double* const* rows, bool intact_only, double* intact) {
    start.assign(nlocal + 1, 0);
    ent.clear();
    entslot.clear();
    for (int i = 0; i < nlocal; ++i) {
      start[i] = static_cast<int>(ent.size());
      const double* si = rows[i] + kHead;
      int n = 0;
      for (int s = 0; s < maxb_; ++s) {
        const double partner = si[kSlot * s];
        if (partner == 0.0) break;
        if (partner < 0.0 && intact_only) continue;
        if (partner > 0.0) ++n;
        const int id = slot_pair_[static_cast<size_t>(i) * maxb_ + s];
        if (id < 0) continue;
        ent.push_back(2 * id + (tag[i] > static_cast<int>(std::fabs(partner)) ? 1 : 0));
        entslot.push_back(static_cast<signed char>(s));
      }
      if (intact) intact[i] = n;
    }
    start[nlocal] = static_cast<int>(ent.size());
  }

  // For every pair p (with live[p] != 0 when live is given) and each of its ends owned now: the
  // end's slot, found by tag (after a migration or sort the list's local indices are stale), in
  // `write(p, slot)`. map: tag -> local index (atom->map). any_sign: as find_slot().
  template <class Map, class Write>
  void for_each_row_by_tag(int nlocal, Map map, double* const* rows, const unsigned char* live, bool any_sign,
                           Write write) const {
    const int n = size();
    for (int p = 0; p < n; ++p) {
      if (live && !live[p]) continue;
      for (int end = 0; end < 2; ++end) {
        const int t = end ? tb[p] : ta[p], partner = end ? ta[p] : tb[p];
        const int i = map(t);
        if (i < 0 || i >= nlocal) continue;
        double* row = rows[i] + kHead;
        int s = end ? sb[p] : sa[p];
        if (s < 0 || (any_sign ? static_cast<int>(std::fabs(row[kSlot * s]))
                               : static_cast<int>(row[kSlot * s])) != partner)
          s = find_slot(row, maxb_, partner, any_sign);
        if (s < 0) continue;
        write(p, row + kSlot * s);
      }
    }
  }

 private:
  std::vector<int> slot_pair_;  // while building: per owned (atom, slot), its pair here or -1
  int maxb_ = 0;
};

}  // namespace rubble
