/*
 * Tests of the coarse space behind the LOBPCG's start block (src/coarse_space.h): aggregates of
 * the strong edges and the Galerkin projection of the pencil onto their indicator functions.
 */
#include "coarse_space.h"
#include "laplacian_sparsification.h"

#include <Eigen/SparseCore>
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <random>
#include <set>
#include <string>
#include <vector>

using pcl_pbmh::detail::aggregateStrongNeighbourhoods;
using pcl_pbmh::detail::CoarseSpace;
using pcl_pbmh::detail::projectOntoAggregates;
using pcl_pbmh::detail::StrongEdges;

namespace {

/// Heat-kernel Laplacian of `count` random points in the unit square (t = 4e-4, cutoff 7 sqrt(t))
/// with random cell masses, w_ij = m_i m_j exp(-d^2 / 4t): the structure of the library's operator.
/// With `offset` > 0 a second cloud is placed that far to the right (beyond the cutoff: a second
/// component).
void
randomKernelPencil(int count, double offset, unsigned seed, Eigen::SparseMatrix<double>& S, Eigen::VectorXd& mass)
{
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> unit(0.0, 1.0), spread(0.5, 2.0);
  const int N = offset > 0.0 ? 2 * count : count;
  std::vector<double> x(N), y(N);
  mass.resize(N);
  for (int i = 0; i < N; ++i) {
    x[i] = unit(rng) + (i >= count ? offset : 0.0);
    y[i] = unit(rng);
    mass(i) = spread(rng) / count;
  }
  const double t = 4e-4, cutoff2 = 49.0 * t;
  std::vector<Eigen::Triplet<double>> triplets;
  Eigen::VectorXd diagonal = Eigen::VectorXd::Zero(N);
  for (int i = 0; i < N; ++i)
    for (int j = 0; j < N; ++j) {
      const double d2 = (x[i] - x[j]) * (x[i] - x[j]) + (y[i] - y[j]) * (y[i] - y[j]);
      if (i == j || d2 > cutoff2)
        continue;
      const double w = mass(i) * mass(j) * std::exp(-d2 / (4.0 * t));
      triplets.emplace_back(i, j, -w);
      diagonal(i) += w;
    }
  for (int i = 0; i < N; ++i)
    triplets.emplace_back(i, i, diagonal(i));
  S.resize(N, N);
  S.setFromTriplets(triplets.begin(), triplets.end());
}

constexpr double kDefaultRatio = 0.1353352832366127; // e^-2, EigenSolverOptions' default

} // namespace

// Every row is in exactly one non-empty aggregate, each aggregate lies within two strong edges of
// one of its rows (its root's neighbourhood and the rows that joined it), and the aggregates are
// several times smaller in number than the rows but far more than one.
TEST(CoarseSpace, AggregatesCoverEveryRowWithStrongNeighbourhoods)
{
  Eigen::SparseMatrix<double> S;
  Eigen::VectorXd mass;
  randomKernelPencil(3000, 0.0, 1, S, mass);
  StrongEdges strong;
  std::string why;
  ASSERT_TRUE(strong.build(S, mass, kDefaultRatio, why)) << why;
  std::vector<int> aggregate;
  const int count = aggregateStrongNeighbourhoods(S, strong, aggregate);
  ASSERT_EQ(aggregate.size(), static_cast<std::size_t>(S.rows()));
  EXPECT_GT(count, 30);
  EXPECT_LT(count, S.rows() / 5);
  std::vector<std::vector<int>> members(count);
  for (int i = 0; i < S.rows(); ++i) {
    ASSERT_GE(aggregate[i], 0);
    ASSERT_LT(aggregate[i], count);
    members[aggregate[i]].push_back(i);
  }
  auto strongNeighbours = [&](int c) {
    std::set<int> out;
    for (Eigen::SparseMatrix<double>::InnerIterator it(S, c); it; ++it)
      if (it.row() != c && strong(it.row(), c, it.value()))
        out.insert(static_cast<int>(it.row()));
    return out;
  };
  // Some member (the root) reaches every member of its aggregate in at most two strong edges.
  for (int a = 0; a < count; ++a) {
    ASSERT_FALSE(members[a].empty()) << a;
    bool has_root = false;
    for (const int r : members[a]) {
      std::set<int> reach = strongNeighbours(r);
      for (const int j : std::set<int>(reach))
        for (const int k : strongNeighbours(j))
          reach.insert(k);
      reach.insert(r);
      bool all = true;
      for (const int i : members[a])
        all = all && reach.count(i) > 0;
      if (all) {
        has_root = true;
        break;
      }
    }
    EXPECT_TRUE(has_root) << "aggregate " << a;
  }
}

// P^T S P is a bitwise-symmetric weighted-graph Laplacian (off-diagonal <= 0, rows summing to 0)
// with (P y)^T S (P y) = y^T (P^T S P) y and P^T M P holding each aggregate's mass; the
// aggregates of two separate clouds never mix them.
TEST(CoarseSpace, GalerkinProjectionIsAGraphLaplacianOfTheSameEnergy)
{
  Eigen::SparseMatrix<double> S;
  Eigen::VectorXd mass;
  const int half = 1500;
  randomKernelPencil(half, 2.0, 2, S, mass);
  StrongEdges strong;
  std::string why;
  ASSERT_TRUE(strong.build(S, mass, kDefaultRatio, why)) << why;
  std::vector<int> aggregate;
  const int count = aggregateStrongNeighbourhoods(S, strong, aggregate);
  const std::vector<int> kept = aggregate;
  CoarseSpace coarse;
  projectOntoAggregates(S, mass, aggregate, count, coarse);
  ASSERT_EQ(coarse.aggregate, kept);
  const Eigen::SparseMatrix<double>& C = coarse.stiffness;
  ASSERT_EQ(C.rows(), count);
  const Eigen::SparseMatrix<double> Ct = C.transpose();
  ASSERT_EQ(C.nonZeros(), Ct.nonZeros());
  EXPECT_EQ(0, std::memcmp(C.valuePtr(), Ct.valuePtr(), sizeof(double) * C.nonZeros()));
  EXPECT_EQ(0, std::memcmp(C.innerIndexPtr(), Ct.innerIndexPtr(), sizeof(int) * C.nonZeros()));
  for (int c = 0; c < count; ++c) {
    double sum = 0.0, diagonal = 0.0;
    for (Eigen::SparseMatrix<double>::InnerIterator it(C, c); it; ++it) {
      sum += it.value();
      if (it.row() == c)
        diagonal = it.value();
      else
        EXPECT_LE(it.value(), 0.0);
    }
    EXPECT_GT(diagonal, 0.0);
    EXPECT_LE(std::abs(sum), 1e-12 * diagonal) << c;
  }
  EXPECT_NEAR(coarse.mass.sum(), mass.sum(), 1e-12 * mass.sum());
  // Energy identity for a random coarse vector.
  std::mt19937 rng(3);
  std::normal_distribution<double> normal;
  Eigen::VectorXd y(count);
  for (int a = 0; a < count; ++a)
    y(a) = normal(rng);
  Eigen::VectorXd fine(S.rows());
  for (int i = 0; i < S.rows(); ++i)
    fine(i) = y(aggregate[i]);
  const double fine_energy = fine.dot(S * fine), coarse_energy = y.dot(C * y);
  EXPECT_NEAR(coarse_energy, fine_energy, 1e-10 * fine_energy);
  // No aggregate holds rows of both clouds.
  std::vector<int> side(count, -1);
  for (int i = 0; i < S.rows(); ++i) {
    const int s = i < half ? 0 : 1;
    if (side[aggregate[i]] < 0)
      side[aggregate[i]] = s;
    EXPECT_EQ(side[aggregate[i]], s) << "aggregate " << aggregate[i];
  }
}

// A positive off-diagonal entry (not a graph Laplacian) is refused with a reason.
TEST(CoarseSpace, StrongEdgesRefuseAPositiveOffDiagonalEntry)
{
  Eigen::SparseMatrix<double> S;
  Eigen::VectorXd mass;
  randomKernelPencil(200, 0.0, 4, S, mass);
  S.coeffRef(3, 5) = S.coeffRef(5, 3) = 1e-6;
  StrongEdges strong;
  std::string why;
  EXPECT_FALSE(strong.build(S, mass, kDefaultRatio, why));
  EXPECT_NE(why.find("positive off-diagonal"), std::string::npos) << why;
}
