/*
 * pcl_pbmh: Point-Based Manifold Harmonic Transform (paper eq. 3.10-3.11) and spectral filters.
 */
#pragma once

#include <pcl_pbmh/harmonic_basis.h>

#include <Eigen/Core>

#include <functional>

namespace pcl_pbmh {

/** \brief Forward transform of k fields: coefficients C = H^T M F.
 * \param[in] basis n bases over N points
 * \param[in] fields N x k, one field per column (e.g. x, y, z)
 * \return n x k spectral coefficients (C(i, c) = <f_c, H^i>_M)
 * \throws std::invalid_argument when fields does not have N rows (or the basis' mass not N values)
 */
Eigen::MatrixXd
forwardTransform(const HarmonicBasis& basis, const Eigen::MatrixXd& fields);

/** \brief Inverse transform: F = H C (N x k) for n x k coefficients. With n < N this is the
 *  M-orthogonal projection of the original fields onto the span of the basis.
 * \throws std::invalid_argument when coefficients does not have n rows */
Eigen::MatrixXd
inverseTransform(const HarmonicBasis& basis, const Eigen::MatrixXd& coefficients);

/** \brief Transfer function of a spectral filter: gain for basis index i with eigenvalue lambda
 *  (the basis' reported eigenvalue, 1 / squared input units). */
using TransferFunction = std::function<double(int index, double eigenvalue)>;

/** \brief Spectral filter: F' = sum_i g(i, lambda_i) C_i H^i + g_rest * (F - H C).
 *
 * `residual_gain` g_rest multiplies the part of the fields the basis does not represent (the
 * frequencies above the last basis): 0 for low-pass filters, 1 for filters that only reshape the
 * low frequencies (band enhancement / detail exaggeration keep the fine detail).
 * \param[in] fields N x k
 * \return N x k filtered fields
 * \throws std::invalid_argument as forwardTransform(), or for a basis without n eigenvalues
 */
Eigen::MatrixXd
spectralFilter(const HarmonicBasis& basis, const Eigen::MatrixXd& fields, const TransferFunction& gain,
               double residual_gain);

/** \brief Sharp low-pass: gain 1 for the first `keep` bases, 0 above (and for the residual). */
TransferFunction
sharpLowPass(int keep);

/** \brief Smooth low-pass: gain exp(-(lambda / cutoff)^2) (a heat-like roll-off). */
TransferFunction
smoothLowPass(double cutoff_eigenvalue);

/** \brief Band enhancement (paper Fig. 1 "detail enhancement"): gain 1 + boost inside
 *  [first, last] basis indices with a smooth (raised-cosine) ramp of `ramp` indices on each side,
 *  1 elsewhere. Use residual_gain 1 with it. */
TransferFunction
bandEnhancement(int first, int last, double boost, int ramp = 2);

} // namespace pcl_pbmh
