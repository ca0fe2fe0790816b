/*
 * Tests of VoronoiAreaEstimation: analytic lattices and spheres, invariances, degenerate input.
 * All clouds are generated here (no data files).
 */
#include "support/scratch_directory.h"

#include <pcl_pbmh/voronoi_area.h>

#include <pcl/common/transforms.h>
#include <pcl/io/pcd_io.h>
#include <pcl/search/kdtree.h>
#include <pcl/point_types.h>

#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <memory>
#include <string>
#include <numeric>
#include <random>
#include <vector>

namespace {

using Cloud = pcl::PointCloud<pcl::PointXYZ>;
using Areas = pcl::PointCloud<pcl_pbmh::PointVoronoiArea>;
using Estimator = pcl_pbmh::VoronoiAreaEstimation<pcl::PointXYZ, pcl::Normal>;
using pcl_pbmh::CellStatus;
using pcl_pbmh::InvalidCellPolicy;

// ----- local cloud generators -----

Cloud::Ptr
fibonacciSphere(int n, double radius = 1.0)
{
  Cloud::Ptr c(new Cloud);
  const double golden = M_PI * (3.0 - std::sqrt(5.0));
  for (int i = 0; i < n; ++i) {
    const double z = 1.0 - (2.0 * i + 1.0) / n;
    const double r = std::sqrt(1.0 - z * z);
    const double phi = golden * i;
    c->push_back(pcl::PointXYZ(static_cast<float>(radius * r * std::cos(phi)),
                               static_cast<float>(radius * r * std::sin(phi)),
                               static_cast<float>(radius * z)));
  }
  return c;
}

Cloud::Ptr
randomSphere(int n, std::uint64_t seed, double quantum = 0.0)
{
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g;
  Cloud::Ptr c(new Cloud);
  for (int i = 0; i < n; ++i) {
    Eigen::Vector3d p(g(rng), g(rng), g(rng));
    p.normalize();
    if (quantum > 0.0)
      for (int k = 0; k < 3; ++k)
        p(k) = std::round(p(k) / quantum) * quantum;
    c->push_back(pcl::PointXYZ(static_cast<float>(p.x()), static_cast<float>(p.y()),
                               static_cast<float>(p.z())));
  }
  return c;
}

Cloud::Ptr
randomSquare(int n, std::uint64_t seed)
{
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  Cloud::Ptr c(new Cloud);
  for (int i = 0; i < n; ++i)
    c->push_back(pcl::PointXYZ(static_cast<float>(u(rng)), static_cast<float>(u(rng)), 0.0f));
  return c;
}

Eigen::Matrix3d
randomRotation(std::mt19937_64& rng)
{
  std::normal_distribution<double> g;
  Eigen::Quaterniond q(g(rng), g(rng), g(rng), g(rng));
  q.normalize();
  return q.toRotationMatrix();
}

// Round to a multiple of 2^-bits: lattice vectors and origin made of such numbers give points
// o + i a + j b that float represents exactly, so the cloud is an exact lattice in a rotated plane.
double
dyadic(double x, int bits = 17)
{
  return std::ldexp(std::round(std::ldexp(x, bits)), -bits);
}

Eigen::Vector3d
dyadic(const Eigen::Vector3d& v)
{
  return Eigen::Vector3d(dyadic(v.x()), dyadic(v.y()), dyadic(v.z()));
}

struct Lattice
{
  Cloud::Ptr cloud{new Cloud};
  std::vector<bool> boundary;    // on the hull of the patch
  std::vector<bool> interior;    // all lattice neighbours present
  double cell_area = 0.0;        // |a x b| of the (exact) lattice
  double hull_area = 0.0;
};

// n x n patch of a square lattice of spacing h in a random plane.
Lattice
squareLattice(int n, double h, std::uint64_t seed)
{
  std::mt19937_64 rng(seed);
  const Eigen::Matrix3d R = randomRotation(rng);
  std::uniform_real_distribution<double> u(-3.0, 3.0);
  const Eigen::Vector3d a = dyadic(R.col(0) * h), b = dyadic(R.col(1) * h);
  const Eigen::Vector3d o = dyadic(Eigen::Vector3d(u(rng), u(rng), u(rng)));
  Lattice L;
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      const Eigen::Vector3d p = o + i * a + j * b;
      L.cloud->push_back(pcl::PointXYZ(float(p.x()), float(p.y()), float(p.z())));
      EXPECT_EQ(double(float(p.x())), p.x());
      const bool edge = i == 0 || j == 0 || i == n - 1 || j == n - 1;
      L.boundary.push_back(edge);
      L.interior.push_back(!edge);
    }
  L.cell_area = a.cross(b).norm();
  L.hull_area = (n - 1) * (n - 1) * L.cell_area;
  return L;
}

// Hexagon-shaped patch (axial radius R) of a hexagonal lattice of spacing h in a random plane.
Lattice
hexLattice(int R, double h, std::uint64_t seed)
{
  std::mt19937_64 rng(seed);
  const Eigen::Matrix3d Q = randomRotation(rng);
  std::uniform_real_distribution<double> u(-3.0, 3.0);
  const Eigen::Vector3d a = dyadic(Q * Eigen::Vector3d(h, 0, 0));
  const Eigen::Vector3d b = dyadic(Q * Eigen::Vector3d(0.5 * h, 0.5 * std::sqrt(3.0) * h, 0));
  const Eigen::Vector3d o = dyadic(Eigen::Vector3d(u(rng), u(rng), u(rng)));
  Lattice L;
  for (int i = -R; i <= R; ++i)
    for (int j = -R; j <= R; ++j) {
      const int k = -i - j;
      const int ring = std::max({std::abs(i), std::abs(j), std::abs(k)});
      if (ring > R)
        continue;
      const Eigen::Vector3d p = o + i * a + j * b;
      L.cloud->push_back(pcl::PointXYZ(float(p.x()), float(p.y()), float(p.z())));
      L.boundary.push_back(ring == R);
      L.interior.push_back(ring < R);
    }
  L.cell_area = a.cross(b).norm();
  return L;
}

struct AreaRun
{
  Areas areas;
  Estimator::StatusCounts counts{};
  double total = 0.0;
  pcl::PointCloud<pcl::Normal>::ConstPtr normals;
};

AreaRun
run(const Cloud::Ptr& cloud, InvalidCellPolicy policy = InvalidCellPolicy::kCloseAtSite,
    unsigned threads = 2, int k = 16, int max_k = 256)
{
  Estimator est;
  est.setInputCloud(cloud);
  est.setInvalidCellPolicy(policy);
  est.setNumberOfThreads(threads);
  est.setKSearch(k);
  est.setMaxNeighbours(max_k);
  AreaRun r;
  est.compute(r.areas);
  r.counts = est.getStatusCounts();
  r.total = est.getTotalArea();
  r.normals = est.getNormals();
  return r;
}

std::size_t
count(const AreaRun& r, CellStatus s)
{
  return r.counts[static_cast<int>(s)];
}

Cloud::Ptr
transformed(const Cloud::Ptr& in, const Eigen::Matrix3d& R, const Eigen::Vector3d& t, double s)
{
  Cloud::Ptr out(new Cloud);
  for (const auto& p : *in) {
    const Eigen::Vector3d q = s * (R * Eigen::Vector3d(p.x, p.y, p.z)) + t;
    out->push_back(pcl::PointXYZ(float(q.x()), float(q.y()), float(q.z())));
  }
  return out;
}

} // namespace

// ---------------------------------------------------------------- lattices

TEST(VoronoiArea, SquareLatticeInRandomPlanes)
{
  for (std::uint64_t seed = 1; seed <= 3; ++seed) {
    const Lattice L = squareLattice(24, 0.37 * seed, seed);
    const AreaRun r = run(L.cloud);
    ASSERT_EQ(r.areas.size(), L.cloud->size());
    for (std::size_t i = 0; i < r.areas.size(); ++i) {
      const auto& o = r.areas[i];
      if (L.interior[i]) {
        ASSERT_EQ(o.status, int(CellStatus::kValid)) << i;
        ASSERT_NEAR(o.area / L.cell_area, 1.0, 1e-9) << i;
        ASSERT_EQ(o.multiplicity, 1);
        // Farthest vertex: half the diagonal of the cell.
        ASSERT_NEAR(o.sampling_radius, std::sqrt(0.5 * L.cell_area), 1e-6 * 0.37 * seed);
      }
      if (L.boundary[i]) {
        ASSERT_EQ(o.status, int(CellStatus::kOpen)) << i;
        ASSERT_TRUE(std::isnan(o.sampling_radius));
      }
    }
    EXPECT_EQ(count(r, CellStatus::kOpen), 4u * 23u);
    // Closing open cells at the site gives half cells on edges and quarter cells at corners:
    // the total is the hull area (up to the 1e-5 non-orthogonality of the float lattice).
    EXPECT_NEAR(r.total / L.hull_area, 1.0, 1e-4);
  }
}

TEST(VoronoiArea, HexagonalLatticeInRandomPlanes)
{
  for (std::uint64_t seed = 11; seed <= 13; ++seed) {
    const Lattice L = hexLattice(9, 0.05 * (seed - 10), seed);
    const AreaRun r = run(L.cloud);
    std::size_t n_boundary = 0;
    for (std::size_t i = 0; i < r.areas.size(); ++i) {
      const auto& o = r.areas[i];
      if (L.interior[i]) {
        ASSERT_EQ(o.status, int(CellStatus::kValid)) << i;
        ASSERT_NEAR(o.area / L.cell_area, 1.0, 1e-9) << i;
      }
      else {
        ++n_boundary;
        ASSERT_EQ(o.status, int(CellStatus::kOpen)) << i;
      }
    }
    EXPECT_EQ(n_boundary, 6u * 9u);
    EXPECT_EQ(count(r, CellStatus::kValid), r.areas.size() - n_boundary);
  }
}

// ---------------------------------------------------------------- spheres

TEST(VoronoiArea, FibonacciSphereTotalArea)
{
  const AreaRun r = run(fibonacciSphere(4000));
  EXPECT_NEAR(r.total / (4.0 * M_PI), 1.0, 2e-3);
  EXPECT_EQ(count(r, CellStatus::kValid), 4000u);
  EXPECT_TRUE(r.areas.is_dense);
  // Estimated normals are radial.
  const Cloud::Ptr c = fibonacciSphere(4000);
  for (std::size_t i = 0; i < r.normals->size(); i += 97) {
    const auto& n = (*r.normals)[i];
    const auto& p = (*c)[i];
    EXPECT_GT(std::abs(n.normal_x * p.x + n.normal_y * p.y + n.normal_z * p.z), 0.999f);
  }
}

TEST(VoronoiArea, NeighbourhoodsFarFromFlatAreMeasured)
{
  // Surface variation of the PCA neighbourhoods, median: small for the default k, ~0.05 for a
  // radius of a hemisphere (areas still right), 1/3 for a radius spanning the whole sphere (the
  // normals are arbitrary, the total area 41 % high): above kCurvedNeighbourhoodVariation.
  const Cloud::Ptr c = fibonacciSphere(4000);
  const auto variation = [&](double radius, double* total) {
    Estimator est;
    est.setInputCloud(c);
    if (radius > 0.0)
      est.setRadiusSearch(radius);
    Areas out;
    est.compute(out);
    *total = est.getTotalArea();
    return est.getMedianSurfaceVariation();
  };
  double total = 0.0;
  const double by_k = variation(0.0, &total);
  EXPECT_LT(by_k, 0.01);
  EXPECT_NEAR(total, 4.0 * M_PI, 0.002 * 4.0 * M_PI);
  const double hemisphere = variation(1.0, &total);
  EXPECT_LT(hemisphere, pcl_pbmh::kCurvedNeighbourhoodVariation);
  EXPECT_GT(hemisphere, 10.0 * by_k);
  EXPECT_NEAR(total, 4.0 * M_PI, 0.002 * 4.0 * M_PI);
  const double whole = variation(2.5, &total);
  EXPECT_GT(whole, pcl_pbmh::kCurvedNeighbourhoodVariation);
  EXPECT_NEAR(whole, 1.0 / 3.0, 0.01);
  EXPECT_GT(total, 1.2 * 4.0 * M_PI);
  // Given normals: nothing estimated, nothing measured.
  Estimator with_normals;
  with_normals.setInputCloud(c);
  pcl::PointCloud<pcl::Normal>::Ptr radial(new pcl::PointCloud<pcl::Normal>);
  for (const auto& p : *c)
    radial->push_back(pcl::Normal(p.x, p.y, p.z));
  with_normals.setInputNormals(radial);
  Areas out;
  with_normals.compute(out);
  EXPECT_TRUE(std::isnan(with_normals.getMedianSurfaceVariation()));
}

TEST(VoronoiArea, MostCellsInvalidAreWarnedByTheLibrary)
{
  // A search radius below the spacing: every point isolated, every area a substitute (0 here, as
  // no point has a scale). Before, compute() said nothing; the tools warned, a library user did not
  // learn it until PointLaplacian failed. The default k on the same cloud: no warning.
  const Cloud::Ptr c = fibonacciSphere(1000);
  const auto warning_of = [&](double radius, Estimator& est) {
    est.setInputCloud(c);
    if (radius > 0.0)
      est.setRadiusSearch(radius);
    Areas out;
    testing::internal::CaptureStderr();
    est.compute(out);
    return testing::internal::GetCapturedStderr();
  };
  Estimator tiny;
  const std::string tiny_warning = warning_of(1e-6, tiny);
  EXPECT_EQ(tiny.getStatusCounts()[static_cast<int>(CellStatus::kIsolated)], c->size());
  EXPECT_EQ(pcl_pbmh::invalidCellCount(tiny.getStatusCounts()), c->size());
  EXPECT_NE(tiny_warning.find("1000 of 1000 finite points have no valid Voronoi cell (1000 of them isolated"),
            std::string::npos)
      << tiny_warning;
  EXPECT_NE(tiny_warning.find("the search radius is below the point spacing"), std::string::npos) << tiny_warning;
  Estimator by_k;
  const std::string by_k_warning = warning_of(0.0, by_k);
  EXPECT_EQ(pcl_pbmh::invalidCellCount(by_k.getStatusCounts()), 0u);
  EXPECT_EQ(by_k_warning.find("no valid Voronoi cell"), std::string::npos) << by_k_warning;
}

TEST(VoronoiArea, ScanLinesFarDenserThanTheirSpacingGetTheirNormals)
{
  // A flat patch scanned in lines: 30 lines 1/30 apart, points 10x denser along each line. The 16
  // nearest points of every point lie on its own line, so their PCA left the normal anywhere about
  // the line: 96 % of the normals came out 90 degrees off (measured with the areas tool), and the
  // operator built on them was wrong. The PCA neighbourhood now widens until it spans two
  // directions: every normal is the plane's.
  Cloud::Ptr c(new Cloud);
  for (int line = 0; line < 30; ++line)
    for (int k = 0; k <= 300; ++k)
      c->push_back(pcl::PointXYZ(k / 300.0f, (line + 0.5f) / 30.0f, 0.0f));
  Estimator est;
  est.setInputCloud(c);
  Areas out;
  est.compute(out);
  const auto normals = est.getNormals();
  ASSERT_EQ(normals->size(), c->size());
  std::size_t off = 0;
  for (const auto& n : *normals)
    off += std::abs(n.normal_z) < std::cos(1.0 * M_PI / 180.0) ? 1 : 0;
  EXPECT_EQ(off, 0u);
  // Interior cells: 1/300 x 1/30 each (exact for this lattice).
  std::size_t interior = 0;
  for (std::size_t i = 0; i < c->size(); ++i) {
    const auto& p = (*c)[i];
    if (p.x > 0.05f && p.x < 0.95f && p.y > 0.05f && p.y < 0.95f) {
      ++interior;
      EXPECT_NEAR(out[i].area, 1.0 / 9000.0, 1e-9) << i;
    }
  }
  EXPECT_GT(interior, 6000u);
}

TEST(VoronoiArea, RandomSphereTotalAreaAndCertification)
{
  const AreaRun r = run(randomSphere(16000, 7));
  EXPECT_NEAR(r.total / (4.0 * M_PI), 1.0, 5e-3);
  EXPECT_EQ(count(r, CellStatus::kUncertified), 0u);
  EXPECT_EQ(count(r, CellStatus::kOpen), 0u);
  EXPECT_EQ(count(r, CellStatus::kValid) + count(r, CellStatus::kSlim), 16000u);
}

TEST(VoronoiArea, DistancePreservingPlacementIsLessBiasedOnSpheres)
{
  for (int n : {1000, 4000}) {
    const Cloud::Ptr c = fibonacciSphere(n);
    Estimator est;
    est.setInputCloud(c);
    Areas out;
    est.setTangentProjection(pcl_pbmh::TangentProjection::kOrthogonal);
    est.compute(out);
    const double ortho = est.getTotalArea() / (4.0 * M_PI) - 1.0;
    est.setTangentProjection(pcl_pbmh::TangentProjection::kDistancePreserving);
    est.compute(out);
    const double dp = est.getTotalArea() / (4.0 * M_PI) - 1.0;
    // The orthogonal projection shortens neighbour distances (cells too small): negative bias.
    EXPECT_LT(ortho, 0.0);
    EXPECT_LT(std::abs(dp), std::abs(ortho)) << n;
    EXPECT_LT(std::abs(ortho), 5e-3);
  }
}

TEST(VoronoiArea, FixedNeighbourhoodLikeThePaperIsBiased)
{
  // With exactly 16 neighbours and the paper's mean fill, large cells are the ones that fail
  // certification and get replaced by the (smaller) mean: a negative bias. Certified cells fix it.
  const Cloud::Ptr c = randomSphere(16000, 8);
  const AreaRun paper = run(c, InvalidCellPolicy::kMeanOfValid, 2, 16, 16);
  const AreaRun certified = run(c, InvalidCellPolicy::kMeanOfValid, 2, 16, 256);
  const double bias_paper = paper.total / (4.0 * M_PI) - 1.0;
  const double bias_cert = certified.total / (4.0 * M_PI) - 1.0;
  EXPECT_GT(count(paper, CellStatus::kUncertified), 0u);
  EXPECT_LT(bias_paper, 0.0);
  EXPECT_LT(std::abs(bias_cert), 5e-3);
  EXPECT_LT(std::abs(bias_cert), std::abs(bias_paper));
}

// ---------------------------------------------------------------- policies

TEST(VoronoiArea, PoliciesOnASquareWithBoundary)
{
  // Flat square lattice: close-at-site is exact, the paper's mean fill over-counts the boundary.
  const Lattice L = squareLattice(21, 0.05, 5);
  const AreaRun mean = run(L.cloud, InvalidCellPolicy::kMeanOfValid);
  const AreaRun disc = run(L.cloud, InvalidCellPolicy::kClipToDisc);
  const AreaRun site = run(L.cloud, InvalidCellPolicy::kCloseAtSite);
  const double bm = mean.total / L.hull_area - 1.0, bd = disc.total / L.hull_area - 1.0,
               bs = site.total / L.hull_area - 1.0;
  EXPECT_NEAR(bs, 0.0, 1e-4);
  EXPECT_GT(std::abs(bm), 10.0 * std::abs(bs));
  EXPECT_GT(std::abs(bd), 10.0 * std::abs(bs));

  // Random sampling of the unit square: the default is at least as good as the paper's fill.
  // (All policies over-count here, by about 3 %: certified cells of points near the boundary are
  // exact Voronoi cells and reach outside the square; see docs/VORONOI_AREA.md.)
  const Cloud::Ptr sq = randomSquare(4000, 9);
  const AreaRun rm = run(sq, InvalidCellPolicy::kMeanOfValid);
  const AreaRun rs = run(sq, InvalidCellPolicy::kCloseAtSite);
  EXPECT_GT(count(rs, CellStatus::kOpen), 0u);
  EXPECT_LT(std::abs(rs.total - 1.0), std::abs(rm.total - 1.0));
  EXPECT_LT(std::abs(rs.total - 1.0), 0.04);
}

TEST(VoronoiArea, DefaultPolicyIsCloseAtSite)
{
  Estimator est;
  EXPECT_EQ(est.getInvalidCellPolicy(), InvalidCellPolicy::kCloseAtSite);
  EXPECT_EQ(est.getMaxNeighbours(), 256);
}

// ---------------------------------------------------------------- invariances

TEST(VoronoiArea, TranslationFarFromOriginIsExact)
{
  // Coordinates on a 2^-12 grid, shifted by 1024: float represents both clouds exactly, so every
  // double offset is the same and the areas must agree to rounding.
  const Cloud::Ptr c = randomSphere(4000, 21, std::ldexp(1.0, -12));
  const Cloud::Ptr t =
      transformed(c, Eigen::Matrix3d::Identity(), Eigen::Vector3d(1024.0, -2048.0, 512.0), 1.0);
  const AreaRun a = run(c), b = run(t);
  ASSERT_EQ(a.areas.size(), b.areas.size());
  for (std::size_t i = 0; i < a.areas.size(); ++i) {
    ASSERT_EQ(a.areas[i].status, b.areas[i].status);
    ASSERT_NEAR(b.areas[i].area / a.areas[i].area, 1.0, 1e-12) << i;
  }
}

TEST(VoronoiArea, ScalingScalesAreasBySquare)
{
  const Cloud::Ptr c = randomSphere(4000, 22);
  const AreaRun a = run(c);
  // Power of two: exact in float, so exact in the result.
  const AreaRun b = run(transformed(c, Eigen::Matrix3d::Identity(), Eigen::Vector3d::Zero(), 8.0));
  // General factor: float rounding of the input only.
  const AreaRun d = run(transformed(c, Eigen::Matrix3d::Identity(), Eigen::Vector3d::Zero(), 3.7));
  for (std::size_t i = 0; i < a.areas.size(); ++i) {
    ASSERT_NEAR(b.areas[i].area / (64.0 * a.areas[i].area), 1.0, 1e-12) << i;
    ASSERT_NEAR(d.areas[i].area / (3.7 * 3.7 * a.areas[i].area), 1.0, 1e-4) << i;
    ASSERT_NEAR(b.areas[i].sampling_radius / (8.0 * a.areas[i].sampling_radius), 1.0, 1e-12);
  }
  EXPECT_NEAR(d.total / (3.7 * 3.7 * a.total), 1.0, 1e-6);
}

TEST(VoronoiArea, RotationInvariance)
{
  const Cloud::Ptr c = randomSphere(4000, 23);
  const AreaRun a = run(c);
  // Quarter turn about z is exact in float.
  Eigen::Matrix3d quarter;
  quarter << 0, -1, 0, 1, 0, 0, 0, 0, 1;
  const AreaRun b = run(transformed(c, quarter, Eigen::Vector3d::Zero(), 1.0));
  std::mt19937_64 rng(5);
  const AreaRun d = run(transformed(c, randomRotation(rng), Eigen::Vector3d::Zero(), 1.0));
  for (std::size_t i = 0; i < a.areas.size(); ++i) {
    ASSERT_NEAR(b.areas[i].area / a.areas[i].area, 1.0, 1e-9) << i;
    // float rounding of the rotated input moves cells by ~1e-7 h; a few cells with a nearly
    // degenerate vertex react more (measured max 1.7e-4).
    ASSERT_NEAR(d.areas[i].area / a.areas[i].area, 1.0, 1e-3) << i;
  }
  EXPECT_NEAR(d.total / a.total, 1.0, 1e-7);
}

TEST(VoronoiArea, PointOrderInvariance)
{
  const Cloud::Ptr c = randomSphere(4000, 24);
  std::vector<int> perm(c->size());
  std::iota(perm.begin(), perm.end(), 0);
  std::mt19937_64 rng(3);
  std::shuffle(perm.begin(), perm.end(), rng);
  Cloud::Ptr p(new Cloud);
  for (int i : perm)
    p->push_back((*c)[i]);
  const AreaRun a = run(c), b = run(p);
  for (std::size_t t = 0; t < perm.size(); ++t) {
    ASSERT_EQ(b.areas[t].status, a.areas[perm[t]].status);
    ASSERT_NEAR(b.areas[t].area / a.areas[perm[t]].area, 1.0, 1e-12) << t;
  }
}

TEST(VoronoiArea, BitIdenticalForAnyThreadCount)
{
  const Cloud::Ptr c = randomSphere(6000, 25);
  const AreaRun a = run(c, InvalidCellPolicy::kCloseAtSite, 1);
  const AreaRun b = run(c, InvalidCellPolicy::kCloseAtSite, 2);
  const AreaRun d = run(c, InvalidCellPolicy::kCloseAtSite, 3);
  ASSERT_EQ(a.areas.size(), b.areas.size());
  for (std::size_t i = 0; i < a.areas.size(); ++i) {
    ASSERT_EQ(std::memcmp(&a.areas[i].area, &b.areas[i].area, sizeof(double)), 0) << i;
    ASSERT_EQ(std::memcmp(&a.areas[i].area, &d.areas[i].area, sizeof(double)), 0) << i;
    ASSERT_EQ(std::memcmp(&a.areas[i].sampling_radius, &b.areas[i].sampling_radius, sizeof(double)), 0);
    ASSERT_EQ(a.areas[i].status, b.areas[i].status);
  }
  EXPECT_EQ(std::memcmp(&a.total, &b.total, sizeof(double)), 0);
  // Also with open cells, duplicates and the second pass (a square with boundary).
  const Cloud::Ptr sq = randomSquare(3000, 26);
  sq->push_back((*sq)[10]);
  const AreaRun e = run(sq, InvalidCellPolicy::kClipToDisc, 1), f = run(sq, InvalidCellPolicy::kClipToDisc, 2);
  for (std::size_t i = 0; i < e.areas.size(); ++i)
    ASSERT_EQ(std::memcmp(&e.areas[i].area, &f.areas[i].area, sizeof(double)), 0) << i;
}

// ---------------------------------------------------------------- degenerate input

TEST(VoronoiArea, NaNPointsDoNotDisturbNeighbours)
{
  const Cloud::Ptr c = randomSphere(3000, 31);
  Cloud::Ptr d(new Cloud(*c));
  const float nan = std::numeric_limits<float>::quiet_NaN();
  std::vector<int> nan_rows;
  for (int i = 0; i < 50; ++i) {
    const int at = (i * 61) % static_cast<int>(d->size());
    d->insert(d->begin() + at, pcl::PointXYZ(nan, nan, nan));
  }
  d->is_dense = false;
  const AreaRun a = run(c), b = run(d);
  EXPECT_FALSE(b.areas.is_dense);
  EXPECT_EQ(count(b, CellStatus::kNonFinite), 50u);
  std::size_t k = 0;
  for (std::size_t i = 0; i < d->size(); ++i) {
    if (!std::isfinite((*d)[i].x)) {
      EXPECT_TRUE(std::isnan(b.areas[i].area));
      EXPECT_TRUE(std::isnan(b.areas[i].sampling_radius));
      EXPECT_EQ(b.areas[i].status, int(CellStatus::kNonFinite));
      continue;
    }
    ASSERT_NEAR(b.areas[i].area / a.areas[k].area, 1.0, 1e-12) << i;
    ++k;
  }
  EXPECT_NEAR(b.total / a.total, 1.0, 1e-12);
}

TEST(VoronoiArea, DuplicatesShareTheirCell)
{
  const Cloud::Ptr c = randomSphere(3000, 32);
  Cloud::Ptr d(new Cloud(*c));
  // Exact duplicates of every 20th point, a triple, and near-duplicates a few ulps away.
  for (std::size_t i = 0; i < c->size(); i += 20)
    d->push_back((*c)[i]);
  d->push_back((*c)[5]);
  d->push_back((*c)[5]);
  for (std::size_t i = 7; i < c->size(); i += 50) {
    pcl::PointXYZ q = (*c)[i];
    q.x = std::nextafter(std::nextafter(q.x, 2.0f), 2.0f);
    d->push_back(q);
  }
  const AreaRun a = run(c), b = run(d);
  for (std::size_t i = 0; i < d->size(); ++i) {
    ASSERT_GT(b.areas[i].area, 0.0) << i;
    ASSERT_EQ(b.areas[i].status, int(CellStatus::kValid)) << i;
  }
  EXPECT_EQ(b.areas[5].multiplicity, 3);
  EXPECT_EQ(b.areas[20].multiplicity, 2);
  EXPECT_EQ(b.areas[7].multiplicity, 2);
  EXPECT_EQ(b.areas[8].multiplicity, 1);
  // Each cluster's members share the original cell (normals of the neighbours change slightly
  // because a duplicate occupies a PCA slot, hence the loose tolerance).
  EXPECT_NEAR(3.0 * b.areas[5].area / a.areas[5].area, 1.0, 1e-3);
  EXPECT_NEAR(2.0 * b.areas[20].area / a.areas[20].area, 1.0, 1e-3);
  EXPECT_EQ(b.areas[3001].multiplicity, 2); // the copy of point 20
  EXPECT_NEAR(b.areas[20].area / b.areas[3001].area, 1.0, 1e-12);
  EXPECT_NEAR(b.total / a.total, 1.0, 1e-4); // no doubled area
}

TEST(VoronoiArea, ChainOfNearDuplicatesIsOneCluster)
{
  const Cloud::Ptr c = randomSphere(3000, 33);
  Estimator probe;
  probe.setInputCloud(c);
  Areas tmp;
  probe.compute(tmp);
  const double tol = probe.getDuplicateDistance();
  ASSERT_GT(tol, 0.0);
  Cloud::Ptr d(new Cloud(*c));
  // Four points 0.6 tol apart along x: neighbours merge, the ends are 1.8 tol apart.
  const pcl::PointXYZ base = (*c)[100];
  for (int k = 1; k <= 3; ++k) {
    pcl::PointXYZ q = base;
    q.x = static_cast<float>(base.x + 0.6 * tol * k);
    d->push_back(q);
  }
  const AreaRun b = run(d);
  EXPECT_EQ(b.areas[100].multiplicity, 4);
  for (std::size_t i = 3000; i < 3003; ++i)
    EXPECT_EQ(b.areas[i].multiplicity, 4);
  const AreaRun a = run(c);
  EXPECT_NEAR(4.0 * b.areas[100].area / a.areas[100].area, 1.0, 1e-3);
  EXPECT_NEAR(b.total / a.total, 1.0, 1e-4);
}

TEST(VoronoiArea, TinyClouds)
{
  for (int n = 1; n <= 3; ++n) {
    Cloud::Ptr c(new Cloud);
    for (int i = 0; i < n; ++i)
      c->push_back(pcl::PointXYZ(0.3f * i, 0.1f * i * i, 0.0f));
    for (auto policy : {InvalidCellPolicy::kMeanOfValid, InvalidCellPolicy::kClipToDisc,
                        InvalidCellPolicy::kCloseAtSite}) {
      const AreaRun r = run(c, policy);
      ASSERT_EQ(r.areas.size(), static_cast<std::size_t>(n));
      for (const auto& o : r.areas) {
        EXPECT_TRUE(std::isfinite(o.area));
        if (n == 1) {
          EXPECT_EQ(o.status, int(CellStatus::kIsolated));
          EXPECT_EQ(o.area, 0.0); // no length scale at all
        }
        else {
          EXPECT_EQ(o.status, int(CellStatus::kOpen));
          EXPECT_GT(o.area, 0.0);
        }
      }
    }
  }
}

TEST(VoronoiArea, CollinearAndCoincidentPoints)
{
  Cloud::Ptr line(new Cloud);
  for (int i = 0; i < 30; ++i)
    line->push_back(pcl::PointXYZ(0.1f * i, 0.2f * i, -0.05f * i));
  const AreaRun r = run(line);
  for (const auto& o : r.areas) {
    EXPECT_EQ(o.status, int(CellStatus::kOpen));
    EXPECT_TRUE(std::isfinite(o.area));
    EXPECT_GT(o.area, 0.0);
  }
  Cloud::Ptr same(new Cloud);
  for (int i = 0; i < 40; ++i)
    same->push_back(pcl::PointXYZ(1.0f, 2.0f, 3.0f));
  const AreaRun s = run(same);
  for (const auto& o : s.areas) {
    EXPECT_EQ(o.status, int(CellStatus::kIsolated));
    EXPECT_EQ(o.multiplicity, 40);
    EXPECT_EQ(o.area, 0.0);
  }
}

TEST(VoronoiArea, GivenNormalsAndNaNNormals)
{
  const Cloud::Ptr c = fibonacciSphere(2000);
  pcl::PointCloud<pcl::Normal>::Ptr n(new pcl::PointCloud<pcl::Normal>);
  for (const auto& p : *c)
    n->push_back(pcl::Normal(p.x, p.y, p.z));
  (*n)[10].normal_x = std::numeric_limits<float>::quiet_NaN();
  (*n)[11] = pcl::Normal(0, 0, 0);
  Estimator est;
  est.setInputCloud(c);
  est.setInputNormals(n);
  Areas out;
  est.compute(out);
  ASSERT_EQ(out.size(), c->size());
  EXPECT_EQ(est.getRecomputedNormalCount(), 2u);
  EXPECT_NEAR(est.getTotalArea() / (4.0 * M_PI), 1.0, 2e-3);
  EXPECT_EQ(out[10].status, int(CellStatus::kValid));
  EXPECT_GT(out[11].area, 0.0);
}

TEST(VoronoiArea, IndicesSelectRowsOfTheGlobalConstruction)
{
  const Cloud::Ptr c = randomSphere(2000, 41);
  const AreaRun all = run(c);
  pcl::IndicesPtr idx(new pcl::Indices);
  for (int i = 0; i < 2000; i += 7)
    idx->push_back(i);
  Estimator est;
  est.setInputCloud(c);
  est.setIndices(idx);
  Areas out;
  est.compute(out);
  ASSERT_EQ(out.size(), idx->size());
  for (std::size_t t = 0; t < idx->size(); ++t)
    ASSERT_NEAR(out[t].area / all.areas[(*idx)[t]].area, 1.0, 1e-12);
}

TEST(VoronoiArea, BadInputIsRejectedWithoutThrowing)
{
  Areas out;
  {
    Estimator est;
    est.setInputCloud(Cloud::Ptr(new Cloud));
    EXPECT_NO_THROW(est.compute(out));
    EXPECT_TRUE(out.empty());
  }
  const Cloud::Ptr c = randomSphere(200, 42);
  {
    Estimator est; // a search surface other than the input
    est.setInputCloud(c);
    est.setSearchSurface(randomSphere(100, 43));
    est.compute(out);
    EXPECT_TRUE(out.empty());
  }
  {
    Estimator est; // normals of the wrong size
    est.setInputCloud(c);
    est.setInputNormals(pcl::PointCloud<pcl::Normal>::Ptr(new pcl::PointCloud<pcl::Normal>(5, 1)));
    est.compute(out);
    EXPECT_TRUE(out.empty());
  }
  {
    Estimator est;
    est.setInputCloud(c);
    est.setKSearch(2);
    est.compute(out);
    EXPECT_TRUE(out.empty());
    est.setKSearch(16);
    est.setMaxNeighbours(8);
    est.compute(out);
    EXPECT_TRUE(out.empty());
    est.setMaxNeighbours(256);
    est.setRadiusSearch(-1.0);
    est.compute(out);
    EXPECT_TRUE(out.empty());
  }
  for (const int bad_index : {-1, 200, 2000000}) {
    Estimator est; // an index outside the cloud: an error, not a crash
    est.setInputCloud(c);
    pcl::IndicesPtr indices(new pcl::Indices{0, 1, bad_index});
    est.setIndices(indices);
    est.compute(out);
    EXPECT_TRUE(out.empty()) << bad_index;
  }
  for (const double tolerance : {-1e-9, pcl_pbmh::kMaxDuplicateTolerance * 1.0001, 0.5,
                                 std::numeric_limits<double>::quiet_NaN()}) {
    Estimator est; // a duplicate tolerance that would merge neighbouring samples (or no number)
    est.setInputCloud(c);
    est.setDuplicateTolerance(tolerance);
    est.compute(out);
    EXPECT_TRUE(out.empty()) << tolerance;
  }
  {
    Estimator est; // the largest tolerance is accepted
    est.setInputCloud(c);
    est.setDuplicateTolerance(pcl_pbmh::kMaxDuplicateTolerance);
    est.compute(out);
    ASSERT_EQ(out.size(), c->size());
  }
}

TEST(VoronoiArea, SearchMethodOverIndicesIsRebuiltOverTheWholeCloud)
{
  // Every point is a Voronoi site: a search method restricted to some points would leave the
  // others out of every cell (total area 21.4 instead of 4 pi, found by a sweep). It is rebuilt
  // over the whole input: the same areas as with the default search.
  const Cloud::Ptr c = randomSphere(2000, 7);
  const AreaRun reference = run(c);
  pcl::IndicesPtr even(new pcl::Indices);
  for (int i = 0; i < 2000; i += 2)
    even->push_back(i);
  for (const bool ours : {true, false}) {
    SCOPED_TRACE(ours ? "ExactKdTreeSearch" : "pcl::search::KdTree");
    pcl::search::Search<pcl::PointXYZ>::Ptr search;
    if (ours)
      search.reset(new pcl_pbmh::ExactKdTreeSearch<pcl::PointXYZ>);
    else
      search.reset(new pcl::search::KdTree<pcl::PointXYZ>);
    search->setInputCloud(c, even);
    Estimator est;
    est.setInputCloud(c);
    est.setSearchMethod(search);
    Areas out;
    est.compute(out);
    ASSERT_EQ(out.size(), c->size());
    double total = 0.0;
    for (const auto& a : out)
      total += a.area;
    EXPECT_NEAR(total / reference.total, 1.0, 1e-12);
    EXPECT_EQ(out[0].area, reference.areas[0].area);
  }
}

TEST(VoronoiArea, RadiusSearchMatchesKnn)
{
  const Cloud::Ptr c = randomSphere(4000, 44);
  const AreaRun a = run(c);
  Estimator est;
  est.setInputCloud(c);
  est.setRadiusSearch(0.12);
  Areas out;
  est.compute(out);
  ASSERT_EQ(out.size(), c->size());
  EXPECT_EQ(est.getStatusCounts()[int(CellStatus::kUncertified)], 0u);
  // Same certified cells; only the PCA neighbourhoods (hence normals) differ.
  EXPECT_NEAR(est.getTotalArea() / a.total, 1.0, 1e-3);
}

TEST(VoronoiArea, PclKdTreeGivesTheSameCells)
{
  const Cloud::Ptr c = randomSphere(4000, 45);
  const AreaRun a = run(c);
  Estimator est;
  est.setInputCloud(c);
  est.setSearchMethod(pcl::search::KdTree<pcl::PointXYZ>::Ptr(new pcl::search::KdTree<pcl::PointXYZ>));
  Areas out;
  est.compute(out);
  ASSERT_EQ(out.size(), a.areas.size());
  double worst = 0.0;
  for (std::size_t i = 0; i < out.size(); ++i)
    worst = std::max(worst, std::abs(out[i].area / a.areas[i].area - 1.0));
  // Identical unless float and double distances order a 16th neighbour differently (PCA set).
  EXPECT_LT(worst, 1e-3);
  EXPECT_NEAR(est.getTotalArea() / a.total, 1.0, 1e-6);
}

TEST(ExactKdTree, MatchesBruteForce)
{
  const Cloud::Ptr c = randomSphere(3000, 46);
  // Exact duplicates exercise the (distance, index) tie order.
  c->push_back((*c)[3]);
  c->push_back((*c)[3]);
  pcl_pbmh::ExactKdTreeSearch<pcl::PointXYZ> search;
  search.setInputCloud(c);
  std::vector<int> idx;
  std::vector<double> d2;
  for (int i = 0; i < 3002; i += 13) {
    const double q[3] = {(*c)[i].x, (*c)[i].y, (*c)[i].z};
    std::vector<std::pair<double, int>> all;
    for (int j = 0; j < 3002; ++j) {
      const double dx = double((*c)[j].x) - q[0], dy = double((*c)[j].y) - q[1],
                   dz = double((*c)[j].z) - q[2];
      all.emplace_back(dx * dx + dy * dy + dz * dz, j);
    }
    std::sort(all.begin(), all.end());
    for (int k : {1, 16, 100}) {
      ASSERT_EQ(search.tree().nearestK(q, k, idx, d2), k);
      for (int t = 0; t < k; ++t) {
        ASSERT_EQ(idx[t], all[t].second) << i << " " << k << " " << t;
        ASSERT_EQ(d2[t], all[t].first);
      }
    }
    const double r = 0.07;
    const int n = search.tree().radius(q, r, idx, d2);
    int expect = 0;
    while (expect < 3002 && all[expect].first <= r * r)
      ++expect;
    ASSERT_EQ(n, expect);
    for (int t = 0; t < n; ++t)
      ASSERT_EQ(idx[t], all[t].second);
  }
}

// ---------------------------------------------------------------- the tool, end to end

namespace {

std::string
toolPath()
{
  const char* dir = std::getenv("PCL_PBMH_TOOL_DIR");
  return std::string(dir ? dir : ".") + "/pcl_pbmh_voronoi_area";
}

struct ToolRun
{
  int status = -1;
  std::string output; // stdout + stderr
};

ToolRun
runTool(const std::string& args)
{
  ToolRun r;
  const std::string cmd = toolPath() + " " + args + " 2>&1";
  FILE* f = popen(cmd.c_str(), "r");
  if (!f)
    return r;
  char buf[512];
  while (std::fgets(buf, sizeof(buf), f))
    r.output += buf;
  const int st = pclose(f);
  r.status = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  return r;
}

int
fieldIndex(const pcl::PCLPointCloud2& c, const std::string& name)
{
  for (std::size_t i = 0; i < c.fields.size(); ++i)
    if (c.fields[i].name == name)
      return static_cast<int>(i);
  return -1;
}

} // namespace

class VoronoiAreaTool : public ::testing::Test
{
protected:
  void
  SetUp() override
  {
    if (!std::filesystem::exists(toolPath()))
      GTEST_SKIP() << "tool not built: " << toolPath();
    scratch_ = std::make_unique<pcl_pbmh::test::ScratchDirectory>("voronoi_tool");
    dir_ = scratch_->path();
  }
  std::string
  path(const std::string& name) const
  {
    return (dir_ / name).string();
  }
  std::unique_ptr<pcl_pbmh::test::ScratchDirectory> scratch_;
  std::filesystem::path dir_; // scratch_'s path
};

TEST_F(VoronoiAreaTool, SphereWithEstimatedNormals)
{
  const Cloud::Ptr c = fibonacciSphere(4000);
  ASSERT_EQ(pcl::io::savePCDFileBinary(path("in.pcd"), *c), 0);
  const ToolRun r = runTool(path("in.pcd") + " " + path("out.pcd"));
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("total area"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("valid"), std::string::npos);
  pcl::PCLPointCloud2 out;
  ASSERT_EQ(pcl::io::loadPCDFile(path("out.pcd"), out), 0);
  ASSERT_EQ(out.width * out.height, 4000u);
  // Input fields first, then normals, then the area fields.
  const std::vector<std::string> expect = {"x", "y", "z", "normal_x", "normal_y", "normal_z",
                                           "curvature", "area", "sampling_radius", "status",
                                           "multiplicity"};
  ASSERT_EQ(out.fields.size(), expect.size());
  for (std::size_t k = 0; k < expect.size(); ++k)
    EXPECT_EQ(out.fields[k].name, expect[k]);
  EXPECT_EQ(out.fields[fieldIndex(out, "area")].datatype, pcl::PCLPointField::FLOAT64);
  EXPECT_EQ(out.fields[fieldIndex(out, "status")].datatype, pcl::PCLPointField::INT32);
  pcl::PointCloud<pcl_pbmh::PointVoronoiArea> areas;
  pcl::fromPCLPointCloud2(out, areas);
  double total = 0.0;
  for (const auto& a : areas) {
    total += a.area;
    EXPECT_EQ(a.status, 0);
    EXPECT_EQ(a.multiplicity, 1);
  }
  EXPECT_NEAR(total / (4.0 * M_PI), 1.0, 2e-3);
}

TEST_F(VoronoiAreaTool, InputNormalsAreKeptAndUsed)
{
  pcl::PointCloud<pcl::PointNormal> c;
  // The cloud in a named pointer: `for (... : *fibonacciSphere(2000))` iterated over the cloud of a
  // temporary shared_ptr, destroyed before the loop ran (a heap-use-after-free that ASan reported).
  const auto sphere = fibonacciSphere(2000);
  for (const auto& p : *sphere) {
    pcl::PointNormal q;
    q.x = p.x;
    q.y = p.y;
    q.z = p.z;
    q.normal_x = p.x;
    q.normal_y = p.y;
    q.normal_z = p.z;
    q.curvature = 0.5f;
    c.push_back(q);
  }
  ASSERT_EQ(pcl::io::savePCDFileBinary(path("in.pcd"), c), 0);
  const ToolRun r = runTool(path("in.pcd") + " " + path("out.pcd") + " -policy mean_of_valid -quiet");
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_TRUE(r.output.empty()) << r.output; // -quiet
  pcl::PCLPointCloud2 out;
  ASSERT_EQ(pcl::io::loadPCDFile(path("out.pcd"), out), 0);
  EXPECT_EQ(fieldIndex(out, "curvature"), 6); // the input's own field, kept in place
  EXPECT_EQ(fieldIndex(out, "area"), 7);
  pcl::PointCloud<pcl::PointNormal> back;
  pcl::fromPCLPointCloud2(out, back);
  EXPECT_FLOAT_EQ(back[10].curvature, 0.5f);
}

TEST_F(VoronoiAreaTool, UnusableInputNormalsAreReplacedByTheEstimatedOnes)
{
  // Half of the input normals zero or NaN: those are re-estimated (VoronoiAreaEstimation), and the
  // output must carry the normals that were used, not the zeros; the message says how many. The
  // file's VIEWPOINT is kept, and estimated normals face it.
  pcl::PointCloud<pcl::PointNormal> c;
  const auto sphere = fibonacciSphere(2000);
  for (std::size_t i = 0; i < sphere->size(); ++i) {
    const auto& p = (*sphere)[i];
    pcl::PointNormal q;
    q.x = p.x;
    q.y = p.y;
    q.z = p.z;
    const float v = i % 2 == 0 ? 0.0f : std::numeric_limits<float>::quiet_NaN();
    q.normal_x = i % 4 < 2 ? v : p.x;
    q.normal_y = i % 4 < 2 ? v : p.y;
    q.normal_z = i % 4 < 2 ? v : p.z;
    c.push_back(q);
  }
  c.sensor_origin_ = Eigen::Vector4f(0.0f, 0.0f, 50.0f, 0.0f); // far above the north pole
  ASSERT_EQ(pcl::io::savePCDFileBinary(path("in.pcd"), c), 0);
  const ToolRun r = runTool(path("in.pcd") + " " + path("out.pcd"));
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("from input, 1000 re-estimated"), std::string::npos) << r.output;
  pcl::PointCloud<pcl::PointNormal> back;
  ASSERT_EQ(pcl::io::loadPCDFile(path("out.pcd"), back), 0);
  ASSERT_EQ(back.size(), c.size());
  EXPECT_TRUE(back.sensor_origin_.isApprox(c.sensor_origin_));
  for (std::size_t i = 0; i < back.size(); ++i) {
    const Eigen::Vector3f p = back[i].getVector3fMap(), n = back[i].getNormalVector3fMap();
    ASSERT_TRUE(n.allFinite()) << i;
    ASSERT_NEAR(n.norm(), 1.0f, 1e-4f) << i;
    if (i % 4 >= 2) {
      EXPECT_EQ(n, c[i].getNormalVector3fMap()) << i; // usable input normals: kept as given
      continue;
    }
    EXPECT_GT(std::abs(n.dot(p)), 0.999f) << i; // radial on the unit sphere
    EXPECT_GT(n.dot(c.sensor_origin_.head<3>() - p), 0.0f) << i; // facing the viewpoint
  }
}

// A cloud in georeferenced double coordinates (|p| ~ 3e6, where float's quantum, 0.25, is larger
// than the point spacing 0.056) gets the areas of the same cloud at the origin: the tool computes
// relative to floatOrigin(). Its VIEWPOINT, the sphere's centre, moves with it: the estimated
// normals face the centre.
TEST_F(VoronoiAreaTool, DoubleCoordinatesFarFromTheOriginKeepTheirPrecision)
{
  const Cloud::Ptr c = fibonacciSphere(4000);
  const Eigen::Vector3d offset(3e6, -3e6, 3e6);
  const auto write = [&](const std::string& name, const Eigen::Vector3d& shift) {
    std::ofstream out(path(name));
    out << "# .PCD v0.7\nVERSION 0.7\nFIELDS x y z\nSIZE 8 8 8\nTYPE F F F\nCOUNT 1 1 1\nWIDTH " << c->size()
        << "\nHEIGHT 1\nVIEWPOINT " << shift.x() << ' ' << shift.y() << ' ' << shift.z() << " 1 0 0 0\nPOINTS "
        << c->size() << "\nDATA ascii\n";
    out.precision(17);
    for (const auto& p : *c)
      out << p.x + shift.x() << ' ' << p.y + shift.y() << ' ' << p.z + shift.z() << '\n';
  };
  const auto areasOf = [&](const std::string& name, pcl::PointCloud<pcl::Normal>* normals) {
    pcl::PointCloud<pcl_pbmh::PointVoronoiArea> areas;
    const ToolRun r = runTool(path(name) + " " + path("out_" + name));
    EXPECT_EQ(r.status, 0) << r.output;
    pcl::PCLPointCloud2 out;
    if (pcl::io::loadPCDFile(path("out_" + name), out) == 0) {
      pcl::fromPCLPointCloud2(out, areas);
      if (normals)
        pcl::fromPCLPointCloud2(out, *normals);
    }
    return areas;
  };
  write("centred.pcd", Eigen::Vector3d::Zero());
  write("far.pcd", offset);
  const auto centred = areasOf("centred.pcd", nullptr);
  pcl::PointCloud<pcl::Normal> normals;
  const auto far = areasOf("far.pcd", &normals);
  ASSERT_EQ(centred.size(), c->size());
  ASSERT_EQ(far.size(), c->size());
  ASSERT_EQ(normals.size(), c->size());
  std::size_t facing_the_centre = 0;
  for (std::size_t i = 0; i < far.size(); ++i) {
    // 1e-7: double itself holds 3e6 + x to 4.7e-10, ~1e-8 of the spacing
    EXPECT_NEAR(far[i].area, centred[i].area, 1e-7 * centred[i].area) << i;
    EXPECT_EQ(far[i].status, 0) << i;
    const Eigen::Vector3d n(normals[i].normal_x, normals[i].normal_y, normals[i].normal_z);
    const Eigen::Vector3d radial((*c)[i].x, (*c)[i].y, (*c)[i].z);
    facing_the_centre += n.dot(radial) < 0.0 ? 1 : 0;
  }
  EXPECT_EQ(facing_the_centre, far.size());
}

TEST_F(VoronoiAreaTool, NeighbourhoodsFarFromFlatAreWarned)
{
  const Cloud::Ptr c = fibonacciSphere(4000);
  ASSERT_EQ(pcl::io::savePCDFileBinary(path("in.pcd"), *c), 0);
  ToolRun r = runTool(path("in.pcd") + " " + path("out.pcd") + " -radius 2.5");
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("far from flat (median surface variation 0.333"), std::string::npos) << r.output;
  r = runTool(path("in.pcd") + " " + path("out.pcd"));
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_EQ(r.output.find("far from flat"), std::string::npos) << r.output;
}

TEST_F(VoronoiAreaTool, FailuresAreOneLineAndNonZero)
{
  const ToolRun missing = runTool(path("nope.pcd") + " " + path("out.pcd"));
  EXPECT_NE(missing.status, 0);
  EXPECT_NE(missing.output.find("nope.pcd"), std::string::npos) << missing.output;
  EXPECT_EQ(std::count(missing.output.begin(), missing.output.end(), '\n'), 1) << missing.output;
  EXPECT_FALSE(std::filesystem::exists(path("out.pcd")));

  ASSERT_EQ(pcl::io::savePCDFileBinary(path("in.pcd"), *fibonacciSphere(100)), 0);
  const ToolRun bad_policy = runTool(path("in.pcd") + " " + path("out.pcd") + " -policy magic");
  EXPECT_NE(bad_policy.status, 0);
  EXPECT_NE(bad_policy.output.find("policy"), std::string::npos);
  const ToolRun bad_k = runTool(path("in.pcd") + " " + path("out.pcd") + " -k 2");
  EXPECT_NE(bad_k.status, 0);
  const ToolRun typo = runTool(path("in.pcd") + " " + path("out.pcd") + " -kk 5");
  EXPECT_NE(typo.status, 0);
  // -radius replaces the k-neighbour start: a -k beside it would be ignored, so it is refused.
  const ToolRun both = runTool(path("in.pcd") + " " + path("out.pcd") + " -radius 0.3 -k 20");
  EXPECT_NE(both.status, 0);
  EXPECT_NE(both.output.find("-k and -radius exclude each other"), std::string::npos) << both.output;
  EXPECT_FALSE(std::filesystem::exists(path("out.pcd")));
  EXPECT_EQ(runTool(path("in.pcd") + " " + path("out.pcd") + " -radius 0.3 -quiet").status, 0);
  const ToolRun help = runTool("-h");
  EXPECT_EQ(help.status, 0);
  EXPECT_NE(help.output.find("-policy"), std::string::npos);
  EXPECT_NE(help.output.find("close_at_site"), std::string::npos);
}
