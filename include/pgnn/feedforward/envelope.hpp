#pragma once
// The training envelope: the ranges of q, qd and qdd seen in training. Outside it the network
// extrapolates, so the real-time path flags it (and can fade the network out).
#include <algorithm>
#include <limits>
#include <vector>

#include "../types.hpp"

namespace pgnn {

template <class S>
struct Envelope {
  S lo[3] = {std::numeric_limits<S>::lowest(), std::numeric_limits<S>::lowest(), std::numeric_limits<S>::lowest()};
  S hi[3] = {std::numeric_limits<S>::max(), std::numeric_limits<S>::max(), std::numeric_limits<S>::max()};

  static Envelope of(const Motion<S>& m, const std::vector<Index>& idx) {
    Envelope e;
    for (int i = 0; i < 3; ++i) {
      e.lo[i] = std::numeric_limits<S>::max();
      e.hi[i] = std::numeric_limits<S>::lowest();
    }
    for (Index k : idx) {
      const S v[3] = {m.q(k), m.qd(k), m.qdd(k)};
      for (int i = 0; i < 3; ++i) {
        e.lo[i] = std::min(e.lo[i], v[i]);
        e.hi[i] = std::max(e.hi[i], v[i]);
      }
    }
    return e;
  }
  // Inside the ranges widened by `margin` times their width on each side.
  bool contains(S q, S qd, S qdd, S margin = S(0)) const noexcept {
    const S v[3] = {q, qd, qdd};
    for (int i = 0; i < 3; ++i) {
      const S w = (hi[i] - lo[i]) * margin;
      if (!(v[i] >= lo[i] - w && v[i] <= hi[i] + w)) return false;
    }
    return true;
  }
};

}  // namespace pgnn
