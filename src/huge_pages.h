/*
 * pcl_pbmh (internal): a hint for transparent huge pages on large, freshly allocated arrays.
 *
 * Why: on the benchmark VM every first touch of a 4 KiB page is a page fault, about 1 s per GiB
 * with 2 threads; arrays that are written once in full (S's storage, its reordered copy) fault far
 * less with 2 MiB pages (a 3.4 GiB array: 3.1 s to first touch with MADV_HUGEPAGE, 8.0 s
 * without; THP in "madvise" mode there). A hint only: without THP, or off Linux, nothing changes.
 */
#pragma once

#include <cstddef>
#include <cstdint>

#if defined(__linux__)
#include <sys/mman.h>
#endif

namespace pcl_pbmh {
namespace detail {

/// Ask for huge pages on the whole 2 MiB pages inside [data, data + bytes), which must not have
/// been touched yet (pages already backed keep their size).
inline void
adviseHugePages(void* data, std::size_t bytes)
{
#if defined(__linux__) && defined(MADV_HUGEPAGE)
  const std::uintptr_t huge = std::uintptr_t(1) << 21;
  const std::uintptr_t begin = (reinterpret_cast<std::uintptr_t>(data) + huge - 1) & ~(huge - 1);
  const std::uintptr_t end = (reinterpret_cast<std::uintptr_t>(data) + bytes) & ~(huge - 1);
  if (end > begin)
    madvise(reinterpret_cast<void*>(begin), end - begin, MADV_HUGEPAGE);
#else
  (void)data;
  (void)bytes;
#endif
}

} // namespace detail
} // namespace pcl_pbmh
