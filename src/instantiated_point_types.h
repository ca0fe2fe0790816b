/*
 * pcl_pbmh (internal, not installed): the (point type, normal type) pairs the library is compiled
 * for, one list for VoronoiAreaEstimation and PointLaplacian, so that every pair has both (a
 * PointLaplacian pair without its VoronoiAreaEstimation left a user's `VoronoiAreaEstimation<P, N>`
 * with an undefined constructor). The README lists the same pairs.
 *
 * Usage: #define PCL_PBMH_PAIR(P, N) <what to do for one pair>, then PCL_PBMH_FOR_EACH_PAIR.
 */
#pragma once

#include <pcl/point_types.h>

// clang-format off
#define PCL_PBMH_FOR_EACH_PAIR                                         \
  PCL_PBMH_PAIR(pcl::PointXYZ, pcl::Normal)                            \
  PCL_PBMH_PAIR(pcl::PointXYZ, pcl::PointNormal)                       \
  PCL_PBMH_PAIR(pcl::PointXYZI, pcl::Normal)                           \
  PCL_PBMH_PAIR(pcl::PointXYZRGB, pcl::Normal)                         \
  PCL_PBMH_PAIR(pcl::PointXYZRGBA, pcl::Normal)                        \
  PCL_PBMH_PAIR(pcl::PointNormal, pcl::Normal)                         \
  PCL_PBMH_PAIR(pcl::PointNormal, pcl::PointNormal)                    \
  PCL_PBMH_PAIR(pcl::PointXYZRGBNormal, pcl::Normal)                   \
  PCL_PBMH_PAIR(pcl::PointXYZRGBNormal, pcl::PointXYZRGBNormal)        \
  PCL_PBMH_PAIR(pcl::PointXYZINormal, pcl::Normal)                     \
  PCL_PBMH_PAIR(pcl::PointXYZINormal, pcl::PointXYZINormal)
// clang-format on
