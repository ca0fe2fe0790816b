/*
 * Tests of Y = S X for a symmetric sparse S (src/sparse_block_product.h), the product the LOBPCG
 * applies once per iteration: against Eigen's own sparse-dense product for every slab width the
 * kernel has (8, 16 and 32 lanes, full and partial), and the promise of the same bits whatever the
 * traversal order, the thread count, the storage (compressed or not) and the workspace's history;
 * and the reordered copy (ReorderedSymmetricMatrix): the same bits as the product with S in the
 * copy's order, and a clear refusal of an order that is not a permutation.
 */
#include "sparse_block_product.h"

#include <Eigen/SparseCore>
#include <gtest/gtest.h>
#include <omp.h>

#include <algorithm>
#include <cstring>
#include <numeric>
#include <random>
#include <stdexcept>
#include <vector>

using pcl_pbmh::detail::ReorderedSymmetricMatrix;
using pcl_pbmh::detail::SlabWorkspace;
using pcl_pbmh::detail::symmetricTimesBlock;

namespace {

/// A symmetric N x N matrix, both triangles stored, with a banded random pattern (about 2 x
/// `per_row` + 1 entries per row) and random values of both signs.
Eigen::SparseMatrix<double>
randomSymmetric(int N, int per_row, unsigned seed)
{
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> offset(1, 200);
  std::uniform_real_distribution<double> value(-1.0, 1.0);
  std::vector<Eigen::Triplet<double>> entries;
  for (int i = 0; i < N; ++i) {
    entries.emplace_back(i, i, 4.0 + value(rng));
    for (int k = 0; k < per_row; ++k) {
      const int j = std::min(N - 1, i + offset(rng));
      if (j == i)
        continue;
      const double v = value(rng);
      entries.emplace_back(i, j, v);
      entries.emplace_back(j, i, v);
    }
  }
  Eigen::SparseMatrix<double> S(N, N);
  S.setFromTriplets(entries.begin(), entries.end());
  return S;
}

bool
sameBits(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b)
{
  return a.rows() == b.rows() && a.cols() == b.cols() &&
         std::memcmp(a.data(), b.data(), sizeof(double) * static_cast<std::size_t>(a.size())) == 0;
}

} // namespace

TEST(SymmetricTimesBlock, MatchesEigensProductForEverySlabWidth)
{
  const Eigen::SparseMatrix<double> S = randomSymmetric(3000, 12, 1);
  SlabWorkspace workspace;
  // 1..8 use the 8-lane kernel, 9..16 the 16-lane one, the rest 32 lanes with a remainder slab.
  for (const int columns : {1, 5, 8, 9, 16, 17, 31, 32, 33, 48, 100}) {
    const Eigen::MatrixXd X = Eigen::MatrixXd::Random(S.rows(), columns);
    Eigen::MatrixXd Y;
    symmetricTimesBlock(S, X, Y, workspace);
    const Eigen::MatrixXd reference = S * X;
    ASSERT_EQ(Y.rows(), S.rows());
    ASSERT_EQ(Y.cols(), columns);
    EXPECT_LE((Y - reference).lpNorm<Eigen::Infinity>(), 1e-12 * reference.lpNorm<Eigen::Infinity>())
        << columns << " columns";
  }
}

TEST(SymmetricTimesBlock, SameBitsForAnyOrderThreadCountAndStorage)
{
  const Eigen::SparseMatrix<double> S = randomSymmetric(5000, 20, 2);
  const Eigen::MatrixXd X = Eigen::MatrixXd::Random(S.rows(), 41); // 32 + a 9-column slab
  SlabWorkspace workspace;
  Eigen::MatrixXd natural;
  symmetricTimesBlock(S, X, natural, workspace);

  std::vector<Eigen::Index> order(static_cast<std::size_t>(S.rows()));
  std::iota(order.begin(), order.end(), Eigen::Index(0));
  std::shuffle(order.begin(), order.end(), std::mt19937(3));
  Eigen::MatrixXd shuffled;
  symmetricTimesBlock(S, X, shuffled, workspace, order);
  EXPECT_TRUE(sameBits(natural, shuffled));

  const int threads = omp_get_max_threads();
  omp_set_num_threads(1);
  Eigen::MatrixXd one_thread;
  symmetricTimesBlock(S, X, one_thread, workspace, order);
  omp_set_num_threads(std::max(2, threads));
  Eigen::MatrixXd several;
  symmetricTimesBlock(S, X, several, workspace);
  omp_set_num_threads(threads);
  EXPECT_TRUE(sameBits(natural, one_thread));
  EXPECT_TRUE(sameBits(natural, several));

  // Uncompressed storage (free room after each column, as insert() leaves it): the same sums.
  Eigen::SparseMatrix<double> uncompressed(S.rows(), S.cols());
  uncompressed.reserve(Eigen::VectorXi::Constant(S.cols(), 64));
  for (int c = 0; c < S.outerSize(); ++c)
    for (Eigen::SparseMatrix<double>::InnerIterator it(S, c); it; ++it)
      uncompressed.insert(it.row(), it.col()) = it.value();
  ASSERT_FALSE(uncompressed.isCompressed());
  Eigen::MatrixXd from_uncompressed;
  symmetricTimesBlock(uncompressed, X, from_uncompressed, workspace);
  EXPECT_TRUE(sameBits(natural, from_uncompressed));
}

TEST(SymmetricTimesBlock, WorkspaceFollowsTheMatrixSize)
{
  SlabWorkspace workspace;
  for (const int N : {4000, 700, 4000, 1}) { // grows, shrinks, grows back, degenerate
    const Eigen::SparseMatrix<double> S = randomSymmetric(N, 6, static_cast<unsigned>(N));
    const Eigen::MatrixXd X = Eigen::MatrixXd::Random(N, 37);
    Eigen::MatrixXd Y;
    symmetricTimesBlock(S, X, Y, workspace);
    const Eigen::MatrixXd reference = S * X;
    EXPECT_LE((Y - reference).lpNorm<Eigen::Infinity>(), 1e-12 * reference.lpNorm<Eigen::Infinity>()) << N;
  }
}

TEST(ReorderedSymmetricMatrix, SameBitsAsTheProductWithSInItsOrder)
{
  const Eigen::SparseMatrix<double> S = randomSymmetric(4000, 15, 4);
  std::vector<Eigen::Index> order(static_cast<std::size_t>(S.rows()));
  std::iota(order.begin(), order.end(), Eigen::Index(0));
  std::shuffle(order.begin(), order.end(), std::mt19937(5));
  const ReorderedSymmetricMatrix reordered(S, order);
  ASSERT_EQ(reordered.rows(), S.rows());
  SlabWorkspace through_s, through_copy;
  for (const int columns : {1, 8, 9, 32, 41, 100}) {
    const Eigen::MatrixXd X = Eigen::MatrixXd::Random(S.rows(), columns);
    Eigen::MatrixXd expected, Y;
    symmetricTimesBlock(S, X, expected, through_s, order);
    symmetricTimesBlock(reordered, X, Y, through_copy);
    EXPECT_TRUE(sameBits(expected, Y)) << columns << " columns";
    const Eigen::MatrixXd reference = S * X;
    EXPECT_LE((Y - reference).lpNorm<Eigen::Infinity>(), 1e-12 * reference.lpNorm<Eigen::Infinity>())
        << columns << " columns";
  }
  // A copy of uncompressed storage holds the same entries.
  Eigen::SparseMatrix<double> uncompressed(S.rows(), S.cols());
  uncompressed.reserve(Eigen::VectorXi::Constant(S.cols(), 64));
  for (int c = 0; c < S.outerSize(); ++c)
    for (Eigen::SparseMatrix<double>::InnerIterator it(S, c); it; ++it)
      uncompressed.insert(it.row(), it.col()) = it.value();
  const Eigen::MatrixXd X = Eigen::MatrixXd::Random(S.rows(), 20);
  Eigen::MatrixXd expected, Y;
  symmetricTimesBlock(S, X, expected, through_s, order);
  symmetricTimesBlock(ReorderedSymmetricMatrix(uncompressed, order), X, Y, through_copy);
  EXPECT_TRUE(sameBits(expected, Y));
}

TEST(ReorderedSymmetricMatrix, RefusesAnOrderThatIsNotAPermutation)
{
  const Eigen::SparseMatrix<double> S = randomSymmetric(50, 3, 6);
  std::vector<Eigen::Index> order(50);
  std::iota(order.begin(), order.end(), Eigen::Index(0));
  std::vector<Eigen::Index> repeated = order, out_of_range = order, short_order = order;
  repeated[7] = 3;
  out_of_range[9] = 50;
  short_order.pop_back();
  EXPECT_THROW(ReorderedSymmetricMatrix(S, repeated), std::invalid_argument);
  EXPECT_THROW(ReorderedSymmetricMatrix(S, out_of_range), std::invalid_argument);
  EXPECT_THROW(ReorderedSymmetricMatrix(S, short_order), std::invalid_argument);
  EXPECT_NO_THROW(ReorderedSymmetricMatrix(S, order));
}
