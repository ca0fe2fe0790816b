/*
 * pcl_pbmh (internal, not installed): the kNormalConsistent sheet rule (see SheetCoupling in
 * heat_kernel_operator.h), the one decision of "do points i and j lie on the same sheet" that the
 * sheet-noise estimate, the heat-time selection and the operator assembly all use.
 */
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>

namespace pcl_pbmh {
namespace detail {

/// Part of the chord's climb out of the tangent planes that the turning of the normals does not
/// explain (0 on a smooth sheet, ~ the noise on a noisy one, ~ the gap across two sheets).
/// Points p_i, p_j, unit normals n_i, n_j, d2 = |p_j - p_i|^2.
inline double
unexplainedOffset(const Eigen::Vector3d& pi, const Eigen::Vector3d& ni, const Eigen::Vector3d& pj,
                  const Eigen::Vector3d& nj, double d2)
{
  const Eigen::Vector3d d = pj - pi;
  const double offset = std::max(std::abs(ni.dot(d)), std::abs(nj.dot(d)));
  // sin(theta / 2) of the angle theta between the (unoriented) normals, from |n_i x n_j| and
  // |n_i . n_j| without acos (accurate for small angles).
  const double sin_theta = ni.cross(nj).norm();
  const double cos_theta = std::abs(ni.dot(nj));
  const double sin_half = sin_theta / std::sqrt(2.0 * (1.0 + cos_theta));
  return offset - std::sqrt(d2) * sin_half;
}

/// The sheet rule's allowance for normal-estimation error: sin(2 degrees) of the chord.
inline double
sheetSlack()
{
  return std::sin(2.0 * M_PI / 180.0);
}

/// The sheet rule's allowance for measurement noise, from the two points' sheet noise (0 without).
inline double
sheetNoiseAllowance(double noise_i, double noise_j)
{
  return 3.0 * std::max(noise_i, noise_j);
}

/// The kNormalConsistent decision for one pair (see SheetCoupling): points p_i, p_j, unit normals
/// n_i, n_j, d2 = |p_j - p_i|^2, allowance from sheetNoiseAllowance(), slack = sheetSlack().
/// Symmetric in i and j, bit for bit. The one definition that both the parameter selection
/// (SheetTest) and the assembly (HeatKernelPairs::coupled) decide with.
inline bool
sheetCoupled(const Eigen::Vector3d& pi, const Eigen::Vector3d& ni, const Eigen::Vector3d& pj,
             const Eigen::Vector3d& nj, double d2, double allowance, double slack)
{
  return unexplainedOffset(pi, ni, pj, nj, d2) <= std::sqrt(d2) * slack + allowance;
}

/// The kNormalConsistent pair rule on point-indexed arrays.
struct SheetTest
{
  const Eigen::Matrix3Xd& points;
  const Eigen::Matrix3Xd& normals;
  const Eigen::VectorXd& noise;
  bool enabled;
  double slack = sheetSlack();

  bool
  operator()(Eigen::Index i, Eigen::Index j, double d2) const
  {
    if (!enabled)
      return true;
    const double allowance = noise.size() > 0 ? sheetNoiseAllowance(noise(i), noise(j)) : 0.0;
    return sheetCoupled(points.col(i), normals.col(i), points.col(j), normals.col(j), d2, allowance, slack);
  }
};

} // namespace detail
} // namespace pcl_pbmh
