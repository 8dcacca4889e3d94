#pragma once
// The `shape-google` retrieval baseline (Bronstein et al., "Shape Google", ACM TOG 2011, as run in seed §2.6.2):
// bag of visual words over SISI features, an approximate k-means codebook (Philbin et al. 2007: assignments by
// an approximate kd-tree over the centres), tf-idf weighting and cosine similarity.
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "mrf3d/retrieval/compute_sisi_features.h"
#include "mrf3d/retrieval/shape_index.h"

namespace mrf3d {

struct ShapeGoogleOptions {
  SisiOptions sisi;            // the local features (the same as RTF's)
  int words = 10000;           // codebook size (clamped to the number of database features)
  int kmeans_iterations = 10;  // Lloyd iterations of the approximate k-means
  float assign_eps = 1.0f;     // kd-tree approximation: a word within (1 + eps)× the nearest distance is accepted
};

class ShapeGoogleIndex : public ShapeIndex {
 public:
  explicit ShapeGoogleIndex(ShapeGoogleOptions options = {});
  ~ShapeGoogleIndex() override;

  std::string method() const override { return "shape-google"; }
  void add(const std::string& category, const std::string& name, const TriangleMesh& mesh, Rng& rng) override;
  // Adds a model by its precomputed features (shared with the RTF index); descriptors must have 128 columns.
  void add_features(const std::string& category, const std::string& name, const SisiFeatures& features);
  // Codebook by approximate k-means (seeded from rng), then the tf-idf vectors of the models.
  void train(Rng& rng) override;
  bool is_trained() const override { return codebook_.rows() > 0; }
  std::vector<float> score(const TriangleMesh& query, Rng& rng, const std::string& source = "query") const override;
  std::vector<float> score(const PointCloud& query, Rng& rng, const std::string& source = "query") const override;
  // Cosine similarity of the query's tf-idf vector with every model's.
  std::vector<float> score_features(const SisiFeatures& query) const;
  void save(const std::filesystem::path& path) const override;
  void reset() override;

  // Reads a file written by save(); InputError naming the file on any problem.
  static std::unique_ptr<ShapeGoogleIndex> load(const std::filesystem::path& path);

  int words() const noexcept { return static_cast<int>(codebook_.rows()); }  // trained codebook size
  const ShapeGoogleOptions& options() const noexcept { return options_; }

  static constexpr const char* kFormat = "mrf3d.shape-google";  // binary_file format name
  static constexpr std::uint32_t kVersion = 2;  // binary_file format version (2: SisiOptions gained spacing)

 private:
  struct Assigner;
  void build_assigner();
  std::vector<int> assign(const RowMatrixXf& descriptors) const;  // nearest word per row (approximate)

  ShapeGoogleOptions options_;          // options
  std::vector<RowMatrixXf> pending_;    // descriptors of each added model, until train()
  RowMatrixXf codebook_;                // words × 128 centres (empty = untrained)
  std::vector<float> idf_;              // words: log(models / models containing the word)
  std::vector<std::int64_t> offsets_;   // models + 1: CSR rows of the model vectors
  std::vector<std::int32_t> word_ids_;  // CSR column = word
  std::vector<float> weights_;          // CSR value: L2-normalised tf-idf
  std::unique_ptr<Assigner> assigner_;  // kd-tree over the codebook
};

}  // namespace mrf3d
