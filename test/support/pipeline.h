/*
 * Test support: small helpers shared by the operator and harmonics tests.
 */
#pragma once

#include <pcl_pbmh/manifold_harmonics.h>
#include <pcl_pbmh/point_laplacian.h>
#include <pcl_pbmh/synthetic_shapes.h>

#include <pcl/common/io.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>

#include <Eigen/Geometry>

#include <gtest/gtest.h>

#include <memory>

namespace pcl_pbmh {
namespace test {

using Cloud = pcl::PointCloud<pcl::PointXYZ>;

/// x, y, z of a generated shape (normals dropped: the pipeline estimates its own).
inline Cloud::Ptr
positions(const ShapeSample& shape)
{
  Cloud::Ptr cloud(new Cloud);
  pcl::copyPointCloud(shape.cloud, *cloud);
  return cloud;
}

/// A unit sphere of two densities: the upper hemisphere (z > 0) of an n_upper-point Fibonacci
/// sphere and the lower one (z <= 0) of an n_lower-point one.
inline Cloud::Ptr
hemispheresOfTwoDensities(std::size_t n_upper, std::size_t n_lower)
{
  // The generated clouds are held in locals: `for (p : positions(...)->points)` would iterate over
  // a cloud already destroyed (the range-for keeps only the member alive, not the shared_ptr).
  const Cloud::Ptr upper = positions(makeSphere(n_upper, Sampling::kFibonacci));
  const Cloud::Ptr lower = positions(makeSphere(n_lower, Sampling::kFibonacci));
  Cloud::Ptr cloud(new Cloud);
  for (const auto& p : upper->points)
    if (p.z > 0)
      cloud->push_back(p);
  for (const auto& p : lower->points)
    if (p.z <= 0)
      cloud->push_back(p);
  return cloud;
}

/// Apply an affine map to every point (in double, rounded once to float).
inline Cloud::Ptr
transformed(const Cloud& cloud, const Eigen::Affine3d& map)
{
  Cloud::Ptr out(new Cloud);
  out->reserve(cloud.size());
  for (const auto& p : cloud) {
    const Eigen::Vector3d q = map * p.getVector3fMap().cast<double>();
    out->push_back(pcl::PointXYZ(static_cast<float>(q.x()), static_cast<float>(q.y()), static_cast<float>(q.z())));
  }
  return out;
}

/// The default PB-MHB operator of a cloud; fails the test if it cannot be built.
inline LaplaceOperator
defaultOperator(const Cloud::ConstPtr& cloud, PointLaplacian<pcl::PointXYZ>* configured = nullptr)
{
  PointLaplacian<pcl::PointXYZ> local;
  PointLaplacian<pcl::PointXYZ>& laplacian = configured ? *configured : local;
  laplacian.setInputCloud(cloud);
  LaplaceOperator op;
  EXPECT_TRUE(laplacian.compute(op)) << laplacian.getLastError();
  return op;
}

/// Default basis of n harmonics of a cloud.
inline HarmonicBasis
defaultBasis(const Cloud::ConstPtr& cloud, int n)
{
  ManifoldHarmonics<pcl::PointXYZ> mh;
  mh.setInputCloud(cloud);
  mh.setNumberOfBases(n);
  HarmonicBasis basis;
  EXPECT_TRUE(mh.compute(basis)) << mh.getLastError();
  return basis;
}

/// Column of one coordinate (0 = x, 1 = y, 2 = z) over the operator rows.
inline Eigen::VectorXd
coordinate(const LaplaceOperator& op, int axis)
{
  return op.points.row(axis).transpose();
}

/// M-weighted relative L2 error |a - b|_M / |b|_M.
inline double
relativeError(const Eigen::VectorXd& a, const Eigen::VectorXd& b, const Eigen::VectorXd& mass)
{
  const Eigen::VectorXd d = a - b;
  return std::sqrt(d.dot(mass.cwiseProduct(d)) / b.dot(mass.cwiseProduct(b)));
}

/// Analytic eigenvalue of band l on the unit sphere and the index range of band l.
inline double
sphereEigenvalue(int index)
{
  int l = 0;
  while ((l + 1) * (l + 1) <= index)
    ++l;
  return l * (l + 1.0);
}

} // namespace test
} // namespace pcl_pbmh
