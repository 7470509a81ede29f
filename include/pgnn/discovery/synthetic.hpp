#pragma once
// Synthetic records with a hidden effect, for the discovery tests and the evaluation program:
// a linear axis u = M qdd + Fv qd + Fc sgn(qd) + offset + hidden effects + AR(1) noise, under a
// known (open-loop) multi-sine excitation.
#include <cmath>
#include <cstdint>
#include <vector>

#include "../models/effects.hpp"
#include "../nn/random.hpp"
#include "../types.hpp"
#include "candidates.hpp"

namespace pgnn::discovery {

struct HiddenEffect {
  Effect<double> effect;
  std::vector<double> amplitude;  // one per column
};

struct SyntheticOptions {
  Index samples = 3000;
  double Ts = 0.01;
  double range = 1.2;       // peak |q|
  double noise_std = 0.05;  // marginal std of the AR(1) input noise
  double noise_ar = 0.5;    // AR(1) coefficient (autocorrelated noise)
  double M = 2.0, Fv = 1.0, Fc = 0.3, offset = 0.1, v_eps = 0.0;
  std::uint64_t seed = 1;
};

struct SyntheticRecord {
  Motion<double> m;
  VectorX<double> u, u_clean, hidden;  // hidden: the hidden effects' contribution alone
};

// Multi-sine excitation with random phases (and seed-dependent frequencies) and short dwells.
inline Motion<double> multisine_motion(const SyntheticOptions& o) {
  SplitMix64 rng(o.seed * 0x9E3779B97F4A7C15ull + 17);
  const int K = 5;
  std::vector<double> a(K), w(K), ph(K);
  double asum = 0;
  for (int i = 0; i < K; ++i) {
    w[std::size_t(i)] = 2 * 3.14159265358979323846 * (0.04 + 0.5 * double(i) / K + 0.05 * rng.uniform());
    a[std::size_t(i)] = 1.0 / (1.0 + i);
    ph[std::size_t(i)] = 6.283185307179586 * rng.uniform();
    asum += a[std::size_t(i)];
  }
  Motion<double> m{VectorX<double>(o.samples), VectorX<double>(o.samples), VectorX<double>(o.samples)};
  for (Index k = 0; k < o.samples; ++k) {
    const double t = double(k) * o.Ts;
    double q = 0, qd = 0, qdd = 0;
    for (std::size_t i = 0; i < std::size_t(K); ++i) {
      q += a[i] * std::sin(w[i] * t + ph[i]);
      qd += a[i] * w[i] * std::cos(w[i] * t + ph[i]);
      qdd -= a[i] * w[i] * w[i] * std::sin(w[i] * t + ph[i]);
    }
    const double s = o.range / asum;
    m.q(k) = s * q;
    m.qd(k) = s * qd;
    m.qdd(k) = s * qdd;
  }
  return m;
}

inline VectorX<double> hidden_contribution(const std::vector<HiddenEffect>& hidden, const Motion<double>& m) {
  VectorX<double> h = VectorX<double>::Zero(m.size());
  for (const auto& he : hidden) {
    const MatrixX<double> C = effect_regressor(he.effect, m);
    for (Index j = 0; j < C.cols(); ++j) h += C.col(j) * he.amplitude[std::size_t(j)];
  }
  return h;
}

inline SyntheticRecord make_synthetic(const SyntheticOptions& o, const std::vector<HiddenEffect>& hidden) {
  SyntheticRecord r;
  r.m = multisine_motion(o);
  const Index n = r.m.size();
  r.u_clean.resize(n);
  for (Index k = 0; k < n; ++k)
    r.u_clean(k) = o.M * r.m.qdd(k) + o.Fv * r.m.qd(k) + o.Fc * smooth_sign(r.m.qd(k), o.v_eps) + o.offset;
  r.hidden = hidden_contribution(hidden, r.m);
  r.u_clean += r.hidden;
  SplitMix64 rng(o.seed ^ 0xABCDEF12345ull);
  r.u = r.u_clean;
  double e = 0;
  const double innov = o.noise_std * std::sqrt(1 - o.noise_ar * o.noise_ar);
  for (Index k = 0; k < n; ++k) {
    e = k == 0 ? o.noise_std * rng.normal() : o.noise_ar * e + innov * rng.normal();
    r.u(k) += e;
  }
  return r;
}

// Scales a hidden effect so that its contribution has the given RMS over the record.
inline HiddenEffect scaled_effect(Effect<double> e, std::vector<double> shape, double target_rms, const Motion<double>& m) {
  HiddenEffect he{e, shape};
  const VectorX<double> h = hidden_contribution({he}, m);
  const double r = std::sqrt(h.squaredNorm() / double(h.size()));
  for (auto& a : he.amplitude) a *= r > 0 ? target_rms / r : 0.0;
  return he;
}

}  // namespace pgnn::discovery
