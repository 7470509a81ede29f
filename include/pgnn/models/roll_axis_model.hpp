#pragma once
// Physical model of the roll axis of a C-arc (Kon et al., IFAC 2023):
//   u = M qdd + m g (y cos q - z sin q) cos phi + d qd,   M = m (y^2 + z^2) + J_xx.
// Linear parameters zeta_l = [m, J_xx, d]; nonlinear zeta_n = [y, z]; phi and g are constants.
#include <array>
#include <cmath>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

namespace pgnn {

template <class Scalar_>
struct RollAxisModel {
  using Scalar = Scalar_;
  static constexpr int kLinear = 3;
  static constexpr int kNonlinear = 2;
  static constexpr const char* kKind = "roll_axis";
  using LinearRow = Eigen::Matrix<Scalar, 1, kLinear>;
  using NonlinearVec = Eigen::Matrix<Scalar, kNonlinear, 1>;
  using RowJacobian = Eigen::Matrix<Scalar, kLinear, kNonlinear>;  // d(row)/d(zeta_n)

  // Known constants: phi, the tilt of the roll axis [rad], and gravity [m/s^2]. Set through the
  // setters so the product g cos(phi), used on every sample, is computed once.
  Scalar phi() const noexcept { return phi_; }
  Scalar gravity() const noexcept { return gravity_; }
  void set_phi(Scalar v) noexcept {
    phi_ = v;
    gc_ = gravity_ * std::cos(phi_);
  }
  void set_gravity(Scalar v) noexcept {
    gravity_ = v;
    gc_ = gravity_ * std::cos(phi_);
  }

  static const char* parameter_name(int i) noexcept {
    static constexpr std::array<const char*, 5> names{"m", "J_xx", "d", "y", "z"};
    return names[static_cast<std::size_t>(i)];
  }
  // m, J_xx and d are physically non-negative; y and z are positions.
  static bool nonnegative(int i) noexcept { return i < kLinear; }

  // The structural free direction: f depends on [m, J_xx, y, z] only through M, m y, m z.
  static constexpr int kStructuralNullity = 1;

  // The default start [m, J_xx, d, y, z] of a fit (the one place it is written). m only sets the
  // scale along the structurally free direction; fit/starting_fit.hpp replaces J_xx, d, y, z by the
  // solution of the problem linear in (M, d, m y, m z).
  static Eigen::Matrix<Scalar, 5, 1> initial_guess() {
    Eigen::Matrix<Scalar, 5, 1> z;
    z << Scalar(10), Scalar(1), Scalar(1), Scalar(0.05), Scalar(0.05);
    return z;
  }

  LinearRow row(Scalar q, Scalar qd, Scalar qdd, const NonlinearVec& zn) const noexcept {
    const Scalar y = zn(0), z = zn(1);
    LinearRow r;
    r << (y * y + z * z) * qdd + gc_ * (y * std::cos(q) - z * std::sin(q)), qdd, qd;
    return r;
  }

  RowJacobian row_jacobian(Scalar q, Scalar /*qd*/, Scalar qdd, const NonlinearVec& zn) const noexcept {
    RowJacobian J = RowJacobian::Zero();
    J(0, 0) = Scalar(2) * zn(0) * qdd + gc_ * std::cos(q);
    J(0, 1) = Scalar(2) * zn(1) * qdd - gc_ * std::sin(q);
    return J;
  }

  std::vector<std::pair<std::string, double>> constants() const {
    return {{"phi", static_cast<double>(phi_)}, {"gravity", static_cast<double>(gravity_)}};
  }
  void set_constant(const std::string& name, double v) {
    if (name == "phi") set_phi(static_cast<Scalar>(v));
    else if (name == "gravity") set_gravity(static_cast<Scalar>(v));
  }
  static std::vector<std::string> constant_names() { return {"phi", "gravity"}; }

  // The identifiable combinations M, d, m y, m z of zeta = [m, J_xx, d, y, z].
  static std::vector<std::pair<std::string, double>> combinations(
      const Eigen::Ref<const Eigen::Matrix<Scalar, Eigen::Dynamic, 1>>& zeta) {
    const double m = static_cast<double>(zeta(0)), J = static_cast<double>(zeta(1));
    const double d = static_cast<double>(zeta(2)), y = static_cast<double>(zeta(3)), z = static_cast<double>(zeta(4));
    return {{"M", m * (y * y + z * z) + J}, {"d", d}, {"m*y", m * y}, {"m*z", m * z}};
  }

private:
  Scalar phi_ = Scalar(0);
  Scalar gravity_ = Scalar(9.81);
  Scalar gc_ = Scalar(9.81);  // gravity_ * cos(phi_)
};

using RollAxisModeld = RollAxisModel<double>;
using RollAxisModelf = RollAxisModel<float>;

}  // namespace pgnn
