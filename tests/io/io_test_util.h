#pragma once
// Small helpers shared by the io tests.

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>

#include "io/error.h"

namespace glide::test {

inline void WriteText(const std::filesystem::path& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  out << text;
}

/// Runs `call`, expects an InputError whose message contains `path` and `fragment`.
template <typename Call>
void ExpectInputError(Call&& call, const std::filesystem::path& path, const std::string& fragment) {
  try {
    call();
    ADD_FAILURE() << "expected InputError mentioning '" << fragment << "' for " << path;
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), ::testing::HasSubstr(path.string()));
    EXPECT_THAT(e.what(), ::testing::HasSubstr(fragment));
  }
}

}  // namespace glide::test
