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

}  // namespace
}  // namespace glide
