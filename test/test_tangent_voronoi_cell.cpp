/*
 * Tests of the 2D half-plane clipping cell (exact small configurations).
 */
#include <pcl_pbmh/tangent_voronoi_cell.h>

#include <gtest/gtest.h>

#include <cmath>

using pcl_pbmh::TangentVoronoiCell;

TEST(TangentVoronoiCell, BoxIsOpenWithBoxArea)
{
  TangentVoronoiCell c;
  c.reset(2.0);
  EXPECT_TRUE(c.isOpen());
  EXPECT_EQ(c.size(), 4u);
  EXPECT_DOUBLE_EQ(c.area(), 16.0);
  EXPECT_DOUBLE_EQ(c.maxVertexDistanceSquared(), 8.0);
}

TEST(TangentVoronoiCell, FourNeighboursGiveTheSquare)
{
  TangentVoronoiCell c;
  c.reset(10.0);
  c.clipBisector(1.0, 0.0, 0);
  c.clipBisector(0.0, 1.0, 1);
  EXPECT_TRUE(c.isOpen());
  c.clipBisector(-1.0, 0.0, 2);
  c.clipBisector(0.0, -1.0, 3);
  EXPECT_FALSE(c.isOpen());
  EXPECT_EQ(c.size(), 4u);
  EXPECT_NEAR(c.area(), 1.0, 1e-15);
  EXPECT_NEAR(c.maxVertexDistanceSquared(), 0.5, 1e-15);
  // Diagonal neighbours pass exactly through the corners: no change, no sliver edges.
  EXPECT_FALSE(c.clipBisector(1.0, 1.0, 4));
  EXPECT_FALSE(c.clipBisector(-1.0, 1.0, 5));
  EXPECT_EQ(c.size(), 4u);
  // A far site is rejected without touching the cell.
  EXPECT_FALSE(c.clipBisector(5.0, 0.3, 6));
}

TEST(TangentVoronoiCell, HexagonFromSixNeighboursInAnyOrder)
{
  const double h = 0.7;
  const int orders[2][6] = {{0, 1, 2, 3, 4, 5}, {3, 0, 5, 1, 4, 2}};
  for (const auto& order : orders) {
    TangentVoronoiCell c;
    c.reset(100.0); // huge box: vertices from line intersections keep full precision
    for (int k : order) {
      const double a = k * M_PI / 3.0 + 0.1;
      c.clipBisector(h * std::cos(a), h * std::sin(a), k);
    }
    EXPECT_FALSE(c.isOpen());
    EXPECT_EQ(c.size(), 6u);
    EXPECT_NEAR(c.area() / (std::sqrt(3.0) / 2.0 * h * h), 1.0, 1e-13);
    EXPECT_NEAR(c.maxVertexDistanceSquared(), h * h / 3.0, 1e-14);
  }
}

TEST(TangentVoronoiCell, AreaInDisc)
{
  TangentVoronoiCell c;
  c.reset(3.0);
  EXPECT_NEAR(c.areaInDisc(1.0), M_PI, 1e-12);           // disc inside the box
  EXPECT_NEAR(c.areaInDisc(10.0), 36.0, 1e-12);          // box inside the disc
  c.clipBisector(1.0, 0.0, 0);                            // half-plane x <= 0.5
  // Disc of radius 1 cut by the line x = 0.5: pi - segment area.
  const double seg = std::acos(0.5) - 0.5 * std::sqrt(0.75);
  EXPECT_NEAR(c.areaInDisc(1.0), M_PI - seg, 1e-12);
}

TEST(TangentVoronoiCell, CloseAtSiteOnStraightBoundaryAndCorner)
{
  // Boundary point of a unit square lattice: neighbours left, right, below.
  TangentVoronoiCell c;
  c.reset(10.0);
  c.clipBisector(1.0, 0.0, 0);
  c.clipBisector(-1.0, 0.0, 1);
  c.clipBisector(0.0, -1.0, 2);
  c.clipBisector(1.0, -1.0, 3);
  c.clipBisector(-1.0, -1.0, 4);
  ASSERT_TRUE(c.isOpen());
  ASSERT_TRUE(c.closeAtSite());
  EXPECT_FALSE(c.isOpen());
  EXPECT_NEAR(c.area(), 0.5, 1e-14);

  // Corner point: neighbours right, above, diagonal.
  TangentVoronoiCell d;
  d.reset(10.0);
  d.clipBisector(1.0, 0.0, 0);
  d.clipBisector(0.0, 1.0, 1);
  d.clipBisector(1.0, 1.0, 2);
  ASSERT_TRUE(d.closeAtSite());
  EXPECT_NEAR(d.area(), 0.25, 1e-14);
}

TEST(TangentVoronoiCell, CloseAtSiteFailsForAStrip)
{
  // Collinear sites: the cell is a strip with opposite open directions.
  TangentVoronoiCell c;
  c.reset(10.0);
  c.clipBisector(1.0, 0.0, 0);
  c.clipBisector(-1.0, 0.0, 1);
  ASSERT_TRUE(c.isOpen());
  EXPECT_FALSE(c.closeAtSite());
}

TEST(TangentVoronoiCell, ClipEverythingAwayGivesEmptyCell)
{
  TangentVoronoiCell c;
  c.reset(1.0);
  EXPECT_TRUE(c.clipHalfPlane(1.0, 0.0, -5.0, 0));
  EXPECT_EQ(c.size(), 0u);
  EXPECT_EQ(c.area(), 0.0);
  EXPECT_EQ(c.areaInDisc(1.0), 0.0);
}
