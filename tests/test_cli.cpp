// The `pgnn` command-line tool, run as a child process: every bad-input case of the reliability
// issue (CSV logs, command line, unidentifiable data) gives a clear message, a non-zero exit code
// that is not a signal, and no output file; a tiny fit + eval round trip works; SIGINT during a
// fit saves a complete model and a report with "status": "interrupted".
#include <catch2/catch.hpp>

#include <pgnn/io/json.hpp>
#include <pgnn/io/model_file.hpp>
#include <pgnn/models/linear_axis_model.hpp>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

namespace fs = std::filesystem;

namespace {

const std::string kBinary = PGNN_BINARY_DIR "/examples/pgnn";

struct Run {
  int exit_code = -1;
  int signal = 0;
  std::string out, err;
};

std::string slurp(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

class TempDir {
public:
  TempDir() {
    static int counter = 0;
    path_ = fs::temp_directory_path() / ("pgnn_test_cli_" + std::to_string(::getpid()) + "_" + std::to_string(counter++));
    fs::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  std::string operator/(const std::string& name) const { return (path_ / name).string(); }
  std::string str() const { return path_.string(); }
  // Everything in the directory except the given inputs.
  std::vector<std::string> outputs(const std::vector<std::string>& inputs) const {
    std::vector<std::string> o;
    for (const auto& e : fs::recursive_directory_iterator(path_)) {
      const std::string n = e.path().filename().string();
      if (n == "out" || n == "stdout" || n == "stderr") continue;
      bool in = false;
      for (const auto& i : inputs) in = in || n == i;
      if (!in) o.push_back(n);
    }
    return o;
  }

private:
  fs::path path_;
};

pid_t spawn(const std::vector<std::string>& args, const std::string& out_file, const std::string& err_file) {
  std::vector<char*> argv;
  std::vector<std::string> all{kBinary};
  all.insert(all.end(), args.begin(), args.end());
  for (auto& a : all) argv.push_back(a.data());
  argv.push_back(nullptr);
  const pid_t pid = ::fork();
  if (pid == 0) {
    const int o = ::open(out_file.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    const int e = ::open(err_file.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (o < 0 || e < 0) ::_exit(127);
    ::dup2(o, 1);
    ::dup2(e, 2);
    ::execv(kBinary.c_str(), argv.data());
    ::_exit(127);
  }
  return pid;
}

Run finish(pid_t pid, const std::string& out_file, const std::string& err_file) {
  Run r;
  int status = 0;
  ::waitpid(pid, &status, 0);
  if (WIFEXITED(status)) r.exit_code = WEXITSTATUS(status);
  if (WIFSIGNALED(status)) r.signal = WTERMSIG(status);
  r.out = slurp(out_file);
  r.err = slurp(err_file);
  return r;
}

Run run(const TempDir& dir, const std::vector<std::string>& args) {
  const std::string o = dir / "stdout", e = dir / "stderr";
  return finish(spawn(args, o, e), o, e);
}

void write(const std::string& path, const std::string& text) {
  std::ofstream f(path, std::ios::binary);
  f << text;
}

// A linear axis moving both ways: u = M qdd + Fv qd + Fc sgn(qd) + offset + a small unmodelled term.
std::string synthetic_log(int n, double dt = 1e-3, const char* eol = "\n") {
  std::string s = std::string("t,q,u") + eol;
  char buf[128];
  for (int k = 0; k < n; ++k) {
    const double t = k * dt, w1 = 2 * M_PI * 0.7, w2 = 2 * M_PI * 1.9;
    const double q = 0.1 * std::sin(w1 * t) + 0.03 * std::sin(w2 * t);
    const double qd = 0.1 * w1 * std::cos(w1 * t) + 0.03 * w2 * std::cos(w2 * t);
    const double qdd = -0.1 * w1 * w1 * std::sin(w1 * t) - 0.03 * w2 * w2 * std::sin(w2 * t);
    const double u = 20 * qdd + 50 * qd + 5 * (qd > 0 ? 1 : -1) - 1 + 2 * std::sin(40 * q) + 0.05 * std::sin(997.0 * k);
    std::snprintf(buf, sizeof buf, "%.9g,%.12g,%.12g%s", t, q, u, eol);
    s += buf;
  }
  return s;
}

bool binary_present() {
  if (fs::exists(kBinary)) return true;
  WARN("the pgnn binary " << kBinary << " is not built; skipping (build the pgnn_cli target)");
  return false;
}

// Runs `pgnn fit` on a log given as text; expects a failure with each of the message parts.
void expect_fit_error(const std::string& csv, const std::vector<std::string>& extra, const std::vector<std::string>& parts,
                      int code = 1) {
  TempDir dir;
  write(dir / "log.csv", csv);
  std::vector<std::string> args{"fit", "--data", dir / "log.csv", "--out", dir / "model.json", "--method", "physical"};
  args.insert(args.end(), extra.begin(), extra.end());
  const Run r = run(dir, args);
  INFO("stderr: " << r.err);
  CHECK(r.signal == 0);
  CHECK(r.exit_code == code);
  for (const auto& p : parts) CHECK(r.err.find(p) != std::string::npos);
  CHECK(dir.outputs({"log.csv"}).empty());
}

}  // namespace

TEST_CASE("pgnn CLI: CSV log errors name the file, line, column and what was expected", "[cli][reliability]") {
  if (!binary_present()) return;
  const std::string good = synthetic_log(3000);
  SECTION("missing file") {
    TempDir dir;
    const Run r = run(dir, {"fit", "--data", dir / "nope.csv", "--out", dir / "m.json"});
    INFO(r.err);
    CHECK(r.exit_code == 1);
    CHECK(r.signal == 0);
    CHECK(r.err.find("nope.csv: cannot open file") != std::string::npos);
    CHECK(dir.outputs({}).empty());
  }
  SECTION("unreadable file (a directory)") {
    TempDir dir;
    fs::create_directories(dir / "log.csv");
    const Run r = run(dir, {"fit", "--data", dir / "log.csv", "--out", dir / "m.json"});
    CHECK(r.exit_code == 1);
    CHECK(r.err.find("is a directory") != std::string::npos);
  }
  SECTION("empty file") { expect_fit_error("", {}, {"log.csv: empty file", "expected a header line"}); }
  SECTION("header only") { expect_fit_error("t,q,u\n", {}, {"log.csv: no data rows"}); }
  SECTION("named column absent") {
    expect_fit_error(good, {"--position", "pos"}, {"log.csv: line 1: no position column 'pos'", "t, q, u", "--position"});
    expect_fit_error(good, {"--input", "force"}, {"no input column 'force'"});
    expect_fit_error(good, {"--time", "time"}, {"no time column 'time'", "--dt"});
  }
  SECTION("duplicated column name") {
    expect_fit_error("t,q,q\n0,1,2\n", {}, {"log.csv:1:3: duplicated column name 'q'"});
  }
  SECTION("value not a number") {
    std::string bad = good;
    bad.replace(bad.find("\n", 10) + 1, 1, "x");  // first field of data row 2 (line 3)
    expect_fit_error(bad, {}, {"log.csv:3:1: column 't': expected a number, got 'x"});
  }
  SECTION("NaN and Inf values") {
    expect_fit_error("t,q,u\n0,nan,1\n", {}, {"log.csv:2:2: column 'q': expected a finite number, got 'nan'"});
    expect_fit_error("t,q,u\n0,1,-inf\n", {}, {"log.csv:2:3: column 'u': expected a finite number, got '-inf'"});
  }
  SECTION("wrong number of fields") {
    expect_fit_error("t,q,u\n0,1,2\n0.001,1\n", {}, {"log.csv:3: expected 3 fields (t, q, u), got 2"});
  }
  SECTION("absurd values") {
    expect_fit_error("t,q,u\n0,1e300,2\n", {}, {"log.csv:2:2: column 'q': expected a number within"});
  }
  SECTION("time going backwards or a long gap (jitter, dropped and doubled samples are repaired)") {
    expect_fit_error("t,q,u\n0,0,0\n0.002,0,0\n0.001,0,0\n", {}, {"column 't': time goes backwards at data row 3 (line 4)"});
    expect_fit_error("t,q,u\n0,0,0\n0.001,0,0\n0.002,0,0\n0.0035,0,0\n0.0045,0,0\n0.0125,0,0\n", {},
                     {"column 't': a gap of 0.008 s (8 sample times", "data row 6 (line 7)"});
  }
  SECTION("too few samples for the filter, the edges or the split") {
    expect_fit_error(synthetic_log(50), {}, {"log.csv: too few samples: 50 data rows", "--edge-samples"});
    expect_fit_error(synthetic_log(12), {"--edge-samples", "0", "--filter-order", "0"},
                     {"log.csv: split: the record of 12 samples is too short"});
  }
  SECTION("cut-off above the Nyquist frequency") {
    expect_fit_error(good, {"--cutoff", "600"}, {"cut-off 600 Hz: expected a cut-off below the Nyquist frequency 500 Hz"});
  }
}

TEST_CASE("pgnn CLI: CRLF line endings and a UTF-8 BOM are accepted", "[cli][reliability]") {
  if (!binary_present()) return;
  TempDir dir;
  write(dir / "log.csv", "\xEF\xBB\xBF" + synthetic_log(3000, 1e-3, "\r\n"));
  const Run r = run(dir, {"fit", "--data", dir / "log.csv", "--out", dir / "m.json", "--method", "physical", "--quiet"});
  INFO(r.err);
  CHECK(r.exit_code == 0);
  CHECK(fs::exists(dir / "m.json"));
  CHECK(fs::exists(dir / "m.report.json"));
}

TEST_CASE("pgnn CLI: data that cannot identify the model get an identifiability report", "[cli][reliability]") {
  if (!binary_present()) return;
  SECTION("no motion") {
    std::string csv = "t,q,u\n";
    for (int k = 0; k < 1000; ++k) csv += std::to_string(k * 1e-3) + ",0.5,1\n";
    expect_fit_error(csv, {}, {"cannot identify the physical model", "not identifiable", "M"});
  }
  SECTION("motion in one direction only") {
    std::string csv = "t,q,u\n";
    char buf[96];
    for (int k = 0; k < 2000; ++k) {
      const double t = k * 1e-3;
      std::snprintf(buf, sizeof buf, "%.6f,%.12g,%.12g\n", t, 0.1 * t + 0.01 * std::sin(3 * t), 1.0 + std::cos(3 * t));
      csv += buf;
    }
    expect_fit_error(csv, {}, {"cannot identify the physical model", "free direction", "dFc", "doffset"});
  }
}

TEST_CASE("pgnn CLI: command-line errors print a usage message", "[cli][reliability]") {
  if (!binary_present()) return;
  TempDir dir;
  write(dir / "log.csv", synthetic_log(3000));
  const std::vector<std::string> base{"fit", "--data", dir / "log.csv", "--out", dir / "m.json"};
  auto expect_usage = [&](std::vector<std::string> extra, const std::vector<std::string>& parts, bool with_base = true) {
    std::vector<std::string> args = with_base ? base : std::vector<std::string>{};
    args.insert(args.end(), extra.begin(), extra.end());
    const Run r = run(dir, args);
    INFO("args:" << [&] { std::string s; for (auto& a : args) s += " " + a; return s; }() << "\nstderr: " << r.err);
    CHECK(r.signal == 0);
    CHECK(r.exit_code == 2);
    CHECK(r.err.find("usage: pgnn") != std::string::npos);
    for (const auto& p : parts) CHECK(r.err.find(p) != std::string::npos);
    CHECK(dir.outputs({"log.csv"}).empty());
  };
  expect_usage({"--lamda", "0.1"}, {"unknown option '--lamda'", "did you mean --lambda?"});
  expect_usage({"--out"}, {"--out: given more than once"});
  expect_usage({"fit", "--data", dir / "log.csv", "--out"}, {"--out: missing value (expected FILE)"}, false);
  expect_usage({"--batch-size", "--quiet"}, {"--batch-size: missing value"});
  expect_usage({"--lambda", "-1"}, {"--lambda: expected a number > 0", "got '-1'"});
  expect_usage({"--lambda", "abc"}, {"--lambda: expected a finite number"});
  expect_usage({"--batch-size", "0"}, {"--batch-size: expected an integer in [1,", "got '0'"});
  expect_usage({"--patience", "2.5"}, {"--patience: expected an integer"});
  expect_usage({"--train", "0.8", "--validation", "0.1", "--test", "0.2"}, {"expected fractions that sum to 1", "= 1.1"});
  expect_usage({"--method", "pgnn-ls", "--lambda", "0.1"}, {"--lambda: goes with --method pgnn-op only"});
  expect_usage({"--method", "magic"}, {"--method: expected one of physical|pgnn-ls|pgnn-op, got 'magic'"});
  expect_usage({"--learning-rate", "inf"}, {"--learning-rate: expected a finite number"});
  expect_usage({"--hidden", "30,0"}, {"--hidden: expected comma-separated layer widths"});
  expect_usage({"--quiet=yes"}, {"--quiet: is a flag and takes no value"});
  expect_usage({"stray"}, {"unexpected argument 'stray'"});
  expect_usage({"--features", "reference"}, {"--features: reference needs the reference column"});
  expect_usage({"fit", "--data", dir / "log.csv"}, {"--out: missing"}, false);
  expect_usage({"fit", "--out", dir / "m.json"}, {"--data: missing"}, false);
  expect_usage({"eval", "--data", dir / "log.csv", "--out", dir / "f.csv"}, {"--model: missing"}, false);

  SECTION("unknown command and --help, --version") {
    Run r = run(dir, {"frobnicate"});
    CHECK(r.exit_code == 2);
    CHECK(r.err.find("unknown command 'frobnicate'") != std::string::npos);
    r = run(dir, {"--version"});
    CHECK(r.exit_code == 0);
    CHECK(r.out.find("pgnn 0.") == 0);
    r = run(dir, {"fit", "--help"});
    CHECK(r.exit_code == 0);
    for (const char* opt : {"--data", "--time", "--dt", "--position", "--input", "--reference", "--position-unit",
                            "--input-scale", "--filter-order", "--cutoff", "--edge-samples", "--decimate", "--features",
                            "--method", "--model", "--phi", "--lambda", "--hidden", "--learning-rate", "--batch-size",
                            "--patience", "--eval-interval", "--max-iterations", "--seed", "--train", "--validation",
                            "--test", "--split", "--out", "--report", "--plot", "--quiet"})
      CHECK(r.out.find(opt) != std::string::npos);
    r = run(dir, {"eval", "--help"});
    CHECK(r.exit_code == 0);
    CHECK(r.out.find("--model FILE") != std::string::npos);
  }
}

TEST_CASE("pgnn CLI: a tiny fit and eval round trip", "[cli]") {
  if (!binary_present()) return;
  TempDir dir;
  write(dir / "log.csv", synthetic_log(3000));
  Run r = run(dir, {"fit", "--data", dir / "log.csv", "--out", dir / "model.json", "--max-iterations", "300",
                    "--hidden", "8,8", "--learning-rate", "3e-3", "--plot", dir / "plots", "--progress-every", "0"});
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  CHECK(r.err.find("iter ") != std::string::npos);  // progress lines on a non-terminal stderr
  CHECK(r.err.find("ETA") != std::string::npos);
  const auto ff = pgnn::load_model<pgnn::LinearAxisModel<double>>(dir / "model.json", 1e-3);
  CHECK(ff.method == "pgnn-op");
  CHECK(ff.has_network());
  CHECK(ff.zeta(0) == Approx(20).epsilon(0.1));
  const pgnn::json::Value rep = pgnn::json::parse_file(dir / "model.report.json");
  CHECK(rep.at("status").as_string() == "ok");
  CHECK(rep.at("method").as_string() == "pgnn-op");
  // Edges: the filter's settling time at the chosen cut-off, dropped at both ends.
  const double edge = rep.at("data").at("preprocessing").at("edge_begin").as_number();
  CHECK(edge > 2);
  CHECK(rep.at("samples").as_number() == 3000 - 2 * edge);
  for (const char* k : {"ma", "rms", "inf", "relative"}) CHECK(rep.at("residual").at(k).as_number() >= 0);
  CHECK(rep.at("residual").at("relative").as_number() < 0.2);
  CHECK(rep.at("rms_fc").as_number() >= 0);
  CHECK(rep.at("split").at("train").as_number() > 2000);
  CHECK(rep.at("parameters").at("M").as_number() > 0);
  CHECK(rep.at("data").at("features").as_string() == "measured");
  CHECK(rep.at("data").at("preprocessing").at("options").at("filter_order").as_number() == 4);
  for (const char* f : {"fit.csv", "fit.gp", "residual.csv", "loss.csv"}) CHECK(fs::exists(dir / ("plots/" + std::string(f))));

  r = run(dir, {"eval", "--model", dir / "model.json", "--data", dir / "log.csv", "--out", dir / "ff.csv", "--quiet"});
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  const std::string csv = slurp(dir / "ff.csv");
  CHECK(csv.rfind("t,f,f_M,f_C\n", 0) == 0);
  CHECK(std::count(csv.begin(), csv.end(), '\n') == 3000 - 2 * edge + 1);
  const pgnn::json::Value ev = pgnn::json::parse_file(dir / "ff.report.json");
  CHECK(ev.at("residual").at("relative").as_number() < 0.2);
  CHECK(ev.at("method").as_string() == "pgnn-op");

  // A trajectory without an input column: no norms.
  std::string traj = "t,q\n";
  for (int k = 0; k < 500; ++k) traj += std::to_string(k * 1e-3) + "," + std::to_string(0.1 * std::sin(k * 1e-3 * 4)) + "\n";
  write(dir / "traj.csv", traj);
  r = run(dir, {"eval", "--model", dir / "model.json", "--data", dir / "traj.csv", "--out", dir / "ft.csv", "--quiet"});
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  CHECK(pgnn::json::parse_file(dir / "ft.report.json").at("residual").is_null());

  // Eval errors: a garbage model file, and a model trained at another sample time.
  write(dir / "garbage.json", "\x01\x02not json");
  r = run(dir, {"eval", "--model", dir / "garbage.json", "--data", dir / "log.csv", "--out", dir / "g.csv"});
  CHECK(r.exit_code == 1);
  CHECK(r.signal == 0);
  CHECK(r.err.find("garbage.json:1:1: expected") != std::string::npos);
  CHECK(!fs::exists(dir / "g.csv"));
  r = run(dir, {"eval", "--model", dir / "model.json", "--data", dir / "log.csv", "--dt", "0.002", "--time", "t",
                "--out", dir / "g.csv"});
  CHECK(r.exit_code == 2);  // --time and --dt together
  r = run(dir, {"eval", "--model", dir / "model.json", "--data", dir / "log.csv", "--dt", "0.002", "--out", dir / "g.csv"});
  CHECK(r.exit_code == 1);
  CHECK(r.err.find("the model was trained at Ts = 0.001") != std::string::npos);
  CHECK(!fs::exists(dir / "g.csv"));
}

TEST_CASE("pgnn CLI: training divergence is reported with the setting to change", "[cli][reliability]") {
  if (!binary_present()) return;
  TempDir dir;
  write(dir / "log.csv", synthetic_log(3000));
  const Run r = run(dir, {"fit", "--data", dir / "log.csv", "--out", dir / "m.json", "--method", "pgnn-ls",
                          "--learning-rate", "1e200", "--quiet"});
  INFO(r.err);
  CHECK(r.signal == 0);
  CHECK(r.exit_code == 3);
  CHECK(r.err.find("diverged") != std::string::npos);
  CHECK(r.err.find("--learning-rate") != std::string::npos);
  const pgnn::json::Value rep = pgnn::json::parse_file(dir / "m.report.json");
  CHECK(rep.at("status").as_string() == "diverged");
  CHECK_NOTHROW(pgnn::load_model<pgnn::LinearAxisModel<double>>(dir / "m.json"));
}

TEST_CASE("pgnn CLI: SIGINT during a fit saves the best model so far and says so", "[cli][reliability][signal]") {
  if (!binary_present()) return;
  TempDir dir;
  write(dir / "log.csv", synthetic_log(3000));
  const std::string o = dir / "stdout", e = dir / "stderr";
  const pid_t pid = spawn({"fit", "--data", dir / "log.csv", "--out", dir / "model.json", "--max-iterations",
                           "1000000000", "--patience", "1000000000", "--eval-interval", "20", "--progress-every", "0"},
                          o, e);
  REQUIRE(pid > 0);
  // Wait until training has started (the first progress line), then interrupt.
  bool started = false;
  for (int i = 0; i < 1000 && !started; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
    started = slurp(e).find("iter ") != std::string::npos;
  }
  REQUIRE(started);
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  ::kill(pid, SIGINT);
  const Run r = finish(pid, o, e);
  INFO(r.err);
  CHECK(r.signal == 0);
  CHECK(r.exit_code == 130);
  CHECK(r.err.find("interrupted") != std::string::npos);
  const auto ff = pgnn::load_model<pgnn::LinearAxisModel<double>>(dir / "model.json");
  CHECK(ff.has_network());
  const pgnn::json::Value rep = pgnn::json::parse_file(dir / "model.report.json");
  CHECK(rep.at("status").as_string() == "interrupted");
  CHECK(rep.at("training").at("stop_reason").as_string() == "interrupted");
  for (const auto& f : dir.outputs({"log.csv"})) CHECK(f.find(".tmp") == std::string::npos);
}
