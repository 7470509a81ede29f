#pragma once
// The low-pass before differentiation, sized from the log instead of a fixed fraction of fs:
//  - choose_cutoff(q, fs): a noise-floor criterion on the position that needs no model;
//  - settling_samples(f): how long the filter's start-up transient lasts, which sets both the
//    filtfilt padding and the samples dropped at each end (a fixed count is far too short at
//    low cut-offs, where the transient spans thousands of samples).
//
// The criterion (Morozov's discrepancy principle). Zero-phase filtering at fc removes the
// residual R(fc) = mean (q - LP_fc q)^2, which falls as fc rises. The position's noise has a
// variance sigma^2 that can be estimated from the log: the encoder quantum D (the smallest step
// the position takes, when the steps are its multiples) gives D^2 / 12, and white noise shows as
// the flat power density N above 0.25 fs (N fs / 2); sigma^2 is their sum (white noise of a
// tenth of the quantum does not whiten the quantisation error of a slow axis, so both add up).
// The cut-off is the lowest grid frequency whose residual does not exceed `margin` x sigma^2: the
// filter removes no more than the noise (the motion it removes is about the noise it lets
// through), wherever the noise's power lies (quantisation noise of a slow axis is far from
// white), and as little of the motion as that allows. Without measurable noise the
// cut-off goes to the top of the grid.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "../error.hpp"
#include "../signal/butterworth.hpp"

namespace pgnn::preprocess {

// Samples until the step response of one pass of f stays within tol of its final value (at least 1).
inline std::size_t settling_samples(const signal::SosFilter& f, double tol = 1e-3, std::size_t max_samples = 10000000) {
  if (f.sections.empty()) return 0;
  // State-space step response, section by section, without storing it.
  std::vector<std::array<double, 2>> z(f.sections.size(), {0.0, 0.0});
  double dc = 1;
  for (const auto& s : f.sections) dc *= (s.b[0] + s.b[1] + s.b[2]) / (1 + s.a[1] + s.a[2]);
  std::size_t last = 0, quiet = 0;
  for (std::size_t k = 0; k < max_samples; ++k) {
    double v = 1;
    for (std::size_t j = 0; j < f.sections.size(); ++j) {
      const auto& s = f.sections[j];
      const double y = s.b[0] * v + z[j][0];
      z[j][0] = s.b[1] * v - s.a[1] * y + z[j][1];
      z[j][1] = s.b[2] * v - s.a[2] * y;
      v = y;
    }
    if (std::abs(v - dc) > tol * std::abs(dc)) {
      last = k;
      quiet = 0;
    } else if (++quiet > 64 && quiet > last) {
      break;  // quiet for longer than the transient so far
    }
  }
  return last + 1;
}

// Zero-phase filtering with odd padding as long as the transient (scipy's padlen argument), capped
// by the record length.
template <class T>
std::vector<T> filtfilt_settled(const signal::SosFilter& f, const std::vector<T>& x) {
  const std::size_t pad = std::min<std::size_t>(x.size() - 1, settling_samples(f, 1e-3));
  return signal::filtfilt(f, x, long(pad));
}

struct CutoffChoice {
  double cutoff_hz = 0;
  std::string reason;            // one line for the user
  std::vector<double> grid_hz;   // ascending
  std::vector<double> residual;  // R(fc) on the grid
  double quantum = 0;            // encoder quantum found in the position (0: none)
  double noise_variance = 0;     // sigma^2
  double noise_density = 0;      // one-sided white-noise density N (for the acceleration noise)
};

struct CutoffCriterion {
  int order = 4;       // of the Butterworth low-pass
  double margin = 1;   // residual allowed, in units of the noise variance
  double scale = 1;    // factor on the chosen grid frequency
  int per_octave = 4;  // grid resolution
  double top = 0.45;   // highest grid frequency / fs
};

// The encoder quantum: the smallest non-zero step of x if (nearly) every step is a multiple of it.
inline double position_quantum(const std::vector<double>& x) {
  double amax = 0;
  for (double v : x) amax = std::max(amax, std::abs(v));
  const double floor = 1e-12 * std::max(amax, 1e-300);
  double d = 0;
  std::size_t moves = 0;
  for (std::size_t k = 1; k < x.size(); ++k) {
    const double s = std::abs(x[k] - x[k - 1]);
    if (s > floor) d = d == 0 ? s : std::min(d, s), ++moves;
  }
  if (moves < 10 || d == 0) return 0;
  std::size_t multiples = 0;
  for (std::size_t k = 1; k < x.size(); ++k) {
    const double r = std::abs(x[k] - x[k - 1]) / d;
    if (r > 0.5 && std::abs(r - std::round(r)) < 0.02) ++multiples;
  }
  return double(multiples) >= 0.9 * double(moves) ? d : 0;
}

namespace detail {

inline std::string fmt_hz(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.4g", v);
  return b;
}

}  // namespace detail

// q: the position of one record; fs its sample rate. Needs at least 64 samples.
inline CutoffChoice choose_cutoff(const std::vector<double>& q, double fs, const CutoffCriterion& c = {}) {
  const std::size_t n = q.size();
  if (n < 64) throw Error("choose_cutoff: need at least 64 samples, got " + std::to_string(n));
  if (!(fs > 0) || !std::isfinite(fs)) throw Error("choose_cutoff: the sample rate must be finite and > 0");
  // Lowest grid frequency: the filter's settling time (about 2.5 / fc for order 4 at 1e-3) at most
  // an eighth of the record, so that the edges it costs leave most of the record; and not so low
  // that the filter's DC gain suffers from rounding (fc / fs > 1e-4).
  const double f_lo = std::max(20.0 * fs / double(n), 1e-4 * fs), f_hi = c.top * fs;
  CutoffChoice out;
  if (!(f_lo < f_hi / 2)) {
    out.cutoff_hz = f_hi;
    out.reason = "record too short for a cut-off search; highest cut-off " + detail::fmt_hz(f_hi) + " Hz";
    return out;
  }
  const double ratio = std::pow(2.0, 1.0 / c.per_octave);
  for (double f = f_hi; f >= f_lo; f /= ratio) out.grid_hz.push_back(f);
  std::reverse(out.grid_hz.begin(), out.grid_hz.end());
  const std::size_t m = out.grid_hz.size();
  std::vector<double> R(m);
  for (std::size_t j = 0; j < m; ++j) {
    const auto flt = signal::butter_lowpass(c.order, out.grid_hz[j], fs);
    const std::vector<double> y = filtfilt_settled(flt, q);
    // Same interior for every cut-off: the transient of the lowest one is excluded everywhere.
    const std::size_t e = std::min(n / 4, settling_samples(signal::butter_lowpass(c.order, out.grid_hz[0], fs), 1e-3));
    double s = 0;
    for (std::size_t k = e; k + e < n; ++k) s += (q[k] - y[k]) * (q[k] - y[k]);
    R[j] = s / double(n - 2 * e);
  }
  out.residual = R;
  // White noise: the mean density over the top of the band.
  double N = 0;
  int cnt = 0;
  for (std::size_t j = 0; j + 1 < m; ++j)
    if (out.grid_hz[j] >= 0.25 * fs) N += std::max(0.0, (R[j] - R[j + 1]) / (out.grid_hz[j + 1] - out.grid_hz[j])), ++cnt;
  N = cnt > 0 ? N / cnt : 0;
  out.noise_density = N;
  out.quantum = position_quantum(q);
  const double var_white = N * fs / 2, var_quant = out.quantum * out.quantum / 12;
  out.noise_variance = var_white + var_quant;
  char b[320];
  if (!(out.noise_variance > 0)) {
    out.cutoff_hz = f_hi;
    out.reason = "no measurable position noise: highest cut-off " + detail::fmt_hz(f_hi) + " Hz";
    return out;
  }
  std::size_t j = 0;
  while (j + 1 < m && R[j] > c.margin * out.noise_variance) ++j;
  out.cutoff_hz = std::min(f_hi, c.scale * out.grid_hz[j]);
  std::snprintf(b, sizeof b,
                "noise floor: the lowest cut-off that removes no more than the position's noise (variance %.3g from %s) "
                "is %.4g Hz",
                out.noise_variance,
                var_quant >= var_white ? ("an encoder quantum of " + detail::fmt_hz(out.quantum)).c_str()
                                       : ("white noise of std " + detail::fmt_hz(std::sqrt(var_white))).c_str(),
                out.cutoff_hz);
  out.reason = b;
  return out;
}

}  // namespace pgnn::preprocess
