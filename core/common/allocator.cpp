#include "common/allocator.h"

#if defined(__GLIBC__)
#include <malloc.h>
#endif

namespace cairn {

std::string ConfigureAllocator(const AllocatorConfig& config) {
  if (config.keep_freed_mb == 0) return {};
#if defined(__GLIBC__)
  constexpr int kMaxMmapThreshold = 32 << 20;  // glibc's upper bound for M_MMAP_THRESHOLD on 64-bit
  if (mallopt(M_MMAP_THRESHOLD, kMaxMmapThreshold) != 1) return "mallopt(M_MMAP_THRESHOLD) was refused";
  const size_t bytes = config.keep_freed_mb << 20;
  if (mallopt(M_TRIM_THRESHOLD, bytes > static_cast<size_t>(1 << 30) ? (1 << 30) : static_cast<int>(bytes)) != 1)
    return "mallopt(M_TRIM_THRESHOLD) was refused";
  return {};
#else
  return "not glibc: the allocator keeps its own defaults";
#endif
}

}  // namespace cairn
