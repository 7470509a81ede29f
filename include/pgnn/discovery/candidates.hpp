#pragma once
// The candidate library of the discovery workflow: physically named effects, each a regressor
// with linear amplitude(s) and, where needed, nonlinear parameters searched over a grid that is
// derived from the data range. Built-in candidates map to an EffectKind; user candidates made from
// a UserEffect definition (user_candidate(def, grid)) map to EffectKind::user. Both are added to
// an AugmentedModel when found and saved in model files. A candidate made from a bare column
// generator (the other user_candidate overload) is searched and reported only: it has no per-sample
// form a model could evaluate, so the discovery loop stops after naming it.
#include <algorithm>
#include <array>
#include <cmath>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "../error.hpp"
#include "../models/effects.hpp"
#include "../types.hpp"

namespace pgnn::discovery {

template <class S>
using ParamPoint = std::array<S, 3>;

template <class S>
struct Candidate {
  std::string name;                        // reported name (built-in: effect_name(kind))
  std::optional<EffectKind> kind;          // effect kind (user: see `user`); empty: report-only
  std::shared_ptr<const UserEffect<S>> user;  // the definition of a user effect kind
  int columns = 1;                         // number of linear amplitudes
  std::vector<std::string> parameter_names;  // names of p[0..] (nonlinear parameters)
  std::vector<std::string> amplitude_names;
  std::vector<ParamPoint<S>> grid;         // parameter points searched (at least one)
  int refine_index = -1;                   // p[refine_index] is refined by golden section (-1: none)
  bool refine_log = false;                 // refine on a log scale (positive parameters)
  std::vector<int> report_parameters;      // which p[] are reported (the others are settings)
  // N x columns regressor of a time-ordered record at parameter point p.
  std::function<MatrixX<S>(const Motion<S>&, const ParamPoint<S>&)> generate;

  bool addable() const noexcept { return kind.has_value(); }
  Effect<S> effect(const ParamPoint<S>& p) const {
    if (!kind) PGNN_THROW("candidate '" + name + "' is a bare column generator and cannot be added to a model");
    if (*kind == EffectKind::user) return make_user_effect(user, p);
    Effect<S> e;
    e.kind = *kind;
    e.p = p;
    return e;
  }
};

// Columns of a built-in effect over a record, in time order (hysteresis carries state).
template <class S>
MatrixX<S> effect_regressor(const Effect<S>& e, const Motion<S>& m) {
  MatrixX<S> C(m.size(), e.columns());
  EffectState<S> st;
  S buf[kMaxEffectColumns];
  for (Index k = 0; k < m.size(); ++k) {
    e.eval(m.q(k), m.qd(k), m.qdd(k), st, buf);
    for (int j = 0; j < e.columns(); ++j) C(k, j) = buf[j];
  }
  return C;
}

template <class S>
Candidate<S> builtin_candidate(EffectKind k, std::vector<ParamPoint<S>> grid, int refine_index = -1, bool refine_log = false,
                               std::vector<int> report = {}) {
  Candidate<S> c;
  c.name = effect_name(k);
  c.kind = k;
  c.columns = effect_columns(k);
  c.parameter_names = effect_parameter_names(k);
  c.amplitude_names = effect_amplitude_names(k);
  c.grid = grid.empty() ? std::vector<ParamPoint<S>>{ParamPoint<S>{}} : std::move(grid);
  c.refine_index = refine_index;
  c.refine_log = refine_log;
  c.report_parameters = std::move(report);
  c.generate = [k](const Motion<S>& m, const ParamPoint<S>& p) {
    Effect<S> e;
    e.kind = k;
    e.p = p;
    return effect_regressor(e, m);
  };
  return c;
}

// A user effect kind as a candidate: searched over `grid` (p[refine_index] then refined by golden
// section, on a log scale if refine_log), and added to the model when found.
template <class S>
Candidate<S> user_candidate(std::shared_ptr<const UserEffect<S>> def, std::vector<ParamPoint<S>> grid = {}, int refine_index = -1,
                            bool refine_log = false) {
  if (!def) PGNN_THROW("user_candidate: no definition");
  def->validate_definition();
  const int np = int(def->parameter_names.size());
  if (refine_index >= np) PGNN_THROW("user_candidate '" + def->name + "': refine_index beyond its parameters");
  Candidate<S> c;
  c.name = def->name;
  c.kind = EffectKind::user;
  c.user = def;
  c.columns = int(def->amplitude_names.size());
  c.parameter_names = def->parameter_names;
  c.amplitude_names = def->amplitude_names;
  c.grid = grid.empty() ? std::vector<ParamPoint<S>>{ParamPoint<S>{}} : std::move(grid);
  for (const auto& p : c.grid) make_user_effect(def, p).validate("user_candidate '" + def->name + "' grid");
  c.refine_index = refine_index;
  c.refine_log = refine_log;
  for (int i = 0; i < np; ++i) c.report_parameters.push_back(i);
  c.generate = [def](const Motion<S>& m, const ParamPoint<S>& p) { return effect_regressor(make_user_effect(def, p), m); };
  return c;
}

// A report-only user candidate: name, number of columns, parameter names, grid and a generator of
// the whole record's columns.
template <class S>
Candidate<S> user_candidate(std::string name, int columns, std::vector<std::string> parameter_names,
                            std::vector<ParamPoint<S>> grid,
                            std::function<MatrixX<S>(const Motion<S>&, const ParamPoint<S>&)> generate) {
  if (columns < 1) PGNN_THROW("user_candidate '" + name + "': needs at least one column");
  if (!generate) PGNN_THROW("user_candidate '" + name + "': needs a column generator");
  Candidate<S> c;
  c.name = std::move(name);
  c.columns = columns;
  c.parameter_names = std::move(parameter_names);
  for (int j = 0; j < columns; ++j) c.amplitude_names.push_back(columns == 1 ? "a" : "a" + std::to_string(j));
  c.grid = grid.empty() ? std::vector<ParamPoint<S>>{ParamPoint<S>{}} : std::move(grid);
  for (int i = 0; i < int(c.parameter_names.size()); ++i) c.report_parameters.push_back(i);
  c.generate = std::move(generate);
  return c;
}

struct CandidateOptions {
  int spring_grid = 40;        // onset positions per side (quantiles of q)
  int ripple_grid = 120;       // periods, log-spaced
  int stribeck_grid = 12;      // Stribeck velocities, log-spaced
  int hysteresis_grid = 12;    // Dahl lengths, log-spaced
  int psi_grid = 24;           // phases of the configuration-dependent friction
  double v_eps = -1;           // smoothing of the sign; < 0: 0.1 % of max |qd|
  std::vector<EffectKind> kinds{EffectKind::coulomb_friction, EffectKind::stribeck_friction,
                                EffectKind::asymmetric_friction, EffectKind::configuration_dependent_friction,
                                EffectKind::one_sided_spring, EffectKind::position_ripple, EffectKind::offset,
                                EffectKind::configuration_dependent_inertia, EffectKind::hysteresis};
};

namespace detail {
template <class S>
std::vector<S> logspace(S lo, S hi, int n) {
  std::vector<S> v;
  for (int i = 0; i < n; ++i) v.push_back(lo * std::pow(hi / lo, n > 1 ? S(i) / S(n - 1) : S(0)));
  return v;
}
template <class S>
S quantile(std::vector<S> v, double f) {
  if (v.empty()) return S(0);
  std::sort(v.begin(), v.end());
  const double x = f * double(v.size() - 1);
  const std::size_t i = std::size_t(x);
  const double t = x - double(i);
  return i + 1 < v.size() ? S((1 - t) * double(v[i]) + t * double(v[i + 1])) : v[i];
}
}  // namespace detail

// The built-in library with grids derived from the record's ranges of q and qd.
template <class S>
std::vector<Candidate<S>> default_candidates(const Motion<S>& m, const CandidateOptions& o = {}) {
  if (m.size() < 10) PGNN_THROW("default_candidates: need at least 10 samples");
  const S vmax = m.qd.cwiseAbs().maxCoeff();
  const S qlo = m.q.minCoeff(), qhi = m.q.maxCoeff(), range = qhi - qlo;
  if (!(vmax > S(0)) || !(range > S(0))) PGNN_THROW("default_candidates: the record does not move");
  const S veps = o.v_eps >= 0 ? S(o.v_eps) : S(0.001) * vmax;
  const S pi = S(3.14159265358979323846);
  std::vector<Candidate<S>> out;
  std::vector<S> qs(m.q.data(), m.q.data() + m.size());
  for (EffectKind k : o.kinds) {
    std::vector<ParamPoint<S>> g;
    switch (k) {
      case EffectKind::coulomb_friction:
        out.push_back(builtin_candidate<S>(k, {{veps, 0, 0}}));
        break;
      case EffectKind::stribeck_friction:
        // Low-speed effect: v_s up to 20 % of the top speed, so it stays distinct from Coulomb.
        for (S vs : detail::logspace<S>(S(0.004) * vmax, S(0.2) * vmax, o.stribeck_grid)) g.push_back({vs, veps, 0});
        out.push_back(builtin_candidate<S>(k, g, 0, true, {0}));
        break;
      case EffectKind::asymmetric_friction:
        out.push_back(builtin_candidate<S>(k, {{veps, 0, 0}}));
        break;
      case EffectKind::configuration_dependent_friction:
        for (int form = 0; form < 2; ++form)
          for (int i = 0; i < o.psi_grid; ++i) g.push_back({veps, S(form), -pi / 2 + pi * S(i) / S(o.psi_grid)});
        out.push_back(builtin_candidate<S>(k, g, 2, false, {1, 2}));
        break;
      case EffectKind::one_sided_spring:
        for (int side : {-1, 1})
          for (int i = 0; i < o.spring_grid; ++i)
            g.push_back({detail::quantile(qs, 0.03 + 0.94 * double(i) / double(o.spring_grid - 1)), S(side), 0});
        out.push_back(builtin_candidate<S>(k, g, 0, false, {0, 1}));
        break;
      case EffectKind::position_ripple:
        for (S P : detail::logspace<S>(range / S(200), range / S(2), o.ripple_grid)) g.push_back({P, 0, 0});
        out.push_back(builtin_candidate<S>(k, g, 0, true, {0}));
        break;
      case EffectKind::offset: out.push_back(builtin_candidate<S>(k, {})); break;
      case EffectKind::configuration_dependent_inertia: out.push_back(builtin_candidate<S>(k, {})); break;
      case EffectKind::hysteresis:
        for (S qc : detail::logspace<S>(range * S(0.002), range * S(0.1), o.hysteresis_grid)) g.push_back({qc, 0, 0});
        out.push_back(builtin_candidate<S>(k, g, 0, true, {0}));
        break;
      case EffectKind::user:
        PGNN_THROW("default_candidates: 'user' is not a built-in kind (pass user candidates as extra candidates)");
    }
  }
  return out;
}

}  // namespace pgnn::discovery
