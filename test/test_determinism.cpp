/*
 * Determinism (issue 8): the same input gives bit-identical harmonics run to run, in a fresh
 * process, and for any thread count (PointLaplacian::setNumberOfThreads, OMP_NUM_THREADS, Eigen's
 * own thread count); eigenvector signs follow the documented rule (largest |entry| positive, ties:
 * lowest index). Equality here is bitwise (memcmp), never a tolerance.
 */
#include "support/pipeline.h"

#include <pcl_pbmh/generalized_eigensolver.h>

#include <Eigen/Core>

#include <gtest/gtest.h>

#include <omp.h>

#include <dlfcn.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>

using namespace pcl_pbmh;
using namespace pcl_pbmh::test;

namespace {

/// Everything a basis reports, as bytes (NaN payloads included: memcmp, not ==).
std::uint64_t
digest(const HarmonicBasis& b)
{
  std::uint64_t h = 1469598103934665603ull; // FNV-1a 64
  const auto add = [&h](const void* data, std::size_t bytes) {
    const auto* p = static_cast<const unsigned char*>(data);
    for (std::size_t i = 0; i < bytes; ++i) {
      h ^= p[i];
      h *= 1099511628211ull;
    }
  };
  const auto addVector = [&add](const Eigen::VectorXd& v) { add(v.data(), sizeof(double) * v.size()); };
  addVector(b.eigenvalues);
  addVector(b.corrected_eigenvalues);
  addVector(b.extrapolated_eigenvalues);
  add(b.vectors.data(), sizeof(double) * b.vectors.size());
  addVector(b.mass);
  add(b.point_indices.data(), sizeof(int) * b.point_indices.size());
  add(&b.parameters.t, sizeof(double));
  add(&b.parameters.delta, sizeof(double));
  add(&b.component_count, sizeof(int));
  return h;
}

void
expectBitIdentical(const HarmonicBasis& a, const HarmonicBasis& b, const std::string& what)
{
  ASSERT_EQ(a.eigenvalues.size(), b.eigenvalues.size()) << what;
  ASSERT_EQ(a.vectors.rows(), b.vectors.rows()) << what;
  ASSERT_EQ(a.vectors.cols(), b.vectors.cols()) << what;
  EXPECT_EQ(0, std::memcmp(a.eigenvalues.data(), b.eigenvalues.data(), sizeof(double) * a.eigenvalues.size()))
      << what << ": eigenvalues differ";
  EXPECT_EQ(0, std::memcmp(a.vectors.data(), b.vectors.data(), sizeof(double) * a.vectors.size()))
      << what << ": eigenvectors differ (max |diff| " << (a.vectors - b.vectors).cwiseAbs().maxCoeff() << ")";
  EXPECT_EQ(0, std::memcmp(a.mass.data(), b.mass.data(), sizeof(double) * a.mass.size())) << what << ": mass";
  EXPECT_EQ(0, std::memcmp(&a.parameters.t, &b.parameters.t, sizeof(double))) << what << ": t";
  EXPECT_EQ(digest(a), digest(b)) << what;
}

/// Restores the global OpenMP / Eigen thread counts a test changes.
class ThreadCountGuard
{
public:
  ThreadCountGuard() : omp_(omp_get_max_threads()), eigen_(Eigen::nbThreads()) {}
  ~ThreadCountGuard()
  {
    omp_set_num_threads(omp_);
    Eigen::setNbThreads(eigen_);
  }

private:
  int omp_, eigen_;
};

/// A basis computed with `threads` everywhere: the operator's own stages, the OpenMP default
/// (what OMP_NUM_THREADS sets) and Eigen's dense products.
HarmonicBasis
basisWithThreads(const Cloud::ConstPtr& cloud, int n, unsigned int threads)
{
  ThreadCountGuard guard;
  omp_set_num_threads(static_cast<int>(threads));
  Eigen::setNbThreads(static_cast<int>(threads));
  ManifoldHarmonics<pcl::PointXYZ> mh;
  mh.setInputCloud(cloud);
  mh.setNumberOfBases(n);
  mh.getLaplacian().setNumberOfThreads(threads);
  HarmonicBasis basis;
  EXPECT_TRUE(mh.compute(basis)) << mh.getLastError();
  return basis;
}

/// The clouds the digests are computed on: a random sphere (sparse shift-invert path, N above the
/// dense limit) and a smaller torus (dense path).
Cloud::Ptr
sparsePathCloud()
{
  return positions(makeSphere(1700, Sampling::kRandom, 21));
}
Cloud::Ptr
densePathCloud()
{
  return positions(makeTorus(500, Sampling::kBlueNoise, 4));
}

} // namespace

TEST(Determinism, RepeatedRunsAreBitIdentical)
{
  for (const auto& [name, cloud, n] :
       {std::make_tuple("sparse path", sparsePathCloud(), 12), std::make_tuple("dense path", densePathCloud(), 12)}) {
    const HarmonicBasis a = defaultBasis(cloud, n);
    const HarmonicBasis b = defaultBasis(cloud, n);
    expectBitIdentical(a, b, std::string(name) + " run 1 vs 2");
  }
}

TEST(Determinism, OneAndTwoThreadsGiveBitIdenticalBases)
{
  for (const auto& [name, cloud, n] :
       {std::make_tuple("sparse path", sparsePathCloud(), 12), std::make_tuple("dense path", densePathCloud(), 12)}) {
    const HarmonicBasis one = basisWithThreads(cloud, n, 1);
    const HarmonicBasis two = basisWithThreads(cloud, n, 2);
    const HarmonicBasis four = basisWithThreads(cloud, n, 4); // more threads than CI's cores
    expectBitIdentical(one, two, std::string(name) + " 1 vs 2 threads");
    expectBitIdentical(one, four, std::string(name) + " 1 vs 4 threads");
  }
}

// Many bases: several deflated Lanczos bands, whose restarts multiply N x ncv blocks (Eigen's
// GEMM, which it parallelises when it has threads).
TEST(Determinism, BandByBandSolveIsThreadIndependent)
{
  const LaplaceOperator op = defaultOperator(sparsePathCloud());
  EigenSolverOptions options;
  options.band_size = 20;
  EigenSolverResult a, b;
  std::string error;
  {
    ThreadCountGuard guard;
    omp_set_num_threads(1);
    Eigen::setNbThreads(1);
    ASSERT_TRUE(solveSmallestEigenpairs(op.stiffness, op.mass, 60, options, a, error)) << error;
  }
  {
    ThreadCountGuard guard;
    omp_set_num_threads(2);
    Eigen::setNbThreads(2);
    ASSERT_TRUE(solveSmallestEigenpairs(op.stiffness, op.mass, 60, options, b, error)) << error;
  }
  EXPECT_GE(a.lanczos_runs, 2);
  EXPECT_EQ(0, std::memcmp(a.eigenvalues.data(), b.eigenvalues.data(), sizeof(double) * a.eigenvalues.size()));
  EXPECT_EQ(0, std::memcmp(a.vectors.data(), b.vectors.data(), sizeof(double) * a.vectors.size()));
}

// Helper run by the next test in a child process: prints the digests (skipped unless asked for).
TEST(Determinism, PrintDigestForChildProcess)
{
  if (!std::getenv("PCL_PBMH_PRINT_DIGEST"))
    GTEST_SKIP() << "only run as the child of FreshProcessWithOneThreadGivesTheSameDigest";
  std::printf("DIGEST sparse %016llx\n", static_cast<unsigned long long>(digest(defaultBasis(sparsePathCloud(), 12))));
  std::printf("DIGEST dense %016llx\n", static_cast<unsigned long long>(digest(defaultBasis(densePathCloud(), 12))));
}

// The environment that gives a child process the BLAS thread count of this one. OpenBLAS (Debian's
// libblas.so.3 after scripts/install_deps.sh) takes its thread count from OPENBLAS_NUM_THREADS, else
// OMP_NUM_THREADS, else the core count, and its blocked kernels round differently for 1 and 2
// threads (docs/BENCHMARKS.md), which changes the CHOLMOD factor and so the sparse-path basis in the
// last bits. That is a property of the BLAS, not of this library: pin it to this process's count.
// Empty without OpenBLAS (the reference BLAS has no threads).
std::string
sameBlasThreadsEnvironment()
{
  using GetThreads = int (*)();
  const auto get = reinterpret_cast<GetThreads>(::dlsym(RTLD_DEFAULT, "openblas_get_num_threads"));
  return get ? "OPENBLAS_NUM_THREADS=" + std::to_string(get()) + " " : std::string();
}

// A fresh process (other addresses, ASLR, other heap layout) limited to one thread by the
// environment (OMP_NUM_THREADS=1, as a user would) gives the very same bytes as this one, at the same
// BLAS thread count (see above; before 2026-12-13 the child's OMP_NUM_THREADS=1 also cut OpenBLAS to
// one thread and the sparse digests differed on every machine with two or more cores).
TEST(Determinism, FreshProcessWithOneThreadGivesTheSameDigest)
{
  char expected[256];
  std::snprintf(expected, sizeof(expected), "DIGEST sparse %016llx\nDIGEST dense %016llx\n",
                static_cast<unsigned long long>(digest(defaultBasis(sparsePathCloud(), 12))),
                static_cast<unsigned long long>(digest(defaultBasis(densePathCloud(), 12))));
  const std::string command = "PCL_PBMH_PRINT_DIGEST=1 OMP_NUM_THREADS=1 " + sameBlasThreadsEnvironment() +
                              "/proc/" + std::to_string(::getpid()) +
                              "/exe --gtest_filter=Determinism.PrintDigestForChildProcess 2>/dev/null";
  FILE* child = ::popen(command.c_str(), "r");
  ASSERT_NE(child, nullptr);
  std::string digests;
  char line[512];
  while (std::fgets(line, sizeof(line), child))
    if (std::strncmp(line, "DIGEST ", 7) == 0)
      digests += line;
  const int status = ::pclose(child);
  EXPECT_EQ(status, 0) << "child process failed";
  EXPECT_EQ(digests, std::string(expected));
}

// The sign rule on a hand-made matrix: largest |entry| positive; of equal magnitudes the lowest
// index decides; a negated input gives the same output (so the sign carries no information).
TEST(Determinism, SignRule)
{
  Eigen::MatrixXd v(4, 4);
  v << 0.1, 0.5, -0.5, 0.0, //
      -0.9, -0.5, 0.5, 0.0, //
      0.2, 0.1, 0.1, 0.0,   //
      0.3, 0.2, 0.2, 0.0;
  Eigen::MatrixXd w = v;
  normalizeEigenvectorSigns(w);
  EXPECT_EQ(w.col(0), -v.col(0)) << "largest |entry| -0.9 becomes positive";
  EXPECT_EQ(w.col(1), v.col(1)) << "tie 0.5 / -0.5: the first (row 0, +0.5) decides, kept";
  EXPECT_EQ(w.col(2), -v.col(2)) << "tie -0.5 / 0.5: the first (row 0, -0.5) decides, flipped";
  EXPECT_EQ(w.col(3), v.col(3)) << "a zero column stays zero";
  Eigen::MatrixXd negated = -v;
  normalizeEigenvectorSigns(negated);
  EXPECT_EQ(negated.col(0), w.col(0));
  EXPECT_EQ(negated.col(1), w.col(1));
  EXPECT_EQ(negated.col(2), w.col(2));

  // Every computed basis obeys it.
  const HarmonicBasis basis = defaultBasis(densePathCloud(), 20);
  for (Eigen::Index c = 0; c < basis.vectors.cols(); ++c) {
    const Eigen::VectorXd col = basis.vectors.col(c);
    const double largest = col.cwiseAbs().maxCoeff();
    Eigen::Index first = 0;
    while (std::abs(col(first)) != largest)
      ++first;
    EXPECT_GT(col(first), 0.0) << "column " << c;
  }
}
