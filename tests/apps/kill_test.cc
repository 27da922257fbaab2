// Killing `glide fit` and `glide process` midway (at a deterministic point: the test pause
// before an output is renamed into place) leaves nothing under the output names, and a
// rerun completes and sweeps the dead run's temporaries. The fits are one piece (--one-piece):
// what is fitted does not matter here, and under ASan a split fit would double the wait.
#include <signal.h>
#include <fcntl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "tests/support/test_support.h"

namespace glide {
namespace {

namespace fs = std::filesystem;

// Starts glide with GLIDE_TEST_PAUSE_AT=`pause_at`, waits until it pauses there, then sends
// `signal`. Returns false if it never paused.
bool RunAndKillAt(const std::vector<std::string>& args, const std::string& pause_at, int signal,
                  const fs::path& marker) {
  const pid_t pid = ::fork();
  if (pid == 0) {
    ::setenv("GLIDE_TEST_PAUSE_AT", pause_at.c_str(), 1);
    ::setenv("GLIDE_TEST_PAUSE_FILE", marker.c_str(), 1);
    std::vector<std::string> copies = args;
    std::string binary = test::GlideBinary();
    std::vector<char*> argv = {binary.data()};
    for (auto& a : copies) argv.push_back(a.data());
    argv.push_back(nullptr);
    const int null_fd = ::open("/dev/null", O_WRONLY);
    ::dup2(null_fd, 1);
    ::dup2(null_fd, 2);
    ::execv(binary.c_str(), argv.data());
    ::_exit(127);
  }
  bool paused = false;
  for (int i = 0; i < 1200 && !paused; ++i) {  // up to 120 s (a loaded 2-core machine)
    paused = fs::exists(marker);
    if (!paused) std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  ::kill(pid, paused ? signal : SIGKILL);
  int status = 0;
  ::waitpid(pid, &status, 0);
  return paused && WIFSIGNALED(status);
}

int CountTemporaries(const fs::path& folder) {
  int n = 0;
  for (const auto& entry : fs::recursive_directory_iterator(folder)) {
    if (entry.path().filename().string().find(".glide-tmp-") != std::string::npos) ++n;
  }
  return n;
}

TEST(KillMidway, FitKilledBeforeTheModelIsInPlaceLeavesNoModelAndARerunCompletes) {
  test::TempDir dir;
  const fs::path model = dir / "mirror.model";
  const std::vector<std::string> args = {"fit", (test::SourceDir() / "datasets/mirror").string(), "--out",
                                         model.string(), "--time-budget", "1", "--one-piece", "--quiet"};
  ASSERT_TRUE(RunAndKillAt(args, "commit:mirror.model", SIGKILL, dir / "paused"));
  EXPECT_FALSE(fs::exists(model));
  EXPECT_EQ(CountTemporaries(dir.path()), 1);  // the dead run's, not yet swept

  const auto rerun = test::RunGlide(args);
  ASSERT_EQ(rerun.exit_code, 0) << rerun.err;
  EXPECT_TRUE(fs::exists(model));
  EXPECT_EQ(CountTemporaries(dir.path()), 0);
}

TEST(KillMidway, ProcessTerminatedMidItemLeavesNoFinishedMarkerOrSummaryAndARerunCompletes) {
  test::TempDir dir;
  fs::create_directories(dir / "data");
  fs::copy(test::SourceDir() / "datasets/mirror", dir / "data" / "mirror");
  const fs::path out = dir / "out";
  const std::vector<std::string> args = {"process", (dir / "data").string(), "--out", out.string(),
                                         "--time-budget", "1", "--one-piece", "--jobs", "1", "--quiet"};
  ASSERT_TRUE(RunAndKillAt(args, "commit:item.json", SIGTERM, dir / "paused"));
  EXPECT_FALSE(fs::exists(out / "mirror"));  // the item's outputs were still in its staging folder
  EXPECT_FALSE(fs::exists(out / "summary.json"));
  EXPECT_FALSE(fs::exists(out / "summary.csv"));

  const auto rerun = test::RunGlide(args);
  ASSERT_EQ(rerun.exit_code, 0) << rerun.err;
  EXPECT_TRUE(fs::exists(out / "mirror" / "item.json"));
  EXPECT_TRUE(fs::exists(out / "summary.json"));
  EXPECT_EQ(CountTemporaries(out), 0);
}

}  // namespace
}  // namespace glide
