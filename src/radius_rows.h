/*
 * pcl_pbmh (internal, not installed): the uniform grid behind every epsilon-ball query of the
 * library, and the "visit radius rows" mechanism shared by buildRadiusGraph() and the heat-kernel
 * assembly (assembleHeatKernelOperator), so that the operator is written straight into its sparse
 * arrays without first storing the radius graph (which would double the peak memory).
 */
#pragma once

#include <pcl_pbmh/progress.h>

#include <Eigen/Core>

#include <array>
#include <cstdint>
#include <utility>
#include <vector>

namespace pcl_pbmh {
namespace detail {

/** \brief The finite points of a 3 x N cloud sorted into a uniform grid of cell side >= radius.
 *
 * Points are ordered by (cell x, cell y, cell z, point index); "sorted position" s in [0, F) (F
 * finite points) refers to that order. Every pair within `radius` lies in the same or adjacent
 * cells (see AxisMap in radius_graph.cpp for why this holds despite rounding). */
class RadiusGrid
{
public:
  /** \brief Build the grid.
   * \param[in] points 3 x N coordinates (non-finite columns are left out)
   * \param[in] radius ball radius, > 0 with a finite square
   * \param[in] threads threads for the build (the grid is the same for any count)
   * \throws std::invalid_argument for a bad radius or N >= INT_MAX */
  RadiusGrid(const Eigen::Matrix3Xd& points, double radius, int threads = 1);

  double radius() const { return radius_; }
  double squaredRadius() const { return r2_; }
  /// Number of points of the cloud (finite or not).
  int size() const { return n_; }
  /// Number of finite points (sorted positions).
  int finiteCount() const { return static_cast<int>(sorted_index_.size()); }
  /// Number of occupied cells.
  int cellCount() const { return static_cast<int>(cell_start_.size()) - 1; }
  /// Sorted positions of cell u: [cellBegin(u), cellEnd(u)).
  int cellBegin(int u) const { return cell_start_[u]; }
  int cellEnd(int u) const { return cell_start_[u + 1]; }
  /// Point index at sorted position s.
  int pointAt(int s) const { return sorted_index_[s]; }
  /// Point index of every sorted position (size F).
  const std::vector<int>& sortedIndex() const { return sorted_index_; }
  /// x, y, z of sorted position s (the input coordinates, copied).
  const double* xyz(int s) const { return &sorted_xyz_[3 * static_cast<std::size_t>(s)]; }
  /** \brief Where the 9 column searches of candidateRanges() ended for an earlier cell: the
   *  searches for a later cell of the same grid start there (see candidateRanges()). */
  struct ColumnHint
  {
    const RadiusGrid* grid = nullptr;
    int cell = -1;
    std::array<int, 9> first{};
  };

  /** \brief The sorted-position ranges covering the 27 cells around cell u: at most 9 ranges
   *  (one per (dx, dy) column: the three z-cells of a column are contiguous), ascending and
   *  disjoint. Returns the number of ranges.
   * \param[in,out] hint optional: when it holds an earlier cell of this grid, every column's
   *  search gallops forward from where that cell's ended (the column keys only grow with the
   *  cell), a few steps instead of a binary search over all cells; it is then updated. */
  int candidateRanges(int u, std::array<std::pair<int, int>, 9>& ranges, ColumnHint* hint = nullptr) const;

private:
  struct Cell
  {
    std::int64_t cx, cy, cz;
  };
  int n_ = 0;
  double radius_ = 0.0, r2_ = 0.0;
  std::vector<int> sorted_index_;
  std::vector<double> sorted_xyz_;
  std::vector<Cell> cells_;     ///< one per occupied cell, in grid order
  std::vector<int> cell_start_; ///< first sorted position of each cell, plus F at the end
};

/** \brief Which candidates CellCandidates::gather() collects for a cell, and in which order. */
enum class CandidateSet
{
  kAllInGridOrder,  ///< every point of the 27 cells around the cell, in sorted-position order
  kAllByPointIndex, ///< the same points in ascending point index (rows come out in column order)
  /** Only the sorted positions from the cell's first one on, in sorted-position order. With
   *  laterWithin() every unordered pair within the radius is then seen exactly once, from its
   *  lower sorted position: half the candidates and half the pair tests of kAllInGridOrder. */
  kLaterInGridOrder,
};

/** \brief Per-thread scratch: the candidate neighbours of one cell (the points of the 27 cells
 *  around it, or the later half of them, see CandidateSet) as contiguous arrays.
 *
 * Why gather: every query point of the cell scans the same candidates, so copying them once into
 * structure-of-arrays form lets the distance loop run over contiguous memory (vectorised), and
 * sorting them once per cell by point index makes every row come out in ascending column order
 * with no per-row sort (a per-row sort of ~400 entries costs more than the whole distance loop). */
struct CellCandidates
{
  std::vector<int> index;    ///< point index of candidate k
  std::vector<int> position; ///< sorted position of candidate k
  std::vector<double> x, y, z;
  std::vector<double> d2; ///< squared distances to the current query (see distances())
  std::vector<std::uint64_t> keys;         ///< sort scratch
  std::vector<std::uint64_t> sort_scratch; ///< sort scratch
  std::vector<int> hits;           ///< see within()
  RadiusGrid::ColumnHint hint;     ///< the last gathered cell's column searches

  int size() const { return static_cast<int>(index.size()); }

  /** \brief Gather the candidates of cell u (see CandidateSet). */
  void gather(const RadiusGrid& grid, int u, CandidateSet set);

  /** \brief d2[k] = |p_s - p_k|^2 for every candidate k, with the query at sorted position s.
   *  The formula (dx = x_s - x_k, then dx dx + dy dy + dz dz) is symmetric in the two points bit
   *  for bit, so operators built from it are exactly symmetric. */
  void
  distances(const RadiusGrid& grid, int s)
  {
    const double* q = grid.xyz(s);
    const double qx = q[0], qy = q[1], qz = q[2];
    const int m = size();
    d2.resize(m);
    const double* px = x.data();
    const double* py = y.data();
    const double* pz = z.data();
    double* out = d2.data();
    for (int k = 0; k < m; ++k) {
      const double ex = qx - px[k];
      const double ey = qy - py[k];
      const double ez = qz - pz[k];
      out[k] = ex * ex + ey * ey + ez * ez;
    }
  }

  /** \brief hits = the candidates k within the radius of the query at sorted position s (whose
   *  distances() were computed last), the query itself excluded, in candidate order. Branch-free:
   *  the in-radius test is unpredictable (about one candidate in four passes), and a compacted
   *  list lets the per-pair work run without a mispredicted branch per candidate. */
  void
  within(double r2, int s)
  {
    collectHits(r2, [s](int p) { return p != s; });
  }

  /** \brief As within(), but only the candidates with a sorted position after s: with
   *  CandidateSet::kLaterInGridOrder, each unordered pair once. */
  void
  laterWithin(double r2, int s)
  {
    collectHits(r2, [s](int p) { return p > s; });
  }

  /** \brief Number of candidates within the radius of the query whose distances() were computed
   *  last, the query itself included. */
  int
  countWithin(double r2) const
  {
    int count = 0;
    const double* in = d2.data();
    const int m = size();
    for (int k = 0; k < m; ++k)
      count += in[k] <= r2 ? 1 : 0;
    return count;
  }

private:
  /// hits = the candidates within r2 whose sorted position passes `keep`, compacted branch-free.
  template <typename PositionTest>
  void
  collectHits(double r2, PositionTest keep)
  {
    const int m = size();
    hits.resize(m);
    int* out = hits.data();
    const double* in = d2.data();
    const int* pos = position.data();
    int count = 0;
    for (int k = 0; k < m; ++k) {
      out[count] = k;
      count += (in[k] <= r2) & keep(pos[k]);
    }
    hits.resize(count);
  }
};

/** \brief Run fn(candidates, scratch, u) for every occupied cell u, in parallel (dynamic
 *  schedule), with the cell's candidates gathered (see CandidateSet). Each thread owns one
 *  value-initialised Scratch, kept across its cells. Why not thread_local buffers in fn: in a
 *  shared library an access to one can cost a __tls_get_addr call (3-4 % of the assembly's
 *  samples when its passes used them). fn must only write data owned by the rows of cell u, or
 *  write other data atomically; it must not throw. The work of every row is the same whatever
 *  the thread count.
 * \param[in] progress optional (null: nothing counted): after each cell its number of points is
 *            added and the master thread reports (ParallelProgress, total = finite points) */
template <typename Scratch, typename Fn>
void
forEachCellWithScratch(const RadiusGrid& grid, int threads, CandidateSet set, Fn&& fn,
                       ParallelProgress* progress = nullptr)
{
  const int cells = grid.cellCount();
  if (progress != nullptr && !progress->active())
    progress = nullptr;
#pragma omp parallel num_threads(threads)
  {
    CellCandidates candidates;
    Scratch scratch{};
#pragma omp for schedule(dynamic, 4)
    for (int u = 0; u < cells; ++u) {
      candidates.gather(grid, u, set);
      fn(candidates, scratch, u);
      if (progress != nullptr) {
        progress->add(grid.cellEnd(u) - grid.cellBegin(u));
        progress->reportIfMaster();
      }
    }
  }
}

/** \brief forEachCellWithScratch() without a scratch: fn(candidates, u). */
template <typename Fn>
void
forEachCell(const RadiusGrid& grid, int threads, CandidateSet set, Fn&& fn, ParallelProgress* progress = nullptr)
{
  struct NoScratch
  {
  };
  forEachCellWithScratch<NoScratch>(
      grid, threads, set, [&fn](CellCandidates& candidates, NoScratch&, int u) { fn(candidates, u); }, progress);
}

/** \brief The points within a radius of each of a few query points: one pass over the cloud into
 *  a grid that covers the queries only.
 *
 * Why not a kd-tree or a RadiusGrid over all N points: the heat-time selection asks this for
 * ~2,000 sample points of clouds of up to millions, and indexing all N points (a FLANN kd-tree
 * build: 0.3-0.4 s on one thread at 1M points) costs far more than dropping each point into the
 * grid cell of the queries near it (one hash lookup per point, in parallel; the cells' points
 * are then stored contiguously with their coordinates, so a query does not read the cloud at
 * random: 0.21 s -> 0.15-0.25 s on a noisy machine for 2,000 queries of ~600 hits on a random
 * 1M-point sphere; the heat-time selection gained more from gathering its pairs once).
 * \param[in] points 3 x N coordinates; non-finite columns are never returned
 * \param[in] queries column indices in [0, N); a non-finite query gets an empty list
 * \param[in] radii one radius per query, > 0 with a finite square
 * \param[in] threads threads for the hash lookups and the per-query scan
 * \return per query q, every column j with (p_j - p_q).squaredNorm() <= radii[q]^2 (q itself
 *         included), ordered by that squared distance, then x, y, z, then index: an order of the
 *         geometry, so a sum over a list does not depend on the point order (except among exact
 *         duplicates)
 * \throws std::invalid_argument for mismatched sizes, an index out of range or a bad radius */
std::vector<std::vector<int>>
pointsNearQueries(const Eigen::Matrix3Xd& points, const std::vector<int>& queries, const std::vector<double>& radii,
                  int threads);

} // namespace detail
} // namespace pcl_pbmh
