/*
 * pcl_pbmh (internal): block LOBPCG with soft locking (see lobpcg.h).
 *
 * State between iterations: X (N x m, M-orthonormal Ritz vectors), AX = S X, the Ritz values, and
 * P (the previous update directions of the columns that were still active). AX is carried along by
 * the same linear combinations as X, so S is applied once per iteration, to the new directions only.
 * W and P (and S W, S P) are never normalised in place: their normalising transforms travel with
 * the Rayleigh-Ritz coefficients (ImplicitOrthonormalization).
 */
#include "lobpcg.h"
#include "blas_block_products.h"
#include "chunked_products.h"
#include "single_threaded_blas.h"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <vector>

namespace pcl_pbmh {
namespace detail {
namespace {

using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::VectorXd;

/// Relative eigenvalue of the Gram matrix below which SVQB drops a direction as dependent. The
/// Gram matrix holds squared singular values: 1e-14 is a singular value of 1e-7 relative to the
/// largest, below which a direction is mostly round-off of the others after normalisation.
constexpr double kDependentDirection = 1e-14;

/// Y := Y C in place (C square), chunk of rows by chunk of rows.
void
transformInPlace(MatrixXd& Y, const MatrixXd& C)
{
  blasCombineByRows(Y.rows(), {{&Y, &C}}, C.cols(),
                    [&Y](Index begin, Index size, const MatrixXd& rows) { Y.middleRows(begin, size) = rows; });
}

/// M-orthonormalise the columns of Z (SVQB): with G = Z^T M Z and D = diag(G)^-1/2, the
/// eigendecomposition D G D = U Sigma U^T gives Z := Z D U Sigma^-1/2, keeping only the
/// eigen-directions with Sigma above kDependentDirection times the largest (so a rank-deficient Z
/// loses columns instead of producing garbage). Returns the number of columns kept.
Index
svqb(MatrixXd& Z, const VectorXd& mass)
{
  if (Z.cols() == 0)
    return 0;
  MatrixXd G;
  blasWeightedGram(Z, mass, G);
  VectorXd scale(G.rows());
  for (Index i = 0; i < G.rows(); ++i)
    scale(i) = G(i, i) > 0.0 ? 1.0 / std::sqrt(G(i, i)) : 0.0;
  MatrixXd scaled = scale.asDiagonal() * G * scale.asDiagonal();
  scaled = 0.5 * (scaled + scaled.transpose()).eval();
  Eigen::SelfAdjointEigenSolver<MatrixXd> eig(scaled);
  const VectorXd& sigma = eig.eigenvalues(); // ascending
  const double largest = sigma.size() > 0 ? sigma(sigma.size() - 1) : 0.0;
  Index first = 0;
  while (first < sigma.size() && !(sigma(first) > kDependentDirection * largest))
    ++first;
  const Index kept = sigma.size() - first;
  MatrixXd C = scale.asDiagonal() * eig.eigenvectors().rightCols(kept);
  for (Index j = 0; j < kept; ++j)
    C.col(j) /= std::sqrt(sigma(first + j));
  MatrixXd orthonormal(Z.rows(), kept);
  blasCombineColumns(Z, C, 1.0, 0.0, orthonormal);
  Z.swap(orthonormal);
  return kept;
}

/// A block Y (N x k) M-orthonormalised implicitly: Y T has the Gram matrix I. The transform is
/// only ever applied to small matrices (the Rayleigh-Ritz blocks and coefficients), never to Y or
/// S Y themselves: that saves 3 k^2 multiply-adds per row and iteration (W, P and S P), ~12 % of
/// the iteration's dense work at n = 100.
struct ImplicitOrthonormalization
{
  Eigen::MatrixXd gram;      ///< k x k: Y^T M Y
  Eigen::MatrixXd transform; ///< k x k upper triangular T = D L^-T, D = diag(gram)^-1/2, L L^T = D gram D
};

/// The implicit normalisation of a block that is already M-orthonormal (after SVQB).
ImplicitOrthonormalization
identityNormalization(Index k)
{
  return {MatrixXd::Identity(k, k), MatrixXd::Identity(k, k)};
}

/// Cholesky of the diagonally scaled Gram matrix of Y (column scales differ by orders of magnitude:
/// the preconditioned residuals shrink at different rates). Returns false where Y is too close to
/// rank deficient for it (the Cholesky factor's diagonal below 1e-6 of its largest, i.e. a
/// condition number of the scaled Gram matrix near 1e12): the caller then uses SVQB, which drops
/// the dependent directions explicitly.
bool
implicitOrthonormalization(const MatrixXd& Y, const VectorXd& mass, ImplicitOrthonormalization& result)
{
  const Index k = Y.cols();
  if (k == 0) {
    result = identityNormalization(0);
    return true;
  }
  blasWeightedGram(Y, mass, result.gram);
  VectorXd scale(k);
  for (Index i = 0; i < k; ++i) {
    if (!(result.gram(i, i) > 0.0))
      return false;
    scale(i) = 1.0 / std::sqrt(result.gram(i, i));
  }
  const MatrixXd scaled = scale.asDiagonal() * result.gram * scale.asDiagonal();
  Eigen::LLT<MatrixXd> llt(scaled);
  if (llt.info() != Eigen::Success)
    return false;
  const VectorXd d = llt.matrixL().toDenseMatrix().diagonal();
  if (!(d.minCoeff() > 1e-6 * d.maxCoeff()))
    return false;
  result.transform = scale.asDiagonal() * llt.matrixU().solve(MatrixXd::Identity(k, k));
  return true;
}

/// Rayleigh-Ritz of S on [X, W T_w, P T_p] (X M-orthonormal Ritz vectors, X^T S X =
/// diag(values); W roughly M-orthogonal to X; T_w and T_p their implicit normalisations): the
/// generalized projected problem with the computed Gram matrix (not assumed to be I off X's
/// block). On output C holds the m smallest Ritz vectors' coefficients on the raw blocks, rows in
/// the order X, W, P (the normalisations folded in). Returns false when the Gram matrix is not
/// safely positive definite (the caller then drops P).
bool
projectedEigenvectors(const MatrixXd& X, const VectorXd& values, const MatrixXd& W,
                      const MatrixXd& AW, const ImplicitOrthonormalization& w_norm, const MatrixXd& P,
                      const MatrixXd& AP, const ImplicitOrthonormalization& p_norm, const VectorXd& mass, MatrixXd& C,
                      VectorXd& ritz)
{
  const Index m = X.cols(), kw = W.cols(), kp = P.cols(), k = m + kw + kp;
  // H and G on the raw blocks first, then the congruence T = diag(I, T_w, T_p).
  MatrixXd H = MatrixXd::Zero(k, k), G = MatrixXd::Identity(k, k), block;
  H.topLeftCorner(m, m).diagonal() = values;
  auto put = [](MatrixXd& target, Index row, Index col, const MatrixXd& value) {
    target.block(row, col, value.rows(), value.cols()) = value;
    if (row != col)
      target.block(col, row, value.cols(), value.rows()) = value.transpose();
  };
  blasInnerProducts(X, AW, block);
  put(H, 0, m, block);
  blasInnerProducts(W, AW, block);
  put(H, m, m, 0.5 * (block + block.transpose()));
  blasWeightedInnerProducts(X, mass, W, block);
  put(G, 0, m, block);
  put(G, m, m, w_norm.gram);
  MatrixXd T = MatrixXd::Zero(k, k);
  T.topLeftCorner(m, m).setIdentity();
  T.block(m, m, kw, kw) = w_norm.transform;
  if (kp > 0) {
    blasInnerProducts(X, AP, block);
    put(H, 0, m + kw, block);
    blasInnerProducts(W, AP, block);
    put(H, m, m + kw, block);
    blasInnerProducts(P, AP, block);
    put(H, m + kw, m + kw, 0.5 * (block + block.transpose()));
    blasWeightedInnerProducts(X, mass, P, block);
    put(G, 0, m + kw, block);
    blasWeightedInnerProducts(W, mass, P, block);
    put(G, m, m + kw, block);
    put(G, m + kw, m + kw, p_norm.gram);
    T.bottomRightCorner(kp, kp) = p_norm.transform;
  }
  H = (T.transpose() * H * T).eval();
  G = (T.transpose() * G * T).eval();
  H = 0.5 * (H + H.transpose()).eval();
  G = 0.5 * (G + G.transpose()).eval();
  Eigen::LLT<MatrixXd> llt(G);
  if (llt.info() != Eigen::Success)
    return false;
  const VectorXd d = llt.matrixL().toDenseMatrix().diagonal();
  if (!(d.minCoeff() > 1e-4 * d.maxCoeff())) // condition of G above ~1e8: Ritz vectors would lose accuracy
    return false;
  // L^-1 H L^-T, its eigenvectors U, and C = T L^-T U.
  MatrixXd reduced = llt.matrixL().solve(H);
  reduced = llt.matrixL().solve(reduced.transpose()).eval();
  reduced = 0.5 * (reduced + reduced.transpose()).eval();
  Eigen::SelfAdjointEigenSolver<MatrixXd> eig(reduced);
  if (eig.info() != Eigen::Success)
    return false;
  ritz = eig.eigenvalues().head(m);
  C = T * llt.matrixU().solve(eig.eigenvectors().leftCols(m));
  return true;
}

/// With C = [Cx; Cw; Cp] the Ritz coefficients on [X, W, P] and `active` the columns that get a
/// next step: the update directions D = W Cw + P Cp (all m columns), X := X Cx + D and P := the
/// active columns of D, chunk of rows by chunk of rows on OpenMP threads, P in place where its
/// columns suffice.
/// (Forming D once for all columns costs m (kw + kp) + m^2 multiply-adds per row instead of
/// (m + ka)(kw + kp) + m^2 for separate X and P products.)
void
applyRitzUpdate(MatrixXd& X, const MatrixXd& W, MatrixXd& P, const MatrixXd& C, const std::vector<Index>& active)
{
  const Index m = X.cols(), kw = W.cols(), kp = P.cols(), ka = static_cast<Index>(active.size());
  const MatrixXd Cx = C.topRows(m), Cw = C.middleRows(m, kw), Cp = C.bottomRows(kp);
  // P_new has ka columns; it is written into P's storage where P has at least as many.
  const bool in_place = ka <= kp;
  MatrixXd grown;
  if (!in_place)
    grown.resize(X.rows(), ka);
  const Index rows = X.rows(), chunks = (rows + kBlasChunkRows - 1) / kBlasChunkRows;
#pragma omp parallel
  {
    MatrixXd x, d;
#pragma omp for schedule(dynamic, 1)
    for (Index chunk = 0; chunk < chunks; ++chunk) {
      const Index begin = chunk * kBlasChunkRows, size = std::min(kBlasChunkRows, rows - begin);
      x.resize(size, m);
      d.resize(size, m);
      gemm(false, false, size, m, kw, 1.0, W.data() + begin, rows, Cw.data(), kw, 0.0, d.data(), size);
      if (kp > 0)
        gemm(false, false, size, m, kp, 1.0, P.data() + begin, rows, Cp.data(), kp, 1.0, d.data(), size);
      x = d;
      gemm(false, false, size, m, m, 1.0, X.data() + begin, rows, Cx.data(), m, 1.0, x.data(), size);
      X.middleRows(begin, size) = x;
      auto target = in_place ? P.block(begin, 0, size, ka) : grown.middleRows(begin, size);
      for (Index a = 0; a < ka; ++a)
        target.col(a) = d.col(active[static_cast<std::size_t>(a)]);
    }
  }
  if (in_place)
    P.conservativeResize(Eigen::NoChange, ka);
  else
    P.swap(grown);
}

} // namespace

bool
lobpcgSmallest(const BlockOperator& stiffness, const BlockOperator& preconditioner, const VectorXd& mass,
               MatrixXd start, const LobpcgOptions& options, LobpcgResult& result, std::string& error)
{
  result = LobpcgResult();
  // The dense products spread their row chunks over the OpenMP threads themselves (see
  // blas_block_products.h): OpenBLAS at one thread meanwhile.
  const SingleThreadedBlas single_threaded;
  const Index N = mass.size();
  const int nev = options.nev;
  if (start.rows() != N || nev < 1 || start.cols() < nev || 3 * start.cols() > N) {
    std::ostringstream s;
    s << "LOBPCG: a start block of " << start.cols() << " columns for " << nev << " pairs does not fit " << N
      << " rows";
    error = s.str();
    return false;
  }
  MatrixXd X = std::move(start);
  svqb(X, mass);
  svqb(X, mass); // a second pass restores orthonormality lost to a badly conditioned start
  if (X.cols() < nev) {
    error = "LOBPCG: the start block has fewer independent columns than wanted pairs";
    return false;
  }
  const Index m = X.cols();
  MatrixXd AX;
  stiffness(X, AX);
  result.stiffness_columns += static_cast<int>(m);
  VectorXd values;
  {
    MatrixXd H;
    blasInnerProducts(X, AX, H);
    H = 0.5 * (H + H.transpose()).eval();
    Eigen::SelfAdjointEigenSolver<MatrixXd> eig(H);
    if (eig.info() != Eigen::Success) {
      error = "LOBPCG: Rayleigh-Ritz eigen solve failed";
      return false;
    }
    values = eig.eigenvalues();
    transformInPlace(X, eig.eigenvectors());
    transformInPlace(AX, eig.eigenvectors());
  }

  const VectorXd inverse_mass = mass.cwiseInverse();
  MatrixXd P(N, 0), AP(N, 0);
  // Two N x k blocks kept across iterations (fresh blocks cost a page fault per 4 KB, a large share
  // of the time at a million points): W, and AW, whose storage first holds the residuals that W is
  // preconditioned from (AW is dead from the Ritz update to the next product with S).
  MatrixXd W, AW;
  std::vector<Index> active;
  for (int iteration = 0;; ++iteration) {
    // Residuals of the wanted columns, in the M^-1 norm (the dual norm of M-orthonormal vectors),
    // relative to the largest wanted Ritz value.
    const double lambda_scale = std::max(values(nev - 1), std::numeric_limits<double>::min());
    std::vector<double> norms(static_cast<std::size_t>(nev));
#pragma omp parallel for schedule(static)
    for (Index j = 0; j < nev; ++j) {
      const double* ax = AX.col(j).data();
      const double* x = X.col(j).data();
      double sum = 0.0;
      for (Index i = 0; i < N; ++i) {
        const double r = ax[i] - values(j) * mass(i) * x[i];
        sum += r * r * inverse_mass(i);
      }
      norms[static_cast<std::size_t>(j)] = std::sqrt(sum) / lambda_scale;
    }
    active.clear();
    double worst = 0.0;
    for (Index j = 0; j < nev; ++j) {
      worst = std::max(worst, norms[static_cast<std::size_t>(j)]);
      if (!(norms[static_cast<std::size_t>(j)] <= options.tolerance))
        active.push_back(j);
    }
    result.worst_residual = worst;
    result.iterations = iteration;
    if (options.progress)
      options.progress(nev - static_cast<int>(active.size()));
    if (active.empty())
      break;
    if (iteration >= options.max_iterations) {
      std::ostringstream s;
      s << "eigen solver did not converge (LOBPCG: " << nev - static_cast<int>(active.size()) << " of " << nev
        << " pairs after " << iteration << " iterations, worst relative residual " << worst << ")";
      error = s.str();
      return false;
    }
    // New directions: preconditioned residuals of the active columns, M-orthogonalised against X
    // (one pass: the Rayleigh-Ritz below uses the computed Gram matrix, so a remainder is harmless)
    // and M-orthonormalised.
    {
      MatrixXd& residuals = AW;
      residuals.resize(N, static_cast<Index>(active.size()));
#pragma omp parallel for schedule(static)
      for (Index a = 0; a < residuals.cols(); ++a) {
        const Index j = active[static_cast<std::size_t>(a)];
        residuals.col(a) = AX.col(j) - values(j) * mass.cwiseProduct(X.col(j));
      }
      preconditioner(residuals, W);
      result.preconditioned_columns += static_cast<int>(residuals.cols());
    }
    MatrixXd coefficients;
    blasWeightedInnerProducts(X, mass, W, coefficients);
    blasCombineColumns(X, coefficients, -1.0, 1.0, W);
    // W and P are M-orthonormalised implicitly (their transforms enter the Rayleigh-Ritz and the
    // update's coefficients); SVQB explicitly only where the Cholesky of a Gram matrix is unsafe.
    ImplicitOrthonormalization w_norm, p_norm;
    if (!implicitOrthonormalization(W, mass, w_norm)) {
      svqb(W, mass);
      w_norm = identityNormalization(W.cols());
    }
    if (W.cols() == 0) {
      error = "LOBPCG: no new search directions (the preconditioner maps the residuals into the current basis)";
      return false;
    }
    stiffness(W, AW);
    result.stiffness_columns += static_cast<int>(W.cols());
    if (!implicitOrthonormalization(P, mass, p_norm)) {
      svqb(P, mass);
      p_norm = identityNormalization(P.cols());
      stiffness(P, AP);
      result.stiffness_columns += static_cast<int>(P.cols());
    }
    MatrixXd C;
    VectorXd ritz;
    bool projected = projectedEigenvectors(X, values, W, AW, w_norm, P, AP, p_norm, mass, C, ritz);
    if (!projected && P.cols() > 0) {
      // [X, W, P] is numerically dependent (P nearly in the span of X and W, as happens near
      // convergence): restart the conjugate directions.
      P.resize(N, 0);
      AP.resize(N, 0);
      p_norm = identityNormalization(0);
      projected = projectedEigenvectors(X, values, W, AW, w_norm, P, AP, p_norm, mass, C, ritz);
    }
    if (!projected && W.cols() > 0) {
      // W itself too close to X after one pass: orthogonalise it fully and try once more.
      orthogonalizeAgainst(X, mass, W);
      svqb(W, mass);
      w_norm = identityNormalization(W.cols());
      stiffness(W, AW);
      result.stiffness_columns += static_cast<int>(W.cols());
      projected = projectedEigenvectors(X, values, W, AW, w_norm, P, AP, p_norm, mass, C, ritz);
    }
    if (!projected) {
      error = "LOBPCG: Rayleigh-Ritz eigen solve failed (search space numerically dependent)";
      return false;
    }
    applyRitzUpdate(X, W, P, C, active);
    applyRitzUpdate(AX, AW, AP, C, active);
    values = ritz;
  }
  // Final Rayleigh-Ritz of the wanted columns with their own Gram matrix: removes the slow drift
  // of X's M-orthonormality over the iterations (each update assumed it exact).
  // The iteration's blocks go first: this is where the result is allocated, and at a million
  // points each block is 0.8 GB.
  for (MatrixXd* block : {&P, &AP, &W, &AW})
    block->resize(0, 0);
  MatrixXd G, H;
  blasWeightedGram(X.leftCols(nev), mass, G);
  blasInnerProducts(X.leftCols(nev), AX.leftCols(nev), H);
  AX.resize(0, 0);
  Eigen::GeneralizedSelfAdjointEigenSolver<MatrixXd> eig(0.5 * (H + H.transpose()), 0.5 * (G + G.transpose()));
  if (eig.info() != Eigen::Success) {
    error = "LOBPCG: final Rayleigh-Ritz failed";
    return false;
  }
  result.values = eig.eigenvalues();
  result.vectors.resize(N, nev);
  blasCombineColumns(X.leftCols(nev), eig.eigenvectors(), 1.0, 0.0, result.vectors);
  return true;
}

} // namespace detail
} // namespace pcl_pbmh
