#pragma once
// Physical model of a linear drive (e.g. a ball-screw stage):
//   u = M qdd + Fv qd + Fc sgn_eps(qd) + offset,   sgn_eps(v) = tanh(v / v_eps)  (sign(v) if v_eps = 0).
// All four parameters are linear; there are no nonlinear parameters.
#include <array>
#include <cmath>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

namespace pgnn {

template <class S>
inline S smooth_sign(S v, S v_eps) noexcept {
  if (v_eps > S(0)) return std::tanh(v / v_eps);
  return v > S(0) ? S(1) : (v < S(0) ? S(-1) : S(0));
}

template <class Scalar_>
struct LinearAxisModel {
  using Scalar = Scalar_;
  static constexpr int kLinear = 4;
  static constexpr int kNonlinear = 0;
  static constexpr const char* kKind = "linear_axis";
  using LinearRow = Eigen::Matrix<Scalar, 1, kLinear>;
  using NonlinearVec = Eigen::Matrix<Scalar, kNonlinear, 1>;
  using RowJacobian = Eigen::Matrix<Scalar, kLinear, kNonlinear>;

  // Velocity scale of the smoothed Coulomb sign, in position units per second.
  Scalar v_eps = Scalar(0);

  static const char* parameter_name(int i) noexcept {
    static constexpr std::array<const char*, 4> names{"M", "Fv", "Fc", "offset"};
    return names[static_cast<std::size_t>(i)];
  }
  static bool nonnegative(int i) noexcept { return i < 3; }
  static constexpr int kStructuralNullity = 0;

  LinearRow row(Scalar /*q*/, Scalar qd, Scalar qdd, const NonlinearVec& /*zn*/) const noexcept {
    LinearRow r;
    r << qdd, qd, smooth_sign(qd, v_eps), Scalar(1);
    return r;
  }
  RowJacobian row_jacobian(Scalar, Scalar, Scalar, const NonlinearVec&) const noexcept { return RowJacobian(); }

  std::vector<std::pair<std::string, double>> constants() const { return {{"v_eps", static_cast<double>(v_eps)}}; }
  void set_constant(const std::string& name, double v) {
    if (name == "v_eps") v_eps = static_cast<Scalar>(v);
  }
  static std::vector<std::string> constant_names() { return {"v_eps"}; }
  static std::vector<std::pair<std::string, double>> combinations(
      const Eigen::Ref<const Eigen::Matrix<Scalar, Eigen::Dynamic, 1>>& zeta) {
    std::vector<std::pair<std::string, double>> out;
    for (int i = 0; i < kLinear; ++i) out.emplace_back(parameter_name(i), static_cast<double>(zeta(i)));
    return out;
  }
};

using LinearAxisModeld = LinearAxisModel<double>;
using LinearAxisModelf = LinearAxisModel<float>;

}  // namespace pgnn
