/*
 * pcl_pbmh: the Point-Based Manifold Harmonic Basis as a value, and its file format.
 */
#pragma once

#include <pcl_pbmh/laplace_operator.h>

#include <Eigen/Core>

#include <ostream>
#include <string>
#include <vector>

namespace pcl_pbmh {

/** \brief Which eigenvalue estimate a report uses. */
enum class EigenvalueEstimate {
  kRaw,       ///< eigenvalue mu of the discrete operator itself (S h = mu M h)
  kCorrected, ///< heat-kernel bias removed: lambda = -ln(1 - mu t) / t (flat-space inverse, see below)
  kExtrapolated, ///< Richardson extrapolation to t -> 0 from t and 2t (see below); the default report
};

/** \brief Name of an estimate ("raw", "corrected", "extrapolated"). */
const char*
eigenvalueEstimateName(EigenvalueEstimate e);

/** \brief The first n manifold harmonics of an operator: S H = M H diag(lambda), H^T M H = I.
 *
 * Shapes: N points (operator rows), n bases. `vectors` is N x n, column i is H^i; `eigenvalues`
 * has n ascending entries mu_0 = 0 <= mu_1 <= ... (in 1 / squared input units; tiny negative
 * round-off of the zero eigenvalues is clamped to 0). Eigenvector signs follow a fixed rule:
 * the entry of largest magnitude is positive (ties: the lowest index).
 *
 * Corrected eigenvalues: in flat space the heat-kernel operator maps a Laplace eigenvalue lambda to
 * mu = (1 - exp(-lambda t)) / t; inverting gives lambda = -ln(1 - mu t) / t, which removes the
 * O(t) bias of the operator (NaN where mu t >= 1, i.e. beyond what the kernel resolves).
 * For operators without a heat time (graph Laplacians) corrected == raw.
 *
 * Extrapolated eigenvalues: the heat-kernel operator's eigenvalues carry a bias with a flat part
 * (inverted exactly by the correction above) and a curvature part (on the unit sphere
 * mu = lambda (1 - (lambda - 2) t / 2) + O(t^2), so the flat correction leaves +t lambda), which is
 * linear in t. So lambda_0 = 2 lambda_c(t) - lambda_c(2t), with lambda_c(2t) the correction at 2t
 * of the Rayleigh quotient h^T S_2t h of each eigenvector on the operator re-assembled at 2t
 * (accurate to second order), removes both whatever the surface and however large lambda t is.
 * Where lambda_c(2t) is undefined (mu(2t) 2t >= 1) or the result is negative, the entry is the
 * corrected value. Until 2026-12-20 the extrapolation was 2 mu(t) - mu(2t) on the raw values, which
 * is as good where lambda t <= 0.1 but falls behind above (-19 % at lambda t = 1.1 on a 1,000-point
 * sphere, where this one is within 1.2 %: docs/OPERATOR.md "Extrapolation of the corrected
 * values"). It is what tools report by default. NaN when not computed (non-heat-kernel operators
 * or not enough memory for the 2t operator): then reportedEigenvalues() falls back to the
 * corrected values.
 */
struct HarmonicBasis
{
  Eigen::VectorXd eigenvalues;           ///< raw mu_i, n, ascending
  Eigen::VectorXd corrected_eigenvalues; ///< lambda_i, n (see above)
  Eigen::VectorXd extrapolated_eigenvalues; ///< 2 mu(t) - mu(2t), n (see above; NaN if not computed)
  Eigen::MatrixXd vectors;               ///< H, N x n, M-orthonormal
  Eigen::VectorXd mass;                  ///< diagonal of M, N
  std::vector<int> point_indices;        ///< cloud index of each row of H (size N)
  int cloud_size = 0;                    ///< number of points of the cloud the rows refer to
  OperatorParameters parameters;         ///< parameters of the operator the basis was computed from
  int component_count = 0;               ///< connected components of the operator's graph
  EigenvalueEstimate reported = EigenvalueEstimate::kExtrapolated; ///< which estimate tools report

  /// Number of bases n.
  Eigen::Index
  size() const
  {
    return eigenvalues.size();
  }
  /// The eigenvalues selected by `reported`.
  const Eigen::VectorXd&
  reportedEigenvalues() const
  {
    if (reported == EigenvalueEstimate::kRaw)
      return eigenvalues;
    if (reported == EigenvalueEstimate::kExtrapolated && extrapolated_eigenvalues.size() == eigenvalues.size() &&
        extrapolated_eigenvalues.allFinite())
      return extrapolated_eigenvalues;
    return corrected_eigenvalues;
  }
};

/** \brief Corrected eigenvalue -ln(1 - mu t) / t of a raw one (NaN if mu t >= 1; mu if t <= 0). */
double
correctHeatKernelEigenvalue(double mu, double t);

/** \brief Write a basis in the versioned little-endian binary format ("PBMHBAS1") to a stream
 *  (opened in binary mode). Returns false and sets `error`, writing nothing, for a basis that
 *  loadHarmonicBasis() would refuse (inconsistent sizes, no basis, cloud_size below the rows, a
 *  point index outside the cloud), and for a stream failure. */
bool
writeHarmonicBasis(std::ostream& out, const HarmonicBasis& basis, std::string& error);

/** \brief Write a basis to a file (see writeHarmonicBasis()), atomically: a temporary file
 *  renamed over `path` (over the file it names, when `path` is a symbolic link: the link stays).
 *  An existing device or FIFO (/dev/null, a pipe) is written to instead, never replaced. Returns
 *  false and sets `error` on failure. */
bool
saveHarmonicBasis(const std::string& path, const HarmonicBasis& basis, std::string& error);

/** \brief Read a basis written by saveHarmonicBasis(). Validates magic, version, sizes and that
 *  the file is complete; returns false and sets `error` on any mismatch. */
bool
loadHarmonicBasis(const std::string& path, HarmonicBasis& basis, std::string& error);

} // namespace pcl_pbmh
