/*
 * Tests of curvatureResolution(): sqrt(t) kappa_max against the analytic curvature of spheres,
 * cylinders, tori and planes, its invariances, and the operators it does not apply to.
 */
#include "support/pipeline.h"

#include <pcl_pbmh/curvature_resolution.h>

#include <Eigen/Geometry>

#include <cmath>

using namespace pcl_pbmh;
using namespace pcl_pbmh::test;

namespace {

Cloud::Ptr
scaled(const Cloud& cloud, const Eigen::Affine3f& transform)
{
  Cloud::Ptr out(new Cloud(cloud));
  for (auto& p : *out)
    p.getVector3fMap() = transform * p.getVector3fMap();
  return out;
}

} // namespace

TEST(CurvatureResolution, SphereGivesTheKernelWidthOverTheRadius)
{
  // kappa_max = 1 / R everywhere: the median is sqrt(t) / R (t in the cloud's units).
  for (const double radius : {1.0, 0.01}) {
    SCOPED_TRACE(radius);
    const LaplaceOperator op = defaultOperator(positions(makeSphere(4000, Sampling::kFibonacci, 1, radius)));
    const CurvatureResolution r = curvatureResolution(op);
    EXPECT_EQ(r.samples, 4000u);
    const double expected = std::sqrt(op.parameters.t) / radius;
    EXPECT_NEAR(r.median, expected, 0.02 * expected);
    EXPECT_NEAR(r.p90, expected, 0.05 * expected);
  }
}

TEST(CurvatureResolution, CylinderAndTorusTubesGiveTheTubeRadius)
{
  // The larger principal curvature of a cylinder of radius 0.5 is 2; of a torus tube of radius
  // 0.05 it is 20 (the other one, cos(theta) / (R + r cos(theta)), is at most 1.05).
  const LaplaceOperator cylinder = defaultOperator(positions(makeCylinder(64, 200, 0.5, 4.0)));
  const CurvatureResolution c = curvatureResolution(cylinder);
  const double expected_cylinder = std::sqrt(cylinder.parameters.t) * 2.0;
  EXPECT_NEAR(c.median, expected_cylinder, 0.05 * expected_cylinder);
  const LaplaceOperator torus = defaultOperator(positions(makeTorus(11520, Sampling::kFibonacci, 1, 1.0, 0.05)));
  const CurvatureResolution t = curvatureResolution(torus);
  const double expected_torus = std::sqrt(torus.parameters.t) * 20.0;
  EXPECT_NEAR(t.median, expected_torus, 0.05 * expected_torus);
  EXPECT_LT(t.median, kUnresolvedCurvature) << "24 points around the tube: resolved";
  const LaplaceOperator thin = defaultOperator(positions(makeTorus(5120, Sampling::kFibonacci, 1, 1.0, 0.05)));
  EXPECT_GT(curvatureResolution(thin).median, kUnresolvedCurvature) << "16 points around: not resolved";
}

TEST(CurvatureResolution, PlaneIsFlatAndTheMeasureIsInvariant)
{
  const LaplaceOperator plane = defaultOperator(positions(makeSquare(60)));
  const CurvatureResolution flat = curvatureResolution(plane);
  EXPECT_GT(flat.samples, 3000u);
  EXPECT_LT(flat.p90, 1e-6);

  // Scale, rotate and move a random sphere: the same dimensionless numbers.
  const ShapeSample sphere = makeSphere(2000, Sampling::kRandom, 3);
  const Cloud::Ptr base = positions(sphere);
  Eigen::Affine3f moved = Eigen::Affine3f::Identity();
  moved.translate(Eigen::Vector3f(3.0f, -1.0f, 2.0f));
  moved.rotate(Eigen::AngleAxisf(0.7f, Eigen::Vector3f(1.0f, 2.0f, 3.0f).normalized()));
  moved.scale(4.0f); // a power of two: the float coordinates scale exactly
  const CurvatureResolution a = curvatureResolution(defaultOperator(base));
  const CurvatureResolution b = curvatureResolution(defaultOperator(scaled(*base, moved)));
  EXPECT_NEAR(b.median, a.median, 1e-3 * a.median);
  EXPECT_NEAR(b.p90, a.p90, 1e-3 * a.p90);
  Eigen::Affine3f only_scaled = Eigen::Affine3f::Identity();
  only_scaled.scale(4.0f);
  const CurvatureResolution c = curvatureResolution(defaultOperator(scaled(*base, only_scaled)));
  EXPECT_NEAR(c.median, a.median, 1e-9 * a.median) << "pure power-of-two scaling is exact";
}

TEST(CurvatureResolution, OperatorsWithoutHeatTimeOrGeometryGiveNoSamples)
{
  const Cloud::Ptr cloud = positions(makeSphere(500, Sampling::kFibonacci));
  PointLaplacian<pcl::PointXYZ> graph;
  graph.setOperatorType(OperatorType::kGraphKirchhoff);
  const LaplaceOperator kirchhoff = defaultOperator(cloud, &graph);
  EXPECT_EQ(curvatureResolution(kirchhoff).samples, 0u);
  LaplaceOperator no_normals = defaultOperator(cloud);
  no_normals.normals.resize(3, 0);
  EXPECT_EQ(curvatureResolution(no_normals).samples, 0u);
  EXPECT_TRUE(std::isnan(curvatureResolution(no_normals).median));
  EXPECT_EQ(curvatureResolution(LaplaceOperator()).samples, 0u);
  // The sample is a stride over the rows: at most max_samples points.
  const CurvatureResolution few = curvatureResolution(defaultOperator(cloud), 100);
  EXPECT_LE(few.samples, 100u);
  EXPECT_GE(few.samples, 80u);
}
