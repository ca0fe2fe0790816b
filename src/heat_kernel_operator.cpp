/*
 * pcl_pbmh: PB-MHB operator assembly, and the quadratic forms of the same operator without
 * assembling it (see heat_kernel_operator.h and heat_kernel_pairs.h). The parameters it is
 * built with are chosen in heat_kernel_parameters.cpp.
 */
#include <pcl_pbmh/heat_kernel_operator.h>
#include <pcl_pbmh/process_memory.h>

#include "heat_kernel_pair_kernel.h"
#include "heat_kernel_pairs.h"
#include "huge_pages.h"
#include "radius_rows.h"
#include "sheet_rule.h"
#include "thread_count.h"
#include "weighted_squared_differences.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

namespace pcl_pbmh {
namespace {

/// The pairs of the heat-kernel operator, visited without storing them: grid queries (see
/// radius_rows.h), the pair rule and the weights (the vector kernel of heat_kernel_pair_kernel.h
/// plus the exact sheet rule for what its fast test leaves undecided), shared by the assembly and
/// by detail::heatKernelQuadraticForms so that both see exactly the same pairs and weights.
class HeatKernelPairs
{
public:
  HeatKernelPairs(const Eigen::Matrix3Xd& points, const Eigen::Matrix3Xd& normals, const Eigen::VectorXd& sheet_noise,
                  const Eigen::VectorXd& areas, const Eigen::VectorXd& heat_time_scale,
                  const OperatorParameters& parameters, SheetCoupling coupling, int threads)
    : sheet_(coupling == SheetCoupling::kNormalConsistent)
    , has_noise_(sheet_ && sheet_noise.size() > 0)
    , local_(heat_time_scale.size() > 0)
    , grid_(validated(points, normals, sheet_noise, areas, heat_time_scale, parameters, sheet_),
            parameters.delta * (local_ ? std::sqrt(heat_time_scale.maxCoeff()) : 1.0), threads)
  {
    const double t = parameters.t;
    rule_.grid_r2 = grid_.squaredRadius();
    rule_.local = local_;
    rule_.delta2 = parameters.delta * parameters.delta;
    rule_.sheet = sheet_;
    rule_.has_noise = has_noise_;
    rule_.slack = detail::sheetSlack();
    rule_.t = t;
    rule_.correction = parameters.cutoff_correction;
    rule_.scale = parameters.cutoff_correction / (4.0 * M_PI * t * t);
    rule_.inv4t = 1.0 / (4.0 * t);
    const int F = grid_.finiteCount();
    // What each pair reads, in grid order (contiguous per cell, unlike the point order).
    g_area_.resize(F);
    g_rho_.resize(local_ ? F : 0);
    for (int s = 0; local_ && s < F; ++s)
      g_rho_[s] = heat_time_scale(grid_.pointAt(s));
    g_normal_.resize(sheet_ ? 3 * static_cast<std::size_t>(F) : 0);
    g_noise_.resize(has_noise_ ? F : 0);
    double normal_l1 = 1.0;
    for (int s = 0; s < F; ++s) {
      const int i = grid_.pointAt(s);
      g_area_[s] = areas(i);
      if (sheet_) {
        for (int k = 0; k < 3; ++k)
          g_normal_[3 * static_cast<std::size_t>(s) + k] = normals(k, i);
        const double l1 = std::abs(normals(0, i)) + std::abs(normals(1, i)) + std::abs(normals(2, i));
        if (l1 > normal_l1) // NaN never gets here (and takes the exact path below)
          normal_l1 = l1;
      }
      if (has_noise_)
        g_noise_[s] = sheet_noise(i);
    }
    // The sheet rule is decided exactly as SheetTest does, but most pairs are accepted by the
    // kernel's cheaper sufficient condition: since sqrt(d2) sin(theta/2) >= 0, offset <= sqrt(d2)
    // slack + allowance implies SheetTest's inequality. The offset computed there may differ from
    // SheetTest's by the rounding of two 3-term dot products (< 4 eps |n|_1 |d| each); the margin
    // covers twice that, so the fast test never accepts a pair SheetTest rejects. Pairs it does
    // not accept are decided by SheetTest's formula itself (exactlyCoupled()). On smooth clouds
    // nearly every pair takes the fast test (no normal-turning terms: one sqrt, no cross product).
    rule_.margin = 8.0 * std::numeric_limits<double>::epsilon() * normal_l1;
  }

  const detail::RadiusGrid& grid() const { return grid_; }
  double squaredRadius() const { return grid_.squaredRadius(); }

  /// Per-thread copies of the attributes of a cell's candidates (structure of arrays) and the
  /// per-query results: squared distances, statuses, coupled candidates, weights.
  struct Attributes
  {
    std::vector<double> area, nx, ny, nz, noise, rho;
    std::vector<double> d2;
    std::vector<std::int64_t> status;
    std::vector<int> pairs;
    std::vector<double> weights;
  };

  /// Copy the attributes of the cell's candidates (gathered into c) into a and size its results.
  void
  gather(const detail::CellCandidates& c, Attributes& a) const
  {
    const int m = c.size();
    const std::size_t size = static_cast<std::size_t>(m);
    a.area.resize(size);
    for (int k = 0; k < m; ++k)
      a.area[k] = g_area_[static_cast<std::size_t>(c.position[k])];
    if (local_) {
      a.rho.resize(size);
      for (int k = 0; k < m; ++k)
        a.rho[k] = g_rho_[static_cast<std::size_t>(c.position[k])];
    }
    if (sheet_) {
      a.nx.resize(size);
      a.ny.resize(size);
      a.nz.resize(size);
      for (int k = 0; k < m; ++k) {
        const std::size_t s = static_cast<std::size_t>(c.position[k]);
        a.nx[k] = g_normal_[3 * s];
        a.ny[k] = g_normal_[3 * s + 1];
        a.nz[k] = g_normal_[3 * s + 2];
      }
    }
    if (has_noise_) {
      a.noise.resize(size);
      for (int k = 0; k < m; ++k)
        a.noise[k] = g_noise_[static_cast<std::size_t>(c.position[k])];
    }
    a.d2.resize(size);
    a.weights.resize(size);
    // compactHits reads the statuses and writes the hits in blocks of 8.
    a.status.resize(size + 8);
    a.pairs.resize(size + 8);
  }

  /** \brief The candidates k in [begin, c.size()) coupled to the query at sorted position si and
   *  passing keep(k) (the caller's exclusion of the query itself or of one side of each pair),
   *  in candidate order, into a.pairs[0, n); returns n. a.d2 then holds their squared distances.
   *  Coupled: within the grid radius and the pair's cutoff (delta, or delta sqrt((rho_i + rho_j)
   *  / 2) with a local heat time) and exactly SheetTest's decision. */
  template <typename Keep>
  int
  coupledCandidates(const detail::CellCandidates& c, Attributes& a, int si, int begin, Keep keep) const
  {
    const int m = c.size();
    detail::classifyPairs(rule_, query(si), view(c, a), begin, m, a.d2.data(), a.status.data());
    const std::int64_t* status = a.status.data();
    int* pairs = a.pairs.data();
    const int hits = detail::compactHits(status, begin, m, pairs);
    int n = 0; // pairs[n] is written after pairs[p], p >= n, was read: in place
    for (int p = 0; p < hits; ++p) {
      const int k = pairs[p];
      std::int64_t s = status[k];
      if (s == detail::kPairUndecided)
        s = exactlyCoupled(c, a, si, k) ? detail::kPairCoupled : detail::kPairNotCoupled;
      pairs[n] = k;
      n += static_cast<int>(s == detail::kPairCoupled) & static_cast<int>(keep(k));
    }
    return n;
  }

  /// a.weights[p] = w_ij = -S_ij for the first n of a.pairs (coupledCandidates()) of the query at
  /// sorted position si; S_ij and S_ji are bitwise equal (see pairWeights()).
  void
  weights(const detail::CellCandidates& c, Attributes& a, int si, int n) const
  {
    detail::pairWeights(rule_, query(si), view(c, a), a.d2.data(), a.pairs.data(), n, a.weights.data());
  }

private:
  detail::PairQuery
  query(int si) const
  {
    const double* q = grid_.xyz(si);
    detail::PairQuery p{q[0], q[1], q[2], 0.0, 0.0, 0.0, 0.0, 1.0, g_area_[static_cast<std::size_t>(si)]};
    if (sheet_) {
      const double* n = &g_normal_[3 * static_cast<std::size_t>(si)];
      p.nx = n[0];
      p.ny = n[1];
      p.nz = n[2];
    }
    if (has_noise_)
      p.noise = g_noise_[static_cast<std::size_t>(si)];
    if (local_)
      p.rho = g_rho_[static_cast<std::size_t>(si)];
    return p;
  }

  static detail::PairCandidates
  view(const detail::CellCandidates& c, const Attributes& a)
  {
    detail::PairCandidates v;
    v.x = c.x.data();
    v.y = c.y.data();
    v.z = c.z.data();
    v.nx = a.nx.empty() ? nullptr : a.nx.data();
    v.ny = a.ny.empty() ? nullptr : a.ny.data();
    v.nz = a.nz.empty() ? nullptr : a.nz.data();
    v.noise = a.noise.empty() ? nullptr : a.noise.data();
    v.rho = a.rho.empty() ? nullptr : a.rho.data();
    v.area = a.area.data();
    return v;
  }

  /// The sheet rule itself for a pair the kernel left undecided, on the grid-ordered copies: the
  /// same numbers as SheetTest's, so the same decision, without reading the point-ordered arrays
  /// at random (noisy clouds send many pairs here).
  bool
  exactlyCoupled(const detail::CellCandidates& c, const Attributes& a, int si, int k) const
  {
    const double* q = grid_.xyz(si);
    const double* ni = &g_normal_[3 * static_cast<std::size_t>(si)];
    const double allowance = has_noise_ ? detail::sheetNoiseAllowance(g_noise_[si], a.noise[k]) : 0.0;
    return detail::sheetCoupled(Eigen::Vector3d(q[0], q[1], q[2]), Eigen::Vector3d(ni[0], ni[1], ni[2]),
                        Eigen::Vector3d(c.x[k], c.y[k], c.z[k]), Eigen::Vector3d(a.nx[k], a.ny[k], a.nz[k]),
                        a.d2[k], allowance, rule_.slack);
  }

private:
  static const Eigen::Matrix3Xd&
  validated(const Eigen::Matrix3Xd& points, const Eigen::Matrix3Xd& normals, const Eigen::VectorXd& sheet_noise,
            const Eigen::VectorXd& areas, const Eigen::VectorXd& heat_time_scale,
            const OperatorParameters& parameters, bool sheet)
  {
    const Eigen::Index N = points.cols();
    if (areas.size() != N || (sheet && normals.cols() != N))
      throw std::invalid_argument("assembleHeatKernelOperator: sizes of points, normals and areas differ");
    if (sheet && sheet_noise.size() != 0 && sheet_noise.size() != N)
      throw std::invalid_argument(
          "assembleHeatKernelOperator: sheet_noise must be empty or have one value per point");
    if (!(parameters.t > 0.0) || !(parameters.delta > 0.0) || !std::isfinite(parameters.t) ||
        !std::isfinite(parameters.delta))
      throw std::invalid_argument("assembleHeatKernelOperator: t and delta must be positive and finite");
    if (heat_time_scale.size() != 0 &&
        (heat_time_scale.size() != N || !(heat_time_scale.array() > 0.0).all() || !heat_time_scale.allFinite()))
      throw std::invalid_argument(
          "assembleHeatKernelOperator: heat_time_scale must be empty or hold one positive finite value per point");
    return points;
  }

  bool sheet_;
  bool has_noise_;
  bool local_;
  detail::RadiusGrid grid_;
  detail::HeatKernelPairRule rule_;
  std::vector<double> g_area_, g_normal_, g_noise_, g_rho_;
};

} // namespace

LaplaceOperator
assembleHeatKernelOperator(const Eigen::Matrix3Xd& points, const Eigen::Matrix3Xd& normals,
                           const Eigen::VectorXd& sheet_noise, const Eigen::VectorXd& areas,
                           const Eigen::VectorXd& heat_time_scale, const OperatorParameters& parameters,
                           SheetCoupling coupling, unsigned int num_threads, const ProgressCallback& progress)
{
  const Eigen::Index N = points.cols();
  // Memory: S is written straight into its compressed arrays (one count pass, one fill pass over
  // the same grid queries), without storing the radius graph first. The graph (int + double per
  // edge) would double the peak: ~24 instead of ~12 bytes per nonzero, i.e. ~10 GB instead of
  // ~5 GB for a million uniformly random points (435 nonzeros per row).
  const int threads = static_cast<int>(detail::resolveThreads(num_threads));
  const HeatKernelPairs pairs(points, normals, sheet_noise, areas, heat_time_scale, parameters, coupling,
                              threads); // validates
  const detail::RadiusGrid& grid = pairs.grid();
  const int F = grid.finiteCount();

  // Column i of S (== row i, S is symmetric): the coupled neighbours plus the diagonal. Points not
  // in the grid (non-finite) keep only their (zero) diagonal.
  std::vector<Eigen::Index> column_size(N + 1, 1);
  column_size[0] = 0;
  // Progress: each pass covers half (the fill pass does the same queries plus the weights).
  detail::ParallelProgress count_progress(&progress, F, 0.0, 0.5);
  detail::ParallelProgress fill_progress(&progress, F, 0.5, 1.0);
  // Pass 1, row lengths: each unordered pair is tested once, from its lower sorted position, and
  // counted for both of its rows (half the distances and pair tests of a pass over all
  // candidates). Exact because the pair rule is symmetric in the two points bit for bit; the fill
  // pass, which tests every pair from both sides, checks that the counts match. Counted by sorted
  // position (a pair's partner is near in that order); a partner's row may belong to a cell
  // another thread is counting, so each cell adds its partners' counts atomically, once per
  // candidate. Integers: the counts do not depend on the thread count or the schedule.
  std::vector<int> row_count(F, 1); // by sorted position; 1 for the diagonal
  struct CountScratch
  {
    HeatKernelPairs::Attributes attributes;
    std::vector<int> partner; // coupled pairs per candidate, from this cell's queries
  };
  detail::forEachCellWithScratch<CountScratch>(grid, threads, detail::CandidateSet::kLaterInGridOrder,
                                               [&](detail::CellCandidates& c, CountScratch& scratch, int u) {
    HeatKernelPairs::Attributes& a = scratch.attributes;
    std::vector<int>& partner = scratch.partner;
    pairs.gather(c, a);
    partner.assign(static_cast<std::size_t>(c.size()), 0);
    const int first = grid.cellBegin(u);
    for (int si = first; si < grid.cellEnd(u); ++si) {
      // The cell's own points come first among its later candidates, in sorted order: candidate
      // si - first + 1 is the first one after the query.
      const int n = pairs.coupledCandidates(c, a, si, si - first + 1, [](int) { return true; });
      for (int p = 0; p < n; ++p)
        ++partner[a.pairs[p]];
#pragma omp atomic
      row_count[si] += n;
    }
    for (int k = 0; k < c.size(); ++k)
      if (partner[k] != 0) {
#pragma omp atomic
        row_count[c.position[k]] += partner[k];
      }
  }, &count_progress);
  for (int s = 0; s < F; ++s)
    column_size[grid.pointAt(s) + 1] = row_count[s];
  std::vector<int>().swap(row_count);
  for (Eigen::Index i = 0; i < N; ++i)
    column_size[i + 1] += column_size[i];
  if (column_size[N] > static_cast<Eigen::Index>(std::numeric_limits<int>::max()))
    throw std::length_error("assembleHeatKernelOperator: " + std::to_string(column_size[N]) +
                            " nonzeros exceed the 32-bit index range of the sparse matrix (use a smaller t or "
                            "fewer points)");
  // The exact size is known now, before any of it is allocated: refuse what cannot fit rather than
  // be killed by the OOM killer while writing it (an absurd explicit t couples every pair).
  requireMemory((sizeof(int) + sizeof(double)) * static_cast<double>(column_size[N]) +
                    sizeof(int) * static_cast<double>(N + 1),
                "assembleHeatKernelOperator: the operator's " + std::to_string(column_size[N]) + " nonzeros (" +
                    std::to_string(column_size[N] / std::max<Eigen::Index>(N, 1)) + " per row)",
                "use a smaller t or delta");

  LaplaceOperator op;
  op.stiffness.resize(N, N);
  op.stiffness.resizeNonZeros(column_size[N]);
  int* outer = op.stiffness.outerIndexPtr();
  int* inner = op.stiffness.innerIndexPtr();
  double* values = op.stiffness.valuePtr();
  detail::adviseHugePages(inner, sizeof(int) * static_cast<std::size_t>(column_size[N]));
  detail::adviseHugePages(values, sizeof(double) * static_cast<std::size_t>(column_size[N]));
  for (Eigen::Index i = 0; i <= N; ++i)
    outer[i] = static_cast<int>(column_size[i]);
  // Rows of non-finite points: a zero diagonal only.
  std::vector<char> in_grid(N, 0);
  for (int s = 0; s < F; ++s)
    in_grid[grid.pointAt(s)] = 1;
  for (Eigen::Index i = 0; i < N; ++i)
    if (!in_grid[i]) {
      inner[column_size[i]] = static_cast<int>(i);
      values[column_size[i]] = 0.0;
    }
  std::vector<char>().swap(in_grid);

  // Pass 2: candidates come in ascending point index, so each row is written in order, with the
  // diagonal in its sorted place and the row sum accumulated in ascending column order. A row
  // whose pairs do not match its count (which would mean the pair rule is not symmetric) is not
  // written, and is reported below.
  std::atomic<bool> counts_differ{false};
  detail::forEachCellWithScratch<HeatKernelPairs::Attributes>(grid, threads, detail::CandidateSet::kAllByPointIndex,
                                                              [&](detail::CellCandidates& c,
                                                                  HeatKernelPairs::Attributes& a, int u) {
    pairs.gather(c, a);
    for (int si = grid.cellBegin(u); si < grid.cellEnd(u); ++si) {
      const int i = grid.pointAt(si);
      const int* position = c.position.data();
      const int n = pairs.coupledCandidates(c, a, si, 0, [position, si](int k) { return position[k] != si; });
      pairs.weights(c, a, si, n);
      Eigen::Index out = column_size[i];
      if (out + n + 1 != column_size[i + 1]) {
        counts_differ.store(true, std::memory_order_relaxed);
        continue;
      }
      // The diagonal goes before the first neighbour with a larger index (or last).
      Eigen::Index diagonal = -1;
      double sum = 0.0;
      for (int p = 0; p < n; ++p) {
        const int j = c.index[a.pairs[p]];
        if (diagonal < 0 && j > i)
          diagonal = out++;
        const double w = a.weights[p];
        inner[out] = j;
        values[out] = -w;
        sum += w;
        ++out;
      }
      if (diagonal < 0)
        diagonal = out;
      inner[diagonal] = i;
      values[diagonal] = sum;
    }
  }, &fill_progress);
  if (counts_differ.load())
    throw std::logic_error("assembleHeatKernelOperator: the pair rule was not symmetric (row lengths differ between "
                           "the two passes); please report this cloud");
  if (progress)
    progress(1.0);
  op.mass = areas;
  op.sheet_noise = sheet_noise;
  op.heat_time_scale = heat_time_scale;
  op.parameters = parameters;
  op.parameters.type = OperatorType::kPbmhb;
  op.symmetric = true;
  return op;
}

namespace detail {

Eigen::VectorXd
heatKernelQuadraticForms(const Eigen::Matrix3Xd& points, const Eigen::Matrix3Xd& normals,
                         const Eigen::VectorXd& sheet_noise, const Eigen::VectorXd& areas,
                         const Eigen::VectorXd& heat_time_scale, const OperatorParameters& parameters,
                         SheetCoupling coupling, const Eigen::MatrixXd& H,
                         unsigned int num_threads, const ProgressCallback& progress)
{
  const int threads = static_cast<int>(detail::resolveThreads(num_threads));
  const HeatKernelPairs pairs(points, normals, sheet_noise, areas, heat_time_scale, parameters, coupling,
                              threads); // validates
  if (H.rows() != points.cols())
    throw std::invalid_argument("heatKernelQuadraticForms: H must have one row per point");
  const detail::RadiusGrid& grid = pairs.grid();
  const Eigen::Index fields = H.cols();
  const int cells = grid.cellCount();
  // Rows of H in grid order, contiguous (n values per point): each cell reads the rows of its
  // candidates, which are then reused from cache by every query of the cell.
  Eigen::MatrixXd rows(fields, grid.finiteCount());
  for (int s = 0; s < grid.finiteCount(); ++s)
    rows.col(s) = H.row(grid.pointAt(s)).transpose();
  // h^T S h = sum over unordered coupled pairs of w_ij (h_i - h_j)^2 (S 1 = 0): a sum of positive
  // terms, so no cancellation between the diagonal and the off-diagonal part. Each pair is counted
  // once (j > i). Partial sums per cell, added in cell order: the result does not depend on the
  // thread count or the schedule.
  Eigen::MatrixXd partial = Eigen::MatrixXd::Zero(fields, cells);
  detail::ParallelProgress pair_progress(&progress, grid.finiteCount());
  struct FormScratch
  {
    HeatKernelPairs::Attributes attributes;
    std::vector<const double*> partners; // rows of the coupled candidates
  };
  detail::forEachCellWithScratch<FormScratch>(grid, threads, detail::CandidateSet::kAllInGridOrder,
                                              [&](detail::CellCandidates& c, FormScratch& scratch, int u) {
    HeatKernelPairs::Attributes& a = scratch.attributes;
    pairs.gather(c, a);
    double* acc = partial.col(u).data();
    // A point's coupled pairs first (j > i: each pair once), then one call of the vector kernel
    // for all of them.
    std::vector<const double*>& partners = scratch.partners;
    for (int si = grid.cellBegin(u); si < grid.cellEnd(u); ++si) {
      const int i = grid.pointAt(si);
      const int* index = c.index.data();
      const int n = pairs.coupledCandidates(c, a, si, 0, [index, i](int k) { return index[k] > i; });
      pairs.weights(c, a, si, n);
      partners.resize(static_cast<std::size_t>(n));
      for (int p = 0; p < n; ++p)
        partners[p] = rows.col(c.position[a.pairs[p]]).data();
      detail::addWeightedSquaredDifferences(rows.col(si).data(), partners.data(), a.weights.data(),
                                            static_cast<std::size_t>(n), fields, acc);
    }
  }, &pair_progress);
  Eigen::VectorXd forms = Eigen::VectorXd::Zero(fields);
  for (int u = 0; u < cells; ++u)
    forms += partial.col(u);
  if (progress)
    progress(1.0);
  return forms;
}

} // namespace detail

} // namespace pcl_pbmh
