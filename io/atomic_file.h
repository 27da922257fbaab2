#pragma once
// Crash-safe output: everything glide writes goes to a temporary beside the target
// (`.<name>.glide-tmp-<pid>-<n>`) and is renamed over it only when complete.

#include <filesystem>
#include <functional>
#include <iosfwd>
#include <string>

namespace glide {

/// Writes `path` by calling `write` on a stream to a temporary, then renames it.
/// If `write` throws or the stream fails, the temporary is removed, the target untouched.
/// @throws Error naming the path when the file cannot be written.
void WriteFileAtomically(const std::filesystem::path& path, const std::function<void(std::ostream&)>& write);

/// For writers that need a file name (OpenCV, PCL): hands out a temporary path beside
/// `target`; Commit() renames it over the target; the destructor removes it if not committed.
class AtomicOutput {
 public:
  explicit AtomicOutput(std::filesystem::path target);
  ~AtomicOutput();
  AtomicOutput(const AtomicOutput&) = delete;
  AtomicOutput& operator=(const AtomicOutput&) = delete;

  [[nodiscard]] const std::filesystem::path& temp_path() const { return temp_; }
  [[nodiscard]] const std::filesystem::path& target() const { return target_; }
  /// Renames the temporary over the target. @throws Error if the temporary is missing.
  void Commit();

 private:
  std::filesystem::path target_;
  std::filesystem::path temp_;
  bool committed_ = false;
};

/// Removes leftover temporaries of killed runs (their process is gone) in `folder`.
/// Returns how many. AtomicOutput sweeps its target's folder on construction.
int SweepStaleTemporaries(const std::filesystem::path& folder);

/// Test hook for kill tests: when the environment variable GLIDE_TEST_PAUSE_AT equals
/// `point`, creates the file named by GLIDE_TEST_PAUSE_FILE (if set) and sleeps for up to
/// 60 s so a test can kill the process at a known point. A no-op otherwise.
/// AtomicOutput::Commit passes "commit:<target file name>".
void TestPausePoint(const std::string& point);

}  // namespace glide
