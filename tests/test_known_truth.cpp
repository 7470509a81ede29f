// Known-truth recovery of the whole PGNN: data from the roll-axis model plus unmodelled effects
// (a one-sided cable spring below q0 and configuration-dependent Coulomb friction). PGNN-OP must
// cut the test residual to at most 1/5 of the physical model's, and keep its network output out
// of span(U1) (below 10 % of the default PGNN's part there). Also the share of the variation a
// prediction explains (metrics.hpp), which the reports give beside these norms.
#include <catch2/catch.hpp>

#include <pgnn/fit/physical_fit.hpp>
#include <pgnn/metrics.hpp>
#include <pgnn/rows.hpp>
#include <pgnn/models/roll_axis_model.hpp>
#include <pgnn/nn/random.hpp>
#include <pgnn/train/trainer.hpp>

using namespace pgnn;

namespace {
struct Data {
  Motion<double> m;
  VectorX<double> u;
};
Data make_data(Index n, double Ts) {
  AugmentedModel<RollAxisModeld> truth;
  truth.base.set_phi(0.35);
  VectorX<double> z(5);
  z << 10, 2, 2.5, 0.022, -0.013;
  Data d{Motion<double>{VectorX<double>(n), VectorX<double>(n), VectorX<double>(n)}, VectorX<double>(n)};
  for (Index k = 0; k < n; ++k) {
    const double t = Ts * double(k);
    d.m.q(k) = 0.9 * std::sin(0.5 * t) + 0.15 * std::sin(1.9 * t);
    d.m.qd(k) = 0.45 * std::cos(0.5 * t) + 0.285 * std::cos(1.9 * t);
    d.m.qdd(k) = -0.225 * std::sin(0.5 * t) - 0.5415 * std::sin(1.9 * t);
  }
  d.u = truth.evaluate(d.m, z);
  SplitMix64 r(17);
  const double q0 = -0.6;
  for (Index k = 0; k < n; ++k) {
    const double q = d.m.q(k), qd = d.m.qd(k);
    const double spring = q < q0 ? 2.5 * (q - q0) : 0.0;
    const double fric = (0.2 + 0.25 * std::abs(std::cos(q))) * std::tanh(qd / 0.01);
    d.u(k) += spring + fric + 0.01 * r.normal();
  }
  return d;
}
}  // namespace

TEST_CASE("PGNN-OP recovers the unmodelled effects and stays out of the physical subspace", "[train][known-truth]") {
  const Data d = make_data(20000, 0.004);
  AugmentedModel<RollAxisModeld> model;
  model.base.set_phi(0.35);
  const Split split = make_split(d.m.size(), SplitOptions{});
  const Motion<double> mt = select_rows(d.m, split.train);
  VectorX<double> z0(5);
  z0 << 5, 1, 1, 0.05, 0.05;
  const auto pf = fit_physical(model, mt, select_rows(d.u, split.train), z0);

  PgnnFeedforward<RollAxisModeld> phys;
  phys.model = model;
  phys.zeta = pf.zeta;
  const double rms_phys = rms(select_rows(d.u - phys.evaluate(d.m).f, split.test));

  const OpBasis<double> basis = OpBasis<double>::from_columns(model.regressor(mt, pf.zeta.tail(2)));
  double rms_fc[2], inside[2], rms_res[2];
  for (int i = 0; i < 2; ++i) {
    PgnnFeedforward<RollAxisModeld> ff;
    ff.model = model;
    ff.zeta = pf.zeta;
    TrainOptions<double> o;
    o.lambda = i == 0 ? 0.0 : 0.1;
    o.seed = 3;
    const TrainResult res = train_pgnn(ff, d.m, d.u, split, o);
    REQUIRE(res.stop == StopReason::early_stop);
    const auto out = ff.evaluate(d.m);
    rms_res[i] = rms(select_rows(d.u - out.f, split.test));
    const VectorX<double> fc = select_rows(out.f_C, split.train);
    rms_fc[i] = rms(fc);
    inside[i] = basis.coefficients(fc).norm();  // ||P_U1 f_C||
  }
  INFO("test residual RMS: physical " << rms_phys << ", PGNN-LS " << rms_res[0] << ", PGNN-OP " << rms_res[1]);
  INFO("RMS(f_C): PGNN-LS " << rms_fc[0] << ", PGNN-OP " << rms_fc[1] << "; ||P_U1 f_C||: " << inside[0] << " vs " << inside[1]);
  CHECK(rms_res[1] <= rms_phys / 5);
  CHECK(inside[1] < 0.1 * inside[0]);
  CHECK(rms_fc[1] < rms_fc[0]);
  WARN("known-truth: residual ratio physical/PGNN-OP = " << rms_phys / rms_res[1]
                                                         << ", OP inside ratio = " << inside[1] / inside[0]);
}

TEMPLATE_TEST_CASE("explained_variance: 1 for the truth, 0 for the mean alone, the variance share otherwise", "[metrics]", float,
                   double) {
  using S = TestType;
  const Index n = 1000;
  VectorX<S> u(n), g(n);
  for (Index k = 0; k < n; ++k) {
    g(k) = S(std::sin(0.01 * double(k)) + 0.5 * std::cos(0.037 * double(k)));
    u(k) = S(3) + g(k);  // a mean of 3 beside the variation g
  }
  const double tol = std::is_same<S, float>::value ? 1e-4 : 1e-12;
  CHECK(explained_variance(u, u) == Approx(1).margin(tol));
  CHECK(explained_variance(u, VectorX<S>::Constant(n, S(u.mean()))) == Approx(0).margin(tol));
  // Half the variation predicted: the residual is g / 2 about the mean, a quarter of the variance.
  CHECK(explained_variance(u, VectorX<S>(VectorX<S>::Constant(n, S(u.mean())) + (g.array() - g.mean()).matrix() / S(2))) ==
        Approx(0.75).margin(10 * tol));
  CHECK(explained_variance(u, VectorX<S>::Zero(n)) < 0);  // worse than the mean
  CHECK(explained_variance(VectorX<S>::Constant(n, S(2)), VectorX<S>::Zero(n)) == 0);
}
