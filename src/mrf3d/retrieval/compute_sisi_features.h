#pragma once
// Scale-Invariant Spin Images (SISI; Darom & Keller, "Scale-invariant features for 3-D mesh models", IEEE TIP
// 2012): scale-space keypoints with a local scale each, and a 128-d spin image over the support that scale sets.
// The local features of the retrieval system (seed chapter 2): database CAD meshes and noisy partial scans alike.
//
// Pipeline (identical for meshes and clouds once the surface is sampled):
//  1. Surface samples: one sample (the voxel mean) per occupied voxel of side v = spacing · diameter, where the
//     diameter is the input's largest point distance. A mesh is sampled area-uniformly (descriptor_oversampling
//     samples per voxel), a cloud taken as is. The diameter, unlike the area or a sample count, is about the same
//     for a partial scan of 2–4 sides and the full model, so both get the same sampling and the same scales (a
//     fixed count gave scans a 5–35 % finer spacing). spacing = 0: the voxel side is tuned to leave about
//     `samples` points instead (the first index files' features).
//     h = mean nearest-neighbour spacing of the thinned samples.
//  2. Scale space: successive Gaussian smoothing of the sample positions — one step replaces every sample by the
//     Gaussian-weighted mean (width τ = smoothing_width·h, cut at 3τ) of its original neighbours' current
//     positions; t steps give a Gaussian of width σ = τ√t. Level s has σ_s = sigma_min·h·2^(s/levels_per_octave)
//     (t rounded, σ_s recomputed from t).
//  3. Detector: D_s(i) = n_i·(x_s(i) − x_{s+1}(i)) / σ_s, the displacement between consecutive scales along the
//     sample normal, divided by the scale so it is scale invariant (for a sphere of radius R it grows like σ/R).
//     Keypoints: samples where |D_s| ≥ min_response and is the maximum over the sample's k_extremum nearest
//     neighbours at levels s−1, s, s+1, and not within border_margin·σ_s of a surface border (a sample whose
//     neighbours within 3h lie to one side: holes, the rim of a partial scan, where smoothing shrinks the cut
//     surface and fakes responses the complete model lacks); then greedy non-maximum suppression (strongest first, an
//     accepted keypoint suppresses candidates within nms_radius·σ of similar scale) and the max_keypoints strongest are
//     kept. The keypoint's local scale is σ_s (input units); its support radius is support_radius·σ_s.
//  4. Descriptor: a spin image over the samples within the support radius r of keypoint p with normal n:
//     α = ‖(q − p) − βn‖ / r ∈ [0, 1] (radial distance from the normal axis), β = n·(q − p) / r ∈ [−1, 1]
//     (elevation above the tangent plane), bilinearly binned into radial_bins × elevation_bins (16 × 8 = 128),
//     then L2 normalised. n is the PCA normal of the samples within normal_radius·σ_s, its sign disambiguated
//     locally (it points to the side with less of the support's surface: outward on convex parts), so no global
//     orientation is needed — scans and CAD models get the same convention.
//  5. Optional dense descriptors (dense_points > 0): the same spin image at about dense_points evenly spread
//     samples, each at the scales of its dense_scales nearest keypoints (distinct levels) — many more training
//     patches per model for the retrieval forests than the keypoints alone.
// Invariance: steps 1–4 are defined relative to h and σ_s, so a rigid motion and a uniform scaling of the input
// change the features only by the sampling noise; the positions and scales transform with the input.
#include <cstdint>
#include <string>
#include <vector>

#include "mrf3d/geometry/eigen_types.h"
#include "mrf3d/geometry/point_cloud.h"
#include "mrf3d/geometry/triangle_mesh.h"
#include "mrf3d/util/random.h"

namespace mrf3d {

using RowMatrixXf = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

struct SisiOptions {
  double spacing = 0.015;   // detector voxel side as a fraction of the shape's diameter (0 = from `samples`)
  int samples = 4000;       // with spacing 0: surface samples after thinning (the detector's resolution)
  int max_samples = 12000;  // with spacing > 0: at most this many detector samples (coarser voxels beyond)
  int min_samples = 4000;   // with spacing > 0: at least this many (finer voxels for thin shapes: a sword, a lamp)
  int descriptor_oversampling = 4;  // spin images count the samples of a set this many times denser (less noise)
  int min_points = 200;             // fewer input points (cloud) or thinned samples → "point cloud too small"
  int normal_neighbours = 12;       // k of the per-sample PCA normals used by the detector
  double smoothing_width = 1.0;     // τ of one smoothing step, in units of the sample spacing h
  double sigma_min = 2.0;           // σ of level 0, in units of h
  int levels_per_octave = 3;        // scale levels per doubling of σ
  int levels = 9;                   // smoothed levels (levels − 1 displacement levels; extrema on the inner ones)
  int k_extremum = 6;               // spatial neighbours an extremum must beat at each of its three levels
  double min_response = 0.01;       // smallest |D| of a keypoint (dimensionless)
  double nms_radius = 0.5;          // non-maximum suppression radius, in units of the keypoint's σ
  int max_keypoints = 256;          // strongest keypoints kept (0 = all)
  double border_margin = 0;         // no keypoint within this many σ of a surface border (holes, a scan's rim)
  double support_radius = 3.0;      // spin-image support radius, in units of the keypoint's σ
  double normal_radius = 1.5;       // keypoint normal neighbourhood radius, in units of its σ
  int radial_bins = 16;             // spin-image bins along α
  int elevation_bins = 8;           // spin-image bins along β
  int dense_points = 0;  // also describe about this many evenly spread samples (SisiFeatures::dense_*; 0 = none)
  int dense_scales = 2;  // each dense point at the scales of its this many nearest keypoints (distinct levels)
};

struct SisiFeatures {
  Points3f positions;            // n keypoints (input units)
  Points3f normals;              // n unit normals at the keypoints (locally disambiguated sign)
  std::vector<float> scales;     // n local scales σ (input units); the descriptor support radius is support_radius·σ
  std::vector<float> responses;  // n detector responses |D| (dimensionless), descending
  std::vector<int> levels;       // n scale-space levels the keypoints were found at
  RowMatrixXf descriptors;       // n × (radial_bins·elevation_bins) spin images, each of unit L2 norm
  float spacing = 0;             // h: mean nearest-neighbour spacing of the thinned samples (input units)
  int samples = 0;               // thinned surface samples the features were computed from
  // Dense descriptors (only with options.dense_points > 0; training data for the retrieval forests, seed §2.5.2):
  Points3f dense_positions;         // d evenly spread surface samples (repeated once per scale)
  std::vector<float> dense_scales;  // d scales σ (those of the nearest keypoints)
  RowMatrixXf dense_descriptors;    // d × 128 spin images, unit L2 norm, as for the keypoints
};

// Inputs:
//   mesh     clean (e.g. CAD) triangle mesh, any units, triangles of any size and shape
//   options  see SisiOptions
//   rng      draws the surface samples (one seed, then derive_rng inside sample_surface)
//   source   names the input in error messages (e.g. its file name)
// Output: keypoints sorted by descending response, at most options.max_keypoints.
// Throws InputError(source, "", …) if the mesh is empty or has zero area ("empty mesh"), or no keypoint is found
// ("no keypoints"); mrf3d::Error on invalid options. Parallel (TBB); deterministic for a given rng state.
SisiFeatures compute_sisi_features(const TriangleMesh& mesh, const SisiOptions& options, Rng& rng,
                                   const std::string& source = "mesh");

// Inputs:
//   cloud    points of a (possibly noisy, partial) scan; its normals are not needed (PCA normals are estimated)
//   options  see SisiOptions
//   rng      unused by the current pipeline (kept so both overloads are called alike)
//   source   names the input in error messages
// Output: as for meshes.
// Throws InputError(source, "", "point cloud too small …") if it has fewer than options.min_points points or
// thins to fewer, InputError(source, "", "no keypoints …") if none is found.
SisiFeatures compute_sisi_features(const PointCloud& cloud, const SisiOptions& options, Rng& rng,
                                   const std::string& source = "point cloud");

}  // namespace mrf3d
