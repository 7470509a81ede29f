#pragma once
// `pgnn eval`: applies a saved model to a log (norms against its input) or to a reference
// trajectory (no input column), writing the feedforward as CSV (t, f, f_M, f_C) and a JSON report.
#include <pgnn/feedforward/pgnn_feedforward.hpp>
#include <pgnn/io/model_file.hpp>
#include <pgnn/version.hpp>

#include <string>
#include <vector>

#include "args.hpp"
#include "common.hpp"
#include "data.hpp"
#include "plots.hpp"

namespace pgnn::cli {

struct EvalOptions {
  DataOptions data;
  std::string model_file, out, report, plot_dir;
  bool quiet = false;
};

inline void add_eval_options(ArgParser& p, EvalOptions& o) {
  o.data.input_required = false;
  add_data_options(p, o.data);
  p.section("Model and output");
  p.add_string("--model", "FILE", &o.model_file, "the model file written by pgnn fit (required)");
  p.add_string("--out", "FILE", &o.out, "the feedforward as CSV with columns t, f, f_M, f_C (required)");
  p.add_string("--report", "FILE", &o.report, "the JSON report (default: the --out name with .report.json)");
  p.add_string("--plot", "DIR", &o.plot_dir, "write figures to DIR: feedforward (and residual when the log has an input)");
  p.add_flag("--quiet", &o.quiet, "no summary on stderr");
  p.note("The input column (--input, default u) is optional: without it the model is applied to a trajectory and the\n"
         "report has no norms (\"residual\": null). The data options must match those the model was fitted with (see its\n"
         "provenance); the log's sample time must equal the model's (the controller rate). Use --features reference with\n"
         "--reference NAME to apply the model to a reference trajectory. Exit codes: 0 ok, 1 data or file error,\n"
         "2 bad command line.");
}

template <class Base>
int eval_with(const EvalOptions& o, const LoadedData& d) {
  const PgnnFeedforward<Base> ff = load_model<Base>(o.model_file, d.sample_time);
  const auto out = ff.evaluate(d.motion);
  Index outside = 0;
  for (Index k = 0; k < d.size(); ++k)
    if (!ff.envelope.contains(d.motion.q(k), d.motion.qd(k), d.motion.qdd(k))) ++outside;

  std::string csv = "t,f,f_M,f_C\n";
  for (Index k = 0; k < d.size(); ++k) {
    csv += json::detail::format_number(d.time(k)) + "," + json::detail::format_number(out.f(k)) + "," +
           json::detail::format_number(out.f_M(k)) + "," + json::detail::format_number(out.f_C(k)) + "\n";
  }
  json::Value r = json::Value::object();
  r["format"] = "pgnn-eval-report";
  r["report_version"] = 1;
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
  r["residual"] = d.has_input() ? residual_json(d.input, out.f) : json::Value();
  r["rms_fc"] = rms(out.f_C);
  r["rms_f"] = rms(out.f);
  r["samples_outside_training_envelope"] = static_cast<double>(outside);
  r["split"] = json::Value();
  r["data"] = d.describe();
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
      fig.data = {d.time, d.input, out.f, out.f_M, out.f_C, d.input - out.f};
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
      res.data = {d.time, d.input - out.f};
      res.series = {{"residual", "u - f"}};
      for (const std::string& f : write_figure(o.plot_dir, res)) files.push_back(f);
    }
  }
  r["plots"] = files;
  json::write_file(o.report, r);
  if (!o.quiet) {
    std::string s = "pgnn eval: " + ff.method + " model " + o.model_file + " on " + std::to_string(d.size()) +
                    " samples of " + d.options.file;
    if (d.has_input())
      s += "\n  relative error " + format_number(100 * r.at("residual").at("relative").as_number()) + " %, rms " +
           format_number(r.at("residual").at("rms").as_number());
    s += ", rms f_C " + format_number(r.at("rms_fc").as_number());
    if (outside > 0) s += "\n  note: " + std::to_string(outside) + " samples lie outside the training envelope";
    s += "\n  wrote " + o.out + " and " + o.report;
    std::fprintf(stderr, "%s\n", s.c_str());
  }
  return kExitOk;
}

// argv[1] == "eval".
inline int run_eval(int argc, char** argv) {
  EvalOptions o;
  ArgParser p("pgnn eval", "Applies a saved model to a CSV log or a reference trajectory; writes f, f_M, f_C as CSV "
                           "and a JSON report with the norms against the logged input when there is one.");
  add_eval_options(p, o);
  if (!p.parse(argc, argv, 2)) return kExitOk;
  finish_data_options(p, o.data);
  if (o.model_file.empty()) p.bad("--model", "missing: the model file is required (--model FILE)");
  if (o.out.empty()) p.bad("--out", "missing: the output CSV is required (--out FILE)");
  if (o.report.empty()) {
    std::filesystem::path rp(o.out);
    rp.replace_extension("");
    o.report = rp.string() + ".report.json";
  }
  if (o.report == o.out) p.bad("--report", "must differ from --out");
  if (o.out == o.model_file || o.report == o.model_file) p.bad("--out", "must not overwrite the model file");
  prepare_output(p, "--out", o.out);
  prepare_output(p, "--report", o.report);
  const std::string kind = peek_model_kind(o.model_file);
  const LoadedData d = load_data(o.data);
  if (kind == RollAxisModel<double>::kKind) return eval_with<RollAxisModel<double>>(o, d);
  if (kind == LinearAxisModel<double>::kKind) return eval_with<LinearAxisModel<double>>(o, d);
  throw Error(o.model_file + ": field 'physical_model.kind': expected \"linear_axis\" or \"roll_axis\", got \"" + kind + "\"");
}

}  // namespace pgnn::cli
