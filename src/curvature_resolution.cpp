/*
 * pcl_pbmh: sqrt(t) kappa_max from a least-squares shape operator over the operator's neighbours.
 */
#include <pcl_pbmh/curvature_resolution.h>

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <vector>

namespace pcl_pbmh {

namespace {

/// Largest absolute principal curvature at point i, or NaN when its neighbours do not span two
/// tangent directions. W solves min sum_j w |b_j - W a_j|^2 for tangent-plane displacement a_j
/// and normal change b_j: W = C A^-1 with A = sum w a a^T, C = sum w b a^T.
double
largestPrincipalCurvature(const LaplaceOperator& op, Eigen::Index i)
{
  const Eigen::Vector3d ni = op.normals.col(i);
  const Eigen::Vector3d pi = op.points.col(i);
  const Eigen::Vector3d e1 = ni.unitOrthogonal();
  const Eigen::Vector3d e2 = ni.cross(e1);
  Eigen::Matrix2d A = Eigen::Matrix2d::Zero(), C = Eigen::Matrix2d::Zero();
  for (Eigen::SparseMatrix<double>::InnerIterator it(op.stiffness, i); it; ++it) {
    const Eigen::Index j = it.row();
    if (j == i)
      continue;
    const double w = std::abs(it.value());
    Eigen::Vector3d nj = op.normals.col(j);
    if (nj.dot(ni) < 0.0)
      nj = -nj;
    const Eigen::Vector3d dp = op.points.col(j) - pi;
    const Eigen::Vector3d dn = nj - ni;
    const Eigen::Vector2d a(e1.dot(dp), e2.dot(dp));
    const Eigen::Vector2d b(e1.dot(dn), e2.dot(dn));
    A.noalias() += w * a * a.transpose();
    C.noalias() += w * b * a.transpose();
  }
  // Two directions: the smaller eigenvalue of A is a fair share of the larger (a neighbourhood on
  // a line, e.g. a single row of points, says nothing about the other direction).
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> spread(A, Eigen::EigenvaluesOnly);
  if (!(spread.eigenvalues()(0) > 1e-3 * spread.eigenvalues()(1)))
    return std::numeric_limits<double>::quiet_NaN();
  const Eigen::Matrix2d W = C * A.inverse();
  const Eigen::Matrix2d symmetric = 0.5 * (W + W.transpose());
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> principal(symmetric, Eigen::EigenvaluesOnly);
  return principal.eigenvalues().cwiseAbs().maxCoeff();
}

/// The q-quantile (0 <= q <= 1) of values, by partial sorting (values is reordered).
double
quantile(std::vector<double>& values, double q)
{
  const std::size_t k = static_cast<std::size_t>(std::floor(q * static_cast<double>(values.size() - 1)));
  std::nth_element(values.begin(), values.begin() + static_cast<std::ptrdiff_t>(k), values.end());
  return values[k];
}

} // namespace

CurvatureResolution
curvatureResolution(const LaplaceOperator& op, std::size_t max_samples)
{
  CurvatureResolution result;
  const Eigen::Index n = op.size();
  const double t = op.parameters.t;
  if (n == 0 || !(t > 0.0) || !std::isfinite(t) || op.points.cols() != n || op.normals.cols() != n ||
      op.stiffness.rows() != n || op.stiffness.cols() != n || max_samples == 0)
    return result;
  const bool local_t = op.heat_time_scale.size() == n;
  // ceil(n / max_samples) without n + max_samples - 1, which could overflow
  const std::size_t rows = static_cast<std::size_t>(n);
  const Eigen::Index stride = static_cast<Eigen::Index>(1 + (rows - 1) / max_samples);
  std::vector<double> resolution;
  resolution.reserve(static_cast<std::size_t>(n / stride + 1));
  for (Eigen::Index i = 0; i < n; i += stride) {
    if (!op.points.col(i).allFinite() || !op.normals.col(i).allFinite())
      continue;
    const double kappa = largestPrincipalCurvature(op, i);
    const double ti = local_t ? t * op.heat_time_scale(i) : t;
    if (std::isfinite(kappa) && ti > 0.0)
      resolution.push_back(std::sqrt(ti) * kappa);
  }
  if (resolution.empty())
    return result;
  result.samples = resolution.size();
  result.median = quantile(resolution, 0.5);
  result.p90 = quantile(resolution, 0.9);
  return result;
}

} // namespace pcl_pbmh
