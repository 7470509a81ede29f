#pragma once
// Helpers shared by the text loaders (io/json.hpp, io/csv.hpp): reading one decimal number token,
// and quoting untrusted bytes in error messages so that a garbage file cannot write control
// characters or invalid UTF-8 to the terminal.
#include <charconv>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <string>
#include <string_view>
#include <system_error>

namespace pgnn::detail {

// Length of the valid UTF-8 sequence starting at s[i], or 0 (rejects overlongs, surrogates, >U+10FFFF).
inline std::size_t utf8_sequence_length(std::string_view s, std::size_t i) {
  const auto b = [&](std::size_t k) { return static_cast<unsigned char>(s[k]); };
  const unsigned c = b(i);
  std::size_t n = 0;
  unsigned lo = 0x80, hi = 0xBF;  // allowed range of the second byte
  if (c < 0x80) return 1;
  if (c >= 0xC2 && c <= 0xDF) n = 2;
  else if (c >= 0xE0 && c <= 0xEF) {
    n = 3;
    if (c == 0xE0) lo = 0xA0;
    if (c == 0xED) hi = 0x9F;
  } else if (c >= 0xF0 && c <= 0xF4) {
    n = 4;
    if (c == 0xF0) lo = 0x90;
    if (c == 0xF4) hi = 0x8F;
  } else return 0;
  if (i + n > s.size()) return 0;
  if (b(i + 1) < lo || b(i + 1) > hi) return 0;
  for (std::size_t k = 2; k < n; ++k) {
    if (b(i + k) < 0x80 || b(i + k) > 0xBF) return 0;
  }
  return n;
}

// s for a message, at most max_len bytes: printable ASCII and valid UTF-8 as they are, every other
// byte as \xNN (a backslash as \\), so the text is unambiguous and safe to print.
inline std::string escape_text(std::string_view s, std::size_t max_len = 40) {
  std::string out;
  std::size_t i = 0;
  while (i < s.size() && i < max_len) {
    const auto c = static_cast<unsigned char>(s[i]);
    const std::size_t n = c >= 0x80 ? utf8_sequence_length(s, i) : 1;
    if (c == '\\') {
      out += "\\\\";
    } else if ((c >= 0x20 && c < 0x7f) || (c >= 0x80 && n > 0)) {
      out.append(s.data() + i, c >= 0x80 ? n : 1);
      i += c >= 0x80 ? n : 1;
      continue;
    } else {
      char buf[8];
      std::snprintf(buf, sizeof buf, "\\x%02X", c);
      out += buf;
    }
    ++i;
  }
  if (i < s.size()) out += "...";
  return out;
}
// The same in single quotes.
inline std::string quote_text(std::string_view s, std::size_t max_len = 40) { return "'" + escape_text(s, max_len) + "'"; }

enum class NumberStatus { ok, invalid, overflow };

// Parses all of `token` (decimal, as std::from_chars accepts it) into x. A magnitude below half
// the smallest subnormal double (~2.5e-324) is an underflow and reads as a zero of the token's
// sign, the correctly rounded value; only a magnitude beyond the largest double is an overflow.
inline NumberStatus parse_decimal(std::string_view token, double& x) {
  const auto r = std::from_chars(token.data(), token.data() + token.size(), x);
  if (r.ec == std::errc() && r.ptr == token.data() + token.size()) return NumberStatus::ok;
  if (r.ec != std::errc::result_out_of_range || r.ptr != token.data() + token.size()) return NumberStatus::invalid;
  // Out of range: the power of ten of the first nonzero digit tells overflow from underflow.
  const bool negative = token[0] == '-';
  const std::size_t begin = negative ? 1 : 0;
  std::size_t mant_end = token.find_first_of("eE", begin);
  if (mant_end == std::string_view::npos) mant_end = token.size();
  std::size_t dot = token.find('.', begin);
  if (dot > mant_end) dot = std::string_view::npos;
  const std::size_t int_end = dot == std::string_view::npos ? mant_end : dot;
  bool found = false;
  long long lead = 0;
  for (std::size_t j = begin; j < int_end && !found; ++j)
    if (token[j] != '0') found = true, lead = static_cast<long long>(int_end - 1 - j);
  for (std::size_t j = dot + 1; dot != std::string_view::npos && j < mant_end && !found; ++j)
    if (token[j] != '0') found = true, lead = -static_cast<long long>(j - dot);
  long long exponent = 0;
  std::size_t k = mant_end + 1;
  const bool negative_exponent = k < token.size() && token[k] == '-';
  if (k < token.size() && (token[k] == '-' || token[k] == '+')) ++k;
  for (; k < token.size(); ++k)
    if (exponent < 100000000) exponent = exponent * 10 + (token[k] - '0');  // saturates
  if (negative_exponent) exponent = -exponent;
  if (found && lead + exponent < 0) {
    x = negative ? -0.0 : 0.0;
    return NumberStatus::ok;
  }
  return NumberStatus::overflow;
}

}  // namespace pgnn::detail
