// Fuzz target: cloud.ply reader.
#include <cstddef>
#include <cstdint>

#include "fuzz/fuzz_support.h"
#include "io/formats.h"
#include "io/error.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto path = glide::fuzz::WriteInput(data, size, "cloud.ply");
  GLIDE_FUZZ_EXPECT_GLIDE_ERRORS((void)glide::ReadCloud(path));
  return 0;
}
