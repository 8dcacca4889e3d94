// The Li et al. 2014 baseline pieces: depth view descriptor, DepthViewIndex, the frame vote.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <vector>

#include "garment_shapes.h"
#include "mrf3d/garment/compute_depth_view_descriptor.h"
#include "mrf3d/garment/depth_view_index.h"
#include "mrf3d/garment/reconstruct_hanging_garment.h"
#include "mrf3d/garment/render_depth_view_descriptors.h"
#include "mrf3d/garment/vote_frame_labels.h"
#include "mrf3d/util/error.h"
#include "test_data.h"

namespace mrf3d {
namespace {

bool sanitized() { return std::getenv("MRF3D_SANITIZED") != nullptr; }

// A small, coarse rig: a 320 × 240 camera, a 0.6 × 0.8 × 0.6 m volume at 64 voxels per metre, the known rotation.
HangingCaptureOptions small_rig(int frames, bool noise) {
  HangingCaptureOptions o;
  o.intrinsic = PinholeCameraIntrinsic(320, 240, 262.5, 262.5, 159.5, 119.5);
  o.frames = frames;
  o.known_rotation = true;
  o.volume_dims = {40, 52, 40};
  o.voxels_per_metre = 64;
  o.noise = noise;
  o.seed = 5;
  return o;
}

// The index of the rendered views of every synthetic garment: id = entry · views + view.
DepthViewIndex view_index(const std::vector<TriangleMesh>& garments, const HangingCaptureOptions& rig, int views,
                          const DepthViewDescriptorOptions& o) {
  DepthViewIndex index(depth_view_descriptor_size(o));
  for (std::size_t e = 0; e < garments.size(); ++e) {
    const std::vector<float> d = render_depth_view_descriptors(garments[e], rig, views, o);
    std::vector<std::int64_t> ids(static_cast<std::size_t>(views));
    for (int v = 0; v < views; ++v) ids[static_cast<std::size_t>(v)] = static_cast<std::int64_t>(e) * views + v;
    index.add(d, ids);
  }
  return index;
}

// Per-frame descriptors of a simulated capture, taken from the frames the reconstruction fuses.
std::vector<float> capture_descriptors(const TriangleMesh& garment, const HangingCaptureOptions& rig,
                                       const DepthViewDescriptorOptions& o, std::vector<bool>& seen) {
  const HangingCaptureSetup setup = plan_hanging_capture(rig);
  const int dim = depth_view_descriptor_size(o);
  std::vector<float> out(static_cast<std::size_t>(rig.frames) * dim);
  seen.assign(static_cast<std::size_t>(rig.frames), false);
  int observed = 0;
  const HangingReconstruction r = reconstruct_hanging_garment(garment, rig, {}, [&](int f, const DepthImage& depth) {
    ++observed;
    seen[static_cast<std::size_t>(f)] =
        compute_depth_view_descriptor(depth, rig.intrinsic, setup.segmentation_box, o,
                                      std::span(out).subspan(static_cast<std::size_t>(f) * dim, dim));
  });
  EXPECT_EQ(observed, rig.frames);
  EXPECT_GE(r.observer_seconds, 0);
  return out;
}

TEST(DepthViewIndex, NoiseFreeFrameFindsItsOwnRenderedView) {
  const std::vector<TriangleMesh> garments = test::synthetic_garments();
  const int views = sanitized() ? 6 : 12;
  const DepthViewDescriptorOptions o;
  const DepthViewIndex index = view_index(garments, small_rig(views, false), views, o);
  ASSERT_EQ(index.ntotal(), static_cast<std::int64_t>(garments.size()) * views);
  // A noise-free capture with twice as many frames: even frames are the views' own angles.
  const std::size_t checked = sanitized() ? 2 : garments.size();
  for (std::size_t e = 0; e < checked; ++e) {
    std::vector<bool> seen;
    const std::vector<float> q = capture_descriptors(garments[e], small_rig(2 * views, false), o, seen);
    std::vector<float> d(static_cast<std::size_t>(2 * views));
    std::vector<std::int64_t> l(d.size());
    index.search(q, 1, d, l);
    for (int f = 0; f < 2 * views; ++f) {
      ASSERT_TRUE(seen[static_cast<std::size_t>(f)]) << "frame " << f;
      if (f % 2 != 0) continue;  // between two views (15° off): close shapes may match another entry's view
      EXPECT_EQ(l[static_cast<std::size_t>(f)], static_cast<std::int64_t>(e) * views + f / 2) << "frame " << f;
      EXPECT_LT(d[static_cast<std::size_t>(f)], 1e-6f) << "frame " << f;
    }
  }
}

TEST(DepthViewIndex, NoisyCaptureVotesForItsEntry) {
  const std::vector<TriangleMesh> garments = test::synthetic_garments();
  const int views = 12, frames = sanitized() ? 8 : 24;
  const DepthViewDescriptorOptions o;
  const DepthViewIndex index = view_index(garments, small_rig(views, false), views, o);
  for (std::size_t e = 0; e < garments.size(); e += sanitized() ? 2 : 1) {
    std::vector<bool> seen;
    const std::vector<float> q = capture_descriptors(garments[e], small_rig(frames, true), o, seen);
    std::vector<float> d(static_cast<std::size_t>(frames));
    std::vector<std::int64_t> l(d.size());
    index.search(q, 1, d, l);
    for (auto& label : l) label /= views;  // vote over entries
    const FrameVote v = vote_frame_labels(l, d);
    EXPECT_EQ(v.label, static_cast<std::int64_t>(e));
    EXPECT_EQ(v.voters, frames);
    EXPECT_GE(3 * v.votes, frames);  // a plurality, at least a third of the frames
  }
}

TEST(DepthViewIndex, EmptyFrameHasNoDescriptor) {
  const HangingCaptureOptions rig = small_rig(4, false);
  const HangingCaptureSetup setup = plan_hanging_capture(rig);
  const DepthViewDescriptorOptions o;
  std::vector<float> out(static_cast<std::size_t>(depth_view_descriptor_size(o)), -5.f);
  DepthImage far(rig.intrinsic.width(), rig.intrinsic.height(), 1, 9.f);  // everything behind the box
  EXPECT_FALSE(compute_depth_view_descriptor(far, rig.intrinsic, setup.segmentation_box, o, out));
  EXPECT_EQ(out.front(), o.background);
  EXPECT_EQ(out.back(), 0.f);
  DepthImage wrong(10, 10, 1, 1.f);
  EXPECT_THROW(compute_depth_view_descriptor(wrong, rig.intrinsic, setup.segmentation_box, o, out), Error);
  DepthViewDescriptorOptions bad;
  bad.grid = 1;
  EXPECT_THROW(depth_view_descriptor_size(bad), InputError);
}

TEST(DepthViewIndex, SearchMetricsPaddingSaveLoad) {
  DepthViewIndex l2(2), l1(2, DepthViewMetric::l1);
  const std::vector<float> data = {0, 0, 3, 0, 2, 2};
  const std::vector<std::int64_t> ids = {10, 11, 12};
  l2.add(data, ids);
  l1.add(data, ids);
  const std::vector<float> q = {2.2f, 0};
  std::vector<float> d(4);
  std::vector<std::int64_t> l(4);
  // L2²: 4.84 (10), 0.64 (11), 4.04 (12); L1: 2.2, 0.8, 2.2 → the tie keeps insertion order.
  l2.search(q, 4, d, l);
  EXPECT_EQ(l, (std::vector<std::int64_t>{11, 12, 10, -1}));
  EXPECT_NEAR(d[0], 0.64f, 1e-5f);
  EXPECT_TRUE(std::isinf(d[3]));
  l1.search(q, 4, d, l);
  EXPECT_EQ(l, (std::vector<std::int64_t>{11, 10, 12, -1}));
  EXPECT_NEAR(d[1], 2.2f, 1e-5f);
  EXPECT_THROW(l2.add(std::vector<float>{1, 2, 3}, ids), Error);
  EXPECT_THROW(l2.add(std::vector<float>{1, NAN}, std::vector<std::int64_t>{1}), Error);

  const auto dir = test::fresh_temp_dir("depth_view_index");
  l1.metadata = "test";
  l1.save(dir / "views.bin");
  const DepthViewIndex back = DepthViewIndex::load(dir / "views.bin");
  EXPECT_EQ(back.metric(), DepthViewMetric::l1);
  EXPECT_EQ(back.descriptors(), l1.descriptors());
  EXPECT_EQ(back.ids(), l1.ids());
  EXPECT_EQ(back.metadata, "test");
  std::filesystem::resize_file(dir / "views.bin", std::filesystem::file_size(dir / "views.bin") - 3);
  EXPECT_THROW(DepthViewIndex::load(dir / "views.bin"), InputError);
  l2.reset();
  EXPECT_EQ(l2.ntotal(), 0);
  l2.search(q, 1, std::span(d).first(1), std::span(l).first(1));
  EXPECT_EQ(l[0], -1);
}

TEST(DepthViewIndex, VoteMajorityThenSmallestSummedDistance) {
  const std::vector<std::int64_t> labels = {3, 5, 3, 5, -1, 7};
  const std::vector<float> dist = {1, 0.5f, 1, 0.5f, 0, 0.1f};
  const FrameVote v = vote_frame_labels(labels, dist);
  EXPECT_EQ(v.label, 5);  // 3 and 5 both have 2 votes; 5's summed distance 1 < 2
  EXPECT_EQ(v.votes, 2);
  EXPECT_EQ(v.voters, 5);
  EXPECT_DOUBLE_EQ(v.distance, 1.0);
  const std::vector<std::int64_t> more = {3, 3, 5};
  EXPECT_EQ(vote_frame_labels(more, std::vector<float>{9, 9, 0}).label, 3);
  EXPECT_EQ(vote_frame_labels(std::vector<std::int64_t>{-1}, std::vector<float>{0}).label, -1);
  EXPECT_THROW(vote_frame_labels(more, std::vector<float>{0}), Error);
}

}  // namespace
}  // namespace mrf3d
