#pragma once
// Blur (point-spread) kernels for non-blind deconvolution: reading a kernel from text (the Levin et al. 2009 kernels
// in $MRF3D_DATA/images/kernels_levin09/levin09_k*.txt), validating it, and blurring an image with it under a
// stated boundary convention. Images here are Eigen::MatrixXf with rows = height, cols = width.
#include <Eigen/Core>
#include <filesystem>
#include <string>
#include <string_view>

namespace mrf3d {

// How an image continues past its border, for blur_image and the x-step solvers.
enum class ImageBoundary {
  kCircular,   // periodic: x(−1) = x(n−1); the exact model of an FFT solve
  kReplicate,  // edge pixel repeated: x(−1) = x(−2) = x(0)
  kSymmetric,  // mirrored with the edge repeated (MATLAB 'symmetric'): x(−1) = x(0), x(−2) = x(1)
};

// Index i (any integer) mapped into [0, n) by the boundary convention.
int map_boundary_index(int i, int n, ImageBoundary boundary);

struct BlurKernel {
  Eigen::MatrixXf weights;  // kh×kw, finite, ≥ 0, sums to 1 (renormalised exactly after validation)
  std::string source;       // where it came from (a file name), for error messages
  int centre_row() const noexcept { return static_cast<int>(weights.rows()) / 2; }  // kh/2: MATLAB conv2 'same'
  int centre_col() const noexcept { return static_cast<int>(weights.cols()) / 2; }  // kw/2
};

// Inputs: weights (kh×kw); source names it in errors. Output: the validated kernel, divided by its sum.
// Throws mrf3d::InputError(source, "row i, column j" or "", problem) if it is empty, has a non-finite or negative
// entry, or its sum differs from 1 by more than 1e-3 (a kernel that does not sum to 1 changes the image's
// brightness and is taken to be the wrong file, not silently rescaled).
BlurKernel make_blur_kernel(const Eigen::MatrixXf& weights, const std::string& source);

// Inputs: text of whitespace-separated numbers, one kernel row per non-blank line, top row first; source names it.
// Output: make_blur_kernel of the matrix. Throws mrf3d::InputError(source, "line n", problem) for a token that is
// not a number, rows of different lengths, no rows, and whatever make_blur_kernel rejects.
BlurKernel parse_blur_kernel(std::string_view text, const std::string& source);

// Reads the file at path and parses it (parse_blur_kernel, source = path). Throws mrf3d::InputError if it cannot be
// read.
BlurKernel read_blur_kernel(const std::filesystem::path& path);

// Inputs:
//   image     H×W, rows = height (float or double)
//   kernel    a validated kernel, not larger than the image in either direction
//   boundary  how the image continues past its border
// Output: H×W, (k ∗ x)(i, j) = Σ_{a,b} k(a, b) x(i + ca − a, j + cb − b) with (ca, cb) the kernel centre and
// out-of-range indices mapped by `boundary` (true convolution, the kernel flipped: MATLAB conv2(x, k, 'same') in
// the interior). Direct O(H W kh kw), columns split across TBB tasks.
// Throws mrf3d::InputError(kernel.source, "", problem) if the kernel is larger than the image.
template <class Scalar>
Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic> blur_image(
    const Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic>& image, const BlurKernel& kernel,
    ImageBoundary boundary = ImageBoundary::kSymmetric);

// The adjoint (transpose) of blur_image with the same kernel and boundary: ⟨blur_image(x), y⟩ = ⟨x, this(y)⟩ for all
// x, y. In the interior it is correlation with k; near the border the contributions of the padded pixels are folded
// back onto the pixels they copy. Same inputs and errors as blur_image.
template <class Scalar>
Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic> blur_image_adjoint(
    const Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic>& image, const BlurKernel& kernel,
    ImageBoundary boundary = ImageBoundary::kSymmetric);

}  // namespace mrf3d
