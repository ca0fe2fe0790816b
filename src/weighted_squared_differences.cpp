/*
 * pcl_pbmh (internal): addWeightedSquaredDifferences() (weighted_squared_differences.h), on
 * simd_lanes.h's eight-double values and compiled for several x86-64 levels.
 */
#include "weighted_squared_differences.h"
#include "simd_lanes.h"

namespace pcl_pbmh {
namespace detail {
namespace {

/// Lanes [offset, offset + 8 Vectors) of every pair: the sums and the point's own values stay in
/// registers across the pairs (one load of each partner's lanes per pair, no load or store of the
/// sums). Inlined into the clones below, so it is compiled for each one's instruction set.
template <int Vectors>
[[gnu::always_inline]] inline void
laneBlock(const double* own, const double* const* others, const double* weights, std::size_t pairs,
          std::ptrdiff_t offset, double* acc)
{
  Lanes8 sum[Vectors], mine[Vectors];
  for (int l = 0; l < Vectors; ++l) {
    sum[l] = *reinterpret_cast<const Lanes8Unaligned*>(acc + offset + 8 * l);
    mine[l] = *reinterpret_cast<const Lanes8Unaligned*>(own + offset + 8 * l);
  }
  for (std::size_t p = 0; p < pairs; ++p) {
    const double w = weights[p];
    const double* other = others[p] + offset;
    for (int l = 0; l < Vectors; ++l) {
      const Lanes8 e = mine[l] - *reinterpret_cast<const Lanes8Unaligned*>(other + 8 * l);
      sum[l] += w * (e * e);
    }
  }
  for (int l = 0; l < Vectors; ++l)
    *reinterpret_cast<Lanes8Unaligned*>(acc + offset + 8 * l) = sum[l];
}

} // namespace

PCL_PBMH_SIMD_CLONES void
addWeightedSquaredDifferences(const double* own, const double* const* others, const double* weights,
                              std::size_t pairs, std::ptrdiff_t n, double* acc)
{
  std::ptrdiff_t v = 0;
  // 32 lanes at a time: 8 of AVX-512's 32 registers for the sums and the point's values.
  for (; v + 32 <= n; v += 32)
    laneBlock<4>(own, others, weights, pairs, v, acc);
  for (; v + 8 <= n; v += 8)
    laneBlock<1>(own, others, weights, pairs, v, acc);
  for (; v < n; ++v) {
    double sum = acc[v];
    for (std::size_t p = 0; p < pairs; ++p) {
      const double e = own[v] - others[p][v];
      sum += weights[p] * (e * e);
    }
    acc[v] = sum;
  }
}

} // namespace detail
} // namespace pcl_pbmh
