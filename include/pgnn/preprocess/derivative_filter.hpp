#pragma once
// The low-pass before differentiation, sized from the log instead of a fixed fraction of fs:
//  - choose_cutoff(q, fs): a noise-floor criterion on the position that needs no model;
//  - settling_samples(f): how long the filter's start-up transient lasts, which sets both the
//    filtfilt padding and the samples dropped at each end (a fixed count is far too short at
//    low cut-offs, where the transient spans thousands of samples).
//
// The criterion. Zero-phase filtering at fc removes everything above fc; its residual power
// R(fc) = mean (q - LP_fc q)^2 falls as fc rises, with slope -dR/dfc = S(fc) + N, the position's
// signal and noise power densities. Above the motion's bandwidth only noise is left: the slope is
// the flat N there. The velocity and acceleration estimates are best (Wiener) when the filter passes
// exactly the frequencies where S > N, so fc is the highest grid frequency whose density exceeds
// `snr` x N; N is the mean density over the top of the band (above 0.25 fs, where trajectories
// seldom have power). With no noise the cut-off goes to the top of the grid.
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
  std::string reason;                  // one line for the user
  std::vector<double> grid_hz;         // ascending
  std::vector<double> density;         // -dR/dfc between grid_hz[j] and grid_hz[j+1]
  double noise_density = 0;            // N
};

struct CutoffCriterion {
  int order = 4;          // of the Butterworth low-pass
  double snr = 2;         // density ratio S + N > snr N: the passed band's signal exceeds the noise
  double scale = 1;       // factor on the crossing frequency
  int per_octave = 4;     // grid resolution
  double top = 0.45;      // highest grid frequency / fs
};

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
  // Lowest grid frequency: a few periods over the record, and not so low that the filter's DC gain
  // suffers from rounding (fc / fs > 1e-4).
  const double f_lo = std::max(4.0 * fs / double(n), 1e-4 * fs), f_hi = c.top * fs;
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
  out.density.resize(m - 1);
  for (std::size_t j = 0; j + 1 < m; ++j)
    out.density[j] = std::max(0.0, (R[j] - R[j + 1]) / (out.grid_hz[j + 1] - out.grid_hz[j]));
  double N = 0;
  int cnt = 0;
  for (std::size_t j = 0; j + 1 < m; ++j)
    if (out.grid_hz[j] >= 0.25 * fs) N += out.density[j], ++cnt;
  N = cnt > 0 ? N / cnt : out.density.back();
  out.noise_density = N;
  std::size_t cross = 0;  // first band above which every density is noise-like
  bool found = false;
  for (std::size_t j = m - 1; j-- > 0;)
    if (out.grid_hz[j] < 0.25 * fs && out.density[j] > c.snr * N) {
      cross = j + 1;
      found = true;
      break;
    }
  if (!found || N <= 0) {
    out.cutoff_hz = f_hi;
    out.reason = N <= 0 ? "no measurable position noise: highest cut-off " + detail::fmt_hz(f_hi) + " Hz"
                        : "the position's power density exceeds " + detail::fmt_hz(c.snr) +
                              "x the noise floor at every frequency: highest cut-off " + detail::fmt_hz(f_hi) + " Hz";
    return out;
  }
  out.cutoff_hz = std::min(f_hi, c.scale * out.grid_hz[cross]);
  const double sigma = std::sqrt(N * fs / 2);
  char b[256];
  std::snprintf(b, sizeof b,
                "noise floor: the position's power density falls below %gx its high-frequency floor (white noise of "
                "std %.3g) above %.4g Hz; cut-off %.4g Hz",
                c.snr, sigma, out.grid_hz[cross], out.cutoff_hz);
  out.reason = b;
  return out;
}

}  // namespace pgnn::preprocess
