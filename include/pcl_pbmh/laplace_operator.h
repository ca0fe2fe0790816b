/*
 * pcl_pbmh: the discrete Laplace-Beltrami operator as a value.
 */
#pragma once

#include <Eigen/Core>
#include <Eigen/SparseCore>

#include <string>
#include <vector>

namespace pcl_pbmh {

/** \brief Which discrete Laplacian an operator is (paper sections 3.4, 3.5 and 5.2). */
enum class OperatorType {
  kPbmhb,                ///< the paper's heat-kernel operator on tangent-plane Voronoi areas (eq. 3.5-3.7)
  kBelkin,               ///< Belkin et al.'s L_P^t, local Delaunay triangles within delta/2 (eq. 3.8); non-symmetric
  kBelkinSymmetrized,    ///< (L_P^t + (L_P^t)^T) / 2
  kGraphNormalized,      ///< normalised graph Laplacian I - D^-1/2 A D^-1/2 on the epsilon-ball graph
  kGraphKirchhoff,       ///< Kirchhoff Laplacian D - A on the epsilon-ball graph
  kGraphTutte,           ///< Tutte Laplacian I - D^-1 A on the epsilon-ball graph
};

/** \brief Command-line / file name of an operator type ("pbmhb", "belkin", "belkin_sym",
 *  "graph", "kirchhoff", "tutte"). */
const char*
operatorTypeName(OperatorType type);

/** \brief Parse a name written by operatorTypeName(); returns false for an unknown name. */
bool
parseOperatorType(const std::string& name, OperatorType& type);

/** \brief How t and delta of a heat-kernel operator were obtained. */
enum class ParameterRule {
  kAutomatic,       ///< t from the cloud's own kernel-moment test (see heat_kernel_operator.h)
  kRelativeToSpacing, ///< t = factor * h^2 set by the user
  kExplicit,        ///< t and delta set in input units by the user
  kPaper,           ///< the paper's t(eps) = eps^(1/(2+xi)) (not scale invariant; reproduction only)
};

/** \brief Parameters an operator was built with. Lengths in input units. */
struct OperatorParameters
{
  OperatorType type = OperatorType::kPbmhb;
  ParameterRule rule = ParameterRule::kAutomatic;
  /// heat time, squared input units (0 for graph Laplacians); with a local heat time
  /// (LaplaceOperator::heat_time_scale) the value at the median spacing h
  double t = 0.0;
  double delta = 0.0;   ///< neighbourhood / kernel cutoff radius, input units (at h, as t)
  double spacing = 0.0; ///< sampling spacing h = sqrt(median Voronoi area), input units
  /// Factor applied to the kernel so its truncated second moment equals the untruncated one
  /// (1 / (1 - e^-u (1 + u)), u = delta^2 / 4t); 1 when no correction was applied.
  double cutoff_correction = 1.0;
  bool normal_consistent = false; ///< whether pairs with inconsistent normals were decoupled
};

/** \brief A discrete Laplace-Beltrami operator L = -M^-1 S on N points.
 *
 * Sign convention (the same for every operator type): S is the *stiffness*, N x N, and `mass`
 * holds the N positive diagonal entries of M. For PB-MHB, Kirchhoff and Tutte, S is symmetric
 * positive semidefinite with S * 1 = 0. Two of the paper's comparison operators are symmetric but
 * not like that: the normalised graph Laplacian annihilates D^1/2 * 1 instead of 1, and the
 * symmetrised Belkin operator (L + L^T)/2 has S * 1 = -(L^T 1)/2 != 0 and can be indefinite. The Laplacian is L = -M^-1 S, so that L approximates the
 * analytic Laplace-Beltrami operator Delta (on the unit sphere L z = -2 z), and the generalized
 * eigenproblem S h = lambda M h has eigenvalues lambda >= 0.
 * For the PB-MHB operator S = -Q and M = B = diag(areas) of the paper (Q H = -lambda B H).
 * For the non-symmetric Belkin operator S = -L_P^t and M = I; for graph Laplacians S is the
 * (positive semidefinite) graph Laplacian matrix itself and M = I (Tutte: S = D - A, M = D).
 */
struct LaplaceOperator
{
  Eigen::SparseMatrix<double> stiffness; ///< S, N x N, column-major
  Eigen::VectorXd mass;                  ///< diagonal of M, N, > 0 (units: area for PB-MHB)
  OperatorParameters parameters;
  bool symmetric = true;                 ///< S is exactly (bitwise) symmetric
  /// Cloud index of each operator row (size N). Non-finite input points have no row, so N can be
  /// smaller than the cloud; empty means the identity (row i is point i).
  std::vector<int> point_indices;
  /// Number of points of the cloud the rows refer to (>= N).
  int cloud_size = 0;
  /// Geometry the operator was built on (3 x N, input units; empty if not recorded). Kept so that
  /// derived quantities (e.g. the t-extrapolated eigenvalues) can re-assemble the operator.
  Eigen::Matrix3Xd points;
  Eigen::Matrix3Xd normals; ///< unit normals, 3 x N (any orientation)
  Eigen::VectorXd sheet_noise; ///< per-point sheet noise used by the coupling rule (N, or empty)
  /// Per-point heat-time factor rho (PB-MHB with a local heat time: t_i = parameters.t * rho_i, a
  /// pair uses t (rho_i + rho_j) / 2; N values), or empty when one t is used for every pair.
  Eigen::VectorXd heat_time_scale;

  /// Number of points.
  Eigen::Index
  size() const
  {
    return mass.size();
  }

  /// L f = -M^-1 S f for a field f of size N.
  Eigen::VectorXd
  apply(const Eigen::VectorXd& f) const
  {
    return -(stiffness * f).cwiseQuotient(mass);
  }
};

} // namespace pcl_pbmh
