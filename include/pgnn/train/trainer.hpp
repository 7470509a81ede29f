#pragma once
// Trains a PGNN feedforward: Adam on shuffled minibatches of J = J_LS + lambda R, network and
// physical parameters jointly, with early stopping on the validation J_LS.
//
//  - Start: the network's output layer is zero, so f_C = 0 and the PGNN equals the physical model
//    at iteration 0 (its validation loss is TrainResult::physical_val).
//  - The physical parameters start at zeta (normally the best physical fit) and are trained in
//    scaled coordinates zeta = zeta0 + zscale .* delta, zscale_i = rms(u) / rms(d f_M / d zeta_i)
//    over the training samples, so one unit of delta moves f_M by about rms(u) for every parameter.
//    A parameter the training samples do not excite has zscale 0 and does not move.
//  - Steps in delta are projected off the free directions of the physical model (its
//    identifiability null space at zeta0 over the training data): zeta never drifts along a
//    direction the data cannot identify. Fixed parameters do not move; non-negative ones stay >= 0.
//  - Early stopping: every eval_interval iterations the validation loss (mean squared eps on the
//    validation samples) is computed; training stops after `patience` evaluations without
//    improvement past the warm-up (min_iterations) and the best parameters are restored.
//  - keep_physical: a network that does not beat the physical model on the validation samples by
//    physical_margin is dropped (the result is the starting physical model).
//  - The starting zeta is kept as ff.zeta_physical: where the network is faded out (outside the
//    training envelope) the feedforward is that physical fit, not f_M with the trained zeta.
//  - Weight decay (decoupled, AdamW-style) shrinks the network's weights, not its biases nor zeta.
//  - The OP term uses, by default, the cached estimator of PgnnObjective with the pass-weighted
//    correction of its stale cache (TrainOptions::op_correction): O(B r) per step; op_exact
//    recomputes it over all N training samples each step.
//  - A non-finite or exploding loss or gradient stops training, restores the best parameters and
//    says so.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include <Eigen/SVD>

#include "../feedforward/pgnn_feedforward.hpp"
#include "../fit/identifiability.hpp"
#include "../rows.hpp"
#include "adam.hpp"
#include "batch_sampler.hpp"
#include "pgnn_objective.hpp"
#include "split.hpp"

namespace pgnn {

enum class OpStaleCorrection { none, sample, pass };

enum class StopReason { max_iterations, early_stop, interrupted, diverged };

inline const char* to_string(StopReason r) noexcept {
  switch (r) {
    case StopReason::max_iterations:
      return "max_iterations";
    case StopReason::early_stop:
      return "early_stop";
    case StopReason::interrupted:
      return "interrupted";
    case StopReason::diverged:
      return "diverged";
  }
  return "unknown";
}

template <class S>
struct TrainOptions {
  S lambda = S(0.1);  // OP weight; 0: default PGNN
  OpSubspace subspace = OpSubspace::regressor;
  bool op_exact = false;  // recompute the OP term over all samples each step
  // Cached OP estimator (op_exact = false): s = U1^T g from a per-sample cache of network outputs,
  // the batch's entries renewed each step, the others as old as their last draw. How the batch's
  // staleness d = U1[batch,:]^T (g_batch - cache_batch) enters the gradient's s:
  //  pass (default): s_cache + (R/B - 1) d, R the samples of the current pass not yet drawn before
  //         this batch (N for a batch that wraps into a new pass). See PgnnObjective for what this
  //         estimates exactly.
  //  sample: s_cache + (N/B - 1) d (SAGA-like; over-extrapolates late in a pass);
  //  none:  s_cache as it is (biased towards the old outputs).
  OpStaleCorrection op_correction = OpStaleCorrection::pass;
  // Exact refresh of the OP cache (one forward pass over all N samples) besides the one at the
  // start: every op_refresh_interval iterations if > 0; at every validation evaluation if < 0;
  // 0 (default): never.
  long op_refresh_interval = 0;
  AdamOptions<S> adam{};
  // Decoupled weight decay (AdamW): every step, the network's weights (not biases, not zeta) are
  // multiplied by 1 - learning_rate * weight_decay. 0: off. See docs/training.md for the choice.
  S weight_decay = S(0);
  Index batch_size = 256;
  long max_iterations = 100000;
  // Iterations between validation evaluations. 0 (default): automatic, max(one epoch, 100), so a
  // small record (an epoch of a few iterations) is not judged on a handful of steps.
  long eval_interval = 0;
  int patience = 5;  // evaluations without improvement
  // Warm-up: evaluations up to this iteration still record the best parameters but do not count
  // towards `patience`. 0 (default): automatic, max(2000, 10 eval intervals).
  long min_iterations = 0;
  // Keep the physical model when the network does not beat it on the validation samples: the
  // best validation loss must be below (1 - physical_margin) * physical_val. The 5 % margin is
  // several times what training gains on data with nothing to learn (physical model + white
  // noise, tests/test_training.cpp); see docs/training.md.
  bool keep_physical = true;
  double physical_margin = 0.05;
  std::uint64_t seed = 1;
  std::vector<int> hidden{30, 30};
  bool train_zeta = true;
  std::vector<int> fixed_zeta;  // indices of zeta held fixed
  bool nonnegative = true;
  // Checked every iteration (e.g. set by a SIGINT handler): stop as interrupted, keep the best.
  const std::atomic<bool>* stop_flag = nullptr;
};

struct ProgressInfo {
  long iteration = 0, max_iterations = 0;
  double train_loss = 0, val_loss = 0, best_val = 0, elapsed_s = 0;
  bool improved = false;
};

struct TrainResult {
  long iterations = 0;      // iterations run
  long best_iteration = 0;  // 0: the starting point (the physical model) was best
  double best_val = 0;      // best validation loss (mean squared error)
  double physical_val = 0;  // validation loss of the starting physical model (f_C = 0)
  double elapsed_s = 0;
  long eval_interval = 0, min_iterations = 0;  // the values used (automatic ones resolved)
  StopReason stop = StopReason::max_iterations;
  std::string message;  // plain text: why training stopped, what was kept
  bool network_dropped = false;
  std::vector<ProgressInfo> history;
  int op_rank = 0;
};

// Return false to stop training (e.g. on SIGINT); the best parameters are kept.
using ProgressCallback = std::function<bool(const ProgressInfo&)>;

namespace detail {

// The automatic evaluation interval and warm-up (TrainOptions::eval_interval, min_iterations).
struct Schedule {
  long eval_interval = 0, min_iterations = 0;
};
inline Schedule training_schedule(Index train_samples, Index batch, long eval_interval, long min_iterations) {
  const long epoch = long((train_samples + batch - 1) / batch);
  Schedule s;
  s.eval_interval = eval_interval > 0 ? eval_interval : std::max(epoch, 100L);
  s.min_iterations = min_iterations > 0 ? min_iterations : std::max(2000L, 10 * s.eval_interval);
  return s;
}

// Orthonormal basis of the free directions in delta coordinates (delta_i = dzeta_i / zscale_i).
// Coordinates with zscale 0 never move, so they are dropped before orthonormalising; a free
// direction that lives only on them vanishes instead of becoming an arbitrary direction that
// would block an identifiable one.
template <class S>
MatrixX<S> free_directions(const Identifiability<S>& ident, const VectorX<S>& zscale) {
  const Index p = zscale.size();
  if (ident.nullity() == 0) return MatrixX<S>(p, 0);
  // In parameter units the null space is orthonormal: drop the unexcited rows and keep the part
  // of the span that is left (singular values near 0 mark directions that lived on them only).
  MatrixX<S> D = ident.null_space;
  for (Index i = 0; i < p; ++i)
    if (!(zscale(i) > S(0))) D.row(i).setZero();
  Eigen::JacobiSVD<MatrixX<S>> keep(D, Eigen::ComputeThinU);
  Index r = 0;
  while (r < keep.singularValues().size() && keep.singularValues()(r) > default_rank_tolerance<S>()) ++r;
  if (r == 0) return MatrixX<S>(p, 0);
  MatrixX<S> P = keep.matrixU().leftCols(r);
  for (Index i = 0; i < p; ++i)
    if (zscale(i) > S(0)) P.row(i) /= zscale(i);
  Eigen::JacobiSVD<MatrixX<S>> orth(P, Eigen::ComputeThinU);  // orthonormal in delta units
  return orth.matrixU().leftCols(r);
}

// The stale weight of the cached OP estimator for the sampler's last batch (`pass` correction):
// the batch is a uniform draw from the R samples of the pass not drawn before it (weight R / B);
// a batch that wraps holds the whole remainder R < B of the old pass (weight 1) followed by a
// uniform draw of B - R of the N - R other samples in the new pass (weight (N - R) / (B - R)).
struct StaleWeight {
  double weight = 1;
  Index from = 0;
};
inline StaleWeight pass_stale_weight(const BatchSampler& s, Index N, Index B) {
  const Index R = s.remaining_before();
  if (R >= B) return {double(R) / double(B), 0};
  return {double(N - R) / double(B - R), R};
}

// Step 1: input checks (what fit_physical checks, and the split's indices).
template <class Base>
void check_training_inputs(const PgnnFeedforward<Base>& ff, const Motion<typename Base::Scalar>& m,
                           const VectorX<typename Base::Scalar>& u, const Split& split,
                           const TrainOptions<typename Base::Scalar>& opt) {
  using S = typename Base::Scalar;
  const int p = ff.model.num_params();
  if (ff.zeta.size() != p)
    PGNN_THROW("train_pgnn: zeta has " + std::to_string(ff.zeta.size()) + " entries, the model needs " + std::to_string(p));
  if (!ff.zeta.allFinite()) PGNN_THROW("train_pgnn: the starting zeta has non-finite entries");
  if (u.size() != m.size())
    PGNN_THROW("train_pgnn: input (" + std::to_string(u.size()) + " samples) and motion (" + std::to_string(m.size()) +
               " samples) have different lengths");
  if (!u.allFinite() || !m.q.allFinite() || !m.qd.allFinite() || !m.qdd.allFinite())
    PGNN_THROW("train_pgnn: the data contain non-finite values");
  if (opt.batch_size < 1) PGNN_THROW("train_pgnn: batch size must be at least 1");
  if (opt.patience < 1) PGNN_THROW("train_pgnn: patience must be at least 1");
  if (opt.min_iterations < 0) PGNN_THROW("train_pgnn: min_iterations must be >= 0 (0: automatic)");
  if (opt.eval_interval < 0) PGNN_THROW("train_pgnn: eval_interval must be >= 0 (0: automatic)");
  if (!(opt.lambda >= S(0))) PGNN_THROW("train_pgnn: lambda must be >= 0");
  if (!(opt.weight_decay >= S(0))) PGNN_THROW("train_pgnn: weight_decay must be >= 0");
  if (!(opt.physical_margin >= 0.0 && opt.physical_margin < 1.0)) PGNN_THROW("train_pgnn: physical_margin must be in [0, 1)");
  if (Index(split.train.size()) < std::max<Index>(2, p))
    PGNN_THROW("train_pgnn: too few training samples (" + std::to_string(split.train.size()) + "; need at least " +
               std::to_string(std::max(2, p)) + ")");
  for (const auto* part : {&split.train, &split.validation})
    for (Index k : *part)
      if (k < 0 || k >= m.size())
        PGNN_THROW("train_pgnn: split index " + std::to_string(k) + " is outside the record of " + std::to_string(m.size()) +
                   " samples");
  for (int i : opt.fixed_zeta)
    if (i < 0 || i >= p) PGNN_THROW("train_pgnn: fixed parameter index " + std::to_string(i) + " out of range");
}

// Validation loss of a parameter vector, computed by the model itself (f_M over the time-ordered
// record, so effect states and seams are those of evaluation) plus the network on the samples.
template <class Base>
class ValidationLoss {
public:
  using S = typename Base::Scalar;
  ValidationLoss(const AugmentedModel<Base>& model, const Motion<S>& m, const VectorX<S>& u, const MatrixX<S>& T,
                 const std::vector<Index>& idx, const Mlp<S>& net)
      : model_(model), m_(m), idx_(idx), net_(net) {
    Tv_.resize(T.rows(), Index(idx.size()));
    uv_.resize(Index(idx.size()));
    for (std::size_t k = 0; k < idx.size(); ++k) {
      Tv_.col(Index(k)) = T.col(idx[k]);
      uv_(Index(k)) = u(idx[k]);
    }
  }
  bool empty() const noexcept { return idx_.empty(); }
  double operator()(const VectorX<S>& net_params, const VectorX<S>& zeta) {
    if (idx_.empty()) return 0.0;
    net_.params() = net_params;
    const VectorX<S> fM = model_.evaluate(m_, zeta);
    const RowVectorX<S> g = net_.predict(Tv_);
    double sse = 0;
    for (std::size_t k = 0; k < idx_.size(); ++k) {
      const double e = static_cast<double>(uv_(Index(k)) - fM(idx_[k]) - g(Index(k)));
      sse += e * e;
    }
    return sse / double(idx_.size());
  }

private:
  const AugmentedModel<Base>& model_;
  const Motion<S>& m_;
  const std::vector<Index>& idx_;
  Mlp<S> net_;
  MatrixX<S> Tv_;
  VectorX<S> uv_;
};

}  // namespace detail

template <class Base>
TrainResult train_pgnn(PgnnFeedforward<Base>& ff, const Motion<typename Base::Scalar>& m, const VectorX<typename Base::Scalar>& u,
                       const Split& split, const TrainOptions<typename Base::Scalar>& opt,
                       const ProgressCallback& callback = {}) {
  using S = typename Base::Scalar;
  using Clock = std::chrono::steady_clock;
  const auto t0 = Clock::now();
  detail::check_training_inputs(ff, m, u, split, opt);
  const int p = ff.model.num_params();

  // Set-up and scaling, all from the training samples. T over the whole record in time order
  // (the relay restarts at record seams).
  const MatrixX<S> Traw = physics_guided_input(m);
  ff.standardizer = Standardizer<S>::fit(select_rows(Traw.transpose(), split.train).transpose());
  const MatrixX<S> T = ff.standardizer.apply(Traw);
  ff.net = Mlp<S>(kPhysicsGuidedInputs, opt.hidden);
  ff.net.init_glorot(opt.seed);
  ff.net.zero_output();
  ff.lambda = opt.lambda;
  ff.subspace = opt.subspace;
  ff.envelope = Envelope<S>::of(m, split.train);
  const VectorX<S> zeta0 = ff.zeta;
  ff.zeta_physical = zeta0;
  // The Jacobian must see the effect states of the time-ordered record: take its training rows.
  const MatrixX<S> J = select_rows(ff.model.jacobian(m, zeta0), split.train);
  S usq = S(0);
  for (Index k : split.train) usq += u(k) * u(k);
  const S utr = usq / S(split.train.size());  // mean square of u over the training samples
  const S urms = utr > S(0) ? std::sqrt(utr) : S(1);

  // Null space and OP basis.
  std::vector<bool> fixed(std::size_t(p), false);
  for (int i : opt.fixed_zeta) fixed[std::size_t(i)] = true;
  const Identifiability<S> ident = analyze_identifiability<S>(J, ff.model.parameter_names(), fixed);
  VectorX<S> zscale(p);
  for (int i = 0; i < p; ++i) {
    const S c = std::sqrt(J.col(i).squaredNorm() / S(J.rows()));
    zscale(i) = c > S(0) && !ident.zero_column[std::size_t(i)] ? urms / c : S(0);  // unexcited: does not move
  }
  const MatrixX<S> nullD = detail::free_directions(ident, zscale);
  OpBasis<S> basis;
  if (opt.lambda > S(0)) {
    basis = opt.subspace == OpSubspace::regressor
                ? OpBasis<S>::from_columns(select_rows(ff.model.regressor(m, zeta0.tail(ff.model.num_nonlinear())), split.train))
                : OpBasis<S>::from_columns(J);
  }
  PgnnObjective<Base> obj(ff.model, m, u, T, split.train, ff.net, zeta0, zscale, opt.lambda, opt.lambda > S(0) ? &basis : nullptr,
                          opt.train_zeta);
  const Index nnet = obj.num_net();
  VectorX<S> theta = obj.initial_theta(ff.net), best = theta;
  VectorX<S> decay = VectorX<S>::Zero(theta.size());
  decay.head(nnet) = ff.net.weight_mask();
  Adam<S> adam(theta.size(), opt.adam);

  // Validation set.
  detail::ValidationLoss<Base> val_loss(ff.model, m, u, T, split.validation, ff.net);
  auto validate = [&](const VectorX<S>& th) { return val_loss(th.head(nnet), obj.zeta_of(th)); };

  // The loop.
  const Index ntr = obj.samples();
  const Index B = std::min<Index>(opt.batch_size, ntr);
  const detail::Schedule sched = detail::training_schedule(ntr, B, opt.eval_interval, opt.min_iterations);
  BatchSampler sampler(ntr, B, opt.seed ^ 0x5DEECE66Dull);
  VectorX<S> grad;
  TrainResult res;
  res.op_rank = basis.rank;
  res.eval_interval = sched.eval_interval;
  res.min_iterations = sched.min_iterations;
  double best_val = validate(theta);
  res.physical_val = best_val;
  int bad = 0;
  double train_acc = 0;
  long train_cnt = 0;
  obj.refresh_cache(theta);
  // A loss a million times that of predicting zero has exploded, even while still finite.
  const double explode = 1e6 * (static_cast<double>(utr) + 1e-300);
  const bool cached_correction = opt.lambda > S(0) && !opt.op_exact && opt.op_correction != OpStaleCorrection::none;
  long it = 0;  // iterations completed
  while (it < opt.max_iterations) {
    if (opt.stop_flag && opt.stop_flag->load(std::memory_order_relaxed)) {
      res.stop = StopReason::interrupted;
      res.message = "interrupted after " + std::to_string(it) + " iterations";
      if (!val_loss.empty() && it > res.best_iteration) {  // keep the progress since the last evaluation
        const double v = validate(theta);
        if (v < best_val) {
          best_val = v;
          best = theta;
          res.best_iteration = it;
        }
      }
      break;
    }
    const std::vector<Index>& batch = sampler.next();
    if (cached_correction) {
      const detail::StaleWeight w = opt.op_correction == OpStaleCorrection::sample
                                        ? detail::StaleWeight{double(ntr) / double(B), 0}
                                        : detail::pass_stale_weight(sampler, ntr, B);
      obj.set_stale_weight(S(w.weight), w.from);
    }
    const S Jb = obj.gradient(theta, batch, grad, opt.op_exact);
    if (!std::isfinite(static_cast<double>(Jb)) || !grad.allFinite() || static_cast<double>(Jb) / double(ntr) > explode) {
      res.stop = StopReason::diverged;
      res.message = "diverged: " + std::string(std::isfinite(static_cast<double>(Jb)) ? "exploding" : "non-finite") +
                    " loss at iteration " + std::to_string(it + 1) +
                    "; the best parameters were restored. Lower the learning rate or check the data scaling.";
      break;
    }
    ++it;
    VectorX<S> step = adam.step(grad);
    if (opt.train_zeta) {
      auto sd = step.tail(p);
      if (nullD.cols() > 0) sd -= nullD * (nullD.transpose() * sd);
      for (int i = 0; i < p; ++i)
        if (fixed[std::size_t(i)]) sd(i) = S(0);
    }
    if (opt.weight_decay > S(0)) theta -= (opt.adam.learning_rate * opt.weight_decay) * decay.cwiseProduct(theta);
    theta += step;
    if (opt.train_zeta && opt.nonnegative) {
      for (int i = 0; i < p; ++i) {
        if (!ff.model.nonnegative(i) || !(zscale(i) > S(0))) continue;
        const S lo = -zeta0(i) / zscale(i);
        if (theta(nnet + i) < lo) theta(nnet + i) = lo;
      }
    }
    if (opt.op_refresh_interval > 0 && it % opt.op_refresh_interval == 0) obj.refresh_cache(theta);
    train_acc += static_cast<double>(Jb) / double(ntr);
    ++train_cnt;
    if (it % sched.eval_interval != 0 && it != opt.max_iterations) continue;
    ProgressInfo pi;
    pi.iteration = it;
    pi.max_iterations = opt.max_iterations;
    pi.train_loss = train_acc / double(train_cnt);
    pi.val_loss = validate(theta);
    train_acc = 0;
    train_cnt = 0;
    if (!std::isfinite(pi.val_loss)) {
      res.stop = StopReason::diverged;
      res.message = "diverged: non-finite validation loss at iteration " + std::to_string(it) +
                    "; the best parameters were restored. Lower the learning rate.";
      break;
    }
    pi.improved = pi.val_loss < best_val;
    if (pi.improved) {
      best_val = pi.val_loss;
      best = theta;
      res.best_iteration = it;
      bad = 0;
    } else if (it > sched.min_iterations) {
      ++bad;
    }
    pi.best_val = best_val;
    pi.elapsed_s = std::chrono::duration<double>(Clock::now() - t0).count();
    res.history.push_back(pi);
    if (opt.op_refresh_interval < 0) obj.refresh_cache(theta);  // drop staleness of the OP cache
    if (callback && !callback(pi)) {
      res.stop = StopReason::interrupted;
      res.message = "interrupted after " + std::to_string(it) + " iterations";
      break;
    }
    if (!val_loss.empty() && bad >= opt.patience) {
      res.stop = StopReason::early_stop;
      res.message = "early stop: no improvement in " + std::to_string(opt.patience) + " evaluations after iteration " +
                    std::to_string(res.best_iteration);
      break;
    }
  }
  if (res.message.empty()) res.message = "reached max_iterations (" + std::to_string(opt.max_iterations) + ")";
  res.iterations = it;
  if (val_loss.empty()) best = theta;  // no validation data: keep the last parameters
  ff.net.params() = best.head(nnet);
  ff.zeta = obj.zeta_of(best);
  res.best_val = best_val;
  ff.method = opt.lambda > S(0) ? "pgnn-op" : "pgnn-ls";

  // The guard: a network that does not beat the physical model on validation is not kept.
  if (opt.keep_physical && !val_loss.empty() &&
      (res.best_iteration == 0 || !(best_val < (1.0 - opt.physical_margin) * res.physical_val))) {
    ff.net = Mlp<S>();
    ff.zeta = zeta0;
    ff.method = "physical";
    res.network_dropped = true;
    char buf[160];
    std::snprintf(buf, sizeof buf,
                  "; the network did not beat the physical model on validation (best %.4g vs physical %.4g, margin %.0f %%): "
                  "kept the physical model",
                  best_val, res.physical_val, 100.0 * opt.physical_margin);
    res.message += buf;
  } else if (val_loss.empty()) {
    res.message += "; no validation samples: the last parameters were kept unchecked";
  } else if (res.best_iteration == 0) {
    // keep_physical off and nothing beat the start: the network written has a zero output layer.
    res.message +=
        "; no iteration improved on the physical model on validation: the network kept is the untrained "
        "start (zero output), the PGNN equals the physical model";
  }
  res.elapsed_s = std::chrono::duration<double>(Clock::now() - t0).count();
  return res;
}

}  // namespace pgnn
