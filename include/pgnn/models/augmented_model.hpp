#pragma once
// A base physical model plus named effect terms. This is the model type the rest of pgnn uses.
//
// Parameter vector zeta = [base linear (Base::kLinear) | effect amplitudes | base nonlinear].
// f_M is linear in the first two blocks given the last one.
//
// The interface a base model must offer is checked at compile time, with plain messages, by
// base_model_checks.hpp (which lists it); docs/extending.md walks through writing one.
#include <cmath>
#include <string>
#include <vector>

#include "../error.hpp"
#include "../types.hpp"
#include "base_model_checks.hpp"
#include "effects.hpp"

namespace pgnn {

template <class Base>
class AugmentedModel {
  static_assert(BaseModelChecks<Base>::value, "see the messages above");

public:
  using Scalar = typename Base::Scalar;
  using S = Scalar;
  using BaseModel = Base;
  static constexpr int kBaseLinear = Base::kLinear;
  static constexpr int kNonlinear = Base::kNonlinear;

  struct State {
    std::vector<EffectState<S>> effects;
  };

  Base base{};
  std::vector<Effect<S>> effects;

  AugmentedModel() = default;
  explicit AugmentedModel(const Base& b, std::vector<Effect<S>> e = {}) : base(b), effects(std::move(e)) {}

  int num_effect_columns() const noexcept {
    int n = 0;
    for (const auto& e : effects) n += e.columns();
    return n;
  }
  int num_linear() const noexcept { return kBaseLinear + num_effect_columns(); }
  int num_nonlinear() const noexcept { return kNonlinear; }
  int num_params() const noexcept { return num_linear() + kNonlinear; }
  const char* kind() const noexcept { return Base::kKind; }

  std::string parameter_name(int i) const {
    if (i < kBaseLinear) return Base::parameter_name(i);
    if constexpr (kNonlinear > 0) {
      if (i >= num_linear()) return Base::parameter_name(kBaseLinear + (i - num_linear()));
    }
    int c = kBaseLinear;
    for (const auto& e : effects) {
      const auto amp = e.amplitude_names();
      for (int j = 0; j < e.columns(); ++j, ++c)
        if (c == i) return e.name() + "." + amp[static_cast<std::size_t>(j)];
    }
    return "?";
  }
  std::vector<std::string> parameter_names() const {
    std::vector<std::string> n;
    for (int i = 0; i < num_params(); ++i) n.push_back(parameter_name(i));
    return n;
  }
  // Only the base model's physical parameters are sign-constrained; effect amplitudes are free.
  bool nonnegative(int i) const noexcept {
    if (i < kBaseLinear) return Base::nonnegative(i);
    if constexpr (kNonlinear > 0) {
      if (i >= num_linear()) return Base::nonnegative(kBaseLinear + (i - num_linear()));
    }
    return false;
  }

  void add_effect(const Effect<S>& e) {
    e.validate("add_effect");
    effects.push_back(e);
  }

  State make_state() const { return State{std::vector<EffectState<S>>(effects.size())}; }
  void reset(State& st) const noexcept {
    for (auto& e : st.effects) e = EffectState<S>{};
  }

  // Effect columns of a whole time-ordered record: N x num_effect_columns. Effect states restart
  // at every record seam (m.starts).
  MatrixX<S> effect_columns(const Motion<S>& m) const {
    MatrixX<S> E(m.size(), num_effect_columns());
    State st = make_state();
    S buf[kMaxEffectColumns];
    for (Index k = 0; k < m.size(); ++k) {
      if (k > 0 && m.starts_record(k)) reset(st);
      int c = 0;
      for (std::size_t j = 0; j < effects.size(); ++j) {
        effects[j].eval(m.q(k), m.qd(k), m.qdd(k), st.effects[j], buf);
        for (int i = 0; i < effects[j].columns(); ++i) E(k, c++) = buf[i];
      }
    }
    return E;
  }

  // Linear regressor X(zn): N x num_linear, so that f_M = X zeta_l.
  MatrixX<S> regressor(const Motion<S>& m, const Eigen::Ref<const VectorX<S>>& zn) const {
    check_zn(zn);
    MatrixX<S> X(m.size(), num_linear());
    const typename Base::NonlinearVec znf = zn;
    for (Index k = 0; k < m.size(); ++k) X.row(k).template head<kBaseLinear>() = base.row(m.q(k), m.qd(k), m.qdd(k), znf);
    if (num_effect_columns() > 0) X.rightCols(num_effect_columns()) = effect_columns(m);
    return X;
  }

  // d f_M / d zeta over the record: N x num_params.
  MatrixX<S> jacobian(const Motion<S>& m, const Eigen::Ref<const VectorX<S>>& zeta) const {
    check_zeta(zeta);
    const int nl = num_linear();
    MatrixX<S> J(m.size(), num_params());
    J.leftCols(nl) = regressor(m, zeta.tail(kNonlinear));
    if (kNonlinear > 0) {
      const typename Base::NonlinearVec znf = zeta.tail(kNonlinear);
      const Eigen::Matrix<S, kBaseLinear, 1> zl = zeta.template head<kBaseLinear>();
      for (Index k = 0; k < m.size(); ++k)
        J.row(k).tail(kNonlinear) = (zl.transpose() * base.row_jacobian(m.q(k), m.qd(k), m.qdd(k), znf)).eval();
    }
    return J;
  }

  VectorX<S> evaluate(const Motion<S>& m, const Eigen::Ref<const VectorX<S>>& zeta) const {
    check_zeta(zeta);
    return regressor(m, zeta.tail(kNonlinear)) * zeta.head(num_linear());
  }

  // One sample in time order; the real-time path. No allocation, no throw.
  S eval(S q, S qd, S qdd, const S* zeta, State& st) const noexcept {
    const int nl = num_linear();
    typename Base::NonlinearVec zn;
    for (int i = 0; i < kNonlinear; ++i) zn(i) = zeta[nl + i];
    const auto r = base.row(q, qd, qdd, zn);
    S f = S(0);
    for (int i = 0; i < kBaseLinear; ++i) f += r(i) * zeta[i];
    int c = kBaseLinear;
    S buf[kMaxEffectColumns];
    for (std::size_t j = 0; j < effects.size(); ++j) {
      effects[j].eval(q, qd, qdd, st.effects[j], buf);
      for (int i = 0; i < effects[j].columns(); ++i) f += buf[i] * zeta[c++];
    }
    return f;
  }

  // The rest of the model as the plausibility rules of effect `except` see it (-1: the whole
  // model): the base model's M, Fc and Fv (or d) from Base::combinations, plus the amplitudes of
  // the coulomb_friction terms in the Coulomb level; q_lo and q_hi as given (NaN: unknown).
  PhysicalContext context(const Eigen::Ref<const VectorX<S>>& zeta, int except = -1, double q_lo = PhysicalContext::kUnknown,
                          double q_hi = PhysicalContext::kUnknown) const {
    check_zeta(zeta);
    VectorX<S> zb(kBaseLinear + kNonlinear);
    zb.head(kBaseLinear) = zeta.head(kBaseLinear);
    if (kNonlinear > 0) zb.tail(kNonlinear) = zeta.tail(kNonlinear);
    PhysicalContext c;
    c.coulomb = 0;
    c.viscous = 0;
    for (const auto& kv : Base::combinations(zb)) {
      if (kv.first == "M") c.inertia = kv.second;
      else if (kv.first == "Fc") c.coulomb = kv.second;
      else if (kv.first == "Fv" || kv.first == "d") c.viscous = kv.second;
    }
    int col = kBaseLinear;
    for (std::size_t j = 0; j < effects.size(); ++j) {
      if (int(j) != except && effects[j].kind == EffectKind::coulomb_friction) c.coulomb += double(zeta(col));
      col += effects[j].columns();
    }
    c.q_lo = q_lo;
    c.q_hi = q_hi;
    return c;
  }

  // "effect name: reason" for every effect whose fitted amplitudes are not its named physics
  // (Effect::plausible against the rest of the model); empty: all plausible.
  std::vector<std::string> implausible_effects(const Eigen::Ref<const VectorX<S>>& zeta, double q_lo = PhysicalContext::kUnknown,
                                               double q_hi = PhysicalContext::kUnknown) const {
    check_zeta(zeta);
    std::vector<std::string> out;
    int col = kBaseLinear;
    for (std::size_t j = 0; j < effects.size(); ++j) {
      S a[kMaxEffectColumns] = {};
      for (int i = 0; i < effects[j].columns(); ++i) a[i] = zeta(col + i);
      const std::string why = effects[j].plausible(a, context(zeta, int(j), q_lo, q_hi));
      if (!why.empty()) out.push_back(effects[j].name() + ": " + why);
      col += effects[j].columns();
    }
    return out;
  }

private:
  void check_zn(const Eigen::Ref<const VectorX<S>>& zn) const {
    if (zn.size() != kNonlinear)
      PGNN_THROW("physical model '" + std::string(Base::kKind) + "': expected " + std::to_string(kNonlinear) +
                 " nonlinear parameters, got " + std::to_string(zn.size()));
  }
  void check_zeta(const Eigen::Ref<const VectorX<S>>& zeta) const {
    if (zeta.size() != num_params())
      PGNN_THROW("physical model '" + std::string(Base::kKind) + "': expected " + std::to_string(num_params()) +
                 " parameters, got " + std::to_string(zeta.size()));
  }
};

}  // namespace pgnn
