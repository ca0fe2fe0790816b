/*
 * pcl_pbmh: PointLaplacian implementation (see point_laplacian.h).
 */
#pragma once

#include <pcl_pbmh/comparison_operators.h>
#include <pcl_pbmh/point_laplacian.h>
#include <pcl_pbmh/radius_graph.h>
#include <pcl_pbmh/voronoi_area.h>

#include <pcl/common/point_tests.h>
#include <pcl/console/print.h>

#include <chrono>
#include <cmath>
#include <exception>
#include <sstream>
#include <utility>

namespace pcl_pbmh {

template <typename PointInT, typename PointNT>
bool
PointLaplacian<PointInT, PointNT>::fail(const std::string& message)
{
  last_error_ = message;
  PCL_ERROR("[pcl_pbmh::PointLaplacian::compute] %s\n", message.c_str());
  this->deinitCompute();
  return false;
}

template <typename PointInT, typename PointNT>
bool
PointLaplacian<PointInT, PointNT>::compute(LaplaceOperator& op)
{
  using Clock = std::chrono::steady_clock;
  op = LaplaceOperator();
  last_error_.clear();
  status_counts_.fill(0);
  recomputed_normal_count_ = 0;
  selection_ = HeatTimeSelection();
  stage_seconds_ = {{0.0, 0.0, 0.0}};
  if (!input_)
    return fail("no input cloud was given");
  if (!this->initCompute())
    return fail("invalid input cloud or indices");
  const std::size_t cloud_size = input_->size();
  // The operator is global: indices may only name every point once, in order (a list of the
  // cloud's length that repeats or skips points is a subset too).
  if (!fake_indices_) {
    bool identity = indices_->size() == cloud_size;
    for (std::size_t r = 0; identity && r < cloud_size; ++r)
      identity = (*indices_)[r] == static_cast<pcl::index_t>(r);
    if (!identity)
      return fail("the operator is global: index subsets are not supported (filter the cloud first)");
  }
  if (cloud_size == 0)
    return fail("input cloud is empty");
  if (normals_ && normals_->size() != cloud_size)
    return fail("normals cloud has " + std::to_string(normals_->size()) + " points, input has " +
                std::to_string(cloud_size));
  if (areas_ && areas_->size() != cloud_size)
    return fail("areas cloud has " + std::to_string(areas_->size()) + " points, input has " +
                std::to_string(cloud_size));

  try {
    auto start = Clock::now();
    // Stage 1: areas and normals.
    progress("areas", 0.0);
    pcl::PointCloud<pcl::Normal>::ConstPtr estimated_normals;
    // Given areas with missing or unusable normals still need the tangent planes: they come from
    // the same estimator (its normals, its areas left unused), so that they are the normals the
    // areas would have been computed with.
    bool need_estimator = !areas_ || !normals_;
    for (std::size_t i = 0; !need_estimator && i < cloud_size; ++i)
      need_estimator = pcl::isFinite((*input_)[i]) && !isUsableNormal((*normals_)[i]);
    if (need_estimator) {
      VoronoiAreaEstimation<PointInT, PointNT, PointVoronoiArea> estimator;
      estimator.setInputCloud(input_);
      if (normals_)
        estimator.setInputNormals(normals_);
      if (tree_)
        estimator.setSearchMethod(tree_);
      estimator.setNumberOfThreads(threads_);
      if (progress_)
        estimator.setProgressCallback([this](double fraction) { progress("areas", fraction); });
      AreaCloud::Ptr areas(new AreaCloud);
      estimator.compute(*areas);
      if (areas->size() != cloud_size)
        return fail("Voronoi area estimation failed");
      status_counts_ = estimator.getStatusCounts();
      recomputed_normal_count_ = normals_ ? estimator.getRecomputedNormalCount() : 0;
      estimated_normals = estimator.getNormals();
      used_areas_ = areas;
    }
    if (areas_)
      used_areas_ = areas_;

    // Rows: the finite points (with a finite normal where one is needed).
    std::vector<int> rows;
    rows.reserve(cloud_size);
    for (std::size_t i = 0; i < cloud_size; ++i)
      if (pcl::isFinite((*input_)[i]))
        rows.push_back(static_cast<int>(i));
    const Eigen::Index N = static_cast<Eigen::Index>(rows.size());
    if (N == 0)
      return fail("input cloud has no finite point");
    Eigen::Matrix3Xd points(3, N), normals(3, N);
    Eigen::VectorXd areas(N);
    Eigen::VectorXi multiplicity(N);
    double max_radius = 0.0;
    for (Eigen::Index r = 0; r < N; ++r) {
      const int i = rows[r];
      points.col(r) = (*input_)[i].getVector3fMap().template cast<double>();
      Eigen::Vector3d n(std::numeric_limits<double>::quiet_NaN(), 0, 0);
      if (estimated_normals && static_cast<std::size_t>(i) < estimated_normals->size())
        n = (*estimated_normals)[i].getNormalVector3fMap().template cast<double>();
      else if (normals_)
        n = Eigen::Vector3d((*normals_)[i].normal_x, (*normals_)[i].normal_y, (*normals_)[i].normal_z);
      const double norm = n.norm();
      normals.col(r) = (std::isfinite(norm) && norm > 0.0) ? Eigen::Vector3d(n / norm) : Eigen::Vector3d::Zero();
      areas(r) = (*used_areas_)[i].area;
      multiplicity(r) = (*used_areas_)[i].multiplicity;
      if (!(std::isfinite(areas(r)) && areas(r) > 0.0)) {
        std::ostringstream s;
        s << "point " << i << " has no positive cell area (" << areas(r) << ")";
        // Isolated with zero area: no other position in the cloud, hence no length scale at all.
        if ((*used_areas_)[i].status == static_cast<int>(CellStatus::kIsolated))
          s << ": it has no neighbour apart from its own duplicates (fewer than 2 distinct points?)";
        return fail(s.str());
      }
      const double radius = (*used_areas_)[i].sampling_radius;
      if (std::isfinite(radius) && (*used_areas_)[i].status == static_cast<int>(CellStatus::kValid))
        max_radius = std::max(max_radius, radius);
    }
    if ((normals.colwise().squaredNorm().array() == 0.0).any())
      return fail("some finite points have no usable normal (NaN or zero normal given)");
    stage_seconds_[0] = std::chrono::duration<double>(Clock::now() - start).count();
    progress("areas", 1.0);
    progress("heat time", 0.0);

    // Stage 2: t and delta.
    start = Clock::now();
    OperatorParameters parameters;
    const double h = spacingFromAreas(areas, multiplicity); // distinct sites: duplicates do not shrink h
    if (!(h > 0.0) || !std::isfinite(h))
      return fail("cannot determine the sampling spacing (all areas zero?)");
    const Eigen::VectorXd sheet_noise =
        (type_ == OperatorType::kPbmhb && options_.coupling == SheetCoupling::kNormalConsistent)
            ? estimateSheetNoise(points, normals, h, threads_)
            : Eigen::VectorXd();
    // A local heat time only where t is defined relative to the spacing (automatic, relative):
    // an explicit t or the paper's t(eps) is one number by definition.
    const bool local_t = type_ == OperatorType::kPbmhb && options_.local_heat_time &&
                         (options_.rule == ParameterRule::kAutomatic ||
                          options_.rule == ParameterRule::kRelativeToSpacing);
    Eigen::VectorXd heat_time_scale =
        local_t ? estimateLocalHeatTimeScale(points, areas, h, options_.local_heat_time_neighbours, threads_)
                : Eigen::VectorXd();
    selectHeatKernelParameters(points, normals, sheet_noise, areas, heat_time_scale, h, max_radius, options_,
                               parameters, &selection_);
    if (type_ == OperatorType::kPbmhb && options_.rule == ParameterRule::kAutomatic && !local_t &&
        options_.local_heat_time_where_unresolved && selection_.sampled_density_ratio >= kSampledDensityRatio) {
      // One t does not fit a cloud that holds a part sampled far more coarsely than the rest (see
      // HeatKernelOptions::local_heat_time_where_unresolved): the selection again, with the local t.
      const double one_t_share = selection_.unresolved_share;
      const double one_t_ratio = selection_.sampled_density_ratio;
      heat_time_scale = estimateLocalHeatTimeScale(points, areas, h, options_.local_heat_time_neighbours, threads_);
      selectHeatKernelParameters(points, normals, sheet_noise, areas, heat_time_scale, h, max_radius, options_,
                                 parameters, &selection_);
      selection_.switched_to_local_heat_time = true;
      selection_.one_t_unresolved_share = one_t_share;
      selection_.sampled_density_ratio = one_t_ratio; // the value the decision used
    }
    if (!(parameters.t > 0.0) || !(parameters.delta > 0.0) || !std::isfinite(parameters.t) ||
        !std::isfinite(parameters.delta))
      return fail("heat time t and cutoff delta must be positive and finite");
    stage_seconds_[1] = std::chrono::duration<double>(Clock::now() - start).count();
    progress("heat time", 1.0);
    progress("assembly", 0.0);

    // Stage 3: assembly.
    start = Clock::now();
    if (type_ == OperatorType::kPbmhb) {
      // Assemble into a local and swap: Eigen 3.4's SparseMatrix has no move assignment, so
      // `op = assemble...` would copy S and briefly hold it twice.
      ProgressCallback assembly_progress;
      if (progress_)
        assembly_progress = [this](double fraction) { progress("assembly", fraction); };
      LaplaceOperator built = assembleHeatKernelOperator(points, normals, sheet_noise, areas, heat_time_scale,
                                                         parameters, options_.coupling, threads_, assembly_progress);
      op.stiffness.swap(built.stiffness);
      op.mass.swap(built.mass);
      op.sheet_noise.swap(built.sheet_noise);
      op.heat_time_scale.swap(built.heat_time_scale);
      op.parameters = built.parameters;
      op.symmetric = built.symmetric;
    }
    else {
      const RadiusGraph graph = buildRadiusGraph(points, parameters.delta, threads_);
      switch (type_) {
      case OperatorType::kBelkin:
      case OperatorType::kBelkinSymmetrized:
        op = buildBelkinOperator(points, normals, graph, parameters.t, type_ == OperatorType::kBelkinSymmetrized);
        break;
      case OperatorType::kGraphNormalized:
        op = buildGraphLaplacian(graph, GraphLaplacianKind::kNormalized);
        break;
      case OperatorType::kGraphKirchhoff:
        op = buildGraphLaplacian(graph, GraphLaplacianKind::kKirchhoff);
        break;
      case OperatorType::kGraphTutte:
        op = buildGraphLaplacian(graph, GraphLaplacianKind::kTutte);
        break;
      default:
        break;
      }
      const OperatorType built = type_;
      const double t_used = (built == OperatorType::kBelkin || built == OperatorType::kBelkinSymmetrized) ? parameters.t : 0.0;
      parameters.type = built;
      parameters.t = t_used;
      parameters.cutoff_correction = 1.0;
      parameters.normal_consistent = false;
      op.parameters = parameters;
    }
    stage_seconds_[2] = std::chrono::duration<double>(Clock::now() - start).count();
    // An explicit t or delta far too small (a cutoff below every distance between points, or a
    // kernel exp(-d^2 / 4t) that underflows to 0), or Belkin's operator without a triangle, leaves
    // S without one off-diagonal entry: no Laplacian at all, which would surface only later and
    // obscurely (a solver's "no positive diagonal"). The scan stops at the first coupled column.
    bool couples = op.stiffness.cols() < 2;
    for (Eigen::Index c = 0; c < op.stiffness.outerSize() && !couples; ++c)
      for (Eigen::SparseMatrix<double>::InnerIterator it(op.stiffness, c); it; ++it)
        if (it.row() != c && it.value() != 0.0) {
          couples = true;
          break;
        }
    if (!couples) {
      op = LaplaceOperator();
      std::ostringstream message;
      message << "the operator couples no two points (cutoff delta = " << parameters.delta << ", t = "
              << parameters.t << ", spacing h = " << h
              << "): delta below the distances between points, or a kernel that vanishes there (t far "
                 "below h^2), or no triangles for Belkin's operator; use a larger t or delta";
      return fail(message.str());
    }
    progress("assembly", 1.0);
    op.point_indices = std::move(rows);
    op.cloud_size = static_cast<int>(cloud_size);
    op.points = std::move(points);
    op.normals = std::move(normals);
  }
  catch (const std::bad_alloc&) {
    op = LaplaceOperator();
    return fail("out of memory while building the operator");
  }
  catch (const std::exception& e) {
    op = LaplaceOperator();
    return fail(e.what());
  }
  this->deinitCompute();
  return true;
}

} // namespace pcl_pbmh
