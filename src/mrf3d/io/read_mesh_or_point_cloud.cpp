#include "mrf3d/io/read_mesh_or_point_cloud.h"

#include <algorithm>
#include <string>

#include "mrf3d/io/read_point_cloud.h"
#include "mrf3d/io/read_triangle_mesh.h"
#include "mrf3d/util/error.h"

namespace mrf3d {

MeshOrPointCloud read_mesh_or_point_cloud(const std::filesystem::path& path) {
  std::string ext = path.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  MeshOrPointCloud out;
  if (ext == ".pcd") {
    out.cloud = read_point_cloud(path);
    return out;
  }
  try {
    out.mesh = read_triangle_mesh(path);
  } catch (const InputError& e) {
    // Only a well-formed file without faces falls back to a point cloud; any other error stands.
    if (ext != ".ply" || e.problem().find("no triangles") == std::string::npos) throw;
    out.cloud = read_point_cloud(path);
  }
  return out;
}

}  // namespace mrf3d
