// The registration of PerceiveViews on point sets with known geometry: what the overlap pins
// down is corrected, what it does not is left at the recorded pose.

#include "perception/multi_view_internal.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>

namespace glide {
namespace {

// Points 3 mm apart with 0.1 mm of noise along their normals on the faces `faces` of the
// corner [0, 6 cm]^3 (0: z = 0 floor, 1: x = 0 wall, 2: y = 0 wall), in a frame at `at`.
SurfaceCloud Corner(int faces, unsigned seed, const Eigen::Vector3d& at) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> noise(0.0, 1e-4);
  std::uniform_real_distribution<double> jitter(-1e-3, 1e-3);
  std::vector<Eigen::Vector3d> p, n;
  for (int f = 0; f < faces; ++f) {
    const int axis = f == 0 ? 2 : f == 1 ? 0 : 1;
    for (double a = 0.003; a < 0.06; a += 0.003) {
      for (double b = 0.003; b < 0.06; b += 0.003) {
        Eigen::Vector3d q = Eigen::Vector3d::Zero(), normal = Eigen::Vector3d::Zero();
        q[(axis + 1) % 3] = a + jitter(rng);
        q[(axis + 2) % 3] = b + jitter(rng);
        q[axis] = noise(rng);
        normal[axis] = 1.0;
        p.push_back(q + at);
        n.push_back(normal);
      }
    }
  }
  SurfaceCloud c;
  c.points.resize(3, static_cast<Eigen::Index>(p.size()));
  c.normals.resize(3, static_cast<Eigen::Index>(p.size()));
  for (std::size_t i = 0; i < p.size(); ++i) {
    c.points.col(static_cast<Eigen::Index>(i)) = p[i];
    c.normals.col(static_cast<Eigen::Index>(i)) = n[i];
  }
  c.reliable.assign(p.size(), 1);
  c.width = static_cast<int>(p.size());
  return c;
}

// A small rigid motion: 2 mm and 0.3 deg about an oblique axis through the corner's middle.
Eigen::Isometry3d Offset(const Eigen::Vector3d& at) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(0.3 * M_PI / 180.0, Eigen::Vector3d(1.0, -2.0, 0.5).normalized()).toRotationMatrix();
  const Eigen::Vector3d c = at + Eigen::Vector3d::Constant(0.03);
  T.translation() = c - T.linear() * c + Eigen::Vector3d(0.0012, -0.0015, 0.0006);
  return T;
}

SurfaceCloud Moved(SurfaceCloud c, const Eigen::Isometry3d& T) {
  c.points = T * c.points;
  c.normals = T.linear() * c.normals;
  return c;
}

TEST(RegisterView, ACornerPinsAllSixMotionsAndTheOffsetIsUndone) {
  const Eigen::Vector3d at(0.4, -0.1, 0.02);
  const SurfaceCloud target = Corner(3, 1, at);
  const Eigen::Isometry3d offset = Offset(at);
  PerceivedView view;
  internal::RegisterView(Moved(Corner(3, 2, at), offset), target, PerceptionOptions{}, view);
  ASSERT_TRUE(view.refined) << view.note;
  EXPECT_EQ(view.pinned_directions, 6);
  const Eigen::Isometry3d left = view.correction * offset;  // identity when undone
  const SurfaceCloud check = Corner(3, 3, at);
  const double moved = std::sqrt(((left * check.points) - check.points).colwise().squaredNorm().mean());
  std::printf("corner: motion left %.4f mm RMS, %.4f deg; overlap RMS %.4f -> %.4f mm over %lld points\n", moved * 1e3,
              Eigen::AngleAxisd(left.linear()).angle() * 180.0 / M_PI, view.overlap_rms_before_m * 1e3,
              view.overlap_rms_after_m * 1e3, view.overlap);
  EXPECT_LT(moved, 5e-5) << "RMS motion left [m]";
  // 0.1 mm of noise over 6 cm faces: the turn is known to about 0.02 deg (one standard deviation).
  EXPECT_LT(Eigen::AngleAxisd(left.linear()).angle() * 180.0 / M_PI, 0.1);
  EXPECT_LT(view.overlap_rms_after_m, 2e-4);
  EXPECT_GT(view.overlap_rms_before_m, 5e-4);
}

TEST(RegisterView, APlanePinsThreeMotionsAndKeepsTheRecordedPoseAlongIt) {
  const Eigen::Vector3d at(0.4, -0.1, 0.02);
  const SurfaceCloud target = Corner(1, 4, at);
  const Eigen::Isometry3d offset = Offset(at);
  PerceivedView view;
  internal::RegisterView(Moved(Corner(1, 5, at), offset), target, PerceptionOptions{}, view);
  ASSERT_TRUE(view.refined) << view.note;
  EXPECT_EQ(view.pinned_directions, 3);
  // Across the floor (z and the two tilts) the offset is undone; along it (x, y, the turn
  // about z) nothing in the data says where it is, and the recorded pose stays.
  const Eigen::Isometry3d left = view.correction * offset;
  const SurfaceCloud check = Corner(1, 6, at);
  double across = 0.0;
  for (Eigen::Index i = 0; i < check.size(); ++i) {
    const double d = (left * check.points.col(i) - check.points.col(i)).z();
    across += d * d;
  }
  EXPECT_LT(std::sqrt(across / static_cast<double>(check.size())), 5e-5);
  const Eigen::Vector3d along = view.correction.translation() - Eigen::Vector3d::UnitZ() * view.correction.translation().z();
  EXPECT_LT(along.norm(), 2e-4) << "the correction moved the view along the plane";
}

TEST(RegisterView, TooLittleOverlapOrTooLargeACorrectionIsRefusedWithItsReason) {
  const Eigen::Vector3d at(0.4, -0.1, 0.02);
  PerceivedView far;
  internal::RegisterView(Corner(3, 7, at + Eigen::Vector3d(0.5, 0.0, 0.0)), Corner(3, 8, at), PerceptionOptions{}, far);
  EXPECT_FALSE(far.refined);
  EXPECT_NE(far.note.find("overlap"), std::string::npos) << far.note;
  PerceptionOptions strict;
  strict.registration_max_correction = 5e-4;  // the 2 mm offset is more than this allows
  PerceivedView refused;
  internal::RegisterView(Moved(Corner(3, 9, at), Offset(at)), Corner(3, 10, at), strict, refused);
  EXPECT_FALSE(refused.refined);
  EXPECT_NE(refused.note.find("extrinsics.json"), std::string::npos) << refused.note;
  EXPECT_TRUE(refused.correction.matrix().isIdentity());
}

}  // namespace
}  // namespace glide
