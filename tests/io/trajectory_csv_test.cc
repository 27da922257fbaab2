#include <gtest/gtest.h>

#include "io/formats.h"
#include "tests/io/io_test_util.h"
#include "tests/support/test_support.h"

namespace glide {
namespace {

TEST(TrajectoryCsv, RoundTripIsExact) {
  test::TempDir dir;
  std::vector<TrajectorySample> trajectory(20);
  for (std::size_t i = 0; i < trajectory.size(); ++i) {
    auto& s = trajectory[i];
    s.t = 0.002 * static_cast<double>(i);
    s.x = Eigen::Vector3d(0.356, -0.1 + 0.007 * static_cast<double>(i), 0.37);
    s.v = Eigen::Vector3d::Random();
    s.n = Eigen::Vector3d::Random().normalized();
    s.gamma = 0.055 / static_cast<double>(i + 1);
    s.q = Eigen::Quaterniond(Eigen::AngleAxisd(0.1 * static_cast<double>(i), s.n));
    s.phase = static_cast<TrajectoryPhase>(i % 4);
  }
  const auto path = dir / "trajectory.csv";
  WriteTrajectoryCsv(path, trajectory);
  EXPECT_EQ(test::ReadText(path).substr(0, 52), "t,x,y,z,vx,vy,vz,nx,ny,nz,gamma,qw,qx,qy,qz,phase\n0,");
  const auto back = ReadTrajectoryCsv(path);
  ASSERT_EQ(back.size(), trajectory.size());
  for (std::size_t i = 0; i < back.size(); ++i) {
    EXPECT_EQ(back[i].t, trajectory[i].t);
    EXPECT_EQ(back[i].x, trajectory[i].x);
    EXPECT_EQ(back[i].v, trajectory[i].v);
    EXPECT_EQ(back[i].n, trajectory[i].n);
    EXPECT_EQ(back[i].gamma, trajectory[i].gamma);
    EXPECT_EQ(back[i].q.coeffs(), trajectory[i].q.coeffs());
    EXPECT_EQ(back[i].phase, trajectory[i].phase);
  }
}

TEST(TrajectoryCsv, PoseColumnsAreChecked) {
  test::TempDir dir;
  const auto path = dir / "trajectory.csv";
  const std::string header = "t,x,y,z,vx,vy,vz,nx,ny,nz,gamma,qw,qx,qy,qz,phase\n";
  test::WriteText(path, header + "1,2,3,4,5,6,7,0,0,1,0.5,0,0,0,1,2\n");
  const auto trajectory = ReadTrajectoryCsv(path);
  ASSERT_EQ(trajectory.size(), 1u);
  EXPECT_EQ(trajectory[0].phase, TrajectoryPhase::kTurn);
  EXPECT_EQ(trajectory[0].q.z(), 1.0);
  test::WriteText(path, header + "1,2,3,4,5,6,7,0,0,1,0.5,0.5,0,0,0.5,1\n");
  test::ExpectInputError([&] { ReadTrajectoryCsv(path); }, path, "expected a unit quaternion");
  test::WriteText(path, header + "1,2,3,4,5,6,7,0,0,1,0.5,1,0,0,0,4\n");
  test::ExpectInputError([&] { ReadTrajectoryCsv(path); }, path, "phase 4 is not one of");
  // Without all five, the defaults.
  test::WriteText(path, "t,x,y,z,vx,vy,vz,nx,ny,nz,gamma,phase\n1,2,3,4,5,6,7,0,0,1,0.5,2\n");
  EXPECT_EQ(ReadTrajectoryCsv(path)[0].phase, TrajectoryPhase::kApproach);
}

TEST(TrajectoryCsv, FurtherColumnsAreIgnored) {
  test::TempDir dir;
  const auto path = dir / "trajectory.csv";
  test::WriteText(path, "t,x,y,z,vx,vy,vz,nx,ny,nz,gamma,phase,f_desired\n1,2,3,4,5,6,7,0,0,1,0.5,2,10\n");
  const auto trajectory = ReadTrajectoryCsv(path);
  ASSERT_EQ(trajectory.size(), 1u);
  EXPECT_EQ(trajectory[0].gamma, 0.5);
  EXPECT_EQ(trajectory[0].v, Eigen::Vector3d(5, 6, 7));
}

TEST(TrajectoryCsv, RejectsMissingColumnsAndNaN) {
  test::TempDir dir;
  const auto path = dir / "trajectory.csv";
  test::WriteText(path, "t,x,y,z,vx,vy,vz,nx,ny,nz\n1,2,3,4,5,6,7,0,0,1\n");
  test::ExpectInputError([&] { ReadTrajectoryCsv(path); }, path, "lacks column 'gamma'");
  test::WriteText(path, "t,x,y,z,vx,vy,vz,nx,ny,nz,gamma\n1,2,3,4,5,6,7,0,0,1,nan\n");
  test::ExpectInputError([&] { ReadTrajectoryCsv(path); }, path, "line 2: column 'gamma'");
  std::vector<TrajectorySample> bad(1);
  bad[0].gamma = std::nan("");
  EXPECT_THROW(WriteTrajectoryCsv(dir / "bad.csv", bad), InputError);
}

}  // namespace
}  // namespace glide
