/*
 * pcl_pbmh (internal): OpenBLAS at one thread for a scope.
 *
 * For BLAS calls that the library itself spreads over OpenMP threads (the LOBPCG's dense products
 * by fixed chunks of rows, the supernodal solves by column halves): each call must then run on its
 * own thread only, or every call would fan out over all cores and OpenBLAS's idle workers would
 * spin beside the library's threads.
 */
#pragma once

namespace pcl_pbmh {
namespace detail {

/// While alive (and `enable`), OpenBLAS runs single-threaded: the loaded BLAS is recognised by its
/// openblas_set_num_threads symbol (other BLAS libraries are left alone); the previous thread count
/// is restored at the end of the scope. Process-wide: BLAS calls that another application thread
/// makes meanwhile also get one thread. Scopes nest (the inner one restores 1).
class SingleThreadedBlas
{
public:
  explicit SingleThreadedBlas(bool enable = true);
  ~SingleThreadedBlas();
  SingleThreadedBlas(const SingleThreadedBlas&) = delete;
  SingleThreadedBlas&
  operator=(const SingleThreadedBlas&) = delete;

private:
  void (*set_)(int) = nullptr;
  int previous_ = 1;
};

} // namespace detail
} // namespace pcl_pbmh
