#include <mrf3d/geometry/triangle_mesh.h>

#include <iostream>

int main() {
  mrf3d::Points3f v(3, 3);
  v << 0, 0, 0, 1, 0, 0, 0, 1, 0;
  mrf3d::Triangles3i f(1, 3);
  f << 0, 1, 2;
  mrf3d::TriangleMesh mesh(v, f);
  std::cout << "vertices " << mesh.num_vertices() << "\n";
}
