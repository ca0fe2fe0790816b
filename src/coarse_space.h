/*
 * pcl_pbmh (internal): a coarse space by aggregation, for the start block of the preconditioned
 * eigen solve (lobpcg.h).
 *
 * Why: the LOBPCG needs a start block that nearly spans the wanted low eigenvectors. Computing the
 * sparsified operator's own eigenvectors for it (block Lanczos on its shift-invert) took about 8
 * preconditioner solves per wanted column: a third of the whole solve at 100,000 points. The wanted
 * eigenvectors are smooth on the scale of the kernel, so functions that are constant on small
 * patches of neighbours represent them well: the Galerkin projection of the pencil (S, M) onto
 * such functions, P^T S P h = lambda P^T M P h with P the N x count aggregate indicator matrix, is a
 * weighted-graph Laplacian 20-70 times smaller. Its eigenvectors, interpolated back (P h: constant
 * per aggregate) and smoothed by two steps of inverse iteration with the preconditioner, start the
 * LOBPCG about as close to S's eigenvectors (relative residual ~0.15 at 100,000 Fibonacci points)
 * as the sparsified operator's exact eigenvectors did, for the cost of two solves per column
 * (docs/BENCHMARKS.md, "Coarse start").
 */
#pragma once

#include "laplacian_sparsification.h" // StrongEdges

#include <Eigen/Core>
#include <Eigen/SparseCore>

#include <vector>

namespace pcl_pbmh {
namespace detail {

/// The aggregates and the projected pencil.
struct CoarseSpace
{
  std::vector<int> aggregate;            ///< aggregate of each of the N rows, 0 .. count - 1
  Eigen::SparseMatrix<double> stiffness; ///< P^T S P, count x count, bitwise symmetric, full storage
  Eigen::VectorXd mass;                  ///< diagonal of P^T M P: each aggregate's total mass
};

/** \brief Aggregates of S's strong edges (greedy, in row order).
 *
 * A row none of whose strong neighbours has an aggregate yet starts one with all of them (its
 * strong neighbourhood: about the points within sqrt(8 t) for the heat kernel at the default
 * ratio); every row left over then joins the aggregate of its strongest neighbour that started
 * one in that pass. Aggregates therefore follow edges (they never join two connected components)
 * and have about the size of a strong neighbourhood. Sequential and deterministic.
 *
 * \param[in] stiffness S, N x N, symmetric, full storage
 * \param[in] strong S's strong edges
 * \param[out] aggregate N entries, 0 .. return value - 1
 * \return number of aggregates
 */
int
aggregateStrongNeighbourhoods(const Eigen::SparseMatrix<double>& stiffness, const StrongEdges& strong,
                              std::vector<int>& aggregate);

/** \brief The Galerkin projection of (S, M) onto the aggregates' indicator functions.
 *
 * \param[in] stiffness S, N x N, symmetric, full storage
 * \param[in] mass diagonal of M
 * \param[in] aggregate, count as from aggregateStrongNeighbourhoods()
 * \param[out] coarse the aggregates (moved in) and P^T S P, P^T M P. P^T S P is a weighted-graph
 *             Laplacian when S is one (off-diagonal entries <= 0, P^T S P 1 = P^T S 1)
 */
void
projectOntoAggregates(const Eigen::SparseMatrix<double>& stiffness, const Eigen::VectorXd& mass,
                      std::vector<int> aggregate, int count, CoarseSpace& coarse);

} // namespace detail
} // namespace pcl_pbmh
