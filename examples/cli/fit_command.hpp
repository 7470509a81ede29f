#pragma once
// `pgnn fit`: reads one or more CSV logs, fits the physical model on the training samples,
// optionally trains a PGNN (default PGNN, lambda = 0, or PGNN-OP) from it, and writes the model
// file, a JSON report and, with --plot, figures. The steps, in order: load_records, make_fit_split,
// fit_physical_model, train_network, fit_report, write_fit_outputs. See fit_notes and
// docs/cli_records.md.
//
// Several records: every --data / --validation-data / --test-data file is loaded on its own
// (filter, derivatives, edges and decimation per file, so nothing straddles a seam) and the logs
// are joined with concatenate(): Motion::starts marks the seams, where the relay of the network
// input restarts. Whole records given with --validation-data / --test-data are the validation /
// test set; the --split method then splits each --data record on its own into the remaining parts.
#include <pgnn/feedforward/pgnn_feedforward.hpp>
#include <pgnn/fit/input_sign.hpp>
#include <pgnn/fit/position_unit.hpp>
#include <pgnn/fit/starting_fit.hpp>
#include <pgnn/io/model_file.hpp>
#include <pgnn/preprocess/time_grid.hpp>
#include <pgnn/train/split.hpp>
#include <pgnn/train/trainer.hpp>
#include <pgnn/version.hpp>

#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "args.hpp"
#include "common.hpp"
#include "cutoff.hpp"
#include "data.hpp"
#include "models.hpp"
#include "plots.hpp"
#include "progress.hpp"

namespace pgnn::cli {

struct FitOptions {
  DataOptions data;  // the data options shared by every file
  std::vector<std::string> data_files, validation_files, test_files;
  std::string method = "pgnn-op";
  std::string model = "linear-axis";
  ModelOptions model_options;
  std::string initial;  // NAME=VALUE,...
  bool fix_mass = false;
  double lambda = 0.1;
  std::string subspace = "regressor";
  std::string hidden = "30,30";
  std::vector<int> hidden_widths{30, 30};
  double learning_rate = 1e-3;
  long batch_size = 256;
  int patience = 5;
  long eval_interval = 0;  // 0: automatic (the trainer's rule)
  long warm_up = 0;        // --warm-up; 0: automatic
  double weight_decay = 0.0;
  std::string keep_physical = "on";
  long max_iterations = 100000;
  long long seed = 1;
  double train = 0.8, validation = 0.1, test = 0.1;
  std::string split = "interleaved";
  int segments = 10;
  long guard = -1;
  std::string out, report, plot_dir;
  bool quiet = false;
  double progress_every = 2.0;
  std::string command_line;
  CutoffOutcome cutoff;  // the model's choice of the cut-off, and warnings (choose_cutoff_for_model)
};

inline std::string fit_notes() {
  return "The physical model is fitted first (least squares on the training samples from the start given by the\n"
         "model's linear sub-problem, with standard errors and an identifiability check); PGNN training starts from\n"
         "it. The norms in the report are on the test samples (on the training samples when there are none), and\n"
         "per --test-data record next to the physical model's.\n"
         "Several records: --data, --validation-data and --test-data may be repeated (or take comma lists). Each\n"
         "file is preprocessed on its own and the records are joined at seams where nothing is differenced or\n"
         "filtered across. --validation-data makes the validation set whole records (early stopping then measures\n"
         "the error on new trajectories) and sets --validation to 0; --test-data does the same for the test set.\n"
         "The --split method splits every --data record on its own into the remaining fractions.\n"
         "Models:\n" +
         model_help() +
         "  (roll-axis: m is structurally free: --fix-mass holds it)\n"
         "Exit codes: 0 ok, 1 data or file error (also: data that cannot identify the model), 2 bad command line,\n"
         "3 training diverged (best parameters saved, report status \"diverged\"), 130 interrupted by SIGINT (best\n"
         "model so far saved, report status \"interrupted\"). Every output file is written atomically.\n"
         "Example (the bundled EMPS log):\n"
         "  pgnn fit --data examples/data/emps/emps_train.csv --time t --position q_meas --input u --position-unit m \\\n"
         "    --input-scale 35.15065188248547 --cutoff 100 --decimate 10 --model linear-axis --method pgnn-op \\\n"
         "    --split block --out emps.json --plot plots";
}

inline void add_fit_options(ArgParser& p, FitOptions& o) {
  add_data_options(p, o.data);
  p.add_list("--data", "FILE", &o.data_files,
             "a training CSV log (required; repeat it, or give a comma list, for several records)");
  p.add_list("--validation-data", "FILE", &o.validation_files,
             "a whole record for validation (early stopping); repeatable; sets --validation to 0");
  p.add_list("--test-data", "FILE", &o.test_files,
             "a whole record held out for the test (norms per record); repeatable; sets --test to 0");
  p.section("Model");
  p.add_choice("--method", &o.method, {"physical", "pgnn-ls", "pgnn-op"},
               "physical model only, default PGNN (lambda = 0), or PGNN-OP");
  add_model_option(p, &o.model, "the physical model");
  p.add_double("--phi", "DEG", &o.model_options.phi_deg, "roll-axis: tilt of the roll axis in degrees", -90.0, 90.0);
  p.add_double("--v-eps", "V", &o.model_options.v_eps,
               "linear-axis: velocity scale of the smoothed Coulomb sign tanh(qd/V); 0 = exact sign (as IDIM-LS)", 0.0, 1e12);
  p.add_string("--initial", "NAME=V,...", &o.initial,
               "initial physical parameters, e.g. m=1 (roll-axis: the scale of the structurally free mass; the other "
               "parameters start from the linear sub-problem; the linear-axis fit is linear and needs no start)");
  p.add_flag("--fix-mass", &o.fix_mass, "roll-axis: hold m at its initial value (the structurally free direction)");
  p.section("Network and training (pgnn-ls, pgnn-op)");
  p.add_double("--lambda", "L", &o.lambda, "OP weight, pgnn-op only", 0.0, 1e12, true);
  p.add_choice("--op-subspace", &o.subspace, {"regressor", "tangent"}, "pgnn-op: the subspace f_C is kept orthogonal to");
  p.add_string("--hidden", "W1,W2,...", &o.hidden, "hidden layer widths of the tanh network");
  p.add_double("--learning-rate", "LR", &o.learning_rate, "Adam learning rate", 0.0, 1e300, true);
  p.add_int("--batch-size", "N", &o.batch_size, "minibatch size", 1, 100000000);
  p.add_int("--patience", "N", &o.patience, "early stopping: evaluations without improvement of the validation loss", 1,
            1000000000);
  p.add_int("--eval-interval", "N", &o.eval_interval,
            "iterations between evaluations; 0 = automatic: one epoch, at least 100 iterations", 0, 1000000000000LL);
  p.add_int("--warm-up", "N", &o.warm_up,
            "iterations before early stopping may stop; 0 = automatic: 10 evaluations, at least 2000", 0, 1000000000000LL);
  p.add_double("--weight-decay", "W", &o.weight_decay, "decoupled weight decay on the network weights", 0.0, 1e6);
  p.add_choice("--keep-physical", &o.keep_physical, {"on", "off"},
               "on: when the trained network does not beat the physical model on the validation samples by 5 %, "
               "write the physical model (and say so); off: write the network anyway");
  p.add_int("--max-iterations", "N", &o.max_iterations, "maximum number of Adam iterations", 1, 1000000000000LL);
  p.add_int("--seed", "N", &o.seed, "seed of the initialisation, the minibatches and the random split", 0, 9007199254740991LL);
  p.section("Split of the samples of every --data record (in record order)");
  p.add_double("--train", "F", &o.train, "fraction for training (default: 1 - validation - test)", 0.0, 1.0, true, false);
  p.add_double("--validation", "F", &o.validation, "fraction for validation (early stopping)", 0.0, 1.0);
  p.add_double("--test", "F", &o.test, "fraction for the test (the report's norms)", 0.0, 1.0);
  p.add_choice("--split", &o.split, {"interleaved", "block", "random"},
               "interleaved: each of --segments segments split train|validation|test; block: one contiguous block "
               "each (the test block is held out at the end); random: per sample");
  p.add_int("--segments", "N", &o.segments, "segments of the interleaved split, per record", 1, 1000000);
  p.add_int("--guard", "N", &o.guard, "samples dropped at each split boundary; -1 = 0.1 % of the record", -1, 1000000000);
  p.section("Output");
  p.add_string("--out", "FILE", &o.out, "the model file to write (required)");
  p.add_string("--report", "FILE", &o.report, "the JSON report (default: the model file name with .report.json)");
  p.add_string("--plot", "DIR", &o.plot_dir,
               "write figures to DIR: fit (u vs f, f_M, f_C), residual over time, loss curves (CSV + gnuplot "
               "script, PNG when gnuplot is installed)");
  p.add_flag("--quiet", &o.quiet, "no progress line and no summary on stderr");
  p.add_double("--progress-every", "SECONDS", &o.progress_every,
               "when stderr is not a terminal, print a progress line at most this often", 0.0, 1e9);
  p.note(fit_notes());
}

inline void finish_fit_options(const ArgParser& p, FitOptions& o) {
  if (o.data_files.empty()) p.bad("--data", "missing: a CSV log is required (--data FILE)");
  o.data.file = o.data_files.front();
  finish_data_options(p, o.data);
  if (o.out.empty()) p.bad("--out", "missing: the model file to write is required (--out FILE)");
  if (p.given("--lambda") && o.method != "pgnn-op")
    p.bad("--lambda", "goes with --method pgnn-op only (pgnn-ls is lambda = 0; physical has no network)");
  if (p.given("--op-subspace") && o.method != "pgnn-op") p.bad("--op-subspace", "goes with --method pgnn-op only");
  if (o.method == "physical") {
    for (const char* opt : {"--hidden", "--learning-rate", "--batch-size", "--patience", "--eval-interval", "--max-iterations",
                            "--validation-data", "--warm-up", "--weight-decay", "--keep-physical"})
      if (p.given(opt)) p.bad(opt, "has no effect with --method physical (no network is trained)");
  }
  check_model_options(p, o.model);
  with_model(o.model, [&](auto entry) {
    using E = decltype(entry);
    if (p.given("--fix-mass") && E::structurally_free().empty())
      p.bad("--fix-mass",
            "goes with a model that has a structurally free mass (" + std::string(RollAxisEntry::kName) + "), not " + o.model);
    if (E::kAngular && linear_unit(o.data.position_unit))
      p.bad("--position-unit", o.data.position_unit + " is a linear position; the " + o.model + " model needs rad or deg");
    return 0;
  });
  if (p.given("--segments") && o.split != "interleaved") p.bad("--segments", "goes with --split interleaved only");
  // Whole records replace the corresponding fraction of every --data record.
  if (!o.validation_files.empty()) {
    if (p.given("--validation")) p.bad("--validation", "give --validation or --validation-data, not both");
    o.validation = 0.0;
  }
  if (!o.test_files.empty()) {
    if (p.given("--test")) p.bad("--test", "give --test or --test-data, not both");
    o.test = 0.0;
  }
  if (!p.given("--train")) o.train = 1.0 - o.validation - o.test;
  const double sum = o.train + o.validation + o.test;
  if (std::abs(sum - 1.0) > 1e-9 || !(o.train > 0))
    p.fail("--train, --validation, --test: expected fractions that sum to 1 with --train > 0, got " + format_number(o.train) +
           " + " + format_number(o.validation) + " + " + format_number(o.test) + " = " + format_number(sum));
  if (o.method != "physical" && o.validation == 0.0 && o.validation_files.empty() && !o.quiet)
    std::fprintf(stderr, "%s: note: --validation 0: no early stopping; the last parameters are kept\n", p.command().c_str());
  o.hidden_widths.clear();
  for (const std::string& w : split_list(o.hidden)) {
    long long x = 0;
    if (!parse_long(w, x) || x < 1 || x > 4096)
      p.bad("--hidden", "expected comma-separated layer widths in [1, 4096], e.g. 30,30, got " + quote_arg(o.hidden));
    o.hidden_widths.push_back(static_cast<int>(x));
  }
  if (o.hidden_widths.size() > 64) p.bad("--hidden", "expected at most 64 hidden layers");
  if (o.report.empty()) o.report = default_report_path(o.out);
  if (o.report == o.out) p.bad("--report", "must differ from --out");
  prepare_output(p, "--out", o.out);
  prepare_output(p, "--report", o.report);
}

// One log of the fit and where it sits in the joined data.
struct FitRecord {
  LoadedData data;
  std::string role;  // "train" | "validation" | "test"
  Index begin = 0;   // first sample in FitData
  Index size() const { return data.size(); }
};

// All records back to back.
struct FitData {
  std::vector<FitRecord> records;
  Motion<double> motion;  // motion.starts: the seams
  VectorX<double> input;
  VectorX<double> time;  // each record's own time, shifted to follow the previous record (plots)
  double sample_time = 0;
  std::string input_unit;              // the unit the records state for the input ("" if none does)
  ObservationMap<double> observation;  // with decimation: the records' full-rate motion and its map to the rows
  std::vector<LogSplit> splits;        // --split-at-gaps: the files that were split into pieces
  Index size() const { return motion.size(); }
  const LoadedData& first() const { return records.front().data; }
};

// Step 1: every file loaded on its own with the shared data options (with --split-at-gaps every
// piece of a file, in the file's role), then joined.
inline FitData load_records(const FitOptions& o) {
  FitData fd;
  auto add = [&](const std::vector<std::string>& files, const char* role) {
    for (const std::string& f : files) {
      DataOptions d = o.data;
      d.file = f;
      LoadedFile lf = load_file(d);
      print_file_warnings(o.quiet, "fit", lf);
      if (lf.split) fd.splits.push_back(*lf.split);
      for (LoadedData& data : lf.records) {
        FitRecord r;
        r.data = std::move(data);
        r.role = role;
        fd.records.push_back(std::move(r));
      }
    }
  };
  add(o.data_files, "train");
  add(o.validation_files, "validation");
  add(o.test_files, "test");
  const LoadedData& d0 = fd.first();
  fd.sample_time = d0.sample_time;
  std::vector<Motion<double>> motions;
  // The model runs at one rate (the controller's), so every record must have it.
  std::vector<double> times;
  std::vector<std::string> names;
  for (const FitRecord& r : fd.records) times.push_back(r.data.sample_time), names.push_back(r.data.options.file);
  preprocess::check_same_sample_time(times, names, o.data.sample_time_tolerance);
  std::vector<std::pair<std::string, std::string>> units;
  for (const FitRecord& r : fd.records) units.emplace_back(r.data.input_unit, r.data.options.file);
  fd.input_unit = detail::same_input_unit(units);
  Index n = 0;
  for (FitRecord& r : fd.records) {
    if (!o.cutoff.reason.empty()) r.data.prepared.cutoff_reason = o.cutoff.reason;
    if (&r == &fd.records.front())
      for (const std::string& w : o.cutoff.warnings) r.data.prepared.warnings.push_back(w);
    r.begin = n;
    n += r.size();
    motions.push_back(r.data.motion);
  }
  fd.motion = concatenate(motions);
  std::vector<ObservationMap<double>> maps;
  for (const FitRecord& r : fd.records) maps.push_back(r.data.observation);
  fd.observation = join_observations(maps, motions);
  fd.input.resize(n);
  fd.time.resize(n);
  double shift = 0;
  for (const FitRecord& r : fd.records) {
    fd.input.segment(r.begin, r.size()) = r.data.input;
    if (r.size() > 0) {
      fd.time.segment(r.begin, r.size()) = r.data.time.array() + (shift - r.data.time(0));
      shift += r.data.time(r.size() - 1) - r.data.time(0) + r.data.kept_sample_time;
    }
  }
  return fd;
}

// Step 2: the split. Whole validation / test records go to their set; every training record is
// split on its own by --split into the fractions (all its samples train when the others are 0).
inline Split make_fit_split(const FitOptions& o, const FitData& fd) {
  SplitOptions so;
  so.train = o.train;
  so.validation = o.validation;
  so.test = o.test;
  so.method = o.split == "block" ? SplitMethod::block : (o.split == "random" ? SplitMethod::random : SplitMethod::interleaved);
  so.segments = o.segments;
  so.guard = o.guard;
  Split split;
  std::size_t train_record = 0;
  for (const FitRecord& r : fd.records) {
    auto all = [&](std::vector<Index>& dst) {
      for (Index k = 0; k < r.size(); ++k) dst.push_back(r.begin + k);
    };
    if (r.role == "validation") {
      all(split.validation);
      continue;
    }
    if (r.role == "test") {
      all(split.test);
      continue;
    }
    if (o.validation == 0.0 && o.test == 0.0) {  // make_split's guards would still drop samples
      all(split.train);
      continue;
    }
    so.seed = static_cast<std::uint64_t>(o.seed) + train_record++;
    Split s;
    try {
      s = make_split(r.size(), so);
    } catch (const Error& e) {
      throw Error(r.data.options.file + ": " + e.what() + " (after edge removal and decimation: " + std::to_string(r.size()) +
                  " samples)");
    }
    for (Index k : s.train) split.train.push_back(r.begin + k);
    for (Index k : s.validation) split.validation.push_back(r.begin + k);
    for (Index k : s.test) split.test.push_back(r.begin + k);
  }
  return split;
}

namespace detail {

inline json::Value params_json(const std::vector<std::string>& names, const VectorX<double>& v) {
  json::Value j = json::Value::object();
  for (std::size_t i = 0; i < names.size(); ++i) j[names[i]] = number_or_null(v(Index(i)));
  return j;
}

inline std::string files_of(const FitData& fd) {
  std::string s;
  for (const FitRecord& r : fd.records)
    if (r.role == "train") s += (s.empty() ? "" : ", ") + r.data.options.file;
  return s;
}

// The data with the input less the observation correction (per record too).
inline FitData with_input_corrected(FitData fd, const VectorX<double>& correction) {
  fd.input -= correction;
  for (FitRecord& r : fd.records) r.data.input = fd.input.segment(r.begin, r.size());
  return fd;
}

}  // namespace detail

// Step 3: the physical fit on the training samples, from the entry's initial guess (with
// --initial) through the robust start of fit/starting_fit.hpp. With decimation the model's columns
// go through the same anti-alias filter as the input (parallel decimation, IDIM-LS practice).
// sign, unit: the same fit on the negated input and on the motion read as degrees
// (fit/input_sign.hpp, fit/position_unit.hpp).
template <class Entry>
PhysicalFit<double> fit_physical_model(const ArgParser& p, const FitOptions& o, const FitData& fd, const Split& split,
                                       const AugmentedModel<typename Entry::Base>& model, InputSignCheck<double>& sign,
                                       PositionUnitCheck<double>& unit) {
  VectorX<double> z0 = Entry::initial_guess();
  std::vector<bool> nonneg;
  for (int i = 0; i < model.num_params(); ++i) nonneg.push_back(model.nonnegative(i));
  parse_initial(p, "--initial", o.initial, model.parameter_names(), nonneg, z0);
  PhysicalFitOptions<double> po;
  if (o.fix_mass) po.fixed = Entry::structurally_free();
  po.observation = select_observed_rows(fd.observation, split.train);
  const Motion<double> mtr = select_rows(fd.motion, split.train);
  const VectorX<double> utr = select_rows(fd.input, split.train);
  try {
    const PhysicalFit<double> fit = starting_fit(model, mtr, utr, z0, po);
    sign = check_input_sign(model, mtr, utr, fit, z0, po);
    unit = check_position_unit(model, mtr, utr, fit, z0, po);
    return fit;
  } catch (const Error& e) {
    throw Error(detail::files_of(fd) + ": " + e.what());
  }
}

// The training and how it ended; `report` is the "training" object of the fit report.
struct TrainOutcome {
  TrainResult result;
  std::string status = "ok", message;
  json::Value report;
};

// Step 4: the network training and the report of it (kept together in this one function).
template <class Base>
TrainOutcome train_network(PgnnFeedforward<Base>& ff, const FitOptions& o, const FitData& fd, const Split& split,
                           const std::vector<int>& fixed_zeta) {
  TrainOptions<double> to;
  to.lambda = o.method == "pgnn-op" ? o.lambda : 0.0;
  to.subspace = o.subspace == "tangent" ? OpSubspace::tangent : OpSubspace::regressor;
  to.adam.learning_rate = o.learning_rate;
  to.batch_size = o.batch_size;
  to.max_iterations = o.max_iterations;
  to.eval_interval = o.eval_interval;
  to.patience = o.patience;
  to.seed = static_cast<std::uint64_t>(o.seed);
  to.hidden = o.hidden_widths;
  to.fixed_zeta = fixed_zeta;
  to.min_iterations = o.warm_up;
  to.weight_decay = o.weight_decay;
  to.keep_physical = o.keep_physical == "on";
  to.stop_flag = interrupt_flag();
  TrainOutcome out;
  TrainResult& tr = out.result;
  Progress progress(o.quiet, o.progress_every);
  {
    InterruptGuard guard;
    tr = train_pgnn(ff, fd.motion, fd.input, split, to, [&](const ProgressInfo& pi) {
      progress.update(pi);
      return !interrupted();
    });
  }
  progress.finish();
  if (tr.stop == StopReason::interrupted) {
    out.status = "interrupted";
    out.message = "interrupted by SIGINT at iteration " + std::to_string(tr.iterations) + "; the best model so far (iteration " +
                  std::to_string(tr.best_iteration) + ") was saved";
  } else if (tr.stop == StopReason::diverged) {
    out.status = "diverged";
    out.message = "training " + tr.message + " Setting to change: --learning-rate (now " + format_number(o.learning_rate) +
                  "; try 10x smaller); also check --input-scale and --position-unit";
  }
  json::Value t = json::Value::object();
  t["lambda"] = to.lambda;
  t["op_subspace"] = o.subspace;
  json::Value h = json::Value::array();
  for (int w : o.hidden_widths) h.push_back(w);
  t["hidden"] = h;
  t["learning_rate"] = o.learning_rate;
  t["batch_size"] = static_cast<double>(o.batch_size);
  t["patience"] = o.patience;
  t["eval_interval"] = static_cast<double>(tr.eval_interval);
  t["warm_up"] = static_cast<double>(tr.min_iterations);
  t["weight_decay"] = o.weight_decay;
  t["keep_physical"] = o.keep_physical;
  t["max_iterations"] = static_cast<double>(o.max_iterations);
  t["seed"] = static_cast<double>(o.seed);
  t["iterations"] = static_cast<double>(tr.iterations);
  t["best_iteration"] = static_cast<double>(tr.best_iteration);
  t["best_validation_loss"] = number_or_null(tr.best_val);
  t["stop_reason"] = to_string(tr.stop);
  t["stop_message"] = tr.message;
  // The guard: the network against the physical model it started from, on the validation samples.
  t["physical_validation_loss"] = number_or_null(tr.physical_val);
  t["network_beats_physical"] = tr.best_iteration > 0 && tr.best_val < tr.physical_val;
  t["network_dropped"] = tr.network_dropped;
  t["elapsed_s"] = tr.elapsed_s;
  t["op_rank"] = tr.op_rank;
  json::Value hist = json::Value::array();
  for (const auto& pi : tr.history) {
    json::Value e = json::Value::array();
    e.push_back(static_cast<double>(pi.iteration));
    e.push_back(number_or_null(pi.train_loss));
    e.push_back(number_or_null(pi.val_loss));
    hist.push_back(e);
  }
  t["history"] = hist;
  t["history_columns"] = "[iteration, train_loss, validation_loss]";
  out.report = t;
  return out;
}

// Everything the report and the figures need.
template <class Base>
struct FitResult {
  PgnnFeedforward<Base> ff, phys;  // the model written, and the physical model alone
  PhysicalFit<double> fit;
  InputSignCheck<double> input_sign;                     // the fit on -u (a reversed input's sign)
  PositionUnitCheck<double> position_unit;               // the fit on the motion read as degrees
  typename PgnnFeedforward<Base>::Output out, out_phys;  // over all samples
  VectorX<double> share;                                 // the network's share in out (faded outside the training envelope)
  bool trained = false;
  TrainOutcome training;
  VectorX<double> observation_correction;  // added to f_M on the rows under decimation (preprocess/observation.hpp)
};

// Step 5: the JSON report.
template <class Base>
json::Value fit_report(const FitOptions& o, const FitData& fd, const Split& split, const FitResult<Base>& R) {
  const std::vector<std::string> names = R.ff.model.parameter_names();
  const bool on_test = !split.test.empty();
  const std::vector<Index>& eval_idx = on_test ? split.test : split.train;
  const VectorX<double> ue = select_rows(fd.input, eval_idx);

  json::Value r = json::Value::object();
  r["format"] = "pgnn-fit-report";
  r["report_version"] = 2;
  r["command"] = "fit";
  r["status"] = R.training.status;
  r["message"] = R.training.message.empty() ? json::Value() : json::Value(R.training.message);
  r["pgnn_version"] = kVersion;
  r["samples"] = static_cast<double>(fd.size());
  r["method"] = o.method;
  r["method_written"] = R.ff.method;  // "physical" when the guard dropped the network
  r["network_dropped"] = R.trained && R.training.result.network_dropped;
  r["model"] = Base::kKind;
  json::Value consts = json::Value::object();
  for (const auto& kv : R.ff.model.base.constants()) consts[kv.first] = kv.second;
  r["model_constants"] = consts;
  r["model_file"] = o.out;
  r["parameters"] = detail::params_json(names, R.ff.zeta);
  json::Value comb = json::Value::object();
  for (const auto& kv : Base::combinations(R.ff.zeta)) comb[kv.first] = number_or_null(kv.second);
  r["combinations"] = comb;
  r["norms_on"] = on_test ? "test" : "train";
  r["residual"] = residual_json(ue, select_rows(R.out.f, eval_idx));
  r["rms_fc"] = rms(select_rows(R.out.f_C, eval_idx));
  json::Value fade = json::Value::object();
  fade["enabled"] = true;
  fade["fade_time"] = FadeOptions<double>{}.fade_time;
  fade["envelope_margin"] = FadeOptions<double>{}.envelope_margin;
  fade["mean_network_share"] = eval_idx.empty() ? 1.0 : select_rows(R.share, eval_idx).mean();
  r["fade"] = fade;

  // Per held-out record: the model's norms next to the physical model's.
  json::Value tests = json::Value::array();
  for (const FitRecord& rec : fd.records) {
    if (rec.role != "test") continue;
    json::Value t = json::Value::object();
    t["file"] = rec.data.options.file;
    t["samples"] = static_cast<double>(rec.size());
    t["residual"] = residual_json(rec.data.input, R.out.f.segment(rec.begin, rec.size()));
    t["physical_residual"] = residual_json(rec.data.input, R.out_phys.f.segment(rec.begin, rec.size()));
    t["rms_fc"] = rms(VectorX<double>(R.out.f_C.segment(rec.begin, rec.size())));
    tests.push_back(t);
  }
  r["test_records"] = tests;

  json::Value sp = json::Value::object();
  sp["method"] = o.split;
  sp["train"] = static_cast<double>(split.train.size());
  sp["validation"] = static_cast<double>(split.validation.size());
  sp["test"] = static_cast<double>(split.test.size());
  json::Value fr = json::Value::object();
  fr["train"] = o.train;
  fr["validation"] = o.validation;
  fr["test"] = o.test;
  sp["fractions"] = fr;
  sp["validation_from"] = o.validation_files.empty() ? "fraction of every --data record" : "--validation-data records";
  sp["test_from"] = o.test_files.empty() ? "fraction of every --data record" : "--test-data records";
  if (o.split == "interleaved") sp["segments"] = o.segments;
  if (fd.records.size() == 1 && !split.test.empty()) {
    json::Value tb = json::Value::array();
    tb.push_back(fd.time(split.test.front()));
    tb.push_back(fd.time(split.test.back()));
    sp["test_time_range"] = tb;
  }
  r["split"] = sp;

  json::Value pf = json::Value::object();
  pf["parameters"] = detail::params_json(names, R.fit.zeta);
  pf["std_errors"] = detail::params_json(names, R.fit.std_error);
  pf["fitted_on"] = "train";
  pf["residual"] = residual_json(ue, select_rows(R.out_phys.f, eval_idx));
  pf["rank"] = R.fit.identifiability.rank;
  pf["free_parameters"] = R.fit.identifiability.num_free;
  pf["identifiability"] = R.fit.identifiability.report();
  pf["iterations"] = R.fit.iterations;
  pf["parallel_decimation"] = bool(fd.observation);
  pf["input_sign"] = input_sign_json(R.input_sign);
  pf["position_unit"] = position_unit_json(R.position_unit);
  r["physical_fit"] = pf;
  if (fd.observation) {
    json::Value pd = json::Value::object();
    pd["note"] =
        "the physical model's full-rate columns are filtered and decimated like the input: in the fit, in every norm and "
        "in f_M on the rows (the model on the decimated rows plus the correction); the network trains on the input less "
        "the correction";
    pd["correction_rms"] = rms(R.observation_correction);
    r["parallel_decimation"] = pd;
  }

  if (R.trained) {
    json::Value ch = json::Value::object();
    for (std::size_t i = 0; i < names.size(); ++i) {
      const double a = R.fit.zeta(Index(i)), b = R.ff.zeta(Index(i));
      json::Value c = json::Value::object();
      c["physical"] = a;
      c["value"] = b;
      c["relative"] = a != 0.0 ? json::Value((b - a) / std::abs(a)) : json::Value();
      ch[names[i]] = c;
    }
    r["parameter_change"] = ch;
    r["training"] = R.training.report;
  } else {
    r["training"] = json::Value();
  }
  r["data"] = fd.first().describe();
  json::Value recs = json::Value::array();
  for (const FitRecord& rec : fd.records) {
    json::Value x = json::Value::object();
    x["role"] = rec.role;
    x["first_sample"] = static_cast<double>(rec.begin);
    x["data"] = rec.data.describe();
    recs.push_back(x);
  }
  r["records"] = recs;
  if (o.data.split_at_gaps) r["split_at_gaps"] = splits_json(fd.splits);
  return r;
}

// Step 6: the model, the figures, then the report (last: it says the run is complete).
template <class Base>
void write_fit_outputs(const FitOptions& o, const FitData& fd, const Split& split, const FitResult<Base>& R, json::Value& r) {
  save_model(R.ff, o.out);
  json::Value files = json::Value::array();
  if (!o.plot_dir.empty()) {
    const Index n = fd.size();
    VectorX<double> set = VectorX<double>::Constant(n, -1.0);
    for (Index k : split.train) set(k) = 0;
    for (Index k : split.validation) set(k) = 1;
    for (Index k : split.test) set(k) = 2;
    Figure fig;
    fig.name = "fit";
    fig.title = "pgnn fit (" + o.method + "): input u and feedforward f = f_M + f_C";
    fig.xlabel = "time [s]";
    fig.ylabel = "input";
    fig.columns = {"t", "u", "f", "f_M", "f_C", "f_physical", "set"};
    fig.data = {fd.time, fd.input, R.out.f, R.out.f_M, R.out.f_C, R.out_phys.f, set};
    fig.series = {{"u", "u (measured)"}, {"f", "f"}, {"f_M", "f_M"}, {"f_C", "f_C"}};
    Figure res;
    res.name = "residual";
    res.title = "residual u - f over time (set: 0 train, 1 validation, 2 test)";
    res.xlabel = "time [s]";
    res.ylabel = "residual";
    res.columns = {"t", "residual", "residual_physical", "set"};
    res.data = {fd.time, fd.input - R.out.f, fd.input - R.out_phys.f, set};
    res.series = {{"residual_physical", "u - f (physical model)"}, {"residual", "u - f (" + o.method + ")"}};
    std::vector<Figure> figs{fig, res};
    const auto& hist = R.training.result.history;
    if (R.trained && !hist.empty()) {
      Figure loss;
      loss.name = "loss";
      loss.title = "training and validation loss";
      loss.xlabel = "iteration";
      loss.ylabel = "mean squared error";
      loss.columns = {"iteration", "train_loss", "validation_loss", "best_validation_loss"};
      const Index h = Index(hist.size());
      VectorX<double> it(h), a(h), b(h), c(h);
      for (Index k = 0; k < h; ++k) {
        it(k) = double(hist[std::size_t(k)].iteration);
        a(k) = hist[std::size_t(k)].train_loss;
        b(k) = hist[std::size_t(k)].val_loss;
        c(k) = hist[std::size_t(k)].best_val;
      }
      loss.data = {it, a, b, c};
      loss.series = {{"train_loss", "training"}, {"validation_loss", "validation"}, {"best_validation_loss", "best"}};
      loss.log_y = true;
      figs.push_back(loss);
    }
    for (const Figure& f : figs)
      for (const std::string& file : write_figure(o.plot_dir, f)) files.push_back(file);
  }
  r["plots"] = files;
  json::write_file(o.report, r);
}

// The summary on stderr and the exit code.
template <class Base>
int fit_summary(const FitOptions& o, const FitData& fd, const FitResult<Base>& R, const json::Value& r) {
  const std::string& status = R.training.status;
  const std::vector<std::string> names = R.ff.model.parameter_names();
  const auto& res_j = r.at("residual");
  if (!o.quiet || status != "ok") {
    std::string s = "pgnn fit: " + o.method + " on " + std::to_string(fd.size()) + " samples of " +
                    std::to_string(fd.records.size()) + " record(s): " + detail::files_of(fd) + "\n  parameters:";
    for (std::size_t i = 0; i < names.size(); ++i) s += " " + names[i] + "=" + format_number(R.ff.zeta(Index(i)));
    s += "\n  " + std::string(r.at("norms_on").as_string() == "test" ? "test" : "training") + " samples: relative error " +
         format_number(100 * res_j.at("relative").as_number()) +
         " % (physical model: " + format_number(100 * r.at("physical_fit").at("residual").at("relative").as_number()) +
         " %), rms " + format_number(res_j.at("rms").as_number()) + ", rms f_C " + format_number(r.at("rms_fc").as_number());
    for (const json::Value& t : r.at("test_records").as_array())
      s += "\n  test record " + t.at("file").as_string() + ": relative error " +
           format_number(100 * t.at("residual").at("relative").as_number()) +
           " % (physical model: " + format_number(100 * t.at("physical_residual").at("relative").as_number()) + " %)";
    if (R.trained)
      s += "\n  training: " + std::string(to_string(R.training.result.stop)) + " after " +
           std::to_string(R.training.result.iterations) + " iterations";
    s += "\n  wrote " + o.out + " and " + o.report;
    if (!o.plot_dir.empty()) s += " and figures in " + o.plot_dir;
    std::fprintf(stderr, "%s\n", s.c_str());
  }
  // So does a reversed input: the physical parameters at their bounds explain nothing, with no error.
  if (R.input_sign.reversed)
    std::fprintf(stderr, "pgnn fit: warning: %s\n",
                 input_sign_message(detail::files_of(fd), R.input_sign, names, R.fit.at_bound).c_str());
  if (R.position_unit.degrees)
    std::fprintf(stderr, "pgnn fit: warning: %s\n", position_unit_message(detail::files_of(fd), R.position_unit).c_str());
  // A physical fit that explains almost nothing is written too, but not without saying so.
  const double explained = r.at("physical_fit").at("residual").at("explained_variance").as_number();
  if (explained < kExplainsLittle)
    std::fprintf(stderr, "pgnn fit: warning: %s\n",
                 explains_little_message(detail::files_of(fd), "physical model", explained,
                                         r.at("norms_on").as_string() == "test" ? "test samples" : "training samples")
                     .c_str());
  // The guard speaks even with --quiet: a model file without the network asked for is news.
  if (R.trained && status == "ok") {
    const TrainResult& tr = R.training.result;
    if (tr.network_dropped)
      std::fprintf(stderr, "pgnn fit: warning: %s; %s holds the physical model only (--keep-physical off keeps the network)\n",
                   tr.message.c_str(), o.out.c_str());
    else if (!(tr.best_iteration > 0 && tr.best_val < tr.physical_val))
      std::fprintf(stderr,
                   "pgnn fit: warning: the network does not beat the physical model on the validation samples "
                   "(validation loss %.4g vs %.4g); it was kept because of --keep-physical off\n",
                   tr.best_val, tr.physical_val);
  }
  if (status == "interrupted") {
    std::fprintf(stderr, "pgnn fit: %s; report status \"interrupted\"\n", R.training.message.c_str());
    return kExitInterrupted;
  }
  if (status == "diverged") {
    std::fprintf(stderr, "pgnn fit: error: %s; the model file holds the best parameters before divergence\n",
                 R.training.message.c_str());
    return kExitDiverged;
  }
  return kExitOk;
}

template <class Entry>
int fit_with(const ArgParser& p, const FitOptions& o, const FitData& fd) {
  using Base = typename Entry::Base;
  const Split split = make_fit_split(o, fd);
  FitResult<Base> R;
  PgnnFeedforward<Base>& ff = R.ff;
  ff.model = AugmentedModel<Base>(Entry::make(o.model_options));
  ff.sample_time = fd.sample_time;
  ff.provenance.data_file = detail::files_of(fd);
  ff.provenance.data_hash = fd.first().hash;
  ff.provenance.options = provenance_options(o.command_line, fd.first(), fd.input_unit);
  ff.provenance.version = kVersion;

  R.fit = fit_physical_model<Entry>(p, o, fd, split, ff.model, R.input_sign, R.position_unit);
  ff.zeta = R.fit.zeta;
  ff.method = "physical";
  ff.envelope = Envelope<double>::of(fd.motion, split.train);
  R.phys = ff;
  R.trained = o.method != "physical";
  // Under decimation: what the physical fit on the rows misses of the anti-alias filter
  // (preprocess/observation.hpp); zero otherwise.
  const VectorX<double> c_fit = observation_correction(ff.model, R.fit.zeta, fd.observation, fd.motion);
  if (R.trained) {
    // The network trains on the input less c_fit, i.e. on what the filtered physical model leaves.
    const FitData corrected = fd.observation ? detail::with_input_corrected(fd, c_fit) : FitData{};
    R.training = train_network(ff, o, fd.observation ? corrected : fd, split,
                               o.fix_mass ? Entry::structurally_free() : std::vector<int>{});
  }
  // Held-out samples are judged as `pgnn eval` and the real-time path with fading compute f: the
  // network faded outside the training envelope (envelope.hpp, FadeOptions' defaults).
  R.share = network_share(ff.envelope, fd.motion, fd.first().kept_sample_time, FadeOptions<double>{});
  R.out = ff.evaluate_faded(fd.motion, R.share);
  R.out_phys = R.phys.evaluate(fd.motion);
  // Under decimation f_M on a row is the filtered full-rate prediction, as the input was filtered.
  R.observation_correction = faded_observation_correction(ff, R.share, fd.observation, fd.motion);
  if (fd.observation) {
    R.out.f_M += R.observation_correction, R.out.f += R.observation_correction;
    R.out_phys.f_M += c_fit, R.out_phys.f += c_fit;
  }
  json::Value r = fit_report(o, fd, split, R);
  write_fit_outputs(o, fd, split, R, r);
  return fit_summary(o, fd, R, r);
}

// argv[1] == "fit".
inline int run_fit(int argc, char** argv) {
  FitOptions o;
  ArgParser p("pgnn fit",
              "Fits a feedforward (physical model, default PGNN or PGNN-OP) to one or more CSV logs and "
              "writes the model file and a JSON report.");
  add_fit_options(p, o);
  if (!p.parse(argc, argv, 2)) return kExitOk;
  finish_fit_options(p, o);
  o.command_line = join_args(argc, argv);
  with_model(o.model, [&](auto entry) {
    // Chosen on the training and the validation records (never the test records): every record
    // of the axis that the fit may see makes the choice hold better for its other logs.
    std::vector<std::string> seen = o.data_files;
    seen.insert(seen.end(), o.validation_files.begin(), o.validation_files.end());
    o.cutoff = choose_cutoff_for_model<decltype(entry)>(o.data, seen, o.model_options, o.fix_mass, o.quiet, "fit");
    return 0;
  });
  const FitData fd = load_records(o);
  return with_model(o.model, [&](auto entry) { return fit_with<decltype(entry)>(p, o, fd); });
}

}  // namespace pgnn::cli
