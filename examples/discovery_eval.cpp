// Evaluation of the discovery workflow (not run by the tests or CI; takes a few minutes):
//  1. False-alarm rate on null data (nothing hidden) over many seeds, with the one-sided 95 %
//     Clopper-Pearson upper bound; the workflow uses a family-wise alpha of 0.01 per run.
//  2. Power: for every built-in effect, the rate at which it is named correctly (first named
//     effect) against its size, effect RMS / noise std, on the synthetic linear axis with AR(1)
//     noise.
//  3. Real and closed-loop records: EMPS from mass + viscous friction, the roll-axis simulator.
// Writes detection_rates.md, detection_rates.csv, power.gp and power.png (if gnuplot is found)
// into the output directory (default docs/discovery).
//
// The real and closed-loop records (3.) go to real_records.md; --real-only runs only those.
//
//   discovery_eval [--null N] [--seeds N] [--out DIR] [--emps FILE] [--real-only]
//   discovery_eval --unseen [--quick] [--base SEED] [--null N] [--seeds N] [--out DIR] [--only TEXT]
// --unseen runs scenario families unlike the first evaluation's (shape variants, rates,
// combinations, nulls, library gaps) and writes DIR/unseen.md; seeds base, base + 1, ...; --only runs
// the families whose name contains TEXT. PGNN_EVAL_TRACE=1 adds the decisions behind every miss;
// PGNN_EVAL_ALL=1 with it lists every testable candidate of a step, not only the significant ones.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include <pgnn/discovery/controller_view.hpp>
#include <pgnn/discovery/discovery.hpp>
#include <pgnn/io/atomic_file.hpp>
#include <pgnn/pgnn.hpp>
#include <pgnn/preprocess/cutoff_search.hpp>
#include <pgnn/preprocess/record.hpp>
#include <pgnn/sim/position_controller.hpp>

using namespace pgnn;
using namespace pgnn::discovery;

namespace {

double binom_cdf(int k, int n, double p) {  // P(X <= k)
  double s = 0, lp = n * std::log1p(-p), term;
  for (int i = 0; i <= k; ++i) {
    term = std::exp(lp + std::lgamma(n + 1.0) - std::lgamma(i + 1.0) - std::lgamma(n - i + 1.0) + i * std::log(p) -
                    i * std::log1p(-p));
    s += term;
  }
  return s;
}
// One-sided (1 - conf) Clopper-Pearson upper bound for k successes in n.
double cp_upper(int k, int n, double conf = 0.95) {
  if (k >= n) return 1;
  double lo = 0, hi = 1;
  for (int it = 0; it < 200; ++it) {
    const double mid = (lo + hi) / 2;
    (binom_cdf(k, n, mid) > 1 - conf ? lo : hi) = mid;
  }
  return hi;
}

struct EffectCase {
  EffectKind k;
  std::array<double, 3> p;
  std::vector<double> shape;
  std::vector<int> fixed;
};

// The simulated cable inertia term on the rows `rows` of a roll-axis record, and how much of it the
// final model of a run leaves visible (see real_records.md).
std::string cable_inertia_row(const RollAxisScenario& s, const DiscoveryReport<RollAxisModeld>& rep, const Split& split,
                              std::uint64_t seed) {
  const auto& p = s.plant;
  const auto& m = s.data.m;
  auto logistic = [](double x) { return 1 / (1 + std::exp(-x)); };
  struct Part {
    VectorX<double> c, r;
    MatrixX<double> T, C;
  };
  auto part = [&](const std::vector<Index>& rows) {
    const Index n = Index(rows.size());
    Part q{VectorX<double>(n), VectorX<double>(n), MatrixX<double>(), MatrixX<double>(n, 2)};
    const MatrixX<double> J = rep.model.jacobian(m, rep.zeta);
    std::vector<int> fr;
    for (int i = 0; i < rep.model.num_params(); ++i)
      if (std::find(rep.fixed.begin(), rep.fixed.end(), i) == rep.fixed.end()) fr.push_back(i);
    q.T.resize(n, Index(fr.size()));
    for (Index i = 0; i < n; ++i) {
      const Index k = rows[std::size_t(i)];
      const double th = m.q(k), l = logistic((p.cable_mass_center - th) / p.cable_mass_width);
      q.c(i) = p.cable_mass * l * m.qdd(k) - p.cable_mass * l * (1 - l) / p.cable_mass_width * m.qd(k) * m.qd(k) / 2;
      q.r(i) = rep.residual_after(k);
      q.C(i, 0) = m.qdd(k) * std::cos(th);
      q.C(i, 1) = m.qdd(k) * std::sin(th);
      for (std::size_t j = 0; j < fr.size(); ++j) q.T(i, Index(j)) = J(k, fr[j]);
    }
    return q;
  };
  auto perp = [](const MatrixX<double>& T, const MatrixX<double>& X) {
    const MatrixX<double> Q =
        Eigen::HouseholderQR<MatrixX<double>>(T).householderQ() * MatrixX<double>::Identity(T.rows(), T.cols());
    return MatrixX<double>(X - Q * (Q.transpose() * X));
  };
  auto amplitude = [&](const Part& q, double& se) {
    const VectorX<double> cp = perp(q.T, q.c);
    se = std::sqrt(estimate_noise(q.r).lrv) / cp.norm();
    return cp.dot(q.r) / cp.squaredNorm();
  };
  const Part tr = part(split.train), ho = part(split.test);
  const double n = double(tr.c.size());
  const VectorX<double> cp = perp(tr.T, tr.c);
  const MatrixX<double> Cp = perp(tr.T, tr.C);
  const VectorX<double> fit = Cp * Cp.colPivHouseholderQr().solve(cp);
  const NoiseEstimate ne = estimate_noise(tr.r);
  double se_tr = 0, se_ho = 0;
  const double a_tr = amplitude(tr, se_tr), a_ho = amplitude(ho, se_ho);
  std::string what = "not picked";
  for (const auto& e : rep.effects)
    if (e.name == "configuration_dependent_inertia") what = "named";
  for (const auto& e : rep.rejected)
    if (e.name == "configuration_dependent_inertia") {
      std::ostringstream w;
      w << "significant on training, rejected on held-out (held-out gain " << e.heldout_gain << ")";
      what = w.str();
    }
  std::ostringstream os;
  os.precision(3);
  os << "| " << seed << " | " << std::sqrt(tr.c.squaredNorm() / n) << " | " << std::sqrt(cp.squaredNorm() / n) << " | "
     << ne.sigma << " | " << std::sqrt(cp.squaredNorm() / n) / ne.sigma << " | " << a_tr << " +- " << se_tr << " | " << a_ho
     << " +- " << se_ho << " | " << 100 * fit.norm() / cp.norm() << " % | " << what << " |\n";
  return os.str();
}

// 3. The EMPS log and the roll-axis simulator (markdown).
std::string real_records(const std::string& emps) {
  std::ostringstream md;
  md << "# Discovery on real and closed-loop records\n\nGenerated by `examples/discovery_eval.cpp` (`--real-only` runs only this "
        "part).\n\n## EMPS (real log), starting from mass and viscous friction\n\n";
  if (std::ifstream(emps)) {
    const EmpsLog log = load_emps(emps);
    const auto cl = check_emps_control_law(log);
    md << "Control law check on the log: u = kv (kp (q_ref - q) - qd) leaves RMS " << cl.cascade_rms
       << " V, u = kp (q_ref - q) - kv qd leaves " << cl.parallel_rms << " V (RMS of u: " << cl.u_rms << " V).\n\n";
    // IDIM-LS on the whole record (M, Fv, Fc, offset), and the discovery run, with the two
    // preprocessings: every 10th row of the filtered signals (the pgnn tool's default) and the
    // published one (Matlab decimate() in parallel on the force and every column).
    md << "IDIM-LS on the whole record (published: M = 95.1089, Fv = 203.5034, Fc = 20.3935, offset = -3.1648, 4.08 %):\n\n"
          "| preprocessing | rows | M | Fv | Fc | offset | relative error |\n|---|---|---|---|---|---|---|\n";
    for (bool published : {false, true}) {
      const auto rec = emps_record(log, {}, published);
      const AugmentedModel<LinearAxisModeld> base;
      const VectorX<double> z0 = VectorX<double>::Zero(4);
      const MatrixX<double> X =
          published ? rec.observation.columns(base.jacobian(rec.observation.full, z0)) : base.jacobian(rec.m, z0);
      PhysicalFitOptions<double> fo;
      if (published) fo.observation = rec.observation;
      const auto f = fit_physical(base, rec.m, rec.u, z0, fo);
      md << "| " << (published ? "published: decimate() on u and every column" : "every 10th row (no decimation filter)") << " | "
         << rec.u.size() << " | " << f.zeta(0) << " | " << f.zeta(1) << " | " << f.zeta(2) << " | " << f.zeta(3) << " | "
         << 100 * (rec.u - X * f.zeta).norm() / rec.u.norm() << " % |\n";
    }
    for (bool published : {false, true}) {
      const auto rec = emps_record(log, {}, published);
      DiscoveryOptions<double> opt;
      opt.fit.fixed = emps_mass_viscous_fixed();
      opt.candidates.v_eps = 0;  // exact sign, as IDIM-LS
      if (published) opt.observation = rec.observation;
      const auto rep = discover(AugmentedModel<LinearAxisModeld>(), VectorX<double>::Zero(4), rec.m, rec.u,
                                interleaved_split(rec.m.size()), opt, emps_simulation_error<LinearAxisModeld>(log));
      md << "\nDiscovery, " << (published ? "published preprocessing (`--idim-ls`)" : "every 10th row")
         << " (fit on the training rows, relative error over all rows):\n\n"
            "| step | effect | p | held-out gain | relative error | held-out RMS [N] | simulation RMS [um] | M | Fv |\n"
            "|---|---|---|---|---|---|---|---|---|\n| 0 | (M, Fv) | | | "
         << rep.relative_error_before << " | " << rep.heldout_rms_before << " | " << rep.sim_error_before * 1e6 << " | "
         << rep.initial_zeta(0) << " | " << rep.initial_zeta(1) << " |\n";
      int k = 1;
      for (const auto& e : rep.effects)
        md << "| " << k++ << " | " << e.name << " | " << e.p_value << " | " << e.heldout_gain << " | " << e.relative_error_after
           << " | " << e.heldout_rms_after << " | " << e.sim_error_after * 1e6 << " | " << e.base_after[0].value << " | "
           << e.base_after[1].value << " |\n";
      md << "\nNot named:";
      for (const auto& e : rep.rejected)
        md << " " << e.name << " (" << e.rejected_because << "; simulation RMS " << e.sim_error_before * 1e6 << " -> "
           << e.sim_error_after * 1e6 << " um);";
      md << " stop: " << rep.stop << ".\n";
      std::printf("EMPS (%s): rel %.4f -> %.4f\n", published ? "published" : "every 10th row", rep.relative_error_before,
                  rep.relative_error_after);
    }
  } else {
    md << "(EMPS log not found)\n";
  }
  std::ostringstream ci;
  md << "\n## Roll-axis simulator (closed loop), starting from the paper's physical model\n\n"
        "| seed | named (in order) | held-out RMS [V] | simulation RMS [mrad] |\n|---|---|---|---|\n";
  for (std::uint64_t seed : {3u, 4u, 5u}) {
    const RollAxisScenario s = roll_axis_scenario(seed);
    const auto rep =
        discover(roll_axis_base(s.plant), roll_axis_initial_zeta(), s.data.m, s.data.u, interleaved_split(s.data.m.size()),
                 DiscoveryOptions<double>{}, roll_axis_simulation_error<RollAxisModeld>(s));
    md << "| " << seed << " |";
    for (const auto& e : rep.effects) {
      md << " " << e.name;
      if (e.name == "one_sided_spring") md << " (q0 = " << sim::rad2deg(e.parameters[0].value) << " deg)";
      md << " (simulation " << e.sim_error_before * 1e3 << " -> " << e.sim_error_after * 1e3 << ");";
    }
    md << " | " << rep.heldout_rms_before << " -> " << rep.heldout_rms_after << " | " << rep.sim_error_before * 1e3 << " -> "
       << rep.sim_error_after * 1e3 << " |\n";
    ci << cable_inertia_row(s, rep, interleaved_split(s.data.m.size()), seed);
  }
  md << "\n### Is the cable's moving mass (configuration_dependent_inertia) detectable?\n\n"
        "The simulator's cable adds dM(theta) theta'' + dM'(theta) theta'^2 / 2 with dM a logistic step of 0.25 V s^2/rad "
        "(centre -30 deg, width 10 deg; the rigid inertia is about 2.9 V s^2/rad). Evaluated on the record's rows "
        "(training rows), against the final model of the run above: its RMS, the part outside the final model's tangent "
        "space, the noise (estimate_noise of the final residual), the amplitude of the exact simulated shape fitted to the "
        "final residual (true value 1; se from the noise's long-run variance), the share of the projected term that the "
        "library candidate [qdd cos q, qdd sin q] can represent, and what the workflow did with the candidate.\n\n"
        "| seed | cable term RMS [V] | outside tangent space [V] | noise std [V] | outside / noise | exact-shape amplitude, "
        "training | exact-shape amplitude, held-out | library form captures | workflow |\n"
        "|---|---|---|---|---|---|---|---|---|\n"
     << ci.str();
  return md.str();
}

// 4. Logs unlike the ones the rules were first tuned on (--unseen): scenario families, exact-set
// accuracy, null false alarms and library gaps. Seeds: `base` + 0.. (tuning range 1000.., report 2000..).
struct Scenario {
  SyntheticRecord rec;
  std::vector<int> fixed;
  std::vector<std::string> expect;               // the exact set of names expected
  std::vector<EffectKind> left_out;              // library gap: kinds removed from the candidate set
  std::string gap_variable;                      // library gap: the variable the residual depends on (q*qdd: h(q) qdd)
  SimulationError<LinearAxisModeld> simulation;  // closed loop with the loop known: the simulation view
  Motion<double> instrument;                     // closed loop with its reference: the reference's motion
};

struct FamilyResult {
  std::string name;
  int runs = 0, exact = 0, any = 0, gap_right = 0, gap_any = 0, stacked = 0;
  int gap_beside_exact = 0;  // a gap reported beside the right set of effects: a false "not in the library"
  bool is_null = false, is_gap = false;
};

// Shapes no kind has in exactly this form (shape variants of a kind, and genuine library gaps).
// A one-sided spring (side -1) with a smooth onset of width w: -w softplus(-(q - q0) / w), which
// tends to min(q - q0, 0) as w -> 0.
VectorX<double> smooth_spring(const Motion<double>& m, double q0, double w) {
  VectorX<double> x(m.size());
  for (Index k = 0; k < m.size(); ++k) {
    const double z = -(m.q(k) - q0) / w;
    x(k) = -w * (z > 30 ? z : std::log1p(std::exp(z)));
  }
  return x;
}
// The same end stop with another smooth onset, a quadratic blend over w (as hard stops are
// regularised in simulation): 0 above q0, -(q0 - q)^2 / (2 w) within w of it, -(q0 - q - w / 2) beyond.
VectorX<double> blended_spring(const Motion<double>& m, double q0, double w) {
  VectorX<double> x(m.size());
  for (Index k = 0; k < m.size(); ++k) {
    const double d = q0 - m.q(k);
    x(k) = d <= 0 ? 0.0 : (d < w ? -d * d / (2 * w) : -(d - w / 2));
  }
  return x;
}
// A position-dependent bump (e.g. a cable or a seal at one place): exp(-((q - qb) / w)^2).
VectorX<double> position_bump(const Motion<double>& m, double qb, double w) {
  VectorX<double> x(m.size());
  for (Index k = 0; k < m.size(); ++k) x(k) = std::exp(-std::pow((m.q(k) - qb) / w, 2));
  return x;
}
VectorX<double> with_rms(VectorX<double> x, double rms) {
  x.array() -= x.mean();  // the model's offset takes the mean; the size is of the rest
  return x * (rms / std::sqrt(x.squaredNorm() / double(x.size())));
}

// Encoder of 2^16 counts per revolution.
constexpr double kQuantum = 6.283185307179586 / 65536;
// The closed-loop families' encoder: 20 bits per turn. With the 16-bit one the loop feeds so much
// quantisation into the logged input (15.5x the disturbance) that effects sized at 3x the log's noise
// made the plant impossible (M + J(q) < 0, viscous friction negative in one direction).
constexpr double kFineQuantum = 6.283185307179586 / 1048576;
std::vector<double> quantised(const VectorX<double>& q, double quantum = kQuantum) {
  std::vector<double> out(std::size_t(q.size()));
  for (Index k = 0; k < q.size(); ++k) out[std::size_t(k)] = quantum * std::round(q(k) / quantum);
  return out;
}

// Measured position only: q as logged by the encoder, qd and qdd through the library's automatic
// preprocessing with the cut-off chosen by the linear axis's validation residual, as pgnn discover
// does by default (examples/cli/cutoff.hpp).
preprocess::PreparedRecord measured_position(Scenario& sc, const std::vector<double>& q_meas, const VectorX<double>& u,
                                             double Ts) {
  preprocess::RawRecord raw;
  raw.source = "synthetic";
  raw.position = q_meas;
  raw.input.assign(u.data(), u.data() + u.size());
  preprocess::RecordOptions o;
  o.dt = Ts;
  const auto choice = preprocess::choose_cutoff_by_model(
      raw, o, preprocess::physical_validation_score(AugmentedModel<LinearAxisModeld>(), VectorX<double>::Zero(4)));
  o.cutoff_hz = choice.cutoff_hz;
  const auto pr = preprocess::prepare_record(raw, o);
  sc.rec.m = pr.motion;
  sc.rec.u = pr.input;
  return pr;
}

// The reference's motion on the rows of a prepared record, through the same filter and edges, as
// `pgnn discover` prepares a logged reference column beside the measured position.
Motion<double> prepared_like(const preprocess::PreparedRecord& pr, const VectorX<double>& reference) {
  preprocess::RawRecord raw;
  raw.source = "reference";
  raw.position.assign(reference.data(), reference.data() + reference.size());
  return preprocess::prepare_record(raw, pr.resolved_options()).motion;
}

// Closed loop: the linear axis with the hidden effects as the plant, under the PID position loop
// of pid_loop_setup (discovery/scenarios.hpp), with the AR(1) noise as a force disturbance; the
// log has the controller's output and the encoder's position. The loop feeds the encoder's quantisation back into the logged
// input, so the residual's noise is larger than the disturbance: the hidden effects are sized against the noise of the log itself
// (the true model's residual on the same log without them), like every other family's. With known_loop, the scenario carries the
// simulation view of that loop (discover's veto of an addition that makes the simulated position worse), as `pgnn discover
// --controller` gives it; with_reference, the reference's motion as the instrument (DiscoveryOptions::instrument), as `pgnn
// discover` takes it from a logged reference column.
void closed_loop(Scenario& sc, const SyntheticOptions& so, std::vector<HiddenEffect> h, bool known_loop, bool with_reference) {
  const PidLoopSetup setup = pid_loop_setup(so);
  std::vector<double> q_logged;  // the encoder's position of the last run
  auto run = [&](const std::vector<HiddenEffect>& hidden) {
    PidLoopLog log = simulate_pid_loop(setup, so, hidden, kFineQuantum);
    Scenario out;
    out.fixed = sc.fixed;
    q_logged = std::move(log.position);
    const auto pr = measured_position(out, q_logged, log.input, so.Ts);
    if (with_reference) out.instrument = prepared_like(pr, setup.reference.q);
    return out;
  };
  if (!h.empty()) {
    const Scenario null = run({});
    const Motion<double>& m = null.rec.m;
    const VectorX<double> r = null.rec.u - (so.M * m.qdd + so.Fv * m.qd + so.offset * VectorX<double>::Ones(m.size()) +
                                            so.Fc * m.qd.unaryExpr([](double v) { return smooth_sign(v, 0.0); }));
    const double noise = std::sqrt((r.array() - r.mean()).square().mean());
    for (auto& he : h)
      for (auto& a : he.amplitude) a *= std::max(1.0, noise / so.noise_std);
  }
  const Scenario s = run(h);
  sc.rec = s.rec;
  sc.instrument = s.instrument;
  if (known_loop) {
    // The loop as `discover --controller` describes it: the PID and the nominal feedforward, driven
    // by the reference; its simulated position against the logged (encoder) one.
    sc.simulation = [setup, Ts = so.Ts, qm = q_logged](const AugmentedModel<LinearAxisModeld>& md, const VectorX<double>& z) {
      const Motion<double>& ref = setup.reference;
      const LoopController<double> pid = position_controller_loop(setup.pid, ref, Ts, setup.feedforward);
      const LoopController<double> loop = [&](Index k, double q) { return pid(k, kFineQuantum * std::round(q / kFineQuantum)); };
      const auto sim = simulate_model_loop(md, z, ref.size(), Ts, ref.q(0), ref.qd(0), loop, 4);
      double e = 0;
      for (Index k = 0; k < sim.q.size(); ++k) e += std::pow(sim.q(k) - qm[std::size_t(k)], 2);
      return std::sqrt(e / double(sim.q.size()));
    };
  }
}

// The hidden-effect menu: 0-6 the first evaluation's kinds, 7-10 the kinds added since.
constexpr int kOldKinds = 7, kAllKinds = 11;

Scenario make_scenario(const std::string& family, std::uint64_t seed, bool quick) {
  SplitMix64 rng(seed * 7919 + 3);
  SyntheticOptions so;
  so.seed = seed;
  so.samples = quick ? 3000 : 6000;
  so.Ts = 30.0 / double(so.samples);
  Scenario sc;
  auto rate = [&](double Ts, double seconds) {
    so.Ts = Ts;
    so.samples = Index(std::lround(seconds / so.Ts));
  };
  if (family == "200 Hz") rate(0.005, quick ? 15.0 : 20.0);
  if (family == "1 kHz" || family == "measured position, 1 kHz" || family == "null, measured position" ||
      family.rfind("closed loop", 0) == 0 || family.rfind("null, closed loop", 0) == 0)
    rate(0.001, quick ? 15.0 : 20.0);
  if (family == "5 kHz") rate(0.0002, quick ? 8.0 : 15.0);
  auto motion = [&]() { return multisine_motion(so); };
  auto effect = [&](EffectKind k, std::array<double, 3> p, std::vector<double> shape, double size) {
    Effect<double> e;
    e.kind = k;
    e.p = p;
    return scaled_effect(e, shape, size * so.noise_std, motion());
  };
  const double vmax = motion().qd.cwiseAbs().maxCoeff();
  // A one-sided spring (side -1) acts below its onset. Drawn in rad alone, the onset can lie below
  // a short record's travel, or where only a few samples reach it, or only within the edges that the
  // derivative filter drops: then no spring, or one of a few samples scaled to the size, is hidden.
  // The onset is moved up to where at least 5 % of the record's middle 80 % deflect it.
  auto onset = [&](double q0) {
    const Motion<double> m = motion();
    const Index n = m.q.size();
    std::vector<double> q(m.q.data() + n / 10, m.q.data() + n - n / 10);
    std::nth_element(q.begin(), q.begin() + std::ptrdiff_t(q.size() / 20), q.end());
    return std::max(q0, q[q.size() / 20]);
  };
  auto pick_single = [&](int i, double size) -> HiddenEffect {
    switch (i) {
      case 0:
        return effect(EffectKind::stribeck_friction, {vmax * (0.02 + 0.08 * rng.uniform()), 0, 0}, {1.0}, size);
      case 1:
        return effect(EffectKind::asymmetric_friction, {0, 0, 0}, {0.5, 0.2}, size);
      case 2:
        return effect(EffectKind::configuration_dependent_friction, {0, 0, -0.5 + rng.uniform()}, {1.0}, size);
      case 3:
        return effect(EffectKind::one_sided_spring, {onset(-0.4 - 0.4 * rng.uniform()), -1, 0}, {1.0}, size);
      case 4:
        return effect(EffectKind::position_ripple, {0.1 + 0.4 * rng.uniform(), 0, 0}, {1.0, 0.5}, size);
      case 5:
        return effect(EffectKind::configuration_dependent_inertia, {0, 0, 0}, {0.3, 1.0}, size);
      case 6:
        return effect(EffectKind::hysteresis, {0.02 + 0.08 * rng.uniform(), 0, 0}, {1.0}, size);
      case 7:
        return effect(EffectKind::linear_spring, {0, 0, 0}, {1.0}, size);
      case 8:
        return effect(EffectKind::cubic_stiffness, {-0.3 + 0.6 * rng.uniform(), 0, 0}, {0.5, 1.0}, size);
      case 9:
        return effect(EffectKind::velocity_squared_drag, {0, 0, 0}, {1.0}, size);
      default:
        return effect(EffectKind::time_shift, {so.Ts, 0, 0}, {rng.uniform() < 0.5 ? 1.0 : -1.0}, size);
    }
  };
  std::vector<HiddenEffect> h;
  VectorX<double> add;  // a hidden term not of a library kind's exact form (shape variants, gaps)
  auto add_term = [&](const VectorX<double>& x) { add = add.size() ? VectorX<double>(add + x) : x; };
  // Kinds of the menu that go together: not the same kind twice, and not two springs of which
  // one contains the other (linear in cubic, one-sided next to linear).
  auto compatible = [](const std::vector<int>& picked, int j) {
    for (int i : picked) {
      if (i == j) return false;
      const auto spring = [](int x) { return x == 3 || x == 7 || x == 8 || x == 12 || x == 13; };
      if (spring(i) && spring(j)) return false;
      if ((i == 11 || i == 0) && (j == 11 || j == 0)) return false;  // two smooth sign levels
    }
    return true;
  };
  // 0-10 library kinds, 11 tanh Coulomb, 12 smooth spring onset, 13 hardening spring (the shape
  // variants, named as the kind they are a variant of).
  auto add_component = [&](int i, double size) {
    const Motion<double> m = motion();
    if (i < kAllKinds) {
      h.push_back(pick_single(i, size));
      sc.expect.push_back(effect_name(h.back().effect.kind));
    } else if (i == 11) {
      so.Fc = 0;
      sc.fixed = {2};
      h.push_back(effect(EffectKind::coulomb_friction, {vmax * (0.01 + 0.04 * rng.uniform()), 0, 0}, {1.0}, size));
      sc.expect.push_back("coulomb_friction");
    } else if (i == 12) {
      const double q0 = onset(-0.4 - 0.4 * rng.uniform()), w = 0.02 + 0.08 * rng.uniform();
      add_term(with_rms(smooth_spring(m, q0, w), size * so.noise_std));
      sc.expect.push_back("one_sided_spring");
    } else {
      const double q0 = 0.6 + 0.3 * rng.uniform();
      VectorX<double> x = (m.q.array() / q0).cube().matrix();
      add_term(with_rms(x, size * so.noise_std));
      sc.expect.push_back("cubic_stiffness");
    }
  };
  if (family == "null" || family == "null, measured position" || family.rfind("null, closed loop", 0) == 0) {
    if (family == "null") {
      so.samples = 2000;
      so.Ts = 0.015;
    }
  } else if (family == "null, smooth friction") {
    so.samples = 6000;
    so.Ts = 0.005;
    so.v_eps = vmax * (0.01 + 0.04 * rng.uniform());
  } else if (family == "single") {
    add_component(int(rng.below(kOldKinds)), 3.0);
  } else if (family == "single, new kinds") {
    add_component(kOldKinds + int(rng.below(kAllKinds - kOldKinds)), 3.0);
  } else if (family == "tanh Coulomb") {
    add_component(11, 3.0);
  } else if (family == "smooth spring onset") {
    add_component(12, 3.0);
  } else if (family == "spring onset, quadratic blend") {
    const double q0 = onset(-0.4 - 0.4 * rng.uniform()), w = 0.02 + 0.08 * rng.uniform();
    add_term(with_rms(blended_spring(motion(), q0, w), 3.0 * so.noise_std));
    sc.expect.push_back("one_sided_spring");
  } else if (family == "hardening spring") {
    add_component(13, 3.0);
  } else if (family == "200 Hz" || family == "1 kHz" || family == "5 kHz" || family == "measured position, 1 kHz" ||
             family.rfind("closed loop, 1 kHz", 0) == 0) {
    // The time shift is left out here: at 3 noise std its shift is more samples at high rates than
    // a logging shift can be (time_shift's plausibility rule), and a plant has no time shift.
    add_component(int(rng.below(kAllKinds - 1)), 3.0);
  } else if (family == "two effects") {
    const int i = int(rng.below(kOldKinds));
    int j = int(rng.below(kOldKinds - 1));
    if (j >= i) ++j;
    add_component(i, 3.0);
    add_component(j, 3.0);
  } else if (family == "two effects, shape variants" || family == "three effects, shape variants") {
    const int n = family[0] == 't' && family[1] == 'w' ? 2 : 3;
    std::vector<int> picked;
    while (int(picked.size()) < n) {
      const int j = int(rng.below(14));
      if (compatible(picked, j)) picked.push_back(j);
    }
    if (std::find(picked.begin(), picked.end(), 11) != picked.end()) add_component(11, 3.0);  // sets Fc = 0 first
    for (int j : picked)
      if (j != 11) add_component(j, 3.0);
  } else if (family == "gap: kind left out") {
    const int i = int(rng.below(3));
    const EffectKind k = i == 0 ? EffectKind::one_sided_spring
                                : (i == 1 ? EffectKind::position_ripple : EffectKind::configuration_dependent_inertia);
    h.push_back(pick_single(i == 0 ? 3 : (i == 1 ? 4 : 5), 3.0));
    sc.left_out = {k};

    if (k == EffectKind::one_sided_spring) sc.left_out.push_back(EffectKind::cubic_stiffness);  // the nearest spring kinds too
    sc.gap_variable = i == 2 ? "q*qdd" : "q";                                                   // the inertia term is h(q) qdd
  } else if (family == "gap: position bump") {
    const Motion<double> m = motion();
    const double lo = m.q.minCoeff(), hi = m.q.maxCoeff();
    const double qb = lo + (hi - lo) * (0.25 + 0.5 * rng.uniform()), w = (hi - lo) * (0.04 + 0.08 * rng.uniform());
    add_term(with_rms(position_bump(m, qb, w), 3.0 * so.noise_std));
    sc.gap_variable = "q";
  }
  if (family.rfind("closed loop", 0) == 0 || family.rfind("null, closed loop", 0) == 0) {
    closed_loop(sc, so, h, family.find("known loop") != std::string::npos, family.find("reference") != std::string::npos);
    return sc;
  }
  sc.rec = make_synthetic(so, h);
  if (add.size()) {
    sc.rec.u += add;
    sc.rec.hidden += add;
  }
  if (family == "measured position, 1 kHz" || family == "null, measured position")
    measured_position(sc, quantised(sc.rec.m.q), sc.rec.u, so.Ts);
  return sc;
}

FamilyResult run_family(const std::string& family, int seeds, std::uint64_t base, bool quick, std::ostream& log) {
  FamilyResult fr;
  fr.name = family;
  fr.is_null = family.rfind("null", 0) == 0;
  fr.is_gap = family.rfind("gap", 0) == 0;
  for (int s = 0; s < seeds; ++s) {
    const Scenario sc = make_scenario(family, base + std::uint64_t(s), quick);
    DiscoveryOptions<double> opt;
    opt.fit.fixed = sc.fixed;
    if (quick) opt.naming.replicates = 99;
    opt.instrument = sc.instrument;
    for (EffectKind k : sc.left_out)
      opt.candidates.kinds.erase(std::find(opt.candidates.kinds.begin(), opt.candidates.kinds.end(), k));
    const auto rep = discover(AugmentedModel<LinearAxisModeld>(), VectorX<double>::Zero(4), sc.rec.m, sc.rec.u,
                              interleaved_split(sc.rec.m.size()), opt, sc.simulation);
    std::vector<std::string> got;
    for (const auto& e : rep.effects) got.push_back(e.name);
    std::vector<std::string> a = got, b = sc.expect;
    std::sort(a.begin(), a.end());
    std::sort(b.begin(), b.end());
    ++fr.runs;
    fr.any += !got.empty();
    fr.exact += a == b;
    fr.gap_any += rep.gap.found;
    const std::string gap = rep.gap.factor.empty() ? rep.gap.variable : rep.gap.variable + "*" + rep.gap.factor;
    fr.gap_right += rep.gap.found && gap == sc.gap_variable;
    fr.stacked += got.size() >= 3 && fr.is_gap;
    const bool false_gap = !fr.is_gap && !b.empty() && a == b && rep.gap.found;
    fr.gap_beside_exact += false_gap;
    if (false_gap)
      log << family << " seed " << base + std::uint64_t(s) << ": the right set, and a gap " << gap << " (share " << rep.gap.share
          << ")\n";
    if (a != b || (fr.is_gap && !(rep.gap.found && gap == sc.gap_variable))) {
      log << family << " seed " << base + std::uint64_t(s) << ": expected {";
      for (const auto& x : b) log << x << " ";
      log << "} got {";
      for (const auto& x : a) log << x << " ";
      log << "}" << (rep.gap.found ? " gap " + gap : "")
          << (fr.is_gap ? " (expected gap " + sc.gap_variable +
                              (sc.left_out.empty() ? "" : std::string(", ") + effect_name(sc.left_out[0])) + ")"
                        : "")
          << "; stop: " << rep.stop << "\n";
      if (std::getenv("PGNN_EVAL_TRACE")) {  // the decisions behind a miss
        for (const auto& e : rep.effects) {
          log << "    named " << e.name << " share " << e.share << " held-out z " << e.heldout_z;
          for (const auto& a : e.amplitudes) log << " " << a.name << " " << a.value;
          for (const auto& a : e.parameters) log << " " << a.name << " " << a.value;
          log << "\n";
        }
        for (const auto& r : rep.refinements)
          log << "    refined " << r.parameter << " " << r.before << " -> " << r.after << " at step " << r.step
              << (r.accepted ? "" : " (not kept)") << ", held-out z " << r.heldout_z << "\n";
        for (const auto& e : rep.rejected)
          log << "    rejected " << e.name << ": " << e.rejected_because << " (held-out z " << e.heldout_z << " gain "
              << e.heldout_gain << " share " << e.share << ")\n";
        if (fr.is_gap) {
          log << "    gap scores (critical " << rep.gap.z_critical << "):";
          for (const auto& [v, z] : rep.gap.scores) log << " " << v << " " << z;
          log << "\n";
        }
        for (const auto& e : rep.not_identifiable) log << "    not identifiable " << e.name << " (" << e.absorbed_by << ")\n";
        for (const auto& e : rep.weakly_identifiable) log << "    weak " << e.name << " " << e.outside_fraction << "\n";
        for (const auto& st : rep.steps) {
          log << "    step: excess " << st.excess() << " of " << st.residual_energy << ", family critical " << st.family_critical
              << ";";
          for (const auto& c : st.scores)
            if (c.score > 0 || (std::getenv("PGNN_EVAL_ALL") && c.identifiable))
              log << " " << c.name << " (fraction " << c.fraction << ", z " << c.z << ", score " << c.score << ")";
          log << "\n";
        }
      }
    }
  }
  return fr;
}

int run_unseen(const std::string& doc, std::uint64_t base, bool quick, int null_seeds, int seeds, const std::string& only) {
  const std::vector<std::string> families = {"null",
                                             "null, smooth friction",
                                             "null, measured position",
                                             "null, closed loop",
                                             "null, closed loop, known loop",
                                             "null, closed loop, reference",
                                             "single",
                                             "single, new kinds",
                                             "tanh Coulomb",
                                             "smooth spring onset",
                                             "spring onset, quadratic blend",
                                             "hardening spring",
                                             "200 Hz",
                                             "1 kHz",
                                             "5 kHz",
                                             "measured position, 1 kHz",
                                             "closed loop, 1 kHz",
                                             "closed loop, 1 kHz, known loop",
                                             "closed loop, 1 kHz, reference",
                                             "two effects",
                                             "two effects, shape variants",
                                             "three effects, shape variants",
                                             "gap: kind left out",
                                             "gap: position bump"};
  std::ostringstream md, log;
  md << "| family | runs | exact set | anything named | null false alarms (CP 95 % upper) | gap reported | gap beside the right "
        "set | gap reported, right variable | >= 3 partial effects |\n"
        "|---|---|---|---|---|---|---|---|---|\n";
  for (const auto& f : families) {
    if (!only.empty() && f.find(only) == std::string::npos) continue;
    const bool is_null = f.rfind("null", 0) == 0;
    const bool costly =
        f == "1 kHz" || f == "5 kHz" || f.find("measured") != std::string::npos || f.find("closed") != std::string::npos;
    const int n = f == "null" ? null_seeds : (costly ? std::max(1, seeds / 2) : seeds);
    const FamilyResult r = run_family(f, n, base, quick, log);
    char buf[400];
    std::snprintf(
        buf, sizeof buf, "| %s | %d | %.1f %% | %.1f %% | %s | %.1f %% | %s | %s | %s |\n", f.c_str(), r.runs,
        100.0 * r.exact / r.runs, 100.0 * r.any / r.runs,
        is_null ? (std::to_string(r.any) + " (" + std::to_string(100 * cp_upper(r.any, r.runs)).substr(0, 5) + " %)").c_str()
                : "",
        100.0 * r.gap_any / r.runs,
        is_null || r.is_gap ? "" : (std::to_string(r.gap_beside_exact) + " of " + std::to_string(r.exact)).c_str(),
        r.is_gap ? (std::to_string(100 * r.gap_right / r.runs) + " %").c_str() : "",
        r.is_gap ? std::to_string(r.stacked).c_str() : "");
    md << buf;
    std::printf("%s", buf);
    std::fflush(stdout);
  }
  pgnn::write_file_atomic(doc, md.str() + "\nMisses:\n\n```\n" + log.str() + "```\n");
  std::printf("%s", log.str().c_str());
  return 0;
}

}  // namespace

int run(int argc, char** argv) {
  int n_null = 200, n_seeds = 20;
  std::string out = "docs/discovery", only;
  std::string emps = "examples/data/emps/emps_train.csv";
  bool real_only = false, unseen = false, quick = false;
  std::uint64_t base = 2000;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    real_only |= a == "--real-only";
    unseen |= a == "--unseen";
    quick |= a == "--quick";
    if (a == "--base" && i + 1 < argc) base = std::uint64_t(std::atoll(argv[i + 1]));
  }
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string a = argv[i];
    if (a == "--real-only" || a == "--unseen" || a == "--quick") {
      --i;
      continue;
    }
    if (a == "--null") n_null = std::atoi(argv[i + 1]);
    else if (a == "--seeds") n_seeds = std::atoi(argv[i + 1]);
    else if (a == "--out") out = argv[i + 1];
    else if (a == "--emps") emps = argv[i + 1];
    else if (a == "--only") only = argv[i + 1];
  }
  // Before any long run: a directory that cannot be made is an error now, not a lost report later.
  pgnn::make_directories(out);
  if (unseen) return run_unseen(out + "/unseen.md", base, quick, n_null, n_seeds, only);
  if (real_only) {
    pgnn::write_file_atomic(out + "/real_records.md", real_records(emps));
    std::printf("wrote %s/real_records.md\n", out.c_str());
    return 0;
  }
  std::ostringstream md;
  md << "# Discovery workflow: evaluation\n\nGenerated by `examples/discovery_eval.cpp`. Synthetic linear axis "
        "u = M qdd + Fv qd + Fc sgn(qd) + offset + hidden effect + AR(1) noise (std 0.05, coefficient 0.5), "
        "3000 samples of multi-sine excitation, 70/30 interleaved train/held-out split, "
        "family-wise alpha = 0.01 per run, 199 block-bootstrap replicates, held-out confirmation at 0.01.\n\n";

  // 1. Null.
  int fa = 0;
  for (int s = 0; s < n_null; ++s) {
    SyntheticOptions so;
    so.seed = 100000 + std::uint64_t(s);
    const auto rec = make_synthetic(so, {});
    const auto rep = discover(AugmentedModel<LinearAxisModeld>(), VectorX<double>::Zero(4), rec.m, rec.u,
                              interleaved_split(rec.m.size()), DiscoveryOptions<double>{});
    fa += !rep.effects.empty();
  }
  const double ub = cp_upper(fa, n_null);
  std::printf("null: %d false alarms in %d seeds, rate %.4f, Clopper-Pearson 95%% upper bound %.4f\n", fa, n_null,
              double(fa) / n_null, ub);
  md << "## False alarms (nothing hidden)\n\n| seeds | runs with an effect named | rate | Clopper-Pearson 95 % upper bound |\n"
        "|---|---|---|---|\n| "
     << n_null << " | " << fa << " | " << double(fa) / n_null << " | " << ub << " |\n\n";

  // 2. Power.
  const std::vector<EffectCase> cases = {
      {EffectKind::coulomb_friction, {0, 0, 0}, {1.0}, {2}},
      {EffectKind::stribeck_friction, {0.05, 0, 0}, {1.0}, {}},
      {EffectKind::asymmetric_friction, {0, 0, 0}, {0.5, 0.2}, {}},
      {EffectKind::configuration_dependent_friction, {0, 0, 0.0}, {1.0}, {}},
      {EffectKind::one_sided_spring, {-0.6, -1, 0}, {1.0}, {}},
      {EffectKind::position_ripple, {0.3, 0, 0}, {1.0, 0.5}, {}},
      {EffectKind::offset, {0, 0, 0}, {1.0}, {3}},
      {EffectKind::configuration_dependent_inertia, {0, 0, 0}, {0.3, 1.0}, {}},
      {EffectKind::hysteresis, {0.05, 0, 0}, {1.0}, {}},
  };
  const std::vector<double> sizes = {0.25, 0.5, 1.0, 1.5, 2.0, 3.0};
  std::ostringstream csvf;
  csvf << "effect,size_over_noise,named_correctly,named_anything,seeds\n";
  md << "## Detection rate against effect size\n\nSize = RMS of the hidden effect's contribution / noise std. "
        "Cell: fraction of "
     << n_seeds
     << " seeds in which the first named effect is the hidden one "
        "(in brackets: anything named).\n\n| effect |";
  for (double s : sizes) md << " " << s << " |";
  md << "\n|---|";
  for (std::size_t i = 0; i < sizes.size(); ++i) md << "---|";
  md << "\n";
  for (const auto& c : cases) {
    md << "| " << effect_name(c.k) << " |";
    for (double size : sizes) {
      int ok = 0, any = 0;
      for (int s = 0; s < n_seeds; ++s) {
        SyntheticOptions so;
        so.seed = 5000 + std::uint64_t(s);
        for (int i : c.fixed) (i == 2 ? so.Fc : so.offset) = 0;
        Effect<double> e;
        e.kind = c.k;
        e.p = c.p;
        const auto m0 = multisine_motion(so);
        const auto rec = make_synthetic(so, {scaled_effect(e, c.shape, size * so.noise_std, m0)});
        DiscoveryOptions<double> opt;
        opt.fit.fixed = c.fixed;
        const auto rep = discover(AugmentedModel<LinearAxisModeld>(), VectorX<double>::Zero(4), rec.m, rec.u,
                                  interleaved_split(rec.m.size()), opt);
        any += !rep.effects.empty();
        ok += !rep.effects.empty() && rep.effects[0].name == effect_name(c.k);
      }
      const double r = double(ok) / n_seeds;
      csvf << effect_name(c.k) << "," << size << "," << r << "," << double(any) / n_seeds << "," << n_seeds << "\n";
      char buf[64];
      std::snprintf(buf, sizeof buf, " %.2f (%.2f) |", r, double(any) / n_seeds);
      md << buf;
      std::printf("%-34s size %.2f: named %.2f, anything %.2f\n", effect_name(c.k), size, r, double(any) / n_seeds);
      std::fflush(stdout);
    }
    md << "\n";
  }
  pgnn::write_file_atomic(out + "/detection_rates.csv", csvf.str());

  // 3. EMPS and roll axis.
  pgnn::write_file_atomic(out + "/real_records.md", real_records(emps));
  md << "\nReal and closed-loop records (EMPS, roll-axis simulator): see `real_records.md`.\n";
  md << "\nPlot: `power.png` (detection rate against size per effect; the dashed line is the null "
        "false-alarm rate).\n";
  pgnn::write_file_atomic(out + "/detection_rates.md", md.str());
  // gnuplot script.
  {
    std::ostringstream gp;
    gp << "set terminal pngcairo size 900,600\nset output '" << out << "/power.png'\nset datafile separator ','\n"
       << "set xlabel 'effect RMS / noise std'\nset ylabel 'named correctly'\nset yrange [0:1.05]\nset key outside right\n"
       << "set title 'Discovery power (false-alarm rate " << double(fa) / n_null << ", CP95 bound " << ub << ")'\nplot ";
    for (std::size_t i = 0; i < cases.size(); ++i)
      gp << "'" << out << "/detection_rates.csv' using (strcol(1) eq '" << effect_name(cases[i].k)
         << "' ? $2 : 1/0):3 with linespoints title '" << effect_name(cases[i].k) << "', ";
    gp << double(fa) / n_null << " with lines dashtype 2 lc 'black' title 'false alarms'\n";
    pgnn::write_file_atomic(out + "/power.gp", gp.str());
  }
  if (std::system(("gnuplot '" + out + "/power.gp' 2>/dev/null").c_str()) != 0)
    std::printf("gnuplot failed or not found; see power.gp\n");
  std::printf("wrote %s/detection_rates.md\n", out.c_str());
  return ub <= 0.05 ? 0 : 1;
}

int main(int argc, char** argv) {
  try {
    return run(argc, argv);
  } catch (const pgnn::Error& e) {
    std::fprintf(stderr, "discovery_eval: error: %s\n", e.what());
    return 2;
  }
}
