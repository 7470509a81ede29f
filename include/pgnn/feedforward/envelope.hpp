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
      // No widening without a margin: the unbounded default range times 0 would be NaN.
      const S w = margin > S(0) ? (hi[i] - lo[i]) * margin : S(0);
      if (!(v[i] >= lo[i] - w && v[i] <= hi[i] + w)) return false;
    }
    return true;
  }
};

// Fading the network outside the envelope, as the real-time evaluator's fade_outside_envelope.
// Margin 0: on a held-out record with another position range (docs/training.md) a margin of 0.05
// left the network in where it was already extrapolating, and the PGNN was worse than its
// physical model; fading at the envelope's edge kept it no worse.
template <class S>
struct FadeOptions {
  S envelope_margin = S(0);  // fraction of each range's width
  S fade_time = S(0.2);      // [s] the network's share ramps 1 -> 0 (and back) over this time
};

// The network's share per sample of a time-ordered record (sample time Ts): it ramps by
// Ts / fade_time towards 0 outside the envelope widened by the margin and back towards 1 inside.
// At the first sample of every record it is 1 inside and 0 outside: a record that starts beyond
// the envelope does not get the full network for the first fade_time. f = f_M + w f_C.
template <class S, class T>
VectorX<double> network_share(const Envelope<S>& env, const Motion<T>& m, double Ts, const FadeOptions<S>& o) {
  VectorX<double> w(m.size());
  const double dw = o.fade_time > S(0) ? Ts / static_cast<double>(o.fade_time) : 1.0;
  double x = 1.0;
  for (Index k = 0; k < m.size(); ++k) {
    const bool outside = !env.contains(S(m.q(k)), S(m.qd(k)), S(m.qdd(k)), o.envelope_margin);
    if (m.starts_record(k)) x = outside ? 0.0 : 1.0;
    else x = outside ? std::max(0.0, x - dw) : std::min(1.0, x + dw);
    w(k) = x;
  }
  return w;
}

}  // namespace pgnn
