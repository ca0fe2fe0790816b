/*
 * pcl_pbmh (internal): Y = S X for a symmetric sparse S and a tall dense block X, in parallel and
 * with the same bits for any thread count.
 *
 * Why not Eigen's S * X: with column-major X, each nonzero S_ij reads X's row j as b values a whole
 * column apart (one cache line each), and Eigen's sparse-dense product runs on one thread. Here X is
 * transposed slab by slab (up to kSlabColumns columns), so a point's values are contiguous, and
 * every output row i = column i of S (S is symmetric) is summed by one thread in the order of S's
 * storage.
 */
#pragma once

#include <Eigen/Core>
#include <Eigen/SparseCore>

#include <vector>

namespace pcl_pbmh {
namespace detail {

/// Most columns of X per transposed slab: 32 doubles are 4 cache lines per point, and a slab of a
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
///
/// Bits: the same for any thread count and traversal order. The kernel is compiled for several
/// x86-64 levels and the widest the CPU supports is picked at run time (sparse_block_product.cpp),
/// so two CPUs of different levels may differ in the last digits (fused multiply-adds), as
/// OpenBLAS's run-time kernels already make them.
void
symmetricTimesBlock(const Eigen::SparseMatrix<double>& S, const Eigen::MatrixXd& X, Eigen::MatrixXd& Y,
                    SlabWorkspace& workspace, const std::vector<Eigen::Index>& order = {});

} // namespace detail
} // namespace pcl_pbmh
