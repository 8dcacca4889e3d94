#include "mrf3d/retrieval/shape_google_index.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <nanoflann.hpp>
#include <numeric>
#include <span>
#include <string>
#include <utility>

#include "mrf3d/util/binary_file.h"
#include "mrf3d/util/error.h"

namespace mrf3d {

namespace {

// nanoflann adaptor over the rows of a row-major matrix.
struct RowsAdaptor {
  const RowMatrixXf* rows;  // the centres
  std::size_t kdtree_get_point_count() const { return static_cast<std::size_t>(rows->rows()); }
  float kdtree_get_pt(std::uint32_t i, std::size_t d) const {
    return (*rows)(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(d));
  }
  template <class BBox>
  bool kdtree_get_bbox(BBox&) const {
    return false;
  }
};

using WordTree = nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<float, RowsAdaptor, float>,
                                                     RowsAdaptor, -1, std::uint32_t>;

}  // namespace

struct ShapeGoogleIndex::Assigner {
  RowsAdaptor adaptor;  // over codebook_
  WordTree tree;        // approximate nearest word
  Assigner(const RowMatrixXf& codebook)
      : adaptor{&codebook},
        tree(static_cast<int>(codebook.cols()), adaptor, nanoflann::KDTreeSingleIndexAdaptorParams(16)) {
    tree.buildIndex();
  }
};

ShapeGoogleIndex::ShapeGoogleIndex(ShapeGoogleOptions options) : options_(std::move(options)) {
  if (options_.words < 1) throw Error("shape-google: words must be ≥ 1");
  if (options_.kmeans_iterations < 0) throw Error("shape-google: kmeans_iterations must be ≥ 0");
  if (!(options_.assign_eps >= 0)) throw Error("shape-google: assign_eps must be ≥ 0");
}

ShapeGoogleIndex::~ShapeGoogleIndex() = default;

void ShapeGoogleIndex::reset() {
  categories_.clear();
  names_.clear();
  pending_.clear();
  codebook_.resize(0, 0);
  idf_.clear();
  offsets_.clear();
  word_ids_.clear();
  weights_.clear();
  assigner_.reset();
}

void ShapeGoogleIndex::add(const std::string& category, const std::string& name, const TriangleMesh& mesh, Rng& rng) {
  add_features(category, name, compute_sisi_features(mesh, options_.sisi, rng, name));
}

void ShapeGoogleIndex::add_features(const std::string& category, const std::string& name,
                                    const SisiFeatures& features) {
  if (is_trained()) throw Error("shape-google: add() after train(); reset() first");
  if (features.descriptors.rows() == 0) throw InputError(name, "", "no keypoints");
  if (!pending_.empty() && features.descriptors.cols() != pending_.front().cols())
    throw Error("shape-google: descriptor length " + std::to_string(features.descriptors.cols()) + " of " + name +
                " differs from " + std::to_string(pending_.front().cols()));
  categories_.push_back(category);
  names_.push_back(name);
  pending_.push_back(features.descriptors);
}

void ShapeGoogleIndex::build_assigner() { assigner_ = std::make_unique<Assigner>(codebook_); }

std::vector<int> ShapeGoogleIndex::assign(const RowMatrixXf& descriptors) const {
  std::vector<int> word(static_cast<std::size_t>(descriptors.rows()));
  const nanoflann::SearchParams params(32, options_.assign_eps, false);
  tbb::parallel_for(tbb::blocked_range<Eigen::Index>(0, descriptors.rows(), 64),
                    [&](const tbb::blocked_range<Eigen::Index>& r) {
                      for (Eigen::Index i = r.begin(); i != r.end(); ++i) {
                        std::uint32_t index = 0;
                        float d2 = 0;
                        nanoflann::KNNResultSet<float, std::uint32_t> result(1);
                        result.init(&index, &d2);
                        assigner_->tree.findNeighbors(result, descriptors.row(i).data(), params);
                        word[static_cast<std::size_t>(i)] = static_cast<int>(index);
                      }
                    });
  return word;
}

void ShapeGoogleIndex::train(Rng& rng) {
  if (pending_.empty()) throw Error("shape-google: train() with no models added");
  if (is_trained()) throw Error("shape-google: already trained");
  Eigen::Index total = 0;
  for (const auto& d : pending_) total += d.rows();
  const Eigen::Index dims = pending_.front().cols();
  RowMatrixXf all(total, dims);
  std::vector<std::int64_t> model_start{0};
  for (const auto& d : pending_) {
    all.middleRows(model_start.back(), d.rows()) = d;
    model_start.push_back(model_start.back() + d.rows());
  }
  const Eigen::Index k = std::min<Eigen::Index>(options_.words, total);

  // Approximate k-means: centres seeded from k distinct random features; kd-tree assignment each iteration.
  std::vector<Eigen::Index> order(static_cast<std::size_t>(total));
  std::iota(order.begin(), order.end(), Eigen::Index{0});
  std::shuffle(order.begin(), order.end(), rng);
  codebook_.resize(k, dims);
  for (Eigen::Index c = 0; c < k; ++c) codebook_.row(c) = all.row(order[static_cast<std::size_t>(c)]);
  std::vector<int> word;
  for (int iter = 0; iter <= options_.kmeans_iterations; ++iter) {
    build_assigner();
    word = assign(all);
    if (iter == options_.kmeans_iterations) break;
    RowMatrixXf sum = RowMatrixXf::Zero(k, dims);
    std::vector<int> count(static_cast<std::size_t>(k), 0);
    for (Eigen::Index i = 0; i < total; ++i) {
      sum.row(word[static_cast<std::size_t>(i)]) += all.row(i);
      ++count[static_cast<std::size_t>(word[static_cast<std::size_t>(i)])];
    }
    std::uniform_int_distribution<Eigen::Index> pick(0, total - 1);
    for (Eigen::Index c = 0; c < k; ++c)
      codebook_.row(c) = count[static_cast<std::size_t>(c)] > 0
                             ? RowMatrixXf(sum.row(c) / static_cast<float>(count[static_cast<std::size_t>(c)]))
                             : RowMatrixXf(all.row(pick(rng)));  // an empty word restarts at a random feature
  }

  // tf-idf vectors.
  const std::size_t models = pending_.size();
  std::vector<int> df(static_cast<std::size_t>(k), 0);
  std::vector<std::vector<std::pair<int, float>>> tf(models);
  for (std::size_t m = 0; m < models; ++m) {
    std::vector<int> words(word.begin() + model_start[m], word.begin() + model_start[m + 1]);
    std::sort(words.begin(), words.end());
    for (std::size_t i = 0; i < words.size();) {
      std::size_t j = i;
      while (j < words.size() && words[j] == words[i]) ++j;
      tf[m].push_back({words[i], static_cast<float>(j - i) / static_cast<float>(words.size())});
      ++df[static_cast<std::size_t>(words[i])];
      i = j;
    }
  }
  idf_.resize(static_cast<std::size_t>(k));
  for (std::size_t w = 0; w < idf_.size(); ++w)
    idf_[w] = df[w] > 0 ? static_cast<float>(std::log(static_cast<double>(models) / df[w])) : 0.0f;
  offsets_.assign(1, 0);
  word_ids_.clear();
  weights_.clear();
  for (std::size_t m = 0; m < models; ++m) {
    double norm2 = 0;
    for (auto& [w, v] : tf[m]) {
      v *= idf_[static_cast<std::size_t>(w)];
      norm2 += static_cast<double>(v) * v;
    }
    const float inv = norm2 > 0 ? static_cast<float>(1.0 / std::sqrt(norm2)) : 0.0f;
    for (const auto& [w, v] : tf[m]) {
      if (v == 0) continue;
      word_ids_.push_back(w);
      weights_.push_back(v * inv);
    }
    offsets_.push_back(static_cast<std::int64_t>(word_ids_.size()));
  }
  pending_.clear();
}

std::vector<float> ShapeGoogleIndex::score_features(const SisiFeatures& query) const {
  if (!is_trained()) throw Error("shape-google: score() before train()");
  if (query.descriptors.cols() != codebook_.cols())
    throw Error("shape-google: query descriptor length " + std::to_string(query.descriptors.cols()) + ", index has " +
                std::to_string(codebook_.cols()));
  std::vector<float> q(static_cast<std::size_t>(codebook_.rows()), 0.0f);
  if (query.descriptors.rows() > 0) {
    for (int w : assign(query.descriptors)) q[static_cast<std::size_t>(w)] += 1.0f;
    double norm2 = 0;
    for (std::size_t w = 0; w < q.size(); ++w) {
      q[w] *= idf_[w];
      norm2 += static_cast<double>(q[w]) * q[w];
    }
    if (norm2 > 0)
      for (float& v : q) v = static_cast<float>(v / std::sqrt(norm2));
  }
  std::vector<float> s(static_cast<std::size_t>(size()), 0.0f);
  for (std::size_t m = 0; m < s.size(); ++m) {
    float dot = 0;
    for (std::int64_t e = offsets_[m]; e < offsets_[m + 1]; ++e)
      dot +=
          weights_[static_cast<std::size_t>(e)] * q[static_cast<std::size_t>(word_ids_[static_cast<std::size_t>(e)])];
    s[m] = dot;
  }
  return s;
}

std::vector<float> ShapeGoogleIndex::score(const TriangleMesh& query, Rng& rng, const std::string& source) const {
  if (!is_trained()) throw Error("shape-google: score() before train()");
  return score_features(compute_sisi_features(query, options_.sisi, rng, source));
}

std::vector<float> ShapeGoogleIndex::score(const PointCloud& query, Rng& rng, const std::string& source) const {
  if (!is_trained()) throw Error("shape-google: score() before train()");
  return score_features(compute_sisi_features(query, options_.sisi, rng, source));
}

void ShapeGoogleIndex::save(const std::filesystem::path& path) const {
  if (!is_trained()) throw Error("shape-google: save() before train()");
  BinaryWriter w;
  w.write_pod(options_.sisi);
  w.write_pod<std::int32_t>(options_.words);
  w.write_pod<std::int32_t>(options_.kmeans_iterations);
  w.write_pod<float>(options_.assign_eps);
  w.write_pod<std::uint64_t>(names_.size());
  for (std::size_t i = 0; i < names_.size(); ++i) {
    w.write_string(categories_[i]);
    w.write_string(names_[i]);
  }
  w.write_pod<std::int64_t>(codebook_.rows());
  w.write_pod<std::int64_t>(codebook_.cols());
  w.write_vector(std::span<const float>(codebook_.data(), static_cast<std::size_t>(codebook_.size())));
  w.write_vector(std::span<const float>(idf_));
  w.write_vector(std::span<const std::int64_t>(offsets_));
  w.write_vector(std::span<const std::int32_t>(word_ids_));
  w.write_vector(std::span<const float>(weights_));
  write_binary_file(path, kFormat, kVersion, w);
}

std::unique_ptr<ShapeGoogleIndex> ShapeGoogleIndex::load(const std::filesystem::path& path) {
  BinaryReader r = read_binary_file(path, kFormat, kVersion);
  ShapeGoogleOptions o;
  o.sisi = r.read_pod<SisiOptions>();
  o.words = r.read_pod<std::int32_t>();
  o.kmeans_iterations = r.read_pod<std::int32_t>();
  o.assign_eps = r.read_pod<float>();
  std::unique_ptr<ShapeGoogleIndex> index;
  try {
    index = std::make_unique<ShapeGoogleIndex>(o);
  } catch (const Error& e) {
    r.fail("options", e.what());
  }
  const auto models = r.read_pod<std::uint64_t>();
  if (models == 0 || models > r.remaining()) r.fail("model count", "implausible model count " + std::to_string(models));
  for (std::uint64_t i = 0; i < models; ++i) {
    index->categories_.push_back(r.read_string());
    index->names_.push_back(r.read_string());
  }
  const auto rows = r.read_pod<std::int64_t>();
  const auto cols = r.read_pod<std::int64_t>();
  if (rows < 1 || cols < 1 || rows > (1 << 24) || cols > 4096)
    r.fail("codebook", "implausible codebook size " + std::to_string(rows) + " × " + std::to_string(cols));
  index->codebook_.resize(rows, cols);
  r.read_array(index->codebook_.data(), static_cast<std::size_t>(rows * cols), "codebook");
  index->idf_ = r.read_vector<float>(rows, "idf");
  index->offsets_ = r.read_vector<std::int64_t>(static_cast<std::int64_t>(models) + 1, "model offsets");
  index->word_ids_ = r.read_vector<std::int32_t>(-1, "word ids");
  index->weights_ = r.read_vector<float>(static_cast<std::int64_t>(index->word_ids_.size()), "weights");
  r.expect_end();
  const auto& off = index->offsets_;
  if (off.front() != 0 || off.back() != static_cast<std::int64_t>(index->word_ids_.size()) ||
      !std::is_sorted(off.begin(), off.end()))
    r.fail("model offsets", "offsets are not a valid CSR row index");
  for (std::int32_t w : index->word_ids_)
    if (w < 0 || w >= rows) r.fail("word ids", "word id " + std::to_string(w) + " out of range");
  if (!index->codebook_.allFinite()) r.fail("codebook", "non-finite centre");
  index->build_assigner();
  return index;
}

}  // namespace mrf3d
