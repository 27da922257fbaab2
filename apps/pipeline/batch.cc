#include "apps/pipeline/batch.h"

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <set>
#include <sstream>
#include <thread>

#include <fmt/format.h>
#include <spdlog/pattern_formatter.h>
#include <spdlog/sinks/base_sink.h>
#include <spdlog/spdlog.h>

#include "io/atomic_file.h"
#include "io/capture.h"
#include "io/error.h"
#include "io/formats.h"
#include "io/version.h"
#include "surface/mesh_scene.h"

namespace glide {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

const char* KindName(BatchItemKind kind) { return kind == BatchItemKind::kCapture ? "capture" : "contacts"; }

std::string CsvField(const std::string& text) {
  if (text.find_first_of(",\"\n") == std::string::npos) return text;
  std::string quoted = "\"";
  for (char c : text) {
    if (c == '"') quoted += '"';
    quoted += (c == '\n' ? ' ' : c);
  }
  return quoted + "\"";
}

// The finished-item marker, or null when the item has not finished.
nlohmann::json ReadFinished(const fs::path& item_out) {
  const fs::path marker = item_out / "item.json";
  std::ifstream in(marker);
  if (!in) return nullptr;
  try {
    nlohmann::json j = nlohmann::json::parse(in);
    if (j.is_object() && j.value("ok", false)) return j;
  } catch (const nlohmann::json::exception&) {
  }
  return nullptr;
}

// What the item's report says of its thresholds: ", all metrics pass" or ", failing:
// <metric>, ..." (nothing when the metrics have no pass map).
std::string Verdict(const nlohmann::json& metrics) {
  if (!metrics.is_object() || !metrics.contains("pass") || !metrics["pass"].is_object()) return "";
  std::string failing;
  for (auto it = metrics["pass"].begin(); it != metrics["pass"].end(); ++it) {
    if (it.value().is_boolean() && !it.value().get<bool>()) failing += (failing.empty() ? "" : ", ") + it.key();
  }
  return failing.empty() ? ", all metrics pass" : ", failing: " + failing;
}

// Progress on stderr: one redrawn bar on a terminal, one line per finished item otherwise.
class Progress {
 public:
  Progress(std::size_t total, bool enabled) : total_(total), enabled_(enabled), tty_(::isatty(2) == 1), start_(Clock::now()) {}

  void Finished(const BatchItemResult& item) {
    std::lock_guard lock(mutex_);
    if (!enabled_) {
      // Quiet: only failures (errors), one line each.
      if (!item.ok) std::fprintf(stderr, "glide process: %s: FAILED: %s\n", item.name.c_str(), item.error.c_str());
      return;
    }
    ++done_;
    if (!item.ok) ++failed_;
    const double elapsed = std::chrono::duration<double>(Clock::now() - start_).count();
    const double left = done_ > 0 ? elapsed / static_cast<double>(done_) * static_cast<double>(total_ - done_) : 0.0;
    const std::string what = item.skipped ? "skipped (finished before)"
                             : item.ok    ? "ok" + Verdict(item.metrics)
                                          : "FAILED: " + item.error;
    if (tty_) {
      constexpr int kWidth = 30;
      const int filled = static_cast<int>(kWidth * done_ / std::max<std::size_t>(total_, 1));
      std::fprintf(stderr, "\r\033[K%s: %s\n", item.name.c_str(), what.c_str());
      std::fprintf(stderr, "[%s%s] %zu/%zu done, %zu failed, %.0f s elapsed, ~%.0f s left", std::string(filled, '#').c_str(),
                   std::string(kWidth - filled, '.').c_str(), done_, total_, failed_, elapsed, left);
      if (done_ == total_) std::fprintf(stderr, "\n");
    } else {
      std::fprintf(stderr, "glide process: [%zu/%zu] %s: %s (%.1f s; ~%.0f s left)\n", done_, total_, item.name.c_str(),
                   what.c_str(), item.seconds, left);
    }
    std::fflush(stderr);
  }

 private:
  std::mutex mutex_;
  std::size_t total_;
  std::size_t done_ = 0;
  std::size_t failed_ = 0;
  bool enabled_;
  bool tty_;
  Clock::time_point start_;
};

// The log file of the item this thread is running, or null (then log lines go where they
// went before the batch started: the terminal).
thread_local std::ofstream* t_item_log = nullptr;

// Installed on the default logger for the batch: a line logged on a thread that runs an
// item goes to that item's log.txt (at info level, or debug with --verbose, whatever
// --quiet says), any other line to the logger's own sinks at the logger's own level.
class ItemLogSink : public spdlog::sinks::base_sink<std::mutex> {
 public:
  ItemLogSink(std::vector<spdlog::sink_ptr> terminal, spdlog::level::level_enum terminal_level)
      : terminal_(std::move(terminal)), terminal_level_(terminal_level) {
    set_formatter(std::make_unique<spdlog::pattern_formatter>("[%H:%M:%S.%e] [%l] %v"));
  }

 protected:
  void sink_it_(const spdlog::details::log_msg& msg) override {
    if (t_item_log != nullptr) {
      spdlog::memory_buf_t line;
      formatter_->format(msg, line);
      t_item_log->write(line.data(), static_cast<std::streamsize>(line.size()));
      return;
    }
    if (msg.level < terminal_level_) return;
    for (auto& sink : terminal_) {
      if (sink->should_log(msg.level)) sink->log(msg);
    }
  }
  void flush_() override {
    if (t_item_log != nullptr) t_item_log->flush();
    for (auto& sink : terminal_) sink->flush();
  }

 private:
  std::vector<spdlog::sink_ptr> terminal_;
  spdlog::level::level_enum terminal_level_;
};

// For the life of the object, the default logger routes item threads' lines to their logs.
class ItemLogRouting {
 public:
  explicit ItemLogRouting(bool enabled) {
    if (!enabled || !spdlog::default_logger()) return;
    logger_ = spdlog::default_logger();
    sinks_ = logger_->sinks();
    level_ = logger_->level();
    logger_->sinks() = {std::make_shared<ItemLogSink>(sinks_, level_)};
    logger_->set_level(std::min(level_, spdlog::level::info));
  }
  ~ItemLogRouting() {
    if (!logger_) return;
    logger_->sinks() = sinks_;
    logger_->set_level(level_);
  }
  ItemLogRouting(const ItemLogRouting&) = delete;
  ItemLogRouting& operator=(const ItemLogRouting&) = delete;

 private:
  std::shared_ptr<spdlog::logger> logger_;
  std::vector<spdlog::sink_ptr> sinks_;
  spdlog::level::level_enum level_ = spdlog::level::info;
};

// Opens `path` as the calling thread's item log until destroyed.
class ItemLog {
 public:
  ItemLog(const fs::path& path, bool enabled) {
    if (!enabled) return;
    file_.open(path, std::ios::trunc);
    if (file_) t_item_log = &file_;
  }
  ~ItemLog() { Close(); }
  void Close() {
    if (t_item_log == &file_) t_item_log = nullptr;
    if (file_.is_open()) file_.close();
  }
  ItemLog(const ItemLog&) = delete;
  ItemLog& operator=(const ItemLog&) = delete;

 private:
  std::ofstream file_;
};

// Where the log of a failed attempt is kept (its staging folder is removed).
fs::path FailedLogPath(const fs::path& out, const std::string& name) { return out / (name + ".failed.log"); }

BatchItemResult RunItem(const BatchItem& item, const fs::path& out, const BatchWork& work, bool overwrite,
                        bool item_logs) {
  BatchItemResult result;
  result.name = item.name;
  result.index = item.index;
  result.kind = KindName(item.kind);
  const fs::path item_out = out / item.name;
  if (!overwrite) {
    if (nlohmann::json finished = ReadFinished(item_out); !finished.is_null()) {
      result.ok = true;
      result.skipped = true;
      result.metrics = finished.value("metrics", nlohmann::json::object());
      return result;
    }
  }
  const auto start = Clock::now();
  // The item is built in a staging folder beside its output (a glide temporary, swept if
  // this process dies) and renamed into place once item.json is written: a killed or
  // failed attempt leaves nothing under the item's name.
  const fs::path staging = out / fmt::format(".{}.glide-tmp-{}-item", item.name, ::getpid());
  std::error_code ignored;
  std::optional<ItemLog> log;
  try {
    fs::remove_all(staging, ignored);
    fs::create_directories(staging);
    log.emplace(staging / "log.txt", item_logs);
    spdlog::info("{}: {} {}", item.name, KindName(item.kind), item.input.string());
    result.metrics = work(item, staging);
    result.seconds = std::chrono::duration<double>(Clock::now() - start).count();
    spdlog::info("{}: finished in {:.1f} s", item.name, result.seconds);
    log->Close();
    const nlohmann::json marker = {
        {"name", item.name}, {"ok", true}, {"seconds", result.seconds}, {"metrics", result.metrics}};
    WriteFileAtomically(staging / "item.json", [&](std::ostream& s) { s << marker.dump(2) << "\n"; });
    fs::remove_all(item_out, ignored);
    fs::rename(staging, item_out);
    fs::remove(FailedLogPath(out, item.name), ignored);
    result.ok = true;
  } catch (const std::exception& e) {
    result.error = e.what();
  } catch (...) {
    result.error = "unknown error";
  }
  if (!result.ok) {
    if (log) {
      spdlog::error("{}: failed: {}", item.name, result.error);
      log->Close();
      fs::rename(staging / "log.txt", FailedLogPath(out, item.name), ignored);
    }
    fs::remove_all(staging, ignored);
  }
  result.seconds = std::chrono::duration<double>(Clock::now() - start).count();
  return result;
}

void WriteSummaries(const fs::path& out, const BatchResult& batch, const nlohmann::json& shard,
                    const nlohmann::json& dataset, const nlohmann::json& options) {
  // summary.csv: one row per item; the metric columns are the union of the items' scalar
  // metrics under field, reference, vs_reference and vs_truth, flattened with '.'
  // (field.support_vectors, ...). summary.json has everything.
  static const std::set<std::string> kSummaryGroups = {"field", "reference", "vs_reference", "vs_truth", "all_pass"};
  std::set<std::string> columns;
  std::vector<nlohmann::json> flat;
  for (const auto& item : batch.items) {
    nlohmann::json chosen = nlohmann::json::object();
    if (item.metrics.is_object()) {
      for (const auto& group : kSummaryGroups) {
        if (item.metrics.contains(group)) chosen[group] = item.metrics[group];
      }
    }
    nlohmann::json f = chosen.flatten();
    nlohmann::json numbers = nlohmann::json::object();
    for (auto it = f.begin(); it != f.end(); ++it) {
      if (!it.value().is_number() && !it.value().is_boolean() && !it.value().is_string()) continue;
      std::string key = it.key();
      std::replace(key.begin(), key.end(), '/', '.');
      if (!key.empty() && key.front() == '.') key.erase(0, 1);
      columns.insert(key);
      numbers[key] = it.value();
    }
    flat.push_back(numbers);
  }
  WriteFileAtomically(out / "summary.csv", [&](std::ostream& s) {
    s << "name,kind,ok,skipped,seconds,error";
    for (const auto& c : columns) s << "," << c;
    s << "\n";
    for (std::size_t i = 0; i < batch.items.size(); ++i) {
      const auto& item = batch.items[i];
      s << CsvField(item.name) << "," << item.kind << "," << (item.ok ? "true" : "false") << ","
        << (item.skipped ? "true" : "false") << "," << fmt::format("{:.3f}", item.seconds) << "," << CsvField(item.error);
      for (const auto& c : columns) {
        s << ",";
        if (flat[i].contains(c)) {
          const auto& v = flat[i][c];
          s << CsvField(v.is_string() ? v.get<std::string>() : v.dump());
        }
      }
      s << "\n";
    }
  });
  nlohmann::json items = nlohmann::json::array();
  for (const auto& item : batch.items) {
    items.push_back({{"name", item.name},
                     {"index", item.index},
                     {"kind", item.kind},
                     {"ok", item.ok},
                     {"skipped", item.skipped},
                     {"error", item.ok ? nlohmann::json(nullptr) : nlohmann::json(item.error)},
                     {"seconds", item.seconds},
                     {"metrics", item.metrics}});
  }
  const nlohmann::json summary = {{"items", items}, {"failed", batch.failed}, {"skipped", batch.skipped},
                                  {"shard", shard}, {"dataset", dataset},     {"provenance", Provenance(options)}};
  WriteFileAtomically(out / "summary.json", [&](std::ostream& s) { s << summary.dump(2) << "\n"; });
}

}  // namespace

std::vector<BatchItem> DiscoverBatchItems(const fs::path& dataset) {
  std::error_code error;
  if (!fs::is_directory(dataset, error)) {
    throw InputError(fmt::format("{}: not a folder (expected a dataset folder of captures and contacts CSVs)", dataset.string()));
  }
  std::vector<BatchItem> items;
  for (const auto& entry : fs::directory_iterator(dataset)) {
    const fs::path path = entry.path();
    const std::string name = path.filename().string();
    if (name.empty() || name.front() == '.') continue;
    if (entry.is_directory() && IsCaptureFolder(path)) {
      items.push_back({name, 0, BatchItemKind::kCapture, path});
    } else if (entry.is_regular_file() && path.extension() == ".csv" && LooksLikeContactsCsv(path)) {
      items.push_back({path.stem().string(), 0, BatchItemKind::kContacts, path});
    }
  }
  std::sort(items.begin(), items.end(), [](const BatchItem& a, const BatchItem& b) { return a.name < b.name; });
  for (std::size_t i = 1; i < items.size(); ++i) {
    if (items[i].name == items[i - 1].name) {
      // A capture folder `x/` and a contacts file `x.csv`: keep both, apart.
      items[i].name += items[i].kind == BatchItemKind::kContacts ? "-contacts" : "-capture";
    }
  }
  for (std::size_t i = 0; i < items.size(); ++i) items[i].index = i;
  if (items.empty()) {
    throw InputError(fmt::format("{}: no item found (expected subfolders with a depth.png or depth/, or contacts CSVs with the "
                                 "header t,x,y,z,fx,fy,fz)",
                                 dataset.string()));
  }
  return items;
}

nlohmann::json DatasetIdentity(const fs::path& dataset, const std::vector<BatchItem>& items) {
  std::vector<std::string> lines;
  lines.reserve(items.size());
  for (const auto& item : items) {
    fs::path input = item.kind == BatchItemKind::kCapture ? CaptureDepthPath(item.input) : item.input;
    std::error_code error;
    if (item.kind == BatchItemKind::kCapture && fs::is_directory(item.input / "views", error)) input = item.input / "views";
    std::uintmax_t size = 0;
    if (fs::is_directory(input, error)) {  // a multi-frame or multi-view capture: its files' sizes
      for (const auto& file : fs::recursive_directory_iterator(input, error)) {
        if (!file.is_regular_file()) continue;
        const std::uintmax_t bytes = fs::file_size(file.path(), error);
        if (!error) size += bytes;
      }
    } else {
      size = fs::file_size(input, error);
      if (error) size = 0;
    }
    lines.push_back(fmt::format("{}\t{}\t{}", item.name, KindName(item.kind), size));
  }
  std::error_code error;
  fs::path absolute = fs::absolute(dataset, error);
  if (error) absolute = dataset;
  absolute = absolute.lexically_normal();
  std::string path = absolute.string();
  while (path.size() > 1 && path.back() == '/') path.pop_back();
  return {{"path", path}, {"items", items.size()}, {"items_hash", ItemListHash(lines)}};
}

BatchResult RunBatch(const fs::path& dataset, const fs::path& out, const BatchWork& work, const BatchOptions& options) {
  const std::vector<BatchItem> all = DiscoverBatchItems(dataset);
  std::vector<std::string> names;
  for (const auto& item : all) names.push_back(item.name);
  std::vector<BatchItem> items;
  for (std::size_t position : ShardPositions(names, options.shard)) items.push_back(all[position]);
  std::error_code error;
  if (fs::exists(out, error) && !fs::is_directory(out, error)) {
    throw InputError(fmt::format("{}: exists and is not a folder (expected an output folder)", out.string()));
  }
  fs::create_directories(out, error);
  if (error) throw InputError(fmt::format("{}: cannot create the output folder: {}", out.string(), error.message()));

  BatchResult batch;
  batch.shard = options.shard;
  batch.dataset_items = all.size();
  batch.items.resize(items.size());
  Progress progress(items.size(), options.progress);
  {
    const ItemLogRouting routing(options.item_logs);
    std::atomic<std::size_t> next{0};
    auto worker = [&] {
      for (std::size_t i = next.fetch_add(1); i < items.size(); i = next.fetch_add(1)) {
        batch.items[i] = RunItem(items[i], out, work, options.overwrite, options.item_logs);
        progress.Finished(batch.items[i]);
      }
    };
    int jobs = options.jobs > 0 ? options.jobs : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
    jobs = std::max(1, std::min<int>(jobs, static_cast<int>(items.size())));
    std::vector<std::thread> threads;
    for (int j = 1; j < jobs; ++j) threads.emplace_back(worker);
    worker();
    for (auto& t : threads) t.join();
  }

  for (const auto& item : batch.items) {
    if (!item.ok) ++batch.failed;
    if (item.skipped) ++batch.skipped;
  }
  const nlohmann::json shard = {{"index", options.shard.index}, {"count", options.shard.count}};
  WriteSummaries(out, batch, shard, DatasetIdentity(dataset, all), options.options);
  return batch;
}

BatchResult MergeBatchSummaries(const std::vector<fs::path>& shards, const fs::path& out) {
  if (shards.empty()) throw InputError("--merge: expected the output folders of the shards");
  struct Read {
    fs::path folder;
    nlohmann::json summary;
    int index = 0;
  };
  std::vector<Read> reads;
  for (const auto& folder : shards) {
    const fs::path file = fs::is_directory(folder) ? folder / "summary.json" : folder;
    std::ifstream in(file);
    if (!in)
      throw InputError(
          fmt::format("{}: no summary.json (expected the --out folder of a glide process shard)", file.string()));
    nlohmann::json summary;
    try {
      summary = nlohmann::json::parse(in);
    } catch (const nlohmann::json::exception& e) {
      throw InputError(fmt::format("{}: not a readable summary: {}", file.string(), e.what()));
    }
    if (!summary.is_object() || !summary.contains("shard") || !summary.contains("dataset") ||
        !summary.contains("items") || !summary["items"].is_array() || !summary["shard"].is_object()) {
      throw InputError(
          fmt::format("{}: not a glide process summary with a shard and a dataset (written by an older "
                      "glide?)",
                      file.string()));
    }
    reads.push_back({file, std::move(summary), 0});
  }
  const nlohmann::json& first = reads.front().summary;
  const nlohmann::json options =
      first.contains("provenance") ? first["provenance"].value("options", nlohmann::json()) : nlohmann::json();
  int count = 0;
  try {
    count = first["shard"].at("count").get<int>();
  } catch (const nlohmann::json::exception&) {
    throw InputError(fmt::format("{}: shard has no count", reads.front().folder.string()));
  }
  std::map<int, fs::path> seen;
  for (auto& read : reads) {
    const nlohmann::json& s = read.summary;
    const std::string where = read.folder.string();
    for (const char* key : {"path", "items", "items_hash"}) {
      if (s["dataset"].value(key, nlohmann::json()) != first["dataset"].value(key, nlohmann::json())) {
        throw InputError(fmt::format("{}: a shard of another dataset (its {} is {}, {}'s is {})", where, key,
                                     s["dataset"].value(key, nlohmann::json()).dump(), reads.front().folder.string(),
                                     first["dataset"].value(key, nlohmann::json()).dump()));
      }
    }
    const nlohmann::json own =
        s.contains("provenance") ? s["provenance"].value("options", nlohmann::json()) : nlohmann::json();
    if (own != options) {
      throw InputError(fmt::format("{}: a shard run with other options ({} vs {}'s {})", where, own.dump(),
                                   reads.front().folder.string(), options.dump()));
    }
    if (s["shard"].value("count", -1) != count) {
      throw InputError(fmt::format("{}: a shard of {} shards, {}'s is of {}", where, s["shard"].value("count", -1),
                                   reads.front().folder.string(), count));
    }
    read.index = s["shard"].value("index", -1);
    if (read.index < 0 || read.index >= count) {
      throw InputError(fmt::format("{}: shard index {} is outside 0..{}", where, read.index, count - 1));
    }
    if (const auto it = seen.find(read.index); it != seen.end()) {
      throw InputError(
          fmt::format("{}: shard {}/{} given twice (also {})", where, read.index, count, it->second.string()));
    }
    seen[read.index] = read.folder;
  }
  if (static_cast<int>(seen.size()) != count) {
    std::string missing;
    for (int i = 0; i < count; ++i) {
      if (!seen.count(i)) missing += (missing.empty() ? "" : ", ") + fmt::format("{}/{}", i, count);
    }
    throw InputError(
        fmt::format("--merge: shard {} missing (the run has {} shards, {} given)", missing, count, seen.size()));
  }

  const std::size_t total = first["dataset"].value("items", std::size_t{0});
  BatchResult batch;
  batch.dataset_items = total;
  batch.items.resize(total);
  std::vector<bool> filled(total, false);
  for (const auto& read : reads) {
    const std::string where = read.folder.string();
    const std::size_t expected = total > static_cast<std::size_t>(read.index)
                                     ? (total - static_cast<std::size_t>(read.index) + count - 1) / count
                                     : 0;
    // A shard's items are the positions index, index + count, ... of the sorted names;
    // the item's recorded index is its position in the dataset's order.
    if (read.summary["items"].size() != expected) {
      throw InputError(fmt::format("{}: shard {}/{} lists {} items, its slice of the {} items has {}", where,
                                   read.index, count, read.summary["items"].size(), total, expected));
    }
    for (const auto& j : read.summary["items"]) {
      BatchItemResult item;
      try {
        item.name = j.at("name").get<std::string>();
        item.index = j.at("index").get<std::size_t>();
        item.kind = j.at("kind").get<std::string>();
        item.ok = j.at("ok").get<bool>();
        item.skipped = j.at("skipped").get<bool>();
        item.error = j.at("error").is_string() ? j.at("error").get<std::string>() : "";
        item.seconds = j.at("seconds").get<double>();
        item.metrics = j.at("metrics");
      } catch (const nlohmann::json::exception& e) {
        throw InputError(fmt::format("{}: an item of the summary is incomplete: {}", where, e.what()));
      }
      if (item.index >= total || filled[item.index]) {
        throw InputError(fmt::format("{}: item {} (index {}) is not in this shard's slice or appears twice", where,
                                     item.name, item.index));
      }
      filled[item.index] = true;
      batch.items[item.index] = std::move(item);
    }
  }
  // Every slot filled: the counts matched and no index repeated.
  std::vector<std::string> names;
  for (const auto& item : batch.items) names.push_back(item.name);
  for (const auto& read : reads) {
    const Shard shard{read.index, count, ""};
    std::set<std::string> listed;
    for (const auto& j : read.summary["items"]) listed.insert(j["name"].get<std::string>());
    for (std::size_t position : ShardPositions(names, shard)) {
      if (!listed.count(names[position])) {
        throw InputError(fmt::format("{}: shard {}/{} does not hold {}, which its slice has", read.folder.string(),
                                     read.index, count, names[position]));
      }
    }
  }
  for (const auto& item : batch.items) {
    if (!item.ok) ++batch.failed;
    if (item.skipped) ++batch.skipped;
  }
  std::error_code error;
  fs::create_directories(out, error);
  if (error) throw InputError(fmt::format("{}: cannot create the output folder: {}", out.string(), error.message()));
  const nlohmann::json shard = {{"index", 0}, {"count", 1}, {"merged", count}};
  WriteSummaries(out, batch, shard, first["dataset"], options);
  return batch;
}

}  // namespace glide
