#include "mrf3d/io/read_image.h"

#include <stdio.h>  // jpeglib.h needs FILE
// clang-format off
#include <jpeglib.h>
#include <jerror.h>
// clang-format on
#include <png.h>

#include <algorithm>
#include <cmath>
#include <csetjmp>
#include <cstdio>
#include <cstring>
#include <vector>

#include "mrf3d/io/detail/scan_text.h"
#include "mrf3d/util/error.h"

// libpng and libjpeg report errors by longjmp. The setjmp/longjmp pairs below stay inside small functions that
// hold only trivially destructible locals and that call nothing but the C libraries and the C callbacks here,
// so no C++ object is ever skipped by a longjmp. Buffers are allocated by the C++ callers between the phases.

namespace mrf3d {
namespace {
using namespace io_detail;

// Raw pixel bytes plus layout, produced by each decoder.
struct Raster {
  int width = 0;                    // pixels per row
  int height = 0;                   // rows
  int channels = 0;                 // 1 (grey) or 3 (RGB)
  int bytes_per_sample = 1;         // 1 or 2 (16-bit, big endian in data)
  unsigned maxval = 0;              // 16-bit PNM: the file's maxval (0: full range)
  std::vector<unsigned char> data;  // height rows of width*channels*bytes_per_sample bytes
};

// Guard against hostile headers: deflate expands at most ~1032:1, so refuse sizes no such file could hold.
void check_plausible(std::uint64_t raw_bytes, std::size_t file_bytes, std::uint64_t ratio, const std::string& source,
                     std::uint64_t w, std::uint64_t h) {
  if (raw_bytes > static_cast<std::uint64_t>(file_bytes) * ratio + (1u << 20) || raw_bytes > (1ull << 32))
    throw InputError(source, "header",
                     "image size " + std::to_string(w) + "x" + std::to_string(h) + " is implausible for a " +
                         std::to_string(file_bytes) + "-byte file");
}

// ---------------- PNG ----------------
struct PngContext {
  const unsigned char* data;  // file bytes
  std::size_t size;           // their count
  std::size_t pos;            // read position
  char message[256];          // the libpng error, if any
};

extern "C" void mrf3d_png_read(png_structp png, png_bytep out, png_size_t n) {
  PngContext* ctx = static_cast<PngContext*>(png_get_io_ptr(png));
  if (n > ctx->size - ctx->pos) png_error(png, "unexpected end of data (truncated PNG)");
  std::memcpy(out, ctx->data + ctx->pos, n);
  ctx->pos += n;
}
extern "C" void mrf3d_png_error(png_structp png, png_const_charp msg) {
  PngContext* ctx = static_cast<PngContext*>(png_get_error_ptr(png));
  if (ctx) std::snprintf(ctx->message, sizeof(ctx->message), "%s", msg ? msg : "libpng error");
  png_longjmp(png, 1);
}
extern "C" void mrf3d_png_warning(png_structp, png_const_charp) {}

struct PngHeader {
  png_uint_32 width;     // pixels
  png_uint_32 height;    // rows
  int bit_depth;         // file bit depth
  int color_type;        // file colour type
  std::size_t rowbytes;  // bytes per row after transforms
  int channels;          // channels after transforms
};

// Reads the header and sets up the transforms (to_rgb8: RGB 8-bit; else none). 0 on success.
int png_begin(png_structp png, png_infop info, PngContext* ctx, int to_rgb8, PngHeader* h) {
  if (setjmp(png_jmpbuf(png))) return 1;
  png_set_read_fn(png, ctx, mrf3d_png_read);
  png_set_user_limits(png, 1u << 16, 1u << 16);
  png_read_info(png, info);
  h->width = png_get_image_width(png, info);
  h->height = png_get_image_height(png, info);
  h->bit_depth = png_get_bit_depth(png, info);
  h->color_type = png_get_color_type(png, info);
  if (to_rgb8) {
    if (h->color_type == PNG_COLOR_TYPE_PALETTE) png_set_palette_to_rgb(png);
    if (h->color_type == PNG_COLOR_TYPE_GRAY && h->bit_depth < 8) png_set_expand_gray_1_2_4_to_8(png);
    if (h->bit_depth == 16) png_set_scale_16(png);
    png_set_strip_alpha(png);
    if (h->color_type == PNG_COLOR_TYPE_GRAY || h->color_type == PNG_COLOR_TYPE_GRAY_ALPHA) png_set_gray_to_rgb(png);
  }
  png_set_interlace_handling(png);
  png_read_update_info(png, info);
  h->rowbytes = png_get_rowbytes(png, info);
  h->channels = png_get_channels(png, info);
  return 0;
}

// Decodes every row into the caller's buffers. 0 on success.
int png_rows(png_structp png, png_bytepp rows) {
  if (setjmp(png_jmpbuf(png))) return 1;
  png_read_image(png, rows);
  return 0;
}

// Frees the libpng structures when the C++ caller leaves, however it leaves.
struct PngReadGuard {
  png_structp png = nullptr;  // read struct
  png_infop info = nullptr;   // info struct
  ~PngReadGuard() {
    if (png) png_destroy_read_struct(&png, info ? &info : nullptr, nullptr);
  }
};

Raster decode_png(std::string_view bytes, const std::string& source, bool depth) {
  PngContext ctx{reinterpret_cast<const unsigned char*>(bytes.data()), bytes.size(), 0, {0}};
  if (bytes.size() < 8 || png_sig_cmp(ctx.data, 0, 8) != 0) throw InputError(source, "byte 0", "not a PNG file");
  PngReadGuard g;
  g.png = png_create_read_struct(PNG_LIBPNG_VER_STRING, &ctx, mrf3d_png_error, mrf3d_png_warning);
  if (!g.png) throw Error(source + ": libpng initialisation failed");
  g.info = png_create_info_struct(g.png);
  if (!g.info) throw Error(source + ": libpng initialisation failed");
  PngHeader h{};
  if (png_begin(g.png, g.info, &ctx, depth ? 0 : 1, &h) != 0)
    throw InputError(source, byte_pos(ctx.pos), std::string("bad PNG: ") + ctx.message);
  if (depth) {
    if (h.bit_depth != 16 || (h.color_type != PNG_COLOR_TYPE_GRAY))
      throw InputError(source, "header",
                       "a depth image must be a 16-bit single-channel PNG, this one is " + std::to_string(h.bit_depth) +
                           "-bit " + (h.color_type == PNG_COLOR_TYPE_GRAY ? "grey" : "colour") +
                           (h.bit_depth == 8 ? " (an 8-bit PNG cannot hold millimetre depth)" : ""));
  } else if (h.channels != 3 || h.rowbytes != static_cast<std::size_t>(h.width) * 3) {
    throw InputError(source, "header", "unsupported PNG layout");
  }
  check_plausible(static_cast<std::uint64_t>(h.rowbytes) * h.height, bytes.size(), 1100, source, h.width, h.height);
  Raster r;
  r.width = static_cast<int>(h.width);
  r.height = static_cast<int>(h.height);
  r.channels = depth ? 1 : 3;
  r.bytes_per_sample = depth ? 2 : 1;
  if (h.rowbytes != static_cast<std::size_t>(h.width) * r.channels * r.bytes_per_sample)
    throw InputError(source, "header", "unexpected PNG row size");
  r.data.resize(h.rowbytes * h.height);
  std::vector<png_bytep> rows(h.height);
  for (png_uint_32 y = 0; y < h.height; ++y) rows[y] = r.data.data() + static_cast<std::size_t>(y) * h.rowbytes;
  if (png_rows(g.png, rows.data()) != 0)
    throw InputError(source, byte_pos(ctx.pos), std::string("bad PNG data: ") + ctx.message);
  return r;
}

// ---------------- JPEG ----------------
struct JpegError {
  jpeg_error_mgr mgr;             // libjpeg's error manager (first member)
  std::jmp_buf jump;              // where error_exit returns to
  char message[JMSG_LENGTH_MAX];  // the formatted error
  int truncated;                  // libjpeg warned of a premature end of data
};

extern "C" void mrf3d_jpeg_error_exit(j_common_ptr cinfo) {
  JpegError* e = reinterpret_cast<JpegError*>(cinfo->err);
  (*cinfo->err->format_message)(cinfo, e->message);
  std::longjmp(e->jump, 1);
}
extern "C" void mrf3d_jpeg_emit(j_common_ptr cinfo, int level) {
  JpegError* e = reinterpret_cast<JpegError*>(cinfo->err);
  if (level < 0 && cinfo->err->msg_code == JWRN_JPEG_EOF) e->truncated = 1;
}

int jpeg_begin(jpeg_decompress_struct* cinfo, JpegError* err, const unsigned char* data, unsigned long size) {
  if (setjmp(err->jump)) return 1;
  jpeg_create_decompress(cinfo);
  jpeg_mem_src(cinfo, data, size);
  jpeg_read_header(cinfo, TRUE);
  cinfo->out_color_space = JCS_RGB;
  jpeg_calc_output_dimensions(cinfo);
  return 0;
}

int jpeg_rows(jpeg_decompress_struct* cinfo, JpegError* err, unsigned char* out, std::size_t stride) {
  if (setjmp(err->jump)) return 1;
  jpeg_start_decompress(cinfo);
  while (cinfo->output_scanline < cinfo->output_height) {
    JSAMPROW row = out + static_cast<std::size_t>(cinfo->output_scanline) * stride;
    if (jpeg_read_scanlines(cinfo, &row, 1) != 1) break;
  }
  jpeg_finish_decompress(cinfo);
  return 0;
}

struct JpegGuard {
  jpeg_decompress_struct* cinfo;  // destroyed on scope exit
  ~JpegGuard() { jpeg_destroy_decompress(cinfo); }
};

Raster decode_jpeg(std::string_view bytes, const std::string& source) {
  jpeg_decompress_struct cinfo;
  std::memset(&cinfo, 0, sizeof(cinfo));
  JpegError err;
  std::memset(&err, 0, sizeof(err));
  cinfo.err = jpeg_std_error(&err.mgr);
  err.mgr.error_exit = mrf3d_jpeg_error_exit;
  err.mgr.emit_message = mrf3d_jpeg_emit;
  JpegGuard guard{&cinfo};
  const auto* data = reinterpret_cast<const unsigned char*>(bytes.data());
  if (jpeg_begin(&cinfo, &err, data, static_cast<unsigned long>(bytes.size())) != 0)
    throw InputError(source, "header", std::string("bad JPEG: ") + err.message);
  if (cinfo.output_components != 3) throw InputError(source, "header", "unsupported JPEG colour space");
  const std::uint64_t w = cinfo.output_width, h = cinfo.output_height;
  check_plausible(w * h * 3, bytes.size(), 4096, source, w, h);
  Raster r;
  r.width = static_cast<int>(w);
  r.height = static_cast<int>(h);
  r.channels = 3;
  r.data.resize(w * h * 3);
  if (jpeg_rows(&cinfo, &err, r.data.data(), w * 3) != 0)
    throw InputError(source, "", std::string("bad JPEG data: ") + err.message);
  if (err.truncated) throw InputError(source, byte_pos(bytes.size()), "truncated JPEG data");
  return r;
}

// ---------------- PGM / PPM (P5, P6) ----------------
Raster decode_pnm(std::string_view bytes, const std::string& source) {
  std::size_t pos = 0;
  auto skip_space = [&]() {
    while (pos < bytes.size()) {
      if (bytes[pos] == '#') {
        while (pos < bytes.size() && bytes[pos] != '\n') ++pos;
      } else if (is_space(bytes[pos]) || bytes[pos] == '\n') {
        ++pos;
      } else {
        break;
      }
    }
  };
  auto number = [&](const char* what) {
    skip_space();
    std::size_t b = pos;
    while (pos < bytes.size() && bytes[pos] >= '0' && bytes[pos] <= '9') ++pos;
    std::uint64_t v = 0;
    if (!parse_number(bytes.substr(b, pos - b), v) || v == 0 || v > (1u << 16))
      throw InputError(source, byte_pos(b), std::string("bad ") + what + " in PNM header");
    return v;
  };
  if (bytes.size() < 2 || bytes[0] != 'P' || (bytes[1] != '5' && bytes[1] != '6'))
    throw InputError(source, "byte 0", "not a binary PGM/PPM file (need P5 or P6)");
  const int channels = bytes[1] == '6' ? 3 : 1;
  pos = 2;
  const std::uint64_t w = number("width"), h = number("height"), maxval = number("maxval");
  if (maxval > 65535) throw InputError(source, "header", "maxval above 65535");
  if (pos >= bytes.size() || !(is_space(bytes[pos]) || bytes[pos] == '\n'))
    throw InputError(source, byte_pos(pos), "no whitespace after the PNM header");
  ++pos;
  Raster r;
  r.width = static_cast<int>(w);
  r.height = static_cast<int>(h);
  r.channels = channels;
  r.bytes_per_sample = maxval > 255 ? 2 : 1;
  const std::uint64_t need = w * h * static_cast<std::uint64_t>(channels * r.bytes_per_sample);
  if (need > bytes.size() - pos)
    throw InputError(source, byte_pos(bytes.size()),
                     "truncated: " + std::to_string(w) + "x" + std::to_string(h) + " needs " + std::to_string(need) +
                         " bytes of pixels, " + std::to_string(bytes.size() - pos) + " follow");
  r.data.assign(bytes.data() + pos, bytes.data() + pos + need);
  // 8-bit data with a maxval below 255 is brought to the full range; 16-bit samples stay raw (depth), and the
  // colour path scales them by maxval.
  if (r.bytes_per_sample == 1 && maxval != 255)
    for (unsigned char& c : r.data)
      c = static_cast<unsigned char>(std::min<std::uint64_t>(255, (c * 255u + maxval / 2) / maxval));
  r.maxval = static_cast<unsigned>(maxval);
  return r;
}

std::string norm_format(std::string_view format) {
  std::string f(format);
  for (char& c : f)
    if (c >= 'A' && c <= 'Z') c = static_cast<char>(c - 'A' + 'a');
  if (f == "jpeg") f = "jpg";
  if (f == "pnm") f = "ppm";
  return f;
}

DepthImage to_depth(const Raster& r, double depth_scale, const std::string& source) {
  if (r.bytes_per_sample != 2 || r.channels != 1)
    throw InputError(source, "header",
                     "a depth image must be 16-bit single-channel (8-bit data cannot hold millimetres)");
  DepthImage d(r.width, r.height, 1);
  const float inv = static_cast<float>(1.0 / depth_scale);
  const unsigned char* p = r.data.data();
  float* out = d.data();
  const std::size_t n = d.size();
  for (std::size_t i = 0; i < n; ++i) {
    const unsigned v = (unsigned{p[2 * i]} << 8) | p[2 * i + 1];
    out[i] = static_cast<float>(v) * inv;
  }
  return d;
}

}  // namespace

DepthImage parse_depth_image(std::string_view bytes, std::string_view format, const std::string& source,
                             double depth_scale) {
  if (!(depth_scale > 0) || !std::isfinite(depth_scale))
    throw Error(source + ": depth scale must be positive and finite");
  const std::string f = norm_format(format);
  if (f == "png") return to_depth(decode_png(bytes, source, true), depth_scale, source);
  if (f == "pgm") {
    Raster r = decode_pnm(bytes, source);
    if (r.channels != 1) throw InputError(source, "header", "a depth image must be a single-channel PGM (P5)");
    return to_depth(r, depth_scale, source);
  }
  throw InputError(source, "", "unsupported depth image format '" + f + "' (expected png or pgm)");
}

DepthImage read_depth_image(const std::filesystem::path& path, double depth_scale) {
  const std::string ext = lower_extension(path);
  if (ext != "png" && ext != "pgm")
    throw InputError(path.string(), "", "unsupported depth image extension '." + ext + "' (expected .png or .pgm)");
  return parse_depth_image(read_file_bytes(path), ext, path.string(), depth_scale);
}

ColorImage read_color_image(const std::filesystem::path& path) {
  const std::string source = path.string();
  const std::string f = norm_format(lower_extension(path));
  if (f != "png" && f != "jpg" && f != "ppm" && f != "pgm")
    throw InputError(source, "", "unsupported colour image extension (expected .png, .jpg, .jpeg, .ppm or .pgm)");
  const std::string bytes = read_file_bytes(path);
  Raster r = f == "png"   ? decode_png(bytes, source, false)
             : f == "jpg" ? decode_jpeg(bytes, source)
                          : decode_pnm(bytes, source);
  ColorImage c(r.width, r.height, 3);
  const std::size_t n = static_cast<std::size_t>(r.width) * r.height;
  std::uint8_t* out = c.data();
  const unsigned char* p = r.data.data();
  if (r.bytes_per_sample == 1 && r.channels == 3) {
    std::memcpy(out, p, n * 3);
  } else {
    for (std::size_t i = 0; i < n; ++i)
      for (int k = 0; k < 3; ++k) {
        const std::size_t s = i * r.channels + (r.channels == 3 ? k : 0);
        if (r.bytes_per_sample == 1) {
          out[i * 3 + k] = p[s];
        } else {  // 16-bit PNM, big endian, scaled by maxval
          const std::uint64_t v = (unsigned{p[2 * s]} << 8) | p[2 * s + 1];
          out[i * 3 + k] = static_cast<std::uint8_t>(std::min<std::uint64_t>(255, (v * 255 + r.maxval / 2) / r.maxval));
        }
      }
  }
  return c;
}

}  // namespace mrf3d
