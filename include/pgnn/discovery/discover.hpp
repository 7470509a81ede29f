#pragma once
// The discovery loop: localise the gap, name the missing effect, add it, refit, repeat.
//
//   auto rep = discovery::discover(model, zeta0, m, u, split, opt);
//
// m, u: the whole time-ordered record; split.train / split.heldout: row indices (the held-out
// rows confirm every pick). Each step: residual on the training rows -> name_missing_effect ->
// if significant at the family-wise alpha, add the winner through AugmentedModel::add_effect,
// refit with fit_physical on the training rows, and confirm that the held-out residual drops
// significantly (one-sided block t-test on the per-sample reduction of the squared error).
// The loop stops at the first step where nothing is significant. Both gap views are reported:
// the equation error u - f_M and, when a loop simulator is given, the simulation error.
#include <algorithm>
#include <cmath>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "../fit/physical_fit.hpp"
#include "../metrics.hpp"
#include "candidates.hpp"
#include "localisation.hpp"
#include "naming.hpp"

namespace pgnn::discovery {

struct RecordSplit {
  std::vector<Index> train, heldout;
};

// Interleaved split of a record into training and held-out rows: `segments` contiguous segments,
// each split train | held-out, with `guard` rows dropped at every boundary so correlated
// neighbours do not leak across (guard < 0: 0.5 % of the record, at least 2).
inline RecordSplit interleaved_split(Index n, double heldout = 0.3, int segments = 10, Index guard = -1) {
  if (!(heldout > 0 && heldout < 1) || segments < 1) PGNN_THROW("interleaved_split: need 0 < heldout < 1 and segments >= 1");
  if (guard < 0) guard = std::max<Index>(2, n / 200);
  RecordSplit s;
  for (int g = 0; g < segments; ++g) {
    const Index a = n * g / segments, b = n * (g + 1) / segments;
    const Index e = a + Index(std::llround((1 - heldout) * double(b - a)));
    for (Index k = a + (g > 0 ? guard : 0); k < e - guard; ++k) s.train.push_back(k);
    for (Index k = e; k < b; ++k) s.heldout.push_back(k);
  }
  return s;
}

// Parallel filtering of the observations (IDIM-LS practice, see decimation.hpp): the rows of the
// record are a linear operator applied to full-rate columns, e.g. low-pass + decimation. When set,
// the model and every candidate are evaluated on `full` (the full-rate, time-ordered motion) and
// each column goes through `apply` before it is compared with u, so the regressors see exactly the
// filtering that the measured input saw. `apply` maps a full-rate column to the rows of the record
// (u.size() rows); the record's own motion m is then the filtered motion, used for localisation
// and for the candidates' parameter ranges. Only for models linear in their free parameters.
template <class S>
struct ObservationMap {
  Motion<S> full;
  std::function<VectorX<S>(const VectorX<S>&)> apply;
  explicit operator bool() const { return bool(apply); }
  MatrixX<S> columns(const MatrixX<S>& C) const {
    MatrixX<S> R;
    for (Index c = 0; c < C.cols(); ++c) {
      const VectorX<S> y = apply(C.col(c));
      if (c == 0) R.resize(y.size(), C.cols());
      R.col(c) = y;
    }
    return R;
  }
};

template <class S>
struct DiscoveryOptions {
  NamingOptions naming{};
  CandidateOptions candidates{};
  LocalisationOptions localisation{};
  std::vector<Candidate<S>> extra_candidates;  // user candidates (a report-only one stops the loop, see candidates.hpp)
  PhysicalFitOptions<S> fit{};                 // fit.fixed: indices of the initial model held fixed
  int max_effects = 6;
  double confirm_alpha = 0.01;                 // held-out confirmation, one-sided
  bool refit_initial = true;                   // fit the initial model on the training rows first
  ObservationMap<S> observation{};             // parallel filtering of model and candidate columns (optional)
};

// The simulation view: RMS of (simulated - measured) position for a model and its parameters.
template <class Base>
using SimulationError = std::function<double(const AugmentedModel<Base>&, const VectorX<typename Base::Scalar>&)>;

struct NamedValue {
  std::string name;
  double value = 0, std_error = 0;
};

template <class S>
struct FoundEffect {
  std::string name;
  std::optional<EffectKind> kind;
  ParamPoint<S> p{};
  std::vector<NamedValue> parameters;  // reported nonlinear parameters with standard errors
  std::vector<NamedValue> amplitudes;  // fitted linear amplitudes with standard errors
  double p_value = 1;                  // family-wise bootstrap p-value of the step
  double heldout_gain = 0;             // 1 - RSS_after / RSS_before on the held-out rows
  double heldout_z = 0;                // held-out confirmation statistic (see detail::heldout_z)
  double rms_before = 0, rms_after = 0;                  // training rows
  double heldout_rms_before = 0, heldout_rms_after = 0;  // held-out rows
  double relative_error_after = 0;                       // ||u - f_M|| / ||u|| over all rows, after
  double sim_error_before = NAN, sim_error_after = NAN;  // simulation view (if given)
  std::vector<NamedValue> base_before, base_after;       // original physical parameters
};

struct NotIdentifiable {
  std::string name, absorbed_by;
};

template <class Base>
struct DiscoveryReport {
  using S = typename Base::Scalar;
  std::vector<FoundEffect<S>> effects;
  std::vector<FoundEffect<S>> rejected;      // significant on training, not confirmed on held-out
  std::vector<NotIdentifiable> not_identifiable;
  Localisation before, after;                // localisation of the training residual
  double rms_before = 0, rms_after = 0, heldout_rms_before = 0, heldout_rms_after = 0;
  double relative_error_before = 0, relative_error_after = 0;  // all rows
  double sim_error_before = NAN, sim_error_after = NAN;
  std::vector<NamingResult<S>> steps;        // the naming result of every step
  AugmentedModel<Base> initial_model, model;
  VectorX<S> initial_zeta, zeta;
  std::vector<int> fixed;                    // fixed parameter indices of the final model
  VectorX<S> residual_before, residual_after;  // all rows, u - f_M
};

namespace detail {

// Held-out confirmation statistic: z = delta^T e_before / sd, where delta = f_new - f_old is the
// change of the model's prediction on the held-out rows and sd the autocorrelation-consistent
// (Bartlett, lag L) standard deviation of sum delta_k e_k. Without a real effect, delta is
// independent of the held-out noise and z ~ N(0, 1).
inline double heldout_z(const std::vector<double>& delta, const std::vector<double>& e_before, const std::vector<double>& e_after,
                        std::size_t L) {
  const std::size_t n = delta.size();
  double num = 0;
  std::vector<double> w(n);
  for (std::size_t k = 0; k < n; ++k) {
    num += delta[k] * e_before[k];
    w[k] = delta[k] * e_after[k];
  }
  double var = 0;
  for (std::size_t k = 0; k < n; ++k) var += w[k] * w[k];
  for (std::size_t l = 1; l <= L && l < n; ++l) {
    double c = 0;
    for (std::size_t k = 0; k + l < n; ++k) c += w[k] * w[k + l];
    var += 2 * (1 - double(l) / double(L + 1)) * c;
  }
  return var > 0 ? num / std::sqrt(var) : (num > 0 ? 1e300 : 0.0);
}

// Least squares of u on the columns X (free columns only; the others keep z0), as fit_physical
// reports it: zeta, standard errors (0 where fixed), rss. Throws pgnn::Error when the free columns
// are rank deficient. For models linear in their parameters under an ObservationMap.
template <class S>
PhysicalFit<S> linear_fit(const MatrixX<S>& X, const VectorX<S>& u, const VectorX<S>& z0, const std::vector<int>& fixed) {
  std::vector<int> fr;
  for (int i = 0; i < int(z0.size()); ++i)
    if (std::find(fixed.begin(), fixed.end(), i) == fixed.end()) fr.push_back(i);
  VectorX<S> y = u;
  for (int i : fixed) y -= X.col(i) * z0(i);
  MatrixX<S> A(X.rows(), Index(fr.size()));
  VectorX<S> nrm(A.cols());
  for (std::size_t c = 0; c < fr.size(); ++c) {
    A.col(Index(c)) = X.col(fr[c]);
    nrm(Index(c)) = A.col(Index(c)).norm();
    if (nrm(Index(c)) > S(0)) A.col(Index(c)) /= nrm(Index(c));
  }
  PhysicalFit<S> f;
  f.zeta = z0;
  f.std_error = VectorX<S>::Zero(z0.size());
  f.samples = X.rows();
  if (A.cols() > 0) {
    Eigen::ColPivHouseholderQR<MatrixX<S>> qr(A);
    qr.setThreshold(S(1e-10));
    if (qr.rank() < A.cols()) throw Error("linear_fit: the free columns are rank deficient");
    const VectorX<S> b = qr.solve(y);
    const MatrixX<S> Rinv = qr.matrixR().topLeftCorner(A.cols(), A.cols()).template triangularView<Eigen::Upper>().solve(
        MatrixX<S>::Identity(A.cols(), A.cols()));
    const MatrixX<S> cov = qr.colsPermutation() * (Rinv * Rinv.transpose()) * qr.colsPermutation().transpose();
    const VectorX<S> r = y - A * b;
    f.rss = r.squaredNorm();
    const S sigma2 = f.rss / S(std::max<Index>(1, A.rows() - A.cols()));
    for (std::size_t c = 0; c < fr.size(); ++c) {
      f.zeta(fr[c]) = b(Index(c)) / nrm(Index(c));
      f.std_error(fr[c]) = std::sqrt(sigma2 * cov(Index(c), Index(c))) / nrm(Index(c));
    }
  } else {
    f.rss = y.squaredNorm();
  }
  f.rms = std::sqrt(f.rss / S(std::max<Index>(1, X.rows())));
  return f;
}

}  // namespace detail

template <class Base>
DiscoveryReport<Base> discover(const AugmentedModel<Base>& model0, const VectorX<typename Base::Scalar>& zeta0,
                               const Motion<typename Base::Scalar>& m, const VectorX<typename Base::Scalar>& u,
                               const RecordSplit& split, const DiscoveryOptions<typename Base::Scalar>& opt = {},
                               const SimulationError<Base>& simulation_error = {}) {
  using S = typename Base::Scalar;
  using Model = AugmentedModel<Base>;
  if (u.size() != m.size()) PGNN_THROW("discover: input and motion have different lengths");
  if (split.train.size() < 20 || split.heldout.size() < 20) PGNN_THROW("discover: need at least 20 training and 20 held-out rows");
  const auto& tr = split.train;
  const auto& ho = split.heldout;
  const Motion<S> mtr{detail::rows_of(m.q, tr), detail::rows_of(m.qd, tr), detail::rows_of(m.qdd, tr)};
  const VectorX<S> utr = detail::rows_of(u, tr), uho = detail::rows_of(u, ho);
  const ObservationMap<S>& ob = opt.observation;
  const bool observed = bool(ob);
  if (observed && ob.full.size() < m.size()) PGNN_THROW("discover: the observation map's full-rate motion is shorter than the record");
  // The model's prediction and tangent on the record's rows (through the observation map if set).
  auto predict = [&](const AugmentedModel<Base>& md, const VectorX<S>& z) -> VectorX<S> {
    if (!observed) return md.evaluate(m, z);
    VectorX<S> y = ob.apply(md.evaluate(ob.full, z));
    if (y.size() != m.size()) PGNN_THROW("discover: the observation map returned the wrong number of rows");
    return y;
  };
  auto tangent = [&](const AugmentedModel<Base>& md, const VectorX<S>& z) -> MatrixX<S> {
    return observed ? ob.columns(md.jacobian(ob.full, z)) : md.jacobian(m, z);
  };

  DiscoveryReport<Base> rep;
  Model model = model0;
  VectorX<S> zeta = zeta0;
  std::vector<int> fixed = opt.fit.fixed;
  auto fit = [&](const Model& md, const VectorX<S>& z0, const std::vector<int>& fx) {
    PhysicalFitOptions<S> fo = opt.fit;
    fo.fixed = fx;
    if (!observed) return fit_physical(md, mtr, utr, z0, fo);
    if (md.num_nonlinear() > 0) PGNN_THROW("discover: an observation map needs a model linear in its parameters");
    return detail::linear_fit<S>(detail::rows_of(tangent(md, z0), tr), utr, z0, fx);
  };
  PhysicalFit<S> pf;
  if (opt.refit_initial) {
    pf = fit(model, zeta, fixed);
    zeta = pf.zeta;
  }
  rep.initial_model = model;
  rep.initial_zeta = zeta;
  auto base_values = [&](const Model& md, const VectorX<S>& z, const VectorX<S>& se) {
    std::vector<NamedValue> v;
    for (int i = 0; i < Base::kLinear; ++i) v.push_back({md.parameter_name(i), double(z(i)), se.size() ? double(se(i)) : 0.0});
    for (int i = 0; i < Base::kNonlinear; ++i) {
      const int j = md.num_linear() + i;
      v.push_back({md.parameter_name(j), double(z(j)), se.size() ? double(se(j)) : 0.0});
    }
    return v;
  };
  auto simerr = [&](const Model& md, const VectorX<S>& z) {
    if (!simulation_error) return double(NAN);
    try {
      return simulation_error(md, z);
    } catch (const std::exception&) {
      return double(INFINITY);
    }
  };
  auto resid = [&](const Model& md, const VectorX<S>& z) { return VectorX<S>(u - predict(md, z)); };

  VectorX<S> r_all = resid(model, zeta);
  rep.residual_before = r_all;
  rep.rms_before = rms(detail::rows_of(r_all, tr));
  rep.heldout_rms_before = rms(detail::rows_of(r_all, ho));
  rep.relative_error_before = double(r_all.norm() / u.norm());
  rep.before = localise<S>(detail::rows_of(r_all, tr), mtr, opt.localisation);
  rep.sim_error_before = simerr(model, zeta);
  double sim_now = rep.sim_error_before;
  VectorX<S> se_now = pf.std_error;

  std::vector<std::string> excluded;
  std::vector<Candidate<S>> all = default_candidates(m, opt.candidates);
  for (const auto& c : opt.extra_candidates) all.push_back(c);
  if (observed)
    for (auto& c : all) {
      // Generated on the full-rate motion, then filtered like the input.
      auto g = c.generate;
      const Index n = m.size();
      c.generate = [g, &ob, n](const Motion<S>& mm, const ParamPoint<S>& p) {
        if (mm.size() != n) PGNN_THROW("discover: a candidate under an observation map is generated on the record only");
        return ob.columns(g(ob.full, p));
      };
    }

  for (int step = 0; step < opt.max_effects + 4 && int(rep.effects.size()) < opt.max_effects; ++step) {
    std::vector<Candidate<S>> cands;
    for (const auto& c : all)
      if (std::find(excluded.begin(), excluded.end(), c.name) == excluded.end()) cands.push_back(c);
    if (cands.empty()) break;
    // Tangent space of the free parameters on the training rows.
    const MatrixX<S> Jall = tangent(model, zeta);
    std::vector<int> freei;
    for (int i = 0; i < model.num_params(); ++i)
      if (std::find(fixed.begin(), fixed.end(), i) == fixed.end()) freei.push_back(i);
    MatrixX<S> T(Index(tr.size()), Index(freei.size()));
    std::vector<std::string> names;
    for (std::size_t c = 0; c < freei.size(); ++c) {
      for (std::size_t k = 0; k < tr.size(); ++k) T(Index(k), Index(c)) = Jall(tr[k], freei[c]);
      names.push_back(model.parameter_name(freei[c]));
    }
    const VectorX<S> rtr = detail::rows_of(r_all, tr);
    NamingOptions no = opt.naming;
    no.seed = opt.naming.seed + std::uint64_t(step) * 7919u;
    NamingResult<S> nr = name_missing_effect<S>(T, names, rtr, cands, m, tr, no);
    rep.steps.push_back(nr);
    for (const auto& sc : nr.scores)
      if (!sc.identifiable) {
        bool seen = false;
        for (const auto& ni : rep.not_identifiable) seen = seen || ni.name == sc.name;
        if (!seen) rep.not_identifiable.push_back({sc.name, sc.absorbed_by});
      }
    if (nr.winner < 0) break;
    const auto& sc = nr.scores[std::size_t(nr.winner)];
    const Candidate<S>& cand = cands[std::size_t(sc.candidate)];
    FoundEffect<S> fe;
    fe.name = cand.name;
    fe.kind = cand.kind;
    fe.p = sc.p;
    fe.p_value = nr.family_p;
    fe.rms_before = rms(rtr);
    fe.heldout_rms_before = rms(detail::rows_of(r_all, ho));
    fe.sim_error_before = sim_now;
    fe.base_before = base_values(model, zeta, se_now);
    if (!cand.addable()) {
      // A bare column generator cannot be added to an AugmentedModel: report it and stop.
      fe.parameters.clear();
      for (int i : cand.report_parameters) fe.parameters.push_back({cand.parameter_names[std::size_t(i)], double(sc.p[std::size_t(i)]), NAN});
      rep.effects.push_back(fe);
      break;
    }
    // Add and refit.
    Model nm = model;
    nm.add_effect(cand.effect(sc.p));
    const int nl_old = model.num_linear(), cols = cand.columns;
    VectorX<S> z1(nm.num_params());
    z1.head(nl_old) = zeta.head(nl_old);
    z1.segment(nl_old, cols).setZero();
    z1.tail(Base::kNonlinear) = zeta.tail(Base::kNonlinear);
    std::vector<int> nfixed;
    for (int i : fixed) nfixed.push_back(i < nl_old ? i : i + cols);
    for (int j = 0; j < cols; ++j)
      if (sc.column_absorbed.size() > std::size_t(j) && sc.column_absorbed[std::size_t(j)]) nfixed.push_back(nl_old + j);
    PhysicalFit<S> nf;
    try {
      nf = fit(nm, z1, nfixed);
    } catch (const Error&) {
      rep.not_identifiable.push_back({cand.name, "rank deficient after adding it"});
      excluded.push_back(cand.name);
      continue;
    }
    const VectorX<S> r_new = resid(nm, nf.zeta);
    // Held-out confirmation.
    std::vector<double> delta, eb, ea;
    double rb = 0, ra = 0;
    for (Index k : ho) {
      eb.push_back(double(r_all(k)));
      ea.push_back(double(r_new(k)));
      delta.push_back(double(r_all(k) - r_new(k)));
      rb += eb.back() * eb.back();
      ra += ea.back() * ea.back();
    }
    {
      VectorX<S> ev(Index(ea.size()));
      for (std::size_t k = 0; k < ea.size(); ++k) ev(Index(k)) = S(ea[k]);
      const std::size_t L = std::size_t(std::ceil(4 * integrated_autocorrelation_time(ev)));
      fe.heldout_z = detail::heldout_z(delta, eb, ea, L);
    }
    fe.heldout_gain = rb > 0 ? 1 - ra / rb : 0;
    fe.rms_after = rms(detail::rows_of(r_new, tr));
    fe.heldout_rms_after = std::sqrt(ra / double(ho.size()));
    for (int j = 0; j < cols; ++j)
      fe.amplitudes.push_back({cand.amplitude_names[std::size_t(j)], double(nf.zeta(nl_old + j)), double(nf.std_error(nl_old + j))});
    // Standard errors of the reported nonlinear parameters: linearised, jointly with every free parameter.
    {
      const MatrixX<S> J1 = tangent(nm, nf.zeta);
      std::vector<int> fr;
      for (int i = 0; i < nm.num_params(); ++i)
        if (std::find(nfixed.begin(), nfixed.end(), i) == nfixed.end()) fr.push_back(i);
      for (int pi : cand.report_parameters) {
        const std::string pname = cand.parameter_names[std::size_t(pi)];
        const double pv = double(sc.p[std::size_t(pi)]);
        double se = NAN;
        if (pi == cand.refine_index) {
          const double h = std::max(1e-6, 1e-4 * std::abs(pv));
          ParamPoint<S> pp = sc.p, pm = sc.p;
          pp[std::size_t(pi)] = S(pv + h);
          pm[std::size_t(pi)] = S(pv - h);
          const MatrixX<S> dC = (cand.generate(m, pp) - cand.generate(m, pm)) / S(2 * h);
          const VectorX<S> dcol = dC * nf.zeta.segment(nl_old, cols);
          MatrixX<S> A(Index(tr.size()), Index(fr.size()) + 1);
          for (std::size_t k = 0; k < tr.size(); ++k) {
            for (std::size_t c = 0; c < fr.size(); ++c) A(Index(k), Index(c)) = J1(tr[k], fr[c]);
            A(Index(k), Index(fr.size())) = dcol(tr[k]);
          }
          VectorX<S> nrm(A.cols());
          for (Index c = 0; c < A.cols(); ++c) {
            nrm(c) = A.col(c).norm();
            if (nrm(c) > S(0)) A.col(c) /= nrm(c);
          }
          const double sigma2 = double(nf.rss) / double(std::max<Index>(1, Index(tr.size()) - A.cols()));
          Eigen::JacobiSVD<MatrixX<S>> svd(A, Eigen::ComputeThinV);
          const auto& sv = svd.singularValues();
          double v = 0;
          for (Index i = 0; i < sv.size(); ++i)
            if (sv(i) > S(1e-10) * sv(0)) v += std::pow(double(svd.matrixV()(A.cols() - 1, i)) / double(sv(i)), 2);
          se = nrm(A.cols() - 1) > S(0) ? std::sqrt(sigma2 * v) / double(nrm(A.cols() - 1)) : INFINITY;
        } else {
          se = 0;  // a discrete choice (side, form)
        }
        fe.parameters.push_back({pname, pv, se});
      }
    }
    const double zcrit = detail::normal_quantile(1 - opt.confirm_alpha);
    excluded.push_back(cand.name);
    if (!(fe.heldout_gain > 0) || !(fe.heldout_z > zcrit)) {
      rep.rejected.push_back(fe);
      continue;
    }
    model = nm;
    zeta = nf.zeta;
    fixed = nfixed;
    se_now = nf.std_error;
    r_all = r_new;
    sim_now = simerr(model, zeta);
    fe.sim_error_after = sim_now;
    fe.base_after = base_values(model, zeta, se_now);
    fe.relative_error_after = double(r_all.norm() / u.norm());
    rep.effects.push_back(fe);
  }
  rep.model = model;
  rep.zeta = zeta;
  rep.fixed = fixed;
  rep.residual_after = r_all;
  rep.rms_after = rms(detail::rows_of(r_all, tr));
  rep.heldout_rms_after = rms(detail::rows_of(r_all, ho));
  rep.relative_error_after = double(r_all.norm() / u.norm());
  rep.after = localise<S>(detail::rows_of(r_all, tr), mtr, opt.localisation);
  rep.sim_error_after = sim_now;
  return rep;
}

}  // namespace pgnn::discovery
