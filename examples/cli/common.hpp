#pragma once
// Pieces shared by the `pgnn` subcommands: exit codes, report helpers, the physical-model choice.
#include <pgnn/io/atomic_file.hpp>
#include <pgnn/io/json.hpp>
#include <pgnn/metrics.hpp>
#include <pgnn/models/linear_axis_model.hpp>
#include <pgnn/models/roll_axis_model.hpp>

#include <cmath>
#include <filesystem>
#include <string>
#include <vector>

#include "args.hpp"

namespace pgnn::cli {

// Exit codes of the `pgnn` tool.
inline constexpr int kExitOk = 0;
inline constexpr int kExitError = 1;         // bad data, unreadable files, unidentifiable model
inline constexpr int kExitUsage = 2;         // bad command line
inline constexpr int kExitDiverged = 3;      // training diverged (best parameters saved)
inline constexpr int kExitInterrupted = 130; // SIGINT (best model so far saved)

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
  return r;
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

}  // namespace pgnn::cli
