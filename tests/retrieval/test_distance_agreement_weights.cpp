// The distance-agreement pairwise term: standardised pair distances, weights that reward a model whose matched
// points keep the query's distances (a rotated, scaled copy gets the full reward) and that do not depend on how
// the matched points are grouped into voxel centres.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <random>

#include "mrf3d/retrieval/distance_agreement_weights.h"
#include "mrf3d/util/error.h"
#include "mrf3d/util/random.h"

namespace mrf3d {
namespace {

Points3f random_points(Eigen::Index n, Rng& rng) {
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  Points3f p(n, 3);
  for (Eigen::Index i = 0; i < n; ++i)
    for (int a = 0; a < 3; ++a) p(i, a) = u(rng);
  return p;
}

TEST(StandardizedPairDistances, HaveZeroMeanAndUnitSpreadOverThePairs) {
  Rng rng(5);
  const Points3f p = random_points(37, rng);
  const Eigen::MatrixXd z = standardized_pair_distances(p);
  ASSERT_EQ(z.rows(), 37);
  double sum = 0, sum_sq = 0, pairs = 0;
  for (Eigen::Index i = 0; i < 37; ++i) {
    EXPECT_EQ(z(i, i), 0.0);
    for (Eigen::Index j = i + 1; j < 37; ++j) {
      EXPECT_EQ(z(i, j), z(j, i));
      sum += z(i, j);
      sum_sq += z(i, j) * z(i, j);
      ++pairs;
    }
  }
  EXPECT_NEAR(sum / pairs, 0.0, 1e-9);
  EXPECT_NEAR(sum_sq / pairs, 1.0, 1e-9);
  // Larger distances, larger z.
  const double d01 = (p.row(0) - p.row(1)).norm(), d02 = (p.row(0) - p.row(2)).norm();
  EXPECT_EQ(d01 < d02, z(0, 1) < z(0, 2));
  // No information: one point, or every point in one place.
  EXPECT_TRUE(standardized_pair_distances(random_points(1, rng)).isZero());
  EXPECT_TRUE(standardized_pair_distances(Points3f::Ones(6, 3)).isZero());
}

TEST(DistanceAgreementWeights, ACopyOfTheQueryGetsTheFullRewardAScatterNone) {
  Rng rng(8);
  const Eigen::Index n = 60;
  const Points3f p = random_points(n, rng);
  const Eigen::MatrixXd qz = standardized_pair_distances(p);
  // The model frame: rotated, scaled by 3, moved. Distances keep their order, so the Pearson correlation is 1 and
  // the weights sum (over i ≠ j) to −κ·n.
  const Eigen::Matrix3f R = Eigen::AngleAxisf(0.7f, Eigen::Vector3f(1, 2, 3).normalized()).toRotationMatrix();
  Points3f v = (3.0f * p * R.transpose()).rowwise() + Eigen::RowVector3f(5, -2, 1);
  const double kappa = 4;
  const Eigen::MatrixXd w = distance_agreement_weights(qz, v, kappa);
  EXPECT_NEAR(w.sum(), -kappa * static_cast<double>(n), 1e-6 * kappa * n);
  EXPECT_TRUE(w.diagonal().isZero());
  EXPECT_TRUE(w.isApprox(w.transpose()));
  // Matched points unrelated to the query: the weights nearly cancel.
  const Eigen::MatrixXd scatter = distance_agreement_weights(qz, random_points(n, rng), kappa);
  EXPECT_LT(std::abs(scatter.sum()), 0.25 * kappa * static_cast<double>(n));
  // All matches in one place: no information, no weight.
  EXPECT_TRUE(distance_agreement_weights(qz, Points3f::Zero(n, 3), kappa).isZero());
  EXPECT_THROW(distance_agreement_weights(qz, random_points(n - 1, rng), kappa), Error);
  EXPECT_THROW(distance_agreement_weights(qz, v, -1.0), Error);
}

TEST(DistanceAgreementWeights, GroupingVoxelCentresEqualsTheDirectFormula) {
  // Matched points drawn from 7 voxel centres (repeats, as the voxel forests give): the grouped computation must
  // equal −κ · z_query · z_matched / (n − 1) computed pair by pair.
  Rng rng(12);
  const Eigen::Index n = 45;
  const Points3f p = random_points(n, rng), centres = random_points(7, rng);
  std::uniform_int_distribution<int> pick(0, 6);
  Points3f v(n, 3);
  for (Eigen::Index i = 0; i < n; ++i) v.row(i) = centres.row(pick(rng));
  const Eigen::MatrixXd qz = standardized_pair_distances(p), vz = standardized_pair_distances(v);
  const Eigen::MatrixXd w = distance_agreement_weights(qz, v, 2.5);
  for (Eigen::Index i = 0; i < n; ++i)
    for (Eigen::Index j = 0; j < n; ++j)
      EXPECT_NEAR(w(i, j), i == j ? 0.0 : -2.5 * qz(i, j) * vz(i, j) / static_cast<double>(n - 1), 1e-6);
}

}  // namespace
}  // namespace mrf3d
