#include <cmath>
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
  EXPECT_NEAR(report["stable_bound_ki"].get<double>(), 42.0, 1e-6);  // Routh: 320 * 5250 / (8 * 5000)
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
      EXPECT_NE(result.err.find("k_i < 42"), std::string::npos) << result.err;
    }
  }

  const auto nan = test::RunGlide({"control", "--traj", f.bad_traj.string(), "--surface", f.mesh.string(), "--out",
                                   f.out.string()});
  EXPECT_EQ(nan.exit_code, 2) << nan.err;
  EXPECT_FALSE(std::filesystem::exists(f.out));
  EXPECT_FALSE(std::filesystem::exists(f.dir / "force.json"));
}

}  // namespace
}  // namespace glide
