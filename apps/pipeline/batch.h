#pragma once
// Offline processing of a dataset folder (`glide process`): discovery of items, running
// them in parallel with a progress display, skipping finished ones, and the summary files.
// Items run in worker processes by default, so that an item that dies of a signal (a
// third-party library's segmentation fault or abort) fails alone.

#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "apps/pipeline/shard.h"

namespace glide {

enum class BatchItemKind { kCapture, kContacts };

struct BatchItem {
  std::string name;             // unique within the batch: the subfolder name or the CSV's stem
  std::size_t index = 0;        // position in the dataset (DiscoverBatchItems' order)
  BatchItemKind kind = BatchItemKind::kCapture;
  std::filesystem::path input;  // the capture folder, or the contacts CSV
};

/// Every subfolder of `dataset` holding a depth.png is a capture item; every top-level
/// *.csv whose header is the contacts header is a contacts item. Sorted by name.
/// @throws InputError if `dataset` is not a folder or holds no item.
std::vector<BatchItem> DiscoverBatchItems(const std::filesystem::path& dataset);

/// The work of one item: writes its outputs into `item_out` (an existing staging folder,
/// empty but for the item's log.txt, renamed to `out/<name>` when the item succeeds) and returns its metrics; throws
/// (any exception) to fail the item with its message.
using BatchWork = std::function<nlohmann::json(const BatchItem& item, const std::filesystem::path& item_out)>;

/// Where the items run.
///  - kProcesses: `jobs` worker processes, forked from the calling process when the batch
///    starts (so `work` and everything it captures are theirs), each fed one item at a
///    time over a socket and reporting its result back. A worker that dies (a fatal signal,
///    an exit) fails its item with the signal's name, and a new worker takes the next items.
///    Fork-safe only from a process with no other threads running: the caller's threads
///    are not copied into the workers, and a library lock one of them held stays locked
///    there (`glide process` forks before anything starts a thread).
///  - kThreads: `jobs` threads of the calling process (a fatal signal ends the batch).
enum class BatchIsolation { kProcesses, kThreads };

struct BatchOptions {
  int jobs = 0;            // parallel items; 0 = the number of cores
  BatchIsolation isolation = BatchIsolation::kProcesses;
  bool overwrite = false;  // redo items that finished in an earlier run
  bool progress = true;    // progress on stderr: a bar on a terminal, plain lines otherwise
  nlohmann::json options = nlohmann::json::object();  // recorded in summary.json's provenance; what the figures
                                                      // depend on (a merge refuses shards whose options differ)
  Shard shard;            // the slice of the dataset this run takes (ShardPositions); 0/1: all of it
  bool item_logs = true;  // log lines of an item's thread go to out/<name>/log.txt, not the terminal
};

/// The memory of the worker process that ran an item, read from /proc/self/status right
/// after the item: what a long batch's growth is judged by.
struct BatchWorkerUsage {
  long pid = 0;
  int items = 0;              // items this worker has run, this one included
  double rss_mib = 0.0;       // resident set after the item (VmRSS)
  double peak_rss_mib = 0.0;  // the worker's peak resident set so far (VmHWM)
};

struct BatchItemResult {
  std::string name;
  std::size_t index = 0;    // position in the dataset
  std::string kind;         // "capture" | "contacts"
  bool ok = false;
  bool skipped = false;     // finished in an earlier run, not redone
  std::string error;        // the reason, when !ok
  double seconds = 0.0;
  nlohmann::json metrics = nlohmann::json::object();
  std::optional<BatchWorkerUsage> worker;  // kProcesses: the worker that ran it (none when skipped or it died)
};

struct BatchResult {
  std::vector<BatchItemResult> items;  // in the order of DiscoverBatchItems (the shard's items only)
  int failed = 0;
  int skipped = 0;
  Shard shard;
  std::size_t dataset_items = 0;  // items in the whole dataset
};

/// What summary.json records of the dataset, so that a merge can tell shards of one run
/// from shards of another: `path` (absolute), `items` (count) and `items_hash`
/// (ItemListHash over one line per item: name, kind and the input file's size).
nlohmann::json DatasetIdentity(const std::filesystem::path& dataset, const std::vector<BatchItem>& items);

/// Runs `work` on every item of `dataset` into `out/<name>/`, `jobs` at a time. One item's
/// failure never stops the others. A finished item is `out/<name>/` with its item.json
/// (nothing of a failed or killed attempt is left under that name); finished items are
/// skipped unless options.overwrite. An item whose worker dies is failed with
/// "worker killed by SIG<NAME> (<description>)" or "worker exited with status N", its log
/// kept as `out/<name>.failed.log`. Writes `out/summary.csv` and
/// `out/summary.json` (`items`: name, index, kind, ok, error, skipped, seconds, metrics, worker;
/// `shard` {index, count}, `dataset` (DatasetIdentity), `provenance` (with the options)).
/// With options.shard, only the shard's items run and the summaries hold only them.
/// @throws InputError for a bad dataset or an output path that is not a folder.
BatchResult RunBatch(const std::filesystem::path& dataset, const std::filesystem::path& out, const BatchWork& work,
                     const BatchOptions& options = {});

/// Combines the summaries of a sharded run (each folder in `shards` holds one shard's
/// summary.json) into `out/summary.csv` and `out/summary.json`, item for item in the
/// dataset's order: the same files one unsharded run writes (but for `shard`, which
/// says `merged`, and the provenance of the merging binary).
/// @throws InputError (naming the folder) for a missing or unreadable summary, shards of
/// different datasets, options or shard counts, a shard given twice, a missing shard, or a
/// shard whose items are not its slice.
BatchResult MergeBatchSummaries(const std::vector<std::filesystem::path>& shards, const std::filesystem::path& out);

}  // namespace glide
