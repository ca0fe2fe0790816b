/*
 * pcl_pbmh (internal): the dense products of tall blocks that dominate LOBPCG, through the system
 * BLAS (dgemm).
 *
 * Why BLAS here and chunked Eigen products elsewhere (chunked_products.h): the project does not
 * pass SIMD flags (PCL's Eigen ABI, docs), so Eigen's GEMM runs SSE2 kernels, ~14 GFlop/s per core
 * on the benchmark machine, while OpenBLAS picks AVX2/FMA kernels at run time (measured 53 against
 * 28 GFlop/s for the 250,000 x 125 by 250,000 x 200 inner product on 2 cores). LOBPCG's
 * Rayleigh-Ritz and updates are ~5e5 N flops per iteration, a third to a half of its time.
 * Threads: every product runs by fixed chunks of kBlasChunkRows rows spread over the OpenMP threads,
 * one single-threaded dgemm per chunk (the LOBPCG holds OpenBLAS at one thread: SingleThreadedBlas),
 * and sums over chunks are added in chunk order. So the results do not depend on the OpenMP or the
 * BLAS thread count, and OpenBLAS's own workers no longer spin beside the library's threads
 * between calls (sched_yield was ~7 % of a 250,000-point basis stage's profile; same-hour runs at
 * 250,000 random points: start vectors and LOBPCG 54.9-62.8 s before, 49.3-53.1 s after).
 */
#pragma once

#include <Eigen/Core>

#include <algorithm>
#include <cstddef>
#include <initializer_list>
#include <utility>
#include <vector>

extern "C" void
dgemm_(const char* transa, const char* transb, const int* m, const int* n, const int* k, const double* alpha,
       const double* a, const int* lda, const double* b, const int* ldb, const double* beta, double* c, const int* ldc,
       std::size_t transa_length, std::size_t transb_length);
extern "C" void
dsyrk_(const char* uplo, const char* trans, const int* n, const int* k, const double* alpha, const double* a,
       const int* lda, const double* beta, double* c, const int* ldc, std::size_t uplo_length, std::size_t trans_length);

namespace pcl_pbmh {
namespace detail {

/// Rows per chunk where a product needs a temporary of the chunk's size (16 MB at 256 columns:
/// below glibc's mmap threshold, so the buffer is recycled instead of faulted in afresh).
constexpr Eigen::Index kBlasChunkRows = 8192;

/// C = alpha op(A) op(B) + beta C for column-major blocks given by pointer and leading dimension.
inline void
gemm(bool transpose_a, bool transpose_b, Eigen::Index m, Eigen::Index n, Eigen::Index k, double alpha,
     const double* a, Eigen::Index lda, const double* b, Eigen::Index ldb, double beta, double* c, Eigen::Index ldc)
{
  if (m == 0 || n == 0)
    return;
  const int im = static_cast<int>(m), in = static_cast<int>(n), ik = static_cast<int>(k);
  const int ia = static_cast<int>(std::max<Eigen::Index>(1, lda)), ib = static_cast<int>(std::max<Eigen::Index>(1, ldb)),
            ic = static_cast<int>(std::max<Eigen::Index>(1, ldc));
  dgemm_(transpose_a ? "T" : "N", transpose_b ? "T" : "N", &im, &in, &ik, &alpha, a, &ia, b, &ib, &beta, c, &ic, 1, 1);
}

namespace blas_detail {

/// C (result_rows x result_cols) = the sum over the fixed chunks of `rows` rows of
/// product(begin, size, scratch, partial), which writes its chunk's partial (sized by the caller)
/// and may use a per-thread scratch matrix. The chunks run on the OpenMP threads; the partials are
/// added in chunk order, so C does not depend on the thread count or the schedule.
template <typename ChunkProduct>
void
sumOverChunks(Eigen::Index rows, Eigen::Index result_rows, Eigen::Index result_cols, Eigen::MatrixXd& C,
              ChunkProduct product)
{
  C.setZero(result_rows, result_cols);
  const Eigen::Index chunks = (rows + kBlasChunkRows - 1) / kBlasChunkRows;
  if (C.size() == 0 || rows == 0)
    return;
  std::vector<Eigen::MatrixXd> partial(static_cast<std::size_t>(chunks));
#pragma omp parallel
  {
    Eigen::MatrixXd scratch;
#pragma omp for schedule(dynamic, 1)
    for (Eigen::Index c = 0; c < chunks; ++c) {
      const Eigen::Index begin = c * kBlasChunkRows, size = std::min(kBlasChunkRows, rows - begin);
      Eigen::MatrixXd& p = partial[static_cast<std::size_t>(c)];
      p.resize(result_rows, result_cols);
      product(begin, size, scratch, p);
    }
  }
  for (const Eigen::MatrixXd& p : partial)
    C += p;
}

/// C = A^T diag(w) B (w null: A^T B), one dgemm per chunk (the scratch holds the chunk of
/// diag(w) B).
inline void
chunkedInnerProducts(const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::VectorXd* w,
                     const Eigen::Ref<const Eigen::MatrixXd>& B, Eigen::MatrixXd& C)
{
  sumOverChunks(A.rows(), A.cols(), B.cols(), C,
                [&](Eigen::Index begin, Eigen::Index size, Eigen::MatrixXd& weighted, Eigen::MatrixXd& p) {
                  const double* b = B.data() + begin;
                  Eigen::Index ldb = B.outerStride();
                  if (w) {
                    weighted = w->segment(begin, size).asDiagonal() * B.middleRows(begin, size);
                    b = weighted.data();
                    ldb = size;
                  }
                  gemm(true, false, A.cols(), B.cols(), size, 1.0, A.data() + begin, A.outerStride(), b, ldb, 0.0,
                       p.data(), p.rows());
                });
}

/// C = A^T diag(w) A for w >= 0 (w null: A^T A): per chunk, the lower triangle of B^T B with
/// B = diag(sqrt(w)) A (one dsyrk, half a dgemm's multiply-adds; the scratch holds B's chunk),
/// then the upper triangle mirrored (C is exactly symmetric).
inline void
chunkedGram(const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::VectorXd* w, Eigen::MatrixXd& C)
{
  const Eigen::Index k = A.cols();
  sumOverChunks(A.rows(), k, k, C, [&](Eigen::Index begin, Eigen::Index size, Eigen::MatrixXd& scaled, Eigen::MatrixXd& p) {
    const double* a = A.data() + begin;
    Eigen::Index lda = A.outerStride();
    if (w) {
      scaled = w->segment(begin, size).cwiseSqrt().asDiagonal() * A.middleRows(begin, size);
      a = scaled.data();
      lda = size;
    }
    p.setZero(); // dsyrk writes the lower triangle only
    const int n = static_cast<int>(k), depth = static_cast<int>(size), ia = static_cast<int>(lda), ic = n;
    const double one = 1.0, zero = 0.0;
    dsyrk_("L", "T", &n, &depth, &one, a, &ia, &zero, p.data(), &ic, 1, 1);
  });
  C.triangularView<Eigen::StrictlyUpper>() = C.transpose();
}

} // namespace blas_detail

/// C = A^T B (A: N x m, B: N x b).
inline void
blasInnerProducts(const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::MatrixXd>& B,
                  Eigen::MatrixXd& C)
{
  blas_detail::chunkedInnerProducts(A, nullptr, B, C);
}

/// C = A^T diag(w) B (the weighted chunk of B is the temporary).
inline void
blasWeightedInnerProducts(const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::VectorXd& w,
                          const Eigen::Ref<const Eigen::MatrixXd>& B, Eigen::MatrixXd& C)
{
  blas_detail::chunkedInnerProducts(A, &w, B, C);
}

/// G = A^T diag(w) A (A: N x k; w: N weights >= 0, e.g. the mass), exactly symmetric.
inline void
blasWeightedGram(const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::VectorXd& w, Eigen::MatrixXd& G)
{
  blas_detail::chunkedGram(A, &w, G);
}

/// Y = alpha A X + beta Y (A: N x m, X: m x b, Y: N x b, already sized), chunk of rows by chunk
/// of rows on OpenMP threads.
inline void
blasCombineColumns(const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::MatrixXd>& X, double alpha,
                   double beta, Eigen::Ref<Eigen::MatrixXd> Y)
{
  if (A.cols() == 0) {
    Y *= beta;
    return;
  }
  const Eigen::Index rows = A.rows(), chunks = (rows + kBlasChunkRows - 1) / kBlasChunkRows;
#pragma omp parallel for schedule(dynamic, 1)
  for (Eigen::Index c = 0; c < chunks; ++c) {
    const Eigen::Index begin = c * kBlasChunkRows, size = std::min(kBlasChunkRows, rows - begin);
    gemm(false, false, size, X.cols(), A.cols(), alpha, A.data() + begin, A.outerStride(), X.data(),
         X.outerStride(), beta, Y.data() + begin, Y.outerStride());
  }
}

/// Chunk of rows by chunk of rows on OpenMP threads: out_rows = sum_t in_t.rows * coefficients_t
/// for the listed (block, coefficients) terms, written by `store(begin, size, out_rows)` (called
/// concurrently, for disjoint rows). Lets a block be overwritten by a combination of itself
/// without an N-row temporary.
template <typename Store>
void
blasCombineByRows(Eigen::Index rows, std::initializer_list<std::pair<const Eigen::MatrixXd*, const Eigen::MatrixXd*>> terms,
                  Eigen::Index cols, Store store)
{
  const Eigen::Index chunks = (rows + kBlasChunkRows - 1) / kBlasChunkRows;
#pragma omp parallel
  {
    Eigen::MatrixXd out;
#pragma omp for schedule(dynamic, 1)
    for (Eigen::Index c = 0; c < chunks; ++c) {
      const Eigen::Index begin = c * kBlasChunkRows, size = std::min(kBlasChunkRows, rows - begin);
      out.setZero(size, cols);
      for (const auto& [block, coefficients] : terms)
        if (block->cols() > 0)
          gemm(false, false, size, cols, block->cols(), 1.0, block->data() + begin, block->rows(),
               coefficients->data(), coefficients->rows(), 1.0, out.data(), size);
      store(begin, size, out);
    }
  }
}

} // namespace detail
} // namespace pcl_pbmh
