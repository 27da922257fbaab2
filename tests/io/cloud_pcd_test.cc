#include <gtest/gtest.h>
#include <pcl/io/pcd_io.h>
#include <pcl/point_types.h>

#include <chrono>
#include <cmath>
#include <limits>

#include "io/formats.h"
#include "tests/io/io_test_util.h"
#include "tests/support/test_support.h"

namespace glide {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

SurfaceCloud OrganizedCloud() {
  SurfaceCloud cloud;
  cloud.width = 8;
  cloud.height = 6;
  cloud.points = Eigen::Matrix3Xd::Random(3, 48);
  cloud.normals = Eigen::Matrix3Xd::Random(3, 48).colwise().normalized();
  cloud.points.col(5).setConstant(kNaN);
  cloud.normals.col(5).setConstant(kNaN);
  return cloud;
}

TEST(CloudPcd, OrganizedRoundTripKeepsShapeAndNaN) {
  test::TempDir dir;
  const SurfaceCloud cloud = OrganizedCloud();
  const auto path = dir / "cloud.pcd";
  WriteCloud(path, cloud);
  EXPECT_NE(test::ReadText(path).find("DATA binary\n"), std::string::npos);
  const SurfaceCloud back = ReadCloud(path);
  EXPECT_EQ(back.width, 8);
  EXPECT_EQ(back.height, 6);
  ASSERT_EQ(back.size(), 48);
  ASSERT_TRUE(back.has_normals());
  EXPECT_TRUE(back.points.col(5).array().isNaN().all());
  for (Eigen::Index i = 0; i < 48; ++i) {
    if (i == 5) continue;
    EXPECT_LT((back.points.col(i) - cloud.points.col(i)).norm(), 1e-6);  // stored as float32
    EXPECT_LT((back.normals.col(i) - cloud.normals.col(i)).norm(), 1e-6);
  }
}

TEST(CloudPcd, UnorganizedRoundTripWithoutNormals) {
  test::TempDir dir;
  SurfaceCloud cloud;
  cloud.points = Eigen::Matrix3Xd::Random(3, 30);
  cloud.width = 30;
  WriteCloud(dir / "c.pcd", cloud);
  const SurfaceCloud back = ReadCloud(dir / "c.pcd");
  EXPECT_EQ(back.height, 1);
  EXPECT_EQ(back.width, 30);
  EXPECT_FALSE(back.has_normals());
  EXPECT_LT((back.points - cloud.points).cwiseAbs().maxCoeff(), 1e-6);
}

TEST(CloudPcd, ReadsAsciiAndIgnoresOtherFields) {
  test::TempDir dir;
  const auto path = dir / "ascii.pcd";
  test::WriteText(path,
                  "# .PCD v0.7\nVERSION 0.7\nFIELDS x y z rgba normal_x normal_y normal_z curvature\n"
                  "SIZE 4 4 4 4 4 4 4 4\nTYPE F F F U F F F F\nCOUNT 1 1 1 1 1 1 1 1\nWIDTH 3\nHEIGHT 1\n"
                  "VIEWPOINT 0 0 0 1 0 0 0\nPOINTS 3\nDATA ascii\n"
                  "0.5 1 2 4278190335 0 0 1 0.1\nnan nan nan 0 nan nan nan 0\n-1 -2 -3 255 1 0 0 0\n");
  const SurfaceCloud cloud = ReadCloud(path);
  ASSERT_EQ(cloud.size(), 2);  // unorganized: the point without a reading is dropped
  EXPECT_EQ(cloud.points.col(0), Eigen::Vector3d(0.5, 1, 2));
  EXPECT_EQ(cloud.points.col(1), Eigen::Vector3d(-1, -2, -3));
  ASSERT_TRUE(cloud.has_normals());
  EXPECT_EQ(cloud.normals.col(1), Eigen::Vector3d(1, 0, 0));
}

TEST(CloudPcd, ReadsBinaryCompressedWithColour) {
  test::TempDir dir;
  pcl::PointCloud<pcl::PointXYZRGBNormal> source;
  source.width = 4;
  source.height = 2;
  source.resize(8);
  for (int i = 0; i < 8; ++i) {
    auto& p = source[static_cast<std::size_t>(i)];
    p.x = 0.1f * i;
    p.y = -0.2f * i;
    p.z = 1.0f + 0.01f * i;
    p.r = 200;
    p.normal_x = 0;
    p.normal_y = 0;
    p.normal_z = 1;
  }
  source[3].x = source[3].y = source[3].z = std::numeric_limits<float>::quiet_NaN();
  source.is_dense = false;
  const auto path = dir / "compressed.pcd";
  ASSERT_EQ(pcl::io::savePCDFileBinaryCompressed(path.string(), source), 0);
  const SurfaceCloud cloud = ReadCloud(path);
  EXPECT_EQ(cloud.width, 4);
  EXPECT_EQ(cloud.height, 2);
  ASSERT_EQ(cloud.size(), 8);
  EXPECT_TRUE(cloud.points.col(3).array().isNaN().all());
  EXPECT_NEAR(cloud.points(2, 7), 1.07, 1e-6);
  EXPECT_EQ(cloud.normals.col(7), Eigen::Vector3d(0, 0, 1));
}

std::string Header(const std::string& data, const std::string& count_lines) {
  return "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\n" + count_lines + "DATA " + data + "\n";
}

TEST(CloudPcd, RejectsCorruptFiles) {
  test::TempDir dir;
  const auto path = dir / "bad.pcd";
  const auto expect = [&](const std::string& text, const std::string& fragment) {
    test::WriteText(path, text);
    test::ExpectInputError([&] { ReadCloud(path); }, path, fragment);
  };
  expect(Header("binary", "WIDTH 100\nHEIGHT 1\nPOINTS 100\n") + std::string(120, '\0'), "truncated or corrupt");
  expect(Header("ascii", "WIDTH 2\nHEIGHT 1\nPOINTS 3\n") + "1 2 3\n4 5 6\n", "POINTS 3 is not WIDTH 2");
  expect("VERSION 0.7\nFIELDS x y z\nSIZE 4 4\nTYPE F F F\nWIDTH 1\nHEIGHT 1\nDATA ascii\n1 2 3\n", "SIZE");
  expect("VERSION 0.7\nFIELDS a b c\nSIZE 4 4 4\nTYPE F F F\nWIDTH 1\nHEIGHT 1\nDATA ascii\n1 2 3\n", "no x, y, z");
  expect("hello world\n", "unknown keyword");
  expect(Header("lzma", "WIDTH 1\nHEIGHT 1\n"), "DATA 'lzma'");
  expect(Header("ascii", "WIDTH 2\nHEIGHT 1\n") + "1 2 3\n4 5 six\n", "corrupt");
}

TEST(CloudPcd, HugeHeaderIsRejectedBeforeAllocating) {
  test::TempDir dir;
  const auto path = dir / "huge.pcd";
  const auto start = std::chrono::steady_clock::now();
  for (const std::string data : {"binary", "ascii", "binary_compressed"}) {
    std::string body(256, '\0');
    if (data == "binary_compressed") {
      // compressed size 200, uncompressed size 12e9 wraps; claim the exact 10^9 * 12 bytes instead
      const std::uint32_t sizes[2] = {200, 3000000000u};
      std::memcpy(body.data(), sizes, sizeof(sizes));
    }
    test::WriteText(path, Header(data, "WIDTH 1000000000\nHEIGHT 1\nPOINTS 1000000000\n") + body);
    EXPECT_THROW(ReadCloud(path), InputError) << data;
  }
  test::WriteText(path, Header("binary", "WIDTH 100000\nHEIGHT 100000\n") + std::string(64, '\0'));
  test::ExpectInputError([&] { ReadCloud(path); }, path, "out of range");
  EXPECT_LT(std::chrono::steady_clock::now() - start, std::chrono::seconds(2));
}

}  // namespace
}  // namespace glide
