#pragma once
// Date-time text as data loggers write a time column: ISO 8601 ("2026-12-23T15:32:15.123",
// a space for the 'T', "Z" or a "+01:00" offset), the date as "2026/12/23" or "23.12.2026", or a
// time of day alone ("15:32:15.123"); the fraction may have a decimal comma ("15:32:15,123"), as
// ISO 8601 allows. A Timestamp keeps whole
// seconds and the fraction apart, so that differences are exact to the digits logged (a double of
// seconds since 1970 resolves only 0.4 us).
#include <cstdint>
#include <string_view>

namespace pgnn::timestamp {

struct Timestamp {
  std::int64_t seconds = 0;  // since 1970-01-01 00:00 UTC, or since midnight for a time of day
  double fraction = 0;       // [0, 1)
  bool has_date = false;
};

// a - b in seconds.
inline double difference(const Timestamp& a, const Timestamp& b) {
  return double(a.seconds - b.seconds) + (a.fraction - b.fraction);
}

namespace detail {

// Days since 1970-01-01 of a proleptic Gregorian date (H. Hinnant's days_from_civil).
inline std::int64_t days_from_civil(std::int64_t y, unsigned m, unsigned d) {
  y -= m <= 2;
  const std::int64_t era = (y >= 0 ? y : y - 399) / 400;
  const unsigned yoe = unsigned(y - era * 400);
  const unsigned doy = (153 * (m > 2 ? m - 3 : m + 9) + 2) / 5 + d - 1;
  const unsigned doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
  return era * 146097 + std::int64_t(doe) - 719468;
}

// Exactly n digits at s[i..] as a number; false if any is not a digit.
inline bool digits(std::string_view s, std::size_t i, std::size_t n, unsigned& v) {
  if (i + n > s.size()) return false;
  v = 0;
  for (std::size_t k = i; k < i + n; ++k) {
    if (s[k] < '0' || s[k] > '9') return false;
    v = 10 * v + unsigned(s[k] - '0');
  }
  return true;
}

inline bool leap(std::int64_t y) { return (y % 4 == 0 && y % 100 != 0) || y % 400 == 0; }

}  // namespace detail

// Parses the whole of `text`; false (and t unchanged) unless it is one of the forms above with a
// valid date and time (seconds 0..60: a leap second reads as 60).
inline bool parse(std::string_view text, Timestamp& t) {
  using detail::digits;
  Timestamp r;
  std::size_t i = 0;
  unsigned y = 0, mo = 0, d = 0, h = 0, mi = 0, s = 0;
  // Year first with '-' (ISO) or '/', or day first with '.' (DD.MM.YYYY); a day first with '/' is
  // not read: 03/04/2026 is April in Europe and March in the US.
  const bool year_first = text.size() >= 10 && (text[4] == '-' || text[4] == '/') && text[7] == text[4];
  const bool day_first = text.size() >= 10 && text[2] == '.' && text[5] == '.';
  if (year_first || day_first) {
    const bool read = year_first ? digits(text, 0, 4, y) && digits(text, 5, 2, mo) && digits(text, 8, 2, d)
                                 : digits(text, 0, 2, d) && digits(text, 3, 2, mo) && digits(text, 6, 4, y);
    if (!read) return false;
    static const unsigned month_days[] = {31, 28, 31, 30, 31, 30, 31, 31, 30, 31, 30, 31};
    if (mo < 1 || mo > 12 || d < 1 || d > month_days[mo - 1] + (mo == 2 && detail::leap(y))) return false;
    if (text.size() == 10 || (text[10] != 'T' && text[10] != ' ')) return false;
    r.has_date = true;
    i = 11;
  }
  if (!digits(text, i, 2, h) || i + 2 >= text.size() || text[i + 2] != ':' || !digits(text, i + 3, 2, mi) ||
      i + 5 >= text.size() || text[i + 5] != ':' || !digits(text, i + 6, 2, s))
    return false;
  if (h > 23 || mi > 59 || s > 60) return false;
  i += 8;
  if (i < text.size() && (text[i] == '.' || text[i] == ',')) {
    double scale = 0.1;
    std::size_t k = i + 1;
    for (; k < text.size() && text[k] >= '0' && text[k] <= '9'; ++k, scale *= 0.1) r.fraction += scale * (text[k] - '0');
    if (k == i + 1) return false;
    i = k;
  }
  std::int64_t offset = 0;  // of local time from UTC [s]
  if (r.has_date && i < text.size()) {
    if (text[i] == 'Z') {
      ++i;
    } else if (text[i] == '+' || text[i] == '-') {
      unsigned oh = 0, om = 0;
      const std::size_t colon = i + 3 < text.size() && text[i + 3] == ':' ? 1 : 0;
      if (!digits(text, i + 1, 2, oh) || !digits(text, i + 3 + colon, 2, om) || oh > 23 || om > 59) return false;
      offset = (text[i] == '+' ? 1 : -1) * std::int64_t(3600 * oh + 60 * om);
      i += 5 + colon;
    }
  }
  if (i != text.size()) return false;
  r.seconds = std::int64_t(3600 * h + 60 * mi + s) - offset;
  if (r.has_date) r.seconds += 86400 * detail::days_from_civil(y, mo, d);
  t = r;
  return true;
}

}  // namespace pgnn::timestamp
