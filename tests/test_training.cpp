// Training behaviour: determinism (same seed, same bits), divergence handling, interruption,
// early stopping and the restored best parameters, the tangent OP subspace, float training,
// the split, input validation, and the cached OP estimator against the exact OP term.
#include <catch2/catch.hpp>

#include <pgnn/io/model_file.hpp>
#include <pgnn/metrics.hpp>
#include <pgnn/rows.hpp>
#include <pgnn/models/roll_axis_model.hpp>
#include <pgnn/nn/random.hpp>
#include <pgnn/train/trainer.hpp>

#include <algorithm>
#include <atomic>

using namespace pgnn;

namespace {
template <class S>
struct Data {
  Motion<S> m;
  VectorX<S> u;
  VectorX<S> zeta;
};
template <class S>
Data<S> make_data(Index n) {
  Data<S> d{Motion<S>{VectorX<S>(n), VectorX<S>(n), VectorX<S>(n)}, VectorX<S>(n), VectorX<S>(5)};
  AugmentedModel<RollAxisModel<S>> truth;
  d.zeta << S(10), S(2), S(2.5), S(0.022), S(-0.013);
  SplitMix64 r(1);
  for (Index k = 0; k < n; ++k) {
    const double t = 0.004 * double(k);
    d.m.q(k) = S(0.9 * std::sin(0.5 * t) + 0.15 * std::sin(1.9 * t));
    d.m.qd(k) = S(0.45 * std::cos(0.5 * t) + 0.285 * std::cos(1.9 * t));
    d.m.qdd(k) = S(-0.225 * std::sin(0.5 * t) - 0.5415 * std::sin(1.9 * t));
  }
  d.u = truth.evaluate(d.m, d.zeta);
  for (Index k = 0; k < n; ++k)
    d.u(k) += S(0.3 * std::tanh(double(d.m.qd(k)) / 0.01) * std::abs(std::cos(double(d.m.q(k)))) + 0.01 * r.normal());
  return d;
}
template <class S>
PgnnFeedforward<RollAxisModel<S>> start(const Data<S>& d) {
  PgnnFeedforward<RollAxisModel<S>> ff;
  ff.zeta = d.zeta;
  ff.sample_time = S(0.004);
  return ff;
}
}  // namespace

TEST_CASE("The same seed gives a bit-identical model file; another seed does not", "[train][determinism]") {
  const auto d = make_data<double>(4000);
  const Split sp = make_split(d.m.size(), SplitOptions{});
  TrainOptions<double> o;
  o.max_iterations = 600;
  o.seed = 7;
  auto a = start(d), b = start(d), c = start(d);
  train_pgnn(a, d.m, d.u, sp, o);
  train_pgnn(b, d.m, d.u, sp, o);
  o.seed = 8;
  train_pgnn(c, d.m, d.u, sp, o);
  const std::string ja = json::dump(model_to_json(a)), jb = json::dump(model_to_json(b)), jc = json::dump(model_to_json(c));
  CHECK(ja == jb);
  CHECK(ja != jc);
}

TEST_CASE("Divergence stops training, restores the best parameters and says what to change", "[train][divergence]") {
  const auto d = make_data<double>(3000);
  const Split sp = make_split(d.m.size(), SplitOptions{});
  TrainOptions<double> o;
  o.adam.learning_rate = 1e30;  // absurd: the loss overflows
  o.eval_interval = 1;
  auto ff = start(d);
  const TrainResult r = train_pgnn(ff, d.m, d.u, sp, o);
  INFO(r.message);
  CHECK(r.stop == StopReason::diverged);
  CHECK(std::string(to_string(r.stop)) == "diverged");
  CHECK(r.message.find("learning rate") != std::string::npos);
  CHECK(ff.zeta.allFinite());
  CHECK(ff.net.params().allFinite());
  const auto out = ff.evaluate(d.m);
  CHECK(out.f.allFinite());
}

TEST_CASE("Early stopping restores the best validation parameters; a callback can interrupt", "[train][early-stop]") {
  const auto d = make_data<double>(4000);
  const Split sp = make_split(d.m.size(), SplitOptions{});
  TrainOptions<double> o;
  o.eval_interval = 20;
  o.min_iterations = 1;  // no warm-up
  o.patience = 5;
  auto ff = start(d);
  std::vector<ProgressInfo> seen;
  const TrainResult r = train_pgnn(ff, d.m, d.u, sp, o, [&](const ProgressInfo& p) {
    seen.push_back(p);
    return true;
  });
  REQUIRE(r.stop == StopReason::early_stop);
  REQUIRE(!r.network_dropped);
  REQUIRE(seen.size() >= 6);
  // Stopped exactly `patience` evaluations after the best one.
  CHECK(seen.back().iteration - r.best_iteration == 5 * 20);
  double best = 1e300;
  for (const auto& p : seen) best = std::min(best, p.val_loss);
  CHECK(r.best_val == best);
  // The restored model reproduces the best validation loss.
  const auto out = ff.evaluate(d.m);
  const VectorX<double> e = select_rows(d.u - out.f, sp.validation);
  CHECK(e.squaredNorm() / double(e.size()) == Approx(best).epsilon(1e-9));
  CHECK(seen.front().elapsed_s >= 0);
  auto ff2 = start(d);
  int calls = 0;
  const TrainResult r2 = train_pgnn(ff2, d.m, d.u, sp, o, [&](const ProgressInfo&) { return ++calls < 3; });
  CHECK(r2.stop == StopReason::interrupted);
  CHECK(r2.iterations == 3 * 20);
  // A stop flag raised during an evaluation stops before the next iteration: no iteration is
  // counted that did not run.
  std::atomic<bool> flag{false};
  o.stop_flag = &flag;
  auto ff3 = start(d);
  calls = 0;
  const TrainResult r3 = train_pgnn(ff3, d.m, d.u, sp, o, [&](const ProgressInfo&) {
    if (++calls == 2) flag = true;
    return true;
  });
  CHECK(r3.stop == StopReason::interrupted);
  CHECK(r3.iterations == 2 * 20);
  flag = true;  // raised before the start: nothing runs
  auto ff4 = start(d);
  const TrainResult r4 = train_pgnn(ff4, d.m, d.u, sp, o);
  CHECK(r4.iterations == 0);
  CHECK(r4.best_iteration == 0);
}

TEMPLATE_TEST_CASE("Training reduces the residual in float and double, with both OP subspaces", "[train]", double, float) {
  using S = TestType;
  const auto d = make_data<S>(6000);
  const Split sp = make_split(d.m.size(), SplitOptions{});
  for (OpSubspace sub : {OpSubspace::regressor, OpSubspace::tangent}) {
    TrainOptions<S> o;
    o.subspace = sub;
    o.max_iterations = 3000;
    auto ff = start(d);
    const auto before = rms(select_rows(d.u - ff.evaluate(d.m).f, sp.test));
    const TrainResult r = train_pgnn(ff, d.m, d.u, sp, o);
    const auto after = rms(select_rows(d.u - ff.evaluate(d.m).f, sp.test));
    INFO("subspace " << op_subspace_name(sub) << ": test RMS " << before << " -> " << after << ", OP rank " << r.op_rank);
    CHECK(after < before / 3);
    CHECK(r.op_rank == (sub == OpSubspace::regressor ? 3 : 4));
  }
}

namespace {
// The training's scaled coordinates: zscale and the free directions over the training samples.
struct Scaled {
  MatrixX<double> J, nullD;
  VectorX<double> zscale;
};
Scaled scaled_coordinates(const Data<double>& d, const Split& sp, const VectorX<double>& zeta0) {
  AugmentedModel<RollAxisModeld> model;
  Scaled s;
  s.J = select_rows(model.jacobian(d.m, zeta0), sp.train);
  const Identifiability<double> id = analyze_identifiability<double>(s.J, model.parameter_names());
  const double urms = rms(select_rows(d.u, sp.train));
  s.zscale.resize(5);
  for (int i = 0; i < 5; ++i) {
    const double c = std::sqrt(s.J.col(i).squaredNorm() / double(s.J.rows()));
    s.zscale(i) = c > 0 && !id.zero_column[std::size_t(i)] ? urms / c : 0.0;
  }
  s.nullD = detail::free_directions(id, s.zscale);
  return s;
}
}  // namespace

TEST_CASE("The free direction of the roll axis does not drift during training", "[train][identifiability]") {
  const auto d = make_data<double>(4000);
  const Split sp = make_split(d.m.size(), SplitOptions{});
  TrainOptions<double> o;
  o.lambda = 0;
  o.max_iterations = 1500;
  o.keep_physical = false;
  auto ff = start(d);
  train_pgnn(ff, d.m, d.u, sp, o);
  // Along the free direction m -> m (1+t), [y, z] -> [y, z] / (1+t), f_M does not change, so
  // only the projection keeps zeta from wandering along it: the trained delta = (zeta - zeta0) /
  // zscale has no component along it (Adam noise alone gives one of a few % of |delta|).
  const Scaled s = scaled_coordinates(d, sp, d.zeta);
  REQUIRE(s.nullD.cols() == 1);
  const VectorX<double> delta = (ff.zeta - d.zeta).cwiseQuotient(s.zscale);
  INFO("delta " << delta.transpose() << ", along the free direction " << s.nullD.col(0).dot(delta));
  REQUIRE(delta.norm() > 1e-6);  // zeta was trained
  CHECK(std::abs(s.nullD.col(0).dot(delta)) < 1e-9 * delta.norm());
}

TEST_CASE("An unexcited parameter does not block an identifiable direction", "[train][identifiability]") {
  // qdd = 0 throughout: J_xx is never excited (zero Jacobian column); the other free direction is
  // the structural one. Every blocked direction must be one f_M does not change along.
  auto d = make_data<double>(3000);
  for (Index k = 0; k < d.m.size(); ++k) {
    d.m.q(k) = 0.2 + 0.0005 * double(k);
    d.m.qd(k) = 0.125;
    d.m.qdd(k) = 0;
  }
  const Split sp = make_split(d.m.size(), SplitOptions{});
  const Scaled s = scaled_coordinates(d, sp, d.zeta);
  CHECK(s.zscale(1) == 0.0);
  REQUIRE(s.nullD.cols() >= 1);
  const MatrixX<double> moved = s.J * s.zscale.asDiagonal() * s.nullD;  // change of f_M per unit step
  const double scale = (s.J * s.zscale.asDiagonal()).norm();
  INFO("|J diag(zscale) nullD| = " << moved.norm() << " of " << scale);
  CHECK(moved.norm() < 1e-8 * scale);
  CHECK(s.nullD.col(0).norm() == Approx(1.0));
}

TEST_CASE("Split fractions, guards and errors", "[split]") {
  const Index n = 10000;
  for (SplitMethod me : {SplitMethod::interleaved, SplitMethod::block, SplitMethod::random}) {
    SplitOptions o;
    o.method = me;
    const Split s = make_split(n, o);
    std::vector<int> owner(std::size_t(n), -1);
    int part = 0;
    for (const auto* v : {&s.train, &s.validation, &s.test}) {
      for (Index k : *v) {
        REQUIRE(owner[std::size_t(k)] == -1);  // disjoint
        owner[std::size_t(k)] = part;
      }
      ++part;
    }
    CHECK(double(s.train.size()) / n == Approx(0.8).margin(0.02));
    CHECK(double(s.validation.size()) / n == Approx(0.1).margin(0.02));
    CHECK(double(s.test.size()) / n == Approx(0.1).margin(0.02));
    if (me != SplitMethod::random) {
      // Guard gaps: a training sample never neighbours a validation or test sample.
      for (Index k = 0; k + 1 < n; ++k) {
        const int a = owner[std::size_t(k)], b = owner[std::size_t(k + 1)];
        if (a >= 0 && b >= 0) CHECK((a == b));
      }
    }
  }
  SplitOptions o;
  o.segments = 10;
  const Split s = make_split(n, o);
  CHECK(s.test.front() < n / 10);  // every region represented
  CHECK(s.test.back() > n - n / 10);
  SplitOptions bad;
  bad.train = 0.7;
  CHECK_THROWS_WITH(make_split(n, bad), Catch::Contains("sum to 1"));
  CHECK_THROWS_WITH(make_split(20, SplitOptions{}), Catch::Contains("too short"));
}

TEST_CASE("train_pgnn validates its inputs", "[train][errors]") {
  const auto d = make_data<double>(1000);
  const Split sp = make_split(d.m.size(), SplitOptions{});
  auto ff = start(d);
  TrainOptions<double> o;
  o.batch_size = 0;
  CHECK_THROWS_WITH(train_pgnn(ff, d.m, d.u, sp, o), Catch::Contains("batch size"));
  o = TrainOptions<double>{};
  o.lambda = -1;
  CHECK_THROWS_WITH(train_pgnn(ff, d.m, d.u, sp, o), Catch::Contains("lambda"));
  ff.zeta.resize(3);
  CHECK_THROWS_WITH(train_pgnn(ff, d.m, d.u, sp, TrainOptions<double>{}), Catch::Contains("zeta has 3"));
}

TEST_CASE("min_iterations: evaluations during the warm-up do not count towards patience", "[train][early-stop]") {
  const auto d = make_data<double>(4000);
  const Split sp = make_split(d.m.size(), SplitOptions{});
  TrainOptions<double> o;
  o.eval_interval = 20;
  o.min_iterations = 1;
  o.patience = 1;  // without a warm-up this stops at the first evaluation without improvement
  o.max_iterations = 3000;
  auto a = start(d);
  const TrainResult ra = train_pgnn(a, d.m, d.u, sp, o);
  REQUIRE(ra.stop == StopReason::early_stop);
  REQUIRE(ra.iterations < 1000);
  o.min_iterations = 1000;
  std::vector<ProgressInfo> seen;
  auto b = start(d);
  const TrainResult rb = train_pgnn(b, d.m, d.u, sp, o, [&](const ProgressInfo& p) {
    seen.push_back(p);
    return true;
  });
  CHECK(rb.iterations > 1000);  // ran through the warm-up
  // The same path up to the first stop (same seed): the warm-up only changes when training stops.
  REQUIRE(seen.size() >= ra.history.size());
  CHECK(seen[ra.history.size() - 1].iteration == ra.iterations);
  CHECK(seen[ra.history.size() - 1].val_loss == ra.history.back().val_loss);
  // After the warm-up, patience counts again: the run ends one evaluation after its last
  // improvement past the warm-up (or at the best of the warm-up, restored).
  if (rb.stop == StopReason::early_stop) {
    CHECK(rb.iterations - std::max(rb.best_iteration, 1000L) <= 20);
  }
  CHECK(rb.best_val <= ra.best_val);
  o.min_iterations = -1;
  auto c = start(d);
  CHECK_THROWS_WITH(train_pgnn(c, d.m, d.u, sp, o), Catch::Contains("min_iterations"));
}

// The cached OP estimator's default stale correction follows the exact OP term (recomputed over all
// N samples each step): after training the part of f_C inside span(U1) agrees within 1.5x.
TEST_CASE("The cached OP estimator ends with as much of f_C inside span(U1) as the exact OP term", "[train][op]") {
  const auto d = make_data<double>(6000);
  const Split sp = make_split(d.m.size(), SplitOptions{});
  const auto basis = [&] {
    AugmentedModel<RollAxisModeld> model;
    const Motion<double> mt = select_rows(d.m, sp.train);
    return OpBasis<double>::from_columns(model.regressor(mt, d.zeta.tail(2)));
  }();
  auto inside = [&](bool exact, std::uint64_t seed) {
    TrainOptions<double> o;
    o.seed = seed;
    o.max_iterations = 3000;
    o.op_exact = exact;
    auto ff = start(d);
    train_pgnn(ff, d.m, d.u, sp, o);
    return double(basis.fraction_inside(select_rows(ff.evaluate(d.m).f_C, sp.train)));
  };
  for (std::uint64_t seed : {1, 4}) {
    const double ex = inside(true, seed), cached = inside(false, seed);
    INFO("seed " << seed << ": ||P_U1 f_C|| / ||f_C|| exact " << ex << ", cached " << cached);
    CHECK(cached < 1.5 * ex);
    CHECK(cached > ex / 1.5);
  }
}

TEMPLATE_TEST_CASE("Training starts at the physical model: the output layer is zero", "[train][init]", double, float) {
  using S = TestType;
  const auto d = make_data<S>(2000);
  const Split sp = make_split(d.m.size(), SplitOptions{});
  TrainOptions<S> o;
  o.max_iterations = 0;
  o.keep_physical = false;
  auto ff = start(d);
  const TrainResult r = train_pgnn(ff, d.m, d.u, sp, o);
  REQUIRE(ff.has_network());
  CHECK(ff.net.w_out().isZero(0));
  CHECK(ff.net.W(1).norm() > S(0));  // the hidden layers keep their random init
  const auto out = ff.evaluate(d.m);
  CHECK(out.f_C.isZero(0));
  const VectorX<S> e = select_rows(d.u - out.f_M, sp.validation);
  CHECK(r.physical_val == Approx(double(e.squaredNorm()) / double(e.size())).epsilon(1e-5));
  CHECK(r.best_val == r.physical_val);
}

TEST_CASE("keep_physical drops a network that does not beat the physical model on validation", "[train][guard]") {
  // u is the physical model plus white noise: nothing for the network to learn.
  auto d = make_data<double>(4000);
  AugmentedModel<RollAxisModeld> truth;
  d.u = truth.evaluate(d.m, d.zeta);
  SplitMix64 r(3);
  for (Index k = 0; k < d.u.size(); ++k) d.u(k) += 0.05 * r.normal();
  const Split sp = make_split(d.m.size(), SplitOptions{});
  TrainOptions<double> o;
  o.max_iterations = 3000;
  auto ff = start(d);
  ff.method = "physical";
  const TrainResult res = train_pgnn(ff, d.m, d.u, sp, o);
  INFO(res.message << "; best " << res.best_val << " physical " << res.physical_val);
  CHECK(res.network_dropped);
  CHECK(!ff.has_network());
  CHECK(ff.method == "physical");
  CHECK((ff.zeta == d.zeta));  // the starting fit
  CHECK(res.message.find("physical model") != std::string::npos);
  // With an effect the physics lacks (make_data's Coulomb-like term) the network is kept.
  const auto d2 = make_data<double>(4000);
  auto ff2 = start(d2);
  const TrainResult res2 = train_pgnn(ff2, d2.m, d2.u, sp, o);
  INFO(res2.message);
  CHECK(!res2.network_dropped);
  CHECK(ff2.has_network());
  CHECK(res2.best_val < 0.5 * res2.physical_val);
}

TEST_CASE("Validation can be a whole held-out record of a concatenated Motion", "[train][guard]") {
  const auto a = make_data<double>(3000), b = make_data<double>(1500);
  const Motion<double> m = concatenate(std::vector<Motion<double>>{a.m, b.m});
  VectorX<double> u(m.size());
  u << a.u, b.u;
  Split sp;
  for (Index k = 0; k < 3000; ++k) sp.train.push_back(k);
  for (Index k = 3000; k < 4500; ++k) sp.validation.push_back(k);
  TrainOptions<double> o;
  o.max_iterations = 2000;
  auto ff = start(a);
  const TrainResult r = train_pgnn(ff, m, u, sp, o);
  AugmentedModel<RollAxisModeld> model;
  const VectorX<double> eb = b.u - model.evaluate(b.m, a.zeta);  // record B on its own
  CHECK(r.physical_val == Approx(eb.squaredNorm() / double(eb.size())).epsilon(1e-9));
  CHECK(r.best_val < r.physical_val);
  CHECK(!r.network_dropped);
}

TEST_CASE("Small records train: the automatic schedule scales with the data", "[train][schedule]") {
  // 2,000 samples: 1,600 for training, an epoch of 7 batches of 256.
  const auto d = make_data<double>(2000);
  const Split sp = make_split(d.m.size(), SplitOptions{});
  TrainOptions<double> o;
  auto ff = start(d);
  const TrainResult r = train_pgnn(ff, d.m, d.u, sp, o);
  INFO(r.message);
  CHECK(r.eval_interval == 100);
  CHECK(r.min_iterations == 2000);
  CHECK(r.iterations > 2000);
  CHECK(r.best_iteration > 0);
  CHECK(!r.network_dropped);
  CHECK(r.best_val < 0.5 * r.physical_val);
  // Large records keep one epoch between evaluations.
  const detail::Schedule big = detail::training_schedule(50000, 256, 0, 0);
  CHECK(big.eval_interval == 196);
  CHECK(big.min_iterations == 2000);
  const detail::Schedule given = detail::training_schedule(2000, 256, 30, 7);
  CHECK(given.eval_interval == 30);
  CHECK(given.min_iterations == 7);
}

TEST_CASE("The optimiser's scaling uses the training samples only", "[train][split]") {
  // Changing u on the test samples must not change the trained model.
  const auto d = make_data<double>(3000);
  const Split sp = make_split(d.m.size(), SplitOptions{});
  auto d2 = d;
  for (Index k : sp.test) d2.u(k) *= 1000;
  TrainOptions<double> o;
  o.max_iterations = 300;
  o.keep_physical = false;
  auto a = start(d), b = start(d);
  train_pgnn(a, d.m, d.u, sp, o);
  train_pgnn(b, d2.m, d2.u, sp, o);
  CHECK((a.zeta == b.zeta));
  CHECK((a.net.params() == b.net.params()));
}

TEST_CASE("Minibatches hold distinct positions, also when they wrap into a new pass", "[train][batches]") {
  const Index N = 1000, B = 300;  // N % B != 0: every fourth batch wraps
  BatchSampler s(N, B, 11);
  std::vector<int> seen_in_pass(std::size_t(N), 0);
  Index drawn = 0;
  long pass = 0;
  for (int t = 0; t < 40; ++t) {
    const Index before = s.remaining();
    const std::vector<Index>& b = s.next();
    CHECK(s.remaining_before() == before);
    std::vector<Index> sorted = b;
    std::sort(sorted.begin(), sorted.end());
    CHECK(std::adjacent_find(sorted.begin(), sorted.end()) == sorted.end());
    for (Index k : b) {
      if (drawn == N) {  // a pass completed: every position exactly once
        for (int c : seen_in_pass) REQUIRE(c == 1);
        std::fill(seen_in_pass.begin(), seen_in_pass.end(), 0);
        drawn = 0;
        ++pass;
      }
      ++seen_in_pass[std::size_t(k)];
      ++drawn;
    }
  }
  CHECK(pass >= 10);
  CHECK_THROWS_WITH(BatchSampler(10, 11, 1), Catch::Contains("batch"));
}
