#include "io/atomic_file.h"

#include <unistd.h>

#include <atomic>
#include <fstream>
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
}

AtomicOutput::~AtomicOutput() {
  if (!committed_) RemoveQuietly(temp_);
}

void AtomicOutput::Commit() {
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
    const std::string name = entry.path().filename().string();
    if (name.size() > 1 && name.front() == '.' && name.find(kTempMarker) != std::string::npos) {
      std::error_code ignored;
      if (std::filesystem::remove_all(entry.path(), ignored) > 0) ++removed;
    }
  }
  return removed;
}

}  // namespace glide
