#pragma once
// Shards of a dataset (`glide process --shard I/N`): which items the I-th of N runs take,
// and where I and N come from when a scheduler starts the runs (Slurm job arrays,
// Kubernetes Indexed Jobs).

#include <cstddef>
#include <functional>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace glide {

struct Shard {
  int index = 0;  // 0 .. count - 1
  int count = 1;
  std::string source;  // where it came from: "--shard", "SLURM_ARRAY_TASK_ID", "JOB_COMPLETION_INDEX", or "" (none)

  [[nodiscard]] bool sharded() const { return count > 1; }
  friend bool operator==(const Shard& a, const Shard& b) { return a.index == b.index && a.count == b.count; }
};

/// "I/N" with 0 <= I < N (I counts from 0, as Slurm array ids minus the array's first id
/// and Kubernetes completion indexes do). @throws InputError naming `what`.
Shard ParseShard(const std::string& text, const std::string& what = "--shard");

/// Looks a variable up; nullopt when it is not set. (std::getenv in the CLI, a map in tests.)
using EnvironmentLookup = std::function<std::optional<std::string>(const std::string& name)>;

/// The shard the scheduler's environment says this run is, or nullopt (one run for the
/// whole dataset):
/// - Slurm job array: SLURM_ARRAY_TASK_ID and SLURM_ARRAY_TASK_COUNT, the index being
///   (SLURM_ARRAY_TASK_ID - SLURM_ARRAY_TASK_MIN) / SLURM_ARRAY_TASK_STEP (MIN 0 and
///   STEP 1 when unset), so `--array=1-8` and `--array=0-14:2` both give 0 .. count-1;
///   `count` (when > 0) overrides SLURM_ARRAY_TASK_COUNT.
/// - Kubernetes Indexed Job: JOB_COMPLETION_INDEX, with the count from `count` (the Job's
///   `completions`: Kubernetes does not export it), which is then required.
/// Slurm wins when both are set. @throws InputError for values that are not numbers, an
/// index outside 0 .. count-1, or JOB_COMPLETION_INDEX without a count.
std::optional<Shard> ShardFromEnvironment(const EnvironmentLookup& env, int count = 0);

/// The positions (into `names`, any order) of the items of `shard`: the names are sorted
/// and the k-th in that order belongs to shard k mod N. Shards therefore differ in size by
/// at most one, and the assignment depends only on the set of names, not on the order a
/// folder listing returns them in. The positions are in increasing order.
std::vector<std::size_t> ShardPositions(const std::vector<std::string>& names, const Shard& shard);

/// A stable identity of an item list: FNV-1a 64 of the sorted lines (each followed by a
/// newline), as 16 hex digits. Equal on every machine for the same lines in any order.
std::string ItemListHash(std::vector<std::string> lines);

}  // namespace glide
