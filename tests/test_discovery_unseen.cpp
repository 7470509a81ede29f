// Discovery on logs unlike the ones its rules were first tuned on: statistical identifiability,
// shape refinement before adding, physical plausibility, parsimony and "not in the library".
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <string>

#include <pgnn/discovery/discovery.hpp>
#include <pgnn/pgnn.hpp>
#include <pgnn/preprocess/cutoff_search.hpp>
#include <pgnn/preprocess/record.hpp>

using namespace pgnn;
using namespace pgnn::discovery;

namespace {

using Rep = DiscoveryReport<LinearAxisModeld>;

Rep run(const SyntheticRecord& rec, DiscoveryOptions<double> opt = {}) {
  return discover(AugmentedModel<LinearAxisModeld>(), VectorX<double>::Zero(4), rec.m, rec.u, interleaved_split(rec.m.size()),
                  opt);
}

std::string names(const Rep& rep) {
  std::string s;
  for (const auto& e : rep.effects) s += e.name + " ";
  for (const auto& e : rep.rejected) s += "[rejected " + e.name + ": " + e.rejected_because + "] ";
  for (const auto& r : rep.refinements)
    s += "[refined " + r.parameter + " " + std::to_string(r.before) + " -> " + std::to_string(r.after) +
         (r.accepted ? "" : " not kept") + "] ";
  if (rep.gap.found) s += "[" + rep.gap.message() + "] ";
  return s + "(stop: " + rep.stop + ")";
}

// The named effects' names, sorted.
std::vector<std::string> sorted_effects(const Rep& rep) {
  std::vector<std::string> got;
  for (const auto& e : rep.effects) got.push_back(e.name);
  std::sort(got.begin(), got.end());
  return got;
}

HiddenEffect scaled(EffectKind k, std::array<double, 3> p, std::vector<double> shape, double rms, const SyntheticOptions& so) {
  Effect<double> e;
  e.kind = k;
  e.p = p;
  return scaled_effect(e, shape, rms, multisine_motion(so));
}

// Discovery with 99 bootstrap replicates names exactly `expected` (sorted) and leaves about the
// noise on the held-out rows.
void check_named_exactly(const SyntheticRecord& rec, const SyntheticOptions& so, const std::vector<std::string>& expected) {
  DiscoveryOptions<double> opt;
  opt.naming.replicates = 99;
  const Rep rep = run(rec, opt);
  INFO("seed " << so.seed << ": " << names(rep));
  CHECK(sorted_effects(rep) == expected);
  CHECK(rep.heldout_rms_after < 1.15 * so.noise_std);
}

// The evaluation's "hardening spring" family: a pure cubic (q / q0)^3 at RMS 0.15, q0 drawn from
// the seed as discovery_eval does.
SyntheticOptions hardening_options(std::uint64_t seed) {
  SyntheticOptions so;
  so.seed = seed;
  return so;
}
// Adds the hardening term (q / q0)^3, its mean taken out, at RMS 0.15 to the record's input.
void add_hardening(SyntheticRecord& rec, double q0) {
  VectorX<double> x = (rec.m.q.array() / q0).cube().matrix();
  x.array() -= x.mean();
  rec.u += x * (0.15 / std::sqrt(x.squaredNorm() / double(x.size())));
}
SyntheticRecord hardening_record(const SyntheticOptions& so) {
  SplitMix64 rng(so.seed * 7919 + 3);
  const double q0 = 0.6 + 0.3 * rng.uniform();
  SyntheticRecord rec = make_synthetic(so, {});
  add_hardening(rec, q0);
  return rec;
}
DiscoveryOptions<double> hardening_discovery() {
  DiscoveryOptions<double> opt;
  opt.naming.replicates = 99;
  return opt;
}
// `name` was named and then dropped because `by` made it redundant.
bool dropped_as_redundant(const Rep& rep, const std::string& name, const std::string& by) {
  for (const auto& e : rep.rejected)
    if (e.name == name && e.rejected_because.find("made redundant by " + by) != std::string::npos) return true;
  return false;
}

// `name` was named and then replaced, with another spring, by one cubic stiffness.
bool replaced_by_cubic(const Rep& rep, const std::string& name) {
  for (const auto& e : rep.rejected)
    if (e.name == name && e.rejected_because.rfind("replaced with the other spring by one cubic_stiffness", 0) == 0) return true;
  return false;
}

// A closed-loop log of the linear axis with `hidden` in the plant (simulate_pid_loop: a PID
// position loop with the nominal feedforward, an AR(1) force disturbance, a 20-bit encoder),
// differentiated by the library's preprocessing with the cut-off the physical model chooses;
// `reference` is the reference's motion prepared the same way, as pgnn discover prepares a logged
// reference column.
struct ClosedLoopLog {
  Motion<double> m, reference;
  VectorX<double> u;
};
ClosedLoopLog closed_loop_log(const SyntheticOptions& so, const std::vector<HiddenEffect>& hidden) {
  const PidLoopSetup setup = pid_loop_setup(so);
  const PidLoopLog log = simulate_pid_loop(setup, so, hidden, 6.283185307179586 / 1048576);
  const Motion<double>& ref = setup.reference;
  preprocess::RawRecord raw;
  raw.source = "closed loop";
  raw.position = log.position;
  raw.input.assign(log.input.data(), log.input.data() + log.input.size());
  preprocess::RecordOptions o;
  o.dt = so.Ts;
  o.cutoff_hz = preprocess::choose_cutoff_by_model(
                    raw, o, preprocess::physical_validation_score(AugmentedModel<LinearAxisModeld>(), VectorX<double>::Zero(4)))
                    .cutoff_hz;
  const auto pr = preprocess::prepare_record(raw, o);
  preprocess::RawRecord rr;
  rr.source = "reference";
  rr.position.assign(ref.q.data(), ref.q.data() + ref.size());
  return {pr.motion, preprocess::prepare_record(rr, pr.resolved_options()).motion, pr.input};
}

}  // namespace

TEMPLATE_TEST_CASE("identifiability: a column mostly in the span is testable when the data can estimate its outside part",
                   "[discovery]", float, double) {
  using S = TestType;
  // Model tangent: cos q (a gravity-like term) over +-0.8 rad, where a constant offset keeps only a
  // few per cent of its norm outside the span; the data: a 0.2 offset, the model fitted, white noise.
  SyntheticOptions so;
  so.range = 0.8;
  for (Index N : {Index(20000), Index(300)}) {
    so.samples = N;
    const Motion<double> md = multisine_motion(so);
    const Motion<S> m{md.q.cast<S>(), md.qd.cast<S>(), md.qdd.cast<S>()};
    MatrixX<S> T(N, 1);
    VectorX<S> r(N);
    SplitMix64 rng(7);
    for (Index k = 0; k < N; ++k) {
      T(k, 0) = std::cos(m.q(k));
      r(k) = S(0.2 + 0.02 * rng.normal());
    }
    r -= T.col(0) * (T.col(0).dot(r) / T.col(0).squaredNorm());  // the model's fit absorbs what it can
    std::vector<Index> rows(static_cast<std::size_t>(N));
    for (Index k = 0; k < N; ++k) rows[std::size_t(k)] = k;
    CandidateOptions co;
    co.kinds = {EffectKind::offset};
    const auto res = name_missing_effect<S>(T, {"m"}, r, default_candidates(m, co), m, rows);
    const auto& sc = res.scores.at(0);
    INFO("N = " << N << ", outside fraction " << sc.outside_fraction << ", tolerance " << res.span_tolerance);
    if (N == 20000) {
      CHECK(sc.outside_fraction < 0.1);  // the old fixed rule (10 % of the norm) called it absorbed at every N
      CHECK(sc.identifiable);
      CHECK(sc.weak);
      CHECK(res.winner == 0);
      CHECK(res.excess() > 0);
    } else {
      // 300 samples: an offset as large as the noise would leave an outside part below the noise.
      CHECK_FALSE(sc.identifiable);
      CHECK(sc.absorbed_by == "m");
    }
  }
}

TEST_CASE("refine before adding: smooth Coulomb friction is Coulomb with its smoothing, not Coulomb plus Stribeck") {
  SyntheticOptions so;
  so.samples = 10000;
  so.Fc = 0;
  const double v = 0.05;
  const SyntheticRecord rec = make_synthetic(so, {scaled(EffectKind::coulomb_friction, {v, 0, 0}, {1.0}, 0.25, so)});
  DiscoveryOptions<double> opt;
  opt.fit.fixed = {2};
  const Rep rep = run(rec, opt);
  INFO(names(rep));
  REQUIRE(rep.effects.size() == 1);
  CHECK(rep.effects[0].name == "coulomb_friction");
  bool refined = false;
  for (const auto& r : rep.refinements)
    if (r.parameter == "coulomb_friction.v_eps" && r.accepted) refined = std::abs(r.after - v) < 0.15 * v;
  CHECK(refined);
  CHECK(rep.heldout_rms_after < 1.1 * so.noise_std);
  // Without the refinement the fixed smoothing is patched by a second effect.
  opt.refine_shapes = false;
  const Rep fixed_shape = run(rec, opt);
  INFO("without refinement: " << names(fixed_shape));
  CHECK(fixed_shape.effects.size() >= 2);
}

TEST_CASE("refine before adding: the base's exact sign is smoothed when the log's friction is smooth, no Stribeck is named") {
  SyntheticOptions so;
  so.samples = 10000;
  so.v_eps = 0.05;  // the log's friction: Fc tanh(qd / 0.05); the model's default is the exact sign
  for (std::uint64_t seed : {1u, 2u}) {
    so.seed = seed;
    const Rep rep = run(make_synthetic(so, {}));
    INFO("seed " << seed << ": " << names(rep));
    CHECK(rep.effects.empty());
    CHECK(rep.model.base.v_eps == Approx(so.v_eps).epsilon(0.2));
    DiscoveryOptions<double> off;
    off.refine_shapes = false;
    const Rep exact = run(make_synthetic(so, {}), off);
    INFO("without refinement: " << names(exact));
    CHECK(!exact.effects.empty());  // the exact sign's residual is explained by something else
  }
}

TEST_CASE("plausibility: one rule per kind, violations count beyond the tolerance") {
  PlausibilityInput in;
  in.q_lo = -1;
  in.q_hi = 1;
  in.model = {{"M", 2, 0.01}, {"Fv", 1, 0.01}, {"Fc", 0.3, 0.01}, {"offset", 0, 0.01}};
  auto check = [&](EffectKind k, std::vector<NamedValue> a, std::array<double, 3> p = {}) {
    in.kind = k;
    in.amplitudes = std::move(a);
    in.p = p;
    return implausible(in);
  };
  CHECK(check(EffectKind::stribeck_friction, {{"a", -0.1, 0.01}}).find("static friction below Coulomb") != std::string::npos);
  CHECK(check(EffectKind::stribeck_friction, {{"a", -0.01, 0.01}}).empty());  // within 3 standard errors
  CHECK(check(EffectKind::stribeck_friction, {{"a", 0.2, 0.01}}).empty());
  CHECK(!check(EffectKind::one_sided_spring, {{"k", -2, 0.1}}, {0.5, 1, 0}).empty());
  CHECK(check(EffectKind::one_sided_spring, {{"k", 2, 0.1}}, {0.5, 1, 0}).empty());
  CHECK(!check(EffectKind::asymmetric_friction, {{"dFv", 0.1, 0.01}, {"dFc", 0.5, 0.01}}).empty());  // 0.3 - 0.5 < 0 on one side
  CHECK(check(EffectKind::asymmetric_friction, {{"dFv", 0.1, 0.01}, {"dFc", 0.1, 0.01}}).empty());
  CHECK(!check(EffectKind::configuration_dependent_friction, {{"a", -0.6, 0.01}}, {0, 0, 0}).empty());  // 0.3 - 0.6 |cos 0| < 0
  CHECK(check(EffectKind::configuration_dependent_friction, {{"a", 0.6, 0.01}}, {0, 0, 0}).empty());
  CHECK(!check(EffectKind::hysteresis, {{"a", -1, 0.1}}, {0.05, 0, 0}).empty());
  CHECK(!check(EffectKind::configuration_dependent_inertia, {{"J_cos", 3, 0.1}, {"J_sin", 0, 0.1}}).empty());
  CHECK(check(EffectKind::position_ripple, {{"a_sin", -3, 0.1}, {"a_cos", 3, 0.1}}, {0.3, 0, 0}).empty());
  in.model = {{"M", 2, 0.01}, {"Fv", 1, 0.01}, {"Fc", 0.3, 0.01}};
  CHECK(!check(EffectKind::coulomb_friction, {{"a", -0.5, 0.01}}).empty());  // total level 0.3 - 0.5 < 0
  CHECK(check(EffectKind::coulomb_friction, {{"a", -0.2, 0.01}}).empty());
}

TEST_CASE("plausibility: static friction below Coulomb is not named Stribeck") {
  SyntheticOptions so;
  so.samples = 6000;
  const SyntheticRecord rec = make_synthetic(so, {scaled(EffectKind::stribeck_friction, {0.3, 0, 0}, {-1.0}, 0.15, so)});
  const Rep rep = run(rec);
  INFO(names(rep));
  for (const auto& e : rep.effects) CHECK(e.name != "stribeck_friction");
  bool said = false;
  for (const auto& e : rep.rejected)
    said |= e.name == "stribeck_friction" && e.rejected_because.find("static friction below Coulomb") != std::string::npos;
  CHECK(said);
  // Without the rules an implausible pick is named (a negative, i.e. energy-producing, hysteresis).
  DiscoveryOptions<double> lax;
  lax.plausibility_se = 1e9;
  const Rep named = run(rec, lax);
  INFO("without plausibility: " << names(named));
  CHECK(named.effects.size() > rep.effects.size());
}

TEST_CASE("not in the library: a kind left out of the candidates is reported with its variable, not as partial matches") {
  SyntheticOptions so;
  so.samples = 6000;
  const SyntheticRecord rec = make_synthetic(so, {scaled(EffectKind::one_sided_spring, {-0.5, -1, 0}, {1.0}, 0.15, so)});
  DiscoveryOptions<double> opt;
  opt.candidates.kinds.erase(std::find(opt.candidates.kinds.begin(), opt.candidates.kinds.end(), EffectKind::one_sided_spring));
  const Rep rep = run(rec, opt);
  INFO(names(rep));
  CHECK(rep.effects.size() <= 2);
  REQUIRE(rep.gap.found);
  CHECK(rep.gap.variable == "q");
  CHECK(rep.gap.closest.size() == 3);
  // The shape shows the spring: the lowest-q knot's value is well below zero, the middle ones are not.
  REQUIRE(rep.gap.bins.size() == 17);  // 16 bins, 17 knots
  CHECK(rep.gap.bins.front().mean < -3 * rep.gap.bins.front().half_width);
  CHECK(std::abs(rep.gap.bins[8].mean) < 3 * rep.gap.bins[8].half_width + 0.02);
  CHECK(library_gap_csv(rep.gap).find("q,mean,lower,upper") == 0);
}

// White-ish residual of std 0.05 plus a term, over a multi-sine motion (the library-gap analysis
// alone, without the loop).
VectorX<double> gap_residual(const VectorX<double>& term, std::uint64_t seed) {
  SplitMix64 rng(seed);
  VectorX<double> r = term;
  for (Index k = 0; k < r.size(); ++k) r(k) += 0.05 * rng.normal();
  return r;
}

TEST_CASE("not in the library: an inertia that changes with position is a shape of q times qdd") {
  SyntheticOptions so;
  so.samples = 6000;
  const Motion<double> m = multisine_motion(so);
  // J(q) qdd with J(q) = 0.4 (1 + cos 2q): binned against q alone or qdd alone it is a blur of the
  // two; as h(q) qdd the bins estimate J itself.
  const auto J = [](double q) { return 0.4 * (1 + std::cos(2 * q)); };
  VectorX<double> term(m.size());
  for (Index k = 0; k < m.size(); ++k) term(k) = J(m.q(k)) * m.qdd(k);
  const LibraryGap g = library_gap(gap_residual(term, 7), m);
  INFO(g.message());
  REQUIRE(g.found);
  CHECK(g.variable == "q");
  CHECK(g.factor == "qdd");
  REQUIRE(g.bins.size() == 17);
  int inside = 0;
  for (const auto& b : g.bins) inside += std::abs(b.mean - J(b.centre)) < b.half_width + 0.1 * 0.8;
  CHECK(inside >= 14);  // the bins are J(q) at their centres (0.8: J's range), not a mean residual
  CHECK(g.message().find("times qdd") != std::string::npos);
  // A spring, a function of q alone, stays a shape of q.
  VectorX<double> spring(m.size());
  for (Index k = 0; k < m.size(); ++k) spring(k) = 0.15 * std::sin(3 * m.q(k));
  const LibraryGap gs = library_gap(gap_residual(spring, 8), m);
  INFO(gs.message());
  REQUIRE(gs.found);
  CHECK(gs.variable == "q");
  CHECK(gs.factor.empty());
}

TEMPLATE_TEST_CASE("not in the library: a spring at the end of the travel, partly absorbed by the mass, is a shape of q",
                   "[discovery]", float, double) {
  // k max(0, q0 - q) acts only where the motion turns, where qdd is largest: the base model's fit
  // moves part of it into M qdd, and binned against q alone the rest is a staircase over one or two
  // bins. h(q) qdd then explained more (the residual was reported as an inertia, 1 of 20 seeds
  // right). The shapes are fitted jointly with the model's tangent space, piecewise linear, on knots
  // that may be equally spaced over the range.
  int right = 0;
  for (std::uint64_t seed = 1; seed <= 10; ++seed) {
    SyntheticOptions so;
    so.samples = 6000;
    so.seed = seed;
    const Motion<double> m = multisine_motion(so);
    const Index n = m.size();
    MatrixX<double> T(n, 4);  // the linear axis's tangent: M, Fv, Fc, offset
    VectorX<double> term(n);
    for (Index k = 0; k < n; ++k) {
      T.row(k) << m.qdd(k), m.qd(k), m.qd(k) > 0 ? 1.0 : -1.0, 1.0;
      term(k) = std::max(0.0, -0.8 - m.q(k));
    }
    term *= 0.15 / std::sqrt(term.squaredNorm() / double(n));
    const VectorX<double> r0 = gap_residual(term, seed + 100);
    const VectorX<double> r = r0 - T * T.colPivHouseholderQr().solve(r0);  // the base model's residual
    Motion<TestType> mt;
    mt.q = m.q.cast<TestType>(), mt.qd = m.qd.cast<TestType>(), mt.qdd = m.qdd.cast<TestType>();
    const LibraryGap g = library_gap<TestType>(r.cast<TestType>(), mt, T.cast<TestType>());
    INFO("seed " << seed << ": " << g.message() << " share " << g.share);
    CHECK(g.found);
    CHECK(g.share > 0.6);
    right += g.variable == "q" && g.factor.empty();
  }
  CHECK(right >= 8);
}

TEST_CASE("not in the library: a friction step is a shape of sign(qd), shown against qd") {
  // Scored against qd's 16 bins it is larger than against sign(qd)'s two; the form is chosen by the
  // energy it explains (less Akaike's penalty), and the two bins are the two signs.
  SyntheticOptions so;
  so.samples = 6000;
  const Motion<double> m = multisine_motion(so);
  const LibraryGap gf = library_gap(gap_residual(0.15 * m.qd.unaryExpr([](double v) { return v > 0 ? 1.0 : -1.0; }), 10), m);
  INFO(gf.message());
  REQUIRE(gf.found);
  CHECK(gf.variable == "sign_qd");
  CHECK(gf.factor.empty());
  CHECK(gf.bins.size() == 16);
}

TEST_CASE("not in the library: a significant but small leftover is not a missing kind") {
  SyntheticOptions so;
  so.samples = 20000;
  const Motion<double> m = multisine_motion(so);
  VectorX<double> shape(m.size());
  for (Index k = 0; k < m.size(); ++k) shape(k) = std::sin(3 * m.q(k));
  shape /= std::sqrt(shape.squaredNorm() / double(shape.size()));
  // RMS 0.3 noise std: over 20 000 samples clearly significant, but it explains about 8 % of the
  // residual, below the 20 % an added effect must explain too.
  const LibraryGap small = library_gap(gap_residual(0.015 * shape, 9), m);
  INFO(small.message() << " z " << small.z << " share " << small.share);
  CHECK(small.z > small.z_critical);
  CHECK(small.share < 0.2);
  CHECK(!small.found);
  const LibraryGap large = library_gap(gap_residual(0.15 * shape, 9), m);
  INFO(large.message());
  CHECK(large.found);
  CHECK(large.share > 0.5);
}

TEST_CASE("redundancy: a hardening spring is one cubic stiffness, not a linear spring and a cubic") {
  // A pure cubic (q / q0)^3 (the evaluation's "hardening spring" family, seed 1001 of its tuning
  // range): the one-column linear spring scores higher per amplitude, but the cubic, which
  // contains it, removes far more than container_share of what it leaves, so the cubic is named
  // at once. With that rule off the linear spring is named first, and the cubic named after it
  // makes it redundant: it is dropped. Either way one cubic stiffness is named.
  const SyntheticOptions so = hardening_options(1001);
  for (const double container_share : {0.2, 2.0}) {
    DiscoveryOptions<double> opt = hardening_discovery();
    opt.naming.container_share = container_share;
    const Rep rep = run(hardening_record(so), opt);
    INFO("container_share " << container_share << ": " << names(rep));
    REQUIRE(rep.effects.size() == 1);
    CHECK(rep.effects[0].name == "cubic_stiffness");
    CHECK(dropped_as_redundant(rep, "linear_spring", "cubic_stiffness") == (container_share > 1));
    CHECK(rep.heldout_rms_after < 1.1 * so.noise_std);
  }
}

TEST_CASE("redundancy: a hardening spring is one cubic stiffness, not a one-sided spring and a cubic") {
  // The same family, seed 1000: a one-sided spring stands in for the hardening first, and a
  // linear spring next to it. Both are forms of one physical term (effect_same_term): the cubic
  // named after them on the model without them takes their place.
  const SyntheticOptions so = hardening_options(1000);
  const Rep rep = run(hardening_record(so), hardening_discovery());
  INFO(names(rep));
  REQUIRE(rep.effects.size() == 1);
  CHECK(rep.effects[0].name == "cubic_stiffness");
  CHECK((dropped_as_redundant(rep, "one_sided_spring", "cubic_stiffness") || replaced_by_cubic(rep, "one_sided_spring")));
  CHECK(effect_same_term(EffectKind::one_sided_spring, EffectKind::cubic_stiffness));
  CHECK_FALSE(effect_same_term(EffectKind::offset, EffectKind::asymmetric_friction));
  CHECK(rep.heldout_rms_after < 1.1 * so.noise_std);
}

TEST_CASE("combinations: a one-sided spring standing in for part of a cubic is dropped when the cubic is named") {
  // Stribeck friction, asymmetric friction and a cubic stiffness of similar size (seeds 4 and 10):
  // a one-sided spring picks up the cubic's stiff end before the cubic is named; both are forms of
  // the one spring term, and the model keeps the cubic alone.
  for (std::uint64_t seed : {4u, 10u}) {
    SyntheticOptions so;
    so.seed = seed;
    const double vmax = multisine_motion(so).qd.cwiseAbs().maxCoeff();
    const SyntheticRecord rec = make_synthetic(so, {scaled(EffectKind::asymmetric_friction, {0, 0, 0}, {0.5, 0.2}, 0.15, so),
                                                    scaled(EffectKind::stribeck_friction, {0.05 * vmax, 0, 0}, {1.0}, 0.15, so),
                                                    scaled(EffectKind::cubic_stiffness, {-0.1, 0, 0}, {0.5, 1.0}, 0.15, so)});
    check_named_exactly(rec, so, {"asymmetric_friction", "cubic_stiffness", "stribeck_friction"});
  }
}

TEST_CASE("combinations: a linear and a one-sided spring named for one cubic stiffness are replaced by the cubic") {
  // A cubic stiffness and Stribeck friction of similar size (the evaluation's "two effects, shape
  // variants", tuning seed 1035). The loop names a linear spring, then Stribeck, then a one-sided
  // spring for the cubic's stiff end; the cubic named after them does not pass on its own. The two
  // springs are one physical term, and the cubic, named afresh on the model without them, does as
  // well on the held-out rows: it takes their place.
  SyntheticOptions so;
  so.seed = 1035;
  const SyntheticRecord rec = make_synthetic(so, {scaled(EffectKind::cubic_stiffness, {-0.033945, 0, 0}, {0.5, 1.0}, 0.15, so),
                                                  scaled(EffectKind::stribeck_friction, {0.074656, 0, 0}, {1.0}, 0.15, so)});
  DiscoveryOptions<double> opt;
  opt.naming.replicates = 99;
  const Rep rep = run(rec, opt);
  INFO(names(rep));
  CHECK(sorted_effects(rep) == std::vector<std::string>{"cubic_stiffness", "stribeck_friction"});
  CHECK(replaced_by_cubic(rep, "linear_spring"));
  CHECK(replaced_by_cubic(rep, "one_sided_spring"));
  CHECK(rep.heldout_rms_after < 1.1 * so.noise_std);
}

TEST_CASE("combinations: a pick the held-out rows do not confirm while another effect is missing is tried again") {
  // Configuration-dependent friction and a hardening spring (q / q0)^3 of similar size (the
  // evaluation's "two effects, shape variants", tuning seed 1039). The friction is picked first; with
  // the spring unmodelled, the held-out rows do not confirm it. The cubic is named next, and the
  // friction, tried again on the model that has it, is confirmed.
  SyntheticOptions so;
  so.seed = 1039;
  SyntheticRecord rec =
      make_synthetic(so, {scaled(EffectKind::configuration_dependent_friction, {0, 0, -0.40825513898489219}, {1.0}, 0.15, so)});
  add_hardening(rec, 0.68618447431664098);  // the seed's q0 (drawn after the family's picks)
  DiscoveryOptions<double> opt;
  opt.naming.replicates = 99;
  const Rep rep = run(rec, opt);
  INFO(names(rep));
  CHECK(sorted_effects(rep) == std::vector<std::string>{"configuration_dependent_friction", "cubic_stiffness"});
  bool unconfirmed_first = false;
  for (const auto& e : rep.rejected)
    unconfirmed_first |= e.name == "configuration_dependent_friction" && e.rejected_because == "not confirmed on held-out data";
  CHECK(unconfirmed_first);
  CHECK(rep.heldout_rms_after < 1.1 * so.noise_std);
}

TEST_CASE("combinations: an effect named as a stand-in while others were missing is dropped once they are named") {
  // A smooth Coulomb friction (the model's Fc fixed at 0) and a cubic stiffness (the evaluation's
  // "two effects, shape variants", tuning seed 1008, on the motion of seed 1007). Configuration-
  // dependent friction is named for parts of both beside them; once the two are in, nothing
  // significant is left without it. (On seed 1008's motion, where it was first seen, the friction's
  // refined psi now lets it stand in for the Coulomb friction alone, and the exchange check swaps them.)
  SyntheticOptions so;
  so.seed = 1007;
  so.Fc = 0;
  const SyntheticRecord rec =
      make_synthetic(so, {scaled(EffectKind::coulomb_friction, {0.03777450224881735, 0, 0}, {1.0}, 0.15, so),
                          scaled(EffectKind::cubic_stiffness, {0.14324364483342195, 0, 0}, {0.5, 1.0}, 0.15, so)});
  DiscoveryOptions<double> opt;
  opt.naming.replicates = 99;
  opt.fit.fixed = {2};
  const Rep rep = run(rec, opt);
  INFO(names(rep));
  CHECK(sorted_effects(rep) == std::vector<std::string>{"coulomb_friction", "cubic_stiffness"});
  bool dropped = false;
  for (const auto& e : rep.rejected) dropped |= e.rejected_because.find("not needed once the others are named") == 0;
  CHECK(dropped);
  CHECK(rep.heldout_rms_after < 1.1 * so.noise_std);
  // Without the check the stand-in stays.
  opt.backward_alpha = 0;
  const Rep kept = run(rec, opt);
  INFO(names(kept));
  CHECK(sorted_effects(kept).size() == 3);
}

TEST_CASE("combinations: a Stribeck term standing in for a smooth Coulomb friction is exchanged for it once the drag is named") {
  // A smooth Coulomb friction (the model's Fc fixed at 0) and a velocity-squared drag (the
  // evaluation's "two effects, shape variants", tuning seed 8111). Stribeck friction, decaying with
  // speed, is named first for parts of both, and stays after the drag: without it something is
  // significant. Coulomb friction in its place fits as well with fewer parameters.
  SyntheticOptions so;
  so.seed = 8111;
  so.Fc = 0;
  const SyntheticRecord rec =
      make_synthetic(so, {scaled(EffectKind::coulomb_friction, {0.040535664541553697, 0, 0}, {1.0}, 0.15, so),
                          scaled(EffectKind::velocity_squared_drag, {0, 0, 0}, {1.0}, 0.15, so)});
  DiscoveryOptions<double> opt;
  opt.naming.replicates = 99;
  opt.fit.fixed = {2};
  const Rep rep = run(rec, opt);
  INFO(names(rep));
  CHECK(sorted_effects(rep) == std::vector<std::string>{"coulomb_friction", "velocity_squared_drag"});
  bool exchanged = false;
  for (const auto& e : rep.rejected)
    exchanged |= e.name == "stribeck_friction" && e.rejected_because.find("replaced by coulomb_friction") == 0;
  CHECK(exchanged);
  CHECK(rep.heldout_rms_after < 1.1 * so.noise_std);
  // Without the exchange the stand-in stays.
  opt.exchange = false;
  const Rep kept = run(rec, opt);
  INFO(names(kept));
  CHECK(sorted_effects(kept) == std::vector<std::string>{"stribeck_friction", "velocity_squared_drag"});
}

TEST_CASE("combinations: hysteresis, a smooth Coulomb friction and a cubic stiffness of similar size are named together") {
  // Hysteresis, a smooth Coulomb friction (the model's Fc fixed at 0) and a cubic stiffness of
  // similar size (seed 30). At the starting rules the loop ended at a second partial match and left
  // a linear spring for the cubic; with the shares measured consistently after the hysteresis only
  // one of them is partial.
  SyntheticOptions so;
  so.seed = 30;
  so.Fc = 0;
  const double vmax = multisine_motion(so).qd.cwiseAbs().maxCoeff();
  const SyntheticRecord rec = make_synthetic(so, {scaled(EffectKind::hysteresis, {0.05, 0, 0}, {1.0}, 0.15, so),
                                                  scaled(EffectKind::coulomb_friction, {0.03 * vmax, 0, 0}, {1.0}, 0.15, so),
                                                  scaled(EffectKind::cubic_stiffness, {0.1, 0, 0}, {0.5, 1.0}, 0.15, so)});
  DiscoveryOptions<double> opt;
  opt.naming.replicates = 99;
  opt.fit.fixed = {2};
  const Rep rep = run(rec, opt);
  INFO(names(rep));
  std::vector<std::string> got;
  int partial = 0;
  for (const auto& e : rep.effects) {
    got.push_back(e.name);
    partial += e.share < opt.partial_share;
  }
  std::sort(got.begin(), got.end());
  CHECK(got == std::vector<std::string>{"coulomb_friction", "cubic_stiffness", "hysteresis"});
  CHECK(partial >= 1);
}

TEST_CASE("parsimony after a stateful effect: the share is measured on the same evaluation before and after") {
  // Hysteresis, configuration-dependent friction and a linear spring (seeds 23, 26). Once hysteresis
  // is in the model, the fit's own training error (on the training rows as a motion with seams,
  // where the hysteresis restarts at every skip) is larger than the training residual before it
  // (evaluated on the whole record): compared with each other, the friction "explained -234 %" of
  // the residual and ended the loop.
  for (std::uint64_t seed : {23u, 26u}) {
    SyntheticOptions so;
    so.seed = seed;
    const SyntheticRecord rec =
        make_synthetic(so, {scaled(EffectKind::hysteresis, {0.05, 0, 0}, {1.0}, 0.15, so),
                            scaled(EffectKind::configuration_dependent_friction, {0, 0, 0.2}, {1.0}, 0.15, so),
                            scaled(EffectKind::linear_spring, {0, 0, 0}, {1.0}, 0.15, so)});
    DiscoveryOptions<double> opt;
    opt.naming.replicates = 99;
    const Rep rep = run(rec, opt);
    INFO("seed " << seed << ": " << names(rep));
    CHECK(sorted_effects(rep) == std::vector<std::string>{"configuration_dependent_friction", "hysteresis", "linear_spring"});
    for (const auto& e : rep.rejected) CHECK(e.share > -0.5);
  }
}

TEST_CASE("simulation view: an addition that makes the simulated motion clearly worse is not named") {
  // A time shift the equation error confirms; a loop simulator (here a stand-in that reports a
  // simulation error ten times larger once the model holds a time shift, as EMPS's loop does
  // after one) vetoes it, and the loop names nothing else.
  SyntheticOptions so;
  const SyntheticRecord rec = make_synthetic(so, {scaled(EffectKind::time_shift, {so.Ts, 0, 0}, {1.0}, 0.15, so)});
  const Rep free_rep = run(rec);
  INFO(names(free_rep));
  REQUIRE(free_rep.effects.size() == 1);
  CHECK(free_rep.effects[0].name == "time_shift");
  const SimulationError<LinearAxisModeld> sim = [](const AugmentedModel<LinearAxisModeld>& md, const VectorX<double>&) {
    double e = 1e-3;
    for (const auto& ef : md.effects) e *= ef.kind == EffectKind::time_shift ? 10.0 : 1.0;
    return e;
  };
  const Rep rep = discover(AugmentedModel<LinearAxisModeld>(), VectorX<double>::Zero(4), rec.m, rec.u,
                           interleaved_split(rec.m.size()), DiscoveryOptions<double>{}, sim);
  INFO(names(rep));
  CHECK(rep.effects.empty());
  bool said = false;
  for (const auto& e : rep.rejected)
    said |= e.name == "time_shift" && e.rejected_because.find("makes the simulation error worse") != std::string::npos &&
            e.sim_error_after > 5 * e.sim_error_before;
  CHECK(said);
  CHECK(rep.sim_error_after == Approx(1e-3));
}

TEST_CASE("stateful terms on the training rows: a time shift is named on an interleaved split") {
  // The training rows skip the held-out blocks; the jerk (backward difference of qdd) across such
  // a skip is not the signal's, and a fit on rows that run across it finds no time shift.
  SyntheticOptions so;
  const SyntheticRecord rec = make_synthetic(so, {scaled(EffectKind::time_shift, {so.Ts, 0, 0}, {1.0}, 0.15, so)});
  const Rep rep = run(rec);
  INFO(names(rep));
  REQUIRE(rep.effects.size() == 1);
  CHECK(rep.effects[0].name == "time_shift");
  CHECK(rep.heldout_rms_after < 1.1 * so.noise_std);
  // The training motion has a seam wherever the rows skip samples.
  Motion<double> m{VectorX<double>::LinSpaced(8, 0, 7), VectorX<double>::Zero(8), VectorX<double>::Zero(8)};
  m.starts = {6};
  const Motion<double> t = select_rows(m, {0, 1, 2, 4, 5, 6, 7});
  CHECK(t.starts == std::vector<Index>{3, 5});
  CHECK(t.q(3) == 4.0);
}

TEST_CASE("not in the library: null logs report no gap") {
  SyntheticOptions so;
  for (std::uint64_t seed = 11; seed <= 14; ++seed) {
    so.seed = seed;
    const Rep rep = run(make_synthetic(so, {}));
    INFO("seed " << seed << ": " << names(rep));
    CHECK(rep.effects.empty());
    CHECK_FALSE(rep.gap.found);
  }
}

TEST_CASE("naming: a ripple explaining most of the residual is named, not passed over for a spring that explains little") {
  // Asymmetric friction, a position ripple and a one-sided spring of similar size (seeds 16 and 24).
  // The ripple removes 40-50 % of the residual, but its fraction over its bootstrap median is small
  // (a slow shape has a wide one), so the family statistic's critical value once passed it over: a
  // spring explaining 14-16 % was picked, failed parsimony, and nothing was named. A candidate
  // significant on its own is eligible, and all three are named.
  for (std::uint64_t seed : {16u, 24u}) {
    SyntheticOptions so;
    so.seed = seed;
    SplitMix64 rng(seed * 31 + 7);
    const double period = 0.1 + 0.4 * rng.uniform(), q0 = -0.4 - 0.4 * rng.uniform();
    const SyntheticRecord rec = make_synthetic(so, {scaled(EffectKind::asymmetric_friction, {0, 0, 0}, {0.5, 0.2}, 0.15, so),
                                                    scaled(EffectKind::position_ripple, {period, 0, 0}, {1.0, 0.5}, 0.15, so),
                                                    scaled(EffectKind::one_sided_spring, {q0, -1, 0}, {1.0}, 0.15, so)});
    check_named_exactly(rec, so, {"asymmetric_friction", "one_sided_spring", "position_ripple"});
  }
}

TEMPLATE_TEST_CASE("naming: a ripple must repeat over the position range, a bump does not", "[discovery]", float, double) {
  // A ripple's claim is a shape that repeats over the whole range (cogging, a screw's lead error).
  // Refitted on each half of the positions, a true ripple keeps its amplitude; a ripple standing in
  // for a bump at one place has it in one half only.
  using S = TestType;
  const Index n = 4000;
  SplitMix64 rng(11);
  VectorX<S> q(n), noise(n);
  for (Index k = 0; k < n; ++k) {
    q(k) = S(-1 + 2 * rng.uniform());
    noise(k) = S(0.05 * rng.normal());
  }
  MatrixX<S> C(n, 2);
  for (Index k = 0; k < n; ++k) {
    const double w = 2 * 3.14159265358979323846 * double(q(k)) / 0.3;
    C(k, 0) = S(std::sin(w));
    C(k, 1) = S(std::cos(w));
  }
  const VectorX<S> ripple = C * (VectorX<S>(2) << S(0.1), S(0.05)).finished() + noise;
  CHECK(discovery::detail::repeats_over_range<S>(C, ripple, q, 0.5).empty());
  VectorX<S> bump(n);
  for (Index k = 0; k < n; ++k) bump(k) = S(0.3 * std::exp(-std::pow((double(q(k)) - 0.5) / 0.1, 2))) + noise(k);
  const std::string why = discovery::detail::repeats_over_range<S>(C, bump, q, 0.5);
  INFO(why);
  CHECK(why.find("does not repeat over the position range") != std::string::npos);
}

TEMPLATE_TEST_CASE("naming: a one-sided spring's stiffness holds to the end of the travel, a bump's flank does not",
                   "[discovery]", float, double) {
  // A one-sided spring from q0 = 0.2 to the end of the travel keeps its stiffness beyond its median
  // deflection; the same column fitted to the near flank of a bump at 0.5 loses it past the peak.
  using S = TestType;
  const Index n = 4000;
  SplitMix64 rng(12);
  VectorX<S> q(n), noise(n), c(n);
  for (Index k = 0; k < n; ++k) {
    q(k) = S(-1 + 2 * rng.uniform());
    noise(k) = S(0.05 * rng.normal());
    c(k) = q(k) > S(0.2) ? q(k) - S(0.2) : S(0);
  }
  const VectorX<S> spring = S(0.5) * c + noise;
  CHECK(discovery::detail::stiffness_holds<S>(c, spring, 0.75).empty());
  VectorX<S> bump(n);
  for (Index k = 0; k < n; ++k) bump(k) = S(0.3 * std::exp(-std::pow((double(q(k)) - 0.6) / 0.2, 2))) + noise(k);
  const std::string why = discovery::detail::stiffness_holds<S>(c, bump, 0.75);
  INFO(why);
  CHECK(why.find("does not hold to the end of the travel") != std::string::npos);
}

TEST_CASE("naming: a position bump is not named as a ripple and a spring; it is not in the library") {
  // A Gaussian bump in q (seeds 2 and 3): a ripple and a one-sided spring each fit part of it and,
  // without the range checks (ripple_repeat = 0, spring_holds = -inf), both are named. Neither
  // holds over its range: nothing is named and the bump is reported against q.
  for (std::uint64_t seed : {2u, 3u}) {
    SyntheticOptions so;
    so.seed = seed;
    SyntheticRecord rec = make_synthetic(so, {});
    SplitMix64 rng(seed * 13 + 5);
    const double qlo = rec.m.q.minCoeff(), r = rec.m.q.maxCoeff() - qlo;
    const double qb = qlo + r * (0.25 + 0.5 * rng.uniform()), w = r * (0.04 + 0.08 * rng.uniform());
    VectorX<double> x(rec.m.size());
    for (Index k = 0; k < x.size(); ++k) x(k) = std::exp(-std::pow((rec.m.q(k) - qb) / w, 2));
    x.array() -= x.mean();
    rec.u += x * (0.15 / std::sqrt(x.squaredNorm() / double(x.size())));
    DiscoveryOptions<double> opt;
    opt.naming.replicates = 99;
    const Rep rep = run(rec, opt);
    INFO("seed " << seed << ": " << names(rep));
    CHECK(rep.effects.empty());
    CHECK(rep.gap.found);
    CHECK(rep.gap.variable == "q");
    bool range_check = false;
    for (const auto& e : rep.rejected)
      range_check |= e.rejected_because.find("does not repeat") != std::string::npos ||
                     e.rejected_because.find("does not hold") != std::string::npos;
    CHECK(range_check);
  }
}

TEST_CASE("closed loop: a time shift fitted to the loop's response to a disturbance is not confirmed through the reference") {
  // The loop turns the force disturbance into motion, so the jerk of the measured motion fits part
  // of the residual: without the reference a time shift is named beside the true drag. Built from
  // the reference's motion, the time shift's change of the model does not lower the held-out
  // residual; the drag's does, about as much as on the measured motion.
  SyntheticOptions so;
  so.seed = 1;
  so.Ts = 0.001;
  so.samples = 15000;
  const ClosedLoopLog log = closed_loop_log(so, {scaled(EffectKind::velocity_squared_drag, {0, 0, 0}, {1.0}, 0.15, so)});
  DiscoveryOptions<double> opt;
  opt.naming.replicates = 99;
  const auto discover_log = [&] {
    return discover(AugmentedModel<LinearAxisModeld>(), VectorX<double>::Zero(4), log.m, log.u, interleaved_split(log.m.size()),
                    opt);
  };
  const Rep plain = discover_log();
  INFO("without the reference: " << names(plain));
  CHECK(sorted_effects(plain) == std::vector<std::string>{"time_shift", "velocity_squared_drag"});
  opt.instrument = log.reference;
  const Rep rep = discover_log();
  INFO("with it: " << names(rep));
  REQUIRE(sorted_effects(rep) == std::vector<std::string>{"velocity_squared_drag"});
  CHECK(rep.effects[0].instrument_z > 0.5 * rep.effects[0].heldout_z);
  bool said = false;
  for (const auto& e : rep.rejected)
    said |= e.name == "time_shift" && e.rejected_because.rfind("not confirmed through the reference motion", 0) == 0;
  CHECK(said);
  // The reference must be the record's rows.
  opt.instrument = select_rows(log.reference, std::vector<Index>{0, 1, 2});
  CHECK_THROWS_WITH(discover_log(), Catch::Contains("the instrument (reference motion) has 3 rows"));
}

TEST_CASE("refine before adding: a one-sided spring with a smooth onset gets its onset width, not a second spring") {
  // An end stop met gradually: -w softplus(-(q - q0) / w), w = 0.06 rad, q0 = -0.6 rad.
  SyntheticOptions so;
  so.samples = 10000;
  SyntheticRecord rec = make_synthetic(so, {});
  const double q0 = -0.6, w = 0.06;
  VectorX<double> x(rec.m.size());
  for (Index k = 0; k < x.size(); ++k) {
    const double z = -(rec.m.q(k) - q0) / w;
    x(k) = -w * (z > 30 ? z : std::log1p(std::exp(z)));
  }
  x.array() -= x.mean();
  rec.u += x * (0.25 / std::sqrt(x.squaredNorm() / double(x.size())));
  DiscoveryOptions<double> opt;
  opt.naming.replicates = 99;
  const Rep rep = run(rec, opt);
  INFO(names(rep));
  CHECK(sorted_effects(rep) == std::vector<std::string>{"one_sided_spring"});
  double width = 0;
  for (const auto& r : rep.refinements)
    if (r.parameter == "one_sided_spring.w" && r.accepted) width = r.after;
  CHECK(width > 0.5 * w);
  CHECK(width < 1.5 * w);
  CHECK(rep.heldout_rms_after < 1.05 * so.noise_std);
}
