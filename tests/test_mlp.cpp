// MLP: analytic backpropagation against central finite differences, Glorot initialisation,
// run-time-sized vs compile-time-sized evaluation, float and double.
#include <catch2/catch.hpp>

#include <pgnn/nn/fixed_mlp.hpp>
#include <pgnn/nn/mlp.hpp>
#include <pgnn/nn/mlp_evaluator.hpp>

using namespace pgnn;

namespace {
template <class S>
MatrixX<S> random_inputs(int in, Index B, std::uint64_t seed) {
  SplitMix64 r(seed);
  MatrixX<S> X(in, B);
  for (Index i = 0; i < X.size(); ++i) X.data()[i] = S(2 * r.uniform() - 1);
  return X;
}
}  // namespace

TEMPLATE_TEST_CASE("MLP backpropagation matches central finite differences", "[mlp][gradient]", double, float) {
  using S = TestType;
  Mlp<S> net(4, {7, 5});
  net.init_glorot(3);
  // Non-zero biases so every parameter group is exercised.
  SplitMix64 r(11);
  for (Index i = 0; i < net.num_params(); ++i) net.params()(i) += S(0.1 * (2 * r.uniform() - 1));
  const MatrixX<S> X = random_inputs<S>(4, 9, 5);
  const RowVectorX<S> w = random_inputs<S>(1, 9, 6);  // loss = w . y
  typename Mlp<S>::Workspace ws;
  RowVectorX<S> y;
  net.forward(X, y, ws);
  VectorX<S> grad(net.num_params());
  net.backward(X, w, ws, grad);
  // Finite differences in double precision on a double copy of the network.
  Mlp<double> nd(4, {7, 5});
  nd.params() = net.params().template cast<double>();
  const MatrixX<double> Xd = X.template cast<double>();
  const RowVectorX<double> wd = w.template cast<double>();
  double max_rel = 0;
  for (Index i = 0; i < net.num_params(); ++i) {
    const double h = 1e-6;
    Mlp<double> a = nd, b = nd;
    a.params()(i) += h;
    b.params()(i) -= h;
    const double fd = (a.predict(Xd).dot(wd) - b.predict(Xd).dot(wd)) / (2 * h);
    const double err = std::abs(fd - double(grad(i))) / (1.0 + std::abs(fd));
    max_rel = std::max(max_rel, err);
  }
  INFO("max relative gradient error " << max_rel);
  CHECK(max_rel < (std::is_same<S, double>::value ? 1e-8 : 1e-4));
}

TEST_CASE("Glorot initialisation is seeded and bounded", "[mlp]") {
  Mlpd a(4, {30, 30}), b(4, {30, 30}), c(4, {30, 30});
  a.init_glorot(7);
  b.init_glorot(7);
  c.init_glorot(8);
  CHECK(a.params() == b.params());
  CHECK(a.params() != c.params());
  CHECK(a.num_params() == 4 * 30 + 30 + 30 * 30 + 30 + 30);
  const double lim1 = std::sqrt(6.0 / 34.0);
  CHECK(a.W(1).cwiseAbs().maxCoeff() <= lim1);
  CHECK(a.b(1).isZero());
  CHECK(a.W(2).cwiseAbs().maxCoeff() <= std::sqrt(6.0 / 60.0));
}

TEMPLATE_TEST_CASE("Fixed-size, one-sample and batch networks agree to rounding", "[mlp][realtime]", double, float) {
  using S = TestType;
  Mlp<S> net(4, {30, 30});
  net.init_glorot(42);
  SplitMix64 r(1);
  for (Index i = 0; i < net.num_params(); ++i) net.params()(i) += S(0.05 * (2 * r.uniform() - 1));
  FixedMlp<S, 4, 30, 30> fixed(net);
  MlpEvaluator<S> ev(net);
  const MatrixX<S> X = random_inputs<S>(4, 2000, 2);
  const RowVectorX<S> batch = net.predict(X);
  const double tol = std::is_same<S, double>::value ? 1e-12 : 1e-5;
  double abs_ev = 0, abs_fixed = 0, rel = 0, bmax = 0;
  for (Index k = 0; k < X.cols(); ++k) {
    const VectorX<S> x = X.col(k);
    // Batch (matrix-matrix) and one-sample (matrix-vector) products sum in different orders.
    const double b = double(batch(k)), e = double(ev(x.data())), f = double(fixed(x.data()));
    CHECK(e == Approx(b).epsilon(tol).margin(tol));
    CHECK(f == Approx(b).epsilon(tol).margin(tol));
    abs_ev = std::max(abs_ev, std::abs(e - b));
    abs_fixed = std::max(abs_fixed, std::abs(f - b));
    rel = std::max(rel, std::max(std::abs(e - b), std::abs(f - b)) / std::max(std::abs(b), 1e-3));
    bmax = std::max(bmax, std::abs(b));
  }
  // Run with -s to print the measured differences (docs/realtime_and_loaders.md).
  INFO("max |one-sample - batch|: MlpEvaluator " << abs_ev << ", FixedMlp " << abs_fixed << "; max relative " << rel
                                                 << " (max |y| = " << bmax << ")");
  CHECK(std::max(abs_ev, abs_fixed) <= tol * std::max(1.0, bmax));
  Mlp<S> other(4, {30, 20});
  using Fixed = FixedMlp<S, 4, 30, 30>;
  CHECK_THROWS_WITH(Fixed(other), Catch::Contains("architecture mismatch"));
  CHECK(FixedMlp<S, 4, 30, 30>::kNumParams == net.num_params());
}

TEMPLATE_TEST_CASE("set_params compares the architecture, not only the parameter count", "[mlp][realtime]", double, float) {
  using S = TestType;
  Mlp<S> net(4, {30, 30}), wide(4, {185});
  net.init_glorot(1);
  wide.init_glorot(2);
  REQUIRE(wide.num_params() == net.num_params());  // 1,110 each
  FixedMlp<S, 4, 30, 30> fixed(net);
  MlpEvaluator<S> ev(net);
  CHECK_FALSE(FixedMlp<S, 4, 30, 30>::matches(wide));
  CHECK_FALSE(ev.matches(wide));
  const VectorX<S> x = random_inputs<S>(4, 1, 5).col(0);
  const S y = fixed(x.data()), y_ev = ev(x.data());
  CHECK_FALSE(fixed.set_params(wide));
  CHECK_FALSE(ev.set_params(wide));
  CHECK(fixed(x.data()) == y);  // unchanged
  CHECK(ev(x.data()) == y_ev);
  Mlp<S> other(4, {30, 30});
  other.init_glorot(7);
  CHECK(fixed.set_params(other));
  CHECK(ev.set_params(other));
  CHECK(double(fixed(x.data())) == Approx(double(other.predict(x)(0))).epsilon(1e-4).margin(1e-5));
  CHECK(double(ev(x.data())) == Approx(double(other.predict(x)(0))).epsilon(1e-4).margin(1e-5));
}
