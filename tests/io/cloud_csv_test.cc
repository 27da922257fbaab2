#include <gtest/gtest.h>

#include "io/formats.h"
#include "tests/io/io_test_util.h"
#include "tests/support/test_support.h"

namespace glide {
namespace {

TEST(CloudCsv, RoundTripIsExactWithAndWithoutNormals) {
  test::TempDir dir;
  SurfaceCloud cloud;
  cloud.points = Eigen::Matrix3Xd::Random(3, 25);
  cloud.normals = Eigen::Matrix3Xd::Random(3, 25).colwise().normalized();
  cloud.width = 25;
  WriteCloud(dir / "n.csv", cloud);
  EXPECT_EQ(test::ReadText(dir / "n.csv").substr(0, 15), "x,y,z,nx,ny,nz\n");
  const SurfaceCloud back = ReadCloud(dir / "n.csv");
  EXPECT_EQ(back.points, cloud.points);
  EXPECT_EQ(back.normals, cloud.normals);
  EXPECT_EQ(back.width, 25);

  cloud.normals.resize(3, 0);
  WriteCloud(dir / "p.CSV", cloud);
  const SurfaceCloud plain = ReadCloud(dir / "p.CSV");
  EXPECT_EQ(plain.points, cloud.points);
  EXPECT_FALSE(plain.has_normals());
}

TEST(CloudCsv, RejectsPartialNormalsMissingColumnsAndNaN) {
  test::TempDir dir;
  const auto path = dir / "c.csv";
  test::WriteText(path, "x,y,z,nx,ny\n1,2,3,0,0\n");
  test::ExpectInputError([&] { ReadCloud(path); }, path, "only some of nx, ny, nz");
  test::WriteText(path, "x,z,nx,ny,nz\n1,2,3,0,0\n");
  test::ExpectInputError([&] { ReadCloud(path); }, path, "lacks column 'y'");
  test::WriteText(path, "x,y,z,nx,ny,nz\n1,2,3,0,0,1\n1,2,3,0,nan,1\n");
  test::ExpectInputError([&] { ReadCloud(path); }, path, "line 3: column 'ny'");
}

}  // namespace
}  // namespace glide
