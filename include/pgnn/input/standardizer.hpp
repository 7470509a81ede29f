#pragma once
// Per-feature affine standardisation x -> (x - mean) / scale, part of a trained model.
#include <cmath>

#include "../error.hpp"
#include "../types.hpp"

namespace pgnn {

template <class S>
struct Standardizer {
  VectorX<S> mean, scale;

  // Statistics over the columns of X (features x samples). A constant feature keeps scale 1.
  static Standardizer fit(const MatrixX<S>& X) {
    if (X.cols() == 0) PGNN_THROW("Standardizer::fit: no samples");
    Standardizer s;
    s.mean = X.rowwise().mean();
    s.scale.resize(X.rows());
    for (Index i = 0; i < X.rows(); ++i) {
      const S var = (X.row(i).array() - s.mean(i)).square().mean();
      const S sd = std::sqrt(var);
      s.scale(i) = sd > S(1e-12) * (S(1) + std::abs(s.mean(i))) ? sd : S(1);
    }
    return s;
  }
  static Standardizer identity(Index n) { return Standardizer{VectorX<S>::Zero(n), VectorX<S>::Ones(n)}; }

  MatrixX<S> apply(const MatrixX<S>& X) const { return ((X.colwise() - mean).array().colwise() / scale.array()).matrix(); }
  template <class In, class Out>
  void apply_one(const In& x, Out& out) const noexcept {
    for (Index i = 0; i < mean.size(); ++i) out[i] = (x[i] - mean(i)) / scale(i);
  }
};

}  // namespace pgnn
