#pragma once
// Learn, explain, absorb. Under the OP regularizer a trained PGNN's network output f_C holds the
// part of the input the physical model cannot express. explain_network names that part with the
// candidate library (the same projection, search and calibrated test as for the residual, with
// f_C in place of u - f_M); absorb adds the named effects to the physical model, refits it and
// retrains the PGNN, and reports how much RMS(f_C) shrank.
#include <cmath>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "../feedforward/pgnn_feedforward.hpp"
#include "../fit/physical_fit.hpp"
#include "../metrics.hpp"
#include "../train/trainer.hpp"
#include "candidates.hpp"
#include "naming.hpp"

namespace pgnn::discovery {

template <class S>
struct ExplainedEffect {
  std::string name;
  std::optional<EffectKind> kind;
  std::shared_ptr<const UserEffect<S>> user;  // when kind == EffectKind::user
  ParamPoint<S> p{};
  double p_value = 1;
  double fraction = 0;  // share of the (remaining) f_C energy it explains
};

template <class S>
struct Explanation {
  std::vector<ExplainedEffect<S>> effects;
  double fc_rms = 0;           // RMS(f_C) on the training rows
  double unexplained_rms = 0;  // RMS of f_C minus its fit by the named effects
  std::vector<NamingResult<S>> steps;
};

template <class Base>
Explanation<typename Base::Scalar> explain_network(const PgnnFeedforward<Base>& ff, const Motion<typename Base::Scalar>& m,
                                                   const std::vector<Index>& train, const NamingOptions& no = {},
                                                   const CandidateOptions& co = {}, int max_effects = 4,
                                                   const std::vector<Candidate<typename Base::Scalar>>& extra_candidates = {}) {
  using S = typename Base::Scalar;
  Explanation<S> ex;
  const VectorX<S> fc_all = ff.evaluate(m).f_C;
  const VectorX<S> fc = select_rows(fc_all, train);
  ex.fc_rms = rms(fc);
  // Tangent space of the physical model (free directions only matter through their span).
  const MatrixX<S> T = select_rows(ff.model.jacobian(m, ff.zeta), train);
  const auto names = ff.model.parameter_names();
  std::vector<Candidate<S>> cands = default_candidates(m, co);
  for (const auto& c : extra_candidates) cands.push_back(c);
  MatrixX<S> Tcur = T;
  std::vector<std::string> ncur = names;
  VectorX<S> r = fc;
  for (int step = 0; step < max_effects && !cands.empty(); ++step) {
    NamingOptions o = no;
    o.seed = no.seed + std::uint64_t(step) * 104729u;
    const NamingResult<S> nr = name_missing_effect<S>(Tcur, ncur, r, cands, m, train, o);
    ex.steps.push_back(nr);
    if (nr.winner < 0) break;
    const auto& sc = nr.scores[std::size_t(nr.winner)];
    const Candidate<S> c = cands[std::size_t(sc.candidate)];
    ex.effects.push_back({c.name, c.kind, c.user, sc.p, nr.family_p, sc.fraction});
    // Extend the explained span by the candidate's columns and take them out of f_C.
    const MatrixX<S> C = candidate_columns(c, m, train, sc.p);
    MatrixX<S> Tn(Tcur.rows(), Tcur.cols() + C.cols());
    Tn << Tcur, C;
    Tcur = Tn;
    for (int j = 0; j < c.columns; ++j) ncur.push_back(c.name + "." + c.amplitude_names[std::size_t(j)]);
    const MatrixX<S> U = OpBasis<S>::from_columns(Tcur).U1;
    r = fc - U * (U.transpose() * fc);
    cands.erase(cands.begin() + sc.candidate);
  }
  ex.unexplained_rms = rms(r);
  return ex;
}

template <class Base>
struct Absorption {
  using S = typename Base::Scalar;
  PgnnFeedforward<Base> before, after;
  Explanation<S> explanation;
  double fc_rms_before = 0, fc_rms_after = 0;  // RMS(f_C) on the training rows
  double shrink = 0;                           // 1 - after / before
  TrainResult training;
  std::vector<std::string> added;
};

// Adds the effects of an explanation (built-in and user kinds) to ff's physical model, refits it on the training
// rows of split and retrains the PGNN with the same options.
template <class Base>
Absorption<Base> absorb(const PgnnFeedforward<Base>& ff, const Explanation<typename Base::Scalar>& ex,
                        const Motion<typename Base::Scalar>& m, const VectorX<typename Base::Scalar>& u, const Split& split,
                        const TrainOptions<typename Base::Scalar>& topt,
                        const PhysicalFitOptions<typename Base::Scalar>& fopt = {}) {
  using S = typename Base::Scalar;
  Absorption<Base> a;
  a.before = ff;
  a.explanation = ex;
  a.fc_rms_before = rms(select_rows(VectorX<S>(ff.evaluate(m).f_C), split.train));
  PgnnFeedforward<Base> nf = ff;
  VectorX<S> z = ff.zeta;
  std::vector<int> fixed = fopt.fixed;
  for (const auto& e : ex.effects) {
    if (!e.kind) continue;  // a report-only candidate
    Effect<S> eff;
    eff.kind = *e.kind;
    eff.p = e.p;
    eff.user = e.user;
    const int nl = nf.model.num_linear(), cols = eff.columns();
    nf.model.add_effect(eff);
    VectorX<S> z1(nf.model.num_params());
    z1.head(nl) = z.head(nl);
    z1.segment(nl, cols).setZero();
    z1.tail(Base::kNonlinear) = z.tail(Base::kNonlinear);
    for (int& i : fixed)
      if (i >= nl) i += cols;
    z = z1;
    a.added.push_back(e.name);
  }
  const Motion<S> mtr = select_rows(m, split.train);
  PhysicalFitOptions<S> fo = fopt;
  fo.fixed = fixed;
  nf.zeta = fit_physical(nf.model, mtr, select_rows(u, split.train), z, fo).zeta;
  TrainOptions<S> to = topt;
  to.fixed_zeta = fixed;
  a.training = train_pgnn(nf, m, u, split, to);
  a.after = nf;
  a.fc_rms_after = rms(select_rows(VectorX<S>(nf.evaluate(m).f_C), split.train));
  a.shrink = a.fc_rms_before > 0 ? 1 - a.fc_rms_after / a.fc_rms_before : 0;
  return a;
}

}  // namespace pgnn::discovery
