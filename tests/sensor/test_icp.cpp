#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstdlib>
#include <random>

#include "mrf3d/geometry/estimate_normals.h"
#include "mrf3d/sensor/icp.h"
#include "mrf3d/util/error.h"
#include "mrf3d/util/random.h"

using namespace mrf3d;

namespace {

bool sanitized() { return std::getenv("MRF3D_SANITIZED") != nullptr; }

// A bumpy, non-symmetric height field over [−0.5, 0.5]² [m]. Its relief (about 0.3 m) constrains all six degrees
// of freedom well: with half the relief, 2 mm noise and 6k source points, the in-plane rotation error reaches 0.1–0.3°
// for some seeds (variance, not bias: it falls as 1/√N).
float height(float x, float y) {
  return 0.24f * std::exp(-((x - 0.2f) * (x - 0.2f) + (y - 0.1f) * (y - 0.1f)) / 0.02f) +
         0.15f * std::sin(4 * x + 1) * std::cos(3 * y) + 0.3f * x * y;
}

Points3f bumpy_samples(int n, Rng& rng, float x_min = -0.5f, float x_max = 0.5f) {
  std::uniform_real_distribution<float> ux(x_min, x_max), uy(-0.5f, 0.5f);
  Points3f p(n, 3);
  for (int i = 0; i < n; ++i) {
    const float x = ux(rng), y = uy(rng);
    p.row(i) << x, y, height(x, y) + 1.0f;  // 1 m from the origin, like a sensor's view
  }
  return p;
}

Eigen::Matrix4d known_motion() {
  Eigen::Matrix4d t = Eigen::Matrix4d::Identity();
  t.topLeftCorner<3, 3>() = Eigen::AngleAxisd(10.0 * M_PI / 180.0, Eigen::Vector3d(1, 2, 3).normalized()).matrix();
  t.topRightCorner<3, 1>() << 0.03, -0.02, 0.04;
  return t;
}

Points3f transformed(const Points3f& p, const Eigen::Matrix4d& t) {
  const Eigen::Matrix3f r = t.topLeftCorner<3, 3>().cast<float>();
  const Eigen::RowVector3f s = t.topRightCorner<3, 1>().cast<float>().transpose();
  return (p * r.transpose()).rowwise() + s;
}

double rotation_error_deg(const Eigen::Matrix4d& a, const Eigen::Matrix4d& b) {
  const Eigen::Matrix3d d = a.topLeftCorner<3, 3>() * b.topLeftCorner<3, 3>().transpose();
  return Eigen::AngleAxisd(d).angle() * 180.0 / M_PI;
}

double translation_error(const Eigen::Matrix4d& a, const Eigen::Matrix4d& b) {
  return (a.topRightCorner<3, 1>() - b.topRightCorner<3, 1>()).norm();
}

struct Scene {
  Points3f target, normals, source;  // source = motion⁻¹ · (independent samples of the target surface)
  Eigen::Matrix4d motion;            // the transform ICP must find
};

Scene make_scene(float noise_sigma, std::uint64_t seed) {
  Rng rng(seed);
  const int n_target = sanitized() ? 15000 : 30000;
  const int n_source = sanitized() ? 6000 : 15000;
  Scene s;
  s.target = bumpy_samples(n_target, rng);
  s.normals = estimate_normals(s.target, 12, Eigen::Vector3f(0, 0, 0));
  Points3f source_in_target = bumpy_samples(n_source, rng);
  std::normal_distribution<float> noise(0.0f, noise_sigma);
  if (noise_sigma > 0)
    for (Eigen::Index i = 0; i < source_in_target.rows(); ++i)
      for (int c = 0; c < 3; ++c) source_in_target(i, c) += noise(rng);
  s.motion = known_motion();
  s.source = transformed(source_in_target, s.motion.inverse());
  return s;
}

}  // namespace

TEST(IcpPointToPlane, RecoversKnownMotionOfBumpySurface) {
  const Scene s = make_scene(0.0f, 1);
  IcpOptions o;
  o.max_distance = 0.2;
  o.max_iterations = 50;
  const IcpResult r = icp_point_to_plane(s.source, s.target, s.normals, Eigen::Matrix4d::Identity(), o);
  EXPECT_TRUE(r.converged);
  EXPECT_LT(rotation_error_deg(r.transform, s.motion), 0.1);
  EXPECT_LT(translation_error(r.transform, s.motion), 1e-3);
  EXPECT_GT(r.fitness, 0.99);
  EXPECT_LT(r.rmse, 1e-3);
  EXPECT_GT(r.iterations, 1);
  EXPECT_LT(r.iterations, o.max_iterations);
  const double det = r.transform.topLeftCorner<3, 3>().determinant();
  EXPECT_NEAR(det, 1.0, 1e-9);

  // Deterministic: the same call gives the same bits.
  const IcpResult again = icp_point_to_plane(s.source, s.target, s.normals, Eigen::Matrix4d::Identity(), o);
  EXPECT_EQ(again.transform, r.transform);
  EXPECT_EQ(again.iterations, r.iterations);
}

TEST(IcpPointToPlane, RecoversKnownMotionWithNoiseAndStride) {
  // 1 mm Gaussian noise per coordinate. Over seeds 1–20 the worst errors were 0.025° / 0.14 mm (stride 1) and
  // 0.049° / 0.38 mm (stride 3) at the sanitized sizes, half that at the full sizes.
  const Scene s = make_scene(0.001f, 2);
  IcpOptions o;
  o.max_distance = 0.2;
  o.max_iterations = 50;
  for (const int stride : {1, 3}) {
    o.source_stride = stride;
    const IcpResult r = icp_point_to_plane(s.source, s.target, s.normals, Eigen::Matrix4d::Identity(), o);
    EXPECT_TRUE(r.converged) << "stride " << stride;
    EXPECT_LT(rotation_error_deg(r.transform, s.motion), 0.1) << "stride " << stride;
    EXPECT_LT(translation_error(r.transform, s.motion), 1e-3) << "stride " << stride;
    EXPECT_GT(r.fitness, 0.99);
    EXPECT_NEAR(r.rmse, 0.001, 0.0003);  // the noise along the normal
  }
}

TEST(IcpPointToPlane, PartialAndNoOverlapReportLowFitness) {
  const Scene s = make_scene(0.0f, 3);
  IcpOptions o;
  o.max_distance = 0.02;
  // Source moved 10 m away: no correspondences at all; returns the initial transform, no throw.
  Eigen::Matrix4d far = Eigen::Matrix4d::Identity();
  far(0, 3) = 10.0;
  const IcpResult none = icp_point_to_plane(s.target, s.target, s.normals, far, o);
  EXPECT_EQ(none.fitness, 0.0);
  EXPECT_EQ(none.correspondences, 0);
  EXPECT_FALSE(none.converged);
  EXPECT_EQ(none.iterations, 0);
  EXPECT_EQ(none.transform, far);

  // A source patch beside the target (x ∈ [0.6, 1.5]) only touches it along an edge.
  Rng rng(4);
  const Points3f beside = bumpy_samples(3000, rng, 0.6f, 1.5f);
  const IcpResult low = icp_point_to_plane(beside, s.target, s.normals, Eigen::Matrix4d::Identity(), o);
  EXPECT_LT(low.fitness, 0.1);
}

TEST(IcpPointToPlane, ZeroIterationsEvaluatesInitialPose) {
  const Scene s = make_scene(0.0f, 5);
  IcpOptions o;
  o.max_iterations = 0;
  o.max_distance = 0.03;  // several times the target's sample spacing
  const IcpResult r = icp_point_to_plane(s.source, s.target, s.normals, s.motion, o);
  EXPECT_EQ(r.iterations, 0);
  EXPECT_EQ(r.transform, s.motion);
  EXPECT_GT(r.fitness, 0.99);
  EXPECT_LT(r.rmse, 1e-4);
}

TEST(IcpPointToPlane, RejectsBadInput) {
  const Points3f p = Points3f::Random(20, 3);
  const Points3f empty(0, 3);
  const Eigen::Matrix4d id = Eigen::Matrix4d::Identity();
  IcpOptions o;
  EXPECT_THROW(icp_point_to_plane(empty, p, p, id, o), Error);
  EXPECT_THROW(icp_point_to_plane(p, empty, empty, id, o), Error);
  EXPECT_THROW(icp_point_to_plane(p, p, p.topRows(10), id, o), Error);
  o.max_distance = 0;
  EXPECT_THROW(icp_point_to_plane(p, p, p, id, o), Error);
  o = IcpOptions{};
  o.source_stride = 0;
  EXPECT_THROW(icp_point_to_plane(p, p, p, id, o), Error);
  o = IcpOptions{};
  Eigen::Matrix4d nan = id;
  nan(1, 1) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(icp_point_to_plane(p, p, p, nan, o), Error);
}
