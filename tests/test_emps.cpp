// The EMPS benchmark (real measured data): with the benchmark's own preprocessing, the linear-axis
// physical model reproduces the published IDIM-LS fit (Janot, Gautier, Brunot 2019):
// M = 95.1089 kg, Fv = 203.5034 N s/m, Fc = 20.3935 N, offset = -3.1648 N, relative error 4.08 %.
// Preprocessing: force = gtau * u; q_meas filtered by a 4th-order Butterworth at 100 Hz, forward and
// backward; central differences for qd and qdd; 50 samples dropped at each edge; decimation by 10.
#include <catch2/catch.hpp>

#include <pgnn/fit/physical_fit.hpp>
#include <pgnn/io/csv.hpp>
#include <pgnn/metrics.hpp>
#include <pgnn/models/linear_axis_model.hpp>
#include <pgnn/signal/butterworth.hpp>

#include <vector>

using namespace pgnn;

namespace {
constexpr double kGtau = 35.15065188248547;  // N/V

struct EmpsData {
  Motion<double> motion;
  VectorX<double> force;
};

std::vector<double> edge_drop_decimate(const std::vector<double>& x, std::size_t edge, int factor) {
  const std::vector<double> inner(x.begin() + static_cast<std::ptrdiff_t>(edge), x.end() - static_cast<std::ptrdiff_t>(edge));
  return signal::decimate(inner, factor);
}

VectorX<double> to_eigen(const std::vector<double>& v) {
  return Eigen::Map<const VectorX<double>>(v.data(), static_cast<Index>(v.size()));
}

EmpsData load_emps() {
  const csv::Table t = csv::read_file(PGNN_SOURCE_DIR "/examples/data/emps/emps_train.csv");
  const double dt = csv::check_uniform_time(t.column("t"), t.source, "t");
  const auto f = signal::butter_lowpass(4, 100.0, 1.0 / dt);
  const std::vector<double> q = signal::filtfilt(f, t.column("q_meas"));
  const std::vector<double> qd = signal::central_difference(q, dt);
  const std::vector<double> qdd = signal::second_difference(q, dt);
  std::vector<double> u = t.column("u");
  for (double& x : u) x *= kGtau;
  EmpsData d;
  d.motion.q = to_eigen(edge_drop_decimate(q, 50, 10));
  d.motion.qd = to_eigen(edge_drop_decimate(qd, 50, 10));
  d.motion.qdd = to_eigen(edge_drop_decimate(qdd, 50, 10));
  d.force = to_eigen(edge_drop_decimate(u, 50, 10));
  return d;
}
}  // namespace

TEST_CASE("EMPS: the linear-axis physical fit reproduces the published IDIM-LS values", "[emps][real-data]") {
  const EmpsData d = load_emps();
  REQUIRE(d.motion.size() == (24841 - 100 + 9) / 10);
  AugmentedModel<LinearAxisModel<double>> model;  // v_eps = 0: exact sign, as IDIM-LS
  VectorX<double> z0 = VectorX<double>::Zero(4);
  const PhysicalFit<double> fit = fit_physical(model, d.motion, d.force, z0);
  const VectorX<double> f = model.evaluate(d.motion, fit.zeta);
  const double rel = relative_error(d.force, f);
  INFO("M = " << fit.zeta(0) << ", Fv = " << fit.zeta(1) << ", Fc = " << fit.zeta(2) << ", offset = " << fit.zeta(3)
              << ", relative error = " << 100 * rel << " %");
  CHECK(fit.identifiability.full_rank());
  CHECK(fit.zeta(0) == Approx(95.1089).epsilon(0.02));
  CHECK(fit.zeta(1) == Approx(203.5034).epsilon(0.02));
  CHECK(fit.zeta(2) == Approx(20.3935).epsilon(0.02));
  CHECK(fit.zeta(3) == Approx(-3.1648).margin(0.3));
  CHECK(100 * rel == Approx(4.08).margin(0.3));
  // Standard errors are finite and small against the values (a well-excited record).
  for (int i = 0; i < 3; ++i) CHECK(fit.std_error(i) < 0.05 * fit.zeta(i));
}
