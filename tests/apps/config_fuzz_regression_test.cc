// The config fuzz target's findings and seeds, replayed (tests/support/fuzz_replay.h), and
// the config-file cases it found, as plain tests.

#include <gtest/gtest.h>

#include <fstream>
#include <string>
#include <vector>

#include "apps/cli/cli_common.h"
#include "io/error.h"
#include "tests/support/fuzz_replay.h"

namespace glide {
namespace {

// The same call as fuzz/config_fuzz.cc.
std::vector<std::string> Expand(const std::filesystem::path& config) {
  return cli::ExpandConfigFile({"fit", "cloud.pcd", "--config", config.string(), "--sigma", "0.01"});
}

const test::FuzzTarget kConfig{"config.yaml", [](const auto& p) { (void)Expand(p); }};

TEST(FuzzRegressions, ConfigFindingsAreCleanInputErrors) { test::ExpectFindingsAreInputErrors("config", kConfig); }

TEST(FuzzSeeds, ConfigSeedsExpand) { test::ExpectSeedsRead("config", kConfig); }

TEST(ConfigFile, ExpandsKeysAfterTheCommandLineWhichWins) {
  test::TempDir dir;
  const auto config = dir / "fit.yaml";
  std::ofstream(config) << "sigma: 0.5\n--time_budget: 3\nke: [1, 2]\nquiet: true\nverbose: false\n";
  const std::vector<std::string> expected = {"fit",  "cloud.pcd", "--sigma", "0.01", "--time-budget",
                                             "3",    "--ke",      "1",       "--ke", "2",
                                             "--quiet"};
  EXPECT_EQ(Expand(config), expected);
}

TEST(ConfigFile, ANonScalarKeyIsAnInputError) {
  test::TempDir dir;
  const auto config = dir / "key.yaml";
  std::ofstream(config) << "? [a, b]\n: 1\n";
  EXPECT_THROW(Expand(config), InputError);
}

}  // namespace
}  // namespace glide
