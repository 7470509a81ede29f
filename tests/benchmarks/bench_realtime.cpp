// Per-sample latency of the real-time PGNN feedforward (RealtimeFeedforward::step_position: streaming
// derivatives, relay, physical roll-axis model, standardisation and the 4-30-30-1 tanh network),
// double and float, compile-time-sized (FixedMlp) and run-time-sized (MlpEvaluator), plus the
// network alone for each and a hand-written fixed-size Eigen forward pass of the same network (the
// "no-library" baseline: Eigen fixed-size matrices and Eigen's .tanh(), which is std::tanh for double).
//
// Methodology: every call is timed on its own with the time-stamp counter (lfence; rdtsc; call;
// rdtscp; lfence), the counter is converted to ns with its rate measured against steady_clock, and
// the median cost of an empty timed region is subtracted. The reference is a roll-axis training
// trajectory (500 Hz), fed cyclically. Reported: median, p99, p99.9 and max over >= 10^6 calls, and
// the cost per call of the same calls back to back without per-call timers (median over chunks of
// 1000 calls; consecutive calls may overlap in the pipeline, so this is a throughput figure). Each variant is
// run `--reps` times (default 3), interleaved, and the medians of the per-run statistics are shown.
//
// Flags: --json (JSON lines only, for compare_pytorch.sh), --calls=N, --reps=N. PGNN_BENCH_SMOKE=1:
// 2*10^4 calls, one rep. Google Benchmark flags (--benchmark_*) are accepted and ignored: this
// program needs per-call percentiles, which Google Benchmark does not give.
// Eigen's own float tanh and AVX-512 intrinsics hit the false GCC 12 warning noted in
// pgnn/nn/tanh.hpp (GCC PR 105593); it is reported at the point of instantiation.
#include <pgnn/detail/gcc_diagnostics.hpp>
PGNN_GCC_PR105593_FILE
#include <pgnn/models/roll_axis_model.hpp>
#include <pgnn/realtime/realtime_feedforward.hpp>
#include <pgnn/sim/trajectory.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#if defined(__x86_64__) || defined(__i386__)
#include <x86intrin.h>
#define PGNN_HAVE_TSC 1
#endif

namespace {

using Clock = std::chrono::steady_clock;

inline std::uint64_t tick_begin() noexcept {
#ifdef PGNN_HAVE_TSC
  _mm_lfence();
  const std::uint64_t t = __rdtsc();
  _mm_lfence();
  return t;
#else
  return std::uint64_t(std::chrono::duration_cast<std::chrono::nanoseconds>(Clock::now().time_since_epoch()).count());
#endif
}
inline std::uint64_t tick_end() noexcept {
#ifdef PGNN_HAVE_TSC
  unsigned aux;
  const std::uint64_t t = __rdtscp(&aux);
  _mm_lfence();
  return t;
#else
  return tick_begin();
#endif
}

// ns per tick, measured over ~50 ms against steady_clock.
double ns_per_tick() {
#ifdef PGNN_HAVE_TSC
  const auto c0 = Clock::now();
  const std::uint64_t t0 = tick_begin();
  while (Clock::now() - c0 < std::chrono::milliseconds(50)) {
  }
  const auto c1 = Clock::now();
  const std::uint64_t t1 = tick_end();
  return std::chrono::duration<double, std::nano>(c1 - c0).count() / double(t1 - t0);
#else
  return 1.0;
#endif
}

struct Stats {
  double median = 0, p99 = 0, p999 = 0, max = 0, mean_loop = 0;  // mean_loop: chunked throughput
};

template <class S>
pgnn::PgnnFeedforward<pgnn::RollAxisModel<S>> make_ff() {
  // The paper's roll-axis model (5 parameters, no extra effects) and a 4-30-30-1 network with
  // Glorot weights: the cost does not depend on the weight values.
  pgnn::PgnnFeedforward<pgnn::RollAxisModel<S>> ff;
  ff.model.base.set_phi(S(0.35));
  ff.zeta.resize(ff.model.num_params());
  ff.zeta << S(10), S(2), S(2.5), S(0.022), S(-0.013);
  ff.net = pgnn::Mlp<S>(4, {30, 30});
  ff.net.init_glorot(7);
  ff.standardizer.mean << S(0), S(0), S(0), S(0);
  ff.standardizer.scale << S(0.6), S(0.2), S(0.4), S(1);
  ff.sample_time = S(0.002);
  ff.envelope.lo[0] = S(-1.1);
  ff.envelope.hi[0] = S(1.1);
  ff.envelope.lo[1] = S(-0.35);
  ff.envelope.hi[1] = S(0.35);
  ff.envelope.lo[2] = S(-0.7);
  ff.envelope.hi[2] = S(0.7);
  return ff;
}

template <class S>
std::vector<S> reference_positions() {
  const auto tr = pgnn::sim::make_training_trajectory(1);
  std::vector<S> q(tr.theta.size());
  for (std::size_t k = 0; k < q.size(); ++k) q[k] = S(tr.theta[k]);
  return q;
}

// Standardised network inputs along the reference (for the network-alone variants).
template <class S>
std::vector<S> network_inputs(const std::vector<S>& q, S Ts) {
  pgnn::StreamingDifferences<S> d(Ts);
  pgnn::PhysicsGuidedInput<S> in;
  const auto ff = make_ff<S>();
  std::vector<S> x;
  x.reserve(4 * q.size());
  for (S qk : q) {
    const auto s = d.push(qk);
    S t[4], z[4];
    in(s.q, s.qd, s.qdd, t);
    ff.standardizer.apply_one(t, z);
    x.insert(x.end(), z, z + 4);
  }
  return x;
}

// The hand-written baseline: fixed-size Eigen, no pgnn code.
template <class S>
struct HandWritten {
  Eigen::Matrix<S, 30, 4> W1;
  Eigen::Matrix<S, 30, 1> b1;
  Eigen::Matrix<S, 30, 30> W2;
  Eigen::Matrix<S, 30, 1> b2;
  Eigen::Matrix<S, 30, 1> w3;
  explicit HandWritten(const pgnn::Mlp<S>& net) : W1(net.W(1)), b1(net.b(1)), W2(net.W(2)), b2(net.b(2)), w3(net.w_out()) {}
  S operator()(const S* x) const noexcept {
    const Eigen::Matrix<S, 30, 1> h1 = (W1 * Eigen::Map<const Eigen::Matrix<S, 4, 1>>(x) + b1).array().tanh().matrix();
    const Eigen::Matrix<S, 30, 1> h2 = (W2 * h1 + b2).array().tanh().matrix();
    return w3.dot(h2);
  }
};

// Times f(k) for k = 0..calls-1, one call per timed region.
template <class F>
Stats measure(F&& f, std::size_t calls, double npt, double overhead_ticks) {
  std::vector<std::uint32_t> t(calls);
  volatile double sink = 0;
  // Warm-up.
  for (std::size_t k = 0; k < std::min<std::size_t>(calls, 20000); ++k) sink = sink + double(f(k));
  for (std::size_t k = 0; k < calls; ++k) {
    const std::uint64_t a = tick_begin();
    const auto y = f(k);
    const std::uint64_t b = tick_end();
    sink = sink + double(y);
    t[k] = std::uint32_t(std::min<std::uint64_t>(b - a, 0xffffffffu));
  }
  // Throughput cross-check: the same calls back to back without per-call timers, timed in chunks
  // of 1000 calls; the median chunk (robust to preemption on a shared machine) / 1000.
  constexpr std::size_t chunk = 1000;
  std::vector<double> per;
  double acc = 0;
  for (std::size_t k0 = 0; k0 + chunk <= calls || per.empty(); k0 += chunk) {
    const std::size_t n = std::min(chunk, calls);
    const std::uint64_t a = tick_begin();
    for (std::size_t k = k0; k < k0 + n; ++k) acc += double(f(k));
    const std::uint64_t b = tick_end();
    per.push_back(double(b - a) * npt / double(n));
  }
  sink = sink + acc;
  std::nth_element(per.begin(), per.begin() + long(per.size() / 2), per.end());
  std::sort(t.begin(), t.end());
  auto at = [&](double p) {
    const std::size_t i = std::min(calls - 1, std::size_t(p * double(calls)));
    return std::max(0.0, (double(t[i]) - overhead_ticks) * npt);
  };
  Stats s;
  s.median = at(0.5);
  s.p99 = at(0.99);
  s.p999 = at(0.999);
  s.max = std::max(0.0, (double(t.back()) - overhead_ticks) * npt);
  s.mean_loop = per[per.size() / 2];
  return s;
}

double timer_overhead(std::size_t calls) {
  std::vector<std::uint32_t> t(calls);
  for (std::size_t k = 0; k < calls; ++k) {
    const std::uint64_t a = tick_begin();
    const std::uint64_t b = tick_end();
    t[k] = std::uint32_t(b - a);
  }
  std::nth_element(t.begin(), t.begin() + long(calls / 2), t.end());
  return double(t[calls / 2]);
}

struct Variant {
  std::string name, scalar, what;
  std::vector<Stats> runs;
};

bool has_flag(int argc, char** argv, const char* f) {
  for (int i = 1; i < argc; ++i)
    if (std::strcmp(argv[i], f) == 0) return true;
  return false;
}
long flag_value(int argc, char** argv, const char* f, long def) {
  const std::size_t n = std::strlen(f);
  for (int i = 1; i < argc; ++i)
    if (std::strncmp(argv[i], f, n) == 0 && argv[i][n] == '=') return std::atol(argv[i] + n + 1);
  return def;
}

template <class S>
void add_variants(std::vector<Variant>& out, std::size_t calls, int reps, double npt, double ovh, const char* scalar) {
  using Model = pgnn::RollAxisModel<S>;
  const auto ff = make_ff<S>();
  const std::vector<S> q = reference_positions<S>();
  const std::vector<S> x = network_inputs<S>(q, ff.sample_time);
  const std::size_t nq = q.size();
  pgnn::RealtimeFeedforward<Model, pgnn::FixedMlp<S, 4, 30, 30>> rt_fixed(ff);
  pgnn::RealtimeFeedforward<Model, pgnn::MlpEvaluator<S>> rt_dyn(ff);
  pgnn::RealtimeOptions<S> no_fade;  // same-run baseline for the default fade outside the envelope
  no_fade.fade_outside_envelope = false;
  pgnn::RealtimeFeedforward<Model, pgnn::FixedMlp<S, 4, 30, 30>> rt_fixed_no_fade(ff, no_fade);
  // Faded out everywhere (an empty envelope): the output is the physical model. With zeta_physical
  // different from zeta every call evaluates the model a second time (the blend to the physical fit).
  auto ff_out = ff;
  ff_out.envelope.lo[0] = ff_out.envelope.hi[0] = S(1e6);
  auto ff_blend = ff_out;
  ff_blend.zeta_physical = ff.zeta * S(0.9);
  pgnn::RealtimeFeedforward<Model, pgnn::FixedMlp<S, 4, 30, 30>> rt_out(ff_out), rt_blend(ff_blend);
  pgnn::FixedMlp<S, 4, 30, 30> fixed(ff.net);
  pgnn::MlpEvaluator<S> dyn(ff.net);
  HandWritten<S> hand(ff.net);
  const std::size_t first = out.size();
  out.push_back({"feedforward_fixed", scalar, "whole feedforward, FixedMlp<S,4,30,30> (RealtimeFeedforward2x30)", {}});
  out.push_back({"feedforward_dynamic", scalar, "whole feedforward, MlpEvaluator (run-time sized)", {}});
  out.push_back({"feedforward_fixed_no_fade", scalar, "whole feedforward, FixedMlp, fade_outside_envelope off", {}});
  out.push_back({"feedforward_fixed_outside", scalar, "whole feedforward, FixedMlp, faded out, zeta_physical = zeta", {}});
  out.push_back({"feedforward_fixed_outside_blend", scalar, "whole feedforward, FixedMlp, faded out to zeta_physical", {}});
  out.push_back({"net_fixed", scalar, "network alone, pgnn FixedMlp", {}});
  out.push_back({"net_dynamic", scalar, "network alone, pgnn MlpEvaluator", {}});
  out.push_back({"net_handwritten", scalar, "network alone, hand-written fixed-size Eigen (.tanh())", {}});
  for (int r = 0; r < reps; ++r) {
    out[first + 0].runs.push_back(measure([&](std::size_t k) { return rt_fixed.step_position(q[k % nq]); }, calls, npt, ovh));
    out[first + 1].runs.push_back(measure([&](std::size_t k) { return rt_dyn.step_position(q[k % nq]); }, calls, npt, ovh));
    out[first + 2].runs.push_back(
        measure([&](std::size_t k) { return rt_fixed_no_fade.step_position(q[k % nq]); }, calls, npt, ovh));
    out[first + 3].runs.push_back(measure([&](std::size_t k) { return rt_out.step_position(q[k % nq]); }, calls, npt, ovh));
    out[first + 4].runs.push_back(measure([&](std::size_t k) { return rt_blend.step_position(q[k % nq]); }, calls, npt, ovh));
    out[first + 5].runs.push_back(measure([&](std::size_t k) { return fixed(&x[4 * (k % nq)]); }, calls, npt, ovh));
    out[first + 6].runs.push_back(measure([&](std::size_t k) { return dyn(&x[4 * (k % nq)]); }, calls, npt, ovh));
    out[first + 7].runs.push_back(measure([&](std::size_t k) { return hand(&x[4 * (k % nq)]); }, calls, npt, ovh));
  }
}

double median_of(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

}  // namespace

int main(int argc, char** argv) {
  const bool smoke = std::getenv("PGNN_BENCH_SMOKE") != nullptr;
  const bool json = has_flag(argc, argv, "--json");
  const std::size_t calls = std::size_t(flag_value(argc, argv, "--calls", smoke ? 20000 : 1000000));
  const int reps = int(flag_value(argc, argv, "--reps", smoke ? 1 : 3));
  const double npt = ns_per_tick();
  const double ovh = timer_overhead(200000);
  std::vector<Variant> v;
  add_variants<double>(v, calls, reps, npt, ovh, "double");
  add_variants<float>(v, calls, reps, npt, ovh, "float");
  if (!json) {
    std::printf(
        "bench_realtime: %zu calls per run, %d run(s), median of runs shown; TSC %.4f ns/tick, timer overhead %.1f ns "
        "subtracted\n",
        calls, reps, npt, ovh * npt);
    std::printf("%-7s %-72s %8s %8s %8s %9s %9s\n", "scalar", "variant", "median", "p99", "p99.9", "max", "loop");
  }
  for (const auto& var : v) {
    std::vector<double> md, p99, p999, mx, ml;
    for (const auto& s : var.runs) {
      md.push_back(s.median);
      p99.push_back(s.p99);
      p999.push_back(s.p999);
      mx.push_back(s.max);
      ml.push_back(s.mean_loop);
    }
    const double a = median_of(md), b = median_of(p99), c = median_of(p999), d = median_of(mx), e = median_of(ml);
    if (json)
      std::printf(
          "{\"bench\":\"realtime\",\"variant\":\"%s\",\"scalar\":\"%s\",\"calls\":%zu,\"median_ns\":%.2f,\"p99_ns\":%.2f,"
          "\"p999_ns\":%.2f,\"max_ns\":%.1f,\"loop_ns\":%.2f}\n",
          var.name.c_str(), var.scalar.c_str(), calls, a, b, c, d, e);
    else
      std::printf("%-7s %-72s %6.1f ns %6.1f ns %6.1f ns %7.0f ns %7.1f ns\n", var.scalar.c_str(), var.what.c_str(), a, b, c, d,
                  e);
  }
  if (!json) {
    // The default fade against the same evaluator without it, same run.
    const auto median_named = [&](const char* name, const char* scalar) {
      for (const auto& var : v)
        if (var.name == name && var.scalar == scalar) {
          std::vector<double> md;
          for (const auto& s : var.runs) md.push_back(s.median);
          return median_of(md);
        }
      return 0.0;
    };
    for (const char* sc : {"double", "float"}) {
      std::printf("%-7s whole feedforward, fade on / off (FixedMlp): %.2f\n", sc,
                  median_named("feedforward_fixed", sc) / median_named("feedforward_fixed_no_fade", sc));
      std::printf("%-7s faded out, blend to zeta_physical / none (FixedMlp): %.2f\n", sc,
                  median_named("feedforward_fixed_outside_blend", sc) / median_named("feedforward_fixed_outside", sc));
    }
  }
  return 0;
}
