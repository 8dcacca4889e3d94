#include "mrf3d/restore/epll_component_index.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <numeric>
#include <random>
#include <string>

#include "mrf3d/restore/filter_sparse_cost_volume.h"
#include "mrf3d/util/binary_file.h"
#include "mrf3d/util/error.h"
#include "mrf3d/util/fnv1a_hash.h"

namespace mrf3d {

namespace {

constexpr char kFormat[] = "mrf3d-epll-index";
constexpr std::uint32_t kVersion = 2;  // 2: trees with compact split rows (1 still read)

bool same_beta(double a, double b) { return std::fabs(a - b) <= 1e-6 * std::max(std::fabs(a), std::fabs(b)); }

}  // namespace

std::uint64_t fingerprint_gaussian_mixture(const GaussianMixture& gmm) {
  // This basis (one digit short of FNV's) is what every index file's stored fingerprint was made with: kept.
  std::uint64_t h = 1469598103934665603ull;
  auto mix = [&](const void* data, std::size_t size) { h = fnv1a64(data, size, h); };
  const std::uint32_t d = static_cast<std::uint32_t>(gmm.dim()), k = static_cast<std::uint32_t>(gmm.size());
  mix(&d, sizeof d);
  mix(&k, sizeof k);
  mix(gmm.weights.data(), sizeof(double) * static_cast<std::size_t>(gmm.weights.size()));
  for (const auto& c : gmm.covariances) mix(c.data(), sizeof(double) * static_cast<std::size_t>(c.size()));
  return h;
}

std::filesystem::path default_epll_index_path(const std::filesystem::path& prior) {
  std::filesystem::path p = prior;
  p.replace_extension(".epll-index");
  return p;
}

std::vector<EpllIndexTrainingSet> collect_epll_index_training_sets(const std::vector<Eigen::MatrixXf>& clean_images,
                                                                   const GaussianMixture& gmm,
                                                                   const EpllIndexCollection& options) {
  if (clean_images.empty()) throw Error("EPLL index: no training images");
  if (options.sigmas.empty()) throw Error("EPLL index: no noise levels");
  for (double s : options.sigmas)
    if (!(s > 0) || !std::isfinite(s)) throw Error("EPLL index: noise levels must be positive");
  if (options.patches_per_tree == 0) throw Error("EPLL index: patches_per_tree must be >= 1");
  const int d = gmm.dim();
  const int p = static_cast<int>(std::lround(std::sqrt(double(d))));
  // Distinct β and the number of z-steps feeding each.
  std::vector<double> betas;
  std::vector<std::size_t> calls;
  for (double s : options.sigmas)
    for (double f : options.epll.beta_factors) {
      const double sf = static_cast<float>(s);  // epll_denoise takes σ as a float
      const double beta = f / (sf * sf);
      auto it = std::find_if(betas.begin(), betas.end(), [&](double b) { return same_beta(b, beta); });
      const std::size_t steps = clean_images.size() * static_cast<std::size_t>(options.epll.iterations_per_beta);
      if (it == betas.end()) {
        betas.push_back(beta);
        calls.push_back(steps);
      } else {
        calls[static_cast<std::size_t>(it - betas.begin())] += steps;
      }
    }
  std::vector<EpllIndexTrainingSet> sets(betas.size());
  std::vector<std::vector<float>> data(betas.size());
  for (std::size_t b = 0; b < betas.size(); ++b) sets[b].beta = betas[b];
  std::uint64_t run = 0, call = 0;
  for (double sigma : options.sigmas)
    for (const Eigen::MatrixXf& clean : clean_images) {
      Rng noise_rng = derive_rng(options.seed, 2 * run);
      std::normal_distribution<float> noise(0.0f, static_cast<float>(sigma));
      Eigen::MatrixXf noisy = clean;
      for (Eigen::Index i = 0; i < noisy.size(); ++i) noisy(i) += noise(noise_rng);
      EpllOptions epll = options.epll;
      epll.select_components = nullptr;
      epll.keep_components = false;
      epll.on_z_step = [&](const Eigen::MatrixXf& x, const EpllStage& stage, const std::vector<std::int32_t>& k) {
        const auto it = std::find_if(betas.begin(), betas.end(), [&](double bb) { return same_beta(bb, stage.beta); });
        if (it == betas.end()) return;
        const auto b = static_cast<std::size_t>(it - betas.begin());
        const std::size_t quota = (options.patches_per_tree + calls[b] - 1) / calls[b];
        const int ny = static_cast<int>(x.rows()) - p + 1;
        const std::size_t n = k.size();
        Rng rng = derive_rng(options.seed, 2 * (call++) + 1);
        std::vector<std::int32_t> pick(n);
        std::iota(pick.begin(), pick.end(), 0);
        const std::size_t take = std::min(quota, n);
        for (std::size_t i = 0; i < take; ++i) {
          std::uniform_int_distribution<std::size_t> u(i, n - 1);
          std::swap(pick[i], pick[u(rng)]);
        }
        pick.resize(take);
        std::sort(pick.begin(), pick.end());
        for (std::int32_t idx : pick) {
          const int x0 = idx / ny, y0 = idx % ny;
          const std::size_t at = data[b].size();
          data[b].resize(at + static_cast<std::size_t>(d));
          float* row = data[b].data() + at;
          float sum = 0;
          for (int dx = 0; dx < p; ++dx)
            for (int dy = 0; dy < p; ++dy) sum += row[dx * p + dy] = x(y0 + dy, x0 + dx);
          const float m = sum / static_cast<float>(d);
          for (int j = 0; j < d; ++j) row[j] -= m;
          sets[b].labels.push_back(k[static_cast<std::size_t>(idx)]);
        }
      };
      epll_denoise(noisy, static_cast<float>(sigma), gmm, epll);
      ++run;
      if (options.on_run) options.on_run();
    }
  for (std::size_t b = 0; b < sets.size(); ++b) {
    const auto n = static_cast<Eigen::Index>(sets[b].labels.size());
    if (n == 0) throw Error("EPLL index: no training patch was collected for beta " + std::to_string(sets[b].beta));
    sets[b].patches = Eigen::Map<const RowMatrixXf>(data[b].data(), n, d);
    data[b] = {};
  }
  std::vector<std::size_t> order(sets.size());
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return sets[a].beta < sets[b].beta; });
  std::vector<EpllIndexTrainingSet> sorted;
  for (std::size_t i : order) sorted.push_back(std::move(sets[i]));
  return sorted;
}

void EpllComponentIndex::reset() { *this = EpllComponentIndex(); }

void EpllComponentIndex::train(const GaussianMixture& gmm, const std::vector<EpllIndexTrainingSet>& sets,
                               const EpllIndexTraining& options) {
  if (sets.empty()) throw Error("EPLL index: no training sets");
  reset();
  std::vector<std::size_t> order(sets.size());
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return sets[a].beta < sets[b].beta; });
  Rng rng(options.seed);
  for (std::size_t i : order) {
    const EpllIndexTrainingSet& set = sets[i];
    if (set.patches.cols() != gmm.dim())
      throw Error("EPLL index: training patches have " + std::to_string(set.patches.cols()) + " values, the prior " +
                  std::to_string(gmm.dim()));
    const GmmSplitProposer proposer(gmm, set.beta, options.proposer);
    LinearSplitTree tree;
    tree.train(set.patches, set.labels, gmm.size(), proposer, options.tree, rng);
    betas_.push_back(set.beta);
    trees_.push_back(std::move(tree));
    if (options.on_tree) options.on_tree();
  }
  components_ = gmm.size();
  dim_ = gmm.dim();
  fingerprint_ = fingerprint_gaussian_mixture(gmm);
}

int EpllComponentIndex::nearest_tree(double beta) const {
  if (empty()) throw Error("EPLL index: the index is empty (train or load it first)");
  int best = 0;
  double best_gap = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < betas_.size(); ++i) {
    const double gap = std::fabs(std::log(betas_[i]) - std::log(beta));
    if (gap < best_gap) {
      best_gap = gap;
      best = static_cast<int>(i);
    }
  }
  return best;
}

void EpllComponentIndex::search(const RowMatrixXf& patches, const Eigen::VectorXf& means, int ny, double beta,
                                const EpllIndexSearch& options, std::vector<std::int32_t>& components) const {
  search(patches, means, ny, beta, options, 1, components);
}

void EpllComponentIndex::search(const RowMatrixXf& patches, const Eigen::VectorXf& means, int ny, double beta,
                                const EpllIndexSearch& options, int top, std::vector<std::int32_t>& candidates,
                                std::vector<float>* costs) const {
  const LinearSplitTree& t = trees_[static_cast<std::size_t>(nearest_tree(beta))];
  const Eigen::Index n = patches.rows();
  if (patches.cols() != dim_) throw Error("EPLL index: patches have the wrong dimension");
  if (means.size() != n || ny < 1 || n % ny != 0) throw Error("EPLL index: patch grid size mismatch");
  if (top < 1 || top > components_)
    throw Error("EPLL index: shortlist size " + std::to_string(top) + " is not in 1.." + std::to_string(components_));
  const auto m = static_cast<std::size_t>(top);
  std::vector<std::int32_t> leaf(static_cast<std::size_t>(n));
  t.leaf_indices(patches, leaf);
  candidates.resize(static_cast<std::size_t>(n) * m);
  if (costs) costs->assign(static_cast<std::size_t>(n) * m, 0.0f);
  if (!options.pairwise) {
    tbb::parallel_for(tbb::blocked_range<Eigen::Index>(0, n, 1024), [&](const tbb::blocked_range<Eigen::Index>& r) {
      for (Eigen::Index i = r.begin(); i < r.end(); ++i) {
        const LeafDistribution dist = t.leaf_distribution(leaf[static_cast<std::size_t>(i)]);
        std::int32_t* out = candidates.data() + static_cast<std::size_t>(i) * m;
        const std::size_t listed = std::min(dist.classes.size(), m);
        std::copy(dist.classes.begin(), dist.classes.begin() + static_cast<std::ptrdiff_t>(listed), out);
        if (costs)
          for (std::size_t j = 0; j < listed; ++j)
            (*costs)[static_cast<std::size_t>(i) * m + j] = -dist.probabilities[j];
        // Fewer classes than m: the lowest component ids the leaf does not list (their φ is 0).
        std::size_t filled = listed;
        for (std::int32_t k = 0; filled < m && k < components_; ++k)
          if (std::find(dist.classes.begin(), dist.classes.end(), k) == dist.classes.end()) out[filled++] = k;
      }
    });
    return;
  }
  // Sparse unary volume −φ over the patch grid, seen as an nx × ny row-major image (row x0, column y0).
  const int nx = static_cast<int>(n / ny);
  const int per_leaf = std::max(1, options.leaf_classes);
  SparseCostVolume volume;
  volume.num_labels = components_;
  volume.offsets.resize(static_cast<std::size_t>(n) + 1);
  volume.offsets[0] = 0;
  for (Eigen::Index i = 0; i < n; ++i) {
    const LeafDistribution dist = t.leaf_distribution(leaf[static_cast<std::size_t>(i)]);
    const std::size_t listed = std::min<std::size_t>(dist.classes.size(), static_cast<std::size_t>(per_leaf));
    for (std::size_t j = 0; j < listed; ++j) {
      volume.labels.push_back(dist.classes[j]);
      volume.costs.push_back(-dist.probabilities[j]);
    }
    volume.offsets[static_cast<std::size_t>(i) + 1] = static_cast<std::int32_t>(volume.labels.size());
  }
  const Eigen::Map<const RowMatrixXf> guide(means.data(), nx, ny);
  const CostVolumeTopLabels result = filter_sparse_cost_volume_top(guide, volume, {options.radius, options.epsilon},
                                                                   options.tile, options.tile_labels, top);
  std::copy(result.labels.begin(), result.labels.end(), candidates.begin());
  if (costs) std::copy(result.costs.begin(), result.costs.end(), costs->begin());
}

void EpllComponentIndex::save(const std::filesystem::path& path) const {
  if (empty()) throw Error(path.string() + ": cannot save an empty EPLL index");
  BinaryWriter out;
  out.write_pod<std::uint32_t>(static_cast<std::uint32_t>(components_));
  out.write_pod<std::uint32_t>(static_cast<std::uint32_t>(dim_));
  out.write_pod<std::uint64_t>(fingerprint_);
  out.write_pod<std::uint32_t>(static_cast<std::uint32_t>(trees_.size()));
  for (std::size_t i = 0; i < trees_.size(); ++i) {
    out.write_pod<double>(betas_[i]);
    trees_[i].write(out);
  }
  write_binary_file(path, kFormat, kVersion, out);
}

EpllComponentIndex EpllComponentIndex::load(const std::filesystem::path& path, const GaussianMixture& prior) {
  std::uint32_t version = 0;
  BinaryReader in = read_binary_file(path, kFormat, 1, kVersion, version);
  const auto layout = LinearSplitTree::split_row_layout(version, 2);
  EpllComponentIndex index;
  const auto k = in.read_pod<std::uint32_t>();
  const auto d = in.read_pod<std::uint32_t>();
  const auto fp = in.read_pod<std::uint64_t>();
  const auto count = in.read_pod<std::uint32_t>();
  if (static_cast<int>(k) != prior.size() || static_cast<int>(d) != prior.dim())
    in.fail("header", "index built for a prior with K = " + std::to_string(k) + ", d = " + std::to_string(d) +
                          ", but the prior has K = " + std::to_string(prior.size()) +
                          ", d = " + std::to_string(prior.dim()));
  if (fp != fingerprint_gaussian_mixture(prior))
    in.fail("header", "index built for another prior (fingerprint differs); rebuild it with mrf3d gmm index");
  if (count == 0 || count > 4096) in.fail("header", "tree count " + std::to_string(count) + " is invalid");
  for (std::uint32_t i = 0; i < count; ++i) {
    const std::string where = "tree " + std::to_string(i);
    const auto beta = in.read_pod<double>();
    if (!(beta > 0) || !std::isfinite(beta)) in.fail(where, "beta is not positive");
    if (i > 0 && !(beta > index.betas_.back())) in.fail(where, "betas are not ascending");
    LinearSplitTree t = LinearSplitTree::read(in, where, layout);
    if (t.dim() != static_cast<int>(d) || t.num_classes() != static_cast<int>(k))
      in.fail(where, "tree dimension or class count differs from the header");
    index.betas_.push_back(beta);
    index.trees_.push_back(std::move(t));
  }
  in.expect_end();
  index.components_ = static_cast<int>(k);
  index.dim_ = static_cast<int>(d);
  index.fingerprint_ = fp;
  return index;
}

}  // namespace mrf3d
