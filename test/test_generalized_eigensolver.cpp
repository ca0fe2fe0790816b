/*
 * pcl_pbmh: the generalized eigen solver on problems with a known spectrum, and the block Lanczos
 * against Spectra's Lanczos.
 */
#include <pcl_pbmh/generalized_eigensolver.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <numeric>
#include <random>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include <omp.h>

using namespace pcl_pbmh;

namespace {

constexpr double kPi = 3.14159265358979323846;

/// S = M^1/2 L M^1/2 with L the Laplacian of a path (Neumann ends) or of a cycle on N vertices, and
/// a random diagonal M: the pencil (S, M) has the eigenvalues of L, known in closed form.
/// N random masses in [0.5, 2].
Eigen::VectorXd
randomMasses(int N, std::uint64_t seed)
{
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> uniform(0.5, 2.0);
  Eigen::VectorXd mass(N);
  for (int i = 0; i < N; ++i)
    mass(i) = uniform(rng);
  return mass;
}

/// The entries of edge (i, j) of M^1/2 L M^1/2, with L a graph Laplacian (unit edge weights).
void
addEdge(const Eigen::VectorXd& mass, int i, int j, std::vector<Eigen::Triplet<double>>& t)
{
  const double w = std::sqrt(mass(i) * mass(j));
  t.emplace_back(i, j, -w);
  t.emplace_back(j, i, -w);
  t.emplace_back(i, i, mass(i));
  t.emplace_back(j, j, mass(j));
}

void
graphPencil(int N, bool cycle, Eigen::SparseMatrix<double>& S, Eigen::VectorXd& mass)
{
  mass = randomMasses(N, 3);
  std::vector<Eigen::Triplet<double>> t;
  for (int i = 0; i + 1 < N; ++i)
    addEdge(mass, i, i + 1, t);
  if (cycle)
    addEdge(mass, N - 1, 0, t);
  S.resize(N, N);
  S.setFromTriplets(t.begin(), t.end());
}

EigenSolverOptions
sparseOptions(EigenMethod method)
{
  EigenSolverOptions o;
  o.method = method;
  o.dense_limit = 10; // force the shift-invert path
  return o;
}

double
maxResidual(const Eigen::SparseMatrix<double>& S, const Eigen::VectorXd& mass, const EigenSolverResult& r)
{
  double worst = 0.0;
  for (Eigen::Index i = 0; i < r.eigenvalues.size(); ++i) {
    const Eigen::VectorXd h = r.vectors.col(i);
    const Eigen::VectorXd res = S * h - r.eigenvalues(i) * mass.cwiseProduct(h);
    worst = std::max(worst, std::sqrt(res.dot(mass.cwiseInverse().cwiseProduct(res))));
  }
  return worst;
}

} // namespace

// Path graph: lambda_k = 2 - 2 cos(pi k / N), all simple.
TEST(GeneralizedEigensolver, PathSpectrumIsExact)
{
  const int N = 3000, n = 40;
  Eigen::SparseMatrix<double> S;
  Eigen::VectorXd mass;
  graphPencil(N, false, S, mass);
  for (const EigenMethod method : {EigenMethod::kBlockLanczos, EigenMethod::kSpectraLanczos}) {
    EigenSolverResult r;
    std::string error;
    ASSERT_TRUE(solveSmallestEigenpairs(S, mass, n, sparseOptions(method), r, error)) << error;
    for (int k = 1; k < n; ++k) {
      const double exact = 2.0 - 2.0 * std::cos(kPi * k / N);
      EXPECT_NEAR(r.eigenvalues(k), exact, 1e-9 * exact) << "k = " << k;
    }
    EXPECT_LE(std::abs(r.eigenvalues(0)), 1e-12);
    const Eigen::MatrixXd G = r.vectors.transpose() * mass.asDiagonal() * r.vectors;
    EXPECT_LE((G - Eigen::MatrixXd::Identity(n, n)).cwiseAbs().maxCoeff(), 1e-10);
    EXPECT_LE(maxResidual(S, mass, r), 1e-7 * r.eigenvalues(n - 1));
  }
}

// Cycle graph: lambda_k = 2 - 2 cos(2 pi k / N), every non-zero value twice. Both copies of every
// pair must be found (a block of several random vectors sees both).
TEST(GeneralizedEigensolver, CycleFindsEveryCopyOfADoubleEigenvalue)
{
  const int N = 2000, n = 41; // 0 and 20 double pairs
  Eigen::SparseMatrix<double> S;
  Eigen::VectorXd mass;
  graphPencil(N, true, S, mass);
  EigenSolverOptions options = sparseOptions(EigenMethod::kBlockLanczos);
  options.block_size = 4;
  EigenSolverResult r;
  std::string error;
  ASSERT_TRUE(solveSmallestEigenpairs(S, mass, n, options, r, error)) << error;
  for (int k = 1; k <= 20; ++k) {
    const double exact = 2.0 - 2.0 * std::cos(2.0 * kPi * k / N);
    EXPECT_NEAR(r.eigenvalues(2 * k - 1), exact, 1e-9 * exact) << "k = " << k;
    EXPECT_NEAR(r.eigenvalues(2 * k), exact, 1e-9 * exact) << "k = " << k;
  }
  EXPECT_GT(r.operations, 0);
}

// The block method and Spectra agree on a bands-and-deflation problem, and the block method
// reproduces itself bit for bit.
TEST(GeneralizedEigensolver, BlockLanczosMatchesSpectraWithBands)
{
  const int N = 4000, n = 60;
  Eigen::SparseMatrix<double> S;
  Eigen::VectorXd mass;
  graphPencil(N, false, S, mass);
  EigenSolverOptions block = sparseOptions(EigenMethod::kBlockLanczos);
  EigenSolverOptions spectra = sparseOptions(EigenMethod::kSpectraLanczos);
  block.band_size = spectra.band_size = 25;
  EigenSolverResult a, b, c;
  std::string error;
  ASSERT_TRUE(solveSmallestEigenpairs(S, mass, n, block, a, error)) << error;
  ASSERT_TRUE(solveSmallestEigenpairs(S, mass, n, spectra, b, error)) << error;
  ASSERT_TRUE(solveSmallestEigenpairs(S, mass, n, block, c, error)) << error;
  EXPECT_GE(a.lanczos_runs, 2); // bands of 25 (+6 extra pairs kept when they are complete)
  EXPECT_LE((a.eigenvalues - b.eigenvalues).cwiseAbs().maxCoeff(), 1e-9 * a.eigenvalues(n - 1));
  // simple eigenvalues: the same vectors (both follow the sign rule)
  EXPECT_LE((a.vectors - b.vectors).cwiseAbs().maxCoeff(), 1e-6);
  EXPECT_TRUE(a.eigenvalues == c.eigenvalues);
  EXPECT_TRUE(a.vectors == c.vectors);
}

// No convergence within the allowed restarts is an error with a reason, not a wrong result.
TEST(GeneralizedEigensolver, NonConvergenceIsAnError)
{
  Eigen::SparseMatrix<double> S;
  Eigen::VectorXd mass;
  graphPencil(3000, false, S, mass);
  EigenSolverOptions options = sparseOptions(EigenMethod::kBlockLanczos);
  options.max_iterations = 0;
  options.tolerance = 1e-15;
  EigenSolverResult r;
  std::string error;
  EXPECT_FALSE(solveSmallestEigenpairs(S, mass, 80, options, r, error));
  EXPECT_NE(error.find("did not converge"), std::string::npos) << error;
}

// Progress (issue 6): the stages arrive in order (ordering, the numeric factorisation named with
// its size from the analysis, iterations), every call on the calling thread although the numeric
// factorisation runs on a worker thread (its heartbeat is reported by the caller), fractions
// non-decreasing within a stage and each factorisation stage ending at exactly 1; the result is
// bitwise the one without a callback.
TEST(GeneralizedEigensolver, ProgressStagesArriveInOrderOnTheCallingThread)
{
  struct Log
  {
    std::vector<std::pair<std::string, double>> calls;
    std::thread::id caller = std::this_thread::get_id();
    bool all_on_caller = true;
  } log;
  Eigen::SparseMatrix<double> S;
  Eigen::VectorXd mass;
  graphPencil(3000, false, S, mass);
  for (const Factorization f : {Factorization::kCholmodSupernodal, Factorization::kEigenSimplicial}) {
    SCOPED_TRACE(static_cast<int>(f));
    log.calls.clear();
    EigenSolverOptions options = sparseOptions(EigenMethod::kBlockLanczos);
    options.factorization = f;
    EigenSolverResult plain;
    std::string error;
    ASSERT_TRUE(solveSmallestEigenpairs(S, mass, 20, options, plain, error)) << error;
    options.progress = [](double fraction, const char* stage, void* user) {
      auto& l = *static_cast<Log*>(user);
      l.calls.emplace_back(stage, fraction);
      l.all_on_caller = l.all_on_caller && std::this_thread::get_id() == l.caller;
    };
    options.progress_user = &log;
    EigenSolverResult r;
    ASSERT_TRUE(solveSmallestEigenpairs(S, mass, 20, options, r, error)) << error;
    EXPECT_TRUE(log.all_on_caller);
    EXPECT_EQ(r.eigenvalues, plain.eigenvalues);
    EXPECT_EQ(r.vectors, plain.vectors);

    std::vector<std::string> stages; // distinct stages in order of appearance
    for (std::size_t i = 0; i < log.calls.size(); ++i) {
      const auto& [stage, fraction] = log.calls[i];
      EXPECT_GE(fraction, 0.0);
      EXPECT_LE(fraction, 1.0);
      if (stages.empty() || stages.back() != stage) {
        EXPECT_EQ(std::find(stages.begin(), stages.end(), stage), stages.end()) << stage << " came back";
        if (!stages.empty() && stages.back() != "eigen iterations") {
          EXPECT_EQ(log.calls[i - 1].second, 1.0) << stages.back() << " did not end at 1";
        }
        stages.push_back(stage);
      }
      else {
        EXPECT_GE(fraction, log.calls[i - 1].second) << stage;
      }
    }
    ASSERT_FALSE(stages.empty());
    EXPECT_EQ(stages.back(), "eigen iterations");
    EXPECT_EQ(log.calls.back().second, 1.0);
    if (f == Factorization::kCholmodSupernodal) {
      ASSERT_EQ(stages.size(), 3u);
      EXPECT_EQ(stages[0], "eigen ordering");
      EXPECT_EQ(stages[1].rfind("eigen factorisation (", 0), 0u) << stages[1];
      EXPECT_NE(stages[1].find(" flops, "), std::string::npos) << stages[1];
      EXPECT_NE(stages[1].find(" GB factor)"), std::string::npos) << stages[1];
    }
    else {
      ASSERT_EQ(stages.size(), 2u);
      EXPECT_EQ(stages[0], "eigen factorisation");
    }
  }
}

// The memory guard's second check: the up-front estimate assumes a surface's fill-in (12x the
// stored lower triangle); a 3-D grid fills more (nested dissection: O(N^4/3)). With a limit
// between the up-front estimate and the need computed from the factor's real size, the solve must
// be refused after CHOLMOD's analysis, before the numeric factorisation, with that size in the
// reason.
TEST(GeneralizedEigensolver, MemoryGuardChecksTheExactFactorSizeAfterTheAnalysis)
{
  const int a = 30, N = a * a * a;
  const Eigen::VectorXd mass = randomMasses(N, 9);
  std::vector<Eigen::Triplet<double>> t;
  const auto index = [a](int i, int j, int k) { return (i * a + j) * a + k; };
  for (int i = 0; i < a; ++i)
    for (int j = 0; j < a; ++j)
      for (int k = 0; k < a; ++k) {
        if (i + 1 < a)
          addEdge(mass, index(i, j, k), index(i + 1, j, k), t);
        if (j + 1 < a)
          addEdge(mass, index(i, j, k), index(i, j + 1, k), t);
        if (k + 1 < a)
          addEdge(mass, index(i, j, k), index(i, j, k + 1), t);
      }
  Eigen::SparseMatrix<double> S(N, N);
  S.setFromTriplets(t.begin(), t.end());
  EigenSolverOptions options = sparseOptions(EigenMethod::kBlockLanczos);
  options.memory_limit_bytes = 0;
  EigenSolverResult r;
  std::string error;
  ASSERT_TRUE(solveSmallestEigenpairs(S, mass, 10, options, r, error)) << error;
  // What the second check computes: the estimate with its factor term (12 x 0.5 x 12 bytes per
  // nonzero of S) replaced by 9 bytes per entry of the real factor.
  const double estimate = static_cast<double>(estimateEigenSolverBytes(N, S.nonZeros(), 10, options));
  const double need = estimate - 72.0 * static_cast<double>(S.nonZeros()) + 9.0 * static_cast<double>(r.factor_nonzeros);
  std::printf("factor %zu entries (%.0f per row), up-front estimate %.1f MB, need %.1f MB\n", r.factor_nonzeros,
              static_cast<double>(r.factor_nonzeros) / N, estimate / 1e6, need / 1e6);
  ASSERT_GT(need, 1.2 * estimate) << "a 3-D grid should fill more than a surface";
  const std::size_t factor_entries = r.factor_nonzeros;
  options.memory_limit_bytes = static_cast<std::size_t>(0.5 * (estimate + need));
  EigenSolverResult refused;
  EXPECT_FALSE(solveSmallestEigenpairs(S, mass, 10, options, refused, error));
  EXPECT_NE(error.find("from CHOLMOD's analysis"), std::string::npos) << error;
  EXPECT_NE(error.find(std::to_string(factor_entries) + " entries"), std::string::npos) << error;
  EXPECT_EQ(error.find('\n'), std::string::npos) << error;
}

// n = 1,000 pairs, solved in bands of 200 with deflation, against the closed form. A 2-D grid
// graph (a x b, Neumann): eigenvalues (2 - 2 cos(pi i / a)) + (2 - 2 cos(pi j / b)), growing
// linearly with their index like a surface's (a path's grow quadratically); a and b coprime,
// so multiple values are rare.
TEST(GeneralizedEigensolver, ThousandPairsByBands)
{
  const int a = 50, b = 61, N = a * b, n = 1000;
  const Eigen::VectorXd mass = randomMasses(N, 5);
  std::vector<Eigen::Triplet<double>> t;
  for (int i = 0; i < a; ++i)
    for (int j = 0; j < b; ++j) {
      if (i + 1 < a)
        addEdge(mass, i * b + j, (i + 1) * b + j, t);
      if (j + 1 < b)
        addEdge(mass, i * b + j, i * b + j + 1, t);
    }
  Eigen::SparseMatrix<double> S(N, N);
  S.setFromTriplets(t.begin(), t.end());
  std::vector<double> exact;
  for (int i = 0; i < a; ++i)
    for (int j = 0; j < b; ++j)
      exact.push_back((2.0 - 2.0 * std::cos(kPi * i / a)) + (2.0 - 2.0 * std::cos(kPi * j / b)));
  std::sort(exact.begin(), exact.end());

  EigenSolverResult r;
  std::string error;
  ASSERT_TRUE(solveSmallestEigenpairs(S, mass, n, sparseOptions(EigenMethod::kBlockLanczos), r, error)) << error;
  EXPECT_GE(r.lanczos_runs, 5);
  double worst = 0.0;
  for (int k = 1; k < n; ++k)
    worst = std::max(worst, std::abs(r.eigenvalues(k) - exact[k]) / exact[k]);
  std::printf("%d bands, %d solves, worst relative error %.2e\n", r.lanczos_runs, r.operations, worst);
  EXPECT_LE(worst, 1e-8);
  EXPECT_LE(std::abs(r.eigenvalues(0)), 1e-12);
  const Eigen::MatrixXd G = r.vectors.transpose() * mass.asDiagonal() * r.vectors;
  EXPECT_LE((G - Eigen::MatrixXd::Identity(n, n)).cwiseAbs().maxCoeff(), 1e-9);
}

// ---------------------------------------------------------------------------------------------
// Preconditioned LOBPCG (EigenMethod::kPreconditionedLobpcg)

namespace {

/// The heat-kernel operator of a flat periodic n x n grid of unit spacing (a flat torus): weights
/// w_ij = m_i m_j exp(-r^2 / 4t) / (4 pi t^2) for periodic distances r <= 7 sqrt(t), masses 1,
/// t = 1: about 150 nonzeros per row, the width of the library's automatic kernel. The low
/// eigenvalues come in exact multiplets (4 or 8 equal values) by the grid's symmetry, and every
/// translation-invariant operator has the same (Fourier) eigenvectors, the sparsified one included.
/// With `varied_masses` the masses are random in [0.5, 2] (w_ij = m_i m_j G): no symmetry left.
void
torusHeatKernelPencil(int n, Eigen::SparseMatrix<double>& S, Eigen::VectorXd& mass, bool varied_masses = false)
{
  const double t = 1.0, cutoff = 7.0 * std::sqrt(t);
  const int reach = static_cast<int>(std::floor(cutoff));
  const int N = n * n;
  mass = varied_masses ? randomMasses(N, 5) : Eigen::VectorXd::Ones(N);
  std::vector<Eigen::Triplet<double>> triplets;
  Eigen::VectorXd diagonal = Eigen::VectorXd::Zero(N);
  for (int y = 0; y < n; ++y)
    for (int x = 0; x < n; ++x)
      for (int dy = -reach; dy <= reach; ++dy)
        for (int dx = -reach; dx <= reach; ++dx) {
          const double r2 = dx * dx + dy * dy;
          if ((dx == 0 && dy == 0) || r2 > cutoff * cutoff)
            continue;
          const int i = y * n + x, j = ((y + dy + n) % n) * n + (x + dx + n) % n;
          const double w = mass(i) * mass(j) * std::exp(-r2 / (4.0 * t)) / (4.0 * kPi * t * t);
          triplets.emplace_back(i, j, -w);
          diagonal(i) += w;
        }
  for (int i = 0; i < N; ++i)
    triplets.emplace_back(i, i, diagonal(i));
  S.resize(N, N);
  S.setFromTriplets(triplets.begin(), triplets.end());
}

/// Largest M-norm distance of a column of B from the span of A's columns (A M-orthonormal).
double
largestDistanceFromSpan(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B, const Eigen::VectorXd& mass)
{
  const Eigen::MatrixXd projected = A * (A.transpose() * mass.asDiagonal() * B);
  double worst = 0.0;
  for (Eigen::Index c = 0; c < B.cols(); ++c) {
    const Eigen::VectorXd d = B.col(c) - projected.col(c);
    worst = std::max(worst, std::sqrt(d.dot(mass.cwiseProduct(d))));
  }
  return worst;
}


/// The LOBPCG's pairs against the direct solve's on a pencil whose n-th eigenvalue ends a
/// multiplet: eigenvalues to 1e-9 of the top one, a zero first eigenvalue, M-orthonormal vectors,
/// residuals within the LOBPCG's tolerance and the same invariant subspace.
void
expectSameEigenpairs(const Eigen::SparseMatrix<double>& S, const Eigen::VectorXd& mass, const EigenSolverResult& direct,
                     const EigenSolverResult& lobpcg, double lobpcg_tolerance)
{
  const Eigen::Index n = direct.eigenvalues.size();
  ASSERT_EQ(lobpcg.eigenvalues.size(), n);
  const double top = direct.eigenvalues(n - 1);
  EXPECT_LE((lobpcg.eigenvalues - direct.eigenvalues).cwiseAbs().maxCoeff(), 1e-9 * top);
  EXPECT_LE(std::abs(lobpcg.eigenvalues(0)), 1e-12 * top);
  const Eigen::MatrixXd G = lobpcg.vectors.transpose() * mass.asDiagonal() * lobpcg.vectors;
  EXPECT_LE((G - Eigen::MatrixXd::Identity(n, n)).cwiseAbs().maxCoeff(), 1e-10);
  EXPECT_LE(maxResidual(S, mass, lobpcg), lobpcg_tolerance * lobpcg.eigenvalues(n - 1));
  EXPECT_LE(largestDistanceFromSpan(direct.vectors, lobpcg.vectors, mass), 1e-4);
}
} // namespace

// The preconditioned solve converges to the eigenpairs of S itself (the sparsified operator only
// preconditions): the same eigenvalues as the direct block Lanczos, the same invariant subspace
// (n = 45 ends a multiplet), M-orthonormal vectors and residuals within its stated tolerance.
// This test caught start vectors resolved too loosely (shift-invert tolerance 1e-2): they lacked
// half of the 8-fold eigenvalue 0.0919, and LOBPCG converged to the next multiplet instead.
TEST(GeneralizedEigensolver, PreconditionedLobpcgMatchesTheDirectSolveOnAWideKernel)
{
  Eigen::SparseMatrix<double> S;
  Eigen::VectorXd mass;
  torusHeatKernelPencil(64, S, mass);
  ASSERT_GT(S.nonZeros() / S.rows(), 120);
  const int n = 45;
  EigenSolverResult direct, lobpcg;
  std::string error;
  ASSERT_TRUE(solveSmallestEigenpairs(S, mass, n, sparseOptions(EigenMethod::kBlockLanczos), direct, error)) << error;
  EigenSolverOptions options = sparseOptions(EigenMethod::kPreconditionedLobpcg);
  ASSERT_TRUE(solveSmallestEigenpairs(S, mass, n, options, lobpcg, error)) << error;
  // It really took the preconditioned path: a factor far smaller than the direct one.
  EXPECT_LT(lobpcg.factor_nonzeros * 3, direct.factor_nonzeros);
  expectSameEigenpairs(S, mass, direct, lobpcg, options.lobpcg_tolerance);

  // Random masses: no symmetry, so the start vectors are not S's, and LOBPCG has to iterate.
  torusHeatKernelPencil(48, S, mass, true);
  ASSERT_TRUE(solveSmallestEigenpairs(S, mass, 30, sparseOptions(EigenMethod::kBlockLanczos), direct, error)) << error;
  ASSERT_TRUE(solveSmallestEigenpairs(S, mass, 30, options, lobpcg, error)) << error;
  EXPECT_GE(lobpcg.lobpcg_iterations, 2);
  EXPECT_LE((lobpcg.eigenvalues - direct.eigenvalues).cwiseAbs().maxCoeff(), 1e-9 * direct.eigenvalues(29));
  EXPECT_LE(maxResidual(S, mass, lobpcg), options.lobpcg_tolerance * lobpcg.eigenvalues(29));
}

// The automatic preconditioner ratio e^-clamp(2 h^2 / t, 1, 2): e^-2 on quasi-uniform kernels
// (t = h^2), e^-1 from t = 2 h^2 on, a function of t / h^2 only, the default where t or h is
// unusable; ratios outside (0, 1] are refused. A sparser preconditioner changes the speed, never
// the answer: on the wide torus kernel e^-1 keeps a smaller factor and gives the direct solve's
// pairs.
TEST(GeneralizedEigensolver, AutomaticPreconditionerRatioFollowsTheKernelWidth)
{
  EXPECT_DOUBLE_EQ(automaticPreconditionerRatio(1.0, 1.0), kDefaultPreconditionerRatio);
  EXPECT_DOUBLE_EQ(automaticPreconditionerRatio(0.5, 1.0), std::exp(-2.0));
  EXPECT_DOUBLE_EQ(automaticPreconditionerRatio(1.5, 1.0), std::exp(-4.0 / 3.0));
  EXPECT_DOUBLE_EQ(automaticPreconditionerRatio(2.8, 1.0), std::exp(-1.0));
  for (const double s : {1e-3, 7.0, 1e4})
    EXPECT_NEAR(automaticPreconditionerRatio(1.5 * s * s, s), std::exp(-4.0 / 3.0), 1e-15);
  const double nan = std::numeric_limits<double>::quiet_NaN(), inf = std::numeric_limits<double>::infinity();
  for (const auto& [t, h] : std::vector<std::pair<double, double>>{{0.0, 1.0}, {-1.0, 1.0}, {nan, 1.0}, {inf, 1.0},
                                                                    {1.0, 0.0}, {1.0, nan}, {1.0, inf}, {1e-300, 1e300}})
    EXPECT_EQ(automaticPreconditionerRatio(t, h), kDefaultPreconditionerRatio) << t << " " << h;

  Eigen::SparseMatrix<double> S;
  Eigen::VectorXd mass;
  torusHeatKernelPencil(48, S, mass, true);
  const int n = 30;
  EigenSolverResult direct, dense_preconditioner, sparse_preconditioner;
  std::string error;
  ASSERT_TRUE(solveSmallestEigenpairs(S, mass, n, sparseOptions(EigenMethod::kBlockLanczos), direct, error)) << error;
  EigenSolverOptions options = sparseOptions(EigenMethod::kPreconditionedLobpcg);
  ASSERT_TRUE(solveSmallestEigenpairs(S, mass, n, options, dense_preconditioner, error)) << error;
  EXPECT_EQ(dense_preconditioner.preconditioner_ratio, kDefaultPreconditionerRatio); // 0 = the default
  options.preconditioner_ratio = automaticPreconditionerRatio(2.8, 1.0);
  ASSERT_TRUE(solveSmallestEigenpairs(S, mass, n, options, sparse_preconditioner, error)) << error;
  EXPECT_EQ(sparse_preconditioner.preconditioner_ratio, std::exp(-1.0));
  EXPECT_LT(sparse_preconditioner.factor_nonzeros, dense_preconditioner.factor_nonzeros);
  EXPECT_LE((sparse_preconditioner.eigenvalues - direct.eigenvalues).cwiseAbs().maxCoeff(),
            1e-9 * direct.eigenvalues(n - 1));
  EXPECT_LE(maxResidual(S, mass, sparse_preconditioner), options.lobpcg_tolerance * direct.eigenvalues(n - 1));

  for (const double bad : {-0.1, 1.5, nan}) {
    options.preconditioner_ratio = bad;
    EXPECT_FALSE(solveSmallestEigenpairs(S, mass, n, options, sparse_preconditioner, error)) << bad;
    EXPECT_NE(error.find("preconditioner ratio"), std::string::npos) << error;
  }
}

// Same bits for one and two threads (every reduction in fixed chunks, the factorisation as on the
// direct path).
TEST(GeneralizedEigensolver, PreconditionedLobpcgIsThreadIndependent)
{
  Eigen::SparseMatrix<double> S;
  Eigen::VectorXd mass;
  torusHeatKernelPencil(48, S, mass, true);
  EigenSolverOptions options = sparseOptions(EigenMethod::kPreconditionedLobpcg);
  EigenSolverResult a, b;
  std::string error;
  const int before = omp_get_max_threads();
  omp_set_num_threads(1);
  ASSERT_TRUE(solveSmallestEigenpairs(S, mass, 21, options, a, error)) << error;
  omp_set_num_threads(2);
  ASSERT_TRUE(solveSmallestEigenpairs(S, mass, 21, options, b, error)) << error;
  omp_set_num_threads(before);
  EXPECT_EQ(0, std::memcmp(a.eigenvalues.data(), b.eigenvalues.data(), sizeof(double) * a.eigenvalues.size()));
  EXPECT_EQ(0, std::memcmp(a.vectors.data(), b.vectors.data(), sizeof(double) * a.vectors.size()));
}

// Where sparsifying saves nothing (a path graph: every edge is a row's strongest) or S is not a
// weighted-graph Laplacian (a positive off-diagonal entry), the direct block Lanczos runs: the same
// bits as asking for it.
TEST(GeneralizedEigensolver, PreconditionedLobpcgFallsBackToTheDirectSolve)
{
  Eigen::SparseMatrix<double> path;
  Eigen::VectorXd mass;
  graphPencil(3000, false, path, mass);
  Eigen::SparseMatrix<double> signed_entries = path;
  signed_entries.coeffRef(10, 12) = signed_entries.coeffRef(12, 10) = 1e-3; // positive off-diagonal
  signed_entries.coeffRef(10, 10) += 1e-3;
  signed_entries.coeffRef(12, 12) += 1e-3;
  signed_entries.makeCompressed();
  for (const Eigen::SparseMatrix<double>* S : {&path, &signed_entries}) {
    EigenSolverResult direct, fallback;
    std::string error;
    ASSERT_TRUE(solveSmallestEigenpairs(*S, mass, 20, sparseOptions(EigenMethod::kBlockLanczos), direct, error));
    ASSERT_TRUE(solveSmallestEigenpairs(*S, mass, 20, sparseOptions(EigenMethod::kPreconditionedLobpcg), fallback,
                                        error))
        << error;
    EXPECT_TRUE(direct.eigenvalues == fallback.eigenvalues);
    EXPECT_TRUE(direct.vectors == fallback.vectors);
  }
}

// No convergence within the allowed iterations is an error with a reason, not a wrong result.
TEST(GeneralizedEigensolver, PreconditionedLobpcgNonConvergenceIsAnError)
{
  Eigen::SparseMatrix<double> S;
  Eigen::VectorXd mass;
  torusHeatKernelPencil(48, S, mass, true);
  EigenSolverOptions options = sparseOptions(EigenMethod::kPreconditionedLobpcg);
  options.max_iterations = 0; // the start vectors are the sparsified operator's: not yet S's
  EigenSolverResult r;
  std::string error;
  EXPECT_FALSE(solveSmallestEigenpairs(S, mass, 21, options, r, error));
  EXPECT_NE(error.find("LOBPCG"), std::string::npos) << error;
  EXPECT_NE(error.find("did not converge"), std::string::npos) << error;
}

// The default method runs the direct block Lanczos while its estimate fits the memory limit, and
// the preconditioned LOBPCG (a sparsified factor) where it does not: the same eigenpairs either
// way, and a refusal only when neither fits.
TEST(GeneralizedEigensolver, AutomaticMethodSwitchesToLobpcgWhenTheDirectSolveDoesNotFit)
{
  Eigen::SparseMatrix<double> S;
  Eigen::VectorXd mass;
  torusHeatKernelPencil(64, S, mass, true);
  const int n = 30;
  EigenSolverOptions automatic = sparseOptions(EigenMethod::kAutomatic);
  EigenSolverOptions direct = sparseOptions(EigenMethod::kBlockLanczos);
  EigenSolverOptions lobpcg = sparseOptions(EigenMethod::kPreconditionedLobpcg);
  const std::size_t direct_bytes = estimateEigenSolverBytes(S.rows(), S.nonZeros(), n, direct);
  const std::size_t lobpcg_bytes = estimateEigenSolverBytes(S.rows(), S.nonZeros(), n, lobpcg);
  ASSERT_LT(2 * lobpcg_bytes, direct_bytes);
  EigenSolverResult fits, switched, reference, refused;
  std::string error;
  automatic.memory_limit_bytes = direct_bytes;
  ASSERT_TRUE(solveSmallestEigenpairs(S, mass, n, automatic, fits, error)) << error;
  EXPECT_EQ(fits.lobpcg_iterations, 0); // the direct solve
  EXPECT_EQ(fits.start_aggregates, 0);
  EXPECT_EQ(fits.abandoned_seconds, 0.0); // no LOBPCG trial ran (no coarse start): nothing given up
  EXPECT_EQ(fits.abandoned_lobpcg_iterations, 0);
  EXPECT_EQ(estimateEigenSolverBytes(S.rows(), S.nonZeros(), n, automatic), direct_bytes);
  automatic.memory_limit_bytes = (direct_bytes + lobpcg_bytes) / 2;
  EXPECT_EQ(estimateEigenSolverBytes(S.rows(), S.nonZeros(), n, automatic), lobpcg_bytes);
  ASSERT_TRUE(solveSmallestEigenpairs(S, mass, n, automatic, switched, error)) << error;
  lobpcg.memory_limit_bytes = automatic.memory_limit_bytes;
  ASSERT_TRUE(solveSmallestEigenpairs(S, mass, n, lobpcg, reference, error)) << error;
  EXPECT_GT(switched.lobpcg_iterations, 0);
  EXPECT_TRUE(switched.eigenvalues == reference.eigenvalues);
  EXPECT_LE((switched.eigenvalues - fits.eigenvalues).cwiseAbs().maxCoeff(), 1e-9 * fits.eigenvalues(n - 1));
  automatic.memory_limit_bytes = lobpcg_bytes / 2;
  EXPECT_FALSE(solveSmallestEigenpairs(S, mass, n, automatic, refused, error));
  EXPECT_NE(error.find("needs about"), std::string::npos) << error;
}

// Two disconnected components (two copies of a varied-mass torus, block diagonal): the LOBPCG path
// finds both zero eigenvalues and then the same spectrum as the direct solve.
TEST(GeneralizedEigensolver, PreconditionedLobpcgFindsEveryComponentsZeroEigenvalue)
{
  Eigen::SparseMatrix<double> one;
  Eigen::VectorXd one_mass;
  torusHeatKernelPencil(40, one, one_mass, true);
  const Eigen::Index half = one.rows();
  std::vector<Eigen::Triplet<double>> t;
  for (Eigen::Index c = 0; c < one.outerSize(); ++c)
    for (Eigen::SparseMatrix<double>::InnerIterator it(one, c); it; ++it) {
      t.emplace_back(it.row(), c, it.value());
      t.emplace_back(it.row() + half, c + half, 0.9 * it.value()); // a second, different component
    }
  Eigen::SparseMatrix<double> S(2 * half, 2 * half);
  S.setFromTriplets(t.begin(), t.end());
  Eigen::VectorXd mass(2 * half);
  mass << one_mass, one_mass;
  EigenSolverResult direct, lobpcg;
  std::string error;
  ASSERT_TRUE(solveSmallestEigenpairs(S, mass, 24, sparseOptions(EigenMethod::kBlockLanczos), direct, error)) << error;
  ASSERT_TRUE(solveSmallestEigenpairs(S, mass, 24, sparseOptions(EigenMethod::kPreconditionedLobpcg), lobpcg, error))
      << error;
  EXPECT_GT(lobpcg.lobpcg_iterations, 0);
  const double top = direct.eigenvalues(23);
  EXPECT_LE(std::abs(lobpcg.eigenvalues(0)), 1e-12 * top);
  EXPECT_LE(std::abs(lobpcg.eigenvalues(1)), 1e-12 * top);
  EXPECT_GT(lobpcg.eigenvalues(2), 1e-3 * top);
  EXPECT_LE((lobpcg.eigenvalues - direct.eigenvalues).cwiseAbs().maxCoeff(), 1e-9 * top);
}

// On a pencil large enough for the coarse start (the aggregates' eigenvectors, interpolated and
// smoothed, instead of the sparsified operator's), the LOBPCG still converges to S's eigenpairs,
// every copy of the torus's 4- and 8-fold eigenvalues included (n = 29 ends a multiplet), and the
// default method takes that path where the direct solve would also fit: the same bits.
TEST(GeneralizedEigensolver, PreconditionedLobpcgFromACoarseStartMatchesTheDirectSolve)
{
  for (const bool varied : {false, true}) {
    SCOPED_TRACE(varied ? "random masses" : "uniform masses");
    Eigen::SparseMatrix<double> S;
    Eigen::VectorXd mass;
    torusHeatKernelPencil(120, S, mass, varied);
    const int n = 29, m = 29 + 8;
    EigenSolverResult direct, lobpcg, automatic;
    std::string error;
    ASSERT_TRUE(solveSmallestEigenpairs(S, mass, n, sparseOptions(EigenMethod::kBlockLanczos), direct, error)) << error;
    const EigenSolverOptions options = sparseOptions(EigenMethod::kPreconditionedLobpcg);
    ASSERT_TRUE(solveSmallestEigenpairs(S, mass, n, options, lobpcg, error)) << error;
    EXPECT_GE(lobpcg.start_aggregates, 10 * m); // the coarse start ran
    EXPECT_LT(lobpcg.start_aggregates, S.rows() / 10);
    EXPECT_GE(lobpcg.lobpcg_iterations, 2);
    expectSameEigenpairs(S, mass, direct, lobpcg, options.lobpcg_tolerance);

    EigenSolverOptions automatic_options = sparseOptions(EigenMethod::kAutomatic);
    automatic_options.memory_limit_bytes = 0; // the direct solve fits
    ASSERT_TRUE(solveSmallestEigenpairs(S, mass, n, automatic_options, automatic, error)) << error;
    EXPECT_EQ(automatic.start_aggregates, lobpcg.start_aggregates);
    EXPECT_TRUE(automatic.eigenvalues == lobpcg.eigenvalues);
    EXPECT_TRUE(automatic.vectors == lobpcg.vectors);
  }
}

// The coarse pencil is solved on a second thread while the preconditioner is factorised: the
// result must not depend on which finishes first, nor on the OpenMP thread count.
TEST(GeneralizedEigensolver, PreconditionedLobpcgWithItsConcurrentCoarseStartIsBitReproducible)
{
  Eigen::SparseMatrix<double> S;
  Eigen::VectorXd mass;
  torusHeatKernelPencil(120, S, mass, true);
  const EigenSolverOptions options = sparseOptions(EigenMethod::kPreconditionedLobpcg);
  const int threads = omp_get_max_threads();
  std::vector<EigenSolverResult> runs;
  for (const int t : {threads, 1, threads, 2}) {
    omp_set_num_threads(t);
    EigenSolverResult result;
    std::string error;
    ASSERT_TRUE(solveSmallestEigenpairs(S, mass, 21, options, result, error)) << error;
    EXPECT_GT(result.start_aggregates, 0) << "the coarse start was not taken";
    runs.push_back(std::move(result));
  }
  omp_set_num_threads(threads);
  for (std::size_t r = 1; r < runs.size(); ++r) {
    EXPECT_TRUE(runs[r].eigenvalues == runs[0].eigenvalues) << "run " << r;
    EXPECT_TRUE(runs[r].vectors == runs[0].vectors) << "run " << r;
  }
}

// Memory changes the speed, never the bits: with no memory limit the LOBPCG multiplies through a
// copy of S renumbered into the elimination order; with a limit that the solve fits but that has
// no room for the copy (reorderedCopyFits: within half the limit), through S itself. Same bits.
TEST(GeneralizedEigensolver, PreconditionedLobpcgGivesTheSameBitsWithOrWithoutTheReorderedCopy)
{
  Eigen::SparseMatrix<double> S;
  Eigen::VectorXd mass;
  torusHeatKernelPencil(120, S, mass, true);
  const int n = 21;
  EigenSolverOptions with_copy = sparseOptions(EigenMethod::kPreconditionedLobpcg);
  with_copy.memory_limit_bytes = 0;
  EigenSolverOptions without_copy = with_copy;
  without_copy.memory_limit_bytes = static_cast<std::size_t>(
      1.2 * static_cast<double>(estimateEigenSolverBytes(S.rows(), S.nonZeros(), n, without_copy)));
  EigenSolverResult copied, direct;
  std::string error;
  ASSERT_TRUE(solveSmallestEigenpairs(S, mass, n, with_copy, copied, error)) << error;
  ASSERT_TRUE(solveSmallestEigenpairs(S, mass, n, without_copy, direct, error)) << error;
  EXPECT_TRUE(copied.reordered_products);
  EXPECT_FALSE(direct.reordered_products);
  EXPECT_GT(copied.lobpcg_iterations, 0);
  EXPECT_EQ(copied.lobpcg_iterations, direct.lobpcg_iterations);
  EXPECT_TRUE(copied.eigenvalues == direct.eigenvalues);
  EXPECT_TRUE(copied.vectors == direct.vectors);
}

// Point order: the same pencil with its rows in a random order (as a cloud in random point order
// gives) has the same LOBPCG eigenpairs, permuted, to the solver's tolerance (the aggregates, the
// elimination order and so the rounding differ).
TEST(GeneralizedEigensolver, PreconditionedLobpcgDoesNotDependOnTheRowOrder)
{
  Eigen::SparseMatrix<double> S;
  Eigen::VectorXd mass;
  torusHeatKernelPencil(120, S, mass, true);
  const Eigen::Index N = S.rows();
  std::vector<int> shuffled(static_cast<std::size_t>(N));
  std::iota(shuffled.begin(), shuffled.end(), 0);
  std::mt19937 rng(11);
  std::shuffle(shuffled.begin(), shuffled.end(), rng);
  Eigen::PermutationMatrix<Eigen::Dynamic, Eigen::Dynamic, int> P(N);
  for (Eigen::Index i = 0; i < N; ++i)
    P.indices()(i) = shuffled[static_cast<std::size_t>(i)]; // row i goes to shuffled[i]
  Eigen::SparseMatrix<double> permuted;
  permuted = S.twistedBy(P);
  const Eigen::VectorXd permuted_mass = P * mass;
  const int n = 21;
  const EigenSolverOptions options = sparseOptions(EigenMethod::kPreconditionedLobpcg);
  EigenSolverResult original, reordered;
  std::string error;
  ASSERT_TRUE(solveSmallestEigenpairs(S, mass, n, options, original, error)) << error;
  ASSERT_TRUE(solveSmallestEigenpairs(permuted, permuted_mass, n, options, reordered, error)) << error;
  EXPECT_GT(reordered.start_aggregates, 0);
  const double top = original.eigenvalues(n - 1);
  EXPECT_LE((reordered.eigenvalues - original.eigenvalues).cwiseAbs().maxCoeff(), 1e-9 * top);
  const Eigen::MatrixXd back = P.transpose() * reordered.vectors; // rows in the original order
  EXPECT_LE(largestDistanceFromSpan(original.vectors, back, mass), 1e-4);
}
