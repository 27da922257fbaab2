// The non-penetration gate on small meshes: sliding within the tolerance passes, a sample
// pushed through fails at that sample, a segment jumping through a thin part fails even
// though both its samples are outside, and the reported clearance is the true minimum.

#include "planning/penetration_gate.h"

#include <cmath>
#include <random>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "io/error.h"
#include "planning/trajectory.h"
#include "tests/planning/analytic_fields.h"
#include "tests/planning/mesh_fixtures.h"

namespace glide {
namespace {

using ::testing::HasSubstr;

std::vector<TrajectorySample> Path(const std::vector<Eigen::Vector3d>& points) {
  std::vector<TrajectorySample> out;
  for (std::size_t i = 0; i < points.size(); ++i) {
    TrajectorySample s;
    s.t = 1e-3 * static_cast<double>(i);
    s.x = points[i];
    out.push_back(s);
  }
  return out;
}

// A flat sheet z = 0 over [-0.1, 0.1]^2, and a slide along x at height z(i).
MeshScene FlatScene() {
  return MeshScene(test::HeightFieldMesh([](double, double) { return 0.0; }, -0.1, 0.1, -0.1, 0.1, 41, 41));
}

std::vector<Eigen::Vector3d> Slide(int n, const std::function<double(int)>& z) {
  std::vector<Eigen::Vector3d> points;
  for (int i = 0; i < n; ++i) points.emplace_back(-0.08 + 0.16 * i / (n - 1), 0.013, z(i));
  return points;
}

TEST(PenetrationGate, SlidingWithinTheToleranceBandPasses) {
  const MeshScene scene = FlatScene();
  std::mt19937 rng(17);
  std::uniform_real_distribution<double> noise(-0.0005, 0.0005);
  std::vector<double> heights;
  const auto path = Path(Slide(800, [&](int) {
    heights.push_back(noise(rng));
    return heights.back();
  }));
  const GateReport report = CheckPenetration(scene, path);
  EXPECT_TRUE(report.penetration_free) << report.Describe();
  EXPECT_EQ(report.violation, GateViolation::kNone);
  EXPECT_EQ(report.samples, 800);
  // The reported minimum clearance is the true one (the sheet is z = 0).
  const auto lowest = std::min_element(heights.begin(), heights.end());
  EXPECT_NEAR(report.min_clearance_m, *lowest, 1e-6);
  EXPECT_EQ(report.min_clearance_sample, lowest - heights.begin());
  EXPECT_NEAR(report.worst_depth_m, -*lowest, 1e-6);
  EXPECT_NO_THROW(RequirePenetrationFree(report));
  EXPECT_THAT(report.Describe(), HasSubstr("penetration-free"));
}

TEST(PenetrationGate, CatchesOneSamplePushedThroughTheSurface) {
  const MeshScene scene = FlatScene();
  for (double depth : {0.0015, 0.003, 0.02}) {  // inside the band, beyond it, far beyond it
    auto points = Slide(600, [](int) { return 0.0002; });
    points[321].z() -= 0.0002 + depth;
    const GateReport report = CheckPenetration(scene, Path(points));
    EXPECT_FALSE(report.penetration_free) << depth;
    EXPECT_EQ(report.violation, GateViolation::kSampleTooDeep);
    EXPECT_EQ(report.worst_sample, 321);
    EXPECT_NEAR(report.worst_depth_m, depth, 1e-6);
    EXPECT_LT((report.worst_point - points[321]).norm(), 1e-12);
    EXPECT_NEAR(report.min_clearance_m, -depth, 1e-6);
    try {
      RequirePenetrationFree(report, "test trajectory");
      FAIL() << "the gate let a penetrating trajectory through";
    } catch (const SafetyError& e) {
      EXPECT_THAT(e.what(), HasSubstr("sample 321"));
      EXPECT_THAT(e.what(), HasSubstr(fmt::format("{:.3f} mm", depth * 1e3)));
      EXPECT_THAT(e.what(), HasSubstr("test trajectory"));
    }
  }
}

TEST(PenetrationGate, CatchesASegmentJumpingThroughAThinPart) {
  // A plate 0.6 mm thick: both samples are 0.5 mm outside it (one above, one below), so
  // only the segment between them shows the tool went through the part.
  const MeshScene scene(test::BoxMesh(Eigen::Vector3d(-0.02, -0.02, 0.0), Eigen::Vector3d(0.02, 0.02, 0.0006)));
  const std::vector<Eigen::Vector3d> points = {
      {0.0, -0.01, 0.03}, {0.0, -0.005, 0.002}, {0.0, 0.0, 0.0011}, {0.0, 0.0003, -0.0005}, {0.0, 0.001, -0.01}};
  EXPECT_GT(scene.SignedDistance(points[2]), 0.0);
  EXPECT_GT(scene.SignedDistance(points[3]), 0.0);
  const GateReport report = CheckPenetration(scene, Path(points));
  EXPECT_FALSE(report.penetration_free);
  EXPECT_EQ(report.violation, GateViolation::kSegmentPassesThrough);
  EXPECT_EQ(report.worst_sample, 2);
  EXPECT_NEAR(report.worst_point.z(), 0.0003, 1e-5);  // the middle of the plate
  EXPECT_GT(report.min_clearance_m, 0.0);             // no sample is inside
  EXPECT_THROW(RequirePenetrationFree(report), SafetyError);
  EXPECT_THAT(report.Describe(), HasSubstr("from sample 2 to sample 3"));
  // The same path around the plate's edge, never through it, passes.
  const std::vector<Eigen::Vector3d> around = {
      {0.0, -0.01, 0.03}, {0.0, 0.03, 0.01}, {0.0, 0.03, -0.01}, {0.0, 0.001, -0.01}};
  EXPECT_TRUE(CheckPenetration(scene, Path(around)).penetration_free);
}

TEST(PenetrationGate, ChordUnderACurvedSurfaceIsJudgedByItsDepth) {
  // A dome of radius 5 cm: two samples on it 3 cm apart; the chord between them dips
  // 2.3 mm below the surface, deeper than the tolerance. 1 cm apart it dips 0.25 mm: fine.
  const double r = 0.05;
  const auto dome = [r](double x, double y) { return std::sqrt(std::max(r * r - x * x - y * y, 0.0)); };
  const MeshScene scene(test::HeightFieldMesh(dome, -0.03, 0.03, -0.03, 0.03, 121, 121));
  const auto on = [&](double x) { return Eigen::Vector3d(x, 0.0, dome(x, 0.0) + 1e-5); };
  const GateReport deep = CheckPenetration(scene, Path({on(-0.015), on(0.015)}));
  EXPECT_FALSE(deep.penetration_free);
  EXPECT_EQ(deep.violation, GateViolation::kSampleTooDeep);
  EXPECT_NEAR(deep.worst_depth_m, r - std::sqrt(r * r - 0.015 * 0.015), 2e-4);
  const GateReport shallow = CheckPenetration(scene, Path({on(-0.005), on(0.005)}));
  EXPECT_TRUE(shallow.penetration_free) << shallow.Describe();
}

TEST(PenetrationGate, WholeTrajectoryBelowTheSurfaceFails) {
  const MeshScene scene = FlatScene();
  const GateReport report = CheckPenetration(scene, Path(Slide(100, [](int) { return -0.05; })));
  EXPECT_FALSE(report.penetration_free);
  EXPECT_NEAR(report.worst_depth_m, 0.05, 1e-6);
}

TEST(PenetrationGate, FarSamplesCostNoQueries) {
  const MeshScene scene = FlatScene();
  const GateReport report = CheckPenetration(scene, Path(Slide(1000, [](int) { return 0.05; })));
  EXPECT_TRUE(report.penetration_free);
  EXPECT_LT(report.closest_queries, 10);  // one per ~30 cm of clearance used up
  EXPECT_EQ(report.rays, 0);
  EXPECT_GE(report.min_clearance_m, 0.002);  // a lower bound: beyond the band
}

TEST(PenetrationGate, ToolRadiusShiftsTheClearance) {
  const MeshScene scene = FlatScene();
  GateOptions options;
  options.tool_radius = 0.005;
  const GateReport ok = CheckPenetration(scene, Path(Slide(200, [](int) { return 0.0052; })), options);
  EXPECT_TRUE(ok.penetration_free);
  EXPECT_NEAR(ok.min_clearance_m, 0.0002, 1e-6);
  const GateReport bad = CheckPenetration(scene, Path(Slide(200, [](int) { return 0.003; })), options);
  EXPECT_FALSE(bad.penetration_free);
  EXPECT_NEAR(bad.worst_depth_m, 0.002, 1e-6);
}

TEST(PenetrationGate, PlannedTrajectoryOnAWavySheetPassesItsOwnMesh) {
  // The LMDS on the analytic wavy sheet, gated against a 1 mm triangulation of it.
  test::WavyField field;
  const MeshScene scene(test::HeightFieldMesh([&](double x, double y) { return field.Height(x, y); }, -0.12, 0.12,
                                              -0.12, 0.12, 241, 241));
  const Lmds lmds(field, Eigen::Vector3d(0.05, 0.06, field.Height(0.05, 0.06)));
  const PlannedTrajectory traj = IntegrateTrajectory(lmds, Eigen::Vector3d(-0.06, -0.07, 0.36));
  ASSERT_TRUE(traj.reached);
  const GateReport report = CheckPenetration(scene, traj.samples);
  EXPECT_TRUE(report.penetration_free) << report.Describe();
  EXPECT_LT(std::abs(report.min_clearance_m), 1e-4);  // sliding on it, within the triangulation error
  std::printf("[ measured ] wavy LMDS trajectory (%d samples): min clearance %.3e m, %d closest queries, %d rays\n",
              report.samples, report.min_clearance_m, report.closest_queries, report.rays);
}

TEST(PenetrationGate, RejectsBadInput) {
  const MeshScene scene = FlatScene();
  EXPECT_THROW(CheckPenetration(scene, {}), InputError);
  EXPECT_THROW(CheckPenetration(scene, Path({Eigen::Vector3d(NAN, 0, 0)})), InputError);
  GateOptions bad;
  bad.tolerance = 0.0;
  EXPECT_THROW(CheckPenetration(scene, Path({Eigen::Vector3d(0, 0, 0.1)}), bad), InputError);
  bad = GateOptions{};
  bad.search_radius = 1e-4;  // below the tolerance
  EXPECT_THROW(CheckPenetration(scene, Path({Eigen::Vector3d(0, 0, 0.1)}), bad), InputError);
}

}  // namespace
}  // namespace glide
