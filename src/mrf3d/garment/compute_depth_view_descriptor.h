#pragma once
// The per-frame global depth descriptor of the Li et al. 2014 baseline (seed §4.5.3: "performs recognition directly
// on individual raw depth images ... and uses majority voting"). Li et al. classify each depth frame of the hanging
// garment against depth images rendered from the simulated database; here the classifier is a nearest neighbour
// over this descriptor (garment/depth_view_index.h).
//
// Descriptor of one depth frame (dimension grid² + 2):
//   1. segmentation: the pixels whose camera-frame point lies inside the rig's box (seed §4.3.1, as the fusion);
//   2. a SQUARE window centred on the garment's pixel bounding box, side = the box's longer side: the aspect ratio
//      of the silhouette (long and thin when held by a leg end, wide when held by the waist) is kept, unlike a
//      crop stretched to the grid;
//   3. grid × grid cells, each the mean of supersamples × supersamples nearest-pixel samples of
//      (z − z_median) / side_m for garment pixels (clamped to ±background) and `background` elsewhere, where
//      side_m = side_px · z_median / f is the window's physical size: depth relative to the garment's median
//      depth, in units of its own size, so the shape term does not depend on the distance to the camera and is
//      robust to the Kinect's depth noise (averaged over a cell, median-centred) and to holes at the edges;
//   4. two more values, the garment's physical width and height [m] × size_weight: the absolute size, which the
//      scale-normalised grid drops and which differs between grasp points (a garment held by a corner hangs
//      longer) — the camera is fixed, so it is measured reliably.
#include <span>

#include "mrf3d/geometry/image.h"
#include "mrf3d/geometry/pinhole_camera_intrinsic.h"
#include "mrf3d/sensor/depth_to_points.h"

namespace mrf3d {

struct DepthViewDescriptorOptions {
  int grid = 32;             // cells per side of the window
  int supersamples = 3;      // samples per cell side (nearest pixel each)
  float background = 1.0f;   // cell value outside the silhouette (relative-depth units: behind the garment)
  float size_weight = 32.f;  // weight of the physical width and height [1/m] against the grid's cells
  int min_pixels = 20;       // fewer garment pixels than this: no descriptor (an empty frame)
};

// Dimension of the descriptor: grid² + 2. Throws mrf3d::InputError("depth view descriptor", field, problem) on
// grid < 2, supersamples < 1, a non-finite or non-positive background or a negative size_weight.
int depth_view_descriptor_size(const DepthViewDescriptorOptions& options);

// Inputs: depth (one channel, metres, 0 = none) of the camera `intrinsic` (same size); box: the camera-frame
// segmentation box; options. Output: `out` (depth_view_descriptor_size values) is filled. Returns false, and
// fills `out` with the empty silhouette (background cells, zero size), when fewer than min_pixels pixels lie in
// the box. Throws mrf3d::Error if the sizes differ, and what depth_view_descriptor_size throws.
bool compute_depth_view_descriptor(const DepthImage& depth, const PinholeCameraIntrinsic& intrinsic,
                                   const CameraBox& box, const DepthViewDescriptorOptions& options,
                                   std::span<float> out);

}  // namespace mrf3d
