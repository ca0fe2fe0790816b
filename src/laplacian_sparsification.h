/*
 * pcl_pbmh (internal): a sparser Laplacian with the same low spectrum up to a bounded factor, used
 * to precondition the eigen solve (lobpcg.h) where factorising S itself is too expensive.
 *
 * For a weighted-graph Laplacian S (off-diagonal entries <= 0, S_ii = -sum_j S_ij) with mass M,
 * the kernel strength of an edge is s_ij = -S_ij / (m_i m_j): for the heat-kernel operator
 * (w_ij = A_i A_j G_t(|p_i - p_j|), m = A) that is the kernel value G_t itself, independent of the
 * cell areas, so a threshold on it is a threshold on distance. The sparsified S_n keeps the edges
 * with s_ij >= ratio * min(s_max(i), s_max(j)), s_max(i) the strongest edge of row i (an edge stays
 * if either end would keep it, so S_n is symmetric), and moves nothing to the diagonal: S - S_n is
 * then the Laplacian of the dropped edges, i.e. 0 <= S_n <= S. For a Gaussian kernel,
 * ratio = e^-2 keeps pairs within about sqrt(8 t) of each other instead of 7 sqrt(t): a sixth of
 * the nonzeros; its low eigenvalues are a nearly constant fraction (~0.6) of S's (the truncated
 * kernel's second moment), which is what a preconditioner needs.
 */
#pragma once

#include <Eigen/Core>
#include <Eigen/SparseCore>

#include <string>

namespace pcl_pbmh {
namespace detail {

/** \brief Lower triangle (diagonal included) of the sparsified Laplacian S_n (see above).
 *
 * \param[in] stiffness S, N x N, symmetric, full storage
 * \param[in] mass diagonal of M, N entries > 0
 * \param[in] ratio kept strength relative to the row's strongest edge, in (0, 1]
 * \param[out] lower lower triangle of S_n
 * \param[out] why reason when S is not a weighted-graph Laplacian (a positive off-diagonal entry)
 * \return false (and `why`) when S has a positive off-diagonal entry
 */
bool
sparsifyLaplacian(const Eigen::SparseMatrix<double>& stiffness, const Eigen::VectorXd& mass, double ratio,
                  Eigen::SparseMatrix<double>& lower, std::string& why);

} // namespace detail
} // namespace pcl_pbmh
