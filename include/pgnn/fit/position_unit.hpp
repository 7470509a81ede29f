#pragma once
// Is the logged angle in degrees? A model whose forces depend on the angle itself (gravity through
// sin and cos of it) fitted to an angle in degrees read as radians explains little of the input,
// with no error: the gravity term turns 57 times too fast, and the inertia and friction parameters
// take what they can. The same fit on the motion read as degrees (q, q̇ and q̈ times π/180; the
// derivative filter is linear) tells the two apart: it leaves a small part of the residual energy
// when the log is in degrees, and about as much or more when it is not. Where gravity is a small part
// of the input, the fit in degrees gains less (the inertia and friction do not depend on the
// scale), so a smaller gain counts too when the logged angle spans more than two turns, which an axis
// under gravity rarely does and almost any motion logged in degrees does (12.6 degrees). A model that
// does not depend on the position's scale (the linear axis) gives a ratio of 1 and is never flagged.
//
//   const PhysicalFit<double> fit = starting_fit(model, m, u, z0, opt);
//   const PositionUnitCheck<double> c = check_position_unit(model, m, u, fit, z0, opt);
//   if (c.degrees) ...  // c.energy_ratio = rss(m * pi / 180) / rss(m)
#include <cmath>

#include "other_reading.hpp"

namespace pgnn {

template <class S>
struct PositionUnitCheck {
  static constexpr double kDegreesRatio = 0.25;  // the fit in degrees leaves at most this share: degrees
  static constexpr double kTurnsRatio = 0.95;    // ... or this share, where the angle spans more than two turns
  static constexpr double kTurns = 2;
  bool degrees = false;
  S rss = S(0), rss_degrees = S(0);  // training rows, fits to the motion as logged and read as degrees
  double energy_ratio = 1;           // rss_degrees / rss
  double range = 0;                  // max q - min q as logged, on the rows checked
};

// fit: the fit on m (starting_fit with the same options); the fit on the scaled motion starts from
// zeta0 too.
template <class Base>
PositionUnitCheck<typename Base::Scalar> check_position_unit(const AugmentedModel<Base>& model,
                                                             const Motion<typename Base::Scalar>& m,
                                                             const VectorX<typename Base::Scalar>& u,
                                                             const PhysicalFit<typename Base::Scalar>& fit,
                                                             const VectorX<typename Base::Scalar>& zeta0,
                                                             const PhysicalFitOptions<typename Base::Scalar>& opt = {}) {
  using S = typename Base::Scalar;
  const S k = S(M_PI / 180.0);
  auto scaled = [k](Motion<S> x) {
    x.q *= k, x.qd *= k, x.qdd *= k;
    return x;
  };
  PhysicalFitOptions<S> od = opt;
  if (od.observation) od.observation.full = scaled(od.observation.full);  // parallel decimation: its full-rate motion too
  const auto r = detail::fit_other_reading(model, scaled(m), u, fit, zeta0, od);
  PositionUnitCheck<S> c;
  c.rss = r.rss, c.rss_degrees = r.rss_other, c.energy_ratio = r.energy_ratio;
  using C = PositionUnitCheck<S>;
  c.range = m.size() > 0 ? double(m.q.maxCoeff() - m.q.minCoeff()) : 0.0;
  c.degrees = c.energy_ratio <= C::kDegreesRatio || (c.range > C::kTurns * 2 * M_PI && c.energy_ratio <= C::kTurnsRatio);
  return c;
}

}  // namespace pgnn
