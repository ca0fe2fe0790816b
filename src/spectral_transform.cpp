/*
 * pcl_pbmh: spectral transform and filters (see spectral_transform.h).
 */
#include <pcl_pbmh/spectral_transform.h>

#include <cmath>
#include <stdexcept>
#include <string>

namespace pcl_pbmh {
namespace {

/// Eigen checks the sizes of products only in debug builds: a release build reads out of bounds.
void
requireRows(const char* function, const char* what, Eigen::Index rows, Eigen::Index expected, const char* of)
{
  if (rows != expected)
    throw std::invalid_argument(std::string(function) + ": " + what + " has " + std::to_string(rows) +
                                " rows, the basis has " + std::to_string(expected) + " " + of);
}

void
requireConsistentBasis(const char* function, const HarmonicBasis& basis)
{
  requireRows(function, "the mass vector", basis.mass.size(), basis.vectors.rows(), "points");
}

} // namespace

Eigen::MatrixXd
forwardTransform(const HarmonicBasis& basis, const Eigen::MatrixXd& fields)
{
  requireConsistentBasis("forwardTransform", basis);
  requireRows("forwardTransform", "the field matrix", fields.rows(), basis.vectors.rows(), "points");
  return basis.vectors.transpose() * (basis.mass.asDiagonal() * fields);
}

Eigen::MatrixXd
inverseTransform(const HarmonicBasis& basis, const Eigen::MatrixXd& coefficients)
{
  requireRows("inverseTransform", "the coefficient matrix", coefficients.rows(), basis.vectors.cols(), "bases");
  return basis.vectors * coefficients;
}

Eigen::MatrixXd
spectralFilter(const HarmonicBasis& basis, const Eigen::MatrixXd& fields, const TransferFunction& gain,
               double residual_gain)
{
  const Eigen::MatrixXd coefficients = forwardTransform(basis, fields); // checks the sizes
  const Eigen::VectorXd& lambda = basis.reportedEigenvalues();
  requireRows("spectralFilter", "the eigenvalue vector", lambda.size(), basis.vectors.cols(), "bases");
  Eigen::VectorXd g(basis.size());
  for (Eigen::Index i = 0; i < g.size(); ++i) {
    const double value = std::isfinite(lambda(i)) ? lambda(i) : basis.eigenvalues(i);
    g(i) = gain(static_cast<int>(i), value);
  }
  const Eigen::MatrixXd projection = inverseTransform(basis, coefficients);
  Eigen::MatrixXd filtered = inverseTransform(basis, g.asDiagonal() * coefficients);
  if (residual_gain != 0.0)
    filtered += residual_gain * (fields - projection);
  return filtered;
}

TransferFunction
sharpLowPass(int keep)
{
  return [keep](int index, double) { return index < keep ? 1.0 : 0.0; };
}

TransferFunction
smoothLowPass(double cutoff_eigenvalue)
{
  return [cutoff_eigenvalue](int, double lambda) {
    const double r = lambda / cutoff_eigenvalue;
    return std::exp(-r * r);
  };
}

TransferFunction
bandEnhancement(int first, int last, double boost, int ramp)
{
  return [first, last, boost, ramp](int index, double) {
    double w = 0.0;
    if (index >= first && index <= last)
      w = 1.0;
    else if (ramp > 0 && index < first && index >= first - ramp)
      w = 0.5 * (1.0 - std::cos(M_PI * (index - (first - ramp - 1)) / (ramp + 1)));
    else if (ramp > 0 && index > last && index <= last + ramp)
      w = 0.5 * (1.0 - std::cos(M_PI * ((last + ramp + 1) - index) / (ramp + 1)));
    return 1.0 + boost * w;
  };
}

} // namespace pcl_pbmh
