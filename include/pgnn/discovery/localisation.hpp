#pragma once
// Localisation of a model's residual: compare it with the noise level estimated from the data and
// report the time windows and the bins of q, sign(qd), log|qd| and qdd where the residual is
// significantly non-zero.
//  - Noise level: difference-based (the model error is smooth in time, so differences keep the
//    measurement noise and drop most of the model error), but at a lag beyond the noise's own
//    correlation: on low-pass-filtered (or AR) records first differences cancel most of the
//    noise too, and 1.4826 MAD(diff r) / sqrt(2) underestimates sigma (by sqrt(1 - rho_1)).
//  - Autocorrelation: the standard error of a region mean is sqrt(V / n), V the noise's long-run
//    variance (sigma^2 times its integrated autocorrelation time), estimated from differences of
//    adjacent block means, V(b) = b var(diff of b-sample block means) / 2 (robust: MAD), at the
//    smallest block length b where V(b) has stopped growing (see estimate_noise). Smooth model
//    error only makes V larger (conservative).
//  - A region is significant when |mean| / se exceeds the two-sided Bonferroni quantile at alpha
//    over all regions searched.
#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "../types.hpp"

namespace pgnn::discovery {

struct Region {
  std::string variable;   // time | q | sign_qd | log_abs_qd | qdd
  double lo = 0, hi = 0;  // range of the variable (time in samples of the record, or s if Ts given)
  Index samples = 0;
  double mean = 0;  // mean residual in the region
  double rms = 0;   // RMS residual in the region
  double z = 0;     // mean / standard error
};

struct LocalisationOptions {
  int time_windows = 20;
  int bins = 12;
  double alpha = 0.01;
  double sample_time = 0;  // > 0: report time windows in s
};

struct Localisation {
  double noise_std = 0;  // estimated from the data
  double residual_rms = 0;
  double tau = 1;         // integrated autocorrelation time of the noise [samples]: long-run variance / noise_std^2
  Index noise_block = 1;  // block length [samples] at which the long-run variance was read
  double z_critical = 0;
  std::vector<Region> regions;  // significant regions, by |z| descending
};

namespace detail {

inline double normal_quantile(double p) {
  // Acklam's rational approximation refined by one Newton step; |error| < 1e-12.
  if (p <= 0) return -1e300;
  if (p >= 1) return 1e300;
  static const double a[] = {-3.969683028665376e+01, 2.209460984245205e+02,  -2.759285104469687e+02,
                             1.383577518672690e+02,  -3.066479806614716e+01, 2.506628277459239e+00};
  static const double b[] = {-5.447609879822406e+01, 1.615858368580409e+02, -1.556989798598866e+02, 6.680131188771972e+01,
                             -1.328068155288572e+01};
  static const double c[] = {-7.784894002430293e-03, -3.223964580411365e-01, -2.400758277161838e+00,
                             -2.549732539343734e+00, 4.374664141464968e+00,  2.938163982698783e+00};
  static const double d[] = {7.784695709041462e-03, 3.224671290700398e-01, 2.445134137142996e+00, 3.754408661907416e+00};
  const double pl = 0.02425;
  double x;
  if (p < pl) {
    const double q = std::sqrt(-2 * std::log(p));
    x = (((((c[0] * q + c[1]) * q + c[2]) * q + c[3]) * q + c[4]) * q + c[5]) /
        ((((d[0] * q + d[1]) * q + d[2]) * q + d[3]) * q + 1);
  } else if (p <= 1 - pl) {
    const double q = p - 0.5, r = q * q;
    x = (((((a[0] * r + a[1]) * r + a[2]) * r + a[3]) * r + a[4]) * r + a[5]) * q /
        (((((b[0] * r + b[1]) * r + b[2]) * r + b[3]) * r + b[4]) * r + 1);
  } else {
    const double q = std::sqrt(-2 * std::log(1 - p));
    x = -(((((c[0] * q + c[1]) * q + c[2]) * q + c[3]) * q + c[4]) * q + c[5]) /
        ((((d[0] * q + d[1]) * q + d[2]) * q + d[3]) * q + 1);
  }
  const double e = 0.5 * std::erfc(-x / std::sqrt(2.0)) - p;
  const double u = e * std::sqrt(2 * 3.14159265358979323846) * std::exp(x * x / 2);
  return x - u / (1 + x * u / 2);
}

}  // namespace detail

// Difference-based noise standard deviation of a signal (robust: MAD of first differences).
template <class S>
double noise_std_from_differences(const VectorX<S>& r) {
  if (r.size() < 3) return 0.0;
  std::vector<double> d(std::size_t(r.size() - 1));
  for (Index k = 0; k + 1 < r.size(); ++k) d[std::size_t(k)] = std::abs(double(r(k + 1) - r(k)));
  std::nth_element(d.begin(), d.begin() + long(d.size() / 2), d.end());
  return 1.4826 * d[d.size() / 2] / std::sqrt(2.0);
}

namespace detail {
// 1.4826 median |x|: the standard deviation of zero-mean normal samples, robust to outliers.
inline double robust_std(std::vector<double> x) {
  if (x.empty()) return 0.0;
  for (double& v : x) v = std::abs(v);
  std::nth_element(x.begin(), x.begin() + long(x.size() / 2), x.end());
  return 1.4826 * x[x.size() / 2];
}
}  // namespace detail

// Noise of a residual in time order, for correlated (filtered, AR) noise and a smooth model error.
struct NoiseEstimate {
  double sigma = 0;  // marginal standard deviation
  double lrv = 0;    // long-run variance: n Var(mean of n consecutive samples) for large n
  Index block = 1;   // block length used
  double tau() const { return sigma > 0 ? std::max(1.0, lrv / (sigma * sigma)) : 1.0; }
};

// V(b) = b * robust_var(m_{j+1} - m_j) / 2 over the means m_j of consecutive b-sample blocks, for
// b = 1, 2, 4, ... while at least 40 blocks remain. Noise correlated over ~tau samples makes V(b)
// grow until b exceeds a few tau and then level off; a smooth model error makes it grow further.
// The block length is the smallest b at which the next two doublings add less than 25 %; lrv is the
// largest V among b and 2b, and sigma the robust std of lag-b differences / sqrt(2) (lag b is
// beyond the noise correlation). For white noise b = 1 or 2 and sigma is the first-difference
// estimate.
template <class S>
NoiseEstimate estimate_noise(const VectorX<S>& r) {
  NoiseEstimate e;
  const Index n = r.size();
  if (n < 3) return e;
  std::vector<Index> bs;
  std::vector<double> v;
  for (Index b = 1; n / b >= 40 || b == 1; b *= 2) {
    const Index nb = n / b;
    if (nb < 3) break;
    std::vector<double> mean(std::size_t(nb), 0.0), d;
    for (Index j = 0; j < nb; ++j) {
      for (Index k = j * b; k < (j + 1) * b; ++k) mean[std::size_t(j)] += double(r(k));
      mean[std::size_t(j)] /= double(b);
    }
    for (std::size_t j = 0; j + 1 < mean.size(); ++j) d.push_back(mean[j + 1] - mean[j]);
    const double s = detail::robust_std(d);
    bs.push_back(b);
    v.push_back(double(b) * s * s / 2);
  }
  std::size_t i = 0;
  while (i + 1 < v.size() && !(v[i + 1] <= 1.25 * v[i] && (i + 2 >= v.size() || v[i + 2] <= 1.25 * v[i]))) ++i;
  e.block = bs[i];
  e.lrv = std::max(v[i], i + 1 < v.size() ? v[i + 1] : v[i]);
  std::vector<double> d;
  for (Index k = 0; k + e.block < n; ++k) d.push_back(double(r(k + e.block) - r(k)));
  e.sigma = detail::robust_std(d) / std::sqrt(2.0);
  return e;
}

// Integrated autocorrelation time, summed up to the first non-positive autocorrelation.
template <class S>
double integrated_autocorrelation_time(const VectorX<S>& r, Index max_lag = 0) {
  const Index n = r.size();
  if (n < 4) return 1.0;
  const double mu = double(r.mean());
  double c0 = 0;
  for (Index k = 0; k < n; ++k) c0 += (double(r(k)) - mu) * (double(r(k)) - mu);
  if (!(c0 > 0)) return 1.0;
  if (max_lag <= 0) max_lag = std::max<Index>(1, n / 10);
  double tau = 1;
  for (Index L = 1; L <= max_lag; ++L) {
    double c = 0;
    for (Index k = 0; k + L < n; ++k) c += (double(r(k)) - mu) * (double(r(k + L)) - mu);
    const double rho = c / c0;
    if (rho <= 0) break;
    tau += 2 * rho;
  }
  return tau;
}

// r: residual in time order; m: the matching motion.
template <class S>
Localisation localise(const VectorX<S>& r, const Motion<S>& m, const LocalisationOptions& o = {}) {
  Localisation out;
  const Index n = r.size();
  if (n < 10) return out;
  const NoiseEstimate ne = estimate_noise(r);
  out.noise_std = ne.sigma;
  out.residual_rms = std::sqrt(double(r.squaredNorm()) / double(n));
  out.tau = ne.tau();
  out.noise_block = ne.block;
  std::vector<Region> all;
  auto region = [&](const std::string& var, double lo, double hi, const std::vector<Index>& idx) {
    if (idx.size() < 5) return;
    Region g;
    g.variable = var;
    g.lo = lo;
    g.hi = hi;
    g.samples = Index(idx.size());
    double s = 0, s2 = 0;
    for (Index k : idx) {
      s += double(r(k));
      s2 += double(r(k)) * double(r(k));
    }
    g.mean = s / double(idx.size());
    g.rms = std::sqrt(s2 / double(idx.size()));
    // Var(mean) = lrv / n, but never above sigma^2 (a region shorter than the noise correlation).
    const double var_mean = std::min(out.noise_std * out.noise_std, out.noise_std * out.noise_std * out.tau / double(idx.size()));
    g.z = g.mean / std::sqrt(std::max(var_mean, 1e-300));
    all.push_back(g);
  };
  // Time windows.
  for (int w = 0; w < o.time_windows; ++w) {
    const Index a = n * w / o.time_windows, b = n * (w + 1) / o.time_windows;
    std::vector<Index> idx;
    for (Index k = a; k < b; ++k) idx.push_back(k);
    const double f = o.sample_time > 0 ? o.sample_time : 1.0;
    region("time", double(a) * f, double(b) * f, idx);
  }
  auto binned = [&](const std::string& var, auto value, bool use) {
    if (!use) return;
    std::vector<double> v;
    for (Index k = 0; k < n; ++k) {
      const double x = value(k);
      if (std::isfinite(x)) v.push_back(x);
    }
    if (v.size() < 10) return;
    std::sort(v.begin(), v.end());
    for (int b = 0; b < o.bins; ++b) {
      const double lo = v[v.size() * std::size_t(b) / std::size_t(o.bins)];
      const double hi = v[std::min(v.size() - 1, v.size() * std::size_t(b + 1) / std::size_t(o.bins))];
      std::vector<Index> idx;
      for (Index k = 0; k < n; ++k) {
        const double x = value(k);
        if (std::isfinite(x) && x >= lo && (x < hi || (b == o.bins - 1 && x <= hi))) idx.push_back(k);
      }
      region(var, lo, hi, idx);
    }
  };
  binned(
      "q", [&](Index k) { return double(m.q(k)); }, true);
  binned(
      "log_abs_qd", [&](Index k) { return m.qd(k) != S(0) ? std::log10(std::abs(double(m.qd(k)))) : -INFINITY; }, true);
  binned(
      "qdd", [&](Index k) { return double(m.qdd(k)); }, true);
  for (int sgn : {-1, 0, 1}) {
    std::vector<Index> idx;
    for (Index k = 0; k < n; ++k)
      if ((m.qd(k) > S(0) ? 1 : (m.qd(k) < S(0) ? -1 : 0)) == sgn) idx.push_back(k);
    region("sign_qd", sgn, sgn, idx);
  }
  out.z_critical = detail::normal_quantile(1 - o.alpha / (2.0 * double(std::max<std::size_t>(1, all.size()))));
  for (const auto& g : all)
    if (std::abs(g.z) > out.z_critical) out.regions.push_back(g);
  std::sort(out.regions.begin(), out.regions.end(),
            [](const Region& a, const Region& b) { return std::abs(a.z) > std::abs(b.z); });
  return out;
}

}  // namespace pgnn::discovery
