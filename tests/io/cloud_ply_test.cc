#include <gtest/gtest.h>

#include <bit>
#include <cstring>

#include "io/formats.h"
#include "tests/io/io_test_util.h"
#include "tests/support/test_support.h"

namespace glide {
namespace {

TEST(CloudPly, RoundTripWithNormals) {
  test::TempDir dir;
  SurfaceCloud cloud;
  cloud.points = Eigen::Matrix3Xd::Random(3, 40);
  cloud.normals = Eigen::Matrix3Xd::Random(3, 40).colwise().normalized();
  cloud.width = 40;
  WriteCloud(dir / "c.ply", cloud);
  const SurfaceCloud back = ReadCloud(dir / "c.ply");
  ASSERT_EQ(back.size(), 40);
  ASSERT_TRUE(back.has_normals());
  EXPECT_LT((back.points - cloud.points).cwiseAbs().maxCoeff(), 1e-6);  // float32
  EXPECT_LT((back.normals - cloud.normals).cwiseAbs().maxCoeff(), 1e-6);
}

TEST(CloudPly, OrganizedCloudIsWrittenWithoutItsEmptyPixels) {
  test::TempDir dir;
  SurfaceCloud cloud;
  cloud.width = 3;
  cloud.height = 2;
  cloud.points = Eigen::Matrix3Xd::Random(3, 6);
  cloud.points.col(2).setConstant(std::nan(""));
  WriteCloud(dir / "c.ply", cloud);
  const SurfaceCloud back = ReadCloud(dir / "c.ply");
  EXPECT_EQ(back.size(), 5);
  EXPECT_EQ(back.height, 1);
  EXPECT_FALSE(back.has_normals());
  EXPECT_NEAR(back.points(0, 2), cloud.points(0, 3), 1e-6);
}

TEST(CloudPly, ReadsAsciiWithExtraPropertiesAndBigEndian) {
  test::TempDir dir;
  const auto ascii = dir / "a.ply";
  test::WriteText(ascii,
                  "ply\nformat ascii 1.0\ncomment scanner output\nelement vertex 2\nproperty float x\n"
                  "property float y\nproperty float z\nproperty uchar red\nproperty float normal_x\n"
                  "property float normal_y\nproperty float normal_z\nproperty float confidence\nend_header\n"
                  "1 2 3 255 0 0 1 0.5\n-1 -2 -3 0 1 0 0 1\n");
  const SurfaceCloud a = ReadCloud(ascii);
  ASSERT_EQ(a.size(), 2);
  EXPECT_EQ(a.points.col(1), Eigen::Vector3d(-1, -2, -3));
  EXPECT_EQ(a.normals.col(0), Eigen::Vector3d(0, 0, 1));

  std::string big =
      "ply\nformat binary_big_endian 1.0\nelement vertex 1\nproperty double x\nproperty double y\n"
      "property double z\nproperty short tag\nend_header\n";
  for (double v : {0.25, -1.5, 3.0}) {
    auto bits = std::bit_cast<std::uint64_t>(v);
    for (int b = 7; b >= 0; --b) big.push_back(static_cast<char>((bits >> (8 * b)) & 0xFF));
  }
  big += std::string("\x01\x02", 2);
  test::WriteText(dir / "b.ply", big);
  const SurfaceCloud b = ReadCloud(dir / "b.ply");
  ASSERT_EQ(b.size(), 1);
  EXPECT_EQ(b.points.col(0), Eigen::Vector3d(0.25, -1.5, 3.0));
}

TEST(CloudPly, RejectsNonFiniteAndTruncated) {
  test::TempDir dir;
  const auto path = dir / "bad.ply";
  test::WriteText(path,
                  "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\n"
                  "property float z\nend_header\n1 2 3\nnan 1 1\n");
  test::ExpectInputError([&] { ReadCloud(path); }, path, "vertex 1 is not finite");
  test::WriteText(path,
                  "ply\nformat binary_little_endian 1.0\nelement vertex 20\nproperty float x\n"
                  "property float y\nproperty float z\nend_header\n" +
                      std::string(100, '\0'));
  test::ExpectInputError([&] { ReadCloud(path); }, path, "truncated or corrupt");
  test::ExpectInputError([&] { ReadCloud(dir / "cloud.xyz"); }, dir / "cloud.xyz", "unknown cloud extension");
}

}  // namespace
}  // namespace glide
