#pragma once
// The roll-axis experiment of Kon et al. (IFAC 2023) in simulation, as reusable pieces:
//   data set by feedback control (optionally refined by ILC) -> 80/10/10 split -> physical fit ->
//   default PGNN (lambda = 0) and PGNN-OP (lambda = 0.1) -> residual table on the test split ->
//   closed-loop tracking on the evaluation trajectory -> anomaly monitor on u_fb.
// The demo (examples/roll_axis_experiment.cpp) runs this for several seeds and prints the tables;
// tests/test_experiment.cpp runs it on a shortened trajectory.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include <pgnn/feedforward/pgnn_feedforward.hpp>
#include <pgnn/fit/physical_fit.hpp>
#include <pgnn/fit/starting_fit.hpp>
#include <pgnn/metrics.hpp>
#include <pgnn/rows.hpp>
#include <pgnn/models/roll_axis_model.hpp>
#include <pgnn/op/op_regularizer.hpp>
#include <pgnn/realtime/realtime_feedforward.hpp>
#include <pgnn/signal/butterworth.hpp>
#include <pgnn/sim/closed_loop.hpp>
#include <pgnn/sim/roll_axis_plant.hpp>
#include <pgnn/sim/trajectory.hpp>
#include <pgnn/train/split.hpp>
#include <pgnn/train/trainer.hpp>

namespace pgnn::experiment {

using Base = RollAxisModeld;
using Model = AugmentedModel<Base>;
using Feedforward = PgnnFeedforward<Base>;
using Plant = sim::RollAxisPlant<double>;
using Trajectory = sim::Trajectory<double>;
using Record = sim::SimulationRecord<double>;

// PD gains of the demo: chosen so that feedback alone tracks the evaluation trajectory about as
// well as the paper's machine does (Table 1: 0.52 deg RMS) and the encoder-count noise that the
// derivative path puts into u_fb (~0.035 V RMS above 30 Hz) is of the order of the paper's PGNN
// residual (0.038 V). The simulator's default (600 V/rad, 30 V s/rad, 15 Hz) is a stiffer loop
// whose u_fb noise (~0.18 V RMS) alone would exceed the paper's physical-model residual budget.
// The derivative acts on the error, as in the motion-control PD C(s) = kp + kd s / (1 + s / w_f):
// with the derivative of the measurement only through the 6 Hz filter (26 ms lag) and the raw
// reference velocity, the loop fought every acceleration (kd a / (2 pi 6 Hz) ~ 0.1-0.2 V), so even
// the plant's exact inverse dynamics as feedforward tracked only to 0.023 deg RMS; on the error it
// tracks to 0.0035 deg, the encoder's quantisation (0.0119 deg / sqrt(12)).
inline sim::PdGains<double> demo_gains() {
  sim::PdGains<double> g;
  g.kp = 200.0;                  // V/rad: omega_n ~ 10.5 rad/s with M ~ 1.8 V s^2/rad
  g.kd = 12.0;                   // V s/rad: damping ratio ~ 0.4 together with d
  g.derivative_cutoff_hz = 6.0;  // first-order filter on the difference of the error
  g.derivative_of_error = true;  // C(s) = kp + kd s / (1 + s / w_f) on e = theta_d - theta_m
  return g;
}

struct Config {
  sim::RollAxisParameters<double> plant{};
  sim::PdGains<double> gains{};
  std::uint64_t training_trajectory_seed = 1;
  std::uint64_t evaluation_trajectory_seed = 2;
  std::uint64_t monitor_trajectory_seed = 3;  // second collision-free run for false alarms
  // Hyper-parameters are chosen (roll_axis_experiment --select) on the validation split and on the
  // selection trajectory (sim::make_selection_trajectory) with the selection seeds; the tables use
  // the test split, the evaluation trajectory and the report seeds 1..N (N <= 100), never used for
  // a choice.
  std::uint64_t selection_trajectory_seed = 4;
  std::vector<std::uint64_t> selection_seeds = {101, 102};

  // Data set: ILC refinement of the feedforward on the training trajectory. 0: feedback only.
  // Chosen by --select from {4, 8} (see docs/roll_axis_selection.md).
  int ilc_iterations = 8;
  double ilc_cutoff_hz = 8.0;  // zero-phase Q filter of each ILC update (2nd order, forward-backward)

  // Training (lambda and subspace are set per feedforward).
  TrainOptions<double> train{};

  // Anomaly monitor: a half-sine collision torque on the evaluation trajectory.
  double collision_time = 0.0;        // s; <= 0: in the middle of the longest constant-velocity move
  double collision_duration = 0.15;   // s
  double collision_amplitude = -0.8;  // V (opposes a positive move; sign chosen from the move)
  double monitor_margin = 1.25;       // threshold = margin * max |u_fb| on a collision-free run
  double monitor_holdoff = 0.1;       // s: alarms closer than this are one event

  Config() {
    gains = demo_gains();
    // Batch size fixed; learning rate, warm-up (evaluations before min_iterations do not count
    // towards patience; 0 = the trainer's automatic warm-up) and ILC trials chosen by --select
    // from {1e-3, 3e-3} x {0, 2000, 8000} x {4, 8} on the selection seeds and trajectory only.
    train.batch_size = 256;
    train.adam.learning_rate = 1e-3;
    train.max_iterations = 60000;
    // Validation every epoch (the trainer's default), patience 5 epochs.
    train.eval_interval = 0;
    train.patience = 5;
    train.min_iterations = 8000;
    train.hidden = {30, 30};
  }
};

// ------------------------------------------------------------------------------------------------
// Hyper-parameter selection: one grid point (batch size fixed) and its figures per selection seed.
struct SelectionRow {
  long warmup = 0;                    // TrainOptions::min_iterations
  int ilc_trials = 0;                 // Config::ilc_iterations
  double learning_rate = 0;           // Adam
  std::vector<double> val_rms;        // PGNN-OP: RMS(u_hat - f) on the validation split [V]
  std::vector<double> track_rms_deg;  // PGNN-OP: tracking RMS on the selection trajectory [deg]
  std::vector<long> best_iteration;
};

inline double mean_of(const std::vector<double>& v) {
  double s = 0;
  for (double x : v) s += x;
  return v.empty() ? 0.0 : s / double(v.size());
}

// The rule: the lowest mean tracking RMS on the selection trajectory (the demo's purpose); among the
// rows within `tolerance` (relative) of it, which seed-to-seed scatter cannot separate, the lowest
// mean validation residual; on an exact tie the first row (the grid is listed cheapest first).
// Returns the index of the chosen row.
inline std::size_t choose_row(const std::vector<SelectionRow>& rows, double tolerance = 0.05) {
  if (rows.empty()) throw Error("choose_row: no selection rows");
  double best = mean_of(rows[0].track_rms_deg);
  for (const auto& r : rows) best = std::min(best, mean_of(r.track_rms_deg));
  std::size_t pick = rows.size();
  for (std::size_t i = 0; i < rows.size(); ++i) {
    if (mean_of(rows[i].track_rms_deg) > best * (1 + tolerance)) continue;
    if (pick == rows.size() || mean_of(rows[i].val_rms) < mean_of(rows[pick].val_rms)) pick = i;
  }
  return pick;
}

// Plays back a stored input sequence through the real-time feedforward interface.
struct PlaybackFeedforward {
  const std::vector<double>* u = nullptr;
  std::size_t k = 0;
  double step(double, double, double) noexcept {
    const double v = (u && k < u->size()) ? (*u)[k] : 0.0;
    ++k;
    return v;
  }
  void reset() noexcept { k = 0; }
};

// The first samples of a trajectory, up to at most n, cut in a dwell (at rest) so that the
// shortened reference still ends stationary.
inline Trajectory truncate(Trajectory tr, std::size_t n) {
  if (n == 0 || n >= tr.size()) return tr;
  while (n > 1 && (tr.dtheta[n - 1] != 0.0 || tr.ddtheta[n - 1] != 0.0)) --n;
  tr.theta.resize(n);
  tr.dtheta.resize(n);
  tr.ddtheta.resize(n);
  return tr;
}

inline Motion<double> motion_of(const Trajectory& tr) {
  const auto n = Index(tr.size());
  Motion<double> m{VectorX<double>(n), VectorX<double>(n), VectorX<double>(n)};
  for (Index k = 0; k < n; ++k) {
    m.q(k) = tr.theta[std::size_t(k)];
    m.qd(k) = tr.dtheta[std::size_t(k)];
    m.qdd(k) = tr.ddtheta[std::size_t(k)];
  }
  return m;
}

inline VectorX<double> to_vector(const std::vector<double>& v) {
  return Eigen::Map<const VectorX<double>>(v.data(), Index(v.size()));
}

inline Model make_model(const Config& c) {
  Model model;
  model.base.set_phi(c.plant.phi);  // known angulation of the other axis
  model.base.set_gravity(c.plant.g);
  return model;
}

// The simulator's true zeta = [m, J_xx, d, y, z] of the paper's model.
inline VectorX<double> true_zeta(const Config& c) {
  VectorX<double> z(5);
  z << c.plant.m, c.plant.J, c.plant.d, c.plant.y, c.plant.z;
  return z;
}

// ------------------------------------------------------------------------------------------------
// Data set
struct DataSet {
  Trajectory ref;
  Record record;                      // the last (used) trial
  Motion<double> motion;              // features: the reference theta_d, dtheta_d, ddtheta_d
  VectorX<double> u;                  // u_hat: the applied input
  std::vector<double> trial_rms_deg;  // tracking RMS per ILC trial (trial 0: feedback only)
};

// Feedback control on the reference, then `ilc_iterations` ILC trials with
//   u_ff <- u_ff + Q[ u_fb + f_M(theta_d) - f_M(theta) ]
// where f_M is the physical model fitted to trial 0 and theta the zero-phase filtered measurement:
// u_ff + u_fb is the input that produced the measured motion; adding the model's
// (reference - measured) inverse dynamics moves it to the input for the reference. Q is a
// zero-phase low-pass.
inline DataSet make_dataset(const Plant& plant, const Trajectory& ref, const Config& c, std::uint64_t noise_seed) {
  DataSet ds;
  ds.ref = ref;
  ds.motion = motion_of(ref);
  const std::size_t n = ref.size();
  std::vector<double> uff(n, 0.0);
  const Model model = make_model(c);
  VectorX<double> zeta;
  const auto q_filter = signal::butter_lowpass(2, c.ilc_cutoff_hz, 1.0 / ref.Ts);
  for (int trial = 0; trial <= c.ilc_iterations; ++trial) {
    sim::SimulationOptions<double> so;
    so.gains = c.gains;
    so.seed = noise_seed * 1000003ull + std::uint64_t(trial);
    ds.record = sim::simulate(plant, ref, PlaybackFeedforward{&uff, 0}, so);
    ds.trial_rms_deg.push_back(ds.record.error_rms_deg());
    if (trial == c.ilc_iterations) break;
    const VectorX<double> u = to_vector(ds.record.u);
    if (trial == 0) {
      zeta = starting_fit(model, ds.motion, u, VectorX<double>(RollAxisModel<double>::initial_guess())).zeta;
    }
    const std::vector<double> th = signal::filtfilt(q_filter, ds.record.theta_meas);
    const Motion<double> meas{to_vector(th), to_vector(signal::central_difference(th, ref.Ts)),
                              to_vector(signal::second_difference(th, ref.Ts))};
    const VectorX<double> corr = model.evaluate(ds.motion, zeta) - model.evaluate(meas, zeta);
    std::vector<double> inc(n);
    for (std::size_t k = 0; k < n; ++k) inc[k] = ds.record.u[k] - uff[k] + corr(Index(k));
    inc = signal::filtfilt(q_filter, inc);
    for (std::size_t k = 0; k < n; ++k) uff[k] += inc[k];
  }
  ds.u = to_vector(ds.record.u);
  return ds;
}

// ------------------------------------------------------------------------------------------------
// Feedforwards and their residuals
struct Residual {
  Norms eps;                  // of eps = u_hat - f on the test split
  Norms moving, standstill;   // eps on the test samples where the reference moves / is at rest
  double rms_fc = 0;          // RMS(f_C) on the test split
  double inside = 0;          // ||P_U1 f_C|| / ||f_C|| on the training split
  double inside_tangent = 0;  // the same for the tangent subspace
};

// The reference is at rest (a dwell) at sample k: theta_d' = theta_d'' = 0 exactly. Everything else,
// including the jerk-limited start and end of a move, counts as moving.
inline bool at_rest(const Motion<double>& m, Index k) { return m.qd(k) == 0.0 && m.qdd(k) == 0.0; }

// Samples of idx where the reference moves (first) and is at rest (second).
inline std::pair<std::vector<Index>, std::vector<Index>> split_by_motion(const Motion<double>& m, const std::vector<Index>& idx) {
  std::pair<std::vector<Index>, std::vector<Index>> o;
  for (Index k : idx) (at_rest(m, k) ? o.second : o.first).push_back(k);
  return o;
}

// Norms of eps on idx, all / moving / at rest.
struct SplitNorms {
  Norms all, moving, standstill;
  double standstill_fraction = 0;
};
inline SplitNorms split_norms(const VectorX<double>& eps, const Motion<double>& m, const std::vector<Index>& idx) {
  SplitNorms o;
  const auto parts = split_by_motion(m, idx);
  o.all = norms(select_rows(eps, idx));
  o.moving = norms(select_rows(eps, parts.first));
  o.standstill = norms(select_rows(eps, parts.second));
  o.standstill_fraction = idx.empty() ? 0.0 : double(parts.second.size()) / double(idx.size());
  return o;
}

struct Trained {
  Feedforward ff;
  TrainResult train;
  Residual residual;
  std::vector<std::pair<std::string, double>> combinations;
};

struct Fitted {
  Split split;
  PhysicalFit<double> fit;
  Trained physical;
  OpBasis<double> basis_regressor, basis_tangent;  // over the training split
};

inline Residual residual_of(const Feedforward& ff, const DataSet& ds, const Fitted& f) {
  const auto out = ff.evaluate(ds.motion);
  Residual r;
  const SplitNorms sn = split_norms(ds.u - out.f, ds.motion, f.split.test);
  r.eps = sn.all;
  r.moving = sn.moving;
  r.standstill = sn.standstill;
  r.rms_fc = rms(select_rows(out.f_C, f.split.test));
  const VectorX<double> fc_tr = select_rows(out.f_C, f.split.train);
  r.inside = f.basis_regressor.fraction_inside(fc_tr);
  r.inside_tangent = f.basis_tangent.fraction_inside(fc_tr);
  return r;
}

// RMS(u_hat - f) on the validation split: the residual that may be used to choose hyper-parameters.
inline double validation_rms(const Feedforward& ff, const DataSet& ds, const Fitted& f) {
  const auto out = ff.evaluate(ds.motion);
  return rms(select_rows(VectorX<double>(ds.u - out.f), f.split.validation));
}

inline Fitted fit_physical_model(const DataSet& ds, const Config& c) {
  Fitted f;
  f.split = make_split(ds.motion.size(), SplitOptions{});
  const Model model = make_model(c);
  const Motion<double> mtr = select_rows(ds.motion, f.split.train);
  f.fit = starting_fit(model, mtr, select_rows(ds.u, f.split.train), VectorX<double>(RollAxisModel<double>::initial_guess()));
  f.physical.ff.model = model;
  f.physical.ff.zeta = f.fit.zeta;
  f.physical.ff.sample_time = ds.ref.Ts;
  f.physical.ff.envelope = Envelope<double>::of(ds.motion, f.split.train);
  f.physical.ff.method = "physical";
  f.basis_regressor = OpBasis<double>::from_columns(model.regressor(mtr, f.fit.zeta.tail(2)));
  f.basis_tangent = OpBasis<double>::from_columns(model.jacobian(mtr, f.fit.zeta));
  f.physical.residual = residual_of(f.physical.ff, ds, f);
  f.physical.combinations = Base::combinations(f.fit.zeta);
  return f;
}

struct Variant {
  std::string name;  // pgnn_ls, pgnn_op, pgnn_op_tangent, pgnn_op_exact
  double lambda = 0;
  OpSubspace subspace = OpSubspace::regressor;
  bool exact = false;
};

inline Trained train_variant(const DataSet& ds, const Fitted& f, const Config& c, const Variant& v, std::uint64_t seed,
                             const ProgressCallback& cb = {}) {
  Trained t;
  t.ff = f.physical.ff;
  TrainOptions<double> o = c.train;
  o.lambda = v.lambda;
  o.subspace = v.subspace;
  o.op_exact = v.exact;
  o.seed = seed;
  t.train = train_pgnn(t.ff, ds.motion, ds.u, f.split, o, cb);
  t.ff.sample_time = ds.ref.Ts;
  t.residual = residual_of(t.ff, ds, f);
  t.combinations = Base::combinations(t.ff.zeta);
  return t;
}

// Every `factor`-th sample of a data set (same reference grid, Ts * factor apart). The exact OP
// gradient costs a pass of the network over all training samples per step, so the cached-vs-exact
// comparison runs on a decimated copy of the data set.
inline DataSet decimate(const DataSet& ds, std::size_t factor) {
  DataSet o;
  std::vector<Index> idx;
  for (std::size_t k = 0; k < ds.ref.size(); k += std::max<std::size_t>(1, factor)) idx.push_back(Index(k));
  o.ref.Ts = ds.ref.Ts * double(std::max<std::size_t>(1, factor));
  for (Index k : idx) {
    o.ref.theta.push_back(ds.ref.theta[std::size_t(k)]);
    o.ref.dtheta.push_back(ds.ref.dtheta[std::size_t(k)]);
    o.ref.ddtheta.push_back(ds.ref.ddtheta[std::size_t(k)]);
  }
  // A record at the lower rate, not rows of the original: no seams where the rows skip samples.
  o.motion = Motion<double>{select_rows(ds.motion.q, idx), select_rows(ds.motion.qd, idx), select_rows(ds.motion.qdd, idx)};
  o.u = select_rows(ds.u, idx);
  o.trial_rms_deg = ds.trial_rms_deg;
  return o;
}

// ------------------------------------------------------------------------------------------------
// Oracle: the plant's exact inverse dynamics (rigid body + cable + friction, true parameters)
// evaluated on the reference. As a feedforward it is the best function of the reference alone that
// the simulator admits; its residual against u_hat shows how much of u_hat is not inverse dynamics
// of the reference (stiction holding force after the ILC, the feedback's reaction to noise).
inline VectorX<double> oracle_input(const Plant& plant, const Motion<double>& m) {
  VectorX<double> f(m.size());
  for (Index k = 0; k < m.size(); ++k) f(k) = plant.inverse_dynamics(m.q(k), m.qd(k), m.qdd(k));
  return f;
}

struct OracleFeedforward {
  const Plant* plant = nullptr;
  double step(double theta_d, double dtheta_d, double ddtheta_d) noexcept {
    return plant->inverse_dynamics(theta_d, dtheta_d, ddtheta_d);
  }
  void reset() noexcept {}
};

// What no feedforward of the reference can remove from u_hat at standstill: during a dwell the
// reference, hence T = [theta_d, 0, 0, relay], is constant, so any f(T) is constant too and the
// spread of u_hat about its mean within each dwell stays in eps. Returns that within-dwell RMS
// over the at-rest samples of idx (runs of consecutive at-rest samples with the same theta_d),
// and, in `overall`, its share of the RMS over all of idx (a strict lower bound for RMS(eps)).
struct StandstillFloor {
  double within_dwell_rms = 0;   // over the at-rest samples
  double overall = 0;            // the same squared error spread over all samples of idx
  double between_dwell_rms = 0;  // RMS of the dwell means of u_hat - oracle (holding force), at-rest samples
};
inline StandstillFloor standstill_floor(const VectorX<double>& u, const VectorX<double>& oracle, const Motion<double>& m,
                                        const std::vector<Index>& idx) {
  StandstillFloor o;
  double within = 0, between = 0;
  std::size_t n_rest = 0;
  std::size_t i = 0;
  while (i < idx.size()) {
    if (!at_rest(m, idx[i])) {
      ++i;
      continue;
    }
    std::size_t j = i + 1;
    while (j < idx.size() && idx[j] == idx[j - 1] + 1 && at_rest(m, idx[j]) && m.q(idx[j]) == m.q(idx[i])) ++j;
    double mu = 0, mo = 0;
    for (std::size_t k = i; k < j; ++k) mu += u(idx[k]), mo += u(idx[k]) - oracle(idx[k]);
    mu /= double(j - i);
    mo /= double(j - i);
    for (std::size_t k = i; k < j; ++k) within += (u(idx[k]) - mu) * (u(idx[k]) - mu);
    between += mo * mo * double(j - i);
    n_rest += j - i;
    i = j;
  }
  if (n_rest > 0) {
    o.within_dwell_rms = std::sqrt(within / double(n_rest));
    o.between_dwell_rms = std::sqrt(between / double(n_rest));
  }
  if (!idx.empty()) o.overall = std::sqrt(within / double(idx.size()));
  return o;
}

// The feedback's share of u_hat at standstill in a data-set record (at-rest samples of idx):
// u_fb = kp e + kd D; the quantisation-and-noise part of kp e is kp (theta_true - theta_meas).
struct FeedbackAtRest {
  double u_fb_rms = 0, p_rms = 0, d_rms = 0, p_quantisation_rms = 0;
};
inline FeedbackAtRest feedback_at_rest(const Record& r, const Motion<double>& m, const std::vector<Index>& idx,
                                       const sim::PdGains<double>& g) {
  FeedbackAtRest o;
  double a = 0, p = 0, d = 0, q = 0;
  std::size_t n = 0;
  for (Index k : idx) {
    if (!at_rest(m, k)) continue;
    const std::size_t i = std::size_t(k);
    const double pe = g.kp * (r.theta_d[i] - r.theta_meas[i]);
    a += r.u_fb[i] * r.u_fb[i];
    p += pe * pe;
    d += (r.u_fb[i] - pe) * (r.u_fb[i] - pe);
    const double pq = g.kp * (r.theta_true[i] - r.theta_meas[i]);
    q += pq * pq;
    ++n;
  }
  if (n == 0) return o;
  o.u_fb_rms = std::sqrt(a / double(n));
  o.p_rms = std::sqrt(p / double(n));
  o.d_rms = std::sqrt(d / double(n));
  o.p_quantisation_rms = std::sqrt(q / double(n));
  return o;
}

// ------------------------------------------------------------------------------------------------
// Closed loop
inline Record run_closed_loop(const Plant& plant, const Trajectory& ref, const Feedforward* ff, const Config& c,
                              std::uint64_t noise_seed, std::vector<sim::TorquePulse<double>> pulses = {}) {
  sim::SimulationOptions<double> so;
  so.gains = c.gains;
  so.seed = noise_seed;
  so.disturbances = std::move(pulses);
  if (!ff) return sim::simulate(plant, ref, sim::NoFeedforward{}, so);
  RealtimeFeedforward<Base> rt(*ff);  // what a user links into the controller
  return sim::simulate(plant, ref, rt, so);
}

inline Record run_oracle_loop(const Plant& plant, const Trajectory& ref, const Config& c, std::uint64_t noise_seed) {
  sim::SimulationOptions<double> so;
  so.gains = c.gains;
  so.seed = noise_seed;
  return sim::simulate(plant, ref, OracleFeedforward{&plant}, so);
}

inline Norms tracking_norms_deg(const Record& r) {
  VectorX<double> e = to_vector(r.error);
  return norms(VectorX<double>(e * (180.0 / 3.14159265358979323846)));
}

// Tracking error [deg] over the whole run, where the reference moves and where it is at rest.
inline SplitNorms tracking_split_deg(const Record& r, const Trajectory& ref) {
  std::vector<Index> all(r.size());
  for (std::size_t k = 0; k < r.size(); ++k) all[k] = Index(k);
  const VectorX<double> e = to_vector(r.error) * (180.0 / 3.14159265358979323846);
  return split_norms(e, motion_of(ref), all);
}

// Start of the collision: the middle of the longest constant-velocity stretch of the reference
// (the arc is moving at full speed, as when it hits the table); the pulse opposes the motion.
inline sim::TorquePulse<double> make_collision(const Trajectory& ref, const Config& c) {
  sim::TorquePulse<double> p;
  p.duration = c.collision_duration;
  p.amplitude = c.collision_amplitude;
  if (c.collision_time > 0) {
    p.t_start = c.collision_time;
    return p;
  }
  std::size_t best_a = 0, best_len = 0, a = 0;
  for (std::size_t k = 1; k <= ref.size(); ++k) {
    const bool cruise = k < ref.size() && std::abs(ref.ddtheta[k]) < 1e-9 && std::abs(ref.dtheta[k]) > 1e-3;
    if (!cruise) {
      if (k - a > best_len) best_len = k - a, best_a = a;
      a = k + 1;
    }
  }
  const std::size_t mid = best_a + best_len / 2;
  p.t_start = ref.time(mid);
  const double dir = ref.dtheta[std::min(mid, ref.size() - 1)] >= 0 ? 1.0 : -1.0;
  p.amplitude = -dir * std::abs(c.collision_amplitude);
  return p;
}

struct MonitorResult {
  double threshold = 0;        // V
  double calibration_max = 0;  // max |u_fb| on the collision-free calibration run
  bool detected = false;
  double delay_s = -1;   // first alarm after the collision start
  int false_alarms = 0;  // events outside the collision window, collision run + second run
  long false_alarm_samples = 0;
  double peak_during = 0;  // max |u_fb| during the collision window
};

// Alarm events of |u_fb| > thr in [from, to) with hold-off merging.
inline std::vector<std::size_t> alarm_events(const Record& r, double thr, std::size_t from, std::size_t to, double holdoff_s,
                                             double Ts, long* samples = nullptr) {
  std::vector<std::size_t> ev;
  const auto hold = std::size_t(std::llround(holdoff_s / Ts));
  std::size_t last = 0;
  bool any = false;
  for (std::size_t k = from; k < std::min(to, r.u_fb.size()); ++k) {
    if (std::abs(r.u_fb[k]) <= thr) continue;
    if (samples) ++*samples;
    if (!any || k - last > hold) ev.push_back(k);
    any = true;
    last = k;
  }
  return ev;
}

inline double max_abs(const std::vector<double>& v) {
  double m = 0;
  for (double x : v) m = std::max(m, std::abs(x));
  return m;
}

// Threshold from `calibration` (collision-free, same trajectory, other noise), detection on
// `collision`, false alarms outside [t_c, t_c + duration + recovery) of `collision` and on the
// whole of `second` (another collision-free trajectory).
inline MonitorResult evaluate_monitor(const Record& calibration, const Record& collision, const Record& second,
                                      const sim::TorquePulse<double>& pulse, const Config& c, double Ts, double threshold = -1) {
  MonitorResult m;
  m.calibration_max = max_abs(calibration.u_fb);
  m.threshold = threshold > 0 ? threshold : c.monitor_margin * m.calibration_max;
  const auto k0 = std::size_t(std::llround(pulse.t_start / Ts));
  const auto k1 = std::size_t(std::llround((pulse.t_start + pulse.duration + 0.5) / Ts));
  long fa = 0;
  const auto before = alarm_events(collision, m.threshold, 0, k0, c.monitor_holdoff, Ts, &fa);
  const auto after = alarm_events(collision, m.threshold, k1, collision.size(), c.monitor_holdoff, Ts, &fa);
  const auto other = alarm_events(second, m.threshold, 0, second.size(), c.monitor_holdoff, Ts, &fa);
  m.false_alarms = int(before.size() + after.size() + other.size());
  m.false_alarm_samples = fa;
  const auto during = alarm_events(collision, m.threshold, k0, k1, c.monitor_holdoff, Ts);
  m.detected = !during.empty();
  if (m.detected) m.delay_s = double(during.front() - k0) * Ts;
  for (std::size_t k = k0; k < std::min(k1, collision.size()); ++k)
    m.peak_during = std::max(m.peak_during, std::abs(collision.u_fb[k]));
  return m;
}

}  // namespace pgnn::experiment
