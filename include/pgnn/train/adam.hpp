#pragma once
// Adam (Kingma & Ba) on a flat parameter vector. The optimizer only updates parameters; the
// training loop, batching, early stopping and callbacks live in trainer.hpp.
#include <cmath>

#include "../types.hpp"

namespace pgnn {

template <class S>
struct AdamOptions {
  S learning_rate = S(1e-3);
  S beta1 = S(0.9);
  S beta2 = S(0.999);
  S epsilon = S(1e-8);
};

template <class S>
class Adam {
public:
  Adam() = default;
  Adam(Index n, const AdamOptions<S>& o) : opt_(o), m_(VectorX<S>::Zero(n)), v_(VectorX<S>::Zero(n)) {}

  // The step Adam would take for this gradient (theta <- theta + step).
  const VectorX<S>& step(const VectorX<S>& grad) {
    ++t_;
    m_ = opt_.beta1 * m_ + (S(1) - opt_.beta1) * grad;
    v_ = opt_.beta2 * v_ + (S(1) - opt_.beta2) * grad.cwiseAbs2();
    const S c1 = S(1) - std::pow(opt_.beta1, S(t_)), c2 = S(1) - std::pow(opt_.beta2, S(t_));
    step_ = -opt_.learning_rate * (m_ / c1).cwiseQuotient(((v_ / c2).cwiseSqrt().array() + opt_.epsilon).matrix());
    return step_;
  }
  long iterations() const noexcept { return t_; }
  const AdamOptions<S>& options() const noexcept { return opt_; }

private:
  AdamOptions<S> opt_{};
  VectorX<S> m_, v_, step_;
  long t_ = 0;
};

}  // namespace pgnn
