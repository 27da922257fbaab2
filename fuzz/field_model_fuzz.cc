// Fuzz target: the field model file reader (docs/model-format.md).
#include <cstddef>
#include <cstdint>

#include "fuzz/fuzz_support.h"
#include "io/error.h"
#include "surface/field_model.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto path = glide::fuzz::WriteInput(data, size, "field.model");
  GLIDE_FUZZ_EXPECT_GLIDE_ERRORS((void)glide::ReadFieldModel(path));
  return 0;
}
