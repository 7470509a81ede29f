// The CLI's data loader (examples/cli/data.hpp) over the library's preprocessing, in-process: a PC
// loop's jittered log with a dropped and a doubled sample loads (the old 1 % step check refused
// it), two logs of one loop load together, --decimate filters and --pick-every does not, the
// idim-ls preset, and the choices are reported in describe().
#include <catch2/catch.hpp>

#include "../examples/cli/data.hpp"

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
