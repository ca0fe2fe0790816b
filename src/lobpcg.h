/*
 * pcl_pbmh (internal): block LOBPCG (locally optimal block preconditioned conjugate gradient) for
 * the smallest eigenpairs of S x = lambda M x, S symmetric positive semidefinite, M diagonal > 0.
 *
 * Why it is here: the shift-invert Lanczos needs a Cholesky factor of S itself, whose fill grows
 * with S's width (hundreds of nonzeros per row for the heat-kernel operator of an irregular cloud)
 * and with N log N; at a million points that factor alone exceeds 12 GB. LOBPCG needs only products
 * with S and a preconditioner T ~ (S - sigma M)^-1, which may be the factor of a much sparser
 * operator with the same low spectrum up to a bounded factor (see laplacian_sparsification.h). It
 * converges to the eigenpairs of S itself: the preconditioner changes the speed, never the answer.
 */
#pragma once

#include "block_lanczos.h" // BlockOperator

#include <Eigen/Core>

#include <functional>
#include <string>

namespace pcl_pbmh {
namespace detail {

/// Options of lobpcgSmallest().
struct LobpcgOptions
{
  int nev = 10; ///< wanted pairs: the nev smallest (the start block may have more columns: guards)
  /// Pair j is converged when ||S x_j - lambda_j M x_j||_{M^-1} <= tolerance * lambda_scale, with
  /// lambda_scale the largest wanted Ritz value (a relative residual that stays meaningful for the
  /// zero eigenvalue of a Laplacian). Eigenvalue errors are then ~ tolerance^2 lambda_scale^2 / gap.
  double tolerance = 1e-6;
  int max_iterations = 300;
  /// Called after every iteration with the number of converged wanted pairs; may be empty.
  std::function<void(int converged)> progress;
};

/// Result of lobpcgSmallest().
struct LobpcgResult
{
  Eigen::VectorXd values;  ///< nev smallest Ritz values, ascending
  Eigen::MatrixXd vectors; ///< N x nev Ritz vectors, M-orthonormal
  int iterations = 0;
  int preconditioned_columns = 0; ///< columns the preconditioner was applied to
  int stiffness_columns = 0;      ///< columns S was applied to
  double worst_residual = 0.0;    ///< largest relative residual of the wanted pairs at the end
};

/** \brief nev smallest eigenpairs of S x = lambda M x by block LOBPCG with soft locking.
 *
 * Each iteration: residuals R = S X - M X Lambda of the wanted, not yet converged columns,
 * preconditioned directions W = T R, the search space [X, W, P] (P: the previous step's update
 * directions), W M-orthogonalised against X by one classical Gram-Schmidt pass, W and P each
 * M-orthonormalised implicitly (a triangular transform from the Cholesky factor of their
 * diagonally scaled Gram matrix, applied to the small Rayleigh-Ritz matrices and coefficients
 * only; explicit SVQB, which drops numerically dependent directions instead of failing, where
 * that Cholesky is unsafe), and Rayleigh-Ritz with S on it using the computed Gram matrix.
 * Converged columns stay in X (soft locking) but get no new directions. Deterministic:
 * fixed-order dense products (blas_block_products.h).
 *
 * \param[in] stiffness Y = S X
 * \param[in] preconditioner Y = T X, T symmetric positive definite (~ (S - sigma M)^-1)
 * \param[in] mass diagonal of M
 * \param[in] start N x m start block, m >= nev (need not be orthonormal; columns beyond nev are
 *            guards that speed up the convergence of the highest wanted pairs)
 * \return false with a one-line `error` on bad sizes, a start block of too low rank, or no
 *         convergence within max_iterations
 */
bool
lobpcgSmallest(const BlockOperator& stiffness, const BlockOperator& preconditioner, const Eigen::VectorXd& mass,
               Eigen::MatrixXd start, const LobpcgOptions& options, LobpcgResult& result, std::string& error);

} // namespace detail
} // namespace pcl_pbmh
