#pragma once
// Command-line parsing for the `pgnn` tool: every option is registered with its target, its
// metavariable, its help text and its validation, so `--help` documents everything and every bad
// value is a UsageError that names the option, what was expected and what was given.
//
//   ArgParser p("pgnn fit", "Fits a feedforward to a CSV log.");
//   p.section("Training");
//   p.add_double("--lambda", "L", &lambda, "OP weight", 0.0, kInf);   // [lo, hi]
//   p.add_choice("--method", &method, {"physical", "pgnn-ls", "pgnn-op"}, "what to fit");
//   if (!p.parse(argc, argv, 2)) return 0;   // --help was printed
//   if (p.given("--lambda")) ...
// Options are `--name VALUE` or `--name=VALUE`; an option may be given once, except a list
// (add_list): it may be repeated, and each value may be a comma list.
#include <pgnn/error.hpp>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <functional>
#include <limits>
#include <set>
#include <string>
#include <string_view>
#include <system_error>
#include <vector>

namespace pgnn::cli {

// A command-line mistake: main prints it with the usage line and exits with code 2.
class UsageError : public Error {
public:
  explicit UsageError(const std::string& what) : Error(what) {}
};

inline constexpr double kInf = std::numeric_limits<double>::infinity();

inline std::string format_number(double x) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.10g", x);
  return buf;
}

inline std::string quote_arg(std::string_view s) {
  std::string out = "'";
  for (std::size_t i = 0; i < s.size() && i < 60; ++i) {
    const auto c = static_cast<unsigned char>(s[i]);
    out += (c >= 0x20 && c < 0x7f) ? static_cast<char>(c) : '?';
  }
  return out + (s.size() > 60 ? "...'" : "'");
}

// Strict number parsing: the whole text must be a finite number.
inline bool parse_double(std::string_view s, double& out) {
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  if (s.empty()) return false;
  const auto r = std::from_chars(s.data(), s.data() + s.size(), out);
  return r.ec == std::errc() && r.ptr == s.data() + s.size() && std::isfinite(out);
}
inline bool parse_long(std::string_view s, long long& out) {
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  if (s.empty()) return false;
  const auto r = std::from_chars(s.data(), s.data() + s.size(), out);
  return r.ec == std::errc() && r.ptr == s.data() + s.size();
}

inline std::vector<std::string> split_list(const std::string& s, char sep = ',') {
  std::vector<std::string> out;
  std::size_t pos = 0;
  for (;;) {
    const std::size_t end = s.find(sep, pos);
    out.push_back(s.substr(pos, end == std::string::npos ? std::string::npos : end - pos));
    if (end == std::string::npos) return out;
    pos = end + 1;
  }
}

class ArgParser {
public:
  using Setter = std::function<void(const std::string& value)>;

  ArgParser(std::string command, std::string summary) : command_(std::move(command)), summary_(std::move(summary)) {}

  const std::string& command() const { return command_; }
  void section(const std::string& title) { items_.push_back(Item{true, title, "", "", {}, false, false}); }
  void note(const std::string& text) { notes_.push_back(text); }

  // The generic form: setter gets the raw text and throws UsageError via bad() on a bad value.
  void add(const std::string& name, const std::string& metavar, const std::string& help, Setter setter) {
    items_.push_back(Item{false, name, metavar, help, std::move(setter), metavar.empty(), false});
  }
  // A repeatable option: every value (or comma-separated item) is appended to target. If `name`
  // is already registered (e.g. by a shared option group) it is turned into this list in place.
  void add_list(const std::string& name, const std::string& metavar, std::vector<std::string>* target, const std::string& help) {
    Setter set = [this, name, metavar, target](const std::string& v) {
      for (const std::string& item : split_list(v)) {
        if (item.empty()) bad(name, "expected " + metavar + " (repeat the option or separate with commas), got " + quote_arg(v));
        target->push_back(item);
      }
    };
    for (Item& it : items_)
      if (!it.is_section && it.name == name) {
        it = Item{false, name, metavar, help, std::move(set), false, true};
        return;
      }
    items_.push_back(Item{false, name, metavar, help, std::move(set), false, true});
  }
  void add_flag(const std::string& name, bool* target, const std::string& help) {
    add(name, "", help, [target](const std::string&) { *target = true; });
  }
  void add_string(const std::string& name, const std::string& metavar, std::string* target, const std::string& help) {
    add(name, metavar, with_default(help, target->empty() ? std::string() : *target),
        [this, name, metavar, target](const std::string& v) {
          if (v.empty()) bad(name, "expected " + metavar + ", got an empty value");
          *target = v;
        });
  }
  // A finite number in [lo, hi] (open at lo when lo_open).
  void add_double(const std::string& name, const std::string& metavar, double* target, const std::string& help, double lo,
                  double hi, bool lo_open = false, bool show_default = true) {
    add(name, metavar, show_default ? with_default(help, format_number(*target)) : help,
        [this, name, target, lo, hi, lo_open](const std::string& v) {
          double x = 0;
          const std::string range = range_text(lo, hi, lo_open);
          if (!parse_double(v, x)) bad(name, "expected a finite number" + range + ", got " + quote_arg(v));
          if ((lo_open ? !(x > lo) : !(x >= lo)) || !(x <= hi)) bad(name, "expected a number" + range + ", got " + quote_arg(v));
          *target = x;
        });
  }
  template <class Int>
  void add_int(const std::string& name, const std::string& metavar, Int* target, const std::string& help, long long lo,
               long long hi, bool show_default = true) {
    add(name, metavar, show_default ? with_default(help, std::to_string(*target)) : help,
        [this, name, target, lo, hi](const std::string& v) {
          long long x = 0;
          const std::string range = " in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]";
          if (!parse_long(v, x)) bad(name, "expected an integer" + range + ", got " + quote_arg(v));
          if (x < lo || x > hi) bad(name, "expected an integer" + range + ", got " + quote_arg(v));
          *target = static_cast<Int>(x);
        });
  }
  void add_choice(const std::string& name, std::string* target, const std::vector<std::string>& choices,
                  const std::string& help) {
    std::string list;
    for (const auto& c : choices) list += (list.empty() ? "" : "|") + c;
    add(name, list, with_default(help, *target), [this, name, target, choices, list](const std::string& v) {
      for (const auto& c : choices)
        if (v == c) {
          *target = v;
          return;
        }
      bad(name, "expected one of " + list + ", got " + quote_arg(v));
    });
  }

  [[noreturn]] void bad(const std::string& name, const std::string& what) const {
    throw UsageError(command_ + ": " + name + ": " + what);
  }
  [[noreturn]] void fail(const std::string& what) const { throw UsageError(command_ + ": " + what); }

  // Parses argv[first..argc); false if --help was given (the help is printed to stdout).
  bool parse(int argc, char** argv, int first) {
    for (int i = first; i < argc; ++i) {
      const std::string arg = argv[i];
      if (arg == "--help" || arg == "-h") {
        std::fputs(help().c_str(), stdout);
        return false;
      }
    }
    for (int i = first; i < argc; ++i) {
      std::string arg = argv[i];
      if (arg.size() < 3 || arg.compare(0, 2, "--") != 0) {
        fail("unexpected argument " + quote_arg(arg) + " (options start with --; see " + command_ + " --help)");
      }
      std::string value;
      bool has_value = false;
      const std::size_t eq = arg.find('=');
      if (eq != std::string::npos) {
        value = arg.substr(eq + 1);
        arg = arg.substr(0, eq);
        has_value = true;
      }
      const Item* item = find(arg);
      if (item == nullptr) fail("unknown option " + quote_arg(arg) + suggestion(arg) + " (see " + command_ + " --help)");
      if (given_.count(arg) && !item->repeatable) bad(arg, "given more than once");
      if (item->is_flag) {
        if (has_value) bad(arg, "is a flag and takes no value, got " + quote_arg(value));
      } else if (!has_value) {
        if (i + 1 >= argc) bad(arg, "missing value (expected " + item->metavar + ")");
        const std::string next = argv[i + 1];
        if (next.size() >= 2 && next.compare(0, 2, "--") == 0)
          bad(arg, "missing value (expected " + item->metavar + ", got the option " + quote_arg(next) + ")");
        value = next;
        ++i;
      }
      given_.insert(arg);
      item->setter(value);
    }
    return true;
  }

  bool given(const std::string& name) const { return given_.count(name) > 0; }

  std::string usage_line() const { return "usage: " + command_ + " [options]  (" + command_ + " --help for all options)\n"; }

  std::string help() const {
    std::string out = "usage: " + command_ + " [options]\n\n" + summary_ + "\n";
    for (const Item& it : items_) {
      if (it.is_section) {
        out += "\n" + it.name + ":\n";
        continue;
      }
      std::string head = "  " + it.name + (it.metavar.empty() ? "" : " " + it.metavar);
      if (head.size() < 30) head.append(30 - head.size(), ' ');
      else head += "\n" + std::string(30, ' ');
      out += head + wrap(it.help, 30) + "\n";
    }
    out += "\n  --help                      this text\n";
    for (const auto& n : notes_) out += "\n" + n + "\n";
    return out;
  }

private:
  struct Item {
    bool is_section;
    std::string name, metavar, help;
    Setter setter;
    bool is_flag;
    bool repeatable;
  };

  static std::string with_default(const std::string& help, const std::string& def) {
    return def.empty() ? help : help + " (default: " + def + ")";
  }
  static std::string range_text(double lo, double hi, bool lo_open) {
    std::string s;
    if (std::isfinite(lo)) s += std::string(lo_open ? " > " : " >= ") + format_number(lo);
    if (std::isfinite(hi)) s += (s.empty() ? " <= " : " and <= ") + format_number(hi);
    return s;
  }
  static std::string wrap(const std::string& text, std::size_t indent) {
    const std::size_t width = 100;
    std::string out, line;
    std::size_t pos = 0;
    while (pos <= text.size()) {
      std::size_t end = text.find(' ', pos);
      if (end == std::string::npos) end = text.size();
      const std::string word = text.substr(pos, end - pos);
      if (!line.empty() && indent + line.size() + 1 + word.size() > width) {
        out += line + "\n" + std::string(indent, ' ');
        line.clear();
      }
      line += (line.empty() ? "" : " ") + word;
      pos = end + 1;
    }
    return out + line;
  }
  const Item* find(const std::string& name) const {
    for (const Item& it : items_)
      if (!it.is_section && it.name == name) return &it;
    return nullptr;
  }
  std::string suggestion(const std::string& name) const {
    // The closest registered option by edit distance, when it is close.
    std::size_t best = 4;
    std::string pick;
    for (const Item& it : items_) {
      if (it.is_section) continue;
      const std::string& b = it.name;
      std::vector<std::size_t> prev(b.size() + 1), cur(b.size() + 1);
      for (std::size_t j = 0; j <= b.size(); ++j) prev[j] = j;
      for (std::size_t i = 1; i <= name.size(); ++i) {
        cur[0] = i;
        for (std::size_t j = 1; j <= b.size(); ++j)
          cur[j] = std::min({prev[j] + 1, cur[j - 1] + 1, prev[j - 1] + (name[i - 1] == b[j - 1] ? 0 : 1)});
        prev.swap(cur);
      }
      if (prev[b.size()] < best) {
        best = prev[b.size()];
        pick = b;
      }
    }
    return pick.empty() ? "" : " (did you mean " + pick + "?)";
  }

  std::string command_, summary_;
  std::vector<Item> items_;
  std::vector<std::string> notes_;
  std::set<std::string> given_;
};

}  // namespace pgnn::cli
