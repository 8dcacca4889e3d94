#include "mrf3d/sensor/raycasting_scene.h"

#include <embree3/rtcore.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <Eigen/Geometry>
#include <Eigen/LU>
#include <atomic>
#include <cmath>
#include <limits>
#include <mutex>
#include <string>

#include "mrf3d/geometry/validate.h"
#include "mrf3d/util/error.h"

namespace mrf3d {

namespace {

const char* embree_error_name(RTCError code) {
  switch (code) {
    case RTC_ERROR_NONE:
      return "no error";
    case RTC_ERROR_UNKNOWN:
      return "unknown error";
    case RTC_ERROR_INVALID_ARGUMENT:
      return "invalid argument";
    case RTC_ERROR_INVALID_OPERATION:
      return "invalid operation";
    case RTC_ERROR_OUT_OF_MEMORY:
      return "out of memory";
    case RTC_ERROR_UNSUPPORTED_CPU:
      return "unsupported CPU";
    case RTC_ERROR_CANCELLED:
      return "cancelled";
  }
  return "unrecognised error";
}

// Throws unless m is finite with bottom row [0 0 0 1] and an invertible linear part.
void require_affine(const Eigen::Matrix4d& m, const char* what) {
  if (!m.allFinite()) throw InputError(what, "", "matrix has a non-finite entry");
  if (m(3, 0) != 0 || m(3, 1) != 0 || m(3, 2) != 0 || m(3, 3) != 1)
    throw InputError(what, "", "matrix is not affine (bottom row must be 0 0 0 1)");
  const double det = m.topLeftCorner<3, 3>().determinant();
  if (!(std::abs(det) > 1e-12)) throw InputError(what, "", "matrix is singular");
}

}  // namespace

struct RaycastingScene::Impl {
  RTCDevice device = nullptr;
  RTCScene scene = nullptr;
  int packet_width = 1;             // rays per rtcIntersectN call in render()
  std::atomic<bool> failed{false};  // an Embree error was reported since the last check
  std::mutex message_mutex;         // guards message
  std::string message;              // text of the first unreported Embree error

  static void on_error(void* user, RTCError code, const char* str) {
    auto* self = static_cast<Impl*>(user);
    std::lock_guard<std::mutex> lock(self->message_mutex);
    if (!self->failed.exchange(true))
      self->message = std::string(embree_error_name(code)) + (str ? std::string(": ") + str : std::string());
  }

  // Throws mrf3d::Error if Embree reported an error (and clears it).
  void check(const char* stage) {
    if (!failed.load()) return;
    std::string text;
    {
      std::lock_guard<std::mutex> lock(message_mutex);
      text = message;
      message.clear();
      failed.store(false);
    }
    throw Error(std::string("RaycastingScene: Embree error while ") + stage + ": " + text);
  }

  ~Impl() {
    if (scene) rtcReleaseScene(scene);
    if (device) rtcReleaseDevice(device);
  }
};

RaycastingScene::RaycastingScene(const TriangleMesh& mesh) : impl_(std::make_unique<Impl>()), mesh_(mesh) {
  if (mesh_.empty() || mesh_.num_vertices() == 0)
    throw InputError("mesh", "", "has no triangles; a RaycastingScene needs at least one");
  Impl& d = *impl_;
  d.device = rtcNewDevice(nullptr);
  if (!d.device)
    throw Error(std::string("RaycastingScene: cannot create the Embree device: ") +
                embree_error_name(rtcGetDeviceError(nullptr)));
  rtcSetDeviceErrorFunction(d.device, &Impl::on_error, &d);
  // Widest packet the CPU build supports natively (16 on AVX-512: ~15 % faster than 8, ~2x faster than single
  // rays for 640×480 frames of a 20k-triangle mesh).
  if (rtcGetDeviceProperty(d.device, RTC_DEVICE_PROPERTY_NATIVE_RAY16_SUPPORTED))
    d.packet_width = 16;
  else if (rtcGetDeviceProperty(d.device, RTC_DEVICE_PROPERTY_NATIVE_RAY8_SUPPORTED))
    d.packet_width = 8;
  else if (rtcGetDeviceProperty(d.device, RTC_DEVICE_PROPERTY_NATIVE_RAY4_SUPPORTED))
    d.packet_width = 4;

  d.scene = rtcNewScene(d.device);
  d.check("creating the scene");
  rtcSetSceneBuildQuality(d.scene, RTC_BUILD_QUALITY_HIGH);
  rtcSetSceneFlags(d.scene, RTC_SCENE_FLAG_NONE);

  RTCGeometry geom = rtcNewGeometry(d.device, RTC_GEOMETRY_TYPE_TRIANGLE);
  d.check("creating the triangle geometry");
  // Embree allocates (and pads) the buffers; we copy the mesh in.
  const auto nv = static_cast<std::size_t>(mesh_.num_vertices());
  const auto nt = static_cast<std::size_t>(mesh_.num_triangles());
  auto* vb = static_cast<float*>(
      rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 3 * sizeof(float), nv));
  auto* ib = static_cast<unsigned*>(
      rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 3 * sizeof(unsigned), nt));
  if (!vb || !ib) {
    rtcReleaseGeometry(geom);
    d.check("allocating the geometry buffers");
    throw Error("RaycastingScene: Embree could not allocate the geometry buffers");
  }
  std::copy(mesh_.vertices().data(), mesh_.vertices().data() + 3 * nv, vb);
  const std::int32_t* tri = mesh_.triangles().data();
  for (std::size_t i = 0; i < 3 * nt; ++i) ib[i] = static_cast<unsigned>(tri[i]);
  rtcSetGeometryBuildQuality(geom, RTC_BUILD_QUALITY_HIGH);
  rtcCommitGeometry(geom);
  rtcAttachGeometry(d.scene, geom);
  rtcReleaseGeometry(geom);
  rtcCommitScene(d.scene);
  d.check("building the BVH");
}

RaycastingScene::~RaycastingScene() = default;

namespace {

// Per-row ray set-up shared by the packet and single-ray paths. Rays are in the object frame: origin o, direction
// dir(u) = d0 + u·du for pixel column u (u at the pixel centre), so t is the camera z-depth.
struct RowRays {
  Eigen::Vector3f o;   // ray origin (object frame)
  Eigen::Vector3f d0;  // direction of column 0 of this row (object frame)
  Eigen::Vector3f du;  // direction increment per column (object frame)
};

template <class RayHitN, int N>
void render_row_packets(RTCScene scene, const RowRays& rr, int width, float* depth, std::int32_t* tri,
                        Eigen::Vector3f* ng_obj) {
  RTCIntersectContext ctx;
  rtcInitIntersectContext(&ctx);
  ctx.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
  for (int x0 = 0; x0 < width; x0 += N) {
    alignas(sizeof(int) * N) int valid[N];
    RayHitN rh;
    for (int i = 0; i < N; ++i) {
      const int x = x0 + i;
      valid[i] = x < width ? -1 : 0;
      const Eigen::Vector3f dir = rr.d0 + static_cast<float>(x < width ? x : width - 1) * rr.du;
      rh.ray.org_x[i] = rr.o.x();
      rh.ray.org_y[i] = rr.o.y();
      rh.ray.org_z[i] = rr.o.z();
      rh.ray.dir_x[i] = dir.x();
      rh.ray.dir_y[i] = dir.y();
      rh.ray.dir_z[i] = dir.z();
      rh.ray.tnear[i] = 0.0f;
      rh.ray.tfar[i] = std::numeric_limits<float>::infinity();
      rh.ray.time[i] = 0.0f;
      rh.ray.mask[i] = ~0u;
      rh.ray.id[i] = static_cast<unsigned>(i);
      rh.ray.flags[i] = 0;
      rh.hit.geomID[i] = RTC_INVALID_GEOMETRY_ID;
      rh.hit.instID[0][i] = RTC_INVALID_GEOMETRY_ID;
    }
    if constexpr (N == 4)
      rtcIntersect4(valid, scene, &ctx, &rh);
    else if constexpr (N == 8)
      rtcIntersect8(valid, scene, &ctx, &rh);
    else
      rtcIntersect16(valid, scene, &ctx, &rh);
    for (int i = 0; i < N && x0 + i < width; ++i) {
      const int x = x0 + i;
      if (rh.hit.geomID[i] == RTC_INVALID_GEOMETRY_ID) continue;
      depth[x] = rh.ray.tfar[i];
      tri[x] = static_cast<std::int32_t>(rh.hit.primID[i]);
      ng_obj[x] = Eigen::Vector3f(rh.hit.Ng_x[i], rh.hit.Ng_y[i], rh.hit.Ng_z[i]);
    }
  }
}

// One ray from (ox, oy, oz) along (dx, dy, dz), unbounded, with no hit yet.
RTCRayHit single_ray(float ox, float oy, float oz, float dx, float dy, float dz) {
  RTCRayHit rh;
  rh.ray.org_x = ox;
  rh.ray.org_y = oy;
  rh.ray.org_z = oz;
  rh.ray.dir_x = dx;
  rh.ray.dir_y = dy;
  rh.ray.dir_z = dz;
  rh.ray.tnear = 0.0f;
  rh.ray.tfar = std::numeric_limits<float>::infinity();
  rh.ray.time = 0.0f;
  rh.ray.mask = ~0u;
  rh.ray.id = 0;
  rh.ray.flags = 0;
  rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
  rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
  return rh;
}

void render_row_single(RTCScene scene, const RowRays& rr, int width, float* depth, std::int32_t* tri,
                       Eigen::Vector3f* ng_obj) {
  RTCIntersectContext ctx;
  rtcInitIntersectContext(&ctx);
  ctx.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
  for (int x = 0; x < width; ++x) {
    const Eigen::Vector3f dir = rr.d0 + static_cast<float>(x) * rr.du;
    RTCRayHit rh = single_ray(rr.o.x(), rr.o.y(), rr.o.z(), dir.x(), dir.y(), dir.z());
    rtcIntersect1(scene, &ctx, &rh);
    if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) continue;
    depth[x] = rh.ray.tfar;
    tri[x] = static_cast<std::int32_t>(rh.hit.primID);
    ng_obj[x] = Eigen::Vector3f(rh.hit.Ng_x, rh.hit.Ng_y, rh.hit.Ng_z);
  }
}

}  // namespace

DepthRender RaycastingScene::render(const PinholeCameraIntrinsic& intrinsic, const Eigen::Matrix4d& camera_to_world,
                                    const Eigen::Matrix4d& object_to_world) const {
  require_affine(camera_to_world, "camera_to_world");
  require_affine(object_to_world, "object_to_world");
  const int w = intrinsic.width(), h = intrinsic.height();
  DepthRender out;
  out.intrinsic = intrinsic;
  out.depth = DepthImage(w, h, 1, 0.0f);
  out.normals = Image<float>(w, h, 3, 0.0f);
  out.triangle_id = Image<std::int32_t>(w, h, 1, -1);

  // camera → object: rays are cast in the object frame so the BVH never changes.
  const Eigen::Matrix4d cam_to_obj = object_to_world.inverse() * camera_to_world;
  const Eigen::Matrix3d r = cam_to_obj.topLeftCorner<3, 3>();
  // Normals go object → camera by the inverse transpose of the object → camera linear map, i.e. r^T.
  const Eigen::Matrix3f normal_to_cam = r.transpose().cast<float>();
  const Eigen::Vector3f origin = cam_to_obj.topRightCorner<3, 1>().cast<float>();
  const double fx = intrinsic.fx(), fy = intrinsic.fy(), cx = intrinsic.cx(), cy = intrinsic.cy();
  const Eigen::Vector3f du = (r.col(0) / fx).cast<float>();
  const int packet = impl_->packet_width;
  RTCScene scene = impl_->scene;

  tbb::parallel_for(tbb::blocked_range<int>(0, h), [&](const tbb::blocked_range<int>& range) {
    std::vector<Eigen::Vector3f> ng(static_cast<std::size_t>(w));
    for (int y = range.begin(); y != range.end(); ++y) {
      // Camera ray of pixel (u, y): K⁻¹ [u y 1] = ((u − cx)/fx, (y − cy)/fy, 1); z = 1 so t is the z-depth.
      const Eigen::Vector3d d_cam0(-cx / fx, (y - cy) / fy, 1.0);
      const RowRays rr{origin, (r * d_cam0).cast<float>(), du};
      float* depth = out.depth.row(y);
      std::int32_t* tri = out.triangle_id.row(y);
      if (packet == 16)
        render_row_packets<RTCRayHit16, 16>(scene, rr, w, depth, tri, ng.data());
      else if (packet == 8)
        render_row_packets<RTCRayHit8, 8>(scene, rr, w, depth, tri, ng.data());
      else if (packet == 4)
        render_row_packets<RTCRayHit4, 4>(scene, rr, w, depth, tri, ng.data());
      else
        render_row_single(scene, rr, w, depth, tri, ng.data());
      float* nrm = out.normals.row(y);
      for (int x = 0; x < w; ++x) {
        if (tri[x] < 0) continue;
        Eigen::Vector3f n = normal_to_cam * ng[x];
        const float len = n.norm();
        if (!(len > 0)) {  // degenerate triangle: no usable normal, report a miss
          depth[x] = 0.0f;
          tri[x] = -1;
          continue;
        }
        n /= len;
        const Eigen::Vector3f ray(static_cast<float>((x - cx) / fx), static_cast<float>((y - cy) / fy), 1.0f);
        if (n.dot(ray) > 0) n = -n;
        nrm[3 * x] = n.x();
        nrm[3 * x + 1] = n.y();
        nrm[3 * x + 2] = n.z();
      }
    }
  });
  impl_->check("rendering");
  return out;
}

Eigen::VectorXf RaycastingScene::cast_rays(const Points3f& origins, const Points3f& directions) const {
  if (origins.rows() != directions.rows())
    throw InputError(
        "cast_rays", "",
        std::to_string(origins.rows()) + " origins but " + std::to_string(directions.rows()) + " directions");
  require_finite(origins, "ray origin");
  require_finite(directions, "ray direction");
  const Eigen::Index n = origins.rows();
  Eigen::VectorXf t(n);
  RTCScene scene = impl_->scene;
  tbb::parallel_for(tbb::blocked_range<Eigen::Index>(0, n, 1024), [&](const tbb::blocked_range<Eigen::Index>& range) {
    RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    for (Eigen::Index i = range.begin(); i != range.end(); ++i) {
      RTCRayHit rh =
          single_ray(origins(i, 0), origins(i, 1), origins(i, 2), directions(i, 0), directions(i, 1), directions(i, 2));
      rtcIntersect1(scene, &ctx, &rh);
      t[i] = rh.hit.geomID == RTC_INVALID_GEOMETRY_ID ? std::numeric_limits<float>::infinity() : rh.ray.tfar;
    }
  });
  impl_->check("casting rays");
  return t;
}

}  // namespace mrf3d
