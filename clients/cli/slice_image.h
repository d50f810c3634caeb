#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace clearance::cli {

/// An ESDF slice rendered for a person: distances clipped to ±range_m on a diverging colour map
/// (obstacle interiors red, the surface dark, free space blue → green → yellow with distance),
/// unknown space grey, each sample scale × scale pixels, with a colour bar labelled in metres
/// underneath. Returns width × height × 3 RGB bytes.
struct SliceImage {
  int width{0};
  int height{0};
  std::vector<uint8_t> rgb;
};
SliceImage RenderSlice(const std::vector<float>& distances_m, const std::vector<uint8_t>& observed, int width,
                       int height, float range_m);

/// The colour of a distance in [-range, range].
void DistanceColour(float d, float range_m, uint8_t rgb[3]);

}  // namespace clearance::cli
