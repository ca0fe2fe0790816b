/*
 * pcl_pbmh: exact 2D Voronoi cell by half-plane clipping (see tangent_voronoi_cell.h).
 */
#include <pcl_pbmh/tangent_voronoi_cell.h>

#include <algorithm>
#include <cmath>

namespace pcl_pbmh {

namespace {

// Relative clipping tolerance (times the box half width). A vertex closer than this to a new line
// is considered on it: this keeps exact-lattice cells free of sliver edges of zero length.
constexpr double kRelativeTolerance = 1e-12;

// Intersection of lines a and b; returns false when they are (numerically) parallel.
inline bool
intersect(const TangentVoronoiCell::Line& a, const TangentVoronoiCell::Line& b, double& x, double& y)
{
  const double det = a.nx * b.ny - a.ny * b.nx;
  if (!(std::abs(det) > 1e-15))
    return false;
  x = (a.c * b.ny - b.c * a.ny) / det;
  y = (a.nx * b.c - b.nx * a.c) / det;
  return std::isfinite(x) && std::isfinite(y);
}

// Signed area of (triangle origin, a, b) intersected with the disc of radius r about the origin.
double
triangleDiscArea(double ax, double ay, double bx, double by, double r)
{
  const double r2 = r * r;
  // Split segment a->b at its intersections with the circle, then each piece is either fully
  // inside (triangle) or fully outside (circular sector).
  const double dx = bx - ax, dy = by - ay;
  const double A = dx * dx + dy * dy;
  double ts[4];
  int nt = 0;
  ts[nt++] = 0.0;
  if (A > 0.0) {
    const double B = ax * dx + ay * dy;
    const double C = ax * ax + ay * ay - r2;
    const double disc = B * B - A * C;
    if (disc > 0.0) {
      const double sq = std::sqrt(disc);
      const double t1 = (-B - sq) / A, t2 = (-B + sq) / A;
      if (t1 > 0.0 && t1 < 1.0)
        ts[nt++] = t1;
      if (t2 > 0.0 && t2 < 1.0)
        ts[nt++] = t2;
    }
  }
  ts[nt++] = 1.0;
  double sum = 0.0;
  for (int k = 0; k + 1 < nt; ++k) {
    const double px = ax + ts[k] * dx, py = ay + ts[k] * dy;
    const double qx = ax + ts[k + 1] * dx, qy = ay + ts[k + 1] * dy;
    const double mx = 0.5 * (px + qx), my = 0.5 * (py + qy);
    const double cross = px * qy - py * qx;
    if (mx * mx + my * my <= r2)
      sum += 0.5 * cross;
    else
      sum += 0.5 * r2 * std::atan2(cross, px * qx + py * qy);
  }
  return sum;
}

inline bool
isBox(const TangentVoronoiCell::Line& l)
{
  return l.id < 0 && l.id >= TangentVoronoiCell::kBoxBottom;
}

} // namespace

void
TangentVoronoiCell::reset(double half_width)
{
  const double b = half_width;
  lines_.clear();
  lines_.push_back({1.0, 0.0, b, kBoxRight});
  lines_.push_back({0.0, 1.0, b, kBoxTop});
  lines_.push_back({-1.0, 0.0, b, kBoxLeft});
  lines_.push_back({0.0, -1.0, b, kBoxBottom});
  vx_.assign({b, -b, -b, b});
  vy_.assign({b, b, -b, -b});
  tol_ = kRelativeTolerance * b;
  max_r2_ = 2.0 * b * b;
}

bool
TangentVoronoiCell::clipBisector(double qx, double qy, int id)
{
  const double q2 = qx * qx + qy * qy;
  // Quick rejection: the bisector is at distance |q|/2 from the site; it cannot reach a cell whose
  // farthest vertex is nearer than that.
  if (0.25 * q2 >= max_r2_)
    return false;
  return clipHalfPlane(qx, qy, 0.5 * q2, id);
}

bool
TangentVoronoiCell::clipHalfPlane(double nx, double ny, double c, int id)
{
  const std::size_t n = lines_.size();
  if (n == 0)
    return false;
  const double len = std::sqrt(nx * nx + ny * ny);
  if (!(len > 0.0) || !std::isfinite(len) || !std::isfinite(c))
    return false;
  const Line h{nx / len, ny / len, c / len, id};

  side_.resize(n);
  std::size_t n_out = 0;
  for (std::size_t i = 0; i < n; ++i) {
    side_[i] = h.nx * vx_[i] + h.ny * vy_[i] - h.c;
    if (side_[i] > tol_)
      ++n_out;
  }
  if (n_out == 0)
    return false;
  if (n_out == n) {
    lines_.clear();
    vx_.clear();
    vy_.clear();
    max_r2_ = 0.0;
    return true;
  }
  // The outside vertices form one cyclic run i0..i1 (the cell is convex).
  std::size_t i0 = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const std::size_t prev = (i + n - 1) % n;
    if (side_[i] > tol_ && !(side_[prev] > tol_)) {
      i0 = i;
      break;
    }
  }
  const std::size_t i1 = (i0 + n_out - 1) % n;
  const std::size_t before = (i0 + n - 1) % n; // last inside vertex before the run
  const std::size_t after = (i1 + 1) % n;      // first inside vertex after the run

  // New vertex on line i0 (edge from v[before] to v[i0]) and on line after (edge v[i1] -> v[after]).
  double ax, ay, bx, by;
  if (!intersect(lines_[i0], h, ax, ay)) {
    const double t = side_[before] / (side_[before] - side_[i0]);
    ax = vx_[before] + t * (vx_[i0] - vx_[before]);
    ay = vy_[before] + t * (vy_[i0] - vy_[before]);
  }
  if (!intersect(h, lines_[after], bx, by)) {
    const double t = side_[i1] / (side_[i1] - side_[after]);
    bx = vx_[i1] + t * (vx_[after] - vx_[i1]);
    by = vy_[i1] + t * (vy_[after] - vy_[i1]);
  }

  // New cycle: lines after .. i0 (kept, with their inside vertices), then h.
  new_lines_.clear();
  new_vx_.clear();
  new_vy_.clear();
  const std::size_t n_keep = n - n_out + 1; // lines after..i0 inclusive
  for (std::size_t k = 0; k < n_keep; ++k) {
    const std::size_t i = (after + k) % n;
    new_lines_.push_back(lines_[i]);
    if (k + 1 < n_keep) {
      new_vx_.push_back(vx_[i]);
      new_vy_.push_back(vy_[i]);
    }
  }
  new_vx_.push_back(ax);
  new_vy_.push_back(ay);
  new_lines_.push_back(h);
  new_vx_.push_back(bx);
  new_vy_.push_back(by);
  lines_.swap(new_lines_);
  vx_.swap(new_vx_);
  vy_.swap(new_vy_);
  updateMaxRadius();
  return true;
}

void
TangentVoronoiCell::updateMaxRadius()
{
  double m = 0.0;
  for (std::size_t i = 0; i < vx_.size(); ++i)
    m = std::max(m, vx_[i] * vx_[i] + vy_[i] * vy_[i]);
  max_r2_ = m;
}

double
TangentVoronoiCell::area() const
{
  const std::size_t n = vx_.size();
  if (n < 3)
    return 0.0;
  double s = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    const std::size_t j = (i + 1 == n) ? 0 : i + 1;
    s += vx_[i] * vy_[j] - vx_[j] * vy_[i];
  }
  return 0.5 * s;
}

bool
TangentVoronoiCell::isOpen() const
{
  for (const Line& l : lines_)
    if (isBox(l))
      return true;
  return false;
}

double
TangentVoronoiCell::areaInDisc(double r) const
{
  const std::size_t n = vx_.size();
  if (n < 3 || !(r > 0.0))
    return 0.0;
  double s = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    const std::size_t j = (i + 1 == n) ? 0 : i + 1;
    s += triangleDiscArea(vx_[i], vy_[i], vx_[j], vy_[j], r);
  }
  return s;
}

bool
TangentVoronoiCell::closeAtSite()
{
  const std::size_t n = lines_.size();
  if (n == 0)
    return false;
  // Outward directions of the unbounded edges, collected before any clipping changes the cycle.
  double dirs[8][2];
  int nd = 0;
  for (std::size_t i = 0; i < n && nd < 8; ++i) {
    const Line& l = lines_[i];
    if (isBox(l))
      continue;
    const Line& next = lines_[(i + 1) % n];
    const Line& prev = lines_[(i + n - 1) % n];
    // Edge i runs from vertex i-1 to vertex i in direction (-ny, nx) (counter-clockwise).
    if (isBox(next) && nd < 8) {
      dirs[nd][0] = -l.ny;
      dirs[nd][1] = l.nx;
      ++nd;
    }
    if (isBox(prev) && nd < 8) {
      dirs[nd][0] = l.ny;
      dirs[nd][1] = -l.nx;
      ++nd;
    }
  }
  for (int k = 0; k < nd; ++k)
    clipHalfPlane(dirs[k][0], dirs[k][1], 0.0, -5 - k);
  // The closing lines have ids <= -5: they are not box lines, but the cell is bounded only if no
  // box line survived.
  if (isOpen())
    return false;
  return area() > 0.0;
}

} // namespace pcl_pbmh
