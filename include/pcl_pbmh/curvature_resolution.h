/*
 * pcl_pbmh: how well an operator's heat kernel resolves the curvature of the surface it was built
 * on, sqrt(t) * kappa_max, the width of the kernel against the smallest radius of curvature.
 */
#pragma once

#include <pcl_pbmh/laplace_operator.h>

#include <cstddef>
#include <limits>

namespace pcl_pbmh {

/** \brief sqrt(t_i) kappa_max(p_i) over a deterministic sample of an operator's points.
 *
 *  The heat-kernel operators measure distances as chords in space, so their Laplacian carries a
 *  bias of order t kappa^2 where the surface curves (kappa = 1 / radius of curvature). On a
 *  cylinder of radius R a second-order expansion gives L v^2 = 2 (1 + t / 4R^2) along the axis and
 *  L x = -x / R^2 (1 + 3t / 4R^2) around it; once sqrt(t) approaches R the kernel also reaches
 *  across the tube. The t-extrapolated eigenvalues remove the linear part of that bias, not the
 *  rest. Measured (2026-12-20, automatic t, Fibonacci sampling, bands 1-6 of thin tori against a
 *  96-points-around reference): sqrt(t) kappa_max = 0.26 (24 points around the tube) 0.1-0.5 %,
 *  0.38 (16 around) 3.6-8.4 %, 0.46 (12 around) 8.6-15.6 %; L x on a cylinder, where nothing is
 *  extrapolated, 1.3 % at 0.13, 3 % at 0.20, 7.9 % at 0.39 (2 pi / N for 48, 32, 16 points around). A unit sphere of 4,000 Fibonacci
 *  points has 0.056, of 1,000 random points ~0.19 (docs/OPERATOR.md).
 *
 *  kappa_max at p_i is the largest absolute principal curvature of a least-squares fit of the
 *  shape operator, the 2 x 2 map W with n_j - n_i ~ W (p_j - p_i) in the tangent plane of n_i,
 *  over the operator's own neighbours j of i weighted by |S_ij| (the kernel and the areas): the
 *  entries of S's column i, which for the non-symmetric Belkin operator are the points whose rows
 *  hold i (the same neighbourhood up to its triangles). W is symmetrised, and the normals of
 *  neighbours are flipped to agree with n_i (they are unoriented).
 *  Normal noise adds to it: noisy normals read as curvature at the kernel's scale, which they are
 *  for the operator. Scale, rotation and translation invariant. */
struct CurvatureResolution
{
  double median = std::numeric_limits<double>::quiet_NaN(); ///< median of sqrt(t_i) kappa_max (dimensionless)
  double p90 = std::numeric_limits<double>::quiet_NaN();    ///< 90th percentile
  std::size_t samples = 0; ///< points measured (0: no heat time, no geometry, or no point with two neighbour directions)
};

/** \brief Median of sqrt(t) kappa_max above which results carry errors of a few percent or more
 *  (thin tori: 0.26 gave at most 0.5 %, 0.38 gave 3.6-8.4 %; see CurvatureResolution). */
constexpr double kUnresolvedCurvature = 0.3;

/** \brief Measure sqrt(t_i) kappa_max on up to `max_samples` points (every ceil(N / max_samples)-th
 *  row, so the result does not depend on the thread count or a seed).
 *  \param[in] op an operator with a heat time (parameters.t > 0: PB-MHB or Belkin), its points and
 *             normals (3 x N); t_i = t heat_time_scale(i) with a local heat time
 *  \param[in] max_samples >= 1
 *  \return samples = 0 when the operator has no heat time or no recorded geometry */
CurvatureResolution
curvatureResolution(const LaplaceOperator& op, std::size_t max_samples = 4096);

} // namespace pcl_pbmh
