#include <gtest/gtest.h>

#include <cmath>

#include "io_test_util.h"
#include "mrf3d/io/read_image.h"
#include "mrf3d/io/write_image.h"
#include "mrf3d/util/random.h"

using namespace mrf3d;
using namespace mrf3d::test;
namespace fs = std::filesystem;

namespace {
fs::path rgbd() { return shared_data() / "meshes" / "open3d_test_data" / "examples" / "test_data" / "RGBD"; }

float max_depth(const DepthImage& d) {
  float m = 0;
  for (std::size_t i = 0; i < d.size(); ++i) m = std::max(m, d.data()[i]);
  return m;
}
double valid_fraction(const DepthImage& d) {
  std::size_t n = 0;
  for (std::size_t i = 0; i < d.size(); ++i) n += d.data()[i] > 0;
  return static_cast<double>(n) / static_cast<double>(d.size());
}
}  // namespace

TEST(ImageIo, DepthPngRoundTripToTheMillimetre) {
  const fs::path dir = fresh_temp_dir("depth_round_trip");
  DepthImage d(37, 23);
  Rng rng(3);
  std::uniform_real_distribution<float> u(0.3f, 6.0f);
  for (int y = 0; y < d.height(); ++y)
    for (int x = 0; x < d.width(); ++x) d.at(x, y) = (x + y) % 7 == 0 ? 0.0f : u(rng);
  d.at(0, 1) = std::nanf("");  // invalid -> 0
  write_depth_image(dir / "d.png", d);
  const DepthImage r = read_depth_image(dir / "d.png");
  ASSERT_EQ(r.width(), 37);
  ASSERT_EQ(r.height(), 23);
  for (int y = 0; y < d.height(); ++y)
    for (int x = 0; x < d.width(); ++x) {
      const float want = std::isfinite(d.at(x, y)) ? d.at(x, y) : 0.0f;
      EXPECT_NEAR(r.at(x, y), want, 0.0005f) << x << "," << y;
      EXPECT_EQ(r.at(x, y) == 0.0f, want == 0.0f);
    }
  // A custom scale (TUM uses 5000 per metre), and the 16-bit limit.
  write_depth_image(dir / "t.png", d, 5000.0);
  EXPECT_NEAR(read_depth_image(dir / "t.png", 5000.0).at(3, 2), d.at(3, 2), 0.0001f);
  DepthImage far(2, 2, 1, 70.0f);
  EXPECT_THROW(write_depth_image(dir / "far.png", far), Error);
  EXPECT_FALSE(fs::exists(dir / "far.png"));  // atomic: nothing left behind
  fs::remove_all(dir);
}

TEST(ImageIo, ColorPngRoundTripExact) {
  const fs::path dir = fresh_temp_dir("color_round_trip");
  ColorImage c(41, 17, 3);
  Rng rng(5);
  for (std::size_t i = 0; i < c.size(); ++i) c.data()[i] = static_cast<std::uint8_t>(rng() & 0xff);
  write_color_image(dir / "c.png", c);
  const ColorImage r = read_color_image(dir / "c.png");
  ASSERT_EQ(r.width(), 41);
  ASSERT_EQ(r.height(), 17);
  ASSERT_EQ(r.channels(), 3);
  EXPECT_TRUE(std::equal(c.data(), c.data() + c.size(), r.data()));
  // Grey PNG becomes RGB with equal channels.
  ColorImage g(5, 4, 1);
  for (std::size_t i = 0; i < g.size(); ++i) g.data()[i] = static_cast<std::uint8_t>(i * 10);
  write_color_image(dir / "g.png", g);
  const ColorImage gr = read_color_image(dir / "g.png");
  ASSERT_EQ(gr.channels(), 3);
  EXPECT_EQ(gr.at(3, 2, 0), 130);
  EXPECT_EQ(gr.at(3, 2, 2), 130);
  fs::remove_all(dir);
}

TEST(ImageIo, RealDepthAndColourFrames) {
  if (!fs::is_directory(rgbd())) GTEST_SKIP() << "no shared data";
  // Redwood frames: 640x480 16-bit depth in millimetres, JPEG colour.
  const DepthImage d = read_depth_image(rgbd() / "depth" / "00000.png");
  EXPECT_EQ(d.width(), 640);
  EXPECT_EQ(d.height(), 480);
  EXPECT_GT(valid_fraction(d), 0.5);
  EXPECT_GT(max_depth(d), 1.0f);
  EXPECT_LT(max_depth(d), 10.0f);
  const ColorImage c = read_color_image(rgbd() / "color" / "00000.jpg");
  EXPECT_EQ(c.width(), 640);
  EXPECT_EQ(c.height(), 480);
  EXPECT_EQ(c.channels(), 3);
  // Living room: values up to ~2.7e3 mm (SOURCES.md).
  const fs::path lr = shared_data() / "rgbd" / "open3d_livingroom1_clean_micro";
  const DepthImage l = read_depth_image(lr / "depth" / "00000.png");
  EXPECT_EQ(l.width(), 640);
  EXPECT_GT(max_depth(l), 1.5f);
  EXPECT_LT(max_depth(l), 3.5f);
  EXPECT_EQ(read_color_image(lr / "image" / "00000.jpg").height(), 480);
  // Other formats: TUM (PNG), NYU (PGM / PPM), SUN (PNG + JPEG).
  const fs::path other = rgbd() / "other_formats";
  EXPECT_EQ(read_color_image(other / "TUM_color.png").width(), 640);
  EXPECT_GT(valid_fraction(read_depth_image(other / "TUM_depth.png", 5000.0)), 0.3);
  EXPECT_EQ(read_color_image(other / "NYU_color.ppm").width(), 640);
  const DepthImage nyu = read_depth_image(other / "NYU_depth.pgm");
  EXPECT_EQ(nyu.width(), 640);
  EXPECT_EQ(nyu.height(), 480);
  EXPECT_GT(valid_fraction(nyu), 0.5);
  EXPECT_EQ(read_color_image(other / "SUN_color.jpg").height(), 480);
  EXPECT_EQ(read_depth_image(other / "SUN_depth.png").height(), 480);
  // An 8-bit colour PNG is not a depth image, and the error says why.
  expect_input_error([&] { read_depth_image(other / "TUM_color.png"); }, {"TUM_color.png", "8-bit"});
  expect_input_error([&] { read_depth_image(rgbd() / "color" / "00000.jpg"); }, {"00000.jpg", "extension"});
}

TEST(ImageIo, MalformedImagesNameTheFile) {
  const fs::path dir = fresh_temp_dir("image_malformed");
  DepthImage d(16, 16, 1, 1.25f);
  write_depth_image(dir / "d.png", d);
  const std::string png = read_bytes(dir / "d.png");
  const fs::path cut = write_text(dir, "cut.png", png.substr(0, png.size() / 2));
  expect_input_error([&] { read_depth_image(cut); }, {cut.string(), "byte "});
  std::string flipped = png;
  flipped[40] = static_cast<char>(flipped[40] ^ 0x55);  // corrupt the compressed data (CRC / zlib)
  expect_input_error([&] { parse_depth_image(flipped, "png", "flip.png"); }, {"flip.png", "bad PNG"});
  expect_input_error([&] { parse_depth_image("not a png at all", "png", "junk.png"); }, {"junk.png", "not a PNG"});
  // A PNG header claiming 65535x65535 is refused before allocating gigabytes.
  std::string huge = png.substr(0, 33);
  for (int k : {16, 17, 20, 21}) huge[static_cast<std::size_t>(k)] = '\0';
  for (int k : {18, 19, 22, 23}) huge[static_cast<std::size_t>(k)] = '\xff';
  expect_input_error([&] { parse_depth_image(huge + png.substr(33), "png", "huge.png"); }, {"huge.png"});
  // PGM: truncated pixels, 8-bit data as depth.
  expect_input_error([&] { parse_depth_image("P5\n4 4\n65535\n" + std::string(10, '\1'), "pgm", "t.pgm"); },
                     {"t.pgm", "truncated"});
  expect_input_error([&] { parse_depth_image("P5\n# c\n2 2\n255\n" + std::string(4, '\1'), "pgm", "e.pgm"); },
                     {"e.pgm", "8-bit"});
  const fs::path jpg = write_text(dir, "bad.jpg", "\xff\xd8\xff\xe0 garbage");
  expect_input_error([&] { read_color_image(jpg); }, {jpg.string(), "JPEG"});
  fs::remove_all(dir);
}
