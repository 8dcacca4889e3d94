#pragma once
// The x-step of half-quadratic splitting for non-blind deconvolution with a patch prior (seed §5.3.4 eq. 5.17-5.19;
// Zoran & Weiss 2011): with the z-step's patch estimates z_i fixed, minimise over the image x
//   λ ‖k ∗ x − y‖² + β Σ_i ‖P_i x − z_i‖²
// where P_i extracts patch i. Σ_i ‖P_i x − z_i‖² = Σ_p w_p (x_p − z̄_p)² + const, with w_p the number of patches
// covering pixel p and z̄_p the average of their estimates of p (Σ_i P_iᵀ z_i divided by w_p), so the normal
// equations are
//   (λ Kᵀ K + β W) x = λ Kᵀ y + β W z̄,   W = diag(w).
// fft_deconvolve_step solves them in the Fourier domain (Yang et al. 2009, as the seed does); it is exact when the
// blur is circular and w is uniform. solve_deconvolution_step_cg is the exact conjugate-gradient reference for any
// w and any boundary convention. Images are Eigen::MatrixXf, rows = height.
#include <Eigen/Core>

#include "mrf3d/restore/blur_kernel.h"

namespace mrf3d {

struct FftDeconvolutionOptions {
  // kCircular: no padding, the exact solution of the circular model. kReplicate / kSymmetric: y and z̄ are extended
  // by `pad` pixels on every side with that convention, the extension is cross-faded (raised cosine) into the
  // extension of the opposite edge so the padded image is periodic and continuous (after Liu & Jia 2008: the FFT's
  // wrap-around then meets no edge and rings far less), the circular problem is solved on the padded grid
  // (rounded up to a size with prime factors 2, 3, 5, 7) and the result is cropped back to H×W.
  ImageBoundary boundary = ImageBoundary::kSymmetric;
  int pad = -1;  // padding per side in pixels, ≥ 0; −1: the kernel's larger dimension
};

// Inputs:
//   y       H×W blurred observation, finite
//   kernel  blur kernel k (blur_kernel.h), not larger than y
//   zbar    H×W patch-average image z̄, finite
//   weight  H×W patch count per pixel w ≥ 0, finite, not all 0 when β > 0 (64 in the interior for 8×8 patches)
//   lambda  data weight λ > 0
//   beta    prior weight β ≥ 0
// Output: H×W, x = F⁻¹[(λ conj(K) Y + β w̄ Z̄) / (λ|K|² + β w̄)] with w̄ = max(weight). Where the weight is not
// uniform (image borders, where fewer patches overlap) this is an approximation: the pull towards z̄ has the
// interior strength everywhere (z̄ itself is the correct per-pixel target); use solve_deconvolution_step_cg, or
// start it from this result, where the exact solution matters. Frequencies where the denominator vanishes
// (β w̄ = 0 and K = 0) are set to 0. FFTW single precision; plans are made once per size (FFTW_ESTIMATE) under a
// mutex and shared, so concurrent calls are safe.
// Throws mrf3d::Error if the sizes differ (naming them), a value is not finite, weight < 0, λ ≤ 0, β < 0 or
// pad < −1, and mrf3d::InputError(kernel.source, ...) if the kernel is larger than y.
Eigen::MatrixXf fft_deconvolve_step(const Eigen::MatrixXf& y, const BlurKernel& kernel, const Eigen::MatrixXf& zbar,
                                    const Eigen::MatrixXf& weight, float lambda, float beta,
                                    const FftDeconvolutionOptions& options = {});

struct DeconvolutionCgOptions {
  ImageBoundary boundary = ImageBoundary::kSymmetric;  // convention of K (blur_image / blur_image_adjoint)
  int max_iterations = 1000;                           // CG iterations at most, ≥ 1
  double tolerance = 1e-7;  // stop when ‖residual‖ ≤ tolerance · ‖right-hand side‖
};

// Inputs: y, kernel, zbar, weight, lambda, beta as for fft_deconvolve_step; initial: the starting x (H×W, e.g. the
// FFT solution), or empty (0×0) to start from y; options: boundary, iteration cap and tolerance.
// Output: x solving (λ Kᵀ K + β W) x = λ Kᵀ y + β W z̄ with K = blur_image(·, kernel, options.boundary), by conjugate
// gradients in double precision (the operator is applied directly in the image domain, O(H W kh kw) per iteration).
// iterations_used, if given, receives the number of iterations run.
// Throws as fft_deconvolve_step, and mrf3d::Error if initial has the wrong size or the options are invalid.
Eigen::MatrixXf solve_deconvolution_step_cg(const Eigen::MatrixXf& y, const BlurKernel& kernel,
                                            const Eigen::MatrixXf& zbar, const Eigen::MatrixXf& weight, float lambda,
                                            float beta, const Eigen::MatrixXf& initial = Eigen::MatrixXf(),
                                            const DeconvolutionCgOptions& options = {}, int* iterations_used = nullptr);

}  // namespace mrf3d
