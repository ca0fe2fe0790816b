/*
 * pcl_pbmh: shift-invert Lanczos for S h = lambda M h (see generalized_eigensolver.h).
 */
#include <pcl_pbmh/generalized_eigensolver.h>
#include <pcl_pbmh/process_memory.h>

#include "block_lanczos.h"
#include "chunked_products.h"
#include "coarse_space.h"
#include "laplacian_sparsification.h"
#include "lobpcg.h"
#include "single_threaded_blas.h"
#include "sparse_block_product.h"

#include <Eigen/CholmodSupport>
#include <Eigen/Eigenvalues>
#include <Eigen/SparseCholesky>
#include <Spectra/SymGEigsShiftSolver.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <functional>
#include <future>
#include <limits>
#include <memory>
#include <new>
#include <numeric>
#include <sstream>
#include <system_error>
#include <vector>

#include <omp.h>

namespace pcl_pbmh {
namespace {

using SparseMatrix = Eigen::SparseMatrix<double>;
/// The shifted matrix K = S - sigma M handed to the factorisations, with 64-bit indices: CHOLMOD's
/// int interface refuses a factor of 2^31 or more entries ("problem too large"), which a million
/// quasi-uniform points already reach (about 1,700 factor entries per row), while the long
/// interface (cholmod_l_*) is the same algorithm. The copy costs 4 more bytes per entry of K's
/// lower triangle than an int matrix, only while the factorisation runs.
using FactorMatrix = Eigen::SparseMatrix<double, Eigen::ColMajor, SuiteSparse_long>;
using Clock = std::chrono::steady_clock;

/// Frees a sparse matrix's arrays now. Why not `matrix = SparseMatrixType()`: Eigen 3.4 assigns an
/// empty matrix by resizing, which keeps the allocated inner and value arrays (measured: the
/// sparsified lower triangle and its 64-bit copy K stayed allocated through the whole LOBPCG,
/// 0.37 GB of the 4.1 GB heap peak at 250,000 random points).
template <typename SparseMatrixType>
void
releaseStorage(SparseMatrixType& matrix)
{
  SparseMatrixType().swap(matrix);
}

double
secondsSince(Clock::time_point start)
{
  return std::chrono::duration<double>(Clock::now() - start).count();
}

/// Bytes per entry of CHOLMOD's supernodal factor, for the check after its analysis: the 8-byte
/// value plus a share of the per-supernode row indices and of the diagonal blocks' unused upper
/// halves (at 250,000 Fibonacci points the whole process peaked at 14 bytes per factor entry,
/// with the basis, S and the cloud beside it).
constexpr double kFactorBytesPerEntry = 9.0;

/// The up-front estimate's factor term: 12x the stored lower triangle of S (a 2-manifold stencil's
/// fill-in under nested dissection), 12 bytes per entry. It grows too slowly with N (fill is
/// O(N log N): 11.4x at 20k rows, 14.8x at 60k, 18.9x at 250k), which the exact check after the
/// analysis catches before the numeric factorisation allocates anything.
double
factorTermEstimate(double nonzeros)
{
  return 12.0 * 0.5 * 12.0 * nonzeros;
}

/// y = M x for the diagonal mass M (Spectra's B operator).
class DiagonalMassOp
{
public:
  using Scalar = double;
  explicit DiagonalMassOp(const Eigen::VectorXd& mass) : mass_(mass) {}
  Eigen::Index rows() const { return mass_.size(); }
  Eigen::Index cols() const { return mass_.size(); }
  void
  perform_op(const double* x_in, double* y_out) const
  {
    Eigen::Map<const Eigen::VectorXd> x(x_in, mass_.size());
    Eigen::Map<Eigen::VectorXd> y(y_out, mass_.size());
    y = mass_.cwiseProduct(x);
  }

private:
  const Eigen::VectorXd& mass_;
};

/// The memory guard's one-line refusal, from the up-front estimate or from the check after the
/// analysis (`detail` says which figure the estimate rests on; may be empty).
std::string
memoryLimitError(double needed_bytes, double limit_bytes, const std::string& detail)
{
  const double gib = 1024.0 * 1024.0 * 1024.0;
  std::ostringstream s;
  s << "the eigen solve needs about " << needed_bytes / gib << " GiB" << detail << ", over the limit of "
    << limit_bytes / gib << " GiB; ask for fewer bases or a smaller cloud";
  return s.str();
}

/// Reports the factorisation's sub-stages through EigenSolverOptions::progress (if set).
class FactorisationProgress
{
public:
  explicit FactorisationProgress(const EigenSolverOptions& options) : options_(options) {}
  bool active() const { return options_.progress != nullptr; }
  void
  report(double fraction, const char* stage) const
  {
    if (options_.progress)
      options_.progress(fraction, stage, options_.progress_user);
  }

private:
  const EigenSolverOptions& options_;
};

/// Memory the factor may take: checked once its size is known (after CHOLMOD's analysis,
/// before the numeric factorisation allocates it), against the same limit as the up-front estimate.
struct FactorBudget
{
  double other_bytes = 0.0; ///< the solve's estimate without its factor term
  double limit_bytes = 0.0; ///< EigenSolverOptions::memory_limit_bytes; 0 = no limit
};

/// Abstract (S - sigma M)^-1 so that the Lanczos code does not depend on the factorisation.
class ShiftedFactor
{
public:
  virtual ~ShiftedFactor() = default;
  /// Called by factorize() once the elimination order and the factor's entry count are known,
  /// with both: for CHOLMOD after its analysis, before the numeric factorisation, so the caller
  /// can start work that needs the order meanwhile (on the calling thread; may be empty).
  using OrderedCallback = std::function<void(std::vector<Eigen::Index> order, double factor_entries)>;
  /// Factorise K = S - sigma M (lower triangle is read). Returns false on failure.
  virtual bool factorize(const FactorMatrix& K, const FactorisationProgress& progress, const FactorBudget& budget,
                         const OrderedCallback& ordered, std::string& error) = 0;
  virtual void solve(const Eigen::VectorXd& b, Eigen::VectorXd& x) const = 0;
  /// Many right-hand sides at once (one pass over the factor: BLAS 3 in CHOLMOD's supernodal solve).
  /// b and x must be distinct blocks.
  virtual void solve(const Eigen::MatrixXd& b, Eigen::MatrixXd& x) const = 0;
  virtual std::size_t nonzeros() const = 0;
  /// The factorisation's fill-reducing order: position k holds the row eliminated k-th. A nested
  /// dissection, so also an order with locality (see symmetricTimesBlock).
  virtual std::vector<Eigen::Index> eliminationOrder() const = 0;
};

/// The numeric stage's name as reported: its size from the analysis, so that a long wait is
/// explained (e.g. "eigen factorisation (1.2e+12 flops, 2.91 GB factor)").
std::string
numericStageName(double flops, double factor_nonzeros)
{
  char text[96];
  std::snprintf(text, sizeof(text), "eigen factorisation (%.1e flops, %.3g GB factor)", flops,
                factor_nonzeros * kFactorBytesPerEntry / 1e9);
  return text;
}

/// Columns below which CholmodFactor::solve does not split its right-hand sides in two.
constexpr Eigen::Index kLeastColumnsPerSolvePart = 8;

class CholmodFactor : public ShiftedFactor
{
public:
  /// Progress: "eigen ordering" (cholmod_analyze, i.e. METIS/AMD), then the numeric
  /// factorisation, named with its size from the analysis. CHOLMOD has no progress hook inside
  /// either, so each runs on a worker thread while the calling thread repeats its 0 % report every
  /// 0.25 s (a heartbeat that lets a display show the elapsed time; every report is still made on
  /// the calling thread), then reports 1.
  bool
  factorize(const FactorMatrix& K, const FactorisationProgress& progress, const FactorBudget& budget,
            const OrderedCallback& ordered, std::string& error) override
  {
    // METIS's nested dissection only. CHOLMOD's default tries AMD first and keeps METIS's order
    // only where it fills less; on these operators (2-manifold graphs with tens of neighbours per
    // row) METIS filled less in every case measured (250,000 random points, sparsified: 51.6e6
    // factor entries against AMD's 74.8e6; its 4,384-aggregate coarse pencil: 0.36e6 against
    // 0.42e6), and the AMD try cost ~1.9 s there (analysis 7.5 s against 5.6 s with METIS alone).
    // A CHOLMOD built without METIS gets its default.
    solver_.cholmod().nmethods = 1;
    solver_.cholmod().method[0].ordering = CHOLMOD_METIS;
    // CHOLMOD prints its warnings and errors to stdout/stderr itself ("CHOLMOD warning: matrix not
    // positive definite"), past any -quiet; its status is checked below and becomes our message.
    solver_.cholmod().print = 0;
    runWithHeartbeat([this, &K] { solver_.analyzePattern(K); }, progress, "eigen ordering");
    if (solver_.cholmod().status == CHOLMOD_NOT_INSTALLED) {
      solver_.cholmod().nmethods = 0;
      runWithHeartbeat([this, &K] { solver_.analyzePattern(K); }, progress, "eigen ordering");
    }
    // Eigen's analyzePattern reports success whatever CHOLMOD said, and a factorisation after a
    // failed analysis dereferences the missing factor: CHOLMOD's own status is the check.
    if (solver_.info() != Eigen::Success || solver_.cholmod().status < CHOLMOD_OK) {
      error = solver_.cholmod().status == CHOLMOD_OUT_OF_MEMORY ? "CHOLMOD symbolic analysis ran out of memory"
              : solver_.cholmod().status == CHOLMOD_TOO_LARGE
                  ? "CHOLMOD symbolic analysis failed: the factor is too large for its index type"
                  : "CHOLMOD symbolic analysis failed (status " + std::to_string(solver_.cholmod().status) + ")";
      return false;
    }
    lnz_ = static_cast<std::size_t>(solver_.cholmod().lnz);
    const double needed = budget.other_bytes + kFactorBytesPerEntry * solver_.cholmod().lnz;
    if (budget.limit_bytes > 0.0 && needed > budget.limit_bytes) {
      error = memoryLimitError(needed, budget.limit_bytes,
                               " (a factor of " + std::to_string(lnz_) + " entries, from CHOLMOD's analysis)");
      return false;
    }
    if (ordered)
      ordered(eliminationOrder(), solver_.cholmod().lnz);
    const std::string stage = numericStageName(solver_.cholmod().fl, solver_.cholmod().lnz);
    runWithHeartbeat([this, &K] { solver_.factorize(K); }, progress, stage);
    if (solver_.cholmod().status == CHOLMOD_OUT_OF_MEMORY) {
      error = "CHOLMOD factorisation of S - sigma M ran out of memory";
      return false;
    }
    if (solver_.info() != Eigen::Success) {
      error = "CHOLMOD factorisation of S - sigma M failed (not positive definite: the operator is not positive "
              "semidefinite, e.g. an indefinite comparison operator such as belkin_sym, or has non-finite or "
              "negative weights)";
      return false;
    }
    return true;
  }
  void
  solve(const Eigen::VectorXd& b, Eigen::VectorXd& x) const override
  {
    x = solver_.solve(b);
  }
  /// Many right-hand sides without an N x b workspace: x = P b (rows gathered into the caller's
  /// block), the forward and backward supernodal solves in place on x (cholmod_l_super_lsolve /
  /// ltsolve, the two steps cholmod_l_solve2 runs for CHOLMOD_A on this factor; two column halves
  /// at once, see below), and x = P^T x column by column through one N-vector per thread.
  /// Why not cholmod_l_solve2: it permutes into a workspace block of its own, N x b (0.8 GB for
  /// the LOBPCG's 100 columns at a million points, or slabs of 50 columns that read the factor
  /// twice); writing into x directly keeps the peak at the caller's two blocks and needs only
  /// CHOLMOD's small per-supernode workspace E (b x the largest supernode's off-diagonal rows).
  void
  solve(const Eigen::MatrixXd& b, Eigen::MatrixXd& x) const override
  {
    cholmod_factor* L = solver_.factor();
    if (!L->is_super || L->xtype != CHOLMOD_REAL) { // never for CholmodSupernodalLLT; the allocating path
      x = solver_.solve(b);
      return;
    }
    const Eigen::Index N = b.rows(), columns = b.cols();
    x.resize(N, columns);
    if (columns == 0)
      return;
    const auto* perm = static_cast<const SuiteSparse_long*>(L->Perm);
#pragma omp parallel for schedule(static)
    for (Eigen::Index j = 0; j < columns; ++j) {
      const double* from = b.col(j).data();
      double* to = x.col(j).data();
      for (Eigen::Index k = 0; k < N; ++k)
        to[k] = from[perm ? perm[k] : k];
    }
    // Two column halves, each solved by one thread with single-threaded BLAS: CHOLMOD's supernodal
    // solve is a sequence of BLAS calls per supernode, most too small for OpenBLAS to split, so one
    // call on all columns kept a single core busy. A fixed split (not one per thread) keeps the
    // bits independent of the thread count.
    const int parts = columns >= 2 * kLeastColumnsPerSolvePart ? 2 : 1;
    bool solved = true;
    {
      const detail::SingleThreadedBlas single_threaded(parts > 1);
#pragma omp parallel for schedule(static, 1) num_threads(parts) reduction(&& : solved)
      for (int part = 0; part < parts; ++part) {
        const Eigen::Index first = part * (columns / parts);
        const Eigen::Index width = part + 1 == parts ? columns - first : columns / parts;
        cholmod_common common; // CHOLMOD's status fields are written by each call: one per thread
        cholmod_l_start(&common);
        common.print = 0; // reported through `solved`, not printed (see factorize())
        Eigen::VectorXd workspace(width * static_cast<Eigen::Index>(std::max<std::size_t>(1, L->maxesize)));
        cholmod_dense e = denseView(workspace.data(), workspace.size(), 1);
        cholmod_dense solution = denseView(x.col(first).data(), N, width);
        solved = cholmod_l_super_lsolve(L, &solution, &e, &common) && cholmod_l_super_ltsolve(L, &solution, &e, &common);
        cholmod_l_finish(&common);
      }
    }
    if (!solved) {
      x = solver_.solve(b); // CHOLMOD refused (it never should: sizes and types are checked above)
      return;
    }
    if (!perm)
      return;
#pragma omp parallel
    {
      Eigen::VectorXd permuted(N);
#pragma omp for schedule(static)
      for (Eigen::Index j = 0; j < columns; ++j) {
        permuted = x.col(j);
        double* to = x.col(j).data();
        for (Eigen::Index k = 0; k < N; ++k)
          to[perm[k]] = permuted(k);
      }
    }
  }
  std::size_t nonzeros() const override { return lnz_; }
  std::vector<Eigen::Index>
  eliminationOrder() const override
  {
    const cholmod_factor* L = solver_.factor();
    const auto* perm = static_cast<const SuiteSparse_long*>(L->Perm);
    return std::vector<Eigen::Index>(perm, perm + L->n);
  }

private:
  /// A CHOLMOD header over a column-major block (no copy).
  static cholmod_dense
  denseView(double* data, Eigen::Index rows, Eigen::Index cols)
  {
    cholmod_dense d;
    d.nrow = static_cast<std::size_t>(rows);
    d.ncol = static_cast<std::size_t>(cols);
    d.nzmax = d.nrow * d.ncol;
    d.d = d.nrow;
    d.x = data;
    d.z = nullptr;
    d.xtype = CHOLMOD_REAL;
    d.dtype = CHOLMOD_DOUBLE;
    return d;
  }

  /// Eigen's CHOLMOD wrapper, with access to its factor for cholmod_l_solve2.
  class Solver : public Eigen::CholmodSupernodalLLT<FactorMatrix, Eigen::Lower>
  {
  public:
    cholmod_factor* factor() const { return m_cholmodFactor; }
  };

  /// work() on a worker thread, `stage` reported as 0 at once, again every 0.25 s while it runs
  /// and as 1 at its end (also after a failure: the caller checks solver_.info()). Without a
  /// callback, or when no thread can be started, work() runs here.
  template <typename Work>
  static void
  runWithHeartbeat(Work work, const FactorisationProgress& progress, const std::string& stage)
  {
    if (!progress.active()) {
      work();
      return;
    }
    progress.report(0.0, stage.c_str());
    std::future<void> running;
    try {
      running = std::async(std::launch::async, work);
    }
    catch (const std::system_error&) {
      work();
      progress.report(1.0, stage.c_str());
      return;
    }
    while (running.wait_for(std::chrono::milliseconds(250)) != std::future_status::ready)
      progress.report(0.0, stage.c_str());
    running.get(); // rethrows what the work threw (std::bad_alloc), as without the thread
    progress.report(1.0, stage.c_str());
  }

  mutable Solver solver_;
  std::size_t lnz_ = 0;
};

class EigenSimplicialFactor : public ShiftedFactor
{
public:
  bool
  factorize(const FactorMatrix& K, const FactorisationProgress& progress, const FactorBudget&,
            const OrderedCallback& ordered, std::string& error) override
  {
    progress.report(0.0, "eigen factorisation");
    solver_.compute(K);
    if (solver_.info() != Eigen::Success) {
      error = "SimplicialLDLT factorisation of S - sigma M failed";
      return false;
    }
    if ((solver_.vectorD().array() <= 0.0).any()) {
      error = "S - sigma M is not positive definite (the operator is not positive semidefinite, e.g. an indefinite "
              "comparison operator such as belkin_sym, or has non-finite or negative weights)";
      return false;
    }
    if (ordered) // the simplicial factor's size is known only after the numeric factorisation
      ordered(eliminationOrder(), static_cast<double>(nonzeros()));
    progress.report(1.0, "eigen factorisation");
    return true;
  }
  void
  solve(const Eigen::VectorXd& b, Eigen::VectorXd& x) const override
  {
    x = solver_.solve(b);
  }
  void
  solve(const Eigen::MatrixXd& b, Eigen::MatrixXd& x) const override
  {
    x = solver_.solve(b);
  }
  std::size_t nonzeros() const override { return static_cast<std::size_t>(solver_.matrixL().nestedExpression().nonZeros()); }
  std::vector<Eigen::Index>
  eliminationOrder() const override
  {
    // P is the permutation applied to the rows (row i goes to position P(i)): invert it.
    const auto& P = solver_.permutationP().indices();
    std::vector<Eigen::Index> order(static_cast<std::size_t>(P.size()));
    for (Eigen::Index i = 0; i < P.size(); ++i)
      order[static_cast<std::size_t>(P(i))] = i;
    return order;
  }

private:
  Eigen::SimplicialLDLT<FactorMatrix, Eigen::Lower> solver_;
};

/// The factorisation chosen by EigenSolverOptions::factorization.
std::unique_ptr<ShiftedFactor>
makeShiftedFactor(Factorization factorization)
{
  if (factorization == Factorization::kCholmodSupernodal)
    return std::make_unique<CholmodFactor>();
  return std::make_unique<EigenSimplicialFactor>();
}

/// Spectra "OpType" for SymGEigsShiftSolver: receives u = M x and returns
/// P K^-1 (u - M H H^T u) with P = I - H H^T M, i.e. the shift-invert operator restricted to the
/// M-orthogonal complement of the already converged eigenvectors H (deflation).
class DeflatedShiftInvertOp
{
public:
  using Scalar = double;
  DeflatedShiftInvertOp(const ShiftedFactor& factor, const Eigen::VectorXd& mass, const Eigen::MatrixXd& locked,
                        int& operations)
    : factor_(factor), mass_(mass), locked_(locked), operations_(operations), rhs_(mass.size()), x_(mass.size())
  {
    mass_locked_ = locked_.array().colwise() * mass_.array();
  }
  Eigen::Index rows() const { return mass_.size(); }
  Eigen::Index cols() const { return mass_.size(); }
  void set_shift(double) {} // the factor is built for the shift already
  void
  perform_op(const double* x_in, double* y_out) const
  {
    const Eigen::Index n = mass_.size();
    Eigen::Map<const Eigen::VectorXd> u(x_in, n);
    Eigen::Map<Eigen::VectorXd> y(y_out, n);
    if (locked_.cols() > 0)
      rhs_.noalias() = u - mass_locked_ * (locked_.transpose() * u);
    else
      rhs_ = u;
    factor_.solve(rhs_, x_);
    if (locked_.cols() > 0)
      y.noalias() = x_ - locked_ * (mass_locked_.transpose() * x_);
    else
      y = x_;
    ++operations_;
  }

private:
  const ShiftedFactor& factor_;
  const Eigen::VectorXd& mass_;
  const Eigen::MatrixXd& locked_;
  Eigen::MatrixXd mass_locked_;
  int& operations_;
  mutable Eigen::VectorXd rhs_;
  mutable Eigen::VectorXd x_;
};

/// One band by block Lanczos on the deflated shift-invert operator A = P K^-1 P^T M, with
/// P = I - L L^T M the M-orthogonal projector away from the locked vectors L (A is self-adjoint in
/// the M inner product; its eigenvalues are theta = 1 / (lambda - sigma)). Outputs ascending lambda.
bool
solveBandBlockLanczos(const ShiftedFactor& factor, const Eigen::VectorXd& mass, const Eigen::MatrixXd& locked,
                      double sigma, int nev, int ncv, int block_size, const EigenSolverOptions& options,
                      int done, int total, int& operations, Eigen::VectorXd& values, Eigen::MatrixXd& vectors, std::string& error,
                      const char* stage = "eigen iterations")
{
  const Eigen::MatrixXd mass_locked = locked.array().colwise() * mass.array();
  Eigen::MatrixXd U; // kept between calls: same size every time, so no fresh pages per block
  detail::BlockOperator apply = [&](const Eigen::MatrixXd& X, Eigen::MatrixXd& Y) {
    U = mass.asDiagonal() * X;
    Eigen::MatrixXd C;
    if (locked.cols() > 0) {
      detail::innerProducts(locked, U, C);                   // L^T M X
      detail::combineColumns(mass_locked, C, -1.0, 1.0, U); // M X - M L L^T M X
    }
    factor.solve(U, Y);
    if (locked.cols() > 0) {
      detail::innerProducts(mass_locked, Y, C);          // L^T M Y
      detail::combineColumns(locked, C, -1.0, 1.0, Y); // Y - L L^T M Y
    }
  };
  detail::BlockLanczosOptions block;
  block.nev = nev;
  block.block_size = block_size;
  block.max_dimension = ncv;
  block.tolerance = options.tolerance;
  block.max_restarts = options.max_iterations;
  // One column: a forward and a backward triangular solve, and the deflation's two products.
  block.column_cost = 4.0 * static_cast<double>(factor.nonzeros()) + 4.0 * static_cast<double>(mass.size()) * locked.cols();
  if (options.progress)
    block.progress = [&options, done, total, stage](int converged) {
      options.progress(static_cast<double>(done + std::min(converged, total - done)) / total, stage,
                       options.progress_user);
    };
  detail::BlockLanczosResult result;
  const bool ok = detail::blockLanczosLargest(apply, mass, block, result, error);
  operations += result.applications;
  if (!ok)
    return false;
  values.resize(nev);
  for (int i = 0; i < nev; ++i)
    values(i) = sigma + 1.0 / result.values(i);
  vectors = std::move(result.vectors);
  return true;
}

/// Block size of the block Lanczos when EigenSolverOptions::block_size is 0 (see the header).
int
automaticBlockSize(int nev)
{
  return std::max(4, std::min(16, nev / 12));
}

/// kPreconditionedLobpcg: the sparsified operator is used only if it keeps at most this share of
/// S's nonzeros (else its factor would cost nearly as much as S's own, and the direct path is
/// simpler and exact in fewer steps).
constexpr double kMostKeptShare = 0.5;
/// The sparsified operator's usual share of S's nonzeros at the default ratio (measured: see
/// docs/BENCHMARKS.md), for the up-front memory screen only.
constexpr double kTypicalKeptShare = 0.2;
/// Guard columns of the LOBPCG block beyond the n wanted: the highest wanted pair converges at a
/// rate set by its gap to the first pair outside the block, and a sphere's multiplets (2l + 1
/// equal values) make that gap zero unless the guards reach past the next multiplet.
int
lobpcgGuardColumns(int n)
{
  return std::max(8, n / 4);
}
/// Shift-invert tolerance of the start vectors (the coarse pencil's eigenvectors, or the
/// sparsified operator's where there are too few aggregates). Not looser: LOBPCG refines the
/// subspace it starts from but cannot be relied on to add a direction the start lacks, and a
/// Lanczos stopped early may not yet have found every copy of a multiple eigenvalue (at 1e-2 the
/// start missed 4 of an 8-fold eigenvalue on a flat torus, and the result skipped it: test
/// PreconditionedLobpcgMatchesTheDirectSolveOnAWideKernel). Costs ~10 % more start solves than
/// 1e-2 at 25,000 points.
constexpr double kStartTolerance = 1e-6;
/// Restarts allowed to the start vectors' block Lanczos (EigenSolverOptions::max_iterations is the
/// LOBPCG's limit on this path).
constexpr int kStartRestarts = 1000;
/// kAutomatic tries the LOBPCG before the direct solve that fits (see EigenMethod::kAutomatic)
/// with at most this many iterations. It converges in 8-19 on every cloud measured (docs/
/// BENCHMARKS.md), and one iteration costs about a twentieth of the direct solve (50,000
/// Fibonacci points: 11 iterations 24.8 s against the direct 40.5 s), so a trial past 40 has cost
/// more than the solve it was to save. Without the cap a preconditioner that misses a coupling
/// (scan lines 3 spacings apart, whose sparsified operator keeps only the lines) ran the full
/// max_iterations, 37-165 s on 11,000 points (machine load decided), before the direct solve took 2 s.
constexpr int kTrialLobpcgIterations = 40;
/// The coarse start (coarse_space.h) is used when there are at least this many aggregates per
/// column of the LOBPCG block: the m lowest eigenvectors of a pencil of dimension count resolve
/// S's only where count >> m (each wanted eigenfunction needs several aggregates per
/// wavelength). Below it (small clouds, or n near N / 100) the start is the sparsified operator's
/// eigenvectors, as accurate but about 5x the cost.
constexpr int kAggregatesPerStartColumn = 10;
/// Inverse-iteration steps with the preconditioner applied to the interpolated coarse
/// eigenvectors: they remove the jumps between aggregates. Measured at 100,000 Fibonacci points
/// (start residual / LOBPCG iterations): 0 steps 3.9 / 12, 1 step 0.20 / 10, 2 steps 0.148 / 9,
/// 3 steps 0.148 / 9 - two reach the floor set by the preconditioner's own eigenvectors (0.15), the
/// rest is the LOBPCG's work.
constexpr int kCoarseSmoothingSteps = 2;

/// Peak bytes of the preconditioned path besides the factor: the start phase (block Lanczos on the
/// sparsified operator, m = n + guards pairs) or the LOBPCG phase (X and S X: 2 m; the new
/// directions W and P with their images: 4 n; residuals and their preconditioned copy: 2 n; the
/// product's transposed slab; the solve's N-vector per thread; the result: n), whichever is larger, plus the
/// sparsified lower triangle with 64-bit indices (bounded by kMostKeptShare of S's, 12 bytes per
/// entry).
double
preconditionedPathBytes(double N, double nonzeros, int n)
{
  const double m = n + lobpcgGuardColumns(n);
  const double b = automaticBlockSize(static_cast<int>(m));
  const double ncv = std::min(N, std::max(2.0 * m + 20.0, m + 4.0 * b));
  const double start_phase = 2.0 * ncv + 4.0 * b;
  // The solve's N-vector per thread (its workspace E is far smaller).
  const double solve_workspace = static_cast<double>(std::max(1, omp_get_max_threads()));
  const double lobpcg_phase = 2.0 * m + 7.0 * n + static_cast<double>(detail::kSlabColumns) + solve_workspace;
  return 8.0 * N * (std::max(start_phase, lobpcg_phase) + n) + 12.0 * 0.5 * kMostKeptShare * nonzeros;
}

/// Whether the LOBPCG's products may go through a reordered copy of S (ReorderedSymmetricMatrix,
/// 12 bytes per nonzero): only where the path's estimate with the factor and the copy stays within
/// half the memory limit (no limit: always). The copy only saves time, so it is not made where it
/// would bring the solve near the limit the caller allows (on the 24 GB benchmark machine with the
/// default limit: made at 250,000 random-sphere points, not at 1,000,000, whose LOBPCG phase
/// peaked at 11.8e9 bytes without it).
bool
reorderedCopyFits(const FactorBudget& budget, double factor_bytes, Eigen::Index N, Eigen::Index nonzeros)
{
  if (budget.limit_bytes <= 0.0)
    return true;
  const double with_copy = budget.other_bytes + factor_bytes + detail::ReorderedSymmetricMatrix::bytesFor(N, nonzeros);
  return with_copy <= 0.5 * budget.limit_bytes;
}

/// What solvePreconditionedLobpcg() did.
enum class PathOutcome {
  kSolved,
  kFailed,        ///< error is set
  kNotApplicable, ///< S is not a weighted-graph Laplacian, n > band_size, or sparsifying saves too little
};

/// The coarse pencil's m lowest eigenvectors (coarse_space.h: solveSmallestEigenpairs itself,
/// default method, kStartTolerance), the first half of the LOBPCG's coarse start. It needs S and
/// the aggregates but not the preconditioner's factor, so solvePreconditionedLobpcg() runs it
/// beside the factorisation.
struct CoarsePencil
{
  std::vector<int> aggregate; ///< aggregate of each of the N rows
  Eigen::MatrixXd vectors;    ///< count x m
  int lanczos_runs = 0;
};

bool
solveCoarsePencil(const SparseMatrix& S, const Eigen::VectorXd& mass, std::vector<int> aggregate, int count, int m,
                  const EigenSolverOptions& options, CoarsePencil& pencil, std::string& error)
{
  detail::CoarseSpace coarse;
  detail::projectOntoAggregates(S, mass, std::move(aggregate), count, coarse);
  EigenSolverOptions coarse_options = options; // memory limit, block size
  coarse_options.method = EigenMethod::kAutomatic;
  coarse_options.tolerance = kStartTolerance;
  coarse_options.max_iterations = kStartRestarts;
  coarse_options.progress = nullptr; // its stages would read as the fine solve's
  // Eigen's factorisation (its own AMD ordering), not CHOLMOD's METIS: this runs while the fine
  // factor is ordered by METIS, and METIS 5.1 keeps its random state in process-wide statics
  // (GKlib), so two METIS calls at once would make both orders depend on timing. The pencil is
  // 20-120x smaller than S (250,000 random points: 4,384 rows, 18 nonzeros per row), where the
  // simplicial factorisation costs little.
  coarse_options.factorization = Factorization::kEigenSimplicial;
  EigenSolverResult coarse_result;
  if (!solveSmallestEigenpairs(coarse.stiffness, coarse.mass, m, coarse_options, coarse_result, error)) {
    error = "eigen start vectors (coarse pencil of " + std::to_string(count) + " aggregates): " + error;
    return false;
  }
  pencil.aggregate = std::move(coarse.aggregate);
  pencil.vectors = std::move(coarse_result.vectors);
  pencil.lanczos_runs = coarse_result.lanczos_runs;
  return true;
}

/// The coarse start's second half: the pencil's eigenvectors constant on each aggregate, then
/// kCoarseSmoothingSteps steps X := T M X with the preconditioner's factor T. Counts the smoothing
/// solves in result.operations.
void
smoothCoarseStart(const CoarsePencil& pencil, const Eigen::VectorXd& mass, const ShiftedFactor& factor,
                  EigenSolverResult& result, Eigen::MatrixXd& start)
{
  const Eigen::Index N = mass.size(), m = pencil.vectors.cols();
  start.resize(N, m);
#pragma omp parallel for schedule(static)
  for (Eigen::Index i = 0; i < N; ++i)
    start.row(i) = pencil.vectors.row(pencil.aggregate[static_cast<std::size_t>(i)]);
  Eigen::MatrixXd right_hand_side;
  for (int step = 0; step < kCoarseSmoothingSteps; ++step) {
    right_hand_side = mass.asDiagonal() * start;
    factor.solve(right_hand_side, start);
    result.operations += static_cast<int>(m);
  }
}

/// The kPreconditionedLobpcg path (see EigenMethod): sparsify, factorise the sparsified S - sigma M,
/// start vectors from its shift-invert (block Lanczos, loose tolerance), then LOBPCG on S.
PathOutcome
solvePreconditionedLobpcg(const SparseMatrix& S, const Eigen::VectorXd& mass, int n, double sigma,
                          const EigenSolverOptions& options, bool only_with_coarse_start, EigenSolverResult& result,
                          std::string& error)
{
  const Eigen::Index N = S.rows();
  const int m = n + lobpcgGuardColumns(n);
  if (n > options.band_size || 3 * static_cast<Eigen::Index>(m) > N)
    return PathOutcome::kNotApplicable;
  auto start = Clock::now();
  detail::StrongEdges strong;
  std::string why;
  const double ratio = options.preconditioner_ratio > 0.0 ? options.preconditioner_ratio : kDefaultPreconditionerRatio;
  if (!strong.build(S, mass, ratio, why))
    return PathOutcome::kNotApplicable;
  // The aggregates first: where only a coarse start would do, their count decides before the
  // sparsified copy of S is made.
  std::vector<int> aggregate;
  const int aggregates = detail::aggregateStrongNeighbourhoods(S, strong, aggregate);
  const bool coarse_start = aggregates >= kAggregatesPerStartColumn * m;
  if (only_with_coarse_start && !coarse_start)
    return PathOutcome::kNotApplicable;
  FactorMatrix K;
  detail::sparsifyLaplacian(S, strong, K);
  const double kept = 2.0 * static_cast<double>(K.nonZeros()) - static_cast<double>(N);
  if (kept > kMostKeptShare * static_cast<double>(S.nonZeros()))
    return PathOutcome::kNotApplicable;
  K.diagonal() -= sigma * mass;
  const std::unique_ptr<ShiftedFactor> factor = makeShiftedFactor(options.factorization);
  const FactorBudget budget{preconditionedPathBytes(static_cast<double>(N), static_cast<double>(S.nonZeros()), n),
                            static_cast<double>(options.memory_limit_bytes)};
  // The coarse pencil is solved on a second thread while the factorisation runs: METIS's ordering
  // is single-threaded (5 of the 9 s at 250,000 random points), and CHOLMOD's numeric
  // factorisation took as long on one BLAS thread as on two (4.5-5.2 s either way there). Both
  // run with one BLAS thread and the pencil with one OpenMP thread, so neither result depends on
  // the thread counts or on which finishes first. Without a second thread the pencil is solved
  // after the factor (same bits: the pencil's solve does not depend on the OpenMP thread count).
  CoarsePencil pencil;
  std::string pencil_error;
  bool pencil_solved = false;
  const auto solve_pencil = [&] {
    return solveCoarsePencil(S, mass, std::move(aggregate), aggregates, m, options, pencil, pencil_error);
  };
  // The LOBPCG's products go through a copy of S renumbered into the elimination order where the
  // memory limit leaves room for it (reorderedCopyFits): the same bits, about twice as fast
  // (sparse_block_product.h). It needs the order, so the second thread builds it after the pencil,
  // while the numeric factorisation runs (0.9 s at 250,000 random points when it ran after it).
  std::vector<Eigen::Index> row_order;
  double factor_entries = -1.0; // unknown until the factorisation has its order
  std::promise<void> order_promise;
  std::future<void> order_known = order_promise.get_future();
  bool order_announced = false;
  const auto announce_order = [&] {
    if (!order_announced) {
      order_announced = true;
      order_promise.set_value();
    }
  };
  const ShiftedFactor::OrderedCallback on_ordered = [&](std::vector<Eigen::Index> order, double entries) {
    row_order = std::move(order);
    factor_entries = entries;
    announce_order();
  };
  std::unique_ptr<detail::ReorderedSymmetricMatrix> reordered;
  bool copy_considered = false;
  const auto make_reordered = [&] {
    copy_considered = true;
    if (factor_entries < 0.0 || !reorderedCopyFits(budget, kFactorBytesPerEntry * factor_entries, N, S.nonZeros()))
      return;
    try {
      reordered = std::make_unique<detail::ReorderedSymmetricMatrix>(S, row_order);
    }
    catch (const std::bad_alloc&) {
    }
  };
  {
    const detail::SingleThreadedBlas single_threaded(coarse_start);
    std::future<bool> concurrent_pencil;
    if (coarse_start) {
      try {
        concurrent_pencil = std::async(std::launch::async, [&] {
          omp_set_num_threads(1); // this thread's own OpenMP setting
          const bool solved = solve_pencil();
          order_known.wait(); // announced on every way out of factorize() below
          make_reordered();
          return solved;
        });
      }
      catch (const std::system_error&) {
      }
    }
    bool factorised = false;
    try {
      factorised = factor->factorize(K, FactorisationProgress(options), budget, on_ordered, error);
    }
    catch (...) {
      announce_order(); // else the second thread would wait forever, and this one for it
      throw;
    }
    announce_order();
    if (concurrent_pencil.valid())
      pencil_solved = concurrent_pencil.get(); // rethrows what the pencil's solve threw (std::bad_alloc)
    else if (coarse_start && factorised)
      pencil_solved = solve_pencil();
    if (!factorised)
      return PathOutcome::kFailed;
  }
  releaseStorage(K);
  result.factor_nonzeros = factor->nonzeros();
  result.factorization_seconds = secondsSince(start);

  start = Clock::now();
  if (options.progress)
    options.progress(0.0, "eigen start vectors", options.progress_user);
  Eigen::MatrixXd start_vectors;
  if (coarse_start) {
    if (!pencil_solved) {
      error = pencil_error;
      return PathOutcome::kFailed;
    }
    result.lanczos_runs = pencil.lanczos_runs;
    smoothCoarseStart(pencil, mass, *factor, result, start_vectors);
    result.start_aggregates = aggregates;
  }
  else {
    // Too few aggregates for the coarse pencil to resolve m eigenvectors: the sparsified
    // operator's own eigenvectors.
    EigenSolverOptions start_options = options;
    start_options.tolerance = kStartTolerance;
    start_options.max_iterations = kStartRestarts; // options.max_iterations limits the LOBPCG
    const int block_size = options.block_size > 0 ? options.block_size : automaticBlockSize(m);
    const int ncv = static_cast<int>(std::min<Eigen::Index>(std::max(2 * m + 20, m + 4 * block_size), N));
    Eigen::VectorXd start_values;
    const Eigen::MatrixXd none(N, 0);
    result.lanczos_runs = 1;
    if (!solveBandBlockLanczos(*factor, mass, none, sigma, m, ncv, block_size, start_options, 0, m,
                               result.operations, start_values, start_vectors, error, "eigen start vectors"))
      return PathOutcome::kFailed;
  }
  if (options.progress)
    options.progress(1.0, "eigen start vectors", options.progress_user);

  detail::LobpcgOptions lobpcg;
  lobpcg.nev = n;
  lobpcg.tolerance = options.lobpcg_tolerance;
  lobpcg.max_iterations = options.max_iterations;
  if (options.progress) {
    options.progress(0.0, "eigen iterations", options.progress_user);
    lobpcg.progress = [&options, n](int converged) {
      options.progress(static_cast<double>(converged) / n, "eigen iterations", options.progress_user);
    };
  }
  detail::SlabWorkspace slabs; // reused by every product (no fresh pages per call)
  // Products with S in the factor's elimination order (a nested dissection: neighbouring rows
  // come together whatever the cloud's point order; see symmetricTimesBlock).
  if (row_order.empty())
    row_order = factor->eliminationOrder();
  if (!copy_considered) // no second thread
    make_reordered();
  const detail::BlockOperator apply_stiffness = [&S, &slabs, &row_order, &reordered](const Eigen::MatrixXd& X,
                                                                                      Eigen::MatrixXd& Y) {
    if (reordered)
      detail::symmetricTimesBlock(*reordered, X, Y, slabs);
    else
      detail::symmetricTimesBlock(S, X, Y, slabs, row_order);
  };
  const detail::BlockOperator precondition = [&factor](const Eigen::MatrixXd& X, Eigen::MatrixXd& Y) {
    factor->solve(X, Y);
  };
  detail::LobpcgResult refined;
  const bool ok = detail::lobpcgSmallest(apply_stiffness, precondition, mass, std::move(start_vectors), lobpcg,
                                         refined, error);
  result.operations += refined.preconditioned_columns;
  result.lobpcg_iterations = refined.iterations;
  result.iteration_seconds = secondsSince(start);
  if (!ok)
    return PathOutcome::kFailed;
  result.eigenvalues = std::move(refined.values);
  result.vectors = std::move(refined.vectors);
  result.preconditioner_ratio = ratio;
  result.reordered_products = reordered != nullptr;
  return PathOutcome::kSolved;
}

bool
solveDense(const SparseMatrix& S, const Eigen::VectorXd& mass, int n, EigenSolverResult& result, std::string& error)
{
  const Eigen::VectorXd inv_sqrt_mass = mass.cwiseSqrt().cwiseInverse();
  Eigen::MatrixXd C = Eigen::MatrixXd(S);
  C = inv_sqrt_mass.asDiagonal() * C * inv_sqrt_mass.asDiagonal();
  C = 0.5 * (C + C.transpose()).eval();
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(C);
  if (eig.info() != Eigen::Success) {
    error = "dense symmetric eigen solver did not converge";
    return false;
  }
  result.eigenvalues = eig.eigenvalues().head(n);
  result.vectors = inv_sqrt_mass.asDiagonal() * eig.eigenvectors().leftCols(n);
  result.lanczos_runs = 0;
  return true;
}

} // namespace

void
normalizeEigenvectorSigns(Eigen::MatrixXd& vectors)
{
  for (Eigen::Index c = 0; c < vectors.cols(); ++c) {
    Eigen::Index best = 0;
    double best_abs = -1.0;
    for (Eigen::Index r = 0; r < vectors.rows(); ++r) {
      const double a = std::abs(vectors(r, c));
      if (a > best_abs) { // strict: ties keep the lowest index
        best_abs = a;
        best = r;
      }
    }
    if (vectors.rows() > 0 && vectors(best, c) < 0.0)
      vectors.col(c) *= -1.0;
  }
}

int
countConnectedComponents(const Eigen::SparseMatrix<double>& stiffness)
{
  const Eigen::Index n = stiffness.rows();
  std::vector<Eigen::Index> parent(n);
  std::iota(parent.begin(), parent.end(), Eigen::Index(0));
  auto find = [&parent](Eigen::Index i) {
    while (parent[i] != i) {
      parent[i] = parent[parent[i]];
      i = parent[i];
    }
    return i;
  };
  for (Eigen::Index c = 0; c < stiffness.outerSize(); ++c)
    for (SparseMatrix::InnerIterator it(stiffness, c); it; ++it)
      if (it.row() != c && it.value() != 0.0) {
        const Eigen::Index a = find(it.row()), b = find(c);
        if (a != b)
          parent[std::max(a, b)] = std::min(a, b);
      }
  int components = 0;
  for (Eigen::Index i = 0; i < n; ++i)
    components += (find(i) == i) ? 1 : 0;
  return components;
}

std::size_t
defaultMemoryLimitBytes()
{
  // 3/4: the estimate covers the solve only, not the cloud, the operator, or other processes.
  return static_cast<std::size_t>(0.75 * static_cast<double>(processMemoryBytes()));
}

namespace {

/// Whether solveSmallestEigenpairs() takes a sparse (shift-invert or LOBPCG) path: more rows than
/// options.dense_limit and room for 2 n + 20 Krylov vectors.
bool
sparseSolveApplies(Eigen::Index N, int n, const EigenSolverOptions& options)
{
  return N > options.dense_limit && 2 * static_cast<Eigen::Index>(n) + 20 <= N;
}

/// The shift of every sparse path: a small negative fraction of the smallest non-zero
/// eigenvalue's typical size (tr(S) / tr(M) is the mean eigenvalue; divided by N it is the scale
/// of the lowest ones). False with `error` where S has no positive diagonal.
bool
negativeShift(const Eigen::SparseMatrix<double>& stiffness, const Eigen::VectorXd& mass, double& sigma,
              std::string& error)
{
  const double mean_eigenvalue = stiffness.diagonal().sum() / mass.sum();
  sigma = -0.01 * mean_eigenvalue / static_cast<double>(stiffness.rows());
  if (!(sigma < 0.0) || !std::isfinite(sigma)) {
    error = "operator has no positive diagonal (all points isolated?)";
    return false;
  }
  return true;
}

/// The method EigenMethod::kAutomatic runs by memory: the direct block Lanczos if its estimate
/// fits the memory limit, else the preconditioned LOBPCG. (Where the direct solve fits,
/// solveSmallestEigenpairs() still runs the LOBPCG first if it gets a coarse start.)
EigenMethod
automaticMethod(Eigen::Index rows, Eigen::Index nonzeros, int n, const EigenSolverOptions& options)
{
  EigenSolverOptions direct = options;
  direct.method = EigenMethod::kBlockLanczos;
  if (options.memory_limit_bytes == 0 ||
      estimateEigenSolverBytes(rows, nonzeros, n, direct) <= options.memory_limit_bytes)
    return EigenMethod::kBlockLanczos;
  return EigenMethod::kPreconditionedLobpcg;
}

} // namespace

std::size_t
estimateEigenSolverBytes(Eigen::Index rows, Eigen::Index nonzeros, int n, const EigenSolverOptions& options)
{
  if (options.method == EigenMethod::kAutomatic) {
    EigenSolverOptions chosen = options;
    chosen.method = automaticMethod(rows, nonzeros, n, options);
    const std::size_t bytes = estimateEigenSolverBytes(rows, nonzeros, n, chosen);
    if (chosen.method == EigenMethod::kPreconditionedLobpcg)
      return bytes;
    // The direct solve fits; the LOBPCG may still run first (if it fits too).
    chosen.method = EigenMethod::kPreconditionedLobpcg;
    const std::size_t lobpcg = estimateEigenSolverBytes(rows, nonzeros, n, chosen);
    return options.memory_limit_bytes == 0 || lobpcg <= options.memory_limit_bytes ? std::max(bytes, lobpcg) : bytes;
  }
  const double N = static_cast<double>(rows);
  const double bases = static_cast<double>(std::max(n, 0));
  double bytes = 0.0;
  // The same test as solveSmallestEigenpairs() uses to pick the dense path.
  if (rows <= options.dense_limit || 2.0 * bases + 20.0 > N) {
    // Dense copy of S with its symmetrised temporary, then that copy with the dense solver's
    // eigenvector matrix (3 N^2 at the peak), plus the N x n basis.
    bytes = 8.0 * (3.0 * N * N + N * bases);
  }
  else if (options.method == EigenMethod::kPreconditionedLobpcg && n <= options.band_size &&
           3.0 * (bases + lobpcgGuardColumns(n)) <= N) {
    // The sparsified operator's share of S is known only after sparsifying; the screen assumes
    // kTypicalKeptShare, and the factor's exact size is checked after the analysis as on the direct path.
    bytes = preconditionedPathBytes(N, static_cast<double>(nonzeros), n) +
            factorTermEstimate(kTypicalKeptShare * static_cast<double>(nonzeros));
  }
  else {
    const double band = std::min<double>(bases, options.band_size);
    const double nev = band + 6.0;
    double ncv = std::min<double>(N, 2.0 * nev + 20.0);
    if (options.method == EigenMethod::kBlockLanczos) {
      // Block Lanczos: basis of max(ncv, nev + 4 b) columns, plus at a thick restart the kept
      // Ritz vectors (fewer than the basis) and four N x b work blocks: counted as twice the basis.
      const double b = options.block_size > 0 ? options.block_size : automaticBlockSize(static_cast<int>(nev));
      ncv = std::min<double>(N, std::max(ncv, nev + 4.0 * b));
      ncv = 2.0 * ncv + 4.0 * b - nev;
    }
    // Last band: Krylov basis (ncv) and Ritz vectors (nev) beside the locked vectors, their
    // M-weighted copy in the deflated operator and the grown copy (3 n); the final N x n result
    // replaces those. Plus the shifted matrix (its lower triangle with 64-bit indices: at most
    // 12 bytes per nonzero of S) and the factor (factorTermEstimate; checked exactly after the
    // analysis).
    bytes = 8.0 * N * (ncv + nev + 3.0 * bases + 8.0) + 12.0 * static_cast<double>(nonzeros) +
            factorTermEstimate(static_cast<double>(nonzeros));
  }
  const double most = static_cast<double>(std::numeric_limits<std::size_t>::max());
  return bytes >= most ? std::numeric_limits<std::size_t>::max() : static_cast<std::size_t>(bytes);
}

namespace {

/// What every path does last: round-off below 0 clamped to 0, and the sign rule.
void
finishResult(EigenSolverResult& result)
{
  for (Eigen::Index i = 0; i < result.eigenvalues.size(); ++i)
    result.eigenvalues(i) = std::max(0.0, result.eigenvalues(i));
  normalizeEigenvectorSigns(result.vectors);
}

} // namespace

double
automaticPreconditionerRatio(double heat_time, double spacing)
{
  if (!(heat_time > 0.0) || !(spacing > 0.0) || !std::isfinite(heat_time) || !std::isfinite(spacing))
    return kDefaultPreconditionerRatio;
  const double relative_width = spacing * spacing / heat_time; // h^2 / t
  if (!std::isfinite(relative_width))
    return kDefaultPreconditionerRatio;
  return std::exp(-std::clamp(2.0 * relative_width, 1.0, 2.0));
}

bool
solveSmallestEigenpairs(const Eigen::SparseMatrix<double>& stiffness, const Eigen::VectorXd& mass, int n,
                        const EigenSolverOptions& options, EigenSolverResult& result, std::string& error)
{
  result = EigenSolverResult();
  if (!(options.preconditioner_ratio >= 0.0 && options.preconditioner_ratio <= 1.0)) {
    error = "preconditioner ratio " + std::to_string(options.preconditioner_ratio) +
            " must be in (0, 1] (or 0 for the default)";
    return false;
  }
  // Tolerances that cannot be met (NaN, <= 0, >= 1) would run every restart and then report "did
  // not converge"; negative counts would clamp silently (max_iterations = 0 is legal: no
  // iterations, so a start that has not converged is reported as such).
  const auto positiveBelowOne = [](double v) { return v > 0.0 && v < 1.0; };
  if (!positiveBelowOne(options.tolerance) || !positiveBelowOne(options.lobpcg_tolerance)) {
    error = "solver tolerances must be in (0, 1): tolerance " + std::to_string(options.tolerance) +
            ", lobpcg_tolerance " + std::to_string(options.lobpcg_tolerance);
    return false;
  }
  if (options.max_iterations < 0 || options.band_size < 1 || options.block_size < 0 || options.dense_limit < 0) {
    error = "solver counts out of range: max_iterations " + std::to_string(options.max_iterations) +
            ", block_size " + std::to_string(options.block_size) + ", dense_limit " +
            std::to_string(options.dense_limit) + " must be >= 0, band_size " + std::to_string(options.band_size) +
            " >= 1";
    return false;
  }
  const Eigen::Index N = stiffness.rows();
  if (stiffness.cols() != N || mass.size() != N) {
    error = "stiffness and mass sizes do not match";
    return false;
  }
  if (N == 0) {
    error = "empty operator";
    return false;
  }
  if (n < 1 || n > N) {
    std::ostringstream s;
    s << "number of bases " << n << " must be between 1 and the number of points " << N;
    error = s.str();
    return false;
  }
  if (!mass.allFinite() || (mass.array() <= 0.0).any()) {
    error = "mass matrix has non-positive or non-finite entries";
    return false;
  }
  for (Eigen::Index k = 0; k < stiffness.outerSize(); ++k)
    for (SparseMatrix::InnerIterator it(stiffness, k); it; ++it)
      if (!std::isfinite(it.value())) {
        error = "stiffness matrix has non-finite entries";
        return false;
      }
  if (options.method == EigenMethod::kAutomatic) {
    EigenSolverOptions chosen = options;
    chosen.method = automaticMethod(N, stiffness.nonZeros(), n, options);
    EigenSolverOptions lobpcg = options;
    lobpcg.method = EigenMethod::kPreconditionedLobpcg;
    lobpcg.max_iterations = std::min(options.max_iterations, kTrialLobpcgIterations);
    const std::size_t lobpcg_estimate = estimateEigenSolverBytes(N, stiffness.nonZeros(), n, lobpcg);
    if (chosen.method == EigenMethod::kBlockLanczos && sparseSolveApplies(N, n, options) &&
        (options.memory_limit_bytes == 0 || lobpcg_estimate <= options.memory_limit_bytes)) {
      // The direct solve fits, but where the LOBPCG gets a coarse start it is faster (1.6x at
      // 50,000 Fibonacci points, docs/BENCHMARKS.md) with a fraction of the memory: that first.
      double sigma = 0.0;
      if (!negativeShift(stiffness, mass, sigma, error))
        return false;
      // A failure there (no convergence within kTrialLobpcgIterations, the sparsified factor over
      // the limit after its analysis) leaves the direct solve, which fits, as the answer.
      const auto trial_start = Clock::now();
      const PathOutcome outcome = solvePreconditionedLobpcg(stiffness, mass, n, sigma, lobpcg, true, result, error);
      if (outcome == PathOutcome::kSolved) {
        result.shift = sigma;
        finishResult(result);
        return true;
      }
      // Only a trial that ran and failed is recorded: a path found not to apply (no coarse
      // start, no graph Laplacian, too little sparsified) costs the screening only.
      const double trial_seconds = outcome == PathOutcome::kFailed ? secondsSince(trial_start) : 0.0;
      const int trial_iterations = outcome == PathOutcome::kFailed ? result.lobpcg_iterations : 0;
      result = EigenSolverResult();
      error.clear();
      if (!solveSmallestEigenpairs(stiffness, mass, n, chosen, result, error))
        return false;
      result.abandoned_seconds = trial_seconds;
      result.abandoned_lobpcg_iterations = trial_iterations;
      return true;
    }
    return solveSmallestEigenpairs(stiffness, mass, n, chosen, result, error);
  }
  const std::size_t estimate = estimateEigenSolverBytes(N, stiffness.nonZeros(), n, options);
  if (options.memory_limit_bytes > 0 && estimate > options.memory_limit_bytes) {
    error = memoryLimitError(static_cast<double>(estimate), static_cast<double>(options.memory_limit_bytes), "");
    return false;
  }

  if (!sparseSolveApplies(N, n, options)) {
    const auto start = Clock::now();
    if (N > 20000) {
      error = "too many bases requested for a sparse solve of this size (n must be < N/2 - 10)";
      return false;
    }
    if (!solveDense(stiffness, mass, n, result, error))
      return false;
    result.iteration_seconds = secondsSince(start);
  }
  else {
    double sigma = 0.0;
    if (!negativeShift(stiffness, mass, sigma, error))
      return false;
    result.shift = sigma;

    if (options.method == EigenMethod::kPreconditionedLobpcg) {
      const PathOutcome outcome = solvePreconditionedLobpcg(stiffness, mass, n, sigma, options, false, result, error);
      if (outcome == PathOutcome::kFailed)
        return false;
      if (outcome == PathOutcome::kSolved) {
        finishResult(result);
        return true;
      }
      // Not applicable: the direct path below, checked against its own estimate.
      EigenSolverOptions direct = options;
      direct.method = EigenMethod::kBlockLanczos;
      const std::size_t direct_estimate = estimateEigenSolverBytes(N, stiffness.nonZeros(), n, direct);
      if (options.memory_limit_bytes > 0 && direct_estimate > options.memory_limit_bytes) {
        error = memoryLimitError(static_cast<double>(direct_estimate), static_cast<double>(options.memory_limit_bytes),
                                 " (the direct solve: this operator cannot be sparsified for the preconditioned one)");
        return false;
      }
      return solveSmallestEigenpairs(stiffness, mass, n, direct, result, error);
    }

    auto start = Clock::now();
    // Only the lower triangle: both factorisations read nothing else (CHOLMOD with stype -1,
    // SimplicialLDLT<Lower>), and a full copy of S would add 16 bytes per nonzero of S to the peak
    // (about 2.5 GB for a million quasi-uniform points), for half of it that is never read.
    FactorMatrix K = stiffness.triangularView<Eigen::Lower>();
    K.diagonal() -= sigma * mass;
    std::unique_ptr<ShiftedFactor> factor = makeShiftedFactor(options.factorization);
    const FactorBudget budget{
        static_cast<double>(estimate) - factorTermEstimate(static_cast<double>(stiffness.nonZeros())),
        static_cast<double>(options.memory_limit_bytes)};
    if (!factor->factorize(K, FactorisationProgress(options), budget, {}, error))
      return false;
    releaseStorage(K);
    result.factor_nonzeros = factor->nonzeros();
    result.factorization_seconds = secondsSince(start);
    if (options.progress)
      options.progress(0.0, "eigen iterations", options.progress_user);

    start = Clock::now();
    Eigen::MatrixXd locked(N, 0);
    std::vector<double> values;
    DiagonalMassOp mass_op(mass);
    while (static_cast<int>(values.size()) < n) {
      const int have = static_cast<int>(values.size());
      const int remaining = n - have;
      // Ask for a few more than needed in this band so that a multiplet is not split across bands.
      const int band_size = std::max(1, options.band_size);
      const int nev = static_cast<int>(std::min<Eigen::Index>(std::min(remaining, band_size) + 6, N - have - 2));
      const int ncv = static_cast<int>(std::min<Eigen::Index>(2 * nev + 20, N - have));
      if (nev < 1 || ncv <= nev) {
        error = "too many bases requested for this cloud size";
        return false;
      }
      Eigen::VectorXd band_values;
      Eigen::MatrixXd band_vectors;
      ++result.lanczos_runs;
      const int block_size = options.block_size > 0 ? options.block_size : automaticBlockSize(nev);
      // The block method needs room for the wanted pairs plus two blocks; where the cloud is too
      // small for that, this band goes to Spectra.
      const int dimension = static_cast<int>(std::min<Eigen::Index>(std::max(ncv, nev + 4 * block_size), N - have));
      if (options.method == EigenMethod::kBlockLanczos && nev + 2 * block_size <= dimension) {
        if (!solveBandBlockLanczos(*factor, mass, locked, sigma, nev, dimension, block_size, options, have, n,
                                   result.operations, band_values, band_vectors, error))
          return false;
      }
      else {
        DeflatedShiftInvertOp op(*factor, mass, locked, result.operations);
        Spectra::SymGEigsShiftSolver<DeflatedShiftInvertOp, DiagonalMassOp, Spectra::GEigsMode::ShiftInvert> eigs(
            op, mass_op, nev, ncv, sigma);
        eigs.init();
        eigs.compute(Spectra::SortRule::LargestMagn, options.max_iterations, options.tolerance,
                     Spectra::SortRule::SmallestAlge);
        if (eigs.info() != Spectra::CompInfo::Successful) {
          std::ostringstream s;
          s << "eigen solver did not converge (band " << result.lanczos_runs << ", " << nev << " pairs, " << ncv
            << " Krylov vectors, " << options.max_iterations << " restarts)";
          error = s.str();
          return false;
        }
        band_values = eigs.eigenvalues();
        band_vectors = eigs.eigenvectors();
      }
      // Keep all but the extra pairs of this band (the highest ones may belong to an incomplete
      // multiplet), unless this is the last band.
      // A band that does not finish the job keeps band_size pairs (not its extra ones), less a
      // trailing group (nearly) equal to the first extra value: that group may be an incomplete
      // multiplet, which the next band then finds whole.
      const int band_values_count = static_cast<int>(band_values.size());
      int keep = std::min({remaining, band_size, band_values_count});
      if (keep < remaining && keep < band_values_count && keep > 1) {
        const double next = band_values(keep);
        while (keep > 1 && std::abs(band_values(keep - 1) - next) <= 1e-6 * std::abs(next))
          --keep;
      }
      Eigen::MatrixXd grown(N, have + keep);
      grown.leftCols(have) = locked;
      grown.rightCols(keep) = band_vectors.leftCols(keep);
      locked.swap(grown);
      for (int i = 0; i < keep; ++i)
        values.push_back(band_values(i));
      if (options.progress)
        options.progress(static_cast<double>(values.size()) / n, "eigen iterations", options.progress_user);
    }
    result.iteration_seconds = secondsSince(start);
    // Bands come out ascending within themselves; sort globally (deflated bands are above).
    std::vector<int> order(values.size());
    std::iota(order.begin(), order.end(), 0);
    std::stable_sort(order.begin(), order.end(), [&values](int a, int b) { return values[a] < values[b]; });
    result.eigenvalues.resize(n);
    result.vectors.resize(N, n);
    for (int i = 0; i < n; ++i) {
      result.eigenvalues(i) = values[order[i]];
      result.vectors.col(i) = locked.col(order[i]);
    }
  }
  finishResult(result);
  return true;
}

} // namespace pcl_pbmh
