// Real-time feedforward: no heap allocation (counting global operator new and Eigen's
// EIGEN_RUNTIME_NO_MALLOC), streaming equals batch, reset reproduces, faults give the last valid
// output, the envelope flag and fade, saturation, lock-free parameter swap, float and double.
#define EIGEN_RUNTIME_NO_MALLOC
#include <atomic>
#include <cstdlib>
#include <new>
#include <thread>

#include <catch2/catch.hpp>

#include <pgnn/input/derivatives.hpp>
#include <pgnn/models/effect_registry.hpp>
#include <pgnn/models/roll_axis_model.hpp>
#include <pgnn/nn/random.hpp>
#include <pgnn/realtime/realtime_feedforward.hpp>

#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"  // the replaced pairs below do match
#endif

namespace {
std::atomic<long> g_news{0};
}
void* operator new(std::size_t n) {
  ++g_news;
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t n) {
  ++g_news;
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void* operator new(std::size_t n, std::align_val_t a) {
  ++g_news;
  if (void* p = std::aligned_alloc(std::size_t(a), (n + std::size_t(a) - 1) / std::size_t(a) * std::size_t(a))) return p;
  throw std::bad_alloc();
}
void operator delete(void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete(void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }
void operator delete(void* p) noexcept { std::free(p); }
// The nothrow forms too, so every allocation pairs malloc with free (AddressSanitizer checks it).
void* operator new(std::size_t n, const std::nothrow_t&) noexcept {
  ++g_news;
  return std::malloc(n ? n : 1);
}
void* operator new[](std::size_t n, const std::nothrow_t&) noexcept {
  ++g_news;
  return std::malloc(n ? n : 1);
}
void operator delete(void* p, const std::nothrow_t&) noexcept { std::free(p); }
void operator delete[](void* p, const std::nothrow_t&) noexcept { std::free(p); }

void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }

using namespace pgnn;

namespace {
template <class S>
PgnnFeedforward<RollAxisModel<S>> make_ff(bool with_effects = true) {
  PgnnFeedforward<RollAxisModel<S>> ff;
  ff.model.base.set_phi(S(0.3));
  if (with_effects) {
    Effect<S> h;
    h.kind = EffectKind::hysteresis;
    h.p = {S(0.05), S(0), S(0)};
    ff.model.add_effect(h);
    Effect<S> c;
    c.kind = EffectKind::one_sided_spring;
    c.p = {S(-0.5), S(-1), S(0)};
    ff.model.add_effect(c);
    // A stateful user effect (first-order lag of the velocity, time constant p[0] samples) runs on
    // the same real-time path.
    static const auto lag =
        EffectRegistry<S>{}.add({"velocity_lag",
                                 {"samples"},
                                 {"a"},
                                 [](S, S qd, S, const std::array<S, 3>& p, EffectState<S>& st, S* out) noexcept {
                                   st.x[0] += (qd - st.x[0]) / p[0];
                                   out[0] = st.x[0];
                                 },
                                 {}});
    ff.model.add_effect(make_user_effect(lag, {S(20), S(0), S(0)}));
  }
  ff.zeta.resize(ff.model.num_params());
  if (with_effects) ff.zeta << S(10), S(2), S(2.5), S(0.3), S(2.0), S(0.7), S(0.022), S(-0.013);
  else ff.zeta << S(10), S(2), S(2.5), S(0.022), S(-0.013);
  ff.net = Mlp<S>(4, {30, 30});
  ff.net.init_glorot(9);
  ff.standardizer.mean << S(0.1), S(0), S(0), S(0);
  ff.standardizer.scale << S(0.5), S(0.3), S(1.2), S(1);
  ff.sample_time = S(0.002);
  ff.envelope.lo[0] = S(-1);
  ff.envelope.hi[0] = S(1);
  ff.envelope.lo[1] = S(-0.5);
  ff.envelope.hi[1] = S(0.5);
  ff.envelope.lo[2] = S(-2);
  ff.envelope.hi[2] = S(2);
  return ff;
}
template <class S>
VectorX<S> reference(Index n, S /*Ts*/) {
  VectorX<S> q(n);
  // Starts and ends at rest, as the edge convention of the derivatives assumes.
  for (Index k = 0; k < n; ++k) q(k) = S(0.4) * (S(1) - std::cos(S(6.283185307179586) * S(k) / S(n - 1)));
  return q;
}
}  // namespace

TEMPLATE_TEST_CASE("Real-time evaluation never allocates", "[realtime][alloc]", double, float) {
  using S = TestType;
  auto ff = make_ff<S>();
  ff.zeta_physical = ff.zeta * S(0.9);  // the faded blend's second evaluation runs too
  RealtimeFeedforward<RollAxisModel<S>> rt(ff);
  RealtimeFeedforward2x30<RollAxisModel<S>> rtf(ff);
  const VectorX<S> q = reference<S>(2000, S(0.002));
  S sink = 0;
  const long before = g_news.load();
  Eigen::internal::set_is_malloc_allowed(false);
  for (Index k = 0; k < q.size(); ++k) {
    sink += rt.step_position(q(k));
    sink += rtf.step(q(k), S(0.1), S(0.2));
    sink += rt.step(std::numeric_limits<S>::quiet_NaN(), S(0), S(0));  // fault path too
    sink += rtf.step(S(1.5), S(0.1), S(0.2));                          // outside the envelope: faded
  }
  rt.reset();
  rtf.reset();
  Eigen::internal::set_is_malloc_allowed(true);
  CHECK(g_news.load() == before);
  CHECK(std::isfinite(double(sink)));
}

TEMPLATE_TEST_CASE("Streaming real-time output equals the batch feedforward", "[realtime][streaming]", double, float) {
  using S = TestType;
  const auto ff = make_ff<S>();
  const S Ts = ff.sample_time;
  const VectorX<S> q = reference<S>(1500, Ts);
  const Motion<S> m = central_differences(q, Ts);
  const auto batch = ff.evaluate(m);
  RealtimeOptions<S> unfaded;  // the whole network everywhere, as ff.evaluate
  unfaded.fade_outside_envelope = false;
  RealtimeFeedforward<RollAxisModel<S>> rt(ff, unfaded);
  RealtimeFeedforward2x30<RollAxisModel<S>> rtf(ff, unfaded);
  const double tol = std::is_same<S, double>::value ? 1e-11 : 2e-4;
  double worst = 0, worst_fixed = 0, fmax = 0;
  rt.step_position(q(0));
  for (Index k = 0; k < q.size(); ++k) {
    const S f = k + 1 < q.size() ? rt.step_position(q(k + 1)) : rt.step_position(q(k));
    worst = std::max(worst, std::abs(double(f - batch.f(k))));
    const S f2 = rtf.step(m.q(k), m.qd(k), m.qdd(k));
    worst_fixed = std::max(worst_fixed, std::abs(double(f2 - batch.f(k))));
    fmax = std::max(fmax, std::abs(double(batch.f(k))));
  }
  // Run with -s to print the measured differences (docs/realtime_and_loaders.md).
  INFO("max |streaming - batch| = " << worst << ", fixed-size: " << worst_fixed << " (max |f| = " << fmax << ")");
  CHECK(worst < tol);
  CHECK(worst_fixed < tol);
}

TEST_CASE("reset() reproduces the same outputs; faults hold the last valid output", "[realtime]") {
  const auto ff = make_ff<double>();
  RealtimeFeedforward<RollAxisModeld> rt(ff);
  const VectorX<double> q = reference<double>(500, 0.002);
  std::vector<double> a, b;
  for (Index k = 0; k < q.size(); ++k) a.push_back(rt.step_position(q(k)));
  rt.reset();
  for (Index k = 0; k < q.size(); ++k) b.push_back(rt.step_position(q(k)));
  CHECK(a == b);
  const double last = rt.status().f;
  const double nan = std::numeric_limits<double>::quiet_NaN(), inf = std::numeric_limits<double>::infinity();
  CHECK(rt.step(nan, 0, 0) == last);
  CHECK(rt.status().fault);
  CHECK(rt.step(0, inf, 0) == last);
  CHECK(rt.step(0, 0, 1e9) == last);  // exploding acceleration
  CHECK(rt.status().faults == 3);
  CHECK(rt.step_position(nan) == last);
  // A fault does not advance the state: the next valid sample continues as if it never came.
  RealtimeFeedforward<RollAxisModeld> clean(ff);
  for (Index k = 0; k < q.size(); ++k) clean.step_position(q(k));
  CHECK(rt.step(0.1, 0.2, 0.3) == clean.step(0.1, 0.2, 0.3));
  CHECK_FALSE(rt.status().fault);
}

TEST_CASE("Envelope flag, network fade-out and output saturation", "[realtime][envelope]") {
  const auto ff = make_ff<double>(false);
  RealtimeOptions<double> o;
  o.fade_outside_envelope = true;
  o.fade_time = 0.01;  // 5 samples at 2 ms
  RealtimeFeedforward<RollAxisModeld> rt(ff, o);
  rt.step(0.2, 0.1, 0.1);
  CHECK_FALSE(rt.status().outside_envelope);
  CHECK(rt.status().nn_weight == 1.0);
  for (int i = 0; i < 10; ++i) rt.step(1.5, 0.1, 0.1);  // q beyond the envelope
  CHECK(rt.status().outside_envelope);
  CHECK(rt.status().nn_weight == 0.0);
  CHECK(rt.status().f == Approx(rt.status().f_M));  // physical model only
  for (int i = 0; i < 10; ++i) rt.step(0.2, 0.1, 0.1);
  CHECK(rt.status().nn_weight == 1.0);
  RealtimeOptions<double> s;
  s.saturate = true;
  s.u_min = -1;
  s.u_max = 1;
  RealtimeFeedforward<RollAxisModeld> sat(ff, s);
  CHECK(sat.step(0, 0.4, 1.9) == 1.0);
  CHECK(sat.status().saturated);
}

TEMPLATE_TEST_CASE("By default the network fades outside the envelope, and a start outside it starts without the network",
                   "[realtime][envelope]", double, float) {
  using S = TestType;
  const auto ff = make_ff<S>(false);
  const RealtimeOptions<S> o;
  CHECK(o.fade_outside_envelope);
  CHECK(o.envelope_margin == FadeOptions<S>{}.envelope_margin);
  RealtimeFeedforward<RollAxisModel<S>> rt(ff);
  rt.step(S(1.5), S(0.1), S(0.1));  // q beyond the envelope from the first sample on
  CHECK(rt.status().outside_envelope);
  CHECK(rt.status().nn_weight == S(0));
  CHECK(rt.status().f == Approx(rt.status().f_M));
  const int ramp = int(std::ceil(double(o.fade_time / rt.sample_time()))) + 1;
  for (int i = 0; i < ramp; ++i) rt.step(S(0.2), S(0.1), S(0.1));
  CHECK(rt.status().nn_weight == S(1));
  rt.reset();
  rt.step(S(0.2), S(0.1), S(0.1));  // inside after reset: the whole network at once
  CHECK(rt.status().nn_weight == S(1));
  for (int i = 0; i < 3; ++i) rt.step(S(1.5), S(0.1), S(0.1));  // leaving it ramps down
  CHECK(rt.status().nn_weight > S(0));
  CHECK(rt.status().nn_weight < S(1));
}

TEMPLATE_TEST_CASE("Faded, the real-time output equals evaluate_faded: the physical fit where the network is out",
                   "[realtime][envelope]", double, float) {
  using S = TestType;
  auto ff = make_ff<S>();
  ff.zeta_physical = ff.zeta;
  ff.zeta_physical(0) *= S(0.8), ff.zeta_physical(1) += S(0.5);  // the trained zeta moved from the physical fit
  const S Ts = ff.sample_time;
  VectorX<S> q = reference<S>(1500, Ts);
  q *= S(2);  // up to 1.6: beyond the envelope's q in [-1, 1] in the middle of the move
  const Motion<S> m = central_differences(q, Ts);
  const VectorX<double> w = network_share(ff.envelope, m, double(Ts), FadeOptions<S>{});
  REQUIRE(w.minCoeff() == 0.0);
  REQUIRE(w.maxCoeff() == 1.0);
  const auto batch = ff.evaluate_faded(m, w);
  const VectorX<S> physical = ff.model.evaluate(m, ff.zeta_physical);
  const VectorX<S> trained = ff.evaluate(m).f;
  RealtimeFeedforward<RollAxisModel<S>> rt(ff);
  RealtimeFeedforward2x30<RollAxisModel<S>> rtf(ff);
  const double tol = std::is_same<S, double>::value ? 1e-11 : 2e-4;
  double worst = 0, worst_fixed = 0, out_gap = 0, in_gap = 0;
  for (Index k = 0; k < m.size(); ++k) {
    const S f = rt.step(m.q(k), m.qd(k), m.qdd(k));
    const S f2 = rtf.step(m.q(k), m.qd(k), m.qdd(k));
    CHECK(double(rt.status().nn_weight) == Approx(w(k)).margin(1e-5));
    worst = std::max(worst, std::abs(double(f - batch.f(k))));
    worst_fixed = std::max(worst_fixed, std::abs(double(f2 - batch.f(k))));
    if (w(k) == 0.0) out_gap = std::max(out_gap, std::abs(double(batch.f(k) - physical(k))));
    if (w(k) == 1.0) in_gap = std::max(in_gap, std::abs(double(batch.f(k) - trained(k))));
  }
  INFO("max |real-time - batch| = " << worst << ", fixed-size: " << worst_fixed);
  CHECK(worst < tol);
  CHECK(worst_fixed < tol);
  CHECK(out_gap < tol);  // faded out: the physical fit exactly, not f_M with the trained zeta
  CHECK(in_gap < tol);   // fully in: the trained PGNN
}

TEST_CASE("Parameters swap in from another thread without locks", "[realtime][publish]") {
  auto ff = make_ff<double>();
  RealtimeFeedforward<RollAxisModeld> rt(ff);
  const double f0 = rt.step(0.1, 0.1, 0.1);
  auto ff2 = ff;
  ff2.zeta(2) += 1.0;  // more viscous friction: f grows by qd = 0.1
  ff2.net.params() *= 0.5;
  REQUIRE(rt.publish(ff2));
  RealtimeFeedforward<RollAxisModeld> ref(ff2);
  ref.step(0.1, 0.1, 0.1);
  const double f1 = rt.step(0.1, 0.1, 0.1);
  CHECK(f1 != f0);
  CHECK(f1 == ref.step(0.1, 0.1, 0.1));
  auto bad = ff;
  bad.net = Mlpd(4, {10});
  CHECK_FALSE(rt.publish(bad));
  auto slow = ff2;
  slow.sample_time = 0.004;  // the differentiator and the fade run at the constructor's Ts
  CHECK_FALSE(rt.publish(slow));
  // Concurrent writer: the reader always sees one of the published parameter sets, whole.
  std::atomic<bool> stop{false};
  std::thread writer([&] {
    for (int i = 0; i < 2000 && !stop; ++i) rt.publish(i % 2 ? ff : ff2);
  });
  RealtimeFeedforward<RollAxisModeld> a(ff), b(ff2);
  const double fa = a.step(0.1, 0.1, 0.1), fb = b.step(0.1, 0.1, 0.1);
  bool ok = true;
  for (int i = 0; i < 20000; ++i) {
    rt.reset();
    const double f = rt.step(0.1, 0.1, 0.1);
    ok = ok && (f == fa || f == fb);
  }
  stop = true;
  writer.join();
  CHECK(ok);
}

TEMPLATE_TEST_CASE("publish() refuses a network of another architecture with the same parameter count", "[realtime][publish]",
                   double, float) {
  using S = TestType;
  const auto ff = make_ff<S>();
  auto wide = ff;
  wide.net = Mlp<S>(4, {185});  // 4*185 + 185 + 185 = 1110 parameters, as many as 4-30-30-1
  wide.net.init_glorot(3);
  REQUIRE(wide.net.num_params() == ff.net.num_params());
  RealtimeFeedforward<RollAxisModel<S>> rt(ff);
  RealtimeFeedforward2x30<RollAxisModel<S>> rtf(ff);
  const S f0 = rt.step(S(0.1), S(0.1), S(0.1)), f0f = rtf.step(S(0.1), S(0.1), S(0.1));
  CHECK_FALSE(rt.publish(wide));
  CHECK_FALSE(rtf.publish(wide));
  // Nothing changed: a fresh evaluator on the original model gives the same output.
  rt.reset();
  rtf.reset();
  CHECK(rt.step(S(0.1), S(0.1), S(0.1)) == f0);
  CHECK(rtf.step(S(0.1), S(0.1), S(0.1)) == f0f);
  CHECK(rt.publish(ff));
  CHECK(rtf.publish(ff));
}

TEST_CASE("The constructor refuses a sample time that is not positive and finite", "[realtime]") {
  auto ff = make_ff<double>(false);
  for (double Ts : {0.0, -0.002, std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity()}) {
    ff.sample_time = Ts;
    CHECK_THROWS_WITH(RealtimeFeedforward<RollAxisModeld>(ff), Catch::Contains("sample_time must be a positive finite number"));
  }
  ff.sample_time = 0.002;
  CHECK(RealtimeFeedforward<RollAxisModeld>(ff).sample_time() == 0.002);
}

namespace {
// make_ff without the built-in effects, plus a first-order lag of q (time constant p[0] samples):
// unlike a lag of qd, it moves when sample 0 (q != 0, at rest) is evaluated twice.
template <class S>
PgnnFeedforward<RollAxisModel<S>> make_lag_ff() {
  auto ff = make_ff<S>(false);
  static const auto lag = EffectRegistry<S>{}.add({"position_lag",
                                                   {"samples"},
                                                   {"a"},
                                                   [](S q, S, S, const std::array<S, 3>& p, EffectState<S>& st, S* out) noexcept {
                                                     st.x[0] += (q - st.x[0]) / p[0];
                                                     out[0] = st.x[0];
                                                   },
                                                   {}});
  ff.model.add_effect(make_user_effect(lag, {S(5), S(0), S(0)}));
  ff.zeta.conservativeResize(ff.model.num_params());
  ff.zeta(ff.zeta.size() - 1) = S(3);
  return ff;
}
template <class S>
VectorX<S> offset_reference(Index n) {
  VectorX<S> q = reference<S>(n, S(0.002));
  return q.array() + S(0.3);  // starts at rest away from 0
}
}  // namespace

TEMPLATE_TEST_CASE("step_position: one call per sample reproduces the batch output with a stateful effect",
                   "[realtime][streaming]", double, float) {
  using S = TestType;
  const auto ff = make_lag_ff<S>();
  const S Ts = ff.sample_time;
  const VectorX<S> q = offset_reference<S>(800);
  const auto batch = ff.evaluate(central_differences(q, Ts));
  RealtimeOptions<S> unfaded;  // the whole network everywhere, as ff.evaluate
  unfaded.fade_outside_envelope = false;
  RealtimeFeedforward<RollAxisModel<S>> rt(ff, unfaded);
  RealtimeFeedforward2x30<RollAxisModel<S>> rtf(ff, unfaded);
  // The first call: the physical model at rest at q(0), no network, on untouched effect states.
  auto st = ff.model.make_state();
  const S rest = ff.model.eval(q(0), S(0), S(0), ff.zeta.data(), st);
  CHECK(rt.step_position(q(0)) == rest);
  CHECK(rtf.step_position(q(0)) == rest);
  CHECK(rt.status().f_C == S(0));
  CHECK(rt.status().f_M == rest);
  CHECK_FALSE(rt.status().fault);
  double worst = 0;
  for (Index k = 0; k < q.size(); ++k) {
    const S next = k + 1 < q.size() ? q(k + 1) : q(k);  // the last sample is held after the end
    worst = std::max(worst, std::abs(double(rt.step_position(next) - batch.f(k))));
    worst = std::max(worst, std::abs(double(rtf.step_position(next) - batch.f(k))));
  }
  INFO("max |streaming - batch| = " << worst);
  CHECK(worst < (std::is_same<S, double>::value ? 1e-11 : 2e-4));
}

TEST_CASE("step_position: a rejected sample does not advance the differentiator", "[realtime][fault]") {
  const auto ff = make_lag_ff<double>();
  const VectorX<double> q = offset_reference<double>(300);
  RealtimeFeedforward<RollAxisModeld> rt(ff), clean(ff);
  std::vector<double> a, b;
  for (Index k = 0; k < q.size(); ++k) {
    if (k == 100 || k == 200) {
      // A jump (|qd| far beyond the limit) and a NaN: both rejected, holding the last output.
      const double last = rt.status().f;
      CHECK(rt.step_position(q(k) + 100.0) == last);
      CHECK(rt.status().fault);
      CHECK(rt.step_position(std::numeric_limits<double>::quiet_NaN()) == last);
    }
    a.push_back(rt.step_position(q(k)));
    CHECK_FALSE(rt.status().fault);
    b.push_back(clean.step_position(q(k)));
  }
  CHECK(rt.status().faults == 4);
  CHECK(a == b);
}
