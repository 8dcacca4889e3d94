#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <limits>

#include "mrf3d/sensor/depth_to_points.h"
#include "mrf3d/util/error.h"

using namespace mrf3d;

namespace {

const PinholeCameraIntrinsic kK(64, 48, 50.0, 55.0, 31.5, 23.5);

// Depth image of the plane n·p = d seen by kK (all pixels hit it).
DepthImage plane_depth(const Eigen::Vector3d& n, double d) {
  DepthImage depth(kK.width(), kK.height());
  for (int v = 0; v < kK.height(); ++v)
    for (int u = 0; u < kK.width(); ++u) {
      const Eigen::Vector3d ray((u - kK.cx()) / kK.fx(), (v - kK.cy()) / kK.fy(), 1.0);
      depth.at(u, v) = static_cast<float>(d / n.dot(ray));
    }
  return depth;
}

}  // namespace

TEST(DepthToPoints, FrontalPlaneBackProjectsOntoThePlane) {
  const DepthImage depth = plane_depth(Eigen::Vector3d::UnitZ(), 1.5);
  const Points3f p = depth_to_points(depth, kK);
  ASSERT_EQ(p.rows(), 64 * 48);
  for (int i = 0; i < p.rows(); ++i) ASSERT_NEAR(p(i, 2), 1.5f, 1e-6f);
  // Pixel (u, v) = (10, 40) is row 40·64 + 10: x = (10 − 31.5)·1.5/50, y = (40 − 23.5)·1.5/55.
  EXPECT_NEAR(p(40 * 64 + 10, 0), (10 - 31.5) * 1.5 / 50, 1e-6);
  EXPECT_NEAR(p(40 * 64 + 10, 1), (40 - 23.5) * 1.5 / 55, 1e-6);
  // p = z K⁻¹ [u v 1]ᵀ.
  const Eigen::Vector3d eq41 = 1.5 * kK.matrix().inverse() * Eigen::Vector3d(10, 40, 1);
  EXPECT_LT((p.row(40 * 64 + 10).transpose().cast<double>() - eq41).norm(), 1e-6);
}

TEST(DepthToPoints, TiltedPlaneWithTransformStrideAndInvalidPixels) {
  const Eigen::Vector3d n = Eigen::Vector3d(0.2, -0.3, 1.0).normalized();
  DepthImage depth = plane_depth(n, 1.2);
  depth.at(0, 0) = 0;
  depth.at(2, 0) = std::numeric_limits<float>::quiet_NaN();
  depth.at(4, 0) = -1;
  depth.at(1, 0) = 0;  // not on the stride-2 lattice: does not change the stride-2 count
  Eigen::Matrix4d cam_to_world = Eigen::Matrix4d::Identity();
  cam_to_world.topLeftCorner<3, 3>() = Eigen::AngleAxisd(0.4, Eigen::Vector3d(1, 1, 0).normalized()).matrix();
  cam_to_world.topRightCorner<3, 1>() << 0.5, -0.2, 1.0;

  const Points3f world = depth_to_points(depth, kK, cam_to_world);
  ASSERT_EQ(world.rows(), 64 * 48 - 4);
  const Eigen::Matrix4d world_to_cam = cam_to_world.inverse();
  for (int i = 0; i < world.rows(); ++i) {
    const Eigen::Vector3d c = (world_to_cam * world.row(i).transpose().cast<double>().homogeneous()).head<3>();
    ASSERT_NEAR(n.dot(c), 1.2, 1e-5) << "point " << i;
  }
  const Points3f strided = depth_to_points(depth, kK, cam_to_world, std::nullopt, 2);
  EXPECT_EQ(strided.rows(), 32 * 24 - 3);
  // Stride keeps pixel order: the first kept pixel of the stride-2 lattice is (6, 0).
  const Eigen::Vector3d first = (world_to_cam * strided.row(0).transpose().cast<double>().homogeneous()).head<3>();
  EXPECT_NEAR(first.x() / first.z(), (6 - 31.5) / 50, 1e-5);
}

TEST(DepthToPoints, BoxKeepsOnlyTheInside) {
  const DepthImage depth = plane_depth(Eigen::Vector3d(0.0, 0.6, 0.8), 1.0);  // depth varies with v
  const CameraBox box{Eigen::Vector3f(-0.2f, -0.1f, 1.0f), Eigen::Vector3f(0.3f, 0.4f, 1.3f)};
  const Points3f all = depth_to_points(depth, kK);
  int inside = 0;
  for (int i = 0; i < all.rows(); ++i)
    inside += (all.row(i).array() >= box.min.transpose().array()).all() &&
              (all.row(i).array() <= box.max.transpose().array()).all();
  ASSERT_GT(inside, 50);
  ASSERT_LT(inside, all.rows() / 2);
  const Points3f kept = depth_to_points(depth, kK, Eigen::Matrix4d::Identity(), box);
  ASSERT_EQ(kept.rows(), inside);
  for (int i = 0; i < kept.rows(); ++i) {
    ASSERT_TRUE((kept.row(i).array() >= box.min.transpose().array()).all());
    ASSERT_TRUE((kept.row(i).array() <= box.max.transpose().array()).all());
  }
  const DepthImage cropped = crop_depth_to_box(depth, kK, box);
  int nonzero = 0;
  for (int v = 0; v < 48; ++v)
    for (int u = 0; u < 64; ++u)
      if (cropped.at(u, v) != 0) {
        ++nonzero;
        EXPECT_EQ(cropped.at(u, v), depth.at(u, v));
      }
  EXPECT_EQ(nonzero, inside);
  EXPECT_EQ(depth_to_points(cropped, kK), kept);
}

TEST(DepthToPoints, RejectsMismatchedSizeAndBadArguments) {
  const DepthImage depth(64, 48, 1, 1.0f);
  try {
    depth_to_points(depth, PinholeCameraIntrinsic());
    FAIL() << "no exception";
  } catch (const Error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("64x48"), std::string::npos) << what;
    EXPECT_NE(what.find("640x480"), std::string::npos) << what;
  }
  EXPECT_THROW(
      crop_depth_to_box(depth, PinholeCameraIntrinsic(), CameraBox{Eigen::Vector3f::Zero(), Eigen::Vector3f::Ones()}),
      Error);
  EXPECT_THROW(depth_to_points(depth, kK, Eigen::Matrix4d::Identity(), std::nullopt, 0), Error);
  const CameraBox inverted{Eigen::Vector3f(1, 0, 0), Eigen::Vector3f(0, 1, 1)};
  EXPECT_THROW(depth_to_points(depth, kK, Eigen::Matrix4d::Identity(), inverted), Error);
  Eigen::Matrix4d bad = Eigen::Matrix4d::Identity();
  bad(0, 3) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(depth_to_points(depth, kK, bad), Error);
}
