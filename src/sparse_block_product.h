/*
 * pcl_pbmh (internal): Y = S X for a symmetric sparse S and a tall dense block X, in parallel and
 * with the same bits for any thread count.
 *
 * Why not Eigen's S * X: with column-major X, each nonzero S_ij reads X's row j as b values a whole
 * column apart (one cache line each), and Eigen's sparse-dense product runs on one thread. Here X is
 * transposed slab by slab (kSlabColumns columns), so a point's values are contiguous, and every output
 * row i = column i of S (S is symmetric) is summed by one thread in the order of S's storage.
 */
#pragma once

#include <Eigen/Core>
#include <Eigen/SparseCore>

#include <algorithm>
#include <vector>

namespace pcl_pbmh {
namespace detail {

/// Columns of X per transposed slab: 32 doubles are 4 cache lines per point, and a slab of a
/// million points (256 MB) stays far below the block itself.
constexpr Eigen::Index kSlabColumns = 32;

/// The transposed slab of symmetricTimesBlock(), kept by the caller between products: at a
/// million points it is 256 MB, and fresh memory costs a page fault per 4 KB.
struct SlabWorkspace
{
  Eigen::MatrixXd transposed_input;
};

/// Y = S X. S: N x N symmetric with both triangles stored (column major); X: N x b; Y resized.
/// `order`: the rows in the order they are computed (empty: 0 .. N - 1). Each output row is summed
/// in S's storage order whatever the traversal, so the order changes the speed, never the bits:
/// rows that share neighbours should come together, so that X's slab rows they read stay in cache
/// (a cloud in random point order read them from memory at nearly every nonzero: 8 s instead of
/// 2.1 s in a nested-dissection order for 99 columns at 250,000 random points, 397 nonzeros per row).
/// Each row's sums go straight into Y's columns (no transposed output slab: 256 MB less at a
/// million points; a 100-column product at a million random points took 8.7-9.8 s against
/// 8.2-10.2 s through the slab, the same bits).
inline void
symmetricTimesBlock(const Eigen::SparseMatrix<double>& S, const Eigen::MatrixXd& X, Eigen::MatrixXd& Y,
                    SlabWorkspace& workspace, const std::vector<Eigen::Index>& order = {})
{
  using Index = Eigen::Index;
  using Slab = Eigen::Matrix<double, kSlabColumns, 1>; // a fixed-size accumulator the compiler keeps in registers
  const Index N = S.cols(), b = X.cols();
  Y.resize(N, b);
  Eigen::MatrixXd& Xt = workspace.transposed_input;
  if (Xt.rows() != kSlabColumns || Xt.cols() != N) // full-size slab, allocated once
    Xt.resize(kSlabColumns, N);
  for (Index first = 0; first < b; first += kSlabColumns) {
    const Index width = std::min(kSlabColumns, b - first);
    Xt.topRows(width) = X.middleCols(first, width).transpose();
    if (width < kSlabColumns) // lanes beyond the block are summed and dropped: keep them finite
      Xt.bottomRows(kSlabColumns - width).setZero();
#pragma omp parallel for schedule(dynamic, 4096)
    for (Index k = 0; k < N; ++k) {
      const Index c = order.empty() ? k : order[static_cast<std::size_t>(k)];
      Slab y = Slab::Zero();
      for (Eigen::SparseMatrix<double>::InnerIterator it(S, c); it; ++it)
        y.noalias() += it.value() * Eigen::Map<const Slab>(Xt.col(it.row()).data());
      for (Index j = 0; j < width; ++j)
        Y(c, first + j) = y(j);
    }
  }
}

} // namespace detail
} // namespace pcl_pbmh
