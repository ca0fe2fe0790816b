// A consumer of the installed pcl_pbmh package: uses the public API for real work and checks
// exact results, so a wrong library, a wrong ABI or a broken header makes it fail (exit code 1).
#ifdef PCL_PBMH_CONSUMER_ALL_HEADERS
#include "pcl_pbmh_all_headers.h" // every installed header (test/downstream/CMakeLists.txt)
#endif
#include <pcl_pbmh/laplace_operator.h>
#include <pcl_pbmh/point_laplacian.h>
#include <pcl_pbmh/point_types.h>
#include <pcl_pbmh/radius_graph.h>

#include "consumer_sphere.h"

#include <pcl/io/pcd_io.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>

#include <cmath>
#include <cstdio>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

namespace {

int failures = 0;

void
check(bool ok, const std::string& what)
{
  std::printf("%s %s\n", ok ? "ok  " : "FAIL", what.c_str());
  if (!ok)
    ++failures;
}

} // namespace

bool
consumer::sphereOperatorPrecompiled(std::size_t n, pcl_pbmh::LaplaceOperator& op)
{
  const Eigen::Matrix3Xd p = fibonacciSphere(n);
  auto cloud = std::make_shared<pcl::PointCloud<pcl::PointXYZ>>();
  auto normals = std::make_shared<pcl::PointCloud<pcl::Normal>>();
  for (Eigen::Index i = 0; i < p.cols(); ++i) {
    const Eigen::Vector3f q = p.col(i).cast<float>();
    cloud->push_back(pcl::PointXYZ(q.x(), q.y(), q.z()));
    normals->push_back(pcl::Normal(q.x(), q.y(), q.z()));
  }
  pcl_pbmh::PointLaplacian<pcl::PointXYZ> laplacian;
  laplacian.setInputCloud(cloud);
  laplacian.setInputNormals(normals);
  return laplacian.compute(op);
}

int
main(int argc, char** argv)
{
  // A 5 x 5 grid of spacing 1 in the plane z = 0, through a PCL cloud as a user would have it.
  const int side = 5;
  pcl::PointCloud<pcl::PointXYZ> cloud;
  for (int y = 0; y < side; ++y)
    for (int x = 0; x < side; ++x)
      cloud.push_back(pcl::PointXYZ(static_cast<float>(x), static_cast<float>(y), 0.0f));
  const int n = static_cast<int>(cloud.size());
  Eigen::Matrix3Xd points(3, n + 1);
  for (int i = 0; i < n; ++i)
    points.col(i) = cloud[i].getVector3fMap().cast<double>();
  // One extra non-finite point: it must get an empty row and appear in no row.
  points.col(n).setConstant(std::numeric_limits<double>::quiet_NaN());

  // Radius 1.2 keeps the 4-neighbourhood (distance 1) and drops the diagonals (sqrt 2).
  const pcl_pbmh::RadiusGraph graph = pcl_pbmh::buildRadiusGraph(points, 1.2, 0);
  check(graph.size() == n + 1, "graph has one row per point");
  int corners = 0, edges = 0, interior = 0;
  bool symmetric = true, distances_exact = true;
  for (int i = 0; i < n; ++i) {
    const int d = graph.degree(i);
    corners += d == 2;
    edges += d == 3;
    interior += d == 4;
    for (std::int64_t k = graph.offsets[i]; k < graph.offsets[i + 1]; ++k) {
      const int j = graph.indices[k];
      distances_exact = distances_exact && graph.squared_distances[k] == 1.0;
      bool back = false;
      for (std::int64_t l = graph.offsets[j]; l < graph.offsets[j + 1]; ++l)
        back = back || graph.indices[l] == i;
      symmetric = symmetric && back;
    }
  }
  check(corners == 4 && edges == 12 && interior == 9, "grid degrees 2 / 3 / 4");
  check(graph.edgeCount() == 2 * 2 * side * (side - 1), "80 directed edges");
  check(symmetric, "graph is symmetric");
  check(distances_exact, "squared distances are exactly 1");
  check(graph.degree(n) == 0, "non-finite point has an empty row");

  bool threw = false;
  try {
    pcl_pbmh::buildRadiusGraph(points, -1.0, 0);
  }
  catch (const std::invalid_argument&) {
    threw = true;
  }
  check(threw, "negative radius is rejected with std::invalid_argument");

  // The graph Kirchhoff Laplacian S = D - A as a LaplaceOperator: constants are in its kernel.
  pcl_pbmh::LaplaceOperator op;
  std::vector<Eigen::Triplet<double>> triplets;
  for (int i = 0; i < n; ++i) {
    triplets.emplace_back(i, i, graph.degree(i));
    for (std::int64_t k = graph.offsets[i]; k < graph.offsets[i + 1]; ++k)
      triplets.emplace_back(i, graph.indices[k], -1.0);
  }
  op.stiffness.resize(n, n);
  op.stiffness.setFromTriplets(triplets.begin(), triplets.end());
  op.mass = Eigen::VectorXd::Ones(n);
  op.parameters.type = pcl_pbmh::OperatorType::kGraphKirchhoff;
  check(op.apply(Eigen::VectorXd::Ones(n)).cwiseAbs().maxCoeff() == 0.0, "L * 1 = 0");

  // The PB-MHB operator of a unit sphere, through the library's PointXYZ instantiation and,
  // header-only, through a custom point type: same points, so the same operator.
  const std::size_t sphere_n = 800;
  pcl_pbmh::LaplaceOperator sphere, sphere_custom;
  const bool built = consumer::sphereOperatorPrecompiled(sphere_n, sphere);
  const bool built_custom = consumer::sphereOperatorCustomPointType(sphere_n, sphere_custom);
  check(built && sphere.size() == static_cast<Eigen::Index>(sphere_n),
        "PointLaplacian<PointXYZ> (precompiled) builds the sphere operator");
  check(built_custom && sphere_custom.size() == static_cast<Eigen::Index>(sphere_n),
        "PointLaplacian<custom point> (PCL_NO_PRECOMPILE) builds the sphere operator");
  if (built && built_custom && sphere.size() == sphere_custom.size()) {
    const Eigen::SparseMatrix<double>& S = sphere.stiffness;
    const double scale = S.diagonal().cwiseAbs().maxCoeff();
    const Eigen::SparseMatrix<double> St = S.transpose();
    check(sphere.symmetric && (S - St).norm() == 0.0, "sphere stiffness is exactly symmetric");
    const Eigen::VectorXd ones = Eigen::VectorXd::Ones(sphere.size());
    check((S * ones).cwiseAbs().maxCoeff() <= 1e-12 * scale * sphere.size(),
          "constants are in the kernel: S 1 = 0");
    const double area = sphere.mass.sum();
    const double four_pi = 4.0 * 3.14159265358979323846;
    std::printf("     sphere: total area %.4f (4 pi = %.4f)\n", area, four_pi);
    check(sphere.mass.minCoeff() > 0.0 && std::abs(area - four_pi) < 0.01 * four_pi,
          "masses are positive and sum to the sphere's area within 1 %");
    // z is an eigenfunction of the unit sphere's Laplacian, eigenvalue 2.
    Eigen::VectorXd z(sphere.size());
    const Eigen::Matrix3Xd p = consumer::fibonacciSphere(sphere_n);
    for (Eigen::Index r = 0; r < sphere.size(); ++r)
      z(r) = p(2, sphere.point_indices.empty() ? r : sphere.point_indices[r]);
    const double rayleigh = z.dot(S * z) / z.dot(sphere.mass.cwiseProduct(z));
    std::printf("     sphere: Rayleigh quotient of z %.4f (analytic 2)\n", rayleigh);
    check(std::abs(rayleigh - 2.0) < 0.1, "Rayleigh quotient of z is 2 within 5 %");
    const Eigen::SparseMatrix<double> dS = S - sphere_custom.stiffness;
    check(dS.norm() <= 1e-12 * S.norm() &&
              (sphere.mass - sphere_custom.mass).norm() <= 1e-12 * sphere.mass.norm(),
          "custom point type gives the same operator as PointXYZ");
  }

  // A registered pcl_pbmh point type through PCL's templated PCD I/O (links pcl_io).
  pcl::PointCloud<pcl_pbmh::PointVoronoiArea> areas;
  for (int i = 0; i < n; ++i) {
    pcl_pbmh::PointVoronoiArea p;
    p.area = 1.0 + i;
    p.sampling_radius = std::sqrt(0.5);
    p.status = static_cast<std::int32_t>(pcl_pbmh::CellStatus::kValid);
    p.multiplicity = 1;
    areas.push_back(p);
  }
  const std::string file = argc > 1 ? argv[1] : "pcl_pbmh_consumer_areas.pcd";
  pcl::PointCloud<pcl_pbmh::PointVoronoiArea> back;
  const bool io_ok = pcl::io::savePCDFileBinary(file, areas) == 0 &&
                     pcl::io::loadPCDFile(file, back) == 0 && back.size() == areas.size();
  bool same = io_ok;
  for (std::size_t i = 0; same && i < back.size(); ++i)
    same = back[i].area == areas[i].area && back[i].status == areas[i].status &&
           back[i].multiplicity == 1;
  check(same, "PointVoronoiArea round-trips through PCD exactly");
  check(std::string(pcl_pbmh::cellStatusName(pcl_pbmh::CellStatus::kOpen)) == "open",
        "cellStatusName");

  std::printf("%s\n", failures == 0 ? "pcl_pbmh consumer: all checks passed"
                                    : "pcl_pbmh consumer: FAILED");
  return failures == 0 ? 0 : 1;
}
