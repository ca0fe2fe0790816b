/*
 * pcl_pbmh: PB-MHB operator assembly and heat-time selection (see heat_kernel_operator.h).
 */
#include <pcl_pbmh/heat_kernel_operator.h>
#include <pcl_pbmh/radius_graph.h>

#include <pcl/kdtree/kdtree_flann.h>
#include <pcl/point_types.h>

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include <omp.h>

namespace pcl_pbmh {
namespace {

/// Fraction of the 2D Gaussian's second moment lost by truncating at r^2 = 4 t u.
double
truncatedSecondMomentFraction(double u)
{
  return 1.0 - std::exp(-u) * (1.0 + u);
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

/// The kNormalConsistent pair rule (see SheetCoupling): symmetric in i and j, bit for bit.
/// Part of the chord's climb out of the tangent planes that the turning of the normals does not
/// explain (0 on a smooth sheet, ~ the noise on a noisy one, ~ the gap across two sheets).
inline double
unexplainedOffset(const Eigen::Matrix3Xd& points, const Eigen::Matrix3Xd& normals, Eigen::Index i, Eigen::Index j,
                  double d2)
{
  const Eigen::Vector3d d = points.col(j) - points.col(i);
  const double offset = std::max(std::abs(normals.col(i).dot(d)), std::abs(normals.col(j).dot(d)));
  // sin(theta / 2) of the angle theta between the (unoriented) normals, from |n_i x n_j| and
  // |n_i . n_j| without acos (accurate for small angles).
  const double sin_theta = normals.col(i).cross(normals.col(j)).norm();
  const double cos_theta = std::abs(normals.col(i).dot(normals.col(j)));
  const double sin_half = sin_theta / std::sqrt(2.0 * (1.0 + cos_theta));
  return offset - std::sqrt(d2) * sin_half;
}

/// The kNormalConsistent pair rule (see SheetCoupling): symmetric in i and j, bit for bit.
struct SheetTest
{
  const Eigen::Matrix3Xd& points;
  const Eigen::Matrix3Xd& normals;
  const Eigen::VectorXd& noise;
  bool enabled;
  double slack = std::sin(2.0 * M_PI / 180.0); // normal-estimation error allowance

  bool
  operator()(Eigen::Index i, Eigen::Index j, double d2) const
  {
    if (!enabled)
      return true;
    const double allowance = noise.size() > 0 ? 3.0 * std::max(noise(i), noise(j)) : 0.0;
    return unexplainedOffset(points, normals, i, j, d2) <= std::sqrt(d2) * slack + allowance;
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
estimateSheetNoise(const Eigen::Matrix3Xd& points, const Eigen::Matrix3Xd& normals, double spacing,
                   unsigned int num_threads)
{
  const Eigen::Index N = points.cols();
  Eigen::VectorXd noise = Eigen::VectorXd::Zero(N);
  if (N == 0 || !(spacing > 0.0))
    return noise;
  const unsigned int threads = resolveThreads(num_threads);
  const RadiusGraph graph = buildRadiusGraph(points, 2.0 * spacing, threads);
#pragma omp parallel for schedule(dynamic, 1024) num_threads(threads)
  for (Eigen::Index i = 0; i < N; ++i) {
    double sum = 0.0;
    int count = 0;
    for (std::int64_t e = graph.offsets[i]; e < graph.offsets[i + 1]; ++e) {
      const double r = unexplainedOffset(points, normals, i, graph.indices[e], graph.squared_distances[e]);
      sum += r > 0.0 ? r * r : 0.0;
      ++count;
    }
    noise(i) = count > 0 ? std::sqrt(sum / count) : 0.0;
  }
  return noise;
}

void
selectHeatKernelParameters(const Eigen::Matrix3Xd& points, const Eigen::Matrix3Xd& normals,
                           const Eigen::VectorXd& sheet_noise, const Eigen::VectorXd& areas, double spacing,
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
    const int candidates = 5;
    std::vector<double> factors(candidates);
    for (int k = 0; k < candidates; ++k)
      factors[k] = std::pow(std::sqrt(2.0), k);
    const double max_radius = c * std::sqrt(factors.back() * h2);
    const Eigen::Index N = points.cols();
    const Eigen::Index samples = std::min<Eigen::Index>(N, std::max(1, options.moment_samples));
    // Deterministic, order-dependent only through the stride: spread over the whole index range.
    pcl::PointCloud<pcl::PointXYZ>::Ptr cloud(new pcl::PointCloud<pcl::PointXYZ>);
    cloud->resize(N);
    const Eigen::Vector3d origin = points.rowwise().mean();
    for (Eigen::Index i = 0; i < N; ++i)
      (*cloud)[i].getVector3fMap() = (points.col(i) - origin).cast<float>();
    pcl::KdTreeFLANN<pcl::PointXYZ> tree(false);
    tree.setInputCloud(cloud);
    // NaN marks a sample whose kernel is cut by a boundary at that t (excluded, see below).
    std::vector<std::vector<double>> errors(candidates, std::vector<double>(samples, 0.0));
    const double search_radius = max_radius * (1.0 + 1e-6) + 1e-6 * spacing;
#pragma omp parallel num_threads(resolveThreads(0))
    {
      pcl::Indices nn;
      std::vector<float> nn_d2;
#pragma omp for schedule(dynamic, 16)
      for (Eigen::Index s = 0; s < samples; ++s) {
        const Eigen::Index i = (s * N) / samples;
        tree.radiusSearch(static_cast<int>(i), search_radius, nn, nn_d2);
        const Eigen::Vector3d n = normals.col(i);
        const Eigen::Matrix3d tangent = Eigen::Matrix3d::Identity() - n * n.transpose();
        for (int k = 0; k < candidates; ++k) {
          const double t = factors[k] * h2;
          const double delta2 = c * c * t;
          const SheetTest coupled{points, normals, sheet_noise,
                                  options.coupling == SheetCoupling::kNormalConsistent};
          double m0 = 0.0;
          Eigen::Vector3d m1 = Eigen::Vector3d::Zero();
          Eigen::Matrix3d m2 = Eigen::Matrix3d::Zero();
          for (std::size_t q = 0; q < nn.size(); ++q) {
            const Eigen::Vector3d d = points.col(nn[q]) - points.col(i);
            const double d2 = d.squaredNorm();
            if (d2 > delta2 || !coupled(i, nn[q], d2))
              continue;
            const double g = areas(nn[q]) * std::exp(-d2 / (4.0 * t)) / (4.0 * M_PI * t);
            const Eigen::Vector3d dt = tangent * d;
            m0 += g;
            m1 += g * dt;
            m2 += g * (dt * dt.transpose());
          }
          const double u = c * c / 4.0;
          const double m0_expected = 1.0 - std::exp(-u);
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
          errors[k][s] = cut_by_boundary ? std::numeric_limits<double>::quiet_NaN()
                                         : std::max(std::abs(m0 / m0_expected - 1.0), anisotropy);
        }
      }
    }
    if (selection) {
      selection->factors = factors;
      selection->moment_error.clear();
    }
    int chosen = candidates - 1;
    bool converged = false;
    for (int k = 0; k < candidates; ++k) {
      std::vector<double> voting;
      voting.reserve(errors[k].size());
      for (double e : errors[k])
        if (!std::isnan(e))
          voting.push_back(e);
      const double e = voting.empty() ? std::numeric_limits<double>::infinity() : percentile(voting, 0.9);
      if (selection)
        selection->moment_error.push_back(e);
      if (!converged && e <= options.moment_tolerance) {
        chosen = k;
        converged = true;
      }
    }
    if (selection) {
      selection->chosen_factor = factors[chosen];
      selection->converged = converged;
    }
    parameters.t = factors[chosen] * h2;
    parameters.delta = c * std::sqrt(parameters.t);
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

LaplaceOperator
assembleHeatKernelOperator(const Eigen::Matrix3Xd& points, const Eigen::Matrix3Xd& normals,
                           const Eigen::VectorXd& sheet_noise, const Eigen::VectorXd& areas,
                           const OperatorParameters& parameters,
                           SheetCoupling coupling, unsigned int num_threads)
{
  const Eigen::Index N = points.cols();
  if (areas.size() != N || (coupling == SheetCoupling::kNormalConsistent && normals.cols() != N))
    throw std::invalid_argument("assembleHeatKernelOperator: sizes of points, normals and areas differ");
  if (!(parameters.t > 0.0) || !(parameters.delta > 0.0) || !std::isfinite(parameters.t) ||
      !std::isfinite(parameters.delta))
    throw std::invalid_argument("assembleHeatKernelOperator: t and delta must be positive and finite");
  const unsigned int threads = resolveThreads(num_threads);
  const RadiusGraph graph = buildRadiusGraph(points, parameters.delta, threads);

  const double t = parameters.t;
  const double scale = parameters.cutoff_correction / (4.0 * M_PI * t * t);
  const double inv4t = 1.0 / (4.0 * t);
  const SheetTest coupled{points, normals, sheet_noise, coupling == SheetCoupling::kNormalConsistent};

  // Column i of S (== row i, S is symmetric): the coupled neighbours plus the diagonal.
  std::vector<Eigen::Index> column_size(N + 1, 0);
#pragma omp parallel for schedule(dynamic, 1024) num_threads(threads)
  for (Eigen::Index i = 0; i < N; ++i) {
    Eigen::Index count = 1;
    for (std::int64_t e = graph.offsets[i]; e < graph.offsets[i + 1]; ++e)
      count += coupled(i, graph.indices[e], graph.squared_distances[e]) ? 1 : 0;
    column_size[i + 1] = count;
  }
  for (Eigen::Index i = 0; i < N; ++i)
    column_size[i + 1] += column_size[i];

  LaplaceOperator op;
  op.stiffness.resize(N, N);
  op.stiffness.resizeNonZeros(column_size[N]);
  int* outer = op.stiffness.outerIndexPtr();
  int* inner = op.stiffness.innerIndexPtr();
  double* values = op.stiffness.valuePtr();
  for (Eigen::Index i = 0; i <= N; ++i)
    outer[i] = static_cast<int>(column_size[i]);

#pragma omp parallel for schedule(dynamic, 1024) num_threads(threads)
  for (Eigen::Index i = 0; i < N; ++i) {
    Eigen::Index out = column_size[i];
    Eigen::Index diagonal = -1;
    double sum = 0.0;
    for (std::int64_t e = graph.offsets[i]; e < graph.offsets[i + 1]; ++e) {
      const int j = graph.indices[e];
      const double d2 = graph.squared_distances[e];
      if (!coupled(i, j, d2))
        continue;
      if (diagonal < 0 && j > i)
        diagonal = out++;
      // A_i A_j is commutative in IEEE arithmetic, so S_ij and S_ji are bitwise equal.
      const double w = (areas(i) * areas(j)) * (scale * std::exp(-d2 * inv4t));
      inner[out] = j;
      values[out] = -w;
      sum += w;
      ++out;
    }
    if (diagonal < 0)
      diagonal = out++;
    inner[diagonal] = static_cast<int>(i);
    values[diagonal] = sum;
  }
  op.mass = areas;
  op.sheet_noise = sheet_noise;
  op.parameters = parameters;
  op.parameters.type = OperatorType::kPbmhb;
  op.symmetric = true;
  return op;
}

} // namespace pcl_pbmh
