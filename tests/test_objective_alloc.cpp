// A minibatch step of the PGNN objective (PgnnObjective::gradient) allocates nothing once its work
// buffers have their sizes: plain least squares and the cached OP estimator, with and without
// training zeta. Counted with Eigen's run-time malloc check and a replaced operator new.

// Eigen allocates with malloc, not operator new: make its run-time malloc check count, also in
// Release builds (eigen_assert is otherwise compiled out). This file asserts nothing else of Eigen.
#include <atomic>
namespace {
std::atomic<long> g_eigen_mallocs{0};
}
#define EIGEN_RUNTIME_NO_MALLOC
#define eigen_assert(x) ((x) ? (void)0 : (void)++g_eigen_mallocs)
#include <pgnn/input/physics_guided_input.hpp>
#include <pgnn/models/roll_axis_model.hpp>
#include <pgnn/op/op_regularizer.hpp>
#include <pgnn/train/pgnn_objective.hpp>

#include <catch2/catch.hpp>

#include <cmath>
#include <cstdlib>
#include <new>
#include <vector>

namespace {
std::atomic<long> g_news{0};
}
void* operator new(std::size_t n) {
  ++g_news;
  if (void* p = std::malloc(n == 0 ? 1 : n)) return p;
  throw std::bad_alloc();
}
void* operator new(std::size_t n, const std::nothrow_t&) noexcept {
  ++g_news;
  return std::malloc(n == 0 ? 1 : n);
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete(void* p, const std::nothrow_t&) noexcept { std::free(p); }

using namespace pgnn;

TEMPLATE_TEST_CASE("A minibatch gradient step allocates nothing after the first", "[objective][realtime]", float, double) {
  using S = TestType;
  AugmentedModel<RollAxisModel<S>> model;
  model.base.set_phi(S(0.3));
  const Index n = 400;
  Motion<S> m{VectorX<S>(n), VectorX<S>(n), VectorX<S>(n)};
  VectorX<S> u(n);
  for (Index k = 0; k < n; ++k) {
    const double t = 0.02 * double(k);
    m.q(k) = S(0.8 * std::sin(t));
    m.qd(k) = S(0.8 * std::cos(t));
    m.qdd(k) = S(-0.8 * std::sin(t));
    u(k) = S(std::sin(1.7 * t));
  }
  const MatrixX<S> T = physics_guided_input(m);
  std::vector<Index> idx;
  for (Index k = 0; k < n; ++k) idx.push_back(k);
  Mlp<S> net(4, {8, 8});
  net.init_glorot(3);
  VectorX<S> zeta0(model.num_params()), zscale = VectorX<S>::Ones(model.num_params());
  zeta0 << S(2), S(0.5), S(0.3), S(0.11), S(-0.07);
  const OpBasis<S> basis = OpBasis<S>::from_columns(model.regressor(m, zeta0.tail(2)));
  const S lambda = GENERATE(S(0), S(0.1));
  const bool train_zeta = GENERATE(false, true);
  PgnnObjective<RollAxisModel<S>> obj(model, m, u, T, idx, net, zeta0, zscale, lambda, &basis, train_zeta);
  VectorX<S> th = obj.initial_theta(net), grad;
  std::vector<Index> pos;
  for (Index b = 0; b < 32; ++b) pos.push_back((7 * b) % n);
  obj.set_stale_weight(S(2.5));  // the stale correction of the cached OP estimator, as train_pgnn sets it
  obj.gradient(th, pos, grad);   // sizes the work buffers (and, with OP, the output cache)
  const long news = g_news.load();
  Eigen::internal::set_is_malloc_allowed(false);
  S J = S(0);
  for (int step = 0; step < 20; ++step) {
    for (auto& p : pos) p = (p + 13) % n;
    J += obj.gradient(th, pos, grad);
    th -= S(1e-6) * grad;
  }
  Eigen::internal::set_is_malloc_allowed(true);
  const long step_news = g_news.load() - news, step_mallocs = g_eigen_mallocs.load();  // before Catch allocates
  CAPTURE(lambda, train_zeta);
  CHECK(std::isfinite(double(J)));
  CHECK(step_mallocs == 0);
  CHECK(step_news == 0);
}
