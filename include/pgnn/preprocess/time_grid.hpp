#pragma once
// Puts a logged record on a uniform time grid. Logs of PC-based loops have timestamp jitter, an
// occasional dropped sample (a step of about 2 Ts) or a doubled one (a step of about 0); a strict
// uniformity check would refuse them although they are easily repaired:
//  1. every sample gets a grid index k_i = k_{i-1} + round(step_i / median step) (local rounding
//     cannot drift on long logs); equal indices are a doubled sample (the later one is dropped),
//     a jump of m > 1 is m - 1 dropped samples (filled by linear interpolation);
//  2. the sample time is the least-squares slope of t_i over k_i (not the median step, which
//     carries the timestamp quantisation), the grid is t = a + k Ts;
//  3. if no sample was dropped or doubled and every timestamp is within `on_grid_tolerance` x Ts
//     of the grid, the samples are used as they are; otherwise all columns are interpolated
//     linearly onto the grid.
// Refused, with file, line and time: non-finite or backward time, and gaps longer than
// `max_gap_samples` sample times (interpolating across them would invent motion). Where the user
// asks for it, find_time_breaks gives the row ranges between such breaks, each a record of its own.
// A clock coarser than the sampling (a 2 kHz log with its time written to 1 ms) repeats
// timestamps on many steps, which step 1 would read as doubled samples (half of the log removed,
// and the sample time doubled). Where step 1 would repair more than a tenth of the steps, the rows
// lie within 0.6 clock steps of a uniform line over the row index, and the rows at a repeated
// timestamp are not repeated rows (`values`: a logger writing each row twice repeats them too),
// the rows are the grid: nothing is removed or filled, and the report names the clock's step.
// Timestamps stored in single precision (a logger's float32 time) are rounded to a float's spacing,
// 0.24 ms after 4096 s and 0.98 ms after 8192 s: read as jitter they are resampled with timestamps
// off by up to 12 % of a 1 kHz step, and read as steps they make a 1 kHz log one of 1024 Hz with
// dropped samples. Where every timestamp is a float32 value in its logged unit (exactly, printed
// to 9 significant digits, or in its shortest form), the rows lie within half a float spacing of a uniform line over the row
// index, and that is more than on_grid_tolerance, the rows are the grid as for a coarse clock.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <string>
#include <vector>

#include "../error.hpp"

namespace pgnn::preprocess {

struct TimeGridOptions {
  double on_grid_tolerance = 0.01;  // |t_i - grid_i| / Ts below which timestamps are taken as on the grid
  long max_gap_samples = 5;         // longest step (in sample times) that is repaired by interpolation
  double seconds_per_unit = 1;      // of the column as logged (1e-3: ms); float32 values are recognised in that unit
};

struct TimeGridReport {
  double sample_time = 0;                                    // Ts of the grid [s]
  double median_step = 0;                                    // of the log [s]
  double largest_step_deviation = 0;                         // max |step / Ts - m| over steps of m grid intervals (relative)
  std::size_t largest_step_row = 0;                          // data row (0-based) ending that step
  double largest_grid_deviation = 0;                         // max |t_i - grid_i| / Ts
  std::size_t doubled = 0, dropped = 0;                      // samples removed as doubled, inserted where missing
  std::size_t first_doubled_row = 0, first_dropped_row = 0;  // data rows (0-based), valid if counts > 0
  bool resampled = false;                                    // columns were interpolated onto the grid
  std::size_t rows_in = 0, rows_out = 0;
  double clock_step = 0;      // > 0: a clock coarser than the sampling [s]; the rows were taken as uniform
  bool float32_time = false;  // the timestamps are single-precision values; the rows were taken as uniform

  std::string summary() const;
};

// The grid and how to map each column onto it.
struct TimeGrid {
  std::vector<double> time;           // uniform grid times
  std::vector<std::size_t> row;       // without resampling: the data row of every grid sample
  std::vector<double> kept_time;      // with resampling: times of the kept (non-doubled) rows
  std::vector<std::size_t> kept_row;  // and their data rows
  TimeGridReport report;

  // A column of the log (one value per data row) on the grid.
  std::vector<double> apply(const std::vector<double>& x) const;
};

namespace detail {

inline std::string fmt(double v, const char* f = "%.9g") {
  char b[48];
  std::snprintf(b, sizeof b, f, v);
  return b;
}

// header_line: the file line of the column names (data row i is on line header_line + 1 + i).
inline std::string at_row(std::size_t row, std::size_t header_line) {
  return "data row " + std::to_string(row + 1) + " (line " + std::to_string(header_line + 1 + row) + ")";
}

}  // namespace detail

inline std::string TimeGridReport::summary() const {
  if (float32_time)
    return "sample time " + detail::fmt(sample_time) +
           " s (least squares over the rows): the timestamps are single-precision (float32) values, rounded by up to " +
           detail::fmt(100 * largest_grid_deviation, "%.3g") +
           " % of Ts, so the rows are taken as uniform; nothing removed or filled";
  if (clock_step > 0)
    return "sample time " + detail::fmt(sample_time) + " s (least squares over the rows): the timestamps come in steps of " +
           detail::fmt(clock_step) +
           " s, a clock coarser than the sampling, so the rows are taken as uniform (largest timestamp "
           "offset " +
           detail::fmt(100 * largest_grid_deviation, "%.3g") + " % of Ts); nothing removed or filled";
  std::string s = "sample time " + detail::fmt(sample_time) + " s (least squares over the grid; median step " +
                  detail::fmt(median_step) + " s); largest step deviation " + detail::fmt(100 * largest_step_deviation, "%.3g") +
                  " % at data row " + std::to_string(largest_step_row + 1);
  if (doubled > 0)
    s += "; " + std::to_string(doubled) + " doubled sample(s) removed (first at data row " +
         std::to_string(first_doubled_row + 1) + ")";
  if (dropped > 0)
    s += "; " + std::to_string(dropped) + " dropped sample(s) filled by interpolation (first before data row " +
         std::to_string(first_dropped_row + 1) + ")";
  s += resampled ? "; resampled onto the uniform grid (largest timestamp offset " +
                       detail::fmt(100 * largest_grid_deviation, "%.3g") + " % of Ts)"
                 : "; on the grid, not resampled";
  return s;
}

namespace detail {

// The least-squares line t = a + Ts i over the row index.
struct RowLine {
  double a = 0, Ts = 0, worst = 0;  // worst: max |t_i - (a + Ts i)|
};

inline RowLine row_line(const std::vector<double>& t) {
  const std::size_t n = t.size();
  const double im = 0.5 * double(n - 1);
  double tm = 0, sxx = 0, sxy = 0;
  for (double x : t) tm += x;
  tm /= double(n);
  for (std::size_t i = 0; i < n; ++i) sxx += (double(i) - im) * (double(i) - im), sxy += (double(i) - im) * (t[i] - tm);
  RowLine l;
  l.Ts = sxy / sxx, l.a = tm - l.Ts * im;
  for (std::size_t i = 0; i < n; ++i) l.worst = std::max(l.worst, std::abs(t[i] - (l.a + l.Ts * double(i))));
  return l;
}

// Every row a grid sample, on the line l.
inline void rows_as_grid(const RowLine& l, std::size_t n, TimeGrid& g) {
  TimeGridReport& r = g.report;
  r.sample_time = l.Ts;
  r.doubled = r.dropped = 0;
  r.largest_step_deviation = 0;
  r.largest_grid_deviation = l.worst / l.Ts;
  r.resampled = false;
  r.rows_out = n;
  g.time.resize(n);
  g.row.resize(n);
  for (std::size_t i = 0; i < n; ++i) g.time[i] = l.a + l.Ts * double(i), g.row[i] = i;
}

// x is a float32 value as written to a log: exactly, with 9 significant digits (printf %.9g), or in
// the shortest form that reads back as the same float (numpy's and pandas' text of a float32).
inline bool float32_value(double x) {
  const float f = static_cast<float>(x);
  if (double(f) == x) return true;
  if (!std::isfinite(f)) return false;
  char b[40];
  for (int digits = 6; digits <= 9; ++digits) {
    std::snprintf(b, sizeof b, "%.*g", digits, double(f));
    if (std::strtod(b, nullptr) == x) return true;
  }
  return false;
}

// The rows as the grid, if the timestamps are float32 values rounded off a uniform line (see the
// header); else false. `logged`: the column as written, `t` the same in seconds (scale: s per unit).
inline bool float32_time_grid(const std::vector<double>& logged, const std::vector<double>& t, double scale,
                              double on_grid_tolerance, TimeGrid& g) {
  const RowLine l = row_line(t);
  if (!(l.Ts > 0) || l.worst <= on_grid_tolerance * l.Ts) return false;  // on the grid as it is
  for (std::size_t i = 0; i < t.size(); ++i) {
    const float f = static_cast<float>(std::abs(logged[i]));
    const double spacing = scale * (double(std::nextafter(f, std::numeric_limits<float>::infinity())) - double(f));
    if (std::abs(t[i] - (l.a + l.Ts * double(i))) > 0.55 * spacing) return false;
  }
  if (!std::all_of(logged.begin(), logged.end(), float32_value)) return false;  // last: it prints every value
  rows_as_grid(l, t.size(), g);
  g.report.float32_time = true;
  return true;
}

// The rows as the grid, if the clock is coarser than the sampling (see the header); else false.
inline bool coarse_clock_grid(const std::vector<double>& t, double clock_step,
                              const std::vector<const std::vector<double>*>& values, TimeGrid& g) {
  const std::size_t n = t.size();
  std::size_t repeated = 0, same_rows = 0;
  for (std::size_t i = 1; i < n; ++i) {
    if (t[i] != t[i - 1]) continue;
    ++repeated;
    if (!values.empty() && std::all_of(values.begin(), values.end(),
                                       [&](const std::vector<double>* x) { return x->size() != n || (*x)[i] == (*x)[i - 1]; }))
      ++same_rows;
  }
  if (2 * same_rows > repeated) return false;  // doubled rows, not a coarse clock
  const RowLine l = row_line(t);
  if (!(l.Ts > 0) || clock_step <= l.Ts || l.worst > 0.6 * clock_step) return false;
  rows_as_grid(l, n, g);
  g.report.clock_step = clock_step;
  return true;
}

}  // namespace detail

// `logged`: the time column as written, in units of o.seconds_per_unit. source and column name the log in errors ("file.csv",
// "t"); header_line is the file line of its column names (csv::Table::header_line), for the line numbers in errors. `values`: the
// record's other columns (position, input), which tell a coarse clock's repeated timestamps from doubled rows.
inline TimeGrid make_time_grid(const std::vector<double>& logged, const std::string& source, const std::string& column,
                               const TimeGridOptions& o = {}, std::size_t header_line = 1,
                               const std::vector<const std::vector<double>*>& values = {}) {
  const std::string col = " column '" + column + "': ";
  if (!(o.on_grid_tolerance >= 0) || o.max_gap_samples < 1 || !(o.seconds_per_unit > 0) || !std::isfinite(o.seconds_per_unit))
    throw Error("make_time_grid: on_grid_tolerance must be >= 0, max_gap_samples >= 1 and seconds_per_unit > 0");
  std::vector<double> t = logged;
  if (o.seconds_per_unit != 1)
    for (double& x : t) x *= o.seconds_per_unit;
  const std::size_t n = t.size();
  if (n < 2)
    throw Error(source + ":" + col + "expected at least 2 samples to determine the sample time, got " + std::to_string(n));
  std::vector<double> steps;
  steps.reserve(n - 1);
  for (std::size_t i = 0; i < n; ++i) {
    if (!std::isfinite(t[i]))
      throw Error(source + ":" + col + "expected a finite time at " + detail::at_row(i, header_line) + ", got " +
                  detail::fmt(t[i]));
    if (i == 0) continue;
    if (t[i] < t[i - 1])
      throw Error(source + ":" + col + "time goes backwards at " + detail::at_row(i, header_line) + ": t = " + detail::fmt(t[i]) +
                  " s after " + detail::fmt(t[i - 1]) + " s (cannot be repaired; split the log there, or pass --split-at-gaps)");
    if (t[i] > t[i - 1]) steps.push_back(t[i] - t[i - 1]);
  }
  if (steps.empty()) throw Error(source + ":" + col + "the time never increases (all " + std::to_string(n) + " values equal)");
  std::vector<double> sorted = steps;
  std::nth_element(sorted.begin(), sorted.begin() + std::ptrdiff_t(sorted.size() / 2), sorted.end());
  const double med = sorted[sorted.size() / 2];

  // 1. Grid indices by local rounding.
  TimeGrid g;
  TimeGridReport& r = g.report;
  r.rows_in = n;
  r.median_step = med;
  if (detail::float32_time_grid(logged, t, o.seconds_per_unit, o.on_grid_tolerance, g)) return g;
  const auto coarse = [&] {
    return 10 * (r.doubled + r.dropped) > n - 1 &&
           detail::coarse_clock_grid(t, *std::min_element(steps.begin(), steps.end()), values, g);
  };
  std::vector<long> k(n, 0);
  std::vector<std::size_t> kept{0};
  for (std::size_t i = 1; i < n; ++i) {
    const double m = std::round((t[i] - t[i - 1]) / med);
    if (m > double(o.max_gap_samples))
      throw Error(source + ":" + col + "a gap of " + detail::fmt(t[i] - t[i - 1]) + " s (" + detail::fmt(m, "%.0f") +
                  " sample times of " + detail::fmt(med) + " s) before " + detail::at_row(i, header_line) +
                  ", t = " + detail::fmt(t[i]) + " s; at most " + std::to_string(o.max_gap_samples) +
                  " are filled by interpolation (split the log there, or pass --split-at-gaps)");
    k[i] = k[i - 1] + long(m);
    if (m == 0) {
      if (r.doubled++ == 0) r.first_doubled_row = i;
      continue;
    }
    if (m > 1) {
      if (r.dropped == 0) r.first_dropped_row = i;
      r.dropped += std::size_t(m - 1);
    }
    kept.push_back(i);
  }
  if (coarse()) return g;
  // 2. Least-squares line t = a + Ts k over the kept rows.
  double km = 0, tm = 0;
  for (std::size_t i : kept) km += double(k[i]), tm += t[i];
  km /= double(kept.size());
  tm /= double(kept.size());
  double sxx = 0, sxy = 0;
  for (std::size_t i : kept) sxx += (double(k[i]) - km) * (double(k[i]) - km), sxy += (double(k[i]) - km) * (t[i] - tm);
  const double Ts = sxx > 0 ? sxy / sxx : med;
  const double a = tm - Ts * km;
  r.sample_time = Ts;
  for (std::size_t j = 0; j < kept.size(); ++j) {
    const std::size_t i = kept[j];
    r.largest_grid_deviation = std::max(r.largest_grid_deviation, std::abs(t[i] - (a + Ts * double(k[i]))) / Ts);
    if (j == 0) continue;
    const std::size_t p = kept[j - 1];
    const double m = double(k[i] - k[p]);
    const double dev = std::abs((t[i] - t[p]) / Ts - m) / m;
    if (dev > r.largest_step_deviation) r.largest_step_deviation = dev, r.largest_step_row = i;
  }
  // 3. The grid; resample only when needed.
  const long K = k[kept.back()];
  r.resampled = r.doubled > 0 || r.dropped > 0 || r.largest_grid_deviation > o.on_grid_tolerance;
  g.time.resize(std::size_t(K + 1));
  for (long j = 0; j <= K; ++j) g.time[std::size_t(j)] = a + Ts * double(j);
  if (r.resampled) {
    for (std::size_t i : kept) g.kept_time.push_back(t[i]), g.kept_row.push_back(i);
  } else {
    g.row = kept;
  }
  r.rows_out = g.time.size();
  return g;
}

// Where a log's time breaks: it goes backwards, or steps longer than max_gap_samples sample times.
struct TimeBreak {
  std::size_t row = 0;                                      // data row (0-based) after the break: the first row of the next piece
  double before = 0, after = 0;                             // the time at rows row - 1 and row [s]
  bool backwards = false;                                   // else a gap
  double sample_times = 0;                                  // a gap's length in sample times (rounded)
  std::string describe(std::size_t header_line = 1) const;  // kind, times and line, for messages
};

// Data rows [begin, end) between two breaks.
struct TimePiece {
  std::size_t begin = 0, end = 0;
  std::size_t rows() const { return end - begin; }
};

struct TimeBreaks {
  double median_step = 0;  // of the whole log [s]: what a gap is measured in
  std::vector<TimeBreak> breaks;
  std::vector<TimePiece> pieces;  // in order, covering every row; one piece when nothing breaks
};

inline std::string TimeBreak::describe(std::size_t header_line) const {
  const std::string at = detail::at_row(row, header_line);
  if (backwards) return "time goes backwards at " + at + ": t = " + detail::fmt(after) + " s after " + detail::fmt(before) + " s";
  return "a gap of " + detail::fmt(after - before) + " s (" + detail::fmt(sample_times, "%.0f") + " sample times) before " + at +
         ", t = " + detail::fmt(before) + " s to " + detail::fmt(after) + " s";
}

// The pieces of a log between the breaks that make_time_grid refuses (same arguments and units), so
// that each can be put on a grid of its own: nothing is interpolated across a break. The sample time
// a gap is measured in is the median step of the whole log (of its increasing steps), as in
// make_time_grid. Non-finite time, fewer than 2 rows and a time that never increases stay errors.
inline TimeBreaks find_time_breaks(const std::vector<double>& logged, const std::string& source, const std::string& column,
                                   const TimeGridOptions& o = {}, std::size_t header_line = 1) {
  const std::string col = " column '" + column + "': ";
  if (o.max_gap_samples < 1 || !(o.seconds_per_unit > 0) || !std::isfinite(o.seconds_per_unit))
    throw Error("find_time_breaks: max_gap_samples must be >= 1 and seconds_per_unit > 0");
  const std::size_t n = logged.size();
  if (n < 2)
    throw Error(source + ":" + col + "expected at least 2 samples to determine the sample time, got " + std::to_string(n));
  std::vector<double> t = logged, steps;
  for (std::size_t i = 0; i < n; ++i) {
    t[i] *= o.seconds_per_unit;
    if (!std::isfinite(t[i]))
      throw Error(source + ":" + col + "expected a finite time at " + detail::at_row(i, header_line) + ", got " +
                  detail::fmt(t[i]));
    if (i > 0 && t[i] > t[i - 1]) steps.push_back(t[i] - t[i - 1]);
  }
  if (steps.empty()) throw Error(source + ":" + col + "the time never increases (all " + std::to_string(n) + " values equal)");
  std::nth_element(steps.begin(), steps.begin() + std::ptrdiff_t(steps.size() / 2), steps.end());
  TimeBreaks b;
  b.median_step = steps[steps.size() / 2];
  std::size_t begin = 0;
  for (std::size_t i = 1; i < n; ++i) {
    TimeBreak k;
    k.row = i, k.before = t[i - 1], k.after = t[i];
    k.backwards = t[i] < t[i - 1];
    k.sample_times = k.backwards ? 0 : std::round((t[i] - t[i - 1]) / b.median_step);
    if (!k.backwards && !(k.sample_times > double(o.max_gap_samples))) continue;  // the rule of make_time_grid
    b.breaks.push_back(k);
    b.pieces.push_back({begin, i});
    begin = i;
  }
  b.pieces.push_back({begin, n});
  return b;
}

inline std::vector<double> TimeGrid::apply(const std::vector<double>& x) const {
  if (x.size() != report.rows_in)
    throw Error("TimeGrid::apply: the column has " + std::to_string(x.size()) + " values, the time column " +
                std::to_string(report.rows_in));
  std::vector<double> y(time.size());
  if (!report.resampled) {
    for (std::size_t j = 0; j < y.size(); ++j) y[j] = x[row[j]];
    return y;
  }
  std::size_t s = 0;  // kept_time[s] <= time[j] < kept_time[s + 1]
  const std::size_t last = kept_time.size() - 1;
  for (std::size_t j = 0; j < y.size(); ++j) {
    const double tj = time[j];
    while (s + 1 < last && kept_time[s + 1] <= tj) ++s;
    const double t0 = kept_time[s], t1 = kept_time[s + 1];
    const double w = std::clamp((tj - t0) / (t1 - t0), 0.0, 1.0);  // the grid ends may lie just outside
    y[j] = (1 - w) * x[kept_row[s]] + w * x[kept_row[s + 1]];
  }
  return y;
}

// Whether records can be used together: sample times equal within a relative tolerance (two logs
// of the same loop differ in the last digits of their estimated sample time).
inline bool same_sample_time(double a, double b, double rel_tol = 1e-3) {
  return std::abs(a - b) <= rel_tol * std::max(std::abs(a), std::abs(b));
}

// Throws naming both records, both sample times and the tolerance.
inline void check_same_sample_time(const std::vector<double>& sample_times, const std::vector<std::string>& names,
                                   double rel_tol = 1e-3) {
  for (std::size_t i = 1; i < sample_times.size(); ++i)
    if (!same_sample_time(sample_times[0], sample_times[i], rel_tol))
      throw Error(names.at(i) + ": sample time " + detail::fmt(sample_times[i]) + " s differs from " +
                  detail::fmt(sample_times[0]) + " s of " + names.at(0) + " by " +
                  detail::fmt(100 * std::abs(sample_times[i] / sample_times[0] - 1), "%.3g") + " %, more than the tolerance " +
                  detail::fmt(100 * rel_tol, "%.3g") +
                  " % (--sample-time-tolerance); use records of the same loop, or a larger tolerance (the model then "
                  "has the first record's sample time)");
}

}  // namespace pgnn::preprocess
