#pragma once

#include <string>

#include "clearance/mapping/status.h"
#include "clearance/mapping/triangle_mesh.h"

namespace clearance::io {

/// Writes a binary little-endian PLY: float x y z (and nx ny nz when the mesh has normals) per
/// vertex, and uchar-counted int index lists per face.
Status WritePly(const std::string& path, const TriangleMesh& mesh);

/// Reads a PLY mesh or point cloud: ascii, binary_little_endian or binary_big_endian; vertex x y z
/// (any numeric type) with optional nx ny nz, other properties skipped; faces as index lists,
/// polygons fanned into triangles. Errors name the file and what is wrong (bad header, truncated
/// data, an index out of range); they never crash.
Expected<TriangleMesh> ReadPly(const std::string& path);

}  // namespace clearance::io
