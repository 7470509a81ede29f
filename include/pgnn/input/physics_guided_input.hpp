#pragma once
// The physics-guided network input T = [q, qd, qdd, relay(qd)] (Kon et al., IFAC 2023).
#include "../types.hpp"
#include "relay.hpp"

namespace pgnn {

inline constexpr int kPhysicsGuidedInputs = 4;

// T over a time-ordered record: 4 x N. The relay runs in time order, before any shuffling, and
// restarts at every record seam (m.starts).
template <class S>
MatrixX<S> physics_guided_input(const Motion<S>& m) {
  MatrixX<S> T(kPhysicsGuidedInputs, m.size());
  T.row(0) = m.q.transpose();
  T.row(1) = m.qd.transpose();
  T.row(2) = m.qdd.transpose();
  Relay<S> relay;
  for (Index k = 0; k < m.size(); ++k) {
    if (m.starts_record(k)) relay.reset();
    T(3, k) = relay(m.qd(k));
  }
  return T;
}

// Streaming T, one sample at a time, with the relay memory inside.
template <class S>
class PhysicsGuidedInput {
public:
  template <class Out>
  void operator()(S q, S qd, S qdd, Out& t) noexcept {
    t[0] = q;
    t[1] = qd;
    t[2] = qdd;
    t[3] = relay_(qd);
  }
  void reset() noexcept { relay_.reset(); }

private:
  Relay<S> relay_;
};

}  // namespace pgnn
