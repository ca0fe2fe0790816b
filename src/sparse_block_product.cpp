/*
 * pcl_pbmh (internal): the kernel of symmetricTimesBlock() (sparse_block_product.h).
 *
 * Why its own translation unit: without -march flags a plain build ran this loop - a third of the
 * LOBPCG's time at 250,000 random points - with SSE2's two-lane multiplies and adds. The row
 * kernel below is written on simd_lanes.h's eight-double values and compiled for several x86-64
 * levels (PCL_PBMH_SIMD_CLONES).
 */
#include "sparse_block_product.h"
#include "huge_pages.h"
#include "simd_lanes.h"

#include <algorithm>
#include <cstddef>
#include <stdexcept>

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
  /// Where point c's sums go: the output slab (ldy 0: `lanes` values at out + lanes * c), or
  /// straight into Y's columns (out = Y's column `first`, leading dimension ldy, `width` values).
  double* out;
  Index ldy;
  Index width;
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
    if (p.ldy == 0) {
      Lanes8Unaligned* out = reinterpret_cast<Lanes8Unaligned*>(p.out + static_cast<std::ptrdiff_t>(Lanes) * c);
      for (int l = 0; l < kVectors; ++l)
        out[l] = y[l];
    }
    else {
      for (Index j = 0; j < p.width; ++j)
        p.out[c + j * p.ldy] = y[j / 8][j % 8];
    }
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

/// Y = S X through the input slab. The pattern in `product` works on points: its column p sums
/// the input slab's points at its row indices into point p, columns taken in product.order (null:
/// 0 .. N - 1). Row c of X and Y is point position[c] of the slabs (null: c itself). With a
/// position map the sums go through the output slab (the points are in the traversal order
/// there, so its stores are contiguous, then copied into Y row by row); without one, straight
/// into Y's columns (no output slab: 256 MB less at a million points, where the LOBPCG's peak is
/// within 12 GB by less than that).
void
slabProduct(SlabProduct product, Index N, const Index* position, const Eigen::MatrixXd& X, Eigen::MatrixXd& Y,
            SlabWorkspace& workspace)
{
  const Index b = X.cols();
  Y.resize(N, b);
  Eigen::MatrixXd& Xt = workspace.transposed_input;
  Eigen::MatrixXd& Yt = workspace.transposed_output;
  if (Xt.rows() != kSlabColumns || Xt.cols() != N) // full-size slabs, allocated once
    Xt.resize(kSlabColumns, N);
  if (position && (Yt.rows() != kSlabColumns || Yt.cols() != N))
    Yt.resize(kSlabColumns, N);
  product.slab = Xt.data();
  for (Index first = 0; first < b; first += kSlabColumns) {
    const Index width = std::min(kSlabColumns, b - first);
    const int lanes = lanesFor(width);
    // The slab: `lanes` values per point, contiguous; lanes beyond the block are summed and
    // dropped: keep them finite. Filled row by row of X (`width` sequential read streams).
    double* slab = Xt.data();
    const double* x = X.data() + first * N;
#pragma omp parallel for schedule(static)
    for (Index c = 0; c < N; ++c) {
      double* point = slab + static_cast<std::ptrdiff_t>(lanes) * (position ? position[c] : c);
      for (Index j = 0; j < width; ++j)
        point[j] = x[c + j * N];
      for (Index j = width; j < lanes; ++j)
        point[j] = 0.0;
    }
    double* y = Y.data() + first * N;
    product.out = position ? Yt.data() : y;
    product.ldy = position ? 0 : N;
    product.width = width;
    const Index tasks = (N + kRowsPerTask - 1) / kRowsPerTask;
#pragma omp parallel for schedule(dynamic, 4)
    for (Index task = 0; task < tasks; ++task)
      slabRowsOfWidth(lanes, product, task * kRowsPerTask, std::min(N, (task + 1) * kRowsPerTask));
    if (!position)
      continue;
    const double* out = Yt.data();
#pragma omp parallel for schedule(static)
    for (Index c = 0; c < N; ++c) {
      const double* point = out + static_cast<std::ptrdiff_t>(lanes) * position[c];
      for (Index j = 0; j < width; ++j)
        y[c + j * N] = point[j];
    }
  }
}

} // namespace

void
symmetricTimesBlock(const Eigen::SparseMatrix<double>& S, const Eigen::MatrixXd& X, Eigen::MatrixXd& Y,
                    SlabWorkspace& workspace, const std::vector<Index>& order)
{
  // S's column c is output row c, and reads the slab at S's own row indices.
  const SlabProduct product{S.outerIndexPtr(), S.innerNonZeroPtr(), S.innerIndexPtr(), S.valuePtr(), nullptr,
                            order.empty() ? nullptr : order.data(), nullptr, 0, 0};
  slabProduct(product, S.cols(), nullptr, X, Y, workspace);
}

ReorderedSymmetricMatrix::ReorderedSymmetricMatrix(const Eigen::SparseMatrix<double>& S, const std::vector<Index>& order)
  : position_(order.size()), outer_(order.size() + 1)
{
  const Index N = S.cols();
  if (static_cast<Index>(order.size()) != N)
    throw std::invalid_argument("ReorderedSymmetricMatrix: the order must list every row once");
  std::vector<char> seen(static_cast<std::size_t>(N), 0);
  for (Index k = 0; k < N; ++k) {
    const Index c = order[static_cast<std::size_t>(k)];
    if (c < 0 || c >= N || seen[static_cast<std::size_t>(c)])
      throw std::invalid_argument("ReorderedSymmetricMatrix: the order must list every row once");
    seen[static_cast<std::size_t>(c)] = 1;
    position_[static_cast<std::size_t>(c)] = k;
  }
  auto column_size = [&S](Index c) {
    return S.innerNonZeroPtr() ? S.innerNonZeroPtr()[c] : S.outerIndexPtr()[c + 1] - S.outerIndexPtr()[c];
  };
  outer_[0] = 0;
  for (Index k = 0; k < N; ++k)
    outer_[static_cast<std::size_t>(k + 1)] = outer_[static_cast<std::size_t>(k)] + column_size(order[static_cast<std::size_t>(k)]);
  const std::size_t nonzeros = static_cast<std::size_t>(outer_.back());
  inner_.reset(new StorageIndex[nonzeros]); // default-initialised: not touched yet
  value_.reset(new double[nonzeros]);
  adviseHugePages(inner_.get(), sizeof(StorageIndex) * nonzeros);
  adviseHugePages(value_.get(), sizeof(double) * nonzeros);
#pragma omp parallel for schedule(dynamic, 1024)
  for (Index k = 0; k < N; ++k) {
    const Index c = order[static_cast<std::size_t>(k)];
    const StorageIndex from = S.outerIndexPtr()[c], size = column_size(c);
    const StorageIndex to = outer_[static_cast<std::size_t>(k)];
    for (StorageIndex q = 0; q < size; ++q) {
      inner_[to + q] =
          static_cast<StorageIndex>(position_[static_cast<std::size_t>(S.innerIndexPtr()[from + q])]);
      value_[to + q] = S.valuePtr()[from + q];
    }
  }
}

double
ReorderedSymmetricMatrix::bytesFor(Index rows, Index nonzeros)
{
  // Entries, the outer and position arrays, and the output slab its products use.
  return static_cast<double>(nonzeros) * (sizeof(StorageIndex) + sizeof(double)) +
         static_cast<double>(rows) * (sizeof(Index) + sizeof(StorageIndex) + sizeof(double) * kSlabColumns);
}

void
symmetricTimesBlock(const ReorderedSymmetricMatrix& S, const Eigen::MatrixXd& X, Eigen::MatrixXd& Y,
                    SlabWorkspace& workspace)
{
  // The copy's column k is S's column order[k] with renumbered rows: output row k is the block's
  // row order[k], and the block's row c sits at point position[c] of the slabs.
  const SlabProduct product{S.outer_.data(), nullptr, S.inner_.get(), S.value_.get(), nullptr, nullptr, nullptr, 0, 0};
  slabProduct(product, S.rows(), S.position_.data(), X, Y, workspace);
}

} // namespace detail
} // namespace pcl_pbmh
