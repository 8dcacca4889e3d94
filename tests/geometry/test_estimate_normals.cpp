#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "mrf3d/geometry/estimate_normals.h"
#include "mrf3d/geometry/kd_tree.h"
#include "mrf3d/util/error.h"
#include "mrf3d/util/random.h"

using namespace mrf3d;

TEST(EstimateNormals, PlaneNormalsAreTrueAndFaceViewpoint) {
  Rng rng(3);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  const int n = 3000;
  Points3f p(n, 3);
  for (int i = 0; i < n; ++i) {
    const float x = u(rng), y = u(rng);
    p.row(i) << x, y, 0.3f * x - 0.2f * y + 1.0f;  // plane z = 0.3x − 0.2y + 1
  }
  const Eigen::Vector3f truth = Eigen::Vector3f(-0.3f, 0.2f, 1.0f).normalized();
  for (const float side : {10.0f, -10.0f}) {
    const Eigen::Vector3f viewpoint(0, 0, side);
    const Points3f normals = estimate_normals(p, 10, viewpoint);
    ASSERT_EQ(normals.rows(), n);
    for (int i = 0; i < n; ++i) {
      const Eigen::Vector3f nv = normals.row(i).transpose();
      EXPECT_NEAR(nv.norm(), 1.0f, 1e-4f);
      EXPECT_GT(std::abs(nv.dot(truth)), 0.99f) << "point " << i;
      EXPECT_GE(nv.dot(viewpoint - p.row(i).transpose()), 0.0f) << "point " << i;
    }
  }
}

TEST(EstimateNormals, SphereNormalsAreRadialAndFaceViewpoint) {
  Rng rng(5);
  std::normal_distribution<float> g;
  const int n = 4000;
  const Eigen::Vector3f centre(0.5f, -1.0f, 2.0f);
  Points3f p(n, 3);
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3f d = Eigen::Vector3f(g(rng), g(rng), g(rng)).normalized();
    p.row(i) = (centre + 0.3f * d).transpose();
  }
  // Viewpoint at the centre: every normal points inwards, i.e. −radial.
  const Points3f normals = estimate_normals(p, 12, centre);
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3f radial = (p.row(i).transpose() - centre).normalized();
    EXPECT_LT(normals.row(i).dot(radial), -0.99f) << "point " << i;
  }
}

TEST(EstimateNormals, RejectsBadArguments) {
  Points3f p = Points3f::Random(10, 3);
  EXPECT_THROW(estimate_normals(p, 2, Eigen::Vector3f::Zero()), Error);
  EXPECT_THROW(estimate_normals(p.topRows(2), 5, Eigen::Vector3f::Zero()), Error);
  // k larger than the cloud is clamped.
  Points3f tri(3, 3);
  tri << 0, 0, 0, 1, 0, 0, 0, 1, 0;
  const Points3f n = estimate_normals(tri, 30, Eigen::Vector3f(0, 0, -1));
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(n(i, 2), -1.0f, 1e-5f);
}

// SISI passes the neighbour lists of its own k-nearest search (longer than k): the normals must be the tree
// search's, bit for bit.
TEST(EstimateNormals, FromNeighbourListsEqualsTreeSearch) {
  Rng rng(8);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  const int n = 2000;
  Points3f p(n, 3);
  for (int i = 0; i < n; ++i) {
    const float x = u(rng), y = u(rng);
    p.row(i) << x, y, 0.5f * std::sin(3.0f * x) * y;
  }
  const KdTree3f tree(p);
  const Eigen::Vector3f viewpoint(0.3f, -0.2f, 5.0f);
  const int k = 10, stride = 15;
  std::vector<int> lists(static_cast<std::size_t>(n) * stride);
  std::vector<float> d2(stride);
  for (int i = 0; i < n; ++i)
    ASSERT_EQ(tree.knn(p.row(i).transpose(), stride, lists.data() + i * stride, d2.data()), stride);
  const Points3f truth = estimate_normals(p, k, viewpoint);
  const Points3f from_tree = estimate_normals(tree, k, viewpoint);
  const Points3f from_lists = estimate_normals(p, lists, stride, k, viewpoint);
  for (int i = 0; i < n; ++i)
    for (int a = 0; a < 3; ++a) {
      ASSERT_EQ(from_tree(i, a), truth(i, a)) << "point " << i;
      ASSERT_EQ(from_lists(i, a), truth(i, a)) << "point " << i;
    }
  EXPECT_THROW(estimate_normals(p, lists, 8, k, viewpoint), Error);  // lists too short for k
}
