// Best physical fit: known-truth recovery in the identifiable combinations, identifiability
// detection and handling of the free direction, standard errors, constraints, rank errors.
#include <catch2/catch.hpp>

#include <pgnn/fit/physical_fit.hpp>
#include <pgnn/models/linear_axis_model.hpp>
#include <pgnn/models/roll_axis_model.hpp>
#include <pgnn/nn/random.hpp>

using namespace pgnn;

namespace {
// A rich open-loop excitation: two sines and a slow sweep across the range.
template <class S>
Motion<S> excitation(Index n, S Ts) {
  Motion<S> m{VectorX<S>(n), VectorX<S>(n), VectorX<S>(n)};
  for (Index k = 0; k < n; ++k) {
    const double t = double(Ts) * double(k);
    m.q(k) = S(0.9 * std::sin(0.7 * t) + 0.2 * std::sin(2.3 * t));
    m.qd(k) = S(0.63 * std::cos(0.7 * t) + 0.46 * std::cos(2.3 * t));
    m.qdd(k) = S(-0.441 * std::sin(0.7 * t) - 1.058 * std::sin(2.3 * t));
  }
  return m;
}
struct RollTruth {
  double m = 10, J = 2, d = 2.5, y = 0.022, z = -0.013;
  VectorX<double> zeta() const {
    VectorX<double> v(5);
    v << m, J, d, y, z;
    return v;
  }
};
}  // namespace

TEMPLATE_TEST_CASE("Physical fit recovers the roll axis's identifiable combinations within 1 %", "[fit][known-truth]", double,
                   float) {
  using S = TestType;
  AugmentedModel<RollAxisModel<S>> model;
  model.base.set_phi(S(0.35));
  const RollTruth tr;
  const Motion<S> m = excitation<S>(6000, S(0.005));
  const VectorX<S> ztrue = tr.zeta().template cast<S>();
  VectorX<S> u = model.evaluate(m, ztrue);
  SplitMix64 r(4);
  for (Index k = 0; k < u.size(); ++k) u(k) += S(0.01 * r.normal());
  VectorX<S> z0(5);
  z0 << S(5), S(1), S(1), S(0.05), S(0.05);
  const auto fit = fit_physical(model, m, u, z0);
  const auto got = RollAxisModel<S>::combinations(fit.zeta), want = RollAxisModel<S>::combinations(ztrue);
  for (std::size_t i = 0; i < got.size(); ++i) {
    INFO(got[i].first << ": fitted " << got[i].second << ", true " << want[i].second);
    CHECK(std::abs(got[i].second - want[i].second) <= 0.01 * std::abs(want[i].second));
  }
  // One free direction among [m, J_xx, y, z]; d is identifiable on its own.
  CHECK(fit.identifiability.rank == 4);
  CHECK(fit.identifiability.nullity() == 1);
  CHECK(fit.identifiability.identifiable[2]);
  CHECK_FALSE(fit.identifiability.identifiable[0]);
  CHECK(std::isinf(double(fit.std_error(0))));
  CHECK(std::isfinite(double(fit.std_error(2))));
  CHECK(fit.identifiability.report().find("free direction") != std::string::npos);
  // Minimum-norm steps: the free direction keeps its initial value. The radius of [y, z] is
  // not identifiable; with m fixed at its initial value m*y, m*z pin y, z down.
  CHECK(double(fit.rms) < 0.0102);
}

TEST_CASE("With a known mass the roll-axis fit is full rank and recovers every parameter", "[fit][known-truth]") {
  AugmentedModel<RollAxisModeld> model;
  model.base.set_phi(0.35);
  const RollTruth tr;
  const Motion<double> m = excitation<double>(6000, 0.005);
  VectorX<double> u = model.evaluate(m, tr.zeta());
  SplitMix64 r(5);
  for (Index k = 0; k < u.size(); ++k) u(k) += 0.01 * r.normal();
  const VectorX<double> z0 = RollAxisModel<double>::initial_guess();  // m = 10 known
  PhysicalFitOptions<double> o;
  o.fixed = {0};
  const auto fit = fit_physical(model, m, u, z0, o);
  CHECK(fit.identifiability.full_rank());
  const VectorX<double> zt = tr.zeta();
  for (int i = 1; i < 5; ++i) {
    INFO("parameter " << model.parameter_name(i) << " fitted " << fit.zeta(i) << " +- " << fit.std_error(i) << ", true "
                      << zt(i));
    CHECK(std::abs(fit.zeta(i) - zt(i)) <= 0.01 * std::abs(zt(i)));
    // The truth lies within 5 standard errors (white noise here, so they are honest).
    CHECK(std::abs(fit.zeta(i) - zt(i)) <= 5 * fit.std_error(i));
  }
  CHECK(fit.std_error(0) == 0.0);
}

TEST_CASE("Linear-axis fit recovers M, Fv, Fc and offset; Fc stays non-negative", "[fit][known-truth]") {
  AugmentedModel<LinearAxisModeld> model;
  model.base.v_eps = 1e-3;
  const Motion<double> m = excitation<double>(4000, 0.001);
  VectorX<double> zt(4);
  zt << 95.1, 203.5, 20.4, -3.16;
  VectorX<double> u = model.evaluate(m, zt);
  SplitMix64 r(6);
  for (Index k = 0; k < u.size(); ++k) u(k) += 2.0 * r.normal();
  const auto fit = fit_physical(model, m, u, VectorX<double>::Zero(4));
  for (int i = 0; i < 4; ++i) CHECK(std::abs(fit.zeta(i) - zt(i)) <= 0.02 * std::abs(zt(i)) + 5 * fit.std_error(i));
  CHECK(fit.identifiability.full_rank());
  // Data whose best unconstrained Coulomb level is negative: the constraint holds it at 0.
  VectorX<double> zn = zt;
  zn(2) = -5;
  const VectorX<double> un = model.evaluate(m, zn);
  const auto fn = fit_physical(model, m, un, VectorX<double>::Zero(4));
  CHECK(fn.zeta(2) == 0.0);
  // Held at its bound: reported as such, with no standard error; the others keep theirs.
  CHECK(fn.at_bound[2]);
  CHECK(fn.std_error(2) == 0.0);
  CHECK(!fit.at_bound[2]);
  for (int i : {0, 1, 3}) CHECK(!fn.at_bound[std::size_t(i)]);
  PhysicalFitOptions<double> free;
  free.nonnegative = false;
  CHECK(fit_physical(model, m, un, VectorX<double>::Zero(4), free).zeta(2) == Approx(-5).epsilon(1e-6));
}

TEST_CASE("A record without motion is rejected with a report of what cannot be identified", "[fit][errors]") {
  AugmentedModel<RollAxisModeld> model;
  Motion<double> m{VectorX<double>::Constant(100, 0.3), VectorX<double>::Zero(100), VectorX<double>::Zero(100)};
  const VectorX<double> u = VectorX<double>::Constant(100, 1.0);
  VectorX<double> z0(5);
  z0 << 5, 1, 1, 0.05, 0.05;
  CHECK_THROWS_WITH(fit_physical(model, m, u, z0), Catch::Contains("cannot identify") && Catch::Contains("J_xx (not excited)") &&
                                                       Catch::Contains("d (not excited)"));
  AugmentedModel<LinearAxisModeld> lin;
  Motion<double> onedir{VectorX<double>::LinSpaced(100, 0, 1), VectorX<double>::Constant(100, 1.0), VectorX<double>::Zero(100)};
  // Constant velocity in one direction: Fv, Fc and offset all look like constants.
  CHECK_THROWS_WITH(fit_physical(lin, onedir, u, VectorX<double>::Zero(4)), Catch::Contains("free direction"));
  CHECK_THROWS_WITH(fit_physical(model, m, u, VectorX<double>::Zero(3)), Catch::Contains("expected 5 initial parameters"));
  CHECK_THROWS_WITH(fit_physical(model, m, VectorX<double>::Zero(5), z0), Catch::Contains("different lengths"));
}

TEST_CASE("Standard errors of an ill-conditioned fit match sigma^2 (X^T X)^-1 from a long-double QR", "[fit][std-error]") {
  // qdd = 1 + 2e-7 s_k: the inertia and offset columns are nearly collinear (cond(J) ~ 1e7 after
  // column scaling, cond(J^T J) ~ 1e14). Forming J^T J in double loses about half of the digits
  // of the small direction; the SVD of J keeps them.
  AugmentedModel<LinearAxisModeld> model;
  model.base.v_eps = 1e-3;
  Motion<double> m = excitation<double>(4000, 0.001);
  SplitMix64 r(4);
  for (Index k = 0; k < m.size(); ++k) m.qdd(k) = 1.0 + 2e-7 * (2 * r.uniform() - 1);
  VectorX<double> zt(4);
  zt << 95.1, 203.5, 20.4, 3.16;
  VectorX<double> u = model.evaluate(m, zt);
  for (Index k = 0; k < u.size(); ++k) u(k) += 0.5 * r.normal();
  const auto fit = fit_physical(model, m, u, zt);
  REQUIRE(fit.identifiability.full_rank());
  using LD = long double;
  const MatrixX<double> X = model.jacobian(m, fit.zeta);
  const Eigen::Matrix<LD, Eigen::Dynamic, Eigen::Dynamic> Xl = X.cast<LD>();
  // (X^T X)^-1 = R^-1 R^-T from a long-double QR of X (error ~ cond(X) * 1e-19).
  using MatL = Eigen::Matrix<LD, Eigen::Dynamic, Eigen::Dynamic>;
  const Eigen::HouseholderQR<MatL> qr(Xl);
  const MatL R = qr.matrixQR().topRows(4).template triangularView<Eigen::Upper>();
  const MatL Ri = R.triangularView<Eigen::Upper>().solve(MatL::Identity(4, 4));
  const MatL C = Ri * Ri.transpose();
  const LD sigma2 = LD(fit.rss) / LD(m.size() - 4);
  for (int i = 0; i < 4; ++i) {
    const double ref = double(std::sqrt(sigma2 * C(i, i)));
    INFO(model.parameter_name(i) << ": std error " << fit.std_error(i) << ", reference " << ref);
    CHECK(fit.std_error(i) == Approx(ref).epsilon(1e-6));
  }
}
