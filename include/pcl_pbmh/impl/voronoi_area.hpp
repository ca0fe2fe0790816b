/*
 * pcl_pbmh: VoronoiAreaEstimation implementation (see voronoi_area.h for the contract).
 */
#pragma once

#include <pcl_pbmh/voronoi_area.h>

#include <pcl/console/print.h>
#include <pcl/search/kdtree.h>

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <climits>
#include <cmath>
#include <cstddef>
#include <limits>
#include <numeric>
#include <utility>
#include <vector>

#ifdef _OPENMP
#include <omp.h>
#endif

namespace pcl_pbmh {

namespace detail {

/// Lower median (deterministic, no averaging) of v; v is reordered. NaN if empty.
inline double
lowerMedian(std::vector<double>& v)
{
  if (v.empty())
    return std::numeric_limits<double>::quiet_NaN();
  const std::size_t mid = (v.size() - 1) / 2;
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(mid), v.end());
  return v[mid];
}

/// Union-find with the smallest index as root (deterministic).
struct MinUnionFind
{
  std::vector<int> parent;
  explicit MinUnionFind(std::size_t n) : parent(n)
  {
    std::iota(parent.begin(), parent.end(), 0);
  }
  int
  find(int a)
  {
    while (parent[a] != a) {
      parent[a] = parent[parent[a]];
      a = parent[a];
    }
    return a;
  }
  void
  unite(int a, int b)
  {
    a = find(a);
    b = find(b);
    if (a == b)
      return;
    if (a < b)
      parent[b] = a;
    else
      parent[a] = b;
  }
};

// Largest neighbourhood a duplicate cluster may push a query to, as a multiple of max_neighbours.
constexpr int kClusterQueryFactor = 16;
// In radius mode the ball doubles at most this many times.
constexpr int kMaxRadiusDoublings = 6;
// An estimated normal's PCA neighbourhood counts as a line when its middle covariance eigenvalue is
// below this share of the largest (the points' spread across the line under a tenth of the spread
// along it): a scan line sampled 8 or more times more densely than the lines are apart puts all 16
// nearest points on one line, and the normal came out 39 degrees off at the median (55 % of them
// more than 30 degrees). Ordinary neighbourhoods, even of lattices 4-7 times finer along one
// direction, are far above it.
constexpr double kLinearNeighbourhood = 0.01;
// Default number of start neighbours k (setKSearch); also the rank that sets the boundary reach
// in radius mode, which has no k of its own.
constexpr int kDefaultStartNeighbours = 16;
// Boundary reach, in units of the distance of the (k-1)-th nearest non-duplicate neighbour (k the
// first query size, 16 by default: ~2.3 spacings away). Neighbours beyond it do not clip. In an
// (eps, s eps)-sample every cell lies within eps of its site (Lemma 1.1), so an interior cell never
// needs a point that far (its certificate needs those within 2 r_max, a few spacings); a cell that
// only such a point could close has no sample around it on that side: the cloud ends there (its
// boundary, a hole) and a lone stray point far beyond does not make it an interior cell. Without
// the reach, one outlier 2e8 away (found by the fuzzer) closed every boundary cell facing it, with
// areas up to 1e9 instead of 1e-2, and the spectrum was lost in that mass range. 8 leaves a factor
// of ~4 over the widest certificate of a random cloud's interior cells.
constexpr double kBoundaryReach = 8.0;

} // namespace detail

template <typename PointInT, typename PointNT, typename PointOutT>
VoronoiAreaEstimation<PointInT, PointNT, PointOutT>::VoronoiAreaEstimation()
{
  feature_name_ = "VoronoiAreaEstimation";
  k_ = detail::kDefaultStartNeighbours;
  search_radius_ = 0.0;
}

template <typename PointInT, typename PointNT, typename PointOutT>
bool
VoronoiAreaEstimation<PointInT, PointNT, PointOutT>::initCompute()
{
  status_counts_.fill(0);
  total_area_ = 0.0;
  mean_valid_area_ = std::numeric_limits<double>::quiet_NaN();
  duplicate_count_ = grown_count_ = recomputed_normal_count_ = 0;
  normals_estimated_ = false;
  median_surface_variation_ = std::numeric_limits<double>::quiet_NaN();
  used_normals_.reset(new NormalCloud);

  exact_tree_ = nullptr;
  if (!tree_) {
    auto search = std::make_shared<ExactKdTreeSearch<PointInT>>();
    search->setNumberOfThreads(num_threads_);
    tree_ = search;
  }
  // FeatureFromNormals::initCompute would reject missing normals: skip it on purpose.
  if (!pcl::Feature<PointInT, PointOutT>::initCompute()) {
    PCL_ERROR("[pcl_pbmh::VoronoiAreaEstimation::initCompute] Init failed (empty input cloud, "
              "or neither/both of k and radius set).\n");
    return false;
  }
  const auto fail = [this](const char* what) {
    PCL_ERROR("[pcl_pbmh::VoronoiAreaEstimation::initCompute] %s\n", what);
    pcl::Feature<PointInT, PointOutT>::deinitCompute();
    return false;
  };
  if (surface_ != input_)
    return fail("A search surface different from the input cloud is not supported: the Voronoi "
                "cells are a construction over the input cloud itself (use setIndices() to "
                "select output rows).");
  if (input_->size() > static_cast<std::size_t>(INT_MAX / 2))
    return fail("Input cloud too large (more than INT_MAX / 2 points).");
  for (const auto i : *indices_)
    if (i < 0 || static_cast<std::size_t>(i) >= input_->size())
      return fail("An index is outside the input cloud.");
  // A search method restricted to indices would leave the other points out of every cell (the
  // cells are a construction over the whole cloud): it is rebuilt over the whole input, as
  // pcl::Feature does for a search method over another cloud.
  if (tree_->getIndices() && !tree_->getIndices()->empty())
    tree_->setInputCloud(input_);
  if (search_radius_ != 0.0 && !(std::isfinite(search_radius_) && search_radius_ > 0.0))
    return fail("The search radius must be a positive finite number.");
  if (search_radius_ == 0.0 && k_ < 3)
    return fail("k must be at least 3 (the point itself and two neighbours).");
  if (max_neighbours_ < 3 || (search_radius_ == 0.0 && max_neighbours_ < k_))
    return fail("max_neighbours must be at least 3 and at least k.");
  if (!(duplicate_tolerance_ >= 0.0 && duplicate_tolerance_ <= kMaxDuplicateTolerance))
    return fail("The duplicate tolerance must be in [0, kMaxDuplicateTolerance = 0.1] (relative to the k-th "
                "neighbour distance; larger values merge neighbouring samples, not duplicates).");
  if (!(slim_threshold_ >= 0.0 && slim_threshold_ < 1.0))
    return fail("The slim threshold must be in [0, 1).");
  if (normals_ && normals_->size() != input_->size())
    return fail("The normal cloud must have as many points as the input cloud.");
  if (const auto* ours = dynamic_cast<const ExactKdTreeSearch<PointInT>*>(tree_.get()))
    if (ours->getInputCloud() == input_ && !ours->getIndices())
      exact_tree_ = &ours->tree();
  return true;
}

template <typename PointInT, typename PointNT, typename PointOutT>
double
VoronoiAreaEstimation<PointInT, PointNT, PointOutT>::estimateScale() const
{
  // Median distance to the k-th neighbour over a deterministic sample of the output rows. Zero
  // distances (points buried in duplicates) are ignored so that heavy duplication cannot switch
  // near-duplicate merging off.
  const PointCloudIn& cloud = *input_;
  const std::size_t rows = indices_->size();
  const std::size_t stride = std::max<std::size_t>(1, rows / 1024);
  pcl::Indices idx;
  std::vector<float> d2;
  std::vector<double> dist;
  for (std::size_t r = 0; r < rows; r += stride) {
    const auto& p = cloud[(*indices_)[r]];
    if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z))
      continue;
    const int found = tree_->nearestKSearch(cloud, (*indices_)[r], k_, idx, d2);
    double m = 0.0;
    for (int t = 0; t < found; ++t) {
      const auto& q = cloud[idx[t]];
      const double dx = double(q.x) - p.x, dy = double(q.y) - p.y, dz = double(q.z) - p.z;
      m = std::max(m, dx * dx + dy * dy + dz * dz);
    }
    if (m > 0.0)
      dist.push_back(std::sqrt(m));
  }
  const double med = detail::lowerMedian(dist);
  return std::isfinite(med) ? med : 0.0;
}

template <typename PointInT, typename PointNT, typename PointOutT>
void
VoronoiAreaEstimation<PointInT, PointNT, PointOutT>::computePoint(int i,
                                                                  const std::vector<int>* cluster,
                                                                  double min_box, Scratch& s,
                                                                  CellResult& res) const
{
  const PointCloudIn& cloud = *input_;
  const Eigen::Vector3d p(cloud[i].x, cloud[i].y, cloud[i].z);
  const double tol2 = duplicate_distance_ * duplicate_distance_;
  res = CellResult();

  Eigen::Vector3d normal = Eigen::Vector3d::Zero();
  bool normal_fixed = false;
  if (normals_) {
    const auto& np = (*normals_)[i];
    const Eigen::Vector3d n(np.normal_x, np.normal_y, np.normal_z);
    if (isUsableNormal(np)) {
      normal = n / n.norm();
      normal_fixed = true;
      res.curvature = std::numeric_limits<double>::quiet_NaN();
    }
    else {
      res.normal_recomputed = true;
    }
  }

  const int k_start = k_;
  int q = k_start;
  double rad = search_radius_;
  // Neighbours in the PCA of an estimated normal (kNN mode): k - 1, more where they lie along a line.
  std::size_t pca_neighbours = static_cast<std::size_t>(std::max(k_start - 1, 0));
  // kNN mode, exact tree: only points with squared distance <= bound2 are asked for.
  double bound2 = std::numeric_limits<double>::infinity();
  int queries = 0;
  const int hard_cap = detail::kClusterQueryFactor * max_neighbours_;

  for (;;) {
    ++queries;
    int found;
    if (exact_tree_) {
      const double qd[3] = {p.x(), p.y(), p.z()};
      if (radius_mode_) {
        found = exact_tree_->radius(qd, rad, s.indices, s.exact_sqr_distances);
      }
      else {
        found = exact_tree_->nearestK(qd, q, s.indices, s.exact_sqr_distances, bound2);
      }
    }
    else {
      found = radius_mode_ ? tree_->radiusSearch(cloud, i, rad, s.indices, s.sqr_distances)
                           : tree_->nearestKSearch(cloud, i, q, s.indices, s.sqr_distances);
    }
    found = std::max(found, 0);
    const bool full = found >= q;

    s.duplicates.clear();
    s.neighbours.clear();
    double max_d2 = 0.0;
    for (int t = 0; t < found; ++t) {
      const int j = s.indices[t];
      const auto& qp = cloud[j];
      const double wx = double(qp.x) - p.x(), wy = double(qp.y) - p.y(), wz = double(qp.z) - p.z();
      const double d2 = wx * wx + wy * wy + wz * wz;
      max_d2 = std::max(max_d2, d2);
      bool dup;
      if (j == i)
        dup = true;
      else if (cluster)
        dup = std::binary_search(cluster->begin(), cluster->end(), j);
      else
        dup = d2 <= tol2;
      if (dup) {
        if (j != i)
          s.duplicates.push_back(j);
      }
      else {
        s.neighbours.push_back({d2, wx, wy, wz, j});
      }
    }

    // Cluster centre: centroid of the members, summed in index order (order independent).
    Eigen::Vector3d c = p;
    int m = 1;
    if (cluster) {
      m = static_cast<int>(cluster->size());
      Eigen::Vector3d sum = Eigen::Vector3d::Zero();
      for (int j : *cluster)
        sum += Eigen::Vector3d(cloud[j].x, cloud[j].y, cloud[j].z);
      c = sum / m;
    }
    else if (!s.duplicates.empty()) {
      s.duplicates.push_back(i);
      std::sort(s.duplicates.begin(), s.duplicates.end());
      m = static_cast<int>(s.duplicates.size());
      Eigen::Vector3d sum = Eigen::Vector3d::Zero();
      for (int j : s.duplicates)
        sum += Eigen::Vector3d(cloud[j].x, cloud[j].y, cloud[j].z);
      c = sum / m;
    }
    const Eigen::Vector3d shift = p - c;
    const double c_shift = shift.norm();
    if (m > 1) {
      for (Neighbour& nb : s.neighbours) {
        nb.x += shift.x();
        nb.y += shift.y();
        nb.z += shift.z();
        nb.d2 = nb.x * nb.x + nb.y * nb.y + nb.z * nb.z;
      }
    }
    std::sort(s.neighbours.begin(), s.neighbours.end(),
              [](const Neighbour& a, const Neighbour& b) {
                return a.d2 < b.d2 || (a.d2 == b.d2 && a.index < b.index);
              });

    // Every point not returned is farther than sqrt(horizon2) from p (infinity: none left).
    double horizon2;
    if (radius_mode_)
      horizon2 = rad * rad;
    else if (full)
      horizon2 = max_d2;
    else
      horizon2 = bound2;
    const bool more = std::isfinite(horizon2);
    const int limit = std::min(max_neighbours_ + m - 1, hard_cap);

    bool can_grow;
    if (radius_mode_)
      can_grow = static_cast<int>(s.neighbours.size()) + m < max_neighbours_ &&
                 queries <= detail::kMaxRadiusDoublings;
    else
      can_grow = more && full && q < limit;
    // closed_r2 > 0: the cell is closed with that squared farthest-vertex distance, so only the
    // points within 2 r_max can still cut it: ask the exact tree for exactly those.
    const auto grow = [&](double closed_r2) {
      if (radius_mode_) {
        rad *= 2.0;
      }
      else if (exact_tree_ && closed_r2 > 0.0) {
        q = limit;
        bound2 = 4.0 * closed_r2 * (1.0 + 1e-9);
      }
      else {
        q = std::min(2 * q, limit);
        bound2 = std::numeric_limits<double>::infinity();
      }
    };

    res.multiplicity = m;
    res.grew = queries > 1;
    if (s.neighbours.empty()) {
      if (can_grow) {
        grow(0.0);
        continue;
      }
      res.status = CellStatus::kIsolated;
      res.cell_area = 0.0;
      res.r_max = std::numeric_limits<double>::quiet_NaN();
      res.nearest = std::numeric_limits<double>::quiet_NaN();
      res.normal = normal_fixed ? normal : Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());
      if (!normal_fixed)
        res.curvature = std::numeric_limits<double>::quiet_NaN();
      return;
    }

    if (!normal_fixed) {
      if (!radius_mode_ && s.neighbours.size() < pca_neighbours && can_grow) {
        grow(0.0);
        continue;
      }
      // PCA of the centre (offset 0) and the first pca_neighbours non-duplicate neighbours (radius
      // mode: all of them), in double, relative to the centre: exact offsets, no single-pass
      // cancellation.
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es;
      bool refetch = false;
      for (;;) {
        const std::size_t cnt = radius_mode_ ? s.neighbours.size() : std::min(pca_neighbours, s.neighbours.size());
        Eigen::Vector3d mean = Eigen::Vector3d::Zero();
        for (std::size_t t = 0; t < cnt; ++t)
          mean += Eigen::Vector3d(s.neighbours[t].x, s.neighbours[t].y, s.neighbours[t].z);
        mean /= static_cast<double>(cnt + 1);
        Eigen::Matrix3d cov = mean * mean.transpose();
        for (std::size_t t = 0; t < cnt; ++t) {
          const Eigen::Vector3d d =
              Eigen::Vector3d(s.neighbours[t].x, s.neighbours[t].y, s.neighbours[t].z) - mean;
          cov.noalias() += d * d.transpose();
        }
        es.computeDirect(cov);
        // Points along one line (a scan line sampled far more densely than the lines are apart)
        // leave the normal undefined about that line: take twice the neighbours, until they span
        // two directions or no more can be had (a truly linear cloud then gets an arbitrary
        // normal from up to getMaxNeighbours() points, as it did from k).
        const bool linear = es.eigenvalues()(1) < detail::kLinearNeighbourhood * es.eigenvalues()(2);
        const std::size_t widest = static_cast<std::size_t>(std::max(max_neighbours_ - 1, 1));
        if (radius_mode_ || !linear || pca_neighbours >= widest || cnt < pca_neighbours)
          break; // cnt < pca_neighbours: every neighbour there is was used
        pca_neighbours = std::min(2 * pca_neighbours, widest);
        if (s.neighbours.size() < pca_neighbours && can_grow) {
          refetch = true;
          break;
        }
      }
      if (refetch) {
        grow(0.0);
        continue;
      }
      normal = es.eigenvectors().col(0).normalized();
      const double sum = es.eigenvalues().sum();
      res.curvature = sum > 0.0 ? std::max(0.0, es.eigenvalues()(0)) / sum : 0.0;
      if ((viewpoint_ - c).dot(normal) < 0.0)
        normal = -normal;
      normal_fixed = true;
    }

    // Tangent frame (u, v, normal) right-handed; the axis least aligned with the normal seeds u.
    int axis = 0;
    const Eigen::Vector3d an = normal.cwiseAbs();
    if (an.y() < an(axis))
      axis = 1;
    if (an.z() < an(axis))
      axis = 2;
    const Eigen::Vector3d u = normal.cross(Eigen::Vector3d::Unit(axis)).normalized();
    const Eigen::Vector3d v = normal.cross(u);

    // Neighbours beyond the boundary reach (see detail::kBoundaryReach) do not clip. It is measured
    // from the (k-1)-th neighbour only once that many are fetched (a radius query may hold fewer:
    // a close pair's distance is no spacing); until then there is no reach. Radius mode has no k:
    // the default k sets the rank.
    const std::size_t kth = static_cast<std::size_t>(
        std::max((k_start > 0 ? k_start : detail::kDefaultStartNeighbours) - 1, 1));
    const double reach2 = s.neighbours.size() >= kth
                              ? detail::kBoundaryReach * detail::kBoundaryReach * s.neighbours[kth - 1].d2
                              : std::numeric_limits<double>::infinity();
    // Start box: twice the farthest fetched neighbour (within the reach). A cell reaching the box
    // is farther than any certificate could ever allow at this neighbourhood size.
    const double box = std::max(2.0 * std::sqrt(std::min(s.neighbours.back().d2, reach2)), min_box);
    TangentVoronoiCell& cell = s.cell;
    cell.reset(box);
    bool certified = false;
    bool beyond_reach = false; // a fetched neighbour lies beyond the reach: nothing more can clip
    double prev_d2 = -1.0;
    for (const Neighbour& nb : s.neighbours) {
      if (nb.d2 > reach2) {
        beyond_reach = true;
        break;
      }
      // Stop between (never inside) groups of equal distance: every point nearer than this one
      // has been clipped and none of the rest is nearer than 2 r_max in 3D.
      if (nb.d2 > prev_d2 && 4.0 * cell.maxVertexDistanceSquared() <= nb.d2) {
        certified = true;
        break;
      }
      prev_d2 = nb.d2;
      double x = nb.x * u.x() + nb.y * u.y() + nb.z * u.z();
      double y = nb.x * v.x() + nb.y * v.y() + nb.z * v.z();
      if (x == 0.0 && y == 0.0)
        continue; // projects onto the site itself: no bisector exists
      if (projection_ == TangentProjection::kDistancePreserving) {
        // Same direction in the plane, at the 3D distance (see TangentProjection).
        const double scale = std::sqrt(nb.d2 / (x * x + y * y));
        x *= scale;
        y *= scale;
      }
      cell.clipBisector(x, y, nb.index);
    }
    if (!certified) {
      if (!more || beyond_reach)
        certified = true; // the whole cloud, or everything within the reach, was clipped
      else {
        const double horizon = std::sqrt(horizon2) - c_shift;
        certified = horizon > 0.0 && 4.0 * cell.maxVertexDistanceSquared() <= horizon * horizon;
      }
    }
    if (!certified && can_grow) {
      grow(cell.isOpen() ? 0.0 : cell.maxVertexDistanceSquared());
      continue;
    }

    const double r2 = cell.maxVertexDistanceSquared();
    res.cell_area = cell.area();
    res.r_max = std::sqrt(r2);
    res.nearest = std::sqrt(s.neighbours.front().d2);
    res.box = box;
    res.normal = normal;
    if (cell.isOpen())
      res.status = CellStatus::kOpen;
    else if (!certified)
      res.status = CellStatus::kUncertified;
    else if (!(res.cell_area >= slim_threshold_ * M_PI * r2) || !(res.cell_area > 0.0))
      res.status = CellStatus::kSlim;
    else
      res.status = CellStatus::kValid;
    return;
  }
}

template <typename PointInT, typename PointNT, typename PointOutT>
void
VoronoiAreaEstimation<PointInT, PointNT, PointOutT>::computeFeature(PointCloudOut& output)
{
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const PointCloudIn& cloud = *input_;
  const std::size_t n_points = cloud.size();
  const std::size_t rows = indices_->size();
  radius_mode_ = search_radius_ > 0.0;
  duplicate_distance_ = duplicate_tolerance_ * (radius_mode_ ? search_radius_ : estimateScale());

  int threads = static_cast<int>(num_threads_);
#ifdef _OPENMP
  if (threads <= 0)
    threads = omp_get_num_procs();
#else
  threads = 1;
#endif
  threads = std::max(threads, 1);

  used_normals_->resize(rows);
  used_normals_->width = output.width;
  used_normals_->height = output.height;
  used_normals_->header = output.header;

  std::vector<CellStatus> status(rows, CellStatus::kNonFinite);
  std::vector<double> cell_area(rows, nan);
  std::vector<unsigned char> grew(rows, 0), recomputed(rows, 0);
  std::vector<int> row_of(n_points, -1);
  for (std::size_t r = 0; r < rows; ++r)
    row_of[(*indices_)[r]] = static_cast<int>(r);
  std::vector<std::vector<std::pair<int, int>>> pairs(static_cast<std::size_t>(threads));

  const auto store = [&](std::size_t r, const CellResult& res) {
    PointOutT& o = output[r];
    status[r] = res.status;
    cell_area[r] = res.cell_area;
    grew[r] = res.grew ? 1 : 0;
    recomputed[r] = res.normal_recomputed ? 1 : 0;
    o.multiplicity = res.multiplicity;
    o.status = static_cast<std::int32_t>(res.status);
    o.area = res.status == CellStatus::kIsolated ? 0.0 : res.cell_area / res.multiplicity;
    const bool has_radius = res.status == CellStatus::kValid || res.status == CellStatus::kSlim ||
                            res.status == CellStatus::kUncertified;
    o.sampling_radius = has_radius ? res.r_max : nan;
    pcl::Normal& nn = (*used_normals_)[r];
    nn.normal_x = static_cast<float>(res.normal.x());
    nn.normal_y = static_cast<float>(res.normal.y());
    nn.normal_z = static_cast<float>(res.normal.z());
    nn.curvature = static_cast<float>(res.curvature);
  };
  const auto store_non_finite = [&](std::size_t r) {
    PointOutT& o = output[r];
    status[r] = CellStatus::kNonFinite;
    o.area = nan;
    o.sampling_radius = nan;
    o.status = static_cast<std::int32_t>(CellStatus::kNonFinite);
    o.multiplicity = 1;
    pcl::Normal& nn = (*used_normals_)[r];
    nn.normal_x = nn.normal_y = nn.normal_z = nn.curvature = std::numeric_limits<float>::quiet_NaN();
  };

  // ---- Pass 1: every point, duplicates taken from its own neighbourhood. Rows run in the
  // tree's spatial order when we own the tree (cache locality; results do not depend on order).
  std::vector<int> order;
  order.reserve(rows);
  if (exact_tree_) {
    std::vector<unsigned char> seen(rows, 0);
    for (int id : exact_tree_->idsInTreeOrder()) {
      const int r = row_of[id];
      if (r >= 0 && !seen[r]) {
        seen[r] = 1;
        order.push_back(r);
      }
    }
    for (std::size_t r = 0; r < rows; ++r)
      if (!seen[r])
        order.push_back(static_cast<int>(r));
  }
  else {
    for (std::size_t r = 0; r < rows; ++r)
      order.push_back(static_cast<int>(r));
  }
  const std::ptrdiff_t n_rows = static_cast<std::ptrdiff_t>(rows);
  // Progress shares of the passes (see setProgressCallback); counting only with a callback.
  constexpr double kPass1End = 0.9, kRedoEnd = 0.95;
  detail::ParallelProgress pass1_progress(&progress_, static_cast<double>(n_rows), 0.0, kPass1End);
  const bool track1 = pass1_progress.active();
#pragma omp parallel num_threads(threads)
  {
    Scratch s;
    CellResult res;
    int tid = 0;
#ifdef _OPENMP
    tid = omp_get_thread_num();
#endif
    std::vector<std::pair<int, int>>& my_pairs = pairs[static_cast<std::size_t>(tid)];
#pragma omp for schedule(dynamic, 256)
    for (std::ptrdiff_t t = 0; t < n_rows; ++t) {
      if (track1) { // counts the rows started: the same total, no bookkeeping at every exit
        pass1_progress.add(1);
        pass1_progress.reportIfMaster();
      }
      const int r = order[static_cast<std::size_t>(t)];
      const int i = (*indices_)[r];
      const PointInT& pt = cloud[i];
      if (!std::isfinite(pt.x) || !std::isfinite(pt.y) || !std::isfinite(pt.z)) {
        store_non_finite(static_cast<std::size_t>(r));
        continue;
      }
      computePoint(i, nullptr, 0.0, s, res);
      store(static_cast<std::size_t>(r), res);
      for (int j : s.duplicates)
        if (j != i)
          my_pairs.emplace_back(std::min(i, j), std::max(i, j));
    }
  }

  if (progress_)
    progress_(kPass1End);

  // ---- Duplicate clusters: connected components of the "closer than tolerance" relation. ----
  std::vector<std::pair<int, int>> all_pairs;
  for (auto& v : pairs)
    all_pairs.insert(all_pairs.end(), v.begin(), v.end());
  std::sort(all_pairs.begin(), all_pairs.end());
  all_pairs.erase(std::unique(all_pairs.begin(), all_pairs.end()), all_pairs.end());
  std::vector<std::vector<int>> clusters;      // members (sorted) of clusters needing a recompute
  std::vector<int> cluster_of_row(rows, -1);   // index into clusters
  if (!all_pairs.empty()) {
    std::vector<int> nodes;
    nodes.reserve(all_pairs.size() * 2);
    for (const auto& pr : all_pairs) {
      nodes.push_back(pr.first);
      nodes.push_back(pr.second);
    }
    std::sort(nodes.begin(), nodes.end());
    nodes.erase(std::unique(nodes.begin(), nodes.end()), nodes.end());
    const auto id = [&](int pt) {
      return static_cast<int>(std::lower_bound(nodes.begin(), nodes.end(), pt) - nodes.begin());
    };
    detail::MinUnionFind uf(nodes.size());
    for (const auto& pr : all_pairs)
      uf.unite(id(pr.first), id(pr.second));
    // Members per root, in ascending point index.
    std::vector<int> root_slot(nodes.size(), -1);
    std::vector<std::vector<int>> members;
    for (std::size_t t = 0; t < nodes.size(); ++t) {
      const int root = uf.find(static_cast<int>(t));
      if (root_slot[root] < 0) {
        root_slot[root] = static_cast<int>(members.size());
        members.emplace_back();
      }
      members[root_slot[root]].push_back(nodes[t]);
    }
    // A point whose own neighbourhood saw a different cluster (chains of near-duplicates, or
    // clusters larger than its neighbourhood) is recomputed with the whole component.
    std::vector<int> slot_to_cluster(members.size(), -1);
    for (std::size_t t = 0; t < nodes.size(); ++t) {
      const int r = row_of[nodes[t]];
      if (r < 0)
        continue;
      const int slot = root_slot[uf.find(static_cast<int>(t))];
      if (output[r].multiplicity == static_cast<int>(members[slot].size()))
        continue;
      if (slot_to_cluster[slot] < 0) {
        slot_to_cluster[slot] = static_cast<int>(clusters.size());
        clusters.push_back(members[slot]);
      }
      cluster_of_row[r] = slot_to_cluster[slot];
    }
    std::vector<int> redo;
    for (std::size_t r = 0; r < rows; ++r)
      if (cluster_of_row[r] >= 0)
        redo.push_back(static_cast<int>(r));
    const std::ptrdiff_t n_redo = static_cast<std::ptrdiff_t>(redo.size());
    detail::ParallelProgress redo_progress(&progress_, static_cast<double>(n_redo), kPass1End, kRedoEnd);
    const bool track_redo = redo_progress.active();
#pragma omp parallel num_threads(threads)
    {
      Scratch s;
      CellResult res;
#pragma omp for schedule(dynamic, 16)
      for (std::ptrdiff_t t = 0; t < n_redo; ++t) {
        if (track_redo) {
          redo_progress.add(1);
          redo_progress.reportIfMaster();
        }
        const int r = redo[t];
        computePoint((*indices_)[r], &clusters[cluster_of_row[r]], 0.0, s, res);
        store(static_cast<std::size_t>(r), res);
      }
    }
  }

  // ---- Global statistics, reduced in row order (thread-count independent). ----
  std::size_t n_valid = 0;
  double valid_sum = 0.0;
  std::vector<double> valid_radii;
  std::vector<int> invalid;
  for (std::size_t r = 0; r < rows; ++r) {
    if (status[r] == CellStatus::kValid) {
      ++n_valid;
      valid_sum += output[r].area;
      valid_radii.push_back(output[r].sampling_radius);
    }
    else if (status[r] != CellStatus::kNonFinite)
      invalid.push_back(static_cast<int>(r));
  }
  mean_valid_area_ = n_valid > 0 ? valid_sum / static_cast<double>(n_valid) : nan;
  const double global_radius = detail::lowerMedian(valid_radii);

  // ---- Pass 2: areas of invalid cells. Reads only valid rows' radii, writes only invalid rows'
  // areas: no race, thread-count independent. ----
  const std::ptrdiff_t n_invalid = static_cast<std::ptrdiff_t>(invalid.size());
  if (progress_)
    progress_(kRedoEnd);
  detail::ParallelProgress pass2_progress(&progress_, static_cast<double>(n_invalid), kRedoEnd, 1.0);
  const bool track2 = pass2_progress.active();
#pragma omp parallel num_threads(threads)
  {
    Scratch s;
    CellResult res;
    std::vector<double> radii;
#pragma omp for schedule(dynamic, 16)
    for (std::ptrdiff_t t = 0; t < n_invalid; ++t) {
      if (track2) {
        pass2_progress.add(1);
        pass2_progress.reportIfMaster();
      }
      const int r = invalid[t];
      const int i = (*indices_)[r];
      const CellStatus st = status[r];
      const int m = output[r].multiplicity;
      if (policy_ == InvalidCellPolicy::kMeanOfValid && n_valid > 0) {
        output[r].area = mean_valid_area_ / m;
        continue;
      }
      if (st == CellStatus::kSlim)
        continue; // exact area of the computed cell
      const std::vector<int>* cl = cluster_of_row[r] >= 0 ? &clusters[cluster_of_row[r]] : nullptr;
      computePoint(i, cl, 0.0, s, res);
      // Disc radius: median sampling radius of the valid neighbours among the first k - 1.
      radii.clear();
      const std::size_t kn = radius_mode_ ? s.neighbours.size()
                                          : std::min<std::size_t>(s.neighbours.size(), k_ - 1);
      for (std::size_t t2 = 0; t2 < kn; ++t2) {
        const int rr = row_of[s.neighbours[t2].index];
        if (rr >= 0 && status[rr] == CellStatus::kValid)
          radii.push_back(output[rr].sampling_radius);
      }
      double rd = detail::lowerMedian(radii);
      if (!std::isfinite(rd))
        rd = global_radius;
      if (!std::isfinite(rd))
        rd = res.nearest; // no valid cell anywhere: the neighbour spacing is the only scale
      if (!std::isfinite(rd) || !(rd > 0.0)) {
        output[r].area = 0.0; // a lone point (or lone cluster) in a cloud without any scale
        continue;
      }
      if (st == CellStatus::kIsolated) {
        output[r].area = M_PI * rd * rd / m;
        continue;
      }
      if (policy_ == InvalidCellPolicy::kCloseAtSite && st == CellStatus::kOpen) {
        TangentVoronoiCell closed = s.cell;
        if (closed.closeAtSite()) {
          output[r].area = closed.area() / m;
          continue;
        }
      }
      if (rd > 0.5 * res.box)
        computePoint(i, cl, 2.0 * rd, s, res); // the box must not cut the disc
      output[r].area = s.cell.areaInDisc(rd) / m;
    }
  }

  // ---- Totals. ----
  bool dense = true;
  double total = 0.0;
  for (std::size_t r = 0; r < rows; ++r) {
    ++status_counts_[static_cast<int>(status[r])];
    if (std::isfinite(output[r].area))
      total += output[r].area;
    else
      dense = false;
    if (output[r].multiplicity > 1)
      ++duplicate_count_;
    grown_count_ += grew[r];
    recomputed_normal_count_ += recomputed[r];
  }
  total_area_ = total;
  output.is_dense = dense;
  used_normals_->is_dense = dense;
  normals_estimated_ = !normals_ || recomputed_normal_count_ > 0;
  // Most points without a valid cell: their areas are substitutes, and an operator built on them
  // describes the substitutes (a radius below the spacing gives every point area 0 or a guessed
  // disc). A surface has invalid cells only at its boundary and in defects.
  if (mostCellsAreInvalid(status_counts_)) {
    const std::size_t finite_rows = rows - status_counts_[static_cast<int>(CellStatus::kNonFinite)];
    const std::size_t invalid_rows = invalidCellCount(status_counts_);
    const std::size_t isolated = status_counts_[static_cast<int>(CellStatus::kIsolated)];
    PCL_WARN("[pcl_pbmh::VoronoiAreaEstimation::compute] %zu of %zu finite points have no valid Voronoi cell "
             "(%zu of them isolated: no neighbour %s); their areas are substitutes and results built on them "
             "are not meaningful: %s\n",
             invalid_rows, finite_rows, isolated, radius_mode_ ? "within the search radius" : "that is no duplicate",
             2 * isolated > finite_rows && radius_mode_ ? "the search radius is below the point spacing"
                                                      : "the cloud does not look like a sampled surface "
                                                        "(collinear points, or too few neighbours)");
  }
  if (!normals_) {
    std::vector<double> variation;
    variation.reserve(rows);
    for (const pcl::Normal& nn : *used_normals_)
      if (std::isfinite(nn.curvature))
        variation.push_back(nn.curvature);
    if (!variation.empty()) {
      median_surface_variation_ = detail::lowerMedian(variation);
      if (median_surface_variation_ > kCurvedNeighbourhoodVariation)
        PCL_WARN("[pcl_pbmh::VoronoiAreaEstimation::compute] the neighbourhoods of the estimated normals are far "
                 "from flat (median surface variation %.3g, above %.2g): k or the radius is large for the "
                 "surface's curvature, or the points are no surface; normals and areas are unreliable\n",
                 median_surface_variation_, kCurvedNeighbourhoodVariation);
    }
  }
  if (progress_)
    progress_(1.0);
}

} // namespace pcl_pbmh

#define PCL_PBMH_INSTANTIATE_VoronoiAreaEstimation(TIn, TN)                                    \
  template class pcl_pbmh::VoronoiAreaEstimation<TIn, TN, pcl_pbmh::PointVoronoiArea>;
