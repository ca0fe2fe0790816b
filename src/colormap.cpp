/*
 * pcl_pbmh: colour maps (see include/pcl_pbmh/colormap.h).
 *
 * Colour arithmetic is done in CIELAB (D65 white) because interpolating gamma-encoded sRGB
 * gives uneven lightness steps and muddy midpoints; the diverging map follows Moreland,
 * "Diverging Color Maps for Scientific Visualization" (ISVC 2009), which interpolates in the
 * polar "Msh" form of CIELAB and passes through a neutral white point between the two hues.
 */
#include <pcl_pbmh/colormap.h>

#include <pcl/console/print.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

namespace pcl_pbmh {
namespace {

constexpr double kPi = 3.14159265358979323846;

struct Lab
{
  double l, a, b;
};

double
srgbToLinear(double c)
{
  return c <= 0.04045 ? c / 12.92 : std::pow((c + 0.055) / 1.055, 2.4);
}

double
linearToSrgb(double c)
{
  return c <= 0.0031308 ? 12.92 * c : 1.055 * std::pow(c, 1.0 / 2.4) - 0.055;
}

// D65 reference white in XYZ.
constexpr double kWhiteX = 0.95047;
constexpr double kWhiteY = 1.0;
constexpr double kWhiteZ = 1.08883;
constexpr double kDelta = 6.0 / 29.0;

double
labF(double t)
{
  return t > kDelta * kDelta * kDelta ? std::cbrt(t) : t / (3.0 * kDelta * kDelta) + 4.0 / 29.0;
}

double
labFInverse(double f)
{
  return f > kDelta ? f * f * f : 3.0 * kDelta * kDelta * (f - 4.0 / 29.0);
}

Lab
toLab(const Rgb8& c)
{
  const double r = srgbToLinear(c.r / 255.0);
  const double g = srgbToLinear(c.g / 255.0);
  const double b = srgbToLinear(c.b / 255.0);
  const double x = 0.4124564 * r + 0.3575761 * g + 0.1804375 * b;
  const double y = 0.2126729 * r + 0.7151522 * g + 0.0721750 * b;
  const double z = 0.0193339 * r + 0.1191920 * g + 0.9503041 * b;
  const double fx = labF(x / kWhiteX), fy = labF(y / kWhiteY), fz = labF(z / kWhiteZ);
  return {116.0 * fy - 16.0, 500.0 * (fx - fy), 200.0 * (fy - fz)};
}

std::uint8_t
toByte(double linear)
{
  // Colours slightly outside sRGB (rounding in the colour arithmetic) are clamped.
  const double v = linearToSrgb(std::clamp(linear, 0.0, 1.0));
  return static_cast<std::uint8_t>(std::lround(std::clamp(v, 0.0, 1.0) * 255.0));
}

Rgb8
toRgb(const Lab& lab)
{
  const double fy = (lab.l + 16.0) / 116.0;
  const double fx = fy + lab.a / 500.0;
  const double fz = fy - lab.b / 200.0;
  const double x = kWhiteX * labFInverse(fx);
  const double y = kWhiteY * labFInverse(fy);
  const double z = kWhiteZ * labFInverse(fz);
  const double r = 3.2404542 * x - 1.5371385 * y - 0.4985314 * z;
  const double g = -0.9692660 * x + 1.8760108 * y + 0.0415560 * z;
  const double b = 0.0556434 * x - 0.2040259 * y + 1.0572252 * z;
  return {toByte(r), toByte(g), toByte(b)};
}

// Msh: M = |Lab|, s = angle from the lightness axis (saturation), h = hue angle.
struct Msh
{
  double m, s, h;
};

Msh
toMsh(const Lab& lab)
{
  const double m = std::sqrt(lab.l * lab.l + lab.a * lab.a + lab.b * lab.b);
  return {m, m > 0.0 ? std::acos(lab.l / m) : 0.0, std::atan2(lab.b, lab.a)};
}

Lab
toLab(const Msh& msh)
{
  return {msh.m * std::cos(msh.s),
          msh.m * std::sin(msh.s) * std::cos(msh.h),
          msh.m * std::sin(msh.s) * std::sin(msh.h)};
}

// Hue for an unsaturated end point, so that the hue does not visibly jump when a saturated
// colour fades into white (Moreland, section 5).
double
adjustHue(const Msh& saturated, double unsaturated_m)
{
  if (saturated.m >= unsaturated_m)
    return saturated.h;
  const double spin = saturated.s *
                      std::sqrt(unsaturated_m * unsaturated_m - saturated.m * saturated.m) /
                      (saturated.m * std::sin(saturated.s));
  return saturated.h > -kPi / 3.0 ? saturated.h + spin : saturated.h - spin;
}

Msh
interpolateMsh(Msh a, Msh b, double t)
{
  constexpr double kUnsaturated = 0.05;
  if (a.s > kUnsaturated && b.s > kUnsaturated && std::abs(a.h - b.h) > kPi / 3.0) {
    // Distant hues: go through a neutral white of magnitude max(M1, M2, 88).
    const double mid = std::max({a.m, b.m, 88.0});
    if (t < 0.5) {
      b = {mid, 0.0, 0.0};
      t = 2.0 * t;
    }
    else {
      a = {mid, 0.0, 0.0};
      t = 2.0 * t - 1.0;
    }
  }
  if (a.s < kUnsaturated && b.s > kUnsaturated)
    a.h = adjustHue(b, a.m);
  else if (b.s < kUnsaturated && a.s > kUnsaturated)
    b.h = adjustHue(a, b.m);
  return {(1.0 - t) * a.m + t * b.m, (1.0 - t) * a.s + t * b.s, (1.0 - t) * a.h + t * b.h};
}

constexpr Rgb8 kCoolEnd{59, 76, 192};
constexpr Rgb8 kWarmEnd{180, 4, 38};

struct DivergingEnds
{
  Msh cool, warm;
};

const DivergingEnds&
divergingEnds()
{
  static const DivergingEnds ends{toMsh(toLab(kCoolEnd)), toMsh(toLab(kWarmEnd))};
  return ends;
}

constexpr std::array<Rgb8, 5> kSequentialAnchors{
    {{40, 20, 90}, {30, 100, 150}, {60, 165, 120}, {190, 215, 80}, {250, 240, 170}}};

struct SequentialTable
{
  std::array<Lab, kSequentialAnchors.size()> lab;
  std::array<double, kSequentialAnchors.size()> position; // t of each anchor
};

const SequentialTable&
sequentialTable()
{
  static const SequentialTable table = [] {
    SequentialTable out;
    for (std::size_t i = 0; i < kSequentialAnchors.size(); ++i)
      out.lab[i] = toLab(kSequentialAnchors[i]);
    // Anchors at positions proportional to lightness: L* becomes linear in t.
    const double l0 = out.lab.front().l, l1 = out.lab.back().l;
    for (std::size_t i = 0; i < kSequentialAnchors.size(); ++i)
      out.position[i] = (out.lab[i].l - l0) / (l1 - l0);
    return out;
  }();
  return table;
}

// Value at a fraction q in [0, 1] of the sorted values (linear interpolation between ranks).
double
quantile(std::vector<double>& sorted, double q)
{
  const double pos = q * static_cast<double>(sorted.size() - 1);
  const std::size_t lo = static_cast<std::size_t>(std::floor(pos));
  const std::size_t hi = std::min(lo + 1, sorted.size() - 1);
  const double w = pos - static_cast<double>(lo);
  return (1.0 - w) * sorted[lo] + w * sorted[hi];
}

} // namespace

const char*
colorMapKindName(ColorMapKind kind)
{
  switch (kind) {
  case ColorMapKind::kDiverging: return "diverging";
  case ColorMapKind::kSequential: return "sequential";
  }
  return "unknown";
}

bool
parseColorMapKind(const std::string& name, ColorMapKind& kind)
{
  if (name == "diverging") {
    kind = ColorMapKind::kDiverging;
    return true;
  }
  if (name == "sequential") {
    kind = ColorMapKind::kSequential;
    return true;
  }
  return false;
}

Rgb8
divergingColor(double t)
{
  if (std::isnan(t))
    return kNanColor;
  t = std::clamp(t, 0.0, 1.0);
  // The ends are returned exactly (no round trip through Lab) so that pictures contain them.
  if (t == 0.0)
    return kCoolEnd;
  if (t == 1.0)
    return kWarmEnd;
  const DivergingEnds& ends = divergingEnds();
  return toRgb(toLab(interpolateMsh(ends.cool, ends.warm, t)));
}

Rgb8
sequentialColor(double t)
{
  if (std::isnan(t))
    return kNanColor;
  t = std::clamp(t, 0.0, 1.0);
  if (t == 0.0)
    return kSequentialAnchors.front();
  if (t == 1.0)
    return kSequentialAnchors.back();
  const SequentialTable& table = sequentialTable();
  std::size_t i = 0;
  while (i + 2 < table.position.size() && t > table.position[i + 1])
    ++i;
  const double u = (t - table.position[i]) / (table.position[i + 1] - table.position[i]);
  const Lab& a = table.lab[i];
  const Lab& b = table.lab[i + 1];
  return toRgb(Lab{(1.0 - u) * a.l + u * b.l, (1.0 - u) * a.a + u * b.a, (1.0 - u) * a.b + u * b.b});
}

double
lightness(const Rgb8& c)
{
  return toLab(c).l;
}

bool
ColorMap::setRange(ColorMapKind kind, double lower, double upper)
{
  if (!std::isfinite(lower) || !std::isfinite(upper) || !(lower < upper)) {
    PCL_ERROR("[pcl_pbmh::ColorMap::setRange] invalid range [%g, %g]: need finite lower < upper\n",
              lower,
              upper);
    return false;
  }
  kind_ = kind;
  lower_ = lower;
  upper_ = upper;
  return true;
}

bool
ColorMap::fit(ColorMapKind kind, const std::vector<double>& values, double percentile)
{
  if (!(percentile > 50.0 && percentile <= 100.0)) {
    PCL_ERROR("[pcl_pbmh::ColorMap::fit] percentile %g is outside (50, 100]\n", percentile);
    return false;
  }
  std::vector<double> finite;
  finite.reserve(values.size());
  for (const double v : values)
    if (std::isfinite(v))
      finite.push_back(kind == ColorMapKind::kDiverging ? std::abs(v) : v);
  if (finite.empty()) {
    PCL_ERROR("[pcl_pbmh::ColorMap::fit] no finite value among %zu\n", values.size());
    return false;
  }
  std::sort(finite.begin(), finite.end());
  const double q = percentile / 100.0;
  if (kind == ColorMapKind::kDiverging) {
    const double m = quantile(finite, q);
    // m == 0: an all-zero field is shown as the neutral centre.
    return setRange(kind, m > 0.0 ? -m : -1.0, m > 0.0 ? m : 1.0);
  }
  double lo = quantile(finite, 1.0 - q);
  double hi = quantile(finite, q);
  if (!(lo < hi)) {
    const double c = 0.5 * (lo + hi);
    const double d = c != 0.0 ? 0.5 * std::abs(c) : 1.0;
    lo = c - d;
    hi = c + d;
  }
  return setRange(kind, lo, hi);
}

double
ColorMap::normalized(double value) const
{
  if (!std::isfinite(value))
    return std::numeric_limits<double>::quiet_NaN();
  return std::clamp((value - lower_) / (upper_ - lower_), 0.0, 1.0);
}

Rgb8
ColorMap::map(double value) const
{
  const double t = normalized(value);
  return kind_ == ColorMapKind::kDiverging ? divergingColor(t) : sequentialColor(t);
}

std::vector<Rgb8>
ColorMap::table(int n) const
{
  std::vector<Rgb8> out;
  if (n < 2)
    n = 2;
  out.reserve(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) {
    const double t = static_cast<double>(i) / (n - 1);
    out.push_back(kind_ == ColorMapKind::kDiverging ? divergingColor(t) : sequentialColor(t));
  }
  return out;
}

ColorMapKind
suggestColorMapKind(const std::vector<double>& values)
{
  bool negative = false, positive = false;
  for (const double v : values) {
    if (!std::isfinite(v))
      continue;
    negative = negative || v < 0.0;
    positive = positive || v > 0.0;
  }
  return negative && positive ? ColorMapKind::kDiverging : ColorMapKind::kSequential;
}

} // namespace pcl_pbmh
