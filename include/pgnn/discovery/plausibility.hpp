#pragma once
// Physical plausibility of a named effect: a pick whose fitted amplitudes violate the physics its
// name stands for is not named. The rules are the effect kinds' own (models/effects.hpp, one per
// descriptor); here they are applied with the estimate's uncertainty: a violation counts only when
// every point of the box amplitude +- tolerance_se standard errors violates it (its corners, and the
// amplitudes moved towards zero), so an effect estimated near a bound is not rejected by noise.
#include <algorithm>
#include <array>
#include <cmath>
#include <optional>
#include <string>
#include <vector>

#include "../models/effects.hpp"

namespace pgnn::discovery {

struct NamedValue {
  std::string name;
  double value = 0, std_error = 0;
};

struct PlausibilityInput {
  std::optional<EffectKind> kind;      // empty: a report-only candidate (always plausible)
  std::array<double, 3> p{};           // the effect's nonlinear parameters
  std::vector<NamedValue> amplitudes;  // fitted amplitudes with standard errors
  std::vector<NamedValue> model;       // every other parameter of the fitted model, by name
  double q_lo = 0, q_hi = 0;           // position range of the record
  double tolerance_se = 3;             // a bound counts as violated beyond this many standard errors
};

namespace detail {

inline bool has(const std::vector<NamedValue>& v, const std::string& name) {
  for (const auto& x : v)
    if (x.name == name) return true;
  return false;
}

inline double level(const std::vector<NamedValue>& v, const std::string& name) {
  double s = 0;
  for (const auto& x : v)
    if (x.name == name) s += x.value;
  return s;
}

// The rest of the fitted model as the kinds' rules see it.
inline PhysicalContext context_of(const PlausibilityInput& in) {
  PhysicalContext c;
  if (has(in.model, "M")) c.inertia = level(in.model, "M");
  c.coulomb = level(in.model, "Fc") + level(in.model, "coulomb_friction.a");
  c.viscous = level(in.model, "Fv") + level(in.model, "d");
  c.q_lo = in.q_lo;
  c.q_hi = in.q_hi;
  return c;
}

}  // namespace detail

// Why the effect is physically implausible, or "" when it is plausible.
inline std::string implausible(const PlausibilityInput& in) {
  if (!in.kind || *in.kind == EffectKind::user || in.amplitudes.empty()) return "";
  Effect<double> e;
  e.kind = *in.kind;
  e.p = in.p;
  const PhysicalContext ctx = detail::context_of(in);
  const std::size_t n = std::min<std::size_t>(in.amplitudes.size(), std::size_t(kMaxEffectColumns));
  std::array<double, kMaxEffectColumns> a{};
  for (std::size_t j = 0; j < n; ++j) a[j] = in.amplitudes[j].value;
  const std::string why = e.plausible(a.data(), ctx);
  if (why.empty()) return "";
  auto dev = [&](std::size_t j) { return in.tolerance_se * std::abs(in.amplitudes[j].std_error); };
  // Towards zero (smaller effects are the plausible direction of most rules) ...
  std::array<double, kMaxEffectColumns> b{};
  for (std::size_t j = 0; j < n; ++j) b[j] = a[j] > 0 ? std::max(0.0, a[j] - dev(j)) : std::min(0.0, a[j] + dev(j));
  if (e.plausible(b.data(), ctx).empty()) return "";
  // ... and the corners of the box.
  for (unsigned mask = 0; mask < (1u << n); ++mask) {
    for (std::size_t j = 0; j < n; ++j) b[j] = a[j] + ((mask >> j) & 1u ? dev(j) : -dev(j));
    if (e.plausible(b.data(), ctx).empty()) return "";
  }
  return why;
}

}  // namespace pgnn::discovery
