#pragma once
// How the C allocator hands memory back. By default glibc returns the top
// of its heap to the system once free and maps large blocks separately, so
// a query's big temporaries (attention scores, voxel keys: megabytes) are
// faulted in again, page by page, on every query. Keeping freed memory in
// the process up to a bound removes that (docs/RESULTS.md, "Kept memory":
// 3% of a query on a quiet machine, a quarter with the other core busy);
// the cost is a resident size that stays near its peak.
#include <cstddef>
#include <string>

namespace cairn {

inline constexpr size_t kMaxKeepFreedMb = 1024;  // mallopt takes an int of bytes

struct AllocatorConfig {
  // Freed memory kept for reuse before glibc trims its heap, at most
  // kMaxKeepFreedMb (0: glibc's defaults, nothing changed). Blocks up to
  // 32 MiB then come from the heap too, instead of fresh mappings.
  size_t keep_freed_mb = 512;
};

// Applies the configuration to this process (before threads start). Returns
// an empty string, or what could not be set (e.g. not glibc).
std::string ConfigureAllocator(const AllocatorConfig& config = {});

}  // namespace cairn
