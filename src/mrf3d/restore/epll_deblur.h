#pragma once
// Exact EPLL non-blind deconvolution (Zoran & Weiss 2011; seed ch. 5: eqs. 5.5–5.9, 5.16–5.19): half-quadratic
// splitting of  λ/2 ‖k ∗ x − y‖² + β/2 Σ_i ‖P_i x − z_i‖² − Σ_i log p(z_i)  with an increasing β.
//   z-step: epll_z_step (epll_steps.h) — dominant Gaussian per patch (brute force over all K, or the
//           EpllOptions::select_components hook, exactly as epll_denoise), Wiener filter, DC put back;
//   x-step: (λ KᵀK + β W) x = λ Kᵀ y + β Σ_i P_iᵀ z_i  solved by FFT (fft_deconvolve_step, seed eq. 5.19) on a
//           symmetrically padded, periodic-continuous extension against ringing (seed §5.3.4, after Liu & Jia 2008),
//           followed by a few conjugate-gradient iterations on the exact non-circular model (default 20).
//
// Schedule (epll_deblur_options), from Zoran & Weiss's deblurring demo (EPLLhalfQuadraticSplitDeblur called as
// EPLLhalfQuadraticSplitDeblur(y, 64/noiseSD^2, K, 8, 50*[1 2 4 8 16 32 64], 1, ...) with noiseSD = 0.01):
//   λ = d / σ²  (d = p² = 64: lambda_factor 0, as for denoising),
//   β ∈ 50 · {1, 2, 4, 8, 16, 32, 64}, one z/x iteration each.
// The demo's β are absolute values tuned for its 1 % noise; here they are kept in the EpllOptions convention
// β = factor / σ² with factor = 50 · 0.01² · 2^j = 0.005 · 2^j, so that at σ = 0.01 (2.55 on the 0–255 scale, the
// demo's and the evaluation's setting) the schedule is the demo's exactly, and at other σ it scales with the noise
// variance like the denoising schedule. Differences from the demo, all deliberate: the demo pads the observation by
// the kernel radius (replicate + edgetaper) and solves the x-step with BiCG (tolerance 1e-6, ≤ 2500 iterations) on a
// 'valid' convolution model; here the blur model is blur_image's symmetric boundary and the solve is by FFT (the
// seed's choice), see EpllDeblurOptions. The result is not clamped (the demo clamps to [0, 1] at the end).
#include <Eigen/Core>

#include "mrf3d/restore/blur_kernel.h"
#include "mrf3d/restore/epll_denoise.h"
#include "mrf3d/restore/fft_deconvolution.h"
#include "mrf3d/restore/gaussian_mixture.h"

namespace mrf3d {

// The Zoran–Weiss deblurring schedule above: beta_factors 0.005 · {1, 2, 4, 8, 16, 32, 64}, one iteration per β,
// λ = d / σ²; hooks empty (exact selection).
EpllOptions epll_deblur_options();

// How the deconvolution x-step is solved.
struct EpllDeconvolutionOptions {
  FftDeconvolutionOptions fft;  // boundary extension and padding of the FFT solve (default: symmetric, kernel size)
  // Conjugate-gradient iterations after each FFT solve on the exact model (true per-pixel patch counts,
  // symmetric-boundary blur as blur_image), warm-started from the FFT solution; 0 = FFT alone. The FFT solve is
  // exact only for circular blur and uniform weights: on 128² Set12 crops with 1 % noise and K = 10, FFT alone is
  // 1.5–5 dB worse over the whole image than FFT + 20 CG iterations (border band 3–6 dB, and for the 27×27 kernel
  // also 1–4 dB in the interior); 100 iterations are no better than 20 (the early stop regularises the small-β
  // stages). 20 iterations cost about 0.1 s per x-step on a 128² image with a 19×19 kernel (direct convolution).
  int cg_iterations = 20;
};

// Deblurs a grey image blurred by a known kernel with white Gaussian noise of standard deviation sigma added.
//
// Inputs:
//   blurred  H×W observation y = k ∗ x + n on the scale of the prior ([0, 1] in restore/); H, W ≥ p; finite
//   kernel   the blur (blur_kernel.h), not larger than the image
//   sigma    noise standard deviation on the same scale (0.01 for 1 % noise), > 0
//   gmm      zero-mean patch prior with d = p²
//   options  schedule and hooks (epll_deblur_options() for the Zoran–Weiss deblurring demo; EpllOptions' defaults
//            are the denoising schedule and are not meant for deblurring); select_components / on_z_step /
//            on_iteration / keep_components work as in epll_denoise
//   x_step   how the x-step is solved
// Outputs:
//   returns      the deblurred image (H×W), not clamped; the first z-step starts from x = y
//   diagnostics  optional timings (x_step_seconds includes the FFT / CG solves) and chosen components
// Throws mrf3d::Error on σ ≤ 0, an image smaller than a patch, non-finite pixels, an empty prior or one whose
// dimension is not a square, and mrf3d::InputError(kernel.source, ...) for a kernel larger than the image.
Eigen::MatrixXf epll_deblur(const Eigen::MatrixXf& blurred, const BlurKernel& kernel, float sigma,
                            const GaussianMixture& gmm, const EpllOptions& options = epll_deblur_options(),
                            const EpllDeconvolutionOptions& x_step = {}, EpllDiagnostics* diagnostics = nullptr);

// Per-pixel number of overlapping p×p patches covering each pixel of an H×W image (p² in the interior when H, W ≥
// 2p − 1, fewer near the border): the W of the x-step.
Eigen::MatrixXf patch_count_image(int height, int width, int patch_size);

}  // namespace mrf3d
