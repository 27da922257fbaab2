#include "io/heap.h"

#include <malloc.h>

namespace glide {

void KeepFreedMemory() {
  static constexpr int kTrimThreshold = 1 << 30;  // [bytes]
  static constexpr int kMmapThreshold = 32 << 20;  // [bytes] glibc's largest (DEFAULT_MMAP_THRESHOLD_MAX)
  mallopt(M_TRIM_THRESHOLD, kTrimThreshold);
  mallopt(M_MMAP_THRESHOLD, kMmapThreshold);
}

}  // namespace glide
