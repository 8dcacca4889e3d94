// mrf3d compare: Chamfer and Hausdorff distance and coverage between two surfaces (meshes or point clouds).
#include "cli_common.h"
#include "mrf3d/geometry/compare_surfaces.h"
#include "mrf3d/geometry/sample_surface.h"
#include "mrf3d/io/read_mesh_or_point_cloud.h"
#include "mrf3d/util/error.h"

namespace mrf3d::cli {

namespace {
// Dense samples of a surface: area-uniform samples of a mesh, or the points of a cloud.
Points3f surface_samples(const MeshOrPointCloud& g, int count, Rng& rng) {
  return g.mesh ? sample_surface(*g.mesh, count, rng) : g.cloud.points();
}
}  // namespace

void register_compare(Registration r) {
  struct Args {
    std::string a, b;
    int samples = 200000;
    double tolerance = 0, tolerance_rel = 0.01;
  };
  auto args = std::make_shared<Args>();
  CLI::App* sub = r.root.add_subcommand(
      "compare", "Compare surfaces A and B: symmetric Chamfer, Hausdorff, and coverage of A by B within a tolerance");
  sub->add_option("a", args->a, "Reference surface A (mesh or point cloud)")->required();
  sub->add_option("b", args->b, "Surface B (mesh or point cloud)")->required();
  sub->add_option("--samples", args->samples, "Surface samples per mesh")->check(CLI::Range(100, 100000000));
  sub->add_option("--tolerance", args->tolerance, "Coverage tolerance in A's units (overrides --tolerance-rel)")
      ->check(CLI::PositiveNumber);
  sub->add_option("--tolerance-rel", args->tolerance_rel,
                  "Coverage tolerance as a fraction of A's bounding-box diagonal")
      ->check(CLI::PositiveNumber);
  add_common_options(*sub, r.common);
  sub->callback([args, &run = r.run, &common = r.common] {
    run = [args, &common] {
      const MeshOrPointCloud a = read_mesh_or_point_cloud(args->a);
      const MeshOrPointCloud b = read_mesh_or_point_cloud(args->b);
      Rng rng(common.seed);
      const Points3f pa = surface_samples(a, args->samples, rng);
      const Points3f pb = surface_samples(b, args->samples, rng);
      const double diagonal = (pa.colwise().maxCoeff() - pa.colwise().minCoeff()).norm();
      const double tolerance = args->tolerance > 0 ? args->tolerance : args->tolerance_rel * diagonal;
      const SurfaceComparison c = compare_surfaces(pa, pb, tolerance);
      print_result(common, {{"a", args->a},
                            {"b", args->b},
                            {"chamfer", c.chamfer},
                            {"hausdorff", c.hausdorff},
                            {"mean_a_to_b", c.mean_a_to_b},
                            {"mean_b_to_a", c.mean_b_to_a},
                            {"coverage", c.coverage},
                            {"tolerance", c.tolerance},
                            {"a_diagonal", diagonal},
                            {"chamfer_relative", diagonal > 0 ? c.chamfer / diagonal : 0.0},
                            {"samples_a", pa.rows()},
                            {"samples_b", pb.rows()}});
      return 0;
    };
  });
}

}  // namespace mrf3d::cli
