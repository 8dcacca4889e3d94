#pragma once
// A Kinect v1 (structured light) depth noise model, applied to a noise-free DepthRender:
//  - axial noise: σ_z(z, θ) = 0.0012 + 0.0019 (z − 0.4)² [m], plus the angular term
//    0.0001/√z · θ²/(π/2 − θ)² (Nguyen, Izadi & Lovell 2012, eq. 5), θ the angle between ray and normal;
//  - lateral noise at depth edges: pixels are shifted by σ_L = 0.8 px (Nguyen et al. 2012, fig. 6), i.e. depth is
//    re-sampled from a neighbour pixel displaced by a Gaussian offset, which makes silhouettes ragged;
//  - disparity quantisation: depth is rounded to the 1/8-pixel disparity steps of the sensor
//    (Khoshelham & Elberink 2012: z = 1 / (c1·d' + c0), with baseline 0.075 m, f = 580 px, 1/8 px subpixel);
//  - dropout: no measurement beyond the working range [0.5, 4.0] m, at grazing angles θ > θ_max (75°), with a small
//    random dropout that grows with θ, and in the IR shadow next to depth discontinuities.
// All randomness comes from `rng`.
#include "mrf3d/geometry/pinhole_camera_intrinsic.h"
#include "mrf3d/sensor/raycasting_scene.h"
#include "mrf3d/util/random.h"

namespace mrf3d {

struct KinectNoiseOptions {
  double min_depth = 0.5;             // working range near limit [m]
  double max_depth = 4.0;             // working range far limit [m]
  double max_incidence_deg = 75.0;    // no return beyond this angle between ray and surface normal
  double lateral_sigma_px = 0.8;      // lateral (edge) noise, pixels
  double baseline_m = 0.075;          // IR projector–camera baseline
  double disparity_focal_px = 580.0;  // IR camera focal length used for disparity quantisation
  double subpixel = 8.0;              // disparity resolution: 1/subpixel pixel
  double random_dropout = 0.002;      // base probability of a missing pixel on a frontal surface
  bool axial = true;                  // switches for each effect, for tests and ablations
  bool lateral = true;
  bool quantize = true;
  bool dropout = true;
};

// Axial standard deviation σ_z in metres at depth z [m] and incidence angle theta [rad] (the model above).
double kinect_axial_sigma(double z, double theta);

// Returns the noisy depth image for `render`.
DepthImage apply_kinect_noise(const DepthRender& render, const PinholeCameraIntrinsic& intrinsic,
                              const KinectNoiseOptions& options, Rng& rng);

}  // namespace mrf3d
