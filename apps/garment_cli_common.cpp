#include "garment_cli_common.h"

#include <algorithm>
#include <numeric>
#include <random>

namespace mrf3d::cli {

GarmentMaterial gap_material(const std::vector<GarmentMaterial>& db, Rng& rng, int index) {
  std::uniform_real_distribution<float> u(0.25f, 0.75f);
  GarmentMaterial m;
  if (db.size() >= 2) {
    const std::size_t a = std::uniform_int_distribution<std::size_t>(0, db.size() - 2)(rng);
    const GarmentMaterial& p = db[a];
    const GarmentMaterial& q = db[a + 1];
    const float t = u(rng);
    auto mix = [t](float x, float y) { return (1 - t) * x + t * y; };
    m = {"",
         mix(p.stretch_stiffness, q.stretch_stiffness),
         mix(p.bending_stiffness, q.bending_stiffness),
         mix(p.friction, q.friction),
         mix(p.mass_per_area, q.mass_per_area),
         mix(p.damping, q.damping)};
  } else {
    const GarmentMaterial& p = db.front();
    std::uniform_real_distribution<float> s(0.1f, 0.25f);
    auto sign = [&] { return std::bernoulli_distribution(0.5)(rng) ? 1.f : -1.f; };
    m = p;
    m.stretch_stiffness = std::clamp(p.stretch_stiffness * (1 - s(rng)), 0.05f, 1.f);
    m.bending_stiffness = std::clamp(p.bending_stiffness * (1 + sign() * s(rng)), 0.f, 1.f);
    m.mass_per_area = p.mass_per_area * (1 + sign() * s(rng));
  }
  m.name = "gap" + std::to_string(index);
  return m;
}

TriangleMesh marked_rest_mesh(const TriangleMesh& rest, int predicted, int truth) {
  const Points3f& v = rest.vertices();
  const float extent = (v.colwise().maxCoeff() - v.colwise().minCoeff()).norm();
  const float radius = 0.02f * extent;
  Colors3u8 c(v.rows(), 3);
  c.setConstant(170);
  auto paint = [&](int vertex, std::uint8_t r, std::uint8_t g, std::uint8_t b) {
    if (vertex < 0 || vertex >= v.rows()) return;
    for (Eigen::Index i = 0; i < v.rows(); ++i)
      if ((v.row(i) - v.row(vertex)).norm() <= radius) c.row(i) << r, g, b;
  };
  paint(truth, 255, 220, 0);
  paint(predicted, 230, 20, 20);
  TriangleMesh out = rest;
  out.set_vertex_colors(std::move(c));
  return out;
}

PlotSeries error_cdf_series(std::vector<double> errors, const std::string& label) {
  std::sort(errors.begin(), errors.end());
  PlotSeries s{label, {0}, {0}};
  const double n = static_cast<double>(errors.size());
  for (std::size_t k = 0; k < errors.size(); ++k) {
    s.x.push_back(100 * errors[k]);
    s.y.push_back(static_cast<double>(k) / n);
    s.x.push_back(100 * errors[k]);
    s.y.push_back(static_cast<double>(k + 1) / n);
  }
  return s;
}

double mean_of(const std::vector<double>& v) {
  return v.empty() ? 0.0 : std::accumulate(v.begin(), v.end(), 0.0) / static_cast<double>(v.size());
}

double median_of(std::vector<double> v) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

}  // namespace mrf3d::cli
