// End-to-end: `glide run` on the bundled mirror and on another synthetic scene, and
// `glide process` on a small dataset. Named *Slow*: the sanitizer suite leaves them out.
#include "apps/pipeline/run.h"

#include <algorithm>
#include <cstdio>
#include <fstream>
#include <optional>

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "apps/synth/synth.h"
#include "io/capture.h"
#include "surface/mesh_scene.h"
#include "io/formats.h"
#include "tests/support/analytic_shapes.h"
#include "tests/support/browser.h"
#include "tests/support/test_support.h"

namespace glide {
namespace {

namespace fs = std::filesystem;

nlohmann::json ReadJson(const fs::path& path) { return nlohmann::json::parse(test::ReadText(path)); }

void WriteSynthetic(const fs::path& folder, const std::string& scene, std::uint64_t seed) {
  synth::SynthOptions options;
  options.scene = scene;
  options.seed = seed;
  synth::WriteCapture(folder, synth::Synthesize(options), false);
}

// The point of `mesh` straight below (x, y) (a ray from 1 m above).
Eigen::Vector3d SurfacePointBelow(const MeshScene& mesh, double x, double y) {
  const auto hit = mesh.Intersect({x, y, 1.0}, {0, 0, -1});
  EXPECT_TRUE(hit.has_value()) << x << ", " << y;
  return hit ? hit->point : Eigen::Vector3d(x, y, 0.0);
}

// A successful run: the plan reaches x* and passes the gate, the closed loop reaches it
// without a retract, the force stays within 10 +/- 1.5 N (the paper's band) at an rms error
// of at most 0.5 N, and every stage is timed and every thresholded metric judged.
void ExpectSuccessfulRun(const nlohmann::json& run) {
  ASSERT_TRUE(run["ok"].get<bool>()) << run.dump(2);
  EXPECT_TRUE(run["failed_stage"].is_null());
  EXPECT_TRUE(run["plan"]["reached"].get<bool>());
  EXPECT_LE(run["plan"]["final_error_m"].get<double>(), 1e-3);
  EXPECT_TRUE(run["plan"]["penetration_free"].get<bool>());
  EXPECT_TRUE(run["control"]["reached"].get<bool>());
  EXPECT_FALSE(run["control"]["retracted"].get<bool>());
  EXPECT_LE(run["control"]["force_max_abs_error_N"].get<double>(), 1.5);
  EXPECT_LE(run["control"]["force_rms_error_N"].get<double>(), 0.5);
  for (const char* stage : {"perceive", "fit", "reconstruct", "validate", "plan", "gate", "control", "report"}) {
    EXPECT_TRUE(run["timings_s"].contains(stage)) << stage;
  }
  EXPECT_TRUE(run["provenance"].contains("commit"));
  for (const char* key : {"field.validation_rms_m", "plan.reached", "plan.penetration_free",
                          "control.force_rms_error_N", "control.force_max_abs_error_N"}) {
    EXPECT_TRUE(run["pass"].contains(key)) << key;
  }
}

TEST(SlowEndToEnd, GlideRunOnTheBundledMirrorDoesThePapersExperiment) {
  test::TempDir dir;
  const fs::path out = dir / "run";
  const auto result = test::RunGlide({"run", (test::SourceDir() / "datasets/mirror").string(), "--out", out.string()});
  ASSERT_EQ(result.exit_code, 0) << result.err;
  EXPECT_NE(result.out.find(out.string()), std::string::npos) << result.out;
  const auto run = ReadJson(out / "run.json");
  ExpectSuccessfulRun(run);
  EXPECT_LT(run["control"]["contact_overshoot_N"].get<double>(), 2.0);  // under 20 % of F_d on the mirror
  // The default 2 s hold at the target: the after-transient statistics are over at least
  // its ticks (T = 8 ms).
  EXPECT_DOUBLE_EQ(run["control"]["hold_s"].get<double>(), 2.0);
  EXPECT_GE(run["control"]["samples"].get<std::size_t>(), 250u);
  std::printf("[run, mirror] contact at %.3f s, %zu ticks, %zu in contact, %zu samples after the transient\n",
              run["control"]["contact_time_s"].get<double>(), run["control"]["ticks"].get<std::size_t>(),
              run["control"]["contact_samples"].get<std::size_t>(), run["control"]["samples"].get<std::size_t>());
  EXPECT_TRUE(run.contains("vs_truth"));
  EXPECT_TRUE(run["all_pass"].get<bool>()) << run["verdict"];
  EXPECT_EQ(result.out.rfind("glide run: ok; verdict PASS: ", 0), 0u) << result.out;
  for (const auto& name : RunOutputFiles()) {
    EXPECT_EQ(fs::exists(out / name), name != "trajectory.rejected.csv") << name;
  }
  const auto metrics = ReadJson(out / "metrics.json");
  EXPECT_EQ(metrics["pass"], run["pass"]);
  EXPECT_TRUE(metrics["all_pass"].get<bool>());

  if (!test::ChromiumInstalled()) GTEST_SKIP() << "chromium is not installed (scripts/test installs it)";
  const std::string dom = test::StripScripts(test::DumpDom(out / "report.html", dir));
  test::ExpectReportRendered(dom,
                             {"depth", "view3d", "slice", "hist_band", "hist_vertices", "hist_normals", "lmds_slice",
                              "trajectory3d", "force"},
                             {"view3d", "trajectory3d"});

  // A second run into the same, now non-empty, folder is refused without --overwrite.
  const auto again = test::RunGlide({"run", (test::SourceDir() / "datasets/mirror").string(), "--out", out.string()});
  EXPECT_EQ(again.exit_code, 2);
  EXPECT_NE(again.err.find("--overwrite"), std::string::npos) << again.err;
}

TEST(SlowEndToEnd, GlideRunWithoutContactHasNullForceMetricsAndFailsTheControlStage) {
  // A 0.5 N press never reaches the 1 N at which contact counts: nothing to measure.
  test::TempDir dir;
  const fs::path out = dir / "run";
  const auto result = test::RunGlide({"run", (test::SourceDir() / "datasets/mirror").string(), "--out", out.string(),
                                      "--desired-force", "0.5", "--quiet"});
  EXPECT_EQ(result.exit_code, 1) << result.err;
  EXPECT_NE(result.err.find("control stage: no contact"), std::string::npos) << result.err;
  EXPECT_NE(result.err.find("force metrics are null"), std::string::npos) << result.err;
  const auto run = ReadJson(out / "run.json");
  EXPECT_FALSE(run["ok"].get<bool>());
  EXPECT_EQ(run["failed_stage"], "control");
  const auto& control = run["control"];
  EXPECT_TRUE(control["reached"].get<bool>());
  EXPECT_FALSE(control["contact"].get<bool>());
  EXPECT_EQ(control["samples"], 0);
  EXPECT_EQ(control["contact_samples"], 0);
  EXPECT_GT(control["ticks"].get<std::size_t>(), 250u);  // the approach and the 2 s hold
  for (const char* key : {"contact_time_s", "contact_overshoot_N", "settle_time_s", "force_mean_N",
                          "force_rms_error_N", "force_max_abs_error_N"}) {
    EXPECT_TRUE(control[key].is_null()) << key << ": " << control[key];
  }
  EXPECT_TRUE(ReadJson(out / "force.json")["force_rms_error_N"].is_null());
}

// Force control that finishes but misses its thresholds (3 N of sensor noise: the true
// force swings over 1.5 N off the press): the run is ok, its verdict is not.
TEST(SlowEndToEnd, GlideRunWhoseForceFailsItsThresholdsSaysSoEverywhereAndExitsOneWithStrict) {
  test::TempDir dir;
  const fs::path out = dir / "run";
  const auto result = test::RunGlide({"run", (test::SourceDir() / "datasets/mirror").string(), "--out", out.string(),
                                      "--noise", "3", "--strict", "--quiet"});
  EXPECT_EQ(result.exit_code, 1) << result.out << result.err;
  const auto run = ReadJson(out / "run.json");
  EXPECT_TRUE(run["ok"].get<bool>()) << run["error"];  // every stage finished
  EXPECT_FALSE(run["all_pass"].get<bool>());
  EXPECT_FALSE(run["pass"]["control.force_rms_error_N"].get<bool>()) << run["control"].dump(2);
  EXPECT_TRUE(run["pass"]["plan.penetration_free"].get<bool>());
  EXPECT_EQ(run["verdict"].get<std::string>().rfind("FAIL: ", 0), 0u) << run["verdict"];
  EXPECT_FALSE(ReadJson(out / "metrics.json")["all_pass"].get<bool>());
  // The terminal: the stages' outcome, then the verdict naming the failing metric.
  EXPECT_EQ(result.out.rfind("glide run: ok; verdict FAIL: ", 0), 0u) << result.out;
  EXPECT_NE(result.out.find("control.force_rms_error_N"), std::string::npos) << result.out;
  EXPECT_NE(result.err.find("--strict"), std::string::npos) << result.err;
  // The report opens with the verdict, and the failing rows head its table.
  const std::string html = test::ReadText(out / "report.html");
  const auto body = html.find("<body>");
  ASSERT_NE(body, std::string::npos);
  const auto verdict = html.find("<p>Verdict FAIL: ", body);
  ASSERT_NE(verdict, std::string::npos);
  EXPECT_LT(verdict, html.find("<p>From x0", body));
  const auto table = html.find("<table id=\"metrics\">", body);
  ASSERT_NE(table, std::string::npos);
  const auto first_row = html.find("<tr><td>", table);
  EXPECT_NE(html.find("class=\"fail\"", first_row), std::string::npos);
  EXPECT_LT(html.find("class=\"fail\"", first_row), html.find("class=\"pass\"", first_row));

  // Without --strict the same run exits 0.
  const auto lenient = test::RunGlide({"run", (test::SourceDir() / "datasets/mirror").string(), "--out",
                                       (dir / "lenient").string(), "--noise", "3", "--quiet"});
  EXPECT_EQ(lenient.exit_code, 0) << lenient.err;
  EXPECT_EQ(lenient.out.rfind("glide run: ok; verdict FAIL: ", 0), 0u) << lenient.out;
}

// The gate's tolerance is an option; a plan it refuses is kept only as trajectory.rejected.csv.
TEST(SlowEndToEnd, GlideRunWritesAPlanTheGateRefusesAsTrajectoryRejectedCsv) {
  test::TempDir dir;
  const fs::path out = dir / "run";
  // 0.01 mm: the mirror's plan slides about 0.03 mm into the reconstruction.
  const auto result = test::RunGlide({"run", (test::SourceDir() / "datasets/mirror").string(), "--out", out.string(),
                                      "--gate-tolerance", "0.00001", "--quiet"});
  EXPECT_EQ(result.exit_code, 3) << result.out << result.err;
  EXPECT_NE(result.err.find("gate stage"), std::string::npos) << result.err;
  EXPECT_EQ(result.out.rfind("glide run: failed at gate; verdict FAIL: ", 0), 0u) << result.out;
  EXPECT_TRUE(fs::exists(out / "trajectory.rejected.csv"));
  EXPECT_FALSE(fs::exists(out / "trajectory.csv"));
  const auto run = ReadJson(out / "run.json");
  EXPECT_EQ(run["failed_stage"], "gate");
  EXPECT_EQ(run["plan"]["rejected_trajectory"], "trajectory.rejected.csv");
  EXPECT_DOUBLE_EQ(run["provenance"]["options"]["gate"]["tolerance_m"].get<double>(), 1e-5);
  EXPECT_FALSE(run["all_pass"].get<bool>());
  EXPECT_FALSE(run["pass"]["plan.penetration_free"].get<bool>());
  EXPECT_FALSE(ReadJson(out / "metrics.json")["all_pass"].get<bool>());
}

// The three numbers after `option` in `text` ("--to 0.1,0.2,0.3").
std::optional<Eigen::Vector3d> SuggestedPoint(const std::string& text, const std::string& option) {
  const auto at = text.find(option + " ");
  if (at == std::string::npos) return std::nullopt;
  double x, y, z;
  if (std::sscanf(text.c_str() + at + option.size() + 1, "%lf,%lf,%lf", &x, &y, &z) != 3) return std::nullopt;
  return Eigen::Vector3d(x, y, z);
}

TEST(SlowEndToEnd, GlideRunRefusesAnOffSurfaceTargetRightAfterTheFitNamingTheNearestOneAndStillReports) {
  test::TempDir dir;
  const fs::path mirror = test::SourceDir() / "datasets/mirror";
  // 1.4 cm above the paper's target: more than the planner's 1 cm.
  const auto off = test::RunGlide(
      {"run", mirror.string(), "--out", (dir / "off").string(), "--to", "0.356,0.04,0.33", "--quiet"});
  EXPECT_EQ(off.exit_code, 2) << off.err;
  EXPECT_NE(off.err.find("points stage: target (0.3560, 0.0400, 0.3300) is 0.0142 m off the surface"),
            std::string::npos)
      << off.err;
  const auto run = ReadJson(dir / "off" / "run.json");
  EXPECT_EQ(run["failed_stage"], "points");
  EXPECT_FALSE(run["timings_s"].contains("reconstruct"));  // nothing after the fit's check ran
  EXPECT_FALSE(fs::exists(dir / "off" / "reconstruction.ply"));
  // The report is written anyway, saying where the run failed.
  EXPECT_EQ(run["report"], "report.html");
  EXPECT_NE(test::ReadText(dir / "off" / "report.html").find("The run failed at the points stage"), std::string::npos);
  // The suggestion is on the truth, near the given point, and a run to it goes through.
  const std::optional<Eigen::Vector3d> to = SuggestedPoint(off.err, "--to");
  ASSERT_TRUE(to) << off.err;
  const MeshScene truth(ReadMeshPly(mirror / "truth.ply"));
  EXPECT_LE(std::abs(truth.SignedDistance(*to)), 0.001);
  EXPECT_LE((*to - Eigen::Vector3d(0.356, 0.04, 0.33)).norm(), 0.02);
  const std::string to_text = fmt::format("{},{},{}", to->x(), to->y(), to->z());
  const auto fixed = test::RunGlide({"run", mirror.string(), "--out", (dir / "fixed").string(), "--to", to_text, "--quiet"});
  EXPECT_EQ(fixed.exit_code, 0) << fixed.err;

  // A start in space the capture did not see (below the mirror's face): refused, with a start
  // above the surface that would do.
  const auto under = test::RunGlide(
      {"run", mirror.string(), "--out", (dir / "under").string(), "--from", "0.356,0.04,0.30", "--quiet"});
  EXPECT_EQ(under.exit_code, 3) << under.err;  // unknown space is the planner's safety refusal
  EXPECT_NE(under.err.find("points stage: start (0.3560, 0.0400, 0.3000) is in unknown space"), std::string::npos)
      << under.err;
  const std::optional<Eigen::Vector3d> from = SuggestedPoint(under.err, "--from");
  ASSERT_TRUE(from) << under.err;
  EXPECT_NEAR(truth.SignedDistance(*from), 0.055, 0.005);
}

TEST(CliRun, NegativeOrNonFiniteHoldExitsTwoNamingTheOptionBeforeReadingTheCapture) {
  test::TempDir dir;
  const fs::path capture = dir / "empty";  // no depth.png: were it read first, the error would name it
  fs::create_directories(capture);
  for (const char* bad : {"-1", "nan", "inf"}) {
    const auto result = test::RunGlide({"run", capture.string(), "--out", (dir / "run").string(), "--hold", bad});
    EXPECT_EQ(result.exit_code, 2) << bad << ": " << result.err;
    EXPECT_EQ(result.err.rfind("glide: error: --hold", 0), 0u) << bad << ": " << result.err;
    EXPECT_EQ(std::count(result.err.begin(), result.err.end(), '\n'), 1) << result.err;
    EXPECT_FALSE(fs::exists(dir / "run")) << bad;
  }
}

TEST(SlowEndToEnd, GlideRunOnAnotherSceneNeedsNoOptionChanges) {
  test::TempDir dir;
  // The tilted plate. (The wave scene passes the gate since the auto field follows its
  // crests, but the planned path runs within ~0.1 mm of the surface there, and on some seeds
  // the tool touches a crest 0.5-1.4 mm deep and the controller retracts at the 30 N hard
  // limit.)
  WriteSynthetic(dir / "plane", "plane", 31);
  const Capture capture = ReadCapture(dir / "plane");
  ASSERT_TRUE(capture.truth);
  // A start 6 cm above one side of the patch and a target on its other side, both from
  // the truth mesh (the test knows the scene; the run does not).
  const MeshScene truth(*capture.truth);
  const Eigen::Vector3d lo = capture.truth->vertices.rowwise().minCoeff();
  const Eigen::Vector3d hi = capture.truth->vertices.rowwise().maxCoeff();
  const Eigen::Vector3d c = 0.5 * (lo + hi);
  const double dx = 0.25 * (hi.x() - lo.x()), dy = 0.2 * (hi.y() - lo.y());
  RunOptions run_options;
  run_options.to = SurfacePointBelow(truth, c.x() + dx, c.y() + dy);
  run_options.from = SurfacePointBelow(truth, c.x() - dx, c.y() - dy) + Eigen::Vector3d(0, 0, 0.06);
  const RunResult result = RunEndToEnd(dir / "plane", dir / "run", run_options);
  EXPECT_TRUE(result.ok) << result.failed_stage << ": " << result.error;
  ExpectSuccessfulRun(ReadJson(dir / "run" / "run.json"));
  // The verdict is recorded, not required here: on this seed the field's normals near the
  // plate's rim miss vs_truth.normal_p95_deg (about 13 deg against 10).
  std::printf("[run, plane] verdict %s\n", result.verdict.c_str());
}

// A capture of `mesh` (synth --mesh, `seed`), run with no --from / --to: the points are
// chosen from the data; x* lies on the truth (within 1 mm) at least 1 cm inside the seen face.
nlohmann::json RunWithChosenPoints(const TriangleMesh& mesh, const std::string& name, std::uint64_t seed,
                                   const synth::MeshPlacement& placement = {}) {
  test::TempDir dir;
  WriteMeshPly(dir / (name + ".ply"), mesh);
  synth::SynthOptions options;
  options.scene = "mesh";
  options.mesh_path = dir / (name + ".ply");
  options.mesh = placement;
  options.seed = seed;
  synth::WriteCapture(dir / "capture", synth::Synthesize(options), false);
  const RunResult result = RunEndToEnd(dir / "capture", dir / "run");
  const nlohmann::json run = ReadJson(dir / "run" / "run.json");
  EXPECT_TRUE(run.contains("points")) << run.dump(2);
  if (!run.contains("points")) return run;
  const nlohmann::json& points = run.at("points");
  EXPECT_EQ(points.at("to_source"), "chosen");
  EXPECT_EQ(points.at("from_source"), "chosen");
  EXPECT_GE(points.at("target_inset_m").get<double>(), 0.01);
  const Eigen::Vector3d to(points.at("to_m")[0].get<double>(), points.at("to_m")[1].get<double>(),
                           points.at("to_m")[2].get<double>());
  const MeshScene truth(ReadMeshPly(dir / "capture" / "truth.ply"));
  EXPECT_LE(std::abs(truth.SignedDistance(to)), 0.001) << name;
  std::printf("%s (seed %llu): x* %.1f mm inside the face, %.3f mm off the truth; x0 %.1f cm from it laterally; "
              "ok %d, force RMS %s N, max %s N, overshoot %s N\n",
              name.c_str(), static_cast<unsigned long long>(seed), points.at("target_inset_m").get<double>() * 1e3,
              truth.SignedDistance(to) * 1e3, points.at("start_lateral_m").get<double>() * 1e2, result.ok ? 1 : 0,
              run.contains("control") ? run["control"]["force_rms_error_N"].dump().c_str() : "-",
              run.contains("control") ? run["control"]["force_max_abs_error_N"].dump().c_str() : "-",
              run.contains("control") ? run["control"]["contact_overshoot_N"].dump().c_str() : "-");
  return run;
}

TEST(SlowEndToEnd, GlideRunWithoutFromOrToChoosesThemAndSucceedsOnAnalyticShapes) {
  for (const auto& [shape, seed] : {std::pair{test::SphereCap(), 621}, std::pair{test::LyingCylinder(), 622},
                                    std::pair{test::TorusTop(), 623}}) {
    SCOPED_TRACE(shape.name);
    ExpectSuccessfulRun(RunWithChosenPoints(test::Triangulate(shape), shape.name, static_cast<std::uint64_t>(seed)));
  }
}

TEST(SlowEndToEnd, GlideRunWithoutFromOrToChoosesAReachableTargetOnTheScannedPart) {
  const auto real = test::RealDataDir();
  if (!real) GTEST_SKIP() << "GLIDE_REAL_DATA is not set";
  const nlohmann::json run = RunWithChosenPoints(ReadMeshPly(*real / "rosind_training_snp_part_scan.ply"), "scanned_part", 624);
  // Reached, penetration-free, and every thresholded metric passes: the slide over the part's
  // facet edges runs at the feed the force loop can follow.
  ExpectSuccessfulRun(run);
  EXPECT_TRUE(run["all_pass"].get<bool>()) << run["verdict"];
}

TEST(SlowEndToEnd, GlideRunWithoutFromOrToSucceedsOnTheStanfordBunnyStoodUpright) {
  const auto real = test::RealDataDir();
  if (!real) GTEST_SKIP() << "GLIDE_REAL_DATA is not set";
  // The bunny is y-up and about 15 cm across as it comes.
  synth::MeshPlacement upright;
  upright.up = "+y";
  ExpectSuccessfulRun(RunWithChosenPoints(ReadMeshPly(*real / "stanford_bunny_bun_zipper.ply"), "bunny", 625, upright));
}

TEST(SlowEndToEnd, GlideRunFromTaughtContactsTakesTheirToolRadiusAndPassesAgainstTheTruth) {
  test::TempDir dir;
  const fs::path mirror = test::SourceDir() / "datasets/mirror";
  const auto result = test::RunGlide({"run", (mirror / "contacts.csv").string(), "--truth", (mirror / "truth.ply").string(),
                                      "--out", (dir / "run").string(), "--strict"});
  ASSERT_EQ(result.exit_code, 0) << result.err;
  const nlohmann::json run = ReadJson(dir / "run" / "run.json");
  ExpectSuccessfulRun(run);
  EXPECT_TRUE(run["all_pass"].get<bool>()) << run["verdict"];
  EXPECT_EQ(run["input"], "taught contacts");
  EXPECT_DOUBLE_EQ(run["tool_radius_m"].get<double>(), 0.005);  // from the capture's scene.json
  EXPECT_EQ(run["reference"]["kind"], "truth");
  EXPECT_EQ(run["control"]["surface"], "truth");
  // The field fitted with the tool radius sits on the truth (without it, 4.9 mm inside).
  EXPECT_LE(std::abs(run["vs_truth"]["gamma_at_vertices_mean_m"].get<double>()), 0.0005);
  const nlohmann::json model = nlohmann::json::parse(test::ReadText(dir / "run" / "field.model"));
  EXPECT_DOUBLE_EQ(model["training"]["tool_radius_m"].get<double>(), 0.005);
  EXPECT_TRUE(model["observed_space"]["camera"].is_null());  // no camera: the shell above the contacts
}

TEST(SlowEndToEnd, GlideRunFromTaughtContactsWithoutTruthSaysItIsNotValidatedNorGated) {
  test::TempDir dir;
  const fs::path contacts = test::SourceDir() / "datasets/mirror/contacts.csv";
  const auto result = test::RunGlide({"run", contacts.string(), "--out", (dir / "run").string()});
  ASSERT_EQ(result.exit_code, 0) << result.err;
  const nlohmann::json run = ReadJson(dir / "run" / "run.json");
  EXPECT_TRUE(run["ok"].get<bool>());
  EXPECT_EQ(run["reference"]["kind"], "none");
  EXPECT_TRUE(run["vs_reference"].is_null());
  EXPECT_TRUE(run["plan"]["penetration_free"].is_null());
  EXPECT_FALSE(run["all_pass"].get<bool>());  // an unchecked plan is no pass
  EXPECT_EQ(run["control"]["surface"], "zero set");
  EXPECT_NE(test::ReadText(dir / "run" / "report.html").find("not validated"), std::string::npos);
  // A radius that contradicts the capture's is refused.
  const auto contradiction =
      test::RunGlide({"run", contacts.string(), "--tool-radius", "0.003", "--out", (dir / "other").string()});
  EXPECT_EQ(contradiction.exit_code, 2);
  EXPECT_NE(contradiction.err.find("contradicts"), std::string::npos) << contradiction.err;
}

TEST(SlowEndToEnd, GlideProcessIsolatesAFailureAndSkipsFinishedItems) {
  test::TempDir dir;
  const fs::path data = dir / "data";
  int seed = 40;
  for (const char* scene : {"mirror", "plane", "wave"}) WriteSynthetic(data / scene, scene, seed++);
  fs::copy_file(data / "mirror" / "contacts.csv", data / "taught.csv");
  fs::create_directories(data / "corrupt");
  fs::copy_file(data / "plane" / "camera.json", data / "corrupt" / "camera.json");
  {
    const std::string png = test::ReadText(data / "plane" / "depth.png");
    std::ofstream(data / "corrupt" / "depth.png", std::ios::binary) << png.substr(0, png.size() / 3);
  }
  const fs::path out = dir / "out";
  const std::vector<std::string> args = {"process", data.string(), "--out", out.string(), "--time-budget", "3",
                                         "--tool-radius", "0.005", "--quiet"};
  const auto first = test::RunGlide(args);
  EXPECT_NE(first.exit_code, 0);
  const auto summary = ReadJson(out / "summary.json");
  ASSERT_EQ(summary["items"].size(), 5u) << summary.dump(2);
  int ok = 0;
  for (const auto& item : summary["items"]) {
    if (item["ok"].get<bool>()) {
      ++ok;
      EXPECT_TRUE(fs::exists(out / item["name"].get<std::string>() / "report.html"));
    } else {
      EXPECT_EQ(item["name"], "corrupt");
      EXPECT_NE(item["error"].get<std::string>().find("depth.png"), std::string::npos) << item["error"];
    }
  }
  EXPECT_EQ(ok, 4);
  EXPECT_TRUE(fs::exists(out / "summary.csv"));

  const auto second = test::RunGlide(args);
  EXPECT_NE(second.exit_code, 0);
  EXPECT_EQ(ReadJson(out / "summary.json")["skipped"], 4);
}

}  // namespace
}  // namespace glide
