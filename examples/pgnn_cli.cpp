// The `pgnn` command-line tool: train feedforward controllers from logged data.
//   pgnn fit   --data log.csv ... --out model.json     fit a physical model / PGNN / PGNN-OP
//   pgnn eval  --model model.json --data log.csv --out ff.csv
//   pgnn compare --runs a=a.report.json,b=b.report.json --out summary.json
//   pgnn --version | --help | <command> --help
// Subcommands live in examples/cli/*_command.hpp; each exposes `int run_<name>(argc, argv)` and
// throws cli::UsageError for command-line mistakes and pgnn::Error for data and file problems.
#include <pgnn/error.hpp>
#include <pgnn/version.hpp>

#include <cstdio>
#include <cstring>
#include <exception>
#include <new>
#include <string>

#include "cli/args.hpp"
#include "cli/common.hpp"
#include "cli/compare_command.hpp"
#include "cli/eval_command.hpp"
#include "cli/fit_command.hpp"

// Dispatch point for `pgnn discover` (examples/cli/discover_command.hpp, written separately):
// the subcommand is registered only when that file exists. It must define
//   namespace pgnn::cli { int run_discover(int argc, char** argv); const char* discover_summary(); }
#if defined(__has_include)
#if __has_include("cli/discover_command.hpp")
#include "cli/discover_command.hpp"
#define PGNN_CLI_HAS_DISCOVER 1
#endif
#endif

namespace {

struct Command {
  const char* name;
  int (*run)(int, char**);
  const char* summary;
};

const Command kCommands[] = {
    {"fit", pgnn::cli::run_fit, "fit a feedforward (physical model, default PGNN or PGNN-OP) to a CSV log"},
    {"eval", pgnn::cli::run_eval, "apply a saved model to a CSV log or a reference trajectory"},
    {"compare", pgnn::cli::run_compare, "combine fit reports into one summary JSON"},
#ifdef PGNN_CLI_HAS_DISCOVER
    {"discover", pgnn::cli::run_discover, pgnn::cli::discover_summary()},
#endif
};

void print_help(std::FILE* f) {
  std::fprintf(f,
               "usage: pgnn <command> [options]\n\n"
               "Physics-guided neural-network feedforward control (Kon et al., IFAC 2023), pgnn %s.\n\n"
               "Commands:\n",
               pgnn::kVersion);
  for (const Command& c : kCommands) std::fprintf(f, "  %-10s %s\n", c.name, c.summary);
  std::fprintf(f,
               "\n  pgnn <command> --help   all options of a command\n"
               "  pgnn --version          the version\n");
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "pgnn: missing command\n");
    print_help(stderr);
    return pgnn::cli::kExitUsage;
  }
  const std::string cmd = argv[1];
  if (cmd == "--version" || cmd == "version") {
    std::printf("pgnn %s\n", pgnn::kVersion);
    return pgnn::cli::kExitOk;
  }
  if (cmd == "--help" || cmd == "-h" || cmd == "help") {
    print_help(stdout);
    return pgnn::cli::kExitOk;
  }
  for (const Command& c : kCommands) {
    if (cmd != c.name) continue;
    try {
      return c.run(argc, argv);
    } catch (const pgnn::cli::UsageError& e) {
      std::fprintf(stderr, "%s\nusage: pgnn %s [options]  (pgnn %s --help for all options)\n", e.what(), c.name, c.name);
      return pgnn::cli::kExitUsage;
    } catch (const pgnn::Error& e) {
      std::fprintf(stderr, "pgnn %s: error: %s\n", c.name, e.what());
      return pgnn::cli::kExitError;
    } catch (const std::bad_alloc&) {
      std::fprintf(stderr, "pgnn %s: error: out of memory (is the log too large?)\n", c.name);
      return pgnn::cli::kExitError;
    } catch (const std::exception& e) {
      std::fprintf(stderr, "pgnn %s: error: %s\n", c.name, e.what());
      return pgnn::cli::kExitError;
    }
  }
  std::fprintf(stderr, "pgnn: unknown command %s\n", pgnn::cli::quote_arg(cmd).c_str());
  print_help(stderr);
  return pgnn::cli::kExitUsage;
}
