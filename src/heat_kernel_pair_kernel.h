/*
 * pcl_pbmh (internal): the heat-kernel operator's pair kernel. For one query point and the
 * candidates of its grid cell: which pairs are coupled (grid radius, the pair's cutoff, the sheet
 * rule's fast test) and the weights of the coupled ones, on simd_lanes.h's eight-double values
 * and compiled for several x86-64 levels.
 *
 * Why a kernel of its own: this per-pair work is most of the assembly's computation
 * (assembleHeatKernelOperator, ~1.2e9 candidate distances and ~2.9e8 weights for a million
 * uniformly random points). Written one pair at a time, with a libm call per weight, it ran on
 * SSE2 scalars (the project is built without -march, see simd_lanes.h).
 *
 * Bits: the .cpp is compiled with -ffp-contract=off (CMakeLists.txt), so no clone fuses a
 * multiply and an add. Every clone therefore gives the same bits (IEEE operations in the same
 * order), the lanes give the scalar formulas' bits, and every formula is symmetric in the two
 * points bit for bit, which keeps S exactly symmetric and the two assembly passes in agreement.
 */
#pragma once

#include <cstdint>

namespace pcl_pbmh {
namespace detail {

/** \brief Constants of the pair rule and of the weight, the same for every pair of one operator
 *  (see HeatKernelPairs in heat_kernel_operator.cpp, which fills them). */
struct HeatKernelPairRule
{
  double grid_r2 = 0.0;     ///< squared grid radius: no pair beyond it is coupled
  bool local = false;       ///< local heat time: pair cutoff delta^2 (rho_i + rho_j) / 2, pair time t (rho_i + rho_j) / 2
  double delta2 = 0.0;      ///< delta^2 (with a local heat time)
  bool sheet = false;       ///< the sheet rule applies (SheetCoupling::kNormalConsistent)
  bool has_noise = false;   ///< sheet rule allowance 3 max(noise_i, noise_j); 0 without
  double slack = 0.0;       ///< sheet rule: allowed offset per unit chord length, sin(2 degrees)
  double margin = 0.0;      ///< the fast test's rounding margin per unit chord length
  double t = 0.0;           ///< heat time (local: the pair's time is t (rho_i + rho_j) / 2)
  double correction = 1.0;  ///< the cutoff correction kappa
  double scale = 0.0;       ///< kappa / (4 pi t^2) (one t)
  double inv4t = 0.0;       ///< 1 / (4 t) (one t)
};

/// The query point's values (the grid-ordered copies; unused ones may be anything).
struct PairQuery
{
  double x, y, z;    ///< position
  double nx, ny, nz; ///< unit normal (sheet rule)
  double noise;      ///< sheet noise (sheet rule with noise)
  double rho;        ///< local heat-time factor (local heat time)
  double area;       ///< Voronoi area (weights)
};

/** \brief A cell's candidates as a structure of arrays, read only at the candidates asked about.
 *  A candidate with a NaN coordinate is never coupled (a NaN distance is never within the
 *  radius). Arrays the rule does not use (normals without the sheet rule, noise without noise,
 *  rho without a local heat time) may be null. */
struct PairCandidates
{
  const double* x = nullptr;
  const double* y = nullptr;
  const double* z = nullptr;
  const double* nx = nullptr;
  const double* ny = nullptr;
  const double* nz = nullptr;
  const double* noise = nullptr;
  const double* rho = nullptr;
  const double* area = nullptr;
};

/// classifyPairs() statuses.
constexpr std::int64_t kPairNotCoupled = 0;
constexpr std::int64_t kPairCoupled = 1;
/// Within both radii, but the sheet rule's fast test did not accept it: the caller decides with
/// the exact rule (sheetCoupled in sheet_rule.h).
constexpr std::int64_t kPairUndecided = 2;

/** \brief For candidates k in [begin, end): d2[k] = |q - c_k|^2 and status[k].
 *
 * d2 is (qx - x_k)^2 + (qy - y_k)^2 + (qz - z_k)^2, summed in that order (the formula of
 * CellCandidates::distances). Status: kPairNotCoupled beyond the grid radius or (local heat time)
 * beyond the pair's cutoff; otherwise without the sheet rule kPairCoupled; with it kPairCoupled
 * when max(|n_q . e|, |n_k . e|) + margin |e| <= slack |e| + allowance (e = q - c_k), which
 * implies the exact sheet rule, else kPairUndecided. The query itself, if among the candidates,
 * gets kPairCoupled or kPairUndecided at d2 = 0: the caller skips it.
 * \param[out] d2, status written for [begin, end) */
void
classifyPairs(const HeatKernelPairRule& rule, const PairQuery& q, const PairCandidates& c, int begin, int end,
              double* d2, std::int64_t* status);

/** \brief hits[0, n) = the candidates k in [begin, end) whose status is not kPairNotCoupled, in
 *  ascending order; returns n. With AVX-512 (checked at run time) eight statuses at a time by a
 *  compress instruction; otherwise one at a time, branch-free.
 * \param[in] status as classifyPairs() wrote it, readable (any values) up to 7 entries past end
 * \param[out] hits room for end - begin + 8 entries (up to 8 past n are scratch) */
int
compactHits(const std::int64_t* status, int begin, int end, int* hits);

/** \brief w[p] = -S_qk for the coupled candidates k = pairs[p], p < n, from d2[k] (classifyPairs):
 *  (A_q A_k) (scale exp(-d2 inv4t)), or with a local heat time and t' = t (rho_q + rho_k) / 2,
 *  (A_q A_k) (correction / (4 pi t' t') exp(-d2 / (4 t'))). Both are symmetric in q and k bit
 *  for bit (the products and the sum commute). The exponential is expOfNonPositive(). */
void
pairWeights(const HeatKernelPairRule& rule, const PairQuery& q, const PairCandidates& c, const double* d2,
            const int* pairs, int n, double* w);

/** \brief y[i] = exp(x[i]) for x[i] <= 0 (positive arguments are taken as 0): the weights'
 *  exponential. Cody-Waite reduction by ln 2 and a degree-13 Taylor polynomial: within one ulp
 *  of the exact value (0.95 ulp at worst over 1.2 million arguments against long double in
 *  test_heat_kernel_pair_kernel.cpp), subnormal results included; the same bits on every CPU. */
void
expOfNonPositive(const double* x, int n, double* y);

} // namespace detail
} // namespace pcl_pbmh
