// The split into the face and its wall sides, on a hand-made block: a 9.6 x 9.6 cm top face
// (normal +z) and four 3 cm walls (normals +/-x, +/-y).

#include "surface/piece_split.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <vector>

#include "surface/svr_fit.h"

namespace glide::internal {
namespace {

struct Block {
  SurfaceCloud cloud;
  std::vector<Eigen::Index> top;  // columns of the top face
};

Block MakeBlock() {
  Block b;
  std::vector<Eigen::Vector3d> p, n;
  const auto add = [&](const Eigen::Vector3d& x, const Eigen::Vector3d& normal) {
    p.push_back(x);
    n.push_back(normal);
  };
  const double h = 0.048;
  for (int ix = -12; ix <= 12; ++ix) {  // the top on a 4 mm grid
    for (int iy = -12; iy <= 12; ++iy) {
      b.top.push_back(static_cast<Eigen::Index>(p.size()));
      add({0.004 * ix, 0.004 * iy, 0.0}, Eigen::Vector3d::UnitZ());
    }
  }
  for (int iz = 1; iz <= 6; ++iz) {  // the walls on a 5 mm grid, 1 mm outside the top's edge
    for (int it = -9; it <= 9; ++it) {
      const double z = -0.005 * iz, t = 0.005 * it;
      add({h + 0.001, t, z}, Eigen::Vector3d::UnitX());
      add({-h - 0.001, t, z}, -Eigen::Vector3d::UnitX());
      add({t, h + 0.001, z}, Eigen::Vector3d::UnitY());
      add({t, -h - 0.001, z}, -Eigen::Vector3d::UnitY());
    }
  }
  b.cloud.points.resize(3, static_cast<Eigen::Index>(p.size()));
  b.cloud.normals.resize(3, static_cast<Eigen::Index>(p.size()));
  for (std::size_t i = 0; i < p.size(); ++i) {
    b.cloud.points.col(static_cast<Eigen::Index>(i)) = p[i];
    b.cloud.normals.col(static_cast<Eigen::Index>(i)) = n[i];
  }
  b.cloud.reliable.assign(p.size(), 1);
  b.cloud.width = static_cast<int>(p.size());
  return b;
}

TEST(PieceSplit, ABlockSplitsIntoItsTopAndFourSidesOfOneNormalEach) {
  const Block b = MakeBlock();
  const NormalSplit split = SplitByNormals(b.cloud);
  EXPECT_EQ(split.face, b.top);
  ASSERT_EQ(split.sides.size(), 4u);
  for (const auto& side : split.sides) {
    ASSERT_GE(static_cast<int>(side.size()), kMinSidePoints);
    for (Eigen::Index i : side) EXPECT_TRUE(b.cloud.normals.col(i).isApprox(b.cloud.normals.col(side.front())));
  }
  EXPECT_EQ(split.relabelled, 0);
  EXPECT_EQ(split.dropped, 0);
  EXPECT_TRUE(Splittable(split));
}

TEST(PieceSplit, ASteepNormalOnTheFacesPlaneGoesToTheFaceWithItsNeighboursNormal) {
  Block b = MakeBlock();
  const Eigen::Index bent = b.top[b.top.size() / 2];  // the middle of the top face
  b.cloud.normals.col(bent) = Eigen::Vector3d(1.0, 0.0, 0.2).normalized();
  const NormalSplit split = SplitByNormals(b.cloud);
  EXPECT_EQ(split.relabelled, 1);
  EXPECT_TRUE(std::binary_search(split.face.begin(), split.face.end(), bent));
  EXPECT_TRUE(split.normals.col(bent).isApprox(Eigen::Vector3d::UnitZ()));
}

TEST(PieceSplit, ASideTooSmallToFitThatContinuesNoOtherIsDropped) {
  Block b = MakeBlock();
  // Ten points of the +x wall turned to the diagonal (1, 1, 0): 45 deg in azimuth from the +x
  // and the +y wall, more than the gap that starts a new side on either.
  std::vector<Eigen::Index> turned;
  for (Eigen::Index i = 0; i < b.cloud.size() && turned.size() < 10; ++i) {
    if (b.cloud.normals.col(i).isApprox(Eigen::Vector3d::UnitX())) {
      b.cloud.normals.col(i) = Eigen::Vector3d(1.0, 1.0, 0.0).normalized();
      turned.push_back(i);
    }
  }
  const NormalSplit split = SplitByNormals(b.cloud);
  EXPECT_EQ(split.dropped, 10);
  for (const auto& side : split.sides) {
    for (Eigen::Index i : turned) EXPECT_EQ(std::count(side.begin(), side.end(), i), 0);
  }
}

TEST(PieceSplit, NormalsThatSumToZeroGiveNoPieces) {
  SurfaceCloud c;
  c.points = Eigen::Matrix3Xd::Random(3, 2);
  c.normals.resize(3, 2);
  c.normals << 0, 0, 0, 0, 1, -1;
  const NormalSplit split = SplitByNormals(c);
  EXPECT_TRUE(split.face.empty());
  EXPECT_TRUE(split.sides.empty());
  EXPECT_FALSE(Splittable(split));
}

TEST(PieceSplit, TrainingPointsLeaveTheHeldOutOutAndDropSidesLeftTooSmall) {
  NormalSplit split;
  for (Eigen::Index i = 0; i < 200; ++i) split.face.push_back(i);
  split.sides.emplace_back();
  for (Eigen::Index i = 200; i < 240; ++i) split.sides.back().push_back(i);  // 40, 20 held out
  split.sides.emplace_back();
  for (Eigen::Index i = 240; i < 300; ++i) split.sides.back().push_back(i);  // 60
  std::vector<Eigen::Index> held_out = {3, 7};
  for (Eigen::Index i = 200; i < 220; ++i) held_out.push_back(i);
  const PieceTraining t = TrainingPoints(split, held_out, 300);
  EXPECT_EQ(t.face.size(), 198u);
  EXPECT_EQ(std::count(t.face.begin(), t.face.end(), 3), 0);
  ASSERT_EQ(t.sides.size(), 1u);
  EXPECT_EQ(t.side_of, std::vector<std::size_t>{1});
  EXPECT_EQ(t.sides[0], split.sides[1]);
}

TEST(PieceSplit, EnclosingHoldsEveryPointWithAMargin) {
  TrustedRegion box;
  box.center = Eigen::Vector3d(0.0, 0.0, 0.0);
  box.half_extent = Eigen::Vector3d(0.01, 0.01, 0.01);
  const Eigen::Matrix3Xd points = 0.1 * Eigen::Matrix3Xd::Random(3, 50);
  const TrustedRegion grown = Enclosing(box, points);
  for (Eigen::Index i = 0; i < points.cols(); ++i) {
    const Eigen::Vector3d local = grown.R_base_box.transpose() * (points.col(i) - grown.center);
    EXPECT_TRUE((local.cwiseAbs().array() <= grown.half_extent.array() - 0.005 + 1e-12).all()) << i;
  }
  EXPECT_GE(grown.half_extent.minCoeff(), box.half_extent.minCoeff());
}

TEST(PieceSplit, ConvexToleranceIsThreeNoiseEstimatesAtLeastOneMillimetre) {
  EXPECT_DOUBLE_EQ(ConvexTolerance(0.0), 0.001);
  EXPECT_DOUBLE_EQ(ConvexTolerance(0.002), 0.006);
}

TEST(SplitOutcome, ToStringGivesTheModelFilesWords) {
  EXPECT_STREQ(ToString(SplitOutcome::kOff), "off");
  EXPECT_STREQ(ToString(SplitOutcome::kKept), "kept");
  EXPECT_STREQ(ToString(SplitOutcome::kNoWallSide), "no wall side");
  EXPECT_STREQ(ToString(SplitOutcome::kConcaveCrease), "concave crease");
  EXPECT_STREQ(ToString(SplitOutcome::kValidationPrefersOnePiece), "validation prefers one piece");
}

}  // namespace
}  // namespace glide::internal
