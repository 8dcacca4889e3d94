#include "mrf3d/io/write_image.h"

#include <png.h>

#include <cerrno>
#include <cmath>
#include <csetjmp>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "mrf3d/util/atomic_write.h"
#include "mrf3d/util/error.h"

// As in read_image.cpp: the libpng setjmp sits in a small function with trivially destructible locals only.

namespace mrf3d {
namespace {

struct PngWriteContext {
  char message[256];  // the libpng error, if any
};

extern "C" void mrf3d_png_write_error(png_structp png, png_const_charp msg) {
  PngWriteContext* ctx = static_cast<PngWriteContext*>(png_get_error_ptr(png));
  if (ctx) std::snprintf(ctx->message, sizeof(ctx->message), "%s", msg ? msg : "libpng error");
  png_longjmp(png, 1);
}
extern "C" void mrf3d_png_write_warning(png_structp, png_const_charp) {}

int png_write_all(png_structp png, png_infop info, std::FILE* f, png_uint_32 w, png_uint_32 h, int bit_depth,
                  int color_type, png_bytepp rows) {
  if (setjmp(png_jmpbuf(png))) return 1;
  png_init_io(png, f);
  png_set_compression_level(png, 3);
  png_set_IHDR(png, info, w, h, bit_depth, color_type, PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT,
               PNG_FILTER_TYPE_DEFAULT);
  png_write_info(png, info);
  png_write_image(png, rows);
  png_write_end(png, nullptr);
  return 0;
}

struct PngWriteGuard {
  png_structp png = nullptr;  // write struct
  png_infop info = nullptr;   // info struct
  ~PngWriteGuard() {
    if (png) png_destroy_write_struct(&png, info ? &info : nullptr);
  }
};

// pixels: height rows of `rowbytes` bytes (16-bit samples big endian).
void write_png(const std::filesystem::path& path, const unsigned char* pixels, int w, int h, std::size_t rowbytes,
               int bit_depth, int color_type) {
  if (w <= 0 || h <= 0) throw Error(path.string() + ": cannot write an empty image");
  std::vector<png_bytep> rows(static_cast<std::size_t>(h));
  for (int y = 0; y < h; ++y)
    rows[static_cast<std::size_t>(y)] = const_cast<png_bytep>(pixels) + static_cast<std::size_t>(y) * rowbytes;
  write_file_atomically(path, [&](const std::filesystem::path& tmp) {
    std::FILE* f = std::fopen(tmp.c_str(), "wb");
    if (!f) throw Error(path.string() + ": cannot create: " + std::strerror(errno));
    PngWriteContext ctx{{0}};
    int rc = 1;
    {
      PngWriteGuard g;
      g.png = png_create_write_struct(PNG_LIBPNG_VER_STRING, &ctx, mrf3d_png_write_error, mrf3d_png_write_warning);
      if (g.png) g.info = png_create_info_struct(g.png);
      if (g.png && g.info)
        rc = png_write_all(g.png, g.info, f, static_cast<png_uint_32>(w), static_cast<png_uint_32>(h), bit_depth,
                           color_type, rows.data());
      else
        std::snprintf(ctx.message, sizeof(ctx.message), "libpng initialisation failed");
    }
    const bool closed = std::fclose(f) == 0;
    if (rc != 0) throw Error(path.string() + ": PNG write failed: " + ctx.message);
    if (!closed) throw Error(path.string() + ": write failed: " + std::strerror(errno));
  });
}

}  // namespace

void write_depth_image(const std::filesystem::path& path, const DepthImage& depth, double depth_scale) {
  if (!(depth_scale > 0) || !std::isfinite(depth_scale))
    throw Error(path.string() + ": depth scale must be positive and finite");
  if (depth.channels() != 1) throw Error(path.string() + ": a depth image must have one channel");
  const int w = depth.width(), h = depth.height();
  std::vector<unsigned char> px(depth.size() * 2);
  const float* d = depth.data();
  for (std::size_t i = 0; i < depth.size(); ++i) {
    const double m = d[i];
    long v = 0;
    if (std::isfinite(m) && m > 0) {
      const double s = std::round(m * depth_scale);
      if (s > 65535)
        throw Error(path.string() + ": depth " + std::to_string(m) + " m at pixel (" +
                    std::to_string(static_cast<long>(i) % w) + ", " + std::to_string(static_cast<long>(i) / w) +
                    ") exceeds the 16-bit range at depth scale " + std::to_string(depth_scale));
      v = static_cast<long>(s);
    }
    px[2 * i] = static_cast<unsigned char>(v >> 8);
    px[2 * i + 1] = static_cast<unsigned char>(v & 0xff);
  }
  write_png(path, px.data(), w, h, static_cast<std::size_t>(w) * 2, 16, PNG_COLOR_TYPE_GRAY);
}

void write_color_image(const std::filesystem::path& path, const ColorImage& color) {
  if (color.channels() != 3 && color.channels() != 1)
    throw Error(path.string() + ": a colour image must have 3 channels (RGB) or 1 (grey)");
  write_png(path, color.data(), color.width(), color.height(),
            static_cast<std::size_t>(color.width()) * color.channels(), 8,
            color.channels() == 3 ? PNG_COLOR_TYPE_RGB : PNG_COLOR_TYPE_GRAY);
}

}  // namespace mrf3d
