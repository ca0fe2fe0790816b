/*
 * pcl_pbmh (internal): eight doubles as one value, and the attribute that compiles a kernel for
 * several x86-64 levels.
 *
 * Why: the project is built without -march flags (PCL's Eigen ABI, see CMakeLists.txt), so a plain
 * build runs every loop with SSE2's two-lane arithmetic. A hot kernel written in plain C++ on
 * these types (no Eigen types, so nothing of Eigen's ABI is compiled differently) and marked
 * PCL_PBMH_SIMD_CLONES is compiled by GCC for x86-64-v4 (AVX-512), x86-64-v3 (AVX2 + FMA) and the
 * baseline, the clone picked once at load time by the CPU (GCC's target_clones). Other compilers
 * and targets get the one baseline version. Two CPUs of different levels may then differ in the
 * last digits (fused multiply-adds), as OpenBLAS's run-time kernels already make them.
 */
#pragma once

namespace pcl_pbmh {
namespace detail {

/// Eight doubles as one value (GCC's vector extension): a zmm register in the x86-64-v4 clone,
/// two ymm in v3, four xmm in the baseline. Kernels are written on it, not as loops over lanes,
/// because GCC 12 vectorised such loops across the wrong index (the sparse product's loop across
/// the nonzeros, with emulated gathers: 1.33 s against this form's 0.69 s for 250,000 banded rows
/// of 281 nonzeros, 100 columns, 2 threads).
typedef double Lanes8 __attribute__((vector_size(64)));
/// The same, for loads and stores at addresses aligned to 8 bytes only (rows inside a matrix).
typedef double Lanes8Unaligned __attribute__((vector_size(64), aligned(8)));

} // namespace detail
} // namespace pcl_pbmh

#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__)
#define PCL_PBMH_SIMD_CLONES __attribute__((target_clones("arch=x86-64-v4", "arch=x86-64-v3", "default")))
#else
#define PCL_PBMH_SIMD_CLONES
#endif
