// Fast test of the roll-axis experiment pipeline (examples/common/roll_axis_experiment.hpp) on a
// shortened training trajectory and one seed: data set by feedback + ILC, physical fit, PGNN-OP,
// closed loop and the anomaly monitor; plus the plotting path's CSV and script output.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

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
  CHECK(p.ds.trial_rms_deg[0] > 0.2);                           // feedback only: tenths of a degree
  CHECK(p.ds.trial_rms_deg.back() < p.ds.trial_rms_deg[0] / 10);  // ILC: at least 10x better
  CHECK(p.ds.u.size() == Index(p.ds.ref.size()));
  CHECK(p.ds.u.cwiseAbs().maxCoeff() <= p.cfg.plant.u_max);
}

TEST_CASE("physical-model residual is of the paper's order and PGNN-OP cuts it", "[experiment]") {
  const Pipeline& p = pipeline();
  const double phys = p.fit.physical.residual.eps.rms, op = p.op.residual.eps.rms;
  INFO("test RMS residual: physical " << phys << " V, PGNN-OP " << op << " V; RMS(f_C) " << p.op.residual.rms_fc
                                      << ", inside " << p.op.residual.inside);
  CHECK(phys > 0.15);
  CHECK(phys < 0.6);
  CHECK(op < phys / 1.7);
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
  INFO("threshold " << m.threshold << " V, peak during collision " << m.peak_during << " V, false alarms "
                    << m.false_alarms << ", delay " << m.delay_s << " s");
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
        "\"Panel, one: long x\",\"Panel, one: long y\",\"Panel, one: short's x\",\"Panel, one: short's y\",Panel two: one x,Panel two: one y\n"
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
