// Kinect noise model: sample statistics of the axial noise, the disparity grid, dropout rules, IR shadow width,
// lateral edge noise and seed determinism.
#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <numbers>
#include <set>

#include "mrf3d/sensor/kinect_noise_model.h"
#include "mrf3d/sensor/raycasting_scene.h"
#include "mrf3d/util/error.h"

using namespace mrf3d;

namespace {

// Rendered plane through (0, 0, z) with the normal tilted by `tilt_deg` about the camera's y axis.
DepthRender render_plane(const PinholeCameraIntrinsic& in, double z, double tilt_deg = 0) {
  const double a = tilt_deg * std::numbers::pi / 180;
  const Eigen::Vector3d n(std::sin(a), 0, -std::cos(a));
  const Eigen::Vector3d e1 = Eigen::Vector3d::UnitY(), e2 = n.cross(e1).normalized();
  const Eigen::Vector3d p0(0, 0, z);
  const double h = 40 * z;
  Points3f v(4, 3);
  v.row(0) = (p0 - h * e1 - h * e2).cast<float>().transpose();
  v.row(1) = (p0 + h * e1 - h * e2).cast<float>().transpose();
  v.row(2) = (p0 + h * e1 + h * e2).cast<float>().transpose();
  v.row(3) = (p0 - h * e1 + h * e2).cast<float>().transpose();
  Triangles3i f(2, 3);
  f << 0, 1, 2, 0, 2, 3;
  return RaycastingScene(TriangleMesh(v, f)).render(in, Eigen::Matrix4d::Identity());
}

// Synthetic frontal render: depth z_back everywhere except columns [x0, x1), which are at z_front.
DepthRender step_render(const PinholeCameraIntrinsic& in, float z_back, float z_front, int x0, int x1) {
  DepthRender r;
  r.intrinsic = in;
  r.depth = DepthImage(in.width(), in.height(), 1, z_back);
  r.normals = Image<float>(in.width(), in.height(), 3, 0.0f);
  r.triangle_id = Image<std::int32_t>(in.width(), in.height(), 1, 0);
  for (int y = 0; y < in.height(); ++y)
    for (int x = 0; x < in.width(); ++x) {
      r.normals.at(x, y, 2) = -1;
      if (x >= x0 && x < x1) r.depth.at(x, y) = z_front;
    }
  return r;
}

KinectNoiseOptions only(bool axial, bool lateral, bool quantize, bool dropout, bool shadow = false) {
  KinectNoiseOptions o;
  o.axial = axial;
  o.lateral = lateral;
  o.quantize = quantize;
  o.dropout = dropout;
  o.ir_shadow = shadow;
  return o;
}

bool same_image(const DepthImage& a, const DepthImage& b) {
  if (a.size() != b.size()) return false;
  for (std::size_t i = 0; i < a.size(); ++i)
    if (a.data()[i] != b.data()[i]) return false;
  return true;
}

}  // namespace

TEST(KinectNoise, AxialSigmaFormula) {
  EXPECT_NEAR(kinect_axial_sigma(0.4, 0), 0.0012, 1e-12);
  EXPECT_NEAR(kinect_axial_sigma(1.0, 0), 0.0012 + 0.0019 * 0.36, 1e-12);
  EXPECT_NEAR(kinect_axial_sigma(3.0, 0), 0.0012 + 0.0019 * 2.6 * 2.6, 1e-12);
  // θ = π/4: θ²/(π/2 − θ)² = 1, so the angular term is 0.0001/√z.
  EXPECT_NEAR(kinect_axial_sigma(4.0, std::numbers::pi / 4), 0.0012 + 0.0019 * 3.6 * 3.6 + 0.0001 / 2, 1e-12);
  EXPECT_GT(kinect_axial_sigma(1.0, 1.3), kinect_axial_sigma(1.0, 1.0));
  EXPECT_TRUE(std::isfinite(kinect_axial_sigma(1.0, std::numbers::pi / 2)));
  EXPECT_THROW(kinect_axial_sigma(0.0, 0), InputError);
  EXPECT_THROW(kinect_axial_sigma(std::nan(""), 0), InputError);
}

// Sample std of (noisy − true) over the central pixels (rays within ~11° of the axis, where the angular term is
// < 0.3 % of σ) equals σ_z(z, 0) within 5 %, and the mean is zero.
TEST(KinectNoise, AxialStatisticsMatchModel) {
  const PinholeCameraIntrinsic in;
  for (double z : {1.0, 3.0}) {
    const DepthRender r = render_plane(in, z);
    Rng rng(42);
    const DepthImage noisy = apply_kinect_noise(r, in, only(true, false, false, false), rng);
    double sum = 0, sum2 = 0;
    int n = 0;
    for (int y = 140; y < 340; ++y)
      for (int x = 220; x < 420; ++x) {
        ASSERT_GT(noisy.at(x, y), 0.0f);
        const double e = noisy.at(x, y) - r.depth.at(x, y);
        sum += e;
        sum2 += e * e;
        ++n;
      }
    const double mean = sum / n, sd = std::sqrt(sum2 / n - mean * mean);
    const double sigma = kinect_axial_sigma(z, 0);
    EXPECT_NEAR(sd / sigma, 1.0, 0.05) << "z = " << z;
    EXPECT_LT(std::abs(mean), 5 * sigma / std::sqrt(n)) << "z = " << z;
  }
}

TEST(KinectNoise, QuantisedDepthsLieOnTheDisparityGrid) {
  const PinholeCameraIntrinsic in;
  const KinectNoiseOptions defaults;
  const double scale = defaults.disparity_focal_px * defaults.baseline_m * defaults.subpixel;  // 1/c1, c0 = 0
  for (double z : {1.0, 3.0}) {
    const DepthRender r = render_plane(in, z);
    Rng rng(7);
    const DepthImage noisy = apply_kinect_noise(r, in, only(true, false, true, false), rng);
    std::set<long> levels;
    for (std::size_t i = 0; i < noisy.size(); ++i) {
      const float v = noisy.data()[i];
      ASSERT_GT(v, 0.0f);
      const double k = scale / v;  // z = 1 / (c1 k + c0)
      ASSERT_NEAR(k, std::round(k), 1e-3) << v;
      levels.insert(std::lround(k));
    }
    // Noise spreads the plane over several grid levels, but far fewer than the number of pixels.
    EXPECT_GE(levels.size(), 3u) << "z = " << z;
    EXPECT_LE(levels.size(), 40u) << "z = " << z;
  }
  // Without axial noise the depth snaps to the nearest disparity step: z = 1.234 → k = round(348/1.234) = 282.
  const DepthRender r = render_plane(in, 1.234);
  Rng rng(1);
  const DepthImage q = apply_kinect_noise(r, in, only(false, false, true, false), rng);
  EXPECT_FLOAT_EQ(q.at(320, 240), static_cast<float>(scale / std::round(scale / r.depth.at(320, 240))));
  EXPECT_NE(q.at(320, 240), r.depth.at(320, 240));
}

TEST(KinectNoise, DropoutRangeAndGrazingAngle) {
  const PinholeCameraIntrinsic in;
  auto valid_fraction = [&](const DepthImage& d) {
    std::size_t n = 0;
    for (std::size_t i = 0; i < d.size(); ++i) n += d.data()[i] > 0;
    return static_cast<double>(n) / d.size();
  };
  Rng rng(3);
  KinectNoiseOptions all;  // every effect on
  // Beyond max_depth: nothing.
  EXPECT_EQ(valid_fraction(apply_kinect_noise(render_plane(in, 4.6), in, all, rng)), 0.0);
  // Nearer than min_depth: nothing.
  EXPECT_EQ(valid_fraction(apply_kinect_noise(render_plane(in, 0.4), in, all, rng)), 0.0);
  // A plane tilted 70° about y: incidence runs from ~40° to beyond 90° across the image. With every effect on,
  // no pixel whose incidence exceeds 75° (plus a 1° margin for lateral re-sampling) keeps a measurement.
  const DepthRender steep = render_plane(in, 2.0, 70.0);
  const DepthImage steep_noisy = apply_kinect_noise(steep, in, all, rng);
  int grazing = 0, kept_below = 0;
  for (int y = 0; y < in.height(); ++y)
    for (int x = 0; x < in.width(); ++x) {
      if (!(steep.depth.at(x, y) > 0)) continue;
      const Eigen::Vector3d ray = Eigen::Vector3d((x - in.cx()) / in.fx(), (y - in.cy()) / in.fy(), 1).normalized();
      const Eigen::Vector3d n(steep.normals.at(x, y, 0), steep.normals.at(x, y, 1), steep.normals.at(x, y, 2));
      const double theta = std::acos(-n.dot(ray)) * 180 / std::numbers::pi;
      if (theta > 76) {
        ++grazing;
        ASSERT_EQ(steep_noisy.at(x, y), 0.0f) << x << "," << y << " at " << theta << " deg";
      } else if (theta < 74 && steep_noisy.at(x, y) > 0) {
        ++kept_below;
      }
    }
  EXPECT_GT(grazing, 10000);
  EXPECT_GT(kept_below, 10000);
  // Tilted 50° at 2 m: most pixels survive (incidence up to ~81° on one side, so some are dropped).
  const double tilted = valid_fraction(apply_kinect_noise(render_plane(in, 2.0, 50.0), in, all, rng));
  EXPECT_GT(tilted, 0.5);
  EXPECT_LT(tilted, 1.0);
  // Every surviving value of the full model is inside the working range.
  const DepthImage d = apply_kinect_noise(render_plane(in, 3.9), in, all, rng);
  int kept = 0;
  for (std::size_t i = 0; i < d.size(); ++i) {
    if (d.data()[i] > 0) {
      ++kept;
      ASSERT_LE(d.data()[i], all.max_depth);
    }
  }
  EXPECT_GT(kept, 1000);  // at 3.9 m (σ ≈ 2.5 cm, 4 cm steps) some values still fall inside
}

TEST(KinectNoise, GrazingCutoffFollowsIncidencePerPixel) {
  const PinholeCameraIntrinsic in;
  const DepthRender r = render_plane(in, 2.0, 60.0);
  Rng rng(11);
  KinectNoiseOptions o = only(false, false, false, true);
  o.random_dropout = 0;
  const DepthImage d = apply_kinect_noise(r, in, o, rng);
  const double cos_max = std::cos(75.0 * std::numbers::pi / 180);
  int checked = 0;
  for (int y = 0; y < in.height(); y += 3)
    for (int x = 0; x < in.width(); x += 3) {
      const Eigen::Vector3d ray = Eigen::Vector3d((x - in.cx()) / in.fx(), (y - in.cy()) / in.fy(), 1).normalized();
      const Eigen::Vector3d n(r.normals.at(x, y, 0), r.normals.at(x, y, 1), r.normals.at(x, y, 2));
      const double c = -n.dot(ray);
      if (std::abs(c - cos_max) < 1e-4) continue;  // float ties at the threshold
      EXPECT_EQ(d.at(x, y) > 0, c >= cos_max) << x << "," << y;
      ++checked;
    }
  EXPECT_GT(checked, 30000);
}

TEST(KinectNoise, RandomDropoutRate) {
  const PinholeCameraIntrinsic in;
  const DepthRender r = render_plane(in, 1.5);
  KinectNoiseOptions o = only(false, false, false, true);
  o.random_dropout = 0.01;
  Rng rng(5);
  const DepthImage d = apply_kinect_noise(r, in, o, rng);
  double expected = 0, dropped = 0;
  for (int y = 0; y < in.height(); ++y)
    for (int x = 0; x < in.width(); ++x) {
      const Eigen::Vector3d ray = Eigen::Vector3d((x - in.cx()) / in.fx(), (y - in.cy()) / in.fy(), 1).normalized();
      expected += std::min(1.0, o.random_dropout / (ray.z() * ray.z()));
      dropped += d.at(x, y) == 0;
    }
  EXPECT_NEAR(dropped, expected, 5 * std::sqrt(expected));
}

// Foreground strip at 1 m in front of a wall at 2 m: the projector (+x) cannot light the wall pixels just left of
// the strip, over fx·b·(1/1 − 1/2) = 525 · 0.075 / 2 = 19.7 px, i.e. the 19 columns x0−19 … x0−1.
TEST(KinectNoise, IrShadowLeftOfNearObject) {
  const PinholeCameraIntrinsic in;
  const int x0 = 300, x1 = 380;
  const DepthRender r = step_render(in, 2.0f, 1.0f, x0, x1);
  KinectNoiseOptions o = only(false, false, false, true, true);
  o.random_dropout = 0;
  Rng rng(9);
  const DepthImage d = apply_kinect_noise(r, in, o, rng);
  for (int y = 0; y < in.height(); y += 7)
    for (int x = 0; x < in.width(); ++x) {
      const bool shadowed = x >= x0 - 19 && x < x0;
      EXPECT_EQ(d.at(x, y) == 0, shadowed) << x << "," << y;
    }
  // Switched off, nothing is dropped.
  o.ir_shadow = false;
  const DepthImage none = apply_kinect_noise(r, in, o, rng);
  for (std::size_t i = 0; i < none.size(); ++i) ASSERT_GT(none.data()[i], 0.0f);
}

TEST(KinectNoise, LateralNoiseOnlyNearEdges) {
  const PinholeCameraIntrinsic in;
  const int x0 = 300, x1 = 380;
  const DepthRender r = step_render(in, 2.0f, 1.0f, x0, x1);
  Rng rng(13);
  const DepthImage d = apply_kinect_noise(r, in, only(false, true, false, false), rng);
  int changed_next_to_edge = 0;
  for (int y = 0; y < in.height(); ++y)
    for (int x = 0; x < in.width(); ++x) {
      const float v = d.at(x, y);
      ASSERT_TRUE(v == 1.0f || v == 2.0f) << v;  // samples are moved, never invented
      // Columns to the nearest pixel that touches a discontinuity (x0 − 1, x0, x1 − 1, x1); the band is 2σ → 2 px.
      const int dist = std::min({std::abs(x - x0 + 1), std::abs(x - x0), std::abs(x - x1 + 1), std::abs(x - x1)});
      if (dist > 2) {
        ASSERT_EQ(v, r.depth.at(x, y)) << x << "," << y;
      }
      if (x == x0 - 1) changed_next_to_edge += v != r.depth.at(x, y);
    }
  // Next to the edge a pixel takes the neighbour's value when the rounded N(0, 0.8²) offset is >= 1:
  // P(N > 0.625) ≈ 0.266.
  const double frac = static_cast<double>(changed_next_to_edge) / in.height();
  EXPECT_GT(frac, 0.15);
  EXPECT_LT(frac, 0.40);
}

TEST(KinectNoise, SeedDeterminesOutputRegardlessOfThreads) {
  const PinholeCameraIntrinsic in;
  const DepthRender r = step_render(in, 2.0f, 1.0f, 300, 380);
  const KinectNoiseOptions all;
  Rng a(77), b(77), c(78);
  const DepthImage da = apply_kinect_noise(r, in, all, a);
  const DepthImage db = apply_kinect_noise(r, in, all, b);
  const DepthImage dc = apply_kinect_noise(r, in, all, c);
  EXPECT_TRUE(same_image(da, db));
  EXPECT_FALSE(same_image(da, dc));
  DepthImage single;
  {
    tbb::global_control one(tbb::global_control::max_allowed_parallelism, 1);
    Rng s(77);
    single = apply_kinect_noise(r, in, all, s);
  }
  EXPECT_TRUE(same_image(da, single));
}

TEST(KinectNoise, RejectsMismatchedInputs) {
  const PinholeCameraIntrinsic in;
  const DepthRender r = step_render(PinholeCameraIntrinsic(320, 240, 262.5, 262.5, 159.5, 119.5), 2, 1, 10, 20);
  Rng rng(1);
  EXPECT_THROW(apply_kinect_noise(r, in, KinectNoiseOptions(), rng), InputError);
  KinectNoiseOptions bad;
  bad.min_depth = 5;
  EXPECT_THROW(apply_kinect_noise(r, r.intrinsic, bad, rng), InputError);
}
