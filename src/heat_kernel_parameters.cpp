/*
 * pcl_pbmh: the heat kernel's parameters from the cloud itself: the spacing h, the sheet noise,
 * the local heat-time scale and the automatic heat time and cutoff (see heat_kernel_operator.h).
 */
#include <pcl_pbmh/heat_kernel_operator.h>

#include "radius_rows.h"
#include "sheet_rule.h"
#include "thread_count.h"

#include <pcl/kdtree/kdtree_flann.h>
#include <pcl/point_types.h>

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <map>
#include <stdexcept>
#include <string>
#include <vector>

namespace pcl_pbmh {
namespace {

/// Share of the moment tolerance that the automatic rule's refinement steps aim at.
constexpr double kRefinementTarget = 0.97;

/// Fraction of the 2D Gaussian's second moment kept by truncating at r^2 = 4 t u.
double
truncatedSecondMomentFraction(double u)
{
  return 1.0 - std::exp(-u) * (1.0 + u);
}

/// Fraction of it cut off, (1 + u) e^-u (as 1 minus the kept fraction, the value the cutoff
/// correction divides by).
double
cutSecondMomentFraction(double u)
{
  return 1.0 - truncatedSecondMomentFraction(u);
}

double
median(std::vector<double> v)
{
  if (v.empty())
    return 0.0;
  const std::size_t mid = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + mid, v.end());
  double m = v[mid];
  if (v.size() % 2 == 0) {
    const double lower = *std::max_element(v.begin(), v.begin() + mid);
    m = 0.5 * (m + lower);
  }
  return m;
}

/// Mean area of the k nearest entries of `near` ((squared distance, area) pairs, reordered here),
/// every entry tied with the k-th included, summed in ascending order: the same value whatever
/// the order of `near` (rho_i of estimateLocalHeatTimeScale, times h^2). `near` must not be
/// empty; `chosen` is scratch space.
double
meanAreaOfNearest(std::vector<std::pair<double, double>>& near, std::size_t k, std::vector<double>& chosen)
{
  const std::size_t kk = std::min(near.size(), std::max<std::size_t>(k, 1));
  std::nth_element(near.begin(), near.begin() + (kk - 1), near.end());
  const double limit = near[kk - 1].first;
  chosen.clear();
  for (const auto& q : near)
    if (q.first <= limit)
      chosen.push_back(q.second);
  std::sort(chosen.begin(), chosen.end());
  double sum = 0.0;
  for (const double a : chosen)
    sum += a;
  return sum / static_cast<double>(chosen.size());
}

/// The q-quantile (0..1) by nearest rank.
double
percentile(std::vector<double> v, double q)
{
  const std::size_t k = std::min(v.size() - 1, static_cast<std::size_t>(q * static_cast<double>(v.size())));
  std::nth_element(v.begin(), v.begin() + k, v.end());
  return v[k];
}

/// A kd-tree over the points as floats, centred on their mean first (so that a cloud far from the
/// origin keeps its float resolution). The tree keeps the float copy alive.
void
buildCentredTree(const Eigen::Matrix3Xd& points, pcl::KdTreeFLANN<pcl::PointXYZ>& tree)
{
  pcl::PointCloud<pcl::PointXYZ>::Ptr cloud(new pcl::PointCloud<pcl::PointXYZ>);
  cloud->resize(points.cols());
  const Eigen::Vector3d origin = points.rowwise().mean();
  for (Eigen::Index i = 0; i < points.cols(); ++i)
    (*cloud)[i].getVector3fMap() = (points.col(i) - origin).cast<float>();
  tree.setInputCloud(cloud);
}

} // namespace

double
spacingFromAreas(const Eigen::VectorXd& areas)
{
  std::vector<double> a;
  a.reserve(areas.size());
  for (Eigen::Index i = 0; i < areas.size(); ++i)
    if (std::isfinite(areas(i)) && areas(i) > 0.0)
      a.push_back(areas(i));
  return std::sqrt(median(a));
}

double
spacingFromAreas(const Eigen::VectorXd& areas, const Eigen::VectorXi& multiplicity)
{
  if (multiplicity.size() != areas.size())
    throw std::invalid_argument("spacingFromAreas: " + std::to_string(multiplicity.size()) + " multiplicities for " +
                                std::to_string(areas.size()) + " areas");
  if ((multiplicity.array() <= 1).all())
    return spacingFromAreas(areas);
  // Site areas, grouped by multiplicity m: the m members of a site carry the same area / m, so in
  // the sorted site areas of one m each site appears m times in a row; every m-th is one per site.
  std::map<int, std::vector<double>> by_multiplicity;
  for (Eigen::Index i = 0; i < areas.size(); ++i)
    if (std::isfinite(areas(i)) && areas(i) > 0.0) {
      const int m = std::max(1, multiplicity(i));
      by_multiplicity[m].push_back(areas(i) * m);
    }
  std::vector<double> sites;
  for (auto& [m, values] : by_multiplicity) {
    std::sort(values.begin(), values.end());
    for (std::size_t k = 0; k < values.size(); k += static_cast<std::size_t>(m))
      sites.push_back(values[k]);
  }
  return std::sqrt(median(sites));
}

double
coarsePartDensityRatio(const Eigen::VectorXd& heat_time_scale)
{
  if (heat_time_scale.size() == 0)
    return std::numeric_limits<double>::quiet_NaN();
  const std::vector<double> rho(heat_time_scale.data(), heat_time_scale.data() + heat_time_scale.size());
  return percentile(rho, 0.99) / percentile(rho, 0.5);
}

Eigen::VectorXd
estimateLocalHeatTimeScale(const Eigen::Matrix3Xd& points, const Eigen::VectorXd& areas, double spacing,
                           int neighbours, unsigned int num_threads)
{
  const Eigen::Index N = points.cols();
  if (areas.size() != N)
    throw std::invalid_argument("estimateLocalHeatTimeScale: one area per point is needed");
  if (!(spacing > 0.0) || !std::isfinite(spacing))
    throw std::invalid_argument("estimateLocalHeatTimeScale: the spacing must be positive and finite");
  Eigen::VectorXd scale = Eigen::VectorXd::Ones(N);
  const int k = static_cast<int>(std::min<Eigen::Index>(N, std::max(1, neighbours)));
  if (N == 0)
    return scale;
  pcl::KdTreeFLANN<pcl::PointXYZ> tree(false);
  buildCentredTree(points, tree);
  const double h2 = spacing * spacing;
#pragma omp parallel num_threads(detail::resolveThreads(num_threads))
  {
    pcl::Indices nn;
    std::vector<float> nn_d2;
    std::vector<std::pair<double, double>> near; // (exact squared distance, area)
    std::vector<double> chosen;
#pragma omp for schedule(dynamic, 1024)
    for (Eigen::Index i = 0; i < N; ++i) {
      // The k nearest by the float tree, then every point within (a margin above) the k-th float
      // distance, ranked by exact double distances: ties with the k-th point are all included,
      // so the set, and the sum below (over sorted values), do not depend on the point order.
      tree.nearestKSearch(static_cast<int>(i), k, nn, nn_d2);
      const float reach = std::sqrt(nn_d2.empty() ? 0.0f : *std::max_element(nn_d2.begin(), nn_d2.end()));
      tree.radiusSearch(static_cast<int>(i), reach * (1.0f + 1e-4f) + 1e-30f, nn, nn_d2);
      near.clear();
      for (const int j : nn)
        near.emplace_back((points.col(j) - points.col(i)).squaredNorm(), areas(j));
      if (near.empty())
        near.emplace_back(0.0, areas(i));
      scale(i) = meanAreaOfNearest(near, static_cast<std::size_t>(k), chosen) / h2;
    }
  }
  return scale;
}

Eigen::VectorXd
estimateSheetNoise(const Eigen::Matrix3Xd& points, const Eigen::Matrix3Xd& normals, double spacing,
                   unsigned int num_threads)
{
  const Eigen::Index N = points.cols();
  Eigen::VectorXd noise = Eigen::VectorXd::Zero(N);
  if (N == 0 || !(spacing > 0.0))
    return noise;
  const int threads = static_cast<int>(detail::resolveThreads(num_threads));
  // Straight from the grid, cell by cell (no stored radius graph, no pass in point order): the
  // points of a random-order cloud would otherwise be read from memory at nearly every neighbour.
  // Each point's hits are put in ascending point index, so its sum runs in the same order as over
  // a radius-graph row: the same bits as buildRadiusGraph followed by a loop over its rows. Why
  // per point and not per cell (CandidateSet::kAllByPointIndex): at radius 2h a cell holds ~5
  // points and ~120 candidates, but a point only ~13 hits; sorting the hits is the cheaper sort.
  const detail::RadiusGrid grid(points, 2.0 * spacing, threads);
  const double r2 = grid.squaredRadius();
  const int F = grid.finiteCount();
  std::vector<double> grid_normals(3 * static_cast<std::size_t>(F));
  for (int s = 0; s < F; ++s)
    for (int k = 0; k < 3; ++k)
      grid_normals[3 * static_cast<std::size_t>(s) + k] = normals(k, grid.pointAt(s));
  auto normalAt = [&grid_normals](int s) {
    const double* n = &grid_normals[3 * static_cast<std::size_t>(s)];
    return Eigen::Vector3d(n[0], n[1], n[2]);
  };
  detail::forEachCell(grid, threads, detail::CandidateSet::kAllInGridOrder, [&](detail::CellCandidates& c, int u) {
    for (int si = grid.cellBegin(u); si < grid.cellEnd(u); ++si) {
      c.distances(grid, si);
      c.within(r2, si);
      const int* index = c.index.data();
      std::sort(c.hits.begin(), c.hits.end(), [index](int a, int b) { return index[a] < index[b]; });
      const double* q = grid.xyz(si);
      const Eigen::Vector3d pi(q[0], q[1], q[2]);
      const Eigen::Vector3d ni = normalAt(si);
      double sum = 0.0;
      int count = 0;
      for (const int k : c.hits) {
        const double r = detail::unexplainedOffset(pi, ni, Eigen::Vector3d(c.x[k], c.y[k], c.z[k]),
                                                   normalAt(c.position[k]), c.d2[k]);
        sum += r > 0.0 ? r * r : 0.0;
        ++count;
      }
      noise(grid.pointAt(si)) = count > 0 ? std::sqrt(sum / count) : 0.0;
    }
  });
  return noise;
}

namespace {

/// The options' fields that a rule reads, each in its meaningful range; throws
/// std::invalid_argument naming the field (a NaN tolerance or a negative sample count would
/// otherwise be clamped or pass every test silently). t itself is checked where it is used.
void
validateHeatKernelOptions(const HeatKernelOptions& o)
{
  const auto finite = [](double v) { return std::isfinite(v); };
  const auto require = [](bool ok, const std::string& what) {
    if (!ok)
      throw std::invalid_argument("selectHeatKernelParameters: " + what);
  };
  require(finite(o.cutoff_factor) && o.cutoff_factor > 0.0, "cutoff_factor must be positive and finite");
  require(finite(o.delta) && o.delta >= 0.0, "delta must be 0 (cutoff_factor sqrt(t)) or positive and finite");
  if (o.rule == ParameterRule::kRelativeToSpacing)
    require(finite(o.t_factor) && o.t_factor > 0.0, "t_factor must be positive and finite");
  if (o.rule == ParameterRule::kPaper) {
    require(finite(o.paper_xi) && o.paper_xi > -2.0, "paper_xi must be finite and > -2");
    require(finite(o.paper_epsilon) && o.paper_epsilon >= 0.0,
            "paper_epsilon must be 0 (estimate) or positive and finite");
  }
  if (o.rule == ParameterRule::kAutomatic) {
    require(finite(o.moment_tolerance) && o.moment_tolerance > 0.0, "moment_tolerance must be positive and finite");
    require(o.moment_samples >= 1, "moment_samples must be at least 1");
    require(o.refinement_steps >= 0, "refinement_steps must be >= 0");
    require(finite(o.cutoff_error_share) && o.cutoff_error_share >= 0.0,
            "cutoff_error_share must be >= 0 and finite");
    require(finite(o.smallest_cutoff_factor) && o.smallest_cutoff_factor > 0.0,
            "smallest_cutoff_factor must be positive and finite");
  }
  if (o.local_heat_time || (o.rule == ParameterRule::kAutomatic && o.local_heat_time_where_unresolved))
    require(o.local_heat_time_neighbours >= 1, "local_heat_time_neighbours must be at least 1");
}

} // namespace

void
selectHeatKernelParameters(const Eigen::Matrix3Xd& points, const Eigen::Matrix3Xd& normals,
                           const Eigen::VectorXd& sheet_noise, const Eigen::VectorXd& areas,
                           const Eigen::VectorXd& heat_time_scale, double spacing,
                           double paper_epsilon, const HeatKernelOptions& options, OperatorParameters& parameters,
                           HeatTimeSelection* selection)
{
  validateHeatKernelOptions(options);
  parameters.rule = options.rule;
  parameters.spacing = spacing;
  const double h2 = spacing * spacing;
  const double c = options.cutoff_factor;
  switch (options.rule) {
  case ParameterRule::kExplicit:
    parameters.t = options.t;
    parameters.delta = options.delta > 0.0 ? options.delta : c * std::sqrt(options.t);
    break;
  case ParameterRule::kRelativeToSpacing:
    parameters.t = options.t_factor * h2;
    parameters.delta = c * std::sqrt(parameters.t);
    break;
  case ParameterRule::kPaper: {
    const double eps = paper_epsilon > 0.0 ? paper_epsilon : 0.75 * spacing;
    parameters.t = std::pow(eps, 1.0 / (2.0 + options.paper_xi));
    parameters.delta = 10.0 * eps;
    break;
  }
  case ParameterRule::kAutomatic: {
    if (!(spacing > 0.0) || !std::isfinite(h2))
      throw std::invalid_argument("selectHeatKernelParameters: the automatic rule needs a positive spacing h with a "
                                  "finite square, got " + std::to_string(spacing));
    const int ladder = 5;
    std::vector<double> factors(ladder);
    for (int k = 0; k < ladder; ++k)
      factors[k] = std::pow(std::sqrt(2.0), k);
    const Eigen::Index N = points.cols();
    const bool local = heat_time_scale.size() > 0;
    if (local && heat_time_scale.size() != N)
      throw std::invalid_argument("selectHeatKernelParameters: heat_time_scale must be empty or have one value per point");
    // Pair factor (rho_i + rho_j) / 2 of the local heat time (1 with one t).
    const double rho_max = local ? heat_time_scale.maxCoeff() : 1.0;
    auto pairFactor = [&](Eigen::Index i, Eigen::Index j) {
      return local ? 0.5 * (heat_time_scale(i) + heat_time_scale(j)) : 1.0;
    };
    const Eigen::Index samples = std::min<Eigen::Index>(N, std::max(1, options.moment_samples));
    // Samples: deterministic stride over the whole index range. Their neighbourhoods are found
    // once, out to the widest pair of the widest rung: every later candidate (the refinement's
    // lie between two rungs) is narrower, and the loop below cuts each at its own c sqrt(t). Only
    // the aliasing check may look further; it collects again, wider, where it has to.
    std::vector<int> sample_index(static_cast<std::size_t>(samples));
    for (Eigen::Index s = 0; s < samples; ++s)
      sample_index[static_cast<std::size_t>(s)] = static_cast<int>((s * N) / samples);
    const double m0_expected = 1.0 - std::exp(-c * c / 4.0);
    const double m2_kept = truncatedSecondMomentFraction(c * c / 4.0);
    // Per sample, what its coupled neighbours contribute independently of the candidate t:
    // squared distance, tangent offset, area, pair factor. Computed once for every candidate
    // (the ladder's and each refinement step's), not once per call below: reading the neighbours'
    // columns is a cache miss per neighbour on a random-order cloud, and the sheet test is not
    // free. Sample s owns the slice [near_begin[s], near_begin[s] + coupled_count[s]) of flat
    // arrays sized by its neighbours (~600 per sample at the widest rung, ~60 MB for 2,000
    // samples; proportionally more where an aliasing step reaches further): single large
    // allocations, so their memory goes back to the system afterwards.
    std::vector<std::size_t> near_begin;
    std::vector<int> coupled_count; // -1: non-finite sample
    std::vector<double> all_d2, all_area, all_factor;
    std::vector<Eigen::Vector3d> all_dt;
    double collected_factor = 0.0; // candidates up to this factor are measured on every neighbour
    auto collect = [&](double widest) {
      std::vector<double> sample_reach(static_cast<std::size_t>(samples));
      for (Eigen::Index s = 0; s < samples; ++s) {
        const Eigen::Index i = sample_index[static_cast<std::size_t>(s)];
        const double rho = local ? 0.5 * (heat_time_scale(i) + rho_max) : 1.0;
        sample_reach[static_cast<std::size_t>(s)] = c * std::sqrt(widest * h2 * rho) * (1.0 + 1e-6) + 1e-6 * spacing;
      }
      std::vector<std::vector<int>> near =
          detail::pointsNearQueries(points, sample_index, sample_reach, static_cast<int>(detail::resolveThreads(0)));
      near_begin.assign(static_cast<std::size_t>(samples) + 1, 0);
      for (Eigen::Index s = 0; s < samples; ++s)
        near_begin[s + 1] = near_begin[s] + near[static_cast<std::size_t>(s)].size();
      coupled_count.assign(static_cast<std::size_t>(samples), -1);
      // Released before the resize, so a wider collection never holds two sets of arrays.
      std::vector<double>().swap(all_d2);
      std::vector<double>().swap(all_area);
      std::vector<double>().swap(all_factor);
      std::vector<Eigen::Vector3d>().swap(all_dt);
      all_d2.resize(near_begin[samples]);
      all_area.resize(near_begin[samples]);
      all_factor.resize(near_begin[samples]);
      all_dt.resize(near_begin[samples]);
#pragma omp parallel for num_threads(detail::resolveThreads(0)) schedule(dynamic, 16)
      for (Eigen::Index s = 0; s < samples; ++s) {
        const Eigen::Index i = sample_index[static_cast<std::size_t>(s)];
        if (!points.col(i).allFinite())
          continue;
        const Eigen::Vector3d n = normals.col(i);
        const Eigen::Matrix3d tangent = Eigen::Matrix3d::Identity() - n * n.transpose();
        const detail::SheetTest coupled{points, normals, sheet_noise,
                                        options.coupling == SheetCoupling::kNormalConsistent};
        std::size_t out = near_begin[s];
        for (const int j : near[static_cast<std::size_t>(s)]) {
          const Eigen::Vector3d d = points.col(j) - points.col(i);
          const double d2 = d.squaredNorm();
          if (!coupled(i, j, d2))
            continue;
          all_d2[out] = d2;
          all_area[out] = areas(j);
          all_factor[out] = pairFactor(i, j);
          all_dt[out] = tangent * d;
          ++out;
        }
        coupled_count[static_cast<std::size_t>(s)] = static_cast<int>(out - near_begin[s]);
      }
      collected_factor = widest;
    };
    collect(*std::max_element(factors.begin(), factors.end()));
    // Local mean cell area at the samples over h^2, as estimateLocalHeatTimeScale() defines it
    // for every point (the K nearest, ties at the K-th included, summed in sorted order), here
    // over the coupled neighbours already collected (fewer than K where the cells are larger than
    // ~10 h^2: then all of them, a mean over the reach): 99th percentile over the median.
    double sampled_density_ratio = std::numeric_limits<double>::quiet_NaN();
    {
      const std::size_t k = static_cast<std::size_t>(std::max(1, options.local_heat_time_neighbours));
      std::vector<double> rho;
      rho.reserve(static_cast<std::size_t>(samples));
      std::vector<std::pair<double, double>> near; // (squared distance, area)
      std::vector<double> chosen;
      for (Eigen::Index s = 0; s < samples; ++s) {
        const int pairs = coupled_count[static_cast<std::size_t>(s)];
        if (pairs <= 0)
          continue;
        near.clear();
        for (std::size_t q = near_begin[s]; q < near_begin[s] + static_cast<std::size_t>(pairs); ++q)
          near.emplace_back(all_d2[q], all_area[q]);
        const double r = meanAreaOfNearest(near, k, chosen) / h2;
        if (std::isfinite(r) && r > 0.0) // a direct caller's NaN or zero areas do not count
          rho.push_back(r);
      }
      if (!rho.empty())
        sampled_density_ratio = percentile(rho, 0.99) / percentile(rho, 0.5);
    }
    // Per candidate factor (t = f h^2), measured with the kernel truncated at c sqrt(t): the 90th
    // percentile over the samples of the moment error, the share of them above
    // kUnresolvedMomentError, and the median signed error of the second moment's trace.
    struct CandidateMoments
    {
      double error = std::numeric_limits<double>::infinity(); // no sample votes: infinite
      double unresolved_share = 0.0;
      double trace_error = std::numeric_limits<double>::quiet_NaN(); // no sample votes: NaN
    };
    auto measure = [&](const std::vector<double>& candidates) {
      const std::size_t count = candidates.size();
      // NaN marks a sample whose kernel is cut by a boundary at that t, or a non-finite sample
      // (neither votes, see below).
      const double nan = std::numeric_limits<double>::quiet_NaN();
      std::vector<std::vector<double>> errors(count, std::vector<double>(samples, nan));
      std::vector<std::vector<double>> trace_errors(count, std::vector<double>(samples, nan));
#pragma omp parallel for num_threads(detail::resolveThreads(0)) schedule(dynamic, 16)
      for (Eigen::Index s = 0; s < samples; ++s) {
        const Eigen::Index i = sample_index[static_cast<std::size_t>(s)];
        const int pairs = coupled_count[static_cast<std::size_t>(s)];
        if (pairs < 0)
          continue;
        const double* pair_d2 = all_d2.data() + near_begin[s];
        const double* pair_area = all_area.data() + near_begin[s];
        const double* pair_factor = all_factor.data() + near_begin[s];
        const Eigen::Vector3d* pair_dt = all_dt.data() + near_begin[s];
        for (std::size_t k = 0; k < count; ++k) {
          const double t = candidates[k] * h2 * (local ? heat_time_scale(i) : 1.0); // at point i
          double m0 = 0.0;
          Eigen::Vector3d m1 = Eigen::Vector3d::Zero();
          Eigen::Matrix3d m2 = Eigen::Matrix3d::Zero();
          for (int q = 0; q < pairs; ++q) {
            const double d2 = pair_d2[q];
            const double t_pair = candidates[k] * h2 * pair_factor[q];
            if (d2 > c * c * t_pair)
              continue;
            const double g = pair_area[q] * std::exp(-d2 / (4.0 * t_pair)) / (4.0 * M_PI * t_pair);
            const Eigen::Vector3d& dt = pair_dt[q];
            m0 += g;
            m1 += g * dt;
            m2 += g * (dt * dt.transpose());
          }
          // Anisotropy of the tangent second-moment tensor: 0 for the continuous kernel on any
          // smooth surface to first order (curvature changes its size by O(t kappa^2), not its
          // shape on a sphere), but large when the sampling is too coarse along one direction
          // (a lattice finer along one axis) or too irregular for the kernel.
          const Eigen::Vector3d e =
              Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(m2, Eigen::EigenvaluesOnly).eigenvalues();
          const double anisotropy = (e(2) - e(1)) / std::max(e(2) + e(1), std::numeric_limits<double>::min());
          // A kernel cut by a boundary has its centroid displaced by ~1.1 sqrt(t) (half-plane);
          // no t fixes such a point, so it does not vote. Interior quadrature noise stays far below.
          if (m1.norm() > 0.3 * std::sqrt(t) * m0)
            continue;
          errors[k][static_cast<std::size_t>(s)] = std::max(std::abs(m0 / m0_expected - 1.0), anisotropy);
          // The continuous kernel's tangent second moment is 4 t (times the share the cutoff keeps).
          trace_errors[k][static_cast<std::size_t>(s)] = m2.trace() / (4.0 * t * m2_kept) - 1.0;
        }
      }
      std::vector<CandidateMoments> result(count);
      for (std::size_t k = 0; k < count; ++k) {
        std::vector<double> voting, voting_trace;
        voting.reserve(errors[k].size());
        voting_trace.reserve(errors[k].size());
        std::size_t unresolved = 0;
        for (std::size_t s = 0; s < errors[k].size(); ++s)
          if (!std::isnan(errors[k][s])) {
            voting.push_back(errors[k][s]);
            if (std::isfinite(trace_errors[k][s])) // NaN where a direct caller's normal or area is
              voting_trace.push_back(trace_errors[k][s]);
            unresolved += errors[k][s] > kUnresolvedMomentError ? 1 : 0;
          }
        if (voting.empty())
          continue;
        result[k].error = percentile(voting, 0.9);
        result[k].unresolved_share = static_cast<double>(unresolved) / voting.size();
        if (!voting_trace.empty())
          result[k].trace_error = median(voting_trace);
      }
      return result;
    };
    std::vector<CandidateMoments> measured = measure(factors); // one per entry of `factors`
    // First candidate within tolerance; if none is, the one with the smallest error (on strongly
    // curved or noisy clouds the error can grow with t, so the widest kernel is not the safest).
    int chosen = 0;
    double smallest = std::numeric_limits<double>::infinity();
    bool converged = false;
    for (int k = 0; k < ladder; ++k) {
      if (!converged && measured[k].error <= options.moment_tolerance) {
        chosen = k;
        converged = true;
      }
      if (!converged && measured[k].error < smallest) {
        smallest = measured[k].error;
        chosen = k;
      }
    }
    double chosen_factor = factors[chosen];
    CandidateMoments at_chosen = measured[chosen];
    auto record = [&](double f, const CandidateMoments& m) {
      factors.push_back(f);
      measured.push_back(m);
    };
    // Between a failing rung and the first passing one, a smaller passing t is sought by regula
    // falsi on log(error) against log(t), until a step passes (the error falls as a power of t on
    // irregular clouds, ~t^-1.3 on random ones): the rule's answer should not depend on the
    // ladder's resolution, and a cloud whose error at 2.83 h^2 is just above the tolerance would
    // otherwise get 1.4x the nonzeros of one just below it.
    if (converged && chosen > 0 && options.refinement_steps > 0) {
      double lo = factors[chosen - 1], lo_error = measured[chosen - 1].error;
      for (int step = 0; step < options.refinement_steps; ++step) {
        if (!(lo_error > options.moment_tolerance) || !(at_chosen.error > 0.0) || !std::isfinite(lo_error))
          break;
        const double slope = std::log(at_chosen.error / lo_error) / std::log(chosen_factor / lo);
        if (!(slope < 0.0))
          break;
        // Aimed a little inside the tolerance: the 90th percentile of 2,000 samples is itself
        // uncertain by ~1 %, and a step aimed at the tolerance itself fails half the time.
        double f = lo * std::pow(kRefinementTarget * options.moment_tolerance / lo_error, 1.0 / slope);
        f = std::min(std::max(f, lo), chosen_factor);
        const CandidateMoments m = measure({f})[0];
        record(f, m);
        if (m.error <= options.moment_tolerance) {
          chosen_factor = f;
          at_chosen = m;
          break;
        }
        else {
          lo = f;
          lo_error = m.error;
        }
      }
    }
    // Directional aliasing (see kAliasingTolerance): while the kernel's second moment comes
    // markedly closer to its continuous value one ladder step up, the sampling is too coarse along
    // some direction for this t, and t goes up that step, provided the moment test does not get
    // worse there.
    int aliasing_steps = 0;
    bool aliasing_unresolved = false;
    if (options.raise_heat_time_for_aliasing) {
      // A step needs a deficit larger than the tolerance to begin with (aliasing across lines on
      // which the points lie takes from the second moment; noise adds to it, and can shrink with t
      // as well): clouds without one are not probed at all (a probe beyond the collected reach
      // costs a wider collection).
      while (at_chosen.trace_error < -kAliasingTolerance) {
        double next = chosen_factor * std::sqrt(2.0);
        if (next > kLargestAliasingFactor * (1.0 + 1e-12)) {
          // The next step is not measured: say so where the last one was still taken for aliasing.
          aliasing_unresolved = aliasing_steps > 0;
          break;
        }
        // One step above a rung is the next rung, already measured (the usual case).
        const auto known = std::find_if(factors.begin(), factors.end(),
                                        [&](double f) { return std::abs(f - next) <= 1e-12 * next; });
        CandidateMoments m;
        if (known != factors.end()) {
          next = *known;
          m = measured[static_cast<std::size_t>(known - factors.begin())];
        }
        else {
          // Collected out to exactly this step: a cloud that takes it is aliased and rare, one
          // that stops here pays no more than it must.
          if (next > collected_factor * (1.0 + 1e-12))
            collect(next);
          m = measure({next})[0];
          record(next, m);
        }
        // Taken where the deficit shrinks by more than the tolerance and the moment test stays
        // within its tolerance there (or at least gets no worse). A NaN (no sample votes) stops.
        if (!(std::abs(at_chosen.trace_error) - std::abs(m.trace_error) > kAliasingTolerance) ||
            !(m.error <= std::max(options.moment_tolerance, at_chosen.error)))
          break;
        chosen_factor = next;
        at_chosen = m;
        ++aliasing_steps;
      }
      converged = converged || at_chosen.error <= options.moment_tolerance;
    }
    const double chosen_error = at_chosen.error;
    parameters.t = chosen_factor * h2;
    // Cutoff: the smallest c' <= c whose truncated tail of the kernel's second moment,
    // (1 + u) e^-u with u = c'^2 / 4, is within `cutoff_error_share` of the moment error the
    // sampling leaves at the chosen t. The correction below restores that tail in the continuum;
    // what it leaves is a fraction of the tail, so this keeps the cutoff's error an order below the
    // sampling's. Quasi-uniform clouds (moment error ~1e-4 to 1e-3) keep c; random ones (~0.025)
    // get c' ~ 6, i.e. 0.73x the nonzeros, at unchanged eigenvalue errors (docs/OPERATOR.md).
    double cut = c;
    if (options.cutoff_error_share > 0.0 && std::isfinite(chosen_error)) {
      const double allowed = options.cutoff_error_share * chosen_error;
      double u_lo = 0.0, u_hi = c * c / 4.0; // tail(u) = (1 + u) e^-u decreases in u
      if (cutSecondMomentFraction(u_hi) < allowed) {
        for (int it = 0; it < 60; ++it) {
          const double u = 0.5 * (u_lo + u_hi);
          (cutSecondMomentFraction(u) <= allowed ? u_hi : u_lo) = u;
        }
        cut = std::max(options.smallest_cutoff_factor, 2.0 * std::sqrt(u_hi));
      }
    }
    parameters.delta = std::min(c, cut) * std::sqrt(parameters.t);
    if (selection) {
      selection->factors = factors;
      selection->moment_error.clear();
      selection->trace_error.clear();
      for (const CandidateMoments& m : measured) {
        selection->moment_error.push_back(m.error);
        selection->trace_error.push_back(m.trace_error);
      }
      selection->chosen_factor = chosen_factor;
      selection->chosen_error = chosen_error;
      selection->cutoff_factor = std::min(c, cut);
      selection->converged = converged;
      selection->unresolved_share = at_chosen.unresolved_share;
      selection->sampled_density_ratio = sampled_density_ratio;
      selection->aliasing_steps = aliasing_steps;
      selection->aliasing_unresolved = aliasing_unresolved;
    }
    break;
  }
  }
  parameters.cutoff_correction = 1.0;
  if (options.correct_cutoff && parameters.t > 0.0) {
    const double u = parameters.delta * parameters.delta / (4.0 * parameters.t);
    parameters.cutoff_correction = 1.0 / truncatedSecondMomentFraction(u);
  }
  parameters.normal_consistent = options.coupling == SheetCoupling::kNormalConsistent;
}

} // namespace pcl_pbmh
