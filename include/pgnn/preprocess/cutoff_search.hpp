#pragma once
// Cut-off chosen by the model: prepare the record at every cut-off of a grid and keep the one
// whose physical-model validation residual is smallest. Needs a model (pgnn fit and discover know
// it); the model-free default is choose_cutoff() in derivative_filter.hpp.
//
//   auto score = physical_validation_score(model, zeta0);      // fit on blocks, RMS on others
//   auto choice = choose_cutoff_by_model(raw, options, score);  // choice.cutoff_hz, choice.table
// The score is any callable double(const PreparedRecord&); smaller is better.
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

// Log-spaced cut-offs up to 0.45 fs, `per_octave` per octave. The lowest keeps the filter's settling
// time (about 2.5 / fc for order 4) at most a twentieth of the record at each end, as the model-free
// rule does with an eighth: the validation residual does not see the samples the edges cost, and a
// record evaluated later (pgnn eval reuses the cut-off) must not be eaten by them.
inline std::vector<double> cutoff_grid(double fs, std::size_t n, int per_octave = 2) {
  std::vector<double> g;
  const double lo = std::max(50.0 * fs / double(n), 2e-4 * fs), hi = 0.45 * fs;
  for (double f = hi; f >= lo; f /= std::pow(2.0, 1.0 / per_octave)) g.insert(g.begin(), f);
  if (g.empty()) g.push_back(hi);
  return g;
}

template <class Score>
ModelCutoffChoice choose_cutoff_by_model(const RawRecord& raw, const RecordOptions& o, Score&& score,
                                         std::vector<double> grid = {}) {
  if (o.filter_order <= 0) throw Error(raw.source + ": choose_cutoff_by_model: needs a filter (filter order > 0)");
  if (grid.empty()) {
    const double Ts = o.dt > 0 ? o.dt : make_time_grid(raw.time, raw.source, raw.time_column, o.time).report.sample_time;
    grid = cutoff_grid(1 / Ts, raw.position.size());
  }
  ModelCutoffChoice c;
  c.cutoff_hz = 0;
  double best = std::numeric_limits<double>::infinity();
  for (double fc : grid) {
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
    if (s.score < best) best = s.score, c.cutoff_hz = fc;
  }
  if (!std::isfinite(best))
    throw Error(raw.source + ": no cut-off of the grid gave a finite validation residual (record too short?)");
  char b[200];
  std::snprintf(b, sizeof b, "model: smallest validation residual %.4g at %.4g Hz over %zu cut-offs from %.4g to %.4g Hz",
                best, c.cutoff_hz, grid.size(), grid.front(), grid.back());
  c.reason = b;
  return c;
}

// Validation RMS of the physical fit: the record's kept samples in `blocks` contiguous blocks, every
// `every`-th block held out (contiguous blocks keep the filter's smoothing from leaking across).
// At most max_fit_samples are used for the fit (evenly thinned), so a long record stays cheap.
template <class Base>
struct PhysicalValidationScore {
  AugmentedModel<Base> model;
  VectorX<typename Base::Scalar> zeta0;
  PhysicalFitOptions<typename Base::Scalar> fit_options{};
  int blocks = 10, every = 5;
  Index max_fit_samples = 20000;

  double operator()(const PreparedRecord& r) const {
    const Index n = r.size();
    if (!r.has_input() || n < 4 * blocks) return std::numeric_limits<double>::infinity();
    std::vector<Index> tr, va;
    for (Index k = 0; k < n; ++k) ((k * blocks / n) % every == every - 1 ? va : tr).push_back(k);
    const auto thin = [&](const std::vector<Index>& idx) {
      const std::size_t step = std::max<std::size_t>(1, idx.size() / std::size_t(max_fit_samples));
      std::vector<Index> o;
      for (std::size_t i = 0; i < idx.size(); i += step) o.push_back(idx[i]);
      return o;
    };
    const std::vector<Index> tr_rows = thin(tr), va_rows = thin(va);
    const Motion<double> mt = select_rows(r.motion, tr_rows), mv = select_rows(r.motion, va_rows);
    const VectorX<double> ut = select_rows(r.input, tr_rows), uv = select_rows(r.input, va_rows);
    const PhysicalFit<double> f = starting_fit(model, mt, ut, zeta0, fit_options);  // robust start (roll axis)
    const VectorX<double> e = model.evaluate(mv, f.zeta) - uv;
    return std::sqrt(e.squaredNorm() / double(e.size()));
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
