#pragma once
// Decimation with an anti-alias filter, the way Matlab's decimate(x, r) does it: an 8th-order
// Chebyshev type I low-pass (0.05 dB ripple, edge 0.8 x the new Nyquist frequency), zero-phase
// (filtfilt), then every r-th sample ending at the last one. Taking every r-th row without the
// filter keeps the noise above the new Nyquist frequency (aliased) in the data.
//
//   const auto f = cheby1_lowpass(8, 0.05, 0.8 / 10);   // == Matlab cheby1(8, 0.05, 0.08)
//   const auto y = matlab_decimate(x, 10);              // == Matlab decimate(x, 10)
#include <cmath>
#include <vector>

#include "../error.hpp"
#include "butterworth.hpp"

namespace pgnn::signal {

// Digital Chebyshev type I low-pass of even order 2..16, passband ripple rp dB, passband edge wn
// (fraction of the Nyquist frequency, 0 < wn < 1): bilinear transform with prewarping, equal to
// Matlab/scipy cheby1(order, rp, wn). Zeros at z = -1; DC gain 1/sqrt(1 + eps^2) (an even-order
// Chebyshev I starts at the bottom of its ripple).
inline SosFilter cheby1_lowpass(int order, double rp, double wn) {
  if (order < 2 || order > 16 || order % 2) PGNN_THROW("cheby1_lowpass: order must be even, 2..16");
  if (!(rp > 0) || !(wn > 0 && wn < 1)) PGNN_THROW("cheby1_lowpass: need rp > 0 and 0 < wn < 1");
  const double pi = 3.14159265358979323846;
  const double eps = std::sqrt(std::pow(10.0, rp / 10) - 1), mu = std::asinh(1 / eps) / order;
  const double wa = std::tan(pi * wn / 2);  // prewarped edge for s = (z-1)/(z+1)
  SosFilter f;
  f.order = order;
  for (int k = 1; k <= order / 2; ++k) {
    // Analog pole pair wa * (-sinh(mu) sin(th) +- i cosh(mu) cos(th)): s^2 + c s + w2, unit DC gain.
    const double th = pi * (2 * k - 1) / (2.0 * order);
    const double re = -wa * std::sinh(mu) * std::sin(th), im = wa * std::cosh(mu) * std::cos(th);
    const double c = -2 * re, w2 = re * re + im * im, d = 1 + c + w2, g = w2 / d;
    Section s;
    s.b = {g, 2 * g, g};
    s.a = {1.0, 2 * (w2 - 1) / d, (1 - c + w2) / d};
    f.sections.push_back(s);
  }
  const double dc = 1 / std::sqrt(1 + eps * eps);
  for (double& b : f.sections.front().b) b *= dc;
  return f;
}

// Matlab filtfilt's edge padding: 3 * (filter length - 1) = 3 * order samples.
inline long matlab_padlen(const SosFilter& f) { return 3L * f.order; }

// Rows that Matlab's decimate(x, r) keeps from n samples: nbeg = r - (r * ceil(n / r) - n),
// then every r-th (0-based: nbeg - 1, nbeg - 1 + r, ..., n - 1).
inline std::vector<std::size_t> matlab_decimate_rows(std::size_t n, int r) {
  if (r < 1) PGNN_THROW("matlab_decimate_rows: factor must be >= 1");
  const std::size_t rr = std::size_t(r), nout = (n + rr - 1) / rr, nbeg = rr - (rr * nout - n);
  std::vector<std::size_t> k;
  for (std::size_t i = nbeg - 1; i < n; i += rr) k.push_back(i);
  return k;
}

// Matlab decimate(x, r) with its default IIR filter: cheby1(8, 0.05, 0.8 / r), filtfilt, then
// the rows of matlab_decimate_rows. r = 1 returns x.
template <class S>
std::vector<S> matlab_decimate(const std::vector<S>& x, int r) {
  if (r == 1) return x;
  const auto f = cheby1_lowpass(8, 0.05, 0.8 / r);
  const std::vector<S> y = filtfilt(f, x, matlab_padlen(f));
  std::vector<S> o;
  for (std::size_t k : matlab_decimate_rows(x.size(), r)) o.push_back(y[k]);
  return o;
}

}  // namespace pgnn::signal
