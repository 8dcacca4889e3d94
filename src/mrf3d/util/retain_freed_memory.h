#pragma once
// Keeps freed heap memory mapped for reuse. glibc returns large blocks (≥ its dynamic mmap threshold) and the top of
// the heap to the kernel on free, so a loop that allocates and frees the same tens of MB per iteration (indexed
// EPLL: candidate lists, sparse cost volumes, scores) pays a page fault and a page clear per 4 KB every time
// (≈ 40 k faults, 5 % of the CPU time of a 512² denoising). Called once at the start of the CLI and the benchmark.
// No effect on other C libraries.
#if defined(__GLIBC__)
#include <malloc.h>
#endif

namespace mrf3d {

// Blocks up to 32 MB (glibc's largest mmap threshold) come from the heap, and up to 256 MB of free heap top stay
// mapped. Returns false where the C library refused (or is not glibc).
inline bool retain_freed_memory() {
#if defined(__GLIBC__)
  return mallopt(M_MMAP_THRESHOLD, 32 * 1024 * 1024) == 1 && mallopt(M_TRIM_THRESHOLD, 256 * 1024 * 1024) == 1;
#else
  return false;
#endif
}

}  // namespace mrf3d
