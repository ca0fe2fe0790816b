/*
 * pcl_pbmh (internal, not installed): quantities of the heat-kernel operator computed pair by pair
 * without assembling it (see heat_kernel_operator.cpp).
 */
#pragma once

#include <pcl_pbmh/heat_kernel_operator.h>
#include <pcl_pbmh/progress.h>

#include <Eigen/Core>

namespace pcl_pbmh {
namespace detail {

/** \brief q_v = h_v^T S h_v for every column h_v of H, with S the operator that
 *  assembleHeatKernelOperator() builds from the same arguments (same pairs, same weights), but
 *  without storing S: memory is one n x N copy of H plus n values per grid cell, instead of S
 *  itself (12 bytes per nonzero, ~2x the base operator's for the 2t operator of the extrapolation).
 *  Equal to the assembled h^T S h up to round-off (it sums w_ij (h_i - h_j)^2 over the pairs,
 *  which avoids the cancellation of the diagonal against the off-diagonal terms); the result
 *  does not depend on the thread count.
 * \param[in] H N x n, one field per column (N = points.cols())
 * \param[in] progress called with the fraction of points done (progress.h contract); may be empty
 * \return n values, in the units of S times those of H squared
 * \throws std::invalid_argument as assembleHeatKernelOperator(), or for a wrong H size */
Eigen::VectorXd
heatKernelQuadraticForms(const Eigen::Matrix3Xd& points, const Eigen::Matrix3Xd& normals,
                         const Eigen::VectorXd& sheet_noise, const Eigen::VectorXd& areas,
                         const Eigen::VectorXd& heat_time_scale, const OperatorParameters& parameters, SheetCoupling coupling, const Eigen::MatrixXd& H,
                         unsigned int num_threads = 0, const ProgressCallback& progress = {});

} // namespace detail
} // namespace pcl_pbmh
