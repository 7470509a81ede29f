// Discovery workflow: data generated with an effect hidden, the workflow must name it.
#include <catch2/catch.hpp>

#include <cmath>
#include <fstream>
#include <string>

#include <pgnn/discovery/discovery.hpp>
#include <pgnn/pgnn.hpp>

using namespace pgnn;
using namespace pgnn::discovery;

namespace {

struct Run {
  DiscoveryReport<LinearAxisModeld> rep;
  SyntheticRecord rec;
};

// Linear axis (M, Fv, Fc, offset) under multi-sine excitation with AR(1) noise (std 0.05) and the
// hidden effects; `fixed`: base parameters held at 0 (and absent from the data).
Run run_hidden(std::vector<HiddenEffect> hidden, std::vector<int> fixed = {}, std::uint64_t seed = 1, SyntheticOptions so = {}) {
  so.seed = seed;
  for (int i : fixed) (i == 2 ? so.Fc : so.offset) = 0;
  Run r;
  r.rec = make_synthetic(so, hidden);
  DiscoveryOptions<double> opt;
  opt.fit.fixed = fixed;
  r.rep = discover(AugmentedModel<LinearAxisModeld>(), VectorX<double>::Zero(4), r.rec.m, r.rec.u,
                   interleaved_split(r.rec.m.size()), opt);
  return r;
}

HiddenEffect hidden(EffectKind k, std::array<double, 3> p, std::vector<double> shape, double rms_over_noise = 3.0) {
  Effect<double> e;
  e.kind = k;
  e.p = p;
  SyntheticOptions so;
  return scaled_effect(e, shape, rms_over_noise * so.noise_std, multisine_motion(so));
}

std::vector<std::string> names(const DiscoveryReport<LinearAxisModeld>& rep) {
  std::vector<std::string> n;
  for (const auto& e : rep.effects) n.push_back(e.name);
  return n;
}

double param(const FoundEffect<double>& e, const std::string& name) {
  for (const auto& p : e.parameters)
    if (p.name == name) return p.value;
  FAIL("no parameter " << name);
  return 0;
}

}  // namespace

TEST_CASE("discovery: every candidate is named with its parameter recovered (effect RMS = 3 noise std)") {
  struct Case {
    EffectKind k;
    std::array<double, 3> p;
    std::vector<double> shape;
    std::vector<int> fixed;
    std::string pname;
    double tol;  // absolute tolerance on the recovered parameter
  };
  const std::vector<Case> cases = {
      {EffectKind::coulomb_friction, {0, 0, 0}, {1.0}, {2}, "", 0},
      {EffectKind::stribeck_friction, {0.05, 0, 0}, {1.0}, {}, "v_s", 0.005},  // 10 %
      {EffectKind::asymmetric_friction, {0, 0, 0}, {0.5, 0.2}, {}, "", 0},
      {EffectKind::configuration_dependent_friction, {0, 0, 0.0}, {1.0}, {}, "psi", 0.1},  // rad
      {EffectKind::one_sided_spring, {-0.6, -1, 0}, {1.0}, {}, "q0", 0.02},                // rad
      {EffectKind::position_ripple, {0.3, 0, 0}, {1.0, 0.5}, {}, "period", 0.006},         // 2 %
      {EffectKind::offset, {0, 0, 0}, {1.0}, {3}, "", 0},
      {EffectKind::configuration_dependent_inertia, {0, 0, 0}, {0.3, 1.0}, {}, "", 0},
      {EffectKind::hysteresis, {0.05, 0, 0}, {1.0}, {}, "q_c", 0.0075},  // 15 %
  };
  for (const auto& c : cases) {
    const std::string expect = effect_name(c.k);
    SECTION(expect) {
      const Run r = run_hidden({hidden(c.k, c.p, c.shape)}, c.fixed);
      INFO("hidden " << expect);
      REQUIRE(r.rep.effects.size() >= 1);
      CHECK(r.rep.effects[0].name == expect);
      CHECK(r.rep.effects.size() == 1);
      CHECK(r.rep.effects[0].p_value <= 0.01);
      CHECK(r.rep.effects[0].heldout_gain > 0.05);
      CHECK(r.rep.heldout_rms_after < 1.25 * 0.05);
      CHECK(r.rep.heldout_rms_after < r.rep.heldout_rms_before);
      if (!c.pname.empty()) CHECK(std::abs(param(r.rep.effects[0], c.pname) - c.p[c.pname == "psi" ? 2 : 0]) < c.tol);
      if (c.k == EffectKind::one_sided_spring) CHECK(param(r.rep.effects[0], "side") == -1);
      if (c.k == EffectKind::configuration_dependent_friction) CHECK(param(r.rep.effects[0], "form") == 0);
    }
  }
}

TEST_CASE("discovery: a Stribeck effect is named Stribeck, not Coulomb") {
  // Base without Coulomb friction, so the Coulomb candidate competes.
  const Run r = run_hidden({hidden(EffectKind::stribeck_friction, {0.05, 0, 0}, {1.0})}, {2});
  REQUIRE(!r.rep.effects.empty());
  CHECK(r.rep.effects[0].name == "stribeck_friction");
  CHECK(std::abs(param(r.rep.effects[0], "v_s") - 0.05) < 0.005);
  for (const auto& e : r.rep.effects) CHECK(e.name != "coulomb_friction");
}

TEST_CASE("discovery: two effects at once are both found") {
  const Run r = run_hidden(
      {hidden(EffectKind::one_sided_spring, {-0.6, -1, 0}, {1.0}), hidden(EffectKind::position_ripple, {0.3, 0, 0}, {1.0, 0.5})});
  const auto n = names(r.rep);
  CHECK(n.size() == 2);
  CHECK(std::find(n.begin(), n.end(), "one_sided_spring") != n.end());
  CHECK(std::find(n.begin(), n.end(), "position_ripple") != n.end());
  CHECK(r.rep.heldout_rms_after < 1.1 * 0.05);
}

TEST_CASE("discovery: nothing is named on null data (family-wise alpha = 0.01)") {
  for (std::uint64_t seed = 1; seed <= 5; ++seed) {
    const Run r = run_hidden({}, {}, 100 + seed);
    INFO("seed " << seed);
    CHECK(r.rep.effects.empty());
    // Coulomb friction is already in the model: reported as not identifiable, absorbed by Fc.
    bool coulomb_absorbed = false;
    for (const auto& ni : r.rep.not_identifiable) coulomb_absorbed |= ni.name == "coulomb_friction" && ni.absorbed_by == "Fc";
    CHECK(coulomb_absorbed);
  }
}

TEST_CASE("discovery: an effect in the span (extra viscous damping) changes Fv and is not named") {
  SyntheticOptions so;
  so.Fv = 1.6;  // the nominal model says 1.0
  Run r;
  r.rec = make_synthetic(so, {});
  VectorX<double> z0(4);
  z0 << 2.0, 1.0, 0.3, 0.1;
  DiscoveryOptions<double> opt;
  opt.refit_initial = true;
  r.rep = discover(AugmentedModel<LinearAxisModeld>(), z0, r.rec.m, r.rec.u, interleaved_split(r.rec.m.size()), opt);
  CHECK(r.rep.effects.empty());
  CHECK(r.rep.initial_zeta(1) == Approx(1.6).margin(0.03));
}

TEST_CASE("discovery: localisation reports the region beyond a hidden end stop") {
  const Run r = run_hidden({hidden(EffectKind::one_sided_spring, {-0.6, -1, 0}, {1.0})});
  bool below = false;
  for (const auto& g : r.rep.before.regions) below |= g.variable == "q" && g.hi <= -0.55;
  CHECK(below);
  CHECK(r.rep.before.noise_std == Approx(0.05).epsilon(0.35));
  CHECK(r.rep.after.regions.size() < r.rep.before.regions.size());
}

TEST_CASE("discovery: localisation does not over-flag low-pass-filtered noise") {
  // Null residual: white noise through a zero-phase 4th-order Butterworth at 0.05 fs (the way a
  // filtered input looks after preprocessing). First differences cancel most of this noise, so a
  // difference-based sigma is ~5x too small and every region looked significant.
  SyntheticOptions so;
  const Motion<double> m = multisine_motion(so);
  const auto f = signal::butter_lowpass(4, 0.05, 1.0);
  int flagged = 0;
  for (std::uint64_t seed = 1; seed <= 5; ++seed) {
    SplitMix64 rng(seed);
    std::vector<double> w(std::size_t(m.size()));
    for (double& x : w) x = rng.normal();
    const std::vector<double> e = signal::filtfilt(f, w);
    VectorX<double> r = Eigen::Map<const VectorX<double>>(e.data(), Index(e.size()));
    const double sd = std::sqrt((r.array() - r.mean()).square().mean());
    const Localisation loc = localise<double>(r, m);
    INFO("seed " << seed << ": sample std " << sd << ", noise_std " << loc.noise_std << ", tau " << loc.tau);
    CHECK(loc.noise_std == Approx(sd).epsilon(0.25));
    CHECK(loc.tau > 5);
    flagged += int(loc.regions.size());
    // A real local disagreement is still found: +1.5 sd over one twentieth of the record (one time window).
    for (Index k = m.size() / 2; k < m.size() / 2 + m.size() / 20; ++k) r(k) += 1.5 * sd;
    const Localisation hit = localise<double>(r, m);
    bool window = false;
    for (const auto& g : hit.regions) window |= g.variable == "time" && g.mean > 0;
    CHECK(window);
  }
  CHECK(flagged <= 1);  // family-wise alpha 0.01 per call, 5 calls
}

TEST_CASE("discovery: a user candidate is searched through the same interface") {
  // A quadratic-in-position force, not in the built-in library.
  auto quad = user_candidate<double>("quadratic_position", 1, {"c"}, {{0.0, 0, 0}, {0.3, 0, 0}, {-0.3, 0, 0}},
                                     [](const Motion<double>& m, const ParamPoint<double>& p) {
                                       MatrixX<double> C(m.size(), 1);
                                       for (Index k = 0; k < m.size(); ++k) C(k, 0) = (m.q(k) - p[0]) * (m.q(k) - p[0]);
                                       return C;
                                     });
  SyntheticOptions so;
  SyntheticRecord rec = make_synthetic(so, {});
  for (Index k = 0; k < rec.m.size(); ++k) rec.u(k) += 0.3 * (rec.m.q(k) - 0.3) * (rec.m.q(k) - 0.3);
  DiscoveryOptions<double> opt;
  opt.extra_candidates.push_back(quad);
  const auto rep =
      discover(AugmentedModel<LinearAxisModeld>(), VectorX<double>::Zero(4), rec.m, rec.u, interleaved_split(rec.m.size()), opt);
  REQUIRE(!rep.effects.empty());
  CHECK(rep.effects[0].name == "quadratic_position");
  CHECK(rep.effects[0].parameters[0].value == Approx(0.3));
}

TEST_CASE("discovery: closed-loop roll axis names the hidden cable and friction, both gap views shrink") {
  const RollAxisScenario s = roll_axis_scenario(3);
  const auto rep =
      discover(roll_axis_base(s.plant), roll_axis_initial_zeta(), s.data.m, s.data.u, interleaved_split(s.data.m.size()),
               DiscoveryOptions<double>{}, roll_axis_simulation_error<RollAxisModeld>(s));
  std::vector<std::string> n;
  for (const auto& e : rep.effects) n.push_back(e.name);
  auto has = [&](const char* x) { return std::find(n.begin(), n.end(), x) != n.end(); };
  CHECK(has("one_sided_spring"));
  CHECK((has("coulomb_friction") || has("configuration_dependent_friction") || has("stribeck_friction")));
  for (const auto& e : rep.effects) {
    INFO(e.name);
    CHECK(e.heldout_rms_after < e.heldout_rms_before);
    CHECK(e.sim_error_after < e.sim_error_before);
    if (e.name == "one_sided_spring") {
      CHECK(std::abs(param(e, "q0") - s.plant.cable_onset) < sim::deg2rad(3.0));
      CHECK(param(e, "side") == -1);
    }
  }
  CHECK(rep.heldout_rms_after < 0.5 * rep.heldout_rms_before);
  CHECK(rep.sim_error_after < 0.5 * rep.sim_error_before);
}

TEST_CASE("discovery: EMPS from mass and viscous friction names coulomb_friction, offset, asymmetric_friction") {
  std::string path = std::string(PGNN_SOURCE_DIR) + "/examples/data/emps/emps_train.csv";
  if (!std::ifstream(path)) path = "/work/shared/data/emps/emps_train.csv";
  if (!std::ifstream(path)) {
    WARN("EMPS log not found; skipped");
    return;
  }
  const EmpsLog log = load_emps(path);
  CHECK(check_emps_control_law(log).cascade_better());
  // The benchmark's own IDIM-LS preprocessing: Matlab decimate() applied in parallel to the force
  // and to every model and candidate column (the relative error is defined on those rows).
  const PreprocessedRecord rec = emps_record(log, {}, true);
  DiscoveryOptions<double> opt;
  opt.fit.fixed = emps_mass_viscous_fixed();
  opt.max_effects = 3;
  opt.candidates.v_eps = 0;  // exact sign, as IDIM-LS
  opt.observation = rec.observation;
  const auto rep = discover(AugmentedModel<LinearAxisModeld>(), VectorX<double>::Zero(4), rec.m, rec.u,
                            interleaved_split(rec.m.size()), opt, emps_simulation_error<LinearAxisModeld>(log));
  for (const auto& e : rep.effects)
    INFO(e.name << ": relative error " << 100 * e.relative_error_after << " %, sim " << e.sim_error_after);
  REQUIRE(rep.effects.size() == 3);
  CHECK(rep.effects[0].name == "coulomb_friction");
  CHECK(rep.effects[1].name == "offset");
  CHECK(rep.effects[1].relative_error_after <= 0.042);  // symmetric friction (published IDIM-LS: 4.08 %)
  CHECK(rep.effects[2].name == "asymmetric_friction");
  CHECK(rep.effects[2].relative_error_after <= 0.034);  // asymmetric (published: 3.11 %)
  for (const auto& e : rep.effects) CHECK(e.sim_error_after < e.sim_error_before);
}

TEST_CASE("discovery: EMPS parallel decimation reproduces the published IDIM-LS fit") {
  std::string path = std::string(PGNN_SOURCE_DIR) + "/examples/data/emps/emps_train.csv";
  if (!std::ifstream(path)) path = "/work/shared/data/emps/emps_train.csv";
  if (!std::ifstream(path)) {
    WARN("EMPS log not found; skipped");
    return;
  }
  const EmpsLog log = load_emps(path);
  const PreprocessedRecord rec = emps_record(log, {}, true);
  REQUIRE(rec.u.size() == 2480);                 // decimate(., 10) of samples 50..24841
  const AugmentedModel<LinearAxisModeld> model;  // v_eps = 0: exact sign
  const MatrixX<double> X = rec.observation.columns(model.jacobian(rec.observation.full, VectorX<double>::Zero(4)));
  PhysicalFitOptions<double> fo;
  fo.observation = rec.observation;
  const auto fit = fit_physical(model, rec.m, rec.u, VectorX<double>::Zero(4), fo);
  const double rel = (rec.u - X * fit.zeta).norm() / rec.u.norm();
  INFO("M = " << fit.zeta(0) << ", Fv = " << fit.zeta(1) << ", Fc = " << fit.zeta(2) << ", offset = " << fit.zeta(3)
              << ", rel = " << rel);
  // Published (Janot, Gautier, Brunot 2019): M = 95.1089, Fv = 203.5034, Fc = 20.3935, 4.08 %.
  CHECK(fit.zeta(0) == Approx(95.1089).epsilon(2e-5));
  CHECK(fit.zeta(1) == Approx(203.5034).epsilon(2e-5));
  CHECK(fit.zeta(2) == Approx(20.3935).epsilon(5e-5));
  CHECK(100 * rel == Approx(4.08).margin(0.005));
  // Subsampling every 10th row instead (no decimation filter) leaves the force noise above 40 Hz in.
  const PreprocessedRecord sub = emps_record(log);
  const MatrixX<double> Xs = model.jacobian(sub.m, VectorX<double>::Zero(4));
  const auto fs = fit_physical(model, sub.m, sub.u, VectorX<double>::Zero(4));
  CHECK((sub.u - Xs * fs.zeta).norm() / sub.u.norm() > rel + 0.001);
}

TEST_CASE("discovery: learn-explain-absorb shrinks RMS(f_C)") {
  SyntheticOptions so;
  const SyntheticRecord rec = make_synthetic(so, {hidden(EffectKind::one_sided_spring, {-0.6, -1, 0}, {1.0}, 4.0)});
  SplitOptions spo;
  const Split split = make_split(rec.m.size(), spo);
  PgnnFeedforward<LinearAxisModeld> ff;
  PhysicalFitOptions<double> fo;
  ff.zeta =
      fit_physical(ff.model, select_rows(rec.m, split.train), select_rows(rec.u, split.train), VectorX<double>::Zero(4), fo).zeta;
  TrainOptions<double> to;
  to.hidden = {16};
  to.max_iterations = 20000;
  to.eval_interval = 200;
  to.patience = 10;
  to.lambda = 1.0;
  to.seed = 3;
  train_pgnn(ff, rec.m, rec.u, split, to);
  const auto ex = explain_network(ff, rec.m, split.train);
  REQUIRE(!ex.effects.empty());
  CHECK(ex.effects[0].name == "one_sided_spring");
  CHECK(std::abs(ex.effects[0].p[0] - (-0.6)) < 0.05);
  const auto ab = absorb(ff, ex, rec.m, rec.u, split, to);
  CHECK(ab.fc_rms_after < 0.3 * ab.fc_rms_before);
}
