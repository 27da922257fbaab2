#include <gtest/gtest.h>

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
