/*
 * pcl_pbmh (internal): sparsified Laplacian for preconditioning (see laplacian_sparsification.h).
 */
#include "laplacian_sparsification.h"

#include <algorithm>
#include <vector>

namespace pcl_pbmh {
namespace detail {

bool
StrongEdges::build(const Eigen::SparseMatrix<double>& stiffness, const Eigen::VectorXd& mass, double ratio,
                   std::string& why)
{
  using Index = Eigen::Index;
  using Iterator = Eigen::SparseMatrix<double>::InnerIterator;
  const Index N = stiffness.cols();
  mass_ = &mass;
  ratio_ = ratio;
  // Strongest edge per column (= row: S is symmetric).
  strongest_.assign(static_cast<std::size_t>(N), 0.0);
  bool positive = false;
#pragma omp parallel for schedule(static) reduction(|| : positive)
  for (Index c = 0; c < N; ++c) {
    double best = 0.0;
    for (Iterator it(stiffness, c); it; ++it)
      if (it.row() != c) {
        if (it.value() > 0.0)
          positive = true;
        best = std::max(best, -it.value() / (mass(it.row()) * mass(c)));
      }
    strongest_[static_cast<std::size_t>(c)] = best;
  }
  if (positive) {
    why = "the operator has positive off-diagonal entries (not a weighted-graph Laplacian)";
    return false;
  }
  return true;
}

template <typename StorageIndex>
void
sparsifyLaplacian(const Eigen::SparseMatrix<double>& stiffness, const StrongEdges& kept,
                  Eigen::SparseMatrix<double, Eigen::ColMajor, StorageIndex>& lower)
{
  using Index = Eigen::Index;
  using Iterator = Eigen::SparseMatrix<double>::InnerIterator;
  const Index N = stiffness.cols();
  // Count, then fill: each column's entries of the lower triangle, diagonal first; the diagonal is
  // S_cc plus the dropped entries of the whole column (so the dropped edges leave S_n 1 = S 1).
  std::vector<Index> counts(static_cast<std::size_t>(N) + 1, 0);
#pragma omp parallel for schedule(static)
  for (Index c = 0; c < N; ++c) {
    Index count = 1;
    for (Iterator it(stiffness, c); it; ++it)
      if (it.row() > c && kept(it.row(), c, it.value()))
        ++count;
    counts[static_cast<std::size_t>(c) + 1] = count;
  }
  for (Index c = 0; c < N; ++c)
    counts[static_cast<std::size_t>(c) + 1] += counts[static_cast<std::size_t>(c)];
  lower = Eigen::SparseMatrix<double, Eigen::ColMajor, StorageIndex>(N, N);
  lower.resizeNonZeros(counts.back());
  StorageIndex* outer = lower.outerIndexPtr();
  StorageIndex* inner = lower.innerIndexPtr();
  double* values = lower.valuePtr();
  for (Index c = 0; c <= N; ++c)
    outer[c] = static_cast<StorageIndex>(counts[static_cast<std::size_t>(c)]);
#pragma omp parallel for schedule(static)
  for (Index c = 0; c < N; ++c) {
    Index k = counts[static_cast<std::size_t>(c)];
    const Index diagonal = k++;
    double d = 0.0;
    for (Iterator it(stiffness, c); it; ++it) {
      if (it.row() == c)
        d += it.value();
      else if (!kept(it.row(), c, it.value()))
        d += it.value();
      else if (it.row() > c) {
        inner[k] = static_cast<StorageIndex>(it.row());
        values[k++] = it.value();
      }
    }
    inner[diagonal] = static_cast<StorageIndex>(c);
    values[diagonal] = d;
  }
}

// The one index type the library uses (CHOLMOD's SuiteSparse_long on Linux).
template void
sparsifyLaplacian<long>(const Eigen::SparseMatrix<double>&, const StrongEdges&,
                        Eigen::SparseMatrix<double, Eigen::ColMajor, long>&);

} // namespace detail
} // namespace pcl_pbmh
