#pragma once
// Ready-made records for the discovery workflow: preprocessing of a logged position (zero-phase
// Butterworth, central differences, edge drop, decimation), the EMPS log with its closed-loop
// simulation view, and the roll-axis simulator under its PD loop.
#include <cmath>
#include <string>
#include <vector>

#include "../io/csv.hpp"
#include "../models/augmented_model.hpp"
#include "../models/linear_axis_model.hpp"
#include "../models/roll_axis_model.hpp"
#include "../signal/butterworth.hpp"
#include "../sim/closed_loop.hpp"
#include "../sim/trajectory.hpp"
#include "closed_loop.hpp"
#include "controller_view.hpp"
#include "decimation.hpp"
#include "discover.hpp"
#include "synthetic.hpp"

namespace pgnn::discovery {

struct PreprocessOptions {
  int order = 4;
  double cutoff_hz = 100;
  std::size_t edge = 50;  // samples dropped at each edge (before decimation)
  int decimation = 10;
  double input_gain = 1;      // force = input_gain * u
  bool filter_input = false;  // filter u with the same zero-phase low-pass (parallel filtering)
  double min_speed = 0;       // drop rows with |qd| below this (standstill: stiction, not inverse dynamics)
  // The published IDIM-LS procedure (Script_IDIM_LS.m of the EMPS benchmark), see idim_ls_preprocessing():
  bool parallel_decimation = false;  // Matlab decimate() on u and on every model/candidate column (ObservationMap)
  bool diffcent = false;             // qd = diffcent(q), qdd = diffcent(qd) instead of central/second differences
  bool matlab_padding = false;       // filtfilt edge padding 3 * order (Matlab) instead of 3 * (order + 1) (scipy)
  long edge_end = -1;                // samples dropped at the end (-1: edge)
};

// The EMPS benchmark's own IDIM-LS preprocessing: q filtered by a 4th-order Butterworth at 100 Hz
// (Matlab filtfilt), qd and qdd by diffcent, samples 1..49 dropped (q_f(50:end)), then decimate(., 10)
// applied in parallel to the force and to every column of the observation matrix.
inline PreprocessOptions idim_ls_preprocessing(double input_gain = 1) {
  PreprocessOptions o;
  o.order = 4;
  o.cutoff_hz = 100;
  o.edge = 49;
  o.edge_end = 0;
  o.decimation = 10;
  o.input_gain = input_gain;
  o.parallel_decimation = true;
  o.diffcent = true;
  o.matlab_padding = true;
  return o;
}

struct PreprocessedRecord {
  Motion<double> m;
  VectorX<double> u;                   // force (input_gain * logged input)
  std::vector<Index> source;           // original sample index of every row
  double Ts = 0;                       // sample time after decimation
  ObservationMap<double> observation;  // set with parallel_decimation: pass it in DiscoveryOptions::observation
};

inline PreprocessedRecord preprocess_position_log(const std::vector<double>& q_meas, const std::vector<double>& u, double Ts,
                                                  const PreprocessOptions& o = {}) {
  if (q_meas.size() != u.size()) throw Error("preprocess_position_log: position and input have different lengths");
  if (q_meas.size() < 2 * o.edge + 10) throw Error("preprocess_position_log: record too short");
  const auto f = signal::butter_lowpass(o.order, o.cutoff_hz, 1.0 / Ts);
  const long pad = o.matlab_padding ? matlab_padlen(f) : -1;
  const auto q = signal::filtfilt(f, q_meas, pad);
  const auto qd = o.diffcent ? discovery::diffcent(q, Ts) : signal::central_difference(q, Ts);
  const auto qdd = o.diffcent ? discovery::diffcent(qd, Ts) : signal::second_difference(q, Ts);
  const std::vector<double> uf = o.filter_input ? signal::filtfilt(f, u, pad) : u;
  const std::size_t edge_end = o.edge_end < 0 ? o.edge : std::size_t(o.edge_end);
  PreprocessedRecord r;
  if (o.parallel_decimation) {
    if (q.size() < o.edge + edge_end + 100) throw Error("preprocess_position_log: record too short");
    const auto inner = [&](const std::vector<double>& x) {
      return std::vector<double>(x.begin() + std::ptrdiff_t(o.edge), x.end() - std::ptrdiff_t(edge_end));
    };
    const std::vector<double> qi = inner(q), qdi = inner(qd), qddi = inner(qdd);
    std::vector<double> ui = inner(uf);
    for (double& x : ui) x *= o.input_gain;
    const auto dq = matlab_decimate(qi, o.decimation), dqd = matlab_decimate(qdi, o.decimation);
    const auto dqdd = matlab_decimate(qddi, o.decimation), du = matlab_decimate(ui, o.decimation);
    const auto rows = matlab_decimate_rows(qi.size(), o.decimation);
    std::vector<Index> keep;
    for (std::size_t i = 0; i < rows.size(); ++i) {
      if (o.min_speed > 0 && std::abs(dqd[i]) < o.min_speed) continue;
      keep.push_back(Index(i));
      r.source.push_back(Index(o.edge + rows[i]));
    }
    const auto pick = [&](const std::vector<double>& x) {
      VectorX<double> v(Index(keep.size()));
      for (std::size_t i = 0; i < keep.size(); ++i) v(Index(i)) = x[std::size_t(keep[i])];
      return v;
    };
    r.m = Motion<double>{pick(dq), pick(dqd), pick(dqdd)};
    r.u = pick(du);
    r.Ts = Ts * o.decimation;
    const auto to_eigen = [](const std::vector<double>& x) {
      return VectorX<double>(Eigen::Map<const VectorX<double>>(x.data(), Index(x.size())));
    };
    r.observation.full = Motion<double>{to_eigen(qi), to_eigen(qdi), to_eigen(qddi)};
    const int factor = o.decimation;
    r.observation.apply = [keep, factor](const VectorX<double>& col) {
      const std::vector<double> x(col.data(), col.data() + col.size());
      const std::vector<double> y = matlab_decimate(x, factor);
      VectorX<double> v(Index(keep.size()));
      for (std::size_t i = 0; i < keep.size(); ++i) v(Index(i)) = y[std::size_t(keep[i])];
      return v;
    };
    return r;
  }
  std::vector<double> a, b, c, d;
  for (std::size_t k = o.edge; k + edge_end < q.size(); k += std::size_t(o.decimation)) {
    if (o.min_speed > 0 && std::abs(qd[k]) < o.min_speed) continue;
    a.push_back(q[k]);
    b.push_back(qd[k]);
    c.push_back(qdd[k]);
    d.push_back(o.input_gain * uf[k]);
    r.source.push_back(Index(k));
  }
  const Index n = Index(a.size());
  r.m = Motion<double>{Eigen::Map<VectorX<double>>(a.data(), n), Eigen::Map<VectorX<double>>(b.data(), n),
                       Eigen::Map<VectorX<double>>(c.data(), n)};
  r.u = Eigen::Map<VectorX<double>>(d.data(), n);
  r.Ts = Ts * o.decimation;
  return r;
}

// ---- EMPS --------------------------------------------------------------------------------------

struct EmpsLog {
  std::vector<double> t, q_ref, q_meas, u;
  double Ts = 1e-3;
};

inline EmpsLog load_emps(const std::string& path) {
  const auto tab = csv::read_file(path);
  EmpsLog l;
  l.t = tab.column("t");
  l.q_ref = tab.column("q_ref");
  l.q_meas = tab.column("q_meas");
  l.u = tab.column("u");
  if (l.t.size() > 1) l.Ts = (l.t.back() - l.t.front()) / double(l.t.size() - 1);
  return l;
}

// The EMPS record for discovery. Default: every 10th row of the filtered signals (the pgnn tool's
// preprocessing). published = true: the benchmark's IDIM-LS preprocessing (idim_ls_preprocessing,
// parallel decimation); pass rec.observation in DiscoveryOptions::observation.
inline PreprocessedRecord emps_record(const EmpsLog& l, const EmpsController& c = {}, bool published = false) {
  PreprocessOptions o = published ? idim_ls_preprocessing() : PreprocessOptions{};
  o.input_gain = c.gtau;
  return preprocess_position_log(l.q_meas, l.u, l.Ts, o);
}

// "Mass and viscous friction only": the linear axis with Fc and offset fixed at 0.
inline std::vector<int> emps_mass_viscous_fixed() { return {2, 3}; }

// Fits the logged u against the two EMPS control-law forms; returns the RMS error of each.
struct ControlLawCheck {
  double cascade_rms = 0, parallel_rms = 0, u_rms = 0;
  bool cascade_better() const { return cascade_rms < parallel_rms; }
};
inline ControlLawCheck check_emps_control_law(const EmpsLog& l, const EmpsController& c = {}) {
  ControlLawCheck r;
  double sc = 0, sp = 0, su = 0;
  for (std::size_t k = 1; k < l.u.size(); ++k) {
    const double e = l.q_ref[k] - l.q_meas[k], v = (l.q_meas[k] - l.q_meas[k - 1]) / l.Ts;
    const double uc = c.kv * (c.kp * e - v), up = c.kp * e - c.kv * v;
    sc += (l.u[k] - uc) * (l.u[k] - uc);
    sp += (l.u[k] - up) * (l.u[k] - up);
    su += l.u[k] * l.u[k];
  }
  const double n = double(l.u.size() - 1);
  r.cascade_rms = std::sqrt(sc / n);
  r.parallel_rms = std::sqrt(sp / n);
  r.u_rms = std::sqrt(su / n);
  return r;
}

// The simulation view on EMPS: the model in the EMPS position loop, driven by the logged q_ref,
// against the measured position (RMS over the whole log, in m).
template <class Base>
SimulationError<Base> emps_simulation_error(const EmpsLog& l, const EmpsController& c = {}) {
  return [l, c](const AugmentedModel<Base>& md, const VectorX<double>& z) {
    const VectorX<double> qref = Eigen::Map<const VectorX<double>>(l.q_ref.data(), Index(l.q_ref.size()));
    const auto sim =
        simulate_model_loop(md, z, Index(l.q_ref.size()), l.Ts, l.q_meas[0], 0.0, emps_controller<double>(qref, l.Ts, c), 4);
    double s = 0;
    for (Index k = 0; k < sim.q.size(); ++k) s += std::pow(sim.q(k) - l.q_meas[std::size_t(k)], 2);
    return std::sqrt(s / double(sim.q.size()));
  };
}

// ---- Roll axis ---------------------------------------------------------------------------------

struct RollAxisScenario {
  sim::RollAxisParameters<double> plant{};
  sim::SimulationOptions<double> loop{};
  sim::Trajectory<double> ref;
  sim::SimulationRecord<double> rec;
  PreprocessedRecord data;
};

// The plant under its PD loop (no feedforward) on the evaluation trajectory; the position is
// and the input are filtered at 10 Hz
// (zero-phase, parallel filtering) and decimated by 5 (100 Hz rows); rows below 0.5 deg/s
// (standstill and stick-slip, where friction is stiction) are dropped.
inline RollAxisScenario roll_axis_scenario(std::uint64_t seed, const sim::RollAxisParameters<double>& p = {}) {
  RollAxisScenario s;
  s.plant = p;
  s.loop.seed = seed;
  s.ref = sim::make_evaluation_trajectory(seed);
  s.rec = sim::simulate(sim::RollAxisPlant<double>(p), s.ref, sim::NoFeedforward{}, s.loop);
  PreprocessOptions o;
  o.cutoff_hz = 10;
  o.filter_input = true;
  o.min_speed = sim::deg2rad(0.5);
  o.decimation = 5;
  o.edge = 25;
  s.data = preprocess_position_log(s.rec.theta_meas, s.rec.u, s.ref.Ts, o);
  return s;
}

inline AugmentedModel<RollAxisModeld> roll_axis_base(const sim::RollAxisParameters<double>& p = {}) {
  RollAxisModeld b;
  b.set_phi(p.phi);
  b.set_gravity(p.g);
  return AugmentedModel<RollAxisModeld>(b);
}
// The roll-axis model's own default start (RollAxisModel::initial_guess, the one place it is written).
inline VectorX<double> roll_axis_initial_zeta() { return RollAxisModeld::initial_guess(); }

template <class Base>
SimulationError<Base> roll_axis_simulation_error(const RollAxisScenario& s) {
  return [&s](const AugmentedModel<Base>& md, const VectorX<double>& z) {
    const auto sim = simulate_model_loop(md, z, Index(s.ref.size()), s.ref.Ts, s.ref.theta[0], 0.0,
                                         roll_axis_controller<double>(s.ref, s.loop.gains, s.plant.u_max), 4);
    double e = 0;
    for (Index k = 0; k < sim.q.size(); ++k) e += std::pow(sim.q(k) - s.rec.theta_meas[std::size_t(k)], 2);
    return std::sqrt(e / double(sim.q.size()));
  };
}

// A synthetic closed-loop log of the linear axis (SyntheticOptions' M, Fv, Fc, offset): a PID
// position loop (5 Hz bandwidth, damping 0.7, derivative on the velocity, filtered at 50 Hz) with
// the nominal model as feedforward follows the multisine reference; an AR(1) force disturbance
// (noise_std, noise_ar) acts at the plant's input. The loop and the log see the position through
// an encoder of `quantum`.
struct PidLoopSetup {
  Motion<double> reference;
  VectorX<double> feedforward;
  sim::PositionControllerSpec pid;
};
inline PidLoopSetup pid_loop_setup(const SyntheticOptions& so) {
  PidLoopSetup s;
  s.reference = multisine_motion(so);
  const Motion<double>& ref = s.reference;
  s.feedforward.resize(ref.size());
  for (Index k = 0; k < ref.size(); ++k)
    s.feedforward(k) = so.M * ref.qdd(k) + so.Fv * ref.qd(k) + so.Fc * smooth_sign(ref.qd(k), 0.0) + so.offset;
  const double w = 2 * 3.14159265358979323846 * 5;
  s.pid.kp = so.M * w * w;
  s.pid.kd = 2 * 0.7 * so.M * w;
  s.pid.tf = 1 / (2 * 3.14159265358979323846 * 50);
  s.pid.on = sim::DerivativeOn::velocity;
  return s;
}

struct PidLoopLog {
  std::vector<double> position;  // the encoder's
  VectorX<double> input;         // the controller's output (without the disturbance)
};
// The loop of `setup` with `hidden` in the plant.
inline PidLoopLog simulate_pid_loop(const PidLoopSetup& setup, const SyntheticOptions& so,
                                    const std::vector<HiddenEffect>& hidden, double quantum) {
  AugmentedModel<LinearAxisModeld> plant;
  std::vector<double> z = {so.M, so.Fv, so.Fc, so.offset};  // [base | amplitudes]: no nonlinear base parameters
  for (const auto& he : hidden) {
    plant.add_effect(he.effect);
    z.insert(z.end(), he.amplitude.begin(), he.amplitude.end());
  }
  const VectorX<double> zeta = Eigen::Map<const VectorX<double>>(z.data(), Index(z.size()));
  const Motion<double>& ref = setup.reference;
  const LoopController<double> pid = position_controller_loop(setup.pid, ref, so.Ts, setup.feedforward);
  SplitMix64 rng(so.seed ^ 0x5EEDull);
  const double innov = so.noise_std * std::sqrt(1 - so.noise_ar * so.noise_ar);
  PidLoopLog log;
  log.input.resize(ref.size());
  double d = so.noise_std * rng.normal();
  const LoopController<double> loop = [&](Index k, double q) {
    const double u = pid(k, quantum * std::round(q / quantum));
    log.input(k) = u;
    d = so.noise_ar * d + innov * rng.normal();
    return u + d;
  };
  const auto sim = simulate_model_loop(plant, zeta, ref.size(), so.Ts, ref.q(0), ref.qd(0), loop, 4);
  log.position.resize(std::size_t(sim.q.size()));
  for (Index k = 0; k < sim.q.size(); ++k) log.position[std::size_t(k)] = quantum * std::round(sim.q(k) / quantum);
  return log;
}

}  // namespace pgnn::discovery
