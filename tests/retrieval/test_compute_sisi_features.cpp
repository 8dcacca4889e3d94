#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "mrf3d/geometry/kd_tree.h"
#include "mrf3d/geometry/sample_surface.h"
#include "mrf3d/geometry/transform_mesh.h"
#include "mrf3d/io/read_triangle_mesh.h"
#include "mrf3d/retrieval/compute_sisi_features.h"
#include "mrf3d/sensor/scan_mesh.h"
#include "mrf3d/util/error.h"
#include "test_data.h"

namespace mrf3d {
namespace {

[[maybe_unused]] bool sanitized() { return std::getenv("MRF3D_SANITIZED") != nullptr; }

TriangleMesh milk() { return read_triangle_mesh(test::repo_root() / "data/embedded/meshes/milk.ply"); }

// Rotation about a skewed axis and a uniform scale of 7.5, plus a translation.
Eigen::Matrix4d similarity() {
  Eigen::Matrix4d t = Eigen::Matrix4d::Identity();
  t.topLeftCorner<3, 3>() = 7.5 * Eigen::AngleAxisd(1.1, Eigen::Vector3d(0.3, -0.5, 0.8).normalized()).matrix();
  t.topRightCorner<3, 1>() = Eigen::Vector3d(3, -2, 10);
  return t;
}

struct Correspondence {
  int repeated = 0;              // transformed keypoints with an original keypoint at the same place and scale
  int described = 0;             // of those, whose true partner ranks in the best 10 % of the original's descriptors
  double scale_ratio_error = 0;  // max |log(σ_b / (s σ_a))| over the repeated ones
};

// Maps the transformed keypoints b back through t and pairs them with the original keypoints a: same place
// (within half the scale) and same scale (ratio within 1.3, about one scale level).
Correspondence correspond(const SisiFeatures& a, const SisiFeatures& b, const Eigen::Matrix4d& t) {
  const Eigen::Matrix4d inv = t.inverse();
  const double s = std::cbrt(t.topLeftCorner<3, 3>().determinant());
  Correspondence c;
  for (Eigen::Index i = 0; i < b.positions.rows(); ++i) {
    const Eigen::Vector3d p = (inv * b.positions.row(i).transpose().cast<double>().homogeneous()).head<3>();
    const double sigma = b.scales[static_cast<std::size_t>(i)] / s;
    Eigen::Index hit = -1;
    double best = 1e300;
    for (Eigen::Index j = 0; j < a.positions.rows(); ++j) {
      const double d = (a.positions.row(j).transpose().cast<double>() - p).norm();
      const double ratio = a.scales[static_cast<std::size_t>(j)] / sigma;
      if (d < 0.5 * sigma && ratio < 1.3 && ratio > 1 / 1.3 && d < best) {
        best = d;
        hit = j;
      }
    }
    if (hit < 0) continue;
    ++c.repeated;
    c.scale_ratio_error =
        std::max(c.scale_ratio_error, std::abs(std::log(a.scales[static_cast<std::size_t>(hit)] / sigma)));
    const Eigen::VectorXf dd = (a.descriptors.rowwise() - b.descriptors.row(i)).rowwise().squaredNorm();
    int rank = 0;
    for (Eigen::Index j = 0; j < dd.size(); ++j) rank += dd[j] < dd[hit];
    if (rank < 0.1 * static_cast<double>(dd.size())) ++c.described;
  }
  return c;
}

void expect_well_formed(const SisiFeatures& f) {
  const Eigen::Index n = f.positions.rows();
  ASSERT_GT(n, 0);
  EXPECT_EQ(f.normals.rows(), n);
  EXPECT_EQ(f.descriptors.rows(), n);
  EXPECT_EQ(f.descriptors.cols(), 128);
  EXPECT_EQ(f.scales.size(), static_cast<std::size_t>(n));
  EXPECT_LE(n, SisiOptions{}.max_keypoints);
  for (Eigen::Index i = 0; i < n; ++i) {
    EXPECT_NEAR(f.normals.row(i).norm(), 1.0f, 1e-4f);
    EXPECT_NEAR(f.descriptors.row(i).norm(), 1.0f, 1e-4f);
    EXPECT_GE(f.descriptors.row(i).minCoeff(), 0.0f);
    EXPECT_GT(f.scales[static_cast<std::size_t>(i)], f.spacing);
    if (i > 0) {
      EXPECT_GE(f.responses[static_cast<std::size_t>(i) - 1], f.responses[static_cast<std::size_t>(i)]);
    }
  }
}

// Measured (seed 1 / 2, defaults): 103 and 96 keypoints, 30 repeated, 28 of them rank their partner first 10 %.
TEST(ComputeSisiFeatures, InvariantUnderRotationAndUniformScale) {
  const TriangleMesh mesh = milk();
  Rng rng1(1), rng2(2);  // different surface samples: the sampling noise is part of what must be tolerated
  const SisiFeatures a = compute_sisi_features(mesh, SisiOptions{}, rng1);
  const SisiFeatures b = compute_sisi_features(transform_mesh(mesh, similarity()), SisiOptions{}, rng2);
  expect_well_formed(a);
  expect_well_formed(b);
  // Sampling spacing and the counts scale with the mesh.
  EXPECT_NEAR(b.spacing / a.spacing, 7.5, 0.3);
  EXPECT_NEAR(static_cast<double>(b.positions.rows()) / a.positions.rows(), 1.0, 0.3);
  const Correspondence c = correspond(a, b, similarity());
  EXPECT_GE(c.repeated, 0.2 * b.positions.rows());  // detection repeatability ≥ 20 % (measured 31 %)
  EXPECT_GE(c.described, 0.75 * c.repeated);        // descriptor invariance ≥ 75 % (measured 93 %)
  EXPECT_LT(c.scale_ratio_error, std::log(1.3) + 1e-9);
}

TEST(ComputeSisiFeatures, SameSeedSameFeatures) {
  const TriangleMesh mesh = milk();
  SisiOptions o;
  o.samples = 1500;
  Rng r1(5), r2(5);
  const SisiFeatures a = compute_sisi_features(mesh, o, r1);
  const SisiFeatures b = compute_sisi_features(mesh, o, r2);
  ASSERT_EQ(a.positions.rows(), b.positions.rows());
  EXPECT_EQ(a.positions, b.positions);
  EXPECT_EQ(a.descriptors, b.descriptors);
}

TEST(ComputeSisiFeatures, TranslatedMeshKeepsItsKeypointsAndDescriptors) {
  // The same samples (same seed, a translation keeps every area) must give the same keypoints, translated.
  const TriangleMesh mesh = milk();
  Eigen::Matrix4d t = Eigen::Matrix4d::Identity();
  t.topRightCorner<3, 1>() = Eigen::Vector3d(0.25, -0.1, 0.05);
  SisiOptions o;
  o.samples = 2000;
  Rng r1(9), r2(9);
  const SisiFeatures a = compute_sisi_features(mesh, o, r1);
  const SisiFeatures b = compute_sisi_features(transform_mesh(mesh, t), o, r2);
  const Correspondence c = correspond(a, b, t);
  EXPECT_GE(c.repeated, 0.8 * b.positions.rows());
  EXPECT_GE(c.described, 0.9 * c.repeated);
}

TEST(ComputeSisiFeatures, NoisyPartialScanYieldsKeypoints) {
  const TriangleMesh mesh = milk();
  ScanOptions so;
  so.views = 2;
  so.object_size = 0.25;
  so.seed = 3;
  if (sanitized()) so.voxel_size = 0.004;
  const ScanResult scan = scan_mesh(mesh, so);
  Rng rng(4);
  const SisiFeatures from_mesh = compute_sisi_features(scan.mesh, SisiOptions{}, rng, "scan");
  expect_well_formed(from_mesh);
  EXPECT_GE(from_mesh.positions.rows(), 20);
  const SisiFeatures from_cloud = compute_sisi_features(PointCloud(scan.mesh.vertices()), SisiOptions{}, rng, "scan");
  expect_well_formed(from_cloud);
  EXPECT_GE(from_cloud.positions.rows(), 20);
  // Keypoints lie on the scanned surface.
  const KdTree3f tree(scan.mesh.vertices());
  for (Eigen::Index i = 0; i < from_cloud.positions.rows(); ++i)
    EXPECT_LT(std::sqrt(tree.nearest(from_cloud.positions.row(i).transpose()).second), 3 * from_cloud.spacing);
}

// Same place, mesh vs its own scan: for every scan keypoint, the mesh keypoint nearest in position.
struct CrossDomain {
  double log2_scale_gap = 0;  // mean |log2(σ_scan / σ_mesh)| of those pairs
  double same_place = 0;      // mean descriptor distance of those pairs
  double any_place = 0;       // mean descriptor distance of a scan keypoint to every mesh keypoint
};

CrossDomain cross_domain(const SisiFeatures& mesh, const SisiFeatures& scan) {
  const KdTree3f tree(mesh.positions);
  CrossDomain c;
  const Eigen::Index n = scan.positions.rows();
  for (Eigen::Index i = 0; i < n; ++i) {
    const auto [j, d2] = tree.nearest(scan.positions.row(i).transpose());
    c.log2_scale_gap +=
        std::abs(std::log2(scan.scales[static_cast<std::size_t>(i)] / mesh.scales[static_cast<std::size_t>(j)]));
    c.same_place += (scan.descriptors.row(i) - mesh.descriptors.row(j)).norm();
    c.any_place += (mesh.descriptors.rowwise() - scan.descriptors.row(i)).rowwise().norm().mean();
  }
  c.log2_scale_gap /= static_cast<double>(n);
  c.same_place /= static_cast<double>(n);
  c.any_place /= static_cast<double>(n);
  return c;
}

// The retrieval forests match scan keypoints to mesh keypoints, so both domains must sample alike, detect the
// same scales and describe a place alike. Measured (milk, noise-free 2-view scan; spacing ratio, mean scale gap,
// same-place vs any-place descriptor distance): defaults 0.954, 0.55 octave, 0.59 vs 0.76; with border_margin 1
// 0.954, 0.26 octave, 0.45 vs 0.72; the first settings (spacing 0 = 4000 samples) 0.705, 0.75 octave, 0.70 vs
// 0.78 (fails the spacing and descriptor checks).
TEST(ComputeSisiFeatures, ScanOfAMeshGetsTheMeshScalesAndDescriptors) {
  const TriangleMesh mesh = milk();
  ScanOptions so;
  so.views = 2;
  so.noise = false;
  so.seed = 8;
  if (sanitized()) so.voxel_size = 0.004;
  const ScanResult scan = scan_mesh(mesh, so);
  for (const double margin : {0.0, 1.0}) {
    SisiOptions o;
    o.border_margin = margin;
    Rng r1(1), r2(2);
    const SisiFeatures a = compute_sisi_features(mesh, o, r1, "mesh");
    const SisiFeatures b = compute_sisi_features(scan.mesh, o, r2, "scan");
    ASSERT_GE(b.positions.rows(), 20);
    const CrossDomain c = cross_domain(a, b);
    std::printf(
        "border margin %.0f: spacing ratio %.3f, keypoints %ld / %ld, scale gap %.3f octave, same place %.3f, "
        "any place %.3f\n",
        margin, b.spacing / a.spacing, static_cast<long>(a.positions.rows()), static_cast<long>(b.positions.rows()),
        c.log2_scale_gap, c.same_place, c.any_place);
    EXPECT_NEAR(b.spacing / a.spacing, 1.0, 0.08);
    EXPECT_LT(c.same_place, 0.9 * c.any_place);
    // The scan's rim is what shifts the scales: away from it they agree.
    if (margin > 0) {
      EXPECT_LT(c.log2_scale_gap, 0.35);
    }
  }
}

TEST(ComputeSisiFeatures, RejectsBadInputs) {
  Rng rng(1);
  auto expect_input_error = [](auto&& f, const std::string& needle) {
    try {
      f();
      ADD_FAILURE() << "no error, expected " << needle;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
      EXPECT_EQ(e.source(), "input.ply");
    }
  };
  expect_input_error([&] { compute_sisi_features(TriangleMesh{}, SisiOptions{}, rng, "input.ply"); }, "empty mesh");
  Points3f few = Points3f::Random(50, 3);
  expect_input_error([&] { compute_sisi_features(PointCloud(few), SisiOptions{}, rng, "input.ply"); },
                     "point cloud too small");
  // A flat square has no scale-space response anywhere.
  Points3f plane(3600, 3);
  for (int i = 0; i < 3600; ++i)
    plane.row(i) << static_cast<float>(i % 60) * 0.01f, static_cast<float>(i / 60) * 0.01f, 0;
  expect_input_error([&] { compute_sisi_features(PointCloud(plane), SisiOptions{}, rng, "input.ply"); },
                     "no keypoints");
  SisiOptions bad;
  bad.levels = 2;
  EXPECT_THROW(compute_sisi_features(PointCloud(plane), bad, rng), Error);
}

}  // namespace
}  // namespace mrf3d
