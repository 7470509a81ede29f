// ns per element of pgnn::tanh_inplace against a std::tanh loop and Eigen's array .tanh(), for
// n = 30 (one real-time hidden layer) and n = 7680 (30 x 256 training batch), float and double.
// Prints medians. PGNN_BENCH_SMOKE=1 makes it a brief CI smoke run.
#include <pgnn/nn/tanh.hpp>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <random>
#include <string>
#include <vector>

namespace {

template <class Scalar>
std::vector<Scalar> inputs(std::size_t n) {
  // Typical pre-activations: both branches of the kernel are hit.
  std::mt19937 rng(1);
  std::uniform_real_distribution<double> u(-3.0, 3.0);
  std::vector<Scalar> x(n);
  for (auto& v : x) v = static_cast<Scalar>(u(rng));
  return x;
}

// Each variant recomputes tanh of the same inputs (in place would drive them towards 0).
template <class Scalar>
struct Pgnn {
  static constexpr const char* name = "pgnn::tanh_inplace";
  static void run(const std::vector<Scalar>& x, std::vector<Scalar>& y) {
    std::copy(x.begin(), x.end(), y.begin());
    pgnn::tanh_inplace(y.data(), static_cast<Eigen::Index>(y.size()));
  }
};
template <class Scalar>
struct StdLoop {
  static constexpr const char* name = "std::tanh loop";
  static void run(const std::vector<Scalar>& x, std::vector<Scalar>& y) {
    for (std::size_t i = 0; i < x.size(); ++i) y[i] = std::tanh(x[i]);
  }
};
// Eigen's own float tanh hits the same false GCC 12 AVX-512 warning as pgnn/nn/tanh.hpp notes.
#include <pgnn/detail/gcc_diagnostics.hpp>
PGNN_GCC_PR105593_FILE
template <class Scalar>
struct EigenArray {
  static constexpr const char* name = "Eigen array .tanh()";
  static void run(const std::vector<Scalar>& x, std::vector<Scalar>& y) {
    using A = Eigen::Array<Scalar, Eigen::Dynamic, 1>;
    const auto n = static_cast<Eigen::Index>(x.size());
    Eigen::Map<A>(y.data(), n) = Eigen::Map<const A>(x.data(), n).tanh();
  }
};

bool smoke() { return std::getenv("PGNN_BENCH_SMOKE") != nullptr; }

}  // namespace

#ifdef PGNN_HAVE_GBENCH
#include <benchmark/benchmark.h>

namespace {

template <class Variant, class Scalar>
void bench(benchmark::State& state) {
  const auto n = static_cast<std::size_t>(state.range(0));
  const std::vector<Scalar> x = inputs<Scalar>(n);
  std::vector<Scalar> y(n);
  for (auto _ : state) {
    Variant::run(x, y);
    benchmark::DoNotOptimize(y.data());
    benchmark::ClobberMemory();
  }
  state.counters["time/elem"] = benchmark::Counter(static_cast<double>(n) * static_cast<double>(state.iterations()),
                                                   benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}

#define PGNN_TANH_BENCH(V, S) BENCHMARK_TEMPLATE(bench, V<S>, S)->Name(std::string(#S " ") + V<S>::name)->Arg(30)->Arg(7680)

PGNN_TANH_BENCH(Pgnn, double);
PGNN_TANH_BENCH(StdLoop, double);
PGNN_TANH_BENCH(EigenArray, double);
PGNN_TANH_BENCH(Pgnn, float);
PGNN_TANH_BENCH(StdLoop, float);
PGNN_TANH_BENCH(EigenArray, float);

}  // namespace

int main(int argc, char** argv) {
  std::vector<char*> args(argv, argv + argc);
  std::string reps = "--benchmark_repetitions=5";
  std::string aggr = "--benchmark_report_aggregates_only=true";
  std::string min_time = "--benchmark_min_time=0.05";
  args.push_back(reps.data());
  args.push_back(aggr.data());
  if (smoke()) args.push_back(min_time.data());
  int n = static_cast<int>(args.size());
  benchmark::Initialize(&n, args.data());
  if (benchmark::ReportUnrecognizedArguments(n, args.data())) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}

#else  // Fallback without Google Benchmark: std::chrono, median of repetitions.
#include <chrono>
#include <cstdio>

namespace {

template <class Variant, class Scalar>
void run_one(const char* scalar, std::size_t n) {
  const std::vector<Scalar> x = inputs<Scalar>(n);
  std::vector<Scalar> y(n);
  const int reps = smoke() ? 3 : 15;
  const std::size_t inner = std::max<std::size_t>(1, (smoke() ? 20000 : 400000) / n);
  std::vector<double> ns;
  volatile Scalar sink = 0;
  for (int r = 0; r < reps; ++r) {
    const auto t0 = std::chrono::steady_clock::now();
    for (std::size_t k = 0; k < inner; ++k) {
      Variant::run(x, y);
      sink = sink + y[k % n];
    }
    const auto t1 = std::chrono::steady_clock::now();
    ns.push_back(std::chrono::duration<double, std::nano>(t1 - t0).count() / static_cast<double>(inner * n));
  }
  std::sort(ns.begin(), ns.end());
  std::printf("%-6s %-22s n=%-5zu median %.3f ns/elem\n", scalar, Variant::name, n, ns[ns.size() / 2]);
}

template <class Scalar>
void run_all(const char* scalar) {
  for (std::size_t n : {std::size_t{30}, std::size_t{7680}}) {
    run_one<Pgnn<Scalar>, Scalar>(scalar, n);
    run_one<StdLoop<Scalar>, Scalar>(scalar, n);
    run_one<EigenArray<Scalar>, Scalar>(scalar, n);
  }
}

}  // namespace

int main() {
  run_all<double>("double");
  run_all<float>("float");
  return 0;
}
#endif
