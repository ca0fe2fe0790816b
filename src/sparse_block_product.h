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

#include <memory>
#include <vector>

namespace pcl_pbmh {
namespace detail {

/// Most columns of X per transposed slab: 32 doubles are 4 cache lines per point, and a slab of a
/// million points (256 MB) stays far below the block itself.
constexpr Eigen::Index kSlabColumns = 32;

/// The transposed slabs of symmetricTimesBlock(), kept by the caller between products: at a
/// million points each is 256 MB, and fresh memory costs a page fault per 4 KB.
struct SlabWorkspace
{
  Eigen::MatrixXd transposed_input;  ///< kSlabColumns x N: X's slab, point j's values contiguous
  /// kSlabColumns x N: the slab's sums, point i's contiguous (products through a
  /// ReorderedSymmetricMatrix only)
  Eigen::MatrixXd transposed_output;
};

/// Y = S X. S: N x N symmetric with both triangles stored (column major); X: N x b; Y resized.
/// `order`: the rows in the order they are computed (empty: 0 .. N - 1). Each output row is summed
/// in S's storage order whatever the traversal, so the order changes the speed, never the bits:
/// rows that share neighbours should come together, so that X's slab rows they read stay in cache
/// (a cloud in random point order read them from memory at nearly every nonzero: 8 s instead of
/// 2.1 s in a nested-dissection order for 99 columns at 250,000 random points, 397 nonzeros per row).
/// Each row's sums go straight into Y's columns (no transposed output slab: 256 MB less at a
/// million points, where the LOBPCG's peak is within 12 GB by less than that; the slab measured
/// ~7 % faster here, 1.00-1.08 s against 1.10-1.15 s for 99 columns at 250,000 random points).
///
/// Bits: the same for any thread count and traversal order. The kernel is compiled for several
/// x86-64 levels and the widest the CPU supports is picked at run time (sparse_block_product.cpp),
/// so two CPUs of different levels may differ in the last digits (fused multiply-adds), as
/// OpenBLAS's run-time kernels already make them.
void
symmetricTimesBlock(const Eigen::SparseMatrix<double>& S, const Eigen::MatrixXd& X, Eigen::MatrixXd& Y,
                    SlabWorkspace& workspace, const std::vector<Eigen::Index>& order = {});

/** \brief A copy of a symmetric S renumbered into a traversal order, for faster products.
 *
 * Point k of the copy is S's row order[k]; the copy's column k holds S's column order[k] in S's
 * storage order, its row indices renumbered. Products through it sum every output row over the same
 * values in the same order as symmetricTimesBlock(S, X, Y, workspace, order): the same bits, but
 * the slab's points, the copy's columns and the output rows (through the workspace's output
 * slab) are read and written in the traversal order itself. Measured (throwaway program, 250,000
 * random points on a sphere, 290 nonzeros per row, 99 columns, traversal by a Morton order, 2
 * threads): 0.49-0.52 s against 1.00-1.08 s through S; in the LOBPCG (METIS's order) 0.50 s
 * against 1.02 s. The cost is the copy, 12 bytes per nonzero, and the output slab (bytesFor).
 */
class ReorderedSymmetricMatrix
{
public:
  /// \throws std::invalid_argument unless `order` lists each of S's rows exactly once
  ReorderedSymmetricMatrix(const Eigen::SparseMatrix<double>& S, const std::vector<Eigen::Index>& order);
  /// Bytes of a copy of an N-row matrix with `nonzeros` stored entries, with the output slab its
  /// products allocate in the workspace.
  static double bytesFor(Eigen::Index rows, Eigen::Index nonzeros);
  Eigen::Index rows() const { return static_cast<Eigen::Index>(position_.size()); }

private:
  friend void symmetricTimesBlock(const ReorderedSymmetricMatrix& S, const Eigen::MatrixXd& X, Eigen::MatrixXd& Y,
                                  SlabWorkspace& workspace);
  using StorageIndex = Eigen::SparseMatrix<double>::StorageIndex;
  std::vector<Eigen::Index> position_; ///< N: the point of S's row c (the order's inverse)
  std::vector<StorageIndex> outer_;    ///< N + 1: column k's entries at [outer_[k], outer_[k + 1])
  // Not std::vector: its value-initialisation would first-touch the copy on one thread (2.5-3.1 s
  // at 250,000 random points); these are written first by the parallel fill, on huge pages.
  std::unique_ptr<StorageIndex[]> inner_; ///< renumbered row indices (points)
  std::unique_ptr<double[]> value_;
};

/// Y = S X through the reordered copy (X, Y: rows in S's numbering; Y resized): the same bits as
/// the product with S in the copy's order.
void
symmetricTimesBlock(const ReorderedSymmetricMatrix& S, const Eigen::MatrixXd& X, Eigen::MatrixXd& Y,
                    SlabWorkspace& workspace);

} // namespace detail
} // namespace pcl_pbmh
