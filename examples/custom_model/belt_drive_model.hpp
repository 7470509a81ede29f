#pragma once
// A custom base model, written against the interface checked by pgnn/models/base_model_checks.hpp:
// a belt drive whose reflected inertia depends on the carriage position (a load on a lever, or a
// belt whose free length changes), growing quadratically away from the position c of least inertia:
//   u = (M0 + Mq (q - c)^2) qdd + Fv qd + Fc sgn_eps(qd).
// Linear parameters zeta_l = [M0, Mq, Fv, Fc]; nonlinear zeta_n = [c]; v_eps is a constant.
#include <array>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include <pgnn/models/linear_axis_model.hpp>  // smooth_sign

namespace belt {

template <class Scalar_>
struct BeltDriveModel {
  using Scalar = Scalar_;
  static constexpr int kLinear = 4;
  static constexpr int kNonlinear = 1;
  static constexpr int kStructuralNullity = 0;  // every parameter is identifiable when the axis moves
  static constexpr const char* kKind = "belt_drive";
  using LinearRow = Eigen::Matrix<Scalar, 1, kLinear>;
  using NonlinearVec = Eigen::Matrix<Scalar, kNonlinear, 1>;
  using RowJacobian = Eigen::Matrix<Scalar, kLinear, kNonlinear>;

  Scalar v_eps = Scalar(0);  // smoothing velocity of the Coulomb sign (0: exact sign)

  static const char* parameter_name(int i) noexcept {
    static constexpr std::array<const char*, 5> names{"M0", "Mq", "Fv", "Fc", "c"};
    return names[static_cast<std::size_t>(i)];
  }
  // Inertias and friction levels are >= 0; c is a position.
  static bool nonnegative(int i) noexcept { return i < kLinear; }

  LinearRow row(Scalar q, Scalar qd, Scalar qdd, const NonlinearVec& zn) const noexcept {
    const Scalar e = q - zn(0);
    LinearRow r;
    r << qdd, e * e * qdd, qd, pgnn::smooth_sign(qd, v_eps);
    return r;
  }
  // d row / d c: only the position-dependent inertia column depends on c.
  RowJacobian row_jacobian(Scalar q, Scalar /*qd*/, Scalar qdd, const NonlinearVec& zn) const noexcept {
    RowJacobian J = RowJacobian::Zero();
    J(1, 0) = Scalar(-2) * (q - zn(0)) * qdd;
    return J;
  }

  std::vector<std::pair<std::string, double>> constants() const { return {{"v_eps", static_cast<double>(v_eps)}}; }
  void set_constant(const std::string& name, double v) {
    if (name == "v_eps") v_eps = static_cast<Scalar>(v);
  }
  static std::vector<std::string> constant_names() { return {"v_eps"}; }
  // "M" (the least inertia) is what the effects' plausibility rules compare against.
  static std::vector<std::pair<std::string, double>> combinations(
      const Eigen::Ref<const Eigen::Matrix<Scalar, Eigen::Dynamic, 1>>& zeta) {
    return {{"M", static_cast<double>(zeta(0))},
            {"Mq", static_cast<double>(zeta(1))},
            {"Fv", static_cast<double>(zeta(2))},
            {"Fc", static_cast<double>(zeta(3))},
            {"c", static_cast<double>(zeta(4))}};
  }
};

}  // namespace belt
