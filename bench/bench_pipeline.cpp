/*
 * Benchmark of the whole pipeline (not a test: prints and records timings, never asserts them).
 *
 *   bench_pipeline [--sizes 4000,100000,250000,1000000] [--sampling fibonacci,random] [--bases 100]
 *                  [--stages knn,areas,parameters,operator,basis,transform] [--threads T]
 *                  [--csv FILE] [--json FILE] [--no-extrapolate] [--local-t] [--factorization cholmod|eigen]
 *                  [--method auto|block|spectra|lobpcg] [--block-size B]
 *                  [--preconditioner-ratio R] [--lobpcg-tolerance T]
 *                  [--t-factor C] [--cutoff C] [--tolerance TOL] [--memory-limit GIB] [--seed S] [--label TEXT]
 *
 * For every (size, sampling) a unit sphere is generated (pcl_pbmh::makeSphere; only x, y, z are
 * kept, so normals are estimated as in a real cloud) and the stages run in a child process of
 * their own (fork), so that each run starts from an empty heap and its peak memory is its own:
 *   knn        exact kd-tree over the cloud (ExactKdTreeSearch, the area estimation's kNN)
 *   areas      VoronoiAreaEstimation: kNN queries, PCA normals, tangent-plane Voronoi cells
 *   parameters sheet noise and the automatic heat time (estimateSheetNoise, selectHeatKernelParameters)
 *   operator   assembleHeatKernelOperator (S and M)
 *   basis      computeManifoldHarmonics: factorisation, Lanczos iterations and the t-extrapolated
 *              eigenvalues (the three are reported separately from the solver's own timers)
 *   transform  forward and inverse transform of x, y, z (forwardTransform / inverseTransform)
 * These are the calls PointLaplacian::compute and ManifoldHarmonics::compute make, one by one.
 * A stage runs if it is listed in --stages or a later listed stage needs it.
 *
 * Per stage: wall seconds, CPU seconds (user + system of the process), and the process' peak
 * resident memory during the stage (VmHWM, reset before the stage through /proc/self/clear_refs;
 * it includes what earlier stages still hold, i.e. it is the memory the pipeline needs at that
 * point). Also nonzeros per row of S, t / h^2, the factor's nonzeros and, with bases, the
 * largest relative eigenvalue error of spherical-harmonic bands l = 1, 2, 3 (exact l (l + 1)) for
 * the raw, corrected and extrapolated estimates. The machine (CPU model, cores, memory), date,
 * git commit, BLAS library loaded and load average are printed with the table and written to the
 * CSV / JSON files.
 */
#include <pcl_pbmh/heat_kernel_operator.h>
#include <pcl_pbmh/manifold_harmonics.h>
#include <pcl_pbmh/spectral_transform.h>
#include <pcl_pbmh/synthetic_shapes.h>
#include <pcl_pbmh/voronoi_area.h>

#include <pcl/point_types.h>

#include <sys/mman.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <omp.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

namespace {

using Cloud = pcl::PointCloud<pcl::PointXYZ>;

const std::vector<std::string> kStages = {"knn", "areas", "parameters", "operator", "basis", "transform"};

struct Options
{
  std::vector<long> sizes = {4000, 100000, 250000, 1000000};
  std::vector<std::string> samplings = {"fibonacci", "random"};
  int bases = 100;
  std::vector<std::string> stages = kStages;
  unsigned int threads = 0;
  std::string csv, json, label;
  bool extrapolate = true;
  /// --local-t: a heat time per pair (HeatKernelOptions::local_heat_time). Without it one t: the
  /// benchmark calls the stages itself and does not make PointLaplacian's switch to a local t
  /// where one t leaves samples unresolved, which its spheres never do (unresolved share 0).
  bool local_t = false;
  pcl_pbmh::Factorization factorization = pcl_pbmh::Factorization::kCholmodSupernodal;
  pcl_pbmh::EigenMethod method = pcl_pbmh::EigenMethod::kAutomatic; ///< the library's default
  int block_size = 0; ///< 0: library default
  double preconditioner_ratio = 0.0; ///< 0: library default
  double lobpcg_tolerance = 0.0;     ///< 0: library default
  double t_factor = 0.0; ///< 0: automatic rule
  double cutoff = 0.0;   ///< 0: library default
  double tolerance = 0.0; ///< 0: library default
  double memory_limit_gib = 0.0; ///< --memory-limit GIB: the eigen solver's guard (0: library default)
  std::uint64_t seed = 1;
};

struct StageRecord
{
  std::string name;
  double wall = 0.0, cpu = 0.0;
  long peak_kib = 0, rss_kib = 0;
};

struct RunRecord
{
  long size = 0;
  std::string sampling;
  bool ok = false;
  std::string error;
  std::vector<StageRecord> stages;
  std::map<std::string, std::string> values; ///< extra figures (nnz/row, errors, ...)
};

// ---------------------------------------------------------------- process measurements

long
statusKib(const char* key)
{
  std::ifstream in("/proc/self/status");
  std::string line;
  const std::size_t len = std::strlen(key);
  while (std::getline(in, line))
    if (line.compare(0, len, key) == 0)
      return std::atol(line.c_str() + len + 1);
  return -1;
}

/// Reset the peak-RSS mark to the current RSS (Linux >= 4.0); false if not possible.
bool
resetPeak()
{
  std::ofstream out("/proc/self/clear_refs");
  if (!out)
    return false;
  out << "5";
  out.flush();
  return static_cast<bool>(out);
}

double
cpuSeconds()
{
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return u.ru_utime.tv_sec + u.ru_utime.tv_usec * 1e-6 + u.ru_stime.tv_sec + u.ru_stime.tv_usec * 1e-6;
}

std::string
firstLine(const std::string& command)
{
  std::string out;
  if (FILE* p = popen(command.c_str(), "r")) {
    char buffer[512];
    if (std::fgets(buffer, sizeof(buffer), p))
      out = buffer;
    pclose(p);
  }
  while (!out.empty() && (out.back() == '\n' || out.back() == '\r'))
    out.pop_back();
  return out;
}

std::string
cpuModel()
{
  std::ifstream in("/proc/cpuinfo");
  std::string line;
  while (std::getline(in, line))
    if (line.compare(0, 10, "model name") == 0)
      return line.substr(line.find(':') + 2);
  return "unknown";
}

std::string
loadAverage()
{
  std::ifstream in("/proc/loadavg");
  double a = 0, b = 0, c = 0;
  in >> a >> b >> c;
  char buffer[64];
  std::snprintf(buffer, sizeof(buffer), "%.2f %.2f %.2f", a, b, c);
  return buffer;
}

/// The BLAS shared object mapped into this process (after CHOLMOD was used).
std::string
blasLibrary()
{
  std::ifstream in("/proc/self/maps");
  std::string line;
  while (std::getline(in, line)) {
    const std::size_t slash = line.find('/');
    if (slash == std::string::npos)
      continue;
    const std::string path = line.substr(slash);
    if (path.find("blas") != std::string::npos) {
      char resolved[4096];
      if (realpath(path.c_str(), resolved))
        return resolved;
      return path;
    }
  }
  return "none loaded";
}

// ---------------------------------------------------------------- one run (in the child)

class StageClock
{
public:
  explicit StageClock(RunRecord& run) : run_(run) {}
  void
  begin(const std::string& name)
  {
    name_ = name;
    resetPeak();
    cpu_ = cpuSeconds();
    start_ = std::chrono::steady_clock::now();
  }
  void
  end()
  {
    StageRecord r;
    r.name = name_;
    r.wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
    r.cpu = cpuSeconds() - cpu_;
    r.peak_kib = statusKib("VmHWM:");
    r.rss_kib = statusKib("VmRSS:");
    run_.stages.push_back(r);
    std::fprintf(stderr, "  %-10s %8.2f s wall %8.2f s cpu %9.1f MiB peak\n", r.name.c_str(), r.wall, r.cpu,
                 r.peak_kib / 1024.0);
  }

private:
  RunRecord& run_;
  std::string name_;
  double cpu_ = 0.0;
  std::chrono::steady_clock::time_point start_;
};

std::string
num(double v, int precision = 6)
{
  char buffer[64];
  std::snprintf(buffer, sizeof(buffer), "%.*g", precision, v);
  return buffer;
}

/// Largest relative error of the eigenvalues of band l (indices l^2 .. l^2 + 2l) against l (l + 1).
double
bandError(const Eigen::VectorXd& values, int l)
{
  double worst = 0.0;
  const double exact = l * (l + 1.0);
  for (int i = l * l; i <= l * l + 2 * l && i < values.size(); ++i)
    worst = std::max(worst, std::abs(values(i) / exact - 1.0));
  return worst;
}

bool
runStages(const Options& o, long size, pcl_pbmh::Sampling sampling, RunRecord& run)
{
  int last = -1;
  for (const auto& s : o.stages)
    last = std::max(last, static_cast<int>(std::find(kStages.begin(), kStages.end(), s) - kStages.begin()));
  const auto wanted = [&](const char* name) {
    const int k = static_cast<int>(std::find(kStages.begin(), kStages.end(), name) - kStages.begin());
    // transform is the only stage no other needs
    if (std::string(name) == "transform")
      return std::find(o.stages.begin(), o.stages.end(), name) != o.stages.end();
    return k <= last;
  };
  StageClock clock(run);

  Cloud::Ptr cloud(new Cloud);
  {
    const pcl_pbmh::ShapeSample shape = pcl_pbmh::makeSphere(static_cast<std::size_t>(size), sampling, o.seed);
    cloud->reserve(shape.cloud.size());
    for (const auto& p : shape.cloud)
      cloud->push_back(pcl::PointXYZ(p.x, p.y, p.z));
  }
  if (static_cast<long>(cloud->size()) != size) {
    run.error = "sphere generation failed";
    return false;
  }
  const unsigned int threads = o.threads;

  // knn
  if (!wanted("knn"))
    return true;
  clock.begin("knn");
  auto tree = std::make_shared<pcl_pbmh::ExactKdTreeSearch<pcl::PointXYZ>>();
  tree->setNumberOfThreads(threads);
  tree->setInputCloud(cloud);
  clock.end();

  // areas (+ normals)
  if (!wanted("areas"))
    return true;
  clock.begin("areas");
  pcl::PointCloud<pcl_pbmh::PointVoronoiArea>::Ptr cells(new pcl::PointCloud<pcl_pbmh::PointVoronoiArea>);
  Eigen::Matrix3Xd points(3, size), normals(3, size);
  Eigen::VectorXd areas(size);
  {
    pcl_pbmh::VoronoiAreaEstimation<pcl::PointXYZ, pcl::Normal, pcl_pbmh::PointVoronoiArea> estimator;
    estimator.setInputCloud(cloud);
    estimator.setSearchMethod(tree);
    estimator.setNumberOfThreads(threads);
    estimator.compute(*cells);
    if (static_cast<long>(cells->size()) != size) {
      run.error = "Voronoi area estimation failed";
      return false;
    }
    const auto estimated = estimator.getNormals();
    for (long i = 0; i < size; ++i) {
      points.col(i) = (*cloud)[i].getVector3fMap().cast<double>();
      Eigen::Vector3d n = (*estimated)[i].getNormalVector3fMap().cast<double>();
      normals.col(i) = n / n.norm();
      areas(i) = (*cells)[i].area;
    }
    const auto counts = estimator.getStatusCounts();
    run.values["valid_cells"] = std::to_string(counts[static_cast<int>(pcl_pbmh::CellStatus::kValid)]);
  }
  tree.reset();
  clock.end();
  run.values["area_error"] = num(areas.sum() / (4.0 * M_PI) - 1.0, 4);

  // parameters
  if (!wanted("parameters"))
    return true;
  clock.begin("parameters");
  pcl_pbmh::HeatKernelOptions heat;
  if (o.cutoff > 0.0)
    heat.cutoff_factor = o.cutoff;
  if (o.t_factor > 0.0) {
    heat.rule = pcl_pbmh::ParameterRule::kRelativeToSpacing;
    heat.t_factor = o.t_factor;
  }
  pcl_pbmh::OperatorParameters parameters;
  pcl_pbmh::HeatTimeSelection selection;
  const double h = pcl_pbmh::spacingFromAreas(areas);
  const Eigen::VectorXd noise = pcl_pbmh::estimateSheetNoise(points, normals, h, threads);
  heat.local_heat_time = o.local_t;
  const Eigen::VectorXd heat_time_scale =
      heat.local_heat_time ? pcl_pbmh::estimateLocalHeatTimeScale(points, areas, h, heat.local_heat_time_neighbours, threads)
                           : Eigen::VectorXd();
  pcl_pbmh::selectHeatKernelParameters(points, normals, noise, areas, heat_time_scale, h, 0.0, heat, parameters,
                                       &selection);
  clock.end();
  run.values["t_over_h2"] = num(parameters.t / (h * h), 4);

  // operator
  if (!wanted("operator"))
    return true;
  clock.begin("operator");
  // Initialised from the returned value (copy elision): Eigen 3.4's SparseMatrix has no move
  // constructor or move assignment, so assigning the result to an existing operator (or moving it
  // into a shared_ptr) would copy S and double the peak memory.
  pcl_pbmh::LaplaceOperator op_value =
      pcl_pbmh::assembleHeatKernelOperator(points, normals, noise, areas, heat_time_scale, parameters,
                                           heat.coupling, threads);
  clock.end();
  pcl_pbmh::LaplaceOperator* op = &op_value;
  op->points = std::move(points);
  op->normals = std::move(normals);
  op->cloud_size = static_cast<int>(size);
  run.values["nnz_per_row"] = num(static_cast<double>(op->stiffness.nonZeros()) / size, 4);
  run.values["operator_mib"] = num(op->stiffness.nonZeros() * 12.0 / (1024.0 * 1024.0), 5);
  cells.reset();
  cloud.reset();

  // basis
  if (!wanted("basis"))
    return true;
  clock.begin("basis");
  pcl_pbmh::HarmonicsOptions options;
  options.number_of_bases = o.bases;
  options.extrapolate = o.extrapolate;
  options.solver.factorization = o.factorization;
  options.solver.method = o.method;
  options.solver.block_size = o.block_size;
  if (o.preconditioner_ratio > 0.0)
    options.solver.preconditioner_ratio = o.preconditioner_ratio;
  if (o.lobpcg_tolerance > 0.0)
    options.solver.lobpcg_tolerance = o.lobpcg_tolerance;
  if (o.tolerance > 0.0)
    options.solver.tolerance = o.tolerance;
  if (o.memory_limit_gib > 0.0)
    options.solver.memory_limit_bytes = static_cast<std::size_t>(o.memory_limit_gib * 1024.0 * 1024.0 * 1024.0);
  pcl_pbmh::HarmonicBasis basis;
  pcl_pbmh::EigenSolverResult stats;
  std::string error;
  const auto basis_start = std::chrono::steady_clock::now();
  const bool solved = pcl_pbmh::computeManifoldHarmonics(*op, options, basis, error, &stats);
  const double basis_seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - basis_start).count();
  clock.end();
  if (!solved) {
    run.error = "basis: " + error;
    return false;
  }
  run.values["factor_s"] = num(stats.factorization_seconds, 4);
  run.values["iterations_s"] = num(stats.iteration_seconds, 4);
  run.values["abandoned_s"] = num(stats.abandoned_seconds, 4);
  run.values["extrapolation_s"] = num(
      std::max(0.0, basis_seconds - stats.abandoned_seconds - stats.factorization_seconds - stats.iteration_seconds), 4);
  run.values["factor_nnz_per_row"] = num(static_cast<double>(stats.factor_nonzeros) / size, 4);
  run.values["solves"] = std::to_string(stats.operations);
  run.values["lanczos_runs"] = std::to_string(stats.lanczos_runs);
  run.values["lobpcg_iterations"] = std::to_string(stats.lobpcg_iterations);
  run.values["start_aggregates"] = std::to_string(stats.start_aggregates);
  run.values["reordered_products"] = stats.reordered_products ? "yes" : "no";
  {
    // FNV-1a over the bytes of the eigenvalues and eigenvectors: equal hashes = bitwise-equal bases
    // (to compare runs, thread counts and BLAS libraries).
    std::uint64_t hash = 1469598103934665603ull;
    const auto mix = [&hash](const double* data, Eigen::Index count) {
      const unsigned char* bytes = reinterpret_cast<const unsigned char*>(data);
      for (std::size_t b = 0; b < sizeof(double) * static_cast<std::size_t>(count); ++b)
        hash = (hash ^ bytes[b]) * 1099511628211ull;
    };
    mix(basis.eigenvalues.data(), basis.eigenvalues.size());
    mix(basis.vectors.data(), basis.vectors.size());
    char text[32];
    std::snprintf(text, sizeof(text), "%016llx", static_cast<unsigned long long>(hash));
    run.values["basis_hash"] = text;
  }
  if (o.bases >= 16) {
    double raw = 0, corrected = 0, extrapolated = 0;
    for (int l = 1; l <= 3; ++l) {
      raw = std::max(raw, bandError(basis.eigenvalues, l));
      corrected = std::max(corrected, bandError(basis.corrected_eigenvalues, l));
      extrapolated = std::max(extrapolated, bandError(basis.extrapolated_eigenvalues, l));
    }
    run.values["err_raw_l123"] = num(raw, 3);
    run.values["err_corrected_l123"] = num(corrected, 3);
    run.values["err_extrapolated_l123"] = num(extrapolated, 3);
  }

  // transform
  if (!wanted("transform"))
    return true;
  clock.begin("transform");
  const Eigen::MatrixXd xyz = op->points.transpose();
  const Eigen::MatrixXd coefficients = pcl_pbmh::forwardTransform(basis, xyz);
  const Eigen::MatrixXd back = pcl_pbmh::inverseTransform(basis, coefficients);
  clock.end();
  // x, y, z are band-1 harmonics: the reconstruction error measures how well the basis spans them.
  run.values["xyz_reconstruction_rms"] = num(std::sqrt((back - xyz).squaredNorm() / (3.0 * size)), 3);
  return true;
}

// ---------------------------------------------------------------- fork + serialisation

std::string
serialise(const RunRecord& r)
{
  std::ostringstream s;
  s << "ok " << (r.ok ? 1 : 0) << "\n";
  if (!r.error.empty())
    s << "error " << r.error << "\n";
  for (const auto& st : r.stages)
    s << "stage " << st.name << " " << num(st.wall, 9) << " " << num(st.cpu, 9) << " " << st.peak_kib << " "
      << st.rss_kib << "\n";
  for (const auto& kv : r.values)
    s << "value " << kv.first << " " << kv.second << "\n";
  return s.str();
}

void
parse(const std::string& text, RunRecord& r)
{
  std::istringstream in(text);
  std::string line;
  while (std::getline(in, line)) {
    std::istringstream l(line);
    std::string kind;
    l >> kind;
    if (kind == "ok") {
      int ok = 0;
      l >> ok;
      r.ok = ok != 0;
    }
    else if (kind == "error") {
      std::getline(l, r.error);
      if (!r.error.empty() && r.error[0] == ' ')
        r.error.erase(0, 1);
    }
    else if (kind == "stage") {
      StageRecord st;
      l >> st.name >> st.wall >> st.cpu >> st.peak_kib >> st.rss_kib;
      r.stages.push_back(st);
    }
    else if (kind == "value") {
      std::string key, value;
      l >> key >> value;
      r.values[key] = value;
    }
  }
}

RunRecord
runInChild(const Options& o, long size, const std::string& sampling_name)
{
  RunRecord record;
  record.size = size;
  record.sampling = sampling_name;
  pcl_pbmh::Sampling sampling;
  if (!pcl_pbmh::parseSampling(sampling_name, sampling)) {
    record.error = "unknown sampling " + sampling_name;
    return record;
  }
  int fd[2];
  if (pipe(fd) != 0) {
    record.error = "pipe failed";
    return record;
  }
  std::fflush(stdout);
  std::fflush(stderr);
  const pid_t pid = fork();
  if (pid < 0) {
    record.error = "fork failed";
    return record;
  }
  if (pid == 0) {
    close(fd[0]);
    RunRecord r;
    try {
      r.ok = runStages(o, size, sampling, r);
    }
    catch (const std::exception& e) {
      r.ok = false;
      r.error = e.what();
    }
    const std::string text = serialise(r);
    std::size_t done = 0;
    while (done < text.size()) {
      const ssize_t w = write(fd[1], text.data() + done, text.size() - done);
      if (w <= 0)
        break;
      done += static_cast<std::size_t>(w);
    }
    close(fd[1]);
    _exit(0);
  }
  close(fd[1]);
  std::string text;
  char buffer[4096];
  ssize_t got;
  while ((got = read(fd[0], buffer, sizeof(buffer))) > 0)
    text.append(buffer, static_cast<std::size_t>(got));
  close(fd[0]);
  int status = 0;
  waitpid(pid, &status, 0);
  parse(text, record);
  if (WIFSIGNALED(status)) {
    record.ok = false;
    record.error = std::string("child killed by signal ") + std::to_string(WTERMSIG(status)) +
                   (WTERMSIG(status) == SIGKILL ? " (out of memory?)" : "");
  }
  return record;
}

// ---------------------------------------------------------------- output

std::vector<std::string>
split(const std::string& s)
{
  std::vector<std::string> out;
  std::stringstream in(s);
  std::string item;
  while (std::getline(in, item, ','))
    if (!item.empty())
      out.push_back(item);
  return out;
}

const StageRecord*
findStage(const RunRecord& r, const std::string& name)
{
  for (const auto& s : r.stages)
    if (s.name == name)
      return &s;
  return nullptr;
}

std::string
value(const RunRecord& r, const std::string& key)
{
  const auto it = r.values.find(key);
  return it == r.values.end() ? "-" : it->second;
}

const std::vector<std::string> kValueKeys = {"nnz_per_row",    "t_over_h2",        "factor_s",
                                             "iterations_s",   "extrapolation_s",  "factor_nnz_per_row",
                                             "solves",         "lanczos_runs",     "lobpcg_iterations", "start_aggregates", "reordered_products", "err_raw_l123",
                                             "err_corrected_l123", "err_extrapolated_l123", "area_error",
                                             "xyz_reconstruction_rms", "operator_mib", "valid_cells", "basis_hash"};

/// Seconds to write the first byte of every page of 1 GiB of fresh anonymous memory (huge pages
/// advised, as the operator's arrays are), with the stages' thread count. Why in the header: on a
/// virtual machine whose host backs guest memory lazily this first touch, not the zeroing, is the
/// cost (measured 0.9-1.8 s per GiB here, 0.04 s once the same memory was recently used), and it
/// is paid by every stage's first use of memory, e.g. ~3.5 GB of S at a million random points.
double
freshMemorySecondsPerGiB(int threads)
{
  const std::size_t bytes = std::size_t(1) << 30;
  void* p = mmap(nullptr, bytes, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
  if (p == MAP_FAILED)
    return -1.0;
#ifdef MADV_HUGEPAGE
  madvise(p, bytes, MADV_HUGEPAGE);
#endif
  char* c = static_cast<char*>(p);
  const auto t0 = std::chrono::steady_clock::now();
  // std::thread, not OpenMP: the stages run in forked children, and libgomp's thread pool does
  // not survive a fork (a child's first parallel region would hang).
  std::vector<std::thread> workers;
  const std::size_t pages = bytes / 4096;
  for (int t = 0; t < threads; ++t)
    workers.emplace_back([=] {
      for (std::size_t page = pages * t / threads; page < pages * (t + 1) / threads; ++page)
        c[page * 4096] = 1;
    });
  for (auto& w : workers)
    w.join();
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  munmap(p, bytes);
  return seconds;
}

void
printUsage()
{
  std::printf("usage: bench_pipeline [--sizes N,N,..] [--sampling fibonacci,random] [--bases n]\n"
              "       [--stages knn,areas,parameters,operator,basis,transform] [--threads T]\n"
              "       [--csv FILE] [--json FILE] [--no-extrapolate] [--local-t] [--factorization cholmod|eigen]\n"
              "       [--method auto|block|spectra|lobpcg] [--block-size B]\n"
              "       [--preconditioner-ratio R] [--lobpcg-tolerance T]\n"
              "       [--t-factor C] [--cutoff C] [--tolerance TOL] [--memory-limit GIB] [--seed S] [--label TEXT]\n");
}

} // namespace

int
main(int argc, char** argv)
{
  Options o;
  for (int a = 1; a < argc; ++a) {
    const std::string arg = argv[a];
    const auto next = [&]() -> std::string {
      if (a + 1 >= argc) {
        std::fprintf(stderr, "error: %s needs a value\n", arg.c_str());
        std::exit(2);
      }
      return argv[++a];
    };
    if (arg == "--sizes") {
      o.sizes.clear();
      for (const auto& s : split(next()))
        o.sizes.push_back(std::atol(s.c_str()));
    }
    else if (arg == "--sampling")
      o.samplings = split(next());
    else if (arg == "--bases")
      o.bases = std::atoi(next().c_str());
    else if (arg == "--stages")
      o.stages = split(next());
    else if (arg == "--threads")
      o.threads = static_cast<unsigned int>(std::atoi(next().c_str()));
    else if (arg == "--csv")
      o.csv = next();
    else if (arg == "--json")
      o.json = next();
    else if (arg == "--label")
      o.label = next();
    else if (arg == "--no-extrapolate")
      o.extrapolate = false;
    else if (arg == "--local-t")
      o.local_t = true;
    else if (arg == "--factorization") {
      const std::string f = next();
      if (f == "cholmod")
        o.factorization = pcl_pbmh::Factorization::kCholmodSupernodal;
      else if (f == "eigen")
        o.factorization = pcl_pbmh::Factorization::kEigenSimplicial;
      else {
        std::fprintf(stderr, "error: unknown factorization %s\n", f.c_str());
        return 2;
      }
    }
    else if (arg == "--method") {
      const std::string m = next();
      if (m == "auto")
        o.method = pcl_pbmh::EigenMethod::kAutomatic;
      else if (m == "block")
        o.method = pcl_pbmh::EigenMethod::kBlockLanczos;
      else if (m == "spectra")
        o.method = pcl_pbmh::EigenMethod::kSpectraLanczos;
      else if (m == "lobpcg")
        o.method = pcl_pbmh::EigenMethod::kPreconditionedLobpcg;
      else {
        std::fprintf(stderr, "error: unknown method %s\n", m.c_str());
        return 2;
      }
    }
    else if (arg == "--block-size")
      o.block_size = std::atoi(next().c_str());
    else if (arg == "--preconditioner-ratio")
      o.preconditioner_ratio = std::atof(next().c_str());
    else if (arg == "--lobpcg-tolerance")
      o.lobpcg_tolerance = std::atof(next().c_str());
    else if (arg == "--t-factor")
      o.t_factor = std::atof(next().c_str());
    else if (arg == "--cutoff")
      o.cutoff = std::atof(next().c_str());
    else if (arg == "--tolerance")
      o.tolerance = std::atof(next().c_str());
    else if (arg == "--memory-limit")
      o.memory_limit_gib = std::atof(next().c_str());
    else if (arg == "--seed")
      o.seed = std::strtoull(next().c_str(), nullptr, 10);
    else if (arg == "-h" || arg == "--help") {
      printUsage();
      return 0;
    }
    else {
      std::fprintf(stderr, "error: unknown option %s\n", arg.c_str());
      printUsage();
      return 2;
    }
  }
  for (const auto& s : o.stages)
    if (std::find(kStages.begin(), kStages.end(), s) == kStages.end()) {
      std::fprintf(stderr, "error: unknown stage %s\n", s.c_str());
      return 2;
    }
  for (long n : o.sizes)
    if (n < 16) {
      std::fprintf(stderr, "error: sizes must be >= 16\n");
      return 2;
    }

  // Header: machine, date, commit.
  char date[64];
  const std::time_t now = std::time(nullptr);
  std::strftime(date, sizeof(date), "%Y-%m-%d %H:%M:%S %Z", std::localtime(&now));
  const std::string commit = firstLine("git rev-parse --short HEAD 2>/dev/null");
  const std::string dirty = firstLine("git status --porcelain --untracked-files=no 2>/dev/null | head -1");
  const long mem_kib = [] {
    std::ifstream in("/proc/meminfo");
    std::string key;
    long v = 0;
    in >> key >> v;
    return v;
  }();
  // Make CHOLMOD load its BLAS in this process, so the header can name it.
  std::string blas = blasLibrary();
  const int threads = o.threads == 0 ? omp_get_num_procs() : static_cast<int>(o.threads);
  std::printf("# bench_pipeline %s\n", o.label.c_str());
  std::printf("# machine: %s, %d cores (%d threads used), %.1f GiB\n", cpuModel().c_str(), omp_get_num_procs(),
              threads, mem_kib / (1024.0 * 1024.0));
  std::printf("# date: %s, commit: %s%s\n", date, commit.empty() ? "unknown" : commit.c_str(),
              dirty.empty() ? "" : " (with local changes)");
  std::printf("# BLAS: %s, OPENBLAS_NUM_THREADS=%s\n", blas.c_str(),
              std::getenv("OPENBLAS_NUM_THREADS") ? std::getenv("OPENBLAS_NUM_THREADS") : "unset");
  std::printf("# fresh memory: %.2f s to first touch 1 GiB with %d threads (page backing; paid on every "
              "stage's first use of memory)\n",
              freshMemorySecondsPerGiB(threads), threads);
  std::printf("# bases: %d, extrapolation: %s, factorization: %s, method: %s (block size %s), heat time: %s, "
              "cutoff: %s\n",
              o.bases, o.extrapolate ? "on" : "off",
              o.factorization == pcl_pbmh::Factorization::kCholmodSupernodal ? "cholmod" : "eigen",
              o.method == pcl_pbmh::EigenMethod::kAutomatic        ? "auto (LOBPCG where it gets a coarse start, else block unless over the memory limit)"
              : o.method == pcl_pbmh::EigenMethod::kBlockLanczos   ? "block"
              : o.method == pcl_pbmh::EigenMethod::kSpectraLanczos ? "spectra"
                                                                   : "lobpcg",
              o.block_size > 0 ? std::to_string(o.block_size).c_str() : "automatic",
              ((o.t_factor > 0.0 ? "t = " + num(o.t_factor) + " h^2" : std::string("automatic")) +
               (o.local_t ? ", local per pair" : ", one for the cloud"))
                  .c_str(),
              o.cutoff > 0.0 ? num(o.cutoff).c_str() : "default");
  if (o.preconditioner_ratio > 0.0 || o.lobpcg_tolerance > 0.0)
    std::printf("# LOBPCG: preconditioner ratio %s, tolerance %s\n",
                o.preconditioner_ratio > 0.0 ? num(o.preconditioner_ratio).c_str() : "default",
                o.lobpcg_tolerance > 0.0 ? num(o.lobpcg_tolerance).c_str() : "default");
  std::fflush(stdout);

  std::vector<RunRecord> records;
  std::vector<std::string> loads;
  for (long size : o.sizes) {
    for (const auto& sampling : o.samplings) {
      const std::string load = loadAverage();
      std::fprintf(stderr, "%s %ld (load %s)\n", sampling.c_str(), size, load.c_str());
      RunRecord r = runInChild(o, size, sampling);
      if (!r.ok)
        std::fprintf(stderr, "  FAILED: %s\n", r.error.c_str());
      records.push_back(r);
      loads.push_back(load);
    }
  }
  blas = blasLibrary();

  // Table: one line per run, per stage "wall s / peak MiB".
  std::printf("\n| sampling | N | load |");
  for (const auto& s : kStages)
    std::printf(" %s s | %s MiB |", s.c_str(), s.c_str());
  std::printf(" nnz/row | t/h^2 | factor s | iter s | extrap s | L nnz/row | err l1-3 raw | corr | extrap |\n|");
  for (int c = 0; c < 3 + 2 * static_cast<int>(kStages.size()) + 9; ++c)
    std::printf("---|");
  std::printf("\n");
  for (std::size_t k = 0; k < records.size(); ++k) {
    const RunRecord& r = records[k];
    std::printf("| %s | %ld | %s |", r.sampling.c_str(), r.size, loads[k].c_str());
    for (const auto& s : kStages) {
      const StageRecord* st = findStage(r, s);
      if (st)
        std::printf(" %.2f | %.0f |", st->wall, st->peak_kib / 1024.0);
      else
        std::printf(" - | - |");
    }
    std::printf(" %s | %s | %s | %s | %s | %s | %s | %s | %s |", value(r, "nnz_per_row").c_str(),
                value(r, "t_over_h2").c_str(), value(r, "factor_s").c_str(), value(r, "iterations_s").c_str(),
                value(r, "extrapolation_s").c_str(), value(r, "factor_nnz_per_row").c_str(),
                value(r, "err_raw_l123").c_str(), value(r, "err_corrected_l123").c_str(),
                value(r, "err_extrapolated_l123").c_str());
    if (!r.ok)
      std::printf(" FAILED: %s", r.error.c_str());
    std::printf("\n");
  }
  std::fflush(stdout);

  if (!o.csv.empty()) {
    std::ofstream out(o.csv);
    out << "label,date,commit,cpu,cores,threads,blas,sampling,size,bases,load,ok,error,stage,wall_s,cpu_s,peak_mib,"
           "rss_mib";
    for (const auto& key : kValueKeys)
      out << "," << key;
    out << "\n";
    for (std::size_t k = 0; k < records.size(); ++k) {
      const RunRecord& r = records[k];
      std::vector<StageRecord> rows = r.stages;
      if (rows.empty())
        rows.push_back(StageRecord{"none"});
      for (const auto& st : rows) {
        out << '"' << o.label << "\"," << date << "," << commit << ",\"" << cpuModel() << "\","
            << omp_get_num_procs() << "," << threads << "," << blas << "," << r.sampling << "," << r.size << ","
            << o.bases << "," << loads[k] << "," << (r.ok ? 1 : 0) << ",\"" << r.error << "\"," << st.name << ","
            << num(st.wall) << "," << num(st.cpu) << "," << num(st.peak_kib / 1024.0) << ","
            << num(st.rss_kib / 1024.0);
        for (const auto& key : kValueKeys)
          out << "," << value(r, key);
        out << "\n";
      }
    }
    std::printf("wrote %s\n", o.csv.c_str());
  }
  if (!o.json.empty()) {
    std::ofstream out(o.json);
    out << "{\n  \"label\": \"" << o.label << "\",\n  \"date\": \"" << date << "\",\n  \"commit\": \"" << commit
        << "\",\n  \"cpu\": \"" << cpuModel() << "\",\n  \"cores\": " << omp_get_num_procs()
        << ",\n  \"threads\": " << threads << ",\n  \"memory_gib\": " << num(mem_kib / (1024.0 * 1024.0), 4)
        << ",\n  \"blas\": \"" << blas << "\",\n  \"bases\": " << o.bases << ",\n  \"runs\": [\n";
    for (std::size_t k = 0; k < records.size(); ++k) {
      const RunRecord& r = records[k];
      out << "    {\"sampling\": \"" << r.sampling << "\", \"size\": " << r.size << ", \"load\": \"" << loads[k]
          << "\", \"ok\": " << (r.ok ? "true" : "false") << ", \"error\": \"" << r.error << "\",\n     \"stages\": [";
      for (std::size_t s = 0; s < r.stages.size(); ++s) {
        const StageRecord& st = r.stages[s];
        out << (s ? ", " : "") << "{\"name\": \"" << st.name << "\", \"wall_s\": " << num(st.wall)
            << ", \"cpu_s\": " << num(st.cpu) << ", \"peak_mib\": " << num(st.peak_kib / 1024.0)
            << ", \"rss_mib\": " << num(st.rss_kib / 1024.0) << "}";
      }
      out << "],\n     \"values\": {";
      bool first = true;
      for (const auto& kv : r.values) {
        out << (first ? "" : ", ") << "\"" << kv.first << "\": \"" << kv.second << "\"";
        first = false;
      }
      out << "}}" << (k + 1 < records.size() ? "," : "") << "\n";
    }
    out << "  ]\n}\n";
    std::printf("wrote %s\n", o.json.c_str());
  }
  bool all_ok = true;
  for (const auto& r : records)
    all_ok = all_ok && r.ok;
  return all_ok ? 0 : 1;
}
