// Does the default preprocessing work on logs it was not tuned on? Generates synthetic logs across
// sample rates, encoders, noise levels, trajectory families, lengths, open and closed loop, linear
// and roll axis, with an exact physical model, and compares the physical fit's held-out residual
// (in units of the input noise) with the default cut-off against the best fixed cut-off in
// hindsight (a grid, 4 per octave).
//
//   robustness_eval [--quick] [--tune] [--margin X] [--only TEXT] [--scale X] [--seeds A B]
//     --quick  a CI-sized subset (seconds); --tune: the tuning seed 1 (default: report seeds
//     101..102, never used for a choice); --only TEXT: scenarios whose name contains TEXT.
// Per scenario: the record's first 80 % of kept samples fit, the last 20 % test; the model-based
// choice (choose_cutoff_by_model) sees only the first 80 % of rows.
#include <pgnn/models/augmented_model.hpp>
#include <pgnn/models/linear_axis_model.hpp>
#include <pgnn/models/roll_axis_model.hpp>
#include <pgnn/preprocess/cutoff_search.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <random>
#include <string>
#include <vector>

namespace {

using namespace pgnn;
constexpr double kPi = 3.14159265358979323846;

struct Scenario {
  std::string axis = "linear";   // linear | roll
  std::string loop = "open";     // open | closed
  std::string traj = "sines";    // sines | p2p | multisine
  double fs = 1000;
  double duration = 20;          // s
  double resolution = 1e-6;      // encoder quantum (m or rad)
  double pos_noise = 0;          // std before quantisation
  double u_noise = 0.02;         // input noise std
  bool reference = false;        // fit on the reference column (features reference)
  std::uint64_t seed = 1;
  std::string name() const {
    char b[200];
    std::snprintf(b, sizeof b, "%-6s %-6s %-9s fs=%-5g n=%-7.0f res=%-8.2g noise=%-8.2g %s", axis.c_str(), loop.c_str(),
                  traj.c_str(), fs, fs * duration, resolution, pos_noise, reference ? "ref" : "meas");
    return b;
  }
};

struct Motion1 {
  std::vector<double> q, qd, qdd;
};

// The reference trajectory, analytic.
Motion1 trajectory(const Scenario& s, std::mt19937_64& rng) {
  const std::size_t n = std::size_t(s.fs * s.duration);
  const double Ts = 1 / s.fs, amp = s.axis == "roll" ? 1.0 : 0.05;
  std::uniform_real_distribution<double> U(0, 1);
  Motion1 m{std::vector<double>(n), std::vector<double>(n), std::vector<double>(n)};
  if (s.traj == "p2p") {
    // Minimum-jerk moves with dwells: move i starts at start[i] and lasts dur[i].
    std::vector<double> start, dur, from, to;
    double t0 = 0, q0 = 0;
    while (t0 < s.duration) {
      const double d = 0.3 + 1.5 * U(rng), q1 = amp * (2 * U(rng) - 1);
      start.push_back(t0), dur.push_back(d), from.push_back(q0), to.push_back(q1);
      t0 += d + 0.2 + 0.8 * U(rng);
      q0 = q1;
    }
    std::size_t i = 0;
    for (std::size_t k = 0; k < n; ++k) {
      const double t = double(k) * Ts;
      while (i + 1 < start.size() && t >= start[i + 1]) ++i;
      const double a = from[i], b = to[i], d = dur[i];
      const double x = std::clamp((t - start[i]) / d, 0.0, 1.0);
      const bool moving = x > 0 && x < 1;
      m.q[k] = a + (b - a) * (10 * x * x * x - 15 * x * x * x * x + 6 * x * x * x * x * x);
      m.qd[k] = moving ? (b - a) / d * (30 * x * x - 60 * x * x * x + 30 * x * x * x * x) : 0;
      m.qdd[k] = moving ? (b - a) / (d * d) * (60 * x - 180 * x * x + 120 * x * x * x) : 0;
    }
    return m;
  }
  // Sums of sines: slow (0.05-0.6 Hz) or a multisine up to a third of Nyquist (fs / 6), position
  // amplitude falling as 1/f^2 so that every component has the same acceleration.
  const int K = s.traj == "sines" ? 4 : 12;
  const double f_lo = s.traj == "sines" ? 0.05 : 0.1, f_hi = s.traj == "sines" ? 0.6 : s.fs / 6;
  std::vector<double> f(K), a(K), ph(K);
  for (int i = 0; i < K; ++i) {
    f[i] = f_lo * std::pow(f_hi / f_lo, U(rng));
    a[i] = s.traj == "sines" ? amp / K : amp / K * std::pow(f_lo / f[i], 2.0);
    ph[i] = 2 * kPi * U(rng);
  }
  for (std::size_t k = 0; k < n; ++k) {
    const double t = double(k) * Ts;
    for (int i = 0; i < K; ++i) {
      const double w = 2 * kPi * f[i];
      m.q[k] += a[i] * std::sin(w * t + ph[i]);
      m.qd[k] += a[i] * w * std::cos(w * t + ph[i]);
      m.qdd[k] -= a[i] * w * w * std::sin(w * t + ph[i]);
    }
  }
  return m;
}

// The exact plants: linear axis u = M a + Fv v + Fc sgn(v) + off (Fc smoothed by v_eps as the model),
// roll axis u = M a + m g (y cos q - z sin q) cos phi + d v.
struct Plant {
  bool roll = false;
  double M = 2, Fv = 20, Fc = 1.5, off = 0.3, v_eps = 1e-4;  // linear axis [kg, N s/m, N, N]
  double m = 10, J = 2, d = 2.5, y = 0.022, z = -0.013, phi = 20 * kPi / 180;
  double inertia() const { return roll ? m * (y * y + z * z) + J : M; }
  double force(double q, double v, double a) const {
    if (roll) return inertia() * a + m * 9.81 * (y * std::cos(q) - z * std::sin(q)) * std::cos(phi) + d * v;
    return M * a + Fv * v + Fc * std::tanh(v / v_eps) + off;
  }
};

struct Log {
  preprocess::RawRecord raw, raw_head;  // whole record, first 80 % of rows
};

Log make_log(const Scenario& s) {
  std::mt19937_64 rng(s.seed * 7919 + std::hash<std::string>{}(s.name()));
  const Motion1 ref = trajectory(s, rng);
  Plant P;
  P.roll = s.axis == "roll";
  P.v_eps = 1e-3;  // linear axis: 2 % of the travel per second, the model's smoothing too
  const std::size_t n = ref.q.size();
  const double Ts = 1 / s.fs;
  std::normal_distribution<double> N01(0, 1);
  std::vector<double> qtrue(n), u(n);
  if (s.loop == "open") {
    for (std::size_t k = 0; k < n; ++k) qtrue[k] = ref.q[k], u[k] = P.force(ref.q[k], ref.qd[k], ref.qdd[k]);
  } else {
    // PD loop around the exact plant (RK4, 10 sub-steps), feedforward with a 20 % inertia error;
    // the input is held over each sample, so the logged input and the motion's average acceleration
    // over the sample agree to second order.
    const double wn = 2 * kPi * std::min(20.0, s.fs / 20), kp = P.inertia() * wn * wn, kd = 2 * 0.7 * wn * P.inertia();
    double x = ref.q[0], v = ref.qd[0];
    for (std::size_t k = 0; k < n; ++k) {
      qtrue[k] = x;
      const double qm = std::round(x / s.resolution) * s.resolution;
      const double uff = 0.8 * P.inertia() * ref.qdd[k] + (P.force(ref.q[k], ref.qd[k], 0));
      u[k] = uff + kp * (ref.q[k] - qm) + kd * (ref.qd[k] - v);
      const int sub = 10;
      const double h = Ts / sub;
      const auto acc = [&](double xx, double vv) { return (u[k] - P.force(xx, vv, 0)) / P.inertia(); };
      for (int i = 0; i < sub; ++i) {
        const double k1x = v, k1v = acc(x, v);
        const double k2x = v + h / 2 * k1v, k2v = acc(x + h / 2 * k1x, v + h / 2 * k1v);
        const double k3x = v + h / 2 * k2v, k3v = acc(x + h / 2 * k2x, v + h / 2 * k2v);
        const double k4x = v + h * k3v, k4v = acc(x + h * k3x, v + h * k3v);
        x += h / 6 * (k1x + 2 * k2x + 2 * k3x + k4x);
        v += h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v);
      }
    }
  }
  Log L;
  preprocess::RawRecord& r = L.raw;
  r.source = s.name();
  r.position.resize(n);
  r.input.resize(n);
  for (std::size_t k = 0; k < n; ++k) {
    r.position[k] = s.reference ? ref.q[k] : std::round((qtrue[k] + s.pos_noise * N01(rng)) / s.resolution) * s.resolution;
    r.input[k] = u[k] + s.u_noise * N01(rng);
  }
  L.raw_head = r;
  L.raw_head.position.resize(n * 8 / 10);
  L.raw_head.input.resize(n * 8 / 10);
  return L;
}

// Held-out RMS / input noise: fit on the first 80 % of the kept samples, test on the last 20 %.
template <class Base>
double heldout_ratio(const preprocess::PreparedRecord& r, const AugmentedModel<Base>& model, const VectorX<double>& z0,
                     const PhysicalFitOptions<double>& fo, double noise) {
  const Index n = r.size(), ntr = n * 8 / 10;
  if (ntr < 20 || n - ntr < 5) return INFINITY;
  const auto seg = [&](Index a, Index len) {
    return Motion<double>{r.motion.q.segment(a, len), r.motion.qd.segment(a, len), r.motion.qdd.segment(a, len)};
  };
  const auto f = fit_physical(model, seg(0, ntr), VectorX<double>(r.input.head(ntr)), z0, fo);
  const VectorX<double> e = model.evaluate(seg(ntr, n - ntr), f.zeta) - r.input.tail(n - ntr);
  return std::sqrt(e.squaredNorm() / double(e.size())) / noise;
}

struct Result {
  double dflt = 0, model = 0, best = 0, fc_default = 0, fc_model = 0, fc_best = 0;
};

template <class Base>
Result evaluate(const Scenario& s, const Log& L, const AugmentedModel<Base>& model, const VectorX<double>& z0,
                const PhysicalFitOptions<double>& fo, const preprocess::RecordOptions& base) {
  preprocess::RecordOptions o = base;
  o.dt = 1 / s.fs;
  Result R;
  const auto ratio = [&](const preprocess::RecordOptions& oo, double* fc) {
    try {
      const auto r = preprocess::prepare_record(L.raw, oo);
      if (fc) *fc = r.cutoff_hz;
      return heldout_ratio(r, model, z0, fo, s.u_noise);
    } catch (const Error&) {
      return double(INFINITY);
    }
  };
  R.dflt = ratio(o, &R.fc_default);
  R.best = INFINITY;
  for (double fc : preprocess::cutoff_grid(s.fs, L.raw.position.size(), 4)) {
    preprocess::RecordOptions oo = o;
    oo.cutoff_hz = fc;
    const double x = ratio(oo, nullptr);
    if (x < R.best) R.best = x, R.fc_best = fc;
  }
  auto score = preprocess::physical_validation_score(model, z0, fo);
  try {
    const auto ch = preprocess::choose_cutoff_by_model(L.raw_head, o, score);
    preprocess::RecordOptions oo = o;
    oo.cutoff_hz = ch.cutoff_hz;
    R.fc_model = ch.cutoff_hz;
    R.model = ratio(oo, nullptr);
  } catch (const Error&) {
    R.model = INFINITY;
  }
  return R;
}

std::vector<Scenario> scenarios(bool quick, std::uint64_t seed) {
  std::vector<Scenario> out;
  const auto add = [&](Scenario s) {
    s.seed = seed;
    out.push_back(s);
  };
  if (quick) {
    Scenario s;
    s.axis = "roll", s.fs = 500, s.duration = 60, s.resolution = 0.0119 * kPi / 180, s.traj = "sines";
    add(s);  // the log of the README's first problem
    s.axis = "linear", s.fs = 1000, s.duration = 5, s.resolution = 1e-6, s.traj = "p2p";
    add(s);
    s.traj = "multisine", s.fs = 200, s.duration = 10, s.resolution = 1e-7;
    add(s);
    return out;
  }
  for (const char* axis : {"linear", "roll"})
    for (const char* loop : {"open", "closed"})
      for (double fs : {200.0, 1000.0, 5000.0})
        for (const char* traj : {"sines", "p2p", "multisine"})
          for (int enc = 0; enc < 2; ++enc)
            for (int noise = 0; noise < 2; ++noise) {
              Scenario s;
              s.axis = axis, s.loop = loop, s.fs = fs, s.traj = traj;
              if (s.axis == "roll" && s.loop == "closed") continue;  // closed loop: the linear axis
              const double unit = s.axis == "roll" ? 1.0 : 0.05;   // rad or m of travel
              s.resolution = unit * (enc ? 2e-4 : 2e-7);
              s.pos_noise = noise ? unit * 2e-5 : 0.0;
              s.duration = std::clamp(10000.0 / fs * (1 + (enc + noise + int(fs) / 1000) % 3), 10.0, 60.0);
              if (std::string(traj) == "multisine") s.duration = 2000 / fs * (1 + enc);  // 2e3 .. 4e3 samples
              add(s);
            }
  Scenario big;  // one long record
  big.axis = "linear", big.fs = 5000, big.duration = 200, big.traj = "p2p", big.resolution = 1e-6;
  add(big);
  Scenario ref = big;  // the reference column: no measurement noise at all
  ref.duration = 20, ref.reference = true, ref.loop = "closed";
  add(ref);
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  bool quick = false, tune = false;
  std::string only;
  preprocess::RecordOptions base;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--quick")) quick = true;
    else if (!std::strcmp(argv[i], "--tune")) tune = true;
    else if (!std::strcmp(argv[i], "--only") && i + 1 < argc) only = argv[++i];
    else if (!std::strcmp(argv[i], "--margin") && i + 1 < argc) base.criterion.margin = std::atof(argv[++i]);
    else if (!std::strcmp(argv[i], "--scale") && i + 1 < argc) base.criterion.scale = std::atof(argv[++i]);
    else {
      std::fprintf(stderr, "usage: robustness_eval [--quick] [--tune] [--margin X] [--only TEXT] [--scale X]\n");
      return 2;
    }
  }
  const std::vector<std::uint64_t> seeds = tune ? std::vector<std::uint64_t>{1} : std::vector<std::uint64_t>{101, 102};
  std::printf("# seeds %s: %s (tuning seed 1, report seeds 101..102); criterion margin %g, scale %g\n",
              tune ? "tuning" : "report", quick ? "first only (--quick)" : "all", base.criterion.margin, base.criterion.scale);
  std::printf("# held-out RMS / input noise: model-free (library default without a model) | model-based (the pgnn fit "
              "and discover default) | best fixed cut-off in hindsight; cut-offs [Hz]\n");
  int total = 0, within = 0, within_model = 0;
  double worst = 0, worst_model = 0;
  const auto t0 = std::chrono::steady_clock::now();
  for (std::uint64_t seed : seeds) {
    for (const Scenario& s : scenarios(quick, seed)) {
      if (!only.empty() && s.name().find(only) == std::string::npos) continue;
      const Log L = make_log(s);
      Result R;
      if (s.axis == "roll") {
        AugmentedModel<RollAxisModel<double>> model;
        model.base.set_phi(20 * kPi / 180);
        VectorX<double> z0(5);
        z0 << 10, 1, 1, 0.05, 0.05;
        PhysicalFitOptions<double> fo;
        for (double y : {-0.05, 0.05})
          for (double z : {-0.05, 0.05}) fo.zn_candidates.push_back((VectorX<double>(2) << y, z).finished());
        R = evaluate(s, L, model, z0, fo, base);
      } else {
        AugmentedModel<LinearAxisModel<double>> model;
        model.base.v_eps = 1e-3;
        R = evaluate(s, L, model, VectorX<double>::Zero(4), PhysicalFitOptions<double>{}, base);
      }
      const double q = R.dflt / R.best, qm = R.model / R.best;
      ++total;
      within += q <= 1.2;
      within_model += qm <= 1.2;
      worst = std::max(worst, q);
      worst_model = std::max(worst_model, qm);
      std::printf("%s seed %-3llu | %7.3f %7.3f %7.3f | %8.4g %8.4g %8.4g%s\n", s.name().c_str(),
                  (unsigned long long)seed, R.dflt, R.model, R.best, R.fc_default, R.fc_model, R.fc_best,
                  qm > 1.2 ? "  <- model-based > 1.2x best" : "");
      std::fflush(stdout);
    }
    if (quick) break;
  }
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::printf("# %d scenarios, within 1.2x of the best in hindsight: model-free %d (%.1f %%), worst %.2fx; "
              "model-based (tool default) %d (%.1f %%), worst %.2fx; %.0f s\n",
              total, within, 100.0 * within / total, worst, within_model, 100.0 * within_model / total, worst_model, secs);
  return 0;
}
