#include "io/atomic_file.h"

#include <signal.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdlib>
#include <fstream>
#include <thread>
#include <cerrno>
#include <string>
#include <system_error>

#include <fmt/format.h>

#include "io/error.h"

namespace glide {
namespace {

constexpr const char* kTempMarker = ".glide-tmp-";

std::filesystem::path TempNameFor(const std::filesystem::path& target) {
  static std::atomic<unsigned> counter{0};
  const std::filesystem::path folder = target.has_parent_path() ? target.parent_path() : std::filesystem::path(".");
  // Keeps the extension last so writers that choose a format by extension still can.
  return folder / fmt::format(".{}{}{}-{}{}", target.stem().string(), kTempMarker, ::getpid(),
                              counter.fetch_add(1), target.extension().string());
}

void RemoveQuietly(const std::filesystem::path& path) {
  std::error_code ignored;
  std::filesystem::remove(path, ignored);
}

// The pid in ".<stem>.glide-tmp-<pid>-<n><ext>", or -1 if the name is not a glide temporary.
long TemporaryOwner(const std::string& name) {
  const auto at = name.find(kTempMarker);
  if (name.empty() || name.front() != '.' || at == std::string::npos) return -1;
  const char* digits = name.c_str() + at + std::char_traits<char>::length(kTempMarker);
  char* end = nullptr;
  const long pid = std::strtol(digits, &end, 10);
  return (end != digits && *end == '-' && pid > 0) ? pid : -1;
}

bool ProcessAlive(long pid) { return ::kill(static_cast<pid_t>(pid), 0) == 0 || errno == EPERM; }

}  // namespace

void WriteFileAtomically(const std::filesystem::path& path, const std::function<void(std::ostream&)>& write) {
  AtomicOutput output(path);
  {
    std::ofstream stream(output.temp_path(), std::ios::binary | std::ios::trunc);
    if (!stream) throw Error(fmt::format("{}: cannot open for writing", path.string()));
    write(stream);
    stream.flush();
    if (!stream) throw Error(fmt::format("{}: write failed (disk full?)", path.string()));
  }
  output.Commit();
}

AtomicOutput::AtomicOutput(std::filesystem::path target) : target_(std::move(target)), temp_(TempNameFor(target_)) {
  const auto folder = target_.parent_path();
  if (!folder.empty() && !std::filesystem::is_directory(folder)) {
    throw InputError(fmt::format("{}: output folder {} does not exist", target_.string(), folder.string()));
  }
  SweepStaleTemporaries(folder.empty() ? std::filesystem::path(".") : folder);
}

AtomicOutput::~AtomicOutput() {
  if (!committed_) RemoveQuietly(temp_);
}

void AtomicOutput::Commit() {
  TestPausePoint("commit:" + target_.filename().string());
  std::error_code error;
  std::filesystem::rename(temp_, target_, error);
  if (error) {
    RemoveQuietly(temp_);
    throw Error(fmt::format("{}: cannot move the finished file into place: {}", target_.string(), error.message()));
  }
  committed_ = true;
}

int SweepStaleTemporaries(const std::filesystem::path& folder) {
  std::error_code error;
  if (!std::filesystem::is_directory(folder, error)) return 0;
  int removed = 0;
  for (const auto& entry : std::filesystem::directory_iterator(folder, error)) {
    const long owner = TemporaryOwner(entry.path().filename().string());
    if (owner > 0 && !ProcessAlive(owner)) {
      std::error_code ignored;
      if (std::filesystem::remove_all(entry.path(), ignored) > 0) ++removed;
    }
  }
  return removed;
}

void TestPausePoint(const std::string& point) {
  const char* wanted = std::getenv("GLIDE_TEST_PAUSE_AT");
  if (wanted == nullptr || point != wanted) return;
  if (const char* marker = std::getenv("GLIDE_TEST_PAUSE_FILE")) std::ofstream(marker) << ::getpid() << "\n";
  std::this_thread::sleep_for(std::chrono::seconds(60));
}

}  // namespace glide
