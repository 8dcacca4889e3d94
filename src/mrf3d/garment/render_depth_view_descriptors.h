#pragma once
// The database side of the Li et al. 2014 baseline: depth images of a simulated hanging state rendered by the
// capture rig's own camera from `views` turntable angles about the vertical line through the held point, each
// reduced to its depth view descriptor (garment/compute_depth_view_descriptor.h). Noise-free: the database is the
// simulation, as in Li et al. 2014, whose classifier is trained on rendered depth of simulated garments.
#include <vector>

#include "mrf3d/garment/compute_depth_view_descriptor.h"
#include "mrf3d/garment/hanging_capture.h"
#include "mrf3d/geometry/triangle_mesh.h"

namespace mrf3d {

// Inputs: hanging_mesh — a database entry's settled state (garment frame: held point at the origin, gravity −z);
// rig — the capture rig (camera, grasp height, segmentation box; its frame count is ignored); views ≥ 1: view v
// turns the garment by 2π·v/views, as frame v of a `views`-frame turntable capture; options.
// Output: views × depth_view_descriptor_size(options) floats, row-major (view v at row v). A view in which the
// garment is not seen gets the empty descriptor. Throws mrf3d::Error on an empty mesh or views < 1, and what
// plan_hanging_capture throws.
std::vector<float> render_depth_view_descriptors(const TriangleMesh& hanging_mesh, const HangingCaptureOptions& rig,
                                                 int views, const DepthViewDescriptorOptions& options = {});

}  // namespace mrf3d
