/*
 * pcl_pbmh: salient feature points (see salient_points.h).
 */
#include <pcl_pbmh/salient_points.h>

#include <algorithm>

namespace pcl_pbmh {
namespace {

/// +1 strict local maximum, -1 strict local minimum, 0 neither (no neighbours: neither).
/// Coincident neighbours (squared distance 0, copies of the point) are not compared: a basis takes
/// the same value at one location up to round-off, so the comparison would pick one copy by its
/// last bits (a cloud stored twice selected 0 but not its copy 1600). Every copy of a point gets
/// the decision of the location.
int
extremumType(const Eigen::VectorXd& h, const RadiusGraph& graph, Eigen::Index i)
{
  const std::int64_t begin = graph.offsets[i], end = graph.offsets[i + 1];
  bool is_max = true, is_min = true, compared = false;
  for (std::int64_t e = begin; e < end && (is_max || is_min); ++e) {
    if (graph.squared_distances[e] == 0.0)
      continue;
    const double other = h(graph.indices[e]);
    is_max = is_max && h(i) > other;
    is_min = is_min && h(i) < other;
    compared = true;
  }
  if (!compared)
    return 0;
  return is_max ? 1 : (is_min ? -1 : 0);
}

} // namespace

std::vector<int>
salientPoints(const HarmonicBasis& basis, const RadiusGraph& graph, int first, int last, SalientExtremum kind)
{
  std::vector<int> result;
  const Eigen::Index N = basis.vectors.rows();
  if (graph.size() != N || first < 1 || last <= first || last >= basis.size() ||
      basis.point_indices.size() != static_cast<std::size_t>(N))
    return result;
  std::vector<char> selected(N, 0);
  for (int i = first; i < last; ++i) {
    const Eigen::VectorXd a = basis.vectors.col(i), b = basis.vectors.col(i + 1);
    for (Eigen::Index p = 0; p < N; ++p) {
      const int ta = extremumType(a, graph, p);
      if (ta == 0 || (kind == SalientExtremum::kMaxima && ta < 0))
        continue;
      const int tb = extremumType(b, graph, p);
      if (tb == 0 || (kind == SalientExtremum::kMaxima && tb < 0))
        continue;
      selected[p] = 1;
    }
  }
  for (Eigen::Index p = 0; p < N; ++p)
    if (selected[p])
      result.push_back(basis.point_indices[p]);
  std::sort(result.begin(), result.end());
  return result;
}

} // namespace pcl_pbmh
