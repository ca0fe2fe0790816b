/*
 * Tests of pcl_pbmh/colormap.h: end colours, lightness properties of both maps, NaN handling,
 * range fitting (symmetric for diverging maps) and failure behaviour.
 */
#include <pcl_pbmh/colormap.h>

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <vector>

namespace {

using pcl_pbmh::ColorMap;
using pcl_pbmh::ColorMapKind;
using pcl_pbmh::Rgb8;

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

int
maxChannelDistance(const Rgb8& a, const Rgb8& b)
{
  return std::max({std::abs(a.r - b.r), std::abs(a.g - b.g), std::abs(a.b - b.b)});
}

TEST(DivergingColor, EndsAndNeutralCentre)
{
  EXPECT_EQ(pcl_pbmh::divergingColor(0.0), (Rgb8{59, 76, 192}));
  EXPECT_EQ(pcl_pbmh::divergingColor(1.0), (Rgb8{180, 4, 38}));
  const Rgb8 mid = pcl_pbmh::divergingColor(0.5);
  // Neutral: CIELAB L* = 88, a* = b* = 0 is sRGB grey 221.
  EXPECT_LE(maxChannelDistance(mid, Rgb8{221, 221, 221}), 1);
  EXPECT_NEAR(pcl_pbmh::lightness(mid), 88.0, 0.5);
}

TEST(DivergingColor, ClampsAndNaN)
{
  EXPECT_EQ(pcl_pbmh::divergingColor(-3.0), pcl_pbmh::divergingColor(0.0));
  EXPECT_EQ(pcl_pbmh::divergingColor(7.0), pcl_pbmh::divergingColor(1.0));
  EXPECT_EQ(pcl_pbmh::divergingColor(kNaN), pcl_pbmh::kNanColor);
}

TEST(DivergingColor, LightnessSymmetricAndPeakedAtCentre)
{
  double previous = -1.0;
  for (int i = 0; i <= 100; ++i) {
    const double t = i / 200.0; // [0, 0.5]
    const double l = pcl_pbmh::lightness(pcl_pbmh::divergingColor(t));
    const double mirrored = pcl_pbmh::lightness(pcl_pbmh::divergingColor(1.0 - t));
    EXPECT_NEAR(l, mirrored, 0.5) << "t = " << t;
    // Lightness rises towards the centre (8-bit rounding allows a tiny dip).
    EXPECT_GT(l, previous - 0.3) << "t = " << t;
    previous = l;
  }
  EXPECT_GT(pcl_pbmh::lightness(pcl_pbmh::divergingColor(0.5)),
            pcl_pbmh::lightness(pcl_pbmh::divergingColor(0.0)) + 40.0);
}

TEST(DivergingColor, CoolBelowCentreWarmAbove)
{
  for (int i = 0; i < 10; ++i) {
    const double t = i / 25.0; // [0, 0.36]
    const Rgb8 cool = pcl_pbmh::divergingColor(t);
    const Rgb8 warm = pcl_pbmh::divergingColor(1.0 - t);
    EXPECT_GT(cool.b, cool.r + 20) << "t = " << t;
    EXPECT_GT(warm.r, warm.b + 20) << "t = " << t;
  }
}

TEST(SequentialColor, LightnessLinearAndStrictlyIncreasing)
{
  const double l0 = pcl_pbmh::lightness(pcl_pbmh::sequentialColor(0.0));
  const double l1 = pcl_pbmh::lightness(pcl_pbmh::sequentialColor(1.0));
  EXPECT_NEAR(l0, 13.8, 0.1);
  EXPECT_NEAR(l1, 94.1, 0.1);
  double previous = -1.0;
  for (int i = 0; i <= 50; ++i) {
    const double t = i / 50.0;
    const double l = pcl_pbmh::lightness(pcl_pbmh::sequentialColor(t));
    EXPECT_NEAR(l, l0 + t * (l1 - l0), 0.5) << "t = " << t;
    EXPECT_GT(l, previous) << "t = " << t;
    previous = l;
  }
}

TEST(SequentialColor, EndsClampNaNAndNoColourLooksLikeNaN)
{
  EXPECT_EQ(pcl_pbmh::sequentialColor(0.0), (Rgb8{40, 20, 90}));
  EXPECT_EQ(pcl_pbmh::sequentialColor(1.0), (Rgb8{250, 240, 170}));
  EXPECT_EQ(pcl_pbmh::sequentialColor(-1.0), pcl_pbmh::sequentialColor(0.0));
  EXPECT_EQ(pcl_pbmh::sequentialColor(2.0), pcl_pbmh::sequentialColor(1.0));
  EXPECT_EQ(pcl_pbmh::sequentialColor(kNaN), pcl_pbmh::kNanColor);
  for (int i = 0; i <= 200; ++i) {
    EXPECT_GT(maxChannelDistance(pcl_pbmh::sequentialColor(i / 200.0), pcl_pbmh::kNanColor), 12);
    EXPECT_GT(maxChannelDistance(pcl_pbmh::divergingColor(i / 200.0), pcl_pbmh::kNanColor), 12);
  }
}

TEST(ColorMap, DefaultIsDivergingUnitRange)
{
  const ColorMap map;
  EXPECT_EQ(map.kind(), ColorMapKind::kDiverging);
  EXPECT_EQ(map.lower(), -1.0);
  EXPECT_EQ(map.upper(), 1.0);
  EXPECT_EQ(map.map(0.0), pcl_pbmh::divergingColor(0.5));
  EXPECT_EQ(map.map(-1.0), pcl_pbmh::divergingColor(0.0));
  EXPECT_EQ(map.map(5.0), pcl_pbmh::divergingColor(1.0));
  EXPECT_EQ(map.map(kNaN), pcl_pbmh::kNanColor);
  EXPECT_EQ(map.map(std::numeric_limits<double>::infinity()), pcl_pbmh::kNanColor);
  EXPECT_TRUE(std::isnan(map.normalized(kNaN)));
}

TEST(ColorMap, DivergingFitIsSymmetricAroundZero)
{
  ColorMap map;
  const std::vector<double> values{-3.0, 1.0, 2.0, kNaN};
  ASSERT_TRUE(map.fit(ColorMapKind::kDiverging, values));
  EXPECT_EQ(map.lower(), -3.0);
  EXPECT_EQ(map.upper(), 3.0);
  EXPECT_DOUBLE_EQ(map.normalized(0.0), 0.5);
  // Mirror values get mirror positions: the sign of a harmonic is shown, not its offset.
  EXPECT_DOUBLE_EQ(map.normalized(2.0), 1.0 - map.normalized(-2.0));
  EXPECT_EQ(map.map(-3.0), pcl_pbmh::divergingColor(0.0));
}

TEST(ColorMap, DivergingFitPercentileClipsOutliers)
{
  std::vector<double> values;
  for (int i = 1; i <= 101; ++i)
    values.push_back(i % 2 ? i : -i); // |v| = 1..101
  ColorMap map;
  ASSERT_TRUE(map.fit(ColorMapKind::kDiverging, values, 90.0));
  EXPECT_DOUBLE_EQ(map.upper(), 91.0); // 90 % of the way through |v| = 1..101
  EXPECT_DOUBLE_EQ(map.lower(), -91.0);
  EXPECT_EQ(map.map(101.0), pcl_pbmh::divergingColor(1.0)); // saturates
}

TEST(ColorMap, SequentialFitSpansTheData)
{
  ColorMap map;
  ASSERT_TRUE(map.fit(ColorMapKind::kSequential, {2.0, 5.0, kNaN, 3.0}));
  EXPECT_EQ(map.kind(), ColorMapKind::kSequential);
  EXPECT_EQ(map.lower(), 2.0);
  EXPECT_EQ(map.upper(), 5.0);
  EXPECT_EQ(map.map(2.0), pcl_pbmh::sequentialColor(0.0));
  EXPECT_EQ(map.map(5.0), pcl_pbmh::sequentialColor(1.0));
}

TEST(ColorMap, ConstantFieldsMapToTheCentre)
{
  ColorMap map;
  ASSERT_TRUE(map.fit(ColorMapKind::kSequential, {4.0, 4.0, 4.0}));
  EXPECT_EQ(map.lower(), 2.0);
  EXPECT_EQ(map.upper(), 6.0);
  EXPECT_DOUBLE_EQ(map.normalized(4.0), 0.5);
  ASSERT_TRUE(map.fit(ColorMapKind::kSequential, {0.0, 0.0}));
  EXPECT_DOUBLE_EQ(map.normalized(0.0), 0.5);
  ASSERT_TRUE(map.fit(ColorMapKind::kDiverging, {0.0, 0.0}));
  EXPECT_EQ(map.lower(), -1.0);
  EXPECT_EQ(map.upper(), 1.0);
}

TEST(ColorMap, InvalidInputIsRejectedAndLeavesTheMapUnchanged)
{
  ColorMap map;
  ASSERT_TRUE(map.setRange(ColorMapKind::kSequential, 1.0, 2.0));
  EXPECT_FALSE(map.fit(ColorMapKind::kDiverging, {kNaN, kNaN}));
  EXPECT_FALSE(map.fit(ColorMapKind::kDiverging, {}));
  EXPECT_FALSE(map.fit(ColorMapKind::kDiverging, {1.0}, 50.0));
  EXPECT_FALSE(map.fit(ColorMapKind::kDiverging, {1.0}, 100.5));
  EXPECT_FALSE(map.setRange(ColorMapKind::kDiverging, 2.0, 2.0));
  EXPECT_FALSE(map.setRange(ColorMapKind::kDiverging, 3.0, 2.0));
  EXPECT_FALSE(map.setRange(ColorMapKind::kDiverging, kNaN, 2.0));
  EXPECT_FALSE(map.setRange(ColorMapKind::kDiverging, 0.0, std::numeric_limits<double>::infinity()));
  EXPECT_EQ(map.kind(), ColorMapKind::kSequential);
  EXPECT_EQ(map.lower(), 1.0);
  EXPECT_EQ(map.upper(), 2.0);
}

TEST(ColorMap, TableSpansTheMap)
{
  ColorMap map;
  const std::vector<Rgb8> table = map.table(5);
  ASSERT_EQ(table.size(), 5u);
  EXPECT_EQ(table.front(), pcl_pbmh::divergingColor(0.0));
  EXPECT_EQ(table[2], pcl_pbmh::divergingColor(0.5));
  EXPECT_EQ(table.back(), pcl_pbmh::divergingColor(1.0));
  EXPECT_EQ(map.table(0).size(), 2u);
}

TEST(ColorMap, SuggestedKindFollowsTheSign)
{
  EXPECT_EQ(pcl_pbmh::suggestColorMapKind({-1.0, 2.0}), ColorMapKind::kDiverging);
  EXPECT_EQ(pcl_pbmh::suggestColorMapKind({0.0, 2.0, kNaN}), ColorMapKind::kSequential);
  EXPECT_EQ(pcl_pbmh::suggestColorMapKind({-1.0, 0.0}), ColorMapKind::kSequential);
  EXPECT_EQ(pcl_pbmh::suggestColorMapKind({}), ColorMapKind::kSequential);
}

TEST(ColorMapKind, NamesRoundTrip)
{
  for (ColorMapKind k : {ColorMapKind::kDiverging, ColorMapKind::kSequential}) {
    ColorMapKind parsed = k == ColorMapKind::kDiverging ? ColorMapKind::kSequential : ColorMapKind::kDiverging;
    ASSERT_TRUE(pcl_pbmh::parseColorMapKind(pcl_pbmh::colorMapKindName(k), parsed));
    EXPECT_EQ(parsed, k);
  }
  ColorMapKind k = ColorMapKind::kDiverging;
  EXPECT_FALSE(pcl_pbmh::parseColorMapKind("rainbow", k));
  EXPECT_EQ(k, ColorMapKind::kDiverging);
}

} // namespace
