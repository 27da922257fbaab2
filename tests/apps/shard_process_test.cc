// `glide process --shard` and `--merge` end to end on a dataset of 12 small contacts files
// (windows of the bundled mirror's taught contacts: cheap items with distinct figures), and
// the reproducibility of the summaries whatever --jobs. Named *Slow*: the sanitizer suite
// leaves them out.
#include <algorithm>
#include <fstream>
#include <set>
#include <sstream>

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "tests/support/test_support.h"

namespace glide {
namespace {

namespace fs = std::filesystem;

nlohmann::json ReadJson(const fs::path& path) { return nlohmann::json::parse(test::ReadText(path)); }

// `count` contacts files, each a window of `rows` consecutive rows of the mirror's contacts.
void MakeContactsDataset(const fs::path& folder, int count, int first, int rows) {
  fs::create_directories(folder);
  std::istringstream in(test::ReadText(test::SourceDir() / "datasets/mirror/contacts.csv"));
  std::string header, line;
  std::getline(in, header);
  std::vector<std::string> lines;
  while (std::getline(in, line)) lines.push_back(line);
  for (int k = 0; k < count; ++k) {
    std::ofstream out(folder / fmt::format("taught_{:02d}.csv", k));
    out << header << "\n";
    const std::size_t start = static_cast<std::size_t>(first + 50 * k) % (lines.size() - rows);
    for (std::size_t i = start; i < start + static_cast<std::size_t>(rows); ++i) out << lines[i] << "\n";
  }
}

std::vector<std::string> ProcessArgs(const fs::path& data, const fs::path& out, int jobs) {
  return {"process",     data.string(),   "--out", out.string(), "--time-budget",      "0.3",
          "--one-piece", "--tool-radius", "0.005", "--jobs",     std::to_string(jobs), "--quiet"};
}

// summary.json's items without their wall times (the item's seconds, the fit's fit_s) and
// the worker processes that ran them.
nlohmann::json Figures(const nlohmann::json& summary) {
  nlohmann::json items = summary["items"];
  for (auto& item : items) {
    item.erase("seconds");
    item.erase("worker");
    if (item["metrics"].contains("field")) item["metrics"]["field"].erase("fit_s");
  }
  return items;
}

// Item for item, the same figures; a difference names the item and the figure.
void ExpectSameFigures(const nlohmann::json& a, const nlohmann::json& b) {
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    const nlohmann::json fa = a[i].flatten(), fb = b[i].flatten();
    for (auto it = fa.begin(); it != fa.end(); ++it) {
      EXPECT_TRUE(fb.contains(it.key()) && fb[it.key()] == it.value())
          << a[i]["name"] << " " << it.key() << ": " << it.value() << " vs " << fb.value(it.key(), nlohmann::json());
    }
    EXPECT_EQ(fa.size(), fb.size()) << a[i]["name"];
  }
}

// summary.csv without the seconds column and field.fit_s.
std::string CsvFigures(const std::string& csv) {
  std::istringstream in(csv);
  std::string line, result;
  std::vector<std::size_t> drop;
  bool header = true;
  while (std::getline(in, line)) {
    std::vector<std::string> cells;
    std::stringstream cs(line);
    std::string cell;
    while (std::getline(cs, cell, ',')) cells.push_back(cell);
    if (header) {
      for (std::size_t i = 0; i < cells.size(); ++i) {
        if (cells[i] == "seconds" || cells[i] == "field.fit_s") drop.push_back(i);
      }
      header = false;
    }
    for (std::size_t i = 0; i < cells.size(); ++i) {
      if (std::find(drop.begin(), drop.end(), i) == drop.end()) result += cells[i] + ",";
    }
    result += "\n";
  }
  return result;
}

fs::path ShardFolder(const fs::path& root, int i) { return root / fmt::format("shard{}", i); }

// Runs shard `i` of 3 of `data` into `out`.
void RunShard(const fs::path& data, const fs::path& out, int i) {
  auto args = ProcessArgs(data, out, 1);
  args.push_back("--shard");
  args.push_back(fmt::format("{}/3", i));
  const auto run = test::RunGlide(args);
  ASSERT_EQ(run.exit_code, 0) << run.err;
}

test::CommandResult Merge(const std::vector<fs::path>& shards, const fs::path& out) {
  std::vector<std::string> args = {"process", "--out", out.string(), "--merge"};
  for (const auto& s : shards) args.push_back(s.string());
  return test::RunGlide(args);
}

void ExpectRefused(const test::CommandResult& result, const std::string& what) {
  EXPECT_EQ(result.exit_code, 2) << result.err;
  EXPECT_EQ(result.err.rfind("glide: error: ", 0), 0u) << result.err;
  EXPECT_EQ(std::count(result.err.begin(), result.err.end(), '\n'), 1) << result.err;
  EXPECT_NE(result.err.find(what), std::string::npos) << result.err;
}

// One test, not several over a shared fixture: ctest runs every test in its own process,
// and the runs are the expensive part.
TEST(SlowShardedProcess,
     ThreeShardsMergedGiveTheSummaryOfOneUnshardedRunAndForeignDuplicatedOrMissingShardsAreRefused) {
  test::TempDir dir;
  const fs::path data = dir / "data";
  MakeContactsDataset(data, 12, 0, 220);
  const auto whole_run = test::RunGlide(ProcessArgs(data, dir / "whole", 2));
  ASSERT_EQ(whole_run.exit_code, 0) << whole_run.err;
  const auto whole = ReadJson(dir / "whole" / "summary.json");
  ASSERT_EQ(whole["items"].size(), 12u);

  // Each shard: 4 of the 12 items, its slice (positions i, i + 3, ...), and the dataset's identity.
  std::set<std::string> names;
  for (int i = 0; i < 3; ++i) {
    RunShard(data, ShardFolder(dir.path(), i), i);
    const auto summary = ReadJson(ShardFolder(dir.path(), i) / "summary.json");
    EXPECT_EQ(summary["shard"]["index"], i);
    EXPECT_EQ(summary["shard"]["count"], 3);
    EXPECT_EQ(summary["dataset"], whole["dataset"]);
    ASSERT_EQ(summary["items"].size(), 4u);
    for (const auto& item : summary["items"]) {
      EXPECT_EQ(item["index"].get<int>() % 3, i);
      names.insert(item["name"].get<std::string>());
      EXPECT_TRUE(fs::exists(ShardFolder(dir.path(), i) / item["name"].get<std::string>() / "log.txt"));
    }
  }
  EXPECT_EQ(names.size(), 12u);

  // The merge, shards in any order: item for item, figures equal to the unsharded run's.
  const fs::path merged = dir / "merged";
  const auto result =
      Merge({ShardFolder(dir.path(), 2), ShardFolder(dir.path(), 0), ShardFolder(dir.path(), 1)}, merged);
  ASSERT_EQ(result.exit_code, 0) << result.err;
  const auto combined = ReadJson(merged / "summary.json");
  ASSERT_EQ(combined["items"].size(), 12u);
  ExpectSameFigures(Figures(combined), Figures(whole));
  EXPECT_EQ(combined["dataset"], whole["dataset"]);
  EXPECT_EQ(combined["provenance"]["options"], whole["provenance"]["options"]);
  EXPECT_EQ(combined["failed"], 0);
  EXPECT_EQ(CsvFigures(test::ReadText(merged / "summary.csv")),
            CsvFigures(test::ReadText(dir / "whole" / "summary.csv")));

  // Refused: a shard of another dataset (same names, other contents and folder), a shard
  // twice, a shard missing, a folder that is no shard.
  MakeContactsDataset(dir / "other", 12, 25, 220);
  RunShard(dir / "other", dir / "other_shard1", 1);
  ExpectRefused(Merge({ShardFolder(dir.path(), 0), dir / "other_shard1", ShardFolder(dir.path(), 2)}, dir / "m1"),
                "another dataset");
  EXPECT_FALSE(fs::exists(dir / "m1" / "summary.json"));
  ExpectRefused(Merge({ShardFolder(dir.path(), 0), ShardFolder(dir.path(), 1), ShardFolder(dir.path(), 1),
                       ShardFolder(dir.path(), 2)},
                      dir / "m2"),
                "given twice");
  ExpectRefused(Merge({ShardFolder(dir.path(), 0), ShardFolder(dir.path(), 2)}, dir / "m3"), "1/3 missing");
  ExpectRefused(Merge({ShardFolder(dir.path(), 0), dir / "nowhere"}, dir / "m4"), "no summary.json");
}

TEST(SlowShardedProcess, TwoRunsGiveIdenticalSummariesWithOneAndTwoJobs) {
  test::TempDir dir;
  MakeContactsDataset(dir / "data", 6, 10, 220);
  const auto one = test::RunGlide(ProcessArgs(dir / "data", dir / "one", 1));
  ASSERT_EQ(one.exit_code, 0) << one.err;
  const auto two = test::RunGlide(ProcessArgs(dir / "data", dir / "two", 2));
  ASSERT_EQ(two.exit_code, 0) << two.err;
  const auto first = ReadJson(dir / "one" / "summary.json");
  const auto second = ReadJson(dir / "two" / "summary.json");
  ASSERT_EQ(first["items"].size(), 6u);
  ExpectSameFigures(Figures(first), Figures(second));  // bit-identical figures
  EXPECT_EQ(first["provenance"]["options"], second["provenance"]["options"]);
  EXPECT_EQ(CsvFigures(test::ReadText(dir / "one" / "summary.csv")),
            CsvFigures(test::ReadText(dir / "two" / "summary.csv")));
}

TEST(CliProcess, ShardOptionsAreCheckedBeforeAnythingRuns) {
  test::TempDir dir;
  MakeContactsDataset(dir / "data", 2, 0, 100);
  for (const char* bad : {"3/3", "x", "1/0"}) {
    auto args = ProcessArgs(dir / "data", dir / "out", 1);
    args.push_back("--shard");
    args.push_back(bad);
    const auto result = test::RunGlide(args);
    EXPECT_EQ(result.exit_code, 2) << bad;
    EXPECT_EQ(result.err.rfind("glide: error: --shard", 0), 0u) << result.err;
    EXPECT_FALSE(fs::exists(dir / "out")) << bad;
  }
}

TEST(CliProcess, QuietRunShowsOnlyTheFailureLineAndNothingFromLibpng) {
  // A truncated depth.png: libpng would print "libpng error: Read Error" on stderr.
  test::TempDir dir;
  fs::create_directories(dir / "data" / "corrupt");
  fs::copy_file(test::SourceDir() / "datasets/mirror/camera.json", dir / "data" / "corrupt" / "camera.json");
  const std::string png = test::ReadText(test::SourceDir() / "datasets/mirror/depth.png");
  std::ofstream(dir / "data" / "corrupt" / "depth.png", std::ios::binary) << png.substr(0, png.size() / 2);
  const auto result = test::RunGlide(ProcessArgs(dir / "data", dir / "out", 1));
  EXPECT_EQ(result.exit_code, 1);
  EXPECT_EQ(result.err.find("libpng"), std::string::npos) << result.err;
  EXPECT_EQ(std::count(result.err.begin(), result.err.end(), '\n'), 1) << result.err;
  EXPECT_NE(result.err.find("corrupt: FAILED: "), std::string::npos) << result.err;
  EXPECT_NE(result.err.find("truncated or corrupt PNG (its IDAT chunk"), std::string::npos) << result.err;
  // The failed attempt's log is kept beside the outputs, not under the item's name.
  EXPECT_TRUE(fs::exists(dir / "out" / "corrupt.failed.log"));
  EXPECT_FALSE(fs::exists(dir / "out" / "corrupt"));
}

}  // namespace
}  // namespace glide
