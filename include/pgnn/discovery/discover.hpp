#pragma once
// The discovery loop: localise the gap, name the missing effect, add it, refit, repeat.
//
//   auto rep = discovery::discover(model, zeta0, m, u, split, opt);
//
// m, u: the whole time-ordered record; split.train / split.test: row indices (the held-out
// rows confirm every pick). Each step: residual on the training rows -> name_missing_effect ->
// if significant at the family-wise alpha, add the winner through AugmentedModel::add_effect,
// refit with fit_physical on the training rows, and confirm that the held-out residual drops
// significantly (one-sided block t-test on the per-sample reduction of the squared error), that it is
// physically plausible (plausibility.hpp; a ripple or a spring must also hold over its range) and
// that it removes a meaningful share of the residual beyond noise (parsimony). Before every search
// the shape parameters of the model (sign smoothing, Stribeck velocity, spring onset) are refined,
// so a second effect never patches the shape of the first; an effect made redundant by a later one
// of the same term is dropped, and two springs are replaced by one cubic where it does as well
// (drop_redundant, merge_springs). At the end, a named effect the others make unnecessary is
// dropped (backward_check) and one another kind does better is exchanged (exchange_check). A
// localised residual left at the end is reported as "not in the library" (library_gap.hpp). The
// loop stops at the first step where nothing is significant. Both gap views are reported: the equation error u - f_M and, when a
// loop simulator is given, the simulation error, which then also vetoes an addition that makes it clearly worse
// (DiscoveryOptions::simulation_worse).
#include <algorithm>
#include <cmath>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "../preprocess/observation.hpp"
#include "../fit/physical_fit.hpp"
#include "../metrics.hpp"
#include "../rows.hpp"
#include "../train/split.hpp"
#include "candidates.hpp"
#include "localisation.hpp"
#include "library_gap.hpp"
#include "naming.hpp"
#include "plausibility.hpp"

namespace pgnn::discovery {

// Discovery's training and held-out rows: make_split's interleaved split (train/split.hpp) with no
// validation part, split.test holding the held-out rows. The guard is wider than the trainer's
// (0.5 % of the record, at least 2 rows): held-out rows confirm each added effect, and correlated
// noise leaking across a boundary would make that confirmation optimistic.
inline Split interleaved_split(Index n, double heldout = 0.3, int segments = 10, Index guard = -1) {
  if (!(heldout > 0 && heldout < 1) || segments < 1) PGNN_THROW("interleaved_split: need 0 < heldout < 1 and segments >= 1");
  SplitOptions o;
  o.train = 1 - heldout, o.validation = 0, o.test = heldout;
  o.method = SplitMethod::interleaved, o.segments = segments;
  o.guard = guard >= 0 ? guard : std::max<Index>(2, n / 200);
  return make_split(n, o);
}

// Parallel filtering of the observations (preprocess/observation.hpp): when DiscoveryOptions::observation
// is set, the model and every candidate are evaluated on its full-rate motion and each column goes
// through its map before it is compared with u; the record's own motion m is then the filtered
// motion, used for localisation and for the candidates' parameter ranges. Only for models linear in
// their free parameters.
template <class S>
struct DiscoveryOptions {
  NamingOptions naming{};
  CandidateOptions candidates{};
  LocalisationOptions localisation{};
  std::vector<Candidate<S>> extra_candidates;  // user candidates (a report-only one stops the loop, see candidates.hpp)
  PhysicalFitOptions<S> fit{};                 // fit.fixed: indices of the initial model held fixed
  int max_effects = 6;
  double confirm_alpha = 0.01;      // held-out confirmation, one-sided
  bool refit_initial = true;        // fit the initial model on the training rows first
  ObservationMap<S> observation{};  // parallel filtering of model and candidate columns (optional)
  bool refine_shapes = true;        // refine shape parameters (sign smoothing, v_s, onsets) before each search
  double min_share = 0.2;           // parsimony: share of the residual beyond noise an effect must remove
  double partial_share = 0.5;       // below: a partial match; a run of them must remove this share of its start's excess
  double plausibility_se = 3;       // a physical bound is violated beyond this many standard errors
  double ripple_repeat = 0.5;       // a ripple's or linear spring's amplitude on each half of the range, relative to the other
  double spring_holds = 0.75;       // a one-sided spring's stiffness beyond its median deflection, relative to nearer
  double simulation_worse = 0.25;   // with a loop simulator: an addition raising its error by more than this share is not named
  double backward_alpha = 0.1;  // at the end, drop a named effect without which the family test's p exceeds this (0: no check)
  bool exchange = true;  // at the end, exchange a named effect for a kind that does better, or as well with fewer parameters
  GapOptions gap{};      // the "not in the library" analysis of the final residual
  // The reference motion of a closed-loop log, row for row with the record (empty: none). The loop
  // turns a force disturbance into motion, so a column built from the measured motion (a jerk
  // above all) can correlate with the residual where there is no effect; one built from the
  // reference cannot. An addition must then be confirmed on the held-out rows through it too.
  Motion<S> instrument{};
};

// The simulation view: RMS of (simulated - measured) position for a model and its parameters.
template <class Base>
using SimulationError = std::function<double(const AugmentedModel<Base>&, const VectorX<typename Base::Scalar>&)>;

template <class S>
struct FoundEffect {
  std::string name;
  std::optional<EffectKind> kind;
  ParamPoint<S> p{};
  std::vector<NamedValue> parameters;                    // reported nonlinear parameters with standard errors
  std::vector<NamedValue> amplitudes;                    // fitted linear amplitudes with standard errors
  double p_value = 1;                                    // family-wise bootstrap p-value of the step
  double heldout_gain = 0;                               // 1 - RSS_after / RSS_before on the held-out rows
  double heldout_z = 0;                                  // held-out confirmation statistic (see detail::heldout_z)
  double rms_before = 0, rms_after = 0;                  // training rows
  double heldout_rms_before = 0, heldout_rms_after = 0;  // held-out rows
  double relative_error_after = 0;                       // ||u - f_M|| / ||u|| over all rows, after
  double sim_error_before = NAN, sim_error_after = NAN;  // simulation view (if given)
  std::vector<NamedValue> base_before, base_after;       // original physical parameters
  double instrument_z = NAN;     // held-out confirmation through the reference motion (if DiscoveryOptions::instrument)
  double share = 0;              // share of the step's residual energy beyond noise (outside the span) it removes
  std::string rejected_because;  // why a rejected pick was not named
};

// A shape parameter refined before the next search (accepted when the held-out rows confirm it).
struct ShapeRefinement {
  std::string parameter;  // "v_eps" (the base's), "coulomb_friction.v_eps", "one_sided_spring.q0", ...
  double before = 0, after = 0;
  double rms_before = 0, rms_after = 0;  // training rows
  double heldout_z = 0, heldout_gain = 0;
  bool accepted = false;
  int step = 0;  // number of effects named before it
};

struct WeaklyIdentifiable {
  std::string name;
  double outside_fraction = 0;  // share of the column's norm outside the model's span
  std::string overlaps;         // the model parameters it overlaps
};

struct NotIdentifiable {
  std::string name, absorbed_by;
};

template <class Base>
struct DiscoveryReport {
  using S = typename Base::Scalar;
  std::vector<FoundEffect<S>> effects;
  std::vector<FoundEffect<S>> rejected;  // significant on training but not named (rejected_because says why)
  std::vector<NotIdentifiable> not_identifiable;
  std::vector<WeaklyIdentifiable> weakly_identifiable;  // testable, but mostly inside the model's span
  std::vector<ShapeRefinement> refinements;             // shape parameters refined (accepted or not)
  LibraryGap gap;                                       // "not in the library" (gap.found) for the final residual
  std::string stop;                                     // why the loop ended
  Localisation before, after;                           // localisation of the training residual
  double rms_before = 0, rms_after = 0, heldout_rms_before = 0, heldout_rms_after = 0;
  double relative_error_before = 0, relative_error_after = 0;  // all rows
  double sim_error_before = NAN, sim_error_after = NAN;
  std::vector<NamingResult<S>> steps;  // the naming result of every step
  AugmentedModel<Base> initial_model, model;
  VectorX<S> initial_zeta, zeta;
  std::vector<int> fixed;                      // fixed parameter indices of the final model
  VectorX<S> residual_before, residual_after;  // all rows, u - f_M
};

namespace detail {

// Held-out confirmation statistic: z = delta^T e_before / sd, where delta = f_new - f_old is the
// change of the model's prediction on the held-out rows and sd the autocorrelation-consistent
// (Bartlett, lag L) standard deviation of sum delta_k e_k. Without a real effect, delta is
// independent of the held-out noise and z ~ N(0, 1).
inline double heldout_z(const std::vector<double>& delta, const std::vector<double>& e_before, const std::vector<double>& e_after,
                        std::size_t L) {
  const std::size_t n = delta.size();
  double num = 0;
  std::vector<double> w(n);
  for (std::size_t k = 0; k < n; ++k) {
    num += delta[k] * e_before[k];
    w[k] = delta[k] * e_after[k];
  }
  double var = 0;
  for (std::size_t k = 0; k < n; ++k) var += w[k] * w[k];
  for (std::size_t l = 1; l <= L && l < n; ++l) {
    double c = 0;
    for (std::size_t k = 0; k + l < n; ++k) c += w[k] * w[k + l];
    var += 2 * (1 - double(l) / double(L + 1)) * c;
  }
  return var > 0 ? num / std::sqrt(var) : (num > 0 ? 1e300 : 0.0);
}

// What the loop works on: the record, its split, the options, and how a model is evaluated, fitted
// and confirmed on it (through the observation map when one is set).
template <class Base>
struct LoopContext {
  using S = typename Base::Scalar;
  using Model = AugmentedModel<Base>;
  const Motion<S>& m;
  const VectorX<S>& u;
  const Split& split;
  const DiscoveryOptions<S>& opt;
  const SimulationError<Base>& simulation;
  Motion<S> mtr;  // the training rows, with a seam wherever they skip samples (see select_rows)
  VectorX<S> utr;
  EffectDataScale<double> data_scale;  // the record's ranges the shape parameters' bounds scale with

  LoopContext(const Motion<S>& m_, const VectorX<S>& u_, const Split& s, const DiscoveryOptions<S>& o,
              const SimulationError<Base>& se)
      : m(m_), u(u_), split(s), opt(o), simulation(se), mtr(select_rows(m_, s.train)), utr(select_rows(u_, s.train)) {
    data_scale.vmax = double(m.qd.cwiseAbs().maxCoeff());
    data_scale.q_lo = double(m.q.minCoeff());
    data_scale.q_hi = double(m.q.maxCoeff());
    data_scale.q_sorted.assign(m.q.data(), m.q.data() + m.size());
    std::sort(data_scale.q_sorted.begin(), data_scale.q_sorted.end());
    if (u.size() != m.size()) PGNN_THROW("discover: input and motion have different lengths");
    if (s.train.size() < 20 || s.test.size() < 20) PGNN_THROW("discover: need at least 20 training and 20 held-out rows");
    if (observed() && o.observation.full.size() < m.size())
      PGNN_THROW("discover: the observation map's full-rate motion is shorter than the record");
    if (o.instrument.size() > 0 && o.instrument.size() != m.size())
      PGNN_THROW("discover: the instrument (reference motion) has " + std::to_string(o.instrument.size()) + " rows, the record " +
                 std::to_string(m.size()));
  }
  bool observed() const { return bool(opt.observation); }
  bool instrumented() const { return opt.instrument.size() > 0 && !observed(); }
  // The model's prediction and tangent on the record's rows.
  VectorX<S> predict(const Model& md, const VectorX<S>& z) const { return observed_prediction(md, z, opt.observation, m); }
  MatrixX<S> tangent(const Model& md, const VectorX<S>& z) const { return observed_jacobian(md, z, opt.observation, m); }
  VectorX<S> residual(const Model& md, const VectorX<S>& z) const { return VectorX<S>(u - predict(md, z)); }
  // Fit on the training rows; throws pgnn::Error when the free parameters are not identifiable.
  PhysicalFit<S> fit(const Model& md, const VectorX<S>& z0, const std::vector<int>& fx) const {
    PhysicalFitOptions<S> fo = opt.fit;
    fo.fixed = fx;
    if (observed()) {
      if (md.num_nonlinear() > 0) PGNN_THROW("discover: an observation map needs a model linear in its parameters");
      fo.observation = select_observed_rows(opt.observation, split.train);
    }
    return fit_physical(md, mtr, utr, z0, fo);
  }
  double simulation_error(const Model& md, const VectorX<S>& z) const {
    if (!simulation) return double(NAN);
    try {
      return simulation(md, z);
    } catch (const std::exception&) {
      return double(INFINITY);
    }
  }
  static std::vector<NamedValue> base_values(const Model& md, const VectorX<S>& z, const VectorX<S>& se) {
    std::vector<NamedValue> v;
    for (int i = 0; i < Base::kLinear; ++i) v.push_back({md.parameter_name(i), double(z(i)), se.size() ? double(se(i)) : 0.0});
    for (int i = 0; i < Base::kNonlinear; ++i) {
      const int j = md.num_linear() + i;
      v.push_back({md.parameter_name(j), double(z(j)), se.size() ? double(se(j)) : 0.0});
    }
    return v;
  }
  // Held-out confirmation of a change of the model from residual r_old to r_new (all rows).
  struct Confirmation {
    double z = 0, gain = 0, rms_after = 0;
  };
  Confirmation confirm(const VectorX<S>& r_old, const VectorX<S>& r_new) const {
    std::vector<double> delta, eb, ea;
    double rb = 0, ra = 0;
    VectorX<S> ev(Index(split.test.size()));
    for (std::size_t i = 0; i < split.test.size(); ++i) {
      const Index k = split.test[i];
      eb.push_back(double(r_old(k)));
      ea.push_back(double(r_new(k)));
      delta.push_back(double(r_old(k) - r_new(k)));
      ev(Index(i)) = r_new(k);
      rb += eb.back() * eb.back();
      ra += ea.back() * ea.back();
    }
    Confirmation c;
    c.z = heldout_z(delta, eb, ea, std::size_t(std::ceil(4 * integrated_autocorrelation_time(ev))));
    c.gain = rb > 0 ? 1 - ra / rb : 0;
    c.rms_after = std::sqrt(ra / double(split.test.size()));
    return c;
  }
  bool confirmed(const Confirmation& c) const { return c.gain > 0 && c.z > normal_quantile(1 - opt.confirm_alpha); }
  // The candidate library (built-in + user), generated through the observation map when set.
  std::vector<Candidate<S>> library() const {
    std::vector<Candidate<S>> all = default_candidates(m, opt.candidates);
    for (const auto& c : opt.extra_candidates) all.push_back(c);
    if (observed())
      for (auto& c : all) {
        auto g = c.generate;
        const Index n = m.size();
        const ObservationMap<S>* ob = &opt.observation;
        c.generate = [g, ob, n](const Motion<S>& mm, const ParamPoint<S>& p) {
          if (mm.size() != n) PGNN_THROW("discover: a candidate under an observation map is generated on the record only");
          return ob->columns(g(ob->full, p));
        };
      }
    return all;
  }
};

// The model the loop has built so far.
template <class Base>
struct LoopState {
  using S = typename Base::Scalar;
  AugmentedModel<Base> model;
  VectorX<S> zeta, se;
  std::vector<int> fixed;
  VectorX<S> r_all;  // residual on all rows
  double sim = NAN;
};

// One shape parameter of the model as refined: an effect's p[index] (effect >= 0) or the base's
// v_eps (-1), with its bounds on this record.
struct RefinedShape {
  int effect = -1, index = 0;
  bool log_scale = true, allow_zero = false;
  double lo = 0, hi = 0;
  std::string name;
};

// A position (a spring's onset, a cubic's centre) was chosen on the candidate grid against the
// model of its step; it moves at most this share of the position range when refined.
inline constexpr double kPositionRefineWindow = 0.05;

// Every shape parameter the model's effects declare (Effect::shape_parameters: built-in and user
// kinds alike), with bounds scaled from the record; the base's sign smoothing as coulomb_friction
// declares it, when the base's Coulomb level is free.
template <class Base>
std::vector<RefinedShape> shape_parameters(const AugmentedModel<Base>& md, const EffectDataScale<double>& d,
                                           const std::vector<int>& fixed) {
  auto refined = [&](const ShapeParameter& s, int effect, double value, std::string name) {
    RefinedShape r{effect, s.index, s.log, s.zero, d.lower(s), d.upper(s), std::move(name)};
    if (s.scale == ShapeScale::position) {
      r.lo = std::max(r.lo, value - kPositionRefineWindow * d.range());
      r.hi = std::min(r.hi, value + kPositionRefineWindow * d.range());
    }
    return r;
  };
  std::vector<RefinedShape> v;
  bool base_sign = false;
  double base_v_eps = 0;
  for (const auto& c : md.base.constants())
    if (c.first == "v_eps") base_sign = true, base_v_eps = c.second;
  if (base_sign) {
    bool fc_free = false;
    for (int i = 0; i < Base::kLinear; ++i)
      if (std::string(Base::parameter_name(i)) == "Fc") fc_free = std::find(fixed.begin(), fixed.end(), i) == fixed.end();
    if (fc_free) v.push_back(refined(builtin_effect<double>(EffectKind::coulomb_friction).shape[0], -1, base_v_eps, "v_eps"));
  }
  for (std::size_t j = 0; j < md.effects.size(); ++j) {
    const auto& e = md.effects[j];
    const auto names = e.parameter_names();
    for (const ShapeParameter& s : e.shape_parameters())
      v.push_back(refined(s, int(j), double(e.p[std::size_t(s.index)]), e.name() + "." + names[std::size_t(s.index)]));
  }
  v.erase(std::remove_if(v.begin(), v.end(), [](const RefinedShape& r) { return !(r.lo < r.hi); }), v.end());
  return v;
}

template <class Base>
double get_shape(const AugmentedModel<Base>& md, const RefinedShape& sp) {
  if (sp.effect < 0) {
    for (const auto& c : md.base.constants())
      if (c.first == "v_eps") return c.second;
    return 0;
  }
  return double(md.effects[std::size_t(sp.effect)].p[std::size_t(sp.index)]);
}
template <class Base>
void set_shape(AugmentedModel<Base>& md, const RefinedShape& sp, double v) {
  if (sp.effect < 0) md.base.set_constant("v_eps", v);
  else md.effects[std::size_t(sp.effect)].p[std::size_t(sp.index)] = typename Base::Scalar(v);
}

// Refine before adding: every shape parameter (sign smoothing, Stribeck velocity, spring onset) by
// golden section (log scale for velocities; an exact sign, 0, is also tried) with the model refitted
// at every point; a new value is kept when the held-out rows confirm it like an added effect.
template <class Base>
void refine_shapes(const LoopContext<Base>& cx, LoopState<Base>& st, DiscoveryReport<Base>& rep) {
  using S = typename Base::Scalar;
  for (const RefinedShape& sp : shape_parameters(st.model, cx.data_scale, st.fixed)) {
    const double v0 = get_shape(st.model, sp);
    auto rss = [&](double v, PhysicalFit<S>* out) {
      AugmentedModel<Base> md = st.model;
      set_shape(md, sp, v);
      try {
        PhysicalFit<S> f = cx.fit(md, st.zeta, st.fixed);
        if (out) *out = f;
        return double(f.rss);
      } catch (const Error&) {
        return double(INFINITY);
      }
    };
    const double f0 = rss(v0, nullptr);
    auto tr = [&](double x) { return sp.log_scale ? std::log(x) : x; };
    auto inv = [&](double y) { return sp.log_scale ? std::exp(y) : y; };
    double a = tr(sp.lo), b = tr(sp.hi);
    const double gr = 0.6180339887498949;
    double x1 = b - gr * (b - a), x2 = a + gr * (b - a), f1 = rss(inv(x1), nullptr), f2 = rss(inv(x2), nullptr);
    for (int k = 0; k < cx.opt.naming.refine_iterations; ++k) {
      if (f1 < f2) {
        b = x2;
        x2 = x1;
        f2 = f1;
        x1 = b - gr * (b - a);
        f1 = rss(inv(x1), nullptr);
      } else {
        a = x1;
        x1 = x2;
        f1 = f2;
        x2 = a + gr * (b - a);
        f2 = rss(inv(x2), nullptr);
      }
    }
    double vb = f1 < f2 ? inv(x1) : inv(x2), fb = std::min(f1, f2);
    if (sp.allow_zero && v0 != 0) {
      const double fz = rss(0, nullptr);
      if (fz < fb) {
        vb = 0;
        fb = fz;
      }
    }
    if (!(fb < f0)) continue;
    PhysicalFit<S> nf;
    rss(vb, &nf);
    AugmentedModel<Base> md = st.model;
    set_shape(md, sp, vb);
    const VectorX<S> r_new = cx.residual(md, nf.zeta);
    const auto c = cx.confirm(st.r_all, r_new);
    ShapeRefinement sr;
    sr.parameter = sp.name;
    sr.before = v0;
    sr.after = vb;
    sr.rms_before = std::sqrt(f0 / double(cx.split.train.size()));
    sr.rms_after = std::sqrt(fb / double(cx.split.train.size()));
    sr.heldout_z = c.z;
    sr.heldout_gain = c.gain;
    sr.accepted = cx.confirmed(c);
    sr.step = int(rep.effects.size());
    rep.refinements.push_back(sr);
    if (!sr.accepted) continue;
    st.model = md;
    st.zeta = nf.zeta;
    st.se = nf.std_error;
    st.r_all = r_new;
  }
}

// Tangent space of the free parameters on the training rows, with their names.
template <class Base>
MatrixX<typename Base::Scalar> training_tangent(const LoopContext<Base>& cx, const LoopState<Base>& st,
                                                std::vector<std::string>& names) {
  using S = typename Base::Scalar;
  const MatrixX<S> Jall = cx.tangent(st.model, st.zeta);
  std::vector<int> freei;
  for (int i = 0; i < st.model.num_params(); ++i)
    if (std::find(st.fixed.begin(), st.fixed.end(), i) == st.fixed.end()) freei.push_back(i);
  const auto& tr = cx.split.train;
  MatrixX<S> T(Index(tr.size()), Index(freei.size()));
  names.clear();
  for (std::size_t c = 0; c < freei.size(); ++c) {
    for (std::size_t k = 0; k < tr.size(); ++k) T(Index(k), Index(c)) = Jall(tr[k], freei[c]);
    names.push_back(st.model.parameter_name(freei[c]));
  }
  return T;
}

// Standard error of a refined nonlinear parameter pi of an added candidate: linearised, jointly with
// every free parameter of the refitted model nm.
template <class Base>
double nonlinear_std_error(const LoopContext<Base>& cx, const AugmentedModel<Base>& nm,
                           const PhysicalFit<typename Base::Scalar>& nf, const std::vector<int>& nfixed,
                           const Candidate<typename Base::Scalar>& cand, const ParamPoint<typename Base::Scalar>& p, int pi,
                           int nl_old) {
  using S = typename Base::Scalar;
  const auto& tr = cx.split.train;
  const MatrixX<S> J1 = cx.tangent(nm, nf.zeta);
  std::vector<int> fr;
  for (int i = 0; i < nm.num_params(); ++i)
    if (std::find(nfixed.begin(), nfixed.end(), i) == nfixed.end()) fr.push_back(i);
  const double pv = double(p[std::size_t(pi)]);
  const double h = std::max(1e-6, 1e-4 * std::abs(pv));
  ParamPoint<S> pp = p, pm = p;
  pp[std::size_t(pi)] = S(pv + h);
  pm[std::size_t(pi)] = S(pv - h);
  const MatrixX<S> dC = (cand.generate(cx.m, pp) - cand.generate(cx.m, pm)) / S(2 * h);
  const VectorX<S> dcol = dC * nf.zeta.segment(nl_old, cand.columns);
  MatrixX<S> A(Index(tr.size()), Index(fr.size()) + 1);
  for (std::size_t k = 0; k < tr.size(); ++k) {
    for (std::size_t c = 0; c < fr.size(); ++c) A(Index(k), Index(c)) = J1(tr[k], fr[c]);
    A(Index(k), Index(fr.size())) = dcol(tr[k]);
  }
  VectorX<S> nrm(A.cols());
  for (Index c = 0; c < A.cols(); ++c) {
    nrm(c) = A.col(c).norm();
    if (nrm(c) > S(0)) A.col(c) /= nrm(c);
  }
  const double sigma2 = double(nf.rss) / double(std::max<Index>(1, Index(tr.size()) - A.cols()));
  Eigen::JacobiSVD<MatrixX<S>> svd(A, Eigen::ComputeThinV);
  const auto& sv = svd.singularValues();
  double v = 0;
  for (Index i = 0; i < sv.size(); ++i)
    if (sv(i) > S(1e-10) * sv(0)) v += std::pow(double(svd.matrixV()(A.cols() - 1, i)) / double(sv(i)), 2);
  return nrm(A.cols() - 1) > S(0) ? std::sqrt(sigma2 * v) / double(nrm(A.cols() - 1)) : INFINITY;
}

// Consecutive partial matches: how many, the excess residual at the first one's step, and the
// training error they have removed together.
struct PartialRun {
  int length = 0;
  double excess0 = 0, gain = 0;
};

// A ripple (and a linear spring) claims a shape that repeats over the whole position range: refitted
// on the lower and on the upper half of the training rows' positions (to the residual with its own
// part added back), its amplitude must reach min_ratio of the larger one in both halves. One
// standing in for a shape at one place (a bump) has its amplitude in one half only. Returns "" or
// why it does not repeat.
template <class S>
std::string repeats_over_range(const MatrixX<S>& C, const VectorX<S>& y, const VectorX<S>& q, double min_ratio) {
  std::vector<S> qs(q.data(), q.data() + q.size());
  std::nth_element(qs.begin(), qs.begin() + std::ptrdiff_t(qs.size() / 2), qs.end());
  const S qm = qs[qs.size() / 2];
  double amp[2] = {0, 0};
  for (int h = 0; h < 2; ++h) {
    std::vector<Index> rows;
    for (Index k = 0; k < q.size(); ++k)
      if ((q(k) < qm) == (h == 0)) rows.push_back(k);
    if (Index(rows.size()) <= C.cols()) return "";
    const VectorX<S> a = select_rows(C, rows).colPivHouseholderQr().solve(select_rows(y, rows));
    amp[h] = double(a.norm());
  }
  const double lo = std::min(amp[0], amp[1]), hi = std::max(amp[0], amp[1]);
  if (!(hi > 0) || lo >= min_ratio * hi) return "";
  return "does not repeat over the position range: fitted on each half of it, its amplitude is " +
         pgnn::detail::effect_number(amp[0]) + " (lower) and " + pgnn::detail::effect_number(amp[1]) + " (upper)";
}

// A one-sided spring claims a stiffness that holds from its onset to the end of the travel: refitted
// on the active rows nearer the onset and on those beyond (split at the median deflection), the
// stiffness beyond must reach min_ratio of the one near the onset (a smooth onset only makes the
// outer part stiffer). A spring standing in for the near flank of a bump loses its stiffness
// beyond the bump's peak. Returns "" or why it does not hold.
template <class S>
std::string stiffness_holds(const VectorX<S>& c, const VectorX<S>& y, double min_ratio) {
  std::vector<double> d;
  for (Index k = 0; k < c.size(); ++k)
    if (c(k) != S(0)) d.push_back(std::abs(double(c(k))));
  if (d.size() < 4) return "";
  std::nth_element(d.begin(), d.begin() + std::ptrdiff_t(d.size() / 2), d.end());
  const double dm = d[d.size() / 2];
  double num[2] = {0, 0}, den[2] = {0, 0};
  for (Index k = 0; k < c.size(); ++k) {
    if (c(k) == S(0)) continue;
    const int h = std::abs(double(c(k))) < dm ? 0 : 1;
    num[h] += double(c(k)) * double(y(k));
    den[h] += double(c(k)) * double(c(k));
  }
  if (!(den[0] > 0 && den[1] > 0)) return "";
  const double k_in = num[0] / den[0], k_out = num[1] / den[1];
  if (!(k_in > 0) || k_out >= min_ratio * k_in) return "";
  return "its stiffness does not hold to the end of the travel: k = " + pgnn::detail::effect_number(k_in) + " near the onset, " +
         pgnn::detail::effect_number(k_out) + " beyond";
}

// implausible: rejected by its physical bound; rejected: by the held-out rows (or the simulation
// view, or a rank deficiency). Both were judged against a model that may still miss another effect
// (biasing its amplitudes, or leaving a structured held-out residual that hides its gain): the loop
// tries such a pick again after the next addition. stop: it failed on parsimony.
enum class AddOutcome { added, rejected, implausible, stop };

// Add the named winner, refit, and keep it when it is plausible, explains enough of the residual
// outside the span (parsimony) and the held-out rows confirm it.
template <class Base>
AddOutcome add_winner(const LoopContext<Base>& cx, LoopState<Base>& st, DiscoveryReport<Base>& rep,
                      const NamingResult<typename Base::Scalar>& nr, const Candidate<typename Base::Scalar>& cand,
                      PartialRun& run) {
  using S = typename Base::Scalar;
  const auto& tr = cx.split.train;
  const auto& ho = cx.split.test;
  const auto& sc = nr.scores[std::size_t(nr.winner)];
  const VectorX<S> rtr = select_rows(st.r_all, tr);
  FoundEffect<S> fe;
  fe.name = cand.name;
  fe.kind = cand.kind;
  fe.p = sc.p;
  fe.p_value = nr.family_p;
  fe.rms_before = rms(rtr);
  fe.heldout_rms_before = rms(select_rows(st.r_all, ho));
  fe.sim_error_before = st.sim;
  fe.base_before = LoopContext<Base>::base_values(st.model, st.zeta, st.se);
  if (!cand.addable()) {
    // A bare column generator cannot be added to an AugmentedModel: report it and stop.
    for (int i : cand.report_parameters)
      fe.parameters.push_back({cand.parameter_names[std::size_t(i)], double(sc.p[std::size_t(i)]), NAN});
    rep.effects.push_back(fe);
    return AddOutcome::stop;
  }
  AugmentedModel<Base> nm = st.model;
  nm.add_effect(cand.effect(sc.p));
  const int nl_old = st.model.num_linear(), cols = cand.columns;
  VectorX<S> z1(nm.num_params());
  z1.head(nl_old) = st.zeta.head(nl_old);
  z1.segment(nl_old, cols).setZero();
  z1.tail(Base::kNonlinear) = st.zeta.tail(Base::kNonlinear);
  std::vector<int> nfixed;
  for (int i : st.fixed) nfixed.push_back(i < nl_old ? i : i + cols);
  for (int j = 0; j < cols; ++j)
    if (sc.column_absorbed.size() > std::size_t(j) && sc.column_absorbed[std::size_t(j)]) nfixed.push_back(nl_old + j);
  PhysicalFit<S> nf;
  try {
    nf = cx.fit(nm, z1, nfixed);
  } catch (const Error&) {
    rep.not_identifiable.push_back({cand.name, "rank deficient after adding it"});
    return AddOutcome::rejected;
  }
  const VectorX<S> r_new = cx.residual(nm, nf.zeta);
  const auto c = cx.confirm(st.r_all, r_new);
  fe.heldout_z = c.z;
  fe.heldout_gain = c.gain;
  fe.rms_after = rms(select_rows(r_new, tr));
  fe.heldout_rms_after = c.rms_after;
  for (int j = 0; j < cols; ++j)
    fe.amplitudes.push_back(
        {cand.amplitude_names[std::size_t(j)], double(nf.zeta(nl_old + j)), double(nf.std_error(nl_old + j))});
  for (int pi : cand.report_parameters)
    fe.parameters.push_back({cand.parameter_names[std::size_t(pi)], double(sc.p[std::size_t(pi)]),
                             pi == cand.refine_index ? nonlinear_std_error(cx, nm, nf, nfixed, cand, sc.p, pi, nl_old) : 0.0});
  // Parsimony: the share of the excess (beyond noise) residual energy outside the span it removes.
  // Both sides evaluated on the whole record: the fit's own rss is on the training rows as a motion
  // with seams, where a stateful effect already in the model (hysteresis) restarts at every skip,
  // so it is not comparable with the residual before.
  const double gain = double(rtr.squaredNorm()) - double(select_rows(r_new, tr).squaredNorm());
  fe.share = nr.excess() > 0 ? gain / nr.excess() : 0.0;
  // Plausibility, against the other parameters of the refitted model.
  PlausibilityInput pin;
  pin.kind = cand.kind;
  for (int i = 0; i < 3; ++i) pin.p[std::size_t(i)] = double(sc.p[std::size_t(i)]);
  pin.amplitudes = fe.amplitudes;
  // An effect it contains (effect_contains: its columns are the container's first ones) is part of
  // the same physical term: a cubic stiffness's k1 next to a linear spring is judged as k1 + k.
  {
    int c = Base::kLinear;
    for (const auto& e : st.model.effects) {
      if (!e.is_user() && cand.kind && effect_contains(*cand.kind, e.kind))
        for (int j = 0; j < e.columns() && std::size_t(j) < pin.amplitudes.size(); ++j) {
          auto& a = pin.amplitudes[std::size_t(j)];
          a.value += double(nf.zeta(c + j));
          a.std_error = std::hypot(a.std_error, double(nf.std_error(c + j)));
        }
      c += e.columns();
    }
  }
  for (int i = 0; i < nm.num_params(); ++i)
    if (i < nl_old || i >= nl_old + cols)
      pin.model.push_back({nm.parameter_name(i), double(nf.zeta(i)), double(nf.std_error(i))});
  pin.q_lo = double(cx.m.q.minCoeff());
  pin.q_hi = double(cx.m.q.maxCoeff());
  pin.tolerance_se = cx.opt.plausibility_se;
  fe.rejected_because = implausible(pin);
  if (fe.rejected_because.empty() && (cand.kind == EffectKind::position_ripple || cand.kind == EffectKind::linear_spring)) {
    const MatrixX<S> C = select_rows(MatrixX<S>(cand.generate(cx.m, sc.p)), tr);
    const VectorX<S> y = select_rows(r_new, tr) + C * nf.zeta.segment(nl_old, cols);
    fe.rejected_because = repeats_over_range<S>(C, y, cx.mtr.q, cx.opt.ripple_repeat);
  }
  if (fe.rejected_because.empty() && cand.kind == EffectKind::one_sided_spring) {
    const VectorX<S> c = select_rows(MatrixX<S>(cand.generate(cx.m, sc.p)), tr).col(0);
    const VectorX<S> y = select_rows(r_new, tr) + c * nf.zeta(nl_old);
    fe.rejected_because = stiffness_holds<S>(c, y, cx.opt.spring_holds);
  }
  const bool bound_violated = !fe.rejected_because.empty();
  if (fe.rejected_because.empty() && fe.share < cx.opt.min_share)
    fe.rejected_because =
        "explains only " + std::to_string(int(std::lround(100 * fe.share))) +
        " % of the residual beyond noise (parsimony: " + std::to_string(int(std::lround(100 * cx.opt.min_share))) + " % needed)";
  // A run of partial matches is judged on what it removes together, against the excess at its start.
  const bool run_fails =
      fe.share < cx.opt.partial_share && run.length >= 1 && run.gain + gain < cx.opt.partial_share * run.excess0;
  if (fe.rejected_because.empty() && run_fails)
    fe.rejected_because = "a run of partial matches (this one " + std::to_string(int(std::lround(100 * fe.share))) +
                          " % of the residual beyond noise; together " +
                          std::to_string(int(std::lround(100 * (run.gain + gain) / std::max(run.excess0, 1e-300)))) +
                          " % of the excess where the run began, " +
                          std::to_string(int(std::lround(100 * cx.opt.partial_share))) +
                          " % needed): the residual is not one of the library's kinds";
  if (fe.rejected_because.empty() && !cx.confirmed(c)) fe.rejected_because = "not confirmed on held-out data";
  // Through the reference: the model's change (the effect with the refit of the rest) evaluated on
  // the reference's motion must lower the held-out residual as the change itself does.
  if (fe.rejected_because.empty() && cx.instrumented()) {
    const VectorX<S> change = nm.evaluate(cx.opt.instrument, nf.zeta) - st.model.evaluate(cx.opt.instrument, st.zeta);
    const auto ci = cx.confirm(st.r_all, VectorX<S>(st.r_all - change));
    fe.instrument_z = ci.z;
    if (!cx.confirmed(ci))
      fe.rejected_because = "not confirmed through the reference motion (held-out z " + pgnn::detail::effect_number(ci.z) +
                            "): the part of the residual it fits follows the measured motion, not the reference, as a "
                            "closed loop's response to a disturbance does";
  }
  // The simulation view, when a loop simulator is given: a correct addition brings the simulated
  // motion closer to the measured one; one that fits the equation error at the cost of the
  // simulation (a term that only patches the input, or destabilises the loop) is not named.
  const double sim_new = cx.simulation ? cx.simulation_error(nm, nf.zeta) : double(NAN);
  fe.sim_error_after = sim_new;
  if (fe.rejected_because.empty() && std::isfinite(st.sim) && !(sim_new <= st.sim * (1 + cx.opt.simulation_worse)))
    fe.rejected_because = "makes the simulation error worse (x " +
                          (std::isfinite(sim_new) ? std::to_string(sim_new / st.sim).substr(0, 4) : std::string("inf")) +
                          ", more than " + std::to_string(int(std::lround(100 * cx.opt.simulation_worse))) + " % worse)";
  if (!fe.rejected_because.empty()) {
    rep.rejected.push_back(fe);
    // A pick that fails on parsimony ends the loop: nothing left explains enough.
    // (Not one rejected by its bound: the share of a fit with the wrong sign says nothing of the rest.)
    if (bound_violated) return AddOutcome::implausible;
    if (fe.share < cx.opt.min_share || run_fails) return AddOutcome::stop;
    return AddOutcome::rejected;
  }
  if (fe.share < cx.opt.partial_share) {
    if (run.length == 0) run.excess0 = nr.excess(), run.gain = 0;
    ++run.length;
    run.gain += gain;
  } else {
    run = PartialRun{};
  }
  st.model = nm;
  st.zeta = nf.zeta;
  st.fixed = nfixed;
  st.se = nf.std_error;
  st.r_all = r_new;
  st.sim = sim_new;
  fe.base_after = LoopContext<Base>::base_values(st.model, st.zeta, st.se);
  fe.relative_error_after = double(st.r_all.norm() / cx.u.norm());
  rep.effects.push_back(fe);
  return AddOutcome::added;
}

// The state without effect e: its columns taken out of the parameters and of the fixed list (not
// refitted).
template <class Base>
LoopState<Base> without_effect(const LoopState<Base>& st, std::size_t e) {
  LoopState<Base> out = st;
  int c0 = Base::kLinear;
  for (std::size_t j = 0; j < e; ++j) c0 += st.model.effects[j].columns();
  const int cols = st.model.effects[e].columns();
  out.model.effects.erase(out.model.effects.begin() + std::ptrdiff_t(e));
  out.zeta.resize(out.model.num_params());
  out.zeta.head(c0) = st.zeta.head(c0);
  out.zeta.tail(out.model.num_params() - c0) = st.zeta.tail(st.zeta.size() - c0 - cols);
  out.fixed.clear();
  for (int k : st.fixed)
    if (k < c0 || k >= c0 + cols) out.fixed.push_back(k < c0 ? k : k - cols);
  return out;
}

// The state without effect e, refitted, with its residual (not its simulation error); nothing where
// the others cannot be fitted without it.
template <class Base>
std::optional<LoopState<Base>> refitted_without(const LoopContext<Base>& cx, const LoopState<Base>& st, std::size_t e) {
  LoopState<Base> w = without_effect(st, e);
  try {
    const PhysicalFit<typename Base::Scalar> f = cx.fit(w.model, w.zeta, w.fixed);
    w.zeta = f.zeta;
    w.se = f.std_error;
  } catch (const Error&) {
    return std::nullopt;
  }
  w.r_all = cx.residual(w.model, w.zeta);
  return w;
}

// Backward check after an addition (and after a step's shape refinement): an effect named earlier
// that is the same physical term as a later one (effect_same_term: a linear or one-sided spring
// once a cubic stiffness is in) is dropped when the model no longer needs it, i.e. taking it out,
// with the rest refitted and the later effect's absorbed columns freed, loses less than min_share
// of the training error it removed when it was added, or the held-out rows do not confirm it
// against the model without it. Only declared kinds: two nearly collinear effects of different
// terms (an offset and the |sgn| column of asymmetric friction under an exact sign) can each stand
// in for the other, and the one named first stays.
// first_found: index in st.model.effects of the first named effect (the initial model's own
// effects are never dropped).
template <class Base>
void drop_redundant(const LoopContext<Base>& cx, LoopState<Base>& st, DiscoveryReport<Base>& rep, std::size_t first_found) {
  using S = typename Base::Scalar;
  const auto& tr = cx.split.train;
  const double n = double(tr.size());
  for (std::size_t i = 0; i + 1 < rep.effects.size();) {  // the last one was just confirmed against the rest
    const std::size_t e = first_found + i;
    bool contained = false;
    for (std::size_t j = e + 1; j < st.model.effects.size(); ++j)
      contained |= !st.model.effects[j].is_user() && !st.model.effects[e].is_user() &&
                   effect_same_term(st.model.effects[j].kind, st.model.effects[e].kind);
    if (!contained) {
      ++i;
      continue;
    }
    // The columns of a later effect that contains it (effect_contains) were absorbed by it when
    // added (fixed at 0): they carry its part now. Every other fixed column stays fixed.
    LoopState<Base> kept = st;
    {
      std::vector<bool> frees(std::size_t(st.model.num_linear()), false);
      int c = Base::kLinear;
      for (std::size_t j = 0; j < st.model.effects.size(); ++j) {
        const auto& ej = st.model.effects[j];
        const bool contains =
            j > e && !ej.is_user() && !st.model.effects[e].is_user() && effect_same_term(ej.kind, st.model.effects[e].kind);
        for (int k = 0; k < ej.columns(); ++k) frees[std::size_t(c + k)] = contains;
        c += ej.columns();
      }
      kept.fixed.clear();
      for (int k : st.fixed)
        if (k >= st.model.num_linear() || !frees[std::size_t(k)]) kept.fixed.push_back(k);
    }
    const LoopState<Base> w = without_effect(kept, e);
    const AugmentedModel<Base>& nm = w.model;
    const std::vector<int>& fx = w.fixed;
    PhysicalFit<S> nf;
    try {
      nf = cx.fit(nm, w.zeta, fx);
    } catch (const Error&) {
      ++i;  // the others cannot do without it
      continue;
    }
    const VectorX<S> r_without = cx.residual(nm, nf.zeta);
    const double loss = double(select_rows(r_without, tr).squaredNorm()) - double(select_rows(st.r_all, tr).squaredNorm());
    const FoundEffect<S>& fe = rep.effects[i];
    const double gained = n * (fe.rms_before * fe.rms_before - fe.rms_after * fe.rms_after);
    if (loss >= cx.opt.min_share * gained && cx.confirmed(cx.confirm(r_without, st.r_all))) {
      ++i;
      continue;
    }
    FoundEffect<S> dropped = fe;
    dropped.rejected_because = "made redundant by " + rep.effects.back().name + ": it keeps " +
                               std::to_string(int(std::lround(100 * std::max(0.0, loss) / std::max(gained, 1e-300)))) +
                               " % of the error it removed when added";
    rep.rejected.push_back(dropped);
    rep.effects.erase(rep.effects.begin() + std::ptrdiff_t(i));
    st.model = nm;
    st.zeta = nf.zeta;
    st.fixed = fx;
    st.se = nf.std_error;
    st.r_all = r_without;
    st.sim = cx.simulation_error(st.model, st.zeta);
  }
}

// Two springs named side by side (a linear and a one-sided one) are often one hardening or
// softening spring seen in two parts; the springs are one physical term (effect_same_term). The
// pair is replaced by a cubic stiffness, named afresh on the model without them, unless the pair
// passes the tests of an addition against the cubic (which has no more parameters). The cubic must be in
// the candidate set: a user who left it out gets the pair.
template <class Base>
bool merge_springs(const LoopContext<Base>& cx, LoopState<Base>& st, DiscoveryReport<Base>& rep, std::size_t first_found,
                   const std::vector<Candidate<typename Base::Scalar>>& all, const NamingOptions& no) {
  using S = typename Base::Scalar;
  std::vector<std::size_t> springs;
  for (std::size_t j = first_found; j < st.model.effects.size(); ++j) {
    const auto& e = st.model.effects[j];
    if (e.is_user()) continue;
    if (e.kind == EffectKind::cubic_stiffness) return false;
    if (effect_same_term(e.kind, EffectKind::cubic_stiffness)) springs.push_back(j);
  }
  const Candidate<S>* cubic = nullptr;
  for (const auto& c : all)
    if (c.kind && *c.kind == EffectKind::cubic_stiffness) cubic = &c;
  if (springs.size() < 2 || !cubic) return false;
  LoopState<Base> red = st;
  for (auto it = springs.rbegin(); it != springs.rend(); ++it) red = without_effect(red, *it);
  PhysicalFit<S> rf;
  try {
    rf = cx.fit(red.model, red.zeta, red.fixed);
  } catch (const Error&) {
    return false;
  }
  red.zeta = rf.zeta;
  red.se = rf.std_error;
  red.r_all = cx.residual(red.model, red.zeta);
  red.sim = cx.simulation_error(red.model, red.zeta);
  std::vector<std::string> names;
  const MatrixX<S> T = training_tangent(cx, red, names);
  const NamingResult<S> nr =
      name_missing_effect<S>(T, names, select_rows(red.r_all, cx.split.train), {*cubic}, cx.m, cx.split.train, no);
  if (nr.winner < 0) return false;
  DiscoveryReport<Base> scratch;
  PartialRun run;
  if (add_winner(cx, red, scratch, nr, *cubic, run) != AddOutcome::added) return false;
  // Both with their shapes refined (the cubic's centre, the one-sided spring's onset), the pair
  // stays only when it passes the tests of an addition against the cubic: it removes at least
  // min_share of what the cubic leaves beyond noise, and the held-out rows confirm it.
  LoopState<Base> both = st;
  DiscoveryReport<Base> unused;
  if (cx.opt.refine_shapes) {
    refine_shapes(cx, red, scratch);
    refine_shapes(cx, both, unused);
  }
  const auto& tr = cx.split.train;
  const double rss_one = double(select_rows(red.r_all, tr).squaredNorm()),
               rss_pair = double(select_rows(both.r_all, tr).squaredNorm());
  const double excess_one = rss_one - nr.noise_energy;
  if (excess_one > 0 && rss_one - rss_pair >= cx.opt.min_share * excess_one && cx.confirmed(cx.confirm(red.r_all, both.r_all)))
    return false;
  const double pair = rms(select_rows(both.r_all, cx.split.test)), one = rms(select_rows(red.r_all, cx.split.test));
  for (auto it = springs.rbegin(); it != springs.rend(); ++it) {
    FoundEffect<S> fe = rep.effects[*it - first_found];
    fe.rejected_because = "replaced with the other spring by one cubic_stiffness: held-out RMS " +
                          pgnn::detail::effect_number(one) + " against " + pgnn::detail::effect_number(pair) +
                          " for the two springs";
    rep.rejected.push_back(fe);
    rep.effects.erase(rep.effects.begin() + std::ptrdiff_t(*it - first_found));
  }
  rep.effects.push_back(scratch.effects.back());
  for (auto sr : scratch.refinements) {
    sr.step = int(rep.effects.size());
    rep.refinements.push_back(sr);
  }
  st = red;
  return true;
}

// At the end of the loop: an effect named while others were still missing can be a stand-in for
// them. Each named effect is taken out in turn (the rest refitted) and the whole library searched
// again; where nothing is significant without it even at backward_alpha (looser than the naming's
// alpha, so that a true effect is not tested out by a second draw of the same test), the others
// explain the data and it goes.
template <class Base>
void backward_check(const LoopContext<Base>& cx, LoopState<Base>& st, DiscoveryReport<Base>& rep, std::size_t first_found,
                    const std::vector<Candidate<typename Base::Scalar>>& all, NamingOptions no) {
  using S = typename Base::Scalar;
  for (std::size_t i = 0; rep.effects.size() >= 2 && i < rep.effects.size();) {
    std::optional<LoopState<Base>> wo = refitted_without(cx, st, first_found + i);
    if (!wo) {
      ++i;
      continue;
    }
    LoopState<Base>& w = *wo;
    std::vector<std::string> names;
    const MatrixX<S> T = training_tangent(cx, w, names);
    no.seed += 104729u;
    const NamingResult<S> nr =
        name_missing_effect<S>(T, names, select_rows(w.r_all, cx.split.train), all, cx.m, cx.split.train, no);
    if (!(nr.family_p > cx.opt.backward_alpha)) {
      ++i;
      continue;
    }
    FoundEffect<S> fe = rep.effects[i];
    fe.rejected_because = "not needed once the others are named: without it nothing is significant (family p " +
                          pgnn::detail::effect_number(nr.family_p) + ")";
    rep.rejected.push_back(fe);
    rep.effects.erase(rep.effects.begin() + std::ptrdiff_t(i));
    w.sim = cx.simulation_error(w.model, w.zeta);
    st = w;
    i = 0;
  }
}

// At the end of the loop, after the backward check: an effect named early can stand in for another
// kind that fits better once the rest is named (a Stribeck term, decaying with speed, for Coulomb
// friction and a velocity-squared drag together, until the drag is named). Each named effect is
// taken out in turn (the rest refitted) and the library without the model's kinds searched again.
// The winner, added by the tests of an addition, replaces it when it passes them against the
// incumbent too (it removes at least min_share of what the incumbent leaves beyond noise, and the
// held-out rows confirm it), or when it has fewer parameters and the incumbent does not pass them
// against it: where the data cannot tell two kinds apart, the simpler is named. Returns whether an
// effect was exchanged.
template <class Base>
bool exchange_check(const LoopContext<Base>& cx, LoopState<Base>& st, DiscoveryReport<Base>& rep, std::size_t first_found,
                    const std::vector<Candidate<typename Base::Scalar>>& all, NamingOptions no) {
  using S = typename Base::Scalar;
  const auto& tr = cx.split.train;
  const auto complexity = [](const Candidate<S>& c) { return c.columns + int(c.report_parameters.size()); };
  bool exchanged = false;
  for (std::size_t i = 0, swaps = 0; i < rep.effects.size() && swaps < 2 * rep.effects.size(); ++i) {
    std::optional<LoopState<Base>> wo = refitted_without(cx, st, first_found + i);
    if (!wo) continue;
    LoopState<Base>& w = *wo;
    w.sim = cx.simulation_error(w.model, w.zeta);
    std::vector<Candidate<S>> cands;
    for (const auto& c : all) {
      bool named = false;
      for (const auto& e : rep.effects) named = named || e.name == c.name;
      if (!named && c.addable()) cands.push_back(c);
    }
    std::vector<std::string> names;
    const MatrixX<S> T = training_tangent(cx, w, names);
    no.seed += 15485863u;
    const NamingResult<S> nr = name_missing_effect<S>(T, names, select_rows(w.r_all, tr), cands, cx.m, tr, no);
    if (nr.winner < 0) continue;
    const Candidate<S>& cand = cands[std::size_t(nr.scores[std::size_t(nr.winner)].candidate)];
    LoopState<Base> alt = w;
    DiscoveryReport<Base> scratch;
    PartialRun run;
    if (add_winner(cx, alt, scratch, nr, cand, run) != AddOutcome::added) continue;
    if (cx.opt.refine_shapes) refine_shapes(cx, alt, scratch);
    const double rss_in = double(select_rows(st.r_all, tr).squaredNorm()),
                 rss_alt = double(select_rows(alt.r_all, tr).squaredNorm());
    const double excess_in = rss_in - nr.noise_energy, excess_alt = rss_alt - nr.noise_energy;
    const auto c = cx.confirm(st.r_all, alt.r_all);
    // Occam: a kind with fewer parameters replaces one that is not clearly better than it.
    const Candidate<S>* inc = nullptr;
    for (const auto& a : all)
      if (a.name == rep.effects[i].name) inc = &a;
    const bool better = excess_in > 0 && rss_in - rss_alt >= cx.opt.min_share * excess_in && cx.confirmed(c);
    const bool simpler =
        inc && complexity(cand) < complexity(*inc) &&
        !(excess_alt > 0 && rss_alt - rss_in >= cx.opt.min_share * excess_alt && cx.confirmed(cx.confirm(alt.r_all, st.r_all)));
    if (!better && !simpler) continue;
    FoundEffect<S> fe = rep.effects[i];
    fe.rejected_because =
        "replaced by " + cand.name +
        (better ? ", which fits better once the others are named" : ", which has fewer parameters and fits as well") +
        ": training RSS " + pgnn::detail::effect_number(rss_alt) + " against " + pgnn::detail::effect_number(rss_in) +
        " (held-out z " + pgnn::detail::effect_number(c.z) + ")";
    rep.rejected.push_back(fe);
    rep.effects.erase(rep.effects.begin() + std::ptrdiff_t(i));
    rep.effects.push_back(scratch.effects.back());
    for (auto sr : scratch.refinements) {
      sr.step = int(rep.effects.size());
      rep.refinements.push_back(sr);
    }
    st = alt;
    exchanged = true;
    ++swaps;
    i = std::size_t(-1);  // every effect is checked again against the new model
  }
  return exchanged;
}

template <class S>
void record_identifiability(const NamingResult<S>& nr, std::vector<NotIdentifiable>& ni, std::vector<WeaklyIdentifiable>& wi) {
  for (const auto& sc : nr.scores) {
    if (!sc.identifiable) {
      bool seen = false;
      for (const auto& x : ni) seen = seen || x.name == sc.name;
      if (!seen) ni.push_back({sc.name, sc.absorbed_by});
    } else if (sc.weak) {
      bool seen = false;
      for (const auto& x : wi) seen = seen || x.name == sc.name;
      if (!seen) wi.push_back({sc.name, sc.outside_fraction, sc.absorbed_by});
    }
  }
}

// The forward loop: name the missing effect, add it, refit, until nothing significant is left.
// excluded: candidates not searched (grows with every pick); step counts the searches over calls
// (each draws its own bootstrap seed).
template <class Base>
void add_effects(const LoopContext<Base>& cx, LoopState<Base>& st, DiscoveryReport<Base>& rep, std::size_t first_found,
                 const std::vector<Candidate<typename Base::Scalar>>& all, std::vector<std::string> excluded, int& step) {
  using S = typename Base::Scalar;
  const auto& tr = cx.split.train;
  std::vector<std::string> retry;  // excluded as implausible or rejected: tried again after an addition
  PartialRun partial_run;
  rep.stop = "at most " + std::to_string(cx.opt.max_effects) + " effects";
  for (int steps = 0; steps < cx.opt.max_effects + 4 && int(rep.effects.size()) < cx.opt.max_effects; ++steps, ++step) {
    if (cx.opt.refine_shapes) {
      refine_shapes(cx, st, rep);
      // A refined shape (a cubic's centre) can make an earlier spring of the same term redundant.
      if (!rep.effects.empty()) drop_redundant(cx, st, rep, first_found);
    }
    std::vector<Candidate<S>> cands;
    for (const auto& c : all)
      if (std::find(excluded.begin(), excluded.end(), c.name) == excluded.end()) cands.push_back(c);
    if (cands.empty()) {
      rep.stop = "no candidates left";
      break;
    }
    std::vector<std::string> names;
    const MatrixX<S> T = training_tangent(cx, st, names);
    NamingOptions no = cx.opt.naming;
    no.seed = cx.opt.naming.seed + std::uint64_t(step) * 7919u;
    const NamingResult<S> nr = name_missing_effect<S>(T, names, select_rows(st.r_all, tr), cands, cx.m, tr, no);
    rep.steps.push_back(nr);
    record_identifiability(nr, rep.not_identifiable, rep.weakly_identifiable);
    if (nr.winner < 0) {
      rep.stop = "nothing significant left";
      break;
    }
    const Candidate<S>& cand = cands[std::size_t(nr.scores[std::size_t(nr.winner)].candidate)];
    excluded.push_back(cand.name);
    const auto outcome = add_winner(cx, st, rep, nr, cand, partial_run);
    if (outcome == AddOutcome::implausible || outcome == AddOutcome::rejected) retry.push_back(cand.name);
    if (outcome == AddOutcome::added) {
      drop_redundant(cx, st, rep, first_found);
      if (merge_springs(cx, st, rep, first_found, all, no)) excluded.push_back(effect_name(EffectKind::cubic_stiffness));
      // The model changed: a pick rejected by its bound or its held-out rows is a candidate again.
      for (const auto& n : retry) excluded.erase(std::remove(excluded.begin(), excluded.end(), n), excluded.end());
      retry.clear();
    }
    if (outcome == AddOutcome::stop) {
      rep.stop = rep.rejected.empty() || !cand.addable() ? "a report-only candidate" : rep.rejected.back().rejected_because;
      break;
    }
  }
}

}  // namespace detail

template <class Base>
DiscoveryReport<Base> discover(const AugmentedModel<Base>& model0, const VectorX<typename Base::Scalar>& zeta0,
                               const Motion<typename Base::Scalar>& m, const VectorX<typename Base::Scalar>& u,
                               const Split& split, const DiscoveryOptions<typename Base::Scalar>& opt = {},
                               const SimulationError<Base>& simulation_error = {}) {
  using S = typename Base::Scalar;
  const detail::LoopContext<Base> cx(m, u, split, opt, simulation_error);
  const auto& tr = split.train;
  const auto& ho = split.test;
  DiscoveryReport<Base> rep;
  detail::LoopState<Base> st;
  st.model = model0;
  st.zeta = zeta0;
  st.fixed = opt.fit.fixed;
  if (opt.refit_initial) {
    const PhysicalFit<S> pf = cx.fit(st.model, st.zeta, st.fixed);
    st.zeta = pf.zeta;
    st.se = pf.std_error;
  }
  rep.initial_model = st.model;
  rep.initial_zeta = st.zeta;
  st.r_all = cx.residual(st.model, st.zeta);
  rep.residual_before = st.r_all;
  rep.rms_before = rms(select_rows(st.r_all, tr));
  rep.heldout_rms_before = rms(select_rows(st.r_all, ho));
  rep.relative_error_before = double(st.r_all.norm() / u.norm());
  rep.before = localise<S>(select_rows(st.r_all, tr), cx.mtr, opt.localisation);
  rep.sim_error_before = st.sim = cx.simulation_error(st.model, st.zeta);

  const std::vector<Candidate<S>> all = cx.library();
  int step = 0;
  detail::add_effects(cx, st, rep, model0.effects.size(), all, {}, step);
  for (int round = 0;; ++round) {
    if (opt.refine_shapes && !rep.effects.empty()) detail::refine_shapes(cx, st, rep);
    // A report-only candidate ends the loop named but not in the model: nothing to take out then.
    if (rep.effects.size() != st.model.effects.size() - model0.effects.size()) break;
    if (opt.backward_alpha > 0) detail::backward_check(cx, st, rep, model0.effects.size(), all, opt.naming);
    // After an exchange the loop goes on once more: the new effect can make a pick that failed pass.
    if (!opt.exchange || round > 0 || !detail::exchange_check(cx, st, rep, model0.effects.size(), all, opt.naming)) break;
    std::vector<std::string> named;
    for (const auto& e : rep.effects) named.push_back(e.name);
    detail::add_effects(cx, st, rep, model0.effects.size(), all, named, step);
  }
  rep.model = st.model;
  rep.zeta = st.zeta;
  rep.fixed = st.fixed;
  rep.residual_after = st.r_all;
  rep.rms_after = rms(select_rows(st.r_all, tr));
  rep.heldout_rms_after = rms(select_rows(st.r_all, ho));
  rep.relative_error_after = double(st.r_all.norm() / u.norm());
  rep.after = localise<S>(select_rows(st.r_all, tr), cx.mtr, opt.localisation);
  rep.sim_error_after = st.sim = cx.simulation_error(st.model, st.zeta);
  // The honest end: a localised residual that no candidate explains.
  std::vector<std::pair<std::string, double>> closest;
  if (!rep.steps.empty())
    for (const auto& sc : rep.steps.back().scores)
      if (sc.identifiable) closest.push_back({sc.name, sc.fraction});
  std::vector<std::string> names;
  rep.gap = library_gap<S>(select_rows(st.r_all, tr), cx.mtr, detail::training_tangent(cx, st, names), closest, opt.gap);
  return rep;
}

}  // namespace pgnn::discovery
