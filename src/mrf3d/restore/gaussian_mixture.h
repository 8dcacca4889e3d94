#pragma once
// The Gaussian-mixture patch prior of EPLL (Zoran & Weiss 2011): K zero-mean Gaussians with full covariances over
// d-dimensional vectors, in practice DC-removed 8×8 patches (d = 64, column-major inside the patch as MATLAB's
// im2col, values on the [0, 1] grey scale). As in Zoran & Weiss, every mean is fixed at 0: a patch minus its own mean
// is sign-symmetric, so the fitted means are ≈ 0 anyway and the prior is fully described by weights and covariances.
//
// Functions: make_gaussian_mixture (validate + eigen-decompose), train_gaussian_mixture (EM),
// write/read_gaussian_mixture (file format "mrf3d-gmm", version 1, in util/binary_file.h's container).
#include <Eigen/Core>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

namespace mrf3d {

// A zero-mean Gaussian mixture with each covariance's eigen-decomposition (Σ_k = U_k diag(λ_k) U_kᵀ), which EPLL
// uses to form (Σ_k + s I)⁻¹ for every noise level s without refactorising.
struct GaussianMixture {
  Eigen::VectorXd weights;                    // π_k, K entries, ≥ 0, summing to 1
  std::vector<Eigen::MatrixXd> covariances;   // Σ_k, K symmetric positive-definite d×d matrices
  std::vector<Eigen::VectorXd> eigenvalues;   // λ_k, ascending, all > 0
  std::vector<Eigen::MatrixXd> eigenvectors;  // U_k, orthonormal columns matching eigenvalues

  int dim() const noexcept { return covariances.empty() ? 0 : static_cast<int>(covariances[0].rows()); }  // d
  int size() const noexcept { return static_cast<int>(covariances.size()); }                              // K
};

// Builds a mixture from weights and covariances: checks them, normalises the weights to sum 1, symmetrises each
// covariance and computes the eigen-decompositions.
//
// Inputs:
//   weights      K ≥ 1 finite non-negative weights with a positive sum
//   covariances  K finite d×d matrices (d ≥ 1), symmetric up to rounding, positive definite
//   source       names the origin in error messages (a file name, "train_gaussian_mixture", …)
// Throws mrf3d::InputError(source, "component k", problem) on any violation.
GaussianMixture make_gaussian_mixture(Eigen::VectorXd weights, std::vector<Eigen::MatrixXd> covariances,
                                      const std::string& source);

// Options of train_gaussian_mixture.
struct GaussianMixtureTraining {
  int components = 200;          // K
  int iterations = 30;           // EM iterations (each one E-step + M-step)
  double regularization = 1e-6;  // ε added to every covariance's diagonal (variance on the [0, 1]² scale)
  std::uint64_t seed = 0;        // seed of the initialisation
  std::function<void(int iteration, double mean_log_likelihood)> on_iteration;  // called after each iteration
};

// Fits a zero-mean GMM to samples by expectation–maximisation.
//
// Initialisation (deterministic for a seed): K distinct samples drawn with an Rng seeded `seed` act as directions;
// every sample is assigned to the direction with the largest |cosine|; each group's scatter matrix (+ εI) and size
// give the initial covariance and weight (an empty group gets the overall covariance).
// E-step: per component the Cholesky factor L_k of Σ_k, Mahalanobis distances ‖L_k⁻¹ x‖² of a block of samples as
// one matrix product, log-sum-exp responsibilities. M-step: π_k = N_k / N, Σ_k = Σ_n r_nk x_n x_nᵀ / N_k + εI (means
// stay 0); a component whose N_k falls below d keeps its previous covariance. Blocks are processed in parallel
// (TBB) in a fixed number of chunks whose partial sums are added in chunk order, so the result does not depend on
// the thread count.
//
// Inputs:
//   samples  d×N matrix, one sample per column (N ≥ K, all finite)
//   options  see GaussianMixtureTraining
// Output: the fitted mixture.
// Throws mrf3d::Error if N < K, K < 1, or samples hold NaN/inf.
GaussianMixture train_gaussian_mixture(const Eigen::MatrixXf& samples, const GaussianMixtureTraining& options);

// Mean log-likelihood (1/N) Σ_n log Σ_k π_k N(x_n; 0, Σ_k) of samples (d×N) under a mixture.
double mean_log_likelihood(const GaussianMixture& gmm, const Eigen::MatrixXf& samples);

// Writes a mixture atomically: binary_file container "mrf3d-gmm" version 1; payload u32 d, u32 K, the K weights
// (f64 array) and the K covariances (one f64 array of K·d·d values, column-major). Eigen-decompositions are
// recomputed on reading. Throws mrf3d::Error if the file cannot be written.
void write_gaussian_mixture(const std::filesystem::path& path, const GaussianMixture& gmm);

// Reads a file written by write_gaussian_mixture. Throws mrf3d::InputError naming the file on a missing, truncated,
// corrupted or other-version file, or invalid contents.
GaussianMixture read_gaussian_mixture(const std::filesystem::path& path);

}  // namespace mrf3d
