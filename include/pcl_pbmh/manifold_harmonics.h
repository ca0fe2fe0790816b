/*
 * pcl_pbmh: ManifoldHarmonics, the Point-Based Manifold Harmonic Bases (paper section 3.6).
 */
#pragma once

#include <pcl_pbmh/generalized_eigensolver.h>
#include <pcl_pbmh/harmonic_basis.h>
#include <pcl_pbmh/laplace_operator.h>
#include <pcl_pbmh/point_laplacian.h>

#include <pcl/pcl_base.h>

#include <memory>
#include <string>

namespace pcl_pbmh {

/** \brief Options of the harmonic basis computation. */
struct HarmonicsOptions
{
  int number_of_bases = 100;
  EigenSolverOptions solver;
  /// Compute the t-extrapolated eigenvalues (PB-MHB operators with recorded geometry only): the
  /// Rayleigh quotients on the operator at 2t, streamed pair by pair (never stored); holds an
  /// n x N copy of the basis meanwhile. Reported as stage "eigenvalue estimates" through
  /// solver.progress.
  bool extrapolate = true;
  EigenvalueEstimate reported = EigenvalueEstimate::kExtrapolated;
};

/** \brief Smallest `number_of_bases` harmonics of an operator: S H = M H diag(mu), H^T M H = I.
 *
 * Fills raw, corrected and (if possible) extrapolated eigenvalues, the component count (number of
 * connected components of the operator graph = multiplicity of the eigenvalue 0; a warning is
 * printed when it is above 1), and the mass / point indices / parameters of the operator.
 * Non-symmetric operators (Belkin's L_P^t, which the paper shows is not symmetrizable) are
 * rejected with an error: their eigenvectors are not an orthonormal basis.
 * \return false with a one-line `error` on failure (never throws)
 */
bool
computeManifoldHarmonics(const LaplaceOperator& op, const HarmonicsOptions& options, HarmonicBasis& basis,
                         std::string& error, EigenSolverResult* statistics = nullptr);

/** \brief Feature-style front end: from an operator (setInputOperator) or from a cloud
 *  (setInputCloud: runs PointLaplacian with its defaults, configurable through getLaplacian()).
 *
 * \code
 * pcl_pbmh::ManifoldHarmonics<pcl::PointXYZ> mh;
 * mh.setInputCloud(cloud);
 * mh.setNumberOfBases(100);
 * pcl_pbmh::HarmonicBasis basis;
 * if (mh.compute(basis)) { ... basis.vectors.col(1) is H^1 ... }
 * \endcode
 */
template <typename PointInT, typename PointNT = pcl::Normal>
class ManifoldHarmonics : public pcl::PCLBase<PointInT>
{
public:
  using Ptr = std::shared_ptr<ManifoldHarmonics<PointInT, PointNT>>;
  using ConstPtr = std::shared_ptr<const ManifoldHarmonics<PointInT, PointNT>>;

  /** \brief Use this operator instead of building one from the input cloud. */
  void setInputOperator(const std::shared_ptr<const LaplaceOperator>& op) { operator_ = op; }
  /** \brief Number of bases n (>= 1; at most the number of finite points). */
  void setNumberOfBases(int n) { options_.number_of_bases = n; }
  int getNumberOfBases() const { return options_.number_of_bases; }
  void setOptions(const HarmonicsOptions& options) { options_ = options; }
  const HarmonicsOptions& getOptions() const { return options_; }
  /** \brief The operator builder used when no operator is set (configure t, normals, areas...). */
  PointLaplacian<PointInT, PointNT>& getLaplacian() { return laplacian_; }
  /** \brief The operator of the last compute() (given or built). */
  std::shared_ptr<const LaplaceOperator> getOperator() const { return operator_used_; }
  const EigenSolverResult& getSolverStatistics() const { return statistics_; }
  const std::string& getLastError() const { return last_error_; }

  /** \brief Compute the basis. Returns false (with PCL_ERROR) on failure. */
  bool
  compute(HarmonicBasis& basis)
  {
    basis = HarmonicBasis();
    last_error_.clear();
    std::shared_ptr<const LaplaceOperator> op = operator_;
    if (!op) {
      if (!this->input_) {
        last_error_ = "neither an operator nor an input cloud was given";
        PCL_ERROR("[pcl_pbmh::ManifoldHarmonics::compute] %s\n", last_error_.c_str());
        return false;
      }
      laplacian_.setInputCloud(this->input_);
      // This object's indices, whatever they are now: a subset set earlier and cleared since
      // (setIndices(nullptr)) must not stay in the PointLaplacian, which would refuse it again.
      if (this->indices_ && !this->fake_indices_)
        laplacian_.setIndices(this->indices_);
      else
        laplacian_.setIndices(pcl::IndicesPtr());
      auto built = std::make_shared<LaplaceOperator>();
      if (!laplacian_.compute(*built)) {
        last_error_ = laplacian_.getLastError();
        return false;
      }
      op = built;
    }
    operator_used_ = op;
    if (!computeManifoldHarmonics(*op, options_, basis, last_error_, &statistics_)) {
      PCL_ERROR("[pcl_pbmh::ManifoldHarmonics::compute] %s\n", last_error_.c_str());
      return false;
    }
    return true;
  }

private:
  std::shared_ptr<const LaplaceOperator> operator_;
  std::shared_ptr<const LaplaceOperator> operator_used_;
  PointLaplacian<PointInT, PointNT> laplacian_;
  HarmonicsOptions options_;
  EigenSolverResult statistics_;
  std::string last_error_;
};

} // namespace pcl_pbmh
