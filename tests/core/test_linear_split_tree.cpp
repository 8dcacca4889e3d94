#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <Eigen/Eigenvalues>
#include <Eigen/QR>
#include <cstdio>
#include <cstring>

#include "mrf3d/core/linear_split_tree.h"
#include "mrf3d/util/error.h"
#include "synthetic.h"
#include "test_data.h"

using namespace mrf3d;
using namespace mrf3d::test;
namespace fs = std::filesystem;

namespace {

std::vector<std::int32_t> predict(const LinearSplitTree& t, const RowMatrixXf& x) {
  std::vector<std::int32_t> out(static_cast<std::size_t>(x.rows()));
  t.predict_top1(x, out);
  return out;
}

std::vector<std::uint8_t> tree_bytes(const LinearSplitTree& t) {
  BinaryWriter w;
  t.write(w);
  return w.bytes();
}

// The version-1 payload (kDenseSplitRows: every split normal as dim() floats), written here from the public
// accessors as the earlier write() laid it out, so that old files are known to stay readable.
std::vector<std::uint8_t> dense_layout_bytes(const LinearSplitTree& t) {
  BinaryWriter w;
  w.write_pod<std::uint32_t>(static_cast<std::uint32_t>(t.dim()));
  w.write_pod<std::uint32_t>(static_cast<std::uint32_t>(t.num_classes()));
  w.write_pod<std::int32_t>(t.root());
  w.write_vector<float>(t.split_biases());
  const RowMatrixXf weights = t.split_weights();
  w.write_vector<float>(std::span<const float>(weights.data(), static_cast<std::size_t>(weights.size())));
  w.write_vector<std::int32_t>(t.left_children());
  w.write_vector<std::int32_t>(t.right_children());
  w.write_vector<std::int32_t>(t.leaf_sizes());
  std::vector<std::int32_t> offsets{0}, classes;
  std::vector<float> probabilities;
  for (int l = 0; l < t.num_leaves(); ++l) {
    const LeafDistribution d = t.leaf_distribution(l);
    classes.insert(classes.end(), d.classes.begin(), d.classes.end());
    probabilities.insert(probabilities.end(), d.probabilities.begin(), d.probabilities.end());
    offsets.push_back(static_cast<std::int32_t>(classes.size()));
  }
  w.write_vector<std::int32_t>(offsets);
  w.write_vector<std::int32_t>(classes);
  w.write_vector<float>(probabilities);
  return w.bytes();
}

// Toy version of the seed's Algorithm 4 proposer: pick two components by weight, one eigenvector of each by
// eigenvalue, w = ±λ1 e1 ∓ λ2 e2 (eq. 5.23), b ~ N(0, σ_b²) (the seed uses σ_b = 1 for its patch scale).
class ToyGmmProposer final : public SplitProposer {
 public:
  ToyGmmProposer(std::vector<double> weights, std::vector<Eigen::MatrixXf> eigenvectors,
                 std::vector<Eigen::VectorXf> eigenvalues, int num_candidates, float sigma_b)
      : weights_(std::move(weights)),
        eigenvectors_(std::move(eigenvectors)),
        eigenvalues_(std::move(eigenvalues)),
        num_candidates_(num_candidates),
        sigma_b_(sigma_b) {}

  void propose(const NodeSamples&, Rng& rng, std::vector<SplitCandidate>& out) const override {
    std::discrete_distribution<int> pick_component(weights_.begin(), weights_.end());
    std::normal_distribution<float> gauss(0.0f, sigma_b_);
    std::bernoulli_distribution flip(0.5);
    for (int c = 0; c < num_candidates_; ++c) {
      const int k1 = pick_component(rng);
      int k2 = pick_component(rng);
      while (k2 == k1) k2 = pick_component(rng);
      auto pick_direction = [&](int k, float& lambda) {
        const Eigen::VectorXf& ev = eigenvalues_[static_cast<std::size_t>(k)];
        std::discrete_distribution<int> pick(ev.data(), ev.data() + ev.size());
        const int i = pick(rng);
        lambda = ev[i];
        Eigen::VectorXf e = eigenvectors_[static_cast<std::size_t>(k)].col(i);
        return flip(rng) ? Eigen::VectorXf(-e) : e;
      };
      float l1 = 0, l2 = 0;
      const Eigen::VectorXf e1 = pick_direction(k1, l1);
      const Eigen::VectorXf e2 = pick_direction(k2, l2);
      out.push_back({l1 * e1 - l2 * e2, gauss(rng)});
    }
  }

 private:
  std::vector<double> weights_;                // π_k
  std::vector<Eigen::MatrixXf> eigenvectors_;  // columns: eigenvectors of Σ_k
  std::vector<Eigen::VectorXf> eigenvalues_;   // eigenvalues of Σ_k
  int num_candidates_;                         // candidates per node
  float sigma_b_;                              // spread of the offsets
};

}  // namespace

TEST(LinearSplitTree, SeparatesAHyperplane) {
  // Two classes on either side of a random hyperplane in 10-d, with a thin margin (points within 0.05σ dropped).
  // Measured without the margin: ≈ 0.98 at depth 12; with random Gaussian directions only: ≈ 0.94.
  Rng rng(7);
  const int d = 10;
  const Eigen::VectorXf w = gaussian_vector(d, rng).normalized();
  const Dataset train = hyperplane_data(6000, d, w, 0.3f, 0.05f, rng);
  const Dataset test = hyperplane_data(4000, d, w, 0.3f, 0.05f, rng);
  LinearSplitTreeOptions options;
  options.optimize_threshold = true;
  RandomObliqueSplitProposer proposer(
      {.num_directions = 32, .thresholds_per_direction = 1, .mean_difference_directions = 8});
  LinearSplitTree tree;
  tree.train(train.x, train.labels, 2, proposer, options, rng);
  EXPECT_LE(tree.depth(), 12);
  EXPECT_EQ(tree.num_leaves(), tree.num_splits() + 1);
  const double acc = accuracy(test.labels, predict(tree, test.x));
  std::printf("hyperplane tree: held-out accuracy %.4f, depth %d\n", acc, tree.depth());
  EXPECT_GT(acc, 0.99) << "depth " << tree.depth() << ", " << tree.num_leaves() << " leaves";
  // Leaves are normalised class frequencies, most probable first.
  for (int l = 0; l < tree.num_leaves(); ++l) {
    const LeafDistribution dist = tree.leaf_distribution(l);
    ASSERT_FALSE(dist.classes.empty());
    float sum = 0;
    for (std::size_t e = 0; e < dist.probabilities.size(); ++e) {
      sum += dist.probabilities[e];
      if (e > 0) {
        EXPECT_GE(dist.probabilities[e - 1], dist.probabilities[e]);
      }
    }
    EXPECT_NEAR(sum, 1.0f, 1e-5f);
  }
}

TEST(LinearSplitTree, ProposerThresholdsAloneAlsoLearn) {
  // Without threshold optimisation the random proposer's own offsets are used (seed behaviour).
  Rng rng(8);
  const int d = 10;
  const Eigen::VectorXf w = gaussian_vector(d, rng).normalized();
  const Dataset train = hyperplane_data(4000, d, w, 0.0f, 0.1f, rng);
  const Dataset test = hyperplane_data(2000, d, w, 0.0f, 0.1f, rng);
  RandomObliqueSplitProposer proposer(
      {.num_directions = 32, .thresholds_per_direction = 8, .mean_difference_directions = 8});
  LinearSplitTree tree;
  tree.train(train.x, train.labels, 2, proposer, {}, rng);
  EXPECT_GT(accuracy(test.labels, predict(tree, test.x)), 0.97);
}

TEST(LinearSplitTree, GmmPrincipalDirectionProposer) {
  // Four zero-mean Gaussians in 16-d, each with a distinct strong 3-d subspace (variance 1 + s²), as in the
  // EPLL prior. Labels are the generating component; compare the tree with the Bayes classifier.
  Rng rng(11);
  const int d = 16, K = 4, strong = 3;
  // Patch-like amplitude (weak directions σ = 0.02, strong ≈ 0.4): γ acts on projections in these units.
  const float s2 = 400.0f, scale = 0.02f;
  const Eigen::MatrixXf q = Eigen::HouseholderQR<Eigen::MatrixXf>(Eigen::MatrixXf::NullaryExpr(d, d, [&] {
                              return gaussian_vector(1, rng)[0];
                            })).householderQ();
  std::vector<Eigen::MatrixXf> vecs;
  std::vector<Eigen::VectorXf> vals;
  std::vector<Eigen::MatrixXf> sqrt_cov;
  std::vector<Eigen::MatrixXf> inv_cov;
  for (int k = 0; k < K; ++k) {
    Eigen::MatrixXf e = q.middleCols(k * strong, strong);
    Eigen::MatrixXf cov = scale * scale * (Eigen::MatrixXf::Identity(d, d) + s2 * e * e.transpose());
    Eigen::SelfAdjointEigenSolver<Eigen::MatrixXf> es(cov);
    vecs.push_back(es.eigenvectors());
    vals.push_back(es.eigenvalues());
    sqrt_cov.push_back(es.operatorSqrt());
    inv_cov.push_back(cov.inverse());
  }
  auto sample = [&](int n) {
    Dataset data{RowMatrixXf(n, d), std::vector<std::int32_t>(static_cast<std::size_t>(n))};
    std::uniform_int_distribution<int> pick(0, K - 1);
    for (int i = 0; i < n; ++i) {
      const int k = pick(rng);
      data.x.row(i) = (sqrt_cov[static_cast<std::size_t>(k)] * gaussian_vector(d, rng)).transpose();
      data.labels[static_cast<std::size_t>(i)] = k;
    }
    return data;
  };
  const Dataset train = sample(sanitized() ? 4000 : 8000);
  const Dataset test = sample(4000);
  // Bayes: equal weights and determinants, so argmin_k xᵀΣ_k⁻¹x.
  std::vector<std::int32_t> bayes(test.labels.size());
  for (Eigen::Index i = 0; i < test.x.rows(); ++i) {
    const Eigen::VectorXf x = test.x.row(i).transpose();
    float best = std::numeric_limits<float>::infinity();
    for (int k = 0; k < K; ++k) {
      const float m = x.dot(inv_cov[static_cast<std::size_t>(k)] * x);
      if (m < best) {
        best = m;
        bayes[static_cast<std::size_t>(i)] = k;
      }
    }
  }
  const double bayes_acc = accuracy(test.labels, bayes);
  ASSERT_GT(bayes_acc, 0.97) << "the test's covariances should make the task achievable";

  ToyGmmProposer proposer(std::vector<double>(K, 1.0 / K), vecs, vals, 64, scale);
  LinearSplitTreeOptions options;
  options.gamma = 0.5f;
  LinearSplitTree tree;
  tree.train(train.x, train.labels, K, proposer, options, rng);
  const double acc = accuracy(test.labels, predict(tree, test.x));
  std::printf("GMM index tree: accuracy %.4f, Bayes %.4f, depth %d, %d leaves\n", acc, bayes_acc, tree.depth(),
              tree.num_leaves());
  EXPECT_GT(acc, 0.95) << "Bayes " << bayes_acc;
  EXPECT_GT(acc, bayes_acc - 0.04) << "Bayes " << bayes_acc;
}

TEST(LinearSplitTree, GammaBalancesTheRootSplit) {
  // Class 0 (20 %) is a tight cluster at x0 = 0; classes 1 and 2 (40 % each) are mixed, x0 ~ U[5, 10].
  // Information gain alone isolates class 0 (a 20/80 split); the balance term prefers a split near the mean.
  auto root_balance = [](float gamma, std::uint64_t seed) {
    Rng rng(seed);
    const int n = 2000, d = 3;
    Dataset data{RowMatrixXf(n, d), std::vector<std::int32_t>(n)};
    std::normal_distribution<float> small(0.0f, 0.05f);
    std::uniform_real_distribution<float> wide(5.0f, 10.0f);
    for (int i = 0; i < n; ++i) {
      const int c = i < n / 5 ? 0 : 1 + (i % 2);
      data.labels[static_cast<std::size_t>(i)] = c;
      data.x(i, 0) = c == 0 ? small(rng) : wide(rng);
      data.x(i, 1) = small(rng);
      data.x(i, 2) = small(rng);
    }
    LinearSplitTreeOptions options;
    options.gamma = gamma;
    options.max_depth = 1;
    RandomObliqueSplitProposer proposer({.num_directions = 32, .thresholds_per_direction = 4, .nonzeros = 1});
    LinearSplitTree tree;
    tree.train(data.x, data.labels, 3, proposer, options, rng);
    EXPECT_EQ(tree.num_splits(), 1);
    EXPECT_NEAR(tree.split_weights().row(0).norm(), 1.0f, 1e-5f);
    const std::int32_t left = tree.leaf_sizes()[0], right = tree.leaf_sizes()[1];
    return static_cast<double>(std::min(left, right)) / (left + right);
  };
  double plain = 0, balanced = 0;
  for (std::uint64_t seed = 1; seed <= 4; ++seed) {
    plain += root_balance(0.0f, seed) / 4;
    balanced += root_balance(0.5f, seed) / 4;
  }
  EXPECT_NEAR(plain, 0.2, 0.03);
  EXPECT_GT(balanced, plain + 0.1);
}

TEST(LinearSplitTree, DeterministicForSeedAndThreadCount) {
  Rng data_rng(3);
  RowMatrixXf means = RowMatrixXf::NullaryExpr(6, 64, [&] { return gaussian_vector(1, data_rng)[0]; }) * 0.4f;
  const Dataset data = gaussian_classes(means, sanitized() ? 700 : 1200, data_rng);  // ≥ 4096 rows: parallel paths
  RandomObliqueSplitProposer proposer({.num_directions = 32, .thresholds_per_direction = 2});
  auto train = [&](int threads, std::uint64_t seed, bool optimize) {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, static_cast<std::size_t>(threads));
    Rng rng(seed);
    LinearSplitTreeOptions options;
    options.optimize_threshold = optimize;
    options.max_eval_samples = 3000;
    options.max_depth = 8;
    LinearSplitTree tree;
    tree.train(data.x, data.labels, 6, proposer, options, rng);
    return tree_bytes(tree);
  };
  for (bool optimize : {false, true}) {
    const auto a = train(1, 42, optimize);
    EXPECT_EQ(a, train(1, 42, optimize));
    EXPECT_EQ(a, train(4, 42, optimize));
    EXPECT_NE(a, train(4, 43, optimize));
  }
}

TEST(LinearSplitTree, SaveLoadRoundTrip) {
  Rng rng(5);
  RowMatrixXf means = RowMatrixXf::NullaryExpr(4, 8, [&] { return gaussian_vector(1, rng)[0]; });
  const Dataset data = gaussian_classes(means, 200, rng);
  RandomObliqueSplitProposer proposer;
  LinearSplitTreeOptions options;
  options.max_leaf_classes = 2;
  LinearSplitTree tree;
  tree.train(data.x, data.labels, 4, proposer, options, rng);
  for (int l = 0; l < tree.num_leaves(); ++l) EXPECT_LE(tree.leaf_distribution(l).classes.size(), 2u);

  const fs::path dir = fresh_temp_dir("tree_roundtrip");
  tree.save(dir / "t.bin");
  const LinearSplitTree back = LinearSplitTree::load(dir / "t.bin");
  EXPECT_EQ(tree_bytes(tree), tree_bytes(back));
  EXPECT_EQ(back.depth(), tree.depth());
  std::vector<std::int32_t> la(data.labels.size()), lb(data.labels.size());
  tree.leaf_indices(data.x, la);
  back.leaf_indices(data.x, lb);
  EXPECT_EQ(la, lb);
  EXPECT_EQ(predict(tree, data.x), predict(back, data.x));
  for (Eigen::Index i = 0; i < 20; ++i)
    EXPECT_EQ(tree.leaf_index(std::span<const float>(data.x.row(i).data(), 8)), la[static_cast<std::size_t>(i)]);
  fs::remove_all(dir);
}

// The batch routing (rows interleaved in groups) reaches the same leaf as routing each row alone, for a row count
// that is no multiple of the group and for rows with an outer stride.
TEST(LinearSplitTree, BatchRoutingEqualsSingleRouting) {
  Rng rng(15);
  RowMatrixXf means = RowMatrixXf::NullaryExpr(6, 8, [&] { return gaussian_vector(1, rng)[0]; });
  const Dataset data = gaussian_classes(means, 203, rng);
  RandomObliqueSplitProposer proposer;
  LinearSplitTree tree;
  tree.train(data.x, data.labels, 6, proposer, LinearSplitTreeOptions{}, rng);
  ASSERT_GT(tree.depth(), 2);
  RowMatrixXf wide = RowMatrixXf::Zero(data.x.rows(), 11);
  wide.leftCols(8) = data.x;
  for (const Eigen::Index rows : {Eigen::Index{1}, Eigen::Index{7}, Eigen::Index{13}, data.x.rows()}) {
    std::vector<std::int32_t> batch(static_cast<std::size_t>(rows)), strided(batch.size());
    tree.leaf_indices(data.x.topRows(rows), batch);
    tree.leaf_indices(wide.topLeftCorner(rows, 8), strided);
    for (Eigen::Index i = 0; i < rows; ++i) {
      const int single = tree.leaf_index(std::span<const float>(data.x.row(i).data(), 8));
      EXPECT_EQ(batch[static_cast<std::size_t>(i)], single) << "row " << i;
      EXPECT_EQ(strided[static_cast<std::size_t>(i)], single) << "row " << i;
    }
  }
}

// Routing a split by its non-zeros only (sparse directions, as the retrieval forests use) reaches exactly the leaf
// the full projection reaches: a reference router here takes the dense dot product in the documented summation
// order (8 lanes, a fixed tree, then the tail) over every coordinate, zeros included. Dimensions with and without a
// tail; dense directions (the fallback) too; the training rows, whose projections sit closest to the thresholds.
TEST(LinearSplitTree, SparseRoutingEqualsDenseProjection) {
  auto dense_leaf = [](const LinearSplitTree& t, const float* x) {
    std::int32_t code = t.root();
    const int d = t.dim();
    const RowMatrixXf weights = t.split_weights();  // a copy: hold it while pointing into it
    while (code >= 0) {
      const float* w = weights.row(code).data();
      float acc[8] = {0, 0, 0, 0, 0, 0, 0, 0};
      int j = 0;
      for (; j + 8 <= d; j += 8)
        for (int k = 0; k < 8; ++k) acc[k] += w[j + k] * x[j + k];
      float tail = 0.0f;
      for (; j < d; ++j) tail += w[j] * x[j];
      const float s = ((((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7]))) + tail) +
                      t.split_biases()[static_cast<std::size_t>(code)];
      code = s >= 0.0f ? t.right_children()[static_cast<std::size_t>(code)]
                       : t.left_children()[static_cast<std::size_t>(code)];
    }
    return -1 - code;
  };
  struct Case {
    int dim, nonzeros;
  };
  for (const Case c : {Case{128, 8}, Case{21, 3}, Case{21, 0}}) {
    Rng rng(40 + static_cast<std::uint64_t>(c.dim + c.nonzeros));
    RowMatrixXf means = RowMatrixXf::NullaryExpr(5, c.dim, [&] { return gaussian_vector(1, rng)[0]; });
    const Dataset data = gaussian_classes(means, 120, rng);
    RandomObliqueSplitOptions so;
    so.nonzeros = c.nonzeros;
    const RandomObliqueSplitProposer proposer(so);
    LinearSplitTreeOptions to;
    to.max_depth = 10;
    LinearSplitTree tree;
    tree.train(data.x, data.labels, 5, proposer, to, rng);
    ASSERT_GT(tree.depth(), 3);
    if (c.nonzeros > 0) {  // the sparse path is the one exercised: every direction has that few non-zeros
      for (int s = 0; s < tree.num_splits(); ++s)
        ASSERT_LE((tree.split_weights().row(s).array() != 0.0f).count(), c.nonzeros);
    }
    RowMatrixXf x(2 * data.x.rows(), c.dim);
    x.topRows(data.x.rows()) = data.x;
    x.bottomRows(data.x.rows()) =
        RowMatrixXf::NullaryExpr(data.x.rows(), c.dim, [&] { return gaussian_vector(1, rng)[0]; });
    std::vector<std::int32_t> batch(static_cast<std::size_t>(x.rows()));
    tree.leaf_indices(x, batch);
    for (Eigen::Index i = 0; i < x.rows(); ++i) {
      const int want = dense_leaf(tree, x.row(i).data());
      ASSERT_EQ(tree.leaf_index_unchecked(x.row(i).data()), want) << "dim " << c.dim << " row " << i;
      ASSERT_EQ(batch[static_cast<std::size_t>(i)], want) << "dim " << c.dim << " row " << i;
    }
  }
}

// A tree file in the current layout (compact split rows) and in version 1's (dense rows) load to the same tree —
// same normals, biases, leaves and routing — for sparse directions (8 of 128, as retrieval's) and dense ones; the
// compact file of the sparse tree is several times smaller.
TEST(LinearSplitTree, BothSplitRowLayoutsLoadTheSameTree) {
  for (const int nonzeros : {8, 0}) {
    Rng rng(70 + static_cast<std::uint64_t>(nonzeros));
    RowMatrixXf means = RowMatrixXf::NullaryExpr(5, 128, [&] { return gaussian_vector(1, rng)[0]; });
    const Dataset data = gaussian_classes(means, 100, rng);
    RandomObliqueSplitOptions so;
    so.nonzeros = nonzeros;
    const RandomObliqueSplitProposer proposer(so);
    LinearSplitTree tree;
    tree.train(data.x, data.labels, 5, proposer, {}, rng);
    ASSERT_GT(tree.num_splits(), 3);
    const fs::path dir = fresh_temp_dir("tree_layouts");
    tree.save(dir / "compact.bin");
    write_bytes(dir / "dense.bin", encode_binary_container("mrf3d.linear_split_tree", 1, dense_layout_bytes(tree)));
    const LinearSplitTree compact = LinearSplitTree::load(dir / "compact.bin");
    const LinearSplitTree dense = LinearSplitTree::load(dir / "dense.bin");
    for (const LinearSplitTree* back : {&compact, &dense}) {
      EXPECT_EQ(tree_bytes(*back), tree_bytes(tree)) << "nonzeros " << nonzeros;
      EXPECT_EQ(back->split_weights(), tree.split_weights());
      std::vector<std::int32_t> want(static_cast<std::size_t>(data.x.rows())), got(want.size());
      tree.leaf_indices(data.x, want);
      back->leaf_indices(data.x, got);
      EXPECT_EQ(got, want);
    }
    if (nonzeros > 0) {
      EXPECT_LT(4 * fs::file_size(dir / "compact.bin"), fs::file_size(dir / "dense.bin"));
      // A sparse row's coordinate past the dimension is an error naming the split.
      std::vector<std::uint8_t> payload = tree_bytes(tree);
      BinaryReader r(payload, "payload");
      for (int k = 0; k < 3; ++k) r.read_pod<std::uint32_t>();
      r.read_vector<float>();
      r.read_vector<std::uint32_t>();
      const std::uint32_t outside = 128;
      std::memcpy(payload.data() + r.position() + 8, &outside, 4);
      write_bytes(dir / "bad.bin", encode_binary_container("mrf3d.linear_split_tree", 2, payload));
      try {
        LinearSplitTree::load(dir / "bad.bin");
        ADD_FAILURE() << "no error for a coordinate out of range";
      } catch (const InputError& e) {
        EXPECT_NE(std::string(e.what()).find("split 0"), std::string::npos) << e.what();
        EXPECT_NE(std::string(e.what()).find("out of range"), std::string::npos) << e.what();
      }
    }
    fs::remove_all(dir);
  }
}

TEST(LinearSplitTree, RejectsMalformedFiles) {
  Rng rng(6);
  RowMatrixXf means = RowMatrixXf::NullaryExpr(3, 4, [&] { return gaussian_vector(1, rng)[0]; });
  const Dataset data = gaussian_classes(means, 100, rng);
  RandomObliqueSplitProposer proposer;
  LinearSplitTree tree;
  tree.train(data.x, data.labels, 3, proposer, {}, rng);
  ASSERT_GT(tree.num_splits(), 1);
  const fs::path dir = fresh_temp_dir("tree_malformed");
  const fs::path good = dir / "good.bin", bad = dir / "bad.bin";
  tree.save(good);
  const std::vector<std::uint8_t> bytes = file_bytes(good);
  auto expect_error = [&](const std::string& needle) {
    try {
      LinearSplitTree::load(bad);
      FAIL() << "no error for " << needle;
    } catch (const InputError& e) {
      EXPECT_EQ(e.source(), bad.string());
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  write_bytes(bad, std::vector<std::uint8_t>(bytes.begin(), bytes.end() - 3));
  expect_error("truncated");
  std::vector<std::uint8_t> b = bytes;
  b[b.size() / 2] ^= 0x10;
  write_bytes(bad, b);
  expect_error("checksum");
  b = bytes;
  const std::size_t version_at = 8 + 4 + std::strlen("mrf3d.linear_split_tree");
  b[version_at] = 9;
  write_bytes(bad, b);
  expect_error("version 9");
  // A valid container with a broken structure: split 0's left child pointing at itself. The offset of the left
  // children is found by reading the compact layout's arrays in front of them.
  std::vector<std::uint8_t> payload = tree_bytes(tree);
  BinaryReader r(payload, "payload");
  for (int k = 0; k < 3; ++k) r.read_pod<std::uint32_t>();  // dim, classes, root
  r.read_vector<float>();                                   // biases
  r.read_vector<std::uint32_t>();                           // split counts
  r.read_vector<std::uint32_t>();                           // split coordinates
  r.read_vector<float>();                                   // split values
  const std::size_t left_at = r.position() + 8;
  const std::int32_t self = 0;
  std::memcpy(payload.data() + left_at, &self, 4);
  write_bytes(bad, encode_binary_container("mrf3d.linear_split_tree", 2, payload));
  expect_error("split 0");
  // The same break in a version-1 (dense rows) file is caught too.
  std::vector<std::uint8_t> dense = dense_layout_bytes(tree);
  const std::size_t ns = static_cast<std::size_t>(tree.num_splits());
  std::memcpy(dense.data() + 12 + (8 + 4 * ns) + (8 + 4 * ns * 4) + 8, &self, 4);
  write_bytes(bad, encode_binary_container("mrf3d.linear_split_tree", 1, dense));
  expect_error("split 0");
  fs::remove_all(dir);
}

TEST(LinearSplitTree, RejectsBadInput) {
  RowMatrixXf x = RowMatrixXf::Random(10, 3);
  std::vector<std::int32_t> labels(10, 0);
  labels[3] = 5;
  RandomObliqueSplitProposer proposer;
  LinearSplitTree tree;
  Rng rng(1);
  try {
    tree.train(x, labels, 2, proposer, {}, rng);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_EQ(e.source(), "labels");
    EXPECT_EQ(e.position(), "row 3");
  }
  labels[3] = 1;
  x(4, 1) = std::numeric_limits<float>::quiet_NaN();
  EXPECT_THROW(tree.train(x, labels, 2, proposer, {}, rng), InputError);
  x(4, 1) = 0;
  EXPECT_THROW(tree.train(x, std::span(labels).first(9), 2, proposer, {}, rng), InputError);
  LinearSplitTreeOptions bad;
  bad.max_depth = -1;
  EXPECT_THROW(tree.train(x, labels, 2, proposer, bad, rng), Error);
  std::vector<std::int32_t> rows = {0, 1, 10};
  EXPECT_THROW(tree.train(x, labels, 2, proposer, {}, rng, rows), InputError);
  EXPECT_THROW(tree.save(fresh_temp_dir("tree_empty") / "t.bin"), Error);  // still empty after failures
  tree.train(x, labels, 2, proposer, {}, rng);
  const float q[4] = {0, 0, 0, 0};
  EXPECT_THROW(tree.leaf_index(std::span<const float>(q, 4)), InputError);
  std::vector<std::int32_t> out(5);
  EXPECT_THROW(tree.predict_top1(RowMatrixXf::Zero(5, 4), out), InputError);
  EXPECT_THROW(tree.leaf_distribution(tree.num_leaves()), Error);
}

TEST(LinearSplitTree, PureAndTinyNodesBecomeLeaves) {
  RowMatrixXf x = RowMatrixXf::Random(50, 2);
  std::vector<std::int32_t> labels(50, 1);
  RandomObliqueSplitProposer proposer;
  LinearSplitTree tree;
  Rng rng(2);
  tree.train(x, labels, 3, proposer, {}, rng);
  EXPECT_EQ(tree.num_splits(), 0);
  EXPECT_EQ(tree.root(), -1);
  EXPECT_EQ(tree.leaf_distribution(0).classes[0], 1);
  EXPECT_EQ(tree.leaf_index(std::span<const float>(x.row(0).data(), 2)), 0);
  labels[0] = 0;
  LinearSplitTreeOptions options;
  options.min_samples_split = 51;
  tree.train(x, labels, 3, proposer, options, rng);
  EXPECT_EQ(tree.num_splits(), 0);
  EXPECT_EQ(tree.leaf_sizes()[0], 50);
}
