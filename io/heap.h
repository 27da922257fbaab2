#pragma once
// How the process hands freed memory back to the kernel.

namespace glide {

/// Keeps freed memory with the process instead of returning it to the kernel at every free:
/// glibc's trim threshold at 1 GiB and its mmap threshold at 32 MiB (its largest), set with
/// mallopt. A fit frees libsvm's kernel cache (up to 200 MB, allocated column by column) after
/// every candidate, and glibc would hand the top of the heap back each time, so the next
/// candidate page-faults all of it in again: on the bundled mirror `glide fit` spends 9 % less
/// CPU with the heap kept (farm-bench, 3 runs, 2-core EPYC: 4.31 -> 3.92 s), with the same
/// peak memory. glide calls it at start-up; a long-running caller that wants memory back
/// between jobs calls malloc_trim(0) (glide process's workers do, after each item).
void KeepFreedMemory();

}  // namespace glide
