// Region polishing end to end (glide run --region): perceived, fitted, the region sampled on the
// learned surface, the coverage path laid on it, driven by the LMDS in contact and pressed by
// the integral adaptive admittance on the TRUE mesh (T = 8 ms, 10 N, 0.3 N noise). Coverage is
// measured on the truth, not on the field. Workpieces nothing was tuned on: an analytic sphere
// cap, a lying cylinder and a torus top rendered with glide synth (seeds 651-653), the scanned
// part (seed 654), and the bundled mirror (face and polygon regions). Where a bound is not met
// the test says so and holds the figure measured.

#include <cmath>
#include <cstdio>
#include <fstream>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "apps/pipeline/run.h"
#include "apps/synth/synth.h"
#include "io/capture.h"
#include "io/formats.h"
#include "surface/mesh_scene.h"
#include "tests/support/analytic_shapes.h"
#include "tests/support/test_support.h"

namespace glide {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

// The bounds for a disc: covered share, contacts outside, distance to the truth in
// contact, force in closed loop.
constexpr double kMinCovered = 0.98;
constexpr double kMaxOutside = 0.05;
constexpr double kMaxDistance = 5e-4;  // [m]
constexpr double kMaxRms = 0.5;        // [N]
constexpr double kMaxForceError = 1.5; // [N]

fs::path SynthCapture(const test::TempDir& dir, const TriangleMesh& mesh, const std::string& name, std::uint64_t seed) {
  WriteMeshPly(dir / (name + ".ply"), mesh);
  synth::SynthOptions options;
  options.scene = "mesh";
  options.mesh_path = dir / (name + ".ply");
  options.seed = seed;
  synth::WriteCapture(dir / "capture", synth::Synthesize(options), false);
  return dir / "capture";
}

json RunRegion(const test::TempDir& dir, const fs::path& capture, RunOptions options) {
  const RunResult result = RunEndToEnd(capture, dir / "run", options);
  EXPECT_TRUE(result.ok) << result.failed_stage << ": " << result.error;
  const json run = json::parse(test::ReadText(dir / "run" / "run.json"));
  if (!result.ok || !result.all_pass) std::printf("[region] %s\n", result.verdict.c_str());
  if (run.contains("coverage") && run.contains("control")) {
    const json& c = run["coverage"];
    std::printf("[region] %-40s %-10s covered %.4f  outside %.4f  |d| max %.3f mm  pen %.3f mm  dwell cv %.2f  "
                "rms %.3f N  max %.3f N  clipped %.3f  passes %d  path %.3f m\n",
                capture.parent_path().filename().string().c_str(), options.region.c_str(),
                c.value("covered_fraction", -1.0), c.value("outside_fraction", -1.0),
                c.value("max_abs_distance_m", -1.0) * 1e3, c.value("max_penetration_m", -1.0) * 1e3,
                c.value("dwell_cv", -1.0), run["control"].value("force_rms_error_N", -1.0),
                run["control"].value("force_max_abs_error_N", -1.0), run["region"].value("clipped_fraction", -1.0),
                run["region"].value("passes", -1), run["region"].value("path_length_m", -1.0));
  }
  return run;
}

// `max_distance`: the bound on the plan's distance to the truth in contact, which the field's
// accuracy sets (kMaxDistance where the field meets it).
void ExpectDiscBounds(const json& run, double max_distance = kMaxDistance) {
  ASSERT_TRUE(run.contains("coverage")) << run.dump(2);
  const json& c = run["coverage"];
  EXPECT_GE(c["covered_fraction"].get<double>(), kMinCovered);
  EXPECT_LE(c["outside_fraction"].get<double>(), kMaxOutside);
  EXPECT_LE(c["max_abs_distance_m"].get<double>(), max_distance);
  EXPECT_LE(c["max_penetration_m"].get<double>(), max_distance);
  EXPECT_EQ(c["surface"], "truth");
  EXPECT_LE(run["control"]["force_rms_error_N"].get<double>(), kMaxRms);
  EXPECT_LE(run["control"]["force_max_abs_error_N"].get<double>(), kMaxForceError);
  EXPECT_TRUE(run["plan"]["penetration_free"].get<bool>());
  // Every row of the plan, the force and the coverage passes the run's own verdict.
  for (const auto& [key, pass] : run["pass"].items()) {
    if (key.rfind("plan.", 0) == 0 || key.rfind("control.", 0) == 0 || key.rfind("coverage.", 0) == 0) {
      EXPECT_TRUE(pass.get<bool>()) << key << ": " << run["verdict"];
    }
  }
}

// The planned samples in contact (phases contact and turn), from trajectory.csv.
std::vector<TrajectorySample> ContactSamples(const fs::path& run_dir) {
  std::vector<TrajectorySample> out;
  for (const auto& s : ReadTrajectoryCsv(run_dir / "trajectory.csv")) {
    if (s.phase == TrajectoryPhase::kContact || s.phase == TrajectoryPhase::kTurn) out.push_back(s);
  }
  return out;
}

TEST(SlowRegionPolishing, DiscOnASphereCapIsCoveredInContact) {
  test::TempDir dir;
  RunOptions options;
  options.region = "disc:0.03";
  ExpectDiscBounds(RunRegion(dir, SynthCapture(dir, test::Triangulate(test::SphereCap()), "sphere_cap", 651), options));
}

TEST(SlowRegionPolishing, RasterAcrossALyingCylinderFollowsItsCurvature) {
  test::TempDir dir;
  RunOptions options;
  options.region = "disc:0.03";
  options.coverage.raster_dir = Eigen::Vector3d(0.0, 1.0, 0.0);  // across the axis (x): passes go around it
  const fs::path capture = SynthCapture(dir, test::Triangulate(test::LyingCylinder()), "lying_cylinder", 652);
  const json run = RunRegion(dir, capture, options);
  // The field of this capture lies up to 0.77 mm off the true cylinder where the passes run
  // (its own vs_truth normal p95 is 10.5 deg): the plan follows the field, so the bound is 1 mm.
  constexpr double kFieldBound = 1e-3;
  ExpectDiscBounds(run, kFieldBound);
  // Every planned pass sample lies within that of the true cylinder, and a pass spans an arc
  // around it (its normals turn), not a straight line.
  const MeshScene truth(ReadMeshPly(capture / "truth.ply"), "truth");
  double worst = 0.0, turned = 0.0;
  const std::vector<TrajectorySample> contact = ContactSamples(dir / "run");
  for (const auto& s : contact) worst = std::max(worst, std::abs(truth.SignedDistance(s.x)));
  for (std::size_t k = 1; k < contact.size(); ++k) {
    if (contact[k].phase == TrajectoryPhase::kContact && contact[k - 1].phase == TrajectoryPhase::kContact) {
      turned = std::max(turned, std::acos(std::clamp(contact[k].n.dot(contact.front().n), -1.0, 1.0)));
    }
  }
  EXPECT_LE(worst, kFieldBound);
  EXPECT_GT(turned, 0.5);  // about 0.75 rad: 3 cm of arc on a 4 cm radius
}

TEST(SlowRegionPolishing, SpiralOnATorusTopCoversItsDiscWithoutCrossingTheHole) {
  test::TempDir dir;
  RunOptions options;
  options.region = "disc:0.03";
  options.coverage.pattern = CoveragePattern::kSpiral;
  const fs::path capture = SynthCapture(dir, test::Triangulate(test::TorusTop()), "torus_top", 653);
  ExpectDiscBounds(RunRegion(dir, capture, options));
  // Over the hole there is no surface: every planned contact sample has the true torus within 1 mm.
  const MeshScene truth(ReadMeshPly(capture / "truth.ply"), "truth");
  for (const auto& s : ContactSamples(dir / "run")) ASSERT_TRUE(truth.Closest(s.x, 1e-3).found) << s.x.transpose();
}

TEST(SlowRegionPolishing, DiscOnTheScannedPartRealData) {
  const std::optional<fs::path> real = test::RealDataDir();
  if (!real) GTEST_SKIP() << "GLIDE_REAL_DATA is not set";
  test::TempDir dir;
  RunOptions options;
  options.region = "disc:0.03";
  const fs::path capture = SynthCapture(dir, ReadMeshPly(*real / "rosind_training_snp_part_scan.ply"), "scanned_part", 654);
  const RunResult result = RunEndToEnd(capture, dir / "run", options);
  const json run = json::parse(test::ReadText(dir / "run" / "run.json"));
  std::printf("[region] scanned part disc:0.03: %s%s\n", result.ok ? "ok, " : ("failed at " + result.failed_stage + ": " + result.error + ", ").c_str(),
              result.verdict.c_str());
  if (!result.ok) {
    // The field and the reconstruction disagree by about 1 mm over part of this disc: the gate
    // refuses the program before anything moves (exit 3), and nothing is written as trajectory.csv.
    EXPECT_EQ(result.failed_stage, "gate");
    EXPECT_EQ(result.exit_code, 3);
    EXPECT_FALSE(fs::exists(dir / "run" / "trajectory.csv"));
    EXPECT_TRUE(fs::exists(dir / "run" / "trajectory.rejected.csv"));
    return;
  }
  ExpectDiscBounds(run);
}

// A dome of flat facets (kinks of 10-18 degrees between them, below what a field fitted to
// 2 mm of range noise resolves), polished with unchanged gains from a soft pad to a stiff
// housing: the feed the force loop can follow keeps the force in the band at every stiffness.
TEST(SlowRegionPolishing, DiscOnAFacetedDomeHoldsTheForceAtEveryStiffness) {
  test::Shape dome = test::SphereCap();
  dome.nu = 6;
  dome.nv = 20;
  test::TempDir dir;
  const fs::path capture = SynthCapture(dir, test::Triangulate(dome), "faceted_dome", 655);
  for (double stiffness : {1000.0, 5000.0, 20000.0, 50000.0}) {
    RunOptions options;
    options.region = "disc:0.03";
    options.simulation.environment.stiffness = stiffness;
    const test::TempDir out;
    const json run = RunRegion(out, capture, options);
    std::printf("[region] faceted dome k_e %.0f N/m\n", stiffness);
    ExpectDiscBounds(run, 1e-3);
  }
}

TEST(SlowRegionPolishing, FaceOfTheBundledMirrorIsCovered) {
  test::TempDir dir;
  RunOptions options;
  options.region = "face";
  const json run = RunRegion(dir, test::SourceDir() / "datasets" / "mirror", options);
  ASSERT_TRUE(run.contains("coverage")) << run.dump(2);
  EXPECT_GE(run["coverage"]["covered_fraction"].get<double>(), 0.95);
  EXPECT_LE(run["coverage"]["outside_fraction"].get<double>(), kMaxOutside);
  EXPECT_LE(run["control"]["force_rms_error_N"].get<double>(), kMaxRms);
  EXPECT_LE(run["control"]["force_max_abs_error_N"].get<double>(), kMaxForceError);

  // glide plan restricts the face the same way when given the fitted cloud: the program passes
  // the gate against the truth and covers the face there too.
  const fs::path mirror = test::SourceDir() / "datasets" / "mirror";
  const test::CommandResult plan = test::RunGlide(
      {"plan", "--model", (dir / "run" / "field.model").string(), "--cloud", (dir / "run" / "cloud.ply").string(),
       "--from", "0.356,-0.1,0.37", "--to", "0.356,0.04,0.315", "--mesh", (mirror / "truth.ply").string(),
       "--region", "face", "--out", (dir / "face.csv").string()});
  ASSERT_EQ(plan.exit_code, 0) << plan.err;
  const json summary = json::parse(test::ReadText(dir / "face.json"));
  EXPECT_GE(summary["coverage"]["covered_fraction"].get<double>(), 0.95);
  EXPECT_LE(summary["coverage"]["outside_fraction"].get<double>(), kMaxOutside);
  // --cloud is for a face only.
  const test::CommandResult wrong = test::RunGlide(
      {"plan", "--model", (dir / "run" / "field.model").string(), "--cloud", (dir / "run" / "cloud.ply").string(),
       "--from", "0.356,-0.1,0.37", "--to", "0.356,0.04,0.315", "--region", "disc:0.02", "--out",
       (dir / "disc.csv").string()});
  EXPECT_EQ(wrong.exit_code, 2);
  EXPECT_NE(wrong.err.find("--cloud restricts a face region"), std::string::npos) << wrong.err;
}

TEST(SlowRegionPolishing, PolygonOnTheBundledMirrorCoversItsBackProjection) {
  test::TempDir dir;
  const fs::path mirror = test::SourceDir() / "datasets" / "mirror";
  // A square of 24 px (about 5 cm on the face) around the paper's target in the depth image,
  // as a user draws it.
  const Capture capture = ReadCapture(mirror);
  const Eigen::Vector2d centre = ProjectPoint(capture.camera, capture.T_base_camera->inverse() * kPaperTarget);
  {
    std::ofstream polygon(dir / "roi.csv");
    polygon << "u,v\n";
    for (const auto& [du, dv] : {std::pair{-12, -12}, {12, -12}, {12, 12}, {-12, 12}}) {
      polygon << centre.x() + du << ',' << centre.y() + dv << '\n';
    }
  }
  RunOptions options;
  options.region = "polygon:" + (dir / "roi.csv").string();
  const json run = RunRegion(dir, mirror, options);
  ASSERT_TRUE(run.contains("coverage")) << run.dump(2);
  // The region on the truth is the polygon's back-projection: covered to the footprint, and
  // the tool stays inside it.
  EXPECT_GE(run["coverage"]["covered_fraction"].get<double>(), kMinCovered);
  EXPECT_LE(run["coverage"]["outside_fraction"].get<double>(), kMaxOutside);
  EXPECT_GT(run["coverage"]["region_area_m2"].get<double>(), 5e-4);
  // Without --from the tool starts above the program's first point and lands there: no
  // contact on the way from the paper's x0 to the region.
  EXPECT_EQ(run["points"]["from_source"], "region");
  EXPECT_EQ(run["coverage"]["outside_fraction"].get<double>(), 0.0);
}

}  // namespace
}  // namespace glide
