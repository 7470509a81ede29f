// The CLI's data loader (examples/cli/data.hpp) over the library's preprocessing, in-process: a PC
// loop's jittered log with a dropped and a doubled sample loads (the old 1 % step check refused
// it), two logs of one loop load together, --decimate filters and --pick-every does not, the
// idim-ls preset, and the choices are reported in describe(). --split-at-gaps: a log with a gap is
// the records its pieces give as separate files, short pieces are reported, nothing is repaired
// across a gap.
#include <catch2/catch.hpp>

#include "../examples/cli/data.hpp"
#include "support/test_support.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include <unistd.h>

namespace fs = std::filesystem;
using namespace pgnn;
using pgnn_test::error_of;

namespace {

constexpr double kPi = 3.14159265358979323846;

struct TempDir {
  fs::path path;
  TempDir() {
    static int counter = 0;
    path = fs::temp_directory_path() / ("pgnn_test_cli_data_" + std::to_string(::getpid()) + "_" + std::to_string(counter++));
    fs::create_directories(path);
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
  std::string operator/(const std::string& n) const { return (path / n).string(); }
};

// A log of n rows at step dt with timestamp jitter; rows listed in `drop` are left out, rows in
// `twice` written twice.
std::string log_text(std::size_t n, double dt, double jitter, std::uint64_t seed, const std::vector<std::size_t>& drop = {},
                     const std::vector<std::size_t>& twice = {}) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> J(-jitter, jitter);
  std::normal_distribution<double> N(0, 1);
  std::string s = "time,q,u\n";
  char b[160];
  for (std::size_t k = 0; k < n; ++k) {
    const double t = double(k) * dt;
    const double q = 0.3 * std::sin(2 * kPi * 0.4 * t) + 0.1 * std::sin(2 * kPi * 1.3 * t);
    const double u = 2.0 * (-0.3 * std::pow(2 * kPi * 0.4, 2) * std::sin(2 * kPi * 0.4 * t)) + 0.05 * N(rng);
    std::snprintf(b, sizeof b, "%.9f,%.9g,%.9g\n", t + J(rng) * dt, std::round(q / 1e-5) * 1e-5, u);
    if (std::find(drop.begin(), drop.end(), k) != drop.end()) continue;
    s += b;
    if (std::find(twice.begin(), twice.end(), k) != twice.end()) s += b;
  }
  return s;
}

void write(const std::string& path, const std::string& text) { std::ofstream(path, std::ios::binary) << text; }

cli::DataOptions options_for(const std::string& file) {
  cli::DataOptions o;
  o.file = file;
  o.time_column = "time";
  return o;
}

}  // namespace

TEST_CASE("cli data: a jittered PC-loop log with a dropped and a doubled sample is repaired and reported", "[cli][data]") {
  TempDir dir;
  // 2.0003 ms median step with +-0.3 % jitter and one step 1.04 % long, as the pendulum logs.
  std::string text = log_text(3000, 2.0003e-3, 0.003, 1, {1200}, {2100});
  write(dir / "p.csv", text);
  const cli::LoadedData d = cli::load_data(options_for(dir / "p.csv"));
  const auto& rep = d.prepared.time_report;
  CHECK(rep.dropped == 1);
  CHECK(rep.doubled == 1);
  CHECK(rep.resampled);
  CHECK(d.sample_time == Approx(2.0003e-3).epsilon(1e-4));
  const json::Value j = d.describe();
  const std::string summary = j.at("preprocessing").at("time_grid").at("summary").as_string();
  CHECK(summary.find("1 doubled sample(s) removed") != std::string::npos);
  CHECK(summary.find("1 dropped sample(s) filled by interpolation (first before data row 1201)") != std::string::npos);
  CHECK(j.at("preprocessing").at("warnings").size() == 1);
  // The choices round-trip and reproduce the samples.
  const preprocess::RecordOptions back = preprocess::record_options_from_json(j.at("preprocessing").at("resolved"));
  cli::DataOptions again = options_for(dir / "p.csv");
  again.cutoff_hz = back.cutoff_hz;
  again.edge_samples = back.edge_samples;
  CHECK(cli::load_data(again).motion.qdd == d.motion.qdd);
}

TEST_CASE("cli data: two logs of one loop whose median steps differ in the 5th digit load together", "[cli][data]") {
  TempDir dir;
  write(dir / "a.csv", log_text(4000, 0.99998e-3, 0, 2));
  write(dir / "b.csv", log_text(3000, 1.00001e-3, 0, 3));
  cli::DataOptions o = options_for(dir / "a.csv");
  const cli::LoadedData d = cli::load_records(o, {dir / "a.csv", dir / "b.csv"});
  REQUIRE(d.motion.starts.size() == 1);
  CHECK(d.motion.size() == d.input.size());
  CHECK(d.time.size() == d.motion.size());
  write(dir / "c.csv", log_text(3000, 1.01e-3, 0, 4));
  try {
    cli::load_records(o, {dir / "a.csv", dir / "c.csv"});
    FAIL("expected a sample-time error");
  } catch (const Error& e) {
    CHECK(std::string(e.what()).find("c.csv: sample time") != std::string::npos);
    CHECK(std::string(e.what()).find("more than the tolerance 0.1 % (--sample-time-tolerance)") != std::string::npos);
  }
  o.sample_time_tolerance = 0.02;
  CHECK_NOTHROW(cli::load_records(o, {dir / "a.csv", dir / "c.csv"}));
}

TEST_CASE("cli data: --decimate filters, --pick-every picks, --preset idim-ls", "[cli][data]") {
  TempDir dir;
  write(dir / "a.csv", log_text(6000, 1e-3, 0, 5));
  cli::DataOptions o = options_for(dir / "a.csv");
  o.cutoff_hz = 20;
  o.decimate = 10;
  const cli::LoadedData dec = cli::load_data(o);
  o.decimate = 1;
  o.pick_every = 10;
  const cli::LoadedData pick = cli::load_data(o);
  CHECK(dec.kept_sample_time == Approx(0.01));
  CHECK(pick.kept_sample_time == Approx(0.01));
  // The input noise (std 0.05, white up to 500 Hz) is cut to the 40 Hz passband by --decimate only.
  const auto noise = [](const cli::LoadedData& d) {
    double s = 0;
    for (Index k = 0; k < d.size(); ++k) {
      const double t = d.time(k);
      const double e = d.input(k) - 2.0 * (-0.3 * std::pow(2 * kPi * 0.4, 2) * std::sin(2 * kPi * 0.4 * t));
      s += e * e;
    }
    return std::sqrt(s / double(d.size()));
  };
  CHECK(noise(pick) > 0.04);
  CHECK(noise(dec) < 0.02);
  o.pick_every = 1;
  o.preset = "idim-ls";
  o.decimate = 10;
  o.cutoff_hz = 0;
  const cli::LoadedData idim = cli::load_data(o);
  CHECK(idim.cutoff_hz == Approx(100));
  CHECK(idim.describe().at("preprocessing").at("derivatives").as_string().find("diffcent") != std::string::npos);
}

namespace {

// The lines of a log's text, each with its newline.
std::vector<std::string> lines_of(const std::string& text) {
  std::vector<std::string> l;
  for (std::size_t a = 0, b; a < text.size(); a = b + 1) {
    b = text.find('\n', a);
    l.push_back(text.substr(a, b - a + 1));
  }
  return l;
}

// The header and data rows [begin, end) (0-based) of a log's lines.
std::string rows_of(const std::vector<std::string>& lines, std::size_t begin, std::size_t end) {
  std::string s = lines.front();
  for (std::size_t i = begin; i < end; ++i) s += lines[1 + i];
  return s;
}

std::vector<std::size_t> range(std::size_t begin, std::size_t end) {
  std::vector<std::size_t> r;
  for (std::size_t i = begin; i < end; ++i) r.push_back(i);
  return r;
}

bool has(const std::string& s, const std::string& part) { return s.find(part) != std::string::npos; }

}  // namespace

TEST_CASE("cli data: --split-at-gaps gives a log with a gap the records of its pieces as separate files", "[cli][data][split]") {
  TempDir dir;
  // 3000 rows at 1 ms with jitter; samples 1400-1549 lost: a gap of 151 sample times after data row 1400.
  const std::vector<std::string> lines = lines_of(log_text(3000, 1e-3, 0.003, 7, range(1400, 1550)));
  REQUIRE(lines.size() == 1 + 2850);
  write(dir / "gap.csv", rows_of(lines, 0, 2850));
  write(dir / "a.csv", rows_of(lines, 0, 1400));
  write(dir / "b.csv", rows_of(lines, 1400, 2850));
  cli::DataOptions o = options_for(dir / "gap.csv");
  const std::string refused = error_of([&] { cli::load_file(o); });
  CHECK(has(refused, "gap.csv: column 'time': a gap of"));
  CHECK(has(refused, "before data row 1401 (line 1402)"));
  CHECK(has(refused, "(split the log there, or pass --split-at-gaps)"));

  o.split_at_gaps = true;
  const cli::LoadedFile f = cli::load_file(o);
  REQUIRE(f.records.size() == 2);
  REQUIRE(f.split);
  CHECK(f.records[0].options.file == dir / "gap.csv" + " rows 1-1400");
  CHECK(f.records[1].options.file == dir / "gap.csv" + " rows 1401-2850");
  // Each piece is prepared as the same rows in a file of their own: its own grid, cut-off, edges.
  const char* part[2] = {"a.csv", "b.csv"};
  for (int i = 0; i < 2; ++i) {
    INFO(part[i]);
    const cli::LoadedData& piece = f.records[std::size_t(i)];
    const cli::LoadedData file = cli::load_data(options_for(dir / part[i]));
    CHECK(piece.sample_time == file.sample_time);
    CHECK(piece.cutoff_hz == file.cutoff_hz);
    CHECK(piece.prepared.edge_begin == file.prepared.edge_begin);
    CHECK(piece.motion.q == file.motion.q);
    CHECK(piece.motion.qd == file.motion.qd);
    CHECK(piece.motion.qdd == file.motion.qdd);
    CHECK(piece.input == file.input);
    CHECK(piece.time == file.time);
    CHECK(piece.describe().at("split_from").as_string() == dir / "gap.csv");
  }
  const json::Value j = f.split->describe();
  REQUIRE(j.at("breaks").size() == 1);
  CHECK(j.at("breaks").at(0).at("kind").as_string() == "gap");
  CHECK(j.at("breaks").at(0).at("line").as_number() == 1402);
  CHECK(j.at("breaks").at(0).at("sample_times").as_number() == 151);
  CHECK(j.at("records").size() == 2);
  CHECK(j.at("dropped").size() == 0);
  CHECK(has(f.split->notes().at(0), "gap.csv: --split-at-gaps: 2 pieces at 1 break of the time column; 2 kept as records"));
  // Joined (eval, discover): one seam, between the pieces.
  const cli::LoadedData joined = cli::join_file(f, o.sample_time_tolerance);
  CHECK(joined.options.file == dir / "gap.csv");
  CHECK(joined.motion.starts == std::vector<Index>{f.records[0].size()});
  CHECK(joined.size() == f.records[0].size() + f.records[1].size());
}

TEST_CASE("cli data: --split-at-gaps reports the pieces too short to be records; none left is an error", "[cli][data][split]") {
  TempDir dir;
  // Gaps after the first 20 rows and before the last 20: pieces of rows 1-20, 21-2860, 2861-2880.
  std::vector<std::size_t> lost = range(20, 120);
  for (std::size_t k : range(2960, 2980)) lost.push_back(k);
  write(dir / "gap.csv", log_text(3000, 1e-3, 0, 8, lost));
  cli::DataOptions o = options_for(dir / "gap.csv");
  o.cutoff_hz = 20;
  o.split_at_gaps = true;
  const cli::LoadedFile f = cli::load_file(o);
  REQUIRE(f.records.size() == 1);
  CHECK(f.records[0].options.file == dir / "gap.csv" + " rows 21-2860");
  REQUIRE(f.split->dropped.size() == 2);
  const std::vector<std::string> w = f.split->warnings();
  CHECK(has(w.at(0), "gap.csv rows 1-20 (lines 2-21): 20 sample(s), expected at least"));
  CHECK(has(w.at(0), "dropped at each end (the filters' settling time)"));
  CHECK(has(w.at(0), "too short to be a record, dropped (--split-at-gaps)"));
  CHECK(has(w.at(1), "gap.csv rows 2861-2880 (lines 2862-2881): 20 sample(s)"));
  const json::Value d = f.split->describe().at("dropped");
  CHECK(d.at(1).at("rows").at(0).as_number() == 2861);
  CHECK(d.at(1).at("rows").at(1).as_number() == 2880);
  CHECK(d.at(1).at("samples").as_number() == 20);

  // Nothing long enough: refused, naming every piece and what a record needs.
  write(dir / "short.csv", log_text(700, 1e-3, 0, 9, range(300, 400)));
  o.file = dir / "short.csv";
  o.cutoff_hz = 5;  // settling longer than a third of a piece
  const std::string e = error_of([&] { cli::load_file(o); });
  CHECK(has(e, "short.csv: --split-at-gaps: none of the 2 pieces between the 1 break(s) of the time column is long enough"));
  CHECK(has(e, "short.csv rows 1-300 (lines 2-301): 300 sample(s), expected at least"));
  CHECK(has(e, "short.csv rows 301-600 (lines 302-601)"));
}

TEST_CASE("cli data: --split-at-gaps repairs missing values within a piece, never from rows across the gap",
          "[cli][data][split]") {
  TempDir dir;
  std::vector<std::string> lines = lines_of(log_text(3000, 1e-3, 0, 10, range(1400, 1550)));
  // The position of the last row before the gap is missing: a trailing row of its piece.
  std::string& row = lines[1400];
  const std::size_t a = row.find(','), b = row.find(',', a + 1);
  row = row.substr(0, a + 1) + row.substr(b);
  write(dir / "gap.csv", rows_of(lines, 0, 2850));
  cli::DataOptions o = options_for(dir / "gap.csv");
  o.split_at_gaps = true;
  const cli::LoadedFile f = cli::load_file(o);
  REQUIRE(f.records.size() == 2);
  CHECK(f.records[0].rows == 1399);
  CHECK(f.records[1].rows == 1450);
  REQUIRE(f.records[0].prepared.warnings.size() >= 1);
  CHECK(has(f.records[0].prepared.warnings.front(), "rows 1-1400: missing values: the last 1 row(s) dropped"));
}
