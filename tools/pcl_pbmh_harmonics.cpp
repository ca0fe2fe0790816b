/*
 * pcl_pbmh_harmonics: the Point-Based Manifold Harmonic Bases of a PCD cloud (paper section 3.6).
 *
 *   pcl_pbmh_harmonics IN.pcd OUT.pcd [-n 100] [-eigenvalues FILE] [-basis FILE] [-fields 16|all]
 *   pcl_pbmh_harmonics IN.pcd OUT.pcd -load_basis FILE [-fields K|all] [-eigenvalues FILE]
 *
 * Keeps every input field and appends float fields h0, h1, ... (one scalar field per basis
 * function, COUNT 1, so pcl_viewer can colour by each). Rows of non-finite input points get NaN.
 * Optionally writes the eigenvalues (text, one per line) and the whole basis (binary basis file,
 * see harmonic_basis.h), or skips the computation and writes the fields of a saved basis.
 */
#include "basis_source.h"
#include "tool_common.h"

#include <pcl_pbmh/harmonic_basis.h>
#include <pcl_pbmh/laplace_operator.h>
#include <pcl_pbmh/manifold_harmonics.h>
#include <pcl_pbmh/point_laplacian.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <string>
#include <vector>

using namespace pcl_pbmh;
using namespace pcl_pbmh::tools;

namespace {

using pcl::console::print_info;
using pcl::console::print_value;

constexpr std::int64_t kDefaultBases = 100;
constexpr std::int64_t kDefaultFields = 16; // about what pcl_viewer reaches by keys
constexpr int kEigenvaluesShown = 8;

const std::vector<std::string> kValueOptions = {"-n",         "-eigenvalues", "-basis",   "-fields",
                                                "-load_basis", "-t",          "-delta",   "-t_factor",
                                                "-operator",   "-report",     "-threads", "-memory_limit"};
const std::vector<std::string> kSwitches = operatorSwitches();
/// Options that only make sense when the basis is computed here (refused with -load_basis): those
/// of the on-the-fly basis of pcl_pbmh_filter / pcl_pbmh_salient, and -basis (saving it).
const std::vector<std::string> kComputeOnly = [] {
  std::vector<std::string> v = basisComputeOptions();
  v.push_back("-basis");
  return v;
}();

void
printHelp(const char* prog)
{
  print_info("Point-Based Manifold Harmonic Bases of a point cloud (Liu et al., TVCG 2012).\n\n");
  print_info("Usage: %s IN.pcd OUT.pcd [options]\n", prog);
  print_info("       %s IN.pcd OUT.pcd -load_basis FILE [-fields K|all] [-eigenvalues FILE]\n\n", prog);
  print_info("Keeps the input fields and appends float fields h0, h1, ... (basis functions H^i,\n"
             "M-orthonormal, sign rule: the entry of largest magnitude is positive). Rows of\n"
             "non-finite points get NaN. Normals in the input (normal_x/y/z) define the tangent\n"
             "planes; without them PCA normals are estimated.\n\n");
  print_info("Options (default in brackets):\n");
  print_info("  -n N                number of bases, 1 .. number of finite points  [");
  print_value("%lld", static_cast<long long>(kDefaultBases));
  print_info("]\n  -fields K|all       how many of them to write as fields h0 .. h(K-1)  [");
  print_value("%lld", static_cast<long long>(kDefaultFields));
  print_info(", or n if smaller]\n");
  print_info("  -eigenvalues FILE   write the eigenvalues: one line per basis in basis order (ascending raw value),\n"
             "                      columns: reported raw corrected extrapolated (1 / squared input\n"
             "                      units, 17 digits, 'nan' where not computed), after a '#' line\n"
             "                      naming the columns  [not written]\n");
  print_info("  -basis FILE         save the whole basis (binary, see harmonic_basis.h)  [not written]\n");
  print_info("  -load_basis FILE    do not compute: write the fields of a saved basis (it must have been\n"
             "                      computed for this cloud: same point count, same finite points)\n");
  print_info("  -report E           eigenvalue estimate reported first: raw | corrected | extrapolated  [");
  print_value("extrapolated");
  print_info("]\n                      (extrapolated falls back to corrected where it is not available)\n");
  print_info("  -operator NAME      pbmhb | belkin_sym | graph | kirchhoff | tutte  [");
  print_value("pbmhb");
  print_info("]\n                      (belkin is not symmetric: it has no orthonormal basis)\n");
  printOperatorOptionsHelp();
  print_info("  -memory_limit GB    refuse an eigen solve estimated above GB GiB, 0 = no limit  [");
  print_value("%.0f%% of the memory this process can get", 100.0 * kDefaultMemoryFraction);
  print_info("]\n  -ascii              write ASCII PCD  [binary compressed]\n");
  print_info("  -quiet              print errors only\n");
  print_info("  -h, --help          this help\n");
}

bool
parseEstimate(const std::string& s, EigenvalueEstimate& e)
{
  for (auto c : {EigenvalueEstimate::kRaw, EigenvalueEstimate::kCorrected, EigenvalueEstimate::kExtrapolated})
    if (s == eigenvalueEstimateName(c)) {
      e = c;
      return true;
    }
  return false;
}

/// Name of the estimate actually in the first column (extrapolated falls back to corrected).
const char*
reportedName(const HarmonicBasis& basis)
{
  const Eigen::VectorXd& r = basis.reportedEigenvalues();
  if (&r == &basis.eigenvalues)
    return eigenvalueEstimateName(EigenvalueEstimate::kRaw);
  if (&r == &basis.extrapolated_eigenvalues)
    return eigenvalueEstimateName(EigenvalueEstimate::kExtrapolated);
  return eigenvalueEstimateName(EigenvalueEstimate::kCorrected);
}

bool
writeEigenvalues(std::ostream& os, const HarmonicBasis& basis)
{
  const Eigen::VectorXd& reported = basis.reportedEigenvalues();
  os << "# reported(" << reportedName(basis) << ") raw corrected extrapolated\n";
  char line[160];
  auto value = [](double v) { return std::isfinite(v) ? v : std::numeric_limits<double>::quiet_NaN(); };
  for (Eigen::Index i = 0; i < basis.size(); ++i) {
    const double ex = i < basis.extrapolated_eigenvalues.size() ? basis.extrapolated_eigenvalues(i)
                                                                : std::numeric_limits<double>::quiet_NaN();
    std::snprintf(line, sizeof(line), "%.17g %.17g %.17g %.17g\n", value(reported(i)), value(basis.eigenvalues(i)),
                  value(basis.corrected_eigenvalues(i)), value(ex));
    os << line;
  }
  return static_cast<bool>(os);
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

  // ---- options ----
  std::string load_basis_path, basis_path, eigenvalues_path, fields_text, report_text = "extrapolated";
  const bool load_mode = parseString(argc, argv, "-load_basis", load_basis_path) == ParseResult::kOk;
  parseString(argc, argv, "-basis", basis_path);
  parseString(argc, argv, "-eigenvalues", eigenvalues_path);
  parseString(argc, argv, "-report", report_text);
  if (load_mode)
    for (const auto& o : kComputeOnly)
      if (pcl::console::find_switch(argc, argv, o.c_str()))
        return fail("option " + o + " does not apply with -load_basis (the basis is not computed)");

  std::int64_t n = kDefaultBases;
  const ParseResult n_given = parseInt64(argc, argv, "-n", n, 1, std::numeric_limits<int>::max(), error);
  if (n_given == ParseResult::kError)
    return fail(error);
  bool all_fields = false, fields_given = false;
  std::int64_t fields = kDefaultFields;
  if (parseString(argc, argv, "-fields", fields_text) == ParseResult::kOk) {
    fields_given = true;
    if (fields_text == "all")
      all_fields = true;
    else if (parseInt64(argc, argv, "-fields", fields, 0, std::numeric_limits<int>::max(), error) ==
             ParseResult::kError)
      return fail("option -fields: '" + fields_text + "' is neither a count nor 'all'");
  }
  EigenvalueEstimate reported = EigenvalueEstimate::kExtrapolated;
  if (!parseEstimate(report_text, reported))
    return fail("option -report: '" + report_text + "' is not one of raw, corrected, extrapolated");

  OperatorChoice choice;
  if (!parseOperatorChoice(argc, argv, true, choice, error))
    return fail(error);
  double memory_gb = defaultMemoryLimitGiB();
  if (parseDouble(argc, argv, "-memory_limit", memory_gb, 0.0, 1e9, error) == ParseResult::kError)
    return fail(error);

  // A computed basis has exactly n functions: -fields beyond it fails now, not after the solve.
  if (!load_mode && fields_given && !all_fields && fields > n)
    return fail("option -fields: " + fields_text + " fields asked, -n computes " + std::to_string(n) + " bases");

  // Every output is checked before any work.
  std::vector<std::string> outputs = {out_path};
  for (const std::string* p : {&eigenvalues_path, &basis_path})
    if (!p->empty()) {
      for (const auto& o : outputs)
        if (sameFile(*p, o))
          return fail(*p + ": given as two different outputs");
      outputs.push_back(*p);
    }
  std::vector<std::string> inputs = {in_path};
  if (load_mode)
    inputs.push_back(load_basis_path);
  for (const auto& o : outputs)
    if (!checkOutputPath(o, inputs, error))
      return fail(error);

  // ---- load ----
  StageTimer timer(common.quiet);
  timer.start("load");
  pcl::PCLPointCloud2 cloud2;
  SensorPose pose; // the input's VIEWPOINT, written again with the output
  Eigen::Matrix3Xd points;
  if (!loadCloudPoints(in_path, cloud2, points, error, &pose))
    return fail(error);
  const std::size_t finite_count = finiteRows(points).size();

  HarmonicBasis basis;
  BuiltOperator built;
  if (load_mode) {
    timer.start("load basis");
    if (!loadHarmonicBasis(load_basis_path, basis, error))
      return fail(error);
    if (!checkBasisMatchesCloud(basis, load_basis_path, in_path, points, error))
      return fail(error);
    basis.reported = reported;
    timer.stop();
  }
  else {
    if (static_cast<std::size_t>(n) > finite_count)
      return fail("option -n: " + std::to_string(n) + (n_given == ParseResult::kOk ? "" : " (the default)") +
                  " bases asked, the cloud has only " +
                  std::to_string(finite_count) + " finite points");
    timer.stop();
    if (!buildOperator(cloud2, points, in_path, choice, common.quiet, built, error))
      return fail(error);
    pcl::console::TicToc tic;
    tic.tic();
    EigenSolverResult stats;
    if (!solveBasis(built.op, n, reported, memory_gb, common.quiet, basis, stats, error))
      return fail(error);
    const double total = tic.toc() / 1000.0;
    printStage(common.quiet, "eigenvalue estimates",
               std::max(0.0, total - stats.abandoned_seconds - stats.factorization_seconds - stats.iteration_seconds));
    if (!basis_path.empty()) {
      timer.start("save basis");
      // Through the tools' atomic writer: the same output rules as every other file (not an
      // input, links followed, a device or FIFO written through).
      std::string basis_error;
      const auto write = [&basis, &basis_error](std::ostream& os) {
        return writeHarmonicBasis(os, basis, basis_error);
      };
      if (!writeFileAtomic(basis_path, write, inputs, error))
        return fail(basis_error.empty() ? error : basis_path + ": " + basis_error);
      timer.stop();
    }
  }
  const LaplaceOperator& op = built.op;
  const HeatTimeSelection& selection = built.selection;
  const std::array<std::size_t, kCellStatusCount>& status = built.status;
  const bool used_input_normals = built.used_input_normals;

  // ---- fields ----
  const Eigen::Index nb = basis.size();
  Eigen::Index k = all_fields ? nb : static_cast<Eigen::Index>(fields);
  if (k > nb) {
    if (fields_given)
      return fail("option -fields: " + fields_text + " fields asked, the basis has " + std::to_string(nb));
    k = nb; // the default (16) on a smaller basis
  }
  timer.start("save");
  const std::size_t N = static_cast<std::size_t>(points.cols());
  Eigen::MatrixXd values = Eigen::MatrixXd::Constant(static_cast<Eigen::Index>(N), k,
                                                     std::numeric_limits<double>::quiet_NaN());
  for (std::size_t r = 0; r < basis.point_indices.size(); ++r)
    values.row(basis.point_indices[r]) = basis.vectors.row(static_cast<Eigen::Index>(r)).head(k);
  std::vector<std::string> names;
  for (Eigen::Index i = 0; i < k; ++i)
    names.push_back("h" + std::to_string(i));
  if (!appendFields(cloud2, names, values, pcl::PCLPointField::FLOAT32, error))
    return fail(error);
  if (finite_count < N)
    cloud2.is_dense = false;
  if (!saveCloudAtomic(out_path, cloud2, common.ascii, inputs, error, pose))
    return fail(error);
  if (!eigenvalues_path.empty() &&
      !writeFileAtomic(eigenvalues_path, [&basis](std::ostream& os) { return writeEigenvalues(os, basis); },
                       inputs, error))
    return fail(error);
  timer.stop();

  // ---- report ----
  if (!common.quiet) {
    const OperatorParameters& p = basis.parameters;
    print_info("points ");
    print_value("%zu", N);
    print_info(" (finite ");
    print_value("%zu", finite_count);
    print_info(")  bases ");
    print_value("%lld", static_cast<long long>(nb));
    if (k > 0)
      print_info("  fields h0..h%lld\n", static_cast<long long>(k) - 1);
    else
      print_info("  fields none\n");
    if (!load_mode)
      print_info("normals %s\n", normalsSource(used_input_normals, built.recomputed_normals).c_str());
    print_info("operator ");
    print_value("%s", operatorTypeName(p.type));
    printKernelParameters(p);
    print_info("\n");
    if (!load_mode) {
      print_info("nonzeros per row ");
      print_value("%.1f\n", static_cast<double>(op.stiffness.nonZeros()) / static_cast<double>(op.size()));
      printLocalHeatTime(op.heat_time_scale, selection);
      printAliasingRaise(selection);
      const std::size_t invalid = invalidCellCount(status);
      if (invalid > 0)
        print_info("cells not valid (open, slim, uncertified, isolated) %zu\n", invalid);
      if (p.rule == ParameterRule::kAutomatic && !selection.converged)
        pcl::console::print_warn("Warning: the automatic heat time did not pass its moment test (irregular "
                                 "sampling, or curvature on the kernel's scale); t = %.3g h^2, %s, is used\n",
                                 selection.chosen_factor,
                                 selection.aliasing_steps > 0
                                     ? "raised for directional aliasing from the candidate with the smallest error"
                                     : "the candidate with the smallest error");
    }
    print_info("components ");
    print_value("%d\n", basis.component_count);
    if (basis.component_count > 1)
      pcl::console::print_warn("Warning: the cloud has %d disconnected components: the first %d eigenvalues are 0 "
                               "(one constant per component)\n",
                               basis.component_count, basis.component_count);
    const Eigen::VectorXd& ev = basis.reportedEigenvalues();
    print_info("eigenvalues (%s):", reportedName(basis));
    for (Eigen::Index i = 0; i < std::min<Eigen::Index>(kEigenvaluesShown, nb); ++i)
      print_value(" %.6g", ev(i));
    print_info(nb > kEigenvaluesShown ? " ...\n" : "\n");
  }
  return 0;
}
