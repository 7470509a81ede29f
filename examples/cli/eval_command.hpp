#pragma once
// `pgnn eval`: applies a saved model to a log (norms against its input) or to a reference
// trajectory (no input column), writing the feedforward as CSV (t, f, f_M, f_C; when fading also w) and a JSON report.
// The data options default to the preprocessing stored in the model file at fit time (options
// given on the command line override, and the report says which). By default the network is faded
// outside the training envelope (network_share, as the real-time path's fade_outside_envelope);
// --no-fade keeps it in everywhere.
#include <pgnn/feedforward/pgnn_feedforward.hpp>
#include <pgnn/io/model_file.hpp>
#include <pgnn/version.hpp>

#include <string>
#include <vector>

#include "args.hpp"
#include "common.hpp"
#include "data.hpp"
#include "models.hpp"
#include "plots.hpp"

namespace pgnn::cli {

struct EvalOptions {
  DataOptions data;
  std::string model_file, out, report, plot_dir;
  bool quiet = false;
  // On by default: outside the training envelope the network extrapolates, and on held-out records
  // with another position range that made the PGNN worse than its physical model (docs/training.md).
  bool fade = true;
  double fade_time = FadeOptions<double>{}.fade_time;              // [s]
  double envelope_margin = FadeOptions<double>{}.envelope_margin;  // fraction of each range's width
  PreprocessingSource preprocessing;
};

// The network's share per sample (envelope.hpp's network_share); without fading 1 everywhere.
template <class S>
VectorX<double> network_share(const Envelope<S>& env, const Motion<double>& m, double Ts, const EvalOptions& o) {
  if (!o.fade) return VectorX<double>::Ones(m.size());
  FadeOptions<S> f;
  f.fade_time = S(o.fade_time);
  f.envelope_margin = S(o.envelope_margin);
  return pgnn::network_share(env, m, Ts, f);
}

inline void add_eval_options(ArgParser& p, EvalOptions& o) {
  o.data.input_required = false;
  add_data_options(p, o.data);
  p.section("Model and output");
  p.add_string("--model", "FILE", &o.model_file, "the model file written by pgnn fit (required)");
  p.add_string("--out", "FILE", &o.out,
               "the feedforward as CSV with columns t, f, f_M, f_C (and w, the network's share, unless --no-fade) (required)");
  p.add_string("--report", "FILE", &o.report, "the JSON report (default: the --out name with .report.json)");
  p.add_string("--plot", "DIR", &o.plot_dir, "write figures to DIR: feedforward (and residual when the log has an input)");
  p.add_flag("--quiet", &o.quiet, "no summary on stderr");
  p.section("Outside the training envelope");
  p.add_flag("--fade", &o.fade,
             "fade the network out outside the training envelope, as the real-time evaluator's "
             "fade_outside_envelope: f = f_M + w f_C (the default)");
  p.add("--no-fade", "", "keep the network in everywhere, also where it extrapolates (w = 1)",
        [&o](const std::string&) { o.fade = false; });
  p.add_double("--fade-time", "SECONDS", &o.fade_time, "when fading: the network share ramps 1 -> 0 over this time", 0.0, 1e9);
  p.add_double("--envelope-margin", "F", &o.envelope_margin,
               "the envelope is widened by this fraction of each range's width (samples outside are counted)", 0.0, 1e6);
  p.note(
      "The input column (--input, default u) is optional: without it the model is applied to a trajectory and the\n"
      "report has no norms (\"residual\": null). The data options default to those stored in the model file by pgnn fit\n"
      "(columns, units, input scale, filter, cut-off, edges, decimation, features); any given here overrides, and the\n"
      "report lists both (\"preprocessing_source\"). The log's sample time must equal the model's (the controller\n"
      "rate). Use --features reference with\n"
      "--reference NAME to apply the model to a reference trajectory. Exit codes: 0 ok, 1 data or file error,\n"
      "2 bad command line.");
}

// Provenance::options of a model file ("" when absent).
inline std::string stored_options(const std::string& path) {
  const json::Value j = json::parse_file(path);
  const json::Value* pv = j.is_object() ? j.find("provenance") : nullptr;
  const json::Value* op = pv != nullptr && pv->is_object() ? pv->find("options") : nullptr;
  return op != nullptr && op->is_string() ? op->as_string() : std::string();
}

// A log at another rate than the model's is refused (the model file is for a controller at the
// model's rate): with --dt before its data are prepared with the model's stored preprocessing (whose
// cut-off may not exist at the other rate), else once its sample time is known. The feedforward
// itself does not depend on the rate, so --sample-time-tolerance evaluates such a log anyway.
inline void check_log_sample_time(const std::string& model_file, double Ts, double rel_tol, const std::string& what) {
  if (!(Ts > 0)) return;
  const json::Value j = json::parse_file(model_file);
  const json::Value* ts = j.is_object() ? j.find("sample_time") : nullptr;
  if (ts == nullptr || !ts->is_number()) return;  // load_model reports the malformed file
  const double model_ts = ts->as_number();
  if (!(std::abs(model_ts - Ts) <= rel_tol * Ts))
    throw Error(model_file + ": the model was trained at Ts = " + json::detail::format_number(model_ts) + " s, but " + what +
                " " + json::detail::format_number(Ts) + " s (relative tolerance " + json::detail::format_number(rel_tol) +
                "; --sample-time-tolerance 1 evaluates a log at another rate)");
}

// d: the log's records joined (with --split-at-gaps the pieces of f, each prepared on its own).
template <class Base>
int eval_with(const EvalOptions& o, const LoadedData& d, const LoadedFile& f) {
  const PgnnFeedforward<Base> ff = load_model<Base>(o.model_file, d.sample_time, o.data.sample_time_tolerance);
  Index outside = 0;
  for (Index k = 0; k < d.size(); ++k)
    if (!ff.envelope.contains(d.motion.q(k), d.motion.qd(k), d.motion.qdd(k), o.envelope_margin)) ++outside;
  const VectorX<double> w = network_share(ff.envelope, d.motion, d.kept_sample_time, o);
  const auto out = ff.evaluate_faded(d.motion, w);
  // Under decimation the input was filtered, so the norms compare it with the filtered prediction:
  // f plus what the model on the decimated rows misses of the filter (preprocess/observation.hpp),
  // as pgnn fit does. The CSV holds the feedforward itself.
  const VectorX<double> correction = faded_observation_correction(ff, w, d.observation, d.motion);
  const VectorX<double> observed = out.f + correction;

  // With --fade, a column w: the network's share in f.
  std::string csv = o.fade ? "t,f,f_M,f_C,w\n" : "t,f,f_M,f_C\n";
  for (Index k = 0; k < d.size(); ++k) {
    csv += json::detail::format_number(d.time(k)) + "," + json::detail::format_number(out.f(k)) + "," +
           json::detail::format_number(out.f_M(k)) + "," + json::detail::format_number(out.f_C(k)) +
           (o.fade ? "," + json::detail::format_number(w(k)) : std::string()) + "\n";
  }
  json::Value r = json::Value::object();
  r["format"] = "pgnn-eval-report";
  r["report_version"] = 2;
  r["command"] = "eval";
  r["status"] = "ok";
  r["pgnn_version"] = kVersion;
  r["samples"] = static_cast<double>(d.size());
  r["method"] = ff.method;
  r["model"] = Base::kKind;
  r["model_file"] = o.model_file;
  json::Value params = json::Value::object();
  for (const auto& kv : ff.parameters()) params[kv.first] = kv.second;
  r["parameters"] = params;
  r["norms_on"] = "all";
  r["residual"] = d.has_input() ? residual_json(d.input, observed) : json::Value();
  r["rms_fc"] = rms(out.f_C);
  r["rms_f"] = rms(out.f);
  if (d.observation && d.has_input()) {
    json::Value pd = json::Value::object();
    pd["note"] =
        "norms against f plus the part of the anti-alias filter that the model on the decimated rows misses (the CSV holds f)";
    pd["correction_rms"] = rms(correction);
    r["parallel_decimation"] = pd;
  }
  r["samples_outside_training_envelope"] = static_cast<double>(outside);
  json::Value fade = json::Value::object();
  fade["enabled"] = o.fade;
  fade["fade_time"] = o.fade_time;
  fade["envelope_margin"] = o.envelope_margin;
  fade["mean_network_share"] = w.size() > 0 ? w.mean() : 1.0;
  fade["min_network_share"] = w.size() > 0 ? w.minCoeff() : 1.0;
  r["fade"] = fade;
  r["preprocessing_source"] = o.preprocessing.to_json();
  r["split"] = json::Value();
  r["data"] = d.describe();
  if (o.data.split_at_gaps) {
    json::Value recs = json::Value::array();
    Index first = 0;
    for (const LoadedData& x : f.records) {
      json::Value e = json::Value::object();
      e["first_sample"] = static_cast<double>(first);
      e["data"] = x.describe();
      recs.push_back(e);
      first += x.size();
    }
    r["records"] = recs;
    r["split_at_gaps"] = splits_json(f.split);
  }
  write_file_atomic(o.out, csv);
  json::Value files = json::Value::array();
  if (!o.plot_dir.empty()) {
    Figure fig;
    fig.name = "feedforward";
    fig.title = "pgnn eval (" + ff.method + "): feedforward f = f_M + f_C";
    fig.xlabel = "time [s]";
    fig.ylabel = "input";
    if (d.has_input()) {
      fig.columns = {"t", "u", "f", "f_M", "f_C", "residual"};
      fig.data = {d.time, d.input, out.f, out.f_M, out.f_C, d.input - observed};
      fig.series = {{"u", "u (logged)"}, {"f", "f"}, {"f_M", "f_M"}, {"f_C", "f_C"}};
    } else {
      fig.columns = {"t", "f", "f_M", "f_C"};
      fig.data = {d.time, out.f, out.f_M, out.f_C};
      fig.series = {{"f", "f"}, {"f_M", "f_M"}, {"f_C", "f_C"}};
    }
    for (const std::string& f : write_figure(o.plot_dir, fig)) files.push_back(f);
    if (d.has_input()) {
      Figure res;
      res.name = "residual";
      res.title = "residual u - f over time";
      res.xlabel = "time [s]";
      res.ylabel = "residual";
      res.columns = {"t", "residual"};
      res.data = {d.time, d.input - observed};
      res.series = {{"residual", "u - f"}};
      for (const std::string& f : write_figure(o.plot_dir, res)) files.push_back(f);
    }
  }
  r["plots"] = files;
  json::write_file(o.report, r);
  // A model that explains almost nothing of this log's input: the wrong column, another unit or
  // another axis than it was fitted on. Said even with --quiet.
  if (d.has_input() && r.at("residual").at("explained_variance").as_number() < kExplainsLittle)
    std::fprintf(
        stderr, "pgnn eval: warning: %s\n",
        explains_little_message(d.options.file, "model as written", r.at("residual").at("explained_variance").as_number(), "log")
            .c_str());
  if (!o.quiet) {
    std::string s = "pgnn eval: " + ff.method + " model " + o.model_file + " on " + std::to_string(d.size()) + " samples of " +
                    d.options.file;
    if (d.has_input())
      s += "\n  relative error " + format_number(100 * r.at("residual").at("relative").as_number()) + " %, rms " +
           format_number(r.at("residual").at("rms").as_number());
    s += ", rms f_C " + format_number(r.at("rms_fc").as_number());
    if (outside > 0)
      s += "\n  note: " + std::to_string(outside) + " samples lie outside the training envelope" +
           (o.fade ? " (network faded there; mean share " + format_number(w.mean()) + ")"
                   : " (the network extrapolates there, faded by default; the real-time path fades with fade_outside_envelope)");
    const PreprocessingSource& ps = o.preprocessing;
    if (!ps.stored) {
      s += "\n  note: the model file stores no preprocessing (written by an older pgnn): the data options given here "
           "and their defaults apply";
    } else {
      s += "\n  preprocessing from the model file";
      std::string ov;
      for (const auto& x : ps.overridden) ov += (ov.empty() ? "" : ", ") + x;
      if (!ov.empty()) s += "; overridden on the command line: " + ov;
    }
    s += "\n  wrote " + o.out + " and " + o.report;
    std::fprintf(stderr, "%s\n", s.c_str());
  }
  return kExitOk;
}

// argv[1] == "eval".
inline int run_eval(int argc, char** argv) {
  EvalOptions o;
  ArgParser p("pgnn eval",
              "Applies a saved model to a CSV log or a reference trajectory; writes f, f_M, f_C as CSV "
              "and a JSON report with the norms against the logged input when there is one.");
  add_eval_options(p, o);
  if (!p.parse(argc, argv, 2)) return kExitOk;
  if (o.model_file.empty()) p.bad("--model", "missing: the model file is required (--model FILE)");
  if (o.out.empty()) p.bad("--out", "missing: the output CSV is required (--out FILE)");
  const std::string kind = peek_model_kind(o.model_file);
  if (canonical_model_name(kind).empty())
    throw Error(o.model_file + ": field 'physical_model.kind': expected one of the kinds of " + model_names() + ", got \"" +
                kind + "\"");
  o.preprocessing = apply_stored_preprocessing(p, stored_options(o.model_file), o.model_file, o.data);
  finish_data_options(p, o.data);
  if (o.report.empty()) {
    std::filesystem::path rp(o.out);
    rp.replace_extension("");
    o.report = rp.string() + ".report.json";
  }
  if (o.report == o.out) p.bad("--report", "must differ from --out");
  if (o.out == o.model_file || o.report == o.model_file) p.bad("--out", "must not overwrite the model file");
  prepare_output(p, "--out", o.out);
  prepare_output(p, "--report", o.report);
  const bool stored_cutoff = std::find(o.preprocessing.from_model.begin(), o.preprocessing.from_model.end(), "--cutoff") !=
                             o.preprocessing.from_model.end();
  const LoadedFile lf = load_file(o.data, [&](double Ts) {
    check_log_sample_time(o.model_file, Ts, o.data.sample_time_tolerance,
                          o.data.dt > 0 ? "the log has --dt" : "the log's sample time is");
    if (stored_cutoff && o.data.filter_order > 0 && !(o.data.cutoff_hz < 0.5 / Ts))
      throw Error(o.data.file + ": the model's cut-off " + json::detail::format_number(o.data.cutoff_hz) + " Hz (from " +
                  o.model_file + ") is not below the Nyquist frequency " + json::detail::format_number(0.5 / Ts) +
                  " Hz of this log: give --cutoff HZ below it");
  });
  print_file_warnings(o.quiet, "eval", lf);
  const LoadedData d = join_file(lf, o.data.sample_time_tolerance);
  return with_model(kind, [&](auto entry) { return eval_with<typename decltype(entry)::Base>(o, d, lf); });
}

}  // namespace pgnn::cli
