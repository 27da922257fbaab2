#pragma once
// The calling thread's floating-point mode, set for a scope.
//
// x86 keeps flush-to-zero (FTZ: a result that would be denormal is 0) and
// denormals-are-zero (DAZ: a denormal operand reads as 0) in MXCSR, one register per
// thread. Embree asks for both on every thread that queries it (denormals slow its
// traversal), and the SVR fit runs with both so that its model does not depend on the
// caller's thread. Setting them for good would change every later computation on that
// thread, so glide sets them only for the calls that need them, with this guard.

#if defined(__SSE2__) || defined(__x86_64__)
#include <pmmintrin.h>
#include <xmmintrin.h>
#define GLIDE_HAVE_MXCSR 1
#endif

namespace glide {
namespace internal {

// FTZ | DAZ in MXCSR, and the register itself (0 and no-ops without MXCSR).
#ifdef GLIDE_HAVE_MXCSR
inline constexpr unsigned kFlushToZeroBits = _MM_FLUSH_ZERO_ON | _MM_DENORMALS_ZERO_ON;
inline unsigned ReadMxcsr() noexcept { return _mm_getcsr(); }
inline void WriteMxcsr(unsigned mxcsr) noexcept { _mm_setcsr(mxcsr); }
#else
inline constexpr unsigned kFlushToZeroBits = 0;
inline unsigned ReadMxcsr() noexcept { return 0; }
inline void WriteMxcsr(unsigned) noexcept {}
#endif

}  // namespace internal

/// Switches FTZ and DAZ on for the calling thread while it lives, and restores the whole
/// MXCSR the thread had (modes and status flags) when it ends. Free: no allocation, no
/// throw; a no-op on targets without MXCSR. Bound to its thread and scope: neither
/// copyable nor movable.
class ScopedFlushToZero {
 public:
  ScopedFlushToZero() noexcept : saved_(internal::ReadMxcsr()) {
    if ((saved_ | internal::kFlushToZeroBits) != saved_) internal::WriteMxcsr(saved_ | internal::kFlushToZeroBits);
  }
  ~ScopedFlushToZero() { internal::WriteMxcsr(saved_); }
  ScopedFlushToZero(const ScopedFlushToZero&) = delete;
  ScopedFlushToZero& operator=(const ScopedFlushToZero&) = delete;
  ScopedFlushToZero(ScopedFlushToZero&&) = delete;
  ScopedFlushToZero& operator=(ScopedFlushToZero&&) = delete;

 private:
  unsigned saved_;
};

}  // namespace glide
