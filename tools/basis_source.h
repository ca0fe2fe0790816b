/*
 * pcl_pbmh tools: where a tool's manifold harmonic basis comes from.
 *
 * pcl_pbmh_filter and pcl_pbmh_salient work on a basis of their input cloud: either a basis file
 * written by `pcl_pbmh_harmonics -basis` (`-basis FILE`, validated against the cloud), or one
 * computed on the fly with `-n N` and the operator options of pcl_pbmh_harmonics. This header is
 * that one concept; pcl_pbmh_harmonics uses its pieces too (validating `-load_basis`, solving).
 * What differs between the tools (their own options, the default n) stays in the tools and is
 * passed in. Header-only, like tool_common.h.
 */
#pragma once

#include "tool_common.h"

#include <pcl_pbmh/harmonic_basis.h>
#include <pcl_pbmh/manifold_harmonics.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

namespace pcl_pbmh {
namespace tools {

/** \brief Options of the on-the-fly computation, refused together with -basis FILE. */
inline std::vector<std::string>
basisComputeOptions()
{
  return {"-n", "-t", "-delta", "-t_factor", "-operator", "-threads", "-memory_limit", "-estimate_normals", "-local_t"};
}

/** \brief The value options of a basis source: -basis, -n, -memory_limit and the operator
 *  options (the tool appends its own to these for checkOptions / positionalArguments). */
inline std::vector<std::string>
basisValueOptions()
{
  std::vector<std::string> v = {"-basis", "-n", "-memory_limit"};
  const std::vector<std::string> op = operatorValueOptions();
  v.insert(v.end(), op.begin(), op.end());
  return v;
}

/** \brief A tool's own value options followed by basisValueOptions(). */
inline std::vector<std::string>
withBasisValueOptions(std::vector<std::string> own)
{
  const std::vector<std::string> basis = basisValueOptions();
  own.insert(own.end(), basis.begin(), basis.end());
  return own;
}

/** \brief The switches of a basis source (the operator's: -estimate_normals, -local_t). */
inline std::vector<std::string>
basisSwitches()
{
  return operatorSwitches();
}

/** \brief Whether a saved basis belongs to a cloud: the cloud's size and one row per finite
 *  point, in cloud order (what PointLaplacian builds). The file stores no geometry, so a
 *  different cloud with the same size and the same finite points is not detected.
 * \param[in] points 3 x N coordinates of the cloud (NaN columns: non-finite points)
 * \param[out] error one-line reason naming both files */
inline bool
checkBasisMatchesCloud(const HarmonicBasis& basis, const std::string& basis_path, const std::string& cloud_path,
                       const Eigen::Matrix3Xd& points, std::string& error)
{
  const std::int64_t n_cloud = points.cols();
  if (basis.cloud_size != n_cloud) {
    error = basis_path + ": the basis was computed for a cloud of " + std::to_string(basis.cloud_size) +
            " points, " + cloud_path + " has " + std::to_string(n_cloud);
    return false;
  }
  const std::vector<int> rows = finiteRows(points);
  if (basis.point_indices != rows) {
    error = basis_path + ": the basis rows (" + std::to_string(basis.point_indices.size()) +
            ") are not the finite points of " + cloud_path + " (" + std::to_string(rows.size()) +
            "): computed for another cloud";
    return false;
  }
  return true;
}

/** \brief The eigen solve of a tool: the first n bases of an operator, with progress and the
 *  stage timings "eigen factorisation" and "eigen iterations" on stderr unless quiet. Library
 *  messages are silenced.
 *
 * Progress: the solver reports "eigen ordering" (CHOLMOD's analysis), then the numeric
 * factorisation, whose stage name carries its size from the analysis ("eigen factorisation
 * (1.2e+12 flops, 2.91 GB factor)"). CHOLMOD has no progress hook inside either, so the solver
 * repeats their 0 % report as a heartbeat: each one's start is shown at once, then the elapsed
 * time while it runs, and its end as a 100 % line. Only for problems the solver factorises, i.e.
 * above its dense limit (smaller ones are solved densely, in one step). The iterations report the
 * fraction of converged pairs, band by band (EigenSolverOptions::progress).
 * \param[in] memory_gib refuse a solve estimated above this many GiB (0 = no limit)
 * \param[out] stats the solver's statistics (seconds, shift, ...)
 * \param[out] error one-line reason, "cannot compute the basis: ..." */
/// Change of the first non-zero eigenvalue from the operator's kernel (raw, t) to the estimate
/// at t -> 0 (extrapolated, from t and 2t) above which a warning is printed. Measured (2026-12-20,
/// the extrapolation of the corrected values): on spheres this change tracks the extrapolated
/// value's own error once it is large (random 300 points: +36 % change, +29 % error; random 600:
/// +9 % / +8.3 %; Fibonacci 150: +21 % / +19 %), while resolved clouds stay within ~2.6 % (random
/// 1,000: -0.3 %; Fibonacci 300: +1.0 %; random torus 2,000: -2.6 %; the demo Eight: -1.4 %).
constexpr double kKernelWidthWarning = 0.05;

/** \brief Warn (unless quiet) when the eigenvalues depend strongly on the kernel width: the cloud
 *  is too sparse for its curvature, and no estimate (raw, corrected, extrapolated) is reliable. */
inline void
warnIfKernelWidthMatters(const HarmonicBasis& basis, bool quiet)
{
  const Eigen::Index first = std::max(1, basis.component_count);
  if (quiet || basis.size() <= first || basis.extrapolated_eigenvalues.size() != basis.size())
    return;
  const double raw = basis.eigenvalues(first), extrapolated = basis.extrapolated_eigenvalues(first);
  if (!(raw > 0.0) || !std::isfinite(extrapolated))
    return;
  const double change = extrapolated / raw - 1.0;
  if (!(std::abs(change) > kKernelWidthWarning))
    return;
  // A kernel wider than the automatic rule's ladder (4 h^2) that the user chose (-t, -t_factor)
  // is the kernel's fault, not the sampling's. The automatic rule itself goes above 4 h^2 only
  // for scan lines (HeatTimeSelection::aliasing_steps), where a smaller t would bring the
  // aliasing back: there the sampling is the cause.
  const double h = basis.parameters.spacing, t_over_h2 = h > 0.0 ? basis.parameters.t / (h * h) : 0.0;
  char cause[160];
  if (t_over_h2 > 4.0 && basis.parameters.rule != ParameterRule::kAutomatic)
    std::snprintf(cause, sizeof(cause),
                  "the kernel is wide for the sampling (t = %.3g h^2, the automatic rule's ladder ends at 4 h^2), "
                  "expect errors of that size (a smaller t helps)",
                  t_over_h2);
  else
    std::snprintf(cause, sizeof(cause), "the cloud is sparse for its curvature, expect errors of that size (more "
                                        "points help)");
  pcl::console::print_warn("Warning: eigenvalue %lld changes by %+.0f %% between the kernel's t and t -> 0 "
                           "(%.4g raw, %.4g extrapolated): %s\n",
                           static_cast<long long>(first), 100.0 * change, raw, extrapolated, cause);
}

inline bool
solveBasis(const LaplaceOperator& op, std::int64_t n, EigenvalueEstimate reported, double memory_gib, bool quiet,
           HarmonicBasis& basis, EigenSolverResult& stats, std::string& error)
{
  HarmonicsOptions options;
  options.number_of_bases = static_cast<int>(n);
  options.reported = reported;
  options.solver.memory_limit_bytes = static_cast<std::size_t>(memory_gib * kGiB);
  StageProgress display(quiet);
  if (!quiet) // -quiet: no callback at all (and no heartbeat thread)
    options.solver.progress = [](double fraction, const char* stage, void* user) {
      auto& shown = *static_cast<StageProgress*>(user);
      const std::string name = stage != nullptr ? stage : "eigen iterations";
      // The ordering and the numeric factorisation have only their heartbeat until they end:
      // print their first line (the factorisation's with its size) at once, so that a long wait
      // is explained from its first second.
      const bool heartbeat_only = name.rfind("eigen ordering", 0) == 0 || name.rfind("eigen factorisation", 0) == 0;
      if (heartbeat_only && !shown.showing(name))
        shown.announce(name);
      else
        shown.report(name, fraction);
    };
  options.solver.progress_user = &display;
  bool ok = false;
  {
    ScopedVerbosity silence(pcl::console::L_ALWAYS); // the tools print their own component warning
    ok = computeManifoldHarmonics(op, options, basis, error, &stats);
  }
  display.finish();
  if (!ok) {
    if (error.find("GiB") != std::string::npos)
      error += " (-memory_limit to change the limit)";
    error = "cannot compute the basis: " + error;
    return false;
  }
  if (stats.abandoned_seconds > 0.0)
    printStage(quiet,
               (stats.abandoned_lobpcg_iterations > 0
                    ? "eigen LOBPCG trial (no convergence in " + std::to_string(stats.abandoned_lobpcg_iterations) +
                          " iterations: solved directly)"
                    : std::string("eigen LOBPCG trial (given up before iterating: solved directly)"))
                   .c_str(),
               stats.abandoned_seconds);
  printStage(quiet, "eigen factorisation", stats.factorization_seconds);
  printStage(quiet, "eigen iterations", stats.iteration_seconds);
  warnIfKernelWidthMatters(basis, quiet);
  return true;
}

/** \brief Where the basis comes from, as given on the command line. */
struct BasisChoice
{
  std::string path;         ///< -basis FILE; empty = compute
  std::int64_t n = 0;       ///< -n: number of bases to compute
  bool n_given = false;     ///< whether -n was given (messages mark a default as such)
  OperatorChoice op;        ///< operator options (computing only)
  double memory_gib = 0.0;  ///< -memory_limit in GiB (computing only; 0 = no limit)
};

/** \brief Parse -basis FILE, or -n N (default_n), -memory_limit and the operator options; the
 *  compute options are refused with -basis. False with a one-line error. */
inline bool
parseBasisChoice(int argc, char** argv, std::int64_t default_n, BasisChoice& c, std::string& error)
{
  c.n = default_n;
  if (parseString(argc, argv, "-basis", c.path) == ParseResult::kOk) {
    for (const auto& o : basisComputeOptions())
      if (pcl::console::find_switch(argc, argv, o.c_str())) {
        error = "option " + o + " does not apply with -basis (the basis is read, not computed)";
        return false;
      }
    return true;
  }
  const ParseResult n_given = parseInt64(argc, argv, "-n", c.n, 1, std::numeric_limits<int>::max(), error);
  if (n_given == ParseResult::kError)
    return false;
  c.n_given = n_given == ParseResult::kOk;
  if (!parseOperatorChoice(argc, argv, true, c.op, error))
    return false;
  c.memory_gib = defaultMemoryLimitGiB();
  return parseDouble(argc, argv, "-memory_limit", c.memory_gib, 0.0, 1e9, error) != ParseResult::kError;
}

/** \brief The basis of a loaded cloud: read from c.path and validated against the cloud, or
 *  computed (the input's normals used when present). Prints the stage timings and, when the
 *  cloud has several components, a warning (unless quiet).
 * \param[in] cloud2 the cloud as loaded
 * \param[in] points its x, y, z (toMatrix3Xd)
 * \param[out] error one-line reason */
inline bool
obtainBasis(const pcl::PCLPointCloud2& cloud2, const Eigen::Matrix3Xd& points, const std::string& in_path,
            const BasisChoice& c, bool quiet, HarmonicBasis& basis, std::string& error)
{
  if (!c.path.empty()) {
    pcl::console::TicToc tic;
    tic.tic();
    if (!loadHarmonicBasis(c.path, basis, error))
      return false;
    if (!checkBasisMatchesCloud(basis, c.path, in_path, points, error))
      return false;
    printStage(quiet, "load basis", tic.toc() / 1000.0);
    return true;
  }
  const std::size_t finite = finiteRows(points).size();
  if (static_cast<std::size_t>(c.n) > finite) {
    error = "option -n: " + std::to_string(c.n) + (c.n_given ? "" : " (the default)") +
            " bases asked, the cloud has only " + std::to_string(finite) + " finite points";
    return false;
  }
  BuiltOperator built;
  if (!buildOperator(cloud2, points, in_path, c.op, quiet, built, error))
    return false;
  EigenSolverResult stats;
  if (!solveBasis(built.op, c.n, EigenvalueEstimate::kExtrapolated, c.memory_gib, quiet, basis, stats, error))
    return false;
  if (basis.component_count > 1 && !quiet)
    pcl::console::print_warn("Warning: the cloud has %d disconnected components: the first %d eigenvalues are 0 "
                             "(one constant per component)\n",
                             basis.component_count, basis.component_count);
  return true;
}

} // namespace tools
} // namespace pcl_pbmh
