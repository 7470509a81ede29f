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
  r.rep = discover(AugmentedModel<LinearAxisModeld>(), VectorX<double>::Zero(4), r.rec.m, r.rec.u, interleaved_split(r.rec.m.size()), opt);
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
      {EffectKind::stribeck_friction, {0.05, 0, 0}, {1.0}, {}, "v_s", 0.005},         // 10 %
      {EffectKind::asymmetric_friction, {0, 0, 0}, {0.5, 0.2}, {}, "", 0},
      {EffectKind::configuration_dependent_friction, {0, 0, 0.0}, {1.0}, {}, "psi", 0.1},  // rad
      {EffectKind::one_sided_spring, {-0.6, -1, 0}, {1.0}, {}, "q0", 0.02},            // rad
      {EffectKind::position_ripple, {0.3, 0, 0}, {1.0, 0.5}, {}, "period", 0.006},     // 2 %
      {EffectKind::offset, {0, 0, 0}, {1.0}, {3}, "", 0},
      {EffectKind::configuration_dependent_inertia, {0, 0, 0}, {0.3, 1.0}, {}, "", 0},
      {EffectKind::hysteresis, {0.05, 0, 0}, {1.0}, {}, "q_c", 0.0075},                // 15 %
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
  const Run r = run_hidden({hidden(EffectKind::one_sided_spring, {-0.6, -1, 0}, {1.0}),
                            hidden(EffectKind::position_ripple, {0.3, 0, 0}, {1.0, 0.5})});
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
  const auto rep = discover(AugmentedModel<LinearAxisModeld>(), VectorX<double>::Zero(4), rec.m, rec.u, interleaved_split(rec.m.size()), opt);
  REQUIRE(!rep.effects.empty());
  CHECK(rep.effects[0].name == "quadratic_position");
  CHECK(rep.effects[0].parameters[0].value == Approx(0.3));
}

TEST_CASE("discovery: closed-loop roll axis names the hidden cable and friction, both gap views shrink") {
  const RollAxisScenario s = roll_axis_scenario(3);
  const auto rep = discover(roll_axis_base(s.plant), roll_axis_initial_zeta(), s.data.m, s.data.u, interleaved_split(s.data.m.size()),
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
  const PreprocessedRecord rec = emps_record(log);
  DiscoveryOptions<double> opt;
  opt.fit.fixed = emps_mass_viscous_fixed();
  opt.max_effects = 3;
  opt.candidates.v_eps = 0;  // exact sign, as IDIM-LS
  const auto rep = discover(AugmentedModel<LinearAxisModeld>(), VectorX<double>::Zero(4), rec.m, rec.u, interleaved_split(rec.m.size()),
                            opt, emps_simulation_error<LinearAxisModeld>(log));
  REQUIRE(rep.effects.size() == 3);
  CHECK(rep.effects[0].name == "coulomb_friction");
  CHECK(rep.effects[1].name == "offset");
  CHECK(rep.effects[1].relative_error_after <= 0.0425);  // symmetric friction: 4.22 % (published IDIM-LS: 4.08 %)
  CHECK(rep.effects[2].name == "asymmetric_friction");
  CHECK(rep.effects[2].relative_error_after <= 0.034);  // asymmetric: 3.31 % (published: 3.11 %)
  for (const auto& e : rep.effects) CHECK(e.sim_error_after < e.sim_error_before);
}

TEST_CASE("discovery: learn-explain-absorb shrinks RMS(f_C)") {
  SyntheticOptions so;
  const SyntheticRecord rec = make_synthetic(so, {hidden(EffectKind::one_sided_spring, {-0.6, -1, 0}, {1.0}, 4.0)});
  SplitOptions spo;
  const Split split = make_split(rec.m.size(), spo);
  PgnnFeedforward<LinearAxisModeld> ff;
  PhysicalFitOptions<double> fo;
  ff.zeta = fit_physical(ff.model, select_rows(rec.m, split.train), select_rows(rec.u, split.train), VectorX<double>::Zero(4), fo).zeta;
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
