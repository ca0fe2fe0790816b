/*
 * pcl_pbmh (internal): the kernel of symmetricTimesBlock() (sparse_block_product.h).
 *
 * Why its own translation unit: without -march flags a plain build ran this loop - a third of the
 * LOBPCG's time at 250,000 random points - with SSE2's two-lane multiplies and adds. The row
 * kernel below is written on simd_lanes.h's eight-double values and compiled for several x86-64
 * levels (PCL_PBMH_SIMD_CLONES).
 */
#include "sparse_block_product.h"
#include "simd_lanes.h"

#include <algorithm>
#include <cstddef>

namespace pcl_pbmh {
namespace detail {
namespace {

using Eigen::Index;
using StorageIndex = Eigen::SparseMatrix<double>::StorageIndex;

/// Rows per call of the row kernel (the unit of OpenMP's dynamic schedule).
constexpr Index kRowsPerTask = 1024;

/// The column-major pattern of S and one slab of X, transposed: point j's `lanes` values at
/// slab + lanes * j.
struct SlabProduct
{
  const StorageIndex* outer;
  const StorageIndex* inner_nonzeros; ///< null where S is compressed (column c ends at outer[c + 1])
  const StorageIndex* inner;
  const double* value;
  const double* slab;
  const Index* order; ///< null: rows in index order
  double* Y;          ///< column `first` of the output, leading dimension ldy
  Index ldy;
  Index width; ///< output columns written (<= lanes)
};

/// Rows order[begin .. end) of the slab product, Lanes values per point, summed in S's storage
/// order (the same bits whatever the traversal). Inlined into each clone below, so its vector
/// operations are compiled for that clone's instruction set.
template <int Lanes>
[[gnu::always_inline]] inline void
slabRows(const SlabProduct& p, Index begin, Index end)
{
  constexpr int kVectors = Lanes / 8;
  for (Index k = begin; k < end; ++k) {
    const Index c = p.order ? p.order[k] : k;
    const StorageIndex first = p.outer[c];
    const StorageIndex last = p.inner_nonzeros ? first + p.inner_nonzeros[c] : p.outer[c + 1];
    Lanes8 y[kVectors] = {};
    for (StorageIndex q = first; q < last; ++q) {
      const double v = p.value[q];
      const Lanes8Unaligned* x =
          reinterpret_cast<const Lanes8Unaligned*>(p.slab + static_cast<std::ptrdiff_t>(Lanes) * p.inner[q]);
      for (int l = 0; l < kVectors; ++l)
        y[l] += v * x[l];
    }
    for (Index j = 0; j < p.width; ++j)
      p.Y[c + j * p.ldy] = y[j / 8][j % 8];
  }
}

PCL_PBMH_SIMD_CLONES void
slabRowsOfWidth(int lanes, const SlabProduct& p, Index begin, Index end)
{
  switch (lanes) {
  case 8:
    slabRows<8>(p, begin, end);
    break;
  case 16:
    slabRows<16>(p, begin, end);
    break;
  default:
    slabRows<32>(p, begin, end);
  }
}

/// Lanes of a slab of `width` columns: the narrowest kernel that holds them (a 4-column
/// remainder of a 100-column block would otherwise compute 32 lanes for 4).
int
lanesFor(Index width)
{
  return width <= 8 ? 8 : width <= 16 ? 16 : 32;
}

} // namespace

void
symmetricTimesBlock(const Eigen::SparseMatrix<double>& S, const Eigen::MatrixXd& X, Eigen::MatrixXd& Y,
                    SlabWorkspace& workspace, const std::vector<Index>& order)
{
  const Index N = S.cols(), b = X.cols();
  Y.resize(N, b);
  Eigen::MatrixXd& Xt = workspace.transposed_input;
  if (Xt.rows() != kSlabColumns || Xt.cols() != N) // full-size slab, allocated once
    Xt.resize(kSlabColumns, N);
  for (Index first = 0; first < b; first += kSlabColumns) {
    const Index width = std::min(kSlabColumns, b - first);
    const int lanes = lanesFor(width);
    // The slab as a lanes x N matrix in Xt's storage; lanes beyond the block are summed and
    // dropped: keep them finite.
    Eigen::Map<Eigen::MatrixXd> slab(Xt.data(), lanes, N);
    slab.topRows(width) = X.middleCols(first, width).transpose();
    if (width < lanes)
      slab.bottomRows(lanes - width).setZero();
    const SlabProduct product{S.outerIndexPtr(), S.innerNonZeroPtr(), S.innerIndexPtr(), S.valuePtr(), Xt.data(),
                              order.empty() ? nullptr : order.data(), Y.data() + first * N, N, width};
    const Index tasks = (N + kRowsPerTask - 1) / kRowsPerTask;
#pragma omp parallel for schedule(dynamic, 4)
    for (Index task = 0; task < tasks; ++task)
      slabRowsOfWidth(lanes, product, task * kRowsPerTask, std::min(N, (task + 1) * kRowsPerTask));
  }
}

} // namespace detail
} // namespace pcl_pbmh
