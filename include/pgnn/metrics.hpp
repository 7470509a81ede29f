#pragma once
// Error norms as used by Kon et al. (IFAC 2023): mean absolute (MA), root mean square (RMS) and
// infinity norm of a signal, the relative error ||u_hat - f|| / ||u_hat||, and the share of u_hat's
// variation about its mean that f explains.
#include <cmath>

#include "types.hpp"

namespace pgnn {

template <class Derived>
double ma(const Eigen::MatrixBase<Derived>& e) {
  return e.size() ? static_cast<double>(e.cwiseAbs().sum()) / double(e.size()) : 0.0;
}
template <class Derived>
double rms(const Eigen::MatrixBase<Derived>& e) {
  return e.size() ? std::sqrt(static_cast<double>(e.squaredNorm()) / double(e.size())) : 0.0;
}
template <class Derived>
double inf_norm(const Eigen::MatrixBase<Derived>& e) {
  return e.size() ? static_cast<double>(e.cwiseAbs().maxCoeff()) : 0.0;
}
template <class A, class B>
double relative_error(const Eigen::MatrixBase<A>& u, const Eigen::MatrixBase<B>& f) {
  const double n = static_cast<double>(u.norm());
  return n > 0 ? static_cast<double>((u - f).norm()) / n : 0.0;
}

// 1 - ||u - f||^2 / ||u - mean(u)||^2: 0 for the mean alone (an offset explains nothing of the
// variation), below 0 for a prediction worse than the mean; 0 for a constant u.
template <class A, class B>
double explained_variance(const Eigen::MatrixBase<A>& u, const Eigen::MatrixBase<B>& f) {
  if (u.size() == 0) return 0.0;
  const double mean = static_cast<double>(u.sum()) / double(u.size());
  double var = 0, res = 0;
  for (Index k = 0; k < u.size(); ++k) {
    var += std::pow(double(u(k)) - mean, 2);
    res += std::pow(double(u(k)) - double(f(k)), 2);
  }
  return var > 0 ? 1 - res / var : 0.0;
}

struct Norms {
  double ma = 0, rms = 0, inf = 0;
};
template <class Derived>
Norms norms(const Eigen::MatrixBase<Derived>& e) {
  return Norms{ma(e), rms(e), inf_norm(e)};
}

}  // namespace pgnn
