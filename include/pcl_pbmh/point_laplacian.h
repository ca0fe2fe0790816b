/*
 * pcl_pbmh: PointLaplacian, the discrete Laplace-Beltrami operator of a point cloud.
 */
#pragma once

#include <pcl_pbmh/heat_kernel_operator.h>
#include <pcl_pbmh/laplace_operator.h>
#include <pcl_pbmh/point_types.h>

#include <pcl/pcl_base.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <pcl/search/search.h>

#include <array>
#include <functional>
#include <memory>
#include <string>

namespace pcl_pbmh {

/** \brief Builds a discrete Laplace-Beltrami operator L = -M^-1 S on a point cloud.
 *
 * The default is the paper's PB-MHB operator (sections 3.3-3.4): per point a tangent plane (the
 * given normals, or PCA normals estimated with the cells) and the area A_i of its tangent-plane
 * Voronoi cell (VoronoiAreaEstimation, or setInputAreas()); then
 *   Q_ij = kappa A_i A_j exp(-|p_i - p_j|^2 / 4t) / (4 pi t^2)   for coupled pairs within delta,
 *   Q_ii = -sum_j Q_ij,   S = -Q (symmetric positive semidefinite),   M = B = diag(A).
 * Sign convention: L = -M^-1 S = B^-1 Q approximates the analytic Laplacian (L z = -2 z on the
 * unit sphere); S h = lambda M h has eigenvalues >= 0 (the paper's Q H = -lambda B H).
 *
 * Parameters (see HeatKernelOptions): by default t is chosen from the cloud itself by a
 * kernel-moment test (scale, rotation and translation invariant: scaling the cloud by s scales t
 * by s^2 and every eigenvalue by 1/s^2 exactly), delta between 7 sqrt(t) (quasi-uniform clouds)
 * and 6 sqrt(t) (random ones) from the sampling error the same test measures
 * (HeatKernelOptions::cutoff_error_share), and pairs across a gap between
 * nearby sheets are not coupled (SheetCoupling::kNormalConsistent). setOperatorType() selects the
 * paper's comparison operators instead (Belkin's L_P^t, its symmetrisation, graph Laplacians on
 * the delta-ball graph); they use the same t and delta.
 *
 * The operator is global: it is built over every finite point of the input cloud; setIndices()
 * with anything but every point once, in order, is rejected. Non-finite points get no operator row: LaplaceOperator::point_indices
 * maps rows to cloud indices. compute() reports problems with PCL_ERROR and returns false; it
 * never throws.
 *
 * \tparam PointInT input point type with x, y, z
 * \tparam PointNT normal type with normal_x, normal_y, normal_z (for setInputNormals)
 */
template <typename PointInT, typename PointNT = pcl::Normal>
class PointLaplacian : public pcl::PCLBase<PointInT>
{
public:
  using Ptr = std::shared_ptr<PointLaplacian<PointInT, PointNT>>;
  using ConstPtr = std::shared_ptr<const PointLaplacian<PointInT, PointNT>>;
  using PointCloudIn = pcl::PointCloud<PointInT>;
  using NormalCloud = pcl::PointCloud<PointNT>;
  using AreaCloud = pcl::PointCloud<PointVoronoiArea>;
  using KdTreePtr = typename pcl::search::Search<PointInT>::Ptr;

  PointLaplacian() = default;

  /** \brief Normals defining the tangent planes (one per input point, any orientation). Optional:
   *  without them, PCA normals are estimated together with the Voronoi cells. */
  void setInputNormals(const typename NormalCloud::ConstPtr& normals) { normals_ = normals; }
  /** \brief Precomputed cell areas (output of VoronoiAreaEstimation on the same cloud). Optional.
   *  Without normals (or with some unusable) the normals are still estimated, by
   *  VoronoiAreaEstimation as without areas (its areas then unused): pass the normals the areas
   *  were computed with (VoronoiAreaEstimation::getNormals()) to skip that. */
  void setInputAreas(const AreaCloud::ConstPtr& areas) { areas_ = areas; }
  /** \brief Search method for the area estimation's kNN (default: KdTreeFLANN). */
  void setSearchMethod(const KdTreePtr& tree) { tree_ = tree; }
  /** \brief Which operator to build (default OperatorType::kPbmhb). */
  void setOperatorType(OperatorType type) { type_ = type; }
  OperatorType getOperatorType() const { return type_; }
  /** \brief All heat-kernel options at once (rule, factors, coupling...). */
  void setHeatKernelOptions(const HeatKernelOptions& options) { options_ = options; }
  const HeatKernelOptions& getHeatKernelOptions() const { return options_; }
  /** \brief Explicit heat time t (squared input units) and cutoff delta (input units; 0 = HeatKernelOptions::cutoff_factor sqrt(t)). */
  void
  setHeatTime(double t, double delta = 0.0)
  {
    options_.rule = ParameterRule::kExplicit;
    options_.t = t;
    options_.delta = delta;
  }
  /** \brief Heat time relative to the sampling spacing: t = factor * h^2. */
  void
  setRelativeHeatTime(double factor)
  {
    options_.rule = ParameterRule::kRelativeToSpacing;
    options_.t_factor = factor;
  }
  /** \brief The paper's t(eps) = eps^(1/(2+xi)), delta = 10 eps (reproduction only). */
  void
  setPaperHeatTime(double xi = 0.1)
  {
    options_.rule = ParameterRule::kPaper;
    options_.paper_xi = xi;
  }
  /** \brief Automatic t (the default). */
  void setAutomaticHeatTime() { options_.rule = ParameterRule::kAutomatic; }
  void setSheetCoupling(SheetCoupling coupling) { options_.coupling = coupling; }
  /** \brief Threads for every stage (0 = all cores); results do not depend on it. */
  void setNumberOfThreads(unsigned int threads) { threads_ = threads; }

  /** \brief Progress of compute(), for progress displays; may be empty (the default: nothing is
   *  counted). Called with (stage, fraction) when a stage starts (0) and ends (1): "areas" (kNN,
   *  normals and Voronoi cells), "heat time", "assembly"; "areas" (unless setInputAreas()) and the
   *  PB-MHB "assembly" also report fractions in between, from inside their parallel loops (see
   *  VoronoiAreaEstimation::setProgressCallback, assembleHeatKernelOperator). Fractions of a stage
   *  are non-decreasing; every call is made on the thread that called compute(). The result does
   *  not depend on it. */
  void
  setProgressCallback(std::function<void(const char* stage, double fraction)> callback)
  {
    progress_ = std::move(callback);
  }

  /** \brief Build the operator. Returns false (with PCL_ERROR) on invalid input. */
  bool compute(LaplaceOperator& op);

  /** \brief Areas used by the last compute() (estimated or given), one per cloud point. */
  AreaCloud::ConstPtr getAreas() const { return used_areas_; }
  /** \brief How the automatic rule chose t in the last compute(). */
  const HeatTimeSelection& getHeatTimeSelection() const { return selection_; }
  /** \brief Wall-clock seconds of the last compute(): areas (incl. kNN and normals), parameters, assembly. */
  const std::array<double, 3>& getStageSeconds() const { return stage_seconds_; }
  /** \brief Cell status counts of the area estimation (zeros if areas were given). */
  const std::array<std::size_t, kCellStatusCount>& getStatusCounts() const { return status_counts_; }
  /** \brief Given normals that were NaN, infinite or zero at a finite point and were re-estimated
   *  by PCA in the last compute() (VoronoiAreaEstimation::getRecomputedNormalCount(); 0 when no
   *  normals were given, all of them when every given normal was unusable). */
  std::size_t getRecomputedNormalCount() const { return recomputed_normal_count_; }
  /** \brief Last error message (one line), empty after success. */
  const std::string& getLastError() const { return last_error_; }

protected:
  using pcl::PCLBase<PointInT>::input_;
  using pcl::PCLBase<PointInT>::indices_;
  using pcl::PCLBase<PointInT>::fake_indices_;

  bool fail(const std::string& message);

private:
  typename NormalCloud::ConstPtr normals_;
  AreaCloud::ConstPtr areas_;
  AreaCloud::ConstPtr used_areas_;
  KdTreePtr tree_;
  OperatorType type_ = OperatorType::kPbmhb;
  HeatKernelOptions options_;
  unsigned int threads_ = 0;
  HeatTimeSelection selection_;
  std::array<double, 3> stage_seconds_{{0.0, 0.0, 0.0}};
  std::array<std::size_t, kCellStatusCount> status_counts_{};
  std::size_t recomputed_normal_count_ = 0;
  std::string last_error_;
  std::function<void(const char*, double)> progress_;

  void
  progress(const char* stage, double fraction) const
  {
    if (progress_)
      progress_(stage, fraction);
  }
};

} // namespace pcl_pbmh

#ifdef PCL_NO_PRECOMPILE
#include <pcl_pbmh/impl/point_laplacian.hpp>
#endif
