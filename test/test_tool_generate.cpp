/*
 * End-to-end tests of pcl_pbmh_generate: runs the executable from $PCL_PBMH_TOOL_DIR and checks
 * the files it writes, and its failure paths.
 */
#include "../tools/tool_common.h"
#include "support/scratch_directory.h"

#include <gtest/gtest.h>

#include <pcl_pbmh/synthetic_shapes.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include <sys/wait.h>

namespace fs = std::filesystem;
using namespace pcl_pbmh::tools;

namespace {

class GenerateTool : public ::testing::Test
{
protected:
  void
  SetUp() override
  {
    const char* dir = std::getenv("PCL_PBMH_TOOL_DIR");
    if (dir == nullptr)
      GTEST_SKIP() << "PCL_PBMH_TOOL_DIR not set";
    tool_ = (fs::path(dir) / "pcl_pbmh_generate").string();
    if (!fs::exists(tool_))
      GTEST_SKIP() << tool_ << " not built";
    scratch_ = std::make_unique<pcl_pbmh::test::ScratchDirectory>("generate");
  }

  /// Run the tool with arguments; returns the exit code, stderr in err_.
  int
  run(const std::string& args)
  {
    const std::string err_file = file("stderr.txt");
    const std::string cmd = "'" + tool_ + "' " + args + " > /dev/null 2> '" + err_file + "'";
    const int status = std::system(cmd.c_str());
    std::ifstream is(err_file);
    std::stringstream ss;
    ss << is.rdbuf();
    err_ = ss.str();
    fs::remove(err_file);
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  }

  std::string
  file(const std::string& name) const
  {
    return scratch_->file(name);
  }

  std::vector<std::string>
  entries() const
  {
    return scratch_->entries();
  }

  static std::string
  readBytes(const std::string& path)
  {
    std::ifstream is(path, std::ios::binary);
    std::stringstream ss;
    ss << is.rdbuf();
    return ss.str();
  }

  /// The failure convention: exit 1, one line "Error: ..." and it is the last thing printed
  /// (stage timings of finished stages may precede it when not -quiet).
  void
  expectOneLineError(int rc)
  {
    EXPECT_EQ(rc, 1);
    ASSERT_FALSE(err_.empty());
    EXPECT_EQ(err_.back(), '\n');
    const std::size_t start = err_.rfind('\n', err_.size() - 2);
    const std::string last = err_.substr(start == std::string::npos ? 0 : start + 1);
    EXPECT_EQ(last.rfind("Error: ", 0), 0u) << err_;
    EXPECT_EQ(err_.find("Error"), start == std::string::npos ? 0 : start + 1) << err_;
  }

  std::string tool_, err_;
  std::unique_ptr<pcl_pbmh::test::ScratchDirectory> scratch_;
};

} // namespace

TEST_F(GenerateTool, SphereFileHasPointsOnTheSurface)
{
  ASSERT_EQ(run("sphere '" + file("s.pcd") + "' -n 500 -sampling random -seed 7 -quiet"), 0) << err_;
  EXPECT_EQ(err_, ""); // -quiet: nothing but errors
  const std::string bytes = readBytes(file("s.pcd"));
  EXPECT_NE(bytes.find("DATA binary_compressed"), std::string::npos);
  pcl::PCLPointCloud2 c;
  std::string error;
  ASSERT_TRUE(loadCloud(file("s.pcd"), c, error)) << error;
  EXPECT_EQ(pointCount(c), 500u);
  for (const char* f : {"x", "y", "z", "normal_x", "normal_y", "normal_z", "curvature", "u", "v"})
    EXPECT_TRUE(hasField(c, f)) << f;
  pcl::PointCloud<pcl::PointNormal> pn;
  ASSERT_TRUE(toPointNormal(c, pn, error));
  std::vector<double> u, v;
  ASSERT_TRUE(getFieldAsDouble(c, "u", u, error));
  ASSERT_TRUE(getFieldAsDouble(c, "v", v, error));
  for (std::size_t i = 0; i < pn.size(); ++i) {
    const Eigen::Vector3d p = pn[i].getVector3fMap().cast<double>();
    EXPECT_NEAR(p.norm(), 1.0, 1e-6);
    EXPECT_NEAR((pn[i].getNormalVector3fMap().cast<double>() - p).norm(), 0.0, 2e-6);
    EXPECT_NEAR(std::cos(u[i]), p.z(), 1e-6); // u = polar angle
  }
  // Same as the library's own generator, bit for bit (positions are floats in both).
  const auto ref = pcl_pbmh::makeSphere(500, pcl_pbmh::Sampling::kRandom, 7);
  for (std::size_t i = 0; i < pn.size(); ++i)
    EXPECT_EQ(pn[i].x, ref.cloud[i].x);
  EXPECT_EQ(entries(), std::vector<std::string>{"s.pcd"});
}

TEST_F(GenerateTool, EveryShape)
{
  struct Case
  {
    std::string args;
    std::size_t n;
  };
  const std::vector<Case> cases = {
      {"sphere -n 2475 -sampling nonuniform", 2475}, {"sphere -n 300 -sampling blue -radius 2", 300},
      {"cylinder -around 30 -along 11", 330},        {"cylinder", 90300},
      {"torus -n 400 -sampling fibonacci", 400},     {"eight -n 300 -ratio 2 -seed 3", 300},
      {"square -side 11", 121},                      {"folded -side 21 -angle 70", 441},
      {"noisy_sphere -n 200 -noise 0.05 -one_sided", 200}};
  for (const auto& c : cases) {
    SCOPED_TRACE(c.args);
    std::istringstream is(c.args);
    std::string shape, rest;
    is >> shape;
    std::getline(is, rest);
    ASSERT_EQ(run(shape + " '" + file("o.pcd") + "' " + rest), 0) << err_;
    pcl::PCLPointCloud2 cloud;
    std::string error;
    ASSERT_TRUE(loadCloud(file("o.pcd"), cloud, error)) << error;
    EXPECT_EQ(pointCount(cloud), c.n);
    pcl::PointCloud<pcl::PointNormal> pn;
    ASSERT_TRUE(toPointNormal(cloud, pn, error));
    for (const auto& p : pn) {
      const Eigen::Vector3d x = p.getVector3fMap().cast<double>();
      if (shape == "sphere")
        ASSERT_NEAR(x.norm(), c.args.find("-radius 2") != std::string::npos ? 2.0 : 1.0, 2e-6);
      else if (shape == "cylinder")
        ASSERT_NEAR(std::hypot(x.x(), x.y()), 1.0, 1e-6);
      else if (shape == "torus")
        ASSERT_NEAR(std::hypot(std::hypot(x.x(), x.y()) - 1.0, x.z()), 0.35, 1e-6);
      else if (shape == "eight") {
        Eigen::Vector3d g;
        ASSERT_LT(std::abs(pcl_pbmh::eightImplicit(x, &g)) / g.norm(), 1e-6);
      }
      else if (shape == "square")
        ASSERT_EQ(x.z(), 0.0);
      else if (shape == "folded") { // the two faces: z = 0 or the plane through the fold line
        ASSERT_NEAR((x - Eigen::Vector3d(x.x(), 0.5, 0)).dot(p.getNormalVector3fMap().cast<double>()), 0.0, 1e-6);
      }
      ASSERT_NEAR(p.getNormalVector3fMap().norm(), 1.0f, 1e-6f);
    }
  }
}

TEST_F(GenerateTool, AsciiAndHelp)
{
  ASSERT_EQ(run("torus '" + file("t.pcd") + "' -n 50 -ascii -quiet"), 0) << err_;
  EXPECT_NE(readBytes(file("t.pcd")).find("DATA ascii"), std::string::npos);
  pcl::PCLPointCloud2 c;
  std::string error;
  ASSERT_TRUE(loadCloud(file("t.pcd"), c, error)) << error;
  EXPECT_EQ(pointCount(c), 50u);
  // -h prints usage (to stdout) and exits 0, writing nothing.
  const std::string help_file = file("help.txt");
  const int status = std::system(("'" + tool_ + "' -h > '" + help_file + "' 2>&1").c_str());
  EXPECT_EQ(WEXITSTATUS(status), 0);
  const std::string help = readBytes(help_file);
  EXPECT_NE(help.find("noisy_sphere"), std::string::npos);
  EXPECT_NE(help.find("fibonacci"), std::string::npos);
  EXPECT_NE(help.find("101"), std::string::npos); // defaults are shown
}

TEST_F(GenerateTool, BadArgumentsFailWithOneLine)
{
  const std::string out = "'" + file("o.pcd") + "'";
  const std::vector<std::string> bad = {
      "cube " + out,
      "sphere " + out + " -n 0",
      "sphere " + out + " -n -5",
      "sphere " + out + " -n abc",
      "sphere " + out + " -n 10x",
      "sphere " + out + " -n 1000000000000",
      "sphere " + out + " -n 2000000 -sampling blue",
      "sphere " + out + " -sampling gaussian",
      "sphere " + out + " -seed -1",
      "sphere " + out + " -nn 5",
      "sphere " + out + " -n",
      "sphere " + out + " -radius 0",
      "sphere " + out + " -angle 30",
      "torus " + out + " -major 0.3 -minor 0.5",
      "folded " + out + " -angle 180",
      "eight " + out + " -ratio 0",
      "noisy_sphere " + out + " -noise -0.1",
      "square " + out + " -side 1",
      "sphere",
      "sphere " + out + " extra",
      "sphere '" + file("o.txt") + "'",
  };
  for (const auto& args : bad) {
    SCOPED_TRACE(args);
    expectOneLineError(run(args));
  }
  EXPECT_TRUE(entries().empty()); // nothing written by any failing run
}

TEST_F(GenerateTool, UnwritableOutputLeavesNothingAndExistingOutputUntouched)
{
  expectOneLineError(run("sphere '" + file("missing/o.pcd") + "' -n 10"));
  expectOneLineError(run("sphere '" + file("missing/o.pcd") + "' -n 10 -quiet"));
  EXPECT_EQ(err_.find('\n'), err_.size() - 1) << err_; // -quiet: the error line only
  EXPECT_FALSE(fs::exists(file("missing")));
  // An existing output survives every failing run unchanged.
  ASSERT_EQ(run("sphere '" + file("keep.pcd") + "' -n 20 -quiet"), 0) << err_;
  const std::string before = readBytes(file("keep.pcd"));
  expectOneLineError(run("sphere '" + file("keep.pcd") + "' -n 0"));
  expectOneLineError(run("torus '" + file("keep.pcd") + "' -minor 2"));
  EXPECT_EQ(readBytes(file("keep.pcd")), before);
  // An output that is an existing directory is refused and left alone.
  fs::create_directory(file("d.pcd"));
  expectOneLineError(run("sphere '" + file("d.pcd") + "' -n 10"));
  EXPECT_TRUE(fs::is_directory(file("d.pcd")));
  EXPECT_EQ(entries(), (std::vector<std::string>{"d.pcd", "keep.pcd"}));
  // A successful run replaces the old output.
  ASSERT_EQ(run("sphere '" + file("keep.pcd") + "' -n 30 -quiet"), 0) << err_;
  pcl::PCLPointCloud2 c;
  std::string error;
  ASSERT_TRUE(loadCloud(file("keep.pcd"), c, error));
  EXPECT_EQ(pointCount(c), 30u);
}
