#pragma once
// Loading a CSV log into a Motion and an input signal: the data options shared by every `pgnn`
// subcommand that reads a log (fit, eval, and discover).
//
// To add a subcommand with the same data options:
//   cli::DataOptions data;
//   cli::ArgParser p("pgnn discover", "...");
//   cli::add_data_options(p, data);             // --data, --time, --dt, --position, --input, ...
//   ... your own options ...
//   if (!p.parse(argc, argv, 2)) return 0;
//   cli::finish_data_options(p, data);          // cross-option checks; throws UsageError
//   const cli::LoadedData d = cli::load_data(data);  // throws pgnn::Error naming file/line/column
//   // d.motion (q, qd, qdd), d.input (force/torque, scaled), d.time, d.sample_time, d.describe()
//
// What load_data does, in order (and what describe() reports):
//  1. reads the file (strict CSV: errors name file:line:column and the column name), hashes it;
//  2. sample time: --dt, or the median step of the time column, checked for strictly increasing,
//     uniform sampling within --time-tolerance;
//  3. positions (--position, or --reference with --features reference) converted to rad for
//     --position-unit deg; the input is multiplied by --input-scale (it is not filtered);
//  4. derivatives: zero-phase Butterworth low-pass (order --filter-order, cut-off --cutoff, run
//     forward and backward) of the position, then central differences for qd and qdd (the usual
//     inverse-dynamics identification practice, as the EMPS benchmark's IDIM-LS);
//  5. --edge-samples samples dropped at each end (filter and difference transients), then every
//     --decimate-th sample kept.
#include <pgnn/io/atomic_file.hpp>
#include <pgnn/io/csv.hpp>
#include <pgnn/io/json.hpp>
#include <pgnn/io/model_file.hpp>
#include <pgnn/signal/butterworth.hpp>
#include <pgnn/types.hpp>

#include <cmath>
#include <string>
#include <vector>

#include "args.hpp"

namespace pgnn::cli {

struct DataOptions {
  std::string file;                 // --data
  std::string time_column = "t";    // --time
  double dt = 0.0;                  // --dt; 0: from the time column
  double time_tolerance = 0.01;     // --time-tolerance (relative deviation of a step from the median)
  std::string position_column = "q";
  std::string input_column = "u";
  std::string reference_column;     // empty: none
  std::string position_unit = "rad";
  double input_scale = 1.0;
  int filter_order = 4;             // 0: no filter
  double cutoff_hz = 0.0;           // 0: fs / 10
  long edge_samples = 50;
  int decimate = 1;
  std::string features = "measured";
  // Set by the subcommand: whether the input column must exist (fit) or is optional (eval).
  bool input_required = true;
  bool input_explicit = false;      // --input was given: then the column must exist
};

// The log after preprocessing; all vectors have the same length (samples kept).
struct LoadedData {
  Motion<double> motion;            // from the measured or the reference position (see features)
  VectorX<double> input;            // scaled input; size 0 when the log has none (eval only)
  VectorX<double> time;             // time of each kept sample [s]
  double sample_time = 0;           // of the log [s]
  double kept_sample_time = 0;      // between kept samples: sample_time * decimate
  std::size_t rows = 0;             // data rows in the file
  std::string hash;                 // FNV-1a 64 of the file, hex
  std::string features;             // "measured" | "reference"
  std::string position_column;      // the column the motion was built from
  double cutoff_hz = 0;             // the cut-off used (0: no filter)
  DataOptions options;

  bool has_input() const { return input.size() > 0; }
  Index size() const { return motion.size(); }
  json::Value describe() const;
};

inline void add_data_options(ArgParser& p, DataOptions& d) {
  p.section("Data (a CSV log with a header line of column names)");
  p.add_string("--data", "FILE", &d.file, "the CSV log (required)");
  p.add_string("--time", "NAME", &d.time_column, "time column [s], checked for uniform sampling");
  p.add_double("--dt", "SECONDS", &d.dt, "sample time; replaces the time column", 0.0, kInf, true, false);
  p.add_double("--time-tolerance", "FRACTION", &d.time_tolerance,
               "allowed relative deviation of a time step from the median step", 0.0, 1.0);
  p.add_string("--position", "NAME", &d.position_column, "measured position column");
  p.add_string("--input", "NAME", &d.input_column, "input column (actuator command: force, torque, voltage)");
  p.add_string("--reference", "NAME", &d.reference_column, "reference position column (optional)");
  p.add_choice("--position-unit", &d.position_unit, {"rad", "deg", "m"},
               "unit of the position columns; deg is converted to rad");
  p.add_double("--input-scale", "K", &d.input_scale,
               "constant factor on the input, e.g. 35.15 N/V to turn the EMPS voltage into force", -1e12, 1e12);
  p.add_int("--filter-order", "N", &d.filter_order,
            "order of the zero-phase Butterworth low-pass on the position before differentiation; 0: no filter", 0, 8);
  p.add_double("--cutoff", "HZ", &d.cutoff_hz, "cut-off of that filter (default: sample rate / 10)", 0.0, kInf, true,
               false);
  p.add_int("--edge-samples", "N", &d.edge_samples, "samples dropped at each end after filtering and differencing", 0,
            100000000);
  p.add_int("--decimate", "N", &d.decimate, "keep every N-th sample after that", 1, 100000);
  p.add_choice("--features", &d.features, {"measured", "reference"},
               "build the motion (q, qd, qdd) for the physical model and the network input T from the filtered "
               "measured position or from the reference column");
}

// Cross-option checks after parsing.
inline void finish_data_options(const ArgParser& p, DataOptions& d) {
  if (d.file.empty()) p.bad("--data", "missing: a CSV log is required (--data FILE)");
  if (d.features == "reference" && d.reference_column.empty())
    p.bad("--features", "reference needs the reference column: give --reference NAME");
  if (p.given("--cutoff") && d.filter_order == 0) p.bad("--cutoff", "has no effect with --filter-order 0 (no filter)");
  if (p.given("--time") && p.given("--dt")) p.bad("--dt", "replaces the time column; give --time or --dt, not both");
  if (d.input_scale == 0.0) p.bad("--input-scale", "expected a non-zero factor, got 0");
  d.input_explicit = p.given("--input");
}

namespace detail {

inline const std::vector<double>& column(const csv::Table& t, const std::string& name, const std::string& option,
                                         const std::string& role) {
  if (!t.has(name)) {
    std::string list;
    for (const auto& n : t.names) list += (list.empty() ? "" : ", ") + n;
    throw Error(t.source + ": line 1: no " + role + " column '" + name + "' (the header has: " + list +
                "); name it with " + option + " NAME");
  }
  return t.column(name);
}

inline VectorX<double> keep(const std::vector<double>& x, std::size_t edge, int factor) {
  const std::size_t n = x.size() - 2 * edge;
  const std::size_t step = static_cast<std::size_t>(factor);
  VectorX<double> out(static_cast<Index>((n + step - 1) / step));
  for (Index k = 0; k < out.size(); ++k) out(k) = x[edge + static_cast<std::size_t>(k) * step];
  return out;
}

}  // namespace detail

inline LoadedData load_data(const DataOptions& o) {
  LoadedData d;
  d.options = o;
  const std::string text = read_text_file(o.file, csv::Options{}.max_file_bytes);
  d.hash = fnv1a_hex(text);
  const csv::Table t = csv::read(text, o.file);
  d.rows = t.rows();
  const std::string& src = o.file;

  d.features = o.features;
  d.position_column = o.features == "reference" ? o.reference_column : o.position_column;
  const std::vector<double>& pos = o.features == "reference"
                                       ? detail::column(t, o.reference_column, "--reference", "reference")
                                       : detail::column(t, o.position_column, "--position", "position");
  const bool want_input = o.input_required || o.input_explicit || t.has(o.input_column);
  const std::vector<double>* u = want_input ? &detail::column(t, o.input_column, "--input", "input") : nullptr;

  std::vector<double> time;
  if (o.dt > 0) {
    d.sample_time = o.dt;
    time.resize(d.rows);
    for (std::size_t i = 0; i < d.rows; ++i) time[i] = o.dt * double(i);
  } else {
    if (!t.has(o.time_column)) {
      std::string list;
      for (const auto& n : t.names) list += (list.empty() ? "" : ", ") + n;
      throw Error(src + ": line 1: no time column '" + o.time_column + "' (the header has: " + list +
                  "); name it with --time NAME, or give the sample time with --dt SECONDS");
    }
    time = t.column(o.time_column);
    d.sample_time = csv::check_uniform_time(time, src, o.time_column, o.time_tolerance);
  }
  const double fs = 1.0 / d.sample_time;

  // Enough samples for the filter, the differences, the edges and at least a few kept samples.
  d.cutoff_hz = o.filter_order > 0 ? (o.cutoff_hz > 0 ? o.cutoff_hz : fs / 10.0) : 0.0;
  if (o.filter_order > 0 && !(d.cutoff_hz < fs / 2.0))
    throw Error(src + ": --cutoff " + format_number(d.cutoff_hz) + " Hz: expected a cut-off below the Nyquist frequency " +
                format_number(fs / 2.0) + " Hz of this log (sample time " + format_number(d.sample_time) + " s)");
  const signal::SosFilter filter =
      o.filter_order > 0 ? signal::butter_lowpass(o.filter_order, d.cutoff_hz, fs) : signal::SosFilter{};
  const std::size_t pad = o.filter_order > 0 ? signal::default_padlen(filter) : 0;
  const std::size_t edge = static_cast<std::size_t>(o.edge_samples);
  const std::size_t min_kept = 10;
  const std::size_t need = std::max({pad + 1, std::size_t(4), 2 * edge + min_kept * static_cast<std::size_t>(o.decimate)});
  if (d.rows < need)
    throw Error(src + ": too few samples: " + std::to_string(d.rows) + " data rows, expected at least " +
                std::to_string(need) + " (the filter needs more than " + std::to_string(pad) + ", " +
                std::to_string(edge) + " samples are dropped at each end (--edge-samples), and at least " +
                std::to_string(min_kept) + " must remain after decimation by " + std::to_string(o.decimate) + ")");

  std::vector<double> q = pos;
  if (o.position_unit == "deg")
    for (double& x : q) x *= 3.14159265358979323846 / 180.0;
  if (o.filter_order > 0) q = signal::filtfilt(filter, q);
  const std::vector<double> qd = signal::central_difference(q, d.sample_time);
  const std::vector<double> qdd = signal::second_difference(q, d.sample_time);

  d.motion.q = detail::keep(q, edge, o.decimate);
  d.motion.qd = detail::keep(qd, edge, o.decimate);
  d.motion.qdd = detail::keep(qdd, edge, o.decimate);
  d.time = detail::keep(time, edge, o.decimate);
  d.kept_sample_time = d.sample_time * o.decimate;
  if (u != nullptr) {
    std::vector<double> us = *u;
    for (double& x : us) x *= o.input_scale;
    d.input = detail::keep(us, edge, o.decimate);
    for (Index k = 0; k < d.input.size(); ++k)
      if (!std::isfinite(d.input(k)))
        throw Error(src + ": column '" + o.input_column + "': the input times --input-scale overflows at data row " +
                    std::to_string(edge + std::size_t(k) * std::size_t(o.decimate) + 1));
  }
  const char* what[3] = {"position", "velocity", "acceleration"};
  const VectorX<double>* sig[3] = {&d.motion.q, &d.motion.qd, &d.motion.qdd};
  for (int s = 0; s < 3; ++s)
    for (Index k = 0; k < sig[s]->size(); ++k)
      if (!std::isfinite((*sig[s])(k)))
        throw Error(src + ": column '" + d.position_column + "': the estimated " + what[s] +
                    " is not finite near data row " + std::to_string(edge + std::size_t(k) * std::size_t(o.decimate) + 1) +
                    " (absurdly large positions?)");
  return d;
}

inline json::Value LoadedData::describe() const {
  json::Value j = json::Value::object();
  j["file"] = options.file;
  j["hash"] = hash;
  j["rows"] = static_cast<double>(rows);
  j["sample_time"] = sample_time;
  j["time_source"] = options.dt > 0 ? "--dt" : "column '" + options.time_column + "'";
  j["position_unit"] = options.position_unit;
  j["features"] = features;
  j["position_column"] = position_column;
  j["input_column"] = has_input() ? json::Value(options.input_column) : json::Value();
  j["input_scale"] = options.input_scale;
  json::Value pre = json::Value::object();
  if (options.filter_order > 0) {
    pre["filter"] = "Butterworth low-pass, order " + std::to_string(options.filter_order) + ", cut-off " +
                    format_number(cutoff_hz) + " Hz, zero-phase (forward-backward, odd padding)";
  } else {
    pre["filter"] = "none";
  }
  pre["filter_order"] = options.filter_order;
  pre["cutoff_hz"] = cutoff_hz;
  pre["derivatives"] = "central differences of the filtered position (qd, qdd); the input is not filtered";
  pre["edge_samples_dropped"] = static_cast<double>(options.edge_samples);
  pre["decimation"] = options.decimate;
  pre["position_conversion"] = options.position_unit == "deg" ? "deg to rad" : "none";
  j["preprocessing"] = pre;
  j["samples_kept"] = static_cast<double>(motion.size());
  j["kept_sample_time"] = kept_sample_time;
  return j;
}

}  // namespace pgnn::cli
