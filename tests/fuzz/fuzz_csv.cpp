// libFuzzer target for pgnn::csv: reading must either succeed or throw pgnn::Error, and a table
// that was read must satisfy the documented guarantees.
#include <pgnn/io/csv.hpp>

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string_view>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  // The first byte picks the options, the rest is the file: ',' ';' a tab or a space selects that
  // separator with default limits; any other byte a separator (0: detected), max_abs = 1e6 and,
  // with bit 6 set, missing_as_nan.
  pgnn::csv::Options options;
  const char first = static_cast<char>(data[0]);
  if (first == ',' || first == ';' || first == '\t' || first == ' ') {
    options.separator = first;
  } else {
    const char separators[] = {0, ',', ';', '\t', ' '};
    options.separator = separators[data[0] % 5];
    options.max_abs = 1e6;
    options.missing_as_nan = (data[0] & 0x40) != 0;
  }
  const std::string_view text(reinterpret_cast<const char*>(data + 1), size - 1);
  pgnn::csv::Table table;
  try {
    table = pgnn::csv::read(text, "fuzz.csv", options);
  } catch (const pgnn::Error&) {
    return 0;
  }
  if (table.names.empty() || table.columns.size() != table.names.size() || table.errors.size() != table.names.size() ||
      table.rows() == 0)
    std::abort();
  // A units line: one unit per column, and the data rows start after it.
  if (!table.units.empty() && (table.units.size() != table.names.size() || table.header_line != table.names_line + 1))
    std::abort();
  if (table.units.empty() && table.header_line != table.names_line) std::abort();
  if (table.preamble_lines >= table.names_line) std::abort();  // a preamble lies above the names
  if (table.date_times.size() != table.names.size()) std::abort();
  for (std::size_t i = 0; i < table.names.size(); ++i)  // a date-time column counts from its first value
    if (!table.date_times[i].empty() && table.errors[i].empty() &&
        !(table.columns[i][0] == 0.0 || std::isnan(table.columns[i][0])))
      std::abort();
  for (std::size_t i = 0; i < table.columns.size(); ++i) {
    if (table.names[i].empty()) std::abort();
    if (!table.errors[i].empty()) {  // a column that is not all numbers: empty, and column() throws its error
      if (!table.columns[i].empty()) std::abort();
      try {
        table.column(table.names[i]);
        std::abort();
      } catch (const pgnn::Error& e) {
        if (table.errors[i] != e.what()) std::abort();
      }
      continue;
    }
    if (table.columns[i].size() != table.rows()) std::abort();
    if (&table.column(table.names[i]) != &table.columns[i]) std::abort();
    for (double x : table.columns[i]) {
      if (std::isnan(x) && options.missing_as_nan) continue;  // a missing value
      if (!std::isfinite(x) || std::fabs(x) > options.max_abs) std::abort();
    }
    try {
      const double dt = pgnn::csv::check_uniform_time(table.columns[i], table.source, table.names[i]);
      if (!(dt > 0.0)) std::abort();
    } catch (const pgnn::Error&) {
    }
  }
  return 0;
}
