/*
 * pcl_pbmh: Point-Based Manifold Harmonics for PCL.
 * Registered point types written by the pcl_pbmh features and tools.
 */
#pragma once

#include <pcl/point_types.h>
#include <pcl/register_point_struct.h>

#include <array>
#include <cstddef>
#include <cstdint>

namespace pcl_pbmh {

/** \brief Why a point's tangent-plane Voronoi cell is, or is not, an exact certified cell.
 *
 * Stored as an int32 in the PCD field `status`, so the numeric values are part of the file format:
 * never renumber them.
 */
enum class CellStatus : std::int32_t {
  kValid = 0,        ///< closed cell, certified: no point farther away could cut it
  kOpen = 1,         ///< unbounded cell: the point lies on the hull of its projected neighbours (boundary)
  kSlim = 2,         ///< closed but degenerate cell (needle-like, e.g. collinear neighbours)
  kUncertified = 3,  ///< closed cell, but the neighbourhood limit was reached before certification
  kIsolated = 4,     ///< no usable neighbour at all (single point, or all others coincide with it)
  kNonFinite = 5,    ///< the point itself is NaN / Inf: outputs are NaN (a NaN or zero normal at a finite
                     ///< point is re-estimated, see VoronoiAreaEstimation)
};

/** \brief Number of CellStatus values (for status histograms). */
constexpr int kCellStatusCount = 6;

/** \brief Human-readable name of a cell status ("valid", "open", ...). */
inline const char*
cellStatusName(CellStatus s)
{
  switch (s) {
  case CellStatus::kValid: return "valid";
  case CellStatus::kOpen: return "open";
  case CellStatus::kSlim: return "slim";
  case CellStatus::kUncertified: return "uncertified";
  case CellStatus::kIsolated: return "isolated";
  case CellStatus::kNonFinite: return "non_finite";
  }
  return "unknown";
}

/** \brief Number of finite points without a valid Voronoi cell (open, slim, uncertified or
 *  isolated), from a status histogram (VoronoiAreaEstimation::getStatusCounts()). Such points get
 *  substitute areas (InvalidCellPolicy); a sampled surface has them only at its boundary and in
 *  defects, so most points invalid means the cloud is not sampled as a surface at this
 *  neighbourhood size (collinear points, or a search radius / k too small to reach a neighbour). */
inline std::size_t
invalidCellCount(const std::array<std::size_t, kCellStatusCount>& status)
{
  std::size_t invalid = 0;
  for (int s = 0; s < kCellStatusCount; ++s)
    if (s != static_cast<int>(CellStatus::kValid) && s != static_cast<int>(CellStatus::kNonFinite))
      invalid += status[s];
  return invalid;
}

/** \brief Whether more than half of the finite points have no valid cell (invalidCellCount()):
 *  the rule by which VoronoiAreaEstimation and the tools warn that a cloud does not look like a
 *  sampled surface at this neighbourhood size. */
inline bool
mostCellsAreInvalid(const std::array<std::size_t, kCellStatusCount>& status)
{
  const std::size_t invalid = invalidCellCount(status);
  const std::size_t finite = invalid + status[static_cast<int>(CellStatus::kValid)];
  return finite > 0 && 2 * invalid > finite;
}

/** \brief Output of VoronoiAreaEstimation: the mass of a point in the PB-MHB operator.
 *
 * PCD fields:
 *  - `area` (F8): area of the point's Voronoi cell in its estimated tangent plane, in squared
 *    input length units. For an invalid cell it is the value assigned by the InvalidCellPolicy.
 *    Points that coincide (duplicates) share one cell: each gets cell_area / multiplicity.
 *  - `sampling_radius` (F8): distance from the point to the farthest vertex of its cell (the paper's
 *    local epsilon), in input length units. NaN when the cell is open.
 *  - `status` (I4): a CellStatus value.
 *  - `multiplicity` (I4): number of input points that coincide with this one (1 = no duplicate).
 * Areas are double precision because exact lattices are checked to 1e-9 relative.
 */
struct EIGEN_ALIGN16 PointVoronoiArea
{
  double area;
  double sampling_radius;
  std::int32_t status;
  std::int32_t multiplicity;
  PCL_MAKE_ALIGNED_OPERATOR_NEW
};

} // namespace pcl_pbmh

// clang-format off
POINT_CLOUD_REGISTER_POINT_STRUCT(pcl_pbmh::PointVoronoiArea,
                                  (double, area, area)
                                  (double, sampling_radius, sampling_radius)
                                  (std::int32_t, status, status)
                                  (std::int32_t, multiplicity, multiplicity))
// clang-format on
