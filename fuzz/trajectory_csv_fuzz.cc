// Fuzz target: trajectory.csv reader.
#include <cstddef>
#include <cstdint>

#include "fuzz/fuzz_support.h"
#include "io/formats.h"
#include "io/error.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto path = glide::fuzz::WriteInput(data, size, "trajectory.csv");
  GLIDE_FUZZ_EXPECT_GLIDE_ERRORS((void)glide::ReadTrajectoryCsv(path));
  return 0;
}
