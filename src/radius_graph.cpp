/*
 * pcl_pbmh: exact epsilon-ball graph on a uniform grid.
 */
#include <pcl_pbmh/radius_graph.h>
#include <pcl_pbmh/process_memory.h>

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
#include <unordered_map>
#include <vector>

namespace pcl_pbmh {

namespace {

/// A finite point in grid order: integer cell coordinates, then the point index (tie-break, so the
/// order is total and the result deterministic).
struct GridEntry
{
  std::int64_t cx, cy, cz;
  int index;
  bool
  operator<(const GridEntry& o) const
  {
    return std::tie(cx, cy, cz, index) < std::tie(o.cx, o.cy, o.cz, o.index);
  }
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

/// std::sort of v by operator< (a strict total order: the result is unique), in parallel: one
/// slice per thread, then pairwise merges. Same result for any thread count.
template <typename T>
void
parallelSort(std::vector<T>& v, int threads)
{
  const std::size_t n = v.size();
  const std::size_t parts = std::min<std::size_t>(static_cast<std::size_t>(std::max(threads, 1)), n / 4096 + 1);
  if (parts <= 1) {
    std::sort(v.begin(), v.end());
    return;
  }
  std::vector<std::size_t> bound(parts + 1);
  for (std::size_t p = 0; p <= parts; ++p)
    bound[p] = n * p / parts;
#pragma omp parallel for num_threads(static_cast<int>(parts)) schedule(static, 1)
  for (std::ptrdiff_t p = 0; p < static_cast<std::ptrdiff_t>(parts); ++p)
    std::sort(v.begin() + static_cast<std::ptrdiff_t>(bound[p]), v.begin() + static_cast<std::ptrdiff_t>(bound[p + 1]));
  for (std::size_t width = 1; width < parts; width *= 2)
    for (std::size_t p = 0; p + width < parts; p += 2 * width)
      std::inplace_merge(v.begin() + static_cast<std::ptrdiff_t>(bound[p]),
                         v.begin() + static_cast<std::ptrdiff_t>(bound[p + width]),
                         v.begin() + static_cast<std::ptrdiff_t>(bound[std::min(p + 2 * width, parts)]));
}

/// std::partition_point(first, last, pred) found by galloping from first: 2 log2(d) tests for an
/// answer d places on, instead of log2(last - first). pred must be true on a prefix only.
template <typename It, typename Pred>
It
gallopPartitionPoint(It first, It last, Pred pred)
{
  std::ptrdiff_t step = 1;
  // Invariant: pred holds for every element before first.
  while (step <= last - first && pred(*(first + (step - 1)))) {
    first += step;
    step *= 2;
  }
  return std::partition_point(first, first + std::min<std::ptrdiff_t>(step - 1, last - first), pred);
}

} // namespace

namespace detail {

namespace {

/// Bits needed for v >= 0 (0 for 0).
int
bitWidth(std::int64_t v)
{
  int bits = 0;
  for (; v > 0; v >>= 1)
    ++bits;
  return bits;
}

/// A point's cell packed into one integer (see the RadiusGrid constructor) and its index.
struct PackedCellKey
{
  std::uint64_t cell;
  int index;
};

/// Stable LSD radix sort of v by key(e) < 2^bits, `digit` bits per pass (scratch: the same size
/// as v afterwards). Stable, so entries with equal keys keep their order.
template <typename T, typename Key>
void
stableRadixSort(std::vector<T>& v, std::vector<T>& scratch, int bits, int digit, Key key)
{
  scratch.resize(v.size());
  std::vector<std::size_t> start((std::size_t(1) << digit) + 1);
  const std::uint64_t mask = (std::uint64_t(1) << digit) - 1;
  for (int shift = 0; shift < bits; shift += digit) {
    std::fill(start.begin(), start.end(), 0);
    for (const T& e : v)
      ++start[((key(e) >> shift) & mask) + 1];
    for (std::size_t b = 1; b < start.size(); ++b)
      start[b] += start[b - 1];
    for (const T& e : v)
      scratch[start[(key(e) >> shift) & mask]++] = e;
    v.swap(scratch);
  }
}

} // namespace

RadiusGrid::RadiusGrid(const Eigen::Matrix3Xd& points, double radius, int threads)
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
  threads = std::max(threads, 1);

  // The finite points, and their bounding box (min and max are exact: any thread count, same box).
  std::vector<int> finite_index;
  finite_index.reserve(static_cast<std::size_t>(n_));
  for (int i = 0; i < n_; ++i)
    if (points.col(i).allFinite())
      finite_index.push_back(i);
  const int finite_count = static_cast<int>(finite_index.size());
  const double inf = std::numeric_limits<double>::infinity();
  double lo0 = inf, lo1 = inf, lo2 = inf, hi0 = -inf, hi1 = -inf, hi2 = -inf;
#pragma omp parallel for num_threads(threads) schedule(static) reduction(min : lo0, lo1, lo2) \
    reduction(max : hi0, hi1, hi2)
  for (int t = 0; t < finite_count; ++t) {
    const int i = finite_index[t];
    const double x = points(0, i), y = points(1, i), z = points(2, i);
    lo0 = std::min(lo0, x);
    lo1 = std::min(lo1, y);
    lo2 = std::min(lo2, z);
    hi0 = std::max(hi0, x);
    hi1 = std::max(hi1, y);
    hi2 = std::max(hi2, z);
  }
  cell_start_.assign(1, 0);
  if (finite_count == 0)
    return;

  const std::array<AxisMap, 3> maps = {makeAxisMap(lo0, hi0, radius), makeAxisMap(lo1, hi1, radius),
                                       makeAxisMap(lo2, hi2, radius)};

  // All finite points sorted by (cell, index): a total order, so everything below is deterministic
  // and independent of the thread count. When every cell coordinate fits in 21 bits (every cloud
  // short of ~10^6 radii across), the three are packed into one key with just the bits the
  // largest needs (the order of the tuples kept) and sorted by a stable radix sort: the keys are
  // made in ascending index, so equal cells keep that order. At a million points that is a few
  // passes over 16-byte entries, where the comparison sort took 0.1-0.3 s on two threads (the
  // most with many small cells, e.g. 286,000 cells at radius 2h). Larger coordinates take the
  // comparison sort of coordinate tuples.
  constexpr std::int64_t kPackedLimit = std::int64_t(1) << 21;
  const bool packed = maps[0].cell(hi0) < kPackedLimit && maps[1].cell(hi1) < kPackedLimit &&
                      maps[2].cell(hi2) < kPackedLimit;
  std::vector<GridEntry> sorted(static_cast<std::size_t>(finite_count));
  if (packed) {
    // cell() is monotone, so the cell of the largest coordinate is the largest cell.
    const int b1 = bitWidth(maps[1].cell(hi1)), b2 = bitWidth(maps[2].cell(hi2));
    const int bits = bitWidth(maps[0].cell(hi0)) + b1 + b2;
    std::vector<PackedCellKey> keys(static_cast<std::size_t>(finite_count));
#pragma omp parallel for num_threads(threads) schedule(static)
    for (int t = 0; t < finite_count; ++t) {
      const int i = finite_index[t];
      const auto c = [&](int k) { return static_cast<std::uint64_t>(maps[k].cell(points(k, i))); };
      keys[t] = PackedCellKey{(c(0) << (b1 + b2)) | (c(1) << b2) | c(2), i};
    }
    std::vector<PackedCellKey> scratch;
    stableRadixSort(keys, scratch, bits, 11, [](const PackedCellKey& k) { return k.cell; });
    const std::uint64_t mask1 = (std::uint64_t(1) << b1) - 1, mask2 = (std::uint64_t(1) << b2) - 1;
#pragma omp parallel for num_threads(threads) schedule(static)
    for (int t = 0; t < finite_count; ++t) {
      const std::uint64_t k = keys[t].cell;
      sorted[t] = GridEntry{static_cast<std::int64_t>(k >> (b1 + b2)), static_cast<std::int64_t>((k >> b2) & mask1),
                            static_cast<std::int64_t>(k & mask2), keys[t].index};
    }
  }
  else {
#pragma omp parallel for num_threads(threads) schedule(static)
    for (int t = 0; t < finite_count; ++t) {
      const int i = finite_index[t];
      sorted[t] = GridEntry{maps[0].cell(points(0, i)), maps[1].cell(points(1, i)), maps[2].cell(points(2, i)), i};
    }
    parallelSort(sorted, threads);
  }
  // Coordinates in grid order, so that the inner loops read memory contiguously.
  sorted_xyz_.resize(3 * static_cast<std::size_t>(finite_count));
  sorted_index_.resize(finite_count);
#pragma omp parallel for num_threads(threads) schedule(static)
  for (int s = 0; s < finite_count; ++s) {
    const int j = sorted[s].index;
    sorted_index_[s] = j;
    for (int k = 0; k < 3; ++k)
      sorted_xyz_[3 * static_cast<std::size_t>(s) + k] = points(k, j);
  }
  cell_start_.clear();
  for (int s = 0; s < finite_count; ++s) {
    if (s == 0 || cellLess(sorted[s - 1], sorted[s].cx, sorted[s].cy, sorted[s].cz)) {
      cells_.push_back(Cell{sorted[s].cx, sorted[s].cy, sorted[s].cz});
      cell_start_.push_back(s);
    }
  }
  cell_start_.push_back(finite_count);
}

int
RadiusGrid::candidateRanges(int u, std::array<std::pair<int, int>, 9>& ranges, ColumnHint* hint) const
{
  const Cell& cu = cells_[u];
  const auto less = [](const Cell& e, std::int64_t cx, std::int64_t cy, std::int64_t cz) {
    return std::tie(e.cx, e.cy, e.cz) < std::tie(cx, cy, cz);
  };
  // Cells ascend in (cx, cy, cz), so the key (cx + dx, cy + dy, cz - 1) of each column only grows
  // with u: a hint from an earlier cell is a valid start for every column's search.
  const bool hinted = hint != nullptr && hint->grid == this && hint->cell >= 0 && hint->cell < u;
  const auto begin = cells_.begin(), end = cells_.end();
  int nr = 0, column = 0;
  for (std::int64_t dx = -1; dx <= 1; ++dx) {
    for (std::int64_t dy = -1; dy <= 1; ++dy, ++column) {
      const std::int64_t cx = cu.cx + dx, cy = cu.cy + dy;
      // Cells (cx, cy, cz-1 .. cz+1) are contiguous in the sorted order: one range each.
      const auto before_first = [&](const Cell& e) { return less(e, cx, cy, cu.cz - 1); };
      const auto before_last = [&](const Cell& e) { return less(e, cx, cy, cu.cz + 2); };
      const auto first = hinted ? gallopPartitionPoint(begin + hint->first[column], end, before_first)
                                : std::partition_point(begin, end, before_first);
      const auto last = gallopPartitionPoint(first, end, before_last);
      if (hint != nullptr)
        hint->first[column] = static_cast<int>(first - begin);
      if (first != last)
        ranges[nr++] = {cell_start_[first - begin], cell_start_[last - begin]};
    }
  }
  if (hint != nullptr) {
    hint->grid = this;
    hint->cell = u;
  }
  return nr;
}

namespace {

/// Sorts keys (point index << 32 | sorted position; point indices distinct, below n) by point
/// index. Why not only std::sort: a cell of the operator's grid gathers ~1,200 candidates at a
/// million random points, where a byte-wise radix sort (a pass per byte of n - 1: three at a
/// million points) costs about a quarter of a comparison sort; small sets keep std::sort.
void
sortByPointIndex(std::vector<std::uint64_t>& keys, std::vector<std::uint64_t>& scratch, int n)
{
  constexpr std::size_t kRadixFrom = 256;
  if (keys.size() < kRadixFrom) {
    std::sort(keys.begin(), keys.end());
    return;
  }
  stableRadixSort(keys, scratch, bitWidth(std::max(n - 1, 0)), 8, [](std::uint64_t k) { return k >> 32; });
}

} // namespace

void
CellCandidates::gather(const RadiusGrid& grid, int u, CandidateSet set)
{
  std::array<std::pair<int, int>, 9> ranges;
  int nr = grid.candidateRanges(u, ranges, &hint);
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
    sortByPointIndex(keys, sort_scratch, grid.size());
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

namespace {

struct CellKey
{
  std::int64_t cx, cy, cz;
  bool
  operator==(const CellKey& o) const
  {
    return cx == o.cx && cy == o.cy && cz == o.cz;
  }
};

struct CellKeyHash
{
  std::size_t
  operator()(const CellKey& k) const
  {
    // Cell coordinates stay below 2^32 + 1 (AxisMap): mix them with odd multipliers.
    std::uint64_t h = static_cast<std::uint64_t>(k.cx) * 0x9E3779B97F4A7C15ull;
    h ^= static_cast<std::uint64_t>(k.cy) * 0xC2B2AE3D27D4EB4Full + (h >> 29);
    h ^= static_cast<std::uint64_t>(k.cz) * 0x165667B19E3779F9ull + (h >> 32);
    return static_cast<std::size_t>(h);
  }
};

} // namespace

std::vector<std::vector<int>>
pointsNearQueries(const Eigen::Matrix3Xd& points, const std::vector<int>& queries, const std::vector<double>& radii,
                  int threads)
{
  if (radii.size() != queries.size())
    throw std::invalid_argument("pcl_pbmh::pointsNearQueries: one radius per query is needed");
  const Eigen::Index n = points.cols();
  std::vector<std::vector<int>> result(queries.size());
  // Bounds of the finite queries, widened by the largest radius (clamped: no infinite bound).
  std::array<double, 3> lo, hi;
  lo.fill(std::numeric_limits<double>::infinity());
  hi.fill(-std::numeric_limits<double>::infinity());
  double widest = 0.0;
  for (std::size_t q = 0; q < queries.size(); ++q) {
    const int i = queries[q];
    if (i < 0 || i >= n)
      throw std::invalid_argument("pcl_pbmh::pointsNearQueries: query index out of range");
    if (!(radii[q] > 0.0) || !std::isfinite(radii[q] * radii[q]))
      throw std::invalid_argument("pcl_pbmh::pointsNearQueries: every radius must be positive with a finite square");
    if (!points.col(i).allFinite())
      continue;
    widest = std::max(widest, radii[q]);
    for (int k = 0; k < 3; ++k) {
      lo[k] = std::min(lo[k], points(k, i));
      hi[k] = std::max(hi[k], points(k, i));
    }
  }
  if (!(widest > 0.0))
    return result; // no finite query
  const double big = std::numeric_limits<double>::max();
  for (int k = 0; k < 3; ++k) {
    lo[k] = std::max(lo[k] - widest, -big);
    hi[k] = std::min(hi[k] + widest, big);
  }
  const std::array<AxisMap, 3> maps = {makeAxisMap(lo[0], hi[0], widest), makeAxisMap(lo[1], hi[1], widest),
                                       makeAxisMap(lo[2], hi[2], widest)};
  const auto cellOf = [&maps, &points](Eigen::Index i) {
    return CellKey{maps[0].cell(points(0, i)), maps[1].cell(points(1, i)), maps[2].cell(points(2, i))};
  };

  // One bucket per cell within one cell of a query: every point within a radius of a query lies
  // there (cell side >= widest radius, see AxisMap).
  std::unordered_map<CellKey, int, CellKeyHash> slot_of;
  slot_of.reserve(27 * queries.size());
  for (const int i : queries) {
    if (!points.col(i).allFinite())
      continue;
    const CellKey c = cellOf(i);
    for (std::int64_t dx = -1; dx <= 1; ++dx)
      for (std::int64_t dy = -1; dy <= 1; ++dy)
        for (std::int64_t dz = -1; dz <= 1; ++dz)
          slot_of.emplace(CellKey{c.cx + dx, c.cy + dy, c.cz + dz}, static_cast<int>(slot_of.size()));
  }
  // Each point's slot (-1: no query near its cell), in parallel: the map is only read here.
  // Then the buckets as one counting sort by slot, each holding its points' coordinates next to
  // their indices, so a query reads its 27 buckets contiguously instead of every candidate's
  // column at random (a random-order cloud misses the cache at nearly every candidate).
  const int slot_count = static_cast<int>(slot_of.size());
  std::vector<int> slot_of_point(static_cast<std::size_t>(n), -1);
#pragma omp parallel for num_threads(std::max(threads, 1)) schedule(static)
  for (Eigen::Index j = 0; j < n; ++j) {
    bool inside = true; // false for a non-finite coordinate too
    for (int k = 0; k < 3; ++k)
      inside = inside && points(k, j) >= lo[k] && points(k, j) <= hi[k];
    if (!inside)
      continue;
    const auto it = slot_of.find(cellOf(j));
    if (it != slot_of.end())
      slot_of_point[static_cast<std::size_t>(j)] = it->second;
  }
  std::vector<std::size_t> bucket_begin(static_cast<std::size_t>(slot_count) + 1, 0);
  for (const int b : slot_of_point)
    if (b >= 0)
      ++bucket_begin[static_cast<std::size_t>(b) + 1];
  for (int b = 0; b < slot_count; ++b)
    bucket_begin[b + 1] += bucket_begin[b];
  std::vector<int> member(bucket_begin[slot_count]);
  std::vector<double> member_xyz(3 * bucket_begin[slot_count]);
  {
    std::vector<std::size_t> next(bucket_begin.begin(), bucket_begin.end() - 1);
    for (Eigen::Index j = 0; j < n; ++j) {
      const int b = slot_of_point[static_cast<std::size_t>(j)];
      if (b < 0)
        continue;
      const std::size_t t = next[static_cast<std::size_t>(b)]++;
      member[t] = static_cast<int>(j);
      for (int k = 0; k < 3; ++k)
        member_xyz[3 * t + k] = points(k, j);
    }
  }
  std::vector<int>().swap(slot_of_point);

  const auto& slots = slot_of; // read-only from here on: shared by the threads
  const std::ptrdiff_t count = static_cast<std::ptrdiff_t>(queries.size());
#pragma omp parallel num_threads(std::max(threads, 1))
  {
    std::vector<std::pair<double, int>> hits;
#pragma omp for schedule(dynamic, 8)
    for (std::ptrdiff_t q = 0; q < count; ++q) {
      const int i = queries[static_cast<std::size_t>(q)];
      if (!points.col(i).allFinite())
        continue;
      const double r2 = radii[static_cast<std::size_t>(q)] * radii[static_cast<std::size_t>(q)];
      const CellKey c = cellOf(i);
      const Eigen::Vector3d pi = points.col(i);
      hits.clear();
      for (std::int64_t dx = -1; dx <= 1; ++dx)
        for (std::int64_t dy = -1; dy <= 1; ++dy)
          for (std::int64_t dz = -1; dz <= 1; ++dz) {
            const std::size_t b = static_cast<std::size_t>(slots.at(CellKey{c.cx + dx, c.cy + dy, c.cz + dz}));
            for (std::size_t t = bucket_begin[b]; t < bucket_begin[b + 1]; ++t) {
              const double d2 = (Eigen::Map<const Eigen::Vector3d>(&member_xyz[3 * t]) - pi).squaredNorm();
              if (d2 <= r2)
                hits.emplace_back(d2, member[t]);
            }
          }
      std::sort(hits.begin(), hits.end(), [&points](const std::pair<double, int>& a, const std::pair<double, int>& b) {
        if (a.first != b.first)
          return a.first < b.first;
        for (int k = 0; k < 3; ++k)
          if (points(k, a.second) != points(k, b.second))
            return points(k, a.second) < points(k, b.second);
        return a.second < b.second;
      });
      std::vector<int>& out = result[static_cast<std::size_t>(q)];
      out.reserve(hits.size());
      for (const auto& h : hits)
        out.push_back(h.second);
    }
  }
  return result;
}

} // namespace detail

RadiusGraph
buildRadiusGraph(const Eigen::Matrix3Xd& points, double radius, unsigned int num_threads)
{
  const int threads = num_threads == 0 ? omp_get_max_threads() : static_cast<int>(num_threads);
  const detail::RadiusGrid grid(points, radius, threads); // validates radius and size
  const int n = grid.size();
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
  requireMemory((sizeof(int) + sizeof(double)) * static_cast<double>(total),
                "buildRadiusGraph: the graph's " + std::to_string(total) + " edges (" +
                    std::to_string(total / std::max(n, 1)) + " per point)",
                "use a smaller radius (the operators' delta)");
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
