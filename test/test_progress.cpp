/*
 * Progress callbacks (issue 6): VoronoiAreaEstimation, assembleHeatKernelOperator, PointLaplacian
 * and the extrapolation of computeManifoldHarmonics report fractions from inside their parallel
 * loops; the eigen solver reports its stages. Tested: the fractions of a
 * run are in [0, 1], non-decreasing, end with exactly 1, include values strictly in between (the
 * in-loop reports, not only start and end), all arrive on the calling thread; and the results
 * with and without a callback, for 1 and 3 threads, are bitwise identical (memcmp).
 */
#include <pcl_pbmh/heat_kernel_operator.h>
#include <pcl_pbmh/manifold_harmonics.h>
#include <pcl_pbmh/point_laplacian.h>
#include <pcl_pbmh/progress.h>
#include <pcl_pbmh/synthetic_shapes.h>
#include <pcl_pbmh/voronoi_area.h>

#include <pcl/point_cloud.h>
#include <pcl/point_types.h>

#include <gtest/gtest.h>

#include <cstring>
#include <map>
#include <string>
#include <thread>
#include <vector>

using namespace pcl_pbmh;

namespace {

/// Records the fractions a callback sees and whether every call came from the creating thread.
struct Recorder
{
  std::vector<double> fractions;
  std::thread::id caller = std::this_thread::get_id();
  bool all_on_caller = true;

  ProgressCallback
  callback()
  {
    return [this](double f) {
      fractions.push_back(f);
      all_on_caller = all_on_caller && std::this_thread::get_id() == caller;
    };
  }

  /// In [0, 1], non-decreasing, last exactly 1, some strictly between 0 and 1.
  void
  expectWellFormed(const std::string& what) const
  {
    ASSERT_FALSE(fractions.empty()) << what;
    EXPECT_TRUE(all_on_caller) << what << ": a callback ran on another thread";
    int inner = 0;
    for (std::size_t i = 0; i < fractions.size(); ++i) {
      EXPECT_GE(fractions[i], 0.0) << what << " #" << i;
      EXPECT_LE(fractions[i], 1.0) << what << " #" << i;
      if (i > 0) {
        EXPECT_GE(fractions[i], fractions[i - 1]) << what << ": not monotonic at #" << i;
      }
      inner += fractions[i] > 0.0 && fractions[i] < 1.0 ? 1 : 0;
    }
    EXPECT_EQ(fractions.back(), 1.0) << what;
    EXPECT_GE(inner, 3) << what << ": no progress from inside the loops";
  }
};

pcl::PointCloud<pcl::PointXYZ>::Ptr
sphereXYZ(std::size_t n)
{
  const ShapeSample shape = makeSphere(n, Sampling::kRandom, 7);
  pcl::PointCloud<pcl::PointXYZ>::Ptr cloud(new pcl::PointCloud<pcl::PointXYZ>);
  for (const auto& p : shape.cloud)
    cloud->push_back(pcl::PointXYZ(p.x, p.y, p.z));
  return cloud;
}

template <typename T>
bool
sameBytes(const T* a, const T* b, std::size_t n)
{
  return std::memcmp(a, b, sizeof(T) * n) == 0;
}

struct Areas
{
  pcl::PointCloud<PointVoronoiArea> out;
  pcl::PointCloud<pcl::Normal> normals;
};

Areas
computeAreas(const pcl::PointCloud<pcl::PointXYZ>::Ptr& cloud, unsigned threads, Recorder* recorder)
{
  VoronoiAreaEstimation<pcl::PointXYZ, pcl::Normal> est;
  est.setInputCloud(cloud);
  est.setKSearch(16);
  est.setNumberOfThreads(threads);
  if (recorder)
    est.setProgressCallback(recorder->callback());
  Areas a;
  est.compute(a.out);
  a.normals = *est.getNormals();
  return a;
}

void
expectSameAreas(const Areas& a, const Areas& b, const std::string& what)
{
  ASSERT_EQ(a.out.size(), b.out.size()) << what;
  for (std::size_t i = 0; i < a.out.size(); ++i) {
    const PointVoronoiArea &p = a.out[i], &q = b.out[i];
    ASSERT_TRUE(sameBytes(&p.area, &q.area, 1) && sameBytes(&p.sampling_radius, &q.sampling_radius, 1) &&
                p.status == q.status && p.multiplicity == q.multiplicity)
        << what << ": row " << i;
    ASSERT_TRUE(sameBytes(a.normals[i].normal, b.normals[i].normal, 4)) << what << ": normal " << i;
  }
}

void
expectSameOperator(const LaplaceOperator& a, const LaplaceOperator& b, const std::string& what)
{
  ASSERT_EQ(a.stiffness.nonZeros(), b.stiffness.nonZeros()) << what;
  ASSERT_EQ(a.size(), b.size()) << what;
  const std::size_t nnz = static_cast<std::size_t>(a.stiffness.nonZeros());
  EXPECT_TRUE(sameBytes(a.stiffness.valuePtr(), b.stiffness.valuePtr(), nnz)) << what << ": values";
  EXPECT_TRUE(sameBytes(a.stiffness.innerIndexPtr(), b.stiffness.innerIndexPtr(), nnz)) << what << ": inner";
  EXPECT_TRUE(sameBytes(a.stiffness.outerIndexPtr(), b.stiffness.outerIndexPtr(),
                        static_cast<std::size_t>(a.stiffness.outerSize()) + 1))
      << what << ": outer";
  EXPECT_TRUE(sameBytes(a.mass.data(), b.mass.data(), static_cast<std::size_t>(a.mass.size()))) << what << ": mass";
  EXPECT_EQ(a.parameters.t, b.parameters.t) << what;
}

} // namespace

TEST(Progress, VoronoiAreasReportFromTheLoopAndDoNotChangeResults)
{
  const auto cloud = sphereXYZ(6000);
  const Areas plain = computeAreas(cloud, 1, nullptr);
  for (unsigned threads : {1u, 3u}) {
    Recorder rec;
    const Areas with = computeAreas(cloud, threads, &rec);
    const std::string what = "areas, " + std::to_string(threads) + " thread(s)";
    rec.expectWellFormed(what);
    expectSameAreas(plain, with, what);
    expectSameAreas(plain, computeAreas(cloud, threads, nullptr), what + " without callback");
  }
}

TEST(Progress, AssemblyReportsFromBothPassesAndDoesNotChangeTheOperator)
{
  const ShapeSample shape = makeSphere(6000, Sampling::kRandom, 3);
  const Eigen::Index N = static_cast<Eigen::Index>(shape.cloud.size());
  Eigen::Matrix3Xd points(3, N), normals(3, N);
  for (Eigen::Index i = 0; i < N; ++i) {
    points.col(i) = shape.cloud[i].getVector3fMap().cast<double>();
    normals.col(i) = shape.cloud[i].getNormalVector3fMap().cast<double>();
  }
  const Eigen::VectorXd areas = Eigen::VectorXd::Constant(N, 4.0 * M_PI / static_cast<double>(N));
  OperatorParameters parameters;
  const double h = std::sqrt(areas(0));
  parameters.t = h * h;
  parameters.delta = 7.0 * h;
  const LaplaceOperator plain = assembleHeatKernelOperator(points, normals, Eigen::VectorXd(), areas, Eigen::VectorXd(), parameters,
                                                           SheetCoupling::kNormalConsistent, 1);
  for (unsigned threads : {1u, 3u}) {
    Recorder rec;
    const LaplaceOperator with = assembleHeatKernelOperator(
        points, normals, Eigen::VectorXd(), areas, Eigen::VectorXd(), parameters, SheetCoupling::kNormalConsistent,
        threads, rec.callback());
    const std::string what = "assembly, " + std::to_string(threads) + " thread(s)";
    rec.expectWellFormed(what);
    // Both passes report: some fractions below and some above one half. Asserted for one thread
    // only: reports come from the master thread, and with more threads than cores on a loaded
    // machine the other threads may finish a (millisecond) pass before the master takes a cell.
    if (threads == 1) {
      int below = 0, above = 0;
      for (double f : rec.fractions) {
        below += f > 0.0 && f < 0.5 ? 1 : 0;
        above += f > 0.5 && f < 1.0 ? 1 : 0;
      }
      EXPECT_GT(below, 0) << what;
      EXPECT_GT(above, 0) << what;
    }
    expectSameOperator(plain, with, what);
  }
}

TEST(Progress, PointLaplacianStagesAndIdenticalOperator)
{
  const auto cloud = sphereXYZ(5000);
  PointLaplacian<pcl::PointXYZ> plain_builder;
  plain_builder.setInputCloud(cloud);
  plain_builder.setNumberOfThreads(1);
  LaplaceOperator plain;
  ASSERT_TRUE(plain_builder.compute(plain));

  for (unsigned threads : {1u, 3u}) {
    std::map<std::string, Recorder> stages;
    std::vector<std::string> order;
    const std::thread::id caller = std::this_thread::get_id();
    bool on_caller = true;
    PointLaplacian<pcl::PointXYZ> builder;
    builder.setInputCloud(cloud);
    builder.setNumberOfThreads(threads);
    builder.setProgressCallback([&](const char* stage, double f) {
      if (order.empty() || order.back() != stage)
        order.emplace_back(stage);
      stages[stage].fractions.push_back(f);
      on_caller = on_caller && std::this_thread::get_id() == caller;
    });
    LaplaceOperator op;
    ASSERT_TRUE(builder.compute(op));
    const std::string what = "PointLaplacian, " + std::to_string(threads) + " thread(s)";
    EXPECT_TRUE(on_caller) << what;
    EXPECT_EQ(order, (std::vector<std::string>{"areas", "heat time", "assembly"})) << what;
    stages["areas"].expectWellFormed(what + ", areas");
    stages["assembly"].expectWellFormed(what + ", assembly");
    EXPECT_EQ(stages["heat time"].fractions, (std::vector<double>{0.0, 1.0})) << what;
    expectSameOperator(plain, op, what);
  }
}

// The eigen solve through computeManifoldHarmonics: every stage in order on the calling thread
// (the CHOLMOD factorisation runs on a worker thread and is reported by its heartbeat), the
// extrapolation's fractions from inside its loop, and the same basis bits as without a callback.
TEST(Progress, ManifoldHarmonicsReportsEveryStageAndDoesNotChangeTheBasis)
{
  const auto cloud = sphereXYZ(5000); // above the solver's dense limit: the factorising path
  PointLaplacian<pcl::PointXYZ> builder;
  builder.setInputCloud(cloud);
  LaplaceOperator op;
  ASSERT_TRUE(builder.compute(op));
  HarmonicsOptions options;
  options.number_of_bases = 10;
  HarmonicBasis plain;
  std::string error;
  ASSERT_TRUE(computeManifoldHarmonics(op, options, plain, error)) << error;

  struct Stages
  {
    std::map<std::string, Recorder> recorders;
    std::vector<std::string> order;
  } seen;
  options.solver.progress = [](double f, const char* stage, void* user) {
    auto& s = *static_cast<Stages*>(user);
    // Recorder checks the thread: each one was created on this (the calling) thread.
    const std::string name = std::string(stage).rfind("eigen factorisation", 0) == 0 ? "eigen factorisation" : stage;
    if (s.order.empty() || s.order.back() != name)
      s.order.push_back(name);
    s.recorders[name].callback()(f);
  };
  options.solver.progress_user = &seen;
  for (const char* name : {"eigen ordering", "eigen factorisation", "eigen iterations", "eigenvalue estimates"})
    seen.recorders[name]; // created here, on the calling thread
  HarmonicBasis with;
  ASSERT_TRUE(computeManifoldHarmonics(op, options, with, error)) << error;
  EXPECT_EQ(seen.order, (std::vector<std::string>{"eigen ordering", "eigen factorisation", "eigen iterations",
                                                  "eigenvalue estimates"}));
  for (auto& [name, recorder] : seen.recorders) {
    ASSERT_FALSE(recorder.fractions.empty()) << name;
    EXPECT_TRUE(recorder.all_on_caller) << name;
    EXPECT_EQ(recorder.fractions.back(), 1.0) << name;
  }
  seen.recorders["eigenvalue estimates"].expectWellFormed("eigenvalue estimates");
  EXPECT_EQ(with.eigenvalues, plain.eigenvalues);
  EXPECT_EQ(with.extrapolated_eigenvalues, plain.extrapolated_eigenvalues);
  EXPECT_EQ(with.vectors, plain.vectors);
}

TEST(Progress, ParallelProgressIsInactiveWithoutCallbackAndClampsToItsRange)
{
  ProgressCallback empty;
  detail::ParallelProgress none(&empty, 100.0);
  EXPECT_FALSE(none.active());
  detail::ParallelProgress null(nullptr, 100.0);
  EXPECT_FALSE(null.active());

  std::vector<double> seen;
  ProgressCallback cb = [&seen](double f) { seen.push_back(f); };
  detail::ParallelProgress p(&cb, 1000.0, 0.5, 1.0);
  ASSERT_TRUE(p.active());
  for (int i = 0; i < 1000; ++i) {
    p.add(1);
    p.report();
  }
  ASSERT_FALSE(seen.empty());
  EXPECT_LE(seen.size(), 1000u);
  EXPECT_GT(seen.front(), 0.5);
  EXPECT_EQ(seen.back(), 1.0);
  for (std::size_t i = 1; i < seen.size(); ++i) {
    EXPECT_GT(seen[i], seen[i - 1]);
  }
}
