#include "mrf3d/util/write_line_plot.h"

#include <cairo-svg.h>
#include <cairo.h>

#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <limits>
#include <memory>

#include "mrf3d/util/atomic_write.h"
#include "mrf3d/util/error.h"

namespace mrf3d {

namespace {

// A colour-blind-safe palette (Okabe & Ito), cycled over series.
constexpr std::array<std::array<double, 3>, 8> kPalette{{{0.000, 0.447, 0.698},
                                                         {0.835, 0.369, 0.000},
                                                         {0.000, 0.620, 0.451},
                                                         {0.800, 0.475, 0.655},
                                                         {0.941, 0.894, 0.259},
                                                         {0.337, 0.706, 0.914},
                                                         {0.902, 0.624, 0.000},
                                                         {0.000, 0.000, 0.000}}};

// "Nice" tick step for a range: 1, 2 or 5 times a power of ten, giving about `target` ticks.
double tick_step(double span, int target) {
  const double raw = span / std::max(1, target);
  const double mag = std::pow(10.0, std::floor(std::log10(raw)));
  const double r = raw / mag;
  return (r < 1.5 ? 1 : r < 3.5 ? 2 : r < 7.5 ? 5 : 10) * mag;
}

std::string format_tick(double v, double step) {
  char buf[32];
  const int decimals = step >= 1 ? 0 : static_cast<int>(std::ceil(-std::log10(step) - 1e-9));
  std::snprintf(buf, sizeof buf, "%.*f", std::min(decimals, 6), std::abs(v) < step * 1e-6 ? 0.0 : v);
  return buf;
}

struct Range {
  double lo, hi;
};

// Range of the finite values, or the given one; widened when degenerate.
Range axis_range(const std::vector<PlotSeries>& series, bool x_axis, double lo, double hi) {
  if (lo != hi) return {std::min(lo, hi), std::max(lo, hi)};
  lo = std::numeric_limits<double>::infinity();
  hi = -lo;
  for (const auto& s : series)
    for (std::size_t i = 0; i < s.x.size(); ++i) {
      if (!std::isfinite(s.x[i]) || !std::isfinite(s.y[i])) continue;
      const double v = x_axis ? s.x[i] : s.y[i];
      lo = std::min(lo, v);
      hi = std::max(hi, v);
    }
  if (hi == lo) {
    const double pad = std::abs(lo) > 0 ? std::abs(lo) * 0.1 : 1.0;
    return {lo - pad, hi + pad};
  }
  return {lo, hi};
}

void draw(cairo_t* cr, const std::vector<PlotSeries>& series, const PlotOptions& o) {
  const double w = o.width, h = o.height;
  cairo_set_source_rgb(cr, 1, 1, 1);
  cairo_paint(cr);
  cairo_select_font_face(cr, "sans-serif", CAIRO_FONT_SLANT_NORMAL, CAIRO_FONT_WEIGHT_NORMAL);
  const double font = std::clamp(h / 40.0, 9.0, 16.0);
  cairo_set_font_size(cr, font);
  const double left = font * 5, right = font * 1.5, top = font * (o.title.empty() ? 1.5 : 3), bottom = font * 4;
  const double pw = w - left - right, ph = h - top - bottom;
  const Range xr = axis_range(series, true, o.x_min, o.x_max), yr = axis_range(series, false, o.y_min, o.y_max);
  auto px = [&](double x) { return left + (x - xr.lo) / (xr.hi - xr.lo) * pw; };
  auto py = [&](double y) { return top + ph - (y - yr.lo) / (yr.hi - yr.lo) * ph; };
  auto text = [&](const std::string& s, double x, double y, double ax, double ay, bool vertical = false) {
    cairo_text_extents_t e;
    cairo_text_extents(cr, s.c_str(), &e);
    cairo_save(cr);
    cairo_move_to(cr, x, y);
    if (vertical) cairo_rotate(cr, -M_PI / 2);
    cairo_rel_move_to(cr, -e.width * ax - e.x_bearing, e.height * ay);
    cairo_show_text(cr, s.c_str());
    cairo_restore(cr);
  };
  // Grid, ticks and labels.
  cairo_set_line_width(cr, 1);
  const double xs = tick_step(xr.hi - xr.lo, 8), ys = tick_step(yr.hi - yr.lo, 6);
  for (double t = std::ceil(xr.lo / xs) * xs; t <= xr.hi + xs * 1e-9; t += xs) {
    cairo_set_source_rgb(cr, 0.9, 0.9, 0.9);
    cairo_move_to(cr, px(t), top);
    cairo_line_to(cr, px(t), top + ph);
    cairo_stroke(cr);
    cairo_set_source_rgb(cr, 0, 0, 0);
    text(format_tick(t, xs), px(t), top + ph + font * 0.4, 0.5, 1.0);
  }
  for (double t = std::ceil(yr.lo / ys) * ys; t <= yr.hi + ys * 1e-9; t += ys) {
    cairo_set_source_rgb(cr, 0.9, 0.9, 0.9);
    cairo_move_to(cr, left, py(t));
    cairo_line_to(cr, left + pw, py(t));
    cairo_stroke(cr);
    cairo_set_source_rgb(cr, 0, 0, 0);
    text(format_tick(t, ys), left - font * 0.4, py(t), 1.0, 0.5);
  }
  cairo_set_source_rgb(cr, 0, 0, 0);
  cairo_rectangle(cr, left, top, pw, ph);
  cairo_stroke(cr);
  if (!o.title.empty()) text(o.title, w / 2, font * 0.8, 0.5, 1.0);
  if (!o.x_label.empty()) text(o.x_label, left + pw / 2, h - font * 1.2, 0.5, 0.0);
  if (!o.y_label.empty()) text(o.y_label, font * 1.2, top + ph / 2, 0.5, 0.0, true);
  // Curves, clipped to the plot area.
  cairo_save(cr);
  cairo_rectangle(cr, left, top, pw, ph);
  cairo_clip(cr);
  cairo_set_line_width(cr, 2);
  cairo_set_line_join(cr, CAIRO_LINE_JOIN_ROUND);
  for (std::size_t s = 0; s < series.size(); ++s) {
    const auto& c = kPalette[s % kPalette.size()];
    cairo_set_source_rgb(cr, c[0], c[1], c[2]);
    bool pen_down = false;
    for (std::size_t i = 0; i < series[s].x.size(); ++i) {
      const double x = series[s].x[i], y = series[s].y[i];
      if (!std::isfinite(x) || !std::isfinite(y)) {
        pen_down = false;
        continue;
      }
      if (pen_down)
        cairo_line_to(cr, px(x), py(y));
      else
        cairo_move_to(cr, px(x), py(y));
      pen_down = true;
    }
    cairo_stroke(cr);
    if (o.markers)
      for (std::size_t i = 0; i < series[s].x.size(); ++i) {
        const double x = series[s].x[i], y = series[s].y[i];
        if (!std::isfinite(x) || !std::isfinite(y)) continue;
        cairo_new_sub_path(cr);
        cairo_arc(cr, px(x), py(y), 3, 0, 2 * M_PI);
        cairo_fill(cr);
      }
  }
  cairo_restore(cr);
  // Legend, top right inside the plot.
  double ly = top + font;
  for (std::size_t s = 0; s < series.size(); ++s) {
    if (series[s].label.empty()) continue;
    cairo_text_extents_t e;
    cairo_text_extents(cr, series[s].label.c_str(), &e);
    const double lx = left + pw - font - e.width - font * 2.5;
    const auto& c = kPalette[s % kPalette.size()];
    cairo_set_source_rgb(cr, c[0], c[1], c[2]);
    cairo_set_line_width(cr, 2);
    cairo_move_to(cr, lx, ly);
    cairo_line_to(cr, lx + font * 2, ly);
    cairo_stroke(cr);
    cairo_set_source_rgb(cr, 0, 0, 0);
    text(series[s].label, lx + font * 2.5, ly, 0.0, 0.5);
    ly += font * 1.5;
  }
}

std::string lower_extension(const std::filesystem::path& path) {
  std::string ext = path.extension().string();
  for (char& ch : ext) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
  return ext;
}

void check_status(cairo_status_t status, const std::filesystem::path& path) {
  if (status != CAIRO_STATUS_SUCCESS)
    throw Error("cannot write plot " + path.string() + ": " + cairo_status_to_string(status));
}

}  // namespace

void write_line_plot(const std::filesystem::path& path, const std::vector<PlotSeries>& series,
                     const PlotOptions& options) {
  const std::string ext = lower_extension(path);
  if (ext != ".png" && ext != ".svg")
    throw Error("plot " + path.string() + ": unknown format '" + ext + "' (use .png or .svg)");
  if (series.empty()) throw Error("plot " + path.string() + ": no series");
  if (options.width < 200 || options.width > 8000 || options.height < 150 || options.height > 8000)
    throw Error("plot " + path.string() + ": size " + std::to_string(options.width) + "x" +
                std::to_string(options.height) + " out of range 200-8000 x 150-8000");
  bool any = false;
  for (const auto& s : series) {
    if (s.x.size() != s.y.size())
      throw Error("plot " + path.string() + ": series '" + s.label + "' has " + std::to_string(s.x.size()) +
                  " x values and " + std::to_string(s.y.size()) + " y values");
    for (std::size_t i = 0; i < s.x.size(); ++i) any = any || (std::isfinite(s.x[i]) && std::isfinite(s.y[i]));
  }
  if (!any) throw Error("plot " + path.string() + ": no finite point to draw");
  write_file_atomically(path, [&](const std::filesystem::path& tmp) {
    cairo_surface_t* surface = ext == ".png"
                                   ? cairo_image_surface_create(CAIRO_FORMAT_ARGB32, options.width, options.height)
                                   : cairo_svg_surface_create(tmp.c_str(), options.width, options.height);
    std::unique_ptr<cairo_surface_t, decltype(&cairo_surface_destroy)> s(surface, cairo_surface_destroy);
    check_status(cairo_surface_status(surface), path);
    {
      std::unique_ptr<cairo_t, decltype(&cairo_destroy)> cr(cairo_create(surface), cairo_destroy);
      draw(cr.get(), series, options);
      check_status(cairo_status(cr.get()), path);
    }
    if (ext == ".png") {
      check_status(cairo_surface_write_to_png(surface, tmp.c_str()), path);
    } else {
      cairo_surface_finish(surface);
      check_status(cairo_surface_status(surface), path);
    }
  });
}

}  // namespace mrf3d
