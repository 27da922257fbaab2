// Every subcommand checks its options before it reads anything: a bad value is one line
// naming the option, exit 2, within milliseconds. Each case points at an input that does
// not exist, so an error about the input (rather than the option) would show it was read
// first. The time allowed is 100 ms of CPU beyond what the binary takes to start and print
// its version: loading its ~200 shared libraries alone costs ~250 ms, and CPU time (not
// the wall clock) keeps the check meaningful on a machine busy with other work.
#include <sys/resource.h>

#include <algorithm>
#include <chrono>
#include <fstream>
#include <string>
#include <utility>
#include <vector>

#include <gtest/gtest.h>

#include "tests/support/test_support.h"

namespace glide {
namespace {

namespace fs = std::filesystem;

struct BadOption {
  std::vector<std::string> args;
  std::string option;  // the error must start with it, after "glide: error: "
};

struct Cost {
  double cpu_ms = 0.0;   // user + system time of the child
  double wall_ms = 0.0;
};

double ChildrenCpuMs() {
  rusage usage{};
  getrusage(RUSAGE_CHILDREN, &usage);
  const auto ms = [](const timeval& t) { return t.tv_sec * 1e3 + t.tv_usec * 1e-3; };
  return ms(usage.ru_utime) + ms(usage.ru_stime);
}

Cost Measure(const std::vector<std::string>& args, test::CommandResult* result = nullptr) {
  const double cpu = ChildrenCpuMs();
  const auto start = std::chrono::steady_clock::now();
  test::CommandResult r = test::RunGlide(args);
  Cost cost;
  cost.wall_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  cost.cpu_ms = ChildrenCpuMs() - cpu;
  if (result != nullptr) *result = std::move(r);
  return cost;
}

// Runs `glide args`, expecting the bad option's error: exit 2, within 100 ms of CPU beyond
// a `glide --version` run just after it (starting the binary, no work), one line naming
// the option and not the missing input. Up to three tries: other processes' load also
// costs the child CPU (caches), by tens of ms either way; reading and perceiving an input
// would cost seconds.
void ExpectOptionRefusedFirst(const BadOption& bad, const fs::path& missing) {
  std::string line;
  for (const auto& a : bad.args) line += " " + a;
  test::CommandResult result;
  Cost cost = Measure(bad.args, &result);
  double startup = Measure({"--version"}).cpu_ms;
  for (int retry = 0; retry < 2 && cost.cpu_ms - startup >= 100.0; ++retry) {
    cost = Measure(bad.args);
    startup = Measure({"--version"}).cpu_ms;
  }
  EXPECT_EQ(result.exit_code, 2) << line << "\n" << result.err;
  EXPECT_LT(cost.cpu_ms - startup, 100.0) << line << ": " << cost.cpu_ms << " ms of CPU, the binary starts in "
                                          << startup << " ms";
  EXPECT_NE(result.err.find("glide: error: "), std::string::npos) << line << "\n" << result.err;
  EXPECT_NE(result.err.find(bad.option), std::string::npos) << line << "\n" << result.err;
  EXPECT_EQ(result.err.find(missing.filename().string()), std::string::npos) << line << "\n" << result.err;
  EXPECT_EQ(std::count(result.err.begin(), result.err.end(), '\n'), 1) << line << "\n" << result.err;
  std::printf("[bad option] %-64s CPU %6.1f ms (start-up %5.1f ms), wall %6.1f ms\n", line.substr(0, 64).c_str(),
              cost.cpu_ms, startup, cost.wall_ms);
}

class CliBadOption : public ::testing::Test {
 protected:
  test::TempDir dir;
  fs::path missing = dir / "no-such-input";  // never created
  std::string Missing(const std::string& suffix = "") const { return missing.string() + suffix; }
  std::string Out(const std::string& name) const { return (dir / name).string(); }
};

TEST_F(CliBadOption, FitRefusesANegativeSigmaBeforeReadingTheInput) {
  for (const BadOption& bad : std::vector<BadOption>{
           {{"fit", Missing(), "--out", Out("m.model"), "--sigma", "-1"}, "--sigma"},
           {{"fit", Missing(), "--out", Out("m.model"), "--sigma", "nan"}, "--sigma"},
           {{"fit", Missing(), "--out", Out("m.model"), "--C", "0"}, "--C"},
           {{"fit", Missing(), "--out", Out("m.model"), "--epsilon", "inf"}, "--epsilon"},
           {{"fit", Missing(), "--out", Out("m.model"), "--offset", "0.01", "--offset", "-0.01"}, "--offset"},
           {{"fit", Missing(), "--out", Out("m.model"), "--shell", "0"}, "--shell"},
           {{"fit", Missing(), "--out", Out("m.model"), "--time-budget", "0"}, "--time-budget"},
           {{"fit", Missing(), "--out", Out("m.model"), "--max-points", "5"}, "--max-points"},
           {{"fit", Missing(), "--out", Out("m.model"), "--seed", "-1"}, "--seed"},
       }) {
    ExpectOptionRefusedFirst(bad, missing);
  }
}

TEST_F(CliBadOption, PerceiveRefusesABadValueBeforeReadingTheInput) {
  for (const BadOption& bad : std::vector<BadOption>{
           {{"perceive", Missing(), "--out", Out("c.ply"), "--voxel-size", "-1"}, "--voxel-size"},
           {{"perceive", Missing(), "--out", Out("c.ply"), "--normal-smoothing", "nan"}, "--normal-smoothing"},
           {{"perceive", Missing(), "--out", Out("c.ply"), "--seed", "0.3,0.1"}, "--seed"},
       }) {
    ExpectOptionRefusedFirst(bad, missing);
  }
}

TEST_F(CliBadOption, PlanRefusesAMalformedPointOrAZeroStepBeforeReadingTheModel) {
  const std::vector<std::string> base = {"plan", "--model", Missing(".model"), "--to", "0.3,0.1,0.2", "--out",
                                         Out("t.csv")};
  auto with = [&](std::vector<std::string> extra) {
    std::vector<std::string> args = base;
    args.insert(args.end(), extra.begin(), extra.end());
    return args;
  };
  for (const BadOption& bad : std::vector<BadOption>{
           {with({"--from", "0.3,0.1"}), "--from"},
           {with({"--from", "0.3,0.1,inf"}), "--from"},
           {with({"--from", "0.3,0.1,0.4", "--time-step", "0"}), "--time-step"},
           {with({"--from", "0.3,0.1,0.4", "--kappa", "-1"}), "--kappa"},
           {with({"--from", "0.3,0.1,0.4", "--tolerance", "nan"}), "--tolerance"},
           {with({"--from", "0.3,0.1,0.4", "--tolerance", "0.002", "--search-radius", "0.001"}), "--search-radius"},
       }) {
    ExpectOptionRefusedFirst(bad, missing);
  }
}

TEST_F(CliBadOption, ControlRefusesAZeroPeriodBeforeReadingTheTrajectory) {
  const std::vector<std::string> base = {"control", "--traj", Missing(".csv"), "--surface", Missing(".ply"), "--out",
                                         Out("f.csv")};
  for (const auto& [option, value] : std::vector<std::pair<std::string, std::string>>{
           {"--period", "0"}, {"--desired-force", "nan"}, {"--ke", "-5"}, {"--noise", "-0.1"}, {"--m", "0"},
           {"--unresolved-slope", "-0.1"}}) {
    std::vector<std::string> args = base;
    args.push_back(option);
    args.push_back(value);
    ExpectOptionRefusedFirst({args, option}, missing);
  }
}

TEST_F(CliBadOption, RunRefusesABadValueBeforeReadingTheCapture) {
  for (const auto& [option, value] : std::vector<std::pair<std::string, std::string>>{
           {"--gate-tolerance", "-1"},
           {"--gate-tolerance", "nan"},
           {"--period", "0"},
           {"--desired-force", "inf"},
           {"--from", "0.3,0.1"},
           {"--time-budget", "0"},
           {"--ke", "0"},
           {"--controller", "pid"},
           {"--unresolved-slope", "nan"},
           {"--tool-radius", "-0.01"}}) {
    ExpectOptionRefusedFirst({{"run", Missing(), "--out", Out("run"), option, value}, option}, missing);
    EXPECT_FALSE(fs::exists(dir / "run")) << option;
  }
}

TEST_F(CliBadOption, SynthRefusesABadValueBeforeReadingTheMesh) {
  for (const auto& [option, value] : std::vector<std::pair<std::string, std::string>>{
           {"--noise-sigma", "-1"}, {"--dropout", "2"}, {"--camera-distance", "nan"}, {"--tool-radius", "-1"}}) {
    ExpectOptionRefusedFirst({{"synth", "--mesh", Missing(".ply"), "--out", Out("c"), option, value}, option}, missing);
  }
}

TEST_F(CliBadOption, ProcessRefusesABadValueBeforeReadingTheDataset) {
  for (const auto& [option, value] : std::vector<std::pair<std::string, std::string>>{
           {"--time-budget", "0"}, {"--jobs", "-1"}, {"--tool-radius", "nan"}, {"--preset", "fast"}}) {
    ExpectOptionRefusedFirst({{"process", Missing(), "--out", Out("p"), option, value}, option}, missing);
  }
}

TEST_F(CliBadOption, ReconstructReportAndCameraRefuseABadValueBeforeReadingTheirInputs) {
  for (const BadOption& bad : std::vector<BadOption>{
           {{"reconstruct", Missing(".ply"), "--out", Out("m.ply"), "--neighbors", "2"}, "--neighbors"},
           {{"reconstruct", Missing(".ply"), "--out", Out("m.obj")}, "--out"},
           {{"report", "--model", Missing(".model"), "--cloud", Missing(".ply"), "--out", Out("r"), "--band", "-1"},
            "--band"},
           {{"report", "--model", Missing(".model"), "--cloud", Missing(".ply"), "--out", Out("r"), "--band", "nan"},
            "--band"},
           {{"camera", "import", "--ir", Missing(".yaml"), "--out", Out("camera.json"), "--width", "0"}, "--width"},
       }) {
    ExpectOptionRefusedFirst(bad, missing);
  }
}

}  // namespace
}  // namespace glide
