// User-defined effect kinds: evaluated like the built-ins, found by discovery and added to the
// model, refitted, saved in a model file and rebound on load through an EffectRegistry.
#include <catch2/catch.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>

#include <pgnn/discovery/discovery.hpp>
#include <pgnn/pgnn.hpp>

using namespace pgnn;
using namespace pgnn::discovery;
using Catch::Matchers::Contains;
namespace fs = std::filesystem;

namespace {

// A force quadratic in the distance from a position c: a (q - c)^2. Not in the built-in library,
// and not in the linear axis model's span; c is identifiable through the linear term -2 a c q.
template <class S>
UserEffect<S> quadratic_position() {
  UserEffect<S> d;
  d.name = "quadratic_position";
  d.parameter_names = {"c"};
  d.amplitude_names = {"a"};
  d.columns = [](S q, S, S, const std::array<S, 3>& p, EffectState<S>&, S* out) noexcept {
    const S e = q - p[0];
    out[0] = e * e;
  };
  d.check = [](const std::array<S, 3>& p) {
    return std::abs(p[0]) < S(10) ? std::string() : std::string("|c| must be below 10 rad");
  };
  return d;
}

fs::path tmpdir() {
  const fs::path d = fs::temp_directory_path() / ("pgnn_user_effect_test_" + std::to_string(::getpid()));
  fs::create_directories(d);
  return d;
}

std::string read(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

}  // namespace

TEST_CASE("A user effect definition is validated") {
  EffectRegistryd reg;
  auto d = quadratic_position<double>();
  reg.add(d);
  CHECK_THROWS_WITH(reg.add(d), Contains("already registered"));
  auto bad = d;
  bad.name = "coulomb_friction";
  CHECK_THROWS_WITH(EffectRegistryd{}.add(bad), Contains("built-in"));
  bad = d;
  bad.amplitude_names.clear();
  CHECK_THROWS_WITH(EffectRegistryd{}.add(bad), Contains("columns"));
  bad = d;
  bad.amplitude_names = {"a", "b", "c", "d", "e"};
  CHECK_THROWS_WITH(EffectRegistryd{}.add(bad), Contains("columns"));
  bad = d;
  bad.parameter_names = {"p", "q", "r", "s"};
  CHECK_THROWS_WITH(EffectRegistryd{}.add(bad), Contains("at most 3"));
  bad = d;
  bad.columns = nullptr;
  CHECK_THROWS_WITH(EffectRegistryd{}.add(bad), Contains("column function"));
  CHECK_THROWS_WITH(reg.make("nope"), Contains("no user effect 'nope'") && Contains("quadratic_position"));
  // The definition's own parameter check runs wherever an effect is validated.
  AugmentedModel<LinearAxisModeld> m;
  CHECK_THROWS_WITH(m.add_effect(reg.make("quadratic_position", {20.0, 0, 0})), Contains("|c| must be below 10 rad"));
  Effect<double> orphan;
  orphan.kind = EffectKind::user;
  CHECK_THROWS_WITH(m.add_effect(orphan), Contains("needs its definition"));
}

TEMPLATE_TEST_CASE("A user effect in an AugmentedModel: regressor, Jacobian and streaming agree", "[user-effect]", double,
                   float) {
  using S = TestType;
  EffectRegistry<S> reg;
  reg.add(quadratic_position<S>());
  AugmentedModel<LinearAxisModel<S>> model;
  model.add_effect(reg.make("quadratic_position", {S(0.25), S(0), S(0)}));
  REQUIRE(model.num_params() == 5);
  CHECK(model.parameter_name(4) == "quadratic_position.a");
  const Index n = 200;
  Motion<S> m{VectorX<S>(n), VectorX<S>(n), VectorX<S>(n)};
  for (Index k = 0; k < n; ++k) {
    const S t = S(k) / S(n);
    m.q(k) = std::sin(S(6) * t);
    m.qd(k) = S(6) * std::cos(S(6) * t);
    m.qdd(k) = -S(36) * std::sin(S(6) * t);
  }
  VectorX<S> zeta(5);
  zeta << S(2), S(1), S(0.3), S(0.1), S(-0.7);
  const VectorX<S> f = model.evaluate(m, zeta);
  const MatrixX<S> X = model.regressor(m, VectorX<S>());
  auto st = model.make_state();
  double worst = 0, worst_formula = 0;
  for (Index k = 0; k < n; ++k) {
    const S e = m.q(k) - S(0.25);
    worst_formula = std::max(worst_formula, std::abs(double(X(k, 4) - e * e)));
    worst = std::max(worst, std::abs(double(model.eval(m.q(k), m.qd(k), m.qdd(k), zeta.data(), st) - f(k))));
  }
  const double tol = std::is_same<S, double>::value ? 1e-12 : 1e-5;
  CHECK(worst_formula < tol);
  CHECK(worst < tol * 10);
  // The effect amplitude enters linearly: its Jacobian column is the regressor column.
  const MatrixX<S> J = model.jacobian(m, zeta);
  CHECK((J.col(4) - X.col(4)).cwiseAbs().maxCoeff() < S(tol));
}

TEST_CASE("discovery: a hidden user effect is named, added, refitted, and the loop goes on") {
  EffectRegistryd reg;
  const auto def = reg.add(quadratic_position<double>());
  // Hidden: the user effect and a built-in position ripple, each well above the noise.
  SyntheticOptions so;
  Effect<double> ripple;
  ripple.kind = EffectKind::position_ripple;
  ripple.p = {0.3, 0, 0};
  const Motion<double> m0 = multisine_motion(so);
  const HiddenEffect hs = scaled_effect(ripple, {1.0, 0.5}, 4 * so.noise_std, m0);
  const HiddenEffect hq = scaled_effect(make_user_effect(def, {0.3, 0, 0}), {1.0}, 4 * so.noise_std, m0);
  const SyntheticRecord rec = make_synthetic(so, {hs, hq});
  DiscoveryOptions<double> opt;
  std::vector<ParamPoint<double>> grid;
  for (int i = 0; i <= 12; ++i) grid.push_back({-0.9 + 0.15 * i, 0, 0});
  opt.extra_candidates.push_back(user_candidate<double>(def, grid, 0));
  const Split split = interleaved_split(rec.m.size());
  const auto rep = discover(AugmentedModel<LinearAxisModeld>(), VectorX<double>::Zero(4), rec.m, rec.u, split, opt);
  std::vector<std::string> found;
  for (const auto& e : rep.effects) found.push_back(e.name);
  std::string diag = "found: " + ::Catch::Detail::stringify(found);
  for (const auto& e : rep.rejected) diag += "; rejected " + e.name + " (held-out gain " + std::to_string(e.heldout_gain) + ")";
  INFO(diag);
  REQUIRE(rep.effects.size() == 2);
  const auto user_at = std::find(found.begin(), found.end(), "quadratic_position") - found.begin();
  REQUIRE(user_at < 2);
  CHECK(std::find(found.begin(), found.end(), "position_ripple") != found.end());
  const auto& fe = rep.effects[std::size_t(user_at)];
  REQUIRE(fe.parameters.size() == 1);
  CHECK(fe.parameters[0].name == "c");
  CHECK(std::abs(fe.parameters[0].value - 0.3) < 0.05);
  CHECK(std::isfinite(fe.parameters[0].std_error));
  CHECK(std::abs(fe.amplitudes[0].value - hq.amplitude[0]) < 4 * fe.amplitudes[0].std_error + 0.05 * std::abs(hq.amplitude[0]));
  CHECK(fe.heldout_rms_after < fe.heldout_rms_before);
  // The effect is in the final model, with its definition; the final residual is near the noise.
  int users = 0;
  for (const auto& e : rep.model.effects) users += e.kind == EffectKind::user && e.user == def;
  CHECK(users == 1);
  CHECK(rep.heldout_rms_after < 1.3 * so.noise_std);

  // Save the discovered model, load it back through the registry: bit-identical evaluation.
  PgnnFeedforward<LinearAxisModeld> ff;
  ff.model = rep.model;
  ff.zeta = rep.zeta;
  ff.sample_time = so.Ts;
  ff.method = "physical";
  const fs::path d = tmpdir();
  const fs::path path = d / "discovered.json";
  save_model(ff, path.string());
  CHECK_THAT(read(path), Contains("\"quadratic_position\"") && Contains("\"user\": true"));
  const auto back = load_model<LinearAxisModeld>(path.string(), reg);
  const VectorX<double> f0 = ff.evaluate(rec.m).f, f1 = back.evaluate(rec.m).f;
  CHECK((f0 - f1).cwiseAbs().maxCoeff() == 0.0);
  // Without the definition, the error names the effect and what to do.
  CHECK_THROWS_WITH(load_model<LinearAxisModeld>(path.string()), Contains(path.string()) && Contains("quadratic_position") &&
                                                                     Contains("not registered") && Contains("EffectRegistry"));
  fs::remove_all(d);
}

TEST_CASE("discovery: a user effect's declared shape parameter is refined after it is added and not patched by a second effect") {
  // The candidate grid misses c = 0.37 by 0.07 and has no refinement of its own (refine_index -1);
  // the declared shape lets discovery refine c jointly with the model once the effect is added.
  // Without that refinement a linear spring patches the misfit 2 a (c - c_grid) q.
  EffectRegistryd reg;
  UserEffect<double> quadratic = quadratic_position<double>();
  quadratic.shape = {ShapeParameter{0, ShapeScale::absolute, -0.9, 0.9, false}};
  const auto def = reg.add(quadratic);
  SyntheticOptions so;
  const HiddenEffect hq = scaled_effect(make_user_effect(def, {0.37, 0, 0}), {1.0}, 4 * so.noise_std, multisine_motion(so));
  const SyntheticRecord rec = make_synthetic(so, {hq});
  DiscoveryOptions<double> opt;
  std::vector<ParamPoint<double>> grid;
  for (int i = 0; i <= 12; ++i) grid.push_back({-0.9 + 0.15 * i, 0, 0});
  opt.extra_candidates.push_back(user_candidate<double>(def, grid, -1));
  const auto rep =
      discover(AugmentedModel<LinearAxisModeld>(), VectorX<double>::Zero(4), rec.m, rec.u, interleaved_split(rec.m.size()), opt);
  std::string diag;
  for (const auto& e : rep.effects) diag += e.name + " ";
  for (const auto& r : rep.refinements)
    diag += "[refined " + r.parameter + " " + std::to_string(r.before) + " -> " + std::to_string(r.after) +
            (r.accepted ? "" : " not kept") + "] ";
  INFO(diag);
  REQUIRE(rep.effects.size() == 1);
  REQUIRE(rep.effects[0].name == "quadratic_position");
  bool refined = false;
  for (const auto& r : rep.refinements) refined |= r.parameter == "quadratic_position.c" && r.accepted;
  CHECK(refined);
  REQUIRE(rep.model.effects.size() == 1);
  CHECK(std::abs(rep.model.effects[0].p[0] - 0.37) < 0.02);
  CHECK(rep.heldout_rms_after < 1.1 * so.noise_std);
}

TEMPLATE_TEST_CASE("A model with a user effect saves and loads bit-identically", "[user-effect][model-file]", double, float) {
  using S = TestType;
  EffectRegistry<S> reg;
  reg.add(quadratic_position<S>());
  PgnnFeedforward<RollAxisModel<S>> ff;
  ff.model.base.set_phi(S(0.3));
  ff.model.add_effect(reg.make("quadratic_position", {S(-0.35), S(0), S(0)}));
  ff.zeta.resize(ff.model.num_params());
  ff.zeta << S(10), S(2), S(2.5), S(0.75), S(0.022), S(-0.013);
  ff.net = Mlp<S>(4, {8, 8});
  ff.net.init_glorot(3);
  ff.sample_time = S(0.002);
  ff.method = "pgnn-op";
  const fs::path d = tmpdir();
  const fs::path path = d / (std::string("user_") + (std::is_same<S, double>::value ? "d" : "f") + ".json");
  save_model(ff, path.string());
  const auto back = load_model<RollAxisModel<S>>(path.string(), reg);
  const Index n = 300;
  Motion<S> m{VectorX<S>(n), VectorX<S>(n), VectorX<S>(n)};
  for (Index k = 0; k < n; ++k) {
    m.q(k) = S(0.8) * std::sin(S(0.05) * S(k));
    m.qd(k) = S(0.04) * std::cos(S(0.05) * S(k));
    m.qdd(k) = -S(0.002) * std::sin(S(0.05) * S(k));
  }
  const auto a = ff.evaluate(m), b = back.evaluate(m);
  CHECK((a.f - b.f).cwiseAbs().maxCoeff() == S(0));
  // A registry with another definition of a different name does not satisfy the file.
  EffectRegistry<S> other;
  auto d2 = quadratic_position<S>();
  d2.name = "something_else";
  other.add(d2);
  CHECK_THROWS_WITH(load_model<RollAxisModel<S>>(path.string(), other),
                    Contains("'quadratic_position' is not registered") && Contains("registered: something_else"));
  fs::remove_all(d);
}

TEST_CASE("discovery: learn-explain-absorb with a user candidate shrinks RMS(f_C)") {
  EffectRegistryd reg;
  const auto def = reg.add(quadratic_position<double>());
  SyntheticOptions so;
  const HiddenEffect hq = scaled_effect(make_user_effect(def, {0.3, 0, 0}), {1.0}, 4 * so.noise_std, multisine_motion(so));
  const SyntheticRecord rec = make_synthetic(so, {hq});
  const Split split = make_split(rec.m.size(), SplitOptions{});
  PgnnFeedforward<LinearAxisModeld> ff;
  ff.zeta = fit_physical(ff.model, select_rows(rec.m, split.train), select_rows(rec.u, split.train), VectorX<double>::Zero(4),
                         PhysicalFitOptions<double>{})
                .zeta;
  TrainOptions<double> to;
  to.hidden = {16};
  to.max_iterations = 20000;
  to.eval_interval = 200;
  to.patience = 10;
  to.lambda = 1.0;
  to.seed = 3;
  train_pgnn(ff, rec.m, rec.u, split, to);
  std::vector<ParamPoint<double>> grid;
  for (int i = 0; i <= 12; ++i) grid.push_back({-0.9 + 0.15 * i, 0, 0});
  const auto ex =
      explain_network(ff, rec.m, split.train, NamingOptions{}, CandidateOptions{}, 4, {user_candidate<double>(def, grid, 0)});
  REQUIRE(!ex.effects.empty());
  CHECK(ex.effects[0].name == "quadratic_position");
  CHECK(std::abs(ex.effects[0].p[0] - 0.3) < 0.1);
  const auto ab = absorb(ff, ex, rec.m, rec.u, split, to);
  REQUIRE(!ab.after.model.effects.empty());
  CHECK(ab.after.model.effects[0].kind == EffectKind::user);
  CHECK(ab.after.model.effects[0].user == def);
  INFO("RMS(f_C) " << ab.fc_rms_before << " -> " << ab.fc_rms_after);
  CHECK(ab.fc_rms_after < 0.3 * ab.fc_rms_before);
}
