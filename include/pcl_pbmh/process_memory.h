/*
 * pcl_pbmh: how much memory this process can get, and a check that an allocation fits in it.
 */
#pragma once

#include <cstddef>
#include <string>

namespace pcl_pbmh {

/** \brief The most memory, in bytes, this process can get: the smallest of the physical memory
 *  (sysconf), the memory cgroup's limit (v2 memory.max, else v1 memory.limit_in_bytes; containers)
 *  and the address-space and data-segment limits (setrlimit RLIMIT_AS / RLIMIT_DATA, `ulimit -v`).
 *  0 if none of them can be read. Read afresh on each call (a few small files).
 *
 *  Why: Linux overcommits, so an array larger than memory is not refused by malloc; the process is
 *  killed by the OOM killer (SIGKILL, no message) once it writes the pages. Code that knows an
 *  allocation's exact size before making it (the operators' count passes) compares it with this
 *  and refuses with a message instead (requireMemory). */
std::size_t
processMemoryBytes();

/** \brief Why an allocation of `bytes` cannot succeed, or "" if it fits in processMemoryBytes()
 *  (or that is unknown, i.e. 0). The message reads "<what> would take X GiB, more than the Y GiB this
 *  process can get (physical memory, cgroup or ulimit): <advice>".
 *  \param[in] bytes  size of the allocation about to be made, in bytes (a double, so that a product
 *                    of counts cannot wrap)
 *  \param[in] what   what is being allocated, e.g. "the operator's 812345678 nonzeros"
 *  \param[in] advice what the caller can change, e.g. "use a smaller t or delta" */
std::string
memoryShortfall(double bytes, const std::string& what, const std::string& advice);

/** \brief Throws std::length_error with memoryShortfall()'s message if `bytes` does not fit. */
void
requireMemory(double bytes, const std::string& what, const std::string& advice);

} // namespace pcl_pbmh
