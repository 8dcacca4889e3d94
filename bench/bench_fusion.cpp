#include "bench_fusion.h"

#include <dlfcn.h>
#include <tbb/global_control.h>
#include <tbb/info.h>
#include <tbb/parallel_for.h>

#include <Eigen/Geometry>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <fstream>
#include <iostream>
#include <memory>
#include <nanoflann.hpp>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "mrf3d/geometry/eigen_types.h"
#include "mrf3d/sensor/capture_trajectory.h"
#include "mrf3d/sensor/tsdf_volume.h"
#include "mrf3d/util/seconds_since.h"

#ifdef MRF3D_HAVE_OPEN3D
#include <open3d/camera/PinholeCameraIntrinsic.h>
#include <open3d/geometry/Image.h>
#include <open3d/geometry/RGBDImage.h>
#include <open3d/geometry/TriangleMesh.h>
#include <open3d/pipelines/integration/UniformTSDFVolume.h>
#endif

namespace mrf3d::bench {
namespace {

using Clock = std::chrono::steady_clock;

// ---- Synthetic scene: a floor, two spheres and two boxes, rendered analytically (ray casting per pixel). ----
struct Scene {
  struct Sphere {
    Eigen::Vector3d c;  // centre
    double r;           // radius
  };
  struct Box {
    Eigen::Vector3d lo, hi;  // axis-aligned corners
  };
  double floor_z = -0.25;                                                            // plane z = floor_z
  std::vector<Sphere> spheres{{{0.0, 0.0, -0.05}, 0.2}, {{0.3, 0.22, -0.15}, 0.1}};  // spheres
  std::vector<Box> boxes{{{-0.42, -0.3, -0.25}, {-0.17, -0.06, 0.04}},               // a low box
                         {{0.12, -0.42, -0.25}, {0.3, -0.26, 0.22}}};                // a tall box

  // Nearest hit distance along o + s·d (d not normalised), or +inf.
  double hit(const Eigen::Vector3d& o, const Eigen::Vector3d& d) const {
    double best = std::numeric_limits<double>::infinity();
    if (d.z() < 0) {
      const double s = (floor_z - o.z()) / d.z();
      if (s > 0) best = s;
    }
    for (const Sphere& sp : spheres) {
      const Eigen::Vector3d oc = o - sp.c;
      const double a = d.squaredNorm(), b = 2 * oc.dot(d), c = oc.squaredNorm() - sp.r * sp.r;
      const double disc = b * b - 4 * a * c;
      if (disc < 0) continue;
      const double s = (-b - std::sqrt(disc)) / (2 * a);
      if (s > 0) best = std::min(best, s);
    }
    for (const Box& bx : boxes) {
      double t0 = 0, t1 = std::numeric_limits<double>::infinity();
      for (int a = 0; a < 3; ++a) {
        double ta = (bx.lo[a] - o[a]) / d[a], tb = (bx.hi[a] - o[a]) / d[a];
        if (ta > tb) std::swap(ta, tb);
        t0 = std::max(t0, ta);
        t1 = std::min(t1, tb);
      }
      if (t0 <= t1 && t0 > 0) best = std::min(best, t0);
    }
    return best;
  }
};

struct Frame {
  Eigen::Matrix4d camera_to_world;  // pose
  DepthImage depth;                 // metres, 0 = no hit
  ColorImage color;                 // RGB (a shading of the depth)
};

std::vector<Frame> make_frames(const Scene& scene, const PinholeCameraIntrinsic& k, int count, float max_depth) {
  std::vector<Frame> frames(count);
  for (int f = 0; f < count; ++f) {
    const double az = 2 * M_PI * f / count;
    const double height = 0.45 + 0.15 * std::sin(3 * az);
    const Eigen::Vector3d eye(1.1 * std::cos(az), 1.1 * std::sin(az), height);
    Frame& fr = frames[f];
    fr.camera_to_world = mrf3d::look_at(eye, Eigen::Vector3d(0, 0, -0.08), Eigen::Vector3d(0, 0, 1));
    fr.depth = DepthImage(k.width(), k.height(), 1, 0.0f);
    fr.color = ColorImage(k.width(), k.height(), 3, 0);
    const Eigen::Matrix3d r = fr.camera_to_world.topLeftCorner<3, 3>();
    tbb::parallel_for(0, k.height(), [&](int v) {
      for (int u = 0; u < k.width(); ++u) {
        const Eigen::Vector3d d = r * Eigen::Vector3d((u - k.cx()) / k.fx(), (v - k.cy()) / k.fy(), 1.0);
        const double s = scene.hit(eye, d);  // camera z, as d.z = 1 in the camera frame
        if (s < max_depth) {
          fr.depth.at(u, v) = static_cast<float>(s);
          const auto shade = static_cast<std::uint8_t>(std::min(255.0, 80.0 * s));
          fr.color.at(u, v, 0) = shade;
          fr.color.at(u, v, 1) = static_cast<std::uint8_t>(255 - shade);
          fr.color.at(u, v, 2) = 128;
        }
      }
    });
  }
  return frames;
}

// ---- Chamfer distance between two vertex sets (symmetric mean nearest-vertex distance). ----
struct PointsAdaptor {
  const Points3f& p;  // indexed points
  std::size_t kdtree_get_point_count() const { return static_cast<std::size_t>(p.rows()); }
  float kdtree_get_pt(std::size_t i, std::size_t d) const { return p(static_cast<Eigen::Index>(i), d); }
  template <class B>
  bool kdtree_get_bbox(B&) const {
    return false;
  }
};
using KdTree =
    nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<float, PointsAdaptor>, PointsAdaptor, 3>;

double mean_nearest(const Points3f& from, const Points3f& to) {
  PointsAdaptor adaptor{to};
  KdTree tree(3, adaptor, nanoflann::KDTreeSingleIndexAdaptorParams(10));
  tree.buildIndex();
  std::vector<double> dist(static_cast<std::size_t>(from.rows()));
  tbb::parallel_for(Eigen::Index{0}, from.rows(), [&](Eigen::Index i) {
    std::uint32_t idx = 0;
    float d2 = 0;
    const float q[3] = {from(i, 0), from(i, 1), from(i, 2)};
    tree.knnSearch(q, 1, &idx, &d2);
    dist[i] = std::sqrt(d2);
  });
  double sum = 0;
  for (double d : dist) sum += d;
  return dist.empty() ? 0 : sum / static_cast<double>(dist.size());
}

double chamfer(const Points3f& a, const Points3f& b) {
  if (a.rows() == 0 || b.rows() == 0) return std::numeric_limits<double>::quiet_NaN();
  return 0.5 * (mean_nearest(a, b) + mean_nearest(b, a));
}

// ---- One benchmarked volume. ----
struct VolumeCase {
  std::string name;           // label in the output
  TsdfVolumeOptions options;  // mrf3d volume
  bool open3d = false;        // run Open3D on the same (cubic) volume
  int open3d_frames = 0;      // frames for Open3D
  bool chamfer = false;       // compare meshes
  std::string open3d_note;    // why Open3D is not run, when it is not
};

double process_cpu_seconds() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

// Wall and process CPU seconds of n calls. On a shared machine wall time includes waiting for the cores; CPU
// time is the work done (all threads together).
struct Timing {
  double wall_s;  // elapsed
  double cpu_s;   // process CPU time, all threads
};
template <class F>
Timing time_frames(int n, F&& integrate_one) {
  const double c0 = process_cpu_seconds();
  const auto t0 = Clock::now();
  for (int f = 0; f < n; ++f) integrate_one(f);
  return {seconds_since(t0), process_cpu_seconds() - c0};
}

#ifdef MRF3D_HAVE_OPEN3D
// OpenMP thread count, set through the runtime Open3D links (Open3D's mesh extraction is not thread-safe).
void set_omp_threads(int n) {
  using Fn = void (*)(int);
  if (auto fn = reinterpret_cast<Fn>(dlsym(RTLD_DEFAULT, "omp_set_num_threads"))) fn(n);
}
int get_omp_threads() {
  using Fn = int (*)();
  if (auto fn = reinterpret_cast<Fn>(dlsym(RTLD_DEFAULT, "omp_get_max_threads"))) return fn();
  return 1;
}

std::vector<std::shared_ptr<open3d::geometry::RGBDImage>> to_open3d(const std::vector<Frame>& frames, float max_depth) {
  std::vector<std::shared_ptr<open3d::geometry::RGBDImage>> out;
  for (const Frame& f : frames) {
    open3d::geometry::Image depth, color;
    depth.Prepare(f.depth.width(), f.depth.height(), 1, 4);
    std::copy(f.depth.data(), f.depth.data() + f.depth.size(), reinterpret_cast<float*>(depth.data_.data()));
    color.Prepare(f.color.width(), f.color.height(), 3, 1);
    std::copy(f.color.data(), f.color.data() + f.color.size(), color.data_.data());
    out.push_back(open3d::geometry::RGBDImage::CreateFromColorAndDepth(color, depth, 1.0, max_depth, false));
  }
  return out;
}
#endif

}  // namespace

int run_fusion_bench(const FusionBenchOptions& opt) {
  const int threads = opt.threads > 0 ? opt.threads : tbb::info::default_concurrency();
  tbb::global_control limit(tbb::global_control::max_allowed_parallelism, threads);
#ifdef MRF3D_HAVE_OPEN3D
  set_omp_threads(threads);
#endif
  const PinholeCameraIntrinsic k;  // 640×480, fx = fy = 525, cx = 319.5, cy = 239.5
  const float max_depth = 4.0f;
  const Scene scene;
  const std::vector<Frame> frames = make_frames(scene, k, opt.frames, max_depth);

  std::vector<VolumeCase> cases;
  {
    VolumeCase c;
    c.name = "256^3";
    c.options.dims = {256, 256, 256};
    c.options.voxel_size = 0.004f;
    c.options.origin = Eigen::Vector3f::Constant(-0.512f);
    c.options.truncation = 0.016f;
    c.options.max_depth = max_depth;
    c.open3d = true;
    c.open3d_frames = opt.frames;
    c.chamfer = true;
    cases.push_back(c);
  }
  {
    VolumeCase c;  // the largest cube of the garment volume Open3D's cubic volume can hold in this machine's memory
    c.name = "384^3";
    c.options.dims = {384, 384, 384};
    c.options.voxel_size = 1.0f / 384;
    c.options.origin = Eigen::Vector3f::Constant(-0.5f);
    c.options.truncation = 4.0f / 384;
    c.options.max_depth = max_depth;
    c.open3d = true;
    c.open3d_frames = std::min(opt.open3d_frames, opt.frames);
    c.chamfer = true;
    cases.push_back(c);
  }
  {
    VolumeCase c;  // the seed's garment volume
    c.name = "384x768x768";
    c.options.dims = {384, 768, 768};
    c.options.voxel_size = 1.0f / 384;
    c.options.origin = Eigen::Vector3f(-0.5f, -1.0f, -1.0f);
    c.options.truncation = 4.0f / 384;
    c.options.max_depth = max_depth;
    c.open3d_note =
        "Open3D's UniformTSDFVolume is cubic: 768^3 voxels at 48 bytes each (21.7 GB) do not fit in memory; "
        "the 384^3 entry compares both libraries on the largest cube that fits";
    cases.push_back(c);
  }

  nlohmann::json out;
  {
    std::ifstream loadavg("/proc/loadavg");
    double load = 0;
    if (loadavg >> load) out["load_average_1min"] = load;  // > threads: the cores were shared, wall fps is low
  }
  out["frames"] = opt.frames;
  out["threads"] = threads;
  out["image"] = {k.width(), k.height()};
  out["mrf3d_bytes_per_voxel"] = 4.0 + 1.0 / 512;
  out["mrf3d_semantics"] =
      "voxel-hashing style: only 8^3 bricks the truncation band reaches are updated; Open3D also writes +1 into "
      "every free voxel of the frustum";
#ifdef MRF3D_HAVE_OPEN3D
  out["open3d_version"] = "0.16";
  out["open3d_bytes_per_voxel"] = sizeof(open3d::geometry::TSDFVoxel);
  const auto o3d_frames = to_open3d(frames, max_depth);
  const open3d::camera::PinholeCameraIntrinsic o3d_k(k.width(), k.height(), k.fx(), k.fy(), k.cx(), k.cy());
#else
  out["open3d_version"] = nullptr;
#endif
  out["volumes"] = nlohmann::json::array();
  std::optional<TsdfVolume> raycast_volume;
  for (const VolumeCase& c : cases) {
    nlohmann::json v;
    v["name"] = c.name;
    v["dims"] = {c.options.dims.x(), c.options.dims.y(), c.options.dims.z()};
    v["voxel_size_m"] = c.options.voxel_size;
    v["truncation_m"] = c.options.truncation;
    v["voxels"] = static_cast<double>(c.options.dims.cast<double>().prod());
    auto volume = std::make_unique<TsdfVolume>(c.options);
    const Timing ours =
        time_frames(opt.frames, [&](int f) { volume->integrate(frames[f].depth, k, frames[f].camera_to_world); });
    const double ours_fps = opt.frames / ours.wall_s;
    v["mrf3d_fps"] = ours_fps;
    v["mrf3d_cpu_ms_per_frame"] = 1000 * ours.cpu_s / opt.frames;
    // What the threads would reach if the cores were not shared with other work: frames / (CPU time / threads).
    v["mrf3d_fps_from_cpu_time"] = opt.frames / (ours.cpu_s / threads);
    v["mrf3d_frames"] = opt.frames;
    v["open3d_fps"] = nullptr;
    v["open3d_frames"] = nullptr;
    v["ratio"] = nullptr;
    v["chamfer_vs_open3d_m"] = nullptr;
    if (!c.open3d_note.empty()) v["open3d_note"] = c.open3d_note;
    const auto t_mesh = Clock::now();
    const TriangleMesh mesh = volume->extract_triangle_mesh();
    v["mrf3d_mesh_s"] = seconds_since(t_mesh);
    v["mrf3d_mesh_vertices"] = mesh.num_vertices();
    v["mrf3d_mesh_triangles"] = mesh.num_triangles();
#ifdef MRF3D_HAVE_OPEN3D
    if (c.open3d) {
      using open3d::pipelines::integration::TSDFVolumeColorType;
      using open3d::pipelines::integration::UniformTSDFVolume;
      auto o3d = std::make_unique<UniformTSDFVolume>(c.options.dims.x() * static_cast<double>(c.options.voxel_size),
                                                     c.options.dims.x(), c.options.truncation,
                                                     TSDFVolumeColorType::NoColor, c.options.origin.cast<double>());
      const Timing theirs = time_frames(
          c.open3d_frames, [&](int f) { o3d->Integrate(*o3d_frames[f], o3d_k, frames[f].camera_to_world.inverse()); });
      const double o3d_fps = c.open3d_frames / theirs.wall_s;
      v["open3d_fps"] = o3d_fps;
      v["open3d_frames"] = c.open3d_frames;
      v["open3d_cpu_ms_per_frame"] = 1000 * theirs.cpu_s / c.open3d_frames;
      v["open3d_fps_from_cpu_time"] = c.open3d_frames / (theirs.cpu_s / threads);
      v["ratio"] = ours_fps / o3d_fps;
      v["ratio_cpu_time"] = (theirs.cpu_s / c.open3d_frames) / (ours.cpu_s / opt.frames);
      if (c.chamfer && c.open3d_frames == opt.frames) {
        const int omp = get_omp_threads();
        set_omp_threads(1);  // UniformTSDFVolume::ExtractTriangleMesh shares a hash map across OpenMP threads
        const auto t_o3d_mesh = Clock::now();
        const auto o3d_mesh = o3d->ExtractTriangleMesh();
        v["open3d_mesh_s"] = seconds_since(t_o3d_mesh);
        set_omp_threads(omp);
        Points3f theirs(static_cast<Eigen::Index>(o3d_mesh->vertices_.size()), 3);
        for (std::size_t i = 0; i < o3d_mesh->vertices_.size(); ++i)
          theirs.row(static_cast<Eigen::Index>(i)) = o3d_mesh->vertices_[i].cast<float>().transpose();
        v["open3d_mesh_vertices"] = theirs.rows();
        v["chamfer_vs_open3d_m"] = chamfer(mesh.vertices(), theirs);
      } else if (c.chamfer) {
        v["chamfer_note"] = "Open3D integrated fewer frames than mrf3d here; meshes not compared";
      }
    }
#endif
    out["volumes"].push_back(v);
    if (c.name == "256^3") raycast_volume.emplace(std::move(*volume));
    std::cerr << "fusion: " << c.name << " done\n";
  }

  // Ray casting the fused 256³ volume from every frame's pose.
  if (raycast_volume) {
    const Timing rc = time_frames(opt.frames, [&](int f) {
      const VertexNormalMap map = raycast_volume->raycast(k, frames[f].camera_to_world);
      if (map.vertices.empty()) std::abort();
    });
    out["raycast_fps"] = opt.frames / rc.wall_s;
    out["raycast_fps_from_cpu_time"] = opt.frames / (rc.cpu_s / threads);
    out["raycast_volume"] = "256^3";
  }

  if (opt.json) {
    std::cout << out.dump(2) << "\n";
  } else {
    for (const auto& v : out["volumes"]) {
      std::printf("%-12s mrf3d %8.1f fps", v["name"].get<std::string>().c_str(), v["mrf3d_fps"].get<double>());
      if (!v["open3d_fps"].is_null())
        std::printf("   open3d %7.2f fps (%d frames)   ratio %6.1fx", v["open3d_fps"].get<double>(),
                    v["open3d_frames"].get<int>(), v["ratio"].get<double>());
      if (!v["chamfer_vs_open3d_m"].is_null())
        std::printf("   chamfer %.2f mm", 1000 * v["chamfer_vs_open3d_m"].get<double>());
      std::printf("\n");
    }
    if (out.contains("raycast_fps")) std::printf("raycast      %8.1f fps\n", out["raycast_fps"].get<double>());
    std::printf("threads %d, frames %d\n", threads, opt.frames);
  }
  return 0;
}

}  // namespace mrf3d::bench
