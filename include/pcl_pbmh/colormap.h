/*
 * pcl_pbmh: colour maps for pictures of scalar fields on point clouds.
 */
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace pcl_pbmh {

/** \brief An 8-bit sRGB colour (gamma-encoded, as written to PNG / PointXYZRGB). */
struct Rgb8
{
  std::uint8_t r = 0;
  std::uint8_t g = 0;
  std::uint8_t b = 0;
};

inline bool
operator==(const Rgb8& a, const Rgb8& b)
{
  return a.r == b.r && a.g == b.g && a.b == b.b;
}
inline bool
operator!=(const Rgb8& a, const Rgb8& b)
{
  return !(a == b);
}

/** \brief Colour of a NaN / non-finite value: a medium grey, distinct from the light grey at the
 *  centre of the diverging map and from every colour of the sequential map. */
constexpr Rgb8 kNanColor{128, 128, 128};

/** \brief The two colour map families. */
enum class ColorMapKind {
  /// Moreland's cool-warm map: blue (t = 0) -> neutral light grey (t = 0.5) -> red (t = 1),
  /// interpolated in the Msh form of CIELAB. For signed fields (harmonics, Lf): the centre is 0.
  kDiverging,
  /// Dark indigo (t = 0) -> teal -> green -> light yellow (t = 1), interpolated in CIELAB with
  /// strictly increasing lightness. For unsigned fields (area, sampling radius, status).
  kSequential,
};

/** \brief Command-line name of a colour map kind ("diverging", "sequential"). */
const char*
colorMapKindName(ColorMapKind kind);

/** \brief Parse "diverging" or "sequential"; returns false for any other name. */
bool
parseColorMapKind(const std::string& name, ColorMapKind& kind);

/** \brief Colour at position t of the diverging map; t is clamped to [0, 1], NaN gives kNanColor.
 *
 * Ends: t = 0 is (59, 76, 192), t = 1 is (180, 4, 38), t = 0.5 is the neutral grey (221, 221, 221)
 * (CIELAB L* = 88, a* = b* = 0). The ends have the same lightness (L* 37.7) and the map is
 * symmetric in lightness, L*(t) = L*(1 - t) within 0.5, so that +v and -v are equally prominent.
 */
Rgb8
divergingColor(double t);

/** \brief Colour at position t of the sequential map; t is clamped to [0, 1], NaN gives kNanColor.
 *
 * Five sRGB anchors, (40, 20, 90) (30, 100, 150) (60, 165, 120) (190, 215, 80) (250, 240, 170),
 * interpolated linearly in CIELAB and placed at positions proportional to their lightness, so that
 * L* is linear in t (13.8 at t = 0 to 94.1 at t = 1, up to 8-bit rounding): equal value steps look
 * like equal steps, and the map reads correctly in grey scale too. Every colour is inside sRGB.
 */
Rgb8
sequentialColor(double t);

/** \brief CIELAB lightness L* (0..100, D65 white) of an sRGB colour; used to check maps. */
double
lightness(const Rgb8& c);

/** \brief A colour map together with the value range it spans.
 *
 * Values are mapped linearly: lower() -> t = 0, upper() -> t = 1; values outside the range
 * saturate at the end colours, NaN / Inf values get kNanColor. For a diverging map fitted with
 * fit(), the range is symmetric, [-m, m], so that 0 is always the neutral centre colour.
 */
class ColorMap
{
public:
  /** \brief Diverging map over [-1, 1]. */
  ColorMap() = default;

  /** \brief Set kind and range explicitly.
   * \param[in] kind colour map family
   * \param[in] lower value mapped to the first colour (finite)
   * \param[in] upper value mapped to the last colour (finite, > lower)
   * \return false (and PCL_ERROR, the map is unchanged) when the range is invalid
   */
  bool
  setRange(ColorMapKind kind, double lower, double upper);

  /** \brief Fit the range to a field.
   *
   * Diverging: [-m, m] with m the `percentile`-th percentile of |f| over the finite values.
   * Sequential: [lo, hi] with lo / hi the (100 - percentile)-th / percentile-th percentiles of f.
   * A degenerate range (m = 0, or lo = hi, e.g. a constant field) is widened so that the
   * constant value maps to the centre of the map: [-1, 1] for m = 0, [c - d, c + d] with
   * d = |c| / 2 (1 when c = 0) for a constant c.
   * \param[in] kind colour map family
   * \param[in] values the field, one value per point; non-finite values are ignored
   * \param[in] percentile in (50, 100]; 100 uses the full range, lower values clip outliers
   * \return false (and PCL_ERROR, the map is unchanged) when no value is finite or the percentile
   *         is out of range
   */
  bool
  fit(ColorMapKind kind, const std::vector<double>& values, double percentile = 100.0);

  /// Colour of a value (see the class description).
  Rgb8
  map(double value) const;

  /// Position of a value in the map, clamped to [0, 1]; NaN for a non-finite value.
  double
  normalized(double value) const;

  /// \brief n colours evenly spanning [lower, upper], for colour bars / lookup tables (n < 2 gives 2).
  std::vector<Rgb8>
  table(int n) const;

  ColorMapKind
  kind() const
  {
    return kind_;
  }
  double
  lower() const
  {
    return lower_;
  }
  double
  upper() const
  {
    return upper_;
  }

private:
  ColorMapKind kind_ = ColorMapKind::kDiverging;
  double lower_ = -1.0;
  double upper_ = 1.0;
};

/** \brief Suggest a map for a field: diverging when its finite values take both signs (a basis
 *  function, a Laplacian), sequential otherwise (area, radius, status, a one-signed field).
 *  Use -map / an explicit kind where the sign convention matters more than the data.
 * \param[in] values the field values (non-finite values are ignored)
 */
ColorMapKind
suggestColorMapKind(const std::vector<double>& values);

} // namespace pcl_pbmh
