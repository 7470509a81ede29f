// PGNN objective J = sum eps^2 + lambda ||U1^T g||^2: gradients of every parameter group
// (network weights and biases, zeta_l, zeta_n, the OP term) against central finite
// differences, and the minibatch estimator's scaling (B = N gives the exact J and gradient).
#include <catch2/catch.hpp>

#include <pgnn/input/physics_guided_input.hpp>
#include <pgnn/models/roll_axis_model.hpp>
#include <pgnn/op/op_regularizer.hpp>
#include <pgnn/train/pgnn_objective.hpp>
#include <pgnn/train/trainer.hpp>

using namespace pgnn;

namespace {
struct Fixture {
  AugmentedModel<RollAxisModeld> model;
  Motion<double> m;
  VectorX<double> u;
  MatrixX<double> T;
  std::vector<Index> idx;
  Mlpd net{4, {6, 5}};
  VectorX<double> zeta0;
  OpBasis<double> basis;

  explicit Fixture(bool effects) {
    model.base.set_phi(0.3);
    if (effects) {
      Effect<double> e;
      e.kind = EffectKind::hysteresis;
      e.p = {0.05, 0, 0};
      model.add_effect(e);
    }
    const Index n = 60;
    m = Motion<double>{VectorX<double>(n), VectorX<double>(n), VectorX<double>(n)};
    u.resize(n);
    for (Index k = 0; k < n; ++k) {
      const double t = 0.05 * double(k);
      m.q(k) = 0.8 * std::sin(t) + 0.1 * std::sin(3.1 * t);
      m.qd(k) = 0.8 * std::cos(t) + 0.31 * std::cos(3.1 * t);
      m.qdd(k) = -0.8 * std::sin(t) - 0.961 * std::sin(3.1 * t);
      u(k) = std::sin(1.7 * t) + 0.3 * std::cos(0.4 * t);
    }
    T = physics_guided_input(m);
    for (Index k = 0; k < n; k += 1)
      if (k % 5 != 0) idx.push_back(k);
    net.init_glorot(5);
    SplitMix64 r(9);
    for (Index i = 0; i < net.num_params(); ++i) net.params()(i) += 0.1 * (2 * r.uniform() - 1);
    zeta0.resize(model.num_params());
    if (effects) zeta0 << 2.0, 0.5, 0.3, 0.2, 0.11, -0.07;
    else zeta0 << 2.0, 0.5, 0.3, 0.11, -0.07;
    const MatrixX<double> X = model.regressor(m, zeta0.tail(2));
    MatrixX<double> Xt(Index(idx.size()), X.cols());
    for (std::size_t k = 0; k < idx.size(); ++k) Xt.row(Index(k)) = X.row(idx[k]);
    basis = OpBasis<double>::from_columns(Xt);
  }
};

double max_fd_error(PgnnObjective<RollAxisModeld>& obj, const VectorX<double>& th, const VectorX<double>& g, Index from,
                    Index to) {
  double worst = 0;
  for (Index i = from; i < to; ++i) {
    const double h = 1e-6 * std::max(1.0, std::abs(th(i)));
    VectorX<double> a = th, b = th;
    a(i) += h;
    b(i) -= h;
    const double fd = (obj.loss(a) - obj.loss(b)) / (2 * h);
    worst = std::max(worst, std::abs(fd - g(i)) / (1.0 + std::abs(fd)));
  }
  return worst;
}
}  // namespace

TEST_CASE("Objective gradient matches finite differences for every parameter group", "[objective][gradient]") {
  double worst[7] = {0, 0, 0, 0, 0, 0, 0};
  for (bool effects : {false, true}) {
    for (double lambda : {0.0, 0.1, 2.0}) {
      Fixture fx(effects);
      VectorX<double> zscale = VectorX<double>::Constant(fx.model.num_params(), 0.7);
      PgnnObjective<RollAxisModeld> obj(fx.model, fx.m, fx.u, fx.T, fx.idx, fx.net, fx.zeta0, zscale, lambda, &fx.basis, true);
      VectorX<double> th = obj.initial_theta(fx.net);
      th.tail(fx.model.num_params()) << VectorX<double>::Constant(fx.model.num_params(), 0.05);
      for (bool exact : {false, true}) {
        obj.refresh_cache(th);
        VectorX<double> g;
        const double J = obj.gradient(th, obj.all_positions(), g, exact);
        CHECK(J == Approx(obj.loss(th)).epsilon(1e-12));
        const Mlpd& net = fx.net;
        const Index w1 = net.weight_offset(1), b1 = net.bias_offset(1), w2 = net.weight_offset(2), b2 = net.bias_offset(2);
        const Index wo = net.output_offset(), nn = net.num_params(), p = fx.model.num_params();
        const double e_w1 = max_fd_error(obj, th, g, w1, b1), e_b1 = max_fd_error(obj, th, g, b1, w2);
        const double e_w2 = max_fd_error(obj, th, g, w2, b2), e_b2 = max_fd_error(obj, th, g, b2, wo);
        const double e_wo = max_fd_error(obj, th, g, wo, nn);
        const double e_zl = max_fd_error(obj, th, g, nn, nn + p - 2), e_zn = max_fd_error(obj, th, g, nn + p - 2, nn + p);
        INFO("effects " << effects << " lambda " << lambda << " exact " << exact << ": W1 " << e_w1 << " b1 " << e_b1 << " W2 "
                        << e_w2 << " b2 " << e_b2 << " w_out " << e_wo << " zeta_l " << e_zl << " zeta_n " << e_zn);
        const double errs[7] = {e_w1, e_b1, e_w2, e_b2, e_wo, e_zl, e_zn};
        for (int i = 0; i < 7; ++i) worst[i] = std::max(worst[i], errs[i]);
        const double tol = 1e-6;
        CHECK(e_w1 < tol);
        CHECK(e_b1 < tol);
        CHECK(e_w2 < tol);
        CHECK(e_b2 < tol);
        CHECK(e_wo < tol);
        CHECK(e_zl < tol);
        CHECK(e_zn < tol);
      }
    }
  }
  WARN("max relative gradient error vs central differences: W1 " << worst[0] << ", b1 " << worst[1] << ", W2 " << worst[2]
                                                                 << ", b2 " << worst[3] << ", w_out " << worst[4] << ", zeta_l "
                                                                 << worst[5] << ", zeta_n " << worst[6]);
}

TEST_CASE("Minibatch estimate scales to J and its mean over a partition is the full gradient of J_LS", "[objective]") {
  Fixture fx(false);
  VectorX<double> zscale = VectorX<double>::Ones(fx.model.num_params());
  PgnnObjective<RollAxisModeld> obj(fx.model, fx.m, fx.u, fx.T, fx.idx, fx.net, fx.zeta0, zscale, 0.0, nullptr, true);
  const VectorX<double> th = obj.initial_theta(fx.net);
  VectorX<double> gfull, gsum = VectorX<double>::Zero(obj.num_params()), gb;
  const double Jfull = obj.gradient(th, obj.all_positions(), gfull);
  // Partition into 4 batches of equal size: the average of the estimates is exact.
  const std::vector<Index> all = obj.all_positions();
  const std::size_t B = all.size() / 4;
  REQUIRE(all.size() % 4 == 0);
  double Jsum = 0;
  for (std::size_t b = 0; b < 4; ++b) {
    std::vector<Index> pos(all.begin() + long(b * B), all.begin() + long((b + 1) * B));
    Jsum += obj.gradient(th, pos, gb);
    gsum += gb;
  }
  CHECK(Jsum / 4 == Approx(Jfull).epsilon(1e-12));
  CHECK((gsum / 4 - gfull).norm() <= 1e-10 * (1 + gfull.norm()));
}

TEST_CASE("Cached OP estimator with B = N equals the exact regularizer gradient", "[objective][op]") {
  Fixture fx(false);
  VectorX<double> zscale = VectorX<double>::Ones(fx.model.num_params());
  PgnnObjective<RollAxisModeld> obj(fx.model, fx.m, fx.u, fx.T, fx.idx, fx.net, fx.zeta0, zscale, 0.1, &fx.basis, true);
  VectorX<double> th = obj.initial_theta(fx.net);
  obj.refresh_cache(th);
  VectorX<double> ge, gc;
  const double Je = obj.gradient(th, obj.all_positions(), ge, true);
  th(0) += 0.01;  // move once so the cache must update from fresh outputs
  obj.gradient(th, obj.all_positions(), gc, false);
  const double Jc = obj.gradient(th, obj.all_positions(), gc, false);
  const double Je2 = obj.gradient(th, obj.all_positions(), ge, true);
  CHECK(Je != Je2);
  CHECK(Jc == Approx(Je2).epsilon(1e-12));
  CHECK((gc - ge).norm() <= 1e-10 * (1 + ge.norm()));
}

TEST_CASE("Cached OP: a refresh gives U1^T g of fresh outputs; the pass-weighted batch correction removes the stale bias",
          "[objective][op]") {
  Fixture fx(false);
  VectorX<double> zscale = VectorX<double>::Ones(fx.model.num_params());
  PgnnObjective<RollAxisModeld> obj(fx.model, fx.m, fx.u, fx.T, fx.idx, fx.net, fx.zeta0, zscale, 0.1, &fx.basis, true);
  const VectorX<double> th0 = obj.initial_theta(fx.net);
  VectorX<double> th1 = th0;
  for (Index i = 0; i < obj.num_net(); ++i) th1(i) += 0.05 * std::sin(1.3 * double(i) + 0.2);  // the network moved
  MatrixX<double> Tt(fx.T.rows(), Index(fx.idx.size()));  // the training columns, in U1's row order
  for (std::size_t k = 0; k < fx.idx.size(); ++k) Tt.col(Index(k)) = fx.T.col(fx.idx[k]);
  auto fresh_s = [&](const VectorX<double>& th) {
    Mlpd net = fx.net;
    net.params() = th.head(obj.num_net());
    return VectorX<double>(fx.basis.U1.transpose() * net.predict(Tt).transpose());
  };
  const VectorX<double> s0 = fresh_s(th0), s1 = fresh_s(th1);
  REQUIRE((s1 - s0).norm() > 1e-2 * s1.norm());
  obj.refresh_cache(th1);
  CHECK((obj.op_cache_coefficients() - s1).norm() <= 1e-12 * (1 + s1.norm()));
  // From a cache of th0 outputs, a first batch of B drawn from the N samples at th1: with weight
  // N/B its s is an unbiased estimate of U1^T g(th1) (the mean over a partition of the samples
  // into batches is exact); the plain cache (weight 1) keeps (1 - B/N) of the stale difference.
  const std::vector<Index> all = obj.all_positions();
  const std::size_t N = all.size(), B = N / 4;
  REQUIRE(N % 4 == 0);
  VectorX<double> mean_w = VectorX<double>::Zero(s1.size()), mean_1 = mean_w, g;
  for (std::size_t b = 0; b < 4; ++b) {
    const std::vector<Index> pos(all.begin() + long(b * B), all.begin() + long((b + 1) * B));
    for (double w : {double(N) / double(B), 1.0}) {
      obj.refresh_cache(th0);
      obj.set_stale_weight(w);
      obj.gradient(th1, pos, g);
      (w == 1.0 ? mean_1 : mean_w) += obj.op_gradient_coefficients() / 4.0;
      // The cache itself holds the batch's fresh outputs and the others' old ones, whatever w.
      Mlpd net = fx.net;
      net.params() = th1.head(obj.num_net());
      const RowVectorX<double> g1 = net.predict(Tt);
      net.params() = th0.head(obj.num_net());
      RowVectorX<double> gc = net.predict(Tt);
      for (Index k : pos) gc(k) = g1(k);
      const VectorX<double> sc = fx.basis.U1.transpose() * gc.transpose();
      CHECK((obj.op_cache_coefficients() - sc).norm() <= 1e-12 * (1 + sc.norm()));
    }
  }
  CHECK((mean_w - s1).norm() <= 1e-12 * (1 + s1.norm()));
  const VectorX<double> biased = s0 + 0.25 * (s1 - s0);
  CHECK((mean_1 - biased).norm() <= 1e-12 * (1 + s1.norm()));
  CHECK((mean_1 - s1).norm() > 0.5 * (s1 - s0).norm());
}

TEST_CASE("Cached OP with the trainer's batch sequence: E[s] = U1^T g(theta) at a plain and at a wrapping batch",
          "[objective][op]") {
  // N = 48 training samples, B = 20: batches 1 and 2 are plain draws (R = 48, 28), batch 3 wraps
  // (the old pass's last 8 and 12 of the 40 others in a new pass). Cache refreshed at th0, batches
  // 1-2 at th1, batch 3 at th2: with the pass weights (detail::pass_stale_weight) the mean of the
  // gradient's s over many shuffles is U1^T g at th1 (batch 2) and at th2 (batch 3), as documented.
  Fixture fx(false);
  VectorX<double> zscale = VectorX<double>::Ones(fx.model.num_params());
  PgnnObjective<RollAxisModeld> obj(fx.model, fx.m, fx.u, fx.T, fx.idx, fx.net, fx.zeta0, zscale, 0.1, &fx.basis, true);
  const Index N = obj.samples(), B = 20;
  REQUIRE(N == 48);
  const VectorX<double> th0 = obj.initial_theta(fx.net);
  VectorX<double> th1 = th0, th2 = th0;
  for (Index i = 0; i < obj.num_net(); ++i) {
    th1(i) += 0.05 * std::sin(1.3 * double(i) + 0.2);
    th2(i) += 0.1 * std::cos(0.7 * double(i));
  }
  MatrixX<double> Tt(fx.T.rows(), N);
  for (Index k = 0; k < N; ++k) Tt.col(k) = fx.T.col(fx.idx[std::size_t(k)]);
  auto fresh_s = [&](const VectorX<double>& th) {
    Mlpd net = fx.net;
    net.params() = th.head(obj.num_net());
    return VectorX<double>(fx.basis.U1.transpose() * net.predict(Tt).transpose());
  };
  const VectorX<double> s1 = fresh_s(th1), s2 = fresh_s(th2);
  const int runs = 3000;
  const Index r = s1.size();
  VectorX<double> sum2 = VectorX<double>::Zero(r), sq2 = sum2, sum3 = sum2, sq3 = sum2, g;
  for (int seed = 1; seed <= runs; ++seed) {
    obj.refresh_cache(th0);
    BatchSampler sampler(N, B, std::uint64_t(seed));
    for (int t = 1; t <= 3; ++t) {
      const std::vector<Index>& batch = sampler.next();
      const detail::StaleWeight w = detail::pass_stale_weight(sampler, N, B);
      CHECK(w.from == (t == 3 ? 8 : 0));
      obj.set_stale_weight(w.weight, w.from);
      obj.gradient(t == 3 ? th2 : th1, batch, g);
      const VectorX<double>& s = obj.op_gradient_coefficients();
      if (t == 2) {
        sum2 += s;
        sq2 += s.cwiseAbs2();
      } else if (t == 3) {
        sum3 += s;
        sq3 += s.cwiseAbs2();
      }
    }
  }
  auto check_mean = [&](const VectorX<double>& sum, const VectorX<double>& sq, const VectorX<double>& exact) {
    const VectorX<double> mean = sum / runs;
    for (Index i = 0; i < r; ++i) {
      const double sd = std::sqrt(std::max(0.0, sq(i) / runs - mean(i) * mean(i)));
      INFO("component " << i << ": mean " << mean(i) << ", exact " << exact(i) << ", sd " << sd);
      CHECK(std::abs(mean(i) - exact(i)) <= 5 * sd / std::sqrt(double(runs)) + 1e-12 * (1 + exact.norm()));
    }
  };
  check_mean(sum2, sq2, s1);
  check_mean(sum3, sq3, s2);
}
