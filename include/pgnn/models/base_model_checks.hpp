#pragma once
// Compile-time checks of the base-model interface AugmentedModel<Base> needs, with messages that
// say what to declare. A base model is a struct like LinearAxisModel (linear_axis_model.hpp):
//
//   using Scalar = float or double;
//   static constexpr int kLinear (>= 1), kNonlinear (>= 0), kStructuralNullity (>= 0);
//   static constexpr const char* kKind;                       // the name in model files
//   using LinearRow = Eigen::Matrix<Scalar, 1, kLinear>;
//   using NonlinearVec = Eigen::Matrix<Scalar, kNonlinear, 1>;
//   using RowJacobian = Eigen::Matrix<Scalar, kLinear, kNonlinear>;
//   LinearRow row(Scalar q, Scalar qd, Scalar qdd, const NonlinearVec& zn) const noexcept;
//   RowJacobian row_jacobian(Scalar q, Scalar qd, Scalar qdd, const NonlinearVec& zn) const noexcept;
//   static const char* parameter_name(int i);                 // i < kLinear + kNonlinear
//   static bool nonnegative(int i);
//   std::vector<std::pair<std::string, double>> constants() const;
//   void set_constant(const std::string& name, double v);
//   static std::vector<std::string> constant_names();
//   static std::vector<std::pair<std::string, double>> combinations(const Eigen::Ref<const VectorX<Scalar>>& zeta);
//
// The model is f = row(q, qd, qdd, zn) * zeta_l with zeta = [zeta_l (kLinear) | zn (kNonlinear)].
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include <Eigen/Core>

namespace pgnn {
namespace detail {

template <class...>
using void_t = void;

#define PGNN_DETECT(trait, expr)     \
  template <class B, class = void>   \
  struct trait : std::false_type {}; \
  template <class B>                 \
  struct trait<B, void_t<decltype(expr)>> : std::true_type {};

PGNN_DETECT(has_scalar, std::declval<typename B::Scalar>())
PGNN_DETECT(has_counts, (B::kLinear + B::kNonlinear + B::kStructuralNullity))
PGNN_DETECT(has_kind, static_cast<const char*>(B::kKind))
PGNN_DETECT(has_row_types, (std::declval<typename B::LinearRow>(), std::declval<typename B::NonlinearVec>(),
                            std::declval<typename B::RowJacobian>()))
PGNN_DETECT(has_parameter_name, std::string(B::parameter_name(0)))
PGNN_DETECT(has_nonnegative, static_cast<bool>(B::nonnegative(0)))
PGNN_DETECT(has_set_constant, std::declval<B&>().set_constant(std::string(), 0.0))
#undef PGNN_DETECT

template <class B, class = void>
struct has_row : std::false_type {};
template <class B>
struct has_row<B, void_t<decltype(std::declval<const B&>().row(typename B::Scalar(), typename B::Scalar(), typename B::Scalar(),
                                                               std::declval<const typename B::NonlinearVec&>()))>>
    : std::bool_constant<std::is_same_v<
          std::decay_t<decltype(std::declval<const B&>().row(typename B::Scalar(), typename B::Scalar(), typename B::Scalar(),
                                                             std::declval<const typename B::NonlinearVec&>()))>,
          typename B::LinearRow>&& noexcept(std::declval<const B&>().row(typename B::Scalar(), typename B::Scalar(),
                                                                         typename B::Scalar(),
                                                                         std::declval<const typename B::NonlinearVec&>()))> {};

template <class B, class = void>
struct has_row_jacobian : std::false_type {};
template <class B>
struct has_row_jacobian<
    B, void_t<decltype(std::declval<const B&>().row_jacobian(typename B::Scalar(), typename B::Scalar(), typename B::Scalar(),
                                                             std::declval<const typename B::NonlinearVec&>()))>>
    : std::bool_constant<std::is_same_v<
          std::decay_t<decltype(std::declval<const B&>().row_jacobian(typename B::Scalar(), typename B::Scalar(),
                                                                      typename B::Scalar(),
                                                                      std::declval<const typename B::NonlinearVec&>()))>,
          typename B::RowJacobian>&& noexcept(std::declval<const B&>()
                                                  .row_jacobian(typename B::Scalar(), typename B::Scalar(), typename B::Scalar(),
                                                                std::declval<const typename B::NonlinearVec&>()))> {};

using NamedValues = std::vector<std::pair<std::string, double>>;

template <class B, class = void>
struct has_constants : std::false_type {};
template <class B>
struct has_constants<B, void_t<decltype(std::declval<const B&>().constants()), decltype(B::constant_names())>>
    : std::bool_constant<std::is_convertible_v<decltype(std::declval<const B&>().constants()), NamedValues> &&
                         std::is_convertible_v<decltype(B::constant_names()), std::vector<std::string>>> {};

template <class B, class = void>
struct has_combinations : std::false_type {};
template <class B>
struct has_combinations<B, void_t<decltype(B::combinations(
                               std::declval<const Eigen::Ref<const Eigen::Matrix<typename B::Scalar, Eigen::Dynamic, 1>>&>()))>>
    : std::bool_constant<std::is_convertible_v<
          decltype(B::combinations(
              std::declval<const Eigen::Ref<const Eigen::Matrix<typename B::Scalar, Eigen::Dynamic, 1>>&>())),
          NamedValues>> {};

template <class B, bool = has_scalar<B>::value&& has_counts<B>::value&& has_row_types<B>::value>
struct row_types_sized : std::false_type {};
template <class B>
struct row_types_sized<B, true>
    : std::bool_constant<std::is_same_v<typename B::LinearRow, Eigen::Matrix<typename B::Scalar, 1, B::kLinear>> &&
                         std::is_same_v<typename B::NonlinearVec, Eigen::Matrix<typename B::Scalar, B::kNonlinear, 1>> &&
                         std::is_same_v<typename B::RowJacobian, Eigen::Matrix<typename B::Scalar, B::kLinear, B::kNonlinear>>> {
};

template <class B, bool = has_counts<B>::value>
struct counts_valid : std::false_type {};
template <class B>
struct counts_valid<B, true> : std::bool_constant<(B::kLinear >= 1 && B::kNonlinear >= 0 && B::kStructuralNullity >= 0)> {};

template <class B, bool = has_scalar<B>::value>
struct scalar_floating : std::false_type {};
template <class B>
struct scalar_floating<B, true> : std::is_floating_point<typename B::Scalar> {};

}  // namespace detail

// Instantiated by AugmentedModel<Base>: each failed check says what Base must declare.
template <class Base>
struct BaseModelChecks {
  static_assert(detail::has_scalar<Base>::value,
                "The base model does not declare its scalar type: add `using Scalar = double;` (or float).");
  static_assert(detail::scalar_floating<Base>::value, "The base model's Scalar must be a floating-point type (float or double).");
  static_assert(detail::has_counts<Base>::value,
                "The base model does not declare its parameter counts: add `static constexpr int kLinear = ...; static constexpr "
                "int kNonlinear = ...; static constexpr int kStructuralNullity = ...;`.");
  static_assert(detail::counts_valid<Base>::value,
                "The base model's counts are out of range: kLinear must be >= 1, kNonlinear and kStructuralNullity >= 0.");
  static_assert(detail::has_kind<Base>::value,
                "The base model does not declare its name in model files: add `static constexpr const char* kKind = \"...\";`.");
  static_assert(detail::has_row_types<Base>::value,
                "The base model does not declare its row types: add `using LinearRow = Eigen::Matrix<Scalar, 1, kLinear>; using "
                "NonlinearVec = Eigen::Matrix<Scalar, kNonlinear, 1>; using RowJacobian = Eigen::Matrix<Scalar, kLinear, "
                "kNonlinear>;`.");
  static_assert(
      detail::row_types_sized<Base>::value,
      "The base model's LinearRow, NonlinearVec or RowJacobian has the wrong shape: they must be Eigen::Matrix<Scalar, 1, "
      "kLinear>, Eigen::Matrix<Scalar, kNonlinear, 1> and Eigen::Matrix<Scalar, kLinear, kNonlinear>.");
  static_assert(detail::has_row<Base>::value,
                "The base model does not have a correct row(): declare `LinearRow row(Scalar q, Scalar qd, Scalar qdd, const "
                "NonlinearVec& zn) const noexcept;` (it runs on the real-time path, so noexcept).");
  static_assert(
      detail::has_row_jacobian<Base>::value,
      "The base model does not have a correct row_jacobian(): declare `RowJacobian row_jacobian(Scalar q, Scalar qd, Scalar "
      "qdd, const NonlinearVec& zn) const noexcept;` (d row / d zn; an empty matrix when kNonlinear == 0).");
  static_assert(
      detail::has_parameter_name<Base>::value,
      "The base model does not have a correct parameter_name(): declare `static const char* parameter_name(int i);` for "
      "i < kLinear + kNonlinear.");
  static_assert(detail::has_nonnegative<Base>::value,
                "The base model does not have a correct nonnegative(): declare `static bool nonnegative(int i);` (true where the "
                "parameter is physically >= 0).");
  static_assert(
      detail::has_constants<Base>::value,
      "The base model does not have correct constants: declare `std::vector<std::pair<std::string, double>> constants() "
      "const;` and `static std::vector<std::string> constant_names();` (empty if it has none).");
  static_assert(
      detail::has_set_constant<Base>::value,
      "The base model does not have a correct set_constant(): declare `void set_constant(const std::string& name, double "
      "v);`.");
  static_assert(
      detail::has_combinations<Base>::value,
      "The base model does not have a correct combinations(): declare `static std::vector<std::pair<std::string, double>> "
      "combinations(const Eigen::Ref<const Eigen::Matrix<Scalar, Eigen::Dynamic, 1>>& zeta);` (the identifiable "
      "combinations of [zeta_l | zn]).");
  static_assert(std::is_default_constructible_v<Base> && std::is_copy_constructible_v<Base>,
                "The base model must be default-constructible and copyable (model files construct it, then set its constants).");
  static constexpr bool value = true;
};

}  // namespace pgnn
