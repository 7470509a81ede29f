// A fixed-rate 500 Hz control loop that loads a trained model file and evaluates the feedforward
// once per period with the real-time API, then prints timing statistics.
//
//   realtime_loop MODEL.json [--seconds S] [--rate HZ] [--fixed]
//
// The reference is a smooth back-and-forth move inside the model's training envelope. Each
// period: read the clock, evaluate f(k) (no allocation, no lock, no exception), sleep until the
// next absolute deadline (clock_nanosleep, CLOCK_MONOTONIC). For real deployments run it with a
// real-time scheduling class (e.g. chrt -f 80) on an isolated core.
#include <time.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include <pgnn/io/model_file.hpp>
#include <pgnn/models/linear_axis_model.hpp>
#include <pgnn/models/roll_axis_model.hpp>
#include <pgnn/realtime/realtime_feedforward.hpp>

namespace {

double now_s() {
  timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return double(ts.tv_sec) + 1e-9 * double(ts.tv_nsec);
}

void print_stats(const char* what, std::vector<double> v, double unit, const char* uname) {
  std::sort(v.begin(), v.end());
  auto q = [&](double p) { return v[std::min(v.size() - 1, std::size_t(p * double(v.size())))] * unit; };
  std::printf("  %-22s median %9.3f  p99 %9.3f  p99.9 %9.3f  max %9.3f %s\n", what, q(0.5), q(0.99), q(0.999), v.back() * unit,
              uname);
}

template <class Base, class Net>
int run(const std::string& path, double seconds, double rate) {
  const double Ts = 1.0 / rate;
  const auto ff = pgnn::load_model<Base>(path, Ts);  // rejects a model trained at another sample time
  pgnn::RealtimeFeedforward<Base, Net> rt(ff);
  const double lo = double(ff.envelope.lo[0]), hi = double(ff.envelope.hi[0]);
  const double mid = 0.5 * (lo + hi), amp = 0.4 * (hi - lo);
  const long n = long(seconds * rate);
  std::vector<double> compute(static_cast<std::size_t>(n)), period(static_cast<std::size_t>(n)), f(static_cast<std::size_t>(n));
  unsigned long outside = 0;
  timespec next;
  clock_gettime(CLOCK_MONOTONIC, &next);
  double last = now_s();
  for (long k = 0; k < n; ++k) {
    const double t = double(k) * Ts, w = 2 * M_PI * 0.25;
    const double q = mid + amp * std::sin(w * t), qd = amp * w * std::cos(w * t), qdd = -amp * w * w * std::sin(w * t);
    const double t0 = now_s();
    f[std::size_t(k)] = double(rt.step(typename Base::Scalar(q), typename Base::Scalar(qd), typename Base::Scalar(qdd)));
    const double t1 = now_s();
    outside += rt.status().outside_envelope;
    compute[std::size_t(k)] = t1 - t0;
    period[std::size_t(k)] = t0 - last;
    last = t0;
    next.tv_nsec += long(1e9 * Ts);
    while (next.tv_nsec >= 1000000000L) {
      next.tv_nsec -= 1000000000L;
      ++next.tv_sec;
    }
    clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &next, nullptr);
  }
  period.erase(period.begin());
  std::printf("realtime_loop: %s (%s, %s network), %ld periods at %.0f Hz\n", path.c_str(), Base::kKind,
              ff.has_network() ? "with" : "without", n, rate);
  print_stats("feedforward step", compute, 1e9, "ns");
  print_stats("loop period", period, 1e6, "us");
  double fr = 0;
  for (double v : f) fr += v * v;
  std::printf("  RMS(f) = %.4f, samples outside the training envelope: %lu, faults: %lu\n", std::sqrt(fr / double(n)), outside,
              rt.status().faults);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  std::string path;
  double seconds = 2.0, rate = 500.0;
  bool fixed = false;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&](const char* name) -> double {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "realtime_loop: %s needs a value\n", name);
        std::exit(2);
      }
      char* end = nullptr;
      const double v = std::strtod(argv[++i], &end);
      if (!end || *end || !(v > 0) || !std::isfinite(v)) {
        std::fprintf(stderr, "realtime_loop: %s expects a positive number, got '%s'\n", name, argv[i]);
        std::exit(2);
      }
      return v;
    };
    if (a == "--seconds") seconds = value("--seconds");
    else if (a == "--rate") rate = value("--rate");
    else if (a == "--fixed") fixed = true;
    else if (a == "--help" || a == "-h") {
      std::printf(
          "usage: realtime_loop MODEL.json [--seconds S] [--rate HZ] [--fixed]\n"
          "  --fixed  use the compile-time-sized 4-30-30-1 network (the model must match)\n");
      return 0;
    } else if (!a.empty() && a[0] == '-') {
      std::fprintf(stderr, "realtime_loop: unknown option '%s' (see --help)\n", a.c_str());
      return 2;
    } else path = a;
  }
  if (path.empty()) {
    std::fprintf(stderr, "usage: realtime_loop MODEL.json [--seconds S] [--rate HZ] [--fixed]\n");
    return 2;
  }
  try {
    const std::string kind = pgnn::peek_model_kind(path);
    if (kind == "roll_axis")
      return fixed ? run<pgnn::RollAxisModeld, pgnn::FixedMlp<double, 4, 30, 30>>(path, seconds, rate)
                   : run<pgnn::RollAxisModeld, pgnn::MlpEvaluator<double>>(path, seconds, rate);
    if (kind == "linear_axis")
      return fixed ? run<pgnn::LinearAxisModeld, pgnn::FixedMlp<double, 4, 30, 30>>(path, seconds, rate)
                   : run<pgnn::LinearAxisModeld, pgnn::MlpEvaluator<double>>(path, seconds, rate);
    std::fprintf(stderr, "realtime_loop: %s: unsupported physical model kind '%s'\n", path.c_str(), kind.c_str());
    return 2;
  } catch (const pgnn::Error& e) {
    std::fprintf(stderr, "realtime_loop: %s\n", e.what());
    return 1;
  }
}
