/*
 * pcl_pbmh: Point-Based Manifold Harmonics for PCL.
 * VoronoiAreaEstimation: certified tangent-plane Voronoi cell areas (the mass matrix B).
 */
#pragma once

#include <pcl_pbmh/point_types.h>
#include <pcl_pbmh/progress.h>
#include <pcl_pbmh/tangent_voronoi_cell.h>

#include <pcl/features/feature.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <pcl/search/search.h>

#include <Eigen/Core>

#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <memory>
#include <utility>
#include <vector>

namespace pcl_pbmh {

namespace detail {

/** \brief Static kd-tree for exact k-nearest / radius queries with distances in double.
 *
 * Squared distances are computed as (double(x_q) - double(x_p))^2 + ... from the float input, the
 * same formula VoronoiAreaEstimation uses, and results are ordered by (squared distance, index):
 * the k nearest are therefore exactly defined (ties included) and do not depend on the tree's
 * shape, the input order or the thread. Queries allocate nothing once the output vectors have
 * grown, and use no OpenMP region (FLANN opens one per query). Build: balanced median splits on
 * the widest axis, leaves of at most 8 points, points stored in tree order for cache locality.
 */
class ExactKdTree
{
public:
  /** \brief Build over points (x, y, z floats at xyz[3 * t]) with ids ids[t] (any ints).
   * Points with a non-finite coordinate must not be passed.
   * \param[in] num_threads threads for the build (0 = all); the result does not depend on it */
  void
  build(std::vector<float> xyz, std::vector<int> ids, unsigned int num_threads = 0);

  /** \brief The k nearest points to q (all if fewer), ascending by (squared distance, id).
   * \param[in] max_d2 only points with squared distance <= max_d2 are reported (a bounded query
   *            is much cheaper; with a bound at least the true k-th distance the result is the same)
   * \return number found; idx / d2 (squared distances, squared input units) are resized to it */
  int
  nearestK(const double q[3], int k, std::vector<int>& idx, std::vector<double>& d2,
           double max_d2 = std::numeric_limits<double>::infinity()) const;

  /** \brief All points with squared distance <= r^2 from q, ascending by (squared distance, id). */
  int
  radius(const double q[3], double r, std::vector<int>& idx, std::vector<double>& d2) const;

  /// Ids in tree order (spatially coherent: a good order to run queries in).
  const std::vector<int>&
  idsInTreeOrder() const
  {
    return ids_;
  }
  /// Number of points.
  std::size_t
  size() const
  {
    return ids_.size();
  }

  /// Heap-numbered node (children of n are 2n + 1 and 2n + 2).
  struct Node
  {
    float lo = 0.f, hi = 0.f; ///< max of the left child, min of the right child along dim
    int begin = 0, end = 0;   ///< point range [begin, end) in tree order
    int dim = -1;             ///< split axis, -1 for a leaf (or an unused slot)
  };

private:
  template <typename Result>
  void
  search(std::size_t node, double rd, double off[3], const double q[3], Result& res) const;

  std::vector<float> xyz_;
  std::vector<int> ids_;
  std::vector<Node> nodes_;
};

} // namespace detail

/** \brief pcl::search::Search backed by detail::ExactKdTree (exact, double distances, ties by
 * index). VoronoiAreaEstimation uses it by default and takes a fast path when it is given. */
template <typename PointT>
class ExactKdTreeSearch : public pcl::search::Search<PointT>
{
public:
  using Ptr = std::shared_ptr<ExactKdTreeSearch<PointT>>;
  using ConstPtr = std::shared_ptr<const ExactKdTreeSearch<PointT>>;
  using PointCloud = pcl::PointCloud<PointT>;
  using PointCloudConstPtr = typename PointCloud::ConstPtr;
  using IndicesConstPtr = pcl::IndicesConstPtr;

  ExactKdTreeSearch() : pcl::search::Search<PointT>("ExactKdTreeSearch", true) {}

  /** \brief Threads for the tree build (0 = all). */
  void
  setNumberOfThreads(unsigned int n)
  {
    num_threads_ = n;
  }

  void
  setInputCloud(const PointCloudConstPtr& cloud,
                const IndicesConstPtr& indices = IndicesConstPtr()) override
  {
    this->input_ = cloud;
    this->indices_ = indices;
    std::vector<float> xyz;
    std::vector<int> ids;
    const auto add = [&](int i) {
      const PointT& p = (*cloud)[i];
      if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z))
        return;
      xyz.push_back(p.x);
      xyz.push_back(p.y);
      xyz.push_back(p.z);
      ids.push_back(i);
    };
    if (indices)
      for (const auto i : *indices)
        add(static_cast<int>(i));
    else
      for (std::size_t i = 0; i < cloud->size(); ++i)
        add(static_cast<int>(i));
    tree_.build(std::move(xyz), std::move(ids), num_threads_);
  }

  int
  nearestKSearch(const PointT& point, int k, pcl::Indices& k_indices,
                 std::vector<float>& k_sqr_distances) const override
  {
    const double q[3] = {point.x, point.y, point.z};
    thread_local std::vector<int> idx;
    thread_local std::vector<double> d2;
    const int n = tree_.nearestK(q, k, idx, d2);
    copyOut(n, idx, d2, k_indices, k_sqr_distances);
    return n;
  }

  int
  radiusSearch(const PointT& point, double radius, pcl::Indices& k_indices,
               std::vector<float>& k_sqr_distances, unsigned int max_nn = 0) const override
  {
    const double q[3] = {point.x, point.y, point.z};
    thread_local std::vector<int> idx;
    thread_local std::vector<double> d2;
    int n = tree_.radius(q, radius, idx, d2);
    if (max_nn > 0 && n > static_cast<int>(max_nn))
      n = static_cast<int>(max_nn);
    copyOut(n, idx, d2, k_indices, k_sqr_distances);
    return n;
  }

  /// The underlying tree.
  const detail::ExactKdTree&
  tree() const
  {
    return tree_;
  }

private:
  static void
  copyOut(int n, const std::vector<int>& idx, const std::vector<double>& d2, pcl::Indices& oi,
          std::vector<float>& od)
  {
    oi.resize(n);
    od.resize(n);
    for (int t = 0; t < n; ++t) {
      oi[t] = idx[t];
      od[t] = static_cast<float>(d2[t]);
    }
  }
  detail::ExactKdTree tree_;
  unsigned int num_threads_ = 0;
};

/** \brief What area an invalid cell (open, slim, uncertified, isolated) receives.
 *
 * Measured on the tests' shapes (docs/VORONOI_AREA.md): kCloseAtSite is the default.
 */
enum class InvalidCellPolicy : std::int32_t {
  /// The paper (section 5.6): every invalid point gets the mean area of the valid points.
  kMeanOfValid = 0,
  /// Open / uncertified cells are intersected with the disc of radius = median sampling radius
  /// of the point's valid neighbours (global median if none); slim cells keep their exact area.
  kClipToDisc = 1,
  /// Open cells are closed at the site (TangentVoronoiCell::closeAtSite(): the part of the cell
  /// behind the point as seen from outside, exact for straight lattice boundaries and corners);
  /// cells that cannot be closed that way (collinear points), uncertified and isolated cells are
  /// handled as in kClipToDisc; slim cells keep their exact area.
  kCloseAtSite = 2,
};

/** \brief How a neighbour q of p is placed in p's tangent plane before clipping.
 *
 * Measured on unit spheres (docs/VORONOI_AREA.md): the orthogonal projection of the paper shrinks
 * every neighbour distance by ~theta^2/6 (theta = angle subtended), so cells and the total area come
 * out too small by ~h^2/3R^2 (-0.41 % on a 1,000-point Fibonacci sphere, -0.10 % at 4,000), which
 * biases every eigenvalue up by as much. Keeping the 3D distance (chord) loses only theta^2/24:
 * -0.045 % and -0.008 %. It also makes the certificate exact: a neighbour's distance in the plane is
 * its 3D distance, so nearest-first in 3D is nearest-first in the plane. On a plane both agree.
 */
enum class TangentProjection : std::int32_t {
  /// q' = orthogonal projection of q - p onto the tangent plane (paper section 3.3, step 2).
  kOrthogonal = 0,
  /// q' = the direction of the orthogonal projection, at the 3D distance |q - p| (the default).
  kDistancePreserving = 1,
};

/** \brief Name of a policy ("mean_of_valid", "clip_to_disc", "close_at_site"). */
inline const char*
invalidCellPolicyName(InvalidCellPolicy p)
{
  switch (p) {
  case InvalidCellPolicy::kMeanOfValid: return "mean_of_valid";
  case InvalidCellPolicy::kClipToDisc: return "clip_to_disc";
  case InvalidCellPolicy::kCloseAtSite: return "close_at_site";
  }
  return "unknown";
}

/** \brief Whether a given normal can define a tangent plane: its length finite and non-zero (any
 * length, any orientation). VoronoiAreaEstimation re-estimates the normals that are not. */
template <typename NormalT>
inline bool
isUsableNormal(const NormalT& n)
{
  const double len = Eigen::Vector3d(n.normal_x, n.normal_y, n.normal_z).norm();
  return std::isfinite(len) && len > 0.0;
}

/** \brief Largest duplicate tolerance VoronoiAreaEstimation accepts (relative to the median k-th
 * neighbour distance, see setDuplicateTolerance()). Merging is meant for near-duplicates, points
 * much closer than the sampling spacing; at tolerances near the spacing it merges neighbouring
 * samples, whose cluster cell is smaller than their cells together, and chains them across the
 * surface. Total area of a uniformly random 4,000-point unit sphere (k = 16) against 4 pi:
 * -0.2 % at 0.05, -1 % at 0.1, -7 % at 0.2, -39 % at 0.4; a 1,000-point Fibonacci sphere merges
 * into a few clusters from ~0.45 on. 0.1 keeps the loss at about a percent on the most irregular
 * sampling and far from the chaining. */
constexpr double kMaxDuplicateTolerance = 0.1;

/** \brief Median surface variation lambda_0 / (lambda_0 + lambda_1 + lambda_2) of the estimated
 * normals' neighbourhoods above which VoronoiAreaEstimation warns that they are far from flat, so
 * that the PCA normals, and the tangent cells built on them, are unreliable (0 on a plane, 1/3 for
 * an isotropic neighbourhood). Measured on a 4,000-point unit sphere: the default k gives 0.0016;
 * setRadiusSearch(1.0), a neighbourhood of a whole hemisphere, 0.048 with the total area still
 * right (12.5654 for 4 pi); setRadiusSearch(2.5), the whole sphere, 0.333 with total area 17.7 and
 * normals off by up to 90 degrees. A thin tube with 8 points around it gives 0.12 (its operator is
 * tens of percent off), with 12 around 0.062. */
constexpr double kCurvedNeighbourhoodVariation = 0.1;

/** \brief Area of each point's Voronoi cell in its estimated tangent plane (paper sections 3.3
 * step 2 and 5.6): the mass B_ii of the PB-MHB operator.
 *
 * For a point p with unit normal n and tangent frame (u, v), every neighbour q is placed in the
 * plane at q' = ((q - p).u, (q - p).v) (TangentProjection::kOrthogonal, the paper's projection) or,
 * by default, at the same direction rescaled to the 3D distance |q - p|
 * (TangentProjection::kDistancePreserving, measured less biased on curved surfaces), and the cell
 * is the exact intersection of the half-planes x . q' <= |q'|^2 / 2, computed by
 * TangentVoronoiCell (vertices from line intersections, so lattices come out to ~1e-15).
 *
 * <b>Certification.</b> Neighbours are taken nearest-first by 3D distance d (computed in double).
 * Clipping stops at the first neighbour (not inside a group of equal distances) with
 * d >= 2 r_max, where r_max is the distance from p to the farthest vertex of the current cell.
 * When the fetched neighbours run out first, the neighbourhood grows: with the default search
 * (ExactKdTreeSearch) a closed cell re-queries exactly the points within 2 r_max (at most
 * getMaxNeighbours()), an open cell and any other search double k, up to getMaxNeighbours().
 * What a certified cell is:
 * - kDistancePreserving: every unconsidered point has 3D distance >= delta >= 2 r_max, hence
 *   plane distance >= 2 r_max, and its bisector cannot reach the cell: the cell is exactly the
 *   cell of the whole cloud (as placed in p's tangent plane).
 * - kOrthogonal: the cell is exactly the tangent-plane Voronoi cell of the paper's
 *   P_delta = P cap B(p, delta), delta >= 2 r_max (delta = the distance where clipping stopped,
 *   or of the farthest fetched point). A point farther than delta could only cut it if its offset
 *   made an angle of more than acos(2 r_max / delta) with the tangent plane (a surface folding
 *   back within a few sample spacings).
 * If the whole cloud was fetched, the cell is the cell of the whole cloud. Cells that still cannot
 * be certified get CellStatus::kUncertified.
 *
 * <b>Status</b> (pcl_pbmh::CellStatus, counts in getStatusCounts()):
 * - kOpen: a side of the start box survived all clipping: p is on the hull of its projected
 *   neighbours (a boundary point) or its cell reaches farther than 2 x its farthest neighbour.
 * - kSlim: closed, certified, but area < getSlimThreshold() * pi * r_max^2 (the cell fills less than
 *   that fraction of its circumscribed disc about p). In an (eps, s eps)-sample the cell contains
 *   the disc of radius s eps / 2 and lies in the disc of radius eps, so the fraction is at least
 *   s^2 / 4: the default 1e-3 flags cells of samples that violate the tight sampling condition
 *   with s < 0.063, i.e. needles from near-collinear neighbourhoods, not ordinary random cells.
 * - kUncertified: closed, but not certified within getMaxNeighbours().
 * - kIsolated: no neighbour that is not a duplicate of p.
 * - kNonFinite: p is NaN/Inf: area, sampling_radius are NaN, the output is_dense is false.
 *   NaN points are never neighbours of anybody (the kd-tree drops them), so they do not disturb
 *   other cells.
 * Invalid cells (open, slim, uncertified, isolated) get an area from the InvalidCellPolicy.
 *
 * <b>Outputs</b> (PointOutT needs fields area, sampling_radius, status, multiplicity, e.g.
 * pcl_pbmh::PointVoronoiArea): area in squared input units; sampling_radius = r_max (the paper's
 * local epsilon) in input units, NaN for open, isolated and non-finite cells; status; multiplicity.
 *
 * <b>Normals.</b> If setInputNormals() was called, the given normals define the tangent planes
 * (any orientation, need not be unit). A normal that is NaN/Inf or zero at a finite point is
 * re-estimated for that point as below (counted in getRecomputedNormalCount()) instead of
 * discarding the point. If no normals are set (unlike other FeatureFromNormals classes this is
 * not an error), each normal is estimated by PCA of the same kNN neighbourhood used for the cell:
 * the point (duplicates count once) and its first k - 1 non-duplicate neighbours (k = the start
 * k of setKSearch; in radius mode all points of the first ball; in kNN mode twice as many, again
 * and again up to getMaxNeighbours(), while they lie along one line, i.e. while the middle
 * covariance eigenvalue is below 1 % of the largest: a scan line sampled far more densely than the
 * lines are apart), with the covariance accumulated in
 * double relative to the query point (PCL's single-pass covariance in float loses digits for
 * clouds far from the origin). Estimated normals are oriented towards the view point (default
 * origin, like pcl::NormalEstimation) and are available from getNormals() with curvature
 * lambda_0 / (lambda_0 + lambda_1 + lambda_2).
 *
 * <b>Duplicates.</b> Points closer than getDuplicateTolerance() x (median distance to the k-th
 * neighbour over a deterministic sample of up to 1024 points; in radius mode x the radius) are
 * merged: clusters are the connected components (union-find) of that relation. A cluster's cell
 * is computed about the centroid of its members, members never clip each other, and each of the
 * m members gets area = cell area / m and multiplicity = m (no zero mass, no doubled area).
 * A cluster with more than 16 x getMaxNeighbours() members counts as isolated.
 *
 * <b>Indices and search surface.</b> The cells are a global construction over the input cloud:
 * setIndices() selects which points get an output row (one row per index, in index order), but
 * every point of the input cloud is a Voronoi site. A search surface different from the input
 * cloud is rejected (initCompute fails with PCL_ERROR): the cells of a point set do not exist
 * for points that are not in it.
 *
 * <b>Search.</b> Without setSearchMethod() an ExactKdTreeSearch is built (exact kNN with distances
 * in double and ties broken by index, no per-query allocation or OpenMP region, queries run in
 * the tree's spatial order); any other pcl::search::Search given with setSearchMethod() is used
 * as is (its float distances only choose the candidates; ordering is redone in double).
 *
 * <b>Threads.</b> setNumberOfThreads(0) uses all cores (like pcl::NormalEstimationOMP). Every
 * per-point result depends only on that point's neighbourhood and global quantities are reduced
 * in index order, so the output is bitwise identical for any thread count.
 *
 * <b>Progress.</b> setProgressCallback() reports the finished fraction from inside the parallel
 * loops (kNN, normals and cells: 0 to 90 %; recomputed duplicate clusters and invalid cells: the
 * last 10 %), on the calling thread; results are identical with and without it.
 *
 * Errors (empty input, size mismatches, bad parameters, a search surface) are reported with
 * PCL_ERROR; compute() then returns an empty output cloud. compute() never throws.
 *
 * \tparam PointInT input point type (x, y, z)
 * \tparam PointNT normal type (normal_x, normal_y, normal_z), used only if normals are set
 * \tparam PointOutT output type with area, sampling_radius, status, multiplicity
 */
template <typename PointInT, typename PointNT = pcl::Normal, typename PointOutT = PointVoronoiArea>
class VoronoiAreaEstimation : public pcl::FeatureFromNormals<PointInT, PointNT, PointOutT>
{
public:
  using Ptr = std::shared_ptr<VoronoiAreaEstimation<PointInT, PointNT, PointOutT>>;
  using ConstPtr = std::shared_ptr<const VoronoiAreaEstimation<PointInT, PointNT, PointOutT>>;
  using Base = pcl::FeatureFromNormals<PointInT, PointNT, PointOutT>;
  using PointCloudOut = typename pcl::Feature<PointInT, PointOutT>::PointCloudOut;
  using PointCloudIn = pcl::PointCloud<PointInT>;
  /// Number of points per CellStatus value, indexed by static_cast<int>(status).
  using StatusCounts = std::array<std::size_t, kCellStatusCount>;
  using NormalCloud = pcl::PointCloud<pcl::Normal>;

  /** \brief Defaults: k = 16 start neighbours, at most 256, policy kCloseAtSite, all threads. */
  VoronoiAreaEstimation();

  /** \brief Start with the k nearest neighbours (the point itself included), k >= 3.
   * Also switches radius search off (the last of setKSearch / setRadiusSearch wins). */
  void
  setKSearch(int k)
  {
    this->k_ = k;
    this->search_radius_ = 0.0;
  }

  /** \brief Start with all neighbours within radius (input units) instead of k nearest; the ball
   * doubles while the cell is not certified (at most 6 times, and only while it holds fewer than
   * getMaxNeighbours() points). Also sets k to 0 (last call wins). */
  void
  setRadiusSearch(double radius)
  {
    this->search_radius_ = radius;
    this->k_ = 0;
  }

  /** \brief Largest neighbourhood (number of points, the point itself included, plus its
   * duplicates) the certification may grow to; >= 3. Setting it to the start k reproduces a
   * fixed-k construction like the paper's (cells not certified within k become kUncertified). */
  void
  setMaxNeighbours(int max_neighbours)
  {
    max_neighbours_ = max_neighbours;
  }
  int
  getMaxNeighbours() const
  {
    return max_neighbours_;
  }

  /** \brief Policy for the area of invalid cells (see InvalidCellPolicy). */
  void
  setInvalidCellPolicy(InvalidCellPolicy policy)
  {
    policy_ = policy;
  }
  InvalidCellPolicy
  getInvalidCellPolicy() const
  {
    return policy_;
  }

  /** \brief Duplicate tolerance, relative to the median k-th neighbour distance (default 1e-6;
   * 0 merges only exactly coincident points; at most kMaxDuplicateTolerance, else compute()
   * fails: larger values merge neighbouring samples, not duplicates, see there). */
  void
  setDuplicateTolerance(double relative_tolerance)
  {
    duplicate_tolerance_ = relative_tolerance;
  }
  double
  getDuplicateTolerance() const
  {
    return duplicate_tolerance_;
  }

  /** \brief Slim threshold: a closed cell with area < threshold * pi * r_max^2 is kSlim
   * (default 1e-3, in [0, 1)). */
  void
  setSlimThreshold(double threshold)
  {
    slim_threshold_ = threshold;
  }
  double
  getSlimThreshold() const
  {
    return slim_threshold_;
  }

  /** \brief How neighbours are placed in the tangent plane (default kDistancePreserving). */
  void
  setTangentProjection(TangentProjection projection)
  {
    projection_ = projection;
  }
  TangentProjection
  getTangentProjection() const
  {
    return projection_;
  }

  /** \brief View point towards which estimated normals are flipped (default origin). */
  void
  setViewPoint(float vpx, float vpy, float vpz)
  {
    viewpoint_ = Eigen::Vector3d(vpx, vpy, vpz);
  }

  /** \brief Number of OpenMP threads; 0 = all cores. Results do not depend on it. */
  void
  setNumberOfThreads(unsigned int num_threads = 0)
  {
    num_threads_ = num_threads;
  }

  /** \brief Progress of compute(): fractions in [0, 1], non-decreasing, ending with 1, always on
   *  the calling thread (see ProgressCallback). Pass 1 (kNN, normals and cells of every row) covers
   *  0 to 0.9 in proportion to the rows done; the recomputation of duplicate clusters and of the
   *  invalid cells the last 0.1. Empty (the default): nothing is counted. Results do not depend on it. */
  void
  setProgressCallback(ProgressCallback callback)
  {
    progress_ = std::move(callback);
  }

  // ----- results of the last compute() -----

  /** \brief Number of output rows per CellStatus (all zero before compute or after a failure).
   *  When most finite rows have no valid cell (invalidCellCount() above half of them: a search
   *  radius below the spacing, collinear points), compute() warns (PCL_WARN). */
  const StatusCounts&
  getStatusCounts() const
  {
    return status_counts_;
  }
  /** \brief Sum of the finite output areas, in index order (squared input units). */
  double
  getTotalArea() const
  {
    return total_area_;
  }
  /** \brief Mean area of the valid rows (NaN if none). */
  double
  getMeanValidArea() const
  {
    return mean_valid_area_;
  }
  /** \brief The absolute duplicate distance that was used (input units). */
  double
  getDuplicateDistance() const
  {
    return duplicate_distance_;
  }
  /** \brief Rows whose point has at least one duplicate (multiplicity > 1). */
  std::size_t
  getDuplicateCount() const
  {
    return duplicate_count_;
  }
  /** \brief Rows whose neighbourhood had to grow beyond the start k / radius. */
  std::size_t
  getGrownCount() const
  {
    return grown_count_;
  }
  /** \brief Rows whose given normal was NaN/zero and was re-estimated by PCA. */
  std::size_t
  getRecomputedNormalCount() const
  {
    return recomputed_normal_count_;
  }
  /** \brief Normals used for the tangent planes, one per output row (unit length; NaN for
   * non-finite points), with curvature when estimated here (NaN when given). */
  typename NormalCloud::ConstPtr
  getNormals() const
  {
    return used_normals_;
  }
  /** \brief True if the last compute() estimated (some) normals itself. */
  bool
  normalsWereEstimated() const
  {
    return normals_estimated_;
  }
  /** \brief Median over the finite points of the surface variation of the last compute()'s
   * estimated normals (getNormals() curvature); NaN when normals were given (even if some were
   * re-estimated). Above kCurvedNeighbourhoodVariation compute() warns (PCL_WARN): the
   * neighbourhood (k or radius) is large against the surface's curvature, or the points are no
   * surface, and normals and areas are unreliable. */
  double
  getMedianSurfaceVariation() const
  {
    return median_surface_variation_;
  }

protected:
  using Base::normals_;
  using pcl::Feature<PointInT, PointOutT>::feature_name_;
  using pcl::Feature<PointInT, PointOutT>::input_;
  using pcl::Feature<PointInT, PointOutT>::indices_;
  using pcl::Feature<PointInT, PointOutT>::surface_;
  using pcl::Feature<PointInT, PointOutT>::tree_;
  using pcl::Feature<PointInT, PointOutT>::k_;
  using pcl::Feature<PointInT, PointOutT>::search_radius_;

  /** \brief Validates inputs and parameters; does NOT require normals (see class doc). */
  bool
  initCompute() override;

private:
  /// One neighbour of the query, relative to the (cluster) centre.
  struct Neighbour
  {
    double d2;
    double x, y, z;
    int index;
  };

  /// Per-thread scratch: never shared between threads.
  struct Scratch
  {
    pcl::Indices indices;
    std::vector<float> sqr_distances;
    std::vector<double> exact_sqr_distances;
    std::vector<Neighbour> neighbours;
    std::vector<int> duplicates;
    TangentVoronoiCell cell;
  };

  /// Result for one point.
  struct CellResult
  {
    double cell_area = 0.0;      ///< area of the whole (cluster) cell
    double r_max = 0.0;          ///< farthest vertex distance
    double nearest = 0.0;        ///< distance to the nearest non-duplicate neighbour
    double box = 0.0;            ///< half width of the start box that was used
    CellStatus status = CellStatus::kNonFinite;
    int multiplicity = 1;
    bool grew = false;
    bool normal_recomputed = false;
    Eigen::Vector3d normal = Eigen::Vector3d::Zero();
    double curvature = 0.0;
  };

  void
  computeFeature(PointCloudOut& output) override;

  /** \brief Compute the cell of point i. cluster (sorted indices, or nullptr = local duplicates)
   * is the set of points treated as coincident with i. min_box: minimal start box half width.
   * On return scratch.cell holds the cell and scratch.neighbours the non-duplicate neighbours
   * sorted by (distance, index). */
  void
  computePoint(int i, const std::vector<int>* cluster, double min_box, Scratch& scratch,
               CellResult& result) const;

  double
  estimateScale() const;

  int max_neighbours_ = 256;
  InvalidCellPolicy policy_ = InvalidCellPolicy::kCloseAtSite;
  double duplicate_tolerance_ = 1e-6;
  double slim_threshold_ = 1e-3;
  TangentProjection projection_ = TangentProjection::kDistancePreserving;
  Eigen::Vector3d viewpoint_ = Eigen::Vector3d::Zero();
  unsigned int num_threads_ = 0;
  ProgressCallback progress_;

  // Per-compute state.
  const detail::ExactKdTree* exact_tree_ = nullptr; ///< fast path when the search is ours
  double duplicate_distance_ = 0.0;
  bool radius_mode_ = false;

  StatusCounts status_counts_{};
  double total_area_ = 0.0;
  double mean_valid_area_ = 0.0;
  std::size_t duplicate_count_ = 0;
  std::size_t grown_count_ = 0;
  std::size_t recomputed_normal_count_ = 0;
  bool normals_estimated_ = false;
  double median_surface_variation_ = std::numeric_limits<double>::quiet_NaN();
  typename NormalCloud::Ptr used_normals_;

public:
  PCL_MAKE_ALIGNED_OPERATOR_NEW
};

} // namespace pcl_pbmh

#ifdef PCL_NO_PRECOMPILE
#include <pcl_pbmh/impl/voronoi_area.hpp>
#endif
