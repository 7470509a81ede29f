#pragma once
// Is the logged input's sign reversed? A physical model's inertia is positive and its friction
// opposes motion (parameters held non-negative): fitted to an input of the opposite sign, they go to
// their bound 0 and the model explains almost nothing, with no error. The same fit on -u tells the
// two apart: it leaves a small part of the residual energy when the sign is reversed, and more than
// the fit on u when it is not. A fit on -u that fails (rank deficient) counts as not reversed.
//
//   const PhysicalFit<double> fit = starting_fit(model, m, u, z0, opt);
//   const InputSignCheck<double> c = check_input_sign(model, m, u, fit, z0, opt);
//   if (c.reversed) ...  // c.energy_ratio = rss(-u) / rss(u)
#include "other_reading.hpp"

namespace pgnn {

template <class S>
struct InputSignCheck {
  static constexpr double kReversedRatio = 0.25;  // the fit on -u leaves at most this share: reversed
  bool reversed = false;
  S rss = S(0), rss_reversed = S(0);  // training rows, fits to u and to -u
  double energy_ratio = 1;            // rss_reversed / rss
};

// fit: the fit on u (starting_fit with the same options); the fit on -u starts from zeta0 too.
template <class Base>
InputSignCheck<typename Base::Scalar> check_input_sign(const AugmentedModel<Base>& model, const Motion<typename Base::Scalar>& m,
                                                       const VectorX<typename Base::Scalar>& u,
                                                       const PhysicalFit<typename Base::Scalar>& fit,
                                                       const VectorX<typename Base::Scalar>& zeta0,
                                                       const PhysicalFitOptions<typename Base::Scalar>& opt = {}) {
  using S = typename Base::Scalar;
  const auto r = detail::fit_other_reading(model, m, VectorX<S>(-u), fit, zeta0, opt);
  InputSignCheck<S> c;
  c.rss = r.rss, c.rss_reversed = r.rss_other, c.energy_ratio = r.energy_ratio;
  c.reversed = c.energy_ratio <= InputSignCheck<S>::kReversedRatio;
  return c;
}

}  // namespace pgnn
