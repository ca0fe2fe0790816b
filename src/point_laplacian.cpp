/*
 * pcl_pbmh: explicit instantiations of PointLaplacian for the pairs of instantiated_point_types.h.
 * Custom point types: define PCL_NO_PRECOMPILE before including <pcl_pbmh/point_laplacian.h>.
 */
#include "instantiated_point_types.h"

#include <pcl_pbmh/impl/point_laplacian.hpp>
#include <pcl_pbmh/impl/voronoi_area.hpp>

namespace pcl_pbmh {
#define PCL_PBMH_PAIR(P, N) template class PointLaplacian<P, N>;
PCL_PBMH_FOR_EACH_PAIR
#undef PCL_PBMH_PAIR
} // namespace pcl_pbmh
