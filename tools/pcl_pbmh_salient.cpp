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
#include "tool_common.h"

#include <pcl_pbmh/harmonic_basis.h>
#include <pcl_pbmh/manifold_harmonics.h>
#include <pcl_pbmh/point_laplacian.h>
#include <pcl_pbmh/radius_graph.h>
#include <pcl_pbmh/salient_points.h>

#include <unistd.h>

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
constexpr double kDefaultMemoryFraction = 0.8;
constexpr double kGiB = 1024.0 * 1024.0 * 1024.0;

const std::vector<std::string> kValueOptions = {"-basis",    "-n",        "-first",   "-last",        "-radius",
                                                "-extremum", "-indices",  "-t",       "-delta",       "-t_factor",
                                                "-operator", "-threads",  "-memory_limit"};
const std::vector<std::string> kSwitches = {"-estimate_normals"};
/// Options of the on-the-fly basis computation (refused with -basis).
const std::vector<std::string> kComputeOnly = {"-n",        "-t",      "-delta",        "-t_factor",
                                               "-operator", "-threads", "-memory_limit", "-estimate_normals"};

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
  print_info("]\n  -operator NAME, -t T, -delta D, -t_factor F, -estimate_normals, -threads T, -memory_limit GB\n"
             "                      as in pcl_pbmh_harmonics (only when the basis is computed)\n\n");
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

// ---- the same as in pcl_pbmh_filter: a basis from a file (validated) or computed here ----

double
physicalMemoryBytes()
{
  const long pages = ::sysconf(_SC_PHYS_PAGES);
  const long page_size = ::sysconf(_SC_PAGESIZE);
  if (pages <= 0 || page_size <= 0)
    return 0.0;
  return static_cast<double>(pages) * static_cast<double>(page_size);
}

void
printStage(bool quiet, const char* name, double seconds)
{
  if (quiet)
    return;
  std::fprintf(stderr, "%s: %.3f s\n", name, seconds);
  std::fflush(stderr);
}

void
solverProgress(double fraction, const char* /*stage*/, void* user)
{
  static_cast<Progress*>(user)->update(fraction);
}

bool
checkOutputPath(const std::string& out, const std::vector<std::string>& inputs, std::string& error)
{
  namespace fs = std::filesystem;
  for (const auto& in : inputs)
    if (sameFile(out, in)) {
      error = out + ": output is the same file as input " + in + "; refusing to overwrite the input";
      return false;
    }
  std::error_code ec;
  if (fs::is_directory(out, ec)) {
    error = out + ": output is an existing directory";
    return false;
  }
  fs::path dir = fs::path(out).parent_path();
  if (dir.empty())
    dir = ".";
  if (!fs::is_directory(dir, ec)) {
    error = out + ": output directory " + dir.string() + " does not exist";
    return false;
  }
  if (::access(dir.c_str(), W_OK) != 0) {
    error = out + ": cannot write to directory " + dir.string() + " (" + errnoText(errno) + ")";
    return false;
  }
  return true;
}

std::vector<int>
finiteRows(const Eigen::Matrix3Xd& points)
{
  std::vector<int> rows;
  for (Eigen::Index i = 0; i < points.cols(); ++i)
    if (points.col(i).allFinite())
      rows.push_back(static_cast<int>(i));
  return rows;
}

/// Same size, one row per finite point in cloud order (the file stores no geometry: another
/// cloud with the same size and finite points is not detected).
bool
checkBasisMatchesCloud(const HarmonicBasis& basis, const std::string& basis_path, const std::string& cloud_path,
                       const Eigen::Matrix3Xd& points, std::string& error)
{
  if (basis.cloud_size != points.cols()) {
    error = basis_path + ": the basis was computed for a cloud of " + std::to_string(basis.cloud_size) +
            " points, " + cloud_path + " has " + std::to_string(points.cols());
    return false;
  }
  const std::vector<int> rows = finiteRows(points);
  if (basis.point_indices != rows) {
    error = basis_path + ": the basis rows (" + std::to_string(basis.point_indices.size()) +
            ") are not the finite points of " + cloud_path + " (" + std::to_string(rows.size()) +
            "): computed for another cloud";
    return false;
  }
  return true;
}

struct BasisChoice
{
  std::string path; ///< basis file; empty = compute
  std::int64_t n = kDefaultBases;
  OperatorType type = OperatorType::kPbmhb;
  bool explicit_t = false, relative = false, estimate_normals = false;
  double t = 0.0, delta = 0.0, t_factor = 0.5;
  std::int64_t threads = 0;
  double memory_gib = 0.0;
};

/// Parse the basis options; false with a one-line error.
bool
parseBasisChoice(int argc, char** argv, std::int64_t default_n, BasisChoice& c, std::string& error)
{
  c.n = default_n;
  if (parseString(argc, argv, "-basis", c.path) == ParseResult::kOk) {
    for (const auto& o : kComputeOnly)
      if (pcl::console::find_switch(argc, argv, o.c_str())) {
        error = "option " + o + " does not apply with -basis (the basis is read, not computed)";
        return false;
      }
    return true;
  }
  if (parseInt64(argc, argv, "-n", c.n, 1, std::numeric_limits<int>::max(), error) == ParseResult::kError)
    return false;
  std::string op_name;
  if (parseString(argc, argv, "-operator", op_name) == ParseResult::kOk) {
    if (!parseOperatorType(op_name, c.type)) {
      error = "option -operator: '" + op_name + "' is not one of pbmhb, belkin_sym, graph, kirchhoff, tutte";
      return false;
    }
    if (c.type == OperatorType::kBelkin) {
      error = "option -operator: belkin (L_P^t) is not symmetric, its eigenvectors are no orthonormal basis; "
              "use belkin_sym";
      return false;
    }
  }
  const ParseResult t_given = parseDouble(argc, argv, "-t", c.t, 1e-300, 1e300, error);
  const ParseResult delta_given =
      t_given == ParseResult::kError ? t_given : parseDouble(argc, argv, "-delta", c.delta, 1e-300, 1e300, error);
  const ParseResult factor_given =
      delta_given == ParseResult::kError ? delta_given
                                         : parseDouble(argc, argv, "-t_factor", c.t_factor, 1e-6, 1e6, error);
  if (factor_given == ParseResult::kError)
    return false;
  if (delta_given == ParseResult::kOk && t_given != ParseResult::kOk) {
    error = "option -delta needs -t (an explicit heat time)";
    return false;
  }
  if (factor_given == ParseResult::kOk && t_given == ParseResult::kOk) {
    error = "options -t and -t_factor exclude each other";
    return false;
  }
  c.explicit_t = t_given == ParseResult::kOk;
  c.relative = factor_given == ParseResult::kOk;
  c.estimate_normals = pcl::console::find_switch(argc, argv, "-estimate_normals");
  if (parseInt64(argc, argv, "-threads", c.threads, 0, 4096, error) == ParseResult::kError)
    return false;
  c.memory_gib = kDefaultMemoryFraction * physicalMemoryBytes() / kGiB;
  return parseDouble(argc, argv, "-memory_limit", c.memory_gib, 0.0, 1e9, error) != ParseResult::kError;
}

template <typename PointT, typename NormalT>
bool
computeBasisWith(const typename pcl::PointCloud<PointT>::Ptr& cloud,
                 const typename pcl::PointCloud<NormalT>::Ptr& normals, const BasisChoice& c, bool quiet,
                 HarmonicBasis& basis, std::string& error)
{
  PointLaplacian<PointT, NormalT> laplacian;
  laplacian.setInputCloud(cloud);
  if (normals)
    laplacian.setInputNormals(normals);
  laplacian.setOperatorType(c.type);
  if (c.explicit_t)
    laplacian.setHeatTime(c.t, c.delta);
  else if (c.relative)
    laplacian.setRelativeHeatTime(c.t_factor);
  laplacian.setNumberOfThreads(static_cast<unsigned int>(c.threads));
  LaplaceOperator op;
  bool ok = false;
  {
    // The library's messages would precede ours; the reason comes back in getLastError().
    ScopedVerbosity silence(pcl::console::L_ALWAYS);
    ok = laplacian.compute(op);
  }
  if (!ok) {
    error = "cannot build the operator: " + laplacian.getLastError();
    return false;
  }
  const std::array<double, 3>& s = laplacian.getStageSeconds();
  printStage(quiet, "areas (kNN, normals, cells)", s[0]);
  printStage(quiet, "parameters", s[1]);
  printStage(quiet, "assembly", s[2]);

  HarmonicsOptions options;
  options.number_of_bases = static_cast<int>(c.n);
  options.solver.memory_limit_bytes = static_cast<std::size_t>(c.memory_gib * kGiB);
  Progress progress("eigen iterations", 1.0, quiet, 1.0);
  options.solver.progress = &solverProgress;
  options.solver.progress_user = &progress;
  EigenSolverResult stats;
  {
    ScopedVerbosity silence(pcl::console::L_ALWAYS);
    ok = computeManifoldHarmonics(op, options, basis, error, &stats);
  }
  if (!ok) {
    if (error.find("GiB") != std::string::npos)
      error += " (-memory_limit to change the limit)";
    error = "cannot compute the basis: " + error;
    return false;
  }
  printStage(quiet, "eigen factorisation", stats.factorization_seconds);
  printStage(quiet, "eigen iterations", stats.iteration_seconds);
  if (basis.component_count > 1 && !quiet)
    pcl::console::print_warn("Warning: the cloud has %d disconnected components: the first %d eigenvalues are 0 "
                             "(one constant per component)\n",
                             basis.component_count, basis.component_count);
  return true;
}

/// The basis of the cloud: read from c.path and validated, or computed (input normals used).
bool
obtainBasis(const pcl::PCLPointCloud2& cloud2, const Eigen::Matrix3Xd& points, const std::string& in_path,
            const BasisChoice& c, bool quiet, HarmonicBasis& basis, std::string& error)
{
  if (!c.path.empty()) {
    pcl::console::TicToc tic;
    tic.tic();
    if (!loadHarmonicBasis(c.path, basis, error))
      return false;
    if (!checkBasisMatchesCloud(basis, c.path, in_path, points, error))
      return false;
    printStage(quiet, "load basis", tic.toc() / 1000.0);
    return true;
  }
  const std::size_t finite = finiteRows(points).size();
  if (static_cast<std::size_t>(c.n) > finite) {
    error = "option -n: " + std::to_string(c.n) + " bases asked, the cloud has only " + std::to_string(finite) +
            " finite points";
    return false;
  }
  if (hasNormals(cloud2) && !c.estimate_normals) {
    pcl::PointCloud<pcl::PointNormal>::Ptr pn(new pcl::PointCloud<pcl::PointNormal>);
    if (!toPointNormal(cloud2, *pn, error)) {
      error = in_path + ": " + error;
      return false;
    }
    return computeBasisWith<pcl::PointNormal, pcl::PointNormal>(pn, pn, c, quiet, basis, error);
  }
  pcl::PointCloud<pcl::PointXYZ>::Ptr xyz(new pcl::PointCloud<pcl::PointXYZ>);
  if (!toPointXYZ(cloud2, *xyz, error)) {
    error = in_path + ": " + error;
    return false;
  }
  return computeBasisWith<pcl::PointXYZ, pcl::Normal>(xyz, nullptr, c, quiet, basis, error);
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
  const CommonOptions common = parseCommonOptions(argc, argv);
  if (common.help) {
    printHelp(argv[0]);
    return 0;
  }
  std::string error;
  if (!checkOptions(argc, argv, kValueOptions, kSwitches, error))
    return fail(error);
  const std::vector<std::string> pos = positionalArguments(argc, argv, kValueOptions);
  if (pos.size() != 2)
    return fail("expected IN.pcd OUT.pcd, got " + std::to_string(pos.size()) + " file argument(s) (see -h)");
  const std::string in_path = pos[0], out_path = pos[1];
  if (!hasPcdExtension(out_path))
    return fail(out_path + ": the output must be a .pcd file");

  std::int64_t first = 1, last = -1;
  if (parseInt64(argc, argv, "-first", first, 1, std::numeric_limits<int>::max() - 1, error) == ParseResult::kError ||
      parseInt64(argc, argv, "-last", last, 2, std::numeric_limits<int>::max() - 1, error) == ParseResult::kError)
    return fail(error);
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
  if (!loadCloud(in_path, cloud2, error))
    return fail(error);
  Eigen::Matrix3Xd points;
  if (!toMatrix3Xd(cloud2, points, error))
    return fail(in_path + ": " + error);
  if (finiteRows(points).empty())
    return fail(in_path + ": the cloud has no finite point");
  timer.stop();

  HarmonicBasis basis;
  if (!obtainBasis(cloud2, points, in_path, bc, common.quiet, basis, error))
    return fail(error);
  const std::int64_t n = basis.size();
  if (last < 0)
    last = std::min<std::int64_t>(kDefaultLast, n - 1);
  if (last >= n || last <= first)
    return fail("-first " + std::to_string(first) + " and -last " + std::to_string(last) + " need " +
                "1 <= FIRST < LAST < " + std::to_string(n) + " (the number of bases)");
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
  if (!saveCloudAtomic(out_path, selected, common.ascii, inputs, error))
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
