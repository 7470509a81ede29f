#pragma once
// Loading CSV logs into a Motion and an input signal: the data options shared by every `pgnn`
// subcommand that reads a log (fit, eval, and discover). The preprocessing itself is the library's
// (include/pgnn/preprocess/record.hpp); this file maps options and CSV columns onto it.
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
// What load_data does (see preprocess/record.hpp for the details, describe() reports each step):
//  1. reads the file (strict CSV: errors name file:line:column and the column name), hashes it;
//  2. time: --dt, or the time column put on a uniform grid (jitter, dropped and doubled samples
//     repaired and reported; backward time and gaps longer than --max-gap refused);
//  3. positions converted to rad for --position-unit deg; the input times --input-scale;
//  4. derivatives: zero-phase Butterworth low-pass of the position (cut-off from the record's noise
//     floor unless --cutoff), central differences;
//  5. --decimate N with an anti-alias filter, --pick-every N without; edges dropped by the filters'
//     settling time unless --edge-samples. --preset idim-ls: the published IDIM-LS preprocessing.
// --split-at-gaps (load_file): a log whose time breaks (goes backwards, or a gap longer than
// --max-gap) becomes one record per piece between the breaks, each through steps 2-5 on its own,
// as separate files are; pieces too short to be a record are dropped and reported (LogSplit).
#include <pgnn/io/atomic_file.hpp>
#include <pgnn/io/csv.hpp>
#include <pgnn/io/json.hpp>
#include <pgnn/io/model_file.hpp>
#include <pgnn/preprocess/record.hpp>
#include <pgnn/types.hpp>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "args.hpp"

namespace pgnn::cli {

// The units --time-unit and --position-unit take (also checked where eval reads them from a model).
inline const std::vector<std::string> kTimeUnits = {"s", "ms", "us", "ns"};
inline const std::vector<std::string> kPositionUnits = {"rad", "deg", "m", "mm", "um"};

struct DataOptions {
  std::string file;                     // --data
  std::string time_column = "t";        // --time
  double dt = 0.0;                      // --dt; 0: from the time column
  double time_tolerance = 0.01;         // --time-tolerance: timestamps within this fraction of Ts are on the grid
  long max_gap = 5;                     // --max-gap: longest step (sample times) repaired by interpolation
  bool split_at_gaps = false;           // --split-at-gaps: one record per piece between the time's breaks
  double sample_time_tolerance = 1e-3;  // --sample-time-tolerance: records of one loop (relative)
  std::string position_column = "q";
  std::string input_column = "u";
  std::string reference_column;  // empty: none
  std::string position_unit = "rad";
  double position_factor = 1.0;  // --position-scale: position column units per --position-unit (e.g. per encoder count)
  std::string time_unit = "s";   // --time-unit: of the time column (--dt is in seconds)
  double input_scale = 1.0;
  std::string preset = "none";  // --preset none|idim-ls
  int filter_order = 4;         // 0: no filter
  double cutoff_hz = 0.0;       // 0: from the record's noise floor
  long edge_samples = -1;       // -1: the filters' settling time
  int decimate = 1;             // with anti-alias filter
  int pick_every = 1;           // without
  std::string features = "measured";
  // Set by the subcommand: whether the input column must exist (fit) or is optional (eval).
  bool input_required = true;
  bool input_explicit = false;          // --input was given: then the column must exist
  bool time_unit_explicit = false;      // --time-unit was given: it wins over a unit the log states
  bool position_unit_explicit = false;  // --position-unit was given: likewise
  bool input_scale_explicit = false;    // --input-scale was given on the command line (not kept from a model)
  std::string model_input_unit;         // eval: the input unit the model's training log stated ("" if none)
  bool cutoff_chosen = false;           // fit, discover: the cut-off was chosen on the pieces, which then needed 64 rows
};

// The log after preprocessing; all vectors have the same length (samples kept).
struct LoadedData {
  Motion<double> motion;        // from the measured or the reference position (see features)
  VectorX<double> input;        // scaled input; size 0 when the log has none (eval only)
  VectorX<double> time;         // time of each kept sample [s]
  double sample_time = 0;       // of the log [s]
  double kept_sample_time = 0;  // between kept samples
  std::size_t rows = 0;         // data rows in the file
  std::string hash;             // FNV-1a 64 of the file, hex
  std::string features;         // "measured" | "reference"
  std::string position_column;  // the column the motion was built from
  std::string input_unit;       // as the log states it ("" if it does not)
  std::string split_from;       // --split-at-gaps: the file this record is a piece of ("" if it is the whole file)
  double cutoff_hz = 0;         // the cut-off used (0: no filter)
  DataOptions options;
  preprocess::PreparedRecord prepared;  // what the library did (choices, time grid, warnings)
  ObservationMap<double> observation;   // with decimation: how a full-rate column maps to the rows (else empty)

  bool has_input() const { return input.size() > 0; }
  Index size() const { return motion.size(); }
  json::Value describe() const;
};

inline void add_data_options(ArgParser& p, DataOptions& d) {
  p.section("Data (a CSV log with a header line of column names)");
  p.add_string("--data", "FILE", &d.file, "the CSV log (required)");
  p.add_string("--time", "NAME", &d.time_column,
               "time column [s]; put on a uniform grid (jitter, dropped and doubled samples repaired)");
  p.add_double("--dt", "SECONDS", &d.dt, "sample time; replaces the time column", 0.0, kInf, true, false);
  p.add_choice("--time-unit", &d.time_unit, kTimeUnits, "unit of the time column (--dt is in seconds)");
  p.add_double("--time-tolerance", "FRACTION", &d.time_tolerance,
               "timestamps within this fraction of the sample time of the uniform grid are used as they are; "
               "otherwise the log is interpolated onto the grid",
               0.0, 1.0);
  p.add_int("--max-gap", "N", &d.max_gap,
            "longest time step, in sample times, that is filled by interpolation (and N - 1 missing values in a row); "
            "longer gaps are refused",
            1, 1000000);
  p.add_flag("--split-at-gaps", &d.split_at_gaps,
             "a log whose time goes backwards or has a gap longer than --max-gap becomes one record per piece between "
             "the breaks, each on its own time grid and preprocessed on its own (nothing is interpolated or filtered "
             "across a break); pieces too short to be a record are dropped and reported");
  p.add_double("--sample-time-tolerance", "FRACTION", &d.sample_time_tolerance,
               "relative difference of sample times up to which several logs count as one loop's", 0.0, 1.0);
  p.add_string("--position", "NAME", &d.position_column, "measured position column");
  p.add_string("--input", "NAME", &d.input_column, "input column (actuator command: force, torque, voltage)");
  p.add_string("--reference", "NAME", &d.reference_column, "reference position column (optional)");
  p.add_choice("--position-unit", &d.position_unit, kPositionUnits,
               "unit of the position columns; deg is converted to rad, mm and um to m");
  p.add_double("--position-scale", "K", &d.position_factor,
               "constant factor on the position columns, to the unit of --position-unit, e.g. 6.283185307179586/4096 "
               "for an encoder count of 4096 per turn in rad",
               -1e12, 1e12);
  p.add_double("--input-scale", "K", &d.input_scale,
               "constant factor on the input, e.g. 35.15 N/V to turn the EMPS voltage into force", -1e12, 1e12);
  p.add_choice("--preset", &d.preset, {"none", "idim-ls"},
               "idim-ls: the published EMPS IDIM-LS preprocessing (Butterworth at fs/10 unless --cutoff, diffcent, rows "
               "from --edge-samples (50) on, Matlab decimate() by --decimate (10) of q, qd, qdd and the input)");
  p.add_int("--filter-order", "N", &d.filter_order,
            "order of the zero-phase Butterworth low-pass on the position before differentiation; 0: no filter", 0, 8);
  p.add_double("--cutoff", "HZ", &d.cutoff_hz,
               "cut-off of that filter (default: fit and discover choose it by the physical model's cross-validated "
               "residual on the log, or where the position's spectrum meets its noise floor when that fails; eval takes "
               "the model file's)",
               0.0, kInf, true, false);
  p.add_int("--edge-samples", "N", &d.edge_samples, "samples dropped at each end (default: the settling time of the filters)", 0,
            100000000, false);
  p.add_int("--decimate", "N", &d.decimate,
            "keep every N-th sample after an anti-alias low-pass (Matlab decimate's Chebyshev filter) of q, qd, qdd and "
            "the input",
            1, 100000);
  p.add_int("--pick-every", "N", &d.pick_every, "keep every N-th sample, without a filter", 1, 100000);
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
  // Kept from a model file (eval), it yields to a --dt given: the time column is then not read.
  if (d.split_at_gaps && d.dt > 0 && p.given("--split-at-gaps"))
    p.bad("--split-at-gaps", "splits the log where its time column breaks; with --dt the time column is not read");
  if (d.input_scale == 0.0) p.bad("--input-scale", "expected a non-zero factor, got 0");
  if (d.position_factor == 0.0) p.bad("--position-scale", "expected a non-zero factor, got 0");
  if (d.preset == "idim-ls" && d.filter_order == 0) p.bad("--preset", "idim-ls filters the position: --filter-order must be > 0");
  if (d.preset == "idim-ls" && !p.given("--decimate")) d.decimate = 10;
  d.input_explicit = p.given("--input");
  d.time_unit_explicit = p.given("--time-unit");
  d.position_unit_explicit = p.given("--position-unit");
  d.input_scale_explicit = p.given("--input-scale");
}

// seconds per unit of the time column.
inline double time_scale(const std::string& unit) {
  return unit == "ms" ? 1e-3 : unit == "us" ? 1e-6 : unit == "ns" ? 1e-9 : 1.0;
}

// A linear position unit (m, mm, um), as opposed to an angle (rad, deg).
inline bool linear_unit(const std::string& unit) { return unit == "m" || unit == "mm" || unit == "um"; }

// rad or m per unit of the position columns.
inline double position_scale(const std::string& unit) {
  if (unit == "deg") return 3.14159265358979323846 / 180.0;
  if (unit == "mm") return 1e-3;
  if (unit == "um") return 1e-6;
  return 1.0;
}

// The library's options for these data options.
inline preprocess::RecordOptions record_options(const DataOptions& o) {
  preprocess::RecordOptions r;
  r.preset = o.preset;
  r.filter_order = o.filter_order;
  r.cutoff_hz = o.cutoff_hz;
  r.edge_samples = o.edge_samples;
  r.decimate = o.decimate;
  r.pick_every = o.pick_every;
  r.position_scale = o.position_factor * position_scale(o.position_unit);
  r.input_scale = o.input_scale;
  r.time_scale = time_scale(o.time_unit);
  r.dt = o.dt;
  r.time.on_grid_tolerance = o.time_tolerance;
  r.time.max_gap_samples = o.max_gap;
  return r;
}

namespace detail {

// The names a column of each role is often logged under; a header holding exactly one of them is
// suggested when the given name is missing (a log with "time, position, torque" and the default --time t).
inline std::string lowercase(std::string u) {
  for (char& c : u) c = char(std::tolower(static_cast<unsigned char>(c)));
  return u;
}
inline bool one_of(const std::string& u, std::initializer_list<const char*> names) {
  return std::any_of(names.begin(), names.end(), [&](const char* n) { return u == n; });
}

inline const std::vector<std::string>& usual_names(const std::string& role) {
  static const std::vector<std::string> time = {"t", "time", "timestamp", "time_s"};
  static const std::vector<std::string> position = {"q", "position", "pos", "angle", "theta", "x"};
  static const std::vector<std::string> input = {"u", "input", "torque", "force", "tau", "voltage", "current"};
  static const std::vector<std::string> reference = {"r", "ref", "reference", "q_ref", "qref", "setpoint"};
  static const std::vector<std::string> none;
  return role == "time" ? time : role == "position" ? position : role == "input" ? input : role == "reference" ? reference : none;
}

// A header name for a missing column: the same name in another case or with a unit suffix
// ("Time [s]", "q_rad"), else the one header name that is a usual name of the role; "" if none.
inline std::string near_name(const std::vector<std::string>& names, const std::string& name, const std::string& role = "") {
  const auto matches = [&](const std::string& have, const std::string& want) {
    return have == want || (have.size() > want.size() && have.compare(0, want.size(), want) == 0 &&
                            std::string(" [(_").find(have[want.size()]) != std::string::npos);
  };
  for (const auto& n : names)
    if (matches(lowercase(n), lowercase(name))) return n;
  std::string pick;
  for (const auto& n : names)
    for (const auto& usual : usual_names(role))
      if (matches(lowercase(n), usual) && n != pick) {
        if (!pick.empty()) return {};  // two candidates: the user chooses
        pick = n;
        break;
      }
  return pick;
}

inline const std::vector<double>& column(const csv::Table& t, const std::string& name, const std::string& option,
                                         const std::string& role) {
  if (!t.has(name)) {
    std::string list;
    for (const auto& n : t.names) list += (list.empty() ? "" : ", ") + n;
    const std::string near = near_name(t.names, name, role);
    throw Error(t.source + ": line " + std::to_string(t.names_line) + ": no " + role + " column '" + name +
                "' (the header has: " + list + "); " +
                (near.empty() ? "name it with " + option + " NAME" : "did you mean " + option + " '" + near + "'?"));
  }
  return t.column(name);
}

// The unit the log states for a column: its entry in a units line under the names, else a unit in
// brackets after its name ("t [ms]", "q (deg)"); "" if neither.
inline std::string logged_unit(const csv::Table& t, const std::string& column) {
  const auto i = static_cast<std::size_t>(std::find(t.names.begin(), t.names.end(), column) - t.names.begin());
  if (i < t.units.size() && !t.units[i].empty()) return t.units[i];
  const std::size_t open = column.find_last_of("[(");
  if (open == std::string::npos || open == 0) return {};
  const char close = column[open] == '[' ? ']' : ')';
  if (column.back() != close) return {};
  return csv::detail::unit_text(column.substr(open));
}

// A stated unit as one of the tool's (kTimeUnits or kPositionUnits), or "" when it is none of them.
inline std::string known_unit(const std::string& stated, const std::string& role) {
  const std::string u = lowercase(stated);
  const auto any = [&](std::initializer_list<const char*> names) { return one_of(u, names); };
  if (role == "time") {
    if (any({"s", "sec", "secs", "second", "seconds"})) return "s";
    if (any({"ms", "msec", "millisecond", "milliseconds"})) return "ms";
    if (any({"us", "\xc2\xb5s", "\xce\xbcs", "usec", "microsecond", "microseconds"})) return "us";  // micro sign, Greek mu
    if (any({"ns", "nsec", "nanosecond", "nanoseconds"})) return "ns";
    return {};
  }
  if (any({"rad", "radian", "radians"})) return "rad";
  if (any({"deg", "degree", "degrees", "\xc2\xb0"})) return "deg";
  if (any({"m", "meter", "meters", "metre", "metres"})) return "m";
  if (any({"mm", "millimeter", "millimeters", "millimetre", "millimetres"})) return "mm";
  if (any({"um", "\xc2\xb5m", "\xce\xbcm", "micrometer", "micrometers", "micron", "microns"})) return "um";
  return {};
}

// A stated unit the tool does not read, and what to give for it: "" for a unit it reads or text it
// does not recognise as a unit (a name's annotation, "q (joint 1)"). Reading such a column as rad, m
// or s gives a model whose every parameter is that factor off.
inline std::string foreign_unit_remedy(const std::string& stated, const std::string& role) {
  const std::string u = lowercase(stated);
  const auto any = [&](std::initializer_list<const char*> names) { return one_of(u, names); };
  const bool counter = any({"count", "counts", "cnt", "cnts", "inc", "incr", "increment", "increments", "tick", "ticks", "step",
                            "steps", "sample", "samples", "cycle", "cycles", "#"});
  if (role == "time") {
    if (counter) return "a sample counter, not a time: give --dt SECONDS, the sample time";
    if (any({"min", "mins", "minute", "minutes", "h", "hr", "hour", "hours"}))
      return "which the tool does not read: convert the column to seconds, or give --dt SECONDS, the sample time";
    return {};
  }
  if (u.find("/s") != std::string::npos || u.find("/min") != std::string::npos || u == "rpm")
    return "a velocity, not a position: name the position column with --position NAME";
  if (counter)
    return "encoder counts, which the tool does not read as a position: give --position-scale K, the rad per count "
           "(with --position-unit m, the m per count), e.g. 0.0015339807878856412 for 4096 counts per turn";
  struct Scale {
    const char* name;
    const char* unit;
    const char* factor;
  };
  static const Scale scales[] = {{"mrad", "rad", "0.001"},
                                 {"urad", "rad", "1e-06"},
                                 {"rev", "rad", "6.283185307179586"},
                                 {"revs", "rad", "6.283185307179586"},
                                 {"revolution", "rad", "6.283185307179586"},
                                 {"revolutions", "rad", "6.283185307179586"},
                                 {"turn", "rad", "6.283185307179586"},
                                 {"turns", "rad", "6.283185307179586"},
                                 {"arcmin", "rad", "0.0002908882086657216"},
                                 {"arcsec", "rad", "4.84813681109536e-06"},
                                 {"grad", "rad", "0.015707963267948967"},
                                 {"gon", "rad", "0.015707963267948967"},
                                 {"cm", "m", "0.01"},
                                 {"nm", "m", "1e-09"},
                                 {"in", "m", "0.0254"},
                                 {"inch", "m", "0.0254"},
                                 {"inches", "m", "0.0254"}};
  for (const Scale& x : scales)
    if (u == x.name)
      return std::string("which the tool does not read: give --position-unit ") + x.unit + " --position-scale " + x.factor +
             " (" + x.unit + " per " + x.name + ")";
  return {};
}

// The input unit that records state (unit, file): "" if none does; refused where two differ, as
// joining them would fit one model to inputs that many times apart.
inline std::string same_input_unit(const std::vector<std::pair<std::string, std::string>>& units) {
  const std::pair<std::string, std::string>* first = nullptr;
  for (const auto& u : units) {
    if (u.first.empty()) continue;
    if (!first) first = &u;
    else if (u.first != first->first)
      throw Error(u.second + ": the input is logged in " + u.first + ", in " + first->second + " in " + first->first +
                  ": convert one of the logs so that they share a unit");
  }
  return first ? first->first : std::string();
}

// eval: a log that states its input in another unit than the model's training log did (A against
// mA, N m against % of rated torque) gives a feedforward that many times off: refused, unless an
// --input-scale takes charge of it (then a warning).
inline void check_model_input_unit(const DataOptions& o, const std::string& file, const std::string& unit,
                                   std::vector<std::string>& warnings) {
  if (unit.empty() || o.model_input_unit.empty() || unit == o.model_input_unit) return;
  const std::string what = file + ": the input column '" + o.input_column + "' is logged in " + unit +
                           ", and the model was made from a log with the input in " + o.model_input_unit;
  if (o.input_scale_explicit) {
    warnings.push_back(what + "; read with --input-scale " + json::detail::format_number(o.input_scale) + ", as the options say");
    return;
  }
  throw Error(what + ": convert the log, or give --input-scale K (model units per logged unit)");
}

// A column whose log states a unit other than the one it is read in: refused unless the unit was
// given (a log in ms or deg read as s or rad fits a model with parameters 10^3 or 57 times off);
// where it was given, it wins and `warnings` says so.
inline void check_logged_unit(const csv::Table& t, const std::string& column, const std::string& role, const std::string& used,
                              bool given, const char* option, std::vector<std::string>& warnings) {
  const std::string stated = logged_unit(t, column);
  const std::string known = known_unit(stated, role);
  const std::string where = t.units.empty() ? "its name" : "line " + std::to_string(t.header_line);
  if (const std::string remedy = known.empty() ? foreign_unit_remedy(stated, role) : std::string(); !remedy.empty()) {
    const std::string what = t.source + ": column '" + column + "' is logged in " + stated + " (" + where + ")";
    if (!given) throw Error(what + ", " + remedy);
    warnings.push_back(what + ", read with the options' unit and scale");
    return;
  }
  if (known.empty() || known == used) return;
  const std::string what = t.source + ": column '" + column + "' is logged in " + known + " (" + where + ")";
  if (given) {
    warnings.push_back(what + " but read in " + used + ", as the options say");
    return;
  }
  throw Error(what + " and would be read in " + used + ": give " + option + " " + known);
}

}  // namespace detail

// One file's columns, as the library takes them; also the file's row count and hash. fill: missing
// values repaired (fill_missing); read_pieces repairs them per piece instead.
inline preprocess::RawRecord read_record(const DataOptions& o, const std::string& file, std::size_t* rows = nullptr,
                                         std::string* hash = nullptr, bool fill = true) {
  const std::string text = read_text_file(file, csv::Options{}.max_file_bytes);
  if (hash) *hash = fnv1a_hex(text);
  csv::Options read_options;
  read_options.missing_as_nan = true;  // a lost sample is repaired below, as the time grid repairs a dropped one
  const csv::Table t = csv::read(text, file, read_options);
  if (rows) *rows = t.rows();
  preprocess::RawRecord raw;
  raw.source = file;
  raw.header_line = t.header_line;
  if (t.preamble_lines > 0)
    raw.warnings.push_back(file + ": the column names are on line " + std::to_string(t.names_line) + "; the " +
                           std::to_string(t.preamble_lines) + " line(s) from line " +
                           std::to_string(t.names_line - t.preamble_lines) +
                           " above them are not a table (a logger's settings) and were skipped");
  raw.time_column = o.time_column;
  raw.position_column = o.features == "reference" ? o.reference_column : o.position_column;
  raw.input_column = o.input_column;
  raw.position = o.features == "reference" ? detail::column(t, o.reference_column, "--reference", "reference")
                                           : detail::column(t, o.position_column, "--position", "position");
  const bool want_input = o.input_required || o.input_explicit || t.has(o.input_column);
  if (want_input) {
    raw.input = detail::column(t, o.input_column, "--input", "input");
    raw.input_unit = detail::logged_unit(t, o.input_column);
    detail::check_model_input_unit(o, file, raw.input_unit, raw.warnings);
  }
  if (o.dt <= 0) {
    if (!t.has(o.time_column)) {
      std::string list;
      for (const auto& n : t.names) list += (list.empty() ? "" : ", ") + n;
      const std::string near = detail::near_name(t.names, o.time_column, "time");
      throw Error(file + ": line " + std::to_string(t.names_line) + ": no time column '" + o.time_column +
                  "' (the header has: " + list + "); " +
                  (near.empty() ? "name it with --time NAME, or give the sample time with --dt SECONDS"
                                : "did you mean --time '" + near + "'?"));
    }
    raw.time = t.column(o.time_column);
    // Date-times are read as seconds (csv.hpp); a time unit kept from a model made on a log in ms
    // must not scale them.
    const std::string& first =
        t.date_times[std::size_t(std::find(t.names.begin(), t.names.end(), o.time_column) - t.names.begin())];
    if (!first.empty() && o.time_unit != "s") {
      if (o.time_unit_explicit)
        throw Error(file + ": time column '" + o.time_column + "' holds date-times (the first is " + first +
                    "), read as seconds: --time-unit " + o.time_unit + " does not apply to it");
      for (double& x : raw.time) x /= time_scale(o.time_unit);
    }
    detail::check_logged_unit(t, o.time_column, "time", o.time_unit, o.time_unit_explicit, "--time-unit", raw.warnings);
  }
  // A --position-scale takes charge of the unit too (counts, or a factor the user worked out).
  detail::check_logged_unit(t, raw.position_column, "position", o.position_unit,
                            o.position_unit_explicit || o.position_factor != 1.0, "--position-unit", raw.warnings);
  if (fill) raw = preprocess::fill_missing(std::move(raw), record_options(o).time);
  // A constant input under a moving axis (a drive that was off, or the wrong column) leaves nothing
  // to fit: every parameter but the offset would come out 0 and the file would look like a model.
  // Without motion either, the identifiability report says more.
  const auto constant = [](const std::vector<double>& x) {
    return std::all_of(x.begin(), x.end(), [&](double v) { return v == x.front(); });
  };
  if (o.input_required && !raw.input.empty() && constant(raw.input) && !constant(raw.position)) {
    char v[32];
    std::snprintf(v, sizeof v, "%.9g", raw.input.front());
    throw Error(file + ": input column '" + o.input_column + "' is constant (" + v + " on all " +
                std::to_string(raw.input.size()) +
                " rows): there is nothing to fit; check that --input names the logged force, torque or voltage");
  }
  return raw;
}

inline LoadedData loaded_from(const DataOptions& o, const std::string& file, preprocess::PreparedRecord r) {
  LoadedData d;
  d.options = o;
  d.options.file = file;
  d.motion = r.motion;
  d.input = r.input;
  d.time = r.time;
  d.sample_time = r.sample_time;
  d.kept_sample_time = r.kept_sample_time;
  d.features = o.features;
  d.position_column = o.features == "reference" ? o.reference_column : o.position_column;
  d.cutoff_hz = r.cutoff_hz;
  d.observation = r.observation;
  d.prepared = std::move(r);
  return d;
}

// The sample time the log will be prepared at [s]: --dt, or its time grid's.
inline double record_sample_time(const preprocess::RawRecord& raw, const DataOptions& o) {
  if (o.dt > 0) return o.dt;
  const preprocess::RecordOptions ro = record_options(o);
  return preprocess::record_time_grid(raw, ro).report.sample_time;
}

// What --split-at-gaps did to one file: its breaks, and its pieces kept as records or dropped.
struct LogSplit {
  struct Dropped {
    preprocess::TimePiece rows;  // data rows [begin, end)
    std::size_t samples = 0;     // on the piece's time grid
    std::string reason;          // what a record needs
  };
  std::string file;
  std::size_t header_line = 1;
  preprocess::TimeBreaks breaks;
  std::vector<std::string> records;  // the names of the pieces kept
  std::vector<Dropped> dropped;

  std::string dropped_text(const Dropped& x) const {
    return file + " rows " + std::to_string(x.rows.begin + 1) + "-" + std::to_string(x.rows.end) + " (lines " +
           std::to_string(header_line + 1 + x.rows.begin) + "-" + std::to_string(header_line + x.rows.end) +
           "): " + std::to_string(x.samples) + " sample(s), expected " + x.reason;
  }
  // For stderr: what was split, each break, and (warnings) each piece dropped.
  std::vector<std::string> notes() const {
    const std::size_t k = breaks.breaks.size();
    std::vector<std::string> n{file + ": --split-at-gaps: " + std::to_string(breaks.pieces.size()) + " pieces at " +
                               std::to_string(k) + (k == 1 ? " break" : " breaks") + " of the time column; " +
                               std::to_string(records.size()) + " kept as records"};
    for (const auto& b : breaks.breaks) n.push_back(file + ": break: " + b.describe(header_line));
    return n;
  }
  std::vector<std::string> warnings() const {
    std::vector<std::string> w;
    for (const auto& x : dropped) w.push_back(dropped_text(x) + ": too short to be a record, dropped (--split-at-gaps)");
    return w;
  }
  json::Value describe() const {
    json::Value j = json::Value::object();
    j["file"] = file;
    j["pieces"] = double(breaks.pieces.size());
    j["median_step"] = breaks.median_step;
    json::Value bs = json::Value::array();
    for (const auto& b : breaks.breaks) {
      json::Value x = json::Value::object();
      x["kind"] = b.backwards ? "backwards" : "gap";
      x["data_row"] = double(b.row + 1);
      x["line"] = double(header_line + 1 + b.row);
      x["time_before"] = b.before;
      x["time_after"] = b.after;
      x["gap_s"] = b.backwards ? json::Value() : json::Value(b.after - b.before);
      x["sample_times"] = b.backwards ? json::Value() : json::Value(b.sample_times);
      x["text"] = b.describe(header_line);
      bs.push_back(x);
    }
    j["breaks"] = bs;
    json::Value rs = json::Value::array();
    for (const auto& r : records) rs.push_back(r);
    j["records"] = rs;
    json::Value ds = json::Value::array();
    for (const auto& x : dropped) {
      json::Value d = json::Value::object();
      json::Value rows = json::Value::array();
      rows.push_back(double(x.rows.begin + 1));
      rows.push_back(double(x.rows.end));
      d["rows"] = rows;
      d["first_line"] = double(header_line + 1 + x.rows.begin);
      d["samples"] = double(x.samples);
      d["reason"] = "expected " + x.reason;
      ds.push_back(d);
    }
    j["dropped"] = ds;
    return j;
  }
};

// The reports' "split_at_gaps": every file that was split (none: an empty list).
inline json::Value splits_json(const std::vector<LogSplit>& splits) {
  json::Value a = json::Value::array();
  for (const LogSplit& s : splits) a.push_back(s.describe());
  return a;
}
inline json::Value splits_json(const std::optional<LogSplit>& split) {
  return splits_json(split ? std::vector<LogSplit>{*split} : std::vector<LogSplit>{});
}

// One file's raw records: the file, or with --split-at-gaps and a time that breaks the pieces
// between the breaks that are long enough to be records (split says what was done).
struct LogPieces {
  std::vector<preprocess::RawRecord> records;
  std::optional<LogSplit> split;
};

inline LogPieces read_pieces(const DataOptions& o, const std::string& file, std::size_t* rows = nullptr,
                             std::string* hash = nullptr) {
  LogPieces out;
  if (!o.split_at_gaps || o.dt > 0) {
    out.records.push_back(read_record(o, file, rows, hash));
    return out;
  }
  const preprocess::RecordOptions ro = record_options(o);
  const preprocess::RawRecord raw = read_record(o, file, rows, hash, false);
  preprocess::RawRecord filled = preprocess::fill_missing(raw, ro.time);
  preprocess::TimeGridOptions to = ro.time;
  to.seconds_per_unit = ro.time_scale;
  LogSplit s;
  s.file = file;
  s.header_line = raw.header_line;
  // The breaks are found on the repaired time; missing values are then repaired within each piece,
  // never from rows across a break.
  s.breaks = preprocess::find_time_breaks(filled.time, raw.source, raw.time_column, to, raw.header_line);
  if (s.breaks.breaks.empty()) {
    out.records.push_back(std::move(filled));
    return out;
  }
  s.breaks.pieces.back().end = raw.position.size();  // the last piece's trailing rows with a missing value too
  for (const preprocess::TimePiece& piece : s.breaks.pieces) {
    preprocess::RawRecord r = preprocess::fill_missing(preprocess::record_rows(raw, piece.begin, piece.end), ro.time);
    // The length check of prepare_record, on the samples of the piece's own time grid.
    LogSplit::Dropped x{piece, piece.rows(), "at least 2 rows with increasing time, for a sample time"};
    const bool increases = std::adjacent_find(r.time.begin(), r.time.end(), std::less<double>()) != r.time.end();
    if (increases) {
      const preprocess::TimeGrid g = preprocess::record_time_grid(r, ro);
      preprocess::RecordMinimum need = preprocess::min_record_samples(ro, g.report.sample_time);
      if (o.cutoff_chosen && need.samples < preprocess::kMinCutoffChoiceSamples)
        need = {preprocess::kMinCutoffChoiceSamples, "at least " + std::to_string(preprocess::kMinCutoffChoiceSamples) +
                                                         " samples (the cut-off was chosen on the pieces)"};
      x.samples = g.report.rows_out, x.reason = need.reason;
      if (x.samples >= need.samples) {
        if (out.records.empty()) r.warnings.insert(r.warnings.begin(), raw.warnings.begin(), raw.warnings.end());
        s.records.push_back(r.source);
        out.records.push_back(std::move(r));
        continue;
      }
    }
    s.dropped.push_back(x);
  }
  if (out.records.empty()) {
    std::string list;
    for (const auto& x : s.dropped) list += "; " + s.dropped_text(x);
    throw Error(file + ": --split-at-gaps: none of the " + std::to_string(s.breaks.pieces.size()) + " pieces between the " +
                std::to_string(s.breaks.breaks.size()) + " break(s) of the time column is long enough to be a record" + list +
                " (the first break: " + s.breaks.breaks.front().describe(s.header_line) + ")");
  }
  out.split = std::move(s);
  return out;
}

// One file's records, each prepared on its own (with --split-at-gaps the pieces of read_pieces).
// check_sample_time, if given, sees each record's sample time before it is filtered (eval refuses a
// log at another rate than the model's there, before the model's cut-off meets the log's Nyquist
// limit).
struct LoadedFile {
  std::vector<LoadedData> records;
  std::optional<LogSplit> split;
};

inline LoadedFile load_file(const DataOptions& o, const std::function<void(double)>& check_sample_time = {}) {
  std::size_t rows = 0;
  std::string hash;
  LogPieces pieces = read_pieces(o, o.file, &rows, &hash);
  LoadedFile out;
  out.split = std::move(pieces.split);
  for (const preprocess::RawRecord& raw : pieces.records) {
    if (check_sample_time) check_sample_time(record_sample_time(raw, o));
    LoadedData d = loaded_from(o, raw.source, preprocess::prepare_record(raw, record_options(o)));
    d.input_unit = raw.input_unit;
    d.rows = out.split ? raw.position.size() : rows;
    d.hash = hash;
    if (out.split) d.split_from = o.file;
    out.records.push_back(std::move(d));
  }
  return out;
}

// The whole file as one record (--split-at-gaps ignored).
inline LoadedData load_data(const DataOptions& o, const std::function<void(double)>& check_sample_time = {}) {
  DataOptions whole = o;
  whole.split_at_gaps = false;
  return std::move(load_file(whole, check_sample_time).records.front());
}

// Records of one file back to back (motion.starts: the seams), named by the file; the description,
// options and choices are the first record's. The sample times must agree as separate files' do.
inline LoadedData join_file(const LoadedFile& f, double sample_time_tolerance) {
  if (f.records.size() == 1) return f.records.front();
  std::vector<double> ts;
  std::vector<std::string> names;
  std::vector<Motion<double>> ms;
  std::vector<ObservationMap<double>> maps;
  std::vector<double> u, t;
  for (const LoadedData& r : f.records) {
    ts.push_back(r.sample_time), names.push_back(r.options.file);
    ms.push_back(r.motion), maps.push_back(r.observation);
    u.insert(u.end(), r.input.data(), r.input.data() + r.input.size());
    t.insert(t.end(), r.time.data(), r.time.data() + r.time.size());
  }
  preprocess::check_same_sample_time(ts, names, sample_time_tolerance);
  LoadedData d = f.records.front();
  d.options.file = d.split_from;
  d.motion = concatenate(ms);
  d.observation = join_observations(maps, ms);
  d.input = Eigen::Map<const VectorX<double>>(u.data(), Index(u.size()));
  d.time = Eigen::Map<const VectorX<double>>(t.data(), Index(t.size()));
  for (std::size_t i = 1; i < f.records.size(); ++i) d.rows += f.records[i].rows;
  return d;
}

// Several files, each prepared on its own (nothing is filtered or differentiated across a seam),
// joined back to back: motion.starts holds the seams; the sample times must agree within
// --sample-time-tolerance. rows and hash are those of the first file; `prepared` of the first file.
inline LoadedData load_records(const DataOptions& o, const std::vector<std::string>& files) {
  if (files.empty()) throw Error("load_records: no files");
  std::vector<preprocess::RawRecord> raws;
  std::size_t rows0 = 0;
  std::string hash0;
  for (std::size_t i = 0; i < files.size(); ++i) {
    std::size_t rows = 0;
    std::string hash;
    raws.push_back(read_record(o, files[i], &rows, &hash));
    if (i == 0) rows0 = rows, hash0 = hash;
  }
  std::vector<std::pair<std::string, std::string>> units;
  for (const auto& r : raws) units.emplace_back(r.input_unit, r.source);
  const std::string input_unit = detail::same_input_unit(units);
  preprocess::PreparedRecords all = preprocess::prepare_records(raws, record_options(o), o.sample_time_tolerance);
  LoadedData d = loaded_from(o, files.front(), all.records.front());
  d.input_unit = input_unit;
  d.motion = all.motion;
  d.input = all.input;
  std::vector<ObservationMap<double>> maps;
  std::vector<Motion<double>> rows;
  for (const auto& r : all.records) maps.push_back(r.observation), rows.push_back(r.motion);
  d.observation = join_observations(maps, rows);
  std::vector<double> t;
  for (const auto& r : all.records) t.insert(t.end(), r.time.data(), r.time.data() + r.time.size());
  d.time = Eigen::Map<const VectorX<double>>(t.data(), Index(t.size()));
  d.rows = rows0;
  d.hash = hash0;
  return d;
}

inline json::Value LoadedData::describe() const {
  json::Value j = json::Value::object();
  j["file"] = options.file;
  if (!split_from.empty()) j["split_from"] = split_from;
  j["hash"] = hash;
  j["rows"] = static_cast<double>(rows);
  j["sample_time"] = sample_time;
  j["time_source"] = options.dt > 0 ? "--dt" : "column '" + options.time_column + "'";
  j["position_unit"] = options.position_unit;
  j["position_scale"] = options.position_factor;
  j["time_unit"] = options.time_unit;
  j["features"] = features;
  j["position_column"] = position_column;
  j["input_column"] = has_input() ? json::Value(options.input_column) : json::Value();
  j["input_scale"] = options.input_scale;
  j["input_unit"] = input_unit.empty() ? json::Value() : json::Value(input_unit);
  j["preprocessing"] = prepared.describe();
  j["samples_kept"] = static_cast<double>(motion.size());
  j["kept_sample_time"] = kept_sample_time;
  return j;
}

}  // namespace pgnn::cli
