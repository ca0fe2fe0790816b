/*
 * Tests for pcl_pbmh::Delaunay2D: valid triangulation of the hull, empty circumcircles, triangle
 * count 2n - 2 - h, deterministic handling of cocircular lattices, degenerate input.
 */
#include <pcl_pbmh/delaunay_2d.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <numeric>
#include <random>
#include <utility>
#include <vector>

namespace {

using pcl_pbmh::Delaunay2D;

double
cross(const Eigen::Vector2d& a, const Eigen::Vector2d& b, const Eigen::Vector2d& c)
{
  return (b - a).x() * (c - a).y() - (b - a).y() * (c - a).x();
}

/// Convex hull (Andrew's monotone chain) keeping collinear boundary points when `keep_collinear`.
/// Returns the number of boundary points and the hull area.
std::pair<int, double>
hullOf(const Eigen::Matrix2Xd& p, bool keep_collinear)
{
  std::vector<int> idx(p.cols());
  std::iota(idx.begin(), idx.end(), 0);
  std::sort(idx.begin(), idx.end(), [&](int a, int b) {
    return p(0, a) < p(0, b) || (p(0, a) == p(0, b) && p(1, a) < p(1, b));
  });
  std::vector<int> h(2 * idx.size());
  int k = 0;
  const auto bad = [&](int a, int b, int c) {
    const double cr = cross(p.col(a), p.col(b), p.col(c));
    return keep_collinear ? cr < 0 : cr <= 0;
  };
  for (std::size_t i = 0; i < idx.size(); ++i) {
    while (k >= 2 && bad(h[k - 2], h[k - 1], idx[i]))
      --k;
    h[k++] = idx[i];
  }
  for (int i = static_cast<int>(idx.size()) - 2, t = k + 1; i >= 0; --i) {
    while (k >= t && bad(h[k - 2], h[k - 1], idx[i]))
      --k;
    h[k++] = idx[i];
  }
  h.resize(k - 1);
  double area = 0.0;
  for (std::size_t i = 0; i < h.size(); ++i) {
    // Relative to the first hull point: the shoelace formula cancels badly far from the origin.
    const Eigen::Vector2d a = p.col(h[i]) - p.col(h[0]), b = p.col(h[(i + 1) % h.size()]) - p.col(h[0]);
    area += 0.5 * (a.x() * b.y() - a.y() * b.x());
  }
  return {static_cast<int>(h.size()), area};
}

/// In-circle determinant of d against the counter-clockwise triangle (a, b, c), in double,
/// normalised by the triangle's size so it can be compared to a relative tolerance.
double
incircleRelative(const Eigen::Vector2d& a, const Eigen::Vector2d& b, const Eigen::Vector2d& c,
                 const Eigen::Vector2d& d)
{
  const Eigen::Vector2d ad = a - d, bd = b - d, cd = c - d;
  const double det = ad.squaredNorm() * (bd.x() * cd.y() - bd.y() * cd.x()) +
                     bd.squaredNorm() * (cd.x() * ad.y() - cd.y() * ad.x()) +
                     cd.squaredNorm() * (ad.x() * bd.y() - ad.y() * bd.x());
  const double s = std::max({ad.squaredNorm(), bd.squaredNorm(), cd.squaredNorm()});
  return det / (s * s);
}

/// Checks everything a Delaunay triangulation of distinct points must satisfy. With
/// `exact_hull` false the input has boundary points that are collinear only up to rounding: the
/// triangulation may then have hull slivers (valid for the snapped points) and the independent
/// hull count is not compared.
void
expectValidDelaunay(const Eigen::Matrix2Xd& p, const Delaunay2D& d, double circle_tol, bool exact_hull = true)
{
  const auto& tris = d.triangles();
  const int n = static_cast<int>(p.cols());
  // Counter-clockwise, non-degenerate, canonical rotation; total area = hull area.
  double area = 0.0;
  std::map<std::pair<int, int>, int> directed;
  for (const auto& t : tris) {
    ASSERT_LT(t[0], t[1]);
    ASSERT_LT(t[0], t[2]);
    const double a = 0.5 * cross(p.col(t[0]), p.col(t[1]), p.col(t[2]));
    if (exact_hull) {
      ASSERT_GT(a, 0.0);
    }
    else {
      ASSERT_GT(a, -1e-12 * (p.col(t[1]) - p.col(t[0])).squaredNorm());
    }
    area += a;
    for (int k = 0; k < 3; ++k) {
      const int uses = ++directed[std::make_pair(t[k], t[(k + 1) % 3])];
      ASSERT_EQ(uses, 1) << "directed edge used twice: not a planar mesh";
    }
  }
  const auto [h, hull_area] = hullOf(p, true);
  EXPECT_NEAR(area, hull_area, 1e-9 * hull_area);
  // Boundary edges (no twin) are exactly the hull edges: as many as hull points.
  int boundary = 0;
  for (const auto& e : directed)
    boundary += directed.count({e.first.second, e.first.first}) == 0;
  EXPECT_EQ(boundary, d.hullSize());
  EXPECT_EQ(static_cast<int>(tris.size()), 2 * n - 2 - d.hullSize());
  if (exact_hull) {
    EXPECT_EQ(d.hullSize(), h);
  }
  // Empty circumcircles (up to the tolerance of the double-precision check).
  for (const auto& t : tris) {
    for (int q = 0; q < n; ++q) {
      if (q == t[0] || q == t[1] || q == t[2])
        continue;
      ASSERT_LE(incircleRelative(p.col(t[0]), p.col(t[1]), p.col(t[2]), p.col(q)), circle_tol)
          << "point " << q << " inside the circumcircle of (" << t[0] << "," << t[1] << "," << t[2] << ")";
    }
  }
}

TEST(Delaunay2D, RandomSetsAreDelaunay)
{
  std::mt19937 rng(42);
  Delaunay2D d; // reused across calls, as per-thread use does
  for (int n : {3, 4, 5, 10, 31, 100, 300}) {
    for (int rep = 0; rep < 5; ++rep) {
      std::uniform_real_distribution<double> u(-1.0, 1.0);
      Eigen::Matrix2Xd p(2, n);
      for (int i = 0; i < n; ++i)
        p.col(i) = Eigen::Vector2d(u(rng), u(rng));
      if (rep % 2)
        p = (p * 1e-3).colwise() + Eigen::Vector2d(1e4, -3e3); // far from the origin, small spread
      SCOPED_TRACE(testing::Message() << "n " << n << " rep " << rep);
      ASSERT_TRUE(d.compute(p));
      EXPECT_EQ(d.duplicateCount(), 0);
      expectValidDelaunay(p, d, 1e-9);
    }
  }
}

TEST(Delaunay2D, GaussianClusterWithManyNearHullPoints)
{
  // A disk sampled in polar coordinates: many nearly cocircular points on the rim.
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const int n = 200;
  Eigen::Matrix2Xd p(2, n);
  for (int i = 0; i < n; ++i) {
    const double r = i < 100 ? 1.0 - 1e-12 * u(rng) : std::sqrt(u(rng));
    const double a = 2.0 * M_PI * u(rng);
    p.col(i) = Eigen::Vector2d(r * std::cos(a), r * std::sin(a));
  }
  Delaunay2D d;
  ASSERT_TRUE(d.compute(p));
  expectValidDelaunay(p, d, 1e-6);
}

class SquareLattice : public testing::TestWithParam<double>
{};

TEST_P(SquareLattice, IsDeterministicAndValid)
{
  // Every square has four cocircular corners: the diagonal is a tie (exactly so for the dyadic
  // spacing 0.25, up to rounding for 0.1).
  const int k = 9;
  const double h = GetParam();
  Eigen::Matrix2Xd p(2, k * k);
  for (int i = 0; i < k; ++i)
    for (int j = 0; j < k; ++j)
      p.col(i * k + j) = Eigen::Vector2d(h * i, h * j);
  Delaunay2D d;
  ASSERT_TRUE(d.compute(p));
  EXPECT_EQ(static_cast<int>(d.triangles().size()), 2 * (k - 1) * (k - 1));
  EXPECT_EQ(d.hullSize(), 4 * (k - 1));
  expectValidDelaunay(p, d, 1e-9);
  const auto first = d.triangles();
  for (int rep = 0; rep < 3; ++rep) {
    ASSERT_TRUE(d.compute(p));
    EXPECT_EQ(d.triangles(), first);
  }
  // Input order does not matter: permute the columns and map the result back.
  std::vector<int> perm(k * k);
  std::iota(perm.begin(), perm.end(), 0);
  std::shuffle(perm.begin(), perm.end(), std::mt19937(5));
  Eigen::Matrix2Xd q(2, k * k);
  for (int i = 0; i < k * k; ++i)
    q.col(i) = p.col(perm[i]);
  ASSERT_TRUE(d.compute(q));
  std::vector<Delaunay2D::Triangle> mapped;
  for (auto t : d.triangles()) {
    for (int& v : t)
      v = perm[v];
    std::rotate(t.begin(), std::min_element(t.begin(), t.end()), t.end());
    mapped.push_back(t);
  }
  std::sort(mapped.begin(), mapped.end());
  EXPECT_EQ(mapped, first);
}

INSTANTIATE_TEST_SUITE_P(Delaunay2D, SquareLattice, testing::Values(0.1, 0.25, 1.0));

TEST(Delaunay2D, SmallIntegerPointsWithHeavyDegeneracy)
{
  // Random distinct points of a 6 x 6 integer grid: many exactly collinear and cocircular subsets,
  // all decided exactly.
  std::mt19937 rng(9);
  Delaunay2D d;
  for (int rep = 0; rep < 40; ++rep) {
    std::vector<int> cells(36);
    std::iota(cells.begin(), cells.end(), 0);
    std::shuffle(cells.begin(), cells.end(), rng);
    const int n = 3 + rep % 30;
    Eigen::Matrix2Xd p(2, n);
    for (int i = 0; i < n; ++i)
      p.col(i) = Eigen::Vector2d(cells[i] % 6, cells[i] / 6);
    SCOPED_TRACE(rep);
    ASSERT_TRUE(d.compute(p));
    if (d.triangles().empty()) { // only when all points are collinear
      for (int i = 2; i < n; ++i)
        EXPECT_EQ(cross(p.col(0), p.col(1), p.col(i)), 0.0);
      continue;
    }
    expectValidDelaunay(p, d, 0.0);
  }
}

TEST(Delaunay2D, HexagonalLatticeHasEquilateralTriangles)
{
  // The triangular lattice has a unique Delaunay triangulation: all triangles equilateral.
  const double h = 0.3; // y = h sqrt(3)/2 j is inexact: rim points are collinear only up to rounding
  std::vector<Eigen::Vector2d> pts;
  for (int i = -6; i <= 6; ++i)
    for (int j = -6; j <= 6; ++j) {
      const Eigen::Vector2d v(h * (i + 0.5 * j), h * std::sqrt(3.0) / 2.0 * j);
      if (v.norm() <= 5.0 * h + 1e-9)
        pts.push_back(v);
    }
  Eigen::Matrix2Xd p(2, pts.size());
  for (std::size_t i = 0; i < pts.size(); ++i)
    p.col(i) = pts[i];
  Delaunay2D d;
  ASSERT_TRUE(d.compute(p));
  expectValidDelaunay(p, d, 1e-9, false);
  int equilateral = 0;
  for (const auto& t : d.triangles()) {
    const double a = (p.col(t[0]) - p.col(t[1])).norm(), b = (p.col(t[1]) - p.col(t[2])).norm(),
                 c = (p.col(t[2]) - p.col(t[0])).norm();
    equilateral += std::abs(a - h) < 1e-12 && std::abs(b - h) < 1e-12 && std::abs(c - h) < 1e-12;
  }
  // Only hull triangles may be non-equilateral (the disk cut leaves a ragged rim).
  EXPECT_GT(equilateral, static_cast<int>(d.triangles().size()) * 3 / 4);
}

TEST(Delaunay2D, AllCocircular)
{
  const int n = 48;
  Eigen::Matrix2Xd p(2, n);
  for (int i = 0; i < n; ++i)
    p.col(i) = Eigen::Vector2d(std::cos(2.0 * M_PI * i / n), std::sin(2.0 * M_PI * i / n));
  Delaunay2D d;
  ASSERT_TRUE(d.compute(p));
  EXPECT_EQ(static_cast<int>(d.triangles().size()), n - 2);
  EXPECT_EQ(d.hullSize(), n);
  expectValidDelaunay(p, d, 1e-9);
}

TEST(Delaunay2D, CollinearBoundaryPointsAreVertices)
{
  // A 5 x 2 rectangle of points, plus a point on each long side's middle already included:
  // collinear hull points must all be used (h counts them).
  Eigen::Matrix2Xd p(2, 12);
  for (int i = 0; i < 6; ++i) {
    p.col(i) = Eigen::Vector2d(i, 0.0);
    p.col(6 + i) = Eigen::Vector2d(i + 0.5, 1.0);
  }
  Delaunay2D d;
  ASSERT_TRUE(d.compute(p));
  expectValidDelaunay(p, d, 1e-9);
  EXPECT_EQ(d.hullSize(), 12);
  EXPECT_EQ(static_cast<int>(d.triangles().size()), 10);
}

TEST(Delaunay2D, CollinearStartThenOffLine)
{
  // The first points in sorted order are collinear: exercises the out-of-order insertions.
  Eigen::Matrix2Xd p(2, 7);
  p << 0, 0, 0, 0, 0, 1, 2, 0, 1, 2, 3, 4, 2, 1;
  Delaunay2D d;
  ASSERT_TRUE(d.compute(p));
  expectValidDelaunay(p, d, 1e-9);
}

TEST(Delaunay2D, DegenerateInput)
{
  Delaunay2D d;
  EXPECT_TRUE(d.compute(Eigen::Matrix2Xd(2, 0)));
  EXPECT_TRUE(d.triangles().empty());
  Eigen::Matrix2Xd two(2, 2);
  two << 0, 1, 0, 1;
  EXPECT_TRUE(d.compute(two));
  EXPECT_TRUE(d.triangles().empty());
  Eigen::Matrix2Xd line(2, 6);
  line << 0, 1, 2, 3, 4, 5, 0, 2, 4, 6, 8, 10;
  EXPECT_TRUE(d.compute(line));
  EXPECT_TRUE(d.triangles().empty());
  EXPECT_EQ(d.hullSize(), 0);
  // Duplicates: the first occurrence is kept, the copies are counted and in no triangle.
  Eigen::Matrix2Xd dup(2, 6);
  dup << 0, 1, 0, 1, 0, 0, 0, 0, 1, 0, 1, 0;
  ASSERT_TRUE(d.compute(dup));
  EXPECT_EQ(d.duplicateCount(), 3);
  EXPECT_EQ(d.triangles(), (std::vector<Delaunay2D::Triangle>{{0, 1, 2}}));
  // Non-finite input is an error, and leaves an empty result.
  Eigen::Matrix2Xd bad = dup;
  bad(1, 3) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(d.compute(bad));
  EXPECT_TRUE(d.triangles().empty());
}

TEST(Delaunay2D, BlockOfAnEigenMatrix)
{
  // compute() takes an Eigen::Ref: a block of a larger scratch matrix works without a copy.
  Eigen::Matrix2Xd scratch = Eigen::Matrix2Xd::Zero(2, 10);
  scratch.leftCols(4) << 0, 1, 1, 0, 0, 0, 1, 1;
  Delaunay2D d;
  ASSERT_TRUE(d.compute(scratch.leftCols(4)));
  EXPECT_EQ(d.triangles().size(), 2u);
  EXPECT_EQ(d.hullSize(), 4);
}

} // namespace
