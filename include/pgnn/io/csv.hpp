#pragma once
// Reader for numeric CSV logs (one header line of column names, then rows of numbers). Strict on
// purpose: identification data must not silently contain NaN, garbage or shifted columns, so every
// problem is an error naming the file, line, field and column. Lines starting with '#' before the
// header are comments (loggers write their settings there); where the first line after them is
// already a row of numbers, the last comment is the header (numpy.savetxt writes "# t,q,u").
#include <pgnn/detail/text.hpp>
#include <pgnn/error.hpp>
#include <pgnn/io/atomic_file.hpp>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstddef>
#include <string>
#include <string_view>
#include <system_error>
#include <vector>

namespace pgnn::csv {

struct Options {
  char separator = 0;                        // ',', ';' or '\t'; 0: the header's (',', or ';' or a tab in a header without ',')
  double max_abs = 1e100;                    // larger magnitudes are treated as corrupt data
  std::size_t max_file_bytes = 1024u << 20;  // read_file limit (1 GiB)
};

struct Table {
  std::vector<std::string> names;
  std::vector<std::vector<double>> columns;  // columns[i] belongs to names[i]
  std::string source;
  std::size_t header_line = 1;  // 1-based file line of the column names; data row i is on line header_line + 1 + i

  std::size_t rows() const { return columns.empty() ? 0 : columns.front().size(); }
  bool has(const std::string& name) const { return std::find(names.begin(), names.end(), name) != names.end(); }
  const std::vector<double>& column(const std::string& name) const {
    const auto it = std::find(names.begin(), names.end(), name);
    if (it == names.end()) {
      std::string list;
      for (const auto& n : names) list += (list.empty() ? "" : ", ") + pgnn::detail::escape_text(n);
      throw Error(source + ": no column " + pgnn::detail::quote_text(name) + " (columns are: " + list + ")");
    }
    return columns[static_cast<std::size_t>(it - names.begin())];
  }
};

namespace detail {

// For messages: 10 significant digits read better than the exact shortest form (0.0015, not
// 0.0014999999999999979).
inline std::string format_double(double x) {
  char buf[64];
  const auto r = std::to_chars(buf, buf + sizeof buf, x, std::chars_format::general, 10);
  return std::string(buf, r.ptr);
}

// Untrusted text in error messages: quoted, non-printable bytes escaped.
inline std::string excerpt(std::string_view s) { return pgnn::detail::quote_text(s); }

inline std::string_view trim(std::string_view s, char separator) {
  const auto is_space = [&](char c) { return c == ' ' || (c == '\t' && separator != '\t'); };
  while (!s.empty() && is_space(s.front())) s.remove_prefix(1);
  while (!s.empty() && is_space(s.back())) s.remove_suffix(1);
  return s;
}

inline bool blank(std::string_view line, char separator) { return trim(line, separator).empty(); }

// Calls f(field, index) for each separator-delimited field; returns the number of fields.
template <class F>
std::size_t for_each_field(std::string_view line, char separator, F&& f) {
  std::size_t index = 0;
  for (;;) {
    const std::size_t end = line.find(separator);
    f(trim(line.substr(0, end), separator), index++);
    if (end == std::string_view::npos) return index;
    line.remove_prefix(end + 1);
  }
}

// Lines starting with '#' (after spaces or tabs) at the top of the file.
inline std::size_t leading_comments(const std::vector<std::string_view>& lines) {
  std::size_t n = 0;
  for (; n < lines.size(); ++n) {
    const std::size_t first = lines[n].find_first_not_of(" \t");
    if (first == std::string_view::npos || lines[n][first] != '#') break;
  }
  return n;
}

// A field's number without a leading '+' ("+3" is 3; "+-3" stays invalid).
inline std::string_view unsigned_plus(std::string_view field) {
  if (field.size() > 1 && field[0] == '+' && field[1] != '-') field.remove_prefix(1);
  return field;
}

// Every field parses as a number: a data row, not a header.
inline bool numeric_row(std::string_view line, char separator) {
  bool numeric = true;
  for_each_field(line, separator, [&](std::string_view field, std::size_t) {
    double x = 0.0;
    if (field.empty() || pgnn::detail::parse_decimal(unsigned_plus(field), x) == pgnn::detail::NumberStatus::invalid)
      numeric = false;
  });
  return numeric;
}

inline std::string name_list(const std::vector<std::string>& names) {
  std::string list;
  for (std::size_t i = 0; i < names.size() && i < 10; ++i) list += (i ? ", " : "") + pgnn::detail::escape_text(names[i]);
  if (names.size() > 10) list += ", ...";
  return list;
}

}  // namespace detail

// The separator of a header line: ',' if it has one, else ';' or a tab (spreadsheet exports in
// locales with a decimal comma use ';'), else ',' (one column).
inline char detect_separator(std::string_view header) {
  header = header.substr(0, header.find('\n'));
  if (header.find(',') != std::string_view::npos) return ',';
  if (header.find(';') != std::string_view::npos) return ';';
  if (header.find('\t') != std::string_view::npos) return '\t';
  return ',';
}

// Parses CSV text; `source` (usually the file name) starts every error message.
inline Table read(std::string_view text, const std::string& source, const Options& options = {}) {
  if (text.substr(0, 3) == "\xEF\xBB\xBF") text.remove_prefix(3);  // UTF-8 BOM from spreadsheet tools
  if (options.separator != 0 && options.separator != ',' && options.separator != ';' && options.separator != '\t') {
    throw Error(source + ": csv::Options::separator must be ',', ';', a tab or 0 (the header's)");
  }
  if (!(options.max_abs > 0.0)) throw Error(source + ": csv::Options::max_abs must be positive");

  // Split into lines, dropping a trailing '\r' (CRLF) from each.
  std::vector<std::string_view> lines;
  for (std::size_t pos = 0; pos < text.size();) {
    std::size_t end = text.find('\n', pos);
    if (end == std::string_view::npos) end = text.size();
    std::string_view line = text.substr(pos, end - pos);
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    lines.push_back(line);
    pos = end + 1;
  }
  const std::size_t comments = detail::leading_comments(lines);
  const char sep = options.separator != 0 ? options.separator : comments < lines.size() ? detect_separator(lines[comments]) : ',';
  // Blank lines are only allowed at the end: a blank line inside usually means concatenated or
  // truncated logs, and forbidding them keeps "file line = header line + 1 + data row".
  while (lines.size() > comments && detail::blank(lines.back(), sep)) lines.pop_back();
  if (lines.empty()) throw Error(source + ": empty file (expected a header line with column names)");
  if (comments == lines.size()) {
    throw Error(source + ": only comment lines (starting with '#'), expected a header line with column names");
  }
  std::size_t header = comments;  // index of the header line
  if (comments > 0 && detail::numeric_row(lines[comments], sep)) {
    --header;  // numpy.savetxt's "# name,name": the last comment names the columns
    lines[header] = detail::trim(detail::trim(lines[header], sep).substr(1), sep);
  }
  for (std::size_t i = header; i < lines.size(); ++i) {
    if (detail::blank(lines[i], sep)) {
      throw Error(source + ":" + std::to_string(i + 1) +
                  (i == header ? ": expected a header line with column names, got an empty line"
                               : ": expected a row of numbers, got an empty line"));
    }
  }

  Table table;
  table.source = source;
  table.header_line = header + 1;
  const auto where = [&](std::size_t line, std::size_t field) {
    return source + ":" + std::to_string(line) + ":" + std::to_string(field + 1) + ": ";
  };
  detail::for_each_field(lines[header], sep, [&](std::string_view name, std::size_t i) {
    if (!name.empty() && name.front() == '"') {
      if (name.size() < 2 || name.back() != '"') {
        throw Error(where(table.header_line, i) + "expected a closing '\"' in column name " + detail::excerpt(name));
      }
      name = name.substr(1, name.size() - 2);
      if (name.find('"') != std::string_view::npos) {
        throw Error(where(table.header_line, i) + "expected a column name without '\"' inside, got " + detail::excerpt(name));
      }
    }
    if (name.empty()) throw Error(where(table.header_line, i) + "empty column name (column " + std::to_string(i + 1) + ")");
    const auto dup = std::find(table.names.begin(), table.names.end(), name);
    if (dup != table.names.end()) {
      throw Error(where(table.header_line, i) + "duplicated column name " + detail::excerpt(name) + " (also column " +
                  std::to_string(dup - table.names.begin() + 1) + ")");
    }
    table.names.emplace_back(name);
  });
  if (lines.size() == header + 1) throw Error(source + ": no data rows (only the header line)");

  const std::size_t n_cols = table.names.size();
  table.columns.assign(n_cols, {});
  for (auto& c : table.columns) c.reserve(lines.size() - header - 1);
  for (std::size_t li = header + 1; li < lines.size(); ++li) {
    const std::size_t line_no = li + 1;
    const std::size_t got = detail::for_each_field(lines[li], sep, [&](std::string_view field, std::size_t i) {
      if (i >= n_cols) return;  // reported below with the count
      const std::string prefix = where(line_no, i) + "column " + detail::excerpt(table.names[i]) + ": ";
      if (field.empty()) throw Error(prefix + "expected a number, got an empty field");
      const std::string_view digits = detail::unsigned_plus(field);
      double x = 0.0;
      const pgnn::detail::NumberStatus r = pgnn::detail::parse_decimal(digits, x);  // underflow reads as +-0
      if (r == pgnn::detail::NumberStatus::overflow) {
        throw Error(prefix + "expected a number of magnitude at most " + detail::format_double(options.max_abs) +
                    " (csv::Options::max_abs), got " + detail::excerpt(field) + ", beyond the range of a double");
      }
      if (r != pgnn::detail::NumberStatus::ok) {
        std::string point(digits);
        std::replace(point.begin(), point.end(), ',', '.');
        double y = 0.0;
        const bool decimal_comma =
            sep != ',' && point != digits && pgnn::detail::parse_decimal(point, y) == pgnn::detail::NumberStatus::ok;
        throw Error(prefix + "expected a number, got " + detail::excerpt(field) +
                    (decimal_comma ? " (a decimal comma: numbers need a decimal point)" : ""));
      }
      if (!std::isfinite(x)) throw Error(prefix + "expected a finite number, got " + detail::excerpt(field));
      if (std::fabs(x) > options.max_abs) {
        throw Error(prefix + "expected a number within +-" + detail::format_double(options.max_abs) +
                    " (csv::Options::max_abs), got " + detail::excerpt(field));
      }
      table.columns[i].push_back(x);
    });
    if (got != n_cols) {
      throw Error(source + ":" + std::to_string(line_no) + ": expected " + std::to_string(n_cols) + " fields (" +
                  detail::name_list(table.names) + "), got " + std::to_string(got));
    }
  }
  return table;
}

inline Table read_file(const std::string& path, const Options& options = {}) {
  const std::string text = read_text_file(path, options.max_file_bytes);
  return read(text, path, options);
}

// Checks that `t` increases strictly with a uniform step (each step within rel_tol of the median
// step) and returns the median step. Errors name the 1-based data row and its file line,
// header_line + 1 + row for tables from csv::read (Table::header_line; no blank lines).
inline double check_uniform_time(const std::vector<double>& t, const std::string& source, const std::string& column,
                                 double rel_tol = 0.01, std::size_t header_line = 1) {
  const std::string prefix = source + ": column " + detail::excerpt(column) + ": ";
  const auto row = [header_line](std::size_t i) {
    return "data row " + std::to_string(i + 1) + " (line " + std::to_string(header_line + 1 + i) + ")";
  };
  if (!(rel_tol >= 0.0)) throw Error(prefix + "check_uniform_time: rel_tol must be >= 0");
  if (t.size() < 2) {
    throw Error(prefix + "expected at least 2 samples to determine the sample time, got " + std::to_string(t.size()));
  }
  std::vector<double> steps(t.size() - 1);
  for (std::size_t i = 1; i < t.size(); ++i) {
    if (!std::isfinite(t[i - 1]) || !std::isfinite(t[i])) {
      const std::size_t bad = std::isfinite(t[i - 1]) ? i : i - 1;
      throw Error(prefix + "expected a finite time at " + row(bad) + ", got " + detail::format_double(t[bad]));
    }
    if (t[i] == t[i - 1]) {
      throw Error(prefix + "duplicated time " + detail::format_double(t[i]) + " at " + row(i) + " (same as the previous row)");
    }
    if (t[i] < t[i - 1]) {
      throw Error(prefix + "time goes backwards at " + row(i) + ": " + detail::format_double(t[i]) + " after " +
                  detail::format_double(t[i - 1]));
    }
    steps[i - 1] = t[i] - t[i - 1];
    if (!std::isfinite(steps[i - 1])) throw Error(prefix + "time step overflows at " + row(i));
  }
  std::vector<double> sorted = steps;
  const std::size_t mid = sorted.size() / 2;
  std::nth_element(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(mid), sorted.end());
  double median = sorted[mid];
  if (sorted.size() % 2 == 0) {
    median = 0.5 * (median + *std::max_element(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(mid)));
  }
  for (std::size_t i = 0; i < steps.size(); ++i) {
    const double deviation = std::fabs(steps[i] - median) / median;
    if (deviation > rel_tol) {
      char pct[32], tol[32];
      auto r1 = std::to_chars(pct, pct + 31, 100.0 * deviation, std::chars_format::general, 3);
      auto r2 = std::to_chars(tol, tol + 31, 100.0 * rel_tol, std::chars_format::general, 3);
      *r1.ptr = '\0';
      *r2.ptr = '\0';
      throw Error(prefix + "non-uniform sampling at " + row(i + 1) + ": step " + detail::format_double(steps[i]) +
                  " differs from the median step " + detail::format_double(median) + " by " + pct + "% (tolerance " + tol + "%)");
    }
  }
  return median;
}

}  // namespace pgnn::csv
