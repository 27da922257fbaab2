#include <fstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "tests/support/test_support.h"

namespace glide {
namespace {

TEST(Cli, VersionPrintsVersionAndCommit) {
  const auto result = test::RunGlide({"--version"});
  EXPECT_EQ(result.exit_code, 0) << result.err;
  EXPECT_NE(result.out.find("glide 0."), std::string::npos) << result.out;
}

TEST(Cli, UnknownSubcommandIsUsageErrorExit2) {
  const auto result = test::RunGlide({"no-such-command"});
  EXPECT_EQ(result.exit_code, 2);
  EXPECT_NE(result.err.find("glide: error:"), std::string::npos) << result.err;
}

}  // namespace
}  // namespace glide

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
