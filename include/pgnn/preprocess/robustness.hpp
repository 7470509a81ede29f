#pragma once
// Synthetic logs with an exact physical model, to check a cut-off rule on logs it was not tuned
// on: linear axis (M a + Fv v + Fc tanh(v / 1e-3) + offset) open loop and in a PD loop, roll axis
// (the paper's model) open loop; 200 Hz to 5 kHz; fine and coarse encoders; with and without white
// position noise; slow sines, minimum-jerk point-to-point moves with dwells, multisines from 2/T
// (T the record's length) to fs/6; 2e3 to 1e6 samples; one reference-column record. Each scenario
// has a training record and an independent test record (another trajectory draw and noise).
// evaluate_scenario() gives the held-out residual (fit on the training record, RMS on the test
// record's rows that every cut-off compared keeps, in units of the input noise) of the default
// cut-off (the model-based choice on the training record, the model-free rule where it fails or
// is unreliable: what pgnn fit and discover do), of the model-free rule alone and of the best
// fixed cut-off in hindsight. With further test records (evaluate_scenario's more_tests), the
// same figures pooled over all test records, where one record's best cut-off scatters with its
// trajectory draw. examples/robustness_eval.cpp runs them all; tests run a few.
//
//   for (const auto& s : robustness::scenarios(false, seed)) auto r = robustness::evaluate_scenario(s);
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <functional>
#include <random>
#include <string>
#include <vector>

#include "../models/augmented_model.hpp"
#include "../models/linear_axis_model.hpp"
#include "../models/roll_axis_model.hpp"
#include "cutoff_search.hpp"

namespace pgnn::preprocess::robustness {

constexpr double kPi = 3.14159265358979323846;

struct Scenario {
  std::string axis = "linear";  // linear | roll
  std::string loop = "open";    // open | closed
  std::string traj = "sines";   // sines | p2p | multisine
  double fs = 1000;
  double duration = 20;      // s
  double resolution = 1e-6;  // encoder quantum (m or rad)
  double pos_noise = 0;      // std before quantisation
  double u_noise = 0.02;     // input noise std
  bool reference = false;    // fit on the reference column (features reference)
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
inline Motion1 trajectory(const Scenario& s, std::mt19937_64& rng) {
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
  // amplitude falling as 1/f^2 so that every component has the same acceleration. The multisine's
  // lowest frequency fits twice into the record: from 0.1 Hz, a 0.4 s record was a slow drift
  // (the velocity never reversed, so Coulomb friction and offset could not be told apart, and the
  // test record's error was the fit's arbitrary split, whatever the cut-off).
  const int K = s.traj == "sines" ? 4 : 12;
  const double f_lo = s.traj == "sines" ? 0.05 : std::max(0.1, 2 / s.duration), f_hi = s.traj == "sines" ? 0.6 : s.fs / 6;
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

// One record of the scenario; stream 0 is the training record, stream 1 an independent test record
// (its own trajectory draw and noise).
inline RawRecord make_record(const Scenario& s, std::uint64_t stream) {
  std::mt19937_64 rng(s.seed * 7919 + std::hash<std::string>{}(s.name()) + stream * 104729);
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
  RawRecord r;
  r.source = s.name();
  r.position.resize(n);
  r.input.resize(n);
  for (std::size_t k = 0; k < n; ++k) {
    r.position[k] = s.reference ? ref.q[k] : std::round((qtrue[k] + s.pos_noise * N01(rng)) / s.resolution) * s.resolution;
    r.input[k] = u[k] + s.u_noise * N01(rng);
  }
  return r;
}

struct Log {
  RawRecord train, test;
  std::vector<RawRecord> more;        // further independent test records (streams 2, 3, ...)
  std::vector<RawRecord> train_more;  // further training records (streams 1000, 1001, ...)
  std::vector<RawRecord> training() const {
    std::vector<RawRecord> t{train};
    t.insert(t.end(), train_more.begin(), train_more.end());
    return t;
  }
};

// `more` further test records: one test record measures the error on one further trajectory draw,
// which scatters with the draw (few moves in a short record); the pool of all of them estimates the
// error on the scenario's logs in general.
// `train_more` further training records: the fit and the cut-off choice use all training records, as
// pgnn fit does with --data given more than once.
inline Log make_log(const Scenario& s, int more = 0, int train_more = 0) {
  Log L{make_record(s, 0), make_record(s, 1), {}, {}};
  for (int k = 0; k < more; ++k) L.more.push_back(make_record(s, std::uint64_t(2 + k)));
  for (int k = 0; k < train_more; ++k) L.train_more.push_back(make_record(s, std::uint64_t(1000 + k)));
  return L;
}

// Held-out RMS / input noise at one cut-off: the physical model fitted on every kept sample of the
// training records, tested on each test record's rows [edge, n - edge), the same rows for every
// cut-off compared (edge: the largest of their edges), so that cut-offs are not compared on
// different samples. `first`: the test record; `pooled`: the RMS over it and the further ones.
struct Heldout {
  double first = INFINITY, pooled = INFINITY;
};

template <class Base>
Heldout heldout_ratio(const Log& L, const RecordOptions& o, std::size_t edge, const AugmentedModel<Base>& model,
                      const VectorX<double>& z0, const PhysicalFitOptions<double>& fo, double noise) {
  Heldout h;
  try {
    const PreparedRecords tr = prepare_records(L.training(), o);
    if (tr.motion.size() < 20) return h;
    const auto f = fit_physical(model, tr.motion, tr.input, z0, fo);
    double sse = 0, count = 0;
    for (std::size_t k = 0; k <= L.more.size(); ++k) {
      const RawRecord& raw = k == 0 ? L.test : L.more[k - 1];
      const PreparedRecord te = prepare_record(raw, o);
      const std::size_t n = raw.position.size(), a = std::max(edge, te.edge_begin),
                        b = std::min(n - std::min(n, edge), n - te.edge_end);
      if (b < a + 5) return h;
      const Index k0 = Index(a - te.edge_begin), len = Index(b - a);
      const Motion<double> mt{te.motion.q.segment(k0, len), te.motion.qd.segment(k0, len), te.motion.qdd.segment(k0, len)};
      const double e2 = (model.evaluate(mt, f.zeta) - te.input.segment(k0, len)).squaredNorm();
      if (k == 0) h.first = std::sqrt(e2 / double(len)) / noise;
      sse += e2, count += double(len);
    }
    h.pooled = std::sqrt(sse / count) / noise;
  } catch (const Error&) {
    h = Heldout{};
  }
  return h;
}

struct Result {
  double dflt = 0, free = 0, best = 0, fc_default = 0, fc_free = 0, fc_best = 0;
  // Over the pool of test records (Log::more): the default's and the best fixed cut-off's.
  double dflt_pooled = 0, best_pooled = 0, fc_best_pooled = 0;
  // The test record's figure at fc_best_pooled: what a choice knowing the scenario's best fixed
  // cut-off for its logs in general scores on the one test record (compare with best).
  double oracle = 0;
  // The pool's figure at fc_best, the test record's own best cut-off: what knowing one record's best
  // exactly buys on the scenario's logs in general (compare with best_pooled): a ceiling for any
  // rule that learns the cut-off from one record.
  double own_pooled = 0;
  // check_derivative_noise warns at the default cut-off on the training record (as pgnn fit does).
  bool noise_warned = false;
  bool fallback = false;  // the model-based choice failed; the default is the model-free rule
  bool limited = false;   // the choice says the record's length limited the smoothing (ModelCutoffChoice::limit)
  bool extended = false;  // the choice lies below the floor of the search's grid (a clear gain there)
};

struct SearchSettings {
  ModelCutoffOptions search;
  int blocks = 10, folds = 5;
  bool unreliable_fallback = true;  // as the tool: the model-free rule where the choice is unreliable
};

template <class Base>
Result evaluate(const Scenario& s, const Log& L, const AugmentedModel<Base>& model, const VectorX<double>& z0,
                const PhysicalFitOptions<double>& fo, const RecordOptions& base, const SearchSettings& ss) {
  RecordOptions o = base;
  o.dt = 1 / s.fs;
  Result R;
  // Best in hindsight: 4 per octave from an octave below the lowest cut-off either rule may choose.
  const std::vector<RawRecord> training = L.training();
  std::size_t n = L.train.position.size();
  for (const RawRecord& r : training) n = std::min(n, r.position.size());
  const std::vector<double> grid = cutoff_grid(s.fs, n, 4, std::min(1.0, 2 * std::max(0.125, ss.search.settling_fraction)));
  const std::size_t edge = settling_samples(signal::butter_lowpass(o.filter_order, grid.front(), s.fs), 1e-3) + 2;
  const auto at = [&](double fc) {
    RecordOptions oo = o;
    oo.cutoff_hz = fc;
    return heldout_ratio(L, oo, edge, model, z0, fo, s.u_noise);
  };
  R.best = R.best_pooled = INFINITY;
  for (double fc : grid) {
    const Heldout h = at(fc);
    if (h.first < R.best) R.best = h.first, R.fc_best = fc, R.own_pooled = h.pooled;
    if (h.pooled < R.best_pooled) R.best_pooled = h.pooled, R.fc_best_pooled = fc, R.oracle = h.first;
  }
  try {
    R.fc_free = prepare_record(L.train, o).cutoff_hz;
    R.free = at(R.fc_free).first;
  } catch (const Error&) {
    R.free = INFINITY;
  }
  // The tool's default (examples/cli/cutoff.hpp): the model-based choice on the training record,
  // the model-free rule where it finds no finite residual or is unreliable.
  auto score = physical_validation_score(model, z0, fo);
  score.blocks = ss.blocks, score.folds = ss.folds;
  ModelCutoffChoice c;
  try {
    c = choose_cutoff_by_model(training, o, score, {}, ss.search);
  } catch (const Error&) {
    R.fallback = true;
  }
  R.fallback = R.fallback || (!c.reliable() && ss.unreliable_fallback);
  R.fc_default = R.fallback ? R.fc_free : c.cutoff_hz;
  if (!R.fallback) {
    R.limited = !c.limit.empty();
    R.extended = c.cutoff_hz < cutoff_grid(s.fs, n, ss.search.per_octave, ss.search.settling_fraction).front();
  }
  const Heldout h = at(R.fc_default);
  R.dflt = h.first, R.dflt_pooled = h.pooled;
  RecordOptions od = o;
  od.cutoff_hz = R.fc_default;
  try {
    R.noise_warned = !check_derivative_noise(model, z0, L.train, od, fo).empty();
  } catch (const Error&) {
    // The fit failed at this cut-off: no warning, as in pgnn fit (the fit reports the failure).
  }
  return R;
}

inline std::vector<Scenario> scenarios(bool quick, std::uint64_t seed) {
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
              const double unit = s.axis == "roll" ? 1.0 : 0.05;     // rad or m of travel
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

// One scenario end to end, with the model the log was made with.
// more_tests: further test records pooled into Result's *_pooled figures (0: the test record alone).
// train_more: further training records (Log::train_more).
inline Result evaluate_scenario(const Scenario& s, const RecordOptions& base = {}, const SearchSettings& ss = {},
                                int more_tests = 0, int train_more = 0) {
  const Log L = make_log(s, more_tests, train_more);
  if (s.axis == "roll") {
    AugmentedModel<RollAxisModel<double>> model;
    model.base.set_phi(20 * kPi / 180);
    const VectorX<double> z0 = RollAxisModel<double>::initial_guess();
    PhysicalFitOptions<double> fo;
    for (double y : {-0.05, 0.05})
      for (double z : {-0.05, 0.05}) fo.zn_candidates.push_back((VectorX<double>(2) << y, z).finished());
    return evaluate(s, L, model, z0, fo, base, ss);
  }
  AugmentedModel<LinearAxisModel<double>> model;
  model.base.v_eps = 1e-3;
  return evaluate(s, L, model, VectorX<double>::Zero(4), PhysicalFitOptions<double>{}, base, ss);
}

}  // namespace pgnn::preprocess::robustness
