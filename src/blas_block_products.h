/*
 * pcl_pbmh (internal): the dense products of tall blocks that dominate LOBPCG, through the system
 * BLAS (dgemm).
 *
 * Why BLAS here and chunked Eigen products elsewhere (chunked_products.h): the project does not
 * pass SIMD flags (PCL's Eigen ABI, docs), so Eigen's GEMM runs SSE2 kernels, ~14 GFlop/s per core
 * on the benchmark machine, while OpenBLAS picks AVX2/FMA kernels at run time (measured 53 against
 * 28 GFlop/s for the 250,000 x 125 by 250,000 x 200 inner product on 2 cores). LOBPCG's
 * Rayleigh-Ritz and updates are ~5e5 N flops per iteration, a third to a half of its time.
 * Reproducibility: the results do not depend on the OpenMP thread count (OpenBLAS's own threads are
 * set apart, by OPENBLAS_NUM_THREADS); with OpenBLAS they may differ in the last digits between BLAS
 * thread counts, as CHOLMOD's factorisation already does (README).
 */
#pragma once

#include <Eigen/Core>

#include <algorithm>
#include <cstddef>

extern "C" void
dgemm_(const char* transa, const char* transb, const int* m, const int* n, const int* k, const double* alpha,
       const double* a, const int* lda, const double* b, const int* ldb, const double* beta, double* c, const int* ldc,
       std::size_t transa_length, std::size_t transb_length);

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

/// C = A^T B (A: N x m, B: N x b).
inline void
blasInnerProducts(const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::MatrixXd>& B,
                  Eigen::MatrixXd& C)
{
  C.setZero(A.cols(), B.cols());
  if (A.rows() > 0)
    gemm(true, false, A.cols(), B.cols(), A.rows(), 1.0, A.data(), A.outerStride(), B.data(), B.outerStride(), 0.0,
         C.data(), C.rows());
}

/// C = A^T diag(w) B, chunk of rows by chunk of rows (the weighted chunk of B is the temporary).
inline void
blasWeightedInnerProducts(const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::VectorXd& w,
                          const Eigen::Ref<const Eigen::MatrixXd>& B, Eigen::MatrixXd& C)
{
  C.setZero(A.cols(), B.cols());
  Eigen::MatrixXd weighted;
  for (Eigen::Index begin = 0; begin < A.rows(); begin += kBlasChunkRows) {
    const Eigen::Index size = std::min(kBlasChunkRows, A.rows() - begin);
    weighted = w.segment(begin, size).asDiagonal() * B.middleRows(begin, size);
    gemm(true, false, A.cols(), B.cols(), size, 1.0, A.data() + begin, A.outerStride(), weighted.data(), size, 1.0,
         C.data(), C.rows());
  }
}

/// Y = alpha A X + beta Y (A: N x m, X: m x b, Y: N x b, already sized).
inline void
blasCombineColumns(const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::MatrixXd>& X, double alpha,
                   double beta, Eigen::Ref<Eigen::MatrixXd> Y)
{
  if (A.cols() == 0) {
    Y *= beta;
    return;
  }
  gemm(false, false, A.rows(), X.cols(), A.cols(), alpha, A.data(), A.outerStride(), X.data(), X.outerStride(), beta,
       Y.data(), Y.outerStride());
}

/// Chunk of rows by chunk of rows: out_rows = sum_t in_t.rows * coefficients_t for the listed
/// (block, coefficients) terms, written by `store(begin, size, out_rows)`. Lets a block be
/// overwritten by a combination of itself without an N-row temporary.
template <typename Store>
void
blasCombineByRows(Eigen::Index rows, std::initializer_list<std::pair<const Eigen::MatrixXd*, const Eigen::MatrixXd*>> terms,
                  Eigen::Index cols, Store store)
{
  Eigen::MatrixXd out;
  for (Eigen::Index begin = 0; begin < rows; begin += kBlasChunkRows) {
    const Eigen::Index size = std::min(kBlasChunkRows, rows - begin);
    out.setZero(size, cols);
    for (const auto& [block, coefficients] : terms)
      if (block->cols() > 0)
        gemm(false, false, size, cols, block->cols(), 1.0, block->data() + begin, block->rows(), coefficients->data(),
             coefficients->rows(), 1.0, out.data(), size);
    store(begin, size, out);
  }
}

} // namespace detail
} // namespace pcl_pbmh
