// Conformance suite: one set of properties stamped onto every effect kind (every row of the
// built-in table, so a new kind is covered by adding it, and a user kind) and every base model
// (LinearAxisModel, RollAxisModel and the worked custom model), in float and double:
// derivatives against finite differences, names, constants, save/load bit-identical, real time
// equal to batch across a record seam, and the plausibility rules.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <set>
#include <string>
#include <type_traits>

#include <pgnn/discovery/candidates.hpp>
#include <pgnn/io/model_file.hpp>
#include <pgnn/models/effect_registry.hpp>
#include <pgnn/models/linear_axis_model.hpp>
#include <pgnn/models/roll_axis_model.hpp>
#include <pgnn/nn/random.hpp>
#include <pgnn/realtime/realtime_feedforward.hpp>

#include "../examples/custom_model/belt_drive_model.hpp"

using namespace pgnn;
namespace fs = std::filesystem;

namespace {

template <class S>
constexpr bool is_double = std::is_same<S, double>::value;

fs::path tmpdir() {
  const fs::path d = fs::temp_directory_path() / ("pgnn_conformance_test_" + std::to_string(::getpid()));
  fs::create_directories(d);
  return d;
}

// One record: q in about [-1, 1], analytic derivatives, sampled at Ts = 0.002 s (the time_shift
// example's sample time).
template <class S>
Motion<S> record(Index n, double phase) {
  Motion<S> m{VectorX<S>(n), VectorX<S>(n), VectorX<S>(n)};
  const double pi = 3.14159265358979323846, w1 = 2 * pi * 0.9, w2 = 2 * pi * 3.1;
  for (Index k = 0; k < n; ++k) {
    const double t = 0.002 * double(k);
    m.q(k) = S(0.8 * std::sin(w1 * t + phase) + 0.15 * std::sin(w2 * t + 0.4));
    m.qd(k) = S(0.8 * w1 * std::cos(w1 * t + phase) + 0.15 * w2 * std::cos(w2 * t + 0.4));
    m.qdd(k) = S(-0.8 * w1 * w1 * std::sin(w1 * t + phase) - 0.15 * w2 * w2 * std::sin(w2 * t + 0.4));
  }
  return m;
}
// Two records back to back: stateful terms must restart at the seam.
template <class S>
Motion<S> two_records() {
  return concatenate(std::vector<Motion<S>>{record<S>(500, 0.0), record<S>(300, 1.3)});
}

// The suite's user kind: a stateful, position-quadratic force a * z, with z a first-order lag
// of (q - c)^2; c is a shape parameter; the rule: a >= 0.
template <class S>
std::shared_ptr<const UserEffect<S>> user_kind() {
  UserEffect<S> d;
  d.name = "lagged_quadratic";
  d.parameter_names = {"c", "alpha"};
  d.amplitude_names = {"a"};
  d.columns = [](S q, S, S, const EffectParams<S>& p, EffectState<S>& st, S* out) noexcept {
    const S e = (q - p[0]) * (q - p[0]);
    st.x[0] = st.started ? st.x[0] + p[1] * (e - st.x[0]) : e;
    st.started = true;
    out[0] = st.x[0];
  };
  d.check = [](const EffectParams<S>& p) {
    return p[1] > S(0) && p[1] <= S(1) ? std::string() : std::string("alpha must be in (0, 1]");
  };
  d.plausible = [](const EffectParams<S>&, const S* a, const PhysicalContext&) {
    return a[0] >= S(0) ? std::string() : std::string("a must be >= 0");
  };
  d.shape = {ShapeParameter{0, ShapeScale::position, 0.1, 0.9, false}};
  return std::make_shared<const UserEffect<S>>(std::move(d));
}

// One effect under test with its worked plausibility examples.
template <class S>
struct EffectCase {
  Effect<S> e;
  std::array<double, kMaxEffectColumns> plausible{}, implausible{};
  bool has_implausible = false;
};

template <class S>
std::vector<EffectCase<S>> all_effect_cases() {
  std::vector<EffectCase<S>> out;
  for (const auto& d : kBuiltinEffects<S>) {
    EffectCase<S> c;
    c.e = make_effect<S>(d.kind, d.example_p);
    c.plausible = d.example_plausible;
    c.implausible = d.example_implausible;
    c.has_implausible = d.has_implausible;
    out.push_back(c);
  }
  // The one-sided spring with a smooth onset (w > 0), both sides: the same properties.
  for (S side : {S(-1), S(1)}) {
    EffectCase<S> c = out[static_cast<std::size_t>(EffectKind::one_sided_spring)];
    c.e = make_effect<S>(EffectKind::one_sided_spring, {S(0.4) * side, side, S(0.05)});
    out.push_back(c);
  }
  EffectCase<S> u;
  u.e = make_user_effect(user_kind<S>(), {S(0.2), S(0.3), S(0)});
  u.plausible = {0.5, 0, 0, 0};
  u.implausible = {-0.5, 0, 0, 0};
  u.has_implausible = true;
  out.push_back(u);
  return out;
}

template <class S>
VectorX<S> columns_of(const Effect<S>& e, S q, S qd, S qdd) {
  EffectState<S> st;
  S buf[kMaxEffectColumns];
  e.eval(q, qd, qdd, st, buf);
  return Eigen::Map<VectorX<S>>(buf, e.columns());
}

// The linear axis model at M = 1, Fv = 0.2, Fc = 0.5, offset = 0 (the examples' context) with
// effect e and amplitudes a.
template <class S>
VectorX<S> example_zeta(const AugmentedModel<LinearAxisModel<S>>& model, const std::array<double, kMaxEffectColumns>& a) {
  VectorX<S> z(model.num_params());
  z.head(4) << S(1), S(0.2), S(0.5), S(0);
  for (int i = 0; i < model.num_effect_columns(); ++i) z(4 + i) = S(a[std::size_t(i)]);
  return z;
}

template <class Base>
PgnnFeedforward<Base> saved_like(const AugmentedModel<Base>& model, std::uint64_t seed) {
  using S = typename Base::Scalar;
  PgnnFeedforward<Base> ff;
  ff.model = model;
  SplitMix64 r(seed);
  ff.zeta.resize(model.num_params());
  for (Index i = 0; i < ff.zeta.size(); ++i) ff.zeta(i) = S(0.1 + r.uniform()) * (i % 3 == 2 ? S(-1) : S(1)) / S(3);
  ff.sample_time = S(0.002);
  ff.method = "physical";
  return ff;
}

// Save, load (user kinds through the registry), and compare bit for bit.
template <class Base>
void check_save_load(const PgnnFeedforward<Base>& ff, const EffectRegistry<typename Base::Scalar>& reg, const std::string& tag) {
  using S = typename Base::Scalar;
  const fs::path path = tmpdir() / (tag + (is_double<S> ? "_d" : "_f") + ".json");
  save_model(ff, path.string());
  const PgnnFeedforward<Base> back = load_model<Base>(path.string(), reg);
  CHECK(json::dump(model_to_json(back)) == json::dump(model_to_json(ff)));
  REQUIRE(back.zeta.size() == ff.zeta.size());
  CHECK(std::memcmp(back.zeta.data(), ff.zeta.data(), sizeof(S) * std::size_t(ff.zeta.size())) == 0);
  REQUIRE(back.model.effects.size() == ff.model.effects.size());
  for (std::size_t j = 0; j < ff.model.effects.size(); ++j) {
    CHECK(back.model.effects[j].name() == ff.model.effects[j].name());
    CHECK(std::memcmp(back.model.effects[j].p.data(), ff.model.effects[j].p.data(), sizeof(S) * kMaxEffectParameters) == 0);
  }
  CHECK(back.model.base.constants() == ff.model.base.constants());
  fs::remove(path);
}

// The real-time evaluator, reset at each record seam, equals the batch model.
template <class Base>
void check_realtime_equals_batch(const PgnnFeedforward<Base>& ff, const Motion<typename Base::Scalar>& m) {
  using S = typename Base::Scalar;
  const VectorX<S> f = ff.model.evaluate(m, ff.zeta);
  RealtimeFeedforward<Base> rt(ff);
  double worst = 0, scale = 1;
  for (Index k = 0; k < m.size(); ++k) {
    if (k > 0 && m.starts_record(k)) rt.reset();
    const S y = rt.step(m.q(k), m.qd(k), m.qdd(k));
    REQUIRE_FALSE(rt.status().fault);
    worst = std::max(worst, std::abs(double(y - f(k))));
    scale = std::max(scale, std::abs(double(f(k))));
  }
  CHECK(worst <= (is_double<S> ? 1e-12 : 2e-5) * scale);
}

}  // namespace

TEMPLATE_TEST_CASE("Every effect kind: names, columns and the table", "[conformance][effects]", double, float) {
  using S = TestType;
  for (const auto& c : all_effect_cases<S>()) {
    const Effect<S>& e = c.e;
    INFO("effect " << e.name());
    const auto pn = e.parameter_names(), an = e.amplitude_names();
    CHECK(int(pn.size()) <= kMaxEffectParameters);
    CHECK(e.columns() >= 1);
    CHECK(e.columns() <= kMaxEffectColumns);
    REQUIRE(int(an.size()) == e.columns());
    CHECK(std::set<std::string>(pn.begin(), pn.end()).size() == pn.size());
    CHECK(std::set<std::string>(an.begin(), an.end()).size() == an.size());
    for (const auto& s : pn) CHECK_FALSE(s.empty());
    for (const auto& s : an) CHECK_FALSE(s.empty());
    for (const auto& s : e.shape_parameters()) {
      CHECK(s.index >= 0);
      CHECK(s.index < int(pn.size()));
      CHECK(s.lo < s.hi);
    }
    if (!e.is_user()) {
      const auto& d = builtin_effect<S>(e.kind);
      CHECK(effect_kind_from_name(e.name()) == e.kind);
      CHECK(d.grid != nullptr);
      CHECK(d.grid_points >= 1);
      CHECK((d.refine_index < 0 || d.refine_index < d.num_parameters));
      CHECK((d.report_mask >> d.num_parameters) == 0);
      // Contract: a stateless kind with shape parameters gives their derivatives.
      if (!d.stateful && d.num_shape > 0) CHECK(d.derivative != nullptr);
    }
    // Columns are finite over the record.
    const Motion<S> m = two_records<S>();
    AugmentedModel<LinearAxisModel<S>> model;
    model.add_effect(e);
    CHECK(model.effect_columns(m).allFinite());
  }
}

TEMPLATE_TEST_CASE("Every effect kind: shape-parameter derivatives match finite differences", "[conformance][effects]", double,
                   float) {
  using S = TestType;
  const Motion<S> m = record<S>(400, 0.3);
  int checked_kinds = 0;
  for (const auto& c : all_effect_cases<S>()) {
    const Effect<S>& e = c.e;
    for (const auto& sp : e.shape_parameters()) {
      S dbuf[kMaxEffectColumns];
      if (!e.column_derivative(m.q(0), m.qd(0), m.qdd(0), sp.index, dbuf)) continue;  // not defined (user, stateful)
      INFO("effect " << e.name() << " parameter " << e.parameter_names()[std::size_t(sp.index)]);
      const double base = std::max(0.05, std::abs(double(e.p[std::size_t(sp.index)])));
      const double h = base * (is_double<S> ? 1e-6 : 3e-3);
      const double tol = is_double<S> ? 1e-5 : 3e-2;
      auto fd = [&](Index k, double step) {
        Effect<S> a = e, b = e;
        a.p[std::size_t(sp.index)] += S(step);
        b.p[std::size_t(sp.index)] -= S(step);
        return ((columns_of(a, m.q(k), m.qd(k), m.qdd(k)) - columns_of(b, m.q(k), m.qd(k), m.qdd(k))).template cast<double>() /
                (double(a.p[std::size_t(sp.index)]) - double(b.p[std::size_t(sp.index)])))
            .eval();
      };
      int used = 0, bad = 0;
      for (Index k = 0; k < m.size(); ++k) {
        e.column_derivative(m.q(k), m.qd(k), m.qdd(k), sp.index, dbuf);
        const Eigen::VectorXd an = Eigen::Map<VectorX<S>>(dbuf, e.columns()).template cast<double>();
        const Eigen::VectorXd d1 = fd(k, h), d2 = fd(k, 2 * h);
        const double scale = 1 + an.cwiseAbs().maxCoeff();
        if ((d1 - d2).cwiseAbs().maxCoeff() > tol * scale) continue;  // a kink (spring onset, |cos| zero) lies within 2h
        ++used;
        bad += (an - d1).cwiseAbs().maxCoeff() > tol * scale;
      }
      CHECK(used >= int(0.9 * double(m.size())));
      CHECK(bad == 0);
      ++checked_kinds;
    }
  }
  CHECK(checked_kinds >= 8);  // every smooth shape parameter of the built-ins
}

TEMPLATE_TEST_CASE("Every effect kind: saved and loaded bit-identically, real time equals batch", "[conformance][effects]",
                   double, float) {
  using S = TestType;
  EffectRegistry<S> reg;
  const auto def = reg.add(*user_kind<S>());
  const Motion<S> m = two_records<S>();
  std::uint64_t seed = 1;
  for (auto c : all_effect_cases<S>()) {
    if (c.e.is_user()) c.e.user = def;  // the registered definition, as a loaded file rebinds it
    INFO("effect " << c.e.name());
    AugmentedModel<LinearAxisModel<S>> model;
    model.base.v_eps = S(0.01);
    model.add_effect(c.e);
    // A stateful companion in every model, so state handling is always exercised.
    model.add_effect(make_effect<S>(EffectKind::hysteresis, {S(0.05), S(0), S(0)}));
    const PgnnFeedforward<LinearAxisModel<S>> ff = saved_like(model, seed++);
    check_save_load(ff, reg, "effect_" + c.e.name());
    check_realtime_equals_batch(ff, m);
    // Columns of two records back to back are those of each record alone (state restarts).
    AugmentedModel<LinearAxisModel<S>> one;
    one.add_effect(c.e);
    const MatrixX<S> E = one.effect_columns(m);
    const Motion<S> a = record<S>(500, 0.0), b = record<S>(300, 1.3);
    const MatrixX<S> Ea = one.effect_columns(a), Eb = one.effect_columns(b);
    CHECK(E.topRows(500) == Ea);
    CHECK(E.bottomRows(300) == Eb);
    // The discovery candidates' columns are the model's.
    CHECK(discovery::effect_regressor(c.e, m) == E);
  }
}

TEST_CASE("one_sided_spring: the onset width w is 0 for the hinge and tends to it; a file without w loads as the hinge",
          "[conformance][effects]") {
  using S = double;
  auto col = [](S q, S w) {
    EffectState<S> st;
    S out[kMaxEffectColumns];
    make_effect<S>(EffectKind::one_sided_spring, {S(-0.5), S(-1), w}).eval(q, 0, 0, st, out);
    return out[0];
  };
  for (S q : {-1.0, -0.6, -0.51, -0.5, -0.49, 0.0, 0.8}) {
    CHECK(col(q, 0) == std::min(q + 0.5, 0.0));
    CHECK(std::abs(col(q, 1e-7) - col(q, 0)) < 1e-7);  // w -> 0: the hinge
    CHECK(col(q, 0.05) <= col(q, 0));                  // a smooth onset begins earlier, on the same side
  }
  CHECK(col(-0.5, 0.05) == Approx(-0.05 * std::log(2.0)));
  CHECK(std::abs(col(-1.0, 0.05) - col(-1.0, 0)) < 1e-3);  // and is the same spring beyond it
  CHECK_THROWS_WITH(make_effect<S>(EffectKind::one_sided_spring, {S(-0.5), S(-1), S(-0.01)}).validate("effect"),
                    Catch::Contains("onset's width"));

  // A model file written before the parameter existed has no "w": it loads as the hinge.
  AugmentedModel<LinearAxisModel<S>> model;
  model.add_effect(make_effect<S>(EffectKind::one_sided_spring, {S(-0.5), S(-1), S(0)}));
  const auto ff = saved_like(model, 3);
  const fs::path path = fs::temp_directory_path() / "pgnn_conformance_spring_without_w.json";
  save_model(ff, path.string());
  std::string text;
  {
    std::ifstream in(path);
    text.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  }
  const auto at = text.find("\"w\"");
  REQUIRE(at != std::string::npos);
  const auto end = text.find_first_of(",}", at);
  text.erase(text[end] == ',' ? at : text.rfind(',', at), text[end] == ',' ? end + 1 - at : end - text.rfind(',', at));
  REQUIRE(text.find("\"w\"") == std::string::npos);
  {
    std::ofstream out(path, std::ios::trunc);
    out << text;
  }
  const auto back = load_model<LinearAxisModel<S>>(path.string());
  REQUIRE(back.model.effects.size() == 1);
  CHECK(back.model.effects[0].p[2] == S(0));
  CHECK(back.model.effects[0].p[0] == S(-0.5));
  fs::remove(path);
}

TEMPLATE_TEST_CASE("Every effect kind: a plausible and an implausible example", "[conformance][effects][plausibility]", double,
                   float) {
  using S = TestType;
  SplitMix64 r(11);
  for (const auto& c : all_effect_cases<S>()) {
    INFO("effect " << c.e.name());
    S ok[kMaxEffectColumns], bad[kMaxEffectColumns];
    for (int i = 0; i < kMaxEffectColumns; ++i) ok[i] = S(c.plausible[std::size_t(i)]), bad[i] = S(c.implausible[std::size_t(i)]);
    CHECK(c.e.plausible(ok, example_context()).empty());
    // The same verdicts through the model: its context is the examples' one.
    AugmentedModel<LinearAxisModel<S>> model;
    model.add_effect(c.e);
    CHECK(model.implausible_effects(example_zeta(model, c.plausible), -1, 1).empty());
    if (c.has_implausible) {
      const std::string why = c.e.plausible(bad, example_context());
      CHECK_FALSE(why.empty());
      const auto v = model.implausible_effects(example_zeta(model, c.implausible), -1, 1);
      REQUIRE(v.size() == 1);
      CHECK(v[0].rfind(c.e.name() + ": ", 0) == 0);
    } else {
      // No rule on the amplitudes: any finite amplitudes are plausible.
      for (int t = 0; t < 20; ++t) {
        for (auto& x : bad) x = S(4 * r.normal());
        CHECK(c.e.plausible(bad, example_context()).empty());
      }
    }
  }
}

TEST_CASE("Plausibility rules that need the rest of the model") {
  using S = double;
  const S neg[1] = {-0.3}, pos[1] = {0.3};
  const Effect<S> stribeck = make_effect<S>(EffectKind::stribeck_friction, {0.1, 0.01, 0});
  // A negative Stribeck amplitude is a sign-smoothing correction, not stiction.
  CHECK_THAT(stribeck.plausible(neg), Catch::Contains("not stiction"));
  CHECK(stribeck.plausible(pos).empty());
  // A Coulomb term may lower the base's Coulomb level, not below zero.
  const Effect<S> coulomb = make_effect<S>(EffectKind::coulomb_friction, {0.01, 0, 0});
  CHECK(coulomb.plausible(neg, example_context()).empty());  // 0.5 - 0.3 >= 0
  PhysicalContext none;
  none.coulomb = 0;
  CHECK_FALSE(coulomb.plausible(neg, none).empty());
  // A time shift: tau = M_tau / M beyond 20 samples is not a logging shift.
  const Effect<S> shift = make_effect<S>(EffectKind::time_shift, {0.002, 0, 0});
  const S small[1] = {0.004}, big[1] = {0.05};
  CHECK(shift.plausible(small, example_context()).empty());
  CHECK_THAT(shift.plausible(big, example_context()), Catch::Contains("samples"));
  CHECK(shift.plausible(big).empty());  // M unknown: no verdict
  // A softening cubic spring is plausible while its stiffness stays >= 0 over the range.
  const Effect<S> cubic = make_effect<S>(EffectKind::cubic_stiffness, {0.0, 0, 0});
  const S soft[2] = {3.0, -0.9}, unstable[2] = {3.0, -1.2};
  PhysicalContext range;
  range.q_lo = -1;
  range.q_hi = 1;
  CHECK(cubic.plausible(soft, range).empty());            // 3 - 2.7 >= 0
  CHECK_FALSE(cubic.plausible(unstable, range).empty());  // 3 - 3.6 < 0
  // A hardening spring may have a slightly negative k1: it pushes away only within
  // sqrt(-k1 / k3) of q0, which is k1 = 0 within a tenth of the range; a snap-through spring is not.
  const S near_pure[2] = {-0.03, 1.0}, snap_through[2] = {-0.3, 1.0}, negative_soft[2] = {-0.03, -1.0};
  CHECK(cubic.plausible(near_pure, range).empty());                                // sqrt(0.03) = 0.17 <= 0.2
  CHECK_THAT(cubic.plausible(snap_through, range), Catch::Contains("k1 = -0.3"));  // 0.55 > 0.2
  CHECK_FALSE(cubic.plausible(negative_soft, range).empty());
  CHECK_FALSE(cubic.plausible(near_pure).empty());  // range unknown: no allowance
  // The linear axis model's context: M, Fc and Fv from its parameters, Coulomb terms added.
  AugmentedModel<LinearAxisModeld> model;
  model.add_effect(coulomb);
  model.add_effect(make_effect<S>(EffectKind::asymmetric_friction, {0.01, 0, 0}));
  VectorX<S> z(7);
  z << 2.0, 0.4, 0.5, 0.1, -0.2, 0.1, 0.35;  // [M, Fv, Fc, offset, coulomb.a, dFv, dFc]
  const PhysicalContext c = model.context(z, 2);
  CHECK(c.inertia == 2.0);
  CHECK(c.viscous == 0.4);
  CHECK(c.coulomb == Approx(0.3));
  CHECK(model.implausible_effects(z).size() == 1);  // |dFc| = 0.35 > 0.5 - 0.2
  CHECK_THAT(model.implausible_effects(z)[0], Catch::StartsWith("asymmetric_friction: "));
}

TEMPLATE_TEST_CASE("time_shift: a known shift between input and motion is recovered as M_tau / M", "[conformance][effects]",
                   double, float) {
  using S = TestType;
  // u(t) = f(t + tau) for a linear axis (M = 2, Fv = 0.5, Fc = 0.1 smoothed, offset 0.05), tau =
  // 3 samples; least squares on [qdd, qd, sgn, 1, jerk column].
  const double Ts = 0.002, tau = 3 * Ts, pi = 3.14159265358979323846, w1 = 2 * pi * 0.9, w2 = 2 * pi * 3.1;
  const Index n = 2000;
  auto motion = [&](double shift) {
    Motion<S> m{VectorX<S>(n), VectorX<S>(n), VectorX<S>(n)};
    for (Index k = 0; k < n; ++k) {
      const double t = Ts * double(k) + shift;
      m.q(k) = S(0.8 * std::sin(w1 * t) + 0.15 * std::sin(w2 * t + 0.4));
      m.qd(k) = S(0.8 * w1 * std::cos(w1 * t) + 0.15 * w2 * std::cos(w2 * t + 0.4));
      m.qdd(k) = S(-0.8 * w1 * w1 * std::sin(w1 * t) - 0.15 * w2 * w2 * std::sin(w2 * t + 0.4));
    }
    return m;
  };
  AugmentedModel<LinearAxisModel<S>> plain;
  plain.base.v_eps = S(0.3);
  VectorX<S> z(4);
  z << S(2), S(0.5), S(0.1), S(0.05);
  const VectorX<S> u = plain.evaluate(motion(tau), z);
  AugmentedModel<LinearAxisModel<S>> model = plain;
  model.add_effect(make_effect<S>(EffectKind::time_shift, {S(Ts), S(0), S(0)}));
  const Motion<S> m = motion(0);
  const Eigen::MatrixXd X =
      model.regressor(m, VectorX<S>()).template cast<double>().bottomRows(n - 1);  // jerk defined from k = 1
  const Eigen::VectorXd zf = X.colPivHouseholderQr().solve(u.template cast<double>().tail(n - 1));
  CHECK(zf(4) / zf(0) == Approx(tau).epsilon(0.05));
  CHECK(zf(0) == Approx(2.0).epsilon(0.02));
  const S a[1] = {S(zf(4))};
  PhysicalContext c;
  c.inertia = zf(0);
  CHECK(model.effects[0].plausible(a, c).empty());
  // The record's sample time, estimated when not given, is the one the column needs.
  CHECK(double(discovery::detail::estimate_sample_time(m)) == Approx(Ts).epsilon(0.01));
}

// ------------------------------------------------------------------------------------------------
// Base models

namespace {
template <class Base>
void set_test_constants(Base& b) {
  int i = 0;
  for (const auto& name : Base::constant_names()) b.set_constant(name, 0.01 + 0.3 * i++);
}
template <class Base>
typename Base::NonlinearVec test_zn() {
  typename Base::NonlinearVec zn;
  for (int i = 0; i < Base::kNonlinear; ++i) zn(i) = typename Base::Scalar(0.07 - 0.05 * i);
  return zn;
}
}  // namespace

TEMPLATE_TEST_CASE("Every base model: names, constants, row_jacobian, save/load and real time", "[conformance][base]",
                   LinearAxisModeld, LinearAxisModelf, RollAxisModeld, RollAxisModelf, belt::BeltDriveModel<double>,
                   belt::BeltDriveModel<float>) {
  using Base = TestType;
  using S = typename Base::Scalar;
  STATIC_REQUIRE(BaseModelChecks<Base>::value);

  // A name for every parameter, distinct.
  std::set<std::string> names;
  for (int i = 0; i < Base::kLinear + Base::kNonlinear; ++i) {
    const std::string n = Base::parameter_name(i);
    CHECK_FALSE(n.empty());
    names.insert(n);
  }
  CHECK(int(names.size()) == Base::kLinear + Base::kNonlinear);

  // Constants round trip through their names.
  Base b;
  set_test_constants(b);
  const auto cs = b.constants();
  const auto cn = Base::constant_names();
  REQUIRE(cs.size() == cn.size());
  Base b2;
  for (std::size_t i = 0; i < cs.size(); ++i) {
    CHECK(cs[i].first == cn[i]);
    CHECK(cs[i].second == double(S(0.01 + 0.3 * double(i))));
    b2.set_constant(cs[i].first, cs[i].second);
  }
  CHECK(b2.constants() == cs);

  // row_jacobian = d row / d zn, by central differences.
  const Motion<S> m = two_records<S>();
  const auto zn = test_zn<Base>();
  const double h = is_double<S> ? 1e-6 : 1e-2, tol = is_double<S> ? 1e-6 : 2e-2;
  if constexpr (Base::kNonlinear > 0) {
    for (Index k = 0; k < m.size(); k += 7) {
      const auto J = b.row_jacobian(m.q(k), m.qd(k), m.qdd(k), zn);
      for (int j = 0; j < Base::kNonlinear; ++j) {
        auto zp = zn, zm = zn;
        zp(j) += S(h);
        zm(j) -= S(h);
        const Eigen::RowVectorXd d =
            (b.row(m.q(k), m.qd(k), m.qdd(k), zp) - b.row(m.q(k), m.qd(k), m.qdd(k), zm)).template cast<double>() /
            (double(zp(j)) - double(zm(j)));
        const Eigen::RowVectorXd an = J.col(j).transpose().template cast<double>();
        CHECK((d - an).cwiseAbs().maxCoeff() <= tol * (1 + an.cwiseAbs().maxCoeff()));
      }
    }
  }

  // The augmented model's Jacobian against finite differences of evaluate().
  AugmentedModel<Base> model(b);
  model.add_effect(make_effect<S>(EffectKind::hysteresis, {S(0.05), S(0), S(0)}));
  model.add_effect(make_effect<S>(EffectKind::time_shift, {S(0.002), S(0), S(0)}));
  PgnnFeedforward<Base> ff = saved_like(model, 5);
  for (int i = 0; i < Base::kNonlinear; ++i) ff.zeta(model.num_linear() + i) = zn(i);
  const MatrixX<S> Jz = model.jacobian(m, ff.zeta);
  for (int i = 0; i < model.num_params(); ++i) {
    VectorX<S> zp = ff.zeta, zm = ff.zeta;
    zp(i) += S(h);
    zm(i) -= S(h);
    const Eigen::VectorXd d =
        (model.evaluate(m, zp) - model.evaluate(m, zm)).template cast<double>() / (double(zp(i)) - double(zm(i)));
    const Eigen::VectorXd an = Jz.col(i).template cast<double>();
    INFO("parameter " << model.parameter_name(i));
    CHECK((d - an).cwiseAbs().maxCoeff() <= tol * (1 + an.cwiseAbs().maxCoeff()));
  }

  check_save_load(ff, EffectRegistry<S>{}, std::string("base_") + Base::kKind);
  check_realtime_equals_batch(ff, m);
}
