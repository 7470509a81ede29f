#pragma once
// Shared by the benchmarks: a roll-axis record of n samples (500 Hz) from the simulated C-arc plant,
// u = inverse dynamics (rigid body + cable + friction, none of it known to the physical model) plus
// 5 mV of white noise, and small command-line helpers.
#include <pgnn/fit/physical_fit.hpp>
#include <pgnn/metrics.hpp>
#include <pgnn/rows.hpp>
#include <pgnn/models/roll_axis_model.hpp>
#include <pgnn/nn/random.hpp>
#include <pgnn/sim/roll_axis_plant.hpp>
#include <pgnn/sim/trajectory.hpp>

#include <cstdlib>
#include <cstring>
#include <string>

namespace bench {

struct Record {
  pgnn::Motion<double> m;
  pgnn::VectorX<double> u;
};

// Consecutive training trajectories (seeds 1, 2, ...) until n samples, cut at n.
inline Record roll_axis_record(pgnn::Index n) {
  Record r{pgnn::Motion<double>{pgnn::VectorX<double>(n), pgnn::VectorX<double>(n), pgnn::VectorX<double>(n)},
           pgnn::VectorX<double>(n)};
  pgnn::sim::RollAxisPlant<double> plant;
  pgnn::SplitMix64 noise(99);
  pgnn::Index k = 0;
  for (std::uint64_t seed = 1; k < n; ++seed) {
    const auto tr = pgnn::sim::make_training_trajectory(seed);
    for (std::size_t i = 0; i < tr.size() && k < n; ++i, ++k) {
      r.m.q(k) = tr.theta[i];
      r.m.qd(k) = tr.dtheta[i];
      r.m.qdd(k) = tr.ddtheta[i];
      r.u(k) = plant.inverse_dynamics(r.m.q(k), r.m.qd(k), r.m.qdd(k)) + 0.005 * noise.normal();
    }
  }
  return r;
}

inline pgnn::AugmentedModel<pgnn::RollAxisModeld> roll_axis_model() {
  pgnn::AugmentedModel<pgnn::RollAxisModeld> model;
  model.base.set_phi(pgnn::sim::RollAxisParameters<double>{}.phi);
  return model;
}

inline pgnn::VectorX<double> initial_zeta() { return pgnn::RollAxisModel<double>::initial_guess(); }

inline bool has_flag(int argc, char** argv, const char* f) {
  for (int i = 1; i < argc; ++i)
    if (std::strcmp(argv[i], f) == 0) return true;
  return false;
}
inline std::string flag_string(int argc, char** argv, const char* f, const std::string& def) {
  const std::size_t n = std::strlen(f);
  for (int i = 1; i < argc; ++i)
    if (std::strncmp(argv[i], f, n) == 0 && argv[i][n] == '=') return argv[i] + n + 1;
  return def;
}
inline long flag_value(int argc, char** argv, const char* f, long def) {
  const std::string s = flag_string(argc, argv, f, "");
  return s.empty() ? def : std::atol(s.c_str());
}
inline bool smoke() { return std::getenv("PGNN_BENCH_SMOKE") != nullptr; }

}  // namespace bench
