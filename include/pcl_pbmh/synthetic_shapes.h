/*
 * pcl_pbmh: deterministic synthetic point clouds of the paper's test shapes.
 *
 * Used by the tests, the benchmarks, the pcl_pbmh_generate tool and the demo. Every generator
 * returns exact positions (up to float rounding of pcl::PointNormal) and exact analytic unit
 * outward normals, plus the shape's own parameters per point.
 */
#pragma once

#include <pcl/point_cloud.h>
#include <pcl/point_types.h>

#include <Eigen/Core>

#include <cstddef>
#include <cstdint>
#include <string>

namespace pcl_pbmh {

/** \brief How points are distributed over a surface.
 *
 * All random schemes draw from std::mt19937_64 seeded by the caller's seed, with this library's
 * own conversion of the 64-bit integers to doubles (not the implementation-defined
 * std::uniform_real_distribution / std::normal_distribution), so a seed gives the same cloud on
 * every platform with IEEE doubles and the same libm.
 */
enum class Sampling {
  kFibonacci,  ///< deterministic quasi-uniform: golden-angle spiral / Fibonacci lattice (area-uniform)
  kRandom,     ///< i.i.d. area-uniform random points
  kBlueNoise,  ///< area-uniform random points with a minimum separation (Poisson-disk), n exactly
  kNonUniform, ///< two halves, each quasi-uniform, one three times denser than the other
};

/** \brief Parse "fibonacci" | "random" | "blue" | "nonuniform" (exact, lower case).
 * \return false for any other name (s unchanged) */
bool
parseSampling(const std::string& name, Sampling& s);

/** \brief Name of a sampling scheme, as accepted by parseSampling(). */
const char*
samplingName(Sampling s);

/** \brief A synthetic cloud: points with exact normals and their surface parameters.
 *
 * The cloud is unorganized (height 1, width N) and dense; `curvature` is 0 (it is not an
 * estimate of anything here). On invalid arguments a generator prints a PCL_ERROR and returns an
 * empty sample (cloud.size() == 0, uv 2 x 0); it never throws.
 */
struct ShapeSample
{
  pcl::PointCloud<pcl::PointNormal> cloud; ///< positions and exact unit outward normals
  Eigen::Matrix2Xd uv;                     ///< 2 x N, the shape's parameters per point (see each generator)
};

/** \brief Sphere of radius `radius` centred at the origin, n points.
 *
 * - kFibonacci: golden-angle spiral, z_i = 1 - (2i + 1) / n, azimuth_i = i * pi (3 - sqrt 5);
 *   quasi-uniform, deterministic (seed unused).
 * - kRandom: i.i.d. uniform on the sphere (z uniform in [-1, 1], azimuth uniform).
 * - kBlueNoise: Poisson-disk: i.i.d. candidates accepted greedily when farther than d from every
 *   accepted point; d is the largest found (by bisection) that still yields n points, about
 *   0.8 to 0.9 of the spacing of a hexagonal lattice with n points. Exactly n points.
 * - kNonUniform: the paper's non-uniform model (Fig. 4c, 2,475 points): the upper hemisphere
 *   (z > 0) holds n_upper = round(0.75 n) points, the lower n_lower = n - n_upper, each
 *   hemisphere a golden-angle spiral of its own (z_i = 1 - (i + 1/2) / n_upper above,
 *   z_i = -(i + 1/2) / n_lower below), so the upper half is three times denser. Upper points
 *   come first (indices 0 .. n_upper - 1). Deterministic (seed unused).
 *
 * uv = (polar angle theta in [0, pi] from +z, azimuth phi in [0, 2 pi)), i.e.
 * p = radius (sin theta cos phi, sin theta sin phi, cos theta). Normal = p / radius.
 * \param[in] n number of points (0 gives an empty sample)
 * \param[in] radius > 0, input length units
 */
ShapeSample
makeSphere(std::size_t n, Sampling sampling, std::uint64_t seed = 1, double radius = 1.0);

/** \brief The paper's cylinder (section 5.1): x = r cos alpha, y = r sin alpha, z = v.
 *
 * Regular grid of n_around x n_along points (default 300 x 301 = 90,300), alpha_i = 2 pi i /
 * n_around, v_k = height k / (n_along - 1) in [0, height] (both rims included, open ends).
 * Point index = k * n_around + i, i.e. ordered by v as in the paper's Fig. 3.
 * uv = (alpha, v). Normal = (cos alpha, sin alpha, 0).
 * \param[in] n_around >= 3
 * \param[in] n_along >= 2
 * \param[in] radius, height > 0
 */
ShapeSample
makeCylinder(int n_around = 300, int n_along = 301, double radius = 1.0, double height = 4.0);

/** \brief Ring torus around the z axis, major radius R, minor radius r (R > r > 0):
 * p(u, v) = ((R + r cos v) cos u, (R + r cos v) sin u, r sin v), u, v in [0, 2 pi).
 *
 * Implicit equation (sqrt(x^2 + y^2) - R)^2 + z^2 = r^2. The area element is
 * r (R + r cos v) du dv, so area-uniform sampling is denser (in v) on the outer side.
 * - kFibonacci: Fibonacci lattice in the unit square (s_i = (i + 1/2) / n, t_i = frac(i / golden
 *   ratio)) mapped by u = 2 pi t_i and v = F^-1(s_i), F the normalised area CDF of v
 *   (R v + r sin v) / (2 pi R): quasi-uniform, deterministic.
 * - kRandom: i.i.d. area-uniform (u uniform, v by rejection on (R + r cos v)).
 * - kBlueNoise: Poisson-disk as for the sphere, n exactly.
 * - kNonUniform: the half y >= 0 (u in [0, pi)) gets round(0.75 n) points, the other half the rest,
 *   each half a Fibonacci lattice of its own: three times denser on the y >= 0 side.
 * uv = (u, v). Normal = (cos v cos u, cos v sin u, sin v).
 */
ShapeSample
makeTorus(std::size_t n, Sampling sampling, std::uint64_t seed = 1, double major = 1.0, double minor = 0.35);

/** \brief Implicit function of the two-hole torus ("Eight") of makeEight(), and its gradient.
 *
 * F(x, y, z) = E(x, y) psi(x - c, y) psi(x + c, y) + (z / s)^2, with
 * E = (x / a)^2 + (y / b)^2 - 1 (the outer ellipse), psi(X, Y) = (rho^2 - X^2 - Y^2) /
 * (rho^2 + X^2 + Y^2) (negative outside a hole of radius rho), and a = 1.6, b = 0.9, c = 0.7,
 * rho = 0.35, s = 0.6. The surface F = 0 is the double cover z = +-s sqrt(-E psi psi) of the
 * planar region "ellipse minus two disks": closed, smooth (grad F != 0 on it), genus 2 (the
 * tests check Gauss-Bonnet, integral of K dA = -4 pi, to 5 %), symmetric
 * under x -> -x, y -> -y and z -> -z. F < 0 inside, so grad F points outward.
 * \param[in] p a point
 * \param[out] gradient if not null, grad F at p
 * \return F(p) (not a distance: divide by |grad F| for a first-order distance)
 */
double
eightImplicit(const Eigen::Vector3d& p, Eigen::Vector3d* gradient = nullptr);

/** \brief Two-hole torus ("Eight", paper Fig. 7): the surface eightImplicit() = 0, n points.
 *
 * Points are Poisson-disk (blue-noise) samples: area-uniform random candidates (uniform points in
 * a thin shell |F| / |grad F| < 0.02, projected onto the surface by Newton steps along grad F to
 * |F| / |grad F| < 1e-12), accepted greedily with a minimum separation d on the handle x < 0 and
 * d / sqrt(density_ratio) on the handle x >= 0, d the largest (bisection) that yields n points.
 * So density_ratio is the ratio of points per area, (x >= 0) / (x < 0) (1 = uniform), and the
 * two halves, which have equal areas, get about n ratio / (1 + ratio) and n / (1 + ratio) points.
 * uv = (x, y): the point of the planar region the point lies over (z tells the sheet).
 * Normal = grad F / |grad F|.
 * \param[in] n number of points (>= 1)
 * \param[in] density_ratio in [1/100, 100]
 */
ShapeSample
makeEight(std::size_t n, double density_ratio = 1.0, std::uint64_t seed = 1);

/** \brief Unit square [0, 1]^2 on a regular n_side x n_side grid (paper: 101 x 101), optionally
 *  folded isometrically along v = 0.5 (paper Fig. 12: 30, 70, 120 degrees).
 *
 * u_i = i / (n_side - 1), v_k = k / (n_side - 1); point index = k * n_side + i.
 * Flat: p = (u, v, 0), normal (0, 0, 1). Folded by theta = fold_degrees: the half v <= 0.5 stays,
 * the half v > 0.5 is rotated about the line y = 0.5, z = 0 (the x axis direction) by theta:
 * p = (u, 0.5 + (v - 0.5) cos theta, (v - 0.5) sin theta), normal (0, -sin theta, cos theta).
 * theta > 0 lifts that half towards +z; theta = 0 is flat; the dihedral angle between the faces
 * is 180 - |theta| degrees. Points on the fold line (v = 0.5, present when n_side is odd) get the
 * bisector normal (0, -sin(theta / 2), cos(theta / 2)).
 * uv = (u, v), the intrinsic coordinates: the fold is an isometry, so distances measured within a
 * face equal uv distances.
 * \param[in] n_side >= 2
 * \param[in] fold_degrees in (-180, 180)
 */
ShapeSample
makeSquare(int n_side = 101, double fold_degrees = 0.0);

/** \brief Unit sphere with Gaussian radial noise (paper Fig. 9).
 *
 * Directions are the golden-angle spiral of makeSphere(n, kFibonacci); point i is placed at
 * radius 1 + amplitude * g_i, g_i standard normal (Box-Muller on this library's uniform doubles,
 * seeded by `seed`). With one_sided only points with x < 0 get noise (the others stay at radius 1);
 * the noise values are drawn for every point anyway, so the noisy side is the same with and
 * without one_sided for a seed. Normals are the unit sphere's (the unit direction), uv = (theta,
 * phi) of that direction as in makeSphere().
 * \param[in] amplitude >= 0, standard deviation in units of the radius
 */
ShapeSample
makeNoisySphere(std::size_t n, double amplitude, std::uint64_t seed = 1, bool one_sided = false);

/** \brief Largest n any generator accepts (2^27 = 134,217,728 points, about 6 GB of PointNormal):
 *  larger requests are refused with a PCL_ERROR rather than exhausting memory. */
constexpr std::size_t kMaxSyntheticPoints = std::size_t(1) << 27;

} // namespace pcl_pbmh
