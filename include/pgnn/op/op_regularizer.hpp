#pragma once
// Orthogonal-projection (OP) regularizer (Kon et al., IFAC 2023): R(phi) = || U1^T g_phi ||^2,
// where U1 (N x r) is an orthonormal basis of the image of the physical model's columns over the
// training data. It penalises the part of the network output that the physical model could
// explain, so the network learns only what the physics cannot express.
//
// U1 comes from a thin Householder QR of the column-normalised matrix (O(N p^2)) followed by an
// SVD of the small p x p factor; no N x N matrix (nor U2) is ever formed.
// Rank tolerance: after scaling every column to unit 2-norm, singular values below
// rtol * sigma_max are dropped; rtol defaults to sqrt(machine epsilon) (1.5e-8 double, 3.5e-4 float).
#include <cmath>
#include <limits>
#include <string>

#include <Eigen/Householder>
#include <Eigen/QR>
#include <Eigen/SVD>

#include "../error.hpp"
#include "../types.hpp"

namespace pgnn {

// Which physical subspace the regularizer keeps the network out of.
enum class OpSubspace {
  regressor,  // span of X_zn0: the paper's choice (3 columns for the roll axis at fixed [y, z])
  tangent,    // span of d f_M / d zeta at zeta0 (for the roll axis: qdd, cos q, sin q, qd)
};

inline const char* op_subspace_name(OpSubspace s) noexcept { return s == OpSubspace::regressor ? "regressor" : "tangent"; }

template <class S>
S default_rank_tolerance() noexcept {
  return std::sqrt(std::numeric_limits<S>::epsilon());
}

template <class S>
struct OpBasis {
  MatrixX<S> U1;               // N x r, orthonormal columns
  VectorX<S> singular_values;  // of the column-normalised matrix, descending
  int rank = 0;
  S rtol = default_rank_tolerance<S>();

  static OpBasis from_columns(const MatrixX<S>& X, S rtol = default_rank_tolerance<S>()) {
    if (X.rows() < X.cols())
      PGNN_THROW("OP regularizer: need at least as many samples (" + std::to_string(X.rows()) + ") as physical columns (" +
                 std::to_string(X.cols()) + ")");
    if (!X.allFinite()) PGNN_THROW("OP regularizer: the physical regressor has non-finite entries");
    OpBasis b;
    b.rtol = rtol;
    MatrixX<S> Xn = X;
    for (Index j = 0; j < Xn.cols(); ++j) {
      const S n = Xn.col(j).norm();
      if (n > S(0)) Xn.col(j) /= n;  // an all-zero column adds nothing to the span
    }
    const Index N = Xn.rows(), p = Xn.cols();
    Eigen::HouseholderQR<MatrixX<S>> qr(Xn);
    const MatrixX<S> R = qr.matrixQR().topRows(p).template triangularView<Eigen::Upper>();
    Eigen::JacobiSVD<MatrixX<S>> svd(R, Eigen::ComputeFullU);
    b.singular_values = svd.singularValues();
    const S smax = p > 0 ? b.singular_values(0) : S(0);
    b.rank = 0;
    for (Index i = 0; i < p; ++i)
      if (b.singular_values(i) > rtol * smax && smax > S(0)) ++b.rank;
    // Thin Q (N x p) by applying the Householder reflectors to the first p unit vectors.
    MatrixX<S> Q = MatrixX<S>::Identity(N, p);
    Q.applyOnTheLeft(qr.householderQ());
    b.U1 = Q * svd.matrixU().leftCols(b.rank);
    return b;
  }

  Index samples() const noexcept { return U1.rows(); }
  VectorX<S> coefficients(const Eigen::Ref<const VectorX<S>>& g) const { return U1.transpose() * g; }
  S penalty(const Eigen::Ref<const VectorX<S>>& g) const { return coefficients(g).squaredNorm(); }
  VectorX<S> penalty_gradient(const Eigen::Ref<const VectorX<S>>& g) const { return S(2) * (U1 * coefficients(g)); }
  // || P_U1 g || / || g ||: the part of g inside the physical subspace.
  S fraction_inside(const Eigen::Ref<const VectorX<S>>& g) const {
    const S n = g.norm();
    return n > S(0) ? coefficients(g).norm() / n : S(0);
  }
};

}  // namespace pgnn
