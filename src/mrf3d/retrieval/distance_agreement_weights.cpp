#include "mrf3d/retrieval/distance_agreement_weights.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <string>
#include <vector>

#include "mrf3d/util/error.h"

namespace mrf3d {

Eigen::MatrixXd standardized_pair_distances(const Points3f& points) {
  const Eigen::Index n = points.rows();
  Eigen::MatrixXd z = Eigen::MatrixXd::Zero(n, n);
  if (n < 2) return z;
  double sum = 0, sum_sq = 0;
  for (Eigen::Index j = 0; j < n; ++j)  // column-major: fill column j below the diagonal
    for (Eigen::Index i = j + 1; i < n; ++i) {
      const double d = (points.row(i) - points.row(j)).cast<double>().norm();
      z(i, j) = d;
      sum += d;
      sum_sq += d * d;
    }
  const double pairs = static_cast<double>(n) * static_cast<double>(n - 1) / 2;
  const double mean = sum / pairs, var = sum_sq / pairs - mean * mean;
  if (!(var > 1e-12 * mean * mean)) return Eigen::MatrixXd::Zero(n, n);  // all pairs alike (or all points one)
  const double inv_sd = 1 / std::sqrt(var);
  for (Eigen::Index j = 0; j < n; ++j)
    for (Eigen::Index i = j + 1; i < n; ++i) z(j, i) = z(i, j) = (z(i, j) - mean) * inv_sd;
  return z;
}

Eigen::MatrixXd distance_agreement_weights(const Eigen::MatrixXd& query_z, const Points3f& matched, double kappa) {
  const Eigen::Index n = matched.rows();
  if (query_z.rows() != n || query_z.cols() != n)
    throw Error("distance_agreement_weights: a " + std::to_string(query_z.rows()) + " x " +
                std::to_string(query_z.cols()) + " query matrix for " + std::to_string(n) + " matched points");
  if (!(kappa >= 0) || !std::isfinite(kappa))
    throw Error("distance_agreement_weights: kappa must be finite and >= 0, got " + std::to_string(kappa));
  if (n < 2) return Eigen::MatrixXd::Zero(n, n);
  // Matched points are voxel centres, so many coincide: the distances are taken between the K distinct points
  // (K² square roots instead of n²), each pair weighted by both points' counts.
  std::vector<std::array<float, 3>> p(static_cast<std::size_t>(n));
  for (Eigen::Index i = 0; i < n; ++i) p[static_cast<std::size_t>(i)] = {matched(i, 0), matched(i, 1), matched(i, 2)};
  std::vector<std::array<float, 3>> distinct = p;
  std::sort(distinct.begin(), distinct.end());
  distinct.erase(std::unique(distinct.begin(), distinct.end()), distinct.end());
  const auto K = static_cast<Eigen::Index>(distinct.size());
  std::vector<Eigen::Index> group(static_cast<std::size_t>(n));
  Eigen::VectorXd count = Eigen::VectorXd::Zero(K);
  for (Eigen::Index i = 0; i < n; ++i) {
    group[static_cast<std::size_t>(i)] =
        std::lower_bound(distinct.begin(), distinct.end(), p[static_cast<std::size_t>(i)]) - distinct.begin();
    count[group[static_cast<std::size_t>(i)]] += 1;
  }
  Eigen::MatrixXd d = Eigen::MatrixXd::Zero(K, K);
  double sum = 0, sum_sq = 0;  // over the n(n − 1)/2 pairs of matched points (coinciding pairs add 0)
  for (Eigen::Index b = 0; b < K; ++b)
    for (Eigen::Index a = b + 1; a < K; ++a) {
      const auto& pa = distinct[static_cast<std::size_t>(a)];
      const auto& pb = distinct[static_cast<std::size_t>(b)];
      const double dx = pa[0] - pb[0], dy = pa[1] - pb[1], dz = pa[2] - pb[2];
      const double dist = std::sqrt(dx * dx + dy * dy + dz * dz);
      d(a, b) = d(b, a) = dist;
      sum += count[a] * count[b] * dist;
      sum_sq += count[a] * count[b] * dist * dist;
    }
  const double pairs = static_cast<double>(n) * static_cast<double>(n - 1) / 2;
  const double mean = sum / pairs, var = sum_sq / pairs - mean * mean;
  if (!(var > 1e-12 * mean * mean)) return Eigen::MatrixXd::Zero(n, n);  // all in one place, or all pairs alike
  Eigen::MatrixXd w(n, n);                                               // every entry is written below
  // W_ij = s · query_z_ij · (d_{g(i)g(j)} − mean) / σ.
  const Eigen::MatrixXd z = (d.array() - mean) / std::sqrt(var);
  const double s = -kappa / static_cast<double>(n - 1);
  for (Eigen::Index j = 0; j < n; ++j) {
    const double* zj = z.col(group[static_cast<std::size_t>(j)]).data();
    const double* qj = query_z.col(j).data();
    double* wj = w.col(j).data();
    for (Eigen::Index i = 0; i < n; ++i) wj[i] = s * qj[i] * zj[group[static_cast<std::size_t>(i)]];
    wj[j] = 0;
  }
  return w;
}

}  // namespace mrf3d
