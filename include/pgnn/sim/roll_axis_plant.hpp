#pragma once
// Simulated roll axis of an interventional X-ray C-arc (after Kon et al., IFAC 2023).
//
// Inverse dynamics, input u in V (all "physical" constants are pre-scaled so that forces are in V):
//   u = (M + dM(theta)) theta'' + dM'(theta) theta'^2 / 2      rigid body + cable moving mass
//     + m g (y cos theta - z sin theta) cos phi                 gravity (paper's model)
//     + d theta'                                                viscous  (paper's model)
//     + F_f(theta, theta')                                      configuration-dependent friction
//     - k s softplus((theta0 - theta) / s)                      one-sided cable spring
// with M = m (y^2 + z^2) + J_xx. The paper's 5-parameter physical model {m, y, z, J_xx, d} captures
// the first bracket's M term, gravity and viscous friction only; everything else is hidden.
//
// Friction (regularised Stribeck, smooth so RK4 integrates it without chatter at reversals):
//   F_f = [Fc(theta) + (Fs(theta) - Fc(theta)) exp(-(theta'/v_s)^2)] tanh(theta'/v_eps)
//   Fc(theta) = fc0 + fc1 |cos theta|   (roller normal force follows the gravity load)
//   Fs(theta) = static_ratio Fc(theta)
// The Stribeck dip (Fs > Fc) with a PD loop gives mild stick-slip at creep speeds.
//
// The cable pulls the arc back towards theta0 once it is rotated beyond theta0 (negative side);
// softplus makes the onset C-infinity over a width s. Its moving mass dM(theta) is a logistic step
// that grows for negative theta; the dM'/2 theta'^2 term keeps the model energy consistent.
//
// Actuation saturates at +-u_max; the encoder rounds to multiples of its resolution after additive
// Gaussian noise (the encoder itself is exact, the noise stands in for vibration and electronics).
// The continuous dynamics are integrated with fixed-step RK4 sub-steps under a zero-order-hold input.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <random>
#include <sstream>
#include <string>

#include "pgnn/error.hpp"
#include "pgnn/sim/trajectory.hpp"

namespace pgnn::sim {

template <class Scalar = double>
struct RollAxisParameters {
  // Rigid body (paper's model). Mass in "V s^2 / m^2" so that m g times metres is V.
  Scalar m = 10.0;                   // scaled mass
  Scalar y = 0.022;                  // m, centre-of-mass offset
  Scalar z = -0.013;                 // m, centre-of-mass offset
  Scalar J = 2.0;                    // V s^2 / rad, inertia about the centre of mass (dominates M)
  Scalar d = 2.5;                    // V s / rad, viscous friction
  Scalar g = 9.81;                   // m / s^2
  Scalar phi = deg2rad(Scalar(20));  // rad, known angulation of the other axis

  // Cable.
  Scalar cable_onset = deg2rad(Scalar(-35));        // rad, theta0
  Scalar cable_stiffness = 2.5;                     // V / rad, k
  Scalar cable_smoothing = deg2rad(Scalar(2));      // rad, s
  Scalar cable_mass = 0.25;                         // V s^2 / rad, max extra inertia
  Scalar cable_mass_center = deg2rad(Scalar(-30));  // rad, midpoint of the logistic step
  Scalar cable_mass_width = deg2rad(Scalar(10));    // rad, width of the logistic step

  // Friction.
  Scalar fc0 = 0.20;                         // V, load-independent Coulomb level
  Scalar fc1 = 0.25;                         // V, load-dependent Coulomb level
  Scalar static_ratio = 1.5;                 // Fs / Fc
  Scalar v_stribeck = deg2rad(Scalar(0.5));  // rad/s
  Scalar v_eps = deg2rad(Scalar(0.02));      // rad/s, tanh regularisation

  // Actuator and sensor.
  Scalar u_max = 5.0;                                   // V
  Scalar encoder_resolution = deg2rad(Scalar(0.0119));  // rad per count
  Scalar noise_std = deg2rad(Scalar(0.001));            // rad, additive before quantisation
  int substeps = 10;                                    // RK4 sub-steps per sample

  Scalar inertia() const noexcept { return m * (y * y + z * z) + J; }

  std::string describe() const {
    std::ostringstream os;
    os << "C-arc roll-axis plant (u in V, angles in rad unless noted)\n"
       << "  rigid body: m=" << m << " y=" << y << " m z=" << z << " m J=" << J << " -> M=" << inertia() << "  d=" << d
       << " g=" << g << " phi=" << rad2deg(phi) << " deg\n"
       << "  gravity amplitude m g sqrt(y^2+z^2) cos(phi) = " << m * g * std::sqrt(y * y + z * z) * std::cos(phi) << " V\n"
       << "  cable: onset=" << rad2deg(cable_onset) << " deg k=" << cable_stiffness
       << " V/rad smoothing=" << rad2deg(cable_smoothing) << " deg; moving mass " << cable_mass << " centred at "
       << rad2deg(cable_mass_center) << " deg width " << rad2deg(cable_mass_width) << " deg\n"
       << "  friction (regularised Stribeck): Fc = " << fc0 << " + " << fc1 << " |cos theta| V, Fs/Fc=" << static_ratio
       << " v_s=" << rad2deg(v_stribeck) << " deg/s v_eps=" << rad2deg(v_eps) << " deg/s\n"
       << "  actuator: +-" << u_max << " V; encoder " << rad2deg(encoder_resolution) << " deg/count, noise std "
       << rad2deg(noise_std) << " deg; RK4 sub-steps " << substeps << "\n";
    return os.str();
  }
};

template <class Scalar = double>
struct RollAxisState {
  Scalar theta{};
  Scalar dtheta{};
};

template <class Scalar = double>
class RollAxisPlant {
public:
  using Parameters = RollAxisParameters<Scalar>;
  using State = RollAxisState<Scalar>;

  explicit RollAxisPlant(const Parameters& p = Parameters{}) : p_(p) {
    if (!(p.J > 0) || !(p.u_max > 0) || !(p.encoder_resolution >= 0) || !(p.noise_std >= 0) || !(p.v_eps > 0) ||
        !(p.v_stribeck > 0) || !(p.cable_smoothing > 0) || !(p.cable_mass_width > 0) || p.substeps < 1 || !(p.cable_mass >= 0))
      throw Error("RollAxisPlant: invalid parameters");
    M_ = p.inertia();
    gcos_ = p.m * p.g * std::cos(p.phi);
  }

  const Parameters& parameters() const noexcept { return p_; }
  const State& state() const noexcept { return x_; }

  // Places the axis at rest (or moving) and restarts the measurement-noise stream.
  void reset(Scalar theta, Scalar dtheta = 0, std::uint64_t seed = 0) noexcept {
    x_ = {theta, dtheta};
    rng_.seed(seed);
    have_spare_ = false;
  }

  Scalar saturate(Scalar u) const noexcept { return std::min(p_.u_max, std::max(-p_.u_max, u)); }

  // Advances by Ts with u (saturated here) and an external torque tau_ext (V) held constant.
  // Returns the applied input.
  Scalar step(Scalar u, Scalar Ts, Scalar tau_ext = 0) noexcept {
    const Scalar ua = saturate(u);
    const Scalar f = ua + tau_ext;
    const Scalar h = Ts / static_cast<Scalar>(p_.substeps);
    for (int i = 0; i < p_.substeps; ++i) {
      const Scalar th = x_.theta, w = x_.dtheta;
      const Scalar k1x = w, k1v = acceleration(th, w, f);
      const Scalar k2x = w + h / 2 * k1v, k2v = acceleration(th + h / 2 * k1x, k2x, f);
      const Scalar k3x = w + h / 2 * k2v, k3v = acceleration(th + h / 2 * k2x, k3x, f);
      const Scalar k4x = w + h * k3v, k4v = acceleration(th + h * k3x, k4x, f);
      x_.theta = th + h / 6 * (k1x + 2 * k2x + 2 * k3x + k4x);
      x_.dtheta = w + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v);
    }
    return ua;
  }

  // Encoder reading: true angle plus noise, rounded to whole counts.
  Scalar measure() noexcept {
    Scalar th = x_.theta;
    if (p_.noise_std > 0) th += p_.noise_std * normal();
    return quantize(th);
  }
  Scalar quantize(Scalar theta) const noexcept {
    if (p_.encoder_resolution <= 0) return theta;
    return std::round(theta / p_.encoder_resolution) * p_.encoder_resolution;
  }

  // --- Model pieces, all as input (V) needed to produce the motion. ---
  // The paper's physical model with the true parameters.
  Scalar rigid_body_input(Scalar theta, Scalar dtheta, Scalar ddtheta) const noexcept {
    return M_ * ddtheta + gravity(theta) + p_.d * dtheta;
  }
  // What the physical model misses.
  Scalar parasitic_input(Scalar theta, Scalar dtheta, Scalar ddtheta) const noexcept {
    return cable_inertia(theta) * ddtheta + cable_inertia_slope(theta) * dtheta * dtheta / 2 + friction(theta, dtheta) +
           cable_input(theta);
  }
  Scalar inverse_dynamics(Scalar theta, Scalar dtheta, Scalar ddtheta) const noexcept {
    return rigid_body_input(theta, dtheta, ddtheta) + parasitic_input(theta, dtheta, ddtheta);
  }
  // Forward dynamics for a total generalised force f = u + tau_ext.
  Scalar acceleration(Scalar theta, Scalar dtheta, Scalar f) const noexcept {
    const Scalar rest = gravity(theta) + p_.d * dtheta + friction(theta, dtheta) + cable_input(theta) +
                        cable_inertia_slope(theta) * dtheta * dtheta / 2;
    return (f - rest) / (M_ + cable_inertia(theta));
  }

  Scalar gravity(Scalar theta) const noexcept { return gcos_ * (p_.y * std::cos(theta) - p_.z * std::sin(theta)); }
  Scalar friction(Scalar theta, Scalar dtheta) const noexcept {
    const Scalar fc = p_.fc0 + p_.fc1 * std::abs(std::cos(theta));
    const Scalar fs = p_.static_ratio * fc;
    const Scalar r = dtheta / p_.v_stribeck;
    return (fc + (fs - fc) * std::exp(-r * r)) * std::tanh(dtheta / p_.v_eps);
  }
  // Input that holds the cable tension (negative: the cable pulls towards positive theta).
  Scalar cable_input(Scalar theta) const noexcept {
    const Scalar s = p_.cable_smoothing;
    return -p_.cable_stiffness * s * softplus((p_.cable_onset - theta) / s);
  }
  Scalar cable_inertia(Scalar theta) const noexcept {
    return p_.cable_mass * logistic((p_.cable_mass_center - theta) / p_.cable_mass_width);
  }
  Scalar cable_inertia_slope(Scalar theta) const noexcept {
    const Scalar l = logistic((p_.cable_mass_center - theta) / p_.cable_mass_width);
    return -p_.cable_mass * l * (1 - l) / p_.cable_mass_width;
  }

private:
  static Scalar softplus(Scalar x) noexcept { return x > 0 ? x + std::log1p(std::exp(-x)) : std::log1p(std::exp(x)); }
  static Scalar logistic(Scalar x) noexcept {
    if (x >= 0) return 1 / (1 + std::exp(-x));
    const Scalar e = std::exp(x);
    return e / (1 + e);
  }
  // Box-Muller on 53-bit uniforms: the same numbers on every standard library.
  Scalar normal() noexcept {
    if (have_spare_) {
      have_spare_ = false;
      return spare_;
    }
    const double two_pi = 6.283185307179586476925;
    double u1 = static_cast<double>(rng_() >> 11) * (1.0 / 9007199254740992.0);
    const double u2 = static_cast<double>(rng_() >> 11) * (1.0 / 9007199254740992.0);
    if (u1 <= 0) u1 = 1.0 / 9007199254740992.0;
    const double r = std::sqrt(-2.0 * std::log(u1));
    spare_ = static_cast<Scalar>(r * std::sin(two_pi * u2));
    have_spare_ = true;
    return static_cast<Scalar>(r * std::cos(two_pi * u2));
  }

  Parameters p_;
  Scalar M_{};
  Scalar gcos_{};
  State x_{};
  std::mt19937_64 rng_{0};
  Scalar spare_{};
  bool have_spare_ = false;
};

}  // namespace pgnn::sim
