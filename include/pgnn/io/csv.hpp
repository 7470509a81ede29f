#pragma once
// Reader for numeric CSV logs (one header line of column names, then rows of numbers). Strict on
// purpose: identification data must not silently contain NaN, garbage or shifted columns, so every
// problem is an error naming the file, line, field and column. A column that is not all numbers
// (a logger's state or date column) is an error only when it is used: Table::column throws its
// first bad field. Lines starting with '#' before the header are comments (loggers write their
// settings there); where the first line after them is already a row of numbers, the last comment
// is the header (numpy.savetxt writes "# t,q,u"). A line under the column names without a single
// number ("s,rad,Nm", as data loggers write) is their units: Table::units, not a data row. A field
// in double quotes is read without them ("1.5"); quotes do not protect a separator. Lines above
// the names that are not a table's head (a logger's settings without '#', blank lines among them)
// are a preamble: skipped, and counted in Table::preamble_lines. A column whose first value is a
// date-time (ISO 8601, or a time of day: io/timestamp.hpp) is read as seconds from that first
// value (Table::date_times); a time of day that passes midnight goes on into the next day.
#include <pgnn/detail/text.hpp>
#include <pgnn/error.hpp>
#include <pgnn/io/atomic_file.hpp>
#include <pgnn/io/timestamp.hpp>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <string>
#include <string_view>
#include <system_error>
#include <vector>

namespace pgnn::csv {

struct Options {
  char separator = 0;                        // ',', ';', '\t' or ' ' (runs of spaces and tabs); 0: detect_separator
  double max_abs = 1e100;                    // larger magnitudes are treated as corrupt data
  std::size_t max_file_bytes = 1024u << 20;  // read_file limit (1 GiB)
  bool missing_as_nan = false;               // empty, NA and NaN fields read as NaN (a logger's missing value), not an error
};

struct Table {
  std::vector<std::string> names;
  std::vector<std::vector<double>> columns;  // columns[i] belongs to names[i]; empty where errors[i] is set
  std::vector<std::string> errors;           // errors[i]: column i's first field that is not a number, or ""
  std::vector<std::string> units;            // units[i] of names[i] from a units line ("" where blank); empty without one
  std::vector<std::string> date_times;  // date_times[i]: column i's first date-time as logged, its values seconds from it; or ""
  std::string source;
  std::size_t names_line = 1;  // 1-based file line of the column names
  // The header's last line (the names, or the units under them): data row i is on line header_line + 1 + i.
  std::size_t header_line = 1;
  std::size_t row_count = 0;
  std::size_t preamble_lines = 0;  // lines between the '#' comments and the names, skipped (a logger's settings)

  std::size_t rows() const { return row_count; }
  bool has(const std::string& name) const { return std::find(names.begin(), names.end(), name) != names.end(); }
  // The column's numbers; throws its first bad field (file:line:field) if it is not all numbers.
  const std::vector<double>& column(const std::string& name) const {
    const auto it = std::find(names.begin(), names.end(), name);
    if (it == names.end()) {
      std::string list;
      for (const auto& n : names) list += (list.empty() ? "" : ", ") + pgnn::detail::escape_text(n);
      throw Error(source + ": no column " + pgnn::detail::quote_text(name) + " (columns are: " + list + ")");
    }
    const auto i = static_cast<std::size_t>(it - names.begin());
    if (!errors[i].empty()) throw Error(errors[i]);
    return columns[i];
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

// Spaces around a field are not part of it; nor are tabs, unless the tab is the separator.
inline std::string_view trim(std::string_view s, char separator) {
  const auto is_space = [&](char c) { return c == ' ' || (c == '\t' && separator != '\t'); };
  while (!s.empty() && is_space(s.front())) s.remove_prefix(1);
  while (!s.empty() && is_space(s.back())) s.remove_suffix(1);
  return s;
}

inline bool blank(std::string_view line, char separator) { return trim(line, separator).empty(); }

// Calls f(field, index) for each separator-delimited field; returns the number of fields. The
// separator ' ' is any run of spaces and tabs, as whitespace-separated logs are written.
template <class F>
std::size_t for_each_field(std::string_view line, char separator, F&& f) {
  std::size_t index = 0;
  if (separator == ' ') {
    line = trim(line, separator);
    for (;;) {
      const std::size_t end = line.find_first_of(" \t");
      f(line.substr(0, end), index++);
      if (end == std::string_view::npos) return index;
      line.remove_prefix(line.find_first_not_of(" \t", end));
    }
  }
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

// A field in double quotes, as some exporters quote every field ("1.5"), without them.
inline std::string_view unquoted(std::string_view field) {
  if (field.size() >= 2 && field.front() == '"' && field.back() == '"') field = field.substr(1, field.size() - 2);
  return field;
}

// A field's number without a leading '+' ("+3" is 3; "+-3" stays invalid).
inline std::string_view unsigned_plus(std::string_view field) {
  if (field.size() > 1 && field[0] == '+' && field[1] != '-') field.remove_prefix(1);
  return field;
}

// A field's number. Where the separator is not ',', a decimal comma ("0,5", as spreadsheets write
// in locales that separate with ';') reads as a decimal point; a field with two commas stays invalid.
inline pgnn::detail::NumberStatus parse_field(std::string_view field, char separator, double& x) {
  field = unsigned_plus(unquoted(field));
  const pgnn::detail::NumberStatus r = pgnn::detail::parse_decimal(field, x);
  const std::size_t comma = field.find(',');
  if (r != pgnn::detail::NumberStatus::invalid || separator == ',' || comma == std::string_view::npos ||
      field.find_first_of(",.", comma + 1) != std::string_view::npos || field.find('.') != std::string_view::npos) {
    return r;
  }
  std::string point(field);
  point[comma] = '.';
  return pgnn::detail::parse_decimal(point, x);
}

// Every field parses as a number: a data row, not a header.
inline bool numeric_row(std::string_view line, char separator) {
  bool numeric = true;
  for_each_field(line, separator, [&](std::string_view field, std::size_t) {
    double x = 0.0;
    if (field.empty() || parse_field(field, separator, x) == pgnn::detail::NumberStatus::invalid) numeric = false;
  });
  return numeric;
}

// A line under the column names that is their units: no field is a number or a missing-value
// token, at least one is text, and the line after it holds a number.
inline bool units_row(std::string_view line, std::string_view next, char separator) {
  bool text = false, numbers = false;
  for_each_field(line, separator, [&](std::string_view field, std::size_t) {
    double x = 0.0;
    field = unquoted(field);
    if (field.empty()) return;
    if (parse_field(field, separator, x) != pgnn::detail::NumberStatus::invalid || field == "NA" || field == "N/A")
      numbers = true;
    else text = true;
  });
  bool next_has_number = false;
  for_each_field(next, separator, [&](std::string_view field, std::size_t) {
    double x = 0.0;
    if (!field.empty() && parse_field(field, separator, x) == pgnn::detail::NumberStatus::ok) next_has_number = true;
  });
  return text && !numbers && next_has_number;
}

// "[rad]", "(s)" and " rad " read as "rad".
inline std::string unit_text(std::string_view u) {
  const auto blank = [](char c) { return c == ' ' || c == '\t' || c == '"'; };
  while (!u.empty() && blank(u.front())) u.remove_prefix(1);
  while (!u.empty() && blank(u.back())) u.remove_suffix(1);
  if (u.size() >= 2 && ((u.front() == '[' && u.back() == ']') || (u.front() == '(' && u.back() == ')')))
    u = u.substr(1, u.size() - 2);
  return std::string(u);
}

inline std::string name_list(const std::vector<std::string>& names) {
  std::string list;
  for (std::size_t i = 0; i < names.size() && i < 10; ++i) list += (i ? ", " : "") + pgnn::detail::escape_text(names[i]);
  if (names.size() > 10) list += ", ...";
  return list;
}

// A line of text, no field of it a number: column names, or a preamble's title.
inline bool text_row(std::string_view line, char separator) {
  bool number = false;
  for_each_field(line, separator, [&](std::string_view field, std::size_t) {
    double x = 0.0;
    field = unquoted(field);
    if (field.empty() || parse_field(field, separator, x) != pgnn::detail::NumberStatus::invalid || field == "NA" ||
        field == "N/A")
      number = true;
  });
  return !number;
}

}  // namespace detail

// The separator of a header line: ',' if it has one, else ';' or a tab (spreadsheet exports in
// locales with a decimal comma use ';'), else ' ' (runs of spaces) where the header and the first
// row split into the same number (at least 2) of fields, as whitespace-separated logs do, else ','
// (one column, whose name may hold spaces).
inline char detect_separator(std::string_view header, std::string_view first_row = {}) {
  header = header.substr(0, header.find('\n'));
  if (header.find(',') != std::string_view::npos) return ',';
  if (header.find(';') != std::string_view::npos) return ';';
  if (header.find('\t') != std::string_view::npos) return '\t';
  const auto count = [](std::string_view line) {
    return detail::for_each_field(line, ' ', [](std::string_view, std::size_t) {});
  };
  const std::size_t n = count(header);
  if (n >= 2 && count(first_row) == n) return ' ';
  return ',';
}

namespace detail {

// Lines i.. are a table's head: at least two column names (no field a number), optionally their
// units, then a row of as many numbers. A separator ending both lines is not a field. separator:
// Options::separator (0: as detect_separator finds it for the names and the next line).
inline bool table_starts_at(const std::vector<std::string_view>& lines, std::size_t i, char separator) {
  if (i + 1 >= lines.size()) return false;
  const char sep = separator != 0 ? separator : detect_separator(lines[i], lines[i + 1]);
  const auto cut = [sep](std::string_view l) {
    l = trim(l, sep);
    if (sep != ' ' && !l.empty() && l.back() == sep) l.remove_suffix(1);
    return l;
  };
  const auto count = [sep](std::string_view l) { return for_each_field(l, sep, [](std::string_view, std::size_t) {}); };
  const std::string_view names = cut(lines[i]);
  if (count(names) < 2 || !text_row(names, sep)) return false;
  std::size_t d = i + 1;
  if (d + 1 < lines.size() && units_row(cut(lines[d]), lines[d + 1], sep)) ++d;
  return numeric_row(cut(lines[d]), sep) && count(cut(lines[d])) == count(names);
}

// Where the column names are: right after the comments (the usual case), or after a preamble of a
// logger's settings ("Sample rate: 500 Hz") that is not a table's head itself. The search ends at
// the first row of numbers. A preamble line under its last blank line must not have as many fields
// as the names: that would be the table's own head or a bad row of it, which must stay an error.
inline std::size_t names_index(const std::vector<std::string_view>& lines, std::size_t comments, char separator) {
  if (table_starts_at(lines, comments, separator)) return comments;
  for (std::size_t i = comments + 1; i < lines.size() && i < comments + 1000; ++i) {
    if (numeric_row(lines[i - 1], separator != 0 ? separator : detect_separator(lines[i - 1])))
      break;  // data before any head: no preamble
    if (!table_starts_at(lines, i, separator)) continue;
    const char sep = separator != 0 ? separator : detect_separator(lines[i], lines[i + 1]);
    const auto count = [sep](std::string_view l) { return for_each_field(l, sep, [](std::string_view, std::size_t) {}); };
    for (std::size_t j = i; j-- > comments && !blank(lines[j], sep);)
      if (count(lines[j]) == count(lines[i])) return comments;
    return i;
  }
  return comments;
}

}  // namespace detail

// Parses CSV text; `source` (usually the file name) starts every error message.
inline Table read(std::string_view text, const std::string& source, const Options& options = {}) {
  if (text.substr(0, 3) == "\xEF\xBB\xBF") text.remove_prefix(3);  // UTF-8 BOM from spreadsheet tools
  if (options.separator != 0 && options.separator != ',' && options.separator != ';' && options.separator != '\t' &&
      options.separator != ' ') {
    throw Error(source + ": csv::Options::separator must be ',', ';', a tab, ' ' (spaces) or 0 (detected)");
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
  const bool ends_with_newline = !text.empty() && text.back() == '\n';
  const std::size_t comments = detail::leading_comments(lines);
  const std::size_t start = detail::names_index(lines, comments, options.separator);  // after a preamble, if there is one
  const auto line_at = [&](std::size_t i) { return i < lines.size() ? lines[i] : std::string_view{}; };
  const char sep = options.separator != 0 ? options.separator : detect_separator(line_at(start), line_at(start + 1));
  // Blank lines are only allowed at the end: a blank line inside usually means concatenated or
  // truncated logs, and forbidding them keeps "file line = header line + 1 + data row".
  while (lines.size() > comments && detail::blank(lines.back(), sep)) lines.pop_back();
  if (lines.empty()) throw Error(source + ": empty file (expected a header line with column names)");
  if (comments == lines.size()) {
    throw Error(source + ": only comment lines (starting with '#'), expected a header line with column names");
  }
  std::size_t header = start;  // index of the header line
  if (start == comments && comments > 0 && detail::numeric_row(lines[comments], sep)) {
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
  table.preamble_lines = start - comments;
  const auto where = [&](std::size_t line, std::size_t field) {
    return source + ":" + std::to_string(line) + ":" + std::to_string(field + 1) + ": ";
  };
  // A separator at the end of every line (some loggers write one) ends the line; it names no column.
  const auto ends_with_separator = [sep](std::string_view line) {
    line = detail::trim(line, sep);
    return sep != ' ' && !line.empty() && line.back() == sep;
  };
  const bool trailing_separator = ends_with_separator(lines[header]);
  const auto without_trailing = [&](std::string_view line) {
    line = detail::trim(line, sep);
    if (trailing_separator && ends_with_separator(line)) line.remove_suffix(1);
    return line;
  };
  detail::for_each_field(without_trailing(lines[header]), sep, [&](std::string_view name, std::size_t i) {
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
  table.names_line = table.header_line;
  if (lines.size() > header + 2 && detail::units_row(without_trailing(lines[header + 1]), lines[header + 2], sep)) {
    const std::size_t got =
        detail::for_each_field(without_trailing(lines[header + 1]), sep,
                               [&](std::string_view u, std::size_t) { table.units.push_back(detail::unit_text(u)); });
    if (got != n_cols) {
      throw Error(source + ":" + std::to_string(header + 2) + ": expected " + std::to_string(n_cols) + " units (" +
                  detail::name_list(table.names) + ") on the line under the column names, got " + std::to_string(got));
    }
    ++header;
    table.header_line = header + 1;
  }
  table.columns.assign(n_cols, {});
  table.errors.assign(n_cols, {});
  table.date_times.assign(n_cols, {});
  std::vector<timestamp::Timestamp> origin(n_cols);
  std::vector<std::int64_t> day(n_cols, 0);  // a time of day's seconds past its first day, at midnight
  for (auto& c : table.columns) c.reserve(lines.size() - header - 1);
  for (std::size_t li = header + 1; li < lines.size(); ++li) {
    const std::size_t line_no = li + 1;
    // The last line of a file without a final newline may be a log cut short while it was written.
    const std::string cut_short = li + 1 == lines.size() && !ends_with_newline
                                      ? " (the last line, and the file does not end with a newline: a log cut short while "
                                        "it was written? delete that line)"
                                      : "";
    const std::size_t got = detail::for_each_field(without_trailing(lines[li]), sep, [&](std::string_view field, std::size_t i) {
      if (i >= n_cols || !table.errors[i].empty()) return;  // the count is checked below; a column's first error is kept
      field = detail::unquoted(field);
      double x = 0.0;
      pgnn::detail::NumberStatus r =
          field.empty() ? pgnn::detail::NumberStatus::invalid : detail::parse_field(field, sep, x);  // underflow reads as +-0
      timestamp::Timestamp stamp;
      if (li == header + 1 && r == pgnn::detail::NumberStatus::invalid && timestamp::parse(field, stamp)) {
        table.date_times[i] = std::string(field);
        origin[i] = stamp;
      }
      if (!table.date_times[i].empty()) {
        if (!timestamp::parse(field, stamp) || stamp.has_date != origin[i].has_date) {
          r = pgnn::detail::NumberStatus::invalid;
        } else {
          stamp.seconds += day[i];
          if (!stamp.has_date && !table.columns[i].empty() &&
              timestamp::difference(stamp, origin[i]) < table.columns[i].back() - 43200) {
            day[i] += 86400;
            stamp.seconds += 86400;
          }
          x = timestamp::difference(stamp, origin[i]);
          r = pgnn::detail::NumberStatus::ok;
        }
      }
      if (r == pgnn::detail::NumberStatus::ok && std::isfinite(x) && std::fabs(x) <= options.max_abs) {
        table.columns[i].push_back(x);
        return;
      }
      if (options.missing_as_nan &&
          (field.empty() || field == "NA" || field == "N/A" || (r == pgnn::detail::NumberStatus::ok && std::isnan(x)))) {
        table.columns[i].push_back(std::numeric_limits<double>::quiet_NaN());
        return;
      }
      const std::string prefix = where(line_no, i) + "column " + detail::excerpt(table.names[i]) + ": ";
      std::string error;
      if (field.empty()) {
        error = prefix + "expected a number, got an empty field";
      } else if (r == pgnn::detail::NumberStatus::overflow) {
        error = prefix + "expected a number of magnitude at most " + detail::format_double(options.max_abs) +
                " (csv::Options::max_abs), got " + detail::excerpt(field) + ", beyond the range of a double";
      } else if (r != pgnn::detail::NumberStatus::ok && !table.date_times[i].empty()) {
        error = prefix + "expected a date-time of the first row's form (" + detail::excerpt(table.date_times[i]) + "), got " +
                detail::excerpt(field);
      } else if (r != pgnn::detail::NumberStatus::ok && field.find(':') != std::string_view::npos) {
        error = prefix + "expected a number or a date-time, got " + detail::excerpt(field) +
                " (date-times read: 2026-12-23 15:32:15.5, 2026/12/23 15:32:15.5, 23.12.2026 15:32:15.5, a time of day "
                "15:32:15.5; a day-first date with '/' is not read, as 03/04 is March or April)";
      } else if (r != pgnn::detail::NumberStatus::ok) {
        error = prefix + "expected a number, got " + detail::excerpt(field);
      } else if (!std::isfinite(x)) {
        error = prefix + "expected a finite number, got " + detail::excerpt(field);
      } else {
        error = prefix + "expected a number within +-" + detail::format_double(options.max_abs) +
                " (csv::Options::max_abs), got " + detail::excerpt(field);
      }
      table.errors[i] = error + cut_short;
      table.columns[i] = {};
    });
    if (trailing_separator && got == n_cols + 1) {
      throw Error(where(table.names_line, n_cols) + "empty column name (column " + std::to_string(n_cols + 1) + "), and line " +
                  std::to_string(line_no) + " has a value under it");
    }
    if (got != n_cols) {
      throw Error(source + ":" + std::to_string(line_no) + ": expected " + std::to_string(n_cols) + " fields (" +
                  detail::name_list(table.names) + "), got " + std::to_string(got) + cut_short);
    }
  }
  table.row_count = lines.size() - header - 1;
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
