/*
 * pcl_pbmh_voronoi_area: tangent-plane Voronoi cell areas (the PB-MHB mass) of a PCD cloud.
 *
 *   pcl_pbmh_voronoi_area IN.pcd OUT.pcd [options]
 *
 * Keeps every input field and appends: normal_x normal_y normal_z curvature (F4, only when the
 * normals were estimated here), area and sampling_radius (F8), status and multiplicity (I4),
 * as in pcl_pbmh::PointVoronoiArea. Prints the status counts and the total area.
 */
#include "tool_common.h"

#include <pcl_pbmh/point_types.h>
#include <pcl_pbmh/voronoi_area.h>

#include <cstdint>
#include <string>
#include <vector>

using namespace pcl_pbmh;
using namespace pcl_pbmh::tools;

namespace {

const std::vector<std::string> kValueOptions = {"-k", "-max_k", "-radius", "-policy", "-projection",
                                                "-threads", "-duplicate_tol", "-slim"};
const std::vector<std::string> kSwitches = {"-estimate_normals"};

struct Options
{
  std::int64_t k = 16;
  std::int64_t max_k = 256;
  double radius = 0.0;
  std::string policy = "close_at_site";
  std::string projection = "distance_preserving";
  std::int64_t threads = 0;
  double duplicate_tol = 1e-6;
  double slim = 1e-3;
  bool estimate_normals = false;
};

void
printHelp(const char* prog)
{
  using pcl::console::print_info;
  using pcl::console::print_value;
  const Options d;
  print_info("Tangent-plane Voronoi cell area of every point (the mass of the PB-MHB operator).\n\n");
  print_info("Usage: %s IN.pcd OUT.pcd [options]\n\n", prog);
  print_info("Keeps the input fields and appends normal_x normal_y normal_z curvature (only if the\n"
             "normals were estimated), area, sampling_radius (double), status, multiplicity (int).\n"
             "status: 0 valid, 1 open (boundary), 2 slim, 3 uncertified, 4 isolated, 5 non-finite.\n\n");
  print_info("Options (default in brackets):\n");
  print_info("  -k K               start neighbourhood (points, itself included), >= 3  [");
  print_value("%lld", static_cast<long long>(d.k));
  print_info("]\n  -max_k M           largest neighbourhood certification may grow to  [");
  print_value("%lld", static_cast<long long>(d.max_k));
  print_info("]\n  -radius R          start with a ball of radius R instead of k neighbours (not with -k)  [");
  print_value("off");
  print_info("]\n  -policy P          area of invalid cells: mean_of_valid (the paper), clip_to_disc,\n"
             "                     close_at_site  [");
  print_value("%s", d.policy.c_str());
  print_info("]\n  -projection J      neighbour placement in the tangent plane: orthogonal (the paper),\n"
             "                     distance_preserving  [");
  print_value("%s", d.projection.c_str());
  print_info("]\n  -estimate_normals  ignore normals in the input and estimate them (PCA of the kNN)\n"
             "                     [input normals are used when present]\n");
  print_info("  -duplicate_tol T   duplicate distance relative to the median k-th neighbour distance,\n"
             "                     0..%g (larger merges neighbouring samples, not duplicates)  [",
             kMaxDuplicateTolerance);
  print_value("%g", d.duplicate_tol);
  print_info("]\n  -slim S            closed cells with area < S * pi * r_max^2 are slim  [");
  print_value("%g", d.slim);
  print_info("]\n  -threads T         OpenMP threads, 0 = all cores (results do not depend on it)  [");
  print_value("0");
  print_info("]\n  -ascii             write ASCII PCD  [binary compressed]\n");
  print_info("  -quiet             print errors only\n");
  print_info("  -h, --help         this help\n");
}

bool
parsePolicy(const std::string& s, InvalidCellPolicy& p)
{
  for (auto c : {InvalidCellPolicy::kMeanOfValid, InvalidCellPolicy::kClipToDisc,
                 InvalidCellPolicy::kCloseAtSite})
    if (s == invalidCellPolicyName(c)) {
      p = c;
      return true;
    }
  return false;
}

} // namespace

int
main(int argc, char** argv)
{
  CommonOptions common;
  std::string in_path, out_path;
  int exit_code = 0;
  if (!startInOutTool(argc, argv, kValueOptions, kSwitches, &printHelp, common, in_path, out_path, exit_code))
    return exit_code;
  std::string error;

  Options o;
  o.estimate_normals = pcl::console::find_switch(argc, argv, "-estimate_normals");
  if (parseInt64(argc, argv, "-k", o.k, 3, 100000, error) == ParseResult::kError ||
      parseInt64(argc, argv, "-max_k", o.max_k, 3, 1000000, error) == ParseResult::kError ||
      parseDouble(argc, argv, "-radius", o.radius, 0.0, 1e300, error) == ParseResult::kError ||
      parseInt64(argc, argv, "-threads", o.threads, 0, 4096, error) == ParseResult::kError ||
      parseDouble(argc, argv, "-duplicate_tol", o.duplicate_tol, 0.0, kMaxDuplicateTolerance, error) ==
          ParseResult::kError ||
      parseDouble(argc, argv, "-slim", o.slim, 0.0, 0.999999, error) == ParseResult::kError)
    return fail(error);
  parseString(argc, argv, "-policy", o.policy);
  InvalidCellPolicy policy;
  if (!parsePolicy(o.policy, policy))
    return fail("option -policy: '" + o.policy +
                "' is not one of mean_of_valid, clip_to_disc, close_at_site");
  parseString(argc, argv, "-projection", o.projection);
  TangentProjection projection;
  if (o.projection == "orthogonal")
    projection = TangentProjection::kOrthogonal;
  else if (o.projection == "distance_preserving")
    projection = TangentProjection::kDistancePreserving;
  else
    return fail("option -projection: '" + o.projection +
                "' is not one of orthogonal, distance_preserving");
  if (o.radius > 0.0 && pcl::console::find_argument(argc, argv, "-k") >= 0)
    return fail("options -k and -radius exclude each other (-radius starts from a ball instead of k "
                "neighbours)");
  if (o.radius == 0.0 && o.max_k < o.k)
    return fail("option -k: " + std::to_string(o.k) + " is more than -max_k " + std::to_string(o.max_k) +
                " (the largest neighbourhood; raise -max_k too)");

  StageTimer timer(common.quiet);
  timer.start("load");
  pcl::PCLPointCloud2 cloud2;
  SensorPose pose; // the input's VIEWPOINT, written again with the output
  Eigen::Matrix3Xd points;
  if (!loadCloudPoints(in_path, cloud2, points, error, &pose))
    return fail(error);
  // Areas and normals do not depend on where the cloud is: computed relative to floatOrigin(), so
  // that double coordinates far from the origin keep their precision in PCL's float point types.
  const Eigen::Vector3d origin = floatOrigin(points);
  pcl::PointCloud<pcl::PointXYZ>::Ptr xyz(new pcl::PointCloud<pcl::PointXYZ>);
  if (!toPointXYZ(points, cloud2.width, cloud2.height, *xyz, error, origin))
    return fail(in_path + ": " + error);
  const bool use_input_normals = hasNormals(cloud2) && !o.estimate_normals;
  pcl::PointCloud<pcl::PointNormal>::Ptr normals;
  if (use_input_normals) {
    normals.reset(new pcl::PointCloud<pcl::PointNormal>);
    if (!toPointNormal(cloud2, points, *normals, error, origin))
      return fail(in_path + ": " + error);
  }

  timer.start("areas");
  VoronoiAreaEstimation<pcl::PointXYZ, pcl::PointNormal> est;
  est.setInputCloud(xyz);
  if (normals)
    est.setInputNormals(normals);
  if (o.radius > 0.0)
    est.setRadiusSearch(o.radius);
  else
    est.setKSearch(static_cast<int>(o.k));
  est.setMaxNeighbours(static_cast<int>(o.max_k));
  est.setInvalidCellPolicy(policy);
  est.setTangentProjection(projection);
  est.setDuplicateTolerance(o.duplicate_tol);
  est.setSlimThreshold(o.slim);
  est.setNumberOfThreads(static_cast<unsigned>(o.threads));
  // Estimated normals face the sensor of the file's VIEWPOINT (the origin when it has none), as
  // PCL's NormalEstimation does with useSensorOriginAsViewPoint().
  const Eigen::Vector3d viewpoint = pose.origin.head<3>().cast<double>() - origin; // in the frame of xyz
  est.setViewPoint(static_cast<float>(viewpoint.x()), static_cast<float>(viewpoint.y()),
                   static_cast<float>(viewpoint.z()));
  pcl::PointCloud<PointVoronoiArea> areas;
  {
    StageProgress display(common.quiet); // kNN, normals and cells, from inside the loops
    if (!common.quiet) {
      display.report("areas", 0.0); // the stage's clock starts here (the kd-tree is built first)
      est.setProgressCallback([&display](double fraction) { display.report("areas", fraction); });
    }
    ScopedVerbosity keep_errors(pcl::console::L_ERROR);
    est.compute(areas);
  }
  if (areas.size() != xyz->size())
    return fail(in_path + ": the areas could not be computed (see the message above)");
  // The library's warning is silenced with its other messages (ScopedVerbosity above): ours.
  if (!common.quiet && est.getMedianSurfaceVariation() > kCurvedNeighbourhoodVariation)
    pcl::console::print_warn("Warning: the neighbourhoods of the estimated normals are far from flat (median surface "
                             "variation %.3g, above %.2g): -k or -radius is large for the surface's curvature, or "
                             "the points are no surface; normals and areas are unreliable\n",
                             est.getMedianSurfaceVariation(), kCurvedNeighbourhoodVariation);

  timer.start("save");
  const std::size_t n = areas.size();
  if (est.normalsWereEstimated() && !use_input_normals) {
    const auto& nc = *est.getNormals();
    Eigen::MatrixXd nv(n, 4);
    for (std::size_t i = 0; i < n; ++i) {
      nv(i, 0) = nc[i].normal_x;
      nv(i, 1) = nc[i].normal_y;
      nv(i, 2) = nc[i].normal_z;
      nv(i, 3) = nc[i].curvature;
    }
    if (!appendFields(cloud2, {"normal_x", "normal_y", "normal_z", "curvature"}, nv,
                      pcl::PCLPointField::FLOAT32, error))
      return fail(error);
  }
  // Input normals that were zero or non-finite were re-estimated (VoronoiAreaEstimation): their
  // fields get the normals that were used, so the output's normals are those of its areas.
  const std::size_t recomputed = use_input_normals ? est.getRecomputedNormalCount() : 0;
  if (recomputed > 0) {
    const auto& used = *est.getNormals();
    const char* names[3] = {"normal_x", "normal_y", "normal_z"};
    for (std::size_t i = 0; i < n; ++i) {
      if (isUsableNormal((*normals)[i]))
        continue; // used as given
      const float value[3] = {used[i].normal_x, used[i].normal_y, used[i].normal_z};
      for (int k = 0; k < 3; ++k) {
        const pcl::PCLPointField& field = cloud2.fields[fieldIndex(cloud2, names[k])];
        std::uint8_t* p = &cloud2.data[i * cloud2.point_step + field.offset];
        if (!tools::detail::storeAs(field.datatype, value[k], p))
          return fail(in_path + ": cannot store the re-estimated normals in its " + tools::detail::datatypeName(field.datatype) +
                      " field " + names[k]);
      }
    }
  }
  Eigen::MatrixXd av(n, 2), iv(n, 2); // doubles hold the int32 codes and counts exactly
  for (std::size_t i = 0; i < n; ++i) {
    av(i, 0) = areas[i].area;
    av(i, 1) = areas[i].sampling_radius;
    iv(i, 0) = areas[i].status;
    iv(i, 1) = areas[i].multiplicity;
  }
  if (!appendFields(cloud2, {"area", "sampling_radius"}, av, pcl::PCLPointField::FLOAT64, error) ||
      !appendFields(cloud2, {"status", "multiplicity"}, iv, pcl::PCLPointField::INT32, error))
    return fail(error);
  cloud2.is_dense = cloud2.is_dense && areas.is_dense;
  if (!saveCloudAtomic(out_path, cloud2, common.ascii, in_path, error, pose))
    return fail(error);
  timer.stop();

  if (!common.quiet) {
    const auto& c = est.getStatusCounts();
    const std::string normals_from =
        !use_input_normals ? "estimated"
        : recomputed == 0  ? "from input"
                           : "from input, " + std::to_string(recomputed) +
                                " re-estimated (zero or non-finite in the input)";
    pcl::console::print_info("points %zu  policy %s  normals %s\n", n, invalidCellPolicyName(policy),
                             normals_from.c_str());
    for (int s = 0; s < kCellStatusCount; ++s) {
      pcl::console::print_info("  %-12s ", cellStatusName(static_cast<CellStatus>(s)));
      pcl::console::print_value("%zu\n", c[s]);
    }
    pcl::console::print_info("total area ");
    pcl::console::print_value("%.10g\n", est.getTotalArea());
    if (est.getDuplicateCount() > 0)
      pcl::console::print_info("points with duplicates %zu\n", est.getDuplicateCount());
  }
  return 0;
}
