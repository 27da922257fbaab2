// The multi-scale field (docs/method.md section 1, "Multi-scale field"): on a block's edge,
// where a face meets a wall at 90 deg, auto adds a fine level near the crease, and that level
// turns the normal closer to the truth there than one level does, without costing the face
// away from the edge. paper and --single-level stay one level.

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "io/error.h"
#include "surface/svr_fit.h"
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
  std::vector<double> face;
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
    }
  }
  std::sort(face.begin(), face.end());
  return {std::sqrt(crease2 / crease), face[static_cast<std::size_t>(0.95 * static_cast<double>(face.size() - 1))]};
}

FitOptions QuickAuto() {
  FitOptions o;
  o.time_budget_s = 3.0;
  o.max_points = 800;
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

}  // namespace
}  // namespace glide
