#pragma once
// Garment meshes for the garment commands: read, scaled to metres, cleaned to one connected simulation-ready part.
#include <filesystem>
#include <string>
#include <vector>

#include "mrf3d/geometry/triangle_mesh.h"

namespace mrf3d {

// Per-triangle-corner texture coordinates: row 3t+k is (u, v) of corner k of triangle t.
using CornerUVs = Eigen::Matrix<float, Eigen::Dynamic, 2, Eigen::RowMajor>;

// How a garment file is turned into a rest mesh.
struct GarmentMeshOptions {
  double scale = 1.0;            // multiplies every coordinate to give metres (cm file: 0.01, dm: 0.1, in: 0.0254)
  double min_size = 0.05;        // smallest plausible longest bounding-box side after scaling [m]
  double max_size = 5.0;         // largest plausible longest bounding-box side after scaling [m]
  double weld_tolerance = 1e-4;  // vertices closer than this (after scaling) are merged [m]
  double min_kept_area = 0.5;    // the kept part must hold more than this share of the area
};

// A garment rest mesh and what was done to it.
struct GarmentMesh {
  TriangleMesh mesh;                 // metres, welded, degenerate triangles removed, the largest connected part only
  CornerUVs corner_uv;               // the file's own UVs per corner of mesh's triangles, or 0 rows
  std::vector<int> file_vertex;      // mesh vertex → a vertex index of the file (one of those welded into it)
  int file_vertices = 0;             // vertices in the file
  int file_triangles = 0;            // triangles in the file (polygons fan-triangulated by io)
  int welded_vertices = 0;           // file vertices merged into another (seams split in the file)
  int degenerate_triangles = 0;      // triangles dropped for repeated vertices after welding
  int parts = 0;                     // connected parts after welding
  double dropped_area_fraction = 0;  // share of the surface area in the parts that were dropped
  double area = 0;                   // surface area of mesh [m²]
  double size = 0;                   // longest bounding-box side of mesh [m]
};

// Reads a garment mesh (PLY, OBJ with its vt, OFF, STL) and prepares it (see prepare_garment_mesh).
// Throws mrf3d::InputError naming the file for an unreadable file, no faces, non-finite coordinates, a scale that
// is not positive and finite, an implausible size after scaling, or a largest part below min_kept_area.
GarmentMesh read_garment_mesh(const std::filesystem::path& path, const GarmentMeshOptions& options);

// The same on a mesh in memory. Several connected parts: coincident vertices (within weld_tolerance) are merged
// first, which rejoins parts that a file splits along seams or UV cuts; of what stays apart, the largest part (by
// area) is kept as the garment, the others (buttons, labels, loose pieces) are dropped and reported — a hanging
// simulation only holds the part it grasps. uv: corner UVs of `mesh`'s triangles or 0 rows; source names the input.
GarmentMesh prepare_garment_mesh(const TriangleMesh& mesh, const CornerUVs& uv, const GarmentMeshOptions& options,
                                 const std::string& source);

}  // namespace mrf3d
