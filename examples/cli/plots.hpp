#pragma once
// Figures of the `pgnn` tool, through the demo's plotting path (examples/common/plot.hpp): one CSV
// and one gnuplot script per figure, and a PNG when gnuplot is installed; all written atomically.
#include <pgnn/types.hpp>

#include <string>
#include <vector>

#include "../common/plot.hpp"

namespace pgnn::cli {

struct PlotSeries {
  std::string column;  // y column (x is the first column)
  std::string title;
  std::string style = "lines";
};

// A one-panel figure given as named columns against columns[0].
struct Figure {
  std::string name, title, xlabel, ylabel;
  std::vector<std::string> columns;
  std::vector<VectorX<double>> data;  // one per column, equal lengths
  std::vector<PlotSeries> series;
  bool log_y = false;
};

// Writes DIR/NAME.csv, DIR/NAME.gp and, with gnuplot, DIR/NAME.png. Returns the files written.
inline std::vector<std::string> write_figure(const std::string& dir, const Figure& f) {
  plot::Figure fig{f.title, {}};
  plot::Panel& panel = fig.add_panel(f.title, f.xlabel, f.ylabel);
  panel.logy = f.log_y;
  const std::vector<double> x(f.data.front().data(), f.data.front().data() + f.data.front().size());
  for (const PlotSeries& s : f.series) {
    for (std::size_t c = 0; c < f.columns.size(); ++c) {
      if (f.columns[c] != s.column) continue;
      const VectorX<double>& y = f.data[c];
      panel.add(s.title, x, std::vector<double>(y.data(), y.data() + y.size()), s.style);
    }
  }
  const plot::Result r = plot::render(dir, f.name, fig);
  std::vector<std::string> files{r.csv, r.script};
  if (r.png) files.push_back(r.png_path);
  return files;
}

}  // namespace pgnn::cli
