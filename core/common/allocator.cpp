#include "common/allocator.h"

#if defined(__GLIBC__)
#include <malloc.h>
#endif

namespace cairn {

std::string ConfigureAllocator(const AllocatorConfig& config) {
  if (config.keep_freed_mb == 0) return {};
  if (config.keep_freed_mb > kMaxKeepFreedMb)
    return "keep_freed_mb " + std::to_string(config.keep_freed_mb) + " is over " + std::to_string(kMaxKeepFreedMb);
#if defined(__GLIBC__)
  constexpr int kMaxMmapThreshold = 32 << 20;  // glibc's upper bound for M_MMAP_THRESHOLD on 64-bit
  if (mallopt(M_MMAP_THRESHOLD, kMaxMmapThreshold) != 1) return "mallopt(M_MMAP_THRESHOLD) was refused";
  if (mallopt(M_TRIM_THRESHOLD, static_cast<int>(config.keep_freed_mb << 20)) != 1)
    return "mallopt(M_TRIM_THRESHOLD) was refused";
  return {};
#else
  return "not glibc: the allocator keeps its own defaults";
#endif
}

}  // namespace cairn
