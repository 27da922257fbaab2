#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "io/formats.h"
#include "tests/support/test_support.h"

namespace glide {
namespace {

namespace fs = std::filesystem;

TEST(Cli, VersionPrintsVersionAndCommit) {
  const auto result = test::RunGlide({"--version"});
  EXPECT_EQ(result.exit_code, 0) << result.err;
  EXPECT_NE(result.out.find("glide 0."), std::string::npos) << result.out;
}

// PCL's libpcl_ml exports its own copy of libsvm 3.11 under libsvm's names; glide compiles
// against libsvm's header and must call libsvm's library, whose svm_model that header lays
// out. The dynamic loader says where each symbol went when a small fit first calls it.
TEST(Cli, GlideCallsTheLibsvmWhoseHeaderItCompilesAgainst) {
  const test::TempDir dir;
  ::setenv("LD_DEBUG", "bindings", 1);
  const auto result = test::RunGlide({"fit", (test::SourceDir() / "datasets/mirror/contacts.csv").string(), "--preset",
                                      "paper", "--max-points", "100", "--out", (dir / "m.model").string(), "-q"});
  ::unsetenv("LD_DEBUG");
  ASSERT_EQ(result.exit_code, 0) << result.err;
  // "binding file <glide> [0] to <library> [0]: normal symbol `svm_train'"
  const std::string binary = test::GlideBinary();
  std::istringstream lines(result.err);
  std::string line, library;
  while (std::getline(lines, line)) {
    if (line.find("symbol `svm_train'") == std::string::npos) continue;
    const auto from = line.find("binding file " + binary + " ");
    const auto to = line.find(" to ");
    if (from == std::string::npos || to == std::string::npos) continue;
    library = line.substr(to + 4, line.find(" [", to + 4) - (to + 4));
  }
  ASSERT_FALSE(library.empty()) << "the loader reported no binding of svm_train for " << binary;
  EXPECT_NE(library.find("libsvm.so"), std::string::npos) << "svm_train comes from " << library;
}

TEST(Cli, UnknownSubcommandIsUsageErrorExit2) {
  const auto result = test::RunGlide({"no-such-command"});
  EXPECT_EQ(result.exit_code, 2);
  EXPECT_NE(result.err.find("glide: error:"), std::string::npos) << result.err;
}

namespace glide {
namespace {

TEST(CliConfig, ConfigFileSetsSubcommandOptionsAndTheCommandLineWins) {
  test::TempDir dir;
  const auto config = dir / "synth.yaml";
  {
    std::ofstream out(config);
    out << "out: " << (dir / "capture").string() << "\nseed: 9\nno_noise: true\n";
  }
  auto result = test::RunGlide({"synth", "plane", "--config", config.string()});
  ASSERT_EQ(result.exit_code, 0) << result.err;
  auto scene = nlohmann::json::parse(test::ReadText(dir / "capture" / "scene.json"));
  EXPECT_EQ(scene["seed"], 9) << scene.dump(2);

  result = test::RunGlide({"synth", "plane", "--config", config.string(), "--seed", "3", "--overwrite"});
  ASSERT_EQ(result.exit_code, 0) << result.err;
  scene = nlohmann::json::parse(test::ReadText(dir / "capture" / "scene.json"));
  EXPECT_EQ(scene["seed"], 3);
}

TEST(CliConfig, BadConfigFileIsExit2NamingTheFile) {
  test::TempDir dir;
  const auto config = dir / "bad.yaml";
  std::ofstream(config) << "- just\n- a list\n";
  auto result = test::RunGlide({"synth", "plane", "--out", (dir / "c").string(), "--config", config.string()});
  EXPECT_EQ(result.exit_code, 2);
  EXPECT_NE(result.err.find("bad.yaml"), std::string::npos) << result.err;
  result = test::RunGlide({"synth", "plane", "--out", (dir / "c").string(), "--config", (dir / "missing.yaml").string()});
  EXPECT_EQ(result.exit_code, 2);
  EXPECT_NE(result.err.find("missing.yaml"), std::string::npos) << result.err;
}

TEST(CliConfig, AYamlListGivesAPointItsThreeComponents) {
  test::TempDir dir;
  const auto config = dir / "plan.yaml";
  std::ofstream(config) << "from: [0.393, 0.123, 0.160]\nto: [0.356, 0.040, 0.315]\nkappa: 0.05\n";
  // The points are taken: the error is about the model file, which does not exist.
  auto result = test::RunGlide({"plan", "--model", (dir / "missing.model").string(), "--out",
                                (dir / "t.csv").string(), "--config", config.string()});
  EXPECT_EQ(result.exit_code, 2) << result.err;
  EXPECT_NE(result.err.find("missing.model"), std::string::npos) << result.err;
  EXPECT_EQ(result.err.find("--from"), std::string::npos) << result.err;

  // Two numbers are not a point: the error names the option and the file that set it.
  std::ofstream(config) << "from: [0.393, 0.123]\nto: [0.356, 0.040, 0.315]\n";
  result = test::RunGlide({"plan", "--model", (dir / "missing.model").string(), "--out", (dir / "t.csv").string(),
                           "--config", config.string()});
  EXPECT_EQ(result.exit_code, 2) << result.err;
  EXPECT_NE(result.err.find("--from"), std::string::npos) << result.err;
  EXPECT_NE(result.err.find("plan.yaml"), std::string::npos) << result.err;
  EXPECT_EQ(result.err.find("missing.model"), std::string::npos) << result.err;
}

TEST(CliConfig, AListStillRepeatsARepeatableOption) {
  test::TempDir dir;
  const auto config = dir / "fit.yaml";
  std::ofstream(config) << "offset: [0.01, -0.02]\n";
  const auto result = test::RunGlide({"fit", (dir / "missing.ply").string(), "--out", (dir / "m.model").string(),
                                      "--config", config.string()});
  EXPECT_EQ(result.exit_code, 2) << result.err;
  EXPECT_NE(result.err.find("--offset -0.02"), std::string::npos) << result.err;  // the second value, on its own
  EXPECT_NE(result.err.find("fit.yaml"), std::string::npos) << result.err;
}

TEST(CliConfig, AMisspeltKeyIsExit2NamingTheFileAndTheKey) {
  test::TempDir dir;
  const auto config = dir / "fit.yaml";
  std::ofstream(config) << "sigma: 0.02\nsigmaa: 0.01\n";
  const auto result = test::RunGlide({"fit", (dir / "missing.ply").string(), "--out", (dir / "m.model").string(),
                                      "--config", config.string()});
  EXPECT_EQ(result.exit_code, 2) << result.err;
  EXPECT_NE(result.err.find("fit.yaml"), std::string::npos) << result.err;
  EXPECT_NE(result.err.find("line 2"), std::string::npos) << result.err;
  EXPECT_NE(result.err.find("'sigmaa'"), std::string::npos) << result.err;
  EXPECT_EQ(result.err.find("missing.ply"), std::string::npos) << result.err;
}

}  // namespace
}  // namespace glide

// The tool radius is part of the data: taught contacts are fitted with the radius of the tool
// that taught them (scene.json), the model records it, glide plan follows that tool's level
// set and records it beside the trajectory, and glide control replays with it. Given again,
// it must agree.
TEST(CliToolRadius, PlanAndControlTakeTheRadiusTheContactsWereTaughtWith) {
  const test::TempDir dir;
  const fs::path mirror = test::SourceDir() / "datasets" / "mirror";
  const auto fit = test::RunGlide(
      {"fit", (mirror / "contacts.csv").string(), "--max-points", "400", "--out", (dir / "m.model").string(), "-q"});
  ASSERT_EQ(fit.exit_code, 0) << fit.err;
  const nlohmann::json model = nlohmann::json::parse(test::ReadText(dir / "m.model"));
  ASSERT_DOUBLE_EQ(model["training"]["tool_radius_m"].get<double>(), 0.005);
  // Fitted with the tool radius, the field sits on the truth (with radius 0, 4.9 mm inside).
  const auto report = test::RunGlide({"report", "--model", (dir / "m.model").string(), "--cloud",
                                      (mirror / "contacts.csv").string(), "--truth", (mirror / "truth.ply").string(),
                                      "--out", (dir / "report").string(), "-q"});
  ASSERT_EQ(report.exit_code, 0) << report.err;
  const nlohmann::json metrics = nlohmann::json::parse(test::ReadText(dir / "report" / "metrics.json"));
  EXPECT_LE(std::abs(metrics["vs_truth"]["gamma_at_vertices_mean_m"].get<double>()), 0.0005);
  // Given, it must agree with scene.json.
  const auto fit_other = test::RunGlide({"fit", (mirror / "contacts.csv").string(), "--tool-radius", "0.004", "--out",
                                         (dir / "n.model").string(), "-q"});
  EXPECT_EQ(fit_other.exit_code, 2);
  EXPECT_NE(fit_other.err.find("--tool-radius 0.004 m contradicts"), std::string::npos) << fit_other.err;
  EXPECT_FALSE(fs::exists(dir / "n.model"));

  const std::vector<std::string> plan = {"plan",   "--model", (dir / "m.model").string(), "--from", "0.356,-0.1,0.37",
                                         "--to",   "0.356,0.04,0.315", "--mesh", (mirror / "truth.ply").string(), "-q"};
  auto with = [](std::vector<std::string> args, std::initializer_list<std::string> more) {
    args.insert(args.end(), more);
    return args;
  };
  const auto planned = test::RunGlide(with(plan, {"--out", (dir / "p.csv").string()}));
  ASSERT_EQ(planned.exit_code, 0) << planned.err;
  const nlohmann::json summary = nlohmann::json::parse(test::ReadText(dir / "p.json"));
  EXPECT_DOUBLE_EQ(summary["tool_radius_m"].get<double>(), 0.005);
  const std::vector<TrajectorySample> samples = ReadTrajectoryCsv(dir / "p.csv");
  ASSERT_FALSE(samples.empty());
  EXPECT_NEAR(samples.back().gamma, 0.005, 1e-4);  // the tool's centre ends on Gamma = r

  const auto contradicted = test::RunGlide(with(plan, {"--out", (dir / "q.csv").string(), "--tool-radius", "0.003"}));
  EXPECT_EQ(contradicted.exit_code, 2);
  EXPECT_NE(contradicted.err.find("--tool-radius 0.003 m contradicts"), std::string::npos) << contradicted.err;
  EXPECT_NE(contradicted.err.find("m.model's training.tool_radius_m = 0.005"), std::string::npos) << contradicted.err;
  EXPECT_FALSE(fs::exists(dir / "q.csv"));
  EXPECT_EQ(test::RunGlide(with(plan, {"--out", (dir / "r.csv").string(), "--tool-radius", "0.005"})).exit_code, 0);

  const std::vector<std::string> control = {"control", "--traj", (dir / "p.csv").string(), "--surface",
                                            (mirror / "truth.ply").string(), "-q"};
  const auto replayed = test::RunGlide(with(control, {"--out", (dir / "f.csv").string()}));
  ASSERT_EQ(replayed.exit_code, 0) << replayed.err;
  const nlohmann::json force = nlohmann::json::parse(test::ReadText(dir / "f.json"));
  EXPECT_DOUBLE_EQ(force["provenance"]["options"]["tool_radius"].get<double>(), 0.005);
  EXPECT_TRUE(force["contact"].get<bool>());
  EXPECT_NEAR(force["force_mean_N"].get<double>(), 10.0, 0.3);
  const auto other = test::RunGlide(with(control, {"--out", (dir / "g.csv").string(), "--tool-radius", "0.002"}));
  EXPECT_EQ(other.exit_code, 2);
  EXPECT_NE(other.err.find("contradicts the plan's tool_radius_m = 0.005"), std::string::npos) << other.err;
  EXPECT_FALSE(fs::exists(dir / "g.csv"));
}

}  // namespace
}  // namespace glide
