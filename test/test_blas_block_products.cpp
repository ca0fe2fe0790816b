/*
 * Tests of the LOBPCG's dense products of tall blocks (src/blas_block_products.h): the weighted
 * Gram matrix by chunked dsyrk and the weighted inner products by chunked dgemm, against Eigen's
 * own products for row counts below, at and across the chunk size, exact symmetry of the Gram
 * matrix, and the same bits for any OpenMP thread count (fixed chunks, partials added in order).
 */
#include "blas_block_products.h"
#include "single_threaded_blas.h"

#include <gtest/gtest.h>
#include <omp.h>

#include <cstring>

using namespace pcl_pbmh::detail;

namespace {

bool
sameBits(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b)
{
  return a.rows() == b.rows() && a.cols() == b.cols() &&
         std::memcmp(a.data(), b.data(), sizeof(double) * static_cast<std::size_t>(a.size())) == 0;
}

} // namespace

TEST(BlasBlockProducts, WeightedGramMatchesEigenAndIsExactlySymmetric)
{
  const SingleThreadedBlas single_threaded; // as the LOBPCG calls it
  for (const Eigen::Index rows : {Eigen::Index(0), Eigen::Index(1), Eigen::Index(5000), kBlasChunkRows,
                                  kBlasChunkRows + 1, Eigen::Index(20000)}) {
    for (const Eigen::Index k : {0, 1, 7, 33}) {
      SCOPED_TRACE(testing::Message() << rows << " x " << k);
      std::srand(static_cast<unsigned>(rows * 100 + k));
      const Eigen::MatrixXd A = Eigen::MatrixXd::Random(rows, k);
      const Eigen::VectorXd w = Eigen::VectorXd::Random(rows).cwiseAbs() + Eigen::VectorXd::Constant(rows, 0.1);
      Eigen::MatrixXd G;
      blasWeightedGram(A, w, G);
      const Eigen::MatrixXd expected = A.transpose() * w.asDiagonal() * A;
      ASSERT_EQ(G.rows(), k);
      ASSERT_EQ(G.cols(), k);
      const double scale = expected.size() > 0 ? std::max(1.0, expected.cwiseAbs().maxCoeff()) : 1.0;
      EXPECT_LE(G.size() > 0 ? (G - expected).cwiseAbs().maxCoeff() : 0.0, 1e-13 * scale);
      EXPECT_TRUE(G == G.transpose());
      // The general weighted inner product agrees (its own path: dgemm on diag(w) B).
      Eigen::MatrixXd C;
      blasWeightedInnerProducts(A, w, A, C);
      EXPECT_LE(C.size() > 0 ? (C - expected).cwiseAbs().maxCoeff() : 0.0, 1e-13 * scale);
    }
  }
}

TEST(BlasBlockProducts, WeightedGramHasTheSameBitsForAnyThreadCount)
{
  const SingleThreadedBlas single_threaded;
  const Eigen::Index rows = 3 * kBlasChunkRows + 123;
  const Eigen::MatrixXd A = Eigen::MatrixXd::Random(rows, 40);
  const Eigen::VectorXd w = Eigen::VectorXd::Random(rows).cwiseAbs();
  const int threads = omp_get_max_threads();
  Eigen::MatrixXd reference, G;
  omp_set_num_threads(1);
  blasWeightedGram(A, w, reference);
  for (const int t : {2, 3, threads}) {
    omp_set_num_threads(t);
    blasWeightedGram(A, w, G);
    EXPECT_TRUE(sameBits(G, reference)) << t << " threads";
  }
  omp_set_num_threads(threads);
}
