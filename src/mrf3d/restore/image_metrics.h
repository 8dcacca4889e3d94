#pragma once
// Image quality metrics on grey images (Eigen::MatrixXf, rows = y), e.g. restore/ images in [0, 1] with peak 1.
#include <Eigen/Core>

namespace mrf3d {

// Peak signal-to-noise ratio 10 log10(peak² / MSE) in dB over all pixels.
//
// Inputs:
//   reference, test  same-size non-empty matrices
//   peak             the largest possible value (1 for [0, 1] images, 255 for 8-bit values)
// Output: PSNR in dB; +infinity when the images are identical.
// Throws mrf3d::Error on a size mismatch or empty input.
double compute_psnr(const Eigen::MatrixXf& reference, const Eigen::MatrixXf& test, double peak = 1.0);

// Mean structural similarity (Wang, Bovik, Sheikh & Simoncelli 2004) as in their reference ssim_index.m:
// an 11×11 Gaussian window (σ = 1.5, normalised weights), C1 = (0.01 peak)², C2 = (0.03 peak)², the SSIM map at every
// position where the whole window fits ("valid"), averaged. No down-sampling.
//
// Inputs:
//   reference, test  same-size matrices, at least 11×11
//   peak             dynamic range L
// Output: mean SSIM, 1 for identical images.
// Throws mrf3d::Error on a size mismatch or images smaller than the window.
double compute_ssim(const Eigen::MatrixXf& reference, const Eigen::MatrixXf& test, double peak = 1.0);

}  // namespace mrf3d
