/*
 * pcl_pbmh (internal): SingleThreadedBlas (see single_threaded_blas.h).
 */
#include "single_threaded_blas.h"

#include <dlfcn.h>

namespace pcl_pbmh {
namespace detail {

SingleThreadedBlas::SingleThreadedBlas(bool enable)
{
  if (!enable)
    return;
  set_ = reinterpret_cast<void (*)(int)>(dlsym(RTLD_DEFAULT, "openblas_set_num_threads"));
  const auto get = reinterpret_cast<int (*)()>(dlsym(RTLD_DEFAULT, "openblas_get_num_threads"));
  if (!set_ || !get) {
    set_ = nullptr;
    return;
  }
  previous_ = get();
  set_(1);
}

SingleThreadedBlas::~SingleThreadedBlas()
{
  if (set_)
    set_(previous_);
}

} // namespace detail
} // namespace pcl_pbmh
