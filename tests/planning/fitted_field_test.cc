// The planner on a field fitted by surface/'s SVR (not an analytic one): a mirror-like
// spherical cap sampled with noise, the paper's x0 and x*, checked against the exact cap.
// Also the `glide plan` command end to end on that field.

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <memory>
#include <random>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "io/error.h"
#include "io/formats.h"
#include "planning/lmds.h"
#include "planning/penetration_gate.h"
#include "planning/trajectory.h"
#include "surface/field_model.h"
#include "surface/mesh_scene.h"
#include "surface/svr_fit.h"
#include "tests/planning/mesh_fixtures.h"
#include "tests/support/test_support.h"
#include "tests/surface/field_test_shapes.h"

namespace glide {
namespace {

using ::testing::HasSubstr;

// The cap: a sphere of radius 0.4 m whose top, at (0.356, -0.03, 0.318), is over the
// middle of the paper's path; 24 x 30 cm of it, as a depth camera would see a mirror.
constexpr double kCapRadius = 0.4;
const Eigen::Vector3d kCapCentre(0.356, -0.03, 0.318 - kCapRadius);
const Eigen::Vector3d kStart(0.356, -0.100, 0.37);
const Eigen::Vector3d kTarget(0.356, 0.040, 0.315);

double CapHeight(double x, double y) {
  const double dx = x - kCapCentre.x(), dy = y - kCapCentre.y();
  return kCapCentre.z() + std::sqrt(kCapRadius * kCapRadius - dx * dx - dy * dy);
}
double CapDistance(const Eigen::Vector3d& x) { return (x - kCapCentre).norm() - kCapRadius; }

class FittedField : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    std::mt19937 rng(31);
    std::normal_distribution<double> noise(0.0, 0.0005);
    std::vector<Eigen::Vector3d> points, normals;
    for (double x = 0.236; x <= 0.476; x += 0.006) {
      for (double y = -0.18; y <= 0.12; y += 0.006) {
        const Eigen::Vector3d p(x, y, CapHeight(x, y));
        const Eigen::Vector3d n = (p - kCapCentre).normalized();
        points.push_back(p + noise(rng) * n);
        normals.push_back(n);
      }
    }
    const SurfaceCloud cloud = test::CloudFromPoints(points, normals);
    FitOptions options;
    options.sigma = 0.1;
    options.C = 10.0;
    options.epsilon = 0.002;
    options.offsets = {0.01};
    options.max_points = 600;
    fit_ = std::make_unique<FieldFit>(FitDistanceField(cloud, options, "cap"));
    std::printf("[ measured ] cap fit: %ld support vectors in %.2f s, validation RMS %.2f mm\n",
                static_cast<long>(fit_->field.size()), fit_->stats.fit_time_s, fit_->stats.validation.rms_m * 1e3);
    truth_ = std::make_unique<TriangleMesh>(
        test::HeightFieldMesh(CapHeight, 0.236, 0.476, -0.18, 0.12, 161, 201));
  }
  static void TearDownTestSuite() {
    fit_.reset();
    truth_.reset();
  }
  static const DistanceField& field() { return fit_->field; }

  static std::unique_ptr<FieldFit> fit_;
  static std::unique_ptr<TriangleMesh> truth_;
};
std::unique_ptr<FieldFit> FittedField::fit_;
std::unique_ptr<TriangleMesh> FittedField::truth_;

TEST_F(FittedField, PaperRunApproachesContactsSlidesAndStopsOnTheTrueSurface) {
  const Lmds lmds(field(), kTarget);
  const PlannedTrajectory traj = IntegrateTrajectory(lmds, kStart);
  ASSERT_TRUE(traj.reached) << StopReasonName(traj.stop) << " after " << traj.steps;
  EXPECT_LE(traj.final_error_m, 1e-3);
  ASSERT_GE(traj.first_contact, 0);
  double deepest = 0.0, worst_after_contact = 0.0;
  for (std::size_t i = 0; i < traj.samples.size(); ++i) {
    const double d = CapDistance(traj.samples[i].x);  // the true surface, not the field
    deepest = std::min(deepest, d);
    if (static_cast<int>(i) >= traj.first_contact) worst_after_contact = std::max(worst_after_contact, std::abs(d));
  }
  EXPECT_GT(deepest, -1e-3);               // never more than 1 mm into the true surface
  EXPECT_LT(worst_after_contact, 1.5e-3);  // within 1.5 mm of it from contact to the target
  // Approach: the start is 5 cm up; contact happens before the target, then it slides.
  const TrajectorySample& contact = traj.samples[static_cast<std::size_t>(traj.first_contact)];
  EXPECT_LT(contact.x.y(), kTarget.y() - 0.02);
  EXPECT_GT(contact.t, 0.1);
  // The gate against the exact cap's triangulation passes.
  const MeshScene scene(*truth_);
  const GateReport gate = CheckPenetration(scene, traj.samples);
  EXPECT_TRUE(gate.penetration_free) << gate.Describe();
  std::printf("[ measured ] fitted cap, paper x0 -> x*: %d steps (%.3f s), final error %.2e m, contact at %.3f s, "
              "deepest into truth %.3f mm, max |d| after contact %.3f mm, gate min clearance %.3f mm\n",
              traj.steps, traj.duration_s, traj.final_error_m, contact.t, -deepest * 1e3, worst_after_contact * 1e3,
              gate.min_clearance_m * 1e3);
}

TEST_F(FittedField, RandomStartsConvergeAndKeepTheLmdsProperties) {
  std::mt19937 rng(77);
  std::uniform_real_distribution<double> ux(0.28, 0.43), uy(-0.12, 0.06), uh(0.003, 0.06);
  int converged = 0;
  double deepest = 0.0, worst_error = 0.0;
  for (int i = 0; i < 100; ++i) {
    const double tx = ux(rng), ty = uy(rng);
    const Lmds lmds(field(), Eigen::Vector3d(tx, ty, CapHeight(tx, ty)));
    const double sx = ux(rng), sy = uy(rng);
    const Eigen::Vector3d start(sx, sy, CapHeight(sx, sy) + uh(rng));
    // Condition (7) and R at the start and at the (projected) target, on the fitted field.
    for (const Eigen::Vector3d& x : {start, lmds.target()}) {
      const LmdsState s = lmds.Evaluate(x);
      ASSERT_EQ(s.status, LmdsStatus::kOk);
      EXPECT_LT((s.R.transpose() * s.R - Eigen::Matrix3d::Identity()).norm(), 1e-12);
      EXPECT_NEAR(s.R.determinant(), 1.0, 1e-12);
    }
    const LmdsState at_start = lmds.Evaluate(start);
    if (at_start.field.gamma > 0.0) {
      EXPECT_LT(at_start.velocity.dot(at_start.field.normal), 0.0);
    }
    const PlannedTrajectory traj = IntegrateTrajectory(lmds, start);
    EXPECT_TRUE(traj.reached) << "start #" << i << ": " << StopReasonName(traj.stop);
    converged += traj.reached ? 1 : 0;
    worst_error = std::max(worst_error, traj.final_error_m);
    for (const TrajectorySample& s : traj.samples) {
      deepest = std::min(deepest, CapDistance(s.x));
      // In contact (on the level set) the velocity is tangential to the field's surface.
      if (std::abs(s.gamma) < 1e-6) {
        EXPECT_LT(std::abs(s.v.dot(s.n)), 1e-4);
      }
    }
  }
  EXPECT_EQ(converged, 100);
  EXPECT_GT(deepest, -1e-3);
  std::printf("[ measured ] fitted cap, 100 random starts: %d converged, worst final error %.2e m, deepest into "
              "truth %.3f mm\n",
              converged, worst_error, -deepest * 1e3);
}

TEST_F(FittedField, BadInputIsAClearError) {
  try {
    const Lmds lmds(field(), kTarget + Eigen::Vector3d(0, 0, 0.04));
    FAIL() << "a target 4 cm above the surface was accepted";
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("off the surface"));
  }
  const Lmds lmds(field(), kTarget);
  try {
    (void)IntegrateTrajectory(lmds, Eigen::Vector3d(0.356, -0.1, CapHeight(0.356, -0.1) - 0.01));
    FAIL() << "a start 1 cm below the surface was accepted";
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("below the surface"));
  }
  for (const Eigen::Vector3d& outside : {Eigen::Vector3d(0.356, -0.1, 0.6), Eigen::Vector3d(0.9, -0.1, 0.33)}) {
    try {
      (void)IntegrateTrajectory(lmds, outside);
      FAIL() << "a start in unknown space was accepted: " << internal::FormatPoint(outside);
    } catch (const SafetyError& e) {
      EXPECT_THAT(e.what(), HasSubstr("unknown space"));
    }
  }
}

TEST_F(FittedField, PlanCommandWritesTheTrajectoryAndItsMetrics) {
  const test::TempDir dir;
  WriteFieldModel(dir / "cap.model.json", *fit_);
  WriteMeshPly(dir / "truth.ply", *truth_);
  const auto result = test::RunGlide({"plan", "--model", (dir / "cap.model.json").string(), "--from",
                                      "0.356,-0.100,0.37", "--to", "0.356,0.040,0.315", "--mesh",
                                      (dir / "truth.ply").string(), "--out", (dir / "traj.csv").string()});
  ASSERT_EQ(result.exit_code, 0) << result.err;
  const std::vector<TrajectorySample> samples = ReadTrajectoryCsv(dir / "traj.csv");
  EXPECT_GT(samples.size(), 100u);
  EXPECT_EQ(test::ReadText(dir / "traj.csv").substr(0, 31), "t,x,y,z,vx,vy,vz,nx,ny,nz,gamma");
  const nlohmann::json j = nlohmann::json::parse(test::ReadText(dir / "traj.json"));
  EXPECT_TRUE(j.at("reached").get<bool>());
  EXPECT_TRUE(j.at("penetration_free").get<bool>());
  EXPECT_LE(j.at("final_error_m").get<double>(), 1e-3);
  EXPECT_GT(j.at("min_clearance_m").get<double>(), -1e-3);
  EXPECT_EQ(j.at("steps").get<int>() + 1, static_cast<int>(samples.size()));
  EXPECT_NEAR(j.at("duration_s").get<double>(), samples.back().t, 1e-9);
  EXPECT_GT(j.at("path_length_m").get<double>(), (kTarget - kStart).norm() * 0.9);
  EXPECT_TRUE(j.at("provenance").contains("commit"));
  EXPECT_DOUBLE_EQ(j.at("provenance").at("options").at("lmds").at("kappa_m_per_s").get<double>(), 0.2);
}

TEST_F(FittedField, PlanCommandRefusesAPenetratingPlanWithExitThree) {
  // The reference mesh sits 3 mm above the field's surface: the plan slides 3 mm "into" it.
  const test::TempDir dir;
  WriteFieldModel(dir / "cap.model.json", *fit_);
  TriangleMesh raised = *truth_;
  raised.vertices.row(2).array() += 0.003;
  WriteMeshPly(dir / "raised.ply", raised);
  {
    std::ofstream stale(dir / "traj.csv");  // a previous run's output must not survive
    stale << "t,x,y,z,vx,vy,vz,nx,ny,nz,gamma\n";
  }
  const auto result = test::RunGlide({"plan", "--model", (dir / "cap.model.json").string(), "--from",
                                      "0.356,-0.100,0.37", "--to", "0.356,0.040,0.315", "--mesh",
                                      (dir / "raised.ply").string(), "--out", (dir / "traj.csv").string()});
  EXPECT_EQ(result.exit_code, 3) << result.err;
  EXPECT_THAT(result.err, HasSubstr("mm into the mesh at ("));
  EXPECT_FALSE(std::filesystem::exists(dir / "traj.csv"));
  EXPECT_TRUE(std::filesystem::exists(dir / "traj.rejected.csv"));
  const nlohmann::json j = nlohmann::json::parse(test::ReadText(dir / "traj.json"));
  EXPECT_FALSE(j.at("penetration_free").get<bool>());
  EXPECT_LT(j.at("min_clearance_m").get<double>(), -1e-3);
}

TEST_F(FittedField, PlanCommandRefusesBadPointsWithExitTwoAndUnknownSpaceWithExitThreeWritingNothing) {
  const test::TempDir dir;
  WriteFieldModel(dir / "cap.model.json", *fit_);
  const std::string model = (dir / "cap.model.json").string();
  const std::string out = (dir / "traj.csv").string();
  struct Case {
    std::string from, to;
    int exit_code;
    std::string expect;
  };
  for (const Case& c : {Case{"0.356,-0.100,0.37", "0.356,0.040,0.40", 2, "off the surface"},
                        Case{"0.356,-0.100,0.30", "0.356,0.040,0.315", 2, "below the surface"},
                        Case{"0.356,-0.100", "0.356,0.040,0.315", 2, "--from"},
                        Case{"0.356,-0.100,0.70", "0.356,0.040,0.315", 3, "start (0.3560, -0.1000, 0.7000) is in unknown"},
                        Case{"0.356,-0.100,0.37", "0.900,0.040,0.315", 3, "target (0.9000, 0.0400, 0.3150) is in unknown"}}) {
    const auto result =
        test::RunGlide({"plan", "--quiet", "--model", model, "--from", c.from, "--to", c.to, "--out", out});
    EXPECT_EQ(result.exit_code, c.exit_code) << c.expect << ": " << result.err;
    // One line says why (a warning about the missing --mesh may precede it).
    const std::string last = result.err.substr(result.err.rfind('\n', result.err.size() - 2) + 1);
    EXPECT_THAT(last, HasSubstr(c.expect));
    EXPECT_EQ(std::count(last.begin(), last.end(), '\n'), 1) << result.err;
    if (c.exit_code == 3) {
      EXPECT_THAT(last, HasSubstr("refusing to plan"));
    }
    for (const char* name : {"traj.csv", "traj.json", "traj.rejected.csv"}) {
      EXPECT_FALSE(std::filesystem::exists(dir / name)) << c.expect << ": " << name;
    }
  }
  const auto missing = test::RunGlide({"plan", "--model", (dir / "none.json").string(), "--from", "0,0,0.4", "--to",
                                       "0,0,0.3", "--out", out});
  EXPECT_EQ(missing.exit_code, 2) << missing.err;
}

}  // namespace
}  // namespace glide
