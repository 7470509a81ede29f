#pragma once
// Error norms as used by Kon et al. (IFAC 2023): mean absolute (MA), root mean square (RMS) and
// infinity norm of a signal, and the relative error ||u_hat - f|| / ||u_hat||.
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

struct Norms {
  double ma = 0, rms = 0, inf = 0;
};
template <class Derived>
Norms norms(const Eigen::MatrixBase<Derived>& e) {
  return Norms{ma(e), rms(e), inf_norm(e)};
}

}  // namespace pgnn
