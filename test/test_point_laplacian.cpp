/*
 * PointLaplacian / PB-MHB operator: analytic results, exact identities, invariances, failures.
 */
#include "support/pipeline.h"

#include <pcl_pbmh/generalized_eigensolver.h>
#include <pcl_pbmh/voronoi_area.h>

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <functional>
#include <limits>
#include <numeric>
#include <random>
#include <string>
#include <utility>
#include <vector>

using namespace pcl_pbmh;
using namespace pcl_pbmh::test;

namespace {

Eigen::VectorXd
smallestEigenvalues(const LaplaceOperator& op, int n)
{
  EigenSolverOptions options;
  EigenSolverResult result;
  std::string error;
  EXPECT_TRUE(solveSmallestEigenpairs(op.stiffness, op.mass, n, options, result, error)) << error;
  return result.eigenvalues;
}

} // namespace

// Paper section 5.1: cylinder r = 1, height 4, 300 x 301 samples, f = v^2, Lf = 2 in the interior.
TEST(PointLaplacian, PaperCylinderVSquaredIsTwo)
{
  const ShapeSample shape = makeCylinder(300, 301, 1.0, 4.0);
  const Cloud::Ptr cloud = positions(shape);
  const LaplaceOperator op = defaultOperator(cloud);
  ASSERT_EQ(op.size(), 90300);
  // v is the height z of the cloud (the coordinates the operator saw).
  const Eigen::VectorXd v = coordinate(op, 2);
  const Eigen::VectorXd Lf = op.apply(v.array().square().matrix());
  double sum = 0.0;
  int count = 0;
  for (Eigen::Index i = 0; i < v.size(); ++i) {
    if (v(i) >= 0.5 && v(i) <= 3.5) {
      sum += std::abs(Lf(i) - 2.0);
      ++count;
    }
  }
  ASSERT_GT(count, 60000);
  EXPECT_LE(sum / count, 1e-3) << "t = " << op.parameters.t << ", h = " << op.parameters.spacing;
  std::printf("cylinder: t = %.3g h^2, mean |Lf - 2| = %.3g\n",
              op.parameters.t / (op.parameters.spacing * op.parameters.spacing), sum / count);
}

// Unit sphere, f = z: L z = -2 z within 1 % (M-weighted L2) on a Fibonacci 4,000 cloud.
TEST(PointLaplacian, SphereZIsEigenfunction)
{
  const Cloud::Ptr cloud = positions(makeSphere(4000, Sampling::kFibonacci));
  const LaplaceOperator op = defaultOperator(cloud);
  const Eigen::VectorXd z = coordinate(op, 2);
  EXPECT_LE(relativeError(op.apply(z), -2.0 * z, op.mass), 0.01);
}

TEST(PointLaplacian, ExactIdentities)
{
  const Cloud::Ptr cloud = positions(makeSphere(1500, Sampling::kRandom, 7));
  const LaplaceOperator op = defaultOperator(cloud);
  const Eigen::SparseMatrix<double> S = op.stiffness;
  // bitwise symmetric
  const Eigen::SparseMatrix<double> St = S.transpose();
  ASSERT_EQ(S.nonZeros(), St.nonZeros());
  for (Eigen::Index k = 0; k < S.outerSize(); ++k) {
    Eigen::SparseMatrix<double>::InnerIterator a(S, k), b(St, k);
    for (; a && b; ++a, ++b) {
      ASSERT_EQ(a.row(), b.row());
      ASSERT_EQ(a.value(), b.value()) << "S(" << a.row() << "," << k << ") is not bitwise symmetric";
    }
    ASSERT_FALSE(a || b);
  }
  // S 1 = 0 relative to the diagonal, off-diagonal <= 0
  const Eigen::VectorXd row_sums = S * Eigen::VectorXd::Ones(S.rows());
  const double scale = S.diagonal().cwiseAbs().maxCoeff();
  EXPECT_LE(row_sums.cwiseAbs().maxCoeff(), 1e-12 * scale);
  for (Eigen::Index k = 0; k < S.outerSize(); ++k) {
    for (Eigen::SparseMatrix<double>::InnerIterator it(S, k); it; ++it) {
      if (it.row() != k) {
        ASSERT_LE(it.value(), 0.0);
      }
    }
  }
  // positive masses, positive semidefinite (dense spectrum of M^-1/2 S M^-1/2)
  EXPECT_GT(op.mass.minCoeff(), 0.0);
  const Eigen::VectorXd w = op.mass.cwiseSqrt().cwiseInverse();
  const Eigen::MatrixXd C = w.asDiagonal() * Eigen::MatrixXd(S) * w.asDiagonal();
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(C, Eigen::EigenvaluesOnly);
  EXPECT_GE(eig.eigenvalues().minCoeff(), -1e-10 * eig.eigenvalues().maxCoeff());
  // apply() is -M^-1 S
  const Eigen::VectorXd f = coordinate(op, 0);
  EXPECT_LE((op.apply(f) + (S * f).cwiseQuotient(op.mass)).norm(), 1e-12 * op.apply(f).norm());
}

// Scaling by s scales t by s^2 and every eigenvalue by exactly 1/s^2 (s a power of two, so the
// float coordinates scale exactly too).
TEST(PointLaplacian, ScaleLaw)
{
  // Random sampling too: its t comes from the refinement between two rungs and its cutoff from the
  // measured moment error, which must be as scale free as the ladder.
  for (const Sampling sampling : {Sampling::kFibonacci, Sampling::kRandom}) {
    const Cloud::Ptr cloud = positions(makeSphere(2000, sampling));
    const LaplaceOperator a = defaultOperator(cloud);
    for (double s : {1.0 / 1024.0, 8.0, 4096.0}) {
      const LaplaceOperator b = defaultOperator(transformed(*cloud, Eigen::Affine3d(Eigen::Scaling(s))));
      EXPECT_NEAR(b.parameters.t / (s * s), a.parameters.t, 1e-12 * a.parameters.t);
      const Eigen::VectorXd la = smallestEigenvalues(a, 10), lb = smallestEigenvalues(b, 10);
      for (int i = 1; i < 10; ++i)
        EXPECT_NEAR(lb(i) * s * s, la(i), 1e-9 * la(i)) << "s = " << s << ", i = " << i;
      EXPECT_NEAR(b.parameters.delta / s, a.parameters.delta, 1e-12 * a.parameters.delta);
    }
  }
}

// Rotation, translation far from the origin and point order change nothing but float rounding.
TEST(PointLaplacian, RigidMotionAndOrderInvariance)
{
  const Cloud::Ptr cloud = positions(makeSphere(2000, Sampling::kRandom, 3));
  const LaplaceOperator a = defaultOperator(cloud);
  const Eigen::VectorXd la = smallestEigenvalues(a, 10);

  Eigen::Affine3d motion = Eigen::Affine3d::Identity();
  motion.rotate(Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()));
  motion.pretranslate(Eigen::Vector3d(100.0, -250.0, 60.0));
  const LaplaceOperator b = defaultOperator(transformed(*cloud, motion));
  const Eigen::VectorXd lb = smallestEigenvalues(b, 10);
  // 1e2 from the origin, float spacing ~1e-5 against a point spacing of 0.04: rounding noise.
  for (int i = 1; i < 10; ++i)
    EXPECT_NEAR(lb(i), la(i), 2e-3 * la(i));
  EXPECT_NEAR(b.parameters.t, a.parameters.t, 1e-3 * a.parameters.t);

  Cloud::Ptr shuffled(new Cloud(*cloud));
  std::mt19937 rng(5);
  std::shuffle(shuffled->begin(), shuffled->end(), rng);
  const LaplaceOperator c = defaultOperator(shuffled);
  const Eigen::VectorXd lc = smallestEigenvalues(c, 10);
  for (int i = 1; i < 10; ++i)
    EXPECT_NEAR(lc(i), la(i), 1e-9 * la(i));
  EXPECT_EQ(c.stiffness.nonZeros(), a.stiffness.nonZeros());
}

// Two concentric spheres (radii 1 and 1.15): the default operator does not couple across the gap,
// so the spectrum is the union of both spheres' spectra (2 and 2 / 1.15^2, each three times),
// starting with two zeros. The paper's Euclidean ball mixes them.
TEST(PointLaplacian, NestedSpheresStayApart)
{
  ShapeSample inner = makeSphere(4000, Sampling::kFibonacci, 1, 1.0);
  const ShapeSample outer = makeSphere(4000, Sampling::kFibonacci, 1, 1.15);
  inner.cloud += outer.cloud;
  const Cloud::Ptr cloud = positions(inner);
  const LaplaceOperator op = defaultOperator(cloud);
  EXPECT_LT(1.15 - 1.0, op.parameters.delta / 0.55) << "the gap must be within the kernel's reach";
  EXPECT_EQ(countConnectedComponents(op.stiffness), 2);
  const Eigen::VectorXd l = smallestEigenvalues(op, 8);
  EXPECT_LE(l(1), 1e-9);
  const double outer_band = 2.0 / (1.15 * 1.15);
  for (int i = 2; i < 5; ++i)
    EXPECT_NEAR(l(i), outer_band, 0.02 * outer_band);
  for (int i = 5; i < 8; ++i)
    EXPECT_NEAR(l(i), 2.0, 0.02 * 2.0);

  PointLaplacian<pcl::PointXYZ> paper;
  paper.setSheetCoupling(SheetCoupling::kEuclideanBall);
  const LaplaceOperator mixed = defaultOperator(cloud, &paper);
  EXPECT_EQ(countConnectedComponents(mixed.stiffness), 1);
}

TEST(PointLaplacian, ParameterRules)
{
  const Cloud::Ptr cloud = positions(makeSphere(1000, Sampling::kFibonacci));
  PointLaplacian<pcl::PointXYZ> explicit_t;
  explicit_t.setHeatTime(0.004, 0.3);
  const LaplaceOperator a = defaultOperator(cloud, &explicit_t);
  EXPECT_EQ(a.parameters.t, 0.004);
  EXPECT_EQ(a.parameters.delta, 0.3);
  EXPECT_EQ(a.parameters.rule, ParameterRule::kExplicit);

  PointLaplacian<pcl::PointXYZ> relative;
  relative.setRelativeHeatTime(2.0);
  const LaplaceOperator b = defaultOperator(cloud, &relative);
  EXPECT_NEAR(b.parameters.t, 2.0 * b.parameters.spacing * b.parameters.spacing, 1e-15);
  EXPECT_NEAR(b.parameters.delta, 7.0 * std::sqrt(b.parameters.t), 1e-12);

  PointLaplacian<pcl::PointXYZ> paper;
  paper.setPaperHeatTime(0.1);
  const LaplaceOperator c = defaultOperator(cloud, &paper);
  EXPECT_EQ(c.parameters.rule, ParameterRule::kPaper);
  EXPECT_GT(c.parameters.t, 10.0 * a.parameters.t) << "the paper's t(eps) is much wider";
}

TEST(PointLaplacian, AutomaticRuleAdaptsToSampling)
{
  // Quasi-uniform sampling needs the narrowest kernel, random sampling a wider one.
  PointLaplacian<pcl::PointXYZ> quasi, random;
  defaultOperator(positions(makeSphere(4000, Sampling::kFibonacci)), &quasi);
  defaultOperator(positions(makeSphere(4000, Sampling::kRandom, 2)), &random);
  EXPECT_EQ(quasi.getHeatTimeSelection().chosen_factor, 1.0);
  EXPECT_GE(random.getHeatTimeSelection().chosen_factor, 2.0);
  EXPECT_TRUE(quasi.getHeatTimeSelection().converged);
}

// A cloud whose every point is stored three times (three identical scans merged): the copies
// share one cell (area / 3 each), so the spacing, t and delta must be those of the cloud stored
// once, not h / sqrt(3) and t / 3, and the spectrum the same (the copies move together). Before
// the spacing counted sites, lambda_1 came out 2.4 % low at five copies.
TEST(PointLaplacian, ExactDuplicatesOfEveryPointKeepTheSpacingAndTheSpectrum)
{
  const pcl::PointCloud<pcl::PointXYZ>::Ptr once = positions(makeSphere(1000, Sampling::kFibonacci));
  pcl::PointCloud<pcl::PointXYZ>::Ptr thrice(new pcl::PointCloud<pcl::PointXYZ>);
  for (int copy = 0; copy < 3; ++copy)
    for (const auto& p : *once)
      thrice->push_back(p);
  PointLaplacian<pcl::PointXYZ> a, b;
  const LaplaceOperator single = defaultOperator(once, &a);
  const LaplaceOperator merged = defaultOperator(thrice, &b);
  ASSERT_EQ(merged.size(), 3000);
  // Not bit for bit: the PCA normals see a third as many distinct neighbours among their k, which
  // tilts the tangent planes and so the cells slightly (measured: h and t 2e-6, lambda 1.3e-5).
  EXPECT_NEAR(merged.parameters.spacing, single.parameters.spacing, 1e-4 * single.parameters.spacing);
  EXPECT_NEAR(merged.parameters.t, single.parameters.t, 1e-4 * single.parameters.t);
  EXPECT_NEAR(merged.parameters.delta, single.parameters.delta, 1e-4 * single.parameters.delta);
  const Eigen::VectorXd l1 = smallestEigenvalues(single, 4), l3 = smallestEigenvalues(merged, 4);
  for (int i = 1; i < 4; ++i)
    EXPECT_NEAR(l3(i), l1(i), 1e-4 * l1(i)) << i;
  // The site rule itself: multiplicity 1 everywhere is the plain median bit for bit; a site of m
  // copies (area / m each) counts once with its whole area.
  const Eigen::VectorXd areas = (Eigen::VectorXd(6) << 1.0, 4.0, 9.0, 16.0, 2.0, 2.0).finished();
  EXPECT_EQ(spacingFromAreas(areas, Eigen::VectorXi::Ones(6)), spacingFromAreas(areas));
  // sites 1, 4, 9, 16 and one of two copies with area 2 each (site area 4): median of
  // {1, 4, 4, 9, 16} = 4, h = 2 (the plain median of the six would be sqrt(3)).
  EXPECT_DOUBLE_EQ(spacingFromAreas(areas, (Eigen::VectorXi(6) << 1, 1, 1, 1, 2, 2).finished()), 2.0);
  EXPECT_THROW(spacingFromAreas(areas, Eigen::VectorXi::Ones(5)), std::invalid_argument);
}

// Non-finite points sampled by the automatic rule do not vote (they have no kernel): a quarter of
// the samples NaN must not turn a cloud that passes at the first rung into one that never passes
// (as voting them with error 1 did). A spacing that is not positive is an error, not a search
// with radius 0.
TEST(PointLaplacian, AutomaticRuleIgnoresNonFiniteSamplesAndRejectsABadSpacing)
{
  const ShapeSample sphere = makeSphere(4000, Sampling::kFibonacci);
  // 4,500 columns, NaN at every 9th: with 2,000 samples at i = s * 4500 / 2000, that is every
  // 4th sample.
  const Eigen::Index N = 4500;
  Eigen::Matrix3Xd points(3, N), normals(3, N);
  Eigen::VectorXd areas(N);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  for (Eigen::Index i = 0, next = 0; i < N; ++i) {
    if (i % 9 == 0) {
      points.col(i).setConstant(nan);
      normals.col(i).setConstant(nan);
      areas(i) = nan;
      continue;
    }
    const auto& p = sphere.cloud[static_cast<std::size_t>(next++)];
    points.col(i) = Eigen::Vector3d(p.x, p.y, p.z);
    normals.col(i) = points.col(i).normalized();
    areas(i) = 4.0 * M_PI / 4000.0;
  }
  const double h = std::sqrt(4.0 * M_PI / 4000.0);
  HeatKernelOptions options;
  ASSERT_EQ(options.rule, ParameterRule::kAutomatic);
  OperatorParameters parameters;
  HeatTimeSelection selection;
  selectHeatKernelParameters(points, normals, Eigen::VectorXd(), areas, Eigen::VectorXd(), h, 0.0, options,
                             parameters, &selection);
  EXPECT_TRUE(selection.converged);
  EXPECT_EQ(selection.chosen_factor, 1.0);
  EXPECT_LT(selection.moment_error[0], options.moment_tolerance);
  EXPECT_DOUBLE_EQ(parameters.t, h * h);
  for (double bad : {0.0, -h, nan, 1e200})
    EXPECT_THROW(selectHeatKernelParameters(points, normals, Eigen::VectorXd(), areas, Eigen::VectorXd(), bad, 0.0,
                                            options, parameters, &selection),
                 std::invalid_argument)
        << bad;
}

// Between the last failing rung of the ladder and the first passing one, the rule looks for a
// smaller passing t; the cutoff then follows the moment error at that t: 7 sqrt(t) on quasi-uniform
// clouds, at least 6 sqrt(t) on clouds that pass, with the truncated tail of the second moment
// within its share of the moment error. Narrowing the cutoff must not move the eigenvalues by more
// than a fraction of the sampling error (random 4,000: ~3e-3 on bands 1-3).
TEST(PointLaplacian, AutomaticRuleRefinesTheHeatTimeAndNarrowsTheCutoffToTheSamplingError)
{
  PointLaplacian<pcl::PointXYZ> quasi;
  const LaplaceOperator q = defaultOperator(positions(makeSphere(4000, Sampling::kFibonacci)), &quasi);
  EXPECT_EQ(quasi.getHeatTimeSelection().cutoff_factor, 7.0);
  EXPECT_NEAR(q.parameters.delta, 7.0 * std::sqrt(q.parameters.t), 1e-12 * q.parameters.delta);
  // The first rung passes: nothing to refine, and the aliasing check's step up is the next rung.
  EXPECT_EQ(quasi.getHeatTimeSelection().factors.size(), 5u);
  EXPECT_EQ(quasi.getHeatTimeSelection().aliasing_steps, 0);

  const HeatKernelOptions defaults;
  for (const std::uint64_t seed : {1u, 3u}) {
    const Cloud::Ptr cloud = positions(makeSphere(4000, Sampling::kRandom, seed));
    PointLaplacian<pcl::PointXYZ> refined, ladder;
    HeatKernelOptions ladder_only;
    ladder_only.refinement_steps = 0;
    ladder_only.cutoff_error_share = 0.0;
    ladder.setHeatKernelOptions(ladder_only);
    const LaplaceOperator r = defaultOperator(cloud, &refined);
    const LaplaceOperator l = defaultOperator(cloud, &ladder);
    const HeatTimeSelection& sel = refined.getHeatTimeSelection();
    const HeatTimeSelection& rungs = ladder.getHeatTimeSelection();
    ASSERT_TRUE(sel.converged);
    ASSERT_GT(sel.factors.size(), 5u) << "seed " << seed;
    // The first passing rung k and the failing k - 1 bracket the refined factor, which passes.
    std::size_t k = 0;
    while (rungs.moment_error[k] > defaults.moment_tolerance)
      ++k;
    ASSERT_GT(k, 0u);
    EXPECT_EQ(rungs.chosen_factor, rungs.factors[k]);
    EXPECT_GT(sel.chosen_factor, rungs.factors[k - 1]);
    EXPECT_LE(sel.chosen_factor, rungs.factors[k]);
    EXPECT_LE(sel.chosen_error, defaults.moment_tolerance);
    EXPECT_NEAR(r.parameters.t, sel.chosen_factor * r.parameters.spacing * r.parameters.spacing, 1e-12 * r.parameters.t);
    // Cutoff: in [6, 7), its tail (1 + u) e^-u at the allowed share of the moment error.
    const double c = sel.cutoff_factor, u = c * c / 4.0;
    EXPECT_GE(c, 6.0);
    EXPECT_LT(c, 7.0);
    EXPECT_NEAR(r.parameters.delta, c * std::sqrt(r.parameters.t), 1e-12 * r.parameters.delta);
    EXPECT_NEAR((1.0 + u) * std::exp(-u), defaults.cutoff_error_share * sel.chosen_error,
                1e-6 * defaults.cutoff_error_share * sel.chosen_error);
    EXPECT_LT(r.stiffness.nonZeros(), 0.8 * l.stiffness.nonZeros());
    // Same t, cutoff 7: the eigenvalues barely move.
    HeatKernelOptions wide_cut;
    wide_cut.rule = ParameterRule::kExplicit;
    wide_cut.t = r.parameters.t;
    PointLaplacian<pcl::PointXYZ> wide;
    wide.setHeatKernelOptions(wide_cut);
    const LaplaceOperator w = defaultOperator(cloud, &wide);
    const Eigen::VectorXd lr = smallestEigenvalues(r, 16), lw = smallestEigenvalues(w, 16);
    for (int i = 1; i < 16; ++i)
      EXPECT_NEAR(lr(i), lw(i), 5e-4 * lw(i)) << "seed " << seed << ", i = " << i;
  }
}

namespace {

// A unit sphere scanned on `rings` rings of constant latitude, `denser` times denser along each
// ring than between rings, with exact normals (a turntable or scan-line scan); each ring starts
// at its own phase (golden-ratio steps), as independent scan lines do.
pcl::PointCloud<pcl::PointNormal>::Ptr
scanLineSphere(int rings, double denser)
{
  pcl::PointCloud<pcl::PointNormal>::Ptr cloud(new pcl::PointCloud<pcl::PointNormal>);
  const double ring_spacing = M_PI / rings, along = ring_spacing / denser;
  for (int k = 0; k < rings; ++k) {
    const double theta = (k + 0.5) * ring_spacing;
    const int m = std::max(3, static_cast<int>(std::lround(2.0 * M_PI * std::sin(theta) / along)));
    const double phase = std::fmod(0.6180339887498949 * k, 1.0);
    for (int q = 0; q < m; ++q) {
      const double phi = 2.0 * M_PI * (q + phase) / m;
      pcl::PointNormal p;
      p.x = p.normal_x = static_cast<float>(std::sin(theta) * std::cos(phi));
      p.y = p.normal_y = static_cast<float>(std::sin(theta) * std::sin(phi));
      p.z = p.normal_z = static_cast<float>(std::cos(theta));
      cloud->push_back(p);
    }
  }
  return cloud;
}

LaplaceOperator
operatorWithInputNormals(const pcl::PointCloud<pcl::PointNormal>::Ptr& cloud, const HeatKernelOptions& options,
                         HeatTimeSelection& selection)
{
  PointLaplacian<pcl::PointNormal, pcl::PointNormal> laplacian;
  laplacian.setInputCloud(cloud);
  laplacian.setInputNormals(cloud);
  laplacian.setHeatKernelOptions(options);
  LaplaceOperator op;
  EXPECT_TRUE(laplacian.compute(op)) << laplacian.getLastError();
  selection = laplacian.getHeatTimeSelection();
  return op;
}

} // namespace

// Scan lines 8x denser along than across (30 rings, 9,170 points): the moment test passes at
// 1.28 h^2, where the kernel's second moment is 2.4 % short at the median (across the rings about
// twice that) and lambda_1 (z, which varies across the rings only) came out 4.5 % low raw. The
// aliasing check raises t one step, to 1.80 h^2 (-0.77 %): lambda_1 -0.65 % raw, the other two
// modes of band 1 -0.04 % (measured 2026-12-24). Without the check the premise is confirmed.
TEST(PointLaplacian, ScanLinesRaiseTheHeatTimeUntilTheSecondMomentIsResolved)
{
  const auto cloud = scanLineSphere(30, 8.0);
  HeatTimeSelection raised, kept;
  HeatKernelOptions no_check;
  no_check.raise_heat_time_for_aliasing = false;
  const LaplaceOperator r = operatorWithInputNormals(cloud, HeatKernelOptions(), raised);
  const LaplaceOperator k = operatorWithInputNormals(cloud, no_check, kept);
  EXPECT_GE(raised.aliasing_steps, 1);
  EXPECT_FALSE(raised.aliasing_unresolved);
  EXPECT_EQ(kept.aliasing_steps, 0);
  EXPECT_NEAR(raised.chosen_factor, kept.chosen_factor * std::pow(std::sqrt(2.0), raised.aliasing_steps),
              1e-12 * raised.chosen_factor);
  ASSERT_EQ(raised.trace_error.size(), raised.factors.size());
  auto traceErrorAt = [&](double factor) {
    const auto at = std::find(raised.factors.begin(), raised.factors.end(), factor);
    EXPECT_NE(at, raised.factors.end()) << factor;
    return at == raised.factors.end() ? 0.0 : raised.trace_error[at - raised.factors.begin()];
  };
  EXPECT_LT(traceErrorAt(kept.chosen_factor), -0.015); // the moment test's t: short across the rings
  EXPECT_GT(traceErrorAt(raised.chosen_factor), -0.01);
  const Eigen::VectorXd lr = smallestEigenvalues(r, 4), lk = smallestEigenvalues(k, 4);
  EXPECT_LT(lk(1), 2.0 * (1.0 - 0.03)) << "premise: without the check lambda_1 is low by several percent";
  EXPECT_NEAR(lr(1), 2.0, 2.0 * 0.012);
  EXPECT_NEAR(lr(2), 2.0, 2.0 * 0.005);
  EXPECT_NEAR(lr(3), 2.0, 2.0 * 0.005);
}

// The aliasing check leaves every cloud without a coarse direction alone: random, blue-noise,
// Fibonacci, noisy (a positive second-moment error, which a deficit-only rule ignores) and curved
// ones (negative, growing with t), a grid on a square, and a scan-line cloud only 4x denser along,
// which the moment test already resolves.
TEST(PointLaplacian, TheAliasingCheckLeavesCloudsWithoutACoarseDirectionAlone)
{
  const std::vector<std::pair<std::string, Cloud::Ptr>> clouds = {
      {"random sphere", positions(makeSphere(4000, Sampling::kRandom, 2))},
      {"blue-noise sphere", positions(makeSphere(4000, Sampling::kBlueNoise, 2))},
      {"Fibonacci sphere", positions(makeSphere(4000, Sampling::kFibonacci))},
      {"noisy sphere", positions(makeNoisySphere(4000, 0.02))},
      {"very noisy sphere", positions(makeNoisySphere(4000, 0.05))},
      {"random thin torus", positions(makeTorus(6000, Sampling::kRandom, 1, 1.0, 0.1))},
      {"square", positions(makeSquare(61))},
  };
  HeatKernelOptions no_check;
  no_check.raise_heat_time_for_aliasing = false;
  for (const auto& [name, cloud] : clouds) {
    PointLaplacian<pcl::PointXYZ> laplacian, unchecked;
    unchecked.setHeatKernelOptions(no_check);
    const LaplaceOperator op = defaultOperator(cloud, &laplacian), without = defaultOperator(cloud, &unchecked);
    EXPECT_EQ(laplacian.getHeatTimeSelection().aliasing_steps, 0) << name;
    // Bitwise the parameters the moment test alone gives.
    EXPECT_EQ(op.parameters.t, without.parameters.t) << name;
    EXPECT_EQ(op.parameters.delta, without.parameters.delta) << name;
    EXPECT_EQ(op.parameters.cutoff_correction, without.parameters.cutoff_correction) << name;
  }
  HeatTimeSelection selection;
  operatorWithInputNormals(scanLineSphere(30, 4.0), HeatKernelOptions(), selection);
  EXPECT_EQ(selection.aliasing_steps, 0) << "scan lines 4x denser along";
}

// Scan lines 20x denser along (30 rings): the moment test passes only at ~3.2 h^2, and the step
// up goes beyond the ladder's widest rung (4 h^2), so the samples' neighbours are collected again,
// wider. 60x denser (12 rings): no rung passes the moment test, and the steps reach the largest
// factor still aliased, which the selection says.
TEST(PointLaplacian, AliasingStepsReachBeyondTheLadderAndSayWhenTheyStopShort)
{
  HeatTimeSelection raised, kept;
  HeatKernelOptions no_check;
  no_check.raise_heat_time_for_aliasing = false;
  const auto rings20 = scanLineSphere(30, 20.0);
  const LaplaceOperator r = operatorWithInputNormals(rings20, HeatKernelOptions(), raised);
  operatorWithInputNormals(rings20, no_check, kept);
  EXPECT_GT(kept.chosen_factor, 2.83);
  EXPECT_LT(kept.chosen_factor, 4.0);
  EXPECT_GT(raised.chosen_factor, 4.0);
  EXPECT_GE(raised.aliasing_steps, 1);
  EXPECT_FALSE(raised.aliasing_unresolved);
  EXPECT_TRUE(raised.converged);
  EXPECT_DOUBLE_EQ(r.parameters.t, raised.chosen_factor * r.parameters.spacing * r.parameters.spacing);
  ASSERT_EQ(raised.trace_error.size(), raised.factors.size());
  for (std::size_t k = 0; k < raised.factors.size(); ++k) {
    if (raised.factors[k] == raised.chosen_factor) {
      EXPECT_GT(raised.trace_error[k], -0.01);
    }
  }

  HeatTimeSelection coarse;
  operatorWithInputNormals(scanLineSphere(12, 60.0), HeatKernelOptions(), coarse);
  EXPECT_TRUE(coarse.aliasing_unresolved);
  EXPECT_GE(coarse.aliasing_steps, 1);
  EXPECT_LE(coarse.chosen_factor, kLargestAliasingFactor * (1.0 + 1e-12));
  EXPECT_GT(coarse.chosen_factor * std::sqrt(2.0), kLargestAliasingFactor);
}

TEST(PointLaplacian, NonFinitePointsGetNoRow)
{
  Cloud::Ptr cloud = positions(makeSphere(1000, Sampling::kFibonacci));
  (*cloud)[10].x = std::numeric_limits<float>::quiet_NaN();
  (*cloud)[500].z = std::numeric_limits<float>::infinity();
  cloud->is_dense = false;
  const LaplaceOperator op = defaultOperator(cloud);
  ASSERT_EQ(op.size(), 998);
  EXPECT_EQ(op.cloud_size, 1000);
  EXPECT_EQ(std::count(op.point_indices.begin(), op.point_indices.end(), 10), 0);
  EXPECT_EQ(std::count(op.point_indices.begin(), op.point_indices.end(), 500), 0);
  EXPECT_TRUE(op.mass.allFinite());
}

TEST(PointLaplacian, InvalidInputFailsCleanly)
{
  PointLaplacian<pcl::PointXYZ> laplacian;
  LaplaceOperator op;
  EXPECT_FALSE(laplacian.compute(op)); // no input
  laplacian.setInputCloud(Cloud::Ptr(new Cloud));
  EXPECT_FALSE(laplacian.compute(op)); // empty
  EXPECT_EQ(op.size(), 0);

  Cloud::Ptr cloud = positions(makeSphere(200, Sampling::kFibonacci));
  laplacian.setInputCloud(cloud);
  pcl::IndicesPtr subset(new pcl::Indices{1, 2, 3});
  laplacian.setIndices(subset);
  EXPECT_FALSE(laplacian.compute(op)); // subsets rejected
  EXPECT_NE(laplacian.getLastError().find("global"), std::string::npos);
  // A list of the cloud's length that repeats or leaves points out, or names points outside the
  // cloud, is a subset too; every point once, in order, is accepted.
  pcl::IndicesPtr zeros(new pcl::Indices(cloud->size(), 0));
  laplacian.setIndices(zeros);
  EXPECT_FALSE(laplacian.compute(op));
  pcl::IndicesPtr outside(new pcl::Indices(cloud->size()));
  std::iota(outside->begin(), outside->end(), 0);
  (*outside)[7] = 99999;
  laplacian.setIndices(outside);
  EXPECT_FALSE(laplacian.compute(op));
  pcl::IndicesPtr all(new pcl::Indices(cloud->size()));
  std::iota(all->begin(), all->end(), 0);
  laplacian.setIndices(all);
  EXPECT_TRUE(laplacian.compute(op)) << laplacian.getLastError();

  PointLaplacian<pcl::PointXYZ> bad_normals;
  bad_normals.setInputCloud(cloud);
  pcl::PointCloud<pcl::Normal>::Ptr normals(new pcl::PointCloud<pcl::Normal>(10, 1));
  bad_normals.setInputNormals(normals);
  EXPECT_FALSE(bad_normals.compute(op)); // size mismatch

  PointLaplacian<pcl::PointXYZ> all_nan;
  Cloud::Ptr nan_cloud(new Cloud(5, 1, pcl::PointXYZ(NAN, NAN, NAN)));
  nan_cloud->is_dense = false;
  all_nan.setInputCloud(nan_cloud);
  EXPECT_FALSE(all_nan.compute(op));
}

TEST(PointLaplacian, GivenAreasWithoutNormalsGiveTheSameOperator)
{
  // Areas from VoronoiAreaEstimation, no normals: the normals are still estimated (the same ones
  // the default path estimates), so the operator is the default one, bit for bit; and with the
  // estimator's own normals as well.
  const Cloud::Ptr cloud = positions(makeSphere(1500, Sampling::kRandom, 5));
  const LaplaceOperator reference = defaultOperator(cloud);
  VoronoiAreaEstimation<pcl::PointXYZ, pcl::Normal, PointVoronoiArea> estimator;
  estimator.setInputCloud(cloud);
  pcl::PointCloud<PointVoronoiArea>::Ptr areas(new pcl::PointCloud<PointVoronoiArea>);
  estimator.compute(*areas);
  ASSERT_EQ(areas->size(), cloud->size());
  for (const bool with_normals : {false, true}) {
    SCOPED_TRACE(with_normals ? "areas and normals" : "areas only");
    PointLaplacian<pcl::PointXYZ> laplacian;
    laplacian.setInputCloud(cloud);
    laplacian.setInputAreas(areas);
    if (with_normals)
      laplacian.setInputNormals(estimator.getNormals());
    LaplaceOperator op;
    ASSERT_TRUE(laplacian.compute(op)) << laplacian.getLastError();
    ASSERT_EQ(op.stiffness.nonZeros(), reference.stiffness.nonZeros());
    EXPECT_TRUE(Eigen::Map<const Eigen::VectorXd>(op.stiffness.valuePtr(), op.stiffness.nonZeros()) ==
                Eigen::Map<const Eigen::VectorXd>(reference.stiffness.valuePtr(), reference.stiffness.nonZeros()));
    EXPECT_EQ(op.mass, reference.mass);
  }
}

TEST(PointLaplacian, OptionsOutsideTheirRangeAreErrorsNamingTheField)
{
  // Before, a negative or NaN delta fell back to 7 sqrt(t), 0 samples were clamped to 1 and a NaN
  // tolerance ran with converged = false and no error.
  const Cloud::Ptr cloud = positions(makeSphere(500, Sampling::kFibonacci));
  const std::vector<std::pair<std::string, std::function<void(HeatKernelOptions&)>>> bad = {
      {"delta", [](HeatKernelOptions& o) { o.rule = ParameterRule::kExplicit; o.t = 0.003; o.delta = -1.0; }},
      {"delta", [](HeatKernelOptions& o) { o.rule = ParameterRule::kExplicit; o.t = 0.003; o.delta = NAN; }},
      {"moment_samples", [](HeatKernelOptions& o) { o.moment_samples = 0; }},
      {"moment_tolerance", [](HeatKernelOptions& o) { o.moment_tolerance = NAN; }},
      {"moment_tolerance", [](HeatKernelOptions& o) { o.moment_tolerance = -1.0; }},
      {"cutoff_error_share", [](HeatKernelOptions& o) { o.cutoff_error_share = -1.0; }},
      {"smallest_cutoff_factor", [](HeatKernelOptions& o) { o.smallest_cutoff_factor = NAN; }},
      {"t_factor", [](HeatKernelOptions& o) { o.rule = ParameterRule::kRelativeToSpacing; o.t_factor = 0.0; }},
      {"paper_epsilon", [](HeatKernelOptions& o) { o.rule = ParameterRule::kPaper; o.paper_epsilon = -1.0; }},
      {"local_heat_time_neighbours",
       [](HeatKernelOptions& o) { o.local_heat_time = true; o.local_heat_time_neighbours = -1; }},
  };
  for (const auto& [field, set] : bad) {
    SCOPED_TRACE(field);
    HeatKernelOptions options;
    set(options);
    PointLaplacian<pcl::PointXYZ> laplacian;
    laplacian.setInputCloud(cloud);
    laplacian.setHeatKernelOptions(options);
    LaplaceOperator op;
    EXPECT_FALSE(laplacian.compute(op));
    EXPECT_NE(laplacian.getLastError().find(field), std::string::npos) << laplacian.getLastError();
  }
  // The solver's tolerances and counts likewise.
  const LaplaceOperator op = defaultOperator(cloud);
  for (const double tolerance : {0.0, -1.0, 1.0, double(NAN)}) {
    EigenSolverOptions options;
    options.tolerance = tolerance;
    EigenSolverResult result;
    std::string error;
    EXPECT_FALSE(solveSmallestEigenpairs(op.stiffness, op.mass, 5, options, result, error)) << tolerance;
    EXPECT_NE(error.find("tolerance"), std::string::npos) << error;
  }
  EigenSolverOptions negative;
  negative.max_iterations = -1;
  EigenSolverResult result;
  std::string error;
  EXPECT_FALSE(solveSmallestEigenpairs(op.stiffness, op.mass, 5, negative, result, error));
  EXPECT_NE(error.find("max_iterations"), std::string::npos) << error;
}

TEST(PointLaplacian, ThreadCountDoesNotChangeTheOperator)
{
  const Cloud::Ptr cloud = positions(makeSphere(3000, Sampling::kRandom, 11));
  PointLaplacian<pcl::PointXYZ> one, two;
  one.setNumberOfThreads(1);
  two.setNumberOfThreads(2);
  const LaplaceOperator a = defaultOperator(cloud, &one), b = defaultOperator(cloud, &two);
  ASSERT_EQ(a.stiffness.nonZeros(), b.stiffness.nonZeros());
  EXPECT_EQ(0, std::memcmp(a.stiffness.valuePtr(), b.stiffness.valuePtr(), sizeof(double) * a.stiffness.nonZeros()));
  EXPECT_EQ(0, std::memcmp(a.mass.data(), b.mass.data(), sizeof(double) * a.mass.size()));
}

// ---- local heat time (HeatKernelOptions::local_heat_time) ----

// rho_i is the mean cell area of the 64 nearest points over h^2, ties with the 64th included: on
// a lattice with two spacings (cell areas 1 and 4) it is exactly 1 and 4 deep inside each part, it
// does not change bitwise when the points are permuted, and it is dimensionless (scale law).
TEST(PointLaplacian, LocalHeatTimeScaleIsExactOrderAndScaleInvariant)
{
  std::vector<Eigen::Vector3d> p;
  std::vector<double> a;
  for (int x = 0; x < 20; ++x)
    for (int y = 0; y < 40; ++y) {
      p.emplace_back(x, y, 0.0);
      a.push_back(1.0);
    }
  for (int x = 20; x <= 80; x += 2)
    for (int y = 0; y < 40; y += 2) {
      p.emplace_back(x, y, 0.0);
      a.push_back(4.0);
    }
  const Eigen::Index N = static_cast<Eigen::Index>(p.size());
  Eigen::Matrix3Xd points(3, N);
  Eigen::VectorXd areas(N);
  for (Eigen::Index i = 0; i < N; ++i) {
    points.col(i) = p[i];
    areas(i) = a[i];
  }
  const Eigen::VectorXd rho = estimateLocalHeatTimeScale(points, areas, 1.0);
  for (Eigen::Index i = 0; i < N; ++i) {
    if (p[i].x() <= 8.0 && p[i].y() >= 10.0 && p[i].y() <= 30.0) {
      EXPECT_EQ(rho(i), 1.0) << i;
    }
    if (p[i].x() >= 50.0 && p[i].y() >= 14.0 && p[i].y() <= 26.0) {
      EXPECT_EQ(rho(i), 4.0) << i;
    }
  }
  // Reversed order: the same values, bit for bit (the lattice is full of distance ties).
  Eigen::Matrix3Xd reversed(3, N);
  Eigen::VectorXd reversed_areas(N);
  for (Eigen::Index i = 0; i < N; ++i) {
    reversed.col(i) = points.col(N - 1 - i);
    reversed_areas(i) = areas(N - 1 - i);
  }
  const Eigen::VectorXd rho_reversed = estimateLocalHeatTimeScale(reversed, reversed_areas, 1.0);
  for (Eigen::Index i = 0; i < N; ++i)
    ASSERT_EQ(rho_reversed(i), rho(N - 1 - i)) << i;
  // Lengths x 1e3, areas x 1e6, h x 1e3: rho unchanged (rounding only).
  const Eigen::VectorXd rho_scaled = estimateLocalHeatTimeScale(points * 1e3, areas * 1e6, 1e3);
  EXPECT_LT((rho_scaled - rho).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_THROW(estimateLocalHeatTimeScale(points, Eigen::VectorXd::Ones(N - 1), 1.0), std::invalid_argument);
  EXPECT_THROW(estimateLocalHeatTimeScale(points, areas, 0.0), std::invalid_argument);
}

namespace {

// Unit spheres of 8,000 and `sparse_points` Fibonacci points, the sparse one `offset` along x.
Cloud::Ptr
denseAndSparseSphere(std::size_t sparse_points, float offset)
{
  const Cloud::Ptr dense = positions(makeSphere(8000, Sampling::kFibonacci));
  const Cloud::Ptr sparse = positions(makeSphere(sparse_points, Sampling::kFibonacci));
  Cloud::Ptr cloud(new Cloud(*dense));
  for (const auto& p : sparse->points)
    cloud->push_back(pcl::PointXYZ(p.x + offset, p.y, p.z));
  return cloud;
}

// The automatic rule kept to one heat time whatever the cloud.
HeatKernelOptions
oneHeatTime()
{
  HeatKernelOptions options;
  options.local_heat_time_where_unresolved = false;
  return options;
}

} // namespace

// A small object sampled far more coarsely beside a dense one: unit spheres of 8,000 and 500
// Fibonacci points, 10 apart. One t fits the dense sphere (t = h^2 of the median spacing) and
// leaves the sparse one unresolved: 6 % of the samples, past the 90th percentile the moment test
// reads, so it passed, and the sparse sphere's first band came out 0.73 instead of 2 (measured
// with the tools). The automatic rule now turns to the local heat time there (density contrast
// 16); a cloud of one density does not, even where noise leaves most samples unresolved.
TEST(PointLaplacian, AnUnresolvedPartTurnsTheRuleToALocalHeatTime)
{
  const Cloud::Ptr cloud = denseAndSparseSphere(500, 10.0f);
  PointLaplacian<pcl::PointXYZ> automatic, one_t;
  one_t.setHeatKernelOptions(oneHeatTime());
  const LaplaceOperator a = defaultOperator(cloud, &automatic), o = defaultOperator(cloud, &one_t);
  const HeatTimeSelection& switched = automatic.getHeatTimeSelection();
  EXPECT_TRUE(switched.switched_to_local_heat_time);
  EXPECT_GT(switched.one_t_unresolved_share, 0.05);
  EXPECT_LT(switched.one_t_unresolved_share, 0.07); // the sparse sphere's share of the points
  ASSERT_EQ(a.heat_time_scale.size(), a.size());
  EXPECT_FALSE(one_t.getHeatTimeSelection().switched_to_local_heat_time);
  EXPECT_NEAR(one_t.getHeatTimeSelection().unresolved_share, switched.one_t_unresolved_share, 1e-12);
  EXPECT_EQ(o.heat_time_scale.size(), 0);
  // Two components: two zeros, then the first bands of both spheres (the sparse one's raw band 1
  // within 2 % of 2 with the switch; far below it with one t).
  const Eigen::VectorXd with_switch = smallestEigenvalues(a, 8), without = smallestEigenvalues(o, 8);
  EXPECT_NEAR(with_switch(1), 0.0, 1e-9);
  for (int i = 2; i < 8; ++i)
    EXPECT_NEAR(with_switch(i), 2.0, 0.04) << i;
  EXPECT_LT(without(2), 1.0);

  EXPECT_NEAR(coarsePartDensityRatio(a.heat_time_scale), 16.0, 0.5); // 8,000 / 500 points per sphere
  EXPECT_NEAR(switched.sampled_density_ratio, 16.0, 0.5);             // the same at the samples

  PointLaplacian<pcl::PointXYZ> random;
  defaultOperator(positions(makeSphere(4000, Sampling::kRandom, 1)), &random);
  EXPECT_EQ(random.getHeatTimeSelection().unresolved_share, 0.0);
  EXPECT_FALSE(random.getHeatTimeSelection().switched_to_local_heat_time);
  // Noise of 5 % of the radius leaves most samples unresolved too, but the cloud has one density
  // (density contrast ~1.1): a local t, about 1 everywhere, is no cure, and none is taken.
  PointLaplacian<pcl::PointXYZ> noisy;
  const LaplaceOperator n = defaultOperator(positions(makeNoisySphere(4000, 0.05)), &noisy);
  EXPECT_GT(noisy.getHeatTimeSelection().unresolved_share, 0.5);
  EXPECT_FALSE(noisy.getHeatTimeSelection().switched_to_local_heat_time);
  EXPECT_EQ(n.heat_time_scale.size(), 0);
}

// Two Fibonacci unit spheres, 8,000 and 1,000 points, far apart: no sample is unresolved with one
// t (the moment test passes at h^2), but the sparse sphere's band 1 came out 9 % low raw (18 %
// extrapolated). The sampled density contrast (8) turns the rule to a local heat time by itself:
// within 0.1 % (measured -0.05 % raw). Clouds of one density measure 1.0-1.32 and keep one t.
TEST(PointLaplacian, ADensityContrastAloneTurnsTheRuleToALocalHeatTime)
{
  const Cloud::Ptr cloud = denseAndSparseSphere(1000, 4.0f);
  PointLaplacian<pcl::PointXYZ> automatic, one_t;
  one_t.setHeatKernelOptions(oneHeatTime());
  const LaplaceOperator a = defaultOperator(cloud, &automatic), o = defaultOperator(cloud, &one_t);
  const HeatTimeSelection& switched = automatic.getHeatTimeSelection();
  EXPECT_TRUE(switched.switched_to_local_heat_time);
  EXPECT_EQ(switched.one_t_unresolved_share, 0.0); // no sample unresolved: the former share rule would not have switched
  EXPECT_NEAR(switched.sampled_density_ratio, 8.0, 0.2);
  EXPECT_EQ(one_t.getHeatTimeSelection().sampled_density_ratio, switched.sampled_density_ratio);
  ASSERT_EQ(a.heat_time_scale.size(), a.size());
  EXPECT_EQ(o.heat_time_scale.size(), 0);
  // Two zeros, then band 1 of the dense sphere (3) and of the sparse one (3), all at 2.
  const Eigen::VectorXd with_switch = smallestEigenvalues(a, 8), without = smallestEigenvalues(o, 8);
  EXPECT_NEAR(with_switch(1), 0.0, 1e-9);
  for (int i = 2; i < 8; ++i)
    EXPECT_NEAR(with_switch(i), 2.0, 2.0 * 0.001) << i;
  EXPECT_LT(without(2), 2.0 * (1.0 - 0.05)) << "premise: one t leaves the sparse sphere several percent low";

  const std::vector<std::pair<std::string, Cloud::Ptr>> one_density = {
      {"random sphere 1,000", positions(makeSphere(1000, Sampling::kRandom, 1))},
      {"random sphere 20,000", positions(makeSphere(20000, Sampling::kRandom, 2))},
      {"blue-noise sphere", positions(makeSphere(4000, Sampling::kBlueNoise, 1))},
      {"noisy sphere", positions(makeNoisySphere(4000, 0.02))},
      {"random torus", positions(makeTorus(10000, Sampling::kRandom, 1))},
  };
  for (const auto& [name, c] : one_density) {
    PointLaplacian<pcl::PointXYZ> laplacian;
    const LaplaceOperator op = defaultOperator(c, &laplacian);
    EXPECT_LT(laplacian.getHeatTimeSelection().sampled_density_ratio, 1.5) << name;
    EXPECT_FALSE(laplacian.getHeatTimeSelection().switched_to_local_heat_time) << name;
    EXPECT_EQ(op.heat_time_scale.size(), 0) << name;
  }
}

// A unit sphere whose upper hemisphere is 20 times denser than the lower one (3,150 points). With a
// local heat time the operator keeps every exact identity, rho follows the density (1 above, 20
// around the lower pole), and the first band comes out within 5 % of 2 although the sparse half
// has only 150 points: raw lambda_1..3 measured 1.917-1.935 with the local t, 1.832-1.917 with one
// global t (which fails this bound; since 2026-12-24 the default switches to the local t here).
TEST(PointLaplacian, LocalHeatTimeFollowsADensityJump)
{
  const Cloud::Ptr cloud = hemispheresOfTwoDensities(6000, 300);
  PointLaplacian<pcl::PointXYZ> global_t, local_t, automatic;
  HeatKernelOptions options, one_t;
  options.local_heat_time = true;
  local_t.setHeatKernelOptions(options);
  one_t.local_heat_time_where_unresolved = false;
  global_t.setHeatKernelOptions(one_t);
  const LaplaceOperator g = defaultOperator(cloud, &global_t), l = defaultOperator(cloud, &local_t);
  EXPECT_EQ(g.heat_time_scale.size(), 0); // one t, as asked
  ASSERT_EQ(l.heat_time_scale.size(), l.size());
  // The default turns to the local heat time by itself here: the sampled density contrast is ~20.
  const LaplaceOperator a = defaultOperator(cloud, &automatic);
  EXPECT_TRUE(automatic.getHeatTimeSelection().switched_to_local_heat_time);
  EXPECT_GT(automatic.getHeatTimeSelection().sampled_density_ratio, 15.0);
  ASSERT_EQ(a.heat_time_scale.size(), l.heat_time_scale.size());
  EXPECT_TRUE(a.heat_time_scale == l.heat_time_scale);
  EXPECT_EQ(a.parameters.t, l.parameters.t);
  std::vector<double> upper, lower;
  for (Eigen::Index i = 0; i < l.size(); ++i) {
    // Away from the equator by more than the 64 nearest points reach (0.9 on the sparse side).
    if (l.points(2, i) > 0.2)
      upper.push_back(l.heat_time_scale(i));
    if (l.points(2, i) < -0.8)
      lower.push_back(l.heat_time_scale(i));
  }
  std::nth_element(upper.begin(), upper.begin() + upper.size() / 2, upper.end());
  std::nth_element(lower.begin(), lower.begin() + lower.size() / 2, lower.end());
  EXPECT_NEAR(upper[upper.size() / 2], 1.0, 0.05);
  EXPECT_NEAR(lower[lower.size() / 2], 20.0, 1.0);
  // Exact identities.
  const Eigen::SparseMatrix<double> St = l.stiffness.transpose();
  ASSERT_EQ(St.nonZeros(), l.stiffness.nonZeros());
  EXPECT_EQ(0, std::memcmp(St.valuePtr(), l.stiffness.valuePtr(), sizeof(double) * St.nonZeros()));
  EXPECT_EQ(0, std::memcmp(St.innerIndexPtr(), l.stiffness.innerIndexPtr(), sizeof(int) * St.nonZeros()));
  const Eigen::VectorXd row_sums = l.stiffness * Eigen::VectorXd::Ones(l.size());
  EXPECT_LT(row_sums.cwiseAbs().maxCoeff(), 1e-12 * l.stiffness.diagonal().cwiseAbs().maxCoeff());
  // The dense half no longer gets the sparse half's kernel width.
  EXPECT_LT(l.stiffness.nonZeros(), g.stiffness.nonZeros());
  const Eigen::VectorXd lambda = smallestEigenvalues(l, 5);
  EXPECT_NEAR(lambda(0), 0.0, 1e-9);
  for (int i = 1; i < 4; ++i)
    EXPECT_NEAR(lambda(i), 2.0, 0.1) << i; // raw eigenvalues of the local operator
  // Scale law with a local t: eigenvalues x 1 / s^2 (float rounding of the scaled cloud only).
  PointLaplacian<pcl::PointXYZ> scaled_t;
  scaled_t.setHeatKernelOptions(options);
  const LaplaceOperator s = defaultOperator(transformed(*cloud, Eigen::Affine3d(Eigen::Scaling(10.0))), &scaled_t);
  const Eigen::VectorXd lambda_scaled = smallestEigenvalues(s, 5);
  for (int i = 1; i < 5; ++i)
    EXPECT_NEAR(lambda_scaled(i) * 100.0, lambda(i), 1e-6 * lambda(i)) << i;
  // An explicit t is one t by definition, whatever the option says.
  PointLaplacian<pcl::PointXYZ> explicit_t;
  explicit_t.setHeatKernelOptions(options);
  explicit_t.setHeatTime(g.parameters.t);
  EXPECT_EQ(defaultOperator(cloud, &explicit_t).heat_time_scale.size(), 0);
}

TEST(PointLaplacian, AKernelThatCouplesNoTwoPointsIsAnError)
{
  // t = 1e-12 on the unit sphere (h = 0.11): delta = 7e-6, below every distance between points;
  // t = 1e-6 with delta = 1: the kernel exp(-d^2 / 4t) underflows to 0 at every neighbour. The
  // operator would be S = 0 (no Laplacian); it is refused with the reason, for every type, and
  // the output operator is left empty.
  const Cloud::Ptr cloud = positions(makeSphere(1000, Sampling::kFibonacci));
  const LaplaceOperator valid = defaultOperator(cloud);
  const OperatorType types[] = {OperatorType::kPbmhb,          OperatorType::kBelkin,
                                OperatorType::kBelkinSymmetrized, OperatorType::kGraphNormalized,
                                OperatorType::kGraphKirchhoff,  OperatorType::kGraphTutte};
  for (const OperatorType type : types) {
    SCOPED_TRACE(operatorTypeName(type));
    PointLaplacian<pcl::PointXYZ> laplacian;
    laplacian.setInputCloud(cloud);
    laplacian.setOperatorType(type);
    laplacian.setHeatTime(1e-12);
    LaplaceOperator op = valid;
    EXPECT_FALSE(laplacian.compute(op));
    EXPECT_NE(laplacian.getLastError().find("couples no two points"), std::string::npos) << laplacian.getLastError();
    EXPECT_EQ(op.size(), 0);
  }
  PointLaplacian<pcl::PointXYZ> vanishing;
  vanishing.setInputCloud(cloud);
  vanishing.setHeatTime(1e-6, 1.0);
  LaplaceOperator op;
  EXPECT_FALSE(vanishing.compute(op));
  EXPECT_NE(vanishing.getLastError().find("couples no two points"), std::string::npos) << vanishing.getLastError();
  // A narrow kernel that still reaches the nearest neighbours builds.
  PointLaplacian<pcl::PointXYZ> narrow;
  narrow.setInputCloud(cloud);
  narrow.setHeatTime(1e-3); // delta = 0.22, twice h
  EXPECT_TRUE(narrow.compute(op)) << narrow.getLastError();
}
