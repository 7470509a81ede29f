#pragma once
// Real-time PGNN feedforward: one sample at a time, for a controller running at 500 Hz or faster.
// After construction, step() and step_position() never allocate, throw, lock or do I/O.
//
//  - step(q_d, qd_d, qdd_d): the primary input, straight from the setpoint generator.
//  - step_position(q_d): theta_d only; derivatives by streaming central differences, so f refers to
//    the sample before the one fed. Feed q_d(k+1) (one-sample preview) to get f(k) without delay;
//    fed the current sample the output is one sample time late. The first call after construction
//    or reset() has no predecessor: it evaluates nothing stateful and returns the physical model
//    at rest, f_M(q_d, 0, 0) (no network), moving neither the relay nor the effect states. Each
//    later call evaluates exactly one sample, so a record fed once per sample, its last sample fed
//    twice (held after the end), reproduces the batch feedforward sample for sample.
//  - Outside the training envelope (widened by `envelope_margin`) status().outside_envelope is
//    set; with fade_outside_envelope (the default, as `pgnn eval` and network_share in
//    feedforward/envelope.hpp) the network's share ramps linearly to 0 over fade_time (and back
//    when the reference returns), leaving the physical model only: as the share w falls, the
//    physical part blends from f_M(zeta) to the physical fit f_M(zeta_physical) (a second
//    evaluation of the model, only while w < 1), as PgnnFeedforward::evaluate_faded. The first sample with the
//    network after construction or reset() starts at share 0 when it lies outside: a move that
//    starts beyond the envelope does not get the extrapolating network for the first fade_time.
//  - A non-finite reference, a derivative beyond the limits, or a non-finite result is a fault:
//    the output is the last valid output, status().fault is set and no state advances (neither
//    the relay, the effects nor the differentiator of step_position). A reference that jumps
//    therefore stays a fault until it comes back, or until reset().
//  - Optional saturation of the output to [u_min, u_max].
//  - publish(ff) from one non-real-time thread swaps in new parameters (same architecture: inputs
//    and every hidden width; same sample time) through a triple buffer; the real-time thread picks
//    them up at its next step, without locks.
//  - The constructor refuses a model whose sample_time is not a positive finite number of seconds.
// Net is MlpEvaluator<S> (run-time sized) or FixedMlp<S, 4, ...> (compile-time sized).
#include <array>
#include <cmath>
#include <cstdio>
#include <limits>
#include <string>

#include "../feedforward/pgnn_feedforward.hpp"
#include "../input/derivatives.hpp"
#include "../input/physics_guided_input.hpp"
#include "../nn/fixed_mlp.hpp"
#include "../nn/mlp_evaluator.hpp"
#include "triple_buffer.hpp"

namespace pgnn {

template <class S>
struct RealtimeOptions {
  // Defaults of FadeOptions (feedforward/envelope.hpp): on held-out records in another position
  // range the unfaded network made the PGNN worse than its physical model (docs/training.md).
  bool fade_outside_envelope = true;
  S envelope_margin = FadeOptions<S>{}.envelope_margin;  // fraction of each range's width
  S fade_time = FadeOptions<S>{}.fade_time;              // [s] network share ramps 1 -> 0 (and back)
  bool saturate = false;
  S u_min = S(-5), u_max = S(5);
  // Faults beyond these |qd| and |qdd|; <= 0: 100 times the envelope's largest magnitude.
  S max_velocity = S(0), max_acceleration = S(0);
};

template <class S>
struct RealtimeStatus {
  bool outside_envelope = false;
  bool fault = false;                  // this sample was rejected; the output is the last valid one
  unsigned long faults = 0;            // rejected samples since reset()
  S nn_weight = S(1);                  // share of the network in the output
  S f = S(0), f_M = S(0), f_C = S(0);  // f = f_M + nn_weight f_C; f_M blended towards the physical fit when faded
  bool saturated = false;
};

template <class Base, class Net = MlpEvaluator<typename Base::Scalar>>
class RealtimeFeedforward {
public:
  using S = typename Base::Scalar;

  explicit RealtimeFeedforward(const PgnnFeedforward<Base>& ff, const RealtimeOptions<S>& opt = {})
      : model_(ff.model), state_(ff.model.make_state()), opt_(opt), Ts_(checked_sample_time(ff.sample_time)), diff_(Ts_),
        buf_(make_params(ff)), has_net_(ff.has_network()) {
    const Envelope<S>& e = ff.envelope;
    auto big = [](S a, S b) { return S(100) * std::max(std::abs(a), std::abs(b)); };
    vmax_ = opt.max_velocity > S(0) ? opt.max_velocity : big(e.lo[1], e.hi[1]);
    amax_ = opt.max_acceleration > S(0) ? opt.max_acceleration : big(e.lo[2], e.hi[2]);
    if (!(vmax_ > S(0)) || !std::isfinite(double(vmax_))) vmax_ = std::numeric_limits<S>::max();
    if (!(amax_ > S(0)) || !std::isfinite(double(amax_))) amax_ = std::numeric_limits<S>::max();
  }

  // One sample from the setpoint generator.
  S step(S q, S qd, S qdd) noexcept {
    st_.fault = false;
    if (!std::isfinite(q) || !std::isfinite(qd) || !std::isfinite(qdd) || std::abs(qd) > vmax_ || std::abs(qdd) > amax_)
      return reject();
    // Evaluate on copies of the state: a faulty result must not advance it.
    auto input = input_;
    S t[kPhysicsGuidedInputs];
    input(q, qd, qdd, t);
    Output o;
    if (!evaluate(q, qd, qdd, t, true, o)) return reject();
    input_ = input;
    for (std::size_t j = 0; j < state_.effects.size(); ++j) state_.effects[j] = scratch_.effects[j];
    return accept(o);
  }

  // theta_d only (see the contract at the top of this file).
  S step_position(S q_next) noexcept {
    st_.fault = false;
    if (!std::isfinite(q_next)) return reject();
    StreamingDifferences<S> diff = diff_;  // advanced only if the sample is accepted
    const auto s = diff.push(q_next);
    if (!s.valid) {
      // No predecessor yet: the physical model at rest, evaluated on copies of the effect states.
      Output o;
      if (!evaluate(s.q, S(0), S(0), nullptr, false, o)) return reject();
      diff_ = diff;
      return accept(o);
    }
    const S f = step(s.q, s.qd, s.qdd);
    if (!st_.fault) diff_ = diff;
    return f;
  }

  void reset() noexcept {
    input_.reset();
    diff_.reset();
    model_.reset(state_);
    st_ = RealtimeStatus<S>{};
    network_started_ = false;
  }

  const RealtimeStatus<S>& status() const noexcept { return st_; }
  S sample_time() const noexcept { return Ts_; }

  // Non-real-time thread (one writer): new parameters of the same architecture. Allocation-free
  // on the real-time side; returns false, changing nothing, if the shapes differ.
  bool publish(const PgnnFeedforward<Base>& ff) {
    Params& b = buf_.back();
    if (ff.zeta.size() != b.zeta.size() || ff.has_network() != has_net_) return false;
    if (!(std::abs(ff.sample_time - Ts_) <= S(1e-3) * Ts_)) return false;  // the differentiator runs at Ts_
    if (has_net_ && !b.net.set_params(ff.net)) return false;
    b.zeta = ff.zeta;
    b.zeta_physical = ff.physical_zeta();
    b.blend = has_net_ && b.zeta_physical != b.zeta;
    set_standardization(b, ff.standardizer);
    b.envelope = ff.envelope;
    buf_.publish();
    return true;
  }

private:
  struct Params {
    VectorX<S> zeta;
    VectorX<S> zeta_physical;  // the model where the network is faded out
    bool blend = false;        // zeta_physical differs from zeta
    // Standardisation as fixed-size arrays with the reciprocal scale: no division per sample.
    std::array<S, kPhysicsGuidedInputs> mean{}, inv_scale{};
    Envelope<S> envelope;
    Net net;
  };
  static void set_standardization(Params& p, const Standardizer<S>& st) {
    for (int i = 0; i < kPhysicsGuidedInputs; ++i) {
      const bool have = st.mean.size() == kPhysicsGuidedInputs && st.scale.size() == kPhysicsGuidedInputs;
      p.mean[std::size_t(i)] = have ? st.mean(i) : S(0);
      p.inv_scale[std::size_t(i)] = have ? S(1) / st.scale(i) : S(1);
    }
  }
  static Params make_params(const PgnnFeedforward<Base>& ff) {
    Params p;
    p.zeta = ff.zeta;
    p.zeta_physical = ff.physical_zeta();
    p.blend = ff.has_network() && p.zeta_physical != p.zeta;
    set_standardization(p, ff.standardizer);
    p.envelope = ff.envelope;
    if (ff.has_network()) p.net = Net(ff.net);
    return p;
  }
  static S checked_sample_time(S Ts) {
    if (!(Ts > S(0)) || !std::isfinite(double(Ts))) {
      char buf[32];
      std::snprintf(buf, sizeof buf, "%g", double(Ts));
      PGNN_THROW(std::string("RealtimeFeedforward: the model's sample_time must be a positive finite number of seconds, got ") +
                 buf + " (set PgnnFeedforward::sample_time to the sample time of the controller)");
    }
    return Ts;
  }

  struct Output {
    S f, fM, fC, w;
    bool outside, saturated, with_network;
  };
  // The feedforward at (q, qd, qdd) with the network inputs t (ignored without the network) on
  // scratch_ (the effect states copied); false for a non-finite result. Changes no state.
  bool evaluate(S q, S qd, S qdd, const S* t, bool with_network, Output& o) noexcept {
    Params& P = buf_.read();
    for (std::size_t j = 0; j < state_.effects.size(); ++j) scratch_.effects[j] = state_.effects[j];
    o.fM = model_.eval(q, qd, qdd, P.zeta.data(), scratch_);
    o.fC = S(0);
    if (has_net_ && with_network) {
      S x[kPhysicsGuidedInputs];
      for (int i = 0; i < kPhysicsGuidedInputs; ++i) x[i] = (t[i] - P.mean[std::size_t(i)]) * P.inv_scale[std::size_t(i)];
      o.fC = P.net(x);
    }
    o.outside = !P.envelope.contains(q, qd, qdd, opt_.envelope_margin);
    o.w = st_.nn_weight;
    o.with_network = with_network;
    if (opt_.fade_outside_envelope && with_network) {
      const S dw = opt_.fade_time > S(0) ? Ts_ / opt_.fade_time : S(1);
      if (!network_started_) o.w = o.outside ? S(0) : S(1);
      else o.w = o.outside ? std::max(S(0), o.w - dw) : std::min(S(1), o.w + dw);
    }
    if (P.blend && o.w < S(1)) {
      // Faded: the physical part moves to the physical fit. Effect states do not depend on zeta,
      // so the second evaluation runs on its own copy and is discarded.
      for (std::size_t j = 0; j < state_.effects.size(); ++j) scratch_physical_.effects[j] = state_.effects[j];
      const S f0 = model_.eval(q, qd, qdd, P.zeta_physical.data(), scratch_physical_);
      o.fM = f0 + o.w * (o.fM - f0);
    }
    o.f = o.fM + o.w * o.fC;
    if (!std::isfinite(o.f)) return false;
    o.saturated = false;
    if (opt_.saturate) {
      if (o.f > opt_.u_max) o.f = opt_.u_max, o.saturated = true;
      if (o.f < opt_.u_min) o.f = opt_.u_min, o.saturated = true;
    }
    return true;
  }
  S accept(const Output& o) noexcept {
    network_started_ = network_started_ || o.with_network;
    st_.outside_envelope = o.outside;
    st_.nn_weight = o.w;
    st_.f_M = o.fM;
    st_.f_C = o.fC;
    st_.f = o.f;
    st_.saturated = o.saturated;
    return o.f;
  }
  S reject() noexcept {
    st_.fault = true;
    ++st_.faults;
    return st_.f;
  }

  AugmentedModel<Base> model_;
  typename AugmentedModel<Base>::State state_, scratch_{state_}, scratch_physical_{state_};
  RealtimeOptions<S> opt_;
  S Ts_;
  StreamingDifferences<S> diff_;
  PhysicsGuidedInput<S> input_;
  TripleBuffer<Params> buf_;
  bool has_net_;
  S vmax_ = S(0), amax_ = S(0);
  RealtimeStatus<S> st_;
  bool network_started_ = false;  // a sample with the network was accepted since reset()
};

// The common compile-time-sized form: the paper's 2 x 30 network.
template <class Base>
using RealtimeFeedforward2x30 = RealtimeFeedforward<Base, FixedMlp<typename Base::Scalar, 4, 30, 30>>;

}  // namespace pgnn
