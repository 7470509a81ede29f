#pragma once
// Trains a PGNN feedforward: Adam on shuffled minibatches of J = J_LS + lambda R, network and
// physical parameters jointly, with early stopping on the validation J_LS.
//
//  - The physical parameters start at zeta (normally the best physical fit) and are trained in
//    scaled coordinates zeta = zeta0 + zscale .* delta, zscale_i = rms(u) / rms(d f_M / d zeta_i),
//    so one unit of delta moves f_M by about rms(u) for every parameter alike.
//  - Steps in delta are projected off the free directions of the physical model (its
//    identifiability null space at zeta0 over the training data): zeta never drifts along a
//    direction the data cannot identify. Fixed parameters do not move; non-negative ones stay >= 0.
//  - Early stopping: every eval_interval iterations (default: one epoch) the validation loss
//    (mean squared eps on the validation samples) is computed; training stops after `patience`
//    evaluations without improvement and the best parameters are restored. Evaluations before
//    min_iterations (warm-up, default 0) do not count towards patience.
//  - The OP term uses, by default, the cached estimator of PgnnObjective with the pass-weighted
//    correction of its stale cache (TrainOptions::op_correction): O(B r) per step, and the part of
//    f_C inside span(U1) after training matches the exact term's (op_exact, O(N) per step).
//  - A non-finite loss or gradient stops training, restores the best parameters and says so.
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include "../feedforward/pgnn_feedforward.hpp"
#include "../fit/identifiability.hpp"
#include "../nn/random.hpp"
#include "adam.hpp"
#include "pgnn_objective.hpp"
#include "split.hpp"

namespace pgnn {

enum class OpStaleCorrection { none, sample, pass };

template <class S>
struct TrainOptions {
  S lambda = S(0.1);                     // OP weight; 0: default PGNN
  OpSubspace subspace = OpSubspace::regressor;
  bool op_exact = false;                 // recompute the OP term over all samples each step
  // Cached OP estimator (op_exact = false): s = U1^T g from a per-sample cache of network outputs,
  // the batch's entries renewed each step, so the others are up to a pass over the data old. How
  // the staleness enters the gradient's s, with d = U1[batch,:]^T (g_batch - cache_batch):
  //  pass (default): s_cache + (R/B - 1) d, R the samples not yet drawn in the current pass of the
  //         shuffle: the batch is a uniform draw from them and their entries are all older than
  //         the batch's, so this estimates U1^T g over them without bias. Matches the exact term.
  //  sample: s_cache + (N/B - 1) d (SAGA-like; over-extrapolates late in a pass);
  //  none:  s_cache as it is (biased towards the old outputs: ~9x more of f_C inside span(U1) on
  //         the 50k roll-axis benchmark even with a refresh every epoch).
  OpStaleCorrection op_correction = OpStaleCorrection::pass;
  // Exact refresh of the OP cache (one forward pass over all N samples) besides the one at the
  // start: every op_refresh_interval iterations if > 0; at every validation evaluation if < 0;
  // 0 (default): never (with `pass` it changes nothing measurable).
  long op_refresh_interval = 0;
  AdamOptions<S> adam{};
  Index batch_size = 256;
  long max_iterations = 100000;
  long eval_interval = 0;                // 0: one epoch of the training samples
  int patience = 5;                      // evaluations without improvement
  // Warm-up: evaluations before this iteration still record the best parameters but do not count
  // towards `patience`, so an early plateau of the validation loss cannot stop training. 0 (the
  // default): early stopping counts from the first evaluation.
  long min_iterations = 0;
  std::uint64_t seed = 1;
  std::vector<int> hidden{30, 30};
  bool train_zeta = true;
  std::vector<int> fixed_zeta;           // indices of zeta held fixed
  bool nonnegative = true;
  // Checked every iteration (e.g. set by a SIGINT handler): stop as "interrupted", keep the best.
  const std::atomic<bool>* stop_flag = nullptr;
};

struct ProgressInfo {
  long iteration = 0, max_iterations = 0;
  double train_loss = 0, val_loss = 0, best_val = 0, elapsed_s = 0;
  bool improved = false;
};

struct TrainResult {
  long iterations = 0, best_iteration = 0;
  double best_val = 0, elapsed_s = 0;
  std::string stop_reason;  // early_stop | max_iterations | interrupted | diverged: ...
  std::vector<ProgressInfo> history;
  int op_rank = 0;
};

// Return false to stop training (e.g. on SIGINT); the best parameters are kept.
using ProgressCallback = std::function<bool(const ProgressInfo&)>;

template <class Base>
TrainResult train_pgnn(PgnnFeedforward<Base>& ff, const Motion<typename Base::Scalar>& m,
                       const VectorX<typename Base::Scalar>& u, const Split& split,
                       const TrainOptions<typename Base::Scalar>& opt, const ProgressCallback& callback = {}) {
  using S = typename Base::Scalar;
  using Clock = std::chrono::steady_clock;
  const auto t0 = Clock::now();
  const int p = ff.model.num_params();
  if (ff.zeta.size() != p) PGNN_THROW("train_pgnn: zeta has " + std::to_string(ff.zeta.size()) + " entries, the model needs " + std::to_string(p));
  if (u.size() != m.size()) PGNN_THROW("train_pgnn: input and motion have different lengths");
  if (opt.batch_size < 1) PGNN_THROW("train_pgnn: batch size must be at least 1");
  if (opt.patience < 1) PGNN_THROW("train_pgnn: patience must be at least 1");
  if (opt.min_iterations < 0) PGNN_THROW("train_pgnn: min_iterations must be >= 0");
  if (!(opt.lambda >= S(0))) PGNN_THROW("train_pgnn: lambda must be >= 0");
  if (split.train.size() < 2) PGNN_THROW("train_pgnn: too few training samples");

  // Input statistics from the training samples; T over the whole record in time order (relay).
  const MatrixX<S> Traw = physics_guided_input(m);
  MatrixX<S> Ttr(Traw.rows(), Index(split.train.size()));
  for (std::size_t k = 0; k < split.train.size(); ++k) Ttr.col(Index(k)) = Traw.col(split.train[k]);
  ff.standardizer = Standardizer<S>::fit(Ttr);
  const MatrixX<S> T = ff.standardizer.apply(Traw);
  ff.net = Mlp<S>(kPhysicsGuidedInputs, opt.hidden);
  ff.net.init_glorot(opt.seed);
  ff.lambda = opt.lambda;
  ff.subspace = opt.subspace;
  ff.envelope = Envelope<S>::of(m, split.train);

  // Physical part on the training samples: scales, free directions, OP basis.
  const VectorX<S> zeta0 = ff.zeta;
  // The Jacobian must see the effect states of the time-ordered record: take its training rows.
  const MatrixX<S> Jall = ff.model.jacobian(m, zeta0);
  MatrixX<S> J(Index(split.train.size()), p);
  for (std::size_t k = 0; k < split.train.size(); ++k) J.row(Index(k)) = Jall.row(split.train[k]);
  S urms = std::sqrt(u.squaredNorm() / S(u.size()));
  if (!(urms > S(0))) urms = S(1);
  VectorX<S> zscale(p);
  for (int i = 0; i < p; ++i) {
    const S c = std::sqrt(J.col(i).squaredNorm() / S(J.rows()));
    zscale(i) = c > S(0) ? urms / c : S(0);  // an unexcited parameter does not move
  }
  std::vector<bool> fixed(std::size_t(p), false);
  for (int i : opt.fixed_zeta) {
    if (i < 0 || i >= p) PGNN_THROW("train_pgnn: fixed parameter index out of range");
    fixed[std::size_t(i)] = true;
  }
  const Identifiability<S> ident = analyze_identifiability<S>(J, ff.model.parameter_names(), fixed);
  MatrixX<S> nullD;  // free directions in delta coordinates, orthonormal
  if (ident.nullity() > 0) {
    nullD = ident.null_space;
    for (int i = 0; i < p; ++i) nullD.row(i) *= zscale(i) > S(0) ? S(1) / zscale(i) : S(0);
    Eigen::HouseholderQR<MatrixX<S>> qr(nullD);
    MatrixX<S> Q = MatrixX<S>::Identity(p, nullD.cols());
    Q.applyOnTheLeft(qr.householderQ());
    nullD = Q;
  }
  OpBasis<S> basis;
  if (opt.lambda > S(0)) {
    if (opt.subspace == OpSubspace::regressor) {
      const MatrixX<S> Xall = ff.model.regressor(m, zeta0.tail(ff.model.num_nonlinear()));
      MatrixX<S> X(Index(split.train.size()), Xall.cols());
      for (std::size_t k = 0; k < split.train.size(); ++k) X.row(Index(k)) = Xall.row(split.train[k]);
      basis = OpBasis<S>::from_columns(X);
    } else {
      basis = OpBasis<S>::from_columns(J);
    }
  }

  PgnnObjective<Base> obj(ff.model, m, u, T, split.train, ff.net, zeta0, zscale, opt.lambda, opt.lambda > S(0) ? &basis : nullptr,
                          opt.train_zeta);
  VectorX<S> theta = obj.initial_theta(ff.net), best = theta;
  Adam<S> adam(theta.size(), opt.adam);

  // Validation data.
  const Index nv = Index(split.validation.size());
  MatrixX<S> Tv(T.rows(), nv);
  VectorX<S> uv(nv);
  for (Index k = 0; k < nv; ++k) {
    Tv.col(k) = T.col(split.validation[std::size_t(k)]);
    uv(k) = u(split.validation[std::size_t(k)]);
  }
  Motion<S> mv{VectorX<S>(nv), VectorX<S>(nv), VectorX<S>(nv)};
  for (Index k = 0; k < nv; ++k) {
    mv.q(k) = m.q(split.validation[std::size_t(k)]);
    mv.qd(k) = m.qd(split.validation[std::size_t(k)]);
    mv.qdd(k) = m.qdd(split.validation[std::size_t(k)]);
  }
  const MatrixX<S> Eall = ff.model.effect_columns(m);
  MatrixX<S> Evv(nv, Eall.cols());
  for (Index k = 0; k < nv; ++k) Evv.row(k) = Eall.row(split.validation[std::size_t(k)]);
  Mlp<S> vnet = ff.net;
  auto val_loss = [&](const VectorX<S>& th) -> double {
    if (nv == 0) return 0.0;
    vnet.params() = th.head(obj.num_net());
    const VectorX<S> z = obj.zeta_of(th);
    const int nl = ff.model.num_linear();
    VectorX<S> fM(nv);
    const typename Base::NonlinearVec zn = z.tail(Base::kNonlinear);
    const Eigen::Matrix<S, Base::kLinear, 1> zb = z.template head<Base::kLinear>();
    const VectorX<S> ze = z.segment(Base::kLinear, nl - Base::kLinear);
    for (Index k = 0; k < nv; ++k) fM(k) = ff.model.base.row(mv.q(k), mv.qd(k), mv.qdd(k), zn).dot(zb) + Evv.row(k).dot(ze);
    const RowVectorX<S> g = vnet.empty() ? RowVectorX<S>::Zero(nv) : vnet.predict(Tv);
    return static_cast<double>((uv - fM - g.transpose()).squaredNorm() / S(nv));
  };

  const Index ntr = obj.samples();
  const Index B = std::min<Index>(opt.batch_size, ntr);
  const long epoch = long((ntr + B - 1) / B);
  const long interval = opt.eval_interval > 0 ? opt.eval_interval : epoch;
  SplitMix64 rng(opt.seed ^ 0x5DEECE66Dull);
  std::vector<Index> perm = obj.all_positions();
  std::size_t cursor = perm.size();
  std::vector<Index> batch(static_cast<std::size_t>(B));
  VectorX<S> grad;
  TrainResult res;
  res.op_rank = basis.rank;
  double best_val = val_loss(theta);
  res.best_val = best_val;
  int bad = 0;
  double train_acc = 0;
  long train_cnt = 0;
  res.stop_reason = "max_iterations";
  obj.refresh_cache(theta);
  const double explode = 1e6 * (static_cast<double>(u.squaredNorm()) / double(u.size()) + 1e-300);
  long it = 0;
  for (it = 1; it <= opt.max_iterations; ++it) {
    for (Index b = 0; b < B; ++b) {
      if (cursor >= perm.size()) {
        rng.shuffle(perm);
        cursor = 0;
      }
      batch[std::size_t(b)] = perm[cursor++];
    }
    if (opt.stop_flag && opt.stop_flag->load(std::memory_order_relaxed)) {
      res.stop_reason = "interrupted";
      if (nv > 0 && val_loss(theta) < best_val) {  // keep the progress since the last evaluation
        best_val = val_loss(theta);
        best = theta;
        res.best_iteration = it - 1;
      }
      break;
    }
    if (opt.lambda > S(0) && !opt.op_exact && opt.op_correction != OpStaleCorrection::none) {
      // R: the samples of the current pass not drawn before this batch (a batch that wraps into a
      // new pass counts the whole of the old pass's remainder and the new pass).
      const Index R = opt.op_correction == OpStaleCorrection::sample ? ntr : std::max<Index>(B, Index(perm.size()) - Index(cursor) + B);
      obj.set_stale_weight(S(std::min<Index>(R, ntr)) / S(B));
    }
    const S Jb = obj.gradient(theta, batch, grad, opt.op_exact);
    // A loss a million times that of predicting zero has exploded, even while still finite.
    if (!std::isfinite(static_cast<double>(Jb)) || !grad.allFinite() || static_cast<double>(Jb) / double(ntr) > explode) {
      res.stop_reason = "diverged: " + std::string(std::isfinite(static_cast<double>(Jb)) ? "exploding" : "non-finite") +
                        " loss at iteration " + std::to_string(it) +
                        "; the best parameters were restored. Lower the learning rate or check the data scaling.";
      break;
    }
    VectorX<S> step = adam.step(grad);
    if (opt.train_zeta) {
      auto sd = step.tail(p);
      if (nullD.cols() > 0) sd -= nullD * (nullD.transpose() * sd);
      for (int i = 0; i < p; ++i)
        if (fixed[std::size_t(i)]) sd(i) = S(0);
    }
    theta += step;
    if (opt.train_zeta && opt.nonnegative) {
      for (int i = 0; i < p; ++i) {
        if (!ff.model.nonnegative(i) || !(zscale(i) > S(0))) continue;
        const S lo = -zeta0(i) / zscale(i);
        if (theta(obj.num_net() + i) < lo) theta(obj.num_net() + i) = lo;
      }
    }
    if (opt.op_refresh_interval > 0 && it % opt.op_refresh_interval == 0) obj.refresh_cache(theta);
    train_acc += static_cast<double>(Jb) / double(ntr);
    ++train_cnt;
    if (it % interval == 0 || it == opt.max_iterations) {
      const double v = val_loss(theta);
      ProgressInfo pi;
      pi.iteration = it;
      pi.max_iterations = opt.max_iterations;
      pi.train_loss = train_acc / double(train_cnt);
      pi.val_loss = v;
      train_acc = 0;
      train_cnt = 0;
      if (!std::isfinite(v)) {
        res.stop_reason = "diverged: non-finite validation loss at iteration " + std::to_string(it) +
                          "; the best parameters were restored. Lower the learning rate.";
        break;
      }
      pi.improved = v < best_val;
      if (pi.improved) {
        best_val = v;
        best = theta;
        res.best_iteration = it;
        bad = 0;
      } else if (it > opt.min_iterations) {
        ++bad;
      }
      pi.best_val = best_val;
      pi.elapsed_s = std::chrono::duration<double>(Clock::now() - t0).count();
      res.history.push_back(pi);
      if (opt.op_refresh_interval < 0) obj.refresh_cache(theta);  // drop staleness of the OP cache
      if (callback && !callback(pi)) {
        res.stop_reason = "interrupted";
        break;
      }
      if (nv > 0 && bad >= opt.patience) {
        res.stop_reason = "early_stop";
        break;
      }
    }
  }
  res.iterations = std::min(it, opt.max_iterations);
  if (nv == 0) best = theta;  // no validation data: keep the last parameters
  ff.net.params() = best.head(obj.num_net());
  ff.zeta = obj.zeta_of(best);
  res.best_val = best_val;
  res.elapsed_s = std::chrono::duration<double>(Clock::now() - t0).count();
  ff.method = opt.lambda > S(0) ? "pgnn-op" : "pgnn-ls";
  return res;
}

}  // namespace pgnn
