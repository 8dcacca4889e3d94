#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cstdlib>
#include <filesystem>
#include <numbers>

#include "garment_shapes.h"
#include "mrf3d/garment/compute_garment_feature.h"
#include "mrf3d/garment/hamming_distance.h"
#include "mrf3d/garment/hamming_index.h"
#include "mrf3d/garment/hanging_capture.h"
#include "mrf3d/garment/read_garment_mesh.h"
#include "mrf3d/garment/reconstruct_hanging_garment.h"
#include "mrf3d/util/error.h"
#include "test_data.h"

namespace mrf3d {
namespace {

bool sanitized() { return std::getenv("MRF3D_SANITIZED") != nullptr; }

// A small, coarse rig for tests: a 320 × 240 camera, 0.6 × 0.8 × 0.6 m at 128 voxels per metre, 36 frames (10°
// steps, which ICP still tracks). Under the sanitizers: 16 frames with the known turntable rotation.
HangingCaptureOptions small_rig(bool noise) {
  HangingCaptureOptions o;
  o.intrinsic = PinholeCameraIntrinsic(320, 240, 262.5, 262.5, 159.5, 119.5);
  o.frames = sanitized() ? 16 : 36;
  o.known_rotation = sanitized();
  o.volume_dims = {80, 104, 80};
  o.voxels_per_metre = 128;
  o.noise = noise;
  o.seed = 11;
  return o;
}

TEST(GarmentFeature, StackedCylindersHaveTheExpectedBits) {
  // Narrow (r = 5 cm) over wide (r = 20 cm), 50 cm high: r_m = 20 cm, 16 rings of 1.25 cm; the top 8 layers are
  // inside for rings 0–3 (centres ≤ 4.4 cm), the bottom 8 layers for every ring.
  const TriangleMesh mesh = test::stacked_cylinders(0.05f, 0.2f, 0.5f);
  const GarmentFeature f = compute_mesh_feature(mesh);
  const GarmentCodeLayout l;
  EXPECT_NEAR(f.radius, 0.2f, 0.002f);
  EXPECT_NEAR(f.top, 0.0f, 1e-4f);
  EXPECT_NEAR(f.bottom, -0.5f, 1e-4f);
  EXPECT_NEAR(f.axis.norm(), 0.0f, 0.003f);
  int wrong = 0;
  for (int layer = 0; layer < l.layers; ++layer)
    for (int ring = 0; ring < l.rings; ++ring)
      for (int sector = 0; sector < l.sectors; ++sector) {
        const bool expected = layer >= 8 || ring <= 3;
        wrong += code_bit(f.code, l, layer, ring, sector) != expected;
      }
  EXPECT_EQ(wrong, 0);
  EXPECT_EQ(f.inside_cells, 8 * 4 * 16 + 8 * 16 * 16);
  // Turning the mesh about the vertical axis by one sector turns the code by one sector.
  Points3f v = mesh.vertices();
  const float a = 2 * std::numbers::pi_v<float> / 16;
  for (Eigen::Index i = 0; i < v.rows(); ++i) {
    const float x = v(i, 0), y = v(i, 1);
    v(i, 0) = std::cos(a) * x - std::sin(a) * y;
    v(i, 1) = std::sin(a) * x + std::cos(a) * y;
  }
  const GarmentFeature g = compute_mesh_feature(TriangleMesh(v, mesh.triangles()));
  EXPECT_EQ(rotation_invariant_hamming(f.code, g.code, l), 0);
  EXPECT_THROW(compute_mesh_feature(TriangleMesh()), Error);
}

TEST(GarmentFeature, ReconstructionAgreesWithTheMesh) {
  // Noise-free capture, fused with the known turntable rotation: the volume's code is close to the mesh's.
  const TriangleMesh mesh = test::synthetic_garments()[2];
  HangingCaptureOptions rig = small_rig(false);
  rig.known_rotation = true;
  const HangingReconstruction r = reconstruct_hanging_garment(mesh, rig);
  ASSERT_TRUE(r.volume);
  EXPECT_EQ(r.volume->options().dims, rig.volume_dims);
  const GarmentFeature fv = compute_volume_feature(*r.volume, r.world_to_garment);
  const GarmentFeature fm = compute_mesh_feature(mesh);
  const int d = rotation_invariant_hamming(fv.code, fm.code, GarmentCodeLayout{});
  EXPECT_LT(d, 4096 / 10) << "volume " << fv.inside_cells << " vs mesh " << fm.inside_cells << " inside cells";
  EXPECT_GT(fv.inside_cells, 0);
  EXPECT_NEAR(fv.radius, fm.radius, 0.03f);
}

// The fast compute_volume_feature must give the reference definition's feature bit for bit: the same cylinder
// (top, bottom, axis, radius compared as floats with ==) and the same code.
void expect_same_as_reference(const TsdfVolume& volume, const Eigen::Matrix4d& world_to_garment, const char* what) {
  const GarmentFeature fast = compute_volume_feature(volume, world_to_garment);
  const GarmentFeature ref = compute_volume_feature_reference(volume, world_to_garment);
  EXPECT_EQ(fast.top, ref.top) << what;
  EXPECT_EQ(fast.bottom, ref.bottom) << what;
  EXPECT_EQ(fast.axis.x(), ref.axis.x()) << what;
  EXPECT_EQ(fast.axis.y(), ref.axis.y()) << what;
  EXPECT_EQ(fast.radius, ref.radius) << what;
  EXPECT_EQ(fast.inside_cells, ref.inside_cells) << what;
  EXPECT_EQ(fast.code, ref.code) << what;
  EXPECT_GT(ref.inside_cells, 0) << what;  // a real garment, not an empty code
}

TEST(GarmentFeature, FastVolumeFeatureEqualsTheReferenceDefinition) {
  // A noisy capture fused with ICP (the eval's pipeline), read with the rig's world → garment map and with that map
  // turned by an arbitrary tilt (a rotation that mixes every axis, so no shortcut along a volume axis holds).
  const HangingReconstruction r = reconstruct_hanging_garment(test::synthetic_garments()[3], small_rig(true));
  ASSERT_TRUE(r.volume);
  expect_same_as_reference(*r.volume, r.world_to_garment, "synthetic, ICP");
  Eigen::Matrix4d tilt = Eigen::Matrix4d::Identity();
  tilt.topLeftCorner<3, 3>() = Eigen::AngleAxisd(0.3, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  tilt.topRightCorner<3, 1>() = Eigen::Vector3d(0.01, -0.02, 0.03);
  expect_same_as_reference(*r.volume, tilt * r.world_to_garment, "synthetic, tilted frame");

  // A real garment mesh (SNUG shorts, y up in the file) hung with z up below the origin, captured with noise.
  const std::filesystem::path file = test::shared_data() / "garments/snug/assets/meshes/shorts.obj";
  if (!std::filesystem::exists(file)) GTEST_SKIP() << "no " << file;
  const GarmentMesh g = read_garment_mesh(file, GarmentMeshOptions{});
  Points3f v(g.mesh.vertices().rows(), 3);
  v.col(0) = g.mesh.vertices().col(0);
  v.col(1) = -g.mesh.vertices().col(2);
  v.col(2) = g.mesh.vertices().col(1);
  const Eigen::RowVector3f centre = v.colwise().mean();
  const float top = v.col(2).maxCoeff();
  for (Eigen::Index i = 0; i < v.rows(); ++i) v.row(i) -= Eigen::RowVector3f(centre.x(), centre.y(), top);
  HangingCaptureOptions rig = small_rig(true);
  rig.volume_dims = {128, 128, 128};  // 1 m³: room for the shorts' width
  const HangingReconstruction rs = reconstruct_hanging_garment(TriangleMesh(v, g.mesh.triangles()), rig);
  ASSERT_TRUE(rs.volume);
  expect_same_as_reference(*rs.volume, rs.world_to_garment, "SNUG shorts");
  expect_same_as_reference(*rs.volume, tilt * rs.world_to_garment, "SNUG shorts, tilted frame");
}

TEST(GarmentFeature, FastAndReferenceRejectAnEmptyVolume) {
  TsdfVolumeOptions o;
  o.dims = {16, 16, 16};
  const TsdfVolume empty(o);
  EXPECT_THROW(compute_volume_feature(empty, Eigen::Matrix4d::Identity()), Error);
  EXPECT_THROW(compute_volume_feature_reference(empty, Eigen::Matrix4d::Identity()), Error);
}

TEST(GarmentRecognition, NoiseFreeCaptureOfAnEntryFindsThatEntry) {
  const std::vector<TriangleMesh> db = test::synthetic_garments();
  HammingIndex index;
  for (std::size_t i = 0; i < db.size(); ++i) {
    const std::int64_t id = static_cast<std::int64_t>(i);
    index.add(compute_mesh_feature(db[i]).code, std::span(&id, 1));
  }
  // Through a capture folder on disk, fused with ICP rotation compensation (the seed's pipeline).
  const auto dir = test::fresh_temp_dir("garment_recognize");
  for (const std::size_t entry : {std::size_t{0}, std::size_t{3}}) {
    HangingCaptureOptions rig = small_rig(false);
    HangingCaptureTruth truth;
    truth.entry = static_cast<int>(entry);
    const auto capture = dir / ("capture" + std::to_string(entry));
    write_hanging_capture(capture, db[entry], rig, truth);
    HangingCaptureOptions read;
    HangingCaptureTruth read_truth;
    ASSERT_TRUE(read_hanging_capture_json(capture, read, read_truth));
    EXPECT_EQ(read_truth.entry, static_cast<int>(entry));
    EXPECT_EQ(read.frames, rig.frames);
    const HangingReconstruction r = reconstruct_hanging_capture_folder(capture, read);
    const GarmentFeature f = compute_volume_feature(*r.volume, r.world_to_garment);
    float d[2];
    std::int64_t label[2];
    index.search(f.code, 2, d, label);
    EXPECT_EQ(label[0], static_cast<std::int64_t>(entry)) << "distances " << d[0] << ", " << d[1];
  }
}

TEST(GarmentCapture, RejectsBadRigsAndGarmentsThatDoNotFit) {
  HangingCaptureOptions o;
  o.frames = 0;
  EXPECT_THROW(plan_hanging_capture(o), InputError);
  o = HangingCaptureOptions{};
  o.camera_distance = 0.5;  // inside the 2 m deep volume
  EXPECT_THROW(plan_hanging_capture(o), InputError);
  const auto dir = test::fresh_temp_dir("garment_capture_bad");
  HangingCaptureOptions rig = small_rig(false);
  EXPECT_THROW(write_hanging_capture(dir / "c", test::stacked_cylinders(0.05f, 0.5f, 0.5f), rig), Error);
  EXPECT_FALSE(std::filesystem::exists(dir / "c"));
}

}  // namespace
}  // namespace mrf3d
