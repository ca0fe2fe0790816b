/*
 * pcl_pbmh: the memory this process can get (see process_memory.h).
 */
#include <pcl_pbmh/process_memory.h>

#include <cstdio>
#include <fstream>
#include <stdexcept>

#include <sys/resource.h>
#include <unistd.h>

namespace pcl_pbmh {

std::size_t
processMemoryBytes()
{
  double total = 0.0; // 0: unknown so far
  const auto lower = [&total](double value) {
    if (value > 0.0 && (total == 0.0 || value < total))
      total = value;
  };
  const long pages = ::sysconf(_SC_PHYS_PAGES);
  const long page_size = ::sysconf(_SC_PAGE_SIZE);
  if (pages > 0 && page_size > 0)
    lower(static_cast<double>(pages) * static_cast<double>(page_size));
  // "max" (cgroup v2, no limit) does not parse; v1 reports "no limit" as a huge number, which the
  // minimum ignores.
  for (const char* file : {"/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory/memory.limit_in_bytes"}) {
    std::ifstream in(file);
    double value = 0.0;
    if (in >> value)
      lower(value);
  }
  for (const int resource : {RLIMIT_AS, RLIMIT_DATA}) {
    struct rlimit limit;
    if (::getrlimit(resource, &limit) == 0 && limit.rlim_cur != RLIM_INFINITY)
      lower(static_cast<double>(limit.rlim_cur));
  }
  return static_cast<std::size_t>(total);
}

std::string
memoryShortfall(double bytes, const std::string& what, const std::string& advice)
{
  const std::size_t available = processMemoryBytes();
  if (available == 0 || !(bytes > static_cast<double>(available)))
    return std::string();
  const double gib = 1024.0 * 1024.0 * 1024.0;
  char amounts[160];
  std::snprintf(amounts, sizeof(amounts), " would take %.1f GiB, more than the %.1f GiB this process can get", bytes / gib,
                static_cast<double>(available) / gib);
  return what + amounts + " (physical memory, cgroup or ulimit): " + advice;
}

void
requireMemory(double bytes, const std::string& what, const std::string& advice)
{
  const std::string shortfall = memoryShortfall(bytes, what, advice);
  if (!shortfall.empty())
    throw std::length_error(shortfall);
}

} // namespace pcl_pbmh
