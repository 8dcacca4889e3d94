#include "mrf3d/restore/gaussian_mixture.h"

#include <tbb/parallel_for.h>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <numeric>
#include <random>

#include "mrf3d/util/binary_file.h"
#include "mrf3d/util/error.h"
#include "mrf3d/util/random.h"

namespace mrf3d {

namespace {

constexpr char kFormat[] = "mrf3d-gmm";
constexpr std::uint32_t kVersion = 1;
constexpr Eigen::Index kBlock = 256;  // samples per E/M block
constexpr int kChunks = 8;            // fixed partial-sum count: results independent of the thread count

// Per-component factors of one EM iteration: log π_k − ½ log det Σ_k − (d/2) log 2π and L_k⁻¹ (Σ_k = L_k L_kᵀ).
struct Factors {
  Eigen::VectorXd log_norm;
  std::vector<Eigen::MatrixXf> inv_chol;
};

Factors factorise(const GaussianMixture& gmm) {
  const int k_count = gmm.size(), d = gmm.dim();
  Factors f;
  f.log_norm.resize(k_count);
  f.inv_chol.resize(k_count);
  tbb::parallel_for(0, k_count, [&](int k) {
    Eigen::LLT<Eigen::MatrixXd> llt(gmm.covariances[k]);
    if (llt.info() != Eigen::Success)
      throw Error("Gaussian mixture: covariance " + std::to_string(k) + " is not positive definite");
    const Eigen::MatrixXd l = llt.matrixL();
    f.inv_chol[k] = l.triangularView<Eigen::Lower>().solve(Eigen::MatrixXd::Identity(d, d)).cast<float>();
    const double log_det = 2.0 * l.diagonal().array().log().sum();
    f.log_norm(k) =
        std::log(std::max(gmm.weights(k), 1e-300)) - 0.5 * log_det - 0.5 * d * std::log(2.0 * std::numbers::pi);
  });
  return f;
}

// Log joint densities log π_k N(x_b; 0, Σ_k) of a block (K×B, double) and their per-column log-sum-exp.
void block_log_densities(const Factors& f, const Eigen::Ref<const Eigen::MatrixXf>& x, Eigen::MatrixXd& logp,
                         Eigen::VectorXd& lse) {
  const Eigen::Index k_count = f.log_norm.size(), b = x.cols();
  logp.resize(k_count, b);
  Eigen::MatrixXf y(x.rows(), b);
  for (Eigen::Index k = 0; k < k_count; ++k) {
    y.noalias() = f.inv_chol[k] * x;  // ‖L⁻¹x‖² = xᵀΣ⁻¹x, one GEMM for the block
    logp.row(k) = (f.log_norm(k) - 0.5 * y.colwise().squaredNorm().cast<double>().array()).matrix();
  }
  lse.resize(b);
  for (Eigen::Index j = 0; j < b; ++j) {
    const double m = logp.col(j).maxCoeff();
    lse(j) = m + std::log((logp.col(j).array() - m).exp().sum());
  }
}

void check_samples(const Eigen::MatrixXf& samples, const char* what) {
  if (samples.size() == 0) throw Error(std::string(what) + ": no samples");
  if (!samples.allFinite()) throw Error(std::string(what) + ": samples contain NaN or infinity");
}

// Chunk c of n items split into kChunks contiguous ranges of whole blocks.
std::pair<Eigen::Index, Eigen::Index> chunk_range(Eigen::Index n, int c) {
  const Eigen::Index blocks = (n + kBlock - 1) / kBlock;
  const Eigen::Index b0 = blocks * c / kChunks, b1 = blocks * (c + 1) / kChunks;
  return {std::min(n, b0 * kBlock), std::min(n, b1 * kBlock)};
}

GaussianMixture initialise(const Eigen::MatrixXf& samples, const GaussianMixtureTraining& options) {
  const int d = static_cast<int>(samples.rows()), k_count = options.components;
  const Eigen::Index n = samples.cols();
  // k-means++ on lines through the origin: each next direction is a sample drawn with probability proportional to
  // its squared distance from the nearest line chosen so far (zero-mean components differ in direction, not place).
  Rng rng(options.seed);
  Eigen::VectorXd dist = samples.colwise().squaredNorm().cast<double>().transpose();
  const Eigen::VectorXd norm2 = dist;
  Eigen::MatrixXf dirs(d, k_count);
  std::vector<double> cumulative(static_cast<std::size_t>(n));
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  for (int k = 0; k < k_count; ++k) {
    double total = 0;
    for (Eigen::Index j = 0; j < n; ++j) cumulative[j] = total += std::max(0.0, dist(j));
    Eigen::Index pick;
    if (total > 0) {
      const double u = unit(rng) * total;
      pick =
          std::min<Eigen::Index>(n - 1, std::upper_bound(cumulative.begin(), cumulative.end(), u) - cumulative.begin());
    } else {
      pick = std::uniform_int_distribution<Eigen::Index>(0, n - 1)(rng);
    }
    dirs.col(k) = samples.col(pick);
    const float len = dirs.col(k).norm();
    if (len > 0) dirs.col(k) /= len;
    const Eigen::VectorXd proj = (samples.transpose() * dirs.col(k)).cast<double>();
    dist = dist.cwiseMin((norm2.array() - proj.array().square()).matrix());
  }
  std::vector<int> group(static_cast<std::size_t>(n));
  tbb::parallel_for(Eigen::Index{0}, (n + kBlock - 1) / kBlock, [&](Eigen::Index blk) {
    const Eigen::Index j0 = blk * kBlock, b = std::min(kBlock, n - j0);
    const Eigen::MatrixXf c = (dirs.transpose() * samples.middleCols(j0, b)).cwiseAbs();
    for (Eigen::Index j = 0; j < b; ++j) {
      Eigen::Index best = 0;
      const float m = c.col(j).maxCoeff(&best);
      group[j0 + j] = m > 0 ? static_cast<int>(best) : static_cast<int>((j0 + j) % k_count);
    }
  });
  std::vector<std::vector<Eigen::Index>> members(k_count);
  for (Eigen::Index j = 0; j < n; ++j) members[group[j]].push_back(j);
  const Eigen::MatrixXd overall = (samples * samples.transpose()).cast<double>() / double(n) +
                                  options.regularization * Eigen::MatrixXd::Identity(d, d);
  Eigen::VectorXd weights(k_count);
  std::vector<Eigen::MatrixXd> covs(k_count);
  tbb::parallel_for(0, k_count, [&](int k) {
    const auto& m = members[k];
    weights(k) = std::max<double>(1.0, double(m.size()));
    if (static_cast<int>(m.size()) < d) {
      covs[k] = overall;
      return;
    }
    Eigen::MatrixXf g(d, static_cast<Eigen::Index>(m.size()));
    for (std::size_t i = 0; i < m.size(); ++i) g.col(static_cast<Eigen::Index>(i)) = samples.col(m[i]);
    covs[k] = (g * g.transpose()).cast<double>() / double(m.size()) +
              options.regularization * Eigen::MatrixXd::Identity(d, d);
  });
  return make_gaussian_mixture(std::move(weights), std::move(covs), "train_gaussian_mixture");
}

}  // namespace

GaussianMixture make_gaussian_mixture(Eigen::VectorXd weights, std::vector<Eigen::MatrixXd> covariances,
                                      const std::string& source) {
  const Eigen::Index k_count = weights.size();
  if (k_count < 1) throw InputError(source, "", "mixture has no components");
  if (static_cast<Eigen::Index>(covariances.size()) != k_count)
    throw InputError(source, "",
                     std::to_string(k_count) + " weights but " + std::to_string(covariances.size()) + " covariances");
  const Eigen::Index d = covariances[0].rows();
  if (d < 1) throw InputError(source, "component 0", "covariance is empty");
  for (Eigen::Index k = 0; k < k_count; ++k) {
    const std::string at = "component " + std::to_string(k);
    if (!std::isfinite(weights(k)) || weights(k) < 0) throw InputError(source, at, "weight is negative or not finite");
    const Eigen::MatrixXd& c = covariances[k];
    if (c.rows() != d || c.cols() != d)
      throw InputError(source, at,
                       "covariance is " + std::to_string(c.rows()) + "x" + std::to_string(c.cols()) + ", expected " +
                           std::to_string(d) + "x" + std::to_string(d));
    if (!c.allFinite()) throw InputError(source, at, "covariance holds NaN or infinity");
    const double scale = c.cwiseAbs().maxCoeff();
    if (!((c - c.transpose()).cwiseAbs().maxCoeff() <= 1e-6 * scale))
      throw InputError(source, at, "covariance is not symmetric");
  }
  // A plain left-to-right sum, not Eigen's vectorised one: its order (so the last bits of the normalised weights,
  // and the prior's fingerprint that binds an index file to it) would differ between SSE2 and AVX builds.
  double total = 0;
  for (Eigen::Index k = 0; k < k_count; ++k) total += weights(k);
  if (!(total > 0)) throw InputError(source, "", "weights sum to zero");
  GaussianMixture gmm;
  gmm.weights = weights / total;
  gmm.covariances = std::move(covariances);
  gmm.eigenvalues.resize(k_count);
  gmm.eigenvectors.resize(k_count);
  std::vector<int> bad(static_cast<std::size_t>(k_count), 0);
  tbb::parallel_for(Eigen::Index{0}, k_count, [&](Eigen::Index k) {
    Eigen::MatrixXd& c = gmm.covariances[k];
    c = (0.5 * (c + c.transpose())).eval();
    Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(c);
    if (eig.info() != Eigen::Success || !(eig.eigenvalues()(0) > 0)) {
      bad[k] = 1;
      return;
    }
    gmm.eigenvalues[k] = eig.eigenvalues();
    gmm.eigenvectors[k] = eig.eigenvectors();
  });
  for (Eigen::Index k = 0; k < k_count; ++k)
    if (bad[k]) throw InputError(source, "component " + std::to_string(k), "covariance is not positive definite");
  return gmm;
}

double mean_log_likelihood(const GaussianMixture& gmm, const Eigen::MatrixXf& samples) {
  check_samples(samples, "mean_log_likelihood");
  if (samples.rows() != gmm.dim())
    throw Error("mean_log_likelihood: samples have dimension " + std::to_string(samples.rows()) + ", mixture " +
                std::to_string(gmm.dim()));
  const Factors f = factorise(gmm);
  const Eigen::Index n = samples.cols();
  std::vector<double> partial(kChunks, 0.0);
  tbb::parallel_for(0, kChunks, [&](int c) {
    const auto [j0, j1] = chunk_range(n, c);
    Eigen::MatrixXd logp;
    Eigen::VectorXd lse;
    for (Eigen::Index j = j0; j < j1; j += kBlock) {
      block_log_densities(f, samples.middleCols(j, std::min(kBlock, j1 - j)), logp, lse);
      partial[c] += lse.sum();
    }
  });
  return std::accumulate(partial.begin(), partial.end(), 0.0) / double(n);
}

GaussianMixture train_gaussian_mixture(const Eigen::MatrixXf& samples, const GaussianMixtureTraining& options) {
  check_samples(samples, "train_gaussian_mixture");
  const int d = static_cast<int>(samples.rows()), k_count = options.components;
  const Eigen::Index n = samples.cols();
  if (k_count < 1) throw Error("train_gaussian_mixture: need at least one component");
  if (n < k_count)
    throw Error("train_gaussian_mixture: " + std::to_string(n) + " samples for " + std::to_string(k_count) +
                " components");
  if (!(options.regularization >= 0)) throw Error("train_gaussian_mixture: regularization must be >= 0");
  GaussianMixture gmm = initialise(samples, options);

  struct Partial {
    Eigen::VectorXd nk;                // Σ_n r_nk
    std::vector<Eigen::MatrixXd> sum;  // Σ_n r_nk x_n x_nᵀ
    double log_likelihood = 0;         // Σ_n log p(x_n)
  };
  std::vector<Partial> partials(kChunks);
  for (int it = 0; it < options.iterations; ++it) {
    const Factors f = factorise(gmm);
    tbb::parallel_for(0, kChunks, [&](int c) {
      Partial& p = partials[c];
      p.nk.setZero(k_count);
      p.sum.assign(k_count, Eigen::MatrixXd::Zero(d, d));
      p.log_likelihood = 0;
      const auto [j0, j1] = chunk_range(n, c);
      Eigen::MatrixXd logp;
      Eigen::VectorXd lse;
      Eigen::MatrixXf xr(d, kBlock), s(d, d);
      for (Eigen::Index j = j0; j < j1; j += kBlock) {
        const Eigen::Index b = std::min(kBlock, j1 - j);
        const auto x = samples.middleCols(j, b);
        block_log_densities(f, x, logp, lse);
        p.log_likelihood += lse.sum();
        for (int k = 0; k < k_count; ++k) {
          const Eigen::RowVectorXd r = (logp.row(k) - lse.transpose()).array().exp().matrix();
          const double rk = r.sum();
          if (!(rk > 1e-30)) continue;  // contributes nothing representable
          p.nk(k) += rk;
          xr.leftCols(b).noalias() = x * r.cast<float>().asDiagonal();
          s.noalias() = xr.leftCols(b) * x.transpose();
          p.sum[k] += s.cast<double>();
        }
      }
    });
    Partial total = std::move(partials[0]);
    for (int c = 1; c < kChunks; ++c) {  // fixed order
      total.nk += partials[c].nk;
      total.log_likelihood += partials[c].log_likelihood;
      for (int k = 0; k < k_count; ++k) total.sum[k] += partials[c].sum[k];
    }
    partials[0] = Partial{};
    Eigen::VectorXd weights(k_count);
    std::vector<Eigen::MatrixXd> covs(k_count);
    for (int k = 0; k < k_count; ++k) {
      weights(k) = std::max(total.nk(k), 1e-12 * double(n));
      if (total.nk(k) < d) {
        covs[k] = gmm.covariances[k];  // too few samples for a full covariance
      } else {
        covs[k] = total.sum[k] / total.nk(k) + options.regularization * Eigen::MatrixXd::Identity(d, d);
      }
    }
    gmm = make_gaussian_mixture(std::move(weights), std::move(covs), "train_gaussian_mixture");
    if (options.on_iteration) options.on_iteration(it, total.log_likelihood / double(n));
  }
  return gmm;
}

void write_gaussian_mixture(const std::filesystem::path& path, const GaussianMixture& gmm) {
  const int d = gmm.dim(), k_count = gmm.size();
  if (k_count < 1 || gmm.weights.size() != k_count)
    throw Error("write_gaussian_mixture: empty or inconsistent mixture");
  BinaryWriter w;
  w.write_pod<std::uint32_t>(static_cast<std::uint32_t>(d));
  w.write_pod<std::uint32_t>(static_cast<std::uint32_t>(k_count));
  w.write_vector<double>(std::span<const double>(gmm.weights.data(), static_cast<std::size_t>(k_count)));
  std::vector<double> covs;
  covs.reserve(static_cast<std::size_t>(k_count) * d * d);
  for (const auto& c : gmm.covariances) covs.insert(covs.end(), c.data(), c.data() + c.size());
  w.write_vector<double>(covs);
  write_binary_file(path, kFormat, kVersion, w);
}

GaussianMixture read_gaussian_mixture(const std::filesystem::path& path) {
  BinaryReader r = read_binary_file(path, kFormat, kVersion);
  const auto d = r.read_pod<std::uint32_t>();
  const auto k_count = r.read_pod<std::uint32_t>();
  if (d < 1 || d > 4096) r.fail("header", "dimension " + std::to_string(d) + " out of range 1-4096");
  if (k_count < 1 || k_count > 100000) r.fail("header", "component count " + std::to_string(k_count) + " out of range");
  const std::vector<double> w = r.read_vector<double>(k_count, "weights");
  const std::vector<double> covs = r.read_vector<double>(std::int64_t{k_count} * d * d, "covariances");
  r.expect_end();
  Eigen::VectorXd weights = Eigen::Map<const Eigen::VectorXd>(w.data(), k_count);
  std::vector<Eigen::MatrixXd> cov(k_count);
  for (std::uint32_t k = 0; k < k_count; ++k)
    cov[k] = Eigen::Map<const Eigen::MatrixXd>(covs.data() + std::size_t{k} * d * d, d, d);
  return make_gaussian_mixture(std::move(weights), std::move(cov), path.string());
}

}  // namespace mrf3d
