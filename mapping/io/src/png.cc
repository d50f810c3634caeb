#include "clearance/mapping/io/png.h"

#include <png.h>

#include <cmath>
#include <algorithm>
#include <cstdio>
#include <cstring>
#include <memory>

namespace clearance::io {
namespace {

struct FileCloser {
  void operator()(FILE* f) const {
    if (f != nullptr) std::fclose(f);
  }
};
using File = std::unique_ptr<FILE, FileCloser>;

// libpng reports errors through longjmp; these handlers keep its message for our Status.
void ErrorHandler(png_structp png, png_const_charp message) {
  auto* out = static_cast<std::string*>(png_get_error_ptr(png));
  if (out != nullptr) *out = message;
  png_longjmp(png, 1);
}
void WarningHandler(png_structp, png_const_charp) {}

}  // namespace

Expected<Image16> ReadPng16(const std::string& path) {
  File file(std::fopen(path.c_str(), "rb"));
  if (!file) return NotFound(path + ": cannot open PNG file");
  unsigned char header[8] = {};
  if (std::fread(header, 1, 8, file.get()) != 8 || png_sig_cmp(header, 0, 8) != 0) {
    return DataLoss(path + ": not a PNG file (bad signature)");
  }
  std::string error;
  png_structp png = png_create_read_struct(PNG_LIBPNG_VER_STRING, &error, ErrorHandler, WarningHandler);
  if (png == nullptr) return Internal(path + ": cannot create PNG reader");
  png_infop info = png_create_info_struct(png);
  Image16 image;
  std::vector<png_bytep> rows;
  std::vector<uint8_t> buffer;
  if (setjmp(png_jmpbuf(png))) {
    png_destroy_read_struct(&png, &info, nullptr);
    return DataLoss(path + ": corrupt PNG: " + error);
  }
  png_init_io(png, file.get());
  png_set_sig_bytes(png, 8);
  png_read_info(png, info);
  const png_uint_32 width = png_get_image_width(png, info);
  const png_uint_32 height = png_get_image_height(png, info);
  const int depth = png_get_bit_depth(png, info);
  const int color = png_get_color_type(png, info);
  constexpr uint64_t kMaxPixels = uint64_t{1} << 28;  // 16k × 16k: far beyond any depth camera
  if (static_cast<uint64_t>(width) * height > kMaxPixels) {
    png_destroy_read_struct(&png, &info, nullptr);
    return DataLoss(path + ": PNG claims " + std::to_string(width) + "x" + std::to_string(height) +
                    " pixels, more than a depth image can have");
  }
  if (color != PNG_COLOR_TYPE_GRAY) {
    png_destroy_read_struct(&png, &info, nullptr);
    return InvalidArgument(path + ": expected a single-channel (grayscale) PNG, got colour type " +
                           std::to_string(color));
  }
  if (depth < 8) png_set_expand_gray_1_2_4_to_8(png);
  if (depth == 16) png_set_swap(png);  // PNG stores 16-bit samples big-endian
  png_read_update_info(png, info);
  const size_t row_bytes = png_get_rowbytes(png, info);
  buffer.resize(row_bytes * height);
  rows.resize(height);
  for (png_uint_32 y = 0; y < height; ++y) rows[y] = buffer.data() + y * row_bytes;
  png_read_image(png, rows.data());
  png_read_end(png, nullptr);
  png_destroy_read_struct(&png, &info, nullptr);
  image.width = static_cast<int>(width);
  image.height = static_cast<int>(height);
  image.pixels.resize(static_cast<size_t>(width) * height);
  for (png_uint_32 y = 0; y < height; ++y) {
    for (png_uint_32 x = 0; x < width; ++x) {
      uint16_t v;
      if (depth == 16) {
        std::memcpy(&v, rows[y] + 2 * x, 2);
      } else {
        v = rows[y][x];
      }
      image.pixels[static_cast<size_t>(y) * width + x] = v;
    }
  }
  return image;
}

namespace {

Status WritePng(const std::string& path, int width, int height, int bit_depth, int color_type, const uint8_t* data,
                size_t row_bytes, bool swap16) {
  File file(std::fopen(path.c_str(), "wb"));
  if (!file) return NotFound(path + ": cannot open for writing");
  std::string error;
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, &error, ErrorHandler, WarningHandler);
  if (png == nullptr) return Internal(path + ": cannot create PNG writer");
  png_infop info = png_create_info_struct(png);
  if (setjmp(png_jmpbuf(png))) {
    png_destroy_write_struct(&png, &info);
    return Internal(path + ": PNG write failed: " + error);
  }
  png_init_io(png, file.get());
  png_set_IHDR(png, info, width, height, bit_depth, color_type, PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT,
               PNG_FILTER_TYPE_DEFAULT);
  png_write_info(png, info);
  if (swap16) png_set_swap(png);
  for (int y = 0; y < height; ++y) png_write_row(png, const_cast<png_bytep>(data + y * row_bytes));
  png_write_end(png, nullptr);
  png_destroy_write_struct(&png, &info);
  if (std::fflush(file.get()) != 0) return Internal(path + ": write failed");
  return Status::Ok();
}

}  // namespace

Status WritePng16(const std::string& path, const Image16& image) {
  if (image.pixels.size() != static_cast<size_t>(image.width) * image.height || image.width <= 0) {
    return InvalidArgument(path + ": image size does not match its pixel count");
  }
  return WritePng(path, image.width, image.height, 16, PNG_COLOR_TYPE_GRAY,
                  reinterpret_cast<const uint8_t*>(image.pixels.data()), 2 * static_cast<size_t>(image.width), true);
}

Status WritePngRgb(const std::string& path, int width, int height, const std::vector<uint8_t>& rgb) {
  if (width <= 0 || height <= 0 || rgb.size() != static_cast<size_t>(width) * height * 3) {
    return InvalidArgument(path + ": RGB image size does not match its byte count");
  }
  return WritePng(path, width, height, 8, PNG_COLOR_TYPE_RGB, rgb.data(), 3 * static_cast<size_t>(width), false);
}

Expected<ImageRgb> ReadPngRgb(const std::string& path) {
  png_image image{};
  image.version = PNG_IMAGE_VERSION;
  if (!png_image_begin_read_from_file(&image, path.c_str())) {
    return InvalidArgument(path + ": not a readable PNG (" + image.message + ")");
  }
  constexpr uint64_t kMaxPixels = uint64_t{1} << 26;
  if (uint64_t{image.width} * image.height > kMaxPixels) {
    png_image_free(&image);
    return InvalidArgument(path + ": " + std::to_string(image.width) + " x " + std::to_string(image.height) +
                           " pixels is more than 2^26");
  }
  image.format = PNG_FORMAT_RGB;
  ImageRgb out;
  out.width = static_cast<int>(image.width);
  out.height = static_cast<int>(image.height);
  out.rgb.resize(PNG_IMAGE_SIZE(image));
  if (!png_image_finish_read(&image, nullptr, out.rgb.data(), 0, nullptr)) {
    const std::string message = image.message;
    png_image_free(&image);
    return InvalidArgument(path + ": " + message);
  }
  return out;
}

Expected<DepthImage> ReadDepthPng(const std::string& path, float scale) {
  if (!(scale > 0)) return InvalidArgument(path + ": depth scale must be > 0");
  CLEARANCE_ASSIGN_OR_RETURN(Image16 raw, ReadPng16(path));
  DepthImage depth;
  depth.width = raw.width;
  depth.height = raw.height;
  depth.depth_m.resize(raw.pixels.size());
  const float inv = 1.0f / scale;
  for (size_t i = 0; i < raw.pixels.size(); ++i) depth.depth_m[i] = static_cast<float>(raw.pixels[i]) * inv;
  return depth;
}

Status WriteDepthPng(const std::string& path, const DepthImage& depth, float scale) {
  CLEARANCE_RETURN_IF_ERROR(depth.Validate());
  Image16 raw;
  raw.width = depth.width;
  raw.height = depth.height;
  raw.pixels.resize(depth.depth_m.size());
  for (size_t i = 0; i < depth.depth_m.size(); ++i) {
    const float d = depth.depth_m[i];
    const float v = std::isfinite(d) && d > 0 ? std::round(d * scale) : 0.0f;
    raw.pixels[i] = static_cast<uint16_t>(std::clamp(v, 0.0f, 65535.0f));
  }
  return WritePng16(path, raw);
}

}  // namespace clearance::io
