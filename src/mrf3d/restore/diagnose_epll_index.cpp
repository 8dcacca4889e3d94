#include "mrf3d/restore/diagnose_epll_index.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <random>
#include <string>

#include "mrf3d/restore/epll_z_step_by_component.h"
#include "mrf3d/util/error.h"

namespace mrf3d {

namespace {
// One recorded z-step of a test image.
struct TestStep {
  double beta;                       // stage β
  RowMatrixXf patches;               // whole grid, DC removed
  Eigen::VectorXf means;             // patch means
  int ny;                            // grid rows
  std::vector<std::int32_t> labels;  // exact k*
};
}  // namespace

EpllIndexDiagnosisTable diagnose_epll_index(const GaussianMixture& gmm, const std::vector<Eigen::MatrixXf>& train,
                                            const std::vector<Eigen::MatrixXf>& test,
                                            const EpllIndexDiagnosis& options) {
  if (train.empty() || test.empty()) throw Error("EPLL index diagnosis: needs training and test images");
  if (options.depths.empty() && options.training_sizes.empty()) throw Error("EPLL index diagnosis: no rows asked");
  int top = 1;
  for (int m : options.shortlist_sizes) {
    if (m < 1 || m > gmm.size())
      throw Error("EPLL index diagnosis: shortlist size " + std::to_string(m) + " is not in 1.." +
                  std::to_string(gmm.size()));
    top = std::max(top, m);
  }
  std::size_t max_size = options.depths.empty() ? 0 : options.patches_per_tree;
  for (std::size_t s : options.training_sizes) max_size = std::max(max_size, s);
  EpllIndexCollection col;
  col.sigmas = {options.sigma};
  col.patches_per_tree = std::max<std::size_t>(1, max_size);
  col.epll = options.epll;
  col.seed = options.seed;
  const std::vector<EpllIndexTrainingSet> sets = collect_epll_index_training_sets(train, gmm, col);

  const int p = static_cast<int>(std::lround(std::sqrt(double(gmm.dim()))));
  std::vector<TestStep> steps;
  for (std::size_t i = 0; i < test.size(); ++i) {
    Rng rng = derive_rng(options.seed ^ 0x5eedULL, i);
    std::normal_distribution<float> noise(0.0f, static_cast<float>(options.sigma));
    Eigen::MatrixXf noisy = test[i];
    for (Eigen::Index j = 0; j < noisy.size(); ++j) noisy(j) += noise(rng);
    EpllOptions epll = options.epll;
    epll.select_components = nullptr;
    epll.on_z_step = [&](const Eigen::MatrixXf& x, const EpllStage& stage, const std::vector<std::int32_t>& k) {
      TestStep s;
      s.beta = stage.beta;
      extract_grid_patches(x, p, s.patches, s.means);
      s.ny = static_cast<int>(x.rows()) - p + 1;
      s.labels = k;
      steps.push_back(std::move(s));
    };
    epll_denoise(noisy, static_cast<float>(options.sigma), gmm, epll);
  }
  EpllIndexDiagnosisTable table;
  for (const auto& s : steps) table.test_patches += static_cast<std::int64_t>(s.labels.size());

  auto subset = [&](std::size_t n, std::uint64_t salt) {
    std::vector<EpllIndexTrainingSet> out;
    for (std::size_t b = 0; b < sets.size(); ++b) {
      const EpllIndexTrainingSet& s = sets[b];
      const std::size_t total = s.labels.size(), take = std::min(n, total);
      std::vector<std::size_t> idx(total);
      std::iota(idx.begin(), idx.end(), 0);
      Rng rng = derive_rng(options.seed + salt, b);
      for (std::size_t i = 0; i < take; ++i) {
        std::uniform_int_distribution<std::size_t> u(i, total - 1);
        std::swap(idx[i], idx[u(rng)]);
      }
      idx.resize(take);
      std::sort(idx.begin(), idx.end());
      EpllIndexTrainingSet t;
      t.beta = s.beta;
      t.patches.resize(static_cast<Eigen::Index>(take), s.patches.cols());
      for (std::size_t i = 0; i < take; ++i) {
        t.patches.row(static_cast<Eigen::Index>(i)) = s.patches.row(static_cast<Eigen::Index>(idx[i]));
        t.labels.push_back(s.labels[idx[i]]);
      }
      out.push_back(std::move(t));
    }
    return out;
  };
  auto score = [&](int depth, std::size_t n) {
    EpllIndexTraining tr = options.training;
    tr.tree.max_depth = depth;
    tr.seed = options.seed;
    tr.on_tree = nullptr;
    EpllComponentIndex index;
    index.train(gmm, subset(n, 7), tr);
    EpllIndexDiagnosisRow row{depth, n, 0, 0, {}, {}};
    const std::size_t n_sizes = options.shortlist_sizes.size();
    std::int64_t hit_u = 0, hit_p = 0;
    std::vector<std::int64_t> cover_u(n_sizes, 0), cover_p(n_sizes, 0);
    std::vector<std::int32_t> got;
    // Rank of k* among the top candidates (top = k* not among them); the top-m lists are prefixes of the top list.
    const auto count = [&](const TestStep& s, std::int64_t& hit, std::vector<std::int64_t>& cover) {
      const auto m = static_cast<std::size_t>(top);
      for (std::size_t i = 0; i < s.labels.size(); ++i) {
        std::size_t rank = 0;
        while (rank < m && got[i * m + rank] != s.labels[i]) ++rank;
        hit += rank == 0;
        for (std::size_t c = 0; c < n_sizes; ++c)
          cover[c] += rank < static_cast<std::size_t>(options.shortlist_sizes[c]);
      }
    };
    for (const TestStep& s : steps) {
      EpllIndexSearch search = options.search;
      search.pairwise = false;
      index.search(s.patches, s.means, s.ny, s.beta, search, top, got);
      count(s, hit_u, cover_u);
      search.pairwise = true;
      index.search(s.patches, s.means, s.ny, s.beta, search, top, got);
      count(s, hit_p, cover_p);
    }
    const double total = double(std::max<std::int64_t>(1, table.test_patches));
    row.accuracy_unary = double(hit_u) / total;
    row.accuracy_pairwise = double(hit_p) / total;
    for (std::size_t c = 0; c < n_sizes; ++c) {
      row.coverage_unary.push_back(double(cover_u[c]) / total);
      row.coverage_pairwise.push_back(double(cover_p[c]) / total);
    }
    table.rows.push_back(row);
  };
  for (int depth : options.depths) score(depth, options.patches_per_tree);
  for (std::size_t n : options.training_sizes) score(options.training.tree.max_depth, n);
  return table;
}

}  // namespace mrf3d
