// OP regularizer invariants: U1^T U1 = I, U1 spans X, R = 0 on the complement, R = ||g||^2 in
// the span, the rank tolerance acts after column normalisation.
#include <catch2/catch.hpp>

#include <pgnn/nn/random.hpp>
#include <pgnn/op/op_regularizer.hpp>

using namespace pgnn;

namespace {
template <class S>
MatrixX<S> random_matrix(Index r, Index c, std::uint64_t seed) {
  SplitMix64 g(seed);
  MatrixX<S> M(r, c);
  for (Index i = 0; i < M.size(); ++i) M.data()[i] = S(g.normal());
  return M;
}
}  // namespace

TEMPLATE_TEST_CASE("OP basis is orthonormal and spans the physical columns", "[op]", double, float) {
  using S = TestType;
  const double tol = std::is_same<S, double>::value ? 1e-10 : 1e-4;
  MatrixX<S> X = random_matrix<S>(500, 3, 1);
  X.col(0) *= S(1000);  // very different column scales
  X.col(2) *= S(1e-3);
  const auto b = OpBasis<S>::from_columns(X);
  REQUIRE(b.rank == 3);
  REQUIRE(b.U1.rows() == 500);
  CHECK((b.U1.transpose() * b.U1 - MatrixX<S>::Identity(3, 3)).norm() < tol);
  // Every column of X is reproduced by its projection onto U1.
  for (Index j = 0; j < 3; ++j) {
    const VectorX<S> x = X.col(j);
    const VectorX<S> p = b.U1 * (b.U1.transpose() * x);
    CHECK(double((p - x).norm() / x.norm()) < tol);
  }
  // g in the orthogonal complement: R = 0. g in the span: R = ||g||^2.
  VectorX<S> g = random_matrix<S>(500, 1, 2);
  g -= b.U1 * (b.U1.transpose() * g);
  CHECK(double(b.penalty(g)) < tol * double(g.squaredNorm()));
  const VectorX<S> h = X * random_matrix<S>(3, 1, 3);
  CHECK(double(b.penalty(h)) == Approx(double(h.squaredNorm())).epsilon(tol));
  CHECK(double(b.fraction_inside(h)) == Approx(1.0).epsilon(tol));
  // Gradient of R against finite differences along a random direction.
  if (std::is_same<S, double>::value) {
    const VectorX<S> gg = random_matrix<S>(500, 1, 4), d = random_matrix<S>(500, 1, 5);
    const S e = S(1e-6);
    const S fd = (b.penalty(gg + e * d) - b.penalty(gg - e * d)) / (S(2) * e);
    CHECK(double(b.penalty_gradient(gg).dot(d)) == Approx(double(fd)).epsilon(1e-7));
  }
}

TEST_CASE("OP rank tolerance drops dependent and zero columns after normalisation", "[op]") {
  MatrixX<double> X = random_matrix<double>(300, 4, 7);
  X.col(2) = 3.0 * X.col(0) - 1e6 * X.col(1);  // dependent, on another scale
  X.col(3).setZero();
  const auto b = OpBasis<double>::from_columns(X);
  CHECK(b.rank == 2);
  CHECK(b.U1.cols() == 2);
  CHECK(b.singular_values(2) < b.rtol * b.singular_values(0));
  // A column tiny in absolute terms still counts once normalised.
  MatrixX<double> Y = random_matrix<double>(300, 2, 8);
  Y.col(1) *= 1e-12;
  CHECK(OpBasis<double>::from_columns(Y).rank == 2);
  CHECK_THROWS_WITH(OpBasis<double>::from_columns(MatrixX<double>::Ones(2, 3)), Catch::Contains("at least as many samples"));
}
