// The multi-scale field (docs/method.md section 1, "Multi-scale field"): on a block's edge,
// where a face meets a wall at 90 deg, auto adds a fine level near the crease, and that level
// turns the normal closer to the truth there than one level does, without costing the face
// away from the edge. paper and --single-level stay one level. auto's split into pieces turns
// the normal at the edge (FieldPieces below), but keeps one piece at a concave crease.

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "io/error.h"
#include "surface/field_model.h"
#include "surface/svr_fit.h"
#include "tests/support/test_support.h"
#include "tests/surface/field_test_shapes.h"

namespace glide {
namespace {

// The solid {x <= kEdgeX, z <= kTopZ}: a face (z = kTopZ, x <= kEdgeX) and a wall
// (x = kEdgeX, kTopZ - kWallHeight <= z <= kTopZ) that the data see.
constexpr double kEdgeX = 0.06, kTopZ = 0.30, kWallHeight = 0.035;  // [m]

double SignedDistance(const Eigen::Vector3d& p, Eigen::Vector3d* gradient) {
  const double dx = p.x() - kEdgeX, dz = p.z() - kTopZ;
  if (dx > 0.0 && dz > 0.0) {
    const double r = std::hypot(dx, dz);
    *gradient = Eigen::Vector3d(dx / r, 0.0, dz / r);
    return r;
  }
  if (dx > dz) {
    *gradient = Eigen::Vector3d::UnitX();
    return dx;
  }
  *gradient = Eigen::Vector3d::UnitZ();
  return dz;
}

// Face and wall sampled every ~3 mm with 1 mm noise along the normal; exact normals.
SurfaceCloud EdgeCloud(unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> noise(0.0, 0.001);
  std::uniform_real_distribution<double> jitter(-0.001, 0.001);
  std::vector<Eigen::Vector3d> p, n;
  for (double x = -0.09; x <= kEdgeX; x += 0.003) {
    for (double y = -0.08; y <= 0.08; y += 0.003) {
      p.emplace_back(x + jitter(rng), y + jitter(rng), kTopZ + noise(rng));
      n.push_back(Eigen::Vector3d::UnitZ());
    }
  }
  for (double z = kTopZ - kWallHeight; z < kTopZ - 0.0015; z += 0.003) {
    for (double y = -0.08; y <= 0.08; y += 0.003) {
      p.emplace_back(kEdgeX + noise(rng), y + jitter(rng), z + jitter(rng));
      n.push_back(Eigen::Vector3d::UnitX());
    }
  }
  return test::CloudFromPoints(p, n);
}

struct NormalErrors {
  double crease_rms_deg = 0.0;  // probes on face or wall within 1.5 cm of the edge
  double crease_p95_deg = 0.0;  // the same probes' 95th percentile
  double face_p95_deg = 0.0;    // probes on the face at least 3 cm from the edge
};

// Probes on the surface moved by t in [0, 5] mm along its normal (|y| <= 5 cm, away from
// the data's ends), compared with the true distance's gradient at the probe. Outside only:
// inside the block the true distance has a kink on the plane bisecting the edge, which no
// smooth field follows, and the tool works outside.
NormalErrors Measure(const DistanceField& field) {
  std::mt19937 rng(17);
  std::uniform_real_distribution<double> y(-0.05, 0.05), t(0.0, 0.005), along(0.0, 1.0);
  double crease2 = 0.0;
  int crease = 0;
  std::vector<double> face, near;
  for (int k = 0; k < 3000; ++k) {
    Eigen::Vector3d q, n;
    const double s = along(rng);
    if (k % 3 == 0) {  // wall, within 1.5 cm below the edge
      q = Eigen::Vector3d(kEdgeX, y(rng), kTopZ - 0.015 * s);
      n = Eigen::Vector3d::UnitX();
    } else if (k % 3 == 1) {  // face, within 1.5 cm of the edge
      q = Eigen::Vector3d(kEdgeX - 0.015 * s, y(rng), kTopZ);
      n = Eigen::Vector3d::UnitZ();
    } else {  // face, 3 to 8 cm from the edge
      q = Eigen::Vector3d(kEdgeX - 0.03 - 0.05 * s, y(rng), kTopZ);
      n = Eigen::Vector3d::UnitZ();
    }
    const Eigen::Vector3d x = q + t(rng) * n;
    Eigen::Vector3d truth;
    (void)SignedDistance(x, &truth);
    const double angle = std::acos(std::clamp(field.Evaluate(x).normal.dot(truth), -1.0, 1.0)) * 180.0 / std::numbers::pi;
    if (k % 3 == 2) {
      face.push_back(angle);
    } else {
      crease2 += angle * angle;
      ++crease;
      near.push_back(angle);
    }
  }
  std::sort(face.begin(), face.end());
  std::sort(near.begin(), near.end());
  return {std::sqrt(crease2 / crease), near[static_cast<std::size_t>(0.95 * static_cast<double>(near.size() - 1))],
          face[static_cast<std::size_t>(0.95 * static_cast<double>(face.size() - 1))]};
}

// One piece: the multi-scale tests below are about the levels of one field.
FitOptions QuickAuto() {
  FitOptions o;
  o.time_budget_s = 3.0;
  o.max_points = 800;
  o.split_pieces = false;
  return o;
}

TEST(FieldMultiScale, AutoAddsAFineLevelAtACreaseThatTurnsTheNormalThere) {
  const SurfaceCloud cloud = EdgeCloud(3u);
  const FieldFit two = FitDistanceField(cloud, QuickAuto(), "edge");
  FitOptions single_options = QuickAuto();
  single_options.fine_levels = false;
  const FieldFit one = FitDistanceField(cloud, single_options, "edge");
  ASSERT_EQ(one.field.level_count(), 1u);
  ASSERT_EQ(two.field.level_count(), 2u) << "validation kept no fine level at a 90 deg edge";
  ASSERT_EQ(two.fine_params.size(), 1u);
  EXPECT_LT(two.fine_params[0].sigma, two.params.sigma);
  EXPECT_EQ(two.field.levels()[0].sigma, two.params.sigma);
  EXPECT_GT(two.stats.crease_points, 0);

  // The fine level lives near the crease: every support vector within its reach of the edge
  // (the crease band, 1.5 fine sigmas, plus the 1 cm offsets and the samples just beyond the
  // band that pin the level back to 0), not out on the face (which reaches 15 cm from it).
  const FieldLevel& fine = two.field.levels()[1];
  ASSERT_GT(fine.coefficients.size(), 0);
  for (Eigen::Index i = 0; i < fine.support_vectors.cols(); ++i) {
    const Eigen::Vector3d p = fine.support_vectors.col(i);
    EXPECT_LT(std::hypot(p.x() - kEdgeX, p.z() - kTopZ), 2.0 * fine.sigma + 0.015) << i;
  }

  const NormalErrors e1 = Measure(one.field), e2 = Measure(two.field);
  std::printf("[ edge ] one level: sigma %.4f, %ld SV | crease normal RMS %.2f deg, face p95 %.2f deg\n",
              one.params.sigma, static_cast<long>(one.field.size()), e1.crease_rms_deg, e1.face_p95_deg);
  std::printf("[ edge ] two levels: sigma %.4f + %.4f, %ld + %ld SV | crease normal RMS %.2f deg, face p95 %.2f deg\n",
              two.params.sigma, fine.sigma, static_cast<long>(two.field.levels()[0].coefficients.size()),
              static_cast<long>(fine.coefficients.size()), e2.crease_rms_deg, e2.face_p95_deg);
  // Measured on edge seeds 3, 4, 6, 7, 8: 0.64-0.82 of one level's crease RMS, the face p95
  // within -0.8/+0.6 deg of one level's.
  EXPECT_LT(e2.crease_rms_deg, 0.9 * e1.crease_rms_deg);
  EXPECT_LT(e2.face_p95_deg, e1.face_p95_deg + 1.0);
}

TEST(FieldMultiScale, PaperAndSingleLevelAreOneLevelAndFineSigmaNeedsAuto) {
  const SurfaceCloud cloud = EdgeCloud(5u);
  FitOptions paper;
  paper.preset = FieldPreset::kPaper;
  paper.max_points = 300;
  EXPECT_EQ(FitDistanceField(cloud, paper, "edge").field.level_count(), 1u);
  paper.fine_sigma = 0.01;
  EXPECT_THROW((void)FitDistanceField(cloud, paper, "edge"), InputError);
  FitOptions bad = QuickAuto();
  bad.fine_sigma = -0.01;
  EXPECT_THROW((void)FitDistanceField(cloud, bad, "edge"), InputError);
}

// The pieced field (docs/method.md, "Pieced field"): auto splits the edge's cloud into the face
// and the wall, fits each, and the max of the two turns the normal at the crease, where one
// field (even with its fine level) rounds it off.
TEST(FieldPieces, AutoSplitsA90DegreeEdgeAndTheMaxTurnsTheNormalAtTheCrease) {
  const SurfaceCloud cloud = EdgeCloud(3u);
  FitOptions split_options = QuickAuto();
  split_options.split_pieces = true;
  const FieldFit pieced = FitDistanceField(cloud, split_options, "edge");
  const FieldFit one = FitDistanceField(cloud, QuickAuto(), "edge");
  ASSERT_EQ(one.field.piece_count(), 1u);
  ASSERT_EQ(pieced.field.piece_count(), 2u) << ToString(pieced.stats.split_outcome);
  EXPECT_STREQ(ToString(pieced.stats.split_outcome), "kept");
  ASSERT_EQ(pieced.pieces.size(), 3u);  // the one-piece fit it was compared with, the face, the wall
  EXPECT_EQ(pieced.pieces[0].name, "one piece");
  EXPECT_EQ(pieced.pieces[1].name, "face");
  EXPECT_EQ(pieced.pieces[2].name, "side 1");
  // The wall's gate holds the wall and not the face far from the edge.
  const DistanceField& wall = pieced.field.gated_pieces()[0];
  EXPECT_TRUE(wall.InDomain(Eigen::Vector3d(kEdgeX, 0.0, kTopZ - 0.5 * kWallHeight)));
  EXPECT_FALSE(wall.InDomain(Eigen::Vector3d(kEdgeX - 0.08, 0.0, kTopZ)));

  const NormalErrors e1 = Measure(one.field), e2 = Measure(pieced.field);
  std::printf("[ edge ] one piece: crease normal p95 %.2f deg (RMS %.2f), face p95 %.2f deg\n", e1.crease_p95_deg,
              e1.crease_rms_deg, e1.face_p95_deg);
  std::printf("[ edge ] pieces: crease normal p95 %.2f deg (RMS %.2f), face p95 %.2f deg\n", e2.crease_p95_deg,
              e2.crease_rms_deg, e2.face_p95_deg);
  EXPECT_GT(e1.crease_p95_deg, 10.0);  // one field rounds the crease off
  EXPECT_LT(e2.crease_p95_deg, 5.0);
  EXPECT_LT(e2.face_p95_deg, e1.face_p95_deg + 1.0);
  // Distances near the edge, outside the block, against the truth.
  double worst = 0.0;
  for (double y : {-0.03, 0.0, 0.03}) {
    for (double t : {0.0, 0.003, 0.006, 0.01}) {
      for (const Eigen::Vector3d& x : {Eigen::Vector3d(kEdgeX - 0.01, y, kTopZ + t), Eigen::Vector3d(kEdgeX + t, y, kTopZ - 0.01)}) {
        Eigen::Vector3d g;
        worst = std::max(worst, std::abs(pieced.field.Evaluate(x).gamma - SignedDistance(x, &g)));
      }
    }
  }
  EXPECT_LT(worst, 0.002);
}

TEST(FieldPieces, FittedPiecedFieldFastPathGradientAndModelRoundTrip) {
  FitOptions o = QuickAuto();
  o.split_pieces = true;
  const FieldFit fit = FitDistanceField(EdgeCloud(4u), o, "edge");
  ASSERT_EQ(fit.field.piece_count(), 2u) << ToString(fit.stats.split_outcome);
  const DistanceField& field = fit.field;
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> x(-0.02, kEdgeX + 0.02), y(-0.05, 0.05), z(kTopZ - 0.03, kTopZ + 0.03);
  const double bound = 1e-5 * field.sum_abs_coefficients();
  int compared = 0;
  for (int k = 0; k < 300; ++k) {
    const Eigen::Vector3d q(x(rng), y(rng), z(rng));
    const FieldSample fast = field.Evaluate(q), ref = field.EvaluateReference(q);
    EXPECT_LE(std::abs(fast.gamma - ref.gamma), bound) << k;
    // Central differences of the reference, away from where the pieces swap.
    const double face = DistanceField(field.levels(), field.trusted_region()).EvaluateReference(q).gamma;
    const DistanceField& wall = field.gated_pieces()[0];
    if (!wall.InDomain(q) || std::abs(wall.EvaluateReference(q).gamma - face) < 1e-3) continue;
    const double h = 1e-6;
    const Eigen::Vector3d numeric = test::ReferenceGradientByCentralDifferences(field, q, h);
    EXPECT_LE((ref.gradient - numeric).norm(), 1e-5 * std::max(1.0, numeric.norm())) << k;
    ++compared;
  }
  EXPECT_GT(compared, 50);
  test::TempDir dir;
  WriteFieldModel(dir / "edge.model", fit);
  const FieldModel loaded = ReadFieldModel(dir / "edge.model");
  ASSERT_EQ(loaded.field.piece_count(), 2u);
  EXPECT_EQ(loaded.metadata.at("fit").at("split").at("outcome"), "kept");
  for (const Eigen::Vector3d& q : {Eigen::Vector3d(kEdgeX + 0.005, 0.0, kTopZ - 0.01), Eigen::Vector3d(0.0, 0.0, kTopZ + 0.01)}) {
    EXPECT_EQ(loaded.field.Evaluate(q).gamma, field.Evaluate(q).gamma);
    EXPECT_TRUE(loaded.field.Evaluate(q).gradient == field.Evaluate(q).gradient);
  }
}

// A concave crease: the face z = kTopZ (x <= kEdgeX) meets a wall that rises from it (x =
// kEdgeX, normal -x). The body is the union of the pieces' insides, a max would be wrong, and
// auto keeps one piece.
TEST(FieldPieces, AConcaveCreaseKeepsOnePiece) {
  std::mt19937 rng(6);
  std::normal_distribution<double> noise(0.0, 0.001);
  std::uniform_real_distribution<double> jitter(-0.001, 0.001);
  std::vector<Eigen::Vector3d> p, n;
  for (double x = -0.09; x <= kEdgeX - 0.0015; x += 0.003) {
    for (double y = -0.08; y <= 0.08; y += 0.003) {
      p.emplace_back(x + jitter(rng), y + jitter(rng), kTopZ + noise(rng));
      n.push_back(Eigen::Vector3d::UnitZ());
    }
  }
  for (double z = kTopZ + 0.0015; z <= kTopZ + kWallHeight; z += 0.003) {
    for (double y = -0.08; y <= 0.08; y += 0.003) {
      p.emplace_back(kEdgeX + noise(rng), y + jitter(rng), z + jitter(rng));
      n.push_back(-Eigen::Vector3d::UnitX());
    }
  }
  FitOptions o = QuickAuto();
  o.split_pieces = true;
  const FieldFit fit = FitDistanceField(test::CloudFromPoints(p, n), o, "step");
  EXPECT_EQ(fit.field.piece_count(), 1u);
  EXPECT_STREQ(ToString(fit.stats.split_outcome), "concave crease");
}

TEST(FieldPieces, PaperAndSinglePieceAreOnePiece) {
  const SurfaceCloud cloud = EdgeCloud(5u);
  FitOptions paper;
  paper.preset = FieldPreset::kPaper;
  paper.max_points = 300;
  const FieldFit p = FitDistanceField(cloud, paper, "edge");
  EXPECT_EQ(p.field.piece_count(), 1u);
  EXPECT_TRUE(p.pieces.empty());
  const FieldFit single = FitDistanceField(cloud, QuickAuto(), "edge");
  EXPECT_EQ(single.field.piece_count(), 1u);
  EXPECT_STREQ(ToString(single.stats.split_outcome), "off");
}

}  // namespace
}  // namespace glide
