/*
 * Reproduction of the paper's experiments (section 5): prints our numbers beside the paper's,
 * writes CSV files for scripts/plot_results.py, and with --check fails on any failed claim.
 *
 *   bench_reproduce_paper [--reduced | --full] [--check] [--out DIR] [--sections a,b,...]
 *                         [--no-pcd] [--no-files] [--threads T] [--max-points N] [--min-points N]
 *
 * --reduced (default): CI sizes (minutes on 2 cores). --full: the paper's sizes (Table 1 up to
 * 611,222 points, the 300 x 301 cylinder, spheres up to 64,000 points): tens of minutes to hours.
 * Sections: table1, table2, fig3, fig5, fig13 (with fig. 12), convergence; default all.
 * Exit status: 0 on success; 1 with --check when a claim fails; 2 on a usage error.
 * Timings are printed, never asserted (docs/RESULTS.md records the machine and its load).
 */
#include "reproduce_paper.h"

#include <pcl/console/print.h>

#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <sstream>
#include <string>
#include <vector>

namespace {

void
printHelp(const char* program)
{
  std::printf("Usage: %s [--reduced | --full] [--check] [--out DIR] [--sections LIST] [--no-pcd] [--threads T]\n"
              "       [--max-points N] [--min-points N] [--no-files]\n"
              "  --reduced        CI sizes (default)\n"
              "  --full           the paper's sizes (slow: up to 611,222 points)\n"
              "  --check          exit 1 if any accuracy claim fails\n"
              "  --out DIR        write CSV / PCD files into DIR (default: reproduce_paper_out)\n"
              "  --no-files       write no files\n"
              "  --sections LIST  comma-separated subset of: table1,table2,fig3,fig5,fig13,convergence\n"
              "  --no-pcd         do not write the Fig. 12 H^4 PCD files\n"
              "  --threads T      threads for every stage (0 = all cores, default)\n"
              "  --max-points N   Table 1: skip models larger than N points (0 = no limit, default)\n"
              "  --min-points N   Table 1: skip models smaller than N points (default 0)\n",
              program);
}

} // namespace

int
main(int argc, char** argv)
{
  using namespace pcl_pbmh::reproduce;
  Config config;
  config.out_dir = "reproduce_paper_out";
  bool check = false;
  std::vector<std::string> sections = sectionNames();
  for (int a = 1; a < argc; ++a) {
    const std::string arg = argv[a];
    auto value = [&](const char* option) -> std::string {
      if (a + 1 >= argc) {
        std::fprintf(stderr, "Error: %s needs a value\n", option);
        std::exit(2);
      }
      return argv[++a];
    };
    if (arg == "-h" || arg == "--help") {
      printHelp(argv[0]);
      return 0;
    }
    else if (arg == "--full")
      config.full = true;
    else if (arg == "--reduced")
      config.full = false;
    else if (arg == "--check")
      check = true;
    else if (arg == "--out")
      config.out_dir = value("--out");
    else if (arg == "--no-files")
      config.out_dir.clear();
    else if (arg == "--no-pcd")
      config.write_pcd = false;
    else if (arg == "--threads") {
      const std::string v = value("--threads");
      char* end = nullptr;
      const long t = std::strtol(v.c_str(), &end, 10);
      if (end == v.c_str() || *end != '\0' || t < 0 || t > 1024) {
        std::fprintf(stderr, "Error: --threads needs an integer in [0, 1024], got '%s'\n", v.c_str());
        return 2;
      }
      config.threads = static_cast<unsigned int>(t);
    }
    else if (arg == "--max-points" || arg == "--min-points") {
      const std::string v = value(arg.c_str());
      char* end = nullptr;
      const long long n = std::strtoll(v.c_str(), &end, 10);
      if (end == v.c_str() || *end != '\0' || n < 0) {
        std::fprintf(stderr, "Error: %s needs a non-negative integer, got '%s'\n", arg.c_str(), v.c_str());
        return 2;
      }
      (arg == "--max-points" ? config.max_points : config.min_points) = static_cast<std::size_t>(n);
    }
    else if (arg == "--sections") {
      sections.clear();
      std::stringstream list(value("--sections"));
      std::string name;
      while (std::getline(list, name, ','))
        sections.push_back(name);
      for (const std::string& s : sections) {
        bool known = false;
        for (const std::string& k : sectionNames())
          known = known || k == s;
        if (!known) {
          std::fprintf(stderr, "Error: unknown section '%s' (known: table1,table2,fig3,fig5,fig13,convergence)\n",
                       s.c_str());
          return 2;
        }
      }
    }
    else {
      std::fprintf(stderr, "Error: unknown argument '%s' (see --help)\n", arg.c_str());
      return 2;
    }
  }
  // The library's own warnings (e.g. open cells on the square's boundary) are expected here.
  pcl::console::setVerbosityLevel(pcl::console::L_ERROR);

  const std::time_t now = std::time(nullptr);
  char date[64];
  std::strftime(date, sizeof(date), "%Y-%m-%d %H:%M:%S %Z", std::localtime(&now));
  std::printf("pcl_pbmh reproduction of Liu, Prabhakaran & Guo (TVCG 2012), section 5\n");
  std::printf("  %s sizes, %s, load average %.2f, threads %u (0 = all)\n", config.full ? "full" : "reduced", date,
              loadAverage(), config.threads);
  const auto start = std::chrono::steady_clock::now();
  Report report;
  for (const std::string& s : sections) {
    const auto section_start = std::chrono::steady_clock::now();
    runSection(s, config, report);
    std::printf("  (%s: %.1f s)\n", s.c_str(), secondsSince(section_start));
    std::fflush(stdout);
  }
  std::printf("\n%zu checks, %d failed; %.1f s in all\n", report.checks.size(), report.failures(),
              secondsSince(start));
  for (const Check& c : report.checks)
    if (!c.pass)
      std::printf("  FAILED [%s] %s: %s\n", c.section.c_str(), c.claim.c_str(), c.detail.c_str());
  return (check && report.failures() > 0) ? 1 : 0;
}
