#include "mrf3d/restore/blur_kernel.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <charconv>
#include <cmath>
#include <fstream>
#include <sstream>
#include <vector>

#include "mrf3d/util/error.h"

namespace mrf3d {

namespace {

void check_fits(const BlurKernel& kernel, Eigen::Index rows, Eigen::Index cols) {
  if (kernel.weights.size() == 0) throw InputError(kernel.source, "", "the kernel is empty");
  if (kernel.weights.rows() > rows || kernel.weights.cols() > cols)
    throw InputError(kernel.source, "",
                     "the " + std::to_string(kernel.weights.cols()) + "x" + std::to_string(kernel.weights.rows()) +
                         " kernel is larger than the " + std::to_string(cols) + "x" + std::to_string(rows) + " image");
}

}  // namespace

// Index i (any integer) mapped into [0, n) by the boundary convention.
int map_boundary_index(int i, int n, ImageBoundary boundary) {
  if (i >= 0 && i < n) return i;
  switch (boundary) {
    case ImageBoundary::kCircular: {
      const int m = i % n;
      return m < 0 ? m + n : m;
    }
    case ImageBoundary::kReplicate:
      return i < 0 ? 0 : n - 1;
    case ImageBoundary::kSymmetric: {
      const int period = 2 * n;
      int m = i % period;
      if (m < 0) m += period;
      return m < n ? m : period - 1 - m;
    }
  }
  return 0;
}

BlurKernel make_blur_kernel(const Eigen::MatrixXf& weights, const std::string& source) {
  if (weights.size() == 0) throw InputError(source, "", "the kernel is empty");
  double sum = 0.0;
  for (Eigen::Index j = 0; j < weights.cols(); ++j) {
    for (Eigen::Index i = 0; i < weights.rows(); ++i) {
      const float v = weights(i, j);
      const std::string where = "row " + std::to_string(i + 1) + ", column " + std::to_string(j + 1);
      if (!std::isfinite(v)) throw InputError(source, where, "kernel entry is not finite");
      if (v < 0.0f) throw InputError(source, where, "kernel entry " + std::to_string(v) + " is negative");
      sum += v;
    }
  }
  if (!(std::abs(sum - 1.0) <= 1e-3))
    throw InputError(source, "", "kernel sums to " + std::to_string(sum) + ", not 1 (tolerance 1e-3)");
  BlurKernel kernel{(weights.cast<double>() / sum).cast<float>(), source};
  return kernel;
}

BlurKernel parse_blur_kernel(std::string_view text, const std::string& source) {
  std::vector<std::vector<float>> rows;
  int line_no = 0;
  std::size_t pos = 0;
  while (pos < text.size()) {
    std::size_t end = text.find('\n', pos);
    if (end == std::string_view::npos) end = text.size();
    const std::string_view line = text.substr(pos, end - pos);
    pos = end + 1;
    ++line_no;
    std::vector<float> row;
    std::size_t i = 0;
    while (i < line.size()) {
      while (i < line.size() && (line[i] == ' ' || line[i] == '\t' || line[i] == '\r' || line[i] == ',')) ++i;
      if (i >= line.size()) break;
      std::size_t j = i;
      while (j < line.size() && line[j] != ' ' && line[j] != '\t' && line[j] != '\r' && line[j] != ',') ++j;
      const std::string_view token = line.substr(i, j - i);
      float v = 0.0f;
      const auto [ptr, ec] = std::from_chars(token.data(), token.data() + token.size(), v);
      if (ec != std::errc() || ptr != token.data() + token.size())
        throw InputError(source, "line " + std::to_string(line_no),
                         "'" + std::string(token.substr(0, 40)) + "' is not a number");
      row.push_back(v);
      i = j;
    }
    if (row.empty()) continue;
    if (!rows.empty() && row.size() != rows.front().size())
      throw InputError(source, "line " + std::to_string(line_no),
                       "row has " + std::to_string(row.size()) + " values, the first row has " +
                           std::to_string(rows.front().size()));
    rows.push_back(std::move(row));
  }
  if (rows.empty()) throw InputError(source, "", "no kernel rows");
  Eigen::MatrixXf weights(static_cast<Eigen::Index>(rows.size()), static_cast<Eigen::Index>(rows.front().size()));
  for (std::size_t r = 0; r < rows.size(); ++r)
    for (std::size_t c = 0; c < rows[r].size(); ++c) weights(r, c) = rows[r][c];
  return make_blur_kernel(weights, source);
}

BlurKernel read_blur_kernel(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path.string(), "", "cannot open the kernel file");
  std::ostringstream buffer;
  buffer << in.rdbuf();
  if (in.bad()) throw InputError(path.string(), "", "cannot read the kernel file");
  return parse_blur_kernel(buffer.str(), path.string());
}

template <class Scalar>
Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic> blur_image(
    const Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic>& image, const BlurKernel& kernel,
    ImageBoundary boundary) {
  using Mat = Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic>;
  check_fits(kernel, image.rows(), image.cols());
  const int h = static_cast<int>(image.rows());
  const int w = static_cast<int>(image.cols());
  const int kh = static_cast<int>(kernel.weights.rows());
  const int kw = static_cast<int>(kernel.weights.cols());
  const int before_r = kh - 1 - kernel.centre_row();
  const int before_c = kw - 1 - kernel.centre_col();
  // x_ext(u, v) = x(map(u − before_r), map(v − before_c)); y(i, j) = Σ k(a, b) x_ext(i + kh−1−a, j + kw−1−b).
  Mat ext(h + kh - 1, w + kw - 1);
  for (int v = 0; v < ext.cols(); ++v) {
    const int src_c = map_boundary_index(v - before_c, w, boundary);
    for (int u = 0; u < ext.rows(); ++u) ext(u, v) = image(map_boundary_index(u - before_r, h, boundary), src_c);
  }
  const Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic> k = kernel.weights.cast<Scalar>();
  Mat out(h, w);
  tbb::parallel_for(tbb::blocked_range<int>(0, w, 8), [&](const tbb::blocked_range<int>& cols) {
    for (int j = cols.begin(); j < cols.end(); ++j) {
      auto o = out.col(j);
      o.setZero();
      for (int b = 0; b < kw; ++b)
        for (int a = 0; a < kh; ++a)
          if (k(a, b) != Scalar(0)) o += k(a, b) * ext.col(j + kw - 1 - b).segment(kh - 1 - a, h);
    }
  });
  return out;
}

template <class Scalar>
Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic> blur_image_adjoint(
    const Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic>& image, const BlurKernel& kernel,
    ImageBoundary boundary) {
  using Mat = Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic>;
  check_fits(kernel, image.rows(), image.cols());
  const int h = static_cast<int>(image.rows());
  const int w = static_cast<int>(image.cols());
  const int kh = static_cast<int>(kernel.weights.rows());
  const int kw = static_cast<int>(kernel.weights.cols());
  const int before_r = kh - 1 - kernel.centre_row();
  const int before_c = kw - 1 - kernel.centre_col();
  const Mat k = kernel.weights.cast<Scalar>();
  // Transpose of the gather above: z_ext(i + kh−1−a, j + kw−1−b) += k(a, b) y(i, j), then fold z_ext through map.
  Mat ext = Mat::Zero(h + kh - 1, w + kw - 1);
  tbb::parallel_for(tbb::blocked_range<int>(0, static_cast<int>(ext.cols()), 8),
                    [&](const tbb::blocked_range<int>& cols) {
                      for (int v = cols.begin(); v < cols.end(); ++v) {
                        auto e = ext.col(v);
                        for (int b = 0; b < kw; ++b) {
                          const int j = v - (kw - 1 - b);
                          if (j < 0 || j >= w) continue;
                          for (int a = 0; a < kh; ++a)
                            if (k(a, b) != Scalar(0)) e.segment(kh - 1 - a, h) += k(a, b) * image.col(j);
                        }
                      }
                    });
  Mat out = Mat::Zero(h, w);
  for (int v = 0; v < ext.cols(); ++v) {
    const int dst_c = map_boundary_index(v - before_c, w, boundary);
    for (int u = 0; u < ext.rows(); ++u) out(map_boundary_index(u - before_r, h, boundary), dst_c) += ext(u, v);
  }
  return out;
}

template Eigen::MatrixXf blur_image<float>(const Eigen::MatrixXf&, const BlurKernel&, ImageBoundary);
template Eigen::MatrixXd blur_image<double>(const Eigen::MatrixXd&, const BlurKernel&, ImageBoundary);
template Eigen::MatrixXf blur_image_adjoint<float>(const Eigen::MatrixXf&, const BlurKernel&, ImageBoundary);
template Eigen::MatrixXd blur_image_adjoint<double>(const Eigen::MatrixXd&, const BlurKernel&, ImageBoundary);

}  // namespace mrf3d
