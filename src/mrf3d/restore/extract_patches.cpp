#include "mrf3d/restore/extract_patches.h"

#include <algorithm>
#include <random>
#include <string>

#include "mrf3d/util/error.h"

namespace mrf3d {

Eigen::MatrixXf extract_patches(const std::vector<Eigen::MatrixXf>& images, const PatchExtraction& options, Rng& rng) {
  const int p = options.patch_size;
  if (p < 1) throw Error("extract_patches: patch size must be >= 1, got " + std::to_string(p));
  // Cumulative position counts, so that one uniform draw picks an image in proportion to its positions.
  std::vector<std::uint64_t> cumulative;
  cumulative.reserve(images.size());
  std::uint64_t total = 0;
  for (const auto& im : images) {
    if (im.rows() >= p && im.cols() >= p)
      total += static_cast<std::uint64_t>(im.rows() - p + 1) * static_cast<std::uint64_t>(im.cols() - p + 1);
    cumulative.push_back(total);
  }
  const Eigen::Index count = static_cast<Eigen::Index>(options.count);
  Eigen::MatrixXf patches(p * p, count);
  if (count == 0) return patches;
  if (total == 0)
    throw Error("extract_patches: no image holds a whole " + std::to_string(p) + "x" + std::to_string(p) + " patch");
  std::uniform_int_distribution<std::uint64_t> pick(0, total - 1);
  for (Eigen::Index j = 0; j < count; ++j) {
    const std::uint64_t u = pick(rng);
    const auto it = std::upper_bound(cumulative.begin(), cumulative.end(), u);
    const std::size_t i = static_cast<std::size_t>(it - cumulative.begin());
    const std::uint64_t local = u - (i == 0 ? 0 : cumulative[i - 1]);
    const Eigen::MatrixXf& im = images[i];
    const Eigen::Index ny = im.rows() - p + 1;
    const Eigen::Index y0 = static_cast<Eigen::Index>(local % static_cast<std::uint64_t>(ny));
    const Eigen::Index x0 = static_cast<Eigen::Index>(local / static_cast<std::uint64_t>(ny));
    Eigen::Map<Eigen::MatrixXf>(patches.col(j).data(), p, p) = im.block(y0, x0, p, p);
  }
  if (options.remove_dc) patches.rowwise() -= patches.colwise().mean();
  return patches;
}

}  // namespace mrf3d
