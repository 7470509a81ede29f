// Scaling in the number of samples N = 10^4, 10^5, 10^6 (roll-axis records, 80/10/10 split):
//  - time of the physical fit (fit_physical on the training samples),
//  - time of the OP set-up (OpBasis::from_columns: thin Householder QR + small SVD, O(N r^2),
//    no N x N matrix),
//  - time of one training epoch (PgnnObjective + Adam, batch 256, lambda = 0.1 cached OP),
//  - peak RSS of the whole set-up and epoch (getrusage ru_maxrss; every N runs in a fresh forked
//    child, so the peaks do not carry over).
// Prints a least-squares log-log slope for each (linear growth: slope ~ 1) and the training
// memory in bytes per sample (slope of peak RSS against N). Flags: --json. PGNN_BENCH_SMOKE=1:
// N = 2,000, 5,000, 10,000. Google Benchmark flags are accepted and ignored.
#include <pgnn/detail/gcc_diagnostics.hpp>
PGNN_GCC_PR105593_FILE
#include "roll_axis_record.hpp"

#include <pgnn/train/trainer.hpp>

#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <vector>

namespace {

using namespace pgnn;
using Clock = std::chrono::steady_clock;

struct Result {
  double n = 0, fit_s = 0, op_s = 0, epoch_s = 0, rss_bytes = 0;
};

double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

Result run(Index n) {
  Result r;
  r.n = double(n);
  const bench::Record rec = bench::roll_axis_record(n);
  const Split split = make_split(n, SplitOptions{});
  const auto model = bench::roll_axis_model();
  const Motion<double> mt = select_rows(rec.m, split.train);
  const VectorX<double> ut = select_rows(rec.u, split.train);
  auto t0 = Clock::now();
  const VectorX<double> zeta0 = fit_physical(model, mt, ut, bench::initial_zeta()).zeta;
  r.fit_s = seconds_since(t0);
  t0 = Clock::now();
  const OpBasis<double> basis = OpBasis<double>::from_columns(model.regressor(mt, zeta0.tail(2)));
  r.op_s = seconds_since(t0);
  // One epoch as train_pgnn runs it (inputs standardised over the record, scaled physical steps).
  const MatrixX<double> Traw = physics_guided_input(rec.m);
  MatrixX<double> Ttr(Traw.rows(), Index(split.train.size()));
  for (std::size_t k = 0; k < split.train.size(); ++k) Ttr.col(Index(k)) = Traw.col(split.train[k]);
  const MatrixX<double> T = Standardizer<double>::fit(Ttr).apply(Traw);
  const VectorX<double> zscale = VectorX<double>::Ones(zeta0.size());
  Mlp<double> net(kPhysicsGuidedInputs, {30, 30});
  net.init_glorot(1);
  PgnnObjective<RollAxisModeld> obj(model, rec.m, rec.u, T, split.train, net, zeta0, zscale, 0.1, &basis, true);
  VectorX<double> theta = obj.initial_theta(net), grad;
  Adam<double> adam(theta.size(), AdamOptions<double>{});
  SplitMix64 rng(3);
  std::vector<Index> perm = obj.all_positions(), batch(256);
  t0 = Clock::now();
  obj.refresh_cache(theta);
  rng.shuffle(perm);
  for (std::size_t c = 0; c + batch.size() <= perm.size(); c += batch.size()) {
    for (std::size_t b = 0; b < batch.size(); ++b) batch[b] = perm[c + b];
    obj.gradient(theta, batch, grad);
    theta += adam.step(grad);
  }
  r.epoch_s = seconds_since(t0);
  rusage ru{};
  getrusage(RUSAGE_SELF, &ru);
  r.rss_bytes = double(ru.ru_maxrss) * 1024.0;
  return r;
}

// Every N in a fresh child process: its ru_maxrss is the peak of that N alone.
bool run_forked(Index n, Result& out) {
  int fd[2];
  if (pipe(fd) != 0) return false;
  const pid_t pid = fork();
  if (pid < 0) return false;
  if (pid == 0) {
    close(fd[0]);
    const Result r = run(n);
    const ssize_t w = write(fd[1], &r, sizeof r);
    _exit(w == ssize_t(sizeof r) ? 0 : 1);
  }
  close(fd[1]);
  const ssize_t got = read(fd[0], &out, sizeof out);
  close(fd[0]);
  int status = 0;
  waitpid(pid, &status, 0);
  return got == ssize_t(sizeof out) && WIFEXITED(status) && WEXITSTATUS(status) == 0;
}

// Least-squares slope of y against x.
double slope(const std::vector<double>& x, const std::vector<double>& y) {
  double mx = 0, my = 0;
  for (std::size_t i = 0; i < x.size(); ++i) mx += x[i] / double(x.size()), my += y[i] / double(x.size());
  double sxy = 0, sxx = 0;
  for (std::size_t i = 0; i < x.size(); ++i) sxy += (x[i] - mx) * (y[i] - my), sxx += (x[i] - mx) * (x[i] - mx);
  return sxy / sxx;
}

}  // namespace

int main(int argc, char** argv) {
  const bool json = bench::has_flag(argc, argv, "--json");
  const std::vector<Index> ns =
      bench::smoke() ? std::vector<Index>{2000, 5000, 10000} : std::vector<Index>{10000, 100000, 1000000};
  std::vector<Result> res;
  for (Index n : ns) {
    Result r;
    if (!run_forked(n, r)) {
      std::fprintf(stderr, "bench_scaling: the child for N = %ld failed\n", long(n));
      return 1;
    }
    res.push_back(r);
    if (json)
      std::printf(
          "{\"bench\":\"scaling\",\"n\":%ld,\"fit_s\":%.5f,\"op_setup_s\":%.5f,\"epoch_s\":%.5f,\"peak_rss_bytes\":%.0f}\n",
          long(n), r.fit_s, r.op_s, r.epoch_s, r.rss_bytes);
  }
  std::vector<double> lx, lfit, lop, lep, lrss, x, rss;
  for (const auto& r : res) {
    lx.push_back(std::log(r.n));
    lfit.push_back(std::log(r.fit_s));
    lop.push_back(std::log(r.op_s));
    lep.push_back(std::log(r.epoch_s));
    lrss.push_back(std::log(r.rss_bytes));
    x.push_back(r.n);
    rss.push_back(r.rss_bytes);
  }
  const double bps = slope(x, rss);
  if (json) {
    std::printf(
        "{\"bench\":\"scaling_slopes\",\"fit\":%.3f,\"op_setup\":%.3f,\"epoch\":%.3f,\"peak_rss\":%.3f,\"bytes_per_sample\":%.1f}"
        "\n",
        slope(lx, lfit), slope(lx, lop), slope(lx, lep), slope(lx, lrss), bps);
    return 0;
  }
  std::printf("bench_scaling (each N in a fresh process; times are single runs, wall clock)\n");
  std::printf("%10s %12s %12s %12s %14s\n", "N", "fit [s]", "OP set-up [s]", "epoch [s]", "peak RSS [MB]");
  for (const auto& r : res)
    std::printf("%10.0f %12.4f %12.4f %12.4f %14.1f\n", r.n, r.fit_s, r.op_s, r.epoch_s, r.rss_bytes / 1048576.0);
  std::printf("log-log slopes: fit %.2f, OP set-up %.2f, epoch %.2f, peak RSS %.2f (1 = linear; RSS includes a fixed base)\n",
              slope(lx, lfit), slope(lx, lop), slope(lx, lep), slope(lx, lrss));
  std::printf("training memory: %.0f bytes per sample (slope of peak RSS against N)\n", bps);
  return 0;
}
