/*
 * Tests of processMemoryBytes() and the allocation check built on it (process_memory.h): the limit
 * follows the process's own ulimit, and the check refuses exactly what exceeds it.
 */
#include <pcl_pbmh/generalized_eigensolver.h>
#include <pcl_pbmh/heat_kernel_operator.h>
#include <pcl_pbmh/process_memory.h>

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <stdexcept>
#include <string>

#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

namespace {

constexpr double kMiB = 1024.0 * 1024.0;

/// Waits for a forked child that exits with 0 when all its checks held, else with the number of
/// the step that failed (a limit lowered in a child cannot be raised again, so it stays there).
void
expectChildPassed(pid_t child)
{
  int status = 0;
  ASSERT_EQ(::waitpid(child, &status, 0), child);
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 0) << "child step " << WEXITSTATUS(status) << " failed";
}

TEST(ProcessMemory, IsAtMostThePhysicalMemory)
{
  const double physical = static_cast<double>(::sysconf(_SC_PHYS_PAGES)) * static_cast<double>(::sysconf(_SC_PAGE_SIZE));
  const double bytes = static_cast<double>(pcl_pbmh::processMemoryBytes());
  EXPECT_GT(bytes, 0.0);
  EXPECT_LE(bytes, physical);
  EXPECT_EQ(pcl_pbmh::defaultMemoryLimitBytes(), static_cast<std::size_t>(0.75 * bytes));
  EXPECT_EQ(pcl_pbmh::memoryShortfall(0.5 * bytes, "half of it", "-"), "");
  EXPECT_NO_THROW(pcl_pbmh::requireMemory(0.5 * bytes, "half of it", "-"));
}

// In a child (the limit cannot be raised again): with RLIMIT_AS at 512 MiB the process can get
// 512 MiB, whatever the machine has; 1 GiB is refused with both amounts, 100 MiB is not.
TEST(ProcessMemory, FollowsTheAddressSpaceLimit)
{
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    struct rlimit limit;
    ::getrlimit(RLIMIT_AS, &limit);
    limit.rlim_cur = static_cast<rlim_t>(512 * kMiB);
    if (::setrlimit(RLIMIT_AS, &limit) != 0)
      std::_Exit(10);
    if (pcl_pbmh::processMemoryBytes() != static_cast<std::size_t>(512 * kMiB))
      std::_Exit(11);
    if (pcl_pbmh::memoryShortfall(100 * kMiB, "a small array", "-") != "")
      std::_Exit(12);
    const std::string m = pcl_pbmh::memoryShortfall(1024 * kMiB, "the array", "use less");
    if (m != "the array would take 1.0 GiB, more than the 0.5 GiB this process can get (physical memory, cgroup or "
             "ulimit): use less")
      std::_Exit(13);
    try {
      pcl_pbmh::requireMemory(1024 * kMiB, "the array", "use less");
      std::_Exit(14);
    }
    catch (const std::length_error& e) {
      if (m != e.what())
        std::_Exit(15);
    }
    std::_Exit(0);
  }
  expectChildPassed(child);
}

// The PB-MHB assembly checks S's exact size after its count pass. In a child whose address space
// is limited to what it maps now plus 64 MiB, a cloud whose every pair is coupled (t far above the
// spacing) with N^2 * 12 bytes just over that limit must throw std::length_error naming the
// nonzeros, not fail in Eigen's allocation (std::bad_alloc) or, with overcommit, be killed.
TEST(ProcessMemory, HeatKernelAssemblyRefusesBeforeAllocating)
{
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    long pages = 0, resident = 0;
    FILE* statm = std::fopen("/proc/self/statm", "r");
    if (statm == nullptr || std::fscanf(statm, "%ld %ld", &pages, &resident) != 2)
      std::_Exit(10);
    std::fclose(statm);
    const double limit_bytes = static_cast<double>(pages) * static_cast<double>(::sysconf(_SC_PAGE_SIZE)) + 64 * kMiB;
    struct rlimit limit;
    ::getrlimit(RLIMIT_AS, &limit);
    limit.rlim_cur = static_cast<rlim_t>(limit_bytes);
    if (::setrlimit(RLIMIT_AS, &limit) != 0)
      std::_Exit(11);
    const int n = static_cast<int>(1.05 * std::sqrt(limit_bytes / 12.0)) + 1;
    Eigen::Matrix3Xd points = Eigen::Matrix3Xd::Random(3, n); // in [-1, 1]^3: every pair within delta
    Eigen::Matrix3Xd normals = Eigen::Matrix3Xd::Zero(3, n);
    normals.row(2).setOnes();
    const Eigen::VectorXd areas = Eigen::VectorXd::Constant(n, 1.0 / n);
    pcl_pbmh::OperatorParameters parameters;
    parameters.t = 100.0;
    parameters.delta = 70.0;
    try {
      pcl_pbmh::assembleHeatKernelOperator(points, normals, Eigen::VectorXd(), areas, Eigen::VectorXd(), parameters,
                                           pcl_pbmh::SheetCoupling::kEuclideanBall, 1);
      std::_Exit(12);
    }
    catch (const std::length_error& e) {
      const std::string m = e.what();
      const std::string nonzeros = "the operator's " + std::to_string(static_cast<long long>(n) * n) + " nonzeros (" +
                                   std::to_string(n) + " per row) would take ";
      if (m.find(nonzeros) == std::string::npos || m.find("use a smaller t or delta") == std::string::npos)
        std::_Exit(13);
    }
    catch (...) {
      std::_Exit(14);
    }
    std::_Exit(0);
  }
  expectChildPassed(child);
}

} // namespace
