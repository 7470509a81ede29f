#pragma once
// One logged record (one file) -> Motion and input, with every choice sized from the record:
//  1. time: put on a uniform grid (time_grid.hpp: jitter, dropped and doubled samples repaired,
//     backward time and long gaps refused; record_rows makes the pieces between them records of
//     their own, find_time_breaks), or a given sample time;
//  2. position and input scaled (unit conversion, input gain);
//  3. the position low-passed by a zero-phase Butterworth whose cut-off is chosen from the record
//     (derivative_filter.hpp) unless given, padded by its settling time;
//  4. qd, qdd by central differences;
//  5. decimation by N: q, qd, qdd and the input through the anti-alias filter of Matlab's decimate
//     (8th-order Chebyshev I at 0.8 x the new Nyquist frequency, zero-phase), then every N-th
//     sample; pick_every takes every N-th sample without a filter;
//  6. edges dropped: the settling time of the filters used (or a given count).
// With decimation the record also holds its observation map (observation.hpp): the full-rate motion
// of step 4 and the map of step 5/6, so that a model's columns can be filtered exactly like the input.
// Preset idim-ls is the published EMPS IDIM-LS preprocessing (Janot et al. 2019): Butterworth at
// fs/10 unless given, Matlab padding, diffcent derivatives, rows from edge_samples on (q_f(50:end)),
// Matlab decimate(., N) of q, qd, qdd and the input (N: decimate, default 10).
// Records are prepared one by one and joined with concatenate() (types.hpp), so that nothing is
// filtered or differentiated across a seam. Offline API: allocates and throws pgnn::Error.
#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "../error.hpp"
#include "../io/json.hpp"
#include "../signal/butterworth.hpp"
#include "../signal/decimate.hpp"
#include "../types.hpp"
#include "derivative_filter.hpp"
#include "observation.hpp"
#include "time_grid.hpp"

namespace pgnn::preprocess {

// Sample times from this on [s] draw a warning that the time column may not be in seconds.
constexpr double kSlowSampleTime = 0.05;
// A position read as logged (position_scale 1) that holds whole numbers only, over a span of at
// least this many, draws a warning that it may be encoder counts.
constexpr double kCountsSpan = 64;
// The shortest records prepare_record takes: samples kept after the edges, samples to choose the
// cut-off from (the noise floor), and idim-ls rows per decimation step after its edge.
constexpr std::size_t kMinKeptSamples = 10, kMinCutoffChoiceSamples = 64, kMinIdimRowsPerStep = 100;

struct RecordOptions {
  std::string preset = "none";  // "none" | "idim-ls"
  int filter_order = 4;         // 0: no filter
  double cutoff_hz = 0;         // 0: chosen from the record (choose_cutoff)
  long edge_samples = -1;       // -1: the filters' settling time
  int decimate = 1;             // with anti-alias filter (idim-ls: 0 means 10)
  int pick_every = 1;           // without filter
  double position_scale = 1;    // e.g. pi/180 for degrees
  double input_scale = 1;
  double time_scale = 1;  // seconds per unit of the time column, e.g. 1e-3 for ms
  double dt = 0;          // > 0: sample time given [s], the time column is not used
  TimeGridOptions time;
  CutoffCriterion criterion;
};

json::Value to_json(const RecordOptions& o);
RecordOptions record_options_from_json(const json::Value& j);

// The columns of one record; time empty when the sample time is given (RecordOptions::dt).
struct RawRecord {
  std::string source = "record";  // file name, for messages
  std::size_t header_line = 1;    // file line of the column names (csv::Table::header_line), for messages
  std::string time_column = "t", position_column = "q", input_column = "u";
  std::vector<double> time, position, input;  // input may be empty; NaN is a missing value (fill_missing)
  std::string input_unit;                     // the unit the log states for the input, as written ("" if none)
  std::vector<std::string> warnings;          // repairs made while reading (fill_missing); prepare_record passes them on
};

struct PreparedRecord {
  Motion<double> motion;
  VectorX<double> input;                // size 0 without an input column
  VectorX<double> time;                 // grid time of each kept sample [s]
  std::vector<std::size_t> grid_index;  // index on the time grid of each kept sample
  double sample_time = 0, kept_sample_time = 0;
  double cutoff_hz = 0;  // used (0: no filter)
  std::string cutoff_reason;
  std::size_t edge_begin = 0, edge_end = 0;
  TimeGridReport time_report;     // rows_in == 0 when dt was given
  double acceleration_noise = 0;  // std of the filtered qdd's noise, from the noise floor (0: unknown)
  RecordOptions options;          // as given
  std::vector<std::string> warnings;
  ObservationMap<double> observation;  // with decimation: full-rate motion and its map to the rows (else empty)

  bool has_input() const { return input.size() > 0; }
  Index size() const { return motion.size(); }
  // The options with every automatic choice fixed: preparing the record again with them gives the
  // same samples (what `pgnn eval` must reuse).
  RecordOptions resolved_options() const;
  json::Value describe() const;
};

namespace detail {

// An angle logged modulo a turn (an encoder read as [-pi, pi) or [0, 2 pi)) jumps by a full turn
// between two samples. No axis moves a turn in one sample while its other steps are far smaller,
// so such a jump is unwrapped: the later samples shift by the turns. Returns the jumps found and
// the first one's sample.
struct Unwrapped {
  std::size_t jumps = 0, first = 0;
};
inline Unwrapped unwrap_turns(std::vector<double>& q) {
  constexpr double turn = 6.283185307179586;
  Unwrapped w;
  if (q.size() < 3) return w;
  std::vector<double> a(q.size() - 1);
  for (std::size_t i = 1; i < q.size(); ++i) a[i - 1] = std::abs(q[i] - q[i - 1]);
  const std::size_t k99 = std::size_t(0.99 * double(a.size() - 1));
  std::nth_element(a.begin(), a.begin() + std::ptrdiff_t(k99), a.end());
  const double tol = std::max(10 * a[k99], 1e-3 * turn);  // what the motion's own steps can be
  if (tol >= turn / 4) return w;                          // too fast to tell a jump from motion
  double shift = 0;
  double prev = q[0];
  for (std::size_t i = 1; i < q.size(); ++i) {
    const double d = q[i] - prev;
    prev = q[i];
    const double turns = std::round(d / turn);
    if (turns != 0 && std::abs(d) >= turn / 2 && std::abs(d - turns * turn) <= tol) {
      if (w.jumps++ == 0) w.first = i;
      shift -= turns * turn;
    }
    q[i] += shift;
  }
  return w;
}

// The logged position in the model's unit (position_scale), unwrapped where it was logged modulo
// a turn: the samples every step of prepare_record starts from.
inline std::vector<double> model_position(const RawRecord& raw, const RecordOptions& o, Unwrapped* w = nullptr) {
  std::vector<double> q = raw.position;
  for (double& x : q) x *= o.position_scale;
  const Unwrapped found = unwrap_turns(q);
  if (w) *w = found;
  return q;
}

inline VectorX<double> pick(const std::vector<double>& x, std::size_t begin, std::size_t end, std::size_t step) {
  VectorX<double> v(Index(end > begin ? (end - begin + step - 1) / step : 0));
  for (Index k = 0; k < v.size(); ++k) v(k) = x[begin + std::size_t(k) * step];
  return v;
}

// Matlab decimate's anti-alias filter, scaled to unit DC gain (an even-order Chebyshev I starts at
// the bottom of its ripple, which would shrink q, qd, qdd and u by 1.2 % after two passes).
inline signal::SosFilter anti_alias_filter(int factor) {
  signal::SosFilter aa = signal::cheby1_lowpass(8, 0.05, 0.8 / factor);
  const double dc = std::real(signal::frequency_response(aa, 0.0, 1.0));
  for (double& c : aa.sections.front().b) c /= dc;
  return aa;
}

// Noise std of qdd after zero-phase filtering (|H|^2) and second differences, for white position
// noise of one-sided density N: N * integral of |H(f)|^4 |D2(f)|^2 df over [0, fs/2].
inline double acceleration_noise_std(const signal::SosFilter& f, double N, double fs) {
  const double pi = 3.14159265358979323846, dt = 1 / fs;
  const int steps = 4000;
  double s = 0;
  for (int i = 0; i < steps; ++i) {
    const double fr = (i + 0.5) / steps * fs / 2;
    const double h2 = std::norm(signal::frequency_response(f, fr, fs));
    const double d2 = (2 - 2 * std::cos(2 * pi * fr * dt)) / (dt * dt);
    s += N * h2 * h2 * d2 * d2 * (fs / 2 / steps);
  }
  return std::sqrt(s);
}

}  // namespace detail

// The record's time grid, its time column read in units of RecordOptions::time_scale.
inline TimeGrid record_time_grid(const RawRecord& raw, const RecordOptions& o) {
  TimeGridOptions to = o.time;
  to.seconds_per_unit = o.time_scale;
  return make_time_grid(raw.time, raw.source, raw.time_column, to, raw.header_line, {&raw.position, &raw.input});
}

namespace detail {

// The first NaN of a column, or x.size().
inline std::size_t first_missing(const std::vector<double>& x) {
  return std::size_t(std::find_if(x.begin(), x.end(), [](double v) { return std::isnan(v); }) - x.begin());
}

}  // namespace detail

// Missing values (NaN: a logger's lost sample, csv::Options::missing_as_nan) in the time, position
// and input columns, repaired as the time grid repairs a dropped sample: rows at the end of the
// record with a missing value are dropped; inside it, a run of at most max_gap_samples - 1 rows is
// filled by linear interpolation (the time by row, the position and input in time). A missing value
// in the first row, or a longer run, cannot be repaired and is an error naming the column and
// rows. Adds a warning saying what was done; a record without NaN is returned as it is.
inline RawRecord fill_missing(RawRecord raw, const TimeGridOptions& o = {}) {
  std::vector<std::vector<double>*> cols{&raw.time, &raw.position, &raw.input};
  const std::string names[] = {"time column '" + raw.time_column + "'", "position column '" + raw.position_column + "'",
                               "input column '" + raw.input_column + "'"};
  std::size_t n = raw.position.size();
  for (const auto* c : cols)
    if (!c->empty() && c->size() != n) return raw;  // prepare_record names the mismatch
  // Trailing rows with a missing value: a log that stopped mid-sample.
  std::size_t end = n;
  while (end > 0 &&
         std::any_of(cols.begin(), cols.end(), [&](const auto* c) { return !c->empty() && std::isnan((*c)[end - 1]); }))
    --end;
  const std::size_t dropped = n - end;
  std::vector<bool> filled_row(end, false);
  std::size_t first = n;
  for (std::size_t c = 0; c < 3; ++c) {
    std::vector<double>& x = *cols[c];
    if (x.empty()) continue;
    x.resize(end);
    for (std::size_t i = detail::first_missing(x); i < x.size();) {
      std::size_t j = i;
      while (j < x.size() && std::isnan(x[j])) ++j;  // rows i..j-1 missing; j < end by the trimming
      const std::string rows = detail::at_row(i, raw.header_line);
      if (i == 0)
        throw Error(raw.source + ": " + names[c] + ": missing value at " + rows +
                    ": a missing value in the first row cannot be interpolated; delete the row");
      if (long(j - i) + 1 > o.max_gap_samples)
        throw Error(raw.source + ": " + names[c] + ": " + std::to_string(j - i) + " missing values in a row from " + rows +
                    ": more than the " + std::to_string(o.max_gap_samples - 1) +
                    " that are filled by interpolation (TimeGridOptions::max_gap_samples, pgnn --max-gap); split the log there");
      // The time by row; the others against the time where it is logged, else by row.
      const bool by_time = c > 0 && !raw.time.empty();
      const double xa = x[i - 1], xb = x[j];
      for (std::size_t k = i; k < j; ++k) {
        const double w =
            by_time ? (raw.time[k] - raw.time[i - 1]) / (raw.time[j] - raw.time[i - 1]) : double(k - i + 1) / double(j - i + 1);
        x[k] = xa + w * (xb - xa);
      }
      std::fill(filled_row.begin() + std::ptrdiff_t(i), filled_row.begin() + std::ptrdiff_t(j), true);
      first = std::min(first, i);
      for (i = j; i < x.size() && !std::isnan(x[i]);) ++i;
    }
  }
  const auto filled = std::size_t(std::count(filled_row.begin(), filled_row.end(), true));
  if (dropped > 0 || filled > 0) {
    std::string w = raw.source + ": missing values:";
    if (filled > 0)
      w += " " + std::to_string(filled) + " row(s) filled by linear interpolation (the first at " +
           detail::at_row(first, raw.header_line) + ")";
    if (dropped > 0)
      w += std::string(filled > 0 ? ";" : "") + " the last " + std::to_string(dropped) + " row(s) dropped (from " +
           detail::at_row(end, raw.header_line) + ")";
    raw.warnings.push_back(w);
  }
  return raw;
}

inline PreparedRecord prepare_record(const RawRecord& raw, const RecordOptions& o) {
  const std::string& src = raw.source;
  if (o.preset != "none" && o.preset != "idim-ls")
    throw Error(src + ": preprocessing preset '" + o.preset + "': expected none or idim-ls");
  if (o.decimate < 0 || o.pick_every < 1 || o.filter_order < 0 || o.filter_order > 8)
    throw Error(src + ": preprocessing: expected decimate >= 0, pick_every >= 1 and a filter order 0..8");
  if (!(o.time_scale > 0) || !std::isfinite(o.time_scale))
    throw Error(src + ": preprocessing: expected a positive time scale (seconds per unit of the time column), got " +
                detail::fmt(o.time_scale));
  const bool idim = o.preset == "idim-ls";
  PreparedRecord r;
  r.options = o;
  r.warnings = raw.warnings;
  std::vector<double> u = raw.input;
  if (!u.empty() && u.size() != raw.position.size())
    throw Error(src + ": the input column '" + raw.input_column + "' has " + std::to_string(u.size()) +
                " values, the position column " + std::to_string(raw.position.size()));
  for (const auto& [x, name] : {std::pair{&raw.position, raw.position_column}, std::pair{&raw.input, raw.input_column}}) {
    const std::size_t i = detail::first_missing(*x);
    if (i < x->size())
      throw Error(src + ": column '" + name + "': missing value (NaN) at " + detail::at_row(i, raw.header_line) +
                  "; fill_missing repairs short runs");
  }
  // 0. The position in the model's unit, and an angle logged modulo a turn unwrapped on the logged
  // rows (interpolating onto the time grid first would put a sample inside the jump).
  detail::Unwrapped w;
  std::vector<double> q = detail::model_position(raw, o, &w);
  if (w.jumps > 0)
    r.warnings.push_back(src + ": position column '" + raw.position_column + "': " + std::to_string(w.jumps) +
                         " jump(s) of a full turn between two samples (the first at data row " + std::to_string(w.first + 1) +
                         "): the angle was logged modulo a turn, and is unwrapped");
  // Whole numbers over a wide span are encoder counts far more often than rad or m: read as
  // either, the model's parameters come out scaled by the count size, with no error.
  if (o.position_scale == 1 && !raw.position.empty() &&
      std::all_of(raw.position.begin(), raw.position.end(), [](double x) { return x == std::round(x); })) {
    const auto [lo, hi] = std::minmax_element(raw.position.begin(), raw.position.end());
    if (*hi - *lo >= kCountsSpan)
      r.warnings.push_back(src + ": position column '" + raw.position_column + "': whole numbers only, spanning " +
                           detail::fmt(*hi - *lo, "%.0f") +
                           ": if they are encoder counts, give the size of a count (pgnn --position-scale, "
                           "RecordOptions::position_scale), e.g. 6.283185307179586/4096 rad for 4096 counts per turn");
  }
  // 1. Time.
  std::vector<double> time;
  if (o.dt > 0) {
    r.sample_time = o.dt;
    time.resize(q.size());
    for (std::size_t i = 0; i < q.size(); ++i) time[i] = o.dt * double(i);
  } else {
    if (raw.time.size() != q.size())
      throw Error(src + ": the time column '" + raw.time_column + "' has " + std::to_string(raw.time.size()) +
                  " values, the position column " + std::to_string(q.size()));
    const TimeGrid g = record_time_grid(raw, o);
    r.time_report = g.report;
    r.sample_time = g.report.sample_time;
    time = g.time;
    q = g.apply(q);
    if (!u.empty()) u = g.apply(u);
    if (g.report.resampled || g.report.clock_step > 0 || g.report.float32_time)
      r.warnings.push_back(src + ": time column '" + raw.time_column + "': " + g.report.summary());
    // A motion log sampled this slowly is more likely a time column in ms read as seconds (the
    // model's mass would come out 10^6 times too large).
    if (r.sample_time >= kSlowSampleTime) {
      // Whole numbers in steps of one may as well be a sample counter, for which --dt is the way.
      const bool counter = std::abs(r.sample_time / o.time_scale - 1) < 1e-9 &&
                           std::all_of(raw.time.begin(), raw.time.end(), [](double x) { return x == std::round(x); });
      r.warnings.push_back(src + ": time column '" + raw.time_column + "': the sample time is " +
                           detail::fmt(r.sample_time, "%.6g") +
                           " s, slow for a motion log: if the column is not in seconds, give its unit "
                           "(pgnn --time-unit ms|us|ns, RecordOptions::time_scale)" +
                           (counter ? "; if it counts samples (0, 1, 2, ...), give the sample time instead (pgnn --dt "
                                      "SECONDS, RecordOptions::dt)"
                                    : ""));
    }
  }
  const double fs = 1 / r.sample_time;
  const std::size_t n = q.size();
  if (n < 4) throw Error(src + ": too few samples: " + std::to_string(n) + " data rows, expected at least 4");
  // 2. Scaling.
  for (double& x : u) x *= o.input_scale;
  // 3. Derivative filter.
  signal::SosFilter flt;
  double noise_density = 0;
  if (o.filter_order > 0) {
    if (o.cutoff_hz > 0) {
      r.cutoff_hz = o.cutoff_hz;
      r.cutoff_reason = "given";
    } else if (idim) {
      r.cutoff_hz = fs / 10;
      r.cutoff_reason = "idim-ls preset: fs / 10";
    } else {
      if (n < kMinCutoffChoiceSamples)
        throw Error(src + ": too few samples: " + std::to_string(n) + " data rows, expected at least " +
                    std::to_string(kMinCutoffChoiceSamples) +
                    " to choose the cut-off from the log (give the cut-off and "
                    "the edge samples, --cutoff and --edge-samples, for shorter logs)");
      CutoffCriterion c = o.criterion;
      c.order = o.filter_order;
      const CutoffChoice ch = choose_cutoff(q, fs, c);
      r.cutoff_hz = ch.cutoff_hz;
      r.cutoff_reason = ch.reason;
      noise_density = 2 * ch.noise_variance / fs;  // as white noise
    }
    if (!(r.cutoff_hz < fs / 2))
      throw Error(src + ": cut-off " + json::detail::format_number(r.cutoff_hz) +
                  " Hz: expected a cut-off below the Nyquist frequency " + json::detail::format_number(fs / 2) +
                  " Hz of this log (sample time " + json::detail::format_number(r.sample_time) + " s)");
    flt = signal::butter_lowpass(o.filter_order, r.cutoff_hz, fs);
    const std::size_t need = idim ? std::size_t(signal::matlab_padlen(flt)) + 1 : 4;
    if (n < need) throw Error(src + ": too few samples for the filter: " + std::to_string(n));
    q = idim ? signal::filtfilt(flt, q, signal::matlab_padlen(flt)) : filtfilt_settled(flt, q);
    if (noise_density > 0) r.acceleration_noise = detail::acceleration_noise_std(flt, noise_density, fs);
  }
  // 4. Derivatives.
  std::vector<double> qd, qdd;
  if (idim) {
    qd = signal::diffcent(q, r.sample_time);
    qdd = signal::diffcent(qd, r.sample_time);
  } else {
    qd = signal::central_difference(q, r.sample_time);
    qdd = signal::second_difference(q, r.sample_time);
  }
  // 5./6. Decimation and edges.
  const int dec = idim && o.decimate == 0 ? 10 : std::max(1, o.decimate);
  const std::size_t step = std::size_t(dec) * std::size_t(o.pick_every);
  std::size_t b = 0, e = 0;
  std::vector<std::size_t> rows;  // grid indices kept
  if (idim) {
    b = o.edge_samples >= 0 ? std::size_t(std::max<long>(0, o.edge_samples - 1)) : 49;
    e = 0;
    if (n < b + kMinIdimRowsPerStep * std::size_t(dec))
      throw Error(src + ": too few samples for the idim-ls preset: " + std::to_string(n) + " rows, expected at least " +
                  std::to_string(b + kMinIdimRowsPerStep * std::size_t(dec)));
    const auto inner = [&](const std::vector<double>& x) { return std::vector<double>(x.begin() + std::ptrdiff_t(b), x.end()); };
    q = inner(q), qd = inner(qd), qdd = inner(qdd), time = inner(time);
    if (!u.empty()) u = inner(u);
    const auto kept = signal::matlab_decimate_rows(q.size(), dec);
    if (dec > 1) {
      r.observation.full =
          Motion<double>{detail::pick(q, 0, q.size(), 1), detail::pick(qd, 0, qd.size(), 1), detail::pick(qdd, 0, qdd.size(), 1)};
      const std::size_t every = std::size_t(o.pick_every);
      r.observation.apply = [dec, every](const VectorX<double>& x) {
        const std::vector<double> y = signal::matlab_decimate(std::vector<double>(x.data(), x.data() + x.size()), dec);
        return detail::pick(y, 0, y.size(), every);
      };
    }
    q = signal::matlab_decimate(q, dec), qd = signal::matlab_decimate(qd, dec), qdd = signal::matlab_decimate(qdd, dec);
    if (!u.empty()) u = signal::matlab_decimate(u, dec);
    std::vector<double> tk;
    for (std::size_t i = 0; i < kept.size(); i += std::size_t(o.pick_every))
      rows.push_back(b + kept[i]), tk.push_back(time[kept[i]]);
    r.motion = Motion<double>{detail::pick(q, 0, q.size(), std::size_t(o.pick_every)),
                              detail::pick(qd, 0, qd.size(), std::size_t(o.pick_every)),
                              detail::pick(qdd, 0, qdd.size(), std::size_t(o.pick_every))};
    if (!u.empty()) r.input = detail::pick(u, 0, u.size(), std::size_t(o.pick_every));
    r.time = Eigen::Map<const VectorX<double>>(tk.data(), Index(tk.size()));
  } else {
    std::size_t settle = o.filter_order > 0 ? settling_samples(flt, 1e-3) : 0;
    const signal::SosFilter aa = dec > 1 ? detail::anti_alias_filter(dec) : signal::SosFilter{};
    if (dec > 1) {
      r.observation.full = Motion<double>{detail::pick(q, 0, n, 1), detail::pick(qd, 0, n, 1), detail::pick(qdd, 0, n, 1)};
      q = filtfilt_settled(aa, q), qd = filtfilt_settled(aa, qd), qdd = filtfilt_settled(aa, qdd);
      if (!u.empty()) u = filtfilt_settled(aa, u);
      settle = std::max(settle, settling_samples(aa, 1e-3));
    }
    b = e = o.edge_samples >= 0 ? std::size_t(o.edge_samples) : settle + 2;
    if (dec > 1) {
      r.observation.apply = [aa, b, e, step, n](const VectorX<double>& x) {
        if (std::size_t(x.size()) != n)
          throw Error("observation map: expected a full-rate column of " + std::to_string(n) + " samples");
        return detail::pick(filtfilt_settled(aa, std::vector<double>(x.data(), x.data() + x.size())), b, n - e, step);
      };
    }
    const std::size_t min_kept = kMinKeptSamples;
    if (n < b + e + min_kept * step)
      throw Error(src + ": too few samples: " + std::to_string(n) + " data rows, expected at least " +
                  std::to_string(b + e + min_kept * step) + " (" + std::to_string(b) + " dropped at each end" +
                  (o.edge_samples >= 0 ? " (--edge-samples)" : " (the filters' settling time)") + ", and at least " +
                  std::to_string(min_kept) + " kept after taking every " + std::to_string(step) + "-th sample)");
    r.motion =
        Motion<double>{detail::pick(q, b, n - e, step), detail::pick(qd, b, n - e, step), detail::pick(qdd, b, n - e, step)};
    if (!u.empty()) r.input = detail::pick(u, b, n - e, step);
    r.time = detail::pick(time, b, n - e, step);
    for (std::size_t k = b; k < n - e; k += step) rows.push_back(k);
  }
  r.edge_begin = b;
  r.edge_end = e;
  r.grid_index = rows;
  r.kept_sample_time = r.sample_time * double(step);
  // Non-finite values name the row of the log they came from.
  const char* what[4] = {"position", "velocity", "acceleration", "input"};
  const VectorX<double>* sig[4] = {&r.motion.q, &r.motion.qd, &r.motion.qdd, &r.input};
  for (int s = 0; s < 4; ++s)
    for (Index k = 0; k < sig[s]->size(); ++k)
      if (!std::isfinite((*sig[s])(k)))
        throw Error(src + ": column '" + (s == 3 ? raw.input_column : raw.position_column) + "': the " +
                    (s == 3 ? std::string("scaled input") : "estimated " + std::string(what[s])) + " is not finite near sample " +
                    std::to_string(rows[std::size_t(k)] + 1) + " (absurdly large values or scale?)");
  return r;
}

// Rows [begin, end) of a record (a piece between time breaks, find_time_breaks), a record of its own
// named "source rows A-B" (data rows, 1-based, inclusive). Its messages count data rows from its
// first row; the line numbers stay the file's. The warnings stay with the whole record.
inline RawRecord record_rows(const RawRecord& raw, std::size_t begin, std::size_t end) {
  const std::size_t n = raw.position.size();
  if (!(begin < end && end <= n))
    throw Error(raw.source + ": record_rows: expected rows 0 <= begin < end <= " + std::to_string(n) + ", got [" +
                std::to_string(begin) + ", " + std::to_string(end) + ")");
  const auto part = [&](const std::vector<double>& x) {
    return x.size() == n ? std::vector<double>(x.begin() + std::ptrdiff_t(begin), x.begin() + std::ptrdiff_t(end)) : x;
  };
  RawRecord r = raw;
  r.source = raw.source + " rows " + std::to_string(begin + 1) + "-" + std::to_string(end);
  r.header_line = raw.header_line + begin;
  r.time = part(raw.time), r.position = part(raw.position), r.input = part(raw.input);
  r.warnings.clear();
  return r;
}

// The fewest time-grid samples prepare_record takes with these options at this sample time, and what
// they are made of (its own length checks, so that a caller can tell a record too short before
// preparing it). With a cut-off chosen from the record (cutoff_hz 0) the edges are not known yet:
// the samples that choice needs.
struct RecordMinimum {
  std::size_t samples = 4;
  std::string reason = "at least 4 samples";
};

inline RecordMinimum min_record_samples(const RecordOptions& o, double sample_time) {
  RecordMinimum m;
  const bool idim = o.preset == "idim-ls";
  const double fs = 1 / sample_time;
  const int dec = idim && o.decimate == 0 ? 10 : std::max(1, o.decimate);
  const std::size_t step = std::size_t(dec) * std::size_t(std::max(1, o.pick_every));
  const double fc = o.cutoff_hz > 0 ? o.cutoff_hz : idim ? fs / 10 : 0;
  const auto at_least = [&m](std::size_t n, const std::string& why) {
    if (n > m.samples) m.samples = n, m.reason = "at least " + std::to_string(n) + " samples (" + why + ")";
  };
  if (o.filter_order > 0 && !(fc > 0)) {
    at_least(kMinCutoffChoiceSamples, "to choose the cut-off from the log");
    return m;
  }
  if (o.filter_order > 0 && !(fc < fs / 2)) return m;  // prepare_record names the cut-off
  const signal::SosFilter flt = o.filter_order > 0 ? signal::butter_lowpass(o.filter_order, fc, fs) : signal::SosFilter{};
  if (idim) {
    const std::size_t b = o.edge_samples >= 0 ? std::size_t(std::max<long>(0, o.edge_samples - 1)) : 49;
    if (o.filter_order > 0) at_least(std::size_t(signal::matlab_padlen(flt)) + 1, "the idim-ls filter's padding");
    at_least(b + kMinIdimRowsPerStep * std::size_t(dec), std::to_string(b) + " dropped at the start by the idim-ls preset, and " +
                                                             std::to_string(kMinIdimRowsPerStep) + " per decimation step");
    return m;
  }
  std::size_t settle = o.filter_order > 0 ? settling_samples(flt, 1e-3) : 0;
  if (dec > 1) settle = std::max(settle, settling_samples(detail::anti_alias_filter(dec), 1e-3));
  const std::size_t b = o.edge_samples >= 0 ? std::size_t(o.edge_samples) : settle + 2;
  at_least(2 * b + kMinKeptSamples * step, std::to_string(b) + " dropped at each end" +
                                               (o.edge_samples >= 0 ? " (--edge-samples)" : " (the filters' settling time)") +
                                               ", and at least " + std::to_string(kMinKeptSamples) + " kept after taking every " +
                                               std::to_string(step) + "-th sample");
  return m;
}

// Several records, each prepared on its own, joined with their seams in Motion::starts.
struct PreparedRecords {
  Motion<double> motion;
  VectorX<double> input;
  std::vector<PreparedRecord> records;  // without their samples' copies being needed afterwards
};

inline PreparedRecords prepare_records(const std::vector<RawRecord>& raws, const RecordOptions& o,
                                       double sample_time_tolerance = 1e-3) {
  PreparedRecords out;
  std::vector<Motion<double>> ms;
  std::vector<double> ts;
  std::vector<std::string> names;
  Index nu = 0;
  for (const RawRecord& raw : raws) {
    out.records.push_back(prepare_record(raw, o));
    const PreparedRecord& r = out.records.back();
    ms.push_back(r.motion);
    ts.push_back(r.sample_time);
    names.push_back(raw.source);
    nu += r.input.size();
    if (r.has_input() != out.records.front().has_input())
      throw Error(raw.source + ": has " + (r.has_input() ? "an" : "no") + " input column, unlike " + raws.front().source);
  }
  check_same_sample_time(ts, names, sample_time_tolerance);
  out.motion = concatenate(ms);
  out.input.resize(nu);
  Index at = 0;
  for (const auto& r : out.records) out.input.segment(at, r.input.size()) = r.input, at += r.input.size();
  return out;
}

inline RecordOptions PreparedRecord::resolved_options() const {
  RecordOptions o = options;
  if (o.filter_order > 0) o.cutoff_hz = cutoff_hz;
  if (o.preset != "idim-ls") o.edge_samples = long(edge_begin);
  if (o.dt <= 0) o.dt = 0;  // the grid is rebuilt from the time column
  return o;
}

inline json::Value to_json(const RecordOptions& o) {
  json::Value j = json::Value::object();
  j["preset"] = o.preset;
  j["filter_order"] = o.filter_order;
  j["cutoff_hz"] = o.cutoff_hz;
  j["edge_samples"] = double(o.edge_samples);
  j["decimate"] = o.decimate;
  j["pick_every"] = o.pick_every;
  j["position_scale"] = o.position_scale;
  j["input_scale"] = o.input_scale;
  j["time_scale"] = o.time_scale;
  j["dt"] = o.dt;
  j["on_grid_tolerance"] = o.time.on_grid_tolerance;
  j["max_gap_samples"] = double(o.time.max_gap_samples);
  j["cutoff_margin"] = o.criterion.margin;
  j["cutoff_scale"] = o.criterion.scale;
  return j;
}

// Every field is required (but time_scale, newer than some stored models): a stored model must say
// exactly how its data were prepared. Errors name the field (and the file and line when j came
// from a parsed file).
inline RecordOptions record_options_from_json(const json::Value& j) {
  // A value built in memory has no path: name the field ourselves.
  const auto field = [&j](const char* name, auto read) {
    try {
      return read(j.at(name));
    } catch (const Error& e) {
      if (j.contains(name) && !j.at(name).path().empty()) throw;
      std::string what = e.what();
      const std::string top = "top-level value: ";
      if (what.compare(0, top.size(), top) == 0) what = what.substr(top.size());
      throw Error(std::string("preprocessing field '") + name + "': " + what);
    }
  };
  const auto num = [](const json::Value& v) { return v.as_number(); };
  const auto integer = [](int lo, int hi) { return [lo, hi](const json::Value& v) { return v.as_int(lo, hi); }; };
  RecordOptions o;
  o.preset = field("preset", [](const json::Value& v) { return v.as_string(); });
  if (o.preset != "none" && o.preset != "idim-ls")
    throw Error("preprocessing field 'preset': expected none or idim-ls, got '" + o.preset + "'");
  o.filter_order = field("filter_order", integer(0, 8));
  o.cutoff_hz = field("cutoff_hz", num);
  o.edge_samples = field("edge_samples", integer(-1, 1 << 30));
  o.decimate = field("decimate", integer(0, 100000));
  o.pick_every = field("pick_every", integer(1, 100000));
  o.position_scale = field("position_scale", num);
  o.input_scale = field("input_scale", num);
  // Optional: files written before it existed have seconds.
  if (j.contains("time_scale")) o.time_scale = field("time_scale", num);
  o.dt = field("dt", num);
  o.time.on_grid_tolerance = field("on_grid_tolerance", num);
  o.time.max_gap_samples = field("max_gap_samples", integer(1, 1 << 30));
  o.criterion.margin = field("cutoff_margin", num);
  o.criterion.scale = field("cutoff_scale", num);
  return o;
}

inline json::Value PreparedRecord::describe() const {
  json::Value j = json::Value::object();
  j["options"] = to_json(options);
  j["resolved"] = to_json(resolved_options());
  j["sample_time"] = sample_time;
  j["kept_sample_time"] = kept_sample_time;
  if (time_report.rows_in > 0) {
    json::Value t = json::Value::object();
    t["summary"] = time_report.summary();
    t["median_step"] = time_report.median_step;
    t["largest_step_deviation"] = time_report.largest_step_deviation;
    t["largest_step_row"] = double(time_report.largest_step_row + 1);
    t["doubled"] = double(time_report.doubled);
    t["dropped"] = double(time_report.dropped);
    t["resampled"] = time_report.resampled;
    j["time_grid"] = t;
  }
  std::string filter = options.filter_order > 0 ? "Butterworth low-pass, order " + std::to_string(options.filter_order) +
                                                      ", cut-off " + json::detail::format_number(cutoff_hz) + " Hz, zero-phase"
                                                : std::string("none");
  // Above the anti-alias filter of --decimate the derivative filter does not set the rows' bandwidth.
  // No error: the model's columns are filtered like the input, and the model-based cut-off often
  // lands there (EMPS: docs/preprocessing.md).
  const double aa_hz = sample_time > 0 && options.decimate > 1 ? 0.4 / sample_time / options.decimate : 0;
  if (options.filter_order > 0 && options.preset != "idim-ls" && aa_hz > 0 && !(aa_hz > cutoff_hz))
    filter += "; the decimation's anti-alias filter (" + json::detail::format_number(aa_hz) +
              " Hz) is lower and sets the rows' bandwidth";
  j["filter"] = filter;
  j["cutoff_hz"] = cutoff_hz;
  j["cutoff_reason"] = cutoff_reason;
  j["derivatives"] = options.preset == "idim-ls" ? "diffcent (qd = diffcent(q), qdd = diffcent(qd))"
                                                 : "central differences of the filtered position";
  j["edge_begin"] = double(edge_begin);
  j["edge_end"] = double(edge_end);
  j["acceleration_noise"] = acceleration_noise;
  j["samples_kept"] = double(motion.size());
  json::Value w = json::Value::array();
  for (const auto& s : warnings) w.push_back(s);
  j["warnings"] = w;
  return j;
}

}  // namespace pgnn::preprocess
