// Header-only use of the installed templates (impl/*.hpp) with a point type the library was not
// compiled for: PCL_NO_PRECOMPILE must come before every PCL / pcl_pbmh header of this unit.
#define PCL_NO_PRECOMPILE
#include <pcl_pbmh/point_laplacian.h>

#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <pcl/register_point_struct.h>

#include "consumer_sphere.h"

namespace consumer {

/// A surfel-like point with an extra field: no pcl_pbmh instantiation exists for it.
struct EIGEN_ALIGN16 SurfelPoint
{
  PCL_ADD_POINT4D;
  float confidence;
  PCL_MAKE_ALIGNED_OPERATOR_NEW
};

} // namespace consumer

// clang-format off
POINT_CLOUD_REGISTER_POINT_STRUCT(consumer::SurfelPoint,
                                  (float, x, x)
                                  (float, y, y)
                                  (float, z, z)
                                  (float, confidence, confidence))
// clang-format on

bool
consumer::sphereOperatorCustomPointType(std::size_t n, pcl_pbmh::LaplaceOperator& op)
{
  const Eigen::Matrix3Xd p = fibonacciSphere(n);
  auto cloud = std::make_shared<pcl::PointCloud<SurfelPoint>>();
  auto normals = std::make_shared<pcl::PointCloud<pcl::Normal>>();
  for (Eigen::Index i = 0; i < p.cols(); ++i) {
    SurfelPoint s;
    s.x = static_cast<float>(p(0, i));
    s.y = static_cast<float>(p(1, i));
    s.z = static_cast<float>(p(2, i));
    s.data[3] = 1.0f;
    s.confidence = 1.0f;
    cloud->push_back(s);
    normals->push_back(pcl::Normal(s.x, s.y, s.z));
  }
  pcl_pbmh::PointLaplacian<SurfelPoint> laplacian;
  laplacian.setInputCloud(cloud);
  laplacian.setInputNormals(normals);
  return laplacian.compute(op);
}
