#include <gtest/gtest.h>

#include "io/formats.h"
#include "tests/io/io_test_util.h"
#include "tests/support/test_support.h"

namespace glide {
namespace {

TEST(PointsCsv, RoundTripIsExact) {
  test::TempDir dir;
  Eigen::Matrix3Xd points = Eigen::Matrix3Xd::Random(3, 50);
  points(0, 0) = 1e-300;
  points(1, 0) = -0.0;
  const auto path = dir / "points.csv";
  WritePointsCsv(path, points);
  EXPECT_EQ(test::ReadText(path).substr(0, 6), "x,y,z\n");
  EXPECT_EQ(ReadPointsCsv(path), points);
}

TEST(PointsCsv, ExtraColumnsAreIgnoredAndMissingOnesRejected) {
  test::TempDir dir;
  const auto path = dir / "points.csv";
  test::WriteText(path, "id,z,y,x\n7,3,2,1\n");
  const Eigen::Matrix3Xd points = ReadPointsCsv(path);
  ASSERT_EQ(points.cols(), 1);
  EXPECT_EQ(points.col(0), Eigen::Vector3d(1, 2, 3));
  test::WriteText(path, "x,y\n1,2\n");
  test::ExpectInputError([&] { ReadPointsCsv(path); }, path, "lacks column 'z'");
  test::WriteText(path, "x,y,z\n1,2,NaN\n");
  test::ExpectInputError([&] { ReadPointsCsv(path); }, path, "line 2");
}

TEST(PointsCsv, EmptyTableHasNoPoints) {
  test::TempDir dir;
  WritePointsCsv(dir / "p.csv", Eigen::Matrix3Xd(3, 0));
  EXPECT_EQ(ReadPointsCsv(dir / "p.csv").cols(), 0);
}

}  // namespace
}  // namespace glide
