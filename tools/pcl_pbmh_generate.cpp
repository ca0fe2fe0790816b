/*
 * pcl_pbmh_generate: write one of the paper's synthetic test shapes as a PCD file.
 *
 *   pcl_pbmh_generate SHAPE OUT.pcd [options]
 *
 * Fields written: x y z normal_x normal_y normal_z curvature (pcl::PointNormal; exact analytic
 * unit normals, curvature 0) and u v (float, the shape's parameters, see synthetic_shapes.h).
 */
#include "tool_common.h"

#include <pcl_pbmh/synthetic_shapes.h>

#include <cstdint>
#include <string>
#include <vector>

using namespace pcl_pbmh;
using namespace pcl_pbmh::tools;

namespace {

constexpr std::int64_t kMaxPoints = 10000000;        // absurd sizes are refused, not attempted
constexpr std::int64_t kMaxBlueNoisePoints = 1000000; // Poisson-disk selection is O(n) but slow
constexpr std::int64_t kMaxGridSide = 10000;

const std::vector<std::string> kValueOptions = {"-n",      "-sampling", "-seed",  "-angle", "-noise", "-ratio",
                                                "-radius", "-height",   "-major", "-minor", "-side",  "-around",
                                                "-along"};
const std::vector<std::string> kSwitches = {"-one_sided"};

void
printHelp(const char* prog)
{
  using pcl::console::print_info;
  using pcl::console::print_value;
  print_info("Write a synthetic test shape of the PB-MHB paper as a PCD file.\n\n");
  print_info("Usage: %s SHAPE OUT.pcd [options]\n\n", prog);
  print_info("Shapes:\n");
  print_info("  sphere        sphere of radius -radius, -n points, -sampling scheme\n");
  print_info("  cylinder      the paper's cylinder: -around x -along grid, radius -radius, height -height\n");
  print_info("  torus         ring torus -major / -minor, -n points, -sampling scheme\n");
  print_info("  eight         two-hole torus (paper Fig. 7), -n blue-noise points, -ratio density ratio\n");
  print_info("  square        unit square, -side x -side grid, in the plane z = 0\n");
  print_info("  folded        the square folded along v = 0.5 by -angle degrees (paper Fig. 12)\n");
  print_info("  noisy_sphere  unit sphere with Gaussian radial noise of std -noise (paper Fig. 9)\n\n");
  print_info("Options (default in brackets):\n");
  print_info("  -n N            number of points (sphere, torus, eight, noisy_sphere), 1 to %lld; blue noise\n"
             "                  and eight at most %lld  [sphere, noisy_sphere: ",
             static_cast<long long>(kMaxPoints), static_cast<long long>(kMaxBlueNoisePoints));
  print_value("1000");
  print_info(", torus: ");
  print_value("3000");
  print_info(", eight: ");
  print_value("5000");
  print_info("]\n");
  print_info("  -sampling S     fibonacci | random | blue | nonuniform (sphere, torus)  [");
  print_value("fibonacci");
  print_info("]\n"
             "                  nonuniform: sphere upper hemisphere 3x denser (0.75 n points above z = 0),\n"
             "                  torus half y >= 0 3x denser\n");
  print_info("  -seed S         random seed (random, blue, eight, noisy_sphere), 0 to 2^64-1  [");
  print_value("1");
  print_info("]\n");
  print_info("  -radius R       sphere / cylinder radius, > 0  [");
  print_value("1");
  print_info("]\n");
  print_info("  -height H       cylinder height, > 0  [");
  print_value("4");
  print_info("]\n");
  print_info("  -around N       cylinder points around, >= 3  [");
  print_value("300");
  print_info("]\n");
  print_info("  -along N        cylinder points along the axis, >= 2  [");
  print_value("301");
  print_info("]\n");
  print_info("  -major R        torus major radius  [");
  print_value("1");
  print_info("]\n");
  print_info("  -minor r        torus minor radius, 0 < r < major  [");
  print_value("0.35");
  print_info("]\n");
  print_info("  -ratio R        eight: points per area on the x >= 0 handle / on the x < 0 handle, 0.01 to 100  [");
  print_value("1");
  print_info("]\n");
  print_info("  -side N         square / folded points per side, >= 2  [");
  print_value("101");
  print_info("]\n");
  print_info("  -angle DEG      folded: fold angle in degrees, -180 < DEG < 180  [");
  print_value("30");
  print_info("]\n");
  print_info("  -noise A        noisy_sphere: noise standard deviation, 0 to 1  [");
  print_value("0.02");
  print_info("]\n");
  print_info("  -one_sided      noisy_sphere: noise only on the side x < 0\n");
  print_info("  -ascii          write ASCII PCD  [binary compressed]\n");
  print_info("  -quiet          print errors only\n");
  print_info("  -h, --help      this help\n\n");
  print_info("Fields: x y z normal_x normal_y normal_z curvature u v (u, v: the shape's parameters).\n");
}

bool
given(int argc, char** argv, const std::string& option)
{
  return optionValueIndex(argc, argv, option) >= 0 || pcl::console::find_switch(argc, argv, option.c_str());
}

} // namespace

int
main(int argc, char** argv)
{
  const CommonOptions opts = parseCommonOptions(argc, argv);
  if (opts.help) {
    printHelp(argv[0]);
    return 0;
  }
  std::string error;
  if (!checkOptions(argc, argv, kValueOptions, kSwitches, error))
    return fail(error);
  const std::vector<std::string> pos = positionalArguments(argc, argv, kValueOptions);
  if (pos.size() != 2)
    return fail("expected SHAPE OUT.pcd (see -h)");
  const std::string shape = pos[0], out = pos[1];
  if (!hasPcdExtension(out))
    return fail("output '" + out + "' must be a .pcd file");

  const std::vector<std::string> shapes = {"sphere", "cylinder", "torus", "eight", "square", "folded", "noisy_sphere"};
  if (std::find(shapes.begin(), shapes.end(), shape) == shapes.end())
    return fail("unknown shape '" + shape +
                "' (expected sphere, cylinder, torus, eight, square, folded or noisy_sphere)");

  // Options that do not apply to the shape are errors: a silently ignored option misleads.
  auto only_for = [&](const std::string& option, const std::vector<std::string>& for_shapes) {
    if (given(argc, argv, option) && std::find(for_shapes.begin(), for_shapes.end(), shape) == for_shapes.end()) {
      error = "option " + option + " does not apply to shape " + shape;
      return false;
    }
    return true;
  };
  if (!only_for("-n", {"sphere", "torus", "eight", "noisy_sphere"}) || !only_for("-sampling", {"sphere", "torus"}) ||
      !only_for("-seed", {"sphere", "torus", "eight", "noisy_sphere"}) ||
      !only_for("-radius", {"sphere", "cylinder"}) || !only_for("-height", {"cylinder"}) ||
      !only_for("-around", {"cylinder"}) || !only_for("-along", {"cylinder"}) ||
      !only_for("-major", {"torus"}) || !only_for("-minor", {"torus"}) || !only_for("-ratio", {"eight"}) ||
      !only_for("-side", {"square", "folded"}) || !only_for("-angle", {"folded"}) ||
      !only_for("-noise", {"noisy_sphere"}) || !only_for("-one_sided", {"noisy_sphere"}))
    return fail(error);

  Sampling sampling = Sampling::kFibonacci;
  std::string sampling_name = "fibonacci";
  if (parseString(argc, argv, "-sampling", sampling_name) == ParseResult::kOk &&
      !parseSampling(sampling_name, sampling))
    return fail("unknown sampling '" + sampling_name + "' (expected fibonacci, random, blue or nonuniform)");

  std::int64_t n = shape == "torus" ? 3000 : shape == "eight" ? 5000 : 1000;
  const std::int64_t n_max = (shape == "eight" || sampling == Sampling::kBlueNoise) ? kMaxBlueNoisePoints : kMaxPoints;
  std::uint64_t seed = 1;
  double radius = 1.0, height = 4.0, major = 1.0, minor = 0.35, ratio = 1.0, angle = 30.0, noise = 0.02;
  std::int64_t side = 101, around = 300, along = 301;
  const double big = 1e6;
  if (parseInt64(argc, argv, "-n", n, 1, n_max, error) == ParseResult::kError ||
      parseUInt64(argc, argv, "-seed", seed, error) == ParseResult::kError ||
      parseDouble(argc, argv, "-radius", radius, 1e-9, big, error) == ParseResult::kError ||
      parseDouble(argc, argv, "-height", height, 1e-9, big, error) == ParseResult::kError ||
      parseDouble(argc, argv, "-major", major, 1e-9, big, error) == ParseResult::kError ||
      parseDouble(argc, argv, "-minor", minor, 1e-9, big, error) == ParseResult::kError ||
      parseDouble(argc, argv, "-ratio", ratio, 0.01, 100.0, error) == ParseResult::kError ||
      parseDouble(argc, argv, "-angle", angle, -179.999999, 179.999999, error) == ParseResult::kError ||
      parseDouble(argc, argv, "-noise", noise, 0.0, 1.0, error) == ParseResult::kError ||
      parseInt64(argc, argv, "-side", side, 2, kMaxGridSide, error) == ParseResult::kError ||
      parseInt64(argc, argv, "-around", around, 3, kMaxGridSide, error) == ParseResult::kError ||
      parseInt64(argc, argv, "-along", along, 2, kMaxGridSide, error) == ParseResult::kError)
    return fail(error);
  if (shape == "torus" && !(minor < major))
    return fail("torus needs -minor < -major (got " + std::to_string(minor) + " >= " + std::to_string(major) + ")");
  if (shape == "cylinder" && around * along > kMaxPoints)
    return fail("cylinder of " + std::to_string(around * along) + " points is larger than " +
                std::to_string(kMaxPoints));
  if ((shape == "square" || shape == "folded") && side * side > kMaxPoints)
    return fail("square of " + std::to_string(side * side) + " points is larger than " + std::to_string(kMaxPoints));

  StageTimer timer(opts.quiet);
  timer.start("generate");
  const std::size_t count = static_cast<std::size_t>(n);
  ShapeSample sample;
  if (shape == "sphere")
    sample = makeSphere(count, sampling, seed, radius);
  else if (shape == "cylinder")
    sample = makeCylinder(static_cast<int>(around), static_cast<int>(along), radius, height);
  else if (shape == "torus")
    sample = makeTorus(count, sampling, seed, major, minor);
  else if (shape == "eight")
    sample = makeEight(count, ratio, seed);
  else if (shape == "square")
    sample = makeSquare(static_cast<int>(side), 0.0);
  else if (shape == "folded")
    sample = makeSquare(static_cast<int>(side), angle);
  else
    sample = makeNoisySphere(count, noise, seed, pcl::console::find_switch(argc, argv, "-one_sided"));
  if (sample.cloud.empty())
    return fail("could not generate " + shape + " (see the message above)");

  pcl::PCLPointCloud2 cloud = toCloud2(sample.cloud);
  if (!appendFields(cloud, {"u", "v"}, sample.uv.transpose(), pcl::PCLPointField::FLOAT32, error))
    return fail(error);
  timer.start("save");
  if (!saveCloudAtomic(out, cloud, opts.ascii, "", error))
    return fail(error);
  timer.stop();
  if (!opts.quiet) {
    pcl::console::print_info("Wrote ");
    pcl::console::print_value("%zu", sample.cloud.size());
    pcl::console::print_info(" points of %s to ", shape.c_str());
    pcl::console::print_value("%s\n", out.c_str());
  }
  return 0;
}
