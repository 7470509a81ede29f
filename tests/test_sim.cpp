// Tests of the C-arc roll-axis simulator: trajectories, plant, closed loop.
#include <Eigen/Dense>
#include <algorithm>
#include <catch2/catch.hpp>
#include <cmath>
#include <vector>

#include "pgnn/sim/closed_loop.hpp"
#include "pgnn/sim/roll_axis_plant.hpp"
#include "pgnn/sim/trajectory.hpp"

using namespace pgnn::sim;

namespace {

const Trajectory<double>& training() {
  static const Trajectory<double> tr = make_training_trajectory(1);
  return tr;
}
const Trajectory<double>& evaluation() {
  static const Trajectory<double> tr = make_evaluation_trajectory(1);
  return tr;
}

double max_abs(const std::vector<double>& v) {
  double m = 0;
  for (double x : v) m = std::max(m, std::abs(x));
  return m;
}

// Least-squares fit of u on the span of the paper's physical model (theta'', theta', cos, sin);
// returns the residual RMS.
double physical_residual_rms(const std::vector<double>& th, const std::vector<double>& w, const std::vector<double>& a,
                             const std::vector<double>& u) {
  const auto n = static_cast<Eigen::Index>(th.size());
  Eigen::MatrixXd X(n, 4);
  Eigen::VectorXd y(n);
  for (Eigen::Index k = 0; k < n; ++k) {
    const auto i = static_cast<std::size_t>(k);
    X(k, 0) = a[i];
    X(k, 1) = w[i];
    X(k, 2) = std::cos(th[i]);
    X(k, 3) = std::sin(th[i]);
    y(k) = u[i];
  }
  const Eigen::VectorXd p = X.colPivHouseholderQr().solve(y);
  return std::sqrt((X * p - y).squaredNorm() / static_cast<double>(n));
}

// A copy of tr's samples [begin, end).
Trajectory<double> slice(const Trajectory<double>& tr, std::size_t begin, std::size_t end) {
  Trajectory<double> s;
  s.Ts = tr.Ts;
  s.theta.assign(tr.theta.begin() + static_cast<long>(begin), tr.theta.begin() + static_cast<long>(end));
  s.dtheta.assign(tr.dtheta.begin() + static_cast<long>(begin), tr.dtheta.begin() + static_cast<long>(end));
  s.ddtheta.assign(tr.ddtheta.begin() + static_cast<long>(begin), tr.ddtheta.begin() + static_cast<long>(end));
  return s;
}

}  // namespace

TEST_CASE("single move reaches its target with the requested limits", "[sim][trajectory]") {
  const double v = deg2rad(15.0), a = deg2rad(30.0);
  const PointToPointProfile<double> big(0.0, 0.1, {{deg2rad(50.0), v, a, std::numeric_limits<double>::infinity(), 0.5}});
  const auto end = big.evaluate(big.duration());
  CHECK(end.theta == Approx(deg2rad(50.0)).margin(1e-12));
  CHECK(end.dtheta == 0.0);
  // Cruise case: duration = dwell0 + 2 V / A + D / V + dwell.
  CHECK(big.duration() == Approx(0.1 + 2 * v / a + deg2rad(50.0) / v + 0.5));
  const auto mid = big.evaluate(0.1 + (big.duration() - 0.6) / 2);
  CHECK(mid.dtheta == Approx(v));
  CHECK(mid.ddtheta == Approx(0.0).margin(1e-12));

  // A small move never reaches v_max; moving backwards flips the signs.
  const PointToPointProfile<double> small(deg2rad(10.0), 0.0, {{deg2rad(9.0), v, a, deg2rad(150.0), 0.2}});
  const auto s_end = small.evaluate(small.duration());
  CHECK(s_end.theta == Approx(deg2rad(9.0)).margin(1e-12));
  double vmin = 0;
  for (double t = 0; t < small.duration(); t += 1e-3) vmin = std::min(vmin, small.evaluate(t).dtheta);
  CHECK(vmin < 0);
  CHECK(-vmin < v);

  CHECK_THROWS_AS(PointToPointProfile<double>(0.0, 0.0, {{1.0, 0.0, a, 1.0, 0.0}}), pgnn::Error);
}

TEST_CASE("trajectory derivatives are consistent", "[sim][trajectory]") {
  for (const Trajectory<double>* tr : {&training(), &evaluation()}) {
    const double Ts = tr->Ts;
    double ev = 0, ea = 0, ea2 = 0;
    for (std::size_t k = 1; k + 1 < tr->size(); ++k) {
      ev = std::max(ev, std::abs((tr->theta[k + 1] - tr->theta[k - 1]) / (2 * Ts) - tr->dtheta[k]));
      ea = std::max(ea, std::abs((tr->dtheta[k + 1] - tr->dtheta[k - 1]) / (2 * Ts) - tr->ddtheta[k]));
      ea2 = std::max(ea2, std::abs((tr->theta[k + 1] - 2 * tr->theta[k] + tr->theta[k - 1]) / (Ts * Ts) - tr->ddtheta[k]));
    }
    // Central-difference truncation error ~ Ts^2/6 * jerk, jerk <= 150 deg/s^3.
    CHECK(ev < 1e-5);
    CHECK(ea < 1e-4);
    CHECK(ea2 < 1e-3);
  }
}

TEST_CASE("generated trajectories respect the limits and differ", "[sim][trajectory]") {
  const auto& tr = training();
  const auto& ev = evaluation();
  CHECK(tr.Ts == Approx(1.0 / 500));
  CHECK(tr.size() >= 30000);
  CHECK(tr.size() <= 60000);
  CHECK(ev.size() >= 10000);
  for (const Trajectory<double>* t : {&tr, &ev}) {
    const double vmax = rad2deg(max_abs(t->dtheta)), amax = rad2deg(max_abs(t->ddtheta));
    CHECK(rad2deg(max_abs(t->theta)) <= 60.0 + 1e-9);
    CHECK(vmax <= TrajectoryLimits::v_max_deg + 1e-9);
    CHECK(vmax >= 15.0);
    CHECK(amax <= TrajectoryLimits::a_max_deg + 1e-9);
    CHECK(amax >= 20.0);
    double jmax = 0;
    for (std::size_t k = 1; k < t->size(); ++k) jmax = std::max(jmax, std::abs(t->ddtheta[k] - t->ddtheta[k - 1]) / t->Ts);
    CHECK(rad2deg(jmax) <= TrajectoryLimits::j_max_deg * 1.01);
    CHECK(*std::min_element(t->dtheta.begin(), t->dtheta.end()) < -deg2rad(10.0));  // both directions
    CHECK(*std::max_element(t->dtheta.begin(), t->dtheta.end()) > deg2rad(10.0));
    CHECK(t->dtheta.front() == 0.0);
    CHECK(t->dtheta.back() == 0.0);
    const auto rest = std::count(t->dtheta.begin(), t->dtheta.end(), 0.0);
    CHECK(rest > static_cast<long>(t->size() / 10));  // dwells
  }
  CHECK(rad2deg(*std::min_element(tr.theta.begin(), tr.theta.end())) < -55.0);
  CHECK(rad2deg(*std::max_element(tr.theta.begin(), tr.theta.end())) > 55.0);
  // Different move sequences, and seeds matter.
  const std::size_t n = std::min(tr.size(), ev.size());
  double diff = 0;
  for (std::size_t k = 0; k < n; ++k) diff = std::max(diff, std::abs(tr.theta[k] - ev.theta[k]));
  CHECK(diff > deg2rad(10.0));
  const auto tr2 = make_training_trajectory(2);
  CHECK(tr2.theta != tr.theta);
  CHECK(make_training_trajectory(1).theta == tr.theta);
}

TEST_CASE("plant inverse and forward dynamics agree", "[sim][plant]") {
  const RollAxisPlant<double> plant;
  for (double th : {-1.0, -0.7, -0.3, 0.0, 0.5, 1.0})
    for (double w : {-0.3, -1e-3, 0.0, 2e-4, 0.2})
      for (double a : {-0.5, 0.0, 0.4}) {
        const double u = plant.inverse_dynamics(th, w, a);
        CHECK(plant.acceleration(th, w, u) == Approx(a).margin(1e-12));
      }
  // The cable only acts beyond its onset, and its moving mass grows for negative theta.
  CHECK(std::abs(plant.cable_input(deg2rad(0.0))) < 1e-6);
  CHECK(plant.cable_input(deg2rad(-60.0)) < -0.5);
  CHECK(plant.cable_inertia(deg2rad(-60.0)) > 10 * plant.cable_inertia(deg2rad(0.0)));
  // Friction is odd in velocity, higher under more roller load, with a Stribeck peak.
  CHECK(plant.friction(0.0, 0.1) == Approx(-plant.friction(0.0, -0.1)));
  CHECK(plant.friction(0.0, 0.1) > plant.friction(1.0, 0.1));
  CHECK(plant.friction(0.0, deg2rad(0.1)) > plant.friction(0.0, 0.1));
  CHECK(plant.parameters().describe().find("Stribeck") != std::string::npos);
  CHECK(plant.parameters().describe().find("cable") != std::string::npos);
}

TEST_CASE("RK4 sub-stepping converges at fourth order", "[sim][plant]") {
  // Open loop over 1 s of a move including the deceleration to rest, so friction's steep
  // reversal region is visited. The input is piecewise constant per sample (exact ZOH).
  const auto& tr = training();
  const std::size_t k0 = 2000, n = 500;  // t = 4..5 s: -17.5 deg/s down to rest
  auto run = [&](int substeps) {
    RollAxisParameters<double> p;
    p.substeps = substeps;
    RollAxisPlant<double> plant(p);
    plant.reset(tr.theta[k0], tr.dtheta[k0]);
    std::vector<double> th(n);
    for (std::size_t k = 0; k < n; ++k) {
      const std::size_t i = k0 + k;
      plant.step(plant.inverse_dynamics(tr.theta[i], tr.dtheta[i], tr.ddtheta[i]) + 0.3 * std::sin(0.02 * k), tr.Ts);
      th[k] = plant.state().theta;
    }
    return th;
  };
  const auto a = run(4), b = run(8), c = run(16);
  double dab = 0, dbc = 0;
  for (std::size_t k = 0; k < n; ++k) {
    dab = std::max(dab, std::abs(a[k] - b[k]));
    dbc = std::max(dbc, std::abs(b[k] - c[k]));
  }
  INFO("dab=" << dab << " dbc=" << dbc);
  REQUIRE(dbc > 0);
  CHECK(dab / dbc > 12.0);
  CHECK(dab / dbc < 22.0);
  CHECK(dbc < 1e-9);  // the default 10 sub-steps are far more accurate than the encoder
}

TEST_CASE("actuator saturation and encoder quantisation", "[sim][plant]") {
  RollAxisParameters<double> p;
  p.noise_std = 0;
  RollAxisPlant<double> plant(p);
  plant.reset(0.1);
  CHECK(plant.step(12.0, 0.002) == 5.0);
  CHECK(plant.step(-7.0, 0.002) == -5.0);
  CHECK(plant.step(1.25, 0.002) == 1.25);

  // Feedforward far beyond the limit: the applied input stays within +-5 V and hits it.
  const auto ev = slice(evaluation(), 0, 5000);
  auto loud = FunctionFeedforward{[](double, double w, double) { return w >= 0 ? 8.0 : -8.0; }};
  const auto rec = simulate(plant, ev, loud);
  CHECK(max_abs(rec.u) == 5.0);
  CHECK(max_abs(rec.u_ff) > 5.0);

  // Without noise, readings are whole counts within half a count of the truth.
  const double q = p.encoder_resolution;
  CHECK(rad2deg(q) == Approx(0.0119));
  const auto quiet = simulate_feedback_only(plant, ev);
  double worst_count = 0, worst_err = 0, smallest_step = 1;
  for (std::size_t k = 0; k < quiet.size(); ++k) {
    const double counts = quiet.theta_meas[k] / q;
    worst_count = std::max(worst_count, std::abs(counts - std::round(counts)));
    worst_err = std::max(worst_err, std::abs(quiet.theta_meas[k] - quiet.theta_true[k]));
    if (k > 0 && quiet.theta_meas[k] != quiet.theta_meas[k - 1])
      smallest_step = std::min(smallest_step, std::abs(quiet.theta_meas[k] - quiet.theta_meas[k - 1]));
  }
  CHECK(worst_count < 1e-6);
  CHECK(worst_err <= q / 2 * (1 + 1e-9));
  CHECK(smallest_step == Approx(q));
}

TEST_CASE("physical model leaves a residual of the paper's order", "[sim][plant]") {
  const RollAxisPlant<double> plant;
  const auto& tr = training();
  // Sanity: the rigid-body part alone lies in the regressor span.
  std::vector<double> u_rigid(tr.size()), u_true(tr.size());
  for (std::size_t k = 0; k < tr.size(); ++k) {
    u_rigid[k] = plant.rigid_body_input(tr.theta[k], tr.dtheta[k], tr.ddtheta[k]);
    u_true[k] = plant.inverse_dynamics(tr.theta[k], tr.dtheta[k], tr.ddtheta[k]);
  }
  CHECK(physical_residual_rms(tr.theta, tr.dtheta, tr.ddtheta, u_rigid) < 1e-9);
  // Noise-free inverse dynamics along the reference.
  const double r_id = physical_residual_rms(tr.theta, tr.dtheta, tr.ddtheta, u_true);
  // The closed-loop input as it would be logged (feedback only).
  const auto rec = simulate_feedback_only(plant, tr);
  const double r_cl = physical_residual_rms(tr.theta, tr.dtheta, tr.ddtheta, rec.u);
  INFO("inverse-dynamics residual " << r_id << " V, closed-loop residual " << r_cl << " V");
  CHECK(r_id > 0.1);
  CHECK(r_id < 0.6);
  CHECK(r_cl > 0.1);
  CHECK(r_cl < 0.6);
}

TEST_CASE("perfect feedforward beats feedback only by a large factor", "[sim][closed_loop]") {
  const RollAxisPlant<double> plant;
  for (const Trajectory<double>* tr : {&training(), &evaluation()}) {
    const auto fb = simulate_feedback_only(plant, *tr);
    auto perfect = FunctionFeedforward{[&plant](double th, double w, double a) { return plant.inverse_dynamics(th, w, a); }};
    const auto ff = simulate(plant, *tr, perfect);
    INFO("feedback only " << fb.error_rms_deg() << " deg, perfect feedforward " << ff.error_rms_deg() << " deg");
    CHECK(fb.error_rms_deg() > 0.1);
    CHECK(fb.error_rms_deg() < 0.5);
    CHECK(ff.error_rms_deg() * 10 < fb.error_rms_deg());
    for (std::size_t k = 0; k < ff.size(); ++k) REQUIRE(ff.u[k] == ff.u_ff[k] + ff.u_fb[k]);
  }
}

TEST_CASE("simulation is deterministic for a seed", "[sim][closed_loop]") {
  const RollAxisPlant<double> plant;
  const auto ev = slice(evaluation(), 0, 4000);
  SimulationOptions<double> opt;
  opt.seed = 42;
  const auto a = simulate_feedback_only(plant, ev, opt);
  const auto b = simulate_feedback_only(plant, ev, opt);
  CHECK(a.theta_meas == b.theta_meas);
  CHECK(a.u == b.u);
  CHECK(a.theta_true == b.theta_true);
  opt.seed = 43;
  const auto c = simulate_feedback_only(plant, ev, opt);
  CHECK(c.theta_meas != a.theta_meas);
  // The caller's plant is not advanced by simulate.
  CHECK(plant.state().theta == 0.0);
}

TEST_CASE("an external torque pulse shows up as a tracking error burst", "[sim][closed_loop]") {
  const RollAxisPlant<double> plant;
  const auto ev = slice(evaluation(), 0, 3000);
  auto perfect = FunctionFeedforward{[&plant](double th, double w, double a) { return plant.inverse_dynamics(th, w, a); }};
  SimulationOptions<double> opt;
  const auto clean = simulate(plant, ev, perfect, opt);
  opt.disturbances.push_back({4.0, 0.1, -3.0});
  const auto hit = simulate(plant, ev, perfect, opt);
  const std::size_t k0 = 2000, k1 = 2050;
  CHECK(hit.tau_ext[k0 + 25] == Approx(-3.0));
  CHECK(hit.error_rms(0, k0) == clean.error_rms(0, k0));
  CHECK(hit.error_rms(k0, k1 + 100) > 10 * clean.error_rms(k0, k1 + 100));

  // Feedforward only (no feedback) drifts away; feedback keeps it.
  SimulationOptions<double> open;
  open.feedback = false;
  const auto ol = simulate(plant, ev, NoFeedforward{}, open);
  CHECK(max_abs(ol.u_fb) == 0.0);
  CHECK(ol.error_rms() > 10 * clean.error_rms());
}

TEST_CASE("PD on the error: a perfectly tracked reference gives no feedback", "[sim][pd]") {
  PdGains<double> g;
  g.kp = 200;
  g.kd = 12;
  g.derivative_cutoff_hz = 6;
  PdGains<double> ge = g;
  ge.derivative_of_error = true;
  const double Ts = 0.002;
  PdController<double> pm(g, Ts), pe(ge, Ts);
  pm.reset(0.0);
  pe.reset(0.0);
  double max_m = 0, max_e = 0;
  for (int k = 0; k < 500; ++k) {  // constant acceleration 0.5 rad/s^2, measured exactly
    const double t = k * Ts, th = 0.25 * t * t, w = 0.5 * t;
    max_m = std::max(max_m, std::abs(pm.step(th, w, th)));
    max_e = std::max(max_e, std::abs(pe.step(th, w, th)));
  }
  CHECK(max_e == 0.0);
  // The filtered measured velocity lags by 1/(2 pi f_c): kd a / (2 pi f_c) ~ 0.16 V.
  CHECK(max_m == Approx(12 * 0.5 / (2 * 3.14159265358979 * 6)).epsilon(0.1));
  // An error step: proportional part at once, derivative kick filtered.
  PdController<double> ps(ge, Ts);
  ps.reset(0.0);
  CHECK(ps.step(0.0, 0.0, 0.0) == 0.0);
  const double alpha = 1 - std::exp(-2 * 3.14159265358979 * 6 * Ts);
  CHECK(ps.step(1e-3, 0.0, 0.0) == Approx(200 * 1e-3 + 12 * alpha * 1e-3 / Ts));
}

TEST_CASE("Exact inverse dynamics as feedforward tracks to the encoder's resolution with the PD on the error",
          "[sim][pd][closed-loop]") {
  const RollAxisPlant<double> plant{RollAxisParameters<double>{}};
  Trajectory<double> ref = make_evaluation_trajectory(2);
  ref.theta.resize(9000), ref.dtheta.resize(9000), ref.ddtheta.resize(9000);  // the sweep and the shots
  auto oracle = FunctionFeedforward{[&](double a, double b, double c) { return plant.inverse_dynamics(a, b, c); }};
  SimulationOptions<double> so;
  so.gains.kp = 200;
  so.gains.kd = 12;
  so.gains.derivative_cutoff_hz = 6;
  so.seed = 3;
  const double e_meas = simulate(plant, ref, oracle, so).error_rms_deg();
  so.gains.derivative_of_error = true;
  const double e_err = simulate(plant, ref, oracle, so).error_rms_deg();
  INFO("oracle tracking RMS: derivative of the measurement " << e_meas << " deg, of the error " << e_err << " deg");
  CHECK(e_err < 0.5 * 0.0119);  // quantisation alone: 0.0119 / sqrt(12) = 0.0034 deg
  CHECK(e_meas > 3 * e_err);    // the lag of the filtered measured velocity fights the feedforward
}
