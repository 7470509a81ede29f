// Held-out evaluation of the trainer's defaults on whole records it was not trained on: is the
// PGNN no worse than its physical model on a new trajectory, and better where the data hold an
// effect the physical model lacks?
//  kuka AXIS: examples/data/kuka_kr300 (or --data DIR), axis 1 or 2, linear-axis model (M, Fv, Fc,
//             offset). Both directions: train on record A, test on B, and train on B, test on A
//             (--direction AB|BA|both, default both).
//  emps:      examples/data/emps decimated by 10 (100 Hz), the linear-axis model; the held-out part is
//             the last 15 % of the record as one block (the EMPS example's split), training and
//             validation are the first 85 %.
//  synthetic: held-out whole records generated here (the linear axis of discovery/synthetic.hpp and
//             the roll-axis model), with and without an unmodelled effect (a position-dependent
//             cable force, configuration-dependent friction); the test record covers another
//             position range or other frequencies than the training record. Each seed draws new
//             records and a new initialisation.
// Validation (--validation): default: the library's default (make_split on the training record,
// SplitOptions{} with the test fraction given to training, i.e. what `pgnn fit --test-data` does);
// interleaved / block force that method; edges: the samples beyond the 5 % and 95 % quantiles of
// the training record's position validate (a candidate that scores extrapolation in q). The physical model is fitted on the
// training samples. Reported: the relative error ||u - f|| / ||u|| on the held-out record for the physical model, PGNN-OP (lambda
// --lambda) and the default PGNN (lambda 0); "no worse" counts the runs within 1 % (relative) of the physical model's error,
// "better" those at least 1 % below it. Evaluation: PgnnFeedforward::evaluate_faded with the network's share w faded
// outside the training envelope (network_share with FadeOptions: the library's default; --no-fade: w = 1, --fade-time,
// --envelope-margin change it): f = w (f_M(zeta) + f_C) + (1 - w) f_M(physical fit).
// Options: --seeds A B, --lambda L, --margin M (keep_physical's), --no-keep-physical, --hidden H,
// --weight-decay W, --eval-interval N, --min-iterations N (TrainOptions),
// --verbose (one line per run).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <string>
#include <vector>

#include <pgnn/discovery/synthetic.hpp>
#include <pgnn/fit/physical_fit.hpp>
#include <pgnn/fit/starting_fit.hpp>
#include <pgnn/io/csv.hpp>
#include <pgnn/metrics.hpp>
#include <pgnn/rows.hpp>
#include <pgnn/models/linear_axis_model.hpp>
#include <pgnn/models/roll_axis_model.hpp>
#include <pgnn/signal/butterworth.hpp>
#include <pgnn/train/trainer.hpp>

using namespace pgnn;

namespace {

struct Record {
  Motion<double> m;
  VectorX<double> u;
};

Record preprocess(std::vector<double> q, std::vector<double> u, double dt, double fc, int decimate, long edge) {
  const signal::SosFilter f = signal::butter_lowpass(4, fc, 1.0 / dt);
  const std::vector<double> qf = signal::filtfilt(f, q);
  const std::vector<double> qd = signal::central_difference(qf, dt), qdd = signal::second_difference(qf, dt);
  std::vector<double> Q, Qd, Qdd, U;
  for (std::size_t k = std::size_t(edge); k + std::size_t(edge) < qf.size(); k += std::size_t(decimate)) {
    Q.push_back(qf[k]);
    Qd.push_back(qd[k]);
    Qdd.push_back(qdd[k]);
    U.push_back(u[k]);
  }
  Record r;
  const Index n = Index(Q.size());
  r.m = Motion<double>{Eigen::Map<VectorX<double>>(Q.data(), n), Eigen::Map<VectorX<double>>(Qd.data(), n),
                       Eigen::Map<VectorX<double>>(Qdd.data(), n)};
  r.u = Eigen::Map<VectorX<double>>(U.data(), n);
  return r;
}

Record load(const std::string& path, const std::string& qcol, const std::string& ucol, const std::string& tcol, double gain,
            double fc, int decimate, long edge, double* Ts = nullptr) {
  const csv::Table t = csv::read_file(path);
  const double dt = csv::check_uniform_time(t.column(tcol), path, tcol, 0.01, t.header_line);
  if (Ts) *Ts = dt * decimate;
  std::vector<double> u = t.column(ucol);
  for (double& x : u) x *= gain;
  return preprocess(t.column(qcol), u, dt, fc, decimate, edge);
}

Record slice(const Record& r, Index from, Index to) {
  Record s;
  s.m = Motion<double>{r.m.q.segment(from, to - from), r.m.qd.segment(from, to - from), r.m.qdd.segment(from, to - from)};
  s.u = r.u.segment(from, to - from);
  return s;
}

struct Args {
  std::string what = "kuka", data, direction = "both", validation = "default";
  int axis = 1;
  std::uint64_t seed_from = 1, seed_to = 3;
  double lambda = 0.1, margin = TrainOptions<double>{}.physical_margin, weight_decay = 0;
  long eval_interval = 0, min_iterations = 0;
  bool keep_physical = true, fade = true, verbose = false;
  int hidden = 30;
  FadeOptions<double> fade_options{};
};

// One held-out case: a training record, a held-out record, the model and whether the data hold an
// effect the model lacks (unknown for real logs: -1).
struct Scenario {
  std::string name;
  Record train, test;
  double Ts = 0.01;
  int hidden_effect = -1;
};

Split training_split(const Args& a, const Motion<double>& m) {
  const Index n = m.size();
  if (a.validation == "edges") {
    std::vector<double> q(m.q.data(), m.q.data() + n);
    std::sort(q.begin(), q.end());
    const double lo = q[std::size_t(0.05 * double(n))], hi = q[std::size_t(0.95 * double(n))];
    Split s;
    for (Index k = 0; k < n; ++k) (m.q(k) < lo || m.q(k) > hi ? s.validation : s.train).push_back(k);
    return s;
  }
  SplitOptions so;
  so.train = SplitOptions{}.train + SplitOptions{}.test;  // the record's test share trains (a whole record is held out)
  so.validation = SplitOptions{}.validation;
  so.test = 0;
  if (a.validation == "interleaved") so.method = SplitMethod::interleaved;
  else if (a.validation == "block") so.method = SplitMethod::block;
  return make_split(n, so);
}

struct Tally {
  int runs = 0, no_worse = 0, better = 0, dropped = 0;
  double sum = 0;
};

struct Outcome {
  double physical = 0;
  Tally op, ls;
};

template <class Base>
Outcome run(const Args& a, const Scenario& sc, const AugmentedModel<Base>& model, const VectorX<double>& zeta_guess,
            std::uint64_t seed) {
  const Split split = training_split(a, sc.train.m);
  const Motion<double> mt = select_rows(sc.train.m, split.train);
  const PhysicalFit<double> pf = starting_fit(model, mt, select_rows(sc.train.u, split.train), zeta_guess);
  PgnnFeedforward<Base> phys;
  phys.model = model;
  phys.zeta = pf.zeta;
  auto test_error = [&](const PgnnFeedforward<Base>& ff) {
    if (!a.fade || !ff.has_network()) return relative_error(sc.test.u, ff.evaluate(sc.test.m).f);
    const VectorX<double> w = network_share(ff.envelope, sc.test.m, sc.Ts, a.fade_options);
    return relative_error(sc.test.u, ff.evaluate_faded(sc.test.m, w).f);
  };
  Outcome oc;
  oc.physical = test_error(phys);
  for (double lambda : {a.lambda, 0.0}) {
    PgnnFeedforward<Base> ff;
    ff.model = model;
    ff.zeta = pf.zeta;
    ff.sample_time = sc.Ts;
    TrainOptions<double> o;
    o.lambda = lambda;
    o.seed = seed;
    o.keep_physical = a.keep_physical;
    o.physical_margin = a.margin;
    o.weight_decay = a.weight_decay;
    o.eval_interval = a.eval_interval;
    o.min_iterations = a.min_iterations;
    o.hidden = {a.hidden, a.hidden};
    const TrainResult r = train_pgnn(ff, sc.train.m, sc.train.u, split, o);
    const double e = test_error(ff);
    Tally& t = lambda > 0 ? oc.op : oc.ls;
    ++t.runs;
    t.sum += e;
    t.no_worse += e <= 1.01 * oc.physical;
    t.better += e <= 0.99 * oc.physical;
    t.dropped += r.network_dropped;
    if (a.verbose)
      std::printf("  %s seed %llu %s: test %.4f (f_M alone %.4f, physical %.4f) best_iter %ld val %.5g/%.5g%s\n", sc.name.c_str(),
                  (unsigned long long)seed, lambda > 0 ? "pgnn-op" : "pgnn-ls", e,
                  relative_error(sc.test.u, ff.evaluate(sc.test.m).f_M), oc.physical, r.best_iteration, r.best_val,
                  r.physical_val, r.network_dropped ? " dropped" : "");
  }
  return oc;
}

// Synthetic records: a multi-sine excitation (discovery/synthetic.hpp) with its own seed, range
// and centre; u from the model's own truth plus the hidden effect plus AR(1) noise.
Motion<double> excitation(std::uint64_t seed, double range, double centre, Index n, double Ts, double speed = 1.0) {
  discovery::SyntheticOptions so;
  so.samples = n;
  so.Ts = Ts * speed;  // speed > 1: the same shapes traversed faster (higher frequency content)
  so.range = range;
  so.seed = seed;
  Motion<double> m = discovery::multisine_motion(so);
  m.q.array() += centre;
  m.qd *= speed;
  m.qdd *= speed * speed;
  return m;
}

template <class Base>
Record synth(const AugmentedModel<Base>& truth, const VectorX<double>& zeta, const std::vector<discovery::HiddenEffect>& hidden,
             const Motion<double>& m, double noise, std::uint64_t seed) {
  Record r;
  r.m = m;
  r.u = truth.evaluate(m, zeta) + discovery::hidden_contribution(hidden, m);
  SplitMix64 rng(seed ^ 0xABCDEF12345ull);
  double e = 0;
  for (Index k = 0; k < m.size(); ++k) {
    e = k == 0 ? noise * rng.normal() : 0.5 * e + noise * std::sqrt(0.75) * rng.normal();
    r.u(k) += e;
  }
  return r;
}

void print_header() {
  std::printf("%-22s %9s %9s %9s %12s %12s %8s\n", "scenario", "physical", "pgnn-op", "pgnn", "op no worse", "op better",
              "dropped");
}

void print_row(const std::string& name, const std::vector<Outcome>& v) {
  double ph = 0;
  Tally op, ls;
  for (const Outcome& o : v) {
    ph += o.physical;
    for (auto [t, s] : {std::pair<Tally*, const Tally*>{&op, &o.op}, {&ls, &o.ls}}) {
      t->runs += s->runs;
      t->sum += s->sum;
      t->no_worse += s->no_worse;
      t->better += s->better;
      t->dropped += s->dropped;
    }
  }
  const double n = double(v.size());
  std::printf("%-22s %9.4f %9.4f %9.4f %9d/%-2d %9d/%-2d %5d/%-2d\n", name.c_str(), ph / n, op.sum / op.runs, ls.sum / ls.runs,
              op.no_worse, op.runs, op.better, op.runs, op.dropped, op.runs);
  std::fflush(stdout);
}

int usage(const std::string& bad) {
  std::fprintf(stderr,
               "usage: heldout_records_eval (kuka AXIS | emps | synthetic) [--direction AB|BA|both] [--validation "
               "default|interleaved|block]\n"
               "       [--seeds A B] [--lambda L] [--margin M] [--no-keep-physical] [--weight-decay W] [--eval-interval N] "
               "[--min-iterations N] [--no-fade] [--fade-time S] [--envelope-margin F] [--hidden H] [--data DIR] [--verbose]; "
               "unknown '%s'\n",
               bad.c_str());
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  Args a;
  for (int i = 1; i < argc; ++i) {
    const std::string s = argv[i];
    auto next = [&]() -> std::string {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "%s needs a value\n", s.c_str());
        std::exit(2);
      }
      return argv[++i];
    };
    if (s == "kuka") {
      a.what = "kuka";
      a.axis = std::atoi(next().c_str());
    } else if (s == "emps" || s == "synthetic") a.what = s;
    else if (s == "--data") a.data = next();
    else if (s == "--direction") a.direction = next();
    else if (s == "--validation") a.validation = next();
    else if (s == "--seeds") {
      a.seed_from = std::strtoull(next().c_str(), nullptr, 10);
      a.seed_to = std::strtoull(next().c_str(), nullptr, 10);
    } else if (s == "--lambda") a.lambda = std::atof(next().c_str());
    else if (s == "--margin") a.margin = std::atof(next().c_str());
    else if (s == "--no-keep-physical") a.keep_physical = false;
    else if (s == "--weight-decay") a.weight_decay = std::atof(next().c_str());
    else if (s == "--eval-interval") a.eval_interval = std::atol(next().c_str());
    else if (s == "--min-iterations") a.min_iterations = std::atol(next().c_str());
    else if (s == "--no-fade") a.fade = false;
    else if (s == "--fade-time") a.fade_options.fade_time = std::atof(next().c_str());
    else if (s == "--envelope-margin") a.fade_options.envelope_margin = std::atof(next().c_str());
    else if (s == "--verbose") a.verbose = true;
    else if (s == "--hidden") a.hidden = std::atoi(next().c_str());
    else return usage(s);
  }
  if (a.direction != "AB" && a.direction != "BA" && a.direction != "both") return usage("--direction " + a.direction);
  if (a.validation != "default" && a.validation != "interleaved" && a.validation != "block" && a.validation != "edges")
    return usage("--validation " + a.validation);
  try {
    std::printf(
        "# %s, validation %s, seeds %llu-%llu, lambda %g, margin %g, keep_physical %d, fade %d (time %g s, envelope margin %g)\n",
        a.what.c_str(), a.validation.c_str(), (unsigned long long)a.seed_from, (unsigned long long)a.seed_to, a.lambda, a.margin,
        int(a.keep_physical), int(a.fade), a.fade_options.fade_time, a.fade_options.envelope_margin);
    print_header();
    if (a.what == "kuka" || a.what == "emps") {
      AugmentedModel<LinearAxisModeld> model;
      std::vector<Scenario> cases;
      if (a.what == "kuka") {
        const std::string dir = a.data.empty() ? "examples/data/kuka_kr300" : a.data;
        const std::string ax = std::to_string(a.axis);
        double Ts = 0;
        const Record A = load(dir + "/recording_A_axis" + ax + ".csv", "q_rad", "tau_motor_Nm", "time_s", 1.0, 20.0, 1, 10, &Ts);
        const Record B = load(dir + "/recording_B_axis" + ax + ".csv", "q_rad", "tau_motor_Nm", "time_s", 1.0, 20.0, 1, 10);
        if (a.direction != "BA") cases.push_back({"kuka" + ax + " A->B", A, B, Ts, -1});
        if (a.direction != "AB") cases.push_back({"kuka" + ax + " B->A", B, A, Ts, -1});
      } else {
        const std::string dir = a.data.empty() ? "examples/data/emps" : a.data;
        double Ts = 0;
        const Record r = load(dir + "/emps_train.csv", "q_meas", "u", "t", 35.15065188248547, 100.0, 10, 50, &Ts);
        const Index cut = Index(0.85 * double(r.m.size()));
        cases.push_back({"emps last 15 %", slice(r, 0, cut), slice(r, cut, r.m.size()), Ts, -1});
      }
      for (const Scenario& sc : cases) {
        std::vector<Outcome> v;
        for (std::uint64_t seed = a.seed_from; seed <= a.seed_to; ++seed)
          v.push_back(run(a, sc, model, VectorX<double>::Zero(model.num_params()), seed));
        print_row(sc.name, v);
      }
      return 0;
    }
    // Synthetic scenarios. Linear axis: M 2, Fv 1, Fc 0.3, offset 0.1 (discovery/synthetic.hpp);
    // roll axis: m 10, J_xx 2, d 2.5, y 0.022, z -0.013. The hidden effects have an RMS of 0.3 on
    // the training record; the noise std is 0.05.
    const double Ts = 0.01, noise = 0.05;
    const Index n = 2500;
    AugmentedModel<LinearAxisModeld> lin;
    VectorX<double> zlin(4);
    zlin << 2.0, 1.0, 0.3, 0.1;
    AugmentedModel<RollAxisModeld> roll;
    VectorX<double> zroll(5);
    zroll << 10, 2, 2.5, 0.022, -0.013;
    struct Spec {
      std::string name;
      bool roll;
      int effect;  // 0 none, 1 cable force (a hardening spring k1 q + k3 q^3), 2 configuration-dependent friction
      double train_centre, test_centre, test_speed;
    };
    const std::vector<Spec> specs = {
        {"lin none shift", false, 0, -0.4, 0.5, 1.0},  {"lin cable shift", false, 1, -0.4, 0.5, 1.0},
        {"lin cfric shift", false, 2, -0.4, 0.5, 1.0}, {"lin cable faster", false, 1, 0.0, 0.0, 1.6},
        {"roll none shift", true, 0, -0.3, 0.4, 1.0},  {"roll cfric shift", true, 2, -0.3, 0.4, 1.0},
    };
    for (const Spec& sp : specs) {
      std::vector<Outcome> v;
      for (std::uint64_t seed = a.seed_from; seed <= a.seed_to; ++seed) {
        const Motion<double> mtr = excitation(seed, 0.8, sp.train_centre, n, Ts);
        const Motion<double> mte = excitation(seed + 1000, 0.8, sp.test_centre, n, Ts, sp.test_speed);
        std::vector<discovery::HiddenEffect> hidden;
        if (sp.effect == 1) {
          hidden.push_back(
              discovery::scaled_effect(make_effect<double>(EffectKind::cubic_stiffness, {0.0, 0.0, 0.0}), {1.0, 2.0}, 0.3, mtr));
        } else if (sp.effect == 2) {
          hidden.push_back(discovery::scaled_effect(
              make_effect<double>(EffectKind::configuration_dependent_friction, {0.0, 1.0, 0.0}), {1.0}, 0.3, mtr));
        }
        Scenario sc;
        sc.name = sp.name;
        sc.Ts = Ts;
        sc.hidden_effect = sp.effect != 0;
        if (sp.roll) {
          sc.train = synth(roll, zroll, hidden, mtr, noise, seed);
          sc.test = synth(roll, zroll, hidden, mte, noise, seed + 1000);
          v.push_back(run(a, sc, roll, RollAxisModeld::initial_guess(), seed));
        } else {
          sc.train = synth(lin, zlin, hidden, mtr, noise, seed);
          sc.test = synth(lin, zlin, hidden, mte, noise, seed + 1000);
          v.push_back(run(a, sc, lin, VectorX<double>::Zero(4), seed));
        }
      }
      print_row(sp.name + (sp.effect ? " *" : ""), v);
    }
    std::printf("# *: the data hold an effect the physical model lacks (PGNN-OP should be better there)\n");
  } catch (const std::exception& e) {
    std::fprintf(stderr, "heldout_records_eval: %s\n", e.what());
    return 1;
  }
  return 0;
}
