#include <gtest/gtest.h>

#include <cstdint>
#include <fstream>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "io/capture.h"
#include "tests/io/io_test_util.h"
#include "tests/support/test_support.h"

namespace glide {
namespace {

DepthImage Ramp(int width, int height) {
  DepthImage image;
  image.width = width;
  image.height = height;
  for (int v = 0; v < height; ++v) {
    for (int u = 0; u < width; ++u) image.data.push_back(static_cast<std::uint16_t>((u * 977 + v * 131) % 65536));
  }
  image.data[5] = 0;
  image.data[6] = 65535;
  return image;
}

TEST(DepthPng, RoundTripIsExact) {
  test::TempDir dir;
  const DepthImage image = Ramp(37, 23);
  WriteDepthPng(dir / "depth.png", image);
  const DepthImage back = ReadDepthPng(dir / "depth.png");
  EXPECT_EQ(back.width, 37);
  EXPECT_EQ(back.height, 23);
  EXPECT_EQ(back.data, image.data);
  EXPECT_EQ(back.at(6, 0), 65535);
}

TEST(DepthPng, RejectsEightBit) {
  test::TempDir dir;
  const auto path = dir / "depth8.png";
  cv::imwrite(path.string(), cv::Mat(10, 10, CV_8UC1, cv::Scalar(7)));
  test::ExpectInputError([&] { ReadDepthPng(path); }, path, "8-bit");
}

TEST(DepthPng, RejectsMultiChannel) {
  test::TempDir dir;
  const auto path = dir / "rgb16.png";
  cv::imwrite(path.string(), cv::Mat(10, 10, CV_16UC3, cv::Scalar(1, 2, 3)));
  test::ExpectInputError([&] { ReadDepthPng(path); }, path, "RGB");
}

TEST(DepthPng, RejectsTruncated) {
  test::TempDir dir;
  WriteDepthPng(dir / "full.png", Ramp(64, 48));
  const std::string bytes = test::ReadText(dir / "full.png");
  const auto path = dir / "truncated.png";
  test::WriteText(path, bytes.substr(0, bytes.size() / 2));
  test::ExpectInputError([&] { ReadDepthPng(path); }, path, "truncated or corrupt");
}

TEST(DepthPng, RejectsCorruptData) {
  test::TempDir dir;
  WriteDepthPng(dir / "full.png", Ramp(64, 48));
  std::string bytes = test::ReadText(dir / "full.png");
  for (std::size_t i = 60; i < bytes.size() - 20; i += 7) bytes[i] = static_cast<char>(bytes[i] ^ 0x5A);
  const auto path = dir / "corrupt.png";
  test::WriteText(path, bytes);
  test::ExpectInputError([&] { ReadDepthPng(path); }, path, "PNG");
  test::ExpectInputError([&] { ReadDepthPng(path); }, path, "CRC");  // caught before the decoder sees it
}

TEST(DepthPng, RejectsNotPngAndMissing) {
  test::TempDir dir;
  const auto path = dir / "depth.png";
  test::WriteText(path, "this is not a png at all, just some text of enough length");
  test::ExpectInputError([&] { ReadDepthPng(path); }, path, "not a PNG");
  test::ExpectInputError([&] { ReadDepthPng(dir / "none.png"); }, dir / "none.png", "not found");
}

TEST(DepthPng, RejectsHeaderClaimingHugeImage) {
  test::TempDir dir;
  WriteDepthPng(dir / "small.png", Ramp(8, 8));
  std::string bytes = test::ReadText(dir / "small.png");
  // IHDR width and height (big-endian) at bytes 16..23: claim 60000 x 60000.
  const unsigned char huge[8] = {0, 0, 0xEA, 0x60, 0, 0, 0xEA, 0x60};
  for (int i = 0; i < 8; ++i) bytes[16 + static_cast<std::size_t>(i)] = static_cast<char>(huge[i]);
  const auto path = dir / "huge.png";
  test::WriteText(path, bytes);
  test::ExpectInputError([&] { ReadDepthPng(path); }, path, "60000x60000");
}

TEST(DepthPng, WriterRejectsInconsistentImage) {
  test::TempDir dir;
  DepthImage bad = Ramp(4, 4);
  bad.data.pop_back();
  EXPECT_THROW(WriteDepthPng(dir / "bad.png", bad), InputError);
  EXPECT_FALSE(std::filesystem::exists(dir / "bad.png"));
}

}  // namespace
}  // namespace glide
