/*
 * Tests for pcl_pbmh::buildRadiusGraph: exact against brute force, bitwise symmetric, independent
 * of the thread count, NaN points isolated, bad radius rejected. Also the internal
 * detail::pointsNearQueries (src/radius_rows.h): exact, in a geometric order, bad input rejected.
 */
#include <pcl_pbmh/radius_graph.h>

#include "radius_rows.h"

#include <gtest/gtest.h>

#include <cmath>
#include <algorithm>
#include <cstring>
#include <limits>
#include <random>
#include <tuple>
#include <stdexcept>
#include <vector>

namespace {

using pcl_pbmh::RadiusGraph;

/// Random cloud in [0, extent]^3 with a fraction of NaN / Inf columns and some exact duplicates.
Eigen::Matrix3Xd
randomCloud(int n, double extent, double nan_fraction, unsigned seed)
{
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0.0, extent);
  std::uniform_real_distribution<double> coin(0.0, 1.0);
  Eigen::Matrix3Xd p(3, n);
  for (int i = 0; i < n; ++i) {
    p.col(i) = Eigen::Vector3d(u(rng), u(rng), u(rng));
    const double c = coin(rng);
    if (c < nan_fraction)
      p(static_cast<int>(3 * c / nan_fraction) % 3, i) =
          (i % 2) ? std::numeric_limits<double>::quiet_NaN() : std::numeric_limits<double>::infinity();
    else if (c < nan_fraction + 0.02 && i > 0)
      p.col(i) = p.col(i - 1); // duplicate: distance 0 must be an edge
  }
  return p;
}

/// Brute-force reference with the same distance formula.
RadiusGraph
bruteForce(const Eigen::Matrix3Xd& p, double radius)
{
  RadiusGraph g;
  g.radius = radius;
  const int n = static_cast<int>(p.cols());
  g.offsets.assign(n + 1, 0);
  const double r2 = radius * radius;
  for (int i = 0; i < n; ++i) {
    if (p.col(i).allFinite()) {
      for (int j = 0; j < n; ++j) {
        if (j == i || !p.col(j).allFinite())
          continue;
        const double dx = p(0, i) - p(0, j), dy = p(1, i) - p(1, j), dz = p(2, i) - p(2, j);
        const double d2 = dx * dx + dy * dy + dz * dz;
        if (d2 <= r2) {
          g.indices.push_back(j);
          g.squared_distances.push_back(d2);
        }
      }
    }
    g.offsets[i + 1] = static_cast<std::int64_t>(g.indices.size());
  }
  return g;
}

void
expectIdentical(const RadiusGraph& a, const RadiusGraph& b)
{
  ASSERT_EQ(a.offsets, b.offsets);
  ASSERT_EQ(a.indices, b.indices);
  ASSERT_EQ(a.squared_distances.size(), b.squared_distances.size());
  EXPECT_EQ(0, std::memcmp(a.squared_distances.data(), b.squared_distances.data(),
                           a.squared_distances.size() * sizeof(double)));
  EXPECT_EQ(a.radius, b.radius);
}

double
findD2(const RadiusGraph& g, int i, int j)
{
  for (std::int64_t k = g.offsets[i]; k < g.offsets[i + 1]; ++k)
    if (g.indices[k] == j)
      return g.squared_distances[k];
  return -1.0;
}

TEST(RadiusGraph, MatchesBruteForceOnRandomCloudsWithNaN)
{
  for (unsigned seed = 1; seed <= 4; ++seed) {
    const Eigen::Matrix3Xd p = randomCloud(1500, 10.0, 0.05, seed);
    for (double radius : {0.3, 1.0, 2.5, 20.0}) {
      SCOPED_TRACE(testing::Message() << "seed " << seed << " radius " << radius);
      expectIdentical(pcl_pbmh::buildRadiusGraph(p, radius, 2), bruteForce(p, radius));
    }
  }
}

TEST(RadiusGraph, BoundaryDistanceIncluded)
{
  // Points exactly radius apart along an axis (exactly representable): d2 == r^2 is an edge.
  Eigen::Matrix3Xd p(3, 3);
  p << 0.0, 0.5, 1.25, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0;
  const RadiusGraph g = pcl_pbmh::buildRadiusGraph(p, 0.5, 1);
  ASSERT_EQ(g.size(), 3);
  EXPECT_EQ(g.degree(0), 1);
  EXPECT_EQ(g.degree(1), 1); // 0.75 away from point 2
  EXPECT_EQ(g.degree(2), 0);
  EXPECT_EQ(findD2(g, 0, 1), 0.25);
}

TEST(RadiusGraph, BitwiseSymmetricAndSortedRows)
{
  const Eigen::Matrix3Xd p = randomCloud(3000, 7.0, 0.03, 11);
  const RadiusGraph g = pcl_pbmh::buildRadiusGraph(p, 0.9, 0);
  ASSERT_EQ(g.size(), 3000);
  for (int i = 0; i < g.size(); ++i) {
    for (std::int64_t k = g.offsets[i]; k < g.offsets[i + 1]; ++k) {
      const int j = g.indices[k];
      ASSERT_NE(j, i);
      if (k > g.offsets[i]) {
        ASSERT_LT(g.indices[k - 1], j);
      }
      const double back = findD2(g, j, i);
      ASSERT_GE(back, 0.0) << "edge " << i << "-" << j << " is missing its reverse";
      ASSERT_EQ(0, std::memcmp(&back, &g.squared_distances[k], sizeof(double)));
    }
  }
}

TEST(RadiusGraph, IndependentOfThreadCount)
{
  const Eigen::Matrix3Xd p = randomCloud(20000, 20.0, 0.01, 5);
  const RadiusGraph g1 = pcl_pbmh::buildRadiusGraph(p, 0.8, 1);
  for (unsigned threads : {2u, 3u, 7u, 0u}) {
    SCOPED_TRACE(threads);
    expectIdentical(pcl_pbmh::buildRadiusGraph(p, 0.8, threads), g1);
  }
}

TEST(RadiusGraph, NonFinitePointsHaveEmptyRowsAndAppearNowhere)
{
  Eigen::Matrix3Xd p = randomCloud(400, 1.0, 0.0, 3);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  p(0, 10) = nan;
  p(2, 20) = std::numeric_limits<double>::infinity();
  p(1, 30) = -std::numeric_limits<double>::infinity();
  const RadiusGraph g = pcl_pbmh::buildRadiusGraph(p, 10.0, 2); // ball covers every finite point
  for (int bad : {10, 20, 30})
    EXPECT_EQ(g.degree(bad), 0);
  for (int i = 0; i < g.size(); ++i) {
    if (i == 10 || i == 20 || i == 30)
      continue;
    EXPECT_EQ(g.degree(i), 400 - 1 - 3);
    for (std::int64_t k = g.offsets[i]; k < g.offsets[i + 1]; ++k)
      EXPECT_TRUE(g.indices[k] != 10 && g.indices[k] != 20 && g.indices[k] != 30);
  }
}

TEST(RadiusGraph, HugeExtentAndFarFromOrigin)
{
  // Two tight clusters 2e300 apart, plus points near 1e15 with a millimetre radius: cell
  // coordinates must neither overflow nor miss neighbours.
  std::mt19937 rng(7);
  std::uniform_int_distribution<int> k(0, 7);
  Eigen::Matrix3Xd p(3, 300);
  for (int i = 0; i < 300; ++i) {
    if (i % 3 == 2) // near 1e15, where the spacing of doubles is 0.125
      p.col(i) = Eigen::Vector3d(1e15 + 0.125 * k(rng), 1e15 + 0.125 * k(rng), 1e15);
    else // clusters at -1e300 and +1e300: their difference overflows double
      p.col(i) = Eigen::Vector3d((i % 3 ? 1.0 : -1.0) * (1e300 + 1e298 * k(rng)), 1e298 * k(rng), 0.0);
  }
  for (double radius : {1e-3, 0.2, 100.0, 1e150}) {
    SCOPED_TRACE(radius);
    expectIdentical(pcl_pbmh::buildRadiusGraph(p, radius, 2), bruteForce(p, radius));
  }
}

TEST(RadiusGraph, EmptyAndAllNaN)
{
  const RadiusGraph empty = pcl_pbmh::buildRadiusGraph(Eigen::Matrix3Xd(3, 0), 1.0);
  EXPECT_EQ(empty.size(), 0);
  EXPECT_EQ(empty.edgeCount(), 0);
  Eigen::Matrix3Xd p = Eigen::Matrix3Xd::Constant(3, 5, std::numeric_limits<double>::quiet_NaN());
  const RadiusGraph g = pcl_pbmh::buildRadiusGraph(p, 1.0);
  EXPECT_EQ(g.size(), 5);
  EXPECT_EQ(g.edgeCount(), 0);
}

TEST(RadiusGraph, RejectsBadRadius)
{
  const Eigen::Matrix3Xd p = Eigen::Matrix3Xd::Zero(3, 4);
  for (double r : {0.0, -1.0, 1e300, std::numeric_limits<double>::quiet_NaN(),
                   std::numeric_limits<double>::infinity()})
    EXPECT_THROW(pcl_pbmh::buildRadiusGraph(p, r), std::invalid_argument) << r;
  // Sanity: the valid call on coincident points gives the complete graph.
  const RadiusGraph g = pcl_pbmh::buildRadiusGraph(p, 1e-300);
  EXPECT_EQ(g.edgeCount(), 12);
}

/// Brute-force pointsNearQueries: every finite j with (p_j - p_q).squaredNorm() <= r^2, as a set.
std::vector<int>
nearBruteForce(const Eigen::Matrix3Xd& p, int q, double r)
{
  std::vector<int> out;
  if (!p.col(q).allFinite())
    return out;
  for (int j = 0; j < p.cols(); ++j)
    if (p.col(j).allFinite() && (p.col(j) - p.col(q)).squaredNorm() <= r * r)
      out.push_back(j);
  return out;
}

void
expectNearMatchesBruteForce(const Eigen::Matrix3Xd& p, const std::vector<int>& queries,
                            const std::vector<double>& radii)
{
  const auto near = pcl_pbmh::detail::pointsNearQueries(p, queries, radii, 2);
  ASSERT_EQ(near.size(), queries.size());
  for (std::size_t q = 0; q < queries.size(); ++q) {
    SCOPED_TRACE(q);
    std::vector<int> got = near[q];
    // Ordered by squared distance, then x, y, z, then index.
    for (std::size_t k = 1; k < got.size(); ++k) {
      const auto key = [&](int j) {
        return std::make_tuple((p.col(j) - p.col(queries[q])).squaredNorm(), p(0, j), p(1, j), p(2, j), j);
      };
      EXPECT_LT(key(got[k - 1]), key(got[k]));
    }
    std::sort(got.begin(), got.end());
    EXPECT_EQ(got, nearBruteForce(p, queries[q], radii[q]));
  }
}

TEST(PointsNearQueries, MatchesBruteForceWithNaNAndDuplicates)
{
  const Eigen::Matrix3Xd p = randomCloud(3000, 1.0, 0.05, 11);
  std::vector<int> queries;
  std::vector<double> radii;
  for (int i = 0; i < 3000; i += 37) {
    queries.push_back(i);
    radii.push_back(0.02 + 0.2 * (i % 5) / 4.0); // several radii: the grid follows the widest
  }
  queries.push_back(queries.front()); // a repeated query gets its own, equal list
  radii.push_back(radii.front());
  expectNearMatchesBruteForce(p, queries, radii);
}

TEST(PointsNearQueries, OrderIsGeometricNotByIndex)
{
  // A lattice has many exactly equal distances: the lists, as coordinates, must not depend on
  // the point order (duplicates included: they carry equal coordinates).
  Eigen::Matrix3Xd p(3, 1000);
  for (int i = 0; i < 1000; ++i)
    p.col(i) = Eigen::Vector3d(i % 10, (i / 10) % 10, i / 100) * 0.1;
  p.col(999) = p.col(555);
  std::vector<int> perm(1000);
  for (int i = 0; i < 1000; ++i)
    perm[i] = (i * 389) % 1000; // 389 is coprime to 1000: a permutation
  Eigen::Matrix3Xd q(3, 1000);
  for (int i = 0; i < 1000; ++i)
    q.col(perm[i]) = p.col(i);
  std::vector<int> queries_p, queries_q;
  for (int i = 0; i < 1000; i += 13) {
    queries_p.push_back(i);
    queries_q.push_back(perm[i]);
  }
  const std::vector<double> radii(queries_p.size(), 0.25);
  const auto near_p = pcl_pbmh::detail::pointsNearQueries(p, queries_p, radii, 1);
  const auto near_q = pcl_pbmh::detail::pointsNearQueries(q, queries_q, radii, 2);
  for (std::size_t k = 0; k < queries_p.size(); ++k) {
    ASSERT_EQ(near_p[k].size(), near_q[k].size());
    EXPECT_GE(near_p[k].size(), 8u); // a corner of the lattice has the fewest
    for (std::size_t m = 0; m < near_p[k].size(); ++m)
      EXPECT_EQ(p.col(near_p[k][m]), q.col(near_q[k][m])) << k << " " << m;
  }
  expectNearMatchesBruteForce(p, queries_p, radii);
}

TEST(PointsNearQueries, HugeExtentAndFarFromOrigin)
{
  std::mt19937 rng(5);
  std::uniform_int_distribution<int> k(0, 7);
  Eigen::Matrix3Xd p(3, 300);
  for (int i = 0; i < 300; ++i) {
    if (i % 3 == 2)
      p.col(i) = Eigen::Vector3d(1e15 + 0.125 * k(rng), 1e15 + 0.125 * k(rng), 1e15);
    else
      p.col(i) = Eigen::Vector3d((i % 3 ? 1.0 : -1.0) * (1e300 + 1e298 * k(rng)), 1e298 * k(rng), 0.0);
  }
  std::vector<int> queries;
  for (int i = 0; i < 300; i += 7)
    queries.push_back(i);
  for (double radius : {1e-3, 0.2, 100.0, 1e150}) {
    SCOPED_TRACE(radius);
    expectNearMatchesBruteForce(p, queries, std::vector<double>(queries.size(), radius));
  }
}

TEST(PointsNearQueries, RejectsBadInput)
{
  const Eigen::Matrix3Xd p = Eigen::Matrix3Xd::Zero(3, 4);
  using pcl_pbmh::detail::pointsNearQueries;
  EXPECT_THROW(pointsNearQueries(p, {0, 1}, {1.0}, 1), std::invalid_argument);
  EXPECT_THROW(pointsNearQueries(p, {4}, {1.0}, 1), std::invalid_argument);
  EXPECT_THROW(pointsNearQueries(p, {-1}, {1.0}, 1), std::invalid_argument);
  for (double r : {0.0, -1.0, 1e300, std::numeric_limits<double>::quiet_NaN()})
    EXPECT_THROW(pointsNearQueries(p, {0}, {r}, 1), std::invalid_argument) << r;
  EXPECT_TRUE(pointsNearQueries(p, {}, {}, 1).empty());
  // Coincident points: every one is within any positive radius.
  EXPECT_EQ(pointsNearQueries(p, {2}, {1e-300}, 1)[0], (std::vector<int>{0, 1, 2, 3}));
}

} // namespace
