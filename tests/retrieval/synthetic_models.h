#pragma once
// Synthetic "database models" for the RTF tests: a model is a set of parts, each a descriptor prototype placed at a
// 3D position; its features are noisy copies of the prototypes at jittered positions around their part.
#include <Eigen/Core>
#include <cstdlib>
#include <random>
#include <vector>

#include "mrf3d/core/split_proposer.h"
#include "mrf3d/geometry/eigen_types.h"
#include "mrf3d/util/random.h"

namespace mrf3d::test {

inline bool sanitized() { return std::getenv("MRF3D_SANITIZED") != nullptr; }

struct SyntheticModel {
  RowMatrixXf prototypes;  // parts × dim descriptor prototypes
  Points3f centres;        // parts × 3 part positions in [0, 1]³
};

struct SyntheticFeatures {
  RowMatrixXf descriptors;  // n × dim
  Points3f positions;       // n × 3
};

inline SyntheticModel random_model(int parts, int dim, Rng& rng) {
  std::normal_distribution<float> g(0.0f, 1.0f);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  SyntheticModel m{RowMatrixXf(parts, dim), Points3f(parts, 3)};
  for (int p = 0; p < parts; ++p) {
    for (int j = 0; j < dim; ++j) m.prototypes(p, j) = 3.0f * g(rng);
    for (int a = 0; a < 3; ++a) m.centres(p, a) = u(rng);
  }
  return m;
}

// per_part features per part: descriptor = prototype + noise·N(0, I), position = centre + 0.02·N(0, I).
inline SyntheticFeatures sample_features(const SyntheticModel& m, int per_part, float noise, Rng& rng) {
  std::normal_distribution<float> g(0.0f, 1.0f);
  const auto parts = m.prototypes.rows(), dim = m.prototypes.cols();
  SyntheticFeatures f{RowMatrixXf(parts * per_part, dim), Points3f(parts * per_part, 3)};
  for (Eigen::Index p = 0, r = 0; p < parts; ++p)
    for (int i = 0; i < per_part; ++i, ++r) {
      for (Eigen::Index j = 0; j < dim; ++j) f.descriptors(r, j) = m.prototypes(p, j) + noise * g(rng);
      for (int a = 0; a < 3; ++a) f.positions(r, a) = m.centres(p, a) + 0.02f * g(rng);
    }
  return f;
}

}  // namespace mrf3d::test
