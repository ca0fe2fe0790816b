/*
 * Tests of the pair sums behind the eigenvalue extrapolation: the vector kernel
 * addWeightedSquaredDifferences (src/weighted_squared_differences.h) against a long-double
 * reference for every lane blocking it has (32-lane blocks, 8-lane blocks, scalar tail), its
 * promise to sum each lane in pair order (so splitting the pairs changes no bit), and
 * heatKernelQuadraticForms (src/heat_kernel_pairs.h) against h^T S h of the assembled operator.
 */
#include "heat_kernel_pairs.h"
#include "weighted_squared_differences.h"

#include "support/pipeline.h"

#include <pcl_pbmh/heat_kernel_operator.h>

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <random>
#include <vector>

using pcl_pbmh::detail::addWeightedSquaredDifferences;

namespace {

/// `pairs` partner rows of n values and their weights, the point's own row, and start sums.
struct PairSet
{
  std::vector<double> own, start, weights;
  std::vector<std::vector<double>> rows;
  std::vector<const double*> partners;

  PairSet(std::ptrdiff_t n, std::size_t pairs, unsigned seed)
  {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> value(-1.0, 1.0), weight(0.0, 2.0);
    for (std::ptrdiff_t v = 0; v < n; ++v) {
      own.push_back(value(rng));
      start.push_back(weight(rng));
    }
    rows.resize(pairs);
    for (std::size_t p = 0; p < pairs; ++p) {
      for (std::ptrdiff_t v = 0; v < n; ++v)
        rows[p].push_back(value(rng));
      partners.push_back(rows[p].data());
      weights.push_back(weight(rng));
    }
  }
};

} // namespace

TEST(AddWeightedSquaredDifferences, MatchesALongDoubleSumForEveryLaneBlocking)
{
  // n = 100 is the default basis size; the others reach each code path and their junctions.
  for (const std::ptrdiff_t n : {1, 5, 8, 13, 31, 32, 33, 40, 64, 100, 107}) {
    for (const std::size_t pairs : {0u, 1u, 7u, 300u}) {
      const PairSet set(n, pairs, static_cast<unsigned>(n * 1000 + pairs));
      std::vector<double> acc = set.start;
      addWeightedSquaredDifferences(set.own.data(), set.partners.data(), set.weights.data(), pairs, n, acc.data());
      for (std::ptrdiff_t v = 0; v < n; ++v) {
        long double expected = set.start[static_cast<std::size_t>(v)];
        for (std::size_t p = 0; p < pairs; ++p) {
          const long double e = static_cast<long double>(set.own[static_cast<std::size_t>(v)]) - set.rows[p][static_cast<std::size_t>(v)];
          expected += set.weights[p] * e * e;
        }
        // A sum of positive terms: relative round-off of a few ulps per term at most.
        EXPECT_NEAR(acc[static_cast<std::size_t>(v)], static_cast<double>(expected),
                    1e-15 * (pairs + 1) * static_cast<double>(expected))
            << "n " << n << " pairs " << pairs << " lane " << v;
      }
    }
  }
}

TEST(AddWeightedSquaredDifferences, SumsEachLaneInPairOrder)
{
  // Pairs 0..k-1 in one call and k..end in a second must give the bits of one call over all:
  // what heatKernelQuadraticForms relies on to be independent of how its pairs are batched.
  const std::ptrdiff_t n = 100;
  const std::size_t pairs = 57;
  const PairSet set(n, pairs, 7);
  std::vector<double> once = set.start;
  addWeightedSquaredDifferences(set.own.data(), set.partners.data(), set.weights.data(), pairs, n, once.data());
  for (const std::size_t k : {0u, 1u, 20u, 56u, 57u}) {
    std::vector<double> split = set.start;
    addWeightedSquaredDifferences(set.own.data(), set.partners.data(), set.weights.data(), k, n, split.data());
    addWeightedSquaredDifferences(set.own.data(), set.partners.data() + k, set.weights.data() + k, pairs - k, n,
                                  split.data());
    EXPECT_EQ(0, std::memcmp(once.data(), split.data(), sizeof(double) * once.size())) << "split at " << k;
  }
}

TEST(HeatKernelQuadraticForms, EqualTheAssembledOperatorsQuadraticForms)
{
  // The forms are streamed pair by pair at whatever parameters they are given; here the
  // operator's own, so they must equal diag(H^T S H) of the assembled S (up to round-off: the
  // pair sum avoids the diagonal's cancellation, the assembled product does not).
  using namespace pcl_pbmh;
  const LaplaceOperator op = test::defaultOperator(test::positions(makeSphere(3000, Sampling::kRandom)));
  ASSERT_EQ(op.points.cols(), op.size());
  // 37 columns: one 32-lane block and a 5-lane scalar tail.
  std::mt19937 rng(3);
  std::normal_distribution<double> normal;
  Eigen::MatrixXd H(op.size(), 37);
  for (Eigen::Index j = 0; j < H.cols(); ++j)
    for (Eigen::Index i = 0; i < H.rows(); ++i)
      H(i, j) = j == 0 ? op.points(0, i) : normal(rng);
  const SheetCoupling coupling =
      op.parameters.normal_consistent ? SheetCoupling::kNormalConsistent : SheetCoupling::kEuclideanBall;
  const Eigen::VectorXd forms = detail::heatKernelQuadraticForms(op.points, op.normals, op.sheet_noise, op.mass,
                                                                 op.heat_time_scale, op.parameters, coupling, H);
  const Eigen::MatrixXd SH = op.stiffness * H;
  for (Eigen::Index j = 0; j < H.cols(); ++j) {
    const double assembled = H.col(j).dot(SH.col(j));
    EXPECT_GT(forms(j), 0.0) << j;
    EXPECT_NEAR(forms(j), assembled, 1e-10 * assembled) << j;
  }
  // And the same bits for any thread count.
  const Eigen::VectorXd one_thread = detail::heatKernelQuadraticForms(
      op.points, op.normals, op.sheet_noise, op.mass, op.heat_time_scale, op.parameters, coupling, H, 1);
  EXPECT_EQ(0, std::memcmp(forms.data(), one_thread.data(), sizeof(double) * forms.size()));
}
