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
  std::string warning;  // set when derivative noise, not the model, dominates the residual
};

// How the model-based search spans and samples the cut-offs.
struct ModelCutoffOptions {
  int per_octave = 4;               // grid resolution
  double settling_fraction = 0.05;  // lowest cut-off: settling time at most this part of the record
  bool refine = true;               // also try the geometric midpoints next to the best grid point
  double tolerance = 0.02;          // relative: the highest cut-off within it of the best is chosen
};

// Log-spaced cut-offs up to 0.45 fs, `per_octave` per octave. The lowest keeps the filter's settling
// time (about 2.5 / fc for order 4 at 1e-3) at most `settling_fraction` of the record at each end
// (a twentieth): the validation residual does not see the samples the edges cost, and a shorter
// record evaluated later (pgnn eval reuses the cut-off) must not be eaten by them. Short records
// with a coarse encoder would be better filtered lower (an eighth of the record: see
// docs/preprocessing.md), but then a 500-sample trajectory is refused by pgnn eval after a fit on
// 3,000 samples.
inline std::vector<double> cutoff_grid(double fs, std::size_t n, int per_octave = 4, double settling_fraction = 0.05) {
  std::vector<double> g;
  const double lo = std::max(2.5 * fs / (settling_fraction * double(n)), 1e-4 * fs), hi = 0.45 * fs;
  for (double f = hi; f >= lo; f /= std::pow(2.0, 1.0 / per_octave)) g.insert(g.begin(), f);
  if (g.empty()) g.push_back(hi);
  return g;
}

template <class Score>
ModelCutoffChoice choose_cutoff_by_model(const RawRecord& raw, const RecordOptions& o, Score&& score,
                                         std::vector<double> grid = {}, const ModelCutoffOptions& mo = {}) {
  if (o.filter_order <= 0) throw Error(raw.source + ": choose_cutoff_by_model: needs a filter (filter order > 0)");
  const double Ts = o.dt > 0 ? o.dt : make_time_grid(raw.time, raw.source, raw.time_column, o.time).report.sample_time;
  if (grid.empty()) grid = cutoff_grid(1 / Ts, raw.position.size(), mo.per_octave, mo.settling_fraction);
  ModelCutoffChoice c;
  const auto evaluate = [&](double fc) {
    RecordOptions oo = o;
    oo.cutoff_hz = fc;
    CutoffScore s{fc, std::numeric_limits<double>::infinity()};
    try {
      s.score = score(prepare_record(raw, oo));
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
  c.cutoff_hz = grid[j];
  if (!std::isfinite(best))
    throw Error(raw.source + ": no cut-off of the grid gave a finite validation residual (record too short?)");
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
  // higher one costs no more than the tolerance here.
  std::vector<CutoffScore> by_f = c.table;
  std::sort(by_f.begin(), by_f.end(), [](const CutoffScore& a, const CutoffScore& b) { return a.cutoff_hz < b.cutoff_hz; });
  const double chosen_best = c.cutoff_hz;
  for (const CutoffScore& s : by_f) {
    if (s.cutoff_hz <= chosen_best) continue;
    if (!(s.score <= (1 + mo.tolerance) * best)) break;
    c.cutoff_hz = s.cutoff_hz;
  }
  char b[200];
  std::snprintf(b, sizeof b,
                "model: the highest cut-off, %.4g Hz, whose cross-validated residual is within %.3g %% of the smallest, "
                "%.4g at %.4g Hz, over %zu cut-offs from %.4g to %.4g Hz",
                c.cutoff_hz, 100 * mo.tolerance, best, chosen_best, c.table.size(), grid.front(), grid.back());
  c.reason = b;
  return c;
}

// Cross-validated RMS of the physical fit: the record's kept samples in `blocks` contiguous blocks;
// fold j holds out every block b with b % folds == j and fits on the others, so every sample is
// held out once and the pooled RMS averages over the whole record (one held-out fold alone is
// dominated by the few events it happens to contain, e.g. the starts and stops of point-to-point
// moves). Contiguous blocks keep the filter's smoothing from leaking across. At most
// max_fit_samples are used per fit and per fold's validation (evenly thinned), so a long record
// stays cheap.
template <class Base>
struct PhysicalValidationScore {
  AugmentedModel<Base> model;
  VectorX<typename Base::Scalar> zeta0;
  PhysicalFitOptions<typename Base::Scalar> fit_options{};
  int blocks = 10, folds = 5;
  Index max_fit_samples = 20000;

  double operator()(const PreparedRecord& r) const {
    const Index n = r.size();
    if (!r.has_input() || n < 4 * blocks || folds < 2 || blocks < folds) return std::numeric_limits<double>::infinity();
    const auto thin = [&](const std::vector<Index>& idx) {
      const std::size_t step = std::max<std::size_t>(1, idx.size() / std::size_t(max_fit_samples));
      std::vector<Index> o;
      for (std::size_t i = 0; i < idx.size(); i += step) o.push_back(idx[i]);
      return o;
    };
    double sse = 0;
    Index count = 0;
    for (int j = 0; j < folds; ++j) {
      std::vector<Index> tr, va;
      for (Index k = 0; k < n; ++k) ((k * blocks / n) % folds == j ? va : tr).push_back(k);
      const std::vector<Index> tr_rows = thin(tr), va_rows = thin(va);
      const Motion<double> mt = select_rows(r.motion, tr_rows), mv = select_rows(r.motion, va_rows);
      const VectorX<double> ut = select_rows(r.input, tr_rows), uv = select_rows(r.input, va_rows);
      const PhysicalFit<double> f = starting_fit(model, mt, ut, zeta0, fit_options);  // robust start (roll axis)
      const VectorX<double> e = model.evaluate(mv, f.zeta) - uv;
      sse += e.squaredNorm(), count += e.size();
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
                "of %.3g; a lower cut-off, a finer encoder or decimation would help more than a richer model",
                part, residual_rms);
  return b;
}

}  // namespace pgnn::preprocess
