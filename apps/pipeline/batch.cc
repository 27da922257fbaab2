#include "apps/pipeline/batch.h"

#include <malloc.h>
#include <poll.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <deque>
#include <fstream>
#include <map>
#include <memory>
#include <mutex>
#include <limits>
#include <optional>
#include <set>
#include <sstream>
#include <system_error>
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
      t_item_log->flush();  // on disk before the item can die of a signal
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

// The item is built in a staging folder beside its output (a glide temporary of the process
// `pid` that runs it, swept once that process is dead) and renamed into place once item.json
// is written: a killed or failed attempt leaves nothing under the item's name.
fs::path StagingPath(const fs::path& out, const std::string& name, long pid) {
  return out / fmt::format(".{}.glide-tmp-{}-item", name, pid);
}

BatchItemResult NewResult(const BatchItem& item) {
  BatchItemResult result;
  result.name = item.name;
  result.index = item.index;
  result.kind = KindName(item.kind);
  return result;
}

// The item's result when it finished in an earlier run (it is then skipped).
std::optional<BatchItemResult> FinishedBefore(const BatchItem& item, const fs::path& out) {
  nlohmann::json finished = ReadFinished(out / item.name);
  if (finished.is_null()) return std::nullopt;
  BatchItemResult result = NewResult(item);
  result.ok = true;
  result.skipped = true;
  result.metrics = finished.value("metrics", nlohmann::json::object());
  return result;
}

BatchItemResult RunItem(const BatchItem& item, const fs::path& out, const BatchWork& work, bool item_logs) {
  BatchItemResult result = NewResult(item);
  const fs::path item_out = out / item.name;
  const auto start = Clock::now();
  const fs::path staging = StagingPath(out, item.name, ::getpid());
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

nlohmann::json UsageJson(const std::optional<BatchWorkerUsage>& usage) {
  if (!usage) return nullptr;
  return {{"pid", usage->pid},
          {"items", usage->items},
          {"rss_mib", usage->rss_mib},
          {"peak_rss_mib", usage->peak_rss_mib}};
}

// An item of summary.json (and of a worker's reply).
nlohmann::json ItemResultJson(const BatchItemResult& item) {
  return {{"name", item.name},
          {"index", item.index},
          {"kind", item.kind},
          {"ok", item.ok},
          {"skipped", item.skipped},
          {"error", item.ok ? nlohmann::json(nullptr) : nlohmann::json(item.error)},
          {"seconds", item.seconds},
          {"metrics", item.metrics},
          {"worker", UsageJson(item.worker)}};
}

/// @throws nlohmann::json::exception for a missing or mistyped key.
BatchItemResult ItemResultFromJson(const nlohmann::json& j) {
  BatchItemResult item;
  item.name = j.at("name").get<std::string>();
  item.index = j.at("index").get<std::size_t>();
  item.kind = j.at("kind").get<std::string>();
  item.ok = j.at("ok").get<bool>();
  item.skipped = j.at("skipped").get<bool>();
  item.error = j.at("error").is_string() ? j.at("error").get<std::string>() : "";
  item.seconds = j.at("seconds").get<double>();
  item.metrics = j.at("metrics");
  if (const auto w = j.find("worker"); w != j.end() && w->is_object()) {  // absent in older summaries
    item.worker = BatchWorkerUsage{w->at("pid").get<long>(), w->at("items").get<int>(), w->at("rss_mib").get<double>(),
                                   w->at("peak_rss_mib").get<double>()};
  }
  return item;
}

// JSON text on one line; invalid UTF-8 in a message (a file name's bytes) is replaced
// rather than thrown on.
std::string OneLine(const nlohmann::json& j) { return j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace); }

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
  for (const auto& item : batch.items) items.push_back(ItemResultJson(item));
  const nlohmann::json summary = {{"items", items}, {"failed", batch.failed}, {"skipped", batch.skipped},
                                  {"shard", shard}, {"dataset", dataset},     {"provenance", Provenance(options)}};
  WriteFileAtomically(out / "summary.json", [&](std::ostream& s) { s << summary.dump(2) << "\n"; });
}

// ---- Items in threads of this process ----

void RunInThreads(const std::vector<BatchItem>& items, const std::vector<std::size_t>& todo, const fs::path& out,
                  const BatchWork& work, const BatchOptions& options, int jobs, Progress& progress,
                  std::vector<BatchItemResult>& results) {
  const ItemLogRouting routing(options.item_logs);
  std::atomic<std::size_t> next{0};
  auto worker = [&] {
    for (std::size_t k = next.fetch_add(1); k < todo.size(); k = next.fetch_add(1)) {
      const std::size_t i = todo[k];
      results[i] = RunItem(items[i], out, work, options.item_logs);
      progress.Finished(results[i]);
    }
  };
  std::vector<std::thread> threads;
  for (int j = 1; j < jobs; ++j) threads.emplace_back(worker);
  worker();
  for (auto& t : threads) t.join();
}

// ---- Items in worker processes ----
// The protocol on each worker's socket: the batch sends an item's position in `items` as
// one decimal line; the worker runs it and answers one line of JSON (ItemResultJson, with
// its memory under "worker"). The batch closes the socket when no item is left; the worker
// then exits. A worker is never told to stop midway: a batch that is killed takes its
// workers with it (PR_SET_PDEATHSIG), and their staging folders are swept by the next run.

// VmRSS and VmHWM of this process, in MiB (0 when /proc is not there).
BatchWorkerUsage OwnUsage(int items) {
  BatchWorkerUsage usage;
  usage.pid = ::getpid();
  usage.items = items;
  std::ifstream status("/proc/self/status");
  std::string key;
  double kib = 0.0;
  std::string unit;
  while (status >> key) {
    if (key == "VmRSS:" || key == "VmHWM:") {
      status >> kib >> unit;
      (key == "VmRSS:" ? usage.rss_mib : usage.peak_rss_mib) = kib / 1024.0;
    }
    status.ignore(std::numeric_limits<std::streamsize>::max(), '\n');
  }
  return usage;
}

bool SendAll(int fd, const std::string& text) {
  std::size_t sent = 0;
  while (sent < text.size()) {
    const ssize_t n = ::send(fd, text.data() + sent, text.size() - sent, MSG_NOSIGNAL);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return false;
    sent += static_cast<std::size_t>(n);
  }
  return true;
}

// Appends what `fd` has to `buffer`; false at the end of the stream (or an error).
bool ReceiveSome(int fd, std::string& buffer) {
  char chunk[65536];
  for (;;) {
    const ssize_t n = ::recv(fd, chunk, sizeof chunk, 0);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return false;
    buffer.append(chunk, static_cast<std::size_t>(n));
    return true;
  }
}

// Takes the first complete line out of `buffer`.
std::optional<std::string> TakeLine(std::string& buffer) {
  const std::size_t end = buffer.find('\n');
  if (end == std::string::npos) return std::nullopt;
  std::string line = buffer.substr(0, end);
  buffer.erase(0, end + 1);
  return line;
}

// The worker: runs the items it is sent until the batch closes its socket, then exits
// without returning to the caller's stack (nor running its exit handlers: the forked copy
// of the caller's state is not this process's to tear down).
[[noreturn]] void ServeItems(int fd, pid_t batch_pid, const std::vector<BatchItem>& items, const fs::path& out,
                             const BatchWork& work, const BatchOptions& options) {
  ::prctl(PR_SET_PDEATHSIG, SIGKILL);
  if (::getppid() != batch_pid) ::_exit(0);  // the batch died before the line above
  int code = 0;
  try {
    const ItemLogRouting routing(options.item_logs);
    std::string buffer;
    int served = 0;
    for (;;) {
      std::optional<std::string> line = TakeLine(buffer);
      if (!line) {
        if (!ReceiveSome(fd, buffer)) break;
        continue;
      }
      const std::size_t i = std::stoul(*line);
      BatchItemResult result = RunItem(items.at(i), out, work, options.item_logs);
      // The heap the item freed goes back to the system (glibc keeps it otherwise), so the
      // worker's resident set between items is what it still holds.
      ::malloc_trim(0);
      result.worker = OwnUsage(++served);
      if (!SendAll(fd, OneLine(ItemResultJson(result)) + "\n")) break;
    }
  } catch (...) {
    code = 70;  // a broken protocol: the batch fails the item it had sent, if any
  }
  std::fflush(nullptr);
  ::_exit(code);
}

// "worker killed by SIGSEGV (Segmentation fault)", "worker exited with status 3".
std::string DeathReason(int status) {
  if (WIFSIGNALED(status)) {
    const int signal = WTERMSIG(status);
    const char* name = ::sigabbrev_np(signal);
    return fmt::format("worker killed by {} ({})", name ? fmt::format("SIG{}", name) : fmt::format("signal {}", signal),
                       ::strsignal(signal));
  }
  if (WIFEXITED(status)) return fmt::format("worker exited with status {} before it finished", WEXITSTATUS(status));
  return "worker stopped before it finished";
}

// Threads of this process (/proc/self/task), 0 when /proc is not there.
int ThreadCount() {
  std::error_code error;
  int n = 0;
  for (fs::directory_iterator it("/proc/self/task", error), end; !error && it != end; it.increment(error)) ++n;
  return n;
}

class WorkerPool {
 public:
  WorkerPool(const std::vector<BatchItem>& items, const fs::path& out, const BatchWork& work,
             const BatchOptions& options)
      : items_(items), out_(out), work_(work), options_(options) {}
  WorkerPool(const WorkerPool&) = delete;
  WorkerPool& operator=(const WorkerPool&) = delete;
  ~WorkerPool() {
    for (auto& w : workers_) Retire(w);
  }

  void Run(const std::vector<std::size_t>& todo, int jobs, Progress& progress, std::vector<BatchItemResult>& results) {
    if (const int threads = ThreadCount(); threads > 1) {
      spdlog::warn("glide process: forking workers from a process with {} threads (only the calling one is copied)",
                   threads);
    }
    std::deque<std::size_t> queue(todo.begin(), todo.end());
    workers_.resize(static_cast<std::size_t>(jobs));
    for (auto& w : workers_) {
      if (queue.empty()) break;
      Start(w);
      Dispatch(w, queue);
    }
    std::vector<pollfd> fds;
    for (;;) {
      fds.clear();
      std::vector<Worker*> polled;
      for (auto& w : workers_) {
        if (w.fd >= 0 && w.current) {
          fds.push_back({w.fd, POLLIN, 0});
          polled.push_back(&w);
        }
      }
      if (fds.empty()) break;
      if (::poll(fds.data(), fds.size(), -1) < 0) {
        if (errno == EINTR) continue;
        throw std::system_error(errno, std::generic_category(), "glide process: poll on the workers");
      }
      for (std::size_t k = 0; k < fds.size(); ++k) {
        if (fds[k].revents == 0) continue;
        Worker& w = *polled[k];
        const bool open = ReceiveSome(w.fd, w.buffer);
        if (std::optional<std::string> line = TakeLine(w.buffer)) {
          const std::size_t i = *w.current;
          results[i] = Parse(*line, i);
          w.current.reset();
          progress.Finished(results[i]);
          Dispatch(w, queue);
        } else if (!open) {
          const std::size_t i = *w.current;
          results[i] = Died(w);
          progress.Finished(results[i]);
          if (!queue.empty()) {
            Start(w);
            Dispatch(w, queue);
          }
        }
      }
    }
  }

 private:
  struct Worker {
    pid_t pid = -1;
    int fd = -1;
    std::optional<std::size_t> current;  // the item it runs
    Clock::time_point started;           // when it was sent the item
    std::string buffer;
  };

  void Start(Worker& w) {
    int pair[2];
    if (::socketpair(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0, pair) != 0) {
      throw std::system_error(errno, std::generic_category(), "glide process: socketpair for a worker");
    }
    std::fflush(nullptr);  // nothing buffered is written twice
    const pid_t batch_pid = ::getpid();
    const pid_t pid = ::fork();
    if (pid < 0) {
      const int error = errno;
      ::close(pair[0]);
      ::close(pair[1]);
      throw std::system_error(error, std::generic_category(), "glide process: fork a worker");
    }
    if (pid == 0) {
      ::close(pair[0]);
      for (const auto& other : workers_) {
        if (other.fd >= 0) ::close(other.fd);
      }
      ServeItems(pair[1], batch_pid, items_, out_, work_, options_);
    }
    ::close(pair[1]);
    w = Worker{};
    w.pid = pid;
    w.fd = pair[0];
  }

  // Sends `w` the next item, or, when none is left, lets it go.
  void Dispatch(Worker& w, std::deque<std::size_t>& queue) {
    while (!queue.empty()) {
      const std::size_t i = queue.front();
      queue.pop_front();
      w.current = i;
      w.started = Clock::now();
      if (SendAll(w.fd, fmt::format("{}\n", i))) return;
      // The worker died idle (between items): the item has not started; a new worker takes it.
      queue.push_front(i);
      w.current.reset();
      Retire(w);
      Start(w);
    }
    Retire(w);
  }

  BatchItemResult Parse(const std::string& line, std::size_t i) const {
    try {
      return ItemResultFromJson(nlohmann::json::parse(line));
    } catch (const nlohmann::json::exception& e) {
      BatchItemResult result = NewResult(items_[i]);
      result.error = fmt::format("the worker's reply is unreadable: {}", e.what());
      return result;
    }
  }

  // The result of the item `w` was running when it died; its staging folder goes, its log
  // stays as the failed log with the reason appended.
  BatchItemResult Died(Worker& w) {
    const std::size_t i = *w.current;
    const pid_t pid = w.pid;
    const int status = Retire(w);
    BatchItemResult result = NewResult(items_[i]);
    result.error = DeathReason(status);
    result.seconds = std::chrono::duration<double>(Clock::now() - w.started).count();
    const fs::path staging = StagingPath(out_, items_[i].name, pid);
    std::error_code ignored;
    if (fs::exists(staging / "log.txt", ignored)) {
      std::ofstream(staging / "log.txt", std::ios::app) << items_[i].name << ": failed: " << result.error << "\n";
      fs::rename(staging / "log.txt", FailedLogPath(out_, items_[i].name), ignored);
    }
    fs::remove_all(staging, ignored);
    return result;
  }

  // Closes the worker's socket (an idle worker exits on it) and reaps it; its wait status.
  int Retire(Worker& w) {
    int status = 0;
    if (w.fd >= 0) ::close(w.fd);
    if (w.pid > 0) {
      while (::waitpid(w.pid, &status, 0) < 0 && errno == EINTR) {
      }
    }
    w.fd = -1;
    w.pid = -1;
    w.current.reset();
    return status;
  }

  const std::vector<BatchItem>& items_;
  const fs::path& out_;
  const BatchWork& work_;
  const BatchOptions& options_;
  std::vector<Worker> workers_;
};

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
  std::vector<std::size_t> todo;
  for (std::size_t i = 0; i < items.size(); ++i) {
    std::optional<BatchItemResult> finished = options.overwrite ? std::nullopt : FinishedBefore(items[i], out);
    if (finished) {
      batch.items[i] = std::move(*finished);
      progress.Finished(batch.items[i]);
    } else {
      todo.push_back(i);
    }
  }
  if (!todo.empty()) {
    int jobs = options.jobs > 0 ? options.jobs : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
    jobs = std::max(1, std::min<int>(jobs, static_cast<int>(todo.size())));
    if (options.isolation == BatchIsolation::kThreads) {
      RunInThreads(items, todo, out, work, options, jobs, progress, batch.items);
    } else {
      WorkerPool(items, out, work, options).Run(todo, jobs, progress, batch.items);
    }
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
        item = ItemResultFromJson(j);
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
