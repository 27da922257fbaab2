// ScopedFlushToZero: denormals flush to zero inside the scope, and the thread's mode is back
// as it was after it, nested or not.

#include <cfloat>
#include <thread>

#include <gtest/gtest.h>

#include "io/floating_point.h"

namespace glide {
namespace {

// Half the smallest normal float, computed at run time (the volatile read keeps the compiler
// from folding it): a denormal unless flushed.
float HalfSmallestNormal(float smallest) {
  volatile float x = smallest;
  return x * 0.5f;
}

TEST(ScopedFlushToZero, FlushesInsideTheScopeAndRestoresTheThreadsMode) {
#ifndef GLIDE_HAVE_MXCSR
  GTEST_SKIP() << "no MXCSR on this target";
#else
  std::thread([] {  // a new thread: the IEEE default, denormals kept
    EXPECT_GT(HalfSmallestNormal(FLT_MIN), 0.0f);
    const unsigned before = internal::ReadMxcsr();
    {
      const ScopedFlushToZero outer;
      EXPECT_EQ(HalfSmallestNormal(FLT_MIN), 0.0f);
      {
        const ScopedFlushToZero inner;
        EXPECT_EQ(HalfSmallestNormal(FLT_MIN), 0.0f);
      }
      EXPECT_EQ(HalfSmallestNormal(FLT_MIN), 0.0f);  // the inner guard restored the outer's mode
    }
    EXPECT_EQ(internal::ReadMxcsr(), before);
    EXPECT_GT(HalfSmallestNormal(FLT_MIN), 0.0f);
  }).join();
#endif
}

}  // namespace
}  // namespace glide
