#include "tests/support/test_support.h"

#include <fcntl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <fstream>
#include <random>
#include <sstream>

#include <fmt/format.h>
#include <gtest/gtest.h>

namespace glide::test {

TempDir::TempDir() {
  std::random_device device;
  const auto base = std::filesystem::temp_directory_path();
  for (int attempt = 0; attempt < 100; ++attempt) {
    auto candidate = base / fmt::format("glide-test-{:08x}", device());
    if (std::filesystem::create_directory(candidate)) {
      path_ = candidate;
      return;
    }
  }
  throw std::runtime_error("cannot create a temporary test folder");
}

TempDir::~TempDir() {
  std::error_code ignored;
  std::filesystem::remove_all(path_, ignored);
}

std::filesystem::path SourceDir() { return GLIDE_SOURCE_DIR; }

std::optional<std::filesystem::path> RealDataDir() {
  const char* value = std::getenv("GLIDE_REAL_DATA");
  if (value == nullptr || *value == '\0') return std::nullopt;
  std::filesystem::path path(value);
  if (path.is_relative()) path = SourceDir() / path;
  return path;
}

std::filesystem::path RealDataFile(const std::string& name) {
  const auto folder = RealDataDir();
  if (!folder) return {};
  auto path = *folder / name;
  EXPECT_TRUE(std::filesystem::exists(path)) << "GLIDE_REAL_DATA is set but " << path << " is missing";
  return path;
}

std::string GlideBinary() { return GLIDE_BINARY_PATH; }

CommandResult RunGlide(const std::vector<std::string>& args) {
  // stdout and stderr go to temp files (no pipe deadlock on large output).
  TempDir scratch;
  const auto out_path = scratch / "stdout";
  const auto err_path = scratch / "stderr";
  const pid_t pid = ::fork();
  if (pid == 0) {
    const int out_fd = ::open(out_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    const int err_fd = ::open(err_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    const int null_fd = ::open("/dev/null", O_RDONLY);
    ::dup2(out_fd, 1);
    ::dup2(err_fd, 2);
    ::dup2(null_fd, 0);
    std::vector<char*> argv;
    std::string binary = GLIDE_BINARY_PATH;
    argv.push_back(binary.data());
    std::vector<std::string> copies = args;
    for (auto& a : copies) argv.push_back(a.data());
    argv.push_back(nullptr);
    ::execv(binary.c_str(), argv.data());
    ::_exit(127);
  }
  int status = 0;
  ::waitpid(pid, &status, 0);
  CommandResult result;
  result.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  result.out = ReadText(out_path);
  result.err = ReadText(err_path);
  return result;
}

std::string ReadText(const std::filesystem::path& path) {
  std::ifstream stream(path, std::ios::binary);
  std::stringstream buffer;
  buffer << stream.rdbuf();
  return buffer.str();
}

}  // namespace glide::test
