/*
 * pcl_pbmh (internal): the heat-kernel operator's pair kernel (heat_kernel_pair_kernel.h): plain
 * loops that GCC vectorises (-O3) in each clone of PCL_PBMH_SIMD_CLONES. Compiled with
 * -ffp-contract=off, -fno-math-errno and -fno-trapping-math (see CMakeLists.txt): no fused
 * multiply-adds, so the vector lanes, the scalar remainders and every clone give the same bits;
 * a vector square root; and vector selects for the compares (the exp's clamp) in every clone.
 */
#include "heat_kernel_pair_kernel.h"
#include "simd_lanes.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__)
#include <immintrin.h>
#endif

namespace pcl_pbmh {
namespace detail {
namespace {

/// 1 / k! rounded to double.
constexpr double
inverseFactorial(int k)
{
  double f = 1.0;
  for (int i = 2; i <= k; ++i)
    f *= i;
  return 1.0 / f;
}

std::int64_t
bitsOf(double v)
{
  std::int64_t b;
  std::memcpy(&b, &v, sizeof b);
  return b;
}

double
doubleOf(std::int64_t b)
{
  double v;
  std::memcpy(&v, &b, sizeof v);
  return v;
}

/// exp(x) for x <= 0 (see expOfNonPositive in the header). Plain arithmetic and bit operations,
/// so that the loops calling it vectorise.
[[gnu::always_inline]] inline double
expNonPositive(double x)
{
  // Below -745.2 exp rounds to 0; the clamp keeps the exponent arithmetic in range.
  x = x < -745.2 ? -745.2 : x;
  x = x > 0.0 ? 0.0 : x;
  // n = nearest integer to x / ln 2, by adding 1.5 * 2^52 (the sum's last bits are n).
  const double shifter = 0x1.8p52;
  const double shifted = x * 0x1.71547652b82fep0 + shifter; // log2(e)
  const double n = shifted - shifter;
  // r = x - n ln 2 in two steps (Cody-Waite): ln2_hi has 32 significant bits, so n ln2_hi is
  // exact for |n| <= 1075; |r| <= ln(2) / 2 + tiny.
  const double r = (x - n * 0x1.62e42feep-1) - n * 0x1.a39ef35793c76p-33;
  // e^r = 1 + r + r^2 p(r), p = sum_{k=2..13} r^(k-2) / k!: the first omitted term, r^14 / 14!,
  // is below 5e-18, a twentieth of an ulp of the result.
  double p = inverseFactorial(13);
  p = p * r + inverseFactorial(12);
  p = p * r + inverseFactorial(11);
  p = p * r + inverseFactorial(10);
  p = p * r + inverseFactorial(9);
  p = p * r + inverseFactorial(8);
  p = p * r + inverseFactorial(7);
  p = p * r + inverseFactorial(6);
  p = p * r + inverseFactorial(5);
  p = p * r + inverseFactorial(4);
  p = p * r + inverseFactorial(3);
  p = p * r + inverseFactorial(2);
  const double er = 1.0 + (r + (r * r) * p);
  // 2^n as two factors 2^n1 2^n2 with n1 = -floor(-n / 2) (n <= 0: a logical shift), both normal
  // for n >= -1075: the first product is exact, the second rounds once (into the subnormals where
  // the result lies there).
  const std::int64_t ni = bitsOf(shifted) - bitsOf(shifter);
  const std::int64_t n1 = -static_cast<std::int64_t>(static_cast<std::uint64_t>(-ni) >> 1);
  const std::int64_t n2 = ni - n1;
  return (er * doubleOf((n1 + 1023) << 52)) * doubleOf((n2 + 1023) << 52);
}

/// classifyPairs for one combination of the rule's switches (resolved once per call).
template <bool Local, bool Sheet, bool Noise>
[[gnu::always_inline]] inline void
classifyRange(const HeatKernelPairRule& rule, const PairQuery& q, const PairCandidates& c, int begin, int end,
              double* __restrict d2_out, std::int64_t* __restrict status)
{
  const double* __restrict x = c.x;
  const double* __restrict y = c.y;
  const double* __restrict z = c.z;
  const double* __restrict nx = c.nx;
  const double* __restrict ny = c.ny;
  const double* __restrict nz = c.nz;
  const double* __restrict noise = c.noise;
  const double* __restrict rho = c.rho;
  const double qx = q.x, qy = q.y, qz = q.z, r2 = rule.grid_r2, delta2 = rule.delta2;
  const double slack = rule.slack, margin = rule.margin;
  for (int k = begin; k < end; ++k) {
    const double ex = qx - x[k];
    const double ey = qy - y[k];
    const double ez = qz - z[k];
    const double d2 = ex * ex + ey * ey + ez * ez;
    d2_out[k] = d2;
    bool in = d2 <= r2;
    if (Local) // the negation of the pair cutoff d2 > delta^2 (0.5 (rho_i + rho_j))
      in = in && d2 <= delta2 * (0.5 * (q.rho + rho[k]));
    std::int64_t st = kPairCoupled;
    if (Sheet) {
      const double oi = std::abs(q.nx * ex + q.ny * ey + q.nz * ez);
      const double oj = std::abs(nx[k] * ex + ny[k] * ey + nz[k] * ez);
      const double root = std::sqrt(d2);
      const double allowance = Noise ? 3.0 * std::max(q.noise, noise[k]) : 0.0;
      st = std::max(oi, oj) + margin * root <= root * slack + allowance ? kPairCoupled : kPairUndecided;
    }
    status[k] = in ? st : kPairNotCoupled;
  }
}

template <bool Local>
[[gnu::always_inline]] inline void
weightRange(const HeatKernelPairRule& rule, const PairQuery& q, const PairCandidates& c,
            const double* __restrict d2, const int* __restrict pairs, int n, double* __restrict w)
{
  const double* __restrict area = c.area;
  const double* __restrict rho = c.rho;
  const double area_q = q.area, scale = rule.scale, inv4t = rule.inv4t;
  for (int p = 0; p < n; ++p) {
    const int k = pairs[p];
    if (!Local) {
      w[p] = (area_q * area[k]) * (scale * expNonPositive(-d2[k] * inv4t));
    }
    else {
      const double t = rule.t * (0.5 * (q.rho + rho[k]));
      w[p] = (area_q * area[k]) * (rule.correction / (4.0 * M_PI * t * t) * expNonPositive(-d2[k] / (4.0 * t)));
    }
  }
}

} // namespace

namespace {

/// The sheet switches for one value of Local.
template <bool Local>
[[gnu::always_inline]] inline void
classifyWithSheetSwitches(const HeatKernelPairRule& rule, const PairQuery& q, const PairCandidates& c, int begin,
                          int end, double* d2, std::int64_t* status)
{
  if (!rule.sheet)
    classifyRange<Local, false, false>(rule, q, c, begin, end, d2, status);
  else if (rule.has_noise)
    classifyRange<Local, true, true>(rule, q, c, begin, end, d2, status);
  else
    classifyRange<Local, true, false>(rule, q, c, begin, end, d2, status);
}

} // namespace

PCL_PBMH_SIMD_CLONES void
classifyPairs(const HeatKernelPairRule& rule, const PairQuery& q, const PairCandidates& c, int begin, int end,
              double* d2, std::int64_t* status)
{
  if (rule.local)
    classifyWithSheetSwitches<true>(rule, q, c, begin, end, d2, status);
  else
    classifyWithSheetSwitches<false>(rule, q, c, begin, end, d2, status);
}

namespace {

int
compactHitsScalar(const std::int64_t* status, int begin, int end, int* hits)
{
  int n = 0;
  for (int k = begin; k < end; ++k) {
    hits[n] = k;
    n += status[k] != kPairNotCoupled ? 1 : 0;
  }
  return n;
}

#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__)
#define PCL_PBMH_COMPACT_AVX512 1
/// The register form of the compress (then a full 8-lane store): on AMD Zen 4 the store form,
/// VPCOMPRESSD to memory, is microcoded and far slower.
__attribute__((target("avx512f,avx512vl,popcnt"))) int
compactHitsAvx512(const std::int64_t* status, int begin, int end, int* hits)
{
  __m256i k8 = _mm256_add_epi32(_mm256_set1_epi32(begin), _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7));
  const __m256i step = _mm256_set1_epi32(8);
  int n = 0;
  for (int k = begin; k < end; k += 8) {
    const __m512i s = _mm512_loadu_si512(status + k);
    __mmask8 in = _mm512_test_epi64_mask(s, s);
    if (end - k < 8)
      in &= static_cast<__mmask8>((1u << (end - k)) - 1u);
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(hits + n), _mm256_maskz_compress_epi32(in, k8));
    n += __builtin_popcount(in);
    k8 = _mm256_add_epi32(k8, step);
  }
  return n;
}
#endif

} // namespace

int
compactHits(const std::int64_t* status, int begin, int end, int* hits)
{
#ifdef PCL_PBMH_COMPACT_AVX512
  static const bool avx512 = __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512vl");
  if (avx512)
    return compactHitsAvx512(status, begin, end, hits);
#endif
  return compactHitsScalar(status, begin, end, hits);
}

PCL_PBMH_SIMD_CLONES void
pairWeights(const HeatKernelPairRule& rule, const PairQuery& q, const PairCandidates& c, const double* d2,
            const int* pairs, int n, double* w)
{
  if (rule.local)
    weightRange<true>(rule, q, c, d2, pairs, n, w);
  else
    weightRange<false>(rule, q, c, d2, pairs, n, w);
}

PCL_PBMH_SIMD_CLONES void
expOfNonPositive(const double* x, int n, double* y)
{
  for (int i = 0; i < n; ++i)
    y[i] = expNonPositive(x[i]);
}

} // namespace detail
} // namespace pcl_pbmh
