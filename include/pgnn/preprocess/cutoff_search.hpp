#pragma once
// Cut-off chosen by the model: prepare the record at every cut-off of a grid and keep the one
// whose physical-model validation residual is smallest. Needs a model (pgnn fit and discover know
// it); the model-free default is choose_cutoff() in derivative_filter.hpp.
//
//   auto score = physical_validation_score(model, zeta0);      // cross-validated over blocks
//   auto choice = choose_cutoff_by_model(raw, options, score);  // choice.cutoff_hz, choice.table
// The score is any callable double(const PreparedRecord&); smaller is better.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include "../fit/starting_fit.hpp"
#include "../rows.hpp"
#include "record.hpp"

namespace pgnn::preprocess {

struct CutoffScore {
  double cutoff_hz = 0;
  double score = 0;  // +inf where the record could not be prepared or fitted
};

struct ModelCutoffChoice {
  double cutoff_hz = 0;
  std::vector<CutoffScore> table;
  std::string reason;
  // Set when fewer than half of the grid's cut-offs gave a finite residual (the physical fit
  // failed on some fold): the record barely identifies the model, so the choice is unreliable.
  std::string warning;
  // Without that warning. Where it is false, pgnn fit and discover use the model-free rule instead
  // (a short 5 kHz roll-axis record: the one finite score of 17 at 2250 Hz, 14.3x the best cut-off
  // on an independent record; the model-free rule 1.29x).
  bool reliable() const { return warning.empty(); }
  // Set when the residual still falls at the lowest cut-off the record's length allows: a longer
  // record (or an explicit --cutoff with --edge-samples) may give a better fit.
  std::string limit;
  std::size_t edge_samples = 0;  // dropped at each end at the chosen cut-off (pgnn eval needs more rows)
};

// How the model-based search spans and samples the cut-offs.
struct ModelCutoffOptions {
  int per_octave = 4;               // grid resolution
  double settling_fraction = 0.05;  // lowest cut-off: settling time at most this part of the record
  bool refine = true;               // also try the geometric midpoints next to the best grid point
  double tolerance = 0.02;          // relative: the highest cut-off within it of the best is chosen,
  double max_rise_octaves = 0.75;   // at most this far above the best
  // Where the residual is smallest within an octave of that floor, the search goes on down to
  // settling times of `extended_fraction` of the record, and keeps a lower cut-off only if its
  // residual is at least `extension_gain` smaller: a record then needs more samples in pgnn eval,
  // which is worth it only for a clear gain (0 or extended_fraction <= settling_fraction: none).
  double extended_fraction = 0.125;
  double extension_gain = 0.1;
};

// Log-spaced cut-offs up to 0.45 fs, `per_octave` per octave. The lowest keeps the filter's settling
// time (about 2.5 / fc for order 4 at 1e-3) at most `settling_fraction` of the record at each end
// (a twentieth): the validation residual does not see the samples the edges cost, and a shorter
// record evaluated later (pgnn eval reuses the cut-off and its edges) must not be eaten by them.
// choose_cutoff_by_model goes lower only for a clear gain (ModelCutoffOptions::extended_fraction).
inline std::vector<double> cutoff_grid(double fs, std::size_t n, int per_octave = 4, double settling_fraction = 0.05) {
  std::vector<double> g;
  const double lo = std::max(2.5 * fs / (settling_fraction * double(n)), 1e-4 * fs), hi = 0.45 * fs;
  for (double f = hi; f >= lo; f /= std::pow(2.0, 1.0 / per_octave)) g.insert(g.begin(), f);
  if (g.empty()) g.push_back(hi);
  return g;
}

namespace detail {

// Below the floor: cut-offs down to the extended floor; the lowest grid point moves there only for
// a gain of at least mo.extension_gain. grid and sc stay sorted by cut-off, j indexes the best.
// True when lower cut-offs were evaluated and gave no clear gain.
template <class Evaluate>
bool extend_below_floor(std::vector<double>& grid, std::vector<double>& sc, std::size_t& j, double& best,
                        const ModelCutoffOptions& mo, double Ts, std::size_t n, Evaluate& evaluate) {
  if (!(mo.extended_fraction > mo.settling_fraction) || !(mo.extension_gain > 0)) return false;
  std::vector<double> lower;
  for (double f : cutoff_grid(1 / Ts, n, mo.per_octave, mo.extended_fraction))
    if (f < grid.front() * (1 - 1e-9)) lower.push_back(f);
  if (lower.empty()) return false;
  std::vector<double> ls;
  for (double f : lower) ls.push_back(evaluate(f));
  std::size_t k = 0;
  for (std::size_t i = 1; i < ls.size(); ++i)
    if (ls[i] < ls[k]) k = i;
  if (!(ls[k] < (1 - mo.extension_gain) * best)) return true;  // no clear gain: stay at the floor
  grid.insert(grid.begin(), lower.begin(), lower.end());
  sc.insert(sc.begin(), ls.begin(), ls.end());
  j = k, best = ls[k];
  return false;
}

// The edges the chosen cut-off costs, and a note when the residual still falls at the lowest
// cut-off evaluated (the record's length, not the data, set the smoothing).
inline void note_limits(ModelCutoffChoice& c, const std::vector<double>& grid, const std::vector<double>& sc, std::size_t j,
                        bool lower_tried, const ModelCutoffOptions& mo, int order, double Ts) {
  c.edge_samples = settling_samples(signal::butter_lowpass(order, c.cutoff_hz, 1 / Ts), 1e-3) + 2;
  if (lower_tried || j != 0 || grid.size() < 2 || !(sc[0] < (1 - mo.tolerance) * sc[1])) return;
  char b[400];
  std::snprintf(b, sizeof b,
                "the cross-validated residual still falls at the lowest cut-off this record's length allows "
                "(%.4g Hz: %.4g at it, %.4g at %.4g Hz); a longer record would allow more smoothing and may fit "
                "better (or give --cutoff with --edge-samples)",
                grid[0], sc[0], sc[1], grid[1]);
  c.limit = b;
}

}  // namespace detail

// Several records of one axis (pgnn fit's --data files): every record is prepared at each cut-off
// and the score sees them all (PhysicalValidationScore pools its folds over them), so the choice
// is made for the axis's logs in general rather than for one trajectory. The grid's floor and the
// edge limits follow the shortest record. `score` takes const std::vector<PreparedRecord>&.
template <class Score>
ModelCutoffChoice choose_cutoff_by_model(const std::vector<RawRecord>& raws, const RecordOptions& o, Score&& score,
                                         std::vector<double> grid = {}, const ModelCutoffOptions& mo = {}) {
  if (raws.empty()) throw Error("choose_cutoff_by_model: no record");
  const RawRecord& raw = raws.front();
  if (o.filter_order <= 0) throw Error(raw.source + ": choose_cutoff_by_model: needs a filter (filter order > 0)");
  const double Ts = o.dt > 0 ? o.dt : record_time_grid(raw, o).report.sample_time;
  std::size_t n = raw.position.size();
  for (const RawRecord& r : raws) n = std::min(n, r.position.size());
  const bool default_grid = grid.empty();
  if (default_grid) grid = cutoff_grid(1 / Ts, n, mo.per_octave, mo.settling_fraction);
  ModelCutoffChoice c;
  const auto evaluate = [&](double fc) {
    RecordOptions oo = o;
    oo.cutoff_hz = fc;
    CutoffScore s{fc, std::numeric_limits<double>::infinity()};
    try {
      std::vector<PreparedRecord> prepared;
      for (const RawRecord& r : raws) prepared.push_back(prepare_record(r, oo));
      s.score = score(prepared);
    } catch (const Error&) {
      // Too few samples left at this cut-off (long settling) or a rank-deficient fit: skip it.
    }
    if (!std::isfinite(s.score)) s.score = std::numeric_limits<double>::infinity();
    c.table.push_back(s);
    return s.score;
  };
  std::vector<double> sc;
  for (double fc : grid) sc.push_back(evaluate(fc));
  std::size_t j = 0;
  for (std::size_t i = 1; i < sc.size(); ++i)
    if (sc[i] < sc[j]) j = i;
  double best = sc[j];
  if (!std::isfinite(best))
    throw Error(raw.source + ": no cut-off of the grid gave a finite validation residual (record too short?)");
  const std::size_t finite = std::size_t(std::count_if(sc.begin(), sc.end(), [](double x) { return std::isfinite(x); }));
  if (2 * finite < sc.size()) {
    char w[240];
    std::snprintf(w, sizeof w,
                  "the physical fit failed on some cross-validation fold at %zu of %zu cut-offs: the record barely "
                  "identifies the model, so the chosen cut-off is unreliable (record longer or more varied motion)",
                  sc.size() - finite, sc.size());
    c.warning = w;
  }
  // Within an octave of the floor (not only at it): the score is noisy from one grid point to the next.
  const bool lower_tried = j < std::size_t(std::max(1, mo.per_octave)) && default_grid &&
                           detail::extend_below_floor(grid, sc, j, best, mo, Ts, n, evaluate);
  c.cutoff_hz = grid[j];
  // Between grid points: the residual can change by tens of percent over a grid step where the
  // derivative noise dominates (coarse encoders); the midpoints halve the step near the optimum.
  if (mo.refine) {
    const double fj = grid[j];
    for (std::size_t i : {j - 1, j + 1}) {
      if (i >= grid.size() || !std::isfinite(sc[i])) continue;  // j - 1 wraps around at j = 0
      const double fm = std::sqrt(fj * grid[i]);
      const double s = evaluate(fm);
      if (s < best) best = s, c.cutoff_hz = fm;
    }
  }
  // Above the best, the highest cut-off whose residual stays within the tolerance: where the
  // residual is flat (the input noise dominates), the lowest cut-off sits just above the training
  // record's motion and smooths a record with faster motion (pgnn eval reuses the cut-off); a
  // higher one costs no more than the tolerance here. At most max_rise_octaves above: a flat
  // residual on one record does not stay flat on the next one far above (the derivative noise of
  // a fine encoder's steps at slow motion differs from record to record).
  std::vector<CutoffScore> by_f = c.table;
  std::sort(by_f.begin(), by_f.end(), [](const CutoffScore& a, const CutoffScore& b) { return a.cutoff_hz < b.cutoff_hz; });
  const double chosen_best = c.cutoff_hz, highest = chosen_best * std::pow(2.0, mo.max_rise_octaves) * (1 + 1e-9);
  for (const CutoffScore& s : by_f) {
    if (s.cutoff_hz <= chosen_best) continue;
    if (!(s.score <= (1 + mo.tolerance) * best) || s.cutoff_hz > highest) break;
    c.cutoff_hz = s.cutoff_hz;
  }
  char b[400];
  std::snprintf(b, sizeof b,
                "model: the highest cut-off, %.4g Hz, whose cross-validated residual is within %.3g %% of the smallest, "
                "%.4g at %.4g Hz (at most %.3g octaves above it), over %zu cut-offs from %.4g to %.4g Hz, on %zu record%s",
                c.cutoff_hz, 100 * mo.tolerance, best, chosen_best, mo.max_rise_octaves, c.table.size(), grid.front(),
                grid.back(), raws.size(), raws.size() == 1 ? "" : "s");
  c.reason = b;
  if (lower_tried)
    c.reason += "; lower cut-offs (longer edges) gave less than " + std::to_string(int(100 * mo.extension_gain)) + " % gain";
  detail::note_limits(c, grid, sc, j, lower_tried, mo, o.filter_order, Ts);
  return c;
}

// One record: `score` takes const PreparedRecord&.
template <class Score>
ModelCutoffChoice choose_cutoff_by_model(const RawRecord& raw, const RecordOptions& o, Score&& score,
                                         std::vector<double> grid = {}, const ModelCutoffOptions& mo = {}) {
  return choose_cutoff_by_model(
      std::vector<RawRecord>{raw}, o, [&](const std::vector<PreparedRecord>& r) { return score(r.front()); }, std::move(grid),
      mo);
}

// Cross-validated RMS of the physical fit: the record's kept samples in `blocks` contiguous blocks;
// fold j holds out every block b with b % folds == j and fits on the others, so every sample is
// held out once and the pooled RMS averages over the whole record (one held-out fold alone is
// dominated by the few events it happens to contain, e.g. the starts and stops of point-to-point
// moves). Contiguous blocks keep the filter's smoothing from leaking across. A decimated record is
// fitted through its observation map, as pgnn fit fits it. At most
// max_fit_samples are used per fit and per fold's validation (evenly thinned, shared among the
// records), so a long record stays cheap.
template <class Base>
struct PhysicalValidationScore {
  AugmentedModel<Base> model;
  VectorX<typename Base::Scalar> zeta0;
  PhysicalFitOptions<typename Base::Scalar> fit_options{};
  int blocks = 10, folds = 5;
  Index max_fit_samples = 20000;

  double operator()(const PreparedRecord& r) const { return pooled({&r}); }
  // Several records: fold j holds out the same blocks of every record and fits on the rest of all
  // of them; the RMS is over every record's held-out samples.
  double operator()(const std::vector<PreparedRecord>& rs) const {
    std::vector<const PreparedRecord*> p;
    for (const PreparedRecord& r : rs) p.push_back(&r);
    return pooled(p);
  }

private:
  double pooled(const std::vector<const PreparedRecord*>& rs) const {
    const double inf = std::numeric_limits<double>::infinity();
    if (rs.empty() || folds < 2 || blocks < folds) return inf;
    for (const PreparedRecord* r : rs)
      if (!r->has_input() || r->size() < 4 * blocks) return inf;
    const std::size_t cap = std::size_t(std::max<Index>(1, max_fit_samples / Index(rs.size())));
    const auto thin = [&](const std::vector<Index>& idx) {
      const std::size_t step = std::max<std::size_t>(1, idx.size() / cap);
      std::vector<Index> o;
      for (std::size_t i = 0; i < idx.size(); i += step) o.push_back(idx[i]);
      return o;
    };
    double sse = 0;
    Index count = 0;
    for (int j = 0; j < folds; ++j) {
      std::vector<Motion<double>> mt;
      std::vector<ObservationMap<double>> ot;
      std::vector<std::vector<Index>> va_rows;
      VectorX<double> ut(0);
      for (const PreparedRecord* r : rs) {
        const Index n = r->size();
        std::vector<Index> tr, va;
        for (Index k = 0; k < n; ++k) ((k * blocks / n) % folds == j ? va : tr).push_back(k);
        const std::vector<Index> tr_rows = thin(tr);
        va_rows.push_back(thin(va));
        mt.push_back(select_rows(r->motion, tr_rows));
        // A decimated record is fitted and predicted as pgnn fit does: the model through the
        // record's observation map (parallel decimation), not on the rows alone.
        ot.push_back(select_observed_rows(r->observation, tr_rows));
        const VectorX<double> u = select_rows(r->input, tr_rows);
        ut.conservativeResize(ut.size() + u.size());
        ut.tail(u.size()) = u;
      }
      PhysicalFitOptions<double> fo = fit_options;
      fo.observation = join_observations(ot, mt);
      const PhysicalFit<double> f = starting_fit(model, concatenate(mt), ut, zeta0, fo);  // robust start (roll axis)
      for (std::size_t i = 0; i < rs.size(); ++i) {
        const PreparedRecord& r = *rs[i];
        const VectorX<double> pred = observed_prediction(model, f.zeta, select_observed_rows(r.observation, va_rows[i]),
                                                         select_rows(r.motion, va_rows[i]));
        const VectorX<double> e = pred - select_rows(r.input, va_rows[i]);
        sse += e.squaredNorm(), count += e.size();
      }
    }
    return std::sqrt(sse / double(count));
  }
};

template <class Base>
PhysicalValidationScore<Base> physical_validation_score(const AugmentedModel<Base>& model,
                                                        const VectorX<typename Base::Scalar>& zeta0,
                                                        const PhysicalFitOptions<typename Base::Scalar>& fo = {}) {
  PhysicalValidationScore<Base> s;
  s.model = model;
  s.zeta0 = zeta0;
  s.fit_options = fo;
  return s;
}

// A warning when the acceleration noise, through the model's inertia, is a large part of the
// residual: then the derivative estimate, not the model, limits the fit.
inline std::string derivative_noise_warning(double inertia, double acceleration_noise, double residual_rms) {
  const double part = std::abs(inertia) * acceleration_noise;
  if (!(residual_rms > 0) || !(part > 0.5 * residual_rms)) return {};
  char b[240];
  std::snprintf(b, sizeof b,
                "derivative noise dominates the residual: inertia x acceleration noise = %.3g against a residual RMS "
                "of %.3g; a finer encoder or decimation would help more than a richer model",
                part, residual_rms);
  return b;
}

// derivative_noise_warning() for a record prepared with options `o` (its cut-off given or chosen):
// the physical fit's residual; the model's inertia (df/dqdd, RMS over the record), the larger of
// its values fitted at this cut-off and at the noise-floor rule's (noise in qdd biases the
// fitted inertia towards 0, which would hide the very noise it multiplies); the acceleration
// noise of the position's noise floor (choose_cutoff()'s estimate, taken as white) through the
// filter and the second difference. Empty without a filter, an input or a measurable noise floor.
template <class Base>
std::string check_derivative_noise(const AugmentedModel<Base>& model, const VectorX<double>& zeta0, const RawRecord& raw,
                                   const RecordOptions& o, const PhysicalFitOptions<double>& fo = {}) {
  const PreparedRecord r = prepare_record(raw, o);
  if (!r.has_input() || !(r.cutoff_hz > 0) || raw.position.size() < 64 || r.size() < 2) return {};
  const std::vector<double> q = detail::model_position(raw, o);
  const double fs = 1 / r.sample_time;
  const CutoffChoice floor_rule = choose_cutoff(q, fs);
  const double density = 2 * floor_rule.noise_variance / fs;
  if (!(density > 0)) return {};
  const double acc = detail::acceleration_noise_std(signal::butter_lowpass(o.filter_order, r.cutoff_hz, fs), density, fs);
  // Fit on a prepared record; its residual RMS and the model's inertia there.
  const auto fit_at = [&](const PreparedRecord& p) {
    const PhysicalFit<double> f = starting_fit(model, p.motion, p.input, zeta0, fo);
    const VectorX<double> f0 = model.evaluate(p.motion, f.zeta);
    Motion<double> m1 = p.motion;
    m1.qdd.array() += 1;
    const double n = double(p.size());
    return std::pair<double, double>{std::sqrt((f0 - p.input).squaredNorm() / n),
                                     std::sqrt((model.evaluate(m1, f.zeta) - f0).squaredNorm() / n)};
  };
  const auto [rms, inertia_here] = fit_at(r);
  double inertia = inertia_here;
  if (floor_rule.cutoff_hz < r.cutoff_hz) {
    RecordOptions lower = o;
    lower.cutoff_hz = floor_rule.cutoff_hz;
    try {
      inertia = std::max(inertia, fit_at(prepare_record(raw, lower)).second);
    } catch (const Error&) {
      // The record is too short for that cut-off's edges: the inertia at this cut-off stands.
    }
  }
  return derivative_noise_warning(inertia, acc, rms);
}

}  // namespace pgnn::preprocess
