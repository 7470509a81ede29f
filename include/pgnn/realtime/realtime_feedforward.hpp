#pragma once
// Real-time PGNN feedforward: one sample at a time, for a controller running at 500 Hz or faster.
// After construction, step() and step_position() never allocate, throw, lock or do I/O.
//
//  - step(q_d, qd_d, qdd_d): the primary input, straight from the setpoint generator.
//  - step_position(q_d(k+1)): theta_d only; derivatives by streaming central differences. Fed the
//    next reference sample (one-sample preview) it has no delay; fed the current one, the output
//    refers to the previous sample (a delay of one sample time).
//  - Outside the training envelope (widened by `envelope_margin`) status().outside_envelope is
//    set; with fade_outside_envelope the network's share ramps linearly to 0 over fade_time
//    (and back when the reference returns), leaving the physical model only.
//  - A non-finite reference, a derivative beyond the limits, or a non-finite result is a fault:
//    the output is the last valid output, status().fault is set and the state is not advanced.
//  - Optional saturation of the output to [u_min, u_max].
//  - publish(ff) from one non-real-time thread swaps in new parameters (same architecture) through
//    a triple buffer; the real-time thread picks them up at its next step, without locks.
// Net is MlpEvaluator<S> (run-time sized) or FixedMlp<S, 4, ...> (compile-time sized).
#include <array>
#include <cmath>
#include <limits>

#include "../feedforward/pgnn_feedforward.hpp"
#include "../input/derivatives.hpp"
#include "../input/physics_guided_input.hpp"
#include "../nn/fixed_mlp.hpp"
#include "../nn/mlp_evaluator.hpp"
#include "triple_buffer.hpp"

namespace pgnn {

template <class S>
struct RealtimeOptions {
  bool fade_outside_envelope = false;
  S envelope_margin = S(0.05);  // fraction of each range's width
  S fade_time = S(0.2);         // [s] network share ramps 1 -> 0 (and back) over this time
  bool saturate = false;
  S u_min = S(-5), u_max = S(5);
  // Faults beyond these |qd| and |qdd|; <= 0: 100 times the envelope's largest magnitude.
  S max_velocity = S(0), max_acceleration = S(0);
};

template <class S>
struct RealtimeStatus {
  bool outside_envelope = false;
  bool fault = false;           // this sample was rejected; the output is the last valid one
  unsigned long faults = 0;     // rejected samples since reset()
  S nn_weight = S(1);           // share of the network in the output
  S f = S(0), f_M = S(0), f_C = S(0);
  bool saturated = false;
};

template <class Base, class Net = MlpEvaluator<typename Base::Scalar>>
class RealtimeFeedforward {
public:
  using S = typename Base::Scalar;

  explicit RealtimeFeedforward(const PgnnFeedforward<Base>& ff, const RealtimeOptions<S>& opt = {})
      : model_(ff.model), state_(ff.model.make_state()), opt_(opt), Ts_(ff.sample_time > S(0) ? ff.sample_time : S(1)),
        diff_(Ts_), buf_(make_params(ff)), has_net_(ff.has_network()) {
    const Envelope<S>& e = ff.envelope;
    auto big = [](S a, S b) { return S(100) * std::max(std::abs(a), std::abs(b)); };
    vmax_ = opt.max_velocity > S(0) ? opt.max_velocity : big(e.lo[1], e.hi[1]);
    amax_ = opt.max_acceleration > S(0) ? opt.max_acceleration : big(e.lo[2], e.hi[2]);
    if (!(vmax_ > S(0)) || !std::isfinite(double(vmax_))) vmax_ = std::numeric_limits<S>::max();
    if (!(amax_ > S(0)) || !std::isfinite(double(amax_))) amax_ = std::numeric_limits<S>::max();
  }

  // One sample from the setpoint generator.
  S step(S q, S qd, S qdd) noexcept {
    Params& P = buf_.read();
    st_.fault = false;
    if (!std::isfinite(q) || !std::isfinite(qd) || !std::isfinite(qdd) || std::abs(qd) > vmax_ || std::abs(qdd) > amax_)
      return reject();
    // Evaluate on copies of the state: a faulty result must not advance it.
    auto input = input_;
    S t[kPhysicsGuidedInputs], x[kPhysicsGuidedInputs];
    input(q, qd, qdd, t);
    for (std::size_t j = 0; j < state_.effects.size(); ++j) scratch_.effects[j] = state_.effects[j];
    const S fM = model_.eval(q, qd, qdd, P.zeta.data(), scratch_);
    S fC = S(0);
    if (has_net_) {
      for (int i = 0; i < kPhysicsGuidedInputs; ++i) x[i] = (t[i] - P.mean[i]) * P.inv_scale[i];
      fC = P.net(x);
    }
    const bool outside = !P.envelope.contains(q, qd, qdd, opt_.envelope_margin);
    S w = st_.nn_weight;
    if (opt_.fade_outside_envelope) {
      const S dw = opt_.fade_time > S(0) ? Ts_ / opt_.fade_time : S(1);
      w = outside ? std::max(S(0), w - dw) : std::min(S(1), w + dw);
    }
    S f = fM + w * fC;
    if (!std::isfinite(f)) return reject();
    st_.saturated = false;
    if (opt_.saturate) {
      if (f > opt_.u_max) f = opt_.u_max, st_.saturated = true;
      if (f < opt_.u_min) f = opt_.u_min, st_.saturated = true;
    }
    input_ = input;
    for (std::size_t j = 0; j < state_.effects.size(); ++j) state_.effects[j] = scratch_.effects[j];
    st_.outside_envelope = outside;
    st_.nn_weight = w;
    st_.f_M = fM;
    st_.f_C = fC;
    st_.f = f;
    return f;
  }

  // theta_d only: feed q_d(k+1) (preview) to get f(k). The first call has no derivative yet and
  // returns the physical model at rest.
  S step_position(S q_next) noexcept {
    if (!std::isfinite(q_next)) {
      st_.fault = true;
      return reject();
    }
    const auto s = diff_.push(q_next);
    return step(s.q, s.qd, s.qdd);
  }

  void reset() noexcept {
    input_.reset();
    diff_.reset();
    model_.reset(state_);
    st_ = RealtimeStatus<S>{};
  }

  const RealtimeStatus<S>& status() const noexcept { return st_; }
  S sample_time() const noexcept { return Ts_; }

  // Non-real-time thread (one writer): new parameters of the same architecture. Allocation-free
  // on the real-time side; returns false, changing nothing, if the shapes differ.
  bool publish(const PgnnFeedforward<Base>& ff) {
    Params& b = buf_.back();
    if (ff.zeta.size() != b.zeta.size() || ff.has_network() != has_net_) return false;
    if (has_net_ && !b.net.set_params(ff.net.params())) return false;
    b.zeta = ff.zeta;
    set_standardization(b, ff.standardizer);
    b.envelope = ff.envelope;
    buf_.publish();
    return true;
  }

private:
  struct Params {
    VectorX<S> zeta;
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
    set_standardization(p, ff.standardizer);
    p.envelope = ff.envelope;
    if (ff.has_network()) p.net = Net(ff.net);
    return p;
  }
  S reject() noexcept {
    st_.fault = true;
    ++st_.faults;
    return st_.f;
  }

  AugmentedModel<Base> model_;
  typename AugmentedModel<Base>::State state_, scratch_{state_};
  RealtimeOptions<S> opt_;
  S Ts_;
  StreamingDifferences<S> diff_;
  PhysicsGuidedInput<S> input_;
  TripleBuffer<Params> buf_;
  bool has_net_;
  S vmax_ = S(0), amax_ = S(0);
  RealtimeStatus<S> st_;
};

// The common compile-time-sized form: the paper's 2 x 30 network.
template <class Base>
using RealtimeFeedforward2x30 = RealtimeFeedforward<Base, FixedMlp<typename Base::Scalar, 4, 30, 30>>;

}  // namespace pgnn
