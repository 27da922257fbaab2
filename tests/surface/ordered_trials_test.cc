// TryInOrder: fits run several at a time, with the outcome of the loop that tries them one
// after another.

#include <gtest/gtest.h>

#include <tbb/task_arena.h>

#include <atomic>
#include <chrono>
#include <cstddef>
#include <random>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "surface/ordered_trials_internal.h"

namespace glide::internal {
namespace {

// A budget the accepted items spend; an item is affordable while its cost fits in what is
// left, and an accepted item may also give some back (the best candidate's cost can fall), so
// an item unaffordable at a batch's start can become affordable during its replay.
struct Ledger {
  double left = 0.0;
  std::vector<std::string> events;
};

struct Item {
  double cost = 0.0;
  double refund = 0.0;
  bool throws = false;
};

std::vector<Item> RandomItems(unsigned seed, std::size_t n) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> cost(0.0, 4.0);
  std::bernoulli_distribution refund(0.3);
  std::vector<Item> items(n);
  for (auto& item : items) {
    item.cost = cost(rng);
    item.refund = refund(rng) ? cost(rng) : 0.0;
  }
  return items;
}

// The loop TryInOrder stands for.
std::vector<std::string> Sequential(const std::vector<Item>& items, double budget) {
  Ledger ledger{budget, {}};
  for (std::size_t i = 0; i < items.size(); ++i) {
    if (items[i].cost <= ledger.left) {
      ledger.left += items[i].refund - items[i].cost;
      ledger.events.push_back("accept " + std::to_string(i) + " = " + std::to_string(i * i));
    } else {
      ledger.events.push_back("skip " + std::to_string(i));
    }
  }
  return ledger.events;
}

std::vector<std::string> InOrder(const std::vector<Item>& items, double budget, std::atomic<int>* fits = nullptr) {
  Ledger ledger{budget, {}};
  TryInOrder(
      items.size(), [&](std::size_t i) { return items[i].cost <= ledger.left; },
      [&](std::size_t i) {
        if (fits != nullptr) ++*fits;
        if (items[i].throws) throw std::runtime_error("item " + std::to_string(i));
        return i * i;
      },
      [&](std::size_t i, std::size_t result) {
        ledger.left += items[i].refund - items[i].cost;
        ledger.events.push_back("accept " + std::to_string(i) + " = " + std::to_string(result));
      },
      [&](std::size_t i) { ledger.events.push_back("skip " + std::to_string(i)); });
  return ledger.events;
}

TEST(OrderedTrials, AcceptsAndSkipsExactlyAsTheLoopOneAfterAnother) {
  for (int width : {1, 2, 4}) {
    tbb::task_arena arena(width);
    arena.execute([&] {
      for (unsigned seed = 1; seed <= 200; ++seed) {
        const std::vector<Item> items = RandomItems(seed, 12);
        const double budget = 2.0 + seed % 9;
        EXPECT_EQ(InOrder(items, budget), Sequential(items, budget)) << "seed " << seed << ", width " << width;
      }
    });
  }
}

TEST(OrderedTrials, FitsSeveralAtOnceWhenTheMachineHasTheCores) {
  if (std::thread::hardware_concurrency() < 2) GTEST_SKIP() << "one core: nothing runs at once";
  tbb::task_arena arena(2);
  // Each fit waits (up to 20 s) for the other to start: both start only if they run at once.
  std::atomic<int> started = 0;
  std::atomic<bool> met = true;
  arena.execute([&] {
    TryInOrder(
        2, [](std::size_t) { return true; },
        [&](std::size_t) {
          ++started;
          const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(20);
          while (started.load() < 2 && std::chrono::steady_clock::now() < deadline) {
            std::this_thread::sleep_for(std::chrono::milliseconds(1));
          }
          if (started.load() < 2) met = false;
          return 0;
        },
        [](std::size_t, int) {}, [](std::size_t) {});
  });
  EXPECT_EQ(started.load(), 2);
  EXPECT_TRUE(met.load()) << "the two fits ran one after the other";
}

TEST(OrderedTrials, AnErrorIsTheFirstTheLoopWouldMeetAndOnlyIfItReachesIt) {
  tbb::task_arena arena(2);
  arena.execute([&] {
    // Items 1 and 2 throw; the loop reaches item 1 first.
    std::vector<Item> items(4, Item{1.0, 0.0, false});
    items[1].throws = items[2].throws = true;
    try {
      InOrder(items, 10.0);
      ADD_FAILURE() << "expected item 1's error";
    } catch (const std::runtime_error& e) {
      EXPECT_STREQ(e.what(), "item 1");
    }
    // Item 1 throws but becomes unaffordable once item 0 is accepted: the loop skips it, so
    // its error (a speculative fit's) is never raised.
    std::vector<Item> spent = {{1.5, 0.0, false}, {1.0, 0.0, true}, {0.1, 0.0, false}};
    std::atomic<int> fits = 0;
    EXPECT_EQ(InOrder(spent, 2.0, &fits), Sequential(spent, 2.0));
    EXPECT_GE(fits.load(), 2);
  });
}

}  // namespace
}  // namespace glide::internal
