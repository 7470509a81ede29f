#pragma once
// MlpEvaluator: a run-time-sized Mlp evaluated one sample at a time without allocating, for the
// real-time path when the architecture is only known at run time (FixedMlp is the compile-time
// form).
#include "../detail/gcc_diagnostics.hpp"
#include <vector>

#include "mlp.hpp"
#include "packed_dense.hpp"

PGNN_GCC_PR105593_BEGIN  // see detail/gcc_diagnostics.hpp

    namespace pgnn {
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
    // Same inputs and the same width of every hidden layer (the parameter count alone is not enough:
    // 4-185-1 and 4-30-30-1 both have 1,110 parameters).
    bool matches(const Mlp<S>& net) const noexcept {
      if (net.inputs() != net_.inputs() || net.num_layers() != net_.num_layers()) return false;
      for (int l = 1; l <= net.num_layers(); ++l)
        if (net.width(l) != net_.width(l)) return false;
      return net.num_params() == net_.num_params();
    }
    // Replaces the weights without allocating; returns false, changing nothing, unless `net` has
    // exactly this architecture.
    bool set_params(const Mlp<S>& net) noexcept {
      if (!matches(net)) return false;
      net_.params() = net.params();  // same size: Eigen copies without reallocating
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
        case 1:
          y = detail::dense_dot<S, 1>(w, cur);
          break;
        case 2:
          y = detail::dense_dot<S, 2>(w, cur);
          break;
        case 3:
          y = detail::dense_dot<S, 3>(w, cur);
          break;
        case 4:
          y = detail::dense_dot<S, 4>(w, cur);
          break;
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

}  // namespace pgnn

PGNN_GCC_PR105593_END
