#pragma once
// Sampled-data closed loop: PD feedback plus an add-on feedforward, running at the trajectory's Ts.
//
// Per sample k (time k Ts):  theta_m = encoder reading,  u_ff = ff.step(reference),
// u_fb = kp e + kd D,  e = theta_d - theta_m,  u = sat(u_ff + u_fb) held over [k, k+1) Ts.
// The derivative path D has two forms (PdGains::derivative_of_error):
//  - false (default): D = dtheta_d - w_m, w_m the backward difference of theta_m through a
//    first-order low-pass filter. Only the measurement is filtered, so the filter's lag (1/(2 pi f_c))
//    makes D non-zero even on a perfectly tracked reference: kd a / (2 pi f_c) during an
//    acceleration a, which the loop turns into a tracking error kd a / (2 pi f_c kp).
//  - true: D = the same low-pass filter applied to the backward difference of e, i.e. the textbook
//    motion-control PD C(s) = kp + kd s / (1 + s / (2 pi f_c)) acting on the error. On a perfectly
//    tracked reference D is zero; the filter still keeps encoder count steps from turning into
//    large input spikes.
//
// A feedforward is any object with
//   Scalar step(Scalar theta_d, Scalar dtheta_d, Scalar ddtheta_d) noexcept;
//   void reset() noexcept;
// (pgnn's real-time feedforward interface).
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <initializer_list>
#include <utility>
#include <vector>

#include "pgnn/error.hpp"
#include "pgnn/sim/roll_axis_plant.hpp"
#include "pgnn/sim/trajectory.hpp"

namespace pgnn::sim {

// Defaults: with M ~ 2 V s^2/rad, kp = 600 V/rad gives omega_n ~ 17 rad/s (~2.8 Hz) and
// zeta ~ 0.47 together with d; the 15 Hz derivative filter sits well above that yet keeps one
// encoder count (0.0119 deg in 2 ms) from kicking the input by more than ~0.7 V.
template <class Scalar = double>
struct PdGains {
  Scalar kp = 600.0;                   // V / rad
  Scalar kd = 30.0;                    // V s / rad
  Scalar derivative_cutoff_hz = 15.0;  // <= 0: unfiltered backward difference
  bool derivative_of_error = false;    // true: filtered derivative of e (C(s) on the error), see above
};

template <class Scalar = double>
class PdController {
public:
  PdController(const PdGains<Scalar>& gains, Scalar Ts) : g_(gains), Ts_(Ts) {
    if (!(Ts > 0)) throw Error("PdController: Ts must be > 0");
    const Scalar two_pi = static_cast<Scalar>(6.283185307179586476925);
    alpha_ = gains.derivative_cutoff_hz > 0 ? 1 - std::exp(-two_pi * gains.derivative_cutoff_hz * Ts) : Scalar(1);
  }

  void reset(Scalar theta_meas) noexcept {
    prev_ = theta_meas;
    w_ = 0;
    primed_ = false;
  }

  Scalar step(Scalar theta_d, Scalar dtheta_d, Scalar theta_meas) noexcept {
    const Scalar e = theta_d - theta_meas;
    if (g_.derivative_of_error) {
      if (!primed_) prev_e_ = e;  // no derivative kick from the initial error
      primed_ = true;
      const Scalar raw = (e - prev_e_) / Ts_;
      prev_e_ = e;
      w_ += alpha_ * (raw - w_);
      return g_.kp * e + g_.kd * w_;
    }
    const Scalar raw = (theta_meas - prev_) / Ts_;
    prev_ = theta_meas;
    w_ += alpha_ * (raw - w_);
    return g_.kp * e + g_.kd * (dtheta_d - w_);
  }

  // Filtered measured velocity (derivative_of_error = false) or filtered error rate (true).
  Scalar velocity_estimate() const noexcept { return w_; }

private:
  PdGains<Scalar> g_;
  Scalar Ts_{};
  Scalar alpha_{1};
  Scalar prev_{};
  Scalar prev_e_{};
  Scalar w_{};
  bool primed_ = false;
};

struct NoFeedforward {
  template <class Scalar>
  Scalar step(Scalar, Scalar, Scalar) noexcept {
    return Scalar(0);
  }
  void reset() noexcept {}
};

// Wraps a stateless callable f(theta_d, dtheta_d, ddtheta_d) -> input, e.g. for tests.
template <class F>
struct FunctionFeedforward {
  F fn;
  template <class Scalar>
  Scalar step(Scalar theta_d, Scalar dtheta_d, Scalar ddtheta_d) noexcept {
    return static_cast<Scalar>(fn(theta_d, dtheta_d, ddtheta_d));
  }
  void reset() noexcept {}
};
template <class F>
FunctionFeedforward(F) -> FunctionFeedforward<F>;

// External torque (V) shaped as a half sine, e.g. a collision with the patient table.
template <class Scalar = double>
struct TorquePulse {
  Scalar t_start{};
  Scalar duration{};
  Scalar amplitude{};

  Scalar operator()(Scalar t) const noexcept {
    if (!(duration > 0) || t < t_start || t >= t_start + duration) return Scalar(0);
    return amplitude * std::sin(static_cast<Scalar>(3.14159265358979323846) * (t - t_start) / duration);
  }
};

template <class Scalar = double>
struct SimulationOptions {
  PdGains<Scalar> gains{};
  bool feedback = true;                           // false: feedforward only (open loop)
  std::uint64_t seed = 0;                         // measurement-noise stream
  std::vector<TorquePulse<Scalar>> disturbances;  // summed, sampled at k Ts and held
  Scalar initial_offset = 0;                      // rad, plant starts at theta_d(0) + offset, at rest
};

template <class Scalar = double>
struct SimulationRecord {
  std::vector<Scalar> time, theta_d, dtheta_d, ddtheta_d;
  std::vector<Scalar> theta_meas, theta_true, dtheta_true;
  std::vector<Scalar> u, u_fb, u_ff, tau_ext, error;  // u: applied (saturated); error = theta_d - theta_meas

  std::size_t size() const noexcept { return time.size(); }

  // RMS of the tracking error over samples [begin, end).
  Scalar error_rms(std::size_t begin = 0, std::size_t end = static_cast<std::size_t>(-1)) const noexcept {
    end = std::min(end, error.size());
    if (begin >= end) return Scalar(0);
    Scalar s = 0;
    for (std::size_t k = begin; k < end; ++k) s += error[k] * error[k];
    return std::sqrt(s / static_cast<Scalar>(end - begin));
  }
  Scalar error_rms_deg() const noexcept { return rad2deg(error_rms()); }

  void reserve(std::size_t n) {
    for (auto* v :
         {&time, &theta_d, &dtheta_d, &ddtheta_d, &theta_meas, &theta_true, &dtheta_true, &u, &u_fb, &u_ff, &tau_ext, &error})
      v->reserve(n);
  }
};

// Runs the loop over the whole reference. The plant is copied (its parameters define the system;
// its state is reset to the reference start), so a caller's plant object stays untouched.
template <class Scalar, class Feedforward>
SimulationRecord<Scalar> simulate(const RollAxisPlant<Scalar>& plant_model, const Trajectory<Scalar>& ref, Feedforward&& ff,
                                  const SimulationOptions<Scalar>& opt = {}) {
  if (ref.size() == 0) throw Error("simulate: empty trajectory");
  RollAxisPlant<Scalar> plant = plant_model;
  plant.reset(ref.theta[0] + opt.initial_offset, Scalar(0), opt.seed);
  PdController<Scalar> pd(opt.gains, ref.Ts);
  ff.reset();

  SimulationRecord<Scalar> rec;
  const std::size_t n = ref.size();
  rec.reserve(n);
  bool first = true;
  for (std::size_t k = 0; k < n; ++k) {
    const Scalar t = ref.time(k);
    const Scalar th_d = ref.theta[k], w_d = ref.dtheta[k], a_d = ref.ddtheta[k];
    const Scalar th_m = plant.measure();
    if (first) {
      pd.reset(th_m);
      first = false;
    }
    const Scalar u_ff = ff.step(th_d, w_d, a_d);
    const Scalar u_fb = opt.feedback ? pd.step(th_d, w_d, th_m) : Scalar(0);
    Scalar tau = 0;
    for (const auto& pulse : opt.disturbances) tau += pulse(t);

    rec.time.push_back(t);
    rec.theta_d.push_back(th_d);
    rec.dtheta_d.push_back(w_d);
    rec.ddtheta_d.push_back(a_d);
    rec.theta_meas.push_back(th_m);
    rec.theta_true.push_back(plant.state().theta);
    rec.dtheta_true.push_back(plant.state().dtheta);
    rec.u_fb.push_back(u_fb);
    rec.u_ff.push_back(u_ff);
    rec.tau_ext.push_back(tau);
    rec.error.push_back(th_d - th_m);
    rec.u.push_back(plant.step(u_ff + u_fb, ref.Ts, tau));
  }
  return rec;
}

template <class Scalar>
SimulationRecord<Scalar> simulate_feedback_only(const RollAxisPlant<Scalar>& plant, const Trajectory<Scalar>& ref,
                                                const SimulationOptions<Scalar>& opt = {}) {
  return simulate(plant, ref, NoFeedforward{}, opt);
}

}  // namespace pgnn::sim
