// Physics-guided input: relay semantics, derivatives, streaming equals batch, standardisation.
#include <catch2/catch.hpp>

#include <pgnn/input/derivatives.hpp>
#include <pgnn/input/physics_guided_input.hpp>
#include <pgnn/input/standardizer.hpp>
#include <pgnn/models/augmented_model.hpp>
#include <pgnn/models/linear_axis_model.hpp>
#include <pgnn/rows.hpp>

using namespace pgnn;

TEMPLATE_TEST_CASE("Relay starts at 0, holds at zero velocity and follows sign changes", "[input][relay]", double, float) {
  using S = TestType;
  Relay<S> r;
  CHECK(r.value() == S(0));
  CHECK(r(S(0)) == S(0));  // starts at 0 and holds it
  CHECK(r(S(0.5)) == S(1));
  CHECK(r(S(0)) == S(1));  // hold
  CHECK(r(S(-1e-30)) == S(-1));
  CHECK(r(S(0)) == S(-1));
  CHECK(r(S(2)) == S(1));
  r.reset();
  CHECK(r(S(0)) == S(0));
  VectorX<S> v(6);
  v << S(0), S(-1), S(0), S(0), S(3), S(0);
  VectorX<S> want(6);
  want << S(0), S(-1), S(-1), S(-1), S(1), S(1);
  CHECK(relay_of(v) == want);
}

TEMPLATE_TEST_CASE("Central differences are exact for quadratics in the interior", "[input][derivatives]", double, float) {
  using S = TestType;
  const S Ts = S(0.01);
  VectorX<S> q(50);
  for (Index k = 0; k < 50; ++k) {
    const S t = Ts * S(k);
    q(k) = S(1) + S(2) * t + S(3) * t * t;
  }
  const Motion<S> m = central_differences(q, Ts);
  for (Index k = 1; k < 49; ++k) {
    CHECK(double(m.qd(k)) == Approx(2.0 + 6.0 * double(Ts) * double(k)).epsilon(1e-4));
    CHECK(double(m.qdd(k)) == Approx(6.0).epsilon(std::is_same<S, float>::value ? 2e-2 : 1e-6));
  }
  CHECK_THROWS_WITH(central_differences(VectorX<S>(VectorX<S>::Zero(1)), Ts), Catch::Contains("at least 2"));
  CHECK_THROWS_WITH(central_differences(q, S(0)), Catch::Contains("sample time"));
}

TEMPLATE_TEST_CASE("Streaming derivatives and T equal the batch ones on the same reference", "[input][streaming]", double,
                   float) {
  using S = TestType;
  const S Ts = S(0.002);
  const Index n = 400;
  VectorX<S> q(n);
  for (Index k = 0; k < n; ++k) q(k) = S(0.5) * std::sin(S(3) * Ts * S(k)) + (k > 200 ? S(0.1) : S(0));
  const Motion<S> batch = central_differences(q, Ts);
  const MatrixX<S> Tb = physics_guided_input(batch);
  StreamingDifferences<S> sd(Ts);
  PhysicsGuidedInput<S> pgi;
  Index k = 0;
  auto check = [&](const typename StreamingDifferences<S>::Sample& s) {
    REQUIRE(s.valid);
    S t[4];
    pgi(s.q, s.qd, s.qdd, t);
    for (int i = 0; i < 4; ++i) CHECK(t[i] == Tb(i, k));
    ++k;
  };
  CHECK_FALSE(sd.push(q(0)).valid);
  for (Index j = 1; j < n; ++j) check(sd.push(q(j)));
  check(sd.flush());
  CHECK(k == n);
}

TEMPLATE_TEST_CASE("select_rows picks rows of vectors, matrices, expressions and motions, in the given order", "[input][rows]",
                   double, float) {
  using S = TestType;
  VectorX<S> v(6);
  MatrixX<S> A(6, 2);
  for (Index k = 0; k < 6; ++k) v(k) = S(k), A(k, 0) = S(10 + k), A(k, 1) = S(20 + k);
  const std::vector<Index> idx{4, 0, 5, 5};
  const VectorX<S> sv = select_rows(v, idx);
  const MatrixX<S> sA = select_rows(A, idx);
  REQUIRE(sv.size() == 4);
  REQUIRE((sA.rows() == 4 && sA.cols() == 2));
  for (Index k = 0; k < 4; ++k) {
    CHECK(sv(k) == v(idx[std::size_t(k)]));
    CHECK(sA(k, 0) == A(idx[std::size_t(k)], 0));
    CHECK(sA(k, 1) == A(idx[std::size_t(k)], 1));
  }
  const VectorX<S> se = select_rows(v - S(2) * v, idx);  // an expression is evaluated before picking
  for (Index k = 0; k < 4; ++k) CHECK(se(k) == -v(idx[std::size_t(k)]));
  CHECK(select_rows(MatrixX<S>(6, 0), idx).rows() == 4);
  CHECK(select_rows(v, {}).size() == 0);
  Motion<S> m{v, S(2) * v, S(3) * v, {3}};
  const Motion<S> sm = select_rows(m, idx);
  REQUIRE(sm.size() == 4);
  for (Index k = 0; k < 4; ++k) {
    const Index i = idx[std::size_t(k)];
    CHECK((sm.q(k) == m.q(i) && sm.qd(k) == m.qd(i) && sm.qdd(k) == m.qdd(i)));
  }
  CHECK(sm.starts == std::vector<Index>{1, 2, 3});  // a seam wherever the rows skip or repeat samples
  const Motion<S> run = select_rows(m, {1, 2, 3, 4});
  CHECK(run.starts == std::vector<Index>{2});  // and at the record's own seam (sample 3)
  CHECK(select_rows(m, {0, 1, 2}).starts.empty());
}

TEST_CASE("Standardizer maps training statistics to zero mean and unit scale", "[input]") {
  MatrixX<double> X(2, 4);
  X << 1, 2, 3, 4, 5, 5, 5, 5;
  const auto s = Standardizer<double>::fit(X);
  const MatrixX<double> Y = s.apply(X);
  CHECK(Y.row(0).mean() == Approx(0).margin(1e-15));
  CHECK(std::sqrt(Y.row(0).squaredNorm() / 4) == Approx(1));
  CHECK(s.scale(1) == 1.0);  // constant feature keeps scale 1
  VectorX<double> out(2);
  const VectorX<double> x = X.col(2);
  s.apply_one(x, out);
  CHECK(out(0) == Y(0, 2));
  CHECK(out(1) == Y(1, 2));
}

TEMPLATE_TEST_CASE("Records joined back to back restart the relay and effect states at each seam", "[input][records]", double,
                   float) {
  using S = TestType;
  const S Ts = S(0.01);
  VectorX<S> qa(30), qb(20);
  for (Index k = 0; k < qa.size(); ++k) qa(k) = S(0.02) * S(k);  // moving up: relay ends at +1
  for (Index k = 0; k < qb.size(); ++k) qb(k) = S(0.3);          // at rest: a fresh relay stays 0
  const Motion<S> a = central_differences(qa, Ts), b = central_differences(qb, Ts);
  const Motion<S> ab = concatenate(std::vector<Motion<S>>{a, b});
  REQUIRE(ab.size() == 50);
  REQUIRE(ab.starts == std::vector<Index>{30});
  CHECK(ab.starts_record(0));
  CHECK(ab.starts_record(30));
  CHECK_FALSE(ab.starts_record(29));
  const MatrixX<S> T = physics_guided_input(ab), Tb = physics_guided_input(b);
  CHECK(T(3, 29) == S(1));
  for (Index k = 0; k < b.size(); ++k) CHECK(T(3, 30 + k) == Tb(3, k));  // not held over from record a
  // A stateful effect (Dahl hysteresis) sees each record as if it were alone.
  AugmentedModel<LinearAxisModel<S>> model;
  Effect<S> h;
  h.kind = EffectKind::hysteresis;
  h.p[0] = S(0.05);
  model.add_effect(h);
  VectorX<S> qc(20);
  for (Index k = 0; k < qc.size(); ++k) qc(k) = S(0.3) + S(0.01) * S(k);
  const Motion<S> c = central_differences(qc, Ts);
  const MatrixX<S> E = model.effect_columns(concatenate(std::vector<Motion<S>>{a, c})), Ec = model.effect_columns(c);
  for (Index k = 0; k < c.size(); ++k) CHECK(E(30 + k, 0) == Ec(k, 0));
}
