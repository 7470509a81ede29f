#pragma once
// A robust physical fit: a good start from the model's linear sub-problem, then fit_physical.
//
// The roll axis u = M qdd + m g cos(phi) (y cos q - z sin q) + d qd (+ effect columns) is linear in
// c = [M, d, a = m y, b = m z, effect amplitudes], the identifiable combinations. Solving that linear
// least-squares problem gives the global optimum of the fit whatever the initial guess; it is then
// mapped back to zeta = [m, J_xx, d, y, z] with m from the guess (m is the structurally free
// direction), raised when needed so that J_xx = M - (a^2 + b^2) / m is not negative. A local
// start from a fixed guess instead can end at J_xx = 0 and m y, m z far from the optimum (a
// pendulum log: 36 % relative error, against 7 % from this start).
// Models linear in their parameters (the linear axis) need no start: fit_physical solves them.
//
//   const PhysicalFit<double> fit = starting_fit(model, motion, u, z0, options);
//   const VectorX<double> z = starting_point(model, motion, u, z0, fixed);   // the start alone
#include <cmath>
#include <vector>

#include <Eigen/QR>

#include "../models/augmented_model.hpp"
#include "../models/roll_axis_model.hpp"
#include "physical_fit.hpp"

namespace pgnn {

// Generic model: the guess itself.
template <class Base>
VectorX<typename Base::Scalar> starting_point(const AugmentedModel<Base>& /*model*/, const Motion<typename Base::Scalar>& /*m*/,
                                              const VectorX<typename Base::Scalar>& /*u*/,
                                              const VectorX<typename Base::Scalar>& zeta0, const std::vector<int>& /*fixed*/) {
  return zeta0;
}

// Roll axis: the linear sub-problem in (M, d, m y, m z, effects). Parameters in `fixed` keep their
// value from zeta0; with y or z fixed the problem is not linear in the rest and zeta0 is returned.
template <class S>
VectorX<S> starting_point(const AugmentedModel<RollAxisModel<S>>& model, const Motion<S>& m, const VectorX<S>& u,
                          const VectorX<S>& zeta0, const std::vector<int>& fixed) {
  const int nl = model.num_linear(), p = model.num_params();
  if (zeta0.size() != p || u.size() != m.size() || m.size() < p) return zeta0;
  std::vector<bool> fx(static_cast<std::size_t>(p), false);
  for (int i : fixed)
    if (i >= 0 && i < p) fx[static_cast<std::size_t>(i)] = true;
  if (fx[static_cast<std::size_t>(nl)] || fx[static_cast<std::size_t>(nl + 1)]) return zeta0;  // y or z held
  const S gc = model.base.gravity() * std::cos(model.base.phi());
  if (!(std::abs(gc) > S(0))) return zeta0;  // no gravity term: m y, m z do not enter f

  // Columns of [M, d, a, b, effect amplitudes]; the effect columns do not depend on y, z.
  const Index n = m.size();
  const int ne = nl - RollAxisModel<S>::kLinear;
  const MatrixX<S> X = model.regressor(m, zeta0.tail(2));
  MatrixX<S> A(n, 4 + ne);
  A.col(0) = m.qdd;
  A.col(1) = m.qd;
  A.col(2) = gc * m.q.array().cos().matrix();
  A.col(3) = -gc * m.q.array().sin().matrix();
  if (ne > 0) A.rightCols(ne) = X.middleCols(RollAxisModel<S>::kLinear, ne);
  // Held d and effect amplitudes move to the right-hand side; M is free unless m and J_xx both are.
  VectorX<S> r = u;
  std::vector<Index> cols;
  const bool m_fixed = fx[0], j_fixed = fx[1];
  if (m_fixed && j_fixed) return zeta0;  // M known: the rest is solved by fit_physical directly
  cols.push_back(0);
  if (fx[2]) r -= A.col(1) * zeta0(2);
  else cols.push_back(1);
  cols.push_back(2);
  cols.push_back(3);
  for (int e = 0; e < ne; ++e) {
    if (fx[static_cast<std::size_t>(3 + e)]) r -= A.col(4 + e) * zeta0(3 + e);
    else cols.push_back(4 + e);
  }
  MatrixX<S> Af(n, Index(cols.size()));
  for (std::size_t c = 0; c < cols.size(); ++c) Af.col(Index(c)) = A.col(cols[c]);
  const VectorX<S> sol = Af.completeOrthogonalDecomposition().solve(r);
  if (!sol.allFinite()) return zeta0;
  VectorX<S> c = VectorX<S>::Zero(4 + ne);
  for (std::size_t k = 0; k < cols.size(); ++k) c(cols[k]) = sol(Index(k));

  const S M = c(0), a = c(2), b = c(3), ab2 = a * a + b * b;
  VectorX<S> z = zeta0;
  S mass = zeta0(0);
  if (j_fixed) {
    // M = J_xx + (a^2 + b^2) / m fixes m.
    if (!(M - zeta0(1) > S(0)) || !(ab2 > S(0))) return zeta0;
    mass = ab2 / (M - zeta0(1));
  } else if (!m_fixed) {
    if (!(mass > S(0))) mass = S(1);
    if (M > S(0) && ab2 / mass > M) mass = ab2 / M;  // the smallest m with J_xx >= 0
  }
  if (!(mass > S(0))) return zeta0;
  z(0) = mass;
  if (!j_fixed) z(1) = std::max(S(0), M - ab2 / mass);
  if (!fx[2]) z(2) = c(1);
  for (int e = 0; e < ne; ++e)
    if (!fx[static_cast<std::size_t>(3 + e)]) z(3 + e) = c(4 + e);
  z(nl) = a / mass;
  z(nl + 1) = b / mass;
  return z;
}

// fit_physical from starting_point: the physical fit used by `pgnn fit` and `pgnn discover`.
template <class Base>
PhysicalFit<typename Base::Scalar> starting_fit(const AugmentedModel<Base>& model, const Motion<typename Base::Scalar>& m,
                                                const VectorX<typename Base::Scalar>& u,
                                                const VectorX<typename Base::Scalar>& zeta0,
                                                const PhysicalFitOptions<typename Base::Scalar>& opt = {}) {
  return fit_physical(model, m, u, starting_point(model, m, u, zeta0, opt.fixed), opt);
}

}  // namespace pgnn
