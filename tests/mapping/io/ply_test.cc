#include "clearance/mapping/io/ply.h"

#include <gtest/gtest.h>

#include <cstring>
#include <fstream>

#include "support/test_support.h"

namespace clearance::io {
namespace {

void Write(const std::string& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  out << text;
}

TEST(Ply, ReadsAsciiWithExtraPropertiesAndQuads) {
  const std::string path = testing::TempDir("ply") + "/quad.ply";
  Write(path,
        "ply\nformat ascii 1.0\ncomment a unit quad\nelement vertex 4\nproperty float x\nproperty float y\n"
        "property float z\nproperty uchar red\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n"
        "0 0 0 255\n1 0 0 0\n1 1 0 0\n0 1 0 9\n4 0 1 2 3\n");
  Expected<TriangleMesh> mesh = ReadPly(path);
  ASSERT_TRUE(mesh.has_value()) << mesh.error().ToString();
  ASSERT_EQ(mesh->vertices.size(), 4u);
  EXPECT_EQ(mesh->vertices[2], Vec3f(1, 1, 0));
  ASSERT_EQ(mesh->triangles.size(), 2u);  // the quad is fanned
  EXPECT_EQ(mesh->triangles[1], Eigen::Vector3i(0, 2, 3));
}

TEST(Ply, ReadsBigEndianDoubles) {
  const std::string path = testing::TempDir("ply") + "/be.ply";
  std::string text =
      "ply\nformat binary_big_endian 1.0\nelement vertex 1\nproperty double x\nproperty double y\n"
      "property double z\nend_header\n";
  for (double v : {1.5, -2.0, 0.25}) {
    unsigned char b[8];
    std::memcpy(b, &v, 8);
    for (int i = 7; i >= 0; --i) text += static_cast<char>(b[i]);
  }
  Write(path, text);
  Expected<TriangleMesh> mesh = ReadPly(path);
  ASSERT_TRUE(mesh.has_value()) << mesh.error().ToString();
  ASSERT_EQ(mesh->vertices.size(), 1u);
  EXPECT_EQ(mesh->vertices[0], Vec3f(1.5f, -2.0f, 0.25f));
}

TEST(Ply, CorruptAndMissingFilesAreErrorsThatNameTheFile) {
  const std::string dir = testing::TempDir("ply");
  Expected<TriangleMesh> missing = ReadPly(dir + "/nope.ply");
  ASSERT_FALSE(missing.has_value());
  EXPECT_EQ(missing.error().code(), StatusCode::kNotFound);
  EXPECT_NE(missing.error().message().find("nope.ply"), std::string::npos);

  const std::pair<const char*, const char*> cases[] = {
      {"magic", "plx\n"},
      {"header", "ply\nformat ascii 1.0\nelement vertex 2\n"},
      {"truncated",
       "ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
       "property float z\nend_header\n\x01\x02"},
      {"index",
       "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\n"
       "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n3 0 1 7\n"},
      // Indices stored as floats must be whole numbers in range (the fuzzer's 1e30 was cast to int).
      {"fraction",
       "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
       "element face 1\nproperty list uchar float vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 1.5\n"},
      {"float_huge",
       "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
       "element face 1\nproperty list uchar double vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n"
       "3 0 1 1e30\n"},
      {"type", "ply\nformat ascii 1.0\nelement vertex 1\nproperty quaternion x\nend_header\n"},
      // An element of no properties counts records that hold nothing (it spun through 10^18).
      {"empty_records",
       "ply\nformat ascii 1.0\nelement junk 999999999999999999\nelement vertex 1\nproperty float x\n"
       "property float y\nproperty float z\nend_header\n"},
      {"noxyz", "ply\nformat ascii 1.0\nelement vertex 1\nproperty float a\nend_header\n1\n"},
      {"huge",
       "ply\nformat binary_little_endian 1.0\nelement vertex 999999999999\nproperty float x\nproperty float y\n"
       "property float z\nend_header\n\x01\x02\x03\x04"},
  };
  for (const auto& [name, text] : cases) {
    const std::string path = dir + "/" + name + ".ply";
    Write(path, text);
    Expected<TriangleMesh> mesh = ReadPly(path);
    ASSERT_FALSE(mesh.has_value()) << name;
    EXPECT_EQ(mesh.error().code(), StatusCode::kDataLoss) << name;
    EXPECT_NE(mesh.error().message().find(path), std::string::npos) << mesh.error().message();
  }
}

}  // namespace
}  // namespace clearance::io
