// The field_model fuzz target's findings and seeds, replayed (tests/support/fuzz_replay.h).

#include <gtest/gtest.h>

#include "surface/field_model.h"
#include "tests/support/fuzz_replay.h"

namespace glide {
namespace {

const test::FuzzTarget kFieldModel{"field.model", [](const auto& p) { (void)ReadFieldModel(p); }};

TEST(FuzzRegressions, FieldModelFindingsAreCleanInputErrors) {
  test::ExpectFindingsAreInputErrors("field_model", kFieldModel);
}

TEST(FuzzSeeds, FieldModelSeedsReadCleanly) { test::ExpectSeedsRead("field_model", kFieldModel); }

}  // namespace
}  // namespace glide
