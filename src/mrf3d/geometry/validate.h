#pragma once
// Checks shared by the geometry types. Each throws mrf3d::Error with a message that says what is wrong.
#include <Eigen/Core>
#include <string>

#include "mrf3d/geometry/eigen_types.h"

namespace mrf3d {

// Throws if any entry of m is NaN or infinite; `what` names the rows ("mesh vertex 12 ...").
void require_finite(const Points3f& m, const std::string& what);

// Throws unless rows == expected or rows == 0.
void require_rows(Eigen::Index rows, Eigen::Index expected, const std::string& what);

}  // namespace mrf3d
