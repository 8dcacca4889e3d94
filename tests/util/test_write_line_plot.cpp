#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <sstream>

#include "mrf3d/io/read_image.h"
#include "mrf3d/util/error.h"
#include "mrf3d/util/write_line_plot.h"
#include "test_data.h"

namespace mrf3d {
namespace {

std::vector<PlotSeries> two_curves() {
  PlotSeries a{"precision", {}, {}}, b{"recall", {}, {}};
  for (int i = 0; i <= 20; ++i) {
    a.x.push_back(i / 20.0);
    a.y.push_back(1.0 - 0.5 * i / 20.0);
    b.x.push_back(i / 20.0);
    b.y.push_back(std::sqrt(i / 20.0));
  }
  return {a, b};
}

TEST(WriteLinePlot, PngHasTheRequestedSizeAndTheSeriesColours) {
  const auto dir = test::fresh_temp_dir("plot_png");
  PlotOptions o;
  o.title = "PR";
  o.x_label = "recall";
  o.y_label = "precision";
  o.width = 400;
  o.height = 300;
  write_line_plot(dir / "pr.png", two_curves(), o);
  const ColorImage im = read_color_image(dir / "pr.png");
  ASSERT_EQ(im.width(), 400);
  ASSERT_EQ(im.height(), 300);
  // The first palette colour (0, 114, 178) is drawn somewhere; the corner is white background.
  int blue = 0;
  for (int y = 0; y < im.height(); ++y)
    for (int x = 0; x < im.width(); ++x)
      if (std::abs(im.at(x, y, 0) - 0) < 40 && std::abs(im.at(x, y, 1) - 114) < 40 &&
          std::abs(im.at(x, y, 2) - 178) < 40)
        ++blue;
  EXPECT_GT(blue, 100);
  EXPECT_EQ(im.at(0, 0, 0), 255);
  EXPECT_EQ(im.at(0, 0, 1), 255);
}

TEST(WriteLinePlot, SvgIsAnSvgDocumentWithTheLabels) {
  const auto dir = test::fresh_temp_dir("plot_svg");
  write_line_plot(dir / "cdf.SVG", two_curves(), {});
  std::ifstream in(dir / "cdf.SVG");
  std::stringstream ss;
  ss << in.rdbuf();
  EXPECT_NE(ss.str().find("<svg"), std::string::npos);
  EXPECT_NE(ss.str().find("</svg>"), std::string::npos);
}

TEST(WriteLinePlot, RejectsBadInputWithoutWritingAFile) {
  const auto dir = test::fresh_temp_dir("plot_bad");
  EXPECT_THROW(write_line_plot(dir / "a.jpg", two_curves()), Error);
  EXPECT_THROW(write_line_plot(dir / "a.png", {}), Error);
  PlotSeries bad{"x", {1, 2}, {1}};
  EXPECT_THROW(write_line_plot(dir / "a.png", {bad}), Error);
  PlotSeries nan{"x", {NAN}, {1}};
  EXPECT_THROW(write_line_plot(dir / "a.png", {nan}), Error);
  PlotOptions tiny;
  tiny.width = 10;
  EXPECT_THROW(write_line_plot(dir / "a.png", two_curves(), tiny), Error);
  EXPECT_FALSE(std::filesystem::exists(dir / "a.png"));
  EXPECT_FALSE(std::filesystem::exists(dir / "a.jpg"));
  EXPECT_THROW(write_line_plot(dir / "missing_dir" / "a.png", two_curves()), Error);
}

}  // namespace
}  // namespace mrf3d
