#pragma once
// The simulation view of the gap: a physical model simulated in the known feedback loop, to be
// compared with the measured position. Generic over the base model: f_M is affine in qdd for
// every pgnn model and effect, so the forward dynamics are qdd = (F - f_M(q, qd, 0)) / a(q, qd),
// a = f_M(q, qd, 1) - f_M(q, qd, 0). RK4 sub-steps under a zero-order-hold force; effect states
// (hysteresis) advance once per sample.
#include <cmath>
#include <algorithm>
#include <functional>
#include <limits>
#include <memory>

#include "../error.hpp"
#include "../models/augmented_model.hpp"
#include "../sim/closed_loop.hpp"

namespace pgnn::discovery {

// Controller: force applied over sample k given the measured position at sample k.
template <class S>
using LoopController = std::function<S(Index k, S q_meas)>;

template <class S>
struct LoopSimulation {
  VectorX<S> q, qd, force;
};

template <class Base>
LoopSimulation<typename Base::Scalar> simulate_model_loop(const AugmentedModel<Base>& model,
                                                          const VectorX<typename Base::Scalar>& zeta, Index samples,
                                                          typename Base::Scalar Ts, typename Base::Scalar q0,
                                                          typename Base::Scalar qd0,
                                                          const LoopController<typename Base::Scalar>& ctrl, int substeps = 10) {
  using S = typename Base::Scalar;
  if (zeta.size() != model.num_params()) PGNN_THROW("simulate_model_loop: wrong number of parameters");
  if (!(Ts > S(0)) || substeps < 1) PGNN_THROW("simulate_model_loop: Ts must be > 0 and substeps >= 1");
  auto st = model.make_state();
  auto acc = [&](S q, S qd, S F) {
    auto s0 = st, s1 = st;
    const S b = model.eval(q, qd, S(0), zeta.data(), s0);
    const S a = model.eval(q, qd, S(1), zeta.data(), s1) - b;
    return a > S(0) ? (F - b) / a : S(0);
  };
  LoopSimulation<S> out{VectorX<S>(samples), VectorX<S>(samples), VectorX<S>(samples)};
  S q = q0, qd = qd0;
  const S h = Ts / S(substeps);
  for (Index k = 0; k < samples; ++k) {
    out.q(k) = q;
    out.qd(k) = qd;
    {
      auto s = st;  // advance the effect states with this sample
      model.eval(q, qd, S(0), zeta.data(), s);
      st = s;
    }
    const S F = ctrl(k, q);
    out.force(k) = F;
    for (int i = 0; i < substeps; ++i) {
      const S k1x = qd, k1v = acc(q, qd, F);
      const S k2x = qd + h / 2 * k1v, k2v = acc(q + h / 2 * k1x, k2x, F);
      const S k3x = qd + h / 2 * k2v, k3v = acc(q + h / 2 * k2x, k3x, F);
      const S k4x = qd + h * k3v, k4v = acc(q + h * k3x, k4x, F);
      q += h / 6 * (k1x + 2 * k2x + 2 * k3x + k4x);
      qd += h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v);
      if (!std::isfinite(static_cast<double>(q)) || !std::isfinite(static_cast<double>(qd)))
        PGNN_THROW("simulate_model_loop: the simulated loop diverged at sample " + std::to_string(k));
    }
  }
  return out;
}

// EMPS position loop (Janot et al. 2019): u = kv (kp (q_ref - q) - qd_hat), force = gtau u, with
// qd_hat the backward difference of the measured position. `cascade = false` selects the parallel
// form u = kp (q_ref - q) - kv qd_hat.
struct EmpsController {
  double kp = 160.18, kv = 243.45, gtau = 35.15065188248547;
  bool cascade = true;
  double u_max = std::numeric_limits<double>::infinity();
};

template <class S>
LoopController<S> emps_controller(const VectorX<S>& q_ref, S Ts, const EmpsController& c = {}) {
  struct St {
    S prev = S(0);
    bool started = false;
  };
  auto st = std::make_shared<St>();
  return [=](Index k, S q) {
    if (!st->started) {
      st->prev = q;
      st->started = true;
    }
    const S v = (q - st->prev) / Ts;
    st->prev = q;
    const Index kk = k < q_ref.size() ? k : q_ref.size() - 1;
    const S e = q_ref(kk) - q;
    S u = c.cascade ? S(c.kv) * (S(c.kp) * e - v) : S(c.kp) * e - S(c.kv) * v;
    u = std::max(S(-c.u_max), std::min(S(c.u_max), u));
    return S(c.gtau) * u;
  };
}

// The roll-axis simulator's PD loop on a reference trajectory (no feedforward), saturated at u_max.
template <class S>
LoopController<S> roll_axis_controller(const sim::Trajectory<S>& ref, const sim::PdGains<S>& gains, S u_max) {
  auto pd = std::make_shared<sim::PdController<S>>(gains, ref.Ts);
  auto started = std::make_shared<bool>(false);
  return [=](Index k, S q) {
    if (!*started) {
      pd->reset(q);
      *started = true;
    }
    const std::size_t kk = std::min<std::size_t>(std::size_t(k), ref.size() - 1);
    const S u = pd->step(ref.theta[kk], ref.dtheta[kk], q);
    return std::max(-u_max, std::min(u_max, u));
  };
}

}  // namespace pgnn::discovery
