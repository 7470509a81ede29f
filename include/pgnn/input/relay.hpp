#pragma once
// The relay of the physics-guided input (Kon et al.): +1 for positive velocity, -1 for negative,
// holds its last value at zero velocity, and starts at 0.
#include "../types.hpp"

namespace pgnn {

template <class S>
class Relay {
public:
  S operator()(S v) noexcept {
    if (v > S(0)) state_ = S(1);
    else if (v < S(0)) state_ = S(-1);
    return state_;  // zero (or NaN) velocity: hold
  }
  void reset() noexcept { state_ = S(0); }
  S value() const noexcept { return state_; }

private:
  S state_ = S(0);
};

// The relay over a whole time-ordered record. Compute it before any shuffling.
template <class S>
VectorX<S> relay_of(const VectorX<S>& qd) {
  VectorX<S> r(qd.size());
  Relay<S> relay;
  for (Index k = 0; k < qd.size(); ++k) r(k) = relay(qd(k));
  return r;
}

}  // namespace pgnn
