#pragma once
// A description of the position loop that ran while a log was recorded, so the model can be
// simulated in the same loop (the simulation view of model discrepancy). Discrete time, one sample
// per call, gains in the log's units (position unit [pos] = rad or m, output unit [u] = V, N, N m).
//
//   pid:     e = q_ref - q,  u = kp e + ki I + kd D,  I += Ts e
//            D by `on`:  error        D = lp(diff(e))            (C(s) = kp + ki/s + kd s/(1 + tf s))
//                        measurement  D = -lp(diff(q))           (no kick from reference steps)
//                        velocity     D = qd_ref - lp(diff(q))   (the roll-axis demo's default)
//   cascade: w = lp(diff(q)),  ev = kp e - w,  u = kv (ev + I / ti),  I += Ts ev  (ti = 0: P-P)
//
// diff(x) = (x_k - x_{k-1}) / Ts (zero at the first sample: no kick from the initial state);
// lp = first-order low-pass y += a (x - y), a = 1 - exp(-Ts / tf) (tf = 0: a = 1, no filter).
// Output = clamp(u + u_ff, +-umax). While clamped, the integrator holds if its input pushes the
// output further into the limit (conditional integration), so it does not wind up.
//
// The roll-axis demo's PdController is pid with ki = 0, tf = 1/(2 pi f_c) and on = error (its
// derivative_of_error = true) or on = velocity (false). The EMPS cascade (Janot et al. 2019),
// u = gtau kv (kp e - qd_hat), is cascade with kv -> gtau kv, ti = 0, tf = 0; its parallel form is
// pid with kp -> gtau kp, kd -> gtau kv, on = measurement, tf = 0.
//
// Text form (command line): "pid:kp=200,ki=0,kd=12,tf=0.0265,on=error,umax=10",
// "cascade:kp=160,kv=8557,ti=0,tf=0"; see parse_position_controller and describe.
#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstdio>
#include <limits>
#include <string>
#include <vector>

#include "pgnn/error.hpp"

namespace pgnn::sim {

enum class ControllerForm { pid, cascade };
enum class DerivativeOn { error, measurement, velocity };

struct PositionControllerSpec {
  ControllerForm form = ControllerForm::pid;
  double kp = 0;                          // pid: [u/pos]; cascade: position gain [1/s]
  double ki = 0;                          // pid: [u/(pos s)]
  double kd = 0;                          // pid: [u s/pos]
  double kv = 0;                          // cascade: velocity gain [u s/pos]
  double ti = 0;                          // cascade: velocity-loop integral time [s], 0 = no integral
  double tf = 0;                          // derivative / velocity filter time constant [s], 0 = unfiltered difference
  DerivativeOn on = DerivativeOn::error;  // pid only
  double umax = std::numeric_limits<double>::infinity();  // output limit [u], inf = none

  bool operator==(const PositionControllerSpec& o) const {
    return form == o.form && kp == o.kp && ki == o.ki && kd == o.kd && kv == o.kv && ti == o.ti && tf == o.tf && on == o.on &&
           umax == o.umax;
  }
};

template <class S = double>
class PositionController {
public:
  PositionController(const PositionControllerSpec& spec, S Ts) : c_(spec), Ts_(Ts) {
    if (!(Ts > S(0))) PGNN_THROW("PositionController: Ts must be > 0");
    if (!(spec.tf >= 0) || !(spec.ti >= 0) || !(spec.umax > 0))
      PGNN_THROW("PositionController: tf and ti must be >= 0 and umax > 0");
    alpha_ = spec.tf > 0 ? S(1) - std::exp(-Ts / S(spec.tf)) : S(1);
  }

  // Back to the state before the first sample; the next step primes the differences.
  void reset() noexcept {
    prev_ = 0;
    w_ = 0;
    integral_ = 0;
    primed_ = false;
  }

  // Output over sample k from the reference (q_ref, qd_ref), the measured position and the
  // feedforward active at k. Never allocates or throws.
  S step(S q_ref, S qd_ref, S q_meas, S u_ff = S(0)) noexcept {
    const S e = q_ref - q_meas;
    const bool pid = c_.form == ControllerForm::pid;
    const S x = pid && c_.on == DerivativeOn::error ? e : q_meas;  // the differenced signal
    if (!primed_) prev_ = x;
    primed_ = true;
    w_ += alpha_ * ((x - prev_) / Ts_ - w_);
    prev_ = x;

    S integrand, u_p, gain_i;  // u = u_p + gain_i * integral
    if (pid) {
      const S D = c_.on == DerivativeOn::error ? w_ : (c_.on == DerivativeOn::measurement ? -w_ : qd_ref - w_);
      integrand = e;
      u_p = S(c_.kp) * e + S(c_.kd) * D;
      gain_i = S(c_.ki);
    } else {
      const S ev = S(c_.kp) * e - w_;
      integrand = ev;
      u_p = S(c_.kv) * ev;
      gain_i = c_.ti > 0 ? S(c_.kv) / S(c_.ti) : S(0);
    }
    const S held = integral_;
    integral_ += Ts_ * integrand;
    S u = u_p + gain_i * integral_ + u_ff;
    const S lim = S(c_.umax);
    if (std::abs(u) > lim && gain_i * integrand * u > S(0)) {  // integrating would deepen the limit
      integral_ = held;
      u = u_p + gain_i * integral_ + u_ff;
    }
    return std::max(-lim, std::min(lim, u));
  }

  const PositionControllerSpec& spec() const noexcept { return c_; }

private:
  PositionControllerSpec c_;
  S Ts_{};
  S alpha_{1};
  S prev_{}, w_{}, integral_{};
  bool primed_ = false;
};

// The same loop on positions multiplied by `scale` (a log in degrees or mm run on a model in rad
// or m: scale = pi/180 or 1e-3): the gains per position unit are divided by it; the cascade's
// position gain [1/s], the times and the limit are unchanged.
inline PositionControllerSpec with_position_scale(PositionControllerSpec s, double scale) {
  if (!(scale > 0) || !std::isfinite(scale)) PGNN_THROW("with_position_scale: scale must be finite and > 0");
  if (s.form == ControllerForm::pid) s.kp /= scale;
  s.ki /= scale;
  s.kd /= scale;
  s.kv /= scale;
  return s;
}

namespace detail {

// Shortest decimal that reads back to the same double.
inline std::string shortest(double v) {
  char buf[40];
  if (v == std::floor(v) && std::abs(v) < 1e15) {  // whole numbers without an exponent: 200, not 2e+02
    std::snprintf(buf, sizeof buf, "%.0f", v);
    return buf;
  }
  for (int p = 1; p <= 17; ++p) {
    std::snprintf(buf, sizeof buf, "%.*g", p, v);
    if (std::strtod(buf, nullptr) == v) break;
  }
  return buf;
}

}  // namespace detail

// The text form; parse_position_controller(describe(s)) == s.
inline std::string describe(const PositionControllerSpec& s) {
  using detail::shortest;
  std::string out;
  if (s.form == ControllerForm::pid) {
    const char* on = s.on == DerivativeOn::error ? "error" : (s.on == DerivativeOn::measurement ? "measurement" : "velocity");
    out = "pid:kp=" + shortest(s.kp) + ",ki=" + shortest(s.ki) + ",kd=" + shortest(s.kd) + ",tf=" + shortest(s.tf) + ",on=" + on;
  } else {
    out = "cascade:kp=" + shortest(s.kp) + ",kv=" + shortest(s.kv) + ",ti=" + shortest(s.ti) + ",tf=" + shortest(s.tf);
  }
  if (std::isfinite(s.umax)) out += ",umax=" + shortest(s.umax);
  return out;
}

// Parses "pid:KEY=VALUE,..." or "cascade:KEY=VALUE,...".
//   pid:     kp (required), ki = 0, kd = 0, tf = 0, on = error|measurement|velocity (error), umax = none
//   cascade: kp, kv (required), ti = 0, tf = 0, umax = none
// Errors name the spec, the key and its character position, and what was expected.
inline PositionControllerSpec parse_position_controller(const std::string& text) {
  const std::string where = "controller spec '" + text + "': ";
  const auto colon = text.find(':');
  const std::string form = text.substr(0, colon);
  PositionControllerSpec s;
  std::vector<std::string> keys, required;
  if (form == "pid") {
    s.form = ControllerForm::pid;
    keys = {"kp", "ki", "kd", "tf", "on", "umax"};
    required = {"kp"};
  } else if (form == "cascade") {
    s.form = ControllerForm::cascade;
    keys = {"kp", "kv", "ti", "tf", "umax"};
    required = {"kp", "kv"};
  } else {
    PGNN_THROW(where + "unknown form '" + form + "' (expected pid:... or cascade:...)");
  }
  std::string expected;
  for (const auto& k : keys) expected += (expected.empty() ? "" : ", ") + k;
  std::vector<std::string> seen;
  std::size_t at = colon == std::string::npos ? text.size() : colon + 1;
  while (at < text.size()) {
    const std::size_t end = std::min(text.find(',', at), text.size());
    const std::string item = text.substr(at, end - at);
    const std::string pos = " at character " + std::to_string(at + 1);
    const auto eq = item.find('=');
    const std::string key = item.substr(0, eq);
    if (eq == std::string::npos) PGNN_THROW(where + "expected KEY=VALUE" + pos + ", got '" + item + "'");
    if (std::find(keys.begin(), keys.end(), key) == keys.end())
      PGNN_THROW(where + "unknown key '" + key + "'" + pos + " for " + form + " (expected one of " + expected + ")");
    if (std::find(seen.begin(), seen.end(), key) != seen.end()) PGNN_THROW(where + "key '" + key + "' given twice" + pos);
    seen.push_back(key);
    const std::string val = item.substr(eq + 1);
    if (key == "on") {
      if (val == "error") s.on = DerivativeOn::error;
      else if (val == "measurement") s.on = DerivativeOn::measurement;
      else if (val == "velocity") s.on = DerivativeOn::velocity;
      else PGNN_THROW(where + "key 'on'" + pos + ": expected error, measurement or velocity, got '" + val + "'");
    } else {
      char* stop = nullptr;
      const double v = std::strtod(val.c_str(), &stop);
      const bool ok = !val.empty() && stop == val.c_str() + val.size() && std::isfinite(v);
      if (!ok) PGNN_THROW(where + "key '" + key + "'" + pos + ": expected a finite number, got '" + val + "'");
      if ((key == "tf" || key == "ti") && v < 0)
        PGNN_THROW(where + "key '" + key + "'" + pos + ": expected a number >= 0, got '" + val + "'");
      if (key == "umax" && !(v > 0)) PGNN_THROW(where + "key 'umax'" + pos + ": expected a number > 0, got '" + val + "'");
      (key == "kp"   ? s.kp
       : key == "ki" ? s.ki
       : key == "kd" ? s.kd
       : key == "kv" ? s.kv
       : key == "ti" ? s.ti
       : key == "tf" ? s.tf
                     : s.umax) = v;
    }
    at = end + 1;
  }
  for (const auto& r : required)
    if (std::find(seen.begin(), seen.end(), r) == seen.end())
      PGNN_THROW(where + "missing key '" + r + "' (" + form + " needs " + (required.size() > 1 ? "kp and kv" : "kp") + ")");
  return s;
}

}  // namespace pgnn::sim
