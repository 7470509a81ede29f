#pragma once
// Strict JSON (RFC 8259) for pgnn's model and configuration files: a value type, a parser whose
// values remember where they came from (source, field path, line:column) so that validation
// errors point at the offending field, and a writer whose numbers round-trip bit-exactly.
#include <pgnn/detail/text.hpp>
#include <pgnn/error.hpp>
#include <pgnn/io/atomic_file.hpp>

#include <charconv>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <limits>
#include <memory>
#include <string>
#include <string_view>
#include <system_error>
#include <type_traits>
#include <unordered_set>
#include <utility>
#include <vector>

namespace pgnn::json {

enum class Type : std::uint8_t { null, boolean, number, string, array, object };

inline const char* type_name(Type t) {
  switch (t) {
    case Type::null:
      return "null";
    case Type::boolean:
      return "a boolean";
    case Type::number:
      return "a number";
    case Type::string:
      return "a string";
    case Type::array:
      return "an array";
    case Type::object:
      return "an object";
  }
  return "?";
}

inline constexpr int max_depth = 256;                            // nested arrays/objects
inline constexpr std::size_t max_file_bytes = 256u << 20;        // parse_file limit
inline constexpr std::size_t max_values = std::size_t(1) << 22;  // values in one document
inline constexpr std::size_t npos = static_cast<std::size_t>(-1);

// What one parse may take: a parsed value costs about 56 bytes (plus its string or key), so the
// value cap, not the text size, bounds the memory of a hostile file (4 Mi values: ~240 MB).
struct Limits {
  std::size_t max_bytes = max_file_bytes;  // parse_file: file size
  std::size_t max_values = json::max_values;
};

class Value;

namespace detail {
class Parser;
class Writer;

// Where the values of one parsed document came from: the source name and, per value, its parent
// and its key or array index. A field path is built from these only when an error is reported,
// so a value carries 4 bytes of location instead of its own path string.
struct Document {
  static constexpr std::uint32_t kKey = 1u << 31;  // slot is an index into keys, else an array index
  struct Node {
    std::uint32_t parent, slot;
  };
  std::string source;
  std::vector<Node> nodes;  // nodes[0]: the top-level value
  std::vector<std::string> keys;
};

// The contents of a string, array or object; scalars have none, which keeps a Value at 48 bytes.
struct Payload {
  std::string string;
  std::vector<Value> array;
  std::vector<std::pair<std::string, Value>> object;  // insertion order; keys unique when parsed
};

// Shortest text that parses back to the same double; integers below 2^53 without exponent.
inline std::string format_number(double x) {
  char buf[64];
  std::to_chars_result r{};
  if (x == 0.0) return std::signbit(x) ? "-0" : "0";
  if (std::trunc(x) == x && std::fabs(x) < 9007199254740992.0) {
    r = std::to_chars(buf, buf + sizeof buf, static_cast<long long>(x));
  } else {
    r = std::to_chars(buf, buf + sizeof buf, x);
  }
  return std::string(buf, r.ptr);
}
}  // namespace detail

class Value {
public:
  using Member = std::pair<std::string, Value>;

  Value() = default;
  Value(std::nullptr_t) {}
  Value(bool b) : type_(Type::boolean), bool_(b) {}
  Value(double x) : type_(Type::number), number_(x) {}
  template <class T, std::enable_if_t<std::is_integral_v<T> && !std::is_same_v<T, bool>, int> = 0>
  Value(T x) : type_(Type::number), number_(static_cast<double>(x)) {}
  Value(std::string s) : type_(Type::string), p_(std::make_unique<detail::Payload>()) { p_->string = std::move(s); }
  Value(std::string_view s) : Value(std::string(s)) {}
  Value(const char* s) : Value(std::string(s)) {}
  Value(const Value& o)
      : type_(o.type_), bool_(o.bool_), line_(o.line_), column_(o.column_), node_(o.node_), number_(o.number_), doc_(o.doc_),
        p_(o.p_ ? std::make_unique<detail::Payload>(*o.p_) : nullptr) {}
  Value(Value&&) noexcept = default;
  Value& operator=(const Value& o) {
    if (this != &o) *this = Value(o);
    return *this;
  }
  Value& operator=(Value&&) noexcept = default;
  ~Value() = default;

  static Value object() {
    Value v;
    v.become(Type::object);
    return v;
  }
  static Value array() {
    Value v;
    v.become(Type::array);
    return v;
  }

  Type type() const { return type_; }
  bool is_null() const { return type_ == Type::null; }
  bool is_bool() const { return type_ == Type::boolean; }
  bool is_number() const { return type_ == Type::number; }
  bool is_string() const { return type_ == Type::string; }
  bool is_array() const { return type_ == Type::array; }
  bool is_object() const { return type_ == Type::object; }

  // Where a parsed value came from; empty/0 for values built in code. path() is built on demand.
  const std::string& source() const {
    static const std::string none;
    return doc_ ? doc_->source : none;
  }
  std::string path() const {
    if (!doc_) return {};
    std::vector<std::uint32_t> chain;
    for (std::uint32_t n = node_; n != 0; n = doc_->nodes[n].parent) chain.push_back(n);
    std::string p;
    for (auto it = chain.rbegin(); it != chain.rend(); ++it) {
      const std::uint32_t slot = doc_->nodes[*it].slot;
      if (slot & detail::Document::kKey) p += (p.empty() ? "" : ".") + doc_->keys[slot & ~detail::Document::kKey];
      else p += "[" + std::to_string(slot) + "]";
    }
    return p;
  }
  std::size_t line() const { return line_; }
  std::size_t column() const { return column_; }

  // ---- validating accessors: throw pgnn::Error "source: field 'path': expected X, got Y" ----
  bool as_bool() const {
    if (type_ != Type::boolean) fail_type("a boolean");
    return bool_;
  }
  double as_number() const {
    if (type_ != Type::number) fail_type("a number");
    if (!std::isfinite(number_)) fail("expected a finite number, got " + detail::format_number(number_));
    return number_;
  }
  int as_int() const { return as_int(std::numeric_limits<int>::min(), std::numeric_limits<int>::max()); }
  // An integral number within [lo, hi].
  int as_int(int lo, int hi) const {
    const double x = as_number();
    if (std::trunc(x) != x) fail("expected an integer, got " + detail::format_number(x));
    if (x < lo || x > hi) {
      fail("expected an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) + "], got " + detail::format_number(x));
    }
    return static_cast<int>(x);
  }
  const std::string& as_string() const {
    if (type_ != Type::string) fail_type("a string");
    return p_->string;
  }
  const std::vector<Value>& as_array() const {
    if (type_ != Type::array) fail_type("an array");
    return p_->array;
  }
  const std::vector<Member>& as_object() const {
    if (type_ != Type::object) fail_type("an object");
    return p_->object;
  }
  // An array of finite numbers, of exactly `expected_size` elements unless that is npos.
  std::vector<double> as_number_array(std::size_t expected_size = npos) const {
    if (type_ != Type::array) {
      fail_type(expected_size == npos ? std::string("an array of numbers")
                                      : "an array of " + std::to_string(expected_size) + " numbers");
    }
    const std::vector<Value>& array_ = p_->array;
    if (expected_size != npos && array_.size() != expected_size) {
      fail("expected an array of " + std::to_string(expected_size) + " numbers, got " + std::to_string(array_.size()));
    }
    std::vector<double> out;
    out.reserve(array_.size());
    for (std::size_t i = 0; i < array_.size(); ++i) {
      const Value& e = array_[i];
      if (e.type_ != Type::number || !std::isfinite(e.number_)) {
        fail_at(child_path(i), e.line_, e.column_,
                e.type_ == Type::number ? "expected a finite number, got " + detail::format_number(e.number_)
                                        : std::string("expected a number, got ") + type_name(e.type_));
      }
      out.push_back(e.number_);
    }
    return out;
  }
  std::size_t size() const {
    if (type_ == Type::array) return p_->array.size();
    if (type_ == Type::object) return p_->object.size();
    fail_type("an array or an object");
  }

  bool contains(const std::string& key) const { return find(key) != nullptr; }
  // nullptr if this is not an object or has no such member.
  const Value* find(const std::string& key) const {
    if (type_ != Type::object) return nullptr;
    for (const Member& m : p_->object) {
      if (m.first == key) return &m.second;
    }
    return nullptr;
  }
  const Value& at(const std::string& key) const {
    if (type_ != Type::object) fail_type("an object");
    if (const Value* v = find(key)) return *v;
    const std::vector<Member>& object_ = p_->object;
    std::string have;
    for (std::size_t i = 0; i < object_.size() && i < 12; ++i) have += (i ? ", " : "") + object_[i].first;
    if (object_.size() > 12) have += ", ...";
    std::string msg = prefix_source() + "missing field '" + child_path(key) + "'";
    msg += have.empty() ? std::string(" (the object is empty") : " (the object has: " + have;
    if (line_ > 0) msg += "; object at line " + std::to_string(line_) + ", column " + std::to_string(column_);
    throw Error(msg + ")");
  }
  const Value& at(std::size_t index) const {
    if (type_ != Type::array) fail_type("an array");
    if (index >= p_->array.size()) {
      fail("expected an array with an element [" + std::to_string(index) + "], got " + std::to_string(p_->array.size()) +
           " elements");
    }
    return p_->array[index];
  }

  // ---- building ----
  // Inserts a null member if missing; a null value becomes an empty object first.
  Value& operator[](const std::string& key) {
    if (type_ == Type::null) become(Type::object);
    if (type_ != Type::object) fail_type("an object");
    for (Member& m : p_->object) {
      if (m.first == key) return m.second;
    }
    p_->object.emplace_back(key, Value());
    return p_->object.back().second;
  }
  // A null value becomes an empty array first.
  void push_back(Value v) {
    if (type_ == Type::null) become(Type::array);
    if (type_ != Type::array) fail_type("an array");
    p_->array.push_back(std::move(v));
  }

  // Structural equality; numbers must be bit-identical (so 0 != -0), locations are ignored.
  friend bool operator==(const Value& a, const Value& b) {
    if (a.type_ != b.type_) return false;
    switch (a.type_) {
      case Type::null:
        return true;
      case Type::boolean:
        return a.bool_ == b.bool_;
      case Type::number: {
        std::uint64_t x = 0, y = 0;
        std::memcpy(&x, &a.number_, sizeof x);
        std::memcpy(&y, &b.number_, sizeof y);
        return x == y;
      }
      case Type::string:
        return a.p_->string == b.p_->string;
      case Type::array:
        return a.p_->array == b.p_->array;
      case Type::object:
        return a.p_->object == b.p_->object;
    }
    return false;
  }
  friend bool operator!=(const Value& a, const Value& b) { return !(a == b); }

  // Throws pgnn::Error "source: field 'path': <what> (line L, column C)"; for callers' own checks.
  [[noreturn]] void fail(const std::string& what) const { fail_at(path(), line_, column_, what); }

private:
  friend class detail::Parser;
  friend class detail::Writer;

  std::string prefix_source() const { return doc_ && !doc_->source.empty() ? doc_->source + ": " : ""; }
  // A string, array or object gets its (empty) contents.
  void become(Type t) {
    type_ = t;
    if (!p_) p_ = std::make_unique<detail::Payload>();
  }
  [[noreturn]] void fail_at(const std::string& path, std::size_t line, std::size_t column, const std::string& what) const {
    std::string msg = prefix_source() + (path.empty() ? std::string("top-level value") : "field '" + path + "'") + ": " + what;
    if (line > 0) msg += " (line " + std::to_string(line) + ", column " + std::to_string(column) + ")";
    throw Error(msg);
  }
  [[noreturn]] void fail_type(const std::string& expected) const { fail("expected " + expected + ", got " + type_name(type_)); }
  std::string child_path(const std::string& key) const {
    std::string p = path();
    return p.empty() ? key : p + "." + key;
  }
  std::string child_path(std::size_t index) const { return path() + "[" + std::to_string(index) + "]"; }

  Type type_ = Type::null;
  bool bool_ = false;
  std::uint32_t line_ = 0, column_ = 0;
  std::uint32_t node_ = 0;  // in doc_->nodes
  double number_ = 0.0;
  std::shared_ptr<const detail::Document> doc_;  // null for values built in code
  std::unique_ptr<detail::Payload> p_;           // string, array and object contents
};

namespace detail {

using pgnn::detail::utf8_sequence_length;
// Untrusted text in error messages: quoted, non-printable bytes escaped.
inline std::string quote_excerpt(std::string_view s) { return pgnn::detail::quote_text(s); }

inline void append_utf8(std::string& out, std::uint32_t cp) {
  if (cp < 0x80) {
    out += static_cast<char>(cp);
  } else if (cp < 0x800) {
    out += static_cast<char>(0xC0 | (cp >> 6));
    out += static_cast<char>(0x80 | (cp & 0x3F));
  } else if (cp < 0x10000) {
    out += static_cast<char>(0xE0 | (cp >> 12));
    out += static_cast<char>(0x80 | ((cp >> 6) & 0x3F));
    out += static_cast<char>(0x80 | (cp & 0x3F));
  } else {
    out += static_cast<char>(0xF0 | (cp >> 18));
    out += static_cast<char>(0x80 | ((cp >> 12) & 0x3F));
    out += static_cast<char>(0x80 | ((cp >> 6) & 0x3F));
    out += static_cast<char>(0x80 | (cp & 0x3F));
  }
}

class Parser {
public:
  Parser(std::string_view text, const std::string& source, const Limits& limits)
      : text_(text), doc_(std::make_shared<Document>()), limits_(limits) {
    doc_->source = source;
    // Node indices and array slots are 31-bit (Document::kKey).
    if (limits_.max_values > Document::kKey - 1) limits_.max_values = Document::kKey - 1;
  }

  Value parse_document() {
    if (text_.substr(0, 3) == "\xEF\xBB\xBF") pos_ = 3;  // RFC 8259 lets parsers ignore a BOM
    skip_ws();
    Value v = parse_value(0, 0, 0);
    skip_ws();
    if (pos_ < text_.size()) fail("end of input");
    doc_->nodes.shrink_to_fit();
    doc_->keys.shrink_to_fit();
    return v;
  }

private:
  bool at_end() const { return pos_ >= text_.size(); }
  char peek() const { return text_[pos_]; }
  void advance() {
    const auto c = static_cast<unsigned char>(text_[pos_++]);
    if (c == '\n') {
      ++line_;
      column_ = 1;
    } else if ((c & 0xC0) != 0x80) {  // columns count characters, not UTF-8 continuation bytes
      ++column_;
    }
  }
  void skip_ws() {
    while (!at_end() && (peek() == ' ' || peek() == '\t' || peek() == '\n' || peek() == '\r')) advance();
  }

  std::string describe_current() const {
    if (at_end()) return "end of input";
    const auto c = static_cast<unsigned char>(peek());
    char buf[16];
    if (c >= 0x21 && c < 0x7f) return std::string("'") + static_cast<char>(c) + "'";
    if (c == ' ') return "a space";
    if (c < 0x20 || c == 0x7f) {
      std::snprintf(buf, sizeof buf, "U+%04X", c);
      return std::string("control character ") + buf;
    }
    std::snprintf(buf, sizeof buf, "0x%02X", c);
    return std::string("byte ") + buf;
  }
  [[noreturn]] void fail_at(std::size_t line, std::size_t column, const std::string& expected, const std::string& got) const {
    throw Error(doc_->source + ":" + std::to_string(line) + ":" + std::to_string(column) + ": expected " + expected + ", got " +
                got);
  }
  [[noreturn]] void fail(const std::string& expected) const { fail_at(line_, column_, expected, describe_current()); }
  void expect(char c, const char* what) {
    if (at_end() || peek() != c) fail(what);
    advance();
  }

  // The value at the current position; parent/slot locate it in the document (see Document).
  Value parse_value(std::uint32_t parent, std::uint32_t slot, int depth) {
    if (doc_->nodes.size() >= limits_.max_values)
      fail("at most " + std::to_string(limits_.max_values) + " values in the document (json::Limits::max_values)");
    Value v;
    v.doc_ = doc_;
    v.node_ = static_cast<std::uint32_t>(doc_->nodes.size());
    doc_->nodes.push_back({parent, slot});
    v.line_ = static_cast<std::uint32_t>(line_);
    v.column_ = static_cast<std::uint32_t>(column_);
    if (at_end()) fail("a JSON value");
    switch (peek()) {
      case '{':
        parse_object(v, depth);
        break;
      case '[':
        parse_array(v, depth);
        break;
      case '"':
        v.become(Type::string);
        v.p_->string = parse_string();
        break;
      case 't':
        parse_literal("true");
        v.type_ = Type::boolean;
        v.bool_ = true;
        break;
      case 'f':
        parse_literal("false");
        v.type_ = Type::boolean;
        v.bool_ = false;
        break;
      case 'n':
        parse_literal("null");
        break;
      default:
        if (peek() == '-' || (peek() >= '0' && peek() <= '9')) {
          v.type_ = Type::number;
          v.number_ = parse_number();
        } else {
          fail("a JSON value");
        }
    }
    return v;
  }

  void enter(int depth) const {
    if (depth >= max_depth) fail("at most " + std::to_string(max_depth) + " nested arrays/objects");
  }

  void parse_object(Value& v, int depth) {
    enter(depth);
    v.become(Type::object);
    auto& members = v.p_->object;
    advance();  // '{'
    skip_ws();
    if (!at_end() && peek() == '}') {
      advance();
      return;
    }
    std::unordered_set<std::string> seen;  // only used for large objects, to stay O(n)
    for (;;) {
      if (at_end() || peek() != '"') fail("a string (object key)");
      const std::size_t key_line = line_, key_column = column_;
      std::string key = parse_string();
      bool duplicate = false;
      if (members.size() < 16) {
        for (const auto& m : members) duplicate = duplicate || m.first == key;
      } else {
        if (seen.empty()) {
          for (const auto& m : members) seen.insert(m.first);
        }
        duplicate = !seen.insert(key).second;
      }
      if (duplicate) fail_at(key_line, key_column, "unique object keys", "duplicate key " + quote_excerpt(key));
      skip_ws();
      expect(':', "':' after the object key");
      skip_ws();
      const auto key_slot = static_cast<std::uint32_t>(doc_->keys.size()) | Document::kKey;
      doc_->keys.push_back(key);
      Value child = parse_value(v.node_, key_slot, depth + 1);
      members.emplace_back(std::move(key), std::move(child));
      skip_ws();
      if (!at_end() && peek() == ',') {
        advance();
        skip_ws();
        continue;
      }
      expect('}', "',' or '}'");
      members.shrink_to_fit();
      return;
    }
  }

  void parse_array(Value& v, int depth) {
    enter(depth);
    v.become(Type::array);
    auto& items = v.p_->array;
    advance();  // '['
    skip_ws();
    if (!at_end() && peek() == ']') {
      advance();
      return;
    }
    for (;;) {
      items.push_back(parse_value(v.node_, static_cast<std::uint32_t>(items.size()), depth + 1));
      skip_ws();
      if (!at_end() && peek() == ',') {
        advance();
        skip_ws();
        continue;
      }
      expect(']', "',' or ']'");
      items.shrink_to_fit();
      return;
    }
  }

  void parse_literal(const char* word) {
    for (const char* p = word; *p != '\0'; ++p) {
      if (at_end() || peek() != *p) fail(std::string("'") + word + "'");
      advance();
    }
  }

  std::uint32_t parse_hex4() {
    std::uint32_t cp = 0;
    for (int i = 0; i < 4; ++i) {
      if (at_end()) fail("4 hex digits after \\u");
      const char c = peek();
      std::uint32_t d = 0;
      if (c >= '0' && c <= '9') d = static_cast<std::uint32_t>(c - '0');
      else if (c >= 'a' && c <= 'f') d = static_cast<std::uint32_t>(c - 'a' + 10);
      else if (c >= 'A' && c <= 'F') d = static_cast<std::uint32_t>(c - 'A' + 10);
      else fail("4 hex digits after \\u");
      cp = cp * 16 + d;
      advance();
    }
    return cp;
  }

  std::string parse_string() {
    advance();  // opening quote
    std::string out;
    for (;;) {
      if (at_end()) fail("'\"' closing the string");
      const auto c = static_cast<unsigned char>(peek());
      if (c == '"') {
        advance();
        return out;
      }
      if (c < 0x20) fail("an escape sequence (raw control characters are not allowed in strings)");
      if (c == '\\') {
        const std::size_t esc_line = line_, esc_column = column_;
        advance();
        if (at_end()) fail("an escape character");
        const char e = peek();
        switch (e) {
          case '"':
            out += '"';
            break;
          case '\\':
            out += '\\';
            break;
          case '/':
            out += '/';
            break;
          case 'b':
            out += '\b';
            break;
          case 'f':
            out += '\f';
            break;
          case 'n':
            out += '\n';
            break;
          case 'r':
            out += '\r';
            break;
          case 't':
            out += '\t';
            break;
          case 'u': {
            advance();
            std::uint32_t cp = parse_hex4();
            if (cp >= 0xDC00 && cp <= 0xDFFF) {
              fail_at(esc_line, esc_column, "a high surrogate before a low surrogate", "a lone low surrogate");
            }
            if (cp >= 0xD800 && cp <= 0xDBFF) {
              if (at_end() || peek() != '\\') fail("'\\u' with a low surrogate after a high surrogate");
              advance();
              if (at_end() || peek() != 'u') fail("'\\u' with a low surrogate after a high surrogate");
              advance();
              const std::uint32_t lo = parse_hex4();
              if (lo < 0xDC00 || lo > 0xDFFF) {
                fail_at(esc_line, esc_column, "a low surrogate after a high surrogate", "a lone high surrogate");
              }
              cp = 0x10000 + ((cp - 0xD800) << 10) + (lo - 0xDC00);
            }
            append_utf8(out, cp);
            continue;  // parse_hex4 already consumed the digits
          }
          default:
            fail("an escape character (one of \" \\ / b f n r t u)");
        }
        advance();
        continue;
      }
      // Plain characters: validate UTF-8 and copy.
      const std::size_t n = utf8_sequence_length(text_, pos_);
      if (n == 0) fail("valid UTF-8");
      out.append(text_.data() + pos_, n);
      for (std::size_t k = 0; k < n; ++k) advance();
    }
  }

  bool digit() const { return !at_end() && peek() >= '0' && peek() <= '9'; }

  double parse_number() {
    const std::size_t start = pos_, start_line = line_, start_column = column_;
    if (peek() == '-') advance();
    if (!digit()) fail("a digit");
    if (peek() == '0') {
      advance();
      if (digit()) fail("'.', 'e' or the end of the number after a leading 0");
    } else {
      while (digit()) advance();
    }
    if (!at_end() && peek() == '.') {
      advance();
      if (!digit()) fail("a digit after the decimal point");
      while (digit()) advance();
    }
    if (!at_end() && (peek() == 'e' || peek() == 'E')) {
      advance();
      if (!at_end() && (peek() == '+' || peek() == '-')) advance();
      if (!digit()) fail("a digit in the exponent");
      while (digit()) advance();
    }
    const std::string_view token = text_.substr(start, pos_ - start);
    double x = 0.0;
    const pgnn::detail::NumberStatus r = pgnn::detail::parse_decimal(token, x);  // underflow reads as +-0
    if (r == pgnn::detail::NumberStatus::overflow) {
      fail_at(start_line, start_column, "a number representable as a double (magnitude at most 1.8e308)", quote_excerpt(token));
    }
    if (r != pgnn::detail::NumberStatus::ok) {
      fail_at(start_line, start_column, "a number", quote_excerpt(token));  // not expected to happen
    }
    return x;
  }

  std::string_view text_;
  std::shared_ptr<Document> doc_;
  Limits limits_;
  std::size_t pos_ = 0;
  std::size_t line_ = 1;
  std::size_t column_ = 1;
};

struct PathPart {
  const std::string* key;  // nullptr for an array index
  std::size_t index;
};

class Writer {
public:
  explicit Writer(int indent) : indent_(indent) {}

  void value(const Value& v) {
    switch (v.type()) {
      case Type::null:
        out_ += "null";
        break;
      case Type::boolean:
        out_ += v.as_bool() ? "true" : "false";
        break;
      case Type::number:
        number(v);
        break;
      case Type::string:
        string(v.as_string());
        break;
      case Type::array:
        array(v);
        break;
      case Type::object:
        object(v);
        break;
    }
  }
  std::string take() { return std::move(out_); }

private:
  [[noreturn]] void fail(const std::string& what) const {
    std::string path;
    for (const PathPart& p : path_) {
      if (p.key) path += (path.empty() ? "" : ".") + *p.key;
      else path += "[" + std::to_string(p.index) + "]";
    }
    throw Error("json::dump: " + (path.empty() ? std::string("top-level value") : "field '" + path + "'") + ": " + what);
  }

  void number(const Value& v) {
    const double x = v.number_;  // non-finite only in values built in code
    if (!std::isfinite(x)) {
      fail("cannot write the non-finite number " + format_number(x) + " (JSON has no NaN/Infinity)");
    }
    out_ += format_number(x);
  }

  void string(const std::string& s) {
    out_ += '"';
    for (std::size_t i = 0; i < s.size();) {
      const auto c = static_cast<unsigned char>(s[i]);
      if (c == '"' || c == '\\') {
        out_ += '\\';
        out_ += static_cast<char>(c);
      } else if (c < 0x20) {
        switch (c) {
          case '\b':
            out_ += "\\b";
            break;
          case '\f':
            out_ += "\\f";
            break;
          case '\n':
            out_ += "\\n";
            break;
          case '\r':
            out_ += "\\r";
            break;
          case '\t':
            out_ += "\\t";
            break;
          default: {
            char buf[8];
            std::snprintf(buf, sizeof buf, "\\u%04x", c);
            out_ += buf;
          }
        }
      } else if (c >= 0x80) {
        const std::size_t n = utf8_sequence_length(s, i);
        if (n == 0) fail("cannot write a string that is not valid UTF-8: " + quote_excerpt(s));
        out_.append(s, i, n);
        i += n;
        continue;
      } else {
        out_ += static_cast<char>(c);
      }
      ++i;
    }
    out_ += '"';
  }

  void newline() {
    out_ += '\n';
    out_.append(static_cast<std::size_t>(indent_) * path_.size(), ' ');
  }
  void enter() {
    if (path_.size() >= static_cast<std::size_t>(max_depth)) {
      fail("cannot write more than " + std::to_string(max_depth) + " nested arrays/objects");
    }
  }

  void array(const Value& v) {
    enter();
    const auto& items = v.as_array();
    if (items.empty()) {
      out_ += "[]";
      return;
    }
    // Arrays of scalars (weights, gains) stay on one line.
    bool flat = indent_ <= 0;
    if (!flat) {
      flat = true;
      for (const Value& e : items) flat = flat && !e.is_array() && !e.is_object();
    }
    out_ += '[';
    path_.push_back({nullptr, 0});
    for (std::size_t i = 0; i < items.size(); ++i) {
      path_.back().index = i;
      if (i > 0) out_ += flat && indent_ > 0 ? ", " : ",";
      if (!flat) newline();
      value(items[i]);
    }
    path_.pop_back();
    if (!flat) newline();
    out_ += ']';
  }

  void object(const Value& v) {
    enter();
    const auto& members = v.as_object();
    if (members.empty()) {
      out_ += "{}";
      return;
    }
    out_ += '{';
    path_.push_back({nullptr, 0});
    for (std::size_t i = 0; i < members.size(); ++i) {
      path_.back().key = &members[i].first;
      if (i > 0) out_ += ',';
      if (indent_ > 0) newline();
      string(members[i].first);
      out_ += indent_ > 0 ? ": " : ":";
      value(members[i].second);
    }
    path_.pop_back();
    if (indent_ > 0) newline();
    out_ += '}';
  }

  int indent_;
  std::string out_;
  std::vector<PathPart> path_;
};

}  // namespace detail

// Parses one JSON document of at most limits.max_values values; errors are
// "source:line:column: expected X, got Y".
inline Value parse(std::string_view text, const std::string& source_name, const Limits& limits = {}) {
  return detail::Parser(text, source_name, limits).parse_document();
}

// Reads and parses a file (at most limits.max_bytes); errors name the path.
inline Value parse_file(const std::string& path, const Limits& limits = {}) {
  const std::string text = read_text_file(path, limits.max_bytes);
  return parse(text, path, limits);
}

// JSON text without a trailing newline; indent <= 0 gives a single line. Throws for values that
// JSON cannot hold (non-finite numbers, invalid UTF-8, nesting deeper than max_depth).
inline std::string dump(const Value& v, int indent = 2) {
  detail::Writer w(indent);
  w.value(v);
  return w.take();
}

// dump() plus a final newline, written atomically.
inline void write_file(const std::string& path, const Value& v, int indent = 2) {
  write_file_atomic(path, dump(v, indent) + "\n");
}

}  // namespace pgnn::json
