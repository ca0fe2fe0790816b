/*
 * libFuzzer target (issue 8): PCD bytes -> tools::loadCloud -> PointXYZ -> ManifoldHarmonics.
 *
 * The input is any byte string, written to a private temporary file and read the way every tool
 * reads its input (tools/tool_common.h loadCloud, which validates before PCL parses). Sizes are
 * capped so that one input is fast and cannot exhaust memory: at most 64 KiB of PCD, at most 2,000
 * points, n = 1 + (size mod 8) <= 8 bases. Besides the sanitizers (ASan + UBSan, every finding
 * fatal), the target checks the library's contract on every input and aborts when it is broken:
 *  - a failure is reported with a non-empty one-line message;
 *  - a success gives exactly n bases over the finite points: finite, ascending, non-negative
 *    eigenvalues (the first one 0), finite M-orthonormal eigenvectors obeying the sign rule, and
 *    point indices that name distinct finite cloud points.
 * An uncaught exception also ends the run (libFuzzer reports it as a crash).
 */
#include "../tools/tool_common.h"

#include <pcl_pbmh/manifold_harmonics.h>

#include <pcl/common/point_tests.h>
#include <pcl/console/print.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include <unistd.h>

namespace {

constexpr std::size_t kMaxBytes = 64 * 1024;
constexpr std::size_t kMaxPoints = 2000;

std::string&
scratchPath()
{
  static std::string path;
  return path;
}

[[noreturn]] void
contractBroken(const char* what, const std::string& detail)
{
  std::fprintf(stderr, "fuzz_pcd_harmonics: contract broken: %s (%s)\n", what, detail.c_str());
  std::abort();
}

bool
writeScratch(const std::uint8_t* data, std::size_t size)
{
  std::FILE* f = std::fopen(scratchPath().c_str(), "wb");
  if (!f)
    return false;
  const bool ok = std::fwrite(data, 1, size, f) == size;
  return std::fclose(f) == 0 && ok;
}

void
checkError(const std::string& error, const char* stage)
{
  if (error.empty())
    contractBroken("failure without a message", stage);
  if (error.find('\n') != std::string::npos)
    contractBroken("error message is not one line", error);
}

void
checkBasis(const pcl::PointCloud<pcl::PointXYZ>& cloud, int n, const pcl_pbmh::HarmonicBasis& b)
{
  std::size_t finite = 0;
  for (const auto& p : cloud)
    finite += pcl::isFinite(p) ? 1 : 0;
  const Eigen::Index N = b.vectors.rows();
  if (b.size() != n || b.vectors.cols() != n)
    contractBroken("wrong number of bases", std::to_string(b.size()) + " vs " + std::to_string(n));
  if (static_cast<std::size_t>(N) != finite || b.mass.size() != N || b.point_indices.size() != finite)
    contractBroken("rows are not the finite points", std::to_string(N) + " vs " + std::to_string(finite));
  if (b.cloud_size != static_cast<int>(cloud.size()))
    contractBroken("cloud_size", std::to_string(b.cloud_size));
  std::vector<char> seen(cloud.size(), 0);
  for (int idx : b.point_indices) {
    if (idx < 0 || static_cast<std::size_t>(idx) >= cloud.size() || seen[idx] || !pcl::isFinite(cloud[idx]))
      contractBroken("bad point index", std::to_string(idx));
    seen[idx] = 1;
  }
  if (!b.eigenvalues.allFinite() || !b.vectors.allFinite() || !b.mass.allFinite() ||
      (b.mass.array() <= 0.0).any())
    contractBroken("non-finite result", "");
  if (b.eigenvalues(0) != 0.0 && b.eigenvalues(0) > 1e-9 * std::max(1.0, b.eigenvalues(n - 1)))
    contractBroken("first eigenvalue is not 0", std::to_string(b.eigenvalues(0)));
  for (int i = 0; i < n; ++i) {
    if (b.eigenvalues(i) < 0.0 || (i > 0 && b.eigenvalues(i) < b.eigenvalues(i - 1)))
      contractBroken("eigenvalues not ascending from 0", std::to_string(i));
    // sign rule: the first entry of largest magnitude is positive
    const Eigen::VectorXd col = b.vectors.col(i);
    Eigen::Index arg = 0;
    col.cwiseAbs().maxCoeff(&arg);
    if (col(arg) < 0.0)
      contractBroken("sign rule", std::to_string(i));
  }
  // H^T M H = I to a tolerance that allows ill-conditioned (huge mass ratio) inputs.
  const Eigen::MatrixXd G = b.vectors.transpose() * b.mass.asDiagonal() * b.vectors;
  const double off = (G - Eigen::MatrixXd::Identity(n, n)).cwiseAbs().maxCoeff();
  if (!(off <= 1e-6))
    contractBroken("basis is not M-orthonormal", std::to_string(off));
}

} // namespace

extern "C" int
LLVMFuzzerInitialize(int*, char***)
{
  // Errors are expected on most inputs: printing them would dominate the run time.
  pcl::console::setVerbosityLevel(pcl::console::L_ALWAYS);
  char tmpl[] = "/tmp/fuzz_pcd_harmonics_XXXXXX";
  const int fd = ::mkstemp(tmpl);
  if (fd < 0) {
    std::perror("fuzz_pcd_harmonics: mkstemp");
    std::exit(1);
  }
  ::close(fd);
  scratchPath() = tmpl;
  std::atexit([] { std::remove(scratchPath().c_str()); });
  return 0;
}

extern "C" int
LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size)
{
  if (size > kMaxBytes)
    return -1; // not added to the corpus
  if (scratchPath().empty())
    LLVMFuzzerInitialize(nullptr, nullptr);
  if (!writeScratch(data, size))
    contractBroken("cannot write the scratch file", scratchPath());

  pcl::PCLPointCloud2 cloud2;
  std::string error;
  if (!pcl_pbmh::tools::loadCloud(scratchPath(), cloud2, error)) {
    checkError(error, "loadCloud");
    return 0;
  }
  if (pcl_pbmh::tools::pointCount(cloud2) > kMaxPoints)
    return -1;
  pcl::PointCloud<pcl::PointXYZ>::Ptr cloud(new pcl::PointCloud<pcl::PointXYZ>);
  if (!pcl_pbmh::tools::toPointXYZ(cloud2, *cloud, error)) {
    checkError(error, "toPointXYZ");
    return 0;
  }

  const int n = 1 + static_cast<int>(size % 8);
  pcl_pbmh::ManifoldHarmonics<pcl::PointXYZ> mh;
  mh.setInputCloud(cloud);
  mh.setNumberOfBases(n);
  mh.getLaplacian().setNumberOfThreads(1); // libFuzzer runs one input at a time
  pcl_pbmh::HarmonicBasis basis;
  if (!mh.compute(basis)) {
    checkError(mh.getLastError(), "ManifoldHarmonics::compute");
    if (basis.size() != 0 || basis.vectors.size() != 0)
      contractBroken("a failed compute left a partial basis", "");
    return 0;
  }
  checkBasis(*cloud, n, basis);
  return 0;
}
