#include <pgnn/io/json.hpp>

#include <catch2/catch.hpp>

#include "support/test_support.hpp"

#include <cmath>
#include <cstdlib>
#include <new>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <random>
#include <string>
#include <unistd.h>

// Live heap bytes through the replaced global operator new (a size header before each block).
namespace {
std::size_t g_live = 0, g_peak = 0;
void* counted_alloc(std::size_t n) {
  void* p = std::malloc(n + 16);
  if (!p) throw std::bad_alloc();
  *static_cast<std::size_t*>(p) = n;
  g_live += n;
  if (g_live > g_peak) g_peak = g_live;
  return static_cast<char*>(p) + 16;
}
void counted_free(void* p) noexcept {
  if (!p) return;
  void* base = static_cast<char*>(p) - 16;
  g_live -= *static_cast<std::size_t*>(base);
  std::free(base);
}
}  // namespace
void* operator new(std::size_t n) { return counted_alloc(n); }
void* operator new[](std::size_t n) { return counted_alloc(n); }
void* operator new(std::size_t n, const std::nothrow_t&) noexcept {
  try {
    return counted_alloc(n);
  } catch (...) {
    return nullptr;
  }
}
void* operator new[](std::size_t n, const std::nothrow_t& t) noexcept { return operator new(n, t); }
void operator delete(void* p) noexcept { counted_free(p); }
void operator delete[](void* p) noexcept { counted_free(p); }
void operator delete(void* p, std::size_t) noexcept { counted_free(p); }
void operator delete[](void* p, std::size_t) noexcept { counted_free(p); }
void operator delete(void* p, const std::nothrow_t&) noexcept { counted_free(p); }
void operator delete[](void* p, const std::nothrow_t&) noexcept { counted_free(p); }

namespace fs = std::filesystem;
using Catch::Matchers::Contains;
using pgnn::json::parse;
using pgnn::json::Value;

using pgnn_test::error_of;

namespace {

std::string parse_error(const std::string& text) {
  return error_of([&] { parse(text, "in.json"); });
}

std::uint64_t bits(double x) {
  std::uint64_t b = 0;
  std::memcpy(&b, &x, sizeof b);
  return b;
}

double round_trip(double x) {
  Value v = Value::array();
  v.push_back(x);
  return parse(pgnn::json::dump(v), "rt.json").as_array().at(0).as_number();
}

}  // namespace

TEST_CASE("json parses all value types and remembers locations", "[json]") {
  const Value v = parse(
      "{\n  \"name\": \"pgnn\",\n  \"net\": {\"layers\": [{\"w\": [1, 2.5]}, {\"w\": []}]},\n"
      "  \"on\": true, \"off\": false, \"none\": null, \"n\": -12\n}",
      "model.json");
  CHECK(v.is_object());
  CHECK(v.size() == 6);
  CHECK(v.at("name").as_string() == "pgnn");
  CHECK(v.at("on").as_bool());
  CHECK_FALSE(v.at("off").as_bool());
  CHECK(v.at("none").is_null());
  CHECK(v.at("n").as_int() == -12);
  CHECK(v.contains("net"));
  CHECK_FALSE(v.contains("nope"));
  const Value& w = v.at("net").at("layers").at(0).at("w");
  CHECK(w.path() == "net.layers[0].w");
  CHECK(w.source() == "model.json");
  CHECK(w.line() == 3);
  CHECK(w.column() == 28);
  CHECK(w.as_number_array() == std::vector<double>{1.0, 2.5});
  CHECK(w.as_number_array(2).size() == 2);
  // Insertion order is kept.
  const auto& members = v.as_object();
  CHECK(members[0].first == "name");
  CHECK(members[5].first == "n");
  CHECK(parse("  42 ", "s.json").as_number() == 42.0);
  CHECK(parse("\xEF\xBB\xBF[]", "bom.json").as_array().empty());
}

TEST_CASE("json accessor errors name source, field path and location", "[json]") {
  const Value v = parse(
      "{\"network\": {\"layers\": [{\"weights\": [1]}, {\"weights\": [1, 2, 3],\n"
      "\"n\": 2.5, \"big\": 3e10, \"s\": \"x\"}]}}",
      "model.json");
  const Value& layer = v.at("network").at("layers").at(1);
  std::string msg = error_of([&] { layer.at("weights").as_number_array(900); });
  CHECK_THAT(msg, Contains("model.json: field 'network.layers[1].weights': expected an array of 900 numbers, got 3"));
  CHECK_THAT(msg, Contains("line 1, column 55"));

  msg = error_of([&] { layer.at("bias"); });
  CHECK_THAT(msg, Contains("model.json: missing field 'network.layers[1].bias'"));
  CHECK_THAT(msg, Contains("weights, n, big, s"));

  msg = error_of([&] { layer.at("n").as_int(); });
  CHECK_THAT(msg, Contains("field 'network.layers[1].n': expected an integer, got 2.5 (line 2, column 6)"));
  msg = error_of([&] { layer.at("big").as_int(); });
  CHECK_THAT(msg, Contains("expected an integer in ["));
  CHECK_THAT(msg, Contains("got 30000000000"));
  msg = error_of([&] { layer.at("weights").at(2).as_int(5, 10); });
  CHECK_THAT(msg, Contains("field 'network.layers[1].weights[2]': expected an integer in [5, 10], got 3"));
  msg = error_of([&] { layer.at("s").as_number(); });
  CHECK_THAT(msg, Contains("field 'network.layers[1].s': expected a number, got a string"));
  msg = error_of([&] { layer.at("s").as_bool(); });
  CHECK_THAT(msg, Contains("expected a boolean, got a string"));
  msg = error_of([&] { layer.at("n").as_string(); });
  CHECK_THAT(msg, Contains("expected a string, got a number"));
  msg = error_of([&] { layer.at("n").as_array(); });
  CHECK_THAT(msg, Contains("expected an array, got a number"));
  msg = error_of([&] { layer.at("n").at("x"); });
  CHECK_THAT(msg, Contains("expected an object, got a number"));
  msg = error_of([&] { layer.at("weights").at(7); });
  CHECK_THAT(msg, Contains("field 'network.layers[1].weights': expected an array with an element [7], got 3 elements"));
  msg = error_of([&] { v.as_array(); });
  CHECK_THAT(msg, Contains("model.json: top-level value: expected an array, got an object"));

  const Value mixed = parse("{\"w\": [1, \"two\", 3]}", "m.json");
  msg = error_of([&] { mixed.at("w").as_number_array(); });
  CHECK_THAT(msg, Contains("m.json: field 'w[1]': expected a number, got a string (line 1, column 11)"));
  msg = error_of([&] { mixed.at("w").as_number_array(3); });
  CHECK_THAT(msg, Contains("field 'w[1]'"));
  msg = error_of([&] { mixed.as_number_array(); });
  CHECK_THAT(msg, Contains("expected an array of numbers, got an object"));

  msg = error_of([&] { layer.at("weights").fail("must be sorted"); });
  CHECK_THAT(msg, Contains("model.json: field 'network.layers[1].weights': must be sorted"));
}

TEST_CASE("json syntax errors give source:line:column: expected X, got Y", "[json]") {
  CHECK_THAT(parse_error(""), Contains("in.json:1:1: expected a JSON value, got end of input"));
  CHECK_THAT(parse_error("   "), Contains("in.json:1:4: expected a JSON value, got end of input"));
  CHECK_THAT(parse_error("[1,\n 2,]"), Contains("in.json:2:4: expected a JSON value, got ']'"));
  CHECK_THAT(parse_error("{\"a\":1,}"), Contains("in.json:1:8: expected a string (object key), got '}'"));
  CHECK_THAT(parse_error("{a:1}"), Contains("in.json:1:2: expected a string (object key), got 'a'"));
  CHECK_THAT(parse_error("{\"a\" 1}"), Contains("in.json:1:6: expected ':' after the object key, got '1'"));
  CHECK_THAT(parse_error("{\"a\":1 \"b\":2}"), Contains("in.json:1:8: expected ',' or '}', got '\"'"));
  CHECK_THAT(parse_error("[1 2]"), Contains("in.json:1:4: expected ',' or ']', got '2'"));
  CHECK_THAT(parse_error("[1"), Contains("in.json:1:3: expected ',' or ']', got end of input"));
  CHECK_THAT(parse_error("{\"a\":1, \"a\":2}"), Contains("in.json:1:9: expected unique object keys, got duplicate key 'a'"));
  CHECK_THAT(parse_error("tru"), Contains("in.json:1:4: expected 'true', got end of input"));
  CHECK_THAT(parse_error("nul1"), Contains("in.json:1:4: expected 'null', got '1'"));
  CHECK_THAT(parse_error("fals e"), Contains("in.json:1:5: expected 'false', got a space"));
  CHECK_THAT(parse_error("1 2"), Contains("in.json:1:3: expected end of input, got '2'"));
  CHECK_THAT(parse_error("{} x"), Contains("in.json:1:4: expected end of input, got 'x'"));
  CHECK_THAT(parse_error("NaN"), Contains("in.json:1:1: expected a JSON value, got 'N'"));
  CHECK_THAT(parse_error("\x01"), Contains("in.json:1:1: expected a JSON value, got control character U+0001"));
  CHECK_THAT(parse_error("\xff"), Contains("in.json:1:1: expected a JSON value, got byte 0xFF"));
}

TEST_CASE("json numbers are strict and range-checked", "[json]") {
  CHECK_THAT(parse_error("01"), Contains("in.json:1:2: expected '.', 'e' or the end of the number after a leading 0, got '1'"));
  CHECK_THAT(parse_error("-"), Contains("in.json:1:2: expected a digit, got end of input"));
  CHECK_THAT(parse_error("+1"), Contains("in.json:1:1: expected a JSON value, got '+'"));
  CHECK_THAT(parse_error(".5"), Contains("in.json:1:1: expected a JSON value, got '.'"));
  CHECK_THAT(parse_error("1."), Contains("in.json:1:3: expected a digit after the decimal point, got end of input"));
  CHECK_THAT(parse_error("1.e5"), Contains("expected a digit after the decimal point, got 'e'"));
  CHECK_THAT(parse_error("1e"), Contains("in.json:1:3: expected a digit in the exponent, got end of input"));
  CHECK_THAT(parse_error("1e+"), Contains("expected a digit in the exponent"));
  CHECK_THAT(parse_error("[0, 1e400]"), Contains("in.json:1:5: expected a number representable as a double"));
  CHECK_THAT(parse_error("[0, 1e400]"), Contains("got '1e400'"));
  CHECK_THAT(parse_error("-1e400"), Contains("got '-1e400'"));
  // Underflow reads as a zero of the token's sign (the correctly rounded value); overflow is an error.
  CHECK(parse("1e-400", "in.json").as_number() == 0.0);
  CHECK_FALSE(std::signbit(parse("1e-400", "in.json").as_number()));
  CHECK(std::signbit(parse("-1e-400", "in.json").as_number()));
  CHECK(parse("[4.9e-324]", "in.json").at(0).as_number() > 0.0);  // the smallest subnormal still reads
  CHECK_THAT(parse_error("-1e400"),
             Contains("expected a number representable as a double (magnitude at most 1.8e308), got '-1e400'"));
  CHECK(parse("-0", "z.json").as_number() == 0.0);
  CHECK(std::signbit(parse("-0", "z.json").as_number()));
  CHECK(parse("1E+2", "e.json").as_number() == 100.0);
  CHECK(parse("4.9e-324", "d.json").as_number() == std::numeric_limits<double>::denorm_min());
  CHECK(parse("1.7976931348623157e308", "m.json").as_number() == std::numeric_limits<double>::max());
  CHECK(parse("0e-400", "z.json").as_number() == 0.0);
}

TEST_CASE("json strings: escapes, surrogate pairs, UTF-8 and control characters", "[json]") {
  CHECK(parse(R"("a\"b\\c\/d\b\f\n\r\t")", "s.json").as_string() == "a\"b\\c/d\b\f\n\r\t");
  CHECK(parse(R"("\u00e9\u20AC")", "s.json").as_string() == "\xC3\xA9\xE2\x82\xAC");
  CHECK(parse(R"("\ud83d\ude00")", "s.json").as_string() == "\xF0\x9F\x98\x80");
  CHECK(parse(R"("\u0000")", "s.json").as_string() == std::string(1, '\0'));
  CHECK(parse("\"\xC3\xA9\"", "s.json").as_string() == "\xC3\xA9");
  CHECK_THAT(parse_error(R"("\ud83d")"),
             Contains("in.json:1:8: expected '\\u' with a low surrogate after a high surrogate, got '\"'"));
  CHECK_THAT(parse_error(R"("\ud83d\u0041")"),
             Contains("in.json:1:2: expected a low surrogate after a high surrogate, got a lone high surrogate"));
  CHECK_THAT(parse_error(R"("\ude00")"),
             Contains("in.json:1:2: expected a high surrogate before a low surrogate, got a lone low surrogate"));
  CHECK_THAT(parse_error(R"("\u12G4")"), Contains("in.json:1:6: expected 4 hex digits after \\u, got 'G'"));
  CHECK_THAT(parse_error(R"("\x")"), Contains("in.json:1:3: expected an escape character (one of"));
  CHECK_THAT(parse_error("\"a\nb\""), Contains("in.json:1:3: expected an escape sequence (raw control characters are not allowed "
                                               "in strings), got control character U+000A"));
  CHECK_THAT(parse_error("\"a\tb\""), Contains("got control character U+0009"));
  CHECK_THAT(parse_error("\"abc"), Contains("in.json:1:5: expected '\"' closing the string, got end of input"));
  CHECK_THAT(parse_error("\"\xC3\""), Contains("in.json:1:2: expected valid UTF-8, got byte 0xC3"));
  CHECK_THAT(parse_error("\"\xC0\x80\""), Contains("expected valid UTF-8"));          // overlong NUL
  CHECK_THAT(parse_error("\"\xED\xA0\x80\""), Contains("expected valid UTF-8"));      // encoded surrogate
  CHECK_THAT(parse_error("\"\xF4\x90\x80\x80\""), Contains("expected valid UTF-8"));  // > U+10FFFF
  // Columns count characters, not bytes.
  CHECK_THAT(parse_error("[\"\xC3\xA9\xC3\xA9\", x]"), Contains("in.json:1:8: expected a JSON value, got 'x'"));
}

TEST_CASE("json nesting depth is limited", "[json]") {
  const int limit = pgnn::json::max_depth;
  CHECK_NOTHROW(parse(std::string(limit, '[') + std::string(limit, ']'), "deep.json"));
  const std::string too_deep = std::string(limit + 1, '[') + std::string(limit + 1, ']');
  CHECK_THAT(parse_error(too_deep), Contains("in.json:1:257: expected at most 256 nested arrays/objects, got '['"));
  CHECK_THAT(parse_error(std::string(100000, '[')), Contains("expected at most 256 nested arrays/objects"));
  std::string objects;
  for (int i = 0; i <= limit; ++i) objects += "{\"a\":";
  CHECK_THAT(parse_error(objects), Contains("expected at most 256 nested arrays/objects"));

  Value deep;
  Value* cur = &deep;
  for (int i = 0; i <= limit; ++i) cur = &(*cur)["k"];
  CHECK_THAT(error_of([&] { pgnn::json::dump(deep); }), Contains("cannot write more than 256 nested arrays/objects"));
}

TEST_CASE("json large objects reject duplicate keys", "[json]") {
  std::string text = "{";
  for (int i = 0; i < 100; ++i) text += "\"k" + std::to_string(i) + "\":" + std::to_string(i) + ",";
  CHECK(parse(text + "\"end\":0}", "big.json").size() == 101);
  CHECK_THAT(parse_error(text + "\"k42\":0}"), Contains("duplicate key 'k42'"));
}

TEST_CASE("json builders and dump", "[json]") {
  Value v = Value::object();
  v["name"] = "pgnn";
  v["n"] = 3;
  v["x"] = 0.1;
  v["flag"] = true;
  v["none"] = nullptr;
  v["size"] = std::size_t{7};
  v["s"] = std::string("a\"b\\c\n\x01");
  Value& arr = v["layers"];
  arr.push_back(Value::object());
  arr.push_back(Value::array());
  Value w = Value::array();
  for (int i = 0; i < 3; ++i) w.push_back(i * 0.5);
  v["layers"].push_back(w);
  v["n"] = 4;  // overwrite keeps the position
  CHECK(pgnn::json::dump(v) ==
        "{\n"
        "  \"name\": \"pgnn\",\n"
        "  \"n\": 4,\n"
        "  \"x\": 0.1,\n"
        "  \"flag\": true,\n"
        "  \"none\": null,\n"
        "  \"size\": 7,\n"
        "  \"s\": \"a\\\"b\\\\c\\n\\u0001\",\n"
        "  \"layers\": [\n"
        "    {},\n"
        "    [],\n"
        "    [0, 0.5, 1]\n"
        "  ]\n"
        "}");
  CHECK(pgnn::json::dump(v, 0) ==
        R"({"name":"pgnn","n":4,"x":0.1,"flag":true,"none":null,"size":7,"s":"a\"b\\c\n\u0001","layers":[{},[],[0,0.5,1]]})");
  CHECK(parse(pgnn::json::dump(v), "rt.json") == v);
  CHECK(parse(pgnn::json::dump(v, 0), "rt.json") == v);
  CHECK(pgnn::json::dump(Value(1e15)) == "1000000000000000");
  CHECK(pgnn::json::dump(Value(-9007199254740991.0)) == "-9007199254740991");
  CHECK(pgnn::json::dump(Value(9007199254740992.0)) == "9007199254740992");
  CHECK(pgnn::json::dump(Value(1e300)) == "1e+300");
  CHECK(pgnn::json::dump(Value(-0.0)) == "-0");
  CHECK(pgnn::json::dump(Value("\xF0\x9F\x98\x80")) == "\"\xF0\x9F\x98\x80\"");

  Value scalar(5);
  CHECK_THAT(error_of([&] { scalar["x"]; }), Contains("expected an object, got a number"));
  CHECK_THAT(error_of([&] { scalar.push_back(1); }), Contains("expected an array, got a number"));
  CHECK_THAT(error_of([&] { scalar.size(); }), Contains("expected an array or an object, got a number"));
}

TEST_CASE("json dump rejects what JSON cannot hold, naming the path", "[json]") {
  Value v;
  v["net"]["w"].push_back(1.0);
  v["net"]["w"].push_back(std::numeric_limits<double>::quiet_NaN());
  CHECK_THAT(error_of([&] { pgnn::json::dump(v); }),
             Contains("json::dump: field 'net.w[1]': cannot write the non-finite number"));
  Value inf = Value::array();
  inf.push_back(-std::numeric_limits<double>::infinity());
  CHECK_THAT(error_of([&] { pgnn::json::dump(inf); }), Contains("field '[0]': cannot write the non-finite number -inf"));
  CHECK_THAT(error_of([&] { pgnn::json::dump(Value(std::numeric_limits<double>::infinity())); }),
             Contains("top-level value: cannot write the non-finite number inf"));
  Value bad;
  bad["name"] = std::string("\xC3");
  CHECK_THAT(error_of([&] { pgnn::json::dump(bad); }), Contains("field 'name': cannot write a string that is not valid UTF-8"));
  Value built = Value(std::numeric_limits<double>::infinity());
  CHECK_THAT(error_of([&] { built.as_number(); }), Contains("expected a finite number, got inf"));
}

TEST_CASE("json numbers round-trip bit-exactly", "[json]") {
  const double specials[] = {0.1,
                             -0.0,
                             0.0,
                             1e-300,
                             std::numeric_limits<double>::max(),
                             -std::numeric_limits<double>::max(),
                             std::numeric_limits<double>::min(),
                             std::numeric_limits<double>::denorm_min(),
                             -std::numeric_limits<double>::denorm_min(),
                             2.2250738585072009e-308,  // largest subnormal
                             std::nextafter(1.0, 2.0),
                             1.0 / 3.0,
                             9007199254740991.0,
                             9007199254740993.0,
                             -123456789.0,
                             5e-324 * 12345};
  for (double x : specials) {
    INFO(pgnn::json::dump(Value(x)));
    CHECK(bits(round_trip(x)) == bits(x));
  }
  std::mt19937_64 rng(12345);
  int checked = 0;
  for (int i = 0; i < 200000; ++i) {
    const std::uint64_t b = rng();
    double x = 0.0;
    std::memcpy(&x, &b, sizeof x);
    if (!std::isfinite(x)) continue;
    const double y = round_trip(x);
    if (bits(y) != bits(x)) {
      INFO(pgnn::json::dump(Value(x)));
      CHECK(bits(y) == bits(x));
    }
    ++checked;
  }
  // Subnormals and ordinary magnitudes specifically.
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  for (int i = 0; i < 20000; ++i) {
    const double sub = unit(rng) * std::numeric_limits<double>::min();
    const double ordinary = unit(rng) * 1000.0;
    if (bits(round_trip(sub)) != bits(sub) || bits(round_trip(ordinary)) != bits(ordinary)) {
      FAIL("round trip changed " << pgnn::json::dump(Value(sub)) << " or " << pgnn::json::dump(Value(ordinary)));
    }
  }
  CHECK(checked > 190000);
}

TEST_CASE("json files: parse_file and write_file", "[json]") {
  pgnn_test::TempDir dir("json");
  const std::string path = (dir.path / "model.json").string();
  Value v;
  v["w"].push_back(0.1);
  v["w"].push_back(-2.0);
  pgnn::json::write_file(path, v);
  const Value back = pgnn::json::parse_file(path);
  CHECK(back == v);
  CHECK(back.source() == path);
  CHECK(back.at("w").path() == "w");

  const std::string missing = (dir.path / "missing.json").string();
  CHECK_THAT(error_of([&] { pgnn::json::parse_file(missing); }),
             Contains(missing + ": cannot open file: No such file or directory"));
  CHECK_THAT(error_of([&] { pgnn::json::parse_file(dir.path.string()); }),
             Contains(dir.path.string() + ": cannot read file: is a directory"));

  const std::string broken = (dir.path / "broken.json").string();
  std::ofstream(broken) << "{\n  \"a\": [1, 2,\n}";
  CHECK_THAT(error_of([&] { pgnn::json::parse_file(broken); }), Contains(broken + ":3:1: expected a JSON value, got '}'"));

  // Files above the limit are refused before they are read (sparse file: no disk use).
  const std::string huge = (dir.path / "huge.json").string();
  std::ofstream(huge) << "[]";
  fs::resize_file(huge, pgnn::json::max_file_bytes + 1);
  CHECK_THAT(error_of([&] { pgnn::json::parse_file(huge); }), Contains(huge + ": file is too large"));
  CHECK_THAT(error_of([&] { pgnn::json::parse_file(huge); }), Contains("limit 256 MiB"));
}

TEST_CASE("json parsing takes bounded memory per value, and the value count is capped", "[json][memory]") {
  // The numbers of a network's weights: a value costs 48 bytes and 8 bytes of location; its
  // field path is built only for an error message.
  const std::size_t n = 100000;
  std::string text = "{\"network\": {\"layers\": [{\"weights\": [";
  for (std::size_t i = 0; i < n; ++i) text += i ? ",0.12345678901234567" : "0.12345678901234567";
  text += "]}]}}";
  const std::size_t base = g_live;
  g_peak = g_live;
  std::size_t retained = 0;
  {
    const Value v = parse(text, "big.json");
    retained = g_live - base;
    const Value& w = v.at("network").at("layers").at(0).at("weights");
    REQUIRE(w.size() == n);
    CHECK(w.at(n - 1).path() == "network.layers[0].weights[99999]");
    CHECK_THAT(error_of([&] { w.at(7).as_string(); }),
               Contains("big.json: field 'network.layers[0].weights[7]': expected a string"));
  }
  const double peak = double(g_peak - base) / double(n), kept = double(retained) / double(n);
  INFO("bytes per value: retained " << kept << ", peak " << peak << " (text: " << double(text.size()) / double(n) << ")");
  CHECK(kept <= 64);
  CHECK(peak <= 160);
  pgnn::json::Limits small;
  small.max_values = 1000;
  CHECK_THAT(error_of([&] { parse(text, "big.json", small); }),
             Contains("big.json:1:") && Contains("expected at most 1000 values in the document (json::Limits::max_values)"));
  CHECK(parse("[1, 2, 3]", "ok.json", pgnn::json::Limits{1 << 20, 4}).size() == 3);
}
