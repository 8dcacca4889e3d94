#pragma once
// ShapeIndex: the small interface shared by the retrieval baselines (issue 4, item 5) so `mrf3d eval retrieval`
// can run them beside the RTF index. FAISS style: add the database models, train, then score queries; save/load.
//
// Usage:
//   auto index = make_shape_index("shape-google");            // or "multiview-depth"
//   for (model : database) index->add(category, name, mesh, rng);
//   index->train(rng);                                         // codebook / finalisation; needs every model added
//   std::vector<float> s = index->score(query_mesh_or_cloud, rng);   // one score per model, add() order;
//                                                              // higher = more similar
//   index->save("db.sgidx");  auto again = read_shape_index("db.sgidx");
//
// Methods:
//   shape-google     bag of words over SISI features (compute_sisi_features.h), approximate k-means codebook,
//                    tf-idf, cosine similarity (shape_google_index.h)
//   multiview-depth  CMVD-like: pose-normalised depth images from 18 fixed views, per-view DFT descriptor,
//                    L1 distance minimised over the 48 axis alignments; score = −distance (multiview_depth_index.h)
#include <filesystem>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "mrf3d/geometry/point_cloud.h"
#include "mrf3d/geometry/triangle_mesh.h"
#include "mrf3d/util/random.h"

namespace mrf3d {

class ShapeIndex {
 public:
  virtual ~ShapeIndex() = default;

  // The method name, as on the command line ("shape-google", "multiview-depth").
  virtual std::string method() const = 0;

  // Adds one database model (a clean mesh, any units). Throws InputError(name, …) if the mesh is unusable
  // (empty; no keypoints for shape-google); mrf3d::Error if the index is already trained.
  virtual void add(const std::string& category, const std::string& name, const TriangleMesh& mesh, Rng& rng) = 0;

  // Finishes the index over the models added so far (shape-google: trains the codebook and the tf-idf vectors).
  // Throws mrf3d::Error if no model was added.
  virtual void train(Rng& rng) = 0;
  virtual bool is_trained() const = 0;

  // Similarity of a query to every database model, in add() order; higher = more similar. The query is a fused
  // scan (mesh) or a captured point cloud; source names it in errors. Throws mrf3d::Error if not trained,
  // InputError(source, …) on an unusable query (too small, no keypoints).
  virtual std::vector<float> score(const TriangleMesh& query, Rng& rng, const std::string& source = "query") const = 0;
  virtual std::vector<float> score(const PointCloud& query, Rng& rng, const std::string& source = "query") const = 0;

  // Writes the trained index as a versioned, checksummed file (util/binary_file.h), atomically.
  // Throws mrf3d::Error if not trained or the file cannot be written.
  virtual void save(const std::filesystem::path& path) const = 0;

  // Forgets every model (and the training).
  virtual void reset() = 0;

  int size() const noexcept { return static_cast<int>(names_.size()); }                             // database models
  const std::string& category(int i) const { return categories_.at(static_cast<std::size_t>(i)); }  // i-th's
  const std::string& name(int i) const { return names_.at(static_cast<std::size_t>(i)); }           // i-th's

 protected:
  std::vector<std::string> categories_;  // category of each model, add() order
  std::vector<std::string> names_;       // name (e.g. file stem) of each model, add() order
};

// A new, empty index with default options. Throws UsageError on an unknown method (the message lists the known).
std::unique_ptr<ShapeIndex> make_shape_index(std::string_view method);

// Reads an index written by ShapeIndex::save (any method: the file's format name selects it). Throws InputError
// naming the file if it is missing, truncated, corrupted, of another version, or not a shape index.
std::unique_ptr<ShapeIndex> read_shape_index(const std::filesystem::path& path);

}  // namespace mrf3d
