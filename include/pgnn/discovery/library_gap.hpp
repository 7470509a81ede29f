#pragma once
// "Not in the library": when the discovery loop ends with a localised residual that no candidate
// explains, say which variable it depends on and estimate its shape without a parametric form.
// The training residual is fitted, jointly with the model's tangent space, as a piecewise-linear
// shape of q, qd, qdd and time, as a step in sign(qd), and as a shape of q times qdd, qd or
// sign(qd) (h(q) qdd is an inertia that changes with position: against q or qdd alone it is a
// blur of both); detail::fit_shape. V is the noise's long-run variance as in localisation.hpp.
// Among the forms significant at the Bonferroni quantile (alpha over the fits tried), the one
// explaining the most energy less 2 V per degree of freedom (Akaike) is the one the residual
// depends on; the gap is reported when that form's shape explains at least min_share of the
// residual's energy. The shape with confidence bands is what a user needs to write a UserEffect.
#include <algorithm>
#include <cmath>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/QR>

#include "../types.hpp"
#include "../op/op_regularizer.hpp"
#include "localisation.hpp"

namespace pgnn::discovery {

// A knot of the piecewise-linear shape (or a bin of a step).
struct GapBin {
  double lo = 0, hi = 0, centre = 0;  // the variable's range over the knot's support, and the knot (a bin's median)
  Index samples = 0;
  double mean = 0;        // the shape's value at the knot (a bin's mean residual)
  double half_width = 0;  // half width of the confidence band of the mean
};

struct GapOptions {
  int bins = 16;
  double alpha = 0.01;       // family-wise over the forms
  double confidence = 0.95;  // of the bands
  int closest = 3;           // closest library kinds reported
  // Materiality, as for an added effect (NamingOptions::min_share): the shape must explain this
  // share of the residual's energy. A significant but small leftover (a named effect's shape a little
  // off) is not a missing kind.
  double min_share = 0.2;
};

struct LibraryGap {
  bool found = false;
  std::string variable;  // q | qd | qdd | sign_qd | time (the strongest dependence)
  std::string factor;    // "" or qdd | qd | sign_qd: the residual is h(variable) * factor, bins hold h
  double z = 0;          // its normal score
  double z_critical = 0;
  std::vector<std::pair<std::string, double>> scores;   // every variable's normal score
  std::vector<GapBin> bins;                             // the residual's shape against `variable`
  std::vector<std::pair<std::string, double>> closest;  // library kinds by share of the residual they explain
  double residual_rms = 0, noise_std = 0;
  double share = 0;  // of the residual's energy the shape explains
  std::string message() const {
    if (!found) return "";
    std::ostringstream os;
    os.precision(3);
    os << "not in the library: a residual of RMS " << residual_rms << " (noise std " << noise_std << ") depends on " << variable
       << (factor.empty() ? "" : " times " + factor) << " (z = " << z << ")";
    if (!closest.empty()) {
      os << "; closest kinds:";
      for (std::size_t i = 0; i < closest.size(); ++i)
        os << (i ? ", " : " ") << closest[i].first << " (" << 100 * closest[i].second << " % of it)";
    }
    return os.str();
  }
};

namespace detail {

// Wilson-Hilferty normal score of a chi-square statistic with k degrees of freedom.
inline double chi2_normal_score(double x, int k) {
  const double a = 2.0 / (9.0 * k);
  return (std::cbrt(std::max(0.0, x) / k) - (1 - a)) / std::sqrt(a);
}

// The knots of a shape: at the variable's quantiles, equally spaced over its range, or, for a
// variable with few values (sign(qd)), the bins' indicators (a step).
enum class Knots { quantile, uniform, step };

struct ShapeFit {
  double z = 0;          // normal score of the explained energy under noise alone
  double explained = 0;  // energy of r the shape explains
  int dof = 1;           // its degrees of freedom (the basis' rank)
  std::vector<GapBin> knots;
};

// r ~ sum_j c_j phi_j(value) w, phi_j the hat functions on the knots (piecewise linear and
// continuous: a spring's ramp or a bump is not a staircase) or the bins' indicators, each column
// with its projection on the model's tangent space U (orthonormal) taken out: the shape is fitted
// jointly with the model, which has absorbed part of it (a spring at the end of the travel partly
// into the mass: there qdd is largest). With X those columns and G = X' X, the explained energy is
// b' c, b = X' r, c = G^+ b; under noise alone b' c / V is chi-square with rank(G) degrees of
// freedom, and c_j's band is z sqrt(V (G^+)_jj). w empty: 1. A bin never splits equal values.
// r must be orthogonal to U (library_gap projects it once).
inline ShapeFit fit_shape(const VectorX<double>& r, const VectorX<double>& value, const VectorX<double>& w, int nb, Knots kind,
                          const MatrixX<double>& U, double V, double confidence) {
  const Index n = r.size();
  std::vector<std::pair<double, Index>> v;
  for (Index k = 0; k < n; ++k) v.push_back({value(k), k});
  std::sort(v.begin(), v.end());
  std::vector<std::size_t> edge{0};
  const double vlo = v.front().first, vhi = v.back().first;
  for (int b = 0; b < nb; ++b) {
    std::size_t e = v.size() * std::size_t(b + 1) / std::size_t(nb);
    if (kind == Knots::uniform && b + 1 < nb) {
      const double x = vlo + (vhi - vlo) * double(b + 1) / double(nb);
      e = std::size_t(std::lower_bound(v.begin(), v.end(), std::make_pair(x, Index(-1))) - v.begin());
    }
    e = std::max(edge.back(), e);
    while (e > edge.back() && e < v.size() && v[e].first == v[e - 1].first) ++e;
    if (e > edge.back()) edge.push_back(e);
  }
  const int bins = int(edge.size()) - 1;
  const bool linear = kind != Knots::step;
  std::vector<double> knot;  // each bin's first value, and the last value
  for (int b = 0; b < bins; ++b) knot.push_back(v[edge[std::size_t(b)]].first);
  knot.push_back(v.back().first);
  const int p = linear ? bins + 1 : bins;
  // X has two nonzeros per row (one for a step): accumulate X' X, X' r and U' X row by row, and
  // with U orthonormal G = X' X - (U' X)' (U' X); b = X' r, as r is orthogonal to U.
  MatrixX<double> G = MatrixX<double>::Zero(p, p), UX = MatrixX<double>::Zero(U.cols(), p);
  VectorX<double> rhs = VectorX<double>::Zero(p);
  std::vector<Index> count(std::size_t(p), 0);
  for (int b = 0; b < bins; ++b)
    for (std::size_t i = edge[std::size_t(b)]; i < edge[std::size_t(b) + 1]; ++i) {
      const Index k = v[i].second;
      const double wk = w.size() ? w(k) : 1.0, span = knot[std::size_t(b) + 1] - knot[std::size_t(b)];
      const double t = linear && span > 0 ? (v[i].first - knot[std::size_t(b)]) / span : 0.0;
      const int nz = linear ? 2 : 1, col[2] = {b, b + 1};
      const double phi[2] = {(1 - t) * wk, t * wk};
      for (int x = 0; x < nz; ++x) {
        ++count[std::size_t(col[x])];
        rhs(col[x]) += phi[x] * r(k);
        if (U.cols() > 0) UX.col(col[x]) += phi[x] * U.row(k).transpose();
        for (int y = 0; y < nz; ++y) G(col[x], col[y]) += phi[x] * phi[y];
      }
    }
  if (U.cols() > 0) G -= UX.transpose() * UX;
  Eigen::CompleteOrthogonalDecomposition<MatrixX<double>> cod;
  cod.setThreshold(1e-10);  // a shape direction inside the tangent space (a constant: the offset) is no freedom
  cod.compute(G);
  const VectorX<double> c = cod.solve(rhs);
  const MatrixX<double> Gi = cod.pseudoInverse();
  ShapeFit f;
  f.explained = rhs.dot(c);
  f.dof = std::max<int>(1, int(cod.rank()));
  f.z = chi2_normal_score(f.explained / V, f.dof);
  const double zc = normal_quantile(0.5 + confidence / 2);
  for (int j = 0; j < p; ++j) {
    if (!(G(j, j) > 0)) continue;
    GapBin g;
    g.lo = v[edge[std::size_t(j > 0 && linear ? j - 1 : std::min(j, bins - 1))]].first;
    g.hi = v[edge[std::size_t(std::min(j + 1, bins))] - 1].first;
    g.centre = linear ? knot[std::size_t(j)] : v[(edge[std::size_t(j)] + edge[std::size_t(j) + 1]) / 2].first;
    g.samples = count[std::size_t(j)];
    g.mean = c(j);
    g.half_width = zc * std::sqrt(V * std::max(0.0, Gi(j, j)));
    f.knots.push_back(g);
  }
  return f;
}

}  // namespace detail

// r: training residual in time order; m: the matching motion; tangent: the model's d f / d zeta on
// the same rows (empty: shapes of the residual alone); closest: (name, share) of the library's
// candidates at the last naming step (sorted here, the first o.closest kept).
template <class S>
LibraryGap library_gap(const VectorX<S>& r, const Motion<S>& m, const MatrixX<S>& tangent = MatrixX<S>(),
                       std::vector<std::pair<std::string, double>> closest = {}, const GapOptions& o = {}) {
  LibraryGap g;
  const Index n = r.size();
  if (n < 4 * o.bins) return g;
  const NoiseEstimate ne = estimate_noise(r);
  g.noise_std = ne.sigma;
  g.residual_rms = std::sqrt(double(r.squaredNorm()) / double(n));
  const double s2 = ne.sigma * ne.sigma, lrv = std::max(ne.lrv, s2);
  const MatrixX<double> U =
      tangent.cols() > 0 ? OpBasis<double>::from_columns(tangent.template cast<double>()).U1 : MatrixX<double>(n, 0);
  VectorX<double> rd = r.template cast<double>();
  if (U.cols() > 0) rd -= U * (U.transpose() * rd);  // a least-squares residual already is, to rounding
  VectorX<double> q(n), qd(n), qdd(n), sgn(n), time(n);
  for (Index k = 0; k < n; ++k) {
    q(k) = double(m.q(k)), qd(k) = double(m.qd(k)), qdd(k) = double(m.qdd(k)), time(k) = double(k);
    sgn(k) = m.qd(k) > S(0) ? 1.0 : (m.qd(k) < S(0) ? -1.0 : 0.0);
  }
  struct Form {
    std::string name;    // the variable the shape is a function of
    std::string factor;  // "" or the variable it multiplies (h(q) qdd: a configuration-dependent inertia)
    const VectorX<double>*value, *weight;
    bool step;  // a variable of two values: its bins, not a ramp
  };
  const VectorX<double> none;
  const std::vector<Form> forms = {{"q", "", &q, &none, false},       {"qd", "", &qd, &none, false},
                                   {"qdd", "", &qdd, &none, false},   {"sign_qd", "", &sgn, &none, true},
                                   {"time", "", &time, &none, false}, {"q", "qdd", &q, &qdd, false},
                                   {"q", "qd", &q, &qd, false},       {"q", "sign_qd", &q, &sgn, false}};
  // A continuous variable's knots are tried at its quantiles (resolution where the data is dense:
  // a short ripple) and equally spaced over its range (resolution at the ends: a spring at the end
  // of the travel), and the placement explaining more is kept; alpha is shared over every fit tried.
  // The form is then chosen by the energy it explains less twice what noise alone would (V per
  // degree of freedom: Akaike's penalty, so a flat h(q) sign(qd) does not beat the two bins of
  // sign(qd) by fitting noise), among the significant ones: normal scores of different degrees of
  // freedom are not comparable for a strong residual (a friction step scores higher against qd's 16
  // bins than against sign(qd)'s 2, which explain it exactly).
  int fits = 0;
  for (const Form& f : forms) fits += f.step ? 1 : 2;
  g.z_critical = detail::normal_quantile(1 - o.alpha / double(fits));
  auto gain = [&](const detail::ShapeFit& f) { return f.explained - 2 * double(f.dof) * lrv; };
  int best = -1, top = -1;
  std::vector<detail::ShapeFit> fit;
  std::vector<detail::Knots> knots;
  for (const Form& f : forms) {
    const int nb = f.step ? 2 : o.bins;
    detail::Knots k = f.step ? detail::Knots::step : detail::Knots::quantile;
    detail::ShapeFit sf = detail::fit_shape(rd, *f.value, *f.weight, nb, k, U, lrv, o.confidence);
    if (!f.step) {
      detail::ShapeFit su = detail::fit_shape(rd, *f.value, *f.weight, nb, detail::Knots::uniform, U, lrv, o.confidence);
      if (gain(su) > gain(sf)) sf = std::move(su), k = detail::Knots::uniform;
    }
    const int i = int(fit.size());
    g.scores.push_back({f.factor.empty() ? f.name : f.name + "*" + f.factor, sf.z});
    if (top < 0 || sf.z > fit[std::size_t(top)].z) top = i;
    if (sf.z > g.z_critical && (best < 0 || gain(sf) > gain(fit[std::size_t(best)]))) best = i;
    fit.push_back(std::move(sf));
    knots.push_back(k);
  }
  if (best < 0) best = top;
  const Form& bf = forms[std::size_t(best)];
  g.variable = bf.name;
  g.factor = bf.factor;
  g.z = fit[std::size_t(best)].z;
  g.share = r.squaredNorm() > S(0) ? fit[std::size_t(best)].explained / double(r.squaredNorm()) : 0.0;
  g.found = g.z > g.z_critical && g.share >= o.min_share;
  // The shape is shown against the variable itself (sign_qd: a step against qd, where it is visible).
  g.bins = bf.step ? detail::fit_shape(rd, qd, none, o.bins, detail::Knots::step, U, lrv, o.confidence).knots
                   : std::move(fit[std::size_t(best)].knots);
  std::sort(closest.begin(), closest.end(), [](const auto& a, const auto& b) { return a.second > b.second; });
  if (closest.size() > std::size_t(o.closest)) closest.resize(std::size_t(o.closest));
  g.closest = std::move(closest);
  return g;
}

// The shape as CSV (knot, value, lower and upper band) and a gnuplot script drawing it.
inline std::string library_gap_csv(const LibraryGap& g) {
  std::ostringstream os;
  os.precision(9);
  os << g.variable << ",mean,lower,upper,lo,hi,samples\n";
  for (const auto& b : g.bins)
    os << b.centre << "," << b.mean << "," << b.mean - b.half_width << "," << b.mean + b.half_width << "," << b.lo << "," << b.hi
       << "," << b.samples << "\n";
  return os.str();
}

inline std::string library_gap_gnuplot(const LibraryGap& g, const std::string& csv, const std::string& png) {
  std::ostringstream os;
  os << "set datafile separator ','\nset terminal pngcairo size 800,500\nset output '" << png << "'\n"
     << "set title 'Residual not explained by the library, against " << g.variable
     << (g.factor.empty() ? "" : " (times " + g.factor + ")") << "'\nset xlabel '"
     << (g.variable == "sign_qd" ? std::string("qd") : g.variable) << "'\nset ylabel '"
     << (g.factor.empty() ? std::string("mean residual") : "h, the residual per unit " + g.factor) << "'\nset grid\n"
     << "plot '" << csv << "' using 1:3:4 with filledcurves lc rgb '#c0d0ff' title 'confidence band', \\\n"
     << "     '' using 1:2 with linespoints lc rgb '#0030a0' title 'shape', 0 with lines lc rgb 'black' notitle\n";
  return os.str();
}

}  // namespace pgnn::discovery
