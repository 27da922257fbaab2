#include "apps/pipeline/shard.h"

#include <algorithm>
#include <cerrno>
#include <cstdint>
#include <cstdlib>
#include <numeric>

#include <fmt/format.h>

#include "io/error.h"

namespace glide {
namespace {

// A whole decimal number (optional sign, nothing else), or nullopt.
std::optional<long long> ParseInteger(const std::string& text) {
  if (text.empty()) return std::nullopt;
  errno = 0;
  char* end = nullptr;
  const long long value = std::strtoll(text.c_str(), &end, 10);
  if (errno != 0 || end != text.c_str() + text.size() || text.find_first_of(" \t") != std::string::npos) {
    return std::nullopt;
  }
  return value;
}

long long RequireInteger(const std::string& name, const std::string& value) {
  const auto parsed = ParseInteger(value);
  if (!parsed) throw InputError(fmt::format("{}: '{}' is not a whole number", name, value));
  return *parsed;
}

Shard Checked(long long index, long long count, const std::string& what, std::string source) {
  if (count < 1 || count > 1000000) {
    throw InputError(fmt::format("{}: shard count {} is not between 1 and 1000000", what, count));
  }
  if (index < 0 || index >= count) {
    throw InputError(fmt::format("{}: shard index {} is outside 0..{} (indexes count from 0)", what, index, count - 1));
  }
  return {static_cast<int>(index), static_cast<int>(count), std::move(source)};
}

}  // namespace

Shard ParseShard(const std::string& text, const std::string& what) {
  const auto slash = text.find('/');
  const auto index = slash == std::string::npos ? std::nullopt : ParseInteger(text.substr(0, slash));
  const auto count = slash == std::string::npos ? std::nullopt : ParseInteger(text.substr(slash + 1));
  if (!index || !count) {
    throw InputError(fmt::format("{}: '{}' is not I/N (e.g. 0/4: the first of four shards)", what, text));
  }
  return Checked(*index, *count, what, what);
}

std::optional<Shard> ShardFromEnvironment(const EnvironmentLookup& env, int count) {
  if (const auto id = env("SLURM_ARRAY_TASK_ID")) {
    const long long task = RequireInteger("SLURM_ARRAY_TASK_ID", *id);
    const long long min =
        env("SLURM_ARRAY_TASK_MIN") ? RequireInteger("SLURM_ARRAY_TASK_MIN", *env("SLURM_ARRAY_TASK_MIN")) : 0;
    const long long step =
        env("SLURM_ARRAY_TASK_STEP") ? RequireInteger("SLURM_ARRAY_TASK_STEP", *env("SLURM_ARRAY_TASK_STEP")) : 1;
    long long n = count;
    if (n <= 0) {
      const auto total = env("SLURM_ARRAY_TASK_COUNT");
      if (!total) {
        throw InputError("SLURM_ARRAY_TASK_ID is set but SLURM_ARRAY_TASK_COUNT is not (give --shard-count N)");
      }
      n = RequireInteger("SLURM_ARRAY_TASK_COUNT", *total);
    }
    if (step < 1) throw InputError(fmt::format("SLURM_ARRAY_TASK_STEP: {} is not a positive step", step));
    if ((task - min) % step != 0) {
      throw InputError(fmt::format(
          "SLURM_ARRAY_TASK_ID: {} is not SLURM_ARRAY_TASK_MIN {} plus a multiple of the step {}", task, min, step));
    }
    return Checked((task - min) / step, n, "SLURM_ARRAY_TASK_ID", "SLURM_ARRAY_TASK_ID");
  }
  if (const auto index = env("JOB_COMPLETION_INDEX")) {
    if (count <= 0) {
      throw InputError("JOB_COMPLETION_INDEX is set: give the Job's completions as --shard-count N");
    }
    return Checked(RequireInteger("JOB_COMPLETION_INDEX", *index), count, "JOB_COMPLETION_INDEX",
                   "JOB_COMPLETION_INDEX");
  }
  return std::nullopt;
}

std::vector<std::size_t> ShardPositions(const std::vector<std::string>& names, const Shard& shard) {
  std::vector<std::size_t> order(names.size());
  std::iota(order.begin(), order.end(), std::size_t{0});
  std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return names[a] < names[b]; });
  std::vector<std::size_t> mine;
  for (std::size_t k = static_cast<std::size_t>(shard.index); k < order.size();
       k += static_cast<std::size_t>(shard.count)) {
    mine.push_back(order[k]);
  }
  std::sort(mine.begin(), mine.end());
  return mine;
}

std::string ItemListHash(std::vector<std::string> names) {
  std::sort(names.begin(), names.end());
  std::uint64_t hash = 0xcbf29ce484222325ULL;
  auto mix = [&](unsigned char c) {
    hash ^= c;
    hash *= 0x100000001b3ULL;
  };
  for (const auto& name : names) {
    for (char c : name) mix(static_cast<unsigned char>(c));
    mix('\n');
  }
  return fmt::format("{:016x}", hash);
}

}  // namespace glide
