#pragma once
// Replays what the fuzzers found and started from, through the same reader call as
// fuzz/TARGET_fuzz.cc: fuzz/regressions/TARGET/* (the input of each crash, leak, hang or
// over-allocation libFuzzer found, kept after the fix) must end in an InputError that
// names the file; fuzz/seeds/TARGET/* (hand-made seeds) must read without error.

#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "io/error.h"
#include "tests/support/test_support.h"

namespace glide::test {

struct FuzzTarget {
  std::string file_name;  // the name the fuzz target gives its input (readers go by extension)
  std::function<void(const std::filesystem::path&)> read;
};

inline std::vector<std::filesystem::path> FuzzFiles(const std::string& kind, const std::string& target) {
  const auto folder = SourceDir() / "fuzz" / kind / target;
  std::vector<std::filesystem::path> files;
  if (!std::filesystem::is_directory(folder)) return files;
  for (const auto& entry : std::filesystem::directory_iterator(folder)) {
    if (entry.is_regular_file()) files.push_back(entry.path());
  }
  std::sort(files.begin(), files.end());
  return files;
}

/// Each file of fuzz/regressions/`name` read as `target` throws an InputError naming it.
inline void ExpectFindingsAreInputErrors(const std::string& name, const FuzzTarget& target) {
  TempDir dir;
  for (const auto& finding : FuzzFiles("regressions", name)) {
    const auto input = dir / target.file_name;
    std::filesystem::copy_file(finding, input, std::filesystem::copy_options::overwrite_existing);
    try {
      target.read(input);
      ADD_FAILURE() << name << ": " << finding.filename() << " read without error, expected an InputError";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(input.string()), std::string::npos)
          << name << ": " << finding.filename() << ": the error does not name the file: " << e.what();
    } catch (const std::exception& e) {
      ADD_FAILURE() << name << ": " << finding.filename() << ": not an InputError: " << e.what();
    }
  }
}

/// Each file of fuzz/seeds/`name` read as `target` reads without error.
inline void ExpectSeedsRead(const std::string& name, const FuzzTarget& target) {
  TempDir dir;
  for (const auto& seed : FuzzFiles("seeds", name)) {
    const auto input = dir / target.file_name;
    std::filesystem::copy_file(seed, input, std::filesystem::copy_options::overwrite_existing);
    try {
      target.read(input);
    } catch (const std::exception& e) {
      ADD_FAILURE() << name << ": seed " << seed.filename() << ": " << e.what();
    }
  }
}

}  // namespace glide::test
