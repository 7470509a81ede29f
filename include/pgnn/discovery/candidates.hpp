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
#include <utility>
#include <vector>

#include "../error.hpp"
#include "../models/effects.hpp"
#include "../types.hpp"

namespace pgnn::discovery {

template <class S>
using ParamPoint = std::array<S, 3>;

template <class S>
struct Candidate {
  std::string name;                           // reported name (built-in: effect_name(kind))
  std::optional<EffectKind> kind;             // effect kind (user: see `user`); empty: report-only
  std::shared_ptr<const UserEffect<S>> user;  // the definition of a user effect kind
  int columns = 1;                            // number of linear amplitudes
  std::vector<std::string> parameter_names;   // names of p[0..] (nonlinear parameters)
  std::vector<std::string> amplitude_names;
  std::vector<ParamPoint<S>> grid;     // parameter points searched (at least one)
  int refine_index = -1;               // p[refine_index] is refined by golden section (-1: none)
  bool refine_log = false;             // refine on a log scale (positive parameters)
  std::vector<int> report_parameters;  // which p[] are reported (the others are settings)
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

// Columns of an effect over a record, in time order; stateful terms restart at every record seam.
template <class S>
MatrixX<S> effect_regressor(const Effect<S>& e, const Motion<S>& m) {
  MatrixX<S> C(m.size(), e.columns());
  EffectState<S> st;
  S buf[kMaxEffectColumns];
  for (Index k = 0; k < m.size(); ++k) {
    if (k > 0 && m.starts_record(k)) st = EffectState<S>{};
    e.eval(m.q(k), m.qd(k), m.qdd(k), st, buf);
    for (int j = 0; j < e.columns(); ++j) C(k, j) = buf[j];
  }
  return C;
}

// A built-in kind as a candidate, searched over `grid` (empty: the kind's single default point);
// what is refined and reported comes from the kind's descriptor.
template <class S>
Candidate<S> builtin_candidate(EffectKind k, std::vector<ParamPoint<S>> grid = {}) {
  const EffectDescriptor<S>& d = builtin_effect<S>(k);
  Candidate<S> c;
  c.name = d.name;
  c.kind = k;
  c.columns = d.num_columns;
  c.parameter_names = effect_parameter_names(k);
  c.amplitude_names = effect_amplitude_names(k);
  c.grid = grid.empty() ? std::vector<ParamPoint<S>>{ParamPoint<S>{}} : std::move(grid);
  c.refine_index = d.refine_index;
  c.refine_log = d.refine_log;
  for (int i = 0; i < d.num_parameters; ++i)
    if (d.report_mask & (1 << i)) c.report_parameters.push_back(i);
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

inline std::vector<EffectKind> all_builtin_kinds() {
  std::vector<EffectKind> k;
  for (int i = 0; i < kEffectKinds; ++i) k.push_back(static_cast<EffectKind>(i));
  return k;
}

struct CandidateOptions {
  double v_eps = -1;        // smoothing of the sign; < 0: 0.1 % of max |qd|
  double sample_time = -1;  // [s] of the record (the time-shift column); <= 0: estimated from the record
  // Grid sizes per kind, overriding the descriptors' grid_points (n per searched dimension).
  std::vector<std::pair<EffectKind, int>> grid_points;
  std::vector<EffectKind> kinds = all_builtin_kinds();
};

namespace detail {
// The sample time of a record whose qd is the time derivative of q: least squares of the central
// difference of q on qd (seams skipped). Only scales the time-shift column's amplitude.
template <class S>
S estimate_sample_time(const Motion<S>& m) {
  double num = 0, den = 0;
  for (Index k = 1; k + 1 < m.size(); ++k) {
    if (m.starts_record(k) || m.starts_record(k + 1)) continue;
    const double v = double(m.qd(k));
    num += 0.5 * double(m.q(k + 1) - m.q(k - 1)) * v;
    den += v * v;
  }
  return den > 0 && num > 0 ? S(num / den) : S(1);
}
}  // namespace detail

// The built-in library with grids derived from the record's ranges of q and qd (each kind's
// descriptor says how).
template <class S>
std::vector<Candidate<S>> default_candidates(const Motion<S>& m, const CandidateOptions& o = {}) {
  if (m.size() < 10) PGNN_THROW("default_candidates: need at least 10 samples");
  EffectDataScale<S> d;
  d.vmax = m.qd.cwiseAbs().maxCoeff();
  d.q_lo = m.q.minCoeff();
  d.q_hi = m.q.maxCoeff();
  if (!(d.vmax > S(0)) || !(d.range() > S(0))) PGNN_THROW("default_candidates: the record does not move");
  d.v_eps = o.v_eps >= 0 ? S(o.v_eps) : S(0.001) * d.vmax;
  d.sample_time = o.sample_time > 0 ? S(o.sample_time) : detail::estimate_sample_time(m);
  d.q_sorted.assign(m.q.data(), m.q.data() + m.size());
  std::sort(d.q_sorted.begin(), d.q_sorted.end());
  std::vector<Candidate<S>> out;
  for (EffectKind k : o.kinds) {
    if (k == EffectKind::user)
      PGNN_THROW("default_candidates: 'user' is not a built-in kind (pass user candidates as extra candidates)");
    const EffectDescriptor<S>& desc = builtin_effect<S>(k);
    int n = desc.grid_points;
    for (const auto& g : o.grid_points)
      if (g.first == k) n = g.second;
    if (n < 1) PGNN_THROW("default_candidates: grid size of '" + std::string(desc.name) + "' must be at least 1");
    out.push_back(builtin_candidate<S>(k, desc.grid(d, n)));
  }
  return out;
}

}  // namespace pgnn::discovery
