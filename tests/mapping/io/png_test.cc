#include "clearance/mapping/io/png.h"

#include <gtest/gtest.h>

#include <zlib.h>

#include <fstream>

#include "support/test_support.h"

namespace clearance::io {
namespace {

TEST(Png, DepthRoundTripsAtTheQuantisationOfTheScale) {
  DepthImage depth{5, 3, {}};
  for (int i = 0; i < 15; ++i) depth.depth_m.push_back(i == 4 ? 0.0f : 0.5f + 0.37f * i);
  const std::string path = testing::TempDir("png") + "/d.png";
  const float scale = 6553.5f;
  ASSERT_TRUE(WriteDepthPng(path, depth, scale).ok());
  Expected<DepthImage> back = ReadDepthPng(path, scale);
  ASSERT_TRUE(back.has_value()) << back.error().ToString();
  ASSERT_EQ(back->width, 5);
  ASSERT_EQ(back->height, 3);
  for (int i = 0; i < 15; ++i) EXPECT_NEAR(back->depth_m[i], depth.depth_m[i], 0.5f / scale);
  EXPECT_EQ(back->depth_m[4], 0.0f);
}

TEST(Png, SixteenBitValuesSurviveExactly) {
  Image16 image{3, 2, {0, 1, 255, 256, 40000, 65535}};
  const std::string path = testing::TempDir("png") + "/raw.png";
  ASSERT_TRUE(WritePng16(path, image).ok());
  Expected<Image16> back = ReadPng16(path);
  ASSERT_TRUE(back.has_value());
  EXPECT_EQ(back->pixels, image.pixels);
}

TEST(Png, CorruptMissingAndColourFilesAreErrors) {
  const std::string dir = testing::TempDir("png");
  EXPECT_EQ(ReadPng16(dir + "/none.png").error().code(), StatusCode::kNotFound);
  {
    std::ofstream out(dir + "/text.png");
    out << "not a png at all";
  }
  Expected<Image16> text = ReadPng16(dir + "/text.png");
  ASSERT_FALSE(text.has_value());
  EXPECT_NE(text.error().message().find("text.png"), std::string::npos);
  // A valid PNG cut in half.
  Image16 image{64, 64, std::vector<uint16_t>(64 * 64, 1234)};
  for (size_t i = 0; i < image.pixels.size(); ++i) image.pixels[i] = static_cast<uint16_t>(i * 7919);
  ASSERT_TRUE(WritePng16(dir + "/full.png", image).ok());
  std::ifstream in(dir + "/full.png", std::ios::binary);
  std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  {
    std::ofstream out(dir + "/cut.png", std::ios::binary);
    out << bytes.substr(0, bytes.size() / 2);
  }
  Expected<Image16> cut = ReadPng16(dir + "/cut.png");
  ASSERT_FALSE(cut.has_value());
  EXPECT_EQ(cut.error().code(), StatusCode::kDataLoss);
  ASSERT_TRUE(WritePngRgb(dir + "/rgb.png", 2, 2, std::vector<uint8_t>(12, 100)).ok());
  Expected<Image16> rgb = ReadPng16(dir + "/rgb.png");
  ASSERT_FALSE(rgb.has_value());
  EXPECT_EQ(rgb.error().code(), StatusCode::kInvalidArgument);
}

// A header claiming 100000 × 100000 pixels is refused before anything is allocated.
TEST(Png, AbsurdDimensionsAreRefused) {
  const std::string dir = testing::TempDir("png");
  ASSERT_TRUE(WritePng16(dir + "/one.png", Image16{1, 1, {7}}).ok());
  std::ifstream in(dir + "/one.png", std::ios::binary);
  std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  // IHDR data starts at byte 16: width and height, big-endian; its CRC (over type + data) at 29.
  for (int k : {16, 20}) {
    const uint32_t v = 100000;
    for (int b = 0; b < 4; ++b) bytes[k + b] = static_cast<char>((v >> (24 - 8 * b)) & 0xff);
  }
  const uint32_t crc = static_cast<uint32_t>(crc32(0, reinterpret_cast<const Bytef*>(bytes.data() + 12), 17));
  for (int b = 0; b < 4; ++b) bytes[29 + b] = static_cast<char>((crc >> (24 - 8 * b)) & 0xff);
  {
    std::ofstream out(dir + "/huge.png", std::ios::binary);
    out << bytes;
  }
  Expected<Image16> huge = ReadPng16(dir + "/huge.png");
  ASSERT_FALSE(huge.has_value());
  EXPECT_EQ(huge.error().code(), StatusCode::kDataLoss);
  EXPECT_NE(huge.error().message().find("100000x100000"), std::string::npos) << huge.error().message();
}

TEST(Png, RgbRoundTripsExactlyAndMissingFilesAreNamed) {
  const std::string dir = testing::TempDir("png");
  const int w = 7, h = 5;
  std::vector<uint8_t> rgb(w * h * 3);
  for (size_t i = 0; i < rgb.size(); ++i) rgb[i] = static_cast<uint8_t>(i * 37 + 11);
  ASSERT_TRUE(io::WritePngRgb(dir + "/c.png", w, h, rgb).ok());
  auto read = io::ReadPngRgb(dir + "/c.png");
  ASSERT_TRUE(read.has_value()) << read.error().ToString();
  EXPECT_EQ(read->width, w);
  EXPECT_EQ(read->height, h);
  EXPECT_EQ(read->rgb, rgb);
  const auto missing = io::ReadPngRgb(dir + "/none.png");
  ASSERT_FALSE(missing.has_value());
  EXPECT_NE(missing.error().message().find("none.png"), std::string::npos);
}

}  // namespace
}  // namespace clearance::io
