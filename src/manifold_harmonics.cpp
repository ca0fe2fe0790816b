/*
 * pcl_pbmh: computeManifoldHarmonics (see manifold_harmonics.h).
 */
#include <pcl_pbmh/heat_kernel_operator.h>
#include <pcl_pbmh/manifold_harmonics.h>

#include "heat_kernel_pairs.h"

#include <pcl/console/print.h>

#include <cmath>
#include <exception>
#include <limits>
#include <numeric>

namespace pcl_pbmh {
namespace {

/// 2 lambda_c(mu(t), t) - lambda_c(mu(2t), 2t), lambda_c the flat-space correction and mu(2t) the
/// Rayleigh quotients of the eigenvectors on the operator re-assembled at 2t (see harmonic_basis.h).
/// Returns false when it cannot be computed at all.
bool
extrapolateEigenvalues(const LaplaceOperator& op, const HarmonicBasis& basis, const EigenSolverOptions& solver,
                       Eigen::VectorXd& extrapolated)
{
  if (op.parameters.type != OperatorType::kPbmhb || op.points.cols() != op.size() || !(op.parameters.t > 0.0))
    return false;
  // The Rayleigh quotients h^T S_2t h are streamed pair by pair (detail::heatKernelQuadraticForms):
  // S_2t (about twice the nonzeros of S, delta grows by sqrt 2) is never stored. What is held is a
  // copy of H in grid order; skip it if that would not fit.
  const double bytes = 8.0 * static_cast<double>(basis.vectors.size());
  if (solver.memory_limit_bytes > 0 && bytes > static_cast<double>(solver.memory_limit_bytes))
    return false;
  OperatorParameters wide = op.parameters;
  wide.t = 2.0 * op.parameters.t;
  wide.delta = std::sqrt(2.0) * op.parameters.delta; // same cutoff in units of sqrt(t): same correction
  const SheetCoupling coupling =
      op.parameters.normal_consistent ? SheetCoupling::kNormalConsistent : SheetCoupling::kEuclideanBall;
  ProgressCallback progress; // the solver's callback, as stage "eigenvalue estimates"
  if (solver.progress != nullptr)
    progress = [&solver](double fraction) { solver.progress(fraction, "eigenvalue estimates", solver.progress_user); };
  const Eigen::VectorXd rayleigh = detail::heatKernelQuadraticForms(op.points, op.normals, op.sheet_noise, op.mass,
                                                                    op.heat_time_scale, wide, coupling,
                                                                    basis.vectors, 0, progress); // h^T M h = 1
  // Richardson on the corrected values, not on the raw ones: the flat-space map
  // mu = (1 - e^(-lambda t)) / t is far from linear in t once lambda t is not small (2 mu(t) -
  // mu(2t) is 6 % low at lambda t = 0.5, 19 % at 1.1), and lambda_c inverts it exactly, so what is
  // left to extrapolate is the curvature part, which is linear in t. Where that leaves no value
  // (the 2t kernel no longer resolves the basis: mu(2t) 2t >= 1), or a negative one (the
  // first-order model does not hold: the eigenvector changes too much between t and 2t), the
  // corrected value is reported instead of a clamped or made-up one.
  const double t = op.parameters.t;
  extrapolated.resize(basis.size());
  for (Eigen::Index i = 0; i < basis.size(); ++i) {
    const double at_t = correctHeatKernelEigenvalue(basis.eigenvalues(i), t);
    const double value = 2.0 * at_t - correctHeatKernelEigenvalue(rayleigh(i), 2.0 * t);
    extrapolated(i) = std::isfinite(value) && value >= 0.0 ? value : at_t;
  }
  // Exact zero eigenvalues (constants per component) stay exactly zero.
  for (Eigen::Index i = 0; i < std::min<Eigen::Index>(basis.component_count, basis.size()); ++i)
    extrapolated(i) = basis.eigenvalues(i) == 0.0 ? 0.0 : extrapolated(i);
  return true;
}

} // namespace

bool
computeManifoldHarmonics(const LaplaceOperator& op, const HarmonicsOptions& options, HarmonicBasis& basis,
                         std::string& error, EigenSolverResult* statistics)
{
  basis = HarmonicBasis();
  try {
    if (op.size() == 0) {
      error = "the operator is empty";
      return false;
    }
    if (!op.symmetric) {
      error = std::string("operator '") + operatorTypeName(op.parameters.type) +
              "' is not symmetric: its eigenvectors are no orthonormal basis (use its symmetrisation)";
      return false;
    }
    if (!op.point_indices.empty() && op.point_indices.size() != static_cast<std::size_t>(op.size())) {
      error = "the operator has " + std::to_string(op.point_indices.size()) + " point indices for its " +
              std::to_string(op.size()) + " rows (empty means rows = cloud points)";
      return false;
    }
    if (options.number_of_bases < 1 || options.number_of_bases > op.size()) {
      error = "number of bases " + std::to_string(options.number_of_bases) + " must be between 1 and the " +
              std::to_string(op.size()) + " points of the operator";
      return false;
    }
    EigenSolverResult result;
    EigenSolverOptions solver = options.solver;
    if (solver.preconditioner_ratio == 0.0 && op.parameters.type == OperatorType::kPbmhb)
      solver.preconditioner_ratio = automaticPreconditionerRatio(op.parameters.t, op.parameters.spacing);
    if (!solveSmallestEigenpairs(op.stiffness, op.mass, options.number_of_bases, solver, result, error))
      return false;
    basis.eigenvalues = result.eigenvalues;
    basis.vectors = std::move(result.vectors);
    basis.mass = op.mass;
    basis.parameters = op.parameters;
    basis.reported = options.reported;
    basis.cloud_size = op.cloud_size > 0 ? op.cloud_size : static_cast<int>(op.size());
    if (!op.point_indices.empty())
      basis.point_indices = op.point_indices;
    else {
      basis.point_indices.resize(op.size());
      std::iota(basis.point_indices.begin(), basis.point_indices.end(), 0);
    }
    basis.component_count = countConnectedComponents(op.stiffness);
    basis.corrected_eigenvalues.resize(basis.size());
    for (Eigen::Index i = 0; i < basis.size(); ++i)
      basis.corrected_eigenvalues(i) = correctHeatKernelEigenvalue(basis.eigenvalues(i), op.parameters.t);
    basis.extrapolated_eigenvalues =
        Eigen::VectorXd::Constant(basis.size(), std::numeric_limits<double>::quiet_NaN());
    if (options.extrapolate) {
      Eigen::VectorXd extrapolated;
      if (extrapolateEigenvalues(op, basis, options.solver, extrapolated))
        basis.extrapolated_eigenvalues = extrapolated;
    }
    if (basis.component_count > 1)
      PCL_WARN("[pcl_pbmh::ManifoldHarmonics] the cloud has %d disconnected components: the first %d "
               "eigenvalues are 0 (one constant per component)\n",
               basis.component_count, basis.component_count);
    result.vectors.resize(0, 0);
    if (statistics)
      *statistics = std::move(result);
  }
  catch (const std::bad_alloc&) {
    basis = HarmonicBasis();
    error = "out of memory while computing the basis";
    return false;
  }
  catch (const std::exception& e) {
    basis = HarmonicBasis();
    error = e.what();
    return false;
  }
  return true;
}

} // namespace pcl_pbmh
