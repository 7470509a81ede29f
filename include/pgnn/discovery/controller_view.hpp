#pragma once
// A PositionController as the loop of simulate_model_loop: the controller follows the reference
// record (position and velocity) with the feedforward that was active while logging, evaluated on
// the same reference. Past the end of the reference it holds the last sample; at each record seam
// (ref.starts) the controller restarts, as the logging loop did at the start of each record; it
// also restarts at k = 0, so one LoopController can run several simulations.
#include <memory>
#include <type_traits>

#include "../error.hpp"
#include "../sim/position_controller.hpp"
#include "../types.hpp"
#include "closed_loop.hpp"

namespace pgnn::discovery {

// The feedforward on the reference: a callable f(q, qd, qdd) per sample, or any model with
// evaluate(Motion) returning .f (e.g. a PgnnFeedforward).
template <class S, class F>
VectorX<S> feedforward_on_reference(const Motion<S>& ref, const F& ff) {
  if constexpr (std::is_invocable_v<const F&, S, S, S>) {
    VectorX<S> out(ref.size());
    for (Index k = 0; k < ref.size(); ++k) out(k) = static_cast<S>(ff(ref.q(k), ref.qd(k), ref.qdd(k)));
    return out;
  } else {
    return ff.evaluate(ref).f;
  }
}

// u_ff: the feedforward per reference sample (empty: none).
template <class S>
LoopController<S> position_controller_loop(const sim::PositionControllerSpec& spec, const Motion<S>& ref, S Ts,
                                           const VectorX<S>& u_ff = VectorX<S>()) {
  if (ref.size() == 0) PGNN_THROW("position_controller_loop: the reference record is empty");
  if (ref.qd.size() != ref.size()) PGNN_THROW("position_controller_loop: the reference needs q and qd of the same length");
  if (u_ff.size() != 0 && u_ff.size() != ref.size())
    PGNN_THROW("position_controller_loop: the feedforward has " + std::to_string(u_ff.size()) + " samples, the reference " +
               std::to_string(ref.size()));
  auto c = std::make_shared<sim::PositionController<S>>(spec, Ts);
  return [c, ref, u_ff](Index k, S q) {
    const Index kk = k < ref.size() ? k : ref.size() - 1;
    if (k < ref.size() && ref.starts_record(k)) c->reset();  // k = 0 too: each run starts afresh
    return c->step(ref.q(kk), ref.qd(kk), q, u_ff.size() ? u_ff(kk) : S(0));
  };
}

}  // namespace pgnn::discovery
