/*
 * pcl_pbmh: smallest eigenpairs of S h = lambda M h for a sparse symmetric PSD S and diagonal M > 0.
 */
#pragma once

#include <Eigen/Core>
#include <Eigen/SparseCore>

#include <pcl_pbmh/process_memory.h>

#include <cstddef>
#include <string>

namespace pcl_pbmh {

/** \brief Sparse factorisation used for the shift-invert operator (S - sigma M)^-1. */
enum class Factorization {
  kCholmodSupernodal, ///< CHOLMOD supernodal LL^T (SuiteSparse), fastest on large clouds
  kEigenSimplicial,   ///< Eigen's SimplicialLDLT (no external dependency, slower fill-in handling)
};

/** \brief Iteration used on the shift-invert operator (S - sigma M)^-1 M. */
enum class EigenMethod {
  /// Thick-restart block Lanczos (our own, src/block_lanczos.cpp): solves with a block of
  /// right-hand sides at once, which reads the factor once per block (BLAS 3) instead of once per
  /// vector: several times faster than kSpectraLanczos on large clouds (docs/BENCHMARKS.md). What
  /// kAutomatic runs on problems without a coarse start.
  kBlockLanczos,
  /// Spectra::SymGEigsShiftSolver: restarted single-vector Lanczos, one solve per vector.
  kSpectraLanczos,
  /// LOBPCG on S itself (src/lobpcg.cpp), preconditioned by the Cholesky factor of a sparsified
  /// S - sigma M (the edges of at least preconditioner_ratio of a row's strongest kernel value,
  /// src/laplacian_sparsification.h). Start block: the eigenvectors of the Galerkin projection of
  /// (S, M) onto aggregates of those strong edges (src/coarse_space.h), interpolated and smoothed
  /// by two preconditioner solves, where there are at least 10 aggregates per block column (about
  /// 40,000 quasi-uniform points for 100 bases); else the sparsified operator's eigenvectors
  /// (block Lanczos on its shift-invert, ~5x the cost). It never factorises S, whose fill is what
  /// limits the other methods on wide kernels and large clouds. Converged when every wanted pair's
  /// residual ||S h - lambda M h||_{M^-1} is below lobpcg_tolerance times the largest wanted
  /// eigenvalue. Needs a weighted-graph Laplacian (off-diagonal entries <= 0) and n <= band_size;
  /// otherwise, or where sparsifying keeps more than half of S, the block Lanczos runs instead.
  kPreconditionedLobpcg,
  /// Default. kPreconditionedLobpcg where it gets the coarse start and its memory estimate fits
  /// (1.6x faster than the direct solve at 50,000 Fibonacci points, 100 bases, with a fifth of
  /// the factor; docs/BENCHMARKS.md), falling back to kBlockLanczos if it fails there (this trial
  /// gets at most 40 iterations, past which the direct solve is cheaper; its time is
  /// EigenSolverResult::abandoned_seconds; a cloud whose LOBPCG would have needed more gets the
  /// direct solve's eigenpairs, equal within the tolerances, the vectors of a multiple eigenvalue
  /// possibly another basis of its space); else
  /// kBlockLanczos if its estimate (estimateEigenSolverBytes) fits memory_limit_bytes; else
  /// kPreconditionedLobpcg with whichever start applies. Small problems (no coarse start) thus
  /// keep the direct solve, as fast there and exact in fewer steps.
  kAutomatic,
};

/** \brief Default of EigenSolverOptions::memory_limit_bytes: 3/4 of the memory this process can
 *  get (processMemoryBytes(): physical memory, cgroup limit or ulimit, whichever is lowest), 0 (no
 *  limit) if none can be read. Why a default at all: Linux overcommits, so a solve that cannot fit
 *  is not refused by malloc but killed by the OOM killer (SIGKILL, no message) once it touches the
 *  pages; refusing up front gives a message with the estimate instead. */
std::size_t
defaultMemoryLimitBytes();

/** \brief Preconditioner ratio that EigenSolverOptions::preconditioner_ratio = 0 stands for in
 *  solveSmallestEigenpairs(): e^-2. */
constexpr double kDefaultPreconditionerRatio = 0.1353352832366127;

/** \brief Preconditioner ratio for a heat-kernel operator of heat time t (squared input units) on a
 *  cloud of spacing h (input units): e^-a with a = clamp(2 h^2 / t, 1, 2).
 *
 * The kept edges are the pairs with d^2 <= d_nn^2 + 4 a t (d_nn: the row's nearest neighbour), so
 * a = 2 h^2 / t keeps the strong-edge radius of quasi-uniform clouds (sqrt(8) h at t = h^2) on
 * wider kernels: their extra width serves the operator's quadrature, not the low spectrum the
 * preconditioner has to resolve, and it would make the preconditioner's factor grow with t
 * (2.3x the entries at t = 2.8 h^2). Not below a = 1: sparser strong graphs cost iterations
 * (random 250,000-point sphere, 100 bases: e^-2 9, e^-1 11, e^-0.5 19 LOBPCG iterations;
 * docs/BENCHMARKS.md). Scale invariant (t / h^2 is). e^-2 where t or h is not positive and
 * finite (graph Laplacians). */
double
automaticPreconditionerRatio(double heat_time, double spacing);

/** \brief Options of the eigen solver. */
struct EigenSolverOptions
{
  Factorization factorization = Factorization::kCholmodSupernodal;
  EigenMethod method = EigenMethod::kAutomatic;
  /// Right-hand sides per solve of the block Lanczos; 0 = automatic, clamp(nev / 12, 4, 16) with
  /// nev the pairs of a band (band size + 6): 8 for 100 bases. Larger blocks make each column's
  /// solve cheaper but need more columns to converge; measured best at 8-16 (docs/BENCHMARKS.md).
  int block_size = 0;
  /// Convergence: residual ||A x - theta x||_M of every wanted Ritz pair of the shift-invert
  /// operator A below tolerance * theta (Spectra's criterion; the block Lanczos uses the same).
  double tolerance = 1e-10;
  /// kPreconditionedLobpcg: kept edge strength relative to the row's strongest, in (0, 1]. 0 =
  /// automatic: kDefaultPreconditionerRatio (e^-2: pairs within about sqrt(8 t) for the heat
  /// kernel, a sixth of its nonzeros at t = h^2); computeManifoldHarmonics replaces 0 by
  /// automaticPreconditionerRatio() of the operator's parameters (sparser on wide kernels).
  double preconditioner_ratio = 0.0;
  /// kPreconditionedLobpcg: relative residual at convergence (see EigenMethod).
  double lobpcg_tolerance = 1e-6;
  /// Maximum restarts per band (block Lanczos, Spectra) or iterations (LOBPCG).
  int max_iterations = 1000;
  /// Eigenpairs computed per Lanczos run; larger n is solved band by band with deflation.
  int band_size = 200;
  /// Problems with at most this many rows are solved densely (exact, and handles n close to N).
  int dense_limit = 1500;
  /// Refuse to run (error message with the estimate) when estimateEigenSolverBytes() exceeds this
  /// many bytes. Default defaultMemoryLimitBytes(); 0 = no limit.
  std::size_t memory_limit_bytes = defaultMemoryLimitBytes();
  /// Optional progress callback (fraction in [0,1], stage name); may be null. Stages, in order:
  /// "eigen ordering" and "eigen factorisation (F flops, G GB factor)" (CHOLMOD; no hook inside,
  /// so each is reported as 0 at once, 0 again every 0.25 s while it runs, then 1) or
  /// "eigen factorisation" (Eigen's), then (kPreconditionedLobpcg only, whose two factorisation
  /// stages are those of the sparsified operator) "eigen start vectors" (converged start pairs
  /// over n + guards; the coarse start reports 0 and 1 only), then "eigen iterations" (converged pairs over n), and from
  /// computeManifoldHarmonics "eigenvalue estimates" (points of the 2t extrapolation done). Every
  /// call is made on the calling thread (the factorisation itself runs on a worker thread then).
  /// The dense path (small problems) reports no solver stage.
  void (*progress)(double fraction, const char* stage, void* user) = nullptr;
  void* progress_user = nullptr;
};

/** \brief Result of solveSmallestEigenpairs(). */
struct EigenSolverResult
{
  Eigen::VectorXd eigenvalues; ///< n ascending values (round-off below 0 clamped to 0)
  Eigen::MatrixXd vectors;     ///< N x n, M-orthonormal, sign rule: largest |entry| positive
  double shift = 0.0;          ///< shift sigma used (< 0), 1 / squared input units
  int lanczos_runs = 0;        ///< number of shift-invert Lanczos runs (0: dense solve)
  int operations = 0;          ///< right-hand sides solved with the factorisation (block solves count each column)
  int lobpcg_iterations = 0;   ///< kPreconditionedLobpcg: LOBPCG iterations (0 on the other paths)
  /// kPreconditionedLobpcg: aggregates of the coarse start (0: the start was the sparsified
  /// operator's eigenvectors, or another path ran)
  int start_aggregates = 0;
  double preconditioner_ratio = 0.0; ///< kPreconditionedLobpcg: the kept-edge ratio used (0 on the other paths)
  /// kPreconditionedLobpcg: whether the products with S went through a copy renumbered into the
  /// elimination order (made only where the memory limit leaves room; faster, the same bits)
  bool reordered_products = false;
  double factorization_seconds = 0.0;
  double iteration_seconds = 0.0;
  /// kAutomatic: seconds of a LOBPCG trial that ran and was given up (no convergence within its 40
  /// iterations, or its factor over the limit) before the direct solve ran; 0 when none was (also
  /// when the trial's path did not apply: no coarse start, say). Not part of factorization_seconds
  /// or iteration_seconds, which are the solve that answered.
  double abandoned_seconds = 0.0;
  int abandoned_lobpcg_iterations = 0; ///< the LOBPCG iterations of that trial
  std::size_t factor_nonzeros = 0;
};

/** \brief Smallest n eigenpairs of S h = lambda M h.
 *
 * Shift-invert Lanczos on (S - sigma M)^-1 M with a strictly negative shift sigma scaled to the
 * problem: sigma = -0.01 * (mean diagonal of S / mean mass) / N, a small fraction of the typical
 * lowest eigenvalue, far from 0 (a shift of exactly 0 makes the singular S "factorise" and
 * returns silently wrong pairs). S - sigma M is then positive definite, so a Cholesky
 * factorisation applies. The iteration is options.method (default kAutomatic: the LOBPCG below or
 * the block Lanczos, see EigenMethod): our block Lanczos (blocks of right-hand sides per solve) or
 * Spectra::SymGEigsShiftSolver; both stop when every wanted Ritz
 * pair's residual is below options.tolerance times its Ritz value. n larger than band_size is
 * computed band by band: later bands deflate the converged vectors (M-orthogonal projection),
 * reusing the same factorisation. EigenMethod::kPreconditionedLobpcg factorises a sparsified
 * S - sigma M instead (same shift) and refines on S by LOBPCG (see there); its statistics count
 * the sparsified factor (factor_nonzeros), the start vectors' and the LOBPCG's preconditioner
 * solves (operations) and both phases in iteration_seconds.
 *
 * \param[in] stiffness S, N x N, symmetric positive semidefinite (only the full matrix is read)
 * \param[in] mass diagonal of M, N entries > 0
 * \param[in] n number of eigenpairs, 1 <= n <= N
 * \param[out] result eigenpairs
 * \param[out] error one-line reason on failure (bad sizes, memory estimate over the limit,
 *                   factorisation failure, no convergence)
 * \return true on success
 */
bool
solveSmallestEigenpairs(const Eigen::SparseMatrix<double>& stiffness, const Eigen::VectorXd& mass, int n,
                        const EigenSolverOptions& options, EigenSolverResult& result, std::string& error);

/** \brief Estimated peak bytes of solveSmallestEigenpairs() for N rows, nnz stored entries of S
 *  and n eigenpairs, including the N x n result (the dense basis). Dense path (N <= dense_limit,
 *  or 2 n + 20 > N): 8 (3 N^2 + N n). Shift-invert path: 8 N (ncv + nev + 3 n + 8) for the Krylov
 *  basis, Ritz vectors, locked vectors with their copies and the result (block Lanczos: ncv counts
 *  its basis twice, for the restart, plus four work blocks), plus 12 bytes per entry
 *  of the shifted matrix and of a factor with 6x the fill-in of S (12x its lower triangle).
 *  That factor term is a first screen (fill-in grows like N log N, so it underestimates from about
 *  60,000 rows): solveSmallestEigenpairs() checks again after CHOLMOD's symbolic analysis, with the
 *  factor's exact entry count at 9 bytes each, before the numeric factorisation allocates it.
 *  kPreconditionedLobpcg (n <= band_size): its two phases' blocks (src/generalized_eigensolver.cpp,
 *  preconditionedPathBytes) plus the factor term for a fifth of S's nonzeros (checked exactly after
 *  the analysis as well). kAutomatic: the larger of the two methods' estimates where both fit the
 *  limit (it may run either), else the one it picks.
 *  Measured peak RSS increments stay below it (docs/RELIABILITY.md). */
std::size_t
estimateEigenSolverBytes(Eigen::Index rows, Eigen::Index nonzeros, int n, const EigenSolverOptions& options);

/** \brief Number of connected components of the graph of S's off-diagonal nonzeros. */
int
countConnectedComponents(const Eigen::SparseMatrix<double>& stiffness);

/** \brief Apply the sign rule: flip each column so its entry of largest magnitude is positive. */
void
normalizeEigenvectorSigns(Eigen::MatrixXd& vectors);

} // namespace pcl_pbmh
