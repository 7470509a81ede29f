// Model file: bit-exact round trip, and a clear error (file, field, expectation) for every way
// a file can be wrong.
#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>

#include <pgnn/io/model_file.hpp>
#include <pgnn/models/linear_axis_model.hpp>
#include <pgnn/models/roll_axis_model.hpp>
#include <pgnn/nn/fixed_mlp.hpp>
#include <pgnn/nn/random.hpp>

using namespace pgnn;
namespace fs = std::filesystem;

namespace {
fs::path tmpdir() {
  const fs::path d = fs::temp_directory_path() / ("pgnn_model_test_" + std::to_string(::getpid()));
  fs::create_directories(d);
  return d;
}
template <class S>
PgnnFeedforward<RollAxisModel<S>> trained_like() {
  PgnnFeedforward<RollAxisModel<S>> ff;
  ff.model.base.set_phi(S(0.349));
  Effect<S> e;
  e.kind = EffectKind::stribeck_friction;
  e.p = {S(0.01), S(0.001), S(0)};
  ff.model.add_effect(e);
  ff.zeta.resize(ff.model.num_params());
  ff.zeta << S(9.87654321), S(1.0 / 3.0), S(2.5e-7), S(-0.1), S(0.0221), S(-0.0131);
  ff.zeta_physical = ff.zeta;
  ff.zeta_physical(0) = S(9.5);  // the physical fit the training started from
  ff.net = Mlp<S>(4, {30, 30});
  ff.net.init_glorot(5);
  SplitMix64 r(2);
  for (Index i = 0; i < ff.net.num_params(); ++i) ff.net.params()(i) += S(1e-3 * r.normal());
  ff.standardizer.mean << S(0.1), S(-0.2), S(0.3), S(0.01);
  ff.standardizer.scale << S(0.5), S(0.25), S(1.5), S(0.999);
  ff.sample_time = S(0.002);
  ff.lambda = S(0.1);
  ff.method = "pgnn-op";
  ff.provenance = Provenance{"log.csv", "0123456789abcdef", "--lambda 0.1", kVersion};
  return ff;
}
void write(const fs::path& p, const std::string& s) { std::ofstream(p, std::ios::binary) << s; }
std::string read(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}
std::string replace(std::string s, const std::string& a, const std::string& b) {
  const auto at = s.find(a);
  REQUIRE(at != std::string::npos);
  return s.replace(at, a.size(), b);
}
}  // namespace

TEMPLATE_TEST_CASE("A saved model loads and evaluates bit-identically", "[model-file]", double, float) {
  using S = TestType;
  const auto ff = trained_like<S>();
  const fs::path p = tmpdir() / (std::string("rt_") + (sizeof(S) == 4 ? "f" : "d") + ".json");
  save_model(ff, p.string());
  const auto back = load_model<RollAxisModel<S>>(p.string(), 0.002);
  CHECK(back.zeta == ff.zeta);
  CHECK(back.zeta_physical == ff.zeta_physical);
  CHECK(back.net.params() == ff.net.params());
  CHECK(back.standardizer.scale == ff.standardizer.scale);
  CHECK(back.model.effects.size() == 1);
  CHECK(back.provenance.options == "--lambda 0.1");
  Motion<S> m{VectorX<S>::LinSpaced(200, S(-1), S(1)), VectorX<S>::LinSpaced(200, S(-0.3), S(0.4)),
              VectorX<S>::LinSpaced(200, S(2), S(-2))};
  const auto a = ff.evaluate(m), b = back.evaluate(m);
  CHECK(a.f == b.f);  // bit-identical
  const VectorX<double> w = VectorX<double>::LinSpaced(200, 0.0, 1.0);
  CHECK(ff.evaluate_faded(m, w).f == back.evaluate_faded(m, w).f);
  // Saving again gives the same bytes.
  const fs::path p2 = tmpdir() / "rt2.json";
  save_model(back, p2.string());
  CHECK(read(p) == read(p2));
  FixedMlp<S, 4, 30, 30> fixed(back.net);
  using Wrong = FixedMlp<S, 4, 20, 30>;
  CHECK_THROWS_WITH(Wrong(back.net), Catch::Contains("architecture mismatch") && Catch::Contains("4-30-30-1"));
}

TEST_CASE("Model file errors name the file, the field and what was expected", "[model-file][errors]") {
  const auto ff = trained_like<double>();
  const fs::path dir = tmpdir();
  const fs::path good = dir / "good.json";
  save_model(ff, good.string());
  const std::string text = read(good);
  auto load_text = [&](const std::string& t) {
    const fs::path p = dir / "bad.json";
    write(p, t);
    return load_model<RollAxisModeld>(p.string());
  };
  using Catch::Contains;
  CHECK_THROWS_WITH(load_model<RollAxisModeld>((dir / "missing.json").string()), Contains("missing.json"));
  CHECK_THROWS_WITH(load_text(text.substr(0, text.size() / 2)), Contains("bad.json:"));  // truncated
  CHECK_THROWS_WITH(load_text("\x01\x02garbage\xff"), Contains("bad.json:1:1"));
  CHECK_THROWS_WITH(load_text(""), Contains("bad.json"));
  CHECK_THROWS_WITH(load_text(replace(text, "\"format_version\": 1", "\"format_version\": 7")),
                    Contains("format_version") && Contains("expected format version 1, got 7"));
  CHECK_THROWS_WITH(load_text(replace(text, "\"lambda\":", "\"lambda_x\":")), Contains("missing field 'lambda'"));
  CHECK_THROWS_WITH(load_text(replace(text, "\"hidden\": [30, 30]", "\"hidden\": [30, 29]")),
                    Contains("network.layers[1].weights") && Contains("expected an array of 870 numbers"));
  CHECK_THROWS_WITH(load_text(replace(text, "\"sample_time\": 0.002", "\"sample_time\": NaN")), Contains("bad.json:"));
  CHECK_THROWS_WITH(load_text(replace(text, "\"sample_time\": 0.002", "\"sample_time\": -1")),
                    Contains("sample_time") && Contains("positive"));
  CHECK_THROWS_WITH(load_text(replace(text, "\"kind\": \"roll_axis\"", "\"kind\": \"linear_axis\"")),
                    Contains("physical_model.kind") && Contains("expected physical model \"roll_axis\""));
  CHECK_THROWS_WITH(load_text(replace(text, "\"name\": \"stribeck_friction\"", "\"name\": \"magic\"")),
                    Contains("unknown effect 'magic'"));
  CHECK_THROWS_WITH(load_text(replace(text, "\"v_s\": 0.01", "\"v_s\": -0.01")), Contains("v_s") && Contains("positive"));
  CHECK_THROWS_WITH(load_text(replace(text, "\"output_bias\": false", "\"output_bias\": true")), Contains("output_bias"));
  CHECK_THROWS_WITH(load_text(replace(text, "\"J_xx\"", "\"Jxx\"")),
                    Contains("zeta.names[1]") && Contains("expected parameter \"J_xx\""));
  CHECK_THROWS_WITH(load_text(replace(text, "\"scale\": [0.5", "\"scale\": [0")), Contains("standardization.scale[0]"));
  CHECK_THROWS_WITH(load_text(replace(text, "\"zeta_physical\": [", "\"zeta_physical\": [1, ")),
                    Contains("zeta_physical") && Contains("expected an array of 6 numbers"));
  CHECK_THROWS_WITH(load_text(replace(text, "\"sample_time\": 0.002", "\"sample_time\": 1e999")), Contains("bad.json:"));
  // The controller's sample time must match.
  CHECK_THROWS_WITH(load_model<RollAxisModeld>(good.string(), 0.001),
                    Contains("sample_time") && Contains("controller runs at Ts = 0.001"));
  CHECK(peek_model_kind(good.string()) == "roll_axis");
  // A physical-only model (no network) round-trips too.
  PgnnFeedforward<LinearAxisModeld> lin;
  lin.zeta = VectorX<double>::Ones(4);
  lin.sample_time = 0.001;
  save_model(lin, (dir / "lin.json").string());
  CHECK_FALSE(load_model<LinearAxisModeld>((dir / "lin.json").string()).has_network());
}

TEST_CASE("Model files load into either scalar type; out-of-range numbers are refused", "[model-file][scalar]") {
  const fs::path dir = tmpdir();
  const auto ff = trained_like<double>();
  const auto fff = trained_like<float>();
  save_model(ff, (dir / "d.json").string());
  save_model(fff, (dir / "f.json").string());
  CHECK(read(dir / "f.json").find("\"scalar\": \"float\"") != std::string::npos);
  // float -> double is exact; double -> float rounds each number to the nearest float.
  const auto up = load_model<RollAxisModeld>((dir / "f.json").string());
  CHECK(up.net.params() == fff.net.params().cast<double>());
  const auto down = load_model<RollAxisModel<float>>((dir / "d.json").string());
  CHECK(down.net.params() == ff.net.params().cast<float>());
  CHECK(down.standardizer.mean == ff.standardizer.mean.cast<float>());
  const std::string text = read(dir / "d.json");
  auto load_float = [&](const std::string& t) {
    write(dir / "bad.json", t);
    return load_model<RollAxisModel<float>>((dir / "bad.json").string());
  };
  using Catch::Contains;
  CHECK_THROWS_WITH(load_float(replace(text, "\"scalar\": \"double\"", "\"scalar\": \"half\"")),
                    Contains("field 'scalar'") && Contains("expected \"float\" or \"double\", got 'half'"));
  CHECK_THROWS_WITH(load_float(replace(text, "\"scalar\":", "\"scalr\":")), Contains("missing field 'scalar'"));
  // Beyond float's range: refused with the field name (a cast would be undefined behaviour).
  CHECK_THROWS_WITH(load_float(replace(text, "\"mean\": [0.1", "\"mean\": [1e39")),
                    Contains("field 'standardization.mean[0]'") && Contains("within the range of float"));
  CHECK_THROWS_WITH(load_float(replace(text, "\"scale\": [0.5", "\"scale\": [4e38")), Contains("standardization.scale[0]"));
  const std::string wide_env = replace(text, "\"q\": [", "\"q\": [-1e300, ");
  const std::string env_text = replace(wide_env, "-1e300, ", "-1e300, 1e300], \"q_old\": [");
  CHECK_THROWS_WITH(load_float(env_text), Contains("field 'envelope.q[0]'") && Contains("within the range of float"));
  // The unbounded default envelope (+-max of double) stays unbounded in float.
  CHECK(down.envelope.hi[0] == std::numeric_limits<float>::max());
  CHECK(down.envelope.lo[2] == std::numeric_limits<float>::lowest());
  // As double, the same file loads.
  write(dir / "wide.json", env_text);
  CHECK(load_model<RollAxisModeld>((dir / "wide.json").string()).envelope.hi[0] == 1e300);
}

TEST_CASE("Sample times equal within a relative tolerance are accepted", "[model-file][sample-time]") {
  const fs::path dir = tmpdir();
  auto ff = trained_like<double>();
  ff.sample_time = 0.99998e-3;  // median step of the training log
  const std::string p = (dir / "ts.json").string();
  save_model(ff, p);
  CHECK(load_model<RollAxisModeld>(p, 1.00001e-3).sample_time == 0.99998e-3);  // default tolerance 1e-3
  using Catch::Contains;
  CHECK_THROWS_WITH(load_model<RollAxisModeld>(p, 1.00001e-3, 1e-6), Contains("trained at Ts = 0.00099998 s") &&
                                                                         Contains("controller runs at Ts = 0.00100001 s") &&
                                                                         Contains("tolerance 1e-06"));
  CHECK_THROWS_WITH(load_model<RollAxisModeld>(p, 1.1e-3), Contains("tolerance 0.001") && Contains("Ts = 0.0011 s"));
}

TEST_CASE("A model file larger than the model-file limit is refused before it is read", "[model-file][limits]") {
  const fs::path p = tmpdir() / "huge.json";
  write(p, "{}");
  fs::resize_file(p, kModelFileLimits.max_bytes + 1);
  CHECK_THROWS_WITH(load_model<RollAxisModeld>(p.string()),
                    Catch::Contains("huge.json: file is too large for a model file") && Catch::Contains("at most 8 MiB"));
  fs::remove(p);
}
