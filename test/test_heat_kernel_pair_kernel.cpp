/*
 * Tests of the heat-kernel operator's pair kernel (src/heat_kernel_pair_kernel.h): the weights'
 * exponential against long double, the compaction of the statuses against a plain filter, and
 * the classification and the weights against the scalar formulas the header states, including
 * their symmetry in the two points bit for bit (what keeps S exactly symmetric).
 */
#include "heat_kernel_pair_kernel.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <random>
#include <vector>

using namespace pcl_pbmh::detail;

namespace {

/// |y - exact| in units of the last place of the exact value (2^-1074 among the subnormals).
double
ulpError(double y, long double exact)
{
  const double rounded = static_cast<double>(exact);
  const double ulp = rounded == 0.0 ? std::numeric_limits<double>::denorm_min()
                                    : std::nextafter(rounded, std::numeric_limits<double>::infinity()) - rounded;
  return static_cast<double>(std::fabs(static_cast<long double>(y) - exact) / static_cast<long double>(ulp));
}

std::vector<double>
expOf(const std::vector<double>& x)
{
  std::vector<double> y(x.size());
  expOfNonPositive(x.data(), static_cast<int>(x.size()), y.data());
  return y;
}

} // namespace

TEST(ExpOfNonPositive, WithinOneUlpOverTheWholeRange)
{
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> wide(-745.0, 0.0), exponent(-30.0, 1.0);
  std::vector<double> x;
  for (int i = 0; i < 1000000; ++i)
    x.push_back(wide(rng));
  for (int i = 0; i < 200000; ++i) // small magnitudes, where e^x is near 1
    x.push_back(-std::pow(10.0, exponent(rng)));
  for (double v = -745.0; v <= -700.0; v += 0.01) // the subnormal results
    x.push_back(v);
  // Arguments near the reduction's boundaries, multiples of ln(2) / 2.
  for (int n = 1; n < 2150; ++n)
    for (const double d : {-1e-9, 0.0, 1e-9})
      x.push_back(-0.5 * n * std::log(2.0) + d);
  const std::vector<double> y = expOf(x);
  double worst = 0.0;
  double worst_x = 0.0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    if (x[i] > 0.0)
      continue;
    const double e = ulpError(y[i], std::exp(static_cast<long double>(x[i])));
    if (e > worst) {
      worst = e;
      worst_x = x[i];
    }
  }
  EXPECT_LE(worst, 1.0) << "at x = " << worst_x;
}

TEST(ExpOfNonPositive, EdgesOfTheDomain)
{
  const double inf = std::numeric_limits<double>::infinity();
  const std::vector<double> x = {0.0, -0.0, 1.0, -1e-300, -746.0, -1e10, -inf};
  const std::vector<double> y = expOf(x);
  EXPECT_EQ(1.0, y[0]);
  EXPECT_EQ(1.0, y[1]);
  EXPECT_EQ(1.0, y[2]); // positive arguments are taken as 0 (documented)
  EXPECT_EQ(1.0, y[3]);
  EXPECT_EQ(0.0, y[4]);
  EXPECT_EQ(0.0, y[5]);
  EXPECT_EQ(0.0, y[6]);
  // Monotone across a reduction boundary and in the subnormals.
  const std::vector<double> ladder = expOf({-0.5 * std::log(2.0) - 1e-15, -0.5 * std::log(2.0), -740.0, -739.99});
  EXPECT_LE(ladder[0], ladder[1]);
  EXPECT_LT(ladder[2], ladder[3]);
  EXPECT_GT(ladder[2], 0.0);
}

TEST(CompactHits, MatchesAPlainFilterForEveryRangeAndDensity)
{
  std::mt19937 rng(5);
  for (const double density : {0.0, 0.05, 0.3, 0.9, 1.0}) {
    std::bernoulli_distribution hit(density);
    std::vector<std::int64_t> status(300 + 8, kPairNotCoupled);
    for (int k = 0; k < 300; ++k)
      status[k] = hit(rng) ? (k % 3 == 0 ? kPairUndecided : kPairCoupled) : kPairNotCoupled;
    for (int begin = 0; begin < 20; begin += 3)
      for (int end = begin; end <= 300; end += 7) {
        std::vector<int> expected;
        for (int k = begin; k < end; ++k)
          if (status[k] != kPairNotCoupled)
            expected.push_back(k);
        std::vector<int> hits(end - begin + 8, -1);
        const int n = compactHits(status.data(), begin, end, hits.data());
        ASSERT_EQ(static_cast<int>(expected.size()), n) << density << " " << begin << " " << end;
        for (int p = 0; p < n; ++p)
          ASSERT_EQ(expected[p], hits[p]) << density << " " << begin << " " << end << " " << p;
      }
  }
}

namespace {

/// Random points near a plane z = 0 with normals near +-z, and a rule with every switch set.
struct PairFixture
{
  int m = 0;
  std::vector<double> x, y, z, nx, ny, nz, noise, rho, area;
  HeatKernelPairRule rule;

  PairFixture(int count, bool local, bool sheet, bool noisy, unsigned seed) : m(count)
  {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> u(-1.0, 1.0), pos(0.5, 2.0);
    const double nan = std::numeric_limits<double>::quiet_NaN();
    for (int k = 0; k < m + 8; ++k) {
      const bool pad = k >= m;
      x.push_back(pad ? nan : u(rng));
      y.push_back(pad ? nan : u(rng));
      z.push_back(pad ? nan : 0.05 * u(rng));
      double a = 0.1 * u(rng), b = 0.1 * u(rng), c = (k % 5 == 0 ? -1.0 : 1.0);
      const double len = std::sqrt(a * a + b * b + c * c);
      nx.push_back(a / len);
      ny.push_back(b / len);
      nz.push_back(c / len);
      noise.push_back(0.01 * pos(rng));
      rho.push_back(pos(rng));
      area.push_back(0.01 * pos(rng));
    }
    rule.grid_r2 = 0.8;
    rule.local = local;
    rule.delta2 = 0.3;
    rule.sheet = sheet;
    rule.has_noise = sheet && noisy;
    rule.slack = std::sin(2.0 * M_PI / 180.0);
    rule.margin = 8.0 * std::numeric_limits<double>::epsilon() * 1.2;
    rule.t = 0.02;
    rule.correction = 1.01;
    rule.scale = rule.correction / (4.0 * M_PI * rule.t * rule.t);
    rule.inv4t = 1.0 / (4.0 * rule.t);
  }

  PairCandidates
  candidates() const
  {
    PairCandidates c;
    c.x = x.data();
    c.y = y.data();
    c.z = z.data();
    c.nx = nx.data();
    c.ny = ny.data();
    c.nz = nz.data();
    c.noise = noise.data();
    c.rho = rho.data();
    c.area = area.data();
    return c;
  }

  PairQuery
  query(int k) const
  {
    return PairQuery{x[k], y[k], z[k], nx[k], ny[k], nz[k], noise[k], rho[k], area[k]};
  }

  /// The header's formulas, one pair at a time.
  std::int64_t
  expectedStatus(int q, int k) const
  {
    const double ex = x[q] - x[k], ey = y[q] - y[k], ez = z[q] - z[k];
    const double d2 = ex * ex + ey * ey + ez * ez;
    if (!(d2 <= rule.grid_r2))
      return kPairNotCoupled;
    if (rule.local && d2 > rule.delta2 * (0.5 * (rho[q] + rho[k])))
      return kPairNotCoupled;
    if (!rule.sheet)
      return kPairCoupled;
    const double oi = std::abs(nx[q] * ex + ny[q] * ey + nz[q] * ez);
    const double oj = std::abs(nx[k] * ex + ny[k] * ey + nz[k] * ez);
    const double root = std::sqrt(d2);
    const double allowance = rule.has_noise ? 3.0 * std::max(noise[q], noise[k]) : 0.0;
    return std::max(oi, oj) + rule.margin * root <= root * rule.slack + allowance ? kPairCoupled : kPairUndecided;
  }
};

bool
sameBits(double a, double b)
{
  return std::memcmp(&a, &b, sizeof a) == 0;
}

} // namespace

TEST(ClassifyPairs, TheHeadersFormulasSymmetricBitForBitForEverySwitch)
{
  for (const bool local : {false, true})
    for (const bool sheet : {false, true})
      for (const bool noisy : {false, true}) {
        const PairFixture f(203, local, sheet, noisy, 17);
        const PairCandidates c = f.candidates();
        std::vector<std::vector<std::int64_t>> status(f.m, std::vector<std::int64_t>(f.m + 8));
        std::vector<std::vector<double>> d2(f.m, std::vector<double>(f.m + 8));
        int coupled = 0, undecided = 0;
        for (int q = 0; q < f.m; ++q) {
          classifyPairs(f.rule, f.query(q), c, 0, f.m, d2[q].data(), status[q].data());
          for (int k = 0; k < f.m; ++k) {
            ASSERT_EQ(f.expectedStatus(q, k), status[q][k]) << q << " " << k;
            coupled += status[q][k] == kPairCoupled;
            undecided += status[q][k] == kPairUndecided;
          }
        }
        // The fixture exercises every outcome where the rule allows it.
        EXPECT_GT(coupled, f.m);
        EXPECT_LT(coupled, f.m * f.m);
        if (sheet) {
          EXPECT_GT(undecided, 0);
        }
        // A range that starts mid-block and ends in the padding: the same statuses, and the
        // padded (NaN) lanes are never coupled.
        std::vector<double> d2_part(f.m + 8);
        std::vector<std::int64_t> part(f.m + 8, -1);
        classifyPairs(f.rule, f.query(7), c, 5, f.m + 3, d2_part.data(), part.data());
        for (int k = 5; k < f.m; ++k)
          EXPECT_EQ(status[7][k], part[k]) << k;
        for (int k = f.m; k < f.m + 3; ++k)
          EXPECT_EQ(kPairNotCoupled, part[k]) << k;
        // Symmetry of statuses, distances and weights.
        for (int q = 0; q < f.m; ++q)
          for (int k = 0; k < q; ++k) {
            ASSERT_EQ(status[q][k], status[k][q]) << q << " " << k;
            ASSERT_TRUE(sameBits(d2[q][k], d2[k][q])) << q << " " << k;
            if (status[q][k] == kPairNotCoupled)
              continue;
            double w_qk = 0.0, w_kq = 0.0;
            pairWeights(f.rule, f.query(q), c, d2[q].data(), &k, 1, &w_qk);
            pairWeights(f.rule, f.query(k), c, d2[k].data(), &q, 1, &w_kq);
            ASSERT_TRUE(sameBits(w_qk, w_kq)) << q << " " << k;
          }
      }
}

TEST(PairWeights, TheHeatKernelWithinAnUlpOrTwoInBlocksAndTails)
{
  for (const bool local : {false, true}) {
    const PairFixture f(150, local, true, true, 23);
    const PairCandidates c = f.candidates();
    std::vector<double> d2(f.m + 8);
    std::vector<std::int64_t> status(f.m + 8);
    classifyPairs(f.rule, f.query(0), c, 0, f.m, d2.data(), status.data());
    std::vector<int> pairs(f.m);
    for (int k = 0; k < f.m; ++k)
      pairs[k] = (k * 37) % f.m; // any order, any count
    for (const int n : {0, 1, 7, 8, 9, 150}) {
      std::vector<double> w(n + 1, -1.0);
      pairWeights(f.rule, f.query(0), c, d2.data(), pairs.data(), n, w.data());
      for (int p = 0; p < n; ++p) {
        const int k = pairs[p];
        const double t = local ? f.rule.t * 0.5 * (f.rho[0] + f.rho[k]) : f.rule.t;
        const long double expected = static_cast<long double>(f.area[0]) * f.area[k] * f.rule.correction /
                                     (4.0L * M_PI * t * t) * std::exp(-static_cast<long double>(d2[k]) / (4.0L * t));
        EXPECT_NEAR(w[p], static_cast<double>(expected), 1e-14 * static_cast<double>(expected)) << n << " " << p;
      }
      EXPECT_EQ(-1.0, w[n]) << "wrote past n = " << n;
    }
  }
}
