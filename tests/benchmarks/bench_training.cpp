// Training throughput of pgnn on a 50,000-sample roll-axis record (80/10/10 interleaved split):
//  1. Adam minibatch steps per second at batch 256 (PgnnObjective::gradient + Adam, as in
//     train_pgnn) for lambda = 0, lambda = 0.1 with the cached OP estimator (default) and
//     lambda = 0.1 with the exact OP term (recomputed over all N training samples every step);
//     the OP cost ratio cached / plain.
//  2. Wall time of train_pgnn from start to early stop (default options: 4-30-30-1, batch 256,
//     Adam lr 1e-3, one validation per epoch, patience 5) for lambda = 0 and 0.1, with the final
//     validation loss and test residual RMS.
//  3. --quality: the same training with the exact OP term, and the quality figures of both
//     (test residual RMS, RMS(f_C), ||P_U1 f_C|| / ||f_C||): the cached estimator must match it.
// The cached OP step timing includes the estimator's stale correction and the amortised exact
// cache refreshes of its schedule (none by default); the exact refresh time is printed.
// Cached OP estimator variants (TrainOptions::op_correction, op_refresh_interval):
// --correction=none|sample|pass, --refresh=K (every K iterations; -1: every validation, the former
// default). --only-cached: no lambda = 0 training; --no-cached: no cached lambda = 0.1 training (with
// --quality: the exact run alone); --seed=S: the seed of the lambda = 0.1 trainings.
// Flags: --json (JSON lines), --n=N samples, --dump=DIR (writes the training problem for
// compare_pytorch.py: standardised inputs, targets, U1, zeta0, zscale, free directions, initial
// weights), --no-train (steps only), --no-exact (skip the exact-OP step timing). PGNN_BENCH_SMOKE=1: 5,000 samples, few steps,
// 300 iterations.
// --seeds=K (default 1: nothing extra): also the lambda = 0 train-to-early-stop for seeds 1..K
// (TrainOptions::seed sets the Glorot initial weights and the minibatch shuffle), per seed and as
// median and min-max of seconds, iterations and validation loss; with --dump also
// params0_s<seed>.bin (the initial weights of that seed) and final_s<seed>.bin (the best network
// weights followed by the trained zeta, for compare_pytorch.py to recompute the validation loss).
// --seeds-only: only the set-up, --dump and the seed runs (no step timings, no default runs).
// Google Benchmark flags (--benchmark_*) are accepted and ignored.
// Eigen's GEMV inlines AVX-512 intrinsics on which GCC 12 reports a false (maybe-)uninitialized
// use (GCC PR 105593, see pgnn/nn/tanh.hpp); it is reported at the point of instantiation.
#include <pgnn/detail/gcc_diagnostics.hpp>
PGNN_GCC_PR105593_FILE
#include "roll_axis_record.hpp"

#include <pgnn/train/trainer.hpp>

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <fstream>
#include <string>
#include <vector>

namespace {

using namespace pgnn;
using Clock = std::chrono::steady_clock;
using Model = RollAxisModeld;

struct Problem {
  bench::Record rec;
  Split split;
  AugmentedModel<Model> model = bench::roll_axis_model();
  VectorX<double> zeta0, zscale;
  MatrixX<double> T, nullD;
  Standardizer<double> standardizer;
  OpBasis<double> basis;
};

// The trainer's preparation (trainer.hpp), repeated here to drive PgnnObjective directly.
Problem make_problem(Index n) {
  Problem P;
  P.rec = bench::roll_axis_record(n);
  P.split = make_split(n, SplitOptions{});
  const Motion<double> mt = select_rows(P.rec.m, P.split.train);
  P.zeta0 = fit_physical(P.model, mt, select_rows(P.rec.u, P.split.train), bench::initial_zeta()).zeta;
  const MatrixX<double> Traw = physics_guided_input(P.rec.m);
  MatrixX<double> Ttr(Traw.rows(), Index(P.split.train.size()));
  for (std::size_t k = 0; k < P.split.train.size(); ++k) Ttr.col(Index(k)) = Traw.col(P.split.train[k]);
  P.standardizer = Standardizer<double>::fit(Ttr);
  P.T = P.standardizer.apply(Traw);
  const MatrixX<double> J = P.model.jacobian(mt, P.zeta0);
  const double urms = std::sqrt(P.rec.u.squaredNorm() / double(n));
  P.zscale.resize(J.cols());
  for (Index i = 0; i < J.cols(); ++i) {
    const double c = std::sqrt(J.col(i).squaredNorm() / double(J.rows()));
    P.zscale(i) = c > 0 ? urms / c : 0;
  }
  const auto ident =
      analyze_identifiability<double>(J, P.model.parameter_names(), std::vector<bool>(std::size_t(J.cols()), false));
  if (ident.nullity() > 0) {
    MatrixX<double> N = ident.null_space;
    for (Index i = 0; i < N.rows(); ++i) N.row(i) *= P.zscale(i) > 0 ? 1 / P.zscale(i) : 0;
    Eigen::HouseholderQR<MatrixX<double>> qr(N);
    P.nullD = MatrixX<double>::Identity(N.rows(), N.cols());
    P.nullD.applyOnTheLeft(qr.householderQ());
  }
  P.basis = OpBasis<double>::from_columns(P.model.regressor(mt, P.zeta0.tail(2)));
  return P;
}

// The cached OP estimator's options (--correction=none|sample|pass, --refresh=K; defaults: the
// library's), used by the step timing and the training runs.
TrainOptions<double> g_op{};

// Median seconds per Adam step over `reps` runs of `steps` steps. The cached OP estimator's steps
// include its stale correction and the amortised exact refreshes of its cache on the training
// schedule (every g_op.op_refresh_interval steps; < 0: once per epoch, at the validation evaluation).
double step_time(const Problem& P, double lambda, bool exact, long steps, int reps, double* refresh_s = nullptr) {
  Mlp<double> net(kPhysicsGuidedInputs, {30, 30});
  net.init_glorot(1);
  PgnnObjective<Model> obj(P.model, P.rec.m, P.rec.u, P.T, P.split.train, net, P.zeta0, P.zscale, lambda,
                           lambda > 0 ? &P.basis : nullptr, true);
  VectorX<double> theta = obj.initial_theta(net), grad;
  Adam<double> adam(theta.size(), AdamOptions<double>{});
  SplitMix64 rng(5);
  std::vector<Index> perm = obj.all_positions(), batch(256);
  std::size_t cursor = perm.size();
  obj.refresh_cache(theta);
  const Index ntr = obj.samples(), B = Index(batch.size());
  const long epoch = long((ntr + B - 1) / B);
  const bool cached = lambda > 0 && !exact;
  const long refresh = !cached ? 0 : g_op.op_refresh_interval < 0 ? epoch : g_op.op_refresh_interval;
  long it = 0;
  auto one = [&] {
    for (auto& b : batch) {
      if (cursor >= perm.size()) {
        rng.shuffle(perm);
        cursor = 0;
      }
      b = perm[cursor++];
    }
    if (cached && g_op.op_correction != OpStaleCorrection::none) {  // as train_pgnn
      const Index R =
          g_op.op_correction == OpStaleCorrection::sample ? ntr : std::max<Index>(B, Index(perm.size()) - Index(cursor) + B);
      obj.set_stale_weight(double(std::min<Index>(R, ntr)) / double(B));
    }
    obj.gradient(theta, batch, grad, exact);
    theta += adam.step(grad);
    if (refresh > 0 && ++it % refresh == 0) obj.refresh_cache(theta);
  };
  for (long i = 0; i < std::max<long>(2, steps / 10); ++i) one();  // warm-up
  std::vector<double> t;
  for (int r = 0; r < reps; ++r) {
    const auto t0 = Clock::now();
    for (long i = 0; i < steps; ++i) one();
    t.push_back(std::chrono::duration<double>(Clock::now() - t0).count() / double(steps));
  }
  std::sort(t.begin(), t.end());
  if (cached && refresh_s) {  // one exact refresh of the cache (all N outputs), median of 5
    std::vector<double> r;
    for (int i = 0; i < 5; ++i) {
      const auto t0 = Clock::now();
      obj.refresh_cache(theta);
      r.push_back(std::chrono::duration<double>(Clock::now() - t0).count());
    }
    std::sort(r.begin(), r.end());
    *refresh_s = r[2];
  }
  return t[t.size() / 2];
}

void write_bin(const std::string& path, const double* p, std::size_t n) {
  std::ofstream f(path, std::ios::binary);
  f.write(reinterpret_cast<const char*>(p), std::streamsize(n * sizeof(double)));
  if (!f) throw std::runtime_error("cannot write " + path);
}

struct Quality {
  TrainResult res;
  double test_rms = 0, rms_fc = 0, inside = 0;
};

Quality train(const Problem& P, double lambda, bool exact, long max_it, std::uint64_t seed = TrainOptions<double>{}.seed,
              const std::string& final_path = "") {
  PgnnFeedforward<Model> ff;
  ff.model = P.model;
  ff.zeta = P.zeta0;
  TrainOptions<double> o;
  o.op_correction = g_op.op_correction;
  o.op_refresh_interval = g_op.op_refresh_interval;
  o.lambda = lambda;
  o.op_exact = exact;
  o.max_iterations = max_it;
  o.seed = seed;
  Quality q;
  q.res = train_pgnn(ff, P.rec.m, P.rec.u, P.split, o);
  if (!final_path.empty()) {  // best network weights, then zeta
    VectorX<double> w(ff.net.num_params() + ff.zeta.size());
    w << ff.net.params(), ff.zeta;
    write_bin(final_path, w.data(), std::size_t(w.size()));
  }
  const auto out = ff.evaluate(P.rec.m);
  q.test_rms = rms(select_rows(P.rec.u - out.f, P.split.test));
  const VectorX<double> fc = select_rows(out.f_C, P.split.train);
  q.rms_fc = rms(fc);
  q.inside = P.basis.fraction_inside(fc);
  return q;
}

// Problem files for compare_pytorch.py: little-endian float64, C order as in meta.json.
void write_params0(const std::string& path, std::uint64_t seed) {
  Mlp<double> net(kPhysicsGuidedInputs, TrainOptions<double>{}.hidden);  // as train_pgnn initialises it
  net.init_glorot(seed);
  write_bin(path, net.params().data(), std::size_t(net.num_params()));
}

void dump(const Problem& P, const std::string& dir, long seeds) {
  auto part = [&](const std::vector<Index>& idx, const std::string& name) {
    const Index n = Index(idx.size());
    MatrixX<double> X(7, n);  // per sample: T (4, standardised), q, qd, qdd
    VectorX<double> u(n);
    for (Index k = 0; k < n; ++k) {
      const Index j = idx[std::size_t(k)];
      X.col(k).head(4) = P.T.col(j);
      X(4, k) = P.rec.m.q(j);
      X(5, k) = P.rec.m.qd(j);
      X(6, k) = P.rec.m.qdd(j);
      u(k) = P.rec.u(j);
    }
    write_bin(dir + "/" + name + "_X.bin", X.data(), std::size_t(X.size()));
    write_bin(dir + "/" + name + "_u.bin", u.data(), std::size_t(n));
  };
  part(P.split.train, "train");
  part(P.split.validation, "val");
  part(P.split.test, "test");
  const MatrixX<double> U1t = P.basis.U1.transpose();  // r x N col-major = N x r C order
  write_bin(dir + "/U1.bin", U1t.data(), std::size_t(U1t.size()));
  write_params0(dir + "/params0.bin", TrainOptions<double>{}.seed);
  if (seeds > 1)
    for (long s = 1; s <= seeds; ++s) write_params0(dir + "/params0_s" + std::to_string(s) + ".bin", std::uint64_t(s));
  const MatrixX<double> Nt = P.nullD.transpose();
  write_bin(dir + "/nullD.bin", Nt.data(), std::size_t(Nt.size()));
  std::ofstream m(dir + "/meta.json");
  m.precision(17);  // phi (20 degrees in radians) would be cut to 6 digits
  auto vec = [](const VectorX<double>& v) {
    std::string s = "[";
    char b[40];
    for (Index i = 0; i < v.size(); ++i) {
      std::snprintf(b, sizeof b, "%s%.17g", i ? "," : "", v(i));
      s += b;
    }
    return s + "]";
  };
  const AdamOptions<double> a{};
  const TrainOptions<double> o{};
  m << "{\"n_train\":" << P.split.train.size() << ",\"n_val\":" << P.split.validation.size()
    << ",\"n_test\":" << P.split.test.size() << ",\"rank\":" << P.basis.rank << ",\"nullity\":" << P.nullD.cols()
    << ",\"zeta0\":" << vec(P.zeta0) << ",\"zscale\":" << vec(P.zscale) << ",\"phi\":" << P.model.base.phi()
    << ",\"gravity\":" << P.model.base.gravity() << ",\"hidden\":[30,30],\"batch\":" << o.batch_size
    << ",\"lr\":" << a.learning_rate << ",\"beta1\":" << a.beta1 << ",\"beta2\":" << a.beta2 << ",\"eps\":" << a.epsilon
    << ",\"patience\":" << o.patience << ",\"lambda\":0.1}\n";
}

// Median of a sample (mean of the two middle values for an even count), min and max.
struct Spread {
  double median = 0, min = 0, max = 0;
};
Spread spread(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const std::size_t k = v.size();
  return {k % 2 ? v[k / 2] : 0.5 * (v[k / 2 - 1] + v[k / 2]), v.front(), v.back()};
}

// lambda = 0 from start to early stop for seeds 1..K.
void seed_runs(const Problem& P, long seeds, long max_it, bool json, const std::string& dir) {
  std::vector<double> secs, its, vals;
  if (!json) std::printf("train_pgnn lambda = 0 from start to stop, seeds 1..%ld (seed: initial weights and shuffle):\n", seeds);
  for (long s = 1; s <= seeds; ++s) {
    const Quality q =
        train(P, 0.0, false, max_it, std::uint64_t(s), dir.empty() ? "" : dir + "/final_s" + std::to_string(s) + ".bin");
    secs.push_back(q.res.elapsed_s);
    its.push_back(double(q.res.iterations));
    vals.push_back(q.res.best_val);
    if (json)
      std::printf(
          "{\"bench\":\"train_to_stop_seed\",\"mode\":\"lambda0\",\"n\":%ld,\"seed\":%ld,\"seconds\":%.4f,\"iterations\":%ld,"
          "\"best_iteration\":%ld,\"val_loss\":%.6e,\"test_rms\":%.6e,\"stop\":\"%s\"}\n",
          long(P.rec.u.size()), s, q.res.elapsed_s, q.res.iterations, q.res.best_iteration, q.res.best_val, q.test_rms,
          to_string(q.res.stop));
    else
      std::printf("  seed %3ld  %7.2f s  %6ld it (best %6ld)  val loss %.4e  test RMS %.4e  %s\n", s, q.res.elapsed_s,
                  q.res.iterations, q.res.best_iteration, q.res.best_val, q.test_rms, to_string(q.res.stop));
    std::fflush(stdout);
  }
  const Spread t = spread(secs), i = spread(its), v = spread(vals);
  if (json)
    std::printf(
        "{\"bench\":\"train_to_stop_seeds\",\"mode\":\"lambda0\",\"n\":%ld,\"seeds\":%ld,\"seconds_median\":%.4f,\"seconds_min\":"
        "%.4f,"
        "\"seconds_max\":%.4f,\"iterations_median\":%.1f,\"iterations_min\":%.0f,\"iterations_max\":%.0f,\"val_loss_median\":%."
        "6e,"
        "\"val_loss_min\":%.6e,\"val_loss_max\":%.6e}\n",
        long(P.rec.u.size()), seeds, t.median, t.min, t.max, i.median, i.min, i.max, v.median, v.min, v.max);
  else
    std::printf("  median    %7.2f s  %6.0f it  val loss %.4e   (min-max: %.2f-%.2f s, %.0f-%.0f it, val loss %.4e-%.4e)\n",
                t.median, i.median, v.median, t.min, t.max, i.min, i.max, v.min, v.max);
}

}  // namespace

int main(int argc, char** argv) {
  const bool smoke = bench::smoke(), json = bench::has_flag(argc, argv, "--json");
  const Index n = Index(bench::flag_value(argc, argv, "--n", smoke ? 5000 : 50000));
  const long seeds = bench::flag_value(argc, argv, "--seeds", 1);
  if (seeds < 1) {
    std::fprintf(stderr, "bench_training: --seeds must be >= 1\n");
    return 2;
  }
  const bool seeds_only = bench::has_flag(argc, argv, "--seeds-only");
  const std::string corr = bench::flag_string(argc, argv, "--correction", "");
  if (corr == "none") g_op.op_correction = OpStaleCorrection::none;
  else if (corr == "sample") g_op.op_correction = OpStaleCorrection::sample;
  else if (corr == "pass") g_op.op_correction = OpStaleCorrection::pass;
  else if (!corr.empty()) {
    std::fprintf(stderr, "bench_training: --correction must be none, sample or pass\n");
    return 2;
  }
  g_op.op_refresh_interval = bench::flag_value(argc, argv, "--refresh", g_op.op_refresh_interval);
  const std::uint64_t cached_seed = std::uint64_t(bench::flag_value(argc, argv, "--seed", long(TrainOptions<double>{}.seed)));
  const bool only_cached = bench::has_flag(argc, argv, "--only-cached");
  const long max_it = smoke ? 300 : 100000;
  const auto t0 = Clock::now();
  const Problem P = make_problem(n);
  const double setup_s = std::chrono::duration<double>(Clock::now() - t0).count();
  const std::string dir = bench::flag_string(argc, argv, "--dump", "");
  if (!dir.empty()) dump(P, dir, seeds);
  if (seeds_only) {
    if (!json)
      std::printf("bench_training: roll-axis record of %ld samples (%zu train), set-up %.2f s\n", long(n), P.split.train.size(),
                  setup_s);
    seed_runs(P, seeds, max_it, json, dir);
    return 0;
  }
  const long steps = smoke ? 50 : 2000;
  const int reps = smoke ? 1 : 5;
  const double t_ls = step_time(P, 0.0, false, steps, reps);
  double t_refresh = 0;
  const double t_op = step_time(P, 0.1, false, steps, reps, &t_refresh);
  const double t_ex = bench::has_flag(argc, argv, "--no-exact") ? 0.0 : step_time(P, 0.1, true, smoke ? 3 : 20, smoke ? 1 : 3);
  const std::size_t ntr = P.split.train.size();
  if (json) {
    std::printf(
        "{\"bench\":\"train_step\",\"n\":%ld,\"n_train\":%zu,\"batch\":256,\"ls_s\":%.4e,\"op_cached_s\":%.4e,\"op_exact_s\":%."
        "4e}\n",
        long(n), ntr, t_ls, t_op, t_ex);
  } else {
    std::printf("bench_training: roll-axis record of %ld samples (%zu train), OP rank %d, set-up %.2f s\n", long(n), ntr,
                P.basis.rank, setup_s);
    std::printf("Adam minibatch step, batch 256 (median of %d runs):\n", reps);
    std::printf("  lambda = 0              %8.1f us/step  %9.0f steps/s\n", 1e6 * t_ls, 1 / t_ls);
    std::printf("  lambda = 0.1 cached OP  %8.1f us/step  %9.0f steps/s   OP cost ratio %.2f (exact cache refresh %.2f ms)\n",
                1e6 * t_op, 1 / t_op, t_op / t_ls, 1e3 * t_refresh);
    std::printf("  lambda = 0.1 exact OP   %8.1f us/step  %9.0f steps/s   ratio to plain %.1f\n", 1e6 * t_ex, 1 / t_ex,
                t_ex / t_ls);
  }
  if (bench::has_flag(argc, argv, "--no-train")) return 0;
  std::vector<std::pair<std::string, Quality>> runs;
  if (!only_cached) runs.emplace_back("lambda0", train(P, 0.0, false, max_it));
  if (!bench::has_flag(argc, argv, "--no-cached"))
    runs.emplace_back("lambda0.1_cached", train(P, 0.1, false, max_it, cached_seed));
  if (bench::has_flag(argc, argv, "--quality")) runs.emplace_back("lambda0.1_exact", train(P, 0.1, true, max_it, cached_seed));
  if (!json) std::printf("train_pgnn from start to stop (default options):\n");
  for (const auto& [name, q] : runs) {
    if (json)
      std::printf(
          "{\"bench\":\"train_to_stop\",\"mode\":\"%s\",\"n\":%ld,\"seconds\":%.4f,\"iterations\":%ld,\"best_iteration\":%ld,"
          "\"val_loss\":%.6e,\"test_rms\":%.6e,\"rms_fc\":%.6e,\"fc_inside_U1\":%.4e,\"stop\":\"%s\"}\n",
          name.c_str(), long(n), q.res.elapsed_s, q.res.iterations, q.res.best_iteration, q.res.best_val, q.test_rms, q.rms_fc,
          q.inside, to_string(q.res.stop));
    else
      std::printf(
          "  %-17s %7.2f s  %6ld it (best %6ld)  val loss %.4e  test RMS %.4e  RMS(f_C) %.4e  |P_U1 f_C|/|f_C| %.3e  %s\n",
          name.c_str(), q.res.elapsed_s, q.res.iterations, q.res.best_iteration, q.res.best_val, q.test_rms, q.rms_fc, q.inside,
          to_string(q.res.stop));
  }
  if (seeds > 1) seed_runs(P, seeds, max_it, json, dir);
  return 0;
}
