// Held-out whole records with another position range: the network is faded outside the training
// envelope (network_share with the default FadeOptions), so a network that validation kept but
// that extrapolates badly is harmless there; and a CI-sized subset of the synthetic held-out
// scenarios of examples/heldout_records_eval.cpp.
#include <catch2/catch.hpp>

#include <pgnn/discovery/synthetic.hpp>
#include <pgnn/fit/physical_fit.hpp>
#include <pgnn/metrics.hpp>
#include <pgnn/rows.hpp>
#include <pgnn/models/linear_axis_model.hpp>
#include <pgnn/train/trainer.hpp>

#include <cmath>

using namespace pgnn;

namespace {

struct Record {
  Motion<double> m;
  VectorX<double> u;
};

const double kTs = 0.01;

// A multi-sine excitation of peak `range` about `centre` (discovery/synthetic.hpp).
Motion<double> excitation(std::uint64_t seed, double range, double centre, Index n) {
  discovery::SyntheticOptions so;
  so.samples = n;
  so.Ts = kTs;
  so.range = range;
  so.seed = seed;
  Motion<double> m = discovery::multisine_motion(so);
  m.q.array() += centre;
  return m;
}

// The linear axis M 2, Fv 1, Fc 0.3, offset 0.1 plus the hidden effects plus white noise.
Record record(const Motion<double>& m, const std::vector<discovery::HiddenEffect>& hidden, double noise, std::uint64_t seed) {
  AugmentedModel<LinearAxisModeld> truth;
  VectorX<double> z(4);
  z << 2.0, 1.0, 0.3, 0.1;
  Record r{m, truth.evaluate(m, z) + discovery::hidden_contribution(hidden, m)};
  SplitMix64 rng(seed);
  for (Index k = 0; k < m.size(); ++k) r.u(k) += noise * rng.normal();
  return r;
}

struct HeldOut {
  double physical = 0, unfaded = 0, faded = 0;
  bool dropped = false;
};

// Physical fit and PGNN-OP on `train` with the default split of a record whose test set is another
// record (90 % train, 10 % validation, interleaved); errors on `test`.
HeldOut train_and_test(const Record& train, const Record& test, std::uint64_t seed) {
  SplitOptions so;
  so.train = 0.9;
  so.validation = 0.1;
  so.test = 0;
  const Split split = make_split(train.m.size(), so);
  AugmentedModel<LinearAxisModeld> model;
  const Motion<double> mt = select_rows(train.m, split.train);
  const PhysicalFit<double> pf = fit_physical(model, mt, select_rows(train.u, split.train), VectorX<double>::Zero(4));
  PgnnFeedforward<LinearAxisModeld> ff;
  ff.zeta = pf.zeta;
  ff.sample_time = kTs;
  PgnnFeedforward<LinearAxisModeld> phys = ff;
  TrainOptions<double> o;
  o.seed = seed;
  o.max_iterations = 4000;
  const TrainResult r = train_pgnn(ff, train.m, train.u, split, o);
  HeldOut h;
  h.dropped = r.network_dropped;
  h.physical = relative_error(test.u, phys.evaluate(test.m).f);
  const auto out = ff.evaluate(test.m);
  h.unfaded = relative_error(test.u, out.f);
  const VectorX<double> w = network_share(ff.envelope, test.m, kTs, FadeOptions<double>{});
  h.faded = relative_error(test.u, ff.evaluate_faded(test.m, w).f);
  return h;
}

}  // namespace

TEMPLATE_TEST_CASE("network_share: 1 inside the envelope, ramps to 0 outside, restarts at every record", "[heldout][fade]",
                   double, float) {
  using S = TestType;
  const Index n = 40;
  Motion<S> m{VectorX<S>::Zero(n), VectorX<S>::Zero(n), VectorX<S>::Zero(n)};
  for (Index k = 10; k < n; ++k) m.q(k) = S(2);  // outside q in [-1, 1] from sample 10
  for (Index k = 35; k < n; ++k) m.q(k) = S(0);  // back inside
  m.starts = {30};
  Envelope<S> e;
  e.lo[0] = S(-1), e.hi[0] = S(1);
  e.lo[1] = e.lo[2] = S(-1), e.hi[1] = e.hi[2] = S(1);
  FadeOptions<S> f;
  CHECK(f.envelope_margin == S(0));
  f.fade_time = S(0.04);  // 4 samples of 0.01 s
  const VectorX<double> w = network_share(e, m, 0.01, f);
  for (Index k = 0; k < 10; ++k) CHECK(w(k) == 1.0);
  CHECK(w(10) == Approx(0.75));
  CHECK(w(12) == Approx(0.25));
  for (Index k = 14; k < 30; ++k) CHECK(w(k) == 0.0);
  CHECK(w(30) == 0.0);           // a record that starts outside starts without the network
  CHECK(w(35) == Approx(0.25));  // back inside: ramps up again
  CHECK(w(n - 1) == 1.0);
  // The default envelope (no training data recorded) holds every sample, also with margin 0.
  f.envelope_margin = S(0);
  CHECK(network_share(Envelope<S>{}, m, 0.01, f).minCoeff() == 1.0);
  // A margin widens the envelope: q = 2 is inside [-1 - 0.6 * 2, 1 + 0.6 * 2].
  f.envelope_margin = S(0.6);
  CHECK(network_share(e, m, 0.01, f).minCoeff() == 1.0);
}

TEST_CASE("Faded out, the PGNN is the physical fit training started from, not f_M with the trained zeta", "[heldout][fade]") {
  const Record train = record(excitation(7, 0.8, 0.0, 3000), {}, 0.05, 7);
  SplitOptions so;
  so.train = 0.9, so.validation = 0.1, so.test = 0;
  const Split split = make_split(train.m.size(), so);
  AugmentedModel<LinearAxisModeld> model;
  const PhysicalFit<double> pf =
      fit_physical(model, select_rows(train.m, split.train), select_rows(train.u, split.train), VectorX<double>::Zero(4));
  PgnnFeedforward<LinearAxisModeld> ff;
  ff.zeta = pf.zeta;
  ff.sample_time = kTs;
  TrainOptions<double> o;
  o.lambda = 0;  // the default PGNN moves zeta the most
  o.keep_physical = false;
  o.max_iterations = 1500;
  train_pgnn(ff, train.m, train.u, split, o);
  REQUIRE(ff.has_network());
  CHECK(ff.zeta_physical == pf.zeta);  // recorded by the trainer
  REQUIRE(ff.zeta != pf.zeta);         // and training moved zeta
  const Motion<double> m = excitation(8, 0.8, 1.5, 400);
  const auto plain = ff.evaluate(m);
  const auto out = ff.evaluate_faded(m, VectorX<double>::Zero(m.size()));
  CHECK((out.f - model.evaluate(m, pf.zeta)).cwiseAbs().maxCoeff() < 1e-12);
  CHECK(out.f_C.cwiseAbs().maxCoeff() == 0.0);
  const auto full = ff.evaluate_faded(m, VectorX<double>::Ones(m.size()));
  CHECK((full.f - plain.f).cwiseAbs().maxCoeff() < 1e-12);
  // Half faded: halfway between the two, sample by sample.
  const auto half = ff.evaluate_faded(m, VectorX<double>::Constant(m.size(), 0.5));
  CHECK((half.f - 0.5 * (plain.f + model.evaluate(m, pf.zeta))).cwiseAbs().maxCoeff() < 1e-12);
}

TEST_CASE("A network that validation keeps but that extrapolates badly is harmless on a record with another range",
          "[heldout][guard]") {
  // A position ripple (period 0.8, RMS 0.3) the linear-axis model lacks. Training covers
  // q in [-1.3, 0.3]; the held-out record [0.2, 1.8], mostly beyond it, where the network's
  // extrapolation of the ripple is wrong. Interleaved validation lies inside the training range:
  // it sees the network learn the ripple and keeps it.
  const Motion<double> mtr = excitation(1, 0.8, -0.5, 2000);
  const Motion<double> mte = excitation(2, 0.8, 1.0, 2000);
  const auto ripple =
      discovery::scaled_effect(make_effect<double>(EffectKind::position_ripple, {0.8, 0.0, 0.0}), {1.0, 0.5}, 0.3, mtr);
  const HeldOut h = train_and_test(record(mtr, {ripple}, 0.02, 11), record(mte, {ripple}, 0.02, 12), 1);
  INFO("physical " << h.physical << ", PGNN-OP unfaded " << h.unfaded << ", faded " << h.faded);
  REQUIRE_FALSE(h.dropped);
  CHECK(h.unfaded > 1.05 * h.physical);  // what the network alone does on the new range
  CHECK(h.faded <= 1.01 * h.physical);   // the default evaluation: no worse than the physical model
}

TEST_CASE("Synthetic held-out records (CI subset): no worse without an effect, better with a hidden one", "[heldout]") {
  // Training q in [-1.2, 0.4], held-out record [-1.0, 0.6] (another seed: other frequencies and
  // phases, partly beyond the range). As "lin none shift" / "lin cable shift" of
  // examples/heldout_records_eval.cpp synthetic, with more overlap, shorter records, one seed.
  const Motion<double> mtr = excitation(3, 0.8, -0.4, 2000);
  const Motion<double> mte = excitation(1003, 0.8, -0.2, 2000);
  SECTION("nothing to learn: no worse than the physical model") {
    const HeldOut h = train_and_test(record(mtr, {}, 0.05, 21), record(mte, {}, 0.05, 22), 3);
    INFO("physical " << h.physical << ", PGNN-OP faded " << h.faded << ", dropped " << h.dropped);
    CHECK(h.faded <= 1.01 * h.physical);
  }
  SECTION("a cable force k1 q + k3 q^3 the model lacks: better than the physical model") {
    const auto cable =
        discovery::scaled_effect(make_effect<double>(EffectKind::cubic_stiffness, {0.0, 0.0, 0.0}), {1.0, 2.0}, 0.3, mtr);
    const HeldOut h = train_and_test(record(mtr, {cable}, 0.05, 21), record(mte, {cable}, 0.05, 22), 3);
    INFO("physical " << h.physical << ", PGNN-OP faded " << h.faded << ", dropped " << h.dropped);
    CHECK_FALSE(h.dropped);
    CHECK(h.faded < 0.95 * h.physical);
  }
}

TEST_CASE("A network that never improved on the physical model is not written silently", "[heldout][guard]") {
  // keep_physical off and no iteration: the network kept is the untrained start (zero output).
  const Motion<double> m = excitation(4, 0.8, 0.0, 600);
  const Record r = record(m, {}, 0.05, 31);
  const Split split = make_split(m.size(), SplitOptions{});
  PgnnFeedforward<LinearAxisModeld> ff;
  ff.zeta = VectorX<double>::Zero(4);
  TrainOptions<double> o;
  o.keep_physical = false;
  o.max_iterations = 0;
  const TrainResult res = train_pgnn(ff, r.m, r.u, split, o);
  CHECK(res.best_iteration == 0);
  CHECK_FALSE(res.network_dropped);
  CHECK(res.message.find("untrained start") != std::string::npos);
}
