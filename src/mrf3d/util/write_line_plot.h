#pragma once
// Line plots of measured results (precision–recall curves, error CDFs, accuracy against tree depth) as PNG or SVG,
// drawn with cairo: axes with ticks, one coloured polyline (optionally with markers) per series, a legend.
#include <filesystem>
#include <string>
#include <vector>

namespace mrf3d {

// One curve: points (x[i], y[i]) joined in order. Non-finite points break the line.
struct PlotSeries {
  std::string label;      // legend entry (empty: not listed)
  std::vector<double> x;  // abscissae
  std::vector<double> y;  // ordinates, same length as x
};

struct PlotOptions {
  std::string title;     // drawn above the plot (may be empty)
  std::string x_label;   // axis label under the x axis
  std::string y_label;   // axis label beside the y axis
  int width = 720;       // image width in pixels (PNG) or points (SVG), 200–8000
  int height = 480;      // image height, 150–8000
  double x_min = 0;      // x range; x_min == x_max: from the data
  double x_max = 0;      //
  double y_min = 0;      // y range; y_min == y_max: from the data
  double y_max = 0;      //
  bool markers = false;  // draw a dot at every point
};

// Writes the plot to `path`, atomically (temporary file, then rename); the format follows the extension, ".png"
// or ".svg" (case-insensitive).
// Inputs: series (at least one, each with x.size() == y.size()), options.
// Throws mrf3d::Error on another extension, mismatched lengths, no finite point at all, sizes out of range, or a
// failed write (naming the file).
void write_line_plot(const std::filesystem::path& path, const std::vector<PlotSeries>& series,
                     const PlotOptions& options = {});

}  // namespace mrf3d
