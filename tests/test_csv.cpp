#include <pgnn/io/csv.hpp>

#include <catch2/catch.hpp>

#include "support/test_support.hpp"

#include <clocale>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <string>
#include <unistd.h>

namespace fs = std::filesystem;
using Catch::Matchers::Contains;
namespace csv = pgnn::csv;

using pgnn_test::error_of;

namespace {

// The error of reading `text` and taking every column (a column's bad field is an error when the
// column is used).
std::string read_error(const std::string& text, const csv::Options& options = {}) {
  return error_of([&] {
    const csv::Table t = csv::read(text, "log.csv", options);
    for (const auto& name : t.names) t.column(name);
  });
}

}  // namespace

TEST_CASE("csv reads a numeric log", "[csv]") {
  const auto t = csv::read("t,q_ref,u\n0,1.5,-2\n0.01,1e-3,+3\n0.02,-0.5,4E2\n", "log.csv");
  CHECK(t.source == "log.csv");
  CHECK(t.names == std::vector<std::string>{"t", "q_ref", "u"});
  CHECK(t.rows() == 3);
  CHECK(t.has("q_ref"));
  CHECK_FALSE(t.has("q"));
  CHECK(t.column("t") == std::vector<double>{0.0, 0.01, 0.02});
  CHECK(t.column("q_ref") == std::vector<double>{1.5, 1e-3, -0.5});
  CHECK(t.column("u") == std::vector<double>{-2.0, 3.0, 400.0});
  CHECK_THAT(error_of([&] { t.column("x"); }), Contains("log.csv: no column 'x' (columns are: t, q_ref, u)"));
}

TEST_CASE("csv tolerates CRLF, BOM, missing or extra trailing newlines, whitespace, quoted names", "[csv]") {
  const std::vector<double> expected{1.0, 3.0};
  for (const std::string text :
       {"t,u\n1,2\n3,4", "t,u\r\n1,2\r\n3,4\r\n", "\xEF\xBB\xBFt,u\n1,2\n3,4\n", "t,u\n1,2\n3,4\n\n\r\n  \n",
        " t , u \n 1 ,\t2\n3 , 4 \n", "\"t\",\"u\"\n1,2\n3,4\n", " \"t\" ,u\n1,2\n3,4\n",
        "\"t\",\"u\"\n\"1\",\"2\"\n\"3\",\"4\"\n", "\"t\";\"u\"\n\"1,0\";\"2\"\n\"3\";\"4,0\"\n"}) {
    INFO(text);
    const auto t = csv::read(text, "log.csv");
    CHECK(t.names == std::vector<std::string>{"t", "u"});
    CHECK(t.column("t") == expected);
    CHECK(t.column("u") == std::vector<double>{2.0, 4.0});
  }
  csv::Options semicolon;
  semicolon.separator = ';';
  CHECK(csv::read("t;u\n1;2\n3;4\n", "log.csv", semicolon).column("t") == expected);
  csv::Options tab;
  tab.separator = '\t';
  const auto t = csv::read("t\tmy u\n1\t 2\n3\t4\n", "log.csv", tab);
  CHECK(t.column("my u") == std::vector<double>{2.0, 4.0});
  // Locale-independent: a German C locale does not change the decimal point.
  if (std::setlocale(LC_ALL, "de_DE.UTF-8") != nullptr) {
    CHECK(csv::read("t;u\n0.5;2\n", "log.csv", semicolon).column("t")[0] == 0.5);
    std::setlocale(LC_ALL, "C");
  }
  CHECK(csv::read("x\n1\n", "one.csv").rows() == 1);
  // Quoted numbers are numbers (a units line is not taken for them), and a quoted "NA" is missing.
  CHECK(csv::read("t,u\n\"1\",\"2\"\n\"3\",\"4\"\n", "log.csv").units.empty());
  csv::Options missing;
  missing.missing_as_nan = true;
  CHECK(std::isnan(csv::read("t,u\n\"1\",\"NA\"\n\"3\",\"4\"\n", "log.csv", missing).column("u")[0]));
  CHECK_THAT(read_error("t,u\n\"1\",\"x\"\n"), Contains("log.csv:2:2: column 'u': expected a number, got 'x'"));
}

TEST_CASE("csv takes the header's separator, and reads a decimal comma where the separator is not ','", "[csv]") {
  const std::vector<double> expected{1.0, 3.0};
  CHECK(csv::read("t;u\n1;2\n3;4\n", "log.csv").column("t") == expected);
  CHECK(csv::read("\xEF\xBB\xBFt;u\r\n1;2\r\n3;4\r\n", "log.csv").column("u") == std::vector<double>{2.0, 4.0});
  CHECK(csv::read("t\tu\n1\t2\n3\t4\n", "log.csv").column("t") == expected);
  // A comma in the header decides for ',' (a ';' inside a quoted name is part of the name).
  const auto quoted = csv::read("\"a;b\",c\n1,2\n", "log.csv");
  CHECK(quoted.names == std::vector<std::string>{"a;b", "c"});
  CHECK(csv::read("x\n1\n2\n", "one.csv").rows() == 2);
  // Spreadsheets in locales with a decimal comma separate with ';'.
  CHECK(csv::read("t;q\n0;0,5\n1;-1,25e-1\n", "log.csv").column("q") == std::vector<double>{0.5, -0.125});
  CHECK(csv::read("t\tq\n0\t0,5\n", "log.csv").column("q") == std::vector<double>{0.5});
  CHECK(csv::read("t q\n0 0,5\n", "log.csv").column("q") == std::vector<double>{0.5});
  CHECK_THAT(read_error("t;q\n0;1,2,3\n"), Contains("log.csv:2:2: column 'q': expected a number, got '1,2,3'"));
  CHECK_THAT(read_error("t;q\n0;1.234,5\n"), Contains("expected a number, got '1.234,5'"));
  // An explicit separator is used as given.
  csv::Options comma;
  comma.separator = ',';
  CHECK_THAT(read_error("t;u\n1;2\n", comma), Contains("log.csv:2:1: column 't;u': expected a number, got '1;2'"));
}

TEST_CASE("csv skips comment lines before the header; numpy.savetxt's '# names' header is read", "[csv]") {
  const std::vector<double> t_expected{1.0, 3.0}, u_expected{2.0, 4.0};
  for (const std::string text : {"# rig 3, axis 1\n# rate 1 kHz\nt,u\n1,2\n3,4\n", "# t,u\n1,2\n3,4\n",
                                 "# logged 2026\n#t;u\n1;2\n3;4\n", "  # note\r\nt\tu\r\n1\t2\r\n3\t4\r\n"}) {
    INFO(text);
    const auto t = csv::read(text, "log.csv");
    CHECK(t.names == std::vector<std::string>{"t", "u"});
    CHECK(t.column("t") == t_expected);
    CHECK(t.column("u") == u_expected);
  }
  // Line numbers in errors count the comment lines, and Table::header_line says where the names are.
  CHECK(csv::read("# a\n# b\nt,u\n1,2\n", "log.csv").header_line == 3);
  CHECK(csv::read("# a\n# t,u\n1,2\n", "log.csv").header_line == 2);
  CHECK(csv::read("t,u\n1,2\n", "log.csv").header_line == 1);
  CHECK_THAT(read_error("# a\n# b\nt,u\n1,2\n3,x\n"), Contains("log.csv:5:2: column 'u': expected a number, got 'x'"));
  CHECK_THAT(read_error("# t,u\n1,2\n3\n"), Contains("log.csv:3: expected 2 fields (t, u), got 1"));
  CHECK_THAT(read_error("# a\n\nt,u\n"), Contains("log.csv:2: expected a header line with column names, got an empty line"));
  CHECK_THAT(read_error("# only a comment\n#\n"), Contains("log.csv: only comment lines (starting with '#')"));
  CHECK_THAT(read_error("# a\nt,u\n"), Contains("log.csv: no data rows (only the header line)"));
  // A '#' after the header is not a comment: the log must not silently lose rows.
  CHECK_THAT(read_error("t,u\n1,2\n# pause\n3,4\n"), Contains("log.csv:3: expected 2 fields (t, u), got 1"));
  CHECK_THAT(read_error("t,u\n1,2\n# a,b\n3,4\n"), Contains("log.csv:3:1: column 't': expected a number, got '# a'"));
  // check_uniform_time's line numbers follow the header line.
  CHECK_THAT(error_of([] { csv::check_uniform_time({0, 1, 1}, "log.csv", "t", 0.01, 3); }), Contains("data row 3 (line 6)"));
}

TEST_CASE("csv skips a logger's preamble above the column names", "[csv]") {
  // Settings without '#', a blank line, then the table: the names and rows are read, line numbers
  // count the preamble, and Table::preamble_lines says how many lines were skipped.
  const auto t = csv::read("Sample rate: 500 Hz\nOperator: x\n\nt,q,u\n0,1,2\n0.002,1.5,2.5\n", "log.csv");
  CHECK(t.names == std::vector<std::string>{"t", "q", "u"});
  CHECK(t.column("q") == std::vector<double>{1, 1.5});
  CHECK(t.names_line == 4);
  CHECK(t.preamble_lines == 3);
  CHECK_THAT(read_error("Sample rate: 500 Hz\nt,u\n1,2\n3,x\n"), Contains("log.csv:4:2: column 'u': expected a number, got 'x'"));
  // Key;value lines with numbers in them (a scope's export), after comments; a units line under the names.
  const auto s = csv::read("# exported\nName;Scope\nStartTime;133512345\n\nt;q\ns;rad\n0;1\n1;2\n", "s.csv");
  CHECK(s.names == std::vector<std::string>{"t", "q"});
  CHECK(s.units == std::vector<std::string>{"s", "rad"});
  CHECK(s.preamble_lines == 3);
  CHECK(s.header_line == 6);
  // Without a preamble nothing moves: a first row with a missing value is not a header, and a data
  // row is never skipped as one.
  csv::Options nan;
  nan.missing_as_nan = true;
  const auto m = csv::read("t,u\n1,NA\n2,3\n", "m.csv", nan);
  CHECK(m.names == std::vector<std::string>{"t", "u"});
  CHECK(m.rows() == 2);
  CHECK(m.preamble_lines == 0);
  CHECK(csv::read("t,u\n1,2\n", "log.csv").preamble_lines == 0);
  CHECK_THAT(read_error("t,u\n1,x\nq,u\n3,4\n"), Contains("log.csv:3:1: column 't': expected a number, got 'q'"));
  CHECK(csv::read("Rate;500\nt;u\n1;2\n", "log.csv").names == std::vector<std::string>{"Rate", "500"});
  CHECK(csv::read("Rate;500\n\nt;u\n1;2\n", "log.csv").preamble_lines == 2);
}

TEST_CASE("timestamp::parse reads ISO 8601 date-times and times of day", "[csv]") {
  using pgnn::timestamp::Timestamp;
  const auto at = [](const char* text) {
    Timestamp t;
    INFO(text);
    REQUIRE(pgnn::timestamp::parse(text, t));
    return t;
  };
  CHECK(at("1970-01-01T00:00:00").seconds == 0);
  CHECK(at("2000-03-01 00:00:00").seconds == 951868800);  // after a leap day
  CHECK(at("2026-12-23T15:32:15Z").seconds == 1798039935);
  CHECK(at("2026-12-23T16:32:15+01:00").seconds == 1798039935);
  CHECK(at("2026-12-23T10:02:15-0530").seconds == 1798039935);
  CHECK(at("2026-12-23T15:32:15.125").fraction == 0.125);
  CHECK(at("15:32:15,25").fraction == 0.25);
  CHECK_FALSE(at("15:32:15").has_date);
  // A year first with '/', a day first with '.' (German, Swiss and Scandinavian loggers).
  CHECK(at("2026/12/23 15:32:15").seconds == 1798039935);
  CHECK(at("23.12.2026 15:32:15,5").seconds == 1798039935);
  CHECK(at("23.12.2026 15:32:15,5").fraction == 0.5);
  CHECK(at("29.02.2000 00:00:00").seconds == 951782400);
  CHECK(pgnn::timestamp::difference(at("2026-12-24T00:00:00.0001"), at("2026-12-23T23:59:59.9999")) ==
        Approx(2e-4).epsilon(1e-9));
  Timestamp t;
  for (const char* bad : {"2026-02-29T00:00:00", "2026-13-01T00:00:00", "2026-12-23", "2026-12-23T24:00:00", "15:32", "15:32:15.",
                          "15:32:15 ", "1.5", "2026-12-23T15:32:15+1", "15:32:15Z",
                          // a day first with '/' is March or April; mixed separators; a day past the month's end
                          "03/04/2026 15:32:15", "2026/12-23 15:32:15", "31.02.2026 00:00:00", "1.12.2026 15:32:15"}) {
    INFO(bad);
    CHECK_FALSE(pgnn::timestamp::parse(bad, t));
  }
}

TEST_CASE("csv reads a date-time column as seconds from its first value", "[csv]") {
  const auto t = csv::read("t,u\n2026-12-23T15:32:15.000,1\n2026-12-23T15:32:15.002,2\n2026-12-23T15:32:15.004,3\n", "d.csv");
  CHECK(t.date_times == std::vector<std::string>{"2026-12-23T15:32:15.000", ""});
  REQUIRE(t.column("t").size() == 3);
  CHECK(t.column("t")[0] == 0);
  CHECK(t.column("t")[2] == Approx(0.004).epsilon(1e-12));
  // A time of day over midnight goes on into the next day; a decimal comma with ';'.
  const auto m = csv::read("t;u\n23:59:59,998;1\n23:59:59,999;2\n00:00:00,000;3\n", "m.csv");
  CHECK(m.column("t")[2] == Approx(0.002).epsilon(1e-9));
  // A value of another form in a date-time column is that column's error, with the first row's form.
  const auto e = csv::read("t,u\n2026-12-23 15:32:15,1\n1.5,2\n", "e.csv");
  CHECK_THAT(error_of([&] { e.column("t"); }),
             Contains("e.csv:3:1: column 't': expected a date-time of the first row's form ('2026-12-23 15:32:15'), got '1.5'"));
  CHECK(e.column("u").size() == 2);
  CHECK(csv::read("t,u\n0,1\n", "n.csv").date_times == std::vector<std::string>{"", ""});
  // A day-first date with a decimal comma and ';', as a European spreadsheet writes it.
  const auto eu = csv::read("t;u\n31.12.2026 23:59:59,999;1,5\n01.01.2027 00:00:00,001;2,5\n", "eu.csv");
  CHECK(eu.column("t")[1] == Approx(0.002).epsilon(1e-9));
  CHECK(eu.column("u")[1] == 2.5);
  const auto us = csv::read("t,u\n12/23/2026 15:32:15,1\n", "us.csv");
  CHECK_THAT(error_of([&] { us.column("t"); }),
             Contains("us.csv:2:1: column 't': expected a number or a date-time, got '12/23/2026 15:32:15' (date-times read:"));
}

TEST_CASE("csv reads whitespace-separated logs, a separator ending every line, and a log with text columns", "[csv]") {
  const std::vector<double> t_expected{1.0, 3.0}, u_expected{2.0, 4.0};
  // Runs of spaces (MATLAB's save -ascii, gnuplot data, numpy.savetxt's default with "# t u").
  for (const std::string text :
       {"t u\n1 2\n3 4\n", "  t    u\n   1.0e+00   2.0e+00\n   3   4  \n", "# t u\n1 2\n3 4\n", "t u\r\n1 \t2\r\n3 4\r\n"}) {
    INFO(text);
    const auto t = csv::read(text, "log.csv");
    CHECK(t.names == std::vector<std::string>{"t", "u"});
    CHECK(t.column("t") == t_expected);
    CHECK(t.column("u") == u_expected);
  }
  CHECK_THAT(read_error("t u\n1 2\n3 4 5\n"), Contains("log.csv:3: expected 2 fields (t, u), got 3"));
  // A header of one name with a space and no separator stays one column.
  CHECK(csv::read("motor torque\n1\n2\n", "log.csv").names == std::vector<std::string>{"motor torque"});
  csv::Options spaces;
  spaces.separator = ' ';
  CHECK(csv::read("t u\n1 2\n3 4\n", "log.csv", spaces).column("u") == u_expected);

  // A separator at the end of every line names no column.
  for (const std::string text : {"t,u,\n1,2,\n3,4,\n", "t;u;\r\n1;2;\r\n3;4\r\n", "t,u, \n1,2 ,\n3,4,\n"}) {
    INFO(text);
    const auto t = csv::read(text, "log.csv");
    CHECK(t.names == std::vector<std::string>{"t", "u"});
    CHECK(t.column("u") == u_expected);
  }
  CHECK_THAT(read_error("t,u,\n1,2,\n3,4,5\n"),
             Contains("log.csv:1:3: empty column name (column 3), and line 3 has a value under it"));
  CHECK_THAT(read_error("t,u\n1,2,\n"), Contains("log.csv:2: expected 2 fields (t, u), got 3"));

  // A column that is not all numbers is an error only where it is used, at its first bad field.
  const auto t = csv::read("t,state,u,stamp\n1,run,2,10:00:01\n3,hold,4,10:00:02\n", "log.csv");
  CHECK(t.rows() == 2);
  CHECK(t.column("t") == t_expected);
  CHECK(t.column("u") == u_expected);
  CHECK_THAT(error_of([&] { t.column("state"); }), Contains("log.csv:2:2: column 'state': expected a number, got 'run'"));
  CHECK(t.column("stamp") == std::vector<double>{0, 1});  // a time of day: seconds from the first
  CHECK(t.errors[0].empty());
  CHECK_FALSE(t.errors[1].empty());
  const auto late = csv::read("t,u\n1,2\n3,nan\n5,x\n", "log.csv");
  CHECK_THAT(error_of([&] { late.column("u"); }), Contains("log.csv:3:2: column 'u': expected a finite number, got 'nan'"));
  // The field count is checked on every row, used columns or not.
  CHECK_THAT(read_error("t,state,u\n1,run,2\n3,4\n"), Contains("log.csv:3: expected 3 fields (t, state, u), got 2"));

  // Options::missing_as_nan: empty, NA and NaN fields are a logger's missing values, read as NaN
  // for the caller to repair (preprocess::fill_missing); other bad fields stay errors.
  csv::Options missing;
  missing.missing_as_nan = true;
  const auto m = csv::read("t,u\n0,1\n1,\n2,NA\n3,nan\n4,-NaN\n5,N/A\n", "log.csv", missing);
  REQUIRE(m.column("u").size() == 6);
  CHECK(m.column("u")[0] == 1.0);
  for (std::size_t i = 1; i < 6; ++i) CHECK(std::isnan(m.column("u")[i]));
  CHECK_THAT(error_of([&] { csv::read("t,u\n0,inf\n", "log.csv", missing).column("u"); }),
             Contains("log.csv:2:2: column 'u': expected a finite number, got 'inf'"));
  CHECK_THAT(error_of([&] { csv::read("t,u\n0,x\n", "log.csv", missing).column("u"); }),
             Contains("log.csv:2:2: column 'u': expected a number, got 'x'"));
  CHECK_THAT(read_error("t,u\n0,NA\n"), Contains("log.csv:2:2: column 'u': expected a number, got 'NA'"));

  // A last line cut short (no final newline) says so.
  CHECK_THAT(read_error("t,q,u\n1,2,3\n4,5"),
             Contains("log.csv:3: expected 3 fields (t, q, u), got 2 (the last line, and the file "
                      "does not end with a newline: a log cut short"));
  CHECK_THAT(read_error("t,q,u\n1,2,3\n4,5,-"), Contains("log.csv:3:3: column 'u': expected a number, got '-' (the last line"));
  CHECK_THAT(read_error("t,q,u\n1,2,3\n4,5\n"), !Contains("cut short"));
}

TEST_CASE("csv reads a units line under the column names", "[csv]") {
  // Data loggers write the units on the line under the names: read into Table::units, not as a row.
  const auto t = csv::read("t,q,state,u\n[s],(deg),,N m\n0,1,run,2\n1,3,stop,4\n", "log.csv");
  CHECK(t.units == std::vector<std::string>{"s", "deg", "", "N m"});
  CHECK(t.names_line == 1);
  CHECK(t.header_line == 2);  // data row i on line header_line + 1 + i
  CHECK(t.rows() == 2);
  CHECK(t.column("q") == std::vector<double>{1, 3});
  CHECK_THAT(read_error("t,u\ns,V\n0,1\n1,x\n"), Contains("log.csv:4:2: column 'u': expected a number, got 'x'"));
  CHECK_THAT(read_error("t,u\ns,V,A\n0,1\n"),
             Contains("log.csv:2: expected 2 units (t, u) on the line under the column names, got 3"));
  // Not a units line: one number on it, a row of missing values, or no row of numbers after it.
  CHECK_THAT(read_error("t,u\n0,V\n1,2\n"), Contains("log.csv:2:2: column 'u': expected a number, got 'V'"));
  csv::Options missing;
  missing.missing_as_nan = true;
  const auto na = csv::read("t,u\nNA,NA\n1,2\n", "log.csv", missing);
  CHECK(na.units.empty());
  CHECK(na.rows() == 2);
  CHECK_THAT(read_error("t,u\ns,V\n"), Contains("log.csv:2:1: column 't': expected a number, got 's'"));
  CHECK(csv::read("t,u\n0,1\n", "log.csv").units.empty());
}

TEST_CASE("csv structural errors name file and line", "[csv]") {
  CHECK_THAT(read_error(""), Contains("log.csv: empty file (expected a header line with column names)"));
  CHECK_THAT(read_error("\xEF\xBB\xBF\r\n\n  \n"), Contains("log.csv: empty file"));
  CHECK_THAT(read_error("t,u\n"), Contains("log.csv: no data rows (only the header line)"));
  CHECK_THAT(read_error("t,u"), Contains("log.csv: no data rows"));
  CHECK_THAT(read_error("\nt,u\n"), Contains("log.csv:1: expected a header line with column names, got an empty line"));
  CHECK_THAT(read_error("t,u\n1,2\n\n3,4\n"), Contains("log.csv:3: expected a row of numbers, got an empty line"));
  CHECK_THAT(read_error("t,u,u\n1,2,3\n"), Contains("log.csv:1:3: duplicated column name 'u' (also column 2)"));
  CHECK_THAT(read_error("t,\"u\",u\n1,2,3\n"), Contains("log.csv:1:3: duplicated column name 'u' (also column 2)"));
  CHECK_THAT(read_error("t,,u\n1,2,3\n"), Contains("log.csv:1:2: empty column name (column 2)"));
  CHECK_THAT(read_error("t,u,\n1,2,3\n"), Contains("log.csv:1:3: empty column name (column 3)"));
  CHECK_THAT(read_error("t,\"\"\n1,2\n"), Contains("log.csv:1:2: empty column name"));
  CHECK_THAT(read_error("t,\"u\n1,2\n"), Contains("log.csv:1:2: expected a closing '\"' in column name '\"u'"));
  CHECK_THAT(read_error("t,\"a\"b\"\n1,2\n"), Contains("log.csv:1:2: expected a column name without '\"' inside"));
  CHECK_THAT(read_error("t,q_ref,q,u\n0,1,2,3\n0,1,2\n"), Contains("log.csv:3: expected 4 fields (t, q_ref, q, u), got 3"));
  CHECK_THAT(read_error("t,u\n0,1\n0,1,2\n"), Contains("log.csv:3: expected 2 fields (t, u), got 3"));
  CHECK_THAT(read_error("t,u\r\n0,1\r\n0\r\n"), Contains("log.csv:3: expected 2 fields (t, u), got 1"));
  csv::Options bad;
  bad.separator = 'x';
  CHECK_THAT(read_error("txu\n1x2\n", bad), Contains("separator must be"));
  bad = {};
  bad.max_abs = 0.0;
  CHECK_THAT(read_error("t\n1\n", bad), Contains("max_abs must be positive"));
}

TEST_CASE("csv value errors name file, line, field index and column name", "[csv]") {
  std::string text = "t,q,u\n";
  for (int i = 0; i < 15; ++i) text += std::to_string(i) + ",0,0\n";  // lines 2..16
  CHECK_THAT(read_error(text + "15,0,abc\n"), Contains("log.csv:17:3: column 'u': expected a number, got 'abc'"));
  CHECK_THAT(read_error("t,u\n1,\n"), Contains("log.csv:2:2: column 'u': expected a number, got an empty field"));
  CHECK_THAT(read_error("t,u\n1,  \n"), Contains("log.csv:2:2: column 'u': expected a number, got an empty field"));
  CHECK_THAT(read_error("t,u\n1,1.5x\n"), Contains("log.csv:2:2: column 'u': expected a number, got '1.5x'"));
  CHECK_THAT(read_error("t,u\n1,1 2\n"), Contains("expected a number, got '1 2'"));
  CHECK_THAT(read_error("t,u\n1,0x10\n"), Contains("expected a number, got '0x10'"));
  CHECK_THAT(read_error("t,u\n1,1e\n"), Contains("expected a number, got '1e'"));
  CHECK_THAT(read_error("t,u\n1,+-1\n"), Contains("expected a number, got '+-1'"));
  CHECK(csv::read("t,u\n1,\"2\"\n", "log.csv").column("u")[0] == 2.0);  // quoted, as some exporters write
  CHECK_THAT(read_error("t,u\n1,\"2\n"), Contains("expected a number, got '\"2'"));
  CHECK_THAT(read_error("t,u\n1,1,5\n"), Contains("log.csv:2: expected 2 fields (t, u), got 3"));
  for (const std::string v : {"NaN", "nan", "-nan", "inf", "-inf", "+inf", "Infinity", "INF"}) {
    INFO(v);
    CHECK_THAT(read_error("t,u\n0,1\n1," + v + "\n"),
               Contains("log.csv:3:2: column 'u': expected a finite number, got '" + v + "'"));
  }
  CHECK_THAT(
      read_error("t,u\n0,1e400\n"),
      Contains("log.csv:2:2: column 'u': expected a number of magnitude at most 1e+100 (csv::Options::max_abs), got '1e400', "
               "beyond the range of a double"));
  // Underflow is the correctly rounded value, a zero of the sign of the text.
  const csv::Table tiny = csv::read("t,u\n0,1e-400\n1,-1e-400\n", "log.csv");
  CHECK(tiny.column("u")[0] == 0.0);
  CHECK_FALSE(std::signbit(tiny.column("u")[0]));
  CHECK(std::signbit(tiny.column("u")[1]));
  CHECK_THAT(read_error("t,u\n0,-2e100\n"),
             Contains("log.csv:2:2: column 'u': expected a number within +-1e+100 (csv::Options::max_abs), got '-2e100'"));
  CHECK_NOTHROW(csv::read("t,u\n0,1e100\n", "log.csv"));
  csv::Options tight;
  tight.max_abs = 10.0;
  CHECK_THAT(read_error("t,u\n0,11\n", tight), Contains("expected a number within +-10 (csv::Options::max_abs), got '11'"));
  csv::Options loose;
  loose.max_abs = std::numeric_limits<double>::infinity();
  CHECK(csv::read("t,u\n0,1e300\n", "log.csv", loose).column("u")[0] == 1e300);
}

TEST_CASE("csv files", "[csv]") {
  pgnn_test::TempDir dir("csv");
  const std::string path = (dir.path / "log.csv").string();
  std::ofstream(path, std::ios::binary) << "t,u\r\n0,1\r\n0.5,2\r\nx,3\r\n";
  CHECK_THAT(error_of([&] { csv::read_file(path).column("t"); }),
             Contains(path + ":4:1: column 't': expected a number, got 'x'"));
  std::ofstream(path, std::ios::binary) << "t,u\n0,1\n0.5,2\n";
  CHECK(csv::read_file(path).source == path);
  CHECK(csv::read_file(path).column("u") == std::vector<double>{1.0, 2.0});

  const std::string empty = (dir.path / "empty.csv").string();
  std::ofstream{empty};
  CHECK_THAT(error_of([&] { csv::read_file(empty); }), Contains(empty + ": empty file"));
  const std::string missing = (dir.path / "missing.csv").string();
  CHECK_THAT(error_of([&] { csv::read_file(missing); }), Contains(missing + ": cannot open file: No such file or directory"));
  CHECK_THAT(error_of([&] { csv::read_file(dir.path.string()); }), Contains(": cannot read file: is a directory"));
  if (::geteuid() != 0) {  // root reads anything
    const std::string locked = (dir.path / "locked.csv").string();
    std::ofstream(locked) << "t\n1\n";
    fs::permissions(locked, fs::perms::none);
    CHECK_THAT(error_of([&] { csv::read_file(locked); }), Contains(locked + ": cannot open file: Permission denied"));
  }
  csv::Options small;
  small.max_file_bytes = 10;
  CHECK_THAT(error_of([&] { csv::read_file(path, small); }), Contains(path + ": file is too large"));
}

TEST_CASE("check_uniform_time", "[csv]") {
  std::vector<double> t;
  for (int i = 0; i < 100; ++i) t.push_back(i * 0.001);
  CHECK(csv::check_uniform_time(t, "log.csv", "t") == Approx(0.001).epsilon(1e-12));
  // Jitter within tolerance passes.
  std::vector<double> jitter = t;
  jitter[50] += 0.000005;
  CHECK(csv::check_uniform_time(jitter, "log.csv", "t") == Approx(0.001).epsilon(1e-9));

  std::vector<double> dup = t;
  dup[5] = dup[4];
  CHECK_THAT(error_of([&] { csv::check_uniform_time(dup, "log.csv", "t"); }),
             Contains("log.csv: column 't': duplicated time 0.004 at data row 6 (line 7)"));
  std::vector<double> back = t;
  back[10] = 0.0005;
  CHECK_THAT(error_of([&] { csv::check_uniform_time(back, "log.csv", "t"); }),
             Contains("log.csv: column 't': time goes backwards at data row 11 (line 12): 0.0005 after 0.009"));
  std::vector<double> gap = t;
  for (std::size_t i = 30; i < gap.size(); ++i) gap[i] += 0.0005;
  CHECK_THAT(error_of([&] { csv::check_uniform_time(gap, "log.csv", "t"); }),
             Contains("log.csv: column 't': non-uniform sampling at data row 31 (line 32): step 0.0015"));
  CHECK_THAT(error_of([&] { csv::check_uniform_time(gap, "log.csv", "t"); }), Contains("by 50% (tolerance 1%)"));
  CHECK_NOTHROW(csv::check_uniform_time(gap, "log.csv", "t", 0.6));
  CHECK_THAT(error_of([&] { csv::check_uniform_time({1.0}, "log.csv", "t"); }),
             Contains("log.csv: column 't': expected at least 2 samples to determine the sample time, got 1"));
  CHECK_THAT(error_of([&] { csv::check_uniform_time({}, "log.csv", "t"); }), Contains("got 0"));
  CHECK_THAT(error_of([&] {
               csv::check_uniform_time({0.0, std::nan(""), 2.0}, "log.csv", "t");
             }),
             Contains("expected a finite time at data row 2 (line 3), got nan"));
  CHECK_THAT(error_of([&] { csv::check_uniform_time({0.0, 1.0}, "log.csv", "t", -1.0); }), Contains("rel_tol must be >= 0"));
  // Even number of steps: median is the mean of the middle two.
  CHECK(csv::check_uniform_time({0.0, 1.0, 2.0, 3.005, 4.01}, "log.csv", "t") == Approx(1.0025));

  // End to end: line numbers in the message match the file.
  const auto table = csv::read("time,u\n0,0\n0.1,0\n0.2,0\n0.2,0\n", "run.csv");
  CHECK_THAT(error_of([&] { csv::check_uniform_time(table.column("time"), table.source, "time"); }),
             Contains("run.csv: column 'time': duplicated time 0.2 at data row 4 (line 5)"));
}

TEST_CASE("csv error messages escape the bytes of a garbage file", "[csv][errors]") {
  // Control characters and invalid UTF-8 in the header and the fields come out as \xNN; valid
  // UTF-8 (a unit such as degrees) stays readable.
  const std::string garbage = std::string("t,\x1b[2J\xff\x01,\xc2\xb0\n0,1,2\n1,\x07\xfe,3\n");
  const std::string e = read_error(garbage);
  CHECK_THAT(e, Contains("log.csv:3:2: column '\\x1B[2J\\xFF\\x01': expected a number, got '\\x07\\xFE'"));
  for (const char c : e) CHECK((static_cast<unsigned char>(c) >= 0x20 && c != 0x7f));
  const csv::Table t = csv::read("t,\xc2\xb0\n0,1\n", "log.csv");
  CHECK_THAT(error_of([&] { t.column("\x01"); }), Contains("no column '\\x01' (columns are: t, \xc2\xb0)"));
  CHECK_THAT(read_error("a,\x01,\x01\n1,2,3\n"), Contains("duplicated column name '\\x01'"));
}
