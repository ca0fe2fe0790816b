/*
 * Benchmark of VoronoiAreaEstimation (not a test: prints timings, never asserts them).
 *
 *   bench_voronoi_area [--threads T] [--max-size N] [--no-policies] [--pcl-reference]
 *
 * For each size (4k, 100k, 1M) and sphere kind (Fibonacci quasi-uniform, uniformly random) it
 * prints the exact kd-tree build time, a bare 16-NN pass for reference, the full compute (kNN +
 * PCA normals + certified cells + policy pass; TOTAL = build + compute), optionally PCL's
 * KdTreeFLANN build and 16-NN pass for comparison, the status counts, the total area
 * error against 4 pi and the peak resident set size (getrusage, process-wide, so sizes run in
 * ascending order). Then, unless --no-policies, a table of total-area bias per invalid-cell policy
 * on the shapes of the tests.
 */
#include <pcl_pbmh/voronoi_area.h>

#include <pcl/common/time.h>
#include <pcl/point_types.h>
#include <pcl/search/kdtree.h>

#include <Eigen/Geometry>

#include <sys/resource.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <random>
#include <string>
#include <vector>

#ifdef _OPENMP
#include <omp.h>
#endif

namespace {

using Cloud = pcl::PointCloud<pcl::PointXYZ>;
using Estimator = pcl_pbmh::VoronoiAreaEstimation<pcl::PointXYZ, pcl::Normal>;
using pcl_pbmh::CellStatus;
using pcl_pbmh::InvalidCellPolicy;

Cloud::Ptr
fibonacciSphere(int n)
{
  Cloud::Ptr c(new Cloud);
  c->reserve(n);
  const double golden = M_PI * (3.0 - std::sqrt(5.0));
  for (int i = 0; i < n; ++i) {
    const double z = 1.0 - (2.0 * i + 1.0) / n;
    const double r = std::sqrt(1.0 - z * z);
    c->push_back(pcl::PointXYZ(float(r * std::cos(golden * i)), float(r * std::sin(golden * i)), float(z)));
  }
  return c;
}

Cloud::Ptr
randomSphere(int n, std::uint64_t seed)
{
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g;
  Cloud::Ptr c(new Cloud);
  c->reserve(n);
  for (int i = 0; i < n; ++i) {
    Eigen::Vector3d p(g(rng), g(rng), g(rng));
    p.normalize();
    c->push_back(pcl::PointXYZ(float(p.x()), float(p.y()), float(p.z())));
  }
  return c;
}

Cloud::Ptr
randomSquare(int n, std::uint64_t seed)
{
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  Cloud::Ptr c(new Cloud);
  for (int i = 0; i < n; ++i)
    c->push_back(pcl::PointXYZ(float(u(rng)), float(u(rng)), 0.0f));
  return c;
}

Cloud::Ptr
squareLattice(int n)
{
  Cloud::Ptr c(new Cloud);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j)
      c->push_back(pcl::PointXYZ(float(i) / float(n - 1), float(j) / float(n - 1), 0.0f));
  return c;
}

double
cpuSeconds()
{
  rusage u;
  getrusage(RUSAGE_SELF, &u);
  return u.ru_utime.tv_sec + 1e-6 * u.ru_utime.tv_usec + u.ru_stime.tv_sec + 1e-6 * u.ru_stime.tv_usec;
}

double
peakRssMiB()
{
  rusage u;
  getrusage(RUSAGE_SELF, &u);
  return u.ru_maxrss / 1024.0; // ru_maxrss is in KiB on Linux
}

void
benchOne(const char* kind, const Cloud::Ptr& cloud, unsigned threads, bool pcl_reference)
{
  const int n = static_cast<int>(cloud->size());
  pcl::StopWatch w;
  double t_pcl_tree = 0.0, t_pcl_knn = 0.0;
  double checksum = 0.0;
  if (pcl_reference) {
    // PCL's KdTreeFLANN: build + one 16-NN query per point (what a PCL feature would pay).
    pcl::search::KdTree<pcl::PointXYZ>::Ptr flann(new pcl::search::KdTree<pcl::PointXYZ>(false));
    w.reset();
    flann->setInputCloud(cloud);
    t_pcl_tree = w.getTimeSeconds();
    w.reset();
#pragma omp parallel num_threads(threads) reduction(+ : checksum)
    {
      pcl::Indices idx;
      std::vector<float> d2;
#pragma omp for schedule(dynamic, 256)
      for (int i = 0; i < n; ++i) {
        flann->nearestKSearch(*cloud, i, 16, idx, d2);
        checksum += d2.back();
      }
    }
    t_pcl_knn = w.getTimeSeconds();
  }

  // Our exact kd-tree: build, then a bare 16-NN pass in tree order for reference.
  const double cpu0 = cpuSeconds();
  w.reset();
  pcl_pbmh::ExactKdTreeSearch<pcl::PointXYZ>::Ptr tree(new pcl_pbmh::ExactKdTreeSearch<pcl::PointXYZ>);
  tree->setNumberOfThreads(threads);
  tree->setInputCloud(cloud);
  const double t_tree = w.getTimeSeconds();
  const double cpu_tree = cpuSeconds() - cpu0;
  w.reset();
  const std::vector<int>& ids = tree->tree().idsInTreeOrder();
#pragma omp parallel num_threads(threads) reduction(+ : checksum)
  {
    std::vector<int> idx;
    std::vector<double> d2;
#pragma omp for schedule(dynamic, 256)
    for (int t = 0; t < n; ++t) {
      const auto& p = (*cloud)[ids[t]];
      const double q[3] = {p.x, p.y, p.z};
      tree->tree().nearestK(q, 16, idx, d2);
      checksum += d2.back();
    }
  }
  const double t_knn = w.getTimeSeconds();

  Estimator est;
  est.setInputCloud(cloud);
  est.setSearchMethod(tree); // already built: compute() reuses it
  est.setNumberOfThreads(threads);
  pcl::PointCloud<pcl_pbmh::PointVoronoiArea> out;
  const double cpu1 = cpuSeconds();
  w.reset();
  est.compute(out);
  const double t_cells = w.getTimeSeconds();
  const double cpu_cells = cpuSeconds() - cpu1;
  const auto& c = est.getStatusCounts();
  std::printf("%-9s n=%7d | wall: tree %.3f knn16 %.3f compute %.3f TOTAL %.3f s | cpu: tree+compute %.3f s",
              kind, n, t_tree, t_knn, t_cells, t_tree + t_cells, cpu_tree + cpu_cells);
  if (pcl_reference)
    std::printf(" | pcl tree %.3f knn16 %.3f", t_pcl_tree, t_pcl_knn);
  std::printf(" | valid %zu slim %zu uncert %zu open %zu grown %zu | A/4pi-1 %+.2e | peak RSS %.0f MiB%s\n",
              c[0], c[2], c[3], c[1], est.getGrownCount(), est.getTotalArea() / (4.0 * M_PI) - 1.0,
              peakRssMiB(), checksum > 0 ? "" : " ");
  std::fflush(stdout);
}

double
total(const Cloud::Ptr& c, InvalidCellPolicy p, int k, int max_k, Estimator::StatusCounts* counts,
      pcl_pbmh::TangentProjection proj = pcl_pbmh::TangentProjection::kDistancePreserving)
{
  Estimator est;
  est.setInputCloud(c);
  est.setTangentProjection(proj);
  est.setInvalidCellPolicy(p);
  est.setKSearch(k);
  est.setMaxNeighbours(max_k);
  pcl::PointCloud<pcl_pbmh::PointVoronoiArea> out;
  est.compute(out);
  if (counts)
    *counts = est.getStatusCounts();
  return est.getTotalArea();
}

void
policyTable()
{
  struct Shape
  {
    const char* name;
    Cloud::Ptr cloud;
    double reference;
  };
  const int nl = 101; // the paper's 101 x 101 unit square
  std::vector<Shape> shapes = {
      {"lattice 101^2 (hull 1)", squareLattice(nl), 1.0},
      {"random square 10k (1)", randomSquare(10000, 9), 1.0},
      {"random square 100k (1)", randomSquare(100000, 10), 1.0},
      {"fibonacci 1k (4pi)", fibonacciSphere(1000), 4.0 * M_PI},
      {"fibonacci 4k (4pi)", fibonacciSphere(4000), 4.0 * M_PI},
      {"random sphere 16k (4pi)", randomSphere(16000, 7), 4.0 * M_PI},
  };
  const auto ortho = pcl_pbmh::TangentProjection::kOrthogonal;
  std::printf("\nTotal-area bias (total / reference - 1), k = 16. 'paper' = orthogonal projection, k fixed at\n"
              "16 (no certification growth), mean-of-valid fill; the other columns are certified (max 256)\n"
              "with the distance-preserving placement unless marked 'ortho'.\n");
  std::printf("%-26s %11s %11s %11s %11s %11s | invalid: paper / certified\n", "shape", "paper",
              "mean ortho", "mean", "disc", "close_site");
  for (const Shape& s : shapes) {
    Estimator::StatusCounts fixed{}, cert{};
    const double paper = total(s.cloud, InvalidCellPolicy::kMeanOfValid, 16, 16, &fixed, ortho);
    const double mean_o = total(s.cloud, InvalidCellPolicy::kMeanOfValid, 16, 256, nullptr, ortho);
    const double mean = total(s.cloud, InvalidCellPolicy::kMeanOfValid, 16, 256, &cert);
    const double disc = total(s.cloud, InvalidCellPolicy::kClipToDisc, 16, 256, nullptr);
    const double site = total(s.cloud, InvalidCellPolicy::kCloseAtSite, 16, 256, nullptr);
    const auto invalid = [](const Estimator::StatusCounts& c) { return c[1] + c[2] + c[3] + c[4]; };
    std::printf("%-26s %+11.3e %+11.3e %+11.3e %+11.3e %+11.3e | %zu / %zu\n", s.name,
                paper / s.reference - 1.0, mean_o / s.reference - 1.0, mean / s.reference - 1.0,
                disc / s.reference - 1.0, site / s.reference - 1.0, invalid(fixed), invalid(cert));
  }
}

} // namespace

int
main(int argc, char** argv)
{
  unsigned threads = 2;
  int max_size = 1000000;
  bool policies = true;
  bool pcl_reference = false;
  for (int a = 1; a < argc; ++a) {
    if (!std::strcmp(argv[a], "--threads") && a + 1 < argc)
      threads = static_cast<unsigned>(std::atoi(argv[++a]));
    else if (!std::strcmp(argv[a], "--max-size") && a + 1 < argc)
      max_size = std::atoi(argv[++a]);
    else if (!std::strcmp(argv[a], "--no-policies"))
      policies = false;
    else if (!std::strcmp(argv[a], "--pcl-reference"))
      pcl_reference = true;
    else {
      std::fprintf(stderr, "usage: %s [--threads T] [--max-size N] [--no-policies] [--pcl-reference]\n", argv[0]);
      return 2;
    }
  }
  std::printf("VoronoiAreaEstimation benchmark, %u threads, k = 16 start, max 256\n", threads);
  for (int n : {4000, 100000, 1000000}) {
    if (n > max_size)
      break;
    benchOne("fibonacci", fibonacciSphere(n), threads, pcl_reference);
    benchOne("random", randomSphere(n, 1234), threads, pcl_reference);
  }
  if (policies)
    policyTable();
  return 0;
}
