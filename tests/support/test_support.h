#pragma once
// Test helpers: scratch folders, the real-data folder (GLIDE_REAL_DATA), running `glide`.

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace glide::test {

/// A fresh, empty folder under the system temp dir, removed when the object dies.
class TempDir {
 public:
  TempDir();
  ~TempDir();
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  [[nodiscard]] const std::filesystem::path& path() const { return path_; }
  [[nodiscard]] std::filesystem::path operator/(const std::string& name) const { return path_ / name; }

 private:
  std::filesystem::path path_;
};

/// The project's source root (for datasets/).
std::filesystem::path SourceDir();

/// The folder named by GLIDE_REAL_DATA (relative paths resolve against the source root),
/// or nullopt when unset. Use GLIDE_REQUIRE_REAL_DATA in a test to skip by name.
std::optional<std::filesystem::path> RealDataDir();

/// A file in the real-data folder; fails the test if GLIDE_REAL_DATA is set but the file is missing.
std::filesystem::path RealDataFile(const std::string& name);

struct CommandResult {
  int exit_code = -1;
  std::string out;  // stdout
  std::string err;  // stderr
};

/// Path of the built `glide` binary.
std::string GlideBinary();

/// Runs the built `glide` binary with `args` (no shell), capturing stdout and stderr.
CommandResult RunGlide(const std::vector<std::string>& args);

/// Reads a whole file as text.
std::string ReadText(const std::filesystem::path& path);

}  // namespace glide::test

/// Skips the current test, by name, when GLIDE_REAL_DATA is not set.
#define GLIDE_REQUIRE_REAL_DATA()                                                       \
  do {                                                                                  \
    if (!::glide::test::RealDataDir()) GTEST_SKIP() << "GLIDE_REAL_DATA is not set"; \
  } while (0)
