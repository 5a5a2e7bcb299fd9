// The per-atom bond row: what `fix property/atom rubbleBondState` holds for one atom, and the look-up
// of a partner's slot in it.
//
// Per-atom bond state lives in a `fix property/atom` vector, so it migrates with atoms between
// MPI ranks and is written to restart files. Layout of that vector for one atom:
//   [0]                 1 once bonds have been formed for this atom (in pre_exchange: 1 + the step
//                       at which the row was last written for a migration)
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
// seen from the atom with the lower tag. Slots never move once formed; the filled slots come
// first, so a scan stops at the first empty one.
#pragma once

#include <cmath>

namespace rubble {

constexpr int kHead = 1;   // values before the first slot
constexpr int kSlot = 14;  // values per slot

// Offsets within a slot.
constexpr int kSlotPartner = 0;
constexpr int kSlotState = 1;        // 8 values: Fn, Fs0..2, Mt, Mb0..2
constexpr int kSlotRatio = 9;
constexpr int kSlotPartnerSlot = 10;
constexpr int kSlotHistory = 11;     // 3 values

// The slot of `partner` in an atom's slots (its row past the head), -1 if none. any_sign: intact or
// broken (|tag|); else intact only (a broken slot holds -tag and so never matches).
inline int find_slot(const double* slots, int maxb, int partner, bool any_sign) {
  for (int r = 0; r < maxb; ++r) {
    const double t = slots[kSlot * r];
    if (t == 0.0) break;
    if ((any_sign ? static_cast<int>(std::fabs(t)) : static_cast<int>(t)) == partner) return r;
  }
  return -1;
}

// The slot of `partner`, intact or broken, -1 if none.
inline int slot_of(const double* slots, int maxb, int partner) {
  return find_slot(slots, maxb, partner, true);
}

}  // namespace rubble
