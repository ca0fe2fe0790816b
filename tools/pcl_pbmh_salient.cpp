/*
 * pcl_pbmh_salient: salient feature points from adjacent manifold harmonics (paper section 5.5).
 *
 *   pcl_pbmh_salient IN.pcd OUT.pcd [-basis FILE | -n N] [-first I] [-last J] [-radius R]
 *                    [-extremum max|both] [-indices FILE]
 *
 * A point is salient for the pair (H^i, H^{i+1}) when it is a strict local extremum of both over
 * its neighbours within R (salient_points.h); the result is the union over i = I .. J-1. Writes
 * the selected points with all their input fields, in cloud order, and prints their count and
 * cloud indices (or writes them to -indices FILE, one per line).
 */
#include "basis_source.h"
#include "tool_common.h"

#include <pcl_pbmh/harmonic_basis.h>
#include <pcl_pbmh/manifold_harmonics.h>
#include <pcl_pbmh/point_laplacian.h>
#include <pcl_pbmh/radius_graph.h>
#include <pcl_pbmh/salient_points.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <limits>
#include <string>
#include <vector>

using namespace pcl_pbmh;
using namespace pcl_pbmh::tools;

namespace {

using pcl::console::print_info;
using pcl::console::print_value;

constexpr std::int64_t kDefaultLast = 10;
constexpr std::int64_t kDefaultBases = kDefaultLast + 1;

/// The tool's own value options, then those of the basis source (basis_source.h).
const std::vector<std::string> kValueOptions = withBasisValueOptions({"-first", "-last", "-radius", "-extremum", "-indices"});
const std::vector<std::string> kSwitches = basisSwitches();

void
printHelp(const char* prog)
{
  print_info("Salient feature points of a point cloud from pairs of adjacent harmonics (paper 5.5).\n\n");
  print_info("Usage: %s IN.pcd OUT.pcd [-basis FILE | -n N] [options]\n\n", prog);
  print_info("A point is salient for (H^i, H^i+1) when it is a strict local extremum of both over its\n"
             "neighbours within R; the result is the union over i = FIRST .. LAST-1. OUT.pcd holds the\n"
             "selected points with all their fields, in cloud order; their count and cloud indices are\n"
             "printed.\n\n");
  print_info("Basis (default in brackets):\n");
  print_info("  -basis FILE         a basis saved by pcl_pbmh_harmonics -basis for this cloud  [computed]\n");
  print_info("  -n N                number of bases to compute  [");
  print_value("LAST + 1 (%lld)", static_cast<long long>(kDefaultBases));
  print_info("]\n  -operator NAME, -t T, -delta D, -t_factor F, -local_t, -estimate_normals, -threads T,\n"
             "  -memory_limit GB    as in pcl_pbmh_harmonics (only when the basis is computed)\n\n");
  print_info("Selection:\n");
  print_info("  -first I            first basis index, >= 1 (H^0 is constant)  [");
  print_value("1");
  print_info("]\n  -last J            last basis index, FIRST < J < n  [");
  print_value("min(%lld, n - 1)", static_cast<long long>(kDefaultLast));
  print_info("]\n  -radius R           neighbourhood radius, input units, > 0  [");
  print_value("the operator's delta");
  print_info("]\n  -extremum E         max (the paper: local maxima only, depends on eigenvector signs) |\n"
             "                      both (maxima or minima, sign independent)  [");
  print_value("both");
  print_info("]\n  -indices FILE       write the cloud indices, one per line, instead of printing them\n");
  print_info("  -ascii              write ASCII PCD  [binary compressed]\n");
  print_info("  -quiet              print errors only\n");
  print_info("  -h, --help          this help\n");
}

// ---- salient-specific ----

/// The rows `indices` of a cloud, all fields kept (an unorganized cloud of indices.size() points).
pcl::PCLPointCloud2
selectRows(const pcl::PCLPointCloud2& cloud, const std::vector<int>& indices)
{
  pcl::PCLPointCloud2 out;
  out.header = cloud.header;
  out.fields = cloud.fields;
  out.is_bigendian = cloud.is_bigendian;
  out.point_step = cloud.point_step;
  out.width = static_cast<std::uint32_t>(indices.size());
  out.height = 1;
  out.row_step = out.point_step * out.width;
  out.is_dense = true; // salient points are basis rows: finite points
  out.data.resize(static_cast<std::size_t>(out.row_step));
  for (std::size_t k = 0; k < indices.size(); ++k)
    std::memcpy(out.data.data() + k * cloud.point_step,
                cloud.data.data() + static_cast<std::size_t>(indices[k]) * cloud.point_step, cloud.point_step);
  return out;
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

  std::int64_t first = 1, last = -1;
  const ParseResult first_given = parseInt64(argc, argv, "-first", first, 1, std::numeric_limits<int>::max() - 1, error);
  if (first_given == ParseResult::kError)
    return fail(error);
  const ParseResult last_given = parseInt64(argc, argv, "-last", last, 2, std::numeric_limits<int>::max() - 1, error);
  if (last_given == ParseResult::kError)
    return fail(error);
  // "-first 9 and -last 9 (the default) need ...": a message names what the user chose
  const auto rangeText = [&](std::int64_t last_used) {
    return "-first " + std::to_string(first) + (first_given == ParseResult::kOk ? "" : " (the default)") +
           " and -last " + std::to_string(last_used) + (last_given == ParseResult::kOk ? "" : " (the default)");
  };
  if (last >= 0 && last <= first)
    return fail("option -last: " + std::to_string(last) + " must be larger than -first " + std::to_string(first));
  BasisChoice bc;
  if (!parseBasisChoice(argc, argv, std::max<std::int64_t>(kDefaultBases, last + 1), bc, error))
    return fail(error);
  double radius = 0.0;
  if (parseDouble(argc, argv, "-radius", radius, 1e-300, 1e300, error) == ParseResult::kError)
    return fail(error);
  std::string extremum = "both", indices_path;
  parseString(argc, argv, "-extremum", extremum);
  SalientExtremum kind;
  if (extremum == "max")
    kind = SalientExtremum::kMaxima;
  else if (extremum == "both")
    kind = SalientExtremum::kExtrema;
  else
    return fail("option -extremum: '" + extremum + "' is not one of max, both");
  parseString(argc, argv, "-indices", indices_path);

  // A computed basis has exactly -n functions: an index range beyond it fails now, not after the
  // solve (a basis read with -basis is checked once it is read, below).
  if (bc.path.empty()) {
    const std::int64_t last_used = last >= 0 ? last : std::min<std::int64_t>(kDefaultLast, bc.n - 1);
    if (last_used >= bc.n || last_used <= first)
      return fail(rangeText(last_used) + " need 1 <= FIRST < LAST < " + std::to_string(bc.n) +
                  " (the number of bases, -n)");
  }

  std::vector<std::string> inputs = {in_path};
  if (!bc.path.empty())
    inputs.push_back(bc.path);
  if (!checkOutputPath(out_path, inputs, error))
    return fail(error);
  if (!indices_path.empty()) {
    if (sameFile(indices_path, out_path))
      return fail(indices_path + ": given as two different outputs");
    if (!checkOutputPath(indices_path, inputs, error))
      return fail(error);
  }

  StageTimer timer(common.quiet);
  timer.start("load");
  pcl::PCLPointCloud2 cloud2;
  SensorPose pose; // the input's VIEWPOINT, written again with the output
  Eigen::Matrix3Xd points;
  if (!loadCloudPoints(in_path, cloud2, points, error, &pose))
    return fail(error);
  timer.stop();

  HarmonicBasis basis;
  if (!obtainBasis(cloud2, points, in_path, bc, common.quiet, basis, error))
    return fail(error);
  const std::int64_t n = basis.size();
  if (last < 0)
    last = std::min<std::int64_t>(kDefaultLast, n - 1);
  if (last >= n || last <= first)
    return fail(rangeText(last) + " need 1 <= FIRST < LAST < " + std::to_string(n) + " (the number of bases)");
  if (radius == 0.0)
    radius = basis.parameters.delta;
  if (!(radius > 0.0) || !std::isfinite(radius))
    return fail("the basis records no neighbourhood radius; give -radius");

  timer.start("salient points");
  const Eigen::Index R = static_cast<Eigen::Index>(basis.point_indices.size());
  Eigen::Matrix3Xd rows(3, R);
  for (Eigen::Index r = 0; r < R; ++r)
    rows.col(r) = points.col(basis.point_indices[r]);
  std::vector<int> salient;
  double mean_degree = 0.0;
  try {
    const RadiusGraph graph = buildRadiusGraph(rows, radius);
    mean_degree = static_cast<double>(graph.edgeCount()) / static_cast<double>(std::max<Eigen::Index>(R, 1));
    salient = salientPoints(basis, graph, static_cast<int>(first), static_cast<int>(last), kind);
  }
  catch (const std::bad_alloc&) {
    return fail("out of memory building the neighbourhood graph (is -radius " + std::to_string(radius) +
                " much larger than the sampling spacing?)");
  }
  catch (const std::exception& e) {
    return fail(std::string("cannot build the neighbourhood graph: ") + e.what());
  }

  timer.start("save");
  const pcl::PCLPointCloud2 selected = selectRows(cloud2, salient);
  if (!saveCloudAtomic(out_path, selected, common.ascii, inputs, error, pose))
    return fail(error);
  if (!indices_path.empty() && !writeFileAtomic(
                                   indices_path,
                                   [&salient](std::ostream& os) {
                                     for (int i : salient)
                                       os << i << '\n';
                                     return static_cast<bool>(os);
                                   },
                                   inputs, error))
    return fail(error);
  timer.stop();

  if (!common.quiet) {
    print_info("pairs (H^i, H^i+1) for i = %lld .. %lld, %s, radius ", static_cast<long long>(first),
               static_cast<long long>(last - 1), kind == SalientExtremum::kMaxima ? "maxima" : "maxima or minima");
    print_value("%.6g", radius);
    print_info(" (%.1f neighbours per point)\n", mean_degree);
    print_info("salient points ");
    print_value("%zu\n", salient.size());
    if (indices_path.empty() && !salient.empty()) {
      print_info("indices");
      for (int i : salient)
        print_value(" %d", i);
      print_info("\n");
    }
  }
  return 0;
}
