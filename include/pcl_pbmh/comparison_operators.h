/*
 * pcl_pbmh: the operators the paper compares PB-MHB against (sections 3.5 and 5.2):
 * Belkin et al.'s L_P^t, its symmetrisation, and three graph Laplacians on the epsilon-ball graph.
 */
#pragma once

#include <pcl_pbmh/laplace_operator.h>
#include <pcl_pbmh/radius_graph.h>

#include <Eigen/Core>

namespace pcl_pbmh {

/** \brief Belkin et al.'s point-cloud Laplacian L_P^t (paper eq. 3.8), or its symmetrisation.
 *
 * For every point p (row i), its delta-neighbourhood (the graph row, delta = graph.radius) and p
 * itself are projected onto p's tangent plane (through p, normal n_p) and Delaunay-triangulated
 * there (Delaunay2D). The sub-mesh K_{delta/2} keeps the triangles whose three vertices lie within
 * delta/2 of p, measured as the **3D Euclidean distance** |p - q| of the original points (the
 * graph's squared distance <= delta^2 / 4; p itself is at distance 0). Then
 *
 *   (L f)(p) = 1/(4 pi t^2) sum_{sigma in K_{delta/2}} vol(sigma)/3 sum_{q in V(sigma)}
 *              exp(-|p - q|^2 / 4t) (f(q) - f(p)),
 *
 * with vol(sigma) the area of the *projected* triangle (in the tangent plane) and |p - q| the 3D
 * distance (paper: |p - Phi(q)|, Phi = inverse projection). So row i of L has, for every vertex q
 * of K_{delta/2} other than p, the weight w_pq = 1/(4 pi t^2) exp(-|p-q|^2/4t) A_q / 3, where A_q
 * is the total area of the kept triangles around q, and L_pp = -sum_q w_pq.
 *
 * Result (sign convention of LaplaceOperator, L = -M^-1 S):
 *  - symmetrize = false: S = -L (N x N, **not symmetric**: w_pq != w_qp in general), mass = 1,
 *    symmetric = false, type kBelkin. S * 1 = 0 (each row sums to zero up to rounding).
 *  - symmetrize = true: S = -(L + L^T)/2, bitwise symmetric, mass = 1, type kBelkinSymmetrized.
 *    This is the paper's "trivial extension"; note that S * 1 = -(L^T 1)/2 is **not** zero in
 *    general (the column sums of L are not), so constants are not in its null space and S need not
 *    be positive semidefinite: one reason it "does not converge at all" (paper section 5.1).
 *
 * Rows that get no weight are zero rows (no stored entries): points with a non-finite coordinate
 * or normal, a zero normal, or no triangle of K_{delta/2} (e.g. all neighbours farther than
 * delta/2, or all projected neighbours collinear). Coincident projected points are triangulated
 * once (Delaunay2D keeps the lowest local index; p is local index 0, so p itself is always kept).
 * Index subsets are not supported: the operator is built over all N points.
 *
 * \param[in] points 3 x N coordinates, input units
 * \param[in] normals 3 x N tangent-plane normals (normalised here; orientation irrelevant)
 * \param[in] graph epsilon-ball graph of `points` with radius delta (buildRadiusGraph)
 * \param[in] t heat time, > 0, squared input units
 * \param[in] symmetrize return -(L + L^T)/2 instead of -L
 * \param[in] num_threads OpenMP threads, 0 = all cores; the result does not depend on it
 * \return the operator; on invalid input (sizes that disagree, t or radius not positive finite,
 *         malformed graph, more than 2^31 - 1 non-zeros, or more than processMemoryBytes() for
 *         them) PCL_ERROR and an operator with size() 0
 */
LaplaceOperator
buildBelkinOperator(const Eigen::Matrix3Xd& points, const Eigen::Matrix3Xd& normals, const RadiusGraph& graph,
                    double t, bool symmetrize, unsigned int num_threads = 0);

/** \brief Graph Laplacians of the paper's section 5.2, on the epsilon-ball graph
 * (A_ij = 1 for an edge, d_i = degree of point i). */
enum class GraphLaplacianKind {
  kNormalized, ///< G = I - D^-1/2 A D^-1/2: S = G, M = I (type kGraphNormalized)
  kKirchhoff,  ///< K = D - A: S = K, M = I (type kGraphKirchhoff)
  kTutte,      ///< T = I - D^-1 A: S = D - A, M = D, so L = -M^-1 S = -T exactly (type kGraphTutte)
};

/** \brief Build a graph Laplacian as a LaplaceOperator (S symmetric positive semidefinite).
 *
 * Null spaces: K 1 = 0 and (D - A) 1 = 0 exactly (integer arithmetic); for the normalised
 * Laplacian it is G D^{1/2} 1 = 0 (up to rounding), **not** G 1 = 0.
 *
 * Tutte: the paper (section 5.2) leaves T out as "not symmetrizable". It is: T = D^-1 (D - A) is
 * self-adjoint for the inner product <f, g> = f^T D g, so it is represented exactly as the
 * symmetric pair S = D - A, M = D, and its eigenvalues (those of S h = lambda D h) are real and
 * >= 0. It is the random-walk Laplacian, with the same spectrum as G.
 *
 * Isolated points (degree 0, including non-finite points, which the graph leaves unconnected):
 * a zero row and column in S and unit mass, so L e_i = 0 for them (no division by zero; for
 * Tutte this replaces the literal I - D^-1 A row e_i, which is undefined there, and for G it is
 * Chung's convention).
 *
 * \param[in] graph symmetric epsilon-ball graph (buildRadiusGraph)
 * \param[in] kind which Laplacian
 * \param[in] num_threads OpenMP threads, 0 = all cores; the result does not depend on it
 * \return the operator with parameters.type set, parameters.delta = graph.radius, t = 0; on a
 *         malformed or non-symmetric graph, or one whose operator does not fit in
 *         processMemoryBytes(), PCL_ERROR and an operator with size() 0
 */
LaplaceOperator
buildGraphLaplacian(const RadiusGraph& graph, GraphLaplacianKind kind, unsigned int num_threads = 0);

} // namespace pcl_pbmh
