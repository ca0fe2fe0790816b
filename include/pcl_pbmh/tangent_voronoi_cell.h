/*
 * pcl_pbmh: Point-Based Manifold Harmonics for PCL.
 * Exact 2D Voronoi cell of a site at the origin of its tangent plane, by half-plane clipping.
 */
#pragma once

#include <cstddef>
#include <vector>

namespace pcl_pbmh {

/** \brief Convex Voronoi cell of a site placed at the origin of a 2D (tangent-plane) frame.
 *
 * The cell is stored as a counter-clockwise cycle of LINES, each a half-plane n . x <= c with a
 * unit normal n pointing out of the cell, and vertex i is computed as the intersection of line i
 * and line i+1 (mod size). Vertices are never interpolated along edges: interpolating next to the
 * large start box loses about |box| / |cell| digits, while a line-line intersection keeps full
 * relative precision for lines that are not nearly parallel (the lattice tests need 1e-9).
 *
 * The cell starts as the axis-aligned square box [-B, B]^2 (lines with negative ids, "box lines").
 * clipBisector(q) intersects it with the bisector half-plane of another site q, x . q <= |q|^2 / 2.
 * A cell that still has a box line after all clipping is unbounded as far as the clipped sites are
 * concerned: isOpen() is true.
 *
 * Units: whatever length unit the caller uses for the coordinates; areas are in its square.
 * The class owns scratch buffers, so one instance per thread avoids allocations after warm-up.
 */
class TangentVoronoiCell
{
public:
  /// Id of the four box lines (right, top, left, bottom); site ids given to clip*() must be >= 0.
  static constexpr int kBoxRight = -1;
  static constexpr int kBoxTop = -2;
  static constexpr int kBoxLeft = -3;
  static constexpr int kBoxBottom = -4;

  /** \brief One half-plane of the cell: nx * x + ny * y <= c, with (nx, ny) a unit vector. */
  struct Line
  {
    double nx, ny, c;
    int id; ///< caller's site id (>= 0), or a kBox* value
  };

  /** \brief Restart with the square box [-half_width, half_width]^2.
   * \param[in] half_width box half side, > 0 (in input length units). It also sets the clipping
   *            tolerance: a vertex must lie more than 1e-12 * half_width beyond a line to be cut off,
   *            so lines through an existing vertex (e.g. diagonal lattice neighbours) leave it alone.
   */
  void
  reset(double half_width);

  /** \brief Intersect the cell with the bisector half-plane of the site (qx, qy): x . q <= |q|^2/2.
   * \param[in] qx, qy the other site relative to the cell's site (must not be (0, 0))
   * \param[in] id caller's id of that site (>= 0), stored with the line (ids -1..-4 are the box,
   *            ids <= -5 the closing lines of closeAtSite())
   * \return true if the cell changed
   */
  bool
  clipBisector(double qx, double qy, int id);

  /** \brief Intersect the cell with the half-plane nx x + ny y <= c ((nx, ny) need not be unit).
   * \return true if the cell changed. An empty result (only possible when c < 0) leaves the cell
   *         empty (size() == 0, area() == 0).
   */
  bool
  clipHalfPlane(double nx, double ny, double c, int id);

  /** \brief Squared distance from the site (origin) to the farthest vertex (0 if empty). */
  double
  maxVertexDistanceSquared() const
  {
    return max_r2_;
  }

  /** \brief Area of the polygon (shoelace about the site, which lies inside: no cancellation). */
  double
  area() const;

  /** \brief True while any of the four box lines is still part of the cell. */
  bool
  isOpen() const;

  /** \brief Area of the intersection of the cell with the disc of radius r about the site. */
  double
  areaInDisc(double r) const;

  /** \brief Close an open cell at its site: every unbounded edge (a site line adjacent to a box
   * line) with outward direction d adds the half-plane d . x <= 0 through the site.
   *
   * For a site on a straight boundary of a regular sampling this keeps exactly the inner half of
   * the strip (area h^2/2 on a square lattice), at a convex corner exactly the inner quadrant, and
   * in general the part of the cell "behind" the site as seen from outside the sampled region.
   * \return true if the result is bounded (no box line left) and has positive area; false for
   *         a cell whose open directions are opposite (a strip or half-plane: collinear sites).
   */
  bool
  closeAtSite();

  /// Number of lines (= number of vertices).
  std::size_t
  size() const
  {
    return lines_.size();
  }
  /// Line i.
  const Line&
  line(std::size_t i) const
  {
    return lines_[i];
  }
  /// Vertex i = intersection of line i and line i + 1 (mod size), x coordinate.
  double
  vertexX(std::size_t i) const
  {
    return vx_[i];
  }
  /// Vertex i, y coordinate.
  double
  vertexY(std::size_t i) const
  {
    return vy_[i];
  }

private:
  void
  updateMaxRadius();

  std::vector<Line> lines_, new_lines_;
  std::vector<double> vx_, vy_, new_vx_, new_vy_, side_;
  double tol_ = 0.0;
  double max_r2_ = 0.0;
};

} // namespace pcl_pbmh
