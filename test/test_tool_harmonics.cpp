/*
 * End-to-end tests of the harmonics tools: pcl_pbmh_harmonics, pcl_pbmh_laplacian, pcl_pbmh_filter
 * and pcl_pbmh_salient. Each test writes a small generated cloud, runs the executable from
 * $PCL_PBMH_TOOL_DIR and checks what it wrote against analytic results or the library itself,
 * and the failure convention: exit code 1, one line "Error: ...", outputs untouched.
 */
#include "../tools/tool_common.h"
#include "support/scratch_directory.h"

#include <gtest/gtest.h>

#include <pcl_pbmh/harmonic_basis.h>
#include <pcl_pbmh/point_laplacian.h>
#include <pcl_pbmh/radius_graph.h>
#include <pcl_pbmh/synthetic_shapes.h>

#include <pcl/io/pcd_io.h>

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <memory>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

namespace fs = std::filesystem;
using namespace pcl_pbmh::tools;

namespace {

const double kNaN = std::numeric_limits<double>::quiet_NaN();

class HarmonicsTools : public ::testing::Test
{
protected:
  void
  SetUp() override
  {
    const char* dir = std::getenv("PCL_PBMH_TOOL_DIR");
    if (dir == nullptr)
      GTEST_SKIP() << "PCL_PBMH_TOOL_DIR not set";
    tool_dir_ = dir;
    for (const char* t : {"pcl_pbmh_harmonics", "pcl_pbmh_laplacian", "pcl_pbmh_filter", "pcl_pbmh_salient"})
      if (!fs::exists(fs::path(tool_dir_) / t))
        GTEST_SKIP() << t << " not built in " << tool_dir_;
    scratch_ = std::make_unique<pcl_pbmh::test::ScratchDirectory>("harmonics_tools");
  }

  /// Run a tool with arguments; returns the exit code; stdout in out_, stderr in err_.
  /// `shell_setup` runs first in the same shell (e.g. "ulimit -v 450000;").
  int
  run(const std::string& tool, const std::string& args, const std::string& shell_setup = "")
  {
    const std::string out_file = file(".stdout.txt");
    const std::string err_file = file(".stderr.txt");
    const std::string cmd = shell_setup + "'" + (fs::path(tool_dir_) / tool).string() + "' " + args + " > '" +
                            out_file + "' 2> '" + err_file + "'";
    const int status = std::system(cmd.c_str());
    out_ = readBytes(out_file);
    err_ = readBytes(err_file);
    fs::remove(out_file);
    fs::remove(err_file);
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  }

  std::string
  file(const std::string& name) const
  {
    return scratch_->file(name);
  }
  /// Quoted path, for command lines.
  std::string
  q(const std::string& name) const
  {
    return "'" + file(name) + "'";
  }

  /// Directory entries, hidden temporaries included (a leftover ".x.pcd.tmpXXXXXX" would show).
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

  /// The failure convention: exit 1, the last line of stderr is "Error: ..." and it is the only
  /// "Error" (stage timings of finished stages may precede it when not -quiet).
  void
  expectOneLineError(int rc)
  {
    EXPECT_EQ(rc, 1) << err_;
    ASSERT_FALSE(err_.empty());
    EXPECT_EQ(err_.back(), '\n');
    const std::size_t start = err_.rfind('\n', err_.size() - 2);
    const std::string last = err_.substr(start == std::string::npos ? 0 : start + 1);
    EXPECT_EQ(last.rfind("Error: ", 0), 0u) << err_;
    EXPECT_EQ(err_.find("Error"), start == std::string::npos ? 0 : start + 1) << err_;
  }

  /// Write a generated shape as binary compressed PCD: x y z [normal_x normal_y normal_z curvature]
  /// u v; the points listed in nan_rows get NaN coordinates.
  void
  writeShape(const std::string& name, const pcl_pbmh::ShapeSample& shape, bool with_normals,
             const std::vector<int>& nan_rows = {}, double scale = 1.0)
  {
    pcl::PCLPointCloud2 c2;
    if (with_normals) {
      pcl::PointCloud<pcl::PointNormal> pn = shape.cloud;
      for (auto& p : pn)
        p.getVector3fMap() *= static_cast<float>(scale);
      for (int i : nan_rows)
        pn[i].x = pn[i].y = pn[i].z = std::numeric_limits<float>::quiet_NaN();
      pn.is_dense = nan_rows.empty();
      c2 = toCloud2(pn);
    }
    else {
      pcl::PointCloud<pcl::PointXYZ> xyz;
      for (const auto& p : shape.cloud)
        xyz.push_back(pcl::PointXYZ(static_cast<float>(scale * p.x), static_cast<float>(scale * p.y),
                                    static_cast<float>(scale * p.z)));
      for (int i : nan_rows)
        xyz[i].x = xyz[i].y = xyz[i].z = std::numeric_limits<float>::quiet_NaN();
      xyz.is_dense = nan_rows.empty();
      c2 = toCloud2(xyz);
    }
    std::string error;
    ASSERT_TRUE(appendFields(c2, {"u", "v"}, shape.uv.transpose(), pcl::PCLPointField::FLOAT32, error)) << error;
    ASSERT_EQ(pcl::io::savePCDFile(file(name), c2, Eigen::Vector4f::Zero(), Eigen::Quaternionf::Identity(), true),
              0);
  }

  pcl::PCLPointCloud2
  load(const std::string& name)
  {
    pcl::PCLPointCloud2 c;
    std::string error;
    EXPECT_TRUE(loadCloud(file(name), c, error)) << error;
    return c;
  }

  static std::vector<double>
  field(const pcl::PCLPointCloud2& c, const std::string& name)
  {
    std::vector<double> v;
    std::string error;
    EXPECT_TRUE(getFieldAsDouble(c, name, v, error)) << error;
    return v;
  }

  static std::vector<std::string>
  fieldNames(const pcl::PCLPointCloud2& c)
  {
    std::vector<std::string> names;
    for (const auto& f : c.fields)
      names.push_back(f.name);
    return names;
  }

  /// Eigenvalue file: the '#' header line and the rows of numbers.
  static void
  readEigenvalues(const std::string& path, std::string& header, std::vector<std::vector<double>>& rows)
  {
    std::ifstream is(path);
    std::string line;
    rows.clear();
    header.clear();
    while (std::getline(is, line)) {
      if (!line.empty() && line[0] == '#') {
        EXPECT_TRUE(header.empty()) << "more than one header line";
        header = line;
        continue;
      }
      std::istringstream ls(line);
      std::vector<double> row;
      std::string tok;
      while (ls >> tok)
        row.push_back(tok == "nan" || tok == "-nan" ? kNaN : std::stod(tok));
      rows.push_back(row);
    }
  }

  std::string tool_dir_, out_, err_;
  std::unique_ptr<pcl_pbmh::test::ScratchDirectory> scratch_;
};

/// |correlation| of f with its best least-squares fit a + b x + c y + d z.
double
linearFitCorrelation(const std::vector<double>& f, const Eigen::Matrix3Xd& p)
{
  const Eigen::Index n = p.cols();
  Eigen::MatrixXd A(n, 4);
  Eigen::VectorXd b(n);
  for (Eigen::Index i = 0; i < n; ++i) {
    A.row(i) << 1.0, p(0, i), p(1, i), p(2, i);
    b(i) = f[static_cast<std::size_t>(i)];
  }
  const Eigen::VectorXd fit = A * A.colPivHouseholderQr().solve(b);
  const Eigen::VectorXd bc = b.array() - b.mean(), fc = fit.array() - fit.mean();
  return std::abs(bc.dot(fc)) / (bc.norm() * fc.norm());
}

Eigen::Matrix3Xd
positionsOf(const pcl::PCLPointCloud2& c)
{
  Eigen::Matrix3Xd p;
  std::string error;
  EXPECT_TRUE(toMatrix3Xd(c, p, error)) << error;
  return p;
}

/// Matrix Market coordinate file, read independently of the tool (banner, comments, size line,
/// 1-based entries).
struct MatrixMarket
{
  std::string banner;
  long rows = 0, cols = 0, count = 0;
  std::vector<long> i, j;
  std::vector<double> v;
};

bool
readMatrixMarket(const std::string& path, MatrixMarket& m)
{
  std::ifstream is(path);
  if (!std::getline(is, m.banner))
    return false;
  std::string line;
  while (std::getline(is, line) && !line.empty() && line[0] == '%') {
  }
  std::istringstream size(line);
  if (!(size >> m.rows >> m.cols >> m.count))
    return false;
  long a, b;
  double x;
  while (is >> a >> b >> x) {
    m.i.push_back(a);
    m.j.push_back(b);
    m.v.push_back(x);
  }
  return static_cast<long>(m.v.size()) == m.count;
}

/// The library's operator of a PCD cloud with its normals, as the tools build it.
pcl_pbmh::LaplaceOperator
libraryOperator(const pcl::PCLPointCloud2& c, pcl_pbmh::OperatorType type)
{
  pcl::PointCloud<pcl::PointNormal>::Ptr pn(new pcl::PointCloud<pcl::PointNormal>);
  std::string error;
  EXPECT_TRUE(toPointNormal(c, *pn, error)) << error;
  pcl_pbmh::PointLaplacian<pcl::PointNormal, pcl::PointNormal> laplacian;
  laplacian.setInputCloud(pn);
  laplacian.setInputNormals(pn);
  laplacian.setOperatorType(type);
  pcl_pbmh::LaplaceOperator op;
  EXPECT_TRUE(laplacian.compute(op)) << laplacian.getLastError();
  return op;
}

} // namespace

// =================================================================================================
// pcl_pbmh_harmonics
// =================================================================================================

TEST_F(HarmonicsTools, HarmonicsOfTheSphere)
{
  writeShape("s.pcd", pcl_pbmh::makeSphere(1000, pcl_pbmh::Sampling::kFibonacci), true);
  ASSERT_EQ(run("pcl_pbmh_harmonics", q("s.pcd") + " " + q("h.pcd") + " -n 20 -eigenvalues " + q("ev.txt") +
                                          " -basis " + q("b.pbmh")),
            0)
      << err_;
  // Reports t, delta, h, nonzeros per row, components, eigenvalues and stage timings.
  for (const char* s : {"t ", "delta ", "h ", "nonzeros per row", "components 1", "eigenvalues (extrapolated)"})
    EXPECT_NE(out_.find(s), std::string::npos) << s << "\n" << out_;
  for (const char* s : {"load: ", "areas (kNN, normals, cells): ", "assembly: ", "eigen iterations: ", "save: "})
    EXPECT_NE(err_.find(s), std::string::npos) << s << "\n" << err_;

  const pcl::PCLPointCloud2 in = load("s.pcd"), out = load("h.pcd");
  EXPECT_NE(readBytes(file("h.pcd")).find("DATA binary_compressed"), std::string::npos);
  // Input fields first, in their order, then h0..h15 (the default 16 of 20), float, COUNT 1.
  std::vector<std::string> expected = fieldNames(in);
  for (int i = 0; i < 16; ++i)
    expected.push_back("h" + std::to_string(i));
  EXPECT_EQ(fieldNames(out), expected);
  for (const auto& f : out.fields)
    if (f.name[0] == 'h') {
      EXPECT_EQ(f.datatype, pcl::PCLPointField::FLOAT32);
      EXPECT_EQ(f.count, 1u);
    }
  EXPECT_EQ(field(out, "u"), field(in, "u")); // input fields survive unchanged

  // h0 is constant, h1 (l = 1 on the sphere) is a linear function of x, y, z.
  const Eigen::Matrix3Xd p = positionsOf(in);
  const std::vector<double> h0 = field(out, "h0"), h1 = field(out, "h1");
  const auto [lo, hi] = std::minmax_element(h0.begin(), h0.end());
  EXPECT_LT(*hi - *lo, 1e-5 * std::abs(*hi));
  EXPECT_GT(linearFitCorrelation(h1, p), 0.99);
  for (int i = 1; i <= 3; ++i)
    EXPECT_GT(linearFitCorrelation(field(out, "h" + std::to_string(i)), p), 0.99) << i;

  // Eigenvalue file: one header line naming the columns, 20 rows of 4 columns, ascending raw values,
  // first ~0, then the analytic l (l + 1): 2 (x3), 6 (x5), 12 (x7).
  std::string header;
  std::vector<std::vector<double>> ev;
  readEigenvalues(file("ev.txt"), header, ev);
  EXPECT_EQ(header, "# reported(extrapolated) raw corrected extrapolated");
  ASSERT_EQ(ev.size(), 20u);
  for (std::size_t i = 0; i < ev.size(); ++i) {
    ASSERT_EQ(ev[i].size(), 4u) << i;
    EXPECT_EQ(ev[i][0], ev[i][3]) << i; // reported = extrapolated here
    if (i > 0) {
      EXPECT_LE(ev[i - 1][1], ev[i][1]) << i;
    }
  }
  EXPECT_LT(std::abs(ev[0][0]), 1e-8);
  for (int i = 1; i <= 3; ++i)
    EXPECT_NEAR(ev[i][0], 2.0, 0.02) << i;
  for (int i = 4; i <= 8; ++i)
    EXPECT_NEAR(ev[i][0], 6.0, 0.06) << i;
  for (int i = 9; i <= 15; ++i)
    EXPECT_NEAR(ev[i][0], 12.0, 0.15) << i;

  // The basis file: the same functions (fields are floats), M-orthonormal, sized for this cloud.
  pcl_pbmh::HarmonicBasis basis;
  std::string error;
  ASSERT_TRUE(pcl_pbmh::loadHarmonicBasis(file("b.pbmh"), basis, error)) << error;
  EXPECT_EQ(basis.size(), 20);
  EXPECT_EQ(basis.cloud_size, 1000);
  const Eigen::MatrixXd gram = basis.vectors.transpose() * basis.mass.asDiagonal() * basis.vectors;
  EXPECT_LT((gram - Eigen::MatrixXd::Identity(20, 20)).cwiseAbs().maxCoeff(), 1e-8);
  for (int i = 0; i < 16; ++i) {
    const std::vector<double> hi_field = field(out, "h" + std::to_string(i));
    for (int r = 0; r < 1000; r += 37)
      ASSERT_EQ(static_cast<float>(basis.vectors(r, i)), static_cast<float>(hi_field[r]));
  }
  for (int i = 0; i < 20; ++i)
    EXPECT_EQ(basis.eigenvalues(i), ev[i][1]); // 17 digits: exact round trip

  // -load_basis writes the same fields without computing; -report picks the first column.
  ASSERT_EQ(run("pcl_pbmh_harmonics", q("s.pcd") + " " + q("h2.pcd") + " -load_basis " + q("b.pbmh") +
                                          " -fields 5 -report raw -eigenvalues " + q("ev2.txt") + " -quiet"),
            0)
      << err_;
  EXPECT_EQ(err_, "");
  EXPECT_EQ(out_, "");
  const pcl::PCLPointCloud2 out2 = load("h2.pcd");
  EXPECT_EQ(fieldNames(out2).back(), "h4");
  EXPECT_FALSE(hasField(out2, "h5"));
  EXPECT_EQ(field(out2, "h3"), field(out, "h3"));
  std::vector<std::vector<double>> ev2;
  readEigenvalues(file("ev2.txt"), header, ev2);
  EXPECT_EQ(header, "# reported(raw) raw corrected extrapolated");
  ASSERT_EQ(ev2.size(), 20u);
  for (std::size_t i = 0; i < ev2.size(); ++i)
    EXPECT_EQ(ev2[i][0], ev[i][1]);
}

TEST_F(HarmonicsTools, NonFinitePointsGetNaNAndAllFields)
{
  // No normals in the file (PCA normals are estimated), a few NaN points.
  const std::vector<int> nan_rows = {0, 17, 400, 799};
  writeShape("s.pcd", pcl_pbmh::makeSphere(800, pcl_pbmh::Sampling::kRandom, 3), false, nan_rows);
  ASSERT_EQ(run("pcl_pbmh_harmonics", q("s.pcd") + " " + q("h.pcd") + " -n 12 -fields all -ascii -quiet"), 0)
      << err_;
  EXPECT_NE(readBytes(file("h.pcd")).find("DATA ascii"), std::string::npos);
  const pcl::PCLPointCloud2 out = load("h.pcd");
  EXPECT_EQ(pointCount(out), 800u);
  EXPECT_TRUE(hasField(out, "h11"));
  EXPECT_FALSE(hasField(out, "h12"));
  for (int i = 0; i < 12; ++i) {
    const std::vector<double> h = field(out, "h" + std::to_string(i));
    for (int r = 0; r < 800; ++r) {
      const bool nan_row = std::find(nan_rows.begin(), nan_rows.end(), r) != nan_rows.end();
      ASSERT_EQ(std::isnan(h[r]), nan_row) << "h" << i << " row " << r;
    }
  }
  // h1 is still ~linear over the finite points.
  Eigen::Matrix3Xd p = positionsOf(out);
  std::vector<double> h1 = field(out, "h1"), h1_finite;
  Eigen::Matrix3Xd pf(3, 800 - static_cast<Eigen::Index>(nan_rows.size()));
  Eigen::Index c = 0;
  for (int r = 0; r < 800; ++r)
    if (p.col(r).allFinite()) {
      pf.col(c++) = p.col(r);
      h1_finite.push_back(h1[r]);
    }
  EXPECT_GT(linearFitCorrelation(h1_finite, pf), 0.98);

  // A basis computed with NaN rows does not fit the same cloud without them (same size).
  ASSERT_EQ(run("pcl_pbmh_harmonics", q("s.pcd") + " " + q("h.pcd") + " -n 4 -basis " + q("b.pbmh") + " -quiet"),
            0)
      << err_;
  writeShape("dense.pcd", pcl_pbmh::makeSphere(800, pcl_pbmh::Sampling::kRandom, 3), false);
  expectOneLineError(
      run("pcl_pbmh_harmonics", q("dense.pcd") + " " + q("o.pcd") + " -load_basis " + q("b.pbmh")));
  EXPECT_NE(err_.find("not the finite points"), std::string::npos) << err_;
  EXPECT_FALSE(fs::exists(file("o.pcd")));
}

TEST_F(HarmonicsTools, DisconnectedComponentsWarnAndHaveZeroEigenvalues)
{
  // Two unit spheres 10 apart: two components, two zero eigenvalues.
  auto a = pcl_pbmh::makeSphere(500, pcl_pbmh::Sampling::kFibonacci);
  const auto b = pcl_pbmh::makeSphere(500, pcl_pbmh::Sampling::kFibonacci);
  for (std::size_t i = 0; i < b.cloud.size(); ++i) {
    pcl::PointNormal p = b.cloud[i];
    p.x += 10.0f;
    a.cloud.push_back(p);
  }
  Eigen::Matrix2Xd uv(2, 1000);
  uv << a.uv, b.uv;
  a.uv = uv;
  writeShape("two.pcd", a, true);
  ASSERT_EQ(run("pcl_pbmh_harmonics", q("two.pcd") + " " + q("h.pcd") + " -n 6 -eigenvalues " + q("ev.txt")), 0)
      << err_;
  EXPECT_NE(out_.find("components 2"), std::string::npos) << out_;
  EXPECT_NE((out_ + err_).find("2 disconnected components"), std::string::npos) << out_ << err_;
  std::string header;
  std::vector<std::vector<double>> ev;
  readEigenvalues(file("ev.txt"), header, ev);
  ASSERT_EQ(ev.size(), 6u);
  EXPECT_LT(std::abs(ev[0][1]), 1e-8);
  EXPECT_LT(std::abs(ev[1][1]), 1e-8);
  EXPECT_GT(ev[2][1], 1.0);
  // h0 and h1 are constant on each sphere (any combination of the two indicator functions).
  const pcl::PCLPointCloud2 out = load("h.pcd");
  for (const char* name : {"h0", "h1"}) {
    const std::vector<double> h = field(out, name);
    const auto [min_all, max_all] = std::minmax_element(h.begin(), h.end());
    const double scale = std::max(std::abs(*min_all), std::abs(*max_all));
    EXPECT_GT(scale, 0.0);
    for (int part = 0; part < 2; ++part) {
      const auto [lo, hi] = std::minmax_element(h.begin() + 500 * part, h.begin() + 500 * (part + 1));
      EXPECT_LE(*hi - *lo, 1e-4 * scale) << name << " part " << part;
    }
  }
}

TEST_F(HarmonicsTools, HarmonicsFailurePaths)
{
  writeShape("s.pcd", pcl_pbmh::makeSphere(300, pcl_pbmh::Sampling::kFibonacci), true);
  writeShape("other.pcd", pcl_pbmh::makeSphere(299, pcl_pbmh::Sampling::kFibonacci), true);
  ASSERT_EQ(run("pcl_pbmh_harmonics", q("s.pcd") + " " + q("keep.pcd") + " -n 5 -basis " + q("b.pbmh") + " -quiet"),
            0)
      << err_;
  const std::string kept = readBytes(file("keep.pcd"));
  const std::string input = readBytes(file("s.pcd"));

  // Damaged inputs.
  std::ofstream(file("garbage.pcd")) << "this is not a point cloud\n";
  std::ofstream(file("truncated.pcd"), std::ios::binary) << input.substr(0, input.size() / 2);
  {
    pcl::PointCloud<pcl::Normal> normals_only;
    normals_only.push_back(pcl::Normal(0, 0, 1));
    pcl::io::savePCDFileBinary(file("noxyz.pcd"), normals_only);
    std::ofstream(file("empty.pcd"))
        << "# .PCD v0.7\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 0\nHEIGHT 1\n"
           "VIEWPOINT 0 0 0 1 0 0 0\nPOINTS 0\nDATA ascii\n";
  }
  std::ofstream(file("bad.pbmh"), std::ios::binary) << "PBMHBAS1 but then nothing sensible";

  const std::string o = " " + q("keep.pcd");
  const std::vector<std::string> bad = {
      q("missing.pcd") + o,
      q("garbage.pcd") + o,
      q("truncated.pcd") + o,
      q("noxyz.pcd") + o,
      q("empty.pcd") + o,
      q("s.pcd") + " " + q("s.pcd"),                       // output == input
      q("s.pcd") + " " + q("nodir/o.pcd"),                 // output directory missing
      q("s.pcd") + o + " -n abc",
      q("s.pcd") + o + " -n 0",
      q("s.pcd") + o + " -n 301",                          // more bases than points
      q("s.pcd") + o + " -n 1e3",
      q("s.pcd") + o + " -fields x",
      q("s.pcd") + o + " -n 5 -fields 6",                  // more fields than bases
      q("s.pcd") + o + " -t -1",
      q("s.pcd") + o + " -t 0.01x",
      q("s.pcd") + o + " -delta 0.1",                      // -delta without -t
      q("s.pcd") + o + " -t 0.01 -t_factor 1",
      q("s.pcd") + o + " -threads 1.5",
      q("s.pcd") + o + " -operator belkin",
      q("s.pcd") + o + " -operator cotan",
      q("s.pcd") + o + " -report best",
      q("s.pcd") + o + " -memory_limit -1",
      q("s.pcd") + o + " -n 5 -memory_limit 0.000001",     // refused with the estimate
      q("s.pcd") + o + " -nn 5",
      q("s.pcd") + o + " -n",
      q("s.pcd"),
      q("s.pcd") + o + " extra.pcd",
      q("s.pcd") + " " + q("o.txt"),
      q("s.pcd") + o + " -eigenvalues " + q("s.pcd"),      // an output over the input
      q("s.pcd") + o + " -basis " + q("keep.pcd"),         // two outputs on one file
      q("s.pcd") + o + " -load_basis " + q("b.pbmh") + " -n 5",
      q("s.pcd") + o + " -load_basis " + q("missing.pbmh"),
      q("s.pcd") + o + " -load_basis " + q("bad.pbmh"),
      q("other.pcd") + o + " -load_basis " + q("b.pbmh"),  // basis of another cloud size
      q("s.pcd") + o + " -load_basis " + q("b.pbmh") + " -fields 6",
      q("s.pcd") + o + " -local_t -t 0.01",                 // an explicit t is one t
  };
  for (const auto& args : bad) {
    SCOPED_TRACE(args);
    expectOneLineError(run("pcl_pbmh_harmonics", args));
    EXPECT_EQ(readBytes(file("keep.pcd")), kept); // outputs untouched
  }
  EXPECT_EQ(readBytes(file("s.pcd")), input);
  EXPECT_FALSE(fs::exists(file("o.txt")));
  // The messages say what is wrong.
  run("pcl_pbmh_harmonics", q("s.pcd") + o + " -n 5 -memory_limit 0.000001");
  EXPECT_NE(err_.find("needs about"), std::string::npos) << err_;
  run("pcl_pbmh_harmonics", q("s.pcd") + o + " -operator belkin");
  EXPECT_NE(err_.find("not symmetric"), std::string::npos) << err_;
  run("pcl_pbmh_harmonics", q("other.pcd") + o + " -load_basis " + q("b.pbmh"));
  EXPECT_NE(err_.find("300 points"), std::string::npos) << err_;
  // -quiet: the error line only.
  expectOneLineError(run("pcl_pbmh_harmonics", q("missing.pcd") + o + " -quiet"));
  EXPECT_EQ(err_.find('\n'), err_.size() - 1) << err_;
  // Nothing but the expected files (no temporaries left behind).
  EXPECT_EQ(entries(), (std::vector<std::string>{"b.pbmh", "bad.pbmh", "empty.pcd", "garbage.pcd", "keep.pcd",
                                                 "noxyz.pcd", "other.pcd", "s.pcd", "truncated.pcd"}));
}

TEST_F(HarmonicsTools, OptionsBeyondTheComputedBasisFailBeforeAnyWork)
{
  // A computed basis has exactly -n functions: asking for more fails at once (no stage ran, so no
  // "load:" timing line), with a message that names -n, instead of after the eigen solve.
  writeShape("s.pcd", pcl_pbmh::makeSphere(300, pcl_pbmh::Sampling::kFibonacci), true);
  const std::string o = " " + q("o.pcd");
  const std::vector<std::pair<std::string, std::string>> bad = {
      {"pcl_pbmh_harmonics", q("s.pcd") + o + " -n 10 -fields 20"},
      {"pcl_pbmh_filter", q("s.pcd") + o + " -n 10 -keep 50"},
      {"pcl_pbmh_filter", q("s.pcd") + o + " -n 10 -filter enhance -band 20,30"},
      {"pcl_pbmh_salient", q("s.pcd") + o + " -n 2"},
      {"pcl_pbmh_salient", q("s.pcd") + o + " -n 10 -first 9"},
  };
  for (const auto& [tool, args] : bad) {
    SCOPED_TRACE(tool + " " + args);
    expectOneLineError(run(tool, args));
    EXPECT_NE(err_.find("-n"), std::string::npos) << err_;
    EXPECT_EQ(err_.find("load:"), std::string::npos) << err_;
  }
  // salient's message says which of -first and -last the user gave and which are defaults.
  expectOneLineError(run("pcl_pbmh_salient", q("s.pcd") + o + " -n 10 -first 9"));
  EXPECT_NE(err_.find("-first 9 and -last 9 (the default) need 1 <= FIRST < LAST < 10"), std::string::npos) << err_;
  expectOneLineError(run("pcl_pbmh_salient", q("s.pcd") + o + " -n 2"));
  EXPECT_NE(err_.find("-first 1 (the default) and -last 1 (the default) need"), std::string::npos) << err_;
  EXPECT_FALSE(fs::exists(file("o.pcd")));
}

// PCL's point types hold x, y, z as float. Double coordinates beyond float's range are refused
// with a one-line reason (they became inf, "no finite point", or subnormal, inf eigenvector
// fields). Double coordinates far from the origin keep their precision: the tools subtract
// floatOrigin() before the float cast, so a georeferenced cloud gives the eigenvalues of the same
// cloud at the origin (1,000-point unit sphere at |p| = 1e6: before, lambda_1 2.9 % off). A file that itself
// stores float coordinates far away is rounded before the tools see it: a warning (h = 0.112; at
// |p| = 1e5 float's quantum is 0.0078, 7 % of h; at 1e3 it is 6e-5, 0.05 %).
TEST_F(HarmonicsTools, FarCoordinatesKeepTheirPrecisionOrAreWarned)
{
  const pcl_pbmh::ShapeSample sphere = pcl_pbmh::makeSphere(1000, pcl_pbmh::Sampling::kFibonacci);
  const auto write = [&](const std::string& name, double offset, double scale, int bytes) {
    std::ofstream out(file(name));
    out << "# .PCD v0.7\nVERSION 0.7\nFIELDS x y z\nSIZE " << bytes << ' ' << bytes << ' ' << bytes
        << "\nTYPE F F F\nCOUNT 1 1 1\nWIDTH " << sphere.cloud.size() << "\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS "
        << sphere.cloud.size() << "\nDATA ascii\n";
    out.precision(17);
    for (const auto& p : sphere.cloud)
      out << p.x * scale + offset << ' ' << p.y * scale - offset << ' ' << p.z * scale + offset << '\n';
  };
  write("huge.pcd", 0.0, 1e40, 8);
  write("tiny.pcd", 0.0, 1e-40, 8);
  for (const char* name : {"huge.pcd", "tiny.pcd"}) {
    SCOPED_TRACE(name);
    expectOneLineError(run("pcl_pbmh_harmonics", q(name) + " " + q("o.pcd") + " -n 4"));
    EXPECT_NE(err_.find("outside the range of float"), std::string::npos) << err_;
    EXPECT_NE(err_.find("rescale the cloud"), std::string::npos) << err_;
  }
  EXPECT_FALSE(fs::exists(file("o.pcd")));

  const auto eigenvalues = [&](const std::string& name) {
    EXPECT_EQ(run("pcl_pbmh_harmonics", q(name) + " " + q("o.pcd") + " -n 9 -fields 0 -eigenvalues " + q("ev.txt")), 0)
        << err_;
    std::string header;
    std::vector<std::vector<double>> rows; // reported, raw, corrected, extrapolated
    readEigenvalues(file("ev.txt"), header, rows);
    return rows;
  };
  write("centred.pcd", 0.0, 1.0, 8);
  const std::vector<std::vector<double>> centred = eigenvalues("centred.pcd");
  ASSERT_EQ(centred.size(), 9u);
  // 1e6 + 0.3 is no multiple of the origin's grid (g = 2): the float values differ from the
  // centred cloud's in their last bit, hence 1e-5, not equality; every column is compared (the
  // extrapolated ones re-assemble the operator from the positions, origin added back).
  for (const double offset : {1e6, 1e6 + 0.3, 3.3e7}) {
    SCOPED_TRACE(offset);
    write("far.pcd", offset, 1.0, 8);
    const std::vector<std::vector<double>> far = eigenvalues("far.pcd");
    ASSERT_EQ(far.size(), 9u);
    for (std::size_t k = 1; k < far.size(); ++k) {
      ASSERT_EQ(far[k].size(), 4u) << k;
      for (std::size_t c = 0; c < 4; ++c)
        EXPECT_NEAR(far[k][c], centred[k][c], 1e-5 * centred[k][c]) << k << " column " << c;
    }
    EXPECT_EQ(err_.find("as float"), std::string::npos) << err_;
  }
  // Subnormal round-off in a unit-sized cloud (|v| < 1.2e-38 where 0 was meant) is below float's
  // quantum at the cloud's size: it is stored as 0, not refused (before: "rescale the cloud",
  // which could not help). The whole cloud at 1e-40 (tiny.pcd above) is still refused.
  const auto write_with_zeros = [&](const std::string& name, double zero_x, double zero_y) {
    std::ofstream out(file(name));
    out << "# .PCD v0.7\nVERSION 0.7\nFIELDS x y z\nSIZE 8 8 8\nTYPE F F F\nCOUNT 1 1 1\nWIDTH "
        << sphere.cloud.size() << "\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS " << sphere.cloud.size()
        << "\nDATA ascii\n";
    out.precision(17);
    for (std::size_t i = 0; i < sphere.cloud.size(); ++i) {
      const auto& p = sphere.cloud[i];
      out << (i == 0 ? zero_x : p.x) << ' ' << (i == 1 ? zero_y : p.y) << ' ' << p.z << '\n';
    }
  };
  write_with_zeros("zeros.pcd", 0.0, 0.0);
  write_with_zeros("round_off.pcd", 1e-40, -3e-39);
  const std::vector<std::vector<double>> zeros = eigenvalues("zeros.pcd");
  const std::vector<std::vector<double>> round_off = eigenvalues("round_off.pcd");
  EXPECT_EQ(round_off, zeros);
  EXPECT_EQ(err_.find("outside the range of float"), std::string::npos) << err_;

  write("far_float.pcd", 1e5, 1.0, 4);
  ASSERT_EQ(run("pcl_pbmh_harmonics", q("far_float.pcd") + " " + q("o.pcd") + " -n 4"), 0) << err_;
  EXPECT_NE(err_.find("are stored in the file as float, to 0.00781, 7 % of the point spacing"), std::string::npos)
      << err_;
  write("near_float.pcd", 1e3, 1.0, 4);
  ASSERT_EQ(run("pcl_pbmh_harmonics", q("near_float.pcd") + " " + q("o.pcd") + " -n 4"), 0) << err_;
  EXPECT_EQ(err_.find("as float"), std::string::npos) << err_;
}

// More bases than finite points: the message says whether -n was given or is the default
// (salient's default is -last + 1 = 11; before, "option -n: 11 bases asked" for an -n nobody gave).
TEST_F(HarmonicsTools, TooManyBasesNameTheDefault)
{
  writeShape("ten.pcd", pcl_pbmh::makeSphere(10, pcl_pbmh::Sampling::kFibonacci), false);
  expectOneLineError(run("pcl_pbmh_salient", q("ten.pcd") + " " + q("o.pcd")));
  EXPECT_NE(err_.find("option -n: 11 (the default) bases asked, the cloud has only 10 finite points"),
            std::string::npos)
      << err_;
  expectOneLineError(run("pcl_pbmh_harmonics", q("ten.pcd") + " " + q("o.pcd")));
  EXPECT_NE(err_.find("option -n: 100 (the default) bases asked"), std::string::npos) << err_;
  expectOneLineError(run("pcl_pbmh_harmonics", q("ten.pcd") + " " + q("o.pcd") + " -n 12"));
  EXPECT_NE(err_.find("option -n: 12 bases asked, the cloud has only 10 finite points"), std::string::npos) << err_;
  EXPECT_FALSE(fs::exists(file("o.pcd")));
}

// Unusable normals in the file (zero or NaN) are re-estimated by PCA, and the summary says so
// instead of "normals from the input" (the eigenvalues were right, the line was not: found by a
// sweep of real-scan inputs). Usable normals: the plain line.
TEST_F(HarmonicsTools, ReestimatedInputNormalsAreCounted)
{
  pcl_pbmh::ShapeSample sphere = pcl_pbmh::makeSphere(1000, pcl_pbmh::Sampling::kFibonacci);
  writeShape("given.pcd", sphere, true);
  for (std::size_t i = 0; i < sphere.cloud.size(); ++i) {
    auto& p = sphere.cloud[i];
    p.normal_x = p.normal_y = p.normal_z = i < 100 ? std::numeric_limits<float>::quiet_NaN() : 0.0f;
  }
  writeShape("zero.pcd", sphere, true);
  ASSERT_EQ(run("pcl_pbmh_laplacian", q("zero.pcd")), 0) << err_;
  EXPECT_NE(out_.find("normals from the input (1000 of them re-estimated by PCA: zero or non-finite there)"),
            std::string::npos)
      << out_;
  ASSERT_EQ(run("pcl_pbmh_harmonics", q("zero.pcd") + " " + q("o.pcd") + " -n 4"), 0) << err_;
  EXPECT_NE(out_.find("normals from the input (1000 of them re-estimated"), std::string::npos) << out_;
  ASSERT_EQ(run("pcl_pbmh_laplacian", q("given.pcd")), 0) << err_;
  EXPECT_NE(out_.find("normals from the input\n"), std::string::npos) << out_;
}

// A cylinder scanned in rings (600 around x 61 along, 6.4x denser around than along): the moment
// test's t (1.01 h^2) leaves the kernel's second moment 2 % short, and lambda_1 (along the axis)
// 8.8 % low; the tools say that t was raised, and the laplacian tool lists what the rule measured.
// The Fibonacci sphere has no coarse direction: no such line.
TEST_F(HarmonicsTools, RaisedHeatTimeForScanLinesIsReported)
{
  writeShape("rings.pcd", pcl_pbmh::makeCylinder(600, 61), true);
  writeShape("sphere.pcd", pcl_pbmh::makeSphere(2000, pcl_pbmh::Sampling::kFibonacci), true);
  ASSERT_EQ(run("pcl_pbmh_laplacian", q("rings.pcd")), 0) << err_;
  EXPECT_NE(out_.find("heat time raised for directional aliasing"), std::string::npos) << out_;
  EXPECT_NE(out_.find("heat time candidates (t / h^2: moment error 90 %, median second-moment error): 1: "),
            std::string::npos)
      << out_;
  ASSERT_EQ(run("pcl_pbmh_harmonics", q("rings.pcd") + " " + q("o.pcd") + " -n 3"), 0) << err_;
  EXPECT_NE(out_.find("heat time raised for directional aliasing"), std::string::npos) << out_;
  ASSERT_EQ(run("pcl_pbmh_laplacian", q("sphere.pcd")), 0) << err_;
  EXPECT_EQ(out_.find("directional aliasing"), std::string::npos) << out_;
  ASSERT_EQ(run("pcl_pbmh_laplacian", q("rings.pcd") + " -t_factor 1"), 0) << err_;
  EXPECT_EQ(out_.find("heat time candidates"), std::string::npos) << "only the automatic rule measures candidates";
}

TEST_F(HarmonicsTools, SparseCloudsWarnThatTheKernelWidthMatters)
{
  // 300 random points on the unit sphere: lambda_1 = 1.89 raw and 2.39 extrapolated against the
  // exact 2; the tool says so. 2,000 Fibonacci points: no such warning.
  writeShape("sparse.pcd", pcl_pbmh::makeSphere(300, pcl_pbmh::Sampling::kRandom, 1), false);
  writeShape("dense.pcd", pcl_pbmh::makeSphere(2000, pcl_pbmh::Sampling::kFibonacci), false);
  ASSERT_EQ(run("pcl_pbmh_harmonics", q("sparse.pcd") + " " + q("o.pcd") + " -n 6"), 0) << err_;
  EXPECT_NE(err_.find("sparse for its curvature"), std::string::npos) << err_;
  ASSERT_EQ(run("pcl_pbmh_filter", q("sparse.pcd") + " " + q("f.pcd") + " -n 6"), 0) << err_;
  EXPECT_NE(err_.find("sparse for its curvature"), std::string::npos) << err_;
  ASSERT_EQ(run("pcl_pbmh_harmonics", q("sparse.pcd") + " " + q("o.pcd") + " -n 6 -quiet"), 0) << err_;
  EXPECT_TRUE(err_.empty()) << err_;
  ASSERT_EQ(run("pcl_pbmh_harmonics", q("dense.pcd") + " " + q("o.pcd") + " -n 6"), 0) << err_;
  EXPECT_EQ(err_.find("sparse for its curvature"), std::string::npos) << err_;
  // The same change caused by the user's own wide kernel (t = 1 on the unit sphere, ~200 h^2:
  // lambda_1 = 0.33) names the kernel, not the sampling.
  ASSERT_EQ(run("pcl_pbmh_harmonics", q("dense.pcd") + " " + q("o.pcd") + " -n 6 -t 1"), 0) << err_;
  EXPECT_NE(err_.find("the kernel is wide for the sampling"), std::string::npos) << err_;
  EXPECT_EQ(err_.find("more points help"), std::string::npos) << err_;
}

// A thin torus (tube radius 0.05) with 16 points around the tube: sqrt(t) kappa_max = 0.38 at the
// median, eigenvalues 3.6-8.4 % off, and the lambda_1 change (the warning above) stays under 5 %;
// the curvature warning says so, and the laplacian tool prints the measure. With 24 points around
// (0.26, 0.1-0.5 % off), a 4,000-point Fibonacci sphere (0.056) and a 1,000-point random sphere
// (0.19): no warning.
TEST_F(HarmonicsTools, KernelsWideAgainstTheCurvatureAreWarned)
{
  writeShape("thin.pcd", pcl_pbmh::makeTorus(5120, pcl_pbmh::Sampling::kFibonacci, 1, 1.0, 0.05), false);
  ASSERT_EQ(run("pcl_pbmh_harmonics", q("thin.pcd") + " " + q("o.pcd") + " -n 6"), 0) << err_;
  EXPECT_NE(err_.find("the surface curves faster than the heat kernel resolves: sqrt(t) x curvature is 0.38"),
            std::string::npos)
      << err_;
  ASSERT_EQ(run("pcl_pbmh_laplacian", q("thin.pcd")), 0) << err_;
  EXPECT_NE(out_.find("sqrt(t) x curvature: median 0.377"), std::string::npos) << out_;
  EXPECT_NE(err_.find("curves faster"), std::string::npos) << err_;
  writeShape("resolved.pcd", pcl_pbmh::makeTorus(11520, pcl_pbmh::Sampling::kFibonacci, 1, 1.0, 0.05), false);
  writeShape("fibonacci.pcd", pcl_pbmh::makeSphere(4000, pcl_pbmh::Sampling::kFibonacci), false);
  writeShape("random.pcd", pcl_pbmh::makeSphere(1000, pcl_pbmh::Sampling::kRandom, 1), false);
  for (const char* name : {"resolved.pcd", "fibonacci.pcd", "random.pcd"}) {
    SCOPED_TRACE(name);
    ASSERT_EQ(run("pcl_pbmh_laplacian", q(name)), 0) << err_;
    EXPECT_EQ(err_.find("curves faster"), std::string::npos) << err_;
    EXPECT_NE(out_.find("sqrt(t) x curvature: median 0."), std::string::npos) << out_;
  }
  // Graph Laplacians have no heat time: nothing measured, nothing printed.
  ASSERT_EQ(run("pcl_pbmh_laplacian", q("thin.pcd") + " -operator kirchhoff"), 0) << err_;
  EXPECT_EQ(out_.find("curvature"), std::string::npos) << out_;
  EXPECT_EQ(err_.find("curves faster"), std::string::npos) << err_;
}

// 2,000 exactly collinear points: no cell is a valid Voronoi cell, so the numbers printed describe
// the substitute areas, not a surface; the tools that build an operator say so. A sphere does not
// get the warning.
TEST_F(HarmonicsTools, CloudsThatAreNoSurfaceAreWarned)
{
  {
    std::ofstream out(file("line.pcd"));
    out << "# .PCD v0.7\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 2000\nHEIGHT 1\n"
           "VIEWPOINT 0 0 0 1 0 0 0\nPOINTS 2000\nDATA ascii\n";
    for (int i = 0; i < 2000; ++i)
      out << i * 0.001 << " 0 0\n";
  }
  for (const char* tool : {"pcl_pbmh_harmonics", "pcl_pbmh_laplacian"}) {
    SCOPED_TRACE(tool);
    run(tool, q("line.pcd") + (std::string(tool) == "pcl_pbmh_harmonics" ? " " + q("o.pcd") + " -n 4" : ""));
    EXPECT_NE(err_.find("of 2000 cells are not valid Voronoi cells"), std::string::npos) << err_;
    EXPECT_NE(err_.find("does not look like a sampled surface"), std::string::npos) << err_;
  }
  writeShape("s.pcd", pcl_pbmh::makeSphere(1000, pcl_pbmh::Sampling::kFibonacci), false);
  ASSERT_EQ(run("pcl_pbmh_laplacian", q("s.pcd")), 0) << err_;
  EXPECT_EQ(err_.find("valid Voronoi cells"), std::string::npos) << err_;
}

TEST_F(HarmonicsTools, UnwritableDirectory)
{
  if (::geteuid() == 0)
    GTEST_SKIP() << "root ignores directory permissions";
  writeShape("s.pcd", pcl_pbmh::makeSphere(200, pcl_pbmh::Sampling::kFibonacci), true);
  fs::create_directory(file("ro"));
  fs::permissions(file("ro"), fs::perms::owner_read | fs::perms::owner_exec);
  expectOneLineError(run("pcl_pbmh_harmonics", q("s.pcd") + " " + q("ro/o.pcd") + " -n 4"));
  expectOneLineError(run("pcl_pbmh_laplacian", q("s.pcd") + " -stiffness " + q("ro/S.mtx")));
  expectOneLineError(run("pcl_pbmh_filter", q("s.pcd") + " " + q("ro/o.pcd") + " -n 4"));
  expectOneLineError(run("pcl_pbmh_salient", q("s.pcd") + " " + q("ro/o.pcd") + " -n 4"));
  fs::permissions(file("ro"), fs::perms::owner_all);
  EXPECT_TRUE(fs::is_empty(file("ro")));
}

TEST_F(HarmonicsTools, HelpShowsDefaults)
{
  for (const char* tool : {"pcl_pbmh_harmonics", "pcl_pbmh_laplacian", "pcl_pbmh_filter", "pcl_pbmh_salient"}) {
    SCOPED_TRACE(tool);
    EXPECT_EQ(run(tool, "-h"), 0);
    EXPECT_NE(out_.find("Usage:"), std::string::npos) << out_;
    EXPECT_NE(out_.find("-quiet"), std::string::npos);
    EXPECT_TRUE(entries().empty());
  }
  run("pcl_pbmh_harmonics", "--help");
  EXPECT_NE(out_.find("[100]"), std::string::npos) << out_;
  EXPECT_NE(out_.find("80% of the memory this process can get"), std::string::npos) << out_;
}

// =================================================================================================
// pcl_pbmh_laplacian
// =================================================================================================

// -local_t builds the operator with a local heat time and says so (range of rho); without it no
// such line is printed (one t, the default).
TEST_F(HarmonicsTools, LaplacianLocalHeatTimeIsReported)
{
  writeShape("s.pcd", pcl_pbmh::makeSphere(1500, pcl_pbmh::Sampling::kNonUniform), false);
  ASSERT_EQ(run("pcl_pbmh_laplacian", q("s.pcd") + " -local_t"), 0) << err_;
  EXPECT_NE(out_.find("local heat time: t_i = t rho_i, rho "), std::string::npos) << out_;
  ASSERT_EQ(run("pcl_pbmh_laplacian", q("s.pcd")), 0) << err_;
  EXPECT_EQ(out_.find("local heat time"), std::string::npos) << out_;
  expectOneLineError(run("pcl_pbmh_laplacian", q("s.pcd") + " -local_t -t 0.01"));
  EXPECT_NE(err_.find("-local_t"), std::string::npos) << err_;
}

// An explicit t (or delta) far above the spacing couples almost every pair: N^2 / 2 nonzeros
// here (10,000 points, normal-consistent pairs: one hemisphere each), ~0.6 GiB. With the process
// limited to ~0.43 GiB (ulimit -v) the tool must refuse after counting, before allocating, and say
// how much it needed; without the check Eigen's allocation would fail with a bare std::bad_alloc,
// or, with memory to overcommit, the OOM killer would end the process without a word. Same for the
// comparison operators' radius graph (all 10^8 pairs within delta = 10).
TEST_F(HarmonicsTools, LaplacianRefusesAnOperatorLargerThanMemory)
{
  writeShape("s.pcd", pcl_pbmh::makeSphere(10000, pcl_pbmh::Sampling::kFibonacci), true);
  expectOneLineError(run("pcl_pbmh_laplacian", q("s.pcd") + " -t 100 -stiffness " + q("S.mtx"), "ulimit -v 450000; "));
  EXPECT_NE(err_.find("nonzeros (5"), std::string::npos) << err_; // ~5,000 per row
  EXPECT_NE(err_.find("would take 0.6 GiB, more than the 0.4 GiB this process can get"), std::string::npos) << err_;
  EXPECT_NE(err_.find("smaller t"), std::string::npos) << err_;
  for (const char* op : {"kirchhoff", "belkin"}) {
    SCOPED_TRACE(op);
    expectOneLineError(run("pcl_pbmh_laplacian",
                           q("s.pcd") + " -operator " + op + " -t 1 -delta 10 -stiffness " + q("S.mtx"),
                           "ulimit -v 450000; "));
    EXPECT_NE(err_.find("99990000 edges (9999 per point) would take 1.1 GiB"), std::string::npos) << err_;
  }
  EXPECT_EQ(entries(), (std::vector<std::string>{"s.pcd"}));
  // The same operator within the memory: the check does not refuse what fits (t = 100 on 1,000).
  writeShape("small.pcd", pcl_pbmh::makeSphere(1000, pcl_pbmh::Sampling::kFibonacci), true);
  ASSERT_EQ(run("pcl_pbmh_laplacian", q("small.pcd") + " -t 100", "ulimit -v 450000; "), 0) << err_;
}

TEST_F(HarmonicsTools, LaplacianMatrixMarketFilesEqualTheOperator)
{
  writeShape("s.pcd", pcl_pbmh::makeSphere(1500, pcl_pbmh::Sampling::kFibonacci), true);
  ASSERT_EQ(run("pcl_pbmh_laplacian", q("s.pcd") + " -stiffness " + q("S.mtx") + " -mass " + q("B.mtx") +
                                          " -apply z " + q("Lz.pcd")),
            0)
      << err_;
  for (const char* s : {"t ", "delta ", "h ", "nonzeros per row"})
    EXPECT_NE(out_.find(s), std::string::npos) << s << "\n" << out_;
  for (const char* s : {"areas (kNN, normals, cells): ", "parameters: ", "assembly: ", "write stiffness: ",
                        "write mass: "})
    EXPECT_NE(err_.find(s), std::string::npos) << s << "\n" << err_;

  const pcl::PCLPointCloud2 in = load("s.pcd");
  const pcl_pbmh::LaplaceOperator op = libraryOperator(in, pcl_pbmh::OperatorType::kPbmhb);
  ASSERT_EQ(op.size(), 1500);
  ASSERT_TRUE(op.symmetric);

  MatrixMarket S;
  ASSERT_TRUE(readMatrixMarket(file("S.mtx"), S));
  EXPECT_EQ(S.banner, "%%MatrixMarket matrix coordinate real symmetric");
  EXPECT_EQ(S.rows, 1500);
  EXPECT_EQ(S.cols, 1500);
  // Only the lower triangle is stored, and it is S exactly (17 digits round-trip doubles).
  long lower = 0;
  for (Eigen::Index j = 0; j < op.stiffness.outerSize(); ++j)
    for (Eigen::SparseMatrix<double>::InnerIterator it(op.stiffness, j); it; ++it)
      lower += it.row() >= it.col() ? 1 : 0;
  EXPECT_EQ(S.count, lower);
  Eigen::SparseMatrix<double> read(1500, 1500);
  std::vector<Eigen::Triplet<double>> triplets;
  for (std::size_t k = 0; k < S.v.size(); ++k) {
    ASSERT_GE(S.i[k], S.j[k]) << "entry above the diagonal";
    triplets.emplace_back(S.i[k] - 1, S.j[k] - 1, S.v[k]);
    if (S.i[k] != S.j[k])
      triplets.emplace_back(S.j[k] - 1, S.i[k] - 1, S.v[k]);
  }
  read.setFromTriplets(triplets.begin(), triplets.end());
  EXPECT_EQ((read - op.stiffness).norm(), 0.0);

  MatrixMarket B;
  ASSERT_TRUE(readMatrixMarket(file("B.mtx"), B));
  EXPECT_EQ(B.banner, "%%MatrixMarket matrix coordinate real symmetric");
  ASSERT_EQ(B.count, 1500);
  for (long k = 0; k < B.count; ++k) {
    ASSERT_EQ(B.i[k], k + 1);
    ASSERT_EQ(B.j[k], k + 1);
    ASSERT_EQ(B.v[k], op.mass(k));
  }

  // L z = -2 z on the unit sphere.
  const pcl::PCLPointCloud2 out = load("Lz.pcd");
  std::vector<std::string> expected = fieldNames(in);
  expected.push_back("L_z");
  EXPECT_EQ(fieldNames(out), expected);
  const std::vector<double> z = field(in, "z"), lz = field(out, "L_z");
  double err2 = 0.0, ref2 = 0.0;
  for (std::size_t i = 0; i < z.size(); ++i) {
    err2 += (lz[i] + 2.0 * z[i]) * (lz[i] + 2.0 * z[i]);
    ref2 += 4.0 * z[i] * z[i];
  }
  EXPECT_LT(std::sqrt(err2 / ref2), 0.01);
}

TEST_F(HarmonicsTools, LaplacianNonSymmetricOperatorIsGeneral)
{
  writeShape("s.pcd", pcl_pbmh::makeSphere(400, pcl_pbmh::Sampling::kFibonacci), true, {5, 123});
  ASSERT_EQ(run("pcl_pbmh_laplacian", q("s.pcd") + " -operator belkin -stiffness " + q("S.mtx") + " -apply x " +
                                          q("Lx.pcd") + " -quiet"),
            0)
      << err_;
  const pcl::PCLPointCloud2 in = load("s.pcd");
  const pcl_pbmh::LaplaceOperator op = libraryOperator(in, pcl_pbmh::OperatorType::kBelkin);
  ASSERT_EQ(op.size(), 398); // NaN points have no row
  ASSERT_FALSE(op.symmetric);
  MatrixMarket S;
  ASSERT_TRUE(readMatrixMarket(file("S.mtx"), S));
  EXPECT_EQ(S.banner, "%%MatrixMarket matrix coordinate real general");
  EXPECT_EQ(S.rows, 398);
  EXPECT_EQ(S.count, op.stiffness.nonZeros());
  for (std::size_t k = 0; k < S.v.size(); ++k)
    ASSERT_EQ(S.v[k], op.stiffness.coeff(S.i[k] - 1, S.j[k] - 1));
  // L x on the rows, NaN on the non-finite points.
  const std::vector<double> lx = field(load("Lx.pcd"), "L_x"), x = field(in, "x");
  Eigen::VectorXd f(op.size());
  for (Eigen::Index r = 0; r < op.size(); ++r)
    f(r) = x[op.point_indices[r]];
  const Eigen::VectorXd expected = op.apply(f);
  for (Eigen::Index r = 0; r < op.size(); ++r)
    ASSERT_EQ(static_cast<float>(lx[op.point_indices[r]]), static_cast<float>(expected(r)));
  EXPECT_TRUE(std::isnan(lx[5]));
  EXPECT_TRUE(std::isnan(lx[123]));
}

TEST_F(HarmonicsTools, LaplacianFailurePaths)
{
  writeShape("s.pcd", pcl_pbmh::makeSphere(300, pcl_pbmh::Sampling::kFibonacci), true);
  {
    // A cloud with a COUNT-3 field.
    pcl::PCLPointCloud2 c = load("s.pcd");
    pcl::PCLPointField f;
    f.name = "triple";
    f.offset = c.point_step;
    f.datatype = pcl::PCLPointField::FLOAT32;
    f.count = 3;
    pcl::PCLPointCloud2 wide = c;
    wide.fields.push_back(f);
    wide.point_step = c.point_step + 12;
    wide.row_step = wide.point_step * wide.width;
    wide.data.assign(static_cast<std::size_t>(wide.row_step) * wide.height, 0);
    for (std::size_t i = 0; i < pointCount(c); ++i)
      std::memcpy(wide.data.data() + i * wide.point_step, c.data.data() + i * c.point_step, c.point_step);
    ASSERT_EQ(pcl::io::savePCDFile(file("wide.pcd"), wide, Eigen::Vector4f::Zero(), Eigen::Quaternionf::Identity(),
                                   true),
              0);
  }
  ASSERT_EQ(run("pcl_pbmh_laplacian", q("s.pcd") + " -stiffness " + q("keep.mtx") + " -quiet"), 0) << err_;
  const std::string kept = readBytes(file("keep.mtx"));
  std::ofstream(file("garbage.pcd")) << "not a cloud\n";
  const std::vector<std::string> bad = {
      q("missing.pcd") + " -stiffness " + q("keep.mtx"),
      q("garbage.pcd") + " -stiffness " + q("keep.mtx"),
      q("s.pcd") + " -stiffness " + q("s.pcd"),
      q("s.pcd") + " -stiffness " + q("keep.mtx") + " -mass " + q("keep.mtx"),
      q("s.pcd") + " -stiffness " + q("nodir/S.mtx"),
      q("s.pcd") + " -stiffness " + q("keep.mtx") + " -apply z",
      q("s.pcd") + " -stiffness " + q("keep.mtx") + " -apply nofield " + q("o.pcd"),
      q("wide.pcd") + " -stiffness " + q("keep.mtx") + " -apply triple " + q("o.pcd"),
      q("s.pcd") + " -stiffness " + q("keep.mtx") + " -apply z " + q("o.txt"),
      q("s.pcd") + " -stiffness " + q("keep.mtx") + " -apply z " + q("s.pcd"),
      q("s.pcd") + " -stiffness " + q("keep.mtx") + " -delta 0.2",
      q("s.pcd") + " -stiffness " + q("keep.mtx") + " -t abc",
      q("s.pcd") + " -stiffness " + q("keep.mtx") + " -t_factor 0",
      q("s.pcd") + " -stiffness " + q("keep.mtx") + " -operator heat",
      q("s.pcd") + " -stiffness " + q("keep.mtx") + " -threads -2",
      q("s.pcd") + " -stiffness " + q("keep.mtx") + " -foo",
      q("s.pcd") + " " + q("s.pcd") + " -stiffness " + q("keep.mtx"),
      "-stiffness " + q("keep.mtx"),
  };
  for (const auto& args : bad) {
    SCOPED_TRACE(args);
    expectOneLineError(run("pcl_pbmh_laplacian", args));
    EXPECT_EQ(readBytes(file("keep.mtx")), kept);
  }
  EXPECT_FALSE(fs::exists(file("o.pcd")));
  EXPECT_FALSE(fs::exists(file("o.txt")));
  EXPECT_EQ(entries(), (std::vector<std::string>{"garbage.pcd", "keep.mtx", "s.pcd", "wide.pcd"}));
}

// =================================================================================================
// pcl_pbmh_filter
// =================================================================================================

/// Standard deviation of |p| over the finite points.
double
radialSpread(const Eigen::Matrix3Xd& p)
{
  Eigen::VectorXd r = p.colwise().norm().transpose();
  return std::sqrt((r.array() - r.mean()).square().mean());
}

TEST_F(HarmonicsTools, LowPassReducesRadialNoise)
{
  // One basis for both filters (computed once: the eigen solve dominates the test's time).
  writeShape("noisy.pcd", pcl_pbmh::makeNoisySphere(1000, 0.02, 5), true);
  ASSERT_EQ(run("pcl_pbmh_harmonics",
                q("noisy.pcd") + " " + q("h.pcd") + " -n 25 -fields 0 -basis " + q("b.pbmh") + " -quiet"),
            0)
      << err_;
  ASSERT_EQ(run("pcl_pbmh_filter", q("noisy.pcd") + " " + q("f.pcd") + " -basis " + q("b.pbmh")), 0) << err_;
  EXPECT_NE(out_.find("displacement"), std::string::npos) << out_;
  const pcl::PCLPointCloud2 in = load("noisy.pcd"), out = load("f.pcd");
  EXPECT_EQ(fieldNames(out), fieldNames(in)); // x, y, z in place, every other field kept
  for (const char* f : {"normal_x", "normal_y", "normal_z", "u", "v"})
    EXPECT_EQ(field(out, f), field(in, f)) << f;
  const double before = radialSpread(positionsOf(in)), after = radialSpread(positionsOf(out));
  EXPECT_GT(before, 0.015);
  EXPECT_LT(after, 0.3 * before) << "before " << before << " after " << after;
  // Still the unit sphere on average.
  const Eigen::Matrix3Xd p = positionsOf(out);
  EXPECT_NEAR(p.colwise().norm().mean(), 1.0, 0.02);

  // The smooth low-pass also removes the noise.
  ASSERT_EQ(run("pcl_pbmh_filter", q("noisy.pcd") + " " + q("s.pcd") + " -basis " + q("b.pbmh") +
                                       " -filter smooth -quiet"),
            0)
      << err_;
  EXPECT_LT(radialSpread(positionsOf(load("s.pcd"))), 0.5 * before);
}

TEST_F(HarmonicsTools, FilterIdentities)
{
  // A complete basis (n = N) reproduces the geometry exactly with a full low-pass, and the band
  // enhancement with zero boost is the identity for any n.
  writeShape("s.pcd", pcl_pbmh::makeSphere(250, pcl_pbmh::Sampling::kRandom, 9), true, {7});
  ASSERT_EQ(run("pcl_pbmh_harmonics",
                q("s.pcd") + " " + q("h.pcd") + " -n 249 -fields 0 -basis " + q("full.pbmh") + " -quiet"),
            0)
      << err_;
  const Eigen::Matrix3Xd p = positionsOf(load("s.pcd"));
  ASSERT_EQ(run("pcl_pbmh_filter", q("s.pcd") + " " + q("f.pcd") + " -basis " + q("full.pbmh") + " -quiet"), 0)
      << err_;
  const Eigen::Matrix3Xd pf = positionsOf(load("f.pcd"));
  for (int i = 0; i < 250; ++i) {
    if (i == 7) {
      EXPECT_TRUE(std::isnan(pf(0, i)));
      continue;
    }
    ASSERT_LT((pf.col(i) - p.col(i)).norm(), 1e-5) << i;
  }
  ASSERT_EQ(run("pcl_pbmh_filter", q("s.pcd") + " " + q("e.pcd") + " -n 10 -filter enhance -boost 0 -quiet"), 0)
      << err_;
  const Eigen::Matrix3Xd pe = positionsOf(load("e.pcd"));
  for (int i = 0; i < 250; ++i)
    if (i != 7) {
      ASSERT_LT((pe.col(i) - p.col(i)).norm(), 1e-5) << i;
    }
  // Keeping only h0 collapses every point onto the centroid (M-weighted mean).
  ASSERT_EQ(run("pcl_pbmh_filter", q("s.pcd") + " " + q("c.pcd") + " -basis " + q("full.pbmh") + " -keep 1 -quiet"),
            0)
      << err_;
  const Eigen::Matrix3Xd pc = positionsOf(load("c.pcd"));
  for (int i = 1; i < 250; ++i)
    if (i != 7) {
      ASSERT_LT((pc.col(i) - pc.col(0)).norm(), 1e-5) << i;
    }
  // Enhancement with a boost moves the points, along the enhanced band only.
  ASSERT_EQ(run("pcl_pbmh_filter", q("s.pcd") + " " + q("b.pcd") +
                                       " -basis " + q("full.pbmh") + " -filter enhance -band 4,20 -boost 2 -quiet"),
            0)
      << err_;
  EXPECT_GT((positionsOf(load("b.pcd")).col(0) - p.col(0)).norm(), 0.0);
}

TEST_F(HarmonicsTools, FilterFailurePaths)
{
  writeShape("s.pcd", pcl_pbmh::makeSphere(300, pcl_pbmh::Sampling::kFibonacci), true);
  writeShape("other.pcd", pcl_pbmh::makeSphere(301, pcl_pbmh::Sampling::kFibonacci), true);
  ASSERT_EQ(run("pcl_pbmh_harmonics", q("s.pcd") + " " + q("h.pcd") + " -n 8 -basis " + q("b.pbmh") + " -quiet"), 0)
      << err_;
  ASSERT_EQ(run("pcl_pbmh_filter", q("s.pcd") + " " + q("keep.pcd") + " -n 5 -quiet"), 0) << err_;
  const std::string kept = readBytes(file("keep.pcd"));
  const std::string o = " " + q("keep.pcd");
  const std::vector<std::string> bad = {
      q("missing.pcd") + o,
      q("s.pcd") + " " + q("s.pcd"),
      q("s.pcd") + " " + q("b.pbmh"),
      q("other.pcd") + o + " -basis " + q("b.pbmh"),         // basis of another cloud
      q("s.pcd") + o + " -basis " + q("missing.pbmh"),
      q("s.pcd") + o + " -basis " + q("h.pcd"),              // not a basis file
      q("s.pcd") + o + " -basis " + q("b.pbmh") + " -n 5",
      q("s.pcd") + o + " -basis " + q("b.pbmh") + " -keep 9",
      q("s.pcd") + o + " -basis " + q("b.pbmh") + " -keep 0",
      q("s.pcd") + o + " -basis " + q("b.pbmh") + " -cutoff 3",   // an option of another filter
      q("s.pcd") + o + " -basis " + q("b.pbmh") + " -filter smooth -cutoff -3",
      q("s.pcd") + o + " -basis " + q("b.pbmh") + " -filter enhance -band 5,2",
      q("s.pcd") + o + " -basis " + q("b.pbmh") + " -filter enhance -band 2,8",
      q("s.pcd") + o + " -basis " + q("b.pbmh") + " -filter enhance -band 2",
      q("s.pcd") + o + " -basis " + q("b.pbmh") + " -filter enhance -boost -1",
      q("s.pcd") + o + " -basis " + q("b.pbmh") + " -filter median",
      q("s.pcd") + o + " -n 0",
      q("s.pcd") + o + " -n 5 -operator belkin",
      q("s.pcd") + o + " -n 5 -memory_limit 0.000001",
  };
  for (const auto& args : bad) {
    SCOPED_TRACE(args);
    expectOneLineError(run("pcl_pbmh_filter", args));
    EXPECT_EQ(readBytes(file("keep.pcd")), kept);
  }
  run("pcl_pbmh_filter", q("other.pcd") + o + " -basis " + q("b.pbmh"));
  EXPECT_NE(err_.find("300 points"), std::string::npos) << err_;
  EXPECT_EQ(entries(), (std::vector<std::string>{"b.pbmh", "h.pcd", "keep.pcd", "other.pcd", "s.pcd"}));
}

// =================================================================================================
// pcl_pbmh_salient
// =================================================================================================

/// The definition, brute force: p is salient if for some i in [first, last) it is a strict local
/// extremum (max only, or max or min) of both H^i and H^{i+1} over its neighbours within r.
std::vector<int>
bruteForceSalient(const pcl_pbmh::HarmonicBasis& basis, const Eigen::Matrix3Xd& cloud_points, int first, int last,
                  double radius, bool maxima_only)
{
  const Eigen::Index N = basis.vectors.rows();
  Eigen::Matrix3Xd p(3, N);
  for (Eigen::Index r = 0; r < N; ++r)
    p.col(r) = cloud_points.col(basis.point_indices[r]);
  std::vector<std::vector<Eigen::Index>> nb(N);
  for (Eigen::Index a = 0; a < N; ++a)
    for (Eigen::Index b = 0; b < N; ++b)
      if (a != b && (p.col(a) - p.col(b)).squaredNorm() <= radius * radius &&
          (p.col(a) - p.col(b)).squaredNorm() > 0.0) // copies of a point are not compared
        nb[a].push_back(b);
  auto type = [&](int i, Eigen::Index a) {
    if (nb[a].empty())
      return 0;
    bool mx = true, mn = true;
    for (Eigen::Index b : nb[a]) {
      mx = mx && basis.vectors(a, i) > basis.vectors(b, i);
      mn = mn && basis.vectors(a, i) < basis.vectors(b, i);
    }
    return mx ? 1 : (mn ? -1 : 0);
  };
  std::vector<int> out;
  for (Eigen::Index a = 0; a < N; ++a)
    for (int i = first; i < last; ++i) {
      const int ta = type(i, a), tb = type(i + 1, a);
      if (ta != 0 && tb != 0 && (!maxima_only || (ta > 0 && tb > 0))) {
        out.push_back(basis.point_indices[a]);
        break;
      }
    }
  return out;
}

std::vector<int>
readIndices(const std::string& path)
{
  std::ifstream is(path);
  std::vector<int> v;
  int i;
  while (is >> i)
    v.push_back(i);
  return v;
}

TEST_F(HarmonicsTools, SalientPointsAreTheDefinition)
{
  // The genus-2 Eight: a torus or a sphere has symmetric eigenspaces whose adjacent harmonics
  // (cos u, sin u) never peak at the same point.
  writeShape("t.pcd", pcl_pbmh::makeEight(1000, 1.0, 4), true, {11});
  ASSERT_EQ(run("pcl_pbmh_harmonics", q("t.pcd") + " " + q("h.pcd") + " -n 12 -basis " + q("b.pbmh") + " -quiet"),
            0)
      << err_;
  pcl_pbmh::HarmonicBasis basis;
  std::string error;
  ASSERT_TRUE(pcl_pbmh::loadHarmonicBasis(file("b.pbmh"), basis, error)) << error;
  const pcl::PCLPointCloud2 in = load("t.pcd");
  const Eigen::Matrix3Xd p = positionsOf(in);

  std::vector<int> both;
  for (const bool maxima : {false, true}) {
    SCOPED_TRACE(maxima ? "max" : "both");
    const std::string sel = std::string(" -first 2 -last 9 -radius 0.13") + (maxima ? " -extremum max" : "");
    ASSERT_EQ(run("pcl_pbmh_salient", q("t.pcd") + " " + q("sp.pcd") + " -basis " + q("b.pbmh") + sel +
                                          " -indices " + q("sp.txt")),
              0)
        << err_;
    const std::vector<int> idx = readIndices(file("sp.txt"));
    EXPECT_EQ(idx, bruteForceSalient(basis, p, 2, 9, 0.13, maxima));
    EXPECT_FALSE(idx.empty());
    if (!maxima)
      both = idx;
    else {
      EXPECT_LT(idx.size(), both.size()); // maxima only: a proper subset
      EXPECT_TRUE(std::includes(both.begin(), both.end(), idx.begin(), idx.end()));
    }
    EXPECT_TRUE(std::is_sorted(idx.begin(), idx.end()));
    EXPECT_NE(out_.find("salient points " + std::to_string(idx.size())), std::string::npos) << out_;
    // The PCD holds exactly those points with all their fields.
    const pcl::PCLPointCloud2 sp = load("sp.pcd");
    EXPECT_EQ(fieldNames(sp), fieldNames(in));
    ASSERT_EQ(pointCount(sp), idx.size());
    const std::vector<double> u = field(in, "u"), us = field(sp, "u"), x = field(in, "x"), xs = field(sp, "x");
    for (std::size_t k = 0; k < idx.size(); ++k) {
      EXPECT_EQ(us[k], u[idx[k]]);
      EXPECT_EQ(xs[k], x[idx[k]]);
    }
  }
  // Without -indices they are printed; by default for i = 1 .. min(10, n - 1) with radius delta.
  ASSERT_EQ(run("pcl_pbmh_salient", q("t.pcd") + " " + q("sp.pcd") + " -basis " + q("b.pbmh")), 0) << err_;
  const std::vector<int> printed_expected = bruteForceSalient(basis, p, 1, 10, basis.parameters.delta, false);
  std::string expected_line = "indices";
  for (int i : printed_expected)
    expected_line += " " + std::to_string(i);
  ASSERT_FALSE(printed_expected.empty());
  EXPECT_NE(out_.find(expected_line + "\n"), std::string::npos) << out_;
}

TEST_F(HarmonicsTools, SalientPointsAreScaleInvariant)
{
  // Scaling by 2 is exact in floating point, and the whole pipeline is scale invariant (t ~ h^2,
  // delta ~ h, the default radius is delta): the same points are selected.
  const auto eight = pcl_pbmh::makeEight(800, 1.0, 2);
  writeShape("e1.pcd", eight, false);
  writeShape("e2.pcd", eight, false, {}, 2.0);
  ASSERT_EQ(run("pcl_pbmh_salient", q("e1.pcd") + " " + q("s1.pcd") + " -n 10 -indices " + q("i1.txt") + " -quiet"),
            0)
      << err_;
  ASSERT_EQ(run("pcl_pbmh_salient", q("e2.pcd") + " " + q("s2.pcd") + " -n 10 -indices " + q("i2.txt") + " -quiet"),
            0)
      << err_;
  const std::vector<int> a = readIndices(file("i1.txt")), b = readIndices(file("i2.txt"));
  EXPECT_FALSE(a.empty());
  EXPECT_EQ(a, b);
}

TEST_F(HarmonicsTools, SalientPointsTreatCopiesOfAPointAlike)
{
  // Every point stored twice (point i + n is point i): the basis takes the same value at both
  // copies up to round-off, and each copy must get the decision of the location (before, the
  // copies were compared with each other and one of them won by its last bits).
  const auto eight = pcl_pbmh::makeEight(800, 1.0, 2);
  pcl_pbmh::ShapeSample twice = eight;
  const Eigen::Index n = static_cast<Eigen::Index>(eight.cloud.size());
  for (const auto& p : eight.cloud)
    twice.cloud.push_back(p);
  twice.uv.conservativeResize(Eigen::NoChange, 2 * n);
  twice.uv.rightCols(n) = eight.uv;
  writeShape("twice.pcd", twice, false);
  ASSERT_EQ(run("pcl_pbmh_salient", q("twice.pcd") + " " + q("s.pcd") + " -n 10 -indices " + q("i.txt") + " -quiet"),
            0)
      << err_;
  const std::vector<int> idx = readIndices(file("i.txt"));
  ASSERT_FALSE(idx.empty());
  ASSERT_EQ(idx.size() % 2, 0u) << "a copy selected without its twin";
  const std::size_t half = idx.size() / 2;
  for (std::size_t k = 0; k < half; ++k)
    EXPECT_EQ(idx[k] + n, idx[k + half]) << k;
}

TEST_F(HarmonicsTools, SalientFailurePaths)
{
  writeShape("s.pcd", pcl_pbmh::makeSphere(300, pcl_pbmh::Sampling::kRandom, 2), true);
  writeShape("other.pcd", pcl_pbmh::makeSphere(310, pcl_pbmh::Sampling::kRandom, 2), true);
  ASSERT_EQ(run("pcl_pbmh_harmonics", q("s.pcd") + " " + q("h.pcd") + " -n 8 -basis " + q("b.pbmh") + " -quiet"), 0)
      << err_;
  ASSERT_EQ(run("pcl_pbmh_salient", q("s.pcd") + " " + q("keep.pcd") + " -basis " + q("b.pbmh") + " -quiet"), 0)
      << err_;
  const std::string kept = readBytes(file("keep.pcd"));
  const std::string o = " " + q("keep.pcd") + " -basis " + q("b.pbmh");
  const std::vector<std::string> bad = {
      q("missing.pcd") + o,
      q("other.pcd") + o,
      q("s.pcd") + " " + q("s.pcd") + " -basis " + q("b.pbmh"),
      q("s.pcd") + o + " -last 8",                 // needs LAST < n = 8
      q("s.pcd") + o + " -first 0",
      q("s.pcd") + o + " -first 3 -last 3",
      q("s.pcd") + o + " -extremum min",
      q("s.pcd") + o + " -radius -1",
      q("s.pcd") + o + " -radius x",
      q("s.pcd") + o + " -indices " + q("keep.pcd"),
      q("s.pcd") + o + " -indices " + q("nodir/i.txt"),
      q("s.pcd") + o + " -n 4",
      q("s.pcd") + " " + q("keep.pcd") + " -n 301",
  };
  for (const auto& args : bad) {
    SCOPED_TRACE(args);
    expectOneLineError(run("pcl_pbmh_salient", args));
    EXPECT_EQ(readBytes(file("keep.pcd")), kept);
  }
  EXPECT_EQ(entries(), (std::vector<std::string>{"b.pbmh", "h.pcd", "keep.pcd", "other.pcd", "s.pcd"}));
}

// =================================================================================================
// Progress (issue 6)
// =================================================================================================

TEST_F(HarmonicsTools, ProgressOnStderrQuietSilencesItResultsUnchanged)
{
  // 2,000 points: above the solver's dense limit, so the factorisation is reported: its start at
  // once, named with its size from CHOLMOD's analysis, and its end (CHOLMOD has no progress of its
  // own; the heartbeat lines in between depend on time and are not counted). stderr is a file
  // here: whole lines.
  writeShape("s.pcd", pcl_pbmh::makeSphere(2000, pcl_pbmh::Sampling::kFibonacci), true);
  ASSERT_EQ(run("pcl_pbmh_harmonics", q("s.pcd") + " " + q("loud.pcd") + " -n 10"), 0) << err_;
  const std::string stage = "[pcl_pbmh_harmonics] eigen factorisation (";
  const std::size_t first = err_.find(stage);
  ASSERT_NE(first, std::string::npos) << err_;
  const std::string line = err_.substr(first, err_.find('\n', first) - first);
  EXPECT_NE(line.find(" flops, "), std::string::npos) << line;
  EXPECT_NE(line.find(" GB factor)   0 %  0.0 s"), std::string::npos) << line;
  const std::size_t end = err_.find(" GB factor) 100 %  ", first);
  EXPECT_NE(end, std::string::npos) << err_;
  EXPECT_LT(end, err_.find("eigen factorisation: ")) << err_;
  ASSERT_EQ(run("pcl_pbmh_harmonics", q("s.pcd") + " " + q("quiet.pcd") + " -n 10 -quiet"), 0) << err_;
  EXPECT_EQ(err_, "");
  EXPECT_EQ(readBytes(file("loud.pcd")), readBytes(file("quiet.pcd")));
}
