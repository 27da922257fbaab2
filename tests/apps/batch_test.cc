#include "apps/pipeline/batch.h"

#include <algorithm>
#include <fstream>
#include <mutex>
#include <sstream>
#include <stdexcept>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <spdlog/sinks/ostream_sink.h>
#include <spdlog/spdlog.h>

#include "io/error.h"
#include "tests/support/test_support.h"

namespace glide {
namespace {

namespace fs = std::filesystem;

void MakeDataset(const fs::path& root) {
  for (const char* name : {"alpha", "beta", "broken"}) {
    fs::create_directories(root / name);
    std::ofstream(root / name / "depth.png") << "not really a png";
  }
  fs::create_directories(root / "no_depth");  // not an item
  std::ofstream(root / "taught.csv") << "t,x,y,z,fx,fy,fz\n0,0,0,0,0,0,5\n";
  std::ofstream(root / "notes.csv") << "a,b\n1,2\n";  // not a contacts file
}

TEST(Batch, DiscoversCapturesAndContactsFiles) {
  test::TempDir dir;
  MakeDataset(dir.path());
  const auto items = DiscoverBatchItems(dir.path());
  ASSERT_EQ(items.size(), 4u);
  EXPECT_EQ(items[0].name, "alpha");
  EXPECT_EQ(items[2].name, "broken");
  EXPECT_EQ(items[3].name, "taught");
  EXPECT_EQ(items[3].kind, BatchItemKind::kContacts);
}

TEST(Batch, EmptyOrMissingDatasetIsAnInputError) {
  test::TempDir dir;
  EXPECT_THROW(DiscoverBatchItems(dir.path()), InputError);
  EXPECT_THROW(DiscoverBatchItems(dir / "missing"), InputError);
}

TEST(Batch, OneFailureDoesNotStopTheOthersAndFinishedItemsAreSkipped) {
  test::TempDir dir;
  MakeDataset(dir / "data");
  const fs::path out = dir / "out";
  int calls = 0;
  BatchWork work = [&](const BatchItem& item, const fs::path& item_out) {
    ++calls;
    if (item.name == "broken") throw InputError("broken/depth.png: not a PNG file");
    std::ofstream(item_out / "result.txt") << item.name;
    return nlohmann::json{{"field", {{"support_vectors", 42}}}};
  };
  BatchOptions options;
  options.jobs = 2;
  options.progress = false;
  const BatchResult first = RunBatch(dir / "data", out, work, options);
  EXPECT_EQ(calls, 4);
  EXPECT_EQ(first.failed, 1);
  EXPECT_FALSE(first.items[2].ok);
  EXPECT_NE(first.items[2].error.find("not a PNG"), std::string::npos);
  EXPECT_TRUE(fs::exists(out / "alpha" / "item.json"));
  EXPECT_FALSE(fs::exists(out / "broken"));  // nothing of a failed item under its name
  EXPECT_EQ(test::ReadText(out / "alpha" / "result.txt"), "alpha");

  const auto summary = nlohmann::json::parse(test::ReadText(out / "summary.json"));
  ASSERT_EQ(summary["items"].size(), 4u);
  EXPECT_EQ(summary["items"][2]["ok"], false);
  EXPECT_EQ(summary["items"][0]["metrics"]["field"]["support_vectors"], 42);
  const std::string csv = test::ReadText(out / "summary.csv");
  EXPECT_NE(csv.find("field.support_vectors"), std::string::npos) << csv;

  calls = 0;
  const BatchResult second = RunBatch(dir / "data", out, work, options);
  EXPECT_EQ(calls, 1);  // only the failed item runs again
  EXPECT_EQ(second.skipped, 3);
  EXPECT_EQ(second.failed, 1);

  calls = 0;
  options.overwrite = true;
  RunBatch(dir / "data", out, work, options);
  EXPECT_EQ(calls, 4);
}

TEST(Batch, ItemLogLinesGoToTheItemsLogFileNotTheTerminal) {
  test::TempDir dir;
  MakeDataset(dir / "data");
  std::ostringstream terminal;
  const auto previous = spdlog::default_logger();
  auto logger = std::make_shared<spdlog::logger>("test", std::make_shared<spdlog::sinks::ostream_sink_mt>(terminal));
  logger->set_level(spdlog::level::warn);  // as --quiet: the item logs still get info
  spdlog::set_default_logger(logger);
  BatchWork work = [](const BatchItem& item, const fs::path&) {
    spdlog::info("working on {}", item.name);
    if (item.name == "broken") throw InputError("broken/depth.png: not a PNG file");
    return nlohmann::json::object();
  };
  BatchOptions options;
  options.jobs = 2;
  options.progress = false;
  RunBatch(dir / "data", dir / "out", work, options);
  spdlog::warn("after the batch");
  spdlog::set_default_logger(previous);
  EXPECT_NE(test::ReadText(dir / "out" / "alpha" / "log.txt").find("working on alpha"), std::string::npos);
  EXPECT_EQ(test::ReadText(dir / "out" / "alpha" / "log.txt").find("beta"), std::string::npos);
  const std::string failed = test::ReadText(dir / "out" / "broken.failed.log");
  EXPECT_NE(failed.find("not a PNG file"), std::string::npos) << failed;
  EXPECT_EQ(terminal.str().find("working on"), std::string::npos) << terminal.str();
  EXPECT_NE(terminal.str().find("after the batch"), std::string::npos) << terminal.str();  // the logger is restored
  EXPECT_EQ(logger->level(), spdlog::level::warn);
}

TEST(Batch, AShardRunsOnlyItsSliceAndRecordsIt) {
  test::TempDir dir;
  MakeDataset(dir / "data");  // alpha, beta, broken, taught
  std::vector<std::string> ran;
  std::mutex mutex;
  BatchWork work = [&](const BatchItem& item, const fs::path&) {
    std::lock_guard lock(mutex);
    ran.push_back(item.name);
    return nlohmann::json::object();
  };
  BatchOptions options;
  options.progress = false;
  options.shard = {1, 2, "--shard"};
  const BatchResult result = RunBatch(dir / "data", dir / "out", work, options);
  std::sort(ran.begin(), ran.end());
  EXPECT_EQ(ran, (std::vector<std::string>{"beta", "taught"}));
  EXPECT_EQ(result.dataset_items, 4u);
  const auto summary = nlohmann::json::parse(test::ReadText(dir / "out" / "summary.json"));
  EXPECT_EQ(summary["shard"]["index"], 1);
  EXPECT_EQ(summary["shard"]["count"], 2);
  EXPECT_EQ(summary["dataset"]["items"], 4);
  EXPECT_EQ(summary["items"][1]["index"], 3);
}

}  // namespace
}  // namespace glide
