/*
 * Reliability (issue 8), library level: every degenerate input has one defined outcome, checked
 * exactly here: either compute() returns false with a one-line reason (and PCL_ERROR prints it),
 * or it returns a basis whose documented fields (statuses, component count, point indices) say what
 * happened. Nothing here only checks "does not crash".
 *
 * Clouds are generated in code. Sizes are small on purpose (the suite also runs under ASan+UBSan).
 */
#include "support/pipeline.h"
#include "support/scratch_directory.h"

#include "../tools/tool_common.h"

#include <pcl_pbmh/generalized_eigensolver.h>
#include <pcl_pbmh/harmonic_basis.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

#include <unistd.h>

using namespace pcl_pbmh;
using namespace pcl_pbmh::test;

namespace {

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

/// Outcome of one ManifoldHarmonics::compute(), with what PCL printed on stderr.
struct Outcome
{
  bool ok = false;
  std::string error;  ///< getLastError()
  std::string stderr_text;
  HarmonicBasis basis;
  std::array<std::size_t, kCellStatusCount> statuses{};
};

Outcome
harmonics(const Cloud::ConstPtr& cloud, int n)
{
  ManifoldHarmonics<pcl::PointXYZ> mh;
  mh.setInputCloud(cloud);
  mh.setNumberOfBases(n);
  Outcome o;
  testing::internal::CaptureStderr();
  o.ok = mh.compute(o.basis);
  o.stderr_text = testing::internal::GetCapturedStderr();
  o.error = mh.getLastError();
  o.statuses = mh.getLaplacian().getStatusCounts();
  return o;
}

Cloud::Ptr
cloudOf(std::initializer_list<pcl::PointXYZ> points)
{
  Cloud::Ptr c(new Cloud);
  for (const auto& p : points)
    c->push_back(p);
  return c;
}

/// A failure: false, the message, PCL_ERROR printed it (one line), and no partial basis.
void
expectFailure(const Outcome& o, const std::string& message, const std::string& prefix)
{
  EXPECT_FALSE(o.ok);
  EXPECT_NE(o.error.find(message), std::string::npos) << o.error;
  EXPECT_EQ(o.error.find('\n'), std::string::npos) << "one line: " << o.error;
  EXPECT_NE(o.stderr_text.find("[pcl_pbmh::" + prefix + "] " + o.error), std::string::npos) << o.stderr_text;
  EXPECT_EQ(o.basis.size(), 0);
  EXPECT_EQ(o.basis.vectors.size(), 0);
}

/// The generalized eigen identities of a full basis: S H = M H diag(mu), H^T M H = I, mu_0 = 0 up
/// to round-off (the dense path clamps negative round-off to 0, but keeps a positive one).
void
expectEigenIdentities(const LaplaceOperator& op, const HarmonicBasis& b)
{
  const Eigen::MatrixXd S = Eigen::MatrixXd(op.stiffness);
  const Eigen::MatrixXd residual = S * b.vectors - b.mass.asDiagonal() * b.vectors * b.eigenvalues.asDiagonal();
  EXPECT_LE(residual.cwiseAbs().maxCoeff(), 1e-10 * std::max(1.0, S.cwiseAbs().maxCoeff()));
  const Eigen::MatrixXd G = b.vectors.transpose() * b.mass.asDiagonal() * b.vectors;
  EXPECT_LE((G - Eigen::MatrixXd::Identity(b.size(), b.size())).cwiseAbs().maxCoeff(), 1e-10);
  EXPECT_GE(b.eigenvalues(0), 0.0);
  EXPECT_LE(b.eigenvalues(0), 1e-12 * b.eigenvalues(b.size() - 1));
}

ManifoldHarmonics<pcl::PointXYZ>::Ptr
harmonicsObject(const Cloud::ConstPtr& cloud, int n)
{
  auto mh = std::make_shared<ManifoldHarmonics<pcl::PointXYZ>>();
  mh->setInputCloud(cloud);
  mh->setNumberOfBases(n);
  return mh;
}

Cloud::Ptr
unitSphere()
{
  return positions(makeSphere(1600, Sampling::kFibonacci));
}

} // namespace

// ---- sizes: empty, 1, 2, 3 points, more bases than points ----

TEST(Reliability, EmptyCloudAndNoInput)
{
  expectFailure(harmonics(Cloud::Ptr(new Cloud), 1), "input cloud is empty", "PointLaplacian::compute");
  ManifoldHarmonics<pcl::PointXYZ> nothing;
  HarmonicBasis basis;
  testing::internal::CaptureStderr();
  EXPECT_FALSE(nothing.compute(basis));
  const std::string printed = testing::internal::GetCapturedStderr();
  EXPECT_EQ(nothing.getLastError(), "neither an operator nor an input cloud was given");
  EXPECT_NE(printed.find(nothing.getLastError()), std::string::npos);
}

// One point, or any number of coincident points: no length scale, so no cell area. Refused.
TEST(Reliability, OnePointAndAllCoincidentPointsAreRefused)
{
  const Outcome one = harmonics(cloudOf({{1.f, 2.f, 3.f}}), 1);
  expectFailure(one, "point 0 has no positive cell area (0): it has no neighbour apart from its own duplicates",
                "PointLaplacian::compute");
  EXPECT_EQ(one.statuses[int(CellStatus::kIsolated)], 1u);
  Cloud::Ptr same(new Cloud(40, 1, pcl::PointXYZ(1.f, 2.f, 3.f)));
  const Outcome coincident = harmonics(same, 1);
  expectFailure(coincident, "fewer than 2 distinct points", "PointLaplacian::compute");
  EXPECT_EQ(coincident.statuses[int(CellStatus::kIsolated)], 40u);
}

// Two and three points: every cell is open (all points are on the hull), the operator exists and
// the full basis satisfies the eigen identities exactly; one basis more than points is refused.
TEST(Reliability, TwoAndThreePointsGiveTheFullBasis)
{
  for (const Cloud::Ptr& cloud : {cloudOf({{0, 0, 0}, {1, 0, 0}}), cloudOf({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}})}) {
    const int N = static_cast<int>(cloud->size());
    auto mh = harmonicsObject(cloud, N);
    HarmonicBasis basis;
    ASSERT_TRUE(mh->compute(basis)) << mh->getLastError();
    EXPECT_EQ(mh->getLaplacian().getStatusCounts()[int(CellStatus::kOpen)], static_cast<std::size_t>(N));
    ASSERT_EQ(basis.size(), N);
    EXPECT_EQ(basis.component_count, 1);
    expectEigenIdentities(*mh->getOperator(), basis);
    EXPECT_GT(basis.eigenvalues(1), 0.0);

    expectFailure(harmonics(cloud, N + 1),
                  "number of bases " + std::to_string(N + 1) + " must be between 1 and the " + std::to_string(N) +
                      " points of the operator",
                  "ManifoldHarmonics::compute");
  }
}

TEST(Reliability, NumberOfBasesOutOfRange)
{
  const Cloud::Ptr cloud = positions(makeSphere(300, Sampling::kFibonacci));
  for (int n : {0, -1, 301, 100000})
    expectFailure(harmonics(cloud, n), "number of bases " + std::to_string(n) + " must be between 1 and the 300",
                  "ManifoldHarmonics::compute");
  // n == N is allowed: the complete basis (dense path)
  auto mh = harmonicsObject(cloud, 300);
  HarmonicBasis basis;
  ASSERT_TRUE(mh->compute(basis)) << mh->getLastError();
  ASSERT_EQ(basis.size(), 300);
  expectEigenIdentities(*mh->getOperator(), basis);
}

// ---- NaN points ----

TEST(Reliability, AllPointsNaN)
{
  Cloud::Ptr cloud(new Cloud(20, 10, pcl::PointXYZ(kNaN, kNaN, kNaN)));
  cloud->is_dense = false;
  const Outcome o = harmonics(cloud, 1);
  expectFailure(o, "input cloud has no finite point", "PointLaplacian::compute");
  EXPECT_EQ(o.statuses[int(CellStatus::kNonFinite)], 200u);
}

// An organized cloud with NaN holes (a depth camera's): the NaN points get no row, and the basis
// is bit-identical to the one of the compact cloud of its finite points.
TEST(Reliability, OrganizedCloudWithNaNHoles)
{
  const Cloud::Ptr sphere = unitSphere();
  Cloud::Ptr organized(new Cloud(40, 40));
  Cloud::Ptr compact(new Cloud);
  std::vector<int> finite_indices;
  for (std::size_t i = 0; i < organized->size(); ++i) {
    if (i % 7 == 3 || (i / 40 == 20 && i % 40 < 30)) { // scattered holes and a missing row
      (*organized)[i] = pcl::PointXYZ(kNaN, kNaN, std::numeric_limits<float>::infinity());
      continue;
    }
    (*organized)[i] = (*sphere)[i];
    compact->push_back((*sphere)[i]);
    finite_indices.push_back(static_cast<int>(i));
  }
  organized->is_dense = false;
  const Outcome o = harmonics(organized, 8), c = harmonics(compact, 8);
  ASSERT_TRUE(o.ok) << o.error;
  ASSERT_TRUE(c.ok) << c.error;
  EXPECT_EQ(o.statuses[int(CellStatus::kNonFinite)], organized->size() - compact->size());
  EXPECT_EQ(o.basis.cloud_size, 1600);
  EXPECT_EQ(o.basis.point_indices, finite_indices);
  EXPECT_EQ(o.basis.vectors.rows(), static_cast<Eigen::Index>(compact->size()));
  EXPECT_EQ(o.basis.eigenvalues, c.basis.eigenvalues);
  EXPECT_EQ(o.basis.vectors, c.basis.vectors);
  EXPECT_EQ(o.basis.mass, c.basis.mass);
}

// ---- duplicates ----

// Every 5th point of a sphere duplicated exactly, or one float ulp away (below the duplicate
// tolerance): duplicates share their cell (the total mass is unchanged) and the spectrum is the
// clean sphere's. Near-duplicates 1e-4 apart (0.2 % of the spacing, not merged) are separate
// points with valid cells and change the spectrum by less than 1e-4.
TEST(Reliability, ExactAndNearDuplicates)
{
  const Cloud::Ptr sphere = unitSphere();
  const Outcome clean = harmonics(sphere, 8);
  ASSERT_TRUE(clean.ok) << clean.error;
  const double clean_mass = clean.basis.mass.sum();
  for (const float offset : {0.0f, -1.0f, 1e-4f}) { // -1: one ulp
    Cloud::Ptr cloud(new Cloud(*sphere));
    for (std::size_t i = 0; i < sphere->size(); i += 5) {
      pcl::PointXYZ p = (*sphere)[i];
      p.x = offset < 0.0f ? std::nextafter(p.x, 2.0f) : p.x + offset;
      cloud->push_back(p);
    }
    ManifoldHarmonics<pcl::PointXYZ> mh;
    mh.setInputCloud(cloud);
    mh.setNumberOfBases(8);
    HarmonicBasis basis;
    ASSERT_TRUE(mh.compute(basis)) << mh.getLastError();
    const auto areas = mh.getLaplacian().getAreas();
    std::size_t merged = 0;
    for (const auto& a : *areas) {
      EXPECT_EQ(a.status, int(CellStatus::kValid));
      merged += a.multiplicity > 1 ? 1 : 0;
    }
    EXPECT_EQ(merged, offset > 0.0f ? 0u : 2u * 320u) << "offset " << offset;
    EXPECT_EQ(basis.component_count, 1);
    EXPECT_NEAR(basis.mass.sum(), clean_mass, 2e-4 * clean_mass) << "offset " << offset;
    for (int i = 1; i < 8; ++i)
      EXPECT_NEAR(basis.eigenvalues(i), clean.basis.eigenvalues(i), 2e-4 * clean.basis.eigenvalues(i))
          << "offset " << offset << " i " << i;
  }
}

// ---- degenerate geometry ----

// A line is not a surface. Defined outcome: it is treated as a degenerate one: every cell is open
// (reported), the operator is the 1D chain's, so the spectrum has the shape of the segment's
// Neumann spectrum (mu_k proportional to k^2) but no meaningful scale.
TEST(Reliability, CollinearCloudIsAChainOfOpenCells)
{
  Cloud::Ptr line(new Cloud);
  for (int i = 0; i < 50; ++i)
    line->push_back(pcl::PointXYZ(0.1f * i, 0.2f * i, -0.05f * i));
  const Outcome o = harmonics(line, 4);
  ASSERT_TRUE(o.ok) << o.error;
  EXPECT_EQ(o.statuses[int(CellStatus::kOpen)], 50u);
  EXPECT_EQ(o.basis.component_count, 1);
  EXPECT_LE(o.basis.eigenvalues(0), 1e-12 * o.basis.eigenvalues(3));
  EXPECT_NEAR(o.basis.eigenvalues(2) / o.basis.eigenvalues(1), 4.0, 0.2);
  EXPECT_NEAR(o.basis.eigenvalues(3) / o.basis.eigenvalues(1), 9.0, 0.45);
}

// A flat square with its boundary (paper section 5.6): the 160 boundary points of the 41 x 41 grid
// are open cells, the rest valid; the spectrum approaches the Neumann one, pi^2 (twice), 2 pi^2.
TEST(Reliability, CoplanarCloudWithBoundary)
{
  const Outcome o = harmonics(positions(makeSquare(41)), 4);
  ASSERT_TRUE(o.ok) << o.error;
  EXPECT_EQ(o.statuses[int(CellStatus::kOpen)], 160u);
  EXPECT_EQ(o.statuses[int(CellStatus::kValid)], 41u * 41u - 160u);
  const Eigen::VectorXd& l = o.basis.reportedEigenvalues();
  EXPECT_LE(std::abs(l(0)), 1e-9);
  EXPECT_NEAR(l(1), l(2), 1e-9 * l(1)) << "the square's symmetry makes the pair exact";
  EXPECT_NEAR(l(1), M_PI * M_PI, 0.03 * M_PI * M_PI);
  EXPECT_NEAR(l(3), 2.0 * M_PI * M_PI, 0.06 * 2.0 * M_PI * M_PI);
}

// Three separate spheres sampled at the same density: three exact zeros, each zero eigenvector
// constant on every component, then the largest sphere's first band 2 / R^2.
void
checkThreeSpheres(const double (&centres)[3])
{
  Cloud::Ptr cloud(new Cloud);
  std::vector<int> component;
  const double radii[3] = {1.0, 0.5, 1.5};
  for (int k = 0; k < 3; ++k) {
    const auto n = static_cast<std::size_t>(600 * radii[k] * radii[k]);
    for (const auto& p : Cloud(*positions(makeSphere(n, Sampling::kFibonacci, 1, radii[k]))).points) {
      cloud->push_back(pcl::PointXYZ(p.x + static_cast<float>(centres[k]), p.y, p.z));
      component.push_back(k);
    }
  }
  const Outcome o = harmonics(cloud, 5);
  ASSERT_TRUE(o.ok) << o.error;
  EXPECT_EQ(o.basis.component_count, 3);
  EXPECT_NE(o.stderr_text.find("the cloud has 3 disconnected components"), std::string::npos) << o.stderr_text;
  for (int i = 0; i < 3; ++i) {
    EXPECT_LE(o.basis.eigenvalues(i), 1e-9) << i;
    for (int k = 0; k < 3; ++k) {
      double lo = std::numeric_limits<double>::infinity(), hi = -lo;
      for (Eigen::Index r = 0; r < o.basis.vectors.rows(); ++r)
        if (component[o.basis.point_indices[r]] == k) {
          lo = std::min(lo, o.basis.vectors(r, i));
          hi = std::max(hi, o.basis.vectors(r, i));
        }
      EXPECT_LE(hi - lo, 1e-6 * std::max(1.0, std::abs(hi))) << "H" << i << " on component " << k;
    }
  }
  EXPECT_NEAR(o.basis.reportedEigenvalues()(3), 2.0 / (1.5 * 1.5), 0.01 * 2.0 / (1.5 * 1.5));
}

// Three separate spheres at x = 0, 5, 10. (An earlier version of this test iterated over
// positions(...)->points, a member of a temporary shared_ptr's cloud: a use-after-free that made the
// operator look split into 4-5 components. The operator was right; the loops now copy the cloud.)
TEST(Reliability, DisconnectedComponents)
{
  checkThreeSpheres({0.0, 5.0, 10.0});
}

// The same three spheres centred at x = 0, 4, -5.
TEST(Reliability, DisconnectedComponentsOtherLayout)
{
  checkThreeSpheres({0.0, 4.0, -5.0});
}

// Very different densities in one cloud: one sphere, 20x denser on its upper half (150 points on
// the lower one). One component either way. With one global heat time (asked for: since
// 2026-12-24 the default turns to the local one here, density contrast ~20) the first band comes
// out 6-12 % low (1.764-1.889 measured) and the automatic rule says it could not resolve the
// cloud (HeatTimeSelection::converged = false, a warning). With the local heat time
// (HeatKernelOptions::local_heat_time) the band is within 10 % of 2 (1.843-1.929 measured).
TEST(Reliability, VeryDifferentDensitiesOnOneSurface)
{
  const Cloud::Ptr cloud = hemispheresOfTwoDensities(6000, 300);
  HarmonicBasis basis;
  auto global_t = harmonicsObject(cloud, 4);
  HeatKernelOptions one_t;
  one_t.local_heat_time_where_unresolved = false;
  global_t->getLaplacian().setHeatKernelOptions(one_t);
  testing::internal::CaptureStderr();
  ASSERT_TRUE(global_t->compute(basis)) << global_t->getLastError();
  testing::internal::GetCapturedStderr();
  EXPECT_EQ(basis.component_count, 1);
  EXPECT_FALSE(global_t->getLaplacian().getHeatTimeSelection().converged);

  auto local_t = harmonicsObject(cloud, 4);
  HeatKernelOptions options;
  options.local_heat_time = true;
  local_t->getLaplacian().setHeatKernelOptions(options);
  testing::internal::CaptureStderr();
  ASSERT_TRUE(local_t->compute(basis)) << local_t->getLastError();
  testing::internal::GetCapturedStderr();
  EXPECT_EQ(basis.component_count, 1);
  for (int i = 1; i < 4; ++i)
    EXPECT_NEAR(basis.reportedEigenvalues()(i), 2.0, 0.2) << i;
}

// Three components whose spacings differ 3.5x: one global heat time cannot resolve the coarsest
// one (the automatic rule said so: HeatTimeSelection::converged = false). The density contrast
// turns the rule to the local heat time, which
// passes; the basis reports the operator's component count and each sphere's first bands.
TEST(Reliability, VeryDifferentDensitiesAcrossComponentsAreFlagged)
{
  Cloud::Ptr cloud(new Cloud);
  for (const auto& p : Cloud(*positions(makeSphere(400, Sampling::kFibonacci))).points)
    cloud->push_back(p);
  for (const auto& p : Cloud(*positions(makeSphere(400, Sampling::kFibonacci, 1, 0.5))).points)
    cloud->push_back(pcl::PointXYZ(p.x + 5, p.y, p.z));
  for (const auto& p : Cloud(*positions(makeSphere(200, Sampling::kFibonacci, 1, 2.0))).points)
    cloud->push_back(pcl::PointXYZ(p.x - 10, p.y, p.z));
  auto mh = harmonicsObject(cloud, 9);
  HarmonicBasis basis;
  testing::internal::CaptureStderr();
  ASSERT_TRUE(mh->compute(basis)) << mh->getLastError();
  testing::internal::GetCapturedStderr();
  const HeatTimeSelection& selection = mh->getLaplacian().getHeatTimeSelection();
  EXPECT_TRUE(selection.switched_to_local_heat_time);
  EXPECT_GE(selection.sampled_density_ratio, kSampledDensityRatio);
  EXPECT_TRUE(selection.converged);
  EXPECT_EQ(basis.component_count, 3);
  EXPECT_EQ(basis.component_count, countConnectedComponents(mh->getOperator()->stiffness));
  auto one_t = harmonicsObject(cloud, 9);
  HeatKernelOptions keep_one_t;
  keep_one_t.local_heat_time_where_unresolved = false;
  one_t->getLaplacian().setHeatKernelOptions(keep_one_t);
  HarmonicBasis b1;
  testing::internal::CaptureStderr();
  ASSERT_TRUE(one_t->compute(b1)) << one_t->getLastError();
  testing::internal::GetCapturedStderr();
  // The coarsest sphere (radius 2, 200 points) holds the lowest nonzero bands: 0.5 (x3), 1.5 (x5).
  // Measured: 0.509-0.537 and 1.467-1.495 with the switch, 0.403-0.458 and 1.174-1.242 with one t.
  for (int i = 3; i < 6; ++i) {
    EXPECT_NEAR(basis.reportedEigenvalues()(i), 0.5, 0.05) << i;
    EXPECT_LT(b1.reportedEigenvalues()(i), 0.47) << i;
  }
  for (int i = 6; i < 9; ++i) {
    EXPECT_NEAR(basis.reportedEigenvalues()(i), 1.5, 0.05) << i;
    EXPECT_LT(b1.reportedEigenvalues()(i), 1.3) << i;
  }
}

// ---- scale and position ----

// Scaling by 1e-3 and 1e4 scales t by s^2 and every eigenvalue by 1 / s^2 (float rounding of the
// scaled coordinates only: 1e-8 relative).
TEST(Reliability, ScaledCoordinates)
{
  const Cloud::Ptr sphere = unitSphere();
  const Outcome base = harmonics(sphere, 8);
  ASSERT_TRUE(base.ok) << base.error;
  for (const double s : {1e-3, 1e4}) {
    const Outcome o = harmonics(transformed(*sphere, Eigen::Affine3d(Eigen::Scaling(s))), 8);
    ASSERT_TRUE(o.ok) << o.error;
    EXPECT_NEAR(o.basis.parameters.t / (s * s), base.basis.parameters.t, 1e-8 * base.basis.parameters.t);
    for (int i = 1; i < 8; ++i)
      EXPECT_NEAR(o.basis.eigenvalues(i) * s * s, base.basis.eigenvalues(i), 1e-8 * base.basis.eigenvalues(i))
          << "s = " << s << ", i = " << i;
  }
}

// 1e5 from the origin: float coordinates there are spaced 2^-7 apart, so the cloud is a sphere of
// radius 50 (spacing ~2.2). Computations are relative (double differences of the float inputs):
// the result equals that of the same float points moved back to the origin (an exact shift) to
// round-off, and the sphere's first band 2 / R^2 to 0.1 %.
TEST(Reliability, FarFromTheOrigin)
{
  const Cloud::Ptr sphere = transformed(*unitSphere(), Eigen::Affine3d(Eigen::Scaling(50.0)));
  Eigen::Affine3d shift = Eigen::Affine3d::Identity();
  shift.translate(Eigen::Vector3d(1e5, -1e5, 1e5));
  const Cloud::Ptr far = transformed(*sphere, shift);
  const Cloud::Ptr back = transformed(*far, shift.inverse());
  for (std::size_t i = 0; i < far->size(); ++i) // the shift back is exact in float
    ASSERT_EQ(double((*back)[i].x), double((*far)[i].x) - 1e5);
  const Outcome f = harmonics(far, 8), b = harmonics(back, 8);
  ASSERT_TRUE(f.ok) << f.error;
  ASSERT_TRUE(b.ok) << b.error;
  EXPECT_NEAR(f.basis.parameters.t, b.basis.parameters.t, 1e-12 * b.basis.parameters.t);
  for (int i = 1; i < 8; ++i) {
    EXPECT_NEAR(f.basis.eigenvalues(i), b.basis.eigenvalues(i), 1e-9 * b.basis.eigenvalues(i)) << i;
    if (i < 4) {
      EXPECT_NEAR(f.basis.reportedEigenvalues()(i) * 2500.0, 2.0, 2e-3) << i;
    }
  }
}

// ---- files ----

// The PCD -> cloud step of the tools (the fuzz target's path): each bad file is one line naming
// the problem; a good file gives a basis.
TEST(Reliability, PcdFilesOnTheHarmonicsPath)
{
  namespace fs = std::filesystem;
  const ScratchDirectory scratch("reliability");
  const fs::path dir = scratch.path();
  const Cloud::Ptr cloud = positions(makeSphere(200, Sampling::kFibonacci));
  const std::string good = (dir / "good.pcd").string();
  ASSERT_EQ(pcl::io::savePCDFileBinary(good, *cloud), 0);
  std::string bytes;
  {
    std::ifstream in(good, std::ios::binary);
    bytes.assign(std::istreambuf_iterator<char>(in), {});
  }
  const auto write = [&dir](const std::string& name, const std::string& content) {
    const std::string path = (dir / name).string();
    std::ofstream(path, std::ios::binary) << content;
    return path;
  };
  pcl::PointCloud<pcl::Normal> normals_only(10, 1, pcl::Normal(0, 0, 1));
  const std::string no_xyz = (dir / "no_xyz.pcd").string();
  ASSERT_EQ(pcl::io::savePCDFileASCII(no_xyz, normals_only), 0);
  const std::vector<std::pair<std::string, std::string>> bad = {
      {write("empty.pcd", ""), "empty file"},
      {write("garbage.pcd", "this is not a point cloud\n\x01\x02"), "cloud has no x, y, z fields"},
      {write("truncated.pcd", bytes.substr(0, bytes.size() - 7)), "truncated"},
      {no_xyz, "no x, y, z fields"},
      {(dir / "missing.pcd").string(), "no such file"},
      // a type letter or size PCD does not define: PCL reads it as datatype 0
      {write("type_d.pcd", "# .PCD v0.7\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE D F F\nCOUNT 1 1 1\nWIDTH 1\n"
                           "HEIGHT 1\nPOINTS 1\nDATA ascii\n1 2 3\n"),
       "field x has a TYPE and SIZE PCD does not define"},
      {write("size_3.pcd", "# .PCD v0.7\nVERSION 0.7\nFIELDS x y z\nSIZE 4 3 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 1\n"
                           "HEIGHT 1\nPOINTS 1\nDATA ascii\n1 2 3\n"),
       "field y has a TYPE and SIZE PCD does not define"},
  };
  for (const auto& [path, reason] : bad) {
    pcl::PCLPointCloud2 c2;
    std::string error;
    EXPECT_FALSE(tools::loadCloud(path, c2, error)) << path;
    EXPECT_NE(error.find(reason), std::string::npos) << error;
    EXPECT_EQ(error.find('\n'), std::string::npos) << error;
  }
  pcl::PCLPointCloud2 c2;
  std::string error;
  ASSERT_TRUE(tools::loadCloud(good, c2, error)) << error;
  Cloud::Ptr loaded(new Cloud);
  ASSERT_TRUE(tools::toPointXYZ(c2, *loaded, error)) << error;
  const Outcome o = harmonics(loaded, 4);
  EXPECT_TRUE(o.ok) << o.error;
}

// Saving a basis where it cannot be written fails with a reason and leaves nothing behind
// (root ignores permissions, so the unwritable places are structural: the parent is a file, the
// directory does not exist, the path is a directory).
TEST(Reliability, BasisOutputPathThatCannotBeWritten)
{
  namespace fs = std::filesystem;
  const HarmonicBasis basis = defaultBasis(positions(makeSphere(200, Sampling::kFibonacci)), 4);
  const ScratchDirectory scratch("reliability_out");
  const fs::path dir = scratch.path();
  const std::string file = (dir / "a_file").string();
  std::ofstream(file) << "x";
  for (const std::string& path :
       {file + "/basis.pbmh", (dir / "no_such_dir" / "basis.pbmh").string(), dir.string(), std::string()}) {
    std::string error;
    EXPECT_FALSE(saveHarmonicBasis(path, basis, error)) << path;
    EXPECT_FALSE(error.empty()) << path;
    EXPECT_EQ(error.find('\n'), std::string::npos) << error;
  }
  EXPECT_EQ(scratch.entries(), std::vector<std::string>{"a_file"}) << "no temporary left behind";
}

// ---- memory guard ----

TEST(Reliability, DefaultMemoryLimitIsAFractionOfPhysicalMemory)
{
  const double physical = static_cast<double>(::sysconf(_SC_PHYS_PAGES)) * static_cast<double>(::sysconf(_SC_PAGE_SIZE));
  const std::size_t limit = defaultMemoryLimitBytes();
  EXPECT_GT(limit, 0u);
  EXPECT_LE(static_cast<double>(limit), 0.75 * physical + 1.0);
  EXPECT_EQ(EigenSolverOptions().memory_limit_bytes, limit);
  EXPECT_EQ(HarmonicsOptions().solver.memory_limit_bytes, limit);
}

// The estimate covers the N x n basis and the dense path (which also serves n close to N above
// dense_limit), so the guard sees what will be allocated.
TEST(Reliability, MemoryEstimateCoversTheBasis)
{
  const EigenSolverOptions options;
  const Eigen::Index N = 100000, nnz = 100 * N;
  for (int n : {10, 300, 3000})
    EXPECT_GE(estimateEigenSolverBytes(N, nnz, n, options) - estimateEigenSolverBytes(N, nnz, 1, options),
              static_cast<std::size_t>(8 * N * (n - 1)))
        << n;
  // dense path: 3 dense N x N matrices at the peak plus the basis, also for n close to N
  EXPECT_GE(estimateEigenSolverBytes(3000, 30000, 2995, options), 8u * (3u * 3000u * 3000u + 3000u * 2995u));
  EXPECT_GE(estimateEigenSolverBytes(1000, 10000, 5, options), 8u * 3u * 1000u * 1000u);
}

// A solve that cannot fit the default limit is refused at once, with the estimate in the message,
// instead of being killed by the OOM killer (2 million rows, 4,000 bases: ~200 GB).
TEST(Reliability, MemoryGuardRefusesWithTheEstimate)
{
  const Eigen::Index N = 2000000;
  LaplaceOperator op;
  op.stiffness.resize(N, N);
  op.stiffness.setIdentity();
  op.mass = Eigen::VectorXd::Ones(N);
  HarmonicsOptions options;
  options.number_of_bases = 4000;
  const double estimate_gib =
      estimateEigenSolverBytes(N, N, 4000, options.solver) / (1024.0 * 1024.0 * 1024.0);
  ASSERT_GT(estimate_gib * 1024.0 * 1024.0 * 1024.0, static_cast<double>(defaultMemoryLimitBytes()));
  HarmonicBasis basis;
  std::string error;
  EXPECT_FALSE(computeManifoldHarmonics(op, options, basis, error));
  EXPECT_NE(error.find("the eigen solve needs about"), std::string::npos) << error;
  EXPECT_NE(error.find("GiB, over the limit of"), std::string::npos) << error;
  std::ostringstream expected;
  expected << estimate_gib;
  EXPECT_NE(error.find(expected.str()), std::string::npos) << error << " (estimate " << expected.str() << ")";
  EXPECT_EQ(basis.size(), 0);
  // 0 = no limit: the same request then passes the guard (and fails later for its own reason,
  // never reached here: only the guard is tested) -- check the estimate path only.
}

// ---- parameters that make no sense ----

TEST(Reliability, InvalidHeatTimeIsAnError)
{
  const Cloud::Ptr cloud = positions(makeSphere(300, Sampling::kFibonacci));
  for (const double t : {-1.0, 0.0, std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity()}) {
    auto mh = harmonicsObject(cloud, 4);
    mh->getLaplacian().setHeatTime(t);
    HarmonicBasis basis;
    testing::internal::CaptureStderr();
    EXPECT_FALSE(mh->compute(basis)) << t;
    testing::internal::GetCapturedStderr();
    EXPECT_NE(mh->getLastError().find("heat time t and cutoff delta must be positive and finite"), std::string::npos)
        << mh->getLastError();
  }
}

// ---- fuzzer findings ----

// Found by the CI fuzz run (2026-12-13): a 12 x 10 organized grid (spacing 0.1 on the saddle
// z = 1 + x y, with NaN holes) with one point moved 2e8 away. The far point was fetched while the
// boundary cells grew their neighbourhoods and its bisector closed every boundary cell facing it:
// areas up to 1e9 instead of ~1e-2, masses spanning 17 orders, and the dense solver's first
// eigenvalue came out 3.7e-6 instead of 0 (the second of the two zeros at 0.17). The boundary
// reach (VoronoiAreaEstimation: neighbours beyond 8 x the 15th neighbour's distance do not clip)
// keeps those cells open, so they are closed at the site. The stray point is its own component.
TEST(Reliability, FuzzRegressionFarOutlierDoesNotInflateBoundaryCells)
{
  Cloud::Ptr grid(new Cloud(12, 10));
  for (int j = 0; j < 10; ++j)
    for (int i = 0; i < 12; ++i) {
      const float x = 0.1f * i, y = 0.1f * j;
      (*grid)(i, j) = (i * 7 + j * 3) % 5 == 0 ? pcl::PointXYZ(kNaN, kNaN, kNaN) : pcl::PointXYZ(x, y, 1.0f + x * y);
    }
  grid->is_dense = false;
  const Outcome clean = harmonics(grid, 4);
  (*grid)(6, 0).y = -2.1417e8f; // the stray point
  const Outcome o = harmonics(grid, 4);
  ASSERT_TRUE(clean.ok) << clean.error;
  ASSERT_TRUE(o.ok) << o.error;
  EXPECT_EQ(clean.basis.component_count, 1);
  EXPECT_EQ(o.basis.component_count, 2);
  // Every cell of the grid keeps a grid-sized area (full cells are 0.01 x the saddle's stretch).
  const Eigen::Index stray = std::find(o.basis.point_indices.begin(), o.basis.point_indices.end(), 6) -
                             o.basis.point_indices.begin();
  for (Eigen::Index r = 0; r < o.basis.mass.size(); ++r) {
    if (r != stray) {
      EXPECT_LT(o.basis.mass(r), 0.05) << "row " << r;
    }
  }
  // Two exact-enough zeros, then the grid's own spectrum: the stray point changes nothing else
  // beyond the heat time it shifts.
  EXPECT_LE(o.basis.eigenvalues(1), 1e-9 * o.basis.eigenvalues(3));
  EXPECT_GT(o.basis.eigenvalues(2), 1.0);
  EXPECT_NEAR(o.basis.eigenvalues(2), clean.basis.eigenvalues(1), 0.1 * clean.basis.eigenvalues(1));
}

// ---- the default eigen solver's preconditioned path ----

// The default method on a cloud with enough aggregates takes the LOBPCG with the coarse start
// (coarse_space.h) and must give the direct solve's eigenpairs: here so that the sanitizers see
// that path too (sparsifier, aggregates, coarse pencil, LOBPCG, products in elimination order).
TEST(Reliability, DefaultSolverCoarseStartPathMatchesTheDirectSolve)
{
  // ~32 points per aggregate on a Fibonacci sphere: 8,000 points give ~250, above the 10 per
  // block column that 9 wanted pairs plus 8 guards need.
  const Cloud::Ptr cloud = positions(makeSphere(8000, Sampling::kFibonacci));
  const LaplaceOperator op = defaultOperator(cloud);
  const int n = 9; // l = 0, 1, 2 complete: no multiplet is cut
  EigenSolverOptions automatic, direct;
  direct.method = EigenMethod::kBlockLanczos;
  EigenSolverResult a, d;
  std::string error;
  ASSERT_TRUE(solveSmallestEigenpairs(op.stiffness, op.mass, n, automatic, a, error)) << error;
  ASSERT_TRUE(solveSmallestEigenpairs(op.stiffness, op.mass, n, direct, d, error)) << error;
  EXPECT_GT(a.start_aggregates, 0) << "the coarse start was not taken";
  EXPECT_GT(a.lobpcg_iterations, 0);
  const double top = d.eigenvalues(n - 1);
  for (int i = 0; i < n; ++i)
    EXPECT_NEAR(a.eigenvalues(i), d.eigenvalues(i), 1e-9 * top) << "i = " << i;
  // M-orthonormal and each vector in the direct solve's span (the sphere's l = 1 triplet and l = 2
  // quintet are split only by the sampling, so compare subspaces, not columns).
  const Eigen::MatrixXd G = a.vectors.transpose() * op.mass.asDiagonal() * a.vectors;
  EXPECT_LE((G - Eigen::MatrixXd::Identity(n, n)).cwiseAbs().maxCoeff(), 1e-8);
  const Eigen::MatrixXd overlap = d.vectors.transpose() * op.mass.asDiagonal() * a.vectors;
  for (int c = 0; c < n; ++c)
    EXPECT_NEAR(overlap.col(c).norm(), 1.0, 1e-6) << "column " << c;
}
