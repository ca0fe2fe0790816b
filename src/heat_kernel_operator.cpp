/*
 * pcl_pbmh: PB-MHB operator assembly and heat-time selection (see heat_kernel_operator.h).
 */
#include <pcl_pbmh/heat_kernel_operator.h>

#include "heat_kernel_pair_kernel.h"
#include "heat_kernel_pairs.h"
#include "huge_pages.h"
#include "radius_rows.h"
#include "weighted_squared_differences.h"

#include <pcl/kdtree/kdtree_flann.h>
#include <pcl/point_types.h>

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include <omp.h>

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

/// Part of the chord's climb out of the tangent planes that the turning of the normals does not
/// explain (0 on a smooth sheet, ~ the noise on a noisy one, ~ the gap across two sheets).
/// Points p_i, p_j, unit normals n_i, n_j, d2 = |p_j - p_i|^2.
inline double
unexplainedOffset(const Eigen::Vector3d& pi, const Eigen::Vector3d& ni, const Eigen::Vector3d& pj,
                  const Eigen::Vector3d& nj, double d2)
{
  const Eigen::Vector3d d = pj - pi;
  const double offset = std::max(std::abs(ni.dot(d)), std::abs(nj.dot(d)));
  // sin(theta / 2) of the angle theta between the (unoriented) normals, from |n_i x n_j| and
  // |n_i . n_j| without acos (accurate for small angles).
  const double sin_theta = ni.cross(nj).norm();
  const double cos_theta = std::abs(ni.dot(nj));
  const double sin_half = sin_theta / std::sqrt(2.0 * (1.0 + cos_theta));
  return offset - std::sqrt(d2) * sin_half;
}

/// The sheet rule's allowance for normal-estimation error: sin(2 degrees) of the chord.
inline double
sheetSlack()
{
  return std::sin(2.0 * M_PI / 180.0);
}

/// The sheet rule's allowance for measurement noise, from the two points' sheet noise (0 without).
inline double
sheetNoiseAllowance(double noise_i, double noise_j)
{
  return 3.0 * std::max(noise_i, noise_j);
}

/// The kNormalConsistent decision for one pair (see SheetCoupling): points p_i, p_j, unit normals
/// n_i, n_j, d2 = |p_j - p_i|^2, allowance from sheetNoiseAllowance(), slack = sheetSlack().
/// Symmetric in i and j, bit for bit. The one definition that both the parameter selection
/// (SheetTest) and the assembly (HeatKernelPairs::coupled) decide with.
inline bool
sheetCoupled(const Eigen::Vector3d& pi, const Eigen::Vector3d& ni, const Eigen::Vector3d& pj,
             const Eigen::Vector3d& nj, double d2, double allowance, double slack)
{
  return unexplainedOffset(pi, ni, pj, nj, d2) <= std::sqrt(d2) * slack + allowance;
}

/// The kNormalConsistent pair rule on point-indexed arrays.
struct SheetTest
{
  const Eigen::Matrix3Xd& points;
  const Eigen::Matrix3Xd& normals;
  const Eigen::VectorXd& noise;
  bool enabled;
  double slack = sheetSlack();

  bool
  operator()(Eigen::Index i, Eigen::Index j, double d2) const
  {
    if (!enabled)
      return true;
    const double allowance = noise.size() > 0 ? sheetNoiseAllowance(noise(i), noise(j)) : 0.0;
    return sheetCoupled(points.col(i), normals.col(i), points.col(j), normals.col(j), d2, allowance, slack);
  }
};

/// The q-quantile (0..1) by nearest rank.
double
percentile(std::vector<double> v, double q)
{
  const std::size_t k = std::min(v.size() - 1, static_cast<std::size_t>(q * static_cast<double>(v.size())));
  std::nth_element(v.begin(), v.begin() + k, v.end());
  return v[k];
}

unsigned int
resolveThreads(unsigned int num_threads)
{
  return num_threads == 0 ? static_cast<unsigned int>(omp_get_num_procs()) : num_threads;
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
#pragma omp parallel num_threads(resolveThreads(num_threads))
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
      const std::size_t kk = std::min(near.size(), static_cast<std::size_t>(k));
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
      scale(i) = sum / static_cast<double>(chosen.size()) / h2;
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
  const int threads = static_cast<int>(resolveThreads(num_threads));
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
        const double r = unexplainedOffset(pi, ni, Eigen::Vector3d(c.x[k], c.y[k], c.z[k]), normalAt(c.position[k]),
                                           c.d2[k]);
        sum += r > 0.0 ? r * r : 0.0;
        ++count;
      }
      noise(grid.pointAt(si)) = count > 0 ? std::sqrt(sum / count) : 0.0;
    }
  });
  return noise;
}

void
selectHeatKernelParameters(const Eigen::Matrix3Xd& points, const Eigen::Matrix3Xd& normals,
                           const Eigen::VectorXd& sheet_noise, const Eigen::VectorXd& areas,
                           const Eigen::VectorXd& heat_time_scale, double spacing,
                           double paper_epsilon, const HeatKernelOptions& options, OperatorParameters& parameters,
                           HeatTimeSelection* selection)
{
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
    // lie between two rungs) is narrower, and the loop below cuts each at its own c sqrt(t).
    std::vector<int> sample_index(static_cast<std::size_t>(samples));
    std::vector<double> sample_reach(static_cast<std::size_t>(samples));
    const double widest_rung = *std::max_element(factors.begin(), factors.end());
    for (Eigen::Index s = 0; s < samples; ++s) {
      const Eigen::Index i = (s * N) / samples;
      const double rho = local ? 0.5 * (heat_time_scale(i) + rho_max) : 1.0;
      sample_index[static_cast<std::size_t>(s)] = static_cast<int>(i);
      sample_reach[static_cast<std::size_t>(s)] = c * std::sqrt(widest_rung * h2 * rho) * (1.0 + 1e-6) + 1e-6 * spacing;
    }
    std::vector<std::vector<int>> near =
        detail::pointsNearQueries(points, sample_index, sample_reach, static_cast<int>(resolveThreads(0)));
    const double m0_expected = 1.0 - std::exp(-c * c / 4.0);
    // Per sample, what its coupled neighbours contribute independently of the candidate t:
    // squared distance, tangent offset, area, pair factor. Computed once for every candidate
    // (the ladder's and each refinement step's), not once per call below: reading the neighbours'
    // columns is a cache miss per neighbour on a random-order cloud, and the sheet test is not
    // free. Sample s owns the slice [near_begin[s], near_begin[s] + coupled_count[s]) of flat
    // arrays sized by its neighbours (~600 per sample at the widest rung, ~60 MB for 2,000
    // samples): single large allocations, so their memory goes back to the system afterwards.
    std::vector<std::size_t> near_begin(static_cast<std::size_t>(samples) + 1, 0);
    for (Eigen::Index s = 0; s < samples; ++s)
      near_begin[s + 1] = near_begin[s] + near[static_cast<std::size_t>(s)].size();
    std::vector<int> coupled_count(static_cast<std::size_t>(samples), -1); // -1: non-finite sample
    std::vector<double> all_d2(near_begin[samples]), all_area(near_begin[samples]), all_factor(near_begin[samples]);
    std::vector<Eigen::Vector3d> all_dt(near_begin[samples]);
#pragma omp parallel for num_threads(resolveThreads(0)) schedule(dynamic, 16)
    for (Eigen::Index s = 0; s < samples; ++s) {
      const Eigen::Index i = sample_index[static_cast<std::size_t>(s)];
      if (!points.col(i).allFinite())
        continue;
      const Eigen::Vector3d n = normals.col(i);
      const Eigen::Matrix3d tangent = Eigen::Matrix3d::Identity() - n * n.transpose();
      const SheetTest coupled{points, normals, sheet_noise, options.coupling == SheetCoupling::kNormalConsistent};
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
    std::vector<std::vector<int>>().swap(near);
    // 90th percentile over the samples of the moment error of each candidate factor (t = f h^2),
    // measured with the kernel truncated at c sqrt(t).
    auto momentErrors = [&](const std::vector<double>& candidates) {
      const std::size_t count = candidates.size();
      // NaN marks a sample whose kernel is cut by a boundary at that t, or a non-finite sample
      // (neither votes, see below).
      std::vector<std::vector<double>> errors(
          count, std::vector<double>(samples, std::numeric_limits<double>::quiet_NaN()));
#pragma omp parallel for num_threads(resolveThreads(0)) schedule(dynamic, 16)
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
          const bool cut_by_boundary = m1.norm() > 0.3 * std::sqrt(t) * m0;
          errors[k][static_cast<std::size_t>(s)] = cut_by_boundary
                                                       ? std::numeric_limits<double>::quiet_NaN()
                                                       : std::max(std::abs(m0 / m0_expected - 1.0), anisotropy);
        }
      }
      std::vector<double> result(count);
      for (std::size_t k = 0; k < count; ++k) {
        std::vector<double> voting;
        voting.reserve(errors[k].size());
        for (double e : errors[k])
          if (!std::isnan(e))
            voting.push_back(e);
        result[k] = voting.empty() ? std::numeric_limits<double>::infinity() : percentile(voting, 0.9);
      }
      return result;
    };
    std::vector<double> moment_error = momentErrors(factors);
    // First candidate within tolerance; if none is, the one with the smallest error (on strongly
    // curved or noisy clouds the error can grow with t, so the widest kernel is not the safest).
    int chosen = 0;
    double smallest = std::numeric_limits<double>::infinity();
    bool converged = false;
    for (int k = 0; k < ladder; ++k) {
      if (!converged && moment_error[k] <= options.moment_tolerance) {
        chosen = k;
        converged = true;
      }
      if (!converged && moment_error[k] < smallest) {
        smallest = moment_error[k];
        chosen = k;
      }
    }
    double chosen_factor = factors[chosen], chosen_error = moment_error[chosen];
    // Between a failing rung and the first passing one, a smaller passing t is sought by regula
    // falsi on log(error) against log(t), until a step passes (the error falls as a power of t on
    // irregular clouds, ~t^-1.3 on random ones): the rule's answer should not depend on the
    // ladder's resolution, and a cloud whose error at 2.83 h^2 is just above the tolerance would
    // otherwise get 1.4x the nonzeros of one just below it.
    if (converged && chosen > 0 && options.refinement_steps > 0) {
      double lo = factors[chosen - 1], lo_error = moment_error[chosen - 1];
      for (int step = 0; step < options.refinement_steps; ++step) {
        if (!(lo_error > options.moment_tolerance) || !(chosen_error > 0.0) || !std::isfinite(lo_error))
          break;
        const double slope = std::log(chosen_error / lo_error) / std::log(chosen_factor / lo);
        if (!(slope < 0.0))
          break;
        // Aimed a little inside the tolerance: the 90th percentile of 2,000 samples is itself
        // uncertain by ~1 %, and a step aimed at the tolerance itself fails half the time.
        double f = lo * std::pow(kRefinementTarget * options.moment_tolerance / lo_error, 1.0 / slope);
        f = std::min(std::max(f, lo), chosen_factor);
        const double e = momentErrors({f})[0];
        factors.push_back(f);
        moment_error.push_back(e);
        if (e <= options.moment_tolerance) {
          chosen_factor = f;
          chosen_error = e;
          break;
        }
        else {
          lo = f;
          lo_error = e;
        }
      }
    }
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
      selection->moment_error = moment_error;
      selection->chosen_factor = chosen_factor;
      selection->chosen_error = chosen_error;
      selection->cutoff_factor = std::min(c, cut);
      selection->converged = converged;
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

namespace {

/// The pairs of the heat-kernel operator, visited without storing them: grid queries (see
/// radius_rows.h), the pair rule and the weights (the vector kernel of heat_kernel_pair_kernel.h
/// plus the exact sheet rule for what its fast test leaves undecided), shared by the assembly and
/// by detail::heatKernelQuadraticForms so that both see exactly the same pairs and weights.
class HeatKernelPairs
{
public:
  HeatKernelPairs(const Eigen::Matrix3Xd& points, const Eigen::Matrix3Xd& normals, const Eigen::VectorXd& sheet_noise,
                  const Eigen::VectorXd& areas, const Eigen::VectorXd& heat_time_scale,
                  const OperatorParameters& parameters, SheetCoupling coupling, int threads)
    : sheet_(coupling == SheetCoupling::kNormalConsistent)
    , has_noise_(sheet_ && sheet_noise.size() > 0)
    , local_(heat_time_scale.size() > 0)
    , grid_(validated(points, normals, sheet_noise, areas, heat_time_scale, parameters, sheet_),
            parameters.delta * (local_ ? std::sqrt(heat_time_scale.maxCoeff()) : 1.0), threads)
  {
    const double t = parameters.t;
    rule_.grid_r2 = grid_.squaredRadius();
    rule_.local = local_;
    rule_.delta2 = parameters.delta * parameters.delta;
    rule_.sheet = sheet_;
    rule_.has_noise = has_noise_;
    rule_.slack = sheetSlack();
    rule_.t = t;
    rule_.correction = parameters.cutoff_correction;
    rule_.scale = parameters.cutoff_correction / (4.0 * M_PI * t * t);
    rule_.inv4t = 1.0 / (4.0 * t);
    const int F = grid_.finiteCount();
    // What each pair reads, in grid order (contiguous per cell, unlike the point order).
    g_area_.resize(F);
    g_rho_.resize(local_ ? F : 0);
    for (int s = 0; local_ && s < F; ++s)
      g_rho_[s] = heat_time_scale(grid_.pointAt(s));
    g_normal_.resize(sheet_ ? 3 * static_cast<std::size_t>(F) : 0);
    g_noise_.resize(has_noise_ ? F : 0);
    double normal_l1 = 1.0;
    for (int s = 0; s < F; ++s) {
      const int i = grid_.pointAt(s);
      g_area_[s] = areas(i);
      if (sheet_) {
        for (int k = 0; k < 3; ++k)
          g_normal_[3 * static_cast<std::size_t>(s) + k] = normals(k, i);
        const double l1 = std::abs(normals(0, i)) + std::abs(normals(1, i)) + std::abs(normals(2, i));
        if (l1 > normal_l1) // NaN never gets here (and takes the exact path below)
          normal_l1 = l1;
      }
      if (has_noise_)
        g_noise_[s] = sheet_noise(i);
    }
    // The sheet rule is decided exactly as SheetTest does, but most pairs are accepted by the
    // kernel's cheaper sufficient condition: since sqrt(d2) sin(theta/2) >= 0, offset <= sqrt(d2)
    // slack + allowance implies SheetTest's inequality. The offset computed there may differ from
    // SheetTest's by the rounding of two 3-term dot products (< 4 eps |n|_1 |d| each); the margin
    // covers twice that, so the fast test never accepts a pair SheetTest rejects. Pairs it does
    // not accept are decided by SheetTest's formula itself (exactlyCoupled()). On smooth clouds
    // nearly every pair takes the fast test (no normal-turning terms: one sqrt, no cross product).
    rule_.margin = 8.0 * std::numeric_limits<double>::epsilon() * normal_l1;
  }

  const detail::RadiusGrid& grid() const { return grid_; }
  double squaredRadius() const { return grid_.squaredRadius(); }

  /// Per-thread copies of the attributes of a cell's candidates (structure of arrays) and the
  /// per-query results: squared distances, statuses, coupled candidates, weights.
  struct Attributes
  {
    std::vector<double> area, nx, ny, nz, noise, rho;
    std::vector<double> d2;
    std::vector<std::int64_t> status;
    std::vector<int> pairs;
    std::vector<double> weights;
  };

  /// Copy the attributes of the cell's candidates (gathered into c) into a and size its results.
  void
  gather(const detail::CellCandidates& c, Attributes& a) const
  {
    const int m = c.size();
    const std::size_t size = static_cast<std::size_t>(m);
    a.area.resize(size);
    for (int k = 0; k < m; ++k)
      a.area[k] = g_area_[static_cast<std::size_t>(c.position[k])];
    if (local_) {
      a.rho.resize(size);
      for (int k = 0; k < m; ++k)
        a.rho[k] = g_rho_[static_cast<std::size_t>(c.position[k])];
    }
    if (sheet_) {
      a.nx.resize(size);
      a.ny.resize(size);
      a.nz.resize(size);
      for (int k = 0; k < m; ++k) {
        const std::size_t s = static_cast<std::size_t>(c.position[k]);
        a.nx[k] = g_normal_[3 * s];
        a.ny[k] = g_normal_[3 * s + 1];
        a.nz[k] = g_normal_[3 * s + 2];
      }
    }
    if (has_noise_) {
      a.noise.resize(size);
      for (int k = 0; k < m; ++k)
        a.noise[k] = g_noise_[static_cast<std::size_t>(c.position[k])];
    }
    a.d2.resize(size);
    a.weights.resize(size);
    // compactHits reads the statuses and writes the hits in blocks of 8.
    a.status.resize(size + 8);
    a.pairs.resize(size + 8);
  }

  /** \brief The candidates k in [begin, c.size()) coupled to the query at sorted position si and
   *  passing keep(k) (the caller's exclusion of the query itself or of one side of each pair),
   *  in candidate order, into a.pairs[0, n); returns n. a.d2 then holds their squared distances.
   *  Coupled: within the grid radius and the pair's cutoff (delta, or delta sqrt((rho_i + rho_j)
   *  / 2) with a local heat time) and exactly SheetTest's decision. */
  template <typename Keep>
  int
  coupledCandidates(const detail::CellCandidates& c, Attributes& a, int si, int begin, Keep keep) const
  {
    const int m = c.size();
    detail::classifyPairs(rule_, query(si), view(c, a), begin, m, a.d2.data(), a.status.data());
    const std::int64_t* status = a.status.data();
    int* pairs = a.pairs.data();
    const int hits = detail::compactHits(status, begin, m, pairs);
    int n = 0; // pairs[n] is written after pairs[p], p >= n, was read: in place
    for (int p = 0; p < hits; ++p) {
      const int k = pairs[p];
      std::int64_t s = status[k];
      if (s == detail::kPairUndecided)
        s = exactlyCoupled(c, a, si, k) ? detail::kPairCoupled : detail::kPairNotCoupled;
      pairs[n] = k;
      n += static_cast<int>(s == detail::kPairCoupled) & static_cast<int>(keep(k));
    }
    return n;
  }

  /// a.weights[p] = w_ij = -S_ij for the first n of a.pairs (coupledCandidates()) of the query at
  /// sorted position si; S_ij and S_ji are bitwise equal (see pairWeights()).
  void
  weights(const detail::CellCandidates& c, Attributes& a, int si, int n) const
  {
    detail::pairWeights(rule_, query(si), view(c, a), a.d2.data(), a.pairs.data(), n, a.weights.data());
  }

private:
  detail::PairQuery
  query(int si) const
  {
    const double* q = grid_.xyz(si);
    detail::PairQuery p{q[0], q[1], q[2], 0.0, 0.0, 0.0, 0.0, 1.0, g_area_[static_cast<std::size_t>(si)]};
    if (sheet_) {
      const double* n = &g_normal_[3 * static_cast<std::size_t>(si)];
      p.nx = n[0];
      p.ny = n[1];
      p.nz = n[2];
    }
    if (has_noise_)
      p.noise = g_noise_[static_cast<std::size_t>(si)];
    if (local_)
      p.rho = g_rho_[static_cast<std::size_t>(si)];
    return p;
  }

  static detail::PairCandidates
  view(const detail::CellCandidates& c, const Attributes& a)
  {
    detail::PairCandidates v;
    v.x = c.x.data();
    v.y = c.y.data();
    v.z = c.z.data();
    v.nx = a.nx.empty() ? nullptr : a.nx.data();
    v.ny = a.ny.empty() ? nullptr : a.ny.data();
    v.nz = a.nz.empty() ? nullptr : a.nz.data();
    v.noise = a.noise.empty() ? nullptr : a.noise.data();
    v.rho = a.rho.empty() ? nullptr : a.rho.data();
    v.area = a.area.data();
    return v;
  }

  /// The sheet rule itself for a pair the kernel left undecided, on the grid-ordered copies: the
  /// same numbers as SheetTest's, so the same decision, without reading the point-ordered arrays
  /// at random (noisy clouds send many pairs here).
  bool
  exactlyCoupled(const detail::CellCandidates& c, const Attributes& a, int si, int k) const
  {
    const double* q = grid_.xyz(si);
    const double* ni = &g_normal_[3 * static_cast<std::size_t>(si)];
    const double allowance = has_noise_ ? sheetNoiseAllowance(g_noise_[si], a.noise[k]) : 0.0;
    return sheetCoupled(Eigen::Vector3d(q[0], q[1], q[2]), Eigen::Vector3d(ni[0], ni[1], ni[2]),
                        Eigen::Vector3d(c.x[k], c.y[k], c.z[k]), Eigen::Vector3d(a.nx[k], a.ny[k], a.nz[k]),
                        a.d2[k], allowance, rule_.slack);
  }

private:
  static const Eigen::Matrix3Xd&
  validated(const Eigen::Matrix3Xd& points, const Eigen::Matrix3Xd& normals, const Eigen::VectorXd& sheet_noise,
            const Eigen::VectorXd& areas, const Eigen::VectorXd& heat_time_scale,
            const OperatorParameters& parameters, bool sheet)
  {
    const Eigen::Index N = points.cols();
    if (areas.size() != N || (sheet && normals.cols() != N))
      throw std::invalid_argument("assembleHeatKernelOperator: sizes of points, normals and areas differ");
    if (sheet && sheet_noise.size() != 0 && sheet_noise.size() != N)
      throw std::invalid_argument(
          "assembleHeatKernelOperator: sheet_noise must be empty or have one value per point");
    if (!(parameters.t > 0.0) || !(parameters.delta > 0.0) || !std::isfinite(parameters.t) ||
        !std::isfinite(parameters.delta))
      throw std::invalid_argument("assembleHeatKernelOperator: t and delta must be positive and finite");
    if (heat_time_scale.size() != 0 &&
        (heat_time_scale.size() != N || !(heat_time_scale.array() > 0.0).all() || !heat_time_scale.allFinite()))
      throw std::invalid_argument(
          "assembleHeatKernelOperator: heat_time_scale must be empty or hold one positive finite value per point");
    return points;
  }

  bool sheet_;
  bool has_noise_;
  bool local_;
  detail::RadiusGrid grid_;
  detail::HeatKernelPairRule rule_;
  std::vector<double> g_area_, g_normal_, g_noise_, g_rho_;
};

} // namespace

LaplaceOperator
assembleHeatKernelOperator(const Eigen::Matrix3Xd& points, const Eigen::Matrix3Xd& normals,
                           const Eigen::VectorXd& sheet_noise, const Eigen::VectorXd& areas,
                           const Eigen::VectorXd& heat_time_scale, const OperatorParameters& parameters,
                           SheetCoupling coupling, unsigned int num_threads, const ProgressCallback& progress)
{
  const Eigen::Index N = points.cols();
  // Memory: S is written straight into its compressed arrays (one count pass, one fill pass over
  // the same grid queries), without storing the radius graph first. The graph (int + double per
  // edge) would double the peak: ~24 instead of ~12 bytes per nonzero, i.e. ~10 GB instead of
  // ~5 GB for a million uniformly random points (435 nonzeros per row).
  const int threads = static_cast<int>(resolveThreads(num_threads));
  const HeatKernelPairs pairs(points, normals, sheet_noise, areas, heat_time_scale, parameters, coupling,
                              threads); // validates
  const detail::RadiusGrid& grid = pairs.grid();
  const int F = grid.finiteCount();

  // Column i of S (== row i, S is symmetric): the coupled neighbours plus the diagonal. Points not
  // in the grid (non-finite) keep only their (zero) diagonal.
  std::vector<Eigen::Index> column_size(N + 1, 1);
  column_size[0] = 0;
  // Progress: each pass covers half (the fill pass does the same queries plus the weights).
  detail::ParallelProgress count_progress(&progress, F, 0.0, 0.5);
  detail::ParallelProgress fill_progress(&progress, F, 0.5, 1.0);
  // Pass 1, row lengths: each unordered pair is tested once, from its lower sorted position, and
  // counted for both of its rows (half the distances and pair tests of a pass over all
  // candidates). Exact because the pair rule is symmetric in the two points bit for bit; the fill
  // pass, which tests every pair from both sides, checks that the counts match. Counted by sorted
  // position (a pair's partner is near in that order); a partner's row may belong to a cell
  // another thread is counting, so each cell adds its partners' counts atomically, once per
  // candidate. Integers: the counts do not depend on the thread count or the schedule.
  std::vector<int> row_count(F, 1); // by sorted position; 1 for the diagonal
  struct CountScratch
  {
    HeatKernelPairs::Attributes attributes;
    std::vector<int> partner; // coupled pairs per candidate, from this cell's queries
  };
  detail::forEachCellWithScratch<CountScratch>(grid, threads, detail::CandidateSet::kLaterInGridOrder,
                                               [&](detail::CellCandidates& c, CountScratch& scratch, int u) {
    HeatKernelPairs::Attributes& a = scratch.attributes;
    std::vector<int>& partner = scratch.partner;
    pairs.gather(c, a);
    partner.assign(static_cast<std::size_t>(c.size()), 0);
    const int first = grid.cellBegin(u);
    for (int si = first; si < grid.cellEnd(u); ++si) {
      // The cell's own points come first among its later candidates, in sorted order: candidate
      // si - first + 1 is the first one after the query.
      const int n = pairs.coupledCandidates(c, a, si, si - first + 1, [](int) { return true; });
      for (int p = 0; p < n; ++p)
        ++partner[a.pairs[p]];
#pragma omp atomic
      row_count[si] += n;
    }
    for (int k = 0; k < c.size(); ++k)
      if (partner[k] != 0) {
#pragma omp atomic
        row_count[c.position[k]] += partner[k];
      }
  }, &count_progress);
  for (int s = 0; s < F; ++s)
    column_size[grid.pointAt(s) + 1] = row_count[s];
  std::vector<int>().swap(row_count);
  for (Eigen::Index i = 0; i < N; ++i)
    column_size[i + 1] += column_size[i];
  if (column_size[N] > static_cast<Eigen::Index>(std::numeric_limits<int>::max()))
    throw std::length_error("assembleHeatKernelOperator: " + std::to_string(column_size[N]) +
                            " nonzeros exceed the 32-bit index range of the sparse matrix (use a smaller t or "
                            "fewer points)");

  LaplaceOperator op;
  op.stiffness.resize(N, N);
  op.stiffness.resizeNonZeros(column_size[N]);
  int* outer = op.stiffness.outerIndexPtr();
  int* inner = op.stiffness.innerIndexPtr();
  double* values = op.stiffness.valuePtr();
  detail::adviseHugePages(inner, sizeof(int) * static_cast<std::size_t>(column_size[N]));
  detail::adviseHugePages(values, sizeof(double) * static_cast<std::size_t>(column_size[N]));
  for (Eigen::Index i = 0; i <= N; ++i)
    outer[i] = static_cast<int>(column_size[i]);
  // Rows of non-finite points: a zero diagonal only.
  std::vector<char> in_grid(N, 0);
  for (int s = 0; s < F; ++s)
    in_grid[grid.pointAt(s)] = 1;
  for (Eigen::Index i = 0; i < N; ++i)
    if (!in_grid[i]) {
      inner[column_size[i]] = static_cast<int>(i);
      values[column_size[i]] = 0.0;
    }
  std::vector<char>().swap(in_grid);

  // Pass 2: candidates come in ascending point index, so each row is written in order, with the
  // diagonal in its sorted place and the row sum accumulated in ascending column order. A row
  // whose pairs do not match its count (which would mean the pair rule is not symmetric) is not
  // written, and is reported below.
  std::atomic<bool> counts_differ{false};
  detail::forEachCellWithScratch<HeatKernelPairs::Attributes>(grid, threads, detail::CandidateSet::kAllByPointIndex,
                                                              [&](detail::CellCandidates& c,
                                                                  HeatKernelPairs::Attributes& a, int u) {
    pairs.gather(c, a);
    for (int si = grid.cellBegin(u); si < grid.cellEnd(u); ++si) {
      const int i = grid.pointAt(si);
      const int* position = c.position.data();
      const int n = pairs.coupledCandidates(c, a, si, 0, [position, si](int k) { return position[k] != si; });
      pairs.weights(c, a, si, n);
      Eigen::Index out = column_size[i];
      if (out + n + 1 != column_size[i + 1]) {
        counts_differ.store(true, std::memory_order_relaxed);
        continue;
      }
      // The diagonal goes before the first neighbour with a larger index (or last).
      Eigen::Index diagonal = -1;
      double sum = 0.0;
      for (int p = 0; p < n; ++p) {
        const int j = c.index[a.pairs[p]];
        if (diagonal < 0 && j > i)
          diagonal = out++;
        const double w = a.weights[p];
        inner[out] = j;
        values[out] = -w;
        sum += w;
        ++out;
      }
      if (diagonal < 0)
        diagonal = out;
      inner[diagonal] = i;
      values[diagonal] = sum;
    }
  }, &fill_progress);
  if (counts_differ.load())
    throw std::logic_error("assembleHeatKernelOperator: the pair rule was not symmetric (row lengths differ between "
                           "the two passes); please report this cloud");
  if (progress)
    progress(1.0);
  op.mass = areas;
  op.sheet_noise = sheet_noise;
  op.heat_time_scale = heat_time_scale;
  op.parameters = parameters;
  op.parameters.type = OperatorType::kPbmhb;
  op.symmetric = true;
  return op;
}

namespace detail {

Eigen::VectorXd
heatKernelQuadraticForms(const Eigen::Matrix3Xd& points, const Eigen::Matrix3Xd& normals,
                         const Eigen::VectorXd& sheet_noise, const Eigen::VectorXd& areas,
                         const Eigen::VectorXd& heat_time_scale, const OperatorParameters& parameters,
                         SheetCoupling coupling, const Eigen::MatrixXd& H,
                         unsigned int num_threads, const ProgressCallback& progress)
{
  const int threads = static_cast<int>(resolveThreads(num_threads));
  const HeatKernelPairs pairs(points, normals, sheet_noise, areas, heat_time_scale, parameters, coupling,
                              threads); // validates
  if (H.rows() != points.cols())
    throw std::invalid_argument("heatKernelQuadraticForms: H must have one row per point");
  const detail::RadiusGrid& grid = pairs.grid();
  const Eigen::Index fields = H.cols();
  const int cells = grid.cellCount();
  // Rows of H in grid order, contiguous (n values per point): each cell reads the rows of its
  // candidates, which are then reused from cache by every query of the cell.
  Eigen::MatrixXd rows(fields, grid.finiteCount());
  for (int s = 0; s < grid.finiteCount(); ++s)
    rows.col(s) = H.row(grid.pointAt(s)).transpose();
  // h^T S h = sum over unordered coupled pairs of w_ij (h_i - h_j)^2 (S 1 = 0): a sum of positive
  // terms, so no cancellation between the diagonal and the off-diagonal part. Each pair is counted
  // once (j > i). Partial sums per cell, added in cell order: the result does not depend on the
  // thread count or the schedule.
  Eigen::MatrixXd partial = Eigen::MatrixXd::Zero(fields, cells);
  detail::ParallelProgress pair_progress(&progress, grid.finiteCount());
  struct FormScratch
  {
    HeatKernelPairs::Attributes attributes;
    std::vector<const double*> partners; // rows of the coupled candidates
  };
  detail::forEachCellWithScratch<FormScratch>(grid, threads, detail::CandidateSet::kAllInGridOrder,
                                              [&](detail::CellCandidates& c, FormScratch& scratch, int u) {
    HeatKernelPairs::Attributes& a = scratch.attributes;
    pairs.gather(c, a);
    double* acc = partial.col(u).data();
    // A point's coupled pairs first (j > i: each pair once), then one call of the vector kernel
    // for all of them.
    std::vector<const double*>& partners = scratch.partners;
    for (int si = grid.cellBegin(u); si < grid.cellEnd(u); ++si) {
      const int i = grid.pointAt(si);
      const int* index = c.index.data();
      const int n = pairs.coupledCandidates(c, a, si, 0, [index, i](int k) { return index[k] > i; });
      pairs.weights(c, a, si, n);
      partners.resize(static_cast<std::size_t>(n));
      for (int p = 0; p < n; ++p)
        partners[p] = rows.col(c.position[a.pairs[p]]).data();
      detail::addWeightedSquaredDifferences(rows.col(si).data(), partners.data(), a.weights.data(),
                                            static_cast<std::size_t>(n), fields, acc);
    }
  }, &pair_progress);
  Eigen::VectorXd forms = Eigen::VectorXd::Zero(fields);
  for (int u = 0; u < cells; ++u)
    forms += partial.col(u);
  if (progress)
    progress(1.0);
  return forms;
}

} // namespace detail

} // namespace pcl_pbmh
