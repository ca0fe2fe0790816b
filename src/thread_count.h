/*
 * pcl_pbmh (internal, not installed): the library's meaning of a thread count of 0.
 */
#pragma once

#include <omp.h>

namespace pcl_pbmh {
namespace detail {

/// num_threads, or every processor OpenMP sees when it is 0 (the library's "0 = all cores").
inline unsigned int
resolveThreads(unsigned int num_threads)
{
  return num_threads == 0 ? static_cast<unsigned int>(omp_get_num_procs()) : num_threads;
}

} // namespace detail
} // namespace pcl_pbmh
