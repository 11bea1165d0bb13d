// Memory for a graph that allocates images every frame. glibc returns freed memory at the top
// of a heap to the kernel once more than a few hundred kB are free (and serves large blocks
// with mmap), so the next frame's images fault fresh, zeroed pages in again: in the live AR
// chain that was a third of the process's CPU and tripled its latency (bench-ar: p95 114 ->
// 30 ms). Called by every MARVIS nodelet when it loads; it keeps freed memory in the process
// for reuse. Process-wide, once.
//
// Kept memory must not grow with time, though (soak_chain.test). Two bounds:
// - Few arenas. glibc opens up to 8 per core as threads contend, and each keeps its own free
//   memory: the manager of the whole graph grew for 25 minutes of the hour's soak (435 -> 640
//   MB) and stalled once; with 2 arenas, 10 minutes ran at 30 images/s without a stall.
// - A periodic trim. Free memory between live blocks is never at a heap's top, so it stayed
//   resident after every transient peak (a backlog, a model being saved): the manager rose in
//   steps of ~40 MB. malloc_trim(0) every 30 s hands whole free pages back; the pages of one
//   frame then fault in again once per 30 s, not every frame (soak, 4 min after the warm-up:
//   +63 MB with a 64 MB trim threshold instead, -1 MB with this).
#pragma once

#include <malloc.h>

#include <chrono>
#include <mutex>
#include <thread>

namespace marvis_msgs {

constexpr int kMallocArenas = 2;
constexpr int kTrimThresholdMb = 512;  // what a heap's top keeps for the next frames
constexpr int kTrimPeriodS = 30;

inline void keepFreedMemoryForReuse() {
  static std::once_flag once;
  std::call_once(once, [] {
    mallopt(M_TRIM_THRESHOLD, kTrimThresholdMb << 20);
    mallopt(M_MMAP_THRESHOLD, 32 << 20);  // images come from the heaps, not from fresh mmaps
    mallopt(M_ARENA_MAX, kMallocArenas);
    std::thread([] {
      for (;;) {
        std::this_thread::sleep_for(std::chrono::seconds(kTrimPeriodS));
        malloc_trim(0);
      }
    }).detach();
  });
}

}  // namespace marvis_msgs
