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
#include "basis_source.h"
#include "tool_common.h"

#include <pcl_pbmh/harmonic_basis.h>
#include <pcl_pbmh/manifold_harmonics.h>
#include <pcl_pbmh/point_laplacian.h>
#include <pcl_pbmh/spectral_transform.h>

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

/// The tool's own value options, then those of the basis source (basis_source.h).
const std::vector<std::string> kValueOptions = withBasisValueOptions({"-filter", "-keep", "-cutoff", "-band", "-boost", "-ramp"});
const std::vector<std::string> kSwitches = basisSwitches();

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
  print_info("]\n  -operator NAME, -t T, -delta D, -t_factor F, -local_t, -estimate_normals, -threads T,\n"
             "  -memory_limit GB    as in pcl_pbmh_harmonics (only when the basis is computed)\n\n");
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
  CommonOptions common;
  std::string in_path, out_path;
  int exit_code = 0;
  if (!startInOutTool(argc, argv, kValueOptions, kSwitches, &printHelp, common, in_path, out_path, exit_code))
    return exit_code;
  std::string error;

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

  // A computed basis has exactly -n functions: what needs more fails now, not after the solve (a
  // basis read with -basis is checked once it is read, below).
  if (bc.path.empty()) {
    if (filter == "lowpass" && keep > bc.n)
      return fail("option -keep: " + std::to_string(keep) + " bases asked, -n computes " + std::to_string(bc.n));
    if (filter == "enhance" && first >= 0 && (first > last || last >= bc.n))
      return fail("option -band: " + std::to_string(first) + "," + std::to_string(last) +
                  " must satisfy FIRST <= LAST < " + std::to_string(bc.n) + " (the number of bases, -n)");
  }

  std::vector<std::string> inputs = {in_path};
  if (!bc.path.empty())
    inputs.push_back(bc.path);
  if (!checkOutputPath(out_path, inputs, error))
    return fail(error);

  StageTimer timer(common.quiet);
  timer.start("load");
  pcl::PCLPointCloud2 cloud2;
  SensorPose pose; // the input's VIEWPOINT, written again with the output
  Eigen::Matrix3Xd points;
  if (!loadCloudPoints(in_path, cloud2, points, error, &pose))
    return fail(error);
  int xyz_field[3];
  const char* names[3] = {"x", "y", "z"};
  for (int a = 0; a < 3; ++a) {
    xyz_field[a] = fieldIndex(cloud2, names[a]);
    const auto dt = cloud2.fields[xyz_field[a]].datatype;
    if (dt != pcl::PCLPointField::FLOAT32 && dt != pcl::PCLPointField::FLOAT64)
      return fail(in_path + ": field " + names[a] + " is not float or double; it cannot hold filtered coordinates");
  }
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
  if (!saveCloudAtomic(out_path, cloud2, common.ascii, inputs, error, pose))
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
