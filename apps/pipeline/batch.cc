#include "apps/pipeline/batch.h"

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <mutex>
#include <set>
#include <sstream>
#include <thread>

#include <fmt/format.h>

#include "io/atomic_file.h"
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

// Progress on stderr: one redrawn bar on a terminal, one line per finished item otherwise.
class Progress {
 public:
  Progress(std::size_t total, bool enabled) : total_(total), enabled_(enabled), tty_(::isatty(2) == 1), start_(Clock::now()) {}

  void Finished(const BatchItemResult& item) {
    if (!enabled_) return;
    std::lock_guard lock(mutex_);
    ++done_;
    if (!item.ok) ++failed_;
    const double elapsed = std::chrono::duration<double>(Clock::now() - start_).count();
    const double left = done_ > 0 ? elapsed / static_cast<double>(done_) * static_cast<double>(total_ - done_) : 0.0;
    const std::string what = item.skipped ? "skipped (finished before)" : item.ok ? "ok" : "FAILED: " + item.error;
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

BatchItemResult RunItem(const BatchItem& item, const fs::path& out, const BatchWork& work, bool overwrite) {
  BatchItemResult result;
  result.name = item.name;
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
  try {
    fs::remove_all(staging, ignored);
    fs::create_directories(staging);
    result.metrics = work(item, staging);
    result.seconds = std::chrono::duration<double>(Clock::now() - start).count();
    const nlohmann::json marker = {
        {"name", item.name}, {"ok", true}, {"seconds", result.seconds}, {"metrics", result.metrics}};
    WriteFileAtomically(staging / "item.json", [&](std::ostream& s) { s << marker.dump(2) << "\n"; });
    fs::remove_all(item_out, ignored);
    fs::rename(staging, item_out);
    result.ok = true;
  } catch (const std::exception& e) {
    result.error = e.what();
  } catch (...) {
    result.error = "unknown error";
  }
  if (!result.ok) fs::remove_all(staging, ignored);
  result.seconds = std::chrono::duration<double>(Clock::now() - start).count();
  return result;
}

void WriteSummaries(const fs::path& out, const BatchResult& batch, const BatchOptions& options) {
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
                     {"kind", item.kind},
                     {"ok", item.ok},
                     {"skipped", item.skipped},
                     {"error", item.ok ? nlohmann::json(nullptr) : nlohmann::json(item.error)},
                     {"seconds", item.seconds},
                     {"metrics", item.metrics}});
  }
  const nlohmann::json summary = {{"items", items},
                                  {"failed", batch.failed},
                                  {"skipped", batch.skipped},
                                  {"provenance", Provenance(options.options)}};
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
    if (entry.is_directory() && fs::exists(path / "depth.png")) {
      items.push_back({name, BatchItemKind::kCapture, path});
    } else if (entry.is_regular_file() && path.extension() == ".csv" && LooksLikeContactsCsv(path)) {
      items.push_back({path.stem().string(), BatchItemKind::kContacts, path});
    }
  }
  std::sort(items.begin(), items.end(), [](const BatchItem& a, const BatchItem& b) { return a.name < b.name; });
  for (std::size_t i = 1; i < items.size(); ++i) {
    if (items[i].name == items[i - 1].name) {
      // A capture folder `x/` and a contacts file `x.csv`: keep both, apart.
      items[i].name += items[i].kind == BatchItemKind::kContacts ? "-contacts" : "-capture";
    }
  }
  if (items.empty()) {
    throw InputError(fmt::format("{}: no item found (expected subfolders with a depth.png, or contacts CSVs with the "
                                 "header t,x,y,z,fx,fy,fz)",
                                 dataset.string()));
  }
  return items;
}

BatchResult RunBatch(const fs::path& dataset, const fs::path& out, const BatchWork& work, const BatchOptions& options) {
  const std::vector<BatchItem> items = DiscoverBatchItems(dataset);
  std::error_code error;
  if (fs::exists(out, error) && !fs::is_directory(out, error)) {
    throw InputError(fmt::format("{}: exists and is not a folder (expected an output folder)", out.string()));
  }
  fs::create_directories(out, error);
  if (error) throw InputError(fmt::format("{}: cannot create the output folder: {}", out.string(), error.message()));

  BatchResult batch;
  batch.items.resize(items.size());
  Progress progress(items.size(), options.progress);
  std::atomic<std::size_t> next{0};
  auto worker = [&] {
    EnableFlushToZero();  // Embree asks for FTZ/DAZ on every thread that queries
    for (std::size_t i = next.fetch_add(1); i < items.size(); i = next.fetch_add(1)) {
      batch.items[i] = RunItem(items[i], out, work, options.overwrite);
      progress.Finished(batch.items[i]);
    }
  };
  int jobs = options.jobs > 0 ? options.jobs : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  jobs = std::min<int>(jobs, static_cast<int>(items.size()));
  std::vector<std::thread> threads;
  for (int j = 1; j < jobs; ++j) threads.emplace_back(worker);
  worker();
  for (auto& t : threads) t.join();

  for (const auto& item : batch.items) {
    if (!item.ok) ++batch.failed;
    if (item.skipped) ++batch.skipped;
  }
  WriteSummaries(out, batch, options);
  return batch;
}

}  // namespace glide
