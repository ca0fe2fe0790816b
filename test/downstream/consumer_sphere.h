// Shared by the consumer's translation units: a unit sphere sampled on a golden-angle spiral,
// and the checks applied to a Laplace operator built on it.
#pragma once

#include <pcl_pbmh/laplace_operator.h>

#include <Eigen/Core>

#include <cmath>
#include <cstddef>
#include <string>

namespace consumer {

/** \brief n points on the unit sphere (golden-angle spiral), 3 x n; the outward normal of point
 *  i is its position. */
inline Eigen::Matrix3Xd
fibonacciSphere(std::size_t n)
{
  const double pi = 3.14159265358979323846;
  const double golden_angle = pi * (3.0 - std::sqrt(5.0));
  Eigen::Matrix3Xd p(3, static_cast<Eigen::Index>(n));
  for (std::size_t i = 0; i < n; ++i) {
    const double z = 1.0 - (2.0 * static_cast<double>(i) + 1.0) / static_cast<double>(n);
    const double r = std::sqrt(1.0 - z * z);
    const double phi = golden_angle * static_cast<double>(i);
    p.col(static_cast<Eigen::Index>(i)) << r * std::cos(phi), r * std::sin(phi), z;
  }
  return p;
}

/// Build the default PB-MHB operator of fibonacciSphere(n) through PointLaplacian with
/// pcl::PointXYZ: the library's explicit instantiation (main.cpp).
bool
sphereOperatorPrecompiled(std::size_t n, pcl_pbmh::LaplaceOperator& op);

/// The same through a point type of the consumer's own, header-only with PCL_NO_PRECOMPILE
/// (custom_point_type.cpp).
bool
sphereOperatorCustomPointType(std::size_t n, pcl_pbmh::LaplaceOperator& op);

} // namespace consumer
