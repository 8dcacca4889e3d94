#pragma once
// Synthetic hanging "garments" for the garment tests: closed surfaces of revolution and boxes hanging below the
// origin (garment frame: metres, held point at the origin, gravity −z).
#include <cmath>
#include <numbers>
#include <vector>

#include "mrf3d/geometry/triangle_mesh.h"

namespace mrf3d::test {

// A flat nu × nv grid: vertex (i, j) (index j·nu + i) at origin + u·i/(nu − 1) + v·j/(nv − 1); each cell split into
// the triangles (a, b, d) and (a, d, c) of its corners a = (i, j), b = (i + 1, j), c = (i, j + 1), d = (i + 1, j + 1).
inline TriangleMesh grid_sheet(int nu, int nv, const Eigen::Vector3f& origin, const Eigen::Vector3f& u,
                               const Eigen::Vector3f& v) {
  Points3f p(nu * nv, 3);
  for (int j = 0; j < nv; ++j)
    for (int i = 0; i < nu; ++i)
      p.row(j * nu + i) = (origin + u * (static_cast<float>(i) / static_cast<float>(nu - 1)) +
                           v * (static_cast<float>(j) / static_cast<float>(nv - 1)))
                              .transpose();
  Triangles3i t(2 * (nu - 1) * (nv - 1), 3);
  int r = 0;
  for (int j = 0; j + 1 < nv; ++j)
    for (int i = 0; i + 1 < nu; ++i) {
      const int a = j * nu + i, b = a + 1, c = a + nu, d = c + 1;
      t.row(r++) << a, b, d;
      t.row(r++) << a, d, c;
    }
  return TriangleMesh(std::move(p), std::move(t));
}

// A closed surface swept about the vertical line through (cx, cy): `profile` lists (z, radius) from the top down
// (radius > 0); each ring is an ellipse with semi-axes radius (x) and aspect · radius (y); consecutive rings are
// joined, the top and bottom are capped. (aspect < 1 breaks the rotational symmetry, so that ICP can observe the
// turntable's rotation, as on a real garment.)
inline TriangleMesh revolve(const std::vector<std::pair<float, float>>& profile, float aspect = 1, float cx = 0,
                            float cy = 0, int segments = 48) {
  const int rings = static_cast<int>(profile.size());
  Points3f v(rings * segments + 2, 3);
  for (int r = 0; r < rings; ++r)
    for (int s = 0; s < segments; ++s) {
      const float a = 2 * std::numbers::pi_v<float> * s / segments;
      v.row(r * segments + s) << cx + profile[r].second * std::cos(a), cy + aspect * profile[r].second * std::sin(a),
          profile[r].first;
    }
  const int top = rings * segments, bottom = top + 1;
  v.row(top) << cx, cy, profile.front().first;
  v.row(bottom) << cx, cy, profile.back().first;
  std::vector<int> t;
  for (int r = 0; r + 1 < rings; ++r)
    for (int s = 0; s < segments; ++s) {
      const int a = r * segments + s, b = r * segments + (s + 1) % segments, c = a + segments, d = b + segments;
      t.insert(t.end(), {a, c, b, b, c, d});
    }
  for (int s = 0; s < segments; ++s) {
    t.insert(t.end(), {top, s, (s + 1) % segments});
    const int base = (rings - 1) * segments;
    t.insert(t.end(), {bottom, base + (s + 1) % segments, base + s});
  }
  Triangles3i tri(static_cast<Eigen::Index>(t.size() / 3), 3);
  for (std::size_t i = 0; i < t.size(); ++i)
    tri(static_cast<Eigen::Index>(i / 3), static_cast<Eigen::Index>(i % 3)) = t[i];
  return TriangleMesh(std::move(v), std::move(tri));
}

// A narrow closed cylinder (radius r_top, z ∈ [−h/2, 0]) on a wide one (radius r_bottom, z ∈ [−h, −h/2]).
inline TriangleMesh stacked_cylinders(float r_top, float r_bottom, float h, float aspect = 1) {
  return revolve({{0, r_top}, {-h / 2, r_top}, {-h / 2 - 1e-4f, r_bottom}, {-h, r_bottom}}, aspect);
}

// A small database of distinct hanging shapes (every one ≤ 0.25 m in radius and ≤ 0.6 m high, all with the same
// vertex count, as the entries of one garment database). Every wall is
// sloped: a vertical prism would leave ICP's vertical translation unconstrained (its caps are not seen from a
// camera level with the garment), unlike a real garment's folds.
inline std::vector<TriangleMesh> synthetic_garments() {
  std::vector<TriangleMesh> g;
  g.push_back(revolve({{0, 0.02f}, {-0.15f, 0.18f}, {-0.3f, 0.1f}, {-0.45f, 0.18f}}, 0.45f));        // two bulbs
  g.push_back(revolve({{0, 0.03f}, {-0.2f, 0.0867f}, {-0.4f, 0.1433f}, {-0.6f, 0.2f}}, 0.35f));      // a flat cone
  g.push_back(revolve({{0, 0.03f}, {-0.1f, 0.2f}, {-0.3f, 0.13f}, {-0.5f, 0.06f}}, 0.5f));           // a spindle
  g.push_back(revolve({{0, 0.04f}, {-0.2f, 0.16f}, {-0.35f, 0.1f}, {-0.55f, 0.14f}}, 0.6f, 0.03f));  // off-axis
  g.push_back(revolve({{0, 0.02f}, {-0.25f, 0.22f}, {-0.3f, 0.12f}, {-0.4f, 0.05f}}, 0.4f));         // a wide top
  return g;
}

}  // namespace mrf3d::test
