#pragma once
// Butterworth low-pass design, zero-phase filtering and finite differences: how velocity and
// acceleration are estimated from measured positions for inverse-dynamics identification, the
// same way as scipy.signal / Matlab practice:
//   auto f = butter_lowpass(4, 20.0, 1000.0);            // == scipy.signal.butter(4, 20/500)
//   auto q = filtfilt(f, q_meas);                       // == scipy.signal.sosfiltfilt(sos, q_meas)
//   auto qd = central_difference(q, 1e-3), qdd = second_difference(q, 1e-3);
//   qd = decimate(qd, 10);                              // every 10th sample (no anti-alias filter)
// Offline API (allocates, throws pgnn::Error); not for the real-time loop.
#include <pgnn/error.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <complex>
#include <cstddef>
#include <cstdio>
#include <string>
#include <type_traits>
#include <vector>

namespace pgnn::signal {

/// One second-order section b(z)/a(z) with a[0] == 1. A first-order section has b[2] == a[2] == 0.
struct Section {
  std::array<double, 3> b{};
  std::array<double, 3> a{1.0, 0.0, 0.0};
};

/// Cascade of second-order sections (scipy's "sos" form): numerically robust for any order.
struct SosFilter {
  std::vector<Section> sections;
  int order = 0;
};

/// Polynomial form b(z)/a(z), coefficients of z^0, z^-1, ...; a[0] == 1 (scipy's "ba" form).
struct TransferFunction {
  std::vector<double> b;
  std::vector<double> a;
};

namespace detail {

inline std::string num(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", v);
  return buf;
}

template <class Scalar>
void check_scalar() {
  static_assert(std::is_floating_point_v<Scalar>, "pgnn::signal works on floating-point samples");
}

}  // namespace detail

/// Digital low-pass Butterworth of order 1..8 with -3 dB cut-off fc [Hz] at sample rate fs [Hz]:
/// bilinear transform with prewarping, equal to scipy.signal.butter(order, fc / (fs / 2)). Each
/// section is scaled to unit DC gain; sections are ordered by increasing pole radius (as scipy).
/// As with any direct-form design, rounding of the coefficients shifts the DC gain by about
/// eps / (fc/fs)^2 (1e-12 at fc/fs = 0.002): resample first if fc/fs is far below 1e-3.
inline SosFilter butter_lowpass(int order, double fc, double fs) {
  if (order < 1 || order > 8) throw Error("butter_lowpass: order = " + std::to_string(order) + " is out of range, expected 1..8");
  if (!std::isfinite(fs) || !(fs > 0.0))
    throw Error("butter_lowpass: sample rate fs = " + detail::num(fs) + " Hz must be finite and > 0");
  if (!std::isfinite(fc) || !(fc > 0.0) || !(fc < 0.5 * fs))
    throw Error("butter_lowpass: cut-off fc = " + detail::num(fc) + " Hz must satisfy 0 < fc < fs/2 = " + detail::num(0.5 * fs) +
                " Hz");
  const double pi = 3.14159265358979323846;
  // Prewarped analog cut-off for s = (z-1)/(z+1); analog poles wa*exp(i*theta_k) in the left half
  // plane. A conjugate pair gives s^2 + c*s + wa^2 with c = 2*wa*sin((2k+1)*pi/(2n)).
  const double wa = std::tan(pi * fc / fs);
  const double w2 = wa * wa;
  SosFilter f;
  f.order = order;
  if (order % 2 == 1) {
    // Real pole s = -wa: (z-1) + wa*(z+1).
    Section s;
    const double g = wa / (1.0 + wa);
    s.b = {g, g, 0.0};
    s.a = {1.0, (wa - 1.0) / (wa + 1.0), 0.0};
    f.sections.push_back(s);
  }
  for (int k = 0; k < order / 2; ++k) {
    const double c = 2.0 * wa * std::sin((2 * k + 1) * pi / (2.0 * order));
    // (z-1)^2 + c*(z^2-1) + wa^2*(z+1)^2, normalised to a[0] = 1; zeros at z = -1 (twice).
    const double d = 1.0 + c + w2;
    const double g = w2 / d;
    Section s;
    s.b = {g, 2.0 * g, g};
    s.a = {1.0, 2.0 * (w2 - 1.0) / d, (1.0 - c + w2) / d};
    f.sections.push_back(s);
  }
  // |a2| is the squared pole radius (0 for the first-order section): poles nearest the unit
  // circle go last, like scipy's zpk2sos.
  std::stable_sort(f.sections.begin(), f.sections.end(),
                   [](const Section& x, const Section& y) { return std::abs(x.a[2]) < std::abs(y.a[2]); });
  return f;
}

/// Multiplies the sections out into b(z)/a(z); the trailing zeros of first-order sections are
/// dropped, so b and a have order + 1 coefficients.
inline TransferFunction to_transfer_function(const SosFilter& f) {
  TransferFunction tf{{1.0}, {1.0}};
  auto mul = [](const std::vector<double>& p, const std::array<double, 3>& q, std::size_t nq) {
    std::vector<double> r(p.size() + nq - 1, 0.0);
    for (std::size_t i = 0; i < p.size(); ++i)
      for (std::size_t j = 0; j < nq; ++j) r[i + j] += p[i] * q[j];
    return r;
  };
  for (const Section& s : f.sections) {
    const std::size_t n = (s.b[2] == 0.0 && s.a[2] == 0.0) ? 2 : 3;
    tf.b = mul(tf.b, s.b, n);
    tf.a = mul(tf.a, s.a, n);
  }
  return tf;
}

/// H(exp(i*2*pi*f/fs)), f in Hz.
inline std::complex<double> frequency_response(const SosFilter& flt, double f, double fs) {
  const double w = 2.0 * 3.14159265358979323846 * f / fs;
  const std::complex<double> z1 = std::polar(1.0, -w), z2 = z1 * z1;
  std::complex<double> h = 1.0;
  for (const Section& s : flt.sections) h *= (s.b[0] + s.b[1] * z1 + s.b[2] * z2) / (s.a[0] + s.a[1] * z1 + s.a[2] * z2);
  return h;
}

/// scipy.signal.sosfiltfilt's default padding: 3 * (number of b or a coefficients) = 3*(order+1).
inline std::size_t default_padlen(const SosFilter& f) {
  std::size_t zb = 0, za = 0;
  for (const Section& s : f.sections) {
    zb += s.b[2] == 0.0;
    za += s.a[2] == 0.0;
  }
  return 3 * (2 * f.sections.size() + 1 - std::min(zb, za));
}

namespace detail {

// Direct form II transposed (as scipy's sosfilt), section by section, with initial states
// zi[k] = {z0, z1} per section.
template <class Scalar>
void sosfilt_inplace(const SosFilter& f, std::vector<Scalar>& x, const std::vector<std::array<Scalar, 2>>& zi) {
  for (std::size_t k = 0; k < f.sections.size(); ++k) {
    const Section& s = f.sections[k];
    const Scalar b0 = Scalar(s.b[0]), b1 = Scalar(s.b[1]), b2 = Scalar(s.b[2]);
    const Scalar a1 = Scalar(s.a[1]), a2 = Scalar(s.a[2]);
    Scalar z0 = zi[k][0], z1 = zi[k][1];
    for (Scalar& v : x) {
      const Scalar in = v;
      const Scalar y = b0 * in + z0;
      z0 = b1 * in - a1 * y + z1;
      z1 = b2 * in - a2 * y;
      v = y;
    }
  }
}

// Steady-state section states for a unit constant input (scipy.signal.sosfilt_zi): a constant u
// into section k leaves it as G_k*u, with G_k its DC gain.
template <class Scalar>
std::vector<std::array<Scalar, 2>> sosfilt_zi(const SosFilter& f, Scalar level) {
  std::vector<std::array<Scalar, 2>> zi;
  Scalar u = level;
  for (const Section& s : f.sections) {
    const Scalar b0 = Scalar(s.b[0]), b1 = Scalar(s.b[1]), b2 = Scalar(s.b[2]);
    const Scalar a1 = Scalar(s.a[1]), a2 = Scalar(s.a[2]);
    const Scalar g = (b0 + b1 + b2) / (Scalar(1) + a1 + a2);
    const Scalar z1 = (b2 - a2 * g) * u;
    const Scalar z0 = (b1 - a1 * g) * u + z1;
    zi.push_back({z0, z1});
    u *= g;
  }
  return zi;
}

}  // namespace detail

/// Causal filtering from rest (scipy.signal.sosfilt with zero initial state). Has phase lag.
template <class Scalar>
std::vector<Scalar> sosfilt(const SosFilter& f, const std::vector<Scalar>& x) {
  detail::check_scalar<Scalar>();
  std::vector<Scalar> y = x;
  detail::sosfilt_inplace(f, y, std::vector<std::array<Scalar, 2>>(f.sections.size(), {Scalar(0), Scalar(0)}));
  return y;
}

/// Zero-phase forward-backward filtering, equal to scipy.signal.sosfiltfilt(sos, x) (padtype
/// "odd"): x is extended at both ends by padlen samples of odd reflection about x[0] and x[n-1],
/// each pass starts from the steady state for its first sample (so edges are not dominated by a
/// start-up transient), and the padding is cut off again. The magnitude response is |H|^2 (-6 dB
/// at fc). padlen < 0 selects default_padlen(f) = 3*(order+1); x needs more than padlen samples.
template <class Scalar>
std::vector<Scalar> filtfilt(const SosFilter& f, const std::vector<Scalar>& x, long padlen = -1) {
  detail::check_scalar<Scalar>();
  if (f.sections.empty()) throw Error("filtfilt: the filter has no sections");
  const std::size_t pad = padlen < 0 ? default_padlen(f) : static_cast<std::size_t>(padlen);
  const std::size_t n = x.size();
  if (n <= pad)
    throw Error("filtfilt: the input has " + std::to_string(n) + " samples but at least " + std::to_string(pad + 1) +
                " are needed (padding of " + std::to_string(pad) + " samples at each end for a filter of order " +
                std::to_string(f.order) + ")");
  std::vector<Scalar> ext;
  ext.reserve(n + 2 * pad);
  for (std::size_t i = pad; i >= 1; --i) ext.push_back(Scalar(2) * x[0] - x[i]);
  ext.insert(ext.end(), x.begin(), x.end());
  for (std::size_t i = 1; i <= pad; ++i) ext.push_back(Scalar(2) * x[n - 1] - x[n - 1 - i]);

  detail::sosfilt_inplace(f, ext, detail::sosfilt_zi(f, ext.front()));
  std::reverse(ext.begin(), ext.end());
  detail::sosfilt_inplace(f, ext, detail::sosfilt_zi(f, ext.front()));
  std::reverse(ext.begin(), ext.end());
  return std::vector<Scalar>(ext.begin() + static_cast<std::ptrdiff_t>(pad), ext.begin() + static_cast<std::ptrdiff_t>(pad + n));
}

namespace detail {

template <class Scalar>
void check_difference_args(const char* what, std::size_t n, std::size_t need, double dt) {
  check_scalar<Scalar>();
  if (!std::isfinite(dt) || !(dt > 0.0))
    throw Error(std::string(what) + ": sample time dt = " + num(dt) + " must be finite and > 0");
  if (n < need)
    throw Error(std::string(what) + ": the input has " + std::to_string(n) + " samples but at least " + std::to_string(need) +
                " are needed");
}

}  // namespace detail

/// First derivative with sample time dt: central differences inside, second-order one-sided
/// differences at the two ends (numpy.gradient(x, dt, edge_order=2)). Exact for quadratics.
/// Needs at least 3 samples.
template <class Scalar>
std::vector<Scalar> central_difference(const std::vector<Scalar>& x, double dt) {
  const std::size_t n = x.size();
  detail::check_difference_args<Scalar>("central_difference", n, 3, dt);
  const Scalar h2 = Scalar(2 * dt);
  std::vector<Scalar> d(n);
  d[0] = (Scalar(-3) * x[0] + Scalar(4) * x[1] - x[2]) / h2;
  for (std::size_t i = 1; i + 1 < n; ++i) d[i] = (x[i + 1] - x[i - 1]) / h2;
  d[n - 1] = (Scalar(3) * x[n - 1] - Scalar(4) * x[n - 2] + x[n - 3]) / h2;
  return d;
}

/// Second derivative with sample time dt: (x[i+1] - 2 x[i] + x[i-1]) / dt^2 inside, second-order
/// one-sided (2 x0 - 5 x1 + 4 x2 - x3) / dt^2 at the two ends. Exact for cubics. Needs at least 4
/// samples.
template <class Scalar>
std::vector<Scalar> second_difference(const std::vector<Scalar>& x, double dt) {
  const std::size_t n = x.size();
  detail::check_difference_args<Scalar>("second_difference", n, 4, dt);
  const Scalar h = Scalar(dt * dt);
  std::vector<Scalar> d(n);
  d[0] = (Scalar(2) * x[0] - Scalar(5) * x[1] + Scalar(4) * x[2] - x[3]) / h;
  for (std::size_t i = 1; i + 1 < n; ++i) d[i] = (x[i + 1] - Scalar(2) * x[i] + x[i - 1]) / h;
  d[n - 1] = (Scalar(2) * x[n - 1] - Scalar(5) * x[n - 2] + Scalar(4) * x[n - 3] - x[n - 4]) / h;
  return d;
}

// Gautier's diffcent: central differences inside, first-order one-sided differences at the ends
// (the IDIM-LS scripts take qdd = diffcent(diffcent(q))).
template <class S>
std::vector<S> diffcent(const std::vector<S>& y, double h) {
  const std::size_t n = y.size();
  if (n < 3 || !(h > 0))
    throw Error("diffcent: need at least 3 samples and h > 0, got " + std::to_string(n) + " samples and h = " + detail::num(h));
  std::vector<S> d(n);
  d[0] = (y[1] - y[0]) / S(h);
  for (std::size_t i = 1; i + 1 < n; ++i) d[i] = (y[i + 1] - y[i - 1]) / S(2 * h);
  d[n - 1] = (y[n - 1] - y[n - 2]) / S(h);
  return d;
}

/// Every factor-th sample x[0], x[factor], ... No anti-alias filtering: for decimation with one,
/// see matlab_decimate (signal/decimate.hpp).
template <class T>
std::vector<T> decimate(const std::vector<T>& x, int factor) {
  if (factor < 1) throw Error("decimate: factor = " + std::to_string(factor) + " must be >= 1");
  const auto step = static_cast<std::size_t>(factor);
  std::vector<T> y;
  y.reserve((x.size() + step - 1) / step);
  for (std::size_t i = 0; i < x.size(); i += step) y.push_back(x[i]);
  return y;
}

}  // namespace pgnn::signal
