// The `pgnn` command-line tool, run as a child process: every bad-input case of the reliability
// issue (CSV logs, command line, unidentifiable data) gives a clear message, a non-zero exit code
// that is not a signal, and no output file; a tiny fit + eval round trip works; SIGINT during a
// fit saves a complete model and a report with "status": "interrupted".
#include <catch2/catch.hpp>

#include <pgnn/discovery/controller_view.hpp>
#include <pgnn/io/json.hpp>
#include <pgnn/io/model_file.hpp>
#include <pgnn/models/linear_axis_model.hpp>
#include <pgnn/preprocess/robustness.hpp>

#include <algorithm>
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

// The training record of a robustness_eval scenario as a t,q,u CSV.
std::string scenario_log(const pgnn::preprocess::robustness::Scenario& s) {
  const pgnn::preprocess::RawRecord raw = pgnn::preprocess::robustness::make_record(s, 0);
  std::string text = "t,q,u\n";
  char buf[96];
  for (std::size_t k = 0; k < raw.position.size(); ++k) {
    std::snprintf(buf, sizeof buf, "%.9g,%.12g,%.12g\n", double(k) / s.fs, raw.position[k], raw.input[k]);
    text += buf;
  }
  return text;
}

// A linear axis moving both ways: u = M qdd + Fv qd + Fc sgn(qd) + offset + a small unmodelled term.
std::string synthetic_log(int n, double dt = 1e-3, const char* eol = "\n", double q0 = 0.0, const char* header = "t,q,u") {
  std::string s = std::string(header) + eol;
  char buf[128];
  for (int k = 0; k < n; ++k) {
    const double t = k * dt, w1 = 2 * M_PI * 0.7, w2 = 2 * M_PI * 1.9;
    const double q = q0 + 0.1 * std::sin(w1 * t) + 0.03 * std::sin(w2 * t);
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
    expect_fit_error(good, {"--time", "time"}, {"no time column 'time'", "did you mean --time 't'?"});
    // A name that differs in case or by a unit suffix is suggested.
    const std::string units = "Time [s],q_rad,u\n" + good.substr(good.find('\n') + 1);
    expect_fit_error(units, {"--time", "time", "--position", "q_rad"},
                     {"no time column 'time'", "did you mean --time 'Time [s]'?"});
    expect_fit_error(units, {"--time", "Time [s]"}, {"no position column 'q'", "did you mean --position 'q_rad'?"});
    expect_fit_error(units, {"--time", "Time [s]", "--position", "q_rad", "--input", "U"}, {"did you mean --input 'u'?"});
    // Else the one header name a column of that role is usually logged under; none where two are.
    const std::string words = "time,position,torque\n" + good.substr(good.find('\n') + 1);
    expect_fit_error(words, {}, {"no position column 'q'", "did you mean --position 'position'?"});
    expect_fit_error(words, {"--position", "position"}, {"no input column 'u'", "did you mean --input 'torque'?"});
    expect_fit_error(words, {"--position", "position", "--input", "torque"},
                     {"no time column 't'", "did you mean --time 'time'?"});
    const std::string two = "t,q,force,torque\n0,0,0,0\n";
    expect_fit_error(two, {}, {"no input column 'u'", "name it with --input NAME"});
  }
  SECTION("duplicated column name") { expect_fit_error("t,q,q\n0,1,2\n", {}, {"log.csv:1:3: duplicated column name 'q'"}); }
  SECTION("value not a number") {
    std::string bad = good;
    bad.replace(bad.find("\n", 10) + 1, 1, "x");  // first field of data row 2 (line 3)
    expect_fit_error(bad, {}, {"log.csv:3:1: column 't': expected a number, got 'x"});
  }
  SECTION("NaN and Inf values") {
    // A NaN is a missing value: filled between logged rows, refused where it cannot be.
    expect_fit_error("t,q,u\n0,nan,1\n0.001,1,1\n0.002,1,1\n", {},
                     {"log.csv: position column 'q': missing value at data row 1 (line 2): a missing value "
                      "in the first row cannot be interpolated"});
    std::string run = good;
    for (int row = 100; row < 106; ++row) {  // data rows 101-106: 6 in a row
      std::size_t a = 0;
      for (int l = 0; l <= row; ++l) a = run.find('\n', a) + 1;
      const std::size_t c = run.find(',', a), c2 = run.find(',', c + 1);
      run.replace(c + 1, c2 - c - 1, "NaN");
    }
    expect_fit_error(
        run, {},
        {"log.csv: position column 'q': 6 missing values in a row from data row 101 (line 102): more than the 4", "--max-gap"});
    expect_fit_error("t,q,u\n0,1,-inf\n", {}, {"log.csv:2:3: column 'u': expected a finite number, got '-inf'"});
  }
  SECTION("wrong number of fields") {
    expect_fit_error("t,q,u\n0,1,2\n0.001,1\n", {}, {"log.csv:3: expected 3 fields (t, q, u), got 2"});
  }
  SECTION("absurd values") { expect_fit_error("t,q,u\n0,1e300,2\n", {}, {"log.csv:2:2: column 'q': expected a number within"}); }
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
    INFO("args:" <<
         [&] {
           std::string s;
           for (auto& a : args) s += " " + a;
           return s;
         }()
                 << "\nstderr: " << r.err);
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
  const std::vector<std::string> disc{"discover", "--data", dir / "log.csv", "--reference", "q"};
  auto with_disc = [&](std::vector<std::string> extra) {
    std::vector<std::string> a = disc;
    a.insert(a.end(), extra.begin(), extra.end());
    return a;
  };
  expect_usage(with_disc({"--controller", "pid:kp=200,kd=abc"}), {"--controller", "kd"}, false);
  expect_usage(with_disc({"--controller", "cascade:kp=1"}), {"--controller", "kv"}, false);
  expect_usage(with_disc({"--controller", "pd:kp=1"}), {"--controller: expected none, emps-cascade, emps-parallel, pid:"}, false);

  SECTION("unknown command and --help, --version") {
    Run r = run(dir, {"frobnicate"});
    CHECK(r.exit_code == 2);
    CHECK(r.err.find("unknown command 'frobnicate'") != std::string::npos);
    r = run(dir, {"--version"});
    CHECK(r.exit_code == 0);
    CHECK(r.out.find("pgnn 0.") == 0);
    r = run(dir, {"fit", "--help"});
    CHECK(r.exit_code == 0);
    for (const char* opt : {"--data",
                            "--time",
                            "--dt",
                            "--position",
                            "--input",
                            "--reference",
                            "--position-unit",
                            "--input-scale",
                            "--filter-order",
                            "--cutoff",
                            "--edge-samples",
                            "--decimate",
                            "--features",
                            "--method",
                            "--model",
                            "--phi",
                            "--lambda",
                            "--hidden",
                            "--learning-rate",
                            "--batch-size",
                            "--patience",
                            "--eval-interval",
                            "--max-iterations",
                            "--seed",
                            "--train",
                            "--validation",
                            "--test",
                            "--split",
                            "--out",
                            "--report",
                            "--plot",
                            "--quiet"})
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
  Run r = run(dir, {"fit", "--data", dir / "log.csv", "--out", dir / "model.json", "--max-iterations", "300", "--hidden", "8,8",
                    "--learning-rate", "3e-3", "--plot", dir / "plots", "--progress-every", "0"});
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
  CHECK(csv.rfind("t,f,f_M,f_C,w\n", 0) == 0);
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
  r = run(dir, {"eval", "--model", dir / "model.json", "--data", dir / "log.csv", "--dt", "0.002", "--time", "t", "--out",
                dir / "g.csv"});
  CHECK(r.exit_code == 2);  // --time and --dt together
  r = run(dir, {"eval", "--model", dir / "model.json", "--data", dir / "log.csv", "--dt", "0.002", "--out", dir / "g.csv"});
  CHECK(r.exit_code == 1);
  CHECK(r.err.find("the model was trained at Ts = 0.001") != std::string::npos);
  CHECK(!fs::exists(dir / "g.csv"));
  // The same log with its time column at 2 ms: refused with the log's sample time, and evaluated
  // with --sample-time-tolerance (the option reaches the model's check too).
  const std::string src = slurp(dir / "log.csv");
  std::string slow = src.substr(0, src.find('\n') + 1);
  for (std::size_t a = slow.size(); a < src.size();) {
    const std::size_t c = src.find(',', a), e = src.find('\n', a);
    slow += pgnn::json::detail::format_number(2 * std::stod(src.substr(a, c - a))) + src.substr(c, e + 1 - c);
    a = e + 1;
  }
  write(dir / "slow.csv", slow);
  r = run(dir, {"eval", "--model", dir / "model.json", "--data", dir / "slow.csv", "--out", dir / "g.csv"});
  CHECK(r.exit_code == 1);
  CHECK(r.err.find("the model was trained at Ts = 0.001 s, but the log's sample time is 0.002 s (relative tolerance 0.001; "
                   "--sample-time-tolerance 1 evaluates a log at another rate)") != std::string::npos);
  // This model's cut-off (the top of the grid on a noise-free log) is above the slower log's
  // Nyquist frequency, which is said; with --cutoff the log is evaluated.
  r = run(dir, {"eval", "--model", dir / "model.json", "--data", dir / "slow.csv", "--out", dir / "g.csv",
                "--sample-time-tolerance", "1"});
  CHECK(r.exit_code == 1);
  CHECK(r.err.find("Hz (from " + (dir / "model.json") +
                   ") is not below the Nyquist frequency 250 Hz of this log: give "
                   "--cutoff HZ below it") != std::string::npos);
  r = run(dir, {"eval", "--model", dir / "model.json", "--data", dir / "slow.csv", "--out", dir / "g.csv",
                "--sample-time-tolerance", "1", "--cutoff", "100", "--quiet"});
  INFO(r.err);
  CHECK(r.exit_code == 0);
  CHECK(fs::exists(dir / "g.csv"));
}

TEST_CASE("pgnn CLI: the automatic cut-off warns where derivative noise dominates the residual, not on a clean log",
          "[cli][records]") {
  if (!binary_present()) return;
  // A short fast multisine at 1 kHz with white position noise (robustness_eval, tuning seed 1): the
  // best fixed cut-off's residual is about 10x the input noise, most of it the second difference's.
  pgnn::preprocess::robustness::Scenario s;
  s.axis = "linear", s.traj = "multisine", s.fs = 1000, s.duration = 2, s.resolution = 1e-8, s.pos_noise = 1e-6;
  const std::string noisy = scenario_log(s);
  TempDir dir;
  const auto fit = [&](const std::string& text) {
    write(dir / "log.csv", text);
    return run(dir, {"fit", "--data", dir / "log.csv", "--out", dir / "model.json", "--method", "physical", "--v-eps", "1e-3"});
  };
  const Run bad = fit(noisy);
  INFO(bad.err);
  REQUIRE(bad.exit_code == 0);
  CHECK(bad.err.find("derivative noise dominates the residual") != std::string::npos);
  CHECK(bad.err.find("at the automatic cut-off") != std::string::npos);
  const Run good = fit(synthetic_log(3000));
  INFO(good.err);
  REQUIRE(good.exit_code == 0);
  CHECK(good.err.find("derivative noise") == std::string::npos);
}

TEST_CASE("pgnn CLI: the automatic cut-off is chosen on every training record, whatever their order", "[cli][records]") {
  if (!binary_present()) return;
  // Two logs of one linear axis (robustness_eval's scenarios, 1 kHz): slow sines on a coarse
  // encoder, alone best smoothed at about 10 Hz, and a fast multisine that needs far more
  // bandwidth. The cut-off for the pair must not depend on which file comes first.
  pgnn::preprocess::robustness::Scenario slow, fast;
  slow.traj = "sines", slow.fs = 1000, slow.duration = 10, slow.resolution = 1e-5, slow.pos_noise = 1e-6;
  fast.traj = "multisine", fast.fs = 1000, fast.duration = 2, fast.resolution = 1e-8;
  TempDir dir;
  write(dir / "slow.csv", scenario_log(slow));
  write(dir / "fast.csv", scenario_log(fast));
  const auto cutoff = [&](std::vector<std::string> files) {
    std::vector<std::string> args{"fit"};
    for (const std::string& f : files) args.push_back("--data"), args.push_back(dir / f);
    for (const char* a : {"--method", "physical", "--v-eps", "1e-3", "--quiet"}) args.push_back(a);
    args.push_back("--out"), args.push_back(dir / "m.json");
    const Run r = run(dir, args);
    INFO(r.err);
    REQUIRE(r.exit_code == 0);
    return pgnn::json::parse_file(dir / "m.report.json").at("data").at("preprocessing").at("cutoff_hz").as_number();
  };
  const double alone = cutoff({"slow.csv"}), pair = cutoff({"slow.csv", "fast.csv"}), swapped = cutoff({"fast.csv", "slow.csv"});
  INFO("slow alone " << alone << " Hz, pair " << pair << " Hz, swapped " << swapped << " Hz");
  CHECK(pair == Approx(swapped).epsilon(1e-9));
  CHECK(pair > 2 * alone);
}

TEST_CASE("pgnn CLI: training divergence is reported with the setting to change", "[cli][reliability]") {
  if (!binary_present()) return;
  TempDir dir;
  write(dir / "log.csv", synthetic_log(3000));
  const Run r = run(dir, {"fit", "--data", dir / "log.csv", "--out", dir / "m.json", "--method", "pgnn-ls", "--learning-rate",
                          "1e200", "--quiet"});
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
  // --keep-physical off: the network trained so far is written however little it has learnt (the
  // guard would write the physical model instead when the interrupt comes early, as on a loaded
  // machine under the sanitizers).
  const pid_t pid =
      spawn({"fit", "--data", dir / "log.csv", "--out", dir / "model.json", "--max-iterations", "1000000000", "--patience",
             "1000000000", "--eval-interval", "20", "--progress-every", "0", "--keep-physical", "off"},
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

namespace {

// A pendulum-like roll axis (phi = 0, y = 0): u = M qdd + m z g (-sin q) + d qd with M = 0.0626,
// m z = -0.1022, d = 0.047 (the published values of a real pendulum), a swing growing to 3 rad, at
// 500 Hz, with deterministic pseudo-noise on the input.
// q_scale: the unit of the logged angle (180 / pi: degrees).
std::string pendulum_log(int n = 3000, double dt = 2e-3, double q_scale = 1) {
  std::string s = "t,q,u\n";
  char buf[128];
  const double T = n * dt, w = 2 * M_PI * 0.9, amp = 3.0;
  for (int k = 0; k < n; ++k) {
    const double t = k * dt, A = amp * t / T;
    const double q = A * std::sin(w * t);
    const double qd = amp / T * std::sin(w * t) + A * w * std::cos(w * t);
    const double qdd = 2 * amp / T * w * std::cos(w * t) - A * w * w * std::sin(w * t);
    const double u = 0.0626 * qdd + 9.81 * 0.1022 * std::sin(q) + 0.047 * qd + 0.02 * std::sin(997.0 * k);
    std::snprintf(buf, sizeof buf, "%.9g,%.12g,%.12g\n", t, q_scale * q, u);
    s += buf;
  }
  return s;
}

bool contains(const pgnn::json::Value& list, const std::string& x) {
  for (const auto& v : list.as_array())
    if (v.as_string() == x) return true;
  return false;
}

}  // namespace

TEST_CASE("pgnn CLI: several records are preprocessed each on its own and joined at a seam", "[cli][records]") {
  if (!binary_present()) return;
  TempDir dir;
  // Record b sits 1 rad away: joined before differencing, the jump would be a derivative spike.
  write(dir / "a.csv", synthetic_log(3000));
  write(dir / "b.csv", synthetic_log(3000, 1e-3, "\n", 1.0));
  // 50 edge samples per record end (fixed, so the counts below are exact).
  const Run r = run(dir, {"fit", "--data", dir / "a.csv", "--data", dir / "b.csv", "--method", "physical", "--validation", "0",
                          "--test", "0", "--edge-samples", "50", "--out", dir / "m.json", "--quiet"});
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  const pgnn::json::Value rep = pgnn::json::parse_file(dir / "m.report.json");
  CHECK(rep.at("samples").as_number() == 2 * 2900);
  CHECK(rep.at("records").size() == 2);
  CHECK(rep.at("records").at(1).at("first_sample").as_number() == 2900);
  CHECK(rep.at("parameters").at("M").as_number() == Approx(20).epsilon(0.05));
  // The unmodelled 2 sin(40 q) and the Coulomb sign at velocity reversals (2 Fc = 10) bound the
  // residual (about 9); the two logs joined into one file before filtering and differencing give
  // a spike at the jump (inf about 140) and M near 0.
  CHECK(rep.at("residual").at("inf").as_number() < 15.0);

  // A comma list is the same as the repeated option.
  const Run r2 = run(dir, {"fit", "--data", dir / "a.csv," + dir / "b.csv", "--method", "physical", "--validation", "0", "--test",
                           "0", "--edge-samples", "50", "--out", dir / "m2.json", "--quiet"});
  REQUIRE(r2.exit_code == 0);
  CHECK(pgnn::json::parse_file(dir / "m2.report.json").at("samples").as_number() == 2 * 2900);
}

TEST_CASE("pgnn CLI: --test-data and --validation-data hold whole records out", "[cli][records]") {
  if (!binary_present()) return;
  TempDir dir;
  write(dir / "a.csv", synthetic_log(3000));
  write(dir / "v.csv", synthetic_log(2000, 1e-3, "\n", 0.02));
  write(dir / "b.csv", synthetic_log(2500, 1e-3, "\n", 0.05));
  write(dir / "c.csv", synthetic_log(3000, 1e-3, "\n", -0.05));
  const Run r = run(dir, {"fit",
                          "--data",
                          dir / "a.csv",
                          "--validation-data",
                          dir / "v.csv",
                          "--test-data",
                          dir / "b.csv",
                          "--test-data",
                          dir / "c.csv",
                          "--method",
                          "pgnn-ls",
                          "--hidden",
                          "4",
                          "--max-iterations",
                          "200",
                          "--edge-samples",
                          "50",
                          "--out",
                          dir / "m.json",
                          "--quiet"});
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  const pgnn::json::Value rep = pgnn::json::parse_file(dir / "m.report.json");
  const auto& sp = rep.at("split");
  CHECK(sp.at("train").as_number() == 2900);  // all of a: validation and test are whole records
  CHECK(sp.at("validation").as_number() == 1900);
  CHECK(sp.at("test").as_number() == 2400 + 2900);
  CHECK(rep.at("norms_on").as_string() == "test");
  // The automatic cut-off is chosen on the training and validation records, never on a test record.
  const std::string why = rep.at("data").at("preprocessing").at("cutoff_reason").as_string();
  INFO(why);
  CHECK(why.find("on 2 records") != std::string::npos);
  const auto& tests = rep.at("test_records");
  REQUIRE(tests.size() == 2);
  CHECK(tests.at(0).at("file").as_string() == dir / "b.csv");
  CHECK(tests.at(0).at("samples").as_number() == 2400);
  CHECK(tests.at(1).at("file").as_string() == dir / "c.csv");
  for (std::size_t i = 0; i < 2; ++i) {
    CHECK(tests.at(i).at("residual").at("relative").as_number() < 0.2);
    CHECK(tests.at(i).at("physical_residual").at("relative").as_number() < 0.2);
  }

  // On one record the reason says what would make the choice hold for the axis's other logs.
  const Run one = run(dir, {"fit", "--data", dir / "a.csv", "--method", "physical", "--out", dir / "one.json", "--quiet"});
  REQUIRE(one.exit_code == 0);
  const std::string why1 =
      pgnn::json::parse_file(dir / "one.report.json").at("data").at("preprocessing").at("cutoff_reason").as_string();
  INFO(why1);
  CHECK(why1.find("on 1 record; a second record of another trajectory (--data or --validation-data)") != std::string::npos);

  // --test and --test-data together are a usage error.
  const Run bad =
      run(dir, {"fit", "--data", dir / "a.csv", "--test-data", dir / "b.csv", "--test", "0.1", "--out", dir / "x.json"});
  CHECK(bad.exit_code == 2);
  CHECK(bad.err.find("--test or --test-data") != std::string::npos);
}

TEST_CASE("pgnn CLI: eval reuses the model's preprocessing; options given override it", "[cli][records]") {
  if (!binary_present()) return;
  TempDir dir;
  write(dir / "log.csv", synthetic_log(3000, 1e-3, "\n", 0.0, "time_s,pos,tau"));
  Run r = run(dir, {"fit", "--data", dir / "log.csv", "--time", "time_s", "--position", "pos", "--input", "tau", "--cutoff", "30",
                    "--edge-samples", "20", "--method", "physical", "--out", dir / "m.json", "--quiet"});
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  // Nothing but the model and the log: the column names, cut-off and edges come from the model.
  r = run(dir, {"eval", "--model", dir / "m.json", "--data", dir / "log.csv", "--out", dir / "ff.csv"});
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  pgnn::json::Value ev = pgnn::json::parse_file(dir / "ff.report.json");
  CHECK(ev.at("samples").as_number() == 3000 - 40);
  CHECK(ev.at("data").at("preprocessing").at("cutoff_hz").as_number() == 30);
  const auto& src = ev.at("preprocessing_source");
  CHECK(src.at("stored_in_model").as_bool());
  for (const char* o : {"--time", "--position", "--input", "--cutoff", "--edge-samples"})
    CHECK(contains(src.at("from_model"), o));
  CHECK(src.at("overridden").size() == 0);
  CHECK(ev.at("residual").at("relative").as_number() < 0.2);
  CHECK(r.err.find("preprocessing from the model file") != std::string::npos);

  r = run(dir, {"eval", "--model", dir / "m.json", "--data", dir / "log.csv", "--cutoff", "40", "--out", dir / "f2.csv"});
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  ev = pgnn::json::parse_file(dir / "f2.report.json");
  CHECK(ev.at("data").at("preprocessing").at("cutoff_hz").as_number() == 40);
  CHECK(contains(ev.at("preprocessing_source").at("overridden"), "--cutoff"));
  CHECK(!contains(ev.at("preprocessing_source").at("from_model"), "--cutoff"));
  CHECK(r.err.find("overridden on the command line: --cutoff") != std::string::npos);
}

TEST_CASE("pgnn CLI: --split-at-gaps fits a log with a gap as its two pieces in two files; eval reuses it",
          "[cli][records][split]") {
  if (!binary_present()) return;
  TempDir dir;
  // Rows 1501-1700 of the log cut out: a gap of 201 sample times; a.csv and b.csv hold the pieces.
  const std::string text = synthetic_log(4000);
  std::vector<std::string> lines;
  for (std::size_t a = 0, b; a < text.size(); a = b + 1) lines.push_back(text.substr(a, (b = text.find('\n', a)) - a + 1));
  std::string gap = lines[0], a = lines[0], b = lines[0];
  for (std::size_t i = 1; i < lines.size(); ++i) {
    if (i <= 1500) gap += lines[i], a += lines[i];
    if (i > 1700) gap += lines[i], b += lines[i];
  }
  write(dir / "gap.csv", gap);
  write(dir / "a.csv", a);
  write(dir / "b.csv", b);
  const std::vector<std::string> common{"--method", "physical", "--cutoff", "30", "--quiet"};
  const auto fit = [&](std::vector<std::string> args) {
    args.insert(args.begin(), "fit");
    args.insert(args.end(), common.begin(), common.end());
    return run(dir, args);
  };
  Run r = fit({"--data", dir / "gap.csv", "--out", dir / "refused.json"});
  CHECK(r.exit_code == 1);
  CHECK(r.err.find("before data row 1501 (line 1502)") != std::string::npos);
  CHECK(r.err.find("(split the log there, or pass --split-at-gaps)") != std::string::npos);
  CHECK_FALSE(fs::exists(dir / "refused.json"));

  r = fit({"--data", dir / "gap.csv", "--split-at-gaps", "--out", dir / "split.json"});
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  r = fit({"--data", dir / "a.csv", "--data", dir / "b.csv", "--out", dir / "two.json"});
  REQUIRE(r.exit_code == 0);
  const pgnn::json::Value split = pgnn::json::parse_file(dir / "split.report.json");
  const pgnn::json::Value two = pgnn::json::parse_file(dir / "two.report.json");
  CHECK(split.at("samples").as_number() == two.at("samples").as_number());
  for (const char* p : {"M", "Fv", "Fc", "offset"})
    CHECK(split.at("parameters").at(p).as_number() == two.at("parameters").at(p).as_number());
  CHECK(split.at("residual").at("relative").as_number() == two.at("residual").at("relative").as_number());
  REQUIRE(split.at("records").size() == 2);
  CHECK(split.at("records").at(1).at("data").at("file").as_string() == dir / "gap.csv" + " rows 1501-3800");
  CHECK(split.at("records").at(1).at("first_sample").as_number() == two.at("records").at(1).at("first_sample").as_number());
  const auto& brk = split.at("split_at_gaps").at(0).at("breaks").at(0);
  CHECK(brk.at("line").as_number() == 1502);
  CHECK(brk.at("sample_times").as_number() == 201);
  CHECK_FALSE(two.contains("split_at_gaps"));
  // The automatic cut-off is chosen on the pieces, as on the two files.
  r = run(dir, {"fit", "--data", dir / "gap.csv", "--split-at-gaps", "--out", dir / "split_auto.json", "--method", "physical"});
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  r = run(dir, {"fit", "--data", dir / "a.csv", "--data", dir / "b.csv", "--out", dir / "two_auto.json", "--method", "physical"});
  REQUIRE(r.exit_code == 0);
  const pgnn::json::Value sa = pgnn::json::parse_file(dir / "split_auto.report.json");
  const pgnn::json::Value ta = pgnn::json::parse_file(dir / "two_auto.report.json");
  const auto cutoff = [](const pgnn::json::Value& rep) { return rep.at("data").at("preprocessing").at("cutoff_hz").as_number(); };
  CHECK(cutoff(sa) == cutoff(ta));
  CHECK(sa.at("parameters").at("M").as_number() == ta.at("parameters").at("M").as_number());

  // eval reuses --split-at-gaps from the model file, as the other data options.
  r = run(dir, {"eval", "--model", dir / "split.json", "--data", dir / "gap.csv", "--out", dir / "ff.csv"});
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  CHECK(r.err.find("gap.csv: --split-at-gaps: 2 pieces at 1 break of the time column; 2 kept as records") != std::string::npos);
  const pgnn::json::Value ev = pgnn::json::parse_file(dir / "ff.report.json");
  CHECK(contains(ev.at("preprocessing_source").at("from_model"), "--split-at-gaps"));
  CHECK(ev.at("samples").as_number() == split.at("samples").as_number());
  CHECK(ev.at("records").size() == 2);
  // A model fitted without it refuses the log, and writes nothing.
  r = run(dir, {"eval", "--model", dir / "two.json", "--data", dir / "gap.csv", "--out", dir / "ff2.csv"});
  CHECK(r.exit_code == 1);
  CHECK(r.err.find("or pass --split-at-gaps") != std::string::npos);
  CHECK_FALSE(fs::exists(dir / "ff2.csv"));
  // With --dt there is no time column to split.
  r = fit({"--data", dir / "gap.csv", "--split-at-gaps", "--dt", "0.001", "--out", dir / "dt.json"});
  CHECK(r.exit_code == 2);
  CHECK(r.err.find("--split-at-gaps") != std::string::npos);
}

TEST_CASE("pgnn CLI: a ';' log, a time column in ms and a position in mm give the same model (--time-unit, --position-unit)",
          "[cli][reliability]") {
  if (!binary_present()) return;
  TempDir dir;
  const std::string csv = synthetic_log(3000);
  std::string semicolon = csv, ms = "t,q,u\n", mm = ms;
  std::replace(semicolon.begin(), semicolon.end(), ',', ';');
  for (std::size_t a = csv.find('\n') + 1; a < csv.size();) {
    const std::size_t c = csv.find(',', a), c2 = csv.find(',', c + 1), e = csv.find('\n', a);
    char t[64], q[64];
    std::snprintf(t, sizeof t, "%.9g", 1000 * std::stod(csv.substr(a, c - a)));
    std::snprintf(q, sizeof q, "%.12g", 1000 * std::stod(csv.substr(c + 1, c2 - c - 1)));
    ms += t + csv.substr(c, e + 1 - c);
    mm += csv.substr(a, c + 1 - a) + q + csv.substr(c2, e + 1 - c2);
    a = e + 1;
  }
  write(dir / "s.csv", csv);
  write(dir / "semi.csv", semicolon);
  write(dir / "ms.csv", ms);
  write(dir / "mm.csv", mm);
  const auto fit = [&](const std::string& log, std::vector<std::string> extra, const char* cutoff = "30") {
    std::vector<std::string> args{"fit",      "--data", dir / log,        "--out", dir / (log + ".json"), "--method", "physical",
                                  "--cutoff", cutoff,   "--edge-samples", "20"};
    args.insert(args.end(), extra.begin(), extra.end());
    const Run r = run(dir, args);
    INFO(log << ": " << r.err);
    REQUIRE(r.exit_code == 0);
    return std::make_pair(pgnn::json::parse_file(dir / (log + ".report.json")).at("parameters").at("M").as_number(), r.err);
  };
  const double M = fit("s.csv", {}).first;
  CHECK(std::abs(M - 20) < 0.5);
  CHECK(fit("semi.csv", {}).first == M);
  // numpy.savetxt(..., header="t,q,u") writes "# t,q,u"; comment lines above it are skipped, and
  // line numbers in errors count them.
  write(dir / "np.csv", "# rig 3, 1 kHz\n# " + csv);
  CHECK(fit("np.csv", {}).first == M);
  // The layouts loggers write: whitespace-separated, a decimal comma with ';', a separator ending
  // every line, and a text column no option names.
  std::string spaces, decimal_comma = semicolon, trailing, text;
  for (const char c : csv) spaces += c == ',' ? std::string("   ") : std::string(1, c);
  std::replace(decimal_comma.begin(), decimal_comma.end(), '.', ',');
  for (std::size_t a = 0; a < csv.size();) {
    const std::size_t e = csv.find('\n', a);
    trailing += csv.substr(a, e - a) + ",\n";
    text += csv.substr(a, e - a) + (a == 0 ? ",state\n" : ",run\n");
    a = e + 1;
  }
  write(dir / "spaces.csv", spaces);
  write(dir / "comma.csv", decimal_comma);
  write(dir / "trailing.csv", trailing);
  write(dir / "text.csv", text);
  for (const char* log : {"spaces.csv", "comma.csv", "trailing.csv", "text.csv"}) CHECK(fit(log, {}).first == M);
  // Date-times in the time column (ISO 8601, from 10:00:00 with the log's time), read as seconds
  // from the first; --time-unit does not apply to them.
  std::string iso = "t,q,u\n";
  for (std::size_t a = csv.find('\n') + 1; a < csv.size();) {
    const std::size_t c = csv.find(',', a), e = csv.find('\n', a);
    const double t = std::stod(csv.substr(a, c - a));
    char stamp[64];
    std::snprintf(stamp, sizeof stamp, "2026-12-23T10:%02d:%09.6f", int(t / 60), std::fmod(t, 60.0));
    iso += stamp + csv.substr(c, e + 1 - c);
    a = e + 1;
  }
  write(dir / "iso.csv", iso);
  CHECK(std::abs(fit("iso.csv", {}).first - M) <= 1e-9 * M);
  const Run iso_ms = run(dir, {"fit", "--data", dir / "iso.csv", "--time-unit", "ms", "--out", dir / "iso_ms.json"});
  CHECK(iso_ms.exit_code != 0);
  CHECK(iso_ms.err.find("holds date-times (the first is 2026-12-23T10:00:00.000000), read as seconds: --time-unit ms does not "
                        "apply to it") != std::string::npos);
  // A logger's settings above the names, without '#': skipped, with a warning that names the lines.
  write(dir / "preamble.csv", "Sample rate: 1 kHz\nOperator: rig 3\n\n" + csv);
  const auto preamble = fit("preamble.csv", {});
  CHECK(preamble.first == M);
  CHECK(preamble.second.find("preamble.csv: the column names are on line 4; the 3 line(s) from line 1 above them are not a "
                             "table (a logger's settings) and were skipped") != std::string::npos);
  // Missing values (empty, NaN, NA) between logged rows are filled, and the log's last row with one
  // is dropped, with a warning.
  std::string gaps;
  std::size_t line = 0;
  for (std::size_t a = 0; a < csv.size(); ++line) {
    const std::size_t e = csv.find('\n', a), c = csv.find(',', a), c2 = csv.find(',', c + 1);
    std::string row = csv.substr(a, e + 1 - a);
    if (line == 1500 || line == 1501) row = csv.substr(a, c + 1 - a) + "NaN" + csv.substr(c2, e + 1 - c2);
    if (line == 2000) row = csv.substr(a, c2 + 1 - a) + "NA\n";
    if (e + 1 == csv.size()) row = csv.substr(a, c2 + 1 - a) + "\n";
    gaps += row;
    a = e + 1;
  }
  write(dir / "gaps.csv", gaps);
  const auto filled = fit("gaps.csv", {});
  CHECK(std::abs(filled.first - M) < 1e-3 * M);
  CHECK(filled.second.find("gaps.csv: missing values: 3 row(s) filled by linear interpolation (the first at data row 1500 (line "
                           "1501)); the last 1 row(s) dropped (from data row 3000 (line 3001))") != std::string::npos);
  const Run state = run(dir, {"fit", "--data", dir / "text.csv", "--input", "state", "--out", dir / "state.json"});
  CHECK(state.exit_code != 0);
  CHECK(state.err.find("text.csv:2:4: column 'state': expected a number, got 'run'") != std::string::npos);
  CHECK_FALSE(fs::exists(dir / "state.json"));
  std::string backwards = "# rig 3\n" + csv;
  const std::size_t row3 = backwards.find('\n', backwards.find('\n', backwards.find('\n', backwards.find('\n') + 1) + 1) + 1);
  backwards.replace(row3 + 1, backwards.find(',', row3) - row3 - 1, "-1");  // data row 3, file line 5
  write(dir / "back.csv", backwards);
  const Run back = run(dir, {"fit", "--data", dir / "back.csv", "--out", dir / "back.json", "--method", "physical"});
  CHECK(back.exit_code != 0);
  CHECK(back.err.find("time goes backwards at data row 3 (line 5)") != std::string::npos);
  const auto scaled = fit("ms.csv", {"--time-unit", "ms"});
  CHECK(std::abs(scaled.first - M) <= 1e-6 * M);
  CHECK(scaled.second.find("slow for a motion log") == std::string::npos);
  // A position in mm: --position-unit mm gives the model in m; so does --position-scale 1e-3 (a
  // factor per logged unit, as for encoder counts), and eval takes it from the model file.
  CHECK(std::abs(fit("mm.csv", {"--position-unit", "mm"}).first - M) <= 1e-6 * M);
  CHECK(std::abs(fit("mm.csv", {"--position-scale", "1e-3"}).first - M) <= 1e-6 * M);
  const Run counts = run(dir, {"eval", "--model", dir / "mm.csv.json", "--data", dir / "mm.csv", "--out", dir / "ffc.csv"});
  INFO(counts.err);
  REQUIRE(counts.exit_code == 0);
  const pgnn::json::Value evc = pgnn::json::parse_file(dir / "ffc.report.json");
  CHECK(contains(evc.at("preprocessing_source").at("from_model"), "--position-scale"));
  CHECK(evc.at("residual").at("relative").as_number() < 0.2);
  // Read as seconds the sample time is 1 s: the mass comes out 10^6 x larger, and stderr says why.
  const auto unscaled = fit("ms.csv", {}, "0.03");
  CHECK(unscaled.first > 1e5 * M);
  CHECK(unscaled.second.find("pgnn fit: warning: " + (dir / "ms.csv") +
                             ": time column 't': the sample time is 1 s, slow for a motion log") != std::string::npos);
  // Whole numbers in steps of one: a time in ms, or a sample counter, for which --dt is the way.
  CHECK(unscaled.second.find("if it counts samples (0, 1, 2, ...), give the sample time instead (pgnn --dt SECONDS") !=
        std::string::npos);
  // eval takes the unit from the model file.
  const Run e = run(dir, {"eval", "--model", dir / "ms.csv.json", "--data", dir / "ms.csv", "--out", dir / "ff.csv"});
  INFO(e.err);
  REQUIRE(e.exit_code == 0);
  const pgnn::json::Value ev = pgnn::json::parse_file(dir / "ff.report.json");
  CHECK(contains(ev.at("preprocessing_source").at("from_model"), "--time-unit"));
  CHECK(ev.at("residual").at("relative").as_number() < 0.2);
}

TEST_CASE("pgnn CLI: --preset idim-ls fits the published EMPS IDIM-LS model; eval reuses the preset", "[cli][records][emps]") {
  if (!binary_present()) return;
  TempDir dir;
  const std::string log = PGNN_SOURCE_DIR "/examples/data/emps/emps_train.csv";
  const std::vector<std::string> data{"--data",  log, "--time",          "t", "--position",    "q_meas",
                                      "--input", "u", "--position-unit", "m", "--input-scale", "35.15065188248547"};
  std::vector<std::string> fit{"fit"};
  fit.insert(fit.end(), data.begin(), data.end());
  for (const char* a : {"--features", "measured", "--preset", "idim-ls", "--model", "linear-axis", "--method", "physical",
                        "--train", "1", "--validation", "0", "--test", "0", "--quiet"})
    fit.push_back(a);
  fit.insert(fit.end(), {"--out", dir / "m.json"});
  Run r = run(dir, fit);
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  const pgnn::json::Value rep = pgnn::json::parse_file(dir / "m.report.json");
  // Janot, Gautier, Brunot 2019: the sign(qd) column is decimated like the force (parallel decimation).
  const auto& z = rep.at("physical_fit").at("parameters");
  CHECK(z.at("M").as_number() == Approx(95.1089).epsilon(1e-5));
  CHECK(z.at("Fv").as_number() == Approx(203.5034).epsilon(1e-5));
  CHECK(z.at("Fc").as_number() == Approx(20.3935).epsilon(1e-5));
  CHECK(z.at("offset").as_number() == Approx(-3.1648).epsilon(1e-4));
  const double rel = rep.at("physical_fit").at("residual").at("relative").as_number();
  CHECK(100 * rel == Approx(4.0834).margin(5e-4));
  CHECK(rep.at("physical_fit").at("parallel_decimation").as_bool());
  // eval with nothing but the model and the log: the same rows and the same norm.
  r = run(dir, {"eval", "--model", dir / "m.json", "--data", log, "--out", dir / "ff.csv", "--quiet"});
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  const pgnn::json::Value ev = pgnn::json::parse_file(dir / "ff.report.json");
  CHECK(contains(ev.at("preprocessing_source").at("from_model"), "--preset"));
  CHECK(ev.at("samples").as_number() == rep.at("samples").as_number());
  CHECK(ev.at("residual").at("relative").as_number() == Approx(rel).epsilon(1e-9));
}

TEST_CASE("pgnn CLI: eval --fade fades the network outside the training envelope", "[cli][records]") {
  if (!binary_present()) return;
  TempDir dir;
  write(dir / "a.csv", synthetic_log(3000));
  write(dir / "far.csv", synthetic_log(3000, 1e-3, "\n", 2.0));  // q far outside the training range
  Run r = run(dir, {"fit", "--data", dir / "a.csv", "--method", "pgnn-ls", "--hidden", "4", "--max-iterations", "200", "--out",
                    dir / "m.json", "--quiet"});
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  r = run(dir, {"eval", "--model", dir / "m.json", "--data", dir / "far.csv", "--out", dir / "ff.csv", "--fade", "--quiet"});
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  const pgnn::json::Value ev = pgnn::json::parse_file(dir / "ff.report.json");
  CHECK(ev.at("fade").at("enabled").as_bool());
  CHECK(ev.at("fade").at("min_network_share").as_number() == 0.0);
  CHECK(ev.at("samples_outside_training_envelope").as_number() == ev.at("samples").as_number());
  // After fade_time (0.2 s = 200 samples) f is the physical model alone: f_C column is 0.
  std::istringstream csv(slurp(dir / "ff.csv"));
  std::string line;
  std::getline(csv, line);
  CHECK(line == "t,f,f_M,f_C,w");
  int rows = 0, faded = 0;
  while (std::getline(csv, line)) {
    ++rows;
    const std::size_t c3 = line.rfind(','), c2 = line.rfind(',', c3 - 1);
    if (rows > 250) faded += std::stod(line.substr(c2 + 1, c3 - c2 - 1)) == 0.0 && std::stod(line.substr(c3 + 1)) == 0.0;
  }
  CHECK(faded == rows - 250);
  // With --no-fade the network stays in.
  r = run(dir, {"eval", "--model", dir / "m.json", "--data", dir / "far.csv", "--out", dir / "f2.csv", "--no-fade", "--quiet"});
  REQUIRE(r.exit_code == 0);
  CHECK(pgnn::json::parse_file(dir / "f2.report.json").at("fade").at("min_network_share").as_number() == 1.0);
}

TEST_CASE("pgnn CLI: one model registry; both spellings of a model work", "[cli][records]") {
  if (!binary_present()) return;
  TempDir dir;
  write(dir / "p.csv", pendulum_log());
  for (const char* name : {"roll-axis", "roll_axis"}) {
    const Run r =
        run(dir, {"fit", "--data", dir / "p.csv", "--model", name, "--method", "physical", "--out", dir / "m.json", "--quiet"});
    INFO(name << ": " << r.err);
    CHECK(r.exit_code == 0);
    CHECK(pgnn::json::parse_file(dir / "m.report.json").at("model").as_string() == "roll_axis");
  }
  write(dir / "a.csv", synthetic_log(3000));
  Run r = run(dir, {"fit", "--data", dir / "a.csv", "--model", "linear_axis", "--method", "physical", "--out", dir / "l.json",
                    "--quiet"});
  CHECK(r.exit_code == 0);
  r = run(dir, {"fit", "--data", dir / "a.csv", "--model", "linear-axis", "--phi", "10", "--out", dir / "x.json"});
  CHECK(r.exit_code == 2);
  CHECK(r.err.find("--phi: goes with --model roll-axis only") != std::string::npos);
  r = run(dir, {"fit", "--data", dir / "a.csv", "--model", "rollaxis", "--out", dir / "x.json"});
  CHECK(r.exit_code == 2);
  CHECK(r.err.find("expected one of linear-axis|roll-axis") != std::string::npos);
  r = run(dir, {"discover", "--data", dir / "a.csv", "--model", "linear-axis", "--phi", "10"});
  CHECK(r.exit_code == 2);
}

TEST_CASE("pgnn CLI: an input of the opposite sign to the motion is named, not fitted silently with M = 0",
          "[cli][reliability]") {
  // The same log with its input negated (--input-scale -1): inertia and friction go to their bound 0
  // and the physical model explains nothing. fit and discover say that the sign looks reversed.
  if (!binary_present()) return;
  TempDir dir;
  write(dir / "log.csv", synthetic_log(3000));
  for (const char* scale : {"1", "-1"}) {
    const bool reversed = std::string(scale) == "-1";
    Run r = run(dir, {"fit", "--data", dir / "log.csv", "--input-scale", scale, "--method", "physical", "--out", dir / "m.json",
                      "--quiet"});
    INFO(r.err);
    REQUIRE(r.exit_code == 0);
    CHECK((r.err.find("the input's sign looks reversed") != std::string::npos) == reversed);
    const pgnn::json::Value rep = pgnn::json::parse_file(dir / "m.report.json");
    CHECK(rep.at("physical_fit").at("input_sign").at("reversed").as_bool() == reversed);
    if (reversed) CHECK(r.err.find("--input-scale") != std::string::npos);
    r = run(dir, {"discover", "--data", dir / "log.csv", "--input-scale", scale, "--max-effects", "1", "--replicates", "19",
                  "--report", dir / "d.json"});
    INFO(r.err);
    REQUIRE(r.exit_code == 0);
    CHECK((r.err.find("the input's sign looks reversed") != std::string::npos) == reversed);
  }
}

TEST_CASE("pgnn CLI: a physical model that explains almost nothing of the input is said so (a wrong input column)",
          "[cli][reliability]") {
  // The position column given as the input: inertia and friction go to their bound 0, an offset
  // takes the mean, and the relative error alone (its share of the input's norm) looks moderate.
  if (!binary_present()) return;
  TempDir dir;
  write(dir / "log.csv", synthetic_log(3000));
  for (const char* input : {"u", "q"}) {
    const bool wrong = std::string(input) == "q";
    Run r = run(dir,
                {"fit", "--data", dir / "log.csv", "--input", input, "--method", "physical", "--out", dir / "m.json", "--quiet"});
    INFO(r.err);
    REQUIRE(r.exit_code == 0);
    CHECK((r.err.find("the physical model explains only") != std::string::npos) == wrong);
    const pgnn::json::Value rep = pgnn::json::parse_file(dir / "m.report.json");
    const double explained = rep.at("physical_fit").at("residual").at("explained_variance").as_number();
    CHECK((explained < 0.2) == wrong);
    if (!wrong) CHECK(explained > 0.99);
    r = run(dir, {"discover", "--data", dir / "log.csv", "--input", input, "--max-effects", "1", "--replicates", "19", "--report",
                  dir / "d.json"});
    INFO(r.err);
    REQUIRE(r.exit_code == 0);
    CHECK((r.err.find("the physical model explains only") != std::string::npos) == wrong);
    CHECK((pgnn::json::parse_file(dir / "d.json").at("explained_variance_before").as_number() < 0.2) == wrong);
  }
  // pgnn eval: the model fitted on the right column, applied with the wrong one.
  REQUIRE(run(dir, {"fit", "--data", dir / "log.csv", "--method", "physical", "--out", dir / "m.json", "--quiet"}).exit_code ==
          0);
  for (const char* input : {"u", "q"}) {
    const bool wrong = std::string(input) == "q";
    const Run r = run(
        dir, {"eval", "--model", dir / "m.json", "--data", dir / "log.csv", "--input", input, "--out", dir / "f.csv", "--quiet"});
    INFO(r.err);
    REQUIRE(r.exit_code == 0);
    CHECK((r.err.find("the model as written explains only") != std::string::npos) == wrong);
  }
}

TEST_CASE("pgnn CLI: a constant input column is refused by fit and discover, and nothing is written", "[cli][reliability]") {
  // A drive that was off, or the wrong column: M = Fv = Fc = 0 and the offset the constant would be
  // written as a model.
  if (!binary_present()) return;
  TempDir dir;
  const std::string csv = synthetic_log(3000);
  std::string flat = "t,q,u\n";
  for (std::size_t a = csv.find('\n') + 1; a < csv.size();) {
    const std::size_t c2 = csv.find(',', csv.find(',', a) + 1), e = csv.find('\n', a);
    flat += csv.substr(a, c2 + 1 - a) + "1.5\n";
    a = e + 1;
  }
  write(dir / "flat.csv", flat);
  Run r = run(dir, {"fit", "--data", dir / "flat.csv", "--method", "physical", "--out", dir / "m.json"});
  CHECK(r.exit_code != 0);
  CHECK(r.err.find("flat.csv: input column 'u' is constant (1.5 on all 3000 rows): there is nothing to fit") !=
        std::string::npos);
  CHECK_FALSE(fs::exists(dir / "m.json"));
  CHECK_FALSE(fs::exists(dir / "m.report.json"));
  r = run(dir, {"discover", "--data", dir / "flat.csv", "--report", dir / "d.json"});
  CHECK(r.exit_code != 0);
  CHECK(r.err.find("input column 'u' is constant") != std::string::npos);
  CHECK_FALSE(fs::exists(dir / "d.json"));
  // The same log with its input is fitted.
  write(dir / "log.csv", csv);
  CHECK(run(dir, {"fit", "--data", dir / "log.csv", "--method", "physical", "--out", dir / "m.json", "--quiet"}).exit_code == 0);
}

TEST_CASE("pgnn CLI: discover --controller runs the loop in the model's unit; gains are per the log's unit", "[cli][records]") {
  if (!binary_present()) return;
  // A linear axis (M 2 kg, Fv 5 N s/m, Fc 3 N) under a PID, logged through a 1 um encoder: in m,
  // and the same log in mm with the gains per mm.
  using Model = pgnn::AugmentedModel<pgnn::LinearAxisModeld>;
  const double Ts = 1e-3, res = 1e-6;
  const pgnn::Index n = 4000;
  pgnn::LinearAxisModeld base;
  base.v_eps = 5e-3;
  const Model axis(base);
  pgnn::VectorX<double> z(4);
  z << 2.0, 5.0, 3.0, 0.0;
  pgnn::Motion<double> ref;
  ref.q.resize(n);
  ref.qd.resize(n);
  ref.qdd = pgnn::VectorX<double>::Zero(n);
  for (pgnn::Index k = 0; k < n; ++k) {
    const double w = 2 * M_PI * 0.5, t = double(k) * Ts;
    ref.q(k) = 0.1 * std::sin(w * t) + 0.02 * std::sin(7 * w * t);
    ref.qd(k) = 0.1 * w * std::cos(w * t) + 0.14 * w * std::cos(7 * w * t);
  }
  const char* gains_m = "pid:kp=2000,kd=100,tf=0.002";
  const auto loop = pgnn::discovery::position_controller_loop(pgnn::sim::parse_position_controller(gains_m), ref, Ts);
  const auto log = pgnn::discovery::simulate_model_loop(
      axis, z, n, Ts, 0.0, ref.qd(0), [&](pgnn::Index k, double q) { return loop(k, std::round(q / res) * res); }, 4);
  TempDir dir;
  std::string gaps = "t,r,q,u\n";  // m.csv with a reference and a position sample missing
  for (const double unit : {1.0, 1e3}) {
    std::string csv = "t,r,q,u\n";
    char row[160];
    for (pgnn::Index k = 0; k < n; ++k) {
      std::snprintf(row, sizeof row, "%.9g,%.15g,%.15g,%.15g\n", double(k) * Ts, unit * ref.q(k),
                    unit * std::round(log.q(k) / res) * res, log.force(k));
      csv += row;
      if (unit != 1) continue;
      if (k == 1000) std::snprintf(row, sizeof row, "%.9g,NaN,%.15g,%.15g\n", double(k) * Ts, log.q(k), log.force(k));
      if (k == 2000) std::snprintf(row, sizeof row, "%.9g,%.15g,,%.15g\n", double(k) * Ts, ref.q(k), log.force(k));
      gaps += row;
    }
    write(dir / (unit == 1 ? "m.csv" : "mm.csv"), csv);
  }
  write(dir / "gaps.csv", gaps);
  const auto simulated = [&](const std::string& file, const char* unit, const char* gains) {
    const Run r = run(dir, {"discover", "--data", dir / file, "--position-unit", unit, "--reference", "r", "--controller", gains,
                            "--max-effects", "1", "--replicates", "19", "--report", dir / (file + ".json")});
    INFO(file << ": " << r.err);
    REQUIRE(r.exit_code == 0);
    const auto report = pgnn::json::parse_file(dir / (file + ".json"));
    // The logged reference beside the measured position is the instrument (prepared to the same
    // rows, missing samples included).
    CHECK(report.at("instrument").as_string() == "reference");
    return report.at("simulation_error_before").as_number();
  };
  const double in_m = simulated("m.csv", "m", gains_m), in_mm = simulated("mm.csv", "mm", "pid:kp=2,kd=0.1,tf=0.002");
  INFO("simulated position error RMS before: m " << in_m << ", mm " << in_mm);
  CHECK(in_m > 10 * res);  // the model without Coulomb friction misses the logged position
  CHECK(in_m < 0.01);
  CHECK(std::abs(in_mm - in_m) <= 1e-6 * in_m);
  // Missing samples in the reference and position columns are filled there as for the fit.
  const double with_gaps = simulated("gaps.csv", "m", gains_m);
  CHECK(std::abs(with_gaps - in_m) <= 0.02 * in_m);
  const Run none = run(dir, {"discover", "--data", dir / "m.csv", "--position-unit", "m", "--reference", "r", "--instrument",
                             "none", "--max-effects", "1", "--replicates", "19", "--report", dir / "none.json"});
  REQUIRE(none.exit_code == 0);
  CHECK(pgnn::json::parse_file(dir / "none.json").at("instrument").as_string() == "none");
}

TEST_CASE("pgnn CLI: an angle logged in degrees is named, not fitted silently as radians", "[cli][reliability]") {
  // A pendulum's angle in degrees read as radians: the gravity term turns 57 times too fast and the
  // fit explains little, with no error. fit and discover say that the position looks like degrees;
  // with --position-unit deg the fit is the real one and nothing is said.
  if (!binary_present()) return;
  TempDir dir;
  write(dir / "deg.csv", pendulum_log(3000, 2e-3, 180 / M_PI));
  for (const bool given : {false, true}) {
    std::vector<std::string> args = {"fit",      "--data",   dir / "deg.csv", "--model",      "roll-axis",
                                     "--method", "physical", "--out",         dir / "m.json", "--quiet"};
    if (given) args.insert(args.end(), {"--position-unit", "deg"});
    Run r = run(dir, args);
    INFO(r.err);
    REQUIRE(r.exit_code == 0);
    CHECK((r.err.find("the position looks like degrees") != std::string::npos) == !given);
    if (!given) CHECK(r.err.find("--position-unit deg") != std::string::npos);
    const pgnn::json::Value rep = pgnn::json::parse_file(dir / "m.report.json");
    CHECK(rep.at("physical_fit").at("position_unit").at("degrees").as_bool() == !given);
    if (given) CHECK(rep.at("combinations").at("M").as_number() == Approx(0.0626).epsilon(0.02));
    std::vector<std::string> dargs = {"discover",     "--data", dir / "deg.csv", "--model",     "roll-axis", "--max-effects", "1",
                                      "--replicates", "19",     "--report",      dir / "d.json"};
    if (given) dargs.insert(dargs.end(), {"--position-unit", "deg"});
    r = run(dir, dargs);
    INFO(r.err);
    REQUIRE(r.exit_code == 0);
    CHECK((r.err.find("the position looks like degrees") != std::string::npos) == !given);
  }
}

TEST_CASE("pgnn CLI: a unit the log states (a units line, 't [ms]') is checked against the unit it is read in",
          "[cli][reliability]") {
  // The pendulum log in degrees with a units line, and with its time in ms named "t [ms]": read in
  // rad or s, M would come out 57 or 10^6 times off. Refused with the option to give; with it, the
  // fit is the one of the log in rad and s.
  if (!binary_present()) return;
  TempDir dir;
  const std::string rad = pendulum_log(), deg = pendulum_log(3000, 2e-3, 180 / M_PI);
  const auto body = [](const std::string& log) { return log.substr(log.find('\n') + 1); };
  write(dir / "rad.csv", rad);
  write(dir / "deg.csv", "t,q,u\ns,deg,N m\n" + body(deg));
  std::string ms = "t [ms],q,u\n";
  for (std::size_t a = rad.find('\n') + 1; a < rad.size();) {
    const std::size_t c = rad.find(',', a), e = rad.find('\n', a);
    char t[40];
    std::snprintf(t, sizeof t, "%.9g", 1e3 * std::stod(rad.substr(a, c - a)));
    ms += t + rad.substr(c, e + 1 - c);
    a = e + 1;
  }
  write(dir / "ms.csv", ms);
  const auto fit = [&](const std::string& log, std::vector<std::string> extra) {
    std::vector<std::string> args = {
        "fit", "--data", dir / log, "--model", "roll-axis", "--method", "physical", "--out", dir / (log + ".json"), "--quiet"};
    args.insert(args.end(), extra.begin(), extra.end());
    return run(dir, args);
  };
  Run r = fit("deg.csv", {});
  INFO(r.err);
  CHECK(r.exit_code == 1);
  CHECK(r.err.find("deg.csv: column 'q' is logged in deg (line 2) and would be read in rad: give --position-unit deg") !=
        std::string::npos);
  r = fit("ms.csv", {"--time", "t [ms]"});
  CHECK(r.exit_code == 1);
  CHECK(r.err.find("column 't [ms]' is logged in ms (its name) and would be read in s: give --time-unit ms") !=
        std::string::npos);
  const auto M = [&](const std::string& log) {
    return pgnn::json::parse_file(dir / (log + ".report.json")).at("combinations").at("M").as_number();
  };
  REQUIRE(fit("rad.csv", {}).exit_code == 0);
  REQUIRE(fit("deg.csv", {"--position-unit", "deg"}).exit_code == 0);
  REQUIRE(fit("ms.csv", {"--time", "t [ms]", "--time-unit", "ms"}).exit_code == 0);
  CHECK(M("deg.csv") == Approx(M("rad.csv")).epsilon(1e-6));
  CHECK(M("ms.csv") == Approx(M("rad.csv")).epsilon(1e-6));
  // A unit the tool does not read is refused with the unit and scale to give (a log in turns read
  // as rad was a model 2 pi off in every parameter, with no message); encoder counts, a velocity
  // named as the position and a sample counter as the time, each with its own way out.
  write(dir / "rev.csv", "t,q,u\ns,rev,N m\n" + body(pendulum_log(3000, 2e-3, 0.5 / M_PI)));
  r = fit("rev.csv", {});
  CHECK(r.exit_code == 1);
  CHECK(r.err.find("rev.csv: column 'q' is logged in rev (line 2), which the tool does not read: give --position-unit rad "
                   "--position-scale 6.283185307179586 (rad per rev)") != std::string::npos);
  REQUIRE(fit("rev.csv", {"--position-scale", "6.283185307179586"}).exit_code == 0);
  CHECK(M("rev.csv") == Approx(M("rad.csv")).epsilon(1e-6));
  write(dir / "counts.csv", "t,q [counts],u\n" + body(rad));
  r = fit("counts.csv", {"--position", "q [counts]"});
  CHECK(r.exit_code == 1);
  CHECK(r.err.find("column 'q [counts]' is logged in counts (its name), encoder counts, which the tool does not read as a "
                   "position: give --position-scale K") != std::string::npos);
  write(dir / "velocity.csv", "t,q,u\ns,rad/s,N m\n" + body(rad));
  r = fit("velocity.csv", {});
  CHECK(r.exit_code == 1);
  CHECK(r.err.find("column 'q' is logged in rad/s (line 2), a velocity, not a position: name the position column with "
                   "--position NAME") != std::string::npos);
  write(dir / "counter.csv", "t,q,u\nsamples,rad,N m\n" + body(rad));
  r = fit("counter.csv", {});
  CHECK(r.exit_code == 1);
  CHECK(r.err.find("column 't' is logged in samples (line 2), a sample counter, not a time: give --dt SECONDS") !=
        std::string::npos);
  // A unit given on the command line wins, with a warning.
  REQUIRE(fit("deg.csv", {"--position-unit", "rad"}).exit_code == 0);
  const std::string warnings = pgnn::json::dump(pgnn::json::parse_file(dir / "deg.csv.report.json").at("data"));
  CHECK(warnings.find("column 'q' is logged in deg (line 2) but read in rad, as the options say") != std::string::npos);
  // So does a --position-scale (here deg to rad by hand).
  REQUIRE(fit("deg.csv", {"--position-scale", "0.017453292519943295"}).exit_code == 0);
  CHECK(M("deg.csv") == Approx(M("rad.csv")).epsilon(1e-6));
  // The input's stated unit goes into the model file: eval of a log in mA with a model made from
  // one in N m was a 1000x feedforward error (99.9 % relative error, no message); now it is
  // refused, and an --input-scale takes charge of it. Records of different input units do not fit
  // together.
  std::string milli = "t,q,u\ns,deg,mN m\n";
  const std::string deg_body = body(deg);
  for (std::size_t a = 0; a < deg_body.size();) {
    const std::size_t c2 = deg_body.find(',', deg_body.find(',', a) + 1), e = deg_body.find('\n', a);
    char u[40];
    std::snprintf(u, sizeof u, "%.12g", 1e3 * std::stod(deg_body.substr(c2 + 1, e - c2 - 1)));
    milli += deg_body.substr(a, c2 + 1 - a) + u + "\n";
    a = e + 1;
  }
  write(dir / "milli.csv", milli);
  REQUIRE(fit("deg.csv", {"--position-unit", "deg"}).exit_code == 0);
  const auto eval = [&](const std::string& log, std::vector<std::string> extra) {
    std::vector<std::string> args = {"eval",    "--model", dir / "deg.csv.json",     "--data",
                                     dir / log, "--out",   dir / (log + ".eval.csv")};
    args.insert(args.end(), extra.begin(), extra.end());
    return run(dir, args);
  };
  r = eval("milli.csv", {});
  CHECK(r.exit_code == 1);
  CHECK(r.err.find("milli.csv: the input column 'u' is logged in mN m, and the model was made from a log with the input in N m: "
                   "convert the log, or give --input-scale K") != std::string::npos);
  CHECK_FALSE(std::filesystem::exists(dir / "milli.csv.eval.csv"));
  REQUIRE(eval("deg.csv", {}).exit_code == 0);
  r = eval("milli.csv", {"--input-scale", "0.001"});
  CHECK(r.exit_code == 0);
  CHECK(r.err.find("read with --input-scale 0.001, as the options say") != std::string::npos);
  const auto rms = [&](const std::string& log) {
    return pgnn::json::parse_file(dir / (log + ".eval.report.json")).at("residual").at("rms").as_number();
  };
  CHECK(rms("milli.csv") == Approx(rms("deg.csv")).epsilon(1e-6));
  // A scale kept in the model from its own fit does not take charge of another log's unit.
  REQUIRE(fit("milli.csv", {"--position-unit", "deg", "--input-scale", "0.001"}).exit_code == 0);
  r = run(dir, {"eval", "--model", dir / "milli.csv.json", "--data", dir / "deg.csv", "--out", dir / "back.eval.csv"});
  CHECK(r.exit_code == 1);
  CHECK(r.err.find("deg.csv: the input column 'u' is logged in N m, and the model was made from a log with the input in mN m") !=
        std::string::npos);
  r = fit("deg.csv", {"--position-unit", "deg", "--data", dir / "milli.csv"});
  CHECK(r.exit_code == 1);
  CHECK(r.err.find("milli.csv: the input is logged in mN m, in " + (dir / "deg.csv") + " in N m") != std::string::npos);
}

TEST_CASE("pgnn CLI: fit and discover share the robust starting fit (pendulum-like roll axis)", "[cli][records]") {
  if (!binary_present()) return;
  TempDir dir;
  write(dir / "p.csv", pendulum_log());
  Run r = run(
      dir, {"fit", "--data", dir / "p.csv", "--model", "roll-axis", "--method", "physical", "--out", dir / "m.json", "--quiet"});
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  const pgnn::json::Value rep = pgnn::json::parse_file(dir / "m.report.json");
  const auto& c = rep.at("combinations");
  CHECK(c.at("M").as_number() == Approx(0.0626).epsilon(0.02));
  CHECK(c.at("m*z").as_number() == Approx(-0.1022).epsilon(0.02));
  CHECK(std::abs(c.at("m*y").as_number()) < 0.005);
  CHECK(rep.at("parameters").at("J_xx").as_number() > 0);
  CHECK(rep.at("residual").at("relative").as_number() < 0.05);
  // discover starts from the same fit: no rank deficiency at y = z = 0.
  r = run(dir, {"discover", "--data", dir / "p.csv", "--model", "roll_axis", "--max-effects", "1", "--replicates", "19",
                "--report", dir / "d.json"});
  INFO(r.err);
  CHECK(r.exit_code == 0);
  CHECK(r.err.find("rank 3 of 5") == std::string::npos);
  if (r.exit_code == 0) {
    const pgnn::json::Value d = pgnn::json::parse_file(dir / "d.json");
    const double mz = d.at("final_parameters").at("m").as_number() * d.at("final_parameters").at("z").as_number();
    CHECK(mz == Approx(-0.1022).epsilon(0.05));
  }
}
