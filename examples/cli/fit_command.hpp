#pragma once
// `pgnn fit`: reads a CSV log, fits the physical model on the training samples, optionally trains
// a PGNN (default PGNN, lambda = 0, or PGNN-OP) from it, and writes the model file, a JSON report
// and, with --plot, figures. See fit_help_notes below and the README for the report schema.
#include <pgnn/feedforward/pgnn_feedforward.hpp>
#include <pgnn/fit/physical_fit.hpp>
#include <pgnn/io/model_file.hpp>
#include <pgnn/train/split.hpp>
#include <pgnn/train/trainer.hpp>
#include <pgnn/version.hpp>

#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "args.hpp"
#include "common.hpp"
#include "data.hpp"
#include "plots.hpp"
#include "progress.hpp"

namespace pgnn::cli {

struct FitOptions {
  DataOptions data;
  std::string method = "pgnn-op";
  std::string model = "linear-axis";
  double phi_deg = 0.0;
  double v_eps = 0.0;
  std::string initial;        // NAME=VALUE,...
  bool fix_mass = false;
  double lambda = 0.1;
  std::string subspace = "regressor";
  std::string hidden = "30,30";
  std::vector<int> hidden_widths{30, 30};
  double learning_rate = 1e-3;
  long batch_size = 256;
  int patience = 5;
  long eval_interval = 0;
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
};

inline const char* fit_notes() {
  return "The physical model is fitted first (least squares on the training samples, with standard errors and an\n"
         "identifiability check); PGNN training starts from it. The norms in the report are on the test samples\n"
         "(on the training samples when --test is 0).\n"
         "Models: linear-axis  u = M qdd + Fv qd + Fc sgn(qd) + offset   (parameters M, Fv, Fc, offset)\n"
         "        roll-axis    u = (m (y^2+z^2) + J_xx) qdd + m g (y cos q - z sin q) cos phi + d qd\n"
         "                     (parameters m, J_xx, d, y, z; m is structurally free: --fix-mass holds it)\n"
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
  p.section("Model");
  p.add_choice("--method", &o.method, {"physical", "pgnn-ls", "pgnn-op"},
               "physical model only, default PGNN (lambda = 0), or PGNN-OP");
  p.add_choice("--model", &o.model, {"linear-axis", "roll-axis"}, "the physical model");
  p.add_double("--phi", "DEG", &o.phi_deg, "roll-axis: tilt of the roll axis in degrees", -90.0, 90.0);
  p.add_double("--v-eps", "V", &o.v_eps,
               "linear-axis: velocity scale of the smoothed Coulomb sign tanh(qd/V); 0 = exact sign (as IDIM-LS)",
               0.0, 1e12);
  p.add_string("--initial", "NAME=V,...", &o.initial,
               "initial physical parameters, e.g. m=10,J_xx=1,d=1,y=0.05,z=0.05 (the roll-axis defaults; the "
               "linear-axis fit is linear and starts from 0)");
  p.add_flag("--fix-mass", &o.fix_mass, "roll-axis: hold m at its initial value (the structurally free direction)");
  p.section("Network and training (pgnn-ls, pgnn-op)");
  p.add_double("--lambda", "L", &o.lambda, "OP weight, pgnn-op only", 0.0, 1e12, true);
  p.add_choice("--op-subspace", &o.subspace, {"regressor", "tangent"}, "pgnn-op: the subspace f_C is kept orthogonal to");
  p.add_string("--hidden", "W1,W2,...", &o.hidden, "hidden layer widths of the tanh network");
  p.add_double("--learning-rate", "LR", &o.learning_rate, "Adam learning rate", 0.0, 1e300, true);
  p.add_int("--batch-size", "N", &o.batch_size, "minibatch size", 1, 100000000);
  p.add_int("--patience", "N", &o.patience, "early stopping: evaluations without improvement of the validation loss",
            1, 1000000000);
  p.add_int("--eval-interval", "N", &o.eval_interval, "iterations between evaluations; 0 = one epoch", 0,
            1000000000000LL);
  p.add_int("--max-iterations", "N", &o.max_iterations, "maximum number of Adam iterations", 1, 1000000000000LL);
  p.add_int("--seed", "N", &o.seed, "seed of the initialisation, the minibatches and the random split", 0,
            9007199254740991LL);
  p.section("Split of the samples (in record order)");
  p.add_double("--train", "F", &o.train, "fraction for training", 0.0, 1.0, true);
  p.add_double("--validation", "F", &o.validation, "fraction for validation (early stopping)", 0.0, 1.0);
  p.add_double("--test", "F", &o.test, "fraction for the test (the report's norms)", 0.0, 1.0);
  p.add_choice("--split", &o.split, {"interleaved", "block", "random"},
               "interleaved: each of --segments segments split train|validation|test; block: one contiguous block "
               "each (the test block is held out at the end); random: per sample");
  p.add_int("--segments", "N", &o.segments, "segments of the interleaved split", 1, 1000000);
  p.add_int("--guard", "N", &o.guard, "samples dropped at each split boundary; -1 = 0.1 % of the record", -1,
            1000000000);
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
  finish_data_options(p, o.data);
  if (o.out.empty()) p.bad("--out", "missing: the model file to write is required (--out FILE)");
  if (p.given("--lambda") && o.method != "pgnn-op")
    p.bad("--lambda", "goes with --method pgnn-op only (pgnn-ls is lambda = 0; physical has no network)");
  if (p.given("--op-subspace") && o.method != "pgnn-op") p.bad("--op-subspace", "goes with --method pgnn-op only");
  if (o.method == "physical") {
    for (const char* opt : {"--hidden", "--learning-rate", "--batch-size", "--patience", "--eval-interval",
                            "--max-iterations"})
      if (p.given(opt)) p.bad(opt, "has no effect with --method physical (no network is trained)");
  }
  if (p.given("--phi") && o.model != "roll-axis") p.bad("--phi", "goes with --model roll-axis only");
  if (p.given("--fix-mass") && o.model != "roll-axis") p.bad("--fix-mass", "goes with --model roll-axis only");
  if (p.given("--v-eps") && o.model != "linear-axis") p.bad("--v-eps", "goes with --model linear-axis only");
  if (o.model == "roll-axis" && o.data.position_unit == "m")
    p.bad("--position-unit", "m is a linear position; the roll-axis model needs rad or deg");
  if (p.given("--segments") && o.split != "interleaved") p.bad("--segments", "goes with --split interleaved only");
  const double sum = o.train + o.validation + o.test;
  if (std::abs(sum - 1.0) > 1e-9)
    p.fail("--train, --validation, --test: expected fractions that sum to 1, got " + format_number(o.train) + " + " +
           format_number(o.validation) + " + " + format_number(o.test) + " = " + format_number(sum));
  if (o.method != "physical" && o.validation == 0.0 && !o.quiet)
    std::fprintf(stderr, "%s: note: --validation 0: no early stopping; the last parameters are kept\n",
                 p.command().c_str());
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

namespace detail {

template <class Base>
VectorX<double> initial_parameters(const ArgParser& p, const FitOptions& o, const AugmentedModel<Base>& model) {
  const std::vector<std::string> names = model.parameter_names();
  VectorX<double> z = VectorX<double>::Zero(model.num_params());
  if constexpr (Base::kNonlinear > 0) z << 10.0, 1.0, 1.0, 0.05, 0.05;  // roll axis: m, J_xx, d, y, z
  if (o.initial.empty()) return z;
  for (const std::string& item : split_list(o.initial)) {
    const std::size_t eq = item.find('=');
    double v = 0;
    if (eq == std::string::npos || !parse_double(item.substr(eq + 1), v))
      p.bad("--initial", "expected NAME=VALUE items separated by commas, got " + quote_arg(item));
    const std::string name = item.substr(0, eq);
    std::size_t i = 0;
    while (i < names.size() && names[i] != name) ++i;
    if (i == names.size()) {
      std::string list;
      for (const auto& n : names) list += (list.empty() ? "" : ", ") + n;
      p.bad("--initial", "unknown parameter " + quote_arg(name) + " (this model has: " + list + ")");
    }
    if (model.nonnegative(int(i)) && v < 0) p.bad("--initial", "parameter " + name + " must be >= 0, got " + quote_arg(item));
    z(Index(i)) = v;
  }
  return z;
}

inline Motion<double> gather_motion(const Motion<double>& m, const std::vector<Index>& idx) {
  return Motion<double>{gather(m.q, idx), gather(m.qd, idx), gather(m.qdd, idx)};
}

inline json::Value params_json(const std::vector<std::string>& names, const VectorX<double>& v) {
  json::Value j = json::Value::object();
  for (std::size_t i = 0; i < names.size(); ++i) j[names[i]] = number_or_null(v(Index(i)));
  return j;
}

}  // namespace detail

template <class Base>
int fit_with(const ArgParser& p, const FitOptions& o, const LoadedData& d) {
  using FF = PgnnFeedforward<Base>;
  const std::string& src = d.options.file;
  FF ff;
  if constexpr (Base::kNonlinear > 0) {
    ff.model.base.set_phi(o.phi_deg * 3.14159265358979323846 / 180.0);
  } else {
    ff.model.base.v_eps = o.v_eps;
  }
  ff.sample_time = d.sample_time;
  ff.provenance.data_file = src;
  ff.provenance.data_hash = d.hash;
  ff.provenance.options = o.command_line;
  ff.provenance.version = kVersion;
  const std::vector<std::string> names = ff.model.parameter_names();
  const VectorX<double> z0 = detail::initial_parameters<Base>(p, o, ff.model);

  SplitOptions so;
  so.train = o.train;
  so.validation = o.validation;
  so.test = o.test;
  so.method = o.split == "block" ? SplitMethod::block : (o.split == "random" ? SplitMethod::random : SplitMethod::interleaved);
  so.segments = o.segments;
  so.guard = o.guard;
  so.seed = static_cast<std::uint64_t>(o.seed);
  Split split;
  try {
    split = make_split(d.size(), so);
    // All samples for training: make_split's interleaved guards would still drop samples.
    if (o.validation == 0.0 && o.test == 0.0) {
      split.train.resize(std::size_t(d.size()));
      for (Index k = 0; k < d.size(); ++k) split.train[std::size_t(k)] = k;
    }
  } catch (const Error& e) {
    throw Error(src + ": " + e.what() + " (after edge removal and decimation: " + std::to_string(d.size()) +
                " samples)");
  }

  // 1. Physical fit on the training samples.
  const Motion<double> mtr = detail::gather_motion(d.motion, split.train);
  const VectorX<double> utr = gather(d.input, split.train);
  PhysicalFitOptions<double> po;
  if (o.fix_mass) po.fixed = {0};
  if constexpr (Base::kNonlinear > 0) {
    for (double y : {-0.2, -0.05, 0.0, 0.05, 0.2})
      for (double z : {-0.2, -0.05, 0.0, 0.05, 0.2}) {
        VectorX<double> c(2);
        c << y, z;
        po.zn_candidates.push_back(c);
      }
  }
  PhysicalFit<double> fit;
  try {
    fit = fit_physical(ff.model, mtr, utr, z0, po);
  } catch (const Error& e) {
    throw Error(src + ": " + e.what());
  }
  ff.zeta = fit.zeta;
  ff.method = "physical";
  ff.envelope = Envelope<double>::of(d.motion, split.train);
  const FF phys = ff;

  // 2. PGNN training.
  std::string status = "ok", message;
  TrainResult tr;
  const bool trained = o.method != "physical";
  if (trained) {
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
    if (o.fix_mass) to.fixed_zeta = {0};
    to.stop_flag = interrupt_flag();
    Progress progress(o.quiet, o.progress_every);
    {
      InterruptGuard guard;
      tr = train_pgnn(ff, d.motion, d.input, split, to, [&](const ProgressInfo& pi) {
        progress.update(pi);
        return !interrupted();
      });
    }
    progress.finish();
    if (tr.stop == StopReason::interrupted) {
      status = "interrupted";
      message = "interrupted by SIGINT at iteration " + std::to_string(tr.iterations) +
                "; the best model so far (iteration " + std::to_string(tr.best_iteration) + ") was saved";
    } else if (tr.stop == StopReason::diverged) {
      status = "diverged";
      message = "training " + tr.message + " Setting to change: --learning-rate (now " +
                format_number(o.learning_rate) + "; try 10x smaller); also check --input-scale and --position-unit";
    }
  }

  // 3. Norms on the test samples (the training samples when there is no test split).
  const bool on_test = !split.test.empty();
  const std::vector<Index>& eval_idx = on_test ? split.test : split.train;
  const auto out = ff.evaluate(d.motion);
  const auto out_phys = phys.evaluate(d.motion);
  const VectorX<double> ue = gather(d.input, eval_idx);

  json::Value r = json::Value::object();
  r["format"] = "pgnn-fit-report";
  r["report_version"] = 1;
  r["command"] = "fit";
  r["status"] = status;
  r["message"] = message.empty() ? json::Value() : json::Value(message);
  r["pgnn_version"] = kVersion;
  r["samples"] = static_cast<double>(d.size());
  r["method"] = o.method;
  r["model"] = Base::kKind;
  json::Value consts = json::Value::object();
  for (const auto& kv : ff.model.base.constants()) consts[kv.first] = kv.second;
  r["model_constants"] = consts;
  r["model_file"] = o.out;
  r["parameters"] = detail::params_json(names, ff.zeta);
  json::Value comb = json::Value::object();
  for (const auto& kv : Base::combinations(ff.zeta)) comb[kv.first] = number_or_null(kv.second);
  r["combinations"] = comb;
  r["norms_on"] = on_test ? "test" : "train";
  r["residual"] = residual_json(ue, gather(out.f, eval_idx));
  r["rms_fc"] = rms(gather(out.f_C, eval_idx));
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
  if (o.split == "interleaved") sp["segments"] = o.segments;
  if (!split.test.empty()) {
    json::Value tb = json::Value::array();
    tb.push_back(d.time(split.test.front()));
    tb.push_back(d.time(split.test.back()));
    sp["test_time_range"] = tb;
  }
  r["split"] = sp;

  json::Value pf = json::Value::object();
  pf["parameters"] = detail::params_json(names, fit.zeta);
  pf["std_errors"] = detail::params_json(names, fit.std_error);
  pf["fitted_on"] = "train";
  pf["residual"] = residual_json(ue, gather(out_phys.f, eval_idx));
  pf["rank"] = fit.identifiability.rank;
  pf["free_parameters"] = fit.identifiability.num_free;
  pf["identifiability"] = fit.identifiability.report();
  pf["iterations"] = fit.iterations;
  r["physical_fit"] = pf;

  if (trained) {
    json::Value ch = json::Value::object();
    for (std::size_t i = 0; i < names.size(); ++i) {
      const double a = fit.zeta(Index(i)), b = ff.zeta(Index(i));
      json::Value c = json::Value::object();
      c["physical"] = a;
      c["value"] = b;
      c["relative"] = a != 0.0 ? json::Value((b - a) / std::abs(a)) : json::Value();
      ch[names[i]] = c;
    }
    r["parameter_change"] = ch;
    json::Value t = json::Value::object();
    t["lambda"] = o.method == "pgnn-op" ? o.lambda : 0.0;
    t["op_subspace"] = o.subspace;
    json::Value h = json::Value::array();
    for (int w : o.hidden_widths) h.push_back(w);
    t["hidden"] = h;
    t["learning_rate"] = o.learning_rate;
    t["batch_size"] = static_cast<double>(o.batch_size);
    t["patience"] = o.patience;
    t["eval_interval"] = static_cast<double>(o.eval_interval);
    t["max_iterations"] = static_cast<double>(o.max_iterations);
    t["seed"] = static_cast<double>(o.seed);
    t["iterations"] = static_cast<double>(tr.iterations);
    t["best_iteration"] = static_cast<double>(tr.best_iteration);
    t["best_validation_loss"] = number_or_null(tr.best_val);
    t["stop_reason"] = to_string(tr.stop);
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
    r["training"] = t;
  } else {
    r["training"] = json::Value();
  }
  r["data"] = d.describe();

  // 4. Outputs: the model, the figures, then the report (last: it says the run is complete).
  save_model(ff, o.out);
  json::Value files = json::Value::array();
  if (!o.plot_dir.empty()) {
    const Index n = d.size();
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
    fig.data = {d.time, d.input, out.f, out.f_M, out.f_C, out_phys.f, set};
    fig.series = {{"u", "u (measured)"}, {"f", "f"}, {"f_M", "f_M"}, {"f_C", "f_C"}};
    Figure res;
    res.name = "residual";
    res.title = "residual u - f over time (set: 0 train, 1 validation, 2 test)";
    res.xlabel = "time [s]";
    res.ylabel = "residual";
    res.columns = {"t", "residual", "residual_physical", "set"};
    res.data = {d.time, d.input - out.f, d.input - out_phys.f, set};
    res.series = {{"residual_physical", "u - f (physical model)"}, {"residual", "u - f (" + o.method + ")"}};
    std::vector<Figure> figs{fig, res};
    if (trained && !tr.history.empty()) {
      Figure loss;
      loss.name = "loss";
      loss.title = "training and validation loss";
      loss.xlabel = "iteration";
      loss.ylabel = "mean squared error";
      loss.columns = {"iteration", "train_loss", "validation_loss", "best_validation_loss"};
      const Index h = Index(tr.history.size());
      VectorX<double> it(h), a(h), b(h), c(h);
      for (Index k = 0; k < h; ++k) {
        it(k) = double(tr.history[std::size_t(k)].iteration);
        a(k) = tr.history[std::size_t(k)].train_loss;
        b(k) = tr.history[std::size_t(k)].val_loss;
        c(k) = tr.history[std::size_t(k)].best_val;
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

  // 5. Summary.
  const auto& res_j = r.at("residual");
  if (!o.quiet || status != "ok") {
    std::string s = "pgnn fit: " + o.method + " on " + std::to_string(d.size()) + " samples of " + src + "\n  parameters:";
    for (std::size_t i = 0; i < names.size(); ++i) s += " " + names[i] + "=" + format_number(ff.zeta(Index(i)));
    s += "\n  " + std::string(on_test ? "test" : "training") + " samples: relative error " +
         format_number(100 * res_j.at("relative").as_number()) + " % (physical model: " +
         format_number(100 * pf.at("residual").at("relative").as_number()) + " %), rms " +
         format_number(res_j.at("rms").as_number()) + ", rms f_C " + format_number(r.at("rms_fc").as_number());
    if (trained) s += "\n  training: " + std::string(to_string(tr.stop)) + " after " + std::to_string(tr.iterations) + " iterations";
    s += "\n  wrote " + o.out + " and " + o.report;
    if (!o.plot_dir.empty()) s += " and figures in " + o.plot_dir;
    std::fprintf(stderr, "%s\n", s.c_str());
  }
  if (status == "interrupted") {
    std::fprintf(stderr, "pgnn fit: %s; report status \"interrupted\"\n", message.c_str());
    return kExitInterrupted;
  }
  if (status == "diverged") {
    std::fprintf(stderr, "pgnn fit: error: %s; the model file holds the best parameters before divergence\n",
                 message.c_str());
    return kExitDiverged;
  }
  return kExitOk;
}

// argv[1] == "fit".
inline int run_fit(int argc, char** argv) {
  FitOptions o;
  ArgParser p("pgnn fit", "Fits a feedforward (physical model, default PGNN or PGNN-OP) to a CSV log and writes the "
                          "model file and a JSON report.");
  add_fit_options(p, o);
  if (!p.parse(argc, argv, 2)) return kExitOk;
  finish_fit_options(p, o);
  o.command_line = join_args(argc, argv);
  const LoadedData d = load_data(o.data);
  if (o.model == "roll-axis") return fit_with<RollAxisModel<double>>(p, o, d);
  return fit_with<LinearAxisModel<double>>(p, o, d);
}

}  // namespace pgnn::cli
