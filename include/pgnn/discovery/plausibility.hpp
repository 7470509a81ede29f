#pragma once
// Physical plausibility of a named effect: a pick whose fitted amplitudes violate the physics its
// name stands for is not named. One rule per kind, keyed by EffectKind; a violation counts only when
// it is significant (beyond `tolerance_se` standard errors), so an effect estimated near a bound is
// not rejected by noise. The model's other parameters (by name: the linear axis's Fv, Fc, M) give
// the levels the effect adds to; a level that is not in the model counts as zero.
#include <algorithm>
#include <array>
#include <cmath>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "../models/effects.hpp"

namespace pgnn::discovery {

struct NamedValue {
  std::string name;
  double value = 0, std_error = 0;
};

struct PlausibilityInput {
  std::optional<EffectKind> kind;          // empty: a report-only candidate (always plausible)
  std::array<double, 3> p{};               // the effect's nonlinear parameters
  std::vector<NamedValue> amplitudes;      // fitted amplitudes with standard errors
  std::vector<NamedValue> model;           // every other parameter of the fitted model, by name
  double q_lo = 0, q_hi = 0;               // position range of the record
  double tolerance_se = 3;                 // a bound counts as violated beyond this many standard errors
};

namespace detail {

inline bool has(const std::vector<NamedValue>& v, const std::string& name) {
  for (const auto& x : v)
    if (x.name == name) return true;
  return false;
}

inline double level(const std::vector<NamedValue>& v, const std::string& name) {
  double s = 0;
  for (const auto& x : v)
    if (x.name == name) s += x.value;
  return s;
}

// "value >= bound" violated significantly: value + tol se < bound.
inline bool below(const NamedValue& a, double bound, double tol) { return a.value + tol * a.std_error < bound; }

inline std::string fmt(double x) {
  std::ostringstream os;
  os.precision(3);
  os << x;
  return os.str();
}

// Range of n(q) over [lo, hi] for the configuration-dependent friction shape (form 0: |cos|, 1: cos).
inline std::pair<double, double> shape_range(double lo, double hi, double psi, bool abs_form) {
  double mn = 1e300, mx = -1e300;
  for (int i = 0; i <= 200; ++i) {
    const double c = std::cos(lo + (hi - lo) * i / 200.0 - psi);
    const double n = abs_form ? std::abs(c) : c;
    mn = std::min(mn, n);
    mx = std::max(mx, n);
  }
  return {mn, mx};
}

}  // namespace detail

// Why the effect is physically implausible, or "" when it is plausible.
inline std::string implausible(const PlausibilityInput& in) {
  if (!in.kind || in.amplitudes.empty()) return "";
  const double t = in.tolerance_se;
  const auto& a = in.amplitudes;
  const double Fc = detail::level(in.model, "Fc") + detail::level(in.model, "coulomb_friction.a");
  const double Fv = detail::level(in.model, "Fv");
  // Level rules need the level in the model (a model without Coulomb friction has no level to keep >= 0).
  const bool has_fc = detail::has(in.model, "Fc") || detail::has(in.model, "coulomb_friction.a");
  switch (*in.kind) {
    case EffectKind::coulomb_friction:
      // Friction opposes the motion: the total Coulomb level stays >= 0.
      if (detail::below({a[0].name, a[0].value + detail::level(in.model, "Fc"), a[0].std_error}, 0, t))
        return "Coulomb level " + detail::fmt(a[0].value + detail::level(in.model, "Fc")) + " < 0 (friction must oppose the motion)";
      return "";
    case EffectKind::stribeck_friction:
      // Static friction >= Coulomb friction: the Stribeck excess is >= 0. A negative one is a
      // correction of the sign's smoothing, not Stribeck physics.
      if (detail::below(a[0], 0, t)) return "static friction below Coulomb (Stribeck amplitude " + detail::fmt(a[0].value) + " < 0)";
      return "";
    case EffectKind::asymmetric_friction: {
      // Levels on both sides: Fv +- dFv >= 0, Fc +- dFc >= 0.
      if (detail::has(in.model, "Fv") && std::abs(a[0].value) - t * a[0].std_error > Fv)
        return "viscous level on one side < 0 (|dFv| = " + detail::fmt(std::abs(a[0].value)) + " > Fv = " + detail::fmt(Fv) + ")";
      if (has_fc && std::abs(a[1].value) - t * a[1].std_error > Fc)
        return "Coulomb level on one side < 0 (|dFc| = " + detail::fmt(std::abs(a[1].value)) + " > Fc = " + detail::fmt(Fc) + ")";
      return "";
    }
    case EffectKind::configuration_dependent_friction: {
      // Total Coulomb level Fc + a n(q) >= 0 over the positions of the record.
      if (!has_fc) return "";
      const auto r = detail::shape_range(in.q_lo, in.q_hi, in.p[2], in.p[1] == 0);
      const double worst = a[0].value >= 0 ? r.first : r.second;
      const double lowest = Fc + a[0].value * worst;
      if (lowest + t * a[0].std_error * std::abs(worst) < 0)
        return "Coulomb level " + detail::fmt(lowest) + " < 0 at some position (friction must oppose the motion)";
      return "";
    }
    case EffectKind::one_sided_spring:
      // A restoring spring: stiffness >= 0.
      if (detail::below(a[0], 0, t)) return "stiffness " + detail::fmt(a[0].value) + " < 0 (a spring must restore)";
      return "";
    case EffectKind::hysteresis:
      // Dahl friction dissipates: amplitude >= 0.
      if (detail::below(a[0], 0, t)) return "hysteresis amplitude " + detail::fmt(a[0].value) + " < 0 (friction must dissipate)";
      return "";
    case EffectKind::configuration_dependent_inertia: {
      // Inertia M + J_cos cos q + J_sin sin q > 0 (only checked when the model has a mass M).
      bool has_m = false;
      for (const auto& x : in.model) has_m |= x.name == "M";
      if (!has_m) return "";
      const double amp = std::hypot(a[0].value, a[1].value), se = std::hypot(a[0].std_error, a[1].std_error);
      const double M = detail::level(in.model, "M");
      if (amp - t * se > M) return "inertia M - |J| = " + detail::fmt(M - amp) + " < 0 at some position";
      return "";
    }
    case EffectKind::position_ripple:
    case EffectKind::offset:
    case EffectKind::user: return "";
  }
  return "";
}

}  // namespace pgnn::discovery
