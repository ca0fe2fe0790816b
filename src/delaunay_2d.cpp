/*
 * pcl_pbmh: incremental Delaunay triangulation with ghost triangles and exact integer predicates.
 */
#include <pcl_pbmh/delaunay_2d.h>

#include <pcl/console/print.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

namespace pcl_pbmh {

namespace {

using i64 = std::int64_t;
using i128 = __int128;

/// Half-width of the snapping grid: |coordinate| <= 2^28 + 1 after snapping. With that bound
/// orient2d needs < 2^60 (int64) and incircle < 2^121 (int128): both exact.
constexpr double kGridHalf = 268435456.0; // 2^28

/// Sign of the orientation of (a, b, c): > 0 counter-clockwise.
inline int
orient(i64 ax, i64 ay, i64 bx, i64 by, i64 cx, i64 cy)
{
  const i64 d = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax);
  return (d > 0) - (d < 0);
}

/// Sign of the in-circle determinant: > 0 iff d lies strictly inside the circle through the
/// counter-clockwise triangle (a, b, c).
inline int
incircle(i64 ax, i64 ay, i64 bx, i64 by, i64 cx, i64 cy, i64 dx, i64 dy)
{
  const i64 adx = ax - dx, ady = ay - dy;
  const i64 bdx = bx - dx, bdy = by - dy;
  const i64 cdx = cx - dx, cdy = cy - dy;
  const i128 alift = static_cast<i128>(adx) * adx + static_cast<i128>(ady) * ady;
  const i128 blift = static_cast<i128>(bdx) * bdx + static_cast<i128>(bdy) * bdy;
  const i128 clift = static_cast<i128>(cdx) * cdx + static_cast<i128>(cdy) * cdy;
  const i128 bc = static_cast<i128>(bdx) * cdy - static_cast<i128>(bdy) * cdx;
  const i128 ca = static_cast<i128>(cdx) * ady - static_cast<i128>(cdy) * adx;
  const i128 ab = static_cast<i128>(adx) * bdy - static_cast<i128>(ady) * bdx;
  const i128 det = alift * bc + blift * ca + clift * ab;
  return (det > 0) - (det < 0);
}

} // namespace

bool
Delaunay2D::inConflict(const Face& f, int p) const
{
  const i64 px = x_[p], py = y_[p];
  if (f.v[2] == kGhost) {
    // Ghost face (a, b, inf): a -> b is a hull edge with the outside on its left. Its "circumdisk"
    // is the open outer half-plane plus the open edge itself (a point on the edge must split it).
    const int a = f.v[0], b = f.v[1];
    const int o = orient(x_[a], y_[a], x_[b], y_[b], px, py);
    if (o != 0)
      return o > 0;
    const i64 ex = x_[b] - x_[a], ey = y_[b] - y_[a];
    const i64 t = (px - x_[a]) * ex + (py - y_[a]) * ey; // < 2^59 each term
    const i64 len2 = ex * ex + ey * ey;
    return t > 0 && t < len2;
  }
  const int a = f.v[0], b = f.v[1], c = f.v[2];
  return incircle(x_[a], y_[a], x_[b], y_[b], x_[c], y_[c], px, py) > 0;
}

int
Delaunay2D::locate(int p) const
{
  // Insertion is in lexicographic order, so p is (almost always) outside the current hull next to
  // the previously inserted vertex: try the ghost faces around the hint first.
  if (hint_ >= 0 && faces_[hint_].alive) {
    const Face& h = faces_[hint_];
    if (inConflict(h, p))
      return hint_;
    for (int k = 0; k < 2; ++k) { // the two ghost neighbours (across the edges that contain inf)
      const int g = h.nb[k];
      if (g >= 0 && faces_[g].alive && inConflict(faces_[g], p))
        return g;
    }
  }
  // Fallback (the few points inserted out of order at start-up): any face in conflict will do,
  // since the conflict region is connected.
  for (int f = 0; f < static_cast<int>(faces_.size()); ++f)
    if (faces_[f].alive && inConflict(faces_[f], p))
      return f;
  return -1;
}

void
Delaunay2D::initialize(int a, int b, int c)
{
  faces_.clear();
  free_faces_.clear();
  if (orient(x_[a], y_[a], x_[b], y_[b], x_[c], y_[c]) < 0)
    std::swap(a, b);
  // Face 0: the real triangle; faces 1..3: ghosts on its edges (b,a), (c,b), (a,c).
  faces_.push_back(Face{{a, b, c}, {2, 3, 1}, true});
  faces_.push_back(Face{{b, a, kGhost}, {3, 2, 0}, true}); // nb opposite b: edge (a,inf) -> ghost (a,c)
  faces_.push_back(Face{{c, b, kGhost}, {1, 3, 0}, true}); // opposite c: edge (b,inf) -> ghost (b,a)
  faces_.push_back(Face{{a, c, kGhost}, {2, 1, 0}, true}); // opposite a: edge (c,inf) -> ghost (c,b)
  hint_ = 1;
}

void
Delaunay2D::insert(int p)
{
  const int start = locate(p);
  if (start < 0)
    return; // cannot happen for a distinct point; kept as a guard (p stays out of the mesh)
  ++stamp_;
  if (mark_.size() < faces_.size()) {
    mark_.resize(faces_.size() * 2, 0);
    mark_state_.resize(faces_.size() * 2, 0);
  }
  // Grow the cavity: all faces in conflict with p (connected, star-shaped around p).
  cavity_.clear();
  boundary_.clear();
  stack_.clear();
  stack_.push_back(start);
  mark_[start] = stamp_;
  mark_state_[start] = 1;
  while (!stack_.empty()) {
    const int f = stack_.back();
    stack_.pop_back();
    cavity_.push_back(f);
    for (int k = 0; k < 3; ++k) {
      const int g = faces_[f].nb[k];
      if (mark_[g] != stamp_) {
        mark_[g] = stamp_;
        mark_state_[g] = inConflict(faces_[g], p) ? 1 : 0;
        if (mark_state_[g])
          stack_.push_back(g);
      }
      if (!mark_state_[g])
        boundary_.push_back(BoundaryEdge{faces_[f].v[(k + 1) % 3], faces_[f].v[(k + 2) % 3], g});
    }
  }
  for (int f : cavity_) {
    faces_[f].alive = false;
    free_faces_.push_back(f);
  }
  // One new face (u, w, p) per boundary edge; faces are reused from the free list.
  const int nv = static_cast<int>(x_.size());
  const auto vslot = [nv](int v) { return v == kGhost ? nv : v; };
  std::vector<int>& made = made_;
  made.clear();
  for (const BoundaryEdge& e : boundary_) {
    int id;
    if (!free_faces_.empty()) {
      id = free_faces_.back();
      free_faces_.pop_back();
    }
    else {
      id = static_cast<int>(faces_.size());
      faces_.push_back(Face{});
    }
    faces_[id] = Face{{e.u, e.w, p}, {-1, -1, e.outer}, true};
    start_of_[vslot(e.u)] = id;
    end_of_[vslot(e.w)] = id;
    made.push_back(id);
    // Re-point the outer face's link (its edge (w, u)) to the new face.
    Face& o = faces_[e.outer];
    for (int k = 0; k < 3; ++k)
      if (o.v[k] != e.u && o.v[k] != e.w)
        o.nb[k] = id;
  }
  for (int id : made) {
    Face& f = faces_[id];
    f.nb[0] = start_of_[vslot(f.v[1])]; // edge (w, p) is shared with the face starting at w
    f.nb[1] = end_of_[vslot(f.v[0])];   // edge (p, u) is shared with the face ending at u
  }
  // Keep the ghost vertex in the last slot (rotation keeps the orientation and the links).
  for (int id : made) {
    Face& f = faces_[id];
    for (int r = 0; r < 2 && f.v[2] != kGhost && (f.v[0] == kGhost || f.v[1] == kGhost); ++r) {
      std::rotate(f.v.begin(), f.v.begin() + 1, f.v.end());
      std::rotate(f.nb.begin(), f.nb.begin() + 1, f.nb.end());
    }
    if (f.v[2] == kGhost)
      hint_ = id;
  }
  if (mark_.size() < faces_.size()) {
    mark_.resize(faces_.size() * 2, 0);
    mark_state_.resize(faces_.size() * 2, 0);
  }
}

bool
Delaunay2D::compute(const Eigen::Ref<const Eigen::Matrix2Xd>& points)
{
  triangles_.clear();
  hull_size_ = 0;
  duplicate_count_ = 0;
  if (points.cols() >= static_cast<Eigen::Index>(std::numeric_limits<int>::max() / 4)) {
    PCL_ERROR("[pcl_pbmh::Delaunay2D::compute] too many points (%ld).\n", static_cast<long>(points.cols()));
    return false;
  }
  const int n = static_cast<int>(points.cols());
  if (!points.allFinite()) {
    PCL_ERROR("[pcl_pbmh::Delaunay2D::compute] the input contains non-finite coordinates.\n");
    return false;
  }
  if (n == 0)
    return true;

  // Snap to an integer grid whose step is a power of two and whose origin lies on the grid, with
  // the bounding box's half-size at most 2^28 steps. A power-of-two step makes the snapping exact
  // for input that already lies on a (coarser) dyadic grid, e.g. integer or lattice coordinates
  // such as multiples of 0.25: their collinear / cocircular configurations stay exactly degenerate
  // and are then handled exactly, instead of being turned into slivers by rounding.
  const Eigen::Vector2d lo = points.rowwise().minCoeff(), hi = points.rowwise().maxCoeff();
  const Eigen::Vector2d centre = 0.5 * lo + 0.5 * hi; // no overflow
  const double half = std::max(0.5 * hi.x() - 0.5 * lo.x(), 0.5 * hi.y() - 0.5 * lo.y());
  // Snapped value = (x - origin) * 2^shift, applied with ldexp so that no 2^shift is ever formed
  // (it would overflow for a subnormal half-size).
  int shift = 0;
  Eigen::Vector2d origin = centre;
  if (half > 0.0) {
    shift = 27 - std::ilogb(half); // half in [2^k, 2^(k+1)): half * 2^shift < 2^28
    for (int k = 0; k < 2; ++k) {
      const double g = std::round(std::ldexp(centre[k], shift));
      // Only move the origin onto the grid where that is exactly representable.
      if (std::isfinite(g) && std::abs(g) < 0x1p52)
        origin[k] = std::ldexp(g, -shift);
    }
  }
  // |snapped| <= 2^28 + 1 (the origin moved by at most half a step): the predicates' bounds hold.
  constexpr double kClamp = kGridHalf + 1.0;
  sx_.resize(n);
  sy_.resize(n);
  for (int i = 0; i < n; ++i) {
    const double gx = half > 0.0 ? std::clamp(std::ldexp(points(0, i) - origin.x(), shift), -kClamp, kClamp) : 0.0;
    const double gy = half > 0.0 ? std::clamp(std::ldexp(points(1, i) - origin.y(), shift), -kClamp, kClamp) : 0.0;
    sx_[i] = static_cast<i64>(std::llround(gx));
    sy_[i] = static_cast<i64>(std::llround(gy));
  }
  order_.resize(n);
  std::iota(order_.begin(), order_.end(), 0);
  std::sort(order_.begin(), order_.end(), [this](int a, int b) {
    if (sx_[a] != sx_[b])
      return sx_[a] < sx_[b];
    if (sy_[a] != sy_[b])
      return sy_[a] < sy_[b];
    return a < b;
  });
  x_.clear();
  y_.clear();
  original_.clear();
  for (int k = 0; k < n; ++k) {
    const int i = order_[k];
    if (!x_.empty() && x_.back() == sx_[i] && y_.back() == sy_[i]) {
      ++duplicate_count_;
      continue;
    }
    x_.push_back(sx_[i]);
    y_.push_back(sy_[i]);
    original_.push_back(i);
  }
  const int m = static_cast<int>(x_.size());
  if (m < 3)
    return true;
  // First vertex not collinear with vertices 0 and 1.
  int k = 2;
  while (k < m && orient(x_[0], y_[0], x_[1], y_[1], x_[k], y_[k]) == 0)
    ++k;
  if (k == m)
    return true; // all collinear: no triangle

  start_of_.assign(m + 1, -1);
  end_of_.assign(m + 1, -1);
  mark_.assign(64, 0);
  mark_state_.assign(64, 0);
  stamp_ = 0;
  initialize(0, 1, k);
  for (int v = 2; v < k; ++v) // collinear with 0 and 1: outside the first triangle, out of order
    insert(v);
  for (int v = k + 1; v < m; ++v)
    insert(v);

  for (const Face& f : faces_) {
    if (!f.alive)
      continue;
    if (f.v[2] == kGhost) {
      ++hull_size_; // one ghost per hull edge; a closed hull has as many edges as vertices
      continue;
    }
    Triangle t{original_[f.v[0]], original_[f.v[1]], original_[f.v[2]]};
    const int r = static_cast<int>(std::min_element(t.begin(), t.end()) - t.begin());
    std::rotate(t.begin(), t.begin() + r, t.end());
    triangles_.push_back(t);
  }
  std::sort(triangles_.begin(), triangles_.end());
  return true;
}

} // namespace pcl_pbmh
