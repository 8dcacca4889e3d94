#pragma once
// A Kinect v1 (structured light) depth noise model, applied to a noise-free DepthRender. Per output pixel, in order:
//  1. lateral noise at depth edges: pixels within 2σ_L (at least 1 px) of a depth discontinuity (a miss next to a
//     hit, or neighbours whose depths differ by more than edge_jump_relative·z) take the depth, normal and shadow
//     flag of a neighbour displaced by a rounded Gaussian offset of σ_L = 0.8 px per axis (Nguyen et al. 2012,
//     fig. 6), which makes silhouettes ragged; pixels away from edges keep their own sample (on smooth surfaces the
//     axial model already covers the noise);
//  2. axial noise: z += N(0, σ_z(z, θ)²) with σ_z(z, θ) = 0.0012 + 0.0019 (z − 0.4)² [m] plus the angular term
//     0.0001/√z · θ²/(π/2 − θ)² (Nguyen, Izadi & Lovell 2012, eq. 5), θ the angle between the ray and the normal;
//  3. disparity quantisation: the disparity d = f·b/z [px] is rounded to 1/subpixel px, i.e. depth takes only the
//     values z = 1 / (c1·k + c0), k a positive integer, c1 = 1/(subpixel·f·b), c0 = 0 (Khoshelham & Elberink 2012
//     with the reference plane at infinity; baseline b = 0.075 m, f = 580 px, 1/8 px subpixel);
//  4. dropout (pixel set to 0): measured depth outside the working range [min_depth, max_depth]; grazing angles
//     θ > max_incidence_deg; random dropout with probability min(1, random_dropout / cos²θ); and the IR shadow:
//     the projector sits at +baseline along the camera's x axis, so along each image row (the epipolar line) a
//     surface point at column u and depth z is lit only if no point to its right (larger u) has a smaller projector
//     column u − fx·b/z; unlit points get no measurement (a pixel-accurate scan-line occlusion test on the render).
// Everything is parallel over rows with one derive_rng(seed, row) stream each (the seed is one draw from `rng`), so
// the output depends on the seed only, not on the thread count.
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
  bool axial = true;                  // switch: axial noise (each effect can be turned off for tests and ablations)
  bool lateral = true;                // switch: lateral noise at depth edges
  bool quantize = true;               // switch: disparity quantisation
  bool dropout = true;                // range, grazing-angle and random dropout
  bool ir_shadow = true;              // projector shadow next to depth discontinuities (needs dropout too)
  double edge_jump_relative = 0.02;   // neighbour depths differing by more than this fraction of z form an edge
};

// Axial standard deviation σ_z in metres at depth z [m] (> 0) and incidence angle theta [rad] (the model above).
// theta is clamped to [0, π/2 − 1e-3] so the angular term stays finite.
double kinect_axial_sigma(double z, double theta);

// Returns the noisy depth image for `render` (0 = no measurement). `intrinsic` is the camera of the render (same
// size as its images; mrf3d::InputError otherwise, or when an option is out of range).
DepthImage apply_kinect_noise(const DepthRender& render, const PinholeCameraIntrinsic& intrinsic,
                              const KinectNoiseOptions& options, Rng& rng);

}  // namespace mrf3d
