/*
 * pcl_pbmh (internal): aggregation and Galerkin projection (see coarse_space.h).
 */
#include "coarse_space.h"

#include <algorithm>
#include <cstddef>
#include <utility>

namespace pcl_pbmh {
namespace detail {

using Index = Eigen::Index;
using SparseMatrix = Eigen::SparseMatrix<double>;
using Iterator = SparseMatrix::InnerIterator;

int
aggregateStrongNeighbourhoods(const SparseMatrix& stiffness, const StrongEdges& strong, std::vector<int>& aggregate)
{
  const Index N = stiffness.cols();
  constexpr int kNone = -1;
  aggregate.assign(static_cast<std::size_t>(N), kNone);
  int count = 0;
  // Pass 1: roots with their whole strong neighbourhood.
  for (Index c = 0; c < N; ++c) {
    if (aggregate[static_cast<std::size_t>(c)] != kNone)
      continue;
    bool free = true;
    for (Iterator it(stiffness, c); it && free; ++it)
      if (it.row() != c && strong(it.row(), c, it.value()) && aggregate[static_cast<std::size_t>(it.row())] != kNone)
        free = false;
    if (!free)
      continue;
    aggregate[static_cast<std::size_t>(c)] = count;
    for (Iterator it(stiffness, c); it; ++it)
      if (it.row() != c && strong(it.row(), c, it.value()))
        aggregate[static_cast<std::size_t>(it.row())] = count;
    ++count;
  }
  // Pass 2: every row left has a strong neighbour placed in pass 1 (else it would have become a
  // root). Joins are recorded apart so that a row never follows another row of this pass.
  std::vector<int> joined(aggregate);
  for (Index c = 0; c < N; ++c) {
    if (aggregate[static_cast<std::size_t>(c)] != kNone)
      continue;
    double best = -1.0;
    int target = kNone;
    for (Iterator it(stiffness, c); it; ++it) {
      const int a = aggregate[static_cast<std::size_t>(it.row())];
      if (it.row() != c && a != kNone && strong(it.row(), c, it.value()) && -it.value() > best) {
        best = -it.value();
        target = a;
      }
    }
    joined[static_cast<std::size_t>(c)] = target != kNone ? target : count++;
  }
  aggregate.swap(joined);
  return count;
}

namespace {

/// Rows grouped by aggregate: members[first[a] .. first[a + 1]) are aggregate a's rows, ascending.
struct AggregateMembers
{
  std::vector<Index> first;   ///< count + 1 offsets
  std::vector<Index> members; ///< N rows
};

/// Counting sort of the rows by aggregate.
AggregateMembers
membersOfAggregates(const std::vector<int>& aggregate, int count)
{
  const Index N = static_cast<Index>(aggregate.size());
  AggregateMembers grouped;
  grouped.first.assign(static_cast<std::size_t>(count) + 1, 0);
  grouped.members.resize(static_cast<std::size_t>(N));
  for (Index i = 0; i < N; ++i)
    ++grouped.first[static_cast<std::size_t>(aggregate[static_cast<std::size_t>(i)]) + 1];
  for (int a = 0; a < count; ++a)
    grouped.first[static_cast<std::size_t>(a) + 1] += grouped.first[static_cast<std::size_t>(a)];
  std::vector<Index> next(grouped.first.begin(), grouped.first.end() - 1);
  for (Index i = 0; i < N; ++i)
    grouped.members[static_cast<std::size_t>(next[static_cast<std::size_t>(aggregate[static_cast<std::size_t>(i)])]++)] = i;
  return grouped;
}

} // namespace

void
projectOntoAggregates(const SparseMatrix& stiffness, const Eigen::VectorXd& mass, std::vector<int> aggregate, int count,
                      CoarseSpace& coarse)
{
  const Index N = stiffness.cols();
  const AggregateMembers grouped = membersOfAggregates(aggregate, count);
  const std::vector<Index>& first = grouped.first;
  const std::vector<Index>& members = grouped.members;
  // Column a of P^T S P: sum over the members' columns of S, entries binned by aggregate. Each
  // column's sums run in a fixed order (members, then S's column order): independent of threads.
  std::vector<std::vector<std::pair<int, double>>> columns(static_cast<std::size_t>(count));
#pragma omp parallel
  {
    std::vector<double> sum(static_cast<std::size_t>(count), 0.0);
    std::vector<char> touched(static_cast<std::size_t>(count), 0);
    std::vector<int> rows;
#pragma omp for schedule(dynamic, 64)
    for (int a = 0; a < count; ++a) {
      rows.clear();
      for (Index k = first[static_cast<std::size_t>(a)]; k < first[static_cast<std::size_t>(a) + 1]; ++k)
        for (Iterator it(stiffness, members[static_cast<std::size_t>(k)]); it; ++it) {
          const int b = aggregate[static_cast<std::size_t>(it.row())];
          if (!touched[static_cast<std::size_t>(b)]) {
            touched[static_cast<std::size_t>(b)] = 1;
            rows.push_back(b);
          }
          sum[static_cast<std::size_t>(b)] += it.value();
        }
      std::sort(rows.begin(), rows.end());
      auto& column = columns[static_cast<std::size_t>(a)];
      column.reserve(rows.size());
      for (const int b : rows) {
        column.emplace_back(b, sum[static_cast<std::size_t>(b)]);
        sum[static_cast<std::size_t>(b)] = 0.0;
        touched[static_cast<std::size_t>(b)] = 0;
      }
    }
  }
  Index nonzeros = 0;
  for (const auto& column : columns)
    nonzeros += static_cast<Index>(column.size());
  SparseMatrix projected(count, count);
  projected.resizeNonZeros(nonzeros);
  Index k = 0;
  for (int a = 0; a < count; ++a) {
    projected.outerIndexPtr()[a] = static_cast<int>(k);
    for (const auto& entry : columns[static_cast<std::size_t>(a)]) {
      projected.innerIndexPtr()[k] = entry.first;
      projected.valuePtr()[k++] = entry.second;
    }
  }
  projected.outerIndexPtr()[count] = static_cast<int>(k);
  // Entry (a, b) and (b, a) are the same terms summed in different orders: averaging them makes
  // the two bitwise equal (x + y = y + x in floating point), which the eigen solver expects.
  const SparseMatrix transposed = projected.transpose();
  coarse.stiffness = 0.5 * (projected + transposed);
  coarse.mass = Eigen::VectorXd::Zero(count);
  for (Index i = 0; i < N; ++i)
    coarse.mass(aggregate[static_cast<std::size_t>(i)]) += mass(i);
  coarse.aggregate = std::move(aggregate);
}

} // namespace detail
} // namespace pcl_pbmh
