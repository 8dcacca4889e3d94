#pragma once
// Parsing helpers for option values that CLI11 does not know: "x,y,z" vectors and camera-space boxes.
#include <Eigen/Core>
#include <string>
#include <vector>

#include "mrf3d/sensor/depth_to_points.h"

namespace mrf3d::cli {

// "a,b,c,..." → exactly n finite numbers; throws UsageError naming `option` otherwise.
std::vector<double> parse_numbers(const std::string& text, std::size_t n, const std::string& option);
Eigen::Vector3d parse_vector3(const std::string& text, const std::string& option);
// "xmin,ymin,zmin,xmax,ymax,zmax" with min < max on every axis.
CameraBox parse_box(const std::string& text, const std::string& option);

}  // namespace mrf3d::cli
