/*
 * pcl_pbmh: exact epsilon-ball graph on a uniform grid.
 */
#include <pcl_pbmh/radius_graph.h>

#include "radius_rows.h"

#include <omp.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <stdexcept>
#include <string>
#include <tuple>
#include <vector>

namespace pcl_pbmh {

namespace {

/// A finite point in grid order: integer cell coordinates, then the point index (tie-break, so the
/// order is total and the result deterministic).
struct GridEntry
{
  std::int64_t cx, cy, cz;
  int index;
};

inline bool
cellLess(const GridEntry& a, std::int64_t cx, std::int64_t cy, std::int64_t cz)
{
  return std::tie(a.cx, a.cy, a.cz) < std::tie(cx, cy, cz);
}

/// Per-axis mapping from a coordinate to an integer cell coordinate.
///
/// Why not simply floor((x - min) / radius) cast to int64: for huge extents (or a tiny radius) that
/// quotient overflows int64 and loses the "neighbours are at most one cell apart" property through
/// rounding. The cell side is therefore max(radius * (1 + 2^-16), extent / 2^31): a cell is never
/// smaller than the ball radius, cell coordinates stay below ~2^31 (no overflow, and the absolute
/// rounding error of the quotient is below ~2^-21 cell), and the 2^-16 margin absorbs that rounding
/// error and the rounding of the squared distance itself. Since the map is monotone in x, two points
/// whose computed squared distance is <= radius^2 always lie in the same or adjacent cells. A larger
/// cell only costs speed, never exactness: membership is decided by the distance test alone.
struct AxisMap
{
  double origin = 0.0;
  double inv_cell = 0.0;
  bool split = false; ///< extent overflows double: use x/c - origin/c instead of (x - origin)/c

  std::int64_t
  cell(double x) const
  {
    double q = split ? (x * inv_cell - origin * inv_cell) : (x - origin) * inv_cell;
    // q >= 0 up to rounding; clamp keeps the cast defined whatever happens.
    if (!(q > 0.0))
      q = 0.0;
    if (q > 4294967296.0) // 2^32, above any value reachable by construction
      q = 4294967296.0;
    return static_cast<std::int64_t>(std::floor(q));
  }
};

AxisMap
makeAxisMap(double lo, double hi, double radius)
{
  AxisMap m;
  m.origin = lo;
  const double extent = hi - lo;
  m.split = !std::isfinite(extent);
  // hi/2^31 - lo/2^31 cannot overflow, unlike (hi - lo).
  const double extent_cells = hi * 0x1p-31 - lo * 0x1p-31;
  const double cell = std::max(radius * (1.0 + 0x1p-16), extent_cells);
  m.inv_cell = 1.0 / cell;
  return m;
}

} // namespace

namespace detail {

RadiusGrid::RadiusGrid(const Eigen::Matrix3Xd& points, double radius)
{
  // radius^2 must be finite too: with r^2 = inf the test d2 <= r^2 would accept overflowed
  // distances (inf), i.e. every pair, which is not what a caller of a finite radius means.
  if (!(radius > 0.0) || !std::isfinite(radius * radius))
    throw std::invalid_argument("pcl_pbmh::buildRadiusGraph: radius must be a positive finite number "
                                "(with a finite square), got " + std::to_string(radius));
  if (points.cols() >= static_cast<Eigen::Index>(std::numeric_limits<int>::max()))
    throw std::invalid_argument("pcl_pbmh::buildRadiusGraph: too many points for int indices");
  n_ = static_cast<int>(points.cols());
  radius_ = radius;
  r2_ = radius * radius;

  // Bounding box of the finite points.
  std::array<double, 3> lo, hi;
  lo.fill(std::numeric_limits<double>::infinity());
  hi.fill(-std::numeric_limits<double>::infinity());
  std::vector<char> finite(n_, 0);
  int finite_count = 0;
  for (int i = 0; i < n_; ++i) {
    const auto p = points.col(i);
    if (!(std::isfinite(p[0]) && std::isfinite(p[1]) && std::isfinite(p[2])))
      continue;
    finite[i] = 1;
    ++finite_count;
    for (int k = 0; k < 3; ++k) {
      lo[k] = std::min(lo[k], p[k]);
      hi[k] = std::max(hi[k], p[k]);
    }
  }
  cell_start_.assign(1, 0);
  if (finite_count == 0)
    return;

  const std::array<AxisMap, 3> maps = {makeAxisMap(lo[0], hi[0], radius), makeAxisMap(lo[1], hi[1], radius),
                                       makeAxisMap(lo[2], hi[2], radius)};

  // All finite points sorted by (cell, index): a total order, so everything below is deterministic.
  std::vector<GridEntry> sorted;
  sorted.reserve(finite_count);
  for (int i = 0; i < n_; ++i) {
    if (!finite[i])
      continue;
    const auto p = points.col(i);
    sorted.push_back(GridEntry{maps[0].cell(p[0]), maps[1].cell(p[1]), maps[2].cell(p[2]), i});
  }
  std::sort(sorted.begin(), sorted.end(), [](const GridEntry& a, const GridEntry& b) {
    return std::tie(a.cx, a.cy, a.cz, a.index) < std::tie(b.cx, b.cy, b.cz, b.index);
  });
  // Coordinates in grid order, so that the inner loops read memory contiguously.
  sorted_xyz_.resize(3 * static_cast<std::size_t>(finite_count));
  sorted_index_.resize(finite_count);
  cell_start_.clear();
  for (int s = 0; s < finite_count; ++s) {
    const int j = sorted[s].index;
    sorted_index_[s] = j;
    for (int k = 0; k < 3; ++k)
      sorted_xyz_[3 * static_cast<std::size_t>(s) + k] = points(k, j);
    if (s == 0 || cellLess(sorted[s - 1], sorted[s].cx, sorted[s].cy, sorted[s].cz)) {
      cells_.push_back(Cell{sorted[s].cx, sorted[s].cy, sorted[s].cz});
      cell_start_.push_back(s);
    }
  }
  cell_start_.push_back(finite_count);
}

int
RadiusGrid::candidateRanges(int u, std::array<std::pair<int, int>, 9>& ranges) const
{
  const Cell& cu = cells_[u];
  const auto less = [](const Cell& e, std::int64_t cx, std::int64_t cy, std::int64_t cz) {
    return std::tie(e.cx, e.cy, e.cz) < std::tie(cx, cy, cz);
  };
  int nr = 0;
  for (std::int64_t dx = -1; dx <= 1; ++dx) {
    for (std::int64_t dy = -1; dy <= 1; ++dy) {
      const std::int64_t cx = cu.cx + dx, cy = cu.cy + dy;
      // Cells (cx, cy, cz-1 .. cz+1) are contiguous in the sorted order: one range each.
      const auto first = std::lower_bound(cells_.begin(), cells_.end(), 0,
                                          [&](const Cell& e, int) { return less(e, cx, cy, cu.cz - 1); });
      const auto last = std::lower_bound(first, cells_.end(), 0,
                                         [&](const Cell& e, int) { return less(e, cx, cy, cu.cz + 2); });
      if (first != last)
        ranges[nr++] = {cell_start_[first - cells_.begin()], cell_start_[last - cells_.begin()]};
    }
  }
  return nr;
}

void
CellCandidates::gather(const RadiusGrid& grid, int u, CandidateSet set)
{
  std::array<std::pair<int, int>, 9> ranges;
  int nr = grid.candidateRanges(u, ranges);
  if (set == CandidateSet::kLaterInGridOrder) {
    // The ranges ascend: clip them at the cell's first position and drop the emptied ones.
    const int first = grid.cellBegin(u);
    int kept = 0;
    for (int r = 0; r < nr; ++r)
      if (ranges[r].second > first)
        ranges[kept++] = {std::max(ranges[r].first, first), ranges[r].second};
    nr = kept;
  }
  const bool by_index = set == CandidateSet::kAllByPointIndex;
  int m = 0;
  for (int r = 0; r < nr; ++r)
    m += ranges[r].second - ranges[r].first;
  index.resize(m);
  position.resize(m);
  x.resize(m);
  y.resize(m);
  z.resize(m);
  if (by_index) {
    // One sort of (index, position) keys per cell replaces a sort per row.
    keys.resize(m);
    int k = 0;
    for (int r = 0; r < nr; ++r)
      for (int s = ranges[r].first; s < ranges[r].second; ++s)
        keys[k++] = (static_cast<std::uint64_t>(grid.pointAt(s)) << 32) | static_cast<std::uint32_t>(s);
    std::sort(keys.begin(), keys.end());
    for (k = 0; k < m; ++k) {
      const int s = static_cast<int>(keys[k] & 0xffffffffu);
      position[k] = s;
    }
  }
  else {
    int k = 0;
    for (int r = 0; r < nr; ++r)
      for (int s = ranges[r].first; s < ranges[r].second; ++s)
        position[k++] = s;
  }
  for (int k = 0; k < m; ++k) {
    const int s = position[k];
    index[k] = grid.pointAt(s);
    const double* p = grid.xyz(s);
    x[k] = p[0];
    y[k] = p[1];
    z[k] = p[2];
  }
}

} // namespace detail

RadiusGraph
buildRadiusGraph(const Eigen::Matrix3Xd& points, double radius, unsigned int num_threads)
{
  const detail::RadiusGrid grid(points, radius); // validates radius and size
  const int n = grid.size();
  const int threads = num_threads == 0 ? omp_get_max_threads() : static_cast<int>(num_threads);
  const double r2 = grid.squaredRadius();

  RadiusGraph graph;
  graph.radius = radius;
  graph.offsets.assign(static_cast<std::size_t>(n) + 1, 0);
  if (grid.finiteCount() == 0)
    return graph;

  // Queries run in grid order (cell by cell), not in point order: consecutive queries touch the
  // same candidates (measured ~5x faster than point order on 1M points, from cache misses alone).
  //
  // Two passes over the same candidates: the first counts each row, a prefix sum gives the row
  // offsets, the second writes each row straight into its final place. Re-testing the distances is
  // cheaper than buffering the rows per chunk and copying them (measured: the buffers' page faults
  // and copies cost more than the arithmetic), and the result is trivially independent of the
  // thread count and schedule: every row is computed from the same data in the same order.
  // Pass 1: row lengths (the query itself is always a candidate at distance 0: subtract it).
  detail::forEachCell(grid, threads, detail::CandidateSet::kAllInGridOrder, [&](detail::CellCandidates& c, int u) {
    for (int si = grid.cellBegin(u); si < grid.cellEnd(u); ++si) {
      c.distances(grid, si);
      graph.offsets[grid.pointAt(si) + 1] = c.countWithin(r2) - 1;
    }
  });
  for (int i = 0; i < n; ++i)
    graph.offsets[i + 1] += graph.offsets[i];
  const std::int64_t total = graph.offsets[n];
  graph.indices.resize(static_cast<std::size_t>(total));
  graph.squared_distances.resize(static_cast<std::size_t>(total));

  // Pass 2: fill each row in place; candidates are in ascending point index, so rows are too.
  detail::forEachCell(grid, threads, detail::CandidateSet::kAllByPointIndex, [&](detail::CellCandidates& c, int u) {
    for (int si = grid.cellBegin(u); si < grid.cellEnd(u); ++si) {
      c.distances(grid, si);
      c.within(r2, si);
      std::int64_t at = graph.offsets[grid.pointAt(si)];
      for (const int k : c.hits) {
        graph.indices[at] = c.index[k];
        graph.squared_distances[at] = c.d2[k];
        ++at;
      }
    }
  });
  return graph;
}

} // namespace pcl_pbmh
