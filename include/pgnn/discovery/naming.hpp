#pragma once
// Naming: which candidate explains the residual that the current model leaves?
//  1. Every candidate's columns are projected onto the orthogonal complement of the current
//     model's tangent space d f_M / d zeta (free parameters) over the training rows (OpBasis).
//     Identifiability is a statistical decision, not a fixed share of the norm: a column that
//     keeps a fraction f of its norm outside the span is testable when an effect along it as large
//     as the noise (RMS = sigma) would leave an outside part estimable above the noise, i.e.
//     f sqrt(N / tau) > z_detect (N training rows, tau the noise's integrated autocorrelation time
//     from its long-run variance). Below that the candidate is "not identifiable from this data
//     (absorbed by ...)"; testable columns with f < weak_fraction are "weakly identifiable" and
//     still go through the same test as every other candidate.
//  2. Score: the fraction of the projected residual's energy the candidate removes, maximised
//     over its parameter grid (then refined by golden section for the winner).
//  3. Calibrated decision: a circular block bootstrap of the residual left after removing the best
//     candidate (the noise estimate under the alternative), re-projected off the tangent space.
//     Each replicate repeats the whole search (every candidate, every grid point), so the null
//     accounts for autocorrelation and for the search over the nonlinear parameters. Each
//     candidate's statistic is normalised by its own bootstrap median; the family statistic is the
//     maximum over candidates, giving a family-wise p-value for "something is missing".
#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

#include <Eigen/SVD>

#include "../nn/random.hpp"
#include "../op/op_regularizer.hpp"
#include "../rows.hpp"
#include "candidates.hpp"
#include "localisation.hpp"

namespace pgnn::discovery {

struct NamingOptions {
  double alpha = 0.01;         // family-wise, per step (the loop stops at the first non-significant step)
  int replicates = 199;        // bootstrap replicates; p >= 1 / (replicates + 1)
  Index block_length = 0;      // 0: 4 x the integrated autocorrelation time, at least 10
  double detect_alpha = 0.01;  // identifiability: f sqrt(N / tau) > z(1 - detect_alpha / 2)
  double weak_fraction = 0.5;  // testable but less than this share outside the span: "weakly identifiable"
  std::uint64_t seed = 12345;
  int refine_iterations = 30;
  int null_cleanup = 3;  // candidates removed from the residual before it is resampled
  double container_share =
      0.2;  // a containing kind is named in the winner's place when it removes this share of what the winner leaves
};

template <class S>
struct CandidateScore {
  int candidate = -1;
  std::string name;
  bool identifiable = true;
  std::string absorbed_by;            // when not identifiable (or weakly: the parameters it overlaps)
  double outside_fraction = 1;        // best ||P_perp C|| / ||C|| over the grid (min over columns)
  bool weak = false;                  // testable, but outside_fraction < weak_fraction at the best point
  ParamPoint<S> p{};                  // best parameter point
  double fraction = 0;                // share of the projected residual's energy removed
  double gain = 0;                    // error removed (sum of squares) on the training rows
  double z = 0;                       // fraction / bootstrap median
  double score = 0;                   // (fraction - its own 1 - alpha bootstrap quantile) / columns
  double p_value = 1;                 // own (max over its grid) bootstrap p-value
  std::vector<bool> column_absorbed;  // per amplitude column at the best point
};

template <class S>
struct NamingResult {
  std::vector<CandidateScore<S>> scores;
  int winner = -1;  // index into scores, or -1: nothing significant
  double family_p = 1;
  double family_statistic = 0;
  double family_critical = 0;  // 1 - alpha bootstrap quantile of the family statistic
  Index block_length = 0;
  int replicates = 0;
  double span_tolerance = 0;   // outside fraction a column needs to be testable (see NamingOptions)
  double residual_energy = 0;  // ||P_perp r||^2 on the training rows
  double noise_energy = 0;     // its expectation under noise alone: (N - rank) sigma^2, sigma of the
                               // residual with the best candidates' fits removed
  double excess() const { return residual_energy - noise_energy; }
};

namespace detail {

// Orthonormal basis of the part of C outside span(U); columns kept where the projected,
// normalised column's singular value exceeds tol. Also reports per-column absorption.
template <class S>
struct Projected {
  MatrixX<S> Q;
  double outside = 0;
  std::vector<bool> column_absorbed;
};
// The whole projected basis (every direction, with its singular value) and each normalised
// column's outside fraction; select() keeps what a tolerance allows.
template <class S>
struct ProjectedFull {
  MatrixX<S> Uf;
  VectorX<S> sv;
  std::vector<double> frac;
};
template <class S>
ProjectedFull<S> project_full(const MatrixX<S>& U, const MatrixX<S>& C) {
  ProjectedFull<S> pf;
  MatrixX<S> P = C;
  for (Index j = 0; j < P.cols(); ++j) {
    const S nj = P.col(j).norm();
    if (nj > S(0)) P.col(j) /= nj;
  }
  std::vector<bool> zero(std::size_t(P.cols()));
  for (Index j = 0; j < P.cols(); ++j) zero[std::size_t(j)] = !(P.col(j).norm() > S(0));
  if (U.cols() > 0) P -= U * (U.transpose() * P);
  for (Index j = 0; j < P.cols(); ++j) pf.frac.push_back(zero[std::size_t(j)] ? 0.0 : double(P.col(j).norm()));
  Eigen::JacobiSVD<MatrixX<S>> svd(P, Eigen::ComputeThinU);
  pf.Uf = svd.matrixU();
  pf.sv = svd.singularValues();
  return pf;
}
template <class S>
Projected<S> select(const ProjectedFull<S>& pf, double tol) {
  Projected<S> pr;
  pr.outside = 1;
  for (double f : pf.frac) {
    pr.column_absorbed.push_back(!(f > tol));
    pr.outside = std::min(pr.outside, f);
  }
  int r = 0;
  for (Index i = 0; i < pf.sv.size(); ++i)
    if (double(pf.sv(i)) > tol) ++r;
  pr.Q = pf.Uf.leftCols(r);
  if (r == 0) pr.outside = 0;
  return pr;
}
template <class S>
Projected<S> project_out(const MatrixX<S>& U, const MatrixX<S>& C, double tol) {
  return select(project_full(U, C), tol);
}

// Which tangent-space parameters absorb the column c (largest shares of its least-squares fit).
template <class S>
std::string absorbed_by(const MatrixX<S>& T, const std::vector<std::string>& names, const VectorX<S>& c) {
  if (T.cols() == 0) return "";
  MatrixX<S> Tn = T;
  for (Index j = 0; j < Tn.cols(); ++j) {
    const S n = Tn.col(j).norm();
    if (n > S(0)) Tn.col(j) /= n;
  }
  const VectorX<S> w = Tn.jacobiSvd(Eigen::ComputeThinU | Eigen::ComputeThinV).solve(c / std::max(c.norm(), S(1e-300)));
  const double wmax = double(w.cwiseAbs().maxCoeff());
  std::ostringstream os;
  bool first = true;
  for (Index j = 0; j < w.size(); ++j)
    if (std::abs(double(w(j))) >= 0.2 * wmax) {
      os << (first ? "" : ", ") << names[std::size_t(j)];
      first = false;
    }
  return os.str();
}

template <class S>
double share(const MatrixX<S>& Q, const VectorX<S>& r, double rr) {
  if (Q.cols() == 0 || !(rr > 0)) return 0.0;
  return double((Q.transpose() * r).squaredNorm()) / rr;
}

}  // namespace detail

// Candidate columns over the rows `rows` of the full time-ordered record m.
template <class S>
MatrixX<S> candidate_columns(const Candidate<S>& c, const Motion<S>& m, const std::vector<Index>& rows, const ParamPoint<S>& p) {
  const MatrixX<S> C = c.generate(m, p);
  if (C.rows() != m.size() || C.cols() != c.columns)
    PGNN_THROW("candidate '" + c.name + "': the generator returned " + std::to_string(C.rows()) + " x " +
               std::to_string(C.cols()) + ", expected " + std::to_string(m.size()) + " x " + std::to_string(c.columns));
  if (!C.allFinite()) PGNN_THROW("candidate '" + c.name + "': the generator returned non-finite values");
  return select_rows(C, rows);
}

// Outside fraction a column needs to be testable: an effect along it with RMS = sigma over N rows
// has an outside part of norm f sigma sqrt(N), estimated with standard error sigma sqrt(tau); it is
// detectable when f sqrt(N / tau) > z(1 - detect_alpha / 2). Floored at 1e-6 (numerically in the span).
inline double span_tolerance(Index N, double tau, const NamingOptions& o) {
  const double z = detail::normal_quantile(1 - o.detect_alpha / 2);
  return std::max(1e-6, z / std::sqrt(double(std::max<Index>(1, N)) / std::max(1.0, tau)));
}

// tangent: d f_M / d zeta (free parameters) on the training rows; names: their names;
// r: the residual on the training rows (same order); m + rows: the full record and the rows.
template <class S>
NamingResult<S> name_missing_effect(const MatrixX<S>& tangent, const std::vector<std::string>& names, const VectorX<S>& r,
                                    const std::vector<Candidate<S>>& cands, const Motion<S>& m, const std::vector<Index>& rows,
                                    const NamingOptions& o = {}) {
  NamingResult<S> res;
  const Index N = r.size();
  const MatrixX<S> U = tangent.cols() > 0 ? OpBasis<S>::from_columns(tangent).U1 : MatrixX<S>(N, 0);
  VectorX<S> rp = r;
  if (U.cols() > 0) rp -= U * (U.transpose() * r);
  const double rr = double(rp.squaredNorm());
  // Every candidate's projection at every grid point, and the noise under the alternative: the
  // residual with the best fits greedily removed (up to null_cleanup of them, at the numerical floor
  // of the span tolerance), so that neither an effect's own autocorrelation nor its fast variation
  // is taken for noise. Its autocorrelation time sets the span tolerance, its sigma the noise energy.
  std::vector<std::vector<detail::ProjectedFull<S>>> full(cands.size());
  for (std::size_t c = 0; c < cands.size(); ++c)
    for (const auto& p : cands[c].grid) full[c].push_back(detail::project_full(U, candidate_columns(cands[c], m, rows, p)));
  VectorX<S> ra = rp;
  for (int it = 0; it < o.null_cleanup && rr > 0; ++it) {
    double fb = 0;
    MatrixX<S> qb;
    const double rara = double(ra.squaredNorm());
    for (const auto& v : full)
      for (const auto& pf : v) {
        const auto pr = detail::select(pf, 1e-6);
        const double f = detail::share(pr.Q, ra, rara);
        if (f > fb) {
          fb = f;
          qb = pr.Q;
        }
      }
    if (qb.cols() == 0) break;
    ra -= qb * (qb.transpose() * ra);
  }
  const NoiseEstimate ne = estimate_noise(ra);
  res.span_tolerance = span_tolerance(N, ne.tau(), o);
  res.residual_energy = rr;
  res.noise_energy = double(N - U.cols()) * ne.sigma * ne.sigma;
  const double tol = res.span_tolerance;

  // Projected bases of every candidate at every grid point.
  std::vector<std::vector<MatrixX<S>>> Qs(cands.size());
  for (std::size_t c = 0; c < cands.size(); ++c) {
    CandidateScore<S> sc;
    sc.candidate = int(c);
    sc.name = cands[c].name;
    sc.outside_fraction = 0;
    sc.fraction = -1;
    MatrixX<S> first_cols;
    for (const auto& p : cands[c].grid) {
      if (first_cols.size() == 0) first_cols = candidate_columns(cands[c], m, rows, p);
      auto pr = detail::select(full[c][std::size_t(&p - cands[c].grid.data())], tol);
      const double f = detail::share(pr.Q, rp, rr);
      if (pr.Q.cols() > 0 && f > sc.fraction) {
        sc.fraction = f;
        sc.p = p;
        sc.column_absorbed = pr.column_absorbed;
      }
      sc.outside_fraction = std::max(sc.outside_fraction, pr.outside);
      Qs[c].push_back(std::move(pr.Q));
    }
    // Its full bases are not needed again: on a long record they are most of the memory.
    std::vector<detail::ProjectedFull<S>>().swap(full[c]);
    sc.identifiable = sc.fraction >= 0;
    if (!sc.identifiable) {
      sc.fraction = 0;
      sc.absorbed_by = detail::absorbed_by<S>(tangent, names, first_cols.col(0));
    } else if (std::find(sc.column_absorbed.begin(), sc.column_absorbed.end(), true) != sc.column_absorbed.end()) {
      for (std::size_t j = 0; j < sc.column_absorbed.size(); ++j)
        if (sc.column_absorbed[j]) sc.absorbed_by = detail::absorbed_by<S>(tangent, names, first_cols.col(Index(j)));
    } else if (sc.outside_fraction < o.weak_fraction) {
      sc.weak = true;
      sc.absorbed_by = detail::absorbed_by<S>(tangent, names, first_cols.col(0));
    }
    sc.gain = sc.fraction * rr;
    res.scores.push_back(sc);
  }

  // Noise estimate under the alternative: greedily remove the best candidates' fits (up to
  // null_cleanup of them, each at its best grid point), so that a second strong effect does not
  // inflate the null distribution of the first.
  int best = -1;
  for (std::size_t c = 0; c < res.scores.size(); ++c)
    if (res.scores[c].identifiable && (best < 0 || res.scores[c].fraction > res.scores[std::size_t(best)].fraction))
      best = int(c);
  if (best < 0 || !(rr > 0)) return res;
  VectorX<S> r0 = rp;
  for (int it = 0; it < o.null_cleanup; ++it) {
    double fb = 0;
    const MatrixX<S>* qb = nullptr;
    const double r0r0 = double(r0.squaredNorm());
    for (std::size_t c = 0; c < Qs.size(); ++c)
      for (const auto& Q : Qs[c]) {
        const double f = detail::share(Q, r0, r0r0);
        if (f > fb) {
          fb = f;
          qb = &Q;
        }
      }
    if (!qb) break;
    r0 -= (*qb) * (qb->transpose() * r0);
  }
  const Index L = o.block_length > 0
                      ? o.block_length
                      : std::min<Index>(std::max<Index>(10, Index(std::ceil(4 * integrated_autocorrelation_time(r0)))),
                                        std::max<Index>(1, N / 10));
  res.block_length = L;
  res.replicates = o.replicates;

  // The replicates, against every candidate's bases where they are (one stacked copy would double
  // the memory of a long record).
  const int B = o.replicates;
  std::vector<std::vector<double>> Tstar(cands.size(), std::vector<double>(std::size_t(B), 0.0));
  SplitMix64 rng(o.seed);
  VectorX<S> rs(N);
  for (int b = 0; b < B; ++b) {
    for (Index k = 0; k < N;) {
      const Index s = Index(rng.below(std::uint64_t(N)));
      for (Index j = 0; j < L && k < N; ++j, ++k) rs(k) = r0((s + j) % N);
    }
    if (U.cols() > 0) rs -= U * (U.transpose() * rs);
    const double rrs = double(rs.squaredNorm());
    for (std::size_t c = 0; c < cands.size(); ++c) {
      double mx = 0;
      for (const auto& Q : Qs[c])
        if (Q.cols() > 0) mx = std::max(mx, double((Q.transpose() * rs).squaredNorm()) / rrs);
      Tstar[c][std::size_t(b)] = mx;
    }
  }
  std::vector<double> med(cands.size(), 1.0), q_hi(cands.size(), 0.0), zmax(std::size_t(B), 0.0);
  for (std::size_t c = 0; c < cands.size(); ++c) {
    if (!res.scores[c].identifiable) continue;
    std::vector<double> v = Tstar[c];
    std::sort(v.begin(), v.end());
    med[c] = std::max(v[v.size() / 2], 1e-300);
    q_hi[c] = v[std::min(v.size() - 1, std::size_t(std::ceil((1 - o.alpha) * double(v.size()))))];
    int ge = 0;
    for (double t : Tstar[c]) ge += t >= res.scores[c].fraction;
    res.scores[c].p_value = double(1 + ge) / double(B + 1);
    res.scores[c].z = res.scores[c].fraction / med[c];
    for (int b = 0; b < B; ++b) zmax[std::size_t(b)] = std::max(zmax[std::size_t(b)], Tstar[c][std::size_t(b)] / med[c]);
  }
  // Family-wise decision: the maximum normalised statistic against its bootstrap distribution.
  int top = -1;
  for (std::size_t c = 0; c < res.scores.size(); ++c)
    if (res.scores[c].identifiable && (top < 0 || res.scores[c].z > res.scores[std::size_t(top)].z)) top = int(c);
  res.family_statistic = res.scores[std::size_t(top)].z;
  int ge = 0;
  for (double t : zmax) ge += t >= res.family_statistic;
  res.family_p = double(1 + ge) / double(B + 1);
  std::vector<double> zs = zmax;
  std::sort(zs.begin(), zs.end());
  res.family_critical = zs[std::min(zs.size() - 1, std::size_t(std::ceil((1 - o.alpha) * double(zs.size()))))];
  if (res.family_p > o.alpha) return res;
  // Something is missing (the family test). Among the candidates significant on their own (above
  // their own 1 - alpha bootstrap quantile), the one that removes the most error per amplitude beyond
  // that quantile: the simpler effect is named first when a richer one mostly duplicates it. (Not
  // the family statistic's critical value: fraction / median is not comparable across shapes; a slow
  // shape such as a ripple has a wide bootstrap median and fell below it at fractions of 0.4-0.5.)
  int win = -1;
  double best_score = -1e300;
  for (std::size_t c = 0; c < res.scores.size(); ++c) {
    auto& s = res.scores[c];
    if (!s.identifiable) continue;
    s.score = (s.fraction - q_hi[c]) / double(cands[c].columns);
    if (s.score > 0 && s.score > best_score) {
      best_score = s.score;
      win = int(c);
    }
  }
  if (win < 0) win = top;
  // A kind that contains the winner (a cubic stiffness a linear spring) and removes at least
  // container_share of what the winner leaves is named instead: its further columns are needed.
  if (cands[std::size_t(win)].kind) {
    const double fw = res.scores[std::size_t(win)].fraction;
    int outer = -1;
    for (std::size_t c = 0; c < res.scores.size(); ++c) {
      const auto& s = res.scores[c];
      if (!s.identifiable || !cands[c].kind || !effect_contains(*cands[c].kind, *cands[std::size_t(win)].kind) ||
          !(s.fraction > q_hi[c]) || s.fraction - fw < o.container_share * (1 - fw))
        continue;
      if (outer < 0 || s.fraction > res.scores[std::size_t(outer)].fraction) outer = int(c);
    }
    if (outer >= 0) win = outer;
  }
  res.winner = win;

  // Refine the winner's nonlinear parameter by golden section between its grid neighbours.
  auto& sc = res.scores[std::size_t(win)];
  const auto& cand = cands[std::size_t(win)];
  const int ri = cand.refine_index;
  if (ri >= 0 && cand.grid.size() > 2) {
    std::vector<S> vals;
    for (const auto& p : cand.grid) {
      bool same = true;
      for (int i = 0; i < 3; ++i)
        if (i != ri && p[std::size_t(i)] != sc.p[std::size_t(i)]) same = false;
      if (same) vals.push_back(p[std::size_t(ri)]);
    }
    std::sort(vals.begin(), vals.end());
    const auto it = std::find(vals.begin(), vals.end(), sc.p[std::size_t(ri)]);
    if (it != vals.end() && vals.size() > 2) {
      const std::size_t i = std::size_t(it - vals.begin());
      auto tr = [&](double x) { return cand.refine_log ? std::log(x) : x; };
      auto inv = [&](double y) { return cand.refine_log ? std::exp(y) : y; };
      double a = tr(double(vals[i > 0 ? i - 1 : 0])), bnd = tr(double(vals[std::min(i + 1, vals.size() - 1)]));
      auto f = [&](double y) {
        ParamPoint<S> p = sc.p;
        p[std::size_t(ri)] = S(inv(y));
        const auto pr = detail::project_out(U, candidate_columns(cand, m, rows, p), tol);
        return detail::share(pr.Q, rp, rr);
      };
      const double gr = 0.6180339887498949;
      double x1 = bnd - gr * (bnd - a), x2 = a + gr * (bnd - a), f1 = f(x1), f2 = f(x2);
      for (int k = 0; k < o.refine_iterations; ++k) {
        if (f1 > f2) {
          bnd = x2;
          x2 = x1;
          f2 = f1;
          x1 = bnd - gr * (bnd - a);
          f1 = f(x1);
        } else {
          a = x1;
          x1 = x2;
          f1 = f2;
          x2 = a + gr * (bnd - a);
          f2 = f(x2);
        }
      }
      const double xb = f1 > f2 ? x1 : x2, fb = std::max(f1, f2);
      if (fb > sc.fraction) {
        sc.p[std::size_t(ri)] = S(inv(xb));
        sc.fraction = fb;
        sc.gain = fb * rr;
        sc.z = fb / med[std::size_t(win)];
      }
    }
  }
  return res;
}

}  // namespace pgnn::discovery
