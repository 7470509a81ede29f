// A custom base model in use: the belt drive of belt_drive_model.hpp with a linear spring effect,
// fitted to a simulated record, saved, loaded and run sample by sample in real time.
#include <cmath>
#include <cstdio>
#include <string>

#include <pgnn/fit/physical_fit.hpp>
#include <pgnn/io/model_file.hpp>
#include <pgnn/nn/random.hpp>
#include <pgnn/realtime/realtime_feedforward.hpp>

#include "belt_drive_model.hpp"

int main() {
  using namespace pgnn;
  using Belt = belt::BeltDriveModel<double>;
  // A record: a two-tone position sweep at 1 kHz, and the input of the true drive plus noise.
  const double Ts = 1e-3;
  const Index n = 6000;
  Motion<double> m{VectorX<double>(n), VectorX<double>(n), VectorX<double>(n)};
  for (Index k = 0; k < n; ++k) {
    const double pi = 3.14159265358979323846, t = double(k) * Ts, w1 = 2 * pi * 0.7, w2 = 2 * pi * 1.9;
    m.q(k) = 0.3 * std::sin(w1 * t) + 0.1 * std::sin(w2 * t);
    m.qd(k) = 0.3 * w1 * std::cos(w1 * t) + 0.1 * w2 * std::cos(w2 * t);
    m.qdd(k) = -0.3 * w1 * w1 * std::sin(w1 * t) - 0.1 * w2 * w2 * std::sin(w2 * t);
  }
  AugmentedModel<Belt> truth;
  truth.base.v_eps = 0.01;
  truth.add_effect(make_effect<double>(EffectKind::linear_spring));  // q0 = 0: the spring's reference
  VectorX<double> zeta_true(6);
  zeta_true << 0.8, 4.0, 0.3, 0.25, 3.0, 0.05;  // [M0, Mq, Fv, Fc, linear_spring.k, c]
  SplitMix64 rng(7);
  VectorX<double> u = truth.evaluate(m, zeta_true);
  for (Index k = 0; k < n; ++k) u(k) += 0.01 * rng.normal();

  // Fit: the same structure from a rough initial guess (c searched from 0).
  PgnnFeedforward<Belt> ff;
  ff.model = truth;
  ff.sample_time = Ts;
  VectorX<double> zeta0(6);
  zeta0 << 1, 1, 0.1, 0.1, 1, 0.0;
  ff.zeta = fit_physical(ff.model, m, u, zeta0).zeta;
  const auto names = ff.model.parameter_names();
  for (int i = 0; i < ff.model.num_params(); ++i)
    std::printf("%-18s true %8.4f  fitted %8.4f\n", names[std::size_t(i)].c_str(), zeta_true(i), ff.zeta(i));
  for (const auto& why : ff.model.implausible_effects(ff.zeta)) std::printf("implausible: %s\n", why.c_str());

  // Save, load, and run in real time: the same values as the batch model.
  save_model(ff, "belt_drive.model.json");
  RealtimeFeedforward<Belt> rt(load_model<Belt>("belt_drive.model.json", Ts));
  const VectorX<double> f = ff.model.evaluate(m, ff.zeta);
  double worst = 0;
  for (Index k = 0; k < n; ++k) worst = std::max(worst, std::abs(rt.step(m.q(k), m.qd(k), m.qdd(k)) - f(k)));
  std::printf("real time vs batch: max |difference| %.3g\n", worst);
  return worst < 1e-9 ? 0 : 1;
}
