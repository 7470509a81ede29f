// Preprocessing of one log (include/pgnn/preprocess/): the time grid repairs jitter, dropped and
// doubled samples and refuses what it cannot repair; the default cut-off and edges work on a log
// the old fixed fs/10 and 50 samples got wrong; decimation filters; the idim-ls preset is the
// discovery module's published preprocessing; options survive a JSON round trip; records are
// prepared one by one and joined at seams.
#include <catch2/catch.hpp>

#include <pgnn/discovery/scenarios.hpp>
#include <pgnn/fit/physical_fit.hpp>
#include <pgnn/metrics.hpp>
#include <pgnn/models/augmented_model.hpp>
#include <pgnn/models/linear_axis_model.hpp>
#include <pgnn/models/roll_axis_model.hpp>
#include <pgnn/preprocess/cutoff_search.hpp>
#include <pgnn/preprocess/record.hpp>
#include <pgnn/preprocess/robustness.hpp>

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <random>
#include <string>
#include <vector>

using namespace pgnn;
using namespace pgnn::preprocess;

namespace {

constexpr double kPi = 3.14159265358979323846;

bool contains(const std::string& s, const std::string& part) { return s.find(part) != std::string::npos; }

std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

// The roll-axis log of the first problem: 500 Hz, a 0.0119 deg encoder, slow sums of sines
// (0.05-0.6 Hz), 30,000 samples, input noise 0.02 V, the physical model exact.
struct RollLog {
  RawRecord raw;
  double noise = 0.02;
};

RollLog slow_roll_log(std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> U(0, 1);
  std::normal_distribution<double> N(0, 1);
  const double fs = 500, res = 0.0119 * kPi / 180;
  const double m = 10, J = 2, d = 2.5, y = 0.022, z = -0.013, phi = 20 * kPi / 180, M = m * (y * y + z * z) + J;
  double f[4], a[4], p[4];
  for (int i = 0; i < 4; ++i) f[i] = 0.05 * std::pow(12.0, U(rng)), a[i] = 0.25, p[i] = 2 * kPi * U(rng);
  RollLog L;
  L.raw.source = "roll.csv";
  for (int k = 0; k < 30000; ++k) {
    const double t = k / fs;
    double q = 0, qd = 0, qdd = 0;
    for (int i = 0; i < 4; ++i) {
      const double w = 2 * kPi * f[i];
      q += a[i] * std::sin(w * t + p[i]), qd += a[i] * w * std::cos(w * t + p[i]), qdd -= a[i] * w * w * std::sin(w * t + p[i]);
    }
    L.raw.time.push_back(t);
    L.raw.position.push_back(std::round(q / res) * res);
    L.raw.input.push_back(M * qdd + m * 9.81 * (y * std::cos(q) - z * std::sin(q)) * std::cos(phi) + d * qd + L.noise * N(rng));
  }
  return L;
}

struct HeldOut {
  double rms = 0, mz = 0;
};

// Fit on the first 80 % of the kept samples, RMS on the last 20 %.
HeldOut roll_fit(const PreparedRecord& r) {
  AugmentedModel<RollAxisModel<double>> model;
  model.base.set_phi(20 * kPi / 180);
  const VectorX<double> z0 = RollAxisModel<double>::initial_guess();
  PhysicalFitOptions<double> fo;
  for (double y : {-0.05, 0.05})
    for (double z : {-0.05, 0.05}) fo.zn_candidates.push_back((VectorX<double>(2) << y, z).finished());
  const Index n = r.size(), ntr = n * 8 / 10;
  const auto seg = [&](Index a, Index len) {
    return Motion<double>{r.motion.q.segment(a, len), r.motion.qd.segment(a, len), r.motion.qdd.segment(a, len)};
  };
  const auto f = fit_physical(model, seg(0, ntr), VectorX<double>(r.input.head(ntr)), z0, fo);
  const VectorX<double> e = model.evaluate(seg(ntr, n - ntr), f.zeta) - r.input.tail(n - ntr);
  return {std::sqrt(e.squaredNorm() / double(e.size())), f.zeta(0) * f.zeta(4)};
}

std::vector<double> steps_of(double dt, std::size_t n) {
  std::vector<double> t(n);
  for (std::size_t i = 0; i < n; ++i) t[i] = dt * double(i);
  return t;
}

}  // namespace

TEST_CASE("time grid: jitter, dropped and doubled samples are repaired and reported", "[preprocess][time]") {
  SECTION("a PC loop's jitter: one step 1.04 % long (the pendulum log) is accepted") {
    std::vector<double> t = steps_of(2.0003e-3, 3000);
    for (std::size_t i = 1700; i < t.size(); ++i) t[i] += 0.0207e-3;  // the step before row 1700 is 2.021 ms
    const TimeGrid g = make_time_grid(t, "p.csv", "time");
    CHECK(g.report.doubled == 0);
    CHECK(g.report.dropped == 0);
    CHECK(g.report.largest_step_row == 1700);
    CHECK(g.report.largest_step_deviation == Approx(0.0207 / 2.0003).epsilon(0.02));
    CHECK(g.report.sample_time == Approx(2.0003e-3).epsilon(1e-4));
    CHECK(g.time.size() == 3000);
    CHECK(contains(g.report.summary(), "largest step deviation 1.03 % at data row 1701"));
  }
  SECTION("a dropped sample is filled by interpolation, a doubled one removed") {
    std::vector<double> t = steps_of(1e-3, 200), x(200);
    for (std::size_t i = 0; i < 200; ++i) x[i] = 3 + 2 * t[i];
    t.erase(t.begin() + 50), x.erase(x.begin() + 50);                      // dropped
    t.insert(t.begin() + 120, t[120]), x.insert(x.begin() + 120, x[120]);  // doubled
    const TimeGrid g = make_time_grid(t, "a.csv", "t");
    CHECK(g.report.dropped == 1);
    CHECK(g.report.first_dropped_row == 50);
    CHECK(g.report.doubled == 1);
    CHECK(g.report.first_doubled_row == 121);
    REQUIRE(g.report.resampled);
    const std::vector<double> y = g.apply(x);
    REQUIRE(y.size() == 200);
    for (std::size_t i = 0; i < 200; ++i) CHECK(y[i] == Approx(3 + 2 * 1e-3 * double(i)).margin(1e-12));
  }
  SECTION("a clock coarser than the sampling: the rows are the grid; rows logged twice are still doubled samples") {
    for (const double fs : {2000.0, 5000.0, 1250.0}) {
      INFO("fs " << fs);
      std::vector<double> t(4000), x(4000);
      for (std::size_t i = 0; i < t.size(); ++i) {
        t[i] = 1e-3 * std::floor(1e3 * (double(i) / fs) + 1e-9);  // written to the millisecond
        x[i] = std::sin(0.01 * double(i));
      }
      const TimeGrid g = make_time_grid(t, "c.csv", "t", {}, 1, {&x});
      CHECK(g.report.doubled == 0);
      CHECK(g.report.dropped == 0);
      CHECK_FALSE(g.report.resampled);
      CHECK(g.report.clock_step == Approx(1e-3).epsilon(1e-9));
      CHECK(g.report.sample_time == Approx(1 / fs).epsilon(1e-5));
      REQUIRE(g.time.size() == 4000);
      CHECK(g.apply(x) == x);
      CHECK(contains(g.report.summary(), "the timestamps come in steps of 0.001 s, a clock coarser than the sampling"));
    }
    // A logger that wrote every row twice repeats the values too: those are doubled samples.
    std::vector<double> t, x;
    for (std::size_t i = 0; i < 2000; ++i)
      for (int twice = 0; twice < 2; ++twice) t.push_back(1e-3 * double(i)), x.push_back(std::sin(0.01 * double(i)));
    const TimeGrid d = make_time_grid(t, "d.csv", "t", {}, 1, {&x});
    CHECK(d.report.doubled == 2000);
    CHECK(d.report.clock_step == 0);
    CHECK(d.report.sample_time == Approx(1e-3).epsilon(1e-9));
  }
  SECTION("float32 timestamps: their rounding is not jitter, and a dropped sample is still found") {
    // A 1 kHz log whose time is stored in single precision, from 3000 s (float spacing 0.24 ms) and
    // from 10000 s (0.98 ms: read as steps, a 1024 Hz log with dropped samples).
    const auto log = [](double t0, bool nine_digits) {
      std::vector<double> t(4000);
      for (std::size_t i = 0; i < t.size(); ++i) {
        t[i] = double(static_cast<float>(t0 + 1e-3 * double(i)));
        if (nine_digits) {
          char b[40];
          std::snprintf(b, sizeof b, "%.9g", t[i]);
          t[i] = std::strtod(b, nullptr);
        }
      }
      return t;
    };
    for (const double t0 : {3000.0, 10000.0})
      for (const bool nine : {false, true}) {
        INFO("t0 " << t0 << (nine ? ", printed %.9g" : ", exact"));
        const TimeGrid g = make_time_grid(log(t0, nine), "f.csv", "t");
        CHECK(g.report.float32_time);
        CHECK(g.report.dropped == 0);
        CHECK(g.report.doubled == 0);
        CHECK_FALSE(g.report.resampled);
        CHECK(g.report.sample_time == Approx(1e-3).epsilon(1e-5));
        CHECK(g.time.size() == 4000);
        CHECK(contains(g.report.summary(), "the timestamps are single-precision (float32) values"));
      }
    // Float32 values in ms from 2e7 ms (spacing 2 ms; seconds_per_unit 1e-3: the float's spacing is
    // in the column's unit), and in their shortest form as numpy and pandas write a float32 ("10000.001").
    const auto in_ms = [](double t0, bool shortest) {
      std::vector<double> t(4000);
      for (std::size_t i = 0; i < t.size(); ++i) {
        const float f = static_cast<float>(t0 + double(i));
        t[i] = double(f);
        if (shortest)
          for (int digits = 1; digits <= 9; ++digits) {
            char b[40];
            std::snprintf(b, sizeof b, "%.*g", digits, double(f));
            if (static_cast<float>(std::strtod(b, nullptr)) == f) {
              t[i] = std::strtod(b, nullptr);
              break;
            }
          }
      }
      return t;
    };
    TimeGridOptions ms;
    ms.seconds_per_unit = 1e-3;
    for (const bool shortest : {false, true}) {
      INFO((shortest ? "ms, shortest form" : "ms, exact"));
      const TimeGrid g = make_time_grid(in_ms(2e7 + 0.3, shortest), "m.csv", "t", ms);
      CHECK(g.report.float32_time);
      CHECK(g.report.dropped + g.report.doubled == 0);
      CHECK(g.report.sample_time == Approx(1e-3).epsilon(1e-5));
    }
    {
      // From 20000 s (spacing 1.95 ms; up to 16384 s the shortest form gives back the ms decimals).
      INFO("seconds, shortest form");
      std::vector<double> t = log(20000, false);
      for (double& x : t) {
        char b[40];
        for (int digits = 1; digits <= 9; ++digits) {
          std::snprintf(b, sizeof b, "%.*g", digits, x);
          if (double(static_cast<float>(std::strtod(b, nullptr))) == x) break;
        }
        x = std::strtod(b, nullptr);
      }
      const TimeGrid g = make_time_grid(t, "f.csv", "t");
      CHECK(g.report.float32_time);
      CHECK(g.report.sample_time == Approx(1e-3).epsilon(1e-5));
    }
    // A sample dropped at 3000 s moves the later rows by a step, far more than the rounding.
    std::vector<double> t = log(3000, false);
    t.erase(t.begin() + 2000);
    const TimeGrid d = make_time_grid(t, "f.csv", "t");
    CHECK_FALSE(d.report.float32_time);
    CHECK(d.report.dropped == 1);
    CHECK(d.report.sample_time == Approx(1e-3).epsilon(1e-4));
    // Double-precision timestamps with jitter are not float32 values: resampled as before.
    std::vector<double> j = steps_of(1e-3, 4000);
    for (std::size_t i = 0; i < j.size(); ++i) j[i] += 3000 + 5e-5 * std::sin(0.7 * double(i));
    const TimeGrid r = make_time_grid(j, "j.csv", "t");
    CHECK_FALSE(r.report.float32_time);
    CHECK(r.report.resampled);
  }
  SECTION("timestamps on the grid are used as they are") {
    const std::vector<double> t = steps_of(1e-3, 100);
    const TimeGrid g = make_time_grid(t, "a.csv", "t");
    CHECK_FALSE(g.report.resampled);
    CHECK(g.report.sample_time == Approx(1e-3).epsilon(1e-12));
  }
  SECTION("backward time and long gaps are refused, naming file, line and time") {
    std::vector<double> t = steps_of(1e-3, 20);
    t[7] = 0.0055;
    const std::string e1 = error_of([&] { make_time_grid(t, "b.csv", "t"); });
    CHECK(contains(e1, "b.csv: column 't': time goes backwards at data row 8 (line 9): t = 0.0055 s after 0.006 s"));
    // Comment lines above the header move every line number (csv::Table::header_line).
    const std::string e1c = error_of([&] { make_time_grid(t, "b.csv", "t", {}, 4); });
    CHECK(contains(e1c, "time goes backwards at data row 8 (line 12)"));
    t = steps_of(1e-3, 20);
    for (std::size_t i = 10; i < 20; ++i) t[i] += 0.01;
    const std::string e2 = error_of([&] { make_time_grid(t, "b.csv", "t"); });
    CHECK(contains(e2, "b.csv: column 't': a gap of 0.011 s (11 sample times"));
    CHECK(contains(e2, "data row 11 (line 12), t = 0.02 s"));
    TimeGridOptions o;
    o.max_gap_samples = 20;
    CHECK(make_time_grid(t, "b.csv", "t", o).report.dropped == 10);
  }
}

TEST_CASE("time breaks: the pieces between backward time and gaps longer than max_gap_samples", "[preprocess][time]") {
  const auto pieces = [](const TimeBreaks& b) {
    std::vector<std::pair<std::size_t, std::size_t>> p;
    for (const TimePiece& x : b.pieces) p.emplace_back(x.begin, x.end);
    return p;
  };
  using Pieces = std::vector<std::pair<std::size_t, std::size_t>>;
  SECTION("no break: one piece of every row, and make_time_grid takes the log") {
    std::vector<double> t = steps_of(1e-3, 20);
    for (std::size_t i = 12; i < 20; ++i) t[i] += 4e-3;  // a step of 5 sample times: filled by make_time_grid
    const TimeBreaks b = find_time_breaks(t, "a.csv", "t");
    CHECK(b.breaks.empty());
    CHECK(pieces(b) == Pieces{{0, 20}});
    CHECK(b.median_step == Approx(1e-3).epsilon(1e-12));
    CHECK_NOTHROW(make_time_grid(t, "a.csv", "t"));
  }
  SECTION("a gap: the rule of make_time_grid, which refuses what breaks") {
    std::vector<double> t = steps_of(1e-3, 20);
    for (std::size_t i = 10; i < 20; ++i) t[i] += 0.01;
    const TimeBreaks b = find_time_breaks(t, "b.csv", "t", {}, 4);
    REQUIRE(b.breaks.size() == 1);
    CHECK(b.breaks[0].row == 10);
    CHECK_FALSE(b.breaks[0].backwards);
    CHECK(b.breaks[0].sample_times == 11);
    CHECK(b.breaks[0].before == Approx(0.009));
    CHECK(b.breaks[0].after == Approx(0.02));
    CHECK(pieces(b) == Pieces{{0, 10}, {10, 20}});
    CHECK(b.breaks[0].describe(4) == "a gap of 0.011 s (11 sample times) before data row 11 (line 15), t = 0.009 s to 0.02 s");
    CHECK(contains(error_of([&] { make_time_grid(t, "b.csv", "t"); }), "(split the log there, or pass --split-at-gaps)"));
    TimeGridOptions wide;
    wide.max_gap_samples = 11;  // then a repair, not a break
    CHECK(find_time_breaks(t, "b.csv", "t", wide).breaks.empty());
    CHECK_NOTHROW(make_time_grid(t, "b.csv", "t", wide));
  }
  SECTION("backward time, in a log in ms") {
    std::vector<double> t = steps_of(1, 20);  // ms
    t[7] = 5.5;
    TimeGridOptions ms;
    ms.seconds_per_unit = 1e-3;
    const TimeBreaks b = find_time_breaks(t, "c.csv", "t", ms);
    REQUIRE(b.breaks.size() == 1);
    CHECK(b.breaks[0].backwards);
    CHECK(b.breaks[0].row == 7);
    CHECK(pieces(b) == Pieces{{0, 7}, {7, 20}});
    CHECK(b.breaks[0].describe() == "time goes backwards at data row 8 (line 9): t = 0.0055 s after 0.006 s");
    CHECK(contains(error_of([&] { make_time_grid(t, "c.csv", "t", ms); }), "split the log there, or pass --split-at-gaps"));
  }
  SECTION("two breaks at the very start and end leave one-row and two-row pieces") {
    std::vector<double> t = steps_of(1e-3, 30);
    t[0] = -1;          // a gap of 1 s after row 0
    t[28] = t[27] - 1;  // backwards before the last two rows
    t[29] = t[28] + 1e-3;
    const TimeBreaks b = find_time_breaks(t, "d.csv", "t");
    REQUIRE(b.breaks.size() == 2);
    CHECK_FALSE(b.breaks[0].backwards);
    CHECK(b.breaks[1].backwards);
    CHECK(pieces(b) == Pieces{{0, 1}, {1, 28}, {28, 30}});
    CHECK(b.pieces[0].rows() == 1);
    CHECK(b.pieces[2].rows() == 2);
  }
  SECTION("what is no break stays an error, naming file, line and time") {
    std::vector<double> t = steps_of(1e-3, 20);
    t[5] = std::numeric_limits<double>::quiet_NaN();
    CHECK(contains(error_of([&] { find_time_breaks(t, "e.csv", "t"); }),
                   "e.csv: column 't': expected a finite time at data row 6 (line 7), got nan"));
    CHECK(contains(error_of([] { find_time_breaks({0.0}, "e.csv", "t"); }), "expected at least 2 samples"));
    CHECK(contains(error_of([] { find_time_breaks({1.0, 1.0, 1.0}, "e.csv", "t"); }), "the time never increases"));
  }
}

TEST_CASE("a record's rows: a piece named by its rows, line numbers kept; the shortest record prepare_record takes",
          "[preprocess][time]") {
  RawRecord raw;
  raw.source = "log.csv";
  raw.header_line = 3;
  for (int k = 0; k < 4000; ++k) {
    const double t = 1e-3 * k;
    raw.time.push_back(t);
    raw.position.push_back(0.3 * std::sin(2 * kPi * 0.7 * t) + 1e-5 * std::sin(977.0 * k));
    raw.input.push_back(std::cos(2 * kPi * 0.7 * t));
  }
  raw.warnings = {"a warning of the whole file"};
  const RawRecord piece = record_rows(raw, 1000, 2500);
  CHECK(piece.source == "log.csv rows 1001-2500");
  CHECK(piece.header_line == 1003);  // data row 1 of the piece is line 1004, data row 1001 of the file
  CHECK(piece.time.size() == 1500);
  CHECK(piece.time.front() == raw.time[1000]);
  CHECK(piece.position.back() == raw.position[2499]);
  CHECK(piece.input.size() == 1500);
  CHECK(piece.warnings.empty());
  CHECK(contains(error_of([&] { record_rows(raw, 10, 10); }), "log.csv: record_rows: expected rows"));

  // min_record_samples is prepare_record's own check: that many samples prepare, one fewer does not.
  RecordOptions given, dec, edges, idim, automatic;
  given.cutoff_hz = 20;
  dec.cutoff_hz = 20, dec.decimate = 3;
  edges.cutoff_hz = 20, edges.edge_samples = 7, edges.pick_every = 2;
  idim.preset = "idim-ls", idim.decimate = 2;
  for (const RecordOptions* o : {&given, &dec, &edges, &idim}) {
    const RecordMinimum m = min_record_samples(*o, 1e-3);
    INFO("preset " << o->preset << ", cut-off " << o->cutoff_hz << ", decimate " << o->decimate << ": " << m.reason);
    REQUIRE(m.samples < raw.time.size());
    CHECK_NOTHROW(prepare_record(record_rows(raw, 0, m.samples), *o));
    CHECK(contains(error_of([&] { prepare_record(record_rows(raw, 0, m.samples - 1), *o); }), "too few samples"));
  }
  // A cut-off chosen from the record: its edges are known only then; the choice needs 64 samples.
  CHECK(min_record_samples(automatic, 1e-3).samples == kMinCutoffChoiceSamples);
  CHECK(contains(error_of([&] { prepare_record(record_rows(raw, 0, kMinCutoffChoiceSamples - 1), automatic); }),
                 "expected at least 64 to choose the cut-off"));
  CHECK(contains(min_record_samples(edges, 1e-3).reason, "7 dropped at each end (--edge-samples)"));
}

TEST_CASE("records of one loop agree on the sample time within a tolerance", "[preprocess][time]") {
  CHECK(same_sample_time(0.99998e-3, 1.00001e-3));
  CHECK_FALSE(same_sample_time(1e-3, 1.01e-3));
  const std::string e = error_of([] { check_same_sample_time({1e-3, 1.01e-3}, {"a.csv", "b.csv"}); });
  CHECK(contains(e, "b.csv: sample time 0.00101 s differs from 0.001 s of a.csv by 1 %, more than the tolerance 0.1 %"));
  CHECK(contains(e, "or a larger tolerance (the model then has the first record's sample time)"));
  CHECK_NOTHROW(check_same_sample_time({1e-3, 1.01e-3}, {"a.csv", "b.csv"}, 0.02));
}

TEST_CASE("a position of whole numbers over a wide span is warned as encoder counts unless scaled", "[preprocess]") {
  RollLog L = slow_roll_log(3);
  L.raw.time.resize(3000), L.raw.position.resize(3000), L.raw.input.resize(3000);
  const double res = 0.0119 * kPi / 180;
  RawRecord counts = L.raw;
  for (double& q : counts.position) q = std::round(q / res);
  RecordOptions o;
  o.cutoff_hz = 5;
  CHECK(prepare_record(L.raw, o).warnings.empty());
  const PreparedRecord as_logged = prepare_record(counts, o);
  REQUIRE(as_logged.warnings.size() == 1);
  CHECK(contains(as_logged.warnings[0], "roll.csv: position column 'q': whole numbers only, spanning 6554"));
  CHECK(contains(as_logged.warnings[0], "--position-scale"));
  RecordOptions scaled = o;
  scaled.position_scale = res;
  const PreparedRecord r = prepare_record(counts, scaled);
  CHECK(r.warnings.empty());
  CHECK((r.motion.q - prepare_record(L.raw, o).motion.q).norm() <= 1e-9 * r.motion.q.norm());
  // A few whole-numbered positions (a coarse reading over a few units) are not taken for counts.
  RawRecord small = L.raw;
  for (double& q : small.position) q = std::round(q * 20);
  for (const auto& w : prepare_record(small, o).warnings) CHECK(!contains(w, "whole numbers"));
}

TEST_CASE("a time column in ms: time_scale gives the record in seconds; unscaled, a slow sample time is warned",
          "[preprocess][time]") {
  RollLog L = slow_roll_log(3);
  L.raw.time.resize(3000), L.raw.position.resize(3000), L.raw.input.resize(3000);
  RawRecord ms = L.raw;
  for (double& t : ms.time) t *= 1000;
  RecordOptions o;
  o.cutoff_hz = 5;
  const PreparedRecord s = prepare_record(L.raw, o);
  RecordOptions oms = o;
  oms.time_scale = 1e-3;
  const PreparedRecord r = prepare_record(ms, oms);
  CHECK(std::abs(r.sample_time - 0.002) < 1e-15);
  REQUIRE(r.size() == s.size());
  CHECK((r.motion.qdd - s.motion.qdd).norm() <= 1e-9 * s.motion.qdd.norm());
  CHECK(r.warnings.empty());
  // The grid's sample time (and so the cut-off search's) is in seconds too.
  CHECK(choose_cutoff_by_model(ms, oms, [](const PreparedRecord& p) { return 1 + std::abs(p.cutoff_hz - 2.0); }).cutoff_hz ==
        choose_cutoff_by_model(L.raw, o, [](const PreparedRecord& p) { return 1 + std::abs(p.cutoff_hz - 2.0); }).cutoff_hz);
  // Read as seconds, the ms column gives Ts = 2 s, which a warning questions.
  RecordOptions as_seconds = o;
  as_seconds.cutoff_hz = 0.005;
  const PreparedRecord wrong = prepare_record(ms, as_seconds);
  CHECK(wrong.sample_time == 2.0);
  REQUIRE(wrong.warnings.size() == 1);
  CHECK(contains(wrong.warnings[0], "roll.csv: time column 't': the sample time is 2 s, slow for a motion log"));
  CHECK(contains(wrong.warnings[0], "--time-unit ms|us"));
  CHECK_FALSE(contains(wrong.warnings[0], "counts samples"));  // steps of 2: not a sample counter
  // Stored with the options; a file written before time_scale existed reads as seconds.
  const json::Value j = to_json(r.resolved_options());
  CHECK(record_options_from_json(j).time_scale == 1e-3);
  json::Value older = json::Value::object();
  for (const auto& [key, value] : j.as_object())
    if (key != "time_scale") older[key] = value;
  CHECK(record_options_from_json(older).time_scale == 1.0);
  for (double bad : {0.0, -1e-3, std::nan("")}) {
    RecordOptions ob = o;
    ob.time_scale = bad;
    CHECK(contains(error_of([&] { prepare_record(ms, ob); }), "expected a positive time scale"));
  }
}

TEST_CASE("an angle logged modulo a turn is unwrapped and said so; other motion is left as it is", "[preprocess]") {
  // A rotary axis turning several times, logged in [-pi, pi) and in [0, 2 pi): the derivatives are
  // those of the continuous angle, and q is it shifted by whole turns.
  const double turn = 2 * M_PI, Ts = 1e-3;
  RawRecord cont;
  cont.source = "rot.csv";
  cont.position_column = "q";
  for (int k = 0; k < 4000; ++k) {
    const double t = k * Ts;
    cont.time.push_back(t);
    cont.position.push_back(2.0 + 9.0 * std::sin(0.8 * t) + 0.3 * std::sin(7.0 * t));  // +-9 rad: about three turns
  }
  RecordOptions o;
  o.cutoff_hz = 40;
  o.edge_samples = 100;
  const PreparedRecord ref = prepare_record(cont, o);
  CHECK(ref.warnings.empty());
  for (const double low : {-M_PI, 0.0}) {
    RawRecord wrapped = cont;
    for (double& q : wrapped.position) q = low + std::fmod(std::fmod(q - low, turn) + turn, turn);
    const PreparedRecord r = prepare_record(wrapped, o);
    REQUIRE(r.size() == ref.size());
    CHECK((r.motion.qd - ref.motion.qd).cwiseAbs().maxCoeff() < 1e-9);
    CHECK((r.motion.qdd - ref.motion.qdd).cwiseAbs().maxCoeff() < 1e-6);
    const double shift = r.motion.q(0) - ref.motion.q(0);
    CHECK(std::abs(shift / turn - std::round(shift / turn)) < 1e-9);
    CHECK((r.motion.q.array() - ref.motion.q.array() - shift).abs().maxCoeff() < 1e-9);
    REQUIRE(r.warnings.size() == 1);
    CHECK(contains(r.warnings[0], "rot.csv: position column 'q':"));
    CHECK(contains(r.warnings[0], "jump(s) of a full turn between two samples"));
    CHECK(contains(r.warnings[0], "logged modulo a turn, and is unwrapped"));
  }
  // A step of a full turn is motion where the axis moves that fast anyway (steps of a quarter turn).
  RawRecord fast = cont;
  for (std::size_t k = 0; k < fast.position.size(); ++k) fast.position[k] = 1.6 * double(k);
  fast.position[2000] += turn;
  o.cutoff_hz = 0;
  o.filter_order = 0;
  CHECK(prepare_record(fast, o).warnings.empty());
}

TEST_CASE("missing values are filled like dropped samples, a log's last rows dropped; what cannot be is refused",
          "[preprocess][time]") {
  const double Ts = 1e-3, nan = std::numeric_limits<double>::quiet_NaN();
  RawRecord full;
  full.source = "gaps.csv";
  full.header_line = 3;
  for (int k = 0; k < 3000; ++k) {
    const double t = k * Ts * (1 + 1e-4 * std::sin(0.37 * k));  // jitter: the fill is in time, not by row
    full.time.push_back(t);
    full.position.push_back(0.4 * std::sin(2.1 * t) + 0.1 * std::sin(9.0 * t));
    full.input.push_back(3.0 * std::cos(2.1 * t));
  }
  RawRecord gaps = full;
  for (const std::size_t k : {1000, 1001, 1002}) gaps.position[k] = nan;  // a run of 3
  gaps.input[1001] = nan;
  gaps.time[2000] = nan;
  gaps.input[2999] = nan;  // the log's last row
  const RawRecord filled = fill_missing(gaps);
  REQUIRE(filled.position.size() == 2999);
  REQUIRE(filled.time.size() == 2999);
  REQUIRE(filled.input.size() == 2999);
  for (std::size_t k = 999; k <= 1003; ++k) {  // linear in time between the neighbours
    const double w = (full.time[k] - full.time[999]) / (full.time[1003] - full.time[999]);
    CHECK(filled.position[k] == Approx(full.position[999] + w * (full.position[1003] - full.position[999])).epsilon(1e-12));
  }
  CHECK(std::abs(filled.position[1001] - full.position[1001]) < 5e-5);  // the motion is smooth on 4 ms
  CHECK(filled.input[1001] == Approx(0.5 * (full.input[1000] + full.input[1002])).epsilon(1e-3));
  CHECK(filled.time[2000] == Approx(0.5 * (full.time[1999] + full.time[2001])).epsilon(1e-12));
  REQUIRE(filled.warnings.size() == 1);
  CHECK(contains(filled.warnings[0],
                 "gaps.csv: missing values: 4 row(s) filled by linear interpolation (the first at data row 1001 "
                 "(line 1004)); the last 1 row(s) dropped (from data row 3000 (line 3003))"));
  // The prepared record passes the warning on, and is the full log's but for the filled samples.
  RecordOptions o;
  o.cutoff_hz = 20;
  o.edge_samples = 100;
  const PreparedRecord r = prepare_record(filled, o), ref = prepare_record(full, o);
  REQUIRE(r.warnings.size() >= 1);
  CHECK(r.warnings[0] == filled.warnings[0]);
  CHECK((r.motion.qd.head(500) - ref.motion.qd.head(500)).cwiseAbs().maxCoeff() < 1e-5);
  CHECK((r.motion.qd.head(2700) - ref.motion.qd.head(2700)).cwiseAbs().maxCoeff() < 1e-3);
  CHECK(fill_missing(full).warnings.empty());

  // Not repairable: a missing first row, a run longer than the gaps the time grid fills; and
  // prepare_record refuses NaN it was not given repaired.
  RawRecord first = full;
  first.input[0] = nan;
  CHECK_THAT(
      error_of([&] { fill_missing(first); }),
      Catch::Contains("gaps.csv: input column 'u': missing value at data row 1 (line 4): a missing value in the first row"));
  RawRecord run = full;
  for (std::size_t k = 500; k < 505; ++k) run.position[k] = nan;
  CHECK_THAT(
      error_of([&] { fill_missing(run); }),
      Catch::Contains("gaps.csv: position column 'q': 5 missing values in a row from data row 501 (line 504): more than the 4"));
  TimeGridOptions wide;
  wide.max_gap_samples = 6;
  CHECK(fill_missing(run, wide).position.size() == 3000);
  CHECK_THAT(error_of([&] { prepare_record(gaps, o); }),
             Catch::Contains("gaps.csv: column 'q': missing value (NaN) at data row 1001 (line 1004)"));
}

TEST_CASE("the default cut-off and edges fit a slow, coarse roll-axis log (fs/10 and 50 edges did not)", "[preprocess][cutoff]") {
  const RollLog L = slow_roll_log(11);
  RecordOptions o;  // defaults: cut-off from the noise floor, edges by settling time
  const PreparedRecord r = prepare_record(L.raw, o);
  const HeldOut h = roll_fit(r);
  INFO("cut-off " << r.cutoff_hz << " Hz: " << r.cutoff_reason << "; edges " << r.edge_begin << "; rms " << h.rms);
  CHECK(h.rms < 1.2 * L.noise);
  CHECK(h.mz < 0);  // m z = -0.13
  CHECK(r.edge_begin > 50);
  CHECK(r.cutoff_hz < 25);
  // The old default, fixed fs/10 and 50 edge samples: an order of magnitude above the noise.
  RecordOptions old;
  old.cutoff_hz = 50;
  old.edge_samples = 50;
  CHECK(roll_fit(prepare_record(L.raw, old)).rms > 5 * L.noise);
  // A low cut-off with settling-time edges is fine; with 50 edge samples its transient is not.
  RecordOptions low;
  low.cutoff_hz = 2;
  CHECK(roll_fit(prepare_record(L.raw, low)).rms < 1.2 * L.noise);
  low.edge_samples = 50;
  CHECK(roll_fit(prepare_record(L.raw, low)).rms > 2 * L.noise);
  // The model-based choice lands in the same place.
  AugmentedModel<RollAxisModel<double>> model;
  model.base.set_phi(20 * kPi / 180);
  const VectorX<double> z0 = RollAxisModel<double>::initial_guess();
  PhysicalFitOptions<double> fo;
  for (double y : {-0.05, 0.05})
    for (double z : {-0.05, 0.05}) fo.zn_candidates.push_back((VectorX<double>(2) << y, z).finished());
  const ModelCutoffChoice mc = choose_cutoff_by_model(L.raw, o, physical_validation_score(model, z0, fo));
  o.cutoff_hz = mc.cutoff_hz;
  CHECK(roll_fit(prepare_record(L.raw, o)).rms < 1.2 * L.noise);
}

TEST_CASE("settling time: a filter's step response is within the tolerance after it", "[preprocess][cutoff]") {
  for (double fc : {2.0, 20.0, 100.0}) {
    const auto f = signal::butter_lowpass(4, fc, 1000);
    const std::size_t n = settling_samples(f, 1e-3);
    std::vector<double> step(4 * n + 100, 1.0);
    const std::vector<double> y = signal::sosfilt(f, step);
    CHECK(std::abs(y[n - 1] - 1) > 1e-3);
    for (std::size_t k = n; k < y.size(); ++k) REQUIRE(std::abs(y[k] - 1) <= 1e-3);
  }
}

TEST_CASE("decimation filters out the noise above the new Nyquist frequency; pick_every does not", "[preprocess][decimate]") {
  std::mt19937_64 rng(5);
  std::normal_distribution<double> N(0, 1);
  RawRecord raw;
  const double fs = 1000;
  for (int k = 0; k < 20000; ++k) {
    const double t = k / fs;
    raw.time.push_back(t);
    raw.position.push_back(0.1 * std::sin(2 * kPi * 1.0 * t));
    raw.input.push_back(std::sin(2 * kPi * 1.0 * t) + 0.1 * N(rng));  // white noise of std 0.1
  }
  RecordOptions o;
  o.cutoff_hz = 20;
  o.decimate = 10;
  const PreparedRecord d = prepare_record(raw, o);
  o.decimate = 1;
  o.pick_every = 10;
  const PreparedRecord p = prepare_record(raw, o);
  CHECK(d.kept_sample_time == Approx(0.01));
  CHECK(p.kept_sample_time == Approx(0.01));
  const auto noise_std = [](const PreparedRecord& r) {
    double s = 0;
    for (Index k = 0; k < r.size(); ++k) {
      const double e = r.input(k) - std::sin(2 * kPi * r.time(k));
      s += e * e;
    }
    return std::sqrt(s / double(r.size()));
  };
  CHECK(noise_std(p) == Approx(0.1).epsilon(0.1));
  CHECK(noise_std(d) == Approx(0.1 * std::sqrt(0.08)).epsilon(0.15));  // passband 0.8 x 50 Hz of 500 Hz
  // The motion passes the anti-alias filter unchanged in its passband.
  for (Index k = 0; k < d.size(); k += 97) CHECK(d.motion.q(k) == Approx(0.1 * std::sin(2 * kPi * d.time(k))).margin(1e-4));
}

TEST_CASE("the idim-ls preset is the published IDIM-LS preprocessing of the discovery module", "[preprocess][idim]") {
  std::mt19937_64 rng(3);
  std::normal_distribution<double> N(0, 1);
  RawRecord raw;
  for (int k = 0; k < 5000; ++k) {
    const double t = k * 1e-3;
    raw.time.push_back(t);
    raw.position.push_back(0.1 * std::sin(2 * kPi * 0.7 * t) + 1e-6 * N(rng));
    raw.input.push_back(std::cos(2 * kPi * 0.7 * t) + 0.05 * N(rng));
  }
  RecordOptions o;
  o.preset = "idim-ls";
  o.decimate = 10;
  o.input_scale = 35.15;
  const PreparedRecord r = prepare_record(raw, o);
  const auto ref = discovery::preprocess_position_log(raw.position, raw.input, 1e-3, discovery::idim_ls_preprocessing(35.15));
  REQUIRE(r.size() == ref.m.size());
  CHECK(r.cutoff_hz == Approx(100));
  CHECK((r.motion.q - ref.m.q).cwiseAbs().maxCoeff() < 1e-12);
  CHECK((r.motion.qd - ref.m.qd).cwiseAbs().maxCoeff() < 1e-9);
  CHECK((r.motion.qdd - ref.m.qdd).cwiseAbs().maxCoeff() < 1e-6);
  CHECK((r.input - ref.u).cwiseAbs().maxCoeff() < 1e-9);
}

TEST_CASE("decimation: the model's columns are decimated like the input (parallel decimation)", "[preprocess][decimate]") {
  // A linear axis with exact Coulomb friction at 1 kHz, decimated by 10. The anti-alias filter
  // smooths the input's friction step; sign(qd) of the decimated qd keeps it sharp, so a fit on the
  // rows alone is biased. Through the record's observation map the fit recovers the truth.
  const double M = 2, Fv = 5, Fc = 1.5, off = 0.2;
  std::mt19937_64 rng(11);
  std::normal_distribution<double> N(0, 1);
  RawRecord raw;
  for (int k = 0; k < 20000; ++k) {
    const double t = k * 1e-3, w1 = 2 * kPi * 0.5, w2 = 2 * kPi * 1.3;
    const double q = 0.1 * std::sin(w1 * t) + 0.05 * std::sin(w2 * t);
    const double qd = 0.1 * w1 * std::cos(w1 * t) + 0.05 * w2 * std::cos(w2 * t);
    const double qdd = -0.1 * w1 * w1 * std::sin(w1 * t) - 0.05 * w2 * w2 * std::sin(w2 * t);
    raw.time.push_back(t);
    raw.position.push_back(q + 1e-7 * N(rng));
    raw.input.push_back(M * qdd + Fv * qd + Fc * (qd > 0 ? 1.0 : -1.0) + off + 0.01 * N(rng));
  }
  RecordOptions o;
  o.cutoff_hz = 50;
  o.decimate = 10;
  const PreparedRecord r = prepare_record(raw, o);
  REQUIRE(bool(r.observation));
  REQUIRE(r.observation.apply(r.observation.full.q).size() == r.size());
  // The map reproduces the rows' own motion: the same filter, edges and picking.
  CHECK((r.observation.apply(r.observation.full.qd) - r.motion.qd).cwiseAbs().maxCoeff() < 1e-12);
  AugmentedModel<LinearAxisModel<double>> model;  // exact sign
  const VectorX<double> z0 = VectorX<double>::Zero(4);
  const auto rows = fit_physical(model, r.motion, r.input, z0);
  PhysicalFitOptions<double> fo;
  fo.observation = r.observation;
  const auto par = fit_physical(model, r.motion, r.input, z0, fo);
  INFO("rows: Fv " << rows.zeta(1) << " Fc " << rows.zeta(2) << "; parallel: Fv " << par.zeta(1) << " Fc " << par.zeta(2));
  CHECK(par.zeta(0) == Approx(M).epsilon(0.01));
  CHECK(par.zeta(1) == Approx(Fv).epsilon(0.01));
  CHECK(par.zeta(2) == Approx(Fc).epsilon(0.01));
  CHECK(par.zeta(3) == Approx(off).margin(0.01));
  CHECK(std::abs(rows.zeta(2) - Fc) > 3 * std::abs(par.zeta(2) - Fc));
  // The correction leaves u - f_M(rows) equal to the observed residual: the noise, filtered.
  VectorX<double> truth(4);
  truth << M, Fv, Fc, off;
  const VectorX<double> c = observation_correction(model, truth, r.observation, r.motion);
  const VectorX<double> e = r.input - c - model.evaluate(r.motion, truth);
  const VectorX<double> e_rows = r.input - model.evaluate(r.motion, truth);
  INFO("rms with the correction " << rms(e) << ", without " << rms(e_rows));
  CHECK(rms(e) < 0.01);
  CHECK(rms(e_rows) > 3 * rms(e));
  // The model-based cut-off search scores a decimated record the same way: its cross-validated
  // residual is the observed residual's level, where the rows alone leave the friction step's bias.
  const double cv = physical_validation_score(model, z0)(r);
  PreparedRecord rows_only = r;
  rows_only.observation = {};
  const double cv_rows = physical_validation_score(model, z0)(rows_only);
  INFO("cross-validated rms through the map " << cv << ", on the rows alone " << cv_rows);
  CHECK(cv < 1.2 * rms(e));
  CHECK(cv_rows > 2 * cv);
}

TEST_CASE("preprocessing options: JSON round trip, resolved choices reproduce the samples", "[preprocess][json]") {
  const RollLog L = slow_roll_log(2);
  RecordOptions o;
  o.decimate = 2;
  o.input_scale = 1.5;
  o.time.max_gap_samples = 7;
  const PreparedRecord r = prepare_record(L.raw, o);
  const json::Value j = to_json(r.resolved_options());
  const RecordOptions back = record_options_from_json(json::parse(json::dump(j), "options.json"));
  CHECK(to_json(back) == j);
  CHECK(back.cutoff_hz == r.cutoff_hz);
  CHECK(back.edge_samples == long(r.edge_begin));
  const PreparedRecord again = prepare_record(L.raw, back);
  REQUIRE(again.size() == r.size());
  CHECK(again.motion.qdd == r.motion.qdd);
  CHECK(again.input == r.input);
  json::Value bad = j;
  bad["decimate"] = "ten";
  const std::string eb = error_of([&] { record_options_from_json(bad); });
  INFO(eb);
  CHECK(contains(eb, "preprocessing field 'decimate': expected a number"));
  json::Value missing = json::Value::object();
  CHECK(contains(error_of([&] { record_options_from_json(missing); }), "preset"));
  CHECK(r.describe().at("cutoff_reason").as_string().find("noise floor") != std::string::npos);
}

TEST_CASE("records are prepared one by one and joined at their seams", "[preprocess][records]") {
  const RollLog a = slow_roll_log(4), b = slow_roll_log(5);
  RecordOptions o;
  o.cutoff_hz = 5;
  const PreparedRecords all = prepare_records({a.raw, b.raw}, o);
  const PreparedRecord ra = prepare_record(a.raw, o), rb = prepare_record(b.raw, o);
  REQUIRE(all.motion.size() == ra.size() + rb.size());
  REQUIRE(all.motion.starts == std::vector<Index>{ra.size()});
  CHECK(all.motion.qdd.head(ra.size()) == ra.motion.qdd);
  CHECK(all.motion.qdd.tail(rb.size()) == rb.motion.qdd);
  CHECK(all.input.tail(rb.size()) == rb.input);
  RawRecord c = b.raw;
  c.source = "c.csv";
  for (double& t : c.time) t *= 1.01;
  CHECK(contains(error_of([&] { prepare_records({a.raw, c}, o); }), "c.csv: sample time"));
  CHECK_NOTHROW(prepare_records({a.raw, c}, o, 0.02));
}

TEST_CASE("a short, coarse record keeps most of its samples: the cut-off's settling fits the record", "[preprocess][cutoff]") {
  // 0.8 s at 5 kHz, slow motion on a coarse encoder: the noise floor asks for a very low cut-off,
  // whose settling time must not eat the record.
  RawRecord raw;
  for (int k = 0; k < 4000; ++k) {
    const double t = k / 5000.0;
    raw.time.push_back(t);
    raw.position.push_back(std::round(0.05 * std::sin(2 * kPi * 0.3 * t) / 5e-4) * 5e-4);
    raw.input.push_back(std::sin(2 * kPi * 0.3 * t));
  }
  const PreparedRecord r = prepare_record(raw, RecordOptions{});
  CHECK(r.size() >= 3000);
}

namespace {

// Held-out residual of the default (model-chosen) cut-off over the best fixed cut-off in hindsight,
// on one synthetic scenario of preprocess/robustness.hpp (training and independent test record).
double default_over_best(const robustness::Scenario& s, double* fc_default = nullptr) {
  const robustness::Result r = robustness::evaluate_scenario(s);
  INFO(s.name() << ": default " << r.dflt << " at " << r.fc_default << " Hz (fallback " << r.fallback << "), best " << r.best
                << " at " << r.fc_best << " Hz");
  REQUIRE(std::isfinite(r.best));
  if (fc_default) *fc_default = r.fc_default;
  return r.dflt / r.best;
}

robustness::Scenario linear_scenario(const char* traj, double fs, double duration, double resolution, double noise) {
  robustness::Scenario s;
  s.axis = "linear", s.traj = traj, s.fs = fs, s.duration = duration, s.resolution = resolution, s.pos_noise = noise;
  return s;
}

}  // namespace

TEST_CASE("model-chosen cut-off: a flat residual does not pull it down onto the training record's motion",
          "[preprocess][cutoff][model]") {
  // Slow sines on a coarse encoder: every cut-off above the motion gives the input noise, the
  // lowest of them sits just above the training record's sines and smooths the faster sines of
  // the test record (12.9x the best, the choice of the smallest residual alone).
  const double ratio = default_over_best(linear_scenario("sines", 200, 60, 1e-5, 0));
  CHECK(ratio < 1.2);
}

TEST_CASE("robustness scenarios: a short multisine reverses its velocity, so friction and offset are separable",
          "[preprocess][robustness]") {
  // 2,000 samples at 5 kHz (0.4 s): with components from 0.1 Hz the motion was a drift of one sign,
  // and the test record's error was the fit's arbitrary split of Coulomb friction and offset.
  for (std::uint64_t seed = 1; seed <= 5; ++seed) {
    robustness::Scenario s = linear_scenario("multisine", 5000, 0.4, 1e-8, 0);
    s.seed = seed;
    std::mt19937_64 rng(seed);
    const robustness::Motion1 m = robustness::trajectory(s, rng);
    const double up = double(std::count_if(m.qd.begin(), m.qd.end(), [](double v) { return v > 0; })) / double(m.qd.size());
    INFO("seed " << seed << ": velocity > 0 in " << 100 * up << " % of the samples");
    CHECK(up > 0.2);
    CHECK(up < 0.8);
  }
}

TEST_CASE("robustness scenarios (CI subset): the default cut-off is within 1.2x of the best in hindsight",
          "[preprocess][cutoff][robustness]") {
  for (const robustness::Scenario& s : robustness::scenarios(true, 1)) {
    INFO(s.name());
    CHECK(default_over_best(s) < 1.2);
  }
}

TEST_CASE("robustness scenarios: further test records are independent draws pooled beside the test record's figures",
          "[preprocess][robustness]") {
  const robustness::Scenario s = linear_scenario("p2p", 1000, 5, 1e-6, 0);
  const robustness::Log L = robustness::make_log(s, 2);
  REQUIRE(L.more.size() == 2);
  CHECK(L.more[0].position != L.test.position);
  CHECK(L.more[1].position != L.more[0].position);
  const robustness::Result alone = robustness::evaluate_scenario(s), pooled = robustness::evaluate_scenario(s, {}, {}, 2);
  // Without further records the pool is the test record; with them, its figures are unchanged.
  CHECK(alone.best_pooled == alone.best);
  CHECK(alone.dflt_pooled == alone.dflt);
  CHECK(alone.fc_best_pooled == alone.fc_best);
  CHECK(pooled.best == alone.best);
  CHECK(pooled.dflt == alone.dflt);
  CHECK(pooled.best_pooled != pooled.best);
  // oracle: the test record at another grid cut-off than its own best, so never below that best;
  // own: the pool at the test record's best, never below the pool's best (and the pool's best
  // itself where the pool is the test record).
  CHECK(pooled.oracle >= pooled.best);
  CHECK(pooled.own_pooled >= pooled.best_pooled);
  CHECK(alone.own_pooled == alone.best_pooled);
  CHECK(std::isfinite(pooled.best_pooled));
  // Further training records are draws of their own, and the fit on both changes the figures.
  const robustness::Log T = robustness::make_log(s, 0, 1);
  REQUIRE(T.training().size() == 2);
  CHECK(T.train_more[0].position != T.train.position);
  CHECK(T.train_more[0].position != T.test.position);
  const robustness::Result two = robustness::evaluate_scenario(s, {}, {}, 0, 1);
  CHECK(std::isfinite(two.best));
  CHECK(two.best != alone.best);
  CHECK(std::isfinite(two.dflt));
}

TEST_CASE("physical validation score: every block is held out once and the RMS pools them", "[preprocess][cutoff][model]") {
  // An exact linear-axis record with an alternating disturbance (orthogonal to the regressors, so
  // the fit ignores it) in the first tenth only: a score that holds out every block sees it as
  // RMS a / sqrt(10); one held-out fold that misses that block would see nothing.
  const Index n = 2000;
  const double a = 0.1, fs = 1000;
  PreparedRecord r;
  r.motion.q.resize(n), r.motion.qd.resize(n), r.motion.qdd.resize(n), r.input.resize(n);
  AugmentedModel<LinearAxisModel<double>> model;
  model.base.v_eps = 1e-3;
  VectorX<double> zeta(4);
  zeta << 2, 20, 1.5, 0.3;
  for (Index k = 0; k < n; ++k) {
    const double t = double(k) / fs, w = 2 * kPi * 0.7;
    r.motion.q(k) = 0.05 * std::sin(w * t), r.motion.qd(k) = 0.05 * w * std::cos(w * t);
    r.motion.qdd(k) = -0.05 * w * w * std::sin(w * t);
  }
  r.input = model.evaluate(r.motion, zeta);
  for (Index k = 0; k < n / 10; ++k) r.input(k) += k % 2 ? a : -a;
  const double s = physical_validation_score(model, VectorX<double>::Zero(4))(r);
  CHECK(s == Approx(a / std::sqrt(10.0)).epsilon(0.05));
}

TEST_CASE("physical validation score over several records: the same folds of each, one fit, one pooled RMS",
          "[preprocess][cutoff][model]") {
  // Two exact linear-axis records of different motion; the disturbance (as above) in the first
  // tenth of the second only. One record in a list scores as the record alone; the pair pools
  // the held-out samples of both: RMS a sqrt(n/10 / (2 n)) = a / sqrt(20).
  const Index n = 2000;
  const double a = 0.1, fs = 1000;
  AugmentedModel<LinearAxisModel<double>> model;
  model.base.v_eps = 1e-3;
  VectorX<double> zeta(4);
  zeta << 2, 20, 1.5, 0.3;
  const auto record = [&](double f_hz, double amp) {
    PreparedRecord r;
    r.motion.q.resize(n), r.motion.qd.resize(n), r.motion.qdd.resize(n);
    for (Index k = 0; k < n; ++k) {
      const double t = double(k) / fs, w = 2 * kPi * f_hz;
      r.motion.q(k) = amp * std::sin(w * t), r.motion.qd(k) = amp * w * std::cos(w * t);
      r.motion.qdd(k) = -amp * w * w * std::sin(w * t);
    }
    r.input = model.evaluate(r.motion, zeta);
    return r;
  };
  const PreparedRecord clean = record(0.7, 0.05);
  PreparedRecord disturbed = record(1.3, 0.03);
  for (Index k = 0; k < n / 10; ++k) disturbed.input(k) += k % 2 ? a : -a;
  const auto score = physical_validation_score(model, VectorX<double>::Zero(4));
  CHECK(score(std::vector<PreparedRecord>{disturbed}) == score(disturbed));
  CHECK(score(std::vector<PreparedRecord>{clean}) < 1e-6);
  CHECK(score(std::vector<PreparedRecord>{clean, disturbed}) == Approx(a / std::sqrt(20.0)).epsilon(0.05));
  CHECK(score(std::vector<PreparedRecord>{disturbed, clean}) == Approx(a / std::sqrt(20.0)).epsilon(0.05));
}

TEST_CASE("model-chosen cut-off: the highest cut-off within the tolerance of the smallest residual, at most 0.75 octaves up",
          "[preprocess][cutoff][model]") {
  // A score that is steep below 3 Hz and flat above (0.5 % per octave): the smallest residual is
  // at 3 Hz, the highest within 2 % four octaves above, at 48 Hz; the rise stops at 3 x 2^0.75 Hz.
  RawRecord raw;
  for (int k = 0; k < 20000; ++k) raw.time.push_back(k / 1000.0), raw.position.push_back(std::sin(k / 1000.0));
  const auto score = [](const PreparedRecord& r) {
    const double f = r.cutoff_hz;
    return f < 3 ? std::pow(3 / f, 4) : 1 + 0.005 * std::log2(f / 3);
  };
  const auto smallest_of = [](const ModelCutoffChoice& c) {
    double m = INFINITY;
    for (const CutoffScore& s : c.table) m = std::min(m, s.score);
    return m;
  };
  const auto score_at = [&](double fc) {
    RecordOptions o;
    o.cutoff_hz = fc;
    return score(prepare_record(raw, o));
  };
  const ModelCutoffChoice c = choose_cutoff_by_model(raw, RecordOptions{}, score);
  INFO(c.reason);
  CHECK(c.cutoff_hz > 3 * std::pow(2.0, 0.5));
  CHECK(c.cutoff_hz <= 3 * std::pow(2.0, 0.75) * 1.05);  // the grid point below the bound, 3 % off 3 Hz
  CHECK(score_at(c.cutoff_hz) <= 1.02 * smallest_of(c));
  ModelCutoffOptions far;
  far.max_rise_octaves = 8;
  const ModelCutoffChoice f = choose_cutoff_by_model(raw, RecordOptions{}, score, {}, far);
  INFO(f.reason);
  CHECK(f.cutoff_hz > 30);
  CHECK(f.cutoff_hz <= 48);
  CHECK(score_at(f.cutoff_hz) <= 1.02 * smallest_of(f));
}

TEST_CASE("model-chosen cut-off over several records: every record at each cut-off, the floor from the shortest",
          "[preprocess][cutoff][model]") {
  // Two records of 20,000 and 10,000 samples at 1 kHz. The score sees both at the same cut-off;
  // each record alone would be best at its own cut-off (2 and 30 Hz), the pair at their compromise.
  const auto sine = [](int n) {
    RawRecord raw;
    for (int k = 0; k < n; ++k) raw.time.push_back(k / 1000.0), raw.position.push_back(std::sin(k / 1000.0));
    return raw;
  };
  const std::vector<RawRecord> raws{sine(20000), sine(10000)};
  const auto bowl = [](double at, const PreparedRecord& r) { return 1 + std::pow(std::log2(r.cutoff_hz / at), 2); };
  std::size_t calls = 0;
  const auto pair = [&](const std::vector<PreparedRecord>& rs) {
    REQUIRE(rs.size() == 2);
    CHECK(rs[0].cutoff_hz == rs[1].cutoff_hz);
    CHECK(rs[1].size() < rs[0].size());
    ++calls;
    return bowl(2, rs[0]) + bowl(30, rs[1]);
  };
  ModelCutoffOptions mo;
  mo.extension_gain = 0;  // the grid alone
  const ModelCutoffChoice both = choose_cutoff_by_model(raws, RecordOptions{}, pair, {}, mo);
  INFO(both.reason);
  CHECK(calls == both.table.size());
  CHECK(both.cutoff_hz > 6);  // log-midpoint of 2 and 30 Hz: 7.7 Hz
  CHECK(both.cutoff_hz < 10);
  // The grid's floor is the shorter record's: settling at most a twentieth of 10,000 samples.
  double lowest = INFINITY;
  for (const CutoffScore& s : both.table) lowest = std::min(lowest, s.cutoff_hz);
  CHECK(lowest == Approx(cutoff_grid(1000, 10000).front()));
  const ModelCutoffChoice first = choose_cutoff_by_model(
      raws.front(), RecordOptions{}, [&](const PreparedRecord& r) { return bowl(2, r); }, {}, mo);
  CHECK(first.cutoff_hz < 3);
}

TEST_CASE("model-chosen cut-off: below the grid's floor only for a clear gain, and a note where the length limits it",
          "[preprocess][cutoff][model]") {
  // 20,000 samples at 1 kHz: the floor (settling a twentieth of the record) is 2.5 Hz, the extended
  // floor (an eighth) 1 Hz. A score with its minimum at 1.3 Hz, below the floor.
  RawRecord raw;
  for (int k = 0; k < 20000; ++k) raw.time.push_back(k / 1000.0), raw.position.push_back(std::sin(k / 1000.0));
  const double floor_hz = cutoff_grid(1000, 20000).front();
  REQUIRE(floor_hz > 2.4);
  const auto bowl = [](double depth) {
    return [depth](const PreparedRecord& r) { return 1 + depth * std::pow(std::log2(r.cutoff_hz / 1.3), 2); };
  };
  SECTION("a clear gain below the floor: the cut-off goes there, with the longer edges it costs") {
    const ModelCutoffChoice c = choose_cutoff_by_model(raw, RecordOptions{}, bowl(1.0));
    INFO(c.reason);
    CHECK(c.cutoff_hz < 1.6);
    CHECK(c.cutoff_hz > 1.0);
    CHECK(c.edge_samples > 1000);  // more than a twentieth of the record
    CHECK(c.limit.empty());        // the minimum lies inside the extended grid
  }
  SECTION("a small gain below the floor: the cut-off stays at the grid, and the reason says lower was tried") {
    const ModelCutoffChoice c = choose_cutoff_by_model(raw, RecordOptions{}, bowl(0.05));
    INFO(c.reason);
    CHECK(c.cutoff_hz >= floor_hz);
    CHECK(c.reason.find("lower cut-offs") != std::string::npos);
    CHECK(c.limit.empty());
  }
  SECTION("no extension allowed and the residual still falling at the floor: the choice says so") {
    ModelCutoffOptions mo;
    mo.extended_fraction = mo.settling_fraction;
    const ModelCutoffChoice c = choose_cutoff_by_model(raw, RecordOptions{}, bowl(1.0), {}, mo);
    INFO(c.reason);
    CHECK(c.cutoff_hz < 1.2 * floor_hz);
    CHECK(c.limit.find("longer record") != std::string::npos);
  }
}

TEST_CASE("derivative noise check: warns where inertia x acceleration noise dominates the residual, not elsewhere",
          "[preprocess][cutoff][model]") {
  // An exact linear-axis log (point-to-point moves, 1 kHz) on a coarse encoder: at 0.45 fs the
  // second difference of the quantised position swamps the input noise; at 20 Hz it does not.
  const robustness::Scenario s = linear_scenario("p2p", 1000, 20, 1e-5, 0);
  const robustness::Log L = robustness::make_log(s);
  AugmentedModel<LinearAxisModel<double>> model;
  model.base.v_eps = 1e-3;
  const auto at = [&](double fc) {
    RecordOptions o;
    o.dt = 1 / s.fs;
    o.cutoff_hz = fc;
    return check_derivative_noise(model, VectorX<double>::Zero(4), L.train, o);
  };
  const std::string high = at(450), low = at(20);
  INFO("450 Hz: " << high << "\n20 Hz: " << low);
  CHECK(high.find("derivative noise dominates") != std::string::npos);
  CHECK(low.empty());
}

TEST_CASE(
    "model-chosen cut-off: a record on which most fits fail gets a warning and is unreliable; one on which they succeed neither",
    "[preprocess][cutoff][model]") {
  RawRecord raw;
  for (int k = 0; k < 20000; ++k) raw.time.push_back(k / 1000.0), raw.position.push_back(std::sin(k / 1000.0));
  // Finite only on a narrow island of cut-offs, as when the physical fit fails on folds elsewhere.
  const auto island = [](const PreparedRecord& r) { return r.cutoff_hz > 40 && r.cutoff_hz < 80 ? 1.0 : INFINITY; };
  const ModelCutoffChoice bad = choose_cutoff_by_model(raw, RecordOptions{}, island);
  INFO(bad.reason);
  CHECK(bad.cutoff_hz > 40);
  CHECK(bad.cutoff_hz < 80);
  CHECK(bad.warning.find("barely identifies the model") != std::string::npos);
  CHECK_FALSE(bad.reliable());  // pgnn fit and discover then use the model-free rule
  const auto smooth = [](const PreparedRecord& r) { return 1 + std::pow(std::log2(r.cutoff_hz / 20), 2); };
  const ModelCutoffChoice good = choose_cutoff_by_model(raw, RecordOptions{}, smooth);
  CHECK(good.warning.empty());
  CHECK(good.reliable());
}
