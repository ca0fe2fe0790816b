/*
 * pcl_pbmh: explicit instantiations of VoronoiAreaEstimation for the pairs of
 * instantiated_point_types.h. Other types: define PCL_NO_PRECOMPILE before including
 * pcl_pbmh/voronoi_area.h.
 */
#include "instantiated_point_types.h"

#include <pcl_pbmh/voronoi_area.h>
#include <pcl_pbmh/impl/voronoi_area.hpp>

#define PCL_PBMH_PAIR(P, N) PCL_PBMH_INSTANTIATE_VoronoiAreaEstimation(P, N)
PCL_PBMH_FOR_EACH_PAIR
#undef PCL_PBMH_PAIR

// ------------------------------------------------------------------ ExactKdTree

#include <algorithm>
#include <cmath>
#include <limits>

#ifdef _OPENMP
#include <omp.h>
#endif

namespace pcl_pbmh {
namespace detail {

namespace {

constexpr int kLeafSize = 8;
// Below this many points a subtree is built by the thread that reached it.
constexpr int kTaskGrain = 16384;
// Slack on the pruning bound: the incremental bound is rounded differently from the point
// distances, and a point exactly at the current worst distance must still be seen (ties by id).
constexpr double kPruneSlack = 1.0 + 1e-12;

struct PackedPoint
{
  float x[3];
  int id;
};

std::size_t
maxNode(std::size_t node, int n)
{
  if (n <= kLeafSize)
    return node;
  return std::max(maxNode(2 * node + 1, n / 2), maxNode(2 * node + 2, n - n / 2));
}

void
buildRange(std::vector<ExactKdTree::Node>& nodes, PackedPoint* pts, std::size_t node, int begin,
           int end)
{
  ExactKdTree::Node& nd = nodes[node];
  nd.begin = begin;
  nd.end = end;
  const int n = end - begin;
  if (n <= kLeafSize) {
    nd.dim = -1;
    return;
  }
  float mn[3] = {pts[begin].x[0], pts[begin].x[1], pts[begin].x[2]};
  float mx[3] = {mn[0], mn[1], mn[2]};
  for (int t = begin + 1; t < end; ++t)
    for (int d = 0; d < 3; ++d) {
      mn[d] = std::min(mn[d], pts[t].x[d]);
      mx[d] = std::max(mx[d], pts[t].x[d]);
    }
  int dim = 0;
  for (int d = 1; d < 3; ++d)
    if (mx[d] - mn[d] > mx[dim] - mn[dim])
      dim = d;
  const int mid = begin + n / 2;
  std::nth_element(pts + begin, pts + mid, pts + end,
                   [dim](const PackedPoint& a, const PackedPoint& b) {
                     return a.x[dim] < b.x[dim] || (a.x[dim] == b.x[dim] && a.id < b.id);
                   });
  float lo = pts[begin].x[dim];
  for (int t = begin + 1; t < mid; ++t)
    lo = std::max(lo, pts[t].x[dim]);
  nd.dim = dim;
  nd.lo = lo;
  nd.hi = pts[mid].x[dim];
  if (n > kTaskGrain) {
#pragma omp task default(shared) firstprivate(node, begin, mid)
    buildRange(nodes, pts, 2 * node + 1, begin, mid);
#pragma omp task default(shared) firstprivate(node, mid, end)
    buildRange(nodes, pts, 2 * node + 2, mid, end);
#pragma omp taskwait
  }
  else {
    buildRange(nodes, pts, 2 * node + 1, begin, mid);
    buildRange(nodes, pts, 2 * node + 2, mid, end);
  }
}

// k best by (squared distance, id), kept sorted in caller-provided arrays.
struct KnnResult
{
  int k = 0;
  int n = 0;
  int* idx = nullptr;
  double* d2 = nullptr;
  double bound = std::numeric_limits<double>::infinity();
  double
  worst() const
  {
    return n < k ? bound : d2[n - 1];
  }
  void
  add(double d, int id)
  {
    if (d > bound)
      return;
    if (n == k) {
      if (d > d2[n - 1] || (d == d2[n - 1] && id > idx[n - 1]))
        return;
      --n;
    }
    int t = n;
    while (t > 0 && (d2[t - 1] > d || (d2[t - 1] == d && idx[t - 1] > id))) {
      d2[t] = d2[t - 1];
      idx[t] = idx[t - 1];
      --t;
    }
    d2[t] = d;
    idx[t] = id;
    ++n;
  }
};

struct RadiusResult
{
  double r2 = 0.0;
  std::vector<int>* idx = nullptr;
  std::vector<double>* d2 = nullptr;
  double
  worst() const
  {
    return r2;
  }
  void
  add(double d, int id)
  {
    if (d <= r2) {
      idx->push_back(id);
      d2->push_back(d);
    }
  }
};

} // namespace

void
ExactKdTree::build(std::vector<float> xyz, std::vector<int> ids, unsigned int num_threads)
{
  const int n = static_cast<int>(ids.size());
  std::vector<PackedPoint> pts(static_cast<std::size_t>(n));
  for (int t = 0; t < n; ++t) {
    pts[t].x[0] = xyz[3 * t];
    pts[t].x[1] = xyz[3 * t + 1];
    pts[t].x[2] = xyz[3 * t + 2];
    pts[t].id = ids[t];
  }
  nodes_.assign(n > 0 ? maxNode(0, n) + 1 : 0, Node());
  if (n > 0) {
    int threads = static_cast<int>(num_threads);
#ifdef _OPENMP
    if (threads <= 0)
      threads = omp_get_num_procs();
#endif
    threads = std::max(threads, 1);
#pragma omp parallel num_threads(threads)
#pragma omp single
    buildRange(nodes_, pts.data(), 0, 0, n);
  }
  xyz_.resize(3 * static_cast<std::size_t>(n));
  ids_.resize(static_cast<std::size_t>(n));
  for (int t = 0; t < n; ++t) {
    xyz_[3 * t] = pts[t].x[0];
    xyz_[3 * t + 1] = pts[t].x[1];
    xyz_[3 * t + 2] = pts[t].x[2];
    ids_[t] = pts[t].id;
  }
}

template <typename Result>
void
ExactKdTree::search(std::size_t node, double rd, double off[3], const double q[3],
                    Result& res) const
{
  const Node& nd = nodes_[node];
  if (nd.dim < 0) {
    for (int t = nd.begin; t < nd.end; ++t) {
      const float* p = &xyz_[3 * static_cast<std::size_t>(t)];
      // Same expression as VoronoiAreaEstimation's offsets: bitwise equal squared distances.
      const double dx = double(p[0]) - q[0], dy = double(p[1]) - q[1], dz = double(p[2]) - q[2];
      const double d = dx * dx + dy * dy + dz * dz;
      if (d <= res.worst())
        res.add(d, ids_[t]);
    }
    return;
  }
  const int dim = nd.dim;
  const double diff_lo = q[dim] - double(nd.lo);
  const double diff_hi = q[dim] - double(nd.hi);
  std::size_t first, second;
  double cut;
  if (diff_lo + diff_hi < 0.0) {
    first = 2 * node + 1;
    second = 2 * node + 2;
    cut = diff_hi * diff_hi;
  }
  else {
    first = 2 * node + 2;
    second = 2 * node + 1;
    cut = diff_lo * diff_lo;
  }
  search(first, rd, off, q, res);
  const double saved = off[dim];
  const double rd2 = rd - saved + cut;
  if (rd2 <= res.worst() * kPruneSlack) {
    off[dim] = cut;
    search(second, rd2, off, q, res);
    off[dim] = saved;
  }
}

int
ExactKdTree::nearestK(const double q[3], int k, std::vector<int>& idx, std::vector<double>& d2,
                      double max_d2) const
{
  k = std::max(0, std::min<int>(k, static_cast<int>(ids_.size())));
  idx.resize(static_cast<std::size_t>(k));
  d2.resize(static_cast<std::size_t>(k));
  if (k == 0)
    return 0;
  KnnResult res;
  res.k = k;
  res.idx = idx.data();
  res.d2 = d2.data();
  res.bound = max_d2;
  double off[3] = {0.0, 0.0, 0.0};
  search(0, 0.0, off, q, res);
  idx.resize(static_cast<std::size_t>(res.n));
  d2.resize(static_cast<std::size_t>(res.n));
  return res.n;
}

int
ExactKdTree::radius(const double q[3], double r, std::vector<int>& idx,
                    std::vector<double>& d2) const
{
  idx.clear();
  d2.clear();
  if (ids_.empty() || !(r >= 0.0))
    return 0;
  RadiusResult res;
  res.r2 = r * r;
  res.idx = &idx;
  res.d2 = &d2;
  double off[3] = {0.0, 0.0, 0.0};
  search(0, 0.0, off, q, res);
  // Sort by (distance, id) through a permutation of the small result.
  const std::size_t n = idx.size();
  thread_local std::vector<std::pair<double, int>> tmp;
  tmp.resize(n);
  for (std::size_t t = 0; t < n; ++t)
    tmp[t] = {d2[t], idx[t]};
  std::sort(tmp.begin(), tmp.end());
  for (std::size_t t = 0; t < n; ++t) {
    d2[t] = tmp[t].first;
    idx[t] = tmp[t].second;
  }
  return static_cast<int>(n);
}

} // namespace detail
} // namespace pcl_pbmh
