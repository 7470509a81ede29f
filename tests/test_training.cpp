// Training behaviour: determinism (same seed, same bits), divergence handling, interruption,
// early stopping and the restored best parameters, the tangent OP subspace, float training,
// the split, input validation, and the cached OP estimator against the exact OP term.
#include <catch2/catch.hpp>

#include <pgnn/io/model_file.hpp>
#include <pgnn/metrics.hpp>
#include <pgnn/models/roll_axis_model.hpp>
#include <pgnn/nn/random.hpp>
#include <pgnn/train/trainer.hpp>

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
  INFO(r.stop_reason);
  CHECK(r.stop_reason.rfind("diverged", 0) == 0);
  CHECK(r.stop_reason.find("learning rate") != std::string::npos);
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
  o.patience = 5;
  auto ff = start(d);
  std::vector<ProgressInfo> seen;
  const TrainResult r = train_pgnn(ff, d.m, d.u, sp, o, [&](const ProgressInfo& p) {
    seen.push_back(p);
    return true;
  });
  REQUIRE(r.stop_reason == "early_stop");
  REQUIRE(seen.size() >= 6);
  // Stopped exactly `patience` evaluations after the best one.
  CHECK(seen.back().iteration - r.best_iteration == 5 * 20);
  double best = 1e300;
  for (const auto& p : seen) best = std::min(best, p.val_loss);
  CHECK(r.best_val == best);
  // The restored model reproduces the best validation loss.
  const auto out = ff.evaluate(d.m);
  const VectorX<double> e = gather<double>(d.u - out.f, sp.validation);
  CHECK(e.squaredNorm() / double(e.size()) == Approx(best).epsilon(1e-9));
  CHECK(seen.front().elapsed_s >= 0);
  auto ff2 = start(d);
  int calls = 0;
  const TrainResult r2 = train_pgnn(ff2, d.m, d.u, sp, o, [&](const ProgressInfo&) { return ++calls < 3; });
  CHECK(r2.stop_reason == "interrupted");
  CHECK(r2.iterations == 3 * 20);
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
    const auto before = rms(gather<S>(d.u - ff.evaluate(d.m).f, sp.test));
    const TrainResult r = train_pgnn(ff, d.m, d.u, sp, o);
    const auto after = rms(gather<S>(d.u - ff.evaluate(d.m).f, sp.test));
    INFO("subspace " << op_subspace_name(sub) << ": test RMS " << before << " -> " << after << ", OP rank " << r.op_rank);
    CHECK(after < before / 3);
    CHECK(r.op_rank == (sub == OpSubspace::regressor ? 3 : 4));
  }
}

TEST_CASE("The free direction of the roll axis does not drift during training", "[train][identifiability]") {
  const auto d = make_data<double>(4000);
  const Split sp = make_split(d.m.size(), SplitOptions{});
  TrainOptions<double> o;
  o.lambda = 0;
  o.max_iterations = 1500;
  auto ff = start(d);
  train_pgnn(ff, d.m, d.u, sp, o);
  // Along the free direction m -> m (1+t), [y, z] -> [y, z] / (1+t), m y and m z are unchanged;
  // the projected steps keep m near its start instead of wandering along it.
  CHECK(std::abs(ff.zeta(0) - d.zeta(0)) < 0.05 * d.zeta(0));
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
  o.patience = 1;  // without a warm-up this stops at the first evaluation without improvement
  o.max_iterations = 3000;
  auto a = start(d);
  const TrainResult ra = train_pgnn(a, d.m, d.u, sp, o);
  REQUIRE(ra.stop_reason == "early_stop");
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
  if (rb.stop_reason == "early_stop") {
    CHECK(rb.iterations - std::max(rb.best_iteration, 1000L) <= 20);
  }
  CHECK(rb.best_val <= ra.best_val);
  o.min_iterations = -1;
  auto c = start(d);
  CHECK_THROWS_WITH(train_pgnn(c, d.m, d.u, sp, o), Catch::Contains("min_iterations"));
}

// The cached OP estimator's default stale correction follows the exact OP term (recomputed over all
// N samples each step): after training the part of f_C inside span(U1) agrees within 1.5x (seen:
// 0.93-1.09x over seeds 1-4). The former default (the plain cache, refreshed at every validation)
// gave 0.27x and 1.6x for these seeds.
TEST_CASE("The cached OP estimator ends with as much of f_C inside span(U1) as the exact OP term", "[train][op]") {
  const auto d = make_data<double>(6000);
  const Split sp = make_split(d.m.size(), SplitOptions{});
  const auto basis = [&] {
    AugmentedModel<RollAxisModeld> model;
    const Motion<double> mt{gather(d.m.q, sp.train), gather(d.m.qd, sp.train), gather(d.m.qdd, sp.train)};
    return OpBasis<double>::from_columns(model.regressor(mt, d.zeta.tail(2)));
  }();
  auto inside = [&](bool exact, std::uint64_t seed) {
    TrainOptions<double> o;
    o.seed = seed;
    o.max_iterations = 3000;
    o.op_exact = exact;
    auto ff = start(d);
    train_pgnn(ff, d.m, d.u, sp, o);
    return double(basis.fraction_inside(gather<double>(ff.evaluate(d.m).f_C, sp.train)));
  };
  for (std::uint64_t seed : {1, 4}) {
    const double ex = inside(true, seed), cached = inside(false, seed);
    INFO("seed " << seed << ": ||P_U1 f_C|| / ||f_C|| exact " << ex << ", cached " << cached);
    CHECK(cached < 1.5 * ex);
    CHECK(cached > ex / 1.5);
  }
}
