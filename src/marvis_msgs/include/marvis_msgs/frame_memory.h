// Memory for a graph that allocates images every frame. glibc returns freed memory at the top
// of a heap to the kernel once more than a few hundred kB are free (and serves large blocks
// with mmap), so the next frame's images fault fresh, zeroed pages in again: in the live AR
// chain that was a third of the process's CPU and tripled its latency (bench-ar: p95 114 ->
// 30 ms). Called by every MARVIS nodelet when it loads; it keeps freed memory in the process
// for reuse (its peak stays resident). Process-wide, once.
#pragma once

#include <malloc.h>

#include <mutex>

namespace marvis_msgs {

inline void keepFreedMemoryForReuse() {
  static std::once_flag once;
  std::call_once(once, [] {
    mallopt(M_TRIM_THRESHOLD, 512 << 20);  // return memory to the kernel only beyond 512 MB free
    mallopt(M_MMAP_THRESHOLD, 32 << 20);   // images come from the heaps, not from fresh mmaps
  });
}

}  // namespace marvis_msgs
