#include <gtest/gtest.h>

#include <limits>

#include "mrf3d/geometry/pinhole_camera_intrinsic.h"
#include "mrf3d/geometry/point_cloud.h"
#include "mrf3d/geometry/triangle_mesh.h"
#include "mrf3d/util/error.h"

using namespace mrf3d;

TEST(TriangleMesh, RejectsOutOfRangeIndex) {
  Points3f v(3, 3);
  v << 0, 0, 0, 1, 0, 0, 0, 1, 0;
  Triangles3i f(1, 3);
  f << 0, 1, 3;
  EXPECT_THROW(TriangleMesh(v, f), Error);
  f << 0, 1, 2;
  TriangleMesh m(v, f);
  EXPECT_EQ(m.num_vertices(), 3);
  EXPECT_EQ(m.num_triangles(), 1);
  EXPECT_THROW(m.set_vertex_normals(Points3f::Zero(2, 3)), Error);
}

TEST(TriangleMesh, RejectsNonFiniteCoordinates) {
  Points3f v = Points3f::Zero(3, 3);
  v(1, 2) = std::numeric_limits<float>::quiet_NaN();
  Triangles3i f(1, 3);
  f << 0, 1, 2;
  try {
    TriangleMesh m(v, f);
    FAIL() << "no exception";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("vertex 1"), std::string::npos) << e.what();
  }
  v(1, 2) = std::numeric_limits<float>::infinity();
  EXPECT_THROW(PointCloud{v}, Error);
}

TEST(PinholeCameraIntrinsic, DefaultsAreKinect) {
  PinholeCameraIntrinsic k;
  EXPECT_EQ(k.width(), 640);
  EXPECT_EQ(k.height(), 480);
  EXPECT_DOUBLE_EQ(k.fx(), 525.0);
  EXPECT_DOUBLE_EQ(k.cy(), 239.5);
  EXPECT_THROW(PinholeCameraIntrinsic(0, 480, 525, 525, 319.5, 239.5), Error);
}
