#pragma once
// glide's readers take file names (they must name the file in their errors), so each fuzz
// input is written to a scratch file in /dev/shm first.

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <string>

namespace glide::fuzz {

/// Writes the input to a per-process scratch file with the given name and returns its path.
std::filesystem::path WriteInput(const std::uint8_t* data, std::size_t size, const std::string& name);

/// A scratch folder (per process), emptied and reused per input.
std::filesystem::path ScratchFolder();

}  // namespace glide::fuzz

/// Runs `body`; glide's own errors are the expected outcome for bad input, anything else
/// (another exception type, a crash, a leak, a sanitizer report) is a finding.
#define GLIDE_FUZZ_EXPECT_GLIDE_ERRORS(body) \
  try {                                      \
    body;                                    \
  } catch (const ::glide::Error&) {          \
  }
