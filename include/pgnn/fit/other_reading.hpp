#pragma once
// The physical fit on another reading of the same log (the input negated, the angle read as
// degrees), against the fit as logged: the residual energy it leaves, relative to the fit's. The
// checks of the log's conventions (input_sign.hpp, position_unit.hpp) are this comparison with a
// reading and a rule each.
#include <limits>

#include "../error.hpp"
#include "starting_fit.hpp"

namespace pgnn::detail {

template <class S>
struct ReadingFit {
  S rss = S(0), rss_other = S(0);  // training rows: the fit as logged, and on the other reading
  double energy_ratio = 1;         // rss_other / rss
};

// fit: the fit as logged (starting_fit with opt). The other reading's fit starts from zeta0 too; one
// that does not identify the model (pgnn::Error) leaves infinite energy: nothing to suggest.
template <class Base>
ReadingFit<typename Base::Scalar> fit_other_reading(const AugmentedModel<Base>& model, const Motion<typename Base::Scalar>& m,
                                                    const VectorX<typename Base::Scalar>& u,
                                                    const PhysicalFit<typename Base::Scalar>& fit,
                                                    const VectorX<typename Base::Scalar>& zeta0,
                                                    const PhysicalFitOptions<typename Base::Scalar>& opt) {
  using S = typename Base::Scalar;
  ReadingFit<S> r;
  r.rss = fit.rss;
  try {
    r.rss_other = starting_fit(model, m, u, zeta0, opt).rss;
  } catch (const Error&) {
    r.rss_other = std::numeric_limits<S>::infinity();
  }
  r.energy_ratio = r.rss > S(0) ? double(r.rss_other / r.rss) : 1.0;
  return r;
}

}  // namespace pgnn::detail
