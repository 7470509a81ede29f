#pragma once
// Pieces shared by the `pgnn` subcommands: exit codes, report helpers, and the preprocessing
// stored in a model file's provenance (written by fit, reused by eval).
#include <pgnn/feedforward/pgnn_feedforward.hpp>
#include <pgnn/fit/input_sign.hpp>
#include <pgnn/fit/position_unit.hpp>
#include <pgnn/io/atomic_file.hpp>
#include <pgnn/io/json.hpp>
#include <pgnn/metrics.hpp>
#include <pgnn/rows.hpp>
#include <pgnn/models/linear_axis_model.hpp>
#include <pgnn/models/roll_axis_model.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <string>
#include <vector>

#include "args.hpp"
#include "data.hpp"

namespace pgnn::cli {

// Exit codes of the `pgnn` tool.
inline constexpr int kExitOk = 0;
inline constexpr int kExitError = 1;          // bad data, unreadable files, unidentifiable model
inline constexpr int kExitUsage = 2;          // bad command line
inline constexpr int kExitDiverged = 3;       // training diverged (best parameters saved)
inline constexpr int kExitInterrupted = 130;  // SIGINT (best model so far saved)

// A finite number, or null (JSON has no inf/NaN).
inline json::Value number_or_null(double x) { return std::isfinite(x) ? json::Value(x) : json::Value(); }

// {"ma", "rms", "inf", "relative"} of u - f; relative = ||u - f||_2 / ||u||_2.
inline json::Value residual_json(const VectorX<double>& u, const VectorX<double>& f) {
  const VectorX<double> e = u - f;
  json::Value r = json::Value::object();
  r["ma"] = ma(e);
  r["rms"] = rms(e);
  r["inf"] = inf_norm(e);
  r["relative"] = relative_error(u, f);
  r["explained_variance"] = explained_variance(u, f);
  return r;
}

// Below this share of the input's variation about its mean, the physical model explains too little
// to be read as the axis's model: a wrong column (a position or reference given as --input), a
// model that does not suit the axis, or a log that does not excite it (the mean alone explains 0).
constexpr double kExplainsLittle = 0.2;

inline std::string explains_little_message(const std::string& files, const std::string& model, double explained,
                                           const std::string& rows) {
  return files + ": the " + model + " explains only " + format_number(100 * std::max(0.0, explained)) +
         " % of the input's variation about its mean on the " + rows +
         " (an offset alone explains 0 %); check that --input and --position name the right columns, that the model suits "
         "the axis and that the log excites it";
}

inline std::string join_args(int argc, char** argv) {
  std::string s;
  for (int i = 0; i < argc; ++i) s += (i ? " " : "") + std::string(argv[i]);
  return s;
}

// Creates the directory an output file goes to, and rejects a directory as the file.
inline void prepare_output(const ArgParser& p, const std::string& option, const std::string& path) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (fs::is_directory(path, ec)) p.bad(option, "expected a file name, got the directory " + quote_arg(path));
  make_directories(fs::path(path).parent_path().string());
}

// "model.json" -> "model.report.json"
inline std::string default_report_path(const std::string& out) {
  namespace fs = std::filesystem;
  fs::path p(out);
  if (p.extension() == ".json") p.replace_extension("");
  return p.string() + ".report.json";
}

inline void print_note(bool quiet, const std::string& text) {
  if (!quiet) std::fprintf(stderr, "%s\n", text.c_str());
}

// The library's warnings on a loaded record (a repaired time grid, a slow sample time): on stderr
// as well as in the report.
inline void print_preprocessing_warnings(bool quiet, const char* command, const LoadedData& d) {
  for (const std::string& w : d.prepared.warnings) print_note(quiet, "pgnn " + std::string(command) + ": warning: " + w);
}

// What --split-at-gaps did to a file: its pieces and breaks (notes), and the pieces dropped
// (warnings, printed even when quiet: samples left out are news), then each record's warnings.
inline void print_file_warnings(bool quiet, const char* command, const LoadedFile& f) {
  const std::string head = "pgnn " + std::string(command) + ": ";
  if (f.split) {
    for (const std::string& n : f.split->notes()) print_note(quiet, head + "note: " + n);
    for (const std::string& w : f.split->warnings()) print_note(false, head + "warning: " + w);
  }
  for (const LoadedData& r : f.records) print_preprocessing_warnings(quiet, command, r);
}

// A reversed input (fit/input_sign.hpp): what the fit on -u does better, and what to do.
inline std::string input_sign_message(const std::string& files, const InputSignCheck<double>& c,
                                      const std::vector<std::string>& names, const std::vector<bool>& at_bound) {
  std::string bound;
  for (std::size_t i = 0; i < names.size() && i < at_bound.size(); ++i)
    if (at_bound[i]) bound += (bound.empty() ? "" : ", ") + names[i];
  return files + ": the input's sign looks reversed: the physical model fitted to the negated input leaves " +
         format_number(100 * c.energy_ratio) + " % of the residual energy of the fit to the input" +
         (bound.empty() ? std::string() : " (" + bound + " held at the bound 0)") +
         "; if the log's input has the opposite sign to the motion, negate it with --input-scale (-1, or minus the factor given)";
}

// The report's "input_sign" object.
inline json::Value input_sign_json(const InputSignCheck<double>& c) {
  json::Value sg = json::Value::object();
  sg["reversed"] = c.reversed;
  sg["energy_ratio"] = number_or_null(c.energy_ratio);
  sg["note"] =
      "training residual energy of the physical fit to the negated input, relative to the fit to the input (null: the "
      "negated input does not identify the model)";
  return sg;
}

// An angle logged in degrees (fit/position_unit.hpp): what the fit in degrees does better, and what to do.
inline std::string position_unit_message(const std::string& files, const PositionUnitCheck<double>& c) {
  return files + ": the position looks like degrees: it spans " + format_number(c.range) +
         " as logged, and the physical model fitted with it read as degrees (times pi/180) leaves " +
         format_number(100 * c.energy_ratio) +
         " % of the residual energy of the fit as logged; if the log's angle is in degrees, add --position-unit deg (in "
         "encoder counts: --position-scale with the angle per count)";
}

// The report's "position_unit" object.
inline json::Value position_unit_json(const PositionUnitCheck<double>& c) {
  json::Value pu = json::Value::object();
  pu["degrees"] = c.degrees;
  pu["energy_ratio"] = number_or_null(c.energy_ratio);
  pu["range"] = c.range;
  pu["note"] =
      "energy_ratio: training residual energy of the physical fit with the position read as degrees, relative to the fit as "
      "logged (null: read as degrees the motion does not identify the model); degrees where it is at most 0.25, or at most "
      "0.95 with a range (as logged) of more than two turns";
  return pu;
}

// Provenance::options of a model written by `pgnn fit`: a JSON object
//   {"command_line": "...", "preprocessing": {"--time": "t", "--cutoff": 100, ...}}
// keyed by the option that sets each value, so eval can reuse it. The cut-off stored is the one
// used (not 0 for "sample rate / 10"). Older model files hold the command line as plain text.
// "input_unit", where the training logs state one, is checked against the log eval reads.
inline std::string provenance_options(const std::string& command_line, const LoadedData& d, const std::string& input_unit) {
  const DataOptions& o = d.options;
  json::Value pre = json::Value::object();
  pre["--time"] = o.time_column;
  pre["--dt"] = o.dt;
  pre["--time-unit"] = o.time_unit;
  pre["--time-tolerance"] = o.time_tolerance;
  pre["--position"] = o.position_column;
  pre["--input"] = o.input_column;
  pre["--reference"] = o.reference_column;
  pre["--position-unit"] = o.position_unit;
  pre["--position-scale"] = o.position_factor;
  pre["--input-scale"] = o.input_scale;
  pre["--filter-order"] = o.filter_order;
  pre["--cutoff"] = d.cutoff_hz;
  pre["--edge-samples"] = static_cast<double>(o.edge_samples);
  pre["--decimate"] = o.decimate;
  pre["--pick-every"] = o.pick_every;
  pre["--preset"] = o.preset;
  pre["--features"] = o.features;
  pre["--split-at-gaps"] = o.split_at_gaps;
  json::Value j = json::Value::object();
  j["command_line"] = command_line;
  j["preprocessing"] = pre;
  if (!input_unit.empty()) j["input_unit"] = input_unit;
  return json::dump(j);
}

// The observation correction (preprocess/observation.hpp) of a faded feedforward: its physical part
// is w f_M(zeta) + (1 - w) f_M(zeta_physical) (PgnnFeedforward::evaluate_faded), so is the correction.
template <class Base>
VectorX<double> faded_observation_correction(const PgnnFeedforward<Base>& ff, const VectorX<double>& w,
                                             const ObservationMap<double>& map, const Motion<double>& rows) {
  const VectorX<double> c = observation_correction(ff.model, ff.zeta, map, rows);
  if (!map || ff.physical_zeta() == ff.zeta) return c;
  const VectorX<double> c0 = observation_correction(ff.model, ff.physical_zeta(), map, rows);
  return c0 + w.cwiseProduct(VectorX<double>(c - c0));
}

// Which data options came from the model file and which from the command line.
struct PreprocessingSource {
  bool stored = false;  // the model file has stored preprocessing
  std::vector<std::string> from_model, overridden;
  json::Value to_json() const {
    json::Value j = json::Value::object();
    j["stored_in_model"] = stored;
    json::Value a = json::Value::array(), b = json::Value::array();
    for (const auto& s : from_model) a.push_back(s);
    for (const auto& s : overridden) b.push_back(s);
    j["from_model"] = a;
    j["overridden"] = b;
    return j;
  }
};

// A stored option's value, which must be one of `choices` (a model file written by another version
// or edited by hand).
inline std::string stored_choice(const std::string& source, const char* option, const json::Value& v,
                                 const std::vector<std::string>& choices) {
  const std::string x = v.as_string();
  if (std::find(choices.begin(), choices.end(), x) != choices.end()) return x;
  std::string list;
  for (const auto& c : choices) list += (list.empty() ? "" : ", ") + c;
  throw Error(source + ": provenance.options: " + option + ": expected one of " + list + ", got '" + x + "'");
}

// Sets every data option not given on the command line from the model file's stored
// preprocessing. `options` is Provenance::options; `source` names the model file for errors.
inline PreprocessingSource apply_stored_preprocessing(const ArgParser& p, const std::string& options, const std::string& source,
                                                      DataOptions& d) {
  PreprocessingSource out;
  json::Value j;
  try {
    j = json::parse(options, source + ": provenance.options");
  } catch (const Error&) {
    return out;  // an older model file: the command line as plain text
  }
  if (!j.is_object() || !j.contains("preprocessing")) return out;
  if (j.contains("input_unit")) d.model_input_unit = j.at("input_unit").as_string();
  const json::Value& pre = j.at("preprocessing");
  out.stored = true;
  auto take = [&](const char* opt, auto apply) {
    if (!pre.contains(opt)) return;
    if (p.given(opt)) {
      out.overridden.push_back(opt);
      return;
    }
    // --time and --dt are one choice: giving either replaces the stored one.
    const std::string o = opt;
    if ((o == "--time" && p.given("--dt")) || (o == "--dt" && p.given("--time"))) return;
    apply(pre.at(opt));
    out.from_model.push_back(opt);
  };
  take("--time", [&](const json::Value& v) { d.time_column = v.as_string(); });
  take("--dt", [&](const json::Value& v) { d.dt = v.as_number(); });
  take("--time-unit", [&](const json::Value& v) { d.time_unit = stored_choice(source, "--time-unit", v, kTimeUnits); });
  take("--time-tolerance", [&](const json::Value& v) { d.time_tolerance = v.as_number(); });
  take("--position", [&](const json::Value& v) { d.position_column = v.as_string(); });
  take("--input", [&](const json::Value& v) { d.input_column = v.as_string(); });
  take("--reference", [&](const json::Value& v) { d.reference_column = v.as_string(); });
  take("--position-unit",
       [&](const json::Value& v) { d.position_unit = stored_choice(source, "--position-unit", v, kPositionUnits); });
  take("--position-scale", [&](const json::Value& v) { d.position_factor = v.as_number(); });
  take("--input-scale", [&](const json::Value& v) { d.input_scale = v.as_number(); });
  take("--filter-order", [&](const json::Value& v) { d.filter_order = v.as_int(0, 8); });
  take("--cutoff", [&](const json::Value& v) { d.cutoff_hz = v.as_number(); });
  take("--edge-samples", [&](const json::Value& v) { d.edge_samples = static_cast<long>(v.as_number()); });
  take("--decimate", [&](const json::Value& v) { d.decimate = v.as_int(1, 100000); });
  take("--pick-every", [&](const json::Value& v) { d.pick_every = v.as_int(1, 100000); });
  take("--preset", [&](const json::Value& v) { d.preset = v.as_string(); });
  take("--features", [&](const json::Value& v) { d.features = v.as_string(); });
  take("--split-at-gaps", [&](const json::Value& v) { d.split_at_gaps = v.as_bool(); });
  return out;
}

}  // namespace pgnn::cli
