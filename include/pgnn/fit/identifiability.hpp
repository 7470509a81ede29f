#pragma once
// Which parameters the data can identify: the rank of d f_M / d zeta over the data after scaling
// every column to unit norm, and the free directions (null space) in parameter space.
#include <cmath>
#include <sstream>
#include <string>
#include <vector>

#include <Eigen/QR>
#include <Eigen/SVD>

#include "../op/op_regularizer.hpp"  // default_rank_tolerance
#include "../types.hpp"

namespace pgnn {

template <class S>
struct Identifiability {
  std::vector<std::string> names;
  std::vector<bool> fixed;  // parameters held at known values (not analysed)
  int num_free = 0;         // parameters analysed
  int rank = 0;
  VectorX<S> singular_values;      // of the column-normalised Jacobian of the free parameters
  MatrixX<S> null_space;           // p x (num_free - rank), unit directions in parameter units
  std::vector<bool> identifiable;  // per parameter: unaffected by every free direction
  std::vector<bool> zero_column;   // per parameter: the data do not excite it at all

  int nullity() const noexcept { return num_free - rank; }
  bool full_rank() const noexcept { return nullity() == 0; }

  std::string report() const {
    std::ostringstream os;
    os << "rank " << rank << " of " << num_free << " free parameters";
    if (full_rank()) {
      os << ": all identifiable";
      return os.str();
    }
    os << "; not identifiable from this data:";
    for (std::size_t i = 0; i < names.size(); ++i)
      if (zero_column[i]) os << " " << names[i] << " (not excited)";
    for (Index c = 0; c < null_space.cols(); ++c) {
      os << "\n  free direction " << c + 1 << ":";
      for (Index i = 0; i < null_space.rows(); ++i) {
        const double v = static_cast<double>(null_space(i, c));
        if (std::abs(v) > 1e-3) os << " " << (v >= 0 ? "+" : "") << v << " d" << names[static_cast<std::size_t>(i)];
      }
    }
    os << "\n  identifiable individually:";
    bool any = false;
    for (std::size_t i = 0; i < names.size(); ++i)
      if (identifiable[i] && !fixed[i]) {
        os << " " << names[i];
        any = true;
      }
    if (!any) os << " none";
    return os.str();
  }
};

// J: N x p Jacobian of f_M with respect to zeta. Fixed parameters are excluded from the analysis.
template <class S>
Identifiability<S> analyze_identifiability(const MatrixX<S>& J, const std::vector<std::string>& names,
                                           const std::vector<bool>& fixed = {}, S rtol = default_rank_tolerance<S>()) {
  const Index p = J.cols();
  Identifiability<S> id;
  id.names = names;
  id.fixed = fixed.empty() ? std::vector<bool>(static_cast<std::size_t>(p), false) : fixed;
  id.zero_column.assign(static_cast<std::size_t>(p), false);
  std::vector<Index> free;
  for (Index i = 0; i < p; ++i)
    if (!id.fixed[static_cast<std::size_t>(i)]) free.push_back(i);
  id.num_free = static_cast<int>(free.size());
  MatrixX<S> Jn(J.rows(), static_cast<Index>(free.size()));
  VectorX<S> norms(static_cast<Index>(free.size()));
  S maxnorm = S(0);
  for (std::size_t c = 0; c < free.size(); ++c) {
    Jn.col(Index(c)) = J.col(free[c]);
    norms(Index(c)) = Jn.col(Index(c)).norm();
    maxnorm = norms(Index(c)) > maxnorm ? norms(Index(c)) : maxnorm;
  }
  for (std::size_t c = 0; c < free.size(); ++c) {
    // A column many orders below the others carries no information at this precision.
    if (!(norms(Index(c)) > rtol * maxnorm) || !(norms(Index(c)) > S(0))) {
      id.zero_column[static_cast<std::size_t>(free[c])] = true;
      Jn.col(Index(c)).setZero();
    } else {
      Jn.col(Index(c)) /= norms(Index(c));
    }
  }
  const Index q = Jn.cols();
  MatrixX<S> R;
  if (Jn.rows() >= q) {
    Eigen::HouseholderQR<MatrixX<S>> qr(Jn);
    R = qr.matrixQR().topRows(q).template triangularView<Eigen::Upper>();
  } else {
    R = Jn;
  }
  Eigen::JacobiSVD<MatrixX<S>> svd(R, Eigen::ComputeFullV);
  id.singular_values = svd.singularValues();
  const S smax = q > 0 ? id.singular_values(0) : S(0);
  id.rank = 0;
  for (Index i = 0; i < id.singular_values.size(); ++i)
    if (smax > S(0) && id.singular_values(i) > rtol * smax) ++id.rank;
  const Index nul = q - id.rank;
  id.null_space = MatrixX<S>::Zero(p, nul);
  for (Index c = 0; c < nul; ++c) {
    // Back to parameter units (divide by the column norms); zero columns map to themselves.
    VectorX<S> v = svd.matrixV().col(id.rank + c);
    for (std::size_t k = 0; k < free.size(); ++k) {
      const bool z = id.zero_column[static_cast<std::size_t>(free[k])];
      id.null_space(free[k], c) = z ? v(Index(k)) : v(Index(k)) / norms(Index(k));
    }
    id.null_space.col(c).normalize();
  }
  // Orthonormalise the null space in parameter units so the report and the projector agree.
  if (nul > 0) {
    Eigen::HouseholderQR<MatrixX<S>> qn(id.null_space);
    MatrixX<S> Q = MatrixX<S>::Identity(p, nul);
    Q.applyOnTheLeft(qn.householderQ());
    id.null_space = Q;
  }
  id.identifiable.assign(static_cast<std::size_t>(p), true);
  for (Index i = 0; i < p; ++i) {
    const S w = nul > 0 ? id.null_space.row(i).norm() : S(0);
    id.identifiable[static_cast<std::size_t>(i)] = !id.fixed[static_cast<std::size_t>(i)] && w < S(1e-6);
  }
  return id;
}

}  // namespace pgnn
