/*
 * pcl_pbmh_filter: spectral filtering of a point cloud's geometry (paper section 5.4).
 *
 *   pcl_pbmh_filter IN.pcd OUT.pcd [-basis FILE | -n N] [-filter lowpass|smooth|enhance] [-keep K]
 *                   [-cutoff LAMBDA] [-band FIRST,LAST] [-boost B]
 *
 * x, y, z are transformed with the Point-Based Manifold Harmonic Transform (C = H^T M X), the
 * coefficients multiplied by a transfer function, and transformed back; every other field is
 * kept as it is (normals are not recomputed). The basis is read from a file written by
 * pcl_pbmh_harmonics -basis (validated against the cloud) or computed here.
 */
#include "tool_common.h"

#include <pcl_pbmh/harmonic_basis.h>
#include <pcl_pbmh/manifold_harmonics.h>
#include <pcl_pbmh/point_laplacian.h>
#include <pcl_pbmh/spectral_transform.h>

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

constexpr std::int64_t kDefaultBases = 100;
constexpr double kDefaultBoost = 1.0;
constexpr int kDefaultRamp = 2;
constexpr double kDefaultMemoryFraction = 0.8;
constexpr double kGiB = 1024.0 * 1024.0 * 1024.0;

const std::vector<std::string> kValueOptions = {"-basis",  "-n",        "-filter",   "-keep",    "-cutoff",
                                                "-band",   "-boost",    "-ramp",     "-t",       "-delta",
                                                "-t_factor", "-operator", "-threads", "-memory_limit"};
const std::vector<std::string> kSwitches = {"-estimate_normals"};
/// Options of the on-the-fly basis computation (refused with -basis).
const std::vector<std::string> kComputeOnly = {"-n",        "-t",      "-delta",        "-t_factor",
                                               "-operator", "-threads", "-memory_limit", "-estimate_normals"};

void
printHelp(const char* prog)
{
  print_info("Spectral filtering of a point cloud's x, y, z with its manifold harmonics (paper 5.4).\n\n");
  print_info("Usage: %s IN.pcd OUT.pcd [-basis FILE | -n N] [options]\n\n", prog);
  print_info("Writes the cloud with filtered x, y, z; every other field is kept unchanged (normals are\n"
             "not recomputed). Non-finite points stay as they are. Eigenvalues are the basis' reported\n"
             "estimate, in 1 / squared input units.\n\n");
  print_info("Basis (default in brackets):\n");
  print_info("  -basis FILE         a basis saved by pcl_pbmh_harmonics -basis for this cloud  [computed]\n");
  print_info("  -n N                number of bases to compute  [");
  print_value("%lld", static_cast<long long>(kDefaultBases));
  print_info("]\n  -operator NAME, -t T, -delta D, -t_factor F, -estimate_normals, -threads T, -memory_limit GB\n"
             "                      as in pcl_pbmh_harmonics (only when the basis is computed)\n\n");
  print_info("Filter:\n");
  print_info("  -filter F           lowpass: keep the first K bases, drop the rest;\n"
             "                      smooth: gain exp(-(lambda / LAMBDA)^2), nothing above the basis;\n"
             "                      enhance: gain 1 + B on the bases FIRST..LAST (raised-cosine ramps of\n"
             "                      -ramp bases), 1 elsewhere, detail above the basis kept  [");
  print_value("lowpass");
  print_info("]\n  -keep K             lowpass: bases kept, 1..n  [");
  print_value("n, all");
  print_info("]\n  -cutoff LAMBDA      smooth: cutoff eigenvalue, > 0  [");
  print_value("the eigenvalue of basis n/2");
  print_info("]\n  -band FIRST,LAST    enhance: basis index range, 0 <= FIRST <= LAST < n  [");
  print_value("n/4,n-1");
  print_info("]\n  -boost B            enhance: extra gain, > -1  [");
  print_value("%g", kDefaultBoost);
  print_info("]\n  -ramp R             enhance: ramp width in bases, >= 0  [");
  print_value("%d", kDefaultRamp);
  print_info("]\n  -ascii              write ASCII PCD  [binary compressed]\n");
  print_info("  -quiet              print errors only\n");
  print_info("  -h, --help          this help\n");
}

// ---- shared with pcl_pbmh_salient: a basis from a file (validated) or computed here ----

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

// ---- filter-specific ----

/// Parse "FIRST,LAST" (two decimal integers).
bool
parseBand(const std::string& text, std::int64_t& first, std::int64_t& last, std::string& error)
{
  const std::size_t comma = text.find(',');
  auto parse = [](const std::string& s, std::int64_t& v) {
    if (s.empty() || s.size() > 10 || s.find_first_not_of("0123456789") != std::string::npos)
      return false;
    v = std::stoll(s);
    return true;
  };
  if (comma == std::string::npos || !parse(text.substr(0, comma), first) || !parse(text.substr(comma + 1), last)) {
    error = "option -band: '" + text + "' is not FIRST,LAST (two basis indices, e.g. 10,40)";
    return false;
  }
  return true;
}

/// Overwrite x, y or z of every finite row in place, in the field's own type (float or double),
/// so the field keeps its position and type in the PCD.
void
setCoordinate(pcl::PCLPointCloud2& cloud, int field, const std::vector<int>& rows, const Eigen::VectorXd& values)
{
  const pcl::PCLPointField& f = cloud.fields[field];
  for (std::size_t r = 0; r < rows.size(); ++r) {
    std::uint8_t* p = cloud.data.data() + static_cast<std::size_t>(rows[r]) * cloud.point_step + f.offset;
    const double v = values(static_cast<Eigen::Index>(r));
    if (f.datatype == pcl::PCLPointField::FLOAT32) {
      const float x = static_cast<float>(v);
      std::memcpy(p, &x, 4);
    }
    else
      std::memcpy(p, &v, 8);
  }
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

  BasisChoice bc;
  if (!parseBasisChoice(argc, argv, kDefaultBases, bc, error))
    return fail(error);
  std::string filter = "lowpass";
  parseString(argc, argv, "-filter", filter);
  if (filter != "lowpass" && filter != "smooth" && filter != "enhance")
    return fail("option -filter: '" + filter + "' is not one of lowpass, smooth, enhance");
  // Options of the other filters are errors, not silently ignored.
  const std::vector<std::pair<std::string, std::string>> owner = {
      {"-keep", "lowpass"}, {"-cutoff", "smooth"}, {"-band", "enhance"}, {"-boost", "enhance"}, {"-ramp", "enhance"}};
  for (const auto& o : owner)
    if (pcl::console::find_switch(argc, argv, o.first.c_str()) && o.second != filter)
      return fail("option " + o.first + " applies to -filter " + o.second + ", not " + filter);
  std::int64_t keep = -1, ramp = kDefaultRamp, first = -1, last = -1;
  double cutoff = -1.0, boost = kDefaultBoost;
  if (parseInt64(argc, argv, "-keep", keep, 1, std::numeric_limits<int>::max(), error) == ParseResult::kError ||
      parseDouble(argc, argv, "-cutoff", cutoff, 1e-300, 1e300, error) == ParseResult::kError ||
      parseDouble(argc, argv, "-boost", boost, -1.0 + 1e-12, 1e6, error) == ParseResult::kError ||
      parseInt64(argc, argv, "-ramp", ramp, 0, 1000000, error) == ParseResult::kError)
    return fail(error);
  std::string band;
  if (parseString(argc, argv, "-band", band) == ParseResult::kOk && !parseBand(band, first, last, error))
    return fail(error);

  std::vector<std::string> inputs = {in_path};
  if (!bc.path.empty())
    inputs.push_back(bc.path);
  if (!checkOutputPath(out_path, inputs, error))
    return fail(error);

  StageTimer timer(common.quiet);
  timer.start("load");
  pcl::PCLPointCloud2 cloud2;
  if (!loadCloud(in_path, cloud2, error))
    return fail(error);
  Eigen::Matrix3Xd points;
  if (!toMatrix3Xd(cloud2, points, error))
    return fail(in_path + ": " + error);
  int xyz_field[3];
  const char* names[3] = {"x", "y", "z"};
  for (int a = 0; a < 3; ++a) {
    xyz_field[a] = fieldIndex(cloud2, names[a]);
    const auto dt = cloud2.fields[xyz_field[a]].datatype;
    if (dt != pcl::PCLPointField::FLOAT32 && dt != pcl::PCLPointField::FLOAT64)
      return fail(in_path + ": field " + names[a] + " is not float or double; it cannot hold filtered coordinates");
  }
  if (finiteRows(points).empty())
    return fail(in_path + ": the cloud has no finite point");
  timer.stop();

  HarmonicBasis basis;
  if (!obtainBasis(cloud2, points, in_path, bc, common.quiet, basis, error))
    return fail(error);
  const std::int64_t n = basis.size();

  // Parameters that depend on the basis size, checked now that it is known.
  TransferFunction gain;
  double residual_gain = 0.0;
  std::string summary;
  char buf[256];
  if (filter == "lowpass") {
    if (keep < 0)
      keep = n;
    if (keep > n)
      return fail("option -keep: " + std::to_string(keep) + " bases asked, the basis has " + std::to_string(n));
    gain = sharpLowPass(static_cast<int>(keep));
    std::snprintf(buf, sizeof(buf), "lowpass: first %lld of %lld bases kept", static_cast<long long>(keep),
                  static_cast<long long>(n));
  }
  else if (filter == "smooth") {
    const Eigen::VectorXd& ev = basis.reportedEigenvalues();
    if (cutoff < 0.0) {
      cutoff = ev(n / 2);
      if (!(cutoff > 0.0) || !std::isfinite(cutoff))
        return fail("the eigenvalue of basis " + std::to_string(n / 2) + " is not positive; give -cutoff");
    }
    gain = smoothLowPass(cutoff);
    std::snprintf(buf, sizeof(buf), "smooth: gain exp(-(lambda / %.6g)^2) over %lld bases", cutoff,
                  static_cast<long long>(n));
  }
  else {
    if (first < 0) {
      first = n / 4;
      last = n - 1;
    }
    if (first > last || last >= n)
      return fail("option -band: " + std::to_string(first) + "," + std::to_string(last) +
                  " must satisfy FIRST <= LAST < " + std::to_string(n) + " (the number of bases)");
    gain = bandEnhancement(static_cast<int>(first), static_cast<int>(last), boost, static_cast<int>(ramp));
    residual_gain = 1.0;
    std::snprintf(buf, sizeof(buf), "enhance: gain 1 + %g on bases %lld..%lld (ramp %lld) of %lld", boost,
                  static_cast<long long>(first), static_cast<long long>(last), static_cast<long long>(ramp),
                  static_cast<long long>(n));
  }
  summary = buf;

  timer.start("filter");
  const Eigen::Index R = static_cast<Eigen::Index>(basis.point_indices.size());
  Eigen::MatrixXd xyz(R, 3);
  for (Eigen::Index r = 0; r < R; ++r)
    xyz.row(r) = points.col(basis.point_indices[r]).transpose();
  const Eigen::MatrixXd filtered = spectralFilter(basis, xyz, gain, residual_gain);
  if (filtered.rows() != R || filtered.cols() != 3 || !filtered.allFinite())
    return fail("the filter produced non-finite coordinates");
  const Eigen::VectorXd moved = (filtered - xyz).rowwise().norm();

  timer.start("save");
  for (int a = 0; a < 3; ++a)
    setCoordinate(cloud2, xyz_field[a], basis.point_indices, filtered.col(a));
  if (!saveCloudAtomic(out_path, cloud2, common.ascii, inputs, error))
    return fail(error);
  timer.stop();

  if (!common.quiet) {
    print_info("points ");
    print_value("%llu", static_cast<unsigned long long>(pointCount(cloud2)));
    print_info(" (filtered ");
    print_value("%lld", static_cast<long long>(R));
    print_info(")  basis %s, operator %s\n", bc.path.empty() ? "computed" : bc.path.c_str(),
               operatorTypeName(basis.parameters.type));
    print_info("%s\n", summary.c_str());
    print_info("displacement: mean ");
    print_value("%.6g", moved.mean());
    print_info("  max ");
    print_value("%.6g", moved.maxCoeff());
    print_info("  (sampling spacing h ");
    print_value("%.6g", basis.parameters.spacing);
    print_info(")\n");
    if (hasNormals(cloud2))
      print_info("normals kept from the input (not recomputed for the filtered positions)\n");
  }
  return 0;
}
