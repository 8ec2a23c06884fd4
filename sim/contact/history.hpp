// The per-contact history (STYLE.md 5), composed from what each sub-model declares it keeps,
// as LAMMPS's granular sub-models declare their history size.
//
// A sub-model that keeps state between steps declares a `History<V>` part: its members (the
// names the law uses), the number of doubles it takes (kSlots), how it reads and writes them
// as slots, what it becomes when the pair (i, j) is stored the other way round (flip: a vector
// from j's side to i's changes sign), and whether it holds anything (any: a contact whose
// history holds something was touching). The law (contact_law.hpp) lists the parts; everything
// that stores, moves or carries histories (the neighbour list, the wall arrays, the pair
// batch's slot arrays) works through ComposedHistory, so a new part needs no change there.
#pragma once

#include <cstddef>

#include "sim/contact/lanes.hpp"

namespace hopper {

template <class V, template <class> class... Parts>
struct ComposedHistory : Parts<V>... {
  using S = ScalarOf<V>;
  static constexpr int kSlots = (0 + ... + Parts<V>::kSlots);

  // The parts' slots one after the other, in the order of the list.
  void to_slots(S* slots) const {
    int offset = 0;
    ((Parts<V>::to_slots(slots + offset), offset += Parts<V>::kSlots), ...);
  }
  void from_slots(const S* slots) {
    int offset = 0;
    ((Parts<V>::from_slots(slots + offset), offset += Parts<V>::kSlots), ...);
  }
  // The same contact stored as (j, i).
  void flip() { (Parts<V>::flip(), ...); }
  bool any() const { return (false || ... || Parts<V>::any()); }
};

}  // namespace hopper
