#include "mrf3d/retrieval/distance_agreement_weights.h"

#include <cmath>
#include <string>

#include "mrf3d/retrieval/compute_pair_distances.h"
#include "mrf3d/util/error.h"

namespace mrf3d {

namespace {
// The distinct points' standardised distances (d − mean) / σ, K × K; false when all pairs are alike (or all the
// points are one): no information.
bool standardize(const PairDistances& pd, Eigen::MatrixXd& z) {
  if (!(pd.variance > 1e-12 * pd.mean * pd.mean)) return false;
  z = (pd.distance.array() - pd.mean) / std::sqrt(pd.variance);
  return true;
}
}  // namespace

Eigen::MatrixXd standardized_pair_distances(const Points3f& points) {
  const Eigen::Index n = points.rows();
  Eigen::MatrixXd out = Eigen::MatrixXd::Zero(n, n), z;
  if (n < 2) return out;
  const PairDistances pd = compute_pair_distances(points);
  if (!standardize(pd, z)) return out;
  for (Eigen::Index j = 0; j < n; ++j)
    for (Eigen::Index i = 0; i < n; ++i)
      if (i != j) out(i, j) = z(pd.group[static_cast<std::size_t>(i)], pd.group[static_cast<std::size_t>(j)]);
  return out;
}

Eigen::MatrixXd distance_agreement_weights(const Eigen::MatrixXd& query_z, const Points3f& matched, double kappa) {
  const Eigen::Index n = matched.rows();
  if (query_z.rows() != n || query_z.cols() != n)
    throw Error("distance_agreement_weights: a " + std::to_string(query_z.rows()) + " x " +
                std::to_string(query_z.cols()) + " query matrix for " + std::to_string(n) + " matched points");
  if (!(kappa >= 0) || !std::isfinite(kappa))
    throw Error("distance_agreement_weights: kappa must be finite and >= 0, got " + std::to_string(kappa));
  if (n < 2) return Eigen::MatrixXd::Zero(n, n);
  const PairDistances pd = compute_pair_distances(matched);
  Eigen::MatrixXd z;
  if (!standardize(pd, z)) return Eigen::MatrixXd::Zero(n, n);
  // W_ij = s · query_z_ij · z_{g(i)g(j)}, every entry written.
  Eigen::MatrixXd w(n, n);
  const double s = -kappa / static_cast<double>(n - 1);
  for (Eigen::Index j = 0; j < n; ++j) {
    const double* zj = z.col(pd.group[static_cast<std::size_t>(j)]).data();
    const double* qj = query_z.col(j).data();
    double* wj = w.col(j).data();
    for (Eigen::Index i = 0; i < n; ++i) wj[i] = s * qj[i] * zj[pd.group[static_cast<std::size_t>(i)]];
    wj[j] = 0;
  }
  return w;
}

}  // namespace mrf3d
