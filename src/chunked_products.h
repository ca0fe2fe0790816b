/*
 * pcl_pbmh (internal): dense products over the N rows of tall matrices, in fixed chunks of rows.
 *
 * Why not Eigen's product directly: Eigen parallelises a product with OpenMP at a fine grain,
 * which slowed the eigen solve down up to 5x on a machine whose cores were busy (measured,
 * docs/BENCHMARKS.md); and the system BLAS (OpenBLAS) gives results that depend on its thread
 * count. Here every chunk is one single-threaded Eigen product, chunks run in parallel (one OpenMP
 * region per call), and sums over chunks are added in chunk order: the result is the same bits
 * for any number of threads.
 */
#pragma once

#include <Eigen/Core>

#include <algorithm>
#include <cstddef>
#include <vector>

namespace pcl_pbmh {
namespace detail {

/// Rows per chunk: fixed (never derived from the thread count), so results do not depend on it.
constexpr Eigen::Index kChunkRows = 4096;

/// C = A^T B (A: N x m, B: N x b, C: m x b).
inline void
innerProducts(const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::MatrixXd>& B,
              Eigen::MatrixXd& C)
{
  const Eigen::Index rows = A.rows(), chunks = (rows + kChunkRows - 1) / kChunkRows;
  std::vector<Eigen::MatrixXd> partial(static_cast<std::size_t>(chunks));
#pragma omp parallel for schedule(static)
  for (Eigen::Index c = 0; c < chunks; ++c) {
    const Eigen::Index begin = c * kChunkRows, size = std::min(kChunkRows, rows - begin);
    partial[static_cast<std::size_t>(c)].noalias() = A.middleRows(begin, size).transpose() * B.middleRows(begin, size);
  }
  C = Eigen::MatrixXd::Zero(A.cols(), B.cols());
  for (const Eigen::MatrixXd& p : partial)
    C += p;
}

/// Y = alpha A X + beta Y (A: N x m, X: m x b, Y: N x b), chunk of rows by chunk of rows.
inline void
combineColumns(const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::MatrixXd>& X, double alpha,
               double beta, Eigen::Ref<Eigen::MatrixXd> Y)
{
  const Eigen::Index rows = A.rows(), chunks = (rows + kChunkRows - 1) / kChunkRows;
#pragma omp parallel for schedule(static)
  for (Eigen::Index c = 0; c < chunks; ++c) {
    const Eigen::Index begin = c * kChunkRows, size = std::min(kChunkRows, rows - begin);
    auto y = Y.middleRows(begin, size);
    if (beta == 0.0)
      y.noalias() = alpha * (A.middleRows(begin, size) * X);
    else {
      y *= beta;
      y.noalias() += alpha * (A.middleRows(begin, size) * X);
    }
  }
}

/// C = A^T diag(w) B (A: N x m, B: N x b, w: N weights, C: m x b), without an N x b temporary.
inline void
weightedInnerProducts(const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::VectorXd& w,
                      const Eigen::Ref<const Eigen::MatrixXd>& B, Eigen::MatrixXd& C)
{
  const Eigen::Index rows = A.rows(), chunks = (rows + kChunkRows - 1) / kChunkRows;
  std::vector<Eigen::MatrixXd> partial(static_cast<std::size_t>(chunks));
#pragma omp parallel for schedule(static)
  for (Eigen::Index c = 0; c < chunks; ++c) {
    const Eigen::Index begin = c * kChunkRows, size = std::min(kChunkRows, rows - begin);
    const Eigen::MatrixXd weighted = w.segment(begin, size).asDiagonal() * B.middleRows(begin, size);
    partial[static_cast<std::size_t>(c)].noalias() = A.middleRows(begin, size).transpose() * weighted;
  }
  C = Eigen::MatrixXd::Zero(A.cols(), B.cols());
  for (const Eigen::MatrixXd& p : partial)
    C += p;
}

/// W := W - V (V^T M W), twice (classical Gram-Schmidt with re-orthogonalisation, M = diag(mass));
/// V must be M-orthonormal. Returns the accumulated coefficients V^T M W_in (rows of V).
inline Eigen::MatrixXd
orthogonalizeAgainst(const Eigen::Ref<const Eigen::MatrixXd>& V, const Eigen::VectorXd& mass, Eigen::MatrixXd& W)
{
  Eigen::MatrixXd C = Eigen::MatrixXd::Zero(V.cols(), W.cols());
  if (V.cols() == 0 || W.cols() == 0)
    return C;
  Eigen::MatrixXd coefficients;
  for (int pass = 0; pass < 2; ++pass) {
    weightedInnerProducts(V, mass, W, coefficients); // V^T M W
    combineColumns(V, coefficients, -1.0, 1.0, W);   // W -= V (V^T M W)
    C += coefficients;
  }
  return C;
}

} // namespace detail
} // namespace pcl_pbmh
