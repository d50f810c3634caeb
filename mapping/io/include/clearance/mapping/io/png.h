#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "clearance/mapping/sensor.h"
#include "clearance/mapping/status.h"

namespace clearance::io {

/// A 16-bit single-channel image as read from PNG.
struct Image16 {
  int width{0};                  // pixels per row
  int height{0};                 // rows
  std::vector<uint16_t> pixels;  // row-major values
};

/// Reads a 16-bit grayscale PNG (an 8-bit one is widened). Errors name the file and what is wrong.
Expected<Image16> ReadPng16(const std::string& path);
/// Writes a 16-bit grayscale PNG.
Status WritePng16(const std::string& path, const Image16& image);
/// Writes an 8-bit RGB PNG; rgb holds width × height × 3 bytes.
Status WritePngRgb(const std::string& path, int width, int height, const std::vector<uint8_t>& rgb);

/// An 8-bit RGB image (screenshots, slices).
struct ImageRgb {
  int width{0};
  int height{0};
  std::vector<uint8_t> rgb;  // width × height × 3, row-major
};
/// Reads any PNG as 8-bit RGB (alpha composited onto black, grey widened); at most 2^26 pixels.
Expected<ImageRgb> ReadPngRgb(const std::string& path);

/// Reads a depth PNG whose value / scale is the depth in metres (0 = no return).
Expected<DepthImage> ReadDepthPng(const std::string& path, float scale);
/// Writes depths as value = round(depth · scale), clamped to 16 bits; invalid depths become 0.
Status WriteDepthPng(const std::string& path, const DepthImage& depth, float scale);

}  // namespace clearance::io
