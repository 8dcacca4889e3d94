// mrf3d garment grasp-points | simulate: the garment pose database of seed §4.4 (grasp points on the UV map, the
// hanging states simulated with Bullet cloth).
#include <fstream>

#include "cli_common.h"
#include "mrf3d/garment/build_garment_database.h"
#include "mrf3d/garment/compute_grasp_points.h"
#include "mrf3d/garment/read_garment_mesh.h"
#include "mrf3d/io/write_triangle_mesh.h"
#include "mrf3d/util/atomic_write.h"
#include "mrf3d/util/error.h"
#include "mrf3d/util/progress_bar.h"

namespace mrf3d::cli {
namespace {

struct GraspArgs {
  std::string mesh;
  double scale = 1.0;
  double spacing = 0.05;
  std::string symmetry = "quarter";
};

void add_grasp_options(CLI::App* sub, GraspArgs& a) {
  sub->add_option("--mesh", a.mesh, "Garment mesh (OBJ with its UVs, PLY, OFF, STL)")->required();
  sub->add_option("--scale", a.scale, "Scale of the file's units to metres (cm: 0.01, dm: 0.1, inch: 0.0254)")
      ->check(CLI::PositiveNumber);
  sub->add_option("--spacing", a.spacing, "Grasp-point spacing on the surface [m]")->check(CLI::PositiveNumber);
  sub->add_option("--symmetry", a.symmetry, "quarter: keep one quarter (front/back, left/right symmetric garments)")
      ->check(CLI::IsMember({"quarter", "none"}));
}

struct Prepared {
  GarmentMesh garment;
  GraspPointResult grasp;
};

Prepared prepare(const GraspArgs& a, std::uint64_t seed) {
  GarmentMeshOptions mo;
  mo.scale = a.scale;
  Prepared p;
  p.garment = read_garment_mesh(a.mesh, mo);
  GraspPointOptions go;
  go.spacing = a.spacing;
  go.symmetry = a.symmetry == "none" ? GraspSymmetry::none : GraspSymmetry::quarter;
  go.seed = seed;
  p.grasp = naming_input(a.mesh, [&] { return compute_grasp_points(p.garment, go); });
  return p;
}

nlohmann::json mesh_summary(const GarmentMesh& g) {
  return {{"vertices", g.mesh.num_vertices()},
          {"triangles", g.mesh.num_triangles()},
          {"file_vertices", g.file_vertices},
          {"welded_vertices", g.welded_vertices},
          {"parts", g.parts},
          {"dropped_area_fraction", g.dropped_area_fraction},
          {"area_m2", g.area},
          {"size_m", g.size}};
}

}  // namespace

void register_garment(Registration r) {
  CLI::App& group = command_group(r.root, "garment", "Garment pose recognition (seed ch. 4)");

  {
    struct Args : GraspArgs {
      std::string out, ply;
    };
    auto args = std::make_shared<Args>();
    CLI::App* sub = group.add_subcommand("grasp-points", "Grasp points sampled evenly on the garment's UV map");
    add_grasp_options(sub, *args);
    sub->add_option("--out", args->out, "Output grasp points (JSON)")->required();
    sub->add_option("--ply", args->ply, "Also write the rest mesh with the grasp points marked red (PLY)");
    add_common_options(*sub, r.common);
    sub->callback([args, &run = r.run, &common = r.common] {
      run = [args, &common] {
        const Prepared p = prepare(*args, common.seed);
        nlohmann::json pts = nlohmann::json::array();
        for (const GraspPoint& g : p.grasp.points)
          pts.push_back({{"vertex", g.vertex},
                         {"position", {g.position.x(), g.position.y(), g.position.z()}},
                         {"uv", {g.uv.x(), g.uv.y()}},
                         {"chart", g.chart}});
        nlohmann::json doc{{"format", "mrf3d-grasp-points"},
                           {"version", 1},
                           {"mesh", args->mesh},
                           {"scale", args->scale},
                           {"spacing", args->spacing},
                           {"symmetry", args->symmetry},
                           {"uv_source", p.grasp.uv_source},
                           {"points", pts}};
        if (!args->ply.empty()) {
          TriangleMesh marked = p.garment.mesh;
          Colors3u8 c = Colors3u8::Constant(marked.num_vertices(), 3, 200);
          for (const GraspPoint& g : p.grasp.points) c.row(g.vertex) << 230, 20, 20;
          marked.set_vertex_colors(std::move(c));
          write_triangle_mesh(args->ply, marked);
        }
        write_file_atomically(args->out, [&](const std::filesystem::path& tmp) {
          std::ofstream f(tmp);
          f << doc.dump(1) << "\n";
          f.close();
          if (!f) throw Error(args->out + ": write failed");
        });
        print_result(common, {{"out", args->out},
                              {"grasp_points", p.grasp.points.size()},
                              {"all_grasp_points", p.grasp.all_points},
                              {"uv_source", p.grasp.uv_source},
                              {"charts", p.grasp.charts},
                              {"mesh", mesh_summary(p.garment)}});
        return 0;
      };
    });
  }

  {
    struct Args : GraspArgs {
      std::string out, category, garment, materials = "default";
      int limit = 0, max_sim_vertices = 3000, max_steps = 20000;
      double settle_speed = 0.01;
      bool self_collision = false;
    };
    auto args = std::make_shared<Args>();
    CLI::App* sub = group.add_subcommand(
        "simulate", "Simulate the garment hanging from every grasp point for every material (resumable database)");
    add_grasp_options(sub, *args);
    sub->add_option("--category", args->category, "Garment category (sweater, jeans, shorts, ...)")->required();
    sub->add_option("--garment", args->garment, "Garment name (default: the mesh file's stem)");
    sub->add_option("--out", args->out, "Database folder (created; an existing one is resumed)")->required();
    sub->add_option("--materials", args->materials,
                    "default, or a comma list of soft|medium|stiff or name:stretch:bending:friction:mass[:damping]");
    sub->add_option("--limit", args->limit, "Simulate at most N new entries in this run (0 = all)")
        ->check(CLI::NonNegativeNumber);
    sub->add_option("--max-sim-vertices", args->max_sim_vertices, "Coarsen larger meshes to this many vertices")
        ->check(CLI::Range(4, 1000000));
    sub->add_option("--max-steps", args->max_steps, "Step cap: an entry not settled by then is an error")
        ->check(CLI::Range(1, 10000000));
    sub->add_option("--settle-speed", args->settle_speed, "Stationary below this largest vertex speed [m/s]")
        ->check(CLI::PositiveNumber);
    sub->add_flag("--self-collision", args->self_collision, "Bullet cluster self-collision (several times slower)");
    add_common_options(*sub, r.common);
    sub->callback([args, &run = r.run, &common = r.common] {
      run = [args, &common] {
        GarmentDatabaseOptions o;
        o.materials = parse_garment_materials(args->materials);
        const Prepared p = prepare(*args, common.seed);
        o.garment = args->garment.empty() ? std::filesystem::path(args->mesh).stem().string() : args->garment;
        o.category = args->category;
        o.limit = args->limit;
        o.max_sim_vertices = args->max_sim_vertices;
        o.simulation.max_steps = args->max_steps;
        o.simulation.settle_speed = args->settle_speed;
        o.simulation.self_collision = args->self_collision;
        o.simulation.seed = common.seed;
        GarmentDatabaseReport rep;
        {
          const std::size_t total =
              args->limit > 0 ? static_cast<std::size_t>(args->limit) : p.grasp.points.size() * o.materials.size();
          ProgressBar bar("simulate", total);
          rep = build_garment_database(p.garment.mesh, p.grasp.points, o, args->out, [&] { bar.advance(); });
        }
        nlohmann::json res{{"out", args->out},
                           {"grasp_points", p.grasp.points.size()},
                           {"materials", o.materials.size()},
                           {"entries_total", rep.entries_total},
                           {"already_present", rep.already_present},
                           {"simulated", rep.simulated},
                           {"failed", rep.failed},
                           {"rest_vertices", p.garment.mesh.num_vertices()},
                           {"sim_vertices", rep.sim_vertices},
                           {"mean_seconds_per_entry", rep.mean_seconds},
                           {"max_seconds_per_entry", rep.max_seconds},
                           {"mean_cpu_seconds_per_entry", rep.mean_cpu_seconds},
                           {"mean_settle_steps", rep.mean_steps},
                           {"max_settle_steps", rep.max_steps}};
        print_result(common, res);
        if (rep.failed > 0) {
          std::string msg = args->out + ": " + std::to_string(rep.failed) + " entries did not settle:";
          for (const std::string& f : rep.failures) msg += "\n  " + f;
          throw Error(msg);
        }
        return 0;
      };
    });
  }
}

}  // namespace mrf3d::cli
