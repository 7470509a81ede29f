#pragma once
// Compile-time-sized tanh MLP for the real-time path: FixedMlp<S, In, H1, H2, ...> has In inputs,
// tanh hidden layers of widths H1, H2, ... and a linear output without bias. Weights are fixed-size
// Eigen members (no heap); evaluation is noexcept and uses the same tanh kernel as training.
#include <string>
#include <vector>

#include "../error.hpp"
#include "mlp.hpp"
#include "tanh.hpp"

namespace pgnn {
namespace detail {

template <class S, int In, int... H>
struct FixedLayers;

template <class S, int In>
struct FixedLayers<S, In> {
  Eigen::Matrix<S, In, 1> w_out = Eigen::Matrix<S, In, 1>::Zero();
  S forward(const Eigen::Matrix<S, In, 1>& x) const noexcept { return w_out.dot(x); }
  void load(const S*& p) noexcept {
    w_out = Eigen::Map<const Eigen::Matrix<S, In, 1>>(p);
    p += In;
  }
};

template <class S, int In, int H0, int... H>
struct FixedLayers<S, In, H0, H...> {
  Eigen::Matrix<S, H0, In> W = Eigen::Matrix<S, H0, In>::Zero();
  Eigen::Matrix<S, H0, 1> b = Eigen::Matrix<S, H0, 1>::Zero();
  FixedLayers<S, H0, H...> next;
  S forward(const Eigen::Matrix<S, In, 1>& x) const noexcept {
    Eigen::Matrix<S, H0, 1> h;
    h.noalias() = W * x;
    h += b;
    tanh_inplace(h.data(), H0);
    return next.forward(h);
  }
  void load(const S*& p) noexcept {
    W = Eigen::Map<const Eigen::Matrix<S, H0, In>>(p);
    p += H0 * In;
    b = Eigen::Map<const Eigen::Matrix<S, H0, 1>>(p);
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

  static bool matches(const Mlp<S>& net) noexcept {
    const std::vector<int> want{Hidden...};
    return net.inputs() == In && net.hidden() == want;
  }

  // Copies the weights of a run-time-sized network; the architecture must match exactly.
  void load(const Mlp<S>& net) {
    if (!matches(net)) PGNN_THROW("FixedMlp: architecture mismatch: the model has " + describe(net) + ", this real-time network is " + describe_this());
    const S* p = net.params().data();
    layers_.load(p);
  }
  // Real-time weight update from a flat parameter vector of the right size.
  bool set_params(const VectorX<S>& p) noexcept {
    if (p.size() != kNumParams) return false;
    const S* q = p.data();
    layers_.load(q);
    return true;
  }
  S operator()(const S* x) const noexcept { return layers_.forward(Eigen::Map<const Input>(x)); }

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
