#pragma once
// Named physical effect terms that augment a physical model. Each term contributes one or more
// regressor columns with linear amplitudes; its nonlinear parameters are fixed once chosen.
// Terms may carry state (hysteresis, time shift), so records are evaluated in time order.
//
// Every built-in kind is one EffectDescriptor in the table kBuiltinEffects (below): its names,
// columns, parameter check, plausibility rule, shape parameters and discovery grid. The real-time
// evaluation dispatches through that table at compile time (no indirect call per sample).
// Adding a kind: an EffectKind entry before `user`, a struct in effect_kinds, a row in the table
// (see docs/extending.md). Besides the built-ins, an effect can be a user-defined kind
// (UserEffect), evaluated, fitted and saved like them (model files store it by name and
// parameters and rebind it on load through an EffectRegistry, see effect_registry.hpp).
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <functional>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "../error.hpp"
#include "linear_axis_model.hpp"  // smooth_sign

namespace pgnn {

enum class EffectKind {
  coulomb_friction,                  // sgn_eps(qd);                         p = [v_eps]
  stribeck_friction,                 // sgn_eps(qd) exp(-(qd/v_s)^2);        p = [v_s, v_eps]
  asymmetric_friction,               // [|qd|, |sgn_eps(qd)|];               p = [v_eps]
  configuration_dependent_friction,  // sgn_eps(qd) * n(q);                  p = [v_eps, form, psi]
  one_sided_spring,                  // side<0: min(q-q0,0); side>0: max(q-q0,0), onset width w; p = [q0, side, w]
  position_ripple,                   // [sin(2 pi q/P), cos(2 pi q/P)];      p = [P]
  offset,                            // 1
  configuration_dependent_inertia,   // [qdd cos q, qdd sin q]
  hysteresis,                        // Dahl state z, dz/dq = (sgn(dq) - z)/q_c; p = [q_c]
  linear_spring,                     // q - q0;                              p = [q0] (a reference, see below)
  cubic_stiffness,                   // [q - q0, (q - q0)^3];                p = [q0]
  velocity_squared_drag,             // qd |qd|
  time_shift,                        // jerk (qdd(k) - qdd(k-1)) / Ts;       p = [sample_time]
  user,                              // a UserEffect: columns, parameter names from its definition
};

inline constexpr int kEffectKinds = 13;         // built-in kinds (user excluded)
inline constexpr int kMaxEffectColumns = 4;     // columns of one effect (built-ins use at most 2)
inline constexpr int kMaxEffectParameters = 3;  // nonlinear parameters p[0..2] of one effect

template <class S>
using EffectParams = std::array<S, kMaxEffectParameters>;

template <class S>
struct EffectState {
  S q_prev = S(0);  // previous sample of the term's input (q: hysteresis; qdd: time shift)
  S z = S(0);
  bool started = false;
  std::array<S, 4> x{};  // free state for user effects (zero at reset)
};

// What a plausibility rule may know about the rest of the fitted model (the model without the
// effect being judged). NaN: unknown, and the rules that need it are skipped.
struct PhysicalContext {
  static constexpr double kUnknown = std::numeric_limits<double>::quiet_NaN();
  double inertia = kUnknown;                // M of the base model (its combination "M")
  double coulomb = kUnknown;                // Coulomb level: base "Fc" plus the other coulomb_friction terms (0 if none)
  double viscous = kUnknown;                // viscous coefficient: base "Fv" or "d" (0 if none)
  double q_lo = kUnknown, q_hi = kUnknown;  // position range the model is used on
};

// How the bounds of a shape parameter scale with the data.
enum class ShapeScale {
  velocity,  // [lo, hi] * max |qd|
  position,  // between the lo and hi quantiles of the logged positions (where the data are)
  length,    // [lo, hi] * (q_hi - q_lo)
  absolute,  // [lo, hi] as given
};

// A nonlinear parameter that shapes a column and may be refined after the effect is added
// (the others are settings: a sign, a form, the sample time, a reference).
struct ShapeParameter {
  int index = 0;  // p[index]
  ShapeScale scale = ShapeScale::absolute;
  double lo = 0, hi = 0;  // bounds, in units of `scale`
  bool log = false;       // refine on a log scale (positive parameters)
  bool zero = false;      // 0 is also a value: the exact form (an exact sign, a hinge), tried beside the bounds
};

// The data ranges the candidate grids and shape bounds are scaled from.
template <class S>
struct EffectDataScale {
  S vmax = S(1);  // max |qd|
  S q_lo = S(0), q_hi = S(1);
  S v_eps = S(0);           // smoothing velocity of the sign-type candidates
  S sample_time = S(1);     // [s]
  std::vector<S> q_sorted;  // positions, ascending (for quantiles); empty: uniform in [q_lo, q_hi]

  S range() const noexcept { return q_hi - q_lo; }
  S quantile(double f) const {
    if (q_sorted.empty()) return S(double(q_lo) + f * double(range()));
    const double x = f * double(q_sorted.size() - 1);
    const std::size_t i = std::size_t(x);
    const double t = x - double(i);
    return i + 1 < q_sorted.size() ? S((1 - t) * double(q_sorted[i]) + t * double(q_sorted[i + 1])) : q_sorted[i];
  }
  S lower(const ShapeParameter& s) const noexcept { return bound(s, s.lo); }
  S upper(const ShapeParameter& s) const noexcept { return bound(s, s.hi); }

private:
  S bound(const ShapeParameter& s, double x) const noexcept {
    switch (s.scale) {
      case ShapeScale::velocity:
        return S(x * double(vmax));
      case ShapeScale::position:
        return quantile(x);
      case ShapeScale::length:
        return S(x * double(range()));
      case ShapeScale::absolute:
        break;
    }
    return S(x);
  }
};

// One built-in effect kind: everything the library needs to evaluate, check, judge, save and
// discover it. Plain data and function pointers, so the table is a compile-time constant.
template <class S>
struct EffectDescriptor {
  using Params = EffectParams<S>;
  EffectKind kind;
  const char* name;  // in reports and model files
  int num_parameters;
  std::array<const char*, kMaxEffectParameters> parameter_names;  // meaning of p[0..], as saved
  int num_columns;
  std::array<const char*, kMaxEffectColumns> amplitude_names;  // one per column
  bool stateful;                                               // the columns depend on earlier samples (state in EffectState)
  // Regressor columns at one sample, in time order; advances the state. Real-time path.
  void (*columns)(S q, S qd, S qdd, const Params& p, EffectState<S>& st, S* out) noexcept;
  // d columns / d p[i] at one sample, for the shape parameters of a stateless kind; else nullptr.
  void (*derivative)(S q, S qd, S qdd, const Params& p, int i, S* out) noexcept;
  // "" or why p cannot be evaluated ("parameter 'v_s' must be ..."). Off the real-time path.
  std::string (*check)(const Params& p);
  // "" or, in plain words, why the fitted amplitudes a[0..num_columns) (with p and the rest of the
  // model in ctx) are not the named physics.
  std::string (*plausible)(const Params& p, const S* a, const PhysicalContext& ctx);
  int num_shape;
  std::array<ShapeParameter, kMaxEffectParameters> shape;
  // Discovery: grid of parameter points scaled from the data (n points per searched dimension),
  // the parameter refined by golden section after the grid (-1: none), and which p[] are reported.
  int grid_points;
  std::vector<Params> (*grid)(const EffectDataScale<S>& d, int n);
  int refine_index;
  bool refine_log;
  int report_mask;  // bit i: p[i] is reported
  // A worked example of the rule, in the reference context example_context() (tests and docs).
  Params example_p;
  std::array<double, kMaxEffectColumns> example_plausible, example_implausible;
  bool has_implausible;  // false: the kind has no rule on its amplitudes
};

// The context the descriptors' worked examples refer to.
inline PhysicalContext example_context() noexcept {
  PhysicalContext c;
  c.inertia = 1.0;
  c.coulomb = 0.5;
  c.viscous = 0.2;
  c.q_lo = -1.0;
  c.q_hi = 1.0;
  return c;
}

namespace detail {
inline std::string effect_number(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.4g", v);
  return b;
}
template <class S>
std::string need_positive(const EffectParams<S>& p, int i, const char* name) {
  const S v = p[std::size_t(i)];
  return v > S(0) && std::isfinite(double(v)) ? std::string()
                                              : std::string("parameter '") + name + "' must be a positive finite number";
}
inline std::string smoothing_ok(double v_eps) {
  return v_eps >= 0 ? std::string() : "the smoothing velocity v_eps = " + effect_number(v_eps) + " is negative";
}
inline double known_or(double v, double fallback) noexcept { return std::isnan(v) ? fallback : v; }
template <class S>
S dsign_dveps(S qd, S v_eps) noexcept {
  if (!(v_eps > S(0))) return S(0);
  const S t = std::tanh(qd / v_eps);
  return -(S(1) - t * t) * qd / (v_eps * v_eps);
}
template <class S>
std::vector<S> logspace(S lo, S hi, int n) {
  std::vector<S> v;
  for (int i = 0; i < n; ++i) v.push_back(lo * std::pow(hi / lo, n > 1 ? S(i) / S(n - 1) : S(0)));
  return v;
}
template <class S>
std::string no_check(const EffectParams<S>&) {
  return {};
}
template <class S>
std::vector<EffectParams<S>> single_point(const EffectDataScale<S>&, int) {
  return {EffectParams<S>{}};
}
}  // namespace detail

// The built-in kinds, one struct each: columns, derivative, check, plausibility, grid.
namespace effect_kinds {
template <class S>
using P = EffectParams<S>;

template <class S>
struct coulomb_friction {
  static void columns(S, S qd, S, const P<S>& p, EffectState<S>&, S* out) noexcept { out[0] = smooth_sign(qd, p[0]); }
  static void derivative(S, S qd, S, const P<S>& p, int, S* out) noexcept { out[0] = detail::dsign_dveps(qd, p[0]); }
  static std::string plausible(const P<S>& p, const S* a, const PhysicalContext& c) {
    if (auto w = detail::smoothing_ok(double(p[0])); !w.empty()) return w;
    const double fc = detail::known_or(c.coulomb, 0) + double(a[0]);
    return fc >= 0
               ? std::string()
               : "the Coulomb friction level Fc + a = " + detail::effect_number(fc) + " is negative: friction must oppose motion";
  }
  static std::vector<P<S>> grid(const EffectDataScale<S>& d, int) { return {{d.v_eps, S(0), S(0)}}; }
};

template <class S>
struct stribeck_friction {
  static void columns(S, S qd, S, const P<S>& p, EffectState<S>&, S* out) noexcept {
    const S r = qd / p[0];
    out[0] = smooth_sign(qd, p[1]) * std::exp(-r * r);
  }
  static void derivative(S, S qd, S, const P<S>& p, int i, S* out) noexcept {
    const S r = qd / p[0], e = std::exp(-r * r);
    out[0] = i == 0 ? smooth_sign(qd, p[1]) * e * S(2) * r * r / p[0] : detail::dsign_dveps(qd, p[1]) * e;
  }
  static std::string check(const P<S>& p) { return detail::need_positive(p, 0, "v_s"); }
  static std::string plausible(const P<S>& p, const S* a, const PhysicalContext&) {
    if (auto w = detail::smoothing_ok(double(p[1])); !w.empty()) return w;
    if (a[0] < S(0))
      return "the amplitude a = " + detail::effect_number(double(a[0])) +
             " is negative: static friction below Coulomb friction is not stiction, the term corrects the shape of the "
             "smoothed sign";
    return {};
  }
  static std::vector<P<S>> grid(const EffectDataScale<S>& d, int n) {
    // Low-speed effect: v_s up to 20 % of the top speed, so it stays distinct from Coulomb.
    std::vector<P<S>> g;
    for (S vs : detail::logspace<S>(S(0.004) * d.vmax, S(0.2) * d.vmax, n)) g.push_back({vs, d.v_eps, S(0)});
    return g;
  }
};

template <class S>
struct asymmetric_friction {
  static void columns(S, S qd, S, const P<S>& p, EffectState<S>&, S* out) noexcept {
    out[0] = std::abs(qd);
    out[1] = std::abs(smooth_sign(qd, p[0]));
  }
  static void derivative(S, S qd, S, const P<S>& p, int, S* out) noexcept {
    const S s = smooth_sign(qd, p[0]);
    out[0] = S(0);
    out[1] = (s > S(0) ? S(1) : (s < S(0) ? S(-1) : S(0))) * detail::dsign_dveps(qd, p[0]);
  }
  static std::string plausible(const P<S>& p, const S* a, const PhysicalContext& c) {
    if (auto w = detail::smoothing_ok(double(p[0])); !w.empty()) return w;
    // Friction in each direction: (Fv +- dFv) |qd| and (Fc +- dFc); both must be >= 0.
    const double fv = detail::known_or(c.viscous, 0), fc = detail::known_or(c.coulomb, 0);
    if (std::abs(double(a[0])) > fv)
      return "|dFv| = " + detail::effect_number(std::abs(double(a[0]))) + " exceeds the viscous friction " +
             detail::effect_number(fv) + ": the viscous friction would be negative in one direction";
    if (std::abs(double(a[1])) > fc)
      return "|dFc| = " + detail::effect_number(std::abs(double(a[1]))) + " exceeds the Coulomb friction " +
             detail::effect_number(fc) + ": the Coulomb friction would be negative in one direction";
    return {};
  }
  static std::vector<P<S>> grid(const EffectDataScale<S>& d, int) { return {{d.v_eps, S(0), S(0)}}; }
};

template <class S>
struct configuration_dependent_friction {
  static S shape(S q, const P<S>& p) noexcept {
    const S c = std::cos(q - p[2]);
    return p[1] == S(0) ? std::abs(c) : c;
  }
  static void columns(S q, S qd, S, const P<S>& p, EffectState<S>&, S* out) noexcept {
    out[0] = smooth_sign(qd, p[0]) * shape(q, p);
  }
  static void derivative(S q, S qd, S, const P<S>& p, int i, S* out) noexcept {
    if (i == 0) {
      out[0] = detail::dsign_dveps(qd, p[0]) * shape(q, p);
      return;
    }
    const S c = std::cos(q - p[2]), ds = std::sin(q - p[2]);  // d cos(q - psi) / d psi
    out[0] = smooth_sign(qd, p[0]) * (p[1] == S(0) ? (c > S(0) ? ds : -ds) : ds);
  }
  static std::string check(const P<S>& p) {
    return p[1] == S(0) || p[1] == S(1) ? std::string() : "parameter 'form' must be 0 (|cos|) or 1 (cos)";
  }
  static std::string plausible(const P<S>& p, const S* a, const PhysicalContext& c) {
    if (auto w = detail::smoothing_ok(double(p[0])); !w.empty()) return w;
    // The friction level Fc + a n(q) must stay >= 0 for every q: n in [0, 1] (|cos|) or [-1, 1] (cos).
    const double fc = detail::known_or(c.coulomb, 0), amp = double(a[0]);
    const double lowest = p[1] == S(0) ? fc + std::min(0.0, amp) : fc - std::abs(amp);
    return lowest >= 0 ? std::string()
                       : "the friction level Fc + a n(q) falls to " + detail::effect_number(lowest) +
                             " at some position: friction must oppose motion";
  }
  static std::vector<P<S>> grid(const EffectDataScale<S>& d, int n) {
    const S pi = S(3.14159265358979323846);
    std::vector<P<S>> g;
    for (int form = 0; form < 2; ++form)
      for (int i = 0; i < n; ++i) g.push_back({d.v_eps, S(form), -pi / 2 + pi * S(i) / S(n)});
    return g;
  }
};

template <class S>
struct one_sided_spring {
  // The deflection beyond the onset q0 on the side p[1], with an onset of width w = p[2]:
  // side * w softplus(side (q - q0) / w), which tends to the hinge max(side (q - q0), 0) side as
  // w -> 0 (w = 0: the exact hinge). A contact that stiffens gradually has w > 0.
  static S softplus(S x) noexcept { return x > S(30) ? x : std::log1p(std::exp(x)); }
  static S logistic(S x) noexcept { return S(1) / (S(1) + std::exp(-x)); }
  static void columns(S q, S, S, const P<S>& p, EffectState<S>&, S* out) noexcept {
    const S dq = q - p[0], side = p[1] < S(0) ? S(-1) : S(1), w = p[2];
    if (w > S(0)) out[0] = side * w * softplus(side * dq / w);
    else out[0] = side * dq > S(0) ? dq : S(0);
  }
  static void derivative(S q, S, S, const P<S>& p, int i, S* out) noexcept {
    const S dq = q - p[0], side = p[1] < S(0) ? S(-1) : S(1), w = p[2];
    if (!(w > S(0))) {
      out[0] = i == 0 && side * dq > S(0) ? S(-1) : S(0);
      return;
    }
    const S x = side * dq / w;
    out[0] = i == 0 ? -logistic(x) : side * (softplus(x) - x * logistic(x));
  }
  static std::string check(const P<S>& p) {
    if (!(p[1] == S(-1) || p[1] == S(1))) return "parameter 'side' must be -1 or +1";
    return p[2] >= S(0) && std::isfinite(double(p[2]))
               ? std::string()
               : "parameter 'w' (the onset's width) must be 0 or a positive finite number";
  }
  static std::string plausible(const P<S>&, const S* a, const PhysicalContext&) {
    return a[0] >= S(0) ? std::string()
                        : "the stiffness k = " + detail::effect_number(double(a[0])) + " is negative: a spring end stop restores";
  }
  static std::vector<P<S>> grid(const EffectDataScale<S>& d, int n) {
    std::vector<P<S>> g;
    for (int side : {-1, 1})
      for (int i = 0; i < n; ++i) g.push_back({d.quantile(0.03 + 0.94 * double(i) / double(std::max(1, n - 1))), S(side), S(0)});
    return g;
  }
};

template <class S>
struct position_ripple {
  static void columns(S q, S, S, const P<S>& p, EffectState<S>&, S* out) noexcept {
    const S w = S(2) * S(3.14159265358979323846) * q / p[0];
    out[0] = std::sin(w);
    out[1] = std::cos(w);
  }
  static void derivative(S q, S, S, const P<S>& p, int, S* out) noexcept {
    const S w = S(2) * S(3.14159265358979323846) * q / p[0], dw = -w / p[0];
    out[0] = std::cos(w) * dw;
    out[1] = -std::sin(w) * dw;
  }
  static std::string check(const P<S>& p) { return detail::need_positive(p, 0, "period"); }
  static std::string plausible(const P<S>&, const S*, const PhysicalContext&) { return {}; }  // any phase and size
  static std::vector<P<S>> grid(const EffectDataScale<S>& d, int n) {
    std::vector<P<S>> g;
    for (S per : detail::logspace<S>(d.range() / S(200), d.range() / S(2), n)) g.push_back({per, S(0), S(0)});
    return g;
  }
};

template <class S>
struct offset {
  static void columns(S, S, S, const P<S>&, EffectState<S>&, S* out) noexcept { out[0] = S(1); }
  static std::string plausible(const P<S>&, const S*, const PhysicalContext&) { return {}; }  // any constant force
};

template <class S>
struct configuration_dependent_inertia {
  static void columns(S q, S, S qdd, const P<S>&, EffectState<S>&, S* out) noexcept {
    out[0] = qdd * std::cos(q);
    out[1] = qdd * std::sin(q);
  }
  static std::string plausible(const P<S>&, const S* a, const PhysicalContext& c) {
    if (std::isnan(c.inertia)) return {};
    const double amp = std::hypot(double(a[0]), double(a[1]));
    return amp <= c.inertia ? std::string()
                            : "the inertia M + J_cos cos q + J_sin sin q falls to " + detail::effect_number(c.inertia - amp) +
                                  " at some position: an inertia is positive";
  }
};

template <class S>
struct hysteresis {
  static void columns(S q, S, S, const P<S>& p, EffectState<S>& st, S* out) noexcept {
    // Exact Dahl update over a monotone step: z -> s - (s - z) exp(-|dq| / q_c).
    if (st.started) {
      const S dq = q - st.q_prev;
      if (dq != S(0)) {
        const S s = dq > S(0) ? S(1) : S(-1);
        st.z = s - (s - st.z) * std::exp(-std::abs(dq) / p[0]);
      }
    }
    st.q_prev = q;
    st.started = true;
    out[0] = st.z;
  }
  static std::string check(const P<S>& p) { return detail::need_positive(p, 0, "q_c"); }
  static std::string plausible(const P<S>&, const S* a, const PhysicalContext&) {
    return a[0] >= S(0) ? std::string()
                        : "the Dahl friction level a = " + detail::effect_number(double(a[0])) +
                              " is negative: friction must oppose motion";
  }
  static std::vector<P<S>> grid(const EffectDataScale<S>& d, int n) {
    std::vector<P<S>> g;
    for (S qc : detail::logspace<S>(d.range() * S(0.002), d.range() * S(0.1), n)) g.push_back({qc, S(0), S(0)});
    return g;
  }
};

// k (q - q0). With an offset in the model (the linear axis has one) k q0 is a constant, collinear
// with the offset, so q0 is not identifiable: it is a fixed reference (discovery: the centre of the
// data range, which keeps the column centred), and the rest position is q0 - offset / k.
template <class S>
struct linear_spring {
  static void columns(S q, S, S, const P<S>& p, EffectState<S>&, S* out) noexcept { out[0] = q - p[0]; }
  static std::string plausible(const P<S>&, const S* a, const PhysicalContext&) {
    return a[0] >= S(0) ? std::string()
                        : "the stiffness k = " + detail::effect_number(double(a[0])) + " is negative: a spring restores";
  }
  static std::vector<P<S>> grid(const EffectDataScale<S>& d, int) { return {{S(0.5) * (d.q_lo + d.q_hi), S(0), S(0)}}; }
};

// k1 (q - q0) + k3 (q - q0)^3: a hardening (k3 > 0) or softening (k3 < 0) spring centred at q0.
// The cubic's q0 is identifiable (it sets the q^2 content); the linear column keeps the term a
// spring of its own when the model has no linear spring.
template <class S>
struct cubic_stiffness {
  static void columns(S q, S, S, const P<S>& p, EffectState<S>&, S* out) noexcept {
    const S e = q - p[0];
    out[0] = e;
    out[1] = e * e * e;
  }
  static void derivative(S q, S, S, const P<S>& p, int, S* out) noexcept {
    const S e = q - p[0];
    out[0] = S(-1);
    out[1] = S(-3) * e * e;
  }
  static std::string plausible(const P<S>& p, const S* a, const PhysicalContext& c) {
    const double k1 = double(a[0]), k3 = double(a[1]);
    if (k1 < 0) {
      // Hardening with a slightly negative k1 pushes away only within |q - q0| < sqrt(-k1 / k3): a
      // pure cubic (k1 = 0) is estimated so when a nearby term takes a little of its linear part.
      // Within a tenth of the position range that is k1 = 0 in the data's terms; beyond it, it is
      // a snap-through spring with two rest positions, which an axis does not have.
      const double width = c.q_hi - c.q_lo;
      if (k3 > 0 && std::isfinite(width) && width > 0 && std::sqrt(-k1 / k3) <= 0.1 * width) return {};
      return "the linear stiffness k1 = " + detail::effect_number(k1) + " is negative: a spring restores";
    }
    if (k3 < 0 && !std::isnan(c.q_lo) && !std::isnan(c.q_hi)) {
      // Softening: the stiffness k1 + 3 k3 (q - q0)^2 must stay >= 0 over the position range.
      const double e = std::max(std::abs(c.q_lo - double(p[0])), std::abs(c.q_hi - double(p[0])));
      const double k = k1 + 3 * k3 * e * e;
      if (k < 0)
        return "the softening spring's stiffness k1 + 3 k3 (q - q0)^2 falls to " + detail::effect_number(k) +
               " within the position range: it would push away";
    }
    return {};
  }
  static std::vector<P<S>> grid(const EffectDataScale<S>& d, int n) {
    std::vector<P<S>> g;
    for (int i = 0; i < n; ++i) g.push_back({d.quantile(0.1 + 0.8 * double(i) / double(std::max(1, n - 1))), S(0), S(0)});
    return g;
  }
};

template <class S>
struct velocity_squared_drag {
  static void columns(S, S qd, S, const P<S>&, EffectState<S>&, S* out) noexcept { out[0] = qd * std::abs(qd); }
  static std::string plausible(const P<S>&, const S* a, const PhysicalContext&) {
    return a[0] >= S(0)
               ? std::string()
               : "the drag coefficient c_d = " + detail::effect_number(double(a[0])) + " is negative: drag opposes motion";
  }
};

// A shift tau between the logged input and the motion: u(t) = f(t + tau) ~ f(t) + tau df/dt, whose
// new part is tau M jerk (tau Fv qdd is absorbed by the inertia). The jerk is the state-held
// backward difference of qdd, so the per-sample interface can compute it; the sample time is the
// setting p[0] (discovery: the record's, see CandidateOptions::sample_time). Amplitude: M tau.
// The jerk is zero at the first sample of a record.
template <class S>
struct time_shift {
  static constexpr double kMaxSamples = 20;  // a plausible logging shift is at most this many samples
  static void columns(S, S, S qdd, const P<S>& p, EffectState<S>& st, S* out) noexcept {
    out[0] = st.started ? (qdd - st.q_prev) / p[0] : S(0);
    st.q_prev = qdd;
    st.started = true;
  }
  static std::string check(const P<S>& p) { return detail::need_positive(p, 0, "sample_time"); }
  static std::string plausible(const P<S>& p, const S* a, const PhysicalContext& c) {
    if (std::isnan(c.inertia)) return {};
    if (!(c.inertia > 0))
      return "the inertia M = " + detail::effect_number(c.inertia) + " is not positive, so M tau gives no time shift";
    const double tau = double(a[0]) / c.inertia, ts = double(p[0]);
    return std::abs(tau) <= kMaxSamples * ts
               ? std::string()
               : "the time shift tau = M_tau / M = " + detail::effect_number(tau) + " s is more than " +
                     detail::effect_number(kMaxSamples) + " samples: not a logging shift";
  }
  static std::vector<P<S>> grid(const EffectDataScale<S>& d, int) { return {{d.sample_time, S(0), S(0)}}; }
};
}  // namespace effect_kinds

// The table of built-in kinds, in EffectKind order.
template <class S>
inline constexpr std::array<EffectDescriptor<S>, kEffectKinds> kBuiltinEffects = {{
    {EffectKind::coulomb_friction,
     "coulomb_friction",
     1,
     {"v_eps", nullptr, nullptr},
     1,
     {"a", nullptr, nullptr, nullptr},
     false,
     &effect_kinds::coulomb_friction<S>::columns,
     &effect_kinds::coulomb_friction<S>::derivative,
     &detail::no_check<S>,
     &effect_kinds::coulomb_friction<S>::plausible,
     1,
     {{{0, ShapeScale::velocity, 1e-4, 0.3, true, true}, {}, {}}},
     1,
     &effect_kinds::coulomb_friction<S>::grid,
     -1,
     false,
     0,
     {S(0.01), S(0), S(0)},
     {0.3, 0, 0, 0},
     {-0.8, 0, 0, 0},
     true},
    {EffectKind::stribeck_friction,
     "stribeck_friction",
     2,
     {"v_s", "v_eps", nullptr},
     1,
     {"a", nullptr, nullptr, nullptr},
     false,
     &effect_kinds::stribeck_friction<S>::columns,
     &effect_kinds::stribeck_friction<S>::derivative,
     &effect_kinds::stribeck_friction<S>::check,
     &effect_kinds::stribeck_friction<S>::plausible,
     2,
     {{{0, ShapeScale::velocity, 0.004, 0.3, true}, {1, ShapeScale::velocity, 1e-4, 0.3, true, true}, {}}},
     12,
     &effect_kinds::stribeck_friction<S>::grid,
     0,
     true,
     0b1,
     {S(0.2), S(0.01), S(0)},
     {0.3, 0, 0, 0},
     {-0.3, 0, 0, 0},
     true},
    {EffectKind::asymmetric_friction,
     "asymmetric_friction",
     1,
     {"v_eps", nullptr, nullptr},
     2,
     {"dFv", "dFc", nullptr, nullptr},
     false,
     &effect_kinds::asymmetric_friction<S>::columns,
     &effect_kinds::asymmetric_friction<S>::derivative,
     &detail::no_check<S>,
     &effect_kinds::asymmetric_friction<S>::plausible,
     1,
     {{{0, ShapeScale::velocity, 1e-4, 0.3, true, true}, {}, {}}},
     1,
     &effect_kinds::asymmetric_friction<S>::grid,
     -1,
     false,
     0,
     {S(0.01), S(0), S(0)},
     {0.1, -0.2, 0, 0},
     {0.1, 0.9, 0, 0},
     true},
    {EffectKind::configuration_dependent_friction,
     "configuration_dependent_friction",
     3,
     {"v_eps", "form", "psi"},
     1,
     {"a", nullptr, nullptr, nullptr},
     false,
     &effect_kinds::configuration_dependent_friction<S>::columns,
     &effect_kinds::configuration_dependent_friction<S>::derivative,
     &effect_kinds::configuration_dependent_friction<S>::check,
     &effect_kinds::configuration_dependent_friction<S>::plausible,
     2,
     {{{0, ShapeScale::velocity, 1e-4, 0.3, true, true},
       {2, ShapeScale::absolute, -1.5707963267948966, 1.5707963267948966, false},
       {}}},
     24,
     &effect_kinds::configuration_dependent_friction<S>::grid,
     2,
     false,
     0b110,
     {S(0.01), S(1), S(0.3)},
     {0.4, 0, 0, 0},
     {0.7, 0, 0, 0},
     true},
    {EffectKind::one_sided_spring,
     "one_sided_spring",
     3,
     {"q0", "side", "w"},
     1,
     {"k", nullptr, nullptr, nullptr},
     false,
     &effect_kinds::one_sided_spring<S>::columns,
     &effect_kinds::one_sided_spring<S>::derivative,
     &effect_kinds::one_sided_spring<S>::check,
     &effect_kinds::one_sided_spring<S>::plausible,
     2,
     {{{0, ShapeScale::position, 0.03, 0.97, false}, {2, ShapeScale::length, 0.001, 0.05, true, true}, {}}},
     40,
     &effect_kinds::one_sided_spring<S>::grid,
     0,
     false,
     0b111,
     {S(-0.6), S(-1), S(0)},
     {2.0, 0, 0, 0},
     {-2.0, 0, 0, 0},
     true},
    {EffectKind::position_ripple,
     "position_ripple",
     1,
     {"period", nullptr, nullptr},
     2,
     {"a_sin", "a_cos", nullptr, nullptr},
     false,
     &effect_kinds::position_ripple<S>::columns,
     &effect_kinds::position_ripple<S>::derivative,
     &effect_kinds::position_ripple<S>::check,
     &effect_kinds::position_ripple<S>::plausible,
     1,
     {{{0, ShapeScale::length, 1.0 / 200, 0.5, true}, {}, {}}},
     120,
     &effect_kinds::position_ripple<S>::grid,
     0,
     true,
     0b1,
     {S(0.3), S(0), S(0)},
     {1.0, -0.5, 0, 0},
     {0, 0, 0, 0},
     false},
    {EffectKind::offset,
     "offset",
     0,
     {nullptr, nullptr, nullptr},
     1,
     {"a", nullptr, nullptr, nullptr},
     false,
     &effect_kinds::offset<S>::columns,
     nullptr,
     &detail::no_check<S>,
     &effect_kinds::offset<S>::plausible,
     0,
     {{{}, {}, {}}},
     1,
     &detail::single_point<S>,
     -1,
     false,
     0,
     {S(0), S(0), S(0)},
     {-0.2, 0, 0, 0},
     {0, 0, 0, 0},
     false},
    {EffectKind::configuration_dependent_inertia,
     "configuration_dependent_inertia",
     0,
     {nullptr, nullptr, nullptr},
     2,
     {"J_cos", "J_sin", nullptr, nullptr},
     false,
     &effect_kinds::configuration_dependent_inertia<S>::columns,
     nullptr,
     &detail::no_check<S>,
     &effect_kinds::configuration_dependent_inertia<S>::plausible,
     0,
     {{{}, {}, {}}},
     1,
     &detail::single_point<S>,
     -1,
     false,
     0,
     {S(0), S(0), S(0)},
     {0.3, -0.4, 0, 0},
     {0.9, 0.6, 0, 0},
     true},
    {EffectKind::hysteresis,
     "hysteresis",
     1,
     {"q_c", nullptr, nullptr},
     1,
     {"a", nullptr, nullptr, nullptr},
     true,
     &effect_kinds::hysteresis<S>::columns,
     nullptr,
     &effect_kinds::hysteresis<S>::check,
     &effect_kinds::hysteresis<S>::plausible,
     1,
     {{{0, ShapeScale::length, 0.002, 0.1, true}, {}, {}}},
     12,
     &effect_kinds::hysteresis<S>::grid,
     0,
     true,
     0b1,
     {S(0.05), S(0), S(0)},
     {0.4, 0, 0, 0},
     {-0.4, 0, 0, 0},
     true},
    {EffectKind::linear_spring,
     "linear_spring",
     1,
     {"q0", nullptr, nullptr},
     1,
     {"k", nullptr, nullptr, nullptr},
     false,
     &effect_kinds::linear_spring<S>::columns,
     nullptr,
     &detail::no_check<S>,
     &effect_kinds::linear_spring<S>::plausible,
     0,
     {{{}, {}, {}}},
     1,
     &effect_kinds::linear_spring<S>::grid,
     -1,
     false,
     0,
     {S(0.1), S(0), S(0)},
     {1.5, 0, 0, 0},
     {-1.5, 0, 0, 0},
     true},
    {EffectKind::cubic_stiffness,
     "cubic_stiffness",
     1,
     {"q0", nullptr, nullptr},
     2,
     {"k1", "k3", nullptr, nullptr},
     false,
     &effect_kinds::cubic_stiffness<S>::columns,
     &effect_kinds::cubic_stiffness<S>::derivative,
     &detail::no_check<S>,
     &effect_kinds::cubic_stiffness<S>::plausible,
     1,
     {{{0, ShapeScale::position, 0.1, 0.9, false}, {}, {}}},
     9,
     &effect_kinds::cubic_stiffness<S>::grid,
     0,
     false,
     0b1,
     {S(0.1), S(0), S(0)},
     {2.0, -0.4, 0, 0},
     {2.0, -1.0, 0, 0},
     true},
    {EffectKind::velocity_squared_drag,
     "velocity_squared_drag",
     0,
     {nullptr, nullptr, nullptr},
     1,
     {"c_d", nullptr, nullptr, nullptr},
     false,
     &effect_kinds::velocity_squared_drag<S>::columns,
     nullptr,
     &detail::no_check<S>,
     &effect_kinds::velocity_squared_drag<S>::plausible,
     0,
     {{{}, {}, {}}},
     1,
     &detail::single_point<S>,
     -1,
     false,
     0,
     {S(0), S(0), S(0)},
     {0.05, 0, 0, 0},
     {-0.05, 0, 0, 0},
     true},
    {EffectKind::time_shift,
     "time_shift",
     1,
     {"sample_time", nullptr, nullptr},
     1,
     {"M_tau", nullptr, nullptr, nullptr},
     true,
     &effect_kinds::time_shift<S>::columns,
     nullptr,
     &effect_kinds::time_shift<S>::check,
     &effect_kinds::time_shift<S>::plausible,
     0,
     {{{}, {}, {}}},
     1,
     &effect_kinds::time_shift<S>::grid,
     -1,
     false,
     0,
     {S(0.002), S(0), S(0)},
     {0.006, 0, 0, 0},
     {0.2, 0, 0, 0},
     true},
}};

namespace detail {
template <class S>
constexpr bool table_in_enum_order() {
  for (int i = 0; i < kEffectKinds; ++i)
    if (kBuiltinEffects<S>[std::size_t(i)].kind != static_cast<EffectKind>(i)) return false;
  return true;
}
static_assert(table_in_enum_order<double>(), "kBuiltinEffects must list the built-in kinds in EffectKind order");
static_assert(static_cast<int>(EffectKind::user) == kEffectKinds, "EffectKind::user must follow the built-in kinds");

// The columns of built-in kind k: a chain of compares on constant function pointers, which the
// compiler inlines (no indirect call per sample).
template <class S, int I = 0>
inline void builtin_columns(int k, S q, S qd, S qdd, const EffectParams<S>& p, EffectState<S>& st, S* out) noexcept {
  if constexpr (I < kEffectKinds) {
    if (k == I) {
      constexpr auto f = kBuiltinEffects<S>[std::size_t(I)].columns;
      f(q, qd, qdd, p, st, out);
      return;
    }
    builtin_columns<S, I + 1>(k, q, qd, qdd, p, st, out);
  }
}
}  // namespace detail

// The descriptor of built-in kind k (not `user`).
template <class S = double>
const EffectDescriptor<S>& builtin_effect(EffectKind k) {
  if (k == EffectKind::user) PGNN_THROW("builtin_effect: 'user' is not a built-in kind");
  return kBuiltinEffects<S>[static_cast<std::size_t>(k)];
}

inline const char* effect_name(EffectKind k) noexcept {
  return k == EffectKind::user ? "user" : kBuiltinEffects<double>[static_cast<std::size_t>(k)].name;
}

// "a, b, c": the built-in names, for messages.
inline std::string builtin_effect_names_text() {
  std::string s;
  for (const auto& d : kBuiltinEffects<double>) s += (s.empty() ? "" : ", ") + std::string(d.name);
  return s;
}

inline EffectKind effect_kind_from_name(const std::string& name) {
  for (const auto& d : kBuiltinEffects<double>)
    if (name == d.name) return d.kind;
  PGNN_THROW("unknown effect '" + name + "' (expected one of " + builtin_effect_names_text() + ")");
}

// Names of the nonlinear (fixed) parameters p[0..] of each kind, as saved in model files.
inline std::vector<std::string> effect_parameter_names(EffectKind k) {
  if (k == EffectKind::user) return {};
  const auto& d = kBuiltinEffects<double>[static_cast<std::size_t>(k)];
  return std::vector<std::string>(d.parameter_names.begin(), d.parameter_names.begin() + d.num_parameters);
}

// A parameter added to a kind after model files were written: absent from such a file, it takes
// the value that reproduces the kind as it was (the one-sided spring's onset width w: 0, the hinge).
inline bool effect_parameter_defaults_to_zero(EffectKind k, int i) noexcept {
  return k == EffectKind::one_sided_spring && i == 2;
}

// Whether every column of `inner` lies in the span of `outer`'s columns (with the model's offset)
// at every parameter value: a cubic stiffness contains a linear spring. Discovery drops an effect
// named earlier when a later one that contains it takes its part.
inline bool effect_contains(EffectKind outer, EffectKind inner) noexcept {
  return outer == EffectKind::cubic_stiffness && inner == EffectKind::linear_spring;
}

// Whether two kinds describe the same physical term, so that a model holds at most one of them:
// the springs (linear, one-sided, cubic) are each a form of the one position-dependent
// conservative force. Discovery drops an earlier one when a later one takes its part.
inline bool effect_same_term(EffectKind a, EffectKind b) noexcept {
  const auto spring = [](EffectKind k) {
    return k == EffectKind::linear_spring || k == EffectKind::one_sided_spring || k == EffectKind::cubic_stiffness;
  };
  return effect_contains(a, b) || (spring(a) && spring(b));
}

inline int effect_columns(EffectKind k) noexcept {
  return k == EffectKind::user ? 0 : kBuiltinEffects<double>[static_cast<std::size_t>(k)].num_columns;
}

inline std::vector<std::string> effect_amplitude_names(EffectKind k) {
  if (k == EffectKind::user) return {};
  const auto& d = kBuiltinEffects<double>[static_cast<std::size_t>(k)];
  return std::vector<std::string>(d.amplitude_names.begin(), d.amplitude_names.begin() + d.num_columns);
}

// A user-defined effect kind. `columns` writes the effect's regressor columns at one sample, in
// time order, and may keep state in `st`. It runs on the real-time path: it must not allocate,
// throw or lock. `check` (optional) returns why parameters p are invalid, or "" when they are fine;
// `plausible` (optional) is the kind's plausibility rule, as EffectDescriptor::plausible; `shape`
// lists the parameters that may be refined after adding.
template <class S>
struct UserEffect {
  using Params = EffectParams<S>;
  using Columns = std::function<void(S q, S qd, S qdd, const Params& p, EffectState<S>& st, S* out)>;
  std::string name;                          // not a built-in name; used in reports and model files
  std::vector<std::string> parameter_names;  // meaning of p[0..], at most kMaxEffectParameters
  std::vector<std::string> amplitude_names;  // one per column, 1..kMaxEffectColumns
  Columns columns;
  std::function<std::string(const Params& p)> check;
  // Defaulted, so a definition written {name, parameters, amplitudes, columns, check} stays valid.
  std::function<std::string(const Params& p, const S* a, const PhysicalContext& ctx)> plausible{};
  std::vector<ShapeParameter> shape{};

  // Throws pgnn::Error naming what is wrong with the definition.
  void validate_definition() const {
    const std::string w = "user effect '" + name + "': ";
    if (name.empty()) PGNN_THROW("user effect: needs a name");
    for (const auto& d : kBuiltinEffects<double>)
      if (name == d.name) PGNN_THROW(w + "the name is a built-in effect's");
    if (name == "user") PGNN_THROW(w + "the name 'user' is reserved");
    if (parameter_names.size() > std::size_t(kMaxEffectParameters))
      PGNN_THROW(w + "at most " + std::to_string(kMaxEffectParameters) + " nonlinear parameters");
    if (amplitude_names.empty() || amplitude_names.size() > std::size_t(kMaxEffectColumns))
      PGNN_THROW(w + "needs 1 to " + std::to_string(kMaxEffectColumns) + " columns (amplitude names)");
    for (std::size_t i = 0; i < amplitude_names.size(); ++i)
      for (std::size_t j = 0; j < i; ++j)
        if (amplitude_names[i] == amplitude_names[j]) PGNN_THROW(w + "duplicate amplitude name '" + amplitude_names[i] + "'");
    for (std::size_t i = 0; i < parameter_names.size(); ++i)
      for (std::size_t j = 0; j < i; ++j)
        if (parameter_names[i] == parameter_names[j]) PGNN_THROW(w + "duplicate parameter name '" + parameter_names[i] + "'");
    for (const auto& s : shape)
      if (s.index < 0 || s.index >= int(parameter_names.size()))
        PGNN_THROW(w + "a shape parameter's index is beyond its parameters");
    if (!columns) PGNN_THROW(w + "needs a column function");
  }
};

template <class S>
struct Effect {
  EffectKind kind = EffectKind::offset;
  EffectParams<S> p{};                        // nonlinear parameters, meaning per kind (see EffectKind)
  std::shared_ptr<const UserEffect<S>> user;  // the definition, when kind == EffectKind::user

  bool is_user() const noexcept { return kind == EffectKind::user; }
  int columns() const noexcept { return is_user() ? (user ? int(user->amplitude_names.size()) : 0) : effect_columns(kind); }
  std::string name() const { return is_user() ? (user ? user->name : "user") : effect_name(kind); }
  std::vector<std::string> parameter_names() const {
    return is_user() ? (user ? user->parameter_names : std::vector<std::string>{}) : effect_parameter_names(kind);
  }
  std::vector<std::string> amplitude_names() const {
    return is_user() ? (user ? user->amplitude_names : std::vector<std::string>{}) : effect_amplitude_names(kind);
  }
  // The parameters that may be refined after adding, with their bounds.
  std::vector<ShapeParameter> shape_parameters() const {
    if (is_user()) return user ? user->shape : std::vector<ShapeParameter>{};
    const auto& d = kBuiltinEffects<S>[static_cast<std::size_t>(kind)];
    return std::vector<ShapeParameter>(d.shape.begin(), d.shape.begin() + d.num_shape);
  }

  // Regressor columns at one sample; advances the term's state. Never allocates or throws.
  void eval(S q, S qd, S qdd, EffectState<S>& st, S* out) const noexcept {
    if (is_user()) user->columns(q, qd, qdd, p, st, out);
    else detail::builtin_columns<S>(static_cast<int>(kind), q, qd, qdd, p, st, out);
  }

  // d columns / d p[i] at one sample into out[0..columns()); false where not defined (user and
  // stateful kinds, settings).
  bool column_derivative(S q, S qd, S qdd, int i, S* out) const noexcept {
    if (is_user()) return false;
    const auto& d = kBuiltinEffects<S>[static_cast<std::size_t>(kind)];
    if (!d.derivative || i < 0 || i >= d.num_parameters) return false;
    bool shape = false;
    for (int s = 0; s < d.num_shape; ++s) shape = shape || d.shape[std::size_t(s)].index == i;
    if (!shape) return false;
    d.derivative(q, qd, qdd, p, i, out);
    return true;
  }

  // Plausibility of fitted amplitudes a[0..columns()) given the rest of the model (ctx): "" or,
  // in plain words, why this is not the named physics. A user kind without a rule is plausible.
  std::string plausible(const S* a, const PhysicalContext& ctx = {}) const {
    if (is_user()) return user && user->plausible ? user->plausible(p, a, ctx) : std::string();
    return kBuiltinEffects<S>[static_cast<std::size_t>(kind)].plausible(p, a, ctx);
  }

  // Checks the parameters once, off the real-time path.
  void validate(const std::string& where) const {
    if (is_user()) {
      if (!user) PGNN_THROW(where + ": a user effect needs its definition (Effect::user)");
      user->validate_definition();
    } else if (user) {
      PGNN_THROW(where + ": effect '" + name() + "' is built in but carries a user definition");
    } else if (static_cast<int>(kind) < 0 || static_cast<int>(kind) > kEffectKinds) {
      PGNN_THROW(where + ": not an effect kind");
    }
    if (!is_user()) {
      const std::string why = kBuiltinEffects<S>[static_cast<std::size_t>(kind)].check(p);
      if (!why.empty()) PGNN_THROW(where + ": effect '" + name() + "' " + why);
    }
    for (auto v : p)
      if (!std::isfinite(static_cast<double>(v))) PGNN_THROW(where + ": effect '" + name() + "' has a non-finite parameter");
    if (is_user() && user->check) {
      const std::string why = user->check(p);
      if (!why.empty()) PGNN_THROW(where + ": effect '" + name() + "': " + why);
    }
  }
};

// A built-in effect of kind k with parameters p (checked).
template <class S>
Effect<S> make_effect(EffectKind k, EffectParams<S> p = {}) {
  if (k == EffectKind::user) PGNN_THROW("make_effect: a user effect needs its definition (make_user_effect)");
  Effect<S> e;
  e.kind = k;
  e.p = p;
  e.validate("make_effect");
  return e;
}

// An effect of a user-defined kind with parameters p (unused entries are zero).
template <class S>
Effect<S> make_user_effect(std::shared_ptr<const UserEffect<S>> def, EffectParams<S> p = {}) {
  if (!def) PGNN_THROW("make_user_effect: no definition");
  def->validate_definition();
  Effect<S> e;
  e.kind = EffectKind::user;
  e.p = p;
  e.user = std::move(def);
  return e;
}

}  // namespace pgnn
