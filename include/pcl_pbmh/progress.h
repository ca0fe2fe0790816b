/*
 * pcl_pbmh: progress of long parallel loops (areas, operator assembly) for progress displays.
 */
#pragma once

#include <atomic>
#include <cstddef>
#include <functional>

#ifdef _OPENMP
#include <omp.h>
#endif

namespace pcl_pbmh {

/** \brief Progress of one long computation: called with the finished fraction in [0, 1].
 *
 * Contract, wherever the library takes one: the fractions of one run are non-decreasing, the last
 * call is exactly 1 (when the computation succeeds), and every call is made on the thread that
 * started the computation (the OpenMP master thread inside parallel loops), so the callback needs
 * no locking. Calls are throttled to about every 0.1 % of the work; a display should rate-limit
 * its own output. An empty callback costs nothing measurable and never changes any result.
 */
using ProgressCallback = std::function<void(double fraction)>;

namespace detail {

/** \brief Counts the finished items of a parallel loop; the master thread reports them.
 *
 * Any thread calls add(k) after finishing k items (a relaxed atomic add); the OpenMP master
 * thread (thread 0 of the team, i.e. the thread that started the loop) calls report(), which
 * invokes the callback with lo + (hi - lo) * done / total when that grew by at least 0.1 % since
 * the last call. The items themselves are computed as without it, so results do not change.
 * When the callback is empty, active() is false and callers skip the counting entirely.
 */
class ParallelProgress
{
public:
  /** \param[in] callback may be null or empty: then nothing is counted or reported
   *  \param[in] total number of items of the loop (> 0; 0 reports nothing)
   *  \param[in] lo, hi the fraction range this loop covers in the whole computation */
  ParallelProgress(const ProgressCallback* callback, double total, double lo = 0.0, double hi = 1.0)
  : callback_(callback != nullptr && *callback ? callback : nullptr)
  , total_(total)
  , lo_(lo)
  , hi_(hi)
  , step_(total > 0.0 ? total / 1000.0 : 0.0)
  {}

  /// Whether anything is reported (a callback was given).
  bool
  active() const
  {
    return callback_ != nullptr && total_ > 0.0;
  }

  /// Any thread: `items` more items are finished.
  void
  add(std::ptrdiff_t items)
  {
    done_.fetch_add(items, std::memory_order_relaxed);
  }

  /// Call from inside a parallel region: reports if the calling thread is the master thread.
  void
  reportIfMaster()
  {
#ifdef _OPENMP
    if (omp_get_thread_num() != 0)
      return;
#endif
    report();
  }

  /// Master thread only (or outside any parallel region): report the progress if it grew enough.
  void
  report()
  {
    const double done = static_cast<double>(done_.load(std::memory_order_relaxed));
    if (done < reported_ + step_ || done > total_)
      return;
    reported_ = done;
    (*callback_)(lo_ + (hi_ - lo_) * (done / total_));
  }

private:
  const ProgressCallback* callback_;
  double total_, lo_, hi_, step_;
  double reported_ = 0.0;
  std::atomic<std::ptrdiff_t> done_{0};
};

} // namespace detail
} // namespace pcl_pbmh
