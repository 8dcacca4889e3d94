#include "mrf3d/sensor/shade_color.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <string>

#include "mrf3d/util/error.h"

namespace mrf3d {

namespace {
constexpr float kAmbient = 0.2f;  // ambient fraction of the base colour
constexpr float kGrey = 180.0f;   // base colour of meshes without vertex colours
}  // namespace

ColorImage shade_color(const DepthRender& render, const TriangleMesh& mesh) {
  const PinholeCameraIntrinsic& in = render.intrinsic;
  const int w = in.width(), h = in.height();
  auto size_text = [](const auto& im) {
    return std::to_string(im.width()) + "x" + std::to_string(im.height()) + "x" + std::to_string(im.channels());
  };
  const std::string expected = std::to_string(w) + "x" + std::to_string(h);
  if (render.normals.width() != w || render.normals.height() != h || render.normals.channels() != 3)
    throw InputError("render", "normals", "image is " + size_text(render.normals) + ", expected " + expected + "x3");
  if (render.triangle_id.width() != w || render.triangle_id.height() != h || render.triangle_id.channels() != 1)
    throw InputError("render", "triangle_id",
                     "image is " + size_text(render.triangle_id) + ", expected " + expected + "x1");
  const bool colored = mesh.has_vertex_colors();
  const auto num_triangles = static_cast<std::int32_t>(mesh.num_triangles());
  const double fx = in.fx(), fy = in.fy(), cx = in.cx(), cy = in.cy();

  ColorImage out(w, h, 3, 0);
  tbb::parallel_for(tbb::blocked_range<int>(0, h), [&](const tbb::blocked_range<int>& r) {
    for (int y = r.begin(); y != r.end(); ++y) {
      const std::int32_t* tri = render.triangle_id.row(y);
      const float* nrm = render.normals.row(y);
      std::uint8_t* dst = out.row(y);
      for (int x = 0; x < w; ++x) {
        const std::int32_t t = tri[x];
        if (t < 0) continue;
        if (t >= num_triangles)
          throw InputError("render", "pixel (" + std::to_string(x) + ", " + std::to_string(y) + ")",
                           "triangle id " + std::to_string(t) + " out of range (mesh has " +
                               std::to_string(num_triangles) + " triangles)");
        // Head light: the light sits at the camera centre, so it shines along the pixel's ray.
        const float rx = static_cast<float>((x - cx) / fx), ry = static_cast<float>((y - cy) / fy);
        const float inv_len = 1.0f / std::sqrt(rx * rx + ry * ry + 1.0f);
        const float lambert = std::max(0.0f, -(nrm[3 * x] * rx + nrm[3 * x + 1] * ry + nrm[3 * x + 2]) * inv_len);
        const float shade = kAmbient + (1.0f - kAmbient) * lambert;
        for (int c = 0; c < 3; ++c) {
          float base = kGrey;
          if (colored) {
            const auto& f = mesh.triangles();
            const auto& vc = mesh.vertex_colors();
            base = (static_cast<float>(vc(f(t, 0), c)) + vc(f(t, 1), c) + vc(f(t, 2), c)) / 3.0f;
          }
          dst[3 * x + c] = static_cast<std::uint8_t>(std::clamp(std::lround(base * shade), 0L, 255L));
        }
      }
    }
  });
  return out;
}

}  // namespace mrf3d
