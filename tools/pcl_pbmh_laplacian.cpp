/*
 * pcl_pbmh_laplacian: the discrete Laplace-Beltrami operator of a PCD cloud as Matrix Market files.
 *
 *   pcl_pbmh_laplacian IN.pcd [-stiffness S.mtx] [-mass B.mtx] [-operator NAME] [-t T] [-delta D]
 *                      [-t_factor F] [-apply FIELD OUT.pcd]
 *
 * L = -M^-1 S (laplace_operator.h): S the stiffness (N x N, symmetric positive semidefinite for
 * the symmetric operators), M = diag(mass). Rows are the finite points of the cloud in cloud
 * order. Files are what scipy.io.mmread and MATLAB's mmread read; -apply writes L f of one field.
 */
#include "tool_common.h"

#include <pcl_pbmh/laplace_operator.h>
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

const std::vector<std::string> kValueOptions = {"-stiffness", "-mass",     "-operator", "-t",
                                                "-delta",     "-t_factor", "-threads"};
const std::vector<std::string> kSwitches = operatorSwitches();

void
printHelp(const char* prog)
{
  print_info("Discrete Laplace-Beltrami operator of a point cloud, L = -M^-1 S, as Matrix Market files.\n\n");
  print_info("Usage: %s IN.pcd [options]\n\n", prog);
  print_info("Rows and columns are the finite points of the cloud, in cloud order (non-finite points\n"
             "have no row). Sign convention: L approximates the analytic Laplacian (L z = -2 z on the unit\n"
             "sphere); for pbmhb, kirchhoff and tutte S is positive semidefinite with S 1 = 0, so\n"
             "S h = lambda M h has lambda >= 0 (not so for graph, belkin, belkin_sym: see TOOLS.md).\n\n");
  print_info("Options (default in brackets):\n");
  print_info("  -stiffness S.mtx    write S: 'coordinate real symmetric' (lower triangle) for symmetric\n"
             "                      operators, 'coordinate real general' otherwise, 17 digits  [not written]\n");
  print_info("  -mass B.mtx         write M as a diagonal 'coordinate real symmetric' matrix (N entries)\n"
             "                      [not written]\n");
  print_info("  -apply FIELD OUT.pcd  write the cloud with a new float field L_FIELD = L f, f any numeric\n"
             "                      COUNT-1 field (x, z, h1, ...); NaN on non-finite points  [not written]\n");
  print_info("  -operator NAME      pbmhb | belkin | belkin_sym | graph | kirchhoff | tutte  [");
  print_value("pbmhb");
  print_info("]\n");
  printOperatorOptionsHelp();
  print_info("  -ascii              write the -apply PCD as ASCII  [binary compressed]\n");
  print_info("  -quiet              print errors only\n");
  print_info("  -h, --help          this help\n");
}

/// One '%' comment line describing the operator (Matrix Market allows comments after the banner).
std::string
describe(const LaplaceOperator& op, const std::string& what, const std::string& in_path)
{
  char buf[512];
  std::snprintf(buf, sizeof(buf),
                "%% pcl_pbmh %s of %s: operator %s, t %.17g, delta %.17g, h %.17g; L = -M^-1 S; rows: the %lld "
                "finite points of the cloud in cloud order\n",
                what.c_str(), in_path.c_str(), operatorTypeName(op.parameters.type), op.parameters.t,
                op.parameters.delta, op.parameters.spacing, static_cast<long long>(op.size()));
  return buf;
}

/// S as Matrix Market coordinate: the lower triangle (row >= column) when symmetric, all entries
/// otherwise; 1-based indices, 17 significant digits (round trip of doubles).
bool
writeStiffness(std::ostream& os, const LaplaceOperator& op, const std::string& comment, Progress& progress)
{
  const Eigen::SparseMatrix<double>& S = op.stiffness;
  std::int64_t count = 0;
  for (Eigen::Index j = 0; j < S.outerSize(); ++j)
    for (Eigen::SparseMatrix<double>::InnerIterator it(S, j); it; ++it)
      if (!op.symmetric || it.row() >= it.col())
        ++count;
  os << "%%MatrixMarket matrix coordinate real " << (op.symmetric ? "symmetric" : "general") << "\n" << comment;
  os << S.rows() << " " << S.cols() << " " << count << "\n";
  char line[96];
  for (Eigen::Index j = 0; j < S.outerSize(); ++j) {
    for (Eigen::SparseMatrix<double>::InnerIterator it(S, j); it; ++it)
      if (!op.symmetric || it.row() >= it.col()) {
        const int len = std::snprintf(line, sizeof(line), "%lld %lld %.17g\n", static_cast<long long>(it.row()) + 1,
                                      static_cast<long long>(it.col()) + 1, it.value());
        os.write(line, len);
      }
    if ((j & 1023) == 0)
      progress.update(static_cast<double>(j));
  }
  return static_cast<bool>(os);
}

/// M = diag(mass) as a symmetric coordinate matrix with N diagonal entries.
bool
writeMass(std::ostream& os, const LaplaceOperator& op, const std::string& comment)
{
  const Eigen::Index N = op.size();
  os << "%%MatrixMarket matrix coordinate real symmetric\n" << comment << N << " " << N << " " << N << "\n";
  char line[96];
  for (Eigen::Index i = 0; i < N; ++i) {
    const int len = std::snprintf(line, sizeof(line), "%lld %lld %.17g\n", static_cast<long long>(i) + 1,
                                  static_cast<long long>(i) + 1, op.mass(i));
    os.write(line, len);
  }
  return static_cast<bool>(os);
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
  // -apply takes two values (FIELD OUT.pcd), which checkOptions does not know: take it out first.
  std::string apply_field, apply_out;
  std::vector<char*> args;
  for (int i = 0; i < argc; ++i) {
    if (i > 0 && std::string(argv[i]) == "-apply") {
      if (!apply_field.empty())
        return fail("option -apply given twice");
      if (i + 2 >= argc)
        return fail("option -apply needs two values: FIELD OUT.pcd");
      apply_field = argv[i + 1];
      apply_out = argv[i + 2];
      if (apply_field.empty())
        return fail("option -apply: empty field name");
      if (!hasPcdExtension(apply_out))
        return fail("option -apply: " + apply_out + ": the output must be a .pcd file");
      i += 2;
      continue;
    }
    args.push_back(argv[i]);
  }
  const int ac = static_cast<int>(args.size());
  char** av = args.data();
  if (!checkOptions(ac, av, kValueOptions, kSwitches, error))
    return fail(error);
  const std::vector<std::string> pos = positionalArguments(ac, av, kValueOptions);
  if (pos.size() != 1)
    return fail("expected one input IN.pcd, got " + std::to_string(pos.size()) + " file argument(s) (see -h)");
  const std::string in_path = pos[0];

  OperatorChoice choice;
  if (!parseOperatorChoice(ac, av, false, choice, error))
    return fail(error);
  std::string stiffness_path, mass_path;
  parseString(ac, av, "-stiffness", stiffness_path);
  parseString(ac, av, "-mass", mass_path);

  std::vector<std::string> outputs;
  for (const std::string* p : {&stiffness_path, &mass_path, &apply_out})
    if (!p->empty()) {
      for (const auto& o : outputs)
        if (sameFile(*p, o))
          return fail(*p + ": given as two different outputs");
      if (!checkOutputPath(*p, {in_path}, error))
        return fail(error);
      outputs.push_back(*p);
    }

  StageTimer timer(common.quiet);
  timer.start("load");
  pcl::PCLPointCloud2 cloud2;
  SensorPose pose; // the input's VIEWPOINT, written again with the output
  if (!loadCloud(in_path, cloud2, error, &pose))
    return fail(error);
  std::vector<double> field;
  if (!apply_field.empty()) {
    const int fi = fieldIndex(cloud2, apply_field);
    if (fi < 0)
      return fail(in_path + ": option -apply: the cloud has no field '" + apply_field + "'");
    if (cloud2.fields[fi].count > 1)
      return fail(in_path + ": option -apply: field '" + apply_field + "' has COUNT " +
                  std::to_string(cloud2.fields[fi].count) + "; a scalar (COUNT 1) field is needed");
    if (!getFieldAsDouble(cloud2, apply_field, field, error))
      return fail(in_path + ": " + error);
  }
  timer.stop();

  BuiltOperator built;
  if (!buildOperator(cloud2, in_path, choice, common.quiet, built, error))
    return fail(error);
  const LaplaceOperator& op = built.op;
  const bool used_input_normals = built.used_input_normals;
  const Eigen::Index N = op.size();

  // f on the operator rows; a NaN there would spread to every neighbour through S.
  Eigen::VectorXd f;
  if (!apply_field.empty()) {
    f.resize(N);
    std::size_t bad = 0;
    for (Eigen::Index r = 0; r < N; ++r) {
      f(r) = field[static_cast<std::size_t>(op.point_indices[r])];
      bad += std::isfinite(f(r)) ? 0 : 1;
    }
    if (bad > 0)
      return fail(in_path + ": option -apply: field '" + apply_field + "' is not finite at " + std::to_string(bad) +
                  " finite point(s)");
  }

  if (!stiffness_path.empty()) {
    timer.start("write stiffness");
    Progress progress("write stiffness", static_cast<double>(std::max<Eigen::Index>(N, 1)), common.quiet);
    const std::string comment = describe(op, "stiffness S", in_path);
    if (!writeFileAtomic(stiffness_path,
                         [&](std::ostream& os) { return writeStiffness(os, op, comment, progress); }, in_path,
                         error))
      return fail(error);
    progress.finish(true);
  }
  if (!mass_path.empty()) {
    timer.start("write mass");
    const std::string comment = describe(op, "mass M (diagonal)", in_path);
    if (!writeFileAtomic(mass_path, [&](std::ostream& os) { return writeMass(os, op, comment); }, in_path, error))
      return fail(error);
  }
  if (!apply_field.empty()) {
    timer.start("apply and save");
    const Eigen::VectorXd lf = op.apply(f);
    Eigen::MatrixXd values = Eigen::MatrixXd::Constant(static_cast<Eigen::Index>(pointCount(cloud2)), 1,
                                                       std::numeric_limits<double>::quiet_NaN());
    for (Eigen::Index r = 0; r < N; ++r)
      values(op.point_indices[r], 0) = lf(r);
    if (!appendFields(cloud2, {"L_" + apply_field}, values, pcl::PCLPointField::FLOAT32, error))
      return fail(error);
    if (static_cast<std::uint64_t>(N) < pointCount(cloud2))
      cloud2.is_dense = false;
    if (!saveCloudAtomic(apply_out, cloud2, common.ascii, in_path, error, pose))
      return fail(error);
  }
  timer.stop();

  if (!common.quiet) {
    const OperatorParameters& p = op.parameters;
    print_info("points ");
    print_value("%llu", static_cast<unsigned long long>(pointCount(cloud2)));
    print_info(" (rows ");
    print_value("%lld", static_cast<long long>(N));
    print_info(")  normals %s\n", normalsSource(used_input_normals, built.recomputed_normals).c_str());
    print_info("operator ");
    print_value("%s", operatorTypeName(p.type));
    print_info(" (%s)", op.symmetric ? "symmetric" : "not symmetric");
    printKernelParameters(p);
    print_info("\nnonzeros per row ");
    print_value("%.1f\n", static_cast<double>(op.stiffness.nonZeros()) / static_cast<double>(std::max<Eigen::Index>(N, 1)));
    printHeatTimeCandidates(built.selection);
    printLocalHeatTime(op.heat_time_scale, built.selection);
    printAliasingRaise(built.selection);
    const CurvatureResolution& curvature = built.curvature;
    if (curvature.samples > 0) {
      print_info("sqrt(t) x curvature: median ");
      print_value("%.3g", curvature.median);
      print_info(", 90 %% ");
      print_value("%.3g", curvature.p90);
      print_info(" (over %zu points; L f carries a bias of the order of its square, and above %.2f even "
                 "eigenvalues are off by a few %%)\n",
                 curvature.samples, kUnresolvedCurvature);
    }
    if (outputs.empty())
      print_info("nothing written (no -stiffness, -mass or -apply)\n");
  }
  return 0;
}
