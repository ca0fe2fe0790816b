/*
 * pcl_pbmh: Delaunay triangulation of small planar point sets (tangent-plane neighbourhoods).
 */
#pragma once

#include <Eigen/Core>

#include <array>
#include <cstdint>
#include <memory>
#include <vector>

namespace pcl_pbmh {

/** \brief Delaunay triangulation of a small planar point set, with exact predicates.
 *
 * Meant for the local neighbourhoods of Belkin et al.'s operator (tens to a few hundred points,
 * often lattice-like with many cocircular points), called once per point of a cloud; an object
 * keeps its scratch memory between calls, so use one object per thread.
 *
 * Algorithm: the points are sorted lexicographically and inserted one by one (Bowyer-Watson
 * cavity re-triangulation with "ghost" triangles standing for the outside of the convex hull, so
 * no bounding super-triangle is needed and the hull is exact).
 *
 * Robustness: the coordinates are first snapped to an integer grid with a power-of-two step of at
 * most 2^-28 of the bounding box's half-size (a perturbation of at most 2^-29 of it, about 2e-9;
 * none at all for input on a dyadic grid, e.g. integer or multiple-of-0.25 coordinates), on
 * which the orientation and in-circle predicates are evaluated *exactly* in 64/128-bit integer
 * arithmetic. The result is therefore an exact Delaunay triangulation of the snapped points: it is
 * always a valid planar triangulation of their convex hull, whatever the input. Ties (four or more
 * cocircular points, e.g. a square lattice) are broken by the insertion order, which only depends
 * on the snapped coordinates and then the input index: the output is deterministic and, for
 * distinct points, independent of the input order. Input that is degenerate only up to rounding
 * (e.g. collinear hull points with inexact coordinates) can give sliver triangles of near-zero
 * area on the hull: valid for the snapped points, harmless for area-weighted sums.
 *
 * Degenerate input: points that coincide after snapping are inserted once (the one with the
 * smallest input index is kept; the others are in no triangle and are counted by
 * duplicateCount()). Fewer than three distinct points, or all points collinear, give no triangle
 * (compute() still returns true).
 */
class Delaunay2D
{
public:
  using Ptr = std::shared_ptr<Delaunay2D>;
  using ConstPtr = std::shared_ptr<const Delaunay2D>;
  /// Indices of a triangle's three vertices into the input columns, counter-clockwise.
  using Triangle = std::array<int, 3>;

  /** \brief Triangulate.
   * \param[in] points 2 x N planar coordinates (any units); every entry must be finite
   * \return false (with PCL_ERROR) if a coordinate is not finite or N does not fit an int;
   *         true otherwise, including the degenerate cases above
   */
  bool
  compute(const Eigen::Ref<const Eigen::Matrix2Xd>& points);

  /** \brief Triangles of the last compute(), counter-clockwise (positive signed area in the input
   * coordinates, up to the snapping), each rotated so that its smallest index comes first, sorted
   * lexicographically. For n distinct points with h of them on the hull boundary (collinear
   * boundary points included) there are 2n - 2 - h triangles. */
  const std::vector<Triangle>&
  triangles() const
  {
    return triangles_;
  }

  /** \brief Number of points on the boundary of the convex hull (collinear boundary points
   * included); 0 when there is no triangle. */
  int
  hullSize() const
  {
    return hull_size_;
  }

  /** \brief Number of input points dropped because they coincide with another after snapping. */
  int
  duplicateCount() const
  {
    return duplicate_count_;
  }

private:
  /// A triangle of the working mesh: vertex ids (into the sorted, de-duplicated vertices;
  /// kGhost = the vertex at infinity, always stored last) and the neighbours opposite each vertex.
  struct Face
  {
    std::array<int, 3> v;
    std::array<int, 3> nb;
    bool alive;
  };
  static constexpr int kGhost = -1;

  bool
  inConflict(const Face& f, int p) const;
  int
  locate(int p) const;
  void
  insert(int p);
  void
  initialize(int a, int b, int c);

  std::vector<Triangle> triangles_;
  int hull_size_ = 0;
  int duplicate_count_ = 0;

  // Scratch, kept between calls.
  std::vector<std::int64_t> x_, y_; ///< snapped coordinates of the distinct vertices, sorted
  std::vector<int> original_;       ///< input index of each distinct vertex
  std::vector<int> order_;
  std::vector<std::int64_t> sx_, sy_;
  std::vector<Face> faces_;
  std::vector<int> free_faces_;
  std::vector<int> mark_; ///< per face: stamp of the insertion that tested it
  std::vector<char> mark_state_;
  std::vector<int> stack_, cavity_;
  struct BoundaryEdge
  {
    int u, w, outer;
  };
  std::vector<BoundaryEdge> boundary_;
  std::vector<int> made_; ///< faces created by the current insertion
  std::vector<int> start_of_, end_of_, vertex_stamp_; ///< per vertex (+1 for the ghost)
  int stamp_ = 0;
  int hint_ = -1; ///< a ghost face next to the last inserted vertex
};

} // namespace pcl_pbmh
