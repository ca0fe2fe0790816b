/*
 * Tests of the synthetic shape generators: counts, points on their analytic surfaces, exact unit
 * normals, parameters, determinism per seed, documented densities and isometry of the fold.
 */
#include <pcl_pbmh/synthetic_shapes.h>

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <random>
#include <vector>

using namespace pcl_pbmh;

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kTol = 1e-6; // float storage of positions and normals

Eigen::Vector3d
pos(const ShapeSample& s, std::size_t i)
{
  return s.cloud[i].getVector3fMap().cast<double>();
}

Eigen::Vector3d
nrm(const ShapeSample& s, std::size_t i)
{
  return s.cloud[i].getNormalVector3fMap().cast<double>();
}

bool
bitwiseEqual(const ShapeSample& a, const ShapeSample& b)
{
  if (a.cloud.size() != b.cloud.size() || a.uv.cols() != b.uv.cols())
    return false;
  for (std::size_t i = 0; i < a.cloud.size(); ++i) {
    const pcl::PointNormal &p = a.cloud[i], &q = b.cloud[i];
    const float pa[7] = {p.x, p.y, p.z, p.normal_x, p.normal_y, p.normal_z, p.curvature};
    const float qa[7] = {q.x, q.y, q.z, q.normal_x, q.normal_y, q.normal_z, q.curvature};
    if (std::memcmp(pa, qa, sizeof(pa)) != 0)
      return false;
  }
  return std::memcmp(a.uv.data(), b.uv.data(), sizeof(double) * static_cast<std::size_t>(a.uv.size())) == 0;
}

double
minSeparation(const ShapeSample& s)
{
  double best = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < s.cloud.size(); ++i)
    for (std::size_t j = i + 1; j < s.cloud.size(); ++j)
      best = std::min(best, (pos(s, i) - pos(s, j)).norm());
  return best;
}

void
expectWellFormed(const ShapeSample& s, std::size_t n)
{
  ASSERT_EQ(s.cloud.size(), n);
  EXPECT_EQ(s.cloud.width, n);
  EXPECT_EQ(s.cloud.height, 1u);
  EXPECT_TRUE(s.cloud.is_dense);
  ASSERT_EQ(s.uv.cols(), static_cast<Eigen::Index>(n));
  for (std::size_t i = 0; i < n; ++i) {
    EXPECT_NEAR(nrm(s, i).norm(), 1.0, kTol) << i;
    EXPECT_TRUE(pos(s, i).allFinite());
  }
}

const Sampling kAllSamplings[] = {Sampling::kFibonacci, Sampling::kRandom, Sampling::kBlueNoise,
                                  Sampling::kNonUniform};

} // namespace

TEST(SyntheticShapes, ParseSampling)
{
  for (Sampling s : kAllSamplings) {
    Sampling back = Sampling::kFibonacci;
    ASSERT_TRUE(parseSampling(samplingName(s), back));
    EXPECT_EQ(back, s);
  }
  Sampling s = Sampling::kRandom;
  EXPECT_FALSE(parseSampling("Fibonacci", s));
  EXPECT_FALSE(parseSampling("", s));
  EXPECT_FALSE(parseSampling("blue_noise", s));
  EXPECT_EQ(s, Sampling::kRandom);
}

TEST(SyntheticShapes, SphereOnSurfaceWithRadialNormals)
{
  for (Sampling sampling : kAllSamplings)
    for (double radius : {1.0, 2.5}) {
      const std::size_t n = 1000;
      const ShapeSample s = makeSphere(n, sampling, 3, radius);
      SCOPED_TRACE(samplingName(sampling));
      expectWellFormed(s, n);
      for (std::size_t i = 0; i < n; ++i) {
        const Eigen::Vector3d p = pos(s, i), q = nrm(s, i);
        EXPECT_NEAR(p.norm(), radius, kTol * radius);
        // Normal orthogonal to the surface: parallel to the radius, pointing outward.
        EXPECT_NEAR((p / radius - q).norm(), 0.0, 2 * kTol);
        const double theta = s.uv(0, i), phi = s.uv(1, i);
        ASSERT_GE(theta, 0.0);
        ASSERT_LE(theta, kPi);
        ASSERT_GE(phi, 0.0);
        ASSERT_LT(phi, 2 * kPi);
        const Eigen::Vector3d d(std::sin(theta) * std::cos(phi), std::sin(theta) * std::sin(phi), std::cos(theta));
        EXPECT_NEAR((radius * d - p).norm(), 0.0, 2 * kTol * radius);
      }
    }
}

TEST(SyntheticShapes, SphereDeterminismPerSeed)
{
  for (Sampling sampling : {Sampling::kRandom, Sampling::kBlueNoise}) {
    const ShapeSample a = makeSphere(500, sampling, 42), b = makeSphere(500, sampling, 42);
    const ShapeSample c = makeSphere(500, sampling, 43);
    EXPECT_TRUE(bitwiseEqual(a, b)) << samplingName(sampling);
    EXPECT_FALSE(bitwiseEqual(a, c)) << samplingName(sampling);
  }
  // The deterministic schemes ignore the seed.
  EXPECT_TRUE(bitwiseEqual(makeSphere(500, Sampling::kFibonacci, 1), makeSphere(500, Sampling::kFibonacci, 2)));
  EXPECT_TRUE(bitwiseEqual(makeSphere(500, Sampling::kNonUniform, 1), makeSphere(500, Sampling::kNonUniform, 2)));
}

TEST(SyntheticShapes, SphereRandomFirstValuesArePinned)
{
  // mt19937_64 with seed 1 and our 53-bit conversion: z_0 = 2 u_0 - 1 with u_0 = (first >> 11) 2^-53.
  // The standard fixes mt19937_64's sequence, so this holds on every platform.
  std::mt19937_64 g(1);
  const double u0 = static_cast<double>(g() >> 11) * 0x1.0p-53;
  const ShapeSample s = makeSphere(1, Sampling::kRandom, 1);
  EXPECT_NEAR(s.cloud[0].z, 2 * u0 - 1, 1e-7);
  EXPECT_NEAR(std::cos(s.uv(0, 0)), 2 * u0 - 1, 1e-15);
}

TEST(SyntheticShapes, NonUniformSphereHemisphereCounts)
{
  const ShapeSample s = makeSphere(2475, Sampling::kNonUniform);
  ASSERT_EQ(s.cloud.size(), 2475u);
  const std::size_t n_upper = 1856; // round(0.75 * 2475) = round(1856.25)
  for (std::size_t i = 0; i < s.cloud.size(); ++i) {
    if (i < n_upper)
      EXPECT_GT(s.cloud[i].z, 0.0f) << i;
    else
      EXPECT_LT(s.cloud[i].z, 0.0f) << i;
  }
  // Each hemisphere is quasi-uniform: the cap z > 0.5 holds half of the upper points
  // (area of the cap z > h is 2 pi (1 - h)), within a couple of points.
  int cap = 0;
  for (std::size_t i = 0; i < n_upper; ++i)
    cap += s.cloud[i].z > 0.5f;
  EXPECT_NEAR(cap, n_upper / 2.0, 2.0);
  // Odd sizes: n_upper = round(0.75 n), the rest below.
  const ShapeSample t = makeSphere(10, Sampling::kNonUniform);
  int up = 0;
  for (const auto& p : t.cloud)
    up += p.z > 0;
  EXPECT_EQ(up, 8); // round(7.5) = 8
}

TEST(SyntheticShapes, FibonacciSphereIsQuasiUniform)
{
  const std::size_t n = 4000;
  const ShapeSample s = makeSphere(n, Sampling::kFibonacci);
  // Caps of every height hold their area fraction to within a point or two.
  for (double h : {-0.8, -0.3, 0.0, 0.25, 0.9}) {
    int c = 0;
    for (const auto& p : s.cloud)
      c += p.z > h;
    EXPECT_NEAR(c, n * (1 - h) / 2, 2.0) << h;
  }
  // Wedges of azimuth, too (to about 1 %).
  int wedge = 0;
  for (std::size_t i = 0; i < n; ++i)
    wedge += s.uv(1, i) < kPi / 2;
  EXPECT_NEAR(wedge, n / 4.0, 0.01 * n);
}

TEST(SyntheticShapes, BlueNoiseHasMinimumSeparation)
{
  const std::size_t n = 2000;
  const double blue = minSeparation(makeSphere(n, Sampling::kBlueNoise, 5)) * std::sqrt(double(n));
  const double random = minSeparation(makeSphere(n, Sampling::kRandom, 5)) * std::sqrt(double(n));
  const double hex = std::sqrt(8 * kPi / std::sqrt(3.0)); // hexagonal spacing * sqrt(n), unit sphere
  EXPECT_GT(blue, 0.6 * hex);
  EXPECT_LT(blue, hex);
  EXPECT_LT(random, 0.2 * hex); // i.i.d. points come close to each other
  const double torus = minSeparation(makeTorus(n, Sampling::kBlueNoise, 5)) * std::sqrt(double(n));
  const double torus_hex = std::sqrt(2 * 4 * kPi * kPi * 0.35 / std::sqrt(3.0));
  EXPECT_GT(torus, 0.6 * torus_hex);
}

TEST(SyntheticShapes, CylinderIsThePapersGrid)
{
  const ShapeSample s = makeCylinder();
  expectWellFormed(s, 90300);
  for (int k = 0; k < 301; ++k)
    for (int i = 0; i < 300; ++i) {
      const std::size_t idx = static_cast<std::size_t>(k) * 300 + i;
      const Eigen::Vector3d p = pos(s, idx), q = nrm(s, idx);
      const double alpha = 2 * kPi * i / 300.0, v = 4.0 * k / 300.0;
      EXPECT_NEAR(std::hypot(p.x(), p.y()), 1.0, kTol);
      EXPECT_NEAR(p.z(), v, 4 * kTol);
      EXPECT_NEAR(s.uv(0, idx), alpha, 1e-12);
      EXPECT_NEAR(s.uv(1, idx), v, 1e-12);
      EXPECT_NEAR(q.z(), 0.0, kTol); // orthogonal to the axis (a surface tangent)
      EXPECT_NEAR((Eigen::Vector3d(p.x(), p.y(), 0) - q).norm(), 0.0, 2 * kTol);
    }
  EXPECT_EQ(s.cloud[0].z, 0.0f);
  EXPECT_EQ(s.cloud[90299].z, 4.0f);
  const ShapeSample t = makeCylinder(10, 5, 2.0, 1.0);
  ASSERT_EQ(t.cloud.size(), 50u);
  EXPECT_NEAR(std::hypot(t.cloud[13].x, t.cloud[13].y), 2.0, kTol);
}

TEST(SyntheticShapes, TorusOnSurfaceAreaUniform)
{
  const double R = 1.0, r = 0.35;
  for (Sampling sampling : kAllSamplings) {
    SCOPED_TRACE(samplingName(sampling));
    const std::size_t n = 3000;
    const ShapeSample s = makeTorus(n, sampling, 9, R, r);
    expectWellFormed(s, n);
    int outer = 0;
    for (std::size_t i = 0; i < n; ++i) {
      const Eigen::Vector3d p = pos(s, i), q = nrm(s, i);
      const double rho = std::hypot(p.x(), p.y());
      // Implicit equation (rho - R)^2 + z^2 = r^2, as a distance.
      EXPECT_NEAR(std::hypot(rho - R, p.z()), r, kTol);
      // Normal = (p - nearest point of the core circle) / r.
      const Eigen::Vector3d core(R * p.x() / rho, R * p.y() / rho, 0.0);
      EXPECT_NEAR(((p - core) / r - q).norm(), 0.0, 1e-5);
      const double u = s.uv(0, i), v = s.uv(1, i);
      const Eigen::Vector3d e((R + r * std::cos(v)) * std::cos(u), (R + r * std::cos(v)) * std::sin(u), r * std::sin(v));
      EXPECT_NEAR((e - p).norm(), 0.0, kTol);
      outer += std::cos(v) > 0;
    }
    // Area fraction of the outer half (cos v > 0): (pi R + 2 r) / (2 pi R).
    const double expected = (kPi * R + 2 * r) / (2 * kPi * R);
    EXPECT_NEAR(outer / double(n), expected, sampling == Sampling::kRandom ? 0.03 : 0.01);
  }
  // Non-uniform: exactly round(0.75 n) points on the half u in [0, pi).
  const ShapeSample s = makeTorus(1001, Sampling::kNonUniform);
  int half = 0;
  for (Eigen::Index i = 0; i < s.uv.cols(); ++i)
    half += s.uv(0, i) < kPi;
  EXPECT_EQ(half, 751);
  EXPECT_TRUE(bitwiseEqual(makeTorus(300, Sampling::kRandom, 4), makeTorus(300, Sampling::kRandom, 4)));
  EXPECT_FALSE(bitwiseEqual(makeTorus(300, Sampling::kRandom, 4), makeTorus(300, Sampling::kRandom, 5)));
}

TEST(SyntheticShapes, EightImplicitGradientAndTopology)
{
  // Analytic gradient against central differences.
  for (const Eigen::Vector3d& p : {Eigen::Vector3d(0.3, 0.2, 0.1), Eigen::Vector3d(-1.1, 0.4, -0.2),
                                  Eigen::Vector3d(0.7, 0.5, 0.3)}) {
    Eigen::Vector3d g;
    eightImplicit(p, &g);
    for (int k = 0; k < 3; ++k) {
      Eigen::Vector3d h = Eigen::Vector3d::Zero();
      h[k] = 1e-6;
      const double fd = (eightImplicit(p + h) - eightImplicit(p - h)) / 2e-6;
      EXPECT_NEAR(g[k], fd, 1e-6);
    }
  }
  // Inside at the centre of the bridge, outside everywhere on the vertical lines through the
  // two hole centres (the two holes), outside beyond the outer ellipse.
  EXPECT_LT(eightImplicit(Eigen::Vector3d(0, 0, 0)), 0.0);
  for (double z = -1.0; z <= 1.0; z += 0.05) {
    EXPECT_GT(eightImplicit(Eigen::Vector3d(0.7, 0, z)), 0.0);
    EXPECT_GT(eightImplicit(Eigen::Vector3d(-0.7, 0, z)), 0.0);
  }
  EXPECT_GT(eightImplicit(Eigen::Vector3d(1.7, 0, 0)), 0.0);
  EXPECT_GT(eightImplicit(Eigen::Vector3d(0, 1.0, 0)), 0.0);
}

TEST(SyntheticShapes, EightOnSurfaceWithDensityRatio)
{
  for (double ratio : {1.0, 3.0, 10.0, 0.1}) {
    const std::size_t n = 3000;
    const ShapeSample s = makeEight(n, ratio, 2);
    expectWellFormed(s, n);
    int right = 0;
    for (std::size_t i = 0; i < n; ++i) {
      const Eigen::Vector3d p = pos(s, i);
      Eigen::Vector3d g;
      const double f = eightImplicit(p, &g);
      EXPECT_LT(std::abs(f) / g.norm(), kTol) << i; // first-order distance to the surface
      EXPECT_NEAR((g.normalized() - nrm(s, i)).norm(), 0.0, 1e-5) << i;
      EXPECT_NEAR(s.uv(0, i), s.cloud[i].x, kTol);
      right += p.x() >= 0;
    }
    // The two handles have equal areas: points split as ratio : 1 (blue noise: approximately;
    // measured within 0.003 of the fraction at 3,000 and 20,000 points, ratios 0.1 to 10. Before
    // the candidates were thinned by the target density, a ratio of 3 gave 0.72 instead of 0.75).
    const double expected = ratio / (1 + ratio);
    EXPECT_NEAR(right / double(n), expected, 0.01) << ratio;
  }
  EXPECT_TRUE(bitwiseEqual(makeEight(400, 2.0, 8), makeEight(400, 2.0, 8)));
  EXPECT_FALSE(bitwiseEqual(makeEight(400, 2.0, 8), makeEight(400, 2.0, 9)));
}

namespace {

/// Gaussian curvature of the implicit surface F = 0 at p: grad^T adj(Hess) grad / |grad|^4
/// (Hessian by central differences of the analytic gradient).
double
eightGaussianCurvature(const Eigen::Vector3d& p)
{
  Eigen::Vector3d g;
  eightImplicit(p, &g);
  Eigen::Matrix3d H;
  const double h = 1e-5;
  for (int k = 0; k < 3; ++k) {
    Eigen::Vector3d e = Eigen::Vector3d::Zero(), gp, gm;
    e[k] = h;
    eightImplicit(p + e, &gp);
    eightImplicit(p - e, &gm);
    H.col(k) = (gp - gm) / (2 * h);
  }
  H = 0.5 * (H + H.transpose()).eval();
  Eigen::Matrix3d adj;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      const int i1 = (i + 1) % 3, i2 = (i + 2) % 3, j1 = (j + 1) % 3, j2 = (j + 2) % 3;
      adj(j, i) = H(i1, j1) * H(i2, j2) - H(i1, j2) * H(i2, j1);
    }
  return g.dot(adj * g) / std::pow(g.squaredNorm(), 2);
}

} // namespace

TEST(SyntheticShapes, EightIsGenusTwoByGaussBonnet)
{
  // Integral of K dA = 2 pi chi = -4 pi for genus 2. The samples are area-uniform, so the integral
  // is area * mean K; the area comes from the volume of a thin shell |F| / |grad F| < tau
  // (Monte Carlo, 2 tau area). Genus 1 would give 0, genus 3 -8 pi.
  const std::size_t n = 5000;
  const ShapeSample s = makeEight(n, 1.0, 1);
  ASSERT_EQ(s.cloud.size(), n);
  double sum_k = 0;
  for (std::size_t i = 0; i < n; ++i)
    sum_k += eightGaussianCurvature(pos(s, i));
  std::mt19937_64 g(5);
  auto u = [&]() { return 2.0 * static_cast<double>(g() >> 11) * 0x1.0p-53 - 1.0; };
  const double tau = 0.005, bx = 1.7, by = 1.0, bz = 0.7;
  const std::size_t trials = 3000000;
  std::size_t in = 0;
  for (std::size_t i = 0; i < trials; ++i) {
    Eigen::Vector3d grad;
    const double f = eightImplicit(Eigen::Vector3d(bx * u(), by * u(), bz * u()), &grad);
    in += std::abs(f) < tau * grad.norm();
  }
  const double area = 8 * bx * by * bz * static_cast<double>(in) / trials / (2 * tau);
  EXPECT_NEAR(area * sum_k / n, -4 * kPi, 0.05 * 4 * kPi) << "area " << area;
}

TEST(SyntheticShapes, FlatSquare)
{
  const ShapeSample s = makeSquare();
  expectWellFormed(s, 101 * 101);
  for (int k = 0; k < 101; ++k)
    for (int i = 0; i < 101; ++i) {
      const std::size_t idx = static_cast<std::size_t>(k) * 101 + i;
      EXPECT_NEAR(s.cloud[idx].x, i / 100.0, kTol);
      EXPECT_NEAR(s.cloud[idx].y, k / 100.0, kTol);
      EXPECT_EQ(s.cloud[idx].z, 0.0f);
      EXPECT_EQ(s.cloud[idx].normal_z, 1.0f);
      EXPECT_EQ(s.uv(0, idx), i / 100.0);
      EXPECT_EQ(s.uv(1, idx), k / 100.0);
    }
}

TEST(SyntheticShapes, FoldedSquareIsIsometric)
{
  for (double angle : {30.0, 70.0, 120.0, -45.0}) {
    SCOPED_TRACE(angle);
    const int m = 41;
    const ShapeSample s = makeSquare(m, angle);
    expectWellFormed(s, static_cast<std::size_t>(m) * m);
    const double th = angle * kPi / 180;
    const Eigen::Vector3d n_low(0, 0, 1), n_high(0, -std::sin(th), std::cos(th));
    // Face normals differ by the fold angle.
    EXPECT_NEAR(std::acos(n_low.dot(n_high)), std::abs(th), 1e-12);
    for (std::size_t i = 0; i < s.cloud.size(); ++i) {
      const double vi = s.uv(1, i);
      const Eigen::Vector3d p = pos(s, i), q = nrm(s, i);
      const Eigen::Vector3d on_line(p.x(), 0.5, 0.0);
      if (vi < 0.5) {
        EXPECT_NEAR((q - n_low).norm(), 0.0, kTol);
        EXPECT_NEAR(p.z(), 0.0, kTol);
      }
      else if (vi > 0.5) {
        EXPECT_NEAR((q - n_high).norm(), 0.0, kTol);
        EXPECT_NEAR((p - on_line).dot(q), 0.0, kTol); // on the rotated face's plane
      }
      else {
        // Fold line: the bisector normal, at equal angles to both faces.
        EXPECT_NEAR(q.dot(n_low), q.dot(n_high), kTol);
        EXPECT_NEAR(p.z(), 0.0, kTol);
      }
      // Distances within a face equal distances in (u, v): the fold is an isometry.
      for (std::size_t j = i + 1; j < s.cloud.size(); j += 7) {
        const double vj = s.uv(1, j);
        const bool same_face = (vi <= 0.5 && vj <= 0.5) || (vi >= 0.5 && vj >= 0.5);
        if (!same_face)
          continue;
        EXPECT_NEAR((pos(s, j) - p).norm(), (s.uv.col(j) - s.uv.col(i)).norm(), 2 * kTol);
      }
    }
    // Geodesic across the fold: |p_i - f| + |f - p_j| along the straight uv path equals the uv
    // distance (the path through the fold line point where the uv segment crosses v = 0.5).
    const std::size_t a = 5 * m + 3, b = (m - 4) * m + 30;
    const Eigen::Vector2d ua = s.uv.col(a), ub = s.uv.col(b);
    const double t = (0.5 - ua.y()) / (ub.y() - ua.y());
    const Eigen::Vector2d uf = ua + t * (ub - ua);
    const Eigen::Vector3d f(uf.x(), 0.5, 0.0);
    EXPECT_NEAR((pos(s, a) - f).norm() + (f - pos(s, b)).norm(), (ub - ua).norm(), 4 * kTol);
  }
  // Even n_side: no point on the fold line, still isometric by face.
  const ShapeSample e = makeSquare(10, 70);
  EXPECT_EQ(e.cloud.size(), 100u);
}

TEST(SyntheticShapes, NoisySphere)
{
  const std::size_t n = 5000;
  const ShapeSample clean = makeNoisySphere(n, 0.0, 3);
  const ShapeSample fib = makeSphere(n, Sampling::kFibonacci);
  EXPECT_TRUE(bitwiseEqual(clean, fib));
  const ShapeSample noisy = makeNoisySphere(n, 0.05, 3);
  const ShapeSample one = makeNoisySphere(n, 0.05, 3, true);
  expectWellFormed(noisy, n);
  double sum = 0, sum2 = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Vector3d p = pos(noisy, i);
    const double r = p.norm();
    sum += r;
    sum2 += (r - 1) * (r - 1);
    // Normals are the unit sphere's: the direction of the point.
    EXPECT_NEAR((p / r - nrm(noisy, i)).norm(), 0.0, 2 * kTol);
    EXPECT_EQ(nrm(noisy, i), nrm(fib, i));
    // One-sided: x >= 0 untouched, x < 0 the same noise as the two-sided cloud.
    const Eigen::Vector3d po = pos(one, i);
    if (nrm(fib, i).x() >= 0)
      EXPECT_NEAR(po.norm(), 1.0, kTol);
    else
      EXPECT_EQ(po, p);
  }
  EXPECT_NEAR(sum / n, 1.0, 0.005);              // mean radius 1 (std error 0.0007)
  EXPECT_NEAR(std::sqrt(sum2 / n), 0.05, 0.005); // standard deviation = amplitude
  EXPECT_TRUE(bitwiseEqual(noisy, makeNoisySphere(n, 0.05, 3)));
  EXPECT_FALSE(bitwiseEqual(noisy, makeNoisySphere(n, 0.05, 4)));
}

TEST(SyntheticShapes, InvalidArgumentsGiveEmptySamples)
{
  EXPECT_EQ(makeSphere(10, Sampling::kRandom, 1, -1.0).cloud.size(), 0u);
  EXPECT_EQ(makeSphere(10, Sampling::kRandom, 1, std::nan("")).cloud.size(), 0u);
  EXPECT_EQ(makeSphere(kMaxSyntheticPoints + 1, Sampling::kFibonacci).cloud.size(), 0u);
  EXPECT_EQ(makeSphere(0, Sampling::kBlueNoise).cloud.size(), 0u);
  EXPECT_EQ(makeCylinder(2, 10).cloud.size(), 0u);
  EXPECT_EQ(makeCylinder(10, 1).cloud.size(), 0u);
  EXPECT_EQ(makeCylinder(10, 10, 0.0).cloud.size(), 0u);
  EXPECT_EQ(makeTorus(10, Sampling::kFibonacci, 1, 0.3, 0.5).cloud.size(), 0u);
  EXPECT_EQ(makeTorus(10, Sampling::kFibonacci, 1, 1.0, 0.0).cloud.size(), 0u);
  EXPECT_EQ(makeEight(10, 0.0).cloud.size(), 0u);
  EXPECT_EQ(makeEight(10, 1000.0).cloud.size(), 0u);
  EXPECT_EQ(makeEight(0).cloud.size(), 0u);
  EXPECT_EQ(makeSquare(1).cloud.size(), 0u);
  EXPECT_EQ(makeSquare(11, 180.0).cloud.size(), 0u);
  EXPECT_EQ(makeSquare(11, std::nan("")).cloud.size(), 0u);
  EXPECT_EQ(makeNoisySphere(10, -0.1).cloud.size(), 0u);
  EXPECT_EQ(makeNoisySphere(10, 0.1).uv.cols(), 10);
  EXPECT_EQ(makeSphere(kMaxSyntheticPoints + 1, Sampling::kFibonacci).uv.cols(), 0);
}
