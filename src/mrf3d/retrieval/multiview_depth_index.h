#pragma once
// The `multiview-depth` retrieval baseline: a CMVD-like global descriptor (Daras & Axenopoulos, "A 3D shape
// retrieval framework supporting multimodal queries", IJCV 2010; "CMVD-Depth" of SHREC'09 in seed §2.6.2).
//  • Pose normalisation: centroid to the origin, principal axes (PCA of area-uniform surface samples, or of the
//    cloud's points) to x, y, z, largest distance from the centroid to 1.
//  • 18 orthographic depth images, resolution × resolution, from the 6 axis directions and the 12 cube-edge
//    directions ((±1, ±1, 0)/√2 and permutations), on a square of half-width 1.05 around the unit sphere; pixel =
//    1 − (depth − 0.5) / 2 ∈ (0, 1] on a hit (near = bright), 0 on a miss. Meshes are ray cast (RaycastingScene);
//    point clouds are splatted orthographically (z-buffer, a 3 × 3 pixel splat per point) — a partial scan is
//    seen from the same 18 views, its missing side simply rendering as background or back faces.
//  • Per-view descriptor: magnitudes of the lowest 2D DFT coefficients |F(u, v)|, 0 ≤ u < K, −K < v < K
//    (K = frequencies; 8 → 120 values), divided by the pixel count. Magnitudes are invariant to in-image
//    translation (centring errors). (CMVD adds Zernike and Krawtchouk moments; this simple one is documented
//    as our choice.)
//  • Distance: sum over the 18 views of the L1 distances, minimised over the 48 axis alignments (signed
//    permutations of x, y, z: PCA leaves the axis order ambiguous for near-equal extents and the signs
//    always). The 18 views are closed under those alignments, so an alignment only permutes and flips the query's
//    images: rendered once, remapped 48 times. Score = −distance.
#include <array>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "mrf3d/retrieval/compute_sisi_features.h"
#include "mrf3d/retrieval/shape_index.h"

namespace mrf3d {

struct MultiviewDepthOptions {
  int resolution = 64;          // depth image side [pixels]
  int frequencies = 8;          // K: DFT frequencies kept per axis
  int surface_samples = 20000;  // mesh samples for the pose normalisation
};

// The descriptor of one shape: views × (K·(2K − 1)) values, for each of the 48 alignments (queries) or for the
// identity only (database models).
using MultiviewDescriptor = RowMatrixXf;

class MultiviewDepthIndex : public ShapeIndex {
 public:
  explicit MultiviewDepthIndex(MultiviewDepthOptions options = {});

  std::string method() const override { return "multiview-depth"; }
  void add(const std::string& category, const std::string& name, const TriangleMesh& mesh, Rng& rng) override;
  // Nothing to learn: marks the index ready (throws if empty).
  void train(Rng& rng) override;
  bool is_trained() const override { return trained_; }
  std::vector<float> score(const TriangleMesh& query, Rng& rng, const std::string& source = "query") const override;
  std::vector<float> score(const PointCloud& query, Rng& rng, const std::string& source = "query") const override;
  void save(const std::filesystem::path& path) const override;
  void reset() override;
  static std::unique_ptr<MultiviewDepthIndex> load(const std::filesystem::path& path);

  // The 18 rendered views of a shape in its normalised pose: 18 × resolution² pixels, row-major per view.
  RowMatrixXf render_views(const TriangleMesh& mesh, Rng& rng, const std::string& source) const;
  RowMatrixXf render_views(const PointCloud& cloud, const std::string& source) const;
  // L1 distance of a query's views to every model, minimised over the 48 alignments.
  std::vector<float> distances(const RowMatrixXf& query_views) const;

  const MultiviewDepthOptions& options() const noexcept { return options_; }
  int descriptor_size() const noexcept;  // per view: K·(2K − 1)

  static constexpr const char* kFormat = "mrf3d.multiview-depth";  // binary_file format name
  static constexpr std::uint32_t kVersion = 1;                     // binary_file format version

 private:
  RowMatrixXf describe(const RowMatrixXf& views) const;  // 18 × descriptor_size()

  MultiviewDepthOptions options_;  // options
  bool trained_ = false;           // train() called
  RowMatrixXf descriptors_;        // models × (18 · descriptor_size()), identity alignment
};

}  // namespace mrf3d
