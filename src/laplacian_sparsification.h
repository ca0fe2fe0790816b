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
 * kernel's second moment), which is what a preconditioner needs. That is the solver's default;
 * computeManifoldHarmonics passes e^-1 for kernels of t >= 2 h^2 (automaticPreconditionerRatio:
 * a fraction ~0.26, two more LOBPCG iterations, 0.43x the factor on random clouds).
 */
#pragma once

#include <Eigen/Core>
#include <Eigen/SparseCore>

#include <algorithm>
#include <string>
#include <vector>

namespace pcl_pbmh {
namespace detail {

/** \brief The strong edges of a weighted-graph Laplacian S with mass M: (r, c), r != c, with
 *  s_rc >= ratio * min(s_max(r), s_max(c)), s_rc = -S_rc / (m_r m_c) the kernel strength and
 *  s_max(i) the strongest edge of row i. Symmetric (an edge is strong if either end would keep
 *  it). Shared by the sparsified preconditioner and the aggregation of the coarse start
 *  (coarse_space.h), so both see the same near neighbourhood. */
class StrongEdges
{
public:
  /** \brief Strongest edge per row of S (N x N, symmetric, full storage; mass: N entries > 0).
   *  \return false (and `why`) when S has a positive off-diagonal entry (not a graph Laplacian) */
  bool
  build(const Eigen::SparseMatrix<double>& stiffness, const Eigen::VectorXd& mass, double ratio, std::string& why);

  /// Whether the off-diagonal entry S_rc = value is a strong edge.
  bool
  operator()(Eigen::Index r, Eigen::Index c, double value) const
  {
    const double s = -value / ((*mass_)(r) * (*mass_)(c));
    return s >= ratio_ * std::min(strongest_[static_cast<std::size_t>(r)], strongest_[static_cast<std::size_t>(c)]);
  }

private:
  const Eigen::VectorXd* mass_ = nullptr;
  std::vector<double> strongest_;
  double ratio_ = 1.0;
};

/** \brief Lower triangle (diagonal included) of the sparsified Laplacian S_n (see above): S's
 *  strong edges, and a diagonal that keeps S_n 1 = S 1.
 *
 * \param[in] stiffness S, N x N, symmetric, full storage
 * \param[in] strong S's strong edges (built from the same S)
 * \param[out] lower lower triangle of S_n. StorageIndex: instantiated for long, CHOLMOD's 64-bit
 *             index on Linux (written directly: Eigen's conversion from an int matrix took 0.5 s
 *             for the 4.4e6 entries at 250,000 random points, longer than sparsifying)
 */
template <typename StorageIndex>
void
sparsifyLaplacian(const Eigen::SparseMatrix<double>& stiffness, const StrongEdges& strong,
                  Eigen::SparseMatrix<double, Eigen::ColMajor, StorageIndex>& lower);

} // namespace detail
} // namespace pcl_pbmh
