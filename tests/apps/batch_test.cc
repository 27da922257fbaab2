#include "apps/pipeline/batch.h"

#include <fcntl.h>
#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <fstream>
#include <mutex>
#include <set>
#include <sstream>
#include <stdexcept>

#include <fmt/format.h>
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
  options.isolation = BatchIsolation::kThreads;  // `calls` is this process's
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
  options.isolation = BatchIsolation::kThreads;  // the terminal sink is this process's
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
  options.isolation = BatchIsolation::kThreads;  // `ran` is this process's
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

// Appends `line` to `path` with one write (O_APPEND): what the worker processes ran, as the
// batch's own memory cannot tell.
void AppendLine(const fs::path& path, const std::string& line) {
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
  const std::string text = line + "\n";
  EXPECT_EQ(::write(fd, text.data(), text.size()), static_cast<ssize_t>(text.size()));
  ::close(fd);
}

std::vector<std::string> Lines(const fs::path& path) {
  std::vector<std::string> lines;
  std::istringstream in(test::ReadText(path));
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  std::sort(lines.begin(), lines.end());
  return lines;
}

TEST(BatchWorkers, AnItemKilledByASignalFailsAloneAndARerunRunsOnlyIt) {
  test::TempDir dir;
  MakeDataset(dir / "data");  // alpha, beta, broken, taught
  const fs::path out = dir / "out";
  const fs::path ran = dir / "ran.txt";
  BatchWork work = [&](const BatchItem& item, const fs::path& item_out) {
    AppendLine(ran, item.name);
    spdlog::info("{} is under way", item.name);
    if (item.name == "broken") {
      ::signal(SIGSEGV, SIG_DFL);  // the default action, past any sanitizer's handler
      ::raise(SIGSEGV);
    }
    if (item.name == "beta") throw InputError("beta/depth.png: not a PNG file");
    std::ofstream(item_out / "result.txt") << item.name;
    return nlohmann::json{{"field", {{"support_vectors", 7}}}};
  };
  BatchOptions options;
  options.jobs = 2;
  options.progress = false;
  const BatchResult first = RunBatch(dir / "data", out, work, options);
  EXPECT_EQ(Lines(ran), (std::vector<std::string>{"alpha", "beta", "broken", "taught"}));
  EXPECT_EQ(first.failed, 2);
  ASSERT_EQ(first.items.size(), 4u);
  EXPECT_TRUE(first.items[0].ok);
  EXPECT_TRUE(first.items[3].ok);
  EXPECT_EQ(first.items[1].error, "beta/depth.png: not a PNG file");  // an exception stays the item's message
  EXPECT_EQ(first.items[2].error, "worker killed by SIGSEGV (Segmentation fault)");
  EXPECT_FALSE(first.items[2].worker.has_value());
  EXPECT_EQ(test::ReadText(out / "taught" / "result.txt"), "taught");
  EXPECT_FALSE(fs::exists(out / "broken"));
  const std::string failed_log = test::ReadText(out / "broken.failed.log");
  EXPECT_NE(failed_log.find("broken is under way"), std::string::npos) << failed_log;
  EXPECT_NE(failed_log.find("SIGSEGV"), std::string::npos) << failed_log;
  for (const auto& entry : fs::directory_iterator(out)) {  // the dead worker's staging folder is gone
    EXPECT_EQ(entry.path().filename().string().find(".glide-tmp-"), std::string::npos) << entry.path();
  }
  // Every finished item says which worker ran it and what that worker held.
  for (const std::size_t i : {0u, 1u, 3u}) {
    ASSERT_TRUE(first.items[i].worker.has_value()) << first.items[i].name;
    EXPECT_NE(first.items[i].worker->pid, ::getpid());
    EXPECT_GE(first.items[i].worker->items, 1);
    EXPECT_GT(first.items[i].worker->rss_mib, 0.0);
    EXPECT_GE(first.items[i].worker->peak_rss_mib, first.items[i].worker->rss_mib);
  }
  const auto summary = nlohmann::json::parse(test::ReadText(out / "summary.json"));
  EXPECT_EQ(summary["items"][2]["error"], "worker killed by SIGSEGV (Segmentation fault)");
  EXPECT_TRUE(summary["items"][2]["worker"].is_null());
  EXPECT_EQ(summary["items"][0]["metrics"]["field"]["support_vectors"], 7);
  EXPECT_GT(summary["items"][0]["worker"]["peak_rss_mib"].get<double>(), 0.0);

  fs::remove(ran);
  const BatchResult second = RunBatch(dir / "data", out, work, options);
  EXPECT_EQ(Lines(ran), (std::vector<std::string>{"beta", "broken"}));  // the finished ones are skipped
  EXPECT_EQ(second.skipped, 2);
  EXPECT_EQ(second.failed, 2);
}

TEST(BatchWorkers, AWorkerThatExitsFailsItsItemAndANewWorkerTakesTheRest) {
  test::TempDir dir;
  MakeDataset(dir / "data");
  const fs::path ran = dir / "ran.txt";
  BatchWork work = [&](const BatchItem& item, const fs::path&) {
    AppendLine(ran, fmt::format("{} {}", item.name, ::getpid()));
    if (item.name == "alpha") ::_exit(3);
    return nlohmann::json::object();
  };
  BatchOptions options;
  options.jobs = 1;  // one slot: the items after alpha need the replacement worker
  options.progress = false;
  const BatchResult result = RunBatch(dir / "data", dir / "out", work, options);
  EXPECT_EQ(result.failed, 1);
  EXPECT_EQ(result.items[0].error, "worker exited with status 3 before it finished");
  for (std::size_t i = 1; i < 4; ++i) EXPECT_TRUE(result.items[i].ok) << result.items[i].name;
  // alpha's worker ran only alpha; the other three shared one worker, which counts them.
  std::set<std::string> pids;
  for (const auto& line : Lines(ran)) pids.insert(line.substr(line.find(' ') + 1));
  EXPECT_EQ(pids.size(), 2u);
  EXPECT_EQ(result.items[1].worker->pid, result.items[3].worker->pid);
  EXPECT_EQ(result.items[1].worker->items, 1);
  EXPECT_EQ(result.items[3].worker->items, 3);
}

}  // namespace
}  // namespace glide
