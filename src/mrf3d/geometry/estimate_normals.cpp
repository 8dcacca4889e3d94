#include "mrf3d/geometry/estimate_normals.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "mrf3d/geometry/kd_tree.h"
#include "mrf3d/util/error.h"

namespace mrf3d {

namespace {
void check_inputs(Eigen::Index n, int k, const Eigen::Vector3f& viewpoint) {
  if (n < 3) throw Error("estimate_normals: need at least 3 points, got " + std::to_string(n));
  if (k < 3) throw Error("estimate_normals: k = " + std::to_string(k) + " neighbours, need at least 3");
  if (!viewpoint.allFinite()) throw Error("estimate_normals: viewpoint is not finite");
}

// The PCA normal at point i from its `found` neighbours idx[0..found).
Eigen::RowVector3f normal_from(const Points3f& points, Eigen::Index i, const int* idx, int found,
                               const Eigen::Vector3f& viewpoint) {
  const Eigen::Vector3f p = points.row(i).transpose();
  // Covariance in double about the neighbourhood mean, shifted by p for precision far from the origin.
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  Eigen::Matrix3d sq = Eigen::Matrix3d::Zero();
  for (int j = 0; j < found; ++j) {
    const Eigen::Vector3d q = (points.row(idx[j]).transpose() - p).cast<double>();
    sum += q;
    sq.noalias() += q * q.transpose();
  }
  const Eigen::Vector3d mean = sum / found;
  const Eigen::Matrix3d cov = sq / found - mean * mean.transpose();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> solver;
  solver.computeDirect(cov, Eigen::ComputeEigenvectors);
  Eigen::Vector3d normal = solver.eigenvectors().col(0);  // eigenvalues ascending
  const double len = normal.norm();
  normal = (len > 0 && std::isfinite(len)) ? Eigen::Vector3d(normal / len) : Eigen::Vector3d::UnitZ();
  if (normal.dot((viewpoint - p).cast<double>()) < 0) normal = -normal;
  return normal.cast<float>().transpose();
}
}  // namespace

Points3f estimate_normals(const Points3f& points, int k, const Eigen::Vector3f& viewpoint) {
  check_inputs(points.rows(), k, viewpoint);
  const KdTree3f tree(points);  // checks finiteness
  return estimate_normals(tree, k, viewpoint);
}

Points3f estimate_normals(const KdTree3f& tree, int k, const Eigen::Vector3f& viewpoint) {
  const Points3f& points = tree.points();
  const Eigen::Index n = points.rows();
  check_inputs(n, k, viewpoint);
  const int kk = static_cast<int>(std::min<Eigen::Index>(k, n));
  Points3f normals(n, 3);
  tbb::parallel_for(tbb::blocked_range<Eigen::Index>(0, n, 256), [&](const tbb::blocked_range<Eigen::Index>& r) {
    std::vector<int> idx(kk);
    std::vector<float> d2(kk);
    for (Eigen::Index i = r.begin(); i != r.end(); ++i) {
      const int found = tree.knn(points.row(i).transpose(), kk, idx.data(), d2.data());
      normals.row(i) = normal_from(points, i, idx.data(), found, viewpoint);
    }
  });
  return normals;
}

Points3f estimate_normals(const Points3f& points, const std::vector<int>& neighbours, int stride, int k,
                          const Eigen::Vector3f& viewpoint) {
  const Eigen::Index n = points.rows();
  check_inputs(n, k, viewpoint);
  const int kk = static_cast<int>(std::min<Eigen::Index>(k, n));
  if (stride < kk || neighbours.size() != static_cast<std::size_t>(n) * static_cast<std::size_t>(stride))
    throw Error("estimate_normals: neighbour lists of " + std::to_string(neighbours.size()) + " entries, stride " +
                std::to_string(stride) + ", do not hold " + std::to_string(kk) + " per point");
  Points3f normals(n, 3);
  tbb::parallel_for(tbb::blocked_range<Eigen::Index>(0, n, 256), [&](const tbb::blocked_range<Eigen::Index>& r) {
    for (Eigen::Index i = r.begin(); i != r.end(); ++i)
      normals.row(i) = normal_from(points, i, neighbours.data() + static_cast<std::size_t>(i) * stride, kk, viewpoint);
  });
  return normals;
}

}  // namespace mrf3d
