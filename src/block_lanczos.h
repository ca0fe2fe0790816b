/*
 * pcl_pbmh (internal): thick-restart block Lanczos for the largest eigenpairs of an operator that is
 * self-adjoint in the M inner product <x, y>_M = x^T M y (M diagonal, > 0).
 *
 * Why a block method: the operator used here is a shift-invert solve with a sparse Cholesky
 * factor. A single-vector Lanczos (Spectra) reads the whole factor twice per vector, which is
 * memory-bound; a solve with b right-hand sides at once reads it once per block and runs as
 * BLAS 3 (CHOLMOD's supernodal triangular solves), several times faster per vector. The price is a
 * somewhat larger Krylov space for the same accuracy (docs/BENCHMARKS.md has the measurements).
 */
#pragma once

#include <Eigen/Core>

#include <cstdint>
#include <functional>
#include <string>

namespace pcl_pbmh {
namespace detail {

/// Y = A X for an N x b block X (Y is resized by the callee). A must be self-adjoint and positive
/// semidefinite in the M inner product, and its range must contain every vector the method should
/// find (deflation by projection is the caller's business: the method only ever combines outputs
/// of A, so a projected A keeps the whole basis in the projected space).
using BlockOperator = std::function<void(const Eigen::MatrixXd& X, Eigen::MatrixXd& Y)>;

/// Options of blockLanczosLargest().
struct BlockLanczosOptions
{
  int nev = 10;              ///< number of wanted eigenpairs (the largest eigenvalues of A)
  int block_size = 32;       ///< columns per application of A
  int max_dimension = 0;     ///< basis columns before a thick restart; 0 = nev + max(nev, 4 block_size)
  double tolerance = 1e-10;  ///< converged when ||A x - theta x||_M <= tolerance * theta
  int max_restarts = 1000;   ///< thick restarts before giving up
  std::uint64_t seed = 1;    ///< seed of the (deterministic) random start block
  /// Floating-point operations of applying A to one column (for a solve with a Cholesky factor:
  /// about 4 x its nonzeros). Used to space the convergence checks: a Rayleigh-Ritz step on k
  /// basis vectors costs ~9 k^3 operations, so it is done only once the columns applied since
  /// the previous check cost at least 4x that (checks stay below ~25 % of the solve time) and
  /// whenever the basis is full. 0 = check after every block.
  double column_cost = 0.0;
  /// Called after every Rayleigh-Ritz check with the number of converged wanted pairs; may be empty.
  std::function<void(int converged)> progress;
};

/// Result of blockLanczosLargest().
struct BlockLanczosResult
{
  Eigen::VectorXd values;   ///< nev largest Ritz values theta, descending
  Eigen::MatrixXd vectors;  ///< N x nev Ritz vectors, M-orthonormal, in the order of values
  int applications = 0;     ///< columns A was applied to (the number of single solves it replaces)
  int block_applications = 0;
  int restarts = 0;
};

/** \brief nev largest eigenpairs of A (see BlockOperator) by block Lanczos with full
 *  re-orthogonalisation (classical Gram-Schmidt, twice) and thick restarts that keep the best Ritz
 *  vectors. Deterministic: the start block comes from a fixed-seed generator, and every reduction is
 *  a dense product in a fixed order.
 *
 * \param[in] apply the operator A
 * \param[in] mass diagonal of M, N entries > 0
 * \return false with a one-line `error` when the options do not fit N or no convergence after
 *         max_restarts restarts
 */
bool
blockLanczosLargest(const BlockOperator& apply, const Eigen::VectorXd& mass, const BlockLanczosOptions& options,
                    BlockLanczosResult& result, std::string& error);

} // namespace detail
} // namespace pcl_pbmh
