/*
 * Tests for the comparison operators (paper sections 3.5 and 5.2): hand-computed small examples,
 * exact identities, analytic Laplacians on flat lattices, failure behaviour.
 */
#include <pcl_pbmh/comparison_operators.h>
#include <pcl_pbmh/laplace_operator.h>
#include <pcl_pbmh/radius_graph.h>

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <Eigen/Geometry>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <random>
#include <vector>

namespace {

using pcl_pbmh::buildBelkinOperator;
using pcl_pbmh::buildGraphLaplacian;
using pcl_pbmh::buildRadiusGraph;
using pcl_pbmh::GraphLaplacianKind;
using pcl_pbmh::LaplaceOperator;
using pcl_pbmh::OperatorType;

Eigen::Matrix3Xd
constantNormals(Eigen::Index n, const Eigen::Vector3d& normal)
{
  return normal.replicate(1, n);
}

bool
bitwiseEqual(const Eigen::SparseMatrix<double>& a, const Eigen::SparseMatrix<double>& b)
{
  if (a.rows() != b.rows() || a.cols() != b.cols() || a.nonZeros() != b.nonZeros())
    return false;
  return std::memcmp(a.outerIndexPtr(), b.outerIndexPtr(), sizeof(int) * (a.outerSize() + 1)) == 0 &&
         std::memcmp(a.innerIndexPtr(), b.innerIndexPtr(), sizeof(int) * a.nonZeros()) == 0 &&
         std::memcmp(a.valuePtr(), b.valuePtr(), sizeof(double) * a.nonZeros()) == 0;
}

bool
bitwiseSymmetric(const Eigen::SparseMatrix<double>& s)
{
  const Eigen::SparseMatrix<double> st = s.transpose();
  return bitwiseEqual(s, st);
}

// ---------------------------------------------------------------------------------------------
// Operator names

TEST(OperatorTypeNames, RoundTripAndUnknown)
{
  const OperatorType all[] = {OperatorType::kPbmhb,           OperatorType::kBelkin,
                              OperatorType::kBelkinSymmetrized, OperatorType::kGraphNormalized,
                              OperatorType::kGraphKirchhoff,  OperatorType::kGraphTutte};
  const char* names[] = {"pbmhb", "belkin", "belkin_sym", "graph", "kirchhoff", "tutte"};
  for (int k = 0; k < 6; ++k) {
    EXPECT_STREQ(pcl_pbmh::operatorTypeName(all[k]), names[k]);
    OperatorType parsed = OperatorType::kPbmhb;
    ASSERT_TRUE(pcl_pbmh::parseOperatorType(names[k], parsed));
    EXPECT_EQ(parsed, all[k]);
  }
  OperatorType untouched = OperatorType::kGraphTutte;
  EXPECT_FALSE(pcl_pbmh::parseOperatorType("Belkin", untouched));
  EXPECT_FALSE(pcl_pbmh::parseOperatorType("", untouched));
  EXPECT_EQ(untouched, OperatorType::kGraphTutte);
}

// ---------------------------------------------------------------------------------------------
// Belkin: a four-point example computed by hand.
//
// p0 = (0,0), p1 = (1,0), p2 = (0,1), p3 = (2,0.8) in the plane z = 0, normals +z.
// Delaunay: the circumcircle of (p0,p1,p2) has centre (0.5,0.5), radius^2 0.5, and p3 is at
// squared distance 2.34 from its centre: outside, so the triangles are T1 = (p0,p1,p2) with
// area 0.5 and T2 = (p1,p3,p2) with area |(1,0.8) x (-1,1)| / 2 = 1.8 / 2 = 0.9.
// Squared distances: 01: 1, 02: 1, 03: 4.64, 12: 2, 13: 1.64, 23: 4.04.
// delta = 3 (delta^2 = 9 > 4.64: complete graph), delta/2 = 1.5, (delta/2)^2 = 2.25:
//   row 0 keeps {p1,p2} -> T1 only;  row 1 keeps {p0,p2,p3} -> T1 and T2;
//   row 2 keeps {p0,p1} -> T1 only;  row 3 keeps {p1} -> no triangle: zero row.
// t = 0.5: 1/(4 pi t^2) = 1/pi, exp(-d2/4t) = exp(-d2/2). Weights w_pq = exp(-d2/2) A_q / (3 pi):
//   w01 = w02 = 0.5 e^-0.5 / (3 pi)
//   w10 = 0.5 e^-0.5 / (3 pi), w12 = (0.5 + 0.9) e^-1 / (3 pi), w13 = 0.9 e^-0.82 / (3 pi)
//   w20 = 0.5 e^-0.5 / (3 pi), w21 = 0.5 e^-1 / (3 pi)
// S = -L: S_pq = -w_pq, S_pp = sum_q w_pq.

struct FourPoints
{
  Eigen::Matrix3Xd points{3, 4};
  Eigen::MatrixXd expected_s = Eigen::MatrixXd::Zero(4, 4);
  FourPoints()
  {
    points << 0, 1, 0, 2, 0, 0, 1, 0.8, 0, 0, 0, 0;
    const double c = 1.0 / (3.0 * M_PI);
    const double w01 = 0.5 * std::exp(-0.5) * c, w02 = w01;
    const double w10 = 0.5 * std::exp(-0.5) * c, w12 = 1.4 * std::exp(-1.0) * c, w13 = 0.9 * std::exp(-0.82) * c;
    const double w20 = 0.5 * std::exp(-0.5) * c, w21 = 0.5 * std::exp(-1.0) * c;
    expected_s << w01 + w02, -w01, -w02, 0, //
        -w10, w10 + w12 + w13, -w12, -w13,  //
        -w20, -w21, w20 + w21, 0,           //
        0, 0, 0, 0;
  }
};

TEST(BelkinOperator, FourPointHandExample)
{
  const FourPoints ex;
  const auto graph = buildRadiusGraph(ex.points, 3.0);
  const LaplaceOperator op =
      buildBelkinOperator(ex.points, constantNormals(4, Eigen::Vector3d::UnitZ()), graph, 0.5, false);
  ASSERT_EQ(op.size(), 4);
  EXPECT_FALSE(op.symmetric);
  EXPECT_EQ(op.parameters.type, OperatorType::kBelkin);
  EXPECT_EQ(op.parameters.delta, 3.0);
  EXPECT_EQ(op.parameters.t, 0.5);
  EXPECT_TRUE(op.mass.isOnes());
  const Eigen::MatrixXd s = Eigen::MatrixXd(op.stiffness);
  EXPECT_LT((s - ex.expected_s).cwiseAbs().maxCoeff(), 1e-15) << s;
  // Non-symmetric as the paper says: w12 != w21, w13 != w31 = 0.
  EXPECT_GT(std::abs(s(1, 2) - s(2, 1)), 0.01);
}

TEST(BelkinOperator, FourPointSymmetrizedAndItsRowSums)
{
  const FourPoints ex;
  const auto graph = buildRadiusGraph(ex.points, 3.0);
  const LaplaceOperator op =
      buildBelkinOperator(ex.points, constantNormals(4, Eigen::Vector3d::UnitZ()), graph, 0.5, true);
  ASSERT_EQ(op.size(), 4);
  EXPECT_TRUE(op.symmetric);
  EXPECT_EQ(op.parameters.type, OperatorType::kBelkinSymmetrized);
  EXPECT_TRUE(bitwiseSymmetric(op.stiffness));
  const Eigen::MatrixXd expected = 0.5 * (ex.expected_s + ex.expected_s.transpose());
  EXPECT_LT((Eigen::MatrixXd(op.stiffness) - expected).cwiseAbs().maxCoeff(), 1e-15);
  // The trivial symmetrisation loses the constant null vector: S 1 = (column sums of S) / 2,
  // e.g. row 3: (S_31 + S_13)/2 = -w13/2 != 0.
  const Eigen::VectorXd row_sums = op.stiffness * Eigen::VectorXd::Ones(4);
  const Eigen::VectorXd expected_sums = 0.5 * ex.expected_s.colwise().sum().transpose();
  EXPECT_LT((row_sums - expected_sums).cwiseAbs().maxCoeff(), 1e-15);
  EXPECT_GT(std::abs(row_sums[3]), 0.02);
}

TEST(BelkinOperator, InvariantUnderRigidMotionAndNormalFlip)
{
  const FourPoints ex;
  const Eigen::Matrix3d r = (Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized())).toRotationMatrix();
  const Eigen::Vector3d shift(10.0, -4.0, 2.5);
  const Eigen::Matrix3Xd moved = (r * ex.points).colwise() + shift;
  Eigen::Matrix3Xd normals = constantNormals(4, r * Eigen::Vector3d::UnitZ());
  normals.col(1) *= -1.0;  // orientation does not matter
  normals.col(2) *= 3.0;   // nor the length (normalised internally)
  const auto graph = buildRadiusGraph(moved, 3.0);
  const LaplaceOperator op = buildBelkinOperator(moved, normals, graph, 0.5, false);
  ASSERT_EQ(op.size(), 4);
  EXPECT_LT((Eigen::MatrixXd(op.stiffness) - ex.expected_s).cwiseAbs().maxCoeff(), 1e-13);
}

// ---------------------------------------------------------------------------------------------
// Belkin on a flat hexagonal lattice: analytic Laplacians.
//
// On the plane, 1/(4 pi t^2) int exp(-r^2/4t) (f(q) - f(p)) dq = Delta f exactly for quadratic f;
// truncating at radius rho = delta/2 keeps the fraction 1 - e^-u (1 + u), u = rho^2 / 4t, of the
// second moment. The triangular lattice has a unique Delaunay triangulation whose lumped vertex
// areas (6 triangles x area / 3) equal the Voronoi areas, and the kernel is wide (sqrt(t) = h), so
// the lattice sum matches the integral to far below the tolerance.

struct HexLattice
{
  Eigen::Matrix3Xd points;
  std::vector<int> interior; ///< points whose whole delta/2-ball lies inside the lattice
};

HexLattice
hexLattice(double h, double radius, double interior_radius, const Eigen::Matrix3d& rotation)
{
  std::vector<Eigen::Vector3d> pts;
  const int k = static_cast<int>(std::ceil(2.0 * radius / h)) + 1;
  for (int i = -k; i <= k; ++i)
    for (int j = -k; j <= k; ++j) {
      const Eigen::Vector3d v(h * (i + 0.5 * j), h * std::sqrt(3.0) / 2.0 * j, 0.0);
      if (v.norm() <= radius)
        pts.push_back(v);
    }
  HexLattice lat;
  lat.points.resize(3, pts.size());
  for (std::size_t i = 0; i < pts.size(); ++i) {
    lat.points.col(i) = rotation * pts[i];
    if (pts[i].norm() <= interior_radius)
      lat.interior.push_back(static_cast<int>(i));
  }
  return lat;
}

class BelkinFlat : public testing::TestWithParam<bool> // rotated out of the xy-plane or not
{};

TEST_P(BelkinFlat, QuadraticGivesFourLinearGivesZero)
{
  // rho = 8.1 h: no lattice distance (h sqrt(i^2 + ij + j^2), e.g. 8 h or sqrt(67) h) is within
  // rounding of it, so the delta/2 rule keeps a centrally symmetric set of vertices.
  const double h = 0.1, t = h * h, rho = 8.1 * h, delta = 2.0 * rho;
  const Eigen::Matrix3d rot =
      GetParam() ? Eigen::AngleAxisd(1.1, Eigen::Vector3d(0.3, -1.0, 0.4).normalized()).toRotationMatrix()
                 : Eigen::Matrix3d::Identity();
  const HexLattice lat = hexLattice(h, rho + 4.0 * h, 2.0 * h, rot);
  ASSERT_GE(lat.interior.size(), 7u);
  const Eigen::Index n = lat.points.cols();
  const auto graph = buildRadiusGraph(lat.points, delta);
  const LaplaceOperator op =
      buildBelkinOperator(lat.points, constantNormals(n, rot * Eigen::Vector3d::UnitZ()), graph, t, false);
  ASSERT_EQ(op.size(), n);

  // In-plane coordinates (x, y) of every point.
  const Eigen::Matrix3Xd plane = rot.transpose() * lat.points;
  const Eigen::VectorXd quad = plane.row(0).array().square() + plane.row(1).array().square();
  const Eigen::VectorXd lin = 3.0 * plane.row(0).array() - 2.0 * plane.row(1).array() + 5.0;
  const Eigen::VectorXd lq = op.apply(quad), ll = op.apply(lin);
  // The kept triangles end inside the delta/2 ball (vertices at the rim get partial areas): the
  // effective cutoff is about rho - h/2, where the kernel's lost second moment is ~5e-5 of 4.
  for (int i : lat.interior) {
    EXPECT_NEAR(lq[i], 4.0, 2e-4) << "point " << i;
    EXPECT_NEAR(ll[i], 0.0, 1e-9) << "point " << i; // the lattice is centrally symmetric
  }
}

INSTANTIATE_TEST_SUITE_P(BelkinOperator, BelkinFlat, testing::Bool());

// ---------------------------------------------------------------------------------------------
// Belkin: identities and determinism on a curved, irregular cloud.

/// Random (Poisson) points on the unit sphere.
Eigen::Matrix3Xd
noisySphere(int n, unsigned seed)
{
  std::mt19937 rng(seed);
  std::normal_distribution<double> g;
  Eigen::Matrix3Xd p(3, n);
  for (int i = 0; i < n; ++i)
    p.col(i) = Eigen::Vector3d(g(rng), g(rng), g(rng)).normalized();
  return p;
}

TEST(BelkinOperator, RowsSumToZeroAndThreadCountIndependent)
{
  const Eigen::Matrix3Xd p = noisySphere(1500, 1);
  const auto graph = buildRadiusGraph(p, 0.35);
  const double t = 0.003;
  const LaplaceOperator op1 = buildBelkinOperator(p, p, graph, t, false, 1);
  const LaplaceOperator op3 = buildBelkinOperator(p, p, graph, t, false, 3);
  ASSERT_EQ(op1.size(), 1500);
  EXPECT_TRUE(bitwiseEqual(op1.stiffness, op3.stiffness));
  const Eigen::VectorXd row_sums = op1.stiffness * Eigen::VectorXd::Ones(1500);
  const Eigen::VectorXd diag = op1.stiffness.diagonal();
  for (int i = 0; i < 1500; ++i)
    EXPECT_LE(std::abs(row_sums[i]), 1e-13 * diag[i]) << i;
  // Off-diagonal entries are <= 0, diagonal >= 0 (a weighted graph Laplacian per row).
  for (int k = 0; k < op1.stiffness.outerSize(); ++k)
    for (Eigen::SparseMatrix<double>::InnerIterator it(op1.stiffness, k); it; ++it)
      EXPECT_TRUE(it.row() == it.col() ? it.value() >= 0.0 : it.value() <= 0.0);

  const LaplaceOperator sym = buildBelkinOperator(p, p, graph, t, true, 2);
  EXPECT_TRUE(bitwiseSymmetric(sym.stiffness));
  const Eigen::SparseMatrix<double> expected =
      (op1.stiffness + Eigen::SparseMatrix<double>(op1.stiffness.transpose())) * 0.5;
  EXPECT_LT((Eigen::MatrixXd(sym.stiffness) - Eigen::MatrixXd(expected)).cwiseAbs().maxCoeff(), 1e-15);
}

TEST(BelkinOperator, SphereLaplacianOfZ)
{
  // Unit sphere (Fibonacci sampling, n = 2000, h = sqrt(4 pi / n) ~ 0.079), f = z, Delta f = -2 z.
  // With t = 2 h^2 and delta/2 = 5 sqrt(t) the error of Belkin's operator is a few percent (O(t)
  // kernel bias, tangent-plane integration over a neighbourhood of radius ~0.56), which bounds
  // the tolerance. The trivial symmetrisation is far off (paper section 5.1: "does not converge").
  const int n = 2000;
  Eigen::Matrix3Xd p(3, n);
  for (int i = 0; i < n; ++i) {
    const double z = 1.0 - (2.0 * i + 1.0) / n, r = std::sqrt(1.0 - z * z), a = i * M_PI * (3.0 - std::sqrt(5.0));
    p.col(i) = Eigen::Vector3d(r * std::cos(a), r * std::sin(a), z);
  }
  const double h = std::sqrt(4.0 * M_PI / n);
  const double t = 2.0 * h * h, delta = 2.0 * 5.0 * std::sqrt(t);
  const auto graph = buildRadiusGraph(p, delta);
  const Eigen::VectorXd z = p.row(2).transpose();
  const double ref = (2.0 * z).norm();
  const double err = (buildBelkinOperator(p, p, graph, t, false).apply(z) + 2.0 * z).norm() / ref;
  const double err_sym = (buildBelkinOperator(p, p, graph, t, true).apply(z) + 2.0 * z).norm() / ref;
  EXPECT_LT(err, 0.15);
  EXPECT_GT(err_sym, 1.0);
  std::printf("Belkin on the unit sphere (n %d, t = 2 h^2): relative RMS error of L z vs -2 z: %.4f "
              "(symmetrised: %.4f)\n",
              n, err, err_sym);
}

TEST(BelkinOperator, SquareLatticeTiesAreDeterministic)
{
  // Cocircular projected neighbourhoods everywhere: the result must not depend on threads and
  // rows must still sum to zero.
  const double h = 0.25;
  std::vector<Eigen::Vector3d> pts;
  for (int i = -12; i <= 12; ++i)
    for (int j = -12; j <= 12; ++j)
      pts.emplace_back(h * i, h * j, 0.0);
  Eigen::Matrix3Xd p(3, pts.size());
  for (std::size_t i = 0; i < pts.size(); ++i)
    p.col(i) = pts[i];
  const auto graph = buildRadiusGraph(p, 2.0);
  const Eigen::Matrix3Xd nrm = constantNormals(p.cols(), Eigen::Vector3d::UnitZ());
  const LaplaceOperator a = buildBelkinOperator(p, nrm, graph, h * h, false, 1);
  const LaplaceOperator b = buildBelkinOperator(p, nrm, graph, h * h, false, 2);
  ASSERT_EQ(a.size(), p.cols());
  EXPECT_TRUE(bitwiseEqual(a.stiffness, b.stiffness));
  EXPECT_LT((a.stiffness * Eigen::VectorXd::Ones(p.cols())).cwiseAbs().maxCoeff(), 1e-12);
}

TEST(BelkinOperator, NonFiniteAndIsolatedPointsGiveZeroRows)
{
  FourPoints ex;
  Eigen::Matrix3Xd p(3, 6);
  p.leftCols(4) = ex.points;
  p.col(4) = Eigen::Vector3d(std::numeric_limits<double>::quiet_NaN(), 0, 0);
  p.col(5) = Eigen::Vector3d(100, 100, 100); // isolated
  Eigen::Matrix3Xd nrm = constantNormals(6, Eigen::Vector3d::UnitZ());
  nrm.col(2).setZero(); // a zero normal: row 2 becomes a zero row
  const auto graph = buildRadiusGraph(p, 3.0);
  const LaplaceOperator op = buildBelkinOperator(p, nrm, graph, 0.5, false);
  ASSERT_EQ(op.size(), 6);
  const Eigen::MatrixXd s = Eigen::MatrixXd(op.stiffness);
  EXPECT_TRUE(s.row(2).isZero(0.0));
  EXPECT_TRUE(s.row(4).isZero(0.0));
  EXPECT_TRUE(s.row(5).isZero(0.0));
  EXPECT_TRUE(s.col(4).isZero(0.0));
  // Rows 0, 1 are unaffected (point 2 still triangulates as a neighbour).
  EXPECT_LT((s.block(0, 0, 2, 4) - ex.expected_s.topRows(2)).cwiseAbs().maxCoeff(), 1e-15);
  EXPECT_TRUE(s.allFinite());
}

TEST(BelkinOperator, RejectsBadInput)
{
  const FourPoints ex;
  const auto graph = buildRadiusGraph(ex.points, 3.0);
  const Eigen::Matrix3Xd nrm = constantNormals(4, Eigen::Vector3d::UnitZ());
  EXPECT_EQ(buildBelkinOperator(ex.points, nrm.leftCols(3), graph, 0.5, false).size(), 0);
  EXPECT_EQ(buildBelkinOperator(ex.points, nrm, graph, 0.0, false).size(), 0);
  EXPECT_EQ(buildBelkinOperator(ex.points, nrm, graph, -1.0, false).size(), 0);
  EXPECT_EQ(buildBelkinOperator(ex.points, nrm, graph, std::numeric_limits<double>::quiet_NaN(), false).size(), 0);
  const auto other = buildRadiusGraph(Eigen::Matrix3Xd::Zero(3, 5), 1.0);
  EXPECT_EQ(buildBelkinOperator(ex.points, nrm, other, 0.5, false).size(), 0);
  auto broken = graph;
  broken.indices[0] = 7; // out of range
  EXPECT_EQ(buildBelkinOperator(ex.points, nrm, broken, 0.5, false).size(), 0);
  broken = graph;
  broken.offsets.back() += 1; // inconsistent sizes
  EXPECT_EQ(buildBelkinOperator(ex.points, nrm, broken, 0.5, false).size(), 0);
  // Empty cloud: a valid, empty operator.
  const Eigen::Matrix3Xd none(3, 0);
  EXPECT_EQ(buildBelkinOperator(none, none, buildRadiusGraph(none, 1.0), 0.5, false).size(), 0);
}

// ---------------------------------------------------------------------------------------------
// Graph Laplacians: a path and a star with explicit matrices.

/// Path 0-1-2-3 with unit spacing (radius 1: only consecutive points are linked), an isolated
/// point 4 and a NaN point 5 (isolated by the graph).
Eigen::Matrix3Xd
pathPoints()
{
  Eigen::Matrix3Xd p = Eigen::Matrix3Xd::Zero(3, 6);
  p.row(0) << 0, 1, 2, 3, 10, std::numeric_limits<double>::quiet_NaN();
  return p;
}

TEST(GraphLaplacian, PathKirchhoff)
{
  const auto graph = buildRadiusGraph(pathPoints(), 1.0);
  const LaplaceOperator op = buildGraphLaplacian(graph, GraphLaplacianKind::kKirchhoff);
  ASSERT_EQ(op.size(), 6);
  Eigen::MatrixXd k = Eigen::MatrixXd::Zero(6, 6);
  k.topLeftCorner(4, 4) << 1, -1, 0, 0, -1, 2, -1, 0, 0, -1, 2, -1, 0, 0, -1, 1;
  EXPECT_EQ(Eigen::MatrixXd(op.stiffness), k);
  EXPECT_TRUE(op.mass.isOnes());
  EXPECT_TRUE(op.symmetric);
  EXPECT_EQ(op.parameters.type, OperatorType::kGraphKirchhoff);
  EXPECT_EQ(op.parameters.delta, 1.0);
  EXPECT_EQ(op.parameters.t, 0.0);
}

TEST(GraphLaplacian, PathNormalized)
{
  const auto graph = buildRadiusGraph(pathPoints(), 1.0);
  const LaplaceOperator op = buildGraphLaplacian(graph, GraphLaplacianKind::kNormalized);
  ASSERT_EQ(op.size(), 6);
  const double a = 1.0 / std::sqrt(2.0); // 1/sqrt(1*2)
  Eigen::MatrixXd g = Eigen::MatrixXd::Zero(6, 6);
  g.topLeftCorner(4, 4) << 1, -a, 0, 0, -a, 1, -0.5, 0, 0, -0.5, 1, -a, 0, 0, -a, 1;
  EXPECT_LT((Eigen::MatrixXd(op.stiffness) - g).cwiseAbs().maxCoeff(), 1e-16);
  EXPECT_TRUE(op.mass.isOnes());
  EXPECT_EQ(op.parameters.type, OperatorType::kGraphNormalized);
  // Null vector D^1/2 1 (zero at the isolated points), not 1.
  Eigen::VectorXd sqrt_d(6);
  sqrt_d << 1, std::sqrt(2.0), std::sqrt(2.0), 1, 0, 0;
  EXPECT_LT((op.stiffness * sqrt_d).cwiseAbs().maxCoeff(), 1e-15);
  EXPECT_GT((op.stiffness * Eigen::VectorXd::Ones(6)).cwiseAbs().maxCoeff(), 0.2);
}

TEST(GraphLaplacian, PathTutteIsExactlyMinusIMinusDInvA)
{
  const auto graph = buildRadiusGraph(pathPoints(), 1.0);
  const LaplaceOperator op = buildGraphLaplacian(graph, GraphLaplacianKind::kTutte);
  ASSERT_EQ(op.size(), 6);
  Eigen::VectorXd mass(6);
  mass << 1, 2, 2, 1, 1, 1; // D, unit mass for the isolated points
  EXPECT_EQ(op.mass, mass);
  EXPECT_EQ(op.parameters.type, OperatorType::kGraphTutte);
  // L = -M^-1 S applied to the unit vectors gives -T = -(I - D^-1 A) column by column.
  Eigen::MatrixXd t = Eigen::MatrixXd::Zero(6, 6);
  t.topLeftCorner(4, 4) << 1, -1, 0, 0, -0.5, 1, -0.5, 0, 0, -0.5, 1, -0.5, 0, 0, -1, 1;
  Eigen::MatrixXd l(6, 6);
  for (int j = 0; j < 6; ++j)
    l.col(j) = op.apply(Eigen::VectorXd::Unit(6, j));
  EXPECT_EQ(l, -t);
  EXPECT_TRUE(bitwiseSymmetric(op.stiffness));
}

TEST(GraphLaplacian, Star)
{
  // Centre 0, leaves at distance 1 along +x, -x, +y; leaves are >= sqrt(2) > 1.2 apart.
  Eigen::Matrix3Xd p = Eigen::Matrix3Xd::Zero(3, 4);
  p.col(1) = Eigen::Vector3d(1, 0, 0);
  p.col(2) = Eigen::Vector3d(-1, 0, 0);
  p.col(3) = Eigen::Vector3d(0, 1, 0);
  const auto graph = buildRadiusGraph(p, 1.2);
  Eigen::MatrixXd k(4, 4);
  k << 3, -1, -1, -1, -1, 1, 0, 0, -1, 0, 1, 0, -1, 0, 0, 1;
  EXPECT_EQ(Eigen::MatrixXd(buildGraphLaplacian(graph, GraphLaplacianKind::kKirchhoff).stiffness), k);
  const double a = 1.0 / std::sqrt(3.0);
  Eigen::MatrixXd g(4, 4);
  g << 1, -a, -a, -a, -a, 1, 0, 0, -a, 0, 1, 0, -a, 0, 0, 1;
  EXPECT_LT((Eigen::MatrixXd(buildGraphLaplacian(graph, GraphLaplacianKind::kNormalized).stiffness) - g)
                .cwiseAbs()
                .maxCoeff(),
            1e-16);
  const LaplaceOperator tutte = buildGraphLaplacian(graph, GraphLaplacianKind::kTutte);
  EXPECT_EQ(Eigen::MatrixXd(tutte.stiffness), k);
  EXPECT_EQ(tutte.mass, Eigen::Vector4d(3, 1, 1, 1));
  // Star spectrum of G: {0, 1, 1, 2}.
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(g);
  EXPECT_LT((es.eigenvalues() - Eigen::Vector4d(0, 1, 1, 2)).cwiseAbs().maxCoeff(), 1e-14);
}

TEST(GraphLaplacian, IdentitiesOnRandomCloud)
{
  const Eigen::Matrix3Xd p = noisySphere(2000, 8);
  const auto graph = buildRadiusGraph(p, 0.15);
  const Eigen::VectorXd ones = Eigen::VectorXd::Ones(2000);
  Eigen::VectorXd sqrt_d(2000);
  for (int i = 0; i < 2000; ++i)
    sqrt_d[i] = std::sqrt(static_cast<double>(graph.degree(i)));
  for (auto kind : {GraphLaplacianKind::kNormalized, GraphLaplacianKind::kKirchhoff, GraphLaplacianKind::kTutte}) {
    const LaplaceOperator op = buildGraphLaplacian(graph, kind, 3);
    ASSERT_EQ(op.size(), 2000);
    EXPECT_TRUE(bitwiseSymmetric(op.stiffness));
    EXPECT_TRUE(bitwiseEqual(op.stiffness, buildGraphLaplacian(graph, kind, 1).stiffness));
    if (kind == GraphLaplacianKind::kNormalized) {
      EXPECT_LT((op.stiffness * sqrt_d).cwiseAbs().maxCoeff(), 1e-13);
    }
    else {
      EXPECT_EQ((op.stiffness * ones).cwiseAbs().maxCoeff(), 0.0); // exact: integers
    }
    // Tutte: L = -(I - D^-1 A) on a random vector, against a direct evaluation from the graph.
    if (kind == GraphLaplacianKind::kTutte) {
      std::mt19937 rng(2);
      std::uniform_real_distribution<double> u(-1, 1);
      Eigen::VectorXd f(2000);
      for (int i = 0; i < 2000; ++i)
        f[i] = u(rng);
      const Eigen::VectorXd lf = op.apply(f);
      for (int i = 0; i < 2000; ++i) {
        const int d = graph.degree(i);
        double mean = 0.0;
        for (std::int64_t k = graph.offsets[i]; k < graph.offsets[i + 1]; ++k)
          mean += f[graph.indices[k]];
        const double expected = d > 0 ? -(f[i] - mean / d) : 0.0;
        EXPECT_NEAR(lf[i], expected, 1e-14 * (1.0 + std::abs(f[i]))) << i;
      }
    }
  }
}

TEST(GraphLaplacian, RejectsMalformedOrAsymmetricGraph)
{
  auto graph = buildRadiusGraph(pathPoints(), 1.0);
  auto asymmetric = graph;
  // Drop edge 1 -> 0 but keep 0 -> 1: rewrite row 1 as {2} only.
  asymmetric.indices = {1, 2, 1, 3, 2};
  asymmetric.squared_distances = {1, 1, 1, 1, 1};
  asymmetric.offsets = {0, 1, 2, 4, 5, 5, 5};
  EXPECT_EQ(buildGraphLaplacian(asymmetric, GraphLaplacianKind::kKirchhoff).size(), 0);
  auto self_loop = graph;
  self_loop.indices[0] = 0;
  EXPECT_EQ(buildGraphLaplacian(self_loop, GraphLaplacianKind::kTutte).size(), 0);
  // Empty graph: a valid empty operator.
  EXPECT_EQ(buildGraphLaplacian(pcl_pbmh::RadiusGraph{}, GraphLaplacianKind::kNormalized).size(), 0);
}

} // namespace
