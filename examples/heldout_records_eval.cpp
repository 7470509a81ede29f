// Held-out evaluation of the trainer's defaults on real logs: does the PGNN beat its physical
// model on a record it was not trained on?
//  kuka AXIS: examples/data/kuka_kr300 (or --data DIR), axis 1 or 2. Fit the linear-axis model
//             (M, Fv, Fc, offset) and train on record A (training: its first 85 %, validation: its
//             last 15 %); report the relative error ||tau - f|| / ||tau|| on record B.
//  emps:      examples/data/emps decimated by 10 (100 Hz); the library's default 80/10/10
//             interleaved split; report the relative error on the test samples.
// Preprocessing as the EMPS benchmark: 4th-order Butterworth filtfilt of q (cut-off --fc, Hz),
// central differences for qd and qdd, --edge samples dropped at each end.
// Options: --interleaved (kuka: validation interleaved with training in A), --seeds A B, --lambda L (PGNN-OP), --weight-decay W, --no-keep-physical,
// --margin M, --eval-interval N, --min-iterations N, --hidden H (width of both layers).
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include <pgnn/fit/physical_fit.hpp>
#include <pgnn/io/csv.hpp>
#include <pgnn/metrics.hpp>
#include <pgnn/rows.hpp>
#include <pgnn/models/linear_axis_model.hpp>
#include <pgnn/signal/butterworth.hpp>
#include <pgnn/train/trainer.hpp>

using namespace pgnn;
using Model = LinearAxisModeld;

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
            double fc, int decimate, long edge) {
  const csv::Table t = csv::read_file(path);
  const double dt = csv::check_uniform_time(t.column(tcol), path, tcol);
  std::vector<double> u = t.column(ucol);
  for (double& x : u) x *= gain;
  return preprocess(t.column(qcol), u, dt, fc, decimate, edge);
}

struct Args {
  std::string what = "kuka", data;
  int axis = 1;
  std::uint64_t seed_from = 1, seed_to = 3;
  double lambda = 0.1, weight_decay = 0, margin = TrainOptions<double>{}.physical_margin, fc = 0;
  bool keep_physical = true, interleaved = false;
  long eval_interval = 0, min_iterations = 0;
  int hidden = 30;
};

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
    } else if (s == "emps") a.what = "emps";
    else if (s == "--data") a.data = next();
    else if (s == "--seeds") {
      a.seed_from = std::strtoull(next().c_str(), nullptr, 10);
      a.seed_to = std::strtoull(next().c_str(), nullptr, 10);
    } else if (s == "--lambda") a.lambda = std::atof(next().c_str());
    else if (s == "--weight-decay") a.weight_decay = std::atof(next().c_str());
    else if (s == "--margin") a.margin = std::atof(next().c_str());
    else if (s == "--fc") a.fc = std::atof(next().c_str());
    else if (s == "--no-keep-physical") a.keep_physical = false;
    else if (s == "--interleaved") a.interleaved = true;
    else if (s == "--eval-interval") a.eval_interval = std::atol(next().c_str());
    else if (s == "--min-iterations") a.min_iterations = std::atol(next().c_str());
    else if (s == "--hidden") a.hidden = std::atoi(next().c_str());
    else {
      std::fprintf(stderr, "usage: heldout_records_eval (kuka AXIS | emps) [options]; unknown '%s'\n", s.c_str());
      return 2;
    }
  }
  try {
    Record train, test;
    Split split;
    if (a.what == "kuka") {
      const std::string dir = a.data.empty() ? "examples/data/kuka_kr300" : a.data;
      const double fc = a.fc > 0 ? a.fc : 20.0;
      const std::string ax = std::to_string(a.axis);
      train = load(dir + "/recording_A_axis" + ax + ".csv", "q_rad", "tau_motor_Nm", "time_s", 1.0, fc, 1, 10);
      test = load(dir + "/recording_B_axis" + ax + ".csv", "q_rad", "tau_motor_Nm", "time_s", 1.0, fc, 1, 10);
      const Index n = train.m.size(), cut = Index(0.85 * double(n)), guard = 5;
      if (a.interleaved) {  // validation interleaved with training across A (--interleaved)
        SplitOptions so;
        so.train = 0.85;
        so.validation = 0.15;
        so.test = 0;
        split = make_split(n, so);
      } else {
        for (Index k = 0; k < cut - guard; ++k) split.train.push_back(k);
        for (Index k = cut; k < n; ++k) split.validation.push_back(k);
      }
    } else {
      const std::string dir = a.data.empty() ? "examples/data/emps" : a.data;
      const double fc = a.fc > 0 ? a.fc : 100.0;
      train = load(dir + "/emps_train.csv", "q_meas", "u", "t", 35.15065188248547, fc, 10, 50);
      split = make_split(train.m.size(), SplitOptions{});
      test.m = select_rows(train.m, split.test);
      test.u = select_rows(train.u, split.test);
    }
    AugmentedModel<Model> model;
    const Motion<double> mt = select_rows(train.m, split.train);
    const PhysicalFit<double> pf = fit_physical(model, mt, select_rows(train.u, split.train), VectorX<double>::Zero(model.num_params()));
    PgnnFeedforward<Model> phys;
    phys.zeta = pf.zeta;
    // EMPS test samples are scattered: evaluate on the whole record and take them (effect-free model).
    auto test_error = [&](const PgnnFeedforward<Model>& ff) {
      if (a.what == "emps") {
        const auto out = ff.evaluate(train.m);
        return relative_error(select_rows(train.u, split.test), select_rows(out.f, split.test));
      }
      return relative_error(test.u, ff.evaluate(test.m).f);
    };
    std::printf("# %s%s: %ld training, %zu validation samples; test samples %ld; physical test error %.4f\n", a.what.c_str(),
                a.what == "kuka" ? (" axis " + std::to_string(a.axis)).c_str() : "", long(split.train.size()), split.validation.size(),
                long(test.u.size()), test_error(phys));
    std::printf("method lambda seed test_rel best_iter iterations physical_val best_val dropped\n");
    for (double lambda : {a.lambda, 0.0}) {
      for (std::uint64_t seed = a.seed_from; seed <= a.seed_to; ++seed) {
        PgnnFeedforward<Model> ff;
        ff.zeta = pf.zeta;
        TrainOptions<double> o;
        o.lambda = lambda;
        o.seed = seed;
        o.weight_decay = a.weight_decay;
        o.keep_physical = a.keep_physical;
        o.physical_margin = a.margin;
        o.eval_interval = a.eval_interval;
        o.min_iterations = a.min_iterations;
        o.hidden = {a.hidden, a.hidden};
        const TrainResult r = train_pgnn(ff, train.m, train.u, split, o);
        std::printf("%s %.3g %llu %.4f %ld %ld %.5g %.5g %d\n", lambda > 0 ? "pgnn-op" : "pgnn-ls", lambda, (unsigned long long)seed,
                    test_error(ff), r.best_iteration, r.iterations, r.physical_val, r.best_val, int(r.network_dropped));
        std::fflush(stdout);
      }
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "heldout_records_eval: %s\n", e.what());
    return 1;
  }
  return 0;
}
