#pragma once
// Run-time-sized tanh MLP used in training: L tanh hidden layers and a linear output without bias.
// All weights live in one flat parameter vector (the optimizer's view); layer views are Maps.
// Layout per hidden layer l: W_l (n_l x n_{l-1}, column-major) then b_l (n_l); last: w_out (n_L).
#include "../detail/gcc_diagnostics.hpp"
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include "../error.hpp"
#include "../types.hpp"
#include "random.hpp"
#include "tanh.hpp"

PGNN_GCC_PR105593_BEGIN  // see detail/gcc_diagnostics.hpp

    namespace pgnn {
  template <class S>
  class Mlp {
  public:
    using MatMap = Eigen::Map<MatrixX<S>>;
    using CMatMap = Eigen::Map<const MatrixX<S>>;
    using CVecMap = Eigen::Map<const VectorX<S>>;

    // Activations of one forward pass, kept for backpropagation.
    struct Workspace {
      std::vector<MatrixX<S>> h;  // h[l]: n_l x B, l = 1..L (index l-1)
      MatrixX<S> delta, delta_prev;
    };

    Mlp() = default;
    Mlp(int inputs, std::vector<int> hidden) : inputs_(inputs), hidden_(std::move(hidden)) {
      if (inputs_ <= 0) PGNN_THROW("Mlp: the number of inputs must be positive");
      for (std::size_t l = 0; l < hidden_.size(); ++l)
        if (hidden_[l] <= 0) PGNN_THROW("Mlp: hidden layer " + std::to_string(l + 1) + " must have a positive width");
      params_ = VectorX<S>::Zero(count_params(inputs_, hidden_));
    }

    static Index count_params(int inputs, const std::vector<int>& hidden) {
      Index n = 0;
      int prev = inputs;
      for (int w : hidden) {
        n += Index(w) * prev + w;
        prev = w;
      }
      return n + prev;
    }

    int inputs() const noexcept { return inputs_; }
    const std::vector<int>& hidden() const noexcept { return hidden_; }
    int num_layers() const noexcept { return static_cast<int>(hidden_.size()); }
    Index num_params() const noexcept { return params_.size(); }
    bool empty() const noexcept { return params_.size() == 0; }
    VectorX<S>& params() noexcept { return params_; }
    const VectorX<S>& params() const noexcept { return params_; }
    int width(int l) const noexcept { return l == 0 ? inputs_ : hidden_[static_cast<std::size_t>(l - 1)]; }
    int max_width() const noexcept {
      int w = inputs_;
      for (int h : hidden_) w = h > w ? h : w;
      return w;
    }

    // Offsets of W_l, b_l (l = 1..L) and w_out inside params().
    Index weight_offset(int l) const noexcept {
      Index off = 0;
      for (int i = 1; i < l; ++i) off += Index(width(i)) * width(i - 1) + width(i);
      return off;
    }
    Index bias_offset(int l) const noexcept { return weight_offset(l) + Index(width(l)) * width(l - 1); }
    Index output_offset() const noexcept { return weight_offset(num_layers() + 1); }

    CMatMap W(int l) const { return CMatMap(params_.data() + weight_offset(l), width(l), width(l - 1)); }
    CVecMap b(int l) const { return CVecMap(params_.data() + bias_offset(l), width(l)); }
    CVecMap w_out() const { return CVecMap(params_.data() + output_offset(), width(num_layers())); }

    // Glorot (Xavier) uniform initialisation, zero biases; deterministic for a seed.
    void init_glorot(std::uint64_t seed) {
      SplitMix64 rng(seed);
      params_.setZero();
      for (int l = 1; l <= num_layers() + 1; ++l) {
        const int fan_in = width(l - 1), fan_out = l <= num_layers() ? width(l) : 1;
        const double a = std::sqrt(6.0 / double(fan_in + fan_out));
        const Index off = l <= num_layers() ? weight_offset(l) : output_offset();
        for (Index i = 0; i < Index(fan_in) * fan_out; ++i) params_(off + i) = S(a * (2.0 * rng.uniform() - 1.0));
      }
    }

    // Zero output layer: the network outputs 0 everywhere while its hidden layers keep their
    // weights, so the gradient of w_out is non-zero and training can start from g = 0.
    void zero_output() noexcept { params_.segment(output_offset(), width(num_layers())).setZero(); }
    // 1 for the weights (W_l, w_out), 0 for the biases: the entries weight decay applies to.
    VectorX<S> weight_mask() const {
      VectorX<S> w = VectorX<S>::Ones(num_params());
      for (int l = 1; l <= num_layers(); ++l) w.segment(bias_offset(l), width(l)).setZero();
      return w;
    }

    // Batch forward: X is inputs x B, returns 1 x B network outputs; keeps activations in ws.
    void forward(const Eigen::Ref<const MatrixX<S>>& X, RowVectorX<S>& y, Workspace& ws) const {
      const Index B = X.cols();
      ws.h.resize(hidden_.size());
      for (int l = 1; l <= num_layers(); ++l) {
        MatrixX<S>& h = ws.h[static_cast<std::size_t>(l - 1)];
        h.resize(width(l), B);
        if (l == 1) h.noalias() = W(l) * X;
        else h.noalias() = W(l) * ws.h[static_cast<std::size_t>(l - 2)];
        h.colwise() += b(l);
        tanh_inplace(h.data(), h.size());
      }
      if (num_layers() == 0) y.noalias() = w_out().transpose() * X;
      else y.noalias() = w_out().transpose() * ws.h.back();
    }

    // Backpropagation of dL/dy (1 x B) after forward(X, ., ws): writes dL/dparams into grad.
    void backward(const Eigen::Ref<const MatrixX<S>>& X, const Eigen::Ref<const RowVectorX<S>>& dy, Workspace& ws,
                  Eigen::Ref<VectorX<S>> grad) const {
      const int L = num_layers();
      auto hin = [&](int l) -> Eigen::Ref<const MatrixX<S>> {
        if (l == 0) return X;
        return ws.h[static_cast<std::size_t>(l - 1)];
      };
      Eigen::Map<VectorX<S>> gout(grad.data() + output_offset(), width(L));
      gout.noalias() = hin(L) * dy.transpose();
      if (L == 0) return;
      ws.delta.noalias() = w_out() * dy;
      ws.delta.array() *= S(1) - ws.h[static_cast<std::size_t>(L - 1)].array().square();
      for (int l = L; l >= 1; --l) {
        MatMap gW(grad.data() + weight_offset(l), width(l), width(l - 1));
        Eigen::Map<VectorX<S>> gb(grad.data() + bias_offset(l), width(l));
        gW.noalias() = ws.delta * hin(l - 1).transpose();
        gb.noalias() = ws.delta.rowwise().sum();
        if (l > 1) {
          ws.delta_prev.noalias() = W(l).transpose() * ws.delta;
          ws.delta_prev.array() *= S(1) - ws.h[static_cast<std::size_t>(l - 2)].array().square();
          ws.delta.swap(ws.delta_prev);
        }
      }
    }

    // Convenience: outputs for a whole data set (allocates).
    RowVectorX<S> predict(const Eigen::Ref<const MatrixX<S>>& X) const {
      Workspace ws;
      RowVectorX<S> y;
      forward(X, y, ws);
      return y;
    }

  private:
    int inputs_ = 0;
    std::vector<int> hidden_;
    VectorX<S> params_;
  };

  using Mlpd = Mlp<double>;
  using Mlpf = Mlp<float>;

}  // namespace pgnn

PGNN_GCC_PR105593_END
