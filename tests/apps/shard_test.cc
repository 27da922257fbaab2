// Shard arithmetic of `glide process --shard`: balanced, deterministic, independent of the
// order a folder listing returns, and the scheduler environments (Slurm arrays, Kubernetes
// Indexed Jobs).
#include "apps/pipeline/shard.h"

#include <algorithm>
#include <map>
#include <random>
#include <set>

#include <fmt/format.h>
#include <gtest/gtest.h>

#include "io/error.h"

namespace glide {
namespace {

std::vector<std::string> Names(int n) {
  std::vector<std::string> names;
  for (int i = 0; i < n; ++i) names.push_back(fmt::format("capture_{:03d}", (i * 37) % n));  // not in sorted order
  return names;
}

std::vector<std::string> ShardNames(const std::vector<std::string>& names, const Shard& shard) {
  std::vector<std::string> picked;
  for (std::size_t p : ShardPositions(names, shard)) picked.push_back(names[p]);
  std::sort(picked.begin(), picked.end());
  return picked;
}

EnvironmentLookup Env(std::map<std::string, std::string> vars) {
  return [vars](const std::string& name) -> std::optional<std::string> {
    const auto it = vars.find(name);
    if (it == vars.end()) return std::nullopt;
    return it->second;
  };
}

TEST(ShardArithmetic, ShardsCoverEveryItemOnceAndDifferInSizeByAtMostOne) {
  for (int n_items : {0, 1, 5, 12, 13, 100}) {
    for (int count : {1, 2, 3, 7, 16}) {
      const auto names = Names(n_items);
      std::multiset<std::string> seen;
      std::size_t smallest = names.size(), largest = 0;
      for (int index = 0; index < count; ++index) {
        const auto positions = ShardPositions(names, {index, count, ""});
        EXPECT_TRUE(std::is_sorted(positions.begin(), positions.end()));
        smallest = std::min(smallest, positions.size());
        largest = std::max(largest, positions.size());
        for (std::size_t p : positions) seen.insert(names[p]);
      }
      EXPECT_EQ(seen, std::multiset<std::string>(names.begin(), names.end())) << n_items << " items, " << count;
      EXPECT_LE(largest - smallest, 1u) << n_items << " items in " << count << " shards";
    }
  }
}

TEST(ShardArithmetic, AssignmentIsTheSortedNamesDealtRoundRobin) {
  const std::vector<std::string> names = {"d", "a", "c", "b", "e"};
  EXPECT_EQ(ShardNames(names, {0, 2, ""}), (std::vector<std::string>{"a", "c", "e"}));
  EXPECT_EQ(ShardNames(names, {1, 2, ""}), (std::vector<std::string>{"b", "d"}));
}

TEST(ShardArithmetic, AssignmentDoesNotDependOnTheListingOrder) {
  auto names = Names(50);
  std::mt19937 rng(3);
  std::vector<std::vector<std::string>> first;
  for (int index = 0; index < 4; ++index) first.push_back(ShardNames(names, {index, 4, ""}));
  for (int trial = 0; trial < 5; ++trial) {
    std::shuffle(names.begin(), names.end(), rng);
    for (int index = 0; index < 4; ++index) EXPECT_EQ(ShardNames(names, {index, 4, ""}), first[index]) << trial;
  }
}

TEST(ShardArithmetic, ItemListHashIsStableAndOrderFree) {
  const std::vector<std::string> a = {"x\tcapture\t10", "y\tcontacts\t20"};
  const std::vector<std::string> b = {"y\tcontacts\t20", "x\tcapture\t10"};
  EXPECT_EQ(ItemListHash(a), ItemListHash(b));
  EXPECT_EQ(ItemListHash(a).size(), 16u);
  EXPECT_NE(ItemListHash(a), ItemListHash({"x\tcapture\t10", "y\tcontacts\t21"}));
  EXPECT_EQ(ItemListHash({}), "cbf29ce484222325");  // FNV-1a 64 offset basis: the same on every machine
}

TEST(ShardArithmetic, ParseShardTakesIOverNFromZero) {
  const Shard shard = ParseShard("2/5");
  EXPECT_EQ(shard.index, 2);
  EXPECT_EQ(shard.count, 5);
  EXPECT_TRUE(shard.sharded());
  EXPECT_FALSE(ParseShard("0/1").sharded());
  for (const char* bad : {"5/5", "-1/3", "1", "a/3", "1/0", "1/3x", "", "/"}) {
    EXPECT_THROW(ParseShard(bad), InputError) << bad;
  }
}

TEST(ShardArithmetic, SlurmArrayIdsCountFromTheArraysFirstIdAndStep) {
  // --array=0-3
  auto shard = ShardFromEnvironment(Env({{"SLURM_ARRAY_TASK_ID", "2"}, {"SLURM_ARRAY_TASK_COUNT", "4"}}));
  ASSERT_TRUE(shard);
  EXPECT_EQ(shard->index, 2);
  EXPECT_EQ(shard->count, 4);
  EXPECT_EQ(shard->source, "SLURM_ARRAY_TASK_ID");
  // --array=1-4: ids 1..4 are shards 0..3
  shard = ShardFromEnvironment(
      Env({{"SLURM_ARRAY_TASK_ID", "1"}, {"SLURM_ARRAY_TASK_COUNT", "4"}, {"SLURM_ARRAY_TASK_MIN", "1"}}));
  ASSERT_TRUE(shard);
  EXPECT_EQ(shard->index, 0);
  shard = ShardFromEnvironment(
      Env({{"SLURM_ARRAY_TASK_ID", "4"}, {"SLURM_ARRAY_TASK_COUNT", "4"}, {"SLURM_ARRAY_TASK_MIN", "1"}}));
  EXPECT_EQ(shard->index, 3);
  // --array=10-16:2: ids 10, 12, 14, 16
  shard = ShardFromEnvironment(Env({{"SLURM_ARRAY_TASK_ID", "14"},
                                    {"SLURM_ARRAY_TASK_COUNT", "4"},
                                    {"SLURM_ARRAY_TASK_MIN", "10"},
                                    {"SLURM_ARRAY_TASK_STEP", "2"}}));
  EXPECT_EQ(shard->index, 2);
  EXPECT_EQ(shard->count, 4);
  // A count given on the command line wins over the array's.
  shard = ShardFromEnvironment(Env({{"SLURM_ARRAY_TASK_ID", "1"}, {"SLURM_ARRAY_TASK_COUNT", "4"}}), 2);
  EXPECT_EQ(shard->count, 2);
  // An id past the count (e.g. --array=0-3,9) or a non-number is refused.
  EXPECT_THROW(ShardFromEnvironment(Env({{"SLURM_ARRAY_TASK_ID", "9"}, {"SLURM_ARRAY_TASK_COUNT", "5"}})), InputError);
  EXPECT_THROW(ShardFromEnvironment(Env({{"SLURM_ARRAY_TASK_ID", "x"}, {"SLURM_ARRAY_TASK_COUNT", "4"}})), InputError);
  EXPECT_THROW(ShardFromEnvironment(Env({{"SLURM_ARRAY_TASK_ID", "1"}})), InputError);
}

TEST(ShardArithmetic, KubernetesCompletionIndexNeedsTheCount) {
  auto shard = ShardFromEnvironment(Env({{"JOB_COMPLETION_INDEX", "3"}}), 4);
  ASSERT_TRUE(shard);
  EXPECT_EQ(shard->index, 3);
  EXPECT_EQ(shard->count, 4);
  EXPECT_EQ(shard->source, "JOB_COMPLETION_INDEX");
  EXPECT_THROW(ShardFromEnvironment(Env({{"JOB_COMPLETION_INDEX", "3"}})), InputError);
  EXPECT_THROW(ShardFromEnvironment(Env({{"JOB_COMPLETION_INDEX", "4"}}), 4), InputError);
}

TEST(ShardArithmetic, NoSchedulerVariablesMeansNoShard) {
  EXPECT_FALSE(ShardFromEnvironment(Env({})));
  EXPECT_FALSE(ShardFromEnvironment(Env({{"SLURM_JOB_ID", "77"}})));  // a job, not an array
}

}  // namespace
}  // namespace glide
