/*
 * pcl_pbmh: the epsilon-ball neighbourhood graph shared by every operator.
 */
#pragma once

#include <Eigen/Core>

#include <cstdint>
#include <vector>

namespace pcl_pbmh {

/** \brief Symmetric epsilon-ball neighbourhood graph of a point set, in compressed-row form.
 *
 * Row i lists every j != i with |p_i - p_j|^2 <= radius^2, in ascending j, together with that
 * squared distance. Distances are evaluated in double precision from the input coordinates with
 * a formula that is symmetric in i and j, so j is in row i exactly when i is in row j and the two
 * stored squared distances are bitwise equal: operators assembled from the graph are exactly
 * symmetric. Points with a non-finite coordinate have empty rows and appear in no row.
 *
 * The graph is built with a uniform grid of cell size `radius` (exact, not approximate), in
 * parallel; the result does not depend on the number of threads.
 */
struct RadiusGraph
{
  /// Row pointers: row i is [offsets[i], offsets[i+1]). Size N + 1.
  std::vector<std::int64_t> offsets;
  /// Column indices (neighbour point indices), ascending within each row.
  std::vector<int> indices;
  /// Squared Euclidean distances |p_i - p_j|^2, in squared input units, parallel to indices.
  std::vector<double> squared_distances;
  /// The radius the graph was built with, in input units.
  double radius = 0.0;

  /// Number of points (rows).
  int
  size() const
  {
    return offsets.empty() ? 0 : static_cast<int>(offsets.size() - 1);
  }
  /// Number of neighbours of point i.
  int
  degree(int i) const
  {
    return static_cast<int>(offsets[i + 1] - offsets[i]);
  }
  /// Total number of stored (directed) edges.
  std::int64_t
  edgeCount() const
  {
    return offsets.empty() ? 0 : offsets.back();
  }
};

/** \brief Build the epsilon-ball graph of `points`.
 * \param[in] points 3 x N coordinates, in input units (NaN columns allowed: they get empty rows)
 * \param[in] radius ball radius, > 0, in input units
 * \param[in] num_threads 0 = all cores
 * \throws std::invalid_argument if radius is not a positive finite number
 * \throws std::length_error before allocating the edges if their 12 bytes each exceed
 *         processMemoryBytes() (a radius far above the spacing: up to N^2 edges)
 */
RadiusGraph
buildRadiusGraph(const Eigen::Matrix3Xd& points, double radius, unsigned int num_threads = 0);

} // namespace pcl_pbmh
