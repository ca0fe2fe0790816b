/*
 * pcl_pbmh: deterministic synthetic point clouds of the paper's test shapes.
 */
#include <pcl_pbmh/synthetic_shapes.h>

#include <pcl/console/print.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <new>
#include <random>
#include <unordered_map>
#include <vector>

namespace pcl_pbmh {

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kTwoPi = 2.0 * kPi;
/// pi (3 - sqrt 5): the golden angle, in radians.
constexpr double kGoldenAngle = 2.39996322972865332223;
/// 1 / golden ratio = (sqrt 5 - 1) / 2.
constexpr double kInvGolden = 0.61803398874989484820;

/// Blue-noise generators keep ~8 n candidates (3 doubles each) in memory: a separate, lower cap.
constexpr std::size_t kMaxBlueNoisePoints = std::size_t(1) << 24;
/// Candidates per output point for Poisson-disk selection: enough to come close to saturation.
constexpr std::size_t kCandidatesPerPoint = 8;

/// Random doubles from std::mt19937_64 with a fixed, documented conversion (the standard fixes
/// mt19937_64's integer sequence, but not the output of the <random> distributions).
class Random
{
public:
  explicit Random(std::uint64_t seed) : gen_(seed) {}
  /// Uniform in [0, 1): the top 53 bits.
  double
  uniform()
  {
    return static_cast<double>(gen_() >> 11) * 0x1.0p-53;
  }
  /// Uniform in (0, 1].
  double
  uniformPositive()
  {
    return (static_cast<double>(gen_() >> 11) + 1.0) * 0x1.0p-53;
  }
  /// Standard normal by Box-Muller (cosine branch only, one normal per two uniforms).
  double
  normal()
  {
    const double u1 = uniformPositive();
    const double u2 = uniform();
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(kTwoPi * u2);
  }

private:
  std::mt19937_64 gen_;
};

double
wrapAngle(double a)
{
  a = std::fmod(a, kTwoPi);
  if (a < 0)
    a += kTwoPi;
  if (a >= kTwoPi) // fmod of a tiny negative number can round up to 2 pi
    a = 0.0;
  return a;
}

void
resizeSample(ShapeSample& s, std::size_t n)
{
  s.cloud.clear();
  s.cloud.resize(n);
  s.cloud.width = static_cast<std::uint32_t>(n);
  s.cloud.height = 1;
  s.cloud.is_dense = true;
  s.uv.resize(2, static_cast<Eigen::Index>(n));
}

void
setPoint(ShapeSample& s, std::size_t i, const Eigen::Vector3d& p, const Eigen::Vector3d& normal, double u, double v)
{
  pcl::PointNormal& q = s.cloud[i];
  q.x = static_cast<float>(p.x());
  q.y = static_cast<float>(p.y());
  q.z = static_cast<float>(p.z());
  q.normal_x = static_cast<float>(normal.x());
  q.normal_y = static_cast<float>(normal.y());
  q.normal_z = static_cast<float>(normal.z());
  q.curvature = 0.0f;
  s.uv(0, static_cast<Eigen::Index>(i)) = u;
  s.uv(1, static_cast<Eigen::Index>(i)) = v;
}

ShapeSample
emptySample()
{
  ShapeSample s;
  resizeSample(s, 0);
  return s;
}

bool
checkCount(const char* who, std::size_t n, std::size_t limit)
{
  if (n > limit) {
    PCL_ERROR("[pcl_pbmh::%s] %zu points requested, at most %zu supported\n", who, n, limit);
    return false;
  }
  return true;
}

/// Unit direction from polar angle theta and azimuth phi.
Eigen::Vector3d
sphericalDirection(double theta, double phi)
{
  const double st = std::sin(theta);
  return {st * std::cos(phi), st * std::sin(phi), std::cos(theta)};
}

/// Unit direction of the golden-angle spiral: z given, azimuth = index * golden angle.
Eigen::Vector3d
spiralDirection(double z, std::size_t index, double& phi)
{
  phi = wrapAngle(static_cast<double>(index) * kGoldenAngle);
  const double rho = std::sqrt(std::max(0.0, 1.0 - z * z));
  return {rho * std::cos(phi), rho * std::sin(phi), z};
}

/// (theta, phi) of a unit direction.
void
directionAngles(const Eigen::Vector3d& d, double& theta, double& phi)
{
  theta = std::acos(std::clamp(d.z(), -1.0, 1.0));
  phi = wrapAngle(std::atan2(d.y(), d.x()));
}

// ---------------------------------------------------------------------------------------------
// Poisson-disk selection from candidates (blue noise)
// ---------------------------------------------------------------------------------------------

/// Greedy dart throwing over a fixed candidate sequence (already in random order): candidate q
/// is accepted when |p - q| >= scale * (f_p + f_q) / 2 for every accepted p, f the local
/// separation factor. Stops once `stop_at` points are accepted.
class PoissonSelector
{
public:
  PoissonSelector(const Eigen::Matrix3Xd& candidates, const std::vector<double>& factor)
  : c_(candidates), f_(factor), max_f_(*std::max_element(factor.begin(), factor.end()))
  {}

  std::size_t
  run(double scale, std::size_t stop_at, std::vector<int>* selected)
  {
    const double cell = scale * max_f_;
    const double inv = 1.0 / cell;
    // Open-addressing hash of occupied grid cells -> last accepted point in the cell (a chain
    // through next_). At most stop_at cells are ever occupied; capacity >= 2 stop_at.
    std::size_t cap = 16;
    while (cap < 2 * stop_at + 16)
      cap <<= 1;
    const std::uint64_t mask = cap - 1;
    constexpr std::uint64_t kEmpty = ~std::uint64_t(0);
    keys_.assign(cap, kEmpty);
    heads_.resize(cap);
    accepted_.clear();
    next_.clear();
    auto key = [](std::int64_t ix, std::int64_t iy, std::int64_t iz) {
      const std::uint64_t o = std::uint64_t(1) << 20;
      return ((static_cast<std::uint64_t>(ix) + o) << 42) | ((static_cast<std::uint64_t>(iy) + o) << 21) |
             (static_cast<std::uint64_t>(iz) + o);
    };
    auto slot = [&](std::uint64_t k) {
      std::uint64_t h = (k * 0x9E3779B97F4A7C15ull) >> 17;
      for (;;) {
        h &= mask;
        if (keys_[h] == k || keys_[h] == kEmpty)
          return h;
        ++h;
      }
    };
    for (Eigen::Index q = 0; q < c_.cols() && accepted_.size() < stop_at; ++q) {
      const Eigen::Vector3d p = c_.col(q);
      const double fq = f_[static_cast<std::size_t>(q)];
      const std::int64_t ix = static_cast<std::int64_t>(std::floor(p.x() * inv));
      const std::int64_t iy = static_cast<std::int64_t>(std::floor(p.y() * inv));
      const std::int64_t iz = static_cast<std::int64_t>(std::floor(p.z() * inv));
      bool ok = true;
      for (int dx = -1; dx <= 1 && ok; ++dx)
        for (int dy = -1; dy <= 1 && ok; ++dy)
          for (int dz = -1; dz <= 1 && ok; ++dz) {
            const std::uint64_t h = slot(key(ix + dx, iy + dy, iz + dz));
            if (keys_[h] == kEmpty)
              continue;
            for (int k = heads_[h]; k >= 0; k = next_[static_cast<std::size_t>(k)]) {
              const int a = accepted_[static_cast<std::size_t>(k)];
              const double d = scale * 0.5 * (f_[static_cast<std::size_t>(a)] + fq);
              if ((c_.col(a) - p).squaredNorm() < d * d) {
                ok = false;
                break;
              }
            }
          }
      if (!ok)
        continue;
      const std::uint64_t kq = key(ix, iy, iz);
      const std::uint64_t h = slot(kq);
      next_.push_back(keys_[h] == kEmpty ? -1 : heads_[h]);
      keys_[h] = kq;
      heads_[h] = static_cast<int>(accepted_.size());
      accepted_.push_back(static_cast<int>(q));
    }
    if (selected != nullptr)
      *selected = accepted_;
    return accepted_.size();
  }

  /// Largest scale (to about 5e-4 relative) at which n points are accepted; indices of those n.
  std::vector<int>
  selectExactly(std::size_t n, double initial_scale)
  {
    auto ok = [&](double s) { return run(s, n, nullptr) >= n; };
    double lo = initial_scale, hi = initial_scale;
    if (ok(lo)) {
      hi = lo * 1.15;
      for (int guard = 0; guard < 200 && ok(hi); ++guard) {
        lo = hi;
        hi *= 1.15;
      }
    }
    else {
      lo = hi / 1.15;
      // As the scale shrinks every distinct candidate is accepted; there are more than n.
      for (int guard = 0; guard < 2000 && !ok(lo); ++guard) {
        hi = lo;
        lo /= 1.15;
      }
    }
    for (int it = 0; it < 9; ++it) {
      const double mid = 0.5 * (lo + hi);
      if (ok(mid))
        lo = mid;
      else
        hi = mid;
    }
    std::vector<int> sel;
    run(lo, n, &sel);
    return sel;
  }

private:
  const Eigen::Matrix3Xd& c_;
  const std::vector<double>& f_;
  double max_f_;
  std::vector<std::uint64_t> keys_;
  std::vector<int> heads_, accepted_, next_;
};

// ---------------------------------------------------------------------------------------------
// Torus helpers
// ---------------------------------------------------------------------------------------------

/// v with (R v + r sin v) / (2 pi R) = s, s in [0, 1]: the inverse area CDF of the minor angle.
double
torusInverseCdf(double s, double R, double r)
{
  const double target = kTwoPi * R * s;
  double lo = 0.0, hi = kTwoPi;
  double v = kTwoPi * s;
  for (int it = 0; it < 100; ++it) {
    const double g = R * v + r * std::sin(v) - target;
    if (std::abs(g) <= 1e-15 * (1.0 + target))
      break;
    if (g > 0)
      hi = v;
    else
      lo = v;
    double step = g / (R + r * std::cos(v)); // derivative > 0 since R > r
    double nv = v - step;
    if (!(nv > lo && nv < hi)) // safeguard: bisect when Newton leaves the bracket
      nv = 0.5 * (lo + hi);
    v = nv;
  }
  return v;
}

void
torusPoint(double u, double v, double R, double r, Eigen::Vector3d& p, Eigen::Vector3d& n)
{
  const double cu = std::cos(u), su = std::sin(u), cv = std::cos(v), sv = std::sin(v);
  p = Eigen::Vector3d((R + r * cv) * cu, (R + r * cv) * su, r * sv);
  n = Eigen::Vector3d(cv * cu, cv * su, sv);
}

/// Area-uniform random torus angles.
void
randomTorusAngles(Random& rng, double R, double r, double& u, double& v)
{
  u = kTwoPi * rng.uniform();
  for (;;) { // acceptance probability >= (R - r) / (R + r) > 0
    v = kTwoPi * rng.uniform();
    if (rng.uniform() * (R + r) <= R + r * std::cos(v))
      return;
  }
}

// ---------------------------------------------------------------------------------------------
// Eight
// ---------------------------------------------------------------------------------------------

constexpr double kEightA = 1.6, kEightB = 0.9, kEightC = 0.7, kEightRho = 0.35, kEightS = 0.6;

} // namespace

// -----------------------------------------------------------------------------------------------

bool
parseSampling(const std::string& name, Sampling& s)
{
  if (name == "fibonacci")
    s = Sampling::kFibonacci;
  else if (name == "random")
    s = Sampling::kRandom;
  else if (name == "blue")
    s = Sampling::kBlueNoise;
  else if (name == "nonuniform")
    s = Sampling::kNonUniform;
  else
    return false;
  return true;
}

const char*
samplingName(Sampling s)
{
  switch (s) {
  case Sampling::kFibonacci: return "fibonacci";
  case Sampling::kRandom: return "random";
  case Sampling::kBlueNoise: return "blue";
  case Sampling::kNonUniform: return "nonuniform";
  }
  return "unknown";
}

ShapeSample
makeSphere(std::size_t n, Sampling sampling, std::uint64_t seed, double radius)
{
  if (!(radius > 0.0) || !std::isfinite(radius)) {
    PCL_ERROR("[pcl_pbmh::makeSphere] radius must be a positive finite number (got %g)\n", radius);
    return emptySample();
  }
  if (!checkCount("makeSphere", n, sampling == Sampling::kBlueNoise ? kMaxBlueNoisePoints : kMaxSyntheticPoints))
    return emptySample();
  try {
    ShapeSample s;
    resizeSample(s, n);
    if (n == 0)
      return s;
    auto put = [&](std::size_t i, const Eigen::Vector3d& d) {
      double theta, phi;
      directionAngles(d, theta, phi);
      setPoint(s, i, radius * d, d, theta, phi);
    };
    switch (sampling) {
    case Sampling::kFibonacci: {
      for (std::size_t i = 0; i < n; ++i) {
        const double z = 1.0 - (2.0 * static_cast<double>(i) + 1.0) / static_cast<double>(n);
        double phi;
        const Eigen::Vector3d d = spiralDirection(z, i, phi);
        setPoint(s, i, radius * d, d, std::acos(std::clamp(z, -1.0, 1.0)), phi);
      }
      break;
    }
    case Sampling::kRandom: {
      Random rng(seed);
      for (std::size_t i = 0; i < n; ++i) {
        const double z = 2.0 * rng.uniform() - 1.0;
        const double phi = kTwoPi * rng.uniform();
        const double theta = std::acos(z);
        setPoint(s, i, radius * sphericalDirection(theta, phi), sphericalDirection(theta, phi), theta, phi);
      }
      break;
    }
    case Sampling::kBlueNoise: {
      Random rng(seed);
      const std::size_t m = kCandidatesPerPoint * n + 16;
      Eigen::Matrix3Xd cand(3, static_cast<Eigen::Index>(m));
      for (std::size_t i = 0; i < m; ++i) {
        const double z = 2.0 * rng.uniform() - 1.0;
        const double phi = kTwoPi * rng.uniform();
        cand.col(static_cast<Eigen::Index>(i)) = sphericalDirection(std::acos(z), phi);
      }
      const std::vector<double> factor(m, 1.0);
      PoissonSelector selector(cand, factor);
      // Unit sphere; about 0.75 sqrt(area / n) is where greedy dart throwing saturates.
      const std::vector<int> sel = selector.selectExactly(n, 0.75 * std::sqrt(4.0 * kPi / static_cast<double>(n)));
      if (sel.size() != n) {
        PCL_ERROR("[pcl_pbmh::makeSphere] blue-noise selection found %zu of %zu points\n", sel.size(), n);
        return emptySample();
      }
      for (std::size_t i = 0; i < n; ++i)
        put(i, cand.col(sel[i]).normalized());
      break;
    }
    case Sampling::kNonUniform: {
      const std::size_t n_upper = static_cast<std::size_t>(std::llround(0.75 * static_cast<double>(n)));
      const std::size_t n_lower = n - n_upper;
      for (std::size_t i = 0; i < n_upper; ++i) {
        const double z = 1.0 - (static_cast<double>(i) + 0.5) / static_cast<double>(n_upper);
        double phi;
        const Eigen::Vector3d d = spiralDirection(z, i, phi);
        setPoint(s, i, radius * d, d, std::acos(z), phi);
      }
      for (std::size_t i = 0; i < n_lower; ++i) {
        const double z = -(static_cast<double>(i) + 0.5) / static_cast<double>(n_lower);
        double phi;
        const Eigen::Vector3d d = spiralDirection(z, i, phi);
        setPoint(s, n_upper + i, radius * d, d, std::acos(z), phi);
      }
      break;
    }
    }
    return s;
  }
  catch (const std::bad_alloc&) {
    PCL_ERROR("[pcl_pbmh::makeSphere] out of memory for %zu points\n", n);
    return emptySample();
  }
}

ShapeSample
makeCylinder(int n_around, int n_along, double radius, double height)
{
  if (n_around < 3 || n_along < 2) {
    PCL_ERROR("[pcl_pbmh::makeCylinder] need n_around >= 3 and n_along >= 2 (got %d x %d)\n", n_around, n_along);
    return emptySample();
  }
  if (!(radius > 0.0) || !(height > 0.0) || !std::isfinite(radius) || !std::isfinite(height)) {
    PCL_ERROR("[pcl_pbmh::makeCylinder] radius and height must be positive finite numbers (got %g, %g)\n", radius,
              height);
    return emptySample();
  }
  const std::size_t n = static_cast<std::size_t>(n_around) * static_cast<std::size_t>(n_along);
  if (!checkCount("makeCylinder", n, kMaxSyntheticPoints))
    return emptySample();
  try {
    ShapeSample s;
    resizeSample(s, n);
    for (int k = 0; k < n_along; ++k) {
      const double v = height * static_cast<double>(k) / static_cast<double>(n_along - 1);
      for (int i = 0; i < n_around; ++i) {
        const double alpha = kTwoPi * static_cast<double>(i) / static_cast<double>(n_around);
        const Eigen::Vector3d nrm(std::cos(alpha), std::sin(alpha), 0.0);
        const Eigen::Vector3d p(radius * nrm.x(), radius * nrm.y(), v);
        setPoint(s, static_cast<std::size_t>(k) * static_cast<std::size_t>(n_around) + static_cast<std::size_t>(i), p,
                 nrm, alpha, v);
      }
    }
    return s;
  }
  catch (const std::bad_alloc&) {
    PCL_ERROR("[pcl_pbmh::makeCylinder] out of memory for %zu points\n", n);
    return emptySample();
  }
}

ShapeSample
makeTorus(std::size_t n, Sampling sampling, std::uint64_t seed, double major, double minor)
{
  if (!(minor > 0.0) || !(major > minor) || !std::isfinite(major)) {
    PCL_ERROR("[pcl_pbmh::makeTorus] need major > minor > 0 for a ring torus (got %g, %g)\n", major, minor);
    return emptySample();
  }
  if (!checkCount("makeTorus", n, sampling == Sampling::kBlueNoise ? kMaxBlueNoisePoints : kMaxSyntheticPoints))
    return emptySample();
  const double R = major, r = minor;
  try {
    ShapeSample s;
    resizeSample(s, n);
    if (n == 0)
      return s;
    Eigen::Vector3d p, nrm;
    // A Fibonacci lattice over [u0, u0 + u_span) x [0, 2 pi), area-uniform in v.
    auto lattice = [&](std::size_t offset, std::size_t count, double u0, double u_span) {
      for (std::size_t i = 0; i < count; ++i) {
        const double sv = (static_cast<double>(i) + 0.5) / static_cast<double>(count);
        const double t = std::fmod(static_cast<double>(i) * kInvGolden, 1.0);
        const double u = u0 + u_span * t;
        const double v = torusInverseCdf(sv, R, r);
        torusPoint(u, v, R, r, p, nrm);
        setPoint(s, offset + i, p, nrm, u, v);
      }
    };
    switch (sampling) {
    case Sampling::kFibonacci: lattice(0, n, 0.0, kTwoPi); break;
    case Sampling::kNonUniform: {
      const std::size_t n_a = static_cast<std::size_t>(std::llround(0.75 * static_cast<double>(n)));
      lattice(0, n_a, 0.0, kPi);
      lattice(n_a, n - n_a, kPi, kPi);
      break;
    }
    case Sampling::kRandom: {
      Random rng(seed);
      for (std::size_t i = 0; i < n; ++i) {
        double u, v;
        randomTorusAngles(rng, R, r, u, v);
        torusPoint(u, v, R, r, p, nrm);
        setPoint(s, i, p, nrm, u, v);
      }
      break;
    }
    case Sampling::kBlueNoise: {
      Random rng(seed);
      const std::size_t m = kCandidatesPerPoint * n + 16;
      Eigen::Matrix3Xd cand(3, static_cast<Eigen::Index>(m));
      Eigen::Matrix2Xd angles(2, static_cast<Eigen::Index>(m));
      for (std::size_t i = 0; i < m; ++i) {
        double u, v;
        randomTorusAngles(rng, R, r, u, v);
        torusPoint(u, v, R, r, p, nrm);
        cand.col(static_cast<Eigen::Index>(i)) = p;
        angles.col(static_cast<Eigen::Index>(i)) << u, v;
      }
      const std::vector<double> factor(m, 1.0);
      PoissonSelector selector(cand, factor);
      const double area = 4.0 * kPi * kPi * R * r;
      const std::vector<int> sel = selector.selectExactly(n, 0.75 * std::sqrt(area / static_cast<double>(n)));
      if (sel.size() != n) {
        PCL_ERROR("[pcl_pbmh::makeTorus] blue-noise selection found %zu of %zu points\n", sel.size(), n);
        return emptySample();
      }
      for (std::size_t i = 0; i < n; ++i) {
        const double u = angles(0, sel[i]), v = angles(1, sel[i]);
        torusPoint(u, v, R, r, p, nrm);
        setPoint(s, i, p, nrm, u, v);
      }
      break;
    }
    }
    return s;
  }
  catch (const std::bad_alloc&) {
    PCL_ERROR("[pcl_pbmh::makeTorus] out of memory for %zu points\n", n);
    return emptySample();
  }
}

double
eightImplicit(const Eigen::Vector3d& p, Eigen::Vector3d* gradient)
{
  const double x = p.x(), y = p.y(), z = p.z();
  const double a2 = kEightA * kEightA, b2 = kEightB * kEightB, rho2 = kEightRho * kEightRho;
  const double E = x * x / a2 + y * y / b2 - 1.0;
  // psi(X, Y) = (rho^2 - q) / (rho^2 + q), q = X^2 + Y^2; d psi / d q = -2 rho^2 / (rho^2 + q)^2.
  const double x1 = x - kEightC, x2 = x + kEightC;
  const double q1 = x1 * x1 + y * y, q2 = x2 * x2 + y * y;
  const double psi1 = (rho2 - q1) / (rho2 + q1), psi2 = (rho2 - q2) / (rho2 + q2);
  const double s2 = kEightS * kEightS;
  const double value = E * psi1 * psi2 + z * z / s2;
  if (gradient != nullptr) {
    const double d1 = -2.0 * rho2 / ((rho2 + q1) * (rho2 + q1));
    const double d2 = -2.0 * rho2 / ((rho2 + q2) * (rho2 + q2));
    const double gx = 2.0 * x / a2 * psi1 * psi2 + E * d1 * 2.0 * x1 * psi2 + E * psi1 * d2 * 2.0 * x2;
    const double gy = 2.0 * y / b2 * psi1 * psi2 + E * d1 * 2.0 * y * psi2 + E * psi1 * d2 * 2.0 * y;
    *gradient = Eigen::Vector3d(gx, gy, 2.0 * z / s2);
  }
  return value;
}

ShapeSample
makeEight(std::size_t n, double density_ratio, std::uint64_t seed)
{
  if (!(density_ratio >= 0.01 && density_ratio <= 100.0)) {
    PCL_ERROR("[pcl_pbmh::makeEight] density_ratio must be in [0.01, 100] (got %g)\n", density_ratio);
    return emptySample();
  }
  if (n == 0)
    return emptySample();
  if (!checkCount("makeEight", n, kMaxBlueNoisePoints))
    return emptySample();
  try {
    // Candidates: uniform points of the bounding box kept when within a thin shell of the
    // surface (so they are area-uniform to first order), projected onto it by Newton steps.
    constexpr double kShell = 0.02;
    const double bx = kEightA + 2 * kShell, by = kEightB + 2 * kShell, bz = kEightS + 2 * kShell; // |z| <= s
    const double box_volume = 8.0 * bx * by * bz;
    Random rng(seed);
    const std::size_t m = kCandidatesPerPoint * n + 16;
    Eigen::Matrix3Xd cand(3, static_cast<Eigen::Index>(m));
    std::vector<double> factor(m);
    const double right_factor = 1.0 / std::sqrt(density_ratio);
    // Candidates are thinned in proportion to the target density (kept with probability
    // density / max density), so that both handles offer the same number of candidates per
    // point to select. Without it the dense handle had the same candidates per area as the
    // sparse one, the greedy selection saturated it less, and a ratio of 3 came out as 2.6
    // (2 as 1.8). A ratio of 1 draws no thinning numbers: its clouds are unchanged.
    const bool thin = density_ratio != 1.0;
    const double keep_right = std::min(1.0, density_ratio), keep_left = std::min(1.0, 1.0 / density_ratio);
    std::size_t tried = 0, in_shell = 0, kept = 0;
    Eigen::Vector3d g;
    while (kept < m) {
      ++tried;
      const Eigen::Vector3d p0(bx * (2 * rng.uniform() - 1), by * (2 * rng.uniform() - 1), bz * (2 * rng.uniform() - 1));
      const double f0 = eightImplicit(p0, &g);
      const double gn = g.norm();
      if (!(gn > 0.0) || std::abs(f0) >= kShell * gn)
        continue;
      ++in_shell;
      Eigen::Vector3d p = p0;
      bool converged = false;
      for (int it = 0; it < 50; ++it) {
        const double f = eightImplicit(p, &g);
        const double g2 = g.squaredNorm();
        if (!(g2 > 0.0))
          break;
        if (std::abs(f) <= 1e-13 * std::sqrt(g2)) {
          converged = true;
          break;
        }
        p -= (f / g2) * g;
      }
      if (!converged || (p - p0).norm() > 3 * kShell)
        continue;
      if (thin && rng.uniform() >= (p.x() >= 0.0 ? keep_right : keep_left))
        continue;
      cand.col(static_cast<Eigen::Index>(kept)) = p;
      factor[kept] = p.x() >= 0.0 ? right_factor : 1.0;
      ++kept;
    }
    const double area = box_volume * static_cast<double>(in_shell) / static_cast<double>(tried) / (2 * kShell);
    // Points per area scale as 1 / factor^2; the two halves have equal areas.
    const double mean_inv_f2 = 0.5 * (1.0 + density_ratio);
    PoissonSelector selector(cand, factor);
    const std::vector<int> sel =
        selector.selectExactly(n, 0.75 * std::sqrt(area * mean_inv_f2 / static_cast<double>(n)));
    if (sel.size() != n) {
      PCL_ERROR("[pcl_pbmh::makeEight] blue-noise selection found %zu of %zu points\n", sel.size(), n);
      return emptySample();
    }
    ShapeSample s;
    resizeSample(s, n);
    for (std::size_t i = 0; i < n; ++i) {
      const Eigen::Vector3d p = cand.col(sel[i]);
      eightImplicit(p, &g);
      setPoint(s, i, p, g.normalized(), p.x(), p.y());
    }
    return s;
  }
  catch (const std::bad_alloc&) {
    PCL_ERROR("[pcl_pbmh::makeEight] out of memory for %zu points\n", n);
    return emptySample();
  }
}

ShapeSample
makeSquare(int n_side, double fold_degrees)
{
  if (n_side < 2) {
    PCL_ERROR("[pcl_pbmh::makeSquare] need n_side >= 2 (got %d)\n", n_side);
    return emptySample();
  }
  if (!(std::abs(fold_degrees) < 180.0)) {
    PCL_ERROR("[pcl_pbmh::makeSquare] fold angle must be in (-180, 180) degrees (got %g)\n", fold_degrees);
    return emptySample();
  }
  const std::size_t n = static_cast<std::size_t>(n_side) * static_cast<std::size_t>(n_side);
  if (!checkCount("makeSquare", n, kMaxSyntheticPoints))
    return emptySample();
  try {
    ShapeSample s;
    resizeSample(s, n);
    const double theta = fold_degrees * kPi / 180.0;
    const double ct = std::cos(theta), st = std::sin(theta);
    const Eigen::Vector3d n_flat(0, 0, 1), n_rot(0, -st, ct);
    const Eigen::Vector3d n_fold(0, -std::sin(0.5 * theta), std::cos(0.5 * theta));
    const int twice_mid = n_side - 1; // 2k == n_side - 1 <=> v == 0.5 exactly
    for (int k = 0; k < n_side; ++k) {
      const double v = static_cast<double>(k) / static_cast<double>(n_side - 1);
      for (int i = 0; i < n_side; ++i) {
        const double u = static_cast<double>(i) / static_cast<double>(n_side - 1);
        Eigen::Vector3d p, nrm;
        if (2 * k < twice_mid || fold_degrees == 0.0) {
          p = Eigen::Vector3d(u, v, 0.0);
          nrm = n_flat;
        }
        else if (2 * k == twice_mid) {
          p = Eigen::Vector3d(u, 0.5, 0.0);
          nrm = n_fold;
        }
        else {
          const double w = v - 0.5;
          p = Eigen::Vector3d(u, 0.5 + w * ct, w * st);
          nrm = n_rot;
        }
        setPoint(s, static_cast<std::size_t>(k) * static_cast<std::size_t>(n_side) + static_cast<std::size_t>(i), p,
                 nrm, u, v);
      }
    }
    return s;
  }
  catch (const std::bad_alloc&) {
    PCL_ERROR("[pcl_pbmh::makeSquare] out of memory for %zu points\n", n);
    return emptySample();
  }
}

ShapeSample
makeNoisySphere(std::size_t n, double amplitude, std::uint64_t seed, bool one_sided)
{
  if (!(amplitude >= 0.0) || !std::isfinite(amplitude)) {
    PCL_ERROR("[pcl_pbmh::makeNoisySphere] amplitude must be a finite number >= 0 (got %g)\n", amplitude);
    return emptySample();
  }
  if (!checkCount("makeNoisySphere", n, kMaxSyntheticPoints))
    return emptySample();
  try {
    ShapeSample s;
    resizeSample(s, n);
    Random rng(seed);
    for (std::size_t i = 0; i < n; ++i) {
      // The same directions as makeSphere(n, kFibonacci).
      const double z = 1.0 - (2.0 * static_cast<double>(i) + 1.0) / static_cast<double>(n);
      double phi;
      const Eigen::Vector3d d = spiralDirection(z, i, phi);
      const double g = rng.normal(); // drawn for every point: the noise does not depend on one_sided
      const bool noisy = !one_sided || d.x() < 0.0;
      const double radius = noisy ? 1.0 + amplitude * g : 1.0;
      setPoint(s, i, radius * d, d, std::acos(std::clamp(z, -1.0, 1.0)), phi);
    }
    return s;
  }
  catch (const std::bad_alloc&) {
    PCL_ERROR("[pcl_pbmh::makeNoisySphere] out of memory for %zu points\n", n);
    return emptySample();
  }
}

} // namespace pcl_pbmh
