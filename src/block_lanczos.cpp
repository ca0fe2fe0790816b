/*
 * pcl_pbmh (internal): thick-restart block Lanczos (see block_lanczos.h).
 *
 * Notation: V = [V_0 .. V_{m-1}] is the M-orthonormal basis (N x m), T = V^T M A V its projection.
 * Every expansion applies A to the last block of V, orthogonalises the result against all of V
 * (those coefficients are a column block of T) and M-orthonormalises it (W = Q R: R couples the new
 * block to the one it came from). With k = m - b columns whose image under A is known, the
 * relation A V_k = V_k T_k + V_last E holds (E = the last block row of T), so a Ritz pair
 * (theta, y) of T_k has the residual ||E y|| exactly, with no extra work. A thick restart keeps the
 * best Ritz vectors X = V_k Y and the last block: then A X = X Theta + V_last (E Y), i.e. T starts
 * again as diag(Theta) with the coupling row E Y.
 */
#include "block_lanczos.h"
#include "chunked_products.h"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <sstream>

namespace pcl_pbmh {
namespace detail {
namespace {

using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::VectorXd;

/// Deterministic block of uniform values in [-1, 1) (splitmix64; no std distribution, whose
/// output is implementation-defined).
MatrixXd
randomBlock(Index rows, Index cols, std::uint64_t& state)
{
  MatrixXd R(rows, cols);
  for (Index c = 0; c < cols; ++c)
    for (Index r = 0; r < rows; ++r) {
      std::uint64_t z = (state += 0x9E3779B97F4A7C15ull);
      z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
      z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
      z ^= z >> 31;
      R(r, c) = static_cast<double>(z >> 11) * 0x1.0p-52 - 1.0;
    }
  return R;
}

/// One Cholesky QR step in the M inner product: W = Q R with Q^T M Q = I. Fails (false) when the
/// Gram matrix is not safely positive definite (condition above ~1e12: the step would lose
/// orthogonality), so that the caller can fall back to column-wise Gram-Schmidt.
bool
choleskyQR(MatrixXd& W, const VectorXd& mass, MatrixXd& R)
{
  MatrixXd G;
  weightedInnerProducts(W, mass, W, G);
  Eigen::LLT<MatrixXd> llt(G);
  if (llt.info() != Eigen::Success)
    return false;
  R = llt.matrixU();
  const VectorXd d = R.diagonal().cwiseAbs();
  if (!(d.minCoeff() > 1e-6 * d.maxCoeff()))
    return false;
  R.triangularView<Eigen::Upper>().solveInPlace<Eigen::OnTheRight>(W);
  return true;
}

/// M-orthonormalise W (N x b), already orthogonal to V: W_in = Q R (R upper triangular, b x b),
/// W := Q. Cholesky QR twice (fast, BLAS 3); if a block is (nearly) rank deficient, column-wise
/// Gram-Schmidt, where a column without a new direction gets R(j, j) = 0 and is replaced by a new
/// direction from the operator's range (A applied to a random vector), so the basis stays
/// complete and in that range.
void
orthonormalizeBlock(MatrixXd& W, const Eigen::Ref<const MatrixXd>& V, const VectorXd& mass,
                    const BlockOperator& apply, std::uint64_t& state, int& applications, MatrixXd& R,
                    MatrixXd& original)
{
  original = W; // the caller's buffer: the same size every block, so no fresh pages
  MatrixXd R1, R2;
  if (choleskyQR(W, mass, R1) && choleskyQR(W, mass, R2)) {
    R = R2 * R1;
    return;
  }
  W = original;
  const Index b = W.cols();
  R = MatrixXd::Zero(b, b);
  for (Index j = 0; j < b; ++j) {
    VectorXd w = W.col(j);
    const double before = std::sqrt(w.dot(mass.cwiseProduct(w)));
    for (int pass = 0; pass < 2; ++pass)
      for (Index i = 0; i < j; ++i) {
        const double c = W.col(i).dot(mass.cwiseProduct(w));
        w -= c * W.col(i);
        R(i, j) += c;
      }
    double norm = std::sqrt(w.dot(mass.cwiseProduct(w)));
    if (norm > 1e-10 * before && norm > 0.0) {
      R(j, j) = norm;
      W.col(j) = w / norm;
      continue;
    }
    // No new direction: take one from the operator's range, orthogonal to V and to W's columns.
    for (int attempt = 0; attempt < 3 && !(norm > 0.0); ++attempt) {
      MatrixXd y;
      apply(randomBlock(W.rows(), 1, state), y);
      ++applications;
      orthogonalizeAgainst(V, mass, y);
      if (j > 0)
        orthogonalizeAgainst(W.leftCols(j), mass, y);
      norm = std::sqrt(y.col(0).dot(mass.cwiseProduct(y.col(0))));
      if (norm > 0.0)
        W.col(j) = y.col(0) / norm;
    }
    if (!(norm > 0.0))
      W.col(j).setZero(); // the operator's range is exhausted (caller's sizes prevent this)
  }
}

} // namespace

bool
blockLanczosLargest(const BlockOperator& apply, const VectorXd& mass, const BlockLanczosOptions& options,
                    BlockLanczosResult& result, std::string& error)
{
  result = BlockLanczosResult();
  const Index N = mass.size();
  const int nev = options.nev;
  const int b = std::max(1, options.block_size);
  int m_max = options.max_dimension > 0 ? options.max_dimension : nev + std::max(nev, 4 * b);
  m_max = static_cast<int>(std::min<Index>(m_max, N));
  // At least the wanted pairs, one block of residual directions and one block to expand into.
  if (nev < 1 || nev + 2 * b > m_max) {
    std::ostringstream s;
    s << "block Lanczos: " << nev << " pairs with blocks of " << b << " need more than " << m_max
      << " basis vectors (cloud too small for this many bases)";
    error = s.str();
    return false;
  }
  std::uint64_t state = options.seed;

  MatrixXd V(N, m_max);
  MatrixXd T = MatrixXd::Zero(m_max, m_max);
  // Start block: A applied to a random block (already in A's range, and smoother).
  MatrixXd W;
  apply(randomBlock(N, b, state), W);
  result.applications += b;
  ++result.block_applications;
  MatrixXd R;
  MatrixXd saved; // orthonormalizeBlock's copy of W, reused block after block
  orthonormalizeBlock(W, V.leftCols(0), mass, apply, state, result.applications, R, saved);
  V.leftCols(b) = W;
  int m = b;

  // Thick restart keeps the wanted pairs plus half of the rest of the space.
  const int keep = std::max(nev, std::min(m_max - 2 * b, nev + (m_max - nev - b) / 2));
  int converged = 0;
  double applied_since_check = 0.0; // columns applied since the last Rayleigh-Ritz check
  // Expand: apply A to the last block, orthogonalise, append; check; restart when full. The
  // sizes checked above guarantee m + b <= m_max at the top of every pass (a restart leaves
  // keep + b <= m_max - b).
  while (m + b <= m_max) {
    {
      apply(V.middleCols(m - b, b), W);
      result.applications += b;
      ++result.block_applications;
      const MatrixXd C = orthogonalizeAgainst(V.leftCols(m), mass, W);
      T.block(0, m - b, m, b) = C;
      orthonormalizeBlock(W, V.leftCols(m), mass, apply, state, result.applications, R, saved);
      T.block(m, m - b, b, b) = R;
      V.middleCols(m, b) = W;
      m += b;

      const int k = m - b;
      if (k < nev) // not yet as many known images as wanted pairs (m + b <= m_max still holds)
        continue;
      applied_since_check += b;
      const bool full = m + b > m_max;
      if (!full && applied_since_check * options.column_cost < 4.0 * 9.0 * std::pow(static_cast<double>(k), 3))
        continue;
      applied_since_check = 0;
      // Rayleigh-Ritz on the k columns whose image is known (Ritz values descending).
      const MatrixXd Tk = 0.5 * (T.topLeftCorner(k, k) + T.topLeftCorner(k, k).transpose());
      Eigen::SelfAdjointEigenSolver<MatrixXd> ritz(Tk);
      if (ritz.info() != Eigen::Success) {
        error = "block Lanczos: Rayleigh-Ritz eigen solve failed";
        return false;
      }
      const MatrixXd Y = ritz.eigenvectors().rowwise().reverse();
      const VectorXd theta = ritz.eigenvalues().reverse();
      const MatrixXd residual = T.block(k, 0, b, k) * Y.leftCols(nev);
      converged = 0;
      while (converged < nev &&
             residual.col(converged).norm() <= options.tolerance * std::abs(theta(converged)))
        ++converged;
      if (options.progress)
        options.progress(converged);

      if (converged == nev) {
        result.values = theta.head(nev);
        result.vectors.resize(N, nev);
        combineColumns(V.leftCols(k), Y.leftCols(nev), 1.0, 0.0, result.vectors);
        return true;
      }
      if (full) {
        // Thick restart: V = [X_keep, V_last], T = [[Theta, (E Y)^T], [E Y, *]].
        if (result.restarts >= options.max_restarts) {
          std::ostringstream s;
          s << "eigen solver did not converge (" << converged << " of " << nev << " pairs after "
            << result.restarts << " restarts, " << m_max << " basis vectors, blocks of " << b << ")";
          error = s.str();
          return false;
        }
        ++result.restarts;
        MatrixXd X(N, keep);
        combineColumns(V.leftCols(k), Y.leftCols(keep), 1.0, 0.0, X);
        const MatrixXd last = V.middleCols(k, b);
        const MatrixXd coupling = T.block(k, 0, b, k) * Y.leftCols(keep);
        V.leftCols(keep) = X;
        V.middleCols(keep, b) = last;
        T.setZero();
        T.topLeftCorner(keep, keep).diagonal() = theta.head(keep);
        T.block(keep, 0, b, keep) = coupling;
        T.block(0, keep, keep, b) = coupling.transpose();
        m = keep + b;
      }
    }
  }
  error = "block Lanczos: internal size error";
  return false;
}

} // namespace detail
} // namespace pcl_pbmh
