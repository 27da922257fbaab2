#pragma once
// Fits tried one after another, with the outcome of trying them one after another, run as
// many at a time as the machine has cores.
//
// auto's search and its fine level try candidates in a fixed order, and whether a candidate
// runs at all depends on the work the ones before it spent (the deterministic budget). Run
// in order, that is the loop
//
//   for i in 0..count-1:  if affordable(i): accept(i, fit(i))  else: skip(i)
//
// where affordable reads the state that accept changes. TryInOrder gives the same calls to
// accept and skip, in the same order, with the same results, but fits a batch at once: the
// next item, and each later one that is affordable in the state before the batch, up to
// tbb::this_task_arena::max_concurrency() fits. The batch is then replayed in order with
// affordable asked again: an item that is no longer affordable is skipped (its fit was
// wasted work, never a different outcome), and one that has become affordable without having
// been fitted ends the replay; the next batch starts there. With one core, or with count 1,
// it is the loop itself.
//
// fit must be safe to call from several threads at once and must not change the state that
// affordable reads. An exception from a fit is rethrown when the replay reaches that item (so
// the error is the one the loop would have met first).

#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <cstddef>
#include <exception>
#include <optional>
#include <type_traits>
#include <utility>
#include <vector>

namespace glide::internal {

template <class Affordable, class Fit, class Accept, class Skip>
void TryInOrder(std::size_t count, Affordable&& affordable, Fit&& fit, Accept&& accept, Skip&& skip) {
  using Result = std::invoke_result_t<Fit&, std::size_t>;
  const auto width = static_cast<std::size_t>(std::max(1, tbb::this_task_arena::max_concurrency()));
  std::size_t next = 0;
  while (next < count) {
    if (!affordable(next)) {
      skip(next++);
      continue;
    }
    // The batch: `next`, then each later item affordable now, up to `width` fits.
    std::vector<std::size_t> fitted{next};
    for (std::size_t j = next + 1; j < count && fitted.size() < width; ++j) {
      if (affordable(j)) fitted.push_back(j);
    }
    std::vector<std::optional<Result>> results(fitted.size());
    std::vector<std::exception_ptr> errors(fitted.size());
    const auto run = [&](std::size_t k) {
      try {
        results[k].emplace(fit(fitted[k]));
      } catch (...) {
        errors[k] = std::current_exception();
      }
    };
    if (fitted.size() == 1) {
      run(0);
    } else {
      tbb::parallel_for(std::size_t{0}, fitted.size(), run);
    }
    // Replay in order.
    std::size_t k = 0;
    std::size_t i = next;
    const std::size_t end = fitted.back() + 1;
    for (; i < end; ++i) {
      const bool have = k < fitted.size() && fitted[k] == i;
      if (!affordable(i)) {
        skip(i);
      } else if (!have) {
        break;  // affordable now, not fitted: the next batch starts here
      } else {
        if (errors[k]) std::rethrow_exception(errors[k]);
        accept(i, std::move(*results[k]));
      }
      if (have) ++k;
    }
    next = i;
  }
}

}  // namespace glide::internal
