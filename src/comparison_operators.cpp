/*
 * pcl_pbmh: Belkin et al.'s L_P^t, its symmetrisation, and graph Laplacians.
 */
#include <pcl_pbmh/comparison_operators.h>
#include <pcl_pbmh/delaunay_2d.h>
#include <pcl_pbmh/process_memory.h>

#include <pcl/console/print.h>

#include <Eigen/Geometry>

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

namespace pcl_pbmh {

namespace {

int
threadCount(unsigned int num_threads)
{
  return num_threads == 0 ? omp_get_max_threads() : static_cast<int>(num_threads);
}

/// Structural checks of a graph (sizes, ranges, ascending rows, no self loops, optionally
/// symmetry): operators built from a malformed graph would silently be wrong.
bool
validateGraph(const RadiusGraph& graph, const char* caller, bool require_symmetric, int threads)
{
  const int n = graph.size();
  if (graph.offsets.empty() && (!graph.indices.empty() || !graph.squared_distances.empty())) {
    PCL_ERROR("[pcl_pbmh::%s] graph has entries but no row offsets.\n", caller);
    return false;
  }
  if (!graph.offsets.empty() &&
      (graph.offsets.front() != 0 || graph.offsets.back() != static_cast<std::int64_t>(graph.indices.size()) ||
       graph.indices.size() != graph.squared_distances.size())) {
    PCL_ERROR("[pcl_pbmh::%s] graph arrays have inconsistent sizes.\n", caller);
    return false;
  }
  bool ok = true;
#pragma omp parallel for num_threads(threads) schedule(dynamic, 1024) reduction(&& : ok)
  for (int i = 0; i < n; ++i) {
    const std::int64_t b = graph.offsets[i], e = graph.offsets[i + 1];
    if (e < b) {
      ok = false;
      continue;
    }
    for (std::int64_t k = b; k < e; ++k) {
      const int j = graph.indices[k];
      if (j < 0 || j >= n || j == i || (k > b && graph.indices[k - 1] >= j)) {
        ok = false;
        break;
      }
      if (require_symmetric) {
        const std::int64_t jb = graph.offsets[j], je = graph.offsets[j + 1];
        if (je < jb || !std::binary_search(graph.indices.begin() + jb, graph.indices.begin() + je, i)) {
          ok = false;
          break;
        }
      }
    }
  }
  if (!ok)
    PCL_ERROR("[pcl_pbmh::%s] malformed graph: rows must be ascending, in range, without self loops%s.\n", caller,
              require_symmetric ? " and symmetric" : "");
  return ok;
}

/// Compressed rows, filled per fixed chunk of rows (deterministic for any thread count).
struct RowChunk
{
  std::vector<int> length; ///< entries per row of the chunk
  std::vector<int> cols;
  std::vector<double> vals;
};

/// False, with PCL_ERROR, if an operator of `nonzeros` stored entries cannot be allocated in the
/// memory this process can get (checked before allocating: see processMemoryBytes()).
bool
operatorFitsInMemory(std::int64_t nonzeros, const char* caller)
{
  const std::string shortfall =
      memoryShortfall((sizeof(int) + sizeof(double)) * static_cast<double>(nonzeros),
                      std::string("[pcl_pbmh::") + caller + "] the operator's " + std::to_string(nonzeros) +
                          " non-zeros",
                      "use a smaller delta");
  if (!shortfall.empty())
    PCL_ERROR("%s\n", shortfall.c_str());
  return shortfall.empty();
}

/// Concatenate per-chunk rows into a compressed sparse matrix of the given storage order. For a
/// row-major result the arrays are used as they are; for a column-major result they must describe
/// a symmetric matrix (row i == column i).
template <int Options>
bool
assemble(std::vector<RowChunk>& chunks, int n, int rows_per_chunk, Eigen::SparseMatrix<double, Options>& out,
         const char* caller, int threads)
{
  std::vector<std::int64_t> offsets(static_cast<std::size_t>(n) + 1, 0);
  for (std::size_t c = 0; c < chunks.size(); ++c)
    for (std::size_t r = 0; r < chunks[c].length.size(); ++r)
      offsets[c * rows_per_chunk + r + 1] = chunks[c].length[r];
  for (int i = 0; i < n; ++i)
    offsets[i + 1] += offsets[i];
  if (offsets[n] > std::numeric_limits<int>::max()) {
    PCL_ERROR("[pcl_pbmh::%s] %lld non-zeros exceed Eigen's int storage index.\n", caller,
              static_cast<long long>(offsets[n]));
    return false;
  }
  if (!operatorFitsInMemory(offsets[n], caller))
    return false;
  out.resize(n, n);
  out.resizeNonZeros(static_cast<Eigen::Index>(offsets[n]));
  for (int i = 0; i <= n; ++i)
    out.outerIndexPtr()[i] = static_cast<int>(offsets[i]);
  const int num_chunks = static_cast<int>(chunks.size());
#pragma omp parallel for num_threads(threads) schedule(static)
  for (int c = 0; c < num_chunks; ++c) {
    const std::int64_t at = offsets[static_cast<std::size_t>(c) * rows_per_chunk];
    std::copy(chunks[c].cols.begin(), chunks[c].cols.end(), out.innerIndexPtr() + at);
    std::copy(chunks[c].vals.begin(), chunks[c].vals.end(), out.valuePtr() + at);
    chunks[c] = RowChunk{};
  }
  return true;
}

LaplaceOperator
emptyOperator()
{
  return LaplaceOperator{}; // size() == 0
}

} // namespace

LaplaceOperator
buildBelkinOperator(const Eigen::Matrix3Xd& points, const Eigen::Matrix3Xd& normals, const RadiusGraph& graph,
                    double t, bool symmetrize, unsigned int num_threads)
{
  const char* caller = "buildBelkinOperator";
  const int threads = threadCount(num_threads);
  if (points.cols() != normals.cols() || points.cols() != graph.size()) {
    PCL_ERROR("[pcl_pbmh::%s] sizes disagree: %ld points, %ld normals, graph of %d points.\n", caller,
              static_cast<long>(points.cols()), static_cast<long>(normals.cols()), graph.size());
    return emptyOperator();
  }
  if (!(t > 0.0) || !std::isfinite(t) || !(graph.radius > 0.0) || !std::isfinite(graph.radius)) {
    PCL_ERROR("[pcl_pbmh::%s] t (%g) and the graph radius (%g) must be positive and finite.\n", caller, t,
              graph.radius);
    return emptyOperator();
  }
  if (!validateGraph(graph, caller, false, threads))
    return emptyOperator();

  const int n = graph.size();
  const double half_delta2 = 0.25 * graph.radius * graph.radius; // (delta/2)^2, compared with 3D d2
  const double kernel_scale = 1.0 / (4.0 * M_PI * t * t);
  const double inv_4t = 1.0 / (4.0 * t);

  constexpr int kRowsPerChunk = 256;
  const int num_chunks = (n + kRowsPerChunk - 1) / kRowsPerChunk;
  std::vector<RowChunk> chunks(num_chunks);

#pragma omp parallel num_threads(threads)
  {
    // Per-thread scratch: the triangulator and the local neighbourhood.
    Delaunay2D delaunay;
    Eigen::Matrix2Xd local;
    std::vector<double> vertex_area; // sum of kept triangle areas / 3, per local vertex
    std::vector<char> inner;         // local vertex within delta/2 of p
#pragma omp for schedule(dynamic, 1)
    for (int c = 0; c < num_chunks; ++c) {
      RowChunk& chunk = chunks[c];
      const int begin = c * kRowsPerChunk, end = std::min(n, begin + kRowsPerChunk);
      chunk.length.assign(end - begin, 0);
      for (int i = begin; i < end; ++i) {
        const int deg = graph.degree(i);
        const Eigen::Vector3d p = points.col(i);
        Eigen::Vector3d nrm = normals.col(i);
        const double nn = nrm.norm();
        if (deg < 2 || !p.allFinite() || !(nn > 0.0) || !std::isfinite(nn))
          continue; // zero row
        nrm /= nn;
        const Eigen::Vector3d u = nrm.unitOrthogonal();
        const Eigen::Vector3d v = nrm.cross(u);
        const std::int64_t row = graph.offsets[i];
        // Local index 0 is p; local index m >= 1 is graph neighbour row + m - 1.
        local.resize(2, deg + 1);
        local.col(0).setZero();
        inner.assign(deg + 1, 0);
        inner[0] = 1;
        int inner_count = 0;
        for (int m = 1; m <= deg; ++m) {
          const Eigen::Vector3d d = points.col(graph.indices[row + m - 1]) - p;
          local(0, m) = d.dot(u);
          local(1, m) = d.dot(v);
          inner[m] = graph.squared_distances[row + m - 1] <= half_delta2;
          inner_count += inner[m];
        }
        if (inner_count < 2 || !delaunay.compute(local))
          continue; // no triangle can have three vertices within delta/2
        vertex_area.assign(deg + 1, 0.0);
        bool any = false;
        for (const Delaunay2D::Triangle& tri : delaunay.triangles()) {
          if (!inner[tri[0]] || !inner[tri[1]] || !inner[tri[2]])
            continue;
          const Eigen::Vector2d e1 = local.col(tri[1]) - local.col(tri[0]);
          const Eigen::Vector2d e2 = local.col(tri[2]) - local.col(tri[0]);
          // abs: a hull sliver of the snapped points may have a tiny negative area in double.
          const double third = std::abs(e1.x() * e2.y() - e1.y() * e2.x()) / 6.0; // area / 3
          for (int k = 0; k < 3; ++k)
            vertex_area[tri[k]] += third;
          any = true;
        }
        if (!any)
          continue;
        // Row i of S = -L: off-diagonal -w_iq, diagonal sum_q w_iq, in ascending column order.
        double diagonal = 0.0;
        const std::size_t row_start = chunk.cols.size();
        bool diagonal_placed = false;
        for (int m = 1; m <= deg; ++m) {
          if (vertex_area[m] == 0.0)
            continue;
          const int j = graph.indices[row + m - 1];
          if (!diagonal_placed && j > i) {
            chunk.cols.push_back(i);
            chunk.vals.push_back(0.0); // filled below
            diagonal_placed = true;
          }
          const double w = kernel_scale * std::exp(-graph.squared_distances[row + m - 1] * inv_4t) * vertex_area[m];
          diagonal += w;
          chunk.cols.push_back(j);
          chunk.vals.push_back(-w);
        }
        if (!diagonal_placed) {
          chunk.cols.push_back(i);
          chunk.vals.push_back(0.0);
        }
        for (std::size_t k = row_start; k < chunk.cols.size(); ++k)
          if (chunk.cols[k] == i)
            chunk.vals[k] = diagonal;
        chunk.length[i - begin] = static_cast<int>(chunk.cols.size() - row_start);
      }
    }
  }

  Eigen::SparseMatrix<double, Eigen::RowMajor> rows;
  if (!assemble(chunks, n, kRowsPerChunk, rows, caller, threads))
    return emptyOperator();

  LaplaceOperator op;
  op.mass = Eigen::VectorXd::Ones(n);
  op.cloud_size = n; // one row per point, point_indices empty = identity (zero rows for NaN points)
  op.parameters.delta = graph.radius;
  op.parameters.t = t;
  if (symmetrize) {
    const Eigen::SparseMatrix<double> s = rows;                  // S
    const Eigen::SparseMatrix<double> st = rows.transpose();     // S^T, column-major
    // (a + b) * 0.5 == (b + a) * 0.5 bitwise: the result is exactly symmetric.
    op.stiffness = (s + st) * 0.5;
    op.symmetric = true;
    op.parameters.type = OperatorType::kBelkinSymmetrized;
  }
  else {
    op.stiffness = rows; // row-major -> column-major conversion
    op.symmetric = false;
    op.parameters.type = OperatorType::kBelkin;
  }
  return op;
}

LaplaceOperator
buildGraphLaplacian(const RadiusGraph& graph, GraphLaplacianKind kind, unsigned int num_threads)
{
  const char* caller = "buildGraphLaplacian";
  const int threads = threadCount(num_threads);
  if (!validateGraph(graph, caller, true, threads))
    return emptyOperator();
  const int n = graph.size();

  // Row i holds its neighbours and the diagonal (absent for isolated points); the matrix is
  // symmetric, so the compressed rows are also the compressed columns.
  std::vector<std::int64_t> offsets(static_cast<std::size_t>(n) + 1, 0);
  for (int i = 0; i < n; ++i) {
    const int d = graph.degree(i);
    offsets[i + 1] = offsets[i] + d + (d > 0 ? 1 : 0);
  }
  if (offsets[n] > std::numeric_limits<int>::max()) {
    PCL_ERROR("[pcl_pbmh::%s] %lld non-zeros exceed Eigen's int storage index.\n", caller,
              static_cast<long long>(offsets[n]));
    return emptyOperator();
  }
  if (!operatorFitsInMemory(offsets[n], caller))
    return emptyOperator();

  LaplaceOperator op;
  op.stiffness.resize(n, n);
  op.stiffness.resizeNonZeros(static_cast<Eigen::Index>(offsets[n]));
  for (int i = 0; i <= n; ++i)
    op.stiffness.outerIndexPtr()[i] = static_cast<int>(offsets[i]);
  op.mass = Eigen::VectorXd::Ones(n);
  int* const inner = op.stiffness.innerIndexPtr();
  double* const values = op.stiffness.valuePtr();

#pragma omp parallel for num_threads(threads) schedule(dynamic, 1024)
  for (int i = 0; i < n; ++i) {
    const int d = graph.degree(i);
    if (d == 0)
      continue; // isolated: zero row, unit mass
    // Normalised: -1/sqrt(d_i d_j); d_i * d_j commutes, so the matrix is bitwise symmetric.
    const double di = static_cast<double>(d);
    const double diagonal = kind == GraphLaplacianKind::kNormalized ? 1.0 : di;
    std::int64_t at = offsets[i];
    bool diagonal_placed = false;
    for (std::int64_t k = graph.offsets[i]; k < graph.offsets[i + 1]; ++k) {
      const int j = graph.indices[k];
      if (!diagonal_placed && j > i) {
        inner[at] = i;
        values[at++] = diagonal;
        diagonal_placed = true;
      }
      inner[at] = j;
      values[at++] = kind == GraphLaplacianKind::kNormalized
                         ? -1.0 / std::sqrt(di * static_cast<double>(graph.degree(j)))
                         : -1.0;
    }
    if (!diagonal_placed) {
      inner[at] = i;
      values[at] = diagonal;
    }
    if (kind == GraphLaplacianKind::kTutte)
      op.mass[i] = di;
  }

  op.symmetric = true;
  op.cloud_size = n; // one row per point, point_indices empty = identity
  op.parameters.delta = graph.radius;
  op.parameters.t = 0.0;
  switch (kind) {
  case GraphLaplacianKind::kNormalized: op.parameters.type = OperatorType::kGraphNormalized; break;
  case GraphLaplacianKind::kKirchhoff: op.parameters.type = OperatorType::kGraphKirchhoff; break;
  case GraphLaplacianKind::kTutte: op.parameters.type = OperatorType::kGraphTutte; break;
  }
  return op;
}

} // namespace pcl_pbmh
