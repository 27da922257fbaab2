// `glide process` runs its items in worker processes: an item that dies of a fatal signal
// (made to, here, by the GLIDE_TEST_CRASH_AT hook) is that item's failure, named with its
// signal, and every other item finishes; a rerun skips the finished ones. A long batch's
// worker holds no more memory after 40 items of one capture than after its first 5.
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "tests/support/test_support.h"

namespace glide {
namespace {

namespace fs = std::filesystem;

// GLIDE_TEST_CRASH_AT for the life of the object.
class CrashAt {
 public:
  explicit CrashAt(const std::string& spec) { ::setenv("GLIDE_TEST_CRASH_AT", spec.c_str(), 1); }
  ~CrashAt() { ::unsetenv("GLIDE_TEST_CRASH_AT"); }
  CrashAt(const CrashAt&) = delete;
  CrashAt& operator=(const CrashAt&) = delete;
};

// The bundled mirror's taught contacts as three contacts items, and `capture` (when set) as
// a capture item.
fs::path MakeDataset(const test::TempDir& dir, bool capture) {
  const fs::path data = dir / "data";
  fs::create_directories(data);
  for (const char* name : {"a.csv", "b.csv", "c.csv"}) {
    fs::copy_file(test::SourceDir() / "datasets/mirror/contacts.csv", data / name);
  }
  if (capture) fs::copy(test::SourceDir() / "datasets/mirror", data / "mirror");
  return data;
}

std::vector<std::string> ProcessArgs(const fs::path& data, const fs::path& out) {
  return {"process", data.string(), "--out",      out.string(), "--jobs", "2", "--time-budget",
          "1",       "--one-piece", "--quiet"};
}

nlohmann::json Item(const nlohmann::json& summary, const std::string& name) {
  for (const auto& item : summary["items"]) {
    if (item["name"] == name) return item;
  }
  ADD_FAILURE() << "no item " << name << " in the summary";
  return nlohmann::json::object();
}

TEST(ProcessIsolation, AnItemThatAbortsFailsAloneWithItsSignalAndARerunSkipsTheFinished) {
  test::TempDir dir;
  const fs::path data = MakeDataset(dir, false);
  const fs::path out = dir / "out";
  {
    const CrashAt crash("b:fit:abort");
    const auto run = test::RunGlide(ProcessArgs(data, out));
    EXPECT_EQ(run.exit_code, 1) << run.err;
    EXPECT_NE(run.err.find("b: FAILED: worker killed by SIGABRT (Aborted)"), std::string::npos) << run.err;
  }
  const auto summary = nlohmann::json::parse(test::ReadText(out / "summary.json"));
  EXPECT_EQ(summary["failed"], 1);
  EXPECT_EQ(Item(summary, "b")["error"], "worker killed by SIGABRT (Aborted)");
  for (const char* name : {"a", "c"}) {
    EXPECT_EQ(Item(summary, name)["ok"], true) << name;
    EXPECT_TRUE(fs::exists(out / name / "item.json")) << name;
    EXPECT_TRUE(fs::exists(out / name / "report.html")) << name;
  }
  EXPECT_FALSE(fs::exists(out / "b"));
  EXPECT_NE(test::ReadText(out / "b.failed.log").find("SIGABRT"), std::string::npos);
  const std::string csv = test::ReadText(out / "summary.csv");
  EXPECT_NE(csv.find("b,contacts,false,false,"), std::string::npos) << csv;

  // Without the fault, the rerun runs only b.
  const auto rerun = test::RunGlide(ProcessArgs(data, out));
  EXPECT_EQ(rerun.exit_code, 0) << rerun.err;
  const auto again = nlohmann::json::parse(test::ReadText(out / "summary.json"));
  EXPECT_EQ(again["failed"], 0);
  EXPECT_EQ(again["skipped"], 2);
  EXPECT_EQ(Item(again, "b")["ok"], true);
  EXPECT_EQ(Item(again, "b")["skipped"], false);
  EXPECT_FALSE(fs::exists(out / "b.failed.log"));
}

TEST(ProcessIsolation, ACaptureThatDereferencesNullFailsAloneWithItsSignal) {
  test::TempDir dir;
  const fs::path data = MakeDataset(dir, true);
  const fs::path out = dir / "out";
  const CrashAt crash("mirror:perceive:segv");
  const auto run = test::RunGlide(ProcessArgs(data, out));
  EXPECT_EQ(run.exit_code, 1) << run.err;
  const auto summary = nlohmann::json::parse(test::ReadText(out / "summary.json"));
  EXPECT_EQ(summary["failed"], 1);
  const std::string error = Item(summary, "mirror")["error"].get<std::string>();
#if defined(__SANITIZE_ADDRESS__)
  // UBSan reports the store through a null pointer and ends the worker (status 1, or an
  // abort with abort_on_error); ASan, had UBSan let it through, reports the fault.
  EXPECT_TRUE(error == "worker exited with status 1 before it finished" ||
              error == "worker killed by SIGABRT (Aborted)" || error == "worker killed by SIGSEGV (Segmentation fault)")
      << error;
#else
  EXPECT_EQ(error, "worker killed by SIGSEGV (Segmentation fault)");
#endif
  for (const char* name : {"a", "b", "c"}) EXPECT_EQ(Item(summary, name)["ok"], true) << name;
}

TEST(SlowProcessMemory, FortyItemsOfOneCaptureHoldNoMoreThanTheFirstFive) {
  test::TempDir dir;
  const fs::path data = dir / "data";
  const auto synth = test::RunGlide({"synth", "wave", "--out", (data / "item00").string(), "--seed", "21", "--quiet"});
  ASSERT_EQ(synth.exit_code, 0) << synth.err;
  constexpr int kItems = 40;
  for (int i = 1; i < kItems; ++i) fs::copy(data / "item00", data / fmt::format("item{:02d}", i));
  // One worker runs them all, one after the other; a short fit (what is fitted does not
  // matter here, only that every stage runs).
  const auto run = test::RunGlide({"process", data.string(), "--out", (dir / "out").string(), "--jobs", "1",
                                   "--time-budget", "0.1", "--one-piece", "--quiet"});
  ASSERT_EQ(run.exit_code, 0) << run.err;
  const auto summary = nlohmann::json::parse(test::ReadText(dir / "out" / "summary.json"));
  ASSERT_EQ(summary["items"].size(), static_cast<std::size_t>(kItems));
  const auto& fifth = summary["items"][4]["worker"];
  const auto& last = summary["items"][kItems - 1]["worker"];
  ASSERT_TRUE(fifth.is_object() && last.is_object());
  EXPECT_EQ(fifth["pid"], last["pid"]);
  EXPECT_EQ(fifth["items"], 5);
  EXPECT_EQ(last["items"], kItems);
  const double peak5 = fifth["peak_rss_mib"].get<double>();
  const double peak40 = last["peak_rss_mib"].get<double>();
  const double rss5 = fifth["rss_mib"].get<double>();
  const double rss40 = last["rss_mib"].get<double>();
  std::printf("worker peak RSS after 5 items %.1f MiB, after %d %.1f MiB (x%.3f); RSS %.1f -> %.1f MiB\n", peak5,
              kItems, peak40, peak40 / peak5, rss5, rss40);
  EXPECT_LE(peak40, 1.10 * peak5);
  EXPECT_LE(rss40, 1.10 * rss5);
}

}  // namespace
}  // namespace glide
