// The roll-axis experiment of Kon et al., "Add-on physics-guided neural network feedforward
// control" (IFAC World Congress 2023), in simulation: `make demo` runs
//   roll_axis_experiment --out out/roll_axis
// and writes the tables, figures (PNG + CSV) and out/roll_axis/results.json.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <cerrno>
#include <map>
#include <memory>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include <unistd.h>

#include <pgnn/io/atomic_file.hpp>
#include <pgnn/io/json.hpp>
#include <pgnn/version.hpp>

#include "common/plot.hpp"
#include "common/roll_axis_experiment.hpp"

using namespace pgnn;
using namespace pgnn::experiment;

namespace {

using Clock = std::chrono::steady_clock;

struct Args {
  std::string out = "out/roll_axis";
  int seeds = 5;
  bool quick = false;
  bool select = false;
};

const char* kUsage =
    "usage: roll_axis_experiment [--out DIR] [--seeds N] [--quick] [--select] [--help]\n"
    "\n"
    "Reproduces, in simulation, the roll-axis experiment of Kon et al. (IFAC 2023): training data by\n"
    "feedback control (refined by ILC) on the training trajectory, the physical-model, default-PGNN and\n"
    "PGNN-OP feedforwards, the residual and tracking tables, complementarity, an anomaly monitor, and\n"
    "figures. Every figure is the median and min-max over the report seeds 1..N, on the test split and\n"
    "the evaluation trajectory; the hyper-parameters were chosen by --select on other seeds, the\n"
    "validation split and a selection trajectory.\n"
    "\n"
    "  --out DIR   output directory (default out/roll_axis): results.json, seeds.csv, figures\n"
    "  --seeds N   number of seeds (noise and initialisation), 1..100 (default 5)\n"
    "  --quick     one seed, for a smoke test (same as --seeds 1)\n"
    "  --select    run the hyper-parameter selection grid (warm-up x ILC trials x learning rate) on the\n"
    "              selection seeds and trajectory, print the table and the choice, write DIR/selection.txt\n"
    "  --help      this text\n";

[[noreturn]] void usage_error(const std::string& msg) {
  std::fprintf(stderr, "roll_axis_experiment: %s\n\n%s", msg.c_str(), kUsage);
  std::exit(2);
}

Args parse_args(int argc, char** argv) {
  Args a;
  bool seeds_given = false;
  for (int i = 1; i < argc; ++i) {
    const std::string s = argv[i];
    auto value = [&](const char* name) -> std::string {
      if (i + 1 >= argc) usage_error(std::string(name) + " needs a value");
      return argv[++i];
    };
    if (s == "--help" || s == "-h") {
      std::fputs(kUsage, stdout);
      std::exit(0);
    } else if (s == "--out") {
      a.out = value("--out");
      if (a.out.empty()) usage_error("--out needs a non-empty directory");
    } else if (s.rfind("--out=", 0) == 0) {
      a.out = s.substr(6);
      if (a.out.empty()) usage_error("--out needs a non-empty directory");
    } else if (s == "--seeds" || s.rfind("--seeds=", 0) == 0) {
      const std::string v = s == "--seeds" ? value("--seeds") : s.substr(8);
      char* end = nullptr;
      errno = 0;
      const long n = std::strtol(v.c_str(), &end, 10);
      if (v.empty() || *end != '\0' || errno != 0 || n < 1 || n > 100)
        usage_error("--seeds expects an integer in 1..100, got '" + v + "'");
      a.seeds = int(n);
      seeds_given = true;
    } else if (s == "--quick") {
      a.quick = true;
    } else if (s == "--select") {
      a.select = true;
    } else {
      usage_error("unknown argument '" + s + "'");
    }
  }
  if (a.select && (a.quick || seeds_given))
    usage_error("--select runs on the fixed selection seeds; it takes neither --seeds nor --quick");
  if (a.quick) {
    if (seeds_given && a.seeds != 1)
      usage_error("--quick runs one seed; it cannot be combined with --seeds " + std::to_string(a.seeds));
    a.seeds = 1;
  }
  return a;
}

double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

// ---- statistics over seeds -------------------------------------------------------------------
struct Stat {
  double median = 0, min = 0, max = 0;
};
Stat stat_of(std::vector<double> v) {
  Stat s;
  if (v.empty()) return s;
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  s.median = n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
  s.min = v.front();
  s.max = v.back();
  return s;
}

// Every figure of every seed, by key ("residual.pgnn_op.rms", ...), in insertion order.
struct Metrics {
  std::vector<std::string> keys;
  std::map<std::string, std::vector<double>> values;
  void add(const std::string& k, double v) {
    auto it = values.find(k);
    if (it == values.end()) {
      keys.push_back(k);
      values[k] = {v};
    } else {
      it->second.push_back(v);
    }
  }
  bool has(const std::string& k) const { return values.count(k) > 0; }
  Stat operator()(const std::string& k) const {
    auto it = values.find(k);
    return it == values.end() ? Stat{} : stat_of(it->second);
  }
};

std::string fmt(double v, int prec = 3) {
  char b[64];
  if (std::abs(v) >= 1e4 || (std::abs(v) < 1e-3 && v != 0)) std::snprintf(b, sizeof b, "%.*e", prec - 1, v);
  else std::snprintf(b, sizeof b, "%.*f", prec, v);
  return b;
}
// "0.123 [0.120-0.130]" or just "0.123" for one seed.
std::string cell(const Metrics& M, const std::string& k, int prec = 3) {
  const Stat s = M(k);
  if (M.values.at(k).size() == 1) return fmt(s.median, prec);
  return fmt(s.median, prec) + " [" + fmt(s.min, prec) + "-" + fmt(s.max, prec) + "]";
}
std::string pad(std::string s, std::size_t w) {
  if (s.size() < w) s += std::string(w - s.size(), ' ');
  return s;
}

// ---- progress ----------------------------------------------------------------------------------
ProgressCallback progress(const std::string& tag, bool tty) {
  auto last = std::make_shared<double>(-1.0);
  return [tag, tty, last](const ProgressInfo& p) {
    if (p.elapsed_s - *last < (tty ? 0.2 : 1.0)) return true;
    *last = p.elapsed_s;
    std::printf("%s    %s  iteration %6ld  train %.3e  validation %.3e  best %.3e  %5.1f s%s", tty ? "\r" : "", tag.c_str(),
                p.iteration, p.train_loss, p.val_loss, p.best_val, p.elapsed_s, tty ? "" : "\n");
    std::fflush(stdout);
    return true;
  };
}
void report_training(const std::string& tag, const TrainResult& r, bool tty) {
  std::printf("%s    %s  %ld iterations (best at %ld), %s, validation MSE %.3e, %.1f s%s\n", tty ? "\r" : "", tag.c_str(),
              r.iterations, r.best_iteration, to_string(r.stop), r.best_val, r.elapsed_s, tty ? "\x1b[K" : "");
  std::fflush(stdout);
}

// ---- per-seed figures for plotting (first seed only) ---------------------------------------------
struct FirstSeed {
  DataSet ds;
  Feedforward::Output phys, ls, op;
  TrainResult ls_train, op_train;
  Record track_fb, track_phys, track_op;
  Record coll_phys, coll_op;
  double thr_phys = 0, thr_op = 0;
  sim::TorquePulse<double> pulse;
  double ilc_uff_rms = 0;
};

std::vector<double> slice(const std::vector<double>& v, std::size_t a, std::size_t b) {
  b = std::min(b, v.size());
  a = std::min(a, b);
  return std::vector<double>(v.begin() + long(a), v.begin() + long(b));
}
std::vector<double> slice(const VectorX<double>& v, std::size_t a, std::size_t b) {
  return slice(std::vector<double>(v.data(), v.data() + v.size()), a, b);
}
std::vector<double> scaled(std::vector<double> v, double s) {
  for (double& x : v) x *= s;
  return v;
}
std::vector<double> times(std::size_t a, std::size_t b, double Ts) {
  std::vector<double> t;
  for (std::size_t k = a; k < b; ++k) t.push_back(double(k) * Ts);
  return t;
}

void make_figures(const std::string& dir, const FirstSeed& F, std::vector<std::string>& written) {
  const double Ts = F.ds.ref.Ts;
  const double rad2deg = 180.0 / 3.14159265358979323846;
  const std::size_t n = F.ds.ref.size();
  // A 12 s window of the data set around its middle (every split part appears in it).
  const std::size_t a = n > 6000 ? std::min(n - 6000, std::size_t(20.0 / Ts)) : 0, b = std::min(n, a + 6000);
  const std::vector<double> t = times(a, b, Ts);
  std::vector<plot::Result> results;
  {
    plot::Figure fig;
    fig.title = "Feedforward f versus the applied input û (training data set, seed 1)";
    plot::Panel& p = fig.add_panel("Input", "time [s]", "input [V]");
    p.add("û (applied input)", t, slice(F.ds.u, a, b)).color = 1;
    p.add("f physical model", t, slice(F.phys.f, a, b)).color = 2;
    p.add("f PGNN-OP", t, slice(F.op.f, a, b)).color = 3;
    plot::Panel& q = fig.add_panel("Residual ε = û − f", "time [s]", "ε [V]");
    q.add("physical model", t, slice(VectorX<double>(F.ds.u - F.phys.f), a, b)).color = 2;
    q.add("PGNN-OP", t, slice(VectorX<double>(F.ds.u - F.op.f), a, b)).color = 3;
    results.push_back(plot::render(dir, "feedforward_vs_input", fig));
  }
  {
    plot::Figure fig;
    fig.title = "Tracking error on the evaluation trajectory (seed 1)";
    const std::size_t m = F.track_fb.size();
    const std::vector<double> te = times(0, m, Ts);
    plot::Panel& p = fig.add_panel("All three controllers", "time [s]", "e [deg]");
    p.add("feedback only", te, scaled(F.track_fb.error, rad2deg)).color = 1;
    p.add("physical-model feedforward", te, scaled(F.track_phys.error, rad2deg)).color = 2;
    p.add("PGNN-OP feedforward", te, scaled(F.track_op.error, rad2deg)).color = 3;
    plot::Panel& q = fig.add_panel("With feedforward (zoom)", "time [s]", "e [deg]");
    q.add("physical-model feedforward", te, scaled(F.track_phys.error, rad2deg)).color = 2;
    q.add("PGNN-OP feedforward", te, scaled(F.track_op.error, rad2deg)).color = 3;
    plot::Panel& r = fig.add_panel("Reference", "time [s]", "θ_d [deg]");
    r.add("θ_d", te, scaled(F.track_fb.theta_d, rad2deg));
    results.push_back(plot::render(dir, "tracking_error", fig));
  }
  {
    plot::Figure fig;
    fig.title = "Physical-model and network components f = f_M + f_C (training data set, seed 1)";
    plot::Panel& p = fig.add_panel("Default PGNN (λ = 0)", "time [s]", "input [V]");
    p.add("f_M (physical part)", t, slice(F.ls.f_M, a, b)).color = 2;
    p.add("f_C (network part)", t, slice(F.ls.f_C, a, b)).color = 4;
    plot::Panel& q = fig.add_panel("PGNN-OP (λ = 0.1)", "time [s]", "input [V]");
    q.add("f_M (physical part)", t, slice(F.op.f_M, a, b)).color = 2;
    q.add("f_C (network part)", t, slice(F.op.f_C, a, b)).color = 4;
    results.push_back(plot::render(dir, "components", fig));
  }
  {
    plot::Figure fig;
    fig.title = "Training and validation loss (seed 1)";
    plot::Panel& p =
        fig.add_panel("Mean squared residual (train: J = J_{LS} + λR; validation: J_{LS})", "iteration", "loss [V^2]");
    p.logy = true;
    auto curve = [](const TrainResult& r, bool val) {
      std::vector<double> x, y;
      for (const auto& h : r.history) {
        x.push_back(double(h.iteration));
        y.push_back(val ? h.val_loss : h.train_loss);
      }
      return std::make_pair(x, y);
    };
    auto c1 = curve(F.ls_train, false), c2 = curve(F.ls_train, true), c3 = curve(F.op_train, false), c4 = curve(F.op_train, true);
    p.add("default PGNN train", c1.first, c1.second);
    p.add("default PGNN validation", c2.first, c2.second);
    p.add("PGNN-OP train", c3.first, c3.second);
    p.add("PGNN-OP validation", c4.first, c4.second);
    results.push_back(plot::render(dir, "loss_curves", fig));
  }
  {
    plot::Figure fig;
    fig.title = "Anomaly monitor: feedback contribution u_{fb} with a collision (seed 1)";
    const std::size_t k0 = std::size_t(std::max(0.0, F.pulse.t_start - 3.0) / Ts);
    const std::size_t k1 = std::min(F.coll_op.size(), std::size_t((F.pulse.t_start + 3.0) / Ts));
    const std::vector<double> tw = times(k0, k1, Ts);
    plot::Panel& p = fig.add_panel("Physical-model feedforward", "time [s]", "u_{fb} [V]");
    p.add("u_{fb}", tw, slice(F.coll_phys.u_fb, k0, k1));
    p.add("collision torque", tw, slice(F.coll_phys.tau_ext, k0, k1));
    p.hlines = {{"+threshold", F.thr_phys}, {"-threshold", -F.thr_phys}};
    plot::Panel& q = fig.add_panel("PGNN-OP feedforward", "time [s]", "u_{fb} [V]");
    q.add("u_{fb}", tw, slice(F.coll_op.u_fb, k0, k1));
    q.add("collision torque", tw, slice(F.coll_op.tau_ext, k0, k1));
    q.hlines = {{"+threshold", F.thr_op}, {"-threshold", -F.thr_op}};
    results.push_back(plot::render(dir, "anomaly_monitor", fig));
  }
  bool hinted = false;
  for (const auto& r : results) {
    written.push_back(r.csv);
    if (r.png) written.push_back(r.png_path);
    else if (!hinted) {
      std::printf("  figures: %s (CSV and gnuplot scripts written)\n", r.message.c_str());
      hinted = true;
    }
  }
}

json::Value norms_json(const Metrics& M, const std::string& prefix, bool with_fc) {
  json::Value o = json::Value::object();
  for (const char* k : {"ma", "rms", "inf"}) o[k] = M(prefix + "." + k).median;
  if (with_fc) o["rms_fc"] = M(prefix + ".rms_fc").median;
  return o;
}

// ---- the experiment's fixed inputs ---------------------------------------------------------------
// Which data serves what: training trajectory -> data set (train / validation / test split);
// evaluation trajectory -> tracking table and the collision run; monitor trajectory -> false alarms;
// selection trajectory -> --select only.
struct Setup {
  Config cfg;
  Plant plant;
  Trajectory train_ref, eval_ref, second_ref;
  sim::TorquePulse<double> pulse;
  std::vector<std::pair<std::string, double>> true_comb;
  bool tty = false;
  Clock::time_point t_start;

  Setup(const Config& c, bool is_tty)
      : cfg(c), plant(c.plant), train_ref(sim::make_training_trajectory(c.training_trajectory_seed)),
        eval_ref(sim::make_evaluation_trajectory(c.evaluation_trajectory_seed)),
        second_ref(sim::make_evaluation_trajectory(c.monitor_trajectory_seed)), pulse(make_collision(eval_ref, c)),
        true_comb(Base::combinations(true_zeta(c))), tty(is_tty), t_start(Clock::now()) {}
};

std::string seed_list(const std::vector<std::uint64_t>& s) {
  std::string o;
  for (std::size_t i = 0; i < s.size(); ++i) o += (i ? ", " : "") + std::to_string(s[i]);
  return o;
}

void print_header(const Setup& S, int seeds) {
  const Config& cfg = S.cfg;
  std::printf("pgnn %s: roll-axis PGNN feedforward experiment (Kon et al., IFAC 2023), %d seed%s\n", PGNN_VERSION_STRING, seeds,
              seeds == 1 ? "" : "s");
  std::printf("%s", S.plant.parameters().describe().c_str());
  std::printf("  PD: kp=%g V/rad kd=%g V s/rad, derivative of %s through a %g Hz filter; Ts=%g s\n", cfg.gains.kp, cfg.gains.kd,
              cfg.gains.derivative_of_error ? "the error" : "the measurement", cfg.gains.derivative_cutoff_hz, S.train_ref.Ts);
  std::printf("  training trajectory %.1f s (%zu samples), evaluation trajectory %.1f s; ILC: %d trials, Q %g Hz\n",
              S.train_ref.duration(), S.train_ref.size(), S.eval_ref.duration(), cfg.ilc_iterations, cfg.ilc_cutoff_hz);
  std::printf(
      "  networks 2x30 tanh, Adam lr %g, batch %ld, patience %d after %ld warm-up iterations; collision %.2f V for %.2f s at "
      "t=%.2f s\n",
      cfg.train.adam.learning_rate, long(cfg.train.batch_size), cfg.train.patience, cfg.train.min_iterations, S.pulse.amplitude,
      S.pulse.duration, S.pulse.t_start);
  std::printf(
      "  warm-up, ILC trials and learning rate were chosen by --select (selection seeds %s, validation split,\n"
      "  selection trajectory %llu); reported here: seeds 1..%d, test split, evaluation trajectory %llu\n\n",
      seed_list(cfg.selection_seeds).c_str(), (unsigned long long)cfg.selection_trajectory_seed, seeds,
      (unsigned long long)cfg.evaluation_trajectory_seed);
}

// ---- step 1: data generation ---------------------------------------------------------------------
DataSet generate_data(const Setup& S, int s, const std::string& tag, Metrics& M) {
  std::printf("%s data set: feedback control + ILC on the training trajectory...\n", tag.c_str());
  std::fflush(stdout);
  DataSet ds = make_dataset(S.plant, S.train_ref, S.cfg, std::uint64_t(s));
  std::printf("    tracking RMS per trial [deg]:");
  for (double r : ds.trial_rms_deg) std::printf(" %.4f", r);
  std::printf("\n");
  for (std::size_t i = 0; i < ds.trial_rms_deg.size(); ++i)
    M.add("dataset.trial" + std::to_string(i) + "_rms_deg", ds.trial_rms_deg[i]);
  return ds;
}

// ---- step 2: training of the three feedforwards ----------------------------------------------------
struct Feedforwards {
  Fitted fit;                        // the physical model (and the split, OP bases)
  Trained ls, op;                    // default PGNN (lambda = 0), PGNN-OP (lambda = 0.1)
  std::vector<Trained> op_variants;  // seed 1 only: PGNN-OP with the tangent subspace
  std::vector<std::string> op_variant_names;
};

Feedforwards train_feedforwards(const Setup& S, const DataSet& ds, int s) {
  Feedforwards f;
  f.fit = fit_physical_model(ds, S.cfg);
  std::printf("    physical fit: test RMS residual %.4f V (%d LM iterations)\n", f.fit.physical.residual.eps.rms,
              f.fit.fit.iterations);
  auto train = [&](const Variant& v) {
    const std::string vt = pad(v.name, 16);
    Trained t = train_variant(ds, f.fit, S.cfg, v, std::uint64_t(s), progress(vt, S.tty));
    report_training(vt, t.train, S.tty);
    return t;
  };
  f.ls = train({"pgnn_ls", 0.0, OpSubspace::regressor, false});
  f.op = train({"pgnn_op", 0.1, OpSubspace::regressor, false});
  if (s == 1) {
    f.op_variants.push_back(train({"pgnn_op_tangent", 0.1, OpSubspace::tangent, false}));
    f.op_variant_names.push_back("pgnn_op_tangent");
  }
  return f;
}

// Seed 1: cached vs exact OP gradient on every 16th sample (the exact gradient passes the network
// over all training samples at every step).
void compare_op_gradient(const Setup& S, const DataSet& ds, int s, Metrics& M) {
  const DataSet dd = decimate(ds, 16);
  const Fitted fd = fit_physical_model(dd, S.cfg);
  Config cd = S.cfg;
  cd.train.eval_interval = 100;  // an epoch is only ~10 steps here
  cd.train.max_iterations = 3000;
  for (const Variant& v : {Variant{"decimated_cached", 0.1, OpSubspace::regressor, false},
                           Variant{"decimated_exact", 0.1, OpSubspace::regressor, true}}) {
    const std::string vt = pad(v.name, 16);
    const Trained t = train_variant(dd, fd, cd, v, std::uint64_t(s), progress(vt, S.tty));
    report_training(vt, t.train, S.tty);
    const std::string p = "op_gradient." + v.name + ".";
    M.add(p + "rms", t.residual.eps.rms);
    M.add(p + "rms_fc", t.residual.rms_fc);
    M.add(p + "inside_regressor", t.residual.inside);
    M.add(p + "inside_tangent", t.residual.inside_tangent);
    M.add(p + "iterations", double(t.train.iterations));
    M.add(p + "seconds", t.train.elapsed_s);
    M.add(p + "physical_rms", fd.physical.residual.eps.rms);
  }
}

void add_norms(Metrics& M, const std::string& p, const Norms& n) {
  M.add(p + ".ma", n.ma);
  M.add(p + ".rms", n.rms);
  M.add(p + ".inf", n.inf);
}

// Residuals on the test split, identified zeta, complementarity, training cost.
void record_residuals(const Feedforwards& f, Metrics& M) {
  const std::vector<std::pair<std::string, const Trained*>> named = {
      {"physical_model", &f.fit.physical}, {"pgnn_ls", &f.ls}, {"pgnn_op", &f.op}};
  for (const auto& [name, t] : named) {
    const Residual& r = t->residual;
    M.add("residual." + name + ".ma", r.eps.ma);
    M.add("residual." + name + ".rms", r.eps.rms);
    M.add("residual." + name + ".inf", r.eps.inf);
    M.add("residual." + name + ".rms_fc", r.rms_fc);
    add_norms(M, "residual." + name + ".moving", r.moving);
    add_norms(M, "residual." + name + ".standstill", r.standstill);
    for (const auto& c : t->combinations) M.add("zeta." + name + "." + c.first, c.second);
    if (name != "physical_model") {
      M.add("complementarity." + name + ".inside_regressor", r.inside);
      M.add("complementarity." + name + ".inside_tangent", r.inside_tangent);
      M.add("training." + name + ".iterations", double(t->train.iterations));
      M.add("training." + name + ".seconds", t->train.elapsed_s);
    }
  }
  // Seed 1: PGNN-OP itself, then its variants, for the "OP variants" table.
  for (std::size_t i = 0; !f.op_variants.empty() && i <= f.op_variants.size(); ++i) {
    const Trained& t = i == 0 ? f.op : f.op_variants[i - 1];
    const std::string p = "op_variants." + (i == 0 ? std::string("pgnn_op") : f.op_variant_names[i - 1]);
    M.add(p + ".rms", t.residual.eps.rms);
    M.add(p + ".rms_fc", t.residual.rms_fc);
    M.add(p + ".inside_regressor", t.residual.inside);
    M.add(p + ".inside_tangent", t.residual.inside_tangent);
    M.add(p + ".iterations", double(t.train.iterations));
    M.add(p + ".seconds", t.train.elapsed_s);
    for (const auto& c : t.combinations) M.add(p + "." + c.first, c.second);
  }
}

// Oracle and floor: u_hat against the plant's exact inverse dynamics on the reference; the
// within-dwell spread of u_hat that no f(T) can follow; the feedback's share at standstill.
void record_oracle_and_floor(const Setup& S, const DataSet& ds, const Fitted& fit, Metrics& M) {
  const VectorX<double> fo = oracle_input(S.plant, ds.motion);
  const SplitNorms on = split_norms(ds.u - fo, ds.motion, fit.split.test);
  add_norms(M, "oracle.residual", on.all);
  add_norms(M, "oracle.residual.moving", on.moving);
  add_norms(M, "oracle.residual.standstill", on.standstill);
  const StandstillFloor fl = standstill_floor(ds.u, fo, ds.motion, fit.split.test);
  M.add("floor.standstill_fraction", on.standstill_fraction);
  M.add("floor.standstill_within_dwell_rms", fl.within_dwell_rms);
  M.add("floor.standstill_holding_force_rms", fl.between_dwell_rms);
  M.add("floor.residual_lower_bound_rms", fl.overall);
  const FeedbackAtRest fr = feedback_at_rest(ds.record, ds.motion, fit.split.test, S.cfg.gains);
  M.add("floor.u_fb_at_rest.rms", fr.u_fb_rms);
  M.add("floor.u_fb_at_rest.p_rms", fr.p_rms);
  M.add("floor.u_fb_at_rest.d_rms", fr.d_rms);
  M.add("floor.u_fb_at_rest.p_quantisation_noise_rms", fr.p_quantisation_rms);
  std::printf("    oracle (exact inverse dynamics of the reference): RMS(u_hat - f) %.4f V, moving %.4f, standstill %.4f\n",
              on.all.rms, on.moving.rms, on.standstill.rms);
}

// ---- step 3: closed-loop evaluation ----------------------------------------------------------------
struct ClosedLoop {
  Record fb, phys, op, ls, oracle;  // tracking runs on the evaluation trajectory
  Record coll_phys, coll_op;        // with the collision
  MonitorResult mon_phys, mon_op;
};

// Tracking on the evaluation trajectory (also the calibration runs of the monitor), then the anomaly
// monitor: the collision in one evaluation run (other noise), false alarms also on a second
// collision-free trajectory.
ClosedLoop evaluate_closed_loop(const Setup& S, const Feedforwards& f, int s, Metrics& M) {
  std::printf("    closed loop on the evaluation trajectory...\n");
  std::fflush(stdout);
  const Config& cfg = S.cfg;
  const std::uint64_t ns = 1000 + std::uint64_t(s);
  ClosedLoop c;
  c.fb = run_closed_loop(S.plant, S.eval_ref, nullptr, cfg, ns);
  c.phys = run_closed_loop(S.plant, S.eval_ref, &f.fit.physical.ff, cfg, ns);
  c.op = run_closed_loop(S.plant, S.eval_ref, &f.op.ff, cfg, ns);
  c.ls = run_closed_loop(S.plant, S.eval_ref, &f.ls.ff, cfg, ns);
  c.oracle = run_oracle_loop(S.plant, S.eval_ref, cfg, ns);
  for (const auto& [name, r] : std::vector<std::pair<std::string, const Record*>>{
           {"feedback", &c.fb}, {"physical_model", &c.phys}, {"pgnn_op", &c.op}, {"pgnn_ls", &c.ls}, {"oracle", &c.oracle}}) {
    const SplitNorms n = tracking_split_deg(*r, S.eval_ref);
    add_norms(M, "tracking." + name, n.all);
    add_norms(M, "tracking." + name + ".moving", n.moving);
    add_norms(M, "tracking." + name + ".standstill", n.standstill);
  }
  c.coll_phys = run_closed_loop(S.plant, S.eval_ref, &f.fit.physical.ff, cfg, ns + 5000, {S.pulse});
  c.coll_op = run_closed_loop(S.plant, S.eval_ref, &f.op.ff, cfg, ns + 5000, {S.pulse});
  const Record sph = run_closed_loop(S.plant, S.second_ref, &f.fit.physical.ff, cfg, ns + 9000);
  const Record sop = run_closed_loop(S.plant, S.second_ref, &f.op.ff, cfg, ns + 9000);
  const double Ts = S.eval_ref.Ts;
  c.mon_phys = evaluate_monitor(c.phys, c.coll_phys, sph, S.pulse, cfg, Ts);
  c.mon_op = evaluate_monitor(c.op, c.coll_op, sop, S.pulse, cfg, Ts);
  // The physical model's feedforward with PGNN-OP's (lower) threshold.
  const MonitorResult mph_low = evaluate_monitor(c.phys, c.coll_phys, sph, S.pulse, cfg, Ts, c.mon_op.threshold);
  for (const auto& [name, m] : std::vector<std::pair<std::string, const MonitorResult*>>{
           {"physical_model", &c.mon_phys}, {"pgnn_op", &c.mon_op}, {"physical_model_at_pgnn_op_threshold", &mph_low}}) {
    M.add("monitor." + name + ".threshold", m->threshold);
    M.add("monitor." + name + ".detected", m->detected ? 1.0 : 0.0);
    M.add("monitor." + name + ".delay_s", m->detected ? m->delay_s : NAN);
    M.add("monitor." + name + ".false_alarms", double(m->false_alarms));
    M.add("monitor." + name + ".peak_u_fb", m->peak_during);
  }
  return c;
}

FirstSeed first_seed_figures(const Setup& S, DataSet ds, const Feedforwards& f, ClosedLoop c) {
  FirstSeed F;
  F.phys = f.fit.physical.ff.evaluate(ds.motion);
  F.ls = f.ls.ff.evaluate(ds.motion);
  F.op = f.op.ff.evaluate(ds.motion);
  F.ds = std::move(ds);
  F.ls_train = f.ls.train;
  F.op_train = f.op.train;
  F.track_fb = std::move(c.fb);
  F.track_phys = std::move(c.phys);
  F.track_op = std::move(c.op);
  F.coll_phys = std::move(c.coll_phys);
  F.coll_op = std::move(c.coll_op);
  F.thr_phys = c.mon_phys.threshold;
  F.thr_op = c.mon_op.threshold;
  F.pulse = S.pulse;
  return F;
}

// Steps 1-3 for one seed; the first seed also keeps its signals for the figures.
void run_seed(const Setup& S, int s, int seeds, Metrics& M, FirstSeed& F) {
  const auto t_seed = Clock::now();
  const std::string tag = "[seed " + std::to_string(s) + "/" + std::to_string(seeds) + "]";
  DataSet ds = generate_data(S, s, tag, M);
  const Feedforwards f = train_feedforwards(S, ds, s);
  if (s == 1) compare_op_gradient(S, ds, s, M);
  record_residuals(f, M);
  record_oracle_and_floor(S, ds, f.fit, M);
  ClosedLoop c = evaluate_closed_loop(S, f, s, M);
  if (s == 1) F = first_seed_figures(S, std::move(ds), f, std::move(c));
  M.add("seconds_per_seed", seconds_since(t_seed));
  std::printf("    seed done in %.1f s (total %.1f s)\n\n", seconds_since(t_seed), seconds_since(S.t_start));
}

// ---- step 4: tables ------------------------------------------------------------------------------
struct Target {
  std::string name, value, goal;
  bool met;
};

std::vector<Target> compute_targets(const Metrics& M) {
  const double tr_rms = M("tracking.pgnn_op.rms").median / M("tracking.physical_model.rms").median;
  const double tr_ma = M("tracking.pgnn_op.ma").median / M("tracking.physical_model.ma").median;
  const double re_rms = M("residual.pgnn_op.rms").median / M("residual.physical_model.rms").median;
  const double fc_ratio = M("residual.pgnn_op.rms_fc").median / M("residual.pgnn_ls.rms_fc").median;
  const double eps_ratio = M("residual.pgnn_op.rms").median / M("residual.pgnn_ls.rms").median;
  const double inside = M("complementarity.pgnn_op.inside_regressor").median;
  return {
      {"tracking RMS(e): PGNN-OP / physical model", fmt(tr_rms, 3) + " (1/" + fmt(1 / tr_rms, 2) + ")", "<= 1/4", tr_rms <= 0.25},
      {"tracking MA(e): PGNN-OP / physical model", fmt(tr_ma, 3) + " (1/" + fmt(1 / tr_ma, 2) + ")", "<= 1/4.5",
       tr_ma <= 1 / 4.5},
      {"residual RMS(eps): PGNN-OP / physical model", fmt(re_rms, 3) + " (1/" + fmt(1 / re_rms, 2) + ")", "<= 1/6",
       re_rms <= 1.0 / 6},
      {"RMS(f_C): PGNN-OP / default PGNN", fmt(fc_ratio, 3), "<= 0.4", fc_ratio <= 0.4},
      {"RMS(eps): PGNN-OP / default PGNN", fmt(eps_ratio, 3), "<= 1.3", eps_ratio <= 1.3},
      {"||P_U1 f_C|| / ||f_C|| of PGNN-OP", fmt(inside, 3), "<= 0.1", inside <= 0.1},
  };
}

const std::map<std::string, std::string>& paper_residual() {
  static const std::map<std::string, std::string> m = {{"physical_model", "0.262 / 0.321 / 1.131 / 0"},
                                                       {"pgnn_op", "0.016 / 0.038 / 0.842 / 0.325"},
                                                       {"pgnn_ls", "0.020 / 0.046 / 0.711 / 1.410"}};
  return m;
}
const std::map<std::string, std::string>& paper_tracking() {
  static const std::map<std::string, std::string> m = {{"feedback", "0.402 / 0.522 / 1.401"},
                                                       {"physical_model", "0.095 / 0.117 / 0.279"},
                                                       {"pgnn_op", "0.020 / 0.029 / 0.269"},
                                                       {"pgnn_ls", "-"},
                                                       {"oracle", "-"}};
  return m;
}

std::string make_tables(const Setup& S, const Metrics& M, int seeds, const std::vector<Target>& targets) {
  const std::string spread = seeds > 1 ? "median [min-max] over " + std::to_string(seeds) + " seeds" : "1 seed";
  std::ostringstream T;
  T << "Table \"residual\" (paper's Table 2): eps = u_hat - f on the test split [V], " << spread << "\n";
  T << pad("", 16) << pad("MA", 24) << pad("RMS", 24) << pad("inf", 24) << pad("RMS(f_C)", 24)
    << "| paper MA / RMS / inf / RMS(f_C)\n";
  const auto& paper_res = paper_residual();
  const std::map<std::string, std::string> label = {{"physical_model", "physical model"},
                                                    {"pgnn_op", "PGNN-OP"},
                                                    {"pgnn_ls", "default PGNN"},
                                                    {"feedback", "feedback only"},
                                                    {"oracle", "oracle"}};
  for (const char* nm : {"physical_model", "pgnn_op", "pgnn_ls"}) {
    const std::string p = std::string("residual.") + nm;
    T << pad(label.at(nm), 16) << pad(cell(M, p + ".ma"), 24) << pad(cell(M, p + ".rms"), 24) << pad(cell(M, p + ".inf"), 24)
      << pad(cell(M, p + ".rms_fc"), 24) << "| " << paper_res.at(nm) << "\n";
  }
  T << "\nTable \"tracking\" (paper's Table 1): e = theta_d - theta_meas on the evaluation trajectory [deg], " << spread << "\n";
  T << pad("", 16) << pad("MA", 24) << pad("RMS", 24) << pad("inf", 24) << "| paper MA / RMS / inf\n";
  const auto& paper_tr = paper_tracking();
  for (const char* nm : {"feedback", "physical_model", "pgnn_op", "pgnn_ls", "oracle"}) {
    const std::string p = std::string("tracking.") + nm;
    const bool extra = std::string(nm) == "pgnn_ls" || std::string(nm) == "oracle";
    T << pad(label.at(nm) + (extra ? "*" : ""), 16) << pad(cell(M, p + ".ma", 4), 24) << pad(cell(M, p + ".rms", 4), 24)
      << pad(cell(M, p + ".inf", 4), 24) << "| " << paper_tr.at(nm) << "\n";
  }
  T << "  * extra rows, not in the paper's table;";
  T << " oracle = the plant's exact inverse dynamics (true rigid body, cable and friction) of the reference as feedforward\n";

  T << "\nMoving vs standstill (reference at rest: theta_d' = theta_d'' = 0; "
    << fmt(100 * M("floor.standstill_fraction").median, 1) << " % of the test split), " << spread << "\n";
  T << pad("RMS", 34) << pad("all", 24) << pad("moving", 24) << "standstill\n";
  for (const auto& [nm, lab] :
       std::vector<std::pair<std::string, std::string>>{{"physical_model", "residual [V]: physical model"},
                                                        {"pgnn_op", "residual [V]: PGNN-OP"},
                                                        {"pgnn_ls", "residual [V]: default PGNN"}}) {
    const std::string p = "residual." + nm;
    T << pad(lab, 34) << pad(cell(M, p + ".rms"), 24) << pad(cell(M, p + ".moving.rms"), 24) << cell(M, p + ".standstill.rms")
      << "\n";
  }
  T << pad("residual [V]: oracle", 34) << pad(cell(M, "oracle.residual.rms"), 24)
    << pad(cell(M, "oracle.residual.moving.rms"), 24) << cell(M, "oracle.residual.standstill.rms") << "\n";
  for (const auto& [nm, lab] :
       std::vector<std::pair<std::string, std::string>>{{"feedback", "tracking [deg]: feedback only"},
                                                        {"physical_model", "tracking [deg]: physical model"},
                                                        {"pgnn_op", "tracking [deg]: PGNN-OP"},
                                                        {"pgnn_ls", "tracking [deg]: default PGNN"},
                                                        {"oracle", "tracking [deg]: oracle"}}) {
    const std::string p = "tracking." + nm;
    T << pad(lab, 34) << pad(cell(M, p + ".rms", 4), 24) << pad(cell(M, p + ".moving.rms", 4), 24)
      << cell(M, p + ".standstill.rms", 4) << "\n";
  }
  T << "Floor at standstill (test split): within a dwell T = [theta_d, 0, 0, relay] is constant, so the spread of u_hat\n"
    << "  within each dwell stays in eps for any feedforward of the reference: " << cell(M, "floor.standstill_within_dwell_rms")
    << " V RMS over the at-rest samples,\n"
    << "  i.e. RMS(eps) >= " << cell(M, "floor.residual_lower_bound_rms")
    << " V over the whole test split. On top, the holding force"
    << " in the stiction band\n  (dwell mean of u_hat - oracle, set by the history of the ILC trials) is "
    << cell(M, "floor.standstill_holding_force_rms") << " V RMS and differs from dwell to dwell.\n"
    << "  Feedback share of u_hat at rest: u_fb " << cell(M, "floor.u_fb_at_rest.rms") << " V RMS = kp e "
    << cell(M, "floor.u_fb_at_rest.p_rms") << " (of it quantisation + noise "
    << cell(M, "floor.u_fb_at_rest.p_quantisation_noise_rms") << ") + derivative path " << cell(M, "floor.u_fb_at_rest.d_rms")
    << "\n";

  T << "\nComplementarity: identified combinations of zeta (" << spread << ")\n";
  T << pad("", 16) << pad("simulator", 12);
  for (const char* nm : {"physical_model", "pgnn_op", "pgnn_ls"}) T << pad(label.at(nm), 28);
  T << "\n";
  for (const auto& c : S.true_comb) {
    T << pad(c.first, 16) << pad(fmt(c.second, 4), 12);
    for (const char* nm : {"physical_model", "pgnn_op", "pgnn_ls"})
      T << pad(cell(M, std::string("zeta.") + nm + "." + c.first, 4), 28);
    T << "\n";
  }
  T << "  (the physical fit absorbs part of the unmodelled friction into d and of the cable into M)\n";
  T << "Part of f_C inside the physical subspace ||P_U1 f_C|| / ||f_C|| (training split):\n";
  for (const char* nm : {"pgnn_op", "pgnn_ls"}) {
    const std::string p = std::string("complementarity.") + nm;
    T << "  " << pad(label.at(nm), 14) << "regressor span X_zn0 " << pad(cell(M, p + ".inside_regressor"), 24)
      << "tangent span df_M/dzeta " << cell(M, p + ".inside_tangent") << "\n";
  }

  T << "\nOP variants (seed 1): subspace and gradient of the OP term\n";
  T << pad("", 34) << pad("RMS(eps) [V]", 14) << pad("RMS(f_C) [V]", 14) << pad("in X_zn0", 10) << pad("in tangent", 12)
    << pad("iterations", 12) << "time [s]\n";
  auto variant_row = [&](const std::string& title, const std::string& p, const std::string& rms, const std::string& fc,
                         const std::string& inr, const std::string& intg, const std::string& it, const std::string& sec) {
    T << pad(title, 34) << pad(fmt(M.values.at(p + rms)[0], 4), 14) << pad(fmt(M.values.at(p + fc)[0], 4), 14)
      << pad(fmt(M.values.at(p + inr)[0], 3), 10) << pad(fmt(M.values.at(p + intg)[0], 3), 12)
      << pad(std::to_string(long(M.values.at(p + it)[0])), 12) << fmt(M.values.at(p + sec)[0], 2) << "\n";
  };
  variant_row("regressor span, cached (default)", "", "residual.pgnn_op.rms", "residual.pgnn_op.rms_fc",
              "complementarity.pgnn_op.inside_regressor", "complementarity.pgnn_op.inside_tangent", "training.pgnn_op.iterations",
              "training.pgnn_op.seconds");
  variant_row("tangent span, cached", "op_variants.pgnn_op_tangent.", "rms", "rms_fc", "inside_regressor", "inside_tangent",
              "iterations", "seconds");
  T << "Cached vs exact OP gradient (seed 1, every 16th sample of the data set; physical model there: RMS(eps) "
    << fmt(M.values.at("op_gradient.decimated_cached.physical_rms")[0], 4) << " V)\n";
  variant_row("regressor span, cached", "op_gradient.decimated_cached.", "rms", "rms_fc", "inside_regressor", "inside_tangent",
              "iterations", "seconds");
  variant_row("regressor span, exact", "op_gradient.decimated_exact.", "rms", "rms_fc", "inside_regressor", "inside_tangent",
              "iterations", "seconds");

  T << "\nAnomaly monitor: |u_fb| > threshold, threshold = " << S.cfg.monitor_margin
    << " x max |u_fb| on a collision-free run; collision " << fmt(std::abs(S.pulse.amplitude), 2) << " V half-sine for "
    << fmt(S.pulse.duration, 2) << " s at t = " << fmt(S.pulse.t_start, 2) << " s; false alarms counted outside the collision"
    << " window and on a second collision-free trajectory (" << spread << ")\n";
  T << pad("", 38) << pad("threshold [V]", 26) << pad("detected", 12) << pad("delay [s]", 26) << "false alarms\n";
  for (const auto& [nm, lab] : std::vector<std::pair<std::string, std::string>>{
           {"physical_model", "physical-model feedforward"},
           {"pgnn_op", "PGNN-OP feedforward"},
           {"physical_model_at_pgnn_op_threshold", "physical model at PGNN-OP threshold"}}) {
    const std::string p = "monitor." + nm;
    const auto& det = M.values.at(p + ".detected");
    int nd = 0;
    for (double d : det) nd += d > 0.5;
    std::vector<double> delays;
    for (double d : M.values.at(p + ".delay_s"))
      if (std::isfinite(d)) delays.push_back(d);
    std::string delay = "-";
    if (!delays.empty()) {
      const Stat ds = stat_of(delays);
      delay = delays.size() == 1 ? fmt(ds.median, 3) : fmt(ds.median, 3) + " [" + fmt(ds.min, 3) + "-" + fmt(ds.max, 3) + "]";
    }
    T << pad(lab, 38) << pad(cell(M, p + ".threshold"), 26) << pad(std::to_string(nd) + "/" + std::to_string(det.size()), 12)
      << pad(delay, 26) << cell(M, p + ".false_alarms", 0) << "\n";
  }

  T << "\nTargets (on the medians):\n";
  for (const auto& t : targets)
    T << "  " << pad(t.name, 46) << pad(t.value, 20) << pad(t.goal, 10) << (t.met ? "met" : "MISSED") << "\n";
  T << "\nHyper-parameters (warm-up " << S.cfg.train.min_iterations << ", ILC trials " << S.cfg.ilc_iterations << ", Adam lr "
    << S.cfg.train.adam.learning_rate << ", batch " << S.cfg.train.batch_size << ") chosen by --select on seeds "
    << seed_list(S.cfg.selection_seeds)
    << ", the validation split and the selection trajectory; the figures above are on seeds 1.." << seeds
    << ", the test split and the evaluation trajectory, none used for a choice.\n";
  return T.str();
}

// ---- step 5: seeds.csv, tables.txt and results.json ------------------------------------------------
// Every figure of every seed.
void write_seeds_csv(const std::string& path, const Metrics& M, int seeds) {
  std::ostringstream os;
  os << "metric";
  for (int s = 1; s <= seeds; ++s) os << ",seed" << s;
  os << ",median,min,max\n";
  for (const auto& k : M.keys) {
    const auto& v = M.values.at(k);
    os << k;
    for (int s = 0; s < seeds; ++s)
      os << "," << (std::size_t(s) < v.size() && std::isfinite(v[std::size_t(s)]) ? fmt(v[std::size_t(s)], 6) : "");
    std::vector<double> fin;
    for (double x : v)
      if (std::isfinite(x)) fin.push_back(x);
    const Stat st = stat_of(fin);
    os << "," << (fin.empty() ? "" : fmt(st.median, 6)) << "," << (fin.empty() ? "" : fmt(st.min, 6)) << ","
       << (fin.empty() ? "" : fmt(st.max, 6)) << "\n";
  }
  write_file_atomic(path, os.str());
}

json::Value results_json(const Setup& S, const Metrics& M, int seeds, const std::vector<Target>& targets) {
  const Config& cfg = S.cfg;
  json::Value root = json::Value::object();
  root["residual"]["physical_model"] = norms_json(M, "residual.physical_model", true);
  root["residual"]["pgnn_op"] = norms_json(M, "residual.pgnn_op", true);
  root["residual"]["pgnn_ls"] = norms_json(M, "residual.pgnn_ls", true);
  root["tracking"]["feedback"] = norms_json(M, "tracking.feedback", false);
  root["tracking"]["physical_model"] = norms_json(M, "tracking.physical_model", false);
  root["tracking"]["pgnn_op"] = norms_json(M, "tracking.pgnn_op", false);
  root["seeds"] = seeds;
  // Extras.
  root["units"]["residual"] = "V";
  root["units"]["tracking"] = "deg";
  root["tracking_pgnn_ls"] = norms_json(M, "tracking.pgnn_ls", false);
  // Moving vs standstill (reference at rest), the oracle (exact inverse dynamics of the reference)
  // and the standstill floor; medians over the seeds.
  for (const char* nm : {"physical_model", "pgnn_op", "pgnn_ls"}) {
    root["residual_split"][nm]["moving"] = norms_json(M, std::string("residual.") + nm + ".moving", false);
    root["residual_split"][nm]["standstill"] = norms_json(M, std::string("residual.") + nm + ".standstill", false);
  }
  for (const char* nm : {"feedback", "physical_model", "pgnn_op", "pgnn_ls", "oracle"}) {
    root["tracking_split"][nm]["moving"] = norms_json(M, std::string("tracking.") + nm + ".moving", false);
    root["tracking_split"][nm]["standstill"] = norms_json(M, std::string("tracking.") + nm + ".standstill", false);
  }
  root["oracle"]["residual"] = norms_json(M, "oracle.residual", false);
  root["oracle"]["residual"]["moving"] = norms_json(M, "oracle.residual.moving", false);
  root["oracle"]["residual"]["standstill"] = norms_json(M, "oracle.residual.standstill", false);
  root["oracle"]["tracking"] = norms_json(M, "tracking.oracle", false);
  root["oracle"]["tracking"]["moving"] = norms_json(M, "tracking.oracle.moving", false);
  root["oracle"]["tracking"]["standstill"] = norms_json(M, "tracking.oracle.standstill", false);
  for (const char* k :
       {"standstill_fraction", "standstill_within_dwell_rms", "standstill_holding_force_rms", "residual_lower_bound_rms",
        "u_fb_at_rest.rms", "u_fb_at_rest.p_rms", "u_fb_at_rest.d_rms", "u_fb_at_rest.p_quantisation_noise_rms"})
    root["floor"][k] = M(std::string("floor.") + k).median;
  json::Value& sp = root["spread"];
  for (const auto& k : M.keys) {
    std::vector<double> fin;
    for (double x : M.values.at(k))
      if (std::isfinite(x)) fin.push_back(x);
    if (fin.empty()) continue;
    const Stat st = stat_of(fin);
    json::Value e = json::Value::object();
    e["median"] = st.median;
    e["min"] = st.min;
    e["max"] = st.max;
    json::Value all = json::Value::array();
    for (double x : fin) all.push_back(x);
    e["values"] = std::move(all);
    sp[k] = std::move(e);
  }
  json::Value& zt = root["zeta_true"];
  for (const auto& c : S.true_comb) zt[c.first] = c.second;
  json::Value& tg = root["targets"];
  for (const auto& t : targets) {
    json::Value e = json::Value::object();
    e["value"] = t.value;
    e["goal"] = t.goal;
    e["met"] = t.met;
    tg[t.name] = std::move(e);
  }
  for (const auto& [k, v] : paper_residual()) root["paper"]["residual"][k] = v;
  for (const char* k : {"feedback", "physical_model", "pgnn_op"}) root["paper"]["tracking"][k] = paper_tracking().at(k);
  json::Value& cf = root["config"];
  cf["kp"] = cfg.gains.kp;
  cf["kd"] = cfg.gains.kd;
  cf["derivative_cutoff_hz"] = cfg.gains.derivative_cutoff_hz;
  cf["derivative_of_error"] = cfg.gains.derivative_of_error;
  cf["min_iterations"] = cfg.train.min_iterations;
  cf["ilc_iterations"] = cfg.ilc_iterations;
  cf["ilc_cutoff_hz"] = cfg.ilc_cutoff_hz;
  cf["learning_rate"] = cfg.train.adam.learning_rate;
  cf["batch_size"] = long(cfg.train.batch_size);
  cf["patience"] = cfg.train.patience;
  cf["collision_amplitude_v"] = S.pulse.amplitude;
  cf["collision_duration_s"] = S.pulse.duration;
  cf["collision_time_s"] = S.pulse.t_start;
  cf["monitor_margin"] = cfg.monitor_margin;
  // Which data chose the hyper-parameters and which data the figures are on.
  json::Value& dp = cf["data_use"];
  dp["chosen_by"] = "roll_axis_experiment --select";
  dp["chosen_hyperparameters"] = "min_iterations, ilc_iterations, learning_rate (batch_size fixed)";
  json::Value sel = json::Value::array();
  for (auto s : cfg.selection_seeds) sel.push_back(double(s));
  dp["selection_seeds"] = std::move(sel);
  dp["selection_data"] = "validation split of the training data set; selection trajectory";
  dp["selection_trajectory"] = "sim::make_selection_trajectory(" + std::to_string(cfg.selection_trajectory_seed) + ")";
  dp["report_seeds"] = "1.." + std::to_string(seeds);
  dp["report_data"] =
      "test split of the training data set; evaluation trajectory (tracking, collision); monitor trajectory (false alarms)";
  dp["training_trajectory"] = "sim::make_training_trajectory(" + std::to_string(cfg.training_trajectory_seed) + ")";
  dp["evaluation_trajectory"] = "sim::make_evaluation_trajectory(" + std::to_string(cfg.evaluation_trajectory_seed) + ")";
  dp["monitor_trajectory"] = "sim::make_evaluation_trajectory(" + std::to_string(cfg.monitor_trajectory_seed) + ")";
  root["version"] = PGNN_VERSION_STRING;
  root["wall_time_s"] = seconds_since(S.t_start);
  return root;
}

// ---- the demo: steps 1-3 per seed, then tables, figures, files --------------------------------------
int run_demo(const Args& args) {
  make_directories(args.out);
  const Setup S(Config{}, ::isatty(STDOUT_FILENO) != 0);
  print_header(S, args.seeds);
  Metrics M;
  FirstSeed F;
  for (int s = 1; s <= args.seeds; ++s) run_seed(S, s, args.seeds, M, F);

  const std::vector<Target> targets = compute_targets(M);
  const std::string tables = make_tables(S, M, args.seeds, targets);
  std::printf("%s", tables.c_str());
  std::fflush(stdout);

  std::vector<std::string> written;
  make_figures(args.out, F, written);  // step 6
  write_seeds_csv(args.out + "/seeds.csv", M, args.seeds);
  written.push_back(args.out + "/seeds.csv");
  write_file_atomic(args.out + "/tables.txt", tables);
  written.push_back(args.out + "/tables.txt");
  json::write_file(args.out + "/results.json", results_json(S, M, args.seeds, targets));
  written.push_back(args.out + "/results.json");

  std::printf("\nwrote:");
  for (const auto& w : written) std::printf(" %s", w.c_str());
  std::printf("\ntotal wall time %.1f s\n", seconds_since(S.t_start));
  return 0;
}

// ---- --select: the hyper-parameter grid on selection data only -------------------------------------
// PGNN-OP on the data set of each selection seed, scored by its validation residual and by its
// tracking on the selection trajectory; neither the test split, the evaluation trajectory nor a
// report seed is touched. The chosen values are then fixed in Config.
int run_selection(const Args& args) {
  make_directories(args.out);
  const Config base;
  const Plant plant(base.plant);
  const Trajectory train_ref = sim::make_training_trajectory(base.training_trajectory_seed);
  const Trajectory sel_ref = sim::make_selection_trajectory(base.selection_trajectory_seed);
  const std::vector<long> warmups = {0, 2000, 8000};
  const std::vector<int> ilc_trials = {4, 8};
  const std::vector<double> rates = {1e-3, 3e-3};
  const auto t0 = Clock::now();
  std::printf(
      "pgnn %s: roll-axis hyper-parameter selection: warm-up {0, 2000, 8000} x ILC trials {4, 8} x Adam lr {1e-3, 3e-3},\n"
      "batch %ld; PGNN-OP (lambda 0.1) on selection seeds %s; validation split of the training data set and selection\n"
      "trajectory %llu (%.1f s). Rule: lowest mean tracking RMS on the selection trajectory; among the rows within 5 %% of\n"
      "it, the lowest mean validation RMS.\n\n",
      PGNN_VERSION_STRING, long(base.train.batch_size), seed_list(base.selection_seeds).c_str(),
      (unsigned long long)base.selection_trajectory_seed, sel_ref.duration());
  std::vector<SelectionRow> rows;
  for (int ilc : ilc_trials)
    for (long w : warmups)
      for (double lr : rates) {
        SelectionRow r;
        r.warmup = w;
        r.ilc_trials = ilc;
        r.learning_rate = lr;
        rows.push_back(r);
      }
  std::map<std::pair<int, std::uint64_t>, double> phys_track;
  for (std::uint64_t seed : base.selection_seeds) {
    for (int ilc : ilc_trials) {
      Config c = base;
      c.ilc_iterations = ilc;
      const DataSet ds = make_dataset(plant, train_ref, c, seed);
      const Fitted fit = fit_physical_model(ds, c);
      const std::uint64_t ns = 1000 + seed;
      phys_track[{ilc, seed}] = tracking_norms_deg(run_closed_loop(plant, sel_ref, &fit.physical.ff, c, ns)).rms;
      for (SelectionRow& r : rows) {
        if (r.ilc_trials != ilc) continue;
        c.train.min_iterations = r.warmup;
        c.train.adam.learning_rate = r.learning_rate;
        const Trained t = train_variant(ds, fit, c, Variant{"pgnn_op", 0.1, OpSubspace::regressor, false}, seed);
        r.val_rms.push_back(validation_rms(t.ff, ds, fit));
        r.track_rms_deg.push_back(tracking_norms_deg(run_closed_loop(plant, sel_ref, &t.ff, c, ns)).rms);
        r.best_iteration.push_back(t.train.best_iteration);
        std::printf(
            "  seed %llu  ILC %d  warm-up %5ld  lr %.0e: validation RMS %.4f V, selection tracking RMS %.4f deg, best iteration "
            "%ld (%.1f s)\n",
            (unsigned long long)seed, ilc, r.warmup, r.learning_rate, r.val_rms.back(), r.track_rms_deg.back(),
            t.train.best_iteration, seconds_since(t0));
        std::fflush(stdout);
      }
    }
  }
  const std::size_t pick = choose_row(rows);
  std::ostringstream T;
  T << "Selection grid (PGNN-OP; seeds " << seed_list(base.selection_seeds) << "; per seed, then mean)\n";
  T << pad("warm-up", 9) << pad("ILC", 5) << pad("lr", 8) << pad("validation RMS [V]", 28)
    << pad("selection tracking RMS [deg]", 34) << "best iteration\n";
  for (std::size_t i = 0; i < rows.size(); ++i) {
    const SelectionRow& r = rows[i];
    auto per_seed = [](const std::vector<double>& v, int prec) {
      std::string o;
      for (double x : v) o += fmt(x, prec) + " ";
      return o + "| " + fmt(mean_of(v), prec);
    };
    std::string its;
    for (long b : r.best_iteration) its += std::to_string(b) + " ";
    char lr[16];
    std::snprintf(lr, sizeof lr, "%.0e", r.learning_rate);
    const bool current = r.warmup == base.train.min_iterations && r.ilc_trials == base.ilc_iterations &&
                         r.learning_rate == base.train.adam.learning_rate;
    T << pad(std::to_string(r.warmup), 9) << pad(std::to_string(r.ilc_trials), 5) << pad(lr, 8) << pad(per_seed(r.val_rms, 4), 28)
      << pad(per_seed(r.track_rms_deg, 5), 34) << pad(its, 16) << (i == pick ? "<- chosen " : "")
      << (current ? "(current default)" : "") << "\n";
  }
  T << "Physical model on the selection trajectory, tracking RMS [deg]:";
  for (const auto& [k, v] : phys_track) T << "  ILC " << k.first << " seed " << k.second << ": " << fmt(v, 4);
  T << "\nChosen: warm-up " << rows[pick].warmup << ", ILC trials " << rows[pick].ilc_trials << ", Adam lr "
    << rows[pick].learning_rate << ", batch " << base.train.batch_size << "\n";
  std::printf("\n%s", T.str().c_str());
  write_file_atomic(args.out + "/selection.txt", T.str());
  std::printf("wrote %s/selection.txt; total wall time %.1f s\n", args.out.c_str(), seconds_since(t0));
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  const Args args = parse_args(argc, argv);
  try {
    return args.select ? run_selection(args) : run_demo(args);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "roll_axis_experiment: error: %s\n", e.what());
    return 1;
  }
}
