#pragma once
// Figures for the pgnn examples and the pgnn command-line tool: every figure is written as a CSV
// (the data behind it) and a gnuplot script, and rendered to PNG when gnuplot is on PATH.
//
//   plot::Figure fig{"Tracking error", {}};
//   plot::Panel& p = fig.add_panel("Evaluation trajectory", "time [s]", "e [deg]");
//   p.add("feedback only", t, e_fb);
//   const plot::Result r = plot::render("out", "tracking_error", fig);  // out/tracking_error.{csv,gp,png}
//
// CSV layout: one pair of columns "<panel>: <label> x", "<panel>: <label> y" per series; shorter
// series are padded with NaN (gnuplot and pandas read it as missing). Files are written atomically.
// Without gnuplot the CSV and the script are still written and Result::message holds a one-line
// hint.
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include <pgnn/io/atomic_file.hpp>

namespace pgnn::plot {

struct Series {
  std::string label;
  std::vector<double> x, y;
  std::string style = "lines";  // gnuplot style: lines, points, linespoints, steps, ...
  int line_width = 1;
  int color = 0;  // gnuplot line type (1, 2, ...) to keep a series' colour across panels; 0: next
};

struct Panel {
  std::string title, xlabel, ylabel;
  std::vector<Series> series;
  bool logy = false;
  std::vector<std::pair<std::string, double>> hlines;  // labelled horizontal reference lines

  Series& add(std::string label, std::vector<double> x, std::vector<double> y, std::string style = "lines") {
    series.push_back(Series{std::move(label), std::move(x), std::move(y), std::move(style), 1, 0});
    return series.back();
  }
};

struct Figure {
  std::string title;
  std::vector<Panel> panels;
  int width = 1200;        // pixels
  int panel_height = 380;  // pixels per panel

  Panel& add_panel(std::string t, std::string xl, std::string yl) {
    panels.push_back(Panel{std::move(t), std::move(xl), std::move(yl), {}, false, {}});
    return panels.back();
  }
};

struct Result {
  bool png = false;
  std::string csv, script, png_path;
  std::string message;  // why no PNG, if none
};

inline const char* missing_hint() { return "install gnuplot-nox to get the PNG figures"; }

// Is an executable `name` on PATH?
inline bool on_path(const std::string& name) {
  const char* path = std::getenv("PATH");
  if (!path) return false;
  std::string p(path);
  std::size_t a = 0;
  while (a <= p.size()) {
    std::size_t b = p.find(':', a);
    if (b == std::string::npos) b = p.size();
    const std::string dir = b > a ? p.substr(a, b - a) : std::string(".");
    const std::string full = dir + "/" + name;
    if (FILE* f = std::fopen(full.c_str(), "rb")) {
      std::fclose(f);
      return true;
    }
    a = b + 1;
  }
  return false;
}

inline bool gnuplot_available() { return on_path("gnuplot"); }

namespace detail {

inline std::string csv_field(const std::string& s) {
  if (s.find_first_of(",\"\n") == std::string::npos) return s;
  std::string o = "\"";
  for (char c : s) o += c == '"' ? std::string("\"\"") : std::string(1, c);
  return o + "\"";
}

// gnuplot string in single quotes ('' is a literal quote inside).
inline std::string gp_string(const std::string& s) {
  std::string o = "'";
  for (char c : s) o += c == '\'' ? std::string("''") : std::string(1, c);
  return o + "'";
}

inline std::string number(double v) {
  if (!std::isfinite(v)) return "NaN";
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.9g", v);
  return buf;
}

inline std::string basename_of(const std::string& path) {
  const std::size_t s = path.find_last_of('/');
  return s == std::string::npos ? path : path.substr(s + 1);
}

inline std::string shell_quote(const std::string& s) {
  std::string o = "'";
  for (char c : s) o += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return o + "'";
}

}  // namespace detail

inline std::string to_csv(const Figure& fig) {
  std::ostringstream os;
  std::size_t rows = 0;
  bool first = true;
  for (const Panel& p : fig.panels)
    for (const Series& s : p.series) {
      const std::string name = (p.title.empty() ? std::string() : p.title + ": ") + s.label;
      os << (first ? "" : ",") << detail::csv_field(name + " x") << "," << detail::csv_field(name + " y");
      first = false;
      rows = std::max(rows, std::max(s.x.size(), s.y.size()));
    }
  os << "\n";
  for (std::size_t r = 0; r < rows; ++r) {
    first = true;
    for (const Panel& p : fig.panels)
      for (const Series& s : p.series) {
        os << (first ? "" : ",") << detail::number(r < s.x.size() ? s.x[r] : NAN) << ","
           << detail::number(r < s.y.size() ? s.y[r] : NAN);
        first = false;
      }
    os << "\n";
  }
  return os.str();
}

// The gnuplot script that renders `csv_name` (relative to the script's directory) to `png_name`.
inline std::string to_gnuplot(const Figure& fig, const std::string& csv_name, const std::string& png_name, bool cairo = true) {
  std::ostringstream os;
  const int h = fig.panel_height * int(std::max<std::size_t>(1, fig.panels.size()));
  os << "# Generated by pgnn; run from this directory: gnuplot "
     << "<this file>\n";
  if (cairo) os << "set terminal pngcairo size " << fig.width << "," << h << " enhanced font 'Sans,10'\n";
  else os << "set terminal png size " << fig.width << "," << h << "\n";
  os << "set output " << detail::gp_string(png_name) << "\n"
     << "set datafile separator ','\n"
     << "set datafile missing 'NaN'\n"
     << "set key outside top center horizontal box\n"
     << "set grid\n"
     << "set lmargin 12\nset rmargin 4\n";
  os << "set multiplot layout " << std::max<std::size_t>(1, fig.panels.size()) << ",1 title " << detail::gp_string(fig.title)
     << " font ',12'\n";
  int col = 1;
  for (const Panel& p : fig.panels) {
    os << "set title " << detail::gp_string(p.title) << "\n"
       << "set xlabel " << detail::gp_string(p.xlabel) << "\n"
       << "set ylabel " << detail::gp_string(p.ylabel) << "\n"
       << (p.logy ? "set logscale y\n" : "unset logscale y\n");
    int n = 0;
    os << "plot ";
    for (const Series& s : p.series) {
      os << (n ? ", \\\n     " : "") << detail::gp_string(csv_name) << " skip 1 using " << col << ":" << col + 1 << " with "
         << s.style << " lw " << s.line_width;
      if (s.color > 0) os << " lt " << s.color;
      os << " title " << detail::gp_string(s.label);
      col += 2;
      ++n;
    }
    for (const auto& hl : p.hlines) {
      os << (n ? ", \\\n     " : "") << detail::number(hl.second) << " with lines dt 2 lw 2 title "
         << detail::gp_string(hl.first);
      ++n;
    }
    if (n == 0) os << "NaN notitle";
    os << "\n";
  }
  os << "unset multiplot\n";
  return os.str();
}

// Writes dir/name.csv and dir/name.gp and, if gnuplot is on PATH, runs it to make dir/name.png.
inline Result render(const std::string& dir, const std::string& name, const Figure& fig) {
  Result r;
  make_directories(dir);
  const std::string base = (dir.empty() ? std::string() : dir + "/") + name;
  r.csv = base + ".csv";
  r.script = base + ".gp";
  r.png_path = base + ".png";
  write_file_atomic(r.csv, to_csv(fig));
  if (!gnuplot_available()) {
    write_file_atomic(r.script, to_gnuplot(fig, name + ".csv", name + ".png"));
    r.message = missing_hint();
    return r;
  }
  // pngcairo if this gnuplot has it, else the plain png terminal.
  static const bool cairo = std::system("gnuplot -e \"set terminal pngcairo\" >/dev/null 2>&1") == 0;
  write_file_atomic(r.script, to_gnuplot(fig, name + ".csv", name + ".png", cairo));
  // Render to a temporary name in the same directory, then rename: never a partial PNG.
  const std::string tmp_png = name + ".png.tmp";
  const std::string tmp_gp = base + ".gp.tmp";
  write_file_atomic(tmp_gp, to_gnuplot(fig, name + ".csv", tmp_png, cairo));
  const std::string cmd = "cd " + detail::shell_quote(dir.empty() ? std::string(".") : dir) + " && gnuplot " +
                          detail::shell_quote(detail::basename_of(tmp_gp)) + " >/dev/null 2>&1";
  const int rc = std::system(cmd.c_str());
  std::remove(tmp_gp.c_str());
  const std::string tmp_full = (dir.empty() ? std::string() : dir + "/") + tmp_png;
  if (rc != 0 || std::rename(tmp_full.c_str(), r.png_path.c_str()) != 0) {
    std::remove(tmp_full.c_str());
    r.message = "gnuplot failed on " + r.script;
    return r;
  }
  r.png = true;
  return r;
}

}  // namespace pgnn::plot
