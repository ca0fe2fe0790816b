/*
 * pcl_pbmh: explicit instantiations of PointLaplacian for the common PCL point types.
 * Custom point types: define PCL_NO_PRECOMPILE before including <pcl_pbmh/point_laplacian.h>.
 */
#include <pcl_pbmh/impl/point_laplacian.hpp>
#include <pcl_pbmh/impl/voronoi_area.hpp>

#include <pcl/point_types.h>

namespace pcl_pbmh {
template class PointLaplacian<pcl::PointXYZ, pcl::Normal>;
template class PointLaplacian<pcl::PointXYZ, pcl::PointNormal>;
template class PointLaplacian<pcl::PointXYZI, pcl::Normal>;
template class PointLaplacian<pcl::PointXYZRGB, pcl::Normal>;
template class PointLaplacian<pcl::PointXYZRGBA, pcl::Normal>;
template class PointLaplacian<pcl::PointNormal, pcl::Normal>;
template class PointLaplacian<pcl::PointXYZRGBNormal, pcl::Normal>;
template class PointLaplacian<pcl::PointNormal, pcl::PointNormal>;
template class PointLaplacian<pcl::PointXYZRGBNormal, pcl::PointXYZRGBNormal>;
template class PointLaplacian<pcl::PointXYZINormal, pcl::PointXYZINormal>;
} // namespace pcl_pbmh
