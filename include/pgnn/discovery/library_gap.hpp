#pragma once
// "Not in the library": when the discovery loop ends with a localised residual that no candidate
// explains, say which variable it depends on and estimate its shape without a parametric form.
// The training residual is binned (quantile bins) against q, qd, qdd, sign(qd) and time, and as a
// shape of q times qdd, qd or sign(qd) (h(q) qdd is an inertia that changes with position: binned
// against q or qdd alone it is a blur of both). In each bin the mean (or, with a factor w, the least-
// squares h_b of r = h_b w) has the standard error sqrt(min(sigma^2, V / n)) (sqrt(V / sum w^2)),
// V the noise's long-run variance as in localisation.hpp; a bin never splits equal values. Per form,
// sum_b mean_b^2 / se_b^2 is chi-square with `bins` degrees of freedom under noise alone (Wilson-
// Hilferty normal score). Among the forms significant at the Bonferroni quantile (alpha over the
// forms), the one explaining the most energy less 2 bins V (Akaike) is the one the residual depends
// on; the gap is reported when that form's shape explains at least min_share of the residual's
// energy. The binned shape with confidence bands is what a user needs to write a UserEffect.
#include <algorithm>
#include <cmath>
#include <functional>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "../types.hpp"
#include "localisation.hpp"

namespace pgnn::discovery {

struct GapBin {
  double lo = 0, hi = 0, centre = 0;  // range and median of the variable in the bin
  Index samples = 0;
  double mean = 0;        // mean residual
  double half_width = 0;  // half width of the confidence band of the mean
};

struct GapOptions {
  int bins = 16;
  double alpha = 0.01;       // family-wise over the forms
  double confidence = 0.95;  // of the bands
  int closest = 3;           // closest library kinds reported
  // Materiality, as for an added effect (NamingOptions::min_share): the binned shape must explain this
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
  double share = 0;  // of the residual's energy the binned shape explains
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

}  // namespace detail

// r: training residual in time order; m: the matching motion; closest: (name, share) of the
// library's candidates at the last naming step (sorted here, the first o.closest kept).
template <class S>
LibraryGap library_gap(const VectorX<S>& r, const Motion<S>& m, std::vector<std::pair<std::string, double>> closest = {},
                       const GapOptions& o = {}) {
  LibraryGap g;
  const Index n = r.size();
  if (n < 4 * o.bins) return g;
  const NoiseEstimate ne = estimate_noise(r);
  g.noise_std = ne.sigma;
  g.residual_rms = std::sqrt(double(r.squaredNorm()) / double(n));
  const double s2 = ne.sigma * ne.sigma, lrv = std::max(ne.lrv, s2);
  // Per quantile bin of value: the mean residual, or with a factor w the bin's coefficient h_b of
  // r = h_b w (least squares, standard error sqrt(V / sum w^2)).
  auto bin_stats = [&](const std::function<double(Index)>& value, const std::function<double(Index)>& factor, int nb,
                       std::vector<GapBin>* out, double* explained = nullptr) {
    std::vector<std::pair<double, Index>> v;
    for (Index k = 0; k < n; ++k) v.push_back({value(k), k});
    std::sort(v.begin(), v.end());
    double stat = 0;
    int used = 0;
    const double zc = detail::normal_quantile(0.5 + o.confidence / 2);
    std::size_t next = 0;
    for (int b = 0; b < nb; ++b) {
      // A bin never splits equal values (sign(qd) has two: its bins are the two signs).
      const std::size_t a = next;
      std::size_t e = std::max(a, v.size() * std::size_t(b + 1) / std::size_t(nb));
      while (e > a && e < v.size() && v[e].first == v[e - 1].first) ++e;
      next = e;
      if (e <= a) continue;
      double s = 0, ww = 0;
      for (std::size_t i = a; i < e; ++i) {
        const double w = factor ? factor(v[i].second) : 1.0;
        s += w * double(r(v[i].second));
        ww += w * w;
      }
      if (!(ww > 0)) continue;
      const double cnt = double(e - a), mean = s / ww;
      const double se = factor ? std::sqrt(lrv / ww) : std::sqrt(std::min(s2, lrv / cnt));
      stat += se > 0 ? mean * mean / (se * se) : 0.0;
      if (explained) *explained += s * mean;  // (sum r w)^2 / sum w^2
      ++used;
      if (out) out->push_back({v[a].first, v[e - 1].first, v[(a + e) / 2].first, Index(e - a), mean, zc * se});
    }
    return detail::chi2_normal_score(stat, std::max(1, used));
  };
  auto sgn = [&](Index k) { return m.qd(k) > S(0) ? 1.0 : (m.qd(k) < S(0) ? -1.0 : 0.0); };
  struct Var {
    std::string name;    // the variable the shape is a function of
    std::string factor;  // "" or the variable it multiplies (h(q) qdd: a configuration-dependent inertia)
    std::function<double(Index)> value, weight;
    int bins;
  };
  const auto q = [&](Index k) { return double(m.q(k)); };
  const auto qd = [&](Index k) { return double(m.qd(k)); };
  const auto qdd = [&](Index k) { return double(m.qdd(k)); };
  const std::vector<Var> vars = {{"q", "", q, {}, o.bins},
                                 {"qd", "", qd, {}, o.bins},
                                 {"qdd", "", qdd, {}, o.bins},
                                 {"sign_qd", "", sgn, {}, 2},
                                 {"time", "", [](Index k) { return double(k); }, {}, o.bins},
                                 {"q", "qdd", q, qdd, o.bins},
                                 {"q", "qd", q, qd, o.bins},
                                 {"q", "sign_qd", q, sgn, o.bins}};
  // The form is chosen by the energy it explains less twice what noise alone would (its bins times
  // the long-run variance: Akaike's penalty, so a flat h(q) sign(qd) does not beat the two bins of
  // sign(qd) by fitting noise), among the significant ones: normal scores of different degrees of
  // freedom are not comparable for a strong residual (a friction step scores higher against qd's 16
  // bins than against sign(qd)'s 2, which explain it exactly).
  g.z_critical = detail::normal_quantile(1 - o.alpha / double(vars.size()));
  int best = -1, top = -1;
  double best_gain = 0;
  std::vector<double> explained(vars.size(), 0.0);
  for (std::size_t i = 0; i < vars.size(); ++i) {
    const double z = bin_stats(vars[i].value, vars[i].weight, vars[i].bins, nullptr, &explained[i]);
    g.scores.push_back({vars[i].factor.empty() ? vars[i].name : vars[i].name + "*" + vars[i].factor, z});
    if (top < 0 || z > g.scores[std::size_t(top)].second) top = int(i);
    const double gain = explained[i] - 2 * double(vars[i].bins) * lrv;  // AIC: noise fills each bin with lrv
    if (z > g.z_critical && (best < 0 || gain > best_gain)) best = int(i), best_gain = gain;
  }
  if (best < 0) best = top;
  const Var& bv = vars[std::size_t(best)];
  g.variable = bv.name;
  g.factor = bv.factor;
  g.z = g.scores[std::size_t(best)].second;
  g.share = r.squaredNorm() > S(0) ? explained[std::size_t(best)] / double(r.squaredNorm()) : 0.0;
  g.found = g.z > g.z_critical && g.share >= o.min_share;
  // The shape is shown against the variable itself (sign_qd: against qd, where the step is visible).
  if (bv.name == "sign_qd") bin_stats(qd, {}, o.bins, &g.bins);
  else bin_stats(bv.value, bv.weight, bv.bins, &g.bins);
  std::sort(closest.begin(), closest.end(), [](const auto& a, const auto& b) { return a.second > b.second; });
  if (closest.size() > std::size_t(o.closest)) closest.resize(std::size_t(o.closest));
  g.closest = std::move(closest);
  return g;
}

// The binned shape as CSV (centre, mean, lower and upper band) and a gnuplot script drawing it.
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
     << "     '' using 1:2 with linespoints lc rgb '#0030a0' title 'binned mean', 0 with lines lc rgb 'black' notitle\n";
  return os.str();
}

}  // namespace pgnn::discovery
