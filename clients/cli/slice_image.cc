#include "slice_image.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace clearance::cli {
namespace {

// A 3×5 pixel font for the legend's numbers: one row per 3-bit line, top to bottom.
struct Glyph {
  char c;
  uint8_t rows[5];
};
constexpr Glyph kFont[] = {
    {'0', {7, 5, 5, 5, 7}}, {'1', {2, 6, 2, 2, 7}}, {'2', {7, 1, 7, 4, 7}}, {'3', {7, 1, 7, 1, 7}},
    {'4', {5, 5, 7, 1, 1}}, {'5', {7, 4, 7, 1, 7}}, {'6', {7, 4, 7, 5, 7}}, {'7', {7, 1, 1, 1, 1}},
    {'8', {7, 5, 7, 5, 7}}, {'9', {7, 5, 7, 1, 7}}, {'.', {0, 0, 0, 0, 2}}, {'-', {0, 0, 7, 0, 0}},
    {'+', {0, 2, 7, 2, 0}}, {'m', {0, 0, 7, 7, 5}}, {' ', {0, 0, 0, 0, 0}}, {'?', {7, 1, 3, 0, 2}},
};

void DrawText(SliceImage* img, int x, int y, const std::string& text, int scale) {
  for (char ch : text) {
    const Glyph* g = &kFont[15];
    for (const Glyph& f : kFont) {
      if (f.c == ch) g = &f;
    }
    for (int r = 0; r < 5; ++r) {
      for (int c = 0; c < 3; ++c) {
        if (!((g->rows[r] >> (2 - c)) & 1)) continue;
        for (int dy = 0; dy < scale; ++dy) {
          for (int dx = 0; dx < scale; ++dx) {
            const int px = x + c * scale + dx, py = y + r * scale + dy;
            if (px < 0 || py < 0 || px >= img->width || py >= img->height) continue;
            uint8_t* p = &img->rgb[3 * (static_cast<size_t>(py) * img->width + px)];
            p[0] = p[1] = p[2] = 0;
          }
        }
      }
    }
    x += 4 * scale;
  }
}

uint8_t Lerp(float a, float b, float t) { return static_cast<uint8_t>(std::lround(a + (b - a) * t)); }

}  // namespace

void DistanceColour(float d, float range_m, uint8_t rgb[3]) {
  const float t = std::clamp(d / range_m, -1.0f, 1.0f);
  if (t < 0.0f) {  // inside: dark red at the surface to bright red deep inside
    const float s = -t;
    rgb[0] = Lerp(90, 255, s);
    rgb[1] = Lerp(0, 80, s);
    rgb[2] = Lerp(0, 60, s);
    return;
  }
  // Free space: dark blue → blue → green → yellow (four control points, linear between).
  static const float kStops[4][3] = {{20, 20, 60}, {40, 90, 200}, {60, 180, 90}, {250, 230, 60}};
  const float u = t * 3.0f;
  const int i = std::min(2, static_cast<int>(u));
  const float f = u - static_cast<float>(i);
  for (int c = 0; c < 3; ++c) rgb[c] = Lerp(kStops[i][c], kStops[i + 1][c], f);
}

SliceImage RenderSlice(const std::vector<float>& distances_m, const std::vector<uint8_t>& observed, int width,
                       int height, float range_m) {
  const int scale = std::max(1, std::min(8, 512 / std::max(width, height)));
  const int map_w = width * scale, map_h = height * scale;
  const int text = 2;  // font scale of the legend
  const int bar_h = 16, legend_h = bar_h + 5 * text + 16;
  SliceImage img;
  img.width = std::max(map_w, 360);
  img.height = map_h + legend_h;
  img.rgb.assign(static_cast<size_t>(img.width) * img.height * 3, 255);
  // The map, y up (row 0 of the image is the largest y).
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      const size_t i = static_cast<size_t>(y) * width + x;
      uint8_t c[3] = {128, 128, 128};
      if (observed[i]) DistanceColour(distances_m[i], range_m, c);
      for (int dy = 0; dy < scale; ++dy) {
        const int py = (height - 1 - y) * scale + dy;
        for (int dx = 0; dx < scale; ++dx) {
          uint8_t* p = &img.rgb[3 * (static_cast<size_t>(py) * img.width + x * scale + dx)];
          p[0] = c[0];
          p[1] = c[1];
          p[2] = c[2];
        }
      }
    }
  }
  // Colour bar from −range to +range with five labelled ticks, and a grey "unknown" swatch.
  const int x0 = 10, x1 = img.width - 60, bar_y = map_h + 6;
  for (int x = x0; x <= x1; ++x) {
    const float d = (-1.0f + 2.0f * static_cast<float>(x - x0) / static_cast<float>(x1 - x0)) * range_m;
    uint8_t c[3];
    DistanceColour(d, range_m, c);
    for (int y = bar_y; y < bar_y + bar_h; ++y) {
      uint8_t* p = &img.rgb[3 * (static_cast<size_t>(y) * img.width + x)];
      p[0] = c[0];
      p[1] = c[1];
      p[2] = c[2];
    }
  }
  for (int x = x1 + 20; x < x1 + 40 && x < img.width; ++x) {
    for (int y = bar_y; y < bar_y + bar_h; ++y) {
      uint8_t* p = &img.rgb[3 * (static_cast<size_t>(y) * img.width + x)];
      p[0] = p[1] = p[2] = 128;
    }
  }
  DrawText(&img, x1 + 24, bar_y + bar_h + 4, "?", text);
  for (int k = 0; k <= 4; ++k) {
    const float d = (-1.0f + 0.5f * static_cast<float>(k)) * range_m;
    const int x = x0 + (x1 - x0) * k / 4;
    for (int y = bar_y + bar_h; y < bar_y + bar_h + 3; ++y) {
      uint8_t* p = &img.rgb[3 * (static_cast<size_t>(y) * img.width + x)];
      p[0] = p[1] = p[2] = 0;
    }
    char label[32];
    std::snprintf(label, sizeof(label), "%+.2fm", d);
    const int label_w = static_cast<int>(std::string(label).size()) * 4 * text;
    DrawText(&img, std::clamp(x - label_w / 2, 0, img.width - label_w), bar_y + bar_h + 5, label, text);
  }
  return img;
}

}  // namespace clearance::cli
