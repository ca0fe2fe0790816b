/*
 * Every (point, normal) pair of src/instantiated_point_types.h links without PCL_NO_PRECOMPILE, for
 * VoronoiAreaEstimation, PointLaplacian and ManifoldHarmonics, and gives the same operator as
 * PointXYZ with Normal: a pair missing from either class's instantiations fails to link here.
 */
#include "instantiated_point_types.h"

#include <pcl_pbmh/manifold_harmonics.h>
#include <pcl_pbmh/point_laplacian.h>
#include <pcl_pbmh/synthetic_shapes.h>
#include <pcl_pbmh/voronoi_area.h>

#include <pcl/common/io.h>

#include <gtest/gtest.h>

#include <cmath>
#include <string>

namespace {

const pcl_pbmh::ShapeSample&
sphere()
{
  static const pcl_pbmh::ShapeSample s = pcl_pbmh::makeSphere(400, pcl_pbmh::Sampling::kFibonacci);
  return s;
}

/// Areas, operator and a 4-function basis of the 400-point sphere with the exact normals, in
/// point type P and normal type N; returns the operator.
template <typename P, typename N>
pcl_pbmh::LaplaceOperator
runPair(const std::string& pair)
{
  SCOPED_TRACE(pair);
  typename pcl::PointCloud<P>::Ptr cloud(new pcl::PointCloud<P>);
  typename pcl::PointCloud<N>::Ptr normals(new pcl::PointCloud<N>);
  pcl::copyPointCloud(sphere().cloud, *cloud);   // x, y, z (and normals where P has them)
  pcl::copyPointCloud(sphere().cloud, *normals); // normal_x, normal_y, normal_z

  pcl_pbmh::VoronoiAreaEstimation<P, N> areas;
  areas.setInputCloud(cloud);
  areas.setInputNormals(normals);
  pcl::PointCloud<pcl_pbmh::PointVoronoiArea> out;
  areas.compute(out);
  EXPECT_EQ(out.size(), cloud->size());
  EXPECT_NEAR(areas.getTotalArea(), 4.0 * M_PI, 0.01 * 4.0 * M_PI);

  pcl_pbmh::PointLaplacian<P, N> laplacian;
  laplacian.setInputCloud(cloud);
  laplacian.setInputNormals(normals);
  pcl_pbmh::LaplaceOperator op;
  EXPECT_TRUE(laplacian.compute(op)) << laplacian.getLastError();

  pcl_pbmh::ManifoldHarmonics<P, N> harmonics;
  harmonics.setInputCloud(cloud);
  harmonics.getLaplacian().setInputNormals(normals);
  harmonics.setNumberOfBases(4);
  pcl_pbmh::HarmonicBasis basis;
  EXPECT_TRUE(harmonics.compute(basis)) << harmonics.getLastError();
  EXPECT_EQ(basis.size(), 4);
  return op;
}

} // namespace

TEST(Instantiations, EveryPairLinksAndGivesTheSameOperator)
{
  const pcl_pbmh::LaplaceOperator reference = runPair<pcl::PointXYZ, pcl::Normal>("reference");
  ASSERT_EQ(reference.size(), 400);
  int pairs = 0;
#define PCL_PBMH_PAIR(P, N)                                                                             \
  {                                                                                                     \
    const pcl_pbmh::LaplaceOperator op = runPair<P, N>(#P ", " #N);                                      \
    EXPECT_EQ(op.stiffness.nonZeros(), reference.stiffness.nonZeros()) << #P ", " #N;                   \
    EXPECT_EQ((op.stiffness - reference.stiffness).norm(), 0.0) << #P ", " #N;                          \
    EXPECT_EQ(op.mass, reference.mass) << #P ", " #N;                                                   \
    ++pairs;                                                                                            \
  }
  PCL_PBMH_FOR_EACH_PAIR
#undef PCL_PBMH_PAIR
  EXPECT_EQ(pairs, 11);
}
