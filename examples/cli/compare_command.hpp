#pragma once
// `pgnn compare`: combines fit reports into one summary JSON (relative error of each run on the
// samples its norms are on, its parameters, and their change against a baseline run).
//   pgnn compare --runs physical=a.report.json,pgnn-op=b.report.json --baseline physical --out summary.json
#include <pgnn/io/json.hpp>
#include <pgnn/version.hpp>

#include <cmath>
#include <string>
#include <vector>

#include "args.hpp"
#include "common.hpp"

namespace pgnn::cli {

inline int run_compare(int argc, char** argv) {
  std::string runs, baseline, out;
  bool quiet = false;
  ArgParser p("pgnn compare",
              "Combines reports of pgnn fit into one summary JSON: per run the relative error on its "
              "evaluation samples, the parameters and their relative change against a baseline run.");
  p.section("Options");
  p.add_string("--runs", "NAME=REPORT,...", &runs, "the runs to combine, each a name and a report of pgnn fit (required)");
  p.add_string("--baseline", "NAME", &baseline, "the run whose parameters the others are compared with (default: the first)");
  p.add_string("--out", "FILE", &out, "the summary JSON to write (required)");
  p.add_flag("--quiet", &quiet, "no table on stderr");
  if (!p.parse(argc, argv, 2)) return kExitOk;
  if (runs.empty()) p.bad("--runs", "missing: give NAME=REPORT,...");
  if (out.empty()) p.bad("--out", "missing: the summary file is required (--out FILE)");
  std::vector<std::pair<std::string, json::Value>> reports;
  for (const std::string& item : split_list(runs)) {
    const std::size_t eq = item.find('=');
    if (eq == std::string::npos || eq == 0 || eq + 1 == item.size())
      p.bad("--runs", "expected NAME=REPORT items separated by commas, got " + quote_arg(item));
    for (const auto& r : reports)
      if (r.first == item.substr(0, eq)) p.bad("--runs", "run name " + quote_arg(r.first) + " given twice");
    reports.emplace_back(item.substr(0, eq), json::parse_file(item.substr(eq + 1)));
  }
  if (baseline.empty()) baseline = reports.front().first;
  const json::Value* base = nullptr;
  for (const auto& r : reports)
    if (r.first == baseline) base = &r.second;
  if (base == nullptr) p.bad("--baseline", "no run named " + quote_arg(baseline) + " in --runs");
  prepare_output(p, "--out", out);

  json::Value s = json::Value::object();
  s["format"] = "pgnn-comparison";
  s["pgnn_version"] = kVersion;
  s["baseline"] = baseline;
  json::Value rs = json::Value::object();
  std::string table = "run                 relative error   on";
  for (const auto& [name, r] : reports) {
    json::Value e = json::Value::object();
    e["method"] = r.at("method").as_string();
    e["status"] = r.at("status").as_string();
    e["norms_on"] = r.at("norms_on").as_string();
    const auto& sp = r.at("split");
    e["samples_evaluated"] = r.at("norms_on").as_string() == "test" ? sp.at("test").as_number() : sp.at("train").as_number();
    if (const json::Value* tr = sp.find("test_time_range")) e["test_time_range"] = *tr;
    e["relative_error"] = r.at("residual").at("relative").as_number();
    e["residual"] = r.at("residual");
    e["rms_fc"] = r.at("rms_fc").as_number();
    if (const json::Value* pf = r.find("physical_fit"))
      e["physical_model_relative_error_same_samples"] = pf->at("residual").at("relative").as_number();
    e["parameters"] = r.at("parameters");
    json::Value ch = json::Value::object();
    for (const auto& [pname, v] : r.at("parameters").as_object()) {
      const json::Value* b = base->at("parameters").find(pname);
      if (b == nullptr || !b->is_number() || !v.is_number() || b->as_number() == 0.0) {
        ch[pname] = json::Value();
        continue;
      }
      ch[pname] = (v.as_number() - b->as_number()) / std::abs(b->as_number());
    }
    e["parameter_change_vs_baseline"] = ch;
    if (const json::Value* own = r.find("parameter_change")) e["parameter_change_vs_own_physical_fit"] = *own;
    e["report"] = r.source();
    rs[name] = e;
    char line[160];
    std::snprintf(line, sizeof line, "\n%-18s  %8.3f %%        %s", name.c_str(), 100 * e.at("relative_error").as_number(),
                  e.at("norms_on").as_string().c_str());
    table += line;
  }
  s["runs"] = rs;
  json::write_file(out, s);
  if (!quiet) std::fprintf(stderr, "%s\n  wrote %s\n", table.c_str(), out.c_str());
  return kExitOk;
}

}  // namespace pgnn::cli
