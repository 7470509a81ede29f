// The robust starting fit (fit/starting_fit.hpp): on a pendulum-like roll-axis record (phi = 0,
// y = 0) the default initial guess alone leaves fit_physical rank-deficient at y = z = 0; the start
// from the linear sub-problem in (M, d, m y, m z) recovers the identifiable combinations exactly,
// with J_xx >= 0, for float and double, with and without m held. The check of the input's sign
// (fit/input_sign.hpp) and of an angle logged in degrees (fit/position_unit.hpp) on the same records.
#include <catch2/catch.hpp>

#include <pgnn/fit/input_sign.hpp>
#include <pgnn/fit/position_unit.hpp>
#include <pgnn/fit/starting_fit.hpp>
#include <pgnn/models/linear_axis_model.hpp>

#include <array>
#include <cmath>

namespace {

template <class S>
pgnn::Motion<S> swing(int n, S dt) {
  pgnn::Motion<S> m;
  m.q.resize(n);
  m.qd.resize(n);
  m.qdd.resize(n);
  for (int k = 0; k < n; ++k) {
    const double t = k * double(dt), w1 = 1.3, w2 = 3.1;
    m.q(k) = S(2.5 * std::sin(w1 * t) + 0.7 * std::sin(w2 * t));
    m.qd(k) = S(2.5 * w1 * std::cos(w1 * t) + 0.7 * w2 * std::cos(w2 * t));
    m.qdd(k) = S(-2.5 * w1 * w1 * std::sin(w1 * t) - 0.7 * w2 * w2 * std::sin(w2 * t));
  }
  return m;
}

}  // namespace

TEMPLATE_TEST_CASE("starting_fit recovers a pendulum-like roll axis from the default guess", "[fit][starting_fit]", float,
                   double) {
  using S = TestType;
  using Model = pgnn::AugmentedModel<pgnn::RollAxisModel<S>>;
  Model model;  // phi = 0
  const auto m = swing<S>(2000, S(0.002));
  // A pendulum: tau = J qdd + m c g sin(q) + Fv qd, i.e. y = 0, m z = -m c.
  pgnn::VectorX<S> truth(5);
  truth << S(0.6), S(0.0626 - 0.6 * 0.17 * 0.17), S(0.047), S(0), S(-0.17);
  const pgnn::VectorX<S> u = model.evaluate(m, truth);
  const pgnn::VectorX<S> z0 = pgnn::RollAxisModel<S>::initial_guess();
  const double tol = std::is_same<S, float>::value ? 2e-3 : 1e-8;

  SECTION("the default guess alone is rank-deficient") {
    CHECK_THROWS_WITH(pgnn::fit_physical(model, m, u, z0), Catch::Contains("rank 3 of 5"));
  }
  SECTION("from the start of the linear sub-problem") {
    const auto fit = pgnn::starting_fit(model, m, u, z0);
    const auto c = pgnn::RollAxisModel<S>::combinations(fit.zeta);
    CHECK(c[0].second == Approx(0.0626).epsilon(tol));  // M
    CHECK(c[1].second == Approx(0.047).epsilon(tol));   // d
    CHECK(std::abs(c[2].second) < tol);                 // m y
    CHECK(c[3].second == Approx(-0.102).epsilon(tol));  // m z
    CHECK(fit.zeta(1) >= S(0));
    CHECK(fit.zeta(0) == Approx(double(z0(0))));  // m keeps the guess's scale: J_xx >= 0 there
    CHECK(fit.identifiability.rank == 4);
  }
  SECTION("m held: y and z follow from m y, m z") {
    pgnn::PhysicalFitOptions<S> po;
    po.fixed = {0};
    pgnn::VectorX<S> z = z0;
    z(0) = S(10);
    const pgnn::VectorX<S> start = pgnn::starting_point(model, m, u, z, po.fixed);
    CHECK(start(0) == S(10));
    CHECK(double(start(0) * start(4)) == Approx(-0.102).epsilon(tol));
    const auto fit = pgnn::starting_fit(model, m, u, z, po);
    CHECK(pgnn::RollAxisModel<S>::combinations(fit.zeta)[0].second == Approx(0.0626).epsilon(tol));
  }
  SECTION("a small guessed m is raised so that J_xx >= 0") {
    pgnn::VectorX<S> z = z0;
    z(0) = S(0.01);
    const pgnn::VectorX<S> start = pgnn::starting_point(model, m, u, z, {});
    CHECK(start(0) > S(0.01));
    CHECK(start(1) >= S(0));
    CHECK(double(start(0) * (start(3) * start(3) + start(4) * start(4)) + start(1)) == Approx(0.0626).epsilon(tol));
  }
}

TEMPLATE_TEST_CASE("check_input_sign flags a logged input of the opposite sign, and only that", "[fit][input_sign]", float,
                   double) {
  // A log whose input has the opposite sign to the motion fits with every inertia and friction
  // parameter at its bound 0 and no error; the fit to the negated input is the real one.
  using S = TestType;
  const auto m = swing<S>(2000, S(0.002));
  pgnn::VectorX<S> noise(m.size());
  for (pgnn::Index k = 0; k < m.size(); ++k) noise(k) = S(0.01 * std::sin(0.37 * double(k * k)));
  // The check on u and on -u: flagged exactly for -u. Returns the energy ratios (u, -u).
  const auto both_signs = [&](const auto& model, const pgnn::VectorX<S>& u, const pgnn::VectorX<S>& z0) {
    std::array<double, 2> ratio{};
    for (int i = 0; i < 2; ++i) {
      const pgnn::VectorX<S> us = i == 0 ? u : pgnn::VectorX<S>(-u);
      const auto c = pgnn::check_input_sign(model, m, us, pgnn::starting_fit(model, m, us, z0), z0);
      INFO("sign " << (i == 0 ? "+" : "-") << " energy ratio " << c.energy_ratio);
      CHECK(c.reversed == (i == 1));
      ratio[std::size_t(i)] = c.energy_ratio;
    }
    return ratio;
  };
  SECTION("linear axis") {
    pgnn::AugmentedModel<pgnn::LinearAxisModel<S>> model;
    pgnn::VectorX<S> truth(4);
    truth << S(2), S(0.5), S(0.3), S(0.1);
    const pgnn::VectorX<S> u = model.evaluate(m, truth) + noise;
    const std::array<double, 2> ratio = both_signs(model, u, pgnn::VectorX<S>::Zero(4));
    CHECK(ratio[0] > 100);
    CHECK(ratio[1] < 1e-3);
  }
  SECTION("roll axis (a pendulum: the gravity term's sign is free, the inertia's is not)") {
    pgnn::AugmentedModel<pgnn::RollAxisModel<S>> model;
    pgnn::VectorX<S> truth(5);
    truth << S(0.6), S(0.0626 - 0.6 * 0.17 * 0.17), S(0.047), S(0), S(-0.17);
    const pgnn::VectorX<S> u = model.evaluate(m, truth) + noise;
    both_signs(model, u, pgnn::RollAxisModel<S>::initial_guess());
  }
}

TEMPLATE_TEST_CASE("check_position_unit flags an angle logged in degrees, and only that", "[fit][position_unit]", float, double) {
  // A pendulum's angle logged in degrees and read as radians: the gravity term turns 57 times too
  // fast and the fit explains little, with no error; read as degrees it is the real fit.
  using S = TestType;
  const auto m = swing<S>(2000, S(0.002));
  pgnn::Motion<S> deg = m;
  const S k = S(180 / M_PI);
  deg.q *= k, deg.qd *= k, deg.qdd *= k;
  pgnn::VectorX<S> noise(m.size());
  for (pgnn::Index i = 0; i < m.size(); ++i) noise(i) = S(0.01 * std::sin(0.37 * double(i * i)));
  const auto check = [&](const auto& model, const pgnn::Motion<S>& mm, const pgnn::VectorX<S>& u, const pgnn::VectorX<S>& z0) {
    return pgnn::check_position_unit(model, mm, u, pgnn::starting_fit(model, mm, u, z0), z0);
  };
  SECTION("roll axis") {
    pgnn::AugmentedModel<pgnn::RollAxisModel<S>> model;
    pgnn::VectorX<S> truth(5);
    truth << S(0.6), S(0.0626 - 0.6 * 0.17 * 0.17), S(0.047), S(0), S(-0.17);
    const pgnn::VectorX<S> u = model.evaluate(m, truth) + noise;
    const auto z0 = pgnn::RollAxisModel<S>::initial_guess();
    const auto as_logged = check(model, m, u, z0), in_degrees = check(model, deg, u, z0);
    INFO("energy ratios: rad " << as_logged.energy_ratio << ", deg " << in_degrees.energy_ratio);
    CHECK_FALSE(as_logged.degrees);
    CHECK(as_logged.energy_ratio > 1);
    CHECK(in_degrees.degrees);
    CHECK(in_degrees.energy_ratio < 0.01);
    CHECK(in_degrees.range == Approx(double(k) * as_logged.range).epsilon(1e-5));
  }
  SECTION("linear axis: the model does not depend on the position's scale") {
    pgnn::AugmentedModel<pgnn::LinearAxisModel<S>> model;
    pgnn::VectorX<S> truth(4);
    truth << S(2), S(0.5), S(0.3), S(0.1);
    const pgnn::VectorX<S> u = model.evaluate(deg, truth) + noise;  // a range of many turns
    const auto c = check(model, deg, u, pgnn::VectorX<S>::Zero(4));
    CHECK_FALSE(c.degrees);
    CHECK(c.energy_ratio == Approx(1).epsilon(std::is_same<S, float>::value ? 1e-3 : 1e-9));
  }
}
