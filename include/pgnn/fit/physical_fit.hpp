#pragma once
// Best physical fit: least squares of f_M(zeta) to the measured input.
//  1. For every candidate zeta_n (the initial one and an optional grid), solve the linear least
//     squares problem for zeta_l: variable projection, used to pick a start.
//  2. Refine all free parameters jointly with Levenberg-Marquardt. Steps are minimum-norm
//     (truncated SVD of the column-scaled Jacobian), so a direction the data cannot identify is
//     never moved along: free directions keep their initial value. Non-negative parameters are
//     kept >= 0 by projection with an active set.
//  3. Identifiability of the result, and standard errors from sigma^2 (J^T J)^+ (white-noise
//     assumption; with autocorrelated residuals they are optimistic), computed from the SVD of
//     the column-scaled J itself (QR, then SVD of R), not from J^T J, whose condition number is
//     the square of J's. A parameter held at its bound is conditioned on (like a fixed one): it
//     gets no standard error (0, at_bound set) and is left out of the others' covariance.
// A rank deficiency beyond the model's structural one (e.g. a record without motion) is an error
// that names the parameters and directions.
// With an observation map (preprocess/observation.hpp) the model is evaluated on the map's full-rate motion
// and every column goes through the map before it is compared with u: the least squares of the
// filtered model to the filtered input (IDIM-LS's parallel decimation), for any model.
#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include <Eigen/QR>
#include <Eigen/SVD>

#include "../error.hpp"
#include "../models/augmented_model.hpp"
#include "identifiability.hpp"
#include "../preprocess/observation.hpp"

namespace pgnn {

template <class S>
struct PhysicalFitOptions {
  std::vector<int> fixed;   // indices of zeta held at their initial value
  bool nonnegative = true;  // keep the model's non-negative parameters >= 0
  int max_iterations = 100;
  S tolerance = std::numeric_limits<S>::epsilon() * S(100);
  S rank_rtol = default_rank_tolerance<S>();
  std::vector<VectorX<S>> zn_candidates;  // extra starting points for zeta_n
  bool allow_structural_nullity = true;   // the model's known free directions are not an error
  ObservationMap<S> observation;          // parallel filtering: u is compared with observation.apply(f_M(full))
};

template <class S>
struct PhysicalFit {
  VectorX<S> zeta;
  VectorX<S> std_error;        // +inf where not identifiable, 0 where fixed or at its bound
  std::vector<bool> at_bound;  // per parameter: held at its bound (0) by the non-negativity
  S rss = S(0);
  S rms = S(0);
  Index samples = 0;
  int iterations = 0;
  Identifiability<S> identifiability;
};

namespace detail {

// Minimum-norm damped least-squares step for min ||J d - r||, columns scaled to unit norm.
template <class S>
VectorX<S> min_norm_step(const MatrixX<S>& J, const VectorX<S>& r, S mu, S rtol) {
  const Index p = J.cols();
  VectorX<S> norms(p);
  MatrixX<S> Jn = J;
  for (Index j = 0; j < p; ++j) {
    norms(j) = Jn.col(j).norm();
    if (norms(j) > S(0)) Jn.col(j) /= norms(j);
  }
  Eigen::HouseholderQR<MatrixX<S>> qr(Jn);
  const VectorX<S> c = (qr.householderQ().adjoint() * r).head(p);
  const MatrixX<S> R = qr.matrixQR().topRows(p).template triangularView<Eigen::Upper>();
  Eigen::JacobiSVD<MatrixX<S>> svd(R, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const VectorX<S>& sv = svd.singularValues();
  const S smax = p > 0 ? sv(0) : S(0);
  VectorX<S> w = svd.matrixU().transpose() * c;
  for (Index i = 0; i < p; ++i) w(i) = (sv(i) > rtol * smax && smax > S(0)) ? w(i) * sv(i) / (sv(i) * sv(i) + mu) : S(0);
  VectorX<S> d = svd.matrixV() * w;
  for (Index j = 0; j < p; ++j) d(j) = norms(j) > S(0) ? d(j) / norms(j) : S(0);
  return d;
}

}  // namespace detail

template <class Base>
PhysicalFit<typename Base::Scalar> fit_physical(const AugmentedModel<Base>& model, const Motion<typename Base::Scalar>& m,
                                                const VectorX<typename Base::Scalar>& u,
                                                const VectorX<typename Base::Scalar>& zeta_init,
                                                const PhysicalFitOptions<typename Base::Scalar>& opt = {}) {
  using S = typename Base::Scalar;
  const int p = model.num_params(), nl = model.num_linear(), nn = model.num_nonlinear();
  if (zeta_init.size() != p)
    PGNN_THROW("fit_physical: expected " + std::to_string(p) + " initial parameters, got " + std::to_string(zeta_init.size()));
  if (u.size() != m.size()) PGNN_THROW("fit_physical: input and motion have different lengths");
  if (m.size() < p) PGNN_THROW("fit_physical: need at least " + std::to_string(p) + " samples, got " + std::to_string(m.size()));
  if (!u.allFinite() || !m.q.allFinite() || !m.qd.allFinite() || !m.qdd.allFinite())
    PGNN_THROW("fit_physical: the data contain non-finite values");
  std::vector<bool> fixed(static_cast<std::size_t>(p), false);
  for (int i : opt.fixed) {
    if (i < 0 || i >= p) PGNN_THROW("fit_physical: fixed parameter index " + std::to_string(i) + " out of range");
    fixed[static_cast<std::size_t>(i)] = true;
  }
  auto bounded = [&](int i) { return opt.nonnegative && model.nonnegative(i); };
  // The model's columns on the rows of u: on m, or through the observation map.
  const ObservationMap<S>& ob = opt.observation;
  auto evaluate = [&](const VectorX<S>& z) -> VectorX<S> { return observed_prediction(model, z, ob, m); };
  auto jacobian = [&](const VectorX<S>& z) -> MatrixX<S> { return observed_jacobian(model, z, ob, m); };
  auto regressor = [&](const VectorX<S>& zn) -> MatrixX<S> {
    return ob ? ob.columns(model.regressor(ob.full, zn)) : model.regressor(m, zn);
  };
  if (ob) {
    if (!ob.full.q.allFinite() || !ob.full.qd.allFinite() || !ob.full.qdd.allFinite())
      PGNN_THROW("fit_physical: the observation map's full-rate motion contains non-finite values");
    if (ob.apply(VectorX<S>::Zero(ob.full.size())).size() != u.size())
      PGNN_THROW("fit_physical: the observation map gives a different number of rows than the input");
  }

  // 1. Variable projection over the zeta_n candidates (plain linear least squares in zeta_l).
  VectorX<S> zeta = zeta_init;
  {
    std::vector<VectorX<S>> cands{zeta_init.tail(nn)};
    for (const auto& c : opt.zn_candidates) {
      if (c.size() != nn) PGNN_THROW("fit_physical: a zeta_n candidate has the wrong size");
      cands.push_back(c);
    }
    S best = std::numeric_limits<S>::infinity();
    for (const auto& zn : cands) {
      VectorX<S> z = zeta_init;
      z.tail(nn) = zn;
      const MatrixX<S> X = regressor(zn);
      VectorX<S> r = u;
      std::vector<Index> freel;
      for (int i = 0; i < nl; ++i) {
        if (fixed[static_cast<std::size_t>(i)]) r -= X.col(i) * z(i);
        else freel.push_back(i);
      }
      if (!freel.empty()) {
        MatrixX<S> Xf(X.rows(), Index(freel.size()));
        for (std::size_t c = 0; c < freel.size(); ++c) Xf.col(Index(c)) = X.col(freel[c]);
        const VectorX<S> d = detail::min_norm_step<S>(Xf, r, S(0), opt.rank_rtol);
        for (std::size_t c = 0; c < freel.size(); ++c) z(freel[c]) = d(Index(c));
      }
      for (int i = 0; i < nl; ++i)
        if (bounded(i) && z(i) < S(0)) z(i) = S(0);
      const S rss = (u - evaluate(z)).squaredNorm();
      if (rss < best) {
        best = rss;
        zeta = z;
      }
    }
  }

  // 2. Projected Levenberg-Marquardt on all free parameters.
  PhysicalFit<S> out;
  VectorX<S> r = u - evaluate(zeta);
  S rss = r.squaredNorm();
  S mu = S(0);
  int it = 0;
  for (; it < opt.max_iterations; ++it) {
    const MatrixX<S> J = jacobian(zeta);
    const VectorX<S> grad = J.transpose() * r;  // descent direction of rss is +grad
    std::vector<Index> act;
    for (int i = 0; i < p; ++i) {
      if (fixed[static_cast<std::size_t>(i)]) continue;
      if (bounded(i) && zeta(i) <= S(0) && grad(i) <= S(0)) continue;  // held at its bound
      act.push_back(i);
    }
    if (act.empty()) break;
    MatrixX<S> Ja(J.rows(), Index(act.size()));
    for (std::size_t c = 0; c < act.size(); ++c) Ja.col(Index(c)) = J.col(act[c]);
    bool accepted = false;
    for (int tries = 0; tries < 30 && !accepted; ++tries) {
      const VectorX<S> d = detail::min_norm_step<S>(Ja, r, mu, opt.rank_rtol);
      VectorX<S> z = zeta;
      for (std::size_t c = 0; c < act.size(); ++c) z(act[c]) += d(Index(c));
      for (int i = 0; i < p; ++i)
        if (bounded(i) && z(i) < S(0)) z(i) = S(0);
      const VectorX<S> rn = u - evaluate(z);
      const S rssn = rn.squaredNorm();
      if (std::isfinite(static_cast<double>(rssn)) && rssn <= rss) {
        const S drop = rss - rssn;
        zeta = z;
        r = rn;
        rss = rssn;
        mu = mu / S(10);
        accepted = true;
        if (drop <= opt.tolerance * (rss + std::numeric_limits<S>::min())) it = opt.max_iterations;  // converged
      } else {
        mu = mu > S(0) ? mu * S(10) : S(1e-6);
      }
    }
    if (!accepted) break;
  }
  out.iterations = it > opt.max_iterations ? opt.max_iterations : it;

  // 3. Identifiability and standard errors.
  const MatrixX<S> J = jacobian(zeta);
  out.identifiability = analyze_identifiability<S>(J, model.parameter_names(), fixed, opt.rank_rtol);
  const int allowed = opt.allow_structural_nullity ? Base::kStructuralNullity : 0;
  if (out.identifiability.nullity() > allowed)
    PGNN_THROW("fit_physical: the data cannot identify the physical model (" + out.identifiability.report() +
               "). Record more varied motion, fix known parameters, or drop the unexcited terms.");
  out.zeta = zeta;
  out.rss = rss;
  out.samples = m.size();
  out.rms = std::sqrt(rss / S(m.size()));
  out.std_error = VectorX<S>::Zero(p);
  out.at_bound.assign(std::size_t(p), false);
  {
    // Active bounds: at 0 with the residual pulling further down (the LM projection held it).
    const VectorX<S> grad = J.transpose() * r;
    std::vector<Index> freei;
    for (int i = 0; i < p; ++i) {
      if (fixed[static_cast<std::size_t>(i)]) continue;
      if (bounded(i) && zeta(i) <= S(0) && grad(i) <= S(0)) {
        out.at_bound[std::size_t(i)] = true;
        continue;
      }
      freei.push_back(i);
    }
    const Index q = Index(freei.size());
    MatrixX<S> Jf(J.rows(), q);
    for (std::size_t c = 0; c < freei.size(); ++c) Jf.col(Index(c)) = J.col(freei[c]);
    const Index dof = m.size() - out.identifiability.rank;
    const S sigma2 = dof > 0 ? rss / S(dof) : S(0);
    // Covariance sigma^2 V S^-2 V^T of the column-scaled J_f = Q U S V^T, truncated like the rank.
    VectorX<S> norms(q);
    for (Index j = 0; j < q; ++j) {
      norms(j) = Jf.col(j).norm();
      if (norms(j) > S(0)) Jf.col(j) /= norms(j);
    }
    if (q > 0) {
      Eigen::HouseholderQR<MatrixX<S>> qr(Jf);
      const MatrixX<S> R = qr.matrixQR().topRows(q).template triangularView<Eigen::Upper>();
      Eigen::JacobiSVD<MatrixX<S>> svd(R, Eigen::ComputeFullV);
      const VectorX<S>& sv = svd.singularValues();
      MatrixX<S> Vs = svd.matrixV();
      for (Index i = 0; i < sv.size(); ++i) Vs.col(i) *= (sv(i) > opt.rank_rtol * sv(0)) ? S(1) / sv(i) : S(0);
      for (std::size_t c = 0; c < freei.size(); ++c) {
        const Index i = freei[c];
        if (!out.identifiability.identifiable[static_cast<std::size_t>(i)] || !(norms(Index(c)) > S(0)))
          out.std_error(i) = std::numeric_limits<S>::infinity();
        else out.std_error(i) = std::sqrt(sigma2 * Vs.row(Index(c)).squaredNorm()) / norms(Index(c));
      }
    }
  }
  return out;
}

}  // namespace pgnn
