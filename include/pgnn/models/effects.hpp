#pragma once
// Named physical effect terms that augment a physical model. Each term contributes one or two
// regressor columns with linear amplitudes; its nonlinear parameters are fixed once chosen.
// Terms may carry state (hysteresis), so records are evaluated in time order. Besides the
// built-in kinds, an effect can be a user-defined kind (UserEffect): a named column function that
// is evaluated, fitted and saved like the built-ins (model files store it by name and parameters
// and rebind it on load through an EffectRegistry, see effect_registry.hpp).
#include <array>
#include <cmath>
#include <functional>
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
  one_sided_spring,                  // side<0: min(q-q0,0); side>0: max(q-q0,0); p = [q0, side]
  position_ripple,                   // [sin(2 pi q/P), cos(2 pi q/P)];      p = [P]
  offset,                            // 1
  configuration_dependent_inertia,   // [qdd cos q, qdd sin q]
  hysteresis,                        // Dahl state z, dz/dq = (sgn(dq) - z)/q_c; p = [q_c]
  user,                              // a UserEffect: columns, parameter names from its definition
};

inline constexpr int kEffectKinds = 9;         // built-in kinds (user excluded)
inline constexpr int kMaxEffectColumns = 4;    // columns of one effect (built-ins use at most 2)
inline constexpr int kMaxEffectParameters = 3;  // nonlinear parameters p[0..2] of one effect

inline const char* effect_name(EffectKind k) noexcept {
  switch (k) {
    case EffectKind::coulomb_friction: return "coulomb_friction";
    case EffectKind::stribeck_friction: return "stribeck_friction";
    case EffectKind::asymmetric_friction: return "asymmetric_friction";
    case EffectKind::configuration_dependent_friction: return "configuration_dependent_friction";
    case EffectKind::one_sided_spring: return "one_sided_spring";
    case EffectKind::position_ripple: return "position_ripple";
    case EffectKind::offset: return "offset";
    case EffectKind::configuration_dependent_inertia: return "configuration_dependent_inertia";
    case EffectKind::hysteresis: return "hysteresis";
    case EffectKind::user: return "user";
  }
  return "unknown";
}

inline EffectKind effect_kind_from_name(const std::string& name) {
  for (int i = 0; i < kEffectKinds; ++i)
    if (name == effect_name(static_cast<EffectKind>(i))) return static_cast<EffectKind>(i);
  PGNN_THROW("unknown effect '" + name + "' (expected one of coulomb_friction, stribeck_friction, "
              "asymmetric_friction, configuration_dependent_friction, one_sided_spring, position_ripple, "
              "offset, configuration_dependent_inertia, hysteresis)");
}

// Names of the nonlinear (fixed) parameters p[0..] of each kind, as saved in model files.
inline std::vector<std::string> effect_parameter_names(EffectKind k) {
  switch (k) {
    case EffectKind::coulomb_friction: return {"v_eps"};
    case EffectKind::stribeck_friction: return {"v_s", "v_eps"};
    case EffectKind::asymmetric_friction: return {"v_eps"};
    case EffectKind::configuration_dependent_friction: return {"v_eps", "form", "psi"};
    case EffectKind::one_sided_spring: return {"q0", "side"};
    case EffectKind::position_ripple: return {"period"};
    case EffectKind::offset: return {};
    case EffectKind::configuration_dependent_inertia: return {};
    case EffectKind::hysteresis: return {"q_c"};
    case EffectKind::user: return {};
  }
  return {};
}

inline int effect_columns(EffectKind k) noexcept {
  switch (k) {
    case EffectKind::asymmetric_friction:
    case EffectKind::position_ripple:
    case EffectKind::configuration_dependent_inertia: return 2;
    default: return 1;
  }
}

inline std::vector<std::string> effect_amplitude_names(EffectKind k) {
  switch (k) {
    case EffectKind::asymmetric_friction: return {"dFv", "dFc"};
    case EffectKind::position_ripple: return {"a_sin", "a_cos"};
    case EffectKind::configuration_dependent_inertia: return {"J_cos", "J_sin"};
    case EffectKind::one_sided_spring: return {"k"};
    default: return {"a"};
  }
}

template <class S>
struct EffectState {
  S q_prev = S(0);
  S z = S(0);
  bool started = false;
  std::array<S, 4> x{};  // free state for user effects (zero at reset)
};

// A user-defined effect kind. `columns` writes the effect's regressor columns at one sample, in
// time order, and may keep state in `st`. It runs on the real-time path: it must not allocate,
// throw or lock. `check` (optional) returns why parameters p are invalid, or "" when they are fine.
template <class S>
struct UserEffect {
  using Params = std::array<S, kMaxEffectParameters>;
  using Columns = std::function<void(S q, S qd, S qdd, const Params& p, EffectState<S>& st, S* out)>;
  std::string name;                          // not a built-in name; used in reports and model files
  std::vector<std::string> parameter_names;  // meaning of p[0..], at most kMaxEffectParameters
  std::vector<std::string> amplitude_names;  // one per column, 1..kMaxEffectColumns
  Columns columns;
  std::function<std::string(const Params& p)> check;

  // Throws pgnn::Error naming what is wrong with the definition.
  void validate_definition() const {
    const std::string w = "user effect '" + name + "': ";
    if (name.empty()) PGNN_THROW("user effect: needs a name");
    for (int i = 0; i < kEffectKinds; ++i)
      if (name == effect_name(static_cast<EffectKind>(i))) PGNN_THROW(w + "the name is a built-in effect's");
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
    if (!columns) PGNN_THROW(w + "needs a column function");
  }
};

template <class S>
struct Effect {
  EffectKind kind = EffectKind::offset;
  std::array<S, kMaxEffectParameters> p{};  // nonlinear parameters, meaning per kind (see EffectKind)
  std::shared_ptr<const UserEffect<S>> user;  // the definition, when kind == EffectKind::user

  int columns() const noexcept {
    return kind == EffectKind::user ? (user ? int(user->amplitude_names.size()) : 0) : effect_columns(kind);
  }
  std::string name() const { return kind == EffectKind::user ? (user ? user->name : "user") : effect_name(kind); }
  std::vector<std::string> parameter_names() const {
    return kind == EffectKind::user ? (user ? user->parameter_names : std::vector<std::string>{}) : effect_parameter_names(kind);
  }
  std::vector<std::string> amplitude_names() const {
    return kind == EffectKind::user ? (user ? user->amplitude_names : std::vector<std::string>{}) : effect_amplitude_names(kind);
  }

  // Regressor columns at one sample; advances the term's state. Never allocates or throws.
  void eval(S q, S qd, S qdd, EffectState<S>& st, S* out) const noexcept {
    switch (kind) {
      case EffectKind::coulomb_friction: out[0] = smooth_sign(qd, p[0]); break;
      case EffectKind::stribeck_friction: {
        const S r = qd / p[0];
        out[0] = smooth_sign(qd, p[1]) * std::exp(-r * r);
        break;
      }
      case EffectKind::asymmetric_friction:
        out[0] = std::abs(qd);
        out[1] = std::abs(smooth_sign(qd, p[0]));
        break;
      case EffectKind::configuration_dependent_friction: {
        const S c = std::cos(q - p[2]);
        out[0] = smooth_sign(qd, p[0]) * (p[1] == S(0) ? std::abs(c) : c);
        break;
      }
      case EffectKind::one_sided_spring: {
        const S dq = q - p[0];
        out[0] = p[1] < S(0) ? (dq < S(0) ? dq : S(0)) : (dq > S(0) ? dq : S(0));
        break;
      }
      case EffectKind::position_ripple: {
        const S w = S(2) * S(3.14159265358979323846) * q / p[0];
        out[0] = std::sin(w);
        out[1] = std::cos(w);
        break;
      }
      case EffectKind::offset: out[0] = S(1); break;
      case EffectKind::configuration_dependent_inertia:
        out[0] = qdd * std::cos(q);
        out[1] = qdd * std::sin(q);
        break;
      case EffectKind::hysteresis: {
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
        break;
      }
      case EffectKind::user: user->columns(q, qd, qdd, p, st, out); break;
    }
  }

  // Checks the parameters once, off the real-time path.
  void validate(const std::string& where) const {
    auto need_pos = [&](int i) {
      if (!(p[static_cast<std::size_t>(i)] > S(0)) || !std::isfinite(static_cast<double>(p[static_cast<std::size_t>(i)])))
        PGNN_THROW(where + ": effect '" + name() + "' parameter '" + effect_parameter_names(kind)[static_cast<std::size_t>(i)] +
                    "' must be a positive finite number");
    };
    if (kind == EffectKind::user) {
      if (!user) PGNN_THROW(where + ": a user effect needs its definition (Effect::user)");
      user->validate_definition();
    } else if (user) {
      PGNN_THROW(where + ": effect '" + name() + "' is built in but carries a user definition");
    }
    switch (kind) {
      case EffectKind::stribeck_friction: need_pos(0); break;
      case EffectKind::position_ripple: need_pos(0); break;
      case EffectKind::hysteresis: need_pos(0); break;
      case EffectKind::one_sided_spring:
        if (p[1] != S(-1) && p[1] != S(1))
          PGNN_THROW(where + ": effect 'one_sided_spring' parameter 'side' must be -1 or +1");
        break;
      case EffectKind::configuration_dependent_friction:
        if (p[1] != S(0) && p[1] != S(1))
          PGNN_THROW(where + ": effect 'configuration_dependent_friction' parameter 'form' must be 0 (|cos|) or 1 (cos)");
        break;
      default: break;
    }
    for (auto v : p)
      if (!std::isfinite(static_cast<double>(v))) PGNN_THROW(where + ": effect '" + name() + "' has a non-finite parameter");
    if (kind == EffectKind::user && user->check) {
      const std::string why = user->check(p);
      if (!why.empty()) PGNN_THROW(where + ": effect '" + name() + "': " + why);
    }
  }
};

// An effect of a user-defined kind with parameters p (unused entries are zero).
template <class S>
Effect<S> make_user_effect(std::shared_ptr<const UserEffect<S>> def, std::array<S, kMaxEffectParameters> p = {}) {
  if (!def) PGNN_THROW("make_user_effect: no definition");
  def->validate_definition();
  Effect<S> e;
  e.kind = EffectKind::user;
  e.p = p;
  e.user = std::move(def);
  return e;
}

}  // namespace pgnn
