/*
 * pcl_pbmh (internal): the inner sum of h^T S h computed pair by pair,
 * acc += sum_p w_p (h_i - h_p)^2, lane by lane over the n fields of a point.
 *
 * Why a kernel of its own: heatKernelQuadraticForms() (the eigenvalue extrapolation's Rayleigh
 * quotients on the 2t operator) spends most of its time in this loop, n = 100 lanes for each of
 * ~70 million pairs at 250,000 random points; compiled without -march it ran on SSE2's two lanes.
 */
#pragma once

#include <cstddef>

namespace pcl_pbmh {
namespace detail {

/** \brief acc[v] += sum over p < pairs of weights[p] * (own[v] - others[p][v])^2, for v < n.
 *
 * Each acc[v] is summed in the order of the pairs (p = 0, 1, ...), as the plain loop would:
 * the same bits for any blocking of the lanes, up to the fused multiply-adds of the x86-64-v3/v4
 * clones (simd_lanes.h).
 * \param[in] own n values (the point's fields)
 * \param[in] others `pairs` pointers to n values each (the partners' fields)
 * \param[in] weights `pairs` weights w_p
 * \param[in,out] acc n sums; must not overlap own or others */
void
addWeightedSquaredDifferences(const double* own, const double* const* others, const double* weights,
                              std::size_t pairs, std::ptrdiff_t n, double* acc);

} // namespace detail
} // namespace pcl_pbmh
