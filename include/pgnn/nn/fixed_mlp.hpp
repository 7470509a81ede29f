#pragma once
// Compile-time-sized tanh MLP for the real-time path: FixedMlp<S, In, H1, H2, ...> has In inputs,
// tanh hidden layers of widths H1, H2, ... and a linear output without bias. Weights are fixed-size
// members (no heap), stored padded to whole SIMD packets; each layer is one register-resident
// packet matrix-vector product followed by the tanh kernel of tanh.hpp on the same registers
// (detail::dense_tanh in packed_dense.hpp), so evaluation is noexcept and uses the same tanh kernel, element
// for element, as training.
#include <string>
#include <vector>

#include "../error.hpp"
#include "mlp.hpp"
#include "packed_dense.hpp"

namespace pgnn {
namespace detail {

// Widths are padded to whole packets of the tanh kernel (8 doubles / 16 floats with AVX-512);
// padded rows have zero weights and bias, so their activations are tanh(0) = 0 and contribute
// nothing downstream.
constexpr int round_up_packets(int n, int p) noexcept { return (n + p - 1) / p * p; }

template <class S, int In, int... H>
struct FixedLayers;

template <class S, int In>
struct FixedLayers<S, In> {
  static constexpr int P = TanhPacket<S>::size;
  static constexpr int Inp = round_up_packets(In, P);
  alignas(64) S w_out[Inp] = {};
  // x holds Avail >= In values (Avail == Inp after a hidden layer: the padding is zero).
  template <int Avail>
  S forward(const S* x) const noexcept {
    if constexpr (Avail >= Inp) {
      return dense_dot<S, Inp / P>(w_out, x);
    } else {
      S y = S(0);
      for (int i = 0; i < In; ++i) y += w_out[i] * x[i];
      return y;
    }
  }
  void load(const S*& p) noexcept {
    for (int i = 0; i < In; ++i) w_out[i] = p[i];
    p += In;
  }
};

template <class S, int In, int H0, int... H>
struct FixedLayers<S, In, H0, H...> {
  static constexpr int P = TanhPacket<S>::size;
  static constexpr int Hp = round_up_packets(H0, P);
  alignas(64) S W[In * Hp] = {};  // column-major Hp x In, rows H0..Hp-1 zero
  alignas(64) S b[Hp] = {};
  FixedLayers<S, H0, H...> next;
  template <int Avail>
  S forward(const S* x) const noexcept {
    alignas(64) S h[Hp];
    dense_tanh<S, Hp / P>(W, Hp, b, x, In, h);
    return next.template forward<Hp>(h);
  }
  void load(const S*& p) noexcept {
    for (int j = 0; j < In; ++j)
      for (int i = 0; i < H0; ++i) W[j * Hp + i] = p[j * H0 + i];
    p += H0 * In;
    for (int i = 0; i < H0; ++i) b[i] = p[i];
    p += H0;
    next.load(p);
  }
};

}  // namespace detail

template <class S, int In, int... Hidden>
class FixedMlp {
public:
  static constexpr int kInputs = In;
  static constexpr Index kNumParams = [] {
    constexpr int widths[] = {Hidden..., 0};
    Index n = 0, prev = In;
    for (std::size_t l = 0; l < sizeof...(Hidden); ++l) {
      n += Index(widths[l]) * prev + widths[l];
      prev = widths[l];
    }
    return n + prev;
  }();
  using Input = Eigen::Matrix<S, In, 1>;

  FixedMlp() = default;
  explicit FixedMlp(const Mlp<S>& net) { load(net); }

  // Same inputs and the same width of every hidden layer (the parameter count alone is not enough:
  // 4-185-1 and 4-30-30-1 both have 1,110 parameters).
  static bool matches(const Mlp<S>& net) noexcept {
    constexpr int widths[] = {Hidden..., 0};
    if (net.inputs() != In || net.num_layers() != int(sizeof...(Hidden))) return false;
    for (int l = 1; l <= net.num_layers(); ++l)
      if (net.width(l) != widths[l - 1]) return false;
    return net.num_params() == kNumParams;
  }

  // Copies the weights of a run-time-sized network; the architecture must match exactly.
  void load(const Mlp<S>& net) {
    if (!matches(net))
      PGNN_THROW("FixedMlp: architecture mismatch: the model has " + describe(net) + ", this real-time network is " +
                 describe_this());
    const S* p = net.params().data();
    layers_.load(p);
  }
  // Weight update without allocating; returns false, changing nothing, unless `net` has exactly
  // this architecture.
  bool set_params(const Mlp<S>& net) noexcept {
    if (!matches(net)) return false;
    const S* q = net.params().data();
    layers_.load(q);
    return true;
  }
  S operator()(const S* x) const noexcept { return layers_.template forward<In>(x); }

  static std::string describe_this() { return describe_shape(In, {Hidden...}); }

private:
  static std::string describe_shape(int in, const std::vector<int>& h) {
    std::string s = std::to_string(in);
    for (int w : h) s += "-" + std::to_string(w);
    return s + "-1";
  }
  static std::string describe(const Mlp<S>& net) { return describe_shape(net.inputs(), net.hidden()); }
  detail::FixedLayers<S, In, Hidden...> layers_;
};

}  // namespace pgnn
