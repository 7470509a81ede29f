#pragma once
// Run-time-sized tanh MLP used in training: L tanh hidden layers and a linear output without bias.
// All weights live in one flat parameter vector (the optimizer's view); layer views are Maps.
// Layout per hidden layer l: W_l (n_l x n_{l-1}, column-major) then b_l (n_l); last: w_out (n_L).
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include "../error.hpp"
#include "../types.hpp"
#include "random.hpp"
#include "tanh.hpp"

// GCC 12's false (maybe-)uninitialized report inside its AVX-512 intrinsics (GCC PR 105593), as in
// tanh.hpp: the packet kernels below inline them with -march=native.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#pragma GCC diagnostic ignored "-Wuninitialized"
#endif

namespace pgnn {

namespace detail {

// One dense tanh layer on SIMD packets, for the one-sample (real-time) evaluators:
//   h[0 .. NP*P) = tanh(W x + b),  W column-major with column stride ld (>= NP*P), in columns.
// The NP output packets stay in registers, with K independent accumulator sets over the columns
// to hide the FMA latency, and go through detail::tanh_packet, the kernel of tanh_inplace (the
// same per element, so training and real time share it bit for bit). P is the tanh kernel's
// packet size (1 where Eigen does not vectorise it: then this is plain scalar code).
template <class S, int NP>
EIGEN_STRONG_INLINE void dense_tanh(const S* W, Index ld, const S* b, const S* x, Index in, S* h) noexcept {
  using namespace Eigen::internal;
  using Packet = typename TanhPacket<S>::type;
  constexpr int P = TanhPacket<S>::size;
  constexpr int K = NP >= 8 ? 1 : (NP >= 4 ? 2 : 4);
  Packet acc[K][NP];
  for (int i = 0; i < NP; ++i) acc[0][i] = ploadu<Packet>(b + i * P);
  for (int k = 1; k < K; ++k)
    for (int i = 0; i < NP; ++i) acc[k][i] = pset1<Packet>(S(0));
  Index j = 0;
  for (; j + K <= in; j += K) {
    for (int k = 0; k < K; ++k) {
      const Packet xj = pset1<Packet>(x[j + k]);
      const S* col = W + (j + k) * ld;
      for (int i = 0; i < NP; ++i) acc[k][i] = pmadd(ploadu<Packet>(col + i * P), xj, acc[k][i]);
    }
  }
  for (; j < in; ++j) {
    const Packet xj = pset1<Packet>(x[j]);
    const S* col = W + j * ld;
    for (int i = 0; i < NP; ++i) acc[0][i] = pmadd(ploadu<Packet>(col + i * P), xj, acc[0][i]);
  }
  for (int i = 0; i < NP; ++i) {
    Packet a = acc[0][i];
    if constexpr (K >= 2) a = padd(a, acc[1][i]);
    if constexpr (K >= 4) a = padd(a, padd(acc[2][i], acc[3][i]));
    pstoreu(h + i * P, tanh_packet<S>(a));
  }
}

// sum_i w[i] h[i] over NP whole packets.
template <class S, int NP>
EIGEN_STRONG_INLINE S dense_dot(const S* w, const S* h) noexcept {
  using namespace Eigen::internal;
  using Packet = typename TanhPacket<S>::type;
  constexpr int P = TanhPacket<S>::size;
  Packet a = pmul(ploadu<Packet>(w), ploadu<Packet>(h));
  Packet c = pset1<Packet>(S(0));
  for (int i = 1; i < NP; ++i) {
    if (i % 2) c = pmadd(ploadu<Packet>(w + i * P), ploadu<Packet>(h + i * P), c);
    else a = pmadd(ploadu<Packet>(w + i * P), ploadu<Packet>(h + i * P), a);
  }
  return predux(padd(a, c));
}

// Run-time number of packets: chunks of at most 4 packets.
template <class S>
inline void dense_tanh_any(const S* W, Index ld, const S* b, const S* x, Index in, S* h, int np) noexcept {
  constexpr int P = TanhPacket<S>::size;
  for (int c = 0; c < np;) {
    const int n = np - c >= 4 ? 4 : np - c;
    const Index o = Index(c) * P;
    switch (n) {
      case 4: dense_tanh<S, 4>(W + o, ld, b + o, x, in, h + o); break;
      case 3: dense_tanh<S, 3>(W + o, ld, b + o, x, in, h + o); break;
      case 2: dense_tanh<S, 2>(W + o, ld, b + o, x, in, h + o); break;
      default: dense_tanh<S, 1>(W + o, ld, b + o, x, in, h + o); break;
    }
    c += n;
  }
}

}  // namespace detail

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

// One-sample evaluation of a run-time-sized Mlp with preallocated buffers: no allocation,
// no throw. Owns a copy of the parameters so it can live on the real-time thread. The weights are
// also kept packed, each layer's rows padded to whole SIMD packets of the tanh kernel (zero
// weights and bias in the padding), for the packet kernel detail::dense_tanh.
template <class S>
class MlpEvaluator {
  static constexpr int P = detail::TanhPacket<S>::size;

public:
  MlpEvaluator() = default;
  explicit MlpEvaluator(const Mlp<S>& net) : net_(net) {
    const int L = net_.num_layers();
    Index n = 0, maxp = P;
    for (int l = 1; l <= L + 1; ++l) {
      const Index rows = l <= L ? pad(net_.width(l)) : pad(net_.width(L));
      n += l <= L ? rows * net_.width(l - 1) + rows : rows;
      maxp = rows > maxp ? rows : maxp;
    }
    packed_.assign(std::size_t(n), S(0));
    a_.assign(std::size_t(maxp), S(0));
    b_.assign(std::size_t(maxp), S(0));
    pack();
  }

  const Mlp<S>& net() const noexcept { return net_; }
  // Replaces the weights (same architecture); returns false otherwise.
  bool set_params(const VectorX<S>& p) noexcept {
    if (p.size() != net_.num_params()) return false;
    net_.params() = p;  // same size: Eigen copies without reallocating
    pack();
    return true;
  }

  S operator()(const S* x) noexcept {
    const int L = net_.num_layers();
    if (net_.empty()) return S(0);
    if (L == 0) return net_.w_out().dot(Eigen::Map<const VectorX<S>>(x, net_.inputs()));
    const S* w = packed_.data();
    const S* cur = x;
    S* nxt = a_.data();
    for (int l = 1; l <= L; ++l) {
      const Index rows = pad(net_.width(l)), in = net_.width(l - 1);
      detail::dense_tanh_any<S>(w, rows, w + rows * in, cur, in, nxt, int(rows / P));
      w += rows * in + rows;
      cur = nxt;
      nxt = nxt == a_.data() ? b_.data() : a_.data();
    }
    // Padded activations are 0 and so are their output weights.
    const Index rows = pad(net_.width(L));
    S y = S(0);
    switch (rows / P) {
      case 1: y = detail::dense_dot<S, 1>(w, cur); break;
      case 2: y = detail::dense_dot<S, 2>(w, cur); break;
      case 3: y = detail::dense_dot<S, 3>(w, cur); break;
      case 4: y = detail::dense_dot<S, 4>(w, cur); break;
      default:
        for (Index i = 0; i < rows; ++i) y += w[i] * cur[i];
    }
    return y;
  }

private:
  static Index pad(int n) noexcept { return (Index(n) + P - 1) / P * P; }
  // Copies net_'s parameters into the padded layout; the padding stays zero.
  void pack() noexcept {
    const int L = net_.num_layers();
    S* w = packed_.data();
    for (int l = 1; l <= L; ++l) {
      const Index rows = pad(net_.width(l)), h = net_.width(l), in = net_.width(l - 1);
      const S* Wl = net_.params().data() + net_.weight_offset(l);
      const S* bl = net_.params().data() + net_.bias_offset(l);
      for (Index j = 0; j < in; ++j)
        for (Index i = 0; i < h; ++i) w[j * rows + i] = Wl[j * h + i];
      for (Index i = 0; i < h; ++i) w[rows * in + i] = bl[i];
      w += rows * in + rows;
    }
    if (L > 0) {
      const S* wo = net_.params().data() + net_.output_offset();
      for (Index i = 0; i < net_.width(L); ++i) w[i] = wo[i];
    }
  }

  Mlp<S> net_;
  std::vector<S> packed_, a_, b_;
};

using Mlpd = Mlp<double>;
using Mlpf = Mlp<float>;

}  // namespace pgnn

#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic pop
#endif
