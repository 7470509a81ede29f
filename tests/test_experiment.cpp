// Fast test of the roll-axis experiment pipeline (examples/common/roll_axis_experiment.hpp) on a
// shortened training trajectory and one seed: data set by feedback + ILC, physical fit, PGNN-OP,
// closed loop and the anomaly monitor; plus the plotting path's CSV and script output, and the pieces of the
// hyper-parameter selection (selection trajectory, seeds, choice rule).
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "../examples/common/plot.hpp"
#include "../examples/common/roll_axis_experiment.hpp"

using namespace pgnn;
using namespace pgnn::experiment;

namespace {

struct Pipeline {
  Config cfg;
  DataSet ds;
  Fitted fit;
  Trained op;
};

// ~40 s of the training trajectory (both ends of the range and several small moves).
const Pipeline& pipeline() {
  static const Pipeline p = [] {
    Pipeline q;
    q.cfg.ilc_iterations = 3;
    q.cfg.train.max_iterations = 4000;
    const Plant plant(q.cfg.plant);
    q.ds = make_dataset(plant, truncate(sim::make_training_trajectory(1), 20000), q.cfg, 1);
    q.fit = fit_physical_model(q.ds, q.cfg);
    q.op = train_variant(q.ds, q.fit, q.cfg, Variant{"pgnn_op", 0.1, OpSubspace::regressor, false}, 1);
    return q;
  }();
  return p;
}

}  // namespace

TEST_CASE("ILC refines the feedback data set", "[experiment]") {
  const Pipeline& p = pipeline();
  REQUIRE(p.ds.trial_rms_deg.size() == 4);
  INFO("tracking RMS per trial: " << p.ds.trial_rms_deg[0] << " ... " << p.ds.trial_rms_deg.back());
  CHECK(p.ds.trial_rms_deg[0] > 0.2);                             // feedback only: tenths of a degree
  CHECK(p.ds.trial_rms_deg.back() < p.ds.trial_rms_deg[0] / 10);  // ILC: at least 10x better
  CHECK(p.ds.u.size() == Index(p.ds.ref.size()));
  CHECK(p.ds.u.cwiseAbs().maxCoeff() <= p.cfg.plant.u_max);
}

TEST_CASE("physical-model residual is of the paper's order and PGNN-OP cuts it", "[experiment]") {
  const Pipeline& p = pipeline();
  const double phys = p.fit.physical.residual.eps.rms, op = p.op.residual.eps.rms;
  INFO("test RMS residual: physical " << phys << " V, PGNN-OP " << op << " V; RMS(f_C) " << p.op.residual.rms_fc << ", inside "
                                      << p.op.residual.inside);
  CHECK(phys > 0.12);  // 0.15 V on this 40 s excerpt, 0.26 V on the whole trajectory
  CHECK(phys < 0.6);
  CHECK(op < 0.85 * phys);  // the excerpt's test split is standstill-heavy, where no f(T) helps much
  CHECK(p.op.residual.moving.rms < p.fit.physical.residual.moving.rms / 1.5);
  CHECK(p.op.residual.inside < 0.15);  // the network stays out of span(X_zn0)
  CHECK(p.fit.physical.residual.rms_fc == 0.0);
  // The physical fit is close to the simulator's rigid body in the identifiable combinations.
  const auto truth = Base::combinations(true_zeta(p.cfg));
  CHECK(p.fit.physical.combinations[0].second == Approx(truth[0].second).epsilon(0.25));  // M
  CHECK(p.fit.physical.combinations[2].second == Approx(truth[2].second).epsilon(0.25));  // m y
}

TEST_CASE("PGNN-OP feedforward tracks better and the anomaly monitor flags a collision", "[experiment]") {
  const Pipeline& p = pipeline();
  const Plant plant(p.cfg.plant);
  const Trajectory ref = truncate(sim::make_evaluation_trajectory(2), 9000);  // 18 s: the sweep
  const Record ph = run_closed_loop(plant, ref, &p.fit.physical.ff, p.cfg, 11);
  const Record op = run_closed_loop(plant, ref, &p.op.ff, p.cfg, 11);
  const double eph = tracking_norms_deg(ph).rms, eop = tracking_norms_deg(op).rms;
  INFO("tracking RMS: physical " << eph << " deg, PGNN-OP " << eop << " deg");
  CHECK(eop < eph / 2);

  Config c = p.cfg;
  c.collision_amplitude = 0.8;
  const sim::TorquePulse<double> pulse = make_collision(ref, c);
  REQUIRE(pulse.t_start > 0);
  REQUIRE(pulse.t_start + pulse.duration < ref.duration());
  const Record hit = run_closed_loop(plant, ref, &p.op.ff, c, 12, {pulse});
  const Record calm = run_closed_loop(plant, ref, &p.op.ff, c, 13);
  const MonitorResult m = evaluate_monitor(op, hit, calm, pulse, c, ref.Ts);
  INFO("threshold " << m.threshold << " V, peak during collision " << m.peak_during << " V, false alarms " << m.false_alarms
                    << ", delay " << m.delay_s << " s");
  CHECK(m.detected);
  CHECK(m.delay_s >= 0);
  CHECK(m.delay_s < 0.3);  // within the collision window
  CHECK(m.false_alarms <= 1);
  const MonitorResult none = evaluate_monitor(op, calm, calm, pulse, c, ref.Ts);  // no collision in the run
  CHECK_FALSE(none.detected);
}

TEST_CASE("alarm events merge within the hold-off", "[experiment][monitor]") {
  Record r;
  r.u_fb = {0, 2, 2, 0, 0, 2, 0, 0, 0, 0, 0, 0, 2};
  long samples = 0;
  const auto ev = alarm_events(r, 1.0, 0, r.u_fb.size(), 0.006, 0.002, &samples);  // hold-off 3 samples
  CHECK(samples == 4);
  REQUIRE(ev.size() == 2);
  CHECK(ev[0] == 1);
  CHECK(ev[1] == 12);
}

TEST_CASE("plot writes a CSV and a gnuplot script per figure", "[experiment][plot]") {
  const std::string dir = (std::filesystem::temp_directory_path() / "pgnn_test_plot").string();
  std::filesystem::remove_all(dir);
  plot::Figure fig;
  fig.title = "Test figure";
  plot::Panel& a = fig.add_panel("Panel, one", "time [s]", "u [V]");
  a.add("long", {0, 1, 2}, {1, 2, 3});
  a.add("short's", {0, 1}, {5, 6});
  a.hlines = {{"limit", 2.5}};
  fig.add_panel("Panel two", "x [-]", "y [-]").add("one", {0}, {0});
  const plot::Result r = plot::render(dir, "fig", fig);
  std::ifstream csv(r.csv);
  std::stringstream ss;
  ss << csv.rdbuf();
  CHECK(ss.str() ==
        "\"Panel, one: long x\",\"Panel, one: long y\",\"Panel, one: short's x\",\"Panel, one: short's y\",Panel two: one "
        "x,Panel two: one y\n"
        "0,1,0,5,0,0\n1,2,1,6,NaN,NaN\n2,3,NaN,NaN,NaN,NaN\n");
  const std::string gp = plot::to_gnuplot(fig, "fig.csv", "fig.png");
  CHECK(gp.find("using 3:4 with lines lw 1 title 'short''s'") != std::string::npos);
  CHECK(gp.find("set ylabel 'u [V]'") != std::string::npos);
  CHECK(std::filesystem::exists(r.script));
  if (plot::gnuplot_available()) {
    CHECK(r.png);
    CHECK(std::filesystem::file_size(r.png_path) > 1000);
  } else {
    CHECK_FALSE(r.png);
    CHECK(r.message == plot::missing_hint());
  }
  std::filesystem::remove_all(dir);
}

TEST_CASE("moving vs standstill residuals, the oracle and the standstill floor", "[experiment][floor]") {
  const Pipeline& p = pipeline();
  const Plant plant(p.cfg.plant);
  const VectorX<double> fo = oracle_input(plant, p.ds.motion);
  const SplitNorms orc = split_norms(p.ds.u - fo, p.ds.motion, p.fit.split.test);
  const StandstillFloor fl = standstill_floor(p.ds.u, fo, p.ds.motion, p.fit.split.test);
  const FeedbackAtRest fr = feedback_at_rest(p.ds.record, p.ds.motion, p.fit.split.test, p.cfg.gains);
  const Residual& op = p.op.residual;
  INFO("physical moving " << p.fit.physical.residual.moving.rms << " standstill " << p.fit.physical.residual.standstill.rms
                          << "; PGNN-OP moving " << op.moving.rms << " standstill " << op.standstill.rms << "; oracle moving "
                          << orc.moving.rms << " standstill " << orc.standstill.rms << "; floor within dwell "
                          << fl.within_dwell_rms << " holding force " << fl.between_dwell_rms << "; u_fb at rest "
                          << fr.u_fb_rms);
  CHECK(orc.standstill_fraction > 0.1);
  CHECK(orc.standstill_fraction < 0.5);
  // The split is a partition of the test samples: the squared norms add up.
  const double f = orc.standstill_fraction;
  CHECK(orc.all.rms * orc.all.rms ==
        Approx((1 - f) * orc.moving.rms * orc.moving.rms + f * orc.standstill.rms * orc.standstill.rms));
  // At standstill the stiction holding force (history, not a function of the reference) dominates
  // the residual of every feedforward, the oracle included.
  CHECK(op.standstill.rms > 1.5 * op.moving.rms);
  CHECK(orc.standstill.rms > 1.5 * orc.moving.rms);
  CHECK(fl.between_dwell_rms > 0.1);
  CHECK(fl.within_dwell_rms < fl.between_dwell_rms);
  CHECK(fl.overall < op.eps.rms);  // a strict lower bound for any feedforward of the reference
  // At rest the feedback is a small part of u_hat: mostly kp e on the stuck error.
  CHECK(fr.u_fb_rms < 0.1);
  CHECK(fr.p_quantisation_rms < fr.p_rms);
}

TEST_CASE("standstill floor on a hand-made record", "[experiment][floor]") {
  // Two dwells (samples 0-3 at theta 0, 6-9 at theta 1) around a move; u = 1 + dwell pattern.
  Motion<double> m{VectorX<double>::Zero(10), VectorX<double>::Zero(10), VectorX<double>::Zero(10)};
  for (Index k = 4; k < 6; ++k) m.qd(k) = 1;
  for (Index k = 4; k < 10; ++k) m.q(k) = 1;
  VectorX<double> u(10), o = VectorX<double>::Ones(10);
  u << 1.1, 1.3, 1.1, 1.3, 5, 5, 0.5, 0.5, 0.5, 0.5;
  std::vector<Index> idx(10);
  for (Index k = 0; k < 10; ++k) idx[std::size_t(k)] = k;
  const StandstillFloor fl = standstill_floor(u, o, m, idx);
  CHECK(fl.within_dwell_rms == Approx(std::sqrt(4 * 0.01 / 8)));                // dwell 1 spreads +-0.1, dwell 2 not at all
  CHECK(fl.between_dwell_rms == Approx(std::sqrt((4 * 0.04 + 4 * 0.25) / 8)));  // means 1.2 and 0.5 against 1
  CHECK(fl.overall == Approx(std::sqrt(4 * 0.01 / 10)));
  const SplitNorms sn = split_norms(u - o, m, idx);
  CHECK(sn.standstill_fraction == Approx(0.8));
  CHECK(sn.moving.rms == Approx(4.0));
}

TEST_CASE("the selection trajectory is a third trajectory, within the limits", "[experiment][selection]") {
  const Config c;
  const Trajectory sel = sim::make_selection_trajectory(c.selection_trajectory_seed);
  const Trajectory eval = sim::make_evaluation_trajectory(c.evaluation_trajectory_seed);
  const Trajectory mon = sim::make_evaluation_trajectory(c.monitor_trajectory_seed);
  const Trajectory train = sim::make_training_trajectory(c.training_trajectory_seed);
  REQUIRE(sel.size() > 0);
  CHECK(sel.Ts == eval.Ts);
  CHECK(sel.duration() > 35.0);
  CHECK(sel.duration() < 60.0);
  const double deg = 180.0 / 3.14159265358979323846;
  double vmax = 0, amax = 0, thmax = 0;
  for (std::size_t k = 0; k < sel.size(); ++k) {
    thmax = std::max(thmax, std::abs(sel.theta[k]) * deg);
    vmax = std::max(vmax, std::abs(sel.dtheta[k]) * deg);
    amax = std::max(amax, std::abs(sel.ddtheta[k]) * deg);
  }
  CHECK(thmax <= sim::TrajectoryLimits::range_deg + 1e-9);
  CHECK(vmax <= sim::TrajectoryLimits::v_max_deg + 1e-6);
  CHECK(amax <= sim::TrajectoryLimits::a_max_deg + 1e-6);
  CHECK(sel.dtheta.back() == 0.0);  // ends at rest
  CHECK(sel.theta.front() == 0.0);
  // No stretch in common with the trajectories that the tables use: over every 5 s window the
  // references differ by more than 5 deg somewhere.
  for (const Trajectory* other : {&eval, &mon, &train}) {
    const std::size_t w = std::size_t(5.0 / sel.Ts), n = std::min(sel.size(), other->size());
    for (std::size_t a = 0; a + w <= n; a += w) {
      double d = 0;
      for (std::size_t k = a; k < a + w; ++k) d = std::max(d, std::abs(sel.theta[k] - other->theta[k]) * deg);
      INFO("window starting at " << double(a) * sel.Ts << " s");
      CHECK(d > 5.0);
    }
  }
}

TEST_CASE("selection and report seeds are disjoint", "[experiment][selection]") {
  const Config c;
  REQUIRE_FALSE(c.selection_seeds.empty());
  for (std::uint64_t s : c.selection_seeds) CHECK(s > 100);  // the report runs seeds 1..N, N <= 100
  for (std::uint64_t t : {c.training_trajectory_seed, c.evaluation_trajectory_seed, c.monitor_trajectory_seed})
    CHECK(t != c.selection_trajectory_seed);
}

TEST_CASE("choose_row: best selection tracking, ties broken by the validation residual", "[experiment][selection]") {
  auto row = [](long w, std::vector<double> val, std::vector<double> track) {
    SelectionRow r;
    r.warmup = w;
    r.val_rms = std::move(val);
    r.track_rms_deg = std::move(track);
    return r;
  };
  // Row 1 tracks best; row 2 is within 5 % of it with a lower validation residual; row 0 has the
  // lowest validation residual but tracks 20 % worse.
  std::vector<SelectionRow> rows = {row(0, {0.05, 0.05}, {0.012, 0.012}), row(1, {0.09, 0.09}, {0.010, 0.010}),
                                    row(2, {0.07, 0.08}, {0.0102, 0.0104})};
  CHECK(choose_row(rows) == 2);
  CHECK(choose_row(rows, 0.0) == 1);
  CHECK(choose_row(rows, 0.25) == 0);
  CHECK(mean_of({1.0, 2.0, 6.0}) == Approx(3.0));
  CHECK_THROWS_AS(choose_row({}), Error);
}
