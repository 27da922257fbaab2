// Fuzz target: the CLI's --config file (YAML or JSON), expanded into arguments as
// `glide fit CLOUD --config FILE --sigma 0.01` would be (apps/cli/cli_common.h).
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "apps/cli/cli_common.h"
#include "fuzz/fuzz_support.h"
#include "io/error.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto path = glide::fuzz::WriteInput(data, size, "config.yaml");
  const std::vector<std::string> args = {"fit", "cloud.pcd", "--config", path.string(), "--sigma", "0.01"};
  GLIDE_FUZZ_EXPECT_GLIDE_ERRORS((void)glide::cli::ExpandConfigFile(args));
  return 0;
}
