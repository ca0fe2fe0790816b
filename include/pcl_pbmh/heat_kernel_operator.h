/*
 * pcl_pbmh: assembly of the PB-MHB heat-kernel operator (paper eq. 3.5-3.7) and the rule that
 * chooses its heat time t and cutoff delta from the cloud itself.
 */
#pragma once

#include <pcl_pbmh/laplace_operator.h>
#include <pcl_pbmh/progress.h>

#include <Eigen/Core>

#include <limits>
#include <string>
#include <vector>

namespace pcl_pbmh {

/** \brief How pairs of points within delta are coupled. */
enum class SheetCoupling {
  /// The paper's Euclidean delta-ball: every pair within delta is coupled.
  kEuclideanBall,
  /// Couple i and j only if the chord d = p_j - p_i is as inclined to both tangent planes as the
  /// turning of the normal between them explains: max(|n_i . d|, |n_j . d|) <= |d| (sin(theta/2) +
  /// sin 2 deg), theta the angle between the unoriented normals. On one smooth sheet the chord makes
  /// the angle theta/2 with both tangent planes (exactly on a sphere; at most that in any direction
  /// on any surface, since the normal turns at least as fast as the normal curvature), and 2 degrees
  /// absorb normal-estimation error. Across a gap (two sides of a thin part, nested shells, close
  /// tubes) the normals are nearly parallel but the chord climbs the gap: such pairs are not coupled
  /// unless their tangential offset exceeds ~2.5x the gap, i.e. only for gaps below ~0.4 delta.
  /// On noisy clouds the offset the normals do not explain is noise rather than a gap: each point's
  /// RMS unexplained offset over its neighbours within 2h (estimateSheetNoise) is allowed 3 times.
  kNormalConsistent,
};

/** \brief Options for the heat time t and the cutoff radius delta (all lengths in input units). */
struct HeatKernelOptions
{
  ParameterRule rule = ParameterRule::kAutomatic;
  /// kRelativeToSpacing: t = t_factor * h^2.
  double t_factor = 0.5;
  /// kExplicit: t in squared input units; delta in input units (0 = cutoff_factor * sqrt(t)).
  double t = 0.0;
  double delta = 0.0;
  /// delta = cutoff_factor * sqrt(t) for the relative rule; the automatic rule's largest cutoff
  /// (see cutoff_error_share). A hard cutoff at 6 loses 0.12 % of the kernel's second moment; the
  /// correction below restores it in the continuum, but on a lattice the discrete set of points
  /// inside the cutoff circle leaves up to 7e-4 of it (measured on the paper's cylinder); at 7 both
  /// effects are below 6e-5.
  double cutoff_factor = 7.0;
  /// Automatic rule: delta = c' sqrt(t) with c' the smallest factor <= cutoff_factor whose
  /// truncated second-moment tail (1 + u) e^-u, u = c'^2 / 4, is at most this share of the moment
  /// error at the chosen t (HeatTimeSelection::chosen_error): the cutoff's error is kept an order
  /// below the sampling error the same test measures. Quasi-uniform clouds (moment error 1e-4 to
  /// 1e-3) keep 7; a cloud that passes the tolerance of 0.025 gets at least 6.0, which is where
  /// uniformly random clouds land (0.73x the nonzeros; their eigenvalue errors measured unchanged
  /// at 4k-64k points, docs/OPERATOR.md "Cutoff"). 0 = always cutoff_factor.
  double cutoff_error_share = 0.05;
  /// Automatic rule: lower bound of c' (reached only by clouds that fail the moment tolerance).
  double smallest_cutoff_factor = 5.0;
  /// Scale the kernel by 1 / (1 - e^-u (1 + u)), u = delta^2 / 4t, so the truncated kernel has the
  /// untruncated second moment (exact for quadratic fields in flat space).
  bool correct_cutoff = true;
  /// kPaper: t = eps^(1 / (2 + xi)) with eps the sampling density (largest sampling radius) and
  /// delta = 10 eps, as in the paper's section 3.3. Not scale invariant.
  double paper_xi = 0.1;
  double paper_epsilon = 0.0; ///< 0 = estimate as the largest cell radius (or 0.75 h if unknown)
  SheetCoupling coupling = SheetCoupling::kNormalConsistent;
  /// Automatic rule: candidates t = c h^2, c = sqrt(2)^k, k = 0..4 (1 ... 4); the first whose
  /// kernel moments pass `moment_tolerance` is used. The ladder starts at h^2, not lower: on
  /// quasi-uniform spheres t = 0.5 h^2 passes the moment test too and gives the same eigenvalues,
  /// but eigenvectors twice as rough (E_inf 0.00079 vs 0.00024 at 1,000 Fibonacci points, 0.00045
  /// vs 0.00012 at 4,000) and a 1.5e-3 instead of 4e-4 error on the paper's cylinder. Above 4 h^2
  /// the operator gets too dense for million-point clouds (only the aliasing steps of scan-line
  /// clouds go there, see raise_heat_time_for_aliasing); when no candidate passes, the one with
  /// the smallest error is used and HeatTimeSelection::converged is false.
  double moment_tolerance = 0.025;
  /// Automatic rule: at most this many regula-falsi steps (log error against log t, aimed at 0.97
  /// of the tolerance) between the last failing and the first passing candidate, each measuring
  /// one more t, until one passes; the smallest passing t is used. 0 = the ladder's own value.
  int refinement_steps = 2;
  /// Automatic rule: number of points on which the moments are measured (deterministic stride).
  int moment_samples = 2000;
  /// Automatic and relative rules: let the heat time follow the local sampling density,
  /// t_i = t rho_i with rho_i = local mean cell area / h^2 (estimateLocalHeatTimeScale), and couple
  /// i and j with t_ij = t (rho_i + rho_j) / 2 and cutoff delta_ij = delta sqrt((rho_i + rho_j) / 2).
  /// Why this is still a Laplacian: the kernel G_t(r) / t has a second moment independent of t, so
  /// a symmetric, slowly varying t_ij adds no first-order drift term (the derivative of that moment
  /// with respect to t vanishes); S stays symmetric, positive semidefinite, with S 1 = 0.
  /// Off by default, because it measured better only where the density really varies (docs/
  /// OPERATOR.md, "Local heat time", 2026-12-20): unit spheres whose hemispheres differ 5:1 and
  /// 20:1 in density have their worst band-1..3 error go from 0.95 % to 0.23 % and from 2.0 % to
  /// 1.1 % with fewer nonzeros, but uniformly random clouds get 1.5x the nonzeros and mixed
  /// accuracy (4,000 points: 0.91 % -> 1.0 %; 16,000: 0.41 % -> 0.08 %): their density fluctuates
  /// on the kernel's own scale and the moment rule then picks a wider kernel. Where one t leaves
  /// part of the cloud unresolved, the automatic rule turns to it by itself
  /// (local_heat_time_where_unresolved). The "corrected" eigenvalues use the single reference
  /// t and are not meaningful with a local t. The extrapolated ones are: doubling every t_ij
  /// removes the linear bias whatever rho, and the reference-t correction inside them only changes
  /// second-order terms where rho != 1. Explicit and paper rules
  /// always use one t.
  bool local_heat_time = false;
  /// Automatic rule with local_heat_time off: the selection is made again with the local heat
  /// time, and HeatTimeSelection records the switch, where the cloud holds a part sampled far more
  /// coarsely than the rest (a small object scanned from afar beside a near one, a density that
  /// falls with the distance to the scanner): where its density contrast at the samples
  /// (HeatTimeSelection::sampled_density_ratio) is at least kSampledDensityRatio. Clouds of one
  /// density (1.00-1.32 measured, noisy and strongly curved ones included) never switch.
  /// Measured: a 500-point unit sphere beside an 8,000-point one, lambda_1 of the sparse sphere
  /// 0.73 with one t, 2.00 with the switch; a 1,000-point one beside an 8,000-point one -18 % with
  /// one t (-9 % raw), -0.05 % with the switch (docs/OPERATOR.md, "Local heat time"). Until
  /// 2026-12-24 the evidence was a share of unresolved samples (the name of this option comes
  /// from then), which missed the second case. Set false to keep one t whatever the cloud. Acted
  /// on by PointLaplacian (and so ManifoldHarmonics and the tools); a direct caller of
  /// selectHeatKernelParameters() gets the measure and decides itself.
  bool local_heat_time_where_unresolved = true;
  /// Automatic rule: after the moment test, raise t by sqrt(2) while the median error of the
  /// kernel's tangent second moment (HeatTimeSelection::trace_error) is a deficit that shrinks by
  /// more than kAliasingTolerance in that step, and the moment test's error there stays within its
  /// tolerance (or gets no worse), up to kLargestAliasingFactor h^2 (nonzeros grow with t: rings
  /// 8x denser along than across went from 150 to 266 per row). The moment test measures
  /// the kernel's mass and the shape of its second moment; on a lattice much finer along one
  /// direction than across (scan lines, rings of a turntable scan) the second moment across the
  /// lines falls short by the same amount at every point, which that test's 90th percentile
  /// tolerance (set for the random errors of irregular clouds, which average out in the
  /// eigenvalues) lets through, and which enters every eigenvalue at first order: rings 8x denser
  /// along than across had lambda_1 4.4 % low raw and 8.8 % low extrapolated (docs/OPERATOR.md,
  /// "Directional aliasing"). Aliasing falls off exponentially in t, while curvature makes the
  /// deficit grow with t and noise makes the error positive, so such clouds keep their t; random
  /// clouds keep theirs because the moment test already gives them t >= 2.7 h^2, where their
  /// deficit no longer shrinks (at smaller t it does: the test is not meant to separate them
  /// there). Set false to keep the moment test's t.
  bool raise_heat_time_for_aliasing = true;
  /// Number of nearest points (self included) whose mean cell area sets rho_i. 64 points cover a
  /// radius of ~4.5 local spacings (about the kernel's reach at t = h^2) and average the cell-area
  /// noise of an irregular cloud down to ~7 %; 16 followed a density jump more closely but was noisier.
  int local_heat_time_neighbours = 64;
};

/** \brief Record of how the automatic rule decided (one entry per candidate tried). */
struct HeatTimeSelection
{
  std::vector<double> factors;      ///< candidate c (t = c h^2): the ladder, refinement steps, then aliasing probes (the last one may be the step not taken)
  std::vector<double> moment_error; ///< 90th percentile over the samples of the moment error at c
  double chosen_factor = 0.0;
  double chosen_error = 0.0;  ///< moment error at chosen_factor
  double cutoff_factor = 0.0; ///< delta / sqrt(t) used
  bool converged = true; ///< false if no candidate passed (the one with the smallest error is used)
  /// Share of the samples (those that vote) whose moment error at chosen_factor exceeds
  /// kUnresolvedMomentError: points the chosen t does not resolve at all, which the 90th
  /// percentile lets through when they are fewer than a tenth of the cloud (a sparse object beside
  /// a dense one; noise or curvature on the kernel's scale raise it too). Reported (the tools print
  /// it where the rule switched); from 2026-12-20 to 2026-12-24 above 1 % it was the evidence for
  /// the switch to a local heat time, which is now sampled_density_ratio (docs/OPERATOR.md).
  double unresolved_share = 0.0;
  /// The cloud's density contrast measured at the samples: 99th percentile over the median of
  /// the local mean cell area over h^2, the mean over the local_heat_time_neighbours nearest
  /// coupled points (ties included) among those the rule collects, out to 7 sqrt(4 h^2): the
  /// same value as estimateLocalHeatTimeScale()'s rho where the cells are below ~10 h^2 and no
  /// other sheet is near, the mean over that radius where they are larger. 1.00-1.32 on clouds
  /// of one density (27 measured: random, blue-noise and Fibonacci spheres, tori, noisy spheres);
  /// 3 on the paper's 3:1 non-uniform sphere; 8 for an 8,000- and a 1,000-point sphere side by
  /// side. From kSampledDensityRatio up, PointLaplacian turns to a local heat time; after that
  /// switch this is still the one-t selection's value, the one the decision used. NaN if no
  /// sample had a neighbour with a positive finite area.
  double sampled_density_ratio = std::numeric_limits<double>::quiet_NaN();
  /// Whether PointLaplacian turned to a local heat time (sampled_density_ratio); the other fields
  /// then describe the selection with the local heat time, except sampled_density_ratio and this
  /// one-t unresolved share.
  bool switched_to_local_heat_time = false;
  double one_t_unresolved_share = 0.0;
  /// Per entry of `factors`: median over the samples of the signed relative error of the kernel's
  /// tangent second moment, tr(sum_j A_j G_t(p_i, p_j) d_t d_t^T) / (4 t) - 1 (continuous value 4 t,
  /// times the share the cutoff keeps). Negative where the sampling is too coarse for t along some
  /// direction (falls off exponentially in t) or from curvature (about -2 t / R^2 on a sphere of
  /// radius R, growing with t); noise makes it positive.
  std::vector<double> trace_error;
  /// Number of sqrt(2) steps by which the rule raised t above the moment test's choice for
  /// directional aliasing (HeatKernelOptions::raise_heat_time_for_aliasing); 0 on clouds without.
  int aliasing_steps = 0;
  /// True if an aliasing step was taken and the next one would exceed kLargestAliasingFactor h^2:
  /// the remaining aliasing was not measured and may still bias the eigenvalues.
  bool aliasing_unresolved = false;
};

/** \brief Shrink of |HeatTimeSelection::trace_error| over one sqrt(2) step of t above which that
 *  step is taken for directional aliasing: 0.2 % of the second moment. At the t the moment test
 *  gives them, uniformly random clouds' median error does not shrink (20,000 points on a sphere:
 *  -0.53 % at 2.83 h^2, -0.58 % at 4; what is left of it after curvature's -2 t / R^2 shrinks by
 *  ~0.1 %), and quasi-uniform, noisy and curved ones' does not either; rings 8x denser along than
 *  across shrank by 1.7 % at the moment test's t (1.27 h^2) and by less than 0.2 % one step later.
 *  What the rule leaves is then of the order of this tolerance in the median, about twice that
 *  across the lines, and the extrapolated eigenvalues double it again (rings 8x: lambda_1 -0.6 %
 *  raw, -1.1 % extrapolated). */
constexpr double kAliasingTolerance = 0.002;
/** \brief Largest t / h^2 the aliasing steps reach (8: ~1,200 nonzeros per row at the full
 *  cutoff). Rings 20x denser along than across needed ~5.7. */
constexpr double kLargestAliasingFactor = 8.0;

/** \brief A sample's moment error (max(|m0 - 1|, anisotropy of M2)) above which its kernel does
 *  not resolve its neighbourhood at all. The 90th percentiles the rule tests are 1e-4 to 0.025 on
 *  every cloud it resolves, and no sample of the random, Fibonacci and open clouds measured
 *  (spheres, a square, a hemisphere) exceeded 0.25 at the chosen t (their 99th percentiles
 *  0.0003-0.18); the 500-point sphere beside an 8,000-point one, whose eigenvalues
 *  then came out 63 % low, measured 0.3-0.4 on every sample. */
constexpr double kUnresolvedMomentError = 0.25;
/** \brief HeatTimeSelection::sampled_density_ratio from which PointLaplacian turns to a local heat
 *  time: 4. Measured 2026-12-24 (docs/OPERATOR.md, "Local heat time"; band-1 errors of the
 *  reported eigenvalues): clouds of one density 1.00-1.32 (27 clouds, random ones from 300 points
 *  up, where the local t is worse); from 4 up one t was 0.5-18 % off and the local t within
 *  0.02-0.3 % on the sweep's clouds (two Fibonacci spheres 8x apart in density: -18.1 % against
 *  -0.05 %; a 20x density gradient -6.4 % against -0.3 %; spheres of radius 0.5 and 1.5 at the
 *  same point count -7.3 % against -0.02 %), but 4.2 % against 3.1 % on a 20:1 hemisphere jump
 *  whose sparse half has only 150 points; below 4 the gain was at most 0.4 points at up to 20 %
 *  more nonzeros (the paper's 3:1 non-uniform sphere: -0.27 % against -0.18 %). */
constexpr double kSampledDensityRatio = 4.0;
/** \brief 99th percentile over the median of the local heat-time factors rho_i
 *  (estimateLocalHeatTimeScale): how much coarser, in cell area, the coarsest percent of the cloud
 *  is sampled than its typical part, over every point (HeatTimeSelection::sampled_density_ratio is
 *  the same measure at the automatic rule's samples). 1 on a cloud of one density; 16 for a
 *  500-point sphere beside an 8,000-point one of the same size. NaN for an empty input. */
double
coarsePartDensityRatio(const Eigen::VectorXd& heat_time_scale);

/** \brief Sampling spacing h = sqrt(median cell area) (robust to a few huge or tiny cells). */
double
spacingFromAreas(const Eigen::VectorXd& areas);

/** \brief The same over distinct sites: m coinciding points share one cell (VoronoiAreaEstimation
 *  gives each area / m and multiplicity m), so the site's cell area is area * m and the site counts
 *  once in the median. Without this a cloud stored twice over (two identical scans merged) would
 *  get h / sqrt(2) and so t / 2 (measured: every point x5, lambda_1 -2.4 %; x10, -5 %). With every
 *  multiplicity 1 it equals spacingFromAreas(areas) bit for bit.
 *  \param[in] areas N cell areas (non-finite or non-positive entries are skipped)
 *  \param[in] multiplicity N counts >= 1 (PointVoronoiArea::multiplicity) */
double
spacingFromAreas(const Eigen::VectorXd& areas, const Eigen::VectorXi& multiplicity);

/** \brief Per-point heat-time factor rho_i (HeatKernelOptions::local_heat_time): the mean cell
 *  area of the `neighbours` nearest points of i (self included; every point tied with the last one
 *  is included too, so the result does not depend on the point order) divided by h^2. 1 on a
 *  uniform cloud; dimensionless, so scale, rotation and translation invariant.
 * \param[in] points 3 x N (finite), areas N (> 0), spacing h > 0 (spacingFromAreas)
 * \return N values > 0 */
Eigen::VectorXd
estimateLocalHeatTimeScale(const Eigen::Matrix3Xd& points, const Eigen::VectorXd& areas, double spacing,
                           int neighbours = 64, unsigned int num_threads = 0);

/** \brief Per-point noise of the sheet: RMS over the neighbours within 2h of the chord's offset from
 *  the tangent planes that the turning of the normals does not explain (0 on a smooth sheet,
 *  about the noise amplitude on a noisy one). Points 3 x N, unit normals 3 x N; returns N values
 *  in input units. Used by SheetCoupling::kNormalConsistent. */
Eigen::VectorXd
estimateSheetNoise(const Eigen::Matrix3Xd& points, const Eigen::Matrix3Xd& normals, double spacing,
                   unsigned int num_threads = 0);

/** \brief Choose t (and delta) for a cloud. Points 3 x N, unit normals 3 x N, areas N (> 0), h from
 *  spacingFromAreas.
 *
 * Automatic rule: for each candidate t, on up to `moment_samples` points, measure the discrete
 * kernel mass m0 = sum_j A_j G_t(p_i, p_j) (G_t = exp(-r^2/4t) / 4 pi t, self included, truncated
 * at delta, pairs filtered by the sheet coupling rule) and the tangent second-moment tensor
 * M2 = sum_j A_j G_t (P d_ij)(P d_ij)^T with P = I - n n^T. In the continuum m0 = 1 (minus the known
 * truncation loss) and M2 is isotropic in the tangent plane on any smooth surface to first order;
 * both quantities are chosen because curvature barely changes them (the size of M2 shrinks by
 * O(t kappa^2), which is why it is not tested: on a 1,000-point sphere that alone is 1.3 %).
 * The error of a point is max(|m0 - 1|, (e_max - e_mid) / (e_max + e_mid)) with e the eigenvalues of
 * M2: the anisotropy catches sampling too coarse along one direction (a lattice finer along one
 * axis) and too irregular for the kernel;
 * the smallest t whose 90th-percentile error is within `moment_tolerance` wins. A high percentile,
 * not the median, so that the sparsest tenth of a non-uniform cloud is resolved too. Points whose
 * kernel is cut by a boundary (kernel centroid displaced by more than 0.3 sqrt(t) in the tangent
 * plane; a half-plane displaces it by 1.13 sqrt(t)) do not vote: no t would fix them, and neither
 * do non-finite samples. The samples are a fixed stride through the point indices; each one's
 * neighbourhood is collected once (one pass over the cloud, no index over all N points) and summed
 * in a geometric order (distance, then coordinates). Scale, rotation and translation invariant:
 * everything is measured in units of h.
 * \throws std::invalid_argument for the automatic rule without a positive spacing (finite square),
 *         and for an option outside its range (a NaN or non-positive tolerance, cutoff factor or
 *         t_factor, a negative or NaN delta, fewer than one sample or neighbour, ...), named in the
 *         message
 */
void
selectHeatKernelParameters(const Eigen::Matrix3Xd& points, const Eigen::Matrix3Xd& normals,
                           const Eigen::VectorXd& sheet_noise, const Eigen::VectorXd& areas,
                           const Eigen::VectorXd& heat_time_scale, double spacing,
                           double paper_epsilon, const HeatKernelOptions& options, OperatorParameters& parameters,
                           HeatTimeSelection* selection = nullptr);

/** \brief Assemble the PB-MHB operator S = -Q, M = B = diag(A) (paper eq. 3.5-3.7):
 *  Q_ij = kappa A_i A_j exp(-|p_i - p_j|^2 / 4t) / (4 pi t^2) for coupled pairs within delta,
 *  Q_ii = -sum_j Q_ij, kappa = parameters.cutoff_correction. With a heat_time_scale rho, t and
 *  delta^2 of a pair are parameters.t and parameters.delta^2 times (rho_i + rho_j) / 2.
 * \param[in] points 3 x N (finite)
 * \param[in] normals 3 x N unit normals (any orientation); only read for kNormalConsistent
 * \param[in] sheet_noise N values from estimateSheetNoise (empty = 0); only read for kNormalConsistent
 * \param[in] areas N cell areas > 0
 * \param[in] heat_time_scale N factors rho_i > 0 (estimateLocalHeatTimeScale), or empty for one t
 * \param[in] parameters t, delta, ... (from selectHeatKernelParameters)
 * \param[in] coupling pair rule
 * \param[in] num_threads 0 = all cores; the result is bit-identical for any count
 * \param[in] progress optional: the finished fraction, from inside the two parallel passes over the
 *            grid cells (counting the nonzeros of every row: 0 to 0.5; filling them: 0.5 to 1), on
 *            the calling thread, ending with 1 (see ProgressCallback); the result does not depend on it
 * \return the operator; S is bitwise symmetric with exact zero row sums up to round-off
 * \throws std::length_error before allocating S if its nonzeros exceed 2^31 - 1 (Eigen's int
 *         index) or its 12 bytes per nonzero exceed processMemoryBytes() (an explicit t or delta far
 *         above the spacing couples almost every pair: N^2 nonzeros)
 */
LaplaceOperator
assembleHeatKernelOperator(const Eigen::Matrix3Xd& points, const Eigen::Matrix3Xd& normals,
                           const Eigen::VectorXd& sheet_noise, const Eigen::VectorXd& areas,
                           const Eigen::VectorXd& heat_time_scale, const OperatorParameters& parameters,
                           SheetCoupling coupling, unsigned int num_threads = 0,
                           const ProgressCallback& progress = ProgressCallback());

} // namespace pcl_pbmh
