#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "io/formats.h"
#include "tests/control/test_meshes.h"
#include "tests/support/test_support.h"

namespace glide {
namespace {

// A slide over the top of a dome of radius 0.15 m: 0.5 s hold, then 0.1 m at 5 cm/s, the
// path 0.5 mm above the true surface (a planning error the controller must absorb).
std::string DomeTrajectoryCsv(bool with_nan) {
  std::string text = "t,x,y,z,vx,vy,vz,nx,ny,nz,gamma\n";
  const double radius = 0.15;
  for (int i = 0; i <= 250; ++i) {
    const double t = 0.01 * i;
    const double angle = -0.33 + std::max(0.0, t - 0.5) * 0.05 / radius;
    const double nx = std::sin(angle), nz = std::cos(angle);
    const double r = radius + 0.0005;
    const double z = -radius + r * nz;
    text += fmt::format("{},{},{},{},0,0,0,{},{},{},0\n", t, r * nx, 0.0, (with_nan && i == 100) ? "nan" : fmt::format("{}", z),
                        nx, 0.0, nz);
  }
  return text;
}

struct Files {
  test::TempDir dir;
  std::filesystem::path traj = dir / "traj.csv";
  std::filesystem::path bad_traj = dir / "bad.csv";
  std::filesystem::path mesh = dir / "dome.ply";
  std::filesystem::path out = dir / "force.csv";
  Files() {
    std::ofstream(traj) << DomeTrajectoryCsv(false);
    std::ofstream(bad_traj) << DomeTrajectoryCsv(true);
    WriteMeshPly(mesh, control::test::DomeMesh({0.0, 0.0, -0.15}, 0.15, 0.6));
  }
};

TEST(CliControl, ReplaysATrajectoryAndWritesTheForceLogAndReport) {
  Files f;
  const auto result = test::RunGlide({"control", "--traj", f.traj.string(), "--surface", f.mesh.string(), "--out",
                                      f.out.string(), "--quiet"});
  ASSERT_EQ(result.exit_code, 0) << result.err;
  const std::string csv = test::ReadText(f.out);
  EXPECT_EQ(csv.rfind("t,x,y,z,f_measured,f_true,f_desired,status", 0), 0u) << csv.substr(0, 80);
  const auto report = nlohmann::json::parse(test::ReadText(f.dir / "force.json"));
  for (const char* key : {"force_mean_N", "force_rms_error_N", "force_max_abs_error_N", "contact_overshoot_N",
                          "settle_time_s", "controller", "period_s", "stable_bound_ki", "provenance"}) {
    EXPECT_TRUE(report.contains(key)) << key;
  }
  EXPECT_EQ(report["controller"], "iaac");
  EXPECT_DOUBLE_EQ(report["period_s"].get<double>(), 0.008);
  EXPECT_NEAR(report["force_mean_N"].get<double>(), 10.0, 0.3);
  EXPECT_LT(report["force_rms_error_N"].get<double>(), 0.5);
  // The least k_i bound over the stiffness range the damping is scheduled for, above the k_i used.
  EXPECT_GT(report["stable_bound_ki"].get<double>(), 5.0);
  EXPECT_TRUE(std::isfinite(report["stable_bound_ki"].get<double>()));
}

TEST(CliControl, BadInputExitsTwoAndWritesNothing) {
  Files f;
  const std::vector<std::vector<std::string>> cases = {
      {"--ki", "100"},    // above the stability bound
      {"--period", "0"},  // non-positive period
  };
  for (const auto& extra : cases) {
    std::vector<std::string> args = {"control", "--traj", f.traj.string(), "--surface", f.mesh.string(), "--out",
                                     f.out.string()};
    args.insert(args.end(), extra.begin(), extra.end());
    const auto result = test::RunGlide(args);
    EXPECT_EQ(result.exit_code, 2) << extra[0] << " " << extra[1] << ": " << result.err;
    EXPECT_NE(result.err.find("glide: error:"), std::string::npos) << result.err;
    EXPECT_FALSE(std::filesystem::exists(f.out)) << extra[0];
    if (extra[0] == "--ki") {
      EXPECT_NE(result.err.find("cannot hold the stiffness range"), std::string::npos) << result.err;
      EXPECT_NE(result.err.find("needs k_i < "), std::string::npos) << result.err;
    }
  }

  const auto nan = test::RunGlide({"control", "--traj", f.bad_traj.string(), "--surface", f.mesh.string(), "--out",
                                   f.out.string()});
  EXPECT_EQ(nan.exit_code, 2) << nan.err;
  EXPECT_FALSE(std::filesystem::exists(f.out));
  EXPECT_FALSE(std::filesystem::exists(f.dir / "force.json"));
}

// What `glide plan` gives near a workpiece, on the same dome: the reference descends along
// the normal from 1 cm above the surface onto it in `descent_s`, then follows the surface
// (on it: Gamma = 0 for a point tool) at 5 cm/s for `slide_s`. Sampled every 10 ms.
std::string PlanOntoDomeCsv(double descent_s, double slide_s) {
  std::string text = "t,x,y,z,vx,vy,vz,nx,ny,nz,gamma\n";
  const double radius = 0.15, start = -0.2, height = 0.01, speed = 0.05;
  const int samples = static_cast<int>(std::lround((descent_s + slide_s) / 0.01));
  for (int i = 0; i <= samples; ++i) {
    const double t = 0.01 * i;
    const double above = height * std::max(0.0, 1.0 - t / descent_s);
    const double angle = start + std::max(0.0, t - descent_s) * speed / radius;
    const double nx = std::sin(angle), nz = std::cos(angle);
    const double r = radius + above;
    text += fmt::format("{},{},{},{},0,0,0,{},{},{},{}\n", t, r * nx, 0.0, -radius + r * nz, nx, 0.0, nz, above);
  }
  return text;
}

constexpr double kPeriod = 0.008;     // the default --period [s]
constexpr double kDefaultHold = 2.0;  // the default --hold [s]
constexpr double kTransient = 0.5;    // MetricsOptions::transient [s]

TEST(CliControl, HoldsAtThePlansLastPointSoTheMetricsAreOverAtLeastTheHold) {
  Files f;
  const auto plan = f.dir / "plan.csv";
  std::ofstream(plan) << PlanOntoDomeCsv(0.5, 1.0);
  // --unresolved-slope 0: the replay's clock is the trajectory's (the feed the loop can
  // follow would slow the slide and add ticks).
  const auto result = test::RunGlide({"control", "--traj", plan.string(), "--surface", f.mesh.string(), "--out",
                                      f.out.string(), "--unresolved-slope", "0", "--quiet"});
  ASSERT_EQ(result.exit_code, 0) << result.err;
  EXPECT_EQ(result.err.find("null"), std::string::npos) << result.err;
  const auto report = nlohmann::json::parse(test::ReadText(f.dir / "force.json"));
  EXPECT_DOUBLE_EQ(report["hold_s"].get<double>(), kDefaultHold);
  const auto hold_ticks = static_cast<std::size_t>(std::lround(kDefaultHold / kPeriod));
  // 1.5 s of trajectory resampled at 8 ms (188 ticks), then the hold.
  EXPECT_EQ(report["ticks"].get<std::size_t>(), 188u + hold_ticks);
  ASSERT_TRUE(report["contact"].get<bool>());
  EXPECT_GE(report["samples"].get<std::size_t>(), hold_ticks);
  EXPECT_GE(report["contact_samples"].get<std::size_t>(), report["samples"].get<std::size_t>());
  EXPECT_NEAR(report["force_mean_N"].get<double>(), 10.0, 0.3);
  EXPECT_LT(report["force_rms_error_N"].get<double>(), 0.5);
  EXPECT_LT(report["force_max_abs_error_N"].get<double>(), 1.5);
  std::printf("[control, plan onto the dome] contact at %.3f s, %zu ticks, %zu samples after the transient\n",
              report["contact_time_s"].get<double>(), report["ticks"].get<std::size_t>(),
              report["samples"].get<std::size_t>());
}

TEST(CliControl, WithoutAHoldATrajectoryEndingAtFirstContactHasNullMetricsAndSaysSo) {
  Files f;
  const auto plan = f.dir / "plan.csv";
  std::ofstream(plan) << PlanOntoDomeCsv(0.4, 0.1);  // ends 0.1 s after it reaches the surface
  const auto result = test::RunGlide({"control", "--traj", plan.string(), "--surface", f.mesh.string(), "--out",
                                      f.out.string(), "--hold", "0", "--quiet"});
  // A report whose metrics fail exits 0 (docs/cli.md); it says why they are null.
  ASSERT_EQ(result.exit_code, 0) << result.err;
  EXPECT_NE(result.err.find("control: no samples after the transient"), std::string::npos) << result.err;
  EXPECT_NE(result.err.find("force metrics are null"), std::string::npos) << result.err;
  EXPECT_EQ(std::count(result.err.begin(), result.err.end(), '\n'), 1) << result.err;
  const auto report = nlohmann::json::parse(test::ReadText(f.dir / "force.json"));
  EXPECT_DOUBLE_EQ(report["hold_s"].get<double>(), 0.0);
  EXPECT_EQ(report["ticks"].get<std::size_t>(), 63u);  // 0.5 s at 8 ms: today's end at the trajectory's end
  ASSERT_TRUE(report["contact"].get<bool>()) << report.dump(2);
  EXPECT_GT(report["contact_samples"].get<std::size_t>(), 0u);
  EXPECT_EQ(report["samples"], 0);
  for (const char* key : {"force_mean_N", "force_rms_error_N", "force_max_abs_error_N"}) {
    EXPECT_TRUE(report[key].is_null()) << key << ": " << report[key];
  }

  // The same trajectory with the default hold has a steady state to measure.
  const auto held = test::RunGlide(
      {"control", "--traj", plan.string(), "--surface", f.mesh.string(), "--out", f.out.string(), "--quiet"});
  ASSERT_EQ(held.exit_code, 0) << held.err;
  EXPECT_TRUE(held.err.empty()) << held.err;
  const auto held_report = nlohmann::json::parse(test::ReadText(f.dir / "force.json"));
  EXPECT_GE(held_report["samples"].get<std::size_t>(),
            static_cast<std::size_t>((kDefaultHold - kTransient) / kPeriod));
  EXPECT_LT(held_report["force_rms_error_N"].get<double>(), 0.5);
}

// The bundled mirror end to end through the CLI: glide fit, glide plan (the paper's start and
// target), glide control on truth.ply. The plan ends at the target on the surface, about
// half a second after first contact.
TEST(SlowCliControl, AlongTheMirrorsPlanTheMetricsAreOverAtLeastTheHold) {
  const auto mirror = test::SourceDir() / "datasets" / "mirror";
  if (!std::filesystem::exists(mirror / "truth.ply")) GTEST_SKIP() << "datasets/mirror is not there";
  test::TempDir dir;
  const auto model = dir / "mirror.model", plan = dir / "plan.csv", out = dir / "force.csv";
  const auto fit = test::RunGlide({"fit", mirror.string(), "--out", model.string(), "--quiet"});
  ASSERT_EQ(fit.exit_code, 0) << fit.err;
  const auto planned = test::RunGlide({"plan", "--model", model.string(), "--from", "0.356,-0.100,0.37", "--to",
                                       "0.356,0.040,0.315", "--mesh", (mirror / "truth.ply").string(), "--out",
                                       plan.string(), "--quiet"});
  ASSERT_EQ(planned.exit_code, 0) << planned.err;
  const auto control = test::RunGlide({"control", "--traj", plan.string(), "--surface",
                                       (mirror / "truth.ply").string(), "--out", out.string(), "--quiet"});
  ASSERT_EQ(control.exit_code, 0) << control.err;
  const auto report = nlohmann::json::parse(test::ReadText(dir / "force.json"));
  ASSERT_TRUE(report["contact"].get<bool>()) << report.dump(2);
  const auto hold_ticks = static_cast<std::size_t>(std::lround((kDefaultHold - kTransient) / kPeriod));
  EXPECT_GE(report["samples"].get<std::size_t>(), hold_ticks);
  EXPECT_NEAR(report["force_mean_N"].get<double>(), 10.0, 0.3);
  EXPECT_LT(report["force_rms_error_N"].get<double>(), 0.5);
  EXPECT_LT(report["force_max_abs_error_N"].get<double>(), 1.5);
  std::printf("[control, mirror plan] contact at %.3f s, %zu ticks, %zu in contact, %zu samples after the transient\n",
              report["contact_time_s"].get<double>(), report["ticks"].get<std::size_t>(),
              report["contact_samples"].get<std::size_t>(), report["samples"].get<std::size_t>());
}

TEST(CliControl, NegativeOrNonFiniteHoldExitsTwoNamingTheOptionBeforeReadingAnyInput) {
  Files f;
  const auto missing = f.dir / "missing.csv";  // were it read first, the error would name it
  for (const char* bad : {"-1", "-0.001", "nan", "inf"}) {
    const auto result = test::RunGlide({"control", "--traj", missing.string(), "--surface", f.mesh.string(), "--out",
                                        f.out.string(), "--hold", bad});
    EXPECT_EQ(result.exit_code, 2) << bad << ": " << result.err;
    EXPECT_EQ(result.err.rfind("glide: error: --hold", 0), 0u) << bad << ": " << result.err;
    EXPECT_EQ(std::count(result.err.begin(), result.err.end(), '\n'), 1) << result.err;
    EXPECT_EQ(result.err.find("missing.csv"), std::string::npos) << result.err;
    EXPECT_FALSE(std::filesystem::exists(f.out)) << bad;
  }
}

}  // namespace
}  // namespace glide
