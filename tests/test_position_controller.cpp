// The position-loop description: a hand-computed sequence, the roll-axis demo PD and the EMPS
// loops reproduced, the text form, and the simulation view of a hidden effect in closed loop.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include <Eigen/QR>

#include "pgnn/discovery/controller_view.hpp"
#include "pgnn/models/linear_axis_model.hpp"
#include "pgnn/sim/position_controller.hpp"

using namespace pgnn;
using sim::ControllerForm;
using sim::DerivativeOn;
using sim::PositionControllerSpec;

namespace {

template <class S>
S tol() {
  return std::is_same<S, float>::value ? S(1e-5) : S(1e-13);
}

std::string error_of(const std::string& spec) {
  try {
    sim::parse_position_controller(spec);
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEMPLATE_TEST_CASE("pid and cascade follow a hand-computed sequence", "[controller]", float, double) {
  using S = TestType;
  // Ts = 0.5, tf = Ts / ln 2, so the filter weight is exactly 1 - exp(-ln 2) = 1/2.
  PositionControllerSpec p;
  p.kp = 2;
  p.ki = 1;
  p.kd = 0.5;
  p.tf = 0.5 / std::log(2.0);
  p.on = DerivativeOn::error;
  const S qr[] = {1, 1, 2, 2}, qm[] = {0, 0.5, 1, 2};
  // e = 1, .5, 1, 0; I = .5, .75, 1.25, 1.25; diff(e) = 0, -1, 1, -2; D = 0, -.5, .25, -.875.
  const S expect[] = {2.5, 1.5, 3.375, 0.8125};
  sim::PositionController<S> c(p, S(0.5));
  for (int run = 0; run < 2; ++run) {  // reset() gives the same sequence again
    for (int k = 0; k < 4; ++k) CHECK(c.step(qr[k], S(0), qm[k]) == Approx(expect[k]).epsilon(tol<S>()));
    c.reset();
  }
  // umax = 3: at k = 2 the output would exceed the limit and e > 0 pushes further, so I holds at
  // .75: u = 2 + .75 + .125 = 2.875; then k = 3: u = 0 + .75 - .4375. A feedforward adds first.
  p.umax = 3;
  sim::PositionController<S> s(p, S(0.5));
  const S expect_sat[] = {2.5, 1.5, 2.875, 0.3125};
  for (int k = 0; k < 4; ++k) CHECK(s.step(qr[k], S(0), qm[k]) == Approx(expect_sat[k]).epsilon(tol<S>()));
  s.reset();
  CHECK(s.step(qr[0], S(0), qm[0], S(1)) == Approx(3).epsilon(tol<S>()));  // 2.5 + 1 clamped at 3

  // Cascade kp = 2, kv = 3, ti = 1, tf = 0: w = 0, 1, 1; ev = 2, 0, 1; I = 1, 1, 1.5;
  // u = 3 (ev + I) = 9, 3, 7.5.
  PositionControllerSpec q;
  q.form = ControllerForm::cascade;
  q.kp = 2;
  q.kv = 3;
  q.ti = 1;
  sim::PositionController<S> cc(q, S(0.5));
  const S expect_c[] = {9, 3, 7.5};
  for (int k = 0; k < 3; ++k) CHECK(cc.step(qr[k], S(0), qm[k]) == Approx(expect_c[k]).epsilon(tol<S>()));
}

TEMPLATE_TEST_CASE("pid reproduces the roll-axis demo PD in both derivative forms", "[controller]", float, double) {
  using S = TestType;
  const S Ts = S(0.002);
  for (bool of_error : {false, true}) {
    sim::PdGains<S> g;  // the demo defaults: kp 600, kd 30, 15 Hz
    g.derivative_of_error = of_error;
    PositionControllerSpec p;
    p.kp = double(g.kp);
    p.kd = double(g.kd);
    p.tf = 1.0 / (2 * 3.14159265358979323846 * double(g.derivative_cutoff_hz));
    p.on = of_error ? DerivativeOn::error : DerivativeOn::velocity;
    sim::PdController<S> demo(g, Ts);
    sim::PositionController<S> mine(p, Ts);
    demo.reset(S(0.01));  // q_meas(0): the demo loop resets on its first measurement
    S worst = 0;
    for (int k = 0; k < 2000; ++k) {
      const S t = S(k) * Ts, qr = std::sin(t), qdr = std::cos(t);
      const S qm = qr + S(0.01) * std::cos(S(7) * t) + S(0.002) * std::sin(S(53) * t);  // tracking error
      const S a = demo.step(qr, qdr, qm), b = mine.step(qr, qdr, qm);
      worst = std::max(worst, std::abs(a - b) / (S(1) + std::abs(a)));
    }
    CHECK(worst < (std::is_same<S, float>::value ? S(1e-4) : S(1e-11)));
  }
}

TEST_CASE("the loop adapter reproduces the roll-axis and EMPS loop controllers", "[controller]") {
  const double Ts = 0.001;
  const Index n = 3000;
  Motion<double> ref;
  ref.q.resize(n);
  ref.qd.resize(n);
  ref.qdd.resize(n);
  VectorX<double> qm(n);
  for (Index k = 0; k < n; ++k) {
    const double t = double(k) * Ts;
    ref.q(k) = 0.1 * std::sin(2 * t);
    ref.qd(k) = 0.2 * std::cos(2 * t);
    ref.qdd(k) = -0.4 * std::sin(2 * t);
    qm(k) = ref.q(k) + 1e-3 + 2e-3 * std::sin(11 * t) + 1e-6 * std::round(std::sin(97 * t) * 3);
  }
  auto compare = [&](const discovery::LoopController<double>& a, const discovery::LoopController<double>& b) {
    double worst = 0, peak = 0;
    for (Index k = 0; k < n; ++k) {
      const double ua = a(k, qm(k)), ub = b(k, qm(k));
      worst = std::max(worst, std::abs(ua - ub));
      peak = std::max(peak, std::abs(ua));
    }
    CHECK(peak > 0);
    return worst / peak;
  };

  SECTION("roll-axis demo PD, saturated") {
    sim::Trajectory<double> tr;
    tr.Ts = Ts;
    for (Index k = 0; k < n; ++k) {
      tr.theta.push_back(ref.q(k));
      tr.dtheta.push_back(ref.qd(k));
      tr.ddtheta.push_back(ref.qdd(k));
    }
    sim::PdGains<double> g;
    const double umax = 0.8;
    PositionControllerSpec p = sim::parse_position_controller("pid:kp=600,kd=30,on=velocity,umax=0.8");
    p.tf = 1.0 / (2 * 3.14159265358979323846 * g.derivative_cutoff_hz);
    CHECK(compare(discovery::roll_axis_controller<double>(tr, g, umax), discovery::position_controller_loop(p, ref, Ts)) < 1e-12);
  }
  SECTION("EMPS cascade and parallel") {
    discovery::EmpsController e;
    e.u_max = 50.0;  // above the first-sample output, so a kick there is not hidden by the limit
    PositionControllerSpec c;
    c.form = ControllerForm::cascade;
    c.kp = e.kp;
    c.kv = e.kv * e.gtau;
    c.umax = e.u_max * e.gtau;
    CHECK(compare(discovery::emps_controller<double>(ref.q, Ts, e), discovery::position_controller_loop(c, ref, Ts)) < 1e-13);
    e.cascade = false;
    PositionControllerSpec p;
    p.kp = e.kp * e.gtau;
    p.kd = e.kv * e.gtau;
    p.on = DerivativeOn::measurement;
    p.umax = e.u_max * e.gtau;
    CHECK(compare(discovery::emps_controller<double>(ref.q, Ts, e), discovery::position_controller_loop(p, ref, Ts)) < 1e-13);
  }
}

TEST_CASE("the loop adapter restarts at k = 0 and at record seams, and adds the feedforward", "[controller]") {
  const auto spec = sim::parse_position_controller("pid:kp=5,ki=2,kd=1,tf=0.01,on=error");
  Motion<double> a;
  a.q = VectorX<double>::LinSpaced(4, 0.0, 0.3);
  a.qd = VectorX<double>::Constant(4, 0.1);
  a.qdd = VectorX<double>::Zero(4);
  const Motion<double> two = concatenate<double>({a, a});
  const VectorX<double> ff = discovery::feedforward_on_reference(two, [](double q, double qd, double) { return 10 * q + qd; });
  REQUIRE(ff.size() == 8);
  CHECK(ff(3) == Approx(10 * 0.3 + 0.1));
  auto loop = discovery::position_controller_loop(spec, two, 0.01, ff);
  sim::PositionController<double> fresh(spec, 0.01);
  const double qm[] = {0.05, 0.02, 0.4, 0.1};
  std::vector<double> first;
  for (Index k = 0; k < 8; ++k) first.push_back(loop(k, qm[k % 4]));
  for (Index k = 0; k < 4; ++k) {
    const double expect = fresh.step(a.q(k), a.qd(k), qm[k], ff(k));
    CHECK(first[std::size_t(k)] == Approx(expect).epsilon(1e-14));
    CHECK(first[std::size_t(k + 4)] == Approx(expect).epsilon(1e-14));  // the second record starts afresh
  }
  for (Index k = 0; k < 8; ++k) CHECK(loop(k, qm[k % 4]) == first[std::size_t(k)]);  // a second run too
  CHECK_THROWS_WITH(discovery::position_controller_loop(spec, two, 0.01, VectorX<double>(3)),
                    Catch::Contains("feedforward has 3 samples"));
}

TEST_CASE("with_position_scale: the same loop on positions in another unit gives the same output", "[controller]") {
  // Gains per degree (or mm) on a log in degrees; the model runs in rad (or m).
  for (const char* text : {"pid:kp=200,ki=30,kd=12,tf=0.002,on=error,umax=5", "pid:kp=200,ki=30,kd=12,tf=0,on=measurement",
                           "pid:kp=600,kd=30,on=velocity", "cascade:kp=160,kv=85,ti=0.05,tf=0.001,umax=4"}) {
    for (const double scale : {3.14159265358979323846 / 180, 1e-3}) {
      INFO(text << " scale " << scale);
      const PositionControllerSpec in_log = sim::parse_position_controller(text);
      sim::PositionController<double> log_units(in_log, 1e-3), model_units(sim::with_position_scale(in_log, scale), 1e-3);
      double worst = 0, largest = 0;
      for (int k = 0; k < 400; ++k) {
        const double t = 1e-3 * k, qr = 10 * std::sin(3 * t), qdr = 30 * std::cos(3 * t), qm = qr - 0.2 * std::sin(17 * t);
        const double u = log_units.step(qr, qdr, qm, 0.1), v = model_units.step(qr * scale, qdr * scale, qm * scale, 0.1);
        worst = std::max(worst, std::abs(u - v));
        largest = std::max(largest, std::abs(u));
      }
      CHECK(largest > 0.5);
      CHECK(worst <= 1e-9 * largest);
    }
  }
  CHECK_THROWS_WITH(sim::with_position_scale({}, 0.0), Catch::Contains("scale must be finite and > 0"));
}

TEST_CASE("controller text form: round trip and errors that name the field", "[controller]") {
  for (const std::string text :
       {"pid:kp=200,ki=0,kd=12,tf=0.0265,on=error", "pid:kp=1000000,ki=3.5,kd=0.1,tf=0,on=measurement,umax=10",
        "pid:kp=600,ki=0,kd=30,tf=0.01061032953945969,on=velocity", "cascade:kp=160.18,kv=8557.26,ti=0.05,tf=0.001",
        "cascade:kp=1,kv=2,ti=0,tf=0,umax=0.5"}) {
    const auto s = sim::parse_position_controller(text);
    CHECK(sim::describe(s) == text);
    CHECK(sim::parse_position_controller(sim::describe(s)) == s);
  }
  const auto d = sim::parse_position_controller("pid:kd=12,kp=200");  // order free, defaults filled in
  CHECK(sim::describe(d) == "pid:kp=200,ki=0,kd=12,tf=0,on=error");
  CHECK(sim::parse_position_controller("pid:kp=1e6,kd=-2.5e-3").kp == 1e6);
  CHECK(sim::describe(sim::parse_position_controller("pid:kp=1e6,kd=-2.5e-3")) == "pid:kp=1000000,ki=0,kd=-0.0025,tf=0,on=error");
  const auto c = sim::parse_position_controller("cascade:kv=3,kp=2");
  CHECK(c.form == ControllerForm::cascade);
  CHECK(sim::describe(c) == "cascade:kp=2,kv=3,ti=0,tf=0");

  CHECK_THAT(error_of("pd:kp=1"), Catch::Contains("unknown form 'pd'") && Catch::Contains("pid:... or cascade:..."));
  CHECK_THAT(error_of("pid:kp=1,kv=2"),
             Catch::Contains("unknown key 'kv' at character 10 for pid") && Catch::Contains("kp, ki, kd, tf, on, umax"));
  CHECK_THAT(error_of("cascade:kp=1,kd=2"), Catch::Contains("unknown key 'kd'") && Catch::Contains("kp, kv, ti, tf, umax"));
  CHECK_THAT(error_of("pid:kd=1"), Catch::Contains("missing key 'kp'"));
  CHECK_THAT(error_of("cascade:kp=1"), Catch::Contains("missing key 'kv'"));
  CHECK_THAT(error_of("pid:kp=1x"), Catch::Contains("key 'kp' at character 5: expected a finite number, got '1x'"));
  CHECK_THAT(error_of("pid:kp="), Catch::Contains("key 'kp'") && Catch::Contains("got ''"));
  CHECK_THAT(error_of("pid:kp=nan"), Catch::Contains("expected a finite number"));
  CHECK_THAT(error_of("pid:kp=1,tf=-1"), Catch::Contains("key 'tf'") && Catch::Contains(">= 0"));
  CHECK_THAT(error_of("pid:kp=1,umax=0"), Catch::Contains("key 'umax'") && Catch::Contains("> 0"));
  CHECK_THAT(error_of("pid:kp=1,on=rate"),
             Catch::Contains("key 'on'") && Catch::Contains("error, measurement or velocity, got 'rate'"));
  CHECK_THAT(error_of("pid:kp=1,kp=2"), Catch::Contains("key 'kp' given twice"));
  CHECK_THAT(error_of("pid:kp"), Catch::Contains("expected KEY=VALUE at character 5, got 'kp'"));
  CHECK_THAT(error_of("pid:kp=1"), Catch::Equals(""));
}

// The simulation view of a hidden effect: a linear axis with Coulomb friction, logged in closed
// loop under a PID with a mass-and-damper feedforward. The nominal model (no Coulomb) simulated in
// the same loop misses the measured position; adding the Coulomb effect with its least-squares
// amplitude closes the gap, adding a wrong effect (an offset, a position ripple) does not.
TEST_CASE("in the logged loop, the correct effect closes the simulation gap and a wrong one does not", "[controller]") {
  using Model = AugmentedModel<LinearAxisModeld>;
  const double Ts = 1e-3, res = 1e-6;  // 1 kHz, 1 um encoder
  const Index n = 4000;
  LinearAxisModeld base;
  base.v_eps = 5e-3;
  const Model nominal(base);
  VectorX<double> z_true(4), z_nom(4);
  z_true << 2.0, 5.0, 3.0, 0.0;  // M [kg], Fv [N s/m], Fc [N], offset [N]
  z_nom << 2.0, 5.0, 0.0, 0.0;
  Motion<double> ref;
  ref.q.resize(n);
  ref.qd.resize(n);
  ref.qdd.resize(n);
  for (Index k = 0; k < n; ++k) {
    const double w = 2 * 3.14159265358979323846 * 0.5, t = double(k) * Ts;
    ref.q(k) = 0.1 * std::sin(w * t);
    ref.qd(k) = 0.1 * w * std::cos(w * t);
    ref.qdd(k) = -0.1 * w * w * std::sin(w * t);
  }
  const auto spec = sim::parse_position_controller("pid:kp=2000,ki=0,kd=100,tf=0.002,on=error,umax=200");
  const VectorX<double> ff =
      discovery::feedforward_on_reference(ref, [](double, double qd, double qdd) { return 2.0 * qdd + 5.0 * qd; });
  const auto loop = discovery::position_controller_loop(spec, ref, Ts, ff);
  auto encoder = [&](Index k, double q) { return loop(k, std::round(q / res) * res); };

  // The log: the true axis in the loop, the position through the encoder, the applied force.
  const auto truth = discovery::simulate_model_loop(nominal, z_true, n, Ts, 0.0, ref.qd(0), encoder, 4);
  VectorX<double> q_meas(n);
  for (Index k = 0; k < n; ++k) q_meas(k) = std::round(truth.q(k) / res) * res;

  // Least-squares amplitude of an effect on the nominal model's force residual; the gap is the RMS
  // of the model's simulated position against the measured one, in the same loop.
  Motion<double> m;
  m.q = truth.q.head(n - 1);
  m.qd = truth.qd.head(n - 1);
  m.qdd = (truth.qd.tail(n - 1) - truth.qd.head(n - 1)) / Ts;  // mean acceleration under each held force
  const VectorX<double> resid = truth.force.head(n - 1) - nominal.evaluate(m, z_nom);
  auto gap_with = [&](const Effect<double>* eff) {
    Model md = nominal;
    VectorX<double> z = z_nom;
    if (eff) {
      md.add_effect(*eff);
      MatrixX<double> A(n - 1, eff->columns());
      EffectState<double> st;
      double col[kMaxEffectColumns];
      for (Index k = 0; k < n - 1; ++k) {
        eff->eval(m.q(k), m.qd(k), m.qdd(k), st, col);
        for (int j = 0; j < eff->columns(); ++j) A(k, j) = col[j];
      }
      const VectorX<double> amp = A.colPivHouseholderQr().solve(resid);
      z.conservativeResize(4 + amp.size());
      z.tail(amp.size()) = amp;
    }
    const auto s = discovery::simulate_model_loop(md, z, n, Ts, 0.0, ref.qd(0), encoder, 4);
    return std::sqrt((s.q - q_meas).squaredNorm() / double(n));
  };
  Effect<double> coulomb, offset, ripple;
  coulomb.kind = EffectKind::coulomb_friction;
  coulomb.p[0] = base.v_eps;
  offset.kind = EffectKind::offset;
  ripple.kind = EffectKind::position_ripple;
  ripple.p[0] = 0.037;
  const double none = gap_with(nullptr), right = gap_with(&coulomb), wrong_offset = gap_with(&offset),
               wrong_ripple = gap_with(&ripple);
  INFO("gap none " << none << " coulomb " << right << " offset " << wrong_offset << " ripple " << wrong_ripple);
  CHECK(none > 100 * res);           // the hidden friction shows as a clear gap
  CHECK(right < 0.05 * none);        // the correct effect closes it
  CHECK(wrong_offset > 0.9 * none);  // wrong effects do not
  CHECK(wrong_ripple > 0.9 * none);
}
