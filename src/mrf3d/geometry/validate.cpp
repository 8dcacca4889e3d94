#include "mrf3d/geometry/validate.h"

#include <cmath>

#include "mrf3d/util/error.h"

namespace mrf3d {

void require_finite(const Points3f& m, const std::string& what) {
  if (m.allFinite()) return;
  for (Eigen::Index i = 0; i < m.rows(); ++i)
    if (!m.row(i).allFinite())
      throw Error(what + " " + std::to_string(i) + " has a non-finite coordinate (NaN or infinity)");
}

void require_rows(Eigen::Index rows, Eigen::Index expected, const std::string& what) {
  if (rows != 0 && rows != expected)
    throw Error(what + ": " + std::to_string(rows) + " rows, expected " + std::to_string(expected));
}

}  // namespace mrf3d
