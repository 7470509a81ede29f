#pragma once
// The PGNN training objective over the training samples (Kon et al., IFAC 2023):
//   J(theta) = sum_k eps_k^2 + lambda || U1^T g ||^2,   eps_k = u_k - f_M(zeta)_k - g_phi(T_k),
// with theta = [phi (network) | delta (physical)] and zeta = zeta0 + zscale .* delta.
// A minibatch of B of the N training samples gives the estimate
//   J_B = (N/B) sum_{k in B} eps_k^2 + lambda ||s||^2,
//   dJ_B/dg_k = (N/B) (-2 eps_k + 2 lambda U1[k,:] s),
// where s = U1^T g is kept up to date from a per-sample cache of network outputs (O(B r) per
// step). The cache entries outside the batch are stale (as old as their last draw); the
// gradient's s adds (w - 1) d_P, d_P = U1[P,:]^T (g_P - cache_P), to the cache sum, where P are
// the batch positions from `from` on and w is set by the trainer (set_stale_weight).
// What holds (train_pgnn's default, w = |pool| / |P|): if the positions P are a uniform draw from a
// pool of samples (the samples of the current pass not drawn before), then, given the history,
//   E[s] = U1^T h,  h_k = g_k(theta) on the pool and on the batch, h_k = cache_k elsewhere,
// i.e. the pool's staleness is removed in expectation, and the samples drawn earlier in the pass
// keep theirs (their output at their last draw, at most one pass old): the estimate is unbiased
// only while theta has not moved since those draws. The penalty gradient lambda ||s||^2 is
// quadratic in s, so it carries in addition a variance term (of order r/B for B samples and rank r).
// With B = N (and w = 1) the estimate is the exact J and gradient. The exact mode recomputes s and
// the penalty gradient over all N samples every step instead (reference, O(N) per step).
#include <algorithm>
#include <vector>

#include "../error.hpp"
#include "../models/augmented_model.hpp"
#include "../nn/mlp.hpp"
#include "../op/op_regularizer.hpp"

namespace pgnn {

template <class Base>
class PgnnObjective {
public:
  using S = typename Base::Scalar;
  static constexpr int kBL = Base::kLinear, kNN = Base::kNonlinear;

  // T: standardised physics-guided input of the whole record (4 x N_record); idx: the training
  // samples (record indices) in the row order of basis->U1.
  PgnnObjective(const AugmentedModel<Base>& model, const Motion<S>& m, const VectorX<S>& u, const MatrixX<S>& T,
                const std::vector<Index>& idx, const Mlp<S>& net, const VectorX<S>& zeta0, const VectorX<S>& zscale, S lambda,
                const OpBasis<S>* basis, bool train_zeta)
      : model_(model), net_(net), zeta0_(zeta0), zscale_(zscale), lambda_(lambda), basis_(basis), train_zeta_(train_zeta) {
    const Index n = Index(idx.size());
    if (lambda_ > S(0) && (!basis_ || basis_->U1.rows() != n))
      PGNN_THROW("PgnnObjective: the OP basis must have one row per training sample");
    T_.resize(T.rows(), n);
    u_.resize(n);
    m_ = Motion<S>{VectorX<S>(n), VectorX<S>(n), VectorX<S>(n)};
    for (Index k = 0; k < n; ++k) {
      const Index j = idx[std::size_t(k)];
      T_.col(k) = T.col(j);
      u_(k) = u(j);
      m_.q(k) = m.q(j);
      m_.qd(k) = m.qd(j);
      m_.qdd(k) = m.qdd(j);
    }
    // Effect columns depend on the time-ordered record (state), not on zeta: compute once.
    const MatrixX<S> E = model.effect_columns(m);
    E_.resize(n, E.cols());
    if (E.cols() > 0)  // a row of a matrix without columns offsets a null pointer (UB)
      for (Index k = 0; k < n; ++k) E_.row(k) = E.row(idx[std::size_t(k)]);
  }

  Index samples() const noexcept { return u_.size(); }
  Index num_net() const noexcept { return net_.num_params(); }
  Index num_params() const noexcept { return num_net() + (train_zeta_ ? zeta0_.size() : 0); }

  VectorX<S> initial_theta(const Mlp<S>& net) const {
    VectorX<S> th = VectorX<S>::Zero(num_params());
    th.head(num_net()) = net.params();
    return th;
  }
  VectorX<S> zeta_of(const VectorX<S>& th) const {
    if (!train_zeta_) return zeta0_;
    return zeta0_ + zscale_.cwiseProduct(th.tail(zeta0_.size()));
  }

  // f_M at the given positions (indices into the training samples).
  void physical(const VectorX<S>& zeta, const std::vector<Index>& pos, VectorX<S>& fM) const {
    const Index B = Index(pos.size());
    fM.resize(B);
    const int nl = model_.num_linear();
    const typename Base::NonlinearVec zn = zeta.tail(kNN);
    const Eigen::Matrix<S, kBL, 1> zb = zeta.template head<kBL>();
    const auto ze = zeta.segment(kBL, nl - kBL);
    for (Index b = 0; b < B; ++b) {
      const Index k = pos[std::size_t(b)];
      fM(b) = model_.base.row(m_.q(k), m_.qd(k), m_.qdd(k), zn).dot(zb) + (E_.cols() > 0 ? E_.row(k).dot(ze) : S(0));
    }
  }

  // Exact J over all training samples.
  S loss(const VectorX<S>& th) {
    const std::vector<Index> all = all_positions();
    net_.params() = th.head(num_net());
    VectorX<S> fM;
    physical(zeta_of(th), all, fM);
    const RowVectorX<S> g = net_.predict(T_);
    S J = (u_ - fM - g.transpose()).squaredNorm();
    if (lambda_ > S(0)) J += lambda_ * basis_->penalty(g.transpose());
    return J;
  }

  // Recomputes the network-output cache and s = U1^T g at theta (cached OP mode).
  // In column blocks that keep the activations in cache, with persistent work buffers (no
  // allocation after the first refresh).
  void refresh_cache(const VectorX<S>& th) {
    if (!(lambda_ > S(0))) return;
    net_.params() = th.head(num_net());
    const Index N = samples();
    gcache_.resize(N);
    for (Index c0 = 0; c0 < N; c0 += kRefreshBlock) {
      const Index nc = std::min<Index>(kRefreshBlock, N - c0);
      const bool full = nc == kRefreshBlock;
      RowVectorX<S>& y = full ? gr_ : gr_tail_;
      net_.forward(T_.middleCols(c0, nc), y, full ? wsr_ : wsr_tail_);
      gcache_.segment(c0, nc) = y.transpose();
    }
    s_.resize(basis_->U1.cols());
    s_.noalias() = basis_->U1.transpose() * gcache_;
  }

  // Minibatch estimate of J and its gradient at theta; pos are distinct training positions.
  // Outside the exact OP mode, a step allocates nothing once the work buffers have their sizes.
  S gradient(const VectorX<S>& th, const std::vector<Index>& pos, VectorX<S>& grad, bool exact_op = false) {
    const Index B = Index(pos.size()), N = samples();
    if (lambda_ > S(0) && !exact_op && gcache_.size() != N) refresh_cache(th);
    net_.params() = th.head(num_net());
    zeta_ = zeta0_;
    if (train_zeta_) zeta_ += zscale_.cwiseProduct(th.tail(zeta0_.size()));
    const VectorX<S>& zeta = zeta_;
    Tb_.resize(T_.rows(), B);
    for (Index b = 0; b < B; ++b) Tb_.col(b) = T_.col(pos[std::size_t(b)]);
    net_.forward(Tb_, g_, ws_);
    physical(zeta, pos, fM_);
    eps_.resize(B);
    VectorX<S>& eps = eps_;
    for (Index b = 0; b < B; ++b) eps(b) = u_(pos[std::size_t(b)]) - fM_(b) - g_(b);
    const S c = S(N) / S(B);
    S J = c * eps.squaredNorm();
    dy_ = (-S(2) * c) * eps.transpose();
    grad.setZero(num_params());
    if (lambda_ > S(0)) {
      if (exact_op) {
        // Persistent buffers: fresh large allocations each step cost more than the arithmetic.
        net_.forward(T_, gall_, wse_);
        se_.resize(basis_->U1.cols());
        se_.noalias() = basis_->U1.transpose() * gall_.transpose();
        J += lambda_ * se_.squaredNorm();
        dyall_.resize(N);
        dyall_.noalias() = (S(2) * lambda_) * (basis_->U1 * se_).transpose();
        gR_.resize(num_net());
        net_.backward(T_, dyall_, wse_, gR_);
        grad.head(num_net()) += gR_;
      } else {
        // d = U1[batch,:]^T (g_batch - gcache_batch): the batch's part of the cache's staleness.
        d_.setZero(s_.size());
        dw_.setZero(s_.size());
        for (Index b = 0; b < B; ++b) {
          const Index k = pos[std::size_t(b)];
          if (b == op_from_) dw_ = d_;  // d_ before the weighted part
          d_ += basis_->U1.row(k).transpose() * (g_(b) - gcache_(k));
          gcache_(k) = g_(b);
        }
        if (op_from_ >= B) dw_ = d_;
        dw_ = d_ - dw_;  // the weighted part d_P
        s_ += d_;
        // The gradient's s: the updated cache sum plus (w - 1) d_P, the staleness of the drawn
        // part extrapolated to the pool it stands for (w = 1: the plain cache).
        sh_ = s_;
        if (op_w_ != S(1)) sh_ += (op_w_ - S(1)) * dw_;
        J += lambda_ * sh_.squaredNorm();
        for (Index b = 0; b < B; ++b) dy_(b) += c * S(2) * lambda_ * basis_->U1.row(pos[std::size_t(b)]).dot(sh_);
      }
    }
    if (num_net() > 0) {
      gn_.resize(num_net());
      net_.backward(Tb_, dy_, ws_, gn_);
      grad.head(num_net()) += gn_;
    }
    if (train_zeta_) {
      // dJ/dzeta = -2c sum eps_k d f_M,k / d zeta; chain rule through zscale.
      const int nl = model_.num_linear(), p = model_.num_params();
      gz_.setZero(p);
      VectorX<S>& gz = gz_;
      const typename Base::NonlinearVec zn = zeta.tail(kNN);
      const Eigen::Matrix<S, kBL, 1> zb = zeta.template head<kBL>();
      for (Index b = 0; b < B; ++b) {
        const Index k = pos[std::size_t(b)];
        const S w = -S(2) * c * eps(b);
        gz.template head<kBL>() += w * model_.base.row(m_.q(k), m_.qd(k), m_.qdd(k), zn).transpose();
        if (nl > kBL) gz.segment(kBL, nl - kBL) += w * E_.row(k).transpose();
        if (kNN > 0)
          gz.tail(kNN) += w * (zb.transpose() * model_.base.row_jacobian(m_.q(k), m_.qd(k), m_.qdd(k), zn)).transpose();
      }
      grad.tail(p) = zscale_.cwiseProduct(gz);
    }
    return J;
  }

  // Cached OP mode: the weight w of the staleness d_P = U1[P,:]^T (g - gcache) of the batch
  // positions P = pos[from..B) in the gradient's s = U1^T gcache + (w - 1) d_P (after the cache
  // update). 1 (default): the plain cache; |pool| / |P| for P drawn uniformly from a pool: see the
  // header comment for what that estimates. With B = N and w = 1 the gradient is exact.
  void set_stale_weight(S w, Index from = 0) noexcept {
    op_w_ = w;
    op_from_ = from;
  }
  S stale_weight() const noexcept { return op_w_; }
  // s = U1^T gcache (cached OP mode; empty before the first refresh or gradient).
  const VectorX<S>& op_cache_coefficients() const noexcept { return s_; }
  // The s of the last cached-mode gradient (the cache sum with the stale correction).
  const VectorX<S>& op_gradient_coefficients() const noexcept { return sh_; }

  std::vector<Index> all_positions() const {
    std::vector<Index> a(static_cast<std::size_t>(samples()));
    for (Index k = 0; k < samples(); ++k) a[std::size_t(k)] = k;
    return a;
  }

private:
  const AugmentedModel<Base>& model_;
  Mlp<S> net_;
  VectorX<S> zeta0_, zscale_;
  S lambda_;
  const OpBasis<S>* basis_;
  bool train_zeta_;
  MatrixX<S> T_, E_;
  VectorX<S> u_;
  Motion<S> m_;
  // work buffers
  MatrixX<S> Tb_;
  RowVectorX<S> g_, dy_;
  typename Mlp<S>::Workspace ws_, wsr_, wsr_tail_;
  RowVectorX<S> gr_, gr_tail_, gall_, dyall_;
  typename Mlp<S>::Workspace wse_;
  VectorX<S> se_, gR_;
  static constexpr Index kRefreshBlock = 2048;
  VectorX<S> gcache_, s_, d_, dw_, sh_;
  S op_w_ = S(1);
  Index op_from_ = 0;
  VectorX<S> zeta_, fM_, eps_, gn_, gz_;
};

}  // namespace pgnn
