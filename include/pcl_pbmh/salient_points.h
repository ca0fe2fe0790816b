/*
 * pcl_pbmh: salient feature points from pairs of adjacent harmonics (paper section 5.5).
 */
#pragma once

#include <pcl_pbmh/harmonic_basis.h>
#include <pcl_pbmh/radius_graph.h>

#include <vector>

namespace pcl_pbmh {

/** \brief Which local extrema of a basis function count. */
enum class SalientExtremum {
  kMaxima,   ///< the paper: H^i(p) larger than at every neighbour (depends on the sign rule of H)
  kExtrema,  ///< local maximum or local minimum (independent of eigenvector signs; the default)
};

/** \brief Salient feature points (paper section 5.5, after Hu et al.): p is selected for the
 * frequency pair (i, i+1) if it is a strict local extremum of both H^i and H^{i+1} over its
 * neighbours in `graph`. Neighbours at squared distance 0 (copies of p) are not compared, so every
 * copy of a point shares the decision of its location. The result is the union over
 * i = first .. last - 1, as cloud indices (basis.point_indices), ascending and without repetitions.
 * \param[in] basis the harmonics (rows = basis.point_indices)
 * \param[in] graph neighbourhoods over the basis rows (same order as the rows of basis.vectors),
 *            e.g. buildRadiusGraph(points, basis.parameters.delta)
 * \param[in] first first frequency index i (>= 1: H^0 is constant)
 * \param[in] last last index such that pairs (i, i+1) with i + 1 <= last are used
 * \param[in] kind maxima only, or maxima and minima
 * \return cloud indices of the salient points; empty if the arguments do not fit the basis
 */
std::vector<int>
salientPoints(const HarmonicBasis& basis, const RadiusGraph& graph, int first, int last,
              SalientExtremum kind = SalientExtremum::kExtrema);

} // namespace pcl_pbmh
