/*
 * The paper's experiments at reduced sizes (issue 7): the same code as bench_reproduce_paper
 * --check --reduced (bench/reproduce_paper.h), one test per section so ctest can run them in
 * parallel. Each test fails when any accuracy claim of its section fails, so docs/RESULTS.md, which
 * quotes these claims, cannot drift from the code. No timing is asserted.
 */
#include "../bench/reproduce_paper.h"

#include <gtest/gtest.h>

#include <pcl/console/print.h>

namespace {

void
runReduced(const std::string& section, std::size_t expected_checks)
{
  pcl::console::setVerbosityLevel(pcl::console::L_ERROR);
  pcl_pbmh::reproduce::Config config; // reduced sizes, no files
  pcl_pbmh::reproduce::Report report;
  ASSERT_TRUE(pcl_pbmh::reproduce::runSection(section, config, report));
  // A section that could not build an operator records fewer (failed) checks: count them too.
  EXPECT_EQ(report.checks.size(), expected_checks) << section;
  for (const auto& c : report.checks)
    EXPECT_TRUE(c.pass) << "[" << c.section << "] " << c.claim << ": " << c.detail;
}

} // namespace

TEST(Reproduction, Table1ReducedBasesAreExact) { runReduced("table1", 2); }
TEST(Reproduction, Table2Spheres) { runReduced("table2", 9); }
TEST(Reproduction, Fig3Cylinder) { runReduced("fig3", 4); }
TEST(Reproduction, Fig5SphereErrors) { runReduced("fig5", 3); }
TEST(Reproduction, Fig13FoldedSquare) { runReduced("fig13", 3); }
TEST(Reproduction, ConvergenceBands) { runReduced("convergence", 13); }

TEST(Reproduction, UnknownSectionIsRejected)
{
  pcl_pbmh::reproduce::Report report;
  EXPECT_FALSE(pcl_pbmh::reproduce::runSection("table9", pcl_pbmh::reproduce::Config(), report));
  EXPECT_TRUE(report.checks.empty());
}
